//! Evaluation of the compiled tree: the distance, and optionally the
//! material, at a point.

use super::gather::{Blender, Gather, Nearest};
use super::{flag, CompiledSdf, Node, INHERIT, NO_ACCEL};
use crate::material::Material;
use crate::op;
use crate::sdf::domain;
use crate::sdf::ops::{self, Blend};
use crate::sdf::shape;
use glam::{Quat, Vec3};

/// What an evaluation carries besides the distance. `()` for the marching
/// loop (distance only, no cost), [`Material`] at the hit point.
pub trait Sample: Copy {
    /// The sample of a primitive with material `id`.
    fn leaf(scene: &CompiledSdf, id: u32) -> Self;
    /// Blend: `t = 0` keeps `self`, `t = 1` gives `o`.
    fn mix(self, o: Self, t: f32) -> Self;
}

impl Sample for () {
    #[inline(always)]
    fn leaf(_: &CompiledSdf, _: u32) -> Self {}
    #[inline(always)]
    fn mix(self, _: Self, _: f32) -> Self {}
}

impl Sample for Material {
    #[inline]
    fn leaf(scene: &CompiledSdf, id: u32) -> Self {
        scene.materials[id as usize]
    }
    #[inline]
    fn mix(self, o: Self, t: f32) -> Self {
        if t <= 0.0 {
            self
        } else if t >= 1.0 {
            o
        } else {
            Material::mix(&self, &o, t)
        }
    }
}

/// Work counters, summed over queries.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Counters {
    /// Primitive distance evaluations.
    pub evals: u64,
    /// Accelerator nodes (BVH nodes, KD cells) visited.
    pub visits: u64,
}

impl std::ops::AddAssign for Counters {
    fn add_assign(&mut self, o: Counters) {
        self.evals += o.evals;
        self.visits += o.visits;
    }
}

impl CompiledSdf {
    /// Distance at `p`.
    #[inline]
    pub fn distance(&self, p: Vec3, c: &mut Counters) -> f32 {
        self.eval::<()>(self.root, p, 0, c).0
    }

    /// Distance and blended material at `p`.
    pub fn surface(&self, p: Vec3, c: &mut Counters) -> (f32, Material) {
        self.eval::<Material>(self.root, p, 0, c)
    }

    /// Evaluates node `i` at `p`, with `mat` the inherited material.
    pub fn eval<S: Sample>(&self, i: u32, p: Vec3, mat: u32, c: &mut Counters) -> (f32, S) {
        let n = &self.nodes[i as usize];
        let mat = if n.material != INHERIT { n.material } else { mat };
        let k = &n.params;
        match n.op {
            op::UNION => self.union::<S, _>(n, p, mat, c, Nearest::new(S::leaf(self, mat))),
            op::SMOOTH_UNION => {
                let g = Blender::new(k[0], Blend::from_code(k[1]), S::leaf(self, mat));
                self.union::<S, _>(n, p, mat, c, g)
            }
            op::INTERSECT | op::SUBTRACT | op::XOR | op::SMOOTH_INTERSECT | op::SMOOTH_SUBTRACT => {
                let (kk, blend) = (k[0], Blend::from_code(k[1]));
                let kids = self.children(n);
                let (mut d, mut s) = self.eval::<S>(kids[0], p, mat, c);
                for &ch in &kids[1..] {
                    let (e, t) = self.eval::<S>(ch, p, mat, c);
                    let (nd, m) = match n.op {
                        op::INTERSECT => ops::intersect(d, e),
                        op::SUBTRACT => ops::intersect(d, -e),
                        op::XOR => ops::xor(d, e),
                        op::SMOOTH_INTERSECT => ops::smax(d, e, kk, blend),
                        _ => ops::smax(d, -e, kk, blend),
                    };
                    d = nd;
                    s = s.mix(t, m);
                }
                (d, s)
            }
            op::TRANSFORM => {
                let inv = Quat::from_xyzw(k[0], k[1], k[2], k[3]);
                let q = (inv * (p - Vec3::new(k[4], k[5], k[6]))) / Vec3::new(k[7], k[8], k[9]);
                let (d, s) = self.eval::<S>(self.links[n.first as usize], q, mat, c);
                (d * k[10], s)
            }
            // The child's value is raised to its box distance (when only a
            // bound) so that the surface, where it is k[0], stays within k[0]
            // of the child's box.
            op::ROUND => {
                let (d, s) = self.union_child::<S>(self.links[n.first as usize], p, mat, c);
                (d - k[0], s)
            }
            op::ONION => {
                let (d, s) = self.union_child::<S>(self.links[n.first as usize], p, mat, c);
                (d.abs() - k[0], s)
            }
            op::ELONGATE => self.eval::<S>(
                self.links[n.first as usize],
                domain::elongate(p, Vec3::new(k[0], k[1], k[2])),
                mat,
                c,
            ),
            op::MIRROR => {
                let q = domain::mirror(p, [k[0] > 0.5, k[1] > 0.5, k[2] > 0.5]);
                self.eval::<S>(self.links[n.first as usize], q, mat, c)
            }
            op::REPEAT => {
                let spacing = Vec3::new(k[0], k[1], k[2]);
                let count = if k[3] > 0.0 || k[4] > 0.0 || k[5] > 0.0 {
                    Some([k[3] as u32, k[4] as u32, k[5] as u32])
                } else {
                    None
                };
                let child = self.links[n.first as usize];
                let center = self.nodes[child as usize].bounds().center();
                let (cells, m) = domain::repeat_cells(p, spacing, count, center);
                let mut g = Nearest::new(S::leaf(self, mat));
                for (j, q) in cells[..m].iter().enumerate() {
                    let (d, s) = self.eval::<S>(child, *q, mat, c);
                    g.offer(d, j as u32, s);
                }
                g.finish()
            }
            op::TWIST | op::BEND => {
                // Evaluate at the point projected onto the warp's cylinder, so the
                // Lipschitz compensation holds; outside it, the radial gap is a bound too.
                let axis = if n.op == op::TWIST { 1 } else { 2 };
                let (q, outside) = domain::radial_clamp(p, axis, k[1]);
                let w = if n.op == op::TWIST {
                    domain::twist(q, k[0])
                } else {
                    domain::bend(q, k[0])
                };
                let (d, s) = self.eval::<S>(self.links[n.first as usize], w, mat, c);
                let d = d / k[2];
                (if outside > 0.0 { d.max(outside) } else { d }, s)
            }
            op::MESH => {
                c.evals += 1;
                (self.meshes[k[0] as usize].distance(p), S::leaf(self, mat))
            }
            code => {
                c.evals += 1;
                (shape::eval(code, k, p), S::leaf(self, mat))
            }
        }
    }

    /// Child `i` of a union, its value raised to its box distance when it is
    /// only a bound (still a bound, and never below what the box promises, so
    /// every accelerator can prune on boxes and agree with the naive loop).
    #[inline]
    pub fn union_child<S: Sample>(&self, i: u32, p: Vec3, mat: u32, c: &mut Counters) -> (f32, S) {
        let (d, s) = self.eval::<S>(i, p, mat, c);
        let n = &self.nodes[i as usize];
        if n.flags & flag::EXACT == 0 {
            let bd = n.bounds().distance(p);
            if bd > 0.0 {
                return (d.max(bd), s);
            }
        }
        (d, s)
    }

    fn union<S: Sample, G: Gather<S>>(&self, n: &Node, p: Vec3, mat: u32, c: &mut Counters, mut g: G) -> (f32, S) {
        if n.accel != NO_ACCEL {
            self.accels.query(n, self, p, mat, f32::INFINITY, c, &mut g);
        } else {
            for (j, &ch) in self.children(n).iter().enumerate() {
                let (d, s) = self.union_child::<S>(ch, p, mat, c);
                g.offer(d, j as u32, s);
            }
        }
        g.finish()
    }
}
