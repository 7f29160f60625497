//! The scene's field: a compiled tree with its accelerators, answering "the
//! distance, and the material, at p". This is the layer above both
//! [`crate::compile`] (which knows nothing of accelerators) and
//! [`crate::accel`] (which knows only child boxes and a way to evaluate a
//! child): it finds the large unions, builds a structure over each from its
//! children's boxes, and evaluates the tree, asking the structures which
//! children to visit.

pub mod cells;
mod eval;
pub mod interval;
pub mod lanes;
#[cfg(test)]
mod tests;

pub use eval::{Eval, Stacks, Step, MAX_REENTRY};

use crate::accel::{self, AccelKind, Accels, MIN_CHILDREN};
use crate::compile::program::{self, Outline, Program};
use crate::compile::{CompileError, CompileLimits, CompiledTree, NO_ACCEL};
use crate::material::Material;
use crate::op;
use crate::sdf::{Blend, Sdf};
use cells::Cells;
use std::ops::{Deref, DerefMut};

// The node format's "no accelerator" is the accelerators' "none".
const _: () = assert!(NO_ACCEL == accel::NONE);

/// A compiled tree and the accelerators over its large unions. It reads as
/// its [`CompiledTree`] (nodes, links, materials, meshes).
#[derive(Clone, Debug)]
pub struct CompiledSdf {
    /// The compiled tree.
    pub tree: CompiledTree,
    /// Accelerators over the large unions (their indices are in the nodes' `accel`).
    pub accels: Accels,
    /// The tree as one flat program (every node, in postorder).
    pub program: Program,
    /// The program pruned per cell of space ([`AccelKind::Cells`]).
    pub cells: Option<Box<Cells>>,
    /// The whole program's one material, where all its primitives have the
    /// same and none is a smooth mesh ([`cells::MIXED`] otherwise): then it
    /// is the material everywhere, and a hit's surface needs no evaluation
    /// ([`CompiledSdf::surface_sample`]).
    pub material: u32,
}

impl Deref for CompiledSdf {
    type Target = CompiledTree;
    fn deref(&self) -> &CompiledTree {
        &self.tree
    }
}

impl DerefMut for CompiledSdf {
    fn deref_mut(&mut self) -> &mut CompiledTree {
        &mut self.tree
    }
}

impl CompiledSdf {
    /// Compiles `sdf` with the default material only and no acceleration.
    pub fn new(sdf: &Sdf) -> Result<CompiledSdf, CompileError> {
        CompiledSdf::with(
            sdf,
            vec![Material::default()],
            AccelKind::Naive,
            CompileLimits::default(),
        )
    }

    /// Compiles `sdf` with a material table (index 0 is the default) and builds
    /// the chosen accelerator over every large union.
    pub fn with(
        sdf: &Sdf,
        materials: Vec<Material>,
        accel: AccelKind,
        limits: CompileLimits,
    ) -> Result<CompiledSdf, CompileError> {
        Ok(CompiledSdf::build(CompiledTree::new(sdf, materials, limits)?, accel))
    }

    /// Builds the accelerators of `kind` over an already compiled tree.
    pub fn build(tree: CompiledTree, kind: AccelKind) -> CompiledSdf {
        let program = program::emit(&tree, &Outline::full(&tree), true, None);
        let mut out = CompiledSdf {
            tree,
            accels: Accels::new(kind),
            program,
            cells: None,
            material: cells::MIXED,
        };
        out.material = cells::one_material(&out, &out.program.code);
        out.build_accels(kind);
        out
    }

    /// Poses every animated node at time `t` (seconds) and, with cells,
    /// prunes them again for the new pose.
    pub fn set_time(&mut self, t: f32) {
        self.tree.set_time(t);
        if self.cells.is_some() && self.tree.is_animated() {
            self.build_cells();
        }
    }

    /// The cells' grid, when there is one: none without cells, nor where
    /// the build kept none (a large flat union, [`cells::MAX_GRID_LEAVES`]),
    /// and then every point runs the full program, as with the BVH.
    #[inline]
    pub fn grid(&self) -> Option<&Cells> {
        self.cells.as_deref().filter(|c| c.levels > 0)
    }

    /// (Re)builds the cells ([`AccelKind::Cells`]) with [`cells::LEVELS`] levels.
    pub fn build_cells(&mut self) {
        let empty_steps = self.cells.as_ref().is_some_and(|c| c.empty_steps);
        let mut cells = Cells::build(self, cells::LEVELS);
        cells.empty_steps = empty_steps;
        self.cells = Some(Box::new(cells));
    }

    /// (Re)builds the accelerators of every union and smooth union with more
    /// than [`MIN_CHILDREN`] children with `kind`.
    pub fn build_accels(&mut self, kind: AccelKind) {
        let mut accels = Accels::new(kind);
        self.cells = None;
        let tree = &mut self.tree;
        for i in 0..tree.nodes.len() {
            let n = tree.nodes[i];
            tree.nodes[i].accel = NO_ACCEL;
            let union = n.op == op::UNION || n.op == op::SMOOTH_UNION;
            if kind == AccelKind::Naive || !union || n.count <= MIN_CHILDREN {
                continue;
            }
            let reach = if n.op == op::SMOOTH_UNION {
                Blend::from_code(n.params[1]).support() * n.params[0]
            } else {
                0.0
            };
            let boxes: Vec<_> = tree
                .children(&n)
                .iter()
                .map(|&c| tree.nodes[c as usize].bounds())
                .collect();
            tree.nodes[i].accel = accels.add_union(&boxes, reach);
        }
        self.accels = accels;
        if kind == AccelKind::Cells {
            self.build_cells();
        }
    }
}
