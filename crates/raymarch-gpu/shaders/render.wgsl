// One invocation per pixel: the CPU integrator (render/mod.rs) with the
// same camera (camera.rs), sphere tracing (march.rs) and shading (shade.rs).
// Colour is written linear, after exposure; tone mapping is done on the CPU.

struct Ray {
    o: vec3<f32>,
    d: vec3<f32>,
}

struct Hit {
    t: f32,
    steps: u32,
    hit: bool,
}

fn sdf_distance(p: vec3<f32>) -> f32 {
    return eval_d(params.root, p);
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

// Marcher::march: sphere tracing with the footprint threshold and over-relaxation.
fn march(r: Ray) -> Hit {
    var h: Hit;
    h.t = inf();
    h.steps = 0u;
    h.hit = false;
    let span = ray_box(r, params.march_min.xyz, params.march_max.xyz);
    if span.x > span.y {
        return h;
    }
    let t_end = min(span.y, params.march.z);
    var t = span.x;
    var t_prev = t;
    var d_prev = 0.0;
    var omega = params.march.w;
    var steps = 0u;
    let scale = params.misc.x;
    while steps < params.max_steps {
        let d = sdf_distance(r.o + r.d * t) * scale;
        steps += 1u;
        if omega > 1.0 && steps > 1u && abs(d) + d_prev < t - t_prev {
            t = t_prev + d_prev;
            omega = 1.0;
            continue;
        }
        if d < footprint(t) {
            h.t = t + d;
            h.steps = steps;
            h.hit = true;
            return h;
        }
        if t > t_end {
            break;
        }
        t_prev = t;
        d_prev = d;
        t += omega * d;
    }
    h.steps = steps;
    return h;
}

// shade::normal: the tetrahedron technique.
fn normal_at(p: vec3<f32>, h: f32) -> vec3<f32> {
    let k0 = vec3<f32>(1.0, -1.0, -1.0);
    let k1 = vec3<f32>(-1.0, -1.0, 1.0);
    let k2 = vec3<f32>(-1.0, 1.0, -1.0);
    let k3 = vec3<f32>(1.0, 1.0, 1.0);
    var n = vec3<f32>(0.0);
    n = n + k0 * sdf_distance(p + k0 * h);
    n = n + k1 * sdf_distance(p + k1 * h);
    n = n + k2 * sdf_distance(p + k2 * h);
    n = n + k3 * sdf_distance(p + k3 * h);
    let rcp = 1.0 / length(n);
    if rcp > 0.0 && rcp < inf() {
        return n * rcp;
    }
    return vec3<f32>(0.0, 1.0, 0.0);
}

// shade::soft_shadow (improved penumbra, iq calcSoftshadow)
fn soft_shadow(ro: vec3<f32>, dir: vec3<f32>, max_t: f32, k: f32) -> f32 {
    var res = 1.0;
    var ph = 1e20;
    var t = 0.0;
    var steps = 0u;
    while steps < params.max_steps && t < max_t {
        let h = sdf_distance(ro + dir * t);
        steps += 1u;
        if h < 1e-4 * (1.0 + t) {
            return 0.0;
        }
        let y = h * h / (2.0 * ph);
        let d = sqrt(max(h * h - y * y, 0.0));
        res = min(res, k * d / max(t - y, 1e-6));
        ph = h;
        t += max(h, 1e-3 * (1.0 + t));
    }
    let r = clamp(res, 0.0, 1.0);
    return r * r * (3.0 - 2.0 * r);
}

// shade::ambient_occlusion (iq calcAO, five taps)
fn ambient_occlusion(p: vec3<f32>, n: vec3<f32>) -> f32 {
    var occ = 0.0;
    var sca = 1.0;
    for (var i = 0; i < 5; i++) {
        let h = 0.01 + 0.12 * f32(i) / 4.0;
        let d = sdf_distance(p + n * h);
        occ += (h - d) * sca;
        sca *= 0.95;
    }
    return clamp(1.0 - 3.0 * occ, 0.0, 1.0);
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

struct Radiance {
    color: vec3<f32>,
    hit: Hit,
    normal: vec3<f32>,
}

fn at(r: Ray, t: f32) -> vec3<f32> {
    return r.o + r.d * t;
}

// Integrator::radiance: the colour along one primary ray, its hit and normal.
fn radiance(r: Ray) -> Radiance {
    var res: Radiance;
    let hit = march(r);
    res.hit = hit;
    res.normal = vec3<f32>(0.0);
    if !hit.hit {
        res.color = sky(r.d);
        return res;
    }
    let p = at(r, hit.t);
    let eps = footprint(hit.t);
    let n = normal_at(p, max(0.5 * footprint(hit.t), 1e-4));
    res.normal = n;
    let m = eval_m(params.root, p).m;

    let origin = p + n * max(2.0 * eps, 2e-3);
    var direct = vec3<f32>(0.0);
    var lit_l: array<vec3<f32>, MAX_LIT>;
    var lit_e: array<vec3<f32>, MAX_LIT>;
    var nlit = 0u;
    for (var i = 0u; i < params.n_lights; i++) {
        let li = lights[i];
        var l: vec3<f32>;
        var dist: f32;
        var rad: vec3<f32>;
        if li.v.w < 0.5 {
            l = li.v.xyz;
            dist = inf();
            rad = li.c.xyz;
        } else {
            let dv = li.v.xyz - p;
            let r2 = max(dot(dv, dv), 1e-8);
            let rr = sqrt(r2);
            l = dv / rr;
            dist = rr;
            rad = li.c.xyz * (li.c.w / r2);
        }
        if dot(n, l) <= 0.0 || max3(rad) <= 0.0 {
            continue;
        }
        var vis = 1.0;
        if (params.flags & P_SHADOWS) != 0u {
            var sray: Ray;
            sray.o = origin;
            sray.d = l;
            let span = ray_box(sray, params.scene_min.xyz, params.scene_max.xyz);
            var max_t = 0.0;
            if span.x <= span.y {
                max_t = min(min(span.y, dist), params.march.z);
            }
            vis = soft_shadow(origin, l, max_t, li.x.x);
        }
        if vis > 0.0 {
            if nlit < MAX_LIT {
                lit_l[nlit] = l;
                lit_e[nlit] = rad * vis;
                nlit += 1u;
            } else {
                direct += brdf(m, n, -r.d, l) * rad * vis;
            }
        }
    }
    var ao = 1.0;
    if (params.flags & P_AO) != 0u {
        ao = ambient_occlusion(p, n);
    }
    for (var i = 0u; i < nlit; i++) {
        direct += brdf(m, n, -r.d, lit_l[i]) * lit_e[i];
    }
    let ambient = sky(n) * (params.zenith.w * ao * (0.5 + 0.5 * n.y)) * m.a.xyz * (1.0 - 0.5 * m.b.x);
    var color = direct + ambient + m.b.yzw;
    let density = params.horizon.w;
    if density > 0.0 {
        let fog = exp(-density * hit.t);
        if fog < 1.0 {
            color = params.fog_color.xyz * (1.0 - fog) + color * fog;
        }
    }
    res.color = color;
    return res;
}

@compute @workgroup_size(WG_X, WG_Y, 1)
fn main(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    let j = gid.y + params.row_offset;
    if i >= params.width || j >= params.height {
        return;
    }
    let n = params.samples;
    let cols = params.cols;
    let rows = params.rows;
    var sum = vec3<f32>(0.0);
    var px: Pixel;
    px.depth = inf();
    px.normal = vec3<f32>(0.0);
    px.steps = 0u;
    var fill = false;
    var aov_ray: Ray;
    var aov: Radiance;
    for (var k = 0u; k < n; k++) {
        let sx = (f32(k % cols) + 0.5) / f32(cols);
        let sy = (f32(k / cols) + 0.5) / f32(rows);
        let ray = camera_ray(f32(i) + sx, f32(j) + sy);
        let rad = radiance(ray);
        sum += rad.color;
        if k == 0u && n == 1u {
            fill = true;
            aov_ray = ray;
            aov = rad;
        }
    }
    if (params.flags & P_AOVS) != 0u && n > 1u {
        // The AOVs come from the pixel-centre ray.
        let ray = camera_ray(f32(i) + 0.5, f32(j) + 0.5);
        let hit = march(ray);
        fill = true;
        aov_ray = ray;
        aov.hit = hit;
        if hit.hit {
            aov.normal = normal_at(at(ray, hit.t), max(0.5 * footprint(hit.t), 1e-4));
        }
    }
    if fill {
        px.steps = aov.hit.steps;
        if aov.hit.hit {
            px.depth = dot(at(aov_ray, aov.hit.t) - params.cam_pos.xyz, params.cam_fwd.xyz);
            px.normal = aov.normal;
        }
    }
    px.color = sum * (params.fog_color.w / f32(n));
    pixels[(j - params.row_offset) * params.width + i] = px;
}
