//! Lowering: an [`Sdf`] tree checked and flattened into [`Node`]s, with
//! each node's box, Lipschitz bound and exactness. The walk keeps its own stack
//! of frames on the heap (see `Compiler::compile`), so any depth up to
//! [`CompileLimits::max_depth`] compiles on any thread.

use super::bounds;
use super::{flag, CompileError, CompileLimits, CompiledTree, Node, INHERIT, NO_ACCEL};
use crate::geom::Aabb;
use crate::material::Material;
use crate::mesh::{Shading, SignMethod, TriMesh};
use crate::node_path::Seg;
use crate::op::{self, Exactness};
use crate::sdf::domain::warp_lipschitz;
use crate::sdf::ops::{smin, BLEND_CAPACITY};
use crate::sdf::{Animation, Sdf, Transform};
use glam::{Quat, Vec3};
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
        cells: 1,
        meshes: Vec::new(),
        animated: Vec::new(),
    };
    let root = c.compile(sdf)?;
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
    /// Copies of the node being compiled that one query evaluates (the
    /// product of the enclosing repetitions' cells).
    cells: u64,
    /// The mesh table (each mesh once, however often the tree uses it).
    meshes: Vec<Arc<TriMesh>>,
    /// The animated transform nodes.
    animated: Vec<(u32, Arc<Animation>)>,
}

/// The path of the node being compiled, made only for an error (a deep
/// tree's path is long).
type PathFn<'a> = &'a dyn Fn() -> Vec<Seg>;

/// A node of the tree being compiled, on the walk's explicit stack (one per
/// level, from the root).
struct Frame<'a> {
    sdf: &'a Sdf,
    /// Its node, or [`NO_NODE`] for a material.
    id: u32,
    /// Where its children's nodes start in the walk's stack of finished ids.
    start: usize,
    /// The repetition cells around it, restored when it is finished.
    cells: u64,
}

/// The "node" of a material, which makes none of its own.
const NO_NODE: u32 = u32::MAX;

/// The path from the root to the node on top of `stack`, at most `limit`
/// steps of it: each frame's child being compiled is the next one after
/// those finished.
fn path(stack: &[Frame], limit: usize) -> Vec<Seg> {
    let mut out = vec![Seg::key("root")];
    for w in stack.windows(2) {
        if out.len() >= limit {
            break;
        }
        let (parent, child) = (w[0].sdf, w[1].start - w[0].start);
        match parent {
            Sdf::Union(_) | Sdf::Intersect(_) | Sdf::Subtract(_) | Sdf::Xor(_) => {
                out.extend([Seg::key(parent.key()), Seg::Index(child)]);
            }
            Sdf::SmoothUnion { .. } | Sdf::SmoothIntersect { .. } | Sdf::SmoothSubtract { .. } => {
                out.extend([Seg::key(parent.key()), Seg::key("children"), Seg::Index(child)]);
            }
            Sdf::Elongate(..) | Sdf::Mirror(..) | Sdf::Repeat { .. } | Sdf::Twist(..) | Sdf::Bend(..) => {
                out.extend([Seg::key(parent.key()), Seg::key("child")]);
            }
            // A scene file writes these as keys of the child's own object.
            Sdf::Transform(..) | Sdf::Animate(..) | Sdf::Round(..) | Sdf::Onion(..) | Sdf::Material(..) => {}
            Sdf::Shape(_) | Sdf::Mesh(..) => unreachable!("a leaf has no children"),
        }
    }
    out.truncate(limit);
    out
}

/// The error at `path` followed by the member keys `tail`.
fn err(path: PathFn, tail: &[&str], message: impl Into<String>) -> CompileError {
    let mut path = path();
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

/// Checks a transform's channels: the field that is wrong, and why.
fn check_transform(t: &Transform) -> Result<(), (&'static str, String)> {
    if !(t.translation.is_finite()) {
        return Err(("translate", "must be finite".into()));
    }
    if !(t.rotation.is_finite() && (t.rotation.length() - 1.0).abs() < 1e-3) {
        return Err(("rotate", "must be a finite unit rotation".into()));
    }
    if !(t.scale.is_finite() && t.scale.min_element() > 0.0) {
        let [x, y, z] = t.scale.to_array();
        // A uniform scale is one number in a scene file.
        let message = if x == y && y == z {
            format!("must be > 0, got {x}")
        } else {
            format!("every component must be > 0, got [{x}, {y}, {z}]")
        };
        return Err(("scale", message));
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
    fn push(&mut self, op: u32, params: [f32; 12], path: PathFn) -> Result<u32, CompileError> {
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
        self.finish_one(id, c, b, false)
    }

    /// Finishes a one-child node over `c` with box `b`, with the child's
    /// Lipschitz bound and sign convention; its value is exact where the
    /// child's is if `keeps_exact` (a uniform transform), else a bound.
    fn finish_one(&mut self, id: u32, c: u32, b: Aabb, keeps_exact: bool) -> u32 {
        let cn = *self.node(c);
        let exact = if keeps_exact { cn.exactness() } else { Exactness::Bound };
        self.finish(id, &[c], b, cn.lipschitz, exact, cn.flags & flag::UNSIGNED != 0)
    }

    fn node(&self, id: u32) -> &Node {
        &self.nodes[id as usize]
    }

    /// Compiles the tree under `root` without recursion: an explicit stack
    /// holds one [`Frame`] per level, so the depth is bounded by
    /// [`CompileLimits::max_depth`] and memory, never by the thread's stack.
    /// Nodes are numbered as a recursive walk would number them: a node
    /// before its children, children in order.
    fn compile(&mut self, root: &Sdf) -> Result<u32, CompileError> {
        let mut stack: Vec<Frame> = Vec::new();
        // The ids of the finished children of every open frame, in order.
        let mut ids: Vec<u32> = Vec::new();
        let mut next = Some(root);
        loop {
            if let Some(sdf) = next.take() {
                stack.push(Frame {
                    sdf,
                    id: NO_NODE,
                    start: ids.len(),
                    cells: self.cells,
                });
                if stack.len() > self.limits.max_depth {
                    // The path is as deep as the tree; its first steps say where.
                    return Err(err(
                        &|| path(&stack, SHOWN_STEPS),
                        &[],
                        format!("the tree is nested deeper than {} levels", self.limits.max_depth),
                    ));
                }
                let id = self.open(sdf, &|| path(&stack, usize::MAX))?;
                if let Some(top) = stack.last_mut() {
                    top.id = id;
                }
            }
            let Some(top) = stack.last() else {
                unreachable!("the root's frame is popped only to return");
            };
            let kids = top.sdf.children();
            let done = ids.len() - top.start;
            if done < kids.len() {
                next = Some(&kids[done]);
                continue;
            }
            let id = self.close(top.sdf, top.id, &ids[top.start..], &|| path(&stack, usize::MAX))?;
            let (start, cells) = (top.start, top.cells);
            stack.pop();
            self.cells = cells;
            ids.truncate(start);
            if stack.is_empty() {
                return Ok(id);
            }
            ids.push(id);
        }
    }

    /// Checks `sdf`'s own fields and pushes its node, before its children
    /// are compiled; a leaf is finished here. Returns the node, or
    /// [`NO_NODE`] for a material (which sets its child's instead).
    fn open(&mut self, sdf: &Sdf, path: PathFn) -> Result<u32, CompileError> {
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
                let code = match sdf {
                    Sdf::Union(_) => op::UNION,
                    Sdf::Intersect(_) => op::INTERSECT,
                    Sdf::Subtract(_) => op::SUBTRACT,
                    _ => op::XOR,
                };
                let id = self.push(code, [0.0; 12], path)?;
                if cs.is_empty() {
                    return Err(err(path, &[sdf.key()], "must have at least one child"));
                }
                Ok(id)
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
                if children.is_empty() {
                    return Err(err(path, &[key, "children"], "must have at least one child"));
                }
                Ok(id)
            }
            Sdf::Transform(t, _) => {
                check_transform(t).map_err(|(f, m)| err(path, &[f], m))?;
                self.push(op::TRANSFORM, transform_params(t), path)
            }
            Sdf::Animate(a, _) => {
                check_transform(&a.base).map_err(|(f, m)| err(path, &[f], m))?;
                for (i, k) in a.keys.iter().enumerate() {
                    let at = || {
                        let mut at = path();
                        at.extend([Seg::key("animate"), Seg::key("keyframes"), Seg::Index(i)]);
                        at
                    };
                    if !k.time.is_finite() || (i > 0 && k.time <= a.keys[i - 1].time) {
                        return Err(err(&at, &["time"], "times must be finite and increasing"));
                    }
                    check_transform(&a.pose(k)).map_err(|(f, m)| err(&at, &[f], m))?;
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
                self.push(op::TRANSFORM, transform_params(&a.at(0.0)), path)
            }
            Sdf::Round(r, _) | Sdf::Onion(r, _) => {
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
                self.push(code, params, path)
            }
            Sdf::Elongate(h, _) => {
                if !(h.is_finite() && h.min_element() >= 0.0) {
                    let [x, y, z] = h.to_array();
                    return Err(err(
                        path,
                        &["elongate", "size"],
                        format!("every component must be >= 0, got [{x}, {y}, {z}]"),
                    ));
                }
                self.push(op::ELONGATE, [h.x, h.y, h.z, 0., 0., 0., 0., 0., 0., 0., 0., 0.], path)
            }
            Sdf::Mirror(axes, _) => {
                let f = |b: bool| if b { 1.0 } else { 0.0 };
                self.push(
                    op::MIRROR,
                    [f(axes[0]), f(axes[1]), f(axes[2]), 0., 0., 0., 0., 0., 0., 0., 0., 0.],
                    path,
                )
            }
            Sdf::Repeat { spacing, count, .. } => {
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
                // Restored from the frame when the repetition is finished.
                self.cells = outer * factor;
                Ok(id)
            }
            Sdf::Twist(k, _) | Sdf::Bend(k, _) => {
                let twist = matches!(sdf, Sdf::Twist(..));
                let key = if twist { "twist" } else { "bend" };
                if !k.is_finite() {
                    return Err(err(path, &[key, "rate"], "must be finite"));
                }
                self.push(if twist { op::TWIST } else { op::BEND }, [0.0; 12], path)
            }
            Sdf::Mesh(m, shading) => {
                let index = match self.meshes.iter().position(|x| Arc::ptr_eq(x, m)) {
                    Some(i) => i,
                    None => {
                        self.meshes.push(m.clone());
                        self.meshes.len() - 1
                    }
                };
                let mut params = [0.0; 12];
                params[0] = index as f32;
                params[1] = (*shading == Shading::Smooth) as u32 as f32;
                let id = self.push(op::MESH, params, path)?;
                let signed = m.sign_method() == SignMethod::PseudoNormal;
                // Exact either way: the Euclidean distance, signed when closed.
                Ok(self.finish(id, &[], m.bounds(), 1.0, Exactness::Exact, !signed))
            }
            Sdf::Material(m, _) => {
                if *m >= self.materials {
                    return Err(err(
                        path,
                        &["material"],
                        format!("material {m} is not in the table of {}", self.materials),
                    ));
                }
                Ok(NO_NODE)
            }
        }
    }

    /// Finishes node `id` of `sdf` once its children are compiled (their
    /// nodes are `ids`, in order): its links, box, Lipschitz bound and
    /// exactness. Returns the node that stands for `sdf`.
    fn close(&mut self, sdf: &Sdf, id: u32, ids: &[u32], path: PathFn) -> Result<u32, CompileError> {
        match sdf {
            Sdf::Shape(_) | Sdf::Mesh(..) => Ok(id),
            Sdf::Union(_) | Sdf::Intersect(_) | Sdf::Subtract(_) | Sdf::Xor(_) => {
                let boxes = ids.iter().map(|&i| self.node(i).bounds());
                let bounds = match sdf {
                    Sdf::Union(_) | Sdf::Xor(_) => boxes.fold(Aabb::EMPTY, Aabb::union),
                    Sdf::Intersect(_) => boxes.fold(Aabb::INFINITE, Aabb::intersect),
                    _ => self.node(ids[0]).bounds(),
                };
                let (lip, exact) = self.combine(ids);
                // A union of one child is that child; anything else is exact only outside.
                let exact = if ids.len() == 1 { exact } else { Exactness::Bound };
                Ok(self.finish(id, ids, bounds, lip, exact, false))
            }
            Sdf::SmoothUnion { k, blend, .. }
            | Sdf::SmoothIntersect { k, blend, .. }
            | Sdf::SmoothSubtract { k, blend, .. } => {
                // A blend of two lowers the distance by at most k, so the
                // surface stays within k of the children's boxes. The n-ary
                // union folds several blends and may go deeper.
                let boxes = ids.iter().map(|&i| self.node(i).bounds().inflate(*k));
                let bounds = match sdf {
                    Sdf::SmoothUnion { .. } => {
                        let depth = smooth_union_depth(*k, *blend, ids.len());
                        ids.iter()
                            .map(|&i| self.node(i).bounds().inflate(depth))
                            .fold(Aabb::EMPTY, Aabb::union)
                    }
                    Sdf::SmoothIntersect { .. } => boxes.fold(Aabb::INFINITE, Aabb::intersect),
                    _ => self.node(ids[0]).bounds().inflate(*k),
                };
                let (lip, _) = self.combine(ids);
                Ok(self.finish(id, ids, bounds, lip, Exactness::Bound, false))
            }
            Sdf::Transform(t, _) => {
                let b = t.bounds(self.node(ids[0]).bounds());
                let id = self.finish_one(id, ids[0], b, t.is_uniform());
                if t.rotation == Quat::IDENTITY && t.scale == Vec3::ONE {
                    self.nodes[id as usize].flags |= flag::TRANSLATE;
                }
                Ok(id)
            }
            Sdf::Animate(a, _) => {
                let b = a.sweep(self.node(ids[0]).bounds());
                self.animated.push((id, a.clone()));
                Ok(self.finish_one(id, ids[0], b, a.is_uniform()))
            }
            Sdf::Round(r, _) | Sdf::Onion(r, _) => {
                let cn = *self.node(ids[0]);
                let b = cn.bounds().inflate(*r);
                Ok(self.finish(id, ids, b, cn.lipschitz, cn.exactness(), false))
            }
            Sdf::Elongate(h, _) => {
                let b = self.node(ids[0]).bounds().inflate_by(*h);
                Ok(self.finish_domain(id, ids[0], b))
            }
            Sdf::Mirror(axes, _) => {
                let b = bounds::mirror(self.node(ids[0]).bounds(), *axes);
                Ok(self.finish_domain(id, ids[0], b))
            }
            Sdf::Repeat { spacing, count, .. } => {
                let cb = self.node(ids[0]).bounds();
                // The neighbour check sees the two nearest copies per axis, so a
                // child must stay within its own cell for the result to hold.
                for a in 0..3 {
                    let s = spacing[a];
                    if s > 0.0 && !(cb.min[a] >= -0.5 * s - 1e-6 && cb.max[a] <= 0.5 * s + 1e-6) {
                        return Err(err(
                            path,
                            &["repeat", "spacing"],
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
                Ok(self.finish_domain(id, ids[0], b))
            }
            Sdf::Twist(k, _) | Sdf::Bend(k, _) => {
                let twist = matches!(sdf, Sdf::Twist(..));
                let cb = self.node(ids[0]).bounds();
                if !cb.is_finite() {
                    return Err(err(
                        path,
                        &[sdf.key(), "child"],
                        "must be bounded (a finite bounding box)",
                    ));
                }
                let (r, b) = bounds::warp(cb, twist);
                let lip = warp_lipschitz(*k, r);
                let n = &mut self.nodes[id as usize];
                n.params[0] = *k;
                n.params[1] = r;
                n.params[2] = lip;
                Ok(self.finish_domain(id, ids[0], b))
            }
            Sdf::Material(m, _) => {
                let c = ids[0];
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
