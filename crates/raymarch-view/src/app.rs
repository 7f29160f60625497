//! The window and its event loop (winit's `ApplicationHandler`). The
//! concepts live beside it: [`options`] (checked before anything opens),
//! [`reload`] (the scene, compiled, and read again on change), [`backend`]
//! (the GPU into a wgpu surface, or the CPU with progressive refinement
//! into a softbuffer), [`frame`] (what one frame draws and writes) and
//! [`input`] (camera controls).

mod backend;
mod frame;
mod input;
mod options;
mod reload;

use crate::overlay::FrameTimes;
use crate::{watch, ViewError, ViewOptions};
use backend::Renderer;
use input::Input;
use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::render::Camera;
use raymarch::scene::Scene;
use reload::load;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};
use winit::application::ApplicationHandler;
use winit::dpi::PhysicalSize;
use winit::event::WindowEvent;
use winit::event_loop::{ActiveEventLoop, ControlFlow, EventLoop};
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

pub(crate) fn run(opts: ViewOptions) -> Result<(), ViewError> {
    options::check(&opts)?;
    let (scene, text) = load(opts.scene.as_deref()).map_err(ViewError::Scene)?;
    for w in scene.warnings() {
        eprintln!("warning: {w}");
    }
    let accel = opts.accel.unwrap_or(scene.render.accel);
    let sdf = scene.compile(accel);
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
            WindowEvent::RedrawRequested => self.redraw(el),
            event => self.input_event(el, event),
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
