//! Validation: bad parameters give a [`CompileError`] whose path names the
//! field (`sphere.radius`, `union[1].box.half_size`), never a NaN distance;
//! valid parameters at their edges never give NaN.

use super::*;
use crate::compile::CompileError;
use crate::node_path::{display, Seg};
const INFINITY: f32 = f32::INFINITY;
const NAN: f32 = f32::NAN;

/// The compile error of `s`, which must fail.
fn error(s: &Sdf) -> CompileError {
    match CompiledSdf::new(s) {
        Ok(_) => panic!("{s:?} compiled"),
        Err(e) => e,
    }
}

/// Asserts that `s` fails with exactly `path`.
fn fails_at(s: Sdf, path: &str) {
    let e = error(&s);
    // Compile paths start at the root.
    assert_eq!(display(&e.path), format!("root.{path}"), "{s:?}: {e}");
    assert!(!e.message.is_empty());
}

/// A value that is not allowed in any field.
trait Bad: Sized {
    fn bad() -> [Self; 3];
}

impl Bad for f32 {
    fn bad() -> [f32; 3] {
        [NAN, INFINITY, -INFINITY]
    }
}

impl Bad for Vec3 {
    fn bad() -> [Vec3; 3] {
        [
            Vec3::new(0.5, NAN, 0.5),
            Vec3::new(INFINITY, 0.5, 0.5),
            Vec3::new(0.5, 0.5, -INFINITY),
        ]
    }
}

/// For each listed field of the valid `$base`, every bad value must fail at
/// `<shape key>.<field>`.
macro_rules! every_field_bad {
    ($variant:ident, $base:expr, [$($field:ident),+]) => {{
        let base = $base;
        assert!(Shape::$variant(base).validate().is_ok(), "{:?}", base);
        $(
            for v in Bad::bad() {
                let mut s = base;
                s.$field = v;
                let shape = Shape::$variant(s);
                fails_at(Sdf::Shape(shape), &format!("{}.{}", shape.key(), stringify!($field)));
            }
        )+
    }};
}

#[test]
fn non_finite_parameters_name_their_field() {
    let v = Vec3::new;
    every_field_bad!(
        Plane,
        Plane {
            normal: Vec3::Y,
            offset: 0.0
        },
        [normal, offset]
    );
    every_field_bad!(Sphere, Sphere { radius: 1.0 }, [radius]);
    every_field_bad!(Box, Cuboid { half_size: Vec3::ONE }, [half_size]);
    every_field_bad!(
        RoundBox,
        RoundBox {
            half_size: Vec3::ONE,
            radius: 0.1
        },
        [half_size, radius]
    );
    every_field_bad!(
        BoxFrame,
        BoxFrame {
            half_size: Vec3::ONE,
            thickness: 0.1
        },
        [half_size, thickness]
    );
    every_field_bad!(Torus, Torus { major: 1.0, minor: 0.2 }, [major, minor]);
    every_field_bad!(
        CappedTorus,
        CappedTorus {
            major: 1.0,
            minor: 0.2,
            angle: 90.0
        },
        [major, minor, angle]
    );
    every_field_bad!(
        Link,
        Link {
            half_length: 0.5,
            major: 1.0,
            minor: 0.2
        },
        [half_length, major, minor]
    );
    every_field_bad!(
        Cylinder,
        Cylinder {
            radius: 1.0,
            half_height: 1.0
        },
        [radius, half_height]
    );
    every_field_bad!(InfiniteCylinder, InfiniteCylinder { radius: 1.0 }, [radius]);
    every_field_bad!(
        Capsule,
        Capsule {
            a: Vec3::ZERO,
            b: Vec3::Y,
            radius: 0.2
        },
        [a, b, radius]
    );
    every_field_bad!(
        CappedCone,
        CappedCone {
            half_height: 1.0,
            bottom_radius: 1.0,
            top_radius: 0.5
        },
        [half_height, bottom_radius, top_radius]
    );
    every_field_bad!(
        RoundCone,
        RoundCone {
            bottom_radius: 1.0,
            top_radius: 0.5,
            height: 2.0
        },
        [bottom_radius, top_radius, height]
    );
    every_field_bad!(Pyramid, Pyramid { base: 1.0, height: 1.0 }, [base, height]);
    every_field_bad!(Octahedron, Octahedron { size: 1.0 }, [size]);
    every_field_bad!(
        HexPrism,
        HexPrism {
            radius: 1.0,
            half_length: 1.0
        },
        [radius, half_length]
    );
    every_field_bad!(
        TriPrism,
        TriPrism {
            half_side: 1.0,
            half_length: 1.0
        },
        [half_side, half_length]
    );
    every_field_bad!(
        Ellipsoid,
        Ellipsoid {
            radii: v(1.0, 2.0, 3.0)
        },
        [radii]
    );
    every_field_bad!(
        Triangle,
        Triangle {
            a: Vec3::ZERO,
            b: Vec3::X,
            c: Vec3::Y
        },
        [a, b, c]
    );
    every_field_bad!(
        Quad,
        Quad {
            a: Vec3::ZERO,
            b: Vec3::X,
            c: v(1.0, 1.0, 0.0),
            d: Vec3::Y
        },
        [a, b, c, d]
    );
    every_field_bad!(CutSphere, CutSphere { radius: 1.0, cut: 0.5 }, [radius, cut]);
    every_field_bad!(
        Vesica,
        Vesica {
            a: Vec3::ZERO,
            b: Vec3::Y,
            width: 0.2
        },
        [a, b, width]
    );
}

#[test]
fn out_of_range_parameters_name_their_field() {
    let v = Vec3::new;
    let shape = |s: Shape| Sdf::Shape(s);
    fails_at(Sdf::sphere(-1.0), "sphere.radius");
    fails_at(Sdf::sphere(0.0), "sphere.radius");
    fails_at(Sdf::cuboid(v(1.0, 0.0, 1.0)), "box.half_size");
    fails_at(Sdf::cuboid(v(1.0, 1.0, -1.0)), "box.half_size");
    fails_at(Sdf::plane(Vec3::ZERO, 0.0), "plane.normal");
    fails_at(
        shape(Shape::RoundBox(RoundBox {
            half_size: Vec3::ONE,
            radius: 1.5,
        })),
        "round_box.radius",
    );
    fails_at(
        shape(Shape::RoundBox(RoundBox {
            half_size: Vec3::ONE,
            radius: -0.1,
        })),
        "round_box.radius",
    );
    fails_at(
        shape(Shape::BoxFrame(BoxFrame {
            half_size: Vec3::ONE,
            thickness: 0.0,
        })),
        "box_frame.thickness",
    );
    fails_at(
        shape(Shape::BoxFrame(BoxFrame {
            half_size: Vec3::ONE,
            thickness: 2.0,
        })),
        "box_frame.thickness",
    );
    fails_at(Sdf::torus(1.0, -0.1), "torus.minor");
    fails_at(Sdf::torus(0.0, 0.1), "torus.major");
    for angle in [0.0, -10.0, 180.5] {
        fails_at(
            shape(Shape::CappedTorus(CappedTorus {
                major: 1.0,
                minor: 0.1,
                angle,
            })),
            "capped_torus.angle",
        );
    }
    fails_at(
        shape(Shape::Link(Link {
            half_length: -0.1,
            major: 1.0,
            minor: 0.1,
        })),
        "link.half_length",
    );
    fails_at(Sdf::cylinder(1.0, 0.0), "cylinder.half_height");
    fails_at(
        shape(Shape::InfiniteCylinder(InfiniteCylinder { radius: -1.0 })),
        "infinite_cylinder.radius",
    );
    fails_at(
        shape(Shape::Capsule(Capsule {
            a: Vec3::ONE,
            b: Vec3::ONE,
            radius: 0.1,
        })),
        "capsule.b",
    );
    fails_at(
        shape(Shape::CappedCone(CappedCone {
            half_height: 1.0,
            bottom_radius: 0.0,
            top_radius: 0.0,
        })),
        "capped_cone.top_radius",
    );
    fails_at(
        shape(Shape::CappedCone(CappedCone {
            half_height: 1.0,
            bottom_radius: -1.0,
            top_radius: 1.0,
        })),
        "capped_cone.bottom_radius",
    );
    fails_at(
        shape(Shape::RoundCone(RoundCone {
            bottom_radius: 1.0,
            top_radius: 0.2,
            height: 0.5,
        })),
        "round_cone.height",
    );
    fails_at(
        shape(Shape::Pyramid(Pyramid { base: 0.0, height: 1.0 })),
        "pyramid.base",
    );
    fails_at(shape(Shape::Octahedron(Octahedron { size: -1.0 })), "octahedron.size");
    fails_at(
        shape(Shape::HexPrism(HexPrism {
            radius: 1.0,
            half_length: 0.0,
        })),
        "hex_prism.half_length",
    );
    fails_at(
        shape(Shape::TriPrism(TriPrism {
            half_side: 0.0,
            half_length: 1.0,
        })),
        "tri_prism.half_side",
    );
    fails_at(
        shape(Shape::Ellipsoid(Ellipsoid {
            radii: v(1.0, 0.0, 1.0),
        })),
        "ellipsoid.radii",
    );
    fails_at(
        shape(Shape::Triangle(Triangle {
            a: Vec3::ZERO,
            b: Vec3::X,
            c: v(2.0, 0.0, 0.0),
        })),
        "triangle.c",
    );
    fails_at(
        shape(Shape::Quad(Quad {
            a: Vec3::ZERO,
            b: Vec3::X,
            c: v(1.0, 1.0, 0.5),
            d: Vec3::Y,
        })),
        "quad.c",
    );
    fails_at(
        shape(Shape::Quad(Quad {
            a: Vec3::ZERO,
            b: Vec3::X,
            c: v(2.0, 0.0, 0.0),
            d: v(3.0, 0.0, 0.0),
        })),
        "quad.d",
    );
    for cut in [1.0, -1.0, 2.0] {
        fails_at(
            shape(Shape::CutSphere(CutSphere { radius: 1.0, cut })),
            "cut_sphere.cut",
        );
    }
    // Wider than half its length, the lens would bulge past its tips.
    for width in [0.5001, 1.0, 0.0] {
        fails_at(
            shape(Shape::Vesica(Vesica {
                a: Vec3::ZERO,
                b: Vec3::Y,
                width,
            })),
            "vesica.width",
        );
    }
    fails_at(
        shape(Shape::Vesica(Vesica {
            a: Vec3::Y,
            b: Vec3::Y,
            width: 0.1,
        })),
        "vesica.b",
    );
}

#[test]
fn operator_errors_name_their_field_and_position() {
    let ok = || Sdf::sphere(1.0);
    let bad = || Sdf::sphere(-1.0);
    fails_at(Sdf::Union(vec![ok(), bad()]), "union[1].sphere.radius");
    fails_at(
        Sdf::Union(vec![ok(), Sdf::Intersect(vec![bad(), ok()])]),
        "union[1].intersect[0].sphere.radius",
    );
    fails_at(Sdf::Union(vec![]), "union");
    fails_at(Sdf::smooth_union(-0.1, vec![ok()]), "smooth_union.k");
    fails_at(Sdf::smooth_union(NAN, vec![ok()]), "smooth_union.k");
    fails_at(
        Sdf::SmoothSubtract {
            k: 0.1,
            blend: Blend::Cubic,
            children: vec![ok(), bad()],
        },
        "smooth_subtract.children[1].sphere.radius",
    );
    fails_at(ok().round(-0.1), "round");
    fails_at(ok().onion(NAN), "onion");
    fails_at(ok().scale(Vec3::new(1.0, 0.0, 1.0)), "scale");
    fails_at(ok().translate(Vec3::new(NAN, 0.0, 0.0)), "translate");
    fails_at(
        Sdf::Transform(
            Transform {
                rotation: glam::Quat::from_xyzw(NAN, 0.0, 0.0, 1.0),
                ..Transform::default()
            },
            Box::new(ok()),
        ),
        "rotate",
    );
    fails_at(
        Sdf::Elongate(Vec3::new(-1.0, 0.0, 0.0), Box::new(ok())),
        "elongate.size",
    );
    fails_at(
        Sdf::Repeat {
            spacing: Vec3::ZERO,
            count: None,
            child: Box::new(ok()),
        },
        "repeat.spacing",
    );
    fails_at(
        Sdf::Repeat {
            spacing: Vec3::new(3.0, 0.0, 0.0),
            count: Some([0, 1, 1]),
            child: Box::new(ok()),
        },
        "repeat.count",
    );
    // The child (radius 1) is wider than its cell (1.5).
    fails_at(
        Sdf::Repeat {
            spacing: Vec3::new(1.5, 0.0, 0.0),
            count: None,
            child: Box::new(ok()),
        },
        "repeat.spacing",
    );
    fails_at(Sdf::Twist(NAN, Box::new(ok())), "twist.rate");
    fails_at(Sdf::Bend(1.0, Box::new(Sdf::plane(Vec3::Y, 0.0))), "bend.child");
    fails_at(ok().material(5), "material");
    // The path of a child inside a unary operator still names the field.
    assert!(error(&Sdf::Twist(1.0, Box::new(bad())))
        .path
        .ends_with(&[Seg::key("sphere"), Seg::key("radius")]));
    assert!(error(&bad().translate(Vec3::X))
        .path
        .ends_with(&[Seg::key("sphere"), Seg::key("radius")]));
}

/// Special points where formulas divide or take roots: the origin, the axes,
/// the corners and centre of the box, and far away.
fn special_points(b: Aabb) -> Vec<Vec3> {
    let b = finite(b, 3.0);
    let mut pts = vec![Vec3::ZERO, b.center(), Vec3::splat(1e6), Vec3::splat(-1e-30)];
    pts.extend(b.corners());
    for axis in [Vec3::X, Vec3::Y, Vec3::Z] {
        for t in [-1e6, -2.0, -1.0, -0.5, -1e-7, 1e-7, 0.5, 1.0, 2.0, 1e6] {
            pts.push(axis * t);
        }
    }
    pts
}

proptest! {
    #![proptest_config(config(512))]

    /// Valid parameters (edges included) never give NaN, anywhere.
    #[test]
    fn valid_shapes_never_give_nan(shapes in every_shape(), seed in any::<u64>()) {
        let mut rng = Rng::new(seed);
        for s in shapes {
            prop_assert!(s.validate().is_ok(), "{:?}", s);
            let c = compile(&Sdf::Shape(s));
            let mut pts = special_points(s.bounds());
            pts.extend(sample_points(&mut rng, s.bounds(), 16));
            for p in pts {
                prop_assert!(!s.distance(p).is_nan(), "{:?} at {}", s, p);
                prop_assert!(!dist(&c, p).is_nan(), "{:?} at {}", s, p);
            }
        }
    }
}

#[test]
fn parameters_at_their_limits_never_give_nan() {
    let v = Vec3::new;
    let edge = [
        Shape::RoundBox(RoundBox {
            half_size: v(1.0, 0.5, 2.0),
            radius: 0.5,
        }),
        Shape::RoundBox(RoundBox {
            half_size: v(1.0, 0.5, 2.0),
            radius: 0.0,
        }),
        Shape::BoxFrame(BoxFrame {
            half_size: v(1.0, 0.5, 2.0),
            thickness: 0.5,
        }),
        Shape::CappedTorus(CappedTorus {
            major: 1.0,
            minor: 0.2,
            angle: 180.0,
        }),
        Shape::CappedTorus(CappedTorus {
            major: 1.0,
            minor: 0.2,
            angle: 1e-3,
        }),
        Shape::Link(Link {
            half_length: 0.0,
            major: 1.0,
            minor: 0.2,
        }),
        Shape::CappedCone(CappedCone {
            half_height: 1.0,
            bottom_radius: 0.0,
            top_radius: 1.0,
        }),
        Shape::CappedCone(CappedCone {
            half_height: 1.0,
            bottom_radius: 1.0,
            top_radius: 0.0,
        }),
        Shape::CappedCone(CappedCone {
            half_height: 1.0,
            bottom_radius: 1.0,
            top_radius: 1.0,
        }),
        Shape::RoundCone(RoundCone {
            bottom_radius: 1.0,
            top_radius: 0.5,
            height: 0.5001,
        }),
        Shape::RoundCone(RoundCone {
            bottom_radius: 0.5,
            top_radius: 0.5,
            height: 1.0,
        }),
        Shape::Capsule(Capsule {
            a: Vec3::ZERO,
            b: v(0.0, 1e-5, 0.0),
            radius: 0.5,
        }),
        Shape::CutSphere(CutSphere {
            radius: 1.0,
            cut: 0.9999,
        }),
        Shape::CutSphere(CutSphere {
            radius: 1.0,
            cut: -0.9999,
        }),
        Shape::CutSphere(CutSphere { radius: 1.0, cut: 0.0 }),
        // A vesica at its widest is a sphere; at its thinnest, a needle.
        Shape::Vesica(Vesica {
            a: Vec3::ZERO,
            b: v(0.0, 1.0, 0.0),
            width: 0.5,
        }),
        Shape::Vesica(Vesica {
            a: Vec3::ZERO,
            b: v(1.0, 1.0, 1.0),
            width: 1e-3,
        }),
        Shape::Ellipsoid(Ellipsoid {
            radii: v(1e-3, 1.0, 1e3),
        }),
        Shape::Pyramid(Pyramid {
            base: 1.0,
            height: 1e-3,
        }),
        Shape::Triangle(Triangle {
            a: Vec3::ZERO,
            b: v(1e-2, 0.0, 0.0),
            c: v(0.0, 1e-2, 0.0),
        }),
        Shape::Plane(Plane {
            normal: v(0.0, 1e-3, 0.0),
            offset: 0.0,
        }),
    ];
    for s in edge {
        assert!(s.validate().is_ok(), "{s:?}");
        let c = compile(&Sdf::Shape(s));
        for p in special_points(s.bounds()) {
            assert!(!s.distance(p).is_nan(), "{s:?} at {p}");
            assert!(!dist(&c, p).is_nan(), "{s:?} at {p}");
        }
    }
}
