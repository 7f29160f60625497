//! The flat program: a compiled tree as one linear instruction stream, in
//! postorder, that a loop with explicit stacks runs (`crate::field`'s
//! evaluator on the CPU, the same stream on the GPU). Nothing here recurses:
//! the program is emitted from an [`Outline`] with an explicit work stack.
//!
//! The stacks the program uses:
//! - values: `(distance, sample)`; a leaf pushes one, a fold pops two and
//!   pushes one, so a left chain of binary operators needs two slots;
//! - points: a transform or domain operator pushes the point its child sees
//!   and pops it after;
//! - blend frames: an n-ary smooth union (more than two children) gathers
//!   its children in a frame (`accel::Blender`), binary ones fold on the
//!   value stack;
//! - repetition frames: the cells a repetition visits, and the nearest so far.
//!
//! Every operator's children are emitted in order, and every fold gives the
//! bit-identical result of the tree's definition: a hard union keeps the
//! first of equal children, a smooth union blends the nearest within reach
//! in (distance, index) order, the others fold left. A program emitted from
//! an [`Outline`] with children dropped (a cell's pruned program) keeps the
//! children it keeps in the same order, so it computes the same value
//! wherever the dropped ones could not have changed it.

use super::{CompiledTree, INHERIT};
use crate::op;
use bytemuck::{Pod, Zeroable};

/// Instruction kinds (the low 8 bits of [`Instr::code`]).
pub mod kind {
    /// Push the leaf `node`'s value at the current point (arg: material).
    pub const LEAF: u32 = 0;
    /// Push `node`'s point map of the current point (transform, elongate,
    /// mirror, twist, bend).
    pub const PUSH: u32 = 1;
    /// Pop the point `node` pushed and finish its value (scale, warp bound).
    pub const POP: u32 = 2;
    /// Finish a round or onion `node`: raise its child, then offset.
    pub const POST: u32 = 3;
    /// Raise the top value to the box distance of `node` (a bound).
    pub const RAISE: u32 = 4;
    /// Hard union fold: pop b, keep the top unless b is nearer.
    pub const MIN: u32 = 5;
    /// Left fold of intersect, subtract, xor and their smooth forms by `node`.
    pub const COMBINE: u32 = 6;
    /// Binary smooth union by `node`: pop two, blend (arg: material).
    pub const SMOOTH2: u32 = 7;
    /// Start of a union's or n-ary smooth union's children (arg: its entry
    /// in [`Program::spans`]): an accelerator may evaluate the union here and
    /// jump past it; otherwise nothing.
    pub const GROUP: u32 = 8;
    /// Start of an n-ary smooth union: push a blend frame (arg: material).
    pub const BLEND: u32 = 9;
    /// Offer the popped value to the blend frame as child number arg.
    pub const OFFER: u32 = 10;
    /// Finish the blend frame and push its value (arg: material).
    pub const BLEND_END: u32 = 11;
    /// Start a repetition: its cells at the current point (arg: material).
    pub const REPEAT: u32 = 12;
    /// Offer the child's value in one cell; go back arg instructions for the
    /// next cell, or finish.
    pub const REPEAT_NEXT: u32 = 13;
    /// Push "nothing": an empty union (arg: material).
    pub const EMPTY: u32 = 14;
    /// Push the value of the leaf `node + 1` at the current point moved by
    /// `node`'s translation: a translated primitive's PUSH, LEAF and POP in
    /// one ([`translated_leaf`]; arg: material).
    pub const TRANSLATED: u32 = 15;
    /// [`SMOOTH2`], then its value raised to the box distance of `node`
    /// (its [`RAISE`] in one).
    pub const SMOOTH2_RAISED: u32 = 16;

    /// Whether an instruction of kind `k` evaluates a primitive.
    #[inline]
    pub fn is_leaf(k: u32) -> bool {
        k == LEAF || k == TRANSLATED
    }
}

/// "No entry in [`Program::spans`]".
pub const NO_SPAN: u32 = (1 << 24) - 1;
/// Most instructions, materials or children an instruction's argument can
/// name (24 bits).
pub const MAX_ARG: u32 = NO_SPAN;

/// One instruction: a kind and a 24-bit argument in `code`, and the node
/// whose parameters it reads. 8 bytes; the GPU reads the same records.
#[repr(C)]
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Pod, Zeroable)]
pub struct Instr {
    /// Kind (low 8 bits) and argument (high 24 bits).
    pub code: u32,
    /// The node the instruction belongs to.
    pub node: u32,
}

impl Instr {
    /// An instruction of `kind` with argument `arg` for `node`.
    #[inline]
    pub fn new(kind: u32, arg: u32, node: u32) -> Instr {
        debug_assert!(arg <= MAX_ARG);
        Instr {
            code: kind | (arg << 8),
            node,
        }
    }
    /// The kind ([`kind`]).
    #[inline]
    pub fn kind(self) -> u32 {
        self.code & 0xff
    }
    /// The argument.
    #[inline]
    pub fn arg(self) -> u32 {
        self.code >> 8
    }
}

/// Largest stack depths a program reaches.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Depths {
    /// Value stack entries.
    pub values: u32,
    /// Point stack entries (besides the query point).
    pub points: u32,
    /// Blend frames (n-ary smooth unions open at once).
    pub blends: u32,
    /// Repetition frames.
    pub repeats: u32,
}

/// A flat program.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    /// The instructions.
    pub code: Vec<Instr>,
    /// For the unions an accelerator may evaluate (`GROUP`): at the entry `s`, `spans[s]` is the union's material,
    /// `spans[s + 1]` the instruction after the union, then each child's
    /// first instruction and end (its value on top, raised, before the fold).
    pub spans: Vec<u32>,
    /// Stack depths the program needs.
    pub depths: Depths,
}

/// "No node".
pub const NONE: u32 = u32::MAX;

/// A tree to emit: compiled nodes with, for each, the children kept and the
/// box its value is raised to. The full outline lists every node; a cell's
/// outline drops children that cannot change the value in the cell and
/// collapses unions left with one child.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Outline {
    /// Items; item 0 is the root.
    pub items: Vec<Item>,
    /// Children lists: item `i`'s are `kids[i.first .. i.first + i.count]`.
    pub kids: Vec<u32>,
}

/// One node of an [`Outline`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Item {
    /// The compiled node.
    pub node: u32,
    /// After its value, raise it to this node's box distance ([`NONE`]: no).
    pub raise: u32,
    /// Its material, resolved (no [`INHERIT`]).
    pub mat: u32,
    /// First child in [`Outline::kids`].
    pub first: u32,
    /// Number of children.
    pub count: u32,
}

/// True for the operators whose children an outline may drop (pruned per
/// cell): the booleans and smooth blends except xor.
pub fn prunable(code: u32) -> bool {
    matches!(
        code,
        op::UNION | op::SMOOTH_UNION | op::INTERSECT | op::SUBTRACT | op::SMOOTH_INTERSECT | op::SMOOTH_SUBTRACT
    )
}

/// Raises a child of `parent`'s kind that is only a bound: the value a
/// union sees is raised to the child's box distance
/// (`CompiledSdf::union_child`).
fn raises_children(code: u32) -> bool {
    code == op::UNION || code == op::SMOOTH_UNION
}

impl Outline {
    /// The whole tree, materials resolved.
    pub fn full(tree: &CompiledTree) -> Outline {
        Outline::rooted(tree, tree.root)
    }

    /// The subtree of node `root`, materials resolved from `root` down (the
    /// default material above it). Walks with an explicit queue.
    pub fn rooted(tree: &CompiledTree, root_id: u32) -> Outline {
        let mut o = Outline {
            items: Vec::with_capacity(tree.nodes.len()),
            kids: Vec::with_capacity(tree.links.len()),
        };
        let root = &tree.nodes[root_id as usize];
        let mat = if root.material != INHERIT { root.material } else { 0 };
        o.items.push(Item {
            node: root_id,
            raise: NONE,
            mat,
            first: 0,
            count: 0,
        });
        // Breadth-first: an item's children are allocated together.
        let mut next = 0;
        while next < o.items.len() {
            let it = o.items[next];
            let n = &tree.nodes[it.node as usize];
            let first = o.kids.len() as u32;
            for &c in tree.children(n) {
                let cn = &tree.nodes[c as usize];
                let raise = if raises_children(n.op) && cn.flags & super::flag::EXACT == 0 {
                    c
                } else {
                    NONE
                };
                let mat = if cn.material != INHERIT { cn.material } else { it.mat };
                o.kids.push(o.items.len() as u32);
                o.items.push(Item {
                    node: c,
                    raise,
                    mat,
                    first: 0,
                    count: 0,
                });
            }
            o.items[next].first = first;
            o.items[next].count = n.count;
            next += 1;
        }
        o
    }

    /// Item `i`'s children.
    #[inline]
    pub fn children(&self, i: u32) -> &[u32] {
        let it = &self.items[i as usize];
        &self.kids[it.first as usize..(it.first + it.count) as usize]
    }
}

/// What [`emit`] returns besides the program: where each item's value is
/// complete.
#[derive(Clone, Debug, Default)]
pub struct Marks {
    /// `(pc, item)`, in increasing pc: after the instruction before `pc`
    /// runs, the top of the value stack is `item`'s value as its parent sees
    /// it (raised). Items inside a repetition are not marked.
    pub at: Vec<(u32, u32)>,
}

/// Emits the program of `outline`. With `spans`, unions of more than two
/// children get their entry in [`Program::spans`] (for the accelerators);
/// with `marks`, the end of every item outside a repetition is recorded.
pub fn emit(tree: &CompiledTree, outline: &Outline, spans: bool, marks: Option<&mut Marks>) -> Program {
    let mut p = Program::default();
    emit_into(tree, outline, spans, marks, &mut p, &mut Vec::new());
    p
}

/// [`emit`] into `p`, whose buffers (and the work stack's) are reused: for
/// the cells' build, which emits a program a cell.
pub fn emit_into(
    tree: &CompiledTree,
    outline: &Outline,
    spans: bool,
    mut marks: Option<&mut Marks>,
    p: &mut Program,
    stack: &mut Vec<(u32, u32, u32)>,
) {
    // At most three instructions an item (enter or leaf, fold, raise) and
    // one more to finish an operator: reserved once, not grown.
    p.code.clear();
    p.spans.clear();
    p.code.reserve(4 * outline.items.len());
    if let Some(m) = marks.as_deref_mut() {
        m.at.reserve(outline.items.len());
    }
    let mut depth = Depths::default();
    let mut cur = Depths::default();
    // (item, phase, span): phase 0 = enter, 1 + j = child j returned.
    stack.clear();
    stack.push((0, 0, NO_SPAN));
    // Repetitions open (their items are not marked).
    let mut in_repeat = 0u32;
    let push_val = |cur: &mut Depths, depth: &mut Depths, n: i32| {
        cur.values = (cur.values as i32 + n) as u32;
        depth.values = depth.values.max(cur.values);
    };
    while let Some(&(item, j, span)) = stack.last() {
        let top = stack.len() - 1;
        stack[top].1 += 1;
        let it = outline.items[item as usize];
        let n = &tree.nodes[it.node as usize];
        let kids = outline.children(item);
        let is_leaf = op::is_leaf(n.op);
        if j == 0 {
            // Enter.
            let translated = if n.op == op::TRANSFORM {
                translated_leaf(tree, outline, n, &it)
            } else {
                None
            };
            if let Some(c) = translated {
                p.code
                    .push(Instr::new(kind::TRANSLATED, outline.items[c as usize].mat, it.node));
                push_val(&mut cur, &mut depth, 1);
                if let Some(m) = marks.as_deref_mut().filter(|_| in_repeat == 0) {
                    m.at.push((p.code.len() as u32, c));
                }
            } else if is_leaf {
                p.code.push(Instr::new(kind::LEAF, it.mat, it.node));
                push_val(&mut cur, &mut depth, 1);
            } else if kids.is_empty() {
                p.code.push(Instr::new(kind::EMPTY, it.mat, it.node));
                push_val(&mut cur, &mut depth, 1);
            } else {
                let mut new_span = NO_SPAN;
                let group = spans && kids.len() > 2;
                match n.op {
                    op::UNION if group => {
                        new_span = p.spans.len() as u32;
                        p.code.push(Instr::new(kind::GROUP, new_span, it.node));
                    }
                    op::SMOOTH_UNION if kids.len() > 2 => {
                        if group {
                            new_span = p.spans.len() as u32;
                            p.code.push(Instr::new(kind::GROUP, new_span, it.node));
                        }
                        p.code.push(Instr::new(kind::BLEND, it.mat, it.node));
                        cur.blends += 1;
                        depth.blends = depth.blends.max(cur.blends);
                    }
                    code if op::maps_point(code) => {
                        p.code.push(Instr::new(kind::PUSH, 0, it.node));
                        cur.points += 1;
                        depth.points = depth.points.max(cur.points);
                    }
                    op::REPEAT => {
                        p.code.push(Instr::new(kind::REPEAT, it.mat, it.node));
                        cur.points += 1;
                        depth.points = depth.points.max(cur.points);
                        cur.repeats += 1;
                        depth.repeats = depth.repeats.max(cur.repeats);
                        in_repeat += 1;
                    }
                    _ => {}
                }
                if new_span != NO_SPAN {
                    p.spans.push(it.mat);
                    p.spans.push(0);
                    p.spans.extend(std::iter::repeat_n(0, 2 * kids.len()));
                }
                stack[top].2 = new_span;
                if new_span != NO_SPAN {
                    p.spans[new_span as usize + 2] = p.code.len() as u32;
                }
                stack.push((kids[0], 0, NO_SPAN));
                continue;
            }
        } else if (j as usize) <= kids.len() {
            // Child j - 1 returned.
            let c = j - 1;
            if span != NO_SPAN {
                p.spans[(span + 3 + 2 * c) as usize] = p.code.len() as u32;
            }
            let smooth_nary = n.op == op::SMOOTH_UNION && kids.len() > 2;
            match n.op {
                op::UNION if c > 0 => {
                    p.code.push(Instr::new(kind::MIN, 0, it.node));
                    push_val(&mut cur, &mut depth, -1);
                }
                op::SMOOTH_UNION if smooth_nary => {
                    p.code.push(Instr::new(kind::OFFER, c, it.node));
                    push_val(&mut cur, &mut depth, -1);
                }
                op::SMOOTH_UNION if c == 1 => {
                    p.code.push(Instr::new(kind::SMOOTH2, it.mat, it.node));
                    push_val(&mut cur, &mut depth, -1);
                }
                op::INTERSECT | op::SUBTRACT | op::XOR | op::SMOOTH_INTERSECT | op::SMOOTH_SUBTRACT if c > 0 => {
                    p.code.push(Instr::new(kind::COMBINE, 0, it.node));
                    push_val(&mut cur, &mut depth, -1);
                }
                _ => {}
            }
            if (j as usize) < kids.len() {
                if span != NO_SPAN {
                    p.spans[(span + 2 + 2 * j) as usize] = p.code.len() as u32;
                }
                stack.push((kids[j as usize], 0, NO_SPAN));
                continue;
            }
            // Every child returned: finish the operator.
            match n.op {
                op::SMOOTH_UNION if smooth_nary => {
                    p.code.push(Instr::new(kind::BLEND_END, it.mat, it.node));
                    push_val(&mut cur, &mut depth, 1);
                    cur.blends -= 1;
                }
                code if op::maps_point(code) => {
                    p.code.push(Instr::new(kind::POP, 0, it.node));
                    cur.points -= 1;
                }
                op::ROUND | op::ONION => p.code.push(Instr::new(kind::POST, 0, it.node)),
                op::REPEAT => {
                    let start = stack_start(&p.code, it.node);
                    let back = p.code.len() as u32 - start;
                    p.code.push(Instr::new(kind::REPEAT_NEXT, back, it.node));
                    cur.points -= 1;
                    cur.repeats -= 1;
                    in_repeat -= 1;
                }
                _ => {}
            }
            if span != NO_SPAN {
                p.spans[span as usize + 1] = p.code.len() as u32;
            }
        }
        // The item is complete.
        if it.raise != NONE {
            match p.code.last_mut() {
                // A binary smooth union raised to its own box.
                Some(last) if last.kind() == kind::SMOOTH2 && last.node == it.raise => {
                    *last = Instr::new(kind::SMOOTH2_RAISED, last.arg(), last.node);
                }
                _ => p.code.push(Instr::new(kind::RAISE, 0, it.raise)),
            }
        }
        if let Some(m) = marks.as_deref_mut() {
            if in_repeat == 0 {
                m.at.push((p.code.len() as u32, item));
            }
        }
        stack.pop();
    }
    p.depths = depth;
}

/// The leaf item under item `it` where `it` is a pure translation of a
/// primitive (not a mesh), its node the next one: what [`kind::TRANSLATED`]
/// evaluates in one instruction, with the same operations (the point minus
/// the offset, the primitive, no scale) and so the same bits.
#[inline]
fn translated_leaf(tree: &CompiledTree, outline: &Outline, n: &super::Node, it: &Item) -> Option<u32> {
    if n.op != op::TRANSFORM || n.flags & super::flag::TRANSLATE == 0 || n.params[10] != 1.0 || it.count != 1 {
        return None;
    }
    let c = outline.kids[it.first as usize];
    let ci = &outline.items[c as usize];
    let cn = &tree.nodes[ci.node as usize];
    let fits = ci.node == it.node + 1 && ci.raise == NONE && op::is_leaf(cn.op) && cn.op != op::MESH;
    fits.then_some(c)
}

/// The first instruction of repetition `node`'s body (after its `REPEAT`).
fn stack_start(code: &[Instr], node: u32) -> u32 {
    let at = code
        .iter()
        .rposition(|i| i.kind() == kind::REPEAT && i.node == node)
        .expect("a repetition's start precedes its end");
    at as u32 + 1
}
