// The evaluator of the compiled node array: compile/eval.rs without
// recursion, as a coroutine. `shader.rs` instantiates this template twice:
//   eval_begin_d / eval_step_d   the distance (Sample = ())
//   eval_begin_m / eval_step_m   the distance and the blended material
// Lines ending in `//@m` exist only in the material variant, lines ending
// in `//@d` only in the distance variant, and `_V` becomes `_d` or `_m`.
//
// The stack machine. `eval_begin` sets up an evaluation at p; every
// `eval_step` does one step and returns true when the value is in st.rd
// (and st.rs). Its state lives in the pixel's State `st` (render.wgsl), so
// that the render kernel can suspend an evaluation anywhere between steps
// and resume it in a later dispatch (stack_scratch.wgsl). Primitives are
// evaluated in place. An operator node gets a frame: the live frame (the
// node being stepped) is st.fr_*, its suspended ancestors sit in the frame
// stack of stack.wgsl (saved on a call, restored on a return). A step
// either calls a child (sets st.c_node, c_p, c_mat: mode CALL) or returns
// (leaves its value in st.rd / rs: mode RET); the parent is then stepped
// with the child's value; or, during a long BVH walk, asks to be stepped
// again (mode STEP). Limits, checked on the CPU before upload (layout.rs):
//   MAX_DEPTH    operator nodes on any root-to-leaf path
//   BLEND_SLOTS  smooth unions on any path (each holds a sorted buffer of
//                BLEND_CAP children, compile/gather.rs Blender)
//   TSTACK       BVH traversal entries of all the accelerated unions on any
//                path (one shared stack; a union's entries sit above its
//                parent's and are gone when it returns)

fn eval_begin_V(root: u32, p0: vec3<f32>) {
    st.e_sp = 0u;
    st.e_live = 0u;
    st.e_tsp = 0u;
    st.e_nbl = 0u;
    st.e_mode = MODE_CALL;
    st.c_node = root;
    st.c_p = p0;
    st.c_mat = 0u;
}

fn eval_step_V() -> bool {
    let use_accel = (params.flags & P_ACCEL) != 0u;
    var sp = st.e_sp;
    var live = st.e_live != 0u;
    var tsp = st.e_tsp;
    var nbl = st.e_nbl;
    var mode = st.e_mode;
    var c_node = st.c_node;
    var c_p = st.c_p;
    var c_mat = st.c_mat;
    var rd = st.rd;
    var rs = st.rs; //@m
    // The live frame.
    var fr_node = st.fr_node;
    var fr_mat = st.fr_mat;
    var fr_p = st.fr_p;
    var fr_k = st.fr_k;   // progress: children called, cells done, BVH phase
    var fr_j = st.fr_j;   // position of the child being evaluated
    var fr_i = st.fr_i;   // Nearest: index of the nearest; Blender: entries
    var fr_a = st.fr_a;   // BVH leaf cursor
    var fr_b = st.fr_b;   // BVH leaf end
    var fr_t = st.fr_t;   // BVH traversal stack base
    var fr_bl = st.fr_bl; // smooth union: first entry of its blend slot
    var fr_d = st.fr_d;   // accumulated distance / nearest / blender min
    var fr_x = st.fr_x;   // twist and bend: distance outside the cylinder
    var fr_s = st.fr_s; //@m
    var done = false;

    {
        if mode == MODE_CALL {
            let op = nodes[c_node].op;
            let nm = nodes[c_node].material;
            let mat = select(c_mat, nm, nm != INHERIT);
            // A transform over a primitive (most children of a large union) is
            // evaluated in place too: the same arithmetic as its frame would do.
            var leaf = c_node;
            var q = c_p;
            var scale = 1.0;
            var leaf_mat = mat;
            if op == OP_TRANSFORM {
                let c = indices[nodes[c_node].first];
                if nodes[c].op < PRIM_LAST || nodes[c].op == OP_MESH {
                    let t = nodes[c_node];
                    q = quat_rotate(t.k0, c_p - vec3<f32>(t.k1.x, t.k1.y, t.k1.z)) / vec3<f32>(t.k1.w, t.k2.x, t.k2.y);
                    scale = t.k2.z;
                    leaf = c;
                    let cm = nodes[c].material;
                    leaf_mat = select(mat, cm, cm != INHERIT);
                }
            }
            let leaf_op = nodes[leaf].op;
            if leaf_op < PRIM_LAST || leaf_op == OP_MESH {
                let n = nodes[leaf];
                rd = primitive(leaf_op, n.k0, n.k1, n.k2, q);
                if leaf != c_node {
                    rd = rd * scale;
                }
                rs = material(leaf_mat); //@m
                mode = MODE_RET;
                if !live {
                    done = true;
                }
            } else {
                if live {
                    if sp + 1u >= MAX_DEPTH {
                        // Refused on the CPU before upload; never reached.
                        st.rd = inf();
                        st.e_live = 0u;
                        return true;
                    }
                    frame_save(sp, Frame(fr_node, fr_mat, fr_k, fr_j, fr_i, fr_a, fr_b, fr_t, fr_bl, fr_d, fr_x, fr_p));
                    frame_save_s(sp, fr_s); //@m
                    sp += 1u;
                }
                live = true;
                fr_node = c_node;
                fr_mat = mat;
                fr_p = c_p;
                fr_k = 0u;
                fr_j = 0u;
                fr_i = 0xffffffffu;
                fr_d = inf();
                fr_x = 0.0;
                fr_s = material(mat); //@m
                if op == OP_SMOOTH_UNION {
                    fr_i = 0u;
                    fr_bl = min(nbl, BLEND_SLOTS - 1u) * BLEND_CAP;
                    nbl += 1u;
                }
                mode = MODE_STEP;
            }
        }
    }
    if !done {
        let has = mode == MODE_RET;
        let ni = fr_node;
        let op = nodes[ni].op;
        let kids = nodes[ni].first;
        let count = nodes[ni].count;
        let p = fr_p;
        let mat = fr_mat;
        // Unless a branch below calls a child, the frame returns (rd, rs).
        mode = MODE_RET;

        if op == OP_UNION || op == OP_SMOOTH_UNION {
            let is_smooth = op == OP_SMOOTH_UNION;
            let kk = nodes[ni].k0.x;
            let cubic = nodes[ni].k0.y > 0.5;
            var support = 4.0;
            if cubic {
                support = 6.0;
            }
            let reach = select(0.0, support * kk, is_smooth);
            if has {
                // CompiledSdf::union_child: a bound is raised to its box distance.
                let j = fr_j;
                let c = indices[kids + j];
                var d = rd;
                if (nodes[c].flags & FLAG_EXACT) == 0u {
                    let bd = box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p);
                    if bd > 0.0 {
                        d = max(d, bd);
                    }
                }
                if !is_smooth {
                    // Nearest::offer
                    if d < fr_d || (d == fr_d && j < fr_i) {
                        fr_d = d;
                        fr_i = j;
                        fr_s = rs; //@m
                    }
                } else if d < fr_d + reach {
                    // Blender::offer: insertion into the sorted buffer; when
                    // full, the farthest is dropped.
                    fr_d = min(fr_d, d);
                    let base = fr_bl;
                    var at = fr_i;
                    var keep = true;
                    if at == BLEND_CAP {
                        let e = blend_load(base + at - 1u);
                        keep = d < e.d || (d == e.d && j < e.i);
                        at -= 1u;
                    } else {
                        fr_i = at + 1u;
                    }
                    if keep {
                        loop {
                            budget -= 1;
                            if at == 0u {
                                break;
                            }
                            let e = blend_load(base + at - 1u);
                            if !(d < e.d || (d == e.d && j < e.i)) {
                                break;
                            }
                            blend_save(base + at, e);
                            blend_save_s(base + at, blend_load_s(base + at - 1u)); //@m
                            at -= 1u;
                        }
                        blend_save(base + at, Entry(d, j));
                        blend_save_s(base + at, rs); //@m
                    }
                }
            }
            // The next child to evaluate, if any.
            var next = 0xffffffffu;
            var walking = false;
            let accel = nodes[ni].accel;
            if !use_accel || accel == NO_ACCEL {
                if fr_k < count {
                    next = fr_k;
                    fr_k += 1u;
                }
            } else {
                let u = unions[accel];
                if fr_k < u.always_count {
                    next = indices[params.always_base + u.always_first + fr_k];
                    fr_k += 1u;
                } else {
                    if fr_k == u.always_count {
                        // Start the traversal (accel/bvh.rs Bvh::query, far = ∞).
                        fr_k += 1u;
                        fr_t = tsp;
                        fr_a = 0u;
                        fr_b = 0u;
                        if u.root != NO_ACCEL {
                            let r = bvh[u.root];
                            tstack_save(tsp, Entry(box_distance(r.bmin, r.bmax, p), u.root));
                            tsp = min(tsp + 1u, TSTACK);
                        }
                    }
                    // At most BVH_ACTIONS visits per step; then the frame is stepped again.
                    var actions = 0u;
                    loop {
                        budget -= 1;
                        actions += 1u;
                        if actions > BVH_ACTIONS {
                            walking = true;
                            break;
                        }
                        let cut = fr_d + reach;
                        if fr_a < fr_b {
                            // Query::offer: a leaf's children, unless their box is too far.
                            let j = indices[params.items_base + fr_a];
                            fr_a += 1u;
                            let c = indices[kids + j];
                            let bd = box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p);
                            if !beyond(bd, cut) {
                                next = j;
                                break;
                            }
                            continue;
                        }
                        if tsp == fr_t {
                            break;
                        }
                        tsp -= 1u;
                        let top = tstack_load(tsp);
                        if beyond(top.d, cut) {
                            continue;
                        }
                        let bn = bvh[top.i];
                        if bn.count > 0u {
                            fr_a = bn.offset;
                            fr_b = bn.offset + bn.count;
                            continue;
                        }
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
                            tstack_save(tsp, far);
                            tsp = min(tsp + 1u, TSTACK);
                        }
                        if !beyond(near.d, cut) {
                            tstack_save(tsp, near);
                            tsp = min(tsp + 1u, TSTACK);
                        }
                    }
                }
            }
            if walking {
                mode = MODE_STEP;
            } else if next != 0xffffffffu {
                fr_j = next;
                c_node = indices[kids + next];
                c_p = p;
                c_mat = mat;
                mode = MODE_CALL;
            } else if !is_smooth {
                rd = fr_d;
                rs = fr_s; //@m
            } else {
                // Blender::finish: fold the sorted children within reach of the nearest.
                let base = fr_bl;
                let n = fr_i;
                nbl -= 1u;
                if n == 0u {
                    rd = inf();
                    rs = material(mat); //@m
                } else {
                    var d = blend_load(base).d;
                    rs = blend_load_s(base); //@m
                    let lim = fr_d + reach;
                    for (var e = 1u; e < n; e++) {
                        budget -= 1;
                        let di = blend_load(base + e).d;
                        if di >= lim {
                            break;
                        }
                        let r = smin(d, di, kk, cubic);
                        d = r.x;
                        rs = mat_mix(rs, blend_load_s(base + e), r.y); //@m
                    }
                    rd = d;
                }
            }
        } else if op == OP_INTERSECT || op == OP_SUBTRACT || op == OP_XOR || op == OP_SMOOTH_INTERSECT
            || op == OP_SMOOTH_SUBTRACT {
            if has {
                if fr_k == 1u {
                    fr_d = rd;
                    fr_s = rs; //@m
                } else {
                    let kk = nodes[ni].k0.x;
                    let cubic = nodes[ni].k0.y > 0.5;
                    let d = fr_d;
                    var r: vec2<f32>;
                    if op == OP_INTERSECT {
                        r = op_intersect(d, rd);
                    } else if op == OP_SUBTRACT {
                        r = op_intersect(d, -rd);
                    } else if op == OP_XOR {
                        r = op_xor(d, rd);
                    } else if op == OP_SMOOTH_INTERSECT {
                        r = smax(d, rd, kk, cubic);
                    } else {
                        r = smax(d, -rd, kk, cubic);
                    }
                    fr_d = r.x;
                    fr_s = mat_mix(fr_s, rs, r.y); //@m
                }
            }
            if fr_k < count {
                c_node = indices[kids + fr_k];
                fr_k += 1u;
                c_p = p;
                c_mat = mat;
                mode = MODE_CALL;
            } else {
                rd = fr_d;
                rs = fr_s; //@m
            }
        } else if op == OP_REPEAT {
            let spacing = nodes[ni].k0.xyz;
            let cnt = vec3<f32>(nodes[ni].k0.w, nodes[ni].k1.x, nodes[ni].k1.y);
            let child = indices[kids];
            let center = (nodes[child].bmin.xyz + nodes[child].bmax.xyz) * 0.5;
            let cells = repeat_cells(p, spacing, cnt, center);
            if has {
                // Nearest::offer with the cell's index.
                let j = fr_k - 1u;
                if rd < fr_d || (rd == fr_d && j < fr_i) {
                    fr_d = rd;
                    fr_i = j;
                    fr_s = rs; //@m
                }
            }
            if fr_k < cells.n.x * cells.n.y * cells.n.z {
                c_p = repeat_point(p, spacing, cells, fr_k);
                fr_k += 1u;
                c_node = child;
                c_mat = mat;
                mode = MODE_CALL;
            } else {
                rd = fr_d;
                rs = fr_s; //@m
            }
        } else {
            // Unary operators: move the point, call the child, adjust its value.
            let k0 = nodes[ni].k0;
            let k1 = nodes[ni].k1;
            let k2 = nodes[ni].k2;
            if !has {
                var q = p;
                if op == OP_TRANSFORM {
                    q = quat_rotate(k0, p - vec3<f32>(k1.x, k1.y, k1.z)) / vec3<f32>(k1.w, k2.x, k2.y);
                } else if op == OP_ELONGATE {
                    q = elongate(p, k0.xyz);
                } else if op == OP_MIRROR {
                    q = mirror(p, k0.xyz);
                } else if op == OP_TWIST || op == OP_BEND {
                    let twisting = op == OP_TWIST;
                    let c = radial_clamp(p, twisting, k0.y);
                    fr_x = c.w;
                    if twisting {
                        q = twist(c.xyz, k0.x);
                    } else {
                        q = bend(c.xyz, k0.x);
                    }
                }
                c_node = indices[kids];
                c_p = q;
                c_mat = mat;
                mode = MODE_CALL;
            } else {
                if op == OP_TRANSFORM {
                    rd = rd * k2.z;
                } else if op == OP_ROUND || op == OP_ONION {
                    // CompiledSdf::union_child: a bound is raised to its box distance.
                    let c = indices[kids];
                    if (nodes[c].flags & FLAG_EXACT) == 0u {
                        let bd = box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p);
                        if bd > 0.0 {
                            rd = max(rd, bd);
                        }
                    }
                    if op == OP_ROUND {
                        rd = rd - k0.x;
                    } else {
                        rd = abs(rd) - k0.x;
                    }
                } else if op == OP_TWIST || op == OP_BEND {
                    rd = rd / k0.z;
                    if fr_x > 0.0 {
                        rd = max(rd, fr_x);
                    }
                }
            }
        }
        if mode == MODE_RET {
            // The live frame returns: resume its parent, if any.
            if sp == 0u {
                done = true;
            } else {
                sp -= 1u;
                let f = frame_load(sp);
                fr_node = f.node;
                fr_mat = f.mat;
                fr_k = f.k;
                fr_j = f.j;
                fr_i = f.i;
                fr_a = f.a;
                fr_b = f.b;
                fr_t = f.t;
                fr_bl = f.bl;
                fr_d = f.d;
                fr_x = f.x;
                fr_p = f.p;
                fr_s = frame_load_s(sp); //@m
            }
        }
    }
    st.e_sp = sp;
    st.e_live = select(0u, 1u, live);
    st.e_tsp = tsp;
    st.e_nbl = nbl;
    st.e_mode = mode;
    st.c_node = c_node;
    st.c_p = c_p;
    st.c_mat = c_mat;
    st.rd = rd;
    st.rs = rs; //@m
    st.fr_node = fr_node;
    st.fr_mat = fr_mat;
    st.fr_p = fr_p;
    st.fr_k = fr_k;
    st.fr_j = fr_j;
    st.fr_i = fr_i;
    st.fr_a = fr_a;
    st.fr_b = fr_b;
    st.fr_t = fr_t;
    st.fr_bl = fr_bl;
    st.fr_d = fr_d;
    st.fr_x = fr_x;
    st.fr_s = fr_s; //@m
    return done;
}
