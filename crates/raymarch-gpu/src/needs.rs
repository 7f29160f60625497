//! What a compiled scene needs of the shader's fixed-size stacks, and the
//! check, before upload, that it fits them ([`StackLimits`]). The tree's
//! structure (indices in range, no cycle) is the core's check
//! ([`raymarch::compile::CompiledTree::check_structure`]); what is checked
//! here is what the WGSL reads besides the tree: the flat program (every
//! index it names, its jumps, and the depth of each of its stacks, measured
//! by running it symbolically), the union accelerators and their BVHs, and
//! the meshes' BVHs.

use crate::error::GpuError;
use crate::layout::{StackLimits, MESH_STACK};
use raymarch::accel::AccelKind;
use raymarch::compile::program::{kind, Depths, Instr};
use raymarch::compile::{flag, NO_ACCEL};
use raymarch::field::cells::{self, Cells};
use raymarch::field::CompiledSdf;
use raymarch::mesh::{SignMethod, TriMesh};
use raymarch::op;

/// What a compiled scene needs of the shader's stacks.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Needs {
    /// The program's stack depths: values, points, blend frames and
    /// repetition frames ([`StackLimits::values`], [`StackLimits::points`],
    /// [`StackLimits::blends`], [`StackLimits::repeats`]).
    pub depths: Depths,
    /// BVH traversal entries of the deepest accelerated union
    /// ([`StackLimits::traversal`]; the shader walks one union's BVH at a
    /// time: unions inside an accelerated union's children run naive).
    pub traversal: u32,
}

fn invalid(msg: String) -> GpuError {
    GpuError::InvalidScene(msg)
}

/// Checks that `sdf` is well formed (the core's structural check, then its
/// program, accelerators and meshes as the shader reads them), and measures
/// what it needs of the shader's stacks; refuses a scene that needs more
/// than `limits` hold, e.g. "the scene needs 40 value slots, but the GPU
/// shader holds at most 32".
pub fn check(sdf: &CompiledSdf, limits: &StackLimits) -> Result<Needs, GpuError> {
    sdf.check_structure().map_err(invalid)?;
    let (nodes, acc) = (&sdf.nodes, &sdf.accels);
    if acc.kind == AccelKind::Kdtree && !acc.unions.is_empty() {
        return Err(GpuError::Unsupported(
            "the kdtree accelerator (compile the scene with the naive or bvh accelerator)".into(),
        ));
    }
    for (i, m) in sdf.meshes.iter().enumerate() {
        check_mesh(i, m)?;
    }
    let bvh = crate::layout::walks_bvh(sdf);
    let mut traversal = 0;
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
            let need = bvh_need(sdf, u.root, n.count).map_err(|m| invalid(format!("union {}: {m}", n.accel)))?;
            traversal = traversal.max(need);
        }
    }
    let mut depths =
        program_depths(sdf, &sdf.program.code, &sdf.program.spans).map_err(|m| invalid(format!("program: {m}")))?;
    if let Some(c) = sdf.cells.as_deref() {
        let d = check_cells(sdf, c)?;
        depths = Depths {
            values: depths.values.max(d.values),
            points: depths.points.max(d.points),
            blends: depths.blends.max(d.blends),
            repeats: depths.repeats.max(d.repeats),
        };
    }
    let needs = Needs { depths, traversal };
    let d = needs.depths;
    let checks = [
        ("value slots", d.values, limits.values),
        (
            "point slots (transforms and domain operators nested in one another)",
            d.points,
            limits.points,
        ),
        (
            "blend frames (smooth unions of more than two children nested in one another)",
            d.blends,
            limits.blends,
        ),
        (
            "repetition frames (repetitions nested in one another)",
            d.repeats,
            limits.repeats,
        ),
        (
            "BVH traversal stack entries (the deepest accelerated union)",
            needs.traversal,
            limits.traversal,
        ),
    ];
    if let Some(&(what, needed, limit)) = checks.iter().find(|(_, needed, limit)| needed > limit) {
        return Err(GpuError::TooDeep { what, needed, limit });
    }
    Ok(needs)
}

/// Checks a flat program as the shader runs it (every node, material, span
/// and jump in range) and returns its stack depths, found by running it
/// symbolically: each instruction's effect on the four stacks, in order
/// (a repetition's jump back and an accelerated union's jump past its
/// children return to the depths of their targets, so one pass suffices).
pub fn program_depths(sdf: &CompiledSdf, code: &[Instr], spans: &[u32]) -> Result<Depths, String> {
    let (nodes, mats) = (&sdf.nodes, sdf.materials.len() as u32);
    let len = code.len() as u32;
    let mut cur = [0i64; 4];
    let mut max = [0i64; 4];
    const V: usize = 0;
    const P: usize = 1;
    const B: usize = 2;
    const R: usize = 3;
    for (pc, ins) in code.iter().enumerate() {
        let pc = pc as u32;
        let Some(n) = nodes.get(ins.node as usize) else {
            return Err(format!(
                "instruction {pc} names node {}, past the {} nodes",
                ins.node,
                nodes.len()
            ));
        };
        let (k, arg) = (ins.kind(), ins.arg());
        let bad = |what: &str| Err(format!("instruction {pc} (kind {k}, node {}): {what}", ins.node));
        let material = |m: u32| {
            if m < mats {
                Ok(())
            } else {
                Err(format!("instruction {pc} uses material {m}, past the {mats}"))
            }
        };
        // (stack, change, entries it needs first)
        let mut eff: [(usize, i64, i64); 3] = [(V, 0, 0); 3];
        match k {
            kind::LEAF | kind::EMPTY => {
                if k == kind::LEAF && !op::is_leaf(n.op) {
                    return bad("a leaf instruction on an operator");
                }
                material(arg)?;
                eff[0] = (V, 1, 0);
            }
            kind::TRANSLATED => {
                let translation = n.op == op::TRANSFORM && n.flags & flag::TRANSLATE != 0;
                if !translation || !nodes.get(ins.node as usize + 1).is_some_and(|l| op::is_leaf(l.op)) {
                    return bad("a translated leaf on a node that is no translation of a leaf");
                }
                material(arg)?;
                eff[0] = (V, 1, 0);
            }
            kind::PUSH => {
                if !op::maps_point(n.op) {
                    return bad("a point map on a node that maps no point");
                }
                eff[0] = (P, 1, 0);
            }
            kind::POP => eff = [(P, -1, 1), (V, 0, 1), (V, 0, 0)],
            kind::POST => {
                if !matches!(n.op, op::ROUND | op::ONION) {
                    return bad("a round or onion step on another node");
                }
                eff[0] = (V, 0, 1);
            }
            kind::RAISE => eff[0] = (V, 0, 1),
            kind::MIN | kind::COMBINE => eff[0] = (V, -1, 2),
            kind::SMOOTH2 | kind::SMOOTH2_RAISED => {
                material(arg)?;
                eff[0] = (V, -1, 2);
            }
            kind::GROUP => {
                if !(n.op == op::UNION || n.op == op::SMOOTH_UNION) {
                    return bad("a group on a node that is not a union");
                }
                let s = arg as u64;
                let end = s + 2 + 2 * n.count as u64;
                if end > spans.len() as u64 {
                    return bad("its spans run past the span table");
                }
                let sp = &spans[s as usize..end as usize];
                material(sp[0])?;
                let after = sp[1];
                if after <= pc || after > len {
                    return bad("it jumps outside the program");
                }
                if sp[2..].chunks(2).any(|c| c[0] <= pc || c[0] > c[1] || c[1] > after) {
                    return bad("a child's span lies outside its union");
                }
            }
            kind::BLEND => {
                material(arg)?;
                eff[0] = (B, 1, 0);
            }
            kind::OFFER => eff = [(V, -1, 1), (B, 0, 1), (V, 0, 0)],
            kind::BLEND_END => eff = [(B, -1, 1), (V, 1, 0), (V, 0, 0)],
            kind::REPEAT => {
                if n.op != op::REPEAT {
                    return bad("a repetition on another node");
                }
                material(arg)?;
                eff = [(R, 1, 0), (P, 1, 0), (V, 0, 0)];
            }
            kind::REPEAT_NEXT => {
                let start = pc.checked_sub(arg);
                let ok = start.is_some_and(|s| {
                    s > 0 && code[s as usize - 1].kind() == kind::REPEAT && code[s as usize - 1].node == ins.node
                });
                if !ok {
                    return bad("it jumps back to no repetition of its node");
                }
                eff = [(R, -1, 1), (P, -1, 1), (V, 0, 1)];
            }
            _ => return bad("an unknown kind"),
        }
        for (stack, change, need) in eff {
            if cur[stack] < need {
                return bad("a stack underflows");
            }
            cur[stack] += change;
            max[stack] = max[stack].max(cur[stack]);
        }
    }
    if cur != [1, 0, 0, 0] {
        return Err(format!("the program ends with stacks {cur:?}, not one value"));
    }
    Ok(Depths {
        values: max[V] as u32,
        points: max[P] as u32,
        blends: max[B] as u32,
        repeats: max[R] as u32,
    })
}

/// Checks the cells as the shader reads them (every entry's program or
/// block in range, blocks after their parents, every program well formed)
/// and returns the largest stack depths of their programs.
fn check_cells(sdf: &CompiledSdf, c: &Cells) -> Result<Depths, GpuError> {
    if c.empty_steps {
        return Err(GpuError::Unsupported(
            "cells whose empty cells answer with their bound (Cells::empty_steps)".into(),
        ));
    }
    let bad = |m: String| invalid(format!("cells: {m}"));
    if c.levels > 5 || !c.entries.len().is_multiple_of(64) || (c.levels > 0 && c.entries.is_empty()) {
        return Err(bad(format!("{} levels over {} entries", c.levels, c.entries.len())));
    }
    let programs = c.programs.len() as u32;
    for (i, e) in c.entries.iter().enumerate() {
        let ok = match e.tag & cells::TAG_KIND {
            cells::SPLIT => {
                e.value as usize > i && e.value.is_multiple_of(64) && e.value as usize + 64 <= c.entries.len()
            }
            cells::PROGRAM => e.value < programs,
            cells::EMPTY => e.tag >> 2 < programs,
            _ => false,
        };
        if !ok {
            return Err(bad(format!("entry {i} ({e:?}) names no program or later block")));
        }
    }
    let mut depths = Depths::default();
    let mut all = vec![&c.outside[..]];
    for (i, &[start, len]) in c.programs.iter().enumerate() {
        let Some(code) = c.code.get(start as usize..start as usize + len as usize) else {
            return Err(bad(format!("program {i} runs past the {} instructions", c.code.len())));
        };
        all.push(code);
    }
    for code in all.into_iter().filter(|code| !code.is_empty()) {
        let d = program_depths(sdf, code, &[]).map_err(|m| bad(format!("a program: {m}")))?;
        depths = Depths {
            values: depths.values.max(d.values),
            points: depths.points.max(d.points),
            blends: depths.blends.max(d.blends),
            repeats: depths.repeats.max(d.repeats),
        };
    }
    Ok(depths)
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
