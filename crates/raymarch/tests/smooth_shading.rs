//! Smooth shading of meshes (`"shading": "smooth" | "flat"`): the normal
//! AOV of tessellated spheres, cubes and a transformed sphere against the
//! analytic normals, with file normals and with computed (crease-angle)
//! ones. The tolerances are stated at each test.

#[path = "common/icosphere.rs"]
mod icosphere;

use glam::{DVec3, Quat, Vec3};
use icosphere::icosphere;
use raymarch::render::Film;
use raymarch::scene::Scene;

/// Loads `root` (a scene node, JSON) over the files `files` written into a
/// temporary directory, and renders its AOVs at `w`×`h` without shadows or AO.
fn render_root(files: &[(&str, &str)], root: &str, w: u32, h: u32) -> (Scene, Film) {
    let text = format!(
        r#"{{"camera": {{"position": [0.7, 1.1, -3.4], "look_at": [0, 0, 0], "fov_y": 45}},
            "render": {{"width": {w}, "height": {h}, "shadows": false, "ao": false}},
            "root": {root}}}"#
    );
    icosphere::render_in_dir(files, &text)
}

/// The world point of pixel k from its depth AOV.
fn hit_point(scene: &Scene, film: &Film, k: usize) -> Option<DVec3> {
    let (w, h) = (film.width, film.height);
    let cam = &scene.camera;
    let frame = cam.frame();
    let z = film.depth[k];
    if !z.is_finite() {
        return None;
    }
    let (i, j) = (k as u32 % w, k as u32 / w);
    let ray = cam.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h);
    let t = z as f64 / ray.dir.as_dvec3().dot(frame.forward.as_dvec3());
    Some(ray.origin.as_dvec3() + ray.dir.as_dvec3() * t)
}

/// The angles (radians) between the normal AOV and `truth(p)` at the hit
/// points p of the interior pixels: those whose 3×3 neighbourhood all hit
/// and whose true normal faces the camera (cos > 0.2, off the silhouette).
fn normal_errors(scene: &Scene, film: &Film, truth: impl Fn(DVec3) -> DVec3) -> Vec<f64> {
    let (w, h) = (film.width as usize, film.height as usize);
    let cam = scene.camera.position.as_dvec3();
    let mut errs = Vec::new();
    for j in 1..h - 1 {
        for i in 1..w - 1 {
            let k = j * w + i;
            let all_hit = (0..9).all(|n| film.depth[(j + n / 3 - 1) * w + i + n % 3 - 1].is_finite());
            let Some(p) = hit_point(scene, film, k).filter(|_| all_hit) else {
                continue;
            };
            let n = truth(p).normalize();
            if n.dot((cam - p).normalize()) <= 0.2 {
                continue;
            }
            let got = film.normal[k].as_dvec3();
            errs.push(got.angle_between(n));
        }
    }
    errs.sort_by(f64::total_cmp);
    errs
}

/// The fraction of `errs` at most `tol`, and the median.
fn summary(errs: &[f64], tol: f64) -> (f64, f64) {
    let within = errs.iter().filter(|&&e| e <= tol).count();
    (within as f64 / errs.len() as f64, errs[errs.len() / 2])
}

const DEG: f64 = std::f64::consts::PI / 180.0;

/// An icosphere of 5,120 triangles at 128×128: with its exact vertex
/// normals from the file, smooth shading gives the sphere's normal within
/// 1e-3 rad on ≥ 99 % of the interior pixels (the interpolated normal of a
/// point of a face is the direction of the point: the error is rounding);
/// with computed (area-weighted, crease-angle) normals within 0.5°;
/// flat shading is off by the facets' tilt (median over 0.5°, under 20 %
/// of the pixels within 0.25°). The file without normals defaults to flat,
/// the file with them to smooth.
#[test]
fn smooth_sphere_normals_follow_the_sphere() {
    let (with, _) = icosphere(4, true);
    let (without, _) = icosphere(4, false);
    let files = [("n.obj", with.as_str()), ("plain.obj", without.as_str())];
    let radial = |p: DVec3| p;
    let run = |root: &str| {
        let (scene, film) = render_root(&files, root, 128, 128);
        normal_errors(&scene, &film, radial)
    };
    let file = run(r#"{"mesh": {"path": "n.obj"}}"#);
    let computed = run(r#"{"mesh": {"path": "plain.obj", "shading": "smooth"}}"#);
    let flat = run(r#"{"mesh": {"path": "plain.obj"}}"#);
    let flat_file = run(r#"{"mesh": {"path": "n.obj", "shading": "flat"}}"#);
    for (what, e) in [
        ("file normals", &file),
        ("computed", &computed),
        ("flat", &flat),
        ("flat, file", &flat_file),
    ] {
        let (f1, med) = summary(e, 1e-3);
        let (f5, _) = summary(e, 0.5 * DEG);
        eprintln!(
            "{what}: {} pixels, median {:.4}°, 99th percentile {:.4}°, within 1e-3 rad {:.2} %, within 0.5° {:.2} %",
            e.len(),
            med / DEG,
            e[e.len() * 99 / 100] / DEG,
            100.0 * f1,
            100.0 * f5
        );
        assert!(e.len() > 5000, "{what}: {} interior pixels", e.len());
    }
    assert!(summary(&file, 1e-3).0 >= 0.99, "file normals");
    assert!(summary(&computed, 0.5 * DEG).0 >= 0.99, "computed normals");
    for (what, e) in [("flat", &flat), ("flat, file", &flat_file)] {
        let (f, med) = summary(e, 0.25 * DEG);
        assert!(med > 0.5 * DEG && f < 0.2, "{what}: median {med}, {f} within 0.25°");
    }
}

/// A cube as OBJ text (side 1, centred), with `vn` on every corner when given.
fn cube(vn: Option<Vec3>) -> String {
    let mut s = String::new();
    for i in 0..8 {
        let c = |b: u32| if i & b != 0 { 0.5 } else { -0.5 };
        s += &format!("v {} {} {}\n", c(1), c(2), c(4));
    }
    if let Some(n) = vn {
        s += &format!("vn {} {} {}\n", n.x, n.y, n.z);
    }
    // Faces counter-clockwise seen from outside (vertex i = x | 2y | 4z).
    for q in [
        [0, 4, 6, 2],
        [1, 3, 7, 5],
        [0, 1, 5, 4],
        [2, 6, 7, 3],
        [0, 2, 3, 1],
        [4, 5, 7, 6],
    ] {
        let v: Vec<String> = q
            .iter()
            .map(|i| {
                if vn.is_some() {
                    format!("{}//1", i + 1)
                } else {
                    format!("{}", i + 1)
                }
            })
            .collect();
        s += &format!("f {}\n", v.join(" "));
    }
    s
}

/// The crease angle: a cube without normals, shaded smooth, keeps its
/// faces' normals exactly (1e-6 in the records; the AOV within 1e-4 rad of
/// an axis on ≥ 99 % of the interior pixels), while the icosphere's
/// computed corner normals are within 1° of the radial direction and at
/// least 0.5° away from their face's normal (smoothed).
#[test]
fn the_crease_angle_keeps_a_cube_sharp_and_a_sphere_round() {
    let limits = raymarch::mesh::MeshLimits::default();
    let m = raymarch::mesh::TriMesh::from_obj_bytes(cube(None).as_bytes(), "cube.obj", &limits).unwrap();
    assert!(!m.has_file_normals());
    for (t, c) in m.triangles().iter().zip(m.corner_normals()) {
        for n in c.corners() {
            assert!((n - t.normal()).length() <= 1e-6, "{n} vs face {}", t.normal());
        }
    }
    let (ico, _) = icosphere(3, false);
    let s = raymarch::mesh::TriMesh::from_obj_bytes(ico.as_bytes(), "ico.obj", &limits).unwrap();
    for (t, c) in s.triangles().iter().zip(s.corner_normals()) {
        for (p, n) in t.corners().into_iter().zip(c.corners()) {
            let radial = p.normalize();
            assert!(n.angle_between(radial) <= 1.0f32.to_radians(), "{n} vs radial {radial}");
            assert!(
                n.angle_between(t.normal()) >= 0.5f32.to_radians(),
                "{n} is its face's normal"
            );
        }
    }
    let text = cube(None);
    let (scene, film) = render_root(
        &[("cube.obj", &text)],
        r#"{"mesh": {"path": "cube.obj", "shading": "smooth"}}"#,
        96,
        96,
    );
    let axis = |p: DVec3| {
        let a = p.abs();
        let k = if a.x >= a.y && a.x >= a.z {
            0
        } else if a.y >= a.z {
            1
        } else {
            2
        };
        let mut n = DVec3::ZERO;
        n[k] = p[k].signum();
        n
    };
    let e = normal_errors(&scene, &film, axis);
    let (f, _) = summary(&e, 1e-4);
    eprintln!(
        "cube: {} pixels, {:.2} % within 1e-4 rad of their face's normal",
        e.len(),
        100.0 * f
    );
    assert!(e.len() > 1000 && f >= 0.99, "{} pixels, {f}", e.len());
}

/// Normals in the file are used: a cube whose every corner says
/// normalize(1, 2, -3) shows that normal (within 1e-4 rad) on every hit
/// pixel, smooth by default; `"shading": "flat"` gives its faces again
/// (at most 1 % of the pixels within 0.1 rad of the file's normal).
#[test]
fn file_normals_show_up() {
    let tilted = Vec3::new(1.0, 2.0, -3.0);
    let text = cube(Some(tilted));
    let limits = raymarch::mesh::MeshLimits::default();
    let m = raymarch::mesh::TriMesh::from_obj_bytes(text.as_bytes(), "tilted.obj", &limits).unwrap();
    assert!(m.has_file_normals());
    assert_eq!(m.default_shading(), raymarch::mesh::Shading::Smooth);
    let files = [("tilted.obj", text.as_str())];
    let (_, film) = render_root(&files, r#"{"mesh": {"path": "tilted.obj"}}"#, 48, 48);
    let want = tilted.normalize();
    let hits: Vec<Vec3> = (0..film.depth.len())
        .filter(|&k| film.depth[k].is_finite())
        .map(|k| film.normal[k])
        .collect();
    assert!(hits.len() > 300, "{} hits", hits.len());
    for n in &hits {
        assert!(n.angle_between(want) <= 1e-4, "{n} vs the file's {want}");
    }
    let (_, flat) = render_root(&files, r#"{"mesh": {"path": "tilted.obj", "shading": "flat"}}"#, 48, 48);
    // (An edge pixel's gradient normal may pass near it.)
    let flat_hits = (0..flat.depth.len()).filter(|&k| flat.depth[k].is_finite()).count();
    let tilted_px = (0..flat.depth.len())
        .filter(|&k| flat.depth[k].is_finite() && flat.normal[k].angle_between(want) <= 0.1)
        .count();
    assert!(
        tilted_px * 100 <= flat_hits,
        "flat shading shows the file's normals on {tilted_px} of {flat_hits} pixels"
    );
}

/// A transformed mesh: the icosphere with exact file normals, scaled by
/// (1.6, 0.7, 1.1) and rotated, is an ellipsoid; its smooth normal AOV is
/// the ellipsoid's normal R·S⁻¹·n (the inverse transpose) within 1e-3 rad
/// on ≥ 99 % of the interior pixels (the sphere's interpolated normal is
/// exact, so only rounding remains), where the normal transformed like a point
/// (R·S·n) would be off by up to tens of degrees (asserted: its median is
/// over 5°).
#[test]
fn transformed_mesh_normals_use_the_inverse_transpose() {
    let (with, _) = icosphere(4, true);
    let files = [("n.obj", with.as_str())];
    let root =
        r#"{"mesh": {"path": "n.obj"}, "scale": [1.6, 0.7, 1.1], "rotate": {"axis": [1, 2, 0.5], "degrees": 40}}"#;
    let (scene, film) = render_root(&files, root, 128, 128);
    let r = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 40f32.to_radians()).as_dquat();
    let s = DVec3::new(1.6, 0.7, 1.1);
    // The ellipsoid's normal at world p: R S⁻¹ (S⁻¹ R⁻¹ p).
    let right = |p: DVec3| r * ((r.inverse() * p) / s / s);
    let wrong = |p: DVec3| p;
    let e = normal_errors(&scene, &film, right);
    let bad = normal_errors(&scene, &film, wrong);
    let (f, med) = summary(&e, 1e-3);
    eprintln!(
        "ellipsoid: {} pixels, median {:.4}°, {:.2} % within 1e-3 rad; as a point: median {:.2}°",
        e.len(),
        med / DEG,
        100.0 * f,
        summary(&bad, 0.0).1 / DEG
    );
    assert!(e.len() > 3000 && f >= 0.99, "{} pixels, {f}", e.len());
    assert!(summary(&bad, 0.0).1 > 5.0 * DEG);
}
