//! Render settings, from the scene file's `render` block and the command line.

use crate::accel::AccelKind;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn width() -> u32 {
    640
}
fn height() -> u32 {
    360
}
fn one_u() -> u32 {
    1
}
fn max_steps() -> u32 {
    256
}
fn max_distance() -> f32 {
    100.0
}
fn yes() -> bool {
    true
}
fn one() -> f32 {
    1.0
}

/// Largest image side accepted.
pub const MAX_SIDE: u32 = 16384;
/// Largest pixel count accepted (64 Mpx).
pub const MAX_PIXELS: u64 = 1 << 26;
/// Most samples per pixel accepted.
pub const MAX_SAMPLES: u32 = 1024;
/// Most sphere-tracing steps per ray accepted.
pub const MAX_STEPS: u32 = 100_000;

/// How the image is rendered.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RenderSettings {
    /// Image width in pixels.
    #[serde(default = "width")]
    pub width: u32,
    /// Image height in pixels.
    #[serde(default = "height")]
    pub height: u32,
    /// Samples per pixel, on a stratified grid.
    #[serde(default = "one_u")]
    pub samples: u32,
    /// Most sphere-tracing steps per ray.
    #[serde(default = "max_steps")]
    pub max_steps: u32,
    /// Rays stop at this distance.
    #[serde(default = "max_distance")]
    pub max_distance: f32,
    /// Soft shadows from every light.
    #[serde(default = "yes")]
    pub shadows: bool,
    /// Ambient occlusion.
    #[serde(default = "yes")]
    pub ao: bool,
    /// Over-relaxation factor ω of enhanced sphere tracing (Keinert et al. 2014), in [1, 2); 1 disables it.
    #[serde(default = "one")]
    pub over_relaxation: f32,
    /// Scale of the hit threshold relative to the pixel footprint (t × pixel angle).
    #[serde(default = "one")]
    pub hit_scale: f32,
    /// Refine every hit onto the surface along the ray (a few more distance
    /// evaluations a hit), so that depth, normals and shadow origins are
    /// exact at any angle; false keeps the point where the march stopped.
    #[serde(default = "yes")]
    pub refine: bool,
    /// Exposure multiplier applied before tone mapping.
    #[serde(default = "one")]
    pub exposure: f32,
    /// How a step finds what can matter: cells (the default, fastest on
    /// every reference scene), naive, or a BVH or KD-tree over large unions.
    #[serde(default = "default_accel")]
    pub accel: AccelKind,
    /// The instant rendered, in seconds: where animated nodes are (see `animate`).
    #[serde(default)]
    pub time: f32,
}

fn default_accel() -> AccelKind {
    AccelKind::Cells
}

impl Default for RenderSettings {
    fn default() -> Self {
        RenderSettings {
            width: width(),
            height: height(),
            samples: 1,
            max_steps: max_steps(),
            max_distance: max_distance(),
            shadows: true,
            ao: true,
            over_relaxation: 1.0,
            hit_scale: 1.0,
            refine: true,
            exposure: 1.0,
            accel: default_accel(),
            time: 0.0,
        }
    }
}

impl RenderSettings {
    /// Checks the settings and the limits; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        if self.width == 0 || self.width > MAX_SIDE {
            return Err(("width", format!("must be in 1..={MAX_SIDE}, got {}", self.width)));
        }
        if self.height == 0 || self.height > MAX_SIDE {
            return Err(("height", format!("must be in 1..={MAX_SIDE}, got {}", self.height)));
        }
        if self.width as u64 * self.height as u64 > MAX_PIXELS {
            return Err((
                "width",
                format!(
                    "{}x{} exceeds the limit of {MAX_PIXELS} pixels",
                    self.width, self.height
                ),
            ));
        }
        if self.samples == 0 || self.samples > MAX_SAMPLES {
            return Err(("samples", format!("must be in 1..={MAX_SAMPLES}, got {}", self.samples)));
        }
        if self.max_steps == 0 || self.max_steps > MAX_STEPS {
            return Err((
                "max_steps",
                format!("must be in 1..={MAX_STEPS}, got {}", self.max_steps),
            ));
        }
        if !(self.max_distance.is_finite() && self.max_distance > 0.0) {
            return Err(("max_distance", format!("must be > 0, got {}", self.max_distance)));
        }
        if !(self.over_relaxation >= 1.0 && self.over_relaxation < 2.0) {
            return Err((
                "over_relaxation",
                format!("must be in [1, 2), got {}", self.over_relaxation),
            ));
        }
        if !(self.hit_scale.is_finite() && self.hit_scale > 0.0) {
            return Err(("hit_scale", format!("must be > 0, got {}", self.hit_scale)));
        }
        if !self.time.is_finite() {
            return Err(("time", format!("must be finite, got {}", self.time)));
        }
        if !(self.exposure.is_finite() && self.exposure > 0.0) {
            return Err(("exposure", format!("must be > 0, got {}", self.exposure)));
        }
        Ok(())
    }
}
