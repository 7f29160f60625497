//! `bench` on a tiny configuration: the files it writes, and results.md
//! agreeing with results.json.

use raymarch::accel::AccelKind;
use raymarch_bench::markdown::{self, MS_DECIMALS, RATIO_DECIMALS};
use raymarch_bench::{run, write_outputs, BenchConfig, Progress, Results, SceneSpec};
use std::path::{Path, PathBuf};

fn showcase() -> SceneSpec {
    SceneSpec::File(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes/showcase.json"))
}

/// Showcase and random:10, naive and BVH, 1 and 2 threads, 32×18, one run.
fn tiny() -> BenchConfig {
    BenchConfig {
        scenes: vec![showcase(), "random:10".parse().unwrap()],
        accels: vec![AccelKind::Naive, AccelKind::Bvh],
        threads: vec![1, 2],
        size: Some((32, 18)),
        warmup: 1,
        runs: 1,
        command_line: "raymarch bench --size 32x18 --runs 1".into(),
        ..Default::default()
    }
}

/// Equal JSON, numbers within a relative 1e-12 (serde_json's float parsing
/// is not always the exact inverse of its printing).
fn same_json(a: &serde_json::Value, b: &serde_json::Value, at: &str) {
    use serde_json::Value;
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().unwrap(), y.as_f64().unwrap());
            assert!((x - y).abs() <= 1e-12 * x.abs().max(y.abs()), "{at}: {x} != {y}");
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{at}");
            for (i, (x, y)) in x.iter().zip(y).enumerate() {
                same_json(x, y, &format!("{at}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            assert_eq!(x.keys().collect::<Vec<_>>(), y.keys().collect::<Vec<_>>(), "{at}");
            for (k, v) in x {
                same_json(v, &y[k], &format!("{at}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{at}"),
    }
}

fn run_tiny(dir: &Path) -> Results {
    let mut seen = Vec::new();
    let results = run(&tiny(), &mut |p: Progress| seen.push((p.done, p.total))).unwrap();
    // Told before each of the 8 cases, and once at the end.
    assert_eq!(seen.len(), 9);
    assert_eq!(seen.first(), Some(&(0, 8)));
    assert_eq!(seen.last(), Some(&(8, 8)));
    write_outputs(dir, results).unwrap()
}

#[test]
fn tiny_bench_writes_json_markdown_and_charts() {
    let dir = tempfile::tempdir().unwrap();
    let written = run_tiny(dir.path());

    // results.json parses back into the same results.
    let text = std::fs::read_to_string(dir.path().join("results.json")).unwrap();
    let back: Results = serde_json::from_str(&text).unwrap();
    same_json(
        &serde_json::to_value(&back).unwrap(),
        &serde_json::to_value(&written).unwrap(),
        "results",
    );
    assert_eq!(back.cases.len(), 8);
    let m = &back.machine;
    assert!(m.logical_cores >= 1 && !m.cpu.is_empty() && !m.os.is_empty() && !m.git_commit.is_empty());
    assert_eq!(m.command, "raymarch bench --size 32x18 --runs 1");
    assert!(m.date.ends_with('Z'));

    for c in &back.cases {
        assert_eq!((c.width, c.height), (32, 18));
        assert_eq!(c.counts.primary_rays, 32 * 18 * c.samples as u64, "{}", c.scene);
        assert_eq!(c.runs_ms.len(), 1);
        assert!(c.frame_ms.median > 0.0 && c.frame_ms.min <= c.frame_ms.max);
        assert!(c.phases_ms.total() > 0.0, "timing is on");
        assert!(c.counts.evals > 0 && c.evals_per_ray > 0.0);
        assert!(c.compile_ms >= 0.0 && c.accel_build_ms >= 0.0);
    }
    let random: Vec<_> = back.cases.iter().filter(|c| c.scene == "random-10").collect();
    assert_eq!(random.len(), 4);
    assert!(random
        .iter()
        .all(|c| c.objects == 11 && c.source == "generated random:10 seed 1"));
    // The picture does not depend on the thread count, so neither does the work.
    for pair in back.cases.chunks(2) {
        assert_eq!(pair[0].counts, pair[1].counts, "{} {}", pair[0].scene, pair[0].accel);
        assert_eq!((pair[0].threads, pair[1].threads), (1, 2));
    }

    // Charts: a pie per scene, and the three line charts, as SVG and PNG.
    let stems = [
        "phases-showcase",
        "phases-random-10",
        "frame-time",
        "speedup",
        "evals-per-ray",
    ];
    assert_eq!(back.charts.len(), 2 * stems.len());
    for stem in stems {
        let svg = std::fs::read_to_string(dir.path().join(format!("{stem}.svg"))).unwrap();
        assert!(svg.contains("<svg") && svg.trim_end().ends_with("</svg>"), "{stem}.svg");
        assert!(svg.contains("<text"), "{stem}.svg has text");
        let png = image::open(dir.path().join(format!("{stem}.png"))).unwrap().to_rgb8();
        assert_eq!(png.dimensions(), raymarch_bench::charts::SIZE);
        // Not blank: some pixels are not white.
        assert!(
            png.pixels().filter(|p| p.0 != [255, 255, 255]).count() > 1000,
            "{stem}.png"
        );
        assert!(back.charts.contains(&format!("{stem}.png")));
    }
    // Text is drawn into the PNGs (the bundled font works): the title band has dark pixels.
    let png = image::open(dir.path().join("frame-time.png")).unwrap().to_rgb8();
    let dark = (0..40)
        .flat_map(|y| (0..800).map(move |x| (x, y)))
        .filter(|&(x, y)| png.get_pixel(x, y).0[0] < 100)
        .count();
    assert!(dark > 50, "title text in frame-time.png: {dark} dark pixels");
}

fn close(md: &str, json: f64, decimals: usize) -> bool {
    let v: f64 = md.parse().unwrap_or_else(|_| panic!("{md:?} is not a number"));
    (v - json).abs() <= 0.5 * 10f64.powi(-(decimals as i32)) + 1e-9
}

#[test]
fn markdown_tables_match_the_json() {
    let dir = tempfile::tempdir().unwrap();
    let r = run_tiny(dir.path());
    let md = std::fs::read_to_string(dir.path().join("results.md")).unwrap();
    assert!(md.contains(&r.machine.cpu) && md.contains(&r.machine.git_commit));
    let tables = markdown::parse_tables(&md);
    assert_eq!(tables.len(), 2);
    let (main, phases) = (&tables[0], &tables[1]);
    assert_eq!(main.header, markdown::MAIN_COLUMNS);
    assert_eq!(phases.header, markdown::PHASE_COLUMNS);
    assert_eq!(main.rows.len(), r.cases.len());
    assert_eq!(phases.rows.len(), r.cases.len());
    for ((row, prow), c) in main.rows.iter().zip(&phases.rows).zip(&r.cases) {
        let col = |name: &str| &row[main.column(name).unwrap()];
        assert_eq!(col("scene"), &c.scene);
        assert_eq!(col("accel"), &c.accel);
        assert_eq!(col("objects").parse::<usize>().unwrap(), c.objects);
        assert_eq!(col("threads").parse::<usize>().unwrap(), c.threads);
        assert_eq!(
            col("rays").parse::<u64>().unwrap(),
            c.counts.primary_rays + c.counts.shadow_rays
        );
        assert_eq!(
            col("steps").parse::<u64>().unwrap(),
            c.counts.primary_steps + c.counts.shadow_steps
        );
        assert_eq!(col("evals").parse::<u64>().unwrap(), c.counts.evals);
        assert_eq!(col("visits").parse::<u64>().unwrap(), c.counts.visits);
        for (name, v) in [
            ("median ms", c.frame_ms.median),
            ("min ms", c.frame_ms.min),
            ("max ms", c.frame_ms.max),
            ("load ms", c.load_ms),
            ("compile ms", c.compile_ms),
            ("accel build ms", c.accel_build_ms),
        ] {
            assert!(
                close(col(name), v, MS_DECIMALS),
                "{} {name}: md {} json {v}",
                c.scene,
                col(name)
            );
        }
        assert!(close(col("evals/ray"), c.evals_per_ray, RATIO_DECIMALS));
        let pcol = |name: &str| &prow[phases.column(name).unwrap()];
        assert_eq!((pcol("scene"), pcol("accel")), (&c.scene, &c.accel));
        assert_eq!(pcol("threads").parse::<usize>().unwrap(), c.threads);
        for (name, v) in raymarch_bench::PhasesMs::NAMES.iter().zip(c.phases_ms.values()) {
            assert!(close(pcol(&format!("{name} ms")), v, MS_DECIMALS), "{} {name}", c.scene);
        }
    }
    // The charts are linked from the markdown.
    assert!(md.contains("![frame-time](frame-time.svg)"));
}

#[test]
fn backend_names_parse_and_unknown_ones_list_the_choices() {
    use raymarch_bench::BackendKind;
    for (name, kind) in [
        ("cpu", BackendKind::Cpu),
        ("gpu", BackendKind::Gpu),
        ("auto", BackendKind::Auto),
    ] {
        assert_eq!(name.parse::<BackendKind>(), Ok(kind));
        assert_eq!(kind.name(), name);
    }
    let e = "tpu".parse::<BackendKind>().unwrap_err();
    assert!(e.contains("cpu, gpu, auto"), "{e}");
}

#[test]
fn a_missing_scene_file_is_an_error_naming_it() {
    let config = BenchConfig {
        scenes: vec![SceneSpec::File("no/such/scene.json".into())],
        ..tiny()
    };
    let e = run(&config, &mut |_: Progress| {}).unwrap_err().to_string();
    assert!(e.contains("no/such/scene.json"), "{e}");
}

#[test]
fn an_animated_scene_with_cells_re_prunes_every_frame_and_a_static_one_does_not() {
    let scenes = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let spec = |name: &str| SceneSpec::File(scenes.join(name));
    let config = BenchConfig {
        scenes: vec![spec("animated.json"), spec("csg.json")],
        accels: vec![AccelKind::Naive, AccelKind::Cells],
        threads: vec![1],
        size: Some((16, 9)),
        warmup: 0,
        runs: 2,
        ..Default::default()
    };
    let r = run(&config, &mut |_| {}).unwrap();
    assert_eq!(r.cases.len(), 4);
    for c in &r.cases {
        let repruned = c.scene.contains("animated") && c.accel == "cells";
        assert_eq!(c.phases_ms.pruning > 0.0, repruned, "{} {}", c.scene, c.accel);
        // The re-pruning is part of each frame's time.
        assert!(c.frame_ms.max >= c.phases_ms.pruning, "{} {}", c.scene, c.accel);
    }
}
