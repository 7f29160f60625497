//! BVH traversal in the shader against the naive loop, on generated scenes
//! of up to 10 000 objects. The BVH visits children in another order and
//! skips those that cannot change the result; the gathers are order
//! independent, so the images must be the same, bit for bit.

mod common;

use common::{at_size, cpu_vs_gpu, gpu};
use raymarch::accel::AccelKind;
use raymarch::generate::{generate, Family};
use raymarch::render::Film;

fn same(a: &Film, b: &Film) -> usize {
    (0..a.color.len())
        .filter(|&i| {
            a.color[i].to_array().map(f32::to_bits) != b.color[i].to_array().map(f32::to_bits)
                || a.depth[i].to_bits() != b.depth[i].to_bits()
                || a.normal[i].to_array().map(f32::to_bits) != b.normal[i].to_array().map(f32::to_bits)
                || a.steps[i] != b.steps[i]
        })
        .count()
}

#[test]
fn bvh_renders_the_same_image_as_naive() {
    let Some(mut g) = gpu() else { return };
    // Naive costs every object at every step: the sizes shrink as N grows (lavapipe is slow).
    for (family, n, seed, w, h) in [
        (Family::Random, 100, 1, 48, 27),
        (Family::Blob, 120, 2, 32, 18),
        (Family::City, 400, 3, 32, 18),
        (Family::Random, 1000, 4, 24, 14),
        (Family::Random, 10_000, 5, 6, 4),
    ] {
        let scene = raymarch::scene::parse(&generate(family, n, seed)).unwrap();
        let s = at_size(&scene, w, h);
        let naive = scene.compile(AccelKind::Naive);
        let bvh = scene.compile(AccelKind::Bvh);
        let (a, sa) = g.render(&scene, &naive, &s, true).unwrap();
        let (b, sb) = g.render(&scene, &bvh, &s, true).unwrap();
        let diff = same(&a, &b);
        eprintln!(
            "{family:?} {n} ({w}x{h}): {diff} pixels differ; naive {:.0} ms, bvh {:.0} ms",
            sa.frame_seconds * 1e3,
            sb.frame_seconds * 1e3
        );
        assert_eq!(diff, 0, "{family:?} {n}: BVH and naive images differ in {diff} pixels");
    }
}

#[test]
fn bvh_over_ten_thousand_objects_matches_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let scene = raymarch::scene::parse(&generate(Family::Random, 10_000, 6)).unwrap();
    let s = at_size(&scene, 48, 27);
    let a = cpu_vs_gpu(&mut g, "random-10000", &scene, AccelKind::Bvh, &s);
    assert!(a.ok(), "{a}");
}
