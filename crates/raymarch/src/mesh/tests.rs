//! Mesh tests: BVH against brute force, the sign against ray parity,
//! tessellated primitives against the analytic ones, glTF against OBJ,
//! and the load-time errors and warnings.

use super::*;
use std::path::PathBuf;
use std::sync::Arc;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/data/meshes")
        .join(name)
}

fn load(name: &str) -> TriMesh {
    TriMesh::load(&data(name)).unwrap()
}

/// A small deterministic generator (xorshift64*), uniform in [0, 1).
struct Rng(u64);
impl Rng {
    fn f(&mut self) -> f32 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        ((self.0.wrapping_mul(0x2545_f491_4f6c_dd1d) >> 40) as f32) / (1u64 << 24) as f32
    }
    fn in_box(&mut self, b: Aabb) -> Vec3 {
        Vec3::new(self.f(), self.f(), self.f()) * (b.max - b.min) + b.min
    }
    fn dir(&mut self) -> Vec3 {
        loop {
            let v = Vec3::new(self.f(), self.f(), self.f()) * 2.0 - 1.0;
            if v.length_squared() > 0.01 && v.length_squared() <= 1.0 {
                return v.normalize();
            }
        }
    }
}

#[test]
fn branchless_distance_equals_closest_point() {
    // The branchless squared distance against Ericson's closest point, on
    // every triangle of the bunny at points near and far, and just off its
    // face. Tolerance: 1e-6 relative to the squared distance plus the
    // squared size of the mesh (f32 rounding of both).
    let m = load("bunny.obj");
    let size2 = (m.bounds().max - m.bounds().min).length_squared();
    let mut r = Rng(5);
    let pts = sample_points(&m, 64, 3);
    let mut faces = 0;
    for t in m.triangles() {
        let [a, b, c] = t.corners();
        let off = (a + b + c) / 3.0 + t.normal() * (r.f() - 0.5) * 0.01;
        for p in [Vec3A::from(pts[(r.f() * pts.len() as f32) as usize]), off] {
            let (q, feature) = t.closest_point(p);
            faces += (feature == 6) as usize;
            let (fast, exact) = (t.dist2(p), (p - q).length_squared());
            assert!(
                (fast - exact).abs() <= 1e-6 * (exact + size2),
                "{t:?} at {p}: {fast} against {exact}"
            );
        }
    }
    assert!(faces >= m.triangle_count());
}

/// Points near the mesh (its box grown by 10%) and far (5 times as big).
fn sample_points(m: &TriMesh, n: usize, seed: u64) -> Vec<Vec3> {
    let b = m.bounds();
    let size = (b.max - b.min).max_element();
    let near = b.inflate(0.1 * size);
    let far = b.inflate(5.0 * size);
    let mut r = Rng(seed);
    (0..n)
        .map(|i| if i % 4 == 3 { r.in_box(far) } else { r.in_box(near) })
        .collect()
}

#[test]
fn data_meshes_are_closed_and_signed() {
    for (name, tris) in [("spot.obj", 5856), ("bunny.obj", 3674)] {
        let m = load(name);
        assert_eq!(m.triangle_count(), tris, "{name}");
        assert_eq!(m.sign_method(), SignMethod::PseudoNormal, "{name}: {:?}", m.topology());
        assert!(m.warnings().is_empty(), "{name}: {:?}", m.warnings());
    }
}

/// The BVH and brute force run the same formula, so their squared
/// distances agree to rounding: exactly, except at ties between triangles
/// that share the nearest vertex or edge, which each compute it from their
/// own edges (one ulp apart, found by the mesh fuzzer). Tolerance: 4 ulps.
fn same(a: f32, b: f32) -> bool {
    (a - b).abs() <= 4.0 * f32::EPSILON * a.max(b)
}

#[test]
fn bvh_distance_equals_brute_force() {
    for name in ["spot.obj", "bunny.obj"] {
        let m = load(name);
        for p in sample_points(&m, 3000, 7) {
            let (fast, slow) = (m.closest(p), m.closest_brute(p));
            assert!(
                same(fast.dist2, slow.dist2),
                "{name} at {p}: bvh {fast:?}, brute {slow:?}"
            );
        }
    }
}

#[test]
fn wide_bvh_equals_brute_force_on_triangle_soups() {
    // Soups of 1 to 70 random triangles: a root that is a leaf, leaves of
    // one to four packets, nodes with fewer than four children.
    let mut r = Rng(21);
    let unit = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
    for n in (1..=70).step_by(3) {
        let positions: Vec<Vec3> = (0..3 * n).map(|_| r.in_box(unit)).collect();
        let tris = (0..n as u32).map(|i| [3 * i, 3 * i + 1, 3 * i + 2]).collect();
        let m = TriMesh::new(positions, tris, "soup").unwrap();
        for _ in 0..200 {
            let p = r.in_box(unit.inflate(2.0));
            let (fast, slow) = (m.closest(p), m.closest_brute(p));
            assert!(same(fast.dist2, slow.dist2), "{n} triangles at {p}: {fast:?} {slow:?}");
        }
    }
}

/// Möller–Trumbore ray/triangle test: hit distance t > 0.
fn ray_hits(o: Vec3, d: Vec3, t: &[glam::Vec3A; 3]) -> bool {
    let t = t.map(Vec3::from);
    let (e1, e2) = (t[1] - t[0], t[2] - t[0]);
    let h = d.cross(e2);
    let a = e1.dot(h);
    if a.abs() < 1e-12 {
        return false;
    }
    let f = 1.0 / a;
    let s = o - t[0];
    let u = f * s.dot(h);
    if !(0.0..=1.0).contains(&u) {
        return false;
    }
    let q = s.cross(e1);
    let v = f * d.dot(q);
    if v < 0.0 || u + v > 1.0 {
        return false;
    }
    f * e2.dot(q) > 0.0
}

/// Inside by ray parity: odd crossings, majority over 5 random rays.
fn inside_by_parity(m: &TriMesh, p: Vec3, r: &mut Rng) -> bool {
    let votes = (0..5)
        .filter(|_| {
            let d = r.dir();
            m.triangles().iter().filter(|t| ray_hits(p, d, &t.corners())).count() % 2 == 1
        })
        .count();
    votes >= 3
}

#[test]
fn sign_matches_ray_parity() {
    let mut r = Rng(99);
    for name in ["spot.obj", "bunny.obj"] {
        let m = load(name);
        let b = m.bounds();
        let mut inside = 0;
        let mut checked = 0;
        for _ in 0..400 {
            let p = r.in_box(b);
            let d = m.distance(p);
            // Points within 1e-4 of the surface are too close to call.
            if d.abs() < 1e-4 {
                continue;
            }
            checked += 1;
            let parity = inside_by_parity(&m, p, &mut r);
            assert_eq!(d < 0.0, parity, "{name} at {p}: distance {d}, parity inside {parity}");
            inside += parity as usize;
        }
        assert!(inside > 20 && checked > 300, "{name}: {inside} of {checked} inside");
    }
}

#[test]
fn closest_point_regions() {
    let (a, b, c) = (Vec3::ZERO, Vec3::X, Vec3::Y);
    assert_eq!(closest_point_triangle(Vec3::new(-1.0, -1.0, 0.0), a, b, c), (a, 0));
    assert_eq!(closest_point_triangle(Vec3::new(2.0, -0.1, 0.0), a, b, c), (b, 1));
    assert_eq!(closest_point_triangle(Vec3::new(-0.1, 2.0, 0.0), a, b, c), (c, 2));
    assert_eq!(
        closest_point_triangle(Vec3::new(0.5, -1.0, 0.0), a, b, c),
        (Vec3::new(0.5, 0.0, 0.0), 3)
    );
    assert_eq!(
        closest_point_triangle(Vec3::new(1.0, 1.0, 0.0), a, b, c),
        (Vec3::new(0.5, 0.5, 0.0), 4)
    );
    assert_eq!(
        closest_point_triangle(Vec3::new(-1.0, 0.5, 0.0), a, b, c),
        (Vec3::new(0.0, 0.5, 0.0), 5)
    );
    assert_eq!(
        closest_point_triangle(Vec3::new(0.25, 0.25, 3.0), a, b, c),
        (Vec3::new(0.25, 0.25, 0.0), 6)
    );
}

/// A UV sphere of radius `r` with `n` segments around and `n / 2` from pole to pole.
fn uv_sphere(r: f32, n: u32) -> TriMesh {
    let rows = n / 2;
    let mut p = vec![Vec3::new(0.0, r, 0.0), Vec3::new(0.0, -r, 0.0)];
    for i in 1..rows {
        let th = std::f32::consts::PI * i as f32 / rows as f32;
        for j in 0..n {
            let ph = std::f32::consts::TAU * j as f32 / n as f32;
            p.push(r * Vec3::new(th.sin() * ph.cos(), th.cos(), th.sin() * ph.sin()));
        }
    }
    let v = |i: u32, j: u32| 2 + (i - 1) * n + j % n;
    let mut t = Vec::new();
    for j in 0..n {
        t.push([0, v(1, j + 1), v(1, j)]);
        t.push([1, v(rows - 1, j), v(rows - 1, j + 1)]);
        for i in 1..rows - 1 {
            t.push([v(i, j), v(i, j + 1), v(i + 1, j)]);
            t.push([v(i + 1, j), v(i, j + 1), v(i + 1, j + 1)]);
        }
    }
    TriMesh::new(p, t, "uv sphere").unwrap()
}

/// A torus in the XZ plane with `n` segments around and `m` around the tube.
fn torus(major: f32, minor: f32, n: u32, m: u32) -> TriMesh {
    let mut p = Vec::new();
    for i in 0..n {
        let u = std::f32::consts::TAU * i as f32 / n as f32;
        for j in 0..m {
            let v = std::f32::consts::TAU * j as f32 / m as f32;
            let rr = major + minor * v.cos();
            p.push(Vec3::new(rr * u.cos(), minor * v.sin(), rr * u.sin()));
        }
    }
    let id = |i: u32, j: u32| (i % n) * m + j % m;
    let mut t = Vec::new();
    for i in 0..n {
        for j in 0..m {
            t.push([id(i, j), id(i, j + 1), id(i + 1, j)]);
            t.push([id(i + 1, j), id(i, j + 1), id(i + 1, j + 1)]);
        }
    }
    TriMesh::new(p, t, "torus").unwrap()
}

#[test]
fn tessellated_meshes_are_closed_and_signed_right() {
    let s = uv_sphere(1.0, 64);
    assert_eq!(s.sign_method(), SignMethod::PseudoNormal);
    assert!(s.distance(Vec3::ZERO) < -0.99);
    assert!((s.distance(Vec3::new(0.0, 3.0, 0.0)) - 2.0).abs() < 1e-5);
    let t = torus(1.0, 0.3, 96, 48);
    assert_eq!(t.sign_method(), SignMethod::PseudoNormal);
    assert!(t.distance(Vec3::new(1.0, 0.0, 0.0)) < -0.29);
    assert!(t.distance(Vec3::ZERO) > 0.69);
}

const CAM_POS: Vec3 = Vec3::new(0.3, 1.6, -3.5);
const W: u32 = 64;

/// Renders the depth AOV of `root` at 64×64.
fn depth(root: crate::sdf::Sdf) -> Vec<f32> {
    use crate::render::{render, Camera, RenderOptions, RenderSettings};
    let camera = Camera {
        position: CAM_POS,
        look_at: Vec3::ZERO,
        fov_y: 45.0,
        ..Default::default()
    };
    let scene = crate::render::tests::scene_of(root, camera);
    let settings = RenderSettings {
        width: W,
        height: W,
        max_steps: 1024,
        hit_scale: 0.0005,
        ..Default::default()
    };
    let sdf = scene.compile(crate::accel::AccelKind::Bvh);
    let opts = RenderOptions {
        threads: 2,
        aovs: true,
        ..Default::default()
    };
    render(&scene, &sdf, &settings, &opts).unwrap().0.depth
}

/// The hit point of pixel `i` at camera-space depth `z` (the documented
/// pinhole formula, looking at the origin with Y up).
fn hit_point(i: usize, z: f32) -> Vec3 {
    let f = (-CAM_POS).normalize();
    let r = f.cross(Vec3::Y).normalize();
    let u = r.cross(f);
    let (x, y) = ((i as u32 % W) as f32 + 0.5, (i as u32 / W) as f32 + 0.5);
    let (su, sv) = (2.0 * x / W as f32 - 1.0, 1.0 - 2.0 * y / W as f32);
    let t = (45.0f32.to_radians() / 2.0).tan();
    let d = f + su * t * r + sv * t * u;
    CAM_POS + d * z
}

/// Compares a mesh's depth image with the analytic primitive's: every
/// mesh hit lies within `tol` of the analytic surface, depths agree within
/// `tol` where the analytic surface faces the camera (cos > 0.5), and at
/// most `edge` pixels (the silhouette) hit in one image only.
fn compare_depth(mesh: &[f32], exact: &[f32], sdf: impl Fn(Vec3) -> f32, tol: f32, edge: usize, what: &str) {
    let mut mismatched = 0;
    let mut hits = 0;
    for (i, (a, b)) in mesh.iter().zip(exact).enumerate() {
        match (a.is_finite(), b.is_finite()) {
            (true, true) => {
                hits += 1;
                let p = hit_point(i, *a);
                assert!(
                    sdf(p).abs() <= tol,
                    "{what}: pixel {i} hits {p}, {} off the surface",
                    sdf(p)
                );
                let q = hit_point(i, *b);
                let e = 1e-3;
                let n = Vec3::new(
                    sdf(q + Vec3::X * e) - sdf(q - Vec3::X * e),
                    sdf(q + Vec3::Y * e) - sdf(q - Vec3::Y * e),
                    sdf(q + Vec3::Z * e) - sdf(q - Vec3::Z * e),
                )
                .normalize();
                if n.dot((CAM_POS - q).normalize()) > 0.5 {
                    assert!(
                        (a - b).abs() <= 2.0 * tol,
                        "{what}: pixel {i}: mesh depth {a}, analytic {b}"
                    );
                }
            }
            (false, false) => {}
            _ => mismatched += 1,
        }
    }
    assert!(hits > 400, "{what}: only {hits} pixels hit");
    assert!(mismatched <= edge, "{what}: {mismatched} silhouette pixels disagree");
}

#[test]
fn tessellated_sphere_and_torus_render_like_the_primitives() {
    use crate::sdf::Sdf;
    // Chord error of segments of angle a on radius r: r (1 - cos(a / 2));
    // plus the marcher's hit tolerance (hit_scale 0.0005 x depth ~4).
    let hit = 0.0005 * 5.0;
    let sphere_err = 1.0 - (std::f32::consts::PI / 64.0).cos() + hit;
    let s = depth(Sdf::mesh(Arc::new(uv_sphere(1.0, 64))));
    let e = depth(Sdf::sphere(1.0));
    compare_depth(&s, &e, |p| p.length() - 1.0, sphere_err, 64, "sphere");

    let torus_err =
        1.3 * (1.0 - (std::f32::consts::PI / 96.0).cos()) + 0.3 * (1.0 - (std::f32::consts::PI / 48.0).cos()) + hit;
    let t = depth(Sdf::mesh(Arc::new(torus(1.0, 0.3, 96, 48))));
    let e = depth(Sdf::torus(1.0, 0.3));
    let torus_sdf = |p: Vec3| glam::Vec2::new(glam::Vec2::new(p.x, p.z).length() - 1.0, p.y).length() - 0.3;
    compare_depth(&t, &e, torus_sdf, torus_err, 96, "torus");
}

/// The positions and triangles of a mesh as a glTF buffer: f32 positions, then u32 indices.
fn gltf_buffer(m: &TriMesh) -> (Vec<u8>, usize, usize) {
    let mut buf = Vec::new();
    for p in &m.positions {
        for c in p.to_array() {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    let pos_len = buf.len();
    for t in &m.tris {
        for i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    let idx_len = buf.len() - pos_len;
    (buf, pos_len, idx_len)
}

fn gltf_json(m: &TriMesh, uri: Option<&str>, pos_len: usize, idx_len: usize) -> String {
    let b = m.bounds();
    let uri = uri.map(|u| format!(r#""uri": "{u}", "#)).unwrap_or_default();
    format!(
        r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
 "nodes": [{{"mesh": 0}}],
 "meshes": [{{"primitives": [{{"attributes": {{"POSITION": 0}}, "indices": 1}}]}}],
 "buffers": [{{{uri}"byteLength": {total}}}],
 "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {pos_len}}},
                 {{"buffer": 0, "byteOffset": {pos_len}, "byteLength": {idx_len}}}],
 "accessors": [{{"bufferView": 0, "componentType": 5126, "count": {nv}, "type": "VEC3",
                 "min": [{}, {}, {}], "max": [{}, {}, {}]}},
               {{"bufferView": 1, "componentType": 5125, "count": {ni}, "type": "SCALAR"}}]}}"#,
        b.min.x,
        b.min.y,
        b.min.z,
        b.max.x,
        b.max.y,
        b.max.z,
        total = pos_len + idx_len,
        nv = m.positions.len(),
        ni = m.tris.len() * 3,
    )
}

#[test]
fn gltf_and_glb_give_the_obj_distances() {
    use base64::Engine;
    let obj = load("spot.obj");
    let (buf, pos_len, idx_len) = gltf_buffer(&obj);
    let dir = tempfile::tempdir().unwrap();

    // .gltf with an embedded base64 buffer.
    let b64 = base64::engine::general_purpose::STANDARD.encode(&buf);
    let uri = format!("data:application/octet-stream;base64,{b64}");
    let embedded = dir.path().join("spot.gltf");
    std::fs::write(&embedded, gltf_json(&obj, Some(&uri), pos_len, idx_len)).unwrap();

    // .gltf with an adjacent .bin.
    std::fs::write(dir.path().join("spot.bin"), &buf).unwrap();
    let adjacent = dir.path().join("spot_bin.gltf");
    std::fs::write(&adjacent, gltf_json(&obj, Some("spot.bin"), pos_len, idx_len)).unwrap();

    // .glb: header, JSON chunk (space padded), BIN chunk (zero padded).
    let mut json = gltf_json(&obj, None, pos_len, idx_len).into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = buf.clone();
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut glb = Vec::new();
    glb.extend_from_slice(b"glTF");
    glb.extend_from_slice(&2u32.to_le_bytes());
    glb.extend_from_slice(&(total as u32).to_le_bytes());
    glb.extend_from_slice(&(json.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"JSON");
    glb.extend_from_slice(&json);
    glb.extend_from_slice(&(bin.len() as u32).to_le_bytes());
    glb.extend_from_slice(b"BIN\0");
    glb.extend_from_slice(&bin);
    let binary = dir.path().join("spot.glb");
    std::fs::write(&binary, glb).unwrap();

    for path in [embedded, adjacent, binary] {
        let g = TriMesh::load(&path).unwrap();
        assert_eq!(g.triangle_count(), obj.triangle_count());
        assert_eq!(g.sign_method(), SignMethod::PseudoNormal);
        for p in sample_points(&obj, 500, 3) {
            assert_eq!(g.distance(p), obj.distance(p), "{} at {p}", path.display());
        }
    }
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let p = dir.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

#[test]
fn load_errors_name_the_problem() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.obj");
    let e = TriMesh::load(&missing).unwrap_err().to_string();
    assert!(e.contains("cannot read mesh") && e.contains("nope.obj"), "{e}");

    let bad = write(&dir, "bad.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 9\n");
    let e = TriMesh::load(&bad).unwrap_err().to_string();
    assert!(
        e.contains("bad.obj") && e.contains("line 4") && e.contains("face index 9"),
        "{e}"
    );

    let neg = write(&dir, "neg.obj", "v 0 0 0\nf -1 -2 -3\nv 1 0 0\nv 0 1 0\n");
    let e = TriMesh::load(&neg).unwrap_err().to_string();
    assert!(e.contains("line 2"), "{e}");

    let empty = write(&dir, "empty.obj", "# nothing\nv 0 0 0\nv 1 0 0\n");
    let e = TriMesh::load(&empty).unwrap_err().to_string();
    assert!(e.contains("empty.obj") && e.contains("no triangles"), "{e}");

    let degenerate = write(&dir, "flat.obj", "v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n");
    let e = TriMesh::load(&degenerate).unwrap_err().to_string();
    assert!(e.contains("degenerate"), "{e}");

    let e = TriMesh::load(&write(&dir, "x.stl", "")).unwrap_err().to_string();
    assert!(e.contains("unknown mesh format"), "{e}");
}

#[test]
fn open_meshes_are_unsigned_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    // A square of two triangles, plus one degenerate triangle.
    let quad = write(
        &dir,
        "quad.obj",
        "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3\nf 1 3 4\nf 1 2 2\n",
    );
    let m = TriMesh::load(&quad).unwrap();
    assert_eq!(m.sign_method(), SignMethod::Unsigned);
    assert_eq!(m.topology().boundary_edges, 4);
    assert_eq!(m.degenerate_count(), 1);
    let w = m.warnings().join("\n");
    assert!(w.contains("1 degenerate") && w.contains("4 open boundary edge"), "{w}");
    // Both sides are positive: a sheet.
    assert!((m.distance(Vec3::new(0.5, 0.5, -0.25)) - 0.25).abs() < 1e-6);
    assert!((m.distance(Vec3::new(0.5, 0.5, 0.25)) - 0.25).abs() < 1e-6);
}

#[test]
fn scene_mesh_node_loads_relative_to_the_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("models")).unwrap();
    std::fs::copy(data("spot.obj"), dir.path().join("models/spot.obj")).unwrap();
    let text = r#"{
        "camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]},
        "root": {"smooth_union": {"k": 0.1, "children": [
            {"mesh": {"path": "models/spot.obj"}, "translate": [0, 0.5, 0], "round": 0.01},
            {"sphere": {"radius": 0.3}}
        ]}}
    }"#;
    let file = write(&dir, "scene.json", text);
    let scene = crate::scene::load(&file).unwrap();
    assert!(scene.warnings().is_empty());
    let sdf = scene.compile(crate::accel::AccelKind::Bvh);
    assert_eq!(sdf.meshes.len(), 1);
    let info = crate::info::describe(&scene, &sdf);
    assert!(info.contains("angle-weighted pseudo-normals"), "{info}");

    // The same text without a directory cannot find the mesh; the error
    // names the node's path, the line and the file.
    let e = crate::scene::parse_in(text, &dir.path().join("elsewhere"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("line 4") && e.contains("root.smooth_union.children[0].mesh.path"),
        "{e}"
    );
    assert!(e.contains("elsewhere") && e.contains("spot.obj"), "{e}");
}

/// Timing, not a test: `cargo test --release -p raymarch --lib
/// mesh::tests::nearest_query_speed -- --ignored --nocapture`.
#[test]
#[ignore]
fn nearest_query_speed() {
    let m = load("spot.obj");
    let all = sample_points(&m, 100_000, 11);
    let near: Vec<Vec3> = all
        .iter()
        .copied()
        .filter(|p| m.bounds().inflate(0.2).contains(*p))
        .collect();
    let far: Vec<Vec3> = all
        .iter()
        .copied()
        .filter(|p| !m.bounds().inflate(0.2).contains(*p))
        .collect();
    // Interleaved rounds (brute force, then the BVH, on points of the same
    // chunk) so that load from other processes hits both alike; medians.
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    let time = |pts: &[Vec3], how: u8| {
        let t = std::time::Instant::now();
        let mut s = 0.0;
        for p in pts {
            s += match how {
                0 => m.closest(*p).dist2,
                1 => m.closest_brute_ericson(*p),
                _ => m.closest_brute(*p).dist2,
            };
        }
        std::hint::black_box(s);
        t.elapsed().as_secs_f64() / pts.len() as f64
    };
    // The points a sphere tracer asks for: rays from a sphere around the
    // mesh towards points of its box, each evaluation recorded.
    let mut r = Rng(5);
    let (c, radius) = (m.bounds().center(), 2.0 * (m.bounds().max - m.bounds().min).length());
    let mut traced = vec![];
    while traced.len() < 60_000 {
        let o = c + r.dir() * radius;
        let dir = (r.in_box(m.bounds()) - o).normalize();
        let mut t = 0.0;
        for _ in 0..128 {
            let p = o + dir * t;
            traced.push(p);
            let d = m.distance(p);
            if d.abs() < 1e-4 || t > 2.0 * radius {
                break;
            }
            t += d.abs();
        }
    }
    for (what, pts) in [("near", &near), ("far", &far), ("all", &all), ("traced", &traced)] {
        let (mut slow, mut fast, mut ratio, mut eric) = (vec![], vec![], vec![], vec![]);
        // Rounds of 2,000 distinct points for the BVH and 20 of them for
        // each brute force (each a few milliseconds), none repeated, so that
        // no branch history or cache is trained on a point.
        for chunk in pts.chunks(2000).filter(|c| c.len() == 2000) {
            let (s, f, e) = (time(&chunk[..20], 1), time(chunk, 0), time(&chunk[20..40], 2));
            slow.push(s);
            fast.push(f);
            ratio.push(s / f);
            eric.push(e / f);
        }
        println!(
            "spot ({} triangles, {} BVH nodes, depth {}), {what}: bvh {:.3} us/query, brute force (Ericson) {:.1} us/query, median ratio {:.0}x (brute force with the BVH's distance, iq's: {:.0}x)",
            m.triangle_count(),
            m.bvh().nodes.len(),
            m.bvh().depth,
            median(fast) * 1e6,
            median(slow) * 1e6,
            median(ratio),
            median(eric)
        );
    }
}

#[test]
fn the_evaluator_carries_smooth_normals_through_transforms_and_blends() {
    // What `CompiledSdf::surface` carries at a point (material::Surface):
    // a smooth mesh gives its interpolated normal with weight 1 (within
    // 1e-5 of the exact one, the same point of the same triangle), rotated
    // and scaled by the inverse transpose of its transform; a sphere beside
    // it gives weight 0; in the smooth union's blend the weight is between;
    // a flat mesh gives weight 0; a subtracted mesh's normal faces inwards.
    use crate::mesh::Shading;
    use crate::sdf::Sdf;
    use glam::Quat;
    let ball = Arc::new(uv_sphere(1.0, 48));
    let q = Quat::from_axis_angle(Vec3::new(1.0, 2.0, 0.5).normalize(), 0.7);
    let s = Vec3::new(1.5, 0.8, 1.2);
    let at = Vec3::new(5.0, 0.0, 0.0);
    let smooth = Sdf::Mesh(ball.clone(), Shading::Smooth)
        .scale(s)
        .rotate(q)
        .translate(at);
    let sphere = Sdf::sphere(0.5).translate(at + Vec3::new(0.0, 2.0, 0.0));
    let root = Sdf::union(vec![
        Sdf::smooth_union(0.3, vec![smooth, sphere]),
        Sdf::Mesh(ball.clone(), Shading::Flat).translate(Vec3::new(-5.0, 0.0, 0.0)),
        Sdf::cuboid(Vec3::splat(1.0))
            .subtract(Sdf::Mesh(ball.clone(), Shading::Smooth).scale(Vec3::splat(0.5)))
            .translate(Vec3::new(0.0, 0.0, 5.0)),
    ]);
    let sdf = crate::field::CompiledSdf::new(&root).unwrap();
    let mut c = crate::accel::Counters::default();
    // On the ellipsoid, far from the sphere: the mesh's normal, mapped.
    let local = Vec3::new(0.6, -0.7, 0.3).normalize();
    let p = at + q * (s * local);
    let (_, surf) = sdf.surface(p, &mut c);
    let (_, n_local) = ball.distance_and_normal(local);
    let want = (q * (n_local / s)).normalize();
    assert_eq!(surf.weight, 1.0);
    assert!(surf.normal.angle_between(want) < 1e-5, "{} vs {want}", surf.normal);
    // The interpolated normal is close to the exact ellipsoid normal too.
    assert!(want.angle_between((q * (local / s)).normalize()) < 0.02);
    // On the sphere, far from the mesh: none.
    let (_, surf) = sdf.surface(at + Vec3::new(0.0, 2.5, 0.0), &mut c);
    assert_eq!(surf.weight, 0.0);
    // Where the two blend, somewhere between them: between.
    let blended = (0..100).any(|i| {
        let w = sdf.surface(at + Vec3::new(0.0, 0.016 * i as f32, 0.0), &mut c).1.weight;
        w > 0.1 && w < 0.9
    });
    assert!(blended, "no blend between the mesh and the sphere");
    // Flat: none.
    let (_, surf) = sdf.surface(Vec3::new(-5.0, 1.0, 0.0), &mut c);
    assert_eq!(surf.weight, 0.0);
    // The cavity of the box minus the mesh: the mesh's normal, inwards.
    let (_, surf) = sdf.surface(Vec3::new(0.0, 0.0, 5.0) + Vec3::new(0.0, 0.45, 0.0), &mut c);
    assert_eq!(surf.weight, 1.0);
    assert!(surf.normal.angle_between(-Vec3::Y) < 0.05, "{}", surf.normal);
}

#[test]
fn gltf_normals_are_corner_normals_through_the_node_transform() {
    // A glTF sphere whose NORMAL is its radial direction, under a node
    // scale of (2, 1, 1): the corner normals are the normals by the inverse
    // transpose, normalize(n / s), within 1e-5 (length of the difference), and the mesh defaults
    // to smooth shading. Without NORMAL it has no file normals.
    use base64::Engine;
    let m = uv_sphere(1.0, 16);
    let mut buf = Vec::new();
    for p in m.positions.iter().chain(m.positions.iter()) {
        for c in p.normalize().to_array() {
            buf.extend_from_slice(&c.to_le_bytes());
        }
    }
    let vec_len = 12 * m.positions.len();
    for t in &m.tris {
        for i in t {
            buf.extend_from_slice(&i.to_le_bytes());
        }
    }
    let b64 = base64::engine::general_purpose::STANDARD.encode(&buf);
    let gltf = |normal: bool| {
        let attrs = if normal {
            r#""POSITION": 0, "NORMAL": 1"#
        } else {
            r#""POSITION": 0"#
        };
        format!(
            r#"{{"asset": {{"version": "2.0"}}, "scene": 0, "scenes": [{{"nodes": [0]}}],
 "nodes": [{{"mesh": 0, "scale": [2, 1, 1]}}],
 "meshes": [{{"primitives": [{{"attributes": {{{attrs}}}, "indices": 2}}]}}],
 "buffers": [{{"uri": "data:application/octet-stream;base64,{b64}", "byteLength": {total}}}],
 "bufferViews": [{{"buffer": 0, "byteOffset": 0, "byteLength": {vec_len}}},
                 {{"buffer": 0, "byteOffset": {vec_len}, "byteLength": {vec_len}}},
                 {{"buffer": 0, "byteOffset": {idx_at}, "byteLength": {idx_len}}}],
 "accessors": [{{"bufferView": 0, "componentType": 5126, "count": {nv}, "type": "VEC3", "min": [-1, -1, -1], "max": [1, 1, 1]}},
               {{"bufferView": 1, "componentType": 5126, "count": {nv}, "type": "VEC3"}},
               {{"bufferView": 2, "componentType": 5125, "count": {ni}, "type": "SCALAR"}}]}}"#,
            total = buf.len(),
            idx_at = 2 * vec_len,
            idx_len = buf.len() - 2 * vec_len,
            nv = m.positions.len(),
            ni = 3 * m.tris.len(),
        )
    };
    let limits = MeshLimits::default();
    let g = TriMesh::from_gltf_bytes(gltf(true).as_bytes(), "n.gltf", &limits).unwrap();
    assert!(g.has_file_normals());
    assert_eq!(g.default_shading(), Shading::Smooth);
    let s = Vec3A::new(2.0, 1.0, 1.0);
    for (t, c) in g.triangles().iter().zip(g.corner_normals()) {
        for (p, n) in t.corners().into_iter().zip(c.corners()) {
            let want = (p / s / s).normalize();
            assert!((n - want).length() < 1e-5, "{n} vs {want} at {p}");
        }
    }
    let plain = TriMesh::from_gltf_bytes(gltf(false).as_bytes(), "plain.gltf", &limits).unwrap();
    assert!(!plain.has_file_normals());
    assert_eq!(plain.default_shading(), Shading::Flat);
}
