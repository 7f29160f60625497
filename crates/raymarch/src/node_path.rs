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

/// Writes a path in scene-file notation: `root.union[3].sphere.radius`.
/// Keys that are not plain identifiers are quoted: `materials["my red"]`.
pub fn display(path: &[Seg]) -> String {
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
