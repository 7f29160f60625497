//! glTF 2.0 (`.gltf` with embedded base64 or adjacent buffers) and GLB,
//! with the gltf crate: every triangle primitive of every mesh, placed by
//! the node transforms of the default scene (or of every mesh untransformed
//! when the file has no scene).

use super::MeshError;
use base64::Engine;
use glam::{Mat4, Vec3};
use gltf::mesh::Mode;
use std::path::Path;

type Out = (Vec<Vec3>, Vec<[u32; 3]>);

fn buffer_data(gltf: &gltf::Gltf, dir: &Path, file: &Path) -> Result<Vec<Vec<u8>>, MeshError> {
    let format = |message: String| MeshError::Format {
        file: file.to_path_buf(),
        message,
    };
    gltf.buffers()
        .map(|b| {
            let data = match b.source() {
                gltf::buffer::Source::Bin => gltf
                    .blob
                    .clone()
                    .ok_or_else(|| format("buffer refers to a missing GLB binary chunk".into()))?,
                gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                    let b64 = uri
                        .split_once(";base64,")
                        .map(|(_, d)| d)
                        .ok_or_else(|| format("a data URI buffer must be base64".into()))?;
                    base64::engine::general_purpose::STANDARD
                        .decode(b64)
                        .map_err(|e| format(format!("bad base64 buffer: {e}")))?
                }
                gltf::buffer::Source::Uri(uri) => {
                    let p = dir.join(uri);
                    std::fs::read(&p).map_err(|error| MeshError::Io { file: p, error })?
                }
            };
            if data.len() < b.length() {
                return Err(format(format!(
                    "buffer {} has {} bytes, less than its declared {}",
                    b.index(),
                    data.len(),
                    b.length()
                )));
            }
            Ok(data)
        })
        .collect()
}

fn primitives(mesh: gltf::Mesh, m: Mat4, buffers: &[Vec<u8>], out: &mut Out, file: &Path) -> Result<(), MeshError> {
    let format = |message: String| MeshError::Format {
        file: file.to_path_buf(),
        message,
    };
    for prim in mesh.primitives() {
        let mode = prim.mode();
        if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
            continue;
        }
        let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
        let Some(pos) = reader.read_positions() else {
            continue;
        };
        let base = out.0.len() as u32;
        out.0.extend(pos.map(|p| m.transform_point3(Vec3::from_array(p))));
        let n = out.0.len() as u32 - base;
        let idx: Vec<u32> = match reader.read_indices() {
            Some(i) => i.into_u32().collect(),
            None => (0..n).collect(),
        };
        if let Some(bad) = idx.iter().find(|&&i| i >= n) {
            return Err(format(format!(
                "mesh {} primitive {}: index {bad} is out of range ({n} vertices)",
                mesh.index(),
                prim.index()
            )));
        }
        let flip = m.determinant() < 0.0;
        let mut push = |a: u32, b: u32, c: u32| {
            let t = [base + a, base + b, base + c];
            out.1.push(if flip { [t[0], t[2], t[1]] } else { t });
        };
        match mode {
            Mode::Triangles => idx.chunks_exact(3).for_each(|c| push(c[0], c[1], c[2])),
            Mode::TriangleStrip => {
                for i in 2..idx.len() {
                    if i % 2 == 0 {
                        push(idx[i - 2], idx[i - 1], idx[i]);
                    } else {
                        push(idx[i - 1], idx[i - 2], idx[i]);
                    }
                }
            }
            _ => (2..idx.len()).for_each(|i| push(idx[0], idx[i - 1], idx[i])),
        }
    }
    Ok(())
}

fn visit(
    node: gltf::Node,
    parent: Mat4,
    buffers: &[Vec<u8>],
    out: &mut Out,
    file: &Path,
    depth: usize,
) -> Result<(), MeshError> {
    if depth > 64 {
        return Err(MeshError::Format {
            file: file.to_path_buf(),
            message: "the node hierarchy is deeper than 64 levels (a cycle?)".into(),
        });
    }
    let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
    if let Some(mesh) = node.mesh() {
        primitives(mesh, m, buffers, out, file)?;
    }
    for c in node.children() {
        visit(c, m, buffers, out, file, depth + 1)?;
    }
    Ok(())
}

/// Reads positions and triangles from a `.gltf` or `.glb` file.
pub(super) fn read(path: &Path) -> Result<Out, MeshError> {
    let bytes = std::fs::read(path).map_err(|error| MeshError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    let gltf = gltf::Gltf::from_slice(&bytes).map_err(|e| MeshError::Format {
        file: path.to_path_buf(),
        message: format!("not a valid glTF file: {e}"),
    })?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let buffers = buffer_data(&gltf, dir, path)?;
    let mut out = (Vec::new(), Vec::new());
    match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => {
            for n in scene.nodes() {
                visit(n, Mat4::IDENTITY, &buffers, &mut out, path, 0)?;
            }
        }
        None => {
            for mesh in gltf.meshes() {
                primitives(mesh, Mat4::IDENTITY, &buffers, &mut out, path)?;
            }
        }
    }
    Ok(out)
}
