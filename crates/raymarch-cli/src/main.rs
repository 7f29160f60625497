//! The `raymarch` command: flag parsing only; the libraries do the work.

use clap::{Parser, Subcommand};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use raymarch::accel::AccelKind;
use raymarch::render::{self, film};
use raymarch::scene::{self, Scene};
use raymarch_gpu::session::{self, SessionError};
use raymarch_gpu::BackendKind;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Mutex;
use std::time::{Duration, Instant};

mod mesh;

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
        /// blob (smooth-unioned spheres), chain (spheres along a random walk, a left chain of N-1 binary
        /// smooth unions), forest (trees of trunks and foliage under nested binary smooth unions, on a
        /// ground), csg (parts made of random binary trees of unions, intersections and subtractions)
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
    /// Turn the scene into a watertight triangle mesh (dual contouring): .glb, .gltf, .obj, .stl or .ply
    Mesh(mesh::MeshArgs),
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
    /// Scene files, or generated scenes `random:N`, `city:N`, `blob:N`, `chain:N`, `forest:N`, `csg:N`
    /// (seed 1; `family:N:SEED` for another; see `raymarch gen --help`).
    /// Default: scenes/*.json, random:10, random:100 and random:1000
    #[arg(long, num_args = 1.., value_name = "SCENE")]
    scenes: Vec<raymarch_bench::SceneSpec>,
    /// Accelerators (default: naive bvh kdtree cells)
    #[arg(long, value_enum, num_args = 1..)]
    accel: Vec<AccelArg>,
    /// Worker thread counts, 0 for every core (default: 1 and every core); each accelerator is built
    /// once, on the most of them
    #[arg(long, num_args = 1..)]
    threads: Vec<usize>,
    /// Who renders: cpu, gpu (the best adapter, software drivers such as lavapipe included), or auto
    /// (a hardware GPU when there is one, else the CPU, said in one line). On the GPU the thread
    /// counts do not apply and the default accelerators are naive, bvh and cells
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
    /// Worker threads of the CPU backend, for the cell build as for the frames (default: every core)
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
    /// Keep the point where the march stopped instead of refining each hit onto the surface (overrides the scene's render.refine)
    #[arg(long)]
    no_refine: bool,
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

#[derive(Clone, Copy, clap::ValueEnum)]
enum AccelArg {
    /// Every child of every union at every step (the baseline)
    Naive,
    /// A bounding volume hierarchy over each large union's children
    Bvh,
    /// A KD-tree over each large union's children
    Kdtree,
    /// The scene's program pruned per cell of a grid (any tree: binary chains, CSG)
    Cells,
}

impl From<AccelArg> for AccelKind {
    fn from(a: AccelArg) -> Self {
        match a {
            AccelArg::Naive => AccelKind::Naive,
            AccelArg::Bvh => AccelKind::Bvh,
            AccelArg::Kdtree => AccelKind::Kdtree,
            AccelArg::Cells => AccelKind::Cells,
        }
    }
}

impl From<BackendArg> for BackendKind {
    fn from(b: BackendArg) -> Self {
        match b {
            BackendArg::Cpu => BackendKind::Cpu,
            BackendArg::Gpu => BackendKind::Gpu,
            BackendArg::Auto => BackendKind::Auto,
        }
    }
}

impl From<ViewBackendArg> for BackendKind {
    fn from(b: ViewBackendArg) -> Self {
        match b {
            ViewBackendArg::Auto => BackendKind::Auto,
            ViewBackendArg::Cpu => BackendKind::Cpu,
            ViewBackendArg::Gpu => BackendKind::Gpu,
        }
    }
}

/// An error and the exit code it maps to.
struct Failure(u8, String);

fn bad_input(e: impl std::fmt::Display) -> Failure {
    Failure(EXIT_BAD_INPUT, e.to_string())
}

fn failure(e: impl std::error::Error) -> Failure {
    Failure(EXIT_FAILURE, session::error_chain(&e))
}

impl From<SessionError> for Failure {
    fn from(e: SessionError) -> Self {
        let code = match e {
            SessionError::Input(_) => EXIT_BAD_INPUT,
            SessionError::Failed(_) => EXIT_FAILURE,
            SessionError::TimedOut(_) => EXIT_TIMEOUT,
        };
        Failure(code, e.to_string())
    }
}

fn load_scene(path: Option<&Path>, paths: PathArgs) -> Result<Scene, Failure> {
    let scene = session::load_scene(path, &paths.into())?;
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
        Command::Mesh(args) => mesh::run(args),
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
    let job = session::RenderJob {
        scene: a.scene,
        load: a.paths.into(),
        outputs: session::Outputs {
            png: a.output,
            depth: a.depth,
            normals: a.normals,
            steps: a.steps,
            stats: a.stats,
        },
        time: a.time,
        frames: a.frames,
        fps: a.fps,
        width: a.width,
        height: a.height,
        samples: a.samples,
        accel: a.accel.map(AccelKind::from),
        no_shadows: a.no_shadows,
        no_ao: a.no_ao,
        no_refine: a.no_refine,
        threads: a.threads,
        backend: a.backend.into(),
        timeout: a.timeout,
    };
    let report = Stderr {
        quiet: a.quiet,
        bar: Mutex::new(None),
    };
    session::render(&job, &report).map_err(Failure::from)
}

/// What a render session says, on standard error: warnings always; with
/// `--quiet` nothing else. Only renders longer than about a second get a
/// progress bar.
struct Stderr {
    quiet: bool,
    /// The bar of the frame being rendered, when it started, and whether it is shown.
    bar: Mutex<Option<(ProgressBar, Instant, bool)>>,
}

impl session::Report for Stderr {
    fn warning(&self, message: &str) {
        eprintln!("warning: {message}");
    }

    fn notice(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }

    fn frame_started(&self, pixels: u64) {
        let bar = ProgressBar::with_draw_target(Some(pixels), ProgressDrawTarget::hidden());
        bar.set_style(
            ProgressStyle::with_template("{spinner} [{elapsed_precise}] {wide_bar} {percent}% ({eta} left)")
                .expect("valid template"),
        );
        *self.bar.lock().expect("bar lock") = Some((bar, Instant::now(), false));
    }

    fn progress(&self, done: u64, _total: u64) {
        if self.quiet {
            return;
        }
        let mut guard = self.bar.lock().expect("bar lock");
        let Some((bar, start, shown)) = guard.as_mut() else {
            return;
        };
        if !*shown && start.elapsed() > Duration::from_millis(800) {
            *shown = true;
            bar.set_draw_target(ProgressDrawTarget::stderr());
        }
        bar.set_position(done);
    }

    fn frame_rendered(&self) {
        if let Some((bar, _, _)) = self.bar.lock().expect("bar lock").take() {
            bar.finish_and_clear();
        }
    }

    fn frame_written(&self, line: &str) {
        if !self.quiet {
            eprintln!("{line}");
        }
    }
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
        session::check_output_dir(p).map_err(bad_input)?;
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
    let (mut backend, notice) = raymarch_bench::start_backend(a.backend.into()).map_err(failure)?;
    if let Some(n) = notice.filter(|_| !a.quiet) {
        eprintln!("{n}");
    }
    let default_accels = if backend.name() == "gpu" {
        vec![AccelKind::Naive, AccelKind::Bvh, AccelKind::Cells]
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
        backend: a.backend.into(),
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
