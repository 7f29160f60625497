//! A unit icosphere as OBJ text, for the tests of meshes against the
//! analytic sphere (tests/exact_hits.rs, tests/smooth_shading.rs, and the
//! GPU's agreement tests), and a render of a scene over such files.

/// Writes `files` (name, text) into a temporary directory, loads the scene
/// `text` there, and renders it on the CPU with its AOVs.
#[allow(dead_code)]
pub fn render_in_dir(files: &[(&str, &str)], text: &str) -> (raymarch::scene::Scene, raymarch::render::Film) {
    let dir = tempfile::tempdir().unwrap();
    for (name, body) in files {
        std::fs::write(dir.path().join(name), body).unwrap();
    }
    let scene = raymarch::scene::parse_in(text, dir.path()).unwrap();
    let sdf = scene.compile(raymarch::accel::AccelKind::Bvh);
    let opts = raymarch::render::RenderOptions {
        aovs: true,
        ..Default::default()
    };
    let (film, _) = raymarch::render::render(&scene, &sdf, &scene.render, &opts).unwrap();
    (scene, film)
}

/// A unit icosphere: the icosahedron subdivided `levels` times (20 · 4^levels
/// triangles, counter-clockwise seen from outside), its vertices on the unit
/// sphere; with `normals`, every vertex carries its exact normal (`vn`, the
/// faces `v//vn`). Returns the OBJ text and the inner radius (the least
/// distance from the centre to a face's plane).
pub fn icosphere(levels: u32, normals: bool) -> (String, f64) {
    use glam::DVec3;
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<DVec3> = [
        (-1.0, g, 0.0),
        (1.0, g, 0.0),
        (-1.0, -g, 0.0),
        (1.0, -g, 0.0),
        (0.0, -1.0, g),
        (0.0, 1.0, g),
        (0.0, -1.0, -g),
        (0.0, 1.0, -g),
        (g, 0.0, -1.0),
        (g, 0.0, 1.0),
        (-g, 0.0, -1.0),
        (-g, 0.0, 1.0),
    ]
    .iter()
    .map(|&(x, y, z)| DVec3::new(x, y, z).normalize())
    .collect();
    let mut f: Vec<[usize; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..levels {
        let mut mid = std::collections::HashMap::new();
        let mut midpoint = |a: usize, b: usize, v: &mut Vec<DVec3>| {
            *mid.entry((a.min(b), a.max(b))).or_insert_with(|| {
                v.push(((v[a] + v[b]) * 0.5).normalize());
                v.len() - 1
            })
        };
        let mut next = Vec::with_capacity(f.len() * 4);
        for [a, b, c] in f {
            let (ab, bc, ca) = (midpoint(a, b, &mut v), midpoint(b, c, &mut v), midpoint(c, a, &mut v));
            next.extend([[a, ab, ca], [b, bc, ab], [c, ca, bc], [ab, bc, ca]]);
        }
        f = next;
    }
    let inner = f
        .iter()
        .map(|&[a, b, c]| (v[b] - v[a]).cross(v[c] - v[a]).normalize().dot(v[a]).abs())
        .fold(f64::INFINITY, f64::min);
    let mut obj = String::new();
    for p in &v {
        obj += &format!("v {:.9} {:.9} {:.9}\n", p.x, p.y, p.z);
        if normals {
            obj += &format!("vn {:.9} {:.9} {:.9}\n", p.x, p.y, p.z);
        }
    }
    for t in &f {
        let [a, b, c] = t.map(|i| i + 1);
        if normals {
            obj += &format!("f {a}//{a} {b}//{b} {c}//{c}\n");
        } else {
            obj += &format!("f {a} {b} {c}\n");
        }
    }
    (obj, inner)
}
