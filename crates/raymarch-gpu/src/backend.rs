//! Who renders: the CPU renderer, the GPU, or `auto`, decided once for the
//! render command ([`crate::session`]), the bench and the viewer.
//!
//! `auto` takes a GPU only on a hardware adapter ([`choose_backend`]): on
//! the same cores a software driver such as lavapipe is slower than the CPU
//! backend. What it chose is said in one line ([`AutoNotice`]).

use crate::error::GpuError;
use crate::renderer::GpuOptions;
use std::fmt;

/// The backends `--backend` names.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum BackendKind {
    /// The CPU renderer of the `raymarch` crate, tiles on a rayon pool.
    Cpu,
    /// The GPU on the best adapter, software drivers (lavapipe) included.
    Gpu,
    /// A hardware GPU when there is one (and, for the render command, when
    /// it can render the scene), else the CPU ([`choose_backend`]).
    #[default]
    Auto,
}

impl BackendKind {
    /// The name the command line uses.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
            BackendKind::Auto => "auto",
        }
    }
}

impl std::str::FromStr for BackendKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "cpu" => Ok(BackendKind::Cpu),
            "gpu" => Ok(BackendKind::Gpu),
            "auto" => Ok(BackendKind::Auto),
            _ => Err(format!("unknown backend {s:?} (cpu, gpu, auto)")),
        }
    }
}

/// What [`choose_backend`] decided.
#[derive(Debug)]
pub enum Auto<G> {
    /// A hardware GPU, opened.
    Gpu(G),
    /// The CPU, and why not the GPU in a few words ([`GpuError::why_not`]).
    Cpu(String),
}

/// `--backend auto`, the one place it is decided: `open` is asked for a GPU
/// with [`GpuOptions::hardware_only`] (a renderer, or a renderer and a
/// window's surface); any failure (no adapter, only a software one, no
/// device) means the CPU.
///
/// ```
/// use raymarch_gpu::{choose_backend, Auto, GpuError};
/// let chosen: Auto<()> = choose_backend(|opts| {
///     assert!(opts.hardware_only);
///     Err(GpuError::NoAdapter("none".into()))
/// });
/// assert!(matches!(chosen, Auto::Cpu(why) if why == "no GPU adapter found"));
/// ```
pub fn choose_backend<G>(open: impl FnOnce(&GpuOptions) -> Result<G, GpuError>) -> Auto<G> {
    let opts = GpuOptions {
        hardware_only: true,
        ..Default::default()
    };
    match open(&opts) {
        Ok(g) => Auto::Gpu(g),
        Err(e) => Auto::Cpu(e.why_not()),
    }
}

/// The one line `--backend auto` prints about its choice.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum AutoNotice<'a> {
    /// The GPU renders, on this adapter.
    Gpu(&'a str),
    /// The bench and the viewer use the CPU, for this reason.
    UsingCpu(&'a str),
    /// The render command renders on the CPU, for this reason: no hardware
    /// GPU, or one that cannot render this scene.
    RenderingOnCpu(&'a str),
}

impl fmt::Display for AutoNotice<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            AutoNotice::Gpu(adapter) => write!(f, "backend auto: the GPU, {adapter}"),
            AutoNotice::UsingCpu(why) => write!(f, "backend auto: {why}; using the CPU"),
            AutoNotice::RenderingOnCpu(why) => write!(f, "backend auto: {why}; rendering on the CPU"),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn auto_asks_for_hardware_and_falls_back_with_the_reason() {
        let chosen = choose_backend(|o| {
            if o.hardware_only {
                Ok(7)
            } else {
                Err(GpuError::Gpu("x".into()))
            }
        });
        assert!(matches!(chosen, Auto::Gpu(7)));
        let chosen: Auto<()> = choose_backend(|_| Err(GpuError::SoftwareOnly("llvmpipe".into())));
        match chosen {
            Auto::Cpu(why) => assert_eq!(why, "only a software GPU adapter was found (llvmpipe)"),
            Auto::Gpu(()) => panic!("a software adapter is not taken"),
        }
    }

    #[test]
    fn notices_read_as_before() {
        assert_eq!(
            AutoNotice::Gpu("A (vulkan)").to_string(),
            "backend auto: the GPU, A (vulkan)"
        );
        assert_eq!(
            AutoNotice::UsingCpu("no GPU adapter found").to_string(),
            "backend auto: no GPU adapter found; using the CPU"
        );
        assert_eq!(
            AutoNotice::RenderingOnCpu("no GPU adapter found").to_string(),
            "backend auto: no GPU adapter found; rendering on the CPU"
        );
    }

    #[test]
    fn kinds_parse_by_name() {
        for k in [BackendKind::Cpu, BackendKind::Gpu, BackendKind::Auto] {
            assert_eq!(k.name().parse::<BackendKind>(), Ok(k));
        }
        assert_eq!(
            "tpu".parse::<BackendKind>().unwrap_err(),
            "unknown backend \"tpu\" (cpu, gpu, auto)"
        );
    }
}
