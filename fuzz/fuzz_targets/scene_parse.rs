//! Arbitrary bytes into the scene parser: `raymarch::scene::parse` must
//! never panic, overflow the stack or hang, and every error about the
//! content must name its line and column.
//!
//! Run: `cargo +nightly fuzz run scene_parse fuzz/corpus/scene_parse -- -dict=fuzz/scene.dict`
//! (see docs/robustness.md).

#![no_main]

use libfuzzer_sys::fuzz_target;
use raymarch::scene::{self, SceneError};

fuzz_target!(|data: &[u8]| {
    // `load` turns bytes that are not UTF-8 into an error before parsing;
    // the parser itself takes text.
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    match scene::parse(text) {
        Ok(s) => {
            // A scene that loads also compiles with every accelerator.
            for accel in [raymarch::accel::AccelKind::Bvh, raymarch::accel::AccelKind::Kdtree] {
                s.compile(accel);
            }
        }
        Err(e) => {
            let message = e.to_string();
            if !matches!(e, SceneError::TooLarge { .. } | SceneError::Io { .. }) {
                let (line, column) = e.line_col().unwrap_or_else(|| panic!("no line and column: {message}"));
                assert!(line >= 1 && column >= 1, "{message}");
                assert!(line <= text.split('\n').count(), "past the end: {message}");
                assert!(
                    message.starts_with(&format!("line {line}, column {column}: ")),
                    "{message}"
                );
            }
        }
    }
});
