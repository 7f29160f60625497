//! The sign of a mesh's distance: angle-weighted pseudo-normals
//! (J. A. Bærentzen and H. Aanæs, "Signed distance computation using the
//! angle weighted pseudonormal", IEEE TVCG 11(3), 2005). The closest point
//! lies on a face, an edge or a vertex; the sign is that of
//! `dot(p - closest, n)` with `n` the feature's pseudo-normal: the face
//! normal, the sum of the two faces' normals for an edge, and the sum of
//! the incident faces' normals weighted by their angles at a vertex. This
//! is exact for closed, consistently oriented, manifold meshes; other
//! meshes are treated as unsigned.

use super::{SignMethod, Triangle};
use bytemuck::{Pod, Zeroable};
use glam::Vec3;
use std::collections::HashMap;

/// The pseudo-normals of one triangle's vertices and edges (its face's is
/// [`Triangle::n`]): a `#[repr(C)]` record the GPU backend uploads as it is.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct PseudoNormals {
    /// Vertices a, b, c (w = 0).
    pub vertex: [[f32; 4]; 3],
    /// Edges ab, bc, ca (w = 0).
    pub edge: [[f32; 4]; 3],
}

/// A mesh's edge topology and pseudo-normals.
#[derive(Clone, Debug, Default)]
pub struct Topology {
    /// How the sign is decided (unsigned unless the mesh is closed).
    pub sign: SignMethod,
    /// Edges with one triangle.
    pub boundary_edges: usize,
    /// Edges with more than two triangles.
    pub nonmanifold_edges: usize,
    /// Edges whose two triangles run them the same way (inconsistent orientation).
    pub flipped_edges: usize,
    /// Per triangle (same order as the triangles), empty unless signed.
    pub normals: Vec<PseudoNormals>,
}

fn angle(u: Vec3, v: Vec3) -> f32 {
    u.normalize_or_zero().dot(v.normalize_or_zero()).clamp(-1.0, 1.0).acos()
}

impl Topology {
    /// Counts the edges and, for a closed mesh, computes the pseudo-normals.
    pub fn build(positions: &[Vec3], tris: &[[u32; 3]]) -> Topology {
        // (count, orientation balance, sum of face normals)
        let mut edges: HashMap<(u32, u32), (u32, i32, Vec3)> = HashMap::with_capacity(tris.len() * 3 / 2);
        let mut vertex = vec![Vec3::ZERO; positions.len()];
        for t in tris {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            let n = (b - a).cross(c - a).normalize_or_zero();
            let corners = [(a, b, c), (b, c, a), (c, a, b)];
            for (k, (p, q, r)) in corners.iter().enumerate() {
                vertex[t[k] as usize] += angle(*q - *p, *r - *p) * n;
                let (i, j) = (t[k], t[(k + 1) % 3]);
                let e = edges.entry((i.min(j), i.max(j))).or_insert((0, 0, Vec3::ZERO));
                e.0 += 1;
                e.1 += if i < j { 1 } else { -1 };
                e.2 += n;
            }
        }
        let mut topo = Topology::default();
        for (count, balance, _) in edges.values() {
            match count {
                1 => topo.boundary_edges += 1,
                2 if *balance != 0 => topo.flipped_edges += 1,
                2 => {}
                _ => topo.nonmanifold_edges += 1,
            }
        }
        if topo.boundary_edges + topo.nonmanifold_edges + topo.flipped_edges > 0 {
            return topo;
        }
        topo.sign = SignMethod::PseudoNormal;
        let w = |v: Vec3| v.extend(0.0).to_array();
        topo.normals = tris
            .iter()
            .map(|t| PseudoNormals {
                vertex: t.map(|i| w(vertex[i as usize])),
                edge: [0, 1, 2].map(|k| {
                    let (i, j) = (t[k], t[(k + 1) % 3]);
                    w(edges[&(i.min(j), i.max(j))].2)
                }),
            })
            .collect();
        topo
    }

    /// The pseudo-normal of `feature` (see [`super::Closest::feature`]) of
    /// triangle `t` (index `i`). Only for [`SignMethod::PseudoNormal`].
    #[inline]
    pub fn pseudo_normal(&self, t: &Triangle, i: u32, feature: u8) -> Vec3 {
        let n = &self.normals[i as usize];
        let v = match feature {
            0..=2 => n.vertex[feature as usize],
            3..=5 => n.edge[feature as usize - 3],
            _ => t.n,
        };
        Vec3::new(v[0], v[1], v[2])
    }
}
