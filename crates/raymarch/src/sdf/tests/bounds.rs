//! Bounding boxes: every point where a node's value is ≤ 0 (≤ 1e-4 for
//! unsigned nodes) lies in that node's box, grown by `1e-4 · max(1, |p|)` for
//! float error. Checked for every primitive, every operator and every node of
//! random trees up to six operators deep, each node in its own frame, at
//! points uniform in and around its box and at points pulled onto its surface.

use super::*;
use crate::compile::flag;
use crate::op;

/// Uniform points per node.
const UNIFORM: usize = 96;
/// Points pulled to the surface per node.
const SURFACE: usize = 32;

/// `p` moved towards the zero set of node `i` by a few Newton steps along
/// the numerical gradient.
fn pull_to_surface(c: &CompiledSdf, i: u32, mut p: Vec3) -> Vec3 {
    let h = 1e-3;
    for _ in 0..5 {
        let f = node_dist(c, i, p);
        if !f.is_finite() || f.abs() < 1e-6 {
            break;
        }
        let g = Vec3::new(
            node_dist(c, i, p + Vec3::X * h) - node_dist(c, i, p - Vec3::X * h),
            node_dist(c, i, p + Vec3::Y * h) - node_dist(c, i, p - Vec3::Y * h),
            node_dist(c, i, p + Vec3::Z * h) - node_dist(c, i, p - Vec3::Z * h),
        ) / (2.0 * h);
        let g2 = g.length_squared();
        if !(g2 > 1e-8) {
            break;
        }
        p -= g * (f / g2);
    }
    p
}

/// Checks that node `i`'s zero set lies in its box.
fn check_node(c: &CompiledSdf, i: u32, rng: &mut Rng) -> Result<(), TestCaseError> {
    let n = &c.nodes[i as usize];
    let b = n.bounds();
    let unsigned = n.flags & flag::UNSIGNED != 0;
    let level = if unsigned { 1e-4 } else { 0.0 };
    // A twist or bend divides its child by its Lipschitz compensation L and
    // distorts distances by up to L: the level's points lie up to level·L²
    // from the surface.
    let warp = if n.op == op::TWIST || n.op == op::BEND {
        n.params[2]
    } else {
        1.0
    };
    let region = finite(b, 4.0);
    let mut pts = sample_points(rng, b, UNIFORM);
    for _ in 0..SURFACE {
        let start = rng.in_box(enlarge(region, 0.5, 0.3));
        let p = pull_to_surface(c, i, start);
        pts.push(p);
        // Just inside and just outside the surface point.
        pts.push(p + rng.unit() * 1e-3);
    }
    for p in pts {
        if !p.is_finite() {
            continue;
        }
        let f = node_dist(c, i, p);
        prop_assert!(!f.is_nan(), "node {} (op {}) is NaN at {}", i, n.op, p);
        if f <= level {
            let slack = 1e-4 * p.abs().max_element().max(1.0) + level * warp * warp;
            prop_assert!(
                b.inflate(slack).contains(p),
                "node {} (op {}): f({}) = {} but the box is {:?}",
                i,
                n.op,
                p,
                f,
                b
            );
        }
    }
    Ok(())
}

/// Checks every node of `s`.
fn check(s: &Sdf, seed: u64) -> Result<(), TestCaseError> {
    let c = compile(s);
    let mut rng = Rng::new(seed);
    for i in 0..c.nodes.len() as u32 {
        check_node(&c, i, &mut rng)?;
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn primitives(s in shape(false), seed in any::<u64>()) {
        check(&Sdf::Shape(s), seed)?;
    }

    /// One operator of each kind over random primitives.
    #[test]
    fn operators(s in operator(shape(false).prop_map(Sdf::Shape).boxed()), seed in any::<u64>()) {
        check(&s, seed)?;
    }
}

proptest! {
    #![proptest_config(config(256))]

    #[test]
    fn random_trees(s in tree(6), seed in any::<u64>()) {
        check(&s, seed)?;
    }

    /// Smooth unions of n equal children, at a point more than k outside
    /// their box: each blend of the n-ary fold lowers the value there again
    /// (in all by up to 4k for the quadratic blend, 6k for the cubic), so the
    /// point can be inside, and then the union's box must hold it.
    #[test]
    fn smooth_union_of_many_equal_children(
        k in 0.05f32..0.5,
        blend in blend(),
        n in 2usize..30,
        r in 0.2f32..2.0,
        gap in 1.0f32..3.0,
        seed in any::<u64>(),
    ) {
        let child = Sdf::sphere(r).translate(Vec3::X * (r + gap * k));
        let s = Sdf::SmoothUnion { k, blend, children: vec![child; n] };
        check(&s, seed)?;
        let c = compile(&s);
        if dist(&c, Vec3::ZERO) <= 0.0 {
            prop_assert!(c.bounds().contains(Vec3::ZERO), "{:?}", c.bounds());
        }
    }
}

/// A plane whose normal is almost, but not exactly, an axis is not bounded
/// on that axis: far along the tilt it crosses the axis-aligned cap.
#[test]
fn nearly_axis_aligned_plane() {
    for tilt in [1e-4f32, 1e-3, 1e-6] {
        for sign in [1.0f32, -1.0] {
            let n = Vec3::new(tilt, sign, 0.0);
            let s = Sdf::plane(n, 0.5);
            let c = compile(&s);
            let p = Vec3::new(-1.0 / tilt, sign * 0.9, 0.0);
            let f = dist(&c, p);
            if f <= 0.0 {
                assert!(
                    c.bounds().contains(p),
                    "tilt {tilt}: f({p}) = {f}, box {:?}",
                    c.bounds()
                );
            }
        }
    }
}

/// Rounding or shelling a node whose value is only a bound (a twist, a
/// non-uniform scale) must not reach beyond its box grown by the radius.
#[test]
fn round_and_onion_of_bounds() {
    let warped = Sdf::Twist(3.0, Box::new(Sdf::cuboid(Vec3::new(1.0, 0.2, 1.0))));
    let squashed = Sdf::sphere(1.0).scale(Vec3::new(1.0, 8.0, 1.0));
    for child in [warped, squashed] {
        for s in [child.clone().round(0.3), child.clone().onion(0.3)] {
            let c = compile(&s);
            let mut rng = Rng::new(7);
            for _ in 0..20000 {
                let p = rng.in_box(enlarge(c.bounds(), 1.0, 1.0));
                if dist(&c, p) <= 0.0 {
                    assert!(
                        c.bounds().inflate(1e-4).contains(p),
                        "{s:?} at {p}: box {:?}",
                        c.bounds()
                    );
                }
            }
        }
    }
}
