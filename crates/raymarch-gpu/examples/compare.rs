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
    let accel = if args.get(2).is_some_and(|a| a == "naive") { AccelKind::Naive } else { AccelKind::Bvh };
    let sdf = scene.compile(accel)?;
    let (cpu, _) = render(&scene, &sdf, &s, &RenderOptions { aovs: true, ..Default::default() })?;
    let mut gpu = GpuRenderer::new()?;
    let (g, _) = gpu.render(&scene, &sdf, &s, true)?;
    let (a, b) = (cpu.to_srgb8(), g.to_srgb8());
    let mut diffs: Vec<(i32, usize)> = (0..cpu.color.len())
        .map(|i| ((0..3).map(|c| (a[3 * i + c] as i32 - b[3 * i + c] as i32).abs()).max().unwrap_or(0), i))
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
    let big = |f: &raymarch::render::Film| {
        let im = f.to_image();
        image::imageops::resize(&im, im.width() * 8, im.height() * 8, image::imageops::FilterType::Nearest)
    };
    big(&cpu).save("/tmp/compare-cpu.png")?;
    big(&g).save("/tmp/compare-gpu.png")?;
    Ok(())
}
