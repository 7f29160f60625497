//! Compilation: the SDF tree validated and flattened into a node array
//! ([`CompiledTree`]) that every consumer reads (the evaluator, the
//! accelerators' builder, the GPU upload). It knows nothing of the
//! accelerators: `crate::field` builds them over the compiled tree.
//!
//! Nodes are plain `#[repr(C)]` records ([`Node`]), so the array can be
//! uploaded to a GPU as it is. Children are listed in [`CompiledTree::links`].

use crate::geom::Aabb;
use crate::material::Material;
use crate::mesh::{SignMethod, TriMesh};
use crate::op::{self, Exactness};
use crate::sdf::domain::warp_lipschitz;
use crate::sdf::ops::{smin, BLEND_CAPACITY};
use crate::sdf::{Animation, Sdf, Transform};
use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use std::sync::Arc;
mod check;

/// Material index meaning "inherit from the parent".
pub const INHERIT: u32 = u32::MAX;
/// Accelerator index meaning "none".
pub const NO_ACCEL: u32 = u32::MAX;

/// Node flags.
pub mod flag {
    /// The node's value is the exact distance.
    pub const EXACT: u32 = 1;
    /// The node's distance is unsigned (no inside).
    pub const UNSIGNED: u32 = 2;
}

/// One node of the compiled tree: 112 bytes, GPU-uploadable.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Node {
    /// Operation code: a primitive ([`crate::sdf::shape::code`]) or an operator ([`op`]).
    pub op: u32,
    /// Material set here, or [`INHERIT`].
    pub material: u32,
    /// First child in [`CompiledTree::links`].
    pub first: u32,
    /// Number of children.
    pub count: u32,
    /// Accelerator over the children (unions), or [`NO_ACCEL`].
    pub accel: u32,
    /// [`flag`] bits.
    pub flags: u32,
    /// Lipschitz bound of the node's value.
    pub lipschitz: f32,
    /// Padding to 16 bytes.
    pub _pad: u32,
    /// Packed parameters (layout per op).
    pub params: [f32; 12],
    /// Bounding box minimum (w unused).
    pub bounds_min: [f32; 4],
    /// Bounding box maximum (w unused).
    pub bounds_max: [f32; 4],
}

impl Node {
    /// The node's bounding box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb::new(
            Vec3::new(self.bounds_min[0], self.bounds_min[1], self.bounds_min[2]),
            Vec3::new(self.bounds_max[0], self.bounds_max[1], self.bounds_max[2]),
        )
    }

    /// Whether the node's value is exact or a bound.
    pub fn exactness(&self) -> Exactness {
        if self.flags & flag::EXACT != 0 {
            Exactness::Exact
        } else {
            Exactness::Bound
        }
    }
}

/// A compile error: where in the tree, and what.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{path}: {message}")]
pub struct CompileError {
    /// Path of the offending node or field, in scene-file notation (`union[3].sphere.radius`).
    pub path: String,
    /// What was expected and what was found.
    pub message: String,
}

/// Deepest tree [`CompiledTree::new`] accepts by default, counted in
/// [`Sdf`] nodes from the root to a leaf (every wrapper counts: transform,
/// material, round...). Compilation and evaluation recurse once per level,
/// so the depth is bounded to keep them far from the end of the stack; a
/// scene file cannot nest deeper than about 63 nodes of 5 levels each
/// (`scene::MAX_DEPTH`), well inside it.
pub const MAX_DEPTH: usize = 512;

/// CompileLimits on what a tree may hold.
#[derive(Clone, Copy, Debug)]
pub struct CompileLimits {
    /// Most nodes in the compiled tree.
    pub max_nodes: usize,
    /// Most copies one limited repetition may make.
    pub max_repeat: u64,
    /// Deepest tree, in [`Sdf`] levels (see [`MAX_DEPTH`]).
    pub max_depth: usize,
    /// Most copies of one child a single distance query may evaluate
    /// through nested repetitions: each repetition evaluates its child in
    /// up to two cells per repeated axis (the neighbour check), so nesting
    /// multiplies the cost. 4096 allows four nested 3-axis repetitions.
    pub max_cells: u64,
}

impl Default for CompileLimits {
    fn default() -> Self {
        CompileLimits {
            max_nodes: 4_000_000,
            max_repeat: 1_000_000,
            max_depth: MAX_DEPTH,
            max_cells: 4096,
        }
    }
}

/// The flattened SDF tree with its materials, meshes and motion.
#[derive(Clone, Debug)]
pub struct CompiledTree {
    /// All nodes; [`CompiledTree::root`] is the entry.
    pub nodes: Vec<Node>,
    /// Child lists: node `n`'s children are `links[n.first .. n.first + n.count]`.
    pub links: Vec<u32>,
    /// The root node.
    pub root: u32,
    /// The material table; index 0 is the default material.
    pub materials: Vec<Material>,
    /// The meshes that `MESH` nodes index (each with its own triangle BVH).
    pub meshes: Vec<Arc<TriMesh>>,
    /// The animated `TRANSFORM` nodes and their motion: [`CompiledTree::set_time`]
    /// rewrites their parameters. Their boxes hold the motion at every time.
    pub animated: Vec<(u32, Arc<Animation>)>,
    /// The time the animated nodes are set to, in seconds.
    pub time: f32,
}

impl CompiledTree {
    /// Compiles `sdf` with a material table (index 0 is the default).
    pub fn new(sdf: &Sdf, materials: Vec<Material>, limits: CompileLimits) -> Result<CompiledTree, CompileError> {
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
        let root = c.compile(sdf, &mut String::new())?;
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

    /// Poses every animated node at time `t` (seconds): only their
    /// transform parameters change, never a box, a link or an accelerator,
    /// so a GPU copy needs only the node array again.
    pub fn set_time(&mut self, t: f32) {
        let t = if t.is_finite() { t } else { 0.0 };
        self.time = t;
        for (id, a) in &self.animated {
            self.nodes[*id as usize].params = transform_params(&a.at(t));
        }
    }

    /// True when some node moves with time.
    pub fn is_animated(&self) -> bool {
        !self.animated.is_empty()
    }

    /// The root node.
    pub fn root_node(&self) -> &Node {
        &self.nodes[self.root as usize]
    }

    /// Bounding box of the whole tree.
    pub fn bounds(&self) -> Aabb {
        self.root_node().bounds()
    }

    /// Lipschitz bound of the whole tree.
    pub fn lipschitz(&self) -> f32 {
        self.root_node().lipschitz
    }

    /// The children of node `n`.
    #[inline]
    pub fn children(&self, n: &Node) -> &[u32] {
        &self.links[n.first as usize..(n.first + n.count) as usize]
    }

    /// Node evaluations of one distance query without accelerators, at
    /// most: every node once, times the cells of the repetitions above it
    /// (each repeated axis evaluates its child in two cells). What the fuzz
    /// target and its corpus replay use to skip rendering merely slow scenes.
    pub fn query_cost(&self) -> u64 {
        fn cost(sdf: &CompiledTree, i: u32, cells: u64) -> u64 {
            let n = &sdf.nodes[i as usize];
            let cells = if n.op == op::REPEAT {
                let repeated = (0..3).filter(|&a| n.params[a] > 0.0 && n.params[3 + a] != 1.0).count();
                cells.saturating_mul(1 << repeated)
            } else {
                cells
            };
            sdf.children(n)
                .iter()
                .fold(cells, |sum, &c| sum.saturating_add(cost(sdf, c, cells)))
        }
        cost(self, self.root, 1)
    }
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

fn err(path: &str, field: &str, message: impl Into<String>) -> CompileError {
    let path = match (path.is_empty(), field.is_empty()) {
        (_, true) => path.to_string(),
        (true, false) => field.to_string(),
        (false, false) => format!("{path}.{field}"),
    };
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
fn check_transform(t: &Transform, path: &str, prefix: &str) -> Result<(), CompileError> {
    if !(t.translation.is_finite()) {
        return Err(err(path, &format!("{prefix}translate"), "must be finite"));
    }
    if !(t.rotation.is_finite() && (t.rotation.length() - 1.0).abs() < 1e-3) {
        return Err(err(path, &format!("{prefix}rotate"), "must be a finite unit rotation"));
    }
    if !(t.scale.is_finite() && t.scale.min_element() > 0.0) {
        return Err(err(
            path,
            &format!("{prefix}scale"),
            format!("every factor must be > 0, got {:?}", t.scale.to_array()),
        ));
    }
    Ok(())
}

/// The parameters of a `TRANSFORM` node: the inverse rotation, the
/// translation, the scale and the distance factor.
fn transform_params(t: &Transform) -> [f32; 12] {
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
    fn push(&mut self, op: u32, params: [f32; 12], path: &str) -> Result<u32, CompileError> {
        if self.nodes.len() >= self.limits.max_nodes {
            return Err(err(
                path,
                "",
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

    fn node(&self, id: u32) -> &Node {
        &self.nodes[id as usize]
    }

    fn compile(&mut self, sdf: &Sdf, path: &mut String) -> Result<u32, CompileError> {
        if self.depth >= self.limits.max_depth {
            // The path is as deep as the tree; its first steps say where.
            let mut shown: String = path.chars().take(120).collect();
            if shown.len() < path.len() {
                shown.push_str("...");
            }
            return Err(err(
                &shown,
                "",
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

    fn segment(path: &mut String, s: &str) {
        if !path.is_empty() && !s.starts_with('[') {
            path.push('.');
        }
        path.push_str(s);
    }

    fn compile_list(&mut self, children: &[Sdf], key: &str, path: &mut String) -> Result<Vec<u32>, CompileError> {
        if children.is_empty() {
            return Err(err(path, key, "must have at least one child"));
        }
        let mark = path.len();
        let mut ids = Vec::with_capacity(children.len());
        for (i, c) in children.iter().enumerate() {
            path.truncate(mark);
            Self::segment(path, &format!("{key}[{i}]"));
            ids.push(self.compile(c, path)?);
        }
        path.truncate(mark);
        Ok(ids)
    }

    fn compile_inner(&mut self, sdf: &Sdf, path: &mut String) -> Result<u32, CompileError> {
        use crate::sdf::ops::Blend;
        let smooth_params = |k: f32, blend: Blend| {
            let mut p = [0.0; 12];
            p[0] = k;
            p[1] = blend.code();
            p
        };
        match sdf {
            Sdf::Shape(s) => {
                s.validate()
                    .map_err(|e| err(path, &format!("{}.{}", s.key(), e.field), e.message))?;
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
                let ids = self.compile_list(cs, key, path)?;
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
                    return Err(err(path, &format!("{key}.k"), format!("must be >= 0, got {k}")));
                }
                let code = match sdf {
                    Sdf::SmoothUnion { .. } => op::SMOOTH_UNION,
                    Sdf::SmoothIntersect { .. } => op::SMOOTH_INTERSECT,
                    _ => op::SMOOTH_SUBTRACT,
                };
                let id = self.push(code, smooth_params(*k, *blend), path)?;
                let ids = self.compile_list(children, &format!("{key}.children"), path)?;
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
                check_transform(t, path, "")?;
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
                check_transform(&a.base, path, "")?;
                for (i, k) in a.keys.iter().enumerate() {
                    let at = format!("animate.keyframes[{i}]");
                    if !k.time.is_finite() || (i > 0 && k.time <= a.keys[i - 1].time) {
                        return Err(err(path, &format!("{at}.time"), "times must be finite and increasing"));
                    }
                    check_transform(&a.pose(k), path, &format!("{at}."))?;
                }
                for (key, p) in [("spin", a.spin.map(|s| s.period)), ("bob", a.bob.map(|b| b.period))] {
                    if p.is_some_and(|p| !(p.is_finite() && p > 0.0)) {
                        return Err(err(path, &format!("animate.{key}.period"), "must be > 0"));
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
                    return Err(err(path, key, format!("must be >= 0, got {r}")));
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
                    return Err(err(path, "elongate.size", "every component must be >= 0"));
                }
                let id = self.push(op::ELONGATE, [h.x, h.y, h.z, 0., 0., 0., 0., 0., 0., 0., 0., 0.], path)?;
                Self::segment(path, "elongate.child");
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let b = cn.bounds().inflate_by(*h);
                Ok(self.finish(
                    id,
                    &[c],
                    b,
                    cn.lipschitz,
                    Exactness::Bound,
                    cn.flags & flag::UNSIGNED != 0,
                ))
            }
            Sdf::Mirror(axes, child) => {
                let f = |b: bool| if b { 1.0 } else { 0.0 };
                let id = self.push(
                    op::MIRROR,
                    [f(axes[0]), f(axes[1]), f(axes[2]), 0., 0., 0., 0., 0., 0., 0., 0., 0.],
                    path,
                )?;
                Self::segment(path, "mirror.child");
                let c = self.compile(child, path)?;
                let cn = *self.node(c);
                let mut b = cn.bounds();
                for (a, _) in axes.iter().enumerate().filter(|(_, on)| **on) {
                    let m = b.max[a].abs().max(b.min[a].abs());
                    b.min[a] = -m;
                    b.max[a] = m;
                }
                Ok(self.finish(
                    id,
                    &[c],
                    b,
                    cn.lipschitz,
                    Exactness::Bound,
                    cn.flags & flag::UNSIGNED != 0,
                ))
            }
            Sdf::Repeat { spacing, count, child } => {
                if !(spacing.is_finite() && spacing.min_element() >= 0.0 && spacing.max_element() > 0.0) {
                    return Err(err(
                        path,
                        "repeat.spacing",
                        "components must be >= 0 and at least one > 0",
                    ));
                }
                if let Some(n) = count {
                    if n.contains(&0) {
                        return Err(err(path, "repeat.count", "every count must be >= 1"));
                    }
                    let total = (0..3)
                        .filter(|&a| spacing[a] > 0.0)
                        .map(|a| n[a] as u64)
                        .product::<u64>();
                    if total > self.limits.max_repeat {
                        return Err(err(
                            path,
                            "repeat.count",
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
                        "repeat",
                        format!(
                            "nested repetitions would evaluate their child {} times per query, more than the limit of {}",
                            outer.saturating_mul(factor),
                            self.limits.max_cells
                        ),
                    ));
                }
                self.cells = outer * factor;
                Self::segment(path, "repeat.child");
                let c = self.compile(child, path);
                self.cells = outer;
                let c = c?;
                path.truncate(path.len() - ".child".len().min(path.len()));
                let cn = *self.node(c);
                let cb = cn.bounds();
                // The neighbour check sees the two nearest copies per axis, so a
                // child must stay within its own cell for the result to hold.
                for a in 0..3 {
                    let s = spacing[a];
                    if s > 0.0 && !(cb.min[a] >= -0.5 * s - 1e-6 && cb.max[a] <= 0.5 * s + 1e-6) {
                        return Err(err(
                            path,
                            "spacing",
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
                let mut b = cb;
                for a in 0..3 {
                    if spacing[a] > 0.0 {
                        match count {
                            Some(n) => {
                                let ext = (n[a] as f32 - 1.0) * 0.5 * spacing[a];
                                b.min[a] -= ext;
                                b.max[a] += ext;
                            }
                            None => {
                                b.min[a] = f32::NEG_INFINITY;
                                b.max[a] = f32::INFINITY;
                            }
                        }
                    }
                }
                Ok(self.finish(
                    id,
                    &[c],
                    b,
                    cn.lipschitz,
                    Exactness::Bound,
                    cn.flags & flag::UNSIGNED != 0,
                ))
            }
            Sdf::Twist(k, child) | Sdf::Bend(k, child) => {
                let twist = matches!(sdf, Sdf::Twist(..));
                let key = if twist { "twist" } else { "bend" };
                if !k.is_finite() {
                    return Err(err(path, &format!("{key}.rate"), "must be finite"));
                }
                let id = self.push(if twist { op::TWIST } else { op::BEND }, [0.0; 12], path)?;
                Self::segment(path, &format!("{key}.child"));
                let c = self.compile(child, path)?;
                path.truncate(path.len() - ".child".len());
                let cn = *self.node(c);
                let cb = cn.bounds();
                if !cb.is_finite() {
                    return Err(err(path, "child", "must be bounded (a finite bounding box)"));
                }
                // Largest distance from the warp axis (Y for twist, Z for bend).
                let r = cb
                    .corners()
                    .iter()
                    .map(|c| {
                        if twist {
                            glam::Vec2::new(c.x, c.z).length()
                        } else {
                            glam::Vec2::new(c.x, c.y).length()
                        }
                    })
                    .fold(0.0f32, f32::max);
                let lip = warp_lipschitz(*k, r);
                let b = if twist {
                    Aabb::new(Vec3::new(-r, cb.min.y, -r), Vec3::new(r, cb.max.y, r))
                } else {
                    Aabb::new(Vec3::new(-r, -r, cb.min.z), Vec3::new(r, r, cb.max.z))
                };
                let n = &mut self.nodes[id as usize];
                n.params[0] = *k;
                n.params[1] = r;
                n.params[2] = lip;
                Ok(self.finish(
                    id,
                    &[c],
                    b,
                    cn.lipschitz,
                    Exactness::Bound,
                    cn.flags & flag::UNSIGNED != 0,
                ))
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
                        "material",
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
