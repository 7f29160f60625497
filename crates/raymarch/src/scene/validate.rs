//! From a parsed [`SceneFile`] to a validated [`Scene`]: every value is
//! checked, material names are resolved, and each [`SceneNode`] is lowered to an
//! [`Sdf`] as shape → Round → Onion → Material → Transform (outermost).
//! Finally the tree is compiled once, so that whatever the compiler refuses
//! is refused here, with its path.

use super::error::{Problem, SceneError};
use super::file::{Animate, NodeKind, SceneFile, SceneNode};
use super::locate::Seg;
use super::Scene;
use crate::compile::{CompileLimits, CompiledTree};
use crate::material::Material;
use crate::mesh::{self, TriMesh};
use crate::sdf::animate::{Bob, Keyframe, Spin};
use crate::sdf::{Animation, MaterialId, Sdf, Transform};
use glam::{Quat, Vec3};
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
    let root = lower.tree(&file.root)?;

    // The compiler checks what lowering leaves to it (shape parameters,
    // blend radii, sizes, repeat cells, twist bounds, node limits), once: its
    // tree is the scene's. Its paths start at the root, like ours.
    let tree = CompiledTree::new(&root, materials.clone(), CompileLimits::default())
        .map_err(|e| Problem::new(e.path, e.message))?;

    Ok(Scene {
        camera: file.camera,
        lights: file.lights.clone(),
        environment: file.environment,
        render: file.render,
        material_names: names,
        root,
        tree,
    })
}

/// A rotation's quaternion; `path` is the `rotate` field's.
fn rotation(r: &super::Rotate, path: &[Seg]) -> Result<Quat, Problem> {
    r.quat().ok_or_else(|| match r {
        super::Rotate::Quaternion { .. } => Problem::new(at(path, &["quaternion"]), "must not be the zero quaternion"),
        _ => Problem::new(at(path, &["axis"]), "must not be the zero vector"),
    })
}

/// A unit axis; `path` is the `axis` field's.
fn unit_axis(v: [f32; 3], path: &[Seg]) -> Result<Vec3, Problem> {
    let a = Vec3::from_array(v);
    if !(a.is_finite() && a.length() > 1e-6) {
        return Err(Problem::new(path.to_vec(), "must not be the zero vector"));
    }
    Ok(a.normalize())
}

/// Checks a node's `animate` block and builds its [`Animation`] over the
/// node's static transform `base`.
fn animation(a: &Animate, base: Transform, n: &SceneNode, path: &[Seg]) -> Result<Animation, Problem> {
    let here = at(path, &["animate"]);
    if a.keyframes.is_none() && a.spin.is_none() && a.bob.is_none() {
        return Err(Problem::new(here, "give at least one of `keyframes`, `spin` and `bob`"));
    }
    let mut keys = Vec::new();
    if let Some(list) = &a.keyframes {
        let kpath = at(&here, &["keyframes"]);
        if list.is_empty() {
            return Err(Problem::new(kpath, "must have at least one keyframe"));
        }
        // A channel keyframed once is keyframed everywhere, and only there.
        let first = &list[0];
        let channels = [
            ("translate", first.translate.is_some(), n.translate.is_some()),
            ("rotate", first.rotate.is_some(), n.rotate.is_some()),
            ("scale", first.scale.is_some(), n.scale.is_some()),
        ];
        if channels.iter().all(|c| !c.1) {
            let mut p = kpath.clone();
            p.push(Seg::Index(0));
            return Err(Problem::new(p, "a keyframe must set `translate`, `rotate` or `scale`"));
        }
        for (name, keyed, on_node) in channels {
            if keyed && on_node {
                return Err(Problem::new(
                    at(path, &[name]),
                    format!("`{name}` is also keyframed in `animate.keyframes`: give it in one place"),
                ));
            }
        }
        for (i, k) in list.iter().enumerate() {
            let mut p = kpath.clone();
            p.push(Seg::Index(i));
            if !k.time.is_finite() {
                return Err(Problem::new(
                    at(&p, &["time"]),
                    format!("must be finite, got {}", k.time),
                ));
            }
            if i > 0 && k.time <= list[i - 1].time {
                return Err(Problem::new(
                    at(&p, &["time"]),
                    format!(
                        "keyframe times must increase: {} is not after the previous keyframe's {}",
                        k.time,
                        list[i - 1].time
                    ),
                ));
            }
            let given = [k.translate.is_some(), k.rotate.is_some(), k.scale.is_some()];
            for (c, (name, keyed, _)) in channels.iter().enumerate() {
                if given[c] != *keyed {
                    let message = if *keyed {
                        format!("keyframe 0 sets `{name}`, so every keyframe must (this one does not)")
                    } else {
                        format!("sets `{name}`, which keyframe 0 does not: a channel is keyframed in every keyframe or in none")
                    };
                    return Err(Problem::new(if *keyed { p.clone() } else { at(&p, &[name]) }, message));
                }
            }
            keys.push(Keyframe {
                time: k.time,
                translation: k.translate.map(Vec3::from_array),
                rotation: k
                    .rotate
                    .as_ref()
                    .map(|r| rotation(r, &at(&p, &["rotate"])))
                    .transpose()?,
                scale: k.scale.as_ref().map(|s| s.vec()),
            });
        }
    }
    let spin = match &a.spin {
        Some(s) => {
            let p = at(&here, &["spin"]);
            Some(Spin {
                axis: unit_axis(s.axis, &at(&p, &["axis"]))?,
                period: s.period,
                phase: s.phase,
            })
        }
        None => None,
    };
    let bob = match &a.bob {
        Some(b) => {
            let p = at(&here, &["bob"]);
            if !(b.amplitude.is_finite() && b.amplitude >= 0.0) {
                return Err(Problem::new(
                    at(&p, &["amplitude"]),
                    format!("must be >= 0, got {}", b.amplitude),
                ));
            }
            Some(Bob {
                axis: unit_axis(b.axis, &at(&p, &["axis"]))?,
                amplitude: b.amplitude,
                period: b.period,
                phase: b.phase,
            })
        }
        None => None,
    };
    Ok(Animation {
        base,
        keys,
        looped: a.looped,
        spin,
        bob,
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

/// A node of the file being lowered, on the walk's explicit stack (one per
/// level, from the root).
struct Frame<'n> {
    node: &'n SceneNode,
    /// Where its children's trees start in the walk's stack of finished ones.
    start: usize,
}

/// A node's children and the keys that lead to them from it: a list's
/// elements are at `key[i]` (`key.children[i]` for a blend), a domain
/// operator's child at `key.child`.
fn children(n: &SceneNode) -> (&[SceneNode], &'static [&'static str], bool) {
    match &n.kind {
        NodeKind::Shape(_) | NodeKind::Mesh(_) => (&[], &[], false),
        NodeKind::Union(c) => (c, &["union"], true),
        NodeKind::Intersect(c) => (c, &["intersect"], true),
        NodeKind::Subtract(c) => (c, &["subtract"], true),
        NodeKind::Xor(c) => (c, &["xor"], true),
        NodeKind::SmoothUnion(s) => (&s.children, &["smooth_union", "children"], true),
        NodeKind::SmoothIntersect(s) => (&s.children, &["smooth_intersect", "children"], true),
        NodeKind::SmoothSubtract(s) => (&s.children, &["smooth_subtract", "children"], true),
        NodeKind::Elongate(e) => (std::slice::from_ref(&*e.child), &["elongate", "child"], false),
        NodeKind::Mirror(m) => (std::slice::from_ref(&*m.child), &["mirror", "child"], false),
        NodeKind::Repeat(r) => (std::slice::from_ref(&*r.child), &["repeat", "child"], false),
        NodeKind::Twist(w) => (std::slice::from_ref(&*w.child), &["twist", "child"], false),
        NodeKind::Bend(w) => (std::slice::from_ref(&*w.child), &["bend", "child"], false),
    }
}

/// The path from the root to the node on top of `stack`, each frame's child
/// being lowered being the next one after those finished.
fn path(stack: &[Frame]) -> Vec<Seg> {
    let mut out = vec![key("root")];
    for w in stack.windows(2) {
        let (_, keys, indexed) = children(w[0].node);
        out.extend(keys.iter().map(|k| key(k)));
        if indexed {
            out.push(Seg::Index(w[1].start - w[0].start));
        }
    }
    out
}

impl Lower<'_> {
    /// Lowers the tree under `root` without recursion: an explicit stack
    /// holds one [`Frame`] per level, so a file nested as deep as
    /// [`super::MAX_DEPTH`] allows never overflows the thread's stack. The
    /// first error in a depth-first walk is reported, as a recursive walk
    /// would: a node's own fields after its children's.
    fn tree(&self, root: &SceneNode) -> Result<Sdf, Problem> {
        let mut stack: Vec<Frame> = Vec::new();
        // The finished children of every open frame, in order.
        let mut built: Vec<Sdf> = Vec::new();
        let mut next = Some(root);
        loop {
            if let Some(node) = next.take() {
                stack.push(Frame {
                    node,
                    start: built.len(),
                });
                let (kids, keys, _) = children(node);
                if kids.is_empty() && !keys.is_empty() {
                    return Err(Problem::new(at(&path(&stack), keys), "must have at least one child"));
                }
            }
            let Some(top) = stack.last() else {
                unreachable!("the root's frame is popped only to return");
            };
            let (kids, _, _) = children(top.node);
            let done = built.len() - top.start;
            if done < kids.len() {
                next = Some(&kids[done]);
                continue;
            }
            let here = || path(&stack);
            let core = self.core(top.node, built.drain(top.start..), &here)?;
            let sdf = self.wrap(top.node, core, &here)?;
            stack.pop();
            if stack.is_empty() {
                return Ok(sdf);
            }
            built.push(sdf);
        }
    }

    /// The node's modifiers around its shape or operator `sdf`:
    /// shape → Round → Onion → Material → Transform (outermost).
    fn wrap(&self, n: &SceneNode, mut sdf: Sdf, path: &dyn Fn() -> Vec<Seg>) -> Result<Sdf, Problem> {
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
                    at(&path(), &["material"]),
                    format!("unknown material `{name}` (the file defines {})", known.join(", ")),
                ));
            };
            sdf = Sdf::Material(id, Box::new(sdf));
        }
        // Checked with paths relative to the node, which is made whole only
        // for an error (a deep node's path is long).
        let whole = |mut p: Problem| {
            let mut full = path();
            full.append(&mut p.path);
            p.path = full;
            p
        };
        if let Some(a) = &n.animate {
            let base = self.transform(n, &[]).map_err(whole)?;
            let a = animation(a, base, n, &[]).map_err(whole)?;
            sdf = Sdf::Animate(Arc::new(a), Box::new(sdf));
        } else if n.translate.is_some() || n.rotate.is_some() || n.scale.is_some() {
            sdf = Sdf::Transform(self.transform(n, &[]).map_err(whole)?, Box::new(sdf));
        }
        Ok(sdf)
    }

    fn transform(&self, n: &SceneNode, path: &[Seg]) -> Result<Transform, Problem> {
        let mut t = Transform::default();
        if let Some(v) = n.translate {
            t.translation = Vec3::from_array(v);
        }
        if let Some(r) = &n.rotate {
            t.rotation = rotation(r, &at(path, &["rotate"]))?;
        }
        if let Some(s) = &n.scale {
            t.scale = s.vec();
        }
        Ok(t)
    }

    /// The node's shape or operator over its lowered `children`.
    fn core(
        &self,
        n: &SceneNode,
        mut children: impl Iterator<Item = Sdf>,
        path: &dyn Fn() -> Vec<Seg>,
    ) -> Result<Sdf, Problem> {
        let key = n.kind.key();
        let mut one = || Box::new(children.next().expect("a domain operator has its child"));
        Ok(match &n.kind {
            NodeKind::Shape(s) => Sdf::Shape(*s),
            NodeKind::Union(_) => Sdf::Union(children.collect()),
            NodeKind::Intersect(_) => Sdf::Intersect(children.collect()),
            NodeKind::Subtract(_) => Sdf::Subtract(children.collect()),
            NodeKind::Xor(_) => Sdf::Xor(children.collect()),
            NodeKind::SmoothUnion(s) => Sdf::SmoothUnion {
                k: s.k,
                blend: s.blend,
                children: children.collect(),
            },
            NodeKind::SmoothIntersect(s) => Sdf::SmoothIntersect {
                k: s.k,
                blend: s.blend,
                children: children.collect(),
            },
            NodeKind::SmoothSubtract(s) => Sdf::SmoothSubtract {
                k: s.k,
                blend: s.blend,
                children: children.collect(),
            },
            NodeKind::Elongate(e) => Sdf::Elongate(Vec3::from_array(e.size), one()),
            NodeKind::Mirror(m) => Sdf::Mirror(m.axes.flags(), one()),
            NodeKind::Repeat(r) => Sdf::Repeat {
                spacing: Vec3::from_array(r.spacing),
                count: r.count,
                child: one(),
            },
            NodeKind::Twist(w) => Sdf::Twist(w.rate, one()),
            NodeKind::Bend(w) => Sdf::Bend(w.rate, one()),
            NodeKind::Mesh(m) => {
                let here = || at(&path(), &[key, "path"]);
                let file = if self.options.allow_outside_paths {
                    self.base.join(&m.path)
                } else {
                    mesh::resolve(self.base, Path::new(""), &m.path)
                        .map_err(|e| Problem::new(here(), e.message(&m.path)))?
                };
                let shading = |mesh: &TriMesh| m.shading.unwrap_or_else(|| mesh.default_shading());
                if let Some(mesh) = self.meshes.borrow().get(&file) {
                    return Ok(Sdf::Mesh(mesh.clone(), shading(mesh)));
                }
                let mesh = if self.options.allow_outside_paths {
                    TriMesh::load(&file)
                } else {
                    TriMesh::load_inside(self.base, &m.path, &mesh::MeshLimits::default())
                };
                let mesh = mesh.map(Arc::new).map_err(|e| Problem::new(here(), e.to_string()))?;
                self.meshes.borrow_mut().insert(file, mesh.clone());
                Sdf::Mesh(mesh.clone(), shading(&mesh))
            }
        })
    }
}
