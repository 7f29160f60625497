//! From a parsed [`SceneFile`] to a validated [`Scene`]: every value is
//! checked, material names are resolved, and each [`Node`] is lowered to an
//! [`Sdf`] as shape → Round → Onion → Material → Transform (outermost).
//! Finally the tree is compiled once, so that whatever the compiler refuses
//! is refused here, with its path.

use super::error::{Problem, SceneError};
use super::file::{Node, NodeKind, SceneFile, Smooth};
use super::locate::{parse_path, Seg};
use super::Scene;
use crate::accel::AccelKind;
use crate::compile::{CompiledSdf, Limits};
use crate::material::Material;
use crate::mesh::{self, TriMesh};
use crate::sdf::{MaterialId, Sdf, Transform};
use glam::Vec3;
use std::cell::RefCell;
use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

impl SceneFile {
    /// Validates the file and builds the scene. Errors carry the path but
    /// no line and column (use [`super::parse`] on the text for those).
    pub fn to_scene(&self) -> Result<Scene, SceneError> {
        self.to_scene_in(Path::new("."))
    }

    /// As [`SceneFile::to_scene`], with mesh paths relative to `base_dir`.
    pub fn to_scene_in(&self, base_dir: &Path) -> Result<Scene, SceneError> {
        scene(self, base_dir, &super::LoadOptions::default()).map_err(|p| p.into_error(None))
    }
}

fn key(k: &str) -> Seg {
    Seg::Key(k.to_string())
}

fn at(path: &[Seg], tail: &[&str]) -> Vec<Seg> {
    let mut p = path.to_vec();
    p.extend(tail.iter().map(|k| key(k)));
    p
}

type Check = Result<(), (&'static str, String)>;

fn field(r: Check, path: &[Seg]) -> Result<(), Problem> {
    r.map_err(|(f, m)| Problem::new(at(path, &[f]), m))
}

/// Checks everything and lowers the tree; mesh paths are relative to `base`.
pub(crate) fn scene(file: &SceneFile, base: &Path, options: &super::LoadOptions) -> Result<Scene, Problem> {
    field(file.camera.validate(), &[key("camera")])?;
    for (i, l) in file.lights.iter().enumerate() {
        field(l.validate(), &[key("lights"), Seg::Index(i)])?;
    }

    let mut materials = vec![Material::default()];
    let mut names = vec!["default".to_string()];
    let mut ids = HashMap::new();
    ids.insert("default", 0);
    for (name, m) in &file.materials.0 {
        field(m.validate(), &[key("materials"), key(name)])?;
        if name == "default" {
            materials[0] = *m;
        } else {
            ids.insert(name.as_str(), materials.len() as MaterialId);
            materials.push(*m);
            names.push(name.clone());
        }
    }

    field(file.environment.validate(), &[key("environment")])?;
    field(file.render.validate(), &[key("render")])?;

    let lower = Lower {
        ids: &ids,
        names: &names,
        base,
        options,
        meshes: RefCell::new(HashMap::new()),
    };
    let root = lower.node(&file.root, &mut vec![key("root")])?;

    // The compiler checks what lowering leaves to it (smooth k, repeat
    // cells, twist bounds, node limits); its paths are relative to the root.
    CompiledSdf::with(&root, materials.clone(), AccelKind::Naive, Limits::default()).map_err(|e| {
        let mut path = vec![key("root")];
        path.extend(parse_path(&e.path));
        Problem::new(path, e.message)
    })?;

    Ok(Scene {
        camera: file.camera,
        lights: file.lights.clone(),
        environment: file.environment,
        render: file.render,
        materials,
        material_names: names,
        root,
    })
}

struct Lower<'a> {
    ids: &'a HashMap<&'a str, MaterialId>,
    names: &'a [String],
    /// Directory that mesh paths are relative to.
    base: &'a Path,
    options: &'a super::LoadOptions,
    /// Meshes loaded so far, so that a file used twice is loaded once.
    meshes: RefCell<HashMap<PathBuf, Arc<TriMesh>>>,
}

impl Lower<'_> {
    fn node(&self, n: &Node, path: &mut Vec<Seg>) -> Result<Sdf, Problem> {
        let mut sdf = self.core(n, path)?;
        if let Some(r) = n.round {
            sdf = Sdf::Round(r, Box::new(sdf));
        }
        if let Some(t) = n.onion {
            sdf = Sdf::Onion(t, Box::new(sdf));
        }
        if let Some(name) = &n.material {
            let Some(&id) = self.ids.get(name.as_str()) else {
                let known: Vec<String> = self.names.iter().map(|k| format!("`{k}`")).collect();
                return Err(Problem::new(
                    at(path, &["material"]),
                    format!("unknown material `{name}` (the file defines {})", known.join(", ")),
                ));
            };
            sdf = Sdf::Material(id, Box::new(sdf));
        }
        if n.translate.is_some() || n.rotate.is_some() || n.scale.is_some() {
            sdf = Sdf::Transform(self.transform(n, path)?, Box::new(sdf));
        }
        Ok(sdf)
    }

    fn transform(&self, n: &Node, path: &[Seg]) -> Result<Transform, Problem> {
        let mut t = Transform::default();
        if let Some(v) = n.translate {
            t.translation = Vec3::from_array(v);
        }
        if let Some(r) = &n.rotate {
            t.rotation = r.quat().ok_or_else(|| match r {
                super::Rotate::Quaternion { .. } => {
                    Problem::new(at(path, &["rotate", "quaternion"]), "must not be the zero quaternion")
                }
                _ => Problem::new(at(path, &["rotate", "axis"]), "must not be the zero vector"),
            })?;
        }
        if let Some(s) = &n.scale {
            let v = s.vec();
            if !(v.is_finite() && v.min_element() > 0.0) {
                let message = match s {
                    super::Scale::Uniform(s) => format!("must be > 0, got {s}"),
                    super::Scale::PerAxis([x, y, z]) => {
                        format!("every component must be > 0, got [{x}, {y}, {z}]")
                    }
                };
                return Err(Problem::new(at(path, &["scale"]), message));
            }
            t.scale = v;
        }
        Ok(t)
    }

    fn list(&self, children: &[Node], keys: &[&str], path: &mut Vec<Seg>) -> Result<Vec<Sdf>, Problem> {
        if children.is_empty() {
            return Err(Problem::new(at(path, keys), "must have at least one child"));
        }
        let mark = path.len();
        let mut out = Vec::with_capacity(children.len());
        for (i, c) in children.iter().enumerate() {
            path.extend(keys.iter().map(|k| key(k)));
            path.push(Seg::Index(i));
            out.push(self.node(c, path)?);
            path.truncate(mark);
        }
        Ok(out)
    }

    fn child(&self, c: &Node, op: &str, path: &mut Vec<Seg>) -> Result<Box<Sdf>, Problem> {
        let mark = path.len();
        path.push(key(op));
        path.push(key("child"));
        let r = self.node(c, path);
        path.truncate(mark);
        r.map(Box::new)
    }

    fn smooth(&self, s: &Smooth, op: &str, path: &mut Vec<Seg>) -> Result<(f32, crate::sdf::Blend, Vec<Sdf>), Problem> {
        if !(s.k.is_finite() && s.k >= 0.0) {
            return Err(Problem::new(at(path, &[op, "k"]), format!("must be >= 0, got {}", s.k)));
        }
        Ok((s.k, s.blend, self.list(&s.children, &[op, "children"], path)?))
    }

    /// The node's shape or operator.
    fn core(&self, n: &Node, path: &mut Vec<Seg>) -> Result<Sdf, Problem> {
        let key = n.kind.key();
        Ok(match &n.kind {
            NodeKind::Shape(s) => {
                s.validate()
                    .map_err(|e| Problem::new(at(path, &[key, e.field]), e.message))?;
                Sdf::Shape(*s)
            }
            NodeKind::Union(c) => Sdf::Union(self.list(c, &[key], path)?),
            NodeKind::Intersect(c) => Sdf::Intersect(self.list(c, &[key], path)?),
            NodeKind::Subtract(c) => Sdf::Subtract(self.list(c, &[key], path)?),
            NodeKind::Xor(c) => Sdf::Xor(self.list(c, &[key], path)?),
            NodeKind::SmoothUnion(s) => {
                let (k, blend, children) = self.smooth(s, key, path)?;
                Sdf::SmoothUnion { k, blend, children }
            }
            NodeKind::SmoothIntersect(s) => {
                let (k, blend, children) = self.smooth(s, key, path)?;
                Sdf::SmoothIntersect { k, blend, children }
            }
            NodeKind::SmoothSubtract(s) => {
                let (k, blend, children) = self.smooth(s, key, path)?;
                Sdf::SmoothSubtract { k, blend, children }
            }
            NodeKind::Elongate(e) => {
                let h = Vec3::from_array(e.size);
                if !(h.is_finite() && h.min_element() >= 0.0) {
                    let [x, y, z] = e.size;
                    return Err(Problem::new(
                        at(path, &[key, "size"]),
                        format!("every component must be >= 0, got [{x}, {y}, {z}]"),
                    ));
                }
                Sdf::Elongate(h, self.child(&e.child, key, path)?)
            }
            NodeKind::Mirror(m) => Sdf::Mirror(m.axes.flags(), self.child(&m.child, key, path)?),
            NodeKind::Repeat(r) => Sdf::Repeat {
                spacing: Vec3::from_array(r.spacing),
                count: r.count,
                child: self.child(&r.child, key, path)?,
            },
            NodeKind::Twist(w) => Sdf::Twist(w.rate, self.child(&w.child, key, path)?),
            NodeKind::Bend(w) => Sdf::Bend(w.rate, self.child(&w.child, key, path)?),
            NodeKind::Mesh(m) => {
                let here = || at(path, &[key, "path"]);
                let file = if self.options.allow_outside_paths {
                    self.base.join(&m.path)
                } else {
                    mesh::resolve(self.base, Path::new(""), &m.path)
                        .map_err(|e| Problem::new(here(), e.message(&m.path)))?
                };
                if let Some(mesh) = self.meshes.borrow().get(&file) {
                    return Ok(Sdf::Mesh(mesh.clone()));
                }
                let mesh = if self.options.allow_outside_paths {
                    TriMesh::load(&file)
                } else {
                    TriMesh::load_inside(self.base, &m.path, &mesh::Limits::default())
                };
                let mesh = mesh.map(Arc::new).map_err(|e| Problem::new(here(), e.to_string()))?;
                self.meshes.borrow_mut().insert(file, mesh.clone());
                Sdf::Mesh(mesh)
            }
        })
    }
}
