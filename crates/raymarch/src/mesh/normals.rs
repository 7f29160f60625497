//! Smooth shading: a normal per triangle corner, from the file (OBJ `vn`,
//! glTF `NORMAL`) or, where the file has none, area-weighted over the
//! corner's vertex with a crease angle ([`CREASE_DEGREES`]), so that the
//! faces meeting at a sharper edge keep their own normal. At a point of a
//! triangle the shading normal is the corners' normals interpolated with
//! the point's barycentric coordinates ([`CornerNormals::at`]).
//!
//! The records sit beside the welded vertices and the pseudo-normals (which
//! give the sign and never change): in BVH leaf order, 48 bytes each, so
//! that the GPU backend uploads them as they are (`shaders/mesh.wgsl`
//! `mesh_shading_normal` is the same formula).

use super::Triangle;
use bytemuck::{Pod, Zeroable};
use glam::{Vec3, Vec3A, Vec4};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// The crease angle of computed normals: faces whose normals differ by
/// more meet at a sharp edge.
pub const CREASE_DEGREES: f32 = 30.0;

/// How a mesh node is shaded: `"shading": "smooth" | "flat"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "lowercase")]
pub enum Shading {
    /// The corner normals interpolated at the closest point: the file's
    /// normals, or area-weighted ones with a 30° crease angle.
    Smooth,
    /// The distance field's gradient: every triangle's own plane.
    Flat,
}

/// The three corner normals of one triangle (unit vectors; w = 0).
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct CornerNormals {
    /// At corner a.
    pub a: [f32; 4],
    /// At corner b.
    pub b: [f32; 4],
    /// At corner c.
    pub c: [f32; 4],
}

#[inline(always)]
fn xyz(v: [f32; 4]) -> Vec3A {
    Vec3A::from_vec4(Vec4::from_array(v))
}

impl CornerNormals {
    fn new(n: [Vec3; 3]) -> CornerNormals {
        let [a, b, c] = n.map(|v| v.extend(0.0).to_array());
        CornerNormals { a, b, c }
    }

    /// The normals at corners a, b, c.
    pub fn corners(&self) -> [Vec3A; 3] {
        [xyz(self.a), xyz(self.b), xyz(self.c)]
    }

    /// The shading normal at the point `q` of triangle `t`: the corner
    /// normals weighted by `q`'s barycentric coordinates (Ericson, Real-Time
    /// Collision Detection, §3.4 `Barycentric`, clamped to the triangle),
    /// normalized; the face normal where they cancel.
    #[inline]
    pub fn at(&self, t: &Triangle, q: Vec3A) -> Vec3A {
        let [a, b, c] = t.corners();
        let (v0, v1, v2) = (b - a, c - a, q - a);
        let (d00, d01, d11) = (v0.dot(v0), v0.dot(v1), v1.dot(v1));
        let (d20, d21) = (v2.dot(v0), v2.dot(v1));
        let inv = 1.0 / (d00 * d11 - d01 * d01);
        let v = ((d11 * d20 - d01 * d21) * inv).clamp(0.0, 1.0);
        let w = ((d00 * d21 - d01 * d20) * inv).clamp(0.0, 1.0);
        let u = (1.0 - v - w).max(0.0);
        let [na, nb, nc] = self.corners();
        let n = na * u + nb * v + nc * w;
        let len = n.length();
        if len > 1e-6 && len.is_finite() {
            n / len
        } else {
            t.normal()
        }
    }
}

/// The corner normals of `tris` over the welded `positions`: `file[i]`'s
/// normals (normalized) where triangle i has three usable ones (finite,
/// non-zero), else area-weighted over the corner's vertex, counting only the
/// triangles whose normal is within [`CREASE_DEGREES`] of triangle i's.
/// Returns them and whether any came from the file.
pub(super) fn corner_normals(
    positions: &[Vec3],
    tris: &[[u32; 3]],
    file: Option<&[[Vec3; 3]]>,
) -> (Vec<CornerNormals>, bool) {
    let usable = |n: &[Vec3; 3]| {
        let n = n.map(|v| v.normalize_or_zero());
        (!n.contains(&Vec3::ZERO)).then_some(n)
    };
    let given: Vec<Option<[Vec3; 3]>> = match file {
        Some(f) => f.iter().map(usable).collect(),
        None => vec![None; tris.len()],
    };
    let from_file = given.iter().any(Option::is_some);
    // Twice the area times the unit normal, and the unit normal.
    let cross: Vec<Vec3> = tris
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| positions[i as usize]);
            (b - a).cross(c - a)
        })
        .collect();
    let unit: Vec<Vec3> = cross.iter().map(|n| n.normalize_or_zero()).collect();
    // The triangles around each vertex (compressed rows).
    let mut start = vec![0u32; positions.len() + 1];
    for t in tris {
        for &v in t {
            start[v as usize + 1] += 1;
        }
    }
    for i in 0..positions.len() {
        start[i + 1] += start[i];
    }
    let mut fill = start.clone();
    let mut around = vec![0u32; 3 * tris.len()];
    for (i, t) in tris.iter().enumerate() {
        for &v in t {
            around[fill[v as usize] as usize] = i as u32;
            fill[v as usize] += 1;
        }
    }
    let cos_crease = CREASE_DEGREES.to_radians().cos();
    let out = tris
        .iter()
        .enumerate()
        .map(|(i, t)| {
            CornerNormals::new(given[i].unwrap_or_else(|| {
                t.map(|v| {
                    let ring = &around[start[v as usize] as usize..start[v as usize + 1] as usize];
                    let sum: Vec3 = ring
                        .iter()
                        .filter(|&&j| unit[j as usize].dot(unit[i]) >= cos_crease)
                        .map(|&j| cross[j as usize])
                        .sum();
                    sum.try_normalize().unwrap_or(unit[i])
                })
            }))
        })
        .collect();
    (out, from_file)
}
