//! Saving a mesh: the format from the file's extension, every file written
//! atomically ([`crate::render::film::write_atomic`]).
//!
//! | extension | format | written by |
//! |---|---|---|
//! | `.glb` | binary glTF 2.0: positions, normals, `COLOR_0`, `u32` indices | gltf-json (the document) and gltf's `Glb` (the container) |
//! | `.gltf` | glTF 2.0, the buffer embedded as a base64 data URI | gltf-json |
//! | `.obj` | Wavefront OBJ, `v x y z r g b`, `vn`, `f a//a b//b c//c` | by hand: the kept crate, tobj, only reads |
//! | `.stl` | binary STL (no colours; per-face normals) | stl_io |
//! | `.ply` | binary little-endian PLY with normals and 8-bit colours | by hand, streaming: ply-rs-bw's writer needs every row as a property map (it reads them back in the tests) |

mod gltf;
mod obj;
mod ply;
mod stl;

use super::IndexedMesh;
use crate::render::film::{write_atomic, WriteError};
use std::io::BufWriter;
use std::path::Path;

/// A mesh file format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MeshFormat {
    /// Binary glTF.
    Glb,
    /// glTF with an embedded buffer.
    Gltf,
    /// Wavefront OBJ.
    Obj,
    /// Binary STL.
    Stl,
    /// Binary PLY.
    Ply,
}

impl MeshFormat {
    /// The extensions, in the order of the variants.
    pub const EXTENSIONS: [&'static str; 5] = ["glb", "gltf", "obj", "stl", "ply"];

    /// The format a path's extension names (any case).
    pub fn from_path(path: &Path) -> Option<MeshFormat> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        let i = MeshFormat::EXTENSIONS.iter().position(|&e| e == ext)?;
        Some(
            [
                MeshFormat::Glb,
                MeshFormat::Gltf,
                MeshFormat::Obj,
                MeshFormat::Stl,
                MeshFormat::Ply,
            ][i],
        )
    }
}

/// A mesh could not be saved.
#[derive(Debug, thiserror::Error)]
pub enum SaveError {
    /// The extension names no format.
    #[error("{0}: unknown mesh format (use .glb, .gltf, .obj, .stl or .ply)")]
    Format(String),
    /// Writing failed.
    #[error(transparent)]
    Write(#[from] WriteError),
}

/// Writes `mesh` to `path` in the format its extension names, atomically.
pub fn save(mesh: &IndexedMesh, path: &Path) -> std::result::Result<MeshFormat, SaveError> {
    let format = MeshFormat::from_path(path).ok_or_else(|| SaveError::Format(path.display().to_string()))?;
    write_atomic(path, |tmp| {
        let mut w = BufWriter::new(std::fs::File::create(tmp)?);
        match format {
            MeshFormat::Glb => gltf::write_glb(mesh, &mut w)?,
            MeshFormat::Gltf => gltf::write_gltf(mesh, &mut w)?,
            MeshFormat::Obj => obj::write(mesh, &mut w)?,
            MeshFormat::Stl => stl::write(mesh, &mut w)?,
            MeshFormat::Ply => ply::write(mesh, &mut w)?,
        }
        std::io::Write::flush(&mut w)?;
        Ok(())
    })?;
    Ok(format)
}

/// What a writer may fail with.
type Result<T> = std::result::Result<T, Box<dyn std::error::Error + Send + Sync>>;
