//! One triangle as the distance query reads it: its corners with the
//! reciprocal squared edge lengths and its unit normal precomputed, in a
//! 64-byte `#[repr(C)]` record that the GPU backend uploads as it is.

use bytemuck::{Pod, Zeroable};
use glam::{Vec3, Vec3A, Vec4};

/// A triangle with the data its distance needs precomputed.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Triangle {
    /// Corner a; w = 1 / |b - a|².
    pub a: [f32; 4],
    /// Corner b; w = 1 / |c - b|².
    pub b: [f32; 4],
    /// Corner c; w = 1 / |a - c|².
    pub c: [f32; 4],
    /// Unit normal, counter-clockwise corners seen from its side; w = 0.
    pub n: [f32; 4],
}

#[inline(always)]
fn xyz(v: [f32; 4]) -> Vec3A {
    // One 16-byte load; Vec3A ignores the fourth lane.
    Vec3A::from_vec4(Vec4::from_array(v))
}

/// Squared distance from `q` to the segment from the origin to `e`, with
/// `inv = 1 / |e|²`.
#[inline(always)]
fn segment_dist2(e: Vec3A, q: Vec3A, inv: f32) -> f32 {
    (e * (e.dot(q) * inv).clamp(0.0, 1.0) - q).length_squared()
}

impl Triangle {
    /// The triangle abc, or None when it is degenerate: its normal or an
    /// edge's reciprocal squared length is not finite (zero or tiny area).
    pub fn new(a: Vec3, b: Vec3, c: Vec3) -> Option<Triangle> {
        let n = (b - a).cross(c - a).normalize_or_zero();
        let inv = [b - a, c - b, a - c].map(|e| 1.0 / e.length_squared());
        if n == Vec3::ZERO || inv.iter().any(|i| !i.is_finite()) {
            return None;
        }
        Some(Triangle {
            a: a.extend(inv[0]).to_array(),
            b: b.extend(inv[1]).to_array(),
            c: c.extend(inv[2]).to_array(),
            n: n.extend(0.0).to_array(),
        })
    }

    /// The corners a, b, c.
    #[inline(always)]
    pub fn corners(&self) -> [Vec3A; 3] {
        [xyz(self.a), xyz(self.b), xyz(self.c)]
    }

    /// The unit normal.
    #[inline(always)]
    pub fn normal(&self) -> Vec3A {
        xyz(self.n)
    }

    /// Exact squared distance from `p`, without branches: the plane's when
    /// `p` projects inside the triangle, else the nearest edge's (iq,
    /// "distance to triangle", iquilezles.org/articles/triangledistance).
    #[inline(always)]
    pub fn dist2(&self, p: Vec3A) -> f32 {
        let [a, b, c] = self.corners();
        let n = self.normal();
        let (ba, cb, ac) = (b - a, c - b, a - c);
        let (pa, pb, pc) = (p - a, p - b, p - c);
        let inside = n.cross(ba).dot(pa).min(n.cross(cb).dot(pb)).min(n.cross(ac).dot(pc)) >= 0.0;
        let face = n.dot(pa) * n.dot(pa);
        let edge = segment_dist2(ba, pa, self.a[3])
            .min(segment_dist2(cb, pb, self.b[3]))
            .min(segment_dist2(ac, pc, self.c[3]));
        if inside {
            face
        } else {
            edge
        }
    }

    /// The closest point to `p` and its Voronoi feature (see
    /// [`super::Closest::feature`]).
    #[inline]
    pub fn closest_point(&self, p: Vec3A) -> (Vec3A, u8) {
        let [a, b, c] = self.corners();
        closest_point_triangle_a(p, a, b, c)
    }
}

/// Closest point on triangle abc to p, and its Voronoi feature (0..3
/// vertex a, b, c; 3..6 edge ab, bc, ca; 6 face): Ericson, Real-Time
/// Collision Detection, §5.1.5 `ClosestPtPointTriangle`.
pub fn closest_point_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> (Vec3, u8) {
    let (q, f) = closest_point_triangle_a(p.into(), a.into(), b.into(), c.into());
    (q.into(), f)
}

/// [`closest_point_triangle`] on SIMD vectors.
#[inline(always)]
fn closest_point_triangle_a(p: Vec3A, a: Vec3A, b: Vec3A, c: Vec3A) -> (Vec3A, u8) {
    let (ab, ac, ap) = (b - a, c - a, p - a);
    let (d1, d2) = (ab.dot(ap), ac.dot(ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, 0);
    }
    let bp = p - b;
    let (d3, d4) = (ab.dot(bp), ac.dot(bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, 1);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return (a + ab * (d1 / (d1 - d3).max(f32::MIN_POSITIVE)), 3);
    }
    let cp = p - c;
    let (d5, d6) = (ab.dot(cp), ac.dot(cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, 2);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return (a + ac * (d2 / (d2 - d6).max(f32::MIN_POSITIVE)), 5);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return (
            b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)).max(f32::MIN_POSITIVE)),
            4,
        );
    }
    let denom = 1.0 / (va + vb + vc);
    let q = a + ab * (vb * denom) + ac * (vc * denom);
    if q.is_finite() {
        (q, 6)
    } else {
        closest_point_sliver(p, a, b, c)
    }
}

/// The closest point of a sliver triangle whose area cancels to 0 in
/// `f32` (Ericson's face case would divide by it): the nearest of its
/// three edges. (The `.max(f32::MIN_POSITIVE)` above keep the edge cases
/// finite when a projection is 0 / 0.) The loader drops such triangles;
/// this keeps the function total for any caller. The WGSL mirror has the
/// guards but not this fallback.
#[cold]
fn closest_point_sliver(p: Vec3A, a: Vec3A, b: Vec3A, c: Vec3A) -> (Vec3A, u8) {
    let on = |u: Vec3A, v: Vec3A| {
        let e = v - u;
        let t = ((p - u).dot(e) / e.length_squared().max(f32::MIN_POSITIVE)).clamp(0.0, 1.0);
        u + e * t
    };
    [(on(a, b), 3), (on(b, c), 4), (on(c, a), 5)]
        .into_iter()
        .min_by(|x, y| (p - x.0).length_squared().total_cmp(&(p - y.0).length_squared()))
        .unwrap_or((a, 0))
}
