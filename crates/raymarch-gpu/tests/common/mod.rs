//! Shared by the GPU tests: one renderer per test binary, and the image
//! comparisons with their tolerances.
//!
//! The GPU tests are not skipped when no adapter is found: they fail, with
//! the reason. A developer without a Vulkan driver sets `RAYMARCH_SKIP_GPU=1`
//! to skip them (CI installs lavapipe, Mesa's CPU Vulkan driver).

#![allow(dead_code)]

use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::render::film::psnr;
use raymarch::render::{render, Film, RenderOptions, RenderSettings};
use raymarch::scene::Scene;
use raymarch_gpu::GpuRenderer;
use std::sync::{Mutex, MutexGuard, OnceLock};

/// Colour: PSNR of the 8-bit sRGB images, in dB.
pub const MIN_PSNR: f64 = 40.0;
/// Depth: relative tolerance, and the fraction of pixels that must meet it.
pub const DEPTH_REL: f32 = 1e-3;
pub const DEPTH_FRACTION: f64 = 0.995;
/// Steps AOV: tolerance, and the fraction of pixels that must meet it.
pub const STEPS_TOL: u32 = 2;
pub const STEPS_FRACTION: f64 = 0.99;

static GPU: OnceLock<Option<Mutex<GpuRenderer>>> = OnceLock::new();

/// The shared renderer, or `None` when `RAYMARCH_SKIP_GPU=1`. Panics, with
/// the reason, when there is no adapter.
pub fn gpu() -> Option<MutexGuard<'static, GpuRenderer>> {
    let g = GPU.get_or_init(|| {
        if std::env::var("RAYMARCH_SKIP_GPU").is_ok_and(|v| v == "1") {
            eprintln!("RAYMARCH_SKIP_GPU=1: skipping the GPU tests");
            return None;
        }
        match GpuRenderer::new() {
            Ok(r) => {
                eprintln!("GPU tests on {}", r.adapter_info());
                Some(Mutex::new(r))
            }
            Err(e) => panic!("{e}\n(set RAYMARCH_SKIP_GPU=1 to skip the GPU tests on a machine without one)"),
        }
    });
    g.as_ref().map(|m| m.lock().unwrap_or_else(|p| p.into_inner()))
}

/// How closely two films agree.
#[derive(Clone, Copy, Debug)]
pub struct Agreement {
    pub psnr: f64,
    /// Fraction of pixels whose depths agree (both missed, or within DEPTH_REL).
    pub depth: f64,
    /// Fraction of pixels whose step counts differ by at most STEPS_TOL.
    pub steps: f64,
    /// Largest normal difference (length) over pixels that both hit.
    pub normal: f32,
}

impl Agreement {
    pub fn ok(&self) -> bool {
        self.psnr >= MIN_PSNR && self.depth >= DEPTH_FRACTION && self.steps >= STEPS_FRACTION
    }
}

impl std::fmt::Display for Agreement {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        write!(
            f,
            "PSNR {:.1} dB, depth {:.2} %, steps {:.2} %, max normal diff {:.3}",
            self.psnr,
            100.0 * self.depth,
            100.0 * self.steps,
            self.normal
        )
    }
}

pub fn compare(a: &Film, b: &Film) -> Agreement {
    assert_eq!((a.width, a.height), (b.width, b.height));
    let n = a.depth.len() as f64;
    let depth = a
        .depth
        .iter()
        .zip(&b.depth)
        .filter(|(&x, &y)| {
            (x.is_infinite() && y.is_infinite()) || (x - y).abs() <= DEPTH_REL * x.abs().max(y.abs()).max(1e-6)
        })
        .count() as f64
        / n;
    let steps = a
        .steps
        .iter()
        .zip(&b.steps)
        .filter(|(&x, &y)| x.abs_diff(y) <= STEPS_TOL)
        .count() as f64
        / n;
    let normal = a
        .normal
        .iter()
        .zip(&b.normal)
        .zip(a.depth.iter().zip(&b.depth))
        .filter(|(_, (x, y))| x.is_finite() && y.is_finite())
        .map(|((p, q), _)| (*p - *q).length())
        .fold(0.0f32, f32::max);
    Agreement {
        psnr: psnr(&a.to_srgb8(), &b.to_srgb8()),
        depth,
        steps,
        normal,
    }
}

/// The scene's settings at `w` × `h`.
pub fn at_size(scene: &Scene, w: u32, h: u32) -> RenderSettings {
    let mut s = scene.render;
    s.width = w;
    s.height = h;
    s
}

/// Renders on the CPU (with AOVs) and on the GPU and compares them.
pub fn cpu_vs_gpu(gpu: &mut GpuRenderer, name: &str, scene: &Scene, accel: AccelKind, s: &RenderSettings) -> Agreement {
    let sdf = scene.compile(accel);
    cpu_vs_gpu_sdf(gpu, &format!("{name} ({accel}"), scene, &sdf, s)
}

/// [`cpu_vs_gpu`] of an already compiled `sdf` (the scene gives the camera, lights and environment).
pub fn cpu_vs_gpu_sdf(
    gpu: &mut GpuRenderer,
    name: &str,
    scene: &Scene,
    sdf: &CompiledSdf,
    s: &RenderSettings,
) -> Agreement {
    let t = std::time::Instant::now();
    let (cpu, _) = render(
        scene,
        sdf,
        s,
        &RenderOptions {
            aovs: true,
            ..Default::default()
        },
    )
    .unwrap();
    let cpu_s = t.elapsed().as_secs_f64();
    let (film, stats) = gpu
        .render(scene, sdf, s, true)
        .unwrap_or_else(|e| panic!("{name}: {e}"));
    let a = compare(&cpu, &film);
    eprintln!(
        "{name}, {}x{}, {} spp): {a}; CPU {:.0} ms, GPU frame {:.0} ms in {} dispatches (upload {:.1} ms, readback {:.1} ms)",
        s.width,
        s.height,
        s.samples,
        cpu_s * 1e3,
        stats.frame_seconds * 1e3,
        stats.dispatches,
        stats.upload_seconds * 1e3,
        stats.readback_seconds * 1e3
    );
    if !a.ok() {
        let file = name.split([' ', '(']).next().unwrap_or(name);
        write_diff(file, &cpu, &film);
    }
    a
}

/// Writes both images and an amplified difference to `target/gpu-diff/`.
pub fn write_diff(name: &str, cpu: &Film, gpu: &Film) {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/gpu-diff");
    let _ = std::fs::create_dir_all(&dir);
    let (a, b) = (cpu.to_image(), gpu.to_image());
    let _ = a.save(dir.join(format!("{name}-cpu.png")));
    let _ = b.save(dir.join(format!("{name}-gpu.png")));
    let diff = image::RgbImage::from_fn(cpu.width, cpu.height, |x, y| {
        let (p, q) = (a.get_pixel(x, y).0, b.get_pixel(x, y).0);
        image::Rgb(std::array::from_fn(|c| {
            ((p[c] as i32 - q[c] as i32).unsigned_abs() * 8).min(255) as u8
        }))
    });
    let _ = diff.save(dir.join(format!("{name}-diff.png")));
    eprintln!("{name}: images in {}", dir.display());
}
