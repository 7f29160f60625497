//! An independent reference for the depth and normal AOVs: analytic
//! ray–sphere, ray–box (slabs, in the box's frame) and ray–plane
//! intersections over a scene of 8 spheres, 6 rotated boxes and a ground
//! plane, and the comparison of a rendered film with it, pixel by pixel.
//! Shared by the CPU tests (`tests/exact_hits.rs`) and the GPU tests
//! (`raymarch-gpu/tests/exact_hits.rs`, through `#[path]`).
//!
//! The pixels that count are those whose reference hit lies within
//! `max_distance`, off silhouettes (the pixel and its eight neighbours see
//! the same object), where the march did not run out of `max_steps`; those
//! last are counted apart (near a grazing horizon). What else is exempt: a
//! feature thinner than the pixel footprint may be skipped by the march,
//! and is not in this scene.
//!
//! Normals are the tetrahedron's, with taps at h (¼-diagonal) = half the
//! footprint from the hit. The interior pixels for them see one face around
//! them, and their hit lies farther than 2h from every other object and from
//! its face's edges (the taps would measure those too). On a face of
//! curvature κ the tetrahedron itself errs by up to 0.58·h·κ radians (its
//! third moments do not vanish: the error is h times the Hessian's
//! off-diagonal, at most h·κ/√3), so a sphere's normals are held to
//! 1e-3 + 0.6·h·κ, the flat faces to 1e-3.
#![allow(dead_code)]

use glam::{Quat, Vec3};
use raymarch::render::{Camera, Film, Ray};

/// One object of the reference scene.
#[derive(Clone, Copy, Debug)]
pub enum Obj {
    Sphere { c: Vec3, r: f32 },
    Box { c: Vec3, half: Vec3, rot: Quat },
    Plane { y: f32 },
}

/// A reference hit: distance along the ray, object, face, unit normal.
#[derive(Clone, Copy, Debug)]
pub struct RefHit {
    pub t: f64,
    pub obj: usize,
    pub face: usize,
    pub normal: glam::DVec3,
}

/// The test scene: 8 spheres, 6 rotated boxes, the ground plane y = 0.
pub fn objects() -> Vec<Obj> {
    let mut v = Vec::new();
    for k in 0..8 {
        let a = k as f32 * std::f32::consts::TAU / 8.0;
        let r = 0.35 + 0.08 * k as f32;
        v.push(Obj::Sphere {
            c: Vec3::new(2.6 * a.cos(), r + 0.05 * (k % 3) as f32, 2.6 * a.sin() + 0.5),
            r,
        });
    }
    for k in 0..6 {
        let a = (k as f32 + 0.5) * std::f32::consts::TAU / 6.0;
        let half = Vec3::new(0.3 + 0.05 * k as f32, 0.25 + 0.1 * (k % 2) as f32, 0.4);
        let rot = Quat::from_axis_angle(Vec3::new(0.3, 1.0, 0.2 * k as f32).normalize(), 0.4 + 0.3 * k as f32);
        v.push(Obj::Box {
            c: Vec3::new(1.3 * a.cos(), 0.9 + 0.15 * k as f32, 1.3 * a.sin() + 0.5),
            half,
            rot,
        });
    }
    v.push(Obj::Plane { y: 0.0 });
    v
}

/// The scene file's `root` for `objects` (a hard union).
pub fn root_json(objs: &[Obj]) -> String {
    let kids: Vec<String> = objs
        .iter()
        .map(|o| match *o {
            Obj::Sphere { c, r } => format!(r#"{{"sphere": {{"radius": {r:?}}}, "translate": [{:?}, {:?}, {:?}]}}"#, c.x, c.y, c.z),
            Obj::Box { c, half, rot } => {
                let (axis, angle) = rot.to_axis_angle();
                format!(
                    r#"{{"box": {{"half_size": [{:?}, {:?}, {:?}]}}, "rotate": {{"axis": [{:?}, {:?}, {:?}], "degrees": {:?}}}, "translate": [{:?}, {:?}, {:?}]}}"#,
                    half.x,
                    half.y,
                    half.z,
                    axis.x,
                    axis.y,
                    axis.z,
                    angle.to_degrees(),
                    c.x,
                    c.y,
                    c.z
                )
            }
            Obj::Plane { y } => format!(r#"{{"plane": {{"normal": [0, 1, 0], "offset": {y:?}}}}}"#),
        })
        .collect();
    format!(r#"{{"union": [{}]}}"#, kids.join(", "))
}

/// The whole scene file: camera 3 up and 7.5 back, perspective (fov 50°) or
/// orthographic (height 7), no shadows and no AO (they do not change the AOVs).
pub fn scene_json(ortho: bool, w: u32, h: u32) -> String {
    let projection = if ortho {
        r#""projection": "orthographic", "height": 7"#
    } else {
        r#""projection": "perspective", "fov_y": 50"#
    };
    format!(
        r#"{{"camera": {{"position": [0, 3, -7.5], "look_at": [0, 0.6, 0.5], {projection}}},
            "lights": [{{"type": "directional", "direction": [0.3, -1, 0.5]}}],
            "render": {{"width": {w}, "height": {h}, "shadows": false, "ao": false}},
            "root": {}}}"#,
        root_json(&objects())
    )
}

fn d(v: Vec3) -> glam::DVec3 {
    v.as_dvec3()
}

/// The exact distance from `p` to object `ob`.
pub fn distance(ob: &Obj, p: glam::DVec3) -> f64 {
    match *ob {
        Obj::Sphere { c, r } => (p - d(c)).length() - r as f64,
        Obj::Box { c, half, rot } => {
            let q = (rot.as_dquat().inverse() * (p - d(c))).abs() - d(half);
            q.max(glam::DVec3::ZERO).length() + q.max_element().min(0.0)
        }
        Obj::Plane { y } => p.y - y as f64,
    }
}

/// The distance from `p`, on face `face` of box `ob`, to that face's edges
/// (infinite for the other objects).
fn edge_distance(ob: &Obj, face: usize, p: glam::DVec3) -> f64 {
    match *ob {
        Obj::Box { c, half, rot } => {
            let q = rot.as_dquat().inverse() * (p - d(c));
            (0..3)
                .filter(|&a| a != face / 2)
                .map(|a| half[a] as f64 - q[a].abs())
                .fold(f64::INFINITY, f64::min)
        }
        _ => f64::INFINITY,
    }
}

/// The curvature of object `ob` (the largest principal curvature).
fn curvature(ob: &Obj) -> f64 {
    match *ob {
        Obj::Sphere { r, .. } => 1.0 / r as f64,
        _ => 0.0,
    }
}

/// The nearest hit of (o, dir) with `objs`, in f64.
pub fn intersect(objs: &[Obj], o: glam::DVec3, dir: glam::DVec3) -> Option<RefHit> {
    let mut best: Option<RefHit> = None;
    let mut take = |t: f64, obj: usize, face: usize, normal: glam::DVec3| {
        if t > 0.0 && best.is_none_or(|b| t < b.t) {
            best = Some(RefHit { t, obj, face, normal });
        }
    };
    for (i, ob) in objs.iter().enumerate() {
        match *ob {
            Obj::Sphere { c, r } => {
                let oc = o - d(c);
                let b = oc.dot(dir);
                let disc = b * b - (oc.length_squared() - (r as f64).powi(2));
                if disc >= 0.0 {
                    let t = -b - disc.sqrt();
                    take(t, i, 0, (oc + dir * t).normalize());
                }
            }
            Obj::Box { c, half, rot } => {
                let inv = rot.as_dquat().inverse();
                let (lo, ld) = (inv * (o - d(c)), inv * dir);
                let (mut t0, mut t1, mut axis, mut sign) = (f64::NEG_INFINITY, f64::INFINITY, 0, 0.0);
                let mut ok = true;
                for a in 0..3 {
                    let hh = half[a] as f64;
                    if ld[a].abs() < 1e-300 {
                        ok &= lo[a].abs() <= hh;
                        continue;
                    }
                    let (ta, tb) = ((-hh - lo[a]) / ld[a], (hh - lo[a]) / ld[a]);
                    let (near, s) = if ta < tb { (ta, -1.0) } else { (tb, 1.0) };
                    if near > t0 {
                        (t0, axis, sign) = (near, a, s);
                    }
                    t1 = t1.min(ta.max(tb));
                }
                if ok && t0 <= t1 && t0 > 0.0 {
                    let mut n = glam::DVec3::ZERO;
                    n[axis] = sign;
                    take(t0, i, axis * 2 + (sign > 0.0) as usize, rot.as_dquat() * n);
                }
            }
            Obj::Plane { y } => {
                if dir.y.abs() > 0.0 {
                    take((y as f64 - o.y) / dir.y, i, 0, glam::DVec3::Y);
                }
            }
        }
    }
    best
}

/// What a comparison found.
#[derive(Debug, Default)]
pub struct Report {
    /// Pixels that count for the depth.
    pub counted: usize,
    /// Of those, within the relative tolerance.
    pub depth_ok: usize,
    /// Pixels off silhouettes where the march ran out of max_steps (not counted).
    pub out_of_steps: usize,
    /// Interior pixels (same face around) for the normal.
    pub normal_counted: usize,
    /// Of those, within the angle.
    pub normal_ok: usize,
    /// Median relative depth error of the counted pixels.
    pub median: f64,
    /// 99th percentile of it.
    pub p99: f64,
    /// Median relative depth error on the ground plane alone.
    pub plane_median: f64,
}

impl Report {
    pub fn depth_fraction(&self) -> f64 {
        self.depth_ok as f64 / self.counted.max(1) as f64
    }
    pub fn normal_fraction(&self) -> f64 {
        self.normal_ok as f64 / self.normal_counted.max(1) as f64
    }

    /// Prints the comparison of render `what` (of `pixels` pixels) and
    /// asserts the bar: a quarter of the pixels count, ≥ 99.5 % of them
    /// within the depth tolerance, ≥ 99 % of interior normals within theirs.
    pub fn assert_exact(&self, what: &str, pixels: u32) {
        eprintln!(
            "{what}: depth {}/{} within tolerance ({:.3} %), median {:.2e}, p99 {:.2e}, plane median {:.2e}; \
             {} out of steps; normals {}/{} ({:.3} %)",
            self.depth_ok,
            self.counted,
            100.0 * self.depth_fraction(),
            self.median,
            self.p99,
            self.plane_median,
            self.out_of_steps,
            self.normal_ok,
            self.normal_counted,
            100.0 * self.normal_fraction(),
        );
        assert!(
            self.counted > (pixels / 4) as usize,
            "{what}: too few pixels count: {self:?}"
        );
        assert!(self.depth_fraction() >= 0.995, "{what}: depth: {self:?}");
        assert!(self.normal_fraction() >= 0.99, "{what}: normals: {self:?}");
    }
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    v[((v.len() - 1) as f64 * q).round() as usize]
}

/// Compares `film` (rendered with `camera` at w×h, `max_steps`,
/// `max_distance`) with the reference: depth within `rel` relative, normals
/// within `angle` radians.
#[allow(clippy::too_many_arguments)]
pub fn compare(
    film: &Film,
    camera: &Camera,
    w: u32,
    h: u32,
    max_steps: u32,
    max_distance: f32,
    rel: f64,
    angle: f64,
) -> Report {
    let objs = objects();
    let frame = camera.frame();
    let (angle_px, size_px) = camera.pixel_footprint(h);
    let rays: Vec<Ray> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| camera.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h))
        .collect();
    let hits: Vec<Option<RefHit>> = rays
        .iter()
        .map(|r| intersect(&objs, d(r.origin), d(r.dir).normalize()).filter(|x| x.t < max_distance as f64))
        .collect();
    let at = |i: i64, j: i64| -> Option<RefHit> {
        if i < 0 || j < 0 || i >= w as i64 || j >= h as i64 {
            None
        } else {
            hits[(j * w as i64 + i) as usize]
        }
    };
    let mut rep = Report::default();
    let (mut errs, mut plane_errs) = (Vec::new(), Vec::new());
    for j in 0..h as i64 {
        for i in 0..w as i64 {
            let Some(x) = at(i, j) else { continue };
            let around: Vec<Option<RefHit>> = (-1..=1)
                .flat_map(|dj| (-1..=1).map(move |di| (di, dj)))
                .map(|(di, dj)| at(i + di, j + dj))
                .collect();
            if !around.iter().all(|y| y.is_some_and(|y| y.obj == x.obj)) {
                continue; // a silhouette
            }
            let k = (j * w as i64 + i) as usize;
            if film.steps[k] >= max_steps {
                rep.out_of_steps += 1;
                continue;
            }
            let ray = &rays[k];
            let t_len = d(ray.dir).length();
            let p = d(ray.origin) + d(ray.dir) / t_len * x.t;
            let reference = (p - d(camera.position)).dot(d(frame.forward));
            let err = ((film.depth[k] as f64 - reference) / reference).abs();
            let err = if err.is_nan() { f64::INFINITY } else { err };
            rep.counted += 1;
            rep.depth_ok += (err <= rel) as usize;
            errs.push(err);
            if matches!(objs[x.obj], Obj::Plane { .. }) {
                plane_errs.push(err);
            }
            // The tetrahedron's tap offset, as the renderer takes it.
            let tap = (0.5 * (angle_px as f64 * x.t + size_px as f64)).max(1e-4);
            let clear = objs
                .iter()
                .enumerate()
                .all(|(o, ob)| o == x.obj || distance(ob, p) > 2.0 * tap)
                && edge_distance(&objs[x.obj], x.face, p) > 2.0 * tap;
            if clear && around.iter().all(|y| y.is_some_and(|y| y.face == x.face)) {
                let n = d(film.normal[k]);
                let a = n.normalize().dot(x.normal).clamp(-1.0, 1.0).acos();
                rep.normal_counted += 1;
                rep.normal_ok += (a <= angle + 0.6 * tap * curvature(&objs[x.obj])) as usize;
            }
        }
    }
    rep.median = quantile(&mut errs, 0.5);
    rep.p99 = quantile(&mut errs, 0.99);
    rep.plane_median = quantile(&mut plane_errs, 0.5);
    rep
}
