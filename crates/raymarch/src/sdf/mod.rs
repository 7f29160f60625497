//! The SDF language: primitives, booleans, smooth blends, transforms and
//! domain operators, as a tree that [`crate::compile`] flattens.
//!
//! Build trees with the constructors and the chaining methods:
//!
//! ```
//! use raymarch::sdf::Sdf;
//! use glam::Vec3;
//! let s = Sdf::union(vec![
//!     Sdf::sphere(1.0).translate(Vec3::Y),
//!     Sdf::cuboid(Vec3::splat(0.5)).round(0.05),
//! ]);
//! # let _ = s;
//! ```

pub mod animate;
pub mod domain;
pub mod ops;
pub mod primitives;
pub mod shape;
pub mod transform;

pub use crate::op::Exactness;
pub use animate::Animation;
pub use ops::Blend;
pub use shape::Shape;
pub use transform::Transform;

use glam::{Quat, Vec3};

/// Index of a material in the scene's material table.
pub type MaterialId = u32;

/// A node of the SDF tree.
///
/// A tree may be millions of levels deep: dropping one is iterative (see
/// the `Drop` impl), and so is every walk that loading and compiling make
/// ([`Sdf::children`] lists a node's children for such walks;
/// [`Sdf::into_children`] moves them out, since a pattern cannot move out of
/// a type with `Drop`). The derived `Clone`, `PartialEq` and `Debug` still
/// recurse once per level: loading, compiling and rendering call none of
/// them, so keep them for trees of ordinary depth.
#[derive(Clone, Debug, PartialEq)]
pub enum Sdf {
    /// A primitive.
    Shape(Shape),
    /// Inside any child: `min`.
    Union(Vec<Sdf>),
    /// Inside every child: `max`.
    Intersect(Vec<Sdf>),
    /// The first child minus all the others: `max(a, -b, ...)`.
    Subtract(Vec<Sdf>),
    /// Inside exactly one of two children (folded left for more).
    Xor(Vec<Sdf>),
    /// Smooth union with blend radius `k`.
    SmoothUnion {
        /// Blend radius: the most the surface moves out where children meet.
        k: f32,
        /// Polynomial kind.
        blend: Blend,
        /// The blended children.
        children: Vec<Sdf>,
    },
    /// Smooth intersection with blend radius `k`.
    SmoothIntersect {
        /// Blend radius.
        k: f32,
        /// Polynomial kind.
        blend: Blend,
        /// The intersected children.
        children: Vec<Sdf>,
    },
    /// The first child smoothly minus the others.
    SmoothSubtract {
        /// Blend radius.
        k: f32,
        /// Polynomial kind.
        blend: Blend,
        /// Base, then the cutters.
        children: Vec<Sdf>,
    },
    /// Scale, rotate, translate.
    Transform(Transform, Box<Sdf>),
    /// A transform that changes with time (keyframes, spin, bob); its
    /// compiled node is updated by [`crate::field::CompiledSdf::set_time`].
    Animate(std::sync::Arc<Animation>, Box<Sdf>),
    /// Inflate by `r` (rounds edges).
    Round(f32, Box<Sdf>),
    /// Shell of half thickness `t` around the surface.
    Onion(f32, Box<Sdf>),
    /// Stretch by `h` on each side of the origin.
    Elongate(Vec3, Box<Sdf>),
    /// Mirror across the planes x = 0, y = 0, z = 0 where set.
    Mirror([bool; 3], Box<Sdf>),
    /// Domain repetition with cell size `spacing` (0 = not repeated on that
    /// axis), forever or `count` copies per axis.
    Repeat {
        /// Cell size per axis; 0 leaves the axis alone.
        spacing: Vec3,
        /// Copies per axis for limited repetition, centred on the origin.
        count: Option<[u32; 3]>,
        /// The repeated child.
        child: Box<Sdf>,
    },
    /// Twist around Y by `rate` radians per unit of height.
    Twist(f32, Box<Sdf>),
    /// Bend in the XY plane by `rate` radians per unit along X.
    Bend(f32, Box<Sdf>),
    /// Sets the material of the subtree (children with their own keep theirs).
    Material(MaterialId, Box<Sdf>),
    /// A triangle mesh: exact signed distance when closed, unsigned
    /// otherwise; shaded smooth (its corner normals interpolated) or flat.
    Mesh(std::sync::Arc<crate::mesh::TriMesh>, crate::mesh::Shading),
}

impl Sdf {
    /// A sphere of radius `r`.
    pub fn sphere(r: f32) -> Sdf {
        Sdf::Shape(Shape::Sphere(shape::Sphere { radius: r }))
    }

    /// An axis-aligned box with half extents `h`.
    pub fn cuboid(h: Vec3) -> Sdf {
        Sdf::Shape(Shape::Box(shape::Cuboid { half_size: h }))
    }

    /// A torus in the XZ plane.
    pub fn torus(major: f32, minor: f32) -> Sdf {
        Sdf::Shape(Shape::Torus(shape::Torus { major, minor }))
    }

    /// A capped cylinder around Y.
    pub fn cylinder(radius: f32, half_height: f32) -> Sdf {
        Sdf::Shape(Shape::Cylinder(shape::Cylinder { radius, half_height }))
    }

    /// The half-space `dot(p, normal) <= offset`.
    pub fn plane(normal: Vec3, offset: f32) -> Sdf {
        Sdf::Shape(Shape::Plane(shape::Plane { normal, offset }))
    }

    /// Union of the children.
    pub fn union(children: Vec<Sdf>) -> Sdf {
        Sdf::Union(children)
    }

    /// Smooth (quadratic) union of the children with blend radius `k`.
    pub fn smooth_union(k: f32, children: Vec<Sdf>) -> Sdf {
        Sdf::SmoothUnion {
            k,
            blend: Blend::Quadratic,
            children,
        }
    }

    /// `self` minus `cutter`.
    pub fn subtract(self, cutter: Sdf) -> Sdf {
        Sdf::Subtract(vec![self, cutter])
    }

    /// Moved by `t`.
    pub fn translate(self, t: Vec3) -> Sdf {
        Sdf::Transform(Transform::translate(t), Box::new(self))
    }

    /// Rotated by `q`.
    pub fn rotate(self, q: Quat) -> Sdf {
        Sdf::Transform(Transform::rotate(q), Box::new(self))
    }

    /// Scaled by `s` (uniform when all components are equal).
    pub fn scale(self, s: Vec3) -> Sdf {
        Sdf::Transform(Transform::scale(s), Box::new(self))
    }

    /// Moved over time by `a`.
    pub fn animate(self, a: Animation) -> Sdf {
        Sdf::Animate(std::sync::Arc::new(a), Box::new(self))
    }

    /// Inflated by `r`.
    pub fn round(self, r: f32) -> Sdf {
        Sdf::Round(r, Box::new(self))
    }

    /// A shell of half thickness `t`.
    pub fn onion(self, t: f32) -> Sdf {
        Sdf::Onion(t, Box::new(self))
    }

    /// A triangle mesh, with its default shading
    /// ([`crate::mesh::TriMesh::default_shading`]).
    pub fn mesh(m: std::sync::Arc<crate::mesh::TriMesh>) -> Sdf {
        let shading = m.default_shading();
        Sdf::Mesh(m, shading)
    }

    /// With material `m`.
    pub fn material(self, m: MaterialId) -> Sdf {
        Sdf::Material(m, Box::new(self))
    }

    /// The key naming this node in a scene file (wrappers have none).
    pub fn key(&self) -> &'static str {
        match self {
            Sdf::Shape(s) => s.key(),
            Sdf::Union(_) => "union",
            Sdf::Intersect(_) => "intersect",
            Sdf::Subtract(_) => "subtract",
            Sdf::Xor(_) => "xor",
            Sdf::SmoothUnion { .. } => "smooth_union",
            Sdf::SmoothIntersect { .. } => "smooth_intersect",
            Sdf::SmoothSubtract { .. } => "smooth_subtract",
            Sdf::Transform(..) => "transform",
            Sdf::Animate(..) => "animate",
            Sdf::Round(..) => "round",
            Sdf::Onion(..) => "onion",
            Sdf::Elongate(..) => "elongate",
            Sdf::Mirror(..) => "mirror",
            Sdf::Repeat { .. } => "repeat",
            Sdf::Twist(..) => "twist",
            Sdf::Bend(..) => "bend",
            Sdf::Material(..) => "material",
            Sdf::Mesh(..) => "mesh",
        }
    }

    /// The node's children, in order: a boolean's or blend's list, a
    /// wrapper's or domain operator's one child, none for a leaf.
    pub fn children(&self) -> &[Sdf] {
        match self {
            Sdf::Union(cs) | Sdf::Intersect(cs) | Sdf::Subtract(cs) | Sdf::Xor(cs) => cs,
            Sdf::SmoothUnion { children, .. }
            | Sdf::SmoothIntersect { children, .. }
            | Sdf::SmoothSubtract { children, .. } => children,
            Sdf::Transform(_, c)
            | Sdf::Animate(_, c)
            | Sdf::Round(_, c)
            | Sdf::Onion(_, c)
            | Sdf::Elongate(_, c)
            | Sdf::Mirror(_, c)
            | Sdf::Repeat { child: c, .. }
            | Sdf::Twist(_, c)
            | Sdf::Bend(_, c)
            | Sdf::Material(_, c) => std::slice::from_ref(&**c),
            Sdf::Shape(_) | Sdf::Mesh(..) => &[],
        }
    }

    /// The node's children, moved out of it (a pattern cannot move them:
    /// `Sdf` implements `Drop`). A leaf has none.
    pub fn into_children(mut self) -> Vec<Sdf> {
        let mut out = Vec::new();
        self.take_children(&mut out);
        out
    }

    /// Moves the node's children into `out`, leaving it childless (a
    /// one-child node keeps an empty union in its box).
    fn take_children(&mut self, out: &mut Vec<Sdf>) {
        match self {
            Sdf::Union(cs) | Sdf::Intersect(cs) | Sdf::Subtract(cs) | Sdf::Xor(cs) => out.append(cs),
            Sdf::SmoothUnion { children, .. }
            | Sdf::SmoothIntersect { children, .. }
            | Sdf::SmoothSubtract { children, .. } => out.append(children),
            Sdf::Transform(_, c)
            | Sdf::Animate(_, c)
            | Sdf::Round(_, c)
            | Sdf::Onion(_, c)
            | Sdf::Elongate(_, c)
            | Sdf::Mirror(_, c)
            | Sdf::Repeat { child: c, .. }
            | Sdf::Twist(_, c)
            | Sdf::Bend(_, c)
            | Sdf::Material(_, c) => out.push(std::mem::replace(&mut **c, Sdf::Union(Vec::new()))),
            Sdf::Shape(_) | Sdf::Mesh(..) => {}
        }
    }

    /// A node whose drop cannot recurse: a leaf, or an empty list.
    fn is_leaf_shell(&self) -> bool {
        match self {
            Sdf::Shape(_) | Sdf::Mesh(..) => true,
            _ => self.children().is_empty(),
        }
    }
}

/// Dropping a tree takes it apart with a work list instead of recursing
/// once per level (the derived drop would overflow the stack on a tree
/// thousands of levels deep): each node's children are moved to the list
/// before the node itself is dropped, childless.
impl Drop for Sdf {
    fn drop(&mut self) {
        if self.is_leaf_shell() {
            return;
        }
        let mut work = Vec::new();
        self.take_children(&mut work);
        while let Some(mut n) = work.pop() {
            n.take_children(&mut work);
        }
    }
}

#[cfg(test)]
pub(crate) mod tests;
