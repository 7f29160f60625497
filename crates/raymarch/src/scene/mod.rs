//! Scenes as data: the JSON scene file, its validation, precise errors and
//! the JSON Schema.
//!
//! [`load`] reads a file, [`parse`] a string; both return a [`Scene`], whose
//! SDF tree [`Scene::compile`] turns into the [`CompiledSdf`] every renderer reads.
//! The format is described in `docs/scene-format.md`; [`schema`] gives its
//! JSON Schema.
//!
//! ```
//! let scene = raymarch::scene::parse(r#"{
//!     "camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]},
//!     "root": {"sphere": {"radius": 1}, "translate": [0, 1, 0]}
//! }"#).unwrap();
//! assert_eq!(scene.material_names, ["default"]);
//!
//! let err = raymarch::scene::parse(r#"{
//!     "camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]},
//!     "root": {"sphere": {"radius": -1}}
//! }"#).unwrap_err();
//! assert_eq!(err.to_string(), "line 3, column 35: root.sphere.radius: must be > 0, got -1");
//! ```
//!
//! Programs that build scenes can use the file's types directly: a
//! [`SceneFile`] serializes to the format, `text.parse::<SceneFile>()` checks
//! syntax and types only, and [`SceneFile::to_scene`] checks the values.
//!
//! Every error names the place: the JSON path and the line and column (see
//! [`SceneError`]). Limits: files up to [`MAX_FILE_BYTES`], arrays and
//! objects nested at most [`MAX_DEPTH`] (250 000) deep (a deeper file is
//! refused with an error, never a stack overflow: no walk over the file or
//! its tree recurses on the thread's stack), and numbers within the range of
//! `f32` (`1e39` is refused rather than read as
//! infinity; JSON cannot spell NaN or infinity). Every number is at most
//! [`MAX_MAGNITUDE`] (1e6) in magnitude, and a size that is not 0 at least
//! [`MIN_SIZE`] (1e-6); see `docs/robustness.md`.

mod error;
mod file;
mod locate;
mod numbers;
mod schema;
mod validate;

#[cfg(test)]
mod deep_tests;
#[cfg(test)]
mod tests;

pub use error::{Diagnostic, Location, SceneError};
pub use file::{
    Animate, Bob, Elongate, Keyframe, Materials, MeshRef, Mirror, MirrorAxes, NodeKind, Repeat, Rotate, Scale,
    SceneFile, SceneNode, Smooth, Spin, Warp, MODIFIER_KEYS, NODE_KEYS, OPERATOR_KEYS, SHAPE_KEYS,
};
pub use locate::material_names;
pub use numbers::{MAX_MAGNITUDE, MIN_SIZE, SIZE_KEYS};
pub use schema::schema;

use crate::accel::AccelKind;
use crate::compile::CompiledTree;
use crate::field::CompiledSdf;
use crate::material::Material;
use crate::render::{Camera, Environment, Light, RenderSettings};
use crate::sdf::Sdf;
use std::io::Read;
use std::path::Path;

/// Largest scene file accepted, in bytes (256 MiB).
pub const MAX_FILE_BYTES: u64 = 256 << 20;

/// Deepest nesting of JSON arrays and objects accepted (the file's own
/// object is level 1), checked on the text before parsing; a deeper file is
/// refused with an error naming the line, column and path of the first
/// container past it.
///
/// A node inside a `union` takes two levels (the array and the node's
/// object), a link of a chain of binary smooth unions three (the node, the
/// blend's object, its `children` array): files of about 125 000 nested
/// unions or 83 000 chained smooth unions load. Nothing in loading or
/// compiling recurses on the thread's stack; the limit bounds the parser's
/// memory instead: serde's recursive descent runs on a stack that grows on
/// the heap (`serde_stacker`), about 1.2 KB a level, so about 300 MB at the
/// limit (a chain of a million smooth unions, 3 million levels, would take
/// 3 GB and 10 s to parse).
pub const MAX_DEPTH: usize = 250_000;

/// A loaded, validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    /// The camera.
    pub camera: Camera,
    /// The lights.
    pub lights: Vec<Light>,
    /// Sky, ambient and fog.
    pub environment: Environment,
    /// Render settings from the file (the command line may override them).
    pub render: RenderSettings,
    /// Names of the materials, parallel to the tree's material table (index 0 is "default").
    pub material_names: Vec<String>,
    /// The SDF tree, as the file describes it.
    pub root: Sdf,
    /// The tree compiled by the loader (the one compile: whatever it
    /// refuses, loading refuses), with the material table.
    pub tree: CompiledTree,
}

impl Scene {
    /// The compiled tree with accelerator `accel` built over it, posed at
    /// the file's `render.time` (move it with [`CompiledTree::set_time`]).
    /// Nothing is compiled again: the loader's tree is copied.
    pub fn compile(&self, accel: AccelKind) -> CompiledSdf {
        let mut sdf = CompiledSdf::build(self.tree.clone(), accel);
        sdf.set_time(self.render.time);
        sdf
    }

    /// The material table; index 0 is the default material.
    pub fn materials(&self) -> &[Material] {
        &self.tree.materials
    }

    /// The meshes in the tree, each once, in the order first met.
    pub fn meshes(&self) -> &[std::sync::Arc<crate::mesh::TriMesh>] {
        &self.tree.meshes
    }

    /// Load-time warnings the caller may print: degenerate triangles, open
    /// or non-manifold meshes (rendered unsigned).
    pub fn warnings(&self) -> Vec<String> {
        self.meshes().iter().flat_map(|m| m.warnings()).collect()
    }
}

impl<'a> From<&'a Scene> for crate::render::Stage<'a> {
    fn from(s: &'a Scene) -> Self {
        crate::render::Stage {
            camera: &s.camera,
            lights: &s.lights,
            environment: &s.environment,
        }
    }
}

/// How a scene is loaded. The default is the strict form that [`load`],
/// [`parse_in`] and [`parse`] use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct LoadOptions {
    /// Let mesh paths (and a glTF's buffer files) lead outside the scene
    /// file's directory: absolute paths, `..` out of it, symbolic links to
    /// elsewhere. Off by default, so that a scene from someone else cannot
    /// read files outside its own directory (the CLI's
    /// `--allow-outside-paths`).
    pub allow_outside_paths: bool,
}

/// Parses and validates a scene from JSON text; mesh paths are relative
/// to the current directory, and must stay inside it (see [`parse_in`]).
pub fn parse(text: &str) -> Result<Scene, SceneError> {
    parse_in(text, Path::new("."))
}

/// Parses and validates a scene from JSON text whose mesh paths are
/// relative to `base_dir` (the scene file's directory) and must stay
/// inside it.
pub fn parse_in(text: &str, base_dir: &Path) -> Result<Scene, SceneError> {
    parse_in_with(text, base_dir, &LoadOptions::default())
}

/// [`parse_in`] with options.
pub fn parse_in_with(text: &str, base_dir: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let (text, file) = parse_file(text)?;
    numbers::check(text).map_err(|p| p.into_error(Some(text)))?;
    validate::scene(&file, base_dir, options).map_err(|p| p.into_error(Some(text)))
}

/// Reads, parses and validates a scene file; its mesh paths must stay
/// inside its directory.
pub fn load(path: &Path) -> Result<Scene, SceneError> {
    load_with(path, &LoadOptions::default())
}

/// [`load`] with options.
pub fn load_with(path: &Path, options: &LoadOptions) -> Result<Scene, SceneError> {
    let io = |error| SceneError::Io {
        file: path.to_path_buf(),
        error,
    };
    let f = std::fs::File::open(path).map_err(io)?;
    let size = f.metadata().map_err(io)?.len();
    if size > MAX_FILE_BYTES {
        return Err(SceneError::TooLarge {
            size,
            limit: MAX_FILE_BYTES,
        });
    }
    let mut bytes = Vec::with_capacity(size as usize);
    f.take(MAX_FILE_BYTES + 1).read_to_end(&mut bytes).map_err(io)?;
    let text = String::from_utf8(bytes).map_err(|e| {
        let valid = &e.as_bytes()[..e.utf8_error().valid_up_to()];
        // The prefix is valid UTF-8 by definition.
        let valid = std::str::from_utf8(valid).unwrap_or_default();
        SceneError::Syntax(Diagnostic {
            path: String::new(),
            location: Some(locate::location(valid, valid.len())),
            message: "the file is not valid UTF-8".into(),
        })
    })?;
    parse_in_with(&text, path.parent().unwrap_or(Path::new("")), options)
}

/// Parses JSON text into a [`SceneFile`] without validating the values:
/// syntax, types, unknown fields and numbers out of `f32` range only.
/// Returns the text without a leading byte order mark.
fn parse_file(text: &str) -> Result<(&str, SceneFile), SceneError> {
    if text.len() as u64 > MAX_FILE_BYTES {
        return Err(SceneError::TooLarge {
            size: text.len() as u64,
            limit: MAX_FILE_BYTES,
        });
    }
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    // The one limit on nesting, checked on the text before anything is
    // built (the parser itself has none: its stack grows on the heap).
    if let Some(off) = locate::nested_deeper_than(text, MAX_DEPTH) {
        return Err(SceneError::Syntax(Diagnostic {
            path: locate::display(&locate::path_at(text, off)),
            location: Some(locate::location(text, off)),
            message: format!("nesting deeper than {MAX_DEPTH} arrays and objects (the limit, scene::MAX_DEPTH)"),
        }));
    }
    // Parse at full speed; only a file that fails is read again, tracking
    // the path, to say where.
    let file: SceneFile = match from_json(text) {
        Ok(file) => file,
        Err(plain) => {
            let mut de = serde_json::Deserializer::from_str(text);
            de.disable_recursion_limit();
            let tracked: Result<SceneFile, _> =
                serde_path_to_error::deserialize(serde_stacker::Deserializer::new(&mut de));
            return Err(match tracked {
                Err(e) => error::from_serde_path(text, e),
                Ok(_) => error::from_serde(text, Vec::new(), de.end().err().unwrap_or(plain)),
            });
        }
    };
    if let Some((off, number)) = locate::find_f32_overflow(text) {
        return Err(SceneError::Syntax(Diagnostic {
            path: locate::display(&locate::path_at(text, off)),
            location: Some(locate::location(text, off)),
            message: out_of_range(Some(number)),
        }));
    }
    Ok((text, file))
}

/// Deserializes JSON text without serde_json's recursion limit, on a stack
/// that grows on the heap as deeply as the text nests ([`serde_stacker`]
/// checks the room left before each nested value and continues on a new
/// segment when it runs low): a nesting depth is refused only by
/// [`MAX_DEPTH`], never by the thread's stack.
fn from_json<T: serde::de::DeserializeOwned>(text: &str) -> Result<T, serde_json::Error> {
    let mut de = serde_json::Deserializer::from_str(text);
    de.disable_recursion_limit();
    let value = T::deserialize(serde_stacker::Deserializer::new(&mut de))?;
    de.end()?;
    Ok(value)
}

/// The message for a number too large for an `f32`.
fn out_of_range(number: Option<&str>) -> String {
    let number = number.map(|n| format!(" {n}")).unwrap_or_default();
    format!(
        "number{number} is out of range (larger in magnitude than {:e}, the largest 32-bit float)",
        f32::MAX
    )
}

impl std::str::FromStr for SceneFile {
    type Err = SceneError;
    /// Parses JSON text into a [`SceneFile`], checking syntax, types,
    /// unknown fields and number ranges but not the values
    /// ([`SceneFile::to_scene`] checks those).
    fn from_str(text: &str) -> Result<SceneFile, SceneError> {
        parse_file(text).map(|(_, f)| f)
    }
}
