//! Files a scene refers to (its meshes, and their glTF buffers) must stay
//! inside the scene file's directory unless the caller allows otherwise
//! ([`crate::scene::LoadOptions::allow_outside_paths`], the CLI's
//! `--allow-outside-paths`): a scene from elsewhere must not read
//! `/etc/passwd` or `../../secret.obj` and show it.
//!
//! A path is refused when it is absolute, when it climbs out with `..`
//! (checked on the text, so even for a file that does not exist), or when
//! the file exists and its canonical path (every symbolic link resolved)
//! is not inside the canonical root directory.

use std::path::{Component, Path, PathBuf};

/// Why a path is refused.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Escape {
    /// The path is absolute.
    Absolute,
    /// The path climbs out of the root with `..`.
    Parent,
    /// The file exists outside the root (through a symbolic link): its
    /// canonical path, and the root's.
    Outside {
        /// Where the file really is.
        target: PathBuf,
        /// The canonical root directory.
        root: PathBuf,
    },
}

/// The advice every refusal ends with.
pub const ALLOW_HINT: &str = "--allow-outside-paths (LoadOptions::allow_outside_paths) allows it";

impl Escape {
    /// The message for `path`, naming the option that allows it.
    pub fn message(&self, path: &str) -> String {
        match self {
            Escape::Absolute => {
                format!("`{path}` is an absolute path, but files must be relative to the scene's directory and inside it; {ALLOW_HINT}")
            }
            Escape::Parent => format!("`{path}` leads out of the scene's directory; {ALLOW_HINT}"),
            Escape::Outside { target, root } => format!(
                "`{path}` resolves to {}, outside the scene's directory {} (through a symbolic link); {ALLOW_HINT}",
                target.display(),
                root.display()
            ),
        }
    }
}

/// Resolves `rel`, a path relative to `dir`, itself a directory relative to
/// `root` (empty for the root), and checks that it stays inside `root`.
/// Returns `root/dir/rel`, not canonicalized (a file that does not exist is
/// returned as it is, for the caller's read to report).
pub fn resolve(root: &Path, dir: &Path, rel: &str) -> Result<PathBuf, Escape> {
    let r = Path::new(rel);
    if r.is_absolute() || r.has_root() || matches!(r.components().next(), Some(Component::Prefix(_))) {
        return Err(Escape::Absolute);
    }
    let mut depth = 0usize;
    for c in dir.components().chain(r.components()) {
        match c {
            Component::Normal(_) => depth += 1,
            Component::ParentDir => depth = depth.checked_sub(1).ok_or(Escape::Parent)?,
            Component::CurDir => {}
            Component::RootDir | Component::Prefix(_) => return Err(Escape::Absolute),
        }
    }
    let full = root.join(dir).join(r);
    let here = if root.as_os_str().is_empty() {
        Path::new(".")
    } else {
        root
    };
    if let (Ok(target), Ok(root)) = (here.join(dir).join(r).canonicalize(), here.canonicalize()) {
        if !target.starts_with(&root) {
            return Err(Escape::Outside { target, root });
        }
    }
    Ok(full)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_inside_pass_and_escapes_are_refused() {
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        std::fs::create_dir(r.join("models")).unwrap();
        std::fs::write(r.join("models/a.obj"), "").unwrap();
        let empty = Path::new("");
        assert_eq!(resolve(r, empty, "models/a.obj"), Ok(r.join("models/a.obj")));
        assert_eq!(resolve(r, empty, "./models/../models/a.obj").map(|_| ()), Ok(()));
        assert_eq!(resolve(r, empty, "missing.obj"), Ok(r.join("missing.obj")));
        assert_eq!(resolve(r, Path::new("models"), "../x.bin").map(|_| ()), Ok(()));
        assert_eq!(resolve(r, empty, "../x.obj"), Err(Escape::Parent));
        assert_eq!(resolve(r, empty, "models/../../x.obj"), Err(Escape::Parent));
        assert_eq!(resolve(r, Path::new("models"), "../../x.bin"), Err(Escape::Parent));
        assert_eq!(resolve(r, empty, "/etc/passwd"), Err(Escape::Absolute));
        let m = Escape::Parent.message("../x.obj");
        assert!(m.contains("--allow-outside-paths") && m.contains("`../x.obj`"), "{m}");
    }

    #[cfg(unix)]
    #[test]
    fn symbolic_links_out_of_the_root_are_refused() {
        let outside = tempfile::tempdir().unwrap();
        std::fs::write(outside.path().join("secret.obj"), "").unwrap();
        let root = tempfile::tempdir().unwrap();
        let r = root.path();
        std::os::unix::fs::symlink(outside.path().join("secret.obj"), r.join("link.obj")).unwrap();
        std::os::unix::fs::symlink(outside.path(), r.join("dir")).unwrap();
        std::fs::write(r.join("inside.obj"), "").unwrap();
        std::os::unix::fs::symlink(r.join("inside.obj"), r.join("good.obj")).unwrap();
        let empty = Path::new("");
        for rel in ["link.obj", "dir/secret.obj"] {
            match resolve(r, empty, rel) {
                Err(Escape::Outside { target, .. }) => {
                    assert_eq!(target, outside.path().join("secret.obj").canonicalize().unwrap())
                }
                other => panic!("{rel}: {other:?}"),
            }
        }
        // A link that stays inside is fine.
        assert_eq!(resolve(r, empty, "good.obj"), Ok(r.join("good.obj")));
    }
}
