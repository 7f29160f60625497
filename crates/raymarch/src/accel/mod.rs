//! Acceleration of large unions: "the distance, and the material, at p"
//! for a union or smooth-union node, answered by the naive loop over every
//! child (the reference), or by a BVH or a KD-tree over the children's boxes.
//!
//! # The interface
//!
//! An accelerator knows a union only by its children's boxes and a way to
//! evaluate a child ([`Children`]); never by op codes or nodes. The layer
//! above (`crate::field`) adds one structure per union with more than
//! [`MIN_CHILDREN`] children ([`Accels::add_union`]) and asks it which
//! children to evaluate: [`Accels::query`] offers to a [`Gather`] the
//! children that can change the result at `p`. Children whose box is infinite or empty (planes, infinite
//! repetition) are not in the structures: they sit in a per-union "always"
//! list and are offered first.
//!
//! Every structure relies on one promise of [`Children::value`]: a
//! child's value is at least the distance from `p` to its box when `p` is
//! outside it. So a child, a BVH node or a KD cell whose box does not hold
//! `p` and is at or beyond [`Gather::cutoff`] can be skipped without
//! changing the result (a box holding `p` never is: inside, a child's value
//! may be negative), and with
//! `far = f32::INFINITY` a query equals the naive loop exactly (same
//! distance bits, same material).
//!
//! # `far`: a safe step instead of the exact distance
//!
//! With a finite `far`, a query may stop early when everything it has not
//! offered is far away (the BVH: beyond the root box; the KD-tree: beyond
//! the root cell, or beyond the walls of and the gap around the leaf holding
//! `p`). It reports that lower bound `lo` with [`Gather::offer_bound`], and
//! does so only when `lo >= far + reach` and `lo + reach <= cutoff`, so that
//! [`Gather::finish`] returns exactly `lo - reach` (see `bounded_step`).
//! The contract, for exact value `T`: the result lies in `[min(T, far), T]`;
//! it is `T` whenever `T < far`, and otherwise a safe sphere-tracing step of
//! at least `far`. `far = f32::INFINITY` is always exact.
//!
//! All storage is flat (`Vec`s of `#[repr(C)]` POD records, shared by every
//! union of the scene) so that a GPU backend can upload it, and a query
//! allocates nothing: it walks with a fixed stack of [`STACK`] entries.

mod bvh;
mod gather;
mod kdtree;
mod naive;

pub use bvh::{Bvh, BvhNode};
pub use gather::{blend_pair, Blender, Counters, Gather, Nearest, Sample, BLEND_CAPACITY};
pub use kdtree::{KdNode, KdTree};

use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Unions with more children than this get a structure; smaller ones are
/// looped over.
pub const MIN_CHILDREN: u32 = 8;

/// "No structure": a union looped over, or a tree with no finite child.
pub const NONE: u32 = u32::MAX;

/// Depth of the traversal stacks; the builders keep every tree shallower.
pub const STACK: usize = 64;

/// Which accelerator answers union queries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum AccelKind {
    /// Every child evaluated at every step (the baseline).
    #[default]
    Naive,
    /// Bounding volume hierarchy over the children's boxes.
    Bvh,
    /// KD-tree over the children's boxes.
    Kdtree,
    /// No union structure: the scene's program pruned per cell of a grid
    /// (`field::cells`).
    Cells,
}

impl std::fmt::Display for AccelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AccelKind::Naive => "naive",
            AccelKind::Bvh => "bvh",
            AccelKind::Kdtree => "kdtree",
            AccelKind::Cells => "cells",
        })
    }
}

/// The accelerator of one union node (indexed by the node's `accel`): 48
/// bytes, GPU-uploadable.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct UnionAccel {
    /// Root of the union's tree in the pool of [`Accels::kind`], or
    /// [`NONE`] when no child has a finite box.
    pub root: u32,
    /// First entry of the union's "always" list in [`Accels::always`].
    pub always_first: u32,
    /// Number of children in the "always" list.
    pub always_count: u32,
    /// How far a child still blends: `support · k` for a smooth union, 0 for
    /// a hard one.
    pub reach: f32,
    /// Box of the tree (w unused): for the BVH the children's boxes, for the
    /// KD-tree the root cell (the children's boxes inflated by `reach`).
    pub bounds_min: [f32; 4],
    /// Upper corner of the tree's box (w unused).
    pub bounds_max: [f32; 4],
}

impl UnionAccel {
    /// The box of the tree.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb::new(
            Vec3::new(self.bounds_min[0], self.bounds_min[1], self.bounds_min[2]),
            Vec3::new(self.bounds_max[0], self.bounds_max[1], self.bounds_max[2]),
        )
    }
}

/// The accelerators built over a compiled tree's large unions.
#[derive(Clone, Debug, Default)]
pub struct Accels {
    /// The kind that was built.
    pub kind: AccelKind,
    /// One record per accelerated union, indexed by the node's `accel`.
    pub unions: Vec<UnionAccel>,
    /// Children (positions in their union's child list) evaluated at every
    /// query because their box is infinite or empty.
    pub always: Vec<u32>,
    /// The BVH node pool of every union (empty unless the kind is BVH).
    pub bvh: Bvh,
    /// The KD-tree node pool of every union (empty unless the kind is KD-tree).
    pub kdtree: KdTree,
}

impl Accels {
    /// True unless the kind is naive (no structure is queried).
    #[inline]
    pub fn is_active(&self) -> bool {
        self.kind != AccelKind::Naive
    }

    /// No structure yet: [`Accels::add_union`] adds one per union.
    pub fn new(kind: AccelKind) -> Accels {
        Accels {
            kind,
            ..Accels::default()
        }
    }

    /// Builds the structure of one union from its children's boxes, and
    /// returns its index for [`Accels::query`]. `reach` is how far a child
    /// still blends (`support · k` for a smooth union, 0 for a hard one).
    /// Children whose box is infinite or empty go in the union's "always" list.
    pub fn add_union(&mut self, boxes: &[Aabb], reach: f32) -> u32 {
        let count = boxes.len() as u32;
        let (finite, always): (Vec<u32>, Vec<u32>) =
            (0..count).partition(|&j| boxes[j as usize].is_finite() && !boxes[j as usize].is_empty());
        let always_first = self.always.len() as u32;
        self.always.extend_from_slice(&always);
        let (root, bounds) = if finite.is_empty() {
            (NONE, Aabb::EMPTY)
        } else if matches!(self.kind, AccelKind::Bvh | AccelKind::Cells) {
            self.bvh.build(boxes, &finite)
        } else {
            self.kdtree.build(boxes, &finite, reach)
        };
        self.unions.push(UnionAccel {
            root,
            always_first,
            always_count: always.len() as u32,
            reach,
            bounds_min: [bounds.min.x, bounds.min.y, bounds.min.z, 0.0],
            bounds_max: [bounds.max.x, bounds.max.y, bounds.max.z, 0.0],
        });
        self.unions.len() as u32 - 1
    }

    /// Offers to `g` every child of the union with structure `accel` (or
    /// [`NONE`]: the naive loop over its `count` children) that can affect
    /// the result at `p`. With `far = f32::INFINITY` the result of `g` is
    /// exact; with a finite `far` the query may instead report, through
    /// [`Gather::offer_bound`], a lower bound of at least `far` on everything
    /// it skipped (see the module documentation).
    #[allow(clippy::too_many_arguments)]
    pub fn query<S: Sample, G: Gather<S>, K: Children<S>>(
        &self,
        accel: u32,
        kids: &K,
        count: u32,
        p: Vec3,
        far: f32,
        c: &mut Counters,
        g: &mut G,
    ) {
        if accel == NONE || !self.is_active() {
            return naive::query(kids, count, c, g);
        }
        let u = &self.unions[accel as usize];
        let always = u.always_first as usize..(u.always_first + u.always_count) as usize;
        for &j in &self.always[always] {
            let (d, s) = kids.value(j, c);
            g.offer(d, j, s);
        }
        if u.root == NONE {
            return;
        }
        let q = Query { kids, p, far };
        match self.kind {
            // Cells keep a BVH over the large unions for points outside the grid.
            AccelKind::Bvh | AccelKind::Cells => self.bvh.query(u, &q, c, g),
            _ => self.kdtree.query(u, &q, c, g),
        }
    }
}

/// The children of one union as an accelerator sees them: boxes, and values
/// at the query point. An accelerator knows nothing else of the scene.
pub trait Children<S> {
    /// The box of child `j`.
    fn child_box(&self, j: u32) -> Aabb;
    /// Child `j`'s value and sample at the query point. The promise every
    /// structure relies on: outside its box, the value is at least the
    /// distance to the box.
    fn value(&self, j: u32, c: &mut Counters) -> (f32, S);
}

/// Whether a lower bound `lo` on every child not yet offered lets a query
/// stop with a safe step: the gather's result is then `lo - reach`, at least
/// `far` and at most the exact value (for a smooth union, a child at `lo`
/// may blend with the nearest one and lower it by up to `reach`; with
/// `lo + reach <= cutoff` nothing offered is nearer than `lo`).
#[inline]
fn bounded_step(lo: f32, far: f32, reach: f32, cutoff: f32) -> bool {
    lo > 0.0 && lo >= far + reach && lo + reach <= cutoff
}

/// Whether a box `box_d` away from `p` (0 when `p` is in it) holds nothing
/// below `cutoff`. A box around `p` may hold negative values (`p` inside a
/// child), so it is never skipped.
#[inline]
fn beyond(box_d: f32, cutoff: f32) -> bool {
    box_d > 0.0 && box_d >= cutoff
}

/// What a tree walk needs to evaluate the children of one union at `p`.
struct Query<'a, K> {
    kids: &'a K,
    p: Vec3,
    far: f32,
}

impl<K> Query<'_, K> {
    /// The box of child `j`.
    #[inline]
    fn child_box<S>(&self, j: u32) -> Aabb
    where
        K: Children<S>,
    {
        self.kids.child_box(j)
    }

    /// Offers child `j`, whose box is `box_d` away, unless the box alone
    /// shows that it cannot change the result.
    #[inline]
    fn offer<S: Sample, G: Gather<S>>(&self, j: u32, box_d: f32, c: &mut Counters, g: &mut G)
    where
        K: Children<S>,
    {
        if beyond(box_d, g.cutoff()) {
            return;
        }
        let (d, s) = self.kids.value(j, c);
        g.offer(d, j, s);
    }
}

#[cfg(test)]
pub(crate) mod testing;
