//! Renderer tests: depth against analytic ray intersections, the camera
//! conventions, and determinism across thread counts.

use super::*;
use crate::accel::AccelKind;
use crate::scene::Scene;
use crate::sdf::{Sdf, Transform};
use glam::{Quat, Vec3};

/// A scene of `root` seen by `camera`, lit by one directional light (also
/// used by the mesh tests).
pub(crate) fn scene_of(root: Sdf, camera: Camera) -> Scene {
    Scene {
        camera,
        lights: vec![Light::Directional {
            direction: Vec3::new(0.3, -1.0, 0.5),
            color: Vec3::ONE,
            intensity: 1.0,
            softness: 16.0,
        }],
        environment: Environment::default(),
        render: RenderSettings::default(),
        material_names: vec!["default".into()],
        tree: crate::compile::CompiledTree::new(&root, vec![Material::default()], Default::default()).unwrap(),
        root,
    }
}

fn settings(w: u32, h: u32) -> RenderSettings {
    RenderSettings {
        width: w,
        height: h,
        max_steps: 2048,
        hit_scale: 0.002,
        ..Default::default()
    }
}

fn run(scene: &Scene, s: &RenderSettings, threads: usize) -> (Film, RenderStats) {
    let sdf = scene.compile(AccelKind::Naive);
    render(
        scene,
        &sdf,
        s,
        &RenderOptions {
            threads,
            aovs: true,
            ..Default::default()
        },
    )
    .unwrap()
}

/// The camera ray, computed here from the documented formula (not by `Camera::ray`).
fn reference_ray(c: &Camera, i: u32, j: u32, w: u32, h: u32) -> (Vec3, Vec3) {
    let f = (c.look_at - c.position).normalize();
    let r = f.cross(c.up).normalize();
    let u = r.cross(f);
    let (su, sv) = (
        2.0 * (i as f32 + 0.5) / w as f32 - 1.0,
        1.0 - 2.0 * (j as f32 + 0.5) / h as f32,
    );
    let aspect = w as f32 / h as f32;
    match c.projection {
        Projection::Perspective => {
            let t = (c.fov_y.to_radians() / 2.0).tan();
            (c.position, (f + su * t * aspect * r + sv * t * u).normalize())
        }
        Projection::Orthographic => (
            c.position + su * c.height / 2.0 * aspect * r + sv * c.height / 2.0 * u,
            f,
        ),
    }
}

fn ray_sphere(o: Vec3, d: Vec3, c: Vec3, r: f32) -> Option<f32> {
    let oc = o - c;
    let b = oc.dot(d);
    let disc = b * b - (oc.length_squared() - r * r);
    (disc >= 0.0).then(|| -b - disc.sqrt()).filter(|t| *t > 0.0)
}

/// Slab test in the box's own frame.
fn ray_box(o: Vec3, d: Vec3, center: Vec3, rot: Quat, half: Vec3) -> Option<f32> {
    let inv = rot.inverse();
    let (lo, ld) = (inv * (o - center), inv * d);
    let (mut t0, mut t1) = (f32::NEG_INFINITY, f32::INFINITY);
    for a in 0..3 {
        let (ta, tb) = ((-half[a] - lo[a]) / ld[a], (half[a] - lo[a]) / ld[a]);
        t0 = t0.max(ta.min(tb));
        t1 = t1.min(ta.max(tb));
    }
    (t0 <= t1 && t0 > 0.0).then_some(t0)
}

fn depth_scene() -> (Sdf, impl Fn(Vec3, Vec3) -> Option<f32>) {
    let spheres = [
        (Vec3::new(-1.2, 0.3, 0.5), 0.8),
        (Vec3::new(1.4, -0.2, 1.5), 0.6),
        (Vec3::new(0.2, 1.1, -0.4), 0.35),
    ];
    let boxes = [
        (
            Vec3::new(0.1, -0.6, -0.2),
            Quat::from_rotation_y(0.6) * Quat::from_rotation_x(0.3),
            Vec3::new(0.5, 0.3, 0.4),
        ),
        (
            Vec3::new(1.0, 1.0, 0.8),
            Quat::from_rotation_z(0.8),
            Vec3::new(0.3, 0.6, 0.3),
        ),
        (Vec3::new(-0.5, -1.2, 1.8), Quat::IDENTITY, Vec3::new(1.5, 0.2, 0.6)),
    ];
    let mut kids: Vec<Sdf> = spheres.iter().map(|&(c, r)| Sdf::sphere(r).translate(c)).collect();
    kids.extend(boxes.iter().map(|&(c, q, h)| {
        Sdf::Transform(
            Transform {
                translation: c,
                rotation: q,
                scale: Vec3::ONE,
            },
            Box::new(Sdf::cuboid(h)),
        )
    }));
    let truth = move |o: Vec3, d: Vec3| {
        let s = spheres.iter().filter_map(|&(c, r)| ray_sphere(o, d, c, r));
        let b = boxes.iter().filter_map(|&(c, q, h)| ray_box(o, d, c, q, h));
        s.chain(b).reduce(f32::min)
    };
    (Sdf::union(kids), truth)
}

fn check_depth(camera: Camera) {
    let (root, truth) = depth_scene();
    let scene = scene_of(root, camera);
    let (w, h) = (96, 72);
    let (film, _) = run(&scene, &settings(w, h), 0);
    let fwd = (camera.look_at - camera.position).normalize();
    let mut bad = 0;
    let mut hits = 0;
    for j in 0..h {
        for i in 0..w {
            let (o, d) = reference_ray(&camera, i, j, w, h);
            let expect = truth(o, d).map(|t| (o + d * t - camera.position).dot(fwd));
            let got = film.depth[(j * w + i) as usize];
            let ok = match expect {
                Some(z) => {
                    hits += 1;
                    (got - z).abs() <= 1e-3 * z.abs()
                }
                None => got.is_infinite(),
            };
            bad += usize::from(!ok);
        }
    }
    let frac = bad as f64 / (w * h) as f64;
    assert!(
        hits > (w * h / 8) as usize,
        "the scene should cover the image ({hits} hits)"
    );
    assert!(
        frac <= 0.005,
        "{bad} of {} pixels ({:.2}%) disagree with the analytic depth",
        w * h,
        frac * 100.0
    );
}

#[test]
fn depth_matches_analytic_intersections_perspective() {
    check_depth(Camera {
        position: Vec3::new(0.5, 1.0, -6.0),
        look_at: Vec3::new(0.0, 0.0, 0.5),
        fov_y: 40.0,
        ..Default::default()
    });
}

#[test]
fn depth_matches_analytic_intersections_orthographic() {
    check_depth(Camera {
        position: Vec3::new(-2.0, 3.0, -6.0),
        look_at: Vec3::new(0.0, 0.0, 0.5),
        projection: Projection::Orthographic,
        height: 5.0,
        ..Default::default()
    });
}

#[test]
fn centre_ray_hits_look_at() {
    for projection in [Projection::Perspective, Projection::Orthographic] {
        let cam = Camera {
            position: Vec3::new(3.0, 2.0, -4.0),
            look_at: Vec3::new(0.5, 0.2, 1.0),
            projection,
            ..Default::default()
        };
        let f = cam.frame();
        let ray = cam.ray(&f, 50.0, 30.0, 100, 60);
        let to = cam.look_at - ray.origin;
        assert!(
            to.cross(ray.dir).length() < 1e-5 && to.dot(ray.dir) > 0.0,
            "{projection:?}"
        );
        // And in a render: an odd-sized image's centre pixel sees a sphere at look_at.
        let scene = scene_of(Sdf::sphere(0.25).translate(cam.look_at), cam);
        let (film, _) = run(&scene, &settings(41, 31), 1);
        let z = film.depth[(15 * 41 + 20) as usize];
        let expect = (cam.look_at - cam.position).length() - 0.25;
        assert!((z - expect).abs() < 1e-3 * expect, "{projection:?}: {z} vs {expect}");
    }
}

fn centroid(film: &Film) -> (f32, f32) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0.0);
    for j in 0..film.height {
        for i in 0..film.width {
            if film.depth[(j * film.width + i) as usize].is_finite() {
                sx += i as f32;
                sy += j as f32;
                n += 1.0;
            }
        }
    }
    assert!(n > 0.0, "nothing was hit");
    (sx / n, sy / n)
}

#[test]
fn right_is_right_and_row_zero_is_the_top() {
    let cam = Camera {
        position: Vec3::new(1.0, 1.0, -5.0),
        look_at: Vec3::new(0.0, 0.5, 0.0),
        ..Default::default()
    };
    let f = cam.frame();
    let (w, h) = (64, 48);
    let right = scene_of(Sdf::sphere(0.3).translate(cam.look_at + f.right * 1.2), cam);
    let (cx, cy) = centroid(&run(&right, &settings(w, h), 1).0);
    assert!(
        cx > w as f32 * 0.6 && (cy - h as f32 / 2.0).abs() < 3.0,
        "right: ({cx}, {cy})"
    );
    let up = scene_of(Sdf::sphere(0.3).translate(cam.look_at + f.up * 1.0), cam);
    let (cx, cy) = centroid(&run(&up, &settings(w, h), 1).0);
    assert!(
        cy < h as f32 * 0.4 && (cx - w as f32 / 2.0).abs() < 3.0,
        "up: ({cx}, {cy})"
    );
}

#[test]
fn thread_count_does_not_change_a_bit() {
    let (root, _) = depth_scene();
    let root = Sdf::union(vec![root, Sdf::plane(Vec3::Y, -1.5)]);
    let mut scene = scene_of(root, Camera::default());
    scene.lights.push(Light::Point {
        position: Vec3::new(2.0, 3.0, -2.0),
        color: Vec3::ONE,
        intensity: 10.0,
        softness: 8.0,
    });
    let s = RenderSettings {
        width: 80,
        height: 45,
        samples: 4,
        ..Default::default()
    };
    let bits = |f: &Film| -> Vec<u32> { f.color.iter().flat_map(|c| c.to_array()).map(f32::to_bits).collect() };
    let (one, st1) = run(&scene, &s, 1);
    for threads in [2, 4] {
        let (other, st) = run(&scene, &s, threads);
        assert_eq!(bits(&one), bits(&other), "{threads} threads");
        assert_eq!(
            one.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>(),
            other.depth.iter().map(|d| d.to_bits()).collect::<Vec<_>>()
        );
        assert_eq!(one.steps, other.steps);
        assert_eq!(
            (st1.evals, st1.primary_steps, st1.shadow_steps),
            (st.evals, st.primary_steps, st.shadow_steps)
        );
    }
}

#[test]
fn a_reused_film_is_written_whole() {
    // One film rendered into again, by another scene and with and without
    // AOVs, holds what a fresh film gets, bit for bit in every layer: no
    // pixel keeps the frame before's colour, depth, normal or steps. The
    // size (83 × 37) leaves part blocks and part bands at the edges.
    let (root, _) = depth_scene();
    let near = scene_of(root.translate(Vec3::new(0.0, 0.0, 1.0)), Camera::default());
    let far = scene_of(Sdf::sphere(0.3), Camera::default());
    let sdfs = [near.compile(AccelKind::Naive), far.compile(AccelKind::Naive)];
    let layers = |f: &Film| -> (Vec<u32>, Vec<u32>, Vec<u32>, Vec<u32>) {
        let v3 = |v: &[Vec3]| v.iter().flat_map(|c| c.to_array()).map(f32::to_bits).collect();
        (
            v3(&f.color),
            f.depth.iter().map(|d| d.to_bits()).collect(),
            v3(&f.normal),
            f.steps.clone(),
        )
    };
    let mut film = Film::new(0, 0);
    for (samples, aovs) in [(1, true), (4, true), (4, false), (1, false)] {
        let s = RenderSettings {
            width: 83,
            height: 37,
            samples,
            ..Default::default()
        };
        let opts = RenderOptions {
            threads: 2,
            aovs,
            ..Default::default()
        };
        for (scene, sdf) in [(&near, &sdfs[0]), (&far, &sdfs[1])] {
            render_into(scene, sdf, &s, &opts, &mut film).unwrap();
            let (fresh, _) = render(scene, sdf, &s, &opts).unwrap();
            assert_eq!(layers(&film), layers(&fresh), "{samples} spp, aovs {aovs}");
        }
    }
    assert!(film.depth.iter().any(|d| d.is_finite()) && film.depth.iter().any(|d| d.is_infinite()));
}

#[test]
fn supersampling_averages_a_stratified_grid() {
    // Half the pixel covered by a large box edge: 4 spp gives an intermediate value.
    let cam = Camera {
        position: Vec3::new(0.0, 0.0, -5.0),
        look_at: Vec3::ZERO,
        projection: Projection::Orthographic,
        height: 2.0,
        ..Default::default()
    };
    let mut scene = scene_of(
        Sdf::cuboid(Vec3::new(10.0, 10.0, 0.1)).translate(Vec3::new(9.5, 0.0, 0.0)),
        cam,
    );
    scene.environment.ambient = 0.0;
    scene.lights = vec![];
    scene.tree.materials[0].emission = Vec3::ONE;
    scene.tree.materials[0].color = Vec3::ZERO;
    // A 2-pixel image 2 units wide, looking along +Z, so right is −X: pixel 0
    // spans x in [0, 1], pixel 1 spans [−1, 0]. The box covers x > −0.5: pixel 0
    // fully, pixel 1 in two of its four samples.
    let s = RenderSettings {
        width: 2,
        height: 1,
        samples: 4,
        ao: false,
        shadows: false,
        ..Default::default()
    };
    let (film, _) = run(&scene, &s, 1);
    let sky = scene.environment.sky(Vec3::Z);
    let expect = 0.5 * Vec3::ONE + 0.5 * sky;
    assert!(
        (film.color[1] - expect).abs().max_element() < 1e-4,
        "{:?} vs {expect:?}",
        film.color[1]
    );
    assert!(
        (film.color[0] - Vec3::ONE).abs().max_element() < 1e-4,
        "{:?}",
        film.color[0]
    );
}

#[test]
fn over_relaxation_keeps_the_depth() {
    let (root, _) = depth_scene();
    let scene = scene_of(
        root,
        Camera {
            position: Vec3::new(0.5, 1.0, -6.0),
            look_at: Vec3::new(0.0, 0.0, 0.5),
            ..Default::default()
        },
    );
    let plain = settings(64, 48);
    let relaxed = RenderSettings {
        over_relaxation: 1.6,
        ..plain
    };
    let (a, _) = run(&scene, &plain, 0);
    let (b, _) = run(&scene, &relaxed, 0);
    let agree = a
        .depth
        .iter()
        .zip(&b.depth)
        .filter(|(x, y)| (x.is_infinite() && y.is_infinite()) || (*x - *y).abs() <= 1e-3 * x.abs())
        .count();
    assert!(
        agree as f64 >= 0.995 * a.depth.len() as f64,
        "{agree} of {} depths agree",
        a.depth.len()
    );
}

#[test]
fn a_lipschitz_bound_above_one_scales_the_step() {
    let sdf = crate::field::CompiledSdf::new(&Sdf::sphere(1.0)).unwrap();
    let mut m = Marcher::new(&sdf, 64, 10.0, 1.0);
    assert_eq!(m.step_scale, 1.0);
    // A field claiming L = 2 must step half as far: twice the steps to reach the sphere head-on.
    let ray = Ray {
        origin: Vec3::new(0.0, 0.0, -5.0),
        dir: Vec3::Z,
    };
    let fp = Footprint { angle: 0.0, size: 1e-4 };
    let h1 = m.march(&ray, &fp, &mut Default::default());
    m.step_scale = 0.5;
    let h2 = m.march(&ray, &fp, &mut Default::default());
    assert!(h1.hit && h2.hit && (h1.t - 4.0).abs() < 1e-3 && (h2.t - 4.0).abs() < 1e-3);
    assert!(h2.steps > h1.steps, "{} vs {}", h2.steps, h1.steps);
}

/// The common CSG scene of `../shared/peers` (two spheres and a box minus
/// a cylinder, orthographic from above): rays run beside the box's faces
/// and through the hole.
const CREEPING: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/creeping.json"));

/// The clearance test changes no hit, only the steps of misses: every
/// ray stops where it stops without it, bit for bit, in fewer steps or as
/// many; the creeping misses take far fewer.
#[test]
fn the_clearance_test_changes_no_hit() {
    let scene = crate::scene::parse(CREEPING).unwrap();
    for accel in [AccelKind::Naive, AccelKind::Cells] {
        let sdf = scene.compile(accel);
        let on = Marcher::new(&sdf, 512, 100.0, 1.0);
        assert!(on.clearance, "the common scene's program is bounded");
        let off = Marcher { clearance: false, ..on };
        let (w, h) = (96, 96);
        let (angle, size) = scene.camera.pixel_footprint(h);
        let fp = Footprint { angle, size };
        let frame = scene.camera.frame();
        let (mut steps_on, mut steps_off) = (0, 0);
        for i in 0..w * h {
            let ray = scene
                .camera
                .ray(&frame, (i % w) as f32 + 0.5, (i / w) as f32 + 0.5, w, h);
            let a = on.march(&ray, &fp, &mut Default::default());
            let b = off.march(&ray, &fp, &mut Default::default());
            assert_eq!(
                (a.hit, a.t.to_bits(), a.refine),
                (b.hit, b.t.to_bits(), b.refine),
                "ray {i}"
            );
            assert!(a.steps <= b.steps, "ray {i}: {} steps against {}", a.steps, b.steps);
            if a.hit {
                assert_eq!(a.steps, b.steps, "ray {i} hit");
            }
            steps_on += a.steps;
            steps_off += b.steps;
        }
        assert!(
            5 * steps_on < 4 * steps_off,
            "{accel}: {steps_on} steps against {steps_off}"
        );
    }
}

/// The clearance test of a block of rays (an 8×8 tile's, as
/// [`Integrator::pixels`] runs it before the block's march) clears only
/// blocks whose every ray misses, traced alone without the test; on the
/// common scene it clears most of the blocks whose rays enter the scene's
/// box and miss, and none of those with a hit.
#[test]
fn a_block_clears_only_where_every_ray_misses() {
    let scene = crate::scene::parse(CREEPING).unwrap();
    let sdf = scene.compile(AccelKind::Cells);
    let on = Marcher::new(&sdf, 512, 100.0, 1.0);
    let off = Marcher { clearance: false, ..on };
    let (w, h) = (96u32, 96u32);
    let (angle, size) = scene.camera.pixel_footprint(h);
    let fp = Footprint { angle, size };
    let frame = scene.camera.frame();
    let (mut cleared, mut missed, mut entered) = (0, 0, 0);
    for (bx, by) in (0..w / 8).flat_map(|x| (0..h / 8).map(move |y| (x, y))) {
        let rays: Vec<Ray> = (0..64)
            .map(|k| {
                let (i, j) = (bx * 8 + k % 8, by * 8 + k / 8);
                scene.camera.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h)
            })
            .collect();
        let alone: Vec<Hit> = rays
            .iter()
            .map(|r| off.march(r, &fp, &mut Default::default()))
            .collect();
        let misses = alone.iter().all(|h| !h.hit);
        let enter = alone.iter().any(|h| h.steps > 0);
        let clear = on.block_misses(&rays, &fp);
        assert!(!clear || misses, "block ({bx}, {by}) cleared with a hit");
        missed += (misses && enter) as u32;
        entered += enter as u32;
        cleared += clear as u32;
    }
    assert!(
        entered > missed && 2 * cleared > missed,
        "{cleared} blocks cleared of {missed} that enter the box and miss ({entered} enter it)"
    );
}

/// Rays traced together (64 in flight, their points evaluated on lanes)
/// stop where each stops traced alone, bit for bit, and so do shadow rays:
/// on a generated forest (binary smooth unions, cells) and on the showcase
/// (repetitions, a ground plane outside the grid).
#[test]
fn rays_traced_together_stop_where_each_stops_alone() {
    let forest = crate::generate::generate(crate::generate::Family::Forest, 60, 3);
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/showcase.json");
    let scenes = [
        crate::scene::parse(&forest).unwrap(),
        crate::scene::load(std::path::Path::new(dir)).unwrap(),
    ];
    for scene in scenes {
        let sdf = scene.compile(AccelKind::Cells);
        let m = Marcher::new(&sdf, 512, 200.0, 1.2);
        let (w, h) = (48, 27);
        let (angle, size) = scene.camera.pixel_footprint(h);
        let fp = Footprint { angle, size };
        let frame = scene.camera.frame();
        let rays: Vec<Ray> = (0..w * h)
            .map(|i| {
                scene
                    .camera
                    .ray(&frame, (i % w) as f32 + 0.3, (i / w) as f32 + 0.6, w, h)
            })
            .collect();
        let mut together = vec![Hit::miss(0); rays.len()];
        m.march_all(&rays, &fp, &mut together, &mut Default::default());
        let alone: Vec<Hit> = rays.iter().map(|r| m.march(r, &fp, &mut Default::default())).collect();
        assert_eq!(together, alone);
        assert!(alone.iter().filter(|h| h.hit).count() > rays.len() / 4);

        // Shadow rays from the hits towards the light, together and alone.
        let l = Vec3::new(-0.4, 1.0, -0.3).normalize();
        let mut shadows: Vec<shade::Shadow> = (rays.iter().zip(&alone).filter(|(_, h)| h.hit))
            .map(|(r, h)| shade::Shadow::new(r.at(h.t) + 0.01 * l, l, 0.0, 50.0, 16.0, 512))
            .collect();
        let mut single = shadows.clone();
        shade::soft_shadows(&sdf, &mut shadows, &mut Default::default());
        for s in &mut single {
            while let Some(p) = s.point() {
                s.advance(sdf.distance(p, &mut Default::default()));
            }
        }
        let a: Vec<(f32, u32)> = shadows.iter().map(|s| s.result()).collect();
        let b: Vec<(f32, u32)> = single.iter().map(|s| s.result()).collect();
        assert_eq!(a, b);
        assert!(
            a.iter().any(|r| r.0 == 0.0) && a.iter().any(|r| r.0 > 0.5),
            "some shadowed, some lit"
        );
    }
}

/// The march's start in a grounded scene ([`march::Approach`]) loses
/// nothing: sampled every 1/1000 of the way along rays from the camera and
/// from random points around the scene, the field before the start is
/// positive (no surface is crossed) and at or above the footprint, except
/// where it is the ground's own value (the march would then have refined
/// onto the ground's root, which is where the approach starts); past a
/// shadow ray's early end nothing could block it. And it skips
/// something: the rays from the camera start on average well past their
/// origin.
#[test]
fn no_footprint_test_passes_before_the_approach_starts() {
    use crate::generate::{generate, Family};
    for (family, n) in [(Family::Forest, 40), (Family::Chain, 60), (Family::Csg, 30)] {
        let scene = crate::scene::parse(&generate(family, n, 4)).unwrap();
        let sdf = scene.compile(AccelKind::Naive);
        let a = march::Approach::of(&sdf).unwrap_or_else(|| panic!("{family:?}: a grounded scene"));
        let (n_g, h_g) = a.ground;
        // A wide footprint (a 40×22 image), so that near misses count.
        let (w, h) = (40, 22);
        let (angle, size) = scene.camera.pixel_footprint(h);
        let fp = Footprint { angle, size };
        let frame = scene.camera.frame();
        let mut rays: Vec<Ray> = (0..w * h)
            .map(|i| {
                scene
                    .camera
                    .ray(&frame, (i % w) as f32 + 0.5, (i / w) as f32 + 0.5, w, h)
            })
            .collect();
        let camera_rays = rays.len();
        let (c, r) = (a.near.center(), a.near.extent().length());
        let mut rng = 0x2545_f491_u32;
        let mut next = || {
            rng ^= rng << 13;
            rng ^= rng >> 17;
            rng ^= rng << 5;
            rng as f32 / u32::MAX as f32 * 2.0 - 1.0
        };
        for _ in 0..400 {
            let o = c + Vec3::new(next(), next().abs(), next()) * r;
            let d = Vec3::new(next(), next(), next()).normalize_or(Vec3::X);
            rays.push(Ray { origin: o, dir: d });
        }
        let mut skipped = 0.0;
        for (i, ray) in rays.iter().enumerate() {
            let start = a.start(ray, &fp, 1.0);
            if i < camera_rays && start.is_finite() {
                skipped += start / camera_rays as f32;
            }
            let end = start.min(4.0 * r + (ray.origin - c).length());
            for k in 0..1000 {
                let t = end * k as f32 / 1000.0;
                if t >= start {
                    break;
                }
                let p = ray.at(t);
                let f = sdf.distance(p, &mut Default::default());
                let ground = p.dot(n_g) - h_g;
                assert!(
                    f > 0.0,
                    "{family:?}: ray {i} crosses the surface at t = {t} before its start {start}"
                );
                assert!(
                    f >= fp.at(t) || f == ground,
                    "{family:?}: ray {i} passes within the footprint at t = {t} (f = {f}) before its start {start}"
                );
            }
        }
        // A shadow ray that ends early could not be blocked past its end.
        for (i, ray) in rays.iter().enumerate() {
            let end = a.shadow_end(ray);
            if !end.is_finite() {
                continue;
            }
            for k in 1..=1000 {
                let t = end + 4.0 * r * k as f32 / 1000.0;
                let f = sdf.distance(ray.at(t), &mut Default::default());
                assert!(
                    f > 1e-4 * (1.0 + t),
                    "{family:?}: shadow ray {i} would be blocked at {t}, past its end {end}"
                );
            }
        }
        // Past where a ray leaves the near box, likewise: nothing but the
        // ground's own value passes the footprint test, so the walk may go
        // straight to the ground's root.
        let mut left = 0;
        for (i, ray) in rays.iter().enumerate() {
            let t_end = 4.0 * r + (ray.origin - c).length();
            let (exit, ground) = a.leave(ray, &fp, 1.0, t_end);
            let end = ground.min(t_end);
            left += (exit < end) as u32;
            for k in 1..1000 {
                let t = exit + (end - exit) * k as f32 / 1000.0;
                if !(t < end) {
                    break;
                }
                let p = ray.at(t);
                let f = sdf.distance(p, &mut Default::default());
                assert!(
                    f > 0.0 && (f >= fp.at(t) || f == p.dot(n_g) - h_g),
                    "{family:?}: ray {i} at t = {t} (f = {f}) past its exit {exit}, before the ground {ground}"
                );
            }
        }
        assert!(
            left as usize > rays.len() / 4,
            "{family:?}: {left} rays leave the near box"
        );
        let to_box = (scene.camera.position - c).length() - 0.5 * r;
        assert!(
            skipped > 0.5 * to_box,
            "{family:?}: the camera rays skip only {skipped} on average"
        );
    }
}

#[test]
fn ray_box_finds_where_a_ray_crosses_a_box() {
    // Against the points of the ray: the midpoint of the span is inside the
    // box (or on it), points just outside the span along the ray are not,
    // and a miss has no point inside among many; rays parallel to a face,
    // starting inside, or with the box behind them included.
    let mut r = crate::accel::testing::Rng::new(3);
    let b = crate::geom::Aabb::new(Vec3::new(-1.0, -0.5, -2.0), Vec3::new(1.5, 0.5, 0.25));
    let inside = |p: Vec3| (p.cmpge(b.min - 1e-4) & p.cmple(b.max + 1e-4)).all();
    let strictly = |p: Vec3| (p.cmpgt(b.min + 1e-4) & p.cmplt(b.max - 1e-4)).all();
    let mut spans = 0;
    for i in 0..4000 {
        let origin = Vec3::new(r.range(-4.0, 4.0), r.range(-4.0, 4.0), r.range(-4.0, 4.0));
        let mut dir = Vec3::new(r.range(-1.0, 1.0), r.range(-1.0, 1.0), r.range(-1.0, 1.0));
        // A quarter of the rays run parallel to one or two axes' slabs.
        if i % 4 == 0 {
            dir[r.below(3)] = 0.0;
        }
        if i % 16 == 0 {
            dir[r.below(3)] = 0.0;
        }
        let Some(dir) = dir.try_normalize() else { continue };
        let ray = Ray { origin, dir };
        match march::ray_box(&ray, &b) {
            Some((t0, t1)) => {
                spans += 1;
                assert!(0.0 <= t0 && t0 <= t1, "{ray:?}: {t0} {t1}");
                assert!(inside(ray.at(0.5 * (t0 + t1))), "{ray:?}: {t0} {t1}");
                assert!(t0 == 0.0 || !strictly(ray.at(t0 - 1e-3)), "{ray:?}: enters at {t0}");
                assert!(!strictly(ray.at(t1 + 1e-3)), "{ray:?}: leaves at {t1}");
            }
            None => {
                let seen = (0..2000).map(|k| k as f32 * 0.01).find(|&t| strictly(ray.at(t)));
                assert!(seen.is_none(), "{ray:?} misses, but is inside at t = {seen:?}");
            }
        }
    }
    assert!(spans > 200, "{spans} rays cross the box");
}
