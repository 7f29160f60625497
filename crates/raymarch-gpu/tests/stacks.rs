//! The private-array stacks (the default on GPUs) on this adapter too, with
//! small limits so that the CPU driver compiles them quickly.

mod common;

use common::{at_size, compare, gpu};
use raymarch::accel::AccelKind;
use raymarch_gpu::{GpuOptions, GpuRenderer, StackLimits, Stacks};

#[test]
fn private_stacks_render_the_same_image_as_scratch_stacks() {
    let Some(mut scratch) = gpu() else { return };
    let mut private = GpuRenderer::with_options(&GpuOptions {
        stacks: Some(Stacks::Private),
        limits: StackLimits {
            values: 4,
            points: 4,
            blends: 1,
            repeats: 1,
            traversal: 16,
        },
        ..Default::default()
    })
    .unwrap();
    let scene = raymarch::scene::parse(raymarch::scenes::SHOWCASE).unwrap();
    let s = at_size(&scene, 32, 18);
    for accel in [AccelKind::Naive, AccelKind::Bvh] {
        let sdf = scene.compile(accel);
        let (a, _) = private.render(&scene, &sdf, &s, true).unwrap();
        let (b, _) = scratch.render(&scene, &sdf, &s, true).unwrap();
        let agreement = compare(&a, &b);
        eprintln!("private vs {:?} stacks ({accel}): {agreement}", scratch.stacks());
        assert!(agreement.psnr.is_infinite() && agreement.steps == 1.0, "{agreement}");
    }
}
