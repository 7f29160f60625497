//! Who renders the frames: the CPU renderer ([`CpuBackend`]) or the wgpu
//! compute kernel ([`GpuBackend`]).
//!
//! A backend gets each compiled scene once ([`Backend::prepare`], where the
//! GPU backend uploads its buffers) and then renders frames of it
//! ([`Backend::frame`]), reporting what it did as a [`BenchFrame`]. Counts a
//! backend cannot measure stay zero.

use crate::BenchError;
use raymarch::field::CompiledSdf;
use raymarch::render::{self, Film, RenderOptions, RenderSettings, RenderStats};
use raymarch::scene::Scene;
pub use raymarch_gpu::BackendKind;
use raymarch_gpu::{choose_backend, Auto, AutoNotice, GpuRenderer, GpuScene};

/// One frame to render.
#[derive(Clone, Copy)]
pub struct Job<'a> {
    /// The scene (camera, lights, environment).
    pub scene: &'a Scene,
    /// The compiled scene, with its accelerator built.
    pub sdf: &'a CompiledSdf,
    /// Image size, samples and march limits.
    pub settings: &'a RenderSettings,
    /// CPU worker threads (0: every core); a GPU backend ignores it.
    pub threads: usize,
}

/// What one timed frame did.
#[derive(Clone, Debug, Default)]
pub struct BenchFrame {
    /// Rays, steps, evaluations, time by phase; `wall_seconds` is the frame time.
    pub stats: RenderStats,
    /// The frame as the device's timestamps measure it (GPU adapters with timestamp queries).
    pub device_seconds: Option<f64>,
}

/// A renderer that the harness can time.
pub trait Backend {
    /// Short name: `cpu`, `gpu`.
    fn name(&self) -> &'static str;
    /// The device it runs on, for the results (CPU model, GPU adapter).
    fn device(&self) -> String;
    /// Whether the thread count changes anything (false for a GPU).
    fn uses_threads(&self) -> bool;
    /// Seconds spent once when the backend started (the GPU's shader and
    /// pipeline compilation), reported apart from every frame.
    fn setup_seconds(&self) -> f64;
    /// Gets ready to render frames of `job`'s scene; returns the seconds
    /// spent (the GPU upload), reported apart from frame time. A scene the
    /// backend cannot render is [`BenchError::Unsupported`]: the case is skipped.
    fn prepare(&mut self, job: &Job) -> Result<f64, BenchError>;
    /// Renders one frame of the prepared scene; with `timing`, it also
    /// measures its time by phase ([`Backend::times_phases`]).
    fn frame(&mut self, job: &Job, timing: bool) -> Result<BenchFrame, BenchError>;
    /// Whether a frame with `timing` measures time by phase. Its clock reads
    /// cost time, so the timed frames run without it, and one more frame
    /// gives the phases.
    fn times_phases(&self) -> bool {
        false
    }
    /// Whether an animated scene is posed again (and its cells re-pruned)
    /// before each timed frame; a backend that uploads the scene once in
    /// [`Backend::prepare`] keeps one pose.
    fn poses_each_frame(&self) -> bool {
        false
    }
}

/// Starts the backend `kind` names, and for [`BackendKind::Auto`] says in
/// one line which one it picked and why ([`choose_backend`]).
pub fn start(kind: BackendKind) -> Result<(Box<dyn Backend>, Option<String>), BenchError> {
    match kind {
        BackendKind::Cpu => Ok((Box::new(CpuBackend::new()), None)),
        BackendKind::Gpu => {
            let gpu = GpuRenderer::new().map_err(|e| BenchError::Render(e.to_string()))?;
            Ok((Box::new(GpuBackend::new(gpu)), None))
        }
        BackendKind::Auto => Ok(match choose_backend(GpuRenderer::with_options) {
            Auto::Gpu(gpu) => {
                let notice = AutoNotice::Gpu(&gpu.adapter_info()).to_string();
                (Box::new(GpuBackend::new(gpu)), Some(notice))
            }
            Auto::Cpu(why) => (
                Box::new(CpuBackend::new()),
                Some(AutoNotice::UsingCpu(&why).to_string()),
            ),
        }),
    }
}

/// The CPU renderer. Its frames reuse one film, as a frame loop does.
#[derive(Debug)]
pub struct CpuBackend {
    cpu: String,
    film: Film,
}

impl CpuBackend {
    /// A CPU backend; its device is the CPU model.
    pub fn new() -> CpuBackend {
        CpuBackend {
            cpu: crate::machine::cpu_model(),
            film: Film::new(0, 0),
        }
    }
}

impl Default for CpuBackend {
    fn default() -> Self {
        CpuBackend::new()
    }
}

impl Backend for CpuBackend {
    fn name(&self) -> &'static str {
        "cpu"
    }

    fn device(&self) -> String {
        self.cpu.clone()
    }

    fn uses_threads(&self) -> bool {
        true
    }

    fn setup_seconds(&self) -> f64 {
        0.0
    }

    fn prepare(&mut self, _job: &Job) -> Result<f64, BenchError> {
        Ok(0.0)
    }

    fn poses_each_frame(&self) -> bool {
        true
    }

    fn times_phases(&self) -> bool {
        true
    }

    fn frame(&mut self, job: &Job, timing: bool) -> Result<BenchFrame, BenchError> {
        let opts = RenderOptions {
            threads: job.threads,
            aovs: false,
            timing,
            ..Default::default()
        };
        render::render_into(job.scene, job.sdf, job.settings, &opts, &mut self.film)
            .map(|stats| BenchFrame {
                stats,
                device_seconds: None,
            })
            .map_err(|e| BenchError::Render(e.to_string()))
    }
}

/// The GPU renderer: the scene uploaded once per case, frames timed from
/// submit to completion without readback (and by device timestamps when
/// the adapter has them). Counts stay zero: the kernel does not count.
pub struct GpuBackend {
    gpu: GpuRenderer,
    scene: Option<GpuScene>,
}

impl GpuBackend {
    /// A backend on an opened renderer.
    pub fn new(gpu: GpuRenderer) -> GpuBackend {
        GpuBackend { gpu, scene: None }
    }
}

impl Backend for GpuBackend {
    fn name(&self) -> &'static str {
        "gpu"
    }

    fn device(&self) -> String {
        self.gpu.adapter_info()
    }

    fn uses_threads(&self) -> bool {
        false
    }

    fn setup_seconds(&self) -> f64 {
        self.gpu.compile_seconds()
    }

    fn prepare(&mut self, job: &Job) -> Result<f64, BenchError> {
        self.scene = None;
        let s = self.gpu.upload(job.scene, job.sdf, job.settings).map_err(|e| {
            if e.is_unsupported_scene() {
                BenchError::Unsupported(e.to_string())
            } else {
                BenchError::Render(e.to_string())
            }
        })?;
        let seconds = s.upload_seconds();
        self.scene = Some(s);
        Ok(seconds)
    }

    fn frame(&mut self, job: &Job, _timing: bool) -> Result<BenchFrame, BenchError> {
        let s = self
            .scene
            .as_ref()
            .ok_or_else(|| BenchError::Render("frame before prepare".into()))?;
        let (wall, device) = self.gpu.time_frame(s).map_err(|e| BenchError::Render(e.to_string()))?;
        Ok(BenchFrame {
            stats: RenderStats {
                width: job.settings.width,
                height: job.settings.height,
                samples: job.settings.samples,
                accel: job.sdf.accels.kind.to_string(),
                wall_seconds: wall,
                ..Default::default()
            },
            device_seconds: device,
        })
    }
}
