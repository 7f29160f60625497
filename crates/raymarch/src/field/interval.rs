//! Bounds of a program's value over a box, by interval arithmetic (Moore
//! 1966; Duff, "Interval arithmetic and recursive subdivision for implicit
//! functions and constructive solid geometry", 1992; Keeter, MPR 2020). The
//! tracer's clearance test ([`crate::render::march`]) bounds a small scene's
//! program over the rest of a ray: where the bound stays above the
//! footprint, the ray is a miss at once, however close it runs beside a
//! face or through a hole, where sphere tracing, which knows only the
//! distance at one point, creeps on in steps of that distance.
//!
//! Each instruction maps intervals to an interval that holds every value it
//! can take over the box. The booleans and the smooth blends are monotone in
//! each operand, so their bounds are their values at the operands' bounds;
//! the primitives that scenes build from (plane, sphere, box, round box,
//! cylinders) have their formula's natural interval extension. The GPU runs
//! the same (`clear_lo` in the WGSL). Programs with other primitives or
//! instructions (n-ary blends, elongations, mirrors, repetitions, twists,
//! bends, meshes) get no bound.
//! f32 rounding is not directed; the caller keeps a margin.

use super::CompiledSdf;
use crate::accel::blend_pair;
use crate::compile::program::{kind, Instr, Program};
use crate::compile::{flag, Node};
use crate::geom::Aabb;
use crate::op;
use crate::sdf::ops::{self, Blend};
use crate::sdf::transform::rotate;
use glam::{Vec2, Vec3};

/// Every value a function takes over a box lies in `lo..=hi`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Interval {
    /// Lower bound.
    pub lo: f32,
    /// Upper bound.
    pub hi: f32,
}

impl Interval {
    fn new(lo: f32, hi: f32) -> Interval {
        Interval { lo, hi }
    }
    /// The interval of a function monotone non-decreasing in both operands.
    #[inline]
    fn monotone(a: Interval, b: Interval, f: impl Fn(f32, f32) -> f32) -> Interval {
        Interval::new(f(a.lo, b.lo), f(a.hi, b.hi))
    }
    fn neg(self) -> Interval {
        Interval::new(-self.hi, -self.lo)
    }
    fn abs(self) -> Interval {
        if self.lo >= 0.0 {
            self
        } else if self.hi <= 0.0 {
            self.neg()
        } else {
            Interval::new(0.0, self.hi.max(-self.lo))
        }
    }
    fn shift(self, d: f32) -> Interval {
        Interval::new(self.lo + d, self.hi + d)
    }
}

/// A box as its centre and half extents.
#[derive(Clone, Copy, Debug)]
struct Cube {
    c: Vec3,
    e: Vec3,
}

impl Cube {
    /// |p| per axis: its least and greatest values over the box.
    fn abs(&self) -> (Vec3, Vec3) {
        let a = self.c.abs();
        ((a - self.e).max(Vec3::ZERO), a + self.e)
    }
}

/// `length(max(q, 0)) + min(max_element(q), 0)` for q between `lo` and
/// `hi` (per axis): the box's formula after its `q`, monotone in each q.
fn box_q(lo: Vec3, hi: Vec3) -> Interval {
    let f = |q: Vec3| q.max(Vec3::ZERO).length() + q.max_element().min(0.0);
    Interval::new(f(lo), f(hi))
}

/// The same in two dimensions (the capped cylinder's `d`).
fn box_q2(lo: Vec2, hi: Vec2) -> Interval {
    let f = |q: Vec2| q.max(Vec2::ZERO).length() + q.max_element().min(0.0);
    Interval::new(f(lo), f(hi))
}

/// The value of primitive `n` over the box `b` of its frame.
fn primitive(n: &Node, b: &Cube) -> Interval {
    let k = &n.params;
    let (alo, ahi) = b.abs();
    match n.op {
        op::PLANE => {
            let nrm = Vec3::new(k[0], k[1], k[2]);
            let (v, w) = (nrm.dot(b.c) - k[3], nrm.abs().dot(b.e));
            Interval::new(v - w, v + w)
        }
        // |p| - r: the box's nearest and farthest points from the centre.
        op::SPHERE => Interval::new(alo.length() - k[0], ahi.length() - k[0]),
        op::BOX => {
            let h = Vec3::new(k[0], k[1], k[2]);
            box_q(alo - h, ahi - h)
        }
        op::ROUND_BOX => {
            let q = Vec3::new(k[0], k[1], k[2]) - Vec3::splat(k[3]);
            box_q(alo - q, ahi - q).shift(-k[3])
        }
        op::INFINITE_CYLINDER => Interval::new(
            Vec2::new(alo.x, alo.z).length() - k[0],
            Vec2::new(ahi.x, ahi.z).length() - k[0],
        ),
        _ => {
            // op::CYLINDER
            let (rlo, rhi) = (Vec2::new(alo.x, alo.z).length(), Vec2::new(ahi.x, ahi.z).length());
            box_q2(Vec2::new(rlo - k[0], alo.y - k[1]), Vec2::new(rhi - k[0], ahi.y - k[1]))
        }
    }
}

/// The box a transform `node` gives its child.
fn map_box(n: &Node, b: &Cube) -> Cube {
    let k = &n.params;
    if n.flags & flag::TRANSLATE != 0 {
        return Cube {
            c: b.c - Vec3::new(k[4], k[5], k[6]),
            e: b.e,
        };
    }
    // local = R⁻¹(p − t) / s: the centre maps, the extents through |R⁻¹|.
    let inv = [k[0], k[1], k[2], k[3]];
    let (t, s) = (Vec3::new(k[4], k[5], k[6]), Vec3::new(k[7], k[8], k[9]));
    let e =
        rotate(inv, Vec3::X).abs() * b.e.x + rotate(inv, Vec3::Y).abs() * b.e.y + rotate(inv, Vec3::Z).abs() * b.e.z;
    Cube {
        c: rotate(inv, b.c - t) / s,
        e: e / s.abs(),
    }
}

/// `d` raised to the box distance of `bounds` ([`super::eval`]'s raise,
/// `max(d, bd)` where bd > 0). Per axis the box distance's gap,
/// max(min − p, p − max, 0), is convex: least at the box's middle clamped
/// into `b` (the middle is also where an empty box, min > max, is nearest),
/// greatest at an end.
fn raise_by(bounds: Aabb, b: &Cube, d: Interval) -> Interval {
    let (lo, hi) = (b.c - b.e, b.c + b.e);
    let gap = |p: Vec3| (bounds.min - p).max(p - bounds.max).max(Vec3::ZERO);
    let near = gap(bounds.center().clamp(lo, hi)).length();
    let far = gap(lo).max(gap(hi)).length();
    Interval::new(
        if near > 0.0 { d.lo.max(near) } else { d.lo },
        if far > 0.0 { d.hi.max(far) } else { d.hi },
    )
}

/// The primitives with a bound here (and in the GPU's `iv_primitive`).
pub const BOUNDED_PRIMITIVES: [u32; 6] = [
    op::PLANE,
    op::SPHERE,
    op::BOX,
    op::ROUND_BOX,
    op::INFINITE_CYLINDER,
    op::CYLINDER,
];

/// Most values and points a bounded program holds at once: its stacks stay
/// in registers (the GPU's `clear_lo` has the same, and every scene's
/// kernel carries them). A small scene's left folds need two values and one
/// point.
pub const MAX_VALUES: u32 = 4;
/// See [`MAX_VALUES`].
pub const MAX_POINTS: u32 = 2;
/// Programs of at most this many primitives are bounded for the clearance
/// test: each test runs the whole program once.
pub const MAX_LEAVES: usize = 16;

/// Whether [`CompiledSdf::interval`] bounds `prog`: at most
/// [`MAX_LEAVES`] primitives, its stacks within [`MAX_VALUES`] and
/// [`MAX_POINTS`], and only instructions with a bound here and on the GPU.
pub fn bounded(sdf: &CompiledSdf, prog: &Program) -> bool {
    if prog.depths.values > MAX_VALUES || prog.depths.points > MAX_POINTS {
        return false;
    }
    // Stops at the first primitive past the limit: a large scene is not
    // read through (the march asks once a frame).
    let mut leaves = 0;
    for ins in &prog.code {
        let n = &sdf.nodes[ins.node as usize];
        let ok = match ins.kind() {
            kind::LEAF | kind::TRANSLATED => {
                let leaf = if ins.kind() == kind::LEAF {
                    n
                } else {
                    &sdf.nodes[ins.node as usize + 1]
                };
                leaves += 1;
                leaves <= MAX_LEAVES && BOUNDED_PRIMITIVES.contains(&leaf.op)
            }
            kind::PUSH | kind::POP => n.op == op::TRANSFORM,
            kind::POST
            | kind::RAISE
            | kind::MIN
            | kind::SMOOTH2
            | kind::SMOOTH2_RAISED
            | kind::COMBINE
            | kind::GROUP
            | kind::EMPTY => true,
            _ => false,
        };
        if !ok {
            return false;
        }
    }
    true
}

impl CompiledSdf {
    /// Bounds of the value of `prog` over the box `b`, which must be
    /// [`bounded`].
    pub fn interval(&self, prog: &[Instr], b: &Aabb) -> Interval {
        let mut vals = [Interval::new(0.0, 0.0); MAX_VALUES as usize];
        let mut boxes = [Cube {
            c: Vec3::ZERO,
            e: Vec3::ZERO,
        }; MAX_POINTS as usize];
        let (mut v, mut q) = (0, 0);
        let mut b = Cube {
            c: b.center(),
            e: 0.5 * b.extent(),
        };
        for ins in prog {
            let n = &self.nodes[ins.node as usize];
            let k = &n.params;
            match ins.kind() {
                kind::LEAF => {
                    vals[v] = primitive(n, &b);
                    v += 1;
                }
                kind::TRANSLATED => {
                    vals[v] = primitive(&self.nodes[ins.node as usize + 1], &map_box(n, &b));
                    v += 1;
                }
                kind::PUSH => {
                    boxes[q] = b;
                    q += 1;
                    b = map_box(n, &b);
                }
                kind::POP => {
                    q -= 1;
                    b = boxes[q];
                    let top = &mut vals[v - 1];
                    *top = Interval::new(top.lo * k[10], top.hi * k[10]);
                }
                kind::POST => {
                    let child = &self.nodes[self.links[n.first as usize] as usize];
                    let top = &mut vals[v - 1];
                    let d = if child.flags & flag::EXACT == 0 {
                        raise_by(child.bounds(), &b, *top)
                    } else {
                        *top
                    };
                    *top = if n.op == op::ROUND { d } else { d.abs() }.shift(-k[0]);
                }
                kind::RAISE => vals[v - 1] = raise_by(n.bounds(), &b, vals[v - 1]),
                kind::MIN | kind::SMOOTH2 | kind::SMOOTH2_RAISED | kind::COMBINE => {
                    v -= 1;
                    let (a, e) = (vals[v - 1], vals[v]);
                    let (kk, blend) = (k[0], Blend::from_code(k[1]));
                    let pair = |a: f32, b: f32| blend_pair((a, ()), (b, ()), kk, blend, ()).0;
                    let smax = |a: f32, b: f32| ops::smax(a, b, kk, blend).0;
                    vals[v - 1] = match (ins.kind(), n.op) {
                        (kind::MIN, _) => Interval::monotone(a, e, f32::min),
                        (kind::SMOOTH2, _) => Interval::monotone(a, e, pair),
                        (kind::SMOOTH2_RAISED, _) => raise_by(n.bounds(), &b, Interval::monotone(a, e, pair)),
                        (_, op::INTERSECT) => Interval::monotone(a, e, f32::max),
                        (_, op::SUBTRACT) => Interval::monotone(a, e.neg(), f32::max),
                        (_, op::SMOOTH_INTERSECT) => Interval::monotone(a, e, smax),
                        (_, op::SMOOTH_SUBTRACT) => Interval::monotone(a, e.neg(), smax),
                        _ => {
                            // xor: max(min(a, b), −max(a, b)).
                            let near = Interval::monotone(a, e, f32::min);
                            let far = Interval::monotone(a, e, f32::max);
                            Interval::monotone(near, far.neg(), f32::max)
                        }
                    };
                }
                kind::EMPTY => {
                    vals[v] = Interval::new(f32::INFINITY, f32::INFINITY);
                    v += 1;
                }
                // kind::GROUP: the children follow in line.
                _ => {}
            }
        }
        if v == 0 {
            return Interval::new(f32::INFINITY, f32::INFINITY);
        }
        vals[0]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sdf::Sdf;

    #[test]
    fn interval_arithmetic_basics() {
        let i = Interval::new(-2.0, 1.0);
        assert_eq!(i.abs(), Interval::new(0.0, 2.0));
        assert_eq!(i.neg(), Interval::new(-1.0, 2.0));
        assert_eq!(Interval::new(1.0, 3.0).abs(), Interval::new(1.0, 3.0));
        assert_eq!(Interval::new(-3.0, -1.0).abs(), Interval::new(1.0, 3.0));
    }

    /// A thin box beside a unit box's face (a ray running along it) gets
    /// the exact gap as its lower bound, where a point bound from the box's
    /// centre would fall below zero.
    #[test]
    fn a_box_beside_a_face_is_bounded_by_its_gap() {
        let sdf = CompiledSdf::new(&Sdf::cuboid(Vec3::ONE)).unwrap();
        let seg = Aabb::new(Vec3::new(1.01, 0.2, -3.0), Vec3::new(1.01, 0.2, 3.0));
        assert!(bounded(&sdf, &sdf.program));
        let i = sdf.interval(&sdf.program.code, &seg);
        assert!((i.lo - 0.01).abs() < 1e-6, "{i:?}");
        let far = Vec3::new(0.01, 0.0, 2.0).length();
        assert!((i.hi - far).abs() < 1e-5, "{i:?}");
    }
}
