// Presents a rendered frame in a window: one full-screen triangle whose
// fragments read the frame's pixels (the render kernel's `Pixel` records),
// tone map and encode them exactly as the CPU's `shade::to_srgb8` does (or
// colour the step counts), and blend the overlay's RGBA8 texels on top.

struct Px {
    color: vec3<f32>,
    depth: f32,
    normal: vec3<f32>,
    steps: u32,
};

struct Present {
    width: u32,
    height: u32,
    // 0: colour; 1: step-count heatmap.
    mode: u32,
    // Rows at the top that the overlay buffer covers.
    overlay_rows: u32,
    // Steps shown as the hottest colour.
    heat_max: f32,
    // 1 when the surface format encodes sRGB itself.
    srgb_target: u32,
    win_width: u32,
    win_height: u32,
};

@group(0) @binding(0) var<uniform> pr: Present;
@group(0) @binding(1) var<storage, read> frame: array<Px>;
@group(0) @binding(2) var<storage, read> overlay: array<u32>;

@vertex
fn vs(@builtin(vertex_index) i: u32) -> @builtin(position) vec4<f32> {
    let x = f32((i << 1u) & 2u);
    let y = f32(i & 2u);
    return vec4<f32>(x * 2.0 - 1.0, 1.0 - y * 2.0, 0.0, 1.0);
}

// ACES filmic fit (Narkowicz 2015), as `shade::tonemap`.
fn tonemap(x: vec3<f32>) -> vec3<f32> {
    return clamp((x * (2.51 * x + 0.03)) / (x * (2.43 * x + 0.59) + 0.14), vec3<f32>(0.0), vec3<f32>(1.0));
}

fn encode(x: f32) -> f32 {
    if x <= 0.0031308 {
        return 12.92 * x;
    }
    return 1.055 * pow(x, 1.0 / 2.4) - 0.055;
}

fn decode(x: f32) -> f32 {
    if x <= 0.04045 {
        return x / 12.92;
    }
    return pow((x + 0.055) / 1.055, 2.4);
}

// The step-count colour map, as the viewer's `heat` on the CPU.
fn heat(v: f32) -> vec3<f32> {
    return clamp(vec3<f32>(1.5) - abs(4.0 * v - vec3<f32>(3.0, 2.0, 1.0)), vec3<f32>(0.0), vec3<f32>(1.0));
}

@fragment
fn fs(@builtin(position) pos: vec4<f32>) -> @location(0) vec4<f32> {
    let x = min(u32(pos.x * f32(pr.width) / f32(pr.win_width)), pr.width - 1u);
    let y = min(u32(pos.y * f32(pr.height) / f32(pr.win_height)), pr.height - 1u);
    let i = y * pr.width + x;
    let px = frame[i];
    var c: vec3<f32>;
    if pr.mode == 1u {
        c = heat(clamp(f32(px.steps) / pr.heat_max, 0.0, 1.0));
    } else {
        let t = tonemap(px.color);
        c = vec3<f32>(encode(t.x), encode(t.y), encode(t.z));
    }
    // Quantized as the 8-bit PNG is.
    c = floor(clamp(c * 255.0 + 0.5, vec3<f32>(0.0), vec3<f32>(255.0))) / 255.0;
    if y < pr.overlay_rows {
        let o = unpack4x8unorm(overlay[i]);
        c = mix(c, o.rgb, o.a);
    }
    if pr.srgb_target == 1u {
        c = vec3<f32>(decode(c.x), decode(c.y), decode(c.z));
    }
    return vec4<f32>(c, 1.0);
}
