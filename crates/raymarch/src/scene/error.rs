//! Scene errors: every one names the place, as a JSON path in scene-file
//! notation (`root.union[3].sphere.radius`) and a line and column.
//!
//! The message reads `line L, column C: <path>: <what is wrong>`; the parts
//! that do not apply (a syntax error has no meaningful path when it is at the
//! top level) are left out.

pub use super::locate::Location;
use super::locate::{self, Seg};
use std::fmt;
use std::path::PathBuf;

/// What is wrong, and where.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Diagnostic {
    /// JSON path in scene-file notation (`root.union[3].sphere.radius`);
    /// empty when the problem is not inside any value (e.g. an empty file).
    pub path: String,
    /// Line and column in the text (characters, 1-based), when known.
    pub location: Option<Location>,
    /// What was expected and what was found.
    pub message: String,
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if let Some(l) = self.location {
            write!(f, "{l}: ")?;
        }
        if !self.path.is_empty() {
            write!(f, "{}: ", self.path)?;
        }
        f.write_str(&self.message)
    }
}

/// Why a scene could not be loaded. Every variant is bad input (the CLI's
/// exit code 2); only [`SceneError::Io`] is not about the file's content.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SceneError {
    /// The file could not be read.
    #[error("cannot read {}: {error}", file.display())]
    Io {
        /// The file.
        file: PathBuf,
        /// The operating system's error.
        error: std::io::Error,
    },
    /// The file is larger than [`super::MAX_FILE_BYTES`].
    #[error("the scene file is {size} bytes, more than the limit of {limit} bytes")]
    TooLarge {
        /// Size of the file in bytes.
        size: u64,
        /// The limit in bytes.
        limit: u64,
    },
    /// Not JSON: a syntax error, a truncated file, bad UTF-8, nesting deeper
    /// than [`super::MAX_DEPTH`], or a number out of range.
    #[error("{0}")]
    Syntax(Diagnostic),
    /// JSON, but not a scene: an unknown or missing field, a wrong type, a
    /// wrong array length, an unknown enum name.
    #[error("{0}")]
    Schema(Diagnostic),
    /// A well-formed scene with a bad value: a negative radius, an unknown
    /// material, a degenerate camera, two shapes in one node...
    #[error("{0}")]
    Invalid(Diagnostic),
}

impl SceneError {
    /// The diagnostic, for errors about the file's content.
    pub fn diagnostic(&self) -> Option<&Diagnostic> {
        match self {
            SceneError::Syntax(d) | SceneError::Schema(d) | SceneError::Invalid(d) => Some(d),
            _ => None,
        }
    }

    /// The JSON path of the offending value, when there is one.
    pub fn path(&self) -> Option<&str> {
        self.diagnostic().map(|d| d.path.as_str()).filter(|p| !p.is_empty())
    }

    /// Line and column of the offending value.
    pub fn location(&self) -> Option<Location> {
        self.diagnostic().and_then(|d| d.location)
    }

    /// Line and column of the offending value, as a pair.
    pub fn line_col(&self) -> Option<(usize, usize)> {
        self.location().map(|l| (l.line, l.column))
    }
}

/// A problem found after parsing: the path of the offending value.
#[derive(Clone, Debug, PartialEq)]
pub(crate) struct Problem {
    pub path: Vec<Seg>,
    pub message: String,
}

impl Problem {
    pub(crate) fn new(path: Vec<Seg>, message: impl Into<String>) -> Problem {
        Problem {
            path,
            message: message.into(),
        }
    }

    /// The error, located in `text` when there is one: at the value, or at
    /// the deepest part of its path that the text has (a defaulted field
    /// points at the object that leaves it out).
    pub(crate) fn into_error(self, text: Option<&str>) -> SceneError {
        let location = text.map(|t| locate::location(t, locate::locate(t, &self.path).value));
        SceneError::Invalid(Diagnostic {
            path: locate::display(&self.path),
            location,
            message: self.message,
        })
    }
}

/// Maps a serde error to a located [`SceneError`].
pub(crate) fn from_serde_path(text: &str, err: serde_path_to_error::Error<serde_json::Error>) -> SceneError {
    use serde_path_to_error::Segment;
    let mut path = Vec::new();
    for seg in err.path().iter() {
        match seg {
            Segment::Seq { index } => path.push(Seg::Index(*index)),
            Segment::Map { key } => path.push(Seg::Key(key.clone())),
            Segment::Enum { variant } => path.push(Seg::Key(variant.clone())),
            Segment::Unknown => break,
        }
    }
    from_serde(text, path, err.into_inner())
}

/// Maps a serde_json error at `path` to a located [`SceneError`].
pub(crate) fn from_serde(text: &str, mut path: Vec<Seg>, inner: serde_json::Error) -> SceneError {
    let mut message = inner.to_string();
    let suffix = format!(" at line {} column {}", inner.line(), inner.column());
    if inner.line() != 0 && message.ends_with(&suffix) {
        message.truncate(message.len() - suffix.len());
    }
    let serde_at = (inner.line() != 0).then(|| locate::from_serde(text, inner.line(), inner.column()));

    use serde_json::error::Category;
    if !matches!(inner.classify(), Category::Data) {
        if message == "number out of range" {
            message = super::out_of_range(None);
            // Point at the number, not at where serde gave up on it.
            let f = locate::locate(text, &path);
            if f.matched == path.len() && !path.is_empty() {
                return SceneError::Syntax(Diagnostic {
                    path: locate::display(&path),
                    location: Some(locate::location(text, f.value)),
                    message,
                });
            }
        }
        return SceneError::Syntax(Diagnostic {
            path: locate::display(&path),
            location: serde_at,
            message,
        });
    }

    // Point at the key of an unknown field, and at the `type` of an unknown
    // variant of an internally tagged enum.
    let mut at_key = false;
    if let Some(name) = quoted(&message, "unknown field `") {
        if path.last() != Some(&Seg::Key(name.clone())) {
            let mut p = path.clone();
            p.push(Seg::Key(name));
            if locate::locate(text, &p).matched == p.len() {
                path = p;
            }
        }
        at_key = true;
        message = explain_unknown(&message);
    } else if message.starts_with("unknown variant `") {
        let mut p = path.clone();
        p.push(Seg::Key("type".into()));
        if !matches!(path.last(), Some(Seg::Key(k)) if k == "type") && locate::locate(text, &p).matched == p.len() {
            path = p;
        }
        message = explain_unknown(&message);
    }

    // A repeated key, or a node's second shape key: serde stops right after
    // the key, so the key is the string that ends there.
    if message.starts_with("duplicate ") || message.starts_with(super::file::SECOND_KEY) {
        if let Some((at, key)) = serde_at
            .and_then(|l| offset_of(text, l))
            .and_then(|end| key_ending_at(text, end))
        {
            path.push(Seg::Key(key));
            return SceneError::Schema(Diagnostic {
                path: locate::display(&path),
                location: Some(locate::location(text, at)),
                message,
            });
        }
    }

    // Errors inside internally tagged enums (lights) lose the path below
    // the enum, because serde reads the object ahead: find the member.
    if let Some(member) = refine(text, &path, &message) {
        path.push(Seg::Key(member));
    }

    let location = {
        let f = locate::locate(text, &path);
        if f.matched == path.len() {
            let off = match (at_key, f.key) {
                (true, Some(k)) => k,
                _ => f.value,
            };
            Some(locate::location(text, off))
        } else {
            serde_at
        }
    };
    SceneError::Schema(Diagnostic {
        path: locate::display(&path),
        location,
        message,
    })
}

/// Byte offset just after the last byte serde read at `l` (serde counts
/// bytes in its column; [`locate::from_serde`] turned that into characters).
fn offset_of(text: &str, l: Location) -> Option<usize> {
    let line_start: usize = text.split_inclusive('\n').take(l.line - 1).map(str::len).sum();
    let line = text[line_start..].split('\n').next()?;
    let bytes: usize = line.chars().take(l.column).map(char::len_utf8).sum();
    Some(line_start + bytes)
}

/// The JSON string that ends just before byte `end`: its start and value.
fn key_ending_at(text: &str, end: usize) -> Option<(usize, String)> {
    let b = text.as_bytes();
    if end < 2 || b.get(end - 1) != Some(&b'"') {
        return None;
    }
    let mut i = end - 1;
    while i > 0 {
        i -= 1;
        if b[i] == b'"' {
            let backslashes = b[..i].iter().rev().take_while(|&&c| c == b'\\').count();
            if backslashes % 2 == 0 {
                return Some((i, serde_json::from_str(&text[i..end]).ok()?));
            }
        }
    }
    None
}

/// For a type error reported at an object that serde buffered (an
/// internally tagged enum), the one member whose value fits the message.
fn refine(text: &str, path: &[Seg], message: &str) -> Option<String> {
    let f = locate::locate(text, path);
    if f.matched != path.len() || !text[f.value..].starts_with('{') {
        return None;
    }
    let fits = |raw: &str| -> Option<bool> {
        if let Some(rest) = message.strip_prefix("invalid length ") {
            let n: usize = rest.split(',').next()?.parse().ok()?;
            return Some(locate::array_len(raw) == Some(n));
        }
        let unexpected = message.strip_prefix("invalid type: ")?.split(", expected").next()?;
        let number = raw.starts_with(|c: char| c == '-' || c.is_ascii_digit());
        let integer = number && !raw.contains(['.', 'e', 'E']);
        Some(match unexpected {
            "null" => raw == "null",
            "sequence" => raw.starts_with('['),
            "map" => raw.starts_with('{'),
            u if u.starts_with("string ") => {
                let s: Option<String> = serde_json::from_str(raw).ok();
                s.is_some_and(|s| format!("string {s:?}") == u)
            }
            u if u.starts_with("boolean ") => u == format!("boolean `{raw}`"),
            u if u.starts_with("integer ") => integer && u == format!("integer `{raw}`"),
            u if u.starts_with("floating point ") => number && !integer,
            _ => false,
        })
    };
    let fits = |raw: &str| fits(raw).unwrap_or(false);
    let hits: Vec<String> = locate::members(text, f.value)
        .into_iter()
        .filter(|(_, r)| fits(&text[r.clone()]))
        .map(|(k, _)| k)
        .collect();
    match <[String; 1]>::try_from(hits) {
        Ok([k]) => Some(k),
        Err(_) => None,
    }
}

/// The text between `prefix` and the next backtick.
fn quoted(message: &str, prefix: &str) -> Option<String> {
    let rest = message.strip_prefix(prefix)?;
    Some(rest[..rest.find('`')?].to_string())
}

/// serde's "unknown field `x`, expected one of `a`, `b`..." with a
/// suggestion, and without the list when it is too long to read.
fn explain_unknown(message: &str) -> String {
    let mut names = message.split('`').skip(1).step_by(2);
    let Some(unknown) = names.next() else {
        return message.to_string();
    };
    let expected: Vec<&str> = names.collect();
    let best = expected
        .iter()
        .map(|e| (edit_distance(unknown, e), *e))
        .filter(|&(d, e)| d <= 2.max(e.len() / 3))
        .min();
    let hint = best.map(|(_, e)| format!("did you mean `{e}`?"));
    if expected.len() > 12 {
        let what = message.split('`').next().unwrap_or("unknown field ");
        match hint {
            Some(h) => format!("{what}`{unknown}`, {h}"),
            None => format!("{what}`{unknown}`: not a shape, operator or node key (`raymarch schema` lists them)"),
        }
    } else {
        match hint {
            Some(h) => format!("{message}; {h}"),
            None => message.to_string(),
        }
    }
}

fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut prev = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let cur = row[j + 1];
            row[j + 1] = (prev + usize::from(ca != cb)).min(row[j] + 1).min(cur + 1);
            prev = cur;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggestions() {
        assert_eq!(edit_distance("spher", "sphere"), 1);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(
            explain_unknown("unknown field `radis`, expected `radius`"),
            "unknown field `radis`, expected `radius`; did you mean `radius`?"
        );
        assert_eq!(
            explain_unknown("unknown variant `spot`, expected `directional` or `point`"),
            "unknown variant `spot`, expected `directional` or `point`"
        );
    }

    #[test]
    fn display_leaves_out_what_is_missing() {
        let d = Diagnostic {
            path: String::new(),
            location: Some(Location { line: 2, column: 7 }),
            message: "expected value".into(),
        };
        assert_eq!(d.to_string(), "line 2, column 7: expected value");
        let d = Diagnostic {
            path: "root.sphere.radius".into(),
            location: None,
            message: "must be > 0, got -1".into(),
        };
        assert_eq!(d.to_string(), "root.sphere.radius: must be > 0, got -1");
    }
}
