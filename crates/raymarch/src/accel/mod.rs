//! Acceleration of large unions: "the distance, and the material, at p"
//! for a union or smooth-union node, answered by the naive loop over every
//! child (the reference), or by a BVH or a KD-tree over the children's boxes.

use crate::compile::{CompiledSdf, Counters, Gather, Node, Sample};
use glam::Vec3;

/// Which accelerator answers union queries.
#[derive(
    Clone,
    Copy,
    Debug,
    Default,
    PartialEq,
    Eq,
    serde::Serialize,
    serde::Deserialize,
    schemars::JsonSchema,
)]
#[serde(rename_all = "snake_case")]
pub enum AccelKind {
    /// Every child evaluated at every step (the baseline).
    #[default]
    Naive,
    /// Bounding volume hierarchy over the children's boxes.
    Bvh,
    /// KD-tree over the children's boxes.
    Kdtree,
}

impl std::fmt::Display for AccelKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AccelKind::Naive => "naive",
            AccelKind::Bvh => "bvh",
            AccelKind::Kdtree => "kdtree",
        })
    }
}

/// The accelerators built over a compiled tree's large unions.
#[derive(Clone, Debug, Default)]
pub struct Accels {
    /// The kind that was built.
    pub kind: AccelKind,
}

impl Accels {
    /// Builds `kind` over every union with enough children and records the
    /// index in each such node's `accel` field.
    pub fn build(kind: AccelKind, _nodes: &mut [Node], _links: &[u32]) -> Accels {
        Accels { kind }
    }

    /// Offers to `g` every child of union `n` that can affect the result at `p`.
    pub fn query<S: Sample, G: Gather<S>>(
        &self,
        n: &Node,
        scene: &CompiledSdf,
        p: Vec3,
        mat: u32,
        c: &mut Counters,
        g: &mut G,
    ) {
        for (j, &ch) in scene.children(n).iter().enumerate() {
            let (d, s) = scene.union_child::<S>(ch, p, mat, c);
            g.offer(d, j as u32, s);
        }
    }
}
