//! The node record of the compiled tree: `#[repr(C)]` and `Pod`, so the
//! array uploads to a GPU byte for byte.

use crate::geom::Aabb;
use crate::op::Exactness;
use bytemuck::{Pod, Zeroable};
use glam::Vec3;

/// Material index meaning "inherit from the parent".
pub const INHERIT: u32 = u32::MAX;
/// Accelerator index meaning "none".
pub const NO_ACCEL: u32 = u32::MAX;

/// Node flags.
pub mod flag {
    /// The node's value is the exact distance.
    pub const EXACT: u32 = 1;
    /// The node's distance is unsigned (no inside).
    pub const UNSIGNED: u32 = 2;
    /// A transform that only translates: the evaluator subtracts the
    /// translation and skips the rotation and scale (same value).
    pub const TRANSLATE: u32 = 4;
}

/// One node of the compiled tree: 112 bytes, GPU-uploadable.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Pod, Zeroable)]
pub struct Node {
    /// Operation code: a primitive ([`crate::sdf::shape::code`]) or an operator ([`op`]).
    pub op: u32,
    /// Material set here, or [`INHERIT`].
    pub material: u32,
    /// First child in [`CompiledTree::links`].
    pub first: u32,
    /// Number of children.
    pub count: u32,
    /// Accelerator over the children (unions), or [`NO_ACCEL`].
    pub accel: u32,
    /// [`flag`] bits.
    pub flags: u32,
    /// Lipschitz bound of the node's value.
    pub lipschitz: f32,
    /// Padding to 16 bytes.
    pub _pad: u32,
    /// Packed parameters (layout per op).
    pub params: [f32; 12],
    /// Bounding box minimum (w unused).
    pub bounds_min: [f32; 4],
    /// Bounding box maximum (w unused).
    pub bounds_max: [f32; 4],
}

impl Node {
    /// The node's bounding box.
    #[inline]
    pub fn bounds(&self) -> Aabb {
        Aabb::new(
            Vec3::new(self.bounds_min[0], self.bounds_min[1], self.bounds_min[2]),
            Vec3::new(self.bounds_max[0], self.bounds_max[1], self.bounds_max[2]),
        )
    }

    /// Whether the node's value is exact or a bound.
    pub fn exactness(&self) -> Exactness {
        if self.flags & flag::EXACT != 0 {
            Exactness::Exact
        } else {
            Exactness::Bound
        }
    }
}
