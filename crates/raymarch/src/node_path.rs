//! Paths into the scene tree, as errors report them: a list of steps
//! (object keys and array indices), written in scene-file notation in one
//! place ([`display`]): `root.union[3].sphere.radius`. The loader, the
//! compiler and the text locator all use them; nothing parses one back.

use std::fmt::Write;

/// One step of a path into the JSON document.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Seg {
    /// An object member.
    Key(String),
    /// An array element.
    Index(usize),
}

impl Seg {
    /// The step into member `k`.
    pub fn key(k: &str) -> Seg {
        Seg::Key(k.to_string())
    }
}

fn is_ident(k: &str) -> bool {
    !k.is_empty()
        && k.bytes()
            .all(|b| b.is_ascii_alphanumeric() || b == b'_' || b == b'$' || b == b'-')
}

/// Paths of more steps than this are shortened by [`display`].
pub const SHOWN_STEPS: usize = 64;

/// Steps [`display`] keeps at each end of a shortened path.
const END_STEPS: usize = 16;

/// Writes a path in scene-file notation: `root.union[3].sphere.radius`.
/// Keys that are not plain identifiers are quoted: `materials["my red"]`.
/// A path of more than [`SHOWN_STEPS`] steps (a node deep in a deep tree)
/// is shortened to its first and last 16 steps and the count of those
/// between: `root.union[0]...(29968 steps)...sphere.radius`, so that an
/// error message stays readable however deep the file nests.
pub fn display(path: &[Seg]) -> String {
    if path.len() > SHOWN_STEPS {
        let mut s = steps(&path[..END_STEPS]);
        let _ = write!(s, "...({} steps)...", path.len() - 2 * END_STEPS);
        s.push_str(&steps(&path[path.len() - END_STEPS..]));
        return s;
    }
    steps(path)
}

fn steps(path: &[Seg]) -> String {
    let mut s = String::new();
    for seg in path {
        match seg {
            Seg::Key(k) if is_ident(k) => {
                if !s.is_empty() {
                    s.push('.');
                }
                s.push_str(k);
            }
            Seg::Key(k) => {
                let quoted = serde_json::to_string(k).unwrap_or_else(|_| format!("{k:?}"));
                let _ = write!(s, "[{quoted}]");
            }
            Seg::Index(i) => {
                let _ = write!(s, "[{i}]");
            }
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn long_paths_are_shortened_in_the_middle() {
        let mut path = vec![Seg::key("root")];
        for _ in 0..50 {
            path.extend([Seg::key("union"), Seg::Index(0)]);
        }
        path.extend([Seg::key("sphere"), Seg::key("radius")]);
        let shown = display(&path);
        let head = "root.union[0].union[0].union[0].union[0].union[0].union[0].union[0].union";
        let tail = "union[0].union[0].union[0].union[0].union[0].union[0].union[0].sphere.radius";
        assert_eq!(shown, format!("{head}...(71 steps)...{tail}"));
        path.truncate(SHOWN_STEPS);
        assert!(!display(&path).contains("steps"));
    }
}
