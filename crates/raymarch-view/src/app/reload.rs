//! The scene: loading it, compiling it for the renderer, and reading it
//! again when the file changes (a broken file keeps the last good scene).

use super::{App, Renderer};
use raymarch::scene::{self, Scene};
use std::path::Path;

pub(super) fn load(path: Option<&Path>) -> Result<(Scene, Option<String>), String> {
    match path {
        None => scene::parse(raymarch::scenes::SHOWCASE)
            .map(|s| (s, None))
            .map_err(|e| format!("built-in showcase: {e}")),
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| format!("{}: {e}", p.display()))?;
            let s = scene::parse_in(&text, p.parent().unwrap_or(Path::new("")))
                .map_err(|e| format!("{}: {e}", p.display()))?;
            Ok((s, Some(text)))
        }
    }
}

impl App {
    pub(super) fn recompile(&mut self) -> Result<(), String> {
        let accel = self.effective_accel();
        self.note = (accel != self.accel).then(|| {
            format!(
                "{} is not supported by the GPU backend: rendering with {accel}",
                self.accel
            )
        });
        if let Some(n) = &self.note {
            eprintln!("note: {n}");
        }
        let mut sdf = self.scene.compile(accel);
        sdf.set_time(self.time);
        self.sdf = sdf;
        if let Some(Renderer::Gpu(g)) = &mut self.renderer {
            g.uploaded = None;
        }
        self.dirty = true;
        Ok(())
    }

    /// Reads the scene file again (after a change): a good file replaces
    /// the scene, a broken one keeps it and shows the error.
    pub(super) fn reload(&mut self) {
        let Some(path) = self.path.clone() else { return };
        let text = std::fs::read_to_string(&path);
        if let Ok(t) = &text {
            if self.last_text.as_ref() == Some(t) {
                return;
            }
            self.last_text = Some(t.clone());
        }
        self.load += 1;
        let result = text.map_err(|e| format!("{}: {e}", path.display())).and_then(|t| {
            scene::parse_in(&t, path.parent().unwrap_or(Path::new(""))).map_err(|e| format!("{}: {e}", path.display()))
        });
        match result {
            Ok(new) => {
                let old = std::mem::replace(&mut self.scene, new);
                // The user's camera stays unless the file's camera changed.
                if self.scene.camera == self.file_camera {
                    self.scene.camera = old.camera;
                } else {
                    self.file_camera = self.scene.camera;
                }
                if self.scene.render.shadows != old.render.shadows {
                    self.shadows = self.scene.render.shadows;
                }
                if self.scene.render.ao != old.render.ao {
                    self.ao = self.scene.render.ao;
                }
                match self.recompile() {
                    Ok(()) => {
                        self.error = None;
                        for w in self.scene.warnings() {
                            eprintln!("warning: {w}");
                        }
                        eprintln!("reloaded {} (load {})", path.display(), self.load);
                    }
                    Err(e) => {
                        // Compiling failed: go back to the previous scene.
                        let camera = self.scene.camera;
                        self.scene = old;
                        self.scene.camera = camera;
                        let _ = self.recompile();
                        eprintln!("reload failed (load {}): {e}", self.load);
                        self.error = Some(e);
                    }
                }
            }
            Err(e) => {
                eprintln!("reload failed (load {}): {e}", self.load);
                self.error = Some(e);
            }
        }
        self.dirty = true;
        if self.opts.reload_screenshots.is_some() {
            self.pending_shot = Some(self.load);
        }
    }
}
