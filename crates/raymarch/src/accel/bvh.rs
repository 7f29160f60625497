//! Bounding volume hierarchy over a union's children: a binned SAH build and
//! a branch-and-bound nearest-distance query.
//!
//! The query visits the nearer child box first and skips every subtree whose
//! box is off `p` and at or beyond [`Gather::cutoff`]: outside its box, a
//! child's value is never below its box distance, so the result is the
//! naive one.

use super::{beyond, bounded_step, Query, UnionAccel, STACK};
use super::{Children, Counters, Gather, Sample};
use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::{Vec3, Vec3A};

/// SAH bins per axis (fewer for small nodes: see [`bin_count`]).
const BINS: usize = 16;
/// Most children in a leaf.
const LEAF_MAX: usize = 4;
/// Cost of visiting a node, relative to evaluating one child.
const TRAVERSAL_COST: f32 = 0.5;
/// Below this depth, splits are SAH; at and beyond it, object medians, so
/// that every tree stays under [`STACK`] levels for up to 2^28 children.
const SAH_DEPTH: usize = 32;

/// One BVH node: 32 bytes, GPU-uploadable.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct BvhNode {
    /// Box minimum.
    pub min: [f32; 3],
    /// Leaf: the first entry in [`Bvh::items`]. Interior: the second child
    /// (the first child is the next node).
    pub offset: u32,
    /// Box maximum.
    pub max: [f32; 3],
    /// Leaf: the number of children (at least 1). Interior: 0.
    pub count: u32,
}

impl BvhNode {
    /// The node's box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb::new(Vec3::from_array(self.min), Vec3::from_array(self.max))
    }
}

/// The BVH nodes of every union of a scene, in one pool.
#[derive(Clone, Debug, Default)]
pub struct Bvh {
    /// All nodes; each union's tree is a depth-first run starting at its root.
    pub nodes: Vec<BvhNode>,
    /// Leaf contents: positions of children in their union's child list.
    pub items: Vec<u32>,
}

/// A box in SIMD lanes, for the build's inner loops.
#[derive(Clone, Copy)]
struct Span {
    min: Vec3A,
    max: Vec3A,
}

impl Span {
    const EMPTY: Span = Span {
        min: Vec3A::INFINITY,
        max: Vec3A::NEG_INFINITY,
    };

    #[inline]
    fn union(self, o: Span) -> Span {
        Span {
            min: self.min.min(o.min),
            max: self.max.max(o.max),
        }
    }

    #[inline]
    fn grow(self, p: Vec3A) -> Span {
        Span {
            min: self.min.min(p),
            max: self.max.max(p),
        }
    }

    #[inline]
    fn area(self) -> f32 {
        let e = (self.max - self.min).max(Vec3A::ZERO);
        2.0 * (e.x * e.y + e.y * e.z + e.z * e.x)
    }

    fn aabb(self) -> Aabb {
        Aabb::new(self.min.into(), self.max.into())
    }
}

/// A child being sorted into the tree.
#[derive(Clone, Copy)]
struct Item {
    span: Span,
    centroid: Vec3A,
    j: u32,
}

#[derive(Clone, Copy)]
struct Bin {
    span: Span,
    count: usize,
}

/// The SAH bins of the three axes, reused from node to node.
type Bins = [[Bin; BINS]; 3];

const EMPTY_BIN: Bin = Bin {
    span: Span::EMPTY,
    count: 0,
};

impl Bvh {
    /// Builds a tree over the children `members` (positions into `boxes`,
    /// every one finite) and returns its root and box.
    pub(super) fn build(&mut self, boxes: &[Aabb], members: &[u32]) -> (u32, Aabb) {
        let mut items: Vec<Item> = members
            .iter()
            .map(|&j| {
                let b = boxes[j as usize];
                let span = Span {
                    min: b.min.into(),
                    max: b.max.into(),
                };
                Item {
                    span,
                    centroid: (span.min + span.max) * 0.5,
                    j,
                }
            })
            .collect();
        let root = self.nodes.len() as u32;
        self.nodes.reserve(2 * items.len());
        self.items.reserve(items.len());
        let (bounds, cb) = extents(&items);
        let mut bins = [[EMPTY_BIN; BINS]; 3];
        self.node(&mut items, bounds, cb, 0, &mut bins);
        (root, bounds.aabb())
    }

    fn leaf(&mut self, id: usize, items: &[Item]) {
        self.nodes[id].offset = self.items.len() as u32;
        self.nodes[id].count = items.len() as u32;
        self.items.extend(items.iter().map(|it| it.j));
    }

    /// Adds the subtree over `items`, whose boxes span `bounds` and whose
    /// centroids span `cb`.
    fn node(&mut self, items: &mut [Item], bounds: Span, cb: Span, depth: usize, bins: &mut Bins) {
        debug_assert!(depth < STACK - 1);
        let id = self.nodes.len();
        self.nodes.push(BvhNode {
            min: Vec3::from(bounds.min).to_array(),
            offset: 0,
            max: Vec3::from(bounds.max).to_array(),
            count: 0,
        });
        let n = items.len();
        if n == 1 {
            return self.leaf(id, items);
        }
        let ext = cb.max - cb.min;
        let axis = ext.max_position();
        let mid = if ext[axis] <= 0.0 {
            // Every centroid coincides: no plane separates them.
            if n <= LEAF_MAX {
                return self.leaf(id, items);
            }
            n / 2
        } else if depth >= SAH_DEPTH {
            median(items, axis)
        } else {
            match sah(items, &bounds, &cb, bins) {
                Some((cost, a, b)) => {
                    if n <= LEAF_MAX && n as f32 <= cost {
                        return self.leaf(id, items);
                    }
                    let nb = bin_count(n);
                    let scale = nb as f32 / ext[a];
                    let m = partition(items, |it| bin(it.centroid[a], cb.min[a], scale, nb) <= b);
                    if m == 0 || m == n {
                        median(items, a)
                    } else {
                        m
                    }
                }
                None => median(items, axis),
            }
        };
        let (left, right) = items.split_at_mut(mid);
        let (lb, lcb) = extents(left);
        self.node(left, lb, lcb, depth + 1, bins);
        self.nodes[id].offset = self.nodes.len() as u32;
        let (rb, rcb) = extents(right);
        self.node(right, rb, rcb, depth + 1, bins);
    }

    /// Offers the children that can change the result at `q.p`, nearest box first.
    pub(super) fn query<S: Sample, G: Gather<S>, K: Children<S>>(
        &self,
        u: &UnionAccel,
        q: &Query<K>,
        c: &mut Counters,
        g: &mut G,
    ) {
        let p = q.p;
        let root_d = self.nodes[u.root as usize].bounds().distance(p);
        if bounded_step(root_d, q.far, u.reach, g.cutoff()) {
            // Every child is at least root_d away: a safe step, nothing evaluated.
            g.offer_bound(root_d);
            return;
        }
        let mut stack = [(0u32, 0.0f32); STACK];
        stack[0] = (u.root, root_d);
        let mut sp = 1;
        while sp > 0 {
            sp -= 1;
            let (i, d) = stack[sp];
            if beyond(d, g.cutoff()) {
                continue;
            }
            c.visits += 1;
            let node = &self.nodes[i as usize];
            if node.count > 0 {
                let items = &self.items[node.offset as usize..(node.offset + node.count) as usize];
                for &j in items {
                    q.offer(j, q.child_box(j).distance(p), c, g);
                }
                continue;
            }
            let (l, r) = (i + 1, node.offset);
            let dl = self.nodes[l as usize].bounds().distance(p);
            let dr = self.nodes[r as usize].bounds().distance(p);
            let (near, far) = if dl <= dr {
                ((l, dl), (r, dr))
            } else {
                ((r, dr), (l, dl))
            };
            let cut = g.cutoff();
            if !beyond(far.1, cut) {
                stack[sp] = far;
                sp += 1;
            }
            if !beyond(near.1, cut) {
                stack[sp] = near;
                sp += 1;
            }
        }
    }
}

/// The span of the items' boxes and of their centroids.
fn extents(items: &[Item]) -> (Span, Span) {
    items.iter().fold((Span::EMPTY, Span::EMPTY), |(b, c), it| {
        (b.union(it.span), c.grow(it.centroid))
    })
}

#[inline]
fn bin(x: f32, min: f32, scale: f32, nb: usize) -> usize {
    (((x - min) * scale) as usize).min(nb - 1)
}

/// Bins for a node of `n` children: a few per child, at most [`BINS`]
/// (most nodes are small, and the sweep costs per bin).
#[inline]
fn bin_count(n: usize) -> usize {
    (2 * n).clamp(2, BINS)
}

/// Moves the items for which `left` holds to the front; returns how many.
fn partition(items: &mut [Item], left: impl Fn(&Item) -> bool) -> usize {
    let mut m = 0;
    for i in 0..items.len() {
        if left(&items[i]) {
            items.swap(i, m);
            m += 1;
        }
    }
    m
}

/// Splits at the median centroid on `axis`; returns the size of the left half.
fn median(items: &mut [Item], axis: usize) -> usize {
    let mid = items.len() / 2;
    items.select_nth_unstable_by(mid, |a, b| a.centroid[axis].total_cmp(&b.centroid[axis]));
    mid
}

/// The cheapest binned SAH split over the three axes: (cost relative to
/// evaluating one child, axis, last bin of the left side).
fn sah(items: &[Item], bounds: &Span, cb: &Span, all: &mut Bins) -> Option<(f32, usize, usize)> {
    let area = bounds.area();
    let inv_area = if area > 0.0 { 1.0 / area } else { 0.0 };
    let ext = cb.max - cb.min;
    // Zero on a flat axis: everything falls in bin 0 and no plane is tried.
    let nb = bin_count(items.len());
    let scale = Vec3A::select(ext.cmpgt(Vec3A::ZERO), nb as f32 / ext, Vec3A::ZERO);
    // One pass bins the items on all three axes.
    for row in all.iter_mut() {
        row[..nb].fill(EMPTY_BIN);
    }
    for it in items {
        for (a, row) in all.iter_mut().enumerate() {
            let b = &mut row[bin(it.centroid[a], cb.min[a], scale[a], nb)];
            b.span = b.span.union(it.span);
            b.count += 1;
        }
    }
    let mut best: Option<(f32, usize, usize)> = None;
    for (a, row) in all.iter().enumerate() {
        if ext[a] <= 0.0 {
            continue;
        }
        // Sweep from the right to get the cost of everything right of each plane.
        let mut right_area = [0.0f32; BINS];
        let mut right_count = [0usize; BINS];
        let mut acc = EMPTY_BIN;
        for k in (1..nb).rev() {
            acc.span = acc.span.union(row[k].span);
            acc.count += row[k].count;
            right_area[k] = acc.span.area();
            right_count[k] = acc.count;
        }
        let mut left = EMPTY_BIN;
        for k in 0..nb - 1 {
            left.span = left.span.union(row[k].span);
            left.count += row[k].count;
            let (nl, nr) = (left.count, right_count[k + 1]);
            if nl == 0 || nr == 0 {
                continue;
            }
            let cost = TRAVERSAL_COST + (left.span.area() * nl as f32 + right_area[k + 1] * nr as f32) * inv_area;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, a, k));
            }
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::testing::{self, Scenes};
    use crate::accel::AccelKind;
    use proptest::prelude::*;

    fn boxes(n: usize, seed: u64) -> Vec<Aabb> {
        let mut r = testing::Rng::new(seed);
        (0..n)
            .map(|_| {
                let c = Vec3::new(r.range(-50.0, 50.0), r.range(-50.0, 50.0), r.range(-5.0, 5.0));
                Aabb::centered(c, Vec3::splat(r.range(0.01, 0.5)))
            })
            .collect()
    }

    /// Checks the tree shape: every child once, boxes nested, leaves small.
    fn check_tree(bvh: &Bvh, root: u32, boxes: &[Aabb]) -> usize {
        let mut seen = vec![0u32; boxes.len()];
        let mut depth_max = 0;
        let mut stack = vec![(root, 0usize)];
        while let Some((i, depth)) = stack.pop() {
            depth_max = depth_max.max(depth);
            let n = bvh.nodes[i as usize];
            let b = n.bounds();
            if n.count > 0 {
                assert!(n.count as usize <= LEAF_MAX, "leaf of {}", n.count);
                for &j in &bvh.items[n.offset as usize..(n.offset + n.count) as usize] {
                    seen[j as usize] += 1;
                    assert!(b.contains_box(&boxes[j as usize]));
                }
            } else {
                for ch in [i + 1, n.offset] {
                    assert!(b.contains_box(&bvh.nodes[ch as usize].bounds()));
                    stack.push((ch, depth + 1));
                }
            }
        }
        assert!(seen.iter().all(|&s| s == 1), "every child exactly once");
        depth_max
    }

    #[test]
    fn build_lists_every_child_once_in_nested_boxes() {
        for n in [1, 2, 5, 17, 1000, 20_000] {
            let b = boxes(n, n as u64);
            let members: Vec<u32> = (0..n as u32).collect();
            let mut bvh = Bvh::default();
            let (root, bounds) = bvh.build(&b, &members);
            let depth = check_tree(&bvh, root, &b);
            assert!(depth < STACK - 1, "depth {depth}");
            assert_eq!(bounds, b.iter().fold(Aabb::EMPTY, |a, x| a.union(*x)));
        }
    }

    #[test]
    fn identical_boxes_still_make_a_shallow_tree() {
        let b = vec![Aabb::centered(Vec3::ONE, Vec3::splat(0.5)); 5000];
        let members: Vec<u32> = (0..b.len() as u32).collect();
        let mut bvh = Bvh::default();
        let (root, _) = bvh.build(&b, &members);
        let depth = check_tree(&bvh, root, &b);
        assert!(depth <= 14, "depth {depth}");
    }

    #[test]
    fn skewed_positions_stay_under_the_stack_depth() {
        // Exponentially spaced boxes push the SAH towards a chain.
        let b: Vec<Aabb> = (0..3000)
            .map(|i| Aabb::centered(Vec3::new(1.003f32.powi(i), 0.0, 0.0), Vec3::splat(1e-4)))
            .collect();
        let members: Vec<u32> = (0..b.len() as u32).collect();
        let mut bvh = Bvh::default();
        let (root, _) = bvh.build(&b, &members);
        let depth = check_tree(&bvh, root, &b);
        assert!(depth < STACK - 1, "depth {depth}");
    }

    #[test]
    fn visits_are_counted_and_fewer_evals_than_naive() {
        let s = Scenes::grid(20, AccelKind::Bvh);
        let mut c = Counters::default();
        let p = Vec3::new(3.2, 0.4, 7.9);
        let d = s.accel.distance(p, &mut c);
        let mut cn = Counters::default();
        assert_eq!(d, s.naive.distance(p, &mut cn));
        assert!(c.visits > 0);
        assert!(c.evals * 20 < cn.evals, "{} vs {}", c.evals, cn.evals);
    }

    #[test]
    fn far_gives_the_root_box_distance_as_a_safe_bound() {
        testing::check_far_bound(AccelKind::Bvh);
    }

    proptest! {
        #![proptest_config(testing::config(48))]
        #[test]
        fn bvh_matches_naive(seed in any::<u64>(), n in 1usize..400) {
            testing::check_equal(AccelKind::Bvh, seed, n, 600)?;
        }
    }

    proptest! {
        #![proptest_config(testing::config(32))]
        #[test]
        fn bvh_marches_like_naive(seed in any::<u64>(), n in 1usize..400) {
            testing::check_march(AccelKind::Bvh, seed, n, 40)?;
        }
    }

    proptest! {
        #![proptest_config(testing::config(2))]
        #[test]
        fn bvh_matches_naive_10k(seed in any::<u64>()) {
            testing::check_equal(AccelKind::Bvh, seed, 10_000, 800)?;
        }
    }
}
