//! # raymarch
//!
//! Sphere tracing of signed distance fields. Build an SDF tree (by hand or
//! from a JSON scene file), compile it once into a flat node array, and
//! evaluate it: the distance, and the material, at any point.
//!
//! ```
//! use raymarch::accel::Counters;
//! use raymarch::field::CompiledSdf;
//! use raymarch::sdf::Sdf;
//! use glam::Vec3;
//!
//! // A unit sphere resting on the ground, smoothly blended with a box.
//! let scene = Sdf::union(vec![
//!     Sdf::smooth_union(0.2, vec![
//!         Sdf::sphere(1.0).translate(Vec3::Y),
//!         Sdf::cuboid(Vec3::splat(0.5)).translate(Vec3::new(1.2, 0.5, 0.0)),
//!     ]),
//!     Sdf::plane(Vec3::Y, 0.0),
//! ]);
//! let compiled = CompiledSdf::new(&scene).unwrap();
//! let mut counters = Counters::default();
//!
//! // Two units above the sphere's top, the distance is exactly 2.
//! let d = compiled.distance(Vec3::new(0.0, 4.0, 0.0), &mut counters);
//! assert!((d - 2.0).abs() < 1e-5);
//! // The centre of the sphere is inside.
//! assert!(compiled.distance(Vec3::Y, &mut counters) < 0.0);
//! assert!(compiled.bounds().max.y.is_finite());
//! ```
#![warn(missing_docs)]
// Range checks are written `!(x > 0.0)` on purpose: they also reject NaN.
#![allow(clippy::neg_cmp_op_on_partial_ord)]

pub mod accel;
pub mod compile;
pub mod field;
pub mod generate;
pub mod geom;
pub mod info;
pub mod material;
pub mod mesh;
pub mod meshing;
pub mod node_path;
pub mod op;
pub mod render;
pub mod scene;
pub mod sdf;

pub use glam;

/// Scenes built into the library.
pub mod scenes {
    /// The showcase: every primitive and operator on a ground plane (also `scenes/showcase.json`).
    pub const SHOWCASE: &str = include_str!("../../../scenes/showcase.json");
}
