//! End-to-end tests of the real `raymarch` binary.

mod common;
use common::{raymarch, stderr};

use std::path::Path;

#[test]
fn renders_the_built_in_showcase() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("showcase.png");
    let o = raymarch(&[
        "render",
        "-o",
        out.to_str().unwrap(),
        "--width",
        "160",
        "--height",
        "90",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let img = image::open(&out).unwrap().to_rgb8();
    assert_eq!(img.dimensions(), (160, 90));
    // Not trivial: many distinct colours and real contrast.
    let mut colours: Vec<[u8; 3]> = img.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 500, "only {} distinct colours", colours.len());
    let lum: Vec<f64> = img
        .pixels()
        .map(|p| p.0.iter().map(|&c| c as f64).sum::<f64>() / 3.0)
        .collect();
    let mean = lum.iter().sum::<f64>() / lum.len() as f64;
    let sd = (lum.iter().map(|l| (l - mean).powi(2)).sum::<f64>() / lum.len() as f64).sqrt();
    assert!(sd > 15.0, "luminance standard deviation {sd}");
}

#[test]
fn writes_aovs_and_stats() {
    let dir = tempfile::tempdir().unwrap();
    let p = |n: &str| dir.path().join(n).to_str().unwrap().to_string();
    let (png, depth, normals, steps, stats) = (p("a.png"), p("d.exr"), p("n.exr"), p("s.exr"), p("stats.json"));
    let o = raymarch(&[
        "render",
        "-o",
        &png,
        "--width",
        "64",
        "--height",
        "36",
        "--depth",
        &depth,
        "--normals",
        &normals,
        "--steps",
        &steps,
        "--stats",
        &stats,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [&depth, &normals, &steps] {
        let bytes = std::fs::read(f).unwrap();
        assert_eq!(&bytes[..4], &[0x76, 0x2f, 0x31, 0x01], "{f} is not OpenEXR");
    }
    let (w, h, z) = raymarch::render::film::read_exr1(Path::new(&depth), "Z").unwrap();
    assert_eq!((w, h), (64, 36));
    assert!(z.iter().any(|d| d.is_finite() && *d > 0.0));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    let st = &s["stats"];
    assert_eq!(st["primary_rays"].as_u64(), Some(64 * 36));
    assert!(st["evals"].as_u64().unwrap() > st["primary_steps"].as_u64().unwrap());
    for phase in ["primary", "normals", "shadows", "ao", "shading"] {
        assert!(st["phases"][phase].as_f64().unwrap() > 0.0, "phase {phase}");
    }
    // Every hit is refined (a few evaluations each), unless --no-refine.
    let (hits, refine) = (st["hits"].as_u64().unwrap(), st["refine_steps"].as_u64().unwrap());
    assert!(
        hits > 0 && refine > hits / 2 && refine <= 6 * hits,
        "{hits} hits, {refine} refinement steps"
    );
    let o = raymarch(&[
        "render",
        "-o",
        &png,
        "--width",
        "64",
        "--height",
        "36",
        "--no-refine",
        "--stats",
        &stats,
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stats).unwrap()).unwrap();
    assert_eq!(s["stats"]["refine_steps"].as_u64(), Some(0));
}

#[test]
fn schema_is_json() {
    let o = raymarch(&["schema"]);
    assert!(o.status.success());
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("schema is JSON");
    assert!(v.get("properties").is_some() || v.get("$defs").is_some());
}

#[test]
fn help_answers_for_every_subcommand() {
    for args in [
        vec!["--help"],
        vec!["render", "--help"],
        vec!["schema", "--help"],
        vec!["info", "--help"],
    ] {
        let o = raymarch(&args);
        assert!(o.status.success(), "{args:?}");
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"), "{args:?}");
    }
}

#[test]
fn gen_lists_and_writes_every_family() {
    use raymarch::generate::{generate, Family};
    let o = raymarch(&["gen", "--help"]);
    assert!(o.status.success());
    // The text of the --family option, as scripts/gpu-bench reads it.
    let help = String::from_utf8_lossy(&o.stdout);
    let family = help.split("--family").nth(1).unwrap().split("\n  -").next().unwrap();
    for f in Family::ALL {
        assert!(family.contains(f.name()), "{} is not in gen --help: {family}", f.name());
        let o = raymarch(&["gen", "--family", f.name(), "-n", "25", "--seed", "3"]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert_eq!(o.stdout, generate(f, 25, 3).into_bytes(), "{}", f.name());
    }
    let o = raymarch(&["gen", "--family", "tree"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr(&o).contains("random, city, blob, chain, forest, csg"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn info_describes_a_scene() {
    let o = raymarch(&[
        "info",
        concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/showcase.json"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = String::from_utf8_lossy(&o.stdout);
    assert!(
        s.contains("nodes:") && s.contains("bounds:") && s.contains("Lipschitz"),
        "{s}"
    );
}

#[test]
fn bad_scene_exits_2_and_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("bad.json");
    std::fs::write(
        &scene,
        r#"{"camera": {"position": [0,0,-5], "look_at": [0,0,0]}, "lights": [], "materials": {},
 "root": {"union": [{"sphere": {"radius": 1}}, {"sphere": {"radius": -1}}]}}"#,
    )
    .unwrap();
    let out = dir.path().join("keep.png");
    std::fs::write(&out, b"previous image").unwrap();
    let o = raymarch(&[
        "render",
        scene.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("root.union[1].sphere.radius"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).unwrap(), b"previous image");
    let leftovers: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(leftovers.len(), 2, "{leftovers:?}");
}

#[test]
fn timeout_exits_3_and_keeps_the_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("keep.png");
    std::fs::write(&out, b"previous image").unwrap();
    let o = raymarch(&[
        "render",
        "-o",
        out.to_str().unwrap(),
        "--width",
        "4000",
        "--height",
        "4000",
        "--samples",
        "16",
        "--timeout",
        "0.5",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert_eq!(std::fs::read(&out).unwrap(), b"previous image");
}

#[test]
fn missing_output_directory_is_bad_input() {
    let o = raymarch(&["render", "-o", "/nonexistent-dir/x.png", "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(!Path::new("/nonexistent-dir").exists());
}

/// The bad-scenes table, end to end: each file exits with code 2, its
/// message (path, line and column) is printed, and an existing output survives.
#[test]
fn every_bad_scene_exits_2_with_its_message_and_keeps_the_output() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../raymarch/tests/bad_scenes");
    let table = std::fs::read_to_string(dir.join("expected.txt")).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let out = tmp.path().join("keep.png");
    std::fs::write(&out, b"previous image").unwrap();
    let mut n = 0;
    for line in table.lines().filter(|l| !l.starts_with('#') && l.contains(" => ")) {
        let (name, msg) = line.split_once(" => ").unwrap();
        // `...` stands for any text (a prefix match, or a machine's path).
        let expect = msg.strip_suffix("...").unwrap_or(msg);
        let parts: Vec<&str> = expect.split("...").collect();
        let o = raymarch(&[
            "render",
            dir.join(name).to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--quiet",
        ]);
        assert_eq!(o.status.code(), Some(2), "{name}: {}", stderr(&o));
        let e = stderr(&o);
        let mut rest = e.as_str();
        for part in &parts {
            let at = rest.find(part);
            assert!(at.is_some(), "{name}: expected {expect:?}, got {e}");
            rest = &rest[at.unwrap_or(0) + part.len()..];
        }
        assert_eq!(std::fs::read(&out).unwrap(), b"previous image", "{name}");
        n += 1;
    }
    assert!(n >= 20, "only {n} bad scenes");
}
