//! Property tests of the SDF language (issue 2: the tests that must exist and
//! could fail): exact distances against independent ground truth, Lipschitz
//! bounds, boolean semantics, bounding boxes, transforms and validation.
//!
//! Shared here: a small deterministic RNG for the many points of one case,
//! point samplers, and proptest strategies for every primitive (valid random
//! parameters), transforms, and random SDF trees of every operator.
//!
//! Tolerances are stated where they are used; the common one is
//! [`tol`]`(d) = 1e-4 · max(1, |d|)`.

mod animate;
mod booleans;
mod bounds;
mod exactness;
mod lipschitz;
mod transforms;
mod truth;
mod validation;

use crate::accel::Counters;
use crate::field::CompiledSdf;
use crate::geom::Aabb;
use crate::sdf::shape::*;
use crate::sdf::{Blend, Sdf, Shape, Transform};
use glam::{Quat, Vec3};
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};

/// Proptest configuration: `cases` cases (or `PROPTEST_CASES` when set, for
/// longer runs), a fixed seed so that a run is reproducible (or
/// `PROPTEST_RNG_SEED` when set, to explore others), no regression files
/// written into the source tree.
pub fn config(cases: u32) -> Config {
    let env = |name: &str| std::env::var(name).ok().and_then(|v| v.parse::<u64>().ok());
    let cases = env("PROPTEST_CASES").map_or(cases, |n| n as u32);
    Config {
        cases,
        // Filtered strategies reject about five cases in six: allow for it
        // in long runs.
        max_local_rejects: (16 * cases).max(65_536),
        rng_seed: RngSeed::Fixed(env("PROPTEST_RNG_SEED").unwrap_or(0x7261_796d_6172_6368)),
        failure_persistence: None,
        ..Config::default()
    }
}

/// The common relative tolerance: `1e-4 · max(1, |d|)`.
pub fn tol(d: f64) -> f64 {
    1e-4 * d.abs().max(1.0)
}

/// SplitMix64: the points of one proptest case come from its seed.
pub struct Rng(u64);

impl Rng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed ^ 0x5DEE_CE66_D1CE_4E5B)
    }

    /// 64 random bits.
    pub fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn f32(&mut self) -> f32 {
        (self.u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [lo, hi).
    pub fn range(&mut self, lo: f32, hi: f32) -> f32 {
        lo + (hi - lo) * self.f32()
    }

    /// Uniform in the (finite) box.
    pub fn in_box(&mut self, b: Aabb) -> Vec3 {
        Vec3::new(
            self.range(b.min.x, b.max.x),
            self.range(b.min.y, b.max.y),
            self.range(b.min.z, b.max.z),
        )
    }

    /// Uniform on the unit sphere.
    pub fn unit(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            let l = v.length();
            if l > 1e-3 && l <= 1.0 {
                return v / l;
            }
        }
    }

    /// Uniform in [0, n).
    pub fn below(&mut self, n: usize) -> usize {
        (self.u64() % n as u64) as usize
    }
}

/// The box clipped to `[-clip, clip]` on its infinite sides.
pub fn finite(b: Aabb, clip: f32) -> Aabb {
    let c = Vec3::splat(clip);
    let min = Vec3::select(b.min.is_finite_mask(), b.min, -c);
    let max = Vec3::select(b.max.is_finite_mask(), b.max, c);
    Aabb::new(min, max)
}

/// The box grown by `frac` of its size and by `pad` on each side.
pub fn enlarge(b: Aabb, frac: f32, pad: f32) -> Aabb {
    b.inflate_by(b.extent() * frac + Vec3::splat(pad))
}

/// `n` points around a shape with box `b`: half uniform in the box grown by
/// its size and 0.5 (clipped to ±6 where infinite), a quarter uniform in the
/// box itself, a quarter far (up to 10 times the size of the box away).
pub fn sample_points(rng: &mut Rng, b: Aabb, n: usize) -> Vec<Vec3> {
    let tight = finite(b, 3.0);
    let wide = enlarge(tight, 1.0, 0.5);
    let size = tight.extent().max_element().max(0.5);
    (0..n)
        .map(|i| match i % 4 {
            0 | 1 => rng.in_box(wide),
            2 => rng.in_box(tight),
            _ => tight.center() + rng.unit() * rng.range(0.0, 10.0 * size),
        })
        .collect()
}

/// Compiles, panicking with the error and the tree.
pub fn compile(s: &Sdf) -> CompiledSdf {
    CompiledSdf::new(s).unwrap_or_else(|e| panic!("{e}: {s:?}"))
}

/// The distance of the whole compiled tree at `p`.
pub fn dist(c: &CompiledSdf, p: Vec3) -> f32 {
    c.distance(p, &mut Counters::default())
}

/// The value of node `i` at `p` (in that node's own frame).
pub fn node_dist(c: &CompiledSdf, i: u32, p: Vec3) -> f32 {
    c.node_distance(i, p, &mut Counters::default())
}

// ---------------------------------------------------------------------------
// Strategies.

/// A vector with components in `[lo, hi)`.
pub fn vec3(lo: f32, hi: f32) -> impl Strategy<Value = Vec3> {
    (lo..hi, lo..hi, lo..hi).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A uniformly random rotation (Shoemake's subgroup algorithm).
pub fn rotation() -> impl Strategy<Value = Quat> {
    (0.0f32..1.0, 0.0f32..1.0, 0.0f32..1.0).prop_map(|(u1, u2, u3)| {
        let tau = std::f32::consts::TAU;
        let (a, b) = ((1.0 - u1).sqrt(), u1.sqrt());
        Quat::from_xyzw(
            a * (tau * u2).sin(),
            a * (tau * u2).cos(),
            b * (tau * u3).sin(),
            b * (tau * u3).cos(),
        )
        .normalize()
    })
}

/// A random unit vector.
pub fn unit_vec3() -> impl Strategy<Value = Vec3> {
    vec3(-1.0, 1.0)
        .prop_filter("not too short", |v| v.length() > 0.1)
        .prop_map(|v| v.normalize())
}

/// A transform: translation in ±2, any rotation, scale in [0.3, 2]: uniform
/// when `uniform`, otherwise per axis.
pub fn transform(uniform: bool) -> impl Strategy<Value = Transform> {
    (vec3(-2.0, 2.0), rotation(), vec3(0.3, 2.0)).prop_map(move |(t, r, s)| Transform {
        translation: t,
        rotation: r,
        scale: if uniform { Vec3::splat(s.x) } else { s },
    })
}

/// A transform that is uniform or not at random.
pub fn any_transform() -> impl Strategy<Value = Transform> {
    prop_oneof![transform(true), transform(false)]
}

/// A planar convex quad: four points in order on an ellipse, placed at random.
pub fn convex_quad() -> impl Strategy<Value = Quad> {
    (
        prop::array::uniform4(0.0f32..1.0),
        0.2f32..2.0,
        0.2f32..2.0,
        rotation(),
        vec3(-1.0, 1.0),
    )
        .prop_map(|(gaps, ea, eb, rot, t)| {
            // Angles at least 0.3 rad apart, increasing, within one turn.
            let spare = std::f32::consts::TAU - 4.0 * 0.3;
            let sum: f32 = gaps.iter().sum::<f32>() + 1e-3;
            let mut a = 0.0f32;
            let mut pts = [Vec3::ZERO; 4];
            for (i, g) in gaps.iter().enumerate() {
                let p = Vec3::new(ea * a.cos(), eb * a.sin(), 0.0);
                pts[i] = rot * p + t;
                a += 0.3 + spare * g / sum;
            }
            Quad {
                a: pts[0],
                b: pts[1],
                c: pts[2],
                d: pts[3],
            }
        })
}

/// A non-degenerate triangle.
pub fn triangle() -> impl Strategy<Value = Triangle> {
    (vec3(-1.5, 1.5), vec3(-1.5, 1.5), vec3(-1.5, 1.5))
        .prop_filter("area", |(a, b, c)| (*b - *a).cross(*c - *a).length() > 0.02)
        .prop_map(|(a, b, c)| Triangle { a, b, c })
}

/// Parameters of each primitive kind: valid, random, sizes about 0.1 to 2.
pub mod params {
    use super::*;

    /// A plane, its normal on an axis or not.
    pub fn plane() -> impl Strategy<Value = Plane> {
        let axis = (0usize..3, any::<bool>()).prop_map(|(a, s)| {
            let mut n = Vec3::ZERO;
            n[a] = if s { 1.0 } else { -1.0 };
            n
        });
        (prop_oneof![axis, unit_vec3()], -1.0f32..1.0).prop_map(|(normal, offset)| Plane { normal, offset })
    }
    /// A sphere.
    pub fn sphere() -> impl Strategy<Value = Sphere> {
        (0.1f32..2.0).prop_map(|radius| Sphere { radius })
    }
    /// A box.
    pub fn cuboid() -> impl Strategy<Value = Cuboid> {
        vec3(0.1, 2.0).prop_map(|half_size| Cuboid { half_size })
    }
    /// A round box (radius from 0 to the smallest half extent).
    pub fn round_box() -> impl Strategy<Value = RoundBox> {
        (vec3(0.1, 2.0), 0.0f32..1.0).prop_map(|(h, f)| RoundBox {
            half_size: h,
            radius: f * h.min_element(),
        })
    }
    /// A box frame.
    pub fn box_frame() -> impl Strategy<Value = BoxFrame> {
        (vec3(0.2, 2.0), 0.02f32..1.0).prop_map(|(h, f)| BoxFrame {
            half_size: h,
            thickness: f * h.min_element(),
        })
    }
    /// A torus whose tube does not reach the axis (minor < major).
    pub fn torus() -> impl Strategy<Value = Torus> {
        (0.2f32..2.0, 0.05f32..0.95).prop_map(|(major, f)| Torus {
            major,
            minor: f * major,
        })
    }
    /// A capped torus whose tube does not overlap itself: minor below half
    /// the major radius, and below the half gap between the ends.
    pub fn capped_torus() -> impl Strategy<Value = CappedTorus> {
        (0.2f32..2.0, 0.05f32..0.45, prop_oneof![5.0f32..175.0, Just(180.0)]).prop_map(|(major, f, angle)| {
            let a = angle.to_radians();
            let room = if angle < 180.0 && a > std::f32::consts::FRAC_PI_2 {
                a.sin().min(1.0) * 0.9
            } else {
                1.0
            };
            CappedTorus {
                major,
                minor: f * major * room,
                angle,
            }
        })
    }
    /// A link whose tube does not close the hole (minor < major).
    pub fn link() -> impl Strategy<Value = Link> {
        (prop_oneof![Just(0.0f32), 0.0f32..1.5], 0.2f32..1.5, 0.05f32..0.9).prop_map(|(half_length, major, f)| Link {
            half_length,
            major,
            minor: f * major,
        })
    }
    /// A capped cylinder.
    pub fn cylinder() -> impl Strategy<Value = Cylinder> {
        (0.1f32..2.0, 0.1f32..2.0).prop_map(|(radius, half_height)| Cylinder { radius, half_height })
    }
    /// An infinite cylinder.
    pub fn infinite_cylinder() -> impl Strategy<Value = InfiniteCylinder> {
        (0.1f32..2.0).prop_map(|radius| InfiniteCylinder { radius })
    }
    /// A capsule in general position.
    pub fn capsule() -> impl Strategy<Value = Capsule> {
        (vec3(-1.5, 1.5), vec3(-1.5, 1.5), 0.05f32..1.0)
            .prop_filter("a != b", |(a, b, _)| a.distance(*b) > 0.01)
            .prop_map(|(a, b, radius)| Capsule { a, b, radius })
    }
    /// A capped cone, sometimes with a radius of exactly 0.
    pub fn capped_cone() -> impl Strategy<Value = CappedCone> {
        let r = || prop_oneof![1 => Just(0.0f32), 4 => 0.0f32..2.0];
        (0.1f32..2.0, r(), r())
            .prop_filter("not both 0", |(_, a, b)| a.max(*b) > 0.05)
            .prop_map(|(half_height, bottom_radius, top_radius)| CappedCone {
                half_height,
                bottom_radius,
                top_radius,
            })
    }
    /// A round cone.
    pub fn round_cone() -> impl Strategy<Value = RoundCone> {
        (0.1f32..1.5, 0.1f32..1.5, 0.05f32..2.0).prop_map(|(r1, r2, extra)| RoundCone {
            bottom_radius: r1,
            top_radius: r2,
            height: (r1 - r2).abs() + extra,
        })
    }
    /// A pyramid.
    pub fn pyramid() -> impl Strategy<Value = Pyramid> {
        (0.2f32..2.0, 0.1f32..2.5).prop_map(|(base, height)| Pyramid { base, height })
    }
    /// An octahedron.
    pub fn octahedron() -> impl Strategy<Value = Octahedron> {
        (0.1f32..2.0).prop_map(|size| Octahedron { size })
    }
    /// A hexagonal prism.
    pub fn hex_prism() -> impl Strategy<Value = HexPrism> {
        (0.1f32..2.0, 0.1f32..2.0).prop_map(|(radius, half_length)| HexPrism { radius, half_length })
    }
    /// A triangular prism.
    pub fn tri_prism() -> impl Strategy<Value = TriPrism> {
        (0.1f32..2.0, 0.1f32..2.0).prop_map(|(half_side, half_length)| TriPrism { half_side, half_length })
    }
    /// An ellipsoid.
    pub fn ellipsoid() -> impl Strategy<Value = Ellipsoid> {
        vec3(0.1, 2.0).prop_map(|radii| Ellipsoid { radii })
    }
    /// A vesica in general position, from thin (a tenth of its half length) to a sphere.
    pub fn vesica() -> impl Strategy<Value = Vesica> {
        (vec3(-1.5, 1.5), vec3(-1.5, 1.5), 0.1f32..=1.0)
            .prop_filter("a != b", |(a, b, _)| a.distance(*b) > 0.05)
            .prop_map(|(a, b, f)| Vesica {
                a,
                b,
                width: f * 0.5 * a.distance(b),
            })
    }
    /// A cut sphere.
    pub fn cut_sphere() -> impl Strategy<Value = CutSphere> {
        (0.1f32..2.0, -0.95f32..0.95).prop_map(|(radius, f)| CutSphere {
            radius,
            cut: f * radius,
        })
    }
}

/// Any primitive with valid random parameters. `bounded` leaves out the
/// plane and the infinite cylinder.
pub fn shape(bounded: bool) -> BoxedStrategy<Shape> {
    use params::*;
    let finite = prop_oneof![
        sphere().prop_map(Shape::Sphere),
        cuboid().prop_map(Shape::Box),
        round_box().prop_map(Shape::RoundBox),
        box_frame().prop_map(Shape::BoxFrame),
        torus().prop_map(Shape::Torus),
        capped_torus().prop_map(Shape::CappedTorus),
        link().prop_map(Shape::Link),
        cylinder().prop_map(Shape::Cylinder),
        capsule().prop_map(Shape::Capsule),
        capped_cone().prop_map(Shape::CappedCone),
        round_cone().prop_map(Shape::RoundCone),
        pyramid().prop_map(Shape::Pyramid),
        octahedron().prop_map(Shape::Octahedron),
        hex_prism().prop_map(Shape::HexPrism),
        tri_prism().prop_map(Shape::TriPrism),
        ellipsoid().prop_map(Shape::Ellipsoid),
        triangle().prop_map(Shape::Triangle),
        convex_quad().prop_map(Shape::Quad),
        cut_sphere().prop_map(Shape::CutSphere),
        vesica().prop_map(Shape::Vesica),
    ];
    if bounded {
        finite.boxed()
    } else {
        prop_oneof![
            20 => finite,
            1 => plane().prop_map(Shape::Plane),
            1 => infinite_cylinder().prop_map(Shape::InfiniteCylinder),
        ]
        .boxed()
    }
}

/// One example of every primitive kind (for per-kind loops).
pub fn every_shape() -> impl Strategy<Value = Vec<Shape>> {
    use params::*;
    (
        (
            plane().prop_map(Shape::Plane),
            sphere().prop_map(Shape::Sphere),
            cuboid().prop_map(Shape::Box),
            round_box().prop_map(Shape::RoundBox),
            box_frame().prop_map(Shape::BoxFrame),
            torus().prop_map(Shape::Torus),
            capped_torus().prop_map(Shape::CappedTorus),
            link().prop_map(Shape::Link),
            cylinder().prop_map(Shape::Cylinder),
            infinite_cylinder().prop_map(Shape::InfiniteCylinder),
            capsule().prop_map(Shape::Capsule),
        ),
        (
            capped_cone().prop_map(Shape::CappedCone),
            round_cone().prop_map(Shape::RoundCone),
            pyramid().prop_map(Shape::Pyramid),
            octahedron().prop_map(Shape::Octahedron),
            hex_prism().prop_map(Shape::HexPrism),
            tri_prism().prop_map(Shape::TriPrism),
            ellipsoid().prop_map(Shape::Ellipsoid),
            triangle().prop_map(Shape::Triangle),
            convex_quad().prop_map(Shape::Quad),
            cut_sphere().prop_map(Shape::CutSphere),
            vesica().prop_map(Shape::Vesica),
        ),
    )
        .prop_map(|(a, b)| {
            vec![
                a.0, a.1, a.2, a.3, a.4, a.5, a.6, a.7, a.8, a.9, a.10, b.0, b.1, b.2, b.3, b.4, b.5, b.6, b.7, b.8,
                b.9, b.10,
            ]
        })
}

/// A smooth-blend polynomial.
pub fn blend() -> impl Strategy<Value = Blend> {
    prop_oneof![Just(Blend::Quadratic), Just(Blend::Cubic)]
}

/// Repeats `child` along the axes in `mask` (bit per axis) with cells that
/// hold its box (times `room` ≥ 1), forever or `count` times. The child is
/// returned alone when its box is infinite on every chosen axis.
pub fn make_repeat(child: Sdf, mask: u8, count: Option<[u32; 3]>, room: f32) -> Sdf {
    make_repeat_if(child, mask, count, room, false)
}

/// [`make_repeat`], but only over an exact child when `exact_only`.
fn make_repeat_if(child: Sdf, mask: u8, count: Option<[u32; 3]>, room: f32, exact_only: bool) -> Sdf {
    let compiled = compile(&child);
    if exact_only && compiled.root_node().exactness() != crate::sdf::Exactness::Exact {
        return child;
    }
    let b = compiled.bounds();
    let mut spacing = Vec3::ZERO;
    for a in 0..3 {
        if mask & (1 << a) != 0 && b.min[a].is_finite() && b.max[a].is_finite() {
            let half = b.min[a].abs().max(b.max[a].abs()).max(0.05);
            spacing[a] = 2.0 * half * room;
        }
    }
    if spacing == Vec3::ZERO {
        return child;
    }
    Sdf::Repeat {
        spacing,
        count,
        child: Box::new(child),
    }
}

/// Twists (or bends) `child` when its box is finite; otherwise returns it.
pub fn make_warp(child: Sdf, rate: f32, twist: bool) -> Sdf {
    if !compile(&child).bounds().is_finite() {
        return child;
    }
    if twist {
        Sdf::Twist(rate, Box::new(child))
    } else {
        Sdf::Bend(rate, Box::new(child))
    }
}

/// One random operator over trees from `inner`.
pub fn operator(inner: BoxedStrategy<Sdf>) -> BoxedStrategy<Sdf> {
    operator_if(inner, false)
}

/// [`operator`]; repetition only of exact children when `exact_repeats`.
fn operator_if(inner: BoxedStrategy<Sdf>, exact_repeats: bool) -> BoxedStrategy<Sdf> {
    let list = |lo: usize, hi: usize| prop::collection::vec(inner.clone(), lo..=hi);
    let one = || inner.clone().prop_map(Box::new);
    prop_oneof![
        2 => list(1, 3).prop_map(Sdf::Union),
        1 => list(2, 3).prop_map(Sdf::Intersect),
        1 => list(2, 3).prop_map(Sdf::Subtract),
        1 => list(2, 3).prop_map(Sdf::Xor),
        2 => (0.0f32..0.4, blend(), list(1, 4))
            .prop_map(|(k, blend, children)| Sdf::SmoothUnion { k, blend, children }),
        1 => (0.0f32..0.4, blend(), list(2, 3))
            .prop_map(|(k, blend, children)| Sdf::SmoothIntersect { k, blend, children }),
        1 => (0.0f32..0.4, blend(), list(2, 3))
            .prop_map(|(k, blend, children)| Sdf::SmoothSubtract { k, blend, children }),
        3 => (any_transform(), one()).prop_map(|(t, c)| Sdf::Transform(t, c)),
        1 => (0.0f32..0.3, one()).prop_map(|(r, c)| Sdf::Round(r, c)),
        1 => (0.01f32..0.2, one()).prop_map(|(t, c)| Sdf::Onion(t, c)),
        1 => (vec3(0.0, 1.0), one()).prop_map(|(h, c)| Sdf::Elongate(h, c)),
        1 => (prop::array::uniform3(any::<bool>()), one()).prop_map(|(m, c)| Sdf::Mirror(m, c)),
        1 => (
            inner.clone(),
            1u8..8,
            prop::option::of(prop::array::uniform3(1u32..4)),
            1.0f32..1.6
        )
            .prop_map(move |(c, m, n, room)| make_repeat_if(c, m, n, room, exact_repeats)),
        1 => (inner.clone(), -1.5f32..1.5, any::<bool>()).prop_map(|(c, k, t)| make_warp(c, k, t)),
        1 => one().prop_map(|c| Sdf::Material(0, c)),
    ]
    .boxed()
}

/// Random trees up to `depth` operators deep over every primitive kind.
pub fn tree(depth: u32) -> BoxedStrategy<Sdf> {
    shape(false)
        .prop_map(Sdf::Shape)
        .prop_recursive(depth, 24, 3, operator)
        .boxed()
}

/// [`tree`], repeating only exact children: repetition of a child that is
/// only a bound is not Lipschitz (see `lipschitz::repeat_of_a_bound_child_is_lipschitz`).
pub fn lipschitz_tree(depth: u32) -> BoxedStrategy<Sdf> {
    shape(false)
        .prop_map(Sdf::Shape)
        .prop_recursive(depth, 24, 3, |inner| operator_if(inner, true))
        .boxed()
}
