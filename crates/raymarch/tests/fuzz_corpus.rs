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
//! - `fuzz/corpus/mesh_load/` (minimized corpus of the `mesh_load` target,
//!   with its seeds) and `fuzz/regressions/mesh_load/` (every input that
//!   once crashed it): each file through the OBJ and the glTF loader, with
//!   the target's checks on the meshes that load.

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
                s.compile(accel);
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
            let sdf = s.compile(accel);
            if sdf.query_cost() > MAX_QUERY_COST {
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

/// The limits the `mesh_load` target loads under.
const MESH_LIMITS: raymarch::mesh::MeshLimits = raymarch::mesh::MeshLimits {
    triangles: 100_000,
    vertices: 300_000,
    file_bytes: 1 << 20,
};

/// What the `mesh_load` target checks for one input; the number of
/// loaders (OBJ, glTF) that accepted it.
fn replay_mesh(path: &Path) -> usize {
    use raymarch::glam::Vec3;
    use raymarch::mesh::TriMesh;
    let data = std::fs::read(path).unwrap();
    let name = path.display();
    let mut loaded = 0;
    for r in [
        TriMesh::from_obj_bytes(&data, "fuzz.obj", &MESH_LIMITS),
        TriMesh::from_gltf_bytes(&data, "fuzz.gltf", &MESH_LIMITS),
    ] {
        let m = match r {
            Ok(m) => m,
            Err(e) => {
                let s = e.to_string();
                assert!(!s.is_empty() && s.len() < 1024, "{name}: {s}");
                continue;
            }
        };
        loaded += 1;
        let b = m.bounds();
        assert!(b.min.is_finite() && b.max.is_finite(), "{name}: {b:?}");
        let size = (b.max - b.min).max_element();
        let c = (b.min + b.max) * 0.5;
        for p in [c, b.min, b.max, c + Vec3::new(-2.0, 1.5, 3.0) * (size + 1.0)] {
            let fast = m.closest(p).dist2.sqrt();
            let slow = m.closest_brute(p).dist2.sqrt();
            let d = m.distance(p);
            assert!(
                d.is_finite() && (d.abs() - fast).abs() <= 1e-6 * (1.0 + fast),
                "{name} at {p}: {d}"
            );
            let tol = 1e-4 * (slow + size + p.abs().max_element()) + 1e-6;
            assert!((fast - slow).abs() <= tol, "{name} at {p}: bvh {fast}, brute {slow}");
        }
    }
    loaded
}

#[test]
fn the_mesh_load_corpus_and_its_crashes_replay() {
    let corpus = files("corpus/mesh_load");
    assert!(corpus.len() >= 50, "only {} corpus files", corpus.len());
    let loaded: usize = corpus.iter().map(|p| replay_mesh(p)).sum();
    // The seeds (tetrahedra, cubes, a piece of spot, OBJ, glTF and GLB) load.
    let seeds = corpus
        .iter()
        .filter(|p| p.file_name().unwrap().to_string_lossy().starts_with("seed-"))
        .count();
    assert!(seeds >= 10, "only {seeds} seeds");
    assert!(loaded >= seeds, "only {loaded} of {} corpus files load", corpus.len());
    let crashes = files("regressions/mesh_load");
    assert!(crashes.len() >= 2, "only {} mesh regressions", crashes.len());
    for p in &crashes {
        replay_mesh(p);
    }
}

#[test]
fn every_mesh_seed_loads_with_its_own_loader() {
    for p in files("corpus/mesh_load") {
        let file = p.file_name().unwrap().to_string_lossy().into_owned();
        let Some(stem) = file.strip_prefix("seed-") else {
            continue;
        };
        let data = std::fs::read(&p).unwrap();
        let limits = raymarch::mesh::MeshLimits::default();
        let r = if stem.ends_with(".obj") {
            raymarch::mesh::TriMesh::from_obj_bytes(&data, stem, &limits)
        } else {
            raymarch::mesh::TriMesh::from_gltf_bytes(&data, stem, &limits)
        };
        let m = r.unwrap_or_else(|e| panic!("{file}: {e}"));
        assert!(m.triangle_count() >= 2, "{file}");
    }
}
