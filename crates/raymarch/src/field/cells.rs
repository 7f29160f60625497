//! Cells: the scene's program pruned per region of space (Barbier, Sanchez
//! et al., "Lipschitz Pruning: Hierarchical Simplification of
//! Primitive-Based SDFs", Eurographics 2025; Keeter's interval tape
//! simplification, MPR 2020, is the other reference).
//!
//! A hierarchical grid covers the box of the scene's finite children: 4³
//! cells, each refined 4× per axis where surface can be, down to
//! `4^levels` per axis. For each cell, the parent's program runs at the
//! cell's centre `c`, recording every node's value; a child of a union,
//! smooth union, intersection or subtraction is dropped where it cannot win
//! or blend anywhere in the cell, |x − c| ≤ R (R the half-diagonal), because
//! its value stays within `L·R` of its value at `c` (L its Lipschitz bound),
//! plus a margin for f32 rounding. What is kept computes the full program's
//! value, bit for bit, everywhere in the cell. A cell no surface can enter
//! (|f(c)| > L·R) also keeps a lower bound of |f| with f's sign, which the
//! tracer may step by, or skip to the cell's exit ([`Cells::empty_steps`]).
//! A cell with surface is refined while its program evaluates more than
//! one primitive; an empty cell near the surface while its program stays
//! long ([`EMPTY_NEAR`]), since the tracer's steps towards the surface run
//! it; one far from the surface, in groups of 2×2×2 finest cells
//! ([`COARSE_FAR`]).
//!
//! Repetitions, twists and bends are kept as whole units (nothing inside
//! them is pruned); transforms, elongations, mirrors, rounds and onions are
//! looked through, with R mapped into their child's frame. Outside the grid
//! the full program runs.

use super::lanes::{Lane, LaneTrace, LANES};
use super::CompiledSdf;
use crate::accel::Counters;
use crate::compile::program::{self, kind, Instr, Item, Marks, Outline, NONE};
use crate::compile::CompiledTree;
use crate::geom::Aabb;
use crate::op;
use crate::sdf::Blend;
use glam::{UVec3, Vec3, Vec3A};
use rayon::prelude::*;
use std::collections::HashMap;
use std::hash::{BuildHasherDefault, Hasher};

/// A cell with no surface: `value` is `f32::to_bits` of a lower bound of |f|
/// in the cell, with f's sign, which the tracer may step by (or skip to the
/// cell's exit) when [`Cells::empty_steps`] is on; `tag >> 2` is the cell's
/// pruned program, which exact queries (normals, AO, shadows) run, and the
/// tracer too when the steps are off.
pub const EMPTY: u32 = 0;
/// A cell with a program: `value` indexes [`Cells::programs`].
pub const PROGRAM: u32 = 1;
/// A refined cell: `value` is the first entry of its block of 64.
pub const SPLIT: u32 = 2;
/// The low bits of [`CellEntry::tag`] that hold the kind.
pub const TAG_KIND: u32 = 3;

/// Default number of levels: 4³ refined ×4 a level to at most 64³ (a
/// fourth level, 256³, costs 5-10× the build time for a few per cent fewer
/// evaluations on the forest).
pub const LEVELS: u32 = 3;

/// A cell is refined while its program evaluates more primitives than this.
pub const SPLIT_LEAVES: usize = 1;

/// An empty cell within this many times its `L·R` of the surface is
/// refined while its program evaluates more than [`EMPTY_LEAVES`] and at
/// most [`EMPTY_MAX_LEAVES`] primitives: the tracer's steps towards the
/// surface run it. On `forest:200` (320×180) that cuts the evaluations by
/// 37 % for 0.3 MB. The upper limit keeps a chain of smooth unions, whose
/// cells stay long however small, from spending all its memory on it.
/// Raised from 128 to 1,024 (320×180, 2 threads): `forest:1000` takes 48 %
/// fewer evaluations (28.5 → 14.9 M; 15.9 → 12.7 MB), `forest:200` 11 %
/// (7.9 → 7.0 M), `chain:200` 21 % (32.0 → 25.3 M; 47 → 53 MB),
/// `chain:1000` 29 % (99.1 → 69.9 M) for 389 MB instead of 228 (256 gave
/// it 96.1 M for 292 MB, and `forest:1000` 25.2 M); the showcase,
/// `random:1000` and `csg:200` do not change.
pub const EMPTY_NEAR: f32 = 4.0;

/// See [`EMPTY_NEAR`].
pub const EMPTY_LEAVES: usize = 4;

/// See [`EMPTY_NEAR`].
pub const EMPTY_MAX_LEAVES: usize = 1024;

/// An empty cell beyond this many times its `L·R` from the surface, whose
/// children are the finest cells, is split in 2×2×2 groups of them, each
/// group pruned once (its program and bound in its eight entries): a ray
/// crosses such a cell in a step or two, so the eight times fewer prunes
/// cost few evaluations. Measured at 1280×720, 2 threads (25 December):
/// builds of csg:1000 163 → 125 ms, forest:1000 221 → 157 ms, chain:200 237
/// → 145 ms, forest:200 61 → 53 ms, for 0-2.5 % more evaluations (forest:200
/// 102.6 → 104.9 M, chain:200 342.1 → 350.6 M, chain:1000 816.9 → 830.2 M,
/// csg:1000 and forest:1000 unchanged); at 1 instead of 2, chain:200 361.0
/// M and forest:200 113.8 M.
pub const COARSE_FAR: f32 = 2.0;

/// Scenes with more primitives than this get no grid: every point runs the
/// full program with its BVH. Measured (release, 2 threads, 640×360): at
/// `random:10000` the grid takes 1.2 s and 47 MB to build for a frame 23 %
/// faster than the BVH's; at 30,000 the frame is 55 % slower than the BVH's.
pub const MAX_GRID_LEAVES: usize = 10_000;

/// One bit a lane: the lanes of a batch of a split's children that keep an
/// item ([`KeptLanes`]).
type Mask = u16;
const _: () = assert!(LANES <= Mask::BITS as usize, "a bit for every lane");

/// Relative margin for f32 rounding in the pruning tests.
pub const MARGIN: f32 = 1e-4;

/// [`Cells::materials`]: the program's primitives have several materials.
pub const MIXED: u32 = u32::MAX;

/// One cell of the grid: a tag ([`EMPTY`], [`PROGRAM`], [`SPLIT`]) and its
/// value. 8 bytes; the GPU reads the same records.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, bytemuck::Pod, bytemuck::Zeroable)]
pub struct CellEntry {
    /// What the cell holds.
    pub tag: u32,
    /// Its bound, program or block.
    pub value: u32,
}

/// The pruned programs of a scene, per cell of a hierarchical grid.
#[derive(Clone, Debug, Default)]
pub struct Cells {
    /// The grid's minimum corner.
    pub origin: Vec3,
    /// The grid's extent.
    pub size: Vec3,
    /// Finest cells per unit length along each axis: `4^levels / size`.
    pub per_unit: Vec3,
    /// Levels: the finest grid has `4^levels` cells per axis.
    pub levels: u32,
    /// Blocks of 64 entries (4×4×4, x fastest, then y, then z); block 0 is level 0.
    pub entries: Vec<CellEntry>,
    /// Every cell program, concatenated (identical programs are stored once).
    pub code: Vec<Instr>,
    /// `(start, len)` of each program in [`Cells::code`].
    pub programs: Vec<[u32; 2]>,
    /// Each program's one material, where all its primitives have the same
    /// and none is a smooth mesh (else [`MIXED`]): the material of every
    /// point the program answers, blended or not, as [`Cells::material`] says.
    pub materials: Vec<u32>,
    /// Whether an empty cell answers the tracer with its bound (true) or
    /// runs its program (false, the default: every value is then the full
    /// program's and the image is byte-identical to the naive one). With the
    /// bound, the tracer takes other steps, and a ray that passes within the
    /// footprint of a surface without crossing it may stop elsewhere: on the
    /// showcase at 320×180 that costs PSNR 36.5 dB against naive.
    pub empty_steps: bool,
    /// Whether the full program, which runs outside the grid, runs on
    /// lanes (no repetition, no accelerated union).
    pub full_lanes: bool,
    /// Whether [`Cells::outside`] runs on lanes.
    pub outside_lanes: bool,
    /// The program of the root's unbounded children alone (a root union
    /// with a ground plane), for points outside the grid: where its value
    /// plus [`Cells::outside_reach`] stays below the distance to the grid,
    /// no finite child can change the value (each is at least its box
    /// distance away). Empty when the root is not such a union.
    pub outside: Vec<Instr>,
    /// The root smooth union's blend reach (0 for a hard union).
    pub outside_reach: f32,
    /// The box of the root's finite children (every one of them is at least
    /// its distance away): what [`Cells::outside`] is tested against.
    pub finite: Aabb,
    /// The program of every finest cell (x fastest, then y, then z) where
    /// the grid has at most [`FINEST_LEVELS`] levels and at most 65,536
    /// programs, else empty: what [`Cells::program_at`] reads in one load
    /// instead of walking the levels (the CPU's lookup; the GPU walks
    /// [`Cells::entries`]). Two bytes a cell keep 64³ cells in half a MiB,
    /// a second-level cache's size: the common scene's frame took 2.3 %
    /// less than with four (and 1.2 % more with one byte where its programs
    /// fit, after a branch on the width).
    pub finest: Vec<u16>,
    /// What the build did.
    pub stats: CellStats,
}

/// Grids of at most this many levels keep [`Cells::finest`] (64³ cells,
/// 512 KiB).
pub const FINEST_LEVELS: u32 = 3;

/// Figures of one build.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct CellStats {
    /// Wall time of the build, seconds.
    pub seconds: f64,
    /// Leaf cells with a program.
    pub program_cells: u64,
    /// Leaf cells with no surface.
    pub empty_cells: u64,
    /// Distinct programs.
    pub programs: u64,
    /// Mean leaf instructions (primitive evaluations) of a program cell.
    pub mean_leaves: f64,
    /// Leaves of the full program.
    pub full_leaves: u64,
    /// Bytes of the grid, the programs and their table.
    pub bytes: u64,
}

/// What a point's cell holds.
pub enum Lookup<'a> {
    /// Outside the grid: run the full program.
    Outside,
    /// A cell with no surface: a lower bound of |f| with f's sign, the
    /// cell's box, and the program exact queries run in it.
    Empty(f32, Aabb, &'a [Instr]),
    /// The cell's program.
    Program(&'a [Instr]),
}

impl Cells {
    /// The cell of `p`.
    #[inline]
    pub fn lookup(&self, p: Vec3) -> Lookup<'_> {
        match self.leaf(p) {
            None => Lookup::Outside,
            Some((e, l, u)) if e.tag & TAG_KIND == EMPTY => {
                let cell = self.size / (1u32 << (2 * (l + 1))) as f32;
                let min = self.origin + (u >> (2 * (self.levels - 1 - l))).as_vec3() * cell;
                let b = Aabb::new(min, min + cell);
                Lookup::Empty(f32::from_bits(e.value), b, self.program(e.tag >> 2))
            }
            Some((e, _, _)) => Lookup::Program(self.program(e.value)),
        }
    }

    /// The program that answers exact queries at `p` (a program cell's, or
    /// the one an empty cell keeps), or `None` outside the grid: what
    /// [`Cells::lookup`] finds, without an empty cell's bound and box.
    #[inline]
    pub fn code_at(&self, p: Vec3) -> Option<&[Instr]> {
        self.program_at(p).map(|id| self.program(id))
    }

    /// The index of [`Cells::code_at`]'s program.
    #[inline(always)]
    pub fn program_at(&self, p: Vec3) -> Option<u32> {
        if !self.finest.is_empty() {
            let u = self.finest_cell(p)?;
            let s = 2 * self.levels;
            return Some(self.finest[(u.x | u.y << s | u.z << (2 * s)) as usize] as u32);
        }
        self.leaf(p).map(|(e, _, _)| program_of(e))
    }

    /// The finest cell coordinates of `p`, or `None` outside the grid.
    #[inline(always)]
    fn finest_cell(&self, p: Vec3) -> Option<UVec3> {
        let n = (1i32 << (2 * self.levels)) as f32;
        // The same operations as on Vec3, three lanes of one register.
        let f = (Vec3A::from(p) - Vec3A::from(self.origin)) * Vec3A::from(self.per_unit);
        // Every comparison is false for NaN.
        if !(f.cmpge(Vec3A::ZERO) & f.cmplt(Vec3A::splat(n))).all() {
            return None;
        }
        // SAFETY: each coordinate is in [0, n), n at most 4^5 (the build
        // clamps the levels to 5): it truncates
        // to a u32 below n (`as` would also check for NaN and saturate,
        // a fifth of the lookup's instructions).
        Some(unsafe { UVec3::new(f.x.to_int_unchecked(), f.y.to_int_unchecked(), f.z.to_int_unchecked()) })
    }

    /// Fills [`Cells::finest`] from the levels' entries, a z-layer of
    /// level 0's cells (one contiguous quarter of the table) a task.
    fn fill_finest(&mut self) {
        let n = 1usize << (2 * self.levels);
        let mut finest = vec![0u16; n * n * n];
        let layer = n / 4;
        finest.par_chunks_mut(n * n * layer).enumerate().for_each(|(z, slab)| {
            // (entry, its level, its first finest cell, z relative to the slab)
            let mut todo: Vec<(CellEntry, u32, UVec3)> = (0..16u32)
                .map(|i| {
                    let at = UVec3::new(i & 3, i >> 2, 0) * layer as u32;
                    (self.entries[(i + 16 * z as u32) as usize], 0, at)
                })
                .collect();
            while let Some((e, l, at)) = todo.pop() {
                let side = 1u32 << (2 * (self.levels - 1 - l));
                if e.tag & TAG_KIND == SPLIT {
                    let block = e.value as usize;
                    let quarter = side / 4;
                    todo.extend((0..64u32).map(|i| {
                        let at = at + UVec3::new(i & 3, (i >> 2) & 3, i >> 4) * quarter;
                        (self.entries[block + i as usize], l + 1, at)
                    }));
                    continue;
                }
                let id = program_of(e) as u16;
                for z in at.z..at.z + side {
                    for y in at.y..at.y + side {
                        let row = (z as usize * n + y as usize) * n;
                        slab[row + at.x as usize..row + (at.x + side) as usize].fill(id);
                    }
                }
            }
        });
        self.finest = finest;
    }

    /// The leaf entry of `p`'s cell, its level and `p`'s finest cell
    /// coordinates, or `None` outside the grid.
    #[inline(always)]
    fn leaf(&self, p: Vec3) -> Option<(CellEntry, u32, UVec3)> {
        self.leaf_index(p).map(|(i, l, u)| (self.entries[i], l, u))
    }

    /// [`Cells::leaf`], with the leaf's index in [`Cells::entries`].
    #[inline(always)]
    fn leaf_index(&self, p: Vec3) -> Option<(usize, u32, UVec3)> {
        let u = self.finest_cell(p)?;
        let mut block = 0usize;
        for l in 0..self.levels {
            let s = 2 * (self.levels - 1 - l);
            let i = block + (((u.x >> s) & 3) + 4 * ((u.y >> s) & 3) + 16 * ((u.z >> s) & 3)) as usize;
            if self.entries[i].tag & TAG_KIND != SPLIT {
                return Some((i, l, u));
            }
            block = self.entries[i].value as usize;
        }
        None
    }

    /// Whether `v`, the unbounded children's value at `p` outside the grid
    /// ([`Cells::outside`]), is the full program's: no finite child can
    /// reach below it.
    #[inline]
    pub fn outside_answers(&self, p: Vec3, v: f32) -> bool {
        let gap = self.finite.distance(p);
        let margin = MARGIN * (gap + v.abs()) + 1e-6 * self.size.length();
        v + self.outside_reach < gap - margin
    }

    /// Program `i`'s one material ([`Cells::materials`]), if it has one.
    #[inline]
    pub fn material(&self, i: u32) -> Option<u32> {
        Some(self.materials[i as usize]).filter(|&m| m != MIXED)
    }

    /// Program `i`'s instructions.
    #[inline]
    pub fn program(&self, i: u32) -> &[Instr] {
        let [a, len] = self.programs[i as usize];
        &self.code[a as usize..(a + len) as usize]
    }

    /// Builds the cells of `sdf` with `levels` levels (1 to 5).
    pub fn build(sdf: &CompiledSdf, levels: u32) -> Cells {
        let start = std::time::Instant::now();
        let levels = levels.clamp(1, 5);
        let tree = &sdf.tree;
        let (Some(finite), Some((leaves_box, bulge, _))) = (finite_extent(tree), leaf_box(tree)) else {
            return Cells {
                levels: 0,
                ..Cells::default()
            };
        };
        // The grid: the primitives' box, cut to the finite children's (a
        // subtracted primitive's box may reach far beyond the surface), with
        // room for the blends and for what lies just around the objects (a
        // ground beneath them).
        let leaves_box = match finite_box(tree).map_or(leaves_box, |f| leaves_box.intersect(f)) {
            b if b.is_empty() => leaves_box,
            b => b,
        };
        let bounds = leaves_box.inflate(bulge + 0.1 * (leaves_box.max - leaves_box.min).max_element());
        // Cubic cells are not needed; a little growth keeps the surface off
        // the grid's faces.
        let grow = (bounds.max - bounds.min).max_element() * 1e-3 + 1e-4;
        let (origin, size) = (bounds.min - grow, bounds.max - bounds.min + Vec3::splat(2.0 * grow));
        let outline = Outline::full(tree);
        let (outside, outside_reach) = outside_program(sdf, &outline);
        let mut marks = Marks::default();
        let prog = program::emit(tree, &outline, false, Some(&mut marks));
        let full_leaves = leaves(&prog.code) as u64;
        if full_leaves > MAX_GRID_LEAVES as u64 {
            // A large flat union: the grid would cost seconds and hundreds
            // of megabytes for slower steps than the BVH's (docs/performance.md);
            // every point runs the full program, with its BVH.
            return Cells {
                levels: 0,
                stats: CellStats {
                    seconds: start.elapsed().as_secs_f64(),
                    full_leaves,
                    ..CellStats::default()
                },
                ..Cells::default()
            };
        }
        let root = Part::new(sdf, outline, prog.code, marks);
        let ctx = Ctx {
            sdf,
            lip: tree.lipschitz().max(1e-6),
            scale: size.length(),
            levels,
        };
        // The grid is split like a cell: its 64 level-0 cells' centres run
        // the full program together, then one task per cell builds its
        // subtree and numbers its programs, in parallel.
        let (mut vals, mut roots, mut lists) = (Vec::new(), [0.0f32; 64], RootLists::default());
        let listed = ctx.run_children(&root, (origin, size), 4, &mut vals, &mut roots, &mut lists);
        let tops: Vec<Local> = (0..64u32)
            .into_par_iter()
            .map_init(Scratch::default, |scratch, i| {
                let cell = child_box(origin, size, 4, i);
                let at = child_at(&root, &vals, &roots, listed.then_some(&lists), i as usize);
                let top = ctx.build_cell(
                    &root,
                    cell,
                    0,
                    at,
                    (&mut Vec::new(), &mut KeptLanes::default()),
                    scratch,
                );
                Local::take(top, scratch)
            })
            .collect();
        let mut out = Cells {
            origin,
            size,
            per_unit: (1u32 << (2 * levels)) as f32 / size,
            levels,
            entries: vec![CellEntry::default(); 64],
            empty_steps: false,
            outside,
            outside_reach,
            finite,
            ..Cells::default()
        };
        let leaves_sum = merge(&tops, &mut out);
        out.full_lanes = super::lanes::lane_safe(&sdf.program.code);
        out.outside_lanes = super::lanes::lane_safe(&out.outside);
        out.stats.programs = out.programs.len() as u64;
        out.stats.full_leaves = full_leaves;
        out.stats.mean_leaves = leaves_sum as f64 / out.stats.program_cells.max(1) as f64;
        if levels <= FINEST_LEVELS && out.programs.len() <= 1 << 16 {
            out.fill_finest();
        }
        out.stats.bytes =
            (out.entries.len() * 8 + out.code.len() * 8 + out.programs.len() * 12 + out.finest.len() * 2) as u64;
        out.stats.seconds = start.elapsed().as_secs_f64();
        out
    }
}

/// Shards of [`merge`]'s search for identical programs, by hash.
const SHARDS: u64 = 16;

/// Places the tasks' blocks one after another in `out.entries` (after
/// level 0's 64) and their programs in `out.code`, numbered across the grid
/// with identical ones stored once; returns the program cells' primitive
/// evaluations. Each program's first identical one, in task order, is
/// searched for in parallel, a shard of hashes a thread (only programs
/// whose hashes agree are compared); then the numbering runs in task order,
/// as a serial merge's would, and each task's blocks and programs are
/// copied into place in parallel.
fn merge(tops: &[Local], out: &mut Cells) -> u64 {
    const NEW: u64 = u64::MAX;
    let at = |t: usize, i: u32| (t as u64) << 32 | i as u64;
    let code = |a: u64| tops[(a >> 32) as usize].arena.code(a as u32);
    let shard = |hash: u64| hash >> (64 - SHARDS.trailing_zeros());
    // (program, its first identical one) for every program that repeats one.
    let repeats: Vec<(u64, u64)> = (0..SHARDS)
        .into_par_iter()
        .flat_map_iter(|s| {
            let mut by_hash = ByHash::default();
            let mut seen: Vec<u64> = Vec::new();
            let mut repeats = Vec::new();
            for (t, top) in tops.iter().enumerate() {
                for (i, p) in top.arena.progs.iter().enumerate() {
                    if shard(p.hash) != s {
                        continue;
                    }
                    let here = at(t, i as u32);
                    match by_hash.find(p.hash, |j| code(seen[j as usize]) == code(here)) {
                        Some(j) => repeats.push((here, seen[j as usize])),
                        None => {
                            by_hash.add(p.hash, seen.len() as u32);
                            seen.push(here);
                        }
                    }
                }
            }
            repeats
        })
        .collect();
    let mut ids: Vec<Vec<u64>> = tops.iter().map(|t| vec![NEW; t.arena.progs.len()]).collect();
    for &(here, first) in &repeats {
        ids[(here >> 32) as usize][here as u32 as usize] = first;
    }
    // Numbered in task order; each task's new programs follow each other.
    let mut code_len = 0usize;
    let mut spans = Vec::with_capacity(tops.len());
    for (t, top) in tops.iter().enumerate() {
        let (start, first_new) = (code_len, out.programs.len() as u64);
        for (i, p) in top.arena.progs.iter().enumerate() {
            let first = ids[t][i];
            ids[t][i] = if first == NEW {
                let g = out.programs.len() as u64;
                out.programs.push([code_len as u32, p.len]);
                out.materials.push(p.material);
                code_len += p.len as usize;
                g
            } else {
                ids[(first >> 32) as usize][first as u32 as usize]
            };
        }
        spans.push((code_len - start, first_new));
    }
    // Zeroed pages, not filled: their first touch is the parallel copy's.
    out.code = bytemuck::zeroed_vec(code_len);
    let blocks: usize = tops.iter().map(|t| t.entries.len()).sum();
    out.entries = bytemuck::zeroed_vec(64 + blocks);
    let (roots, mut rest_entries) = out.entries.split_at_mut(64);
    let mut rest_code = &mut out.code[..];
    let mut work = Vec::with_capacity(tops.len());
    let mut offset = 64u32;
    for (t, top) in tops.iter().enumerate() {
        let (e, r) = std::mem::take(&mut rest_entries).split_at_mut(top.entries.len());
        let (c, rc) = std::mem::take(&mut rest_code).split_at_mut(spans[t].0);
        (rest_entries, rest_code) = (r, rc);
        work.push((t, offset, spans[t].1, e, c));
        offset += top.entries.len() as u32;
    }
    let global = |ids: &[u64], offset: u32, e: CellEntry| match e.tag & TAG_KIND {
        SPLIT => CellEntry {
            value: e.value + offset,
            ..e
        },
        PROGRAM => CellEntry {
            value: ids[e.value as usize] as u32,
            ..e
        },
        _ => CellEntry {
            tag: EMPTY | (ids[(e.tag >> 2) as usize] as u32) << 2,
            ..e
        },
    };
    for (t, top) in tops.iter().enumerate() {
        let offset = work[t].1;
        roots[t] = global(&ids[t], offset, top.root);
    }
    let ids = &ids;
    // A task's new programs: numbered from its first new one (a task
    // repeats none of its own, [`Arena::add`]).
    work.into_par_iter()
        .for_each(|(t, offset, first_new, entries, mut code)| {
            let top = &tops[t];
            for (e, &b) in entries.iter_mut().zip(&top.entries) {
                *e = global(&ids[t], offset, b);
            }
            for (i, p) in top.arena.progs.iter().enumerate() {
                if ids[t][i] >= first_new {
                    let (c, r) = std::mem::take(&mut code).split_at_mut(p.len as usize);
                    c.copy_from_slice(top.arena.code(i as u32));
                    code = r;
                }
            }
        });
    out.stats.empty_cells += tops.iter().map(|t| t.empty_cells).sum::<u64>();
    out.stats.program_cells += tops.iter().map(|t| t.program_cells).sum::<u64>();
    tops.iter().map(|t| t.leaves_sum).sum()
}

/// The program a leaf entry answers with: a program cell's, or the one an
/// empty cell keeps.
#[inline]
fn program_of(e: CellEntry) -> u32 {
    if e.tag & TAG_KIND == EMPTY {
        e.tag >> 2
    } else {
        e.value
    }
}

/// The material of every primitive of `code` (and of its empty values),
/// or [`MIXED`] where they differ or one is a smooth mesh (whose shading
/// normal depends on the point). A blend of one material with itself is
/// that material exactly ([`crate::material::Material::mix`]), so it is the
/// material wherever `code` runs.
pub(crate) fn one_material(sdf: &CompiledSdf, code: &[Instr]) -> u32 {
    let mut one = None;
    for ins in code
        .iter()
        .filter(|i| kind::is_leaf(i.kind()) || i.kind() == kind::EMPTY)
    {
        let n = &sdf.nodes[ins.node as usize];
        let smooth_mesh = ins.kind() == kind::LEAF && n.op == op::MESH && n.params[1] > 0.5;
        if smooth_mesh || one.is_some_and(|m| m != ins.arg()) {
            return MIXED;
        }
        one = Some(ins.arg());
    }
    one.unwrap_or(MIXED)
}

/// The root union restricted to its unbounded children, and its reach.
fn outside_program(sdf: &CompiledSdf, full: &Outline) -> (Vec<Instr>, f32) {
    let root = &sdf.nodes[full.items[0].node as usize];
    if !matches!(root.op, op::UNION | op::SMOOTH_UNION) {
        return (Vec::new(), 0.0);
    }
    let unbounded: Vec<u32> = full
        .children(0)
        .iter()
        .copied()
        .filter(|&c| !sdf.nodes[full.items[c as usize].node as usize].bounds().is_finite())
        .collect();
    if unbounded.is_empty() || unbounded.len() == full.items[0].count as usize {
        return (Vec::new(), 0.0);
    }
    // The root with those children, and everything beneath them.
    let mut k = Kept::default();
    k.order.push(0);
    k.counts.push(unbounded.len() as u32);
    k.order.extend(unbounded);
    let mut head = 1;
    while head < k.order.len() {
        let kids = full.children(k.order[head]);
        k.counts.push(kids.len() as u32);
        k.order.extend_from_slice(kids);
        head += 1;
    }
    let mut o = Outline::default();
    k.lay_out(sdf, full, (&mut Vec::new(), &mut Vec::new()), &mut o);
    let reach = if root.op == op::SMOOTH_UNION {
        Blend::from_code(root.params[1]).support() * root.params[0]
    } else {
        0.0
    };
    (program::emit(&sdf.tree, &o, false, None).code, reach)
}

/// The world-space boxes of the primitives and of the transformed and warped
/// subtrees, found through the booleans (whose own boxes grow with every
/// smooth blend above them: a chain of 1,000 smooth unions has a box many
/// times the size of its spheres'); the most any chain of blends moves the
/// surface out of them (`(support + 1)·k`: a smooth minimum is never more
/// than its reach plus k below the smallest of what it blends, however deep
/// the chain, since past the reach it is the plain minimum); and whether
/// every one of those subtrees is exact (its value then at least its box
/// distance).
fn leaf_box(tree: &CompiledTree) -> Option<(Aabb, f32, bool)> {
    let mut out: Option<Aabb> = None;
    let (mut bulge, mut exact) = (0.0f32, true);
    let mut stack = vec![tree.root];
    while let Some(i) = stack.pop() {
        let n = &tree.nodes[i as usize];
        if matches!(n.op, op::SMOOTH_UNION | op::SMOOTH_INTERSECT | op::SMOOTH_SUBTRACT) {
            bulge = bulge.max((Blend::from_code(n.params[1]).support() + 1.0) * n.params[0]);
        }
        let through = program::prunable(n.op) || n.op == op::XOR;
        if through && n.count > 0 {
            stack.extend_from_slice(tree.children(n));
            continue;
        }
        let b = n.bounds();
        if b.is_finite() && !b.is_empty() {
            exact &= n.flags & crate::compile::flag::EXACT != 0;
            out = Some(out.map_or(b, |o| o.union(b)));
        }
    }
    out.map(|b| (b, bulge, exact))
}

/// A box that every finite child of the root is at least its distance
/// away from (the root's finite children's values are never below their
/// distance to it): the primitives' box grown by the blends where every
/// subtree is exact ([`leaf_box`]), else the children's own boxes
/// ([`finite_box`]: a union raises a child that is only a bound to its
/// box distance). What the outside shortcut and the march's
/// [`crate::render::march::Approach`] test against.
pub(crate) fn finite_extent(tree: &CompiledTree) -> Option<Aabb> {
    let finite = finite_box(tree)?;
    Some(match leaf_box(tree) {
        Some((leaves_box, bulge, true)) => leaves_box.inflate(bulge),
        _ => finite,
    })
}

/// The box of the scene's finite children: the root's box, or for a root
/// union holding unbounded children (a ground plane), the box of the others.
fn finite_box(tree: &CompiledTree) -> Option<Aabb> {
    let b = tree.bounds();
    if b.is_finite() {
        return Some(b);
    }
    let n = tree.root_node();
    if !matches!(n.op, op::UNION | op::SMOOTH_UNION) {
        return None;
    }
    let mut out: Option<Aabb> = None;
    for &c in tree.children(n) {
        let cb = tree.nodes[c as usize].bounds();
        if cb.is_finite() {
            out = Some(match out {
                Some(o) => o.union(cb),
                None => cb,
            });
        }
    }
    out
}

/// The primitive evaluations (leaf instructions) of a program.
pub(crate) fn leaves(code: &[Instr]) -> usize {
    code.iter().filter(|i| kind::is_leaf(i.kind())).count()
}

/// A cell's pruned tree, its program, where each item's value ends, and
/// what the pruning needs of each item's node ([`Plan`]).
struct Part {
    outline: Outline,
    code: Vec<Instr>,
    marks: Marks,
    plan: Vec<Plan>,
    /// What the caps ([`prune`]) read of every item, where an operator
    /// below the root has children to prune (else empty: no cap matters).
    caps: Vec<Capping>,
    /// Where the root is a hard union of several children and nothing
    /// below it prunes (a flat union): each child's code, a range of
    /// [`Part::code`], and its primitive evaluations, by item ([`Part::splice`]).
    snips: Vec<(std::ops::Range<usize>, usize)>,
}

impl Part {
    fn new(sdf: &CompiledSdf, outline: Outline, code: Vec<Instr>, mut marks: Marks) -> Part {
        let plan = plan(sdf, &outline);
        let flat = !plan.iter().skip(1).any(|p| p.op != 0);
        let caps = if flat {
            Vec::new()
        } else {
            capping(sdf, &outline, &plan)
        };
        let kids = outline.children(0);
        let mut snips = Vec::new();
        if flat && plan[0].op == op::UNION {
            // The program is each child's code, a MIN after every child
            // but the first, then the root's raise; a child's code ends
            // where its value does (its mark).
            let mut end = vec![usize::MAX; outline.items.len()];
            for &(pc, item) in &marks.at {
                end[item as usize] = pc as usize;
            }
            snips.resize(outline.items.len(), (0..0, 0));
            let mut start = 0;
            for (j, &c) in kids.iter().enumerate() {
                let range = start..end[c as usize];
                snips[c as usize] = (range.clone(), leaves(&code[range]));
                start = end[c as usize] + usize::from(j > 0);
            }
        }
        if flat && !kids.is_empty() {
            // Only the root's test reads the values (of its children,
            // numbered together): the split records those alone.
            let first = first_child(kids);
            let last = first + kids.len() as u32;
            marks.at.retain(|&(_, item)| (first..last).contains(&item));
        }
        Part {
            outline,
            code,
            marks,
            plan,
            caps,
            snips,
        }
    }

    /// The program of this flat union's children `kept` (items, two or
    /// more), into `code`, and its primitive evaluations: what emitting its
    /// pruned outline gives (the children's code, each but the first
    /// followed by a MIN, then the root's raise), spliced from the part's.
    fn splice(&self, kept: &[u32], code: &mut Vec<Instr>) -> usize {
        let root = self.outline.items[0];
        code.clear();
        let mut n = 0;
        for (j, &c) in kept.iter().enumerate() {
            let (range, leaves) = &self.snips[c as usize];
            code.extend_from_slice(&self.code[range.clone()]);
            if j > 0 {
                code.push(Instr::new(kind::MIN, 0, root.node));
            }
            n += leaves;
        }
        if root.raise != NONE {
            code.push(Instr::new(kind::RAISE, 0, root.raise));
        }
        n
    }
}

/// Whether each item of `outline` sees the scene's point (no point map
/// above it), into `world`.
fn world_frames(sdf: &CompiledSdf, outline: &Outline, world: &mut Vec<bool>) {
    world.clear();
    world.resize(outline.items.len(), false);
    if let Some(w) = world.first_mut() {
        *w = true;
    }
    for (i, it) in outline.items.iter().enumerate() {
        let code = sdf.nodes[it.node as usize].op;
        if world[i] && !op::maps_point(code) && code != op::REPEAT {
            for &c in outline.children(i as u32) {
                world[c as usize] = true;
            }
        }
    }
}

/// What [`prune`] reads of an item's node, gathered once a split (its 64
/// children prune the same outline) instead of once a child.
#[derive(Clone, Copy)]
struct Plan {
    /// The item's Lipschitz bound as its parent sees it ([`lip_of`]).
    lip: f32,
    /// The node's operator where its children are pruned, else 0.
    op: u32,
    /// The operator's blend reach (0 for a hard one).
    reach: f32,
    /// What the node's radius is divided by for its children's
    /// ([`child_divisor`]); 0 where the node is pruned as a whole unit.
    div: f32,
}

/// What the caps ([`prune`]) read of an item's node, apart from its
/// [`Plan`] (which a flat union's cells read alone).
#[derive(Clone, Copy)]
struct Capping {
    /// How deep a binary smooth union's blend can dig below its nearer
    /// child (its k), else 0.
    dip: f32,
    /// The distance factor of a transform, by which its cap maps to its
    /// child's (`cap / scale`); 0 for any other node, whose children get no
    /// cap from it (an elongation, a mirror or a round would map too, but
    /// no test puts an operator with children to prune beneath one).
    scale: f32,
    /// Whether the item's subtree, through caps, reaches an operator whose
    /// children are pruned: only there does a cap matter.
    deep: bool,
}

/// The [`Plan`] of every item of `outline`.
fn plan(sdf: &CompiledSdf, outline: &Outline) -> Vec<Plan> {
    outline
        .items
        .iter()
        .map(|it| {
            let n = &sdf.nodes[it.node as usize];
            let op = if program::prunable(n.op) && it.count > 1 {
                n.op
            } else {
                0
            };
            let reach = match n.op {
                op::SMOOTH_UNION | op::SMOOTH_INTERSECT | op::SMOOTH_SUBTRACT => {
                    Blend::from_code(n.params[1]).support() * n.params[0]
                }
                _ => 0.0,
            };
            Plan {
                lip: lip_of(sdf, it),
                op,
                reach,
                div: child_divisor(sdf, it.node),
            }
        })
        .collect()
}

/// The [`Capping`] of every item of `outline`, whose plan is `plan`.
fn capping(sdf: &CompiledSdf, outline: &Outline, plan: &[Plan]) -> Vec<Capping> {
    let mut caps: Vec<Capping> = outline
        .items
        .iter()
        .map(|it| {
            let n = &sdf.nodes[it.node as usize];
            Capping {
                dip: if n.op == op::SMOOTH_UNION && it.count == 2 {
                    n.params[0].max(0.0)
                } else {
                    0.0
                },
                scale: match n.op {
                    op::TRANSFORM if n.params[10] > 0.0 && n.params[10].is_finite() => n.params[10],
                    _ => 0.0,
                },
                deep: false,
            }
        })
        .collect();
    // Children come after their parents (breadth first).
    for i in (0..caps.len()).rev() {
        let kids = outline.children(i as u32);
        caps[i].deep = plan[i].op != 0 || (caps[i].scale > 0.0 && kids.len() == 1 && caps[kids[0] as usize].deep);
    }
    caps
}

/// Where a chain of [`ByHash`] ends.
const END: u32 = u32::MAX;

/// Programs by hash: the last one numbered of each hash, and before each
/// the one numbered before it with the same hash.
#[derive(Default)]
struct ByHash {
    last: HashMap<u64, u32, BuildHasherDefault<Prehashed>>,
    before: Vec<u32>,
}

impl ByHash {
    /// The program of `hash` that `same` accepts, if any.
    fn find(&self, hash: u64, same: impl Fn(u32) -> bool) -> Option<u32> {
        let mut at = self.last.get(&hash).copied().unwrap_or(END);
        while at != END {
            if same(at) {
                return Some(at);
            }
            at = self.before[at as usize];
        }
        None
    }

    /// Adds program `id`, the next number, of `hash`.
    fn add(&mut self, hash: u64, id: u32) {
        debug_assert_eq!(id as usize, self.before.len());
        let before = self.last.insert(hash, id);
        self.before.push(before.unwrap_or(END));
    }
}

/// A program in an [`Arena`].
#[derive(Clone, Copy)]
struct Prog {
    start: u32,
    len: u32,
    /// Primitive evaluations.
    leaves: u32,
    /// Its one material ([`one_material`]).
    material: u32,
    hash: u64,
}

/// One build task's distinct programs, one after another in one buffer,
/// each hashed where it is built, so that [`merge`] only compares the
/// programs whose hashes agree.
#[derive(Default)]
struct Arena {
    code: Vec<Instr>,
    progs: Vec<Prog>,
    by_hash: ByHash,
}

impl Arena {
    fn code(&self, i: u32) -> &[Instr] {
        let p = &self.progs[i as usize];
        &self.code[p.start as usize..(p.start + p.len) as usize]
    }

    /// The number of `p`, which evaluates `leaves` primitives: an identical
    /// program's if one came before.
    fn add(&mut self, sdf: &CompiledSdf, code: &[Instr], leaves: usize) -> u32 {
        let hash = fx_hash(code);
        if let Some(i) = self.by_hash.find(hash, |i| self.code(i) == code) {
            return i;
        }
        let id = self.progs.len() as u32;
        self.by_hash.add(hash, id);
        self.progs.push(Prog {
            start: self.code.len() as u32,
            len: code.len() as u32,
            leaves: leaves as u32,
            material: one_material(sdf, code),
            hash,
        });
        self.code.extend_from_slice(code);
        id
    }
}

/// One level-0 cell's subtree laid out: its entry, its blocks (a split's
/// value counts from the first of them) and its distinct programs (the
/// entries number them from 0), with its counts. [`Cells::build`] places
/// the blocks after the others and renumbers the programs across the grid.
struct Local {
    root: CellEntry,
    entries: Vec<CellEntry>,
    arena: Arena,
    empty_cells: u64,
    program_cells: u64,
    leaves_sum: u64,
}

impl Local {
    /// The task's cells as `build_cell` left them in `scratch`, whose root entry is `root`.
    fn take(root: CellEntry, scratch: &mut Scratch) -> Local {
        Local {
            root,
            entries: std::mem::take(&mut scratch.entries),
            arena: std::mem::take(&mut scratch.arena),
            empty_cells: std::mem::take(&mut scratch.empty_cells),
            program_cells: std::mem::take(&mut scratch.program_cells),
            leaves_sum: std::mem::take(&mut scratch.leaves_sum),
        }
    }
}

/// A program that a child of a split cell built, and the items of its
/// parent's outline that its pruning kept ([`Kept::order`], which determine
/// the pruned outline; in a flat union the root's children kept, which
/// determine the rest, [`RootLists`]): a sibling whose pruning keeps the
/// same items (most of a split's 64 keep one of a few sets) takes it
/// without laying out, emitting and hashing its outline again.
struct Memo {
    hash: u64,
    order: Vec<u32>,
    /// The program in the task's [`Arena`], and its primitive evaluations.
    id: u32,
    leaves: usize,
}

/// FxHash of a slice's bytes: the items a pruning kept ([`Memo`]), a
/// program's instructions ([`Arena`]).
fn fx_hash<T: bytemuck::Pod>(words: &[T]) -> u64 {
    let mut h = rustc_hash::FxHasher::default();
    h.write(bytemuck::cast_slice(words));
    h.finish()
}

/// The hasher of [`ByHash`]'s table: the programs' precomputed hashes, as they are.
#[derive(Default)]
struct Prehashed(u64);

impl Hasher for Prehashed {
    fn write(&mut self, _: &[u8]) {
        unreachable!("the keys are u64 hashes")
    }
    fn write_u64(&mut self, v: u64) {
        self.0 = v;
    }
    fn finish(&self) -> u64 {
        self.0
    }
}

/// What a split cell's run of its program found at a child's centre.
struct At<'a> {
    /// Every item's value at the centres of the child's batch of
    /// [`LANES`] (item by item, lane by lane), and the child's lane.
    vals: &'a [f32],
    lane: usize,
    /// The program's value.
    value: f32,
    /// The root union's children that the batch's children keep, where
    /// [`root_lists`] made them, and the batch's first child.
    lists: Option<(&'a RootLists, usize)>,
}

impl<'a> At<'a> {
    /// The root union's children that the child keeps, where [`root_lists`] made them.
    fn root(&self) -> Option<&'a [u32]> {
        self.lists.map(|(lists, first)| lists.of(first + self.lane))
    }
}

/// What a build thread reuses from cell to cell.
#[derive(Default)]
struct Scratch {
    /// Per level: the item values of a split cell's 64 children.
    child_vals: [Vec<f32>; 6],
    /// Per level: the programs a split cell's children built so far.
    memos: [Vec<Memo>; 6],
    /// Per level: which of the root union's children each of a split
    /// cell's children keeps ([`root_lists`]).
    root_lists: [RootLists; 6],
    /// Per level: what the pruning keeps in a batch of a split's children.
    kept_lanes: [KeptLanes; 6],
    buffers: Buffers,
    /// The programs of the task being built.
    arena: Arena,
    /// Its blocks of 64 entries (a split's value counts from the first).
    entries: Vec<CellEntry>,
    /// Its counts of cells, and its program cells' primitive evaluations.
    empty_cells: u64,
    program_cells: u64,
    leaves_sum: u64,
}

impl Scratch {
    /// Counts `n` leaf cells of entry `e` (empty, or with a program and its
    /// primitive evaluations).
    fn count(&mut self, e: CellEntry, n: u64) {
        if e.tag & TAG_KIND == EMPTY {
            self.empty_cells += n;
        } else {
            self.program_cells += n;
            self.leaves_sum += n * self.arena.progs[e.value as usize].leaves as u64;
        }
    }
}

/// The pruning's work lists and outputs ([`prune`], [`Kept::lay_out`]).
#[derive(Default)]
struct Buffers {
    kept: Kept,
    /// The program emitted last, and [`program::emit_into`]'s work stack.
    program: program::Program,
    emit_stack: Vec<(u32, u32, u32)>,
    /// The pruned outline ([`Kept::lay_out`]) and its work lists.
    pruned: Outline,
    firsts: Vec<u32>,
    queue: Vec<(u32, u32)>,
    /// [`Ctx::drop_raises`]'s work list.
    world: Vec<bool>,
}

impl Buffers {
    /// Emits `pruned` into `program`, marked where `marks` is given.
    fn emit(&mut self, tree: &CompiledTree, marks: Option<&mut Marks>) {
        program::emit_into(
            tree,
            &self.pruned,
            false,
            marks,
            &mut self.program,
            &mut self.emit_stack,
        );
    }
}

struct Ctx<'a> {
    sdf: &'a CompiledSdf,
    lip: f32,
    scale: f32,
    levels: u32,
}

/// Records item values at the marks of a program, [`LANES`] points at a
/// time ([`LaneTrace`]: `vals[item * LANES + lane]`).
struct Recorder<'a> {
    marks: &'a [(u32, u32)],
    at: usize,
    /// The next mark's instruction (`u32::MAX` past the last).
    next: u32,
    vals: &'a mut [f32],
}

impl<'a> Recorder<'a> {
    fn new(marks: &'a [(u32, u32)], vals: &'a mut [f32]) -> Recorder<'a> {
        Recorder {
            marks,
            at: 0,
            next: marks.first().map_or(u32::MAX, |m| m.0),
            vals,
        }
    }

    /// Each item whose value is complete before `pc`, with `put`.
    #[inline]
    fn marked(&mut self, pc: u32, mut put: impl FnMut(&mut [f32], usize)) {
        if pc != self.next {
            return;
        }
        while self.at < self.marks.len() && self.marks[self.at].0 == pc {
            put(self.vals, self.marks[self.at].1 as usize);
            self.at += 1;
        }
        self.next = self.marks.get(self.at).map_or(u32::MAX, |m| m.0);
    }
}

impl LaneTrace for Recorder<'_> {
    #[inline]
    fn after(&mut self, pc: u32, top: Option<&Lane>) {
        self.marked(pc, |vals, i| {
            vals[i * LANES..(i + 1) * LANES].copy_from_slice(top.unwrap_or(&[f32::INFINITY; LANES]))
        });
    }
}

impl Ctx<'_> {
    /// Leaves out of the split cell `(origin, size)`'s pruned outline the
    /// raises that change nothing in it: those that compare the scene's
    /// point (no point map above them) with a box that holds the cell,
    /// grown by a margin for the lookup's rounding, where the box distance
    /// is 0. Its children, which prune this outline (or splice its code),
    /// drop them too, all alike ([`Memo`] holds a split's programs). Whether
    /// any was dropped; `world` is a work list.
    fn drop_raises(&self, pruned: &mut Outline, (origin, size): (Vec3, Vec3), world: &mut Vec<bool>) -> bool {
        let grow = size * 1e-3 + Vec3::splat(1e-6 * self.scale);
        let cell = Aabb::new(origin - grow, origin + size + grow);
        let holds = |it: &Item| it.raise != NONE && self.sdf.nodes[it.raise as usize].bounds().contains_box(&cell);
        // Most outlines have no such raise (a flat union of exact children
        // has no raise at all): they need no frames.
        if !pruned.items.iter().any(holds) {
            return false;
        }
        world_frames(self.sdf, pruned, world);
        let mut any = false;
        for (it, &w) in pruned.items.iter_mut().zip(world.iter()) {
            if w && holds(it) {
                it.raise = NONE;
                any = true;
            }
        }
        any
    }

    /// What the pruning of `part` keeps in the cell of `at` (radius `r`),
    /// into `kept`: from `lanes`, where the child's batch was pruned
    /// already, else pruning the child's lane (with `batch`, every lane of
    /// the batch not pruned yet).
    fn kept_at(&self, part: &Part, at: &At, r: f32, batch: bool, lanes: &mut KeptLanes, kept: &mut Kept) {
        let bit: Mask = 1 << at.lane;
        if lanes.done & bit == 0 {
            let want = if batch { !lanes.done } else { bit };
            prune(part, at.vals, at.lists, r, self.scale, want, lanes);
            lanes.done |= want;
        }
        lanes.take(at.lane, kept);
    }

    /// Runs `part`'s program at the 64 children's centres of the cell
    /// `(origin, size)`, [`LANES`] at a time (bit for bit the scalar
    /// run), every item's value kept in `vals` (batch by batch, item by
    /// item, lane by lane: child `i`'s are every LANES-th from its batch's
    /// start plus its lane) and the program's in `roots`; and, where the
    /// root is a union, which of its children each child keeps
    /// ([`root_lists`], true).
    fn run_children(
        &self,
        part: &Part,
        (origin, size): (Vec3, Vec3),
        per: u32,
        vals: &mut Vec<f32>,
        roots: &mut [f32; 64],
        lists: &mut RootLists,
    ) -> bool {
        let items = part.outline.items.len();
        let n = per.pow(3) as usize;
        vals.clear();
        vals.resize(n.next_multiple_of(LANES) * items, f32::NAN);
        for (batch, lanes) in vals.chunks_exact_mut(items * LANES).enumerate() {
            let first = batch * LANES;
            // Lanes past the last child repeat it.
            let centres: [Vec3; LANES] = std::array::from_fn(|l| {
                let (o, s) = child_box(origin, size, per, (first + l).min(n - 1) as u32);
                o + 0.5 * s
            });
            let mut rec = Recorder::new(&part.marks.at, lanes);
            let out = &mut roots[first..first + LANES];
            self.sdf
                .run_lanes_traced(&part.code, &centres, out, &mut rec, &mut Counters::default());
        }
        let child_r = 0.5 * child_box(origin, size, per, 0).1.length();
        root_lists(part, vals, child_r, self.scale, lists)
    }

    /// Builds the cell `(origin, size)` from its parent's program, whose
    /// item values at the cell's centre `at` gives (the parent ran its 64
    /// children's centres together), or this call finds (`None`).
    fn build_cell(
        &self,
        parent: &Part,
        (origin, size): (Vec3, Vec3),
        level: u32,
        at: At,
        (memo, lanes): (&mut Vec<Memo>, &mut KeptLanes),
        scratch: &mut Scratch,
    ) -> CellEntry {
        let r = 0.5 * size.length();
        let (v, root) = (at.value, at.root());
        let reach = self.lip * r;
        let margin = MARGIN * (v.abs() + reach) + 1e-6 * self.scale;
        let b = &mut scratch.buffers;
        // In a flat union (no item below the root prunes its children),
        // the root's children kept say what the pruning keeps: the memo's
        // key ([`Memo`]), before the pruning runs.
        let flat = root.filter(|_| parent.caps.is_empty());
        // Below level 0 (one task a cell), the first child of a batch to
        // prune prunes the batch's, except in a flat union, whose children
        // prune only to lay out an outline.
        let batch = flat.is_none() && level > 0;
        if flat.is_none() {
            self.kept_at(parent, &at, r, batch, lanes, &mut b.kept);
        }
        let empty = v.abs() > reach + margin;
        // A cell with surface is refined while its program evaluates more
        // than one primitive; an empty cell near the surface while its
        // program stays long: the tracer's steps towards the surface run it.
        let may_split = level + 1 < self.levels && (!empty || v.abs() <= EMPTY_NEAR * reach);
        let long = |n: usize| {
            if empty {
                EMPTY_LEAVES < n && n <= EMPTY_MAX_LEAVES
            } else {
                n > SPLIT_LEAVES
            }
        };
        let leaf = |scratch: &mut Scratch, id: u32| {
            let e = if empty {
                // The bound, and the pruned program for exact queries.
                let b = v.abs() - reach - margin;
                CellEntry {
                    tag: EMPTY | id << 2,
                    value: (if v > 0.0 { b } else { -b }).to_bits(),
                }
            } else {
                CellEntry {
                    tag: PROGRAM,
                    value: id,
                }
            };
            scratch.count(e, 1);
            e
        };
        // A sibling kept the same children: the same program.
        let key_slice = flat.unwrap_or(&b.kept.order);
        let key = fx_hash(key_slice);
        let same = memo.iter().find(|m| m.hash == key && m.order == key_slice);
        if let Some(m) = same.filter(|m| !(may_split && long(m.leaves))) {
            let id = m.id;
            return leaf(scratch, id);
        }
        let order = key_slice.to_vec();
        // A flat union's program is spliced from its children's code; any
        // other, or one whose cell splits (which needs its outline), is
        // emitted from the pruned outline.
        let mut marks = Marks::default();
        let spliced = flat
            .filter(|k| k.len() >= 2 && !parent.snips.is_empty())
            .map(|kept| parent.splice(kept, &mut b.program.code));
        let n = match spliced {
            Some(n) if !(may_split && long(n)) => n,
            _ => {
                if flat.is_some() {
                    self.kept_at(parent, &at, r, false, lanes, &mut b.kept);
                }
                let work = (&mut b.firsts, &mut b.queue);
                b.kept.lay_out(self.sdf, &parent.outline, work, &mut b.pruned);
                b.emit(&self.sdf.tree, may_split.then_some(&mut marks));
                leaves(&b.program.code)
            }
        };
        if !(may_split && long(n)) {
            let id = scratch.arena.add(self.sdf, &b.program.code, n);
            memo.push(Memo {
                hash: key,
                order,
                id,
                leaves: n,
            });
            return leaf(scratch, id);
        }
        // The split's children run its program inside its box: the raises
        // whose boxes hold it change nothing there.
        if self.drop_raises(&mut b.pruned, (origin, size), &mut b.world) {
            marks = Marks::default();
            b.emit(&self.sdf.tree, Some(&mut marks));
        }
        let part = Part::new(self.sdf, b.pruned.clone(), b.program.code.clone(), marks);
        let mut vals = std::mem::take(&mut scratch.child_vals[level as usize]);
        let mut lists = std::mem::take(&mut scratch.root_lists[level as usize]);
        let mut roots = [0.0f32; 64];
        // An empty cell whose children are the finest, far from the
        // surface, is split in groups of 2×2×2 of them ([`COARSE_FAR`]).
        let per = if empty && level + 2 == self.levels && v.abs() > COARSE_FAR * reach {
            2
        } else {
            4
        };
        let listed = self.run_children(&part, (origin, size), per, &mut vals, &mut roots, &mut lists);
        let mut memo = std::mem::take(&mut scratch.memos[level as usize]);
        let mut kept = std::mem::take(&mut scratch.kept_lanes[level as usize]);
        memo.clear();
        let first = scratch.entries.len();
        scratch.entries.resize(first + 64, CellEntry::default());
        for i in 0..per.pow(3) as usize {
            if i % LANES == 0 {
                kept.done = 0;
            }
            let at = child_at(&part, &vals, &roots, listed.then_some(&lists), i);
            let e = self.build_cell(
                &part,
                child_box(origin, size, per, i as u32),
                level + 1,
                at,
                (&mut memo, &mut kept),
                scratch,
            );
            if per == 4 {
                scratch.entries[first + i] = e;
                continue;
            }
            // The group's entry in each of its eight cells, counted as eight.
            let g = UVec3::new(i as u32 & 1, (i as u32 >> 1) & 1, i as u32 >> 2) * 2;
            for j in 0..8u32 {
                let c = g + UVec3::new(j & 1, (j >> 1) & 1, j >> 2);
                scratch.entries[first + (c.x + 4 * c.y + 16 * c.z) as usize] = e;
            }
            scratch.count(e, 7);
        }
        scratch.child_vals[level as usize] = vals;
        scratch.root_lists[level as usize] = lists;
        scratch.memos[level as usize] = memo;
        scratch.kept_lanes[level as usize] = kept;
        CellEntry {
            tag: SPLIT,
            value: first as u32,
        }
    }
}

/// Child `i` of the cell `(origin, size)` split in `per` per axis (x
/// fastest, then y, then z).
fn child_box(origin: Vec3, size: Vec3, per: u32, i: u32) -> (Vec3, Vec3) {
    let s = size / per as f32;
    let ix = Vec3::new((i % per) as f32, (i / per % per) as f32, (i / (per * per)) as f32);
    (origin + ix * s, s)
}

/// What [`Ctx::run_children`] found at child `i`'s centre.
fn child_at<'a>(part: &Part, vals: &'a [f32], roots: &[f32; 64], lists: Option<&'a RootLists>, i: usize) -> At<'a> {
    let items = part.outline.items.len();
    let (first, lane) = (i - i % LANES, i % LANES);
    At {
        vals: &vals[first * items..(first + LANES) * items],
        lane,
        value: roots[i],
        lists: lists.map(|l| (l, first)),
    }
}

/// The Lipschitz bound of an item's value as its parent sees it (a raised
/// value is also 1-Lipschitz in its box distance).
fn lip_of(sdf: &CompiledSdf, it: &Item) -> f32 {
    let l = sdf.nodes[it.node as usize].lipschitz;
    if it.raise != NONE {
        l.max(1.0)
    } else {
        l
    }
}

/// What the radius of a ball around `node`'s point is divided by for its
/// children (a transform's smallest scale), or 0 when the node is pruned as
/// a whole unit.
fn child_divisor(sdf: &CompiledSdf, node: u32) -> f32 {
    let n = &sdf.nodes[node as usize];
    match n.op {
        op::TRANSFORM => {
            let k = &n.params;
            // 0 (whole) for a zero scale, and for NaN.
            k[7].abs().min(k[8].abs()).min(k[9].abs()).max(0.0)
        }
        op::TWIST | op::BEND | op::REPEAT => 0.0,
        _ => 1.0,
    }
}

/// What [`prune`] keeps of an outline for one cell: its items in the order
/// of the pruned outline (breadth first from the root), each with the
/// number of its children kept. Each item of a tree has one parent, so the
/// items alone determine the pruned outline.
#[derive(Default)]
struct Kept {
    order: Vec<u32>,
    counts: Vec<u32>,
}

impl Kept {
    /// The pruned outline of `outline`, into `out`, with every union and
    /// smooth union left with one child replaced by that child: the raises
    /// along such a chain all bound the same value, and the innermost box
    /// lies inside the others, so the innermost raise is the one kept.
    /// `firsts` and `queue` are its work lists.
    fn lay_out(
        &self,
        sdf: &CompiledSdf,
        outline: &Outline,
        (firsts, queue): (&mut Vec<u32>, &mut Vec<(u32, u32)>),
        out: &mut Outline,
    ) {
        // Where each kept item's children start in `order` (breadth first).
        firsts.clear();
        let mut next = 1u32;
        for &count in &self.counts {
            firsts.push(next);
            next += count;
        }
        let item = |q: u32| &outline.items[self.order[q as usize] as usize];
        let through = |mut q: u32| {
            let mut raise = item(q).raise;
            loop {
                let it = item(q);
                let n = &sdf.nodes[it.node as usize];
                if !(matches!(n.op, op::UNION | op::SMOOTH_UNION) && self.counts[q as usize] == 1) {
                    let mut out = *it;
                    if out.raise == NONE {
                        out.raise = raise;
                    }
                    return (q, out);
                }
                q = firsts[q as usize];
                let r = item(q).raise;
                if r != NONE {
                    raise = r;
                }
            }
        };
        out.items.clear();
        out.kids.clear();
        let (q0, root) = through(0);
        out.items.push(root);
        queue.clear();
        queue.push((q0, 0u32));
        let mut head = 0;
        while head < queue.len() {
            let (q, new) = queue[head];
            head += 1;
            let first = out.kids.len() as u32;
            let (start, count) = (firsts[q as usize], self.counts[q as usize]);
            for c in start..start + count {
                let (qc, item) = through(c);
                let id = out.items.len() as u32;
                out.kids.push(id);
                out.items.push(item);
                queue.push((qc, id));
            }
            let ni = &mut out.items[new as usize];
            ni.first = first;
            ni.count = count;
        }
    }
}

/// What [`prune`] keeps for a batch of [`LANES`] children of a split, one
/// child a lane: the union of their kept items, breadth first from the
/// root (a breadth-first order restricted to one lane's items is that
/// lane's own), each with the lanes that keep it, its children kept in
/// each lane, its ball radius (the same in every lane: the children of a
/// split have one size) and its cap in each lane.
#[derive(Default)]
struct KeptLanes {
    /// Each item, the lanes that keep it (bit `l` for lane `l`), and its
    /// place in `inner` ([`LEAF`] for a leaf, which has no children).
    items: Vec<(u32, Mask, u32)>,
    /// Each inner item (in `items`' order): its place in `items` and its
    /// ball radius; and its children kept in each lane.
    inner: Vec<(u32, f32)>,
    counts: Vec<[u32; LANES]>,
    /// Each inner item's caps, where caps matter ([`Part::caps`]).
    caps: Vec<Lane>,
    /// The children's spans of the item being pruned ([`spans_of`]), and
    /// the lanes keeping each of the root's children.
    spans: Vec<(Lane, Lane)>,
    masks: Vec<Mask>,
    /// The lanes of the batch pruned so far ([`Ctx::kept_at`]).
    done: Mask,
}

impl KeptLanes {
    /// Lane `l`'s items, into `k`.
    fn take(&self, l: usize, k: &mut Kept) {
        k.order.clear();
        k.counts.clear();
        k.order.reserve(self.items.len());
        k.counts.reserve(self.items.len());
        for &(item, lanes, inner) in &self.items {
            if lanes >> l & 1 != 0 {
                k.order.push(item);
                k.counts.push(if inner == LEAF {
                    0
                } else {
                    self.counts[inner as usize][l]
                });
            }
        }
    }
}

/// The first of an item's children (two or more, or one): in every
/// outline, breadth first, an item's children are numbered together, in
/// order, so child `i` is this plus `i`.
fn first_child(kids: &[u32]) -> u32 {
    debug_assert!(kids.iter().enumerate().all(|(i, &c)| c == kids[0] + i as u32));
    kids[0]
}

/// [`KeptLanes::items`]' place of a leaf.
const LEAF: u32 = u32::MAX;

/// The items of `part`'s outline that can change the root's value in the
/// ball of radius `r` around each lane's centre, for the lanes of `want`,
/// into `out`. `vals` holds every item's values at the centres (item by
/// item, lane by lane, as [`Ctx::run_children`] left a batch); `root`,
/// where the root is a union, the children its test keeps already
/// ([`root_lists`]) and the split's child in lane 0. Each lane does what a
/// pruning of its cell alone would do, with the same operations: the batch
/// shares the walk of the outline, the lookups and the bookkeeping.
///
/// Each item kept carries a cap: a value above which, at any point of the
/// cell, the root's value no longer depends on the item's (the root's is
/// +∞). A hard union's child is dropped where it stays above its cap, or
/// above another child everywhere in the cell; its cap is the least of its
/// parent's and the other children's highest values. A binary smooth union
/// `smin(a, b)` is `b` exactly where `a ≥ b + reach`, and rises with `a`;
/// so `a` no longer matters where it stays above the value that is out of
/// reach or lifts the blend above its cap, wherever `b` is in the cell
/// ([`smooth_cap`]: at most `cap + reach`, `cap` itself where `b` stays a
/// reach above it): `a`'s cap is the lesser of that and `b`'s highest value
/// plus the reach. Through a transform the cap maps back to the child's
/// frame; anything else gives its children none. So in a left chain of
/// unions (`((t₁ ∪ t₂) ∪ t₃) ∪ …`) the trees before a near one are
/// compared with every later tree, not only with the next, as in an n-ary
/// union; a pairwise test keeps the whole prefix wherever the chain's
/// running minimum falls by less than the cell's size from one tree to the
/// next.
fn prune(
    part: &Part,
    vals: &[f32],
    root: Option<(&RootLists, usize)>,
    r: f32,
    scale: f32,
    want: Mask,
    out: &mut KeptLanes,
) {
    let (outline, plan) = (&part.outline, &part.plan[..]);
    let floor = 1e-6 * scale;
    // Caps matter only below the root (whose own is +∞): none to keep in
    // a flat union.
    let (capping, caps) = (&part.caps[..], !part.caps.is_empty());
    let KeptLanes {
        items,
        inner,
        counts,
        caps: item_caps,
        spans,
        masks,
        ..
    } = out;
    items.clear();
    inner.clear();
    counts.clear();
    item_caps.clear();
    // At most every item: no growth while the buffers are reused.
    items.reserve(outline.items.len());
    if outline.items[0].count == 0 {
        items.push((0, want, LEAF));
        return;
    }
    items.push((0, want, 0));
    inner.push((0, r));
    if caps {
        item_caps.push([f32::INFINITY; LANES]);
    }
    let mut head = 0;
    while head < inner.len() {
        let (at, rad) = inner[head];
        let (old, lanes, _) = items[at as usize];
        let cap = if caps { item_caps[head] } else { [f32::INFINITY; LANES] };
        head += 1;
        let kids = outline.children(old);
        let mut count = [0u32; LANES];
        let p = plan[old as usize];
        let child_rad = if p.div > 0.0 { rad / p.div } else { 0.0 };
        // How deep a binary smooth union's blend digs, where caps matter.
        let dip = if caps { capping[old as usize].dip } else { 0.0 };
        let operands = |r| Operands {
            plan,
            p,
            kids,
            vals,
            r,
            floor,
        };
        {
            // Appends child `c`, kept in `kept`'s lanes with caps `c_caps`.
            let mut push = |c: u32, kept: Mask, c_caps: Lane| {
                if kept != 0 {
                    if outline.items[c as usize].count == 0 {
                        items.push((c, kept, LEAF));
                    } else {
                        items.push((c, kept, inner.len() as u32));
                        inner.push((items.len() as u32 - 1, child_rad));
                        if caps {
                            item_caps.push(c_caps);
                        }
                    }
                    let mut m = kept;
                    while m != 0 {
                        count[m.trailing_zeros() as usize] += 1;
                        m &= m - 1;
                    }
                }
            };
            if let Some((lists, first)) = root.filter(|_| old == 0) {
                let lists: [&[u32]; LANES] = std::array::from_fn(|l| lists.of(first + l));
                // The root has no cap: its children's come from each other,
                // in the lanes whose list holds a child that caps reach.
                let deep: [bool; LANES] =
                    std::array::from_fn(|l| caps && lists[l].iter().any(|&c| capping[c as usize].deep));
                let tops = deep.contains(&true).then(|| {
                    spans_of(operands(rad), spans);
                    tops(spans)
                });
                if lanes.count_ones() == 1 && !deep.contains(&true) {
                    // One lane, no caps: its list.
                    for &c in lists[lanes.trailing_zeros() as usize] {
                        push(c, lanes, [f32::INFINITY; LANES]);
                    }
                } else {
                    let base = first_child(kids);
                    masks.clear();
                    masks.resize(kids.len(), 0);
                    for l in (0..LANES).filter(|&l| lanes >> l & 1 != 0) {
                        for &c in lists[l] {
                            masks[(c - base) as usize] |= 1 << l;
                        }
                    }
                    for (i, (&c, &kept)) in kids.iter().zip(masks.iter()).enumerate() {
                        let mut c_caps = [f32::INFINITY; LANES];
                        if let Some(t) = &tops {
                            let caps = child_caps(p, dip, spans, t, i, &cap);
                            for l in 0..LANES {
                                if deep[l] && t.i1[l] != u32::MAX {
                                    c_caps[l] = caps[l];
                                }
                            }
                        }
                        push(c, kept, c_caps);
                    }
                }
            } else if rad > 0.0 && p.op != 0 {
                kept(operands(rad), (lanes, &cap, dip), spans, &mut push);
            } else {
                // A transform's value is its child's times its scale.
                let scale = if caps { capping[old as usize].scale } else { 0.0 };
                let c_caps = std::array::from_fn(|l| {
                    if scale > 0.0 && rad > 0.0 && kids.len() == 1 {
                        let c = cap[l] / scale;
                        c + MARGIN * c.abs()
                    } else {
                        f32::INFINITY
                    }
                });
                for &c in kids {
                    push(c, lanes, c_caps);
                }
            }
        }
        counts.push(count);
    }
}

/// An operator whose children [`prune`] tests in a batch's lanes: its
/// plan `p` (in `plan`, the part's), its children, the batch's item
/// values, the ball's radius in its frame and the margin's floor.
#[derive(Clone, Copy)]
struct Operands<'a> {
    plan: &'a [Plan],
    p: Plan,
    kids: &'a [u32],
    vals: &'a [f32],
    r: f32,
    floor: f32,
}

/// Each child's value at each lane's centre (negated for a cutter) and how
/// far it can move in the ball, margin included, into `spans`; and the
/// lanes where every value is finite (bit `l`).
fn spans_of(o: Operands, spans: &mut Vec<(Lane, Lane)>) -> Mask {
    let Operands {
        plan,
        p,
        kids,
        vals,
        r,
        floor,
    } = o;
    let cutters = matches!(p.op, op::SUBTRACT | op::SMOOTH_SUBTRACT);
    spans.clear();
    let mut finite = [true; LANES];
    for (j, &c) in kids.iter().enumerate() {
        let lip = plan[c as usize].lip;
        let at = c as usize * LANES;
        let mut v: Lane = vals[at..at + LANES].try_into().expect("one value a lane");
        let mut e = [0.0; LANES];
        for l in 0..LANES {
            finite[l] &= v[l].is_finite();
            if j > 0 && cutters {
                v[l] = -v[l];
            }
            e[l] = span(lip, r, v[l], floor);
        }
        spans.push((v, e));
    }
    (0..LANES).fold(0, |m, l| m | Mask::from(finite[l]) << l)
}

/// The least highest value of the children in each lane (`v + e` of their
/// spans), its child, and the next least: (hi₁, its index, hi₂); the index
/// is `u32::MAX` in a lane where no value is below +∞. Branch-free lane
/// loops, which the compiler vectorises.
fn tops(spans: &[(Lane, Lane)]) -> Tops {
    let mut t = Tops {
        hi1: [f32::INFINITY; LANES],
        i1: [u32::MAX; LANES],
        hi2: [f32::INFINITY; LANES],
    };
    for (i, (v, e)) in spans.iter().enumerate() {
        for l in 0..LANES {
            let hi = v[l] + e[l];
            let (below1, below2) = (hi < t.hi1[l], hi < t.hi2[l]);
            t.hi2[l] = if below1 {
                t.hi1[l]
            } else if below2 {
                hi
            } else {
                t.hi2[l]
            };
            t.hi1[l] = if below1 { hi } else { t.hi1[l] };
            t.i1[l] = if below1 { i as u32 } else { t.i1[l] };
        }
    }
    t
}

/// What [`tops`] finds in each lane.
struct Tops {
    hi1: Lane,
    i1: [u32; LANES],
    hi2: Lane,
}

/// The caps in each lane of child `i` of a union `p` whose own are `cap`
/// ([`prune`]), and whose blend digs `dip` at most ([`Capping::dip`]; 0
/// where no cap matters), from its children's spans and their [`tops`];
/// +∞ for other operators.
#[inline]
fn child_caps(p: Plan, dip: f32, spans: &[(Lane, Lane)], t: &Tops, i: usize, cap: &Lane) -> Lane {
    let others: Lane = std::array::from_fn(|l| if t.i1[l] == i as u32 { t.hi2[l] } else { t.hi1[l] });
    let mut c = [f32::INFINITY; LANES];
    match p.op {
        op::UNION => {
            for l in 0..LANES {
                c[l] = cap[l].min(others[l]);
            }
        }
        op::SMOOTH_UNION if spans.len() == 2 => {
            let (v, e) = &spans[1 - i];
            for l in 0..LANES {
                let x = smooth_cap(cap[l], v[l] - e[l], dip, p.reach);
                c[l] = (x + MARGIN * x.abs()).min(others[l] + p.reach);
            }
        }
        _ => {}
    }
    c
}

/// The value above which operand `a` of `smin(a, b)` (radius `k`, support
/// `reach`) no longer changes the root, where the blend's own is `cap` and
/// `b` stays above `lo`: at each point `a` above it is out of reach
/// (`a ≥ b + reach`, the blend is `b` exactly) or lifts the blend above
/// `cap`, and a larger `a` does too (the blend rises with `a`). With
/// `g = lo − cap` and `b = cap + g` at its lowest (the blend rises with `b`):
/// - `g ≥ reach`: `a ≥ cap` is out of reach or blends to at least `cap`
///   (`a − k·h²` with `h = 1 − (b − a)/reach`, `(1 − h)·reach ≥ k·h²`);
/// - `k < g < reach`: `a = cap + δ` blends to at least
///   `cap + δ − k·(1 − (g − k)/reach)²` for `δ ≤ k`;
/// - `0 < g ≤ k`: above `a ≥ b`, `b − k·h²` reaches `cap` at
///   `a = b + reach·(1 − √((b − cap)/k))`, which falls as `b` rises from
///   `cap + g` (up to `cap + k`, beyond which `cap + k` is enough);
/// - `g ≤ 0`: where `b < cap` the blend stays below `cap`; only `a ≥ b +
///   reach` drops it, so `cap + reach`.
///
/// The cubic blend (`h³`, support 6k) digs less than the quadratic's `h²`
/// for the same `h ≤ 1`, so the same bounds hold for it. `k` 0 (no caps:
/// [`prune`] passes the dip only where caps matter) or an infinite `cap`
/// gives `cap + reach`.
#[inline]
fn smooth_cap(cap: f32, lo: f32, k: f32, reach: f32) -> f32 {
    let g = lo - cap;
    if !(k > 0.0) || !cap.is_finite() || !(g > 0.0) {
        cap + reach
    } else if g >= reach {
        cap
    } else if g > k {
        let h = 1.0 - (g - k) / reach;
        cap + k * h * h
    } else {
        cap + g + reach * (1.0 - (g / k).sqrt())
    }
}

/// How far a child's value `v` can move in a ball of radius `r`: `lip·r`,
/// plus a margin for f32 rounding ([`kept`] and [`root_lists`] alike).
#[inline(always)]
fn span(lip: f32, r: f32, v: f32, floor: f32) -> f32 {
    let e = lip * r;
    e + MARGIN * (v.abs() + e) + floor
}

/// Which of the root union's children each of a split cell's 64 children
/// keeps ([`root_lists`]): child `i`'s are `kids[start[i]..start[i + 1]]`.
#[derive(Default)]
struct RootLists {
    kids: Vec<u32>,
    start: Vec<u32>,
    /// A batch's lanes' lists, as they fill.
    lanes: [Vec<u32>; LANES],
    /// A batch's lower ends of the children's values in the cells.
    lows: Vec<[f32; LANES]>,
}

impl RootLists {
    fn of(&self, i: usize) -> &[u32] {
        &self.kids[self.start[i] as usize..self.start[i + 1] as usize]
    }
}

/// [`kept`] for a root union in the 64 children of a split at once, [`LANES`]
/// children a batch (`vals` as the lanes left them: batch, item, lane), the
/// same operations in each lane, into `lists`. False, and nothing written,
/// where the root is not a union of several children.
fn root_lists(part: &Part, vals: &[f32], r: f32, scale: f32, lists: &mut RootLists) -> bool {
    let (plan, p) = (&part.plan[..], part.plan[0]);
    if !matches!(p.op, op::UNION | op::SMOOTH_UNION) {
        return false;
    }
    let kids = part.outline.children(0);
    let items = part.outline.items.len();
    let floor = 1e-6 * scale;
    let hard = p.op == op::UNION;
    lists.kids.clear();
    lists.start.clear();
    for lanes in vals.chunks_exact(items * LANES) {
        let value = |c: u32| -> &[f32; LANES] {
            let at = c as usize * LANES;
            lanes[at..at + LANES].try_into().expect("one value a lane")
        };
        // Branch-free lane loops, which the compiler vectorises: `a < b`
        // selects for the least; each child's lower ends kept for the test.
        let mut finite = [true; LANES];
        let mut hi = [f32::INFINITY; LANES];
        lists.lows.clear();
        for &c in kids {
            let (v, lip) = (value(c), plan[c as usize].lip);
            let mut lo = [0.0; LANES];
            for l in 0..LANES {
                let e = span(lip, r, v[l], floor);
                finite[l] &= v[l].is_finite();
                let h = v[l] + e;
                hi[l] = if h < hi[l] { h } else { hi[l] };
                lo[l] = v[l] - e;
            }
            lists.lows.push(lo);
        }
        // A union's test (`kept`), for every lane.
        let bound: [f32; LANES] = std::array::from_fn(|l| if hard { hi[l] } else { hi[l] + p.reach });
        let all_finite = !finite.contains(&false);
        for (&c, lo) in kids.iter().zip(&lists.lows) {
            let mut stays = [false; LANES];
            if hard {
                for l in 0..LANES {
                    stays[l] = lo[l] <= bound[l];
                }
            } else {
                for l in 0..LANES {
                    stays[l] = lo[l] < bound[l];
                }
            }
            if !all_finite {
                for l in 0..LANES {
                    stays[l] |= !finite[l];
                }
            }
            if stays.contains(&true) {
                for (list, _) in lists.lanes.iter_mut().zip(stays).filter(|(_, s)| *s) {
                    list.push(c);
                }
            }
        }
        for list in &mut lists.lanes {
            lists.start.push(lists.kids.len() as u32);
            lists.kids.append(list);
        }
    }
    lists.start.push(lists.kids.len() as u32);
    true
}

/// The children of an operator (`p`, of two or more children) that can
/// change the root's value in the cells of the lanes `lanes`, with their
/// caps, where the operator's are `cap` and its blend digs `dip` at most
/// ([`child_caps`]): each child, the lanes keeping it and its caps go to
/// `push`, in order.
fn kept(
    o: Operands,
    (lanes, cap, dip): (Mask, &Lane, f32),
    spans: &mut Vec<(Lane, Lane)>,
    push: &mut impl FnMut(u32, Mask, Lane),
) {
    const NO_CAPS: Lane = [f32::INFINITY; LANES];
    let (p, kids) = (o.p, o.kids);
    // Where a value is not finite, every child stays, with no cap.
    let finite = spans_of(o, spans) & lanes;
    let (rest, reach, spans) = (lanes & !finite, p.reach, &spans[..]);
    match p.op {
        op::UNION | op::SMOOTH_UNION => {
            let t = tops(spans);
            for (i, (&kid, (v, e))) in kids.iter().zip(spans).enumerate() {
                let c = child_caps(p, dip, spans, &t, i, cap);
                // The nearest child stays whatever the cap (were the cap
                // below it all, rounding would be to blame).
                let mut stays = [false; LANES];
                if p.op == op::UNION {
                    for l in 0..LANES {
                        stays[l] = v[l] - e[l] <= c[l] || t.i1[l] == i as u32;
                    }
                } else {
                    for l in 0..LANES {
                        stays[l] = v[l] - e[l] < c[l].min(t.hi1[l] + reach) || t.i1[l] == i as u32;
                    }
                }
                let kept = finite & (0..LANES).fold(0, |m, l| m | Mask::from(stays[l]) << l);
                let caps = std::array::from_fn(|l| if kept >> l & 1 != 0 { c[l] } else { f32::INFINITY });
                push(kid, kept | rest, caps);
            }
        }
        op::INTERSECT | op::SUBTRACT => {
            let mut lo = [f32::NEG_INFINITY; LANES];
            for (v, e) in spans {
                for l in 0..LANES {
                    lo[l] = lo[l].max(v[l] - e[l]);
                }
            }
            for (j, (&kid, (v, e))) in kids.iter().zip(spans).enumerate() {
                let mut kept = rest;
                for l in (0..LANES).filter(|&l| finite >> l & 1 != 0) {
                    if (p.op == op::SUBTRACT && j == 0) || v[l] + e[l] >= lo[l] {
                        kept |= 1 << l;
                    }
                }
                push(kid, kept, NO_CAPS);
            }
        }
        _ => {
            // Smooth intersection and subtraction fold left: an operand
            // drops out where it stays below every earlier one by the reach.
            let mut lo = [f32::NEG_INFINITY; LANES];
            for (j, (&kid, (v, e))) in kids.iter().zip(spans).enumerate() {
                let mut kept = rest;
                for l in (0..LANES).filter(|&l| finite >> l & 1 != 0) {
                    if j == 0 || v[l] + e[l] >= lo[l] - reach {
                        kept |= 1 << l;
                        lo[l] = lo[l].max(v[l] - e[l]);
                    }
                }
                push(kid, kept, NO_CAPS);
            }
        }
    }
}

impl CompiledSdf {
    /// The value at `p` through the cells: the cell's program, or in an
    /// empty cell the program it keeps for exact queries.
    #[inline]
    pub(super) fn cell_run<S: super::Eval>(&self, cells: &Cells, p: Vec3, c: &mut Counters) -> (f32, S) {
        match cells.code_at(p) {
            Some(code) => self.run_code::<S>(code, p, c),
            None => self.outside_run(cells, p, c),
        }
    }

    /// The value outside the grid: the unbounded children alone where no
    /// finite child can reach, else the full program (with its BVH).
    #[inline]
    pub(super) fn outside_run<S: super::Eval>(&self, cells: &Cells, p: Vec3, c: &mut Counters) -> (f32, S) {
        if !cells.outside.is_empty() {
            let v = self.run_code::<S>(&cells.outside, p, c);
            if cells.outside_answers(p, v.0) {
                return v;
            }
        }
        self.run::<S>(&self.program, p, c)
    }
}

#[cfg(test)]
mod by_hash_tests {
    use super::ByHash;

    /// Programs that share a hash are chained, and each is found by its own
    /// content, not by the hash alone.
    #[test]
    fn programs_sharing_a_hash_are_told_apart() {
        let mut by = ByHash::default();
        // (hash, content), stored as `Arena::add` does: found, or added.
        let mut stored: Vec<u32> = Vec::new();
        let mut ids = Vec::new();
        for (hash, content) in [(1u64, 7u32), (2, 9), (1, 7), (1, 11), (1, 12)] {
            let id = by.find(hash, |i| stored[i as usize] == content).unwrap_or_else(|| {
                let id = stored.len() as u32;
                by.add(hash, id);
                stored.push(content);
                id
            });
            ids.push(id);
        }
        assert_eq!(ids, [0, 1, 0, 2, 3]);
        assert_eq!(by.find(1, |i| stored[i as usize] == 9), None, "9 has another hash");
        assert_eq!(by.find(2, |i| stored[i as usize] == 9), Some(1));
        assert_eq!(by.find(3, |_| true), None);
    }
}

#[cfg(test)]
mod cap_tests {
    use super::smooth_cap;
    use crate::sdf::ops::{smin, Blend};

    /// Wherever `a` stays at or above its cap, the blend is `b` exactly or
    /// at least the blend's cap: brute force over caps, lower ends of `b`,
    /// both blends, and values of `a` and `b` above them.
    #[test]
    fn an_operand_above_its_smooth_cap_cannot_change_the_blend_below_its_cap() {
        let mut worst = f64::INFINITY;
        for blend in [Blend::Quadratic, Blend::Cubic] {
            let k = 0.25f32;
            let reach = blend.support() * k;
            for ci in 0..9 {
                let cap = -1.0 + 0.25 * ci as f32;
                for gi in -8..=120 {
                    let lo = cap + 0.0625 * gi as f32 * k;
                    let a_cap = smooth_cap(cap, lo, k, reach);
                    assert!(a_cap <= cap + reach, "never above cap + reach");
                    for bi in 0..=60 {
                        let b = lo + 0.05 * bi as f32 * k;
                        for ai in 0..=60 {
                            let a = a_cap + 0.05 * ai as f32 * k;
                            let (f, _) = smin(a, b, k, blend);
                            if a >= b + reach {
                                assert_eq!(f, b, "out of reach, the blend is b");
                                continue;
                            }
                            // Exact in the reals; f32 rounding stays far below
                            // the pruning's margin.
                            worst = worst.min((f - cap) as f64);
                            assert!(f >= cap - 1e-5, "{blend:?} cap {cap} lo {lo} a {a} b {b}: {f}");
                        }
                    }
                }
            }
        }
        // The bound is tight: some pair blends to the cap itself.
        assert!(worst < 1e-3, "{worst}");
    }
}

#[cfg(test)]
mod coarse_tests {
    use super::*;
    use crate::accel::testing::Rng;
    use crate::accel::AccelKind;

    /// Whether block `b`'s 64 entries are eight empty groups of 2×2×2, each
    /// one entry.
    fn grouped(g: &Cells, b: usize) -> bool {
        let e = |x: u32, y: u32, z: u32| g.entries[b + (x + 4 * y + 16 * z) as usize];
        (0..64u32).all(|i| {
            let (x, y, z) = (i & 3, (i >> 2) & 3, i >> 4);
            e(x, y, z).tag & TAG_KIND == EMPTY && e(x, y, z) == e(x & 2, y & 2, z & 2)
        })
    }

    /// Empty cells far from the surface split in groups of eight finest
    /// cells: there are such blocks on a forest, and at points in them the
    /// group's program gives the full program's value bit for bit, and its
    /// bound stays below |f| with f's sign.
    #[test]
    fn far_empty_cells_split_in_groups_of_eight_that_stay_exact() {
        let text = crate::generate::generate(crate::generate::Family::Forest, 100, 1);
        let scene = crate::scene::parse(&text).unwrap();
        let (cells, naive) = (scene.compile(AccelKind::Cells), scene.compile(AccelKind::Naive));
        let g = cells.cells.as_deref().unwrap();
        let blocks = (1..g.entries.len() / 64).filter(|&b| grouped(g, 64 * b)).count();
        assert!(blocks > 10, "{blocks} grouped blocks");
        let mut r = Rng::new(3);
        let (mut c, mut sampled) = (Counters::default(), 0);
        while sampled < 5_000 {
            let p = g.origin + Vec3::new(r.unit(), r.unit(), r.unit()) * g.size;
            if !g
                .leaf_index(p)
                .is_some_and(|(i, _, _)| i >= 64 && grouped(g, i - i % 64))
            {
                continue;
            }
            sampled += 1;
            let (d, dc) = (naive.distance(p, &mut c), cells.distance(p, &mut c));
            assert_eq!(d.to_bits(), dc.to_bits(), "at {p:?}: full {d} vs cells {dc}");
            let Lookup::Empty(b, _, _) = g.lookup(p) else {
                panic!("a grouped block's cell at {p:?} is not empty");
            };
            assert!(
                b.abs() <= d.abs() && (b > 0.0) == (d > 0.0),
                "bound {b} vs f {d} at {p:?}"
            );
        }
    }
}
