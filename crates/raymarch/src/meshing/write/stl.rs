//! Binary STL with stl_io: positions only, and each face's geometric normal.

use super::{IndexedMesh, Result};
use std::io::Write;

/// Writes `mesh` as binary STL.
pub fn write(mesh: &IndexedMesh, w: &mut impl Write) -> Result<()> {
    let v = |p: glam::Vec3| stl_io::Vertex::new(p.to_array());
    let faces = (0..mesh.triangles.len()).map(|t| {
        let [a, b, c] = mesh.corners(t);
        let n = (b - a).cross(c - a).normalize_or_zero();
        stl_io::Triangle {
            normal: stl_io::Normal::new(n.to_array()),
            vertices: [v(a), v(b), v(c)],
        }
    });
    stl_io::write_stl(w, faces)?;
    Ok(())
}
