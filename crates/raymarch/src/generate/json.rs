//! Writing and dropping deep JSON values without recursion.
//!
//! A `chain` of 10,000 spheres nests 30,000 JSON levels. serde_json's
//! serializer and `Value`'s destructor both recurse once per level, which
//! can end a 2 MiB thread's stack; these two walk with an explicit stack
//! instead. [`write`] gives the same bytes as `serde_json::to_string`
//! (compact, keys in the map's order), so shallow scenes are unchanged.

use serde_json::{Map, Value};

/// Where the writer is inside an array or an object, and whether it has
/// written an element there yet.
enum Frame<'a> {
    Array(std::slice::Iter<'a, Value>, bool),
    Object(serde_json::map::Iter<'a>, bool),
}

/// `value` as compact JSON text, as `serde_json::to_string` writes it.
pub(super) fn write(value: &Value, out: &mut String) {
    let mut stack: Vec<Frame> = Vec::new();
    let mut next = Some(value);
    loop {
        match next.take() {
            Some(Value::Array(a)) => {
                out.push('[');
                stack.push(Frame::Array(a.iter(), false));
            }
            Some(Value::Object(m)) => {
                out.push('{');
                stack.push(Frame::Object(m.iter(), false));
            }
            // Scalars do not recurse: serde_json writes them.
            Some(scalar) => out.push_str(&serde_json::to_string(scalar).expect("a scalar serializes")),
            None => {}
        }
        let Some(top) = stack.last_mut() else { return };
        match top {
            Frame::Array(it, started) => match it.next() {
                Some(v) => {
                    if std::mem::replace(started, true) {
                        out.push(',');
                    }
                    next = Some(v);
                }
                None => {
                    out.push(']');
                    stack.pop();
                }
            },
            Frame::Object(it, started) => match it.next() {
                Some((k, v)) => {
                    if std::mem::replace(started, true) {
                        out.push(',');
                    }
                    out.push_str(&serde_json::to_string(k).expect("a key serializes"));
                    out.push(':');
                    next = Some(v);
                }
                None => {
                    out.push('}');
                    stack.pop();
                }
            },
        }
    }
}

/// Drops `value` level by level: each array or object is emptied onto a
/// stack before it is dropped, so no destructor recurses.
pub(super) fn drop_flat(value: Value) {
    let mut stack = vec![value];
    while let Some(v) = stack.pop() {
        match v {
            Value::Array(a) => stack.extend(a),
            Value::Object(m) => stack.extend(Map::into_iter(m).map(|(_, v)| v)),
            _ => {}
        }
    }
}
