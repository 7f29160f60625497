//! Lipschitz bounds: `|f(a) − f(b)| ≤ L·|a − b|` for the `L` each compiled
//! node declares, for every primitive and every operator, on random pairs of
//! points close together (1e-3 to 0.1 apart) and far apart (across and far
//! beyond the bounding box). Float slack: `1e-4 · max(1, |f(a)|, |f(b)|)`.

use super::*;
use crate::sdf::Exactness;

/// Pairs per case.
const PAIRS: usize = 96;

/// Checks node `i` of `c` (evaluated in its own frame) on pairs around `b`.
fn check_node(c: &CompiledSdf, i: u32, b: Aabb, rng: &mut Rng) -> Result<(), TestCaseError> {
    let l = c.nodes[i as usize].lipschitz;
    prop_assert!(l.is_finite() && l > 0.0, "node {} declares L = {}", i, l);
    let pts = sample_points(rng, b, PAIRS);
    for (j, &a) in pts.iter().enumerate() {
        let other = match j % 3 {
            // Close: a short random step, 1e-3 to 1e-1.
            0 => a + rng.unit() * 10f32.powf(rng.range(-3.0, -1.0)),
            // Medium: up to 10 units.
            1 => a + rng.unit() * 10f32.powf(rng.range(-1.0, 1.0)),
            // Any other sample point.
            _ => pts[rng.below(pts.len())],
        };
        let (fa, fb) = (node_dist(c, i, a), node_dist(c, i, other));
        prop_assert!(!fa.is_nan() && !fb.is_nan(), "NaN at {} or {}", a, other);
        if fa.is_infinite() && fb.is_infinite() {
            continue;
        }
        let lhs = (fa - fb).abs() as f64;
        let rhs = l as f64 * a.distance(other) as f64 + tol((fa.abs().max(fb.abs())) as f64);
        prop_assert!(
            lhs <= rhs,
            "node {} (op {}, L = {}): f({}) = {}, f({}) = {}: slope {}",
            i,
            c.nodes[i as usize].op,
            l,
            a,
            fa,
            other,
            fb,
            lhs / a.distance(other) as f64
        );
    }
    Ok(())
}

/// Checks the root of `s`.
fn check(s: &Sdf, seed: u64) -> Result<(), TestCaseError> {
    let c = compile(s);
    let mut rng = Rng::new(seed);
    check_node(&c, c.root, c.bounds(), &mut rng)
}

/// Checks every node of `s`, each in its own frame around its own box.
fn check_all(s: &Sdf, seed: u64) -> Result<(), TestCaseError> {
    let c = compile(s);
    let mut rng = Rng::new(seed);
    for i in 0..c.nodes.len() as u32 {
        check_node(&c, i, c.nodes[i as usize].bounds(), &mut rng)?;
    }
    Ok(())
}

/// A primitive placed at random (any rotation, uniform scale).
fn placed() -> impl Strategy<Value = Sdf> {
    (shape(false), transform(true)).prop_map(|(s, t)| Sdf::Transform(t, Box::new(Sdf::Shape(s))))
}

fn children(lo: usize, hi: usize) -> impl Strategy<Value = Vec<Sdf>> {
    prop::collection::vec(placed(), lo..=hi)
}

/// A small random tree (two levels) to put under a unary operator.
fn small() -> BoxedStrategy<Sdf> {
    lipschitz_tree(2)
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn primitives(s in shape(false), seed in any::<u64>()) {
        check(&Sdf::Shape(s), seed)?;
    }

    #[test]
    fn union(cs in children(1, 4), seed in any::<u64>()) {
        check(&Sdf::Union(cs), seed)?;
    }

    #[test]
    fn intersect(cs in children(2, 3), seed in any::<u64>()) {
        check(&Sdf::Intersect(cs), seed)?;
    }

    #[test]
    fn subtract(cs in children(2, 3), seed in any::<u64>()) {
        check(&Sdf::Subtract(cs), seed)?;
    }

    #[test]
    fn xor(cs in children(2, 3), seed in any::<u64>()) {
        check(&Sdf::Xor(cs), seed)?;
    }

    #[test]
    fn smooth_union(k in 0.0f32..0.8, blend in blend(), cs in children(1, 5), seed in any::<u64>()) {
        check(&Sdf::SmoothUnion { k, blend, children: cs }, seed)?;
    }

    #[test]
    fn smooth_intersect(k in 0.0f32..0.8, blend in blend(), cs in children(2, 3), seed in any::<u64>()) {
        check(&Sdf::SmoothIntersect { k, blend, children: cs }, seed)?;
    }

    #[test]
    fn smooth_subtract(k in 0.0f32..0.8, blend in blend(), cs in children(2, 3), seed in any::<u64>()) {
        check(&Sdf::SmoothSubtract { k, blend, children: cs }, seed)?;
    }

    #[test]
    fn transform_uniform(t in transform(true), c in small(), seed in any::<u64>()) {
        check(&Sdf::Transform(t, Box::new(c)), seed)?;
    }

    #[test]
    fn transform_non_uniform(t in transform(false), c in small(), seed in any::<u64>()) {
        check(&Sdf::Transform(t, Box::new(c)), seed)?;
    }

    #[test]
    fn round(r in 0.0f32..0.5, c in small(), seed in any::<u64>()) {
        check(&Sdf::Round(r, Box::new(c)), seed)?;
    }

    #[test]
    fn onion(t in 0.01f32..0.3, c in small(), seed in any::<u64>()) {
        check(&Sdf::Onion(t, Box::new(c)), seed)?;
    }

    #[test]
    fn elongate(h in vec3(0.0, 1.5), c in small(), seed in any::<u64>()) {
        check(&Sdf::Elongate(h, Box::new(c)), seed)?;
    }

    #[test]
    fn mirror(m in prop::array::uniform3(any::<bool>()), c in small(), seed in any::<u64>()) {
        check(&Sdf::Mirror(m, Box::new(c)), seed)?;
    }

    #[test]
    fn repeat_infinite(c in placed(), mask in 1u8..8, room in 1.0f32..1.6, seed in any::<u64>()) {
        check(&make_repeat(c, mask, None, room), seed)?;
    }

    #[test]
    fn repeat_limited(
        c in placed(),
        mask in 1u8..8,
        n in prop::array::uniform3(1u32..5),
        room in 1.0f32..1.6,
        seed in any::<u64>(),
    ) {
        check(&make_repeat(c, mask, Some(n), room), seed)?;
    }

    /// Repeat of exact trees (see [`repeat_of_a_bound_child_is_lipschitz`] for bounds).
    #[test]
    fn repeat_of_exact_trees(
        c in small().prop_filter("exact", |c| compile(c).root_node().exactness() == Exactness::Exact),
        mask in 1u8..8,
        n in prop::option::of(prop::array::uniform3(1u32..4)),
        seed in any::<u64>(),
    ) {
        check(&make_repeat(c, mask, n, 1.2), seed)?;
    }

    #[test]
    fn twist(k in -3.0f32..3.0, c in placed(), seed in any::<u64>()) {
        check_warp(make_warp(c, k, true), seed)?;
    }

    #[test]
    fn bend(k in -3.0f32..3.0, c in placed(), seed in any::<u64>()) {
        check_warp(make_warp(c, k, false), seed)?;
    }
}

/// Twist and bend: the usual pairs, and pairs ten times farther from the
/// warp axis than the object reaches.
fn check_warp(s: Sdf, seed: u64) -> Result<(), TestCaseError> {
    check(&s, seed)?;
    let c = compile(&s);
    let r = c.root_node().bounds().extent().max_element().max(0.5);
    let mut rng = Rng::new(seed ^ 1);
    let far = Aabb::centered(Vec3::ZERO, Vec3::splat(10.0 * r));
    check_node(&c, c.root, far, &mut rng)
}

proptest! {
    #![proptest_config(config(192))]

    /// Every node of random trees up to six operators deep (repeating only
    /// exact children, see [`repeat_of_a_bound_child_is_lipschitz`]).
    #[test]
    fn random_trees(s in lipschitz_tree(6), seed in any::<u64>()) {
        check_all(&s, seed)?;
    }
}

/// Repeat evaluates the two nearest cells per axis, chosen relative to the
/// child's box centre. This case (a link under a non-uniform scale, placed
/// off-centre in its cell, a bound) jumped by ~0.5 when the cells were chosen
/// relative to the cell centre, because the nearer copy was skipped.
#[test]
fn repeat_of_a_bound_child_is_lipschitz() {
    let child = Sdf::Transform(
        Transform {
            translation: Vec3::new(0.54, 0.0, 0.0),
            rotation: Quat::from_xyzw(0.698, -0.391, -0.3825, -0.4623).normalize(),
            scale: Vec3::new(0.3, 0.625, 1.122),
        },
        Box::new(Sdf::Shape(Shape::Link(Link {
            half_length: 0.0,
            major: 0.2,
            minor: 0.01,
        }))),
    );
    let c = compile(&make_repeat(child, 1, None, 1.2));
    // Across the cell centre x = 0, far from the copies.
    let (a, b) = (Vec3::new(0.0026, -1.967, 4.48), Vec3::new(-0.0058, -1.9674, 4.4854));
    let (fa, fb) = (dist(&c, a), dist(&c, b));
    assert!(
        (fa - fb).abs() <= c.lipschitz() * a.distance(b) + 1e-4 * fa.abs().max(1.0),
        "f({a}) = {fa}, f({b}) = {fb}"
    );
}
