// One invocation per pixel: the CPU integrator (render/mod.rs) with the
// same camera (camera.rs), sphere tracing (march.rs) and shading (shade.rs).
// Colour is written linear, after exposure; tone mapping is done on the CPU.

struct Ray {
    o: vec3<f32>,
    d: vec3<f32>,
}

// Camera::ray through image position (x, y) in pixels.
fn camera_ray(x: f32, y: f32) -> Ray {
    let w = f32(params.width);
    let h = f32(params.height);
    let aspect = params.cam_right.w;
    let u = 2.0 * x / w - 1.0;
    let v = 1.0 - 2.0 * y / h;
    var r: Ray;
    if params.cam_pos.w < 0.5 {
        let t = params.cam_fwd.w;
        r.o = params.cam_pos.xyz;
        r.d = normalize(params.cam_fwd.xyz + u * t * aspect * params.cam_right.xyz + v * t * params.cam_up.xyz);
    } else {
        let hh = params.cam_up.w;
        r.o = params.cam_pos.xyz + u * hh * aspect * params.cam_right.xyz + v * hh * params.cam_up.xyz;
        r.d = params.cam_fwd.xyz;
    }
    return r;
}

// Footprint::at
fn footprint(t: f32) -> f32 {
    return max(params.march.x * t + params.march.y, 1e-5);
}

// march::Approach::start: the ground plane's root along the ray, or its
// entry into the near box grown by twice the footprint at the box's far
// side, whichever comes first; +inf when it meets neither.
fn approach_start(r: Ray) -> f32 {
    let t_ground = ground_root(r);
    let lo = params.approach_min.xyz;
    let hi = params.approach_max.xyz;
    let far = length(r.o - (lo + hi) * 0.5) + 0.5 * length(hi - lo);
    let grow = 2.0 * footprint(far) / params.misc.x;
    let span = ray_box(r, lo - vec3<f32>(grow), hi + vec3<f32>(grow));
    var t_near = inf();
    if span.x <= span.y {
        t_near = span.x;
    }
    return min(t_ground, t_near);
}

// march::Approach::shadow_end: a shadow ray that does not head for the
// ground ends where it leaves the near box (at once when it never enters it).
fn approach_shadow_end(r: Ray) -> f32 {
    if dot(r.d, params.ground.xyz) < 0.0 {
        return inf();
    }
    let span = ray_box(r, params.approach_min.xyz, params.approach_max.xyz);
    if span.x > span.y {
        return 0.0;
    }
    return span.y;
}

// march::Approach::leave: where the ray leaves the near box grown by twice
// the footprint at t_end (0 when it never enters it), and where it meets the
// ground (+inf when it heads up); past the exit only the ground remains.
fn approach_leave(r: Ray, t_end: f32) -> vec2<f32> {
    let grow = 2.0 * footprint(t_end) / params.misc.x;
    let span = ray_box(r, params.approach_min.xyz - vec3<f32>(grow), params.approach_max.xyz + vec3<f32>(grow));
    var exit = 0.0;
    if span.x <= span.y {
        exit = span.y;
    }
    return vec2<f32>(exit, ground_root(r));
}

// march::Approach::ground_root: where the ray meets the ground (0 from below
// it, +inf when it heads up).
fn ground_root(r: Ray) -> f32 {
    let n = params.ground.xyz;
    let above = dot(r.o, n) - params.ground.w;
    let towards = dot(r.d, n);
    if above <= 0.0 {
        return 0.0;
    } else if towards < 0.0 {
        return -above / towards;
    }
    return inf();
}

// march::ray_box: entry and exit distances, or x > y when the ray misses.
fn ray_box(r: Ray, lo: vec3<f32>, hi: vec3<f32>) -> vec2<f32> {
    let inv = 1.0 / r.d;
    var t0 = 0.0;
    var t1 = inf();
    for (var a = 0; a < 3; a++) {
        if abs(inv[a]) >= inf() {
            if r.o[a] < lo[a] || r.o[a] > hi[a] {
                return vec2<f32>(1.0, 0.0);
            }
            continue;
        }
        var ta = (lo[a] - r.o[a]) * inv[a];
        var tb = (hi[a] - r.o[a]) * inv[a];
        if ta > tb {
            let s = ta;
            ta = tb;
            tb = s;
        }
        t0 = max(t0, ta);
        t1 = min(t1, tb);
        if t0 > t1 {
            return vec2<f32>(1.0, 0.0);
        }
    }
    return vec2<f32>(t0, t1);
}

fn normalize_or_zero(v: vec3<f32>) -> vec3<f32> {
    let rcp = 1.0 / length(v);
    if rcp > 0.0 && rcp < inf() {
        return v * rcp;
    }
    return vec3<f32>(0.0);
}

fn pow5(x: f32) -> f32 {
    let x2 = x * x;
    return x2 * x2 * x;
}

// shade::brdf: Lambert + GGX (Trowbridge–Reitz D, Smith–Schlick G, Schlick F), times π.
fn brdf(m: Sample, n: vec3<f32>, v: vec3<f32>, l: vec3<f32>) -> vec3<f32> {
    let color = m.a.xyz;
    let roughness = m.a.w;
    let metallic = m.b.x;
    let nl = dot(n, l);
    if nl <= 0.0 {
        return vec3<f32>(0.0);
    }
    let h = normalize_or_zero(v + l);
    let nv = max(dot(n, v), 1e-4);
    let nh = max(dot(n, h), 0.0);
    let vh = max(dot(v, h), 0.0);
    let a = max(roughness * roughness, 1e-3);
    let a2 = a * a;
    let dd = nh * nh * (a2 - 1.0) + 1.0;
    let d = a2 / (PI * dd * dd);
    let kk = (roughness + 1.0) * (roughness + 1.0) / 8.0;
    let g = (nv / (nv * (1.0 - kk) + kk)) * (nl / (nl * (1.0 - kk) + kk));
    let f0 = vec3<f32>(0.04) * (1.0 - metallic) + color * metallic;
    let f = f0 + (vec3<f32>(1.0) - f0) * pow5(1.0 - vh);
    let spec = f * (d * g / max(4.0 * nv * nl, 1e-4));
    let diffuse = (vec3<f32>(1.0) - f) * (1.0 - metallic) * color / PI;
    return (diffuse + spec) * (PI * nl);
}

// Environment::sky
fn sky(d: vec3<f32>) -> vec3<f32> {
    let t = sqrt(clamp(d.y, 0.0, 1.0));
    return params.horizon.xyz * (1.0 - t) + params.zenith.xyz * t;
}


fn at(r: Ray, t: f32) -> vec3<f32> {
    return r.o + r.d * t;
}

// The tetrahedron of shade::normal.
fn tetra(i: u32) -> vec3<f32> {
    if i == 0u {
        return vec3<f32>(1.0, -1.0, -1.0);
    }
    if i == 1u {
        return vec3<f32>(-1.0, -1.0, 1.0);
    }
    if i == 2u {
        return vec3<f32>(-1.0, 1.0, -1.0);
    }
    return vec3<f32>(1.0, 1.0, 1.0);
}

// Everything a pixel's computation holds between two steps: the integrator's
// variables and the evaluator's (eval.wgsl). It lives in the private `st`,
// so that the kernel can stop after any step and, with stack_scratch.wgsl,
// store it and resume in the next dispatch. Booleans are u32 (the struct is
// also stored in a buffer).
struct State {
    // The integrator.
    ph: u32,            // phase, PH_*
    k: u32,             // ray: sample k, or the AOV ray when k == samples
    ev: u32,            // evaluation under way: EV_NONE, EV_D, EV_M
    d: f32,             // the distance at the last point asked for
    ray_o: vec3<f32>,
    ray_d: vec3<f32>,
    t: f32,
    t_prev: f32,
    d_prev: f32,
    t_end: f32,
    clear_at: u32,      // the step from which the clearance test may run again
    t_leave: f32,       // march::Approach::leave: where the ray leaves the near box,
    t_ground: f32,      // and where it then meets the ground
    omega: f32,
    steps: u32,
    hit: u32,
    // The refinement (Marcher::refine): a = (t, d) outside, b = the sample
    // before it or the bracket's inside end, the Illinois weights, which
    // side moved last, whether b is inside, evaluations, tolerance, and the
    // point asked for.
    r_a: vec2<f32>,
    r_b: vec2<f32>,
    r_w: vec2<f32>,
    r_side: i32,
    r_bracket: u32,
    r_n: u32,
    r_sil: u32,         // a silhouette: keep the march's point
    r_t0: f32,          // the march's point, t + d
    r_pred: f32,        // the secant line's value at r_next
    r_has_pred: u32,    // whether a secant predicted it
    r_tol: f32,
    r_next: f32,
    p: vec3<f32>,
    h: f32,
    tap: u32,
    nrm: vec3<f32>,
    m: Sample,
    origin: vec3<f32>,
    li: u32,
    l: vec3<f32>,
    rad: vec3<f32>,
    direct: vec3<f32>,
    lit_l: array<vec3<f32>, MAX_LIT>,
    lit_e: array<vec3<f32>, MAX_LIT>,
    nlit: u32,
    s_res: f32,
    s_ph: f32,
    s_t: f32,
    s_max: f32,
    s_k: f32,
    s_steps: u32,
    ao: f32,
    occ: f32,
    sca: f32,
    sum: vec3<f32>,
    px: Pixel,
    // The evaluator (eval.wgsl): where it is in the program, the stack
    // depths, the point, the two values on top, the result, and the
    // accelerated union under way.
    e_pc: u32,
    e_end: u32,
    e_out: u32,
    e_vsp: u32,
    e_psp: u32,
    e_bsp: u32,
    e_rsp: u32,
    e_p: vec3<f32>,
    e_r0: f32,
    e_r1: f32,
    e_r0s: Sample,
    e_r1s: Sample,
    rd: f32,
    rs: Sample,
    g_on: u32,
    g_node: u32,
    g_span: u32,
    g_end: u32,
    g_j: u32,
    g_k: u32,
    g_a: u32,
    g_b: u32,
    g_tsp: u32,
    g_d: f32,
    g_i: u32,
    g_mat: Sample,
}

var<private> st: State;
// Steps left in this dispatch (stack_scratch.wgsl); inner loops count too.
var<private> budget: i32;

// The pixel's phases, one transition per step:
//   SAMPLE  set up the next ray: a sample of the stratified grid, or the
//           pixel-centre AOV ray after the samples
//   MARCH   Marcher::march
//   REFINE  Marcher::refine: the hit moved onto the surface
//   HIT     after the march: sky, or start the normal
//   NORMAL  shade::normal (four taps)
//   MATERIAL the blended material and the shading normal at the hit (eval_m)
//   LIGHT   the next light of Integrator::radiance
//   SHADOW  shade::soft_shadow towards it
//   AO      shade::ambient_occlusion (five taps)
//   SHADE   BRDF of the lit lights, ambient, emission, fog
const PH_SAMPLE: u32 = 0u;
const PH_MARCH: u32 = 1u;
const PH_HIT: u32 = 2u;
const PH_NORMAL: u32 = 3u;
const PH_MATERIAL: u32 = 4u;
const PH_LIGHT: u32 = 5u;
const PH_SHADOW: u32 = 6u;
const PH_AO: u32 = 7u;
const PH_SHADE: u32 = 8u;
const PH_END: u32 = 9u;
const PH_REFINE: u32 = 10u;

const EV_NONE: u32 = 0u;
const EV_D: u32 = 1u;
const EV_M: u32 = 2u;

// Asks for the distance at q: the next steps evaluate it into st.d.
fn ask(q: vec3<f32>) {
    eval_begin_d(q);
    st.ev = EV_D;
}

fn start_pixel() {
    st.ph = PH_SAMPLE;
    st.k = 0u;
    st.ev = EV_NONE;
    st.sum = vec3<f32>(0.0);
    st.px.color = vec3<f32>(0.0);
    st.px.depth = inf();
    st.px.normal = vec3<f32>(0.0);
    st.px.steps = 0u;
}

// The refinement's next point into st.r_next (Marcher::refine's loop head);
// false when it is done (converged, or out of evaluations).
fn refine_next() -> bool {
    if st.r_n >= REFINE_EVALS {
        return false;
    }
    let a = st.r_a;
    let b = st.r_b;
    var next: f32;
    st.r_has_pred = 0u;
    if st.r_bracket != 0u {
        let fa = st.r_w.x * a.y;
        let fb = st.r_w.y * b.y;
        next = a.x + fa * (b.x - a.x) / (fa - fb);
    } else {
        let slope = (a.y - b.y) / (a.x - b.x);
        var secant = a.x + a.y;
        if a.x > b.x && slope < 0.0 {
            secant = a.x - a.y / slope;
        }
        next = clamp(secant, a.x + a.y, a.x + REFINE_STRETCH * a.y);
        if a.x > b.x && slope < 0.0 {
            st.r_has_pred = 1u;
            st.r_pred = a.y + slope * (next - a.x);
        }
    }
    let step = next - a.x;
    // !(finite) || |step| <= tol, written so that NaN and ±∞ stop too.
    if !(abs(step) <= 3.40282347e38) || abs(step) <= st.r_tol {
        return false;
    }
    st.r_next = next;
    return true;
}

// The refined t (Marcher::refine's return): the march's point for a
// silhouette, else the outside point nearest the surface.
fn refine_result() -> f32 {
    if st.r_sil != 0u {
        return st.r_t0;
    }
    return st.r_a.x;
}

// Takes the distance dn at st.r_next; false when the refinement is done.
fn refine_take(dn: f32) -> bool {
    st.r_n += 1u;
    let next = st.r_next;
    if st.r_has_pred != 0u && abs(dn - st.r_pred) > 0.5 * st.r_a.y {
        // The field is not the secant's line: a silhouette (see Marcher::refine).
        st.r_sil = 1u;
        return false;
    }
    if dn >= 0.0 {
        if st.r_bracket != 0u {
            st.r_a = vec2<f32>(next, dn);
            st.r_w.x = 1.0;
            if st.r_side > 0 {
                st.r_w.y *= 0.5;
            }
            st.r_side = 1;
        } else if dn >= st.r_a.y * REFINE_FALL {
            // Not approaching: a silhouette (refine_result keeps the march's point).
            st.r_sil = 1u;
            return false;
        } else {
            st.r_b = st.r_a;
            st.r_a = vec2<f32>(next, dn);
        }
        if dn == 0.0 {
            return false;
        }
    } else {
        st.r_b = vec2<f32>(next, dn);
        st.r_w.y = 1.0;
        if st.r_bracket != 0u && st.r_side < 0 {
            st.r_w.x *= 0.5;
        }
        st.r_side = -1;
        st.r_bracket = 1u;
    }
    if st.r_bracket != 0u && st.r_b.x - st.r_a.x <= st.r_tol {
        return false;
    }
    return true;
}

// ---------------------------------------------------------------- clearance
// The bounds of the scene's program over a box (field/interval.rs): each
// value an interval (lo, hi); the booleans and blends at their operands'
// bounds, the primitives by their formulas' interval extensions.

// length(max(q, 0)) + min(max(q), 0) for q from lo to hi.
fn iv_box_q(lo: vec3<f32>, hi: vec3<f32>) -> vec2<f32> {
    return vec2<f32>(length(max(lo, vec3<f32>(0.0))) + min(max3(lo), 0.0),
                     length(max(hi, vec3<f32>(0.0))) + min(max3(hi), 0.0));
}

fn iv_box_q2(lo: vec2<f32>, hi: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(length(max(lo, vec2<f32>(0.0))) + min(max(lo.x, lo.y), 0.0),
                     length(max(hi, vec2<f32>(0.0))) + min(max(hi.x, hi.y), 0.0));
}

// Primitive ni over the box of centre c and half extents e of its frame.
fn iv_primitive(ni: u32, c: vec3<f32>, e: vec3<f32>) -> vec2<f32> {
    let n = nodes[ni];
    let a = abs(c);
    let alo = max(a - e, vec3<f32>(0.0));
    let ahi = a + e;
    if n.op == PRIM_PLANE {
        let v = dot(n.k0.xyz, c) - n.k0.w;
        let w = dot(abs(n.k0.xyz), e);
        return vec2<f32>(v - w, v + w);
    }
    if n.op == PRIM_SPHERE {
        return vec2<f32>(length(alo), length(ahi)) - n.k0.x;
    }
    if n.op == PRIM_BOX {
        return iv_box_q(alo - n.k0.xyz, ahi - n.k0.xyz);
    }
    if n.op == PRIM_ROUND_BOX {
        let q = n.k0.xyz - vec3<f32>(n.k0.w);
        return iv_box_q(alo - q, ahi - q) - n.k0.w;
    }
    if n.op == PRIM_INFINITE_CYLINDER {
        return vec2<f32>(length(alo.xz), length(ahi.xz)) - n.k0.x;
    }
    // PRIM_CYLINDER
    return iv_box_q2(vec2<f32>(length(alo.xz) - n.k0.x, alo.y - n.k0.y),
                     vec2<f32>(length(ahi.xz) - n.k0.x, ahi.y - n.k0.y));
}

// d raised to the box distance of (bmin, bmax) where it is positive: per
// axis the gap is convex, least at the box's middle clamped into the box
// (lo, hi), greatest at an end.
fn iv_raise(bmin: vec3<f32>, bmax: vec3<f32>, lo: vec3<f32>, hi: vec3<f32>, d: vec2<f32>) -> vec2<f32> {
    let mid = clamp(0.5 * (bmin + bmax), lo, hi);
    let near = length(max(max(bmin - mid, mid - bmax), vec3<f32>(0.0)));
    let far = length(max(max(max(bmin - lo, lo - bmax), max(bmin - hi, hi - bmax)), vec3<f32>(0.0)));
    var r = d;
    if near > 0.0 {
        r.x = max(r.x, near);
    }
    if far > 0.0 {
        r.y = max(r.y, far);
    }
    return r;
}

fn iv_abs(d: vec2<f32>) -> vec2<f32> {
    if d.x >= 0.0 {
        return d;
    }
    if d.y <= 0.0 {
        return vec2<f32>(-d.y, -d.x);
    }
    return vec2<f32>(0.0, max(d.y, -d.x));
}

// The binary smooth union's value (accel::blend_pair).
fn iv_pair(a: f32, b: f32, k: f32, cubic: bool) -> f32 {
    let lo = min(a, b);
    let hi = max(a, b);
    if lo == inf() {
        return inf();
    }
    var support = 4.0;
    if cubic {
        support = 6.0;
    }
    if hi < lo + support * k {
        return smin(lo, hi, k, cubic).x;
    }
    return lo;
}

// The lower bound of the scene's program over the box of the segment a..b
// (Marcher::clear), when params.flags has P_CLEAR (field::interval::bounded).
fn clear_lo(a: vec3<f32>, b: vec3<f32>) -> f32 {
    var vals: array<vec2<f32>, CLEAR_VALUES>;
    var cs: array<vec3<f32>, CLEAR_POINTS>;
    var es: array<vec3<f32>, CLEAR_POINTS>;
    var v = 0u;
    var q = 0u;
    var c = 0.5 * (a + b);
    var e = 0.5 * abs(b - a);
    for (var pc = 0u; pc < params.code_len; pc += 1u) {
        let ins = prog[pc];
        let k = ins.x & 0xffu;
        let ni = ins.y;
        let n = nodes[ni];
        if k == K_LEAF {
            vals[v] = iv_primitive(ni, c, e);
            v += 1u;
        } else if k == K_TRANSLATED {
            // A translated primitive: its leaf over the moved box.
            vals[v] = iv_primitive(ni + 1u, c - n.k1.xyz, e);
            v += 1u;
        } else if k == K_PUSH {
            // A transform: the centre maps, the extents through |R⁻¹| / |s|.
            cs[q] = c;
            es[q] = e;
            q += 1u;
            let s = vec3<f32>(n.k1.w, n.k2.x, n.k2.y);
            let x = abs(quat_rotate(n.k0, vec3<f32>(1.0, 0.0, 0.0)));
            let y = abs(quat_rotate(n.k0, vec3<f32>(0.0, 1.0, 0.0)));
            let z = abs(quat_rotate(n.k0, vec3<f32>(0.0, 0.0, 1.0)));
            c = quat_rotate(n.k0, c - n.k1.xyz) / s;
            e = (x * e.x + y * e.y + z * e.z) / abs(s);
        } else if k == K_POP {
            q -= 1u;
            c = cs[q];
            e = es[q];
            vals[v - 1u] = vals[v - 1u] * n.k2.z;
        } else if k == K_POST {
            let child = nodes[indices[n.first]];
            var d = vals[v - 1u];
            if (child.flags & FLAG_EXACT) == 0u {
                d = iv_raise(child.bmin.xyz, child.bmax.xyz, c - e, c + e, d);
            }
            if n.op == OP_ONION {
                d = iv_abs(d);
            }
            vals[v - 1u] = d - n.k0.x;
        } else if k == K_RAISE {
            vals[v - 1u] = iv_raise(n.bmin.xyz, n.bmax.xyz, c - e, c + e, vals[v - 1u]);
        } else if k == K_MIN || k == K_SMOOTH2 || k == K_SMOOTH2_RAISED || k == K_COMBINE {
            v -= 1u;
            let x = vals[v - 1u];
            let y = vals[v];
            let cubic = n.k0.y > 0.5;
            var r = vec2<f32>(min(x.x, y.x), min(x.y, y.y));
            if k == K_SMOOTH2 || k == K_SMOOTH2_RAISED {
                r = vec2<f32>(iv_pair(x.x, y.x, n.k0.x, cubic), iv_pair(x.y, y.y, n.k0.x, cubic));
                if k == K_SMOOTH2_RAISED {
                    r = iv_raise(n.bmin.xyz, n.bmax.xyz, c - e, c + e, r);
                }
            } else if k == K_COMBINE {
                if n.op == OP_INTERSECT {
                    r = max(x, y);
                } else if n.op == OP_SUBTRACT {
                    r = max(x, -y.yx);
                } else if n.op == OP_SMOOTH_INTERSECT {
                    r = vec2<f32>(smax(x.x, y.x, n.k0.x, cubic).x, smax(x.y, y.y, n.k0.x, cubic).x);
                } else if n.op == OP_SMOOTH_SUBTRACT {
                    r = vec2<f32>(smax(x.x, -y.y, n.k0.x, cubic).x, smax(x.y, -y.x, n.k0.x, cubic).x);
                } else {
                    // xor: max(min(a, b), -max(a, b)).
                    r = max(min(x, y), -max(x, y).yx);
                }
            }
            vals[v - 1u] = r;
        } else if k == K_EMPTY {
            vals[v] = vec2<f32>(inf());
            v += 1u;
        }
    }
    if v == 0u {
        return inf();
    }
    return vals[0].x;
}

// Pixel (i, j)'s ray k: a sample of the stratified grid, or past the
// samples the ray through its centre (the AOVs' when supersampling).
fn pixel_ray(i: u32, j: u32, k: u32) -> Ray {
    if k < params.samples {
        let sx = (f32(k % params.cols) + 0.5) / f32(params.cols);
        let sy = (f32(k / params.cols) + 0.5) / f32(params.rows);
        return camera_ray(f32(i) + sx, f32(j) + sy);
    }
    return camera_ray(f32(i) + 0.5, f32(j) + 0.5);
}

// Marcher::start: the walk of ray r, (t_in, 0 or 1 when it has one, t_end).
fn walk_span(r: Ray) -> vec3<f32> {
    let span = ray_box(r, params.march_min.xyz, params.march_max.xyz);
    var t_in = span.x;
    if params.approach_min.w > 0.0 {
        t_in = max(t_in, approach_start(r));
    }
    if span.x > span.y || t_in >= inf() {
        return vec3<f32>(0.0, -1.0, 0.0);
    }
    return vec3<f32>(t_in, 1.0, min(span.y, params.march.z));
}

// Marcher::block_misses, for the workgroup's tile (the CPU's 8x8 block):
// the box of every walk of its sample rays (x) and of its centre rays (y),
// and whether the program's bound over it stays above the footprint at the
// farthest walk's end. Every invocation of the workgroup calls it, or none
// (not in a grounded scene: its walks' box reaches the ground).
const WG_N: u32 = WG_X * WG_Y;
var<workgroup> wg_lo: array<vec3<f32>, 2u * WG_N>;
var<workgroup> wg_hi: array<vec3<f32>, 2u * WG_N>;
var<workgroup> wg_end: array<f32, 2u * WG_N>;
var<workgroup> wg_clear: array<u32, 2>;
var<private> block_clear: vec2<bool>;

fn grow_walk(r: Ray, lo: ptr<function, vec3<f32>>, hi: ptr<function, vec3<f32>>, t_end: ptr<function, f32>) {
    let w = walk_span(r);
    if w.y > 0.0 {
        let a = at(r, w.x);
        let b = at(r, w.z);
        *lo = min(min(*lo, a), b);
        *hi = max(max(*hi, a), b);
        *t_end = max(*t_end, w.z);
    }
}

fn block_test(li: u32, i: u32, j: u32, inside: bool) {
    var lo = vec3<f32>(inf());
    var hi = vec3<f32>(-inf());
    var t_end = 0.0;
    var clo = lo;
    var chi = hi;
    var ct_end = 0.0;
    if inside {
        for (var k = 0u; k < params.samples; k++) {
            grow_walk(pixel_ray(i, j, k), &lo, &hi, &t_end);
        }
        if (params.flags & P_AOVS) != 0u && params.samples > 1u {
            grow_walk(pixel_ray(i, j, params.samples), &clo, &chi, &ct_end);
        }
    }
    wg_lo[li] = lo;
    wg_hi[li] = hi;
    wg_end[li] = t_end;
    wg_lo[li + WG_N] = clo;
    wg_hi[li + WG_N] = chi;
    wg_end[li + WG_N] = ct_end;
    workgroupBarrier();
    if li < 2u {
        var blo = vec3<f32>(inf());
        var bhi = vec3<f32>(-inf());
        var bend = 0.0;
        for (var t = li * WG_N; t < (li + 1u) * WG_N; t++) {
            blo = min(blo, wg_lo[t]);
            bhi = max(bhi, wg_hi[t]);
            bend = max(bend, wg_end[t]);
        }
        var clear = 0u;
        if all(blo <= bhi) {
            let v = clear_lo(blo, bhi) * params.misc.x;
            if v - CLEAR_MARGIN * (abs(v) + abs(bend)) > footprint(bend) {
                clear = 1u;
            }
        }
        wg_clear[li] = clear;
    }
    workgroupBarrier();
    block_clear = vec2<bool>(wg_clear[0] != 0u, wg_clear[1] != 0u);
}

// One transition of the pixel's state machine (it may ask for a distance).
fn advance(i: u32, j: u32) {
    let n_samples = params.samples;
    var n_rays = n_samples;
    if (params.flags & P_AOVS) != 0u && n_samples > 1u {
        // The centre ray for the AOVs: only when supersampling (one sample is its own AOV ray).
        n_rays = n_samples + 1u;
    }
    let max_steps = params.max_steps;
    let d = st.d;
    let ph = st.ph;
    var ray: Ray;
    ray.o = st.ray_o;
    ray.d = st.ray_d;
    if ph == PH_SAMPLE {
        let k = st.k;
        if k >= n_rays {
            st.ph = PH_END;
            return;
        }
        ray = pixel_ray(i, j, k);
        st.ray_o = ray.o;
        st.ray_d = ray.d;
        st.hit = 0u;
        st.steps = 0u;
        let walk = walk_span(ray);
        // The block test cleared this ray's tile: a miss at no step.
        if walk.y < 0.0 || (k < n_samples && block_clear.x) || (k == n_samples && block_clear.y) {
            st.ph = PH_HIT;
            return;
        }
        st.t_end = walk.z;
        st.t_leave = inf();
        st.t_ground = inf();
        if params.approach_min.w > 0.0 {
            let leave = approach_leave(ray, st.t_end);
            st.t_leave = leave.x;
            st.t_ground = leave.y;
        }
        st.clear_at = 2u;
        st.t = walk.x;
        st.t_prev = st.t;
        st.d_prev = 0.0;
        st.omega = params.march.w;
        st.ph = PH_MARCH;
        ask(at(ray, st.t));
    } else if ph == PH_MARCH {
        let dd = d * params.misc.x;
        st.steps += 1u;
        if st.omega > 1.0 && st.steps > 1u && abs(dd) + st.d_prev < st.t - st.t_prev {
            // Over-relaxed step overshot: back to the last safe step, unrelaxed.
            st.t = st.t_prev + st.d_prev;
            st.omega = 1.0;
        } else if dd < footprint(st.t) {
            st.hit = 1u;
            st.ph = PH_HIT;
            if (params.flags & P_REFINE) == 0u {
                st.t = st.t + dd;
                return;
            }
            st.r_a = vec2<f32>(st.t, dd);
            st.r_b = st.r_a;
            st.r_bracket = 0u;
            if dd < 0.0 {
                if st.steps > 1u {
                    st.r_b = vec2<f32>(st.t_prev, st.d_prev);
                }
                if st.r_b.y > 0.0 && st.r_b.x < st.t {
                    let inside = st.r_a;
                    st.r_a = st.r_b;
                    st.r_b = inside;
                    st.r_bracket = 1u;
                } else {
                    st.t = st.t + dd;
                    return;
                }
            }
            st.r_tol = REFINE_TOLERANCE * max(st.r_a.x, 1e-3);
            st.r_w = vec2<f32>(1.0);
            st.r_side = 0;
            st.r_n = 0u;
            st.r_sil = 0u;
            st.r_t0 = st.t + dd;
            if refine_next() {
                st.ph = PH_REFINE;
                ask(at(ray, st.r_next));
            } else {
                st.t = refine_result();
            }
            return;
        } else if st.t > st.t_end {
            st.ph = PH_HIT;
            return;
        } else {
            // Marcher::clear, near a surface and not closing in: the rest of
            // the ray stays above the footprint.
            if (params.flags & P_CLEAR) != 0u && st.steps >= st.clear_at && dd < CLEAR_NEAR * footprint(st.t)
                && !(dd < CLEAR_FALL * st.d_prev) {
                let lo = clear_lo(at(ray, st.t), at(ray, st.t_end)) * params.misc.x;
                if lo - CLEAR_MARGIN * (abs(lo) + abs(st.t_end)) > footprint(st.t_end) {
                    st.ph = PH_HIT;
                    return;
                }
                st.clear_at = st.steps + CLEAR_GAP;
            }
            st.t_prev = st.t;
            st.d_prev = dd;
            st.t += st.omega * dd;
        }
        if st.t > st.t_leave {
            // Past the near box only the ground remains: straight to it, unrelaxed.
            if st.t_ground > st.t_end {
                st.ph = PH_HIT;
                return;
            }
            st.t = max(st.t, st.t_ground);
            st.omega = 1.0;
            st.t_leave = inf();
        }
        if st.steps >= max_steps {
            st.ph = PH_HIT;
            return;
        }
        ask(at(ray, st.t));
    } else if ph == PH_REFINE {
        if refine_take(d * params.misc.x) && refine_next() {
            ask(at(ray, st.r_next));
            return;
        }
        st.t = refine_result();
        st.ph = PH_HIT;
    } else if ph == PH_HIT {
        let k = st.k;
        let aov_ray = k == n_samples || (k == 0u && n_samples == 1u);
        if aov_ray {
            st.px.steps = st.steps;
        }
        if st.hit == 0u {
            if k < n_samples {
                st.sum += sky(ray.d);
            }
            st.k += 1u;
            st.ph = PH_SAMPLE;
            return;
        }
        if aov_ray {
            st.px.depth = dot(at(ray, st.t) - params.cam_pos.xyz, params.cam_fwd.xyz);
        }
        st.p = at(ray, st.t);
        st.h = max(0.5 * footprint(st.t), 1e-4);
        st.tap = 0u;
        st.nrm = vec3<f32>(0.0);
        st.ph = PH_NORMAL;
        ask(st.p + tetra(0u) * st.h);
    } else if ph == PH_NORMAL {
        st.nrm = st.nrm + tetra(st.tap) * d;
        st.tap += 1u;
        if st.tap < 4u {
            ask(st.p + tetra(st.tap) * st.h);
            return;
        }
        let rcp = 1.0 / length(st.nrm);
        if rcp > 0.0 && rcp < inf() {
            st.nrm = st.nrm * rcp;
        } else {
            st.nrm = vec3<f32>(0.0, 1.0, 0.0);
        }
        st.ph = PH_MATERIAL;
        eval_begin_m(st.p);
        st.ev = EV_M;
    } else if ph == PH_MATERIAL {
        // Integrator::surface_at: smooth meshes' normals where they make the surface.
        st.nrm = shading_normal(st.rs, st.nrm);
        let k = st.k;
        if k == n_samples || (k == 0u && n_samples == 1u) {
            st.px.normal = st.nrm;
        }
        if k == n_samples {
            // The AOV ray needs no shading.
            st.k += 1u;
            st.ph = PH_SAMPLE;
            return;
        }
        st.m = st.rs;
        st.origin = st.p + st.nrm * max(2.0 * footprint(st.t), 2e-3);
        st.direct = vec3<f32>(0.0);
        st.nlit = 0u;
        st.li = 0u;
        st.ph = PH_LIGHT;
    } else if ph == PH_LIGHT {
        if st.li >= params.n_lights {
            if (params.flags & P_AO) != 0u {
                st.tap = 0u;
                st.occ = 0.0;
                st.sca = 1.0;
                st.ph = PH_AO;
                ask(st.p + st.nrm * 0.01);
                return;
            }
            st.ao = 1.0;
            st.ph = PH_SHADE;
            return;
        }
        let lg = lights[st.li];
        var dist: f32;
        if lg.v.w < 0.5 {
            st.l = lg.v.xyz;
            dist = inf();
            st.rad = lg.c.xyz;
        } else {
            let dv = lg.v.xyz - st.p;
            let r2 = max(dot(dv, dv), 1e-8);
            let rr = sqrt(r2);
            st.l = dv / rr;
            dist = rr;
            st.rad = lg.c.xyz * (lg.c.w / r2);
        }
        if dot(st.nrm, st.l) <= 0.0 || max3(st.rad) <= 0.0 {
            st.li += 1u;
            return;
        }
        st.s_res = 1.0;
        st.s_ph = 1e20;
        st.s_t = 0.0;
        st.s_steps = 0u;
        st.s_k = lg.x.x;
        st.s_max = 0.0;
        st.ph = PH_SHADOW;
        if (params.flags & P_SHADOWS) == 0u {
            // Lit without a shadow ray.
            st.s_steps = max_steps;
            return;
        }
        var sray: Ray;
        sray.o = st.origin;
        sray.d = st.l;
        let span = ray_box(sray, params.scene_min.xyz, params.scene_max.xyz);
        if span.x <= span.y {
            st.s_max = min(min(span.y, dist), params.march.z);
        }
        if params.approach_min.w > 0.0 {
            st.s_max = min(st.s_max, approach_shadow_end(sray));
        }
        if st.s_t < st.s_max {
            ask(st.origin + st.l * st.s_t);
        }
    } else if ph == PH_SHADOW {
        // Here with d at the last point unless the march is over (no
        // shadows, or nothing to march).
        var vis = -1.0;
        if st.s_steps < max_steps && st.s_t < st.s_max {
            st.s_steps += 1u;
            let hh = d;
            if hh < 1e-4 * (1.0 + st.s_t) {
                vis = 0.0;
            } else {
                let y = hh * hh / (2.0 * st.s_ph);
                let dd = sqrt(max(hh * hh - y * y, 0.0));
                st.s_res = min(st.s_res, st.s_k * dd / max(st.s_t - y, 1e-6));
                st.s_ph = hh;
                st.s_t += max(hh, 1e-3 * (1.0 + st.s_t));
                if st.s_steps < max_steps && st.s_t < st.s_max {
                    ask(st.origin + st.l * st.s_t);
                    return;
                }
            }
        }
        if vis < 0.0 {
            let r = clamp(st.s_res, 0.0, 1.0);
            vis = r * r * (3.0 - 2.0 * r);
        }
        if (params.flags & P_SHADOWS) == 0u {
            vis = 1.0;
        }
        if vis > 0.0 {
            if st.nlit < MAX_LIT {
                st.lit_l[st.nlit] = st.l;
                st.lit_e[st.nlit] = st.rad * vis;
                st.nlit += 1u;
            } else {
                st.direct += brdf(st.m, st.nrm, -ray.d, st.l) * st.rad * vis;
            }
        }
        st.li += 1u;
        st.ph = PH_LIGHT;
    } else if ph == PH_AO {
        let ht = 0.01 + 0.12 * f32(st.tap) / 4.0;
        st.occ += (ht - d) * st.sca;
        st.sca *= 0.95;
        st.tap += 1u;
        if st.tap < 5u {
            ask(st.p + st.nrm * (0.01 + 0.12 * f32(st.tap) / 4.0));
            return;
        }
        st.ao = clamp(1.0 - 3.0 * st.occ, 0.0, 1.0);
        st.ph = PH_SHADE;
    } else if ph == PH_SHADE {
        var direct = st.direct;
        for (var e = 0u; e < st.nlit; e++) {
            budget -= 1;
            direct += brdf(st.m, st.nrm, -ray.d, st.lit_l[e]) * st.lit_e[e];
        }
        let m = st.m;
        let nrm = st.nrm;
        let ambient = sky(nrm) * (params.zenith.w * st.ao * (0.5 + 0.5 * nrm.y)) * m.a.xyz * (1.0 - 0.5 * m.b.x);
        var color = direct + ambient + m.b.yzw;
        let density = params.horizon.w;
        if density > 0.0 {
            let fog = exp(-density * st.t);
            if fog < 1.0 {
                color = params.fog_color.xyz * (1.0 - fog) + color * fog;
            }
        }
        st.sum += color;
        st.k += 1u;
        st.ph = PH_SAMPLE;
    } else {
        st.ph = PH_END;
    }
}

@compute @workgroup_size(WG_X, WG_Y, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>, @builtin(local_invocation_index) li: u32) {
    let i = gid.x;
    let j = gid.y + params.row_offset;
    let inside = i < params.width && j < params.height;
    block_clear = vec2<bool>(false);
    if (params.flags & P_CLEAR) != 0u && (params.flags & P_BLOCK) != 0u && params.approach_min.w <= 0.0 {
        block_test(li, i, j, inside);
    }
    if !inside {
        return;
    }
    slot = (j - params.row_offset) * params.width + i;
    if !resume() {
        start_pixel();
    } else if st.ph == PH_END {
        // Finished in an earlier round.
        return;
    }
    budget = params.budget;
    // A transition, then the evaluation it asked for (a loop of evaluator
    // steps). Every iteration of every loop counts in `budget`.
    loop {
        if st.ph == PH_END || budget <= 0 {
            break;
        }
        if st.ev == EV_NONE {
            budget -= 1;
            advance(i, j);
        }
        if st.ev == EV_D && eval_run_d() {
            st.d = st.rd;
            st.ev = EV_NONE;
        }
        if st.ev == EV_M && eval_run_m() {
            st.ev = EV_NONE;
        }
    }
    if st.ph != PH_END {
        // Out of budget (stored for the next dispatch), or stopped by the driver.
        suspend(budget <= 0);
        return;
    }
    var px = st.px;
    px.color = st.sum * (params.fog_color.w / f32(params.samples));
    pixels[(j - params.row_offset) * params.width + i] = px;
    finish();
}
