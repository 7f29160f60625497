// The evaluator's memory (see eval.wgsl): the flat program's stacks
// (values, points, blend frames, repetition frames) and the traversal
// stack of the one BVH walked at a time, behind small accessor functions.
// Two implementations: stack_private.wgsl (private arrays: GPUs) and
// stack_scratch.wgsl (a storage buffer: CPU drivers such as lavapipe, which
// compile dynamically indexed private arrays into long branch ladders, and
// whose dispatches are split into resumable rounds).

// A BVH traversal entry (box distance, node) or a blend entry (distance, child).
struct Entry {
    d: f32,
    i: u32,
}

// The head of a blend frame (accel::Blender): the smooth union's node (k and
// blend), its material (the sample when nothing is offered), the entries
// kept, and the nearest distance offered.
struct BlendHead {
    node: u32,
    mat: u32,
    n: u32,
    min: f32,
}

// A repetition frame: the next cell j of m, and the nearest so far
// (accel::Nearest: distance, cell; its material in the `_s` stack).
struct RepFrame {
    j: u32,
    m: u32,
    d: f32,
    i: u32,
}

// A value of the value stack: a distance and, in the material evaluator, a
// material (no_material() in the distance evaluator).
struct Val {
    d: f32,
    s: Sample,
}

fn no_material() -> Sample {
    return Sample(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
}

