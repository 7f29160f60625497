//! End-to-end tests of `raymarch view` (a real window under Xvfb) and of
//! the animation options of `raymarch render`.
//!
//! The viewer tests start their own X server (`Xvfb`, Debian package
//! `xvfb`, installed by `scripts/test`). Without it they fail, saying so;
//! `RAYMARCH_SKIP_VIEWER=1` skips them explicitly.
//!
//! Tolerances: a viewer screenshot matches `raymarch render` of the same
//! scene, camera, time and size at PSNR ≥ 40 dB on the 8-bit image for the
//! CPU fallback (the same renderer: in practice identical) and ≥ 35 dB for
//! the GPU path (lavapipe; the GPU agreement tests hold 40 dB on the
//! film, the present pass adds nothing but the same encoding).

mod common;
use common::{bin, raymarch, stderr};
use raymarch::render::film::psnr;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

const CPU_PSNR: f64 = 40.0;
const GPU_PSNR: f64 = 35.0;

fn scene_file(name: &str) -> String {
    format!("{}/../../scenes/{name}", env!("CARGO_MANIFEST_DIR"))
}

fn rgb(p: &Path) -> image::RgbImage {
    image::open(p)
        .unwrap_or_else(|e| panic!("{}: {e}", p.display()))
        .to_rgb8()
}

/// An X server of our own, stopped on drop.
struct Xvfb {
    child: Child,
    display: String,
}

impl Drop for Xvfb {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

/// Starts Xvfb on a free display, or `None` when the tests are skipped.
fn xvfb() -> Option<Xvfb> {
    if std::env::var_os("RAYMARCH_SKIP_VIEWER").is_some_and(|v| v == "1") {
        eprintln!("RAYMARCH_SKIP_VIEWER=1: skipping the viewer test");
        return None;
    }
    // Xvfb picks a free display itself (with its lock files, so tests
    // running in parallel never share one) and writes its number to stdout.
    let mut child = match Command::new("Xvfb")
        .args(["-displayfd", "1", "-screen", "0", "1024x768x24", "-nolisten", "tcp"])
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
    {
        Ok(c) => c,
        Err(e) => panic!(
            "cannot start Xvfb ({e}): install it (Debian: apt-get install xvfb; scripts/test does) \
             or set RAYMARCH_SKIP_VIEWER=1 to skip the viewer tests"
        ),
    };
    let mut line = String::new();
    let out = child.stdout.take().expect("piped stdout");
    let _ = std::io::BufRead::read_line(&mut std::io::BufReader::new(out), &mut line);
    let n: u32 = line
        .trim()
        .parse()
        .unwrap_or_else(|_| panic!("Xvfb did not report its display (got {line:?})"));
    Some(Xvfb {
        child,
        display: format!(":{n}"),
    })
}

fn view(x: &Xvfb, args: &[&str]) -> Command {
    let mut c = Command::new(bin());
    c.arg("view")
        .args(args)
        .env("DISPLAY", &x.display)
        .env_remove("WAYLAND_DISPLAY")
        .env("NODEVICE_SELECT", "1");
    c
}

/// `raymarch render` of `scene` at `size` and `time`.
fn render_png(scene: &str, out: &Path, w: u32, h: u32, time: &str) {
    let o = raymarch(&[
        "render",
        scene,
        "-o",
        out.to_str().unwrap(),
        "--width",
        &w.to_string(),
        "--height",
        &h.to_string(),
        "--time",
        time,
        "--quiet",
    ]);
    assert!(o.status.success(), "render failed: {}", stderr(&o));
}

fn viewer_matches_render(backend: &str, w: u32, h: u32, frames: &str, min_psnr: f64) {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("view.png");
    let reference = dir.path().join("render.png");
    let scene = scene_file("animated.json");
    let o = view(
        &x,
        &[
            &scene,
            "--backend",
            backend,
            "--width",
            &w.to_string(),
            "--height",
            &h.to_string(),
            "--frames",
            frames,
            "--time",
            "0.75",
            "--screenshot",
            shot.to_str().unwrap(),
            "--no-overlay",
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "view --backend {backend} failed: {}", stderr(&o));
    assert!(stderr(&o).contains(&format!("{frames} frames")), "{}", stderr(&o));
    render_png(&scene, &reference, w, h, "0.75");
    let (a, b) = (rgb(&shot), rgb(&reference));
    let p = psnr(a.as_raw(), b.as_raw());
    assert!(p >= min_psnr, "{backend}: PSNR {p:.1} dB < {min_psnr} dB");
    // Not a blank frame: the objects are there.
    let mut colours: Vec<[u8; 3]> = a.pixels().map(|p| p.0).collect();
    colours.sort();
    colours.dedup();
    assert!(colours.len() > 100, "only {} colours", colours.len());
}

#[test]
fn cpu_viewer_screenshot_matches_render() {
    viewer_matches_render("cpu", 128, 72, "4", CPU_PSNR);
}

#[test]
fn gpu_viewer_screenshot_matches_render() {
    // Lavapipe renders on the CPU: a small frame, two frames.
    viewer_matches_render("gpu", 64, 36, "2", GPU_PSNR);
}

#[test]
fn kdtree_on_the_gpu_is_reported_and_falls_back_to_bvh() {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    let shot = dir.path().join("kd.png");
    let o = view(
        &x,
        &[
            &scene_file("animated.json"),
            "--backend",
            "gpu",
            "--accel",
            "kdtree",
            "--width",
            "32",
            "--height",
            "18",
            "--frames",
            "1",
            "--screenshot",
            shot.to_str().unwrap(),
        ],
    )
    .output()
    .unwrap();
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("kdtree is not supported by the GPU backend: rendering with bvh"),
        "{}",
        stderr(&o)
    );
    assert_eq!(rgb(&shot).dimensions(), (32, 18));
}

#[test]
fn the_overlay_is_drawn_and_can_be_turned_off() {
    let Some(x) = xvfb() else { return };
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_file("animated.json");
    let shot = |name: &str, extra: &[&str]| {
        let p = dir.path().join(name);
        let mut args = vec![
            scene.as_str(),
            "--backend",
            "cpu",
            "--width",
            "320",
            "--height",
            "180",
            "--frames",
            "2",
            "--screenshot",
            p.to_str().unwrap(),
        ];
        args.extend_from_slice(extra);
        let o = view(&x, &args).output().unwrap();
        assert!(o.status.success(), "{}", stderr(&o));
        rgb(&p)
    };
    let with = shot("with.png", &[]);
    let without = shot("without.png", &["--no-overlay"]);
    // The overlay covers the top rows only, and changes them.
    let changed = |y0: u32, y1: u32| -> usize {
        (y0..y1)
            .flat_map(|y| (0..with.width()).map(move |x| (x, y)))
            .filter(|&(x, y)| with.get_pixel(x, y) != without.get_pixel(x, y))
            .count()
    };
    assert!(changed(0, 20) > 500, "no overlay in the top rows");
    assert_eq!(changed(120, 180), 0, "the overlay spills over the frame");
}

/// Writes `text` to `path` atomically (a rename), as editors do.
fn write_scene(path: &Path, text: &str) {
    let tmp = path.with_extension("json.tmp");
    std::fs::write(&tmp, text).unwrap();
    std::fs::rename(&tmp, path).unwrap();
}

fn wait_for(path: &Path, child: &mut Child) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while !path.exists() {
        if let Ok(Some(status)) = child.try_wait() {
            let mut err = String::new();
            if let Some(mut e) = child.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            panic!("the viewer exited ({status}) before writing {}:\n{err}", path.display());
        }
        assert!(Instant::now() < deadline, "no {} after 120 s", path.display());
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn ball_scene(x: f32, colour: [f32; 3]) -> String {
    format!(
        r#"{{
  "camera": {{"position": [0, 1, -4], "look_at": [0, 0.5, 0]}},
  "lights": [{{"type": "directional", "direction": [0.3, -1, 0.5]}}],
  "materials": {{"ball": {{"color": [{}, {}, {}]}}}},
  "root": {{"union": [
    {{"sphere": {{"radius": 0.6}}, "translate": [{x}, 0.6, 0], "material": "ball"}},
    {{"plane": {{"normal": [0, 1, 0]}}}}
  ]}}
}}"#,
        colour[0], colour[1], colour[2]
    )
}

/// Runs the viewer on a scene file that goes through `steps` (one write
/// after each screenshot), with `extra` flags; returns the folder of the
/// screenshots `load_K.png` and the viewer's stderr.
fn run_reloads(x: &Xvfb, steps: &[String], size: (u32, u32), extra: &[&str]) -> (tempfile::TempDir, String) {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("scene.json");
    let shots = dir.path().join("load_%d.png");
    let last = (steps.len() - 1).to_string();
    let (w, h) = (size.0.to_string(), size.1.to_string());
    write_scene(&scene, &steps[0]);
    let mut args = vec![
        scene.to_str().unwrap(),
        "--backend",
        "cpu",
        "--width",
        &w,
        "--height",
        &h,
        "--reload-screenshots",
        shots.to_str().unwrap(),
        "--exit-after-load",
        &last,
    ];
    args.extend_from_slice(extra);
    let mut child = view(x, &args).stderr(Stdio::piped()).spawn().unwrap();
    let shot = |k: usize| dir.path().join(format!("load_{k}.png"));
    wait_for(&shot(0), &mut child);
    for (k, text) in steps.iter().enumerate().skip(1) {
        write_scene(&scene, text);
        wait_for(&shot(k), &mut child);
    }
    let o = child.wait_with_output().unwrap();
    let err = stderr(&o);
    assert!(o.status.success(), "{err}");
    (dir, err)
}

/// The second ball scene with a negative radius, on line 6.
fn broken_scene() -> String {
    ball_scene(0.8, [0.1, 0.3, 0.9]).replace(r#""radius": 0.6"#, r#""radius": -1"#)
}

#[test]
fn hot_reload_follows_good_edits_and_keeps_the_scene_on_broken_ones() {
    let Some(x) = xvfb() else { return };
    let steps = [
        ball_scene(-0.8, [0.9, 0.1, 0.1]),
        ball_scene(0.8, [0.1, 0.3, 0.9]),
        broken_scene(),
        ball_scene(0.0, [0.1, 0.8, 0.2]),
    ];
    let (dir, err) = run_reloads(&x, &steps, (96, 54), &["--no-overlay"]);
    let shot = |k: usize| dir.path().join(format!("load_{k}.png"));
    // The broken step is reported with its place: line, column and path.
    assert!(
        err.contains("reload failed (load 2)")
            && err.contains("line 6, column")
            && err.contains("root.union[0].sphere.radius"),
        "{err}"
    );
    // Each screenshot shows the scene of its step; the broken one the previous.
    let expect = [0, 1, 1, 3];
    for (k, &s) in expect.iter().enumerate() {
        let file = dir.path().join(format!("expected_{s}.json"));
        std::fs::write(&file, &steps[s]).unwrap();
        let reference = dir.path().join(format!("expected_{s}.png"));
        render_png(file.to_str().unwrap(), &reference, 96, 54, "0");
        let p = psnr(rgb(&shot(k)).as_raw(), rgb(&reference).as_raw());
        assert!(p >= CPU_PSNR, "load {k}: PSNR {p:.1} dB against step {s}");
    }
    // And the steps do differ.
    let p = psnr(rgb(&shot(0)).as_raw(), rgb(&shot(1)).as_raw());
    assert!(p < 30.0, "loads 0 and 1 look the same ({p:.1} dB)");
}

#[test]
fn a_broken_reload_is_shown_in_the_overlay() {
    let Some(x) = xvfb() else { return };
    let steps = [ball_scene(0.8, [0.1, 0.3, 0.9]), broken_scene()];
    let (dir, _) = run_reloads(&x, &steps, (480, 270), &[]);
    // The overlay's error colour (255, 110, 90), drawn opaque, only once the edit broke.
    let red = |k: usize| {
        rgb(&dir.path().join(format!("load_{k}.png")))
            .pixels()
            .filter(|p| p.0 == [255, 110, 90])
            .count()
    };
    assert_eq!(red(0), 0);
    assert!(red(1) > 50, "no error text in the overlay ({} pixels)", red(1));
}

#[test]
fn render_time_poses_the_animation() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_file("animated.json");
    let (a, b) = (dir.path().join("t0.png"), dir.path().join("t1.png"));
    render_png(&scene, &a, 64, 36, "0");
    render_png(&scene, &b, 64, 36, "1");
    let p = psnr(rgb(&a).as_raw(), rgb(&b).as_raw());
    assert!(p < 35.0, "time 0 and time 1 give the same image ({p:.1} dB)");
}

#[test]
fn render_frames_writes_a_numbered_sequence_at_i_over_fps() {
    let dir = tempfile::tempdir().unwrap();
    let scene = scene_file("animated.json");
    let pattern = dir.path().join("out_%04d.png");
    let o = raymarch(&[
        "render",
        &scene,
        "--frames",
        "2..4",
        "--fps",
        "4",
        "-o",
        pattern.to_str().unwrap(),
        "--width",
        "48",
        "--height",
        "27",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let names: Vec<String> = {
        let mut v: Vec<String> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    };
    assert_eq!(names, ["out_0002.png", "out_0003.png", "out_0004.png"]);
    // Frame 3 at 4 fps is time 0.75.
    let single = dir.path().join("single.png");
    render_png(&scene, &single, 48, 27, "0.75");
    assert_eq!(rgb(&dir.path().join("out_0003.png")), rgb(&single));

    // A range of several frames needs the pattern.
    let o = raymarch(&[
        "render",
        &scene,
        "--frames",
        "0..1",
        "-o",
        dir.path().join("flat.png").to_str().unwrap(),
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("frame number pattern"), "{}", stderr(&o));
    assert!(!dir.path().join("flat.png").exists());
}

#[test]
fn view_refuses_bad_options_before_opening_a_window() {
    let o = raymarch(&["view", "--frames", "0"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = raymarch(&["view", "--reload-screenshots", "shot.png"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("%d"), "{}", stderr(&o));
    let o = raymarch(&["view", "/no/such/scene.json", "--frames", "1"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}
