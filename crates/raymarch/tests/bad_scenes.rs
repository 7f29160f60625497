//! Every file in `tests/bad_scenes/` must be refused with the error written
//! beside its name in `tests/bad_scenes/expected.txt`.
//!
//! The table has one line per file: `name.json => the whole error message`.
//! Blank lines and lines starting with `#` are ignored. `...` in a message
//! stands for any text (so a message ending in `...` only has to start with
//! the text before the dots; one with `...` in the middle may hold a
//! machine's absolute path there). Every message must
//! name the line and column; a message with a JSON path must show it
//! exactly. Set `BAD_SCENES_PRINT=1` to print the actual table instead of
//! checking it (for writing new entries; review each one by hand).

use raymarch::scene::{self, SceneError};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_scenes")
}

fn table() -> BTreeMap<String, String> {
    let text = std::fs::read_to_string(dir().join("expected.txt")).unwrap();
    let mut out = BTreeMap::new();
    for (n, line) in text.lines().enumerate() {
        let line = line.trim_end();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (name, message) = line
            .split_once(" => ")
            .unwrap_or_else(|| panic!("expected.txt:{}: no ` => ` in {line:?}", n + 1));
        assert!(
            out.insert(name.to_string(), message.to_string()).is_none(),
            "expected.txt:{}: {name} is listed twice",
            n + 1
        );
    }
    out
}

fn files() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir())
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .filter(|n| n.ends_with(".json"))
        .collect();
    names.sort();
    names
}

/// Whether `message` is `expected`, with every `...` in it standing for any text.
fn matches(message: &str, expected: &str) -> bool {
    let parts: Vec<&str> = expected.split("...").collect();
    let (first, last) = (parts[0], parts[parts.len() - 1]);
    if parts.len() == 1 {
        return message == expected;
    }
    if !message.starts_with(first) || !message[first.len()..].ends_with(last) {
        return false;
    }
    let mut rest = &message[first.len()..message.len() - last.len()];
    for part in &parts[1..parts.len() - 1] {
        match rest.find(part) {
            Some(i) => rest = &rest[i + part.len()..],
            None => return false,
        }
    }
    true
}

#[test]
fn the_wildcard_matches_what_it_should() {
    assert!(matches("abc", "abc") && !matches("abcd", "abc"));
    assert!(matches("abcd", "ab...") && !matches("xbcd", "ab..."));
    assert!(matches("a /x/y b", "a ... b") && !matches("a /x/y c", "a ... b"));
    assert!(matches("a 1 b 2 c", "a ... b ... c") && !matches("a 1 c 2 b", "a ... b ... c"));
    assert!(!matches("ab", "ab...b"));
}

#[test]
fn every_bad_scene_is_refused_with_its_expected_error() {
    if std::env::var_os("BAD_SCENES_PRINT").is_some() {
        for name in files() {
            match scene::load(&dir().join(&name)) {
                Ok(_) => println!("{name} => (accepted!)"),
                Err(e) => println!("{name} => {e}"),
            }
        }
        return;
    }
    let table = table();
    let names = files();
    assert!(names.len() >= 25, "only {} bad scenes", names.len());
    let listed: Vec<&String> = table.keys().collect();
    assert_eq!(
        listed,
        names.iter().collect::<Vec<_>>(),
        "expected.txt and the .json files differ"
    );

    let mut failures = Vec::new();
    for (name, expected) in &table {
        let got = match scene::load(&dir().join(name)) {
            Ok(_) => {
                failures.push(format!("{name}: accepted, expected `{expected}`"));
                continue;
            }
            Err(e) => e,
        };
        assert!(!matches!(got, SceneError::Io { .. }), "{name}: {got}");
        let message = got.to_string();
        let matches = matches(&message, expected);
        if !matches {
            failures.push(format!("{name}:\n  expected `{expected}`\n  got      `{message}`"));
        }
        // Every message names the place.
        let (line, column) = got
            .line_col()
            .unwrap_or_else(|| panic!("{name}: no line and column in `{message}`"));
        assert!(
            message.starts_with(&format!("line {line}, column {column}: ")),
            "{name}: {message}"
        );
        if let Some(path) = got.path() {
            assert!(message.contains(&format!(": {path}: ")), "{name}: {message}");
        }
    }
    assert!(failures.is_empty(), "\n{}", failures.join("\n"));
}

#[test]
fn bad_scenes_fail_the_same_way_from_a_string() {
    for name in files() {
        let text = std::fs::read_to_string(dir().join(&name)).unwrap();
        // The same directory for the mesh paths.
        let from_text = scene::parse_in(&text, &dir()).map(|_| ()).map_err(|e| e.to_string());
        let from_file = scene::load(&dir().join(&name)).map(|_| ()).map_err(|e| e.to_string());
        assert_eq!(from_text, from_file, "{name}");
    }
}
