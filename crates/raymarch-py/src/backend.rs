//! Who renders a Python `scene.render(backend=...)`: with the `gpu`
//! feature, the CLI's own frame renderer ([`raymarch_gpu::session`]), the
//! GPU opened once per process and kept; without it, the CPU renderer.

use raymarch::field::CompiledSdf;
use raymarch::render::{Film, RenderOptions, RenderSettings};
use raymarch::scene::Scene;

/// `backend=` of a render: `"cpu"`, `"gpu"` or `"auto"`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    Cpu,
    Gpu,
    Auto,
}

impl std::str::FromStr for Kind {
    type Err = String;
    fn from_str(s: &str) -> Result<Kind, String> {
        match s {
            "cpu" => Ok(Kind::Cpu),
            "gpu" => Ok(Kind::Gpu),
            "auto" => Ok(Kind::Auto),
            _ => Err(format!("expected \"cpu\", \"gpu\" or \"auto\", got {s:?}")),
        }
    }
}

/// Why a render failed: bad input (a `ValueError`) or the render itself.
pub enum Error {
    Input(String),
    Failed(String),
}

/// A rendered frame.
pub struct Rendered {
    pub film: Film,
    pub stats: serde_json::Value,
    pub backend: &'static str,
    pub notices: Vec<String>,
}

/// True when this build has the GPU backend.
pub const HAS_GPU: bool = cfg!(feature = "gpu");

#[cfg(feature = "gpu")]
mod gpu {
    use super::*;
    use raymarch_gpu::session::{self, Report, SessionError};
    use raymarch_gpu::{BackendKind, GpuRenderer};
    use std::sync::Mutex;

    /// What `auto` chose (`None` before the first render; then the GPU, or
    /// `None` inside for the CPU, and the notice said), and the GPU that
    /// `gpu` opened. Opening a device and compiling the pipeline takes a
    /// while, so each is done once per process.
    static AUTO: Mutex<Option<(Option<GpuRenderer>, Vec<String>)>> = Mutex::new(None);
    static GPU: Mutex<Option<GpuRenderer>> = Mutex::new(None);

    #[derive(Default)]
    struct Notices(Mutex<Vec<String>>);

    impl Report for Notices {
        fn notice(&self, line: &str) {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).push(line.into());
        }
    }

    fn error(e: SessionError) -> Error {
        match e {
            SessionError::Input(m) => Error::Input(m),
            e => Error::Failed(e.to_string()),
        }
    }

    pub fn render(
        kind: Kind,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
        opts: &RenderOptions,
    ) -> Result<Rendered, Error> {
        let notices = Notices::default();
        let mut none = None;
        let (mut auto_slot, mut gpu_slot);
        let (backend, gpu) = match kind {
            Kind::Cpu => (BackendKind::Cpu, &mut none),
            Kind::Gpu => {
                gpu_slot = GPU.lock().unwrap_or_else(|e| e.into_inner());
                if gpu_slot.is_none() {
                    *gpu_slot = session::open_backend(BackendKind::Gpu, &notices).map_err(error)?;
                }
                (BackendKind::Gpu, &mut *gpu_slot)
            }
            Kind::Auto => {
                auto_slot = AUTO.lock().unwrap_or_else(|e| e.into_inner());
                if auto_slot.is_none() {
                    let g = session::open_backend(BackendKind::Auto, &notices).map_err(error)?;
                    let said = std::mem::take(&mut *notices.0.lock().unwrap_or_else(|e| e.into_inner()));
                    *auto_slot = Some((g, said));
                }
                let (g, said) = auto_slot.as_mut().expect("set above");
                notices
                    .0
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .extend(said.iter().cloned());
                (BackendKind::Auto, g)
            }
        };
        let r = session::render_film(scene, sdf, settings, opts, backend, gpu, &notices).map_err(error)?;
        Ok(Rendered {
            film: r.film,
            stats: r.stats,
            backend: r.backend,
            notices: notices.0.into_inner().unwrap_or_else(|e| e.into_inner()),
        })
    }
}

#[cfg(feature = "gpu")]
pub use gpu::render;

/// Renders on the CPU: this build has no GPU backend (`gpu` is refused,
/// `auto` says so).
#[cfg(not(feature = "gpu"))]
pub fn render(
    kind: Kind,
    scene: &Scene,
    sdf: &CompiledSdf,
    settings: &RenderSettings,
    opts: &RenderOptions,
) -> Result<Rendered, Error> {
    use raymarch::render::RenderError;
    let mut notices = Vec::new();
    match kind {
        Kind::Gpu => {
            return Err(Error::Failed(
                "this build of raymarch has no GPU backend (build it with the `gpu` feature)".into(),
            ))
        }
        Kind::Auto => notices.push("backend auto: this build has no GPU backend; rendering on the CPU".into()),
        Kind::Cpu => {}
    }
    let (film, stats) = raymarch::render::render(scene, sdf, settings, opts).map_err(|e| match e {
        e @ (RenderError::Settings(..) | RenderError::Camera(..)) => Error::Input(e.to_string()),
        e => Error::Failed(e.to_string()),
    })?;
    Ok(Rendered {
        film,
        stats: serde_json::to_value(&stats).expect("stats serialize"),
        backend: "cpu",
        notices,
    })
}
