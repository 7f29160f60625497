//! How a union node combines its children. Accelerators feed children to a
//! [`Gather`] in any order and use [`Gather::cutoff`] to skip the ones that
//! cannot change the result; the result is the same whatever the order.
//!
//! An accelerator may also skip children that could change the result, if it
//! reports a lower bound on their values with [`Gather::offer_bound`]: the
//! result is then a safe lower bound (a step a sphere tracer may take) rather
//! than the exact value. A bound at or above [`Gather::cutoff`] changes
//! nothing, so exact pruning is the special case of a bound that is too far.

use crate::material::{Material, Surface};
pub use crate::sdf::ops::BLEND_CAPACITY;
use crate::sdf::ops::{smin, Blend};
use glam::Vec3;

/// What an evaluation carries besides the distance. `()` for the marching
/// loop (distance only, no cost), [`Surface`] (the material and the smooth
/// meshes' shading normal) at the hit point.
pub trait Sample: Copy {
    /// The sample of a primitive with material `id` of the table `materials`.
    fn leaf(materials: &[Material], id: u32) -> Self;
    /// Blend: `t = 0` keeps `self`, `t = 1` gives `o`.
    fn mix(self, o: Self, t: f32) -> Self;
    /// Whether the sample carries a shading normal: then a smooth mesh
    /// leaf computes its normal ([`Sample::with_normal`]).
    const NORMAL: bool = false;
    /// The sample of a smooth mesh leaf whose unit shading normal is `n`.
    #[inline(always)]
    fn with_normal(self, _n: Vec3) -> Self {
        self
    }
    /// The shading normal mapped by `f` into the frame above a point map,
    /// or dropped where `f` gives none ([`Surface::map_normal`]).
    #[inline(always)]
    fn map_normal(self, _f: impl FnOnce(Vec3) -> Option<Vec3>) -> Self {
        self
    }
}

impl Sample for () {
    #[inline(always)]
    fn leaf(_: &[Material], _: u32) -> Self {}
    #[inline(always)]
    fn mix(self, _: Self, _: f32) -> Self {}
}

impl Sample for Surface {
    #[inline]
    fn leaf(materials: &[Material], id: u32) -> Self {
        Surface::of(materials[id as usize])
    }
    #[inline]
    fn mix(self, o: Self, t: f32) -> Self {
        if t <= 0.0 {
            self
        } else if t >= 1.0 {
            o
        } else {
            Surface::mix(&self, &o, t)
        }
    }
    const NORMAL: bool = true;
    #[inline]
    fn with_normal(self, n: Vec3) -> Self {
        Surface::with_normal(self, n)
    }
    #[inline]
    fn map_normal(self, f: impl FnOnce(Vec3) -> Option<Vec3>) -> Self {
        Surface::map_normal(self, f)
    }
}

/// Work counters, summed over queries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Primitive distance evaluations.
    pub evals: u64,
    /// Accelerator nodes (BVH nodes, KD cells) visited.
    pub visits: u64,
}

impl std::ops::AddAssign for Counters {
    fn add_assign(&mut self, o: Counters) {
        self.evals += o.evals;
        self.visits += o.visits;
    }
}

/// Collects children's (distance, index, sample) and combines them.
pub trait Gather<S: Sample> {
    /// Takes child `i`'s value.
    fn offer(&mut self, d: f32, i: u32, s: S);
    /// A child whose distance is at least this cannot change the result.
    fn cutoff(&self) -> f32;
    /// Every child not offered has a value of at least `d`. When `d` is
    /// below the final cutoff, [`Gather::finish`] returns a lower bound of
    /// the exact result (and the sample of what was offered).
    fn offer_bound(&mut self, d: f32);
    /// The combined distance and sample.
    fn finish(self) -> (f32, S);
}

/// Hard union: the nearest child, ties broken by the lower index.
pub struct Nearest<S> {
    d: f32,
    i: u32,
    s: S,
    bound: f32,
}

impl<S: Sample> Nearest<S> {
    /// Empty, with `s` as the sample returned if nothing is offered.
    pub fn new(s: S) -> Self {
        Nearest {
            d: f32::INFINITY,
            i: u32::MAX,
            s,
            bound: f32::INFINITY,
        }
    }
}

impl<S: Sample> Gather<S> for Nearest<S> {
    #[inline]
    fn offer(&mut self, d: f32, i: u32, s: S) {
        if d < self.d || (d == self.d && i < self.i) {
            self.d = d;
            self.i = i;
            self.s = s;
        }
    }
    #[inline]
    fn cutoff(&self) -> f32 {
        self.d
    }
    #[inline]
    fn offer_bound(&mut self, d: f32) {
        self.bound = self.bound.min(d);
    }
    #[inline]
    fn finish(self) -> (f32, S) {
        (self.d.min(self.bound), self.s)
    }
}

/// Smooth union of many children: the children within the blend's support
/// of the nearest, sorted by (distance, index), folded with [`smin`].
/// Children farther than `support · k` from the nearest contribute nothing.
pub struct Blender<S> {
    k: f32,
    blend: Blend,
    reach: f32,
    min: f32,
    bound: f32,
    n: usize,
    buf: [(f32, u32, S); BLEND_CAPACITY],
}

impl<S: Sample> Blender<S> {
    /// Empty blender of radius `k`; `s` fills unused slots.
    pub fn new(k: f32, blend: Blend, s: S) -> Self {
        Blender {
            k,
            blend,
            reach: blend.support() * k,
            min: f32::INFINITY,
            bound: f32::INFINITY,
            n: 0,
            buf: [(f32::INFINITY, u32::MAX, s); BLEND_CAPACITY],
        }
    }

    /// How far beyond the nearest child a child still blends.
    pub fn reach(&self) -> f32 {
        self.reach
    }
}

/// What a [`Blender`] gives for exactly two children, `a` offered first
/// (index 0) and `b` (index 1), bit for bit, without its buffer: the
/// evaluator's binary smooth union. `empty` is the sample of no child
/// (both infinitely far).
#[inline]
pub fn blend_pair<S: Sample>(a: (f32, S), b: (f32, S), k: f32, blend: Blend, empty: S) -> (f32, S) {
    let (lo, hi) = if b.0 < a.0 { (b, a) } else { (a, b) };
    if lo.0 == f32::INFINITY {
        return (f32::INFINITY, empty);
    }
    if hi.0 < lo.0 + blend.support() * k {
        let (d, m) = smin(lo.0, hi.0, k, blend);
        (d, lo.1.mix(hi.1, m))
    } else {
        lo
    }
}

#[inline]
fn before(a: (f32, u32), b: (f32, u32)) -> bool {
    a.0 < b.0 || (a.0 == b.0 && a.1 < b.1)
}

impl<S: Sample> Gather<S> for Blender<S> {
    #[inline]
    fn offer(&mut self, d: f32, i: u32, s: S) {
        if d >= self.min + self.reach {
            return;
        }
        self.min = self.min.min(d);
        // Insertion into the sorted buffer; when full, the farthest is dropped.
        let mut j = self.n;
        if j == BLEND_CAPACITY {
            if !before((d, i), (self.buf[j - 1].0, self.buf[j - 1].1)) {
                return;
            }
            j -= 1;
        } else {
            self.n += 1;
        }
        while j > 0 && before((d, i), (self.buf[j - 1].0, self.buf[j - 1].1)) {
            self.buf[j] = self.buf[j - 1];
            j -= 1;
        }
        self.buf[j] = (d, i, s);
    }
    #[inline]
    fn cutoff(&self) -> f32 {
        self.min + self.reach
    }
    #[inline]
    fn offer_bound(&mut self, d: f32) {
        self.bound = self.bound.min(d);
    }
    fn finish(self) -> (f32, S) {
        // The fold lowers the nearest value by less than the reach, so with
        // unoffered children of value >= bound the result is above
        // min(self.min, bound) - reach.
        let floor = if self.bound < self.min + self.reach {
            self.min.min(self.bound) - self.reach
        } else {
            f32::INFINITY
        };
        if self.n == 0 {
            return (floor, self.buf[0].2);
        }
        let (mut d, _, mut s) = self.buf[0];
        for &(di, _, si) in &self.buf[1..self.n] {
            if di >= self.min + self.reach {
                break;
            }
            let (nd, m) = smin(d, di, self.k, self.blend);
            d = nd;
            s = s.mix(si, m);
        }
        (d.min(floor), s)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::Vec3;
    use proptest::prelude::*;

    /// A sample of its own colour, one with a smooth mesh's normal.
    fn surface(r: f32) -> Surface {
        let s = Surface::of(Material {
            color: Vec3::new(r, 0.5, 1.0 - r),
            roughness: r,
            metallic: 0.0,
            emission: Vec3::ZERO,
        });
        if r > 0.5 {
            s.with_normal(Vec3::Y)
        } else {
            s
        }
    }

    /// A value that is sometimes infinite, sometimes tied with the other.
    fn value() -> impl Strategy<Value = f32> {
        prop_oneof![-2.0f32..2.0, Just(f32::INFINITY), Just(0.25f32)]
    }

    proptest! {
        #[test]
        fn blend_pair_is_the_blender_of_two(a in value(), b in value(), k in 0.0f32..0.5, cubic: bool) {
            let blend = if cubic { Blend::Cubic } else { Blend::Quadratic };
            let (ma, mb, empty) = (surface(0.1), surface(0.9), surface(0.5));
            let mut g = Blender::new(k, blend, empty);
            g.offer(a, 0, ma);
            g.offer(b, 1, mb);
            let want = g.finish();
            let got = blend_pair((a, ma), (b, mb), k, blend, empty);
            prop_assert_eq!(got.0.to_bits(), want.0.to_bits());
            prop_assert_eq!(got.1, want.1);
        }
    }
}
