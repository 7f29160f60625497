//! Independent ground truth for the primitive distances, in f64.
//!
//! Nothing here calls `sdf::primitives`: each shape is rebuilt from its
//! definition (a cross-section polygon, a centre curve, a list of faces) and
//! its distance computed by brute force. Curved pieces are polylines of many
//! chords; a chord of a circle of radius `R` that spans `2π/N` lies at most
//! `R·(1 − cos(π/N))` from its arc (the sagitta), and every function that
//! samples an arc also returns that bound, to be added to the tolerance.

use glam::{DVec2, DVec3};
use std::f64::consts::PI;

/// Chords per full turn of a circle.
pub const CHORDS: usize = 2048;

/// Largest distance between an arc of radius `r` and its chords when a full
/// turn is cut into `n` chords.
pub fn sagitta(r: f64, n: usize) -> f64 {
    r * (1.0 - (PI / n as f64).cos())
}

/// Distance from `p` to the segment `a`–`b` (which may be a point), squared.
pub fn segment_dist2_2d(p: DVec2, a: DVec2, b: DVec2) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).length_squared()
}

/// Distance from `p` to the segment `a`–`b` in 3D, squared.
pub fn segment_dist2(p: DVec3, a: DVec3, b: DVec3) -> f64 {
    let ab = b - a;
    let len2 = ab.length_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(ab) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (a + ab * t - p).length_squared()
}

/// A closed region of the plane bounded by one or more closed loops
/// (even-odd rule), with the largest chord error of its curved edges.
#[derive(Clone, Debug)]
pub struct Region {
    /// Closed loops; the last point joins the first.
    pub loops: Vec<Vec<DVec2>>,
    /// Largest distance between the loops and the true boundary.
    pub error: f64,
}

impl Region {
    /// Signed distance to the boundary: negative inside (even-odd).
    pub fn signed_distance(&self, p: DVec2) -> f64 {
        let mut d2 = f64::INFINITY;
        let mut inside = false;
        for l in &self.loops {
            let n = l.len();
            for i in 0..n {
                let (a, b) = (l[i], l[(i + 1) % n]);
                d2 = d2.min(segment_dist2_2d(p, a, b));
                // Crossing test of the ray from p towards +x.
                if (a.y > p.y) != (b.y > p.y) {
                    let x = a.x + (p.y - a.y) / (b.y - a.y) * (b.x - a.x);
                    if x > p.x {
                        inside = !inside;
                    }
                }
            }
        }
        if inside {
            -d2.sqrt()
        } else {
            d2.sqrt()
        }
    }

    /// Signed distance in 3D to the solid swept by turning this region,
    /// which must be symmetric about the vertical axis, around Y. The nearest
    /// point of a solid of revolution lies in the meridian half-plane of `p`.
    pub fn revolved(&self, p: DVec3) -> f64 {
        self.signed_distance(DVec2::new(p.x.hypot(p.z), p.y))
    }
}

/// `n + 1` points on the arc of centre `c` and radius `r` from angle `a0` to
/// `a1` (radians, counter-clockwise from +x), both ends included.
pub fn arc(c: DVec2, r: f64, a0: f64, a1: f64, n: usize) -> Vec<DVec2> {
    (0..=n)
        .map(|i| {
            let t = a0 + (a1 - a0) * i as f64 / n as f64;
            c + r * DVec2::new(t.cos(), t.sin())
        })
        .collect()
}

/// A full circle as a closed loop of [`CHORDS`] chords.
pub fn circle(c: DVec2, r: f64) -> Vec<DVec2> {
    let mut v = arc(c, r, 0.0, 2.0 * PI, CHORDS);
    v.pop();
    v
}

/// Chords for an arc spanning `angle` radians, at the density of [`CHORDS`].
pub fn chords_for(angle: f64) -> usize {
    ((angle.abs() / (2.0 * PI) * CHORDS as f64).ceil() as usize).max(8)
}

/// Convex hull (counter-clockwise) of a point set: Andrew's monotone chain.
pub fn convex_hull(mut pts: Vec<DVec2>) -> Vec<DVec2> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    let cross = |o: DVec2, a: DVec2, b: DVec2| (a - o).perp_dot(b - o);
    let mut lower: Vec<DVec2> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<DVec2> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

// ---------------------------------------------------------------------------
// Meridian cross-sections (full, symmetric about x = 0) of solids of revolution.

/// Sphere of radius `r`.
pub fn sphere_section(r: f64) -> Region {
    Region {
        loops: vec![circle(DVec2::ZERO, r)],
        error: sagitta(r, CHORDS),
    }
}

/// Torus: two discs of radius `minor` at x = ±`major`.
pub fn torus_section(major: f64, minor: f64) -> Region {
    Region {
        loops: vec![
            circle(DVec2::new(major, 0.0), minor),
            circle(DVec2::new(-major, 0.0), minor),
        ],
        error: sagitta(minor, CHORDS),
    }
}

/// Axis-aligned rectangle of half extents `hx`, `hy`.
pub fn rect_section(hx: f64, hy: f64) -> Region {
    Region {
        loops: vec![vec![
            DVec2::new(-hx, -hy),
            DVec2::new(hx, -hy),
            DVec2::new(hx, hy),
            DVec2::new(-hx, hy),
        ]],
        error: 0.0,
    }
}

/// Trapezoid: radius `r1` at y = −h, `r2` at y = +h.
pub fn frustum_section(h: f64, r1: f64, r2: f64) -> Region {
    Region {
        loops: vec![vec![
            DVec2::new(-r1, -h),
            DVec2::new(r1, -h),
            DVec2::new(r2, h),
            DVec2::new(-r2, h),
        ]],
        error: 0.0,
    }
}

/// Convex hull of two discs on the Y axis: radius `r1` at y = `y1` and `r2` at `y2`.
pub fn two_disc_hull_section(y1: f64, r1: f64, y2: f64, r2: f64) -> Region {
    let mut pts = circle(DVec2::new(0.0, y1), r1);
    pts.extend(circle(DVec2::new(0.0, y2), r2));
    Region {
        loops: vec![convex_hull(pts)],
        error: sagitta(r1.max(r2), CHORDS),
    }
}

/// Disc of radius `r` without the part above y = `h`.
pub fn cut_disc_section(r: f64, h: f64) -> Region {
    // The circle meets the line at angle a0 = asin(h/r) (right) and π − a0
    // (left); the kept arc runs clockwise from a0 through −π/2 to −π − a0.
    let a0 = (h / r).asin();
    let a1 = -PI - a0;
    let n = chords_for(a0 - a1);
    // The closing chord along y = h is implied by the loop.
    Region {
        loops: vec![arc(DVec2::ZERO, r, a0, a1, n)],
        error: sagitta(r, CHORDS),
    }
}

/// A vesica's meridian section: the lens between (0, −r) and (0, r) of half
/// width `w`, the intersection of two discs of radius `d + w` centred at
/// (∓d, 0), d = (r² − w²) / 2w (built here as two arcs, not from iq's formula).
pub fn lens_section(r: f64, w: f64) -> Region {
    let d = (r * r - w * w) / (2.0 * w);
    let big = d + w;
    let half = (r / big).asin();
    let n = chords_for(2.0 * half);
    // Right arc (centre (−d, 0)) bottom to top, then left arc (centre (d, 0)) top to bottom.
    let mut pts = arc(DVec2::new(-d, 0.0), big, -half, half, n);
    pts.pop();
    let mut left = arc(DVec2::new(d, 0.0), big, PI - half, PI + half, n);
    left.pop();
    pts.extend(left);
    Region {
        loops: vec![pts],
        error: sagitta(big, CHORDS),
    }
}

// ---------------------------------------------------------------------------
// Tubes: a centre curve inflated by a radius.

/// A polyline in 3D.
#[derive(Clone, Debug)]
pub struct Curve {
    /// The vertices, in order.
    pub pts: Vec<DVec3>,
    /// Closed (the last point joins the first).
    pub closed: bool,
    /// Largest distance between the polyline and the true curve.
    pub error: f64,
}

impl Curve {
    /// Distance from `p` to the polyline.
    pub fn distance(&self, p: DVec3) -> f64 {
        let n = self.pts.len();
        let m = if self.closed { n } else { n - 1 };
        (0..m)
            .map(|i| segment_dist2(p, self.pts[i], self.pts[(i + 1) % n]))
            .fold(f64::INFINITY, f64::min)
            .sqrt()
    }
}

/// The arc of radius `r` in the XY plane from angle −`a` to `a` measured
/// from +Y towards +X.
pub fn capped_torus_curve(r: f64, a: f64) -> Curve {
    let n = chords_for(2.0 * a);
    let pts = (0..=n)
        .map(|i| {
            let t = -a + 2.0 * a * i as f64 / n as f64;
            DVec3::new(r * t.sin(), r * t.cos(), 0.0)
        })
        .collect();
    // Chords of 2a/n ≤ 2π/CHORDS each.
    Curve {
        pts,
        closed: false,
        error: sagitta(r, CHORDS),
    }
}

/// A stadium in the XY plane: half circles of radius `r` about (0, ±`le`)
/// joined by the straight lines x = ±`r`.
pub fn link_curve(le: f64, r: f64) -> Curve {
    let half = CHORDS / 2;
    let mut pts: Vec<DVec3> = Vec::new();
    for p in arc(DVec2::new(0.0, le), r, 0.0, PI, half) {
        pts.push(DVec3::new(p.x, p.y, 0.0));
    }
    for p in arc(DVec2::new(0.0, -le), r, PI, 2.0 * PI, half) {
        pts.push(DVec3::new(p.x, p.y, 0.0));
    }
    Curve {
        pts,
        closed: true,
        error: sagitta(r, CHORDS),
    }
}

// ---------------------------------------------------------------------------
// Convex polyhedra and triangles.

/// Closest point to `p` on the triangle `a`, `b`, `c` (Ericson, Real-Time
/// Collision Detection, 5.1.5: Voronoi regions of the vertices, then of the
/// edges, then the face).
pub fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return a;
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return b;
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return a + ab * (d1 / (d1 - d3));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return c;
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return a + ac * (d2 / (d2 - d6));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && d4 - d3 >= 0.0 && d5 - d6 >= 0.0 {
        return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
    }
    let denom = 1.0 / (va + vb + vc);
    a + ab * (vb * denom) + ac * (vc * denom)
}

/// Distance from `p` to the triangle `a`, `b`, `c`.
pub fn triangle_distance(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> f64 {
    (p - closest_on_triangle(p, a, b, c)).length()
}

/// A convex polyhedron given by its planar faces.
#[derive(Clone, Debug)]
pub struct Polyhedron {
    /// Faces: vertices in order around the face, and the outward unit normal.
    pub faces: Vec<(Vec<DVec3>, DVec3)>,
}

impl Polyhedron {
    /// From vertices and faces (indices in order around each face, either way round).
    pub fn new(verts: &[DVec3], faces: &[&[usize]]) -> Polyhedron {
        let centre = verts.iter().copied().sum::<DVec3>() / verts.len() as f64;
        let faces = faces
            .iter()
            .map(|f| {
                let v: Vec<DVec3> = f.iter().map(|&i| verts[i]).collect();
                // Newell's normal, turned to point away from the centre.
                let mut n = DVec3::ZERO;
                for i in 0..v.len() {
                    let (a, b) = (v[i], v[(i + 1) % v.len()]);
                    n += DVec3::new(
                        (a.y - b.y) * (a.z + b.z),
                        (a.z - b.z) * (a.x + b.x),
                        (a.x - b.x) * (a.y + b.y),
                    );
                }
                let mut n = n.normalize();
                if n.dot(v[0] - centre) < 0.0 {
                    n = -n;
                }
                (v, n)
            })
            .collect();
        Polyhedron { faces }
    }

    /// Signed distance: to the nearest face polygon, negative when `p` is
    /// behind every face plane.
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        let mut d = f64::INFINITY;
        let mut inside = true;
        for (v, n) in &self.faces {
            inside &= n.dot(p - v[0]) < 0.0;
            for i in 1..v.len() - 1 {
                d = d.min(triangle_distance(p, v[0], v[i], v[i + 1]));
            }
        }
        if inside {
            -d
        } else {
            d
        }
    }
}

/// Axis-aligned box centred on `c` with half extents `h`.
pub fn box_polyhedron(c: DVec3, h: DVec3) -> Polyhedron {
    let v: Vec<DVec3> = (0..8)
        .map(|i| {
            c + DVec3::new(
                if i & 1 == 0 { -h.x } else { h.x },
                if i & 2 == 0 { -h.y } else { h.y },
                if i & 4 == 0 { -h.z } else { h.z },
            )
        })
        .collect();
    Polyhedron::new(
        &v,
        &[
            &[0, 2, 6, 4],
            &[1, 3, 7, 5],
            &[0, 1, 5, 4],
            &[2, 3, 7, 6],
            &[0, 1, 3, 2],
            &[4, 5, 7, 6],
        ],
    )
}

/// Square pyramid: base of side `base` in the XZ plane centred on the origin, apex at y = `h`.
pub fn pyramid_polyhedron(base: f64, h: f64) -> Polyhedron {
    let b = 0.5 * base;
    let v = [
        DVec3::new(-b, 0.0, -b),
        DVec3::new(b, 0.0, -b),
        DVec3::new(b, 0.0, b),
        DVec3::new(-b, 0.0, b),
        DVec3::new(0.0, h, 0.0),
    ];
    Polyhedron::new(&v, &[&[0, 1, 2, 3], &[0, 1, 4], &[1, 2, 4], &[2, 3, 4], &[3, 0, 4]])
}

/// Regular octahedron with vertices at ±`s` on each axis.
pub fn octahedron_polyhedron(s: f64) -> Polyhedron {
    let v = [
        DVec3::new(s, 0.0, 0.0),
        DVec3::new(-s, 0.0, 0.0),
        DVec3::new(0.0, s, 0.0),
        DVec3::new(0.0, -s, 0.0),
        DVec3::new(0.0, 0.0, s),
        DVec3::new(0.0, 0.0, -s),
    ];
    let mut faces: Vec<[usize; 3]> = Vec::new();
    for x in [0, 1] {
        for y in [2, 3] {
            for z in [4, 5] {
                faces.push([x, y, z]);
            }
        }
    }
    let refs: Vec<&[usize]> = faces.iter().map(|f| &f[..]).collect();
    Polyhedron::new(&v, &refs)
}

/// A prism along Z from z = −`h` to `h` over a convex polygon in the XY plane.
pub fn prism_polyhedron(poly: &[DVec2], h: f64) -> Polyhedron {
    let n = poly.len();
    let mut v: Vec<DVec3> = poly.iter().map(|p| DVec3::new(p.x, p.y, -h)).collect();
    v.extend(poly.iter().map(|p| DVec3::new(p.x, p.y, h)));
    let bottom: Vec<usize> = (0..n).collect();
    let top: Vec<usize> = (n..2 * n).collect();
    let sides: Vec<[usize; 4]> = (0..n).map(|i| [i, (i + 1) % n, n + (i + 1) % n, n + i]).collect();
    let mut faces: Vec<&[usize]> = vec![&bottom, &top];
    faces.extend(sides.iter().map(|s| &s[..]));
    Polyhedron::new(&v, &faces)
}

/// Regular hexagon with apothem `r` along ±Y (vertices on ±X).
pub fn hexagon(r: f64) -> Vec<DVec2> {
    let rv = r / (PI / 6.0).cos();
    (0..6)
        .map(|i| {
            let t = i as f64 * PI / 3.0;
            DVec2::new(rv * t.cos(), rv * t.sin())
        })
        .collect()
}

/// Equilateral triangle of side 2`r`, centroid at the origin, a vertex on +Y.
pub fn equilateral_triangle(r: f64) -> Vec<DVec2> {
    let s3 = 3f64.sqrt();
    vec![
        DVec2::new(-r, -r / s3),
        DVec2::new(r, -r / s3),
        DVec2::new(0.0, 2.0 * r / s3),
    ]
}

// ---------------------------------------------------------------------------
// Other shapes.

/// Exact distance to an axis-aligned box centred on the origin, by the
/// closest point (clamp) outside and the nearest face inside.
pub fn box_distance(p: DVec3, h: DVec3) -> f64 {
    let q = p.clamp(-h, h);
    if q == p {
        -(h - p.abs()).min_element()
    } else {
        (p - q).length()
    }
}

/// Signed distance to a box frame: half extents `b`, bars of half thickness
/// `e`. Outside: the nearest of its twelve bars. Inside: the distance to the
/// complement, which is the outside of the outer box plus three square
/// tunnels `|p_i| < b_i − 2e, |p_j| < b_j − 2e` through it.
pub fn box_frame_distance(p: DVec3, b: DVec3, e: f64) -> f64 {
    let mut out = f64::INFINITY;
    let mut inside = false;
    for axis in 0..3 {
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        for si in [-1.0, 1.0] {
            for sj in [-1.0, 1.0] {
                let mut c = DVec3::ZERO;
                c[i] = si * (b[i] - e);
                c[j] = sj * (b[j] - e);
                let mut h = DVec3::splat(e);
                h[axis] = b[axis];
                let d = box_distance(p - c, h);
                out = out.min(d);
                inside |= d < 0.0;
            }
        }
    }
    if !inside {
        return out;
    }
    let mut depth = (b - p.abs()).min_element();
    for axis in 0..3 {
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let hole = DVec2::new(b[i] - 2.0 * e, b[j] - 2.0 * e);
        if hole.x > 0.0 && hole.y > 0.0 {
            let q = DVec2::new(p[i], p[j]);
            depth = depth.min((q.abs() - hole).max(DVec2::ZERO).length());
        }
    }
    -depth
}

/// Exact signed distance to the ellipsoid with semi-axes `r`: the closest
/// point is `x_i = r_i² y_i / (r_i² + t)` for the root `t` of
/// `Σ (r_i y_i / (r_i² + t))² = 1` above `−min r_i²` (Eberly, "Distance from a
/// point to an ellipse, an ellipsoid, or a hyperellipsoid"), found by bisection.
pub fn ellipsoid_distance(p: DVec3, r: DVec3) -> f64 {
    let y = p.abs();
    let r2 = r * r;
    let inside = (y / r).length_squared() < 1.0;
    if y.length_squared() == 0.0 {
        return -r.min_element();
    }
    // Among the axes where y_i > 0 the largest pole is −min r_i².
    let mut lo = f64::INFINITY;
    for i in 0..3 {
        if y[i] > 0.0 {
            lo = lo.min(r2[i]);
        }
    }
    let mut lo = -lo;
    let mut hi = (r * y).length();
    let f = |t: f64| ((r * y) / (r2 + DVec3::splat(t))).length_squared() - 1.0;
    for _ in 0..200 {
        let mid = 0.5 * (lo + hi);
        if mid <= lo || mid >= hi {
            break;
        }
        if f(mid) > 0.0 {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    let t = 0.5 * (lo + hi);
    let x = r2 * y / (r2 + DVec3::splat(t));
    let d = (y - x).length();
    if inside {
        -d
    } else {
        d
    }
}
