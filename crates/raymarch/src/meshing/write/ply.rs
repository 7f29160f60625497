//! Binary little-endian PLY, by hand and streaming: vertices with position,
//! normal and 8-bit sRGB colour, faces as lists of three `uint` indices.

use super::{IndexedMesh, Result};
use crate::render::shade::srgb_encode;
use std::io::Write;

/// Writes `mesh` as binary PLY.
pub fn write(mesh: &IndexedMesh, w: &mut impl Write) -> Result<()> {
    write!(
        w,
        "ply\nformat binary_little_endian 1.0\ncomment raymarch mesh\nelement vertex {}\n\
         property float x\nproperty float y\nproperty float z\n\
         property float nx\nproperty float ny\nproperty float nz\n\
         property uchar red\nproperty uchar green\nproperty uchar blue\n\
         element face {}\nproperty list uchar uint vertex_indices\nend_header\n",
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    for ((p, n), c) in mesh.positions.iter().zip(&mesh.normals).zip(&mesh.colors) {
        for x in p.to_array().into_iter().chain(n.to_array()) {
            w.write_all(&x.to_le_bytes())?;
        }
        w.write_all(
            &c.to_array()
                .map(|x| (srgb_encode(x.clamp(0.0, 1.0)) * 255.0 + 0.5) as u8),
        )?;
    }
    for t in &mesh.triangles {
        w.write_all(&[3])?;
        for i in t {
            w.write_all(&i.to_le_bytes())?;
        }
    }
    Ok(())
}
