//! Surface materials and their blending.

use glam::Vec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A surface material. Colours are linear RGB.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields, default)]
pub struct Material {
    /// Base colour (albedo), linear RGB in [0, 1].
    #[schemars(with = "[f32; 3]")]
    pub color: Vec3,
    /// Perceptual roughness in [0, 1]: 0 is a mirror-like highlight, 1 is matte.
    pub roughness: f32,
    /// Metalness in [0, 1]: metals tint their highlight with the base colour.
    pub metallic: f32,
    /// Emitted radiance, linear RGB, added regardless of lighting.
    #[schemars(with = "[f32; 3]")]
    pub emission: Vec3,
}

impl Default for Material {
    fn default() -> Self {
        Material {
            color: Vec3::splat(0.7),
            roughness: 0.5,
            metallic: 0.0,
            emission: Vec3::ZERO,
        }
    }
}

impl Material {
    /// Checks the material; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if !(self.color.is_finite() && self.color.min_element() >= 0.0 && self.color.max_element() <= 1.0) {
            return Err((
                "color",
                format!("components must be in [0, 1], got {:?}", self.color.to_array()),
            ));
        }
        if !(0.0..=1.0).contains(&self.roughness) {
            return Err(("roughness", format!("must be in [0, 1], got {}", self.roughness)));
        }
        if !(0.0..=1.0).contains(&self.metallic) {
            return Err(("metallic", format!("must be in [0, 1], got {}", self.metallic)));
        }
        if !(self.emission.is_finite() && self.emission.min_element() >= 0.0) {
            return Err(("emission", "components must be finite and >= 0".into()));
        }
        Ok(())
    }

    /// Linear blend: `t = 0` gives `self`, `t = 1` gives `o`. Written
    /// `a + (b − a)·t`, so that a material blended with itself is itself,
    /// bit for bit (the cells give such blends' material without them).
    #[inline]
    pub fn mix(&self, o: &Material, t: f32) -> Material {
        Material {
            color: self.color + (o.color - self.color) * t,
            roughness: self.roughness + (o.roughness - self.roughness) * t,
            metallic: self.metallic + (o.metallic - self.metallic) * t,
            emission: self.emission + (o.emission - self.emission) * t,
        }
    }
}

/// What the evaluator carries to a hit ([`crate::accel::Sample`]): the
/// blended material, and the shading normal of smooth-shaded meshes with
/// the share of the surface they make there.
///
/// A smooth mesh leaf gives its interpolated normal with weight 1, every
/// other leaf weight 0; unions take their winner's, smooth blends mix the
/// normal (premultiplied by its weight) and the weight with the blend
/// factor, as they mix materials; transforms and mirrors map the normal into
/// their parent's frame, and warps (twist, bend) and `xor` drop it. The
/// shading normal at the hit is then `normalize((1 - w) · gradient + w · n)`
/// ([`Surface::shading_normal`]): the mesh's own where it alone makes the
/// surface, the field's gradient where no smooth mesh does, and between the
/// two inside a blend.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Surface {
    /// The blended material.
    pub material: Material,
    /// The smooth meshes' shading normal times `weight` (zero when none).
    pub normal: Vec3,
    /// The share of the surface made by smooth meshes, in [0, 1].
    pub weight: f32,
}

impl Surface {
    /// A surface of material `m` with no shading normal.
    #[inline]
    pub fn of(m: Material) -> Surface {
        Surface {
            material: m,
            normal: Vec3::ZERO,
            weight: 0.0,
        }
    }

    /// With the unit shading normal `n`, weight 1.
    #[inline]
    pub fn with_normal(self, n: Vec3) -> Surface {
        Surface {
            normal: n,
            weight: 1.0,
            ..self
        }
    }

    /// Linear blend of everything: `t = 0` gives `self`, `t = 1` gives `o`.
    #[inline]
    pub fn mix(&self, o: &Surface, t: f32) -> Surface {
        Surface {
            material: self.material.mix(&o.material, t),
            normal: self.normal + (o.normal - self.normal) * t,
            weight: self.weight + (o.weight - self.weight) * t,
        }
    }

    /// The shading normal mapped by `f` (a direction, its length kept), or
    /// dropped (weight 0) where `f` gives none.
    #[inline]
    pub fn map_normal(self, f: impl FnOnce(Vec3) -> Option<Vec3>) -> Surface {
        if self.weight <= 0.0 {
            return self;
        }
        match f(self.normal) {
            Some(n) => Surface {
                normal: n.normalize_or_zero() * self.normal.length(),
                ..self
            },
            None => Surface {
                normal: Vec3::ZERO,
                weight: 0.0,
                ..self
            },
        }
    }

    /// The normal to shade with, from the field's `gradient` normal (unit):
    /// `gradient` itself where no smooth mesh makes the surface.
    #[inline]
    pub fn shading_normal(&self, gradient: Vec3) -> Vec3 {
        if self.weight <= 0.0 {
            return gradient;
        }
        (gradient * (1.0 - self.weight) + self.normal).normalize_or(gradient)
    }
}
