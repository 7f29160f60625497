//! # raymarch-gpu
//!
//! The GPU backend of raymarch: the [`CompiledSdf`](raymarch::field::CompiledSdf) is uploaded as it is
//! (nodes, links, accelerators, BVH), and one WGSL compute kernel sphere
//! traces every pixel with the same camera, marching, shading and AOVs as
//! the CPU renderer ([`raymarch::render::render`]). The result is the same
//! [`Film`](raymarch::render::Film), linear colour included, so PNG and EXR output are shared.
//!
//! ```
//! use raymarch::accel::AccelKind;
//! use raymarch_gpu::GpuRenderer;
//!
//! let scene = raymarch::scene::parse(r#"{
//!     "camera": {"position": [0, 1, -4], "look_at": [0, 0.5, 0]},
//!     "lights": [{"type": "directional", "direction": [0.3, -1, 0.5]}],
//!     "root": {"union": [
//!         {"sphere": {"radius": 0.5}, "translate": [0, 0.5, 0]},
//!         {"plane": {"normal": [0, 1, 0]}}
//!     ]}
//! }"#).unwrap();
//! let sdf = scene.compile(AccelKind::Bvh);
//! let mut settings = scene.render;
//! (settings.width, settings.height) = (32, 18);
//!
//! match GpuRenderer::new() {
//!     Ok(mut gpu) => {
//!         let (film, stats) = gpu.render(&scene, &sdf, &settings, true).unwrap();
//!         // The centre pixel sees the sphere, about 3.5 units away.
//!         let d = film.depth[(9 * 32 + 16) as usize];
//!         assert!((d - 3.5).abs() < 0.1, "{d}");
//!         println!("{}: {:.1} ms", gpu.adapter_info(), stats.frame_seconds * 1e3);
//!     }
//!     // No adapter on this machine: the error says how to get one.
//!     Err(e) => eprintln!("{e}"),
//! }
//! ```
//!
//! # Design
//!
//! - [`layout`]: what is uploaded (the node array, links, union
//!   accelerators, BVH nodes and items byte for byte; materials, lights and
//!   a uniform block packed), and the check that a scene fits the shader's
//!   fixed stacks ([`StackLimits`]).
//! - [`shader`]: the WGSL source, assembled from `shaders/*.wgsl` with the
//!   Rust constants (op codes, limits) prepended. WGSL has no recursion:
//!   `shaders/eval.wgsl` evaluates the tree with an explicit stack machine,
//!   as a coroutine that does one step per call, so that the render kernel
//!   (`shaders/render.wgsl`) is a single loop of steps (one evaluator step
//!   or one integrator transition), and a CPU driver's dispatches can be
//!   split into resumable rounds ([`Stacks::Scratch`]).
//! - [`GpuRenderer`]: the device and pipeline, uploads, frames, readback,
//!   benchmark frames ([`GpuRenderer::time_frame`]) and point probes
//!   ([`GpuRenderer::probe`]).
//! - [`Presenter`]: a window's surface ([`GpuRenderer::with_surface`]);
//!   frames are rendered into a device buffer ([`GpuRenderer::render_to`])
//!   and shown by a small pass (`shaders/present.wgsl`), for the viewer.
//!   [`GpuRenderer::refresh`] moves the camera or the animation of an
//!   uploaded scene without uploading it again.
//! - [`backend`]: who renders ([`BackendKind`]); `auto` is decided once,
//!   by [`choose_backend`], for the render command, the bench and the viewer.
//! - [`session`]: what `raymarch render` does (load, override, check the
//!   outputs, choose the backend, render each frame, write atomically,
//!   time out), reporting through a [`session::Report`].
#![warn(missing_docs)]

pub mod backend;
mod error;
pub mod layout;
mod present;
mod renderer;
pub mod session;
pub mod shader;
mod upload;

pub use backend::{choose_backend, Auto, AutoNotice, BackendKind};
pub use error::GpuError;
pub use layout::StackLimits;
pub use present::{PresentMode, Presenter};
pub use renderer::GpuRenderer;
pub use shader::Stacks;
pub use upload::GpuScene;

use serde::Serialize;

/// Most pixels one dispatch renders; larger images are rendered in bands of
/// rows (also when the pixel buffer would exceed the device's limits).
pub const MAX_BAND_PIXELS: u64 = 1 << 22;

/// Most invocations of one dispatch with [`Stacks::Scratch`]: each holds
/// [`StackLimits::scratch_words`] words of stacks and its `State`.
pub const MAX_SCRATCH_SLOTS: u64 = 8192;

/// Steps per invocation and dispatch with [`Stacks::Scratch`] at first;
/// halved whenever the driver stops a loop early (see `stack_scratch.wgsl`).
pub const STEP_BUDGET: i32 = 24000;

/// How to open the device.
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Lowers the device's `max_storage_buffer_binding_size` (and
    /// `max_buffer_size`) to this many bytes, e.g. to test the limit errors.
    pub max_buffer_bytes: Option<u64>,
    /// Prefer a low-power adapter over a discrete GPU.
    pub low_power: bool,
    /// Refuse software drivers (lavapipe, llvmpipe, SwiftShader) with
    /// [`GpuError::SoftwareOnly`], before compiling anything: what
    /// `--backend auto` asks for, since on the same cores the CPU backend is faster.
    pub hardware_only: bool,
    /// Where the evaluator keeps its stacks; by default private arrays on a
    /// GPU and a scratch buffer on a CPU driver (lavapipe, llvmpipe).
    pub stacks: Option<Stacks>,
    /// The sizes of those stacks (the default holds every scene up to 32
    /// levels of nesting).
    pub limits: StackLimits,
}

/// What one GPU render did and how long each part took.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GpuStats {
    /// The adapter ([`GpuRenderer::adapter_info`]).
    pub adapter: String,
    /// Accelerator used by the shader: `naive` or `bvh`.
    pub accel: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel.
    pub samples: u32,
    /// Compiling the shader and the pipeline, once, when the renderer was created.
    pub compile_seconds: f64,
    /// Checking the scene and uploading its buffers (wall clock, until the device has them).
    pub upload_seconds: f64,
    /// The frame: from submitting the dispatches to their completion (wall clock, readback excluded).
    pub frame_seconds: f64,
    /// The frame as the device's timestamps measure it, when the adapter has timestamp queries.
    pub gpu_seconds: Option<f64>,
    /// Copying the pixels back and unpacking them into the [`raymarch::render::Film`].
    pub readback_seconds: f64,
    /// Bands of rows the frame was rendered in.
    pub bands: u32,
    /// Dispatches, all bands and rounds together (more than `bands` only
    /// with [`Stacks::Scratch`]).
    pub dispatches: u32,
}

/// The distance and material at one point, as the GPU evaluates them ([`GpuRenderer::probe`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    /// The distance (the evaluator of the marching loop).
    pub distance: f32,
    /// The distance from the material evaluator (the same tree, carrying materials).
    pub surface_distance: f32,
    /// The blended base colour.
    pub color: glam::Vec3,
    /// The blended roughness.
    pub roughness: f32,
    /// The blended metalness.
    pub metallic: f32,
}
