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
fn brdf(m: Material, n: vec3<f32>, v: vec3<f32>, l: vec3<f32>) -> vec3<f32> {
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
    switch i {
        case 0u: {
            return vec3<f32>(1.0, -1.0, -1.0);
        }
        case 1u: {
            return vec3<f32>(-1.0, -1.0, 1.0);
        }
        case 2u: {
            return vec3<f32>(-1.0, 1.0, -1.0);
        }
        default: {
            return vec3<f32>(1.0, 1.0, 1.0);
        }
    }
}

// The pixel is a state machine that asks for one distance at a time, so
// that the evaluator is called (and inlined by the driver) in one place:
//   SAMPLE  set up the next ray: a sample of the stratified grid, or the
//           pixel-centre AOV ray after the samples
//   MARCH   Marcher::march
//   HIT     after the march: sky, or start the normal
//   NORMAL  shade::normal (four taps), then the material (eval_m)
//   LIGHT   the next light of Integrator::radiance
//   SHADOW  shade::soft_shadow towards it
//   AO      shade::ambient_occlusion (five taps)
//   SHADE   BRDF of the lit lights, ambient, emission, fog
const PH_SAMPLE: u32 = 0u;
const PH_MARCH: u32 = 1u;
const PH_HIT: u32 = 2u;
const PH_NORMAL: u32 = 3u;
const PH_LIGHT: u32 = 4u;
const PH_SHADOW: u32 = 5u;
const PH_AO: u32 = 6u;
const PH_SHADE: u32 = 7u;
const PH_END: u32 = 8u;

@compute @workgroup_size(WG_X, WG_Y, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let j = gid.y + params.row_offset;
    if i >= params.width || j >= params.height {
        return;
    }
    slot = (j - params.row_offset) * params.width + i;
    let n_samples = params.samples;
    let cols = params.cols;
    let rows = params.rows;
    // The centre ray for the AOVs: only when supersampling (one sample is its own AOV ray).
    var n_rays = n_samples;
    if (params.flags & P_AOVS) != 0u && n_samples > 1u {
        n_rays = n_samples + 1u;
    }
    let scale = params.misc.x;
    let max_steps = params.max_steps;

    var px: Pixel;
    px.depth = inf();
    px.normal = vec3<f32>(0.0);
    px.steps = 0u;
    var sum = vec3<f32>(0.0);

    var ph = PH_SAMPLE;
    var k = 0u;              // ray: sample k, or the AOV ray when k == n_samples
    var q = vec3<f32>(0.0);  // where the next distance is wanted
    var d = 0.0;             // the distance at q
    // March.
    var ray: Ray;
    var t = 0.0;
    var t_prev = 0.0;
    var d_prev = 0.0;
    var t_end = 0.0;
    var omega = 1.0;
    var steps = 0u;
    var hit = false;
    // Surface.
    var p = vec3<f32>(0.0);
    var h = 0.0;
    var tap = 0u;
    var nrm = vec3<f32>(0.0);
    var m: Material;
    var origin = vec3<f32>(0.0);
    // Lights.
    var li = 0u;
    var l = vec3<f32>(0.0);
    var rad = vec3<f32>(0.0);
    var direct = vec3<f32>(0.0);
    var lit_l: array<vec3<f32>, MAX_LIT>;
    var lit_e: array<vec3<f32>, MAX_LIT>;
    var nlit = 0u;
    var s_res = 1.0;
    var s_ph = 1e20;
    var s_t = 0.0;
    var s_max = 0.0;
    var s_k = 0.0;
    var s_steps = 0u;
    // Ambient occlusion.
    var ao = 1.0;
    var occ = 0.0;
    var sca = 1.0;

    loop {
        // Advance until a distance is needed (break) or the pixel is done.
        loop {
            if ph == PH_SAMPLE {
                if k >= n_rays {
                    ph = PH_END;
                    break;
                }
                if k < n_samples {
                    let sx = (f32(k % cols) + 0.5) / f32(cols);
                    let sy = (f32(k / cols) + 0.5) / f32(rows);
                    ray = camera_ray(f32(i) + sx, f32(j) + sy);
                } else {
                    ray = camera_ray(f32(i) + 0.5, f32(j) + 0.5);
                }
                hit = false;
                steps = 0u;
                let span = ray_box(ray, params.march_min.xyz, params.march_max.xyz);
                if span.x > span.y {
                    ph = PH_HIT;
                    continue;
                }
                t_end = min(span.y, params.march.z);
                t = span.x;
                t_prev = t;
                d_prev = 0.0;
                omega = params.march.w;
                ph = PH_MARCH;
                q = at(ray, t);
                break;
            } else if ph == PH_MARCH {
                let dd = d * scale;
                steps += 1u;
                if omega > 1.0 && steps > 1u && abs(dd) + d_prev < t - t_prev {
                    // Over-relaxed step overshot: back to the last safe step, unrelaxed.
                    t = t_prev + d_prev;
                    omega = 1.0;
                } else if dd < footprint(t) {
                    t = t + dd;
                    hit = true;
                    ph = PH_HIT;
                    continue;
                } else if t > t_end {
                    ph = PH_HIT;
                    continue;
                } else {
                    t_prev = t;
                    d_prev = dd;
                    t += omega * dd;
                }
                if steps >= max_steps {
                    ph = PH_HIT;
                    continue;
                }
                q = at(ray, t);
                break;
            } else if ph == PH_HIT {
                let aov_ray = k == n_samples || (k == 0u && n_samples == 1u);
                if aov_ray {
                    px.steps = steps;
                }
                if !hit {
                    if k < n_samples {
                        sum += sky(ray.d);
                    }
                    k += 1u;
                    ph = PH_SAMPLE;
                    continue;
                }
                if aov_ray {
                    px.depth = dot(at(ray, t) - params.cam_pos.xyz, params.cam_fwd.xyz);
                }
                p = at(ray, t);
                h = max(0.5 * footprint(t), 1e-4);
                tap = 0u;
                nrm = vec3<f32>(0.0);
                ph = PH_NORMAL;
                q = p + tetra(0u) * h;
                break;
            } else if ph == PH_NORMAL {
                nrm = nrm + tetra(tap) * d;
                tap += 1u;
                if tap < 4u {
                    q = p + tetra(tap) * h;
                    break;
                }
                let rcp = 1.0 / length(nrm);
                if rcp > 0.0 && rcp < inf() {
                    nrm = nrm * rcp;
                } else {
                    nrm = vec3<f32>(0.0, 1.0, 0.0);
                }
                if k == n_samples || (k == 0u && n_samples == 1u) {
                    px.normal = nrm;
                }
                if k == n_samples {
                    // The AOV ray needs no shading.
                    k += 1u;
                    ph = PH_SAMPLE;
                    continue;
                }
                m = eval_m(params.root, p).m;
                origin = p + nrm * max(2.0 * footprint(t), 2e-3);
                direct = vec3<f32>(0.0);
                nlit = 0u;
                li = 0u;
                ph = PH_LIGHT;
                continue;
            } else if ph == PH_LIGHT {
                if li >= params.n_lights {
                    if (params.flags & P_AO) != 0u {
                        tap = 0u;
                        occ = 0.0;
                        sca = 1.0;
                        ph = PH_AO;
                        q = p + nrm * 0.01;
                        break;
                    }
                    ao = 1.0;
                    ph = PH_SHADE;
                    continue;
                }
                let lg = lights[li];
                var dist: f32;
                if lg.v.w < 0.5 {
                    l = lg.v.xyz;
                    dist = inf();
                    rad = lg.c.xyz;
                } else {
                    let dv = lg.v.xyz - p;
                    let r2 = max(dot(dv, dv), 1e-8);
                    let rr = sqrt(r2);
                    l = dv / rr;
                    dist = rr;
                    rad = lg.c.xyz * (lg.c.w / r2);
                }
                if dot(nrm, l) <= 0.0 || max3(rad) <= 0.0 {
                    li += 1u;
                    continue;
                }
                if (params.flags & P_SHADOWS) == 0u {
                    // Lit without a shadow ray.
                    s_res = 1.0;
                    s_steps = max_steps;
                    s_max = 0.0;
                    ph = PH_SHADOW;
                    continue;
                }
                var sray: Ray;
                sray.o = origin;
                sray.d = l;
                let span = ray_box(sray, params.scene_min.xyz, params.scene_max.xyz);
                s_max = 0.0;
                if span.x <= span.y {
                    s_max = min(min(span.y, dist), params.march.z);
                }
                s_res = 1.0;
                s_ph = 1e20;
                s_t = 0.0;
                s_steps = 0u;
                s_k = lg.x.x;
                ph = PH_SHADOW;
                if s_t < s_max {
                    q = origin + l * s_t;
                    break;
                }
                continue;
            } else if ph == PH_SHADOW {
                // Here with d at q unless the march is over (no shadows, or nothing to march).
                var vis = -1.0;
                if s_steps < max_steps && s_t < s_max {
                    s_steps += 1u;
                    let hh = d;
                    if hh < 1e-4 * (1.0 + s_t) {
                        vis = 0.0;
                    } else {
                        let y = hh * hh / (2.0 * s_ph);
                        let dd = sqrt(max(hh * hh - y * y, 0.0));
                        s_res = min(s_res, s_k * dd / max(s_t - y, 1e-6));
                        s_ph = hh;
                        s_t += max(hh, 1e-3 * (1.0 + s_t));
                        if s_steps < max_steps && s_t < s_max {
                            q = origin + l * s_t;
                            break;
                        }
                    }
                }
                if vis < 0.0 {
                    let r = clamp(s_res, 0.0, 1.0);
                    vis = r * r * (3.0 - 2.0 * r);
                }
                if (params.flags & P_SHADOWS) == 0u {
                    vis = 1.0;
                }
                if vis > 0.0 {
                    if nlit < MAX_LIT {
                        lit_l[nlit] = l;
                        lit_e[nlit] = rad * vis;
                        nlit += 1u;
                    } else {
                        direct += brdf(m, nrm, -ray.d, l) * rad * vis;
                    }
                }
                li += 1u;
                ph = PH_LIGHT;
                continue;
            } else if ph == PH_AO {
                let ht = 0.01 + 0.12 * f32(tap) / 4.0;
                occ += (ht - d) * sca;
                sca *= 0.95;
                tap += 1u;
                if tap < 5u {
                    q = p + nrm * (0.01 + 0.12 * f32(tap) / 4.0);
                    break;
                }
                ao = clamp(1.0 - 3.0 * occ, 0.0, 1.0);
                ph = PH_SHADE;
                continue;
            } else if ph == PH_SHADE {
                for (var e = 0u; e < nlit; e++) {
                    direct += brdf(m, nrm, -ray.d, lit_l[e]) * lit_e[e];
                }
                let ambient = sky(nrm) * (params.zenith.w * ao * (0.5 + 0.5 * nrm.y)) * m.a.xyz * (1.0 - 0.5 * m.b.x);
                var color = direct + ambient + m.b.yzw;
                let density = params.horizon.w;
                if density > 0.0 {
                    let fog = exp(-density * t);
                    if fog < 1.0 {
                        color = params.fog_color.xyz * (1.0 - fog) + color * fog;
                    }
                }
                sum += color;
                k += 1u;
                ph = PH_SAMPLE;
                continue;
            } else {
                ph = PH_END;
                break;
            }
        }
        if ph == PH_END {
            break;
        }
        d = eval_d(params.root, q);
    }
    px.color = sum * (params.fog_color.w / f32(n_samples));
    pixels[(j - params.row_offset) * params.width + i] = px;
}
