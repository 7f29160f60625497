//! Transforms: a moved, turned and uniformly scaled sphere is exactly the
//! sphere at the moved centre with the scaled radius (to `1e-5·max(1, |d|)`),
//! and for random trees a transform evaluates the child at `T⁻¹·p`, scaled by
//! the (smallest) scale factor (to `1e-4·max(1, |d|)`, with `T⁻¹` computed
//! independently, in f64, from the inverse of the 4×4 matrix).

use super::truth;
use super::*;
use glam::{DMat4, DQuat};

const POINTS: usize = 128;

/// `T⁻¹·p` through the f64 inverse of the matrix of `t`.
fn inverse_apply(t: &Transform, p: Vec3) -> Vec3 {
    let m = DMat4::from_scale_rotation_translation(
        t.scale.as_dvec3(),
        DQuat::from_xyzw(
            t.rotation.x as f64,
            t.rotation.y as f64,
            t.rotation.z as f64,
            t.rotation.w as f64,
        )
        .normalize(),
        t.translation.as_dvec3(),
    );
    m.inverse().transform_point3(p.as_dvec3()).as_vec3()
}

proptest! {
    #![proptest_config(config(256))]

    /// The evaluator's rotation on plain floats is glam's `Quat * Vec3`,
    /// bit for bit (the field's values stay what they were, on every path).
    #[test]
    fn rotate_is_glam_bit_for_bit(q in rotation(), v in vec3(-100.0, 100.0)) {
        let got = crate::sdf::transform::rotate(q.to_array(), v);
        let want = q * v;
        prop_assert_eq!(got.to_array().map(f32::to_bits), want.to_array().map(f32::to_bits), "{} vs {}", got, want);
        let inv = q.inverse();
        let got = crate::sdf::transform::rotate(inv.to_array(), v);
        prop_assert_eq!(got.to_array().map(f32::to_bits), (inv * v).to_array().map(f32::to_bits));
    }

    #[test]
    fn transformed_sphere_is_the_moved_sphere(
        r in 0.1f32..2.0,
        t in transform(true),
        nested in any::<bool>(),
        seed in any::<u64>(),
    ) {
        let s = t.scale.x;
        let sphere = Sdf::sphere(r);
        let tree = if nested {
            // The same placement as three nodes: scale, then rotate, then translate.
            sphere.scale(t.scale).rotate(t.rotation).translate(t.translation)
        } else {
            Sdf::Transform(t, Box::new(sphere))
        };
        let c = compile(&tree);
        prop_assert_eq!(c.root_node().exactness(), crate::sdf::Exactness::Exact);
        let centre = t.translation.as_dvec3();
        let radius = (s * r) as f64;
        let mut rng = Rng::new(seed);
        let mut pts = sample_points(&mut rng, c.bounds(), POINTS);
        // And points on the moved surface itself.
        for _ in 0..32 {
            pts.push(t.translation + rng.unit() * (s * r));
        }
        for p in pts {
            let want = (p.as_dvec3() - centre).length() - radius;
            let got = dist(&c, p) as f64;
            prop_assert!((got - want).abs() <= 1e-5 * want.abs().max(1.0), "at {}: {} vs {}", p, got, want);
        }
        // The box is the moved sphere's box, within rotation round-off.
        let want_box = Aabb::centered(t.translation, Vec3::splat(s * r));
        prop_assert!(c.bounds().inflate(1e-4).contains_box(&want_box), "{:?} vs {:?}", c.bounds(), want_box);
    }

    #[test]
    fn uniform_transform_of_a_tree_is_the_tree_at_the_inverse_point(
        t in transform(true),
        child in tree(4),
        seed in any::<u64>(),
    ) {
        let whole = compile(&Sdf::Transform(t, Box::new(child.clone())));
        let inner = compile(&child);
        let s = t.scale.x;
        let l = inner.lipschitz() as f64;
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, whole.bounds(), POINTS) {
            let got = dist(&whole, p) as f64;
            let want = (dist(&inner, inverse_apply(&t, p)) * s) as f64;
            if got.is_infinite() && got == want {
                continue;
            }
            prop_assert!((got - want).abs() <= l * tol(want), "at {}: {} vs {}", p, got, want);
        }
        // Exactness survives a uniform scale.
        prop_assert_eq!(whole.root_node().exactness(), inner.root_node().exactness());
    }

    #[test]
    fn non_uniform_transform_scales_by_the_smallest_factor(
        t in transform(false),
        child in tree(3),
        seed in any::<u64>(),
    ) {
        let whole = compile(&Sdf::Transform(t, Box::new(child.clone())));
        let inner = compile(&child);
        let s = t.scale.min_element();
        let l = inner.lipschitz() as f64;
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, whole.bounds(), POINTS) {
            let got = dist(&whole, p) as f64;
            let want = (dist(&inner, inverse_apply(&t, p)) * s) as f64;
            if got.is_infinite() && got == want {
                continue;
            }
            prop_assert!((got - want).abs() <= l * tol(want), "at {}: {} vs {}", p, got, want);
        }
    }

    /// A sphere scaled per axis is an ellipsoid: the value must be a bound of
    /// the true distance to it, with the right sign.
    #[test]
    fn non_uniformly_scaled_sphere_is_a_bound_of_the_ellipsoid(
        radii in vec3(0.2, 2.0),
        q in rotation(),
        seed in any::<u64>(),
    ) {
        let t = Transform { translation: Vec3::ZERO, rotation: q, scale: radii };
        let c = compile(&Sdf::Transform(t, Box::new(Sdf::sphere(1.0))));
        prop_assert_eq!(c.root_node().exactness(), crate::sdf::Exactness::Bound);
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, c.bounds(), POINTS) {
            let local = (q.inverse() * p).as_dvec3();
            let want = truth::ellipsoid_distance(local, radii.as_dvec3());
            let got = dist(&c, p) as f64;
            prop_assert!(got.abs() <= want.abs() + tol(want), "at {}: |{}| > {}", p, got, want);
            if want.abs() > 1e-4 {
                prop_assert_eq!(got < 0.0, want < 0.0, "at {}: {} vs {}", p, got, want);
            }
        }
    }

    /// Two nested transforms equal their composition (`Transform::then`)
    /// wherever it exists.
    #[test]
    fn nested_transforms_equal_their_composition(
        inner_t in any_transform(),
        outer_t in any_transform(),
        child in tree(2),
        seed in any::<u64>(),
    ) {
        let Some(both) = inner_t.then(&outer_t) else {
            return Ok(());
        };
        let nested = compile(&Sdf::Transform(outer_t, Box::new(Sdf::Transform(inner_t, Box::new(child.clone())))));
        let single = compile(&Sdf::Transform(both, Box::new(child)));
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, nested.bounds(), 32) {
            let (a, b) = (dist(&nested, p), dist(&single, p));
            if a.is_infinite() && a == b {
                continue;
            }
            // The same zero set; values differ only where a scale is non-uniform
            // (each node rescales by its own smallest factor).
            if inner_t.is_uniform() && outer_t.is_uniform() {
                prop_assert!((a - b).abs() as f64 <= tol(a as f64), "at {}: {} vs {}", p, a, b);
            } else if a.abs() > 1e-3 && b.abs() > 1e-3 {
                prop_assert_eq!(a < 0.0, b < 0.0, "at {}: {} vs {}", p, a, b);
            }
        }
    }
}
