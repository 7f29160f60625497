//! The results of a benchmark: what `results.json` holds, and what the
//! markdown and the charts are made from.

use crate::machine::Machine;
use serde::{Deserialize, Serialize};

/// Version of the `results.json` layout.
pub const FORMAT: u32 = 1;

/// A whole benchmark run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Results {
    /// Layout version ([`FORMAT`]).
    pub format: u32,
    /// Where and when it ran, and the command line.
    pub machine: Machine,
    /// What was asked for.
    pub settings: RunSettings,
    /// One entry per scene × accelerator × thread count, in the order run.
    pub cases: Vec<Case>,
    /// Scene × accelerator pairs the backend could not render, and why.
    #[serde(default)]
    pub skipped: Vec<Skipped>,
    /// Chart files written beside `results.json` (SVG and PNG), relative names.
    #[serde(default)]
    pub charts: Vec<String>,
}

/// The settings shared by every case.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSettings {
    /// Backend name (`cpu`, `gpu`).
    pub backend: String,
    /// The device the backend ran on.
    pub device: String,
    /// The backend's one-time setup (the GPU's shader compile), ms.
    #[serde(default)]
    pub setup_ms: f64,
    /// Image size for every scene, or `None` when each scene used its own.
    pub size: Option<[u32; 2]>,
    /// Frames rendered and thrown away before timing, per case.
    pub warmup: usize,
    /// Timed frames per case.
    pub runs: usize,
}

/// A case the backend could not render (e.g. a mesh on the GPU).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Skipped {
    /// Short scene name.
    pub scene: String,
    /// Accelerator.
    pub accel: String,
    /// The backend's reason.
    pub reason: String,
}

/// Minimum, median and maximum of the timed frames, in milliseconds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The median (mean of the middle two for an even count).
    pub median: f64,
    /// The fastest frame.
    pub min: f64,
    /// The slowest frame.
    pub max: f64,
}

impl Summary {
    /// Summarizes `xs` (empty: all zero).
    pub fn of(xs: &[f64]) -> Summary {
        if xs.is_empty() {
            return Summary::default();
        }
        let mut v = xs.to_vec();
        v.sort_by(f64::total_cmp);
        let n = v.len();
        let median = if n % 2 == 1 {
            v[n / 2]
        } else {
            0.5 * (v[n / 2 - 1] + v[n / 2])
        };
        Summary {
            median,
            min: v[0],
            max: v[n - 1],
        }
    }
}

/// Time by phase, in thread-milliseconds per frame (mean over the runs).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhasesMs {
    /// Re-pruning the cells for the frame's pose (`--accel cells` on an
    /// animated scene, CPU backend), wall-clock ms; 0 for a static scene,
    /// whose cells are built once ([`Case::accel_build_ms`]).
    #[serde(default)]
    pub pruning: f64,
    /// Marching primary rays.
    pub primary: f64,
    /// Normals and the material at the hit.
    pub normals: f64,
    /// Soft-shadow rays.
    pub shadows: f64,
    /// Ambient occlusion.
    pub ao: f64,
    /// The BRDF, fog, sky and tone mapping.
    pub shading: f64,
}

impl PhasesMs {
    /// The phase names, in the order of [`PhasesMs::values`].
    pub const NAMES: [&'static str; 6] = ["pruning", "primary", "normals", "shadows", "ao", "shading"];

    /// The phase times in the order of [`PhasesMs::NAMES`].
    pub fn values(&self) -> [f64; 6] {
        [
            self.pruning,
            self.primary,
            self.normals,
            self.shadows,
            self.ao,
            self.shading,
        ]
    }

    /// Sum of the phases.
    pub fn total(&self) -> f64 {
        self.values().iter().sum()
    }
}

/// What one frame did (the same for every run of a case).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Counts {
    /// Primary rays traced.
    pub primary_rays: u64,
    /// Shadow rays traced.
    pub shadow_rays: u64,
    /// Primary rays that hit a surface.
    pub hits: u64,
    /// Sphere-tracing steps of primary rays.
    pub primary_steps: u64,
    /// Steps of shadow rays.
    pub shadow_steps: u64,
    /// Distance evaluations that refined primary hits onto the surface.
    #[serde(default)]
    pub refine_steps: u64,
    /// Primitive distance evaluations, all phases.
    pub evals: u64,
    /// Accelerator nodes visited, all phases.
    pub visits: u64,
}

impl Counts {
    /// Primary plus shadow rays.
    pub fn rays(&self) -> u64 {
        self.primary_rays + self.shadow_rays
    }
    /// Primary plus shadow steps.
    pub fn steps(&self) -> u64 {
        self.primary_steps + self.shadow_steps
    }
}

/// One scene × accelerator × thread count.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Case {
    /// Short scene name (file stem, or `random-1000`).
    pub scene: String,
    /// Where the scene came from (a path, or the generator, count and seed).
    pub source: String,
    /// Primitives in the compiled scene (nodes with a shape code), the ground included.
    pub objects: usize,
    /// Nodes in the compiled scene.
    pub nodes: usize,
    /// Accelerator.
    pub accel: String,
    /// Backend.
    pub backend: String,
    /// Worker threads the renderer used.
    pub threads: usize,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel.
    pub samples: u32,
    /// Reading (or generating), parsing and validating the scene, ms.
    pub load_ms: f64,
    /// Compiling the tree into the node array (no accelerator), ms.
    pub compile_ms: f64,
    /// Building the accelerator over the compiled nodes, ms, once for the
    /// scene and accelerator, on the most threads of the bench's cases
    /// (every core where one asks for 0).
    pub accel_build_ms: f64,
    /// The backend's preparation per case (the GPU upload; 0 on the CPU), ms.
    pub prepare_ms: f64,
    /// Frame time over the timed runs, ms.
    pub frame_ms: Summary,
    /// The same frames by the device's timestamps, ms (GPU adapters with timestamp queries).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_ms: Option<Summary>,
    /// Every timed frame, ms, in order.
    pub runs_ms: Vec<f64>,
    /// Time by phase (thread-ms, mean over the runs).
    pub phases_ms: PhasesMs,
    /// Rays, steps, evaluations and visits of one frame.
    pub counts: Counts,
    /// Primitive evaluations per ray (evals / (primary + shadow rays)).
    pub evals_per_ray: f64,
    /// Sphere-tracing steps per ray (steps / rays).
    pub steps_per_ray: f64,
}
