//! Unit tests of the scene file: parsing, rotations, transforms, materials,
//! the schema and the limits. Tolerances: 1e-5 on unit-sized values.

use super::*;
use crate::accel::Counters;
use crate::sdf::{Shape, Transform};
use glam::{Quat, Vec3};

const ISSUE_EXAMPLE: &str = r#"{
  "camera": {"position": [0, 1.5, -5], "look_at": [0, 0.5, 0], "up": [0, 1, 0], "fov_y": 40},
  "lights": [
    {"type": "directional", "direction": [-1, -2, 1], "color": [1, 1, 1], "intensity": 1.0, "softness": 16},
    {"type": "point", "position": [2, 4, -2], "color": [1, 0.9, 0.8], "intensity": 20}
  ],
  "materials": {"red": {"color": [0.8, 0.1, 0.1], "roughness": 0.4}},
  "render": {"width": 640, "height": 360, "samples": 1, "max_steps": 256, "max_distance": 100, "shadows": true, "ao": true},
  "root": {"union": [
    {"sphere": {"radius": 1.0}, "translate": [0, 1, 0], "material": "red"},
    {"box": {"half_size": [0.5, 0.5, 0.5]}, "translate": [2, 0.5, 0], "rotate": {"axis": [0, 1, 0], "degrees": 30}},
    {"smooth_union": {"k": 0.3, "children": [{"sphere": {"radius": 0.6}}, {"torus": {"major": 0.8, "minor": 0.2}, "translate": [0, 0.3, 0]}]}},
    {"subtract": [{"box": {"half_size": [1, 1, 1]}}, {"cylinder": {"radius": 0.4, "half_height": 2}}], "translate": [-3, 1, 0]},
    {"plane": {"normal": [0, 1, 0], "offset": 0}}
  ]}
}"#;

const CAMERA: &str = r#""camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]}"#;

/// A scene with `root` as its root node and `extra` top-level members.
fn scene_with(root: &str, extra: &str) -> String {
    format!("{{{CAMERA}, {extra}\"root\": {root}}}")
}

fn root_of(root: &str) -> Sdf {
    parse(&scene_with(root, "")).unwrap().root
}

fn close(a: Quat, b: Quat) -> bool {
    // q and -q are the same rotation.
    a.abs_diff_eq(b, 1e-5) || a.abs_diff_eq(-b, 1e-5)
}

fn rotation_of(rotate: &str) -> Quat {
    match root_of(&format!(r#"{{"sphere": {{"radius": 1}}, "rotate": {rotate}}}"#)) {
        Sdf::Transform(t, _) => t.rotation,
        other => panic!("expected a transform, got {other:?}"),
    }
}

#[test]
fn the_issue_example_parses() {
    let s = parse(ISSUE_EXAMPLE).unwrap();
    assert_eq!(s.lights.len(), 2);
    assert_eq!(s.material_names, ["default", "red"]);
    assert_eq!(s.materials().len(), 2);
    assert_eq!(s.materials()[1].color, Vec3::new(0.8, 0.1, 0.1));
    assert_eq!(s.render.width, 640);
    assert_eq!(s.camera.fov_y, 40.0);
    let Sdf::Union(children) = &s.root else {
        panic!("root is not a union: {:?}", s.root)
    };
    assert_eq!(children.len(), 5);
    // translate wraps material wraps the sphere.
    let Sdf::Transform(t, inner) = &children[0] else {
        panic!("{:?}", children[0])
    };
    assert_eq!(t.translation, Vec3::Y);
    assert!(matches!(&**inner, Sdf::Material(1, c) if **c == Sdf::sphere(1.0)));
    assert!(matches!(children[2], Sdf::SmoothUnion { k, .. } if k == 0.3));
    assert!(matches!(children[4], Sdf::Shape(Shape::Plane(_))));
    let compiled = s.compile(AccelKind::Bvh);
    let d = compiled.distance(Vec3::new(0.0, 3.0, 0.0), &mut Counters::default());
    assert!((d - 1.0).abs() < 1e-5, "{d}");
}

#[test]
fn the_reference_scene_parses() {
    let text = include_str!("../../../../scenes/showcase.json");
    if let Err(e) = parse(text) {
        panic!("scenes/showcase.json: {e}");
    }
}

#[test]
fn axis_angle_rotation() {
    let q = rotation_of(r#"{"axis": [0, 2, 0], "degrees": 90}"#);
    assert!(close(q, Quat::from_rotation_y(std::f32::consts::FRAC_PI_2)));
    // Right-handed: +90° about Y takes +Z to +X.
    assert!((q * Vec3::Z).abs_diff_eq(Vec3::X, 1e-5));
}

#[test]
fn euler_rotation_is_x_then_y_then_z_about_world_axes() {
    let q = rotation_of(r#"{"euler": [90, 0, 0]}"#);
    assert!(close(q, Quat::from_rotation_x(std::f32::consts::FRAC_PI_2)));
    let q = rotation_of(r#"{"euler": [30, 45, 60]}"#);
    let (x, y, z) = (30f32.to_radians(), 45f32.to_radians(), 60f32.to_radians());
    let v = Vec3::new(0.3, -0.5, 0.8);
    // R = Rz·Ry·Rx: X is applied first.
    let expected = Quat::from_rotation_z(z) * (Quat::from_rotation_y(y) * (Quat::from_rotation_x(x) * v));
    assert!((q * v).abs_diff_eq(expected, 1e-5));
    // X then Y: +90° about X takes +Y to +Z, then +90° about Y takes +Z to +X.
    let q = rotation_of(r#"{"euler": [90, 90, 0]}"#);
    assert!((q * Vec3::Y).abs_diff_eq(Vec3::X, 1e-5));
}

#[test]
fn quaternion_rotation_is_xyzw_and_normalized() {
    let h = std::f32::consts::FRAC_1_SQRT_2;
    let q = rotation_of(&format!(r#"{{"quaternion": [0, {h}, 0, {h}]}}"#));
    assert!(close(q, Quat::from_rotation_y(std::f32::consts::FRAC_PI_2)));
    let q = rotation_of(r#"{"quaternion": [0, 0, 3, 3]}"#);
    assert!(close(q, Quat::from_rotation_z(std::f32::consts::FRAC_PI_2)));
}

#[test]
fn transform_is_translate_rotate_scale() {
    let root = root_of(
        r#"{"sphere": {"radius": 1}, "translate": [5, 0, 0], "rotate": {"axis": [0, 0, 1], "degrees": 90}, "scale": [2, 1, 1]}"#,
    );
    let Sdf::Transform(t, child) = &root else {
        panic!("{root:?}")
    };
    assert_eq!(**child, Sdf::sphere(1.0));
    // Scale (1,0,0) to (2,0,0), rotate to (0,2,0), translate to (5,2,0).
    assert!(t.to_world(Vec3::X).abs_diff_eq(Vec3::new(5.0, 2.0, 0.0), 1e-5));
    // A uniform number scales every axis.
    let Sdf::Transform(t, _) = root_of(r#"{"sphere": {"radius": 1}, "scale": 3}"#) else {
        panic!()
    };
    assert_eq!(
        t,
        Transform {
            scale: Vec3::splat(3.0),
            ..Transform::default()
        }
    );
}

#[test]
fn modifiers_lower_as_shape_round_onion_material_transform() {
    let s = parse(&scene_with(
        r#"{"sphere": {"radius": 1}, "onion": 0.1, "round": 0.2, "material": "red", "translate": [1, 2, 3]}"#,
        r#""materials": {"red": {"color": [1, 0, 0]}}, "#,
    ))
    .unwrap();
    let expected = Sdf::Transform(
        Transform::translate(Vec3::new(1.0, 2.0, 3.0)),
        Box::new(Sdf::Material(
            1,
            Box::new(Sdf::Onion(0.1, Box::new(Sdf::Round(0.2, Box::new(Sdf::sphere(1.0)))))),
        )),
    );
    assert_eq!(s.root, expected);
}

#[test]
fn materials_are_inherited_and_children_keep_their_own() {
    let s = parse(&scene_with(
        r#"{"union": [
            {"sphere": {"radius": 1}, "material": "blue"},
            {"box": {"half_size": [1, 1, 1]}, "translate": [4, 0, 0]}
        ], "material": "red"}"#,
        r#""materials": {"red": {"color": [1, 0, 0]}, "blue": {"color": [0, 0, 1]}}, "#,
    ))
    .unwrap();
    assert_eq!(s.material_names, ["default", "red", "blue"]);
    let Sdf::Material(1, u) = &s.root else {
        panic!("{:?}", s.root)
    };
    let Sdf::Union(c) = &**u else { panic!() };
    assert!(matches!(&c[0], Sdf::Material(2, _)));
    assert!(matches!(&c[1], Sdf::Transform(..)));

    let compiled = s.compile(AccelKind::Naive);
    let mut counters = Counters::default();
    let (_, near_sphere) = compiled.surface(Vec3::new(0.0, 1.01, 0.0), &mut counters);
    assert_eq!(near_sphere.material.color, Vec3::Z);
    let (_, near_box) = compiled.surface(Vec3::new(4.0, 1.01, 0.0), &mut counters);
    assert_eq!(near_box.material.color, Vec3::X);
}

#[test]
fn a_material_named_default_replaces_the_default() {
    let s = parse(&scene_with(
        r#"{"sphere": {"radius": 1}, "material": "default"}"#,
        r#""materials": {"shiny": {"metallic": 1}, "default": {"color": [0, 1, 0]}}, "#,
    ))
    .unwrap();
    assert_eq!(s.material_names, ["default", "shiny"]);
    assert_eq!(s.materials()[0].color, Vec3::Y);
    assert_eq!(s.materials()[1].metallic, 1.0);
    assert_eq!(s.root, Sdf::Material(0, Box::new(Sdf::sphere(1.0))));
    // Without one, index 0 is the built-in default.
    let s = parse(&scene_with(r#"{"sphere": {"radius": 1}}"#, "")).unwrap();
    assert_eq!(s.materials(), [crate::material::Material::default()]);
}

#[test]
fn every_shape_key_is_the_shapes_own_key() {
    let shapes = [
        ("plane", r#"{"normal": [0, 1, 0]}"#),
        ("sphere", r#"{"radius": 1}"#),
        ("box", r#"{"half_size": [1, 1, 1]}"#),
        ("round_box", r#"{"half_size": [1, 1, 1], "radius": 0.1}"#),
        ("box_frame", r#"{"half_size": [1, 1, 1], "thickness": 0.1}"#),
        ("torus", r#"{"major": 1, "minor": 0.2}"#),
        ("capped_torus", r#"{"major": 1, "minor": 0.2, "angle": 90}"#),
        ("link", r#"{"half_length": 0.5, "major": 1, "minor": 0.2}"#),
        ("cylinder", r#"{"radius": 1, "half_height": 1}"#),
        ("infinite_cylinder", r#"{"radius": 1}"#),
        ("capsule", r#"{"a": [0, 0, 0], "b": [0, 1, 0], "radius": 0.2}"#),
        (
            "capped_cone",
            r#"{"half_height": 1, "bottom_radius": 1, "top_radius": 0.5}"#,
        ),
        (
            "round_cone",
            r#"{"bottom_radius": 0.5, "top_radius": 0.2, "height": 1}"#,
        ),
        ("pyramid", r#"{"height": 1}"#),
        ("octahedron", r#"{"size": 1}"#),
        ("hex_prism", r#"{"radius": 1, "half_length": 1}"#),
        ("tri_prism", r#"{"half_side": 1, "half_length": 1}"#),
        ("ellipsoid", r#"{"radii": [1, 2, 3]}"#),
        ("triangle", r#"{"a": [0, 0, 0], "b": [1, 0, 0], "c": [0, 1, 0]}"#),
        (
            "quad",
            r#"{"a": [0, 0, 0], "b": [1, 0, 0], "c": [1, 1, 0], "d": [0, 1, 0]}"#,
        ),
        ("cut_sphere", r#"{"radius": 1, "cut": 0.5}"#),
        ("vesica", r#"{"a": [0, -1, 0], "b": [0, 1, 0], "width": 0.4}"#),
    ];
    assert_eq!(shapes.len(), SHAPE_KEYS.len());
    for ((key, params), listed) in shapes.iter().zip(SHAPE_KEYS) {
        assert_eq!(key, listed);
        match root_of(&format!("{{\"{key}\": {params}}}")) {
            Sdf::Shape(s) => assert_eq!(s.key(), *key),
            other => panic!("{key}: {other:?}"),
        }
    }
}

#[test]
fn every_operator_parses() {
    let leaf = r#"{"sphere": {"radius": 0.2}}"#;
    let ops = [
        format!(r#"{{"union": [{leaf}, {leaf}]}}"#),
        format!(r#"{{"intersect": [{leaf}]}}"#),
        format!(r#"{{"subtract": [{leaf}, {leaf}]}}"#),
        format!(r#"{{"xor": [{leaf}, {leaf}]}}"#),
        format!(r#"{{"smooth_union": {{"k": 0.1, "children": [{leaf}]}}}}"#),
        format!(r#"{{"smooth_intersect": {{"k": 0.1, "blend": "cubic", "children": [{leaf}]}}}}"#),
        format!(r#"{{"smooth_subtract": {{"k": 0.1, "children": [{leaf}, {leaf}]}}}}"#),
        format!(r#"{{"elongate": {{"size": [1, 0, 0], "child": {leaf}}}}}"#),
        format!(r#"{{"mirror": {{"axes": "xz", "child": {leaf}}}}}"#),
        format!(r#"{{"mirror": {{"axes": [true, false, true], "child": {leaf}}}}}"#),
        format!(r#"{{"repeat": {{"spacing": [1, 0, 1], "count": [3, 1, 3], "child": {leaf}}}}}"#),
        format!(r#"{{"repeat": {{"spacing": [1, 1, 1], "child": {leaf}}}}}"#),
        format!(r#"{{"twist": {{"rate": 1, "child": {leaf}}}}}"#),
        format!(r#"{{"bend": {{"rate": -1, "child": {leaf}}}}}"#),
    ];
    let keys: Vec<&str> = ops.iter().map(|op| root_of(op).key()).collect();
    assert_eq!(
        keys,
        [
            "union",
            "intersect",
            "subtract",
            "xor",
            "smooth_union",
            "smooth_intersect",
            "smooth_subtract",
            "elongate",
            "mirror",
            "mirror",
            "repeat",
            "repeat",
            "twist",
            "bend"
        ]
    );
    assert!(matches!(root_of(&ops[9]), Sdf::Mirror([true, false, true], _)));
    assert!(matches!(root_of(&ops[8]), Sdf::Mirror([true, false, true], _)));
    let blend = root_of(&ops[5]);
    assert!(matches!(
        blend,
        Sdf::SmoothIntersect {
            blend: crate::sdf::Blend::Cubic,
            ..
        }
    ));
}

#[test]
fn a_scene_file_round_trips_through_json() {
    let file: SceneFile = ISSUE_EXAMPLE.parse().unwrap();
    let text = serde_json::to_string_pretty(&file).unwrap();
    let again: SceneFile = text.parse().unwrap();
    assert_eq!(file, again);
    assert_eq!(file.to_scene().unwrap().root, parse(ISSUE_EXAMPLE).unwrap().root);
}

#[test]
fn semantic_errors_have_a_path_and_a_location() {
    let text = scene_with(
        "{\"union\": [\n  {\"sphere\": {\"radius\": 1}},\n  {\"box\": {\"half_size\": [1, 0, 1]}}\n]}",
        "",
    );
    let e = parse(&text).unwrap_err();
    assert!(matches!(e, SceneError::Invalid(_)), "{e:?}");
    assert_eq!(e.path(), Some("root.union[1].box.half_size"));
    assert_eq!(e.line_col(), Some((3, 25)));
    assert_eq!(
        e.to_string(),
        "line 3, column 25: root.union[1].box.half_size: every component must be > 0, got [1, 0, 1]"
    );
    // Without the text, the same error has only the path.
    let file: SceneFile = text.parse().unwrap();
    let e = file.to_scene().unwrap_err();
    assert_eq!(e.location(), None);
    assert_eq!(e.path(), Some("root.union[1].box.half_size"));
}

#[test]
fn compile_errors_are_located_too() {
    let text = scene_with(
        r#"{"repeat": {"spacing": [1, 1, 1], "child": {"sphere": {"radius": 2}}}}"#,
        "",
    );
    let e = parse(&text).unwrap_err();
    assert_eq!(e.path(), Some("root.repeat.spacing"));
    let at = text.find("[1, 1, 1]").unwrap();
    assert_eq!(e.line_col(), Some((1, at + 1)));
}

#[test]
fn a_byte_order_mark_is_ignored() {
    let text = format!("\u{feff}{}", scene_with(r#"{"sphere": {"radius": 1}}"#, ""));
    assert!(parse(&text).is_ok());
}

#[test]
fn nesting_to_the_limit_works_and_beyond_it_is_an_error() {
    let nest = |n: usize| {
        scene_with(
            &format!(
                "{}{{\"sphere\": {{\"radius\": 1}}}}{}",
                "{\"union\": [".repeat(n),
                "]}".repeat(n)
            ),
            "",
        )
    };
    // Levels: the file, root, and two per union; the sphere takes two more.
    let deepest = (MAX_DEPTH - 4) / 2;
    let s = parse(&nest(deepest)).unwrap();
    assert_eq!(s.tree.nodes.len(), deepest + 1);
    s.compile(AccelKind::Bvh);
    let e = parse(&nest(deepest + 1)).unwrap_err();
    assert!(matches!(e, SceneError::Syntax(_)), "{e}");
    assert!(
        e.to_string()
            .contains(&format!("nesting deeper than {MAX_DEPTH} arrays and objects")),
        "{e}"
    );
    // Far deeper input is refused the same way, on the text, before parsing.
    let e = parse(&nest(1_000_000)).unwrap_err();
    assert!(e.to_string().contains("(the limit, scene::MAX_DEPTH)"), "{e}");
    assert!(e.location().is_some());
}

#[test]
fn load_reads_files_and_reports_io_errors() {
    let dir = tempfile::tempdir().unwrap();
    let good = dir.path().join("good.json");
    std::fs::write(&good, ISSUE_EXAMPLE).unwrap();
    assert_eq!(load(&good).unwrap().lights.len(), 2);

    let missing = dir.path().join("missing.json");
    let e = load(&missing).unwrap_err();
    assert!(matches!(e, SceneError::Io { .. }));
    assert!(e.to_string().starts_with("cannot read "), "{e}");

    let latin1 = dir.path().join("latin1.json");
    std::fs::write(&latin1, b"{\n  \"camera\": \"caf\xe9\"}").unwrap();
    let e = load(&latin1).unwrap_err();
    assert_eq!(e.to_string(), "line 2, column 17: the file is not valid UTF-8");

    // A sparse file: its size is refused before anything is read.
    let huge = dir.path().join("huge.json");
    std::fs::File::create(&huge)
        .unwrap()
        .set_len(MAX_FILE_BYTES + 1)
        .unwrap();
    assert!(matches!(load(&huge).unwrap_err(), SceneError::TooLarge { .. }));
}

#[test]
fn the_schema_says_one_key_per_node() {
    let s = schema();
    let node = &s["$defs"]["Node"];
    let one_of = node["oneOf"].as_array().unwrap();
    assert_eq!(one_of.len(), SHAPE_KEYS.len() + OPERATOR_KEYS.len());
    let props = node["properties"].as_object().unwrap();
    for alt in one_of {
        let key = alt["required"][0].as_str().unwrap();
        assert!(props.contains_key(key), "{key}");
    }
    for key in ["translate", "rotate", "scale", "material", "round", "onion"] {
        assert!(props.contains_key(key), "{key}");
    }
    let mut keys: Vec<&str> = props.keys().map(String::as_str).collect();
    let mut all = NODE_KEYS.to_vec();
    keys.sort();
    all.sort();
    assert_eq!(keys, all);
    // The op table's modifiers (`round`, `onion`) are modifier keys.
    for o in crate::op::table().filter(|o| o.kind == crate::op::Kind::Modifier) {
        assert!(MODIFIER_KEYS.contains(&o.key), "{}", o.key);
    }
    assert_eq!(node["additionalProperties"], false);
    // Node keys are never null.
    assert!(!node.to_string().contains("\"null\""), "{node}");
    assert_eq!(props["translate"]["type"], "array");
    assert_eq!(s["required"], serde_json::json!(["camera", "root"]));
    // f32 defaults are written as spelled.
    assert_eq!(
        s["properties"]["environment"]["default"]["horizon"],
        serde_json::json!([0.75, 0.82, 0.95])
    );
}
