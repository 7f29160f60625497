//! Errors instead of panics: buffers over the device's limits, scenes
//! deeper than the shader's stacks, unsupported accelerators, corrupt
//! compiled scenes and invalid settings.

mod common;

use common::gpu;
use raymarch::accel::AccelKind;
use raymarch::generate::{generate, Family};
use raymarch_gpu::{GpuError, GpuOptions, GpuRenderer};
use serde_json::json;

fn skip() -> bool {
    gpu().is_none()
}

#[test]
fn a_scene_over_the_buffer_limit_names_the_buffer_and_the_limit() {
    if skip() {
        return;
    }
    let limit = 64 << 10;
    let mut g = GpuRenderer::with_options(&GpuOptions {
        max_buffer_bytes: Some(limit),
        ..Default::default()
    })
    .unwrap();
    assert_eq!(g.limits().max_storage_buffer_binding_size, limit);
    // 2000 objects: about 4000 nodes of 112 bytes.
    let scene = raymarch::scene::parse(&generate(Family::Random, 2000, 1)).unwrap();
    let sdf = scene.compile(AccelKind::Bvh);
    let mut s = scene.render;
    (s.width, s.height) = (16, 9);
    match g.render(&scene, &sdf, &s, false) {
        Err(e @ GpuError::BufferLimit { buffer: "nodes", .. }) => {
            let msg = e.to_string();
            assert!(msg.contains("nodes") && msg.contains(&limit.to_string()), "{msg}");
            eprintln!("{msg}");
        }
        Err(e) => panic!("expected the nodes buffer limit, got {e}"),
        Ok(_) => panic!("expected the nodes buffer limit, the render succeeded"),
    }
}

fn nested(levels: usize, key: &str) -> serde_json::Value {
    let mut n = json!({"sphere": {"radius": 1.0}});
    for _ in 0..levels {
        n = if key == "smooth_union" {
            json!({"smooth_union": {"k": 0.1, "children": [n, {"sphere": {"radius": 0.5}, "translate": [1, 0, 0]}]}})
        } else {
            json!({key: [n]})
        };
    }
    n
}

fn scene_of(root: serde_json::Value) -> raymarch::scene::Scene {
    raymarch::scene::parse(&json!({"camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]}, "root": root}).to_string())
        .unwrap()
}

#[test]
fn a_scene_deeper_than_the_stacks_is_refused_before_upload() {
    let Some(mut g) = gpu() else { return };
    let limits = g.stack_limits();
    let mut s = raymarch::render::RenderSettings::default();
    (s.width, s.height) = (8, 8);
    for (key, levels, what) in [
        ("union", limits.depth as usize + 2, "operator nesting"),
        ("smooth_union", limits.blend_slots as usize + 1, "smooth unions"),
    ] {
        let scene = scene_of(nested(levels, key));
        let sdf = scene.compile(AccelKind::Naive);
        match g.render(&scene, &sdf, &s, false) {
            Err(e @ GpuError::TooDeep { .. }) => {
                assert!(e.to_string().contains(what), "{e}");
                eprintln!("{e}");
            }
            Err(e) => panic!("{key}: expected TooDeep, got {e}"),
            Ok(_) => panic!("{key}: expected TooDeep, the render succeeded"),
        }
    }
    // At the limit it renders.
    let scene = scene_of(nested(limits.depth as usize, "union"));
    let sdf = scene.compile(AccelKind::Naive);
    g.render(&scene, &sdf, &s, false).unwrap();
}

#[test]
fn kdtree_corrupt_scenes_and_bad_settings_are_errors() {
    let Some(mut g) = gpu() else { return };
    let scene = raymarch::scene::parse(&generate(Family::Random, 50, 1)).unwrap();
    let mut s = scene.render;
    (s.width, s.height) = (8, 8);
    let kd = scene.compile(AccelKind::Kdtree);
    assert!(matches!(
        g.render(&scene, &kd, &s, false),
        Err(GpuError::Unsupported(_))
    ));

    let mut bad = scene.compile(AccelKind::Naive);
    let n = bad.nodes.len() as u32;
    bad.links[0] = n + 5;
    let e = g
        .render(&scene, &bad, &s, false)
        .expect_err("a corrupt link is refused");
    assert!(matches!(e, GpuError::InvalidScene(_)), "{e}");

    let ok = scene.compile(AccelKind::Naive);
    let mut zero = s;
    zero.width = 0;
    let e = g.render(&scene, &ok, &zero, false).expect_err("width 0 is refused");
    assert!(e.to_string().contains("render.width"), "{e}");
}

#[test]
fn a_mesh_over_the_buffer_limit_or_out_of_range_is_refused() {
    if skip() {
        return;
    }
    // spot: 3,611 BVH nodes of 32 bytes, 5,856 triangles of 64 + 96 bytes: about 1 MB.
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let text =
        r#"{"camera": {"position": [0, 0, -4], "look_at": [0, 0, 0]}, "root": {"mesh": {"path": "models/spot.obj"}}}"#;
    let scene = raymarch::scene::parse_in(text, &dir).unwrap();
    let sdf = scene.compile(AccelKind::Bvh);
    let mut s = scene.render;
    (s.width, s.height) = (16, 9);
    let limit = 512 << 10;
    let mut g = GpuRenderer::with_options(&GpuOptions {
        max_buffer_bytes: Some(limit),
        ..Default::default()
    })
    .unwrap();
    match g.render(&scene, &sdf, &s, false) {
        Err(e @ GpuError::BufferLimit { buffer: "meshes", .. }) => {
            assert!(e.to_string().contains(&limit.to_string()), "{e}");
            eprintln!("{e}");
        }
        Err(e) => panic!("expected the meshes buffer limit, got {e}"),
        Ok(_) => panic!("expected the meshes buffer limit, the render succeeded"),
    }
    let Some(mut g) = gpu() else { return };
    let mut bad = sdf.clone();
    let m = bad.nodes.iter().position(|n| n.op == raymarch::op::MESH).unwrap();
    bad.nodes[m].params[0] = 3.0;
    let e = g
        .render(&scene, &bad, &s, false)
        .expect_err("a mesh index out of range is refused");
    assert!(
        matches!(e, GpuError::InvalidScene(_)) && e.to_string().contains("mesh 3"),
        "{e}"
    );
}
