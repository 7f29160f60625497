//! The boxes of the domain operators, from their child's box.

use crate::geom::Aabb;
use glam::{Vec2, Vec3};

/// Mirroring across the coordinate planes of `axes`: the box made symmetric on them.
pub(super) fn mirror(mut b: Aabb, axes: [bool; 3]) -> Aabb {
    for (a, _) in axes.iter().enumerate().filter(|(_, on)| **on) {
        let m = b.max[a].abs().max(b.min[a].abs());
        b.min[a] = -m;
        b.max[a] = m;
    }
    b
}

/// Repetition with `spacing` (0: not repeated on that axis), `count` copies
/// per axis or infinitely many: the child's box swept over the copies.
pub(super) fn repeat(mut b: Aabb, spacing: Vec3, count: Option<[u32; 3]>) -> Aabb {
    for a in 0..3 {
        if spacing[a] > 0.0 {
            match count {
                Some(n) => {
                    let ext = (n[a] as f32 - 1.0) * 0.5 * spacing[a];
                    b.min[a] -= ext;
                    b.max[a] += ext;
                }
                None => {
                    b.min[a] = f32::NEG_INFINITY;
                    b.max[a] = f32::INFINITY;
                }
            }
        }
    }
    b
}

/// A twist (about Y) or a bend (about Z): the largest distance `r` of the
/// child's box from the warp axis, and the cylinder's box of that radius.
pub(super) fn warp(cb: Aabb, twist: bool) -> (f32, Aabb) {
    let r = cb
        .corners()
        .iter()
        .map(|c| {
            if twist {
                Vec2::new(c.x, c.z).length()
            } else {
                Vec2::new(c.x, c.y).length()
            }
        })
        .fold(0.0f32, f32::max);
    let b = if twist {
        Aabb::new(Vec3::new(-r, cb.min.y, -r), Vec3::new(r, cb.max.y, r))
    } else {
        Aabb::new(Vec3::new(-r, -r, cb.min.z), Vec3::new(r, r, cb.max.z))
    };
    (r, b)
}
