//! What a compiled scene needs of the shader's fixed-size stacks, and the
//! check, before upload, that it fits them ([`StackLimits`]). The tree's
//! structure (indices in range, no cycle) is the core's check
//! ([`raymarch::compile::CompiledTree::check_structure`]); what is checked
//! here is what the WGSL reads besides the tree: the union accelerators and
//! their BVHs, the meshes' BVHs, and the depth of each stack.

use crate::error::GpuError;
use crate::layout::{StackLimits, MESH_STACK};
use raymarch::accel::AccelKind;
use raymarch::compile::NO_ACCEL;
use raymarch::field::CompiledSdf;
use raymarch::mesh::{SignMethod, TriMesh};
use raymarch::op;

/// What a compiled scene needs of the shader's stacks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Needs {
    /// Operator nodes on the deepest path (frames; [`StackLimits::depth`]).
    pub depth: u32,
    /// Smooth unions on one path (blend buffers; [`StackLimits::blend_slots`]).
    pub blend: u32,
    /// BVH traversal entries on one path ([`StackLimits::traversal`]).
    pub traversal: u32,
}

fn invalid(msg: String) -> GpuError {
    GpuError::InvalidScene(msg)
}

/// Checks that `sdf` is well formed (the core's structural check, then its
/// accelerators and meshes as the shader reads them), and measures what it
/// needs of the shader's stacks; refuses a scene that needs more than
/// `limits` hold.
pub fn check(sdf: &CompiledSdf, limits: &StackLimits) -> Result<Needs, GpuError> {
    let order = sdf.check_structure().map_err(invalid)?;
    let (nodes, acc) = (&sdf.nodes, &sdf.accels);
    if acc.kind == AccelKind::Kdtree && !acc.unions.is_empty() {
        return Err(GpuError::Unsupported(
            "the kdtree accelerator (compile the scene with the naive or bvh accelerator)".into(),
        ));
    }
    for (i, m) in sdf.meshes.iter().enumerate() {
        check_mesh(i, m)?;
    }
    let bvh = acc.kind == AccelKind::Bvh;
    // Per union accelerator: traversal entries its tree needs.
    let mut tree_need = vec![0u32; acc.unions.len()];
    for (i, n) in nodes.iter().enumerate() {
        if !bvh || n.accel == NO_ACCEL {
            continue;
        }
        if !(n.op == op::UNION || n.op == op::SMOOTH_UNION) {
            return Err(invalid(format!("node {i} has an accelerator but is not a union")));
        }
        let Some(u) = acc.unions.get(n.accel as usize) else {
            return Err(invalid(format!(
                "node {i} uses accelerator {}, past the {}",
                n.accel,
                acc.unions.len()
            )));
        };
        let always = u.always_first as u64..u.always_first as u64 + u.always_count as u64;
        if always.end > acc.always.len() as u64 {
            return Err(invalid(format!("union {}'s always list runs past its array", n.accel)));
        }
        if acc.always[always.start as usize..always.end as usize]
            .iter()
            .any(|&j| j >= n.count)
        {
            return Err(invalid(format!(
                "union {}'s always list names a child it does not have",
                n.accel
            )));
        }
        if u.root != NO_ACCEL {
            tree_need[n.accel as usize] =
                bvh_need(sdf, u.root, n.count).map_err(|m| invalid(format!("union {}: {m}", n.accel)))?;
        }
    }
    // Children before parents: each node's need from its children's.
    let mut need = vec![Needs::default(); nodes.len()];
    for &i in &order {
        let n = &nodes[i as usize];
        let mut m = sdf.children(n).iter().fold(Needs::default(), |a, &c| {
            let c = need[c as usize];
            Needs {
                depth: a.depth.max(c.depth),
                blend: a.blend.max(c.blend),
                traversal: a.traversal.max(c.traversal),
            }
        });
        if !op::is_leaf(n.op) {
            m.depth += 1;
        }
        if n.op == op::SMOOTH_UNION {
            m.blend += 1;
        }
        if bvh && n.accel != NO_ACCEL {
            m.traversal += tree_need[n.accel as usize];
        }
        need[i as usize] = m;
    }
    let needs = need[sdf.root as usize];
    let too_deep = |what, needed, limit| Err(GpuError::TooDeep { what, needed, limit });
    if needs.depth > limits.depth {
        return too_deep("levels of operator nesting", needs.depth, limits.depth);
    }
    if needs.blend > limits.blend_slots {
        return too_deep("smooth unions nested in one another", needs.blend, limits.blend_slots);
    }
    if needs.traversal > limits.traversal {
        return too_deep(
            "BVH traversal stack entries (nested accelerated unions)",
            needs.traversal,
            limits.traversal,
        );
    }
    Ok(needs)
}

/// Checks mesh `m`'s BVH (depth-first layout, indices in range, depth
/// within [`MESH_STACK`]) and its pseudo-normal records.
fn check_mesh(i: usize, m: &TriMesh) -> Result<(), GpuError> {
    let (nodes, tris) = (&m.bvh().nodes, m.triangles().len() as u64);
    let bad = |msg: String| invalid(format!("mesh {i}: {msg}"));
    for (k, n) in nodes.iter().enumerate() {
        if n.count > 0 && n.index as u64 + n.count as u64 > tris {
            return Err(bad(format!("BVH leaf {k} runs past the {tris} triangles")));
        }
        if n.count == 0 && (n.index as usize <= k + 1 || n.index as usize >= nodes.len()) {
            return Err(bad(format!("BVH node {k} is not in depth-first order")));
        }
    }
    let signed = m.sign_method() == SignMethod::PseudoNormal;
    if nodes.is_empty() || (signed && m.topology().normals.len() as u64 != tris) {
        return Err(bad("no BVH, or pseudo-normals missing".into()));
    }
    if m.bvh().depth as u32 > MESH_STACK {
        return Err(GpuError::TooDeep {
            what: "levels of mesh BVH",
            needed: m.bvh().depth as u32,
            limit: MESH_STACK,
        });
    }
    Ok(())
}

/// Checks a union's BVH (depth-first layout, indices in range) and returns
/// the traversal entries it needs: its depth + 1.
fn bvh_need(sdf: &CompiledSdf, root: u32, children: u32) -> Result<u32, String> {
    let b = &sdf.accels.bvh;
    let mut depth = 0u32;
    let mut stack = vec![(root, 0u32)];
    let mut visits = 0usize;
    while let Some((i, d)) = stack.pop() {
        visits += 1;
        if visits > 2 * b.nodes.len() {
            return Err("the BVH is not a tree".into());
        }
        let Some(n) = b.nodes.get(i as usize) else {
            return Err(format!("BVH node {i} is past the {} nodes", b.nodes.len()));
        };
        depth = depth.max(d);
        if n.count > 0 {
            let end = n.offset as u64 + n.count as u64;
            if end > b.items.len() as u64 {
                return Err(format!("BVH leaf {i} runs past the {} items", b.items.len()));
            }
            if b.items[n.offset as usize..end as usize].iter().any(|&j| j >= children) {
                return Err(format!("BVH leaf {i} names a child the union does not have"));
            }
        } else {
            // Depth-first: the first child follows its parent, the second
            // comes after the first's subtree; so every walk moves forward.
            if n.offset <= i + 1 {
                return Err(format!("BVH node {i} is not in depth-first order"));
            }
            stack.push((i + 1, d + 1));
            stack.push((n.offset, d + 1));
        }
    }
    Ok(depth + 1)
}
