//! Arbitrary bytes into the mesh loaders: `TriMesh::from_obj_bytes` and
//! `TriMesh::from_gltf_bytes` (glTF JSON with base64 buffers, or GLB) must
//! never panic, hang or allocate without bound. A mesh that loads answers
//! distance queries: finite, the BVH's nearest triangle equal to the brute
//! force one, the sign consistent, and a compiled scene holding it agrees.
//!
//! Run: `cargo +nightly fuzz run -s none mesh_load fuzz/corpus/mesh_load -- -dict=fuzz/mesh.dict`
//! (see docs/robustness.md).

#![no_main]

use libfuzzer_sys::fuzz_target;
use raymarch::glam::Vec3;
use raymarch::mesh::{MeshLimits, MeshError, TriMesh, MAX_COORDINATE};
use std::sync::Arc;

/// Smaller than the real limits, so that an input that instances a mesh
/// many times reaches the limit (and its error) quickly.
const LIMITS: MeshLimits = MeshLimits {
    triangles: 100_000,
    vertices: 300_000,
    file_bytes: 1 << 20,
};

fn check(m: TriMesh) {
    let b = m.bounds();
    assert!(b.min.is_finite() && b.max.is_finite(), "bounds {b:?}");
    assert!(b.min.abs().max_element() <= MAX_COORDINATE && b.max.abs().max_element() <= MAX_COORDINATE);
    assert!(m.triangle_count() >= 1 && m.triangle_count() <= LIMITS.triangles);
    let size = (b.max - b.min).max_element();
    let c = (b.min + b.max) * 0.5;
    let points = [
        c,
        b.min,
        b.max,
        c + Vec3::new(0.3, 0.7, -0.2) * size,
        c + Vec3::new(-2.0, 1.5, 3.0) * (size + 1.0),
        Vec3::ZERO,
    ];
    for p in points {
        let fast = m.closest(p);
        let d = m.distance(p);
        assert!(fast.dist2.is_finite() && fast.dist2 >= 0.0, "{p}: {fast:?}");
        assert!(
            d.is_finite() && (d.abs() - fast.dist2.sqrt()).abs() <= 1e-6 * (1.0 + d.abs()),
            "{p}: {d}"
        );
        if m.triangle_count() <= 5_000 {
            let slow = m.closest_brute(p);
            let tol = 1e-4 * (slow.dist2.sqrt() + size + p.abs().max_element()) + 1e-6;
            assert!(
                (fast.dist2.sqrt() - slow.dist2.sqrt()).abs() <= tol,
                "{p}: bvh {fast:?}, brute {slow:?}"
            );
        }
    }
    // The compiled scene evaluates the same distance.
    let expected = m.distance(c);
    let sdf =
        raymarch::field::CompiledSdf::new(&raymarch::sdf::Sdf::mesh(Arc::new(m))).expect("a loaded mesh compiles");
    let d = sdf.distance(c, &mut Default::default());
    assert_eq!(d, expected, "compiled distance at {c}");
}

fn errors_are_clear(e: &MeshError) {
    let s = e.to_string();
    assert!(!s.is_empty() && s.len() < 1024, "{s}");
}

fuzz_target!(|data: &[u8]| {
    for r in [
        TriMesh::from_obj_bytes(data, "fuzz.obj", &LIMITS),
        TriMesh::from_gltf_bytes(data, "fuzz.gltf", &LIMITS),
    ] {
        match r {
            Ok(m) => check(m),
            Err(e) => errors_are_clear(&e),
        }
    }
});
