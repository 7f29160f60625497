//! The evaluator: runs a flat [`Program`] with explicit stacks, for the
//! distance, and optionally the material, at a point. Nothing recurses on
//! the tree's depth: the only re-entry is an accelerated union evaluating
//! its children's spans, at most [`MAX_REENTRY`] deep (deeper unions run
//! their children in line, with the same result).

use super::cells::Lookup;
use super::CompiledSdf;
use crate::accel::{blend_pair, Blender, Children, Counters, Gather, Nearest, Sample};
use crate::compile::program::{self, kind, Instr, Outline, Program};
use crate::compile::{flag, Node};
use crate::geom::Aabb;
use crate::material::Surface;
use crate::op;
use crate::sdf::domain;
use crate::sdf::ops::{self, Blend};
use crate::sdf::shape;
use crate::sdf::transform::rotate;
use glam::{Quat, Vec3};
use std::cell::RefCell;

/// Deepest nesting of accelerated unions evaluated through their
/// accelerator; deeper ones are evaluated in line.
pub const MAX_REENTRY: u32 = 16;

/// The stacks of one evaluation, kept per thread and reused.
pub struct Stacks<S> {
    vals: Vec<(f32, S)>,
    pts: Vec<Vec3>,
    blends: Vec<Blender<S>>,
    reps: Vec<Repeat<S>>,
}

impl<S> Default for Stacks<S> {
    fn default() -> Self {
        Stacks::EMPTY
    }
}

/// A repetition in progress: its cells, the next one, the nearest so far.
struct Repeat<S> {
    cells: [Vec3; 8],
    m: u32,
    j: u32,
    near: Nearest<S>,
}

/// A sample type with per-thread evaluation stacks.
pub trait Eval: Sample + 'static {
    /// Runs `f` with this thread's stacks.
    fn with_stacks<R>(f: impl FnOnce(&mut Stacks<Self>) -> R) -> R;
}

impl<S> Stacks<S> {
    const EMPTY: Stacks<S> = Stacks {
        vals: Vec::new(),
        pts: Vec::new(),
        blends: Vec::new(),
        reps: Vec::new(),
    };
}

thread_local! {
    // Constant-initialised: no lazy-initialisation check on each access.
    static STACKS_D: RefCell<Stacks<()>> = const { RefCell::new(Stacks::EMPTY) };
    static STACKS_M: RefCell<Stacks<Surface>> = const { RefCell::new(Stacks::EMPTY) };
}

impl Eval for () {
    #[inline]
    fn with_stacks<R>(f: impl FnOnce(&mut Stacks<()>) -> R) -> R {
        STACKS_D.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => f(&mut s),
            // Re-entered from inside an evaluation (never in the renderer).
            Err(_) => f(&mut Stacks::default()),
        })
    }
}

impl Eval for Surface {
    #[inline]
    fn with_stacks<R>(f: impl FnOnce(&mut Stacks<Surface>) -> R) -> R {
        STACKS_M.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => f(&mut s),
            Err(_) => f(&mut Stacks::default()),
        })
    }
}

impl CompiledSdf {
    /// Distance at `p`.
    #[inline]
    pub fn distance(&self, p: Vec3, c: &mut Counters) -> f32 {
        match self.grid() {
            Some(cells) => self.cell_run::<()>(cells, p, c).0,
            None => self.run::<()>(&self.program, p, c).0,
        }
    }

    /// Distance, blended material and smooth meshes' shading normal at `p`
    /// (see [`Surface`]).
    pub fn surface(&self, p: Vec3, c: &mut Counters) -> (f32, Surface) {
        match self.grid() {
            Some(cells) => self.cell_run::<Surface>(cells, p, c),
            None => self.run::<Surface>(&self.program, p, c),
        }
    }

    /// The blended material and smooth meshes' shading normal at `p`:
    /// [`CompiledSdf::surface`]'s, without its evaluation where all the
    /// primitives of the scene ([`CompiledSdf::material`]), or of `p`'s cell
    /// program ([`super::cells::Cells::material`]), have one material and
    /// none is a smooth mesh: any blend of them is that material, as it is.
    pub fn surface_sample(&self, p: Vec3, c: &mut Counters) -> Surface {
        let one = Some(self.material).filter(|&m| m != super::cells::MIXED).or_else(|| {
            self.grid()
                .and_then(|cells| cells.program_at(p).and_then(|i| cells.material(i)))
        });
        match one {
            Some(m) => Surface::leaf(&self.materials, m),
            None => self.surface(p, c).1,
        }
    }

    /// The tracer's query at `p` along `dir`: the distance, or in a cell no
    /// surface enters a lower bound of it and the way out of the cell.
    #[inline]
    pub fn march_distance(&self, p: Vec3, dir: Vec3, c: &mut Counters) -> Step {
        let step = |d| Step {
            d,
            exit: 0.0,
            nudge: 0.0,
        };
        let Some(cells) = self.grid() else {
            return step(self.run::<()>(&self.program, p, c).0);
        };
        match cells.lookup(p) {
            Lookup::Empty(b, cell, _) if cells.empty_steps && b > 0.0 => Step {
                d: b,
                exit: exit(&cell, p, dir),
                nudge: 1e-4 * (cell.max - cell.min).min_element(),
            },
            Lookup::Program(code) | Lookup::Empty(_, _, code) => step(self.run_code::<()>(code, p, c).0),
            Lookup::Outside => step(self.outside_run::<()>(cells, p, c).0),
        }
    }

    /// Distance of node `i`'s subtree alone at `p` (its own program, emitted
    /// for the call: for tests and tools, not for rendering).
    pub fn node_distance(&self, i: u32, p: Vec3, c: &mut Counters) -> f32 {
        let prog = program::emit(&self.tree, &Outline::rooted(&self.tree, i), false, None);
        self.run::<()>(&prog, p, c).0
    }

    /// Runs `prog` (the scene's program) at `p`.
    #[inline]
    pub fn run<S: Eval>(&self, prog: &Program, p: Vec3, c: &mut Counters) -> (f32, S) {
        S::with_stacks(|st| self.run_with(&prog.code, &prog.spans, p, st, c))
    }

    /// Runs a program with no spans (a cell's) at `p`.
    #[inline]
    pub fn run_code<S: Eval>(&self, code: &[Instr], p: Vec3, c: &mut Counters) -> (f32, S) {
        S::with_stacks(|st| self.run_with(code, &[], p, st, c))
    }

    /// Runs the program `code` (with its `spans`) at `p` on the stacks `st`.
    pub fn run_with<S: Sample>(
        &self,
        code: &[Instr],
        spans: &[u32],
        p: Vec3,
        st: &mut Stacks<S>,
        c: &mut Counters,
    ) -> (f32, S) {
        st.vals.clear();
        st.pts.clear();
        st.blends.clear();
        st.reps.clear();
        let prog = Code { code, spans };
        self.exec(prog, 0, code.len() as u32, p, st, c, 0);
        st.vals.pop().unwrap_or((f32::INFINITY, S::leaf(&self.materials, 0)))
    }

    /// Runs instructions `start..end` of `prog` at `p`; leaves one more
    /// value on the stack.
    #[allow(clippy::too_many_arguments)]
    fn exec<S: Sample>(
        &self,
        prog: Code<'_>,
        start: u32,
        end: u32,
        p: Vec3,
        st: &mut Stacks<S>,
        c: &mut Counters,
        reentry: u32,
    ) {
        let code = prog.code;
        let mut p = p;
        let mut pc = start;
        while pc < end {
            let ins: Instr = code[pc as usize];
            let n = &self.nodes[ins.node as usize];
            let k = &n.params;
            pc += 1;
            match ins.kind() {
                kind::TRANSLATED => {
                    c.evals += 1;
                    let leaf = &self.nodes[ins.node as usize + 1];
                    let d = shape::eval(leaf.op, &leaf.params, map_point(n, p));
                    st.vals.push((d, S::leaf(&self.materials, ins.arg())));
                }
                kind::LEAF => {
                    c.evals += 1;
                    let s = S::leaf(&self.materials, ins.arg());
                    let v = if n.op != op::MESH {
                        (shape::eval(n.op, k, p), s)
                    } else if S::NORMAL && k[1] > 0.5 {
                        // Smooth shading: the normal at the closest point.
                        let (d, nrm) = self.meshes[k[0] as usize].distance_and_normal(p);
                        (d, s.with_normal(nrm))
                    } else {
                        (self.meshes[k[0] as usize].distance(p), s)
                    };
                    st.vals.push(v);
                }
                kind::PUSH => {
                    st.pts.push(p);
                    p = map_point(n, p);
                }
                kind::POP => {
                    let q = st.pts.pop().expect("a POP follows its PUSH");
                    let top = st.vals.last_mut().expect("a POP follows a value");
                    top.0 = finish_point(n, q, top.0);
                    top.1 = top.1.map_normal(|v| map_normal(n, q, v));
                    p = q;
                }
                kind::POST => {
                    let child = &self.nodes[self.links[n.first as usize] as usize];
                    let top = st.vals.last_mut().expect("a POST follows a value");
                    let d = raise(child, p, top.0);
                    top.0 = if n.op == op::ROUND { d - k[0] } else { d.abs() - k[0] };
                    if n.op == op::ONION && d < 0.0 {
                        // The shell's inner side faces inwards.
                        top.1 = top.1.map_normal(|v| Some(-v));
                    }
                }
                kind::RAISE => {
                    let top = st.vals.last_mut().expect("a RAISE follows a value");
                    top.0 = raise_to_box(n, p, top.0);
                }
                kind::MIN => {
                    let b = st.vals.pop().expect("a fold has two values");
                    let top = st.vals.last_mut().expect("a fold has two values");
                    // Nearest: the first of equal children stays.
                    if b.0 < top.0 {
                        *top = b;
                    }
                }
                kind::SMOOTH2 | kind::SMOOTH2_RAISED => {
                    let b = st.vals.pop().expect("a fold has two values");
                    let a = st.vals.pop().expect("a fold has two values");
                    let empty = S::leaf(&self.materials, ins.arg());
                    let mut v = blend_pair(a, b, k[0], Blend::from_code(k[1]), empty);
                    if ins.kind() == kind::SMOOTH2_RAISED {
                        v.0 = raise_to_box(n, p, v.0);
                    }
                    st.vals.push(v);
                }
                kind::COMBINE => {
                    let (e, t) = st.vals.pop().expect("a fold has two values");
                    let top = st.vals.last_mut().expect("a fold has two values");
                    let d = top.0;
                    let (kk, blend) = (k[0], Blend::from_code(k[1]));
                    let (nd, m) = match n.op {
                        op::INTERSECT => ops::intersect(d, e),
                        op::SUBTRACT => ops::intersect(d, -e),
                        op::XOR => ops::xor(d, e),
                        op::SMOOTH_INTERSECT => ops::smax(d, e, kk, blend),
                        _ => ops::smax(d, -e, kk, blend),
                    };
                    // The subtracted child's surface faces into it; xor's
                    // sides are not tracked (the gradient shades them).
                    let t = match n.op {
                        op::SUBTRACT | op::SMOOTH_SUBTRACT => t.map_normal(|v| Some(-v)),
                        _ => t,
                    };
                    let s = top.1.mix(t, m);
                    *top = (nd, if n.op == op::XOR { s.map_normal(|_| None) } else { s });
                }
                kind::GROUP => {
                    if n.accel != crate::accel::NONE && reentry < MAX_REENTRY && self.accels.is_active() {
                        let s = ins.arg() as usize;
                        let spans = &prog.spans[s..s + 2 + 2 * n.count as usize];
                        let kids = SpanChildren {
                            sdf: self,
                            prog,
                            node: n,
                            spans: &spans[2..],
                            p,
                            st: RefCell::new(&mut *st),
                            reentry: reentry + 1,
                        };
                        let leaf = S::leaf(&self.materials, spans[0]);
                        let v = if n.op == op::UNION {
                            let mut g = Nearest::new(leaf);
                            self.accels.query(n.accel, &kids, n.count, p, f32::INFINITY, c, &mut g);
                            g.finish()
                        } else {
                            let mut g = Blender::new(k[0], Blend::from_code(k[1]), leaf);
                            self.accels.query(n.accel, &kids, n.count, p, f32::INFINITY, c, &mut g);
                            g.finish()
                        };
                        st.vals.push(v);
                        pc = spans[1];
                        continue;
                    }
                }
                kind::BLEND => {
                    let leaf = S::leaf(&self.materials, ins.arg());
                    st.blends.push(Blender::new(k[0], Blend::from_code(k[1]), leaf));
                }
                kind::OFFER => {
                    let (d, s) = st.vals.pop().expect("an OFFER follows a value");
                    st.blends
                        .last_mut()
                        .expect("an OFFER is inside a blend")
                        .offer(d, ins.arg(), s);
                }
                kind::BLEND_END => {
                    let g = st.blends.pop().expect("a blend ends once");
                    st.vals.push(g.finish());
                }
                kind::REPEAT => {
                    let (spacing, count, center) = self.repeat_params(n);
                    let (cells, m) = domain::repeat_cells(p, spacing, count, center);
                    st.pts.push(p);
                    p = cells[0];
                    st.reps.push(Repeat {
                        cells,
                        m: m as u32,
                        j: 0,
                        near: Nearest::new(S::leaf(&self.materials, ins.arg())),
                    });
                }
                kind::REPEAT_NEXT => {
                    let (d, s) = st.vals.pop().expect("a repetition's child has a value");
                    let r = st.reps.last_mut().expect("a repetition is open");
                    r.near.offer(d, r.j, s);
                    r.j += 1;
                    if r.j < r.m {
                        p = r.cells[r.j as usize];
                        pc = pc - 1 - ins.arg();
                    } else {
                        let r = st.reps.pop().expect("a repetition is open");
                        p = st.pts.pop().expect("a repetition pushed its point");
                        st.vals.push(r.near.finish());
                    }
                }
                _ => {
                    // kind::EMPTY
                    st.vals.push((f32::INFINITY, S::leaf(&self.materials, ins.arg())));
                }
            }
        }
    }

    /// Offers to `g` the children of the root union that can change its
    /// value at `p`, through its accelerator, with `far` (see
    /// [`Accels::query`](crate::accel::Accels::query)). The root must be a
    /// union of more than two children.
    pub fn root_union_query<S: Eval, G: Gather<S>>(&self, p: Vec3, far: f32, c: &mut Counters, g: &mut G) {
        let ins = self.program.code[0];
        assert_eq!(ins.kind(), kind::GROUP, "the root is a union of more than two children");
        let n = &self.nodes[ins.node as usize];
        let s = ins.arg() as usize;
        let spans = &self.program.spans[s..s + 2 + 2 * n.count as usize];
        let prog = Code {
            code: &self.program.code,
            spans: &self.program.spans,
        };
        S::with_stacks(|st| {
            st.vals.clear();
            let kids = SpanChildren {
                sdf: self,
                prog,
                node: n,
                spans: &spans[2..],
                p,
                st: RefCell::new(st),
                reentry: 1,
            };
            self.accels.query(n.accel, &kids, n.count, p, far, c, g);
        });
    }
}

impl CompiledSdf {
    /// A repetition node's spacing, copy counts (none when unbounded) and
    /// its child's box centre: what [`domain::repeat_cells`] takes.
    #[inline]
    pub(super) fn repeat_params(&self, n: &Node) -> (Vec3, Option<[u32; 3]>, Vec3) {
        let k = &n.params;
        let count = if k[3] > 0.0 || k[4] > 0.0 || k[5] > 0.0 {
            Some([k[3] as u32, k[4] as u32, k[5] as u32])
        } else {
            None
        };
        let child = self.links[n.first as usize];
        let center = self.nodes[child as usize].bounds().center();
        (Vec3::new(k[0], k[1], k[2]), count, center)
    }
}

/// What the tracer learns at a point ([`CompiledSdf::march_distance`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Step {
    /// The distance, or a lower bound of it in an empty cell.
    pub d: f32,
    /// In an empty cell, the distance along the ray to the cell's boundary
    /// (nothing before it can be hit); 0 elsewhere.
    pub exit: f32,
    /// How far past the boundary the next sample goes to land in the next cell.
    pub nudge: f32,
}

/// The distance along `dir` from `p`, inside `cell`, to the cell's boundary.
#[inline]
fn exit(cell: &Aabb, p: Vec3, dir: Vec3) -> f32 {
    let mut t = f32::INFINITY;
    for a in 0..3 {
        if dir[a] > 0.0 {
            t = t.min((cell.max[a] - p[a]) / dir[a]);
        } else if dir[a] < 0.0 {
            t = t.min((cell.min[a] - p[a]) / dir[a]);
        }
    }
    t.max(0.0)
}

/// A program's instructions and spans.
#[derive(Clone, Copy)]
struct Code<'a> {
    code: &'a [Instr],
    spans: &'a [u32],
}

/// The point `node` (transform, elongate, mirror, twist, bend) gives its child.
#[inline]
fn map_point(n: &Node, p: Vec3) -> Vec3 {
    let mut one = OnePoint(p);
    map_each(n, &mut one);
    one.0
}

/// The points a point map moves: one ([`map_point`]) or the lanes; like
/// [`shape::Points`], so that [`map_each`] is the one table of maps.
pub(super) trait Moves {
    /// Replaces each point by `f` of it.
    fn each(&mut self, f: impl Fn(Vec3) -> Vec3);
}

struct OnePoint(Vec3);

impl Moves for OnePoint {
    #[inline(always)]
    fn each(&mut self, f: impl Fn(Vec3) -> Vec3) {
        self.0 = f(self.0);
    }
}

/// Moves every point of `ps` as `node` (transform, elongate, mirror,
/// twist, bend) maps a point for its child.
#[inline(always)]
pub(super) fn map_each<M: Moves>(n: &Node, ps: &mut M) {
    let k = &n.params;
    match n.op {
        op::TRANSFORM if n.flags & flag::TRANSLATE != 0 => {
            let t = Vec3::new(k[4], k[5], k[6]);
            ps.each(|p| p - t)
        }
        op::TRANSFORM => {
            let inv = [k[0], k[1], k[2], k[3]];
            let (t, s) = (Vec3::new(k[4], k[5], k[6]), Vec3::new(k[7], k[8], k[9]));
            ps.each(|p| rotate(inv, p - t) / s)
        }
        op::ELONGATE => {
            let h = Vec3::new(k[0], k[1], k[2]);
            ps.each(|p| domain::elongate(p, h))
        }
        op::MIRROR => {
            let axes = [k[0] > 0.5, k[1] > 0.5, k[2] > 0.5];
            ps.each(|p| domain::mirror(p, axes))
        }
        _ => {
            // Twist and bend: evaluated at the point projected onto the
            // warp's cylinder, so the Lipschitz compensation holds.
            let axis = if n.op == op::TWIST { 1 } else { 2 };
            let twist = n.op == op::TWIST;
            ps.each(|p| {
                let (q, _) = domain::radial_clamp(p, axis, k[1]);
                if twist {
                    domain::twist(q, k[0])
                } else {
                    domain::bend(q, k[0])
                }
            })
        }
    }
}

/// A child's shading normal `v` in the frame of `node` at `p` (the point
/// the node maps): the inverse transpose of the map's Jacobian applied to
/// it, up to length; none through a twist or bend.
#[inline]
fn map_normal(n: &Node, p: Vec3, v: Vec3) -> Option<Vec3> {
    let k = &n.params;
    match n.op {
        op::TRANSFORM => {
            // local = R⁻¹(p - t) / s, so the normal is R (v / s).
            let inv = Quat::from_xyzw(k[0], k[1], k[2], k[3]);
            Some(inv.conjugate() * (v / Vec3::new(k[7], k[8], k[9])))
        }
        op::ELONGATE => {
            // p - clamp(p, -h, h): constant along an axis inside the core.
            let h = Vec3::new(k[0], k[1], k[2]);
            Some(Vec3::select(p.abs().cmpgt(h), v, Vec3::ZERO))
        }
        op::MIRROR => {
            let flip = |on: f32, x: f32| if on > 0.5 && x < 0.0 { -1.0 } else { 1.0 };
            Some(v * Vec3::new(flip(k[0], p.x), flip(k[1], p.y), flip(k[2], p.z)))
        }
        _ => None,
    }
}

/// The value of `node` at `p` from its child's value `d`.
#[inline]
pub(super) fn finish_point(n: &Node, p: Vec3, d: f32) -> f32 {
    let k = &n.params;
    match n.op {
        op::TRANSFORM => d * k[10],
        op::TWIST | op::BEND => {
            // Outside the cylinder, the radial gap is a bound too.
            let axis = if n.op == op::TWIST { 1 } else { 2 };
            let (_, outside) = domain::radial_clamp(p, axis, k[1]);
            let d = d / k[2];
            if outside > 0.0 {
                d.max(outside)
            } else {
                d
            }
        }
        _ => d,
    }
}

/// A child's value raised to its box distance when it is only a bound
/// (still a bound, and never below what the box promises, so every
/// accelerator can prune on boxes and agree with the naive loop).
#[inline]
pub(super) fn raise(child: &Node, p: Vec3, d: f32) -> f32 {
    if child.flags & flag::EXACT == 0 {
        raise_to_box(child, p, d)
    } else {
        d
    }
}

/// `d` raised to the box distance of `n` (`RAISE`): max(d, bd) where bd > 0.
#[inline]
fn raise_to_box(n: &Node, p: Vec3, d: f32) -> f32 {
    let bd = n.bounds().distance(p);
    if bd > 0.0 {
        d.max(bd)
    } else {
        d
    }
}

/// The children of one accelerated union at one point, as the accelerators
/// see them: each child is its span of the program.
struct SpanChildren<'a, 's, S> {
    sdf: &'a CompiledSdf,
    prog: Code<'a>,
    node: &'a Node,
    spans: &'a [u32],
    p: Vec3,
    st: RefCell<&'s mut Stacks<S>>,
    reentry: u32,
}

impl<S: Sample> Children<S> for SpanChildren<'_, '_, S> {
    #[inline]
    fn child_box(&self, j: u32) -> Aabb {
        let c = self.sdf.links[(self.node.first + j) as usize];
        self.sdf.nodes[c as usize].bounds()
    }
    #[inline]
    fn value(&self, j: u32, c: &mut Counters) -> (f32, S) {
        let mut st = self.st.borrow_mut();
        let (a, b) = (self.spans[2 * j as usize], self.spans[2 * j as usize + 1]);
        self.sdf.exec(self.prog, a, b, self.p, &mut **st, c, self.reentry);
        st.vals.pop().expect("a child leaves its value")
    }
}
