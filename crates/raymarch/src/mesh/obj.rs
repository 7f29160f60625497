//! Wavefront OBJ with tobj (faces triangulated, every object merged).
//! Face indices are checked first so that an error names its line.

use super::MeshError;
use glam::Vec3;
use std::path::Path;

/// Checks every face's position indices (1-based, or negative relative);
/// the first bad one is an error with its line.
fn check_indices(text: &str) -> Result<(), String> {
    let total = text
        .lines()
        .filter(|l| l.trim_start().starts_with("v ") || l.trim_start().starts_with("v\t"))
        .count() as i64;
    let mut seen = 0i64;
    for (n, line) in text.lines().enumerate() {
        let mut words = line.split_whitespace();
        match words.next() {
            Some("v") => seen += 1,
            Some("f") => {
                for w in words {
                    let v = w.split('/').next().unwrap_or("");
                    let i: i64 = v
                        .parse()
                        .map_err(|_| format!("line {}: face index `{w}` is not an integer", n + 1))?;
                    let ok = if i > 0 { i <= total } else { i < 0 && -i <= seen };
                    if !ok {
                        return Err(format!(
                            "line {}: face index {i} is out of range (the file has {total} vertices{})",
                            n + 1,
                            if i < 0 {
                                format!(", {seen} before this line")
                            } else {
                                String::new()
                            }
                        ));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Reads positions and triangles from an OBJ file.
pub(super) fn read(path: &Path) -> Result<(Vec<Vec3>, Vec<[u32; 3]>), MeshError> {
    let text = std::fs::read_to_string(path).map_err(|error| MeshError::Io {
        file: path.to_path_buf(),
        error,
    })?;
    let format = |message: String| MeshError::Format {
        file: path.to_path_buf(),
        message,
    };
    check_indices(&text).map_err(format)?;
    let opts = tobj::LoadOptions {
        triangulate: true,
        single_index: false,
        ignore_points: true,
        ignore_lines: true,
    };
    let (models, _) = tobj::load_obj_buf(&mut text.as_bytes(), &opts, |_| Err(tobj::LoadError::OpenFileFailed))
        .map_err(|e| format(format!("not a valid OBJ file: {e}")))?;
    let mut positions = Vec::new();
    let mut tris = Vec::new();
    for m in &models {
        let base = positions.len() as u32;
        positions.extend(m.mesh.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        tris.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|c| [base + c[0], base + c[1], base + c[2]]),
        );
    }
    Ok((positions, tris))
}
