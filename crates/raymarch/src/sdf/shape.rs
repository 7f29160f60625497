//! The primitive shapes: parameters, validation, bounds, exactness, and
//! their encoding into the compiled node array.

use super::primitives as sd;
use crate::geom::Aabb;
use crate::op::{self, Exactness};
use glam::{Vec2, Vec3};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// A parameter that failed validation: the field and what was wrong.
#[derive(Clone, Debug, PartialEq)]
pub struct ParamError {
    /// Field name inside the shape, e.g. `radius`.
    pub field: &'static str,
    /// What was expected and what was found.
    pub message: String,
}

fn positive(field: &'static str, v: f32) -> Result<(), ParamError> {
    if v.is_finite() && v > 0.0 {
        Ok(())
    } else {
        Err(ParamError {
            field,
            message: format!("must be > 0, got {v}"),
        })
    }
}

fn non_negative(field: &'static str, v: f32) -> Result<(), ParamError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ParamError {
            field,
            message: format!("must be >= 0, got {v}"),
        })
    }
}

fn positive3(field: &'static str, v: Vec3) -> Result<(), ParamError> {
    if v.is_finite() && v.min_element() > 0.0 {
        Ok(())
    } else {
        Err(ParamError {
            field,
            message: format!("every component must be > 0, got [{}, {}, {}]", v.x, v.y, v.z),
        })
    }
}

fn finite3(field: &'static str, v: Vec3) -> Result<(), ParamError> {
    if v.is_finite() {
        Ok(())
    } else {
        Err(ParamError {
            field,
            message: "must be finite".into(),
        })
    }
}

// A tube thicker than its ring intersects itself, and its inside is no longer exact.
fn minor_below_major(minor: f32, major: f32) -> Result<(), ParamError> {
    check(minor < major, "minor", || {
        format!("must be < major ({major}), got {minor}")
    })
}

fn check(ok: bool, field: &'static str, message: impl FnOnce() -> String) -> Result<(), ParamError> {
    if ok {
        Ok(())
    } else {
        Err(ParamError {
            field,
            message: message(),
        })
    }
}

macro_rules! params {
    ($(#[$m:meta])* $name:ident { $($(#[$fm:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$m])*
        #[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $($(#[$fm])* pub $field: $ty),* }
    };
}

params!(
    /// Half-space below a plane: `dot(p, normal) <= offset` is inside.
    Plane {
        /// Normal of the plane (normalized on load), pointing out of the solid.
        #[schemars(with = "[f32; 3]")]
        normal: Vec3,
        /// Signed distance of the plane from the origin along `normal`.
        #[serde(default)]
        offset: f32,
    }
);
params!(
    /// Sphere centred on the origin.
    Sphere {
        /// Radius, > 0.
        radius: f32,
    }
);
params!(
    /// Axis-aligned box centred on the origin.
    Cuboid {
        /// Half extents, each > 0.
        #[schemars(with = "[f32; 3]")]
        half_size: Vec3,
    }
);
params!(
    /// Box with rounded edges; `half_size` includes the rounding.
    RoundBox {
        /// Half extents, each > 0.
        #[schemars(with = "[f32; 3]")]
        half_size: Vec3,
        /// Edge radius, 0 ≤ radius ≤ the smallest half extent.
        radius: f32,
    }
);
params!(
    /// The twelve edges of a box.
    BoxFrame {
        /// Half extents of the outer box, each > 0.
        #[schemars(with = "[f32; 3]")]
        half_size: Vec3,
        /// Half thickness of the bars, 0 < thickness ≤ the smallest half extent.
        thickness: f32,
    }
);
params!(
    /// Torus lying in the XZ plane.
    Torus {
        /// Radius of the ring, > 0.
        major: f32,
        /// Radius of the tube, > 0.
        minor: f32,
    }
);
params!(
    /// Arc of a torus in the XY plane, symmetric about +Y.
    CappedTorus {
        /// Radius of the ring, > 0.
        major: f32,
        /// Radius of the tube, > 0.
        minor: f32,
        /// Half aperture of the arc in degrees, in (0, 180].
        angle: f32,
    }
);
params!(
    /// A chain link: a torus in the XY plane stretched along Y.
    Link {
        /// Half length of the straight part, ≥ 0.
        half_length: f32,
        /// Radius of the ring, > 0.
        major: f32,
        /// Radius of the tube, > 0.
        minor: f32,
    }
);
params!(
    /// Cylinder around Y, capped at ±`half_height`.
    Cylinder {
        /// Radius, > 0.
        radius: f32,
        /// Half height, > 0.
        half_height: f32,
    }
);
params!(
    /// Infinite cylinder around the Y axis.
    InfiniteCylinder {
        /// Radius, > 0.
        radius: f32,
    }
);
params!(
    /// The segment from `a` to `b`, inflated by `radius`.
    Capsule {
        /// First end point.
        #[schemars(with = "[f32; 3]")]
        a: Vec3,
        /// Second end point.
        #[schemars(with = "[f32; 3]")]
        b: Vec3,
        /// Radius, > 0.
        radius: f32,
    }
);
params!(
    /// Cone frustum around Y between y = −`half_height` and +`half_height`.
    CappedCone {
        /// Half height, > 0.
        half_height: f32,
        /// Radius at the bottom, ≥ 0.
        bottom_radius: f32,
        /// Radius at the top, ≥ 0 (not both radii 0).
        top_radius: f32,
    }
);
params!(
    /// Two spheres on the Y axis, at 0 and `height`, and their convex hull.
    RoundCone {
        /// Radius of the bottom sphere, > 0.
        bottom_radius: f32,
        /// Radius of the top sphere, > 0.
        top_radius: f32,
        /// Distance between the centres, > |bottom_radius − top_radius|.
        height: f32,
    }
);
params!(
    /// Square pyramid with its base centred on the origin in the XZ plane.
    Pyramid {
        /// Side of the square base, > 0.
        #[serde(default = "one")]
        base: f32,
        /// Height of the apex above the base, > 0.
        height: f32,
    }
);
params!(
    /// Regular octahedron.
    Octahedron {
        /// Distance from the centre to each vertex, > 0.
        size: f32,
    }
);
params!(
    /// Hexagonal prism along Z.
    HexPrism {
        /// Apothem: distance from the axis to the middle of a side, > 0.
        radius: f32,
        /// Half length along Z, > 0.
        half_length: f32,
    }
);
params!(
    /// Equilateral triangular prism along Z, one vertex towards +Y.
    TriPrism {
        /// Half the length of a side, > 0.
        half_side: f32,
        /// Half length along Z, > 0.
        half_length: f32,
    }
);
params!(
    /// Ellipsoid centred on the origin (its distance is a bound, not exact).
    Ellipsoid {
        /// Semi-axes, each > 0.
        #[schemars(with = "[f32; 3]")]
        radii: Vec3,
    }
);
params!(
    /// A single triangle (unsigned distance: it has no inside).
    Triangle {
        /// First vertex.
        #[schemars(with = "[f32; 3]")]
        a: Vec3,
        /// Second vertex.
        #[schemars(with = "[f32; 3]")]
        b: Vec3,
        /// Third vertex.
        #[schemars(with = "[f32; 3]")]
        c: Vec3,
    }
);
params!(
    /// A planar convex quad, vertices in order (unsigned distance).
    Quad {
        /// First vertex.
        #[schemars(with = "[f32; 3]")]
        a: Vec3,
        /// Second vertex.
        #[schemars(with = "[f32; 3]")]
        b: Vec3,
        /// Third vertex.
        #[schemars(with = "[f32; 3]")]
        c: Vec3,
        /// Fourth vertex.
        #[schemars(with = "[f32; 3]")]
        d: Vec3,
    }
);
params!(
    /// Sphere with the cap above y = `cut` removed.
    CutSphere {
        /// Radius, > 0.
        radius: f32,
        /// Height of the cutting plane, in (−radius, radius).
        cut: f32,
    }
);

params!(
    /// The lens between `a` and `b`: two sphere caps swept round the segment.
    Vesica {
        /// First tip.
        #[schemars(with = "[f32; 3]")]
        a: Vec3,
        /// Second tip.
        #[schemars(with = "[f32; 3]")]
        b: Vec3,
        /// Half width at the middle, 0 < width ≤ |b − a| / 2 (at the limit, a sphere).
        width: f32,
    }
);

fn one() -> f32 {
    1.0
}

macro_rules! shape_enum {
    ($(($code:literal, $c:ident, $field:ident, $key:literal, $v:ident($p:ident), $e:ident, $params:literal, $doc:literal)),* $(,)?) => {
        /// A primitive shape: one variant per row of [`crate::op`]'s primitive table.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub enum Shape {
            $(#[doc = $doc] $v($p),)*
        }

        impl Shape {
            /// The shape's op code ([`crate::op`]).
            pub fn code(&self) -> u32 {
                match self {
                    $(Shape::$v(_) => op::$c,)*
                }
            }
        }
    };
}
crate::for_each_primitive!(shape_enum);

/// Parameters of a compiled node.
pub type Params = [f32; 12];

fn pack(vals: &[f32]) -> Params {
    let mut p = [0.0; 12];
    p[..vals.len()].copy_from_slice(vals);
    p
}

impl Shape {
    /// The key naming this shape in a scene file.
    pub fn key(&self) -> &'static str {
        op::name(self.code())
    }

    /// Whether the distance is exact or only a bound (the op table's column).
    pub fn exactness(&self) -> Exactness {
        op::info(self.code()).and_then(|o| o.exact).unwrap_or(Exactness::Bound)
    }

    /// True for shapes with no inside (the distance is unsigned).
    pub fn is_unsigned(&self) -> bool {
        matches!(self, Shape::Triangle(_) | Shape::Quad(_))
    }

    /// Checks the parameters: sizes positive, vectors finite, shapes non-degenerate.
    pub fn validate(&self) -> Result<(), ParamError> {
        match *self {
            Shape::Plane(s) => {
                finite3("normal", s.normal)?;
                check(s.normal.length() > 1e-6, "normal", || {
                    "must not be the zero vector".into()
                })?;
                check(s.offset.is_finite(), "offset", || "must be finite".into())
            }
            Shape::Sphere(s) => positive("radius", s.radius),
            Shape::Box(s) => positive3("half_size", s.half_size),
            Shape::RoundBox(s) => {
                positive3("half_size", s.half_size)?;
                non_negative("radius", s.radius)?;
                check(s.radius <= s.half_size.min_element(), "radius", || {
                    format!(
                        "must be <= the smallest half extent {}, got {}",
                        s.half_size.min_element(),
                        s.radius
                    )
                })
            }
            Shape::BoxFrame(s) => {
                positive3("half_size", s.half_size)?;
                positive("thickness", s.thickness)?;
                check(s.thickness <= s.half_size.min_element(), "thickness", || {
                    format!(
                        "must be <= the smallest half extent {}, got {}",
                        s.half_size.min_element(),
                        s.thickness
                    )
                })
            }
            Shape::Torus(s) => {
                positive("major", s.major)?;
                positive("minor", s.minor)?;
                minor_below_major(s.minor, s.major)
            }
            Shape::CappedTorus(s) => {
                positive("major", s.major)?;
                positive("minor", s.minor)?;
                minor_below_major(s.minor, s.major)?;
                check(
                    s.angle.is_finite() && s.angle > 0.0 && s.angle <= 180.0,
                    "angle",
                    || format!("must be in (0, 180] degrees, got {}", s.angle),
                )
            }
            Shape::Link(s) => {
                non_negative("half_length", s.half_length)?;
                positive("major", s.major)?;
                positive("minor", s.minor)?;
                minor_below_major(s.minor, s.major)
            }
            Shape::Cylinder(s) => {
                positive("radius", s.radius)?;
                positive("half_height", s.half_height)
            }
            Shape::InfiniteCylinder(s) => positive("radius", s.radius),
            Shape::Capsule(s) => {
                finite3("a", s.a)?;
                finite3("b", s.b)?;
                positive("radius", s.radius)?;
                check(s.a.distance(s.b) > 1e-6, "b", || {
                    "must differ from a (use a sphere)".into()
                })
            }
            Shape::CappedCone(s) => {
                positive("half_height", s.half_height)?;
                non_negative("bottom_radius", s.bottom_radius)?;
                non_negative("top_radius", s.top_radius)?;
                check(s.bottom_radius + s.top_radius > 0.0, "top_radius", || {
                    "bottom_radius and top_radius must not both be 0".into()
                })
            }
            Shape::RoundCone(s) => {
                positive("bottom_radius", s.bottom_radius)?;
                positive("top_radius", s.top_radius)?;
                positive("height", s.height)?;
                check(s.height > (s.bottom_radius - s.top_radius).abs(), "height", || {
                    format!(
                        "must be > |bottom_radius - top_radius| = {}, got {}",
                        (s.bottom_radius - s.top_radius).abs(),
                        s.height
                    )
                })
            }
            Shape::Pyramid(s) => {
                positive("base", s.base)?;
                positive("height", s.height)
            }
            Shape::Octahedron(s) => positive("size", s.size),
            Shape::HexPrism(s) => {
                positive("radius", s.radius)?;
                positive("half_length", s.half_length)
            }
            Shape::TriPrism(s) => {
                positive("half_side", s.half_side)?;
                positive("half_length", s.half_length)
            }
            Shape::Ellipsoid(s) => positive3("radii", s.radii),
            Shape::Triangle(s) => {
                finite3("a", s.a)?;
                finite3("b", s.b)?;
                finite3("c", s.c)?;
                let area = (s.b - s.a).cross(s.c - s.a).length();
                check(area > 1e-9, "c", || "the triangle is degenerate (zero area)".into())
            }
            Shape::Quad(s) => {
                for (f, v) in [("a", s.a), ("b", s.b), ("c", s.c), ("d", s.d)] {
                    finite3(f, v)?;
                }
                let n = (s.b - s.a).cross(s.d - s.a);
                check(n.length() > 1e-9, "d", || "the quad is degenerate (zero area)".into())?;
                let off = n.normalize().dot(s.c - s.a).abs();
                let size = (s.c - s.a).length().max((s.d - s.b).length());
                check(off <= 1e-4 * size, "c", || {
                    format!("the quad is not planar (c is {off} off the plane of a, b, d)")
                })
            }
            Shape::Vesica(s) => {
                finite3("a", s.a)?;
                finite3("b", s.b)?;
                check(s.a.distance(s.b) > 1e-6, "b", || {
                    "must differ from a (use a sphere)".into()
                })?;
                positive("width", s.width)?;
                let half = 0.5 * s.a.distance(s.b);
                check(s.width <= half, "width", || {
                    format!("must be <= half the distance from a to b ({half}), got {}", s.width)
                })
            }
            Shape::CutSphere(s) => {
                positive("radius", s.radius)?;
                check(s.cut.is_finite() && s.cut.abs() < s.radius, "cut", || {
                    format!(
                        "must be in (-radius, radius) = ({}, {}), got {}",
                        -s.radius, s.radius, s.cut
                    )
                })
            }
        }
    }

    /// A box holding the shape (infinite where the shape is).
    pub fn bounds(&self) -> Aabb {
        let c = Aabb::centered;
        let z = Vec3::ZERO;
        match *self {
            Shape::Plane(s) => {
                // A half-space is bounded on one side only when its normal is
                // exactly an axis: any tilt crosses the cap far enough away.
                let n = s.normal.normalize();
                let mut b = Aabb::INFINITE;
                for a in 0..3 {
                    if n[(a + 1) % 3] == 0.0 && n[(a + 2) % 3] == 0.0 {
                        if n[a] > 0.0 {
                            b.max[a] = s.offset;
                        } else {
                            b.min[a] = -s.offset;
                        }
                    }
                }
                b
            }
            Shape::Sphere(s) => c(z, Vec3::splat(s.radius)),
            Shape::Box(s) => c(z, s.half_size),
            Shape::RoundBox(s) => c(z, s.half_size),
            Shape::BoxFrame(s) => c(z, s.half_size),
            Shape::Torus(s) => c(z, Vec3::new(s.major + s.minor, s.minor, s.major + s.minor)),
            Shape::CappedTorus(s) => {
                let r = s.major + s.minor;
                let a = s.angle.to_radians();
                // The arc spans angles [-a, a] from +Y; its lowest point is at y = major·cos(a).
                let ymin = if a >= std::f32::consts::FRAC_PI_2 {
                    (s.major * a.cos()).min(0.0)
                } else {
                    s.major * a.cos()
                };
                let xmax = if a >= std::f32::consts::FRAC_PI_2 {
                    s.major
                } else {
                    s.major * a.sin()
                };
                Aabb::new(
                    Vec3::new(-xmax - s.minor, ymin - s.minor, -s.minor),
                    Vec3::new(xmax + s.minor, r, s.minor),
                )
            }
            Shape::Link(s) => c(
                z,
                Vec3::new(s.major + s.minor, s.half_length + s.major + s.minor, s.minor),
            ),
            Shape::Cylinder(s) => c(z, Vec3::new(s.radius, s.half_height, s.radius)),
            Shape::InfiniteCylinder(s) => Aabb::new(
                Vec3::new(-s.radius, f32::NEG_INFINITY, -s.radius),
                Vec3::new(s.radius, f32::INFINITY, s.radius),
            ),
            Shape::Capsule(s) => Aabb::from_points([s.a, s.b]).inflate(s.radius),
            Shape::CappedCone(s) => {
                let r = s.bottom_radius.max(s.top_radius);
                c(z, Vec3::new(r, s.half_height, r))
            }
            Shape::RoundCone(s) => Aabb::new(
                Vec3::new(
                    -s.bottom_radius.max(s.top_radius),
                    -s.bottom_radius,
                    -s.bottom_radius.max(s.top_radius),
                ),
                Vec3::new(
                    s.bottom_radius.max(s.top_radius),
                    s.height + s.top_radius,
                    s.bottom_radius.max(s.top_radius),
                ),
            ),
            Shape::Pyramid(s) => Aabb::new(
                Vec3::new(-0.5 * s.base, 0.0, -0.5 * s.base),
                Vec3::new(0.5 * s.base, s.height, 0.5 * s.base),
            ),
            Shape::Octahedron(s) => c(z, Vec3::splat(s.size)),
            Shape::HexPrism(s) => {
                // Vertices lie at radius / cos(30°) along ±X.
                let rv = s.radius / 0.866_025_4;
                c(z, Vec3::new(rv, s.radius, s.half_length))
            }
            Shape::TriPrism(s) => Aabb::new(
                Vec3::new(-s.half_side, -s.half_side / 3f32.sqrt(), -s.half_length),
                Vec3::new(s.half_side, 2.0 * s.half_side / 3f32.sqrt(), s.half_length),
            ),
            Shape::Ellipsoid(s) => c(z, s.radii),
            Shape::Triangle(s) => Aabb::from_points([s.a, s.b, s.c]),
            Shape::Quad(s) => Aabb::from_points([s.a, s.b, s.c, s.d]),
            Shape::CutSphere(s) => Aabb::new(Vec3::splat(-s.radius), Vec3::new(s.radius, s.cut, s.radius)),
            // Every point of the lens is within `width` of the segment.
            Shape::Vesica(s) => Aabb::from_points([s.a, s.b]).inflate(s.width),
        }
    }

    /// Operation code and packed parameters for the compiled scene.
    pub fn encode(&self) -> (u32, Params) {
        use op::*;
        let v = |a: Vec3| [a.x, a.y, a.z];
        match *self {
            Shape::Plane(s) => {
                let n = s.normal.normalize();
                (PLANE, pack(&[n.x, n.y, n.z, s.offset]))
            }
            Shape::Sphere(s) => (SPHERE, pack(&[s.radius])),
            Shape::Box(s) => (BOX, pack(&v(s.half_size))),
            Shape::RoundBox(s) => (
                ROUND_BOX,
                pack(&[s.half_size.x, s.half_size.y, s.half_size.z, s.radius]),
            ),
            Shape::BoxFrame(s) => (
                BOX_FRAME,
                pack(&[s.half_size.x, s.half_size.y, s.half_size.z, s.thickness]),
            ),
            Shape::Torus(s) => (TORUS, pack(&[s.major, s.minor])),
            Shape::CappedTorus(s) => {
                // sin(180°) rounds to -8.7e-8 in f32, which would open the
                // full ring at x = 0: clamp it to 0.
                let (sn, cs) = s.angle.to_radians().sin_cos();
                (CAPPED_TORUS, pack(&[sn.max(0.0), cs, s.major, s.minor]))
            }
            Shape::Link(s) => (LINK, pack(&[s.half_length, s.major, s.minor])),
            Shape::Cylinder(s) => (CYLINDER, pack(&[s.radius, s.half_height])),
            Shape::InfiniteCylinder(s) => (INFINITE_CYLINDER, pack(&[s.radius])),
            Shape::Capsule(s) => (CAPSULE, pack(&[s.a.x, s.a.y, s.a.z, s.b.x, s.b.y, s.b.z, s.radius])),
            Shape::CappedCone(s) => (CAPPED_CONE, pack(&[s.half_height, s.bottom_radius, s.top_radius])),
            Shape::RoundCone(s) => (ROUND_CONE, pack(&[s.bottom_radius, s.top_radius, s.height])),
            Shape::Pyramid(s) => (PYRAMID, pack(&[s.base, s.height])),
            Shape::Octahedron(s) => (OCTAHEDRON, pack(&[s.size])),
            Shape::HexPrism(s) => (HEX_PRISM, pack(&[s.radius, s.half_length])),
            Shape::TriPrism(s) => (TRI_PRISM, pack(&[s.half_side, s.half_length])),
            Shape::Ellipsoid(s) => (ELLIPSOID, pack(&v(s.radii))),
            Shape::Triangle(s) => {
                let mut p = [0.0; 12];
                p[..3].copy_from_slice(&v(s.a));
                p[3..6].copy_from_slice(&v(s.b));
                p[6..9].copy_from_slice(&v(s.c));
                (TRIANGLE, p)
            }
            Shape::Quad(s) => {
                let mut p = [0.0; 12];
                for (i, x) in [s.a, s.b, s.c, s.d].into_iter().enumerate() {
                    p[3 * i..3 * i + 3].copy_from_slice(&v(x));
                }
                (QUAD, p)
            }
            Shape::CutSphere(s) => (CUT_SPHERE, pack(&[s.radius, s.cut])),
            Shape::Vesica(s) => (VESICA, pack(&[s.a.x, s.a.y, s.a.z, s.b.x, s.b.y, s.b.z, s.width])),
        }
    }

    /// Signed distance at `p` in the shape's frame.
    pub fn distance(&self, p: Vec3) -> f32 {
        let (op, params) = self.encode();
        eval(op, &params, p)
    }
}

/// The one table of primitives: for code `op` and packed parameters `k`,
/// `$apply!(|p| formula)`, which [`eval`] applies to one point and
/// [`eval_each`] to each of several (a closure called through a wrapper
/// cost the one-point case a quarter of a repetition scene's frame).
macro_rules! primitives {
    ($op:expr, $k:expr, $apply:ident) => {{
        use crate::op::*;
        let k: &Params = $k;
        let v = |i: usize| Vec3::new(k[i], k[i + 1], k[i + 2]);
        match $op {
            PLANE => $apply!(|p| sd::plane(p, v(0), k[3])),
            SPHERE => $apply!(|p| sd::sphere(p, k[0])),
            BOX => $apply!(|p| sd::cuboid(p, v(0))),
            ROUND_BOX => $apply!(|p| sd::round_box(p, v(0), k[3])),
            BOX_FRAME => $apply!(|p| sd::box_frame(p, v(0), k[3])),
            TORUS => $apply!(|p| sd::torus(p, k[0], k[1])),
            CAPPED_TORUS => $apply!(|p| sd::capped_torus(p, Vec2::new(k[0], k[1]), k[2], k[3])),
            LINK => $apply!(|p| sd::link(p, k[0], k[1], k[2])),
            CYLINDER => $apply!(|p| sd::capped_cylinder(p, k[0], k[1])),
            INFINITE_CYLINDER => $apply!(|p| sd::infinite_cylinder(p, k[0])),
            CAPSULE => $apply!(|p| sd::capsule(p, v(0), v(3), k[6])),
            CAPPED_CONE => $apply!(|p| sd::capped_cone(p, k[0], k[1], k[2])),
            ROUND_CONE => $apply!(|p| sd::round_cone(p, k[0], k[1], k[2])),
            PYRAMID => $apply!(|p| sd::pyramid(p / k[0], k[1] / k[0]) * k[0]),
            OCTAHEDRON => $apply!(|p| sd::octahedron(p, k[0])),
            HEX_PRISM => $apply!(|p| sd::hex_prism(p, k[0], k[1])),
            TRI_PRISM => $apply!(|p| sd::tri_prism(p, k[0], k[1])),
            ELLIPSOID => $apply!(|p| sd::ellipsoid(p, v(0))),
            TRIANGLE => $apply!(|p| sd::ud_triangle(p, v(0), v(3), v(6))),
            QUAD => $apply!(|p| sd::ud_quad(p, v(0), v(3), v(6), v(9))),
            CUT_SPHERE => $apply!(|p| sd::cut_sphere(p, k[0], k[1])),
            VESICA => $apply!(|p| sd::vesica(p, v(0), v(3), k[6])),
            _ => $apply!(|p| {
                let _ = p;
                f32::INFINITY
            }),
        }
    }};
}

/// Evaluates the primitive with code `op` and packed parameters `k` at `p`.
#[inline]
pub fn eval(op: u32, k: &Params, p: Vec3) -> f32 {
    macro_rules! at {
        (|$q:ident| $e:expr) => {{
            let $q = p;
            $e
        }};
    }
    primitives!(op, k, at)
}

/// The points a primitive is evaluated at, several at once (the field's
/// lanes), so that a loop over them sees one formula and can vectorise it.
pub trait Points {
    /// Sets each point's value to `f` of the point.
    fn each(&mut self, f: impl Fn(Vec3) -> f32);
}

/// Evaluates the primitive with code `op` and packed parameters `k` at
/// every point of `ps` (an unknown code gives +∞), as [`eval`] does at one.
#[inline(always)]
pub fn eval_each<P: Points>(op: u32, k: &Params, ps: &mut P) {
    macro_rules! each {
        (|$q:ident| $e:expr) => {
            ps.each(|$q| $e)
        };
    }
    primitives!(op, k, each)
}
