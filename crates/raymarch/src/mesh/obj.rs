//! Wavefront OBJ with tobj (faces triangulated, every object merged).
//! The text is checked first, line by line, so that an error names its
//! line: vertex coordinates (finite, within [`super::MAX_COORDINATE`]),
//! face indices (in range), and the vertex and triangle counts (within the
//! limits, before tobj allocates anything for them).

use super::{clip, MeshError, MeshLimits, Soup, MAX_COORDINATE};
use glam::Vec3;
use std::path::Path;

/// The first word of an OBJ line (tobj splits the same way).
fn keyword(line: &str) -> Option<&str> {
    line.split_whitespace().next()
}

/// Checks the coordinates of a `v` line as tobj will read them: three
/// numbers, optionally a fourth `w` that divides them (or three colours).
/// Lines tobj cannot parse are left for tobj to refuse.
fn check_vertex(words: &[&str]) -> Result<(), String> {
    let nums: Vec<f32> = words.iter().take(4).map_while(|w| w.parse().ok()).collect();
    if nums.len() < 3 {
        return Ok(());
    }
    let w = if words.len() == 4 && nums.len() == 4 && nums[3] != 0.0 {
        nums[3]
    } else {
        1.0
    };
    for (word, x) in words.iter().zip(&nums[..3]) {
        let (word, x) = (clip(word, 20), x / w);
        if !x.is_finite() {
            return Err(format!("vertex coordinate `{word}` is not a finite number"));
        }
        if x.abs() > MAX_COORDINATE {
            let by_w = if w != 1.0 {
                format!(" divided by w = {w:e}")
            } else {
                String::new()
            };
            return Err(format!(
                "vertex coordinate `{word}`{by_w} is out of range (coordinates must be within ±{MAX_COORDINATE:e})"
            ));
        }
    }
    Ok(())
}

/// Checks the text: every vertex's coordinates, every face's (and line's)
/// indices (1-based, or negative relative), the counts against the limits.
/// The first problem is an error with its line.
fn check(text: &str, limits: &MeshLimits) -> Result<(), String> {
    let count = |k: &str| text.lines().filter(|l| keyword(l) == Some(k)).count() as u64;
    let totals = [count("v"), count("vt"), count("vn")];
    let mut seen = [0u64; 3];
    let mut triangles = 0u64;
    for (n, line) in text.lines().enumerate() {
        let at = |m: String| format!("line {}: {m}", n + 1);
        let words: Vec<&str> = line.split_whitespace().collect();
        match words.first().copied() {
            Some("v") => {
                seen[0] += 1;
                if seen[0] > limits.vertices as u64 {
                    return Err(at(format!(
                        "more than {} vertices, the limit for a mesh",
                        limits.vertices
                    )));
                }
                check_vertex(&words[1..]).map_err(at)?;
            }
            Some("vt") => seen[1] += 1,
            Some("vn") => seen[2] += 1,
            Some(kind @ ("f" | "l")) => {
                for w in &words[1..] {
                    for (k, part) in w.split('/').enumerate().take(3) {
                        if part.is_empty() && k > 0 {
                            continue; // `1//3`: no texture coordinate
                        }
                        let what = ["", "texture coordinate ", "normal "][k];
                        let what = format!("{} {what}index", if kind == "f" { "face" } else { "line" });
                        let i: i64 = part
                            .parse()
                            .map_err(|_| at(format!("{what} `{}` is not an integer", clip(w, 20))))?;
                        let ok = if i > 0 {
                            i as u64 <= totals[k]
                        } else {
                            i < 0 && i.unsigned_abs() <= seen[k]
                        };
                        if !ok {
                            let before = if i < 0 {
                                format!(", {} before this line", seen[k])
                            } else {
                                String::new()
                            };
                            let things = ["vertices", "texture coordinates", "normals"][k];
                            return Err(at(format!(
                                "{what} {i} is out of range (the file has {} {things}{before})",
                                totals[k]
                            )));
                        }
                    }
                }
                if kind == "f" {
                    triangles += (words.len() as u64).saturating_sub(3);
                    if triangles > limits.triangles as u64 {
                        return Err(at(format!(
                            "more than {} triangles, the limit for a mesh",
                            limits.triangles
                        )));
                    }
                }
            }
            _ => {}
        }
    }
    Ok(())
}

/// Reads positions, triangles and the triangles' corner normals (`vn`, as
/// tobj gives them; zero where a face has none, empty when the file has
/// none) from OBJ text; errors are about `file`.
pub(super) fn parse(bytes: &[u8], file: &Path, limits: &MeshLimits) -> Result<Soup, MeshError> {
    let format = |message: String| MeshError::Format {
        file: file.to_path_buf(),
        message,
    };
    let text = std::str::from_utf8(bytes).map_err(|e| {
        let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
        format(format!("line {line}: not valid UTF-8"))
    })?;
    check(text, limits).map_err(format)?;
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
    let mut normals = Vec::new();
    let any_normals = models.iter().any(|m| !m.mesh.normal_indices.is_empty());
    for m in &models {
        let base = positions.len() as u32;
        positions.extend(m.mesh.positions.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])));
        tris.extend(
            m.mesh
                .indices
                .chunks_exact(3)
                .map(|c| [base + c[0], base + c[1], base + c[2]]),
        );
        if !any_normals {
            continue;
        }
        let vn = |i: &u32| {
            let k = 3 * *i as usize;
            m.mesh
                .normals
                .get(k..k + 3)
                .map_or(Vec3::ZERO, |c| Vec3::new(c[0], c[1], c[2]))
        };
        let idx = &m.mesh.normal_indices;
        if idx.len() == m.mesh.indices.len() {
            normals.extend(idx.chunks_exact(3).map(|c| [vn(&c[0]), vn(&c[1]), vn(&c[2])]));
        } else {
            normals.extend(std::iter::repeat_n([Vec3::ZERO; 3], m.mesh.indices.len() / 3));
        }
    }
    Ok((positions, tris, normals))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn err(text: &str) -> String {
        let limits = MeshLimits {
            triangles: 4,
            vertices: 6,
            ..MeshLimits::default()
        };
        parse(text.as_bytes(), Path::new("t.obj"), &limits)
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn errors_name_their_line() {
        let v = "v 0 0 0\nv 1 0 0\nv 0 1 0\n";
        assert_eq!(
            err(&format!("{v}f 1 2 4\n")),
            "t.obj: line 4: face index 4 is out of range (the file has 3 vertices)"
        );
        assert_eq!(
            err(&format!("{v}f 1 2 -9223372036854775808\n")),
            "t.obj: line 4: face index -9223372036854775808 is out of range (the file has 3 vertices, 3 before this line)"
        );
        assert_eq!(
            err(&format!("{v}vt 0 0\nf 1/1 2/1 3/9\n")),
            "t.obj: line 5: face texture coordinate index 9 is out of range (the file has 1 texture coordinates)"
        );
        assert_eq!(
            err(&format!("{v}l 1 99999999999999999999\n")),
            "t.obj: line 4: line index `99999999999999999999` is not an integer"
        );
        assert_eq!(
            err("v 0 0 0\nv nan 0 0\n"),
            "t.obj: line 2: vertex coordinate `nan` is not a finite number"
        );
        assert_eq!(
            err("v 0 0 0\nv 0 1e39 0\n"),
            "t.obj: line 2: vertex coordinate `1e39` is not a finite number"
        );
        assert_eq!(
            err("v 1 1 1 1e-30\n"),
            "t.obj: line 1: vertex coordinate `1` divided by w = 1e-30 is out of range (coordinates must be within ±1e6)"
        );
        let e = parse(b"v 0 0 0\n\xff", Path::new("t.obj"), &MeshLimits::default()).unwrap_err();
        assert_eq!(e.to_string(), "t.obj: line 2: not valid UTF-8");
    }

    #[test]
    fn counts_are_checked_against_the_limits_before_loading() {
        let v = "v 0 0 0\n".repeat(7);
        assert_eq!(
            err("v 0 -2e6 0\n"),
            "t.obj: line 1: vertex coordinate `-2e6` is out of range (coordinates must be within ±1e6)"
        );
        assert_eq!(err(&v), "t.obj: line 7: more than 6 vertices, the limit for a mesh");
        // A hexagon is 4 triangles; a second face goes over.
        let v = "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 2 0\nv 2 2 0\n";
        assert!(parse(
            format!("{v}f 1 2 3 4 5 6\n").as_bytes(),
            Path::new("t.obj"),
            &MeshLimits {
                triangles: 4,
                ..MeshLimits::default()
            }
        )
        .is_ok());
        assert_eq!(
            err(&format!("{v}f 1 2 3 4 5 6\nf 1 2 3\n")),
            "t.obj: line 8: more than 4 triangles, the limit for a mesh"
        );
    }
}
