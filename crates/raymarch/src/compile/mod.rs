//! Compilation: the SDF tree validated and flattened into a node array
//! ([`CompiledTree`]) that every consumer reads (the evaluator, the
//! accelerators' builder, the GPU upload). It knows nothing of the
//! accelerators: `crate::field` builds them over the compiled tree.
//!
//! Nodes are plain `#[repr(C)]` records ([`Node`]), so the array can be
//! uploaded to a GPU as it is. Children are listed in [`CompiledTree::links`].

//! - `node.rs`: the node record and its flags (the GPU's format too);
//! - `lower.rs`: lowering an [`Sdf`] tree into nodes, with every check;
//! - `bounds.rs`: the boxes of the domain operators;
//! - this file: the compiled tree, its limits and its errors.

mod bounds;
mod check;
mod lower;
mod node;
pub mod program;

pub use node::{flag, Node, INHERIT, NO_ACCEL};

use crate::geom::Aabb;
use crate::material::Material;
use crate::mesh::TriMesh;
use crate::node_path::{display, Seg};
use crate::op;
use crate::sdf::{Animation, Sdf};
use std::sync::Arc;
/// A compile error: where in the tree, and what.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
#[error("{}: {message}", display(.path))]
pub struct CompileError {
    /// Path of the offending node or field from the root, as steps; it is
    /// written `root.union[3].sphere.radius` ([`display`]).
    pub path: Vec<Seg>,
    /// What was expected and what was found.
    pub message: String,
}

/// Deepest tree [`CompiledTree::new`] accepts by default, counted in
/// [`Sdf`] levels from the root to a leaf (every wrapper counts: transform,
/// material, round...): as deep as the default node limit lets a tree be
/// (every level but a material makes a node). Compilation walks the tree
/// with an explicit stack on the heap (tens of bytes a level), never
/// recursing on the thread's, so the depth costs memory, not stack. A scene
/// file is stopped long before by its nesting limit (`scene::MAX_DEPTH`,
/// 250 000 JSON levels: at most 5 `Sdf` levels for every 2 of them).
pub const MAX_DEPTH: usize = 4_000_000;

/// Limits on what a tree may hold.
#[derive(Clone, Copy, Debug)]
pub struct CompileLimits {
    /// Most nodes in the compiled tree.
    pub max_nodes: usize,
    /// Most copies one limited repetition may make.
    pub max_repeat: u64,
    /// Deepest tree, in [`Sdf`] levels (see [`MAX_DEPTH`]).
    pub max_depth: usize,
    /// Most copies of one child a single distance query may evaluate
    /// through nested repetitions: each repetition evaluates its child in
    /// up to two cells per repeated axis (the neighbour check), so nesting
    /// multiplies the cost. 4096 allows four nested 3-axis repetitions.
    pub max_cells: u64,
}

impl Default for CompileLimits {
    fn default() -> Self {
        CompileLimits {
            max_nodes: 4_000_000,
            max_repeat: 1_000_000,
            max_depth: MAX_DEPTH,
            max_cells: 4096,
        }
    }
}

/// The flattened SDF tree with its materials, meshes and motion.
#[derive(Clone, Debug)]
pub struct CompiledTree {
    /// All nodes; [`CompiledTree::root`] is the entry.
    pub nodes: Vec<Node>,
    /// Child lists: node `n`'s children are `links[n.first .. n.first + n.count]`.
    pub links: Vec<u32>,
    /// The root node.
    pub root: u32,
    /// The material table; index 0 is the default material.
    pub materials: Vec<Material>,
    /// The meshes that `MESH` nodes index (each with its own triangle BVH).
    pub meshes: Vec<Arc<TriMesh>>,
    /// The animated `TRANSFORM` nodes and their motion: [`CompiledTree::set_time`]
    /// rewrites their parameters. Their boxes hold the motion at every time.
    pub animated: Vec<(u32, Arc<Animation>)>,
    /// The time the animated nodes are set to, in seconds.
    pub time: f32,
}

impl CompiledTree {
    /// Compiles `sdf` with a material table (index 0 is the default).
    pub fn new(sdf: &Sdf, materials: Vec<Material>, limits: CompileLimits) -> Result<CompiledTree, CompileError> {
        lower::lower(sdf, materials, limits)
    }

    /// Poses every animated node at time `t` (seconds): only their
    /// transform parameters change, never a box, a link or an accelerator,
    /// so a GPU copy needs only the node array again.
    pub fn set_time(&mut self, t: f32) {
        let t = if t.is_finite() { t } else { 0.0 };
        self.time = t;
        for (id, a) in &self.animated {
            self.nodes[*id as usize].params = lower::transform_params(&a.at(t));
        }
    }

    /// True when some node moves with time.
    pub fn is_animated(&self) -> bool {
        !self.animated.is_empty()
    }

    /// The root node.
    pub fn root_node(&self) -> &Node {
        &self.nodes[self.root as usize]
    }

    /// Bounding box of the whole tree.
    pub fn bounds(&self) -> Aabb {
        self.root_node().bounds()
    }

    /// Lipschitz bound of the whole tree.
    pub fn lipschitz(&self) -> f32 {
        self.root_node().lipschitz
    }

    /// The children of node `n`.
    #[inline]
    pub fn children(&self, n: &Node) -> &[u32] {
        &self.links[n.first as usize..(n.first + n.count) as usize]
    }

    /// Node evaluations of one distance query without accelerators, at
    /// most: every node once, times the cells of the repetitions above it
    /// (each repeated axis evaluates its child in two cells). What the fuzz
    /// target and its corpus replay use to skip rendering merely slow scenes.
    pub fn query_cost(&self) -> u64 {
        // A work list of (node, cells it is evaluated in), not recursion:
        // the tree may be millions of levels deep.
        let mut sum = 0u64;
        let mut work = vec![(self.root, 1u64)];
        while let Some((i, cells)) = work.pop() {
            let n = &self.nodes[i as usize];
            let cells = if n.op == op::REPEAT {
                let repeated = (0..3).filter(|&a| n.params[a] > 0.0 && n.params[3 + a] != 1.0).count();
                cells.saturating_mul(1 << repeated)
            } else {
                cells
            };
            sum = sum.saturating_add(cells);
            work.extend(self.children(n).iter().map(|&c| (c, cells)));
        }
        sum
    }
}
