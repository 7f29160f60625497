//! Scene files nested far deeper than a recursive walk could go on a
//! thread's stack: generated here (none is committed), then parsed,
//! validated, compiled and dropped on a thread whose stack is only
//! [`SMALL_STACK`], so that any walk that recursed on the native stack once
//! per level would overflow it and fail the test.

use super::{parse, SceneError, MAX_DEPTH};
use crate::compile::flag;
use crate::node_path::{display, Seg};
use crate::op;
use glam::Vec3;

/// Far less than the 2 MiB of a default thread: at a few hundred bytes a
/// frame, a recursive walk would overflow it in about a thousand levels.
const SMALL_STACK: usize = 256 * 1024;

/// Runs `f` on a thread with a [`SMALL_STACK`].
fn on_small_stack<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> T {
    std::thread::Builder::new()
        .stack_size(SMALL_STACK)
        .spawn(f)
        .expect("spawn")
        .join()
        .expect("the walk fits a small stack")
}

const HEAD: &str = r#"{"camera": {"position": [0, 0, -5], "look_at": [0, 0, 0]}, "root": "#;
/// One link of the chain, before its first child.
const LINK: &str = r#"{"smooth_union": {"k": 0.0078125, "children": ["#;
/// The blend radius in [`LINK`]: 1/128, so that every box below is exact in `f32`.
const K: f32 = 1.0 / 128.0;
const RADIUS: f32 = 0.5;

/// Sphere `i` of the chain: radius 0.5 at x = i, on a line of its own.
fn sphere(i: usize, radius: &str) -> String {
    format!("{{\"sphere\": {{\"radius\": {radius}}}, \"translate\": [{i}, 0, 0]}}")
}

/// A left chain of `n` binary smooth unions, as tools write them: the
/// innermost blends spheres 0 and 1, and link `i` from the inside blends
/// the links below with sphere `i` (x = i). Sphere `i` starts line `i + 1`;
/// `bad` replaces one sphere's text.
fn chain(n: usize, bad: Option<(usize, String)>) -> String {
    let mut s = String::with_capacity(n * (LINK.len() + 52) + 200);
    s.push_str(HEAD);
    for _ in 0..n {
        s.push_str(LINK);
    }
    let one = |i: usize| match &bad {
        Some((j, text)) if *j == i => text.clone(),
        _ => sphere(i, "0.5"),
    };
    s.push_str(&one(0));
    for i in 1..=n {
        s.push_str(",\n");
        s.push_str(&one(i));
        s.push_str("]}}");
    }
    s.push('}');
    s
}

/// `n` unions nested one in the other around one sphere.
fn nested_unions(n: usize) -> String {
    let mut s = String::with_capacity(n * 13 + 200);
    s.push_str(HEAD);
    for _ in 0..n {
        s.push_str(r#"{"union": ["#);
    }
    s.push_str(r#"{"sphere": {"radius": 1}}"#);
    for _ in 0..n {
        s.push_str("]}");
    }
    s.push('}');
    s
}

/// The path to sphere `i` of a chain of `n`, then `tail`.
fn sphere_path(n: usize, i: usize, tail: &[&str]) -> Vec<Seg> {
    let mut p = vec![Seg::key("root")];
    // Links above sphere i: the outer n - i (or n for sphere 0) by their first child.
    let above = if i == 0 { n } else { n - i };
    for _ in 0..above {
        p.extend([Seg::key("smooth_union"), Seg::key("children"), Seg::Index(0)]);
    }
    if i > 0 {
        p.extend([Seg::key("smooth_union"), Seg::key("children"), Seg::Index(1)]);
    }
    p.extend(tail.iter().map(|k| Seg::key(k)));
    p
}

#[test]
fn a_chain_of_10k_smooth_unions_loads_and_compiles_with_its_exact_box() {
    let n = 10_000;
    let (nodes, unions, transforms, spheres, root, bounds, lipschitz) = on_small_stack(move || {
        let s = parse(&chain(n, None)).expect("a 10k chain loads");
        let t = &s.tree;
        let count = |code| t.nodes.iter().filter(|x| x.op == code).count();
        let r = *t.root_node();
        assert_eq!(t.check_structure().map(|o| o.len()), Ok(t.nodes.len()));
        (
            t.nodes.len(),
            count(op::SMOOTH_UNION),
            count(op::TRANSFORM),
            count(op::SPHERE),
            r.op,
            t.bounds(),
            t.lipschitz(),
        )
    });
    // One node per link, a transform and a sphere per sphere.
    assert_eq!((unions, transforms, spheres), (n, n + 1, n + 1));
    assert_eq!(nodes, 3 * n + 2);
    assert_eq!(root, op::SMOOTH_UNION);
    assert_eq!(lipschitz, 1.0);
    // Each link grows its children's boxes by k (two children meeting at
    // equal values blend k below them). Sphere 0 is inside all n links, so
    // it sets the low corner and the box's height and depth; sphere n,
    // inside one link, sets the right end.
    let nk = n as f32 * K;
    let want_min = Vec3::splat(-RADIUS - nk);
    let want_max = Vec3::new(n as f32 + RADIUS + K, RADIUS + nk, RADIUS + nk);
    assert_eq!(
        (bounds.min, bounds.max),
        (want_min, want_max),
        "the box is exact in f32"
    );
}

#[test]
fn a_file_of_100k_nested_unions_loads_and_compiles() {
    let n = 100_000;
    let (nodes, unions, bounds, exact) = on_small_stack(move || {
        let s = parse(&nested_unions(n)).expect("100k nested unions load");
        let t = &s.tree;
        let unions = t.nodes.iter().filter(|x| x.op == op::UNION).count();
        (
            t.nodes.len(),
            unions,
            t.bounds(),
            t.root_node().flags & flag::EXACT != 0,
        )
    });
    assert_eq!((nodes, unions), (n + 1, n));
    assert_eq!((bounds.min, bounds.max), (Vec3::splat(-1.0), Vec3::splat(1.0)));
    assert!(exact, "a union of one child is that child, exact like the sphere");
}

#[test]
fn nesting_at_the_limit_loads_and_one_level_more_is_refused() {
    // Levels: the file's object, the root node, two per union (its array
    // and the next node's object) and the sphere's parameters: 3 + 2n.
    let deepest = (MAX_DEPTH - 3) / 2;
    let (nodes, e) = on_small_stack(move || {
        let nodes = parse(&nested_unions(deepest)).expect("at the limit").tree.nodes.len();
        (nodes, parse(&nested_unions(deepest + 1)).unwrap_err())
    });
    assert_eq!(nodes, deepest + 1);
    assert!(matches!(e, SceneError::Syntax(_)), "{e}");
    // The first container past the limit: the sphere's parameters (level
    // 3 + 2n) or, one level up, the innermost node's object.
    let text = nested_unions(deepest + 1);
    let params = 3 + 2 * (deepest + 1) == MAX_DEPTH + 1;
    let at = text.find(if params { r#"{"radius""# } else { r#"{"sphere""# }).unwrap();
    assert_eq!(e.line_col(), Some((1, at + 1)));
    let mut path = vec![Seg::key("root")];
    for _ in 0..=deepest {
        path.extend([Seg::key("union"), Seg::Index(0)]);
    }
    if params {
        path.push(Seg::key("sphere"));
    }
    assert_eq!(e.path(), Some(display(&path).as_str()));
    assert_eq!(
        e.diagnostic().unwrap().message,
        format!("nesting deeper than {MAX_DEPTH} arrays and objects (the limit, scene::MAX_DEPTH)")
    );
}

#[test]
fn a_chain_of_1m_smooth_unions_is_refused_at_the_depth_limit() {
    // Three levels a link (the node's object, the blend's object, its
    // children array) make 3 million: past MAX_DEPTH, refused on the text
    // before anything is built.
    let n = 1_000_000;
    let text = chain(n, None);
    let started = std::time::Instant::now();
    let e = on_small_stack(move || parse(&text).unwrap_err());
    let took = started.elapsed();
    assert!(matches!(e, SceneError::Syntax(_)), "{e}");
    // The root node's object is level 2; link j's object, blend object and
    // array are levels 2 + 3j, 3 + 3j and 4 + 3j.
    let first = MAX_DEPTH + 1;
    let (j, m) = ((first - 2) / 3, (first - 2) % 3);
    let within = [0, LINK.find(r#"{"k""#).unwrap(), LINK.find('[').unwrap()][m];
    assert_eq!(e.line_col(), Some((1, HEAD.len() + j * LINK.len() + within + 1)));
    let mut path = vec![Seg::key("root")];
    for _ in 0..j {
        path.extend([Seg::key("smooth_union"), Seg::key("children"), Seg::Index(0)]);
    }
    path.extend([Seg::key("smooth_union"), Seg::key("children")].into_iter().take(m));
    assert_eq!(e.path(), Some(display(&path).as_str()));
    assert!(
        e.to_string()
            .contains(&format!("nesting deeper than {MAX_DEPTH} arrays and objects")),
        "{e}"
    );
    assert!(e.to_string().len() < 1000, "{e}");
    assert!(took.as_secs() < 20, "refused in {took:?}");
}

#[test]
fn errors_deep_in_a_chain_name_their_line_column_and_path() {
    let n = 10_000;
    let j = 5_000; // inside 5 001 links
    let cases: Vec<(String, Vec<&str>, &str, &str)> = vec![
        // Checked by the compiler (its path comes from its explicit stack).
        (sphere(j, "-1"), vec!["sphere", "radius"], "-1", "must be > 0, got -1"),
        // Checked by the loader (its own explicit stack).
        (
            format!("{{\"sphere\": {{\"radius\": 1}}, \"material\": \"nope\", \"translate\": [{j}, 0, 0]}}"),
            vec!["material"],
            "\"nope\"",
            "unknown material `nope` (the file defines `default`)",
        ),
        // A type error: serde's path, from the re-read that tracks it.
        (
            sphere(j, "\"big\""),
            vec!["sphere", "radius"],
            "\"big\"",
            "invalid type: string",
        ),
    ];
    for (bad, tail, token, message) in cases {
        let text = chain(n, Some((j, bad.clone())));
        let t = text.clone();
        let e = on_small_stack(move || parse(&t).unwrap_err());
        let d = e.diagnostic().expect("a located error");
        assert!(d.message.starts_with(message), "{e}");
        assert_eq!(e.path(), Some(display(&sphere_path(n, j, &tail)).as_str()), "{e}");
        assert!(
            d.path
                .ends_with(&format!("smooth_union.children[1].{}", tail.join("."))),
            "{e}"
        );
        // Sphere j is on line j + 1; the column is the offending value's.
        let line = text.lines().nth(j).unwrap();
        assert!(line.starts_with(&bad), "{line}");
        let column = line.find(token).unwrap() + 1;
        assert_eq!(e.line_col(), Some((j + 1, column)), "{e}");
    }
}

#[test]
fn a_deep_scene_file_serializes_and_reads_back() {
    let n = 10_000;
    let same = on_small_stack(move || {
        let file: super::SceneFile = chain(n, None).parse().expect("parses");
        let text = serde_json::to_string(&file).expect("serializes on a growing stack");
        let back: super::SceneFile = text.parse().expect("reads back");
        parse(&text).ok().map(|s| s.tree.nodes.len()) == Some(3 * n + 2)
            && text.len() > n * 50
            && back.root.kind.key() == "smooth_union"
    });
    assert!(same);
}

/// Times and peak memory of loading deep files, for docs/robustness.md:
/// `N=10000 KIND=chain cargo test --profile test -p raymarch --lib
/// scene::deep_tests::measure -- --ignored --nocapture` (KIND: `chain` or
/// `unions`; the peak is the process's, so run one at a time).
#[test]
#[ignore]
fn measure() {
    let n: usize = std::env::var("N").map_or(10_000, |v| v.parse().expect("N"));
    let text = match std::env::var("KIND").as_deref() {
        Ok("unions") => nested_unions(n),
        _ => chain(n, None),
    };
    let peak = || {
        let s = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
        s.lines()
            .find(|l| l.starts_with("VmHWM"))
            .unwrap_or("")
            .split_whitespace()
            .skip(1)
            .collect::<Vec<_>>()
            .join(" ")
    };
    eprintln!("text {:.1} MB, peak {}", text.len() as f64 / 1e6, peak());
    let t = std::time::Instant::now();
    let file: super::SceneFile = match text.parse() {
        Ok(f) => f,
        Err(e) => {
            let e = e.to_string();
            return eprintln!(
                "refused in {:?}, peak {}: {}",
                t.elapsed(),
                peak(),
                &e[e.len().saturating_sub(120)..]
            );
        }
    };
    eprintln!("parse {:?}, peak {}", t.elapsed(), peak());
    let t = std::time::Instant::now();
    let s = file.to_scene().expect("loads");
    eprintln!(
        "validate + compile {:?}, {} nodes, peak {}",
        t.elapsed(),
        s.tree.nodes.len(),
        peak()
    );
    let t = std::time::Instant::now();
    drop((s, file));
    eprintln!("drop {:?}", t.elapsed());
    let t = std::time::Instant::now();
    let s = parse(&text).expect("loads");
    eprintln!("scene::parse (all checks) {:?}, peak {}", t.elapsed(), peak());
    drop(s);
}
