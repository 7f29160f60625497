//! # raymarch-bench
//!
//! The benchmark harness behind `raymarch bench`: every scene × accelerator ×
//! thread count, a warm-up and then timed frames, with time by phase and
//! the work done (rays, steps, evaluations, accelerator visits). The results
//! go to `results.json`, `results.md` (tables made from the same data) and
//! charts (SVG and PNG).
//!
//! ```
//! use raymarch::accel::AccelKind;
//! use raymarch_bench::{run, write_outputs, BenchConfig, Progress};
//!
//! let config = BenchConfig {
//!     scenes: vec!["random:10".parse().unwrap()],
//!     accels: vec![AccelKind::Naive],
//!     threads: vec![1],
//!     size: Some((16, 9)),
//!     warmup: 0,
//!     runs: 1,
//!     ..Default::default()
//! };
//! let results = run(&config, &mut |p: Progress| eprintln!("{}/{} {}", p.done, p.total, p.case)).unwrap();
//! let case = &results.cases[0];
//! assert_eq!(case.objects, 11); // ten objects and the ground
//! assert_eq!(case.counts.primary_rays, 16 * 9);
//! assert!(case.evals_per_ray > 0.0);
//!
//! let dir = tempfile::tempdir().unwrap();
//! let written = write_outputs(dir.path(), results).unwrap();
//! assert!(dir.path().join("results.md").is_file());
//! assert!(written.charts.iter().any(|c| c == "frame-time.png"));
//! ```
//!
//! The backend is a [`Backend`]: the CPU renderer ([`CpuBackend`]) or the
//! GPU kernel ([`GpuBackend`]), chosen by [`BackendKind`] and started by
//! [`start_backend`]; `auto` takes a hardware GPU when there is one
//! ([`raymarch_gpu::choose_backend`]).
#![warn(missing_docs)]

pub mod backend;
pub mod charts;
pub mod machine;
pub mod markdown;
pub mod results;
mod run;
pub mod spec;

pub use backend::{start as start_backend, Backend, BackendKind, BenchFrame, CpuBackend, GpuBackend, Job};
pub use machine::Machine;
pub use results::{Case, Counts, PhasesMs, Results, Skipped, Summary};
pub use run::{object_count, run, run_on, BenchConfig, Progress, DEFAULT_SIZE};
pub use spec::{parse_size, FrameSize, SceneSpec};

use std::path::{Path, PathBuf};

/// Why a benchmark did not finish.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    /// The configuration makes no sense (no scenes, zero runs, ...).
    #[error("{0}")]
    Config(String),
    /// A scene did not load or compile.
    #[error("scene {0}: {1}")]
    Scene(String, String),
    /// The backend cannot render this scene (the case is skipped).
    #[error("unsupported: {0}")]
    Unsupported(String),
    /// A frame did not render.
    #[error("render failed: {0}")]
    Render(String),
    /// A chart could not be drawn.
    #[error("chart {0}")]
    Chart(String),
    /// An output could not be written.
    #[error("cannot write {}: {source}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// The reason.
        source: std::io::Error,
    },
}

/// Writes `bytes` to `path` (via a temporary file in the same folder, then a rename).
pub(crate) fn write_file(path: &Path, bytes: &[u8]) -> Result<(), BenchError> {
    raymarch::render::film::write_bytes_atomic(path, bytes).map_err(|e| BenchError::Write {
        path: path.to_path_buf(),
        source: std::io::Error::other(e.to_string()),
    })
}

/// Writes `results.json`, `results.md` and the charts into `dir` (created
/// if missing); returns the results with their chart file names filled in.
pub fn write_outputs(dir: &Path, mut results: Results) -> Result<Results, BenchError> {
    write_report(dir, &mut results)?;
    let json = serde_json::to_string_pretty(&results).expect("results serialize");
    write_file(&dir.join("results.json"), format!("{json}\n").as_bytes())?;
    Ok(results)
}

/// Writes `results.md` and the charts (not `results.json`) into `dir`,
/// created if missing, and fills in `results.charts`.
pub fn write_report(dir: &Path, results: &mut Results) -> Result<(), BenchError> {
    std::fs::create_dir_all(dir).map_err(|source| BenchError::Write {
        path: dir.to_path_buf(),
        source,
    })?;
    results.charts = charts::write_all(dir, results)?;
    write_file(&dir.join("results.md"), markdown::render(results).as_bytes())
}
