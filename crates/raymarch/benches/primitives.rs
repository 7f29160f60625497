//! Primitive micro-benchmarks: [`raymarch::sdf::shape::eval`] of every
//! primitive, with the parameters the showcase scene gives it, at 256 points
//! around it.
//!
//! `cargo bench -p raymarch --bench primitives` (add `-- primitive/torus` to filter).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::Vec3;
use raymarch::sdf::shape;
use std::hint::black_box;
use std::time::Duration;

/// Points in the cube [-1.5, 1.5]³ around a primitive (splitmix64, fixed seed).
fn points(n: usize) -> Vec<Vec3> {
    let mut s = 0x5EED_u64;
    let mut unit = move || {
        s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = s;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    };
    (0..n).map(|_| Vec3::new(unit(), unit(), unit()) * 3.0 - 1.5).collect()
}

fn primitives(c: &mut Criterion) {
    let scene = raymarch::scene::parse(raymarch::scenes::SHOWCASE).expect("showcase parses");
    let sdf = scene.compile(raymarch::accel::AccelKind::Naive);
    let pts = points(256);
    let mut g = c.benchmark_group("primitive");
    g.sample_size(30)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(1));
    g.throughput(Throughput::Elements(pts.len() as u64));
    for (op, name) in raymarch::op::primitives().iter().map(|o| (o.code, o.key)) {
        let node = sdf
            .nodes
            .iter()
            .find(|n| n.op == op)
            .unwrap_or_else(|| panic!("the showcase has no {name}"));
        let params = node.params;
        g.bench_function(BenchmarkId::from_parameter(name), |b| {
            b.iter(|| {
                pts.iter()
                    .map(|&p| shape::eval(black_box(op), black_box(&params), black_box(p)))
                    .sum::<f32>()
            })
        });
    }
    g.finish();
}

criterion_group!(benches, primitives);
criterion_main!(benches);
