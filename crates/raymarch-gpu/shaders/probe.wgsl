// A second entry point for tests and debugging: the distance and the
// material at given points, through the same evaluators (and, like the
// render kernel, resumable). The points come in `pixels[i].color`
// (params.width of them); out go depth = eval_d, steps = bits of eval_m's
// distance, normal = eval_m's base colour, color.xy = roughness, metallic.
@compute @workgroup_size(64, 1, 1)
fn probe(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = gid.x;
    if i >= params.width {
        return;
    }
    slot = i;
    let p = pixels[i].color;
    if !resume() {
        st.ph = 0u;
        eval_begin_d(p);
    } else if st.ph == PH_END {
        return;
    }
    budget = params.budget;
    loop {
        if st.ph == PH_END || budget <= 0 {
            break;
        }
        budget -= 1;
        if st.ph == 0u {
            if eval_run_d() {
                st.d = st.rd;
                st.ph = 1u;
                eval_begin_m(p);
            }
        } else if eval_run_m() {
            st.ph = PH_END;
        }
    }
    if st.ph != PH_END {
        suspend(budget <= 0);
        return;
    }
    var o: Pixel;
    o.color = vec3<f32>(st.rs.a.w, st.rs.b.x, 0.0);
    o.depth = st.d;
    o.normal = st.rs.a.xyz;
    o.steps = bitcast<u32>(st.rd);
    pixels[i] = o;
    finish();
}
