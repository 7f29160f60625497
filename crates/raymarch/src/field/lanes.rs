//! Several points through one program at once: the evaluator of
//! [`super::eval`] for distances only, with every value a lane of
//! [`LANES`] points. Each instruction is decoded once for all the lanes and
//! its arithmetic runs as a loop over them, which the compiler vectorises
//! where the formula allows: built twice, for AVX2 (chosen at run time
//! where the CPU has it) and for the default x86-64 target's SSE2. Each
//! lane does exactly the scalar evaluator's operations (no fused
//! multiply-add), so its value is the scalar value bit for bit.
//!
//! The points of one batch share a program: [`CompiledSdf::distances`]
//! sorts its points by the program they run (their cell's, or the full
//! one outside the grid) and hands each program [`LANES`] at a time to
//! [`CompiledSdf::run_lanes`]. A repetition runs its child once per cell for
//! every lane, as many times as the lane with the most cells needs (each
//! lane offers only its own cells). The full program runs point by point
//! when it holds an accelerated union.

// A lane loop reads several arrays at the same lane: indices say it best.
#![allow(clippy::needless_range_loop)]

use super::cells::Cells;
use super::eval::{finish_point, map_each, raise, Moves};
use super::CompiledSdf;
use crate::accel::{blend_pair, Blender, Counters, Gather, Nearest};
use crate::compile::program::{kind, Instr};
use crate::geom::Aabb;
use crate::op;
use crate::sdf::domain;
use crate::sdf::ops::{self, Blend};
use crate::sdf::shape::{self, Points};
use glam::Vec3;
use std::cell::RefCell;

/// Points evaluated together: two AVX2 registers a value, so that every
/// instruction runs two independent chains of operations (a fold of smooth
/// unions waits on each blend before the next). Sixteen rather than eight
/// (25 December, docs/performance.md): frames 14-27 % faster on forest:200,
/// csg:1000 and forest:1000 at 1280x720 on 2 threads, the cells' build
/// 5-14 % fewer instructions; the common scene on one thread unchanged.
pub const LANES: usize = 16;

/// A cell program longer than this (instructions) runs on lanes even for
/// one point: on `chain:1000`, where a fifth of the runs are a point alone
/// with a program of about 400 instructions, a frame takes about 10 % less
/// time so than through the scalar evaluator (docs/performance.md); short
/// programs gain nothing.
const LONG: usize = 64;

/// One value per lane.
pub(crate) type Lane = [f32; LANES];

/// One point per lane, one array per coordinate.
#[derive(Clone, Copy)]
struct Pts {
    x: Lane,
    y: Lane,
    z: Lane,
}

impl Pts {
    /// Lane `l` at `f(l)`.
    #[inline(always)]
    fn from_fn(f: impl Fn(usize) -> Vec3) -> Pts {
        let mut p = Pts {
            x: [0.0; LANES],
            y: [0.0; LANES],
            z: [0.0; LANES],
        };
        for l in 0..LANES {
            let q = f(l);
            (p.x[l], p.y[l], p.z[l]) = (q.x, q.y, q.z);
        }
        p
    }

    #[inline(always)]
    fn at(&self, l: usize) -> Vec3 {
        Vec3::new(self.x[l], self.y[l], self.z[l])
    }
}

impl Moves for Pts {
    #[inline(always)]
    fn each(&mut self, f: impl Fn(Vec3) -> Vec3) {
        for l in 0..LANES {
            let q = f(self.at(l));
            (self.x[l], self.y[l], self.z[l]) = (q.x, q.y, q.z);
        }
    }
}

/// The lanes' points and the values a primitive gives them.
struct Values<'a>(&'a Pts, Lane);

impl Points for Values<'_> {
    #[inline(always)]
    fn each(&mut self, f: impl Fn(Vec3) -> f32) {
        for l in 0..LANES {
            self.1[l] = f(self.0.at(l));
        }
    }
}

/// The stacks of one lane evaluation, kept per thread and reused.
#[derive(Default)]
struct LaneStacks {
    vals: Vec<Lane>,
    pts: Vec<Pts>,
    blends: Vec<[Blender<()>; LANES]>,
    reps: Vec<LaneRepeat>,
}

impl LaneStacks {
    const EMPTY: LaneStacks = LaneStacks {
        vals: Vec::new(),
        pts: Vec::new(),
        blends: Vec::new(),
        reps: Vec::new(),
    };
}

/// What [`CompiledSdf::distances`] reuses from call to call on a thread:
/// its keys (and their grouped copy), those of the points the full program
/// answers, and the lanes' stacks.
#[derive(Default)]
struct Scratch {
    keys: Vec<u64>,
    grouped: Vec<u64>,
    full: Vec<u64>,
    stacks: LaneStacks,
}

/// Most programs one call of [`CompiledSdf::distances`] groups its points
/// by counting ([`group_keys`]); with more it sorts them.
const GROUPS: usize = 32;

/// Orders `keys` (program << 32 | point) so that each program's points are
/// together, in increasing order, as sorting would (the programs in the
/// order they first appear): by counting, where the points run at most
/// [`GROUPS`] programs, the usual case (a block's rays and taps lie close
/// together), else by sorting. `out` is a buffer it swaps with `keys`.
fn group_keys(keys: &mut Vec<u64>, out: &mut Vec<u64>) {
    let mut ids = [0u32; GROUPS];
    let mut counts = [0u32; GROUPS];
    let (mut n, mut last) = (0, 0);
    for &k in keys.iter() {
        let id = (k >> 32) as u32;
        if n > 0 && ids[last] == id {
            counts[last] += 1;
            continue;
        }
        match ids[..n].iter().position(|&i| i == id) {
            Some(g) => last = g,
            None if n == GROUPS => {
                keys.sort_unstable();
                return;
            }
            None => {
                (ids[n], counts[n], last) = (id, 0, n);
                n += 1;
            }
        }
        counts[last] += 1;
    }
    if n <= 1 {
        return;
    }
    let mut at = [0u32; GROUPS];
    for g in 1..n {
        at[g] = at[g - 1] + counts[g - 1];
    }
    out.clear();
    out.resize(keys.len(), 0);
    last = 0;
    for &k in keys.iter() {
        let id = (k >> 32) as u32;
        if ids[last] != id {
            last = ids[..n].iter().position(|&i| i == id).expect("counted above");
        }
        out[at[last] as usize] = k;
        at[last] += 1;
    }
    std::mem::swap(keys, out);
}

/// A repetition in progress on every lane: each lane's cells and their
/// number, the cell being evaluated, the nearest so far.
struct LaneRepeat {
    cells: [[Vec3; 8]; LANES],
    m: [usize; LANES],
    j: usize,
    near: [Nearest<()>; LANES],
}

impl LaneRepeat {
    /// Each lane's point in the current cell (a lane past its last cell
    /// stays in it; its value is not offered).
    #[inline]
    fn point(&self, p: &mut Pts) {
        for l in 0..LANES {
            let q = self.cells[l][self.j.min(self.m[l] - 1)];
            (p.x[l], p.y[l], p.z[l]) = (q.x, q.y, q.z);
        }
    }
}

/// What [`CompiledSdf::run_lanes_traced`] tells after every instruction:
/// the next pc and the lanes' values on top of the stack (none when it is
/// empty). The cells' build records values with it; `()` costs nothing.
pub(crate) trait LaneTrace {
    /// Called after every instruction.
    fn after(&mut self, pc: u32, top: Option<&Lane>);
}

impl LaneTrace for () {
    #[inline(always)]
    fn after(&mut self, _: u32, _: Option<&Lane>) {}
}

thread_local! {
    static SCRATCH: RefCell<Scratch> = const {
        RefCell::new(Scratch {
            keys: Vec::new(),
            grouped: Vec::new(),
            full: Vec::new(),
            stacks: LaneStacks::EMPTY,
        })
    };
}

/// [`kind::RAISE`] on lanes: each value raised to its distance to `b`
/// where that is positive ([`Aabb::distance`]'s operations, in its order,
/// selected rather than branched so that the loop vectorises).
#[inline(always)]
fn raise_lanes(top: &mut Lane, p: &Pts, b: &Aabb) {
    for l in 0..LANES {
        let dx = (b.min.x - p.x[l]).max(p.x[l] - b.max.x).max(0.0);
        let dy = (b.min.y - p.y[l]).max(p.y[l] - b.max.y).max(0.0);
        let dz = (b.min.z - p.z[l]).max(p.z[l] - b.max.z).max(0.0);
        let bd = ((dx * dx) + (dy * dy) + (dz * dz)).sqrt();
        let raised = top[l].max(bd);
        top[l] = if bd > 0.0 { raised } else { top[l] };
    }
}

/// [`kind::SMOOTH2`] on lanes: `top` blended with `b`, bit for bit
/// [`blend_pair`] (and its [`ops::smin`]) at each lane, with both sides
/// computed and one selected so that the loop vectorises.
#[inline(always)]
fn smooth2_lanes(top: &mut Lane, b: &Lane, k: f32, blend: Blend) {
    if k <= 0.0 {
        for l in 0..LANES {
            top[l] = blend_pair((top[l], ()), (b[l], ()), k, blend, ()).0;
        }
        return;
    }
    let sk = blend.support() * k;
    let cubic = matches!(blend, Blend::Cubic);
    let inv = 1.0 / sk;
    for l in 0..LANES {
        let (a, b) = (top[l], b[l]);
        let (lo, hi) = if b < a { (b, a) } else { (a, b) };
        // |a − b| is |lo − hi| bit for bit, without waiting for the
        // select: a fold's chain runs through this line.
        let h = 1.0 - ((a - b).abs() * inv).min(1.0);
        let w = if cubic { h * h * h } else { h * h };
        let s = w * k;
        let smooth = if lo < hi { lo - s } else { hi - s };
        // Where lo is +∞, so is hi, h is 0 (the min takes 1 for NaN) and
        // this is lo: no select for it.
        top[l] = if hi < lo + sk { smooth } else { lo };
    }
}

/// Whether an instruction of `kind` folds the two values on top of the
/// stack into one: [`CompiledSdf::fold_lanes`]'s kinds.
#[inline(always)]
fn is_fold(kind: u32) -> bool {
    matches!(kind, kind::MIN | kind::SMOOTH2 | kind::SMOOTH2_RAISED)
}

/// Whether [`CompiledSdf::run_lanes`] can run `code`: no accelerated
/// union (whose accelerator walks one point). Every cell program qualifies
/// (they have no spans); the full program does when no union is large
/// enough for an accelerator.
pub fn lane_safe(code: &[Instr]) -> bool {
    !code.iter().any(|i| i.kind() == kind::GROUP)
}

impl CompiledSdf {
    /// Distances at `ps`, bit for bit [`CompiledSdf::distance`] at each.
    /// With cells, the points are grouped by the program they run (their
    /// cell's, or outside the grid the full one), and the points of one
    /// program run it together, [`LANES`] at a time: the more points in one
    /// call, the fuller the lanes.
    pub fn distances(&self, ps: &[Vec3], out: &mut [f32], c: &mut Counters) {
        assert_eq!(ps.len(), out.len(), "one value a point");
        let Some(cells) = self.grid() else {
            for (o, &p) in out.iter_mut().zip(ps) {
                *o = self.distance(p, c);
            }
            return;
        };
        SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.sorted_lanes(cells, ps, out, &mut s, c),
            Err(_) => self.sorted_lanes(cells, ps, out, &mut Scratch::default(), c),
        });
    }

    /// [`CompiledSdf::distances`] with `scratch`.
    fn sorted_lanes(&self, cells: &Cells, ps: &[Vec3], out: &mut [f32], scratch: &mut Scratch, c: &mut Counters) {
        let Scratch {
            keys,
            grouped,
            full,
            stacks,
        } = scratch;
        // (program << 32 | point): a cell's program, OUTSIDE for a point
        // outside the grid that the unbounded children alone may answer, or
        // FULL for the full program.
        const FULL: u64 = u32::MAX as u64;
        const OUTSIDE: u64 = FULL - 1;
        keys.clear();
        full.clear();
        let mut one = true;
        for (i, &p) in ps.iter().enumerate() {
            let id = match cells.program_at(p) {
                Some(id) => id as u64,
                None if cells.outside.is_empty() => FULL,
                None => OUTSIDE,
            };
            one &= keys.first().is_none_or(|&k| k >> 32 == id);
            keys.push(id << 32 | i as u64);
        }
        // Most calls (nine in ten on the common scene) have every point in
        // cells of one program: they run it on the points in order, with no
        // grouping.
        if one && keys.first().is_some_and(|&k| k >> 32 < OUTSIDE) {
            let code = cells.program((keys[0] >> 32) as u32);
            return self.run_groups(code, true, false, keys, ps, out, stacks, c);
        }
        group_keys(keys, grouped);
        for run in keys.chunk_by(|a, b| a >> 32 == b >> 32) {
            match run[0] >> 32 {
                FULL => full.extend_from_slice(run),
                OUTSIDE => {
                    self.run_groups(&cells.outside, cells.outside_lanes, false, run, ps, out, stacks, c);
                    // Where a finite child may reach below it, the full program decides.
                    full.extend(run.iter().filter(|&&k| {
                        let i = (k & u32::MAX as u64) as usize;
                        !cells.outside_answers(ps[i], out[i])
                    }));
                }
                id => self.run_groups(cells.program(id as u32), true, false, run, ps, out, stacks, c),
            }
        }
        self.run_groups(&self.program.code, cells.full_lanes, true, full, ps, out, stacks, c);
    }

    /// Runs `code` at the points of `keys` (their low 32 bits index `ps`),
    /// [`LANES`] at a time where it is `safe` on lanes, else one by one
    /// (`full`: the full program, with its accelerators).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn run_groups(
        &self,
        code: &[Instr],
        safe: bool,
        full: bool,
        keys: &[u64],
        ps: &[Vec3],
        out: &mut [f32],
        stacks: &mut LaneStacks,
        c: &mut Counters,
    ) {
        // A point alone runs on the scalar evaluator, unless its cell's
        // program is long (and safe on lanes).
        let scalar_alone = full || !safe || code.len() <= LONG;
        for group in keys.chunks(if safe { LANES } else { 1 }) {
            let at = |t: usize| (group[t.min(group.len() - 1)] & u32::MAX as u64) as usize;
            if group.len() == 1 && scalar_alone {
                let (i, p) = (at(0), ps[at(0)]);
                out[i] = if full {
                    self.run::<()>(&self.program, p, c).0
                } else {
                    self.run_code::<()>(code, p, c).0
                };
                continue;
            }
            // Idle lanes repeat the last point; their values are dropped.
            let p = Pts::from_fn(|l| ps[at(l)]);
            let v = self.exec_lanes(code, p, group.len() as u64, stacks, &mut (), c);
            for t in 0..group.len() {
                out[at(t)] = v[t];
            }
        }
    }

    /// Distances at `ps` (at most [`LANES`] points) through `code`, a
    /// program that [`lane_safe`] accepts: `out[i]` is bit for bit what
    /// [`CompiledSdf::run_code`] gives at `ps[i]`.
    pub fn run_lanes(&self, code: &[Instr], ps: &[Vec3], out: &mut [f32], c: &mut Counters) {
        self.run_lanes_traced(code, ps, out, &mut (), c);
    }

    /// [`CompiledSdf::run_lanes`], telling `trace` the values after every
    /// instruction (the cells' build records them).
    pub(crate) fn run_lanes_traced<T: LaneTrace>(
        &self,
        code: &[Instr],
        ps: &[Vec3],
        out: &mut [f32],
        trace: &mut T,
        c: &mut Counters,
    ) {
        let n = ps.len();
        assert!(n <= LANES && out.len() == n, "at most LANES points, one value each");
        if n == 0 {
            return;
        }
        // Idle lanes repeat the last point; their values are dropped.
        let p = Pts::from_fn(|l| ps[l.min(n - 1)]);
        let v = SCRATCH.with(|s| match s.try_borrow_mut() {
            Ok(mut s) => self.exec_lanes(code, p, n as u64, &mut s.stacks, trace, c),
            Err(_) => self.exec_lanes(code, p, n as u64, &mut LaneStacks::default(), trace, c),
        });
        out.copy_from_slice(&v[..n]);
    }

    /// Runs `code` at the lanes `p`, `n` of them real (for the counters):
    /// compiled for AVX2 where the CPU has it (8 lanes a register), else
    /// for the default target's SSE2. Both do the same IEEE operations
    /// (no fused multiply-add), so their values are the same bits.
    #[inline]
    fn exec_lanes<T: LaneTrace>(
        &self,
        code: &[Instr],
        p: Pts,
        n: u64,
        st: &mut LaneStacks,
        trace: &mut T,
        c: &mut Counters,
    ) -> Lane {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { self.exec_lanes_avx2(code, p, n, st, trace, c) };
        }
        self.exec_lanes_in(code, p, n, st, trace, c)
    }

    /// [`CompiledSdf::exec_lanes`] compiled with AVX2.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn exec_lanes_avx2<T: LaneTrace>(
        &self,
        code: &[Instr],
        p: Pts,
        n: u64,
        st: &mut LaneStacks,
        trace: &mut T,
        c: &mut Counters,
    ) -> Lane {
        self.exec_lanes_in(code, p, n, st, trace, c)
    }

    /// The body of [`CompiledSdf::exec_lanes`], inlined into each build.
    #[inline(always)]
    fn exec_lanes_in<T: LaneTrace>(
        &self,
        code: &[Instr],
        mut p: Pts,
        n: u64,
        st: &mut LaneStacks,
        trace: &mut T,
        c: &mut Counters,
    ) -> Lane {
        st.vals.clear();
        st.pts.clear();
        st.blends.clear();
        st.reps.clear();
        let mut pc = 0;
        while pc < code.len() {
            let ins = code[pc];
            pc += 1;
            let node = &self.nodes[ins.node as usize];
            let k = &node.params;
            match ins.kind() {
                kind::LEAF | kind::TRANSLATED => {
                    c.evals += n;
                    // A translated primitive: its leaf at the moved points
                    // (the points borrowed, not copied, for a leaf).
                    let moved;
                    let (node, k, q) = if ins.kind() == kind::TRANSLATED {
                        let leaf = &self.nodes[ins.node as usize + 1];
                        moved = Pts {
                            x: std::array::from_fn(|l| p.x[l] - k[4]),
                            y: std::array::from_fn(|l| p.y[l] - k[5]),
                            z: std::array::from_fn(|l| p.z[l] - k[6]),
                        };
                        (leaf, &leaf.params, &moved)
                    } else {
                        (node, k, &p)
                    };
                    let v = if node.op == op::MESH {
                        let mesh = &self.meshes[k[0] as usize];
                        // A mesh query is no arithmetic to vectorise: the
                        // idle lanes are not asked.
                        let mut v = [0.0; LANES];
                        for (l, v) in v.iter_mut().enumerate().take(n as usize) {
                            *v = mesh.distance(q.at(l));
                        }
                        v
                    } else {
                        let mut v = Values(q, [0.0; LANES]);
                        shape::eval_each(node.op, k, &mut v);
                        v.1
                    };
                    // A leaf that a fold takes at once (a union's next
                    // child) goes into the value below it, without a push
                    // and a pop: the same operations, one dispatch fewer.
                    match (code.get(pc), st.vals.last_mut()) {
                        (Some(&fold), Some(top)) if is_fold(fold.kind()) => {
                            trace.after(pc as u32, Some(&v));
                            pc += 1;
                            self.fold_lanes(fold, top, &v, &p);
                        }
                        _ => st.vals.push(v),
                    }
                }
                kind::PUSH => {
                    st.pts.push(p);
                    map_each(node, &mut p);
                }
                kind::POP => {
                    let q = st.pts.pop().expect("a POP follows its PUSH");
                    let top = st.vals.last_mut().expect("a POP follows a value");
                    if node.op == op::TRANSFORM {
                        // `finish_point`'s scale, matched once for the lanes.
                        top.iter_mut().for_each(|d| *d *= k[10]);
                    } else {
                        for l in 0..LANES {
                            top[l] = finish_point(node, q.at(l), top[l]);
                        }
                    }
                    p = q;
                }
                kind::POST => {
                    let child = &self.nodes[self.links[node.first as usize] as usize];
                    let top = st.vals.last_mut().expect("a POST follows a value");
                    let round = node.op == op::ROUND;
                    for l in 0..LANES {
                        let d = raise(child, p.at(l), top[l]);
                        top[l] = if round { d - k[0] } else { d.abs() - k[0] };
                    }
                }
                kind::RAISE => {
                    let top = st.vals.last_mut().expect("a RAISE follows a value");
                    raise_lanes(top, &p, &node.bounds());
                }
                kind::MIN | kind::SMOOTH2 | kind::SMOOTH2_RAISED => {
                    let b = st.vals.pop().expect("a fold has two values");
                    let top = st.vals.last_mut().expect("a fold has two values");
                    self.fold_lanes(ins, top, &b, &p);
                }
                kind::COMBINE => {
                    let e = st.vals.pop().expect("a fold has two values");
                    let top = st.vals.last_mut().expect("a fold has two values");
                    let (kk, blend) = (k[0], Blend::from_code(k[1]));
                    for l in 0..LANES {
                        let d = top[l];
                        top[l] = match node.op {
                            op::INTERSECT => ops::intersect(d, e[l]),
                            op::SUBTRACT => ops::intersect(d, -e[l]),
                            op::XOR => ops::xor(d, e[l]),
                            op::SMOOTH_INTERSECT => ops::smax(d, e[l], kk, blend),
                            _ => ops::smax(d, -e[l], kk, blend),
                        }
                        .0;
                    }
                }
                kind::BLEND => {
                    let blend = Blend::from_code(k[1]);
                    st.blends.push(std::array::from_fn(|_| Blender::new(k[0], blend, ())));
                }
                kind::OFFER => {
                    let d = st.vals.pop().expect("an OFFER follows a value");
                    let g = st.blends.last_mut().expect("an OFFER is inside a blend");
                    for l in 0..LANES {
                        g[l].offer(d[l], ins.arg(), ());
                    }
                }
                kind::BLEND_END => {
                    let g = st.blends.pop().expect("a blend ends once");
                    let mut v = [0.0; LANES];
                    for (v, g) in v.iter_mut().zip(g) {
                        *v = g.finish().0;
                    }
                    st.vals.push(v);
                }
                kind::REPEAT => {
                    let (spacing, count, center) = self.repeat_params(node);
                    let mut r = LaneRepeat {
                        cells: [[Vec3::ZERO; 8]; LANES],
                        m: [0; LANES],
                        j: 0,
                        near: std::array::from_fn(|_| Nearest::new(())),
                    };
                    for l in 0..LANES {
                        let (cells, m) = domain::repeat_cells(p.at(l), spacing, count, center);
                        (r.cells[l], r.m[l]) = (cells, m);
                    }
                    st.pts.push(p);
                    r.point(&mut p);
                    st.reps.push(r);
                }
                kind::REPEAT_NEXT => {
                    let d = st.vals.pop().expect("a repetition's child has a value");
                    let r = st.reps.last_mut().expect("a repetition is open");
                    for l in 0..LANES {
                        // A lane with fewer cells offers nothing more.
                        if r.j < r.m[l] {
                            r.near[l].offer(d[l], r.j as u32, ());
                        }
                    }
                    r.j += 1;
                    if r.m.iter().any(|&m| r.j < m) {
                        r.point(&mut p);
                        pc = pc - 1 - ins.arg() as usize;
                    } else {
                        let r = st.reps.pop().expect("a repetition is open");
                        p = st.pts.pop().expect("a repetition pushed its point");
                        let mut v = [0.0; LANES];
                        for (v, near) in v.iter_mut().zip(r.near) {
                            *v = near.finish().0;
                        }
                        st.vals.push(v);
                    }
                }
                kind::EMPTY => st.vals.push([f32::INFINITY; LANES]),
                _ => unreachable!("lane_safe programs have no accelerated union"),
            }
            trace.after(pc as u32, st.vals.last());
        }
        st.vals.pop().unwrap_or([f32::INFINITY; LANES])
    }

    /// A fold of two values on lanes ([`is_fold`]): `top` combined with
    /// `b`, the value above it.
    #[inline(always)]
    fn fold_lanes(&self, ins: Instr, top: &mut Lane, b: &Lane, p: &Pts) {
        let node = &self.nodes[ins.node as usize];
        match ins.kind() {
            // A select, which the compiler vectorises (the first of equal
            // values kept, as the scalar fold does).
            kind::MIN => {
                for l in 0..LANES {
                    top[l] = if b[l] < top[l] { b[l] } else { top[l] };
                }
            }
            kind => {
                smooth2_lanes(top, b, node.params[0], Blend::from_code(node.params[1]));
                if kind == kind::SMOOTH2_RAISED {
                    raise_lanes(top, p, &node.bounds());
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::accel::testing::Rng;

    /// Grouping gives what sorting gives, up to the order of the programs:
    /// the same keys, each program's points together and in increasing
    /// order, with few programs (counted) and with more than [`GROUPS`]
    /// (sorted), runs of one program and scattered ones.
    #[test]
    fn grouping_keeps_each_programs_points_in_order() {
        let mut r = Rng::new(7);
        let mut out = Vec::new();
        for programs in [1, 2, 5, GROUPS, GROUPS + 1, 200] {
            for len in [0, 1, 7, 64, 320] {
                let mut keys: Vec<u64> = Vec::with_capacity(len);
                let mut id = 0;
                for i in 0..len as u64 {
                    if r.chance(0.3) {
                        id = r.below(programs) as u64 + if r.chance(0.1) { u32::MAX as u64 - 1 } else { 0 };
                    }
                    keys.push(id << 32 | i);
                }
                let mut sorted = keys.clone();
                sorted.sort_unstable();
                group_keys(&mut keys, &mut out);
                let mut again = keys.clone();
                again.sort_unstable();
                assert_eq!(again, sorted, "a permutation ({programs} programs, {len} keys)");
                let runs: Vec<&[u64]> = keys.chunk_by(|a, b| a >> 32 == b >> 32).collect();
                let mut ids: Vec<u64> = runs.iter().map(|run| run[0] >> 32).collect();
                ids.sort_unstable();
                let n = ids.len();
                ids.dedup();
                assert_eq!(
                    ids.len(),
                    n,
                    "each program in one run ({programs} programs, {len} keys)"
                );
                assert!(runs.iter().all(|run| run.is_sorted()), "points in order");
            }
        }
    }
}
