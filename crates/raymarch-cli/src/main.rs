//! The `raymarch` command: flag parsing only; the libraries do the work.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use raymarch::accel::AccelKind;
use raymarch::render::{self, film, RenderError, RenderOptions};
use raymarch::scene::{self, Scene};
use raymarch_gpu::{GpuError, GpuRenderer};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

/// Exit codes: 0 ok, 1 render or output failure, 2 bad input, 3 timeout.
const EXIT_FAILURE: u8 = 1;
const EXIT_BAD_INPUT: u8 = 2;
const EXIT_TIMEOUT: u8 = 3;

#[derive(Parser)]
#[command(name = "raymarch", version, about = "Render scenes of signed distance functions by sphere tracing", long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a scene to PNG, with optional depth, normal and step-count AOVs (OpenEXR)
    Render(RenderArgs),
    /// Print the JSON Schema of the scene file format
    Schema,
    /// Describe a scene: node count, bounds, exactness and Lipschitz notes
    Info {
        /// Scene file (JSON); the built-in showcase when omitted
        scene: Option<PathBuf>,
        #[command(flatten)]
        paths: PathArgs,
    },
    /// Generate a scene file with N objects (seeded, reproducible), for the figures
    Gen {
        /// Family: random (spheres and boxes in a fixed volume), city (boxes and cylinders on a grid),
        /// blob (smooth-unioned spheres)
        #[arg(long, default_value = "random")]
        family: raymarch::generate::Family,
        /// Number of objects
        #[arg(short = 'n', long, default_value_t = 1000)]
        count: usize,
        /// Random seed
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Output scene file (JSON); standard output when omitted
        #[arg(short, long)]
        output: Option<PathBuf>,
    },
    /// Benchmark scenes × accelerators × threads; write results.json, results.md and charts
    Bench(BenchArgs),
    /// Open a window that renders the scene continuously, reloads it when the file changes and plays
    /// its animation (controls: see the README)
    View(ViewArgs),
}

#[derive(clap::Args)]
struct ViewArgs {
    /// Scene file (JSON), watched for changes; the built-in showcase scene when omitted
    scene: Option<PathBuf>,
    /// Who renders: auto (a hardware GPU if one can present to the window, else the CPU), cpu, or gpu
    /// (any adapter, software drivers such as lavapipe included)
    #[arg(long, value_enum, default_value = "auto")]
    backend: ViewBackendArg,
    /// Window width in pixels (default: the scene's render.width)
    #[arg(long)]
    width: Option<u32>,
    /// Window height in pixels (default: the scene's render.height)
    #[arg(long)]
    height: Option<u32>,
    /// Accelerator for large unions (default: the scene's; kdtree is CPU only)
    #[arg(long, value_enum)]
    accel: Option<AccelArg>,
    /// Hide the overlay (frame times, settings, errors); F1 toggles it
    #[arg(long)]
    no_overlay: bool,
    /// Run this many frames, then exit 0 (automation); the animation is then paused at --time
    #[arg(long, value_name = "N")]
    frames: Option<u64>,
    /// With --frames: write the last frame (full resolution) to this PNG, atomically
    #[arg(long, value_name = "FILE.png", requires = "frames")]
    screenshot: Option<PathBuf>,
    /// After each load of the scene (0: the first; then one per change of the file, failed ones
    /// included) write a screenshot to this pattern, %d or %04d being the load's number
    #[arg(long, value_name = "PATTERN")]
    reload_screenshots: Option<String>,
    /// With --reload-screenshots: exit 0 after the screenshot of load N
    #[arg(long, value_name = "N", requires = "reload_screenshots")]
    exit_after_load: Option<u32>,
    /// Animation time in seconds to start at (default: the scene's render.time)
    #[arg(long, value_name = "SECONDS")]
    time: Option<f32>,
    /// Start with the animation paused (Space toggles)
    #[arg(long)]
    paused: bool,
    /// CPU backend: while the view moves, render at 1/N of the window's resolution (refined while still)
    #[arg(long, value_name = "N", default_value_t = 4)]
    cpu_scale: u32,
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum ViewBackendArg {
    Auto,
    Cpu,
    Gpu,
}

/// Where the files a scene refers to may be.
#[derive(clap::Args, Clone, Copy)]
struct PathArgs {
    /// Let mesh paths lead outside the scene file's directory (absolute paths, `..`, symbolic links)
    #[arg(long)]
    allow_outside_paths: bool,
}

impl From<PathArgs> for scene::LoadOptions {
    fn from(a: PathArgs) -> Self {
        scene::LoadOptions {
            allow_outside_paths: a.allow_outside_paths,
        }
    }
}

#[derive(clap::Args)]
struct BenchArgs {
    /// Scene files, or generated scenes `random:N`, `city:N`, `blob:N` (seed 1; `family:N:SEED` for another).
    /// Default: scenes/*.json, random:10, random:100 and random:1000
    #[arg(long, num_args = 1.., value_name = "SCENE")]
    scenes: Vec<raymarch_bench::SceneSpec>,
    /// Accelerators (default: naive bvh kdtree)
    #[arg(long, value_enum, num_args = 1..)]
    accel: Vec<AccelArg>,
    /// Worker thread counts, 0 for every core (default: 1 and every core)
    #[arg(long, num_args = 1..)]
    threads: Vec<usize>,
    /// Who renders: cpu, gpu (the best adapter, software drivers such as lavapipe included), or auto
    /// (a hardware GPU when there is one, else the CPU, said in one line). On the GPU the thread
    /// counts do not apply and the default accelerators are naive and bvh
    #[arg(long, value_enum, default_value = "cpu")]
    backend: BackendArg,
    /// Frame size WxH for every scene, or `scene` for each scene's own
    #[arg(long, value_name = "WxH", default_value = "320x180", value_parser = raymarch_bench::parse_size)]
    size: raymarch_bench::FrameSize,
    /// Timed frames per combination
    #[arg(long, default_value_t = 5)]
    runs: usize,
    /// Untimed frames before the timed ones, per combination
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// Output folder (created if missing)
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    /// No progress bar
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    paths: PathArgs,
}

#[derive(clap::Args)]
struct RenderArgs {
    /// Scene file (JSON); the built-in showcase scene when omitted
    scene: Option<PathBuf>,
    /// Output PNG (8-bit sRGB); with --frames, a pattern such as out_%04d.png (%04d: the frame number)
    #[arg(short, long, default_value = "render.png")]
    output: PathBuf,
    /// The instant to render, in seconds: poses the animated nodes (overrides the scene's render.time)
    #[arg(long, value_name = "SECONDS", conflicts_with = "frames")]
    time: Option<f32>,
    /// Render frames A..B (both included) of the animation, frame i at time i / FPS; the outputs
    /// must then hold a frame number pattern (%04d) unless the range is one frame
    #[arg(long, value_name = "A..B")]
    frames: Option<render::frames::FrameRange>,
    /// Frames per second of --frames
    #[arg(long, default_value_t = 24.0, requires = "frames")]
    fps: f32,
    /// Image width in pixels (overrides the scene)
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels (overrides the scene)
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel, on a stratified grid (overrides the scene)
    #[arg(long)]
    samples: Option<u32>,
    /// Worker threads of the CPU backend (default: every core)
    #[arg(long, default_value_t = 0)]
    threads: usize,
    /// Who renders: cpu, gpu (the best adapter, software drivers such as lavapipe included), or auto
    /// (a hardware GPU when there is one and the scene fits it, else the CPU, said in one line)
    #[arg(long, value_enum, default_value = "auto")]
    backend: BackendArg,
    /// Accelerator for large unions (overrides the scene)
    #[arg(long, value_enum)]
    accel: Option<AccelArg>,
    /// Write camera-space depth (channel Z, +inf on a miss) as 32-bit OpenEXR
    #[arg(long, value_name = "FILE.exr")]
    depth: Option<PathBuf>,
    /// Write world-space normals (RGB = XYZ) as 32-bit OpenEXR
    #[arg(long, value_name = "FILE.exr")]
    normals: Option<PathBuf>,
    /// Write primary-ray step counts (channel Y) as 32-bit OpenEXR
    #[arg(long, value_name = "FILE.exr")]
    steps: Option<PathBuf>,
    /// Write render statistics (rays, steps, evaluations, time by phase) as JSON
    #[arg(long, value_name = "FILE.json")]
    stats: Option<PathBuf>,
    /// Turn soft shadows off (overrides the scene)
    #[arg(long)]
    no_shadows: bool,
    /// Turn ambient occlusion off (overrides the scene)
    #[arg(long)]
    no_ao: bool,
    /// Stop after this many seconds (exit code 3; existing outputs are kept)
    #[arg(long, value_name = "SECONDS")]
    timeout: Option<f64>,
    /// No progress bar
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    paths: PathArgs,
}

#[derive(Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
enum BackendArg {
    Cpu,
    Gpu,
    Auto,
}

impl From<BackendArg> for raymarch_bench::BackendKind {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Cpu => raymarch_bench::BackendKind::Cpu,
            BackendArg::Gpu => raymarch_bench::BackendKind::Gpu,
            BackendArg::Auto => raymarch_bench::BackendKind::Auto,
        }
    }
}

#[derive(Clone, Copy, clap::ValueEnum)]
enum AccelArg {
    Naive,
    Bvh,
    Kdtree,
}

impl From<AccelArg> for AccelKind {
    fn from(a: AccelArg) -> Self {
        match a {
            AccelArg::Naive => AccelKind::Naive,
            AccelArg::Bvh => AccelKind::Bvh,
            AccelArg::Kdtree => AccelKind::Kdtree,
        }
    }
}

/// The failure of a render stopped by `--timeout`.
fn timed_out_failure(a: &RenderArgs) -> Failure {
    Failure(
        EXIT_TIMEOUT,
        format!("timed out after {} s; no output was written", a.timeout.unwrap_or(0.0)),
    )
}

/// An error and the exit code it maps to.
struct Failure(u8, String);

fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure(EXIT_BAD_INPUT, e.to_string())
}

fn failure(e: impl std::error::Error) -> Failure {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let s_msg = s.to_string();
        if !msg.contains(&s_msg) {
            msg.push_str(&format!(": {s_msg}"));
        }
        src = s.source();
    }
    Failure(EXIT_FAILURE, msg)
}

/// Outputs go into existing directories only: none is ever created.
fn check_output_dir(p: &Path) -> Result<(), Failure> {
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(bad_input(format!(
            "cannot write {}: directory {} does not exist",
            p.display(),
            dir.display()
        )));
    }
    Ok(())
}

fn load_scene(path: Option<&Path>, paths: PathArgs) -> Result<Scene, Failure> {
    let scene = match path {
        Some(p) => scene::load_with(p, &paths.into()).map_err(|e| bad_input(format!("{}: {e}", p.display())))?,
        None => scene::parse(raymarch::scenes::SHOWCASE).map_err(|e| bad_input(format!("built-in showcase: {e}")))?,
    };
    for w in scene.warnings() {
        eprintln!("warning: {w}");
    }
    Ok(scene)
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Render(args) => cmd_render(args),
        Command::Schema => {
            println!(
                "{}",
                serde_json::to_string_pretty(&scene::schema()).expect("schema serializes")
            );
            Ok(())
        }
        Command::Info { scene, paths } => cmd_info(scene.as_deref(), paths),
        Command::Gen {
            family,
            count,
            seed,
            output,
        } => cmd_gen(family, count, seed, output.as_deref()),
        Command::Bench(args) => cmd_bench(args),
        Command::View(args) => cmd_view(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(Failure(code, msg)) => {
            eprintln!("error: {msg}");
            ExitCode::from(code)
        }
    }
}

fn cmd_render(a: RenderArgs) -> Result<(), Failure> {
    // The timeout covers the whole command: loading, compiling, rendering.
    let cancel = Arc::new(AtomicBool::new(false));
    let timed_out = Arc::new(AtomicBool::new(false));
    if let Some(secs) = a.timeout {
        let limit = Duration::try_from_secs_f64(secs)
            .ok()
            .filter(|d| !d.is_zero() && d.as_secs() <= 1_000_000_000);
        let Some(limit) = limit else {
            return Err(bad_input(format!("--timeout must be in (0, 1e9] seconds, got {secs}")));
        };
        let (c, t) = (cancel.clone(), timed_out.clone());
        std::thread::spawn(move || {
            std::thread::sleep(limit);
            t.store(true, Ordering::SeqCst);
            c.store(true, Ordering::SeqCst);
        });
    }
    let scene = load_scene(a.scene.as_deref(), a.paths)?;
    let mut settings = scene.render;
    if let Some(w) = a.width {
        settings.width = w;
    }
    if let Some(h) = a.height {
        settings.height = h;
    }
    if let Some(s) = a.samples {
        settings.samples = s;
    }
    if let Some(k) = a.accel {
        settings.accel = k.into();
    }
    settings.shadows &= !a.no_shadows;
    settings.ao &= !a.no_ao;
    if let Some(t) = a.time {
        settings.time = t;
    }
    settings
        .validate()
        .map_err(|(f, m)| bad_input(format!("render.{f}: {m}")))?;
    if !(a.fps.is_finite() && a.fps > 0.0 && a.fps <= 1e6) {
        return Err(bad_input(format!("--fps must be in (0, 1e6], got {}", a.fps)));
    }
    // One frame at `settings.time`, or each frame of the range at its time.
    let frames: Vec<(Option<u32>, f32)> = match a.frames {
        None => vec![(None, settings.time)],
        Some(r) => r.iter().map(|i| (Some(i), r.time(i, a.fps))).collect(),
    };
    let outputs = [
        Some(&a.output),
        a.depth.as_ref(),
        a.normals.as_ref(),
        a.steps.as_ref(),
        a.stats.as_ref(),
    ];
    // Refuse before rendering if an output cannot be written.
    for p in outputs.into_iter().flatten() {
        let text = p.to_string_lossy();
        if frames.len() > 1 && !render::frames::has_pattern(&text) {
            return Err(bad_input(format!(
                "{}: --frames {} renders {} frames, so the output needs a frame number pattern such as %04d",
                p.display(),
                a.frames.map(|r| r.to_string()).unwrap_or_default(),
                frames.len()
            )));
        }
        check_output_dir(p)?;
    }
    let mut sdf = scene.compile(settings.accel);
    if timed_out.load(Ordering::SeqCst) {
        return Err(timed_out_failure(&a));
    }
    // One renderer for every frame: the shader compiles once.
    let mut gpu = match a.backend {
        BackendArg::Cpu => None,
        BackendArg::Gpu => Some(GpuRenderer::new().map_err(failure)?),
        BackendArg::Auto => match raymarch_gpu::open_hardware() {
            Ok(g) => Some(g),
            Err(e) => {
                if !a.quiet {
                    eprintln!("backend auto: {}; rendering on the CPU", e.why_not());
                }
                None
            }
        },
    };
    for (frame, time) in frames {
        settings.time = time;
        sdf.set_time(time);
        let at = |p: &PathBuf| -> Result<PathBuf, Failure> {
            match frame {
                Some(i) if render::frames::has_pattern(&p.to_string_lossy()) => {
                    render::frames::frame_path(&p.to_string_lossy(), i)
                        .map(PathBuf::from)
                        .map_err(bad_input)
                }
                _ => Ok(p.clone()),
            }
        };
        let paths = FramePaths {
            output: at(&a.output)?,
            depth: a.depth.as_ref().map(at).transpose()?,
            normals: a.normals.as_ref().map(at).transpose()?,
            steps: a.steps.as_ref().map(at).transpose()?,
            stats: a.stats.as_ref().map(at).transpose()?,
        };
        let frame = Frame {
            scene: &scene,
            sdf: &sdf,
            settings: &settings,
        };
        render_frame(&a, &frame, &paths, &mut gpu, &cancel, &timed_out)?;
    }
    Ok(())
}

/// The outputs of one frame.
struct FramePaths {
    output: PathBuf,
    depth: Option<PathBuf>,
    normals: Option<PathBuf>,
    steps: Option<PathBuf>,
    stats: Option<PathBuf>,
}

/// What one frame renders: the scene, compiled and posed at its time, and the settings.
struct Frame<'a> {
    scene: &'a Scene,
    sdf: &'a raymarch::field::CompiledSdf,
    settings: &'a raymarch::render::RenderSettings,
}

fn render_frame(
    a: &RenderArgs,
    frame: &Frame,
    out: &FramePaths,
    gpu: &mut Option<GpuRenderer>,
    cancel: &AtomicBool,
    timed_out: &AtomicBool,
) -> Result<(), Failure> {
    let Frame { scene, sdf, settings } = *frame;

    let bar = ProgressBar::with_draw_target(
        Some(settings.width as u64 * settings.height as u64),
        ProgressDrawTarget::hidden(),
    );
    bar.set_style(
        ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {percent}% ({eta} left)")
            .expect("valid template"),
    );
    let start = Instant::now();
    let shown = AtomicBool::new(false);
    let progress = |done: u64, _total: u64| {
        if a.quiet {
            return;
        }
        // Only renders longer than about a second get a bar.
        if !shown.load(Ordering::Relaxed)
            && start.elapsed() > Duration::from_millis(800)
            && !shown.swap(true, Ordering::Relaxed)
        {
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_position(done);
    };
    let notice = |msg: String| {
        if !a.quiet {
            eprintln!("{msg}");
        }
    };
    let opts = RenderOptions {
        threads: a.threads,
        aovs: a.depth.is_some() || a.normals.is_some() || a.steps.is_some(),
        timing: a.stats.is_some(),
        progress: Some(&progress),
        cancel: Some(cancel),
    };
    let render_error = |e: RenderError| match e {
        RenderError::Cancelled if timed_out.load(Ordering::SeqCst) => timed_out_failure(a),
        e @ (RenderError::Settings(..) | RenderError::Camera(..)) => bad_input(e),
        e => failure(e),
    };
    let mut gpu_result = None;
    if let Some(g) = gpu.as_mut() {
        match g.render_with(scene, sdf, settings, &opts) {
            Ok(r) => {
                if a.backend == BackendArg::Auto {
                    notice(format!("backend auto: the GPU, {}", g.adapter_info()));
                }
                gpu_result = Some(Ok(r));
            }
            Err(e) if a.backend == BackendArg::Auto && e.is_unsupported_scene() => {
                notice(format!("backend auto: {e}; rendering on the CPU"));
                *gpu = None;
            }
            Err(GpuError::Settings(e)) => gpu_result = Some(Err(render_error(e))),
            Err(e) => gpu_result = Some(Err(failure(e))),
        }
    }
    let backend = if gpu_result.as_ref().is_some_and(|r| r.is_ok()) {
        "gpu"
    } else {
        "cpu"
    };
    // (film, stats as JSON, a one-line summary of who rendered it and how long it took)
    let rendered = match gpu_result {
        Some(r) => r.map(|(film, st)| {
            let summary = format!(
                "gpu {}, {}: {:.3} s (frame {:.1} ms, upload {:.1} ms, shader compile {:.0} ms)",
                st.adapter,
                st.accel,
                st.frame_seconds + st.readback_seconds,
                st.frame_seconds * 1e3,
                st.upload_seconds * 1e3,
                st.compile_seconds * 1e3
            );
            (film, serde_json::to_value(&st).expect("stats serialize"), summary)
        }),
        None => render::render(scene, sdf, settings, &opts)
            .map_err(render_error)
            .map(|(film, st)| {
                let summary = format!("{} threads, {}: {:.3} s", st.threads, st.accel, st.wall_seconds);
                (film, serde_json::to_value(&st).expect("stats serialize"), summary)
            }),
    };
    bar.finish_and_clear();
    let (film, stats, summary) = rendered?;
    if timed_out.load(Ordering::SeqCst) {
        return Err(timed_out_failure(a));
    }
    film.write_png(&out.output).map_err(failure)?;
    if let Some(p) = &out.depth {
        film.write_depth_exr(p).map_err(failure)?;
    }
    if let Some(p) = &out.normals {
        film.write_normals_exr(p).map_err(failure)?;
    }
    if let Some(p) = &out.steps {
        film.write_steps_exr(p).map_err(failure)?;
    }
    if let Some(p) = &out.stats {
        let json = serde_json::json!({
            "scene": a.scene.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "built-in showcase".into()),
            "nodes": sdf.nodes.len(),
            "backend": backend,
            "time": settings.time,
            "stats": stats,
        });
        film::write_bytes_atomic(
            p,
            serde_json::to_string_pretty(&json).expect("stats serialize").as_bytes(),
        )
        .map_err(failure)?;
    }
    if !a.quiet {
        eprintln!(
            "{}: {}x{}, {} spp, {summary}",
            out.output.display(),
            settings.width,
            settings.height,
            settings.samples,
        );
    }
    Ok(())
}

fn cmd_info(path: Option<&Path>, paths: PathArgs) -> Result<(), Failure> {
    let scene = load_scene(path, paths)?;
    let sdf = scene.compile(scene.render.accel);
    print!("{}", raymarch::info::describe(&scene, &sdf));
    Ok(())
}

/// Most objects `gen` writes.
const MAX_GEN: usize = 10_000_000;

fn cmd_gen(family: raymarch::generate::Family, count: usize, seed: u64, output: Option<&Path>) -> Result<(), Failure> {
    if count == 0 || count > MAX_GEN {
        return Err(bad_input(format!("--count must be in 1..={MAX_GEN}, got {count}")));
    }
    if let Some(p) = output {
        check_output_dir(p)?;
    }
    let text = raymarch::generate::generate(family, count, seed);
    match output {
        Some(p) => film::write_bytes_atomic(p, text.as_bytes()).map_err(failure),
        None => {
            print!("{text}");
            Ok(())
        }
    }
}

fn cmd_bench(a: BenchArgs) -> Result<(), Failure> {
    let defaults = raymarch_bench::BenchConfig::default();
    fn or<T>(given: Vec<T>, default: Vec<T>) -> Vec<T> {
        if given.is_empty() {
            default
        } else {
            given
        }
    }
    let (mut backend, notice) = raymarch_bench::BackendKind::from(a.backend).create().map_err(failure)?;
    if let Some(n) = notice.filter(|_| !a.quiet) {
        eprintln!("{n}");
    }
    let default_accels = if backend.name() == "gpu" {
        vec![AccelKind::Naive, AccelKind::Bvh]
    } else {
        defaults.accels
    };
    let config = raymarch_bench::BenchConfig {
        scenes: or(a.scenes, defaults.scenes),
        accels: or(a.accel.into_iter().map(AccelKind::from).collect(), default_accels),
        threads: or(a.threads, defaults.threads),
        backend: a.backend.into(),
        size: a.size,
        warmup: a.warmup,
        runs: a.runs,
        command_line: raymarch_bench::machine::shell_join(std::env::args()),
        load: a.paths.into(),
    };
    // Refuse before benchmarking if the results cannot be written.
    std::fs::create_dir_all(&a.out).map_err(|e| bad_input(format!("cannot create {}: {e}", a.out.display())))?;
    let target = if a.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = ProgressBar::with_draw_target(Some(config.cases() as u64), target);
    bar.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {wide_bar} {pos}/{len} {msg}").expect("valid template"),
    );
    let results = raymarch_bench::run_on(&config, backend.as_mut(), &mut |p: raymarch_bench::Progress| {
        bar.set_length(p.total as u64);
        bar.set_position(p.done as u64);
        bar.set_message(p.case.to_string());
    });
    bar.finish_and_clear();
    let results = results.map_err(|e| match e {
        raymarch_bench::BenchError::Config(_) | raymarch_bench::BenchError::Scene(..) => bad_input(e),
        e => failure(e),
    })?;
    let results = raymarch_bench::write_outputs(&a.out, results).map_err(failure)?;
    if !a.quiet {
        let (charts, cases) = (results.charts.len(), results.cases.len());
        eprintln!(
            "{}: results.json, results.md and {charts} chart files for {cases} cases",
            a.out.display()
        );
    }
    Ok(())
}

fn cmd_view(a: ViewArgs) -> Result<(), Failure> {
    let opts = raymarch_view::ViewOptions {
        scene: a.scene,
        backend: match a.backend {
            ViewBackendArg::Auto => raymarch_view::Backend::Auto,
            ViewBackendArg::Cpu => raymarch_view::Backend::Cpu,
            ViewBackendArg::Gpu => raymarch_view::Backend::Gpu,
        },
        width: a.width,
        height: a.height,
        accel: a.accel.map(AccelKind::from),
        overlay: !a.no_overlay,
        frames: a.frames,
        screenshot: a.screenshot,
        reload_screenshots: a.reload_screenshots,
        exit_after_load: a.exit_after_load,
        time: a.time,
        paused: a.paused,
        cpu_scale: a.cpu_scale,
    };
    raymarch_view::run(opts).map_err(|e| match e {
        raymarch_view::ViewError::Scene(_) | raymarch_view::ViewError::Options(_) => bad_input(e),
        e => failure(e),
    })
}
