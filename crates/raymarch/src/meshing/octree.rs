//! The adaptive octree over the grid: boxes of cells split in eight while
//! they may hold surface, down to bricks of [`BRICK`]³ cells. A box holds no
//! surface when the field at its centre exceeds its half-diagonal times the
//! Lipschitz bound: then every lattice point in it has the centre's sign.
//! (The cells issue's pruned per-region programs do not exist yet: every
//! box evaluates the whole scene.)

use super::grid::{Field, Grid};
use crate::accel::Counters;
use glam::IVec3;

/// Cells along each side of a brick, the octree's leaf.
pub const BRICK: i32 = 8;

/// A box of bricks, `[lo, hi)` in brick coordinates.
#[derive(Clone, Copy, Debug)]
struct Node {
    lo: IVec3,
    hi: IVec3,
}

/// What the octree found: the bricks that may hold surface, and the boxes it tested.
pub struct Leaves {
    /// Bricks that may hold surface, in brick coordinates.
    pub bricks: Vec<IVec3>,
    /// Boxes whose centre was evaluated.
    pub tested: u64,
}

/// The bricks of `grid` that may hold surface.
pub fn surface_bricks(field: &Field, grid: &Grid) -> Leaves {
    let top = (grid.dims + (BRICK - 1)) / BRICK;
    let root = Node {
        lo: IVec3::ZERO,
        hi: top,
    };
    let mut out = Leaves {
        bricks: Vec::new(),
        tested: 0,
    };
    visit(field, grid, root, &mut out);
    out.bricks.sort_by_key(|b| (b.z, b.y, b.x));
    out
}

fn visit(field: &Field, grid: &Grid, n: Node, out: &mut Leaves) {
    out.tested += 1;
    if may_hold_surface(field, grid, n) {
        let size = n.hi - n.lo;
        if size == IVec3::ONE {
            out.bricks.push(n.lo);
            return;
        }
        let mid = n.lo + (size + 1) / 2;
        let kids: Vec<Node> = (0..8)
            .filter_map(|k| {
                let pick = |a: usize| {
                    if k >> a & 1 == 0 {
                        (n.lo[a], mid[a])
                    } else {
                        (mid[a], n.hi[a])
                    }
                };
                let (x, y, z) = (pick(0), pick(1), pick(2));
                let c = Node {
                    lo: IVec3::new(x.0, y.0, z.0),
                    hi: IVec3::new(x.1, y.1, z.1),
                };
                (c.lo.cmplt(c.hi).all()).then_some(c)
            })
            .collect();
        let parts: Vec<Leaves> = rayon_map(&kids, |&c| {
            let mut o = Leaves {
                bricks: Vec::new(),
                tested: 0,
            };
            visit(field, grid, c, &mut o);
            o
        });
        for p in parts {
            out.bricks.extend(p.bricks);
            out.tested += p.tested;
        }
    }
}

fn rayon_map<T: Sync, U: Send>(items: &[T], f: impl Fn(&T) -> U + Sync + Send) -> Vec<U> {
    use rayon::prelude::*;
    items.par_iter().map(f).collect()
}

/// The Lipschitz test on the box of cells of `n` (clamped to the grid).
fn may_hold_surface(field: &Field, grid: &Grid, n: Node) -> bool {
    let lo = grid.point(n.lo * BRICK);
    let hi = grid.point((n.hi * BRICK).min(grid.dims));
    let center = (lo + hi) * 0.5;
    let radius = (hi - lo).length() * 0.5;
    let d = field.value(center, &mut Counters::default());
    // A little slack for rounding in the field and in the lattice points.
    !(d.abs() > field.lipschitz * radius * 1.001 + grid.h * 1e-4)
}
