//! The window, its event loop (winit's `ApplicationHandler`) and the two
//! ways of drawing frames: the GPU into a wgpu surface, or the CPU with
//! progressive refinement into a softbuffer.

use crate::controls;
use crate::overlay::{self, FrameTimes, Rgba};
use crate::{watch, BackendKind, ViewError, ViewOptions};
use glam::Vec3;
use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::op;
use raymarch::render::film::write_atomic;
use raymarch::render::frames::{frame_path, has_pattern};
use raymarch::render::shade::to_srgb8;
use raymarch::render::{self, Camera, Film, RenderOptions, RenderSettings};
use raymarch::scene::{self, Scene};
use raymarch_gpu::session::check_output_dir;
use raymarch_gpu::{choose_backend, Auto, AutoNotice, GpuOptions, GpuRenderer, GpuScene, PresentMode, Presenter};
use std::collections::HashSet;
use std::num::NonZeroU32;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::{ElementState, MouseButton, MouseScrollDelta, WindowEvent};
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
use winit::keyboard::{KeyCode, PhysicalKey};
use winit::window::{Window, WindowId};

/// Events from other threads.
#[derive(Debug)]
enum UserEvent {
    /// The scene file changed on disk.
    FileChanged,
}

/// Quiet time after a change of the file before it is read (an editor's
/// save can be several events).
const DEBOUNCE: Duration = Duration::from_millis(40);

/// Steps shown as the hottest colour of the heatmap (at most).
const HEAT_MAX: u32 = 100;

struct Cpu {
    _context: softbuffer::Context<Arc<Window>>,
    surface: softbuffer::Surface<Arc<Window>, Arc<Window>>,
    /// The last film and the divisor of the window size it was rendered at.
    film: Option<(Film, u32)>,
}

struct Gpu {
    gpu: GpuRenderer,
    presenter: Presenter,
    uploaded: Option<GpuScene>,
}

enum Renderer {
    Cpu(Box<Cpu>),
    Gpu(Box<Gpu>),
}

#[derive(Default)]
struct Input {
    left: bool,
    right: bool,
    cursor: Option<(f64, f64)>,
    held: HashSet<KeyCode>,
    shift: bool,
}

struct App {
    opts: ViewOptions,
    path: Option<PathBuf>,
    /// The last good scene; its camera is the viewer's current camera.
    scene: Scene,
    /// The camera of the scene file (R resets to it).
    file_camera: Camera,
    sdf: CompiledSdf,
    last_text: Option<String>,
    accel: AccelKind,
    shadows: bool,
    ao: bool,
    heat: bool,
    overlay: bool,
    time: f32,
    playing: bool,
    automated: bool,
    window: Option<Arc<Window>>,
    renderer: Option<Renderer>,
    input: Input,
    times: FrameTimes,
    render_seconds: f64,
    last_frame: Option<Instant>,
    started: Option<Instant>,
    frames: u64,
    error: Option<String>,
    note: Option<String>,
    load: u32,
    pending_shot: Option<u32>,
    reload_at: Option<Instant>,
    dirty: bool,
    result: Result<(), ViewError>,
    _watcher: Option<notify::RecommendedWatcher>,
}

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

fn load(path: Option<&Path>) -> Result<(Scene, Option<String>), String> {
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

pub(crate) fn run(opts: ViewOptions) -> Result<(), ViewError> {
    if opts.frames == Some(0) {
        return Err(ViewError::Options("--frames must be at least 1".into()));
    }
    if opts.screenshot.is_some() && opts.frames.is_none() {
        return Err(ViewError::Options(
            "--screenshot needs --frames (the frame to write)".into(),
        ));
    }
    if let Some(p) = &opts.reload_screenshots {
        if !has_pattern(p) {
            return Err(ViewError::Options(format!(
                "--reload-screenshots {p}: the pattern needs a load number such as %d or %04d"
            )));
        }
    }
    if opts.exit_after_load.is_some() && opts.reload_screenshots.is_none() {
        return Err(ViewError::Options(
            "--exit-after-load needs --reload-screenshots".into(),
        ));
    }
    for (name, v) in [("--width", opts.width), ("--height", opts.height)] {
        if v.is_some_and(|v| v == 0 || v > render::settings::MAX_SIDE) {
            return Err(ViewError::Options(format!(
                "{name} must be in 1..={}, got {}",
                render::settings::MAX_SIDE,
                v.unwrap_or(0)
            )));
        }
    }
    if !(1..=16).contains(&opts.cpu_scale) {
        return Err(ViewError::Options(format!(
            "--cpu-scale must be in 1..=16, got {}",
            opts.cpu_scale
        )));
    }
    if opts.time.is_some_and(|t| !t.is_finite()) {
        return Err(ViewError::Options("--time must be finite".into()));
    }
    for p in opts
        .screenshot
        .iter()
        .map(PathBuf::as_path)
        .chain(opts.reload_screenshots.iter().map(Path::new))
    {
        check_output_dir(p).map_err(ViewError::Options)?;
    }
    let (scene, text) = load(opts.scene.as_deref()).map_err(ViewError::Scene)?;
    for w in scene.warnings() {
        eprintln!("warning: {w}");
    }
    let accel = opts.accel.unwrap_or(scene.render.accel);
    let sdf = scene
        .compile(accel)
        .map_err(|e| ViewError::Scene(format!("root.{e}")))?;
    let event_loop = EventLoop::<UserEvent>::with_user_event()
        .build()
        .map_err(|e| ViewError::Window(e.to_string()))?;
    let watcher = match &opts.scene {
        Some(p) => {
            let proxy = event_loop.create_proxy();
            match watch::watch(p, move || {
                let _ = proxy.send_event(UserEvent::FileChanged);
            }) {
                Ok(w) => Some(w),
                Err(e) => {
                    eprintln!("warning: cannot watch {} for changes: {e}", p.display());
                    None
                }
            }
        }
        None => None,
    };
    let automated = opts.frames.is_some() || opts.reload_screenshots.is_some();
    let time = opts.time.unwrap_or(scene.render.time);
    let mut app = App {
        path: opts.scene.clone(),
        file_camera: scene.camera,
        shadows: scene.render.shadows,
        ao: scene.render.ao,
        heat: false,
        overlay: opts.overlay,
        time,
        // Automation renders one instant, so that frames are reproducible.
        playing: !opts.paused && !automated,
        automated,
        accel,
        scene,
        sdf,
        last_text: text,
        window: None,
        renderer: None,
        input: Input::default(),
        times: FrameTimes::default(),
        render_seconds: 0.0,
        last_frame: None,
        started: None,
        frames: 0,
        error: None,
        note: None,
        load: 0,
        pending_shot: opts.reload_screenshots.as_ref().map(|_| 0),
        reload_at: None,
        dirty: true,
        result: Ok(()),
        _watcher: watcher,
        opts,
    };
    app.sdf.set_time(app.time);
    event_loop
        .run_app(&mut app)
        .map_err(|e| ViewError::Window(e.to_string()))?;
    if app.result.is_ok() && app.frames > 0 {
        if let Some(s) = app.started {
            let secs = s.elapsed().as_secs_f64();
            eprintln!(
                "raymarch view: {} frames in {secs:.2} s ({:.1} fps mean), {}",
                app.frames,
                app.frames as f64 / secs.max(1e-9),
                app.backend_name()
            );
        }
    }
    app.result
}

impl App {
    fn fail(&mut self, el: &ActiveEventLoop, e: ViewError) {
        if self.result.is_ok() {
            self.result = Err(e);
        }
        el.exit();
    }

    fn size(&self) -> (u32, u32) {
        let s = self
            .window
            .as_ref()
            .map(|w| w.inner_size())
            .unwrap_or(PhysicalSize::new(1, 1));
        (s.width.max(1), s.height.max(1))
    }

    fn is_gpu(&self) -> bool {
        matches!(self.renderer, Some(Renderer::Gpu(_)))
    }

    fn backend_name(&self) -> String {
        match &self.renderer {
            Some(Renderer::Gpu(g)) => format!("gpu {}", g.gpu.adapter_info()),
            Some(Renderer::Cpu(_)) => "cpu".into(),
            None => "none".into(),
        }
    }

    /// The accelerator the renderer can use: the GPU has no kdtree.
    fn effective_accel(&self) -> AccelKind {
        if self.is_gpu() && self.accel == AccelKind::Kdtree {
            AccelKind::Bvh
        } else {
            self.accel
        }
    }

    fn recompile(&mut self) -> Result<(), String> {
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
        let mut sdf = self.scene.compile(accel).map_err(|e| format!("root.{e}"))?;
        sdf.set_time(self.time);
        self.sdf = sdf;
        if let Some(Renderer::Gpu(g)) = &mut self.renderer {
            g.uploaded = None;
        }
        self.dirty = true;
        Ok(())
    }

    fn settings(&self, width: u32, height: u32, full: bool) -> RenderSettings {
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

    /// Reads the scene file again (after a change): a good file replaces
    /// the scene, a broken one keeps it and shows the error.
    fn reload(&mut self) {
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

    fn overlay_lines(&self, rw: u32, rh: u32) -> Vec<(String, Rgba)> {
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

    fn overlay_for(&self, width: u32, height: u32, rw: u32, rh: u32) -> Option<overlay::Overlay> {
        self.overlay.then(|| {
            let scale = if width >= 1600 { 2 } else { 1 };
            overlay::draw(&self.overlay_lines(rw, rh), width as usize, height as usize, scale)
        })
    }

    fn heat_max(&self) -> u32 {
        HEAT_MAX.min(self.scene.render.max_steps).max(1)
    }

    /// The RGB8 image of `film` shown at `width` × `height` (nearest pixel).
    fn image(&self, film: &Film, width: u32, height: u32) -> Vec<u8> {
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

    fn cpu_render(&mut self, width: u32, height: u32, div: u32) -> Result<Film, ViewError> {
        let (rw, rh) = (width.div_ceil(div), height.div_ceil(div));
        let settings = self.settings(rw, rh, div == 1);
        let opts = RenderOptions {
            aovs: self.heat,
            ..Default::default()
        };
        let start = Instant::now();
        let (film, _) =
            render::render(&self.scene, &self.sdf, &settings, &opts).map_err(|e| ViewError::Frame(e.to_string()))?;
        self.render_seconds = start.elapsed().as_secs_f64();
        Ok(film)
    }

    /// One CPU frame: coarse while the view changes, twice finer each
    /// frame while it is still, until full resolution.
    fn cpu_frame(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let Some(Renderer::Cpu(cpu)) = &self.renderer else {
            return Ok(());
        };
        let shown = cpu
            .film
            .as_ref()
            .map(|(f, d)| (*d, f.width == w.div_ceil(*d) && f.height == h.div_ceil(*d)));
        let div = match shown {
            _ if self.dirty => self.opts.cpu_scale,
            Some((d, true)) if d > 1 => (d / 2).max(1),
            Some((_, true)) => 0,
            _ => self.opts.cpu_scale,
        };
        self.dirty = false;
        if div > 0 {
            let film = self.cpu_render(w, h, div)?;
            if let Some(Renderer::Cpu(cpu)) = &mut self.renderer {
                cpu.film = Some((film, div));
            }
        }
        self.cpu_present()
    }

    fn cpu_present(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let Some(Renderer::Cpu(cpu)) = &self.renderer else {
            return Ok(());
        };
        let Some((film, _)) = &cpu.film else { return Ok(()) };
        let mut rgb = self.image(film, w, h);
        if let Some(o) = self.overlay_for(w, h, film.width, film.height) {
            o.blend_onto(&mut rgb);
        }
        let Some(Renderer::Cpu(cpu)) = &mut self.renderer else {
            return Ok(());
        };
        let (Some(nw), Some(nh)) = (NonZeroU32::new(w), NonZeroU32::new(h)) else {
            return Ok(());
        };
        cpu.surface
            .resize(nw, nh)
            .map_err(|e| ViewError::Frame(e.to_string()))?;
        let mut buf = cpu.surface.buffer_mut().map_err(|e| ViewError::Frame(e.to_string()))?;
        for (d, s) in buf.iter_mut().zip(rgb.chunks_exact(3)) {
            *d = (s[0] as u32) << 16 | (s[1] as u32) << 8 | s[2] as u32;
        }
        buf.present().map_err(|e| ViewError::Frame(e.to_string()))
    }

    fn gpu_frame(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let settings = self.settings(w, h, true);
        let mode = if self.heat {
            PresentMode::Steps { max: self.heat_max() }
        } else {
            PresentMode::Color
        };
        let overlay = self.overlay_for(w, h, w, h);
        self.dirty = false;
        let Some(Renderer::Gpu(g)) = &mut self.renderer else {
            return Ok(());
        };
        let gpu_err = |e: raymarch_gpu::GpuError| ViewError::Frame(format!("GPU: {e}"));
        let fresh = match &mut g.uploaded {
            Some(s) => g.gpu.refresh(s, &self.scene, &self.sdf, &settings).map_err(gpu_err)?,
            None => false,
        };
        if !fresh {
            g.uploaded = Some(g.gpu.upload(&self.scene, &self.sdf, &settings).map_err(gpu_err)?);
        }
        let Some(s) = &g.uploaded else { return Ok(()) };
        self.render_seconds = g
            .gpu
            .render_to(s, &mut g.presenter, self.heat && settings.samples > 1)
            .map_err(gpu_err)?;
        g.gpu
            .present(&mut g.presenter, mode, overlay.as_ref().map(|o| &o.texels[..]))
            .map_err(gpu_err)
    }

    /// Writes what the window shows (at full resolution) to `path`, atomically.
    fn screenshot(&mut self, path: &Path) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let film = match &self.renderer {
            Some(Renderer::Gpu(g)) => g
                .gpu
                .read_presented(&g.presenter)
                .map_err(|e| ViewError::Frame(format!("GPU: {e}")))?,
            Some(Renderer::Cpu(cpu)) => match &cpu.film {
                Some((f, 1)) if !self.dirty && f.width == w && f.height == h => f.clone(),
                _ => {
                    let f = self.cpu_render(w, h, 1)?;
                    if let Some(Renderer::Cpu(cpu)) = &mut self.renderer {
                        cpu.film = Some((f.clone(), 1));
                    }
                    f
                }
            },
            None => return Err(ViewError::Frame("no frame to write".into())),
        };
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
    fn f12(&mut self) {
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

    fn redraw(&mut self, el: &ActiveEventLoop) {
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

    fn fly(&mut self, dt: f32) {
        let keys = [
            (KeyCode::KeyW, Vec3::Z),
            (KeyCode::KeyS, -Vec3::Z),
            (KeyCode::KeyD, Vec3::X),
            (KeyCode::KeyA, -Vec3::X),
            (KeyCode::KeyE, Vec3::Y),
            (KeyCode::KeyQ, -Vec3::Y),
        ];
        let dir: Vec3 = keys
            .iter()
            .filter(|(k, _)| self.input.held.contains(k))
            .map(|(_, d)| *d)
            .sum();
        if dir != Vec3::ZERO && dt > 0.0 {
            let c = &mut self.scene.camera;
            let speed = 0.5 * (c.position - c.look_at).length().max(0.1) * if self.input.shift { 4.0 } else { 1.0 };
            controls::fly(c, dir.normalize(), speed * dt);
            self.dirty = true;
        }
    }

    fn key(&mut self, el: &ActiveEventLoop, code: KeyCode) {
        let accel = match code {
            KeyCode::Digit1 => Some(AccelKind::Naive),
            KeyCode::Digit2 => Some(AccelKind::Bvh),
            KeyCode::Digit3 => Some(AccelKind::Kdtree),
            _ => None,
        };
        if let Some(a) = accel {
            self.accel = a;
            if let Err(e) = self.recompile() {
                self.note = Some(e);
            }
            return;
        }
        match code {
            KeyCode::Escape => el.exit(),
            KeyCode::KeyR => self.scene.camera = self.file_camera,
            KeyCode::KeyL => self.shadows = !self.shadows,
            KeyCode::KeyO => self.ao = !self.ao,
            KeyCode::KeyH => self.heat = !self.heat,
            KeyCode::F1 => self.overlay = !self.overlay,
            KeyCode::Space => self.playing = !self.playing,
            KeyCode::BracketLeft | KeyCode::BracketRight => {
                self.time += if code == KeyCode::BracketLeft { -1.0 } else { 1.0 } / 30.0;
                self.sdf.set_time(self.time);
            }
            KeyCode::F12 => return self.f12(),
            _ => return,
        }
        self.dirty = true;
    }

    fn start_renderer(&mut self, window: Arc<Window>) -> Result<Renderer, ViewError> {
        let (w, h) = self.size();
        let cpu = |window: Arc<Window>| -> Result<Renderer, ViewError> {
            let context = softbuffer::Context::new(window.clone())
                .map_err(|e| ViewError::Backend(format!("CPU backend: {e}")))?;
            let surface = softbuffer::Surface::new(&context, window)
                .map_err(|e| ViewError::Backend(format!("CPU backend: {e}")))?;
            Ok(Renderer::Cpu(Box::new(Cpu {
                _context: context,
                surface,
                film: None,
            })))
        };
        let gpu = |window: Arc<Window>, opts: &GpuOptions| {
            GpuRenderer::with_surface(opts, window, w, h).map(|(gpu, presenter)| {
                Renderer::Gpu(Box::new(Gpu {
                    gpu,
                    presenter,
                    uploaded: None,
                }))
            })
        };
        match self.opts.backend {
            BackendKind::Cpu => cpu(window),
            BackendKind::Gpu => {
                gpu(window, &GpuOptions::default()).map_err(|e| ViewError::Backend(format!("GPU backend: {e}")))
            }
            // A software adapter is slower than the CPU backend (`--backend gpu` uses it anyway).
            BackendKind::Auto => match choose_backend(|opts| gpu(window.clone(), opts)) {
                Auto::Gpu(r) => Ok(r),
                Auto::Cpu(why) => {
                    eprintln!("{}", AutoNotice::UsingCpu(&why));
                    cpu(window)
                }
            },
        }
    }
}

impl ApplicationHandler<UserEvent> for App {
    fn resumed(&mut self, el: &ActiveEventLoop) {
        if self.window.is_some() {
            return;
        }
        let w = self.opts.width.unwrap_or(self.scene.render.width).max(1);
        let h = self.opts.height.unwrap_or(self.scene.render.height).max(1);
        let title = match &self.path {
            Some(p) => format!("raymarch: {}", p.display()),
            None => "raymarch: showcase".into(),
        };
        let attrs = Window::default_attributes()
            .with_title(title)
            .with_inner_size(PhysicalSize::new(w, h));
        let window = match el.create_window(attrs) {
            Ok(w) => Arc::new(w),
            Err(e) => return self.fail(el, ViewError::Window(e.to_string())),
        };
        self.window = Some(window.clone());
        match self.start_renderer(window.clone()) {
            Ok(r) => self.renderer = Some(r),
            Err(e) => return self.fail(el, e),
        }
        if let Err(e) = self.recompile() {
            return self.fail(el, ViewError::Scene(e));
        }
        window.request_redraw();
    }

    fn user_event(&mut self, _el: &ActiveEventLoop, event: UserEvent) {
        match event {
            UserEvent::FileChanged => self.reload_at = Some(Instant::now() + DEBOUNCE),
        }
    }

    fn window_event(&mut self, el: &ActiveEventLoop, _id: WindowId, event: WindowEvent) {
        match event {
            WindowEvent::CloseRequested => el.exit(),
            WindowEvent::Resized(size) => {
                if let Some(Renderer::Gpu(g)) = &mut self.renderer {
                    g.gpu.resize(&mut g.presenter, size.width, size.height);
                }
                self.dirty = true;
            }
            WindowEvent::ModifiersChanged(m) => self.input.shift = m.state().shift_key(),
            WindowEvent::MouseInput { state, button, .. } => {
                let down = state == ElementState::Pressed;
                match button {
                    MouseButton::Left => self.input.left = down,
                    MouseButton::Right => self.input.right = down,
                    _ => {}
                }
            }
            WindowEvent::CursorMoved { position, .. } => {
                let (x, y) = (position.x, position.y);
                if let Some((px, py)) = self.input.cursor {
                    let (dx, dy) = ((x - px) as f32, (y - py) as f32);
                    if self.input.left {
                        controls::orbit(&mut self.scene.camera, dx, dy);
                        self.dirty = true;
                    } else if self.input.right {
                        let (_, h) = self.size();
                        controls::pan(&mut self.scene.camera, dx, dy, h);
                        self.dirty = true;
                    }
                }
                self.input.cursor = Some((x, y));
            }
            WindowEvent::MouseWheel { delta, .. } => {
                let notches = match delta {
                    MouseScrollDelta::LineDelta(_, y) => y,
                    MouseScrollDelta::PixelDelta(p) => p.y as f32 / 40.0,
                };
                controls::zoom(&mut self.scene.camera, notches);
                self.dirty = true;
            }
            WindowEvent::KeyboardInput { event, .. } => {
                let PhysicalKey::Code(code) = event.physical_key else {
                    return;
                };
                if event.state == ElementState::Pressed {
                    self.input.held.insert(code);
                    if !event.repeat {
                        self.key(el, code);
                    }
                } else {
                    self.input.held.remove(&code);
                }
            }
            WindowEvent::RedrawRequested => self.redraw(el),
            _ => {}
        }
    }

    fn about_to_wait(&mut self, el: &ActiveEventLoop) {
        if let Some(t) = self.reload_at {
            if Instant::now() >= t {
                self.reload_at = None;
                self.reload();
            }
        }
        let refining = match &self.renderer {
            Some(Renderer::Cpu(c)) => self.dirty || c.film.as_ref().is_none_or(|(_, d)| *d > 1),
            _ => true,
        };
        let busy =
            self.automated || refining || (self.playing && self.sdf.is_animated()) || !self.input.held.is_empty();
        if busy {
            if let Some(w) = &self.window {
                w.request_redraw();
            }
            el.set_control_flow(ControlFlow::Poll);
        } else if let Some(t) = self.reload_at {
            el.set_control_flow(ControlFlow::WaitUntil(t));
        } else {
            el.set_control_flow(ControlFlow::Wait);
        }
    }
}
