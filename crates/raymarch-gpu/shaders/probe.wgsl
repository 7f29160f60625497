// A second entry point for tests and debugging: the distance and the
// material at given points, through the same evaluators. The points come
// in `pixels[i].color` (params.width of them); out go depth = eval_d,
// steps = bits of eval_m's distance, normal = eval_m's base colour and
// color.x = its roughness.
@compute @workgroup_size(64, 1, 1)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= params.width {
        return;
    }
    slot = i;
    let p = pixels[i].color;
    let d = eval_d(params.root, p);
    let s = eval_m(params.root, p);
    var o: Pixel;
    o.color = vec3<f32>(s.m.a.w, s.m.b.x, 0.0);
    o.depth = d;
    o.normal = s.m.a.xyz;
    o.steps = bitcast<u32>(s.d);
    pixels[i] = o;
}
