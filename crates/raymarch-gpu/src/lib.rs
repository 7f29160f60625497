//! # raymarch-gpu
//!
//! The GPU backend of raymarch: the [`CompiledSdf`](raymarch::field::CompiledSdf) is uploaded as it is
//! (nodes, links, accelerators, BVH, the flat program, cells), and one WGSL compute kernel sphere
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
//! Layers, bottom up: `error`, `layout`, `needs`, `shader`, `device`, `upload`, `renderer`, `present`, `backend`, `session`.
//!
//! Each module imports only modules before it in that list (`scripts/gpu-layers`
//! checks it); this file, the front door, re-exports the public types.
//!
//! - `error`: [`GpuError`], what can go wrong, for every layer.
//! - [`layout`]: the records uploaded (the node array, links, union
//!   accelerators, BVH nodes and items, the flat program and, with cells,
//!   the cells' grid and programs byte for byte; materials, lights and a
//!   uniform block packed, mirrored in WGSL) and the sizes of the shader's
//!   fixed stacks ([`StackLimits`]).
//! - [`needs`]: whether a compiled scene fits those stacks. The tree's
//!   structure is checked by the core
//!   ([`CompiledTree::check_structure`](raymarch::compile::CompiledTree::check_structure));
//!   the program and the cells (run symbolically: every index, jump and
//!   stack depth), the accelerators and meshes, as the shader reads them,
//!   are checked here ([`needs::check`]).
//! - [`shader`]: the WGSL source, assembled from `shaders/*.wgsl` with the
//!   Rust constants (op codes, instruction kinds, cell tags, limits)
//!   prepended. `shaders/eval.wgsl` runs the scene's flat program
//!   ([`raymarch::compile::program`]) as `field/eval.rs` does, on explicit
//!   stacks (WGSL has no recursion), in steps (an instruction and the folds
//!   after it), so that a CPU driver's dispatches can be split into
//!   resumable rounds of a step budget ([`Stacks::Scratch`]); on a GPU the
//!   budget is unlimited. The render kernel (`shaders/render.wgsl`) asks it
//!   for distances and materials between its integrator's transitions.
//! - `device`: the adapter, device and queue, buffers sized against the
//!   device's limits, the driver's errors, and read-back. It knows nothing
//!   of scenes or kernels.
//! - `upload`: a compiled scene on a device ([`GpuScene`]): the bindings the
//!   kernels read, the buffers, the bands a frame is split into.
//! - `renderer`: [`GpuRenderer`], the kernels compiled once on a device,
//!   frames (dispatch rounds, timestamps, readback into a [`Film`](raymarch::render::Film)),
//!   benchmark frames ([`GpuRenderer::time_frame`]) and point probes
//!   ([`GpuRenderer::probe`]); [`GpuRenderer::upload`] and
//!   [`GpuRenderer::refresh`] (a new camera or time for an uploaded scene)
//!   hand its device and bindings to the upload.
//! - `present`: a window's surface ([`Presenter`], opened by
//!   [`GpuRenderer::with_surface`]); frames are rendered into a device
//!   buffer ([`GpuRenderer::render_to`]) and shown by a small pass
//!   (`shaders/present.wgsl`), for the viewer.
//! - [`backend`]: who renders ([`BackendKind`]); `auto` is decided once,
//!   by [`choose_backend`], for the render command, the bench and the viewer.
//! - [`session`]: what `raymarch render` does (load, override, check the
//!   outputs, choose the backend, render each frame, write atomically,
//!   time out), reporting through a [`session::Report`].
#![warn(missing_docs)]

pub mod backend;
mod device;
mod error;
pub mod layout;
pub mod needs;
mod present;
mod renderer;
pub mod session;
pub mod shader;
mod upload;

pub use backend::{choose_backend, Auto, AutoNotice, BackendKind};
pub use error::GpuError;
pub use layout::StackLimits;
pub use present::{PresentMode, Presenter};
pub use renderer::{GpuOptions, GpuRenderer, GpuStats, Probe, STEP_BUDGET};
pub use shader::Stacks;
pub use upload::{GpuScene, MAX_BAND_PIXELS, MAX_SCRATCH_SLOTS};
