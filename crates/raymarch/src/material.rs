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

    /// Linear blend: `t = 0` gives `self`, `t = 1` gives `o`.
    #[inline]
    pub fn mix(&self, o: &Material, t: f32) -> Material {
        Material {
            color: self.color.lerp(o.color, t),
            roughness: self.roughness + (o.roughness - self.roughness) * t,
            metallic: self.metallic + (o.metallic - self.metallic) * t,
            emission: self.emission.lerp(o.emission, t),
        }
    }
}
