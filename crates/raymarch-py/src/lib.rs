//! `raymarch._raymarch`: the compiled half of the `raymarch` Python package.
//!
//! It is a thin layer over the library's public API, and re-describes
//! nothing: a Python shape is its scene-format JSON node, compiled by the
//! scene loader ([`raymarch::scene`]) into a [`CompiledSdf`], so its errors
//! carry the loader's messages and paths; a scene is scene-file text; a
//! render is [`raymarch_gpu::session::render_film`] (the CLI's frame
//! renderer) or, built without the `gpu` feature, [`raymarch::render::render`].
//! The Python side (`python/raymarch/`) adds the operators, the methods and
//! the documentation.

use glam::Vec3;
use numpy::{PyArray1, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyOSError, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use raymarch::accel::{AccelKind, Counters};
use raymarch::field::CompiledSdf;
use raymarch::render::frames::{self, FrameRange};
use raymarch::render::{Film, RenderOptions, RenderSettings};
use raymarch::scene::{self, LoadOptions, Scene, SceneError};
use raymarch::sdf::Exactness;
use rayon::prelude::*;
use std::fmt::Display;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

mod backend;

/// Points per rayon task when evaluating a field.
const CHUNK: usize = 4096;

fn value_error(e: impl Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

/// A scene error in text that this module wrote (a shape's node wrapped in
/// a scene): the path and the message, without a line and column, which
/// would point into text the user never saw.
fn written_error(e: &SceneError) -> PyErr {
    value_error(match e.diagnostic() {
        Some(d) if d.path.is_empty() => d.message.clone(),
        Some(d) => format!("{}: {}", d.path, d.message),
        None => e.to_string(),
    })
}

fn base_or_cwd(base_dir: Option<PathBuf>) -> PathBuf {
    base_dir.unwrap_or_else(|| PathBuf::from("."))
}

/// A compiled shape: the distance field of one scene-format node.
#[pyclass(frozen, module = "raymarch._raymarch")]
struct Field {
    sdf: Arc<CompiledSdf>,
}

/// A mesh as flat arrays: positions (3V,) and triangles (3T,).
type MeshArrays<'py> = (Bound<'py, PyArray1<f32>>, Bound<'py, PyArray1<u32>>);

/// Compiles a node (scene-format JSON text) into a [`Field`]. Its material
/// names stand for default materials; its mesh paths are relative to
/// `base_dir` (default: the current directory) and may lead anywhere.
#[pyfunction]
#[pyo3(signature = (node, base_dir=None))]
fn compile_shape(py: Python<'_>, node: &str, base_dir: Option<PathBuf>) -> PyResult<Field> {
    // Its material names, found by a scan of its text (any depth), not a
    // serde_json Value (which stops at 128 levels).
    let materials: serde_json::Map<String, serde_json::Value> = scene::material_names(node)
        .map_err(value_error)?
        .into_iter()
        .map(|n| (n, serde_json::json!({})))
        .collect();
    // The node goes in as it is: the loader parses it, at any depth.
    let text = format!(
        r#"{{"camera": {{"position": [0, 0, -5], "look_at": [0, 0, 0]}}, "materials": {}, "root": {node}}}"#,
        serde_json::Value::Object(materials)
    );
    let base = base_or_cwd(base_dir);
    let options = LoadOptions {
        allow_outside_paths: true,
    };
    let sdf = py
        .detach(|| scene::parse_in_with(&text, &base, &options).map(|s| s.compile(AccelKind::Bvh)))
        .map_err(|e| written_error(&e))?;
    Ok(Field { sdf: Arc::new(sdf) })
}

/// `f(p)` at every point of an (N, 3) C-contiguous float32 or float64
/// array, on every core, without the GIL: `width` outputs a point. The
/// points are read in place (converted to f32 as they are read), not
/// copied first.
fn map_points<'py, T: numpy::Element + Send + Copy + Default>(
    py: Python<'py>,
    points: &Bound<'py, PyAny>,
    width: usize,
    f: impl Fn(Vec3, &mut Counters, &mut [T]) + Sync + Send,
) -> PyResult<Bound<'py, PyArray1<T>>> {
    fn run<S: Copy + Sync, T: Send + Copy + Default>(
        xyz: &[S],
        to_f32: impl Fn(S) -> f32 + Sync,
        width: usize,
        f: &(impl Fn(Vec3, &mut Counters, &mut [T]) + Sync),
    ) -> Vec<T> {
        let mut out = vec![T::default(); xyz.len() / 3 * width];
        out.par_chunks_mut(CHUNK * width)
            .zip(xyz.par_chunks(CHUNK * 3))
            .for_each(|(o, p)| {
                let mut c = Counters::default();
                for (o, p) in o.chunks_exact_mut(width).zip(p.chunks_exact(3)) {
                    f(Vec3::new(to_f32(p[0]), to_f32(p[1]), to_f32(p[2])), &mut c, o);
                }
            });
        out
    }
    fn slice<'a, S: numpy::Element>(a: &'a PyReadonlyArray2<'_, S>) -> PyResult<&'a [S]> {
        let shape = a.shape();
        if shape[1] != 3 {
            return Err(value_error(format!(
                "points: expected an array of shape (N, 3), got ({}, {})",
                shape[0], shape[1]
            )));
        }
        a.as_slice()
            .map_err(|_| value_error("points: expected a C-contiguous array"))
    }
    let out = if let Ok(a) = points.extract::<PyReadonlyArray2<'_, f32>>() {
        let xyz = slice(&a)?;
        py.detach(|| run(xyz, |x| x, width, &f))
    } else if let Ok(a) = points.extract::<PyReadonlyArray2<'_, f64>>() {
        let xyz = slice(&a)?;
        py.detach(|| run(xyz, |x| x as f32, width, &f))
    } else {
        return Err(value_error(
            "points: expected an (N, 3) numpy array of float32 or float64",
        ));
    };
    Ok(PyArray1::from_vec(py, out))
}

#[pymethods]
impl Field {
    /// Distances at an (N, 3) array of points, as an (N,) float32 array.
    fn distance<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let sdf = &self.sdf;
        map_points(py, points, 1, |p, c, o| o[0] = sdf.distance(p, c))
    }

    /// Gradients by central differences, flat (3N,) float32; step
    /// h = 1e-3 (1 + max |p_i|).
    fn gradient<'py>(&self, py: Python<'py>, points: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArray1<f32>>> {
        let sdf = &self.sdf;
        map_points(py, points, 3, |p, c, o| {
            let h = 1e-3 * (1.0 + p.abs().max_element());
            for (a, g) in o.iter_mut().enumerate() {
                let e = Vec3::AXES[a] * h;
                *g = (sdf.distance(p + e, c) - sdf.distance(p - e, c)) / (2.0 * h);
            }
        })
    }

    /// ((min x, y, z), (max x, y, z)); infinite where the shape is.
    fn bounds(&self) -> ([f32; 3], [f32; 3]) {
        let b = self.sdf.bounds();
        (b.min.to_array(), b.max.to_array())
    }

    /// True when the value is the Euclidean distance, false for a bound.
    #[getter]
    fn exact(&self) -> bool {
        self.sdf.root_node().exactness() == Exactness::Exact
    }

    /// Lipschitz bound of the field.
    #[getter]
    fn lipschitz(&self) -> f32 {
        self.sdf.lipschitz()
    }

    /// Nodes in the compiled tree.
    #[getter]
    fn nodes(&self) -> usize {
        self.sdf.nodes.len()
    }

    /// A watertight triangle mesh of the surface (`raymarch::meshing`, what
    /// `raymarch mesh` runs): flat float32 positions (3V,), flat uint32
    /// triangles (3T,); written to `path` too when given (.glb .gltf .obj
    /// .stl .ply, atomically). The GIL is released while it meshes.
    #[pyo3(signature = (resolution=256, bounds=None, path=None))]
    fn mesh<'py>(
        &self,
        py: Python<'py>,
        resolution: u32,
        bounds: Option<([f32; 3], [f32; 3])>,
        path: Option<std::path::PathBuf>,
    ) -> PyResult<MeshArrays<'py>> {
        let options = raymarch::meshing::MeshOptions {
            resolution: raymarch::meshing::Resolution::Cells(resolution),
            bounds: bounds.map(|(lo, hi)| raymarch::geom::Aabb::new(Vec3::from(lo), Vec3::from(hi))),
        };
        let sdf = self.sdf.clone();
        let meshed = py
            .detach(move || {
                // The cells' pruned programs: the same values, shorter evaluations.
                let mut sdf = (*sdf).clone();
                sdf.build_cells();
                raymarch::meshing::mesh(&sdf, &options, &())
            })
            .map_err(value_error)?;
        if let Some(path) = path {
            raymarch::meshing::write::save(&meshed.mesh, &path).map_err(value_error)?;
        }
        let m = &meshed.mesh;
        let positions: Vec<f32> = m.positions.iter().flat_map(|p| p.to_array()).collect();
        let triangles: Vec<u32> = m.triangles.iter().flatten().copied().collect();
        Ok((PyArray1::from_vec(py, positions), PyArray1::from_vec(py, triangles)))
    }
}

/// A loaded scene: its text, where its files are, and the loader's scene
/// with a compiled copy kept for renders.
#[pyclass(frozen, module = "raymarch._raymarch")]
struct SceneData {
    text: String,
    base: PathBuf,
    scene: Arc<Scene>,
    compiled: Mutex<Option<CompiledSdf>>,
}

impl SceneData {
    fn new(text: String, base: PathBuf, scene: Scene) -> SceneData {
        SceneData {
            text,
            base,
            scene: Arc::new(scene),
            compiled: Mutex::new(None),
        }
    }
}

/// Parses scene-file text whose mesh paths are relative to `base_dir`.
/// Errors name the path but no line and column (the text was written by
/// the package, from Python values).
#[pyfunction]
#[pyo3(signature = (text, base_dir=None, allow_outside_paths=true))]
fn parse_scene(
    py: Python<'_>,
    text: String,
    base_dir: Option<PathBuf>,
    allow_outside_paths: bool,
) -> PyResult<SceneData> {
    let base = base_or_cwd(base_dir);
    let options = LoadOptions { allow_outside_paths };
    let scene = py
        .detach(|| scene::parse_in_with(&text, &base, &options))
        .map_err(|e| written_error(&e))?;
    Ok(SceneData::new(text, base, scene))
}

/// Loads a scene file, with the CLI's rules (mesh paths inside the file's
/// directory unless `allow_outside_paths`) and its messages
/// (`file: line L, column C: path: message`).
#[pyfunction]
#[pyo3(signature = (path, allow_outside_paths=false))]
fn load_scene(py: Python<'_>, path: PathBuf, allow_outside_paths: bool) -> PyResult<SceneData> {
    let options = LoadOptions { allow_outside_paths };
    let scene = py
        .detach(|| scene::load_with(&path, &options))
        .map_err(|e| value_error(format!("{}: {e}", path.display())))?;
    let text = std::fs::read_to_string(&path).map_err(|e| PyOSError::new_err(format!("{}: {e}", path.display())))?;
    // Absolute, so that a pickled scene finds its meshes from any working
    // directory (on shared storage).
    let base = std::path::absolute(&path)
        .ok()
        .and_then(|p| p.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| path.parent().unwrap_or(Path::new("")).to_path_buf());
    Ok(SceneData::new(text, base, scene))
}

/// Frames `A..B` (both included) or `N`, as `--frames` reads them.
#[pyfunction]
fn parse_frames(text: &str) -> PyResult<(u32, u32)> {
    let r: FrameRange = text.parse().map_err(value_error)?;
    Ok((r.start, r.end))
}

/// `pattern` with frame `i` in its `%d` / `%04d`, as `--frames` writes
/// outputs.
#[pyfunction]
fn frame_path(pattern: &str, i: u32) -> PyResult<String> {
    if !frames::has_pattern(pattern) {
        return Err(value_error(format!(
            "{pattern}: the output needs a frame number pattern such as %04d"
        )));
    }
    frames::frame_path(pattern, i).map_err(value_error)
}

/// The scene format's JSON Schema, as text.
#[pyfunction]
fn schema() -> String {
    serde_json::to_string_pretty(&scene::schema()).expect("the schema serializes")
}

/// The primitive keys of the scene format, from the op table.
#[pyfunction]
fn shape_keys() -> Vec<&'static str> {
    scene::SHAPE_KEYS.to_vec()
}

#[pymethods]
impl SceneData {
    /// The scene file's text.
    #[getter]
    fn text(&self) -> &str {
        &self.text
    }

    /// The directory mesh paths are relative to.
    #[getter]
    fn base_dir(&self) -> PathBuf {
        self.base.clone()
    }

    /// Load-time warnings (open meshes and the like).
    fn warnings(&self) -> Vec<String> {
        self.scene.warnings()
    }

    /// The file's render settings with the overrides of a render, checked
    /// with the CLI's messages (`render.width: must be in 1..=16384, got 0`).
    #[pyo3(signature = (width=None, height=None, samples=None, time=None, frame=None, fps=24.0,
                        accel=None, shadows=None, ao=None))]
    #[allow(clippy::too_many_arguments)]
    fn settings(
        &self,
        width: Option<u32>,
        height: Option<u32>,
        samples: Option<u32>,
        time: Option<f32>,
        frame: Option<u32>,
        fps: f32,
        accel: Option<&str>,
        shadows: Option<bool>,
        ao: Option<bool>,
    ) -> PyResult<Settings> {
        let mut settings: RenderSettings = self.scene.render;
        if let Some(w) = width {
            settings.width = w;
        }
        if let Some(h) = height {
            settings.height = h;
        }
        if let Some(s) = samples {
            settings.samples = s;
        }
        if let Some(a) = accel {
            settings.accel = serde_json::from_value(serde_json::Value::String(a.into()))
                .map_err(|e| value_error(format!("accel: {e}")))?;
        }
        if let Some(s) = shadows {
            settings.shadows = s;
        }
        if let Some(a) = ao {
            settings.ao = a;
        }
        match (time, frame) {
            (Some(_), Some(_)) => return Err(value_error("give `time` or `frame`, not both")),
            (Some(t), None) => settings.time = t,
            (None, Some(i)) => {
                if !(fps.is_finite() && fps > 0.0 && fps <= 1e6) {
                    return Err(value_error(format!("fps: must be in (0, 1e6], got {fps}")));
                }
                settings.time = FrameRange { start: i, end: i }.time(i, fps);
            }
            (None, None) => {}
        }
        settings
            .validate()
            .map_err(|(f, m)| value_error(format!("render.{f}: {m}")))?;
        Ok(Settings(settings))
    }

    /// Renders one frame with `settings` (from [`SceneData::settings`]);
    /// see `raymarch.Scene.render`.
    #[pyo3(signature = (settings, backend="auto", threads=0))]
    fn render(&self, py: Python<'_>, settings: &Settings, backend: &str, threads: usize) -> PyResult<Image> {
        let settings = settings.0;
        let backend: backend::Kind = backend.parse().map_err(|e| value_error(format!("backend: {e}")))?;
        let scene = self.scene.clone();
        let rendered = py.detach(|| {
            let mut guard = self.compiled.lock().unwrap_or_else(|e| e.into_inner());
            let slot = &mut *guard;
            // The cell build and the pose keep to `threads`, as the frame does.
            let sdf = raymarch::render::on_threads(threads, || {
                if slot.as_ref().is_none_or(|s| s.accels.kind != settings.accel) {
                    *slot = Some(scene.compile(settings.accel));
                }
                let sdf = slot.as_mut().expect("compiled above");
                sdf.set_time(settings.time);
                sdf
            })
            .map_err(|e| backend::Error::Failed(e.to_string()))?;
            let opts = RenderOptions {
                threads,
                aovs: true,
                ..Default::default()
            };
            backend::render(backend, &scene, sdf, &settings, &opts)
        });
        let r = rendered.map_err(|e| match e {
            backend::Error::Input(m) => value_error(m),
            backend::Error::Failed(m) => PyRuntimeError::new_err(m),
        })?;
        Ok(Image {
            film: r.film,
            stats: r.stats.to_string(),
            backend: r.backend,
            notices: r.notices,
            time: settings.time,
        })
    }
}

/// Checked render settings: the scene file's `render` block with a
/// render's overrides.
#[pyclass(frozen, module = "raymarch._raymarch")]
struct Settings(RenderSettings);

#[pymethods]
impl Settings {
    /// The settings as a dict, in the scene file's keys.
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let text = serde_json::to_string(&self.0).expect("settings serialize");
        py.import("json")?.call_method1("loads", (text,))
    }
}

/// A rendered image: the picture and its AOVs.
#[pyclass(frozen, module = "raymarch._raymarch")]
struct Image {
    film: Film,
    stats: String,
    backend: &'static str,
    notices: Vec<String>,
    time: f32,
}

fn write_error(e: raymarch::render::film::WriteError) -> PyErr {
    PyOSError::new_err(e.to_string())
}

#[pymethods]
impl Image {
    /// Width in pixels.
    #[getter]
    fn width(&self) -> u32 {
        self.film.width
    }

    /// Height in pixels.
    #[getter]
    fn height(&self) -> u32 {
        self.film.height
    }

    /// The time rendered, in seconds.
    #[getter]
    fn time(&self) -> f32 {
        self.time
    }

    /// `"cpu"` or `"gpu"`: who rendered it.
    #[getter]
    fn backend(&self) -> &'static str {
        self.backend
    }

    /// What `backend="auto"` chose, and why, in the CLI's words.
    #[getter]
    fn notices(&self) -> Vec<String> {
        self.notices.clone()
    }

    /// The renderer's statistics, as JSON text.
    #[getter]
    fn stats_json(&self) -> &str {
        &self.stats
    }

    /// The renderer's statistics, as a dict.
    #[getter]
    fn stats<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        py.import("json")?.call_method1("loads", (&self.stats,))
    }

    /// (H, W, 3) uint8 sRGB, as the PNG holds it.
    #[getter]
    fn rgb<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.film.width as usize, self.film.height as usize);
        Ok(PyArray1::from_vec(py, self.film.to_srgb8())
            .reshape([h, w, 3])?
            .into_any())
    }

    /// (H, W) float32 camera-space depth; inf where the ray missed.
    #[getter]
    fn depth<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.film.width as usize, self.film.height as usize);
        Ok(PyArray1::from_vec(py, self.film.depth.clone())
            .reshape([h, w])?
            .into_any())
    }

    /// (H, W, 3) float32 world-space unit normals; zero where the ray missed.
    #[getter]
    fn normals<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.film.width as usize, self.film.height as usize);
        let v: Vec<f32> = self.film.normal.iter().flat_map(|n| n.to_array()).collect();
        Ok(PyArray1::from_vec(py, v).reshape([h, w, 3])?.into_any())
    }

    /// (H, W) uint32 sphere-tracing steps of the primary ray.
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (w, h) = (self.film.width as usize, self.film.height as usize);
        Ok(PyArray1::from_vec(py, self.film.steps.clone())
            .reshape([h, w])?
            .into_any())
    }

    /// Writes the picture as an 8-bit sRGB PNG, atomically.
    fn save(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.film.write_png(&path)).map_err(write_error)
    }

    /// Writes the depth AOV as a 32-bit OpenEXR, atomically.
    fn save_depth(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.film.write_depth_exr(&path)).map_err(write_error)
    }

    /// Writes the normals AOV as a 32-bit OpenEXR, atomically.
    fn save_normals(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.film.write_normals_exr(&path)).map_err(write_error)
    }

    /// Writes the step-count AOV as a 32-bit OpenEXR, atomically.
    fn save_steps(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        py.detach(|| self.film.write_steps_exr(&path)).map_err(write_error)
    }
}

/// Whether this build renders on a GPU (the `gpu` feature).
#[pyfunction]
fn has_gpu() -> bool {
    backend::HAS_GPU
}

#[pymodule]
fn _raymarch(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Field>()?;
    m.add_class::<SceneData>()?;
    m.add_class::<Image>()?;
    m.add_class::<Settings>()?;
    m.add_function(wrap_pyfunction!(compile_shape, m)?)?;
    m.add_function(wrap_pyfunction!(parse_scene, m)?)?;
    m.add_function(wrap_pyfunction!(load_scene, m)?)?;
    m.add_function(wrap_pyfunction!(parse_frames, m)?)?;
    m.add_function(wrap_pyfunction!(frame_path, m)?)?;
    m.add_function(wrap_pyfunction!(schema, m)?)?;
    m.add_function(wrap_pyfunction!(shape_keys, m)?)?;
    m.add_function(wrap_pyfunction!(has_gpu, m)?)?;
    Ok(())
}
