// The evaluator's memory (see eval.wgsl): suspended frames, the shared BVH
// traversal stack and the blend buffers, behind small accessor functions.
// Two implementations: stack_private.wgsl (private arrays: GPUs) and
// stack_scratch.wgsl (a storage buffer: CPU drivers such as lavapipe, which
// compile dynamically indexed private arrays into long branch ladders).

struct Frame {
    node: u32,
    mat: u32,
    k: u32,
    j: u32,
    i: u32,
    a: u32,
    b: u32,
    t: u32,
    bl: u32,
    d: f32,
    x: f32,
    p: vec3<f32>,
}

// A BVH traversal entry (box distance, node) or a blend entry (distance, child).
struct Entry {
    d: f32,
    i: u32,
}

