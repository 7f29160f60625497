// The compiled scene as the shader sees it: the uploaded buffers, their
// record layouts, and one function per primitive and domain operator.
//
// Every record matches a `#[repr(C)]` Rust type byte for byte:
//   Node        raymarch::compile::Node         112 bytes
//   vec2<u32>   raymarch::compile::program::Instr  8 bytes (kind | arg << 8, node)
//   UnionAccel  raymarch::accel::UnionAccel      48 bytes
//   BvhNode     raymarch::accel::BvhNode         32 bytes
//   Material    raymarch_gpu::layout::GpuMaterial 32 bytes (color, roughness, metallic, emission)
//   (Sample, the evaluator's value beside a distance, is no buffer record: SAMPLE_WORDS words)
//   Light       raymarch_gpu::layout::GpuLight    48 bytes
//   Params      raymarch_gpu::layout::Params (uniform)
//   Pixel       raymarch_gpu::layout::GpuPixel    32 bytes
// The constants (op codes, stack sizes) are prepended by `shader.rs` from
// the Rust definitions, so the two sides cannot drift apart.

struct Node {
    op: u32,
    material: u32,
    first: u32,
    count: u32,
    accel: u32,
    flags: u32,
    lipschitz: f32,
    pad: u32,
    k0: vec4<f32>,
    k1: vec4<f32>,
    k2: vec4<f32>,
    bmin: vec4<f32>,
    bmax: vec4<f32>,
}

struct UnionAccel {
    root: u32,
    always_first: u32,
    always_count: u32,
    reach: f32,
    bmin: vec4<f32>,
    bmax: vec4<f32>,
}

struct BvhNode {
    bmin: vec3<f32>,
    offset: u32,
    bmax: vec3<f32>,
    count: u32,
}

// Material: color.xyz + roughness, then metallic + emission.xyz.
struct Material {
    a: vec4<f32>,
    b: vec4<f32>,
}

// What the material evaluator carries (raymarch::material::Surface): the
// material (a, b as in Material) and in n the smooth meshes' shading normal
// times its weight (xyz) and the weight (w).
struct Sample {
    a: vec4<f32>,
    b: vec4<f32>,
    n: vec4<f32>,
}

// Light: kind (0 directional, 1 point) in v.w; v.xyz is the unit direction
// towards the light (directional) or the position (point). c.xyz is the
// radiance (directional: color · intensity) or the colour (point), c.w the
// intensity (point); x.x the shadow softness.
struct Light {
    v: vec4<f32>,
    c: vec4<f32>,
    x: vec4<f32>,
}

struct Params {
    cam_pos: vec4<f32>,     // w: 0 perspective, 1 orthographic
    cam_fwd: vec4<f32>,     // w: tan(fov_y / 2)
    cam_right: vec4<f32>,   // w: aspect
    cam_up: vec4<f32>,      // w: orthographic half height
    march_min: vec4<f32>,   // scene box inflated by 1e-3 (primary rays)
    march_max: vec4<f32>,
    scene_min: vec4<f32>,   // scene box (shadow rays)
    scene_max: vec4<f32>,
    zenith: vec4<f32>,      // w: ambient
    horizon: vec4<f32>,     // w: fog density
    fog_color: vec4<f32>,   // w: exposure
    march: vec4<f32>,       // footprint angle, footprint size, max distance, omega
    misc: vec4<f32>,        // step scale, -, -, -
    cell_origin: vec4<f32>, // cells: the grid's corner; w: the root smooth union's reach
    cell_size: vec4<f32>,   // cells: the grid's extent; w: 1e-6 · its length
    cell_finite_min: vec4<f32>, // cells: the box of the root's finite children
    cell_finite_max: vec4<f32>,
    approach_min: vec4<f32>,    // march::Approach: the near box; w: 1 when the scene has one
    approach_max: vec4<f32>,
    ground: vec4<f32>,          // its ground plane: normal, offset
    width: u32,
    height: u32,
    samples: u32,
    cols: u32,
    rows: u32,
    max_steps: u32,
    flags: u32,             // FLAG_* below
    root: u32,
    n_lights: u32,
    row_offset: u32,
    always_base: u32,       // offset of the union "always" lists in `indices`
    items_base: u32,        // offset of the BVH leaf items in `indices`
    slots: u32,             // stack_scratch.wgsl: invocations of a dispatch
    round: u32,             // stack_scratch.wgsl: 0, then 1, 2, ... while pixels remain
    budget: i32,            // steps per invocation and dispatch
    code_len: u32,          // instructions of the scene's program (at 0 in `prog`)
    spans_base: u32,        // offset of the program's spans in `indices`
    cell_levels: u32,       // cells: levels of the grid, 0 without cells
    cell_entries: u32,      // cells: offset of the cell entries in `prog`
    cell_programs: u32,     // cells: offset of the (start, len) of each cell program in `prog`
    cell_code: u32,         // cells: offset of the cell programs' code in `prog`
    cell_outside: u32,      // cells: offset of the outside program in `prog`
    cell_outside_len: u32,  // cells: its length (0: none)
    pad0: u32,
}

struct Pixel {
    color: vec3<f32>,
    depth: f32,
    normal: vec3<f32>,
    steps: u32,
}

// The flags of params.flags (P_SHADOWS, P_AO, ...) come with the header,
// from layout.rs.

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> nodes: array<Node>;
// links ++ always ++ BVH items ++ program spans, each uploaded as it is.
@group(0) @binding(2) var<storage, read> indices: array<u32>;
@group(0) @binding(3) var<storage, read> materials: array<Material>;
@group(0) @binding(4) var<storage, read> lights: array<Light>;
@group(0) @binding(5) var<storage, read> unions: array<UnionAccel>;
@group(0) @binding(6) var<storage, read> bvh: array<BvhNode>;
@group(0) @binding(7) var<storage, read_write> pixels: array<Pixel>;
// The flat program (and, with cells, the cells' programs and entries).
@group(0) @binding(12) var<storage, read> prog: array<vec2<u32>>;

fn inf() -> f32 {
    return bitcast<f32>(0x7f800000u);
}

// ---------------------------------------------------------------- boxes

// Euclidean distance from p to the box; 0 inside (Aabb::distance).
fn box_distance(bmin: vec3<f32>, bmax: vec3<f32>, p: vec3<f32>) -> f32 {
    let d = max(max(bmin - p, p - bmax), vec3<f32>(0.0));
    return length(d);
}

// accel::beyond: a box `box_d` away holds nothing below `cutoff`. A box
// around p may hold negative values, so it is never skipped.
fn beyond(box_d: f32, cutoff: f32) -> bool {
    return box_d > 0.0 && box_d >= cutoff;
}

// ---------------------------------------------------------------- primitives
// One function per primitive, the same formulas as sdf/primitives.rs
// (iq, https://iquilezles.org/articles/distfunctions/).

fn max3(v: vec3<f32>) -> f32 {
    return max(v.x, max(v.y, v.z));
}

fn min3(v: vec3<f32>) -> f32 {
    return min(v.x, min(v.y, v.z));
}

fn dot2v(v: vec3<f32>) -> f32 {
    return dot(v, v);
}

fn dot2w(v: vec2<f32>) -> f32 {
    return dot(v, v);
}

// iq sdPlane: dot(p,n) - h
fn sd_plane(p: vec3<f32>, n: vec3<f32>, h: f32) -> f32 {
    return dot(p, n) - h;
}

// iq sdSphere: length(p) - r
fn sd_sphere(p: vec3<f32>, r: f32) -> f32 {
    return length(p) - r;
}

// iq sdBox: length(max(q,0)) + min(max(q.x,q.y,q.z),0), q = |p| - b
fn sd_box(p: vec3<f32>, b: vec3<f32>) -> f32 {
    let q = abs(p) - b;
    return length(max(q, vec3<f32>(0.0))) + min(max3(q), 0.0);
}

// iq sdRoundBox: q = |p| - b + r; length(max(q,0)) + min(max(q),0) - r
fn sd_round_box(p: vec3<f32>, b: vec3<f32>, r: f32) -> f32 {
    let q = abs(p) - b + vec3<f32>(r);
    return length(max(q, vec3<f32>(0.0))) + min(max3(q), 0.0) - r;
}

fn box_side(v: vec3<f32>) -> f32 {
    return length(max(v, vec3<f32>(0.0))) + min(max3(v), 0.0);
}

// iq sdBoxFrame
fn sd_box_frame(p0: vec3<f32>, b: vec3<f32>, e: f32) -> f32 {
    let p = abs(p0) - b;
    let q = abs(p + vec3<f32>(e)) - vec3<f32>(e);
    let a = box_side(vec3<f32>(p.x, q.y, q.z));
    let bb = box_side(vec3<f32>(q.x, p.y, q.z));
    let c = box_side(vec3<f32>(q.x, q.y, p.z));
    return min(min(a, bb), c);
}

// iq sdTorus: length(vec2(length(p.xz)-t.x, p.y)) - t.y
fn sd_torus(p: vec3<f32>, major: f32, minor: f32) -> f32 {
    return length(vec2<f32>(length(p.xz) - major, p.y)) - minor;
}

// iq sdCappedTorus: k = (sc.y*p.x > sc.x*p.y) ? dot(p.xy,sc) : length(p.xy); sqrt(dot(p,p) + ra^2 - 2 ra k) - rb
// (as primitives.rs: the distance to the arc's end point or to the centre circle, without the cancellation)
fn sd_capped_torus(p0: vec3<f32>, sc: vec2<f32>, ra: f32, rb: f32) -> f32 {
    let p = vec3<f32>(abs(p0.x), p0.y, p0.z);
    var rho: f32;
    if sc.y * p.x > sc.x * p.y {
        rho = length(p - vec3<f32>(sc * ra, 0.0));
    } else {
        rho = length(vec2<f32>(length(p.xy) - ra, p.z));
    }
    return rho - rb;
}

// iq sdLink: q = (p.x, max(|p.y|-le,0), p.z); length(vec2(length(q.xy)-r1, q.z)) - r2
fn sd_link(p: vec3<f32>, le: f32, r1: f32, r2: f32) -> f32 {
    let q = vec3<f32>(p.x, max(abs(p.y) - le, 0.0), p.z);
    return length(vec2<f32>(length(q.xy) - r1, q.z)) - r2;
}

// iq sdCylinder (infinite): length(p.xz) - r
fn sd_infinite_cylinder(p: vec3<f32>, r: f32) -> f32 {
    return length(p.xz) - r;
}

// iq sdCappedCylinder: d = |vec2(length(p.xz), p.y)| - vec2(r,h); min(max(d.x,d.y),0) + length(max(d,0))
fn sd_capped_cylinder(p: vec3<f32>, r: f32, h: f32) -> f32 {
    let d = abs(vec2<f32>(length(p.xz), p.y)) - vec2<f32>(r, h);
    return min(max(d.x, d.y), 0.0) + length(max(d, vec2<f32>(0.0)));
}

// iq sdCapsule: h = clamp(dot(pa,ba)/dot(ba,ba),0,1); length(pa - ba*h) - r
fn sd_capsule(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, r: f32) -> f32 {
    let pa = p - a;
    let ba = b - a;
    let h = clamp(dot(pa, ba) / dot(ba, ba), 0.0, 1.0);
    return length(pa - ba * h) - r;
}

// iq sdCappedCone (exact)
fn sd_capped_cone(p: vec3<f32>, h: f32, r1: f32, r2: f32) -> f32 {
    let q = vec2<f32>(length(p.xz), p.y);
    let k1 = vec2<f32>(r2, h);
    let k2 = vec2<f32>(r2 - r1, 2.0 * h);
    var rr = r2;
    if q.y < 0.0 {
        rr = r1;
    }
    let ca = vec2<f32>(q.x - min(q.x, rr), abs(q.y) - h);
    let cb = q - k1 + k2 * clamp(dot(k1 - q, k2) / dot2w(k2), 0.0, 1.0);
    var s = 1.0;
    if cb.x < 0.0 && ca.y < 0.0 {
        s = -1.0;
    }
    return s * sqrt(min(dot2w(ca), dot2w(cb)));
}

// iq sdRoundCone: b = (r1-r2)/h, a = sqrt(1-b^2), k = dot(q, (-b,a))
fn sd_round_cone(p: vec3<f32>, r1: f32, r2: f32, h: f32) -> f32 {
    let b = (r1 - r2) / h;
    let a = sqrt(1.0 - b * b);
    let q = vec2<f32>(length(p.xz), p.y);
    let k = dot(q, vec2<f32>(-b, a));
    if k < 0.0 {
        return length(q) - r1;
    }
    if k > a * h {
        return length(q - vec2<f32>(0.0, h)) - r2;
    }
    return dot(q, vec2<f32>(a, b)) - r1;
}

// iq sdPyramid (unit base)
fn sd_pyramid(p: vec3<f32>, h: f32) -> f32 {
    let m2 = h * h + 0.25;
    var px = abs(p.x);
    let py = p.y;
    var pz = abs(p.z);
    if pz > px {
        let t = px;
        px = pz;
        pz = t;
    }
    px -= 0.5;
    pz -= 0.5;
    let q = vec3<f32>(pz, h * py - 0.5 * px, h * px + 0.5 * py);
    let s = max(-q.x, 0.0);
    let t = clamp((q.y - 0.5 * pz) / (m2 + 0.25), 0.0, 1.0);
    let a = m2 * (q.x + s) * (q.x + s) + q.y * q.y;
    let b = m2 * (q.x + 0.5 * t) * (q.x + 0.5 * t) + (q.y - m2 * t) * (q.y - m2 * t);
    var d2 = min(a, b);
    if min(q.y, -q.x * m2 - q.y * 0.5) > 0.0 {
        d2 = 0.0;
    }
    // iq's formula measures the four sides only. Below the base the nearest
    // point is on the base square; inside, the base face may be the nearest.
    if py < 0.0 {
        return length(vec3<f32>(max(px, 0.0), py, max(pz, 0.0)));
    }
    return max(sqrt((d2 + q.z * q.z) / m2) * sign(max(q.z, -py)), -py);
}

// iq sdOctahedron (exact)
fn sd_octahedron(p0: vec3<f32>, s: f32) -> f32 {
    let p = abs(p0);
    let m = p.x + p.y + p.z - s;
    var q: vec3<f32>;
    if 3.0 * p.x < m {
        q = p;
    } else if 3.0 * p.y < m {
        q = p.yzx;
    } else if 3.0 * p.z < m {
        q = p.zxy;
    } else {
        return m * 0.57735026;
    }
    let k = clamp(0.5 * (q.z - q.y + s), 0.0, s);
    return length(vec3<f32>(q.x, q.y - s + k, q.z - k));
}

// iq sdHexPrism
fn sd_hex_prism(p0: vec3<f32>, r: f32, h: f32) -> f32 {
    let K = vec3<f32>(-0.8660254, 0.5, 0.57735026);
    let p = abs(p0);
    var xy = p.xy;
    xy -= 2.0 * min(dot(K.xy, xy), 0.0) * K.xy;
    let d = vec2<f32>(
        length(xy - vec2<f32>(clamp(xy.x, -K.z * r, K.z * r), r)) * sign(xy.y - r),
        p.z - h,
    );
    return min(max(d.x, d.y), 0.0) + length(max(d, vec2<f32>(0.0)));
}

// iq opExtrusion
fn extrude(d: f32, z: f32, h: f32) -> f32 {
    let w = vec2<f32>(d, abs(z) - h);
    return min(max(w.x, w.y), 0.0) + length(max(w, vec2<f32>(0.0)));
}

// iq sdEquilateralTriangle (2D, exact) extruded with iq opExtrusion
fn sd_tri_prism(p: vec3<f32>, r: f32, h: f32) -> f32 {
    let K = 1.7320508;
    var q = vec2<f32>(abs(p.x) - r, p.y + r / K);
    if q.x + K * q.y > 0.0 {
        q = vec2<f32>(q.x - K * q.y, -K * q.x - q.y) / 2.0;
    }
    q.x -= clamp(q.x, -2.0 * r, 0.0);
    let d2 = -length(q) * sign(q.y);
    return extrude(d2, p.z, h);
}

// The unit sphere scaled by r: (|p/r| - 1) min(r), a bound on both sides;
// outside also the bounding box, which is never farther than the ellipsoid.
fn sd_ellipsoid(p: vec3<f32>, r: vec3<f32>) -> f32 {
    return max((length(p / r) - 1.0) * min3(r), sd_box(p, r));
}

fn edge2(ba: vec3<f32>, pa: vec3<f32>) -> f32 {
    return dot2v(ba * clamp(dot(ba, pa) / dot2v(ba), 0.0, 1.0) - pa);
}

// iq udTriangle
fn ud_triangle(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> f32 {
    let ba = b - a;
    let pa = p - a;
    let cb = c - b;
    let pb = p - b;
    let ac = a - c;
    let pc = p - c;
    let nor = cross(ba, ac);
    let s = sign(dot(cross(ba, nor), pa)) + sign(dot(cross(cb, nor), pb)) + sign(dot(cross(ac, nor), pc));
    if s < 2.0 {
        return sqrt(min(min(edge2(ba, pa), edge2(cb, pb)), edge2(ac, pc)));
    }
    return sqrt(dot(nor, pa) * dot(nor, pa) / dot2v(nor));
}

// iq udQuad
fn ud_quad(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>, d: vec3<f32>) -> f32 {
    let ba = b - a;
    let pa = p - a;
    let cb = c - b;
    let pb = p - b;
    let dc = d - c;
    let pc = p - c;
    let ad = a - d;
    let pd = p - d;
    let nor = cross(ba, ad);
    let s = sign(dot(cross(ba, nor), pa)) + sign(dot(cross(cb, nor), pb)) + sign(dot(cross(dc, nor), pc))
        + sign(dot(cross(ad, nor), pd));
    if s < 3.0 {
        return sqrt(min(min(min(edge2(ba, pa), edge2(cb, pb)), edge2(dc, pc)), edge2(ad, pd)));
    }
    return sqrt(dot(nor, pa) * dot(nor, pa) / dot2v(nor));
}

// iq sdCutSphere: w = sqrt(r^2-h^2); s = max((h-r) q.x^2 + w^2 (h+r-2 q.y), h q.x - w q.y)
// iq's formula keeps the part above y = h, so it is evaluated mirrored: y -> -y, h -> -h.
fn sd_cut_sphere(p: vec3<f32>, r: f32, h0: f32) -> f32 {
    let h = -h0;
    let w = sqrt(r * r - h * h);
    let q = vec2<f32>(length(p.xz), -p.y);
    let s = max((h - r) * q.x * q.x + w * w * (h + r - 2.0 * q.y), h * q.x - w * q.y);
    if s < 0.0 {
        return length(q) - r;
    }
    if q.x < w {
        return h - q.y;
    }
    return length(q - vec2<f32>(w, h));
}

// iq sdVesicaSegment: q = (radial, |axial|) about the centre; d = (r²-w²)/(2w); the tip (0, r) where r·q.x < d·(q.y-r), else |q-(-d,0)| - (d+w)
fn sd_vesica(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, w: f32) -> f32 {
    let c = (a + b) * 0.5;
    let l = length(b - a);
    let v = (b - a) / l;
    let y = dot(p - c, v);
    let q = vec2<f32>(length(p - c - y * v), abs(y));
    let r = 0.5 * l;
    let d = 0.5 * (r * r - w * w) / w;
    if r * q.x < d * (q.y - r) {
        return length(q - vec2<f32>(0.0, r));
    }
    return length(q - vec2<f32>(-d, 0.0)) - (d + w);
}

// The primitive with code `op` (sdf::shape::eval) at p.
fn primitive(op: u32, k0: vec4<f32>, k1: vec4<f32>, k2: vec4<f32>, p: vec3<f32>) -> f32 {
    switch op {
        case PRIM_PLANE: {
            return sd_plane(p, k0.xyz, k0.w);
        }
        case PRIM_SPHERE: {
            return sd_sphere(p, k0.x);
        }
        case PRIM_BOX: {
            return sd_box(p, k0.xyz);
        }
        case PRIM_ROUND_BOX: {
            return sd_round_box(p, k0.xyz, k0.w);
        }
        case PRIM_BOX_FRAME: {
            return sd_box_frame(p, k0.xyz, k0.w);
        }
        case PRIM_TORUS: {
            return sd_torus(p, k0.x, k0.y);
        }
        case PRIM_CAPPED_TORUS: {
            return sd_capped_torus(p, k0.xy, k0.z, k0.w);
        }
        case PRIM_LINK: {
            return sd_link(p, k0.x, k0.y, k0.z);
        }
        case PRIM_CYLINDER: {
            return sd_capped_cylinder(p, k0.x, k0.y);
        }
        case PRIM_INFINITE_CYLINDER: {
            return sd_infinite_cylinder(p, k0.x);
        }
        case PRIM_CAPSULE: {
            return sd_capsule(p, k0.xyz, vec3<f32>(k0.w, k1.x, k1.y), k1.z);
        }
        case PRIM_CAPPED_CONE: {
            return sd_capped_cone(p, k0.x, k0.y, k0.z);
        }
        case PRIM_ROUND_CONE: {
            return sd_round_cone(p, k0.x, k0.y, k0.z);
        }
        case PRIM_PYRAMID: {
            return sd_pyramid(p / k0.x, k0.y / k0.x) * k0.x;
        }
        case PRIM_OCTAHEDRON: {
            return sd_octahedron(p, k0.x);
        }
        case PRIM_HEX_PRISM: {
            return sd_hex_prism(p, k0.x, k0.y);
        }
        case PRIM_TRI_PRISM: {
            return sd_tri_prism(p, k0.x, k0.y);
        }
        case PRIM_ELLIPSOID: {
            return sd_ellipsoid(p, k0.xyz);
        }
        case OP_MESH: {
            return sd_mesh(u32(k0.x), p);
        }
        case PRIM_TRIANGLE: {
            return ud_triangle(p, k0.xyz, vec3<f32>(k0.w, k1.x, k1.y), vec3<f32>(k1.z, k1.w, k2.x));
        }
        case PRIM_QUAD: {
            return ud_quad(
                p,
                k0.xyz,
                vec3<f32>(k0.w, k1.x, k1.y),
                vec3<f32>(k1.z, k1.w, k2.x),
                k2.yzw,
            );
        }
        case PRIM_CUT_SPHERE: {
            return sd_cut_sphere(p, k0.x, k0.y);
        }
        case PRIM_VESICA: {
            return sd_vesica(p, k0.xyz, vec3<f32>(k0.w, k1.x, k1.y), k1.z);
        }
        default: {
            return inf();
        }
    }
}

// ---------------------------------------------------------------- combinators
// sdf/ops.rs: each returns (distance, weight of b).

// iq smin, normalized polynomial with blend factor
fn smin(a: f32, b: f32, k: f32, cubic: bool) -> vec2<f32> {
    if k <= 0.0 {
        if a <= b {
            return vec2<f32>(a, 0.0);
        }
        return vec2<f32>(b, 1.0);
    }
    var support = 4.0;
    if cubic {
        support = 6.0;
    }
    let h = 1.0 - min(abs(a - b) * (1.0 / (support * k)), 1.0);
    var w = h * h;
    if cubic {
        w = h * h * h;
    }
    let m = w * 0.5;
    let s = w * k;
    if a < b {
        return vec2<f32>(a - s, m);
    }
    return vec2<f32>(b - s, 1.0 - m);
}

fn smax(a: f32, b: f32, k: f32, cubic: bool) -> vec2<f32> {
    let r = smin(-a, -b, k, cubic);
    return vec2<f32>(-r.x, r.y);
}

fn op_intersect(a: f32, b: f32) -> vec2<f32> {
    if b > a {
        return vec2<f32>(b, 1.0);
    }
    return vec2<f32>(a, 0.0);
}

// max(min(a,b), -max(a,b))
fn op_xor(a: f32, b: f32) -> vec2<f32> {
    var lo = b;
    var hi = 1.0;
    if a <= b {
        lo = a;
        hi = 0.0;
    }
    let other = 1.0 - hi;
    let hi_d = max(a, b);
    if lo >= -hi_d {
        return vec2<f32>(lo, hi);
    }
    return vec2<f32>(-hi_d, other);
}

// ---------------------------------------------------------------- domain operators
// sdf/domain.rs

// glam's Quat * Vec3: v (w² − b·b) + b (2 v·b) + (b × v) 2w
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let b = q.xyz;
    let w = q.w;
    let b2 = dot(b, b);
    return v * (w * w - b2) + b * (dot(v, b) * 2.0) + cross(b, v) * (w * 2.0);
}

// iq opElongate (basic): q = p - clamp(p, -h, h)
fn elongate(p: vec3<f32>, h: vec3<f32>) -> vec3<f32> {
    return p - clamp(p, -h, h);
}

// iq opSymX: p.x = abs(p.x), per selected axis
fn mirror(p: vec3<f32>, axes: vec3<f32>) -> vec3<f32> {
    return select(p, abs(p), axes > vec3<f32>(0.5));
}

// f32::round: half away from zero (WGSL round() is half to even).
fn round_away(x: f32) -> f32 {
    let t = trunc(x);
    if abs(x - t) >= 0.5 {
        return t + sign(x);
    }
    return t;
}

// Domain repetition (iq sdfrepetition with the neighbour check): the cells
// to evaluate at p, as in domain::repeat_cells. Returns the cell ids
// (first, neighbour) per axis in .lo/.hi and the count per axis in .n.
struct RepeatCells {
    lo: vec3<f32>,
    hi: vec3<f32>,
    n: vec3<u32>,
}

fn repeat_cells(p: vec3<f32>, spacing: vec3<f32>, count: vec3<f32>, center: vec3<f32>) -> RepeatCells {
    var c: RepeatCells;
    let limited = count.x > 0.0 || count.y > 0.0 || count.z > 0.0;
    for (var a = 0; a < 3; a++) {
        let s = spacing[a];
        if s <= 0.0 {
            c.lo[a] = 0.0;
            c.hi[a] = 0.0;
            c.n[a] = 1u;
            continue;
        }
        var shift = 0.0;
        if limited {
            shift = (count[a] - 1.0) * 0.5;
        }
        // Relative to the centre of the child's box (of the nearest copy).
        let x = (p[a] - center[a]) / s + shift;
        var id = round_away(x);
        if limited {
            id = clamp(id, 0.0, count[a] - 1.0);
        }
        var o = -1.0;
        if x - id >= 0.0 {
            o = 1.0;
        }
        var nb = id + o;
        if limited {
            nb = clamp(nb, 0.0, count[a] - 1.0);
        }
        c.lo[a] = id - shift;
        c.hi[a] = nb - shift;
        c.n[a] = select(2u, 1u, nb == id);
    }
    return c;
}

// The local point of cell `j` (x fastest, as in repeat_cells).
fn repeat_point(p: vec3<f32>, spacing: vec3<f32>, c: RepeatCells, j: u32) -> vec3<f32> {
    let i0 = j % c.n.x;
    let i1 = (j / c.n.x) % c.n.y;
    let i2 = j / (c.n.x * c.n.y);
    let id = vec3<f32>(
        select(c.lo.x, c.hi.x, i0 == 1u),
        select(c.lo.y, c.hi.y, i1 == 1u),
        select(c.lo.z, c.hi.z, i2 == 1u),
    );
    return p - spacing * id;
}

// iq opTwist
fn twist(p: vec3<f32>, k: f32) -> vec3<f32> {
    let a = k * p.y;
    let s = sin(a);
    let c = cos(a);
    return vec3<f32>(c * p.x - s * p.z, p.y, s * p.x + c * p.z);
}

// iq opCheapBend
fn bend(p: vec3<f32>, k: f32) -> vec3<f32> {
    let a = k * p.x;
    let s = sin(a);
    let c = cos(a);
    return vec3<f32>(c * p.x - s * p.y, s * p.x + c * p.y, p.z);
}

// domain::radial_clamp: p projected onto the cylinder of radius r around Y
// (twist) or Z (bend), and how far outside it was (in .w).
fn radial_clamp(p: vec3<f32>, around_y: bool, r: f32) -> vec4<f32> {
    var q = p.xy;
    if around_y {
        q = p.xz;
    }
    let len = length(q);
    if len <= r {
        return vec4<f32>(p, 0.0);
    }
    let c = q * (r / len);
    if around_y {
        return vec4<f32>(c.x, p.y, c.y, len - r);
    }
    return vec4<f32>(c.x, c.y, p.z, len - r);
}

// ---------------------------------------------------------------- program operators
// What the flat program's instructions do with a node (field/eval.rs).

// The point `ni` (transform, elongate, mirror, twist, bend) gives its child
// (eval.rs map_point).
fn map_point(ni: u32, p: vec3<f32>) -> vec3<f32> {
    let n = nodes[ni];
    if n.op == OP_TRANSFORM {
        return quat_rotate(n.k0, p - n.k1.xyz) / vec3<f32>(n.k1.w, n.k2.x, n.k2.y);
    }
    if n.op == OP_ELONGATE {
        return elongate(p, n.k0.xyz);
    }
    if n.op == OP_MIRROR {
        return mirror(p, n.k0.xyz);
    }
    // Twist and bend: at the point projected onto the warp's cylinder.
    let twisting = n.op == OP_TWIST;
    let c = radial_clamp(p, twisting, n.k0.y);
    if twisting {
        return twist(c.xyz, n.k0.x);
    }
    return bend(c.xyz, n.k0.x);
}

// A child's shading normal v in the frame of `ni` at p, the point it maps
// (eval.rs map_normal): xyz, with w = 1; w = 0 through a twist or bend.
fn map_normal(ni: u32, p: vec3<f32>, v: vec3<f32>) -> vec4<f32> {
    let n = nodes[ni];
    if n.op == OP_TRANSFORM {
        // local = R⁻¹(p - t) / s, so the normal is R (v / s).
        let r = vec4<f32>(-n.k0.xyz, n.k0.w);
        return vec4<f32>(quat_rotate(r, v / vec3<f32>(n.k1.w, n.k2.x, n.k2.y)), 1.0);
    }
    if n.op == OP_ELONGATE {
        return vec4<f32>(select(vec3<f32>(0.0), v, abs(p) > n.k0.xyz), 1.0);
    }
    if n.op == OP_MIRROR {
        let on = n.k0.xyz > vec3<f32>(0.5);
        let below = p < vec3<f32>(0.0);
        let flip = vec3<bool>(on.x && below.x, on.y && below.y, on.z && below.z);
        return vec4<f32>(select(v, -v, flip), 1.0);
    }
    return vec4<f32>(0.0);
}

// The value of `ni` at p from its child's value d (eval.rs finish_point).
fn finish_point(ni: u32, p: vec3<f32>, d: f32) -> f32 {
    let n = nodes[ni];
    if n.op == OP_TRANSFORM {
        return d * n.k2.z;
    }
    if n.op == OP_TWIST || n.op == OP_BEND {
        // Outside the cylinder, the radial gap is a bound too.
        let outside = radial_clamp(p, n.op == OP_TWIST, n.k0.y).w;
        let e = d / n.k0.z;
        if outside > 0.0 {
            return max(e, outside);
        }
        return e;
    }
    return d;
}

// Child c's value d raised to its box distance when it is only a bound (eval.rs raise).
fn raise(c: u32, p: vec3<f32>, d: f32) -> f32 {
    if (nodes[c].flags & FLAG_EXACT) == 0u {
        let bd = box_distance(nodes[c].bmin.xyz, nodes[c].bmax.xyz, p);
        if bd > 0.0 {
            return max(d, bd);
        }
    }
    return d;
}

// How far beyond the nearest child a child of smooth union `ni` still
// blends (Blender::reach: support · k).
fn blend_reach(ni: u32) -> f32 {
    return select(4.0, 6.0, nodes[ni].k0.y > 0.5) * nodes[ni].k0.x;
}

// The cells repetition `ni` (OP_REPEAT) visits at p (domain::repeat_cells).
fn repeat_cells_of(ni: u32, p: vec3<f32>) -> RepeatCells {
    let n = nodes[ni];
    let child = indices[n.first];
    let center = (nodes[child].bmin.xyz + nodes[child].bmax.xyz) * 0.5;
    return repeat_cells(p, n.k0.xyz, vec3<f32>(n.k0.w, n.k1.x, n.k1.y), center);
}

// The program of p's cell (field/cells.rs Cells::lookup): (1, start, len)
// in `prog`, or (0, 0, 0) outside the grid. An empty cell runs the
// program it keeps for exact queries (Cells::empty_steps is off).
fn cell_program(p: vec3<f32>) -> vec3<u32> {
    let levels = params.cell_levels;
    let n = 1u << (2u * levels);
    let f = (p - params.cell_origin.xyz) / params.cell_size.xyz * f32(n);
    if !(min3(f) >= 0.0 && max3(f) < f32(n)) {
        return vec3<u32>(0u);
    }
    let u = min(vec3<u32>(f), vec3<u32>(n - 1u));
    var block = 0u;
    for (var l = 0u; l < levels; l++) {
        let s = 2u * (levels - 1u - l);
        let c = (u >> vec3<u32>(s)) & vec3<u32>(3u);
        let e = prog[params.cell_entries + block + c.x + 4u * c.y + 16u * c.z];
        let tag = e.x & CELL_TAG_KIND;
        if tag == CELL_SPLIT {
            block = e.y;
            continue;
        }
        var id = e.y;
        if tag == CELL_EMPTY {
            id = e.x >> 2u;
        }
        let r = prog[params.cell_programs + id];
        return vec3<u32>(1u, params.cell_code + r.x, r.y);
    }
    return vec3<u32>(0u);
}

// ---------------------------------------------------------------- materials

fn material(i: u32) -> Sample {
    let m = materials[i];
    return Sample(m.a, m.b, vec4<f32>(0.0));
}

// Surface::mix, with the shortcuts of the `Sample` impl.
fn mat_mix(a: Sample, b: Sample, t: f32) -> Sample {
    if t <= 0.0 {
        return a;
    }
    if t >= 1.0 {
        return b;
    }
    var m: Sample;
    m.a = a.a + (b.a - a.a) * t;
    m.b = a.b + (b.b - a.b) * t;
    m.n = a.n + (b.n - a.n) * t;
    return m;
}

// Surface::map_normal: the shading normal as map_sample_normal gives it
// (its length kept), or dropped (weight 0) where that gives none (w = 0).
fn map_sample(s: Sample, v: vec4<f32>) -> Sample {
    if s.n.w <= 0.0 {
        return s;
    }
    var r = s;
    if v.w == 0.0 {
        r.n = vec4<f32>(0.0);
    } else {
        r.n = vec4<f32>(normalize_or_zero(v.xyz) * length(s.n.xyz), s.n.w);
    }
    return r;
}

// Surface::shading_normal: the gradient normal g where no smooth mesh
// makes the surface, else blended with the meshes' normal.
fn shading_normal(s: Sample, g: vec3<f32>) -> vec3<f32> {
    if s.n.w <= 0.0 {
        return g;
    }
    let v = g * (1.0 - s.n.w) + s.n.xyz;
    let rcp = 1.0 / length(v);
    if rcp > 0.0 && rcp < inf() {
        return v * rcp;
    }
    return g;
}
