//! `chain`: a molecule of N spheres along a random walk, written as a left
//! chain of N − 1 binary smooth unions, `smooth_union(smooth_union(s0, s1), s2)`
//! and so on: the deepest tree a node editor makes of one long sequence.
//!
//! The walk keeps its direction for a while (a persistent walk, so it reads as
//! a strand) and is reflected off the walls of a fixed 4 × 4 × 4 box, so one
//! camera frames any N. Radii shrink as N^(-1/3) (at most 0.4) so the strand
//! fills about a tenth of the box, and each step is about a radius, so
//! neighbours overlap and melt together.

use super::{dv3, materials, r4, smooth, v3, Parts, Rng, PALETTE};
use glam::DVec3;
use serde_json::{json, Value};

/// Half the side of the box the walk stays in.
pub(super) const HALF: f64 = 2.0;
/// Height of the box's floor above the ground.
pub(super) const LIFT: f64 = 0.4;

/// Mean sphere radius for `n` spheres: the strand (about 2.8 r³ a sphere,
/// neighbours overlapping) fills a tenth of the box's 64 units.
pub(super) fn radius(n: usize) -> f64 {
    (1.3 * (n as f64).powf(-1.0 / 3.0)).min(0.4)
}

pub(super) fn chain(count: usize, rng: &mut Rng) -> Parts {
    let r = radius(count);
    let k = 0.2 * r;
    let (lo, hi) = (
        DVec3::new(-HALF, LIFT, -HALF),
        DVec3::new(HALF, LIFT + 2.0 * HALF, HALF),
    );
    // Start in the middle half of the box, heading anywhere.
    let mut p = DVec3::new(
        rng.range(-0.5 * HALF, 0.5 * HALF),
        LIFT + HALF + rng.range(-0.5 * HALF, 0.5 * HALF),
        rng.range(-0.5 * HALF, 0.5 * HALF),
    );
    let mut dir = rng.unit();
    let mut chain: Option<Value> = None;
    for i in 0..count {
        if i > 0 {
            // Turn a little (persistence), step about a radius, reflect off the walls.
            dir = (dir + 0.7 * rng.unit()).normalize_or(dir);
            p += r * rng.range(0.8, 1.0) * dir;
            for a in 0..3 {
                if p[a] > hi[a] {
                    p[a] = 2.0 * hi[a] - p[a];
                    dir[a] = -dir[a];
                } else if p[a] < lo[a] {
                    p[a] = 2.0 * lo[a] - p[a];
                    dir[a] = -dir[a];
                }
            }
        }
        // Bands of eight spheres of one colour show the strand's course.
        let sphere = json!({
            "sphere": {"radius": r4(r * rng.range(0.75, 1.25))},
            "translate": dv3(p),
            "material": PALETTE[(i / 8) % PALETTE.len()]
        });
        chain = Some(match chain {
            None => sphere,
            Some(left) => smooth("smooth_union", k, false, left, sphere),
        });
    }
    // The camera frames the box's bounding sphere from the front, above.
    let c = LIFT + HALF;
    let d = 3.7 * HALF;
    Parts {
        objects: vec![chain.expect("at least one sphere")],
        camera: json!({"position": v3(0.45 * d, c + 0.5 * d, -0.85 * d), "look_at": v3(0.0, c + 0.2, 0.0), "fov_y": 40}),
        render: json!({"max_distance": r4(2.0 * d + 20.0)}),
        materials: materials(),
    }
}
