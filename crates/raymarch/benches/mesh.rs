//! The nearest-triangle query on spot (5,856 triangles): the BVH against
//! brute force over every triangle with the same distance function
//! (`TriMesh::closest_brute`, a straight loop), at 256 points near the mesh
//! (its box grown by 10 %) and 256 far from it (grown 5 times).
//!
//! `cargo bench -p raymarch --bench mesh`

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use glam::Vec3;
use raymarch::mesh::TriMesh;
use std::hint::black_box;
use std::time::Duration;

/// A deterministic generator (splitmix64), uniform in [0, 1).
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
}

fn nearest(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes/spot.obj");
    let m = TriMesh::load(&path).unwrap();
    let b = m.bounds();
    let size = (b.max - b.min).max_element();
    let mut r = Rng(11);
    for (what, grow) in [("near", 0.1), ("far", 5.0)] {
        let bb = b.inflate(grow * size);
        let points: Vec<Vec3> = (0..256)
            .map(|_| Vec3::new(r.unit(), r.unit(), r.unit()) * (bb.max - bb.min) + bb.min)
            .collect();
        let mut g = c.benchmark_group(format!("mesh-nearest/{what}"));
        g.sample_size(10).measurement_time(Duration::from_secs(3));
        g.throughput(Throughput::Elements(points.len() as u64));
        g.bench_function("bvh", |bn| {
            bn.iter(|| points.iter().map(|&p| m.closest(black_box(p)).dist2).sum::<f32>())
        });
        g.bench_function("brute", |bn| {
            bn.iter(|| points.iter().map(|&p| m.closest_brute(black_box(p)).dist2).sum::<f32>())
        });
        g.finish();
    }
}

criterion_group!(benches, nearest);
criterion_main!(benches);
