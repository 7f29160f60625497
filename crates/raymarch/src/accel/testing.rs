//! Test support shared by the BVH and KD-tree tests: random scenes built with
//! the [`Sdf`] builders, and the checks against the naive reference.

use super::AccelKind;
use crate::accel::{Blender, Counters, Gather, Nearest};
use crate::compile::CompileLimits;
use crate::field::CompiledSdf;
use crate::material::Material;
use crate::op;
use crate::sdf::shape::{Ellipsoid, Shape};
use crate::sdf::{Blend, Sdf};
use glam::{Quat, Vec3};
use proptest::prelude::*;
use proptest::test_runner::Config;

/// A small deterministic generator (splitmix64), so that proptest only has
/// to draw a seed and a size.
pub(crate) struct Rng(u64);

impl Rng {
    pub(crate) fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub(crate) fn unit(&mut self) -> f32 {
        (self.next_u64() >> 40) as f32 / (1u64 << 24) as f32
    }

    /// Uniform in [a, b).
    pub(crate) fn range(&mut self, a: f32, b: f32) -> f32 {
        a + (b - a) * self.unit()
    }

    /// Uniform in 0..n.
    pub(crate) fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    pub(crate) fn chance(&mut self, p: f32) -> bool {
        self.unit() < p
    }

    /// Uniform in the unit ball.
    pub(crate) fn in_ball(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.range(-1.0, 1.0), self.range(-1.0, 1.0), self.range(-1.0, 1.0));
            if v.length_squared() <= 1.0 {
                return v;
            }
        }
    }

    /// Uniform on the unit sphere.
    pub(crate) fn direction(&mut self) -> Vec3 {
        loop {
            let v = self.in_ball();
            if v.length_squared() > 1e-4 {
                return v.normalize();
            }
        }
    }

    pub(crate) fn rotation(&mut self) -> Quat {
        Quat::from_axis_angle(self.direction(), self.range(0.0, std::f32::consts::TAU)).normalize()
    }
}

/// The naive reference and an accelerated compile of the same tree.
pub(crate) struct Scenes {
    pub(crate) naive: CompiledSdf,
    pub(crate) accel: CompiledSdf,
}

impl Scenes {
    pub(crate) fn new(sdf: &Sdf, materials: Vec<Material>, kind: AccelKind) -> Scenes {
        let compile = |k| CompiledSdf::with(sdf, materials.clone(), k, CompileLimits::default()).expect("compiles");
        Scenes {
            naive: compile(AccelKind::Naive),
            accel: compile(kind),
        }
    }

    /// `n × n` spheres of radius 0.3 on a unit grid in the XZ plane.
    pub(crate) fn grid(n: usize, kind: AccelKind) -> Scenes {
        Scenes::new(&grid(n), vec![Material::default()], kind)
    }
}

fn grid(n: usize) -> Sdf {
    Sdf::union(
        (0..n * n)
            .map(|i| Sdf::sphere(0.3).translate(Vec3::new((i % n) as f32, 0.0, (i / n) as f32)))
            .collect(),
    )
}

/// A material that differs from every other index's.
fn material(i: u32) -> Material {
    let f = |x: f32| (i as f32 * x).fract();
    Material {
        color: Vec3::new(f(0.618_034), f(0.414_213_5), f(0.732_050_8)),
        emission: Vec3::splat(i as f32),
        ..Material::default()
    }
}

/// A random scene: objects of every kind, each with its own material, in
/// nested unions and smooth unions, over a plane.
pub(crate) struct RandomScene {
    pub(crate) sdf: Sdf,
    pub(crate) materials: Vec<Material>,
    /// Where the objects are.
    pub(crate) centers: Vec<Vec3>,
    /// The objects lie roughly within this distance of the origin.
    pub(crate) radius: f32,
}

struct Gen {
    r: Rng,
    next_material: u32,
    centers: Vec<Vec3>,
}

impl Gen {
    fn material(&mut self) -> u32 {
        self.next_material += 1;
        self.next_material - 1
    }

    fn object(&mut self, at: Vec3) -> Sdf {
        let r = &mut self.r;
        let s = r.range(0.05, 0.45);
        let mut half = || Vec3::new(r.range(0.3, 1.0), r.range(0.3, 1.0), r.range(0.3, 1.0)) * s;
        let h = half();
        let stretch = half() / s * 1.6;
        let shape = match r.below(8) {
            0 => Sdf::sphere(s),
            1 => Sdf::cuboid(h),
            2 => Sdf::cuboid(h).rotate(r.rotation()),
            3 => Sdf::torus(s, s * r.range(0.15, 0.5)).rotate(r.rotation()),
            4 => Sdf::Shape(Shape::Ellipsoid(Ellipsoid { radii: h })).rotate(r.rotation()),
            5 => Sdf::sphere(s).scale(stretch),
            6 => Sdf::cuboid(h).scale(stretch).rotate(r.rotation()),
            _ => Sdf::cylinder(s * 0.6, s).rotate(r.rotation()),
        };
        self.centers.push(at);
        let m = self.material();
        shape.translate(at).material(m)
    }

    /// `n` objects around `center`, some grouped in nested (smooth) unions.
    fn items(&mut self, n: usize, center: Vec3, radius: f32, depth: u32) -> Vec<Sdf> {
        if depth == 0 || n <= 3 || self.r.chance(0.25) {
            return (0..n)
                .map(|_| {
                    let at = center + self.r.in_ball() * radius;
                    self.object(at)
                })
                .collect();
        }
        let parts = (2 + self.r.below(10)).min(n);
        let w: Vec<f32> = (0..parts).map(|_| self.r.unit() + 0.05).collect();
        let total: f32 = w.iter().sum();
        let mut sizes: Vec<usize> = w.iter().map(|x| (n as f32 * x / total) as usize).collect();
        sizes[0] += n - sizes.iter().sum::<usize>();
        let mut out = Vec::new();
        for size in sizes.into_iter().filter(|&s| s > 0) {
            let c = center + self.r.in_ball() * radius * 0.7;
            let sub = radius * (size as f32 / n as f32).cbrt().max(0.15);
            let kids = self.items(size, c, sub, depth - 1);
            match self.r.below(4) {
                0 => out.extend(kids),
                1 => out.push(Sdf::union(kids)),
                _ => out.push(Sdf::SmoothUnion {
                    k: self.r.range(0.01, 0.25),
                    blend: if self.r.chance(0.5) {
                        Blend::Quadratic
                    } else {
                        Blend::Cubic
                    },
                    children: kids,
                }),
            }
        }
        out
    }
}

pub(crate) fn random_scene(seed: u64, n: usize) -> RandomScene {
    let radius = 1.2 * (n as f32).cbrt().max(1.0);
    let mut g = Gen {
        r: Rng::new(seed),
        next_material: 1,
        centers: Vec::new(),
    };
    let mut top = g.items(n, Vec3::ZERO, radius, 3);
    let normal = (Vec3::Y + 0.3 * g.r.in_ball()).normalize();
    let m = g.material();
    top.push(Sdf::plane(normal, -0.8 * radius).material(m));
    if g.r.chance(0.3) {
        // Infinite repetition: a box unbounded on two axes.
        let spacing = radius.max(1.0) * 0.7;
        let m = g.material();
        top.push(
            Sdf::Repeat {
                spacing: Vec3::new(spacing, 0.0, spacing),
                count: None,
                child: Box::new(Sdf::sphere(0.2).translate(Vec3::Y * 1.1 * radius)),
            }
            .material(m),
        );
    }
    RandomScene {
        sdf: Sdf::union(top),
        materials: (0..g.next_material).map(material).collect(),
        centers: g.centers,
        radius,
    }
}

/// Property-test settings: the SDF tests' ([`crate::sdf::tests::config`]:
/// `PROPTEST_CASES`, a fixed seed unless `PROPTEST_RNG_SEED`), with shorter
/// shrinking.
pub(crate) fn config(cases: u32) -> Config {
    Config {
        max_shrink_iters: 64,
        ..crate::sdf::tests::config(cases)
    }
}

/// A point inside the scene, in or near an object, or far from everything.
fn point(r: &mut Rng, sc: &RandomScene) -> Vec3 {
    let near = |r: &mut Rng| sc.centers[r.below(sc.centers.len())];
    match r.below(20) {
        0..=7 => r.in_ball() * sc.radius * 1.3,
        8..=13 => near(r) + r.in_ball() * 0.4,
        14..=16 => near(r),
        _ => r.direction() * sc.radius * r.range(2.0, 20.0),
    }
}

/// The accelerated distance and material equal the naive ones.
pub(crate) fn check_equal(kind: AccelKind, seed: u64, n: usize, points: usize) -> Result<(), TestCaseError> {
    let sc = random_scene(seed, n);
    let s = Scenes::new(&sc.sdf, sc.materials.clone(), kind);
    if n >= 1000 {
        prop_assert!(!s.accel.accels.unions.is_empty());
    }
    let mut r = Rng::new(seed ^ 0x5eed);
    let (mut cn, mut ca) = (Counters::default(), Counters::default());
    for i in 0..points {
        let p = point(&mut r, &sc);
        let (dn, mn) = s.naive.surface(p, &mut cn);
        let (da, ma) = s.accel.surface(p, &mut ca);
        prop_assert!(
            (dn - da).abs() <= 1e-5,
            "seed {seed}, n {n}, at {p:?}: naive {dn}, {kind} {da}"
        );
        prop_assert_eq!(mn, ma, "seed {}, n {}, at {:?}", seed, n, p);
        if i % 4 == 0 {
            let dn = s.naive.distance(p, &mut cn);
            let da = s.accel.distance(p, &mut ca);
            prop_assert!((dn - da).abs() <= 1e-5, "distance at {p:?}: {dn} vs {da}");
        }
    }
    if n >= 1000 {
        prop_assert!(ca.evals * 5 < cn.evals, "{kind}: {ca:?} vs naive {cn:?}");
    }
    Ok(())
}

/// The distance of the scene's root union at `p`, queried with `far`.
pub(crate) fn distance_far(s: &CompiledSdf, p: Vec3, far: f32, c: &mut Counters) -> f32 {
    let n = s.root_node();
    match n.op {
        op::UNION if n.count > 2 => {
            let mut g = Nearest::new(());
            s.root_union_query(p, far, c, &mut g);
            g.finish().0
        }
        op::SMOOTH_UNION if n.count > 2 => {
            let mut g = Blender::new(n.params[0], Blend::from_code(n.params[1]), ());
            s.root_union_query(p, far, c, &mut g);
            g.finish().0
        }
        _ => s.distance(p, c),
    }
}

const HIT: f32 = 1e-5;

/// Sphere tracing: the distance along the ray to the first point closer than
/// [`HIT`] to a surface.
fn march(mut f: impl FnMut(Vec3) -> f32, o: Vec3, dir: Vec3, tmax: f32) -> Option<f32> {
    let mut t = 0.0;
    for _ in 0..5000 {
        let d = f(o + dir * t);
        if d < HIT {
            return Some(t);
        }
        t += d;
        if t > tmax {
            return None;
        }
    }
    None
}

fn same_hit(a: Option<f32>, b: Option<f32>) -> bool {
    match (a, b) {
        (None, None) => true,
        (Some(a), Some(b)) => (a - b).abs() <= 1e-4,
        _ => false,
    }
}

/// Rays marched with the accelerator hit where the naive ones do, and with
/// a finite `far` every step stays at or below the naive distance.
pub(crate) fn check_march(kind: AccelKind, seed: u64, n: usize, rays: usize) -> Result<(), TestCaseError> {
    let sc = random_scene(seed, n);
    let s = Scenes::new(&sc.sdf, sc.materials.clone(), kind);
    let mut r = Rng::new(seed ^ 0x7a75);
    let mut c = Counters::default();
    let tmax = 8.0 * sc.radius;
    let far = 0.25;
    let mut differ = 0;
    for _ in 0..rays {
        let (o, dir) = if r.chance(0.7) {
            let o = r.direction() * 2.0 * sc.radius;
            (o, (r.in_ball() * sc.radius - o).normalize())
        } else {
            (r.in_ball() * sc.radius, r.direction())
        };
        let naive = march(|p| s.naive.distance(p, &mut c), o, dir, tmax);
        let exact = march(|p| s.accel.distance(p, &mut c), o, dir, tmax);
        prop_assert!(
            same_hit(naive, exact),
            "seed {seed}, n {n}, ray {o:?} {dir:?}: naive {naive:?}, {kind} {exact:?}"
        );
        let mut worst: Option<(Vec3, f32, f32)> = None;
        let mut cn = Counters::default();
        let bounded = march(
            |p| {
                let d = distance_far(&s.accel, p, far, &mut c);
                let dn = s.naive.distance(p, &mut cn);
                if d > dn + 1e-5 * (1.0 + dn.abs()) {
                    worst = Some((p, d, dn));
                }
                d
            },
            o,
            dir,
            tmax,
        );
        prop_assert!(
            worst.is_none(),
            "seed {seed}, n {n}: a step of {kind} with far = {far} overshoots: {worst:?}"
        );
        if let Some(t) = bounded {
            let dn = s.naive.distance(o + dir * t, &mut cn);
            prop_assert!(dn < HIT, "seed {seed}, n {n}: false hit at {t} (naive {dn})");
        }
        // Grazing rays may pass within HIT of a surface for one marcher only.
        differ += !same_hit(naive, bounded) as usize;
    }
    prop_assert!(
        differ * 20 <= rays.max(20),
        "seed {seed}, n {n}: {differ} of {rays} rays hit elsewhere with far = {far}"
    );
    Ok(())
}

/// With a finite `far`, a query returns the exact value below `far` and a
/// value in `[far, exact]` above it, skipping the work far from the objects.
pub(crate) fn check_far_bound(kind: AccelKind) {
    let spheres = |n: usize| grid(n).into_children();
    let scenes = [
        Sdf::union(spheres(12)),
        Sdf::SmoothUnion {
            k: 0.1,
            blend: Blend::Cubic,
            children: spheres(12),
        },
        Sdf::union(spheres(12).into_iter().chain([Sdf::plane(Vec3::Y, -5.0)]).collect()),
    ];
    let mut r = Rng::new(99);
    for sdf in &scenes {
        let s = Scenes::new(sdf, vec![Material::default()], kind);
        assert!(!s.accel.accels.unions.is_empty());
        // Far above the grid: nothing is evaluated but the plane.
        let mut c = Counters::default();
        let p = Vec3::new(5.0, 20.0, 5.0);
        let d = distance_far(&s.accel, p, 1.0, &mut c);
        let dn = s.naive.distance(p, &mut Counters::default());
        assert!((1.0..=dn).contains(&d), "{d} vs naive {dn}");
        assert!(c.evals <= 1, "{c:?}");
        for far in [0.05, 0.5, 2.0, 8.0] {
            for _ in 0..2000 {
                let p = Vec3::new(r.range(-10.0, 22.0), r.range(-8.0, 12.0), r.range(-10.0, 22.0));
                let d = distance_far(&s.accel, p, far, &mut c);
                let dn = s.naive.distance(p, &mut c);
                let de = distance_far(&s.accel, p, f32::INFINITY, &mut c);
                assert_eq!(de, dn, "exact at {p:?}");
                if dn < far {
                    assert_eq!(d, dn, "below far at {p:?}");
                } else {
                    assert!(d <= dn + 1e-5 && d >= far - 1e-5, "{d} vs {dn} at {p:?}");
                }
            }
        }
    }
}
