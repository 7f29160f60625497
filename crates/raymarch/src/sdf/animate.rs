//! Animated transforms: keyframes, a periodic spin and a periodic bob.
//!
//! An [`Animation`] gives a node's [`Transform`] at any time t:
//!
//! - translation = keyframed translation (or the static one) + bob(t),
//! - rotation = spin(t) · keyframed rotation (or the static one),
//! - scale = keyframed scale (or the static one).
//!
//! Keyframes interpolate translation and scale linearly and rotation by
//! slerp; before the first and after the last keyframe they hold (clamp),
//! or the range repeats when `looped`. The spin turns about the node's own
//! origin; the bob moves it along an axis by `amplitude · sin(2π(t/period + phase))`.
//!
//! A scene is compiled once: the node's box is swept over the whole motion
//! ([`Animation::sweep`]), so accelerators built on it stay valid at every
//! time, and [`crate::field::CompiledSdf::set_time`] only rewrites the
//! parameters of the animated transform nodes.

use super::transform::Transform;
use crate::geom::Aabb;
use glam::{Quat, Vec3};
use std::f32::consts::TAU;

/// One keyframe: a time and the channels it sets (`None`: the channel is not keyframed).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Keyframe {
    /// Time in seconds; strictly increasing along the list.
    pub time: f32,
    /// Translation at this time.
    pub translation: Option<Vec3>,
    /// Rotation (unit quaternion) at this time.
    pub rotation: Option<Quat>,
    /// Scale at this time (every component > 0).
    pub scale: Option<Vec3>,
}

/// A rotation about `axis` (unit) once every `period` seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spin {
    /// Unit axis, through the node's origin; counter-clockwise looking down it.
    pub axis: Vec3,
    /// Seconds per turn, > 0.
    pub period: f32,
    /// Fraction of a turn at t = 0.
    pub phase: f32,
}

/// A back-and-forth motion along `axis`: `amplitude · sin(2π(t/period + phase))`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bob {
    /// Unit direction.
    pub axis: Vec3,
    /// Largest offset, >= 0.
    pub amplitude: f32,
    /// Seconds per cycle, > 0.
    pub period: f32,
    /// Fraction of a cycle at t = 0.
    pub phase: f32,
}

/// A node's animated transform.
#[derive(Clone, Debug, PartialEq)]
pub struct Animation {
    /// The channels keyframes do not set.
    pub base: Transform,
    /// Keyframes (possibly empty), by increasing time.
    pub keys: Vec<Keyframe>,
    /// Repeat the keyframe range instead of holding its ends.
    pub looped: bool,
    /// Periodic rotation.
    pub spin: Option<Spin>,
    /// Periodic translation.
    pub bob: Option<Bob>,
}

impl Animation {
    /// An animation with only a base transform (no motion).
    pub fn still(base: Transform) -> Animation {
        Animation {
            base,
            keys: Vec::new(),
            looped: false,
            spin: None,
            bob: None,
        }
    }

    /// The keyframe time that `t` maps to: clamped, or wrapped when looped.
    fn key_time(&self, t: f32) -> f32 {
        let (Some(first), Some(last)) = (self.keys.first(), self.keys.last()) else {
            return t;
        };
        let (a, b) = (first.time, last.time);
        if self.looped && b > a {
            a + (t - a).rem_euclid(b - a)
        } else {
            t.clamp(a, b.max(a))
        }
    }

    /// The transform a keyframe sets (the base for the channels it leaves out).
    pub fn pose(&self, k: &Keyframe) -> Transform {
        Transform {
            translation: k.translation.unwrap_or(self.base.translation),
            rotation: k.rotation.unwrap_or(self.base.rotation),
            scale: k.scale.unwrap_or(self.base.scale),
        }
    }

    /// The keyframed transform at `t` (spin and bob excluded).
    pub fn keyed(&self, t: f32) -> Transform {
        let mut out = self.base;
        if self.keys.is_empty() {
            return out;
        }
        let t = if t.is_finite() {
            self.key_time(t)
        } else {
            self.keys[0].time
        };
        // The segment [i, i + 1] holding t (or the last key alone).
        let i = self.keys.partition_point(|k| k.time <= t).saturating_sub(1);
        let k0 = &self.keys[i];
        let (k1, a) = match self.keys.get(i + 1) {
            Some(k1) if k1.time > k0.time => (k1, ((t - k0.time) / (k1.time - k0.time)).clamp(0.0, 1.0)),
            _ => (k0, 0.0),
        };
        if let (Some(p0), Some(p1)) = (k0.translation, k1.translation) {
            out.translation = p0.lerp(p1, a);
        }
        if let (Some(q0), Some(q1)) = (k0.rotation, k1.rotation) {
            out.rotation = q0.slerp(q1, a).normalize();
        }
        if let (Some(s0), Some(s1)) = (k0.scale, k1.scale) {
            out.scale = s0.lerp(s1, a);
        }
        out
    }

    /// The whole transform at `t`: keyframes, then the spin and the bob.
    pub fn at(&self, t: f32) -> Transform {
        let t = if t.is_finite() { t } else { 0.0 };
        let mut out = self.keyed(t);
        if let Some(s) = self.spin {
            let turns = (t / s.period + s.phase).rem_euclid(1.0);
            out.rotation = (Quat::from_axis_angle(s.axis, turns * TAU) * out.rotation).normalize();
        }
        if let Some(b) = self.bob {
            out.translation += b.axis * (b.amplitude * ((t / b.period + b.phase) * TAU).sin());
        }
        out
    }

    /// True when the rotation changes over time.
    fn rotates(&self) -> bool {
        self.spin.is_some() || self.keys.windows(2).any(|w| w[0].rotation != w[1].rotation)
    }

    /// True when the scale is uniform at every time (linear blends of
    /// uniform scales are uniform), so distances stay exact.
    pub fn is_uniform(&self) -> bool {
        self.keys.iter().all(|k| {
            Transform {
                scale: k.scale.unwrap_or(self.base.scale),
                ..self.base
            }
            .is_uniform()
        }) && self.base.is_uniform()
    }

    /// A world box holding the local box `b` at every time.
    ///
    /// Between two keyframes without a change of rotation the transformed
    /// points move on segments, so the union of the two keyframes' boxes
    /// holds them. Where the rotation changes (or spins), every rotation is
    /// covered: a ball around the translation path as large as the box's
    /// farthest corner at the larger scale. The bob adds its segment.
    pub fn sweep(&self, b: Aabb) -> Aabb {
        if b.is_empty() {
            return b;
        }
        let keyed: Vec<Transform> = if self.keys.is_empty() {
            vec![self.base]
        } else {
            self.keys.iter().map(|k| self.pose(k)).collect()
        };
        let rotates = self.rotates();
        if rotates && !b.is_finite() {
            return Aabb::INFINITE;
        }
        let reach = |s: Vec3| {
            b.corners()
                .iter()
                .map(|c| (s * c.abs()).length())
                .fold(0.0f32, f32::max)
        };
        let at_key = |k: &Transform| {
            if rotates {
                let r = reach(k.scale);
                Aabb::new(k.translation - Vec3::splat(r), k.translation + Vec3::splat(r))
            } else {
                k.bounds(b)
            }
        };
        let mut out = Aabb::EMPTY;
        for w in keyed.windows(2) {
            if rotates {
                // Any point of the segment, at any scale between the two.
                let r = reach(w[0].scale.max(w[1].scale));
                let lo = w[0].translation.min(w[1].translation) - Vec3::splat(r);
                let hi = w[0].translation.max(w[1].translation) + Vec3::splat(r);
                out = out.union(Aabb::new(lo, hi));
            } else {
                out = out.union(at_key(&w[0])).union(at_key(&w[1]));
            }
        }
        if keyed.len() == 1 {
            out = at_key(&keyed[0]);
        }
        if let Some(bob) = self.bob {
            let e = (bob.axis * bob.amplitude).abs();
            out = Aabb::new(out.min - e, out.max + e);
        }
        out
    }
}
