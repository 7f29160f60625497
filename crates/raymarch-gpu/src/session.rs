//! A render session: what `raymarch render` does between parsing its flags
//! and printing. It loads and compiles the scene, applies the overrides,
//! checks every output before rendering, chooses the backend
//! ([`crate::choose_backend`] for `auto`), renders each frame of a range,
//! writes the outputs atomically (PNG, EXR AOVs, statistics as JSON) and
//! stops at a timeout. What it has to say goes to a [`Report`]; what went
//! wrong comes back as a [`SessionError`], which says whether it was the
//! input, the render or the clock.
//!
//! ```
//! use raymarch_gpu::session::{self, Outputs, RenderJob, Report};
//! use raymarch_gpu::BackendKind;
//!
//! struct Quiet;
//! impl Report for Quiet {}
//!
//! let dir = tempfile::tempdir().unwrap();
//! let png = dir.path().join("showcase.png");
//! let job = RenderJob {
//!     width: Some(16),
//!     height: Some(9),
//!     backend: BackendKind::Cpu,
//!     ..RenderJob::new(Outputs::png(&png))
//! };
//! session::render(&job, &Quiet).unwrap();
//! assert!(png.is_file());
//! ```

use crate::backend::{choose_backend, Auto, AutoNotice, BackendKind};
use crate::error::GpuError;
use crate::renderer::GpuRenderer;
use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::render::frames::{self, FrameRange};
use raymarch::render::{self, film, Film, RenderError, RenderOptions, RenderSettings};
use raymarch::scene::{self, LoadOptions, Scene};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::Duration;

/// Why a session stopped. The command line maps each to an exit code.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The scene, a setting or an option is wrong, or an output cannot be
    /// written where it is asked (nothing was rendered).
    #[error("{0}")]
    Input(String),
    /// Rendering or writing an output failed; the message holds the chain of causes.
    #[error("{0}")]
    Failed(String),
    /// The timeout (seconds) ran out; no output of the frame was written.
    #[error("timed out after {0} s; no output was written")]
    TimedOut(f64),
}

fn bad_input(e: impl std::fmt::Display) -> SessionError {
    SessionError::Input(e.to_string())
}

fn failure(e: impl std::error::Error) -> SessionError {
    SessionError::Failed(error_chain(&e))
}

/// An error and its sources in one line, `a: b: c`, each cause left out
/// when the message before already says it.
pub fn error_chain(e: &dyn std::error::Error) -> String {
    let mut msg = e.to_string();
    let mut src = e.source();
    while let Some(s) = src {
        let s_msg = s.to_string();
        if !msg.contains(&s_msg) {
            msg.push_str(&format!(": {s_msg}"));
        }
        src = s.source();
    }
    msg
}

/// Outputs go into existing directories only: none is ever created. The
/// error is the message to show.
pub fn check_output_dir(p: &Path) -> Result<(), String> {
    let dir = p
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !dir.is_dir() {
        return Err(format!(
            "cannot write {}: directory {} does not exist",
            p.display(),
            dir.display()
        ));
    }
    Ok(())
}

/// Loads the scene file at `path`, or the built-in showcase when `None`.
/// Its warnings are the caller's to show ([`Scene::warnings`]).
pub fn load_scene(path: Option<&Path>, load: &LoadOptions) -> Result<Scene, SessionError> {
    match path {
        Some(p) => scene::load_with(p, load).map_err(|e| bad_input(format!("{}: {e}", p.display()))),
        None => scene::parse(raymarch::scenes::SHOWCASE).map_err(|e| bad_input(format!("built-in showcase: {e}"))),
    }
}

/// Where a session tells what it does. Every method does nothing by default.
pub trait Report: Sync {
    /// A warning about the scene (always worth showing).
    fn warning(&self, _message: &str) {}
    /// A one-line notice, such as what `--backend auto` chose.
    fn notice(&self, _line: &str) {}
    /// A frame of `pixels` pixels starts rendering.
    fn frame_started(&self, _pixels: u64) {}
    /// Pixels done of the frame (called from the render's threads).
    fn progress(&self, _done: u64, _total: u64) {}
    /// The frame is rendered (or failed); its outputs are written next.
    fn frame_rendered(&self) {}
    /// The frame's outputs are written: `output.png: WxH, N spp, who rendered it in how long`.
    fn frame_written(&self, _line: &str) {}
}

/// The files a render writes; with a frame range, each holds a frame
/// number pattern such as `%04d` (unless the range is one frame).
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Outputs {
    /// The image, 8-bit sRGB PNG.
    pub png: PathBuf,
    /// Camera-space depth, OpenEXR.
    pub depth: Option<PathBuf>,
    /// World-space normals, OpenEXR.
    pub normals: Option<PathBuf>,
    /// Primary-ray step counts, OpenEXR.
    pub steps: Option<PathBuf>,
    /// Render statistics, JSON.
    pub stats: Option<PathBuf>,
}

impl Outputs {
    /// Only the PNG.
    pub fn png(path: impl Into<PathBuf>) -> Outputs {
        Outputs {
            png: path.into(),
            ..Default::default()
        }
    }

    /// Every output, the PNG first.
    fn all(&self) -> [Option<&PathBuf>; 5] {
        [
            Some(&self.png),
            self.depth.as_ref(),
            self.normals.as_ref(),
            self.steps.as_ref(),
            self.stats.as_ref(),
        ]
    }

    fn aovs(&self) -> bool {
        self.depth.is_some() || self.normals.is_some() || self.steps.is_some()
    }

    /// The outputs of frame `frame` (`None`: a single render, the paths as given).
    fn at(&self, frame: Option<u32>) -> Result<Outputs, SessionError> {
        let at = |p: &PathBuf| -> Result<PathBuf, SessionError> {
            match frame {
                Some(i) if frames::has_pattern(&p.to_string_lossy()) => frames::frame_path(&p.to_string_lossy(), i)
                    .map(PathBuf::from)
                    .map_err(bad_input),
                _ => Ok(p.clone()),
            }
        };
        Ok(Outputs {
            png: at(&self.png)?,
            depth: self.depth.as_ref().map(at).transpose()?,
            normals: self.normals.as_ref().map(at).transpose()?,
            steps: self.steps.as_ref().map(at).transpose()?,
            stats: self.stats.as_ref().map(at).transpose()?,
        })
    }
}

/// What to render, how and where: the options of `raymarch render`.
#[derive(Clone, Debug)]
pub struct RenderJob {
    /// The scene file; the built-in showcase when `None`.
    pub scene: Option<PathBuf>,
    /// Where the files the scene refers to may be.
    pub load: LoadOptions,
    /// The files to write.
    pub outputs: Outputs,
    /// The instant to render (default: the scene's `render.time`); not with `frames`.
    pub time: Option<f32>,
    /// Frames of the animation to render, frame i at time i / `fps`.
    pub frames: Option<FrameRange>,
    /// Frames per second of `frames`.
    pub fps: f32,
    /// Image width (default: the scene's).
    pub width: Option<u32>,
    /// Image height (default: the scene's).
    pub height: Option<u32>,
    /// Samples per pixel (default: the scene's).
    pub samples: Option<u32>,
    /// Accelerator (default: the scene's).
    pub accel: Option<AccelKind>,
    /// Soft shadows off, whatever the scene says.
    pub no_shadows: bool,
    /// Ambient occlusion off, whatever the scene says.
    pub no_ao: bool,
    /// Hits not refined onto the surface, whatever the scene says.
    pub no_refine: bool,
    /// Worker threads of the CPU renderer and of the cell build (0: every
    /// core).
    pub threads: usize,
    /// Who renders.
    pub backend: BackendKind,
    /// Stop after this many seconds, loading and compiling included.
    pub timeout: Option<f64>,
}

impl RenderJob {
    /// The showcase with its own settings, on `auto`, into `outputs`.
    pub fn new(outputs: Outputs) -> RenderJob {
        RenderJob {
            scene: None,
            load: LoadOptions::default(),
            outputs,
            time: None,
            frames: None,
            fps: 24.0,
            width: None,
            height: None,
            samples: None,
            accel: None,
            no_shadows: false,
            no_ao: false,
            no_refine: false,
            threads: 0,
            backend: BackendKind::Auto,
            timeout: None,
        }
    }

    /// The render settings: the scene's, with this job's overrides.
    fn settings(&self, scene: &Scene) -> RenderSettings {
        let mut settings = scene.render;
        if let Some(w) = self.width {
            settings.width = w;
        }
        if let Some(h) = self.height {
            settings.height = h;
        }
        if let Some(s) = self.samples {
            settings.samples = s;
        }
        if let Some(k) = self.accel {
            settings.accel = k;
        }
        settings.shadows &= !self.no_shadows;
        settings.ao &= !self.no_ao;
        settings.refine &= !self.no_refine;
        if let Some(t) = self.time {
            settings.time = t;
        }
        settings
    }
}

/// Cancels the render when the timeout runs out.
struct Clock {
    cancel: Arc<AtomicBool>,
    timed_out: Arc<AtomicBool>,
    seconds: f64,
}

impl Clock {
    fn start(timeout: Option<f64>) -> Result<Clock, SessionError> {
        let clock = Clock {
            cancel: Arc::new(AtomicBool::new(false)),
            timed_out: Arc::new(AtomicBool::new(false)),
            seconds: timeout.unwrap_or(0.0),
        };
        if let Some(secs) = timeout {
            let limit = Duration::try_from_secs_f64(secs)
                .ok()
                .filter(|d| !d.is_zero() && d.as_secs() <= 1_000_000_000);
            let Some(limit) = limit else {
                return Err(bad_input(format!("--timeout must be in (0, 1e9] seconds, got {secs}")));
            };
            let (c, t) = (clock.cancel.clone(), clock.timed_out.clone());
            std::thread::spawn(move || {
                std::thread::sleep(limit);
                t.store(true, Ordering::SeqCst);
                c.store(true, Ordering::SeqCst);
            });
        }
        Ok(clock)
    }

    fn timed_out(&self) -> bool {
        self.timed_out.load(Ordering::SeqCst)
    }

    fn check(&self) -> Result<(), SessionError> {
        if self.timed_out() {
            return Err(SessionError::TimedOut(self.seconds));
        }
        Ok(())
    }
}

/// Renders `job`: one frame, or each frame of its range, with one renderer
/// for every frame (the GPU's shader compiles once).
pub fn render(job: &RenderJob, report: &dyn Report) -> Result<(), SessionError> {
    // The timeout covers the whole session: loading, compiling, rendering.
    let clock = Clock::start(job.timeout)?;
    let scene = load_scene(job.scene.as_deref(), &job.load)?;
    for w in scene.warnings() {
        report.warning(&w);
    }
    let mut settings = job.settings(&scene);
    settings
        .validate()
        .map_err(|(f, m)| bad_input(format!("render.{f}: {m}")))?;
    if !(job.fps.is_finite() && job.fps > 0.0 && job.fps <= 1e6) {
        return Err(bad_input(format!("--fps must be in (0, 1e6], got {}", job.fps)));
    }
    // One frame at `settings.time`, or each frame of the range at its time.
    let frames: Vec<(Option<u32>, f32)> = match job.frames {
        None => vec![(None, settings.time)],
        Some(r) => r.iter().map(|i| (Some(i), r.time(i, job.fps))).collect(),
    };
    // Refuse before rendering if an output cannot be written.
    for p in job.outputs.all().into_iter().flatten() {
        let text = p.to_string_lossy();
        if frames.len() > 1 && !frames::has_pattern(&text) {
            return Err(bad_input(format!(
                "{}: --frames {} renders {} frames, so the output needs a frame number pattern such as %04d",
                p.display(),
                job.frames.map(|r| r.to_string()).unwrap_or_default(),
                frames.len()
            )));
        }
        check_output_dir(p).map_err(SessionError::Input)?;
    }
    // The cell build and each frame's re-pruning keep to `--threads`.
    let threads = job.threads;
    let mut sdf = render::on_threads(threads, || scene.compile(settings.accel)).map_err(failure)?;
    clock.check()?;
    let mut gpu = open_backend(job.backend, report)?;
    for (frame, time) in frames {
        settings.time = time;
        render::on_threads(threads, || sdf.set_time(time)).map_err(failure)?;
        let outputs = job.outputs.at(frame)?;
        let frame = FrameJob {
            scene: &scene,
            sdf: &sdf,
            settings: &settings,
        };
        render_frame(job, &frame, &outputs, &mut gpu, &clock, report)?;
    }
    Ok(())
}

/// Opens the renderer that `backend` asks for; `None` renders on the CPU.
/// For `auto` that is [`choose_backend`]'s choice, told to `report` when it
/// is the CPU.
pub fn open_backend(backend: BackendKind, report: &dyn Report) -> Result<Option<GpuRenderer>, SessionError> {
    Ok(match backend {
        BackendKind::Cpu => None,
        BackendKind::Gpu => Some(GpuRenderer::new().map_err(failure)?),
        BackendKind::Auto => match choose_backend(GpuRenderer::with_options) {
            Auto::Gpu(g) => Some(g),
            Auto::Cpu(why) => {
                report.notice(&AutoNotice::RenderingOnCpu(&why).to_string());
                None
            }
        },
    })
}

/// A frame rendered by [`render_film`].
#[derive(Debug)]
pub struct Rendered {
    /// The picture and its AOVs.
    pub film: Film,
    /// The renderer's statistics, as JSON.
    pub stats: serde_json::Value,
    /// Who rendered it and how long it took, in one line.
    pub summary: String,
    /// `"gpu"` or `"cpu"`.
    pub backend: &'static str,
}

/// Renders one frame of `scene` (compiled as `sdf`) on `gpu` when there is
/// one, else on the CPU. With `backend` `auto`, a scene this GPU cannot
/// render goes to the CPU (told to `report`), and `gpu` becomes `None`.
/// Writes nothing. A cancelled render is a [`SessionError::Failed`].
pub fn render_film(
    scene: &Scene,
    sdf: &CompiledSdf,
    settings: &RenderSettings,
    opts: &RenderOptions,
    backend: BackendKind,
    gpu: &mut Option<GpuRenderer>,
    report: &dyn Report,
) -> Result<Rendered, SessionError> {
    let render_error = |e: RenderError| match e {
        e @ (RenderError::Settings(..) | RenderError::Camera(..)) => bad_input(e),
        e => failure(e),
    };
    let auto = backend == BackendKind::Auto;
    let mut gpu_result = None;
    if let Some(g) = gpu.as_mut() {
        match g.render_with(scene, sdf, settings, opts) {
            Ok(r) => {
                if auto {
                    report.notice(&AutoNotice::Gpu(&g.adapter_info()).to_string());
                }
                gpu_result = Some(Ok(r));
            }
            // `auto` renders on the CPU what this GPU cannot.
            Err(e) if auto && e.is_unsupported_scene() => {
                report.notice(&AutoNotice::RenderingOnCpu(&e.to_string()).to_string());
                *gpu = None;
            }
            Err(GpuError::Settings(e)) => gpu_result = Some(Err(render_error(e))),
            Err(e) => gpu_result = Some(Err(failure(e))),
        }
    }
    match gpu_result {
        Some(r) => r.map(|(film, st)| Rendered {
            summary: format!(
                "gpu {}, {}: {:.3} s (frame {:.1} ms, upload {:.1} ms, shader compile {:.0} ms)",
                st.adapter,
                st.accel,
                st.frame_seconds + st.readback_seconds,
                st.frame_seconds * 1e3,
                st.upload_seconds * 1e3,
                st.compile_seconds * 1e3
            ),
            stats: serde_json::to_value(&st).expect("stats serialize"),
            film,
            backend: "gpu",
        }),
        None => render::render(scene, sdf, settings, opts)
            .map_err(render_error)
            .map(|(film, st)| Rendered {
                summary: format!("{} threads, {}: {:.3} s", st.threads, st.accel, st.wall_seconds),
                stats: serde_json::to_value(&st).expect("stats serialize"),
                film,
                backend: "cpu",
            }),
    }
}

/// What one frame renders: the scene, compiled and posed at its time, and the settings.
struct FrameJob<'a> {
    scene: &'a Scene,
    sdf: &'a CompiledSdf,
    settings: &'a RenderSettings,
}

fn render_frame(
    job: &RenderJob,
    frame: &FrameJob,
    out: &Outputs,
    gpu: &mut Option<GpuRenderer>,
    clock: &Clock,
    report: &dyn Report,
) -> Result<(), SessionError> {
    let FrameJob { sdf, settings, .. } = *frame;
    report.frame_started(settings.width as u64 * settings.height as u64);
    let progress = |done: u64, total: u64| report.progress(done, total);
    let opts = RenderOptions {
        threads: job.threads,
        aovs: job.outputs.aovs(),
        timing: job.outputs.stats.is_some(),
        progress: Some(&progress),
        cancel: Some(&clock.cancel),
    };
    let rendered = render_film(frame.scene, sdf, settings, &opts, job.backend, gpu, report);
    report.frame_rendered();
    let Rendered {
        film,
        stats,
        summary,
        backend,
    } = match rendered {
        Err(_) if clock.timed_out() => return Err(SessionError::TimedOut(clock.seconds)),
        r => r?,
    };
    clock.check()?;
    film.write_png(&out.png).map_err(failure)?;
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
            "scene": job.scene.as_ref().map(|p| p.display().to_string()).unwrap_or_else(|| "built-in showcase".into()),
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
    report.frame_written(&format!(
        "{}: {}x{}, {} spp, {summary}",
        out.png.display(),
        settings.width,
        settings.height,
        settings.samples,
    ));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Mutex;

    /// Everything a session said, in order.
    #[derive(Default)]
    struct Log(Mutex<Vec<String>>);

    impl Report for Log {
        fn notice(&self, line: &str) {
            self.0.lock().unwrap().push(line.into());
        }
        fn frame_written(&self, line: &str) {
            self.0.lock().unwrap().push(line.into());
        }
    }

    fn job(dir: &Path, name: &str) -> RenderJob {
        RenderJob {
            width: Some(8),
            height: Some(6),
            samples: Some(1),
            backend: BackendKind::Cpu,
            ..RenderJob::new(Outputs::png(dir.join(name)))
        }
    }

    #[test]
    fn a_range_writes_one_file_per_frame_and_says_so() {
        let dir = tempfile::tempdir().unwrap();
        let job = RenderJob {
            frames: Some("2..3".parse().unwrap()),
            ..job(dir.path(), "f_%02d.png")
        };
        let log = Log::default();
        render(&job, &log).unwrap();
        assert!(dir.path().join("f_02.png").is_file() && dir.path().join("f_03.png").is_file());
        let lines = log.0.into_inner().unwrap();
        assert_eq!(lines.len(), 2, "{lines:?}");
        assert!(lines[0].contains("f_02.png: 8x6, 1 spp, "), "{lines:?}");
    }

    #[test]
    fn outputs_are_checked_before_rendering() {
        let dir = tempfile::tempdir().unwrap();
        let job = RenderJob {
            frames: Some("0..1".parse().unwrap()),
            ..job(dir.path(), "x.png")
        };
        let e = render(&job, &Log::default()).unwrap_err();
        assert!(
            matches!(&e, SessionError::Input(m) if m.contains("needs a frame number pattern")),
            "{e}"
        );
        let missing = dir.path().join("nope/x.png");
        let e = render(&job_at(&missing), &Log::default()).unwrap_err();
        assert!(
            matches!(&e, SessionError::Input(m) if m.contains("does not exist")),
            "{e}"
        );
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    }

    fn job_at(png: &Path) -> RenderJob {
        job(png.parent().unwrap(), png.file_name().unwrap().to_str().unwrap())
    }

    #[test]
    fn a_bad_timeout_is_bad_input_and_the_chain_reads_in_one_line() {
        let dir = tempfile::tempdir().unwrap();
        let job = RenderJob {
            timeout: Some(0.0),
            ..job(dir.path(), "x.png")
        };
        let e = render(&job, &Log::default()).unwrap_err();
        assert_eq!(e.to_string(), "--timeout must be in (0, 1e9] seconds, got 0");
        assert_eq!(
            SessionError::TimedOut(1.5).to_string(),
            "timed out after 1.5 s; no output was written"
        );
        let io = std::io::Error::other("disk full");
        let w = film::WriteError {
            path: "a.png".into(),
            source: Box::new(io),
        };
        assert_eq!(error_chain(&w), "cannot write a.png: disk full");
    }
}
