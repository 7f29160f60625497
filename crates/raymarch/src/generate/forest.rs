//! `forest`: trees on a square patch of ground, in the form a node editor
//! makes: every join is a binary union.
//!
//! N primitives make ⌈N / 6⌉ trees; each tree has one trunk (a capped
//! cylinder or a thin box) and the rest of the primitives, spread at random
//! over the trees (five on average), are its foliage: spheres and rotated
//! boxes in a crown above the trunk. A crown's parts are joined by binary
//! smooth unions, half of the crowns as a roughly balanced tree, half as a
//! left-leaning chain (each part added to the last result); the crown is
//! smooth-unioned onto its trunk. The trees are joined by a left chain of
//! binary unions, three in four hard, one in four smooth, so the first tree
//! is nested ⌈N / 6⌉ − 1 unions deep: 200 primitives nest about 40 deep.

use super::{hard, materials, r4, smooth, v3, Parts, Rng};
use serde_json::{json, Value};

/// Primitives per tree, on average: the trunk and five parts of foliage.
pub(super) const PER_TREE: usize = 6;
/// Distance between neighbouring trees' cells.
const PITCH: f64 = 1.5;
/// Foliage colours, greens more often than autumn ones.
const CROWNS: [&str; 6] = ["leaf", "moss", "jade", "leaf", "amber", "coral"];

pub(super) fn forest(count: usize, rng: &mut Rng) -> Parts {
    let trees = count.div_ceil(PER_TREE);
    let sizes = rng.sizes(count, trees);
    let cells = (trees as f64).sqrt().ceil() as usize;
    let off = 0.5 * (cells as f64 - 1.0) * PITCH;
    let mut forest: Option<Value> = None;
    for (t, &size) in sizes.iter().enumerate() {
        let x = (t % cells) as f64 * PITCH - off + rng.range(-0.3, 0.3) * PITCH;
        let z = (t / cells) as f64 * PITCH - off + rng.range(-0.3, 0.3) * PITCH;
        let tree = tree(rng, x, z, size - 1);
        forest = Some(match forest {
            None => tree,
            Some(left) if rng.chance(0.75) => hard("union", left, tree),
            Some(left) => smooth("smooth_union", 0.1, false, left, tree),
        });
    }
    let e = off + PITCH;
    let mut mats = materials();
    mats["bark"] = json!({"color": [0.36, 0.24, 0.14], "roughness": 0.85});
    mats["leaf"] = json!({"color": [0.22, 0.5, 0.16], "roughness": 0.7});
    mats["moss"] = json!({"color": [0.36, 0.55, 0.2], "roughness": 0.75});
    Parts {
        objects: vec![forest.expect("at least one tree")],
        camera: json!({"position": v3(1.0 * e, 0.7 * e + 2.2, -1.25 * e), "look_at": v3(0.0, 0.5, 0.0), "fov_y": 45}),
        render: json!({"max_distance": r4(8.0 * e + 20.0)}),
        materials: mats,
    }
}

/// One tree at (x, z) with `leaves` parts of foliage.
fn tree(rng: &mut Rng, x: f64, z: f64, leaves: usize) -> Value {
    let s = rng.range(0.8, 1.2);
    let h = s * rng.range(0.7, 1.1);
    let trunk = if rng.chance(0.7) {
        json!({"cylinder": {"radius": r4(0.07 * s), "half_height": r4(0.5 * h)}, "translate": v3(x, 0.5 * h, z), "material": "bark"})
    } else {
        let w = 0.06 * s;
        json!({"box": {"half_size": [r4(w), r4(0.5 * h), r4(w)]}, "translate": v3(x, 0.5 * h, z), "material": "bark"})
    };
    if leaves == 0 {
        return trunk;
    }
    // The crown: parts around a centre above the trunk, in a volume that
    // grows with their number so crowns keep their density.
    let crown = s * 0.3 * (leaves as f64 / 5.0).cbrt().max(1.0);
    let cy = h + 0.6 * crown;
    let parts: Vec<Value> = (0..leaves)
        .map(|_| {
            let o = rng.unit() * (crown * rng.f().cbrt());
            let c = v3(x + o.x, cy + 0.8 * o.y, z + o.z);
            if rng.chance(0.6) {
                json!({"sphere": {"radius": r4(s * rng.range(0.2, 0.32))}, "translate": c})
            } else {
                let half = [
                    r4(s * rng.range(0.13, 0.24)),
                    r4(s * rng.range(0.13, 0.24)),
                    r4(s * rng.range(0.13, 0.24)),
                ];
                json!({"box": {"half_size": half}, "translate": c, "rotate": rng.rotation()})
            }
        })
        .collect();
    let k = 0.08 * s;
    let mut foliage = if rng.chance(0.5) {
        balanced(rng, parts, k)
    } else {
        left_chain(parts, k)
    };
    foliage["material"] = json!(CROWNS[rng.below(CROWNS.len())]);
    smooth("smooth_union", 0.05 * s, false, trunk, foliage)
}

/// `parts` (≥ 1) joined by binary smooth unions, each split between a third
/// and two thirds of the way, so the tree is roughly balanced. A crown has
/// a few parts, so the recursion is shallow.
fn balanced(rng: &mut Rng, mut parts: Vec<Value>, k: f64) -> Value {
    if parts.len() == 1 {
        return parts.pop().expect("one part");
    }
    let n = parts.len();
    let cut = ((n as f64 * rng.range(0.34, 0.66)).round() as usize).clamp(1, n - 1);
    let right = parts.split_off(cut);
    let (l, r) = (balanced(rng, parts, k), balanced(rng, right, k));
    smooth("smooth_union", k, false, l, r)
}

/// `parts` (≥ 1) joined by a left chain of binary smooth unions.
fn left_chain(parts: Vec<Value>, k: f64) -> Value {
    let mut it = parts.into_iter();
    let first = it.next().expect("at least one part");
    it.fold(first, |left, p| smooth("smooth_union", k, false, left, p))
}
