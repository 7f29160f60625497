// The evaluator of the flat program (compile/program.rs) as field/eval.rs
// runs it: a loop over the instructions, with explicit stacks, operation
// for operation the same float ops in the same order. `shader.rs`
// instantiates this template twice:
//   eval_begin_d / eval_run_d   the distance (Sample = ())
//   eval_begin_m / eval_run_m   the distance and the blended material
// Lines ending in `//@m` exist only in the material variant, lines ending
// in `//@d` only in the distance variant, and `_V` becomes `_d` or `_m`.
//
// `eval_begin` sets up an evaluation at p; `eval_run` runs instructions
// until the program ends (true: the value is in st.rd, and st.rs) or the
// dispatch's step budget is spent (false: the registers are in the pixel's
// State `st`, render.wgsl, the stacks in stack_*.wgsl, and a later dispatch
// resumes; see stack_scratch.wgsl). On a GPU the budget is unlimited and
// `eval_run` is one plain loop. The stacks, sized by StackLimits (checked on
// the CPU before upload, needs.rs):
//   values       (distance, material)                    VALUES
//   points       the points of enclosing point maps       POINTS
//   blend frames n-ary smooth unions (accel::Blender)     BLENDS × BLEND_CAP entries
//   repetitions  the nearest cell so far (accel::Nearest) REPEATS
//   traversal    the BVH walk of one accelerated union    TSTACK
// An accelerated union (GROUP, with its BVH and P_ACCEL) walks its BVH and
// runs each candidate child's span of the program (Program::spans) in
// place, offering the value to its gather; unions inside those spans run
// naive, which gives the same value (the gathers are order independent).

// Blender::offer on blend frame f: insertion into the sorted buffer; when
// full, the farthest is dropped.
fn blend_offer_V(f: u32, d: f32, i: u32, s: Material) {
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

// An evaluation of the scene's program at p0.
fn eval_begin_V(p0: vec3<f32>) {
    st.e_base = 0u;
    st.e_pc = 0u;
    st.e_end = params.code_len;
    st.e_vsp = 0u;
    st.e_psp = 0u;
    st.e_bsp = 0u;
    st.e_rsp = 0u;
    st.e_p = p0;
    st.g_on = 0u;
}

fn eval_run_V() -> bool {
    let use_accel = (params.flags & P_ACCEL) != 0u;
    let base = st.e_base;
    var pc = st.e_pc;
    var end = st.e_end;
    var vsp = st.e_vsp;
    var psp = st.e_psp;
    var bsp = st.e_bsp;
    var rsp = st.e_rsp;
    var p = st.e_p;
    // The accelerated union under way (g_on): its node, spans, the end of
    // the run it interrupted, the child being run (g_j), progress through
    // the always list and the walk (g_k), the BVH leaf cursor (g_a..g_b),
    // the traversal stack depth, and for a hard union the nearest so far
    // (a smooth union gathers in a blend frame).
    var g_on = st.g_on;
    var g_node = st.g_node;
    var g_span = st.g_span;
    var g_end = st.g_end;
    var g_j = st.g_j;
    var g_k = st.g_k;
    var g_a = st.g_a;
    var g_b = st.g_b;
    var g_tsp = st.g_tsp;
    var g_d = st.g_d;
    var g_i = st.g_i;
    var g_mat = st.g_mat; //@m
    var done = false;
    loop {
        if budget <= 0 {
            break;
        }
        budget -= 1;
        if pc < end {
            let ins = prog[pc];
            pc += 1u;
            let k = ins.x & 0xffu;
            let arg = ins.x >> 8u;
            let ni = ins.y;
            if k == K_LEAF {
                let n = nodes[ni];
                val_save(vsp, primitive(n.op, n.k0, n.k1, n.k2, p));
                val_save_s(vsp, material(arg)); //@m
                vsp += 1u;
            } else if k == K_PUSH {
                pt_save(psp, p);
                psp += 1u;
                p = map_point(ni, p);
            } else if k == K_POP {
                psp -= 1u;
                let q = pt_load(psp);
                val_save(vsp - 1u, finish_point(ni, q, val_load(vsp - 1u)));
                p = q;
            } else if k == K_POST {
                // Round and onion: raise the child, then offset.
                let n = nodes[ni];
                let d = raise(indices[n.first], p, val_load(vsp - 1u));
                if n.op == OP_ONION {
                    val_save(vsp - 1u, abs(d) - n.k0.x);
                } else {
                    // OP_ROUND
                    val_save(vsp - 1u, d - n.k0.x);
                }
            } else if k == K_RAISE {
                let bd = box_distance(nodes[ni].bmin.xyz, nodes[ni].bmax.xyz, p);
                if bd > 0.0 {
                    val_save(vsp - 1u, max(val_load(vsp - 1u), bd));
                }
            } else if k == K_MIN {
                // Nearest: the first of equal children stays.
                vsp -= 1u;
                let b = val_load(vsp);
                if b < val_load(vsp - 1u) {
                    val_save(vsp - 1u, b);
                    val_save_s(vsp - 1u, val_load_s(vsp)); //@m
                }
            } else if k == K_COMBINE {
                vsp -= 1u;
                let e = val_load(vsp);
                let d = val_load(vsp - 1u);
                let n = nodes[ni];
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
                val_save(vsp - 1u, r.x);
                val_save_s(vsp - 1u, mat_mix(val_load_s(vsp - 1u), val_load_s(vsp), r.y)); //@m
            } else if k == K_SMOOTH2 {
                vsp -= 1u;
                var a: Val;
                var b: Val;
                a.d = val_load(vsp - 1u);
                b.d = val_load(vsp);
                a.s = val_load_s(vsp - 1u); //@m
                b.s = val_load_s(vsp); //@m
                let r = blend2_V(ni, arg, a, b);
                val_save(vsp - 1u, r.d);
                val_save_s(vsp - 1u, r.s); //@m
            } else if k == K_GROUP {
                if use_accel && g_on == 0u && nodes[ni].accel != NO_ACCEL {
                    // Evaluate the union through its BVH: no instruction runs
                    // (end = pc) until a child's span is chosen below.
                    g_on = 1u;
                    g_node = ni;
                    g_span = params.spans_base + arg;
                    g_end = end;
                    g_j = NO_INDEX;
                    g_k = 0u;
                    g_a = 0u;
                    g_b = 0u;
                    g_tsp = 0u;
                    let leaf = indices[g_span];
                    g_d = inf();
                    g_i = NO_INDEX;
                    g_mat = material(leaf); //@m
                    if nodes[ni].op == OP_SMOOTH_UNION {
                        bhead_save(bsp, BlendHead(ni, leaf, 0u, inf()));
                        bsp += 1u;
                    }
                    end = pc;
                }
            } else if k == K_BLEND {
                bhead_save(bsp, BlendHead(ni, arg, 0u, inf()));
                bsp += 1u;
            } else if k == K_OFFER {
                vsp -= 1u;
                blend_offer_V(bsp - 1u, val_load(vsp), arg, val_load_s(vsp)); //@m
                blend_offer_V(bsp - 1u, val_load(vsp), arg, no_material()); //@d
            } else if k == K_BLEND_END {
                bsp -= 1u;
                let r = blend_finish_V(bsp);
                val_save(vsp, r.d);
                val_save_s(vsp, r.s); //@m
                vsp += 1u;
            } else if k == K_REPEAT {
                // The cells at p; the child runs in each (REPEAT_NEXT).
                let c = repeat_cells_of(ni, p);
                pt_save(psp, p);
                psp += 1u;
                rep_save(rsp, RepFrame(0u, c.n.x * c.n.y * c.n.z, inf(), NO_INDEX));
                rep_save_s(rsp, material(arg)); //@m
                rsp += 1u;
                p = repeat_point(p, nodes[ni].k0.xyz, c, 0u);
            } else if k == K_REPEAT_NEXT {
                // Nearest::offer with the cell's index; the next cell, or done.
                vsp -= 1u;
                let d = val_load(vsp);
                var r = rep_load(rsp - 1u);
                if d < r.d || (d == r.d && r.j < r.i) {
                    r.d = d;
                    r.i = r.j;
                    rep_save_s(rsp - 1u, val_load_s(vsp)); //@m
                }
                r.j += 1u;
                let q = pt_load(psp - 1u);
                if r.j < r.m {
                    rep_save(rsp - 1u, r);
                    p = repeat_point(q, nodes[ni].k0.xyz, repeat_cells_of(ni, q), r.j);
                    pc = pc - 1u - arg;
                } else {
                    rsp -= 1u;
                    psp -= 1u;
                    p = q;
                    val_save(vsp, r.d);
                    val_save_s(vsp, rep_load_s(rsp)); //@m
                    vsp += 1u;
                }
            } else {
                // K_EMPTY: an empty union.
                val_save(vsp, inf());
                val_save_s(vsp, material(arg)); //@m
                vsp += 1u;
            }
        } else if g_on != 0u {
            // The accelerated union (accel/mod.rs Accels::query, far = ∞):
            // take the value of the child just run, then one action towards
            // the next child (the always list, then bvh.rs Bvh::query), or
            // finish the gather and go on after the union.
            let n = nodes[g_node];
            let hard = n.op == OP_UNION;
            if g_j != NO_INDEX {
                vsp -= 1u;
                let d = val_load(vsp);
                if hard {
                    if d < g_d || (d == g_d && g_j < g_i) {
                        g_d = d;
                        g_i = g_j;
                        g_mat = val_load_s(vsp); //@m
                    }
                } else {
                    blend_offer_V(bsp - 1u, d, g_j, val_load_s(vsp)); //@m
                    blend_offer_V(bsp - 1u, d, g_j, no_material()); //@d
                }
                g_j = NO_INDEX;
            }
            var cut = g_d;
            if !hard {
                cut = bhead_load(bsp - 1u).min + blend_reach(g_node);
            }
            let u = unions[n.accel];
            var next = NO_INDEX;
            if g_k < u.always_count {
                next = indices[params.always_base + u.always_first + g_k];
                g_k += 1u;
            } else if g_k == u.always_count {
                // Start the walk at the root.
                g_k += 1u;
                if u.root != NO_ACCEL {
                    let r = bvh[u.root];
                    tstack_save(0u, Entry(box_distance(r.bmin, r.bmax, p), u.root));
                    g_tsp = 1u;
                }
            } else if g_a < g_b {
                // Query::offer: the leaf's next child, unless its box is too far.
                let j = indices[params.items_base + g_a];
                g_a += 1u;
                let c = indices[n.first + j];
                if !beyond(box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p), cut) {
                    next = j;
                }
            } else if g_tsp > 0u {
                g_tsp -= 1u;
                let top = tstack_load(g_tsp);
                if !beyond(top.d, cut) {
                    let bn = bvh[top.i];
                    if bn.count > 0u {
                        g_a = bn.offset;
                        g_b = bn.offset + bn.count;
                    } else {
                        let l = top.i + 1u;
                        let r = bn.offset;
                        let dl = box_distance(bvh[l].bmin, bvh[l].bmax, p);
                        let dr = box_distance(bvh[r].bmin, bvh[r].bmax, p);
                        // The nearer child is visited first (pushed last).
                        var near = Entry(dl, l);
                        var far = Entry(dr, r);
                        if dl > dr {
                            near = Entry(dr, r);
                            far = Entry(dl, l);
                        }
                        if !beyond(far.d, cut) {
                            tstack_save(g_tsp, far);
                            g_tsp = min(g_tsp + 1u, TSTACK);
                        }
                        if !beyond(near.d, cut) {
                            tstack_save(g_tsp, near);
                            g_tsp = min(g_tsp + 1u, TSTACK);
                        }
                    }
                }
            } else {
                // Every child that can change the value was offered.
                if hard {
                    val_save(vsp, g_d);
                    val_save_s(vsp, g_mat); //@m
                } else {
                    bsp -= 1u;
                    let r = blend_finish_V(bsp);
                    val_save(vsp, r.d);
                    val_save_s(vsp, r.s); //@m
                }
                vsp += 1u;
                pc = base + indices[g_span + 1u];
                end = g_end;
                g_on = 0u;
            }
            if next != NO_INDEX {
                g_j = next;
                pc = base + indices[g_span + 2u + 2u * next];
                end = base + indices[g_span + 3u + 2u * next];
            }
        } else {
            done = true;
            break;
        }
    }
    st.e_pc = pc;
    st.e_end = end;
    st.e_vsp = vsp;
    st.e_psp = psp;
    st.e_bsp = bsp;
    st.e_rsp = rsp;
    st.e_p = p;
    st.g_on = g_on;
    st.g_node = g_node;
    st.g_span = g_span;
    st.g_end = g_end;
    st.g_j = g_j;
    st.g_k = g_k;
    st.g_a = g_a;
    st.g_b = g_b;
    st.g_tsp = g_tsp;
    st.g_d = g_d;
    st.g_i = g_i;
    st.g_mat = g_mat; //@m
    if done {
        // The program's value (eval.rs run_with: or nothing, +∞).
        if vsp > 0u {
            st.rd = val_load(vsp - 1u);
            st.rs = val_load_s(vsp - 1u); //@m
        } else {
            st.rd = inf();
            st.rs = material(0u); //@m
        }
    }
    return done;
}
