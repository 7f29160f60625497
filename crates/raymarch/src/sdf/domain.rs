//! Domain operators: functions that move the query point before the child
//! is evaluated (iq, <https://iquilezles.org/articles/distfunctions/> and
//! <https://iquilezles.org/articles/sdfrepetition/>).

use glam::{Vec2, Vec3, Vec3Swizzles};

/// Elongation: the child is stretched by `h` on each side of the origin.
// iq opElongate (basic): q = p - clamp(p, -h, h)
#[inline]
pub fn elongate(p: Vec3, h: Vec3) -> Vec3 {
    p - p.clamp(-h, h)
}

/// Mirror symmetry across the planes x = 0, y = 0, z = 0 where `axes` says so.
// iq opSymX: p.x = abs(p.x)
#[inline]
pub fn mirror(p: Vec3, axes: [bool; 3]) -> Vec3 {
    Vec3::new(
        if axes[0] { p.x.abs() } else { p.x },
        if axes[1] { p.y.abs() } else { p.y },
        if axes[2] { p.z.abs() } else { p.z },
    )
}

/// The cells of domain repetition that must be evaluated at `p`: the cell
/// holding `p` and its nearer neighbour on each repeated axis (iq's
/// neighbour check), so the result stays correct for children that reach
/// into the next cell. Returns up to eight local points and their count.
///
/// `spacing` is the cell size per axis, 0 for an axis that is not repeated.
/// `count` is `Some(n)` for limited repetition: n copies per axis, centred on
/// the origin; `None` repeats forever. `center` is the centre of the child's
/// bounding box: cells are chosen by where `p` lies relative to the nearest
/// copy's box rather than the cell centre, so a child placed off-centre in its
/// cell still has its two nearest copies evaluated.
// iq sdfrepetition: id = round(p/s); o = sign(p - s*id); try id + {0,1}*o per axis
#[inline]
pub fn repeat_cells(p: Vec3, spacing: Vec3, count: Option<[u32; 3]>, center: Vec3) -> ([Vec3; 8], usize) {
    let mut ids = [[0.0f32; 2]; 3];
    let mut n_axis = [1usize; 3];
    for a in 0..3 {
        let s = spacing[a];
        if s <= 0.0 {
            ids[a] = [0.0, 0.0];
            n_axis[a] = 1;
            continue;
        }
        // Cell index relative to the first copy's centre.
        let (shift, hi) = match count {
            Some(c) => ((c[a] as f32 - 1.0) * 0.5, c[a] as f32 - 1.0),
            None => (0.0, f32::INFINITY),
        };
        let lo = if count.is_some() { 0.0 } else { f32::NEG_INFINITY };
        let x = (p[a] - center[a]) / s + shift;
        let id = x.round().clamp(lo, hi);
        let o = if x - id >= 0.0 { 1.0 } else { -1.0 };
        let nb = (id + o).clamp(lo, hi);
        ids[a] = [id - shift, nb - shift];
        n_axis[a] = if nb == id { 1 } else { 2 };
    }
    let mut out = [Vec3::ZERO; 8];
    let mut n = 0;
    for k in 0..n_axis[2] {
        for j in 0..n_axis[1] {
            for i in 0..n_axis[0] {
                let id = Vec3::new(ids[0][i], ids[1][j], ids[2][k]);
                out[n] = p - spacing * id;
                n += 1;
            }
        }
    }
    (out, n)
}

/// Twist around the Y axis by `k` radians per unit of height.
// iq opTwist: c = cos(k p.y), s = sin(k p.y); q = (m*p.xz, p.y)
#[inline]
pub fn twist(p: Vec3, k: f32) -> Vec3 {
    let (s, c) = (k * p.y).sin_cos();
    Vec3::new(c * p.x - s * p.z, p.y, s * p.x + c * p.z)
}

/// Bend in the XY plane by `k` radians per unit along X.
// iq opCheapBend: c = cos(k p.x), s = sin(k p.x); q = (m*p.xy, p.z)
#[inline]
pub fn bend(p: Vec3, k: f32) -> Vec3 {
    let (s, c) = (k * p.x).sin_cos();
    Vec3::new(c * p.x - s * p.y, s * p.x + c * p.y, p.z)
}

/// Lipschitz factor of [`twist`] or [`bend`] over points within distance
/// `r` of the rotation axis: the rotation plus the shear of the angle.
#[inline]
pub fn warp_lipschitz(k: f32, r: f32) -> f32 {
    1.0 + k.abs() * r
}

/// Radial clamp used to keep twist and bend correct far from the axis:
/// projects `p` onto the cylinder of radius `r` around Y (`axis = 1`) or Z
/// (`axis = 2`) and returns the projected point and how far outside it was.
#[inline]
pub fn radial_clamp(p: Vec3, axis: usize, r: f32) -> (Vec3, f32) {
    let q = if axis == 1 { p.xz() } else { p.xy() };
    let len = q.length();
    if len <= r {
        return (p, 0.0);
    }
    let c: Vec2 = q * (r / len);
    let p2 = if axis == 1 {
        Vec3::new(c.x, p.y, c.y)
    } else {
        Vec3::new(c.x, c.y, p.z)
    };
    (p2, len - r)
}
