//! The op table: every primitive and operator of the SDF language, once.
//!
//! A row gives an op's code in the compiled node array, its key in the scene
//! file, its kind, the layout of its packed parameters and (for primitives)
//! its exactness. Everything else is derived from the rows: the code
//! constants below, [`Shape`](crate::sdf::Shape) and its keys, the scene
//! file's keys and schema, `raymarch info`'s names, [`is_leaf`], the GPU's
//! list of supported ops and the constants header of its WGSL.
//!
//! Adding a primitive means: its formula (`sdf/primitives.rs` and the WGSL's
//! `scene.wgsl`), its parameters (`sdf/shape.rs`), one row in
//! [`for_each_primitive`], and its tests. `op_table_is_complete` in
//! `sdf/tests` fails until every part exists.
//!
//! ```
//! use raymarch::op;
//! let sphere = op::info(op::SPHERE).unwrap();
//! assert_eq!(sphere.key, "sphere");
//! assert!(op::is_leaf(op::SPHERE) && !op::is_leaf(op::UNION));
//! ```

/// How a node's value relates to the true Euclidean distance.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Exactness {
    /// The value is the Euclidean distance to the surface (signed where the shape has an inside).
    Exact,
    /// The value has the right sign and never exceeds the true distance in magnitude.
    Bound,
}

impl Exactness {
    /// Exact only when both are exact.
    pub fn and(self, o: Exactness) -> Exactness {
        if self == Exactness::Exact && o == Exactness::Exact {
            Exactness::Exact
        } else {
            Exactness::Bound
        }
    }
}

/// What an op is, which decides where it may appear in a scene file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Kind {
    /// A primitive shape: a closed-form distance, no children. A node key.
    Primitive,
    /// A triangle mesh read from a file: a leaf, like a primitive. A node key.
    Mesh,
    /// A hard or smooth boolean over its children. A node key.
    Boolean,
    /// A domain operator: it folds or warps the space its one child sees. A node key.
    Domain,
    /// Changes its one child's distance (`round`, `onion`). A modifier key.
    Modifier,
    /// A similarity or affine map of its one child's frame. Written with the
    /// `translate`, `rotate`, `scale` and `animate` modifier keys, not its own.
    Transform,
}

/// One row of the op table.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Op {
    /// Code in [`crate::compile::Node::op`].
    pub code: u32,
    /// Name of the code constant, as in this module and the WGSL header
    /// (`PRIM_` before a primitive's, `OP_` before an operator's).
    pub constant: &'static str,
    /// Key in a scene file, and the name `raymarch info` shows.
    pub key: &'static str,
    /// What the op is.
    pub kind: Kind,
    /// The packed parameters, in order (`x.xyz` takes three slots).
    pub params: &'static str,
    /// A primitive's exactness; `None` for operators, whose exactness the
    /// compiler derives from their children.
    pub exact: Option<Exactness>,
    /// One line for the docs.
    pub doc: &'static str,
}

impl Op {
    /// The op's code constant as the WGSL header names it (`PRIM_SPHERE`, `OP_UNION`).
    pub fn wgsl_name(&self) -> String {
        let prefix = if self.kind == Kind::Primitive { "PRIM_" } else { "OP_" };
        format!("{prefix}{}", self.constant)
    }

    /// Number of parameter slots the layout names (`x.xyz` counts three).
    pub fn param_slots(&self) -> usize {
        self.params
            .split_whitespace()
            .map(|p| p.rsplit_once('.').map_or(1, |(_, c)| c.len()))
            .sum()
    }

    /// True for a leaf: a primitive or a mesh, what the bench and the viewer count as an object.
    pub fn is_leaf(&self) -> bool {
        matches!(self.kind, Kind::Primitive | Kind::Mesh)
    }

    /// True when the op is written as its own exclusive key on a node
    /// (`sphere`, `union`, `repeat`, `mesh`), not as a modifier.
    pub fn is_node_key(&self) -> bool {
        !matches!(self.kind, Kind::Modifier | Kind::Transform)
    }
}

/// The primitive rows, handed to the macro `$m`:
/// `(code, CONSTANT, field, "key", Variant(Params), exactness, "param layout", "doc")`.
/// `field` names the key in Rust (`box` is a keyword); `Variant` is the
/// [`Shape`](crate::sdf::Shape) variant and `Params` its parameter struct in `sdf::shape`.
#[macro_export]
#[doc(hidden)]
macro_rules! for_each_primitive {
    ($m:ident) => {
        $m! {
            (1, PLANE, plane, "plane", Plane(Plane), Exact, "normal.xyz offset", "Half-space below a plane."),
            (2, SPHERE, sphere, "sphere", Sphere(Sphere), Exact, "radius", "Sphere."),
            (3, BOX, cuboid, "box", Box(Cuboid), Exact, "half_size.xyz", "Axis-aligned box."),
            (4, ROUND_BOX, round_box, "round_box", RoundBox(RoundBox), Exact, "half_size.xyz radius", "Box with rounded edges."),
            (5, BOX_FRAME, box_frame, "box_frame", BoxFrame(BoxFrame), Bound, "half_size.xyz thickness", "The twelve edges of a box (exact outside, a bound inside)."),
            (6, TORUS, torus, "torus", Torus(Torus), Exact, "major minor", "Torus in the XZ plane."),
            (7, CAPPED_TORUS, capped_torus, "capped_torus", CappedTorus(CappedTorus), Exact, "sin_cos.xy major minor", "Arc of a torus in the XY plane."),
            (8, LINK, link, "link", Link(Link), Exact, "half_length major minor", "Chain link."),
            (9, CYLINDER, cylinder, "cylinder", Cylinder(Cylinder), Exact, "radius half_height", "Capped cylinder around Y."),
            (10, INFINITE_CYLINDER, infinite_cylinder, "infinite_cylinder", InfiniteCylinder(InfiniteCylinder), Exact, "radius", "Infinite cylinder around Y."),
            (11, CAPSULE, capsule, "capsule", Capsule(Capsule), Exact, "a.xyz b.xyz radius", "Segment with a radius."),
            (12, CAPPED_CONE, capped_cone, "capped_cone", CappedCone(CappedCone), Exact, "half_height bottom_radius top_radius", "Cone frustum around Y."),
            (13, ROUND_CONE, round_cone, "round_cone", RoundCone(RoundCone), Exact, "bottom_radius top_radius height", "Two spheres and their hull."),
            (14, PYRAMID, pyramid, "pyramid", Pyramid(Pyramid), Exact, "base height", "Square pyramid."),
            (15, OCTAHEDRON, octahedron, "octahedron", Octahedron(Octahedron), Exact, "size", "Regular octahedron."),
            (16, HEX_PRISM, hex_prism, "hex_prism", HexPrism(HexPrism), Exact, "radius half_length", "Hexagonal prism along Z."),
            (17, TRI_PRISM, tri_prism, "tri_prism", TriPrism(TriPrism), Exact, "half_side half_length", "Triangular prism along Z."),
            (18, ELLIPSOID, ellipsoid, "ellipsoid", Ellipsoid(Ellipsoid), Bound, "radii.xyz", "Ellipsoid (a bound)."),
            (19, TRIANGLE, triangle, "triangle", Triangle(Triangle), Exact, "a.xyz b.xyz c.xyz", "One triangle (unsigned)."),
            (20, QUAD, quad, "quad", Quad(Quad), Exact, "a.xyz b.xyz c.xyz d.xyz", "Planar convex quad (unsigned)."),
            (21, CUT_SPHERE, cut_sphere, "cut_sphere", CutSphere(CutSphere), Exact, "radius cut", "Sphere with its top cut off."),
            (22, VESICA, vesica, "vesica", Vesica(Vesica), Exact, "a.xyz b.xyz width", "Lens between two points: two sphere caps swept round the segment."),
        }
    };
}

/// The operator rows, handed to the macro `$m`: `(code, CONSTANT, "key", kind, "param layout", "doc")`.
#[macro_export]
#[doc(hidden)]
macro_rules! for_each_operator {
    ($m:ident) => {
        $m! {
            (100, UNION, "union", Boolean, "", "Union of the children: inside any of them."),
            (101, INTERSECT, "intersect", Boolean, "", "Intersection of the children: inside all of them."),
            (102, SUBTRACT, "subtract", Boolean, "", "The first child minus all the others."),
            (103, XOR, "xor", Boolean, "", "Inside exactly one of two children (folded left for more)."),
            (104, SMOOTH_UNION, "smooth_union", Boolean, "k blend", "Smooth union with blend radius `k`."),
            (105, SMOOTH_INTERSECT, "smooth_intersect", Boolean, "k blend", "Smooth intersection with blend radius `k`."),
            (106, SMOOTH_SUBTRACT, "smooth_subtract", Boolean, "k blend", "The first child smoothly minus the others."),
            (110, TRANSFORM, "transform", Transform, "inverse_rotation.xyzw translation.xyz scale.xyz distance_factor", "Translation, rotation and scale of the child (or its motion)."),
            (111, ROUND, "round", Modifier, "radius", "Inflates the child by a radius (rounds its edges)."),
            (112, ONION, "onion", Modifier, "thickness", "Keeps a shell of a half thickness around the child's surface."),
            (113, ELONGATE, "elongate", Domain, "size.xyz", "The child stretched by `size` on each side of the origin."),
            (114, MIRROR, "mirror", Domain, "axes.xyz", "The child mirrored across coordinate planes."),
            (115, REPEAT, "repeat", Domain, "spacing.xyz count.xyz", "The child repeated on a grid."),
            (116, TWIST, "twist", Domain, "rate radius lipschitz", "The child twisted around Y."),
            (117, BEND, "bend", Domain, "rate radius lipschitz", "The child bent in the XY plane."),
            (118, MESH, "mesh", Mesh, "mesh_index", "A triangle mesh from an OBJ, glTF or GLB file."),
        }
    };
}

macro_rules! define_primitive_codes {
    ($(($code:literal, $c:ident, $field:ident, $key:literal, $v:ident($p:ident), $e:ident, $params:literal, $doc:literal)),* $(,)?) => {
        $(#[doc = $doc] pub const $c: u32 = $code;)*
        const PRIMITIVES: &[Op] = &[$(Op {
            code: $code,
            constant: stringify!($c),
            key: $key,
            kind: Kind::Primitive,
            params: $params,
            exact: Some(Exactness::$e),
            doc: $doc,
        }),*];
    };
}

macro_rules! define_operator_codes {
    ($(($code:literal, $c:ident, $key:literal, $kind:ident, $params:literal, $doc:literal)),* $(,)?) => {
        $(#[doc = $doc] pub const $c: u32 = $code;)*
        const OPERATORS: &[Op] = &[$(Op {
            code: $code,
            constant: stringify!($c),
            key: $key,
            kind: Kind::$kind,
            params: $params,
            exact: None,
            doc: $doc,
        }),*];
    };
}

for_each_primitive!(define_primitive_codes);
for_each_operator!(define_operator_codes);

/// Every op: the primitives, then the operators.
pub fn table() -> impl Iterator<Item = &'static Op> {
    PRIMITIVES.iter().chain(OPERATORS)
}

/// The primitives, in code order.
pub fn primitives() -> &'static [Op] {
    PRIMITIVES
}

/// The operators, in code order.
pub fn operators() -> &'static [Op] {
    OPERATORS
}

/// The row of op `code`, if it is one.
pub fn info(code: u32) -> Option<&'static Op> {
    if code >= 1 && (code as usize) <= PRIMITIVES.len() {
        return Some(&PRIMITIVES[code as usize - 1]);
    }
    OPERATORS.iter().find(|o| o.code == code)
}

/// The key of op `code`, or `"unknown"`.
pub fn name(code: u32) -> &'static str {
    info(code).map_or("unknown", |o| o.key)
}

/// True when `code` is a primitive (a closed-form shape, not a mesh).
#[inline]
pub fn is_primitive(code: u32) -> bool {
    code >= 1 && (code as usize) <= PRIMITIVES.len()
}

/// True when `code` is a leaf: a primitive or a mesh. The one answer to
/// "is this node an object?" that `info`, the bench, the viewer and the GPU share.
#[inline]
pub fn is_leaf(code: u32) -> bool {
    is_primitive(code) || code == MESH
}

/// True when `code` maps the point for its one child (transform, elongate,
/// mirror, twist, bend): the evaluators' PUSH and POP. A repetition maps it
/// too, once a cell, through its own instructions.
#[inline]
pub fn maps_point(code: u32) -> bool {
    matches!(code, TRANSFORM | ELONGATE | MIRROR | TWIST | BEND)
}

/// The row of the op whose scene-file key is `key`.
pub fn by_key(key: &str) -> Option<&'static Op> {
    table().find(|o| o.key == key)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_unique_and_primitives_are_dense() {
        let mut codes: Vec<u32> = table().map(|o| o.code).collect();
        let n = codes.len();
        codes.sort_unstable();
        codes.dedup();
        assert_eq!(codes.len(), n, "two ops share a code");
        // `info` indexes the primitives by code: 1, 2, 3, ...
        for (i, p) in PRIMITIVES.iter().enumerate() {
            assert_eq!(p.code as usize, i + 1, "{} is out of order", p.key);
        }
        for o in table() {
            assert_eq!(info(o.code), Some(o));
            assert_eq!(by_key(o.key), Some(o));
        }
        assert_eq!(info(0), None);
        assert_eq!(name(99), "unknown");
    }

    #[test]
    fn keys_are_unique_and_layouts_fit_a_node() {
        let mut keys: Vec<&str> = table().map(|o| o.key).collect();
        let n = keys.len();
        keys.sort_unstable();
        keys.dedup();
        assert_eq!(keys.len(), n, "two ops share a key");
        for o in table() {
            assert!(o.param_slots() <= 12, "{}: {} slots", o.key, o.param_slots());
            assert_eq!(o.exact.is_some(), o.kind == Kind::Primitive, "{}", o.key);
            assert!(!o.doc.is_empty() && !o.key.is_empty());
        }
        assert_eq!(info(CAPSULE).unwrap().param_slots(), 7);
    }
}
