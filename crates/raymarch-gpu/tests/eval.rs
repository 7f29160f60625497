//! The GPU evaluator against the CPU one (compile/eval.rs) at points: every
//! primitive and operator of the showcase, nested and accelerated unions,
//! smooth unions with materials, triangle meshes. Tolerance: |gpu − cpu| ≤ 2e-4 · (1 + |cpu|)
//! for distances (f32, different sqrt/sin/cos), 1e-3 for material channels.

mod common;

use common::gpu;
use glam::Vec3;
use raymarch::accel::AccelKind;
use raymarch::accel::Counters;
use raymarch::field::CompiledSdf;
use raymarch::geom::Aabb;

/// SplitMix64, for reproducible points.
struct Rng(u64);

impl Rng {
    fn f(&mut self) -> f32 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
    }
    fn in_box(&mut self, b: &Aabb) -> Vec3 {
        Vec3::new(self.f(), self.f(), self.f()) * (b.max - b.min) + b.min
    }
}

/// Points in and around the box of every child of the root (clamped to a
/// finite region), so that every primitive is sampled near its surface.
fn points(sdf: &CompiledSdf, per_child: usize, seed: u64) -> Vec<Vec3> {
    let mut r = Rng(seed);
    let root = sdf.root_node();
    let clamp = Aabb::new(Vec3::splat(-20.0), Vec3::splat(20.0));
    let mut out = Vec::new();
    for &c in sdf.children(root) {
        let b = sdf.nodes[c as usize].bounds().inflate(0.3).intersect(clamp);
        if b.is_empty() {
            continue;
        }
        out.extend((0..per_child).map(|_| r.in_box(&b)));
    }
    out
}

fn check(name: &str, sdf: &CompiledSdf, pts: &[Vec3]) {
    let Some(mut g) = gpu() else { return };
    let got = g.probe(sdf, pts).unwrap_or_else(|e| panic!("{name}: {e}"));
    let mut bad = Vec::new();
    let mut worst = 0.0f32;
    for (p, o) in pts.iter().zip(&got) {
        let mut c = Counters::default();
        let d = sdf.distance(*p, &mut c);
        let (ds, s) = sdf.surface(*p, &mut c);
        let m = s.material;
        let tol = 2e-4 * (1.0 + d.abs());
        let err = (o.distance - d).abs().max((o.surface_distance - ds).abs());
        let same = |a: f32, b: f32| (a == b) || (a - b).abs() <= tol;
        let mat_ok = (o.color - m.color).abs().max_element() <= 1e-3
            && (o.roughness - m.roughness).abs() <= 1e-3
            && (o.metallic - m.metallic).abs() <= 1e-3;
        if d.is_finite() {
            worst = worst.max(err / (1.0 + d.abs()));
        }
        if !(same(o.distance, d) && same(o.surface_distance, ds) && mat_ok) {
            bad.push(format!(
                "at {p:?}: gpu d={} ds={} color={:?}, cpu d={d} ds={ds} color={:?}",
                o.distance, o.surface_distance, o.color, m.color
            ));
        }
    }
    eprintln!(
        "{name}: {} points, worst relative distance error {worst:.2e}, {} bad",
        pts.len(),
        bad.len()
    );
    assert!(
        bad.is_empty(),
        "{name}: {} of {} points differ, e.g.\n{}",
        bad.len(),
        pts.len(),
        bad[..bad.len().min(12)].join("\n")
    );
}

#[test]
fn showcase_distances_and_materials_match_the_cpu() {
    let scene = raymarch::scene::parse(raymarch::scenes::SHOWCASE).unwrap();
    for accel in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Cells] {
        let sdf = scene.compile(accel);
        check(&format!("showcase {accel}"), &sdf, &points(&sdf, 300, 7));
    }
}

/// Each child of the showcase on its own, so that a failure names the shape.
#[test]
fn every_showcase_object_alone_matches_the_cpu() {
    let full: serde_json::Value = serde_json::from_str(raymarch::scenes::SHOWCASE).unwrap();
    let kids = full["root"]["union"].as_array().unwrap().clone();
    let mut failed = Vec::new();
    for (i, k) in kids.iter().enumerate() {
        let mut s = full.clone();
        s["root"] = k.clone();
        let scene = raymarch::scene::parse(&s.to_string()).unwrap();
        let sdf = scene.compile(AccelKind::Naive);
        let b = sdf
            .bounds()
            .inflate(0.3)
            .intersect(Aabb::new(Vec3::splat(-8.0), Vec3::splat(8.0)));
        let mut r = Rng(i as u64);
        let pts: Vec<Vec3> = (0..400).map(|_| r.in_box(&b)).collect();
        let key = k
            .as_object()
            .unwrap()
            .keys()
            .find(|x| !["translate", "rotate", "scale", "material", "round", "onion"].contains(&x.as_str()))
            .unwrap()
            .clone();
        if std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            check(&format!("{i} {key}"), &sdf, &pts)
        }))
        .is_err()
        {
            failed.push(format!("{i} {key}"));
        }
    }
    assert!(failed.is_empty(), "{failed:?}");
}

#[test]
fn generated_scenes_match_the_cpu() {
    for (family, n) in [
        (raymarch::generate::Family::City, 150),
        (raymarch::generate::Family::Blob, 60),
        (raymarch::generate::Family::Random, 300),
    ] {
        let scene = raymarch::scene::parse(&raymarch::generate::generate(family, n, 4)).unwrap();
        for accel in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Cells] {
            let sdf = scene.compile(accel);
            check(&format!("{family:?} {n} {accel}"), &sdf, &points(&sdf, 4, 9));
        }
    }
}

/// Triangle meshes (op 118): spot (closed: signed) alone and in
/// `scenes/mesh.json`, and an open mesh (unsigned), at points in and
/// around their boxes and far away.
#[test]
fn mesh_distances_match_the_cpu() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let file = raymarch::scene::load(&dir.join("mesh.json")).unwrap();
    let cam = r#""camera": {"position": [0, 0, -5], "look_at": [0, 0, 0]}"#;
    let alone = format!(
        r#"{{{cam}, "root": {{"mesh": {{"path": "models/spot.obj"}}, "rotate": {{"axis": [0, 1, 0], "degrees": 30}}}}}}"#
    );
    let alone = raymarch::scene::parse_in(&alone, &dir).unwrap();
    let tmp = std::path::Path::new(env!("CARGO_TARGET_TMPDIR"));
    // Two triangles of a square: an open mesh, unsigned.
    std::fs::write(
        tmp.join("open.obj"),
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\n",
    )
    .unwrap();
    let open = format!(r#"{{{cam}, "root": {{"mesh": {{"path": "open.obj"}}}}}}"#);
    let open = raymarch::scene::parse_in(&open, tmp).unwrap();
    for (name, scene) in [("spot", alone), ("mesh.json", file), ("open square", open)] {
        let sdf = scene.compile(AccelKind::Bvh);
        let mut r = Rng(42);
        let near = sdf
            .bounds()
            .inflate(0.3)
            .intersect(Aabb::new(Vec3::splat(-8.0), Vec3::splat(8.0)));
        let far = near.inflate(4.0);
        let pts: Vec<Vec3> = (0..1500)
            .map(|i| if i % 5 == 4 { r.in_box(&far) } else { r.in_box(&near) })
            .collect();
        check(name, &sdf, &pts);
    }
}
