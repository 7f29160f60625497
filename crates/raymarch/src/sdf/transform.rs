//! Rigid transforms with scale: world = T·R·S·local, as in glTF.

use crate::geom::Aabb;
use glam::{Quat, Vec3};

/// A node's placement: scale, then rotate, then translate.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Transform {
    /// Translation, applied last.
    pub translation: Vec3,
    /// Rotation (unit quaternion), applied after the scale.
    pub rotation: Quat,
    /// Scale per axis, applied first. All components are positive.
    pub scale: Vec3,
}

impl Default for Transform {
    fn default() -> Self {
        Transform {
            translation: Vec3::ZERO,
            rotation: Quat::IDENTITY,
            scale: Vec3::ONE,
        }
    }
}

impl Transform {
    /// A pure translation.
    pub fn translate(t: Vec3) -> Transform {
        Transform {
            translation: t,
            ..Default::default()
        }
    }

    /// A pure rotation.
    pub fn rotate(q: Quat) -> Transform {
        Transform {
            rotation: q.normalize(),
            ..Default::default()
        }
    }

    /// A pure (possibly non-uniform) scale.
    pub fn scale(s: Vec3) -> Transform {
        Transform {
            scale: s,
            ..Default::default()
        }
    }

    /// True when the scale is the same on every axis, so distances stay exact.
    pub fn is_uniform(&self) -> bool {
        let s = self.scale;
        (s.x - s.y).abs() <= 1e-6 * s.x.abs() && (s.x - s.z).abs() <= 1e-6 * s.x.abs()
    }

    /// This transform followed by `outer` (outer · self).
    pub fn then(&self, outer: &Transform) -> Option<Transform> {
        // Composition stays in T·R·S form only if the inner scale is uniform
        // or the outer rotation is the identity.
        if !(self.is_uniform() || outer.rotation.abs_diff_eq(Quat::IDENTITY, 1e-7)) {
            return None;
        }
        if !outer.is_uniform() && !self.rotation.abs_diff_eq(Quat::IDENTITY, 1e-7) {
            return None;
        }
        Some(Transform {
            translation: outer.to_world(self.translation),
            rotation: (outer.rotation * self.rotation).normalize(),
            scale: outer.scale * self.scale,
        })
    }

    /// Maps a world point into the local frame: S⁻¹·R⁻¹·(p − T).
    /// [`rotate`] with the inverse rotation gives the same bits.
    #[inline]
    pub fn to_local(&self, p: Vec3) -> Vec3 {
        (self.rotation.inverse() * (p - self.translation)) / self.scale
    }

    /// Maps a local point to the world: T + R·(S·p).
    #[inline]
    pub fn to_world(&self, p: Vec3) -> Vec3 {
        self.translation + self.rotation * (self.scale * p)
    }

    /// Factor that turns a local distance into a world distance bound:
    /// exact for a uniform scale, conservative (the smallest factor) otherwise.
    #[inline]
    pub fn distance_factor(&self) -> f32 {
        self.scale.min_element()
    }

    /// World box of a local box.
    pub fn bounds(&self, b: Aabb) -> Aabb {
        if b.is_empty() {
            return b;
        }
        if b.is_finite() {
            return Aabb::from_points(b.corners().map(|c| self.to_world(c)));
        }
        if self.rotation.abs_diff_eq(Quat::IDENTITY, 1e-7) {
            return Aabb::new(
                b.min * self.scale + self.translation,
                b.max * self.scale + self.translation,
            );
        }
        Aabb::INFINITE
    }
}

/// `v` turned by the unit quaternion `q` (x, y, z, w), bit for bit glam's
/// `Quat * Vec3` (v·(w² − b·b) + b·(2 v·b) + (b × v)·2w, b the vector part,
/// in its order of operations), written on plain floats so that a loop of
/// it over the field's lanes vectorises (glam's SSE form turns one point).
#[inline(always)]
pub fn rotate(q: [f32; 4], v: Vec3) -> Vec3 {
    let [bx, by, bz, w] = q;
    let bb = (bx * bx + by * by) + bz * bz;
    let vb = ((v.x * bx + v.y * by) + v.z * bz) * 2.0;
    let (s, w2) = (w * w - bb, w * 2.0);
    let c = Vec3::new(by * v.z - v.y * bz, bz * v.x - v.z * bx, bx * v.y - v.x * by);
    Vec3::new(
        (v.x * s + bx * vb) + c.x * w2,
        (v.y * s + by * vb) + c.y * w2,
        (v.z * s + bz * vb) + c.z * w2,
    )
}
