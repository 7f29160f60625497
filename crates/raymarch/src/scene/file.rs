//! The scene file's serde types: exactly what a `.json` scene may contain.
//!
//! Every struct denies unknown fields. A [`Node`] is one struct with an
//! optional field per shape, operator and modifier key (not a `flatten`ed
//! enum, which would lose both `deny_unknown_fields` and error positions);
//! that a node holds exactly one shape or operator key is checked when it is
//! lowered to an [`crate::sdf::Sdf`] (see `validate.rs`) and stated in the
//! schema as a `oneOf` of `required` lists.

use crate::material::Material;
use crate::render::{Camera, Environment, Light, RenderSettings};
use crate::sdf::shape::{self, Shape};
use crate::sdf::Blend;
use glam::{Quat, Vec3};
use schemars::JsonSchema;
use serde::de::{self, value::SeqAccessDeserializer, Deserializer, MapAccess, SeqAccess, Visitor};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fmt;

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
    pub root: Node,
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
                        return Err(de::Error::custom(format_args!(
                            "duplicate material `{name}`"
                        )));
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

/// Deserializes a present field as `Some`, so that `null` is refused.
fn some<'de, D: Deserializer<'de>, T: Deserialize<'de>>(d: D) -> Result<Option<T>, D::Error> {
    T::deserialize(d).map(Some)
}

macro_rules! node {
    ($( $(#[$m:meta])* $key:literal $field:ident : $ty:ident => $variant:ident ),* $(,)?) => {
        /// A node of the SDF tree: exactly one shape or operator key, plus
        /// optional modifiers (`translate`, `rotate`, `scale`, `material`,
        /// `round`, `onion`).
        #[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
        #[serde(deny_unknown_fields)]
        pub struct Node {
            $(
                $(#[$m])*
                #[serde(rename = $key, default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
                pub $field: Option<shape::$ty>,
            )*
            /// Union of the children: inside any of them.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub union: Option<Vec<Node>>,
            /// Intersection of the children: inside all of them.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub intersect: Option<Vec<Node>>,
            /// The first child minus all the others.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub subtract: Option<Vec<Node>>,
            /// Inside exactly one of two children (folded left for more).
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub xor: Option<Vec<Node>>,
            /// Smooth union with blend radius `k`.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub smooth_union: Option<Smooth>,
            /// Smooth intersection with blend radius `k`.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub smooth_intersect: Option<Smooth>,
            /// The first child smoothly minus the others.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub smooth_subtract: Option<Smooth>,
            /// The child stretched by `size` on each side of the origin.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub elongate: Option<Elongate>,
            /// The child mirrored across coordinate planes.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub mirror: Option<Mirror>,
            /// The child repeated on a grid.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub repeat: Option<Repeat>,
            /// The child twisted around Y by `rate` radians per unit of height.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub twist: Option<Warp>,
            /// The child bent in the XY plane by `rate` radians per unit along X.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub bend: Option<Warp>,
            /// Translation [x, y, z], applied last.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub translate: Option<[f32; 3]>,
            /// Rotation, applied after the scale and before the translation.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub rotate: Option<Rotate>,
            /// Scale, applied first: a number (uniform) or [x, y, z] (a bound, not exact).
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub scale: Option<Scale>,
            /// Name of a material from `materials`; children without one inherit it.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub material: Option<String>,
            /// Inflates the shape by this radius (rounds its edges), >= 0.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub round: Option<f32>,
            /// Keeps only a shell of this half thickness around the surface, >= 0.
            #[serde(default, deserialize_with = "some", skip_serializing_if = "Option::is_none")]
            pub onion: Option<f32>,
        }

        /// The shape keys, as [`Shape::key`] names them.
        pub const SHAPE_KEYS: &[&str] = &[$($key),*];

        impl Node {
            /// The node's shapes (a valid node has at most one), with their keys.
            pub fn shapes(&self) -> Vec<(&'static str, Shape)> {
                let mut v = Vec::new();
                $(
                    if let Some(s) = self.$field {
                        v.push(($key, Shape::$variant(s)));
                    }
                )*
                v
            }
        }
    };
}

node! {
    /// Half-space below a plane.
    "plane" plane: Plane => Plane,
    /// Sphere.
    "sphere" sphere: Sphere => Sphere,
    /// Axis-aligned box.
    "box" cuboid: Cuboid => Box,
    /// Box with rounded edges.
    "round_box" round_box: RoundBox => RoundBox,
    /// The twelve edges of a box.
    "box_frame" box_frame: BoxFrame => BoxFrame,
    /// Torus in the XZ plane.
    "torus" torus: Torus => Torus,
    /// Arc of a torus in the XY plane.
    "capped_torus" capped_torus: CappedTorus => CappedTorus,
    /// Chain link.
    "link" link: Link => Link,
    /// Capped cylinder around Y.
    "cylinder" cylinder: Cylinder => Cylinder,
    /// Infinite cylinder around Y.
    "infinite_cylinder" infinite_cylinder: InfiniteCylinder => InfiniteCylinder,
    /// Segment with a radius.
    "capsule" capsule: Capsule => Capsule,
    /// Cone frustum around Y.
    "capped_cone" capped_cone: CappedCone => CappedCone,
    /// Two spheres and their hull.
    "round_cone" round_cone: RoundCone => RoundCone,
    /// Square pyramid.
    "pyramid" pyramid: Pyramid => Pyramid,
    /// Regular octahedron.
    "octahedron" octahedron: Octahedron => Octahedron,
    /// Hexagonal prism along Z.
    "hex_prism" hex_prism: HexPrism => HexPrism,
    /// Triangular prism along Z.
    "tri_prism" tri_prism: TriPrism => TriPrism,
    /// Ellipsoid (a bound).
    "ellipsoid" ellipsoid: Ellipsoid => Ellipsoid,
    /// One triangle (unsigned).
    "triangle" triangle: Triangle => Triangle,
    /// Planar convex quad (unsigned).
    "quad" quad: Quad => Quad,
    /// Sphere with its top cut off.
    "cut_sphere" cut_sphere: CutSphere => CutSphere,
}

/// The operator keys.
pub const OPERATOR_KEYS: &[&str] = &[
    "union",
    "intersect",
    "subtract",
    "xor",
    "smooth_union",
    "smooth_intersect",
    "smooth_subtract",
    "elongate",
    "mirror",
    "repeat",
    "twist",
    "bend",
];

impl Node {
    /// The shape and operator keys present, in [`SHAPE_KEYS`] then
    /// [`OPERATOR_KEYS`] order (a valid node has exactly one).
    pub fn keys(&self) -> Vec<&'static str> {
        let ops = [
            self.union.is_some(),
            self.intersect.is_some(),
            self.subtract.is_some(),
            self.xor.is_some(),
            self.smooth_union.is_some(),
            self.smooth_intersect.is_some(),
            self.smooth_subtract.is_some(),
            self.elongate.is_some(),
            self.mirror.is_some(),
            self.repeat.is_some(),
            self.twist.is_some(),
            self.bend.is_some(),
        ];
        let mut keys: Vec<&'static str> = self.shapes().into_iter().map(|(k, _)| k).collect();
        keys.extend(
            OPERATOR_KEYS
                .iter()
                .zip(ops)
                .filter(|&(_, on)| on)
                .map(|(k, _)| *k),
        );
        keys
    }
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
    pub children: Vec<Node>,
}

/// `{"size": [x, y, z], "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Elongate {
    /// How far the child is stretched on each side of the origin, per axis, >= 0.
    pub size: [f32; 3],
    /// The stretched child.
    pub child: Box<Node>,
}

/// `{"axes": "xz", "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Mirror {
    /// The axes whose coordinate planes mirror the child.
    pub axes: MirrorAxes,
    /// The mirrored child (the half on the positive side of each plane is kept).
    pub child: Box<Node>,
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
    pub child: Box<Node>,
}

/// A twist or bend: `{"rate": radians_per_unit, "child": node}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Warp {
    /// Radians of rotation per unit of distance along the warp axis.
    pub rate: f32,
    /// The warped child; it must be bounded.
    pub child: Box<Node>,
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
                (a.is_finite() && a.length() > 1e-6)
                    .then(|| Quat::from_axis_angle(a.normalize(), degrees.to_radians()))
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
            _ if forms > 1 => err(
                "give one form of rotation: `axis` and `degrees`, `euler`, or `quaternion`, not several",
            ),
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
