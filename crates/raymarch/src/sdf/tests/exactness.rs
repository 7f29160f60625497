//! Every primitive against an independently computed distance (see
//! [`super::truth`]), at thousands of random points with random parameters.
//!
//! Tolerance: `1e-4 · max(1, |d|)` plus the chord error of the ground truth
//! where it samples an arc (`R·(1 − cos(π/2048))`, about `1.2e-6·R`). The sign
//! is checked wherever the true distance exceeds `1e-4` plus that error.

use super::truth::{self, Region};
use super::*;
use glam::{DVec2, DVec3};

/// Points per case.
const POINTS: usize = 64;

/// Cases per primitive.
const CASES: u32 = 256;

/// What the ground truth promises about the primitive.
#[derive(Clone, Copy, PartialEq)]
enum Kind {
    /// Signed and exact.
    Exact,
    /// Unsigned and exact.
    Unsigned,
}

/// Checks `shape` against `truth` (with chord error `err`) at the points of `seed`.
fn check(shape: Shape, seed: u64, kind: Kind, err: f64, truth: impl Fn(DVec3) -> f64) -> Result<(), TestCaseError> {
    prop_assert!(shape.validate().is_ok(), "{shape:?}");
    let compiled = compile(&Sdf::Shape(shape));
    let mut rng = Rng::new(seed);
    for (i, p) in sample_points(&mut rng, shape.bounds(), POINTS).into_iter().enumerate() {
        let f = shape.distance(p);
        let t = truth(p.as_dvec3());
        prop_assert!(!f.is_nan(), "{shape:?} at {p}: NaN");
        let e = (f as f64 - t).abs();
        prop_assert!(
            e <= tol(t) + err,
            "{shape:?} at {p}: got {f}, true distance {t} (error {e:e})"
        );
        if kind == Kind::Unsigned {
            prop_assert!(f >= 0.0, "{shape:?} at {p}: unsigned distance {f} < 0");
        } else if t.abs() > 1e-4 + err {
            prop_assert_eq!(f < 0.0, t < 0.0, "{:?} at {}: sign of {} vs {}", shape, p, f, t);
        }
        if i < 4 {
            prop_assert_eq!(dist(&compiled, p).to_bits(), f.to_bits());
        }
    }
    Ok(())
}

fn d(v: f32) -> f64 {
    v as f64
}

fn dv(v: Vec3) -> DVec3 {
    v.as_dvec3()
}

proptest! {
    #![proptest_config(config(CASES))]

    #[test]
    fn plane(s in params::plane(), seed in any::<u64>()) {
        let n = dv(s.normal).normalize();
        check(Shape::Plane(s), seed, Kind::Exact, 0.0, |p| p.dot(n) - d(s.offset))?;
    }

    #[test]
    fn sphere(s in params::sphere(), seed in any::<u64>()) {
        let sec = truth::sphere_section(d(s.radius));
        check(Shape::Sphere(s), seed, Kind::Exact, sec.error, |p| sec.revolved(p))?;
    }

    #[test]
    fn cuboid(s in params::cuboid(), seed in any::<u64>()) {
        let poly = truth::box_polyhedron(DVec3::ZERO, dv(s.half_size));
        check(Shape::Box(s), seed, Kind::Exact, 0.0, |p| poly.signed_distance(p))?;
    }

    #[test]
    fn round_box(s in params::round_box(), seed in any::<u64>()) {
        // Minkowski sum of the inner box and a ball: exact on both sides for a convex core.
        let r = d(s.radius);
        let core = truth::box_polyhedron(DVec3::ZERO, dv(s.half_size) - DVec3::splat(r));
        check(Shape::RoundBox(s), seed, Kind::Exact, 0.0, |p| core.signed_distance(p) - r)?;
    }

    #[test]
    fn box_frame_outside_and_sign(s in params::box_frame(), seed in any::<u64>()) {
        // Exact outside; inside, a bound: |f| never exceeds the true depth.
        let shape = Shape::BoxFrame(s);
        let (b, e) = (dv(s.half_size), d(s.thickness));
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, shape.bounds(), POINTS) {
            let f = shape.distance(p);
            let t = truth::box_frame_distance(dv(p), b, e);
            prop_assert!(!f.is_nan());
            if t >= 0.0 {
                prop_assert!((d(f) - t).abs() <= tol(t), "{s:?} at {p}: got {f}, true {t}");
            } else {
                prop_assert!(-d(f) <= -t + tol(t), "{s:?} at {p}: got {f}, true {t}");
            }
            if t.abs() > 1e-4 {
                prop_assert_eq!(f < 0.0, t < 0.0, "{:?} at {}: {} vs {}", s, p, f, t);
            }
        }
    }

    #[test]
    fn torus(s in params::torus(), seed in any::<u64>()) {
        let sec = truth::torus_section(d(s.major), d(s.minor));
        check(Shape::Torus(s), seed, Kind::Exact, sec.error, |p| sec.revolved(p))?;
    }

    #[test]
    fn capped_torus(s in params::capped_torus(), seed in any::<u64>()) {
        let curve = truth::capped_torus_curve(d(s.major), d(s.angle).to_radians());
        let r = d(s.minor);
        check(Shape::CappedTorus(s), seed, Kind::Exact, curve.error, |p| curve.distance(p) - r)?;
    }

    #[test]
    fn link(s in params::link(), seed in any::<u64>()) {
        let curve = truth::link_curve(d(s.half_length), d(s.major));
        let r = d(s.minor);
        check(Shape::Link(s), seed, Kind::Exact, curve.error, |p| curve.distance(p) - r)?;
    }

    #[test]
    fn cylinder(s in params::cylinder(), seed in any::<u64>()) {
        let sec = truth::rect_section(d(s.radius), d(s.half_height));
        check(Shape::Cylinder(s), seed, Kind::Exact, 0.0, |p| sec.revolved(p))?;
    }

    #[test]
    fn infinite_cylinder(s in params::infinite_cylinder(), seed in any::<u64>()) {
        // A rectangle far longer than the sampled region.
        let sec = truth::rect_section(d(s.radius), 1e5);
        check(Shape::InfiniteCylinder(s), seed, Kind::Exact, 0.0, |p| sec.revolved(p))?;
    }

    #[test]
    fn capsule(s in params::capsule(), seed in any::<u64>()) {
        let curve = truth::Curve { pts: vec![dv(s.a), dv(s.b)], closed: false, error: 0.0 };
        let r = d(s.radius);
        check(Shape::Capsule(s), seed, Kind::Exact, 0.0, |p| curve.distance(p) - r)?;
    }

    #[test]
    fn capsule_along_y(y1 in -1.5f32..1.5, len in 0.01f32..2.0, r in 0.05f32..1.0, seed in any::<u64>()) {
        // The same shape as a solid of revolution: the hull of two discs.
        let y2 = y1 + len;
        let s = Capsule { a: Vec3::new(0.0, y1, 0.0), b: Vec3::new(0.0, y2, 0.0), radius: r };
        let sec = truth::two_disc_hull_section(d(y1), d(r), d(y2), d(r));
        check(Shape::Capsule(s), seed, Kind::Exact, sec.error, |p| sec.revolved(p))?;
    }

    #[test]
    fn capped_cone(s in params::capped_cone(), seed in any::<u64>()) {
        let sec = truth::frustum_section(d(s.half_height), d(s.bottom_radius), d(s.top_radius));
        check(Shape::CappedCone(s), seed, Kind::Exact, 0.0, |p| sec.revolved(p))?;
    }

    #[test]
    fn round_cone(s in params::round_cone(), seed in any::<u64>()) {
        let sec = truth::two_disc_hull_section(0.0, d(s.bottom_radius), d(s.height), d(s.top_radius));
        check(Shape::RoundCone(s), seed, Kind::Exact, sec.error, |p| sec.revolved(p))?;
    }

    #[test]
    fn pyramid(s in params::pyramid(), seed in any::<u64>()) {
        let poly = truth::pyramid_polyhedron(d(s.base), d(s.height));
        check(Shape::Pyramid(s), seed, Kind::Exact, 0.0, |p| poly.signed_distance(p))?;
    }

    #[test]
    fn octahedron(s in params::octahedron(), seed in any::<u64>()) {
        let poly = truth::octahedron_polyhedron(d(s.size));
        check(Shape::Octahedron(s), seed, Kind::Exact, 0.0, |p| poly.signed_distance(p))?;
    }

    #[test]
    fn hex_prism(s in params::hex_prism(), seed in any::<u64>()) {
        let poly = truth::prism_polyhedron(&truth::hexagon(d(s.radius)), d(s.half_length));
        check(Shape::HexPrism(s), seed, Kind::Exact, 0.0, |p| poly.signed_distance(p))?;
    }

    #[test]
    fn tri_prism(s in params::tri_prism(), seed in any::<u64>()) {
        let poly = truth::prism_polyhedron(&truth::equilateral_triangle(d(s.half_side)), d(s.half_length));
        check(Shape::TriPrism(s), seed, Kind::Exact, 0.0, |p| poly.signed_distance(p))?;
    }

    #[test]
    fn triangle(s in super::triangle(), seed in any::<u64>()) {
        let (a, b, c) = (dv(s.a), dv(s.b), dv(s.c));
        check(Shape::Triangle(s), seed, Kind::Unsigned, 0.0, |p| truth::triangle_distance(p, a, b, c))?;
    }

    #[test]
    fn quad(s in convex_quad(), seed in any::<u64>()) {
        let (a, b, c, e) = (dv(s.a), dv(s.b), dv(s.c), dv(s.d));
        // The quad is planar only to f32 precision: allow the off-plane gap of c.
        let n = (b - a).cross(e - a).normalize();
        let off = n.dot(c - a).abs();
        check(Shape::Quad(s), seed, Kind::Unsigned, off, |p| {
            truth::triangle_distance(p, a, b, c).min(truth::triangle_distance(p, a, c, e))
        })?;
    }

    #[test]
    fn cut_sphere(s in params::cut_sphere(), seed in any::<u64>()) {
        let sec = truth::cut_disc_section(d(s.radius), d(s.cut));
        check(Shape::CutSphere(s), seed, Kind::Exact, sec.error, |p| sec.revolved(p))?;
    }

    #[test]
    fn vesica(s in params::vesica(), seed in any::<u64>()) {
        // In the frame of the segment the lens is a solid of revolution about its axis.
        let (a, b) = (dv(s.a), dv(s.b));
        let (c, v) = (0.5 * (a + b), (b - a).normalize());
        let sec = truth::lens_section(0.5 * a.distance(b), d(s.width));
        check(Shape::Vesica(s), seed, Kind::Exact, sec.error, |p| {
            let y = (p - c).dot(v);
            sec.signed_distance(DVec2::new((p - c - y * v).length(), y))
        })?;
    }

    #[test]
    fn ellipsoid_is_a_bound(s in params::ellipsoid(), seed in any::<u64>()) {
        // A bound: the right sign, never more than the true distance, never NaN.
        let shape = Shape::Ellipsoid(s);
        prop_assert_eq!(shape.exactness(), crate::sdf::Exactness::Bound);
        let r = dv(s.radii);
        let mut rng = Rng::new(seed);
        let mut pts = sample_points(&mut rng, shape.bounds(), POINTS);
        // Points near the centre, where the bound is most easily wrong.
        for _ in 0..16 {
            let q = rng.unit() * rng.range(0.0, 0.2) * s.radii;
            pts.push(q);
        }
        pts.push(Vec3::ZERO);
        for p in pts {
            let f = shape.distance(p);
            let t = truth::ellipsoid_distance(dv(p), r);
            prop_assert!(!f.is_nan(), "{s:?} at {p}: NaN");
            prop_assert!(d(f).abs() <= t.abs() + tol(t), "{s:?} at {p}: |{f}| > true distance {t}");
            if t.abs() > 1e-4 {
                prop_assert_eq!(f < 0.0, t < 0.0, "{:?} at {}: {} vs {}", s, p, f, t);
            }
        }
    }
}

proptest! {
    #![proptest_config(config(64))]

    /// `box_frame` is exact outside, but where two or three bars overlap (the
    /// corner cubes) the minimum of the bars' distances is only a bound inside:
    /// e.g. half_size 1, thickness 0.1, at (0.85, 0.85, 0.85) it gives -0.05
    /// while the true depth is 0.0707. So it is tagged a bound, and this test
    /// documents that it is not exact inside.
    #[test]
    fn box_frame_is_a_bound_inside(s in params::box_frame(), seed in any::<u64>()) {
        let shape = Shape::BoxFrame(s);
        prop_assert_eq!(shape.exactness(), crate::sdf::Exactness::Bound);
        let (b, e) = (dv(s.half_size), d(s.thickness));
        let mut rng = Rng::new(seed);
        for p in sample_points(&mut rng, shape.bounds(), POINTS) {
            let (f, t) = (shape.distance(p), truth::box_frame_distance(dv(p), b, e));
            prop_assert!(d(f).abs() <= t.abs() + tol(t), "{s:?} at {p}: |{f}| > true distance {t}");
            if t.abs() > 1e-4 {
                prop_assert_eq!(f < 0.0, t < 0.0, "{:?} at {}: {} vs {}", s, p, f, t);
            }
        }
    }
}

/// The ground truth itself, on cases worked by hand.
#[test]
fn truth_by_hand() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-6;
    // Box frame corner cube: the nearest outside point is the inner edge.
    let t = truth::box_frame_distance(DVec3::splat(0.85), DVec3::ONE, 0.1);
    assert!(close(t, -(0.05f64.hypot(0.05))), "{t}");
    // Unit cube.
    let cube = truth::box_polyhedron(DVec3::ZERO, DVec3::ONE);
    assert!(close(cube.signed_distance(DVec3::new(2.0, 2.0, 0.0)), 2f64.sqrt()));
    assert!(close(cube.signed_distance(DVec3::new(0.5, 0.0, 0.0)), -0.5));
    // Sphere section, revolved.
    let s = truth::sphere_section(1.0);
    assert!((s.revolved(DVec3::new(0.0, 0.0, 3.0)) - 2.0).abs() < 1e-5);
    assert!((s.revolved(DVec3::new(0.1, 0.2, 0.0)) + 1.0 - 0.05f64.sqrt()).abs() < 1e-5);
    // Cut disc: above the cut, on the axis.
    let c = truth::cut_disc_section(1.0, 0.5);
    assert!(close(c.revolved(DVec3::new(0.0, 0.75, 0.0)), 0.25));
    assert!(close(c.revolved(DVec3::new(0.0, 0.25, 0.0)), -0.25));
    // Ellipsoid: on an axis the distance is the gap to the semi-axis.
    let r = DVec3::new(1.0, 2.0, 3.0);
    assert!(close(truth::ellipsoid_distance(DVec3::new(0.0, 0.0, 5.0), r), 2.0));
    assert!(close(truth::ellipsoid_distance(DVec3::new(0.3, 0.0, 0.0), r), -0.7));
    // Triangle: above the face, beyond a vertex.
    let (a, b, cc) = (DVec3::ZERO, DVec3::X, DVec3::Y);
    assert!(close(
        truth::triangle_distance(DVec3::new(0.2, 0.2, 1.0), a, b, cc),
        1.0
    ));
    assert!(close(
        truth::triangle_distance(DVec3::new(2.0, 0.0, 0.0), a, b, cc),
        1.0
    ));
    // Convex hull of two discs: a capsule section.
    let h = truth::two_disc_hull_section(0.0, 0.5, 1.0, 0.5);
    assert!((h.signed_distance(DVec2::new(1.0, 0.5)) - 0.5).abs() < 1e-5);
    let _: &Region = &h;
}
