//! glTF 2.0 (`.gltf` with embedded base64 or adjacent buffers) and GLB,
//! with the gltf crate: every triangle primitive of every mesh, placed by
//! the node transforms of the default scene (or of every mesh untransformed
//! when the file has no scene).
//!
//! The gltf crate checks the file's structure (indices refer to existing
//! objects) but trusts its numbers: its accessor reader computes
//! `offset + stride * (count - 1)` unchecked and reads elements of the type
//! it expects whatever the accessor declares. So every accessor used is
//! checked here first (type, count, offsets and lengths against the actual
//! bytes, with checked arithmetic), and so are the node hierarchy (a tree,
//! as the specification requires: a node reached twice is refused, so that
//! a small file cannot instance itself exponentially) and the running
//! vertex and triangle counts against the limits.

use super::{MeshError, MeshLimits, Soup};
use base64::Engine;
use glam::{Mat4, Vec3};
use gltf::accessor::{DataType, Dimensions};
use gltf::mesh::Mode;
use std::path::{Path, PathBuf};

/// Positions, triangles, and a normal per position (zero where its
/// primitive has no `NORMAL`).
type Out = (Vec<Vec3>, Vec<[u32; 3]>, Vec<Vec3>);

/// Where a glTF's external buffers (`"uri": "spot.bin"`) may come from.
pub(super) enum External<'a> {
    /// Nowhere: the glTF was read from memory.
    None,
    /// Relative to `dir` (the glTF file's directory), anywhere.
    Anywhere(&'a Path),
    /// Relative to `dir`, inside `root` (see [`super::resolve`]).
    Inside {
        /// The root directory the files must stay in.
        root: &'a Path,
        /// The glTF file's directory, relative to `root`.
        dir: &'a Path,
    },
}

struct Reader<'a> {
    file: &'a Path,
    limits: &'a MeshLimits,
}

impl Reader<'_> {
    fn err(&self, message: String) -> MeshError {
        MeshError::Format {
            file: self.file.to_path_buf(),
            message,
        }
    }

    fn external(&self, b: &gltf::Buffer, uri: &str, ext: &External) -> Result<Vec<u8>, MeshError> {
        let path: PathBuf = match ext {
            External::None => {
                return Err(self.err(format!(
                    "buffer {} refers to the external file `{}`, which a glTF read from memory cannot load",
                    b.index(),
                    super::clip(uri, 40)
                )))
            }
            External::Anywhere(dir) => dir.join(uri),
            External::Inside { root, dir } => super::resolve(root, dir, uri)
                .map_err(|e| self.err(format!("buffer {}: {}", b.index(), e.message(&super::clip(uri, 40)))))?,
        };
        super::read_limited(&path, self.limits.file_bytes)
    }

    fn buffers(&self, gltf: &gltf::Gltf, ext: &External) -> Result<Vec<Vec<u8>>, MeshError> {
        gltf.buffers()
            .map(|b| {
                let data = match b.source() {
                    gltf::buffer::Source::Bin => gltf
                        .blob
                        .clone()
                        .ok_or_else(|| self.err("buffer refers to a missing GLB binary chunk".into()))?,
                    gltf::buffer::Source::Uri(uri) if uri.starts_with("data:") => {
                        let b64 = uri
                            .split_once(";base64,")
                            .map(|(_, d)| d)
                            .ok_or_else(|| self.err("a data URI buffer must be base64".into()))?;
                        base64::engine::general_purpose::STANDARD
                            .decode(b64)
                            .map_err(|e| self.err(format!("bad base64 buffer: {e}")))?
                    }
                    gltf::buffer::Source::Uri(uri) => self.external(&b, uri, ext)?,
                };
                if data.len() < b.length() {
                    return Err(self.err(format!(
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

    /// Checks that `a` is an accessor the gltf crate's reader can read
    /// safely as `what`: the right type, not sparse, its elements inside its
    /// buffer view and the view inside its buffer. Returns its count.
    fn accessor(&self, a: &gltf::Accessor, what: &str, buffers: &[Vec<u8>]) -> Result<usize, MeshError> {
        let bad = |m: String| self.err(format!("accessor {} ({what}): {m}", a.index()));
        let (dt, dims) = (a.data_type(), a.dimensions());
        let ok = match what {
            "POSITION" | "NORMAL" => dt == DataType::F32 && dims == Dimensions::Vec3,
            _ => matches!(dt, DataType::U8 | DataType::U16 | DataType::U32) && dims == Dimensions::Scalar,
        };
        if !ok {
            let want = if what != "indices" {
                "VEC3 of 32-bit floats"
            } else {
                "SCALAR of unsigned 8, 16 or 32-bit integers"
            };
            return Err(bad(format!("must be {want}, not {dims:?} of {dt:?}")));
        }
        if a.sparse().is_some() {
            return Err(bad("sparse accessors are not supported".into()));
        }
        let Some(view) = a.view() else {
            return Err(bad("has no buffer view".into()));
        };
        let count = a.count();
        if count == 0 {
            return Err(bad("has no elements".into()));
        }
        let size = a.size();
        let stride = view.stride().unwrap_or(size);
        if stride < size {
            return Err(bad(format!("the stride {stride} is less than the element size {size}")));
        }
        let buffer = buffers.get(view.buffer().index()).map_or(0, |b| b.len());
        let view_end = view.offset().checked_add(view.length());
        if view_end.is_none_or(|end| end > buffer) {
            return Err(bad(format!(
                "buffer view {} (offset {}, length {}) runs past the end of its buffer ({buffer} bytes)",
                view.index(),
                view.offset(),
                view.length()
            )));
        }
        let end = (count - 1)
            .checked_mul(stride)
            .and_then(|x| x.checked_add(size))
            .and_then(|x| x.checked_add(a.offset()));
        if end.is_none_or(|end| end > view.length()) {
            return Err(bad(format!(
                "{count} elements (offset {}, stride {stride}) run past the end of buffer view {} ({} bytes)",
                a.offset(),
                view.index(),
                view.length()
            )));
        }
        Ok(count)
    }

    fn primitives(&self, mesh: gltf::Mesh, m: Mat4, buffers: &[Vec<u8>], out: &mut Out) -> Result<(), MeshError> {
        for prim in mesh.primitives() {
            let mode = prim.mode();
            if !matches!(mode, Mode::Triangles | Mode::TriangleStrip | Mode::TriangleFan) {
                continue;
            }
            let Some(positions) = prim.get(&gltf::Semantic::Positions) else {
                continue;
            };
            let n = self.accessor(&positions, "POSITION", buffers)?;
            let indices = prim.indices();
            let n_idx = match &indices {
                Some(a) => self.accessor(a, "indices", buffers)?,
                None => n,
            };
            let new_tris = match mode {
                Mode::Triangles => n_idx / 3,
                _ => n_idx.saturating_sub(2),
            };
            if out.0.len() + n > self.limits.vertices || out.1.len() + new_tris > self.limits.triangles {
                return Err(self.err(format!(
                    "mesh {} primitive {}: more than {} vertices or {} triangles, the limits for a mesh",
                    mesh.index(),
                    prim.index(),
                    self.limits.vertices,
                    self.limits.triangles
                )));
            }
            let reader = prim.reader(|b| buffers.get(b.index()).map(|d| d.as_slice()));
            let Some(pos) = reader.read_positions() else {
                return Err(self.err(format!(
                    "mesh {} primitive {}: cannot read the positions",
                    mesh.index(),
                    prim.index()
                )));
            };
            let base = out.0.len() as u32;
            out.0.extend(pos.map(|p| m.transform_point3(Vec3::from_array(p))));
            let n = out.0.len() as u32 - base;
            // Normals transform by the inverse transpose (zero where it is singular).
            let normal_matrix = glam::Mat3::from_mat4(m).inverse().transpose();
            match prim.get(&gltf::Semantic::Normals) {
                Some(a) if self.accessor(&a, "NORMAL", buffers)? == n as usize => {
                    let normals = reader.read_normals().into_iter().flatten();
                    out.2
                        .extend(normals.map(|v| (normal_matrix * Vec3::from_array(v)).normalize_or_zero()));
                }
                Some(a) => {
                    return Err(self.err(format!(
                        "mesh {} primitive {}: NORMAL (accessor {}) has {} elements but POSITION has {n}",
                        mesh.index(),
                        prim.index(),
                        a.index(),
                        a.count()
                    )))
                }
                None => {}
            }
            out.2.resize(out.0.len(), Vec3::ZERO);
            let idx: Vec<u32> = match (indices, reader.read_indices()) {
                (None, _) => (0..n).collect(),
                (Some(_), Some(i)) => i.into_u32().collect(),
                (Some(_), None) => {
                    return Err(self.err(format!(
                        "mesh {} primitive {}: cannot read the indices",
                        mesh.index(),
                        prim.index()
                    )))
                }
            };
            if let Some(bad) = idx.iter().find(|&&i| i >= n) {
                return Err(self.err(format!(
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
        &self,
        node: gltf::Node,
        parent: Mat4,
        buffers: &[Vec<u8>],
        out: &mut Out,
        seen: &mut [bool],
        depth: usize,
    ) -> Result<(), MeshError> {
        if depth > 64 {
            return Err(self.err("the node hierarchy is deeper than 64 levels".into()));
        }
        // The gltf crate has checked that every index is in range.
        let Some(visited) = seen.get_mut(node.index()) else {
            return Err(self.err(format!("node {} does not exist", node.index())));
        };
        if std::mem::replace(visited, true) {
            return Err(self.err(format!(
                "node {} is reached twice (the node hierarchy must be a tree, and each scene node a root)",
                node.index()
            )));
        }
        let m = parent * Mat4::from_cols_array_2d(&node.transform().matrix());
        if let Some(mesh) = node.mesh() {
            self.primitives(mesh, m, buffers, out)?;
        }
        for c in node.children() {
            self.visit(c, m, buffers, out, seen, depth + 1)?;
        }
        Ok(())
    }
}

/// Parses and validates the document, checking first what the gltf crate
/// would panic on: a GLB header declaring fewer than its own 12 bytes
/// (an unchecked subtraction), a `POSITION` attribute naming an accessor
/// that does not exist (an unchecked index in its validation).
fn document(bytes: &[u8], r: &Reader) -> Result<gltf::Gltf, MeshError> {
    let invalid = |e: String| r.err(format!("not a valid glTF file: {}", super::clip(&e, 120)));
    if bytes.starts_with(b"glTF") {
        let declared = bytes.get(8..12).map(|b| u32::from_le_bytes([b[0], b[1], b[2], b[3]]));
        match declared {
            Some(n) if n >= 12 => {}
            Some(n) => {
                return Err(invalid(format!(
                    "the GLB header declares {n} bytes, less than the header itself"
                )))
            }
            None => return Err(invalid("the GLB header is cut short".into())),
        }
    }
    let gltf::Gltf { document, blob } =
        gltf::Gltf::from_slice_without_validation(bytes).map_err(|e| invalid(e.to_string()))?;
    let json = document.into_json();
    let accessors = json.accessors.len();
    for (i, mesh) in json.meshes.iter().enumerate() {
        for (j, prim) in mesh.primitives.iter().enumerate() {
            let position = gltf::json::validation::Checked::Valid(gltf::Semantic::Positions);
            if let Some(a) = prim.attributes.get(&position) {
                if a.value() >= accessors {
                    return Err(invalid(format!(
                        "mesh {i} primitive {j}: POSITION refers to accessor {}, but there are {accessors}",
                        a.value()
                    )));
                }
            }
        }
    }
    let document = gltf::Document::from_json(json).map_err(|e| invalid(e.to_string()))?;
    Ok(gltf::Gltf { document, blob })
}

/// Reads positions, triangles and corner normals from the bytes of a
/// `.gltf` or `.glb` file; errors are about `file`, and external buffers come from `ext`.
/// The corner normals are the vertices' `NORMAL`s (zero where a primitive
/// has none; empty when none has).
pub(super) fn parse(bytes: &[u8], file: &Path, ext: &External, limits: &MeshLimits) -> Result<Soup, MeshError> {
    let r = Reader { file, limits };
    let gltf = document(bytes, &r)?;
    let buffers = r.buffers(&gltf, ext)?;
    let mut out = (Vec::new(), Vec::new(), Vec::new());
    match gltf.default_scene().or_else(|| gltf.scenes().next()) {
        Some(scene) => {
            let mut seen = vec![false; gltf.nodes().len()];
            for n in scene.nodes() {
                r.visit(n, Mat4::IDENTITY, &buffers, &mut out, &mut seen, 0)?;
            }
        }
        None => {
            for mesh in gltf.meshes() {
                r.primitives(mesh, Mat4::IDENTITY, &buffers, &mut out)?;
            }
        }
    }
    let (positions, tris, vertex_normals) = out;
    let normals = if vertex_normals.iter().any(|n| *n != Vec3::ZERO) {
        tris.iter().map(|t| t.map(|i| vertex_normals[i as usize])).collect()
    } else {
        Vec::new()
    };
    Ok((positions, tris, normals))
}
