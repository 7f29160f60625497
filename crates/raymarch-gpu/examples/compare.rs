//! Debugging aid: renders a scene on the CPU and the GPU and lists the
//! pixels that differ most, writing both images (enlarged) to /tmp.
//!
//! cargo run --release -p raymarch-gpu --example compare -- SCENE.json [WxH] [naive|bvh]

use raymarch::accel::AccelKind;
use raymarch::render::{render, RenderOptions};
use raymarch_gpu::GpuRenderer;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let path = args.first().ok_or("usage: compare SCENE.json [WxH] [naive|bvh]")?;
    let scene = raymarch::scene::load(std::path::Path::new(path))?;
    let mut s = scene.render;
    if let Some((w, h)) = args.get(1).and_then(|a| a.split_once('x')) {
        s.width = w.parse()?;
        s.height = h.parse()?;
    }
    let accel = if args.get(2).is_some_and(|a| a == "naive") {
        AccelKind::Naive
    } else {
        AccelKind::Bvh
    };
    let sdf = scene.compile(accel);
    let (cpu, _) = render(
        &scene,
        &sdf,
        &s,
        &RenderOptions {
            aovs: true,
            ..Default::default()
        },
    )?;
    // COMPARE_STACKS=private|scratch, COMPARE_LIMITS=values,points,blends,repeats,traversal
    let mut opts = raymarch_gpu::GpuOptions::default();
    match std::env::var("COMPARE_STACKS").as_deref() {
        Ok("private") => opts.stacks = Some(raymarch_gpu::Stacks::Private),
        Ok("scratch") => opts.stacks = Some(raymarch_gpu::Stacks::Scratch),
        _ => {}
    }
    if let Ok(l) = std::env::var("COMPARE_LIMITS") {
        let v: Vec<u32> = l.split(',').map(|x| x.parse().unwrap()).collect();
        opts.limits = raymarch_gpu::StackLimits {
            values: v[0],
            points: v[1],
            blends: v[2],
            repeats: v[3],
            traversal: v[4],
        };
    }
    let mut gpu = GpuRenderer::with_options(&opts)?;
    let (g, _) = gpu.render(&scene, &sdf, &s, true)?;
    let (a, b) = (cpu.to_srgb8(), g.to_srgb8());
    let mut diffs: Vec<(i32, usize)> = (0..cpu.color.len())
        .map(|i| {
            (
                (0..3)
                    .map(|c| (a[3 * i + c] as i32 - b[3 * i + c] as i32).abs())
                    .max()
                    .unwrap_or(0),
                i,
            )
        })
        .collect();
    diffs.sort_by(|x, y| y.cmp(x));
    for &(d, i) in diffs.iter().take(12) {
        let (x, y) = (i as u32 % s.width, i as u32 / s.width);
        println!(
            "({x:3},{y:3}) diff {d:3}  cpu {:?} d={:.4} n={:?} st={}  gpu {:?} d={:.4} n={:?} st={}",
            &a[3 * i..3 * i + 3],
            cpu.depth[i],
            cpu.normal[i].to_array().map(|v| (v * 100.0).round() / 100.0),
            cpu.steps[i],
            &b[3 * i..3 * i + 3],
            g.depth[i],
            g.normal[i].to_array().map(|v| (v * 100.0).round() / 100.0),
            g.steps[i]
        );
    }
    // Probe the CPU's hit points of the worst pixels on the GPU.
    let cam = scene.camera;
    let frame = cam.frame();
    let mut pts = Vec::new();
    for &(_, i) in diffs.iter().take(6) {
        let (x, y) = (i as u32 % s.width, i as u32 / s.width);
        let ray = cam.ray(&frame, x as f32 + 0.5, y as f32 + 0.5, s.width, s.height);
        if cpu.depth[i].is_finite() {
            let t = cpu.depth[i] / ray.dir.dot(frame.forward);
            pts.push(ray.at(t));
        }
    }
    let probes = gpu.probe(&sdf, &pts)?;
    for (p, o) in pts.iter().zip(&probes) {
        let mut c = raymarch::accel::Counters::default();
        let (d, m) = sdf.surface(*p, &mut c);
        println!("at {p:?}: gpu {o:?}\n          cpu d={d} {m:?}");
    }
    for &(_, i) in diffs.iter().take(3) {
        println!("linear cpu {:?} gpu {:?}", cpu.color[i], g.color[i]);
    }
    let mx = g.color.iter().map(|c| c.x).fold(0.0f32, f32::max);
    let my = g.color.iter().map(|c| c.y).fold(0.0f32, f32::max);
    println!("max iter {mx} max main {my}");
    let mut v: Vec<(f32, f32, f32)> = g.color.iter().map(|c| (c.x, c.y, c.z)).collect();
    v.sort_by(|a, b| b.0.total_cmp(&a.0));
    println!("{:?}", &v[..10]);
    let big = |f: &raymarch::render::Film| {
        let im = f.to_image();
        image::imageops::resize(
            &im,
            im.width() * 8,
            im.height() * 8,
            image::imageops::FilterType::Nearest,
        )
    };
    big(&cpu).save("/tmp/compare-cpu.png")?;
    big(&g).save("/tmp/compare-gpu.png")?;
    Ok(())
}
