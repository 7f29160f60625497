//! Primitive distance functions, one short function each, in the style of
//! Inigo Quilez's catalogue (<https://iquilezles.org/articles/distfunctions/>).
//!
//! Every function takes the query point in the primitive's local frame and
//! returns a signed distance: negative inside. Functions whose name starts
//! with `ud` are unsigned (the shape has no inside). [`crate::sdf::Shape`]
//! records, for each, whether the value is the exact Euclidean distance or
//! only a bound.

use glam::{Vec2, Vec3, Vec3Swizzles};

#[inline]
fn dot2(v: Vec3) -> f32 {
    v.dot(v)
}

#[inline]
fn dot2_2(v: Vec2) -> f32 {
    v.dot(v)
}

/// Plane with unit normal `n`, at signed offset `h` from the origin along `n`; exact.
// iq sdPlane: dot(p,n) + h (here the offset is measured along n, so it is subtracted)
#[inline]
pub fn plane(p: Vec3, n: Vec3, h: f32) -> f32 {
    p.dot(n) - h
}

/// Sphere of radius `r`; exact.
// iq sdSphere: length(p) - r
#[inline]
pub fn sphere(p: Vec3, r: f32) -> f32 {
    p.length() - r
}

/// Axis-aligned box with half extents `b`; exact.
// iq sdBox: length(max(q,0)) + min(max(q.x,q.y,q.z),0), q = |p| - b
#[inline]
pub fn cuboid(p: Vec3, b: Vec3) -> f32 {
    let q = p.abs() - b;
    q.max(Vec3::ZERO).length() + q.max_element().min(0.0)
}

/// Box with half extents `b` (rounding included) and edge radius `r`; exact.
// iq sdRoundBox: q = |p| - b + r; length(max(q,0)) + min(max(q),0) - r
#[inline]
pub fn round_box(p: Vec3, b: Vec3, r: f32) -> f32 {
    let q = p.abs() - b + Vec3::splat(r);
    q.max(Vec3::ZERO).length() + q.max_element().min(0.0) - r
}

/// The twelve edges of a box with half extents `b`, as bars of half-thickness `e`; exact.
// iq sdBoxFrame
#[inline]
pub fn box_frame(p: Vec3, b: Vec3, e: f32) -> f32 {
    let p = p.abs() - b;
    let q = (p + Vec3::splat(e)).abs() - Vec3::splat(e);
    let a = Vec3::new(p.x, q.y, q.z);
    let b = Vec3::new(q.x, p.y, q.z);
    let c = Vec3::new(q.x, q.y, p.z);
    let side = |v: Vec3| v.max(Vec3::ZERO).length() + v.max_element().min(0.0);
    side(a).min(side(b)).min(side(c))
}

/// Torus in the XZ plane with ring radius `major` and tube radius `minor`; exact.
// iq sdTorus: length(vec2(length(p.xz)-t.x, p.y)) - t.y
#[inline]
pub fn torus(p: Vec3, major: f32, minor: f32) -> f32 {
    Vec2::new(p.xz().length() - major, p.y).length() - minor
}

/// Arc of a torus in the XY plane, symmetric about +Y, with half aperture
/// given by `sc = (sin, cos)`; exact. iq's `sqrt(dot(p,p) + ra² - 2 ra k)`
/// is written as the distance to the arc's end point (cap side) or to the
/// centre circle (ring side), the same value without the cancellation that
/// costs it half its digits near the circle (errors of 1e-4 inside the tube).
// iq sdCappedTorus: k = (sc.y*p.x > sc.x*p.y) ? dot(p.xy,sc) : length(p.xy); sqrt(dot(p,p) + ra^2 - 2 ra k) - rb
#[inline]
pub fn capped_torus(p: Vec3, sc: Vec2, ra: f32, rb: f32) -> f32 {
    let p = Vec3::new(p.x.abs(), p.y, p.z);
    let rho = if sc.y * p.x > sc.x * p.y {
        (p - (sc * ra).extend(0.0)).length()
    } else {
        Vec2::new(p.xy().length() - ra, p.z).length()
    };
    rho - rb
}

/// A chain link: a torus of radii `r1`, `r2` in the XY plane stretched by `le` along Y; exact.
// iq sdLink: q = (p.x, max(|p.y|-le,0), p.z); length(vec2(length(q.xy)-r1, q.z)) - r2
#[inline]
pub fn link(p: Vec3, le: f32, r1: f32, r2: f32) -> f32 {
    let q = Vec3::new(p.x, (p.y.abs() - le).max(0.0), p.z);
    Vec2::new(q.xy().length() - r1, q.z).length() - r2
}

/// Infinite cylinder of radius `r` around the Y axis; exact.
// iq sdCylinder (infinite): length(p.xz - c.xy) - c.z
#[inline]
pub fn infinite_cylinder(p: Vec3, r: f32) -> f32 {
    p.xz().length() - r
}

/// Cylinder of radius `r` around Y, capped at y = ±h; exact.
// iq sdCappedCylinder: d = |vec2(length(p.xz), p.y)| - vec2(r,h); min(max(d.x,d.y),0) + length(max(d,0))
#[inline]
pub fn capped_cylinder(p: Vec3, r: f32, h: f32) -> f32 {
    let d = Vec2::new(p.xz().length(), p.y).abs() - Vec2::new(r, h);
    d.x.max(d.y).min(0.0) + d.max(Vec2::ZERO).length()
}

/// Capsule: the segment `a`–`b` inflated by `r`; exact.
// iq sdCapsule: h = clamp(dot(pa,ba)/dot(ba,ba),0,1); length(pa - ba*h) - r
#[inline]
pub fn capsule(p: Vec3, a: Vec3, b: Vec3, r: f32) -> f32 {
    let pa = p - a;
    let ba = b - a;
    let h = (pa.dot(ba) / ba.dot(ba)).clamp(0.0, 1.0);
    (pa - ba * h).length() - r
}

/// Cone frustum around Y, from radius `r1` at y = -h to `r2` at y = +h; exact.
// iq sdCappedCone (exact)
#[inline]
pub fn capped_cone(p: Vec3, h: f32, r1: f32, r2: f32) -> f32 {
    let q = Vec2::new(p.xz().length(), p.y);
    let k1 = Vec2::new(r2, h);
    let k2 = Vec2::new(r2 - r1, 2.0 * h);
    let ca = Vec2::new(q.x - q.x.min(if q.y < 0.0 { r1 } else { r2 }), q.y.abs() - h);
    let cb = q - k1 + k2 * ((k1 - q).dot(k2) / dot2_2(k2)).clamp(0.0, 1.0);
    let s = if cb.x < 0.0 && ca.y < 0.0 { -1.0 } else { 1.0 };
    s * dot2_2(ca).min(dot2_2(cb)).sqrt()
}

/// Round cone: spheres of radius `r1` at the origin and `r2` at y = `h`, and their hull; exact.
// iq sdRoundCone: b = (r1-r2)/h, a = sqrt(1-b^2), k = dot(q, (-b,a))
#[inline]
pub fn round_cone(p: Vec3, r1: f32, r2: f32, h: f32) -> f32 {
    let b = (r1 - r2) / h;
    let a = (1.0 - b * b).sqrt();
    let q = Vec2::new(p.xz().length(), p.y);
    let k = q.dot(Vec2::new(-b, a));
    if k < 0.0 {
        q.length() - r1
    } else if k > a * h {
        (q - Vec2::new(0.0, h)).length() - r2
    } else {
        q.dot(Vec2::new(a, b)) - r1
    }
}

/// Square pyramid with a unit base centred on the origin (XZ) and apex at y = `h`; exact.
// iq sdPyramid
#[inline]
pub fn pyramid(p: Vec3, h: f32) -> f32 {
    let m2 = h * h + 0.25;
    let (mut px, py, mut pz) = (p.x.abs(), p.y, p.z.abs());
    if pz > px {
        std::mem::swap(&mut px, &mut pz);
    }
    px -= 0.5;
    pz -= 0.5;
    let q = Vec3::new(pz, h * py - 0.5 * px, h * px + 0.5 * py);
    let s = (-q.x).max(0.0);
    let t = ((q.y - 0.5 * pz) / (m2 + 0.25)).clamp(0.0, 1.0);
    let a = m2 * (q.x + s) * (q.x + s) + q.y * q.y;
    let b = m2 * (q.x + 0.5 * t) * (q.x + 0.5 * t) + (q.y - m2 * t) * (q.y - m2 * t);
    let d2 = if q.y.min(-q.x * m2 - q.y * 0.5) > 0.0 {
        0.0
    } else {
        a.min(b)
    };
    // iq's formula measures the four sides only. Below the base the nearest
    // point is on the base square; inside, the base face may be the nearest.
    if py < 0.0 {
        return Vec3::new(px.max(0.0), py, pz.max(0.0)).length();
    }
    (((d2 + q.z * q.z) / m2).sqrt() * sign(q.z.max(-py))).max(-py)
}

/// Regular octahedron with vertices at distance `s` on each axis; exact.
// iq sdOctahedron (exact)
#[inline]
pub fn octahedron(p: Vec3, s: f32) -> f32 {
    let p = p.abs();
    let m = p.x + p.y + p.z - s;
    let q = if 3.0 * p.x < m {
        p
    } else if 3.0 * p.y < m {
        p.yzx()
    } else if 3.0 * p.z < m {
        p.zxy()
    } else {
        return m * 0.577_350_26;
    };
    let k = (0.5 * (q.z - q.y + s)).clamp(0.0, s);
    Vec3::new(q.x, q.y - s + k, q.z - k).length()
}

/// Hexagonal prism along Z with apothem `r` (centre to edge) and half length `h`; exact.
// iq sdHexPrism
#[inline]
pub fn hex_prism(p: Vec3, r: f32, h: f32) -> f32 {
    const K: Vec3 = Vec3::new(-0.866_025_4, 0.5, 0.577_350_26);
    let p = p.abs();
    let mut xy = p.xy();
    xy -= 2.0 * K.xy().dot(xy).min(0.0) * K.xy();
    let d = Vec2::new(
        (xy - Vec2::new(xy.x.clamp(-K.z * r, K.z * r), r)).length() * sign(xy.y - r),
        p.z - h,
    );
    d.x.max(d.y).min(0.0) + d.max(Vec2::ZERO).length()
}

/// Equilateral triangle in the XY plane with half side `r` (centroid at the
/// origin, one vertex on +Y), extruded along Z by ±`h`; exact.
// iq sdEquilateralTriangle (2D, exact) extruded with iq opExtrusion
#[inline]
pub fn tri_prism(p: Vec3, r: f32, h: f32) -> f32 {
    const K: f32 = 1.732_050_8;
    let mut q = Vec2::new(p.x.abs() - r, p.y + r / K);
    if q.x + K * q.y > 0.0 {
        q = Vec2::new(q.x - K * q.y, -K * q.x - q.y) / 2.0;
    }
    q.x -= q.x.clamp(-2.0 * r, 0.0);
    let d2 = -q.length() * sign(q.y);
    extrude(d2, p.z, h)
}

/// Ellipsoid with semi-axes `r`; a bound, not exact, and 1-Lipschitz.
// The unit sphere scaled by r: (|p/r| - 1) min(r), a bound on both sides; outside also the
// bounding box, which is never farther than the ellipsoid. (iq's k0 (k0 - 1) / k1 overstates the
// depth inside and, beyond an aspect ratio of about 2, its slope outside grows past 1.)
#[inline]
pub fn ellipsoid(p: Vec3, r: Vec3) -> f32 {
    (((p / r).length() - 1.0) * r.min_element()).max(cuboid(p, r))
}

/// Triangle `a`, `b`, `c`; exact, unsigned.
// iq udTriangle
#[inline]
pub fn ud_triangle(p: Vec3, a: Vec3, b: Vec3, c: Vec3) -> f32 {
    let (ba, pa) = (b - a, p - a);
    let (cb, pb) = (c - b, p - b);
    let (ac, pc) = (a - c, p - c);
    let nor = ba.cross(ac);
    let outside = sign(ba.cross(nor).dot(pa)) + sign(cb.cross(nor).dot(pb)) + sign(ac.cross(nor).dot(pc)) < 2.0;
    if outside {
        edge2(ba, pa).min(edge2(cb, pb)).min(edge2(ac, pc)).sqrt()
    } else {
        (nor.dot(pa) * nor.dot(pa) / dot2(nor)).sqrt()
    }
}

/// Planar convex quad `a`, `b`, `c`, `d`; exact, unsigned.
// iq udQuad
#[inline]
pub fn ud_quad(p: Vec3, a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> f32 {
    let (ba, pa) = (b - a, p - a);
    let (cb, pb) = (c - b, p - b);
    let (dc, pc) = (d - c, p - c);
    let (ad, pd) = (a - d, p - d);
    let nor = ba.cross(ad);
    let outside = sign(ba.cross(nor).dot(pa))
        + sign(cb.cross(nor).dot(pb))
        + sign(dc.cross(nor).dot(pc))
        + sign(ad.cross(nor).dot(pd))
        < 3.0;
    if outside {
        edge2(ba, pa)
            .min(edge2(cb, pb))
            .min(edge2(dc, pc))
            .min(edge2(ad, pd))
            .sqrt()
    } else {
        (nor.dot(pa) * nor.dot(pa) / dot2(nor)).sqrt()
    }
}

/// Sphere of radius `r` with the cap above y = `h` cut off (the part below the plane is kept); exact.
// iq sdCutSphere: w = sqrt(r^2-h^2); s = max((h-r) q.x^2 + w^2 (h+r-2 q.y), h q.x - w q.y)
// iq's formula keeps the part above y = h, so it is evaluated mirrored: y -> -y, h -> -h.
#[inline]
pub fn cut_sphere(p: Vec3, r: f32, h: f32) -> f32 {
    let h = -h;
    let w = (r * r - h * h).sqrt();
    let q = Vec2::new(p.xz().length(), -p.y);
    let s = ((h - r) * q.x * q.x + w * w * (h + r - 2.0 * q.y)).max(h * q.x - w * q.y);
    if s < 0.0 {
        q.length() - r
    } else if q.x < w {
        h - q.y
    } else {
        (q - Vec2::new(w, h)).length()
    }
}

// Distance from the origin-relative point `pa` to the segment `0`–`ba`, squared.
#[inline]
fn edge2(ba: Vec3, pa: Vec3) -> f32 {
    dot2(ba * (ba.dot(pa) / dot2(ba)).clamp(0.0, 1.0) - pa)
}

// Exact extrusion of a 2D distance `d` along z by ±h (iq opExtrusion).
#[inline]
fn extrude(d: f32, z: f32, h: f32) -> f32 {
    let w = Vec2::new(d, z.abs() - h);
    w.x.max(w.y).min(0.0) + w.max(Vec2::ZERO).length()
}

// GLSL sign(): 0 at 0.
#[inline]
fn sign(x: f32) -> f32 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Vesica: the lens between `a` and `b` (two sphere caps swept round the segment), `w` its half
/// width at the middle, 0 < w <= |b - a| / 2; exact.
// iq sdVesicaSegment: q = (radial, |axial|) about the centre; d = (r²-w²)/(2w); the tip (0, r) where r·q.x < d·(q.y-r), else |q-(-d,0)| - (d+w)
#[inline]
pub fn vesica(p: Vec3, a: Vec3, b: Vec3, w: f32) -> f32 {
    let c = (a + b) * 0.5;
    let l = (b - a).length();
    let v = (b - a) / l;
    let y = (p - c).dot(v);
    let q = Vec2::new((p - c - y * v).length(), y.abs());
    let r = 0.5 * l;
    let d = 0.5 * (r * r - w * w) / w;
    if r * q.x < d * (q.y - r) {
        (q - Vec2::new(0.0, r)).length()
    } else {
        (q - Vec2::new(-d, 0.0)).length() - (d + w)
    }
}
