//! The op table is complete: every op it lists has a CPU evaluation, a
//! schema entry, a row in `docs/scene-format.md`, and a place in the
//! showcase (or, for meshes, `scenes/mesh.json`). The WGSL side is checked by
//! `raymarch-gpu`'s `shader_has_all_ops`.

use glam::Vec3;
use raymarch::accel::AccelKind;
use raymarch::accel::Counters;
use raymarch::op::{self, Kind};
use std::collections::BTreeSet;
use std::path::Path;

fn root() -> &'static Path {
    Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../.."))
}

#[test]
fn every_op_is_in_the_reference_scenes_and_evaluates() {
    let mut seen = BTreeSet::new();
    for file in ["scenes/showcase.json", "scenes/mesh.json"] {
        let scene = raymarch::scene::load(&root().join(file)).unwrap();
        let sdf = scene.compile(AccelKind::Naive);
        let mut c = Counters::default();
        for (i, n) in sdf.nodes.iter().enumerate() {
            assert!(op::info(n.op).is_some(), "{file}: node {i} has op {}", n.op);
            seen.insert(n.op);
            // Every node evaluates to a number at the centre of its box and
            // one unit beside it: an op missing from the evaluator gives +inf.
            let b = n.bounds();
            let centre = if b.is_finite() {
                0.5 * (b.min + b.max)
            } else {
                Vec3::ZERO
            };
            for p in [centre, centre + Vec3::new(1.0, 0.5, 0.25)] {
                let d = sdf.node_distance(i as u32, p, &mut c);
                assert!(d.is_finite(), "{file}: {} at {p} gives {d}", op::name(n.op));
            }
        }
    }
    let missing: Vec<&str> = op::table().filter(|o| !seen.contains(&o.code)).map(|o| o.key).collect();
    assert!(missing.is_empty(), "ops in no reference scene: {missing:?}");
}

#[test]
fn every_node_key_op_is_in_the_schema_and_the_docs() {
    let schema = raymarch::scene::schema();
    let props = schema["$defs"]["Node"]["properties"].as_object().unwrap();
    let docs = std::fs::read_to_string(root().join("docs/scene-format.md")).unwrap();
    for o in op::table() {
        let key = o.key;
        match o.kind {
            Kind::Transform => assert!(props.contains_key("translate")),
            _ => assert!(props.contains_key(key), "no schema entry for {key}"),
        }
        if o.kind != Kind::Primitive && o.kind != Kind::Transform {
            assert!(
                docs.contains(&format!("`{key}`")),
                "docs/scene-format.md never names {key}"
            );
        }
    }
}

#[test]
fn the_docs_primitive_table_is_the_op_table() {
    let docs = std::fs::read_to_string(root().join("docs/scene-format.md")).unwrap();
    let header = "| key | parameters | shape | distance |";
    let start = docs.find(header).expect("the primitive table");
    let rows: Vec<(&str, &str)> = docs[start..]
        .lines()
        .skip(2)
        .take_while(|l| l.starts_with("| `"))
        .map(|l| {
            let key = l.split('`').nth(1).unwrap();
            let distance = l.trim_end_matches('|').rsplit('|').next().unwrap();
            (key, distance)
        })
        .collect();
    let keys: Vec<&str> = rows.iter().map(|r| r.0).collect();
    let table: Vec<&str> = op::primitives().iter().map(|o| o.key).collect();
    assert_eq!(keys, table, "docs/scene-format.md's primitives, in op-table order");
    for (key, distance) in rows {
        let o = op::by_key(key).unwrap();
        let bound = o.exact == Some(op::Exactness::Bound);
        assert_eq!(distance.contains("bound"), bound, "{key}: the docs say {distance:?}");
    }
}
