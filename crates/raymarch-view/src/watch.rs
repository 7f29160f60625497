//! Hot reload: a `notify` watcher on the scene file's directory (editors
//! often replace a file by renaming another onto it), calling back on any
//! change to the file.

use notify::{RecursiveMode, Watcher};
use std::path::{Path, PathBuf};

/// Watches `file`; `changed` is called from the watcher's thread on every
/// event that names it. Dropping the returned watcher stops it.
pub fn watch(file: &Path, changed: impl Fn() + Send + 'static) -> notify::Result<notify::RecommendedWatcher> {
    let name = file.file_name().map(|n| n.to_os_string());
    let dir: PathBuf = match file.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut w = notify::recommended_watcher(move |ev: notify::Result<notify::Event>| {
        let Ok(ev) = ev else { return };
        if matches!(ev.kind, notify::EventKind::Access(_)) {
            return;
        }
        if ev.paths.iter().any(|p| p.file_name().map(|n| n.to_os_string()) == name) {
            changed();
        }
    })?;
    w.watch(&dir, RecursiveMode::NonRecursive)?;
    Ok(w)
}
