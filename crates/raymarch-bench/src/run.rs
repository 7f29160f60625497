//! Running every scene × accelerator × thread count.

use crate::backend::{Backend, BackendKind, Job};
use crate::machine::Machine;
use crate::results::{Case, Counts, PhasesMs, Results, RunSettings, Skipped, Summary, FORMAT};
use crate::spec::SceneSpec;
use crate::BenchError;
use raymarch::accel::AccelKind;
use raymarch::compile::CompileLimits;
use raymarch::field::CompiledSdf;
use raymarch::render::{Phases, RenderStats};
use std::path::Path;
use std::time::Instant;

/// What to benchmark and how.
#[derive(Clone, Debug)]
pub struct BenchConfig {
    /// Scenes, in order.
    pub scenes: Vec<SceneSpec>,
    /// Accelerators, in order.
    pub accels: Vec<AccelKind>,
    /// Worker thread counts, in order (0: every core).
    pub threads: Vec<usize>,
    /// Who renders.
    pub backend: BackendKind,
    /// Image size for every scene (`None`: each scene's own).
    pub size: Option<(u32, u32)>,
    /// Frames thrown away before timing, per case.
    pub warmup: usize,
    /// Timed frames per case (at least 1).
    pub runs: usize,
    /// The command line, recorded in the results.
    pub command_line: String,
    /// How scene files are loaded (whether mesh paths may leave their directory).
    pub load: raymarch::scene::LoadOptions,
}

/// Default image size of a benchmark frame.
pub const DEFAULT_SIZE: (u32, u32) = (320, 180);

impl Default for BenchConfig {
    /// The reference scenes in `scenes/` plus `random:{10,100,1000}`, every
    /// accelerator, 1 thread and every core, 320×180, 1 warm-up and 5 runs.
    fn default() -> Self {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let mut threads = vec![1, cores];
        threads.dedup();
        BenchConfig {
            scenes: crate::spec::default_scenes(Path::new("scenes")),
            accels: vec![AccelKind::Naive, AccelKind::Bvh, AccelKind::Kdtree, AccelKind::Cells],
            threads,
            backend: BackendKind::Cpu,
            size: Some(DEFAULT_SIZE),
            warmup: 1,
            runs: 5,
            command_line: String::new(),
            load: Default::default(),
        }
    }
}

impl BenchConfig {
    /// Number of cases: scenes × accelerators × thread counts.
    pub fn cases(&self) -> usize {
        self.scenes.len() * self.accels.len() * self.threads.len()
    }

    fn check(&self) -> Result<(), BenchError> {
        let empty = |what: &str| Err(BenchError::Config(format!("no {what} to benchmark")));
        if self.scenes.is_empty() {
            return empty("scenes");
        }
        if self.accels.is_empty() {
            return empty("accelerators");
        }
        if self.threads.is_empty() {
            return empty("thread counts");
        }
        if self.runs == 0 {
            return Err(BenchError::Config("--runs must be at least 1".into()));
        }
        if let Some((w, h)) = self.size {
            if w == 0 || h == 0 {
                return Err(BenchError::Config(format!("--size must be positive, got {w}x{h}")));
            }
        }
        Ok(())
    }
}

/// Where a run is: called before each case and once at the end.
#[derive(Clone, Copy, Debug)]
pub struct Progress<'a> {
    /// Cases finished.
    pub done: usize,
    /// Cases in all.
    pub total: usize,
    /// The case about to run (`showcase naive 2t`), empty at the end.
    pub case: &'a str,
}

/// The primitives of a compiled scene: nodes with a shape code.
pub fn object_count(sdf: &CompiledSdf) -> usize {
    sdf.nodes.iter().filter(|n| raymarch::op::is_leaf(n.op)).count()
}

fn ms(s: f64) -> f64 {
    s * 1e3
}

fn ratio(a: u64, b: u64) -> f64 {
    if b == 0 {
        0.0
    } else {
        a as f64 / b as f64
    }
}

/// Runs the benchmark on a new backend of `config.backend`; `progress`
/// hears of each case as it starts.
pub fn run(config: &BenchConfig, progress: &mut dyn FnMut(Progress)) -> Result<Results, BenchError> {
    let (mut backend, _) = crate::backend::start(config.backend)?;
    run_on(config, backend.as_mut(), progress)
}

/// [`run`] on a backend the caller started (`config.backend` is ignored).
/// A backend that ignores threads runs each scene and accelerator once.
/// Cases the backend cannot render are listed in [`Results::skipped`].
pub fn run_on(
    config: &BenchConfig,
    backend: &mut dyn Backend,
    progress: &mut dyn FnMut(Progress),
) -> Result<Results, BenchError> {
    config.check()?;
    let machine = Machine::detect(&config.command_line);
    let thread_counts = if backend.uses_threads() {
        config.threads.clone()
    } else {
        vec![0]
    };
    // The accelerator is built once a scene and accelerator, on the most
    // threads its cases use (0: every core).
    let build_threads = if thread_counts.contains(&0) {
        0
    } else {
        thread_counts.iter().copied().max().unwrap_or(0)
    };
    let total = config.scenes.len() * config.accels.len() * thread_counts.len();
    let mut cases = Vec::with_capacity(total);
    let mut skipped = Vec::new();
    for spec in &config.scenes {
        let loaded = spec.load_with(&config.load)?;
        let mut settings = loaded.scene.render;
        if let Some((w, h)) = config.size {
            settings.width = w;
            settings.height = h;
        }
        settings
            .validate()
            .map_err(|(f, m)| BenchError::Scene(spec.to_string(), format!("render.{f}: {m}")))?;
        for &accel in &config.accels {
            settings.accel = accel;
            let t = Instant::now();
            let mut sdf = CompiledSdf::with(
                &loaded.scene.root,
                loaded.scene.materials().to_vec(),
                AccelKind::Naive,
                CompileLimits::default(),
            )
            .map_err(|e| BenchError::Scene(spec.to_string(), e.to_string()))?;
            let compile = t.elapsed().as_secs_f64();
            let t = Instant::now();
            raymarch::render::on_threads(build_threads, || sdf.build_accels(accel))
                .map_err(|e| BenchError::Render(e.to_string()))?;
            let build = t.elapsed().as_secs_f64();
            let objects = object_count(&sdf);
            for &threads in &thread_counts {
                let label = if backend.uses_threads() {
                    format!("{} {accel} {threads}t", loaded.name)
                } else {
                    format!("{} {accel}", loaded.name)
                };
                progress(Progress {
                    done: cases.len() + skipped.len(),
                    total,
                    case: &label,
                });
                let job = Job {
                    scene: &loaded.scene,
                    sdf: &sdf,
                    settings: &settings,
                    threads,
                };
                let prepare = match backend.prepare(&job) {
                    Ok(s) => s,
                    Err(BenchError::Unsupported(reason)) => {
                        skipped.push(Skipped {
                            scene: loaded.name.clone(),
                            accel: accel.to_string(),
                            reason,
                        });
                        continue;
                    }
                    Err(e) => return Err(e),
                };
                for _ in 0..config.warmup {
                    backend.frame(&job, false)?;
                }
                // An animation re-prunes its cells every frame: each timed
                // frame poses the scene 1/24 s later, and that is its
                // pruning phase, part of its frame time.
                let repose = backend.poses_each_frame() && sdf.tree.is_animated() && sdf.cells.is_some();
                let mut frames: Vec<RenderStats> = Vec::with_capacity(config.runs);
                let mut device_ms = Vec::new();
                let mut pruning = 0.0;
                for i in 0..config.runs {
                    let posed = if repose {
                        // On the case's threads, as `raymarch render` poses.
                        let t = Instant::now();
                        let time = settings.time + (i + 1) as f32 / 24.0;
                        raymarch::render::on_threads(threads, || sdf.set_time(time))
                            .map_err(|e| BenchError::Render(e.to_string()))?;
                        t.elapsed().as_secs_f64()
                    } else {
                        0.0
                    };
                    let job = Job {
                        scene: &loaded.scene,
                        sdf: &sdf,
                        settings: &settings,
                        threads,
                    };
                    let mut f = backend.frame(&job, false)?;
                    f.stats.wall_seconds += posed;
                    pruning += posed;
                    device_ms.extend(f.device_seconds.map(ms));
                    frames.push(f.stats);
                }
                if repose {
                    sdf.set_time(settings.time);
                }
                let runs_ms: Vec<f64> = frames.iter().map(|f| ms(f.wall_seconds)).collect();
                // Time by phase from one more frame, with the clock on.
                let phases = if backend.times_phases() {
                    let job = Job {
                        scene: &loaded.scene,
                        sdf: &sdf,
                        settings: &settings,
                        threads,
                    };
                    backend.frame(&job, true)?.stats.phases
                } else {
                    Phases::default()
                };
                let k = 1e3 / frames.len() as f64;
                let last = frames.last().expect("runs >= 1");
                let counts = Counts {
                    primary_rays: last.primary_rays,
                    shadow_rays: last.shadow_rays,
                    hits: last.hits,
                    primary_steps: last.primary_steps,
                    shadow_steps: last.shadow_steps,
                    refine_steps: last.refine_steps,
                    evals: last.evals,
                    visits: last.visits,
                };
                cases.push(Case {
                    scene: loaded.name.clone(),
                    source: loaded.source.clone(),
                    objects,
                    nodes: sdf.nodes.len(),
                    accel: accel.to_string(),
                    backend: backend.name().to_string(),
                    threads: if backend.uses_threads() { last.threads } else { threads },
                    width: settings.width,
                    height: settings.height,
                    samples: settings.samples,
                    load_ms: ms(loaded.load_seconds),
                    compile_ms: ms(compile),
                    accel_build_ms: ms(build),
                    prepare_ms: ms(prepare),
                    frame_ms: Summary::of(&runs_ms),
                    device_ms: (device_ms.len() == runs_ms.len()).then(|| Summary::of(&device_ms)),
                    runs_ms,
                    phases_ms: PhasesMs {
                        pruning: pruning * k,
                        primary: ms(phases.primary),
                        normals: ms(phases.normals),
                        shadows: ms(phases.shadows),
                        ao: ms(phases.ao),
                        shading: ms(phases.shading),
                    },
                    evals_per_ray: ratio(counts.evals, counts.rays()),
                    steps_per_ray: ratio(counts.steps(), counts.rays()),
                    counts,
                });
            }
        }
    }
    progress(Progress {
        done: total,
        total,
        case: "",
    });
    Ok(Results {
        format: FORMAT,
        machine,
        settings: RunSettings {
            backend: backend.name().to_string(),
            device: backend.device(),
            setup_ms: ms(backend.setup_seconds()),
            size: config.size.map(|(w, h)| [w, h]),
            warmup: config.warmup,
            runs: config.runs,
        },
        cases,
        skipped,
        charts: Vec::new(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_takes_the_middle() {
        let s = Summary::of(&[3.0, 1.0, 2.0]);
        assert_eq!((s.median, s.min, s.max), (2.0, 1.0, 3.0));
        assert_eq!(Summary::of(&[4.0, 1.0, 2.0, 3.0]).median, 2.5);
    }

    #[test]
    fn bad_configs_are_refused() {
        let base = BenchConfig {
            scenes: vec![SceneSpec::Showcase],
            accels: vec![AccelKind::Naive],
            threads: vec![1],
            size: Some((8, 8)),
            runs: 1,
            warmup: 0,
            ..Default::default()
        };
        let none = |_: Progress| {};
        for bad in [
            BenchConfig {
                runs: 0,
                ..base.clone()
            },
            BenchConfig {
                threads: vec![],
                ..base.clone()
            },
            BenchConfig {
                size: Some((0, 4)),
                ..base.clone()
            },
        ] {
            assert!(matches!(run(&bad, &mut { none }), Err(BenchError::Config(_))));
        }
        let r = run(&base, &mut { none }).unwrap();
        assert_eq!(r.cases.len(), 1);
        let c = &r.cases[0];
        assert_eq!(c.counts.primary_rays, 64);
        assert!(c.frame_ms.min <= c.frame_ms.median && c.frame_ms.median <= c.frame_ms.max);
    }
}
