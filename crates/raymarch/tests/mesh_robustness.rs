//! Hostile mesh files: the limits (tested with small limits, so that no
//! huge file is needed), glTF files whose declared counts, lengths and
//! offsets are huge or wrong, node graphs that would instance a mesh
//! exponentially, and OBJ files with bad numbers. Each must be a clear
//! error, quickly, without a panic or a large allocation.

use raymarch::mesh::{MeshLimits, TriMesh, MAX_FILE_BYTES, MAX_TRIANGLES, MAX_VERTICES};
use serde_json::{json, Value};
use std::time::Instant;

const TETRA_POS: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [0., 1., 0.], [0., 0., 1.]];
const TETRA_IDX: [u32; 12] = [0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3];

fn buffer() -> Vec<u8> {
    let mut b: Vec<u8> = TETRA_POS.iter().flatten().flat_map(|c| c.to_le_bytes()).collect();
    b.extend(TETRA_IDX.iter().flat_map(|i| i.to_le_bytes()));
    b
}

/// A valid glTF tetrahedron with an embedded buffer (48 bytes of positions, 48 of indices).
fn tetra() -> Value {
    use base64::Engine;
    let data = base64::engine::general_purpose::STANDARD.encode(buffer());
    json!({
        "asset": {"version": "2.0"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{"attributes": {"POSITION": 0}, "indices": 1}]}],
        "buffers": [{"uri": format!("data:application/octet-stream;base64,{data}"), "byteLength": 96}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 48},
            {"buffer": 0, "byteOffset": 48, "byteLength": 48}
        ],
        "accessors": [
            {"bufferView": 0, "componentType": 5126, "count": 4, "type": "VEC3", "min": [0, 0, 0], "max": [1, 1, 1]},
            {"bufferView": 1, "componentType": 5125, "count": 12, "type": "SCALAR"}
        ]
    })
}

fn load(doc: &Value, limits: &MeshLimits) -> Result<TriMesh, String> {
    let bytes = serde_json::to_vec(doc).unwrap();
    TriMesh::from_gltf_bytes(&bytes, "t.gltf", limits).map_err(|e| e.to_string())
}

/// The error for `doc`, which must come quickly.
fn error(doc: &Value) -> String {
    let start = Instant::now();
    let e = load(doc, &MeshLimits::default()).expect_err("loads");
    assert!(start.elapsed().as_secs_f64() < 2.0, "{e}: took {:?}", start.elapsed());
    e
}

/// `doc` with the value at `pointer` set (its last key added if missing).
fn with(mut doc: Value, pointer: &str, value: Value) -> Value {
    let (parent, key) = pointer.rsplit_once('/').unwrap();
    match doc.pointer_mut(parent).unwrap_or_else(|| panic!("{pointer}")) {
        Value::Array(a) => a[key.parse::<usize>().unwrap()] = value,
        Value::Object(o) => {
            o.insert(key.to_string(), value);
        }
        _ => panic!("{pointer}"),
    }
    doc
}

#[test]
fn the_valid_tetrahedron_loads() {
    let m = load(&tetra(), &MeshLimits::default()).unwrap();
    assert_eq!((m.triangle_count(), m.vertex_count()), (4, 4));
    assert!(m.distance(glam::Vec3::splat(0.1)) < 0.0);
}

#[test]
fn the_default_limits_are_the_documented_constants() {
    let l = MeshLimits::default();
    assert_eq!(
        (l.triangles, l.vertices, l.file_bytes),
        (MAX_TRIANGLES, MAX_VERTICES, MAX_FILE_BYTES)
    );
    assert_eq!(
        (MAX_TRIANGLES, MAX_VERTICES, MAX_FILE_BYTES),
        (10_000_000, 30_000_000, 1 << 30)
    );
}

#[test]
fn huge_declared_counts_and_lengths_are_clear_errors() {
    let cases = [
        (
            "/accessors/0/count",
            json!(4294967295u64),
            "t.gltf: accessor 0 (POSITION): 4294967295 elements (offset 0, stride 12) run past the end of buffer view 0 (48 bytes)",
        ),
        (
            "/accessors/1/count",
            json!(1u64 << 40),
            "t.gltf: accessor 1 (indices): 1099511627776 elements (offset 0, stride 4) run past the end of buffer view 1 (48 bytes)",
        ),
        (
            "/accessors/0/byteOffset",
            json!(u64::MAX / 2),
            "t.gltf: accessor 0 (POSITION): 4 elements (offset 9223372036854775807, stride 12) run past the end of buffer view 0 (48 bytes)",
        ),
        (
            "/bufferViews/0/byteLength",
            json!(4294967296u64),
            "t.gltf: accessor 0 (POSITION): buffer view 0 (offset 0, length 4294967296) runs past the end of its buffer (96 bytes)",
        ),
        (
            "/bufferViews/0/byteOffset",
            json!(u64::MAX - 8),
            "t.gltf: accessor 0 (POSITION): buffer view 0 (offset 18446744073709551607, length 48) runs past the end of its buffer (96 bytes)",
        ),
        (
            "/buffers/0/byteLength",
            json!(1u64 << 50),
            "t.gltf: buffer 0 has 96 bytes, less than its declared 1125899906842624",
        ),
        (
            "/bufferViews/0/byteStride",
            json!(4),
            "t.gltf: accessor 0 (POSITION): the stride 4 is less than the element size 12",
        ),
        ("/accessors/0/count", json!(0), "t.gltf: accessor 0 (POSITION): has no elements"),
        (
            "/accessors/1/componentType",
            json!(5126),
            "t.gltf: accessor 1 (indices): must be SCALAR of unsigned 8, 16 or 32-bit integers, not Scalar of F32",
        ),
        (
            "/accessors/0/type",
            json!("VEC2"),
            "t.gltf: accessor 0 (POSITION): must be VEC3 of 32-bit floats, not Vec2 of F32",
        ),
        (
            "/meshes/0/primitives/0/attributes/POSITION",
            json!(7),
            "t.gltf: not a valid glTF file: mesh 0 primitive 0: POSITION refers to accessor 7, but there are 2",
        ),
    ];
    for (pointer, value, expected) in cases {
        assert_eq!(error(&with(tetra(), pointer, value)), expected, "{pointer}");
    }
}

#[test]
fn sparse_accessors_and_accessors_without_views_are_refused() {
    let mut doc = tetra();
    doc["accessors"][0]["sparse"] = json!({"count": 1,
        "indices": {"bufferView": 1, "componentType": 5125},
        "values": {"bufferView": 0}});
    assert_eq!(
        error(&doc),
        "t.gltf: accessor 0 (POSITION): sparse accessors are not supported"
    );
    let mut doc = tetra();
    doc["accessors"][1].as_object_mut().unwrap().remove("bufferView");
    // The gltf crate's validation refuses this one (an accessor without a
    // view is all zeros to the specification, and needs `sparse`).
    assert_eq!(
        error(&doc),
        "t.gltf: not a valid glTF file: invalid glTF: accessors[1].bufferView: Missing data;"
    );
}

#[test]
fn an_index_past_the_vertices_is_an_error() {
    let mut b = buffer();
    b[48..52].copy_from_slice(&9u32.to_le_bytes());
    use base64::Engine;
    let uri = format!("data:,;base64,{}", base64::engine::general_purpose::STANDARD.encode(&b));
    let doc = with(tetra(), "/buffers/0/uri", json!(uri));
    assert_eq!(
        error(&doc),
        "t.gltf: mesh 0 primitive 0: index 9 is out of range (4 vertices)"
    );
}

#[test]
fn node_graphs_that_instance_exponentially_are_refused() {
    // 40 levels, each node listing the next twice: 2^40 paths to the mesh.
    let mut nodes: Vec<Value> = (0..40).map(|i| json!({"children": [i + 1, i + 1]})).collect();
    nodes.push(json!({"mesh": 0}));
    let doc = with(tetra(), "/nodes", json!(nodes));
    assert_eq!(
        error(&doc),
        "t.gltf: node 40 is reached twice (the node hierarchy must be a tree, and each scene node a root)"
    );
    // The scene naming one node twice.
    let doc = with(tetra(), "/scenes/0/nodes", json!([0, 0]));
    assert!(error(&doc).contains("node 0 is reached twice"));
    // A cycle.
    let doc = with(
        tetra(),
        "/nodes",
        json!([{"children": [1]}, {"children": [0], "mesh": 0}]),
    );
    assert!(error(&doc).contains("reached twice") || error(&doc).contains("not a valid glTF"));
}

#[test]
fn instancing_is_bounded_by_the_limits() {
    // 1000 nodes each instancing the tetrahedron (legal): 4000 vertices, 4000 triangles.
    let nodes: Vec<Value> = (0..1000)
        .map(|i| json!({"mesh": 0, "translation": [i * 2, 0, 0]}))
        .collect();
    let doc = with(
        with(tetra(), "/nodes", json!(nodes)),
        "/scenes/0/nodes",
        json!((0..1000).collect::<Vec<_>>()),
    );
    let m = load(&doc, &MeshLimits::default()).unwrap();
    assert_eq!(m.triangle_count(), 4000);
    let small = MeshLimits {
        triangles: 3999,
        ..MeshLimits::default()
    };
    assert_eq!(
        load(&doc, &small).unwrap_err(),
        "t.gltf: mesh 0 primitive 0: more than 30000000 vertices or 3999 triangles, the limits for a mesh"
    );
    let small = MeshLimits {
        vertices: 100,
        ..MeshLimits::default()
    };
    assert!(load(&doc, &small).unwrap_err().contains("more than 100 vertices"));
}

#[test]
fn non_finite_and_huge_transformed_vertices_are_refused() {
    let doc = with(tetra(), "/nodes/0", json!({"mesh": 0, "scale": [1e30, 1, 1]}));
    assert_eq!(
        error(&doc),
        "t.gltf: vertex 1 is out of range: [1000000000000000000000000000000, 0, 0] (coordinates must be within ±1e6)"
    );
    let doc = with(
        tetra(),
        "/nodes/0",
        json!({"mesh": 0, "scale": [1e30, 1e30, 1e30], "translation": [3e38, 0, 0]}),
    );
    assert!(error(&doc).contains("is not finite") || error(&doc).contains("out of range"));
}

#[test]
fn denormal_and_sliver_triangles_give_finite_distances() {
    use glam::Vec3;
    // Found by the fuzzer: an edge of 1.8e-44 passed the zero-area test,
    // and every closest-point query returned infinity.
    let tiny = TriMesh::new(
        vec![Vec3::ZERO, Vec3::new(1.8e-44, 0.0, 0.0), Vec3::Y, Vec3::Z],
        vec![[0, 1, 2], [0, 2, 3]],
        "t",
    )
    .unwrap();
    assert_eq!(tiny.degenerate_count(), 1);
    assert_eq!(tiny.triangle_count(), 1);
    // A sliver 1e-7 thick (its area cancels in f32) next to a normal triangle.
    let sliver = TriMesh::new(
        vec![Vec3::ZERO, Vec3::X, Vec3::new(0.5, 1e-7, 0.0), Vec3::new(0.0, 0.0, 5.0)],
        vec![[0, 1, 2]],
        "s",
    )
    .unwrap();
    for p in [
        Vec3::new(0.5, 0.0, 0.0),
        Vec3::new(0.3, 1e-8, 1e-3),
        Vec3::new(0.5, 0.5, 0.5),
        Vec3::splat(1e12),
    ] {
        for m in [&tiny, &sliver] {
            let c = m.closest(p);
            assert!(c.dist2.is_finite() && c.point.is_finite(), "{} at {p}: {c:?}", m.name());
            assert!(m.distance(p).is_finite());
            assert_eq!(c.dist2, m.closest_brute(p).dist2, "{} at {p}", m.name());
        }
    }
    // The sliver's distance is that of its long edge, within f32 rounding.
    let d = sliver.unsigned_distance(Vec3::new(0.3, -1.0, 0.0));
    assert!((d - 1.0).abs() < 1e-5, "{d}");
}

#[test]
fn external_buffers_cannot_be_read_from_memory() {
    let doc = with(tetra(), "/buffers/0/uri", json!("/etc/passwd"));
    assert_eq!(
        error(&doc),
        "t.gltf: buffer 0 refers to the external file `/etc/passwd`, which a glTF read from memory cannot load"
    );
}

#[test]
fn glb_headers_that_lie_are_errors() {
    let json = serde_json::to_vec(&tetra()).unwrap();
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend(4u32.to_le_bytes()); // declared total length 4: less than the header
    let e = TriMesh::from_gltf_bytes(&glb, "t.glb", &MeshLimits::default())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "t.glb: not a valid glTF file: the GLB header declares 4 bytes, less than the header itself"
    );
    let e = TriMesh::from_gltf_bytes(b"glTF\x02\0", "t.glb", &MeshLimits::default())
        .unwrap_err()
        .to_string();
    assert_eq!(e, "t.glb: not a valid glTF file: the GLB header is cut short");
    // A JSON chunk declaring 4 GiB.
    let mut glb = b"glTF".to_vec();
    glb.extend(2u32.to_le_bytes());
    glb.extend(((20 + json.len()) as u32).to_le_bytes());
    glb.extend(u32::MAX.to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json);
    let e = TriMesh::from_gltf_bytes(&glb, "t.glb", &MeshLimits::default())
        .unwrap_err()
        .to_string();
    assert!(e.starts_with("t.glb: not a valid glTF file: "), "{e}");
}

#[test]
fn serde_messages_that_quote_the_input_are_clipped() {
    let long = "x".repeat(100_000);
    let doc = json!({"asset": {"version": "2.0"}, "nodes": long});
    let e = error(&doc);
    assert!(
        e.len() < 600 && e.contains("characters ...]"),
        "{} bytes: {}",
        e.len(),
        &e[..200]
    );
}

#[test]
fn obj_limits_are_checked_line_by_line() {
    let small = MeshLimits {
        triangles: 2,
        vertices: 5,
        ..MeshLimits::default()
    };
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    assert_eq!(
        TriMesh::from_obj_bytes(obj.as_bytes(), "t.obj", &small)
            .unwrap_err()
            .to_string(),
        "t.obj: line 7: more than 2 triangles, the limit for a mesh"
    );
    let m = TriMesh::from_obj_bytes(obj.as_bytes(), "t.obj", &MeshLimits::default()).unwrap();
    assert_eq!(m.triangle_count(), 4);
    let many = "v 0 0 0\n".repeat(6);
    assert_eq!(
        TriMesh::from_obj_bytes(many.as_bytes(), "t.obj", &small)
            .unwrap_err()
            .to_string(),
        "t.obj: line 6: more than 5 vertices, the limit for a mesh"
    );
    // A long word is quoted clipped.
    let long = format!("v 0 0 {}\n", "9".repeat(50_000));
    let e = TriMesh::from_obj_bytes(long.as_bytes(), "t.obj", &small)
        .unwrap_err()
        .to_string();
    assert!(
        e.starts_with("t.obj: line 1: vertex coordinate `9999") && e.len() < 200,
        "{e}"
    );
}

#[test]
fn the_file_size_limit_applies_to_mesh_files_and_gltf_buffers() {
    let dir = tempfile::tempdir().unwrap();
    let obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
    std::fs::write(dir.path().join("t.obj"), obj).unwrap();
    let small = MeshLimits {
        file_bytes: 50,
        ..MeshLimits::default()
    };
    let e = TriMesh::load_inside(dir.path(), "t.obj", &small)
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("t.obj: the file is 64 bytes, more than the limit of 50 bytes"),
        "{e}"
    );
    assert!(TriMesh::load_inside(dir.path(), "t.obj", &MeshLimits::default()).is_ok());

    // A .gltf of under 1000 bytes with an external buffer file of 2000
    // bytes (96 used): a limit of 1000 passes the .gltf and refuses the buffer.
    let mut bin = buffer();
    bin.resize(2000, 0);
    std::fs::write(dir.path().join("t.bin"), bin).unwrap();
    let doc = with(tetra(), "/buffers/0/uri", json!("t.bin"));
    let text = serde_json::to_vec(&doc).unwrap();
    assert!(text.len() < 1000);
    std::fs::write(dir.path().join("t.gltf"), &text).unwrap();
    let limits = |file_bytes| MeshLimits {
        file_bytes,
        ..MeshLimits::default()
    };
    assert!(TriMesh::load_inside(dir.path(), "t.gltf", &limits(2000)).is_ok());
    let e = TriMesh::load_inside(dir.path(), "t.gltf", &limits(1000))
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.ends_with("t.bin: the file is 2000 bytes, more than the limit of 1000 bytes"),
        "{e}"
    );
}

#[test]
fn gltf_buffers_must_stay_inside_the_root() {
    let root = tempfile::tempdir().unwrap();
    std::fs::create_dir(root.path().join("models")).unwrap();
    std::fs::write(root.path().join("t.bin"), buffer()).unwrap();
    // models/a.gltf -> ../t.bin stays inside the root; ../../t.bin does not.
    let inside = with(tetra(), "/buffers/0/uri", json!("../t.bin"));
    std::fs::write(root.path().join("models/a.gltf"), serde_json::to_vec(&inside).unwrap()).unwrap();
    assert!(TriMesh::load_inside(root.path(), "models/a.gltf", &MeshLimits::default()).is_ok());
    let outside = with(tetra(), "/buffers/0/uri", json!("../../t.bin"));
    std::fs::write(root.path().join("models/b.gltf"), serde_json::to_vec(&outside).unwrap()).unwrap();
    let e = TriMesh::load_inside(root.path(), "models/b.gltf", &MeshLimits::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("buffer 0: `../../t.bin` leads out of the scene's directory") && e.contains("--allow-outside-paths"),
        "{e}"
    );
    let absolute = with(tetra(), "/buffers/0/uri", json!(root.path().join("t.bin")));
    std::fs::write(
        root.path().join("models/c.gltf"),
        serde_json::to_vec(&absolute).unwrap(),
    )
    .unwrap();
    let e = TriMesh::load_inside(root.path(), "models/c.gltf", &MeshLimits::default())
        .map(|_| ())
        .unwrap_err()
        .to_string();
    assert!(e.contains("is an absolute path"), "{e}");
    // The unrestricted loader reads it.
    assert!(TriMesh::load(&root.path().join("models/c.gltf")).is_ok());
}
