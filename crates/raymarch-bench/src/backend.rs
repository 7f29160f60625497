//! Who renders the frames: the CPU renderer now; a GPU backend plugs in as
//! another [`Backend`].
//!
//! A backend gets each compiled scene once ([`Backend::prepare`], where a
//! GPU backend uploads its buffers) and then renders frames of it
//! ([`Backend::frame`]), reporting what it did as a [`RenderStats`]. Counts a
//! backend cannot measure stay zero.

use crate::BenchError;
use raymarch::compile::CompiledSdf;
use raymarch::render::{self, RenderOptions, RenderSettings, RenderStats};
use raymarch::scene::Scene;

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

/// A renderer that the harness can time.
pub trait Backend {
    /// Short name: `cpu`, `gpu`.
    fn name(&self) -> &'static str;
    /// The device it runs on, for the results (CPU model, GPU adapter).
    fn device(&self) -> String;
    /// Whether the thread count changes anything (false for a GPU).
    fn uses_threads(&self) -> bool;
    /// Gets ready to render frames of `job`'s scene; returns the seconds
    /// spent (a GPU backend's upload), reported apart from frame time.
    fn prepare(&mut self, job: &Job) -> Result<f64, BenchError>;
    /// Renders one frame; `wall_seconds` of the result is the frame time.
    fn frame(&mut self, job: &Job) -> Result<RenderStats, BenchError>;
}

/// The backends the command line accepts.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendKind {
    /// The CPU renderer of the `raymarch` crate, tiles on a rayon pool.
    #[default]
    Cpu,
}

impl BackendKind {
    /// The name the command line uses.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
        }
    }

    /// Starts the backend.
    pub fn create(self) -> Result<Box<dyn Backend>, BenchError> {
        match self {
            BackendKind::Cpu => Ok(Box::new(CpuBackend::new())),
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(BackendKind::Cpu),
            "gpu" => Err("the gpu backend is not wired into `raymarch bench` yet; only cpu is available".into()),
            _ => Err(format!("unknown backend {s:?} (cpu)")),
        }
    }
}

/// The CPU renderer, with time by phase switched on.
#[derive(Debug)]
pub struct CpuBackend {
    cpu: String,
}

impl CpuBackend {
    /// A CPU backend; its device is the CPU model.
    pub fn new() -> CpuBackend {
        CpuBackend {
            cpu: crate::machine::cpu_model(),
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

    fn prepare(&mut self, _job: &Job) -> Result<f64, BenchError> {
        Ok(0.0)
    }

    fn frame(&mut self, job: &Job) -> Result<RenderStats, BenchError> {
        let opts = RenderOptions {
            threads: job.threads,
            aovs: false,
            timing: true,
            ..Default::default()
        };
        render::render(job.scene, job.sdf, job.settings, &opts)
            .map(|(_, stats)| stats)
            .map_err(|e| BenchError::Render(e.to_string()))
    }
}
