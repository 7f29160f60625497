//! Finding places in the JSON text: the byte offset of the value (or key) at
//! a path, the path of the value at a byte offset, and line/column numbers.
//!
//! serde reports *what* is wrong and, through `serde_path_to_error`, *where*
//! in the tree; it cannot say where in the text a value it has already read
//! came from. This is a small walker over the (already parsed, or partly
//! valid) text that answers that. It never recurses, so it cannot overflow
//! the stack however deep the file nests.

pub use crate::node_path::{display, Seg};
use std::collections::BTreeSet;

/// A place in the text: 1-based line and 1-based column, counted in
/// characters (not bytes), as editors show them.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Location {
    /// Line number, from 1.
    pub line: usize,
    /// Column number in characters, from 1.
    pub column: usize,
}

impl std::fmt::Display for Location {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "line {}, column {}", self.line, self.column)
    }
}

/// The line and column of byte offset `off` in `text`.
pub fn location(text: &str, off: usize) -> Location {
    let b = &text.as_bytes()[..off.min(text.len())];
    let line_start = b.iter().rposition(|&c| c == b'\n').map_or(0, |i| i + 1);
    Location {
        line: 1 + b.iter().filter(|&&c| c == b'\n').count(),
        column: 1 + char_count(&b[line_start..]),
    }
}

/// Characters that start in `b` (UTF-8 continuation bytes are not counted).
fn char_count(b: &[u8]) -> usize {
    b.iter().filter(|&&c| c & 0xC0 != 0x80).count()
}

/// Turns serde_json's position (1-based line; column = bytes of the line up
/// to and including the last byte read) into a character column.
pub fn from_serde(text: &str, line: usize, column: usize) -> Location {
    let l = text.split('\n').nth(line.saturating_sub(1)).unwrap_or("");
    let b = l.as_bytes();
    Location {
        line: line.max(1),
        column: char_count(&b[..column.min(b.len())]).max(1),
    }
}

/// Where the walk of a path ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Found {
    /// Byte offset of the last matched key (the opening quote), if the last
    /// matched step was an object member.
    pub key: Option<usize>,
    /// Byte offset of the first byte of the last matched value.
    pub value: usize,
    /// How many steps of the path matched (all of them when found).
    pub matched: usize,
}

struct Cur<'a> {
    b: &'a [u8],
    i: usize,
}

impl Cur<'_> {
    fn ws(&mut self) {
        while matches!(self.b.get(self.i), Some(b' ' | b'\t' | b'\n' | b'\r')) {
            self.i += 1;
        }
    }

    fn peek(&mut self) -> Option<u8> {
        self.ws();
        self.b.get(self.i).copied()
    }

    fn eat(&mut self, c: u8) -> bool {
        if self.peek() == Some(c) {
            self.i += 1;
            true
        } else {
            false
        }
    }

    fn skip_string(&mut self) -> Option<()> {
        debug_assert_eq!(self.b.get(self.i), Some(&b'"'));
        self.i += 1;
        loop {
            match *self.b.get(self.i)? {
                b'"' => {
                    self.i += 1;
                    return Some(());
                }
                b'\\' => self.i += 2,
                _ => self.i += 1,
            }
        }
    }

    /// Reads a string (at its opening quote), decoding escapes.
    fn string(&mut self) -> Option<String> {
        if self.peek()? != b'"' {
            return None;
        }
        let start = self.i + 1;
        self.skip_string()?;
        let raw = &self.b[start..self.i - 1];
        if !raw.contains(&b'\\') {
            return Some(String::from_utf8_lossy(raw).into_owned());
        }
        // Rare: let serde_json decode the escapes.
        serde_json::from_slice(&self.b[start - 1..self.i]).ok()
    }

    /// Skips one value of any kind, without recursion.
    fn skip_value(&mut self) -> Option<()> {
        match self.peek()? {
            b'"' => self.skip_string(),
            b'{' | b'[' => {
                let mut depth = 0usize;
                loop {
                    match *self.b.get(self.i)? {
                        b'"' => {
                            self.skip_string()?;
                            continue;
                        }
                        b'{' | b'[' => depth += 1,
                        b'}' | b']' => {
                            depth -= 1;
                            if depth == 0 {
                                self.i += 1;
                                return Some(());
                            }
                        }
                        _ => {}
                    }
                    self.i += 1;
                }
            }
            _ => {
                let start = self.i;
                while let Some(&c) = self.b.get(self.i) {
                    if matches!(c, b',' | b']' | b'}' | b' ' | b'\t' | b'\n' | b'\r') {
                        break;
                    }
                    self.i += 1;
                }
                (self.i > start).then_some(())
            }
        }
    }
}

/// Walks `path` from the root value of `text`, as far as it matches.
pub fn locate(text: &str, path: &[Seg]) -> Found {
    let mut c = Cur {
        b: text.as_bytes(),
        i: 0,
    };
    c.ws();
    let mut found = Found {
        key: None,
        value: c.i,
        matched: 0,
    };
    let _ = descend(&mut c, path, &mut found);
    found
}

fn descend(c: &mut Cur, path: &[Seg], found: &mut Found) -> Option<()> {
    for (n, seg) in path.iter().enumerate() {
        match seg {
            Seg::Key(k) => {
                if !c.eat(b'{') {
                    return None;
                }
                loop {
                    if c.peek()? == b'}' {
                        return None;
                    }
                    let key_at = c.i;
                    let key = c.string()?;
                    if !c.eat(b':') {
                        return None;
                    }
                    c.ws();
                    if key == *k {
                        *found = Found {
                            key: Some(key_at),
                            value: c.i,
                            matched: n + 1,
                        };
                        break;
                    }
                    c.skip_value()?;
                    if !c.eat(b',') {
                        return None;
                    }
                }
            }
            Seg::Index(idx) => {
                if !c.eat(b'[') {
                    return None;
                }
                let mut j = 0;
                loop {
                    if c.peek()? == b']' {
                        return None;
                    }
                    if j == *idx {
                        *found = Found {
                            key: None,
                            value: c.i,
                            matched: n + 1,
                        };
                        break;
                    }
                    c.skip_value()?;
                    if !c.eat(b',') {
                        return None;
                    }
                    j += 1;
                }
            }
        }
    }
    Some(())
}

/// The members of the object that starts at byte offset `off`: each key
/// and the byte range of its value. Empty if there is no object there.
pub fn members(text: &str, off: usize) -> Vec<(String, std::ops::Range<usize>)> {
    let mut c = Cur {
        b: text.as_bytes(),
        i: off,
    };
    let mut out = Vec::new();
    let _ = members_inner(&mut c, &mut out);
    out
}

fn members_inner(c: &mut Cur, out: &mut Vec<(String, std::ops::Range<usize>)>) -> Option<()> {
    if !c.eat(b'{') {
        return None;
    }
    while c.peek()? != b'}' {
        let k = c.string()?;
        if !c.eat(b':') {
            return None;
        }
        c.ws();
        let start = c.i;
        c.skip_value()?;
        out.push((k, start..c.i));
        if !c.eat(b',') {
            break;
        }
    }
    Some(())
}

/// The number of elements of the array at the start of `value`.
pub fn array_len(value: &str) -> Option<usize> {
    let mut c = Cur {
        b: value.as_bytes(),
        i: 0,
    };
    if !c.eat(b'[') {
        return None;
    }
    let mut n = 0;
    while c.peek()? != b']' {
        c.skip_value()?;
        n += 1;
        if !c.eat(b',') {
            break;
        }
    }
    Some(n)
}

/// The path of the value that starts at byte offset `off` (or of the
/// innermost value around it). One forward pass, linear in `off`.
pub fn path_at(text: &str, off: usize) -> Vec<Seg> {
    // Per open container: the step to the current member, if any yet, and
    // for objects whether the next string is a key.
    let mut stack: Vec<(Option<Seg>, bool)> = Vec::new();
    let mut c = Cur {
        b: text.as_bytes(),
        i: 0,
    };
    let end = off.min(c.b.len());
    while c.i < end {
        match c.b[c.i] {
            b'{' => stack.push((None, true)),
            b'[' => stack.push((Some(Seg::Index(0)), false)),
            b'}' | b']' => {
                stack.pop();
            }
            b',' => match stack.last_mut() {
                Some((Some(Seg::Index(i)), _)) => *i += 1,
                Some((_, expect_key)) => *expect_key = true,
                None => {}
            },
            b'"' => {
                let Some(k) = c.string() else { break };
                if c.i > end {
                    break; // `off` is inside this string.
                }
                if let Some((seg, expect_key @ true)) = stack.last_mut() {
                    *seg = Some(Seg::Key(k));
                    *expect_key = false;
                }
                continue;
            }
            _ => {}
        }
        c.i += 1;
    }
    stack.into_iter().filter_map(|(seg, _)| seg).collect()
}

/// The byte offset of the first `[` or `{` in `text` that opens a container
/// nested deeper than `limit` (the outermost value is at depth 1), if any.
/// Brackets inside strings do not count; `text` need not be valid JSON. One
/// forward pass, without recursion.
pub fn nested_deeper_than(text: &str, limit: usize) -> Option<usize> {
    let b = text.as_bytes();
    let mut depth = 0usize;
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' => {
                i = string_end(b, i);
            }
            b'[' | b'{' => {
                depth += 1;
                if depth > limit {
                    return Some(i);
                }
            }
            b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    None
}

/// The index of the `"` that closes the string opened at `b[open]` (or
/// `b.len()` if it never closes), stepping over escapes.
fn string_end(b: &[u8], open: usize) -> usize {
    let mut i = open + 1;
    while i < b.len() && b[i] != b'"' {
        i += if b[i] == b'\\' { 2 } else { 1 };
    }
    i
}

/// The names that `"material": "name"` members give anywhere in `text` (a
/// node's JSON), in one forward pass over its tokens, without recursion: a
/// node of any depth. A name is decoded as JSON (escapes resolved).
pub fn material_names(text: &str) -> Result<BTreeSet<String>, serde_json::Error> {
    let (b, mut out) = (text.as_bytes(), BTreeSet::new());
    // 1: the string "material" was just read; 2: and then a colon.
    let (mut state, mut i) = (0, 0);
    while i < b.len() {
        match b[i] {
            b'"' => {
                let end = (string_end(b, i) + 1).min(b.len());
                let s: String = serde_json::from_str(&text[i..end])?;
                if state == 2 {
                    out.insert(s);
                    state = 0;
                } else {
                    state = u8::from(s == "material");
                }
                i = end;
                continue;
            }
            b':' => state = if state == 1 { 2 } else { 0 },
            b' ' | b'\t' | b'\n' | b'\r' => {}
            _ => state = 0,
        }
        i += 1;
    }
    Ok(out)
}

/// The first number in `text` that is a finite `f64` but too large for an
/// `f32` (it would silently become infinity): its byte offset and spelling.
/// `text` must be valid JSON.
pub fn find_f32_overflow(text: &str) -> Option<(usize, &str)> {
    let b = text.as_bytes();
    let mut i = 0;
    while i < b.len() {
        match b[i] {
            b'"' => {
                i = string_end(b, i);
                i += 1;
            }
            b'-' | b'0'..=b'9' => {
                let start = i;
                while i < b.len() && matches!(b[i], b'0'..=b'9' | b'-' | b'+' | b'.' | b'e' | b'E') {
                    i += 1;
                }
                let tok = &text[start..i];
                if let Ok(v) = tok.parse::<f64>() {
                    if v.is_finite() && (v as f32).is_infinite() {
                        return Some((start, tok));
                    }
                }
            }
            _ => i += 1,
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    const DOC: &str = "{\n  \"a\": [1, {\"b\": \"x\\\"y\", \"c\": [true, 2.5]}],\n  \"é\": {\"d\": -3}\n}";

    fn k(s: &str) -> Seg {
        Seg::Key(s.into())
    }

    #[test]
    fn locates_nested_values_and_keys() {
        let f = locate(DOC, &[k("a"), Seg::Index(1), k("c"), Seg::Index(1)]);
        assert_eq!(f.matched, 4);
        assert_eq!(&DOC[f.value..f.value + 3], "2.5");
        assert_eq!(location(DOC, f.value), Location { line: 2, column: 38 });
        let f = locate(DOC, &[k("é"), k("d")]);
        assert_eq!(f.matched, 2);
        assert_eq!(location(DOC, f.key.unwrap()), Location { line: 3, column: 9 });
        assert_eq!(location(DOC, f.value), Location { line: 3, column: 14 });
    }

    #[test]
    fn partial_match_stops_at_the_deepest_prefix() {
        let f = locate(DOC, &[k("a"), Seg::Index(1), k("zzz")]);
        assert_eq!(f.matched, 2);
        assert_eq!(DOC.as_bytes()[f.value], b'{');
    }

    #[test]
    fn path_of_an_offset() {
        let off = DOC.find("2.5").unwrap();
        assert_eq!(display(&path_at(DOC, off)), "a[1].c[1]");
        let off = DOC.find("-3").unwrap();
        assert_eq!(display(&path_at(DOC, off)), "[\"é\"].d");
        let off = DOC.find("{\"b\"").unwrap();
        assert_eq!(display(&path_at(DOC, off)), "a[1]");
    }

    #[test]
    fn material_names_at_any_depth() {
        let t = r#"{"union": [{"sphere": {"radius": 1}, "material": "red"},
            {"smooth_union": {"k": 0.1, "children": [{"box": {"half_size": [1, 1, 1]}, "material" : "b\u00e9ige"}]}},
            {"sphere": {"radius": 2}, "name": "material", "material": "red"}], "note": ["material", "x"]}"#;
        let want: BTreeSet<String> = ["red", "béige"].map(String::from).into();
        assert_eq!(material_names(t).unwrap(), want);
        // 100,000 levels: no recursion.
        let deep = format!("{}{{\"material\": \"m\"}}{}", "[".repeat(100_000), "]".repeat(100_000));
        assert_eq!(material_names(&deep).unwrap().len(), 1);
    }

    #[test]
    fn finds_f32_overflow_outside_strings() {
        let t = r#"{"a": "1e39", "b": [1e38, -2e39]}"#;
        assert_eq!(find_f32_overflow(t), Some((26, "-2e39")));
        assert_eq!(find_f32_overflow(r#"{"a": 3.4e38}"#), None);
    }

    #[test]
    fn finds_the_first_container_past_a_depth() {
        let t = r#"{"a": "[[[[", "b": [[1], [[2]]]}"#;
        assert_eq!(nested_deeper_than(t, 4), None);
        assert_eq!(nested_deeper_than(t, 3), Some(t.find("[2").unwrap()));
        assert_eq!(nested_deeper_than(t, 0), Some(0));
        assert_eq!(nested_deeper_than(r#"["\\", [["#, 2), Some(8));
    }

    #[test]
    fn walks_a_deep_document_without_recursion() {
        let depth = 100_000;
        let t = format!("{}1{}", "[".repeat(depth), "]".repeat(depth));
        let p = path_at(&t, depth);
        assert_eq!(p.len(), depth);
        assert_eq!(locate(&t, &p).matched, depth);
    }
}
