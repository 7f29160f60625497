//! Robustness of the real `raymarch` binary (docs/robustness.md): exit
//! codes, timeouts, outputs that survive a SIGKILL mid-render and
//! mid-write, atomic replacement by every writer, and output directories
//! that are never created.

mod common;
use common::{bin, raymarch, stderr};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A scene that costs almost nothing per pixel: the camera looks up at the
/// sky, away from the only object, so every ray misses its bounding box.
const SKY: &str = r#"{
  "camera": {"position": [0, 0, 0], "look_at": [0, 1, 0.3]},
  "root": {"sphere": {"radius": 1}, "translate": [0, -10, 0]},
  "render": {"shadows": false, "ao": false}
}"#;

fn s(p: &Path) -> &str {
    p.to_str().unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

/// The five outputs a render can write, each holding old bytes.
struct Outputs {
    png: PathBuf,
    depth: PathBuf,
    normals: PathBuf,
    steps: PathBuf,
    stats: PathBuf,
}

impl Outputs {
    fn new(dir: &Path) -> Outputs {
        let o = Outputs {
            png: dir.join("out.png"),
            depth: dir.join("depth.exr"),
            normals: dir.join("normals.exr"),
            steps: dir.join("steps.exr"),
            stats: dir.join("stats.json"),
        };
        for p in o.all() {
            std::fs::write(p, old_bytes(p)).unwrap();
        }
        o
    }
    fn all(&self) -> [&PathBuf; 5] {
        [&self.png, &self.depth, &self.normals, &self.steps, &self.stats]
    }
    fn args(&self) -> Vec<&str> {
        vec![
            "-o",
            s(&self.png),
            "--depth",
            s(&self.depth),
            "--normals",
            s(&self.normals),
            "--steps",
            s(&self.steps),
            "--stats",
            s(&self.stats),
        ]
    }
    fn assert_old(&self) {
        for p in self.all() {
            assert_eq!(std::fs::read(p).unwrap(), old_bytes(p), "{} was changed", p.display());
        }
    }
}

fn old_bytes(p: &Path) -> Vec<u8> {
    format!("the previous contents of {}", p.file_name().unwrap().to_string_lossy()).into_bytes()
}

#[test]
fn sigkill_mid_render_leaves_every_old_output_intact() {
    let dir = tempfile::tempdir().unwrap();
    let out = Outputs::new(dir.path());
    let before = names(dir.path());
    let mut args = vec!["render", "--width", "1920", "--height", "1080", "--quiet"];
    args.extend(out.args());
    let mut child = Command::new(bin()).args(&args).stderr(Stdio::null()).spawn().unwrap();
    std::thread::sleep(Duration::from_millis(400));
    assert!(
        child.try_wait().unwrap().is_none(),
        "the showcase at 1920x1080 finished in 0.4 s?"
    );
    child.kill().unwrap(); // SIGKILL
    child.wait().unwrap();
    out.assert_old();
    assert_eq!(names(dir.path()), before, "files appeared");
}

#[test]
fn sigkill_mid_write_leaves_the_old_output_intact() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("sky.json");
    std::fs::write(&scene, SKY).unwrap();
    let out = dir.path().join("out.png");
    let depth = dir.path().join("depth.exr");
    // Kill the moment the PNG's temporary file appears, while it is being
    // written. A machine fast enough to finish the write between two polls
    // gets a larger image.
    for side in ["2048", "4096", "8192"] {
        for p in [&out, &depth] {
            std::fs::write(p, old_bytes(p)).unwrap();
        }
        let mut child = Command::new(bin())
            .args(["render", s(&scene), "-o", s(&out), "--depth", s(&depth)])
            .args(["--width", side, "--height", side, "--quiet"])
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        let start = Instant::now();
        let caught = loop {
            let tmp = names(dir.path())
                .into_iter()
                .any(|n| n.starts_with(".out.png.") && n.ends_with(".tmp.png"));
            if tmp {
                child.kill().unwrap(); // SIGKILL
                child.wait().unwrap();
                break true;
            }
            if let Some(status) = child.try_wait().unwrap() {
                assert!(status.success(), "{side}: {status}");
                break false;
            }
            assert!(
                start.elapsed() < Duration::from_secs(60),
                "{side}: no temporary file in 60 s"
            );
            std::thread::sleep(Duration::from_micros(200));
        };
        if caught {
            assert_eq!(std::fs::read(&out).unwrap(), old_bytes(&out), "the old PNG was damaged");
            assert_eq!(
                std::fs::read(&depth).unwrap(),
                old_bytes(&depth),
                "the old EXR was damaged"
            );
            return;
        }
        // Not caught: the write was complete, and whole.
        let img = image::open(&out).expect("a complete PNG");
        assert_eq!(img.width().to_string(), side);
    }
    panic!("never caught the PNG being written");
}

#[test]
fn every_writer_replaces_its_file_by_a_rename() {
    // A hard link to the old file keeps the old bytes only if the writer
    // put a new file in its place instead of writing into the old one.
    let dir = tempfile::tempdir().unwrap();
    let links = dir.path().join("links");
    std::fs::create_dir(&links).unwrap();
    let scene = dir.path().join("sky.json");
    std::fs::write(&scene, SKY).unwrap();
    let out = Outputs::new(dir.path());
    let generated = dir.path().join("gen.json");
    std::fs::write(&generated, old_bytes(&generated)).unwrap();
    let all: Vec<&PathBuf> = out.all().into_iter().chain([&generated]).collect();
    for p in &all {
        std::fs::hard_link(p, links.join(p.file_name().unwrap())).unwrap();
    }

    let mut args = vec!["render", s(&scene), "--width", "40", "--height", "30", "--quiet"];
    args.extend(out.args());
    let o = raymarch(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = raymarch(&["gen", "-n", "50", "-o", s(&generated)]);
    assert!(o.status.success(), "{}", stderr(&o));

    for p in &all {
        let link = links.join(p.file_name().unwrap());
        assert_eq!(
            std::fs::read(&link).unwrap(),
            old_bytes(p),
            "{} was written in place",
            p.display()
        );
        assert_ne!(
            std::fs::read(p).unwrap(),
            old_bytes(p),
            "{} was not written",
            p.display()
        );
    }
    // The new files are whole.
    assert_eq!(image::open(&out.png).unwrap().width(), 40);
    for p in [&out.depth, &out.normals, &out.steps] {
        assert_eq!(
            &std::fs::read(p).unwrap()[..4],
            &[0x76, 0x2f, 0x31, 0x01],
            "{}",
            p.display()
        );
    }
    let _: serde_json::Value = serde_json::from_slice(&std::fs::read(&out.stats).unwrap()).unwrap();
    let _: serde_json::Value = serde_json::from_slice(&std::fs::read(&generated).unwrap()).unwrap();
    // No temporary file is left behind.
    let mut expected: Vec<String> = all
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into())
        .collect();
    expected.extend(["links".to_string(), "sky.json".to_string()]);
    expected.sort();
    assert_eq!(names(dir.path()), expected);
}

#[test]
fn a_timeout_exits_3_and_keeps_every_old_output() {
    let dir = tempfile::tempdir().unwrap();
    let out = Outputs::new(dir.path());
    let before = names(dir.path());
    let mut args = vec![
        "render",
        "--width",
        "1920",
        "--height",
        "1080",
        "--timeout",
        "0.3",
        "--quiet",
    ];
    args.extend(out.args());
    let start = Instant::now();
    let o = raymarch(&args);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("timed out after 0.3 s"), "{}", stderr(&o));
    assert!(start.elapsed() < Duration::from_secs(10), "{:?}", start.elapsed());
    out.assert_old();
    assert_eq!(names(dir.path()), before);
}

#[test]
fn a_timeout_stops_inside_one_heavy_tile() {
    // 16×16 tiles of 1024 samples per pixel each take far longer than the
    // timeout: the render must stop between pixels, not after its tiles.
    let dir = tempfile::tempdir().unwrap();
    let png = dir.path().join("x.png");
    let start = Instant::now();
    let o = raymarch(&[
        "render",
        "-o",
        s(&png),
        "--width",
        "32",
        "--height",
        "32",
        "--samples",
        "1024",
        "--timeout",
        "0.3",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(start.elapsed() < Duration::from_secs(5), "{:?}", start.elapsed());
    assert!(!png.exists());
}

#[test]
fn bad_timeouts_are_bad_input_not_a_panic() {
    for t in ["0", "-1", "nan", "inf", "1e300"] {
        let flag = format!("--timeout={t}");
        let o = raymarch(&["render", "-o", "/nonexistent-dir/x.png", &flag, "--quiet"]);
        assert_eq!(o.status.code(), Some(2), "{t}: {}", stderr(&o));
        assert!(stderr(&o).contains("--timeout"), "{t}: {}", stderr(&o));
        assert!(!stderr(&o).contains("panicked"), "{t}: {}", stderr(&o));
    }
}

#[test]
fn output_directories_are_never_created() {
    let dir = tempfile::tempdir().unwrap();
    let m = |n: &str| s(&dir.path().join(n).join("sub").join("file")).to_string();
    let ok = s(&dir.path().join("ok.png")).to_string();
    let cases: Vec<Vec<String>> = vec![
        vec!["render".into(), "-o".into(), m("a"), "--quiet".into()],
        vec![
            "render".into(),
            "-o".into(),
            ok.clone(),
            "--depth".into(),
            m("b"),
            "--quiet".into(),
        ],
        vec![
            "render".into(),
            "-o".into(),
            ok.clone(),
            "--normals".into(),
            m("c"),
            "--quiet".into(),
        ],
        vec![
            "render".into(),
            "-o".into(),
            ok.clone(),
            "--steps".into(),
            m("d"),
            "--quiet".into(),
        ],
        vec![
            "render".into(),
            "-o".into(),
            ok.clone(),
            "--stats".into(),
            m("e"),
            "--quiet".into(),
        ],
        vec!["gen".into(), "-n".into(), "5".into(), "-o".into(), m("f")],
    ];
    for args in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = raymarch(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("does not exist"), "{args:?}: {}", stderr(&o));
    }
    assert!(names(dir.path()).is_empty(), "{:?}", names(dir.path()));
}

#[test]
fn exit_codes_name_the_kind_of_failure() {
    let dir = tempfile::tempdir().unwrap();
    let scene = dir.path().join("sky.json");
    std::fs::write(&scene, SKY).unwrap();
    let png = dir.path().join("x.png");
    // 2: bad input, from the command line or the file.
    for extra in [
        &["--width", "0"][..],
        &["--width", "20000"],
        &["--width", "16384", "--height", "16384"],
        &["--samples", "5000"],
        &["--samples", "0"],
    ] {
        let mut args = vec!["render", s(&scene), "-o", s(&png), "--quiet"];
        args.extend(extra);
        let o = raymarch(&args);
        assert_eq!(o.status.code(), Some(2), "{extra:?}: {}", stderr(&o));
        assert!(stderr(&o).contains("render."), "{extra:?}: {}", stderr(&o));
    }
    let hostile = dir.path().join("hostile.json");
    std::fs::write(&hostile, SKY.replace("[0, -10, 0]", "[0, -1e30, 0]")).unwrap();
    let o = raymarch(&["render", s(&hostile), "-o", s(&png), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("line 3, column 54: root.translate[1]: -1e30 is out of range"),
        "{}",
        stderr(&o)
    );
    // 250 000 nested unions: 500 000 levels, past scene::MAX_DEPTH.
    let deep = dir.path().join("deep.json");
    let nested = format!(
        "{}{{\"sphere\": {{\"radius\": 1}}}}{}",
        "{\"union\": [".repeat(250_000),
        "]}".repeat(250_000)
    );
    std::fs::write(
        &deep,
        format!("{{\"camera\": {{\"position\": [0, 0, -5], \"look_at\": [0, 0, 0]}}, \"root\": {nested}}}"),
    )
    .unwrap();
    let o = raymarch(&["render", s(&deep), "-o", s(&png), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("nesting deeper than 250000"), "{}", stderr(&o));
    let o = raymarch(&["render", s(&dir.path().join("missing.json")), "-o", s(&png), "--quiet"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    // 1: the render ran but its output could not be written (the path is a
    // directory); the directory is left alone.
    let taken = dir.path().join("taken.png");
    std::fs::create_dir(&taken).unwrap();
    let o = raymarch(&[
        "render",
        s(&scene),
        "-o",
        s(&taken),
        "--width",
        "8",
        "--height",
        "8",
        "--quiet",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr(&o));
    assert!(taken.is_dir());
    assert!(!png.exists());
    assert_eq!(
        names(dir.path()),
        ["deep.json", "hostile.json", "sky.json", "taken.png"]
    );
}

/// A closed tetrahedron, as OBJ.
const TETRA_OBJ: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";

fn mesh_scene(path: &str) -> String {
    format!(
        r#"{{
  "camera": {{"position": [0.3, 0.3, -3], "look_at": [0.3, 0.3, 0]}},
  "root": {{"mesh": {{"path": "{path}"}}}},
  "render": {{"width": 16, "height": 9, "shadows": false, "ao": false}}
}}"#
    )
}

#[test]
fn mesh_paths_outside_the_scene_directory_need_the_flag() {
    let tmp = tempfile::tempdir().unwrap();
    let (outside, scenes) = (tmp.path().join("outside"), tmp.path().join("scenes"));
    std::fs::create_dir(&outside).unwrap();
    std::fs::create_dir(&scenes).unwrap();
    std::fs::write(outside.join("tetra.obj"), TETRA_OBJ).unwrap();
    std::fs::write(scenes.join("inside.obj"), TETRA_OBJ).unwrap();
    let absolute = outside.join("tetra.obj");
    let mut cases = vec![
        (
            "parent",
            "../outside/tetra.obj".to_string(),
            "leads out of the scene's directory",
        ),
        ("absolute", s(&absolute).to_string(), "is an absolute path"),
    ];
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(&absolute, scenes.join("link.obj")).unwrap();
        cases.push(("symlink", "link.obj".to_string(), "(through a symbolic link)"));
    }
    // A path inside loads without the flag.
    std::fs::write(scenes.join("inside.json"), mesh_scene("inside.obj")).unwrap();
    let o = raymarch(&["info", s(&scenes.join("inside.json"))]);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));

    for (name, path, why) in cases {
        let scene = scenes.join(format!("{name}.json"));
        std::fs::write(&scene, mesh_scene(&path.replace('\\', "\\\\"))).unwrap();
        let png = tmp.path().join(format!("{name}.png"));
        let bench_out = tmp.path().join(format!("bench-{name}"));
        let render = ["render", s(&scene), "-o", s(&png), "-q"];
        let info = ["info", s(&scene)];
        let bench = [
            "bench",
            "--scenes",
            s(&scene),
            "--accel",
            "bvh",
            "--threads",
            "1",
            "--size",
            "8x8",
            "--runs",
            "1",
            "--warmup",
            "0",
            "--out",
            s(&bench_out),
            "-q",
        ];
        for args in [&render[..], &info[..], &bench[..]] {
            let o = raymarch(args);
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{name} {}: {e}", args[0]);
            assert!(
                e.contains("line 3, column 29: root.mesh.path: ")
                    && e.contains(why)
                    && e.contains("--allow-outside-paths"),
                "{name} {}: {e}",
                args[0]
            );
            let mut allowed = args.to_vec();
            allowed.push("--allow-outside-paths");
            let o = raymarch(&allowed);
            assert_eq!(
                o.status.code(),
                Some(0),
                "{name} {} --allow-outside-paths: {}",
                args[0],
                stderr(&o)
            );
        }
        assert!(png.is_file(), "{name}: the allowed render wrote no PNG");
    }
}

/// A left chain of `n` binary smooth unions of spheres (radius 0.5, at
/// x = 0..=n, blend radius 1/128), as modelling tools write them.
fn smooth_union_chain(n: usize) -> String {
    let sphere = |i: usize| format!(r#"{{"sphere": {{"radius": 0.5}}, "translate": [{i}, 0, 0]}}"#);
    let mut s = String::from(r#"{"camera": {"position": [0, 0, -5], "look_at": [0, 0, 0]}, "root": "#);
    s.push_str(&r#"{"smooth_union": {"k": 0.0078125, "children": ["#.repeat(n));
    s.push_str(&sphere(0));
    for i in 1..=n {
        s.push_str(&format!(",\n{}]}}}}", sphere(i)));
    }
    s.push('}');
    s
}

#[test]
fn info_describes_a_chain_of_10k_smooth_unions_and_refuses_one_past_the_nesting_limit() {
    let dir = tempfile::tempdir().unwrap();
    let deep = dir.path().join("chain.json");
    std::fs::write(&deep, smooth_union_chain(10_000)).unwrap();
    let o = raymarch(&["info", s(&deep)]);
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout);
    // A smooth union a link, a transform and a sphere a sphere.
    assert!(out.contains("nodes: 30002 (10001 primitives)"), "{out}");
    assert!(out.contains("smooth_union          10000"), "{out}");
    // Each link grows its children's boxes by k = 1/128: sphere 0, inside
    // all 10 000, reaches 0.5 + 78.125; sphere 10 000 sets the right end.
    assert!(
        out.contains("bounds: [-78.625, -78.625, -78.625] .. [10000.508, 78.625, 78.625]"),
        "{out}"
    );
    // 83 334 links are 250 002 levels of nesting, past scene::MAX_DEPTH.
    let too_deep = dir.path().join("too_deep.json");
    std::fs::write(&too_deep, smooth_union_chain(83_334)).unwrap();
    let o = raymarch(&["info", s(&too_deep)]);
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("line 1, column "), "{e}");
    assert!(e.contains(": root.smooth_union.children[0].smooth_union"), "{e}");
    assert!(
        e.contains("nesting deeper than 250000 arrays and objects (the limit, scene::MAX_DEPTH)"),
        "{e}"
    );
}
