//! End to end: `--backend cpu|gpu|auto` on `render` and `bench`.
//!
//! The GPU runs are on whatever adapter the machine has (lavapipe in CI);
//! `RAYMARCH_SKIP_GPU=1` skips them on a machine without a Vulkan driver.
//! "No adapter" is simulated by pointing the Vulkan loader at no driver.

mod common;
use common::{raymarch_env as raymarch, stderr};
use raymarch::render::film::psnr;

fn skip_gpu() -> bool {
    let skip = std::env::var("RAYMARCH_SKIP_GPU").is_ok_and(|v| v == "1");
    if skip {
        eprintln!("RAYMARCH_SKIP_GPU=1: skipping");
    }
    skip
}

/// The Vulkan loader finds no driver: wgpu sees no adapter.
const NO_DRIVER: [(&str, &str); 1] = [("VK_ICD_FILENAMES", "/nonexistent/icd.json")];

/// `raymarch render` of the default scene at 8×8 into `out`, with `extra`
/// arguments and environment `env`.
fn render_8x8(out: &std::path::Path, extra: &[&str], env: &[(&str, &str)]) -> std::process::Output {
    let mut args = vec!["render", "--width", "8", "--height", "8", "-o", out.to_str().unwrap()];
    args.extend_from_slice(extra);
    raymarch(&args, env)
}

#[test]
fn gpu_and_cpu_render_the_same_picture_and_depth() {
    if skip_gpu() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    for backend in ["cpu", "gpu"] {
        let o = raymarch(
            &[
                "render",
                "--backend",
                backend,
                "--width",
                "48",
                "--height",
                "27",
                "-o",
                &p(&format!("{backend}.png")),
                "--depth",
                &p(&format!("{backend}.exr")),
                "--stats",
                &p(&format!("{backend}.json")),
            ],
            &[],
        );
        assert!(o.status.success(), "{backend}: {}", stderr(&o));
        let stats: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(p(&format!("{backend}.json"))).unwrap()).unwrap();
        assert_eq!(stats["backend"], backend);
    }
    let (cpu, gpu) = (image::open(p("cpu.png")).unwrap(), image::open(p("gpu.png")).unwrap());
    let db = psnr(cpu.as_bytes(), gpu.as_bytes());
    assert!(db >= 40.0, "PSNR {db:.1} dB");
    let (_, _, dc) = raymarch::render::film::read_exr1(std::path::Path::new(&p("cpu.exr")), "Z").unwrap();
    let (_, _, dg) = raymarch::render::film::read_exr1(std::path::Path::new(&p("gpu.exr")), "Z").unwrap();
    let agree = dc
        .iter()
        .zip(&dg)
        .filter(|(&a, &b)| (a.is_infinite() && b.is_infinite()) || (a - b).abs() <= 1e-3 * a.abs().max(b.abs()))
        .count();
    assert!(
        agree as f64 >= 0.995 * dc.len() as f64,
        "{agree} of {} depths agree",
        dc.len()
    );
}

#[test]
fn gpu_without_an_adapter_fails_clearly_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = render_8x8(&out, &["--backend", "gpu"], &NO_DRIVER);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(stderr(&o).contains("no GPU adapter found"), "{}", stderr(&o));
    assert!(!out.exists());
}

#[test]
fn auto_without_an_adapter_falls_back_to_the_cpu_in_one_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let stats = dir.path().join("s.json");
    let o = render_8x8(
        &out,
        &["--backend", "auto", "--stats", stats.to_str().unwrap()],
        &NO_DRIVER,
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let notices: Vec<String> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with("backend auto:"))
        .map(String::from)
        .collect();
    assert_eq!(notices, ["backend auto: no GPU adapter found; rendering on the CPU"]);
    let stats: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(stats["backend"], "cpu");
    assert!(out.is_file());
}

#[test]
fn auto_on_a_software_adapter_says_so_and_uses_the_cpu() {
    if skip_gpu() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("x.png");
    let o = render_8x8(&out, &[], &[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let err = stderr(&o);
    // CI has lavapipe only; a machine with a real GPU takes it and names it.
    assert!(
        err.contains("backend auto: only a software GPU adapter was found") || err.contains("backend auto: the GPU"),
        "{err}"
    );
}

#[test]
fn bench_on_the_gpu_times_frames_and_skips_what_it_cannot_render() {
    if skip_gpu() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = raymarch(
        &[
            "bench",
            "--backend",
            "gpu",
            "--scenes",
            "random:20",
            "--accel",
            "naive",
            "bvh",
            "kdtree",
            "--threads",
            "1",
            "2",
            "--size",
            "16x9",
            "--runs",
            "2",
            "--warmup",
            "0",
            "--quiet",
            "--out",
            dir.path().to_str().unwrap(),
        ],
        &[],
    );
    assert!(o.status.success(), "{}", stderr(&o));
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("results.json")).unwrap()).unwrap();
    assert_eq!(r["settings"]["backend"], "gpu");
    assert!(
        r["settings"]["setup_ms"].as_f64().unwrap() > 0.0,
        "shader compile time recorded"
    );
    // One case per accelerator the GPU has: threads do not apply.
    let cases = r["cases"].as_array().unwrap();
    let accels: Vec<&str> = cases.iter().map(|c| c["accel"].as_str().unwrap()).collect();
    assert_eq!(accels, ["naive", "bvh"]);
    for c in cases {
        assert_eq!(c["backend"], "gpu");
        assert!(c["frame_ms"]["median"].as_f64().unwrap() > 0.0);
        assert!(c["prepare_ms"].as_f64().unwrap() > 0.0, "upload time recorded apart");
    }
    let skipped = r["skipped"].as_array().unwrap();
    assert_eq!(skipped.len(), 1);
    assert_eq!(skipped[0]["accel"], "kdtree");
    assert!(skipped[0]["reason"].as_str().unwrap().contains("kdtree"));
    let md = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
    assert!(md.contains("Shader and pipeline compile"), "{md}");
}
