//! The camera controls: orbit, pan, zoom and fly, applied to the scene's
//! [`Camera`] itself, so an untouched camera is exactly the file's.

use glam::{Quat, Vec3};
use raymarch::render::Camera;

/// Radians of orbit per pixel of drag.
const ORBIT_PER_PIXEL: f32 = 0.005;
/// Fraction of the view distance zoomed per wheel notch.
const ZOOM_PER_NOTCH: f32 = 0.1;

/// The unit up vector of the camera (its `up`, or +Y if degenerate).
fn up_of(c: &Camera) -> Vec3 {
    c.up.try_normalize().unwrap_or(Vec3::Y)
}

/// Turns the camera about its target: `dx` pixels about the up axis, `dy`
/// about the right axis (stopping short of the poles).
pub fn orbit(c: &mut Camera, dx: f32, dy: f32) {
    let up = up_of(c);
    let offset = c.position - c.look_at;
    let yawed = Quat::from_axis_angle(up, -dx * ORBIT_PER_PIXEL) * offset;
    let right = c.frame().right;
    let pitched = Quat::from_axis_angle(right, -dy * ORBIT_PER_PIXEL) * yawed;
    let new = if pitched.normalize_or_zero().dot(up).abs() < 0.995 {
        pitched
    } else {
        yawed
    };
    c.position = c.look_at + new;
}

/// Moves camera and target in the image plane by `dx`, `dy` pixels of a
/// frame `height` pixels tall (the point under the cursor follows it).
pub fn pan(c: &mut Camera, dx: f32, dy: f32, height: u32) {
    let f = c.frame();
    let dist = (c.position - c.look_at).length();
    let (_, size) = c.pixel_footprint(height);
    // World units per pixel at the target's distance.
    let per_px = if size > 0.0 {
        size
    } else {
        2.0 * dist * (c.fov_y.to_radians() * 0.5).tan() / height.max(1) as f32
    };
    let d = f.right * (-dx * per_px) + f.up * (dy * per_px);
    c.position += d;
    c.look_at += d;
}

/// Moves the camera towards its target by `notches` wheel notches
/// (negative: away), never onto it.
pub fn zoom(c: &mut Camera, notches: f32) {
    let offset = c.position - c.look_at;
    let factor = (1.0 - ZOOM_PER_NOTCH).powf(notches).clamp(0.01, 100.0);
    let new = offset * factor;
    if new.length() > 1e-3 {
        c.position = c.look_at + new;
    }
    if c.projection == raymarch::render::Projection::Orthographic {
        c.height = (c.height * factor).clamp(1e-3, 1e5);
    }
}

/// Flies camera and target: `dir` in camera axes (x right, y up, z
/// forward) times `distance` world units.
pub fn fly(c: &mut Camera, dir: Vec3, distance: f32) {
    let f = c.frame();
    let d = (f.right * dir.x + up_of(c) * dir.y + f.forward * dir.z) * distance;
    c.position += d;
    c.look_at += d;
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cam() -> Camera {
        Camera {
            position: Vec3::new(0.0, 1.0, -5.0),
            look_at: Vec3::new(0.0, 1.0, 0.0),
            ..Camera::default()
        }
    }

    #[test]
    fn orbit_keeps_the_distance_and_the_target() {
        let mut c = cam();
        orbit(&mut c, 100.0, 40.0);
        assert!(((c.position - c.look_at).length() - 5.0).abs() < 1e-4);
        assert_eq!(c.look_at, Vec3::new(0.0, 1.0, 0.0));
        assert!(c.position.x.abs() > 0.5 && c.position.y > 1.0, "{}", c.position);
        // Dragging far up stops short of the pole.
        orbit(&mut c, 0.0, 100_000.0);
        assert!(c.validate().is_ok());
    }

    #[test]
    fn zoom_pan_and_fly_move_as_asked() {
        let mut c = cam();
        zoom(&mut c, 1.0);
        assert!(((c.position - c.look_at).length() - 4.5).abs() < 1e-4);
        let before = c;
        pan(&mut c, 10.0, 0.0, 100);
        assert_eq!(c.position - before.position, c.look_at - before.look_at);
        assert_ne!(c.position.x, before.position.x);
        let before = c;
        fly(&mut c, Vec3::Z, 2.0);
        assert!(((c.position - before.position) - before.frame().forward * 2.0).length() < 1e-5);
    }
}
