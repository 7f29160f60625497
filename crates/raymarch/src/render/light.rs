//! Lights and the environment (sky, ambient, fog).

use glam::Vec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn white() -> Vec3 {
    Vec3::ONE
}
fn one() -> f32 {
    1.0
}
fn softness() -> f32 {
    16.0
}

/// A light source. Colours are linear RGB.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Light {
    /// Light from infinitely far away, travelling along `direction`.
    Directional {
        /// Direction the light travels (from the light towards the scene).
        #[schemars(with = "[f32; 3]")]
        direction: Vec3,
        /// Colour.
        #[serde(default = "white")]
        #[schemars(with = "[f32; 3]")]
        color: Vec3,
        /// Irradiance scale.
        #[serde(default = "one")]
        intensity: f32,
        /// Penumbra sharpness k of the soft shadow: larger is harder (2 – 128).
        #[serde(default = "softness")]
        softness: f32,
    },
    /// A point light with inverse-square falloff.
    Point {
        /// Position.
        #[schemars(with = "[f32; 3]")]
        position: Vec3,
        /// Colour.
        #[serde(default = "white")]
        #[schemars(with = "[f32; 3]")]
        color: Vec3,
        /// Intensity: irradiance at distance 1.
        #[serde(default = "one")]
        intensity: f32,
        /// Penumbra sharpness k of the soft shadow: larger is harder (2 – 128).
        #[serde(default = "softness")]
        softness: f32,
    },
}

impl Light {
    /// Checks the light; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        let (v, color, intensity, softness, vname) = match *self {
            Light::Directional {
                direction,
                color,
                intensity,
                softness,
            } => (direction, color, intensity, softness, "direction"),
            Light::Point {
                position,
                color,
                intensity,
                softness,
            } => (position, color, intensity, softness, "position"),
        };
        if !v.is_finite() {
            return Err((vname, "must be finite".into()));
        }
        if matches!(self, Light::Directional { .. }) && v.length() < 1e-6 {
            return Err(("direction", "must not be the zero vector".into()));
        }
        if !(color.is_finite() && color.min_element() >= 0.0) {
            return Err(("color", "components must be finite and >= 0".into()));
        }
        if !(intensity.is_finite() && intensity >= 0.0) {
            return Err(("intensity", format!("must be >= 0, got {intensity}")));
        }
        if !(softness.is_finite() && softness > 0.0) {
            return Err(("softness", format!("must be > 0, got {softness}")));
        }
        Ok(())
    }

    /// At `p`: unit direction towards the light, distance to it (∞ for
    /// directional), incoming radiance, and the shadow softness.
    #[inline]
    pub fn incident(&self, p: Vec3) -> (Vec3, f32, Vec3, f32) {
        match *self {
            Light::Directional {
                direction,
                color,
                intensity,
                softness,
            } => (-direction.normalize(), f32::INFINITY, color * intensity, softness),
            Light::Point {
                position,
                color,
                intensity,
                softness,
            } => {
                let d = position - p;
                let r2 = d.length_squared().max(1e-8);
                let r = r2.sqrt();
                (d / r, r, color * (intensity / r2), softness)
            }
        }
    }
}

fn zenith() -> Vec3 {
    Vec3::new(0.25, 0.45, 0.85)
}
fn horizon() -> Vec3 {
    Vec3::new(0.75, 0.82, 0.95)
}
fn ambient() -> f32 {
    0.25
}

/// Sky, ambient light and fog.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Environment {
    /// Sky colour straight up (linear RGB).
    #[serde(default = "zenith")]
    #[schemars(with = "[f32; 3]")]
    pub zenith: Vec3,
    /// Sky colour at and below the horizon (linear RGB).
    #[serde(default = "horizon")]
    #[schemars(with = "[f32; 3]")]
    pub horizon: Vec3,
    /// Strength of the sky's ambient light on surfaces (modulated by AO).
    #[serde(default = "ambient")]
    pub ambient: f32,
    /// Fog density per unit distance: the fraction kept is exp(−density · t). 0 disables fog.
    #[serde(default)]
    pub fog_density: f32,
    /// Fog colour (default: the horizon colour).
    #[serde(default)]
    #[schemars(with = "Option<[f32; 3]>")]
    pub fog_color: Option<Vec3>,
}

impl Default for Environment {
    fn default() -> Self {
        Environment {
            zenith: zenith(),
            horizon: horizon(),
            ambient: ambient(),
            fog_density: 0.0,
            fog_color: None,
        }
    }
}

impl Environment {
    /// Checks the environment; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (f, c) in [
            ("zenith", self.zenith),
            ("horizon", self.horizon),
            ("fog_color", self.fog_color.unwrap_or(Vec3::ZERO)),
        ] {
            if !(c.is_finite() && c.min_element() >= 0.0) {
                return Err((f, "components must be finite and >= 0".into()));
            }
        }
        if !(self.ambient.is_finite() && self.ambient >= 0.0) {
            return Err(("ambient", format!("must be >= 0, got {}", self.ambient)));
        }
        if !(self.fog_density.is_finite() && self.fog_density >= 0.0) {
            return Err(("fog_density", format!("must be >= 0, got {}", self.fog_density)));
        }
        Ok(())
    }

    /// Sky radiance seen along unit direction `d`.
    #[inline]
    pub fn sky(&self, d: Vec3) -> Vec3 {
        let t = d.y.clamp(0.0, 1.0).sqrt();
        self.horizon.lerp(self.zenith, t)
    }
}
