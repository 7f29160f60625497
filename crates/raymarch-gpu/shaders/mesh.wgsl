// Triangle meshes: the signed distance of op OP_MESH, mirroring
// raymarch::mesh (triangle.rs, sign.rs) formula for formula in f32. The
// traversal walks the binary BVH (bvh.rs) where the CPU walks its four-wide
// collapse (wide.rs); both prune exactly, so they find the same triangle.
//
// `mesh_data` is raymarch_gpu::layout::mesh_buffer: two header vec4 per mesh
// (bitcast u32: first BVH node, first triangle, first pseudo-normal record,
// 1 when signed; first corner-normal record), then each mesh's records byte
// for byte, in vec4 units:
//   BvhNode        raymarch::mesh::BvhNode         32 bytes (2 vec4)
//   Triangle       raymarch::mesh::Triangle        64 bytes (4 vec4)
//   PseudoNormals  raymarch::mesh::PseudoNormals   96 bytes (6 vec4)
//   CornerNormals  raymarch::mesh::CornerNormals   48 bytes (3 vec4)

@group(0) @binding(11) var<storage, read> mesh_data: array<vec4<f32>>;

// The nearest triangle of the last sd_mesh (its index in the mesh), for
// the shading normal after it (mesh_shading_normal).
var<private> mesh_best: u32;

// Squared distance from q to the segment from the origin to e (inv = 1 / |e|²).
fn mesh_seg_dist2(e: vec3<f32>, q: vec3<f32>, inv: f32) -> f32 {
    let d = e * clamp(dot(e, q) * inv, 0.0, 1.0) - q;
    return dot(d, d);
}

// Triangle::dist2: the plane's squared distance when p projects inside, else
// the nearest edge's (iq, "distance to triangle", iquilezles.org/articles/triangledistance).
fn mesh_tri_dist2(t: u32, p: vec3<f32>) -> f32 {
    let a4 = mesh_data[t];
    let b4 = mesh_data[t + 1u];
    let c4 = mesh_data[t + 2u];
    let n = mesh_data[t + 3u].xyz;
    let ba = b4.xyz - a4.xyz;
    let cb = c4.xyz - b4.xyz;
    let ac = a4.xyz - c4.xyz;
    let pa = p - a4.xyz;
    let pb = p - b4.xyz;
    let pc = p - c4.xyz;
    let inside = min(min(dot(cross(n, ba), pa), dot(cross(n, cb), pb)), dot(cross(n, ac), pc)) >= 0.0;
    let face = dot(n, pa) * dot(n, pa);
    let edge = min(min(mesh_seg_dist2(ba, pa, a4.w), mesh_seg_dist2(cb, pb, b4.w)), mesh_seg_dist2(ac, pc, c4.w));
    return select(edge, face, inside);
}

// Squared distance to the triangle's box: a cheap test before its distance.
fn mesh_tri_box_dist2(t: u32, p: vec3<f32>) -> f32 {
    let a = mesh_data[t].xyz;
    let b = mesh_data[t + 1u].xyz;
    let c = mesh_data[t + 2u].xyz;
    let d = max(max(min(min(a, b), c) - p, p - max(max(a, b), c)), vec3<f32>(0.0));
    return dot(d, d);
}

// Squared distance to node i's box (node = 2 vec4 from base).
fn mesh_box_dist2(i: u32, p: vec3<f32>) -> f32 {
    let d = max(max(mesh_data[i].xyz - p, p - mesh_data[i + 1u].xyz), vec3<f32>(0.0));
    return dot(d, d);
}

// Closest point on triangle abc and its feature (0..3 vertex, 3..6 edge ab,
// bc, ca, 6 face): Ericson, Real-Time Collision Detection, §5.1.5.
struct MeshClosest {
    q: vec3<f32>,
    feature: u32,
}

// f32::MIN_POSITIVE: keeps the edge projections finite for 0 / 0 (as on the CPU).
const F32_MIN_POSITIVE: f32 = 1.17549435e-38;

fn mesh_closest_point(p: vec3<f32>, a: vec3<f32>, b: vec3<f32>, c: vec3<f32>) -> MeshClosest {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = dot(ab, ap);
    let d2 = dot(ac, ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return MeshClosest(a, 0u);
    }
    let bp = p - b;
    let d3 = dot(ab, bp);
    let d4 = dot(ac, bp);
    if d3 >= 0.0 && d4 <= d3 {
        return MeshClosest(b, 1u);
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        return MeshClosest(a + ab * (d1 / max(d1 - d3, F32_MIN_POSITIVE)), 3u);
    }
    let cp = p - c;
    let d5 = dot(ab, cp);
    let d6 = dot(ac, cp);
    if d6 >= 0.0 && d5 <= d6 {
        return MeshClosest(c, 2u);
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        return MeshClosest(a + ac * (d2 / max(d2 - d6, F32_MIN_POSITIVE)), 5u);
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        return MeshClosest(b + (c - b) * ((d4 - d3) / max((d4 - d3) + (d5 - d6), F32_MIN_POSITIVE)), 4u);
    }
    let denom = 1.0 / (va + vb + vc);
    return MeshClosest(a + ab * (vb * denom) + ac * (vc * denom), 6u);
}

// TriMesh::distance: the nearest triangle (nearer child first, boxes pruned
// against the best squared distance, a fixed stack), then the sign of the closest
// feature's angle-weighted pseudo-normal (Bærentzen and Aanæs 2005).
fn sd_mesh(mesh: u32, p: vec3<f32>) -> f32 {
    let h = bitcast<vec4<u32>>(mesh_data[2u * mesh]);
    let nb = h.x;
    let tb = h.y;
    var stack_node: array<u32, MESH_STACK>;
    var stack_d: array<f32, MESH_STACK>;
    var sp = 0u;
    var node = 0u;
    var best = 0u;
    var best2 = inf();
    loop {
        let hdr = bitcast<vec4<u32>>(mesh_data[nb + 2u * node]);
        let count = bitcast<u32>(mesh_data[nb + 2u * node + 1u].w);
        var descend = false;
        if count > 0u {
            for (var j = hdr.w; j < hdr.w + count; j += 1u) {
                let t = tb + 4u * j;
                if mesh_tri_box_dist2(t, p) >= best2 {
                    continue;
                }
                let d2 = mesh_tri_dist2(t, p);
                if d2 < best2 {
                    best = j;
                    best2 = d2;
                }
            }
        } else {
            let l = node + 1u;
            let r = hdr.w;
            let dl = mesh_box_dist2(nb + 2u * l, p);
            let dr = mesh_box_dist2(nb + 2u * r, p);
            let left_first = dl <= dr;
            let near = select(r, l, left_first);
            let far = select(l, r, left_first);
            let dn = min(dl, dr);
            let df = select(dl, dr, left_first);
            if dn < best2 {
                if df < best2 && sp < MESH_STACK {
                    stack_node[sp] = far;
                    stack_d[sp] = df;
                    sp += 1u;
                }
                node = near;
                descend = true;
            }
        }
        if !descend {
            // Pop the next node still closer than the best.
            var found = false;
            loop {
                if sp == 0u {
                    break;
                }
                sp -= 1u;
                if stack_d[sp] < best2 {
                    node = stack_node[sp];
                    found = true;
                    break;
                }
            }
            if !found {
                break;
            }
        }
    }
    mesh_best = best;
    let d = sqrt(best2);
    if h.w == 0u {
        return d;
    }
    let t = tb + 4u * best;
    let c = mesh_closest_point(p, mesh_data[t].xyz, mesh_data[t + 1u].xyz, mesh_data[t + 2u].xyz);
    // PseudoNormals: 3 vertex normals, then 3 edge normals; the face's is the triangle's.
    var n = mesh_data[t + 3u].xyz;
    let pn = h.z + 6u * best;
    if c.feature < 6u {
        n = mesh_data[pn + c.feature].xyz;
    }
    return select(d, -d, dot(p - c.q, n) < 0.0);
}

// TriMesh::distance_and_normal's normal, at p after sd_mesh(mesh, p): the
// corner normals of the nearest triangle interpolated at the closest point
// (CornerNormals::at: Ericson's barycentric coordinates, clamped), turned
// to p's side for an open mesh.
fn mesh_shading_normal(mesh: u32, p: vec3<f32>) -> vec3<f32> {
    let h = bitcast<vec4<u32>>(mesh_data[2u * mesh]);
    let t = h.y + 4u * mesh_best;
    let a = mesh_data[t].xyz;
    let b = mesh_data[t + 1u].xyz;
    let c = mesh_data[t + 2u].xyz;
    let fn_ = mesh_data[t + 3u].xyz;
    let q = mesh_closest_point(p, a, b, c).q;
    let v0 = b - a;
    let v1 = c - a;
    let v2 = q - a;
    let d00 = dot(v0, v0);
    let d01 = dot(v0, v1);
    let d11 = dot(v1, v1);
    let d20 = dot(v2, v0);
    let d21 = dot(v2, v1);
    let inv = 1.0 / (d00 * d11 - d01 * d01);
    let v = clamp((d11 * d20 - d01 * d21) * inv, 0.0, 1.0);
    let w = clamp((d00 * d21 - d01 * d20) * inv, 0.0, 1.0);
    let u = max(1.0 - v - w, 0.0);
    let cn = bitcast<u32>(mesh_data[2u * mesh + 1u].x) + 3u * mesh_best;
    let s = mesh_data[cn].xyz * u + mesh_data[cn + 1u].xyz * v + mesh_data[cn + 2u].xyz * w;
    let len = length(s);
    var n = fn_;
    if len > 1e-6 && len < inf() {
        n = s / len;
    }
    if h.w == 0u && dot(p - q, fn_) < 0.0 {
        n = -n;
    }
    return n;
}
