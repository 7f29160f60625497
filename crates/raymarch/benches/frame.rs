//! One whole small frame: the showcase at 160×90, one sample per pixel, on
//! one thread, with the naive loop and with the BVH.
//!
//! `cargo bench -p raymarch --bench frame`

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use raymarch::accel::AccelKind;
use raymarch::render::{self, RenderOptions};
use std::hint::black_box;
use std::time::Duration;

const SIZE: (u32, u32) = (160, 90);

fn frame(c: &mut Criterion) {
    let scene = raymarch::scene::parse(raymarch::scenes::SHOWCASE).expect("showcase parses");
    let mut settings = scene.render;
    (settings.width, settings.height, settings.samples) = (SIZE.0, SIZE.1, 1);
    let opts = RenderOptions {
        threads: 1,
        ..Default::default()
    };
    let mut g = c.benchmark_group("frame/showcase_160x90");
    g.sample_size(10)
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(8));
    g.throughput(Throughput::Elements(u64::from(SIZE.0 * SIZE.1)));
    for kind in [AccelKind::Naive, AccelKind::Bvh] {
        settings.accel = kind;
        let sdf = scene.compile(kind);
        g.bench_function(BenchmarkId::from_parameter(kind), |b| {
            b.iter(|| {
                let (film, _) = render::render(&scene, &sdf, black_box(&settings), &opts).expect("renders");
                film.color[0]
            })
        });
    }
    g.finish();
}

criterion_group!(benches, frame);
criterion_main!(benches);
