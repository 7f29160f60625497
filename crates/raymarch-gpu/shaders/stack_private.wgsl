// The evaluator's memory in private arrays: one set per invocation, shared
// by the two evaluators (never active together). Both evaluators are called
// from one place each in the render kernel, so a driver that inlines
// everything inlines each once.

var<private> vals: array<f32, VALUES>;
var<private> vals_s: array<Sample, VALUES>;
var<private> pts: array<vec3<f32>, POINTS>;
var<private> bheads: array<BlendHead, BLENDS>;
var<private> blend: array<Entry, BLEND_POOL>;
var<private> blend_s: array<Sample, BLEND_POOL>;
var<private> reps: array<RepFrame, REPEATS>;
var<private> reps_s: array<Sample, REPEATS>;
var<private> tstack: array<Entry, TSTACK_SLOTS>;

fn val_save(i: u32, d: f32) {
    vals[i] = d;
}

fn val_load(i: u32) -> f32 {
    return vals[i];
}

fn val_save_s(i: u32, m: Sample) {
    vals_s[i] = m;
}

fn val_load_s(i: u32) -> Sample {
    return vals_s[i];
}

fn pt_save(i: u32, p: vec3<f32>) {
    pts[i] = p;
}

fn pt_load(i: u32) -> vec3<f32> {
    return pts[i];
}

fn bhead_save(f: u32, h: BlendHead) {
    bheads[f] = h;
}

fn bhead_load(f: u32) -> BlendHead {
    return bheads[f];
}

fn blend_save(i: u32, e: Entry) {
    blend[i] = e;
}

fn blend_load(i: u32) -> Entry {
    return blend[i];
}

fn blend_save_s(i: u32, m: Sample) {
    blend_s[i] = m;
}

fn blend_load_s(i: u32) -> Sample {
    return blend_s[i];
}

fn rep_save(f: u32, r: RepFrame) {
    reps[f] = r;
}

fn rep_load(f: u32) -> RepFrame {
    return reps[f];
}

fn rep_save_s(f: u32, m: Sample) {
    reps_s[f] = m;
}

fn rep_load_s(f: u32) -> Sample {
    return reps_s[f];
}

fn tstack_save(i: u32, e: Entry) {
    tstack[i] = e;
}

fn tstack_load(i: u32) -> Entry {
    return tstack[i];
}

// Unused here (stack_scratch.wgsl's slot of the invocation).
var<private> slot: u32;

// Dispatches are not resumable here: GPUs run every loop to its end, and
// params.budget is unlimited.
fn resume() -> bool {
    return false;
}

fn suspend(out_of_budget: bool) {
}

fn finish() {
}
