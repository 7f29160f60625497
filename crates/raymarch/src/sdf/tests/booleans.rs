//! Boolean semantics: the sign of union, intersection, subtraction and xor
//! of random spheres and boxes matches the set definitions at random points.
//! Points within 1e-4 of any child's surface are skipped.

use super::*;

/// Points per case.
const POINTS: usize = 128;

/// A sphere or a box, moved and turned at random.
fn solid() -> impl Strategy<Value = Sdf> {
    let s = prop_oneof![
        params::sphere().prop_map(Shape::Sphere),
        params::cuboid().prop_map(Shape::Box),
    ];
    (s, vec3(-1.0, 1.0), rotation()).prop_map(|(s, t, q)| {
        Sdf::Transform(
            Transform {
                translation: t,
                rotation: q,
                scale: Vec3::ONE,
            },
            Box::new(Sdf::Shape(s)),
        )
    })
}

#[derive(Clone, Copy, Debug)]
enum Op {
    Union,
    Intersect,
    Subtract,
    Xor,
}

/// Builds the operator node over `cs`.
fn build(op: Op, cs: Vec<Sdf>) -> Sdf {
    match op {
        Op::Union => Sdf::Union(cs),
        Op::Intersect => Sdf::Intersect(cs),
        Op::Subtract => Sdf::Subtract(cs),
        Op::Xor => Sdf::Xor(cs),
    }
}

/// The set definition, from the children's insides.
fn inside(op: Op, ins: &[bool]) -> bool {
    match op {
        Op::Union => ins.iter().any(|&b| b),
        Op::Intersect => ins.iter().all(|&b| b),
        Op::Subtract => ins[0] && !ins[1..].iter().any(|&b| b),
        // Folded left: inside an odd number of the children.
        Op::Xor => ins.iter().filter(|&&b| b).count() % 2 == 1,
    }
}

fn op() -> impl Strategy<Value = Op> {
    prop_oneof![Just(Op::Union), Just(Op::Intersect), Just(Op::Subtract), Just(Op::Xor)]
}

proptest! {
    #![proptest_config(config(512))]

    #[test]
    fn classification_matches_the_set_definitions(
        op in op(),
        cs in prop::collection::vec(solid(), 2..=4),
        seed in any::<u64>(),
    ) {
        let kids: Vec<CompiledSdf> = cs.iter().map(compile).collect();
        let whole = compile(&build(op, cs));
        let b = kids.iter().fold(Aabb::EMPTY, |b, k| b.union(k.bounds()));
        let mut rng = Rng::new(seed);
        let mut checked = 0;
        for p in sample_points(&mut rng, b, POINTS) {
            let ds: Vec<f32> = kids.iter().map(|k| dist(k, p)).collect();
            if ds.iter().any(|d| d.abs() < 1e-4) {
                continue;
            }
            let ins: Vec<bool> = ds.iter().map(|&d| d < 0.0).collect();
            let f = dist(&whole, p);
            prop_assert_eq!(f < 0.0, inside(op, &ins), "{:?} at {}: f = {}, children {:?}", op, p, f, ds);
            // Hard booleans pick one child's value (or its negation).
            prop_assert!(ds.iter().any(|&d| f == d || f == -d), "{:?} at {}: {} is no child's value {:?}", op, p, f, ds);
            checked += 1;
        }
        prop_assert!(checked > POINTS / 2);
    }

    /// Away from where the children meet, smooth booleans classify like
    /// hard ones: where the operands (the children's values, the cutters'
    /// negated for a subtraction) are pairwise more than the blend's reach
    /// apart, the sign is the set definition.
    #[test]
    fn smooth_booleans_classify_like_hard_ones_away_from_the_blend(
        op in prop_oneof![Just(Op::Union), Just(Op::Intersect), Just(Op::Subtract)],
        k in 0.01f32..0.3,
        blend in blend(),
        cs in prop::collection::vec(solid(), 2..=3),
        seed in any::<u64>(),
    ) {
        let kids: Vec<CompiledSdf> = cs.iter().map(compile).collect();
        let whole = compile(&match op {
            Op::Union => Sdf::SmoothUnion { k, blend, children: cs },
            Op::Intersect => Sdf::SmoothIntersect { k, blend, children: cs },
            _ => Sdf::SmoothSubtract { k, blend, children: cs },
        });
        let reach = blend.support() * k;
        let b = kids.iter().fold(Aabb::EMPTY, |b, k| b.union(k.bounds()));
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, b, POINTS) {
            let ds: Vec<f32> = kids.iter().map(|k| dist(k, p)).collect();
            let operands: Vec<f32> = match op {
                Op::Subtract => std::iter::once(ds[0]).chain(ds[1..].iter().map(|d| -d)).collect(),
                _ => ds.clone(),
            };
            let apart = operands
                .iter()
                .enumerate()
                .all(|(i, a)| operands[i + 1..].iter().all(|b| (a - b).abs() > reach));
            if !apart || ds.iter().any(|d| d.abs() < 1e-4) {
                continue;
            }
            let ins: Vec<bool> = ds.iter().map(|&d| d < 0.0).collect();
            let f = dist(&whole, p);
            prop_assert_eq!(f < 0.0, inside(op, &ins), "{:?} at {}: f = {}, children {:?}", op, p, f, ds);
        }
    }
}

/// Cases worked by hand: two unit spheres at x = ±0.5.
#[test]
fn two_spheres_by_hand() {
    let a = Sdf::sphere(1.0).translate(Vec3::new(-0.5, 0.0, 0.0));
    let b = Sdf::sphere(1.0).translate(Vec3::new(0.5, 0.0, 0.0));
    let at = |s: Sdf, x: f32| dist(&compile(&s), Vec3::new(x, 0.0, 0.0));
    let pair = || vec![a.clone(), b.clone()];
    // In both (x = 0), in a only (x = -1), in neither (x = 2).
    assert!(at(Sdf::Union(pair()), 0.0) < 0.0);
    assert!(at(Sdf::Intersect(pair()), 0.0) < 0.0);
    assert!(at(Sdf::Intersect(pair()), -1.0) > 0.0);
    assert!(at(Sdf::Subtract(pair()), -1.0) < 0.0);
    assert!(at(Sdf::Subtract(pair()), 0.0) > 0.0);
    assert!(at(Sdf::Xor(pair()), 0.0) > 0.0);
    assert!(at(Sdf::Xor(pair()), -1.0) < 0.0);
    assert!(at(Sdf::Xor(pair()), 2.0) > 0.0);
    // Exact values on the axis.
    assert!((at(Sdf::Union(pair()), 2.0) - 0.5).abs() < 1e-6);
    assert!((at(Sdf::Subtract(pair()), -1.0) + 0.5).abs() < 1e-6);
}
