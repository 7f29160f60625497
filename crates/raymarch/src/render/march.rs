//! Sphere tracing (Hart 1996) with a pixel-footprint hit threshold and
//! optional over-relaxation (Keinert et al. 2014, "Enhanced Sphere Tracing").

use super::camera::Ray;
use crate::accel::Counters;
use crate::field::CompiledSdf;
use crate::geom::Aabb;

/// Where a ray stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray; meaningful when `hit`.
    pub t: f32,
    /// Distance evaluations taken.
    pub steps: u32,
    /// True when the ray reached a surface.
    pub hit: bool,
}

/// The hit threshold at distance t: `scale · (angle · t + size)`, the pixel's
/// footprint (perspective: angle; orthographic: size), with a small floor.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Footprint {
    /// Pixel angle (perspective).
    pub angle: f32,
    /// Pixel size (orthographic).
    pub size: f32,
}

impl Footprint {
    /// Threshold at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> f32 {
        (self.angle * t + self.size).max(1e-5)
    }
}

/// Sphere tracing parameters.
#[derive(Clone, Copy, Debug)]
pub struct Marcher<'a> {
    /// The scene.
    pub sdf: &'a CompiledSdf,
    /// Step cap.
    pub max_steps: u32,
    /// Rays stop at this distance.
    pub max_distance: f32,
    /// Over-relaxation ω in [1, 2); 1 is plain sphere tracing.
    pub omega: f32,
    /// 1 / L for a tree whose Lipschitz bound L exceeds 1, else 1.
    pub step_scale: f32,
    /// The scene's bounding box, used to skip empty space before and after it.
    pub bounds: Aabb,
}

/// Entry and exit distances of `ray` through box `b`, if it crosses it.
#[inline]
pub fn ray_box(ray: &Ray, b: &Aabb) -> Option<(f32, f32)> {
    let inv = ray.dir.recip();
    let mut t0 = 0.0f32;
    let mut t1 = f32::INFINITY;
    for a in 0..3 {
        let (lo, hi) = (b.min[a], b.max[a]);
        if inv[a].is_infinite() {
            // Parallel to the slab: inside it or never.
            if ray.origin[a] < lo || ray.origin[a] > hi {
                return None;
            }
            continue;
        }
        let (mut ta, mut tb) = ((lo - ray.origin[a]) * inv[a], (hi - ray.origin[a]) * inv[a]);
        if ta > tb {
            std::mem::swap(&mut ta, &mut tb);
        }
        // NaN (inf − inf) cannot occur: origins are finite.
        t0 = t0.max(ta);
        t1 = t1.min(tb);
        if t0 > t1 {
            return None;
        }
    }
    Some((t0, t1))
}

impl<'a> Marcher<'a> {
    /// A marcher for `sdf` with the given limits.
    pub fn new(sdf: &'a CompiledSdf, max_steps: u32, max_distance: f32, omega: f32) -> Marcher<'a> {
        let l = sdf.lipschitz();
        Marcher {
            sdf,
            max_steps,
            max_distance,
            omega,
            step_scale: if l > 1.0 { 1.0 / l } else { 1.0 },
            bounds: sdf.bounds(),
        }
    }

    /// Traces `ray` until the distance falls below the footprint threshold.
    pub fn march(&self, ray: &Ray, fp: &Footprint, c: &mut Counters) -> Hit {
        let miss = |steps| Hit {
            t: f32::INFINITY,
            steps,
            hit: false,
        };
        let Some((t_in, t_out)) = ray_box(ray, &self.bounds.inflate(1e-3)) else {
            return miss(0);
        };
        let t_end = t_out.min(self.max_distance);
        let mut t = t_in;
        let (mut t_prev, mut d_prev) = (t, 0.0f32);
        let mut omega = self.omega;
        let mut steps = 0;
        while steps < self.max_steps {
            let d = self.sdf.distance(ray.at(t), c) * self.step_scale;
            steps += 1;
            // Over-relaxed step overshot: the unbounding spheres no longer
            // overlap. Go back to the last safe step and continue unrelaxed.
            if omega > 1.0 && steps > 1 && d.abs() + d_prev < t - t_prev {
                t = t_prev + d_prev;
                omega = 1.0;
                continue;
            }
            if d < fp.at(t) {
                // The surface is at least d further along the ray: take that
                // last safe step for free (it sharpens the depth).
                return Hit {
                    t: t + d,
                    steps,
                    hit: true,
                };
            }
            if t > t_end {
                break;
            }
            t_prev = t;
            d_prev = d;
            t += omega * d;
        }
        miss(steps)
    }
}
