//! Accelerator micro-benchmarks: building the BVH and the KD-tree over 100k
//! objects, and the cost of a distance query at 1k, 10k and 100k objects for
//! the naive loop, the BVH and the KD-tree.
//!
//! And the nearest-triangle query on spot (5,856 triangles): the mesh's
//! four-wide BVH against brute force over every triangle, with the same
//! distance function (`TriMesh::closest_brute`) and with Ericson's closest
//! point (`TriMesh::closest_brute_ericson`, the faster loop), at 4,096
//! points near the mesh (its box grown by 10 %) and 4,096 far from it
//! (grown 5 times); so many that no branch history is trained on them.
//!
//! `cargo bench -p raymarch --bench accel` (add `-- query/10000` or
//! `-- mesh-nearest` to filter).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use glam::{Quat, Vec3};
use raymarch::accel::AccelKind;
use raymarch::accel::Counters;
use raymarch::compile::CompileLimits;
use raymarch::field::CompiledSdf;
use raymarch::material::Material;
use raymarch::mesh::TriMesh;
use raymarch::sdf::Sdf;
use std::hint::black_box;
use std::time::Duration;

/// A deterministic generator (splitmix64).
struct Rng(u64);

impl Rng {
    fn unit(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }

    fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.unit()
    }

    fn point(&mut self, half: f32) -> Vec3 {
        Vec3::new(
            self.range(-half, half),
            self.range(-half, half),
            self.range(-half, half),
        )
    }
}

/// Half the side of the cube holding `n` objects at a fixed density.
fn half_side(n: usize) -> f32 {
    (n as f32).cbrt()
}

/// `n` spheres, boxes and rotated boxes in a cube, in one union.
fn scene(n: usize) -> Sdf {
    let mut r = Rng(n as u64);
    let half = half_side(n);
    Sdf::union(
        (0..n)
            .map(|i| {
                let s = r.range(0.05, 0.3);
                let shape = match i % 3 {
                    0 => Sdf::sphere(s),
                    1 => Sdf::cuboid(Vec3::splat(s * 0.8)),
                    _ => Sdf::cuboid(Vec3::new(s, s * 0.5, s * 0.7)).rotate(Quat::from_axis_angle(
                        Vec3::new(r.unit(), r.unit(), r.unit() + 0.1).normalize(),
                        r.range(0.0, 3.0),
                    )),
                };
                shape.translate(r.point(half))
            })
            .collect(),
    )
}

fn compile(sdf: &Sdf, kind: AccelKind) -> CompiledSdf {
    CompiledSdf::with(sdf, vec![Material::default()], kind, CompileLimits::default()).unwrap()
}

fn build(c: &mut Criterion) {
    let n = 100_000;
    let mut g = c.benchmark_group("build");
    g.sample_size(10).measurement_time(Duration::from_secs(5));
    g.throughput(Throughput::Elements(n as u64));
    let mut s = compile(&scene(n), AccelKind::Naive);
    for kind in [AccelKind::Bvh, AccelKind::Kdtree] {
        g.bench_function(BenchmarkId::new(kind.to_string(), n), |b| {
            b.iter(|| s.build_accels(black_box(kind)))
        });
    }
    g.finish();
}

fn query(c: &mut Criterion) {
    for n in [1_000, 10_000, 100_000] {
        let sdf = scene(n);
        let mut r = Rng(7);
        let points: Vec<Vec3> = (0..4096).map(|_| r.point(half_side(n) * 1.1)).collect();
        let mut g = c.benchmark_group(format!("query/{n}"));
        g.sample_size(10).measurement_time(Duration::from_secs(3));
        g.throughput(Throughput::Elements(points.len() as u64));
        for kind in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Kdtree] {
            let s = compile(&sdf, kind);
            let mut counters = Counters::default();
            for &p in &points {
                s.distance(p, &mut counters);
            }
            let per = |x: u64| x as f64 / points.len() as f64;
            eprintln!(
                "query/{n}/{kind}: {:.1} evals and {:.1} visits per query",
                per(counters.evals),
                per(counters.visits)
            );
            g.bench_function(kind.to_string(), |b| {
                b.iter(|| {
                    let mut counters = Counters::default();
                    points
                        .iter()
                        .map(|&p| s.distance(black_box(p), &mut counters))
                        .sum::<f32>()
                })
            });
        }
        g.finish();
    }
}

/// Nearest triangle on spot: the mesh BVH against brute force.
fn nearest(c: &mut Criterion) {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/meshes/spot.obj");
    let m = TriMesh::load(&path).unwrap();
    let b = m.bounds();
    let size = (b.max - b.min).max_element();
    let mut r = Rng(11);
    for (what, grow) in [("near", 0.1), ("far", 5.0)] {
        let bb = b.inflate(grow * size);
        let points: Vec<Vec3> = (0..4096)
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
        g.bench_function("brute-ericson", |bn| {
            bn.iter(|| {
                points
                    .iter()
                    .map(|&p| m.closest_brute_ericson(black_box(p)))
                    .sum::<f32>()
            })
        });
        g.finish();
    }
}

criterion_group!(benches, build, query, nearest);
criterion_main!(benches);
