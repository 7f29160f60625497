//! glTF 2.0 and binary glTF: one mesh of one triangle primitive (positions
//! with their box, normals, linear `COLOR_0`, `u32` indices) in one node.
//! The document is a gltf-json `Root` (checked by its types as it is
//! built), the binary container gltf's `Glb`.

use super::{IndexedMesh, Result};
use base64::Engine;
use gltf::json;
use std::borrow::Cow;
use std::io::Write;

/// The binary buffer (positions, normals, colours, indices) and the document that describes it.
fn document(mesh: &IndexedMesh, uri: Option<String>) -> Result<(json::Root, Vec<u8>)> {
    let n = mesh.positions.len();
    let mut bin = Vec::with_capacity(n * 36 + mesh.triangles.len() * 12);
    for list in [&mesh.positions, &mesh.normals, &mesh.colors] {
        for v in list.iter() {
            for x in v.to_array() {
                bin.extend_from_slice(&x.to_le_bytes());
            }
        }
    }
    for t in &mesh.triangles {
        for i in t {
            bin.extend_from_slice(&i.to_le_bytes());
        }
    }
    let lo = mesh.positions.iter().fold(glam::Vec3::INFINITY, |a, &p| a.min(p));
    let hi = mesh.positions.iter().fold(glam::Vec3::NEG_INFINITY, |a, &p| a.max(p));
    let vec3 = (n * 12) as u64;
    let uri = uri.map(|u| format!("{u}{}", base64::engine::general_purpose::STANDARD.encode(&bin)));
    let doc = serde_json::json!({
        "asset": {"version": "2.0", "generator": "raymarch mesh"},
        "scene": 0,
        "scenes": [{"nodes": [0]}],
        "nodes": [{"mesh": 0}],
        "meshes": [{"primitives": [{
            "attributes": {"POSITION": 0, "NORMAL": 1, "COLOR_0": 2},
            "indices": 3,
            "mode": 4
        }]}],
        "buffers": [{"byteLength": bin.len(), "uri": uri}],
        "bufferViews": [
            {"buffer": 0, "byteOffset": 0, "byteLength": 3 * vec3, "byteStride": 12, "target": 34962},
            {"buffer": 0, "byteOffset": 3 * vec3, "byteLength": mesh.triangles.len() * 12, "target": 34963}
        ],
        "accessors": [
            {"bufferView": 0, "byteOffset": 0, "componentType": 5126, "count": n, "type": "VEC3",
             "min": lo.to_array(), "max": hi.to_array()},
            {"bufferView": 0, "byteOffset": vec3, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 0, "byteOffset": 2 * vec3, "componentType": 5126, "count": n, "type": "VEC3"},
            {"bufferView": 1, "byteOffset": 0, "componentType": 5125, "count": mesh.triangles.len() * 3, "type": "SCALAR"}
        ]
    });
    let mut doc = doc;
    if doc["buffers"][0]["uri"].is_null() {
        doc["buffers"][0].as_object_mut().expect("object").remove("uri");
    }
    let root: json::Root = serde_json::from_value(doc)?;
    Ok((root, bin))
}

/// Writes `mesh` as glTF text with the buffer embedded as a data URI.
pub fn write_gltf(mesh: &IndexedMesh, w: &mut impl Write) -> Result<()> {
    let (root, _) = document(mesh, Some("data:application/octet-stream;base64,".into()))?;
    w.write_all(&root.to_vec()?)?;
    Ok(())
}

/// Writes `mesh` as binary glTF.
pub fn write_glb(mesh: &IndexedMesh, w: &mut impl Write) -> Result<()> {
    let (root, bin) = document(mesh, None)?;
    let json = root.to_vec()?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0, // computed by to_writer
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_writer(w)?;
    Ok(())
}
