//! Evaluation of the compiled tree: the distance, and optionally the
//! material, at a point.

use super::CompiledSdf;
use crate::accel::{Blender, Children, Counters, Gather, Nearest, Sample};
use crate::compile::{flag, Node, INHERIT};
use crate::geom::Aabb;
use crate::material::Material;
use crate::op;
use crate::sdf::domain;
use crate::sdf::ops::{self, Blend};
use crate::sdf::shape;
use glam::{Quat, Vec3};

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
            op::UNION => self.union::<S, _>(n, p, mat, c, Nearest::new(S::leaf(&self.materials, mat))),
            op::SMOOTH_UNION => {
                let g = Blender::new(k[0], Blend::from_code(k[1]), S::leaf(&self.materials, mat));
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
                let mut g = Nearest::new(S::leaf(&self.materials, mat));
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
                (self.meshes[k[0] as usize].distance(p), S::leaf(&self.materials, mat))
            }
            code => {
                c.evals += 1;
                (shape::eval(code, k, p), S::leaf(&self.materials, mat))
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
        self.union_query(n, p, mat, f32::INFINITY, c, &mut g);
        g.finish()
    }

    /// Offers to `g` the children of union `n` that can change its value at
    /// `p`, through its accelerator (see [`Accels::query`](crate::accel::Accels::query) for `far`).
    pub fn union_query<S: Sample, G: Gather<S>>(
        &self,
        n: &Node,
        p: Vec3,
        mat: u32,
        far: f32,
        c: &mut Counters,
        g: &mut G,
    ) {
        let kids = UnionChildren {
            sdf: self,
            kids: self.children(n),
            p,
            mat,
        };
        self.accels.query(n.accel, &kids, n.count, p, far, c, g);
    }
}

/// The children of one union at one point, as the accelerators see them.
struct UnionChildren<'a> {
    sdf: &'a CompiledSdf,
    kids: &'a [u32],
    p: Vec3,
    mat: u32,
}

impl<S: Sample> Children<S> for UnionChildren<'_> {
    #[inline]
    fn child_box(&self, j: u32) -> Aabb {
        self.sdf.nodes[self.kids[j as usize] as usize].bounds()
    }
    #[inline]
    fn value(&self, j: u32, c: &mut Counters) -> (f32, S) {
        self.sdf.union_child::<S>(self.kids[j as usize], self.p, self.mat, c)
    }
}
