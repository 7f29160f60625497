//! One frame: the animation's clock, the render settings, the image
//! shown (colour or step heatmap) with its overlay, the automation's
//! screenshots and F12.

use super::App;
use crate::overlay::{self, Rgba};
use crate::ViewError;
use raymarch::field::CompiledSdf;
use raymarch::op;
use raymarch::render::film::write_atomic;
use raymarch::render::frames::frame_path;
use raymarch::render::shade::to_srgb8;
use raymarch::render::{Film, RenderSettings};
use std::path::{Path, PathBuf};
use std::time::Instant;
use winit::event_loop::ActiveEventLoop;

/// Steps shown as the hottest colour of the heatmap (at most).
const HEAT_MAX: u32 = 100;

fn on(b: bool) -> &'static str {
    if b {
        "on"
    } else {
        "off"
    }
}

/// The number of shapes in a compiled scene (primitives and meshes).
fn objects(sdf: &CompiledSdf) -> usize {
    sdf.nodes.iter().filter(|n| op::is_leaf(n.op)).count()
}

impl App {
    pub(super) fn redraw(&mut self, el: &ActiveEventLoop) {
        let now = Instant::now();
        let dt = self.last_frame.map(|t| (now - t).as_secs_f64()).unwrap_or(0.0);
        self.last_frame = Some(now);
        self.started.get_or_insert(now);
        if self.playing && self.sdf.is_animated() && dt > 0.0 {
            self.time += dt.min(0.25) as f32;
            self.sdf.set_time(self.time);
            self.dirty = true;
        }
        self.fly(dt.min(0.25) as f32);
        let r = if self.is_gpu() {
            self.gpu_frame()
        } else {
            self.cpu_frame()
        };
        if let Err(e) = r {
            return self.fail(el, e);
        }
        if dt > 0.0 {
            self.times.push(now, dt);
        } else {
            self.times.push(now, self.render_seconds);
        }
        self.frames += 1;
        if let (Some(k), Some(pattern)) = (self.pending_shot, self.opts.reload_screenshots.clone()) {
            self.pending_shot = None;
            let p = match frame_path(&pattern, k) {
                Ok(p) => PathBuf::from(p),
                Err(e) => return self.fail(el, ViewError::Options(e)),
            };
            if let Err(e) = self.screenshot(&p) {
                return self.fail(el, e);
            }
            eprintln!("wrote {} (load {k})", p.display());
            if self.opts.exit_after_load == Some(k) {
                return el.exit();
            }
        }
        if self.opts.frames.is_some_and(|n| self.frames >= n) {
            if let Some(p) = self.opts.screenshot.clone() {
                if let Err(e) = self.screenshot(&p) {
                    return self.fail(el, e);
                }
            }
            el.exit();
        }
    }

    pub(super) fn settings(&self, width: u32, height: u32, full: bool) -> RenderSettings {
        RenderSettings {
            width,
            height,
            shadows: self.shadows,
            ao: self.ao,
            time: self.time,
            samples: if full { self.scene.render.samples } else { 1 },
            accel: self.sdf.accels.kind,
            ..self.scene.render
        }
    }

    pub(super) fn overlay_lines(&self, rw: u32, rh: u32) -> Vec<(String, Rgba)> {
        let (w, h) = self.size();
        let mut lines = Vec::new();
        let fps = match self.times.median() {
            Some(m) if m > 0.0 => format!(
                "{:.1} fps  {:.1} ms/frame (median of 1 s)  render {:.1} ms",
                1.0 / m,
                m * 1e3,
                self.render_seconds * 1e3
            ),
            _ => "-- fps".into(),
        };
        lines.push((fps, overlay::TEXT));
        lines.push((
            format!(
                "{w}x{h} (render {rw}x{rh})  {}  accel {}  {} objects",
                self.backend_name(),
                self.sdf.accels.kind,
                objects(&self.sdf)
            ),
            overlay::TEXT,
        ));
        let anim = if self.sdf.is_animated() {
            if self.playing {
                " playing"
            } else {
                " paused"
            }
        } else {
            ""
        };
        lines.push((
            format!(
                "t {:.2} s{anim}  shadows {}  ao {}  view {}",
                self.time,
                on(self.shadows),
                on(self.ao),
                if self.heat {
                    format!("steps 0..{}", HEAT_MAX.min(self.scene.render.max_steps))
                } else {
                    "color".into()
                }
            ),
            overlay::TEXT,
        ));
        if let Some(n) = &self.note {
            lines.push((n.clone(), overlay::NOTE));
        }
        if let Some(e) = &self.error {
            lines.push((
                format!("reload failed, showing the last good scene: {e}"),
                overlay::ERROR,
            ));
        }
        lines
    }

    pub(super) fn overlay_for(&self, width: u32, height: u32, rw: u32, rh: u32) -> Option<overlay::Overlay> {
        self.overlay.then(|| {
            let scale = if width >= 1600 { 2 } else { 1 };
            overlay::draw(&self.overlay_lines(rw, rh), width as usize, height as usize, scale)
        })
    }

    pub(super) fn heat_max(&self) -> u32 {
        HEAT_MAX.min(self.scene.render.max_steps).max(1)
    }

    /// The RGB8 image of `film` shown at `width` × `height` (nearest pixel).
    pub(super) fn image(&self, film: &Film, width: u32, height: u32) -> Vec<u8> {
        let mut out = Vec::with_capacity(width as usize * height as usize * 3);
        let max = self.heat_max() as f32;
        for y in 0..height {
            let sy = (y as u64 * film.height as u64 / height as u64) as usize;
            for x in 0..width {
                let sx = (x as u64 * film.width as u64 / width as u64) as usize;
                let i = sy * film.width as usize + sx;
                let px = if self.heat {
                    overlay::heat(film.steps[i] as f32 / max)
                } else {
                    to_srgb8(film.color[i])
                };
                out.extend_from_slice(&px);
            }
        }
        out
    }

    /// Writes what the window shows (at full resolution) to `path`, atomically.
    pub(super) fn screenshot(&mut self, path: &Path) -> Result<(), ViewError> {
        let film = self.shown_film()?;
        let (fw, fh) = (film.width, film.height);
        let mut rgb = self.image(&film, fw, fh);
        if let Some(o) = self.overlay_for(fw, fh, fw, fh) {
            o.blend_onto(&mut rgb);
        }
        let img = image::RgbImage::from_raw(fw, fh, rgb).ok_or_else(|| ViewError::Frame("bad image size".into()))?;
        write_atomic(path, |tmp| Ok(img.save_with_format(tmp, image::ImageFormat::Png)?))
            .map_err(|e| ViewError::Frame(e.to_string()))
    }

    /// F12: the next free `screenshot-NNNN.png` in the current directory.
    pub(super) fn f12(&mut self) {
        let path = (1..10_000)
            .map(|i| PathBuf::from(format!("screenshot-{i:04}.png")))
            .find(|p| !p.exists())
            .unwrap_or_else(|| PathBuf::from("screenshot.png"));
        match self.screenshot(&path) {
            Ok(()) => {
                eprintln!("wrote {}", path.display());
                self.note = Some(format!("wrote {}", path.display()));
            }
            Err(e) => {
                eprintln!("screenshot failed: {e}");
                self.note = Some(format!("screenshot failed: {e}"));
            }
        }
    }
}
