//! Sphere tracing (Hart 1996) with a pixel-footprint hit threshold and
//! optional over-relaxation (Keinert et al. 2014, "Enhanced Sphere Tracing"),
//! then each hit refined onto the surface along the ray ([`Marcher::refine`]).
//!
//! The footprint test decides *whether* a ray sees a surface; where it stops
//! is only as precise as the footprint, and far less at grazing angles (the
//! distance to a plane is perpendicular to it, the ray still has far to go).
//! The refinement moves the hit to the root of the field along the ray: a
//! safe sphere-tracing step, then secant steps through the last two samples
//! (clamped between one safe step and [`REFINE_STRETCH`] of them), then, once a sample
//! lands inside, the Illinois variant of regula falsi in that bracket. A
//! plane is found in one step (the field is linear along the ray); curved
//! surfaces in two or three. Every candidate is evaluated before it is kept,
//! and the hit is always an evaluated point on the outside, so the normal,
//! the material and the shadow origin are taken outside the surface.
//!
//! A ray that runs close beside a face, or through a hole, without closing
//! in creeps on in steps of its distance. Where the scene's program is small
//! and bounded ([`crate::field::interval`]), such a walk tries the clearance
//! test ([`Marcher::clear`]): bounds of the field over the rest of the ray
//! that stay above the footprint make it a miss at once. It changes no
//! image, only the step counts of those misses.

use super::camera::Ray;
use crate::accel::Counters;
use crate::field::lanes::LANES;

/// Rays traced together ([`Marcher::march_all`], the soft shadows): enough
/// that those in one cell fill the [`LANES`]. On this project's VM, with
/// eight lanes, 64 rays made the forest 8 % faster than 32 and 16 % faster
/// than 16, and 128 in bands of a whole tile gained nothing more; with
/// sixteen, 128 (a block's 64 primary rays at once, its shadow rays 128 at
/// a time) measured as fast as 64 or faster on four scenes of five.
pub const FLIGHT: usize = 8 * LANES;
use crate::field::cells::finite_extent;
use crate::field::{interval, CompiledSdf, Step};
use crate::geom::Aabb;
use crate::op;
use crate::sdf::Blend;
use glam::Vec3;

/// Where a ray stopped.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the ray; meaningful when `hit`.
    pub t: f32,
    /// Distance evaluations taken.
    pub steps: u32,
    /// True when the ray reached a surface.
    pub hit: bool,
    /// Distance evaluations the refinement took (not counted in `steps`).
    pub refine: u32,
}

impl Hit {
    /// A ray that stopped without a hit after `steps` evaluations.
    pub fn miss(steps: u32) -> Hit {
        Hit {
            t: f32::INFINITY,
            steps,
            hit: false,
            refine: 0,
        }
    }
}

/// A ray part-way through its trace: where it is, its last safe sample,
/// its relaxation, its steps and where it ends.
#[derive(Clone, Copy, Debug)]
struct Walk {
    t: f32,
    t_prev: f32,
    d_prev: f32,
    omega: f32,
    steps: u32,
    t_end: f32,
    // The step from which the walk may try the clearance test again.
    clear_at: u32,
    // In a grounded scene, where the ray leaves the near box for good and
    // where it then meets the ground ([`Approach::leave`]).
    leave: f32,
    ground: f32,
}

/// A hit's refinement part-way ([`Marcher::refine`]): the march's hit
/// sample and steps, the bracket or secant samples, the Illinois weights,
/// the evaluations taken and the point it needs next, or its result. Driven
/// one evaluation at a time, so that the refinements of many rays share
/// their evaluations ([`Marcher::march_all`]).
#[derive(Clone, Copy, Debug)]
struct Refine {
    hit: (f32, f32),
    // The march's steps, and the evaluations it took before the refinement.
    steps: u32,
    extra: u32,
    // a: the outside sample nearest the surface; b: the sample before it,
    // or the inside end of the bracket once there is one.
    a: (f32, f32),
    b: (f32, f32),
    bracket: bool,
    tolerance: f32,
    // Illinois: the weights of a's and b's values in the chord.
    wa: f32,
    wb: f32,
    side: i32,
    evals: u32,
    // The next point, and the line's value there when a secant predicts it.
    next: f32,
    predicted: Option<f32>,
    done: Option<f32>,
}

impl Refine {
    /// The refinement of `hit`, the sample that passed the footprint test
    /// after `steps` steps and `extra` more evaluations, with `prev` the
    /// sample before it (see [`Marcher::refine`]).
    fn new(hit: (f32, f32), prev: (f32, f32), steps: u32, extra: u32) -> Refine {
        let (t, d) = hit;
        let mut r = Refine {
            hit,
            steps,
            extra,
            a: hit,
            b: hit,
            bracket: false,
            tolerance: 0.0,
            wa: 1.0,
            wb: 1.0,
            side: 0,
            evals: 0,
            next: t,
            predicted: None,
            done: None,
        };
        if d < 0.0 {
            // The hit sample is inside (over-relaxation, or a start inside).
            if prev.1 > 0.0 && prev.0 < t {
                (r.a, r.b, r.bracket) = (prev, hit, true);
            } else {
                r.done = Some(t + d);
                return r;
            }
        }
        r.tolerance = REFINE_TOLERANCE * r.a.0.max(1e-3);
        r.propose();
        r
    }

    /// The next point to evaluate, or the end: converged, or the outside
    /// point nearest the surface once the evaluations run out.
    fn propose(&mut self) {
        if self.evals >= REFINE_EVALS {
            self.done = Some(self.a.0);
            return;
        }
        let (a, b) = (self.a, self.b);
        self.predicted = None;
        let next = if self.bracket {
            // Regula falsi in (a, b).
            let (fa, fb) = (self.wa * a.1, self.wb * b.1);
            a.0 + fa * (b.0 - a.0) / (fa - fb)
        } else {
            // Secant through b and a, between one and REFINE_STRETCH safe steps ahead.
            let slope = (a.1 - b.1) / (a.0 - b.0);
            let secant = if a.0 > b.0 && slope < 0.0 {
                a.0 - a.1 / slope
            } else {
                a.0 + a.1
            };
            let next = secant.clamp(a.0 + a.1, a.0 + REFINE_STRETCH * a.1);
            if a.0 > b.0 && slope < 0.0 {
                self.predicted = Some(a.1 + slope * (next - a.0));
            }
            next
        };
        if !(next - a.0).is_finite() || (next - a.0).abs() <= self.tolerance {
            self.done = Some(a.0);
            return;
        }
        self.next = next;
    }

    /// Where the refinement needs the distance next; none once it is done.
    fn point(&self) -> Option<f32> {
        self.done.is_none().then_some(self.next)
    }

    /// Takes the distance `dn` (times the step scale) at [`Refine::point`].
    fn take(&mut self, dn: f32) {
        let next = self.next;
        self.evals += 1;
        // No root along the ray: it passes within a footprint of the
        // surface without crossing it. Keep the march's point, as without
        // refinement.
        let silhouette = Some(self.hit.0 + self.hit.1);
        if self.predicted.is_some_and(|v| (dn - v).abs() > 0.5 * self.a.1) {
            // The field is not the line the secant drew (it bends away:
            // the ray passed one surface and heads for another).
            self.done = silhouette;
            return;
        }
        if dn >= 0.0 {
            if self.bracket {
                self.a = (next, dn);
                self.wa = 1.0;
                if self.side > 0 {
                    self.wb *= 0.5;
                }
                self.side = 1;
            } else if dn >= self.a.1 * REFINE_FALL {
                // Not approaching (or too slowly to tell from rounding):
                // the ray passes the surface (a silhouette); going on
                // would reach a farther one.
                self.done = silhouette;
                return;
            } else {
                (self.b, self.a) = (self.a, (next, dn));
            }
            if dn == 0.0 {
                self.done = Some(self.a.0);
                return;
            }
        } else {
            self.b = (next, dn);
            self.wb = 1.0;
            if self.bracket && self.side < 0 {
                self.wa *= 0.5;
            }
            self.side = -1;
            self.bracket = true;
        }
        if self.bracket && self.b.0 - self.a.0 <= self.tolerance {
            self.done = Some(self.a.0);
            return;
        }
        self.propose();
    }

    /// The refined t and the evaluations taken, once done.
    fn result(&self) -> (f32, u32) {
        (self.done.expect("a finished refinement"), self.evals)
    }

    /// The hit, once done.
    fn hit(&self) -> Hit {
        let (t, n) = self.result();
        Hit {
            t,
            steps: self.steps,
            hit: true,
            refine: n + self.extra,
        }
    }
}

/// Where a step leaves a ray: stopped, or hit with its refinement to run.
#[derive(Clone, Copy, Debug)]
enum Stop {
    Done(Hit),
    Refine(Refine),
}

/// A ray in flight in [`Marcher::march_all`]: marching, or refining its hit
/// (the refinement's evaluations join the marching rays').
#[derive(Clone, Copy, Debug)]
enum Flight {
    March(Walk),
    Refine(Refine),
}

/// Most distance evaluations one refinement takes.
pub const REFINE_EVALS: u32 = 6;
/// A secant step goes at most this many sphere-tracing steps ahead: the
/// ground seen at 0.9° or more is reached in one step. A feature thinner
/// along the ray than that jump (at most this many times the hit's distance,
/// itself below one footprint) may be skipped; head on, the jump is about
/// the hit's distance.
pub const REFINE_STRETCH: f32 = 64.0;
/// Before it lands inside, each step must lower the distance below this
/// fraction of the last one (127/128: slower falls need more than
/// [`REFINE_STRETCH`] steps anyway, and their secants would be rounding).
pub const REFINE_FALL: f32 = 0.9921875;
/// The refinement stops once a step moves the point less than this, relative
/// to t (f32 resolves about 6e-8).
pub const REFINE_TOLERANCE: f32 = 1e-6;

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

/// Where a ray from outside a grounded scene can first meet its surface:
/// for a root union of finite children and one ground plane (whose box is
/// infinite, so that the scene's box gives the march no start), the box
/// that the finite children are at least their distance away from
/// (`field::cells::finite_extent`), grown by the root's blend, and the
/// plane. Before the nearer of the grown box and the plane the field stays
/// above every footprint: the march starts there ([`Approach::start`]).
/// Shadow rays end where they leave the near box, as they end at the box
/// of a finite scene ([`Approach::shadow_end`]). The naive loop and every
/// accelerator do both alike, on the CPU and the GPU.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Approach {
    /// The finite children's box, grown by the root blend's reach plus its
    /// k (how far below its operands a smooth union goes at most).
    pub near: Aabb,
    /// The ground plane: its normal and offset (value n·p − h).
    pub ground: (Vec3, f32),
}

impl Approach {
    /// The approach of `sdf`, when its box is infinite and its root is a
    /// union of finite children and one plane.
    pub fn of(sdf: &CompiledSdf) -> Option<Approach> {
        let tree = &sdf.tree;
        if tree.bounds().is_finite() {
            return None;
        }
        let root = tree.root_node();
        if !matches!(root.op, op::UNION | op::SMOOTH_UNION) {
            return None;
        }
        let mut ground = None;
        for &c in tree.children(root) {
            let n = &tree.nodes[c as usize];
            if n.bounds().is_finite() {
                continue;
            }
            if n.op == op::PLANE && ground.is_none() {
                ground = Some((Vec3::new(n.params[0], n.params[1], n.params[2]), n.params[3]));
            } else {
                return None;
            }
        }
        let blend = if root.op == op::SMOOTH_UNION {
            (Blend::from_code(root.params[1]).support() + 1.0) * root.params[0]
        } else {
            0.0
        };
        Some(Approach {
            near: finite_extent(tree)?.inflate(blend),
            ground: ground?,
        })
    }

    /// Where the march of `ray` may start: the plane's root along it, or its
    /// entry into the near box grown by twice the footprint at the box's
    /// far side (so that no footprint test before it could pass), whichever
    /// comes first; infinite when it meets neither. `step_scale` is the
    /// march's (1/L).
    pub fn start(&self, ray: &Ray, fp: &Footprint, step_scale: f32) -> f32 {
        let t_ground = self.ground_root(ray);
        let far = (ray.origin - self.near.center()).length() + 0.5 * self.near.extent().length();
        let grow = 2.0 * fp.at(far) / step_scale;
        let t_near = ray_box(ray, &self.near.inflate(grow)).map_or(f32::INFINITY, |(t0, _)| t0);
        t_ground.min(t_near)
    }

    /// Where `ray`, whose walk ends at `t_end`, leaves the near box grown
    /// by twice the footprint at `t_end` (at once when it never enters it),
    /// and where it meets the ground (infinite when it heads up). Past
    /// that exit the finite children stay above every footprint the walk
    /// tests, and the root's blend has no reach: only the ground can be met.
    pub fn leave(&self, ray: &Ray, fp: &Footprint, step_scale: f32, t_end: f32) -> (f32, f32) {
        let grow = 2.0 * fp.at(t_end) / step_scale;
        let exit = ray_box(ray, &self.near.inflate(grow)).map_or(0.0, |(_, t1)| t1);
        (exit, self.ground_root(ray))
    }

    /// Where `ray` meets the ground: 0 from below it, infinite when it
    /// heads up.
    fn ground_root(&self, ray: &Ray) -> f32 {
        let (n, h) = self.ground;
        let above = ray.origin.dot(n) - h;
        let towards = ray.dir.dot(n);
        if above <= 0.0 {
            0.0
        } else if towards < 0.0 {
            -above / towards
        } else {
            f32::INFINITY
        }
    }

    /// Where a shadow ray may end, as it ends at the exit of a finite
    /// scene's box ([`Marcher::shadow_end`]): a ray that does not head for the ground ends where it
    /// leaves the near box (at once when it never enters it), since nothing
    /// beyond can block it; one heading for the ground does not end early.
    pub fn shadow_end(&self, ray: &Ray) -> f32 {
        if ray.dir.dot(self.ground.0) < 0.0 {
            return f32::INFINITY;
        }
        ray_box(ray, &self.near).map_or(0.0, |(_, t1)| t1)
    }
}

/// The clearance test ([`Marcher::clear`]) runs where a walk's distance is
/// below this many footprints (it passes near a surface)...
pub const CLEAR_NEAR: f32 = 64.0;
/// ... and above this fraction of the distance before (it is not closing
/// in on the surface, which sphere tracing reaches in a few steps).
pub const CLEAR_FALL: f32 = 0.9;
/// After a failed test, a walk takes this many steps before the next.
pub const CLEAR_GAP: u32 = 8;
/// Relative margin for f32 rounding in the clearance test.
pub const CLEAR_MARGIN: f32 = 1e-4;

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
    /// Refine hits onto the surface ([`Marcher::refine`]).
    pub refine: bool,
    /// Where rays start in a grounded scene ([`Approach`]).
    pub approach: Option<Approach>,
    /// Whether the march tries the clearance test ([`Marcher::clear`]):
    /// the scene's program is bounded ([`interval::bounded`]).
    pub clearance: bool,
}

/// Entry and exit distances of `ray` through box `b`, if it crosses it
/// (the slab test, the three axes in the lanes of one register). The ray
/// starts at t = 0.
#[inline]
pub fn ray_box(ray: &Ray, b: &Aabb) -> Option<(f32, f32)> {
    use glam::Vec3A;
    let (o, d) = (Vec3A::from(ray.origin), Vec3A::from(ray.dir));
    let (min, max) = (Vec3A::from(b.min), Vec3A::from(b.max));
    let inv = d.recip();
    // An axis the ray runs parallel to (an infinite inverse) bounds nothing
    // when the origin is within its slab, and else leaves no crossing.
    let parallel = !inv.is_finite_mask();
    if (parallel & (o.cmplt(min) | o.cmpgt(max))).any() {
        return None;
    }
    // Origins are finite, so no inf − inf: NaN only on parallel axes, whose
    // lanes are replaced.
    let (ta, tb) = ((min - o) * inv, (max - o) * inv);
    let near = Vec3A::select(parallel, Vec3A::NEG_INFINITY, ta.min(tb));
    let far = Vec3A::select(parallel, Vec3A::INFINITY, ta.max(tb));
    let t0 = near.max_element().max(0.0);
    let t1 = far.min_element();
    (t0 <= t1).then_some((t0, t1))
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
            refine: true,
            approach: Approach::of(sdf),
            clearance: interval::bounded(sdf, &sdf.program),
        }
    }

    /// Traces `ray` until the distance falls below the footprint threshold.
    pub fn march(&self, ray: &Ray, fp: &Footprint, c: &mut Counters) -> Hit {
        let mut w = match self.start(ray, fp) {
            Ok(w) => w,
            Err(miss) => return miss,
        };
        loop {
            let step = self.sdf.march_distance(ray.at(w.t), ray.dir, c);
            if let Some(stop) = self.advance(ray, fp, &mut w, step, c) {
                return self.finish(ray, stop, c);
            }
        }
    }

    /// Traces every ray of `rays` as [`Marcher::march`] does, with the
    /// same hits bit for bit, [`FLIGHT`] at a time: each step evaluates the
    /// points of the rays in flight together ([`CompiledSdf::distances`],
    /// which runs those in one cell on lanes), a ray that hits refines its
    /// hit in its place, one evaluation a step with the others, and a ray
    /// that stops hands its place to the next one. Where the cells step
    /// over empty space ([`crate::field::cells::Cells::empty_steps`]), or
    /// with no cells, the rays are traced one by one.
    pub fn march_all(&self, rays: &[Ray], fp: &Footprint, hits: &mut [Hit], c: &mut Counters) {
        assert_eq!(rays.len(), hits.len(), "one hit a ray");
        let lanes = self.sdf.grid().is_some_and(|g| !g.empty_steps);
        if !lanes {
            for (hit, ray) in hits.iter_mut().zip(rays) {
                *hit = self.march(ray, fp, c);
            }
            return;
        }
        // The rays in flight, marching or refining their hits, kept packed:
        // a ray that stops leaves its place to those after it (a band's last
        // steps, one creeping ray, pass over no empty places). Compacted by
        // hand: `Vec::retain_mut` took 2.9 % more instructions (common scene).
        let mut flight: Vec<(usize, Flight)> = Vec::with_capacity(FLIGHT);
        let mut next = 0;
        let mut ps = [Vec3::ZERO; FLIGHT];
        let mut d = [0.0; FLIGHT];
        loop {
            while flight.len() < FLIGHT && next < rays.len() {
                match self.start(&rays[next], fp) {
                    Ok(w) => flight.push((next, Flight::March(w))),
                    Err(miss) => hits[next] = miss,
                }
                next += 1;
            }
            let m = flight.len();
            if m == 0 {
                return;
            }
            for (p, (r, f)) in ps.iter_mut().zip(&flight) {
                let t = match f {
                    Flight::March(w) => w.t,
                    Flight::Refine(refine) => refine.point().expect("a refinement in flight"),
                };
                *p = rays[*r].at(t);
            }
            self.sdf.distances(&ps[..m], &mut d[..m], c);
            let mut kept = 0;
            for (i, &d) in d[..m].iter().enumerate() {
                let (r, f) = &mut flight[i];
                let r = *r;
                let stop = match f {
                    Flight::March(w) => {
                        let step = Step {
                            d,
                            exit: 0.0,
                            nudge: 0.0,
                        };
                        self.advance(&rays[r], fp, w, step, c)
                    }
                    // In place: a refinement is too large to copy each step.
                    Flight::Refine(refine) => {
                        refine.take(d * self.step_scale);
                        refine.point().is_none().then(|| Stop::Done(refine.hit()))
                    }
                };
                let flying = match stop {
                    None => true,
                    Some(Stop::Done(hit)) => {
                        hits[r] = hit;
                        false
                    }
                    Some(Stop::Refine(refine)) => match refine.point() {
                        Some(_) => {
                            *f = Flight::Refine(refine);
                            true
                        }
                        None => {
                            hits[r] = refine.hit();
                            false
                        }
                    },
                };
                if flying {
                    if kept != i {
                        flight[kept] = flight[i];
                    }
                    kept += 1;
                }
            }
            flight.truncate(kept);
        }
    }

    /// Where `ray` starts: its entry into the scene's box (or its
    /// [`Approach`]), or its miss when it has none (or no steps).
    #[inline(always)]
    fn start(&self, ray: &Ray, fp: &Footprint) -> Result<Walk, Hit> {
        let span = ray_box(ray, &self.bounds.inflate(1e-3)).and_then(|(t_in, t_out)| match &self.approach {
            Some(a) => {
                let t = a.start(ray, fp, self.step_scale);
                t.is_finite().then_some((t_in.max(t), t_out))
            }
            None => Some((t_in, t_out)),
        });
        match span {
            Some((t_in, t_out)) if self.max_steps > 0 => {
                let t_end = t_out.min(self.max_distance);
                let (leave, ground) = match &self.approach {
                    Some(a) => a.leave(ray, fp, self.step_scale, t_end),
                    None => (f32::INFINITY, f32::INFINITY),
                };
                Ok(Walk {
                    t: t_in,
                    t_prev: t_in,
                    d_prev: 0.0,
                    omega: self.omega,
                    steps: 0,
                    t_end,
                    clear_at: 2,
                    leave,
                    ground,
                })
            }
            _ => Err(Hit::miss(0)),
        }
    }

    /// One step of the trace: `step` is the field's answer at the walk's
    /// point. Returns the hit or miss where the ray stops, or the
    /// refinement of its hit still to run.
    #[inline(always)]
    fn advance(&self, ray: &Ray, fp: &Footprint, w: &mut Walk, step: Step, c: &mut Counters) -> Option<Stop> {
        let miss = |steps| Some(Stop::Done(Hit::miss(steps)));
        let mut d = step.d * self.step_scale;
        w.steps += 1;
        let t = w.t;
        'step: {
            if step.exit > 0.0 || step.nudge > 0.0 {
                // A cell no surface enters: leave it, or step by its bound
                // when that goes further, unless the footprint test could
                // pass somewhere in it (the bound is below the footprint):
                // then the exact value decides, as without cells.
                let to = (t + step.exit + step.nudge).max(t + d);
                if d >= fp.at(to) {
                    if t > w.t_end {
                        return miss(w.steps);
                    }
                    // The point just before the boundary is outside the
                    // surface, its value not yet known (NaN).
                    (w.t_prev, w.d_prev) = ((to - 2.0 * step.nudge).max(t), f32::NAN);
                    w.t = to;
                    break 'step;
                }
                d = self.sdf.distance(ray.at(t), c) * self.step_scale;
            }
            // Over-relaxed step overshot: the unbounding spheres no longer
            // overlap. Go back to the last safe step and continue unrelaxed.
            if w.omega > 1.0 && w.steps > 1 && d.abs() + w.d_prev < t - w.t_prev {
                w.t = w.t_prev + w.d_prev;
                w.omega = 1.0;
                break 'step;
            }
            if d < fp.at(t) {
                if !self.refine {
                    // The surface is at least d further along the ray: take
                    // that last safe step for free.
                    return Some(Stop::Done(Hit {
                        t: t + d,
                        steps: w.steps,
                        hit: true,
                        refine: 0,
                    }));
                }
                // The previous sample, when there is one; after an empty
                // cell, its value is taken now (one more evaluation).
                let prev = if w.steps > 1 { (w.t_prev, w.d_prev) } else { (t, d) };
                let (prev, extra) = if prev.1.is_nan() && d < 0.0 {
                    ((prev.0, self.sdf.distance(ray.at(prev.0), c) * self.step_scale), 1)
                } else {
                    (prev, 0)
                };
                return Some(Stop::Refine(Refine::new((t, d), prev, w.steps, extra)));
            }
            if t > w.t_end {
                return miss(w.steps);
            }
            // Near a surface and not closing in (d_prev is the last sample's).
            if self.clearance && w.steps >= w.clear_at && d < CLEAR_NEAR * fp.at(t) && !(d < CLEAR_FALL * w.d_prev) {
                if self.clear(ray, fp, t, w.t_end) {
                    return miss(w.steps);
                }
                w.clear_at = w.steps + CLEAR_GAP;
            }
            (w.t_prev, w.d_prev) = (t, d);
            w.t = t + w.omega * d;
        }
        if w.t > w.leave {
            // Past the near box only the ground remains: straight to it
            // (its sample there decides the hit, as any other), unrelaxed.
            if w.ground > w.t_end {
                return miss(w.steps);
            }
            (w.t, w.omega, w.leave) = (w.t.max(w.ground), 1.0, f32::INFINITY);
        }
        if w.steps >= self.max_steps {
            return miss(w.steps);
        }
        None
    }

    /// The clearance test: whether the field's bounds over the rest of
    /// `ray`, from `t` to `t_end` ([`CompiledSdf::interval`]), stay above
    /// the footprint (largest at `t_end`), so that no sample there could
    /// pass the hit test: the ray is a miss, as sphere tracing would find
    /// it, however close it runs beside a face or through a hole (where
    /// sphere tracing creeps on in steps of that distance).
    fn clear(&self, ray: &Ray, fp: &Footprint, t: f32, t_end: f32) -> bool {
        self.clears(&Aabb::new(ray.at(t), ray.at(t)).grow(ray.at(t_end)), fp, t_end)
    }

    /// The clearance test for a block of rays at once, before their first
    /// step (a tile's primary rays; the GPU tests its workgroup's alike):
    /// whether the field's bounds over the box of every ray's walk, from its
    /// start to its end, stay above the footprint at the farthest end. Then
    /// each ray of the block is a miss, at no step. Not in a grounded
    /// scene: the box of its walks reaches the ground, which no bound clears.
    pub fn block_misses(&self, rays: &[Ray], fp: &Footprint) -> bool {
        if !self.clearance || self.approach.is_some() {
            return false;
        }
        let (mut b, mut t_end) = (Aabb::EMPTY, 0.0f32);
        for ray in rays {
            if let Ok(w) = self.start(ray, fp) {
                b = b.grow(ray.at(w.t)).grow(ray.at(w.t_end));
                t_end = t_end.max(w.t_end);
            }
        }
        !b.is_empty() && self.clears(&b, fp, t_end)
    }

    /// Whether the field's bound over `b` stays above the footprint at
    /// `t_end`, the farthest that any sample in it can be.
    fn clears(&self, b: &Aabb, fp: &Footprint, t_end: f32) -> bool {
        let lo = self.sdf.interval(&self.sdf.program.code, b).lo * self.step_scale;
        lo - CLEAR_MARGIN * (lo.abs() + t_end.abs()) > fp.at(t_end)
    }

    /// The hit where `stop` leaves `ray`, its refinement run here.
    fn finish(&self, ray: &Ray, stop: Stop, c: &mut Counters) -> Hit {
        match stop {
            Stop::Done(hit) => hit,
            Stop::Refine(r) => self.drive(ray, r, c).hit(),
        }
    }

    /// Moves a hit onto the surface along the ray: `hit` is the sample (t, d)
    /// that passed the footprint test, `prev` the sample before it (or `hit`
    /// again when the march hit at its first step), used only when `hit` is
    /// inside (then the two bracket the surface). Returns the refined t,
    /// an evaluated point outside the surface (or on it) within
    /// [`REFINE_TOLERANCE`] of the root when the evaluations allow, and the
    /// evaluations taken. A ray whose distance stops falling (by less than
    /// [`REFINE_FALL`]), or departs from the secant's line by more than half
    /// the last distance, before it lands inside passes the surface without
    /// crossing it (a silhouette pixel, which the footprint test counts as
    /// covered): it keeps the march's point rather than go on to a farther
    /// surface.
    pub fn refine(&self, ray: &Ray, hit: (f32, f32), prev: (f32, f32), c: &mut Counters) -> (f32, u32) {
        self.drive(ray, Refine::new(hit, prev, 0, 0), c).result()
    }

    /// Where a shadow ray `ray` towards a light `dist` away ends: at the
    /// light, the march's distance limit, the scene's box, or in a grounded
    /// scene where it leaves the near box ([`Approach::shadow_end`]); 0 when
    /// it misses the scene's box.
    pub fn shadow_end(&self, ray: &Ray, dist: f32) -> f32 {
        let Some((_, t1)) = ray_box(ray, &self.bounds) else {
            return 0.0;
        };
        let t = t1.min(dist).min(self.max_distance);
        self.approach.map_or(t, |a| t.min(a.shadow_end(ray)))
    }

    /// Runs the refinement `r` of a hit of `ray` to its end, one point at a
    /// time.
    fn drive(&self, ray: &Ray, mut r: Refine, c: &mut Counters) -> Refine {
        while let Some(t) = r.point() {
            r.take(self.sdf.distance(ray.at(t), c) * self.step_scale);
        }
        r
    }
}
