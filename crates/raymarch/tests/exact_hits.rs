//! Exact hits (the marcher's refinement): the depth and normal AOVs against
//! analytic intersections (tests/common/exact.rs), perspective and
//! orthographic, at 64×36 and at 1280×720, with a ground plane seen at
//! grazing angles. Depth within 1e-4 relative on ≥ 99.5 % of the pixels that
//! count, normals within 1e-3 radians (plus the tetrahedron's own error on a
//! curved face) on ≥ 99 % of interior pixels; see tests/common/exact.rs for
//! which pixels count.

#[path = "common/exact.rs"]
mod exact;
#[path = "common/icosphere.rs"]
mod icosphere;

use icosphere::icosphere;

use raymarch::accel::AccelKind;
use raymarch::render::{render, RenderOptions};

fn check(ortho: bool, w: u32, h: u32) -> exact::Report {
    let scene = raymarch::scene::parse(&exact::scene_json(ortho, w, h)).unwrap();
    let s = scene.render;
    let sdf = scene.compile(AccelKind::Bvh);
    let opts = RenderOptions {
        aovs: true,
        ..Default::default()
    };
    let (film, stats) = render(&scene, &sdf, &s, &opts).unwrap();
    let rep = exact::compare(&film, &scene.camera, w, h, s.max_steps, s.max_distance, 1e-4, 1e-3);
    let per_hit = stats.refine_steps as f64 / stats.hits.max(1) as f64;
    let projection = if ortho { "orthographic" } else { "perspective" };
    rep.assert_exact(
        &format!("{projection} {w}x{h} ({per_hit:.2} refinement evaluations a hit)"),
        w * h,
    );
    rep
}

#[test]
fn perspective_small() {
    check(false, 64, 36);
}

#[test]
fn orthographic_small() {
    check(true, 64, 36);
}

#[test]
fn perspective_720p() {
    check(false, 1280, 720);
}

#[test]
fn orthographic_720p() {
    check(true, 1280, 720);
}

/// Without the refinement the same comparison fails (the test can fail):
/// the march stops within a footprint, far from 1e-4 at grazing angles.
#[test]
fn unrefined_depth_is_not_exact() {
    let (w, h) = (64, 36);
    let mut scene = raymarch::scene::parse(&exact::scene_json(false, w, h)).unwrap();
    scene.render.refine = false;
    let sdf = scene.compile(AccelKind::Bvh);
    let opts = RenderOptions {
        aovs: true,
        ..Default::default()
    };
    let (film, _) = render(&scene, &sdf, &scene.render, &opts).unwrap();
    let rep = exact::compare(&film, &scene.camera, w, h, 256, 100.0, 1e-4, 1e-3);
    assert!(rep.depth_fraction() < 0.9, "{rep:?}");
}

/// A tessellated sphere (5,120 triangles, OBJ) at 160×120: every interior
/// pixel's depth puts its hit between the mesh's inner sphere and the unit
/// sphere (the tessellation bound), on ≥ 99 % of them. fb0f015 managed 45 %.
#[test]
fn tessellated_sphere_depth_within_the_tessellation_bound() {
    let (obj, inner) = icosphere(4, false);
    let (w, h) = (160, 120);
    let text = format!(
        r#"{{"camera": {{"position": [0.4, 0.9, -3.2], "look_at": [0, 0, 0], "fov_y": 45}},
            "render": {{"width": {w}, "height": {h}, "shadows": false, "ao": false}},
            "root": {{"mesh": {{"path": "ico.obj"}}}}}}"#
    );
    let (scene, film) = icosphere::render_in_dir(&[("ico.obj", &obj)], &text);
    let cam = &scene.camera;
    let frame = cam.frame();
    // Where the ray of pixel (i, j) meets the sphere of radius r.
    let sphere_t = |i: u32, j: u32, r: f64| -> Option<f64> {
        let ray = cam.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h);
        let (o, d) = (ray.origin.as_dvec3(), ray.dir.as_dvec3());
        let b = o.dot(d);
        let disc = b * b - (o.length_squared() - r * r);
        (disc >= 0.0).then(|| -b - disc.sqrt())
    };
    let (mut counted, mut ok) = (0, 0);
    for j in 1..h - 1 {
        for i in 1..w - 1 {
            // Interior: the pixel and its neighbours cross the inner sphere.
            let interior = (-1i32..=1).all(|dj| {
                (-1i32..=1).all(|di| sphere_t((i as i32 + di) as u32, (j as i32 + dj) as u32, inner).is_some())
            });
            if !interior {
                continue;
            }
            let k = (j * w + i) as usize;
            let ray = cam.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h);
            let z = film.depth[k] as f64;
            // Depth along forward back to t along the (unit) ray.
            let t = z / ray.dir.as_dvec3().dot(frame.forward.as_dvec3());
            let (t_outer, t_inner) = (sphere_t(i, j, 1.0).unwrap(), sphere_t(i, j, inner).unwrap());
            let slack = 1e-5 * t_outer;
            counted += 1;
            ok += (t >= t_outer - slack && t <= t_inner + slack) as usize;
        }
    }
    let frac = ok as f64 / counted as f64;
    eprintln!(
        "icosphere: {ok}/{counted} interior pixels within the tessellation bound ({:.2} %), inner radius {inner:.6}",
        100.0 * frac
    );
    assert!(counted > 3000, "{counted}");
    assert!(frac >= 0.99, "{ok}/{counted}");
}
