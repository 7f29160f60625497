//! Lowering: an [`Sdf`] tree checked and flattened into [`Node`]s, with
//! each node's box, Lipschitz bound and exactness.

use super::bounds;
use super::{flag, CompileError, CompileLimits, CompiledTree, Node, INHERIT, NO_ACCEL};
use crate::geom::Aabb;
use crate::material::Material;
use crate::mesh::{SignMethod, TriMesh};
use crate::node_path::Seg;
use crate::op::{self, Exactness};
use crate::sdf::domain::warp_lipschitz;
use crate::sdf::ops::{smin, BLEND_CAPACITY};
use crate::sdf::{Animation, Sdf, Transform};
use glam::Vec3;
use std::sync::Arc;

/// Steps of the path a too-deep error shows (its first ones: they say where).
const SHOWN_STEPS: usize = 40;

/// Compiles `sdf` with the material table `materials`.
pub(super) fn lower(sdf: &Sdf, materials: Vec<Material>, limits: CompileLimits) -> Result<CompiledTree, CompileError> {
    let mut c = Compiler {
        nodes: Vec::new(),
        links: Vec::new(),
        materials: materials.len() as u32,
        limits,
        depth: 0,
        cells: 1,
        meshes: Vec::new(),
        animated: Vec::new(),
    };
    let root = c.compile(sdf, &mut vec![Seg::key("root")])?;
    Ok(CompiledTree {
        nodes: c.nodes,
        links: c.links,
        root,
        materials,
        meshes: c.meshes,
        animated: c.animated,
        time: 0.0,
    })
}

struct Compiler {
    nodes: Vec<Node>,
    links: Vec<u32>,
    materials: u32,
    limits: CompileLimits,
    /// Levels of the tree above the node being compiled.
    depth: usize,
    /// Copies of the node being compiled that one query evaluates (the
    /// product of the enclosing repetitions' cells).
    cells: u64,
    /// The mesh table (each mesh once, however often the tree uses it).
    meshes: Vec<Arc<TriMesh>>,
    /// The animated transform nodes.
    animated: Vec<(u32, Arc<Animation>)>,
}

/// The error at `path` followed by the member keys `tail`.
fn err(path: &[Seg], tail: &[&str], message: impl Into<String>) -> CompileError {
    let mut path = path.to_vec();
    path.extend(tail.iter().map(|k| Seg::key(k)));
    CompileError {
        path,
        message: message.into(),
    }
}

/// The most the smooth union of `n` children (the sorted fold of [`smin`]
/// over at most [`BLEND_CAPACITY`] of them) lies below its nearest
/// child. Each blend lowers less the lower the running value already is, so
/// the worst case is every child at the same value: fold that case.
fn smooth_union_depth(k: f32, blend: crate::sdf::Blend, n: usize) -> f32 {
    let mut d = 0.0f32;
    for _ in 1..n.min(BLEND_CAPACITY) {
        d = smin(d, 0.0, k, blend).0;
    }
    -d
}

/// Checks a transform's channels; `prefix` goes before the field names.
fn check_transform(t: &Transform, path: &[Seg]) -> Result<(), CompileError> {
    if !(t.translation.is_finite()) {
        return Err(err(path, &["translate"], "must be finite"));
    }
    if !(t.rotation.is_finite() && (t.rotation.length() - 1.0).abs() < 1e-3) {
        return Err(err(path, &["rotate"], "must be a finite unit rotation"));
    }
    if !(t.scale.is_finite() && t.scale.min_element() > 0.0) {
        let [x, y, z] = t.scale.to_array();
        // A uniform scale is one number in a scene file.
        let message = if x == y && y == z {
            format!("must be > 0, got {x}")
        } else {
            format!("every component must be > 0, got [{x}, {y}, {z}]")
        };
        return Err(err(path, &["scale"], message));
    }
    Ok(())
}

/// The parameters of a `TRANSFORM` node: the inverse rotation, the
/// translation, the scale and the distance factor.
pub(super) fn transform_params(t: &Transform) -> [f32; 12] {
    let inv = t.rotation.inverse();
    [
        inv.x,
        inv.y,
        inv.z,
        inv.w,
        t.translation.x,
        t.translation.y,
        t.translation.z,
        t.scale.x,
        t.scale.y,
        t.scale.z,
        t.distance_factor(),
        0.0,
    ]
}

fn v4(v: Vec3) -> [f32; 4] {
    [v.x, v.y, v.z, 0.0]
}

impl Compiler {
    fn push(&mut self, op: u32, params: [f32; 12], path: &[Seg]) -> Result<u32, CompileError> {
        if self.nodes.len() >= self.limits.max_nodes {
            return Err(err(
                path,
                &[],
                format!("the scene has more than {} nodes", self.limits.max_nodes),
            ));
        }
        let zero = [0.0; 4];
        self.nodes.push(Node {
            op,
            material: INHERIT,
            first: 0,
            count: 0,
            accel: NO_ACCEL,
            flags: 0,
            lipschitz: 1.0,
            _pad: 0,
            params,
            bounds_min: zero,
            bounds_max: zero,
        });
        Ok(self.nodes.len() as u32 - 1)
    }

    fn finish(
        &mut self,
        id: u32,
        children: &[u32],
        bounds: Aabb,
        lipschitz: f32,
        exact: Exactness,
        unsigned: bool,
    ) -> u32 {
        let first = self.links.len() as u32;
        self.links.extend_from_slice(children);
        let n = &mut self.nodes[id as usize];
        n.first = first;
        n.count = children.len() as u32;
        n.bounds_min = v4(bounds.min);
        n.bounds_max = v4(bounds.max);
        n.lipschitz = lipschitz;
        n.flags = if exact == Exactness::Exact { flag::EXACT } else { 0 } | if unsigned { flag::UNSIGNED } else { 0 };
        id
    }

    /// Finishes a domain operator over child `c` with box `b`: its value is
    /// a bound, with the child's Lipschitz bound and sign convention.
    fn finish_domain(&mut self, id: u32, c: u32, b: Aabb) -> u32 {
        let cn = *self.node(c);
        self.finish(
            id,
            &[c],
            b,
            cn.lipschitz,
            Exactness::Bound,
            cn.flags & flag::UNSIGNED != 0,
        )
    }

    fn node(&self, id: u32) -> &Node {
        &self.nodes[id as usize]
    }

    fn compile(&mut self, sdf: &Sdf, path: &mut Vec<Seg>) -> Result<u32, CompileError> {
        if self.depth >= self.limits.max_depth {
            // The path is as deep as the tree; its first steps say where.
            let shown = &path[..path.len().min(SHOWN_STEPS)];
            return Err(err(
                shown,
                &[],
                format!("the tree is nested deeper than {} levels", self.limits.max_depth),
            ));
        }
        self.depth += 1;
        let mark = path.len();
        let r = self.compile_inner(sdf, path);
        path.truncate(mark);
        self.depth -= 1;
        r
    }

    fn compile_list(&mut self, children: &[Sdf], keys: &[&str], path: &mut Vec<Seg>) -> Result<Vec<u32>, CompileError> {
        if children.is_empty() {
            return Err(err(path, keys, "must have at least one child"));
        }
        let mark = path.len();
        path.extend(keys.iter().map(|k| Seg::key(k)));
        let mut ids = Vec::with_capacity(children.len());
        for (i, c) in children.iter().enumerate() {
            path.push(Seg::Index(i));
            ids.push(self.compile(c, path)?);
            path.pop();
        }
        path.truncate(mark);
        Ok(ids)
    }

    fn compile_inner(&mut self, sdf: &Sdf, path: &mut Vec<Seg>) -> Result<u32, CompileError> {
        use crate::sdf::ops::Blend;
        let smooth_params = |k: f32, blend: Blend| {
            let mut p = [0.0; 12];
            p[0] = k;
            p[1] = blend.code();
            p
        };
        match sdf {
            Sdf::Shape(s) => {
                s.validate().map_err(|e| err(path, &[s.key(), e.field], e.message))?;
                let (code, params) = s.encode();
                let id = self.push(code, params, path)?;
                Ok(self.finish(id, &[], s.bounds(), 1.0, s.exactness(), s.is_unsigned()))
            }
            Sdf::Union(cs) | Sdf::Intersect(cs) | Sdf::Subtract(cs) | Sdf::Xor(cs) => {
                let key = sdf.key();
                let code = match sdf {
                    Sdf::Union(_) => op::UNION,
                    Sdf::Intersect(_) => op::INTERSECT,
                    Sdf::Subtract(_) => op::SUBTRACT,
                    _ => op::XOR,
                };
                let id = self.push(code, [0.0; 12], path)?;
                let ids = self.compile_list(cs, &[key], path)?;
                let boxes = ids.iter().map(|&i| self.node(i).bounds());
                let bounds = match code {
                    op::UNION | op::XOR => boxes.fold(Aabb::EMPTY, Aabb::union),
                    op::INTERSECT => boxes.fold(Aabb::INFINITE, Aabb::intersect),
                    _ => self.node(ids[0]).bounds(),
                };
                let (lip, exact) = self.combine(&ids);
                // A union of one child is that child; anything else is exact only outside.
                let exact = if ids.len() == 1 { exact } else { Exactness::Bound };
                Ok(self.finish(id, &ids, bounds, lip, exact, false))
            }
            Sdf::SmoothUnion { k, blend, children }
            | Sdf::SmoothIntersect { k, blend, children }
            | Sdf::SmoothSubtract { k, blend, children } => {
                let key = sdf.key();
                if !(k.is_finite() && *k >= 0.0) {
                    return Err(err(path, &[key, "k"], format!("must be >= 0, got {k}")));
                }
                let code = match sdf {
                    Sdf::SmoothUnion { .. } => op::SMOOTH_UNION,
                    Sdf::SmoothIntersect { .. } => op::SMOOTH_INTERSECT,
                    _ => op::SMOOTH_SUBTRACT,
                };
                let id = self.push(code, smooth_params(*k, *blend), path)?;
                let ids = self.compile_list(children, &[key, "children"], path)?;
                // A blend of two lowers the distance by at most k, so the
                // surface stays within k of the children's boxes. The n-ary
                // union folds several blends and may go deeper.
                let boxes = ids.iter().map(|&i| self.node(i).bounds().inflate(*k));
                let bounds = match code {
                    op::SMOOTH_UNION => {
                        let depth = smooth_union_depth(*k, *blend, ids.len());
                        ids.iter()
                            .map(|&i| self.node(i).bounds().inflate(depth))
                            .fold(Aabb::EMPTY, Aabb::union)
                    }
                    op::SMOOTH_INTERSECT => boxes.fold(Aabb::INFINITE, Aabb::intersect),
                    _ => self.node(ids[0]).bounds().inflate(*k),
                };
                let (lip, _) = self.combine(&ids);
                Ok(self.finish(id, &ids, bounds, lip, Exactness::Bound, false))
            }
            Sdf::Transform(t, child) => {
                check_transform(t, path)?;
                let id = self.push(op::TRANSFORM, transform_params(t), path)?;
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let exact = if t.is_uniform() {
                    cn.exactness()
                } else {
                    Exactness::Bound
                };
                Ok(self.finish(
                    id,
                    &[c],
                    t.bounds(cn.bounds()),
                    cn.lipschitz,
                    exact,
                    cn.flags & flag::UNSIGNED != 0,
                ))
            }
            Sdf::Animate(a, child) => {
                check_transform(&a.base, path)?;
                for (i, k) in a.keys.iter().enumerate() {
                    let mut at = path.clone();
                    at.extend([Seg::key("animate"), Seg::key("keyframes"), Seg::Index(i)]);
                    if !k.time.is_finite() || (i > 0 && k.time <= a.keys[i - 1].time) {
                        return Err(err(&at, &["time"], "times must be finite and increasing"));
                    }
                    check_transform(&a.pose(k), &at)?;
                }
                let spin = a.spin.map(|s| (s.period, s.phase));
                for (key, motion) in [("spin", spin), ("bob", a.bob.map(|b| (b.period, b.phase)))] {
                    let Some((period, phase)) = motion else { continue };
                    if !(period.is_finite() && period > 0.0) {
                        let message = format!("must be > 0 seconds, got {period}");
                        return Err(err(path, &["animate", key, "period"], message));
                    }
                    if !phase.is_finite() {
                        return Err(err(
                            path,
                            &["animate", key, "phase"],
                            format!("must be finite, got {phase}"),
                        ));
                    }
                }
                let id = self.push(op::TRANSFORM, transform_params(&a.at(0.0)), path)?;
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let exact = if a.is_uniform() {
                    cn.exactness()
                } else {
                    Exactness::Bound
                };
                self.animated.push((id, a.clone()));
                Ok(self.finish(
                    id,
                    &[c],
                    a.sweep(cn.bounds()),
                    cn.lipschitz,
                    exact,
                    cn.flags & flag::UNSIGNED != 0,
                ))
            }
            Sdf::Round(r, child) | Sdf::Onion(r, child) => {
                let (key, code) = if matches!(sdf, Sdf::Round(..)) {
                    ("round", op::ROUND)
                } else {
                    ("onion", op::ONION)
                };
                if !(r.is_finite() && *r >= 0.0) {
                    return Err(err(path, &[key], format!("must be >= 0, got {r}")));
                }
                let mut params = [0.0; 12];
                params[0] = *r;
                let id = self.push(code, params, path)?;
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let b = cn.bounds().inflate(*r);
                Ok(self.finish(id, &[c], b, cn.lipschitz, cn.exactness(), false))
            }
            Sdf::Elongate(h, child) => {
                if !(h.is_finite() && h.min_element() >= 0.0) {
                    let [x, y, z] = h.to_array();
                    return Err(err(
                        path,
                        &["elongate", "size"],
                        format!("every component must be >= 0, got [{x}, {y}, {z}]"),
                    ));
                }
                let id = self.push(op::ELONGATE, [h.x, h.y, h.z, 0., 0., 0., 0., 0., 0., 0., 0., 0.], path)?;
                path.extend([Seg::key("elongate"), Seg::key("child")]);
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let b = cn.bounds().inflate_by(*h);
                Ok(self.finish_domain(id, c, b))
            }
            Sdf::Mirror(axes, child) => {
                let f = |b: bool| if b { 1.0 } else { 0.0 };
                let id = self.push(
                    op::MIRROR,
                    [f(axes[0]), f(axes[1]), f(axes[2]), 0., 0., 0., 0., 0., 0., 0., 0., 0.],
                    path,
                )?;
                path.extend([Seg::key("mirror"), Seg::key("child")]);
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let b = bounds::mirror(cn.bounds(), *axes);
                Ok(self.finish_domain(id, c, b))
            }
            Sdf::Repeat { spacing, count, child } => {
                if !(spacing.is_finite() && spacing.min_element() >= 0.0 && spacing.max_element() > 0.0) {
                    return Err(err(
                        path,
                        &["repeat", "spacing"],
                        "components must be >= 0 and at least one > 0",
                    ));
                }
                if let Some(n) = count {
                    if n.contains(&0) {
                        return Err(err(path, &["repeat", "count"], "every count must be >= 1"));
                    }
                    let total = (0..3)
                        .filter(|&a| spacing[a] > 0.0)
                        .map(|a| n[a] as u64)
                        .product::<u64>();
                    if total > self.limits.max_repeat {
                        return Err(err(
                            path,
                            &["repeat", "count"],
                            format!("{total} copies exceed the limit of {}", self.limits.max_repeat),
                        ));
                    }
                }
                let cnt = count.map(|n| n.map(|x| x as f32)).unwrap_or([0.0; 3]);
                let params = [
                    spacing.x, spacing.y, spacing.z, cnt[0], cnt[1], cnt[2], 0., 0., 0., 0., 0., 0.,
                ];
                let id = self.push(op::REPEAT, params, path)?;
                // Two cells per repeated axis (one where a count is 1).
                let factor = (0..3)
                    .filter(|&a| spacing[a] > 0.0 && count.is_none_or(|n| n[a] > 1))
                    .fold(1u64, |f, _| f * 2);
                let outer = self.cells;
                if outer.saturating_mul(factor) > self.limits.max_cells {
                    return Err(err(
                        path,
                        &["repeat"],
                        format!(
                            "nested repetitions would evaluate their child {} times per query, more than the limit of {}",
                            outer.saturating_mul(factor),
                            self.limits.max_cells
                        ),
                    ));
                }
                self.cells = outer * factor;
                path.extend([Seg::key("repeat"), Seg::key("child")]);
                let c = self.compile(child, path);
                self.cells = outer;
                let c = c?;
                path.pop();
                let cn = *self.node(c);
                let cb = cn.bounds();
                // The neighbour check sees the two nearest copies per axis, so a
                // child must stay within its own cell for the result to hold.
                for a in 0..3 {
                    let s = spacing[a];
                    if s > 0.0 && !(cb.min[a] >= -0.5 * s - 1e-6 && cb.max[a] <= 0.5 * s + 1e-6) {
                        return Err(err(
                            path,
                            &["spacing"],
                            format!(
                                "the child spans [{}, {}] on axis {}, wider than its cell [{}, {}]",
                                cb.min[a],
                                cb.max[a],
                                ["x", "y", "z"][a],
                                -0.5 * s,
                                0.5 * s
                            ),
                        ));
                    }
                }
                let b = bounds::repeat(cb, *spacing, *count);
                Ok(self.finish_domain(id, c, b))
            }
            Sdf::Twist(k, child) | Sdf::Bend(k, child) => {
                let twist = matches!(sdf, Sdf::Twist(..));
                let key = if twist { "twist" } else { "bend" };
                if !k.is_finite() {
                    return Err(err(path, &[key, "rate"], "must be finite"));
                }
                let id = self.push(if twist { op::TWIST } else { op::BEND }, [0.0; 12], path)?;
                path.extend([Seg::key(key), Seg::key("child")]);
                let c = self.compile(child, path)?;
                path.pop();
                let cn = *self.node(c);
                let cb = cn.bounds();
                if !cb.is_finite() {
                    return Err(err(path, &["child"], "must be bounded (a finite bounding box)"));
                }
                let (r, b) = bounds::warp(cb, twist);
                let lip = warp_lipschitz(*k, r);
                let n = &mut self.nodes[id as usize];
                n.params[0] = *k;
                n.params[1] = r;
                n.params[2] = lip;
                Ok(self.finish_domain(id, c, b))
            }
            Sdf::Mesh(m) => {
                let index = match self.meshes.iter().position(|x| Arc::ptr_eq(x, m)) {
                    Some(i) => i,
                    None => {
                        self.meshes.push(m.clone());
                        self.meshes.len() - 1
                    }
                };
                let mut params = [0.0; 12];
                params[0] = index as f32;
                let id = self.push(op::MESH, params, path)?;
                let signed = m.sign_method() == SignMethod::PseudoNormal;
                // Exact either way: the Euclidean distance, signed when closed.
                Ok(self.finish(id, &[], m.bounds(), 1.0, Exactness::Exact, !signed))
            }
            Sdf::Material(m, child) => {
                if *m >= self.materials {
                    return Err(err(
                        path,
                        &["material"],
                        format!("material {m} is not in the table of {}", self.materials),
                    ));
                }
                let c = self.compile(child, path)?;
                let n = &mut self.nodes[c as usize];
                if n.material == INHERIT {
                    n.material = *m;
                }
                Ok(c)
            }
        }
    }

    fn combine(&self, ids: &[u32]) -> (f32, Exactness) {
        ids.iter().fold((0.0f32, Exactness::Exact), |(l, e), &i| {
            let n = self.node(i);
            (l.max(n.lipschitz), e.and(n.exactness()))
        })
    }
}
