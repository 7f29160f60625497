//! Wavefront OBJ, by hand (tobj reads, it does not write): positions with
//! their colour (`v x y z r g b`, which tobj and most tools read), normals,
//! and faces indexing both (1-based).

use super::{IndexedMesh, Result};
use std::io::Write;

/// Writes `mesh` as OBJ text.
pub fn write(mesh: &IndexedMesh, w: &mut impl Write) -> Result<()> {
    writeln!(
        w,
        "# raymarch mesh: {} vertices, {} triangles",
        mesh.positions.len(),
        mesh.triangles.len()
    )?;
    for (p, c) in mesh.positions.iter().zip(&mesh.colors) {
        writeln!(w, "v {} {} {} {} {} {}", p.x, p.y, p.z, c.x, c.y, c.z)?;
    }
    for n in &mesh.normals {
        writeln!(w, "vn {} {} {}", n.x, n.y, n.z)?;
    }
    for t in &mesh.triangles {
        let [a, b, c] = t.map(|i| i + 1);
        writeln!(w, "f {a}//{a} {b}//{b} {c}//{c}")?;
    }
    Ok(())
}
