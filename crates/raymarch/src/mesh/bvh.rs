//! A triangle BVH: binned SAH build over the triangles' boxes into a flat
//! node array (32 bytes a node), the layout the GPU backend uploads and
//! traverses; the CPU queries its four-wide collapse ([`super::wide`]).

use crate::geom::Aabb;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Most triangles in a leaf.
const LEAF_SIZE: usize = 4;
/// SAH bins per axis.
const BINS: usize = 12;
/// Deepest tree built; deeper ranges become (large) leaves. The query's
/// stack holds at most one entry per level.
pub(super) const MAX_DEPTH: usize = 60;

/// One BVH node: its box and either two children (`count == 0`: the left
/// child is the next node, the right one `index`) or a leaf of `count`
/// triangles from `index`.
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
#[repr(C, align(16))]
pub struct MeshBvhNode {
    /// Box minimum.
    pub min: [f32; 3],
    /// Right child (inner) or first triangle (leaf).
    pub index: u32,
    /// Box maximum.
    pub max: [f32; 3],
    /// Triangles in a leaf; 0 for an inner node.
    pub count: u32,
}

/// The flat BVH over a mesh's triangles.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshBvh {
    /// Nodes, root first, in depth-first order.
    pub nodes: Vec<MeshBvhNode>,
    /// Depth of the tree (root = 1).
    pub depth: usize,
}

struct Builder<'a> {
    boxes: &'a [Aabb],
    centroids: Vec<Vec3>,
    order: Vec<u32>,
    nodes: Vec<MeshBvhNode>,
    depth: usize,
}

impl MeshBvh {
    /// Builds over `boxes`; returns the tree and the order of the boxes in
    /// its leaves (leaf ranges index into that order).
    pub fn build(boxes: &[Aabb]) -> (MeshBvh, Vec<u32>) {
        let mut b = Builder {
            boxes,
            centroids: boxes.iter().map(|b| b.center()).collect(),
            order: (0..boxes.len() as u32).collect(),
            nodes: Vec::with_capacity(2 * boxes.len() / LEAF_SIZE + 1),
            depth: 0,
        };
        if !boxes.is_empty() {
            b.node(0, boxes.len(), 1);
        }
        (
            MeshBvh {
                nodes: b.nodes,
                depth: b.depth,
            },
            b.order,
        )
    }
}

/// SAH cost of `n` triangles in a leaf: its packets of four.
fn packets(n: usize) -> f32 {
    n.div_ceil(super::wide::W) as f32
}

impl Builder<'_> {
    fn bounds(&self, lo: usize, hi: usize) -> (Aabb, Aabb) {
        let mut b = Aabb::EMPTY;
        let mut c = Aabb::EMPTY;
        for &i in &self.order[lo..hi] {
            b = b.union(self.boxes[i as usize]);
            c = c.grow(self.centroids[i as usize]);
        }
        (b, c)
    }

    fn node(&mut self, lo: usize, hi: usize, depth: usize) -> usize {
        self.depth = self.depth.max(depth);
        let (b, cb) = self.bounds(lo, hi);
        let id = self.nodes.len();
        self.nodes.push(MeshBvhNode {
            min: b.min.to_array(),
            index: lo as u32,
            max: b.max.to_array(),
            count: (hi - lo) as u32,
        });
        let n = hi - lo;
        if n <= LEAF_SIZE || depth >= MAX_DEPTH {
            return id;
        }
        let Some(mid) = self.split(lo, hi, b, cb) else {
            return id;
        };
        self.node(lo, mid, depth + 1);
        let right = self.node(mid, hi, depth + 1);
        self.nodes[id].count = 0;
        self.nodes[id].index = right as u32;
        id
    }

    /// Partitions `order[lo..hi]` by the best binned SAH plane; the split
    /// index, or None when a leaf is cheaper.
    fn split(&mut self, lo: usize, hi: usize, b: Aabb, cb: Aabb) -> Option<usize> {
        let ext = cb.extent();
        let n = hi - lo;
        let mut best = (f32::INFINITY, 0usize, 0usize); // cost, axis, bin
        for axis in 0..3 {
            if ext[axis] <= 0.0 {
                continue;
            }
            let scale = BINS as f32 / ext[axis];
            let mut boxes = [Aabb::EMPTY; BINS];
            let mut counts = [0usize; BINS];
            for &i in &self.order[lo..hi] {
                let k = (((self.centroids[i as usize][axis] - cb.min[axis]) * scale) as usize).min(BINS - 1);
                boxes[k] = boxes[k].union(self.boxes[i as usize]);
                counts[k] += 1;
            }
            // Sweep from the right, then from the left.
            let mut right_area = [0.0f32; BINS];
            let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
            let mut right_count = [0usize; BINS];
            for k in (1..BINS).rev() {
                acc = acc.union(boxes[k]);
                cnt += counts[k];
                right_area[k] = if cnt > 0 { acc.area() } else { 0.0 };
                right_count[k] = cnt;
            }
            let (mut acc, mut cnt) = (Aabb::EMPTY, 0);
            for k in 0..BINS - 1 {
                acc = acc.union(boxes[k]);
                cnt += counts[k];
                if cnt == 0 || right_count[k + 1] == 0 {
                    continue;
                }
                // A side costs its packets of four (the CPU measures four
                // triangles at once), not its triangles.
                let cost = packets(cnt) * acc.area() + packets(right_count[k + 1]) * right_area[k + 1];
                if cost < best.0 {
                    best = (cost, axis, k);
                }
            }
        }
        let leaf_cost = packets(n) * b.area();
        if !best.0.is_finite() {
            // All centroids coincide: split in the middle so ranges shrink.
            return (n > LEAF_SIZE).then_some(lo + n / 2);
        }
        if best.0 >= leaf_cost && n <= 4 * LEAF_SIZE {
            return None;
        }
        let (_, axis, bin) = best;
        let scale = BINS as f32 / ext[axis];
        let (cmin, cents) = (cb.min[axis], &self.centroids);
        let slice = &mut self.order[lo..hi];
        let mut i = 0;
        let mut j = slice.len();
        while i < j {
            let k = (((cents[slice[i] as usize][axis] - cmin) * scale) as usize).min(BINS - 1);
            if k <= bin {
                i += 1;
            } else {
                j -= 1;
                slice.swap(i, j);
            }
        }
        (i > 0 && i < n).then_some(lo + i).or(Some(lo + n / 2))
    }
}
