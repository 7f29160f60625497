//! Exact hits on the GPU: the WGSL refinement mirrors `Marcher::refine`, so
//! the depth and normal AOVs meet the same analytic reference as the CPU's
//! (raymarch/tests/common/exact.rs): depth within 1e-4 relative on ≥ 99.5 %
//! of the pixels that count, normals within 1e-3 radians (plus the
//! tetrahedron's own error on a curved face) on ≥ 99 % of interior pixels,
//! perspective and orthographic, at 64×36 and 320×180.

mod common;
#[path = "../../raymarch/tests/common/exact.rs"]
mod exact;

use raymarch::accel::AccelKind;

fn check(ortho: bool, w: u32, h: u32) {
    let Some(mut gpu) = common::gpu() else { return };
    let scene = raymarch::scene::parse(&exact::scene_json(ortho, w, h)).unwrap();
    let s = scene.render;
    let sdf = scene.compile(AccelKind::Bvh);
    let (film, _) = gpu.render(&scene, &sdf, &s, true).unwrap();
    let rep = exact::compare(&film, &scene.camera, w, h, s.max_steps, s.max_distance, 1e-4, 1e-3);
    let projection = if ortho { "orthographic" } else { "perspective" };
    rep.assert_exact(&format!("GPU {projection} {w}x{h}"), w * h);
}

#[test]
fn perspective_small() {
    check(false, 64, 36);
}

#[test]
fn orthographic_small() {
    check(true, 64, 36);
}

#[test]
fn perspective_320x180() {
    check(false, 320, 180);
}

#[test]
fn orthographic_320x180() {
    check(true, 320, 180);
}
