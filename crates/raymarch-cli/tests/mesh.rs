//! End-to-end tests of `raymarch mesh`: every format written, the exit codes
//! of bad input, an unbounded scene's warning, and the mesh rendered back.

mod common;
use common::{raymarch, stderr};

use std::path::Path;

fn write_scene(dir: &Path, root: &str) -> String {
    let path = dir.join("scene.json");
    let text = format!(
        r#"{{"camera": {{"position": [0, 1.5, -4], "look_at": [0, 0, 0]}}, "render": {{"width": 48, "height": 32}}, "root": {root}}}"#
    );
    std::fs::write(&path, text).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn meshes_a_scene_in_every_format() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(
        dir.path(),
        r#"{"subtract": [{"box": {"half_size": [1, 0.6, 0.8]}}, {"cylinder": {"radius": 0.3, "half_height": 2}}]}"#,
    );
    for ext in ["glb", "gltf", "obj", "stl", "ply"] {
        let out = dir.path().join(format!("m.{ext}"));
        let o = raymarch(&[
            "mesh",
            &scene,
            "-o",
            out.to_str().unwrap(),
            "--resolution",
            "32",
            "--check",
        ]);
        assert!(o.status.success(), "{ext}: {}", stderr(&o));
        assert!(stderr(&o).contains("watertight and manifold"), "{}", stderr(&o));
        assert!(std::fs::metadata(&out).unwrap().len() > 1000, "{ext}");
    }
    // Nothing but the outputs and the scene: every file was written atomically.
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 6);
}

#[test]
fn the_exported_mesh_renders_back() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), r#"{"torus": {"major": 1, "minor": 0.3}}"#);
    let out = dir.path().join("torus.glb");
    let o = raymarch(&[
        "mesh",
        &scene,
        "-o",
        out.to_str().unwrap(),
        "--resolution",
        "48",
        "--quiet",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(o.stderr.is_empty(), "{}", stderr(&o));
    let back = write_scene(dir.path(), r#"{"mesh": {"path": "torus.glb"}}"#);
    let png = dir.path().join("back.png");
    let o = raymarch(&[
        "render",
        &back,
        "-o",
        png.to_str().unwrap(),
        "--quiet",
        "--backend",
        "cpu",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        !stderr(&o).contains("warning"),
        "the mesh loaded as open: {}",
        stderr(&o)
    );
}

#[test]
fn bad_input_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(dir.path(), r#"{"sphere": {"radius": 1}}"#);
    let out = dir.path().join("m.obj");
    let out = out.to_str().unwrap();
    for args in [
        vec!["mesh", &scene, "-o", "m.fbx"],
        vec!["mesh", &scene, "-o", out, "--resolution", "4"],
        vec!["mesh", &scene, "-o", out, "--cell", "0"],
        vec!["mesh", &scene, "-o", out, "--bounds", "1,1,1,0,0,0"],
        vec!["mesh", &scene, "-o", "/no/such/dir/m.obj"],
        vec!["mesh", "/no/such/scene.json", "-o", out],
    ] {
        let o = raymarch(&args);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {}", stderr(&o));
    }
    // clap's own refusals (two resolutions, six numbers) exit 2 too.
    let o = raymarch(&["mesh", &scene, "-o", out, "--resolution", "16", "--cell", "0.1"]);
    assert_eq!(o.status.code(), Some(2));
    let o = raymarch(&["mesh", &scene, "-o", out, "--bounds", "1,2,3"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(!Path::new(out).exists());
}

#[test]
fn an_unbounded_scene_is_clipped_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let scene = write_scene(
        dir.path(),
        r#"{"union": [{"sphere": {"radius": 0.5}, "translate": [0, 0.5, 0]}, {"plane": {"normal": [0, 1, 0], "offset": 0}}]}"#,
    );
    let out = dir.path().join("m.stl");
    let o = raymarch(&[
        "mesh",
        &scene,
        "-o",
        out.to_str().unwrap(),
        "--resolution",
        "16",
        "--check",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("warning: the scene is unbounded"), "{}", stderr(&o));
    let bare = write_scene(dir.path(), r#"{"plane": {"normal": [0, 1, 0], "offset": 0}}"#);
    let o = raymarch(&["mesh", &bare, "-o", out.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = raymarch(&[
        "mesh",
        &bare,
        "-o",
        out.to_str().unwrap(),
        "--bounds",
        "-1,-1,-1,1,1,1",
        "--check",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn time_poses_an_animated_scene() {
    let dir = tempfile::tempdir().unwrap();
    let scene = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes/animated.json");
    let mesh_at = |t: &str| {
        let out = dir.path().join(format!("t{t}.stl"));
        let o = raymarch(&[
            "mesh",
            scene.to_str().unwrap(),
            "-o",
            out.to_str().unwrap(),
            "--resolution",
            "24",
            "--time",
            t,
            "--quiet",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        std::fs::read(out).unwrap()
    };
    assert_ne!(mesh_at("0"), mesh_at("0.5"), "the mesh does not move with --time");
    assert_eq!(mesh_at("0.5"), mesh_at("0.5"), "meshing is not deterministic");
}

#[test]
fn every_accelerator_gives_the_same_mesh() {
    // The default evaluates the cells' pruned programs, which give the full
    // program's value bit for bit: the same file as the BVH's and naive's.
    let dir = tempfile::tempdir().unwrap();
    let spheres: Vec<String> = (0..12)
        .map(|i| {
            let a = i as f32 * 0.52;
            format!(
                r#"{{"sphere": {{"radius": 0.3}}, "translate": [{:.3}, {:.3}, {:.3}]}}"#,
                1.2 * a.cos(),
                0.3 * (2.0 * a).sin(),
                1.2 * a.sin()
            )
        })
        .collect();
    let root = format!(
        r#"{{"subtract": [{{"smooth_union": {{"k": 0.2, "children": [{}]}}}}, {{"box": {{"half_size": [0.5, 2, 0.5]}}}}]}}"#,
        spheres.join(", ")
    );
    let scene = write_scene(dir.path(), &root);
    let mut files = Vec::new();
    for accel in [None, Some("bvh"), Some("naive")] {
        let out = dir.path().join(format!("m-{}.ply", accel.unwrap_or("default")));
        let mut args = vec![
            "mesh",
            &scene,
            "-o",
            out.to_str().unwrap(),
            "--resolution",
            "40",
            "--quiet",
        ];
        if let Some(a) = accel {
            args.extend(["--accel", a]);
        }
        let o = raymarch(&args);
        assert!(o.status.success(), "{accel:?}: {}", stderr(&o));
        files.push(std::fs::read(&out).unwrap());
    }
    assert!(files[0].len() > 10_000);
    assert!(files[0] == files[1] && files[1] == files[2], "the meshes differ");
}
