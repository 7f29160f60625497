//! Surface materials and their blending.

use glam::Vec3;

/// A surface material. Colours are linear RGB.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Material {
    /// Base colour (albedo), linear RGB in [0, 1].
    pub color: Vec3,
    /// Perceptual roughness in [0, 1]: 0 is a mirror-like highlight, 1 is matte.
    pub roughness: f32,
    /// Metalness in [0, 1]: metals tint their highlight with the base colour.
    pub metallic: f32,
    /// Emitted radiance, linear RGB, added regardless of lighting.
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
