//! Replays the committed fuzz corpora and the crash regressions as ordinary
//! tests: CI replays, it does not fuzz (docs/robustness.md says how to fuzz).
//!
//! - `fuzz/corpus/scene_parse/` (minimized corpus of the `scene_parse`
//!   target) and `fuzz/regressions/scene_parse/` (every input that once
//!   crashed it): each file through `scene::parse`, with the target's checks.
//! - `fuzz/corpus/scene_render/`: the raw inputs of the `scene_render`
//!   target, through `scene::parse` too (they are bytes for `arbitrary`,
//!   so almost all are refused, which must not panic either).
//! - `fuzz/regressions/scene_render/`: the scenes the `scene_render` target
//!   generated from its minimized corpus (those that load) and from every
//!   crash or slow input (exported with `RAYMARCH_FUZZ_EXPORT`), each parsed,
//!   compiled with every accelerator and rendered at 8×8, as the target does.

use raymarch::accel::AccelKind;
use raymarch::render::{self, RenderOptions};
use raymarch::scene::{self, SceneError};
use std::path::{Path, PathBuf};

fn fuzz_dir(sub: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../fuzz").join(sub)
}

fn files(sub: &str) -> Vec<PathBuf> {
    let dir = fuzz_dir(sub);
    let mut v: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
        .map(|e| e.unwrap().path())
        .filter(|p| p.is_file() && !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    v.sort();
    v
}

/// What the `scene_parse` target checks for one input.
fn replay_parse(path: &Path) -> bool {
    let data = std::fs::read(path).unwrap();
    let Ok(text) = std::str::from_utf8(&data) else {
        return false;
    };
    let name = path.display();
    match scene::parse(text) {
        Ok(s) => {
            for accel in [AccelKind::Bvh, AccelKind::Kdtree] {
                s.compile(accel)
                    .unwrap_or_else(|e| panic!("{name}: loads but does not compile: {e}"));
            }
            true
        }
        Err(e) => {
            let message = e.to_string();
            if !matches!(e, SceneError::TooLarge { .. } | SceneError::Io { .. }) {
                let (line, column) = e
                    .line_col()
                    .unwrap_or_else(|| panic!("{name}: no line and column: {message}"));
                assert!(line >= 1 && column >= 1, "{name}: {message}");
                assert!(line <= text.split('\n').count(), "{name}: past the end: {message}");
                assert!(
                    message.starts_with(&format!("line {line}, column {column}: ")),
                    "{name}: {message}"
                );
            }
            false
        }
    }
}

#[test]
fn the_scene_parse_corpus_and_its_crashes_replay() {
    let corpus = files("corpus/scene_parse");
    assert!(corpus.len() >= 50, "only {} corpus files", corpus.len());
    let loaded = corpus.iter().filter(|p| replay_parse(p)).count();
    // The corpus holds the reference scenes: some inputs must load.
    assert!(loaded >= 3, "only {loaded} of {} corpus files load", corpus.len());
    for p in files("regressions/scene_parse") {
        replay_parse(&p);
    }
}

#[test]
fn the_scene_render_corpus_parses_without_panicking() {
    let corpus = files("corpus/scene_render");
    assert!(corpus.len() >= 50, "only {} corpus files", corpus.len());
    for p in &corpus {
        replay_parse(p);
    }
}

/// As in the `scene_render` target: scenes whose distance query costs more
/// node evaluations than this are compiled but not rendered (they are legal
/// and only slow, in proportion).
const MAX_QUERY_COST: u64 = 2_000;

/// Node evaluations of one distance query, at most: every node once, times
/// the cells of the repetitions above it.
fn query_cost(sdf: &raymarch::compile::CompiledSdf, i: u32, cells: u64) -> u64 {
    let n = &sdf.nodes[i as usize];
    let cells = if n.op == raymarch::compile::op::REPEAT {
        let repeated = (0..3).filter(|&a| n.params[a] > 0.0 && n.params[3 + a] != 1.0).count();
        cells.saturating_mul(1 << repeated)
    } else {
        cells
    };
    sdf.children(n)
        .iter()
        .fold(cells, |sum, &c| sum.saturating_add(query_cost(sdf, c, cells)))
}

#[test]
fn the_scenes_of_the_scene_render_corpus_and_its_crashes_render() {
    let scenes = files("regressions/scene_render");
    assert!(scenes.len() >= 50, "only {} exported scenes", scenes.len());
    let opts = RenderOptions {
        threads: 1,
        aovs: true,
        ..RenderOptions::default()
    };
    let mut rendered = 0;
    for p in &scenes {
        let text = std::fs::read_to_string(p).unwrap();
        let name = p.display();
        let Ok(s) = scene::parse(&text) else {
            continue;
        };
        for accel in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Kdtree] {
            let sdf = s
                .compile(accel)
                .unwrap_or_else(|e| panic!("{name}: loads but does not compile: {e}"));
            if query_cost(&sdf, sdf.root, 1) > MAX_QUERY_COST {
                continue;
            }
            let (film, _) = render::render(&s, &sdf, &s.render, &opts).unwrap_or_else(|e| panic!("{name}: {e}"));
            assert_eq!(
                film.to_srgb8().len(),
                3 * s.render.width as usize * s.render.height as usize
            );
        }
        rendered += 1;
    }
    assert!(
        rendered >= 10,
        "only {rendered} of {} exported scenes render",
        scenes.len()
    );
}
