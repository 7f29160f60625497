//! KD-tree over a union's children: a spatial subdivision of the union's
//! bound by binned SAH splits, each leaf listing every child whose box,
//! inflated by the blend reach, overlaps it.
//!
//! The query first descends to the leaf holding `p` and offers its children.
//! Every other child lies outside the leaf, so its value is at least the cap
//! `max(boundary distance + reach, gap)` (the gap is stored per leaf: a lower
//! bound on the distance from the leaf to any unlisted child box). When the
//! cap reaches [`Gather::cutoff`] the result is exact; when it reaches `far`
//! (see `bounded_step`) it is reported as a safe step. Otherwise the query goes on as an exact
//! nearest-neighbour search through the other cells, near to far, skipping
//! cells that cannot hold a child below the cutoff.
//!
//! A child listed in several visited cells is offered once: by the first
//! leaf if it overlaps it, else by the cell holding the point of its
//! inflated box nearest to `p` (cells are half-open, so there is one).

use super::{bounded_step, Query, UnionAccel, STACK};
use super::{Children, Counters, Gather, Sample};
use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// SAH bins per axis.
const BINS: usize = 32;
/// Leaves hold at most this many children unless splitting does not pay.
const LEAF_MAX: usize = 4;
/// Cost of a cell visit and of a child evaluation, for the SAH. Unlike
/// pbrt's ray tracer there is no bonus for cutting off empty space: a
/// nearest-distance search visits the empty cells around `p` too (a bonus
/// of 0.5 doubled the visits in the benchmark).
const TRAVERSAL_COST: f32 = 1.0;
const EVAL_COST: f32 = 4.0;
/// Deepest tree, whatever the child count (pbrt: 8 + 1.3 log2 n).
const MAX_DEPTH: usize = 40;
/// Interior-node `kind` marking a leaf.
const LEAF: u32 = 3;

/// One KD-tree node: 16 bytes, GPU-uploadable. Cells are implicit: the root
/// cell is the union's [`UnionAccel::bounds`], children halve it at `split`.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct KdNode {
    /// Interior: the split coordinate. Leaf: the gap, a lower bound on the
    /// distance from the cell to every child box the leaf does not list.
    pub value: f32,
    /// Interior: the split axis (0, 1, 2). Leaf: 3.
    pub kind: u32,
    /// Interior: the upper child (the lower one is the next node). Leaf: the
    /// first entry in [`KdTree::items`].
    pub offset: u32,
    /// Leaf: the number of children listed. Interior: 0.
    pub count: u32,
}

/// The KD-tree nodes of every union of a scene, in one pool.
#[derive(Clone, Debug, Default)]
pub struct KdTree {
    /// All nodes; each union's tree is a depth-first run starting at its root.
    pub nodes: Vec<KdNode>,
    /// Leaf contents: positions of children in their union's child list.
    pub items: Vec<u32>,
}

/// The two halves of `cell` split at `s` on `axis`.
#[inline]
fn halves(cell: &Aabb, axis: usize, s: f32) -> (Aabb, Aabb) {
    let (mut lo, mut hi) = (*cell, *cell);
    lo.max[axis] = s;
    hi.min[axis] = s;
    (lo, hi)
}

/// True when `a` and `b` touch or overlap (closed boxes).
#[inline]
fn overlaps(a: &Aabb, b: &Aabb) -> bool {
    a.min.cmple(b.max).all() && a.max.cmpge(b.min).all()
}

/// True when `q` is in the half-open `cell` (closed on the root's upper faces).
#[inline]
fn owns(cell: &Aabb, root: &Aabb, q: Vec3) -> bool {
    q.cmpge(cell.min).all() && (q.cmplt(cell.max) | cell.max.cmpge(root.max)).all()
}

struct Builder<'a> {
    /// Children's boxes, inflated by the reach (what the leaves list).
    inflated: Vec<Aabb>,
    /// Children's boxes (what the gaps are measured to).
    raw: Vec<Aabb>,
    /// Position of each child in its union.
    ids: &'a [u32],
    max_depth: usize,
}

impl KdTree {
    /// Builds a tree over the children `members` (positions into `boxes`,
    /// every one finite) and returns its root and root cell (their boxes
    /// inflated by `reach`).
    pub(super) fn build(&mut self, boxes: &[Aabb], members: &[u32], reach: f32) -> (u32, Aabb) {
        let raw: Vec<Aabb> = members.iter().map(|&j| boxes[j as usize]).collect();
        let inflated: Vec<Aabb> = raw.iter().map(|b| b.inflate(reach)).collect();
        let cell = inflated.iter().fold(Aabb::EMPTY, |a, b| a.union(*b));
        let n = members.len() as f32;
        let b = Builder {
            inflated,
            raw,
            ids: members,
            max_depth: ((8.0 + 1.3 * n.log2()).round() as usize).min(MAX_DEPTH),
        };
        let root = self.nodes.len() as u32;
        let all: Vec<u32> = (0..members.len() as u32).collect();
        self.node(&b, all, cell, 0, f32::INFINITY, 0);
        (root, cell)
    }

    fn leaf(&mut self, b: &Builder, id: usize, items: &[u32], gap: f32) {
        self.nodes[id] = KdNode {
            value: gap,
            kind: LEAF,
            offset: self.items.len() as u32,
            count: items.len() as u32,
        };
        self.items.extend(items.iter().map(|&i| b.ids[i as usize]));
    }

    fn node(&mut self, b: &Builder, items: Vec<u32>, cell: Aabb, depth: usize, gap: f32, bad: u32) {
        let id = self.nodes.len();
        self.nodes.push(KdNode::zeroed());
        let n = items.len();
        if n <= LEAF_MAX || depth >= b.max_depth {
            return self.leaf(b, id, &items, gap);
        }
        let leaf_cost = EVAL_COST * n as f32;
        let Some((cost, axis, s)) = sah(b, &items, &cell) else {
            return self.leaf(b, id, &items, gap);
        };
        let bad = bad + (cost > leaf_cost) as u32;
        if (cost > 4.0 * leaf_cost && n < 16) || bad >= 3 {
            return self.leaf(b, id, &items, gap);
        }
        let (lcell, rcell) = halves(&cell, axis, s);
        let (mut left, mut right) = (Vec::new(), Vec::new());
        let (mut lgap, mut rgap) = (gap, gap);
        for &i in &items {
            let ib = &b.inflated[i as usize];
            let (in_left, in_right) = (ib.min[axis] <= s, ib.max[axis] >= s);
            if in_left {
                left.push(i);
            } else {
                lgap = lgap.min(lcell.gap(&b.raw[i as usize]));
            }
            if in_right {
                right.push(i);
            } else {
                rgap = rgap.min(rcell.gap(&b.raw[i as usize]));
            }
        }
        drop(items);
        self.nodes[id].value = s;
        self.nodes[id].kind = axis as u32;
        self.node(b, left, lcell, depth + 1, lgap, bad);
        self.nodes[id].offset = self.nodes.len() as u32;
        self.node(b, right, rcell, depth + 1, rgap, bad);
    }

    /// Offers the children that can change the result at `q.p`.
    pub(super) fn query<S: Sample, G: Gather<S>, K: Children<S>>(
        &self,
        u: &UnionAccel,
        q: &Query<K>,
        c: &mut Counters,
        g: &mut G,
    ) {
        let p = q.p;
        let reach = u.reach;
        let root = u.bounds();
        let mut stack = [(0u32, Aabb::EMPTY, 0.0f32); STACK];
        let mut sp = 0;
        let root_d = root.distance(p);
        // The cell of the first leaf, whose children are all offered.
        let mut first = None;
        if root_d > 0.0 {
            // Outside every inflated box: each child is at least this far.
            let lo = root_d + reach;
            if bounded_step(lo, q.far, reach, g.cutoff()) {
                g.offer_bound(lo);
                return;
            }
            stack[0] = (u.root, root, root_d);
            sp = 1;
        } else {
            let (mut i, mut cell) = (u.root, root);
            loop {
                c.visits += 1;
                let node = &self.nodes[i as usize];
                if node.kind == LEAF {
                    break;
                }
                let (axis, s) = (node.kind as usize, node.value);
                let (lcell, rcell) = halves(&cell, axis, s);
                let (near, far) = if p[axis] < s {
                    ((i + 1, lcell), (node.offset, rcell))
                } else {
                    ((node.offset, rcell), (i + 1, lcell))
                };
                stack[sp] = (far.0, far.1, far.1.distance(p));
                sp += 1;
                (i, cell) = near;
            }
            let leaf = &self.nodes[i as usize];
            for &j in &self.items[leaf.offset as usize..(leaf.offset + leaf.count) as usize] {
                q.offer(j, q.child_box(j).distance(p), c, g);
            }
            // Unlisted children lie outside the leaf, inflated boxes included.
            let lo = (cell.interior_distance(p) + reach).max(leaf.value);
            if lo >= g.cutoff() {
                return;
            }
            if bounded_step(lo, q.far, reach, g.cutoff()) {
                g.offer_bound(lo);
                return;
            }
            first = Some(cell);
        }
        // Exact nearest-neighbour search through the other cells. A child
        // not yet offered has its inflated box off `p`, so its value is at
        // least (distance to the cell owning it) + reach.
        while sp > 0 {
            sp -= 1;
            let (i, cell, d) = stack[sp];
            if d + reach >= g.cutoff() {
                continue;
            }
            c.visits += 1;
            let node = &self.nodes[i as usize];
            if node.kind == LEAF {
                for &j in &self.items[node.offset as usize..(node.offset + node.count) as usize] {
                    let b = q.child_box(j);
                    let ib = b.inflate(reach);
                    if first.is_some_and(|f| overlaps(&ib, &f)) {
                        continue;
                    }
                    if !owns(&cell, &root, p.clamp(ib.min, ib.max)) {
                        continue;
                    }
                    q.offer(j, b.distance(p), c, g);
                }
                continue;
            }
            let (axis, s) = (node.kind as usize, node.value);
            let (lcell, rcell) = halves(&cell, axis, s);
            let (dl, dr) = (lcell.distance(p), rcell.distance(p));
            let (near, far) = if dl <= dr {
                ((i + 1, lcell, dl), (node.offset, rcell, dr))
            } else {
                ((node.offset, rcell, dr), (i + 1, lcell, dl))
            };
            let cut = g.cutoff() - reach;
            if far.2 < cut {
                stack[sp] = far;
                sp += 1;
            }
            if near.2 < cut {
                stack[sp] = near;
                sp += 1;
            }
        }
    }
}

/// The cheapest binned SAH split of `cell`: (cost, axis, coordinate), the
/// coordinate strictly inside the cell.
fn sah(b: &Builder, items: &[u32], cell: &Aabb) -> Option<(f32, usize, f32)> {
    let ext = cell.extent();
    let area = cell.area();
    let inv_area = if area > 0.0 { 1.0 / area } else { 0.0 };
    let n = items.len();
    let mut best: Option<(f32, usize, f32)> = None;
    for a in 0..3 {
        if ext[a] <= 0.0 {
            continue;
        }
        let scale = BINS as f32 / ext[a];
        let bin = |x: f32| ((((x - cell.min[a]) * scale).max(0.0)) as usize).min(BINS - 1);
        // starts[k]: children whose (clipped) box starts in bin k; ends likewise.
        let mut starts = [0usize; BINS];
        let mut ends = [0usize; BINS];
        for &i in items {
            let ib = &b.inflated[i as usize];
            starts[bin(ib.min[a])] += 1;
            ends[bin(ib.max[a])] += 1;
        }
        let (mut nl, mut nr) = (0usize, n);
        for k in 1..BINS {
            // Plane between bins k-1 and k: on the left, every child that
            // starts before it; on the right, every child that ends after it.
            nl += starts[k - 1];
            nr -= ends[k - 1];
            let s = cell.min[a] + ext[a] * (k as f32 / BINS as f32);
            if s <= cell.min[a] || s >= cell.max[a] {
                continue;
            }
            let (l, r) = halves(cell, a, s);
            let cost = TRAVERSAL_COST + EVAL_COST * (l.area() * nl as f32 + r.area() * nr as f32) * inv_area;
            if best.is_none_or(|(c, _, _)| cost < c) {
                best = Some((cost, a, s));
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

    /// Walks every leaf with its cell.
    fn leaves(t: &KdTree, root: u32, cell: Aabb, out: &mut Vec<(KdNode, Aabb, usize)>) {
        let mut stack = vec![(root, cell, 0usize)];
        while let Some((i, cell, depth)) = stack.pop() {
            let n = t.nodes[i as usize];
            if n.kind == LEAF {
                out.push((n, cell, depth));
                continue;
            }
            let (l, r) = halves(&cell, n.kind as usize, n.value);
            assert!(n.value > cell.min[n.kind as usize] && n.value < cell.max[n.kind as usize]);
            stack.push((i + 1, l, depth + 1));
            stack.push((n.offset, r, depth + 1));
        }
    }

    /// Every leaf lists exactly the children overlapping it, and its gap is
    /// a true lower bound on the distance to the others.
    fn check_tree(boxes: &[Aabb], reach: f32) {
        let members: Vec<u32> = (0..boxes.len() as u32).collect();
        let mut t = KdTree::default();
        let (root, cell) = t.build(boxes, &members, reach);
        let mut ls = Vec::new();
        leaves(&t, root, cell, &mut ls);
        for (leaf, lc, depth) in ls {
            assert!(depth <= MAX_DEPTH);
            let listed = &t.items[leaf.offset as usize..(leaf.offset + leaf.count) as usize];
            for (j, b) in boxes.iter().enumerate() {
                let o = overlaps(&b.inflate(reach), &lc);
                assert_eq!(o, listed.contains(&(j as u32)), "child {j}, cell {lc:?}");
                if !o {
                    assert!(leaf.value <= lc.gap(b), "gap {} > {}", leaf.value, lc.gap(b));
                }
            }
        }
    }

    fn boxes(n: usize, seed: u64, spread: f32) -> Vec<Aabb> {
        let mut r = testing::Rng::new(seed);
        (0..n)
            .map(|_| {
                let c = Vec3::new(r.range(-spread, spread), r.range(-spread, spread), r.range(-1.0, 1.0));
                Aabb::centered(c, Vec3::new(r.range(0.01, 0.5), r.range(0.01, 0.5), 0.2))
            })
            .collect()
    }

    #[test]
    fn leaves_list_exactly_the_overlapping_children() {
        for (n, reach) in [(3, 0.0), (40, 0.0), (300, 0.0), (300, 0.4), (800, 0.05)] {
            check_tree(&boxes(n, n as u64, 10.0), reach);
        }
        // Identical boxes cannot be separated: one leaf, still correct.
        check_tree(&vec![Aabb::centered(Vec3::ZERO, Vec3::ONE); 50], 0.1);
    }

    #[test]
    fn gaps_are_positive_somewhere() {
        let b = boxes(2000, 7, 40.0);
        let members: Vec<u32> = (0..b.len() as u32).collect();
        let mut t = KdTree::default();
        t.build(&b, &members, 0.0);
        let positive = t
            .nodes
            .iter()
            .filter(|n| n.kind == LEAF && n.value > 0.0 && n.value.is_finite())
            .count();
        assert!(positive > 100, "{positive} leaves with a gap");
    }

    #[test]
    fn half_open_cells_own_every_point_once() {
        let b = boxes(200, 3, 5.0);
        let members: Vec<u32> = (0..b.len() as u32).collect();
        let mut t = KdTree::default();
        let (root, cell) = t.build(&b, &members, 0.0);
        let mut ls = Vec::new();
        leaves(&t, root, cell, &mut ls);
        let mut r = testing::Rng::new(11);
        // Corners and faces of leaves are the hard cases.
        let mut points: Vec<Vec3> = ls.iter().flat_map(|(_, c, _)| c.corners()).collect();
        points.extend(
            (0..500).map(|_| {
                Vec3::new(r.range(-6.0, 6.0), r.range(-6.0, 6.0), r.range(-1.5, 1.5)).clamp(cell.min, cell.max)
            }),
        );
        for q in points {
            let owners = ls.iter().filter(|(_, c, _)| owns(c, &cell, q)).count();
            assert_eq!(owners, 1, "{q:?}");
        }
    }

    #[test]
    fn visits_are_counted_and_fewer_evals_than_naive() {
        let s = Scenes::grid(20, AccelKind::Kdtree);
        let mut c = Counters::default();
        let p = Vec3::new(3.2, 0.4, 7.9);
        let d = s.accel.distance(p, &mut c);
        let mut cn = Counters::default();
        assert_eq!(d, s.naive.distance(p, &mut cn));
        assert!(c.visits > 0);
        assert!(c.evals * 20 < cn.evals, "{} vs {}", c.evals, cn.evals);
    }

    #[test]
    fn far_gives_a_safe_bound() {
        testing::check_far_bound(AccelKind::Kdtree);
    }

    proptest! {
        #![proptest_config(testing::config(48))]
        #[test]
        fn kdtree_matches_naive(seed in any::<u64>(), n in 1usize..400) {
            testing::check_equal(AccelKind::Kdtree, seed, n, 600)?;
        }
    }

    proptest! {
        #![proptest_config(testing::config(32))]
        #[test]
        fn kdtree_marches_like_naive(seed in any::<u64>(), n in 1usize..400) {
            testing::check_march(AccelKind::Kdtree, seed, n, 40)?;
        }
    }

    proptest! {
        #![proptest_config(testing::config(2))]
        #[test]
        fn kdtree_matches_naive_10k(seed in any::<u64>()) {
            testing::check_equal(AccelKind::Kdtree, seed, 10_000, 800)?;
        }
    }
}
