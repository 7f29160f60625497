//! The camera: a right-handed, Y-up frame (as in glTF) and primary rays.
//!
//! forward = normalize(look_at − position), right = normalize(forward × up),
//! true up = right × forward. Pixel (i, j) is sampled at its centre, row 0
//! at the top: u = 2(i + 0.5)/W − 1, v = 1 − 2(j + 0.5)/H.

use glam::Vec3;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// How the camera projects the scene.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Projection {
    /// Rays fan out from `position`; `fov_y` is the vertical field of view.
    #[default]
    Perspective,
    /// Parallel rays along the view direction; `height` is the vertical extent in world units.
    Orthographic,
}

fn default_up() -> Vec3 {
    Vec3::Y
}

fn default_fov() -> f32 {
    40.0
}

fn default_height() -> f32 {
    4.0
}

/// The scene's camera.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Camera {
    /// Eye position.
    #[schemars(with = "[f32; 3]")]
    pub position: Vec3,
    /// The point at the centre of the image.
    #[schemars(with = "[f32; 3]")]
    pub look_at: Vec3,
    /// Up direction (default +Y); must not be parallel to the view direction.
    #[serde(default = "default_up")]
    #[schemars(with = "[f32; 3]")]
    pub up: Vec3,
    /// Perspective (default) or orthographic.
    #[serde(default)]
    pub projection: Projection,
    /// Vertical field of view in degrees, in (0, 180) (perspective).
    #[serde(default = "default_fov")]
    pub fov_y: f32,
    /// Vertical extent of the image in world units (orthographic).
    #[serde(default = "default_height")]
    pub height: f32,
}

impl Default for Camera {
    fn default() -> Self {
        Camera {
            position: Vec3::new(0.0, 1.5, -5.0),
            look_at: Vec3::new(0.0, 0.5, 0.0),
            up: Vec3::Y,
            projection: Projection::Perspective,
            fov_y: 40.0,
            height: 4.0,
        }
    }
}

/// The camera's orthonormal frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CameraFrame {
    /// Unit view direction.
    pub forward: Vec3,
    /// Unit right vector: forward × up.
    pub right: Vec3,
    /// Unit true up: right × forward.
    pub up: Vec3,
    /// Half the image plane's height: at distance 1 (perspective,
    /// tan(fov_y / 2)) or in world units (orthographic, height / 2).
    pub half_height: f32,
}

/// A ray: origin and unit direction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ray {
    /// Origin.
    pub origin: Vec3,
    /// Unit direction.
    pub dir: Vec3,
}

impl Ray {
    /// The point at distance `t`.
    #[inline]
    pub fn at(&self, t: f32) -> Vec3 {
        self.origin + self.dir * t
    }
}

impl Camera {
    /// Checks the camera; the error names the field.
    pub fn validate(&self) -> Result<(), (&'static str, String)> {
        for (f, v) in [("position", self.position), ("look_at", self.look_at), ("up", self.up)] {
            if !v.is_finite() {
                return Err((f, "must be finite".into()));
            }
        }
        let fwd = self.look_at - self.position;
        if fwd.length() < 1e-6 {
            return Err(("look_at", "must differ from position".into()));
        }
        if self.up.length() < 1e-6 || fwd.normalize().cross(self.up.normalize()).length() < 1e-4 {
            return Err(("up", "must not be zero or parallel to the view direction".into()));
        }
        match self.projection {
            Projection::Perspective if !(self.fov_y > 0.0 && self.fov_y < 180.0) => {
                Err(("fov_y", format!("must be in (0, 180) degrees, got {}", self.fov_y)))
            }
            Projection::Orthographic if !(self.height.is_finite() && self.height > 0.0) => {
                Err(("height", format!("must be > 0, got {}", self.height)))
            }
            _ => Ok(()),
        }
    }

    /// The orthonormal frame (assumes a valid camera).
    pub fn frame(&self) -> CameraFrame {
        let forward = (self.look_at - self.position).normalize();
        let right = forward.cross(self.up).normalize();
        let up = right.cross(forward);
        let half_height = match self.projection {
            Projection::Perspective => (self.fov_y.to_radians() * 0.5).tan(),
            Projection::Orthographic => self.height * 0.5,
        };
        CameraFrame {
            forward,
            right,
            up,
            half_height,
        }
    }

    /// The ray through image position (x, y) in pixels (x right, y down), for
    /// an image of `w` × `h` pixels. The centre of pixel (i, j) is (i + 0.5, j + 0.5).
    #[inline]
    pub fn ray(&self, f: &CameraFrame, x: f32, y: f32, w: u32, h: u32) -> Ray {
        let aspect = w as f32 / h as f32;
        let u = 2.0 * x / w as f32 - 1.0;
        let v = 1.0 - 2.0 * y / h as f32;
        match self.projection {
            Projection::Perspective => {
                let t = f.half_height;
                let dir = (f.forward + u * t * aspect * f.right + v * t * f.up).normalize();
                Ray {
                    origin: self.position,
                    dir,
                }
            }
            Projection::Orthographic => {
                let hh = f.half_height;
                let origin = self.position + u * hh * aspect * f.right + v * hh * f.up;
                Ray { origin, dir: f.forward }
            }
        }
    }

    /// Angle (perspective) subtended by one pixel, or its world size per unit
    /// distance; the hit threshold is t times this (orthographic: a constant).
    pub fn pixel_footprint(&self, h: u32) -> (f32, f32) {
        match self.projection {
            Projection::Perspective => (2.0 * (self.fov_y.to_radians() * 0.5).tan() / h as f32, 0.0),
            Projection::Orthographic => (0.0, self.height / h as f32),
        }
    }

    /// Camera-space depth of the point at distance `t` along `ray`: its
    /// coordinate along the forward axis.
    #[inline]
    pub fn depth(&self, f: &CameraFrame, ray: &Ray, t: f32) -> f32 {
        (ray.at(t) - self.position).dot(f.forward)
    }
}
