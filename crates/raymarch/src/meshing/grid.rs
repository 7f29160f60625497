//! The sampling grid: a uniform lattice of cubic cells over the bounds, and
//! the field it samples, the scene clipped to the grid's box so that every
//! mesh closes, even a ground plane's.

use crate::accel::Counters;
use crate::field::CompiledSdf;
use crate::geom::Aabb;
use crate::render::shade;
use crate::sdf::primitives;
use glam::{IVec3, Vec3};

/// Cells of the finest level: `dims` cubes of side `h` from `origin`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    /// The corner of cell (0, 0, 0).
    pub origin: Vec3,
    /// The side of a cell.
    pub h: f32,
    /// Cells along x, y and z.
    pub dims: IVec3,
}

impl Grid {
    /// `n` cells of side `h` along the longest side of `bounds`, as many as it
    /// takes along the others, centred on `bounds`.
    pub fn over(bounds: Aabb, h: f32) -> Grid {
        let ext = bounds.extent();
        let dims = (ext / h - 1e-3).ceil().max(Vec3::ONE).as_ivec3();
        let origin = bounds.center() - dims.as_vec3() * h * 0.5;
        Grid { origin, h, dims }
    }

    /// The lattice point with integer coordinates `i` (a cell's lowest corner).
    #[inline]
    pub fn point(&self, i: IVec3) -> Vec3 {
        self.origin + i.as_vec3() * self.h
    }

    /// The box the cells cover.
    pub fn bounds(&self) -> Aabb {
        Aabb::new(self.origin, self.point(self.dims))
    }

    /// Number of cells.
    pub fn cells(&self) -> u64 {
        self.dims.as_i64vec3().element_product() as u64
    }
}

/// What the mesher samples: the scene's distance, intersected with a clip
/// box (the grid's box shrunk by half a cell, so that no lattice point lies
/// on its faces and the outermost layer of points is outside).
pub struct Field<'a> {
    sdf: &'a CompiledSdf,
    clip_center: Vec3,
    clip_half: Vec3,
    /// Lipschitz bound of the clipped field.
    pub lipschitz: f32,
    /// Step of the gradient's finite differences.
    step: f32,
}

impl<'a> Field<'a> {
    /// The scene clipped to `grid`.
    pub fn new(sdf: &'a CompiledSdf, grid: &Grid) -> Field<'a> {
        let clip = grid.bounds().inflate(-0.5 * grid.h);
        Field {
            sdf,
            clip_center: clip.center(),
            clip_half: clip.extent() * 0.5,
            lipschitz: sdf.lipschitz().max(1.0),
            step: grid.h * 1e-3,
        }
    }

    fn clip(&self, p: Vec3) -> f32 {
        primitives::cuboid(p - self.clip_center, self.clip_half)
    }

    /// The clipped distance at `p`: negative inside.
    #[inline]
    pub fn value(&self, p: Vec3, c: &mut Counters) -> f32 {
        self.sdf.distance(p, c).max(self.clip(p))
    }

    /// The outward unit normal at `p`: the scene's gradient (the renderer's
    /// tetrahedron normal), or the clip box's where the clip is the nearer surface.
    pub fn normal(&self, p: Vec3, c: &mut Counters) -> Vec3 {
        let d = self.sdf.distance(p, c);
        if self.clip(p) > d {
            let q = (p - self.clip_center) / self.clip_half;
            let a = q.abs();
            let axis = if a.x >= a.y && a.x >= a.z {
                Vec3::X
            } else if a.y >= a.z {
                Vec3::Y
            } else {
                Vec3::Z
            };
            axis * q.signum()
        } else {
            shade::normal(self.sdf, p, self.step, c)
        }
    }

    /// The colour of the material at `p`.
    pub fn color(&self, p: Vec3, c: &mut Counters) -> Vec3 {
        self.sdf.surface(p, c).1.material.color
    }
}
