//! Errors instead of panics: buffers over the device's limits, scenes
//! deeper than the shader's stacks, unsupported accelerators, corrupt
//! compiled scenes and invalid settings.

mod common;

use common::gpu;
use glam::Vec3;
use raymarch::accel::AccelKind;
use raymarch::compile::CompileLimits;
use raymarch::field::CompiledSdf;
use raymarch::generate::{generate, Family};
use raymarch::material::Material;
use raymarch::sdf::Sdf;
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

fn scene_of(root: serde_json::Value) -> raymarch::scene::Scene {
    raymarch::scene::parse(&json!({"camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]}, "root": root}).to_string())
        .unwrap()
}

/// `levels` levels of `wrap` around a sphere.
fn nested(levels: usize, wrap: impl Fn(Sdf, usize) -> Sdf) -> CompiledSdf {
    let mut n = Sdf::sphere(1.0);
    for i in 0..levels {
        n = wrap(n, i);
    }
    CompiledSdf::with(
        &n,
        vec![Material::default()],
        AccelKind::Naive,
        CompileLimits::default(),
    )
    .unwrap()
}

fn small(i: usize) -> Sdf {
    Sdf::sphere(0.5).translate(Vec3::new(0.1 * i as f32, 0.0, 0.0))
}

#[test]
fn a_scene_deeper_than_the_stacks_is_refused_before_upload() {
    let Some(mut g) = gpu() else { return };
    let l = g.stack_limits();
    let scene = scene_of(json!({"sphere": {"radius": 1.0}}));
    let mut s = raymarch::render::RenderSettings::default();
    (s.width, s.height) = (8, 8);
    // A right chain of subtractions holds one more value per level; nested
    // point maps one point each (a mirror innermost: a translated primitive
    // is one instruction, with no point of its own); nested n-ary smooth
    // unions one blend frame each; nested repetitions one repetition frame
    // each.
    let values = |n| nested(n, |acc, i| small(i).subtract(acc));
    let points = |n| {
        nested(n, |acc, i| {
            if i % 2 == 1 {
                acc.translate(Vec3::X * 0.01)
            } else {
                Sdf::Mirror([true, false, false], Box::new(acc))
            }
        })
    };
    let blends = |n| nested(n, |acc, i| Sdf::smooth_union(0.1, vec![acc, small(i), small(i + 1)]));
    let repeats = |n| {
        nested(n, |acc, i| Sdf::Repeat {
            spacing: Vec3::X * (2.5 * (1u32 << i) as f32),
            count: Some([2, 1, 1]),
            child: Box::new(acc),
        })
    };
    #[allow(clippy::type_complexity)]
    let cases: [(&str, u32, CompiledSdf, CompiledSdf, fn(&CompiledSdf) -> u32); 4] = [
        (
            "value slots",
            l.values,
            values(l.values as usize),
            values(l.values as usize - 1),
            |c| c.program.depths.values,
        ),
        (
            "point slots",
            l.points,
            points(l.points as usize + 1),
            points(l.points as usize),
            |c| c.program.depths.points,
        ),
        (
            "blend frames",
            l.blends,
            blends(l.blends as usize + 1),
            blends(l.blends as usize),
            |c| c.program.depths.blends,
        ),
        (
            "repetition frames",
            l.repeats,
            repeats(l.repeats as usize + 1),
            repeats(l.repeats as usize),
            |c| c.program.depths.repeats,
        ),
    ];
    for (what, limit, over, at, depth) in cases {
        assert_eq!((depth(&over), depth(&at)), (limit + 1, limit), "{what}");
        match g.render(&scene, &over, &s, false) {
            Err(e @ GpuError::TooDeep { .. }) => {
                let msg = e.to_string();
                assert!(
                    msg.contains(what)
                        && msg.contains(&format!("needs {}", limit + 1))
                        && msg.contains(&format!("at most {limit}")),
                    "{msg}"
                );
                eprintln!("{msg}");
            }
            Err(e) => panic!("{what}: expected TooDeep, got {e}"),
            Ok(_) => panic!("{what}: expected TooDeep, the render succeeded"),
        }
        // At the limit it renders.
        g.render(&scene, &at, &s, false)
            .unwrap_or_else(|e| panic!("{what} at the limit: {e}"));
    }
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

    // A program that names a node past the array, or leaves two values.
    let mut bad = scene.compile(AccelKind::Naive);
    bad.program.code[0].node = n + 9;
    let e = g
        .render(&scene, &bad, &s, false)
        .expect_err("a corrupt program is refused");
    assert!(
        matches!(e, GpuError::InvalidScene(_)) && e.to_string().contains("program"),
        "{e}"
    );
    let mut bad = scene.compile(AccelKind::Naive);
    let last = *bad.program.code.last().unwrap();
    bad.program.code.push(last);
    let e = g
        .render(&scene, &bad, &s, false)
        .expect_err("an unbalanced program is refused");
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
