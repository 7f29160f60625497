//! The exact surfaces of the compared shapes, and distances to them.
//!
//! A shape is (∪ spheres ∪ boxes) − ∪ z-cylinders (a hole through everything).
//! One description serves fidget (a [`Tree`]), raymarch (a scene file) and
//! the error measurement (exact distances, in f64).
//!
//! The field `f = max(min(spheres, boxes), −cylinders)` is exact for one
//! primitive but only a bound for the CSG (inside a union, outside a
//! difference near a rim): `|f(p)|` is a *lower* bound of the distance to the
//! surface (it is 1-Lipschitz and zero on the surface). The distance itself
//! ([`Shape::distance`]) is the smallest distance to a candidate point that
//! lies on the surface: the nearest point of every primitive surface and of
//! every face plane of a box (clamped to the face), of every crease curve
//! (box edges, the circles where a plane or a sphere cuts a sphere, the
//! circles where a box's z-planes cut a hole) and the crease vertices (box
//! corners, where an edge pierces a sphere or a hole). Near the surface the
//! nearest surface point is always one of those, so the distance is exact
//! for the shapes here (checked against the lower bound: never below it).

use fidget::context::Tree;
use raymarch::glam::DVec3;

/// How close to 0 the field must be at a point for it to be on the surface.
const ON_SURFACE: f64 = 1e-9;

/// A sphere, an axis-aligned box and a z-cylinder hole.
#[derive(Clone, Copy, Debug)]
pub enum Prim {
    Sphere { c: DVec3, r: f64 },
    Box { c: DVec3, half: DVec3 },
}

/// A shape to mesh.
#[derive(Clone, Debug)]
pub struct Shape {
    pub name: &'static str,
    pub parts: Vec<Prim>,
    /// Infinite z-cylinders (centre x, centre y, radius) subtracted from the parts.
    pub holes: Vec<(f64, f64, f64)>,
}

fn sd_sphere(p: DVec3, c: DVec3, r: f64) -> f64 {
    (p - c).length() - r
}

fn sd_box(p: DVec3, c: DVec3, half: DVec3) -> f64 {
    let q = (p - c).abs() - half;
    q.max(DVec3::ZERO).length() + q.max_element().min(0.0)
}

fn sd_hole(p: DVec3, (cx, cy, r): (f64, f64, f64)) -> f64 {
    (p.x - cx).hypot(p.y - cy) - r
}

/// A crease curve.
#[derive(Clone, Copy, Debug)]
enum Curve {
    Segment(DVec3, DVec3),
    Circle { c: DVec3, n: DVec3, r: f64 },
}

impl Curve {
    fn length(&self) -> f64 {
        match *self {
            Curve::Segment(a, b) => (b - a).length(),
            Curve::Circle { r, .. } => std::f64::consts::TAU * r,
        }
    }

    /// The point at parameter `t` in [0, 1).
    fn at(&self, t: f64) -> DVec3 {
        match *self {
            Curve::Segment(a, b) => a + (b - a) * t,
            Curve::Circle { c, n, r } => {
                let (u, v) = n.any_orthonormal_pair();
                let a = std::f64::consts::TAU * t;
                c + r * (u * a.cos() + v * a.sin())
            }
        }
    }

    fn nearest(&self, p: DVec3) -> DVec3 {
        match *self {
            Curve::Segment(a, b) => {
                let d = b - a;
                a + d * ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0)
            }
            Curve::Circle { c, n, r } => {
                let w = (p - c) - n * (p - c).dot(n);
                let w = if w.length() > 1e-12 {
                    w
                } else {
                    n.any_orthonormal_vector()
                };
                c + r * w.normalize()
            }
        }
    }
}

fn box_faces(c: DVec3, half: DVec3) -> impl Iterator<Item = (usize, f64)> {
    (0..3).flat_map(move |k| [(k, c[k] - half[k]), (k, c[k] + half[k])])
}

fn box_edges(c: DVec3, half: DVec3) -> Vec<Curve> {
    let mut out = Vec::new();
    for k in 0..3 {
        let (i, j) = ((k + 1) % 3, (k + 2) % 3);
        for si in [-1.0, 1.0] {
            for sj in [-1.0, 1.0] {
                let mut a = c;
                a[i] += si * half[i];
                a[j] += sj * half[j];
                let mut b = a;
                a[k] -= half[k];
                b[k] += half[k];
                out.push(Curve::Segment(a, b));
            }
        }
    }
    out
}

/// Splitmix64 in [0, 1).
pub fn unit(s: &mut u64) -> f64 {
    *s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *s;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
}

/// A uniformly distributed unit vector.
fn direction(s: &mut u64) -> DVec3 {
    loop {
        let v = DVec3::new(unit(s), unit(s), unit(s)) * 2.0 - 1.0;
        let l = v.length_squared();
        if l > 1e-6 && l <= 1.0 {
            return v / l.sqrt();
        }
    }
}

impl Shape {
    /// The field: exact for one primitive, a bound for the CSG.
    pub fn f(&self, p: DVec3) -> f64 {
        let mut u = f64::INFINITY;
        for prim in &self.parts {
            u = u.min(match *prim {
                Prim::Sphere { c, r } => sd_sphere(p, c, r),
                Prim::Box { c, half } => sd_box(p, c, half),
            });
        }
        for &h in &self.holes {
            u = u.max(-sd_hole(p, h));
        }
        u
    }

    /// The same field as a fidget tree (the box as in the render benchmark:
    /// exact, with 1e-12 under the root against a NaN gradient on faces).
    pub fn tree(&self) -> Tree {
        let (x, y, z) = (Tree::x(), Tree::y(), Tree::z());
        let mut u: Option<Tree> = None;
        for prim in &self.parts {
            let t = match *prim {
                Prim::Sphere { c, r } => {
                    let (dx, dy, dz) = (x.clone() - c.x as f32, y.clone() - c.y as f32, z.clone() - c.z as f32);
                    (dx.square() + dy.square() + dz.square()).sqrt() - r as f32
                }
                Prim::Box { c, half } => {
                    let qx = (x.clone() - c.x as f32).abs() - half.x as f32;
                    let qy = (y.clone() - c.y as f32).abs() - half.y as f32;
                    let qz = (z.clone() - c.z as f32).abs() - half.z as f32;
                    let outside = (qx.clone().max(0.0).square()
                        + qy.clone().max(0.0).square()
                        + qz.clone().max(0.0).square()
                        + 1e-12)
                        .sqrt();
                    outside + qx.max(qy).max(qz).min(0.0)
                }
            };
            u = Some(match u {
                None => t,
                Some(u) => u.min(t),
            });
        }
        let mut u = u.expect("a shape has parts");
        for &(cx, cy, r) in &self.holes {
            let d = ((x.clone() - cx as f32).square() + (y.clone() - cy as f32).square()).sqrt() - r as f32;
            u = u.max(-d);
        }
        u
    }

    /// The same shape as a raymarch scene file (the holes 10 units long:
    /// infinite within the bounds).
    pub fn scene_json(&self) -> String {
        let parts: Vec<String> = self
            .parts
            .iter()
            .map(|p| match *p {
                Prim::Sphere { c, r } => {
                    format!(
                        r#"{{"sphere": {{"radius": {r}}}, "translate": [{}, {}, {}]}}"#,
                        c.x, c.y, c.z
                    )
                }
                Prim::Box { c, half } => format!(
                    r#"{{"box": {{"half_size": [{}, {}, {}]}}, "translate": [{}, {}, {}]}}"#,
                    half.x, half.y, half.z, c.x, c.y, c.z
                ),
            })
            .collect();
        let mut root = if parts.len() == 1 {
            parts[0].clone()
        } else {
            format!(r#"{{"union": [{}]}}"#, parts.join(", "))
        };
        for &(cx, cy, r) in &self.holes {
            root = format!(
                r#"{{"subtract": [{root}, {{"cylinder": {{"radius": {r}, "half_height": 10}}, "rotate": {{"axis": [1, 0, 0], "degrees": 90}}, "translate": [{cx}, {cy}, 0]}}]}}"#
            );
        }
        // The camera and light of the common scene (meshing ignores them).
        format!(
            r#"{{"camera": {{"projection": "orthographic", "position": [0, 0, 5], "look_at": [0, 0, 0], "up": [0, 1, 0], "height": 2.5}}, "lights": [{{"type": "directional", "direction": [0, 0, -1], "color": [1, 1, 1], "intensity": 1.0}}], "root": {root}}}"#
        )
    }

    fn on_surface(&self, p: DVec3) -> bool {
        self.f(p).abs() < ON_SURFACE
    }

    /// The z-range of the parts (where a hole's wall can be).
    fn z_range(&self) -> (f64, f64) {
        self.parts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| {
                let (c, e) = match *p {
                    Prim::Sphere { c, r } => (c.z, r),
                    Prim::Box { c, half } => (c.z, half.z),
                };
                (lo.min(c - e), hi.max(c + e))
            })
    }

    /// Crease curve candidates (not all of every curve is on the surface).
    fn curves(&self) -> Vec<Curve> {
        let mut out = Vec::new();
        for (i, p) in self.parts.iter().enumerate() {
            if let Prim::Box { c, half } = *p {
                out.extend(box_edges(c, half));
            }
            for q in &self.parts[i + 1..] {
                match (*p, *q) {
                    (Prim::Sphere { c, r }, Prim::Box { c: bc, half })
                    | (Prim::Box { c: bc, half }, Prim::Sphere { c, r }) => {
                        // Where the sphere cuts a face plane of the box.
                        for (k, w) in box_faces(bc, half) {
                            let d = w - c[k];
                            if d.abs() < r {
                                let mut cc = c;
                                cc[k] = w;
                                out.push(Curve::Circle {
                                    c: cc,
                                    n: DVec3::AXES[k],
                                    r: (r * r - d * d).sqrt(),
                                });
                            }
                        }
                    }
                    (Prim::Sphere { c, r }, Prim::Sphere { c: c2, r: r2 }) => {
                        let d = (c2 - c).length();
                        if d < r + r2 && d > (r - r2).abs() {
                            let a = (d * d + r * r - r2 * r2) / (2.0 * d);
                            let n = (c2 - c) / d;
                            out.push(Curve::Circle {
                                c: c + n * a,
                                n,
                                r: (r * r - a * a).sqrt(),
                            });
                        }
                    }
                    (Prim::Box { .. }, Prim::Box { .. }) => {} // not needed for the shapes here
                }
            }
        }
        // A hole meets a box's z-faces in circles (its x- and y-faces would be
        // lines, and a sphere a non-planar curve: neither is on the surface of
        // the shapes here, so they are left out).
        for &(cx, cy, r) in &self.holes {
            for p in &self.parts {
                if let Prim::Box { c, half } = *p {
                    for w in [c.z - half.z, c.z + half.z] {
                        out.push(Curve::Circle {
                            c: DVec3::new(cx, cy, w),
                            n: DVec3::Z,
                            r,
                        });
                    }
                }
            }
        }
        out
    }

    /// Crease vertex candidates: box corners, and where box edges pierce
    /// spheres and holes.
    fn vertices(&self) -> Vec<DVec3> {
        let mut out = Vec::new();
        for p in &self.parts {
            let Prim::Box { c, half } = *p else { continue };
            for e in box_edges(c, half) {
                let Curve::Segment(a, b) = e else { continue };
                out.extend([a, b]);
                let d = b - a;
                // t in [0, 1] with |(a + t d − c) masked|² = r², the mask
                // keeping all axes for a sphere and x, y for a z-hole.
                let mut pierce = |c: DVec3, r: f64, mask: DVec3| {
                    let (am, dm) = ((a - c) * mask, d * mask);
                    let (qa, qb, qc) = (dm.dot(dm), 2.0 * dm.dot(am), am.dot(am) - r * r);
                    let disc = qb * qb - 4.0 * qa * qc;
                    if qa > 1e-18 && disc >= 0.0 {
                        for s in [-1.0, 1.0] {
                            let t = (-qb + s * disc.sqrt()) / (2.0 * qa);
                            if (0.0..=1.0).contains(&t) {
                                out.push(a + d * t);
                            }
                        }
                    }
                };
                for q in &self.parts {
                    if let Prim::Sphere { c, r } = *q {
                        pierce(c, r, DVec3::ONE);
                    }
                }
                for &(cx, cy, r) in &self.holes {
                    pierce(DVec3::new(cx, cy, 0.0), r, DVec3::new(1.0, 1.0, 0.0));
                }
            }
        }
        out
    }

    /// `n` points uniformly distributed over the surface (by area), and
    /// points along its creases (`per_unit` per unit length).
    pub fn surface_samples(&self, n: usize, per_unit: f64, seed: u64) -> (Vec<DVec3>, Vec<DVec3>) {
        let (z0, z1) = self.z_range();
        // Areas of the primitive surfaces (the holes' walls over the parts' z-range).
        let area = |i: usize| -> f64 {
            if i < self.parts.len() {
                match self.parts[i] {
                    Prim::Sphere { r, .. } => 2.0 * std::f64::consts::TAU * r * r,
                    Prim::Box { half: h, .. } => 8.0 * (h.x * h.y + h.y * h.z + h.z * h.x),
                }
            } else {
                std::f64::consts::TAU * self.holes[i - self.parts.len()].2 * (z1 - z0)
            }
        };
        let count = self.parts.len() + self.holes.len();
        let total: f64 = (0..count).map(area).sum();
        let mut s = seed;
        let mut surface = Vec::new();
        for i in 0..count {
            let m = (n as f64 * area(i) / total).round() as usize;
            for _ in 0..m {
                let p = if i < self.parts.len() {
                    match self.parts[i] {
                        Prim::Sphere { c, r } => c + r * direction(&mut s),
                        Prim::Box { c, half } => {
                            let faces = [half.y * half.z, half.z * half.x, half.x * half.y];
                            let mut pick = unit(&mut s) * (faces[0] + faces[1] + faces[2]);
                            let mut k = 0;
                            while k < 2 && pick >= faces[k] {
                                pick -= faces[k];
                                k += 1;
                            }
                            let mut q = DVec3::new(unit(&mut s), unit(&mut s), unit(&mut s)) * 2.0 - 1.0;
                            q[k] = if unit(&mut s) < 0.5 { -1.0 } else { 1.0 };
                            c + q * half
                        }
                    }
                } else {
                    let (cx, cy, r) = self.holes[i - self.parts.len()];
                    let a = std::f64::consts::TAU * unit(&mut s);
                    DVec3::new(cx + r * a.cos(), cy + r * a.sin(), z0 + (z1 - z0) * unit(&mut s))
                };
                if self.on_surface(p) {
                    surface.push(p);
                }
            }
        }
        let mut creases = Vec::new();
        for c in self.curves() {
            let m = (c.length() * per_unit).ceil() as usize;
            for j in 0..m {
                let p = c.at((j as f64 + 0.5) / m as f64);
                if self.on_surface(p) {
                    creases.push(p);
                }
            }
        }
        (surface, creases)
    }

    /// Candidate nearest points (all on the surface primitives' or creases'
    /// supports; the caller keeps those on the surface).
    pub fn candidates(&self) -> Candidates {
        Candidates {
            curves: self.curves(),
            vertices: self.vertices().into_iter().filter(|&v| self.on_surface(v)).collect(),
        }
    }

    /// The exact distance from `p` to the surface (see the module's
    /// documentation), and the lower bound |f(p)|.
    pub fn distance(&self, cand: &Candidates, p: DVec3) -> (f64, f64) {
        let mut best = f64::INFINITY;
        let mut try_point = |q: DVec3| {
            let d = (q - p).length();
            if d < best && self.on_surface(q) {
                best = d;
            }
        };
        for prim in &self.parts {
            match *prim {
                Prim::Sphere { c, r } => {
                    let v = p - c;
                    let v = if v.length() > 1e-12 { v } else { DVec3::X };
                    try_point(c + r * v.normalize());
                }
                Prim::Box { c, half } => {
                    for (k, w) in box_faces(c, half) {
                        let mut q = p.clamp(c - half, c + half);
                        q[k] = w;
                        try_point(q);
                    }
                }
            }
        }
        for &(cx, cy, r) in &self.holes {
            let (dx, dy) = (p.x - cx, p.y - cy);
            let l = dx.hypot(dy).max(1e-12);
            try_point(DVec3::new(cx + r * dx / l, cy + r * dy / l, p.z));
        }
        for c in &cand.curves {
            try_point(c.nearest(p));
        }
        for &v in &cand.vertices {
            let d = (v - p).length();
            best = best.min(d);
        }
        (best, self.f(p).abs())
    }
}

/// Precomputed creases of a shape.
pub struct Candidates {
    curves: Vec<Curve>,
    vertices: Vec<DVec3>,
}

/// The common CSG scene: (sphere(−0.6, 0, 0; 0.5) ∪ sphere(0.6, 0, 0; 0.5) ∪
/// box(half 0.4)) − the z-cylinder of radius 0.2.
pub fn common() -> Shape {
    Shape {
        name: "common CSG scene",
        parts: vec![
            Prim::Sphere {
                c: DVec3::new(-0.6, 0.0, 0.0),
                r: 0.5,
            },
            Prim::Sphere {
                c: DVec3::new(0.6, 0.0, 0.0),
                r: 0.5,
            },
            Prim::Box {
                c: DVec3::ZERO,
                half: DVec3::splat(0.4),
            },
        ],
        holes: vec![(0.0, 0.0, 0.2)],
    }
}

/// A sphere off the lattice's centre.
pub fn sphere() -> Shape {
    Shape {
        name: "sphere",
        parts: vec![Prim::Sphere {
            c: DVec3::new(0.013, -0.021, 0.007),
            r: 0.9,
        }],
        holes: vec![],
    }
}

/// A box whose faces are off the lattice's planes.
pub fn cuboid() -> Shape {
    Shape {
        name: "box",
        parts: vec![Prim::Box {
            c: DVec3::new(0.013, -0.021, 0.007),
            half: DVec3::new(0.9, 0.7, 0.5),
        }],
        holes: vec![],
    }
}
