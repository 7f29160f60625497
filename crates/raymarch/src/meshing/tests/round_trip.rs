//! The round trip: a scene meshed, the mesh loaded back as a `mesh` node and
//! rendered with the same camera; the depth agrees with the SDF's within the
//! cell size wherever both rays hit away from a silhouette or a depth edge.
//! Both renders use a hit threshold of a hundredth of the pixel footprint:
//! with the default (the footprint itself, 0.03 here, more than a cell) the
//! two marchers stop short by different amounts at grazing angles.

use super::super::write::save;
use super::*;
use crate::render::{render, RenderOptions};
use crate::scene;

const CAMERA: &str = r#""camera": {"position": [2.2, 1.6, -2.6], "look_at": [0, 0, 0], "fov_y": 40},
    "render": {"width": 64, "height": 64, "max_steps": 4096, "hit_scale": 0.01}"#;

fn depth(text: &str, dir: &std::path::Path) -> (Vec<f32>, u32) {
    let s = scene::parse_in(text, dir).unwrap();
    let sdf = s.compile(crate::accel::AccelKind::Bvh);
    let opts = RenderOptions {
        aovs: true,
        ..Default::default()
    };
    let (film, _) = render(&s, &sdf, &s.render, &opts).unwrap();
    (film.depth, film.width)
}

#[test]
fn an_exported_mesh_renders_like_its_scene() {
    let root = r#"{"union": [
        {"smooth_union": {"k": 0.15, "children": [
            {"sphere": {"radius": 0.6}},
            {"box": {"half_size": [0.35, 0.7, 0.35]}, "translate": [0.6, 0, 0]}]}},
        {"torus": {"major": 0.5, "minor": 0.15}, "translate": [-0.4, -0.3, 0.2]}]}"#;
    let original = format!("{{{CAMERA}, \"root\": {root}}}");
    let dir = tempfile::tempdir().unwrap();
    let s = scene::parse_in(&original, dir.path()).unwrap();
    let sdf = s.compile(crate::accel::AccelKind::Bvh);
    let m = mesh(
        &sdf,
        &MeshOptions {
            resolution: Resolution::Cells(96),
            bounds: None,
        },
        &(),
    )
    .unwrap();
    let h = m.grid.h;
    for ext in ["obj", "glb"] {
        save(&m.mesh, &dir.path().join(format!("out.{ext}"))).unwrap();
        let back = format!("{{{CAMERA}, \"root\": {{\"mesh\": {{\"path\": \"out.{ext}\"}}}}}}");
        let (a, w) = depth(&original, dir.path());
        let (b, _) = depth(&back, dir.path());
        let hit = |d: &[f32], i: usize| d[i].is_finite();
        let (mut compared, mut worst) = (0, 0.0f32);
        for i in 0..a.len() {
            let (x, y) = ((i as u32 % w) as i64, (i as u32 / w) as i64);
            // Away from silhouettes and depth edges: every neighbour hits in
            // both renders, at a depth within a few cells of the pixel's.
            let inner = (-1..=1).all(|dy| {
                (-1..=1).all(|dx| {
                    let (nx, ny) = (x + dx, y + dy);
                    if nx < 0 || ny < 0 || nx >= w as i64 || ny >= w as i64 {
                        return false;
                    }
                    let j = (ny * w as i64 + nx) as usize;
                    hit(&a, j) && hit(&b, j) && (a[j] - a[i]).abs() < 4.0 * h
                })
            });
            if inner {
                compared += 1;
                worst = worst.max((a[i] - b[i]).abs());
            }
        }
        eprintln!("{ext}: {compared} pixels compared, largest difference {worst} (cell {h})");
        assert!(compared > 500, "{ext}: only {compared} pixels compared");
        assert!(worst <= h, "{ext}: depths differ by {worst} (cell {h})");
    }
}
