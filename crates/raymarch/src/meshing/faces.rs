//! The faces of dual contouring: one quad for every sign-changing lattice
//! edge, joining the vertices of the four cells around it that own the edge,
//! wound counter-clockwise seen from outside, and split in two triangles
//! along the better diagonal.

use super::cells::Brick;
use super::octree::BRICK;
use super::topology::edge_at;
use glam::{IVec3, Vec3};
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

/// The triangles of the edges whose lower end is a cell of brick `b` (the
/// edges along x, y and z from each cell's lowest corner).
pub fn triangles(bricks: &Bricks, positions: &[Vec3], b: usize) -> Vec<[u32; 3]> {
    let brick = &bricks.list[b];
    let mut out = Vec::new();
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
            if !low_inside {
                q.reverse();
            }
            out.extend(split(positions, [q[0], q[1], q[2], q[3]]));
        }
    }
    out
}

/// Two triangles of quad `q`: the diagonal whose triangles face the same way
/// and have the larger smaller area.
fn split(positions: &[Vec3], q: [u32; 4]) -> [[u32; 3]; 2] {
    let p = q.map(|i| positions[i as usize]);
    let score = |a: usize, b: usize, c: usize, d: usize| {
        let n1 = (p[b] - p[a]).cross(p[c] - p[a]);
        let n2 = (p[c] - p[a]).cross(p[d] - p[a]);
        let small = n1.length().min(n2.length());
        if n1.dot(n2) > 0.0 {
            small
        } else {
            -1.0 / (1.0 + small)
        }
    };
    if score(0, 1, 2, 3) >= score(1, 2, 3, 0) {
        [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]
    } else {
        [[q[1], q[2], q[3]], [q[1], q[3], q[0]]]
    }
}
