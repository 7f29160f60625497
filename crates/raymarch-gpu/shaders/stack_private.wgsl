// The evaluator's memory in private arrays: one set per invocation, shared
// by the two evaluators (never active together), zero-initialised once per
// invocation. Both evaluators are called from one place each in the render
// kernel, so a driver that inlines everything inlines each once.

var<private> frames: array<Frame, MAX_DEPTH>;
var<private> frames_s: array<Material, MAX_DEPTH>;
var<private> tstack: array<Entry, TSTACK_SLOTS>;
var<private> blend: array<Entry, BLEND_POOL>;
var<private> blend_s: array<Material, BLEND_POOL>;

fn frame_save(i: u32, f: Frame) {
    frames[i] = f;
}

fn frame_load(i: u32) -> Frame {
    return frames[i];
}

fn frame_save_s(i: u32, m: Material) {
    frames_s[i] = m;
}

fn frame_load_s(i: u32) -> Material {
    return frames_s[i];
}

fn tstack_save(i: u32, e: Entry) {
    tstack[i] = e;
}

fn tstack_load(i: u32) -> Entry {
    return tstack[i];
}

fn blend_save(i: u32, e: Entry) {
    blend[i] = e;
}

fn blend_load(i: u32) -> Entry {
    return blend[i];
}

fn blend_save_s(i: u32, m: Material) {
    blend_s[i] = m;
}

fn blend_load_s(i: u32) -> Material {
    return blend_s[i];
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
