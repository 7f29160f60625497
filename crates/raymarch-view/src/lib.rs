//! # raymarch-view
//!
//! The interactive viewer of raymarch: a window that renders a scene
//! continuously, with camera controls, hot reload of the scene file, the
//! scene's animation playing, an overlay of frame times, and automation
//! for tests (run N frames, write screenshots, exit).
//!
//! - With a GPU adapter it renders with [`raymarch_gpu`] straight into the
//!   window's wgpu surface ([`raymarch_gpu::Presenter`]).
//! - Otherwise (or with [`BackendKind::Cpu`]) it renders with the CPU renderer
//!   at reduced resolution while the view changes, refining to full
//!   resolution while it is still, and presents with softbuffer.
//!
//! ```no_run
//! use raymarch_view::{run, ViewOptions};
//! let opts = ViewOptions {
//!     scene: Some("scenes/showcase.json".into()),
//!     frames: Some(10),
//!     screenshot: Some("shot.png".into()),
//!     ..ViewOptions::default()
//! };
//! run(opts).unwrap();
//! ```
//!
//! Controls are listed in [`CONTROLS`] (and in the README).
#![warn(missing_docs)]

mod app;
pub mod controls;
pub mod overlay;
mod watch;

use raymarch::accel::AccelKind;
pub use raymarch_gpu::BackendKind;
use std::path::PathBuf;

/// What [`run`] opens and does.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// The scene file, watched for changes; the built-in showcase when `None`.
    pub scene: Option<PathBuf>,
    /// Who renders: [`BackendKind::Auto`] takes the GPU when a hardware
    /// adapter can present to the window, else the CPU; [`BackendKind::Gpu`]
    /// takes any adapter, software drivers (lavapipe) included; the CPU
    /// renderer is presented with softbuffer.
    pub backend: BackendKind,
    /// Window width (default: the scene's `render.width`).
    pub width: Option<u32>,
    /// Window height (default: the scene's `render.height`).
    pub height: Option<u32>,
    /// Accelerator (default: the scene's).
    pub accel: Option<AccelKind>,
    /// Draw the overlay (frame times, settings, errors).
    pub overlay: bool,
    /// Exit after this many frames (automation); the animation is then
    /// paused at `time`, so the frames are reproducible.
    pub frames: Option<u64>,
    /// With `frames`: the last frame is written here (PNG, atomically).
    pub screenshot: Option<PathBuf>,
    /// Writes a screenshot after each load of the scene: load 0 is the
    /// first, then one per change of the file (failed reloads included),
    /// to this pattern with `%d` or `%04d` for the load's number.
    pub reload_screenshots: Option<String>,
    /// Exit after the screenshot of this load (with `reload_screenshots`).
    pub exit_after_load: Option<u32>,
    /// Start time of the animation in seconds (default: the scene's `render.time`).
    pub time: Option<f32>,
    /// Start with the animation paused.
    pub paused: bool,
    /// The CPU backend's coarsest resolution while the view moves: 1/`cpu_scale` of the window.
    pub cpu_scale: u32,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            scene: None,
            backend: BackendKind::Auto,
            width: None,
            height: None,
            accel: None,
            overlay: true,
            frames: None,
            screenshot: None,
            reload_screenshots: None,
            exit_after_load: None,
            time: None,
            paused: false,
            cpu_scale: 4,
        }
    }
}

/// The keys and mouse buttons of the viewer.
pub const CONTROLS: &[(&str, &str)] = &[
    ("left drag", "orbit around the target"),
    ("right drag", "pan"),
    ("wheel", "zoom"),
    ("W A S D", "fly forward, left, back, right (Shift: faster)"),
    ("Q E", "fly down, up"),
    ("R", "reset to the scene's camera"),
    ("1 2 3 4", "accelerator: naive, bvh, kdtree, cells (kdtree: CPU only)"),
    ("L", "soft shadows on/off"),
    ("O", "ambient occlusion on/off"),
    ("H", "step-count heatmap on/off"),
    ("Space", "pause/play the animation"),
    ("[ ]", "step the animation back/forward by 1/30 s"),
    ("F1", "overlay on/off"),
    ("F12", "write a screenshot PNG (screenshot-NNNN.png)"),
    ("Esc", "quit"),
];

/// Why the viewer could not run.
#[derive(Debug, thiserror::Error)]
pub enum ViewError {
    /// The scene could not be loaded at start.
    #[error("{0}")]
    Scene(String),
    /// An option is out of range.
    #[error("{0}")]
    Options(String),
    /// No window could be opened (no display, or the event loop failed).
    #[error("cannot open a window: {0}")]
    Window(String),
    /// The requested backend could not start.
    #[error("{0}")]
    Backend(String),
    /// Rendering or writing a screenshot failed.
    #[error("{0}")]
    Frame(String),
}

/// Opens the window and runs until it is closed, Esc is pressed, or the
/// automation in `opts` is done.
pub fn run(opts: ViewOptions) -> Result<(), ViewError> {
    app::run(opts)
}
