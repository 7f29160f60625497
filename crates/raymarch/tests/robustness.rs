//! Robustness of the library against hostile input (docs/robustness.md):
//! the limits (nesting depth, node count, repetition, image size, samples),
//! hostile numbers, degenerate cameras, cancellation and atomic writes.
//! Every test runs in well under a few seconds.

use raymarch::accel::AccelKind;
use raymarch::compile::CompileLimits;
use raymarch::field::CompiledSdf;
use raymarch::material::Material;
use raymarch::render::film::{write_atomic, write_bytes_atomic};
use raymarch::render::settings::{MAX_PIXELS, MAX_SAMPLES, MAX_SIDE};
use raymarch::render::{self, Film, RenderError, RenderOptions, RenderSettings};
use raymarch::scene::{self, Scene, SceneError};
use raymarch::sdf::Sdf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

const CAMERA: &str = r#""camera": {"position": [0, 0, -5], "look_at": [0, 0, 0]}"#;

/// A scene file whose root is `depth` unions nested one in the other.
fn nested_unions(depth: usize) -> String {
    let mut s = String::with_capacity(depth * 13 + 100);
    s.push_str(&format!("{{{CAMERA}, \"root\": "));
    for _ in 0..depth {
        s.push_str(r#"{"union": ["#);
    }
    s.push_str(r#"{"sphere": {"radius": 1}}"#);
    for _ in 0..depth {
        s.push_str("]}");
    }
    s.push('}');
    s
}

fn small(scene: &Scene) -> RenderSettings {
    RenderSettings {
        width: 8,
        height: 8,
        max_steps: 32,
        shadows: false,
        ao: false,
        ..scene.render
    }
}

fn render_small(scene: &Scene, accel: AccelKind) -> Film {
    let sdf = scene.compile(accel);
    let opts = RenderOptions {
        threads: 2,
        aovs: true,
        ..RenderOptions::default()
    };
    let (film, _) = render::render(scene, &sdf, &small(scene), &opts).expect("renders");
    film
}

fn assert_finite(film: &Film) {
    assert!(film.color.iter().all(|c| c.is_finite()), "a colour is not finite");
    assert!(film.normal.iter().all(|n| n.is_finite()), "a normal is not finite");
}

// ---- nesting depth -------------------------------------------------------

#[test]
fn a_file_nested_past_the_limit_is_refused_without_overflowing_the_stack() {
    // 2 levels a union: 500 000 levels, twice the limit.
    let text = nested_unions(scene::MAX_DEPTH);
    let start = Instant::now();
    let e = scene::parse(&text).unwrap_err();
    assert!(matches!(e, SceneError::Syntax(_)), "{e}");
    let m = e.to_string();
    let limit = scene::MAX_DEPTH;
    assert!(
        m.contains(&format!("nesting deeper than {limit} arrays and objects")),
        "{m}"
    );
    assert!(m.starts_with("line 1, column "), "{m}");
    assert!(m.contains("root.union[0].union[0]"), "{m}");
    assert!(m.len() < 400, "the message should not be as long as the path: {m}");
    // The same from a file.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("deep.json");
    std::fs::write(&path, &text).unwrap();
    assert_eq!(scene::load(&path).unwrap_err().to_string(), m);
    assert!(start.elapsed() < Duration::from_secs(5), "{:?}", start.elapsed());
}

#[test]
fn a_file_at_the_nesting_limit_loads_and_renders() {
    // The root object, the root node, two levels per union and the
    // sphere's parameters: 3 + 2n levels.
    let deepest = (scene::MAX_DEPTH - 3) / 2;
    let s = scene::parse(&nested_unions(deepest)).expect("at the limit");
    assert_eq!(s.tree.nodes.len(), deepest + 1);
    let e = scene::parse(&nested_unions(deepest + 1)).unwrap_err().to_string();
    assert!(e.contains("nesting deeper than"), "{e}");
    // The evaluator is a loop over the flat program with explicit stacks:
    // the deepest nest renders on the render threads' own stacks, and as
    // the sphere it holds.
    let film = render_small(&s, AccelKind::Bvh);
    assert_finite(&film);
    let sphere = scene::parse(&nested_unions(0)).expect("one sphere");
    assert_eq!(film.depth, render_small(&sphere, AccelKind::Bvh).depth);
}

#[test]
fn a_code_built_tree_of_100k_nested_unions_compiles_and_drops() {
    let mut tree = Sdf::sphere(1.0);
    for _ in 0..100_000 {
        tree = Sdf::Union(vec![tree]);
    }
    let sdf = CompiledSdf::new(&tree).expect("compiles: the compiler's stack is on the heap");
    assert_eq!(sdf.nodes.len(), 100_001);
    assert_eq!(sdf.bounds().max, glam::Vec3::ONE);
    // A lower limit is refused with the first steps of the path.
    let limits = CompileLimits {
        max_depth: 1000,
        ..CompileLimits::default()
    };
    let e = CompiledSdf::with(&tree, vec![Material::default()], AccelKind::Naive, limits).unwrap_err();
    assert_eq!(e.message, "the tree is nested deeper than 1000 levels");
    let path = raymarch::node_path::display(&e.path);
    assert!(path.starts_with("root.union[0].union[0].union[0]"), "{path}");
    assert!(e.path.len() <= 40, "{path}");
    // Dropped without recursion (Sdf's Drop takes the tree apart).
    drop(tree);
}

#[test]
fn a_code_built_tree_at_a_depth_limit_compiles_and_renders() {
    // The heaviest frames: smooth unions blending materials, under transforms.
    let depth = 512;
    let limits = CompileLimits {
        max_depth: depth,
        ..CompileLimits::default()
    };
    let mut tree = Sdf::sphere(0.5).material(1);
    let mut levels = 2;
    while levels + 2 <= depth {
        tree = Sdf::smooth_union(0.05, vec![tree, Sdf::sphere(0.01)]).translate(glam::Vec3::new(0.0, 1e-4, 0.0));
        levels += 2;
    }
    let materials = vec![Material::default(), Material::default()];
    for accel in [AccelKind::Naive, AccelKind::Bvh] {
        let sdf = CompiledSdf::with(&tree, materials.clone(), accel, limits).expect("at the limit");
        let scene = scene::parse(&format!(r#"{{{CAMERA}, "root": {{"sphere": {{"radius": 1}}}}}}"#)).unwrap();
        let settings = small(&scene);
        let (film, _) = render::render(&scene, &sdf, &settings, &RenderOptions::default()).expect("renders");
        assert_finite(&film);
        assert!(film.depth.iter().any(|d| d.is_finite()), "the sphere is hit");
    }
    // One level more is refused.
    let deeper = Sdf::Union(vec![tree]);
    let e = CompiledSdf::with(&deeper, materials, AccelKind::Naive, limits).unwrap_err();
    assert!(e.message.contains("nested deeper than 512"), "{e}");
}

// ---- node count, repetition ----------------------------------------------

#[test]
fn the_node_count_is_limited() {
    let tree = Sdf::union(
        (0..100)
            .map(|i| Sdf::sphere(0.1).translate(glam::Vec3::X * i as f32))
            .collect(),
    );
    let limits = CompileLimits {
        max_nodes: 150,
        ..CompileLimits::default()
    };
    // 1 union + 100 transforms + 100 spheres.
    let e = CompiledSdf::with(&tree, vec![Material::default()], AccelKind::Bvh, limits).unwrap_err();
    assert_eq!(e.message, "the scene has more than 150 nodes");
    assert!(CompiledSdf::with(
        &tree,
        vec![Material::default()],
        AccelKind::Bvh,
        CompileLimits::default()
    )
    .is_ok());
}

#[test]
fn repetition_counts_and_nesting_are_limited() {
    let rep = |count: Option<[u32; 3]>, child: Sdf| Sdf::Repeat {
        spacing: glam::Vec3::splat(4.0),
        count,
        child: Box::new(child),
    };
    let e = CompiledSdf::new(&rep(Some([1000, 1000, 2]), Sdf::sphere(1.0))).unwrap_err();
    assert_eq!(
        e.to_string(),
        "root.repeat.count: 2000000 copies exceed the limit of 1000000"
    );
    // Four nested 3-axis repetitions evaluate 8^4 = 4096 copies per query: allowed.
    let mut tree = Sdf::sphere(1.0);
    let mut spacing = 4.0;
    for _ in 0..4 {
        tree = Sdf::Repeat {
            spacing: glam::Vec3::splat(spacing),
            count: Some([2, 2, 2]),
            child: Box::new(tree),
        };
        spacing *= 4.0;
    }
    assert!(CompiledSdf::new(&tree).is_ok());
    let tree = Sdf::Repeat {
        spacing: glam::Vec3::splat(spacing),
        count: Some([2, 2, 2]),
        child: Box::new(tree),
    };
    let e = CompiledSdf::new(&tree).unwrap_err();
    assert_eq!(
        raymarch::node_path::display(&e.path),
        "root.repeat.child.repeat.child.repeat.child.repeat.child.repeat"
    );
    assert!(
        e.message.contains("32768 times per query, more than the limit of 4096"),
        "{e}"
    );
    // An axis with one copy has no neighbour cell and costs nothing.
    let mut flat = Sdf::sphere(1.0);
    for _ in 0..20 {
        flat = rep(Some([1, 1, 1]), flat);
    }
    assert!(CompiledSdf::new(&flat).is_ok());
}

// ---- image size and samples -----------------------------------------------

#[test]
fn image_size_and_samples_are_limited_before_any_memory_is_taken() {
    let scene = scene::parse(&format!(r#"{{{CAMERA}, "root": {{"sphere": {{"radius": 1}}}}}}"#)).unwrap();
    let sdf = scene.compile(AccelKind::Naive);
    let base = small(&scene);
    let cases = [
        (RenderSettings { width: 0, ..base }, "width"),
        (
            RenderSettings {
                width: MAX_SIDE + 1,
                ..base
            },
            "width",
        ),
        (
            RenderSettings {
                height: u32::MAX,
                ..base
            },
            "height",
        ),
        (
            RenderSettings {
                width: MAX_SIDE,
                height: (MAX_PIXELS / MAX_SIDE as u64) as u32 + 1,
                ..base
            },
            "width",
        ),
        (
            RenderSettings {
                samples: MAX_SAMPLES + 1,
                ..base
            },
            "samples",
        ),
        (RenderSettings { samples: 0, ..base }, "samples"),
        (
            RenderSettings {
                max_steps: u32::MAX,
                ..base
            },
            "max_steps",
        ),
        (
            RenderSettings {
                max_distance: f32::INFINITY,
                ..base
            },
            "max_distance",
        ),
        (
            RenderSettings {
                over_relaxation: f32::NAN,
                ..base
            },
            "over_relaxation",
        ),
        (RenderSettings { exposure: -1.0, ..base }, "exposure"),
    ];
    for (settings, field) in cases {
        let start = Instant::now();
        match render::render(&scene, &sdf, &settings, &RenderOptions::default()) {
            Err(RenderError::Settings(f, _)) => assert_eq!(f, field),
            other => panic!("{field}: {:?}", other.map(|_| ())),
        }
        assert!(start.elapsed() < Duration::from_millis(500));
    }
}

// ---- hostile numbers --------------------------------------------------------

fn with_root(root: &str) -> String {
    format!(r#"{{{CAMERA}, "lights": [{{"type": "point", "position": [0, 3, -3]}}], "root": {root}}}"#)
}

#[test]
fn numbers_at_the_bounds_load_and_render() {
    for root in [
        r#"{"sphere": {"radius": 1e6}, "translate": [0, 0, 1000000]}"#,
        r#"{"sphere": {"radius": 1e-6}}"#,
        r#"{"sphere": {"radius": 1}, "translate": [1e-30, -1e-30, 0]}"#,
        r#"{"box": {"half_size": [1, 1, 1]}, "scale": [1e-6, 1e6, 1]}"#,
        r#"{"box": {"half_size": [1, 1, 1]}, "rotate": {"euler": [1e6, -1e6, 999999]}}"#,
        r#"{"box": {"half_size": [1, 1, 1]}, "rotate": {"quaternion": [1e-5, 0, 0, 0]}}"#,
        r#"{"twist": {"rate": 1e6, "child": {"box": {"half_size": [0.5, 1, 0.5]}}}}"#,
        r#"{"bend": {"rate": -1e6, "child": {"box": {"half_size": [0.5, 1, 0.5]}}}}"#,
        r#"{"smooth_union": {"k": 1e6, "children": [{"sphere": {"radius": 1}}, {"sphere": {"radius": 1e-6}}]}}"#,
        r#"{"repeat": {"spacing": [1e-6, 0, 0], "child": {"sphere": {"radius": 1e-6}, "scale": 0.4}}}"#,
        r#"{"plane": {"normal": [1e-6, 1, 0], "offset": -1e6}}"#,
        r#"{"capsule": {"a": [-1e6, 0, 0], "b": [1e6, 0, 0], "radius": 1e-6}}"#,
    ] {
        let s = scene::parse(&with_root(root)).unwrap_or_else(|e| panic!("{root}: {e}"));
        for accel in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Kdtree] {
            assert_finite(&render_small(&s, accel));
        }
    }
}

#[test]
fn hostile_numbers_are_refused_with_their_path() {
    for (root, path, message) in [
        (
            r#"{"sphere": {"radius": 1}, "translate": [0, 1e30, 0]}"#,
            "root.translate[1]",
            "1e30 is out of range",
        ),
        (
            r#"{"sphere": {"radius": 1e-30}}"#,
            "root.sphere.radius",
            "1e-30 is too small",
        ),
        (
            r#"{"sphere": {"radius": 1}, "scale": [1, 1, 1e-7]}"#,
            "root.scale[2]",
            "1e-7 is too small",
        ),
        (
            r#"{"sphere": {"radius": 1e999}}"#,
            "root.sphere.radius",
            "number is out of range",
        ),
        (
            r#"{"sphere": {"radius": 1}, "rotate": {"quaternion": [0, 0, 0, 0]}}"#,
            "root.rotate.quaternion",
            "zero quaternion",
        ),
        (
            r#"{"sphere": {"radius": 1}, "rotate": {"axis": [0, 1e-9, 0], "degrees": 3}}"#,
            "root.rotate.axis",
            "zero vector",
        ),
        (
            r#"{"plane": {"normal": [0, 0, 0]}}"#,
            "root.plane.normal",
            "zero vector",
        ),
    ] {
        let e = scene::parse(&with_root(root)).unwrap_err();
        assert_eq!(e.path(), Some(path), "{root}: {e}");
        assert!(e.to_string().contains(message), "{root}: {e}");
        assert!(e.line_col().is_some(), "{root}: {e}");
    }
}

// ---- degenerate cameras -------------------------------------------------------

#[test]
fn a_camera_inside_an_object_renders() {
    for root in [
        r#"{"sphere": {"radius": 2}}"#,
        r#"{"box": {"half_size": [1e6, 1e6, 1e6]}}"#,
        r#"{"onion": 0.1, "sphere": {"radius": 1}}"#,
        r#"{"triangle": {"a": [-1, -1, 0], "b": [1, -1, 0], "c": [0, 1, 0]}}"#,
    ] {
        let text = format!(r#"{{"camera": {{"position": [0, 0, 0], "look_at": [0, 0, 1]}}, "root": {root}}}"#);
        let s = scene::parse(&text).unwrap_or_else(|e| panic!("{root}: {e}"));
        let mut full = s.clone();
        full.render.shadows = true;
        full.render.ao = true;
        for accel in [AccelKind::Naive, AccelKind::Kdtree] {
            assert_finite(&render_small(&full, accel));
        }
    }
}

#[test]
fn a_camera_along_its_up_vector_is_refused_and_one_nearly_along_it_renders() {
    let cam = |pos: &str, up: &str| {
        format!(
            r#"{{"camera": {{"position": {pos}, "look_at": [0, 0, 0], "up": {up}}}, "root": {{"sphere": {{"radius": 1}}}}}}"#
        )
    };
    for (pos, up) in [
        ("[0, 5, 0]", "[0, 1, 0]"),
        ("[0, -5, 0]", "[0, 1, 0]"),
        ("[0, 0, -5]", "[0, 0, 1e-7]"),
    ] {
        let e = scene::parse(&cam(pos, up)).unwrap_err();
        assert_eq!(e.path(), Some("camera.up"), "{e}");
    }
    for (pos, up) in [
        ("[0, 5, 0.01]", "[0, 1, 0]"),
        ("[1e6, 1e6, 1e6]", "[0, 1, 0]"),
        ("[0, 0, -5]", "[1e-6, 1e-6, 0]"),
    ] {
        let s = scene::parse(&cam(pos, up)).unwrap_or_else(|e| panic!("{pos} {up}: {e}"));
        assert_finite(&render_small(&s, AccelKind::Bvh));
    }
    // A camera built in code is checked by the renderer too.
    let mut s = scene::parse(&cam("[0, 0, -5]", "[0, 1, 0]")).unwrap();
    s.camera.up = glam::Vec3::new(0.0, 0.0, 1.0);
    let sdf = s.compile(AccelKind::Naive);
    assert!(matches!(
        render::render(&s, &sdf, &small(&s), &RenderOptions::default()),
        Err(RenderError::Camera("up", _))
    ));
}

// ---- cancellation -------------------------------------------------------------

#[test]
fn a_cancelled_render_stops_within_a_pixel() {
    // One 16×16 tile of 1024 samples: minutes of work, cancelled after 100 ms.
    let s = scene::parse(raymarch::scenes::SHOWCASE).unwrap();
    let sdf = s.compile(AccelKind::Bvh);
    let settings = RenderSettings {
        width: 16,
        height: 16,
        samples: MAX_SAMPLES,
        ..s.render
    };
    let cancel = AtomicBool::new(false);
    let opts = RenderOptions {
        threads: 1,
        cancel: Some(&cancel),
        ..RenderOptions::default()
    };
    let start = Instant::now();
    let r = std::thread::scope(|scope| {
        scope.spawn(|| {
            std::thread::sleep(Duration::from_millis(100));
            cancel.store(true, Ordering::SeqCst);
        });
        render::render(&s, &sdf, &settings, &opts)
    });
    assert!(matches!(r, Err(RenderError::Cancelled)));
    assert!(start.elapsed() < Duration::from_secs(3), "took {:?}", start.elapsed());
}

// ---- files ----------------------------------------------------------------------

#[test]
fn a_failed_write_leaves_the_old_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("image.png");
    std::fs::write(&out, b"old bytes").unwrap();
    let e = write_atomic(&out, |tmp| {
        std::fs::write(tmp, b"half of a new fi")?;
        Err("the disk is full".into())
    })
    .unwrap_err();
    assert!(e.to_string().contains("the disk is full"), "{e}");
    assert_eq!(std::fs::read(&out).unwrap(), b"old bytes");
    let names: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names, ["image.png"]);
    // Into a directory that does not exist: refused, and not created.
    let missing = dir.path().join("no/such/dir/x.json");
    assert!(write_bytes_atomic(&missing, b"{}").is_err());
    assert!(!dir.path().join("no").exists());
    // Over a directory: refused, the directory is left alone.
    std::fs::create_dir(dir.path().join("d")).unwrap();
    assert!(write_bytes_atomic(&dir.path().join("d"), b"{}").is_err());
    assert!(dir.path().join("d").is_dir());
}

#[test]
fn unreadable_and_oversized_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    assert!(matches!(scene::load(dir.path()), Err(SceneError::Io { .. })));
    assert!(matches!(
        scene::load(&dir.path().join("missing.json")),
        Err(SceneError::Io { .. })
    ));
    // A sparse file one byte over the limit: refused before it is read.
    let big = dir.path().join("big.json");
    std::fs::File::create(&big)
        .unwrap()
        .set_len(scene::MAX_FILE_BYTES + 1)
        .unwrap();
    assert!(matches!(scene::load(&big), Err(SceneError::TooLarge { .. })));
    // Not UTF-8: an error at the first bad byte.
    let bad = dir.path().join("bad.json");
    std::fs::write(&bad, b"{\n  \"camera\": \xff}").unwrap();
    let e = scene::load(&bad).unwrap_err();
    assert_eq!(e.to_string(), "line 2, column 13: the file is not valid UTF-8");
}

#[test]
fn the_bad_scenes_corpus_has_at_least_50_files() {
    // Each is checked against its expected error by tests/bad_scenes.rs.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes");
    let n = std::fs::read_dir(dir)
        .unwrap()
        .filter(|e| e.as_ref().unwrap().path().extension().is_some_and(|x| x == "json"))
        .count();
    assert!(n >= 50, "only {n} bad scenes");
}
