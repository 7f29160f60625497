//! Deep programs on the GPU. The flat program's stacks bound only what a
//! program holds at once, not the depth of the tree: a 41-deep nest of
//! binary smooth unions (beyond the old tree walker's 32 levels and 4
//! nested smooth unions) and a 10,000-deep left chain of them (two value
//! slots) render, and agree with the CPU at the agreement tolerance
//! (common/mod.rs: PSNR ≥ 40 dB, depth within 1e-3 on ≥ 99.5 % of pixels,
//! steps within ±2 on ≥ 99 %).

mod common;

use common::{at_size, cpu_vs_gpu, cpu_vs_gpu_sdf, gpu};
use glam::Vec3;
use raymarch::accel::AccelKind;
use raymarch::compile::CompileLimits;
use raymarch::field::CompiledSdf;
use raymarch::material::Material;
use raymarch::sdf::Sdf;
use serde_json::json;

const CAMERA: &str = r#"{"position": [0, 0.4, -3.2], "look_at": [0, 0, 0]}"#;

fn scene_with_camera() -> raymarch::scene::Scene {
    let text = format!(
        r#"{{"camera": {CAMERA}, "lights": [{{"type": "directional", "direction": [0.3, -1, 0.5]}}], "root": {{"sphere": {{"radius": 1}}}}}}"#
    );
    raymarch::scene::parse(&text).unwrap()
}

#[test]
fn a_41_deep_nest_of_binary_smooth_unions_matches_the_cpu() {
    let Some(mut g) = gpu() else { return };
    // smooth_union(smooth_union(... , sphere), sphere): 41 levels.
    let mut n = json!({"sphere": {"radius": 0.4}});
    for i in 0..41 {
        let a = i as f32 * 0.4;
        n = json!({"smooth_union": {"k": 0.08, "children": [n, {"sphere": {"radius": 0.15}, "translate": [0.7 * a.cos(), 0.02 * i as f32 - 0.4, 0.7 * a.sin()]}]}});
    }
    let text = json!({"camera": serde_json::from_str::<serde_json::Value>(CAMERA).unwrap(), "lights": [{"type": "directional", "direction": [0.3, -1, 0.5]}], "root": n}).to_string();
    let scene = raymarch::scene::parse(&text).unwrap();
    let sdf = scene.compile(AccelKind::Naive);
    let d = sdf.program.depths;
    assert!(d.values <= 3 && d.blends == 0, "{d:?}");
    let s = at_size(&scene, 32, 18);
    let a = cpu_vs_gpu(&mut g, "smooth-nest-41", &scene, AccelKind::Naive, &s);
    assert!(a.ok(), "{a}");
}

/// A left fold of `n` binary smooth unions of small spheres on a ring.
fn chain(n: usize) -> Sdf {
    let at = |i: usize| {
        let a = i as f32 / n as f32 * std::f32::consts::TAU;
        Vec3::new(a.cos(), 0.3 * (3.0 * a).sin(), a.sin())
    };
    let mut acc = Sdf::sphere(0.12).translate(at(0));
    for i in 1..n {
        acc = Sdf::smooth_union(0.03, vec![acc, Sdf::sphere(0.12).translate(at(i))]);
    }
    acc
}

#[test]
fn a_10000_deep_chain_of_binary_smooth_unions_matches_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let sdf = CompiledSdf::with(
        &chain(10_000),
        vec![Material::default()],
        AccelKind::Naive,
        CompileLimits::default(),
    )
    .unwrap();
    // Two value slots, and no point stack: each translated sphere is one
    // instruction (TRANSLATED), then its fold with the prefix's raise
    // (SMOOTH2_RAISED).
    let d = sdf.program.depths;
    assert!(
        sdf.program.code.len() > 19_000 && d.values == 2 && d.points == 0,
        "{} instructions, {d:?}",
        sdf.program.code.len()
    );
    let scene = scene_with_camera();
    // An evaluation is 10,000 steps (SMOOTH2 and the next transformed
    // sphere in one): a few pixels, no AO and no shadows (lavapipe is slow).
    let mut s = at_size(&scene, 10, 6);
    s.ao = false;
    s.shadows = false;
    let a = cpu_vs_gpu_sdf(&mut g, "smooth-chain-10000 (naive", &scene, &sdf, &s);
    assert!(a.ok(), "{a}");
}
