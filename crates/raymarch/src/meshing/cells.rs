//! One brick of cells: the signs at its lattice points, the crossings on its
//! edges (Hermite data: point and normal), and a vertex for every surface
//! piece of every cell, placed by the QEF.
//!
//! Each vertex has two places: the **fallback**, the QEF's minimiser at
//! truncation [`qef::TRUNCATE`] clamped into its cell (what keeps every quad
//! unfolded, `faces`), and the **free** place, the minimiser at the lower
//! truncation [`qef::TRUNCATE_FREE`], unclamped, taken when it lies within
//! [`REACH`] of the cell. `faces::settle` then moves back to its fallback
//! every free vertex of a quad that folds.

use super::grid::{Field, Grid};
use super::octree::BRICK;
use super::qef;
use super::topology::{self, corner, edge_corners, face_rule, Rule, NONE};
use crate::accel::Counters;
use glam::{IVec3, Vec3};

/// Lattice points along a brick's side.
const SIDE: i32 = BRICK + 1;

/// How far, in cells, a free vertex may lie outside its cell. Where three
/// surfaces meet (a box edge entering a sphere) the planes of the cells
/// beside the junction meet at the junction, up to about one and a half
/// cells away: on the common scene the junction error at 98 cells is 0.54
/// cells with a reach of 0.5 or 1, 0.16 with 1.5 or more; at 256 cells 0.46
/// with 1, 0.025 with 1.5 (`tests/folds.rs`).
pub const REACH: f32 = 1.5;

/// A free vertex outside its cell is taken only where the field there is
/// within this many cells of zero: the planes of a junction meet on the
/// surface, where three planes that meet far off it (nearly parallel
/// normals of one curved surface, kept by the low truncation) do not.
pub const OFF_SURFACE: f32 = 0.05;

/// A brick's cells and vertices.
pub struct Brick {
    /// The brick, in brick coordinates.
    pub at: IVec3,
    /// Per cell (x fastest): the inside-corner mask in bits 0..8 and each
    /// edge's piece in two bits from bit 8 (meaningful on sign-changing edges).
    pub cells: Vec<u32>,
    /// Per cell: the index of its first vertex among the brick's.
    pub first: Vec<u32>,
    /// The vertices' positions: free where a free place was found, else the fallback.
    pub positions: Vec<Vec3>,
    /// The vertices' fallback positions, inside their cells.
    pub fallback: Vec<Vec3>,
    /// Field evaluations spent.
    pub evaluations: u64,
}

impl Brick {
    /// The local index of cell `l` (0..BRICK per axis).
    #[inline]
    pub fn index(l: IVec3) -> usize {
        (l.x + BRICK * (l.y + BRICK * l.z)) as usize
    }

    /// The piece of edge `e` in cell record `rec`.
    #[inline]
    pub fn piece(rec: u32, e: usize) -> u32 {
        (rec >> (8 + 2 * e)) & 3
    }
}

/// Samples brick `at` and places its vertices; with `free` false every
/// vertex is at its fallback (the tests' reference).
pub fn build(field: &Field, grid: &Grid, at: IVec3, free: bool) -> Brick {
    let place_free = free;
    let mut c = Counters::default();
    let base = at * BRICK;
    let mut evaluations = 0u64;
    // Signed values at the brick's (BRICK+1)³ lattice points.
    let mut values = Vec::with_capacity((SIDE * SIDE * SIDE) as usize);
    for z in 0..SIDE {
        for y in 0..SIDE {
            for x in 0..SIDE {
                values.push(field.value(grid.point(base + IVec3::new(x, y, z)), &mut c));
            }
        }
    }
    evaluations += values.len() as u64;
    let local = |l: IVec3| (l.x + SIDE * (l.y + SIDE * l.z)) as usize;
    let inside_local = |l: IVec3| values[local(l)] < 0.0;
    // Points beyond the brick are needed only around ambiguous faces on its border.
    let extra = std::cell::Cell::new(0u64);
    let inside = |g: IVec3| {
        let l = g - base;
        if l.cmpge(IVec3::ZERO).all() && l.cmplt(IVec3::splat(SIDE)).all() {
            inside_local(l)
        } else {
            extra.set(extra.get() + 1);
            field.value(grid.point(g), &mut Counters::default()) < 0.0
        }
    };

    let n = (BRICK * BRICK * BRICK) as usize;
    let mut cells = vec![0u32; n];
    let mut first = vec![0u32; n];
    let mut positions = Vec::new();
    let mut fallback = Vec::new();
    // Crossing point and normal of each sign-changing edge, computed once.
    let mut hermite: Vec<Option<(Vec3, Vec3)>> = vec![None; (SIDE * SIDE * SIDE * 3) as usize];
    let mut points = Vec::with_capacity(12);
    let mut normals = Vec::with_capacity(12);
    for z in 0..BRICK {
        for y in 0..BRICK {
            for x in 0..BRICK {
                let l = IVec3::new(x, y, z);
                let mask = (0..8).fold(0u8, |m, k| m | ((inside_local(l + corner(k)) as u8) << k));
                if mask == 0 || mask == 255 {
                    continue;
                }
                let cell = base + l;
                let rules: [Rule; 6] = std::array::from_fn(|f| face_rule(inside, cell, mask, f));
                let (piece, count) = topology::pieces(mask, rules);
                let mut rec = mask as u32;
                for (e, &p) in piece.iter().enumerate() {
                    if p != NONE {
                        rec |= (p as u32) << (8 + 2 * e);
                    }
                }
                let i = Brick::index(l);
                cells[i] = rec;
                first[i] = positions.len() as u32;
                for k in 0..count {
                    points.clear();
                    normals.clear();
                    for e in (0..12).filter(|&e| piece[e] as usize == k) {
                        let (a, b) = edge_corners(e);
                        let la = l + corner(a);
                        let slot = local(la) * 3 + e / 4;
                        let h = *hermite[slot].get_or_insert_with(|| {
                            let (p, used) = crossing(
                                field,
                                grid,
                                base + la,
                                e / 4,
                                values[local(la)],
                                values[local(l + corner(b))],
                            );
                            evaluations += used;
                            evaluations += 5;
                            (p, field.normal(p, &mut c))
                        });
                        points.push(h.0);
                        normals.push(h.1);
                    }
                    if count == 1 {
                        let q = qef::Qef::new(&points, &normals);
                        let safe = clamp_to_cell(grid, cell, q.minimiser(qef::TRUNCATE));
                        let free = q.minimiser(qef::TRUNCATE_FREE);
                        let lo = grid.point(cell) - grid.h * REACH;
                        let hi = lo + grid.h * (1.0 + 2.0 * REACH);
                        let inside = free.cmpge(grid.point(cell)).all() && free.cmple(grid.point(cell) + grid.h).all();
                        let near = place_free
                            && free.cmpgt(lo).all()
                            && free.cmplt(hi).all()
                            && (inside || {
                                evaluations += 1;
                                field.value(free, &mut c).abs() <= OFF_SURFACE * grid.h
                            });
                        positions.push(if near { free } else { safe });
                        fallback.push(safe);
                    } else {
                        let mass = points.iter().sum::<Vec3>() / points.len() as f32;
                        positions.push(clamp_to_cell(grid, cell, mass));
                        fallback.push(clamp_to_cell(grid, cell, mass));
                    }
                }
            }
        }
    }
    Brick {
        at,
        cells,
        first,
        positions,
        fallback,
        evaluations: evaluations + extra.get(),
    }
}

/// Where the field crosses zero on the edge from lattice point `g` along
/// `axis`, given its values `fa` and `fb` at the ends: regula falsi with the
/// Illinois modification, a few steps. Returns the point and the evaluations spent.
fn crossing(field: &Field, grid: &Grid, g: IVec3, axis: usize, fa: f32, fb: f32) -> (Vec3, u64) {
    let p0 = grid.point(g);
    let mut dir = Vec3::ZERO;
    dir[axis] = grid.h;
    let (mut t0, mut t1, mut f0, mut f1) = (0.0f32, 1.0f32, fa, fb);
    let mut side = 0;
    let mut used = 0;
    let tol = grid.h * 1e-5;
    for _ in 0..6 {
        let t = (t0 * f1 - t1 * f0) / (f1 - f0);
        let f = field.value(p0 + dir * t, &mut Counters::default());
        used += 1;
        if f.abs() < tol {
            return (p0 + dir * t, used);
        }
        if (f < 0.0) == (f0 < 0.0) {
            t0 = t;
            f0 = f;
            if side == -1 {
                f1 *= 0.5;
            }
            side = -1;
        } else {
            t1 = t;
            f1 = f;
            if side == 1 {
                f0 *= 0.5;
            }
            side = 1;
        }
    }
    let t = (t0 * f1 - t1 * f0) / (f1 - f0);
    (p0 + dir * t, used)
}

/// `v` moved into the cell at `cell`, kept off its faces by a thousandth of a
/// cell so that vertices of different cells never coincide.
fn clamp_to_cell(grid: &Grid, cell: IVec3, v: Vec3) -> Vec3 {
    let lo = grid.point(cell);
    let margin = grid.h * 1e-3;
    v.clamp(lo + margin, lo + grid.h - margin)
}
