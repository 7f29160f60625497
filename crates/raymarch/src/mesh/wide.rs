//! The CPU's layout of the triangle BVH: four children a node and four
//! triangles a leaf packet, in structure-of-arrays form, so that one SIMD
//! pass tests four boxes or measures four triangles (the layout of
//! Embree's BVH4 and its closest-point query, Wald et al. 2014). It is
//! collapsed from the binary [`MeshBvh`], which the GPU backend uploads, and
//! returns the same nearest triangle.

use super::bvh::MAX_DEPTH;
use super::{MeshBvh, Triangle};
use glam::{Vec3A, Vec4};

/// Lanes of a node or a packet.
pub(super) const W: usize = 4;
/// A child that is a leaf: its packets start at `child & !LEAF`.
const LEAF: u32 = 1 << 31;

/// Up to four children's boxes and links. An empty lane has an inverted
/// box (min +inf, max -inf), whose distance is +inf.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub(super) struct Node4 {
    min: [Vec4; 3],
    max: [Vec4; 3],
    /// Inner child: its node index; leaf: `LEAF | first packet`.
    child: [u32; W],
    /// Packets of a leaf child (0 for an inner or empty one).
    packets: [u32; W],
}

/// Four triangles with [`Triangle`]'s precomputed data, one per lane. A
/// leaf whose count is not a multiple of four repeats its last triangle.
#[derive(Clone, Copy, Debug)]
#[repr(C, align(16))]
pub(super) struct Packet {
    /// Corners a, b, c, then the unit normal: x, y, z lanes each.
    v: [[Vec4; 3]; 4],
    /// 1 / |b - a|², 1 / |c - b|², 1 / |a - c|².
    inv: [Vec4; 3],
    /// Each lane's triangle (BVH leaf order, as in [`Triangle`]s).
    tri: [u32; W],
}

/// Dot product of SoA vectors.
#[inline(always)]
fn dot(a: &[Vec4; 3], b: &[Vec4; 3]) -> Vec4 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

#[inline(always)]
fn sub(a: &[Vec4; 3], b: &[Vec4; 3]) -> [Vec4; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

/// `dot(cross(n, e), q)`: which side of edge `e` the point lies.
#[inline(always)]
fn side(n: &[Vec4; 3], e: &[Vec4; 3], q: &[Vec4; 3]) -> Vec4 {
    (n[1] * e[2] - n[2] * e[1]) * q[0] + (n[2] * e[0] - n[0] * e[2]) * q[1] + (n[0] * e[1] - n[1] * e[0]) * q[2]
}

/// Squared distance from `q` to the segment from the origin to `e`.
#[inline(always)]
fn segment_dist2(e: &[Vec4; 3], q: &[Vec4; 3], inv: Vec4) -> Vec4 {
    let t = (dot(e, q) * inv).clamp(Vec4::ZERO, Vec4::ONE);
    let d = [e[0] * t - q[0], e[1] * t - q[1], e[2] * t - q[2]];
    dot(&d, &d)
}

impl Packet {
    fn new(tris: &[Triangle], ids: [u32; W]) -> Packet {
        let lane = |f: &dyn Fn(&Triangle) -> f32| Vec4::from_array(ids.map(|i| f(&tris[i as usize])));
        let soa = |f: fn(&Triangle) -> [f32; 4]| [0, 1, 2].map(|k| lane(&|t| f(t)[k]));
        Packet {
            v: [soa(|t| t.a), soa(|t| t.b), soa(|t| t.c), soa(|t| t.n)],
            inv: [lane(&|t| t.a[3]), lane(&|t| t.b[3]), lane(&|t| t.c[3])],
            tri: ids,
        }
    }

    /// [`Triangle::dist2`] of the four lanes, the same formula (iq's).
    #[inline(always)]
    fn dist2(&self, p: &[Vec4; 3]) -> Vec4 {
        let [a, b, c, n] = &self.v;
        let (pa, pb, pc) = (sub(p, a), sub(p, b), sub(p, c));
        let (ba, cb, ac) = (sub(b, a), sub(c, b), sub(a, c));
        let inside = side(n, &ba, &pa)
            .min(side(n, &cb, &pb))
            .min(side(n, &ac, &pc))
            .cmpge(Vec4::ZERO);
        let h = dot(n, &pa);
        let edge = segment_dist2(&ba, &pa, self.inv[0])
            .min(segment_dist2(&cb, &pb, self.inv[1]))
            .min(segment_dist2(&ac, &pc, self.inv[2]));
        Vec4::select(inside, h * h, edge)
    }
}

/// The four-wide BVH of a mesh.
#[derive(Clone, Debug, Default)]
pub struct WideBvh {
    pub(super) nodes: Vec<Node4>,
    pub(super) packets: Vec<Packet>,
}

/// Most entries the query's stack holds: three a level.
const STACK: usize = (W - 1) * MAX_DEPTH + 1;

impl WideBvh {
    /// Collapses `bvh` (over `tris`, in its leaf order): each node takes
    /// the children of its largest inner children until it has four.
    pub fn new(bvh: &MeshBvh, tris: &[Triangle]) -> WideBvh {
        let mut w = WideBvh::default();
        if !bvh.nodes.is_empty() {
            w.node(bvh, tris, 0);
        }
        w
    }

    /// Nodes (four children each).
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Packets of four triangles (short leaves repeat their last one).
    pub fn packet_count(&self) -> usize {
        self.packets.len()
    }

    /// Bytes held by the nodes and the packets.
    pub fn bytes(&self) -> usize {
        std::mem::size_of_val(&self.nodes[..]) + std::mem::size_of_val(&self.packets[..])
    }

    fn node(&mut self, bvh: &MeshBvh, tris: &[Triangle], root: usize) -> u32 {
        let n = &bvh.nodes;
        let kids = |i: usize| [i + 1, n[i].index as usize];
        let area = |i: usize| {
            let e = Vec3A::from_array(n[i].max) - Vec3A::from_array(n[i].min);
            e.x * e.y + e.y * e.z + e.z * e.x
        };
        // A leaf root becomes a node with one leaf child.
        let mut lanes: Vec<usize> = if n[root].count > 0 {
            vec![root]
        } else {
            kids(root).to_vec()
        };
        while lanes.len() < W {
            let Some(k) = (0..lanes.len())
                .filter(|&k| n[lanes[k]].count == 0)
                .max_by(|&x, &y| area(lanes[x]).total_cmp(&area(lanes[y])))
            else {
                break;
            };
            let i = lanes.swap_remove(k);
            lanes.extend(kids(i));
        }
        let id = self.nodes.len();
        self.nodes.push(Node4 {
            min: [Vec4::INFINITY; 3],
            max: [Vec4::NEG_INFINITY; 3],
            child: [0; W],
            packets: [0; W],
        });
        for (k, &i) in lanes.iter().enumerate() {
            let (child, packets) = if n[i].count > 0 {
                let (first, count) = (n[i].index, n[i].count);
                let start = self.packets.len() as u32;
                for c in (0..count).step_by(W) {
                    let ids = [0, 1, 2, 3].map(|j| first + (c + j).min(count - 1));
                    self.packets.push(Packet::new(tris, ids));
                }
                (LEAF | start, self.packets.len() as u32 - start)
            } else {
                (self.node(bvh, tris, i), 0)
            };
            let node = &mut self.nodes[id];
            for a in 0..3 {
                node.min[a][k] = n[i].min[a];
                node.max[a][k] = n[i].max[a];
            }
            node.child[k] = child;
            node.packets[k] = packets;
        }
        id as u32
    }

    /// The triangle closest to `p` and its squared distance, as
    /// [`MeshBvh::closest`]: nearest child first, children pruned against the
    /// best squared distance, a fixed stack (no allocation).
    pub fn closest(&self, p: Vec3A) -> (u32, f32) {
        let (mut best, mut best2) = (0u32, f32::INFINITY);
        if self.nodes.is_empty() {
            return (best, best2);
        }
        let ps = [Vec4::splat(p.x), Vec4::splat(p.y), Vec4::splat(p.z)];
        let mut stack = [(0u32, 0u32, 0.0f32); STACK];
        let mut sp = 0usize;
        let (mut child, mut count) = (0u32, 0u32);
        loop {
            if child & LEAF != 0 {
                let first = (child & !LEAF) as usize;
                for pk in &self.packets[first..first + count as usize] {
                    let d2 = pk.dist2(&ps);
                    let m = d2.min_element();
                    if m < best2 {
                        let lane = d2.cmpeq(Vec4::splat(m)).bitmask().trailing_zeros() as usize;
                        (best, best2) = (pk.tri[lane], m);
                    }
                }
            } else {
                let n = &self.nodes[child as usize];
                let mut d = [Vec4::ZERO; 3];
                for a in 0..3 {
                    d[a] = (n.min[a] - ps[a]).max(ps[a] - n.max[a]).max(Vec4::ZERO);
                }
                let d2 = dot(&d, &d);
                // The children still in reach, farthest first onto the stack.
                let (mut lanes, mut m) = ([(0u32, 0u32, 0.0f32); W], 0);
                for (k, &dk) in d2.to_array().iter().enumerate() {
                    if dk < best2 {
                        let e = (n.child[k], n.packets[k], dk);
                        let mut j = m;
                        while j > 0 && lanes[j - 1].2 < e.2 {
                            lanes[j] = lanes[j - 1];
                            j -= 1;
                        }
                        lanes[j] = e;
                        m += 1;
                    }
                }
                if m > 0 {
                    stack[sp..sp + m - 1].copy_from_slice(&lanes[..m - 1]);
                    sp += m - 1;
                    (child, count) = (lanes[m - 1].0, lanes[m - 1].1);
                    continue;
                }
            }
            // Pop the next child still closer than the best.
            loop {
                if sp == 0 {
                    return (best, best2);
                }
                sp -= 1;
                let (c, k, d) = stack[sp];
                if d < best2 {
                    (child, count) = (c, k);
                    break;
                }
            }
        }
    }
}
