// The evaluator of the flat program (compile/program.rs) as field/eval.rs
// runs it, with explicit stacks, operation for operation the same float
// ops in the same order. `shader.rs` instantiates this template twice:
//   eval_begin_d / eval_step_d   the distance (Sample = ())
//   eval_begin_m / eval_step_m   the distance and the blended material
// Lines ending in `//@m` exist only in the material variant, lines ending
// in `//@d` only in the distance variant, and `_V` becomes `_d` or `_m`.
//
// `eval_begin` sets up an evaluation at p; every `eval_step` does one step
// and returns true when the value is in st.rd (and st.rs). A step is one
// instruction (with a point map over a leaf: its PUSH, LEAF and POP), then
// the folds that follow a value (a RAISE, then a MIN, OFFER, SMOOTH2 or
// COMBINE); or, in an accelerated union, a few actions of its BVH walk.
// The render kernel (render.wgsl) is one loop whose every iteration is one
// integrator transition or one evaluator step of each lane, so that a
// dispatch's step budget bounds every lane's loop iterations together, and
// a CPU driver that ends long loops (lavapipe) gets resumable rounds
// (stack_scratch.wgsl); on a GPU the budget is unlimited. The registers
// live in the pixel's State `st` (render.wgsl): the program counter and
// end, the stack depths, the point, the two values on top of the value
// stack (e_r0 the top, e_r1 below it: a left fold of binary operators never
// touches memory), and the accelerated union under way. The stacks
// (stack_*.wgsl), sized by StackLimits and checked on the CPU before upload
// (needs.rs):
//   values       (distance, material), below the two on top  VALUES
//   points       the points of enclosing point maps          POINTS
//   blend frames n-ary smooth unions (accel::Blender)        BLENDS × BLEND_CAP entries
//   repetitions  the nearest cell so far (accel::Nearest)    REPEATS
//   traversal    the BVH walk of one accelerated union       TSTACK
// An accelerated union (GROUP, with its BVH and P_ACCEL) walks its BVH and
// runs each candidate child's span of the program (Program::spans) in
// place, offering the value to its gather; unions inside those spans run
// naive, which gives the same value (the gathers are order independent).

// Blender::offer on blend frame f: insertion into the sorted buffer; when
// full, the farthest is dropped.
fn blend_offer_V(f: u32, d: f32, i: u32, s: Sample) {
    var h = bhead_load(f);
    if d >= h.min + blend_reach(h.node) {
        return;
    }
    h.min = min(h.min, d);
    let base = f * BLEND_CAP;
    var j = h.n;
    if j == BLEND_CAP {
        let e = blend_load(base + j - 1u);
        if !(d < e.d || (d == e.d && i < e.i)) {
            bhead_save(f, h);
            return;
        }
        j -= 1u;
    } else {
        h.n = j + 1u;
    }
    loop {
        budget -= 1;
        if j == 0u {
            break;
        }
        let e = blend_load(base + j - 1u);
        if !(d < e.d || (d == e.d && i < e.i)) {
            break;
        }
        blend_save(base + j, e);
        blend_save_s(base + j, blend_load_s(base + j - 1u)); //@m
        j -= 1u;
    }
    blend_save(base + j, Entry(d, i));
    blend_save_s(base + j, s); //@m
    bhead_save(f, h);
}

// Blender::finish of blend frame f: the sorted entries within reach of the
// nearest, folded with smin.
fn blend_finish_V(f: u32) -> Val {
    let h = bhead_load(f);
    let kk = nodes[h.node].k0.x;
    let cubic = nodes[h.node].k0.y > 0.5;
    var r: Val;
    if h.n == 0u {
        r.d = inf();
        r.s = material(h.mat); //@m
        return r;
    }
    let base = f * BLEND_CAP;
    r.d = blend_load(base).d;
    r.s = blend_load_s(base); //@m
    let lim = h.min + blend_reach(h.node);
    for (var e = 1u; e < h.n; e++) {
        budget -= 1;
        let di = blend_load(base + e).d;
        if di >= lim {
            break;
        }
        let w = smin(r.d, di, kk, cubic);
        r.d = w.x;
        r.s = mat_mix(r.s, blend_load_s(base + e), w.y); //@m
    }
    return r;
}

// SMOOTH2: the Blender of binary smooth union `ni` offered a (child 0) and
// then b (child 1), and finished; no frame is needed for two entries.
fn blend2_V(ni: u32, mat: u32, a: Val, b: Val) -> Val {
    let kk = nodes[ni].k0.x;
    let cubic = nodes[ni].k0.y > 0.5;
    let reach = blend_reach(ni);
    // The entries kept, sorted by (distance, child): e0, e1.
    var e0 = a;
    var e1 = b;
    var n = 0u;
    var lo = inf();
    if !(a.d >= lo + reach) {
        lo = min(lo, a.d);
        n = 1u;
    }
    if !(b.d >= lo + reach) {
        lo = min(lo, b.d);
        if n == 0u {
            e0 = b;
        } else if b.d < a.d {
            e0 = b;
            e1 = a;
        }
        n += 1u;
    }
    var r: Val;
    if n == 0u {
        r.d = inf();
        r.s = material(mat); //@m
        return r;
    }
    r = e0;
    if n == 2u && !(e1.d >= lo + reach) {
        let w = smin(r.d, e1.d, kk, cubic);
        r.d = w.x;
        r.s = mat_mix(r.s, e1.s, w.y); //@m
    }
    return r;
}

// Pushes a value: the top moves down, the second into memory.
fn vpush_V(d: f32, s: Sample) {
    if st.e_vsp >= 2u {
        val_save(st.e_vsp - 2u, st.e_r1);
        val_save_s(st.e_vsp - 2u, st.e_r1s); //@m
    }
    st.e_r1 = st.e_r0;
    st.e_r1s = st.e_r0s; //@m
    st.e_r0 = d;
    st.e_r0s = s; //@m
    st.e_vsp += 1u;
}

// Drops the top value (read it first): the second becomes the top.
fn vdrop_V() {
    st.e_r0 = st.e_r1;
    st.e_r0s = st.e_r1s; //@m
    if st.e_vsp >= 3u {
        st.e_r1 = val_load(st.e_vsp - 3u);
        st.e_r1s = val_load_s(st.e_vsp - 3u); //@m
    }
    st.e_vsp -= 1u;
}

// An evaluation at p0: of the scene's program, or with cells of p0's
// cell's program, or outside the grid of the outside program first.
fn eval_begin_V(p0: vec3<f32>) {
    st.e_pc = 0u;
    st.e_end = params.code_len;
    st.e_out = 0u;
    st.e_vsp = 0u;
    st.e_psp = 0u;
    st.e_bsp = 0u;
    st.e_rsp = 0u;
    st.e_p = p0;
    st.g_on = 0u;
    if params.cell_levels > 0u {
        let c = cell_program(p0);
        if c.x == 1u {
            st.e_pc = c.y;
            st.e_end = c.y + c.z;
        } else if params.cell_outside_len > 0u {
            st.e_pc = params.cell_outside;
            st.e_end = params.cell_outside + params.cell_outside_len;
            st.e_out = 1u;
        }
    }
}

// Runs steps until the program ends (true: the value is in st.rd, and
// st.rs) or the dispatch's budget is spent (false).
fn eval_run_V() -> bool {
    loop {
        if budget <= 0 {
            return false;
        }
        budget -= 1;
        if eval_step_V() {
            return true;
        }
    }
    return false;
}

// One step. Each function with a loop (primitive for meshes, the blend
// buffer's insertion and fold, the BVH walk) and each point computation is
// called from one place: a CPU driver runs every line of a loop body for
// every lane, masked (lavapipe), so the step's cost is the length of its code.
fn eval_step_V() -> bool {
    let use_accel = (params.flags & P_ACCEL) != 0u;
    // What the step asks of the single sites below.
    var leaf = NO_INDEX;       // evaluate this leaf at leaf_q (with material leaf_mat)
    var leaf_q = st.e_p;
    var leaf_map = NO_INDEX;   // ... inside this point map (finished at st.e_p)
    var leaf_mat = 0u;
    var cells = NO_INDEX;      // move st.e_p to cell cells_j of this repetition at cells_q
    var cells_q = st.e_p;
    var cells_j = 0u;
    var finish = NO_INDEX;     // finish this blend frame and push its value
    var offer = NO_INDEX;      // offer (offer_d, offer_i, offer_s) to this blend frame
    var offer_d = 0.0;
    var offer_i = 0u;
    var offer_s = no_material();
    var walk = false;          // walk the accelerated union's BVH
    var folds = false;         // run the folds after the instruction
    if st.e_pc < st.e_end {
        folds = true;
        let ins = prog[st.e_pc];
        let k = ins.x & 0xffu;
        let arg = ins.x >> 8u;
        let ni = ins.y;
        if k == K_RAISE || k == K_MIN || k == K_OFFER || k == K_SMOOTH2 || k == K_SMOOTH2_RAISED || k == K_COMBINE {
            // A fold: below.
        } else if k == K_LEAF {
            st.e_pc += 1u;
            leaf = ni;
            leaf_mat = arg;
        } else if k == K_TRANSLATED {
            // A translated primitive: PUSH, LEAF and POP in one.
            st.e_pc += 1u;
            leaf = ni + 1u;
            leaf_mat = arg;
            leaf_map = ni;
            leaf_q = map_point(ni, st.e_p);
        } else if k == K_PUSH {
            let pc = st.e_pc + 1u;
            let l = prog[min(pc, st.e_end - 1u)];
            let pop = prog[min(pc + 1u, st.e_end - 1u)];
            if pc + 1u < st.e_end && (l.x & 0xffu) == K_LEAF && (pop.x & 0xffu) == K_POP && pop.y == ni {
                // PUSH, LEAF, POP of one point map over a leaf, in place.
                st.e_pc = pc + 2u;
                leaf = l.y;
                leaf_mat = l.x >> 8u;
                leaf_map = ni;
                leaf_q = map_point(ni, st.e_p);
            } else {
                st.e_pc = pc;
                pt_save(st.e_psp, st.e_p);
                st.e_psp += 1u;
                st.e_p = map_point(ni, st.e_p);
            }
        } else if k == K_POP {
            st.e_pc += 1u;
            st.e_psp -= 1u;
            let q = pt_load(st.e_psp);
            st.e_r0 = finish_point(ni, q, st.e_r0);
            st.e_r0s = map_sample(st.e_r0s, map_normal(ni, q, st.e_r0s.n.xyz)); //@m
            st.e_p = q;
        } else if k == K_POST {
            // Round and onion: raise the child, then offset.
            st.e_pc += 1u;
            let n = nodes[ni];
            let d = raise(indices[n.first], st.e_p, st.e_r0);
            if n.op == OP_ONION {
                st.e_r0 = abs(d) - n.k0.x;
                if d < 0.0 { //@m
                    // The shell's inner side faces inwards. //@m
                    st.e_r0s = map_sample(st.e_r0s, vec4<f32>(-st.e_r0s.n.xyz, 1.0)); //@m
                } //@m
            } else {
                // OP_ROUND
                st.e_r0 = d - n.k0.x;
            }
        } else if k == K_GROUP {
            st.e_pc += 1u;
            if use_accel && st.g_on == 0u && nodes[ni].accel != NO_ACCEL {
                // Evaluate the union through its BVH: no instruction runs
                // (end = pc) until a child's span is chosen.
                st.g_on = 1u;
                st.g_node = ni;
                st.g_span = params.spans_base + arg;
                st.g_end = st.e_end;
                st.g_j = NO_INDEX;
                st.g_k = 0u;
                st.g_a = 0u;
                st.g_b = 0u;
                st.g_tsp = 0u;
                let m = indices[st.g_span];
                st.g_d = inf();
                st.g_i = NO_INDEX;
                st.g_mat = material(m); //@m
                if nodes[ni].op == OP_SMOOTH_UNION {
                    bhead_save(st.e_bsp, BlendHead(ni, m, 0u, inf()));
                    st.e_bsp += 1u;
                }
                st.e_end = st.e_pc;
                folds = false;
            }
        } else if k == K_BLEND {
            st.e_pc += 1u;
            bhead_save(st.e_bsp, BlendHead(ni, arg, 0u, inf()));
            st.e_bsp += 1u;
        } else if k == K_BLEND_END {
            st.e_pc += 1u;
            st.e_bsp -= 1u;
            finish = st.e_bsp;
        } else if k == K_REPEAT {
            // The child runs in each cell at p (REPEAT_NEXT); the frame's
            // cell count is set where the cells are computed.
            st.e_pc += 1u;
            pt_save(st.e_psp, st.e_p);
            st.e_psp += 1u;
            rep_save(st.e_rsp, RepFrame(0u, 0u, inf(), NO_INDEX));
            rep_save_s(st.e_rsp, material(arg)); //@m
            st.e_rsp += 1u;
            cells = ni;
        } else if k == K_REPEAT_NEXT {
            // Nearest::offer with the cell's index; the next cell, or done.
            let d = st.e_r0;
            var r = rep_load(st.e_rsp - 1u);
            if d < r.d || (d == r.d && r.j < r.i) {
                r.d = d;
                r.i = r.j;
                rep_save_s(st.e_rsp - 1u, st.e_r0s); //@m
            }
            vdrop_V();
            r.j += 1u;
            let q = pt_load(st.e_psp - 1u);
            if r.j < r.m {
                rep_save(st.e_rsp - 1u, r);
                cells = ni;
                cells_q = q;
                cells_j = r.j;
                st.e_pc -= arg;
                folds = false;
            } else {
                st.e_pc += 1u;
                st.e_rsp -= 1u;
                st.e_psp -= 1u;
                st.e_p = q;
                vpush_V(r.d, rep_load_s(st.e_rsp)); //@m
                vpush_V(r.d, no_material()); //@d
            }
        } else {
            // K_EMPTY: an empty union.
            st.e_pc += 1u;
            vpush_V(inf(), material(arg)); //@m
            vpush_V(inf(), no_material()); //@d
        }
    } else if st.g_on == 1u {
        // The accelerated union between two children: below.
    } else if st.g_on == 2u {
        // Every child that can change the union's value was offered.
        if nodes[st.g_node].op == OP_UNION {
            vpush_V(st.g_d, st.g_mat); //@m
            vpush_V(st.g_d, no_material()); //@d
        } else {
            st.e_bsp -= 1u;
            finish = st.e_bsp;
        }
        st.e_pc = indices[st.g_span + 1u];
        st.e_end = st.g_end;
        st.g_on = 0u;
        folds = true;
    } else {
        if st.e_out == 1u {
            // Outside the grid (field/cells.rs outside_run): the root's
            // unbounded children alone answer where no finite child can
            // reach; else the full program runs.
            st.e_out = 0u;
            let v = st.e_r0;
            let gap = box_distance(params.cell_finite_min.xyz, params.cell_finite_max.xyz, st.e_p);
            let margin = CELL_MARGIN * (gap + abs(v)) + params.cell_size.w;
            if !(v + params.cell_origin.w < gap - margin) {
                st.e_pc = 0u;
                st.e_end = params.code_len;
                st.e_vsp = 0u;
                return false;
            }
        }
        // The program's value (eval.rs run_with: or nothing, +∞).
        if st.e_vsp > 0u {
            st.rd = st.e_r0;
            st.rs = st.e_r0s; //@m
        } else {
            st.rd = inf();
            st.rs = material(0u); //@m
        }
        return true;
    }

    if leaf != NO_INDEX {
        let n = nodes[leaf];
        var d = primitive(n.op, n.k0, n.k1, n.k2, leaf_q);
        var s = material(leaf_mat); //@m
        if n.op == OP_MESH && n.k0.y > 0.5 { //@m
            // Smooth shading: the normal at the closest point. //@m
            s.n = vec4<f32>(mesh_shading_normal(u32(n.k0.x), leaf_q), 1.0); //@m
        } //@m
        if leaf_map != NO_INDEX {
            d = finish_point(leaf_map, st.e_p, d);
            s = map_sample(s, map_normal(leaf_map, st.e_p, s.n.xyz)); //@m
        }
        vpush_V(d, s); //@m
        vpush_V(d, no_material()); //@d
    }
    if cells != NO_INDEX {
        let c = repeat_cells_of(cells, cells_q);
        if cells_j == 0u {
            var r = rep_load(st.e_rsp - 1u);
            r.m = c.n.x * c.n.y * c.n.z;
            rep_save(st.e_rsp - 1u, r);
        }
        st.e_p = repeat_point(cells_q, nodes[cells].k0.xyz, c, cells_j);
    }
    if finish != NO_INDEX {
        let r = blend_finish_V(finish);
        vpush_V(r.d, r.s);
    }

    // The folds: a value raised to its box distance (a bound), then folded
    // into its parent.
    let up = prog[min(st.e_pc, st.e_end - 1u)];
    if folds && st.e_pc < st.e_end && (up.x & 0xffu) == K_RAISE {
        st.e_pc += 1u;
        let bd = box_distance(nodes[up.y].bmin.xyz, nodes[up.y].bmax.xyz, st.e_p);
        if bd > 0.0 {
            st.e_r0 = max(st.e_r0, bd);
        }
    }
    let fold = prog[min(st.e_pc, st.e_end - 1u)];
    let fk = fold.x & 0xffu;
    let fi = fold.y;
    if !folds || st.e_pc >= st.e_end {
        // Nothing follows.
    } else if fk == K_MIN {
        // Nearest: the first of equal children stays.
        st.e_pc += 1u;
        if st.e_r0 < st.e_r1 {
            st.e_r1 = st.e_r0;
            st.e_r1s = st.e_r0s; //@m
        }
        vdrop_V();
    } else if fk == K_OFFER {
        st.e_pc += 1u;
        offer = st.e_bsp - 1u;
        offer_d = st.e_r0;
        offer_i = fold.x >> 8u;
        offer_s = st.e_r0s; //@m
        vdrop_V();
    } else if fk == K_SMOOTH2 || fk == K_SMOOTH2_RAISED {
        st.e_pc += 1u;
        var a: Val;
        var b: Val;
        a.d = st.e_r1;
        b.d = st.e_r0;
        a.s = st.e_r1s; //@m
        b.s = st.e_r0s; //@m
        let r = blend2_V(fi, fold.x >> 8u, a, b);
        st.e_r1 = r.d;
        st.e_r1s = r.s; //@m
        if fk == K_SMOOTH2_RAISED {
            // Its RAISE in one: the blend raised to the node's box distance.
            let bd = box_distance(nodes[fi].bmin.xyz, nodes[fi].bmax.xyz, st.e_p);
            if bd > 0.0 {
                st.e_r1 = max(st.e_r1, bd);
            }
        }
        vdrop_V();
    } else if fk == K_COMBINE {
        st.e_pc += 1u;
        let e = st.e_r0;
        let d = st.e_r1;
        let n = nodes[fi];
        let kk = n.k0.x;
        let cubic = n.k0.y > 0.5;
        var r: vec2<f32>;
        if n.op == OP_INTERSECT {
            r = op_intersect(d, e);
        } else if n.op == OP_SUBTRACT {
            r = op_intersect(d, -e);
        } else if n.op == OP_XOR {
            r = op_xor(d, e);
        } else if n.op == OP_SMOOTH_INTERSECT {
            r = smax(d, e, kk, cubic);
        } else {
            // OP_SMOOTH_SUBTRACT
            r = smax(d, -e, kk, cubic);
        }
        st.e_r1 = r.x;
        // The subtracted child's surface faces into it; xor's sides are //@m
        // not tracked (the gradient shades them). //@m
        var t = st.e_r0s; //@m
        if n.op == OP_SUBTRACT || n.op == OP_SMOOTH_SUBTRACT { //@m
            t = map_sample(t, vec4<f32>(-t.n.xyz, 1.0)); //@m
        } //@m
        st.e_r1s = mat_mix(st.e_r1s, t, r.y); //@m
        if n.op == OP_XOR { //@m
            st.e_r1s = map_sample(st.e_r1s, vec4<f32>(0.0)); //@m
        } //@m
        vdrop_V();
    }
    if st.g_on == 1u && st.e_pc >= st.e_end && offer == NO_INDEX {
        // The accelerated union (accel/mod.rs Accels::query, far = ∞): take
        // the value of the child whose span just ended, then walk to the next.
        if st.g_j != NO_INDEX {
            let d = st.e_r0;
            if nodes[st.g_node].op == OP_UNION {
                if d < st.g_d || (d == st.g_d && st.g_j < st.g_i) {
                    st.g_d = d;
                    st.g_i = st.g_j;
                    st.g_mat = st.e_r0s; //@m
                }
            } else {
                offer = st.e_bsp - 1u;
                offer_d = d;
                offer_i = st.g_j;
                offer_s = st.e_r0s; //@m
            }
            vdrop_V();
            st.g_j = NO_INDEX;
        }
        walk = true;
    }
    if offer != NO_INDEX {
        blend_offer_V(offer, offer_d, offer_i, offer_s);
    }

    if walk {
        // Towards the next child of the accelerated union (the always list,
        // then bvh.rs Bvh::query): a few actions, each counted.
        let n = nodes[st.g_node];
        let u = unions[n.accel];
        var next = NO_INDEX;
        for (var action = 0u; action < WALK_ACTIONS; action++) {
            budget -= 1;
            var cut = st.g_d;
            if n.op == OP_SMOOTH_UNION {
                cut = bhead_load(st.e_bsp - 1u).min + blend_reach(st.g_node);
            }
            if st.g_k < u.always_count {
                next = indices[params.always_base + u.always_first + st.g_k];
                st.g_k += 1u;
                break;
            } else if st.g_k == u.always_count {
                // Start the walk at the root.
                st.g_k += 1u;
                if u.root != NO_ACCEL {
                    let r = bvh[u.root];
                    tstack_save(0u, Entry(box_distance(r.bmin, r.bmax, st.e_p), u.root));
                    st.g_tsp = 1u;
                }
            } else if st.g_a < st.g_b {
                // Query::offer: the leaf's next child, unless its box is too far.
                let j = indices[params.items_base + st.g_a];
                st.g_a += 1u;
                let c = indices[n.first + j];
                if !beyond(box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, st.e_p), cut) {
                    next = j;
                    break;
                }
            } else if st.g_tsp > 0u {
                st.g_tsp -= 1u;
                let top = tstack_load(st.g_tsp);
                if !beyond(top.d, cut) {
                    let bn = bvh[top.i];
                    if bn.count > 0u {
                        st.g_a = bn.offset;
                        st.g_b = bn.offset + bn.count;
                    } else {
                        let l = top.i + 1u;
                        let r = bn.offset;
                        let dl = box_distance(bvh[l].bmin, bvh[l].bmax, st.e_p);
                        let dr = box_distance(bvh[r].bmin, bvh[r].bmax, st.e_p);
                        // The nearer child is visited first (pushed last).
                        var near = Entry(dl, l);
                        var far = Entry(dr, r);
                        if dl > dr {
                            near = Entry(dr, r);
                            far = Entry(dl, l);
                        }
                        if !beyond(far.d, cut) {
                            tstack_save(st.g_tsp, far);
                            st.g_tsp = min(st.g_tsp + 1u, TSTACK);
                        }
                        if !beyond(near.d, cut) {
                            tstack_save(st.g_tsp, near);
                            st.g_tsp = min(st.g_tsp + 1u, TSTACK);
                        }
                    }
                }
            } else {
                // The walk is over: the next step finishes the gather.
                st.g_on = 2u;
                break;
            }
        }
        if next != NO_INDEX {
            st.g_j = next;
            st.e_pc = indices[st.g_span + 2u + 2u * next];
            st.e_end = indices[st.g_span + 3u + 2u * next];
        }
    }
    return false;
}
