//! The range every number in a scene file must lie in, checked on the text
//! in one pass (so the error has the JSON path, line and column):
//!
//! - every number is at most [`MAX_MAGNITUDE`] (1e6) in magnitude:
//!   coordinates, sizes, angles, rates, counts, intensities alike;
//! - a size (a radius, a half size, a scale factor, a rounding, a blend
//!   radius, a cell spacing...: the keys in [`SIZE_KEYS`]) that is positive
//!   is at least [`MIN_SIZE`] (1e-6). Whether 0 is allowed, and that a size
//!   is not negative, is the field's own rule. Coordinates may be tiny:
//!   1e-30 is just a number close to 0.
//!
//! A sphere tracer in 32-bit floats needs both: beyond 1e6 the spacing of
//! `f32` values (1/16 at 1e6) is coarser than the hit threshold, so rays
//! stall or pass through; below 1e-6 a shape is smaller than any threshold
//! and a scale's inverse overflows towards infinity.

use super::error::Problem;
use super::locate::Seg;

/// Largest magnitude of any number in a scene file.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Smallest non-zero size in a scene file.
pub const MIN_SIZE: f64 = 1e-6;

/// Keys whose numbers are sizes (lengths or factors that must not be tiny).
pub const SIZE_KEYS: &[&str] = &[
    "radius",
    "half_size",
    "thickness",
    "major",
    "minor",
    "half_length",
    "half_height",
    "bottom_radius",
    "top_radius",
    "height",
    "base",
    "size",
    "half_side",
    "radii",
    "scale",
    "round",
    "onion",
    "k",
    "spacing",
    "period",
];

/// One open container: the byte range of the current member's key (objects)
/// or the current index (arrays), and for objects whether the next string
/// is a key.
enum Open {
    Object {
        key: Option<(usize, usize)>,
        expect_key: bool,
    },
    Array {
        index: usize,
    },
}

/// Checks every number of `text`, which must be valid JSON.
pub(crate) fn check(text: &str) -> Result<(), Problem> {
    let b = text.as_bytes();
    let mut stack: Vec<Open> = Vec::new();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'{' => stack.push(Open::Object {
                key: None,
                expect_key: true,
            }),
            b'[' => stack.push(Open::Array { index: 0 }),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some(Open::Array { index }) => *index += 1,
                Some(Open::Object { expect_key, .. }) => *expect_key = true,
                None => {}
            },
            b'"' => {
                let start = i;
                i += 1;
                while i < b.len() && b[i] != b'"' {
                    i += if b[i] == b'\\' { 2 } else { 1 };
                }
                i += 1;
                if let Some(Open::Object {
                    key,
                    expect_key: expect_key @ true,
                }) = stack.last_mut()
                {
                    *key = Some((start, i.min(b.len())));
                    *expect_key = false;
                }
                continue;
            }
            b'-' | b'0'..=b'9' => {
                let start = i;
                while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                    i += 1;
                }
                let token = &text[start..i];
                if let Some(message) = problem(token, innermost_key(text, &stack)) {
                    return Err(Problem::new(path(text, &stack), message));
                }
                continue;
            }
            _ => {}
        }
        i += 1;
    }
    Ok(())
}

/// What is wrong with number `token` under `key`, if anything.
fn problem(token: &str, key: Option<String>) -> Option<String> {
    // Compared as the `f32` the reader makes of it, so that a program that
    // writes 1e-6f32 as 9.999999974752427e-7 is not refused.
    let v: f32 = token.parse().ok()?;
    if !(v.abs() <= MAX_MAGNITUDE as f32) {
        return Some(format!(
            "{token} is out of range: numbers in a scene must be within ±1e6"
        ));
    }
    let size = key.is_some_and(|k| SIZE_KEYS.contains(&k.as_str()));
    // A negative size gets its field's own error ("must be > 0").
    if size && v > 0.0 && v < MIN_SIZE as f32 {
        return Some(format!("{token} is too small: a size must be 0 or at least 1e-6"));
    }
    None
}

fn key_at(text: &str, (start, end): (usize, usize)) -> String {
    let raw = &text[start..end];
    serde_json::from_str(raw).unwrap_or_else(|_| raw.trim_matches('"').to_string())
}

/// The key of the innermost object member holding the current value.
fn innermost_key(text: &str, stack: &[Open]) -> Option<String> {
    stack.iter().rev().find_map(|o| match o {
        Open::Object { key: Some(k), .. } => Some(key_at(text, *k)),
        _ => None,
    })
}

fn path(text: &str, stack: &[Open]) -> Vec<Seg> {
    stack
        .iter()
        .filter_map(|o| match o {
            Open::Object { key: Some(k), .. } => Some(Seg::Key(key_at(text, *k))),
            Open::Object { key: None, .. } => None,
            Open::Array { index } => Some(Seg::Index(*index)),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::locate::display;

    fn err(t: &str) -> Option<(String, String)> {
        check(t).err().map(|p| (display(&p.path), p.message))
    }

    #[test]
    fn bounds_every_number_and_every_size() {
        assert_eq!(err(r#"{"a": [1, 2e6]}"#).unwrap().0, "a[1]");
        assert_eq!(err(r#"{"a": {"b": -1e30}}"#).unwrap().0, "a.b");
        assert_eq!(err(r#"{"s": {"radius": 1e-7}}"#).unwrap().0, "s.radius");
        assert_eq!(err(r#"{"half_size": [1, 1e-30, 1]}"#).unwrap().0, "half_size[1]");
        // Tiny coordinates, zero sizes and numbers inside strings are fine.
        assert_eq!(
            err(r#"{"translate": [1e-30, 0, -1e-7], "round": 0, "n": "1e99"}"#),
            None
        );
        assert_eq!(
            err(r#"{"x": 1e6, "y": -1e6, "radius": 1e-6, "k": 9.999999974752427e-7}"#),
            None
        );
        assert_eq!(err(r#"{"x": 1000000.1}"#).unwrap().0, "x");
        // Escaped keys are decoded.
        assert_eq!(err(r#"{"rad\u0069us": 1e-9}"#).unwrap().0, "radius");
    }
}
