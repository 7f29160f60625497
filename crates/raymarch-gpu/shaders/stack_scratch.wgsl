// The evaluator's memory in a storage buffer, for CPU drivers: every
// invocation of a dispatch owns a slot; word w of slot s is at
// w * params.slots + s, so neighbouring invocations touch neighbouring
// words. Never read before written, so never cleared.

@group(0) @binding(8) var<storage, read_write> scratch: array<u32>;

var<private> slot: u32;

fn sw(w: u32) -> u32 {
    return w * params.slots + slot;
}

fn frame_save(i: u32, f: Frame) {
    let w = SCR_FRAMES + i * 14u;
    scratch[sw(w)] = f.node;
    scratch[sw(w + 1u)] = f.mat;
    scratch[sw(w + 2u)] = f.k;
    scratch[sw(w + 3u)] = f.j;
    scratch[sw(w + 4u)] = f.i;
    scratch[sw(w + 5u)] = f.a;
    scratch[sw(w + 6u)] = f.b;
    scratch[sw(w + 7u)] = f.t;
    scratch[sw(w + 8u)] = f.bl;
    scratch[sw(w + 9u)] = bitcast<u32>(f.d);
    scratch[sw(w + 10u)] = bitcast<u32>(f.x);
    scratch[sw(w + 11u)] = bitcast<u32>(f.p.x);
    scratch[sw(w + 12u)] = bitcast<u32>(f.p.y);
    scratch[sw(w + 13u)] = bitcast<u32>(f.p.z);
}

fn frame_load(i: u32) -> Frame {
    let w = SCR_FRAMES + i * 14u;
    var f: Frame;
    f.node = scratch[sw(w)];
    f.mat = scratch[sw(w + 1u)];
    f.k = scratch[sw(w + 2u)];
    f.j = scratch[sw(w + 3u)];
    f.i = scratch[sw(w + 4u)];
    f.a = scratch[sw(w + 5u)];
    f.b = scratch[sw(w + 6u)];
    f.t = scratch[sw(w + 7u)];
    f.bl = scratch[sw(w + 8u)];
    f.d = bitcast<f32>(scratch[sw(w + 9u)]);
    f.x = bitcast<f32>(scratch[sw(w + 10u)]);
    f.p = vec3<f32>(
        bitcast<f32>(scratch[sw(w + 11u)]),
        bitcast<f32>(scratch[sw(w + 12u)]),
        bitcast<f32>(scratch[sw(w + 13u)]),
    );
    return f;
}

fn mat_save(w: u32, m: Material) {
    scratch[sw(w)] = bitcast<u32>(m.a.x);
    scratch[sw(w + 1u)] = bitcast<u32>(m.a.y);
    scratch[sw(w + 2u)] = bitcast<u32>(m.a.z);
    scratch[sw(w + 3u)] = bitcast<u32>(m.a.w);
    scratch[sw(w + 4u)] = bitcast<u32>(m.b.x);
    scratch[sw(w + 5u)] = bitcast<u32>(m.b.y);
    scratch[sw(w + 6u)] = bitcast<u32>(m.b.z);
    scratch[sw(w + 7u)] = bitcast<u32>(m.b.w);
}

fn mat_load(w: u32) -> Material {
    var m: Material;
    m.a = vec4<f32>(
        bitcast<f32>(scratch[sw(w)]),
        bitcast<f32>(scratch[sw(w + 1u)]),
        bitcast<f32>(scratch[sw(w + 2u)]),
        bitcast<f32>(scratch[sw(w + 3u)]),
    );
    m.b = vec4<f32>(
        bitcast<f32>(scratch[sw(w + 4u)]),
        bitcast<f32>(scratch[sw(w + 5u)]),
        bitcast<f32>(scratch[sw(w + 6u)]),
        bitcast<f32>(scratch[sw(w + 7u)]),
    );
    return m;
}

fn frame_save_s(i: u32, m: Material) {
    mat_save(SCR_FRAMES_S + i * 8u, m);
}

fn frame_load_s(i: u32) -> Material {
    return mat_load(SCR_FRAMES_S + i * 8u);
}

fn entry_save(w: u32, e: Entry) {
    scratch[sw(w)] = bitcast<u32>(e.d);
    scratch[sw(w + 1u)] = e.i;
}

fn entry_load(w: u32) -> Entry {
    return Entry(bitcast<f32>(scratch[sw(w)]), scratch[sw(w + 1u)]);
}

fn tstack_save(i: u32, e: Entry) {
    entry_save(SCR_TSTACK + i * 2u, e);
}

fn tstack_load(i: u32) -> Entry {
    return entry_load(SCR_TSTACK + i * 2u);
}

fn blend_save(i: u32, e: Entry) {
    entry_save(SCR_BLEND + i * 2u, e);
}

fn blend_load(i: u32) -> Entry {
    return entry_load(SCR_BLEND + i * 2u);
}

fn blend_save_s(i: u32, m: Material) {
    mat_save(SCR_BLEND_S + i * 8u, m);
}

fn blend_load_s(i: u32) -> Material {
    return mat_load(SCR_BLEND_S + i * 8u);
}

// Resumable dispatches. A CPU driver may stop a long loop (lavapipe's
// gallivm ends every loop after 65535 iterations in all), so the kernel
// runs at most params.budget steps per dispatch, stores the pixel's State
// and counts it in status[0]; the host dispatches again (params.round > 0)
// until none is left. status[1] counts invocations whose loop ended before
// their budget did: the driver's limit was reached, and the host retries
// with a smaller budget.
@group(0) @binding(9) var<storage, read_write> states: array<State>;
@group(0) @binding(10) var<storage, read_write> status: array<atomic<u32>>;

// Loads the State of an earlier round; false on the first.
fn resume() -> bool {
    if params.round == 0u {
        return false;
    }
    if states[slot].ph == PH_END {
        st.ph = PH_END;
    } else {
        st = states[slot];
    }
    return true;
}

fn suspend(out_of_budget: bool) {
    states[slot] = st;
    if out_of_budget {
        atomicAdd(&status[0], 1u);
    } else {
        atomicAdd(&status[1], 1u);
    }
}

// The pixel is done: later rounds skip it.
fn finish() {
    states[slot].ph = PH_END;
}
