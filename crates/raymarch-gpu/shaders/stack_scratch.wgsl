// The evaluator's memory in a storage buffer, for CPU drivers: every
// invocation of a dispatch owns a slot; word w of slot s is at
// w * params.slots + s, so neighbouring invocations touch neighbouring
// words. Never read before written, so never cleared.

@group(0) @binding(8) var<storage, read_write> scratch: array<u32>;

var<private> slot: u32;

fn sw(w: u32) -> u32 {
    return w * params.slots + slot;
}

fn val_save(i: u32, d: f32) {
    scratch[sw(SCR_VALS + i)] = bitcast<u32>(d);
}

fn val_load(i: u32) -> f32 {
    return bitcast<f32>(scratch[sw(SCR_VALS + i)]);
}

// Straight-line code: a loop here would count towards a CPU driver's
// limit on loop iterations.
fn mat_save(w: u32, m: Sample) {
    scratch[sw(w)] = bitcast<u32>(m.a.x);
    scratch[sw(w + 1u)] = bitcast<u32>(m.a.y);
    scratch[sw(w + 2u)] = bitcast<u32>(m.a.z);
    scratch[sw(w + 3u)] = bitcast<u32>(m.a.w);
    scratch[sw(w + 4u)] = bitcast<u32>(m.b.x);
    scratch[sw(w + 5u)] = bitcast<u32>(m.b.y);
    scratch[sw(w + 6u)] = bitcast<u32>(m.b.z);
    scratch[sw(w + 7u)] = bitcast<u32>(m.b.w);
    scratch[sw(w + 8u)] = bitcast<u32>(m.n.x);
    scratch[sw(w + 9u)] = bitcast<u32>(m.n.y);
    scratch[sw(w + 10u)] = bitcast<u32>(m.n.z);
    scratch[sw(w + 11u)] = bitcast<u32>(m.n.w);
}

fn mat_load(w: u32) -> Sample {
    var m: Sample;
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
    m.n = vec4<f32>(
        bitcast<f32>(scratch[sw(w + 8u)]),
        bitcast<f32>(scratch[sw(w + 9u)]),
        bitcast<f32>(scratch[sw(w + 10u)]),
        bitcast<f32>(scratch[sw(w + 11u)]),
    );
    return m;
}

fn val_save_s(i: u32, m: Sample) {
    mat_save(SCR_VALS_S + i * SAMPLE_WORDS, m);
}

fn val_load_s(i: u32) -> Sample {
    return mat_load(SCR_VALS_S + i * SAMPLE_WORDS);
}

fn pt_save(i: u32, p: vec3<f32>) {
    let w = SCR_PTS + i * 3u;
    scratch[sw(w)] = bitcast<u32>(p.x);
    scratch[sw(w + 1u)] = bitcast<u32>(p.y);
    scratch[sw(w + 2u)] = bitcast<u32>(p.z);
}

fn pt_load(i: u32) -> vec3<f32> {
    let w = SCR_PTS + i * 3u;
    return vec3<f32>(
        bitcast<f32>(scratch[sw(w)]),
        bitcast<f32>(scratch[sw(w + 1u)]),
        bitcast<f32>(scratch[sw(w + 2u)]),
    );
}

fn bhead_save(f: u32, h: BlendHead) {
    let w = SCR_BHEAD + f * 4u;
    scratch[sw(w)] = h.node;
    scratch[sw(w + 1u)] = h.mat;
    scratch[sw(w + 2u)] = h.n;
    scratch[sw(w + 3u)] = bitcast<u32>(h.min);
}

fn bhead_load(f: u32) -> BlendHead {
    let w = SCR_BHEAD + f * 4u;
    return BlendHead(scratch[sw(w)], scratch[sw(w + 1u)], scratch[sw(w + 2u)], bitcast<f32>(scratch[sw(w + 3u)]));
}

fn entry_save(w: u32, e: Entry) {
    scratch[sw(w)] = bitcast<u32>(e.d);
    scratch[sw(w + 1u)] = e.i;
}

fn entry_load(w: u32) -> Entry {
    return Entry(bitcast<f32>(scratch[sw(w)]), scratch[sw(w + 1u)]);
}

fn blend_save(i: u32, e: Entry) {
    entry_save(SCR_BLEND + i * 2u, e);
}

fn blend_load(i: u32) -> Entry {
    return entry_load(SCR_BLEND + i * 2u);
}

fn blend_save_s(i: u32, m: Sample) {
    mat_save(SCR_BLEND_S + i * SAMPLE_WORDS, m);
}

fn blend_load_s(i: u32) -> Sample {
    return mat_load(SCR_BLEND_S + i * SAMPLE_WORDS);
}

fn rep_save(f: u32, r: RepFrame) {
    let w = SCR_REP + f * 4u;
    scratch[sw(w)] = r.j;
    scratch[sw(w + 1u)] = r.m;
    scratch[sw(w + 2u)] = bitcast<u32>(r.d);
    scratch[sw(w + 3u)] = r.i;
}

fn rep_load(f: u32) -> RepFrame {
    let w = SCR_REP + f * 4u;
    return RepFrame(scratch[sw(w)], scratch[sw(w + 1u)], bitcast<f32>(scratch[sw(w + 2u)]), scratch[sw(w + 3u)]);
}

fn rep_save_s(f: u32, m: Sample) {
    mat_save(SCR_REP_S + f * SAMPLE_WORDS, m);
}

fn rep_load_s(f: u32) -> Sample {
    return mat_load(SCR_REP_S + f * SAMPLE_WORDS);
}

fn tstack_save(i: u32, e: Entry) {
    entry_save(SCR_TSTACK + i * 2u, e);
}

fn tstack_load(i: u32) -> Entry {
    return entry_load(SCR_TSTACK + i * 2u);
}

// Resumable dispatches. A CPU driver may stop a long loop (lavapipe's
// gallivm ends the loops of a group of lanes once their back edges reach
// 65535 in all, and since it runs every loop of a loop body, masked, for
// every iteration of that body, each evaluator step costs one back edge per
// loop in the step's code), so the kernel runs at most params.budget steps
// per dispatch, stores the pixel's State and counts it in status[0]; the
// host dispatches again (params.round > 0) until none is left. status[1]
// counts invocations whose loop ended before their budget did: the
// driver's limit was reached, after status[2] steps at least, and the host
// retries with a smaller budget.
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
        atomicMin(&status[2], u32(params.budget - budget));
    }
}

// The pixel is done: later rounds skip it.
fn finish() {
    states[slot].ph = PH_END;
}
