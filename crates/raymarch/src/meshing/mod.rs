//! Meshes out: a watertight, manifold triangle mesh of any compiled scene, by
//! dual contouring on an adaptive octree.
//!
//! ```
//! use raymarch::field::CompiledSdf;
//! use raymarch::meshing::{self, MeshOptions, Resolution};
//! use raymarch::sdf::Sdf;
//!
//! let sphere = CompiledSdf::new(&Sdf::sphere(1.0)).unwrap();
//! let options = MeshOptions { resolution: Resolution::Cells(32), bounds: None };
//! let out = meshing::mesh(&sphere, &options, &()).unwrap();
//! assert!(meshing::check(&out.mesh).is_watertight_manifold());
//! let volume = 4.0 / 3.0 * std::f64::consts::PI;
//! assert!((out.mesh.volume() - volume).abs() < 0.01 * volume);
//! ```
//!
//! The method (`docs/meshing.md` has it in full, with its limits and figures):
//! 1. [`grid`]: a uniform lattice of cubic cells over the bounds, the finest
//!    level, with the field clipped to it so that every mesh closes;
//! 2. [`octree`]: boxes of cells split while the Lipschitz bound says they
//!    may hold surface, down to bricks of 8³ cells;
//! 3. [`cells`]: in each brick (in parallel) the signs at the lattice points,
//!    the crossings on the edges, and one vertex per surface piece of a cell
//!    ([`topology`]: the pieces that keep the mesh a manifold), placed by the
//!    QEF ([`qef`]) so that edges and corners stay sharp;
//! 4. [`faces`]: a quad for every sign-changing edge, split in two triangles;
//! 5. vertex normals from the field's gradient and colours from the materials;
//!    [`write`] saves the mesh as glTF, GLB, OBJ, STL or PLY, atomically.

pub mod cells;
mod check;
pub mod faces;
pub mod grid;
pub mod octree;
pub mod qef;
pub mod topology;
pub mod write;

#[cfg(test)]
mod tests;

pub use check::{check, MeshCheck};
pub use grid::{Field, Grid};

use crate::accel::Counters;
use crate::compile::CompiledTree;
use crate::field::CompiledSdf;
use crate::geom::Aabb;
use crate::op;
use glam::Vec3;
use rayon::prelude::*;
use std::collections::HashMap;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// An indexed triangle mesh with per-vertex normals and colours; triangles
/// counter-clockwise seen from outside.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct IndexedMesh {
    /// Vertex positions.
    pub positions: Vec<Vec3>,
    /// Unit outward normals (the field's gradient), one per vertex.
    pub normals: Vec<Vec3>,
    /// Linear RGB colours (the material's base colour), one per vertex.
    pub colors: Vec<Vec3>,
    /// Vertex indices, three per triangle.
    pub triangles: Vec<[u32; 3]>,
}

/// How fine the grid is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Resolution {
    /// Cells along the longest side of the bounds (at least [`MIN_CELLS`]).
    Cells(u32),
    /// The side of a cell, in scene units.
    CellSize(f32),
}

/// Fewest cells along the longest side.
pub const MIN_CELLS: u32 = 8;
/// Most cells along any side.
pub const MAX_CELLS: u32 = 16384;
/// Cells the default bounds add around the scene's box, on every side.
pub const MARGIN_CELLS: f32 = 2.0;

/// What to mesh, and how finely.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MeshOptions {
    /// The grid's resolution.
    pub resolution: Resolution,
    /// The box to mesh; the scene's finite box grown by [`MARGIN_CELLS`] cells when `None`.
    /// The mesh is clipped to it (and closed where it cuts the scene).
    pub bounds: Option<Aabb>,
}

impl Default for MeshOptions {
    fn default() -> Self {
        MeshOptions {
            resolution: Resolution::Cells(256),
            bounds: None,
        }
    }
}

/// Why a scene cannot be meshed.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum MeshError {
    /// The resolution is out of range.
    #[error("resolution must be {MIN_CELLS} to {MAX_CELLS} cells along the longest side, got {0}")]
    Resolution(String),
    /// No box to mesh.
    #[error("the scene has no finite part to mesh; give bounds")]
    Unbounded,
    /// The bounds are not a box.
    #[error("bounds must be finite with min < max on every axis, got {0:?} to {1:?}")]
    Bounds(Vec3, Vec3),
}

/// Told about progress: phases, and units of work done in each.
pub trait Progress: Sync {
    /// A phase starts with `total` units of work.
    fn phase(&self, _name: &str, _total: u64) {}
    /// `n` more units of the current phase are done.
    fn advance(&self, _n: u64) {}
}

/// No progress reports.
impl Progress for () {}

/// Figures of one meshing run.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct MeshStats {
    /// The grid.
    pub dims: [i32; 3],
    /// Cell size.
    pub cell: f32,
    /// Octree boxes tested.
    pub boxes_tested: u64,
    /// Bricks kept (8³ cells each).
    pub bricks: u64,
    /// Cells with surface.
    pub surface_cells: u64,
    /// Free vertices moved back to their fallback because a quad folded.
    pub settled: u64,
    /// Field evaluations.
    pub evaluations: u64,
    /// Seconds: octree, cells, faces, normals and colours.
    pub seconds: [f64; 4],
    /// Bytes of the largest working set the mesher held (bricks, vertices,
    /// triangles and the brick index; not counting the scene).
    pub working_bytes: u64,
}

/// A mesh, its figures and what the caller should hear.
#[derive(Clone, Debug)]
pub struct Meshed {
    /// The mesh.
    pub mesh: IndexedMesh,
    /// Figures.
    pub stats: MeshStats,
    /// The grid used.
    pub grid: Grid,
    /// Warnings (an unbounded scene clipped to its finite box).
    pub warnings: Vec<String>,
}

/// The box of the finite parts of the tree: a node's own box when finite,
/// else the union of its finite children's boxes through unions (a ground
/// plane beside objects contributes nothing). Empty when nothing is finite.
pub fn finite_bounds(tree: &CompiledTree) -> Aabb {
    /// A node's answer when it does not depend on its children's.
    fn own(n: &crate::compile::Node) -> Option<Aabb> {
        let b = n.bounds();
        if b.is_finite() {
            Some(b)
        } else if n.op == op::UNION || n.op == op::SMOOTH_UNION {
            None
        } else {
            Some(Aabb::EMPTY)
        }
    }
    let root = &tree.nodes[tree.root as usize];
    if let Some(b) = own(root) {
        return b;
    }
    // An explicit stack of (union, its finite children's box so far, next
    // child), not recursion: the tree may be millions of levels deep.
    let mut stack = vec![(tree.root, Aabb::EMPTY, 0usize)];
    while let Some((i, inner, next)) = stack.last_mut() {
        let n = &tree.nodes[*i as usize];
        if let Some(&c) = tree.children(n).get(*next) {
            *next += 1;
            match own(&tree.nodes[c as usize]) {
                Some(b) => *inner = inner.union(b),
                None => stack.push((c, Aabb::EMPTY, 0)),
            }
            continue;
        }
        let reach = if n.op == op::SMOOTH_UNION { n.params[0] } else { 0.0 };
        let b = if inner.is_empty() { *inner } else { inner.inflate(reach) };
        stack.pop();
        match stack.last_mut() {
            Some((_, inner, _)) => *inner = inner.union(b),
            None => return b,
        }
    }
    Aabb::EMPTY
}

/// The grid `options` ask for over `sdf`, with any warning.
pub fn plan(sdf: &CompiledSdf, options: &MeshOptions) -> Result<(Grid, Vec<String>), MeshError> {
    let mut warnings = Vec::new();
    let (inner, margin) = match options.bounds {
        Some(b) => {
            if !(b.is_finite() && b.min.cmplt(b.max).all()) {
                return Err(MeshError::Bounds(b.min, b.max));
            }
            (b, 0.0)
        }
        None => {
            let b = sdf.bounds();
            if b.is_finite() && !b.is_empty() {
                (b, MARGIN_CELLS)
            } else {
                let f = finite_bounds(sdf);
                if f.is_empty() || !f.is_finite() {
                    return Err(MeshError::Unbounded);
                }
                warnings.push(format!(
                    "the scene is unbounded: meshed within the box of its finite parts, {:?} to {:?}, grown by {MARGIN_CELLS} cells and closed there (give --bounds to choose)",
                    f.min.to_array(),
                    f.max.to_array()
                ));
                (f, MARGIN_CELLS)
            }
        }
    };
    let longest = inner.extent().max_element().max(1e-6);
    let h = match options.resolution {
        Resolution::Cells(n) => {
            if !(MIN_CELLS..=MAX_CELLS).contains(&n) || (margin > 0.0 && n as f32 <= 2.0 * margin) {
                return Err(MeshError::Resolution(n.to_string()));
            }
            longest / (n as f32 - 2.0 * margin)
        }
        Resolution::CellSize(h) => {
            let n = longest / h + 2.0 * margin;
            if !(h > 0.0 && h.is_finite() && n <= MAX_CELLS as f32) {
                return Err(MeshError::Resolution(format!("cell size {h} ({n} cells)")));
            }
            h
        }
    };
    Ok((Grid::over(inner.inflate(margin * h), h), warnings))
}

/// Meshes `sdf` as `options` say, telling `progress`.
pub fn mesh(sdf: &CompiledSdf, options: &MeshOptions, progress: &dyn Progress) -> Result<Meshed, MeshError> {
    mesh_placed(sdf, options, progress, true)
}

/// [`mesh`], with free vertices or (`free` false, the tests' reference) every
/// vertex at its fallback inside its cell (`cells`). Both give the same quads
/// in the same order, two triangles each.
pub(crate) fn mesh_placed(
    sdf: &CompiledSdf,
    options: &MeshOptions,
    progress: &dyn Progress,
    free: bool,
) -> Result<Meshed, MeshError> {
    let (grid, warnings) = plan(sdf, options)?;
    let field = Field::new(sdf, &grid);
    let mut stats = MeshStats {
        dims: grid.dims.to_array(),
        cell: grid.h,
        ..MeshStats::default()
    };

    let clock = Instant::now();
    progress.phase("octree", 0);
    let leaves = octree::surface_bricks(&field, &grid);
    stats.boxes_tested = leaves.tested;
    stats.bricks = leaves.bricks.len() as u64;
    stats.seconds[0] = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    progress.phase("cells", leaves.bricks.len() as u64);
    let mut list: Vec<cells::Brick> = leaves
        .bricks
        .par_iter()
        .map(|&b| {
            let brick = cells::build(&field, &grid, b, free);
            progress.advance(1);
            brick
        })
        .collect();
    // Bricks without surface cost nothing more.
    list.retain(|b| !b.positions.is_empty());
    stats.evaluations = leaves.tested + list.iter().map(|b| b.evaluations).sum::<u64>();
    stats.surface_cells = list
        .iter()
        .map(|b| b.cells.iter().filter(|&&c| c != 0).count() as u64)
        .sum();
    let mut base = Vec::with_capacity(list.len());
    let mut positions = Vec::new();
    let mut fallback = Vec::new();
    for b in &mut list {
        base.push(positions.len() as u32);
        positions.append(&mut b.positions);
        fallback.append(&mut b.fallback);
        b.positions = Vec::new();
        b.fallback = Vec::new();
    }
    let index: HashMap<_, _> = list.iter().enumerate().map(|(i, b)| (b.at, i as u32)).collect();
    let brick_bytes = list.len() as u64 * (2 * 4 * (octree::BRICK as u64).pow(3) + 64);
    stats.seconds[1] = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    progress.phase("faces", list.len() as u64);
    let bricks = faces::Bricks {
        list: &list,
        index,
        base,
        cell: grid.h,
    };
    stats.settled = faces::settle(&bricks, &mut positions, &fallback) as u64;
    let parts: Vec<Vec<[u32; 3]>> = (0..list.len())
        .into_par_iter()
        .map(|b| {
            let t = faces::triangles(&bricks, &positions, &fallback, b);
            progress.advance(1);
            t
        })
        .collect();
    let triangles: Vec<[u32; 3]> = parts.concat();
    stats.working_bytes = brick_bytes + positions.len() as u64 * 12 + triangles.len() as u64 * 12 * 2;
    drop(bricks);
    drop(list);
    drop(fallback);
    stats.seconds[2] = clock.elapsed().as_secs_f64();

    let clock = Instant::now();
    progress.phase("normals and colours", positions.len() as u64);
    let done = AtomicU64::new(0);
    let (normals, colors): (Vec<Vec3>, Vec<Vec3>) = positions
        .par_chunks(4096)
        .flat_map_iter(|chunk| {
            let mut c = Counters::default();
            let out: Vec<(Vec3, Vec3)> = chunk
                .iter()
                .map(|&p| (field.normal(p, &mut c), field.color(p, &mut c)))
                .collect();
            progress.advance(chunk.len() as u64);
            done.fetch_add(chunk.len() as u64, Ordering::Relaxed);
            out
        })
        .unzip();
    stats.evaluations += done.load(Ordering::Relaxed) * 6;
    stats.working_bytes = stats
        .working_bytes
        .max(positions.len() as u64 * 36 + triangles.len() as u64 * 12);
    stats.seconds[3] = clock.elapsed().as_secs_f64();
    Ok(Meshed {
        mesh: IndexedMesh {
            positions,
            normals,
            colors,
            triangles,
        },
        stats,
        grid,
        warnings,
    })
}
