//! Structured fuzzing of the whole pipeline: bytes → (through `arbitrary`)
//! a valid-but-extreme scene (see `raymarch_fuzz::scene_json`) → parse,
//! compile with every accelerator, render at 8×8 with few steps. Nothing
//! may panic, hang (libFuzzer's `-timeout`) or blow memory (`-rss_limit_mb`).
//!
//! Scenes whose distance query costs more than [`MAX_QUERY_COST`] node
//! evaluations are compiled but not rendered (see there).
//!
//! With `RAYMARCH_FUZZ_EXPORT=DIR` set, every input's scene is also written
//! to `DIR/<hash>.json`: that is how the corpus becomes the plain scene files
//! that `crates/raymarch/tests/fuzz_corpus.rs` replays (see docs/robustness.md).

#![no_main]

use arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use raymarch::accel::AccelKind;
use raymarch::render::{self, RenderOptions};

/// Most node evaluations one distance query may cost for the scene to be
/// rendered here. Costly scenes are legal (up to 4 000 000 nodes, nested
/// repetitions evaluating a child 4096 times per query) and merely slow, in
/// proportion to that cost; rendering them would only make libFuzzer report
/// slow inputs as hangs. They are still parsed and compiled.
const MAX_QUERY_COST: u64 = 2_000;

fn fnv1a(data: &[u8]) -> u64 {
    data.iter().fold(0xcbf2_9ce4_8422_2325u64, |h, &b| {
        (h ^ b as u64).wrapping_mul(0x0100_0000_01b3)
    })
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let Ok(text) = raymarch_fuzz::scene_json(&mut u) else {
        return;
    };
    if let Some(dir) = std::env::var_os("RAYMARCH_FUZZ_EXPORT") {
        let path = std::path::Path::new(&dir).join(format!("{:016x}.json", fnv1a(data)));
        std::fs::write(path, &text).expect("export the scene");
    }
    let Ok(scene) = raymarch::scene::parse(&text) else {
        return;
    };
    let opts = RenderOptions {
        threads: 1,
        aovs: true,
        ..RenderOptions::default()
    };
    for accel in [AccelKind::Naive, AccelKind::Bvh, AccelKind::Kdtree] {
        let sdf = scene.compile(accel);
        if sdf.query_cost() > MAX_QUERY_COST {
            return;
        }
        let (film, _) = render::render(&scene, &sdf, &scene.render, &opts).expect("renders");
        assert_eq!(film.color.len(), 64);
        // Colours may be anything (a million-unit emission is legal), but
        // the written image must be well-formed.
        assert_eq!(film.to_srgb8().len(), 3 * 64);
    }
});
