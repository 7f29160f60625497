//! The JSON Schema of the scene file, derived from the Rust types with
//! schemars (draft 2020-12). Two facts the types cannot say are added here:
//! a node has exactly one shape or operator key (a `oneOf` of one-key
//! `required` lists), and a node's keys may not be `null`.

use super::file::{SceneFile, OPERATOR_KEYS, SHAPE_KEYS};
use schemars::generate::SchemaSettings;
use serde_json::{json, Value};

/// The JSON Schema of the scene file, as printed by `raymarch schema`.
pub fn schema() -> Value {
    let generator = SchemaSettings::draft2020_12().into_generator();
    let mut root = generator.into_root_schema_for::<SceneFile>().to_value();
    if let Some(node) = root.pointer_mut("/$defs/Node").and_then(Value::as_object_mut) {
        if let Some(props) = node.get_mut("properties").and_then(Value::as_object_mut) {
            for p in props.values_mut() {
                strip_null(p);
            }
        }
        let one_of: Vec<Value> = SHAPE_KEYS
            .iter()
            .chain(OPERATOR_KEYS.iter())
            .map(|k| json!({ "required": [k] }))
            .collect();
        node.insert("oneOf".into(), Value::Array(one_of));
    }
    tidy_numbers(&mut root);
    root
}

/// Writes `f32` defaults as they were spelled (0.82, not 0.8199999928474426).
fn tidy_numbers(v: &mut Value) {
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap_or_default();
            let short: Option<f64> = (x as f32).to_string().parse().ok();
            if let Some(n) = short
                .filter(|s| *s as f32 == x as f32 && x as f32 as f64 == x)
                .and_then(serde_json::Number::from_f64)
            {
                *v = Value::Number(n);
            }
        }
        Value::Array(a) => a.iter_mut().for_each(tidy_numbers),
        Value::Object(o) => o.values_mut().for_each(tidy_numbers),
        _ => {}
    }
}

/// Turns the schema of an `Option<T>` into the schema of `T`.
fn strip_null(s: &mut Value) {
    let Some(obj) = s.as_object_mut() else {
        return;
    };
    // `"type": ["number", "null"]`
    if let Some(Value::Array(types)) = obj.get_mut("type") {
        types.retain(|t| t != "null");
        if types.len() == 1 {
            let t = types[0].clone();
            obj.insert("type".into(), t);
        }
    }
    // `"anyOf": [{"$ref": ...}, {"type": "null"}]`
    if let Some(Value::Array(any)) = obj.get("anyOf") {
        let rest: Vec<Value> = any
            .iter()
            .filter(|v| v.get("type").and_then(Value::as_str) != Some("null"))
            .cloned()
            .collect();
        if rest.len() == 1 {
            obj.remove("anyOf");
            if let Value::Object(inner) = &rest[0] {
                for (k, v) in inner {
                    obj.entry(k.clone()).or_insert_with(|| v.clone());
                }
            }
        } else {
            obj.insert("anyOf".into(), Value::Array(rest));
        }
    }
}
