//! `csg`: machined parts on a square patch, each a random binary tree of
//! booleans over mixed primitives.
//!
//! N primitives make ⌈N / 5⌉ parts (the rest of the primitives spread over
//! them at random). A part is built in a unit frame: a primitive is centred
//! on the origin, about a unit in radius, and an operator places its two
//! children with transforms, so that the result stays about that size and
//! mostly non-empty:
//!
//! - `union`, `smooth_union`: both children scaled by 3/4 and pushed apart
//!   by 0.15 to 0.3 each, the second one turned;
//! - `intersect`, `smooth_intersect`, `xor`: two solids on the same centre,
//!   the second turned and scaled by 0.8 to 1.05 (a box ∩ a sphere, say);
//! - `subtract`, `smooth_subtract`: a smaller cutter (a sphere, a box or a
//!   sub-tree at 0.5 to 0.7 of its size, 0.5 to 0.75 from the centre) bites
//!   a side, a long thin cylinder drills through, or a torus cuts a groove.
//!
//! Intersections and the base of a subtraction only take solids that hold
//! a ball around their centre (no torus), so they overlap. The parts are
//! placed on a jittered grid, turned and scaled, and joined by a random
//! binary tree of unions, one in five smooth.

use super::{dv3, hard, materials, r4, smooth, v3, Parts, Rng, PALETTE};
use glam::DVec3;
use serde_json::{json, Value};

/// Primitives per part, on average.
pub(super) const PER_PART: usize = 5;
/// Distance between neighbouring parts' cells.
const PITCH: f64 = 1.0;
/// Scale of a part's unit frame in the scene: it spans about ±0.45.
const PART_SCALE: f64 = 0.42;

/// What a sub-tree is for, which decides the shapes it may use.
#[derive(Clone, Copy, PartialEq, Eq)]
pub(super) enum Role {
    /// Holds a ball around its centre: it may be intersected or cut.
    Solid,
    /// Joined by a union: any shape (a torus too).
    Any,
    /// The second child of a subtraction.
    Cutter,
}

pub(super) fn csg(count: usize, rng: &mut Rng) -> Parts {
    let parts = count.div_ceil(PER_PART);
    let sizes = rng.sizes(count, parts);
    let cells = (parts as f64).sqrt().ceil() as usize;
    let off = 0.5 * (cells as f64 - 1.0) * PITCH;
    let placed: Vec<Value> = sizes
        .iter()
        .enumerate()
        .map(|(i, &m)| {
            let mut part = node(rng, m, Role::Solid);
            let x = (i % cells) as f64 * PITCH - off + rng.range(-0.08, 0.08);
            let z = (i / cells) as f64 * PITCH - off + rng.range(-0.08, 0.08);
            let s = PART_SCALE * rng.range(0.85, 1.1);
            part["translate"] = v3(x, 1.05 * s, z);
            part["rotate"] = rng.rotation();
            part["scale"] = json!(r4(s));
            part["material"] = json!(PALETTE[i % PALETTE.len()]);
            part
        })
        .collect();
    let e = off + PITCH;
    Parts {
        objects: vec![join(rng, placed)],
        camera: json!({"position": v3(1.0 * e, 0.7 * e + 1.2, -1.25 * e), "look_at": v3(0.0, 0.2, 0.0), "fov_y": 45}),
        render: json!({"max_distance": r4(8.0 * e + 20.0)}),
        materials: materials(),
    }
}

/// The parts (in grid order, so a run of them is a strip of the patch)
/// joined by a random binary tree of unions: each split between 30 % and
/// 70 %, so the tree is O(log N) deep and the recursion shallow.
fn join(rng: &mut Rng, mut parts: Vec<Value>) -> Value {
    if parts.len() == 1 {
        return parts.pop().expect("one part");
    }
    let n = parts.len();
    let cut = ((n as f64 * rng.range(0.3, 0.7)).round() as usize).clamp(1, n - 1);
    let right = parts.split_off(cut);
    let (l, r) = (join(rng, parts), join(rng, right));
    if rng.chance(0.2) {
        smooth("smooth_union", 0.05, false, l, r)
    } else {
        hard("union", l, r)
    }
}

/// A binary operator node of key `op` over `l` and `r`; smooth ones with a
/// blend radius `k` (in the node's frame) and, one in four, the cubic blend.
fn binary(rng: &mut Rng, op: &str, l: Value, r: Value) -> Value {
    if op.starts_with("smooth_") {
        let k = rng.range(0.03, 0.1);
        let cubic = rng.chance(0.25);
        smooth(op, k, cubic, l, r)
    } else {
        hard(op, l, r)
    }
}

/// Sets a child's transform: scale, turn, then offset (a node from
/// [`node`] has none of its own).
fn place(v: &mut Value, scale: f64, rotate: Option<Value>, offset: DVec3) {
    if scale != 1.0 {
        v["scale"] = json!(r4(scale));
    }
    if let Some(r) = rotate {
        v["rotate"] = r;
    }
    if offset != DVec3::ZERO {
        v["translate"] = dv3(offset);
    }
}

/// A sub-tree of `m` (≥ 1) primitives for `role`, in the unit frame, with
/// no transform of its own. Its splits are roughly balanced, so the
/// recursion is O(log m) deep.
pub(super) fn node(rng: &mut Rng, m: usize, role: Role) -> Value {
    if m == 1 {
        return primitive(rng, role);
    }
    let cut = ((m as f64 * rng.range(0.3, 0.7)).round() as usize).clamp(1, m - 1);
    // Weights of union, intersect, xor and subtract; each hard or smooth
    // (xor has only the hard form).
    let pick = rng.f();
    let smooth = rng.chance(0.45);
    if pick < 0.3 {
        // Two pieces joined: apart by up to 1/4 each, at 3/4 size.
        let second = if role == Role::Solid { Role::Any } else { role };
        let mut l = node(rng, cut, role);
        let mut r = node(rng, m - cut, second);
        let o = rng.unit() * rng.range(0.15, 0.3);
        place(&mut l, 0.75, None, o);
        let rot = rng.rotation();
        place(&mut r, 0.75, Some(rot), -o);
        binary(rng, if smooth { "smooth_union" } else { "union" }, l, r)
    } else if pick < 0.55 {
        // Two solids on one centre: what both hold.
        let l = node(rng, cut, Role::Solid);
        let mut r = node(rng, m - cut, Role::Solid);
        let (s, rot) = (rng.range(0.8, 1.05), rng.rotation());
        place(&mut r, s, Some(rot), DVec3::ZERO);
        let op = if rng.chance(0.12) {
            "xor"
        } else if smooth {
            "smooth_intersect"
        } else {
            "intersect"
        };
        binary(rng, op, l, r)
    } else {
        // A solid and a cutter.
        let base = if role == Role::Cutter {
            Role::Cutter
        } else {
            Role::Solid
        };
        let l = node(rng, cut, base);
        let r = cutter(rng, m - cut);
        binary(rng, if smooth { "smooth_subtract" } else { "subtract" }, l, r)
    }
}

/// The second child of a subtraction, placed: a single primitive drills,
/// grooves or bites; a sub-tree bites at half size.
fn cutter(rng: &mut Rng, m: usize) -> Value {
    let rot = rng.rotation();
    if m > 1 {
        let mut c = node(rng, m, Role::Cutter);
        let o = rng.unit() * rng.range(0.5, 0.75);
        place(&mut c, rng.range(0.5, 0.7), Some(rot), o);
        return c;
    }
    let pick = rng.f();
    if pick < 0.3 {
        // A drill: a long thin cylinder through the middle, slightly off it.
        let mut c = json!({"cylinder": {"radius": r4(rng.range(0.16, 0.28)), "half_height": 1.6}});
        place(&mut c, 1.0, Some(rot), rng.unit() * rng.range(0.0, 0.2));
        c
    } else if pick < 0.45 {
        // A groove: a torus around the part.
        let mut c = json!({"torus": {"major": r4(rng.range(0.6, 0.8)), "minor": r4(rng.range(0.12, 0.2))}});
        place(&mut c, 1.0, Some(rot), DVec3::ZERO);
        c
    } else {
        // A bite from one side.
        let mut c = primitive(rng, Role::Solid);
        let o = rng.unit() * rng.range(0.5, 0.75);
        place(&mut c, rng.range(0.5, 0.7), Some(rot), o);
        c
    }
}

/// A primitive on the origin, about a unit in radius. Solids hold a ball of
/// radius 0.45 around the origin; `Any` and `Cutter` add the torus and the
/// capsule across.
fn primitive(rng: &mut Rng, role: Role) -> Value {
    let kind = rng.below(if role == Role::Solid { 8 } else { 10 });
    let mut u = |lo: f64, hi: f64| r4(rng.range(lo, hi));
    match kind {
        0 => json!({"sphere": {"radius": u(0.6, 0.9)}}),
        1 => json!({"box": {"half_size": [u(0.45, 0.75), u(0.45, 0.75), u(0.45, 0.75)]}}),
        2 => {
            let half = [u(0.5, 0.75), u(0.5, 0.75), u(0.5, 0.75)];
            json!({"round_box": {"half_size": half, "radius": u(0.08, 0.2)}})
        }
        3 => json!({"cylinder": {"radius": u(0.45, 0.7), "half_height": u(0.5, 0.8)}}),
        4 => {
            let h = u(0.25, 0.5);
            json!({"capsule": {"a": [0.0, -h, 0.0], "b": [0.0, h, 0.0], "radius": u(0.45, 0.6)}})
        }
        5 => json!({"hex_prism": {"radius": u(0.45, 0.65), "half_length": u(0.45, 0.7)}}),
        6 => json!({"octahedron": {"size": u(0.85, 1.1)}}),
        7 => json!({"ellipsoid": {"radii": [u(0.5, 0.85), u(0.5, 0.85), u(0.5, 0.85)]}}),
        8 => json!({"torus": {"major": u(0.45, 0.6), "minor": u(0.15, 0.28)}}),
        _ => {
            let h = u(0.4, 0.6);
            json!({"capsule": {"a": [-h, 0.0, 0.0], "b": [h, 0.0, 0.0], "radius": u(0.2, 0.3)}})
        }
    }
}
