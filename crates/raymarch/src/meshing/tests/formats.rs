//! Every format read back by an independent reader gives the same triangles:
//! the gltf crate (glTF, GLB), tobj (OBJ), stl_io (STL), ply-rs-bw (PLY); and
//! glTF and OBJ load back as the scene format's `mesh` node (closed, so signed).

use super::super::write::{save, MeshFormat};
use super::*;
use crate::mesh::{MeshLimits, SignMethod, TriMesh};
use base64::Engine;

/// Triangles as corner positions, each rotated to start at its smallest
/// corner (keeping the winding), sorted.
fn canonical(tris: impl Iterator<Item = [Vec3; 3]>) -> Vec<[[u32; 3]; 3]> {
    let mut out: Vec<[[u32; 3]; 3]> = tris
        .map(|t| {
            let k = t.map(|p| p.to_array().map(f32::to_bits));
            let i = (0..3).min_by_key(|&i| k[i]).unwrap();
            [k[i], k[(i + 1) % 3], k[(i + 2) % 3]]
        })
        .collect();
    out.sort_unstable();
    out
}

fn indexed(p: &[Vec3], t: &[[u32; 3]]) -> Vec<[[u32; 3]; 3]> {
    canonical(t.iter().map(|t| t.map(|i| p[i as usize])))
}

fn sample() -> IndexedMesh {
    let sdf = Sdf::union(vec![
        Sdf::sphere(0.6),
        Sdf::cuboid(Vec3::new(0.3, 0.8, 0.3)).translate(Vec3::new(0.7, 0.0, 0.0)),
    ]);
    mesh_at(&sdf, 24).1.mesh
}

fn gltf_triangles(bytes: &[u8]) -> Vec<[[u32; 3]; 3]> {
    let g = gltf::Gltf::from_slice(bytes).unwrap();
    let buffers: Vec<Vec<u8>> = g
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().unwrap(),
            gltf::buffer::Source::Uri(uri) => {
                let data = uri.split_once("base64,").unwrap().1;
                base64::engine::general_purpose::STANDARD.decode(data).unwrap()
            }
        })
        .collect();
    let prim = g.meshes().next().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|b| Some(buffers[b.index()].as_slice()));
    let p: Vec<Vec3> = reader.read_positions().unwrap().map(Vec3::from).collect();
    let n: Vec<Vec3> = reader.read_normals().unwrap().map(Vec3::from).collect();
    assert_eq!(n.len(), p.len());
    assert!(reader.read_colors(0).is_some());
    let i: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    let t: Vec<[u32; 3]> = i.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
    indexed(&p, &t)
}

#[test]
fn every_format_reads_back_the_same_triangles() {
    let m = sample();
    assert!(check(&m).is_watertight_manifold());
    let want = indexed(&m.positions, &m.triangles);
    let dir = tempfile::tempdir().unwrap();
    for ext in MeshFormat::EXTENSIONS {
        let path = dir.path().join(format!("out.{ext}"));
        let format = save(&m, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let got = match format {
            MeshFormat::Glb | MeshFormat::Gltf => gltf_triangles(&bytes),
            MeshFormat::Obj => {
                let opts = tobj::LoadOptions {
                    triangulate: true,
                    single_index: true,
                    ..Default::default()
                };
                let (models, _) =
                    tobj::load_obj_buf(&mut bytes.as_slice(), &opts, |_| Err(tobj::LoadError::OpenFileFailed)).unwrap();
                let mesh = &models[0].mesh;
                assert_eq!(mesh.vertex_color.len(), mesh.positions.len());
                assert_eq!(mesh.normals.len(), mesh.positions.len());
                let p: Vec<Vec3> = mesh.positions.chunks(3).map(Vec3::from_slice).collect();
                let t: Vec<[u32; 3]> = mesh.indices.chunks(3).map(|c| [c[0], c[1], c[2]]).collect();
                indexed(&p, &t)
            }
            MeshFormat::Stl => {
                let s = stl_io::read_stl(&mut std::io::Cursor::new(&bytes)).unwrap();
                let p: Vec<Vec3> = s.vertices.iter().map(|v| Vec3::from(v.0)).collect();
                let t: Vec<[u32; 3]> = s.faces.iter().map(|f| f.vertices.map(|i| i as u32)).collect();
                indexed(&p, &t)
            }
            MeshFormat::Ply => {
                use ply_rs_bw::ply::Property;
                let parser = ply_rs_bw::parser::Parser::<ply_rs_bw::ply::DefaultElement>::new();
                let ply = parser.read_ply(&mut bytes.as_slice()).unwrap();
                let f = |e: &ply_rs_bw::ply::DefaultElement, k: &str| match e[k] {
                    Property::Float(x) => x,
                    _ => panic!("{k}"),
                };
                let p: Vec<Vec3> = ply.payload["vertex"]
                    .iter()
                    .map(|e| Vec3::new(f(e, "x"), f(e, "y"), f(e, "z")))
                    .collect();
                assert!(matches!(ply.payload["vertex"][0]["red"], Property::UChar(_)));
                let t: Vec<[u32; 3]> = ply.payload["face"]
                    .iter()
                    .map(|e| match &e["vertex_indices"] {
                        Property::ListUInt(v) => [v[0], v[1], v[2]],
                        other => panic!("{other:?}"),
                    })
                    .collect();
                indexed(&p, &t)
            }
        };
        assert_eq!(got.len(), want.len(), "{ext}");
        assert!(got == want, "{ext}: the triangles differ");
    }
}

#[test]
fn gltf_and_obj_load_back_as_closed_mesh_nodes() {
    let m = sample();
    let dir = tempfile::tempdir().unwrap();
    for ext in ["glb", "gltf", "obj"] {
        let path = dir.path().join(format!("out.{ext}"));
        save(&m, &path).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let back = match ext {
            "obj" => TriMesh::from_obj_bytes(&bytes, "out", &MeshLimits::default()),
            _ => TriMesh::from_gltf_bytes(&bytes, "out", &MeshLimits::default()),
        }
        .unwrap();
        assert_eq!(
            back.sign_method(),
            SignMethod::PseudoNormal,
            "{ext}: {:?}",
            back.warnings()
        );
        assert_eq!(back.triangle_count(), m.triangles.len(), "{ext}");
        assert!(back.warnings().is_empty(), "{ext}: {:?}", back.warnings());
    }
}

#[test]
fn unknown_extensions_are_refused_and_nothing_is_left() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.fbx");
    assert!(save(&sample(), &path).is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
}
