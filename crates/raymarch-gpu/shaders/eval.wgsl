// The evaluator of the compiled node array: compile/eval.rs without
// recursion. `shader.rs` instantiates this template twice:
//   eval_d(p) -> f32          the distance (Sample = ())
//   eval_m(p) -> Surf         the distance and the blended material
// Lines ending in `//@m` exist only in the material variant, lines ending
// in `//@d` only in the distance variant, and `_V` becomes `_d` or `_m`.
//
// The stack machine. Primitives are evaluated in place; every operator
// node pushes a frame (arrays f_* indexed by the stack pointer) and is then
// stepped: a step either calls a child (sets c_node, c_p, c_mat and goes to
// CALL) or returns (pops, leaves its value in rd / rs and goes to RET). The
// parent is stepped again with the child's value. Limits, checked on the
// CPU before upload (see layout.rs):
//   MAX_DEPTH    operator nodes on any root-to-leaf path
//   BLEND_SLOTS  is_smooth unions on any path (each holds a sorted buffer of
//                BLEND_CAP children, compile/gather.rs Blender)
//   TSTACK       BVH traversal entries of all the accelerated unions on any
//                path (one shared stack; a union's entries sit above its
//                parent's and are gone when it returns)

fn eval_V(root: u32, p0: vec3<f32>) -> RET_V {
    var nbl = 0u;

    let use_accel = (params.flags & P_ACCEL) != 0u;
    var sp = 0u;
    var mode = MODE_CALL;
    var c_node = root;
    var c_p = p0;
    var c_mat = 0u;
    var rd = 0.0;
    var rs: Material; //@m

    loop {
        if mode == MODE_CALL {
            let op = nodes[c_node].op;
            let nm = nodes[c_node].material;
            let mat = select(c_mat, nm, nm != INHERIT);
            if op < PRIM_LAST {
                let n = nodes[c_node];
                rd = primitive(op, n.k0, n.k1, n.k2, c_p);
                rs = material(mat); //@m
                mode = MODE_RET;
            } else {
                if sp >= MAX_DEPTH {
                    // Refused on the CPU before upload; never reached.
                    return FAIL_V;
                }
                f_node[sp] = c_node;
                f_mat[sp] = mat;
                f_p[sp] = c_p;
                f_k[sp] = 0u;
                f_j[sp] = 0u;
                f_i[sp] = 0xffffffffu;
                f_d[sp] = inf();
                f_x[sp] = 0.0;
                f_s[sp] = material(mat); //@m
                if op == OP_SMOOTH_UNION {
                    f_i[sp] = 0u;
                    f_bl[sp] = nbl * BLEND_CAP;
                    nbl += 1u;
                }
                sp += 1u;
                mode = MODE_STEP;
            }
        }
        if mode == MODE_RET && sp == 0u {
            break;
        }
        let top = sp - 1u;
        let has = mode == MODE_RET;
        let ni = f_node[top];
        let op = nodes[ni].op;
        let kids = nodes[ni].first;
        let count = nodes[ni].count;
        let p = f_p[top];
        let mat = f_mat[top];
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
                let j = f_j[top];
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
                    if d < f_d[top] || (d == f_d[top] && j < f_i[top]) {
                        f_d[top] = d;
                        f_i[top] = j;
                        f_s[top] = rs; //@m
                    }
                } else if d < f_d[top] + reach {
                    // Blender::offer: insertion into the sorted buffer.
                    f_d[top] = min(f_d[top], d);
                    let base = f_bl[top];
                    var at = f_i[top];
                    var keep = true;
                    if at == BLEND_CAP {
                        let l = base + at - 1u;
                        keep = d < bl_d[l] || (d == bl_d[l] && j < bl_i[l]);
                        at -= 1u;
                    } else {
                        f_i[top] = at + 1u;
                    }
                    if keep {
                        loop {
                            if at == 0u {
                                break;
                            }
                            let l = base + at - 1u;
                            if !(d < bl_d[l] || (d == bl_d[l] && j < bl_i[l])) {
                                break;
                            }
                            bl_d[l + 1u] = bl_d[l];
                            bl_i[l + 1u] = bl_i[l];
                            bl_s[l + 1u] = bl_s[l]; //@m
                            at -= 1u;
                        }
                        bl_d[base + at] = d;
                        bl_i[base + at] = j;
                        bl_s[base + at] = rs; //@m
                    }
                }
            }
            // The next child to evaluate, if any.
            var next = 0xffffffffu;
            let accel = nodes[ni].accel;
            if !use_accel || accel == NO_ACCEL {
                if f_k[top] < count {
                    next = f_k[top];
                    f_k[top] += 1u;
                }
            } else {
                let u = unions[accel];
                if f_k[top] < u.always_count {
                    next = indices[params.always_base + u.always_first + f_k[top]];
                    f_k[top] += 1u;
                } else {
                    if f_k[top] == u.always_count {
                        // Start the traversal (accel/bvh.rs Bvh::query, far = ∞).
                        f_k[top] += 1u;
                        f_t[top] = tsp;
                        f_a[top] = 0u;
                        f_b[top] = 0u;
                        if u.root != NO_ACCEL && tsp < TSTACK {
                            let r = bvh[u.root];
                            ts_node[tsp] = u.root;
                            ts_d[tsp] = box_distance(r.bmin, r.bmax, p);
                            tsp += 1u;
                        }
                    }
                    loop {
                        let cut = f_d[top] + reach;
                        if f_a[top] < f_b[top] {
                            // Query::offer: a leaf's children, unless their box is too far.
                            let j = indices[params.items_base + f_a[top]];
                            f_a[top] += 1u;
                            let c = indices[kids + j];
                            let bd = box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p);
                            if bd < cut {
                                next = j;
                                break;
                            }
                            continue;
                        }
                        if tsp == f_t[top] {
                            break;
                        }
                        tsp -= 1u;
                        let i = ts_node[tsp];
                        if ts_d[tsp] >= cut {
                            continue;
                        }
                        let bn = bvh[i];
                        if bn.count > 0u {
                            f_a[top] = bn.offset;
                            f_b[top] = bn.offset + bn.count;
                            continue;
                        }
                        let l = i + 1u;
                        let r = bn.offset;
                        let dl = box_distance(bvh[l].bmin, bvh[l].bmax, p);
                        let dr = box_distance(bvh[r].bmin, bvh[r].bmax, p);
                        var near_n = l;
                        var near_d = dl;
                        var far_n = r;
                        var far_d = dr;
                        if dl > dr {
                            near_n = r;
                            near_d = dr;
                            far_n = l;
                            far_d = dl;
                        }
                        if far_d < cut && tsp < TSTACK {
                            ts_node[tsp] = far_n;
                            ts_d[tsp] = far_d;
                            tsp += 1u;
                        }
                        if near_d < cut && tsp < TSTACK {
                            ts_node[tsp] = near_n;
                            ts_d[tsp] = near_d;
                            tsp += 1u;
                        }
                    }
                }
            }
            if next != 0xffffffffu {
                f_j[top] = next;
                c_node = indices[kids + next];
                c_p = p;
                c_mat = mat;
                mode = MODE_CALL;
            } else if !is_smooth {
                rd = f_d[top];
                rs = f_s[top]; //@m
            } else {
                // Blender::finish: fold the sorted children within reach of the nearest.
                let base = f_bl[top];
                let n = f_i[top];
                nbl -= 1u;
                if n == 0u {
                    rd = inf();
                    rs = material(mat); //@m
                } else {
                    var d = bl_d[base];
                    rs = bl_s[base]; //@m
                    let lim = f_d[top] + reach;
                    for (var e = 1u; e < n; e++) {
                        let di = bl_d[base + e];
                        if di >= lim {
                            break;
                        }
                        let r = smin(d, di, kk, cubic);
                        d = r.x;
                        rs = mat_mix(rs, bl_s[base + e], r.y); //@m
                    }
                    rd = d;
                }
            }
        } else if op == OP_INTERSECT || op == OP_SUBTRACT || op == OP_XOR || op == OP_SMOOTH_INTERSECT
            || op == OP_SMOOTH_SUBTRACT {
            if has {
                if f_k[top] == 1u {
                    f_d[top] = rd;
                    f_s[top] = rs; //@m
                } else {
                    let kk = nodes[ni].k0.x;
                    let cubic = nodes[ni].k0.y > 0.5;
                    let d = f_d[top];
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
                    f_d[top] = r.x;
                    f_s[top] = mat_mix(f_s[top], rs, r.y); //@m
                }
            }
            if f_k[top] < count {
                c_node = indices[kids + f_k[top]];
                f_k[top] += 1u;
                c_p = p;
                c_mat = mat;
                mode = MODE_CALL;
            } else {
                rd = f_d[top];
                rs = f_s[top]; //@m
            }
        } else if op == OP_REPEAT {
            let spacing = nodes[ni].k0.xyz;
            let cnt = vec3<f32>(nodes[ni].k0.w, nodes[ni].k1.x, nodes[ni].k1.y);
            let cells = repeat_cells(p, spacing, cnt);
            if has {
                // Nearest::offer with the cell's index.
                let j = f_k[top] - 1u;
                if rd < f_d[top] || (rd == f_d[top] && j < f_i[top]) {
                    f_d[top] = rd;
                    f_i[top] = j;
                    f_s[top] = rs; //@m
                }
            }
            if f_k[top] < cells.n.x * cells.n.y * cells.n.z {
                c_p = repeat_point(p, spacing, cells, f_k[top]);
                f_k[top] += 1u;
                c_node = indices[kids];
                c_mat = mat;
                mode = MODE_CALL;
            } else {
                rd = f_d[top];
                rs = f_s[top]; //@m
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
                    f_x[top] = c.w;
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
                } else if op == OP_ROUND {
                    rd = rd - k0.x;
                } else if op == OP_ONION {
                    rd = abs(rd) - k0.x;
                } else if op == OP_TWIST || op == OP_BEND {
                    rd = rd / k0.z;
                    if f_x[top] > 0.0 {
                        rd = max(rd, f_x[top]);
                    }
                }
            }
        }
        if mode == MODE_RET {
            sp -= 1u;
        }
    }
    return RESULT_V;
}
