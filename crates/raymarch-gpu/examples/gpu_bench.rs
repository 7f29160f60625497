//! The GPU benchmark entry point (what `raymarch bench --backend gpu` will
//! call): shader compile, scene upload, and per-frame times from
//! [`GpuRenderer::time_frames`]; optionally the CPU backend's frame beside them.
//!
//! cargo run --release -p raymarch-gpu --example gpu_bench -- SCENE.json | --gen FAMILY:N:SEED
//!     [--size WxH] [--accel naive|bvh] [--runs N] [--no-cpu] [--markdown]

use raymarch::accel::AccelKind;
use raymarch::render::{render, RenderOptions};
use raymarch_gpu::GpuRenderer;
use std::time::Instant;

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        f64::NAN
    } else {
        v[v.len() / 2]
    }
}

fn run() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut scene_arg = None;
    let (mut w, mut h) = (None, None);
    let mut accel = AccelKind::Bvh;
    let mut runs = 5;
    let mut cpu = true;
    let mut markdown = false;
    let mut gen = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        match a.as_str() {
            "--size" => {
                let v = it.next().ok_or("--size WxH")?;
                let (a, b) = v.split_once('x').ok_or("--size WxH")?;
                (w, h) = (Some(a.parse()?), Some(b.parse()?));
            }
            "--accel" => {
                accel = match it.next().map(String::as_str) {
                    Some("naive") => AccelKind::Naive,
                    Some("bvh") => AccelKind::Bvh,
                    _ => return Err("--accel naive|bvh".into()),
                }
            }
            "--runs" => runs = it.next().ok_or("--runs N")?.parse()?,
            "--no-cpu" => cpu = false,
            "--markdown" => markdown = true,
            "--gen" => gen = Some(it.next().ok_or("--gen FAMILY:N:SEED")?.clone()),
            s => scene_arg = Some(s.to_string()),
        }
    }
    let (name, text) = match (&gen, &scene_arg) {
        (Some(g), _) => {
            let parts: Vec<&str> = g.split(':').collect();
            let family = parts.first().ok_or("--gen FAMILY:N:SEED")?.parse::<raymarch::gen::Family>()?;
            let n: usize = parts.get(1).unwrap_or(&"1000").parse()?;
            let seed: u64 = parts.get(2).unwrap_or(&"1").parse()?;
            (g.clone(), raymarch::gen::generate(family, n, seed))
        }
        (None, Some(p)) => (p.clone(), std::fs::read_to_string(p)?),
        _ => return Err("usage: gpu_bench SCENE.json | --gen FAMILY:N:SEED [--size WxH] [--accel naive|bvh] [--runs N] [--no-cpu] [--markdown]".into()),
    };
    let scene = raymarch::scene::parse(&text)?;
    let mut s = scene.render;
    s.width = w.unwrap_or(s.width);
    s.height = h.unwrap_or(s.height);
    let sdf = scene.compile(accel)?;

    let cpu_s = if cpu {
        let t = Instant::now();
        render(&scene, &sdf, &s, &RenderOptions::default())?;
        Some(t.elapsed().as_secs_f64())
    } else {
        None
    };
    let mut gpu = GpuRenderer::new()?;
    let times = gpu.time_frames(&scene, &sdf, &s, runs)?;
    let mut frames = times.frames.clone();
    let frame = median(&mut frames);
    let gpu_frame = times.gpu_frames.clone().map(|mut v| median(&mut v));
    if markdown {
        println!(
            "| {name} | {}x{} | {accel} | {} | {:.2} | {:.1} | {:.2} | {} | {} |",
            s.width,
            s.height,
            times.adapter,
            times.compile_seconds,
            times.upload_seconds * 1e3,
            frame * 1e3,
            gpu_frame
                .map(|g| format!("{:.2}", g * 1e3))
                .unwrap_or_else(|| "-".into()),
            cpu_s.map(|c| format!("{:.1}", c * 1e3)).unwrap_or_else(|| "-".into()),
        );
    } else {
        println!(
            "scene     {name} ({}x{}, {} spp, {accel})",
            s.width, s.height, s.samples
        );
        println!("adapter   {}", times.adapter);
        println!("compile   {:.3} s", times.compile_seconds);
        println!("upload    {:.2} ms", times.upload_seconds * 1e3);
        println!("warm-up   {:.2} ms (first frame, untimed)", times.warm_up_seconds * 1e3);
        println!(
            "frame     {:.2} ms median of {runs} (wall, submit to done)",
            frame * 1e3
        );
        if let Some(g) = gpu_frame {
            println!("gpu       {:.2} ms median (timestamps)", g * 1e3);
        }
        if let Some(c) = cpu_s {
            println!("cpu       {:.2} ms (CPU backend, all cores)", c * 1e3);
        }
    }
    Ok(())
}
