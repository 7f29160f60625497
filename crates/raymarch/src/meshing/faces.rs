//! The faces of dual contouring: one quad for every sign-changing lattice
//! edge, joining the vertices of the four cells around it that own the edge,
//! wound counter-clockwise seen from outside, and split in two triangles
//! along the better diagonal; and the settling of free vertices (`cells`)
//! back to their fallbacks where a quad would fold.

use super::cells::Brick;
use super::octree::BRICK;
use super::topology::edge_at;
use glam::{IVec3, Vec3};
use rayon::prelude::*;
use std::collections::HashMap;

/// Where the bricks are: brick coordinates to their index, and the index of
/// each brick's first vertex in the mesh.
pub struct Bricks<'a> {
    /// The bricks.
    pub list: &'a [Brick],
    /// Brick coordinates to index in `list`.
    pub index: HashMap<IVec3, u32>,
    /// The mesh index of each brick's first vertex.
    pub base: Vec<u32>,
    /// The cell size.
    pub cell: f32,
}

impl Bricks<'_> {
    /// The mesh index of the vertex that owns edge `e` of the cell at `cell`.
    fn vertex(&self, cell: IVec3, e: usize) -> Option<u32> {
        let b = *self.index.get(&cell.div_euclid(IVec3::splat(BRICK)))? as usize;
        let i = Brick::index(cell.rem_euclid(IVec3::splat(BRICK)));
        let brick = &self.list[b];
        let rec = brick.cells[i];
        (rec != 0).then(|| self.base[b] + brick.first[i] + Brick::piece(rec, e))
    }
}

/// The smallest projected area, in square cells, that a triangle must have
/// along its quad's edge for the quad to count as unfolded: positive with a
/// margin, and large enough that `check` never finds the triangle degenerate
/// (its twice area over 1e-7 times its longest edge squared, which is under
/// 30 square cells for vertices within `cells::REACH` of their cells).
pub const MIN_PROJECTED: f32 = 1e-5;

/// Calls `f` with every quad of the edges whose lower end is a cell of brick
/// `b` (the edges along x, y and z from each cell's lowest corner): the unit
/// direction of the edge from its inside end to its outside end, and the
/// quad's four vertices, counter-clockwise about that direction.
fn quads(bricks: &Bricks, b: usize, mut f: impl FnMut(Vec3, [u32; 4])) {
    let brick = &bricks.list[b];
    for (i, &rec) in brick.cells.iter().enumerate() {
        if rec == 0 {
            continue;
        }
        let i = i as i32;
        let l = IVec3::new(i % BRICK, (i / BRICK) % BRICK, i / (BRICK * BRICK));
        let cell = brick.at * BRICK + l;
        let low_inside = rec & 1 == 1;
        for a in 0..3 {
            if (rec >> (1 << a) & 1 == 1) == low_inside {
                continue;
            }
            let (u, v) = ((a + 1) % 3, (a + 2) % 3);
            let (mut du, mut dv) = (IVec3::ZERO, IVec3::ZERO);
            du[u] = 1;
            dv[v] = 1;
            // The four cells around the edge, counter-clockwise about +a.
            let ring = [
                bricks.vertex(cell, edge_at(a, 0, 0)),
                bricks.vertex(cell - du, edge_at(a, 1, 0)),
                bricks.vertex(cell - du - dv, edge_at(a, 1, 1)),
                bricks.vertex(cell - dv, edge_at(a, 0, 1)),
            ];
            let Some(mut q) = ring.iter().copied().collect::<Option<Vec<u32>>>() else {
                debug_assert!(false, "a sign-changing edge at {cell} lacks a cell");
                continue;
            };
            let mut out = Vec3::ZERO;
            out[a] = 1.0;
            if !low_inside {
                q.reverse();
                out = -out;
            }
            f(out, [q[0], q[1], q[2], q[3]]);
        }
    }
}

/// The triangles of the quads of brick `b` (see [`quads`]), split as
/// [`split`] says, against the quads at the `fallback` positions.
pub fn triangles(bricks: &Bricks, positions: &[Vec3], fallback: &[Vec3], b: usize) -> Vec<[u32; 3]> {
    let mut out = Vec::new();
    let least = MIN_PROJECTED * bricks.cell * bricks.cell;
    quads(bricks, b, |dir, q| {
        out.extend(split(positions, fallback, q, dir, least).0)
    });
    out
}

/// For each quad of brick `b` that has no sound split (see [`split`]) and a
/// vertex away from its fallback, that vertex furthest from its fallback.
pub fn folded(bricks: &Bricks, positions: &[Vec3], fallback: &[Vec3], b: usize) -> Vec<u32> {
    let mut out = Vec::new();
    let least = MIN_PROJECTED * bricks.cell * bricks.cell;
    quads(bricks, b, |dir, q| {
        if !split(positions, fallback, q, dir, least).1 {
            let away = |i: &u32| (positions[*i as usize] - fallback[*i as usize]).length_squared();
            if let Some(&v) = q
                .iter()
                .filter(|i| away(i) > 0.0)
                .max_by(|a, b| away(a).total_cmp(&away(b)))
            {
                out.push(v);
            }
        }
    });
    out
}

/// Moves free vertices towards their fallbacks, one per folded quad and pass
/// (the one furthest from its fallback) and one step of [`SETTLE`] at a
/// time, until no quad with a vertex away from its fallback folds; returns
/// the steps taken.
///
/// With every vertex inside its own cell (the fallbacks), a quad seen along
/// its edge has its four vertices one in each quadrant around the edge, in
/// counter-clockwise order: a simple polygon about the edge, one of whose
/// diagonals lies inside it and gives two triangles facing along the edge.
/// Each pass moves at least one vertex a step, so this ends, at worst with
/// every vertex of a folded quad at its fallback.
pub fn settle(bricks: &Bricks, positions: &mut [Vec3], fallback: &[Vec3]) -> usize {
    let free = positions.to_vec();
    let mut stage = vec![0u8; positions.len()];
    let mut moved = 0;
    loop {
        let bad: Vec<u32> = (0..bricks.list.len())
            .into_par_iter()
            .flat_map_iter(|b| folded(bricks, positions, fallback, b))
            .collect();
        let before = moved;
        for v in bad {
            let v = v as usize;
            if positions[v] != fallback[v] {
                stage[v] += 1;
                let t = SETTLE.get(stage[v] as usize).copied().unwrap_or(0.0);
                positions[v] = if t == 0.0 {
                    fallback[v]
                } else {
                    fallback[v] + (free[v] - fallback[v]) * t
                };
                moved += 1;
            }
        }
        if moved == before {
            return moved;
        }
    }
}

/// The fractions of the way from its fallback to its free place that a
/// settling vertex holds, one step per pass: small steps first, so that a
/// vertex gives up no more of its free place than the fold needs (on the
/// common scene at 98 cells the junction error is 0.19 cells with steps of
/// a quarter, 0.16 with these, 0.54 going straight to the fallback).
const SETTLE: [f32; 9] = [1.0, 0.9, 0.8, 0.7, 0.6, 0.5, 0.35, 0.2, 0.0];

/// Two triangles of quad `q` (counter-clockwise about the unit `dir`, its
/// edge from inside to outside), and whether they are sound: each facing
/// along `dir` and along the quad's vector area at the `fallback` positions,
/// with a margin (twice its area's component along either over `least`).
/// Of the two diagonals, a sound one with the larger smaller area; where
/// neither is sound, the one whose triangles face the same way and have the
/// larger smaller area.
fn split(positions: &[Vec3], fallback: &[Vec3], q: [u32; 4], dir: Vec3, least: f32) -> ([[u32; 3]; 2], bool) {
    let p = q.map(|i| positions[i as usize]);
    let f = q.map(|i| fallback[i as usize]);
    let reference = (f[2] - f[0]).cross(f[3] - f[1]).normalize_or_zero();
    let score = |a: usize, b: usize, c: usize, d: usize| {
        let n1 = (p[b] - p[a]).cross(p[c] - p[a]);
        let n2 = (p[c] - p[a]).cross(p[d] - p[a]);
        let small = n1.length().min(n2.length());
        let sound = [n1, n2].iter().all(|n| n.dot(dir) > least && n.dot(reference) > least);
        let rank = if sound {
            1.0 + small
        } else if n1.dot(n2) > 0.0 {
            small / (1.0 + small)
        } else {
            -1.0 / (1.0 + small)
        };
        (rank, sound)
    };
    let (first, second) = (score(0, 1, 2, 3), score(1, 2, 3, 0));
    if first.0 >= second.0 {
        ([[q[0], q[1], q[2]], [q[0], q[2], q[3]]], first.1)
    } else {
        ([[q[1], q[2], q[3]], [q[1], q[3], q[0]]], second.1)
    }
}
