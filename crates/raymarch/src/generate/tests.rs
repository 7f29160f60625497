//! Generator tests: determinism, counts, structure, bounds and renders.

use super::*;

#[test]
fn same_seed_same_bytes_other_seed_other_bytes() {
    for f in [Family::Random, Family::City, Family::Blob] {
        let a = generate(f, 200, 7);
        assert_eq!(a, generate(f, 200, 7), "{f:?}");
        assert_ne!(a, generate(f, 200, 8), "{f:?}");
    }
}

#[test]
fn generated_scenes_parse_with_the_requested_count() {
    for f in [Family::Random, Family::City, Family::Blob] {
        for n in [1, 10, 1000] {
            let scene = crate::scene::parse(&generate(f, n, 1)).unwrap_or_else(|e| panic!("{f:?} {n}: {e}"));
            let sdf = scene.compile(crate::accel::AccelKind::Naive);
            let prims = sdf.nodes.iter().filter(|x| crate::op::is_leaf(x.op)).count();
            assert_eq!(prims, n + 1, "{f:?} {n}: objects plus the ground");
        }
    }
}

#[test]
fn random_family_keeps_the_filled_fraction() {
    // Sum of object volumes stays ≈ 10 % of the 512-unit volume for any N.
    for n in [10, 1000] {
        let scene = crate::scene::parse(&generate(Family::Random, n, 3)).unwrap();
        let sdf = scene.compile(crate::accel::AccelKind::Naive);
        let vol: f64 = sdf
            .nodes
            .iter()
            .map(|x| match x.op {
                crate::op::SPHERE => 4.0 / 3.0 * PI * (x.params[0] as f64).powi(3),
                crate::op::BOX => 8.0 * (x.params[0] * x.params[1] * x.params[2]) as f64,
                _ => 0.0,
            })
            .sum();
        let frac = vol / 512.0;
        assert!((0.07..0.15).contains(&frac), "N={n}: filled fraction {frac}");
    }
}

// ---- The deep families: chain, forest, csg ----

use crate::accel::{AccelKind, Counters};
use crate::geom::Aabb;
use crate::op::{self, Kind};
use glam::{DAffine3, DQuat, DVec3, Vec3};
use std::collections::BTreeMap;

const DEEP: [Family; 3] = [Family::Chain, Family::Forest, Family::Csg];

/// What a walk of a generated tree found.
#[derive(Debug, Default)]
struct Walk {
    /// Primitives by key.
    leaves: BTreeMap<String, usize>,
    /// Operators by key.
    ops: BTreeMap<String, usize>,
    /// Most boolean operators above a primitive.
    max_depth: usize,
    /// Sum of every primitive's depth (for the mean).
    depth_sum: usize,
    /// Boolean operators with other than two children.
    non_binary: usize,
    /// Each primitive's world centre, and whether it is in a subtraction's cutter.
    centres: Vec<(DVec3, bool)>,
    /// Primitives with the material `bark` (the forest's trunks).
    bark: usize,
}

impl Walk {
    fn primitives(&self) -> usize {
        self.leaves.values().sum()
    }
}

/// A node's transform as its modifiers write it: T · R · S (R from `euler`, degrees).
fn local(node: &serde_json::Map<String, Value>) -> DAffine3 {
    let t = node.get("translate").map_or(DVec3::ZERO, |t| {
        DVec3::new(t[0].as_f64().unwrap(), t[1].as_f64().unwrap(), t[2].as_f64().unwrap())
    });
    let r = node.get("rotate").map_or(DQuat::IDENTITY, |r| {
        let e = &r["euler"];
        let d = |i: usize| e[i].as_f64().unwrap().to_radians();
        DQuat::from_rotation_z(d(2)) * DQuat::from_rotation_y(d(1)) * DQuat::from_rotation_x(d(0))
    });
    let s = node.get("scale").map_or(1.0, |s| s.as_f64().unwrap());
    DAffine3::from_scale_rotation_translation(DVec3::splat(s), r, t)
}

/// Walks the node tree `root` with an explicit stack (generated trees are
/// far deeper than recursion or serde_json's parser allow).
fn walk(root: &Value) -> Walk {
    let mut w = Walk::default();
    let mut stack = vec![(root, 0usize, false, DAffine3::IDENTITY, false)];
    while let Some((v, depth, cutter, parent, bark)) = stack.pop() {
        let node = v.as_object().expect("a node is an object");
        let (key, row) = node
            .iter()
            .find_map(|(k, _)| op::by_key(k).filter(|o| o.is_node_key()).map(|o| (k, o)))
            .expect("a node has a shape or operator key");
        let xf = parent * local(node);
        let bark = bark || node.get("material").is_some_and(|m| m == "bark");
        match row.kind {
            Kind::Primitive => {
                *w.leaves.entry(key.clone()).or_default() += 1;
                w.max_depth = w.max_depth.max(depth);
                w.depth_sum += depth;
                w.centres.push((xf.transform_point3(DVec3::ZERO), cutter));
                w.bark += usize::from(bark);
            }
            Kind::Boolean => {
                *w.ops.entry(key.clone()).or_default() += 1;
                let kids = match &node[key] {
                    Value::Array(a) => a,
                    o => o["children"].as_array().expect("smooth children"),
                };
                w.non_binary += usize::from(kids.len() != 2);
                let subtract = key.ends_with("subtract");
                for (i, c) in kids.iter().enumerate() {
                    stack.push((c, depth + 1, cutter || (subtract && i > 0), xf, bark));
                }
            }
            other => panic!("a generator wrote {key} ({other:?})"),
        }
    }
    w
}

/// The family's part of a generated scene: `root.union` is it and the ground.
fn part(scene: &Value) -> &Value {
    let top = scene["root"]["union"].as_array().unwrap();
    assert_eq!(top.len(), 2, "the family's tree and the ground");
    assert!(top[1].get("plane").is_some());
    &top[0]
}

/// Walks the family's part of `family`:`n`:`seed`, then drops the value flat.
fn walk_family(family: Family, n: usize, seed: u64) -> Walk {
    let scene = scene_value(family, n, seed);
    let w = walk(part(&scene));
    json::drop_flat(scene);
    w
}

#[test]
fn the_writer_matches_serde_json() {
    let fixture = json!({"a": [], "b": {}, "c": [1, -2.5, 1e-7, "q\"\\\n", null, true, false, {"z": [[]]}], "": 0});
    let mut s = String::new();
    json::write(&fixture, &mut s);
    assert_eq!(s, serde_json::to_string(&fixture).unwrap());
    for f in Family::ALL {
        let v = scene_value(f, 30, 4);
        let mut s = String::new();
        json::write(&v, &mut s);
        assert_eq!(s, serde_json::to_string(&v).unwrap(), "{f:?}");
        assert_eq!(s + "\n", generate(f, 30, 4), "{f:?}");
    }
}

#[test]
fn families_parse_by_name() {
    for f in Family::ALL {
        assert_eq!(f.name().parse::<Family>(), Ok(f));
    }
    let e = "tree".parse::<Family>().unwrap_err();
    assert_eq!(e, "unknown family \"tree\" (random, city, blob, chain, forest, csg)");
}

#[test]
fn deep_families_are_deterministic() {
    for f in DEEP {
        let a = generate(f, 200, 7);
        assert_eq!(a, generate(f, 200, 7), "{f:?}");
        assert_ne!(a, generate(f, 200, 8), "{f:?}");
        assert_ne!(a, generate(f, 201, 7), "{f:?}");
    }
}

#[test]
fn deep_families_have_n_primitives_under_binary_operators() {
    for f in DEEP {
        for n in [1, 2, 3, 7, 200, 1000] {
            let w = walk_family(f, n, 1);
            assert_eq!(w.primitives(), n, "{f:?} {n}: {w:?}");
            assert_eq!(w.non_binary, 0, "{f:?} {n}: every boolean has two children");
            let ops: usize = w.ops.values().sum();
            assert_eq!(ops, n - 1, "{f:?} {n}: a binary tree of n leaves has n - 1 operators");
        }
    }
}

#[test]
fn chain_is_a_left_chain_of_overlapping_spheres_in_its_box() {
    for n in [1, 2, 50, 1000] {
        let scene = scene_value(Family::Chain, n, 3);
        // Down the left spine: smooth_union(rest, sphere) n - 1 times, then a sphere.
        let mut spheres = Vec::new();
        let mut v = part(&scene);
        let mut unions = 0;
        while let Some(su) = v.get("smooth_union") {
            assert_eq!(v.as_object().unwrap().len(), 1, "no modifiers on the chain's unions");
            let kids = su["children"].as_array().unwrap();
            assert_eq!(kids.len(), 2);
            assert!(kids[1].get("sphere").is_some());
            spheres.push(&kids[1]);
            unions += 1;
            v = &kids[0];
        }
        assert!(v.get("sphere").is_some());
        spheres.push(v);
        spheres.reverse();
        assert_eq!(unions, n - 1, "chain:{n}");
        let r0 = chain::radius(n);
        let at = |s: &Value| {
            let t = &s["translate"];
            DVec3::new(t[0].as_f64().unwrap(), t[1].as_f64().unwrap(), t[2].as_f64().unwrap())
        };
        let (lo, hi) = (
            DVec3::new(-chain::HALF, chain::LIFT, -chain::HALF),
            DVec3::new(chain::HALF, chain::LIFT + 2.0 * chain::HALF, chain::HALF),
        );
        for (i, s) in spheres.iter().enumerate() {
            let (c, r) = (at(s), s["sphere"]["radius"].as_f64().unwrap());
            assert!(
                c.cmpge(lo - 1e-4).all() && c.cmple(hi + 1e-4).all(),
                "chain:{n} sphere {i} at {c} left the box"
            );
            assert!((0.75 * r0 - 1e-4..=1.25 * r0 + 1e-4).contains(&r));
            if i > 0 {
                let (p, rp) = (at(spheres[i - 1]), spheres[i - 1]["sphere"]["radius"].as_f64().unwrap());
                let d = c.distance(p);
                assert!(d <= r0 + 1e-3, "chain:{n} step {i} is {d}, more than a radius {r0}");
                assert!(d < r + rp, "chain:{n} spheres {i} and {} do not overlap", i - 1);
            }
        }
        json::drop_flat(scene);
    }
}

#[test]
fn a_chain_of_ten_thousand_is_written_without_recursion() {
    // 30,000 JSON levels: the writer and the drop must not recurse (this
    // runs on a test thread's 2 MiB stack). The text is not parsed back:
    // serde_json's parser refuses it (its recursion limit).
    let n = 10_000;
    let text = generate(Family::Chain, n, 1);
    assert_eq!(text.matches("\"smooth_union\"").count(), n - 1);
    assert_eq!(text.matches("\"sphere\"").count(), n);
    assert!(text.starts_with("{\"camera\":"), "{}", &text[..40]);
    let w = walk_family(Family::Chain, n, 1);
    assert_eq!((w.primitives(), w.max_depth), (n, n - 1));
}

#[test]
fn forest_nests_about_forty_deep_at_two_hundred() {
    for (n, lo, hi) in [(200, 34, 50), (1000, 167, 190)] {
        for seed in 1..=3 {
            let w = walk_family(Family::Forest, n, seed);
            let trees = n.div_ceil(forest::PER_TREE);
            assert_eq!(w.bark, trees, "forest:{n}: one trunk a tree");
            assert!(
                (lo..=hi).contains(&w.max_depth),
                "forest:{n}:{seed}: depth {} not in {lo}..={hi}",
                w.max_depth
            );
            assert!(w.ops.keys().all(|k| k == "union" || k == "smooth_union"), "{:?}", w.ops);
            assert!(w
                .leaves
                .keys()
                .all(|k| ["box", "cylinder", "sphere"].contains(&k.as_str())));
            assert!(w.ops["union"] > 0 && w.ops["smooth_union"] > 0);
        }
    }
}

#[test]
fn csg_uses_every_boolean_and_many_primitives() {
    let w = walk_family(Family::Csg, 1000, 1);
    for o in op::operators().iter().filter(|o| o.kind == Kind::Boolean) {
        assert!(
            w.ops.get(o.key).is_some_and(|&c| c > 0),
            "csg:1000 never uses {}: {:?}",
            o.key,
            w.ops
        );
    }
    assert!(w.leaves.len() >= 8, "{:?}", w.leaves);
    assert!(w.max_depth < 30, "csg:1000 is {} deep", w.max_depth);
}

#[test]
fn csg_parts_are_mostly_not_empty() {
    // Parts of 1 to 12 primitives, each loaded alone and sampled on a grid
    // over its unit frame: at least 95 % have an inside.
    let mut rng = Rng(99);
    let (mut solid, mut total) = (0, 0);
    for m in 1..=12 {
        for _ in 0..25 {
            let p = csg::node(&mut rng, m, csg::Role::Solid);
            let text = json!({"camera": {"position": [0, 0, -5], "look_at": [0, 0, 0]}, "root": p}).to_string();
            let scene = crate::scene::parse(&text).unwrap_or_else(|e| panic!("{e}: {text}"));
            let sdf = scene.compile(AccelKind::Naive);
            let mut c = Counters::default();
            let steps = 12;
            let inside = (0..steps * steps * steps).any(|i| {
                let g = |k: usize| -1.1 + 2.2 * k as f32 / (steps - 1) as f32;
                let p = Vec3::new(g(i % steps), g(i / steps % steps), g(i / (steps * steps)));
                sdf.distance(p, &mut c) < 0.0
            });
            solid += usize::from(inside);
            total += 1;
        }
    }
    assert!(solid * 100 >= 95 * total, "{solid} of {total} parts have an inside");
}

/// The deep families at sizes the loader takes (JSON nesting ≤ 128).
const LOADABLE: [(Family, usize); 3] = [(Family::Chain, 20), (Family::Forest, 40), (Family::Csg, 30)];

#[test]
fn loaded_deep_families_count_and_bound_their_primitives() {
    for (f, n) in LOADABLE {
        for seed in 1..=3 {
            let scene = scene_value(f, n, seed);
            let w = walk(part(&scene));
            let mut text = String::new();
            json::write(&scene, &mut text);
            let loaded = crate::scene::parse(&text).unwrap_or_else(|e| panic!("{f:?}:{n}:{seed}: {e}"));
            let sdf = loaded.compile(AccelKind::Naive);
            let prims = sdf.nodes.iter().filter(|x| op::is_leaf(x.op)).count();
            assert_eq!(prims, n + 1, "{f:?}:{n}: objects plus the ground");
            // The finite children of the root: everything but the ground.
            let bounds = sdf
                .children(sdf.root_node())
                .iter()
                .map(|&c| sdf.nodes[c as usize].bounds())
                .filter(|b| b.is_finite())
                .fold(Aabb::EMPTY, Aabb::union);
            assert!(!bounds.is_empty(), "{f:?}");
            let mut checked = 0;
            for &(c, cutter) in &w.centres {
                // A cutter's centre may lie outside what it cuts (a bite from a side).
                if !cutter {
                    let p = c.as_vec3();
                    assert!(
                        bounds.inflate(1e-4).contains(p),
                        "{f:?}:{n}:{seed}: {p} outside {bounds:?}"
                    );
                    checked += 1;
                }
            }
            assert!(checked * 2 > n, "{f:?}: only {checked} centres checked");
        }
    }
}

#[test]
fn deep_families_render_something_above_the_ground() {
    use crate::render::{render, RenderOptions};
    for (f, n) in LOADABLE {
        let scene = crate::scene::parse(&generate(f, n, 1)).unwrap();
        let sdf = scene.compile(AccelKind::Bvh);
        let (w, h) = (64, 36);
        let settings = crate::render::RenderSettings {
            width: w,
            height: h,
            shadows: false,
            ao: false,
            ..scene.render
        };
        let (film, stats) = render(&scene, &sdf, &settings, &RenderOptions::default()).unwrap();
        // A pixel shows an object when its hit is above the ground plane (y = 0).
        let cam = &scene.camera;
        let frame = cam.frame();
        let mut above = 0;
        for j in 0..h {
            for i in 0..w {
                let z = film.depth[(j * w + i) as usize];
                if z.is_finite() {
                    let ray = cam.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h);
                    let hit = ray.at(z / ray.dir.dot(frame.forward));
                    above += usize::from(hit.y > 0.02);
                }
            }
        }
        let frac = above as f64 / (w * h) as f64;
        assert!(
            frac > 0.05,
            "{f:?}:{n}: objects cover {:.1} % of the image ({} hits)",
            100.0 * frac,
            stats.hits
        );
    }
}

/// Depth statistics of the deep families (run with `--ignored --nocapture`
/// to print the table in the report).
#[test]
#[ignore]
fn print_depth_statistics() {
    for f in DEEP {
        for n in [200, 1000] {
            let w = walk_family(f, n, 1);
            println!(
                "{f:?} {n}: max depth {}, mean depth {:.1}, ops {:?}, leaves {:?}",
                w.max_depth,
                w.depth_sum as f64 / n as f64,
                w.ops,
                w.leaves
            );
        }
    }
}
