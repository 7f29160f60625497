//! The scene file's serde types: exactly what a `.json` scene may contain.
//!
//! Every struct denies unknown fields. A [`SceneNode`] object has one shape or
//! operator key and optional modifier keys. It is read by a hand-written
//! visitor over the object's keys, not a `flatten`ed enum (which would lose
//! both `deny_unknown_fields` and error positions) nor a derived struct with
//! an `Option` per key (which costs about 800 bytes a node, 5× more, in
//! scenes of a million objects). The visitor refuses unknown, repeated and
//! second shape keys as it meets them, so errors point at the key. The
//! schema is still derived: from `NodeSchema`, one optional property per
//! key, plus a `oneOf` of one-key `required` lists (see `schema.rs`).

use crate::material::Material;
use crate::op;
use crate::render::{Camera, Environment, Light, RenderSettings};
use crate::sdf::shape::{self, Shape};
use crate::sdf::Blend;
use glam::{Quat, Vec3};
use schemars::JsonSchema;
use serde::de::{self, value::SeqAccessDeserializer, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;
use std::sync::LazyLock;

/// A whole scene file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(title = "raymarch scene")]
pub struct SceneFile {
    /// Optional URI of this schema, for editors; ignored.
    #[serde(rename = "$schema", default, skip_serializing_if = "Option::is_none")]
    pub schema: Option<String>,
    /// The camera.
    pub camera: Camera,
    /// The lights (default: none, only the sky's ambient light).
    #[serde(default)]
    pub lights: Vec<Light>,
    /// Named materials, referred to by nodes' `material` keys. A material
    /// named `default` replaces the built-in default material.
    #[serde(default)]
    #[schemars(with = "BTreeMap<String, Material>")]
    pub materials: Materials,
    /// Sky, ambient light and fog (default: a blue sky, no fog).
    #[serde(default)]
    pub environment: Environment,
    /// Render settings (the command line may override them).
    #[serde(default)]
    pub render: RenderSettings,
    /// The SDF tree.
    pub root: SceneNode,
}

/// The `materials` object, in file order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Materials(pub Vec<(String, Material)>);

impl Serialize for Materials {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.collect_map(self.0.iter().map(|(k, v)| (k, v)))
    }
}

impl<'de> Deserialize<'de> for Materials {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Materials;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("an object of named materials")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Materials, A::Error> {
                let mut out: Vec<(String, Material)> = Vec::new();
                while let Some(name) = map.next_key::<String>()? {
                    if out.iter().any(|(n, _)| *n == name) {
                        return Err(de::Error::custom(format_args!("duplicate material `{name}`")));
                    }
                    let m = map.next_value()?;
                    out.push((name, m));
                }
                Ok(Materials(out))
            }
        }
        d.deserialize_map(V)
    }
}

macro_rules! node_keys {
    ($(($code:literal, $c:ident, $field:ident, $key:literal, $variant:ident($ty:ident), $e:ident, $params:literal, $doc:literal)),* $(,)?) => {
        // The schema of [`SceneNode`]: one optional property per key. Only the
        // schema is derived from it; [`SceneNode`] itself stores the one shape or
        // operator as a [`NodeKind`], which keeps large scenes small.
        /// A node of the SDF tree: exactly one shape or operator key, plus optional modifier keys.
        #[derive(JsonSchema)]
        #[schemars(rename = "Node", deny_unknown_fields)]
        #[allow(dead_code)]
        struct NodeSchema {
            $(
                #[doc = $doc]
                #[serde(rename = $key)]
                $field: Option<shape::$ty>,
            )*
            /// Union of the children: inside any of them.
            union: Option<Vec<SceneNode>>,
            /// Intersection of the children: inside all of them.
            intersect: Option<Vec<SceneNode>>,
            /// The first child minus all the others.
            subtract: Option<Vec<SceneNode>>,
            /// Inside exactly one of two children (folded left for more).
            xor: Option<Vec<SceneNode>>,
            /// Smooth union with blend radius `k`.
            smooth_union: Option<Smooth>,
            /// Smooth intersection with blend radius `k`.
            smooth_intersect: Option<Smooth>,
            /// The first child smoothly minus the others.
            smooth_subtract: Option<Smooth>,
            /// The child stretched by `size` on each side of the origin.
            elongate: Option<Elongate>,
            /// The child mirrored across coordinate planes.
            mirror: Option<Mirror>,
            /// The child repeated on a grid.
            repeat: Option<Repeat>,
            /// The child twisted around Y by `rate` radians per unit of height.
            twist: Option<Warp>,
            /// The child bent in the XY plane by `rate` radians per unit along X.
            bend: Option<Warp>,
            /// A triangle mesh from an OBJ, glTF or GLB file.
            mesh: Option<MeshRef>,
            /// Translation [x, y, z], applied last.
            translate: Option<[f32; 3]>,
            /// Rotation, applied after the scale and before the translation.
            rotate: Option<Rotate>,
            /// Scale, applied first: a number (uniform) or [x, y, z] (a bound, not exact).
            scale: Option<Scale>,
            /// Name of a material from `materials`; children without one inherit it.
            material: Option<String>,
            /// Inflates the shape by this radius (rounds its edges), >= 0.
            round: Option<f32>,
            /// Keeps only a shell of this half thickness around the surface, >= 0.
            onion: Option<f32>,
            /// Moves the node over time: keyframes, a spin and a bob.
            animate: Option<Animate>,
        }

        /// The shape keys, as [`Shape::key`] names them (the op table's primitives).
        pub const SHAPE_KEYS: &[&str] = &[$($key),*];

        fn shape_value<'de, A: MapAccess<'de>>(key: &str, map: &mut A) -> Result<Shape, A::Error> {
            Ok(match key {
                $($key => Shape::$variant(map.next_value()?),)*
                _ => unreachable!("{key} is not a shape key"),
            })
        }

        fn serialize_shape<M: SerializeMap>(s: &Shape, map: &mut M) -> Result<(), M::Error> {
            match s {
                $(Shape::$variant(p) => map.serialize_entry($key, p),)*
            }
        }
    };
}

crate::for_each_primitive!(node_keys);

/// The keys that are not primitives ([`SHAPE_KEYS`]): the op table's
/// operators written as a node's own key, and `mesh` (a shape read from a
/// file, which [`Shape`] cannot hold).
pub static OPERATOR_KEYS: LazyLock<Vec<&'static str>> = LazyLock::new(|| {
    op::operators()
        .iter()
        .filter(|o| o.is_node_key())
        .map(|o| o.key)
        .collect()
});

/// The modifier keys, which any node may have.
pub const MODIFIER_KEYS: &[&str] = &["translate", "rotate", "scale", "material", "round", "onion", "animate"];

/// Every key a node may have: shapes, operators, then modifiers.
pub static NODE_KEYS: LazyLock<Vec<&'static str>> =
    LazyLock::new(|| [SHAPE_KEYS, &OPERATOR_KEYS, MODIFIER_KEYS].concat());

/// A node of the SDF tree: exactly one shape or operator ([`NodeKind`]),
/// plus optional modifiers. In the file it is one object:
/// `{"sphere": {"radius": 1}, "translate": [0, 1, 0], "material": "red"}`.
///
/// Deserializing, serializing and dropping a tree are safe at any depth the
/// nesting limit allows (see `scene::MAX_DEPTH`); the derived `Clone`,
/// `PartialEq` and `Debug` recurse once per level, and loading calls none
/// of them.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneNode {
    /// The shape or operator.
    pub kind: NodeKind,
    /// Translation [x, y, z], applied last.
    pub translate: Option<[f32; 3]>,
    /// Rotation, applied after the scale and before the translation.
    pub rotate: Option<Rotate>,
    /// Scale, applied first.
    pub scale: Option<Scale>,
    /// Name of a material from the file's `materials`.
    pub material: Option<String>,
    /// Inflate by this radius.
    pub round: Option<f32>,
    /// Shell of this half thickness.
    pub onion: Option<f32>,
    /// Motion over time (boxed: few nodes move).
    pub animate: Option<Box<Animate>>,
}

/// The shape or operator of a [`SceneNode`]; the variant is the node's key.
#[derive(Clone, Debug, PartialEq)]
pub enum NodeKind {
    /// A primitive (`sphere`, `box`, ...).
    Shape(Shape),
    /// `union`: inside any child.
    Union(Vec<SceneNode>),
    /// `intersect`: inside every child.
    Intersect(Vec<SceneNode>),
    /// `subtract`: the first child minus the others.
    Subtract(Vec<SceneNode>),
    /// `xor`: inside exactly one of two children.
    Xor(Vec<SceneNode>),
    /// `smooth_union`.
    SmoothUnion(Smooth),
    /// `smooth_intersect`.
    SmoothIntersect(Smooth),
    /// `smooth_subtract`.
    SmoothSubtract(Smooth),
    /// `elongate`.
    Elongate(Elongate),
    /// `mirror`.
    Mirror(Mirror),
    /// `repeat`.
    Repeat(Repeat),
    /// `twist`.
    Twist(Warp),
    /// `bend`.
    Bend(Warp),
    /// `mesh`: a triangle mesh from a file.
    Mesh(MeshRef),
}

impl NodeKind {
    /// The key naming this shape or operator in a scene file.
    pub fn key(&self) -> &'static str {
        match self {
            NodeKind::Shape(s) => s.key(),
            NodeKind::Union(_) => "union",
            NodeKind::Intersect(_) => "intersect",
            NodeKind::Subtract(_) => "subtract",
            NodeKind::Xor(_) => "xor",
            NodeKind::SmoothUnion(_) => "smooth_union",
            NodeKind::SmoothIntersect(_) => "smooth_intersect",
            NodeKind::SmoothSubtract(_) => "smooth_subtract",
            NodeKind::Elongate(_) => "elongate",
            NodeKind::Mirror(_) => "mirror",
            NodeKind::Repeat(_) => "repeat",
            NodeKind::Twist(_) => "twist",
            NodeKind::Bend(_) => "bend",
            NodeKind::Mesh(_) => "mesh",
        }
    }
}

impl SceneNode {
    /// A node with no modifiers.
    pub fn new(kind: NodeKind) -> SceneNode {
        SceneNode {
            kind,
            translate: None,
            rotate: None,
            scale: None,
            material: None,
            round: None,
            onion: None,
            animate: None,
        }
    }
}

/// Moves the children of `kind` into `out`, leaving it childless (a domain
/// operator keeps an empty union as its child).
fn take_children(kind: &mut NodeKind, out: &mut Vec<SceneNode>) {
    let mut one = |c: &mut Box<SceneNode>| {
        out.push(std::mem::replace(&mut **c, SceneNode::new(NodeKind::Union(Vec::new()))));
    };
    match kind {
        NodeKind::Shape(_) | NodeKind::Mesh(_) => {}
        NodeKind::Union(c) | NodeKind::Intersect(c) | NodeKind::Subtract(c) | NodeKind::Xor(c) => out.append(c),
        NodeKind::SmoothUnion(s) | NodeKind::SmoothIntersect(s) | NodeKind::SmoothSubtract(s) => {
            out.append(&mut s.children)
        }
        NodeKind::Elongate(e) => one(&mut e.child),
        NodeKind::Mirror(m) => one(&mut m.child),
        NodeKind::Repeat(r) => one(&mut r.child),
        NodeKind::Twist(w) | NodeKind::Bend(w) => one(&mut w.child),
    }
}

/// Dropping a tree takes it apart with a work list instead of recursing
/// once per level, which would overflow the stack on a file nested
/// thousands of nodes deep.
impl Drop for SceneNode {
    fn drop(&mut self) {
        let leaf = match &self.kind {
            NodeKind::Shape(_) | NodeKind::Mesh(_) => true,
            NodeKind::Union(c) | NodeKind::Intersect(c) | NodeKind::Subtract(c) | NodeKind::Xor(c) => c.is_empty(),
            _ => false,
        };
        if leaf {
            return;
        }
        let mut work = Vec::new();
        take_children(&mut self.kind, &mut work);
        while let Some(mut n) = work.pop() {
            take_children(&mut n.kind, &mut work);
        }
    }
}

impl From<Shape> for SceneNode {
    fn from(s: Shape) -> SceneNode {
        SceneNode::new(NodeKind::Shape(s))
    }
}

impl JsonSchema for SceneNode {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "Node".into()
    }
    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        NodeSchema::json_schema(generator)
    }
}

impl Serialize for SceneNode {
    /// Recursive, as serde is, but on a stack that grows on the heap
    /// (`stacker::maybe_grow` at every node), so a deep tree serializes
    /// without overflowing the thread's stack.
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        stacker::maybe_grow(RED_ZONE, STACK_SEGMENT, || self.serialize_here(s))
    }
}

/// Stack left below which a recursive step continues on a new segment.
const RED_ZONE: usize = 64 * 1024;
/// Size of each new stack segment.
const STACK_SEGMENT: usize = 2 * 1024 * 1024;

impl SceneNode {
    fn serialize_here<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(None)?;
        match &self.kind {
            NodeKind::Shape(sh) => serialize_shape(sh, &mut m)?,
            NodeKind::Union(c) | NodeKind::Intersect(c) | NodeKind::Subtract(c) | NodeKind::Xor(c) => {
                m.serialize_entry(self.kind.key(), c)?
            }
            NodeKind::SmoothUnion(v) | NodeKind::SmoothIntersect(v) | NodeKind::SmoothSubtract(v) => {
                m.serialize_entry(self.kind.key(), v)?
            }
            NodeKind::Elongate(v) => m.serialize_entry("elongate", v)?,
            NodeKind::Mirror(v) => m.serialize_entry("mirror", v)?,
            NodeKind::Repeat(v) => m.serialize_entry("repeat", v)?,
            NodeKind::Twist(v) | NodeKind::Bend(v) => m.serialize_entry(self.kind.key(), v)?,
            NodeKind::Mesh(v) => m.serialize_entry("mesh", v)?,
        }
        if let Some(v) = &self.translate {
            m.serialize_entry("translate", v)?;
        }
        if let Some(v) = &self.rotate {
            m.serialize_entry("rotate", v)?;
        }
        if let Some(v) = &self.scale {
            m.serialize_entry("scale", v)?;
        }
        if let Some(v) = &self.material {
            m.serialize_entry("material", v)?;
        }
        if let Some(v) = &self.round {
            m.serialize_entry("round", v)?;
        }
        if let Some(v) = &self.onion {
            m.serialize_entry("onion", v)?;
        }
        if let Some(v) = &self.animate {
            m.serialize_entry("animate", v)?;
        }
        m.end()
    }
}

/// A key of a node object, checked against [`NODE_KEYS`].
struct NodeKey(&'static str);

impl<'de> Deserialize<'de> for NodeKey {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl Visitor<'_> for V {
            type Value = NodeKey;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a shape, operator or modifier key")
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<NodeKey, E> {
                NODE_KEYS
                    .iter()
                    .find(|k| **k == v)
                    .map(|k| NodeKey(k))
                    .ok_or_else(|| E::unknown_field(v, &NODE_KEYS))
            }
        }
        d.deserialize_identifier(V)
    }
}

/// The message of a node with no shape or operator key.
pub(crate) fn no_key_message() -> String {
    format!(
        "a node must have exactly one shape or operator key, and this one has none \
         (shapes: {}; operators: {})",
        SHAPE_KEYS.join(", "),
        OPERATOR_KEYS.join(", ")
    )
}

/// The start of the message of a node with a second shape or operator key.
pub(crate) const SECOND_KEY: &str = "a node must have exactly one shape or operator key";

impl<'de> Deserialize<'de> for SceneNode {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = SceneNode;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a node: an object with one shape or operator key")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SceneNode, A::Error> {
                fn once<T, E: de::Error>(slot: &Option<T>, key: &'static str) -> Result<(), E> {
                    match slot {
                        Some(_) => Err(E::duplicate_field(key)),
                        None => Ok(()),
                    }
                }
                let mut kind: Option<NodeKind> = None;
                let (mut translate, mut rotate, mut scale) = (None, None, None);
                let (mut material, mut round, mut onion) = (None, None, None);
                let mut animate = None;
                while let Some(NodeKey(key)) = map.next_key()? {
                    match key {
                        "translate" => {
                            once(&translate, key)?;
                            translate = Some(map.next_value()?);
                        }
                        "rotate" => {
                            once(&rotate, key)?;
                            rotate = Some(map.next_value()?);
                        }
                        "scale" => {
                            once(&scale, key)?;
                            scale = Some(map.next_value()?);
                        }
                        "material" => {
                            once(&material, key)?;
                            material = Some(map.next_value()?);
                        }
                        "round" => {
                            once(&round, key)?;
                            round = Some(map.next_value()?);
                        }
                        "onion" => {
                            once(&onion, key)?;
                            onion = Some(map.next_value()?);
                        }
                        "animate" => {
                            once(&animate, key)?;
                            animate = Some(map.next_value()?);
                        }
                        _ => {
                            if let Some(k) = &kind {
                                let first = k.key();
                                return Err(if first == key {
                                    de::Error::duplicate_field(key)
                                } else {
                                    de::Error::custom(format_args!(
                                        "{SECOND_KEY}, and this one already has `{first}` \
                                         (combine several shapes with `union`)"
                                    ))
                                });
                            }
                            kind = Some(match key {
                                "union" => NodeKind::Union(map.next_value()?),
                                "intersect" => NodeKind::Intersect(map.next_value()?),
                                "subtract" => NodeKind::Subtract(map.next_value()?),
                                "xor" => NodeKind::Xor(map.next_value()?),
                                "smooth_union" => NodeKind::SmoothUnion(map.next_value()?),
                                "smooth_intersect" => NodeKind::SmoothIntersect(map.next_value()?),
                                "smooth_subtract" => NodeKind::SmoothSubtract(map.next_value()?),
                                "elongate" => NodeKind::Elongate(map.next_value()?),
                                "mirror" => NodeKind::Mirror(map.next_value()?),
                                "repeat" => NodeKind::Repeat(map.next_value()?),
                                "twist" => NodeKind::Twist(map.next_value()?),
                                "bend" => NodeKind::Bend(map.next_value()?),
                                "mesh" => NodeKind::Mesh(map.next_value()?),
                                shape => NodeKind::Shape(shape_value(shape, &mut map)?),
                            });
                        }
                    }
                }
                let Some(kind) = kind else {
                    return Err(de::Error::custom(no_key_message()));
                };
                Ok(SceneNode {
                    kind,
                    translate,
                    rotate,
                    scale,
                    material,
                    round,
                    onion,
                    animate,
                })
            }
        }
        d.deserialize_struct("Node", &NODE_KEYS, V)
    }
}

/// `{"path": "models/spot.obj"}`: a triangle mesh file (`.obj`, `.gltf`,
/// `.glb`), relative to the scene file's directory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MeshRef {
    /// The mesh file, relative to the scene file's directory and inside it (`..` out of it, absolute paths
    /// and links to elsewhere need `--allow-outside-paths`).
    pub path: String,
    /// `smooth` (the corner normals interpolated at the closest point: the file's, or area-weighted with a
    /// 30° crease angle) or `flat` (each triangle's plane). Default: smooth when the file carries vertex
    /// normals, flat otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shading: Option<crate::mesh::Shading>,
}

/// A smooth boolean: `{"k": 0.2, "blend": "quadratic", "children": [...]}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Smooth {
    /// Blend radius, >= 0: the most the surface moves where children meet.
    pub k: f32,
    /// Polynomial: `quadratic` (default, C1) or `cubic` (C2).
    #[serde(default)]
    pub blend: Blend,
    /// The children (at least one).
    pub children: Vec<SceneNode>,
}

/// `{"size": [x, y, z], "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Elongate {
    /// How far the child is stretched on each side of the origin, per axis, >= 0.
    pub size: [f32; 3],
    /// The stretched child.
    pub child: Box<SceneNode>,
}

/// `{"axes": "xz", "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Mirror {
    /// The axes whose coordinate planes mirror the child.
    pub axes: MirrorAxes,
    /// The mirrored child (the half on the positive side of each plane is kept).
    pub child: Box<SceneNode>,
}

/// Axes to mirror: letters (`"x"`, `"xz"`, `"xyz"`) or `[bool, bool, bool]`.
#[derive(Clone, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum MirrorAxes {
    /// Distinct letters from `x`, `y`, `z`, at least one.
    Letters(String),
    /// One flag per axis: [x, y, z].
    Flags([bool; 3]),
}

impl MirrorAxes {
    /// One flag per axis.
    pub fn flags(&self) -> [bool; 3] {
        match self {
            MirrorAxes::Flags(f) => *f,
            MirrorAxes::Letters(s) => [s.contains('x'), s.contains('y'), s.contains('z')],
        }
    }
}

impl<'de> Deserialize<'de> for MirrorAxes {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = MirrorAxes;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("axis letters such as \"xz\", or [bool, bool, bool]")
            }
            fn visit_str<E: de::Error>(self, s: &str) -> Result<MirrorAxes, E> {
                let mut seen = [false; 3];
                for c in s.chars() {
                    let Some(a) = "xyz".find(c) else {
                        return Err(E::invalid_value(de::Unexpected::Str(s), &self));
                    };
                    if std::mem::replace(&mut seen[a], true) {
                        return Err(E::custom(format_args!("axis `{c}` is given twice in \"{s}\"")));
                    }
                }
                if s.is_empty() {
                    return Err(E::invalid_value(de::Unexpected::Str(s), &self));
                }
                Ok(MirrorAxes::Letters(s.to_string()))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<MirrorAxes, A::Error> {
                <[bool; 3]>::deserialize(SeqAccessDeserializer::new(seq)).map(MirrorAxes::Flags)
            }
        }
        d.deserialize_any(V)
    }
}

/// `{"spacing": [x, y, z], "count": [nx, ny, nz], "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Repeat {
    /// Cell size per axis, >= 0; 0 leaves that axis alone. At least one > 0.
    pub spacing: [f32; 3],
    /// Copies per axis, each >= 1, centred on the origin; absent: forever.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub count: Option<[u32; 3]>,
    /// The repeated child; it must fit inside one cell.
    pub child: Box<SceneNode>,
}

/// A twist or bend: `{"rate": radians_per_unit, "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Warp {
    /// Radians of rotation per unit of distance along the warp axis.
    pub rate: f32,
    /// The warped child; it must be bounded.
    pub child: Box<SceneNode>,
}

/// A rotation, in one of three forms.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
#[schemars(deny_unknown_fields)]
pub enum Rotate {
    /// `{"axis": [x, y, z], "degrees": d}`: right-handed about `axis`.
    AxisAngle {
        /// Rotation axis (normalized on load; must not be zero).
        axis: [f32; 3],
        /// Angle in degrees, counter-clockwise looking down the axis.
        degrees: f32,
    },
    /// `{"euler": [x, y, z]}`: degrees about world X, then Y, then Z (R = Rz·Ry·Rx).
    Euler {
        /// Angles in degrees about X, Y and Z.
        euler: [f32; 3],
    },
    /// `{"quaternion": [x, y, z, w]}` as in glTF (normalized on load).
    Quaternion {
        /// The components x, y, z, w.
        quaternion: [f32; 4],
    },
}

impl Rotate {
    /// The rotation as a quaternion, or `None` for a zero axis or quaternion.
    pub fn quat(&self) -> Option<Quat> {
        match *self {
            Rotate::AxisAngle { axis, degrees } => {
                let a = Vec3::from_array(axis);
                (a.is_finite() && a.length() > 1e-6).then(|| Quat::from_axis_angle(a.normalize(), degrees.to_radians()))
            }
            Rotate::Euler { euler: [x, y, z] } => Some(
                Quat::from_rotation_z(z.to_radians())
                    * Quat::from_rotation_y(y.to_radians())
                    * Quat::from_rotation_x(x.to_radians()),
            ),
            Rotate::Quaternion { quaternion } => {
                let q = Quat::from_array(quaternion);
                (q.is_finite() && q.length() > 1e-6).then(|| q.normalize())
            }
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRotate {
    axis: Option<[f32; 3]>,
    degrees: Option<f32>,
    euler: Option<[f32; 3]>,
    quaternion: Option<[f32; 4]>,
}

impl<'de> Deserialize<'de> for Rotate {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let r = RawRotate::deserialize(d)?;
        let forms = usize::from(r.axis.is_some() || r.degrees.is_some())
            + usize::from(r.euler.is_some())
            + usize::from(r.quaternion.is_some());
        let err = |m: &str| Err(de::Error::custom(m));
        match (r.axis, r.degrees, r.euler, r.quaternion) {
            _ if forms > 1 => {
                err("give one form of rotation: `axis` and `degrees`, `euler`, or `quaternion`, not several")
            }
            (Some(axis), Some(degrees), None, None) => Ok(Rotate::AxisAngle { axis, degrees }),
            (Some(_), None, _, _) => err("`axis` needs `degrees`"),
            (None, Some(_), _, _) => err("`degrees` needs an `axis`"),
            (None, None, Some(euler), None) => Ok(Rotate::Euler { euler }),
            (None, None, None, Some(quaternion)) => Ok(Rotate::Quaternion { quaternion }),
            _ => err("expected `axis` and `degrees`, `euler`, or `quaternion`"),
        }
    }
}

/// A scale: a number (uniform, exact) or [x, y, z] (non-uniform, a bound).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, JsonSchema)]
#[serde(untagged)]
pub enum Scale {
    /// The same factor on every axis, > 0.
    Uniform(f32),
    /// One factor per axis, each > 0.
    PerAxis([f32; 3]),
}

impl Scale {
    /// The factor per axis.
    pub fn vec(&self) -> Vec3 {
        match *self {
            Scale::Uniform(s) => Vec3::splat(s),
            Scale::PerAxis(v) => Vec3::from_array(v),
        }
    }
}

impl<'de> Deserialize<'de> for Scale {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = Scale;
            fn expecting(&self, f: &mut fmt::Formatter) -> fmt::Result {
                f.write_str("a number or an array of 3 numbers")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v as f32))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v as f32))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<Scale, E> {
                Ok(Scale::Uniform(v as f32))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, seq: A) -> Result<Scale, A::Error> {
                <[f32; 3]>::deserialize(SeqAccessDeserializer::new(seq)).map(Scale::PerAxis)
            }
        }
        d.deserialize_any(V)
    }
}

/// `{"keyframes": [...], "loop": true, "spin": {...}, "bob": {...}}`: a
/// node's motion over time. At least one of the three is given.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Animate {
    /// Keyframes by strictly increasing time (at least one). A channel
    /// (`translate`, `rotate`, `scale`) keyframed once must be in every
    /// keyframe, and then not on the node itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub keyframes: Option<Vec<Keyframe>>,
    /// Repeat the keyframes' time range (default: hold the first and last pose).
    #[serde(default, rename = "loop", skip_serializing_if = "std::ops::Not::not")]
    pub looped: bool,
    /// A turn about an axis through the node's origin, once per `period`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub spin: Option<Spin>,
    /// A back-and-forth motion along an axis.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub bob: Option<Bob>,
}

/// `{"time": 1.5, "translate": [0, 1, 0], "rotate": {...}, "scale": 2}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Keyframe {
    /// Seconds; greater than the previous keyframe's.
    pub time: f32,
    /// Translation at this time (linear in between).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub translate: Option<[f32; 3]>,
    /// Rotation at this time (slerp in between).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub rotate: Option<Rotate>,
    /// Scale at this time (linear in between).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scale: Option<Scale>,
}

/// `{"axis": [0, 1, 0], "period": 4}`: one turn every `period` seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Spin {
    /// Axis (normalized on load; not zero); counter-clockwise looking down it.
    pub axis: [f32; 3],
    /// Seconds per turn, > 0.
    pub period: f32,
    /// Fraction of a turn at time 0 (default 0).
    #[serde(default)]
    pub phase: f32,
}

/// `{"axis": [0, 1, 0], "amplitude": 0.2, "period": 2}`: an offset of
/// `amplitude · sin(2π(t / period + phase))` along `axis`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Bob {
    /// Direction (normalized on load; not zero).
    pub axis: [f32; 3],
    /// Largest offset, >= 0.
    pub amplitude: f32,
    /// Seconds per cycle, > 0.
    pub period: f32,
    /// Fraction of a cycle at time 0 (default 0).
    #[serde(default)]
    pub phase: f32,
}
