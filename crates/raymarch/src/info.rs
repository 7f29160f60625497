//! A human-readable description of a compiled scene, for `raymarch info`.

use crate::compile::{flag, NO_ACCEL};
use crate::field::CompiledSdf;
use crate::op;
use crate::scene::Scene;
use std::collections::BTreeMap;
use std::fmt::Write;

/// Describes the scene: node counts by kind, bounds, exactness, Lipschitz,
/// accelerators, materials and lights.
pub fn describe(scene: &Scene, sdf: &CompiledSdf) -> String {
    let mut s = String::new();
    let mut kinds: BTreeMap<&str, (usize, usize)> = BTreeMap::new();
    for n in &sdf.nodes {
        let e = kinds.entry(op::name(n.op)).or_default();
        e.0 += 1;
        if n.flags & flag::EXACT == 0 {
            e.1 += 1;
        }
    }
    let prims = sdf.nodes.iter().filter(|n| op::is_leaf(n.op)).count();
    let b = sdf.bounds();
    let _ = writeln!(s, "nodes: {} ({} primitives)", sdf.nodes.len(), prims);
    for (k, (count, bound)) in &kinds {
        let _ = writeln!(
            s,
            "  {k:<18} {count:>8}{}",
            if *bound > 0 {
                format!("  ({bound} bound, not exact)")
            } else {
                String::new()
            }
        );
    }
    let _ = writeln!(
        s,
        "bounds: [{:.3}, {:.3}, {:.3}] .. [{:.3}, {:.3}, {:.3}]{}",
        b.min.x,
        b.min.y,
        b.min.z,
        b.max.x,
        b.max.y,
        b.max.z,
        if b.is_finite() {
            ""
        } else {
            "  (infinite: a plane or infinite repetition)"
        }
    );
    let root = sdf.root_node();
    let _ = writeln!(
        s,
        "distance: {}; Lipschitz bound {:.3}{}",
        match root.exactness() {
            crate::sdf::Exactness::Exact => "exact",
            crate::sdf::Exactness::Bound =>
                "a bound (never more than the true distance; exact outside hard unions of exact shapes)",
        },
        root.lipschitz,
        if root.lipschitz > 1.0 {
            " (steps are scaled by 1/L)"
        } else {
            ""
        }
    );
    let unsigned = sdf
        .nodes
        .iter()
        .filter(|n| op::is_leaf(n.op) && n.flags & flag::UNSIGNED != 0)
        .count();
    if unsigned > 0 {
        let _ = writeln!(
            s,
            "unsigned shapes (triangles, quads): {unsigned}, rendered as thin sheets"
        );
    }
    for (i, m) in sdf.meshes.iter().enumerate() {
        let t = m.topology();
        let _ = writeln!(
            s,
            "mesh {i}: {}: {} triangles, {} vertices, BVH {} nodes (depth {}), four-wide {} nodes and {} packets, {:.1} MiB; sign: {}{}; normals: {}",
            m.name(),
            m.triangle_count(),
            m.vertex_count(),
            m.bvh().nodes.len(),
            m.bvh().depth,
            m.wide_bvh().node_count(),
            m.wide_bvh().packet_count(),
            m.bytes() as f64 / (1024.0 * 1024.0),
            m.sign_method(),
            if m.sign_method() == crate::mesh::SignMethod::Unsigned {
                format!(
                    " ({} boundary, {} non-manifold, {} inconsistently oriented edges)",
                    t.boundary_edges, t.nonmanifold_edges, t.flipped_edges
                )
            } else {
                String::new()
            },
            if m.has_file_normals() {
                "from the file (shaded smooth unless the node says flat)"
            } else {
                "computed, 30° crease angle (shaded flat unless the node says smooth)"
            }
        );
    }
    let accelerated = sdf.nodes.iter().filter(|n| n.accel != NO_ACCEL).count();
    let _ = writeln!(s, "accelerator: {} over {} union(s)", sdf.accels.kind, accelerated);
    let _ = writeln!(
        s,
        "materials: {} ({})",
        scene.materials().len(),
        scene.material_names.join(", ")
    );
    let _ = writeln!(s, "lights: {}", scene.lights.len());
    let r = &scene.render;
    let _ = writeln!(
        s,
        "render: {}x{}, {} spp, max {} steps, max distance {}",
        r.width, r.height, r.samples, r.max_steps, r.max_distance
    );
    s
}
