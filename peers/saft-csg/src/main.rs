//! raymarch and Embark's saft side by side on one CSG part: a rounded box,
//! smoothly unioned with a boss, minus five cylinders (`csg.json` here, and
//! the same tree built with saft's `Graph` below).
//!
//! Both trace the same rays (raymarch's camera, one per pixel centre):
//!
//! 1. the two distance fields are compared at random points (they should be
//!    the same function);
//! 2. saft's CPU sphere tracer (`saft::sphere_tracing::trace` over its
//!    interpreter) gives a depth per pixel, compared with raymarch's depth AOV;
//! 3. time: saft's tracer, raymarch's primary-ray marcher alone (the same
//!    work), and raymarch's whole frame (normals, shadows, AO, shading), all
//!    on one thread, median of several runs.
//!
//! `cargo run --release -- [WIDTH HEIGHT RUNS]` (default 320 180 5) writes
//! `results.json`, `results.md` and `depth.png` (raymarch | saft | difference).

use raymarch::accel::Counters;
use raymarch::render::{self, Footprint, Marcher, Ray, RenderOptions};
use saft::sphere_tracing::{trace, Options};
use saft::{Graph, NodeId};
use std::path::Path;
use std::time::Instant;

/// raymarch's glam vector as saft's (macaw's glam is an older version).
fn sv(v: raymarch::glam::Vec3) -> macaw::Vec3 {
    macaw::Vec3::new(v.x, v.y, v.z)
}

/// The part of `csg.json`, in saft.
fn saft_part(g: &mut Graph) -> NodeId {
    let body = g.rounded_box(macaw::Vec3::new(1.0, 0.25, 0.7), 0.08);
    let boss = g.rounded_cylinder(0.35, 0.25, 0.0);
    let boss = g.op_translate(boss, macaw::Vec3::new(0.0, 0.35, 0.0));
    // saft's smooth union is the classic polynomial smin with width `size`;
    // raymarch's quadratic smooth union with radius k is the same function
    // with size = 4k.
    let mut part = g.op_union_smooth(body, boss, 4.0 * 0.06);
    let bore = g.rounded_cylinder(0.15, 1.0, 0.0);
    part = g.op_subtract(part, bore);
    for (x, z) in [(0.7, 0.4), (-0.7, 0.4), (0.7, -0.4), (-0.7, -0.4)] {
        let hole = g.rounded_cylinder(0.12, 0.5, 0.0);
        let hole = g.op_translate(hole, macaw::Vec3::new(x, 0.0, z));
        part = g.op_subtract(part, hole);
    }
    part
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn percentile(sorted: &[f64], p: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * p).round() as usize]
}

/// Splitmix64 in [0, 1).
fn unit(s: &mut u64) -> f32 {
    *s = s.wrapping_add(0x9e37_79b9_7f4a_7c15);
    let mut z = *s;
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    ((z ^ (z >> 31)) >> 40) as f32 / (1u64 << 24) as f32
}

/// How two depth maps agree.
struct Agreement {
    both: usize,
    only_a: usize,
    only_b: usize,
    /// |a − b| where both hit, sorted.
    diffs: Vec<f64>,
    /// Fraction of the pixels hit by both within `tol`.
    within: f64,
}

fn agreement(a: &[f32], b: &[f32], tol: f64) -> Agreement {
    let (mut both, mut only_a, mut only_b) = (0, 0, 0);
    let mut diffs = Vec::new();
    for (&x, &y) in a.iter().zip(b) {
        match (x.is_finite(), y.is_finite()) {
            (true, true) => {
                both += 1;
                diffs.push((x - y).abs() as f64);
            }
            (true, false) => only_a += 1,
            (false, true) => only_b += 1,
            _ => {}
        }
    }
    diffs.sort_by(f64::total_cmp);
    let within = diffs.iter().filter(|&&d| d <= tol).count() as f64 / diffs.len().max(1) as f64;
    Agreement {
        both,
        only_a,
        only_b,
        diffs,
        within,
    }
}

impl Agreement {
    fn json(&self) -> String {
        format!(
            concat!(
                "{{\"hit_both\": {}, \"hit_raymarch_only\": {}, \"hit_saft_only\": {}, ",
                "\"abs_diff_median\": {:e}, \"abs_diff_p99\": {:e}, \"abs_diff_max\": {:e}, ",
                "\"fraction_within_one_pixel_footprint\": {:.5}}}"
            ),
            self.both,
            self.only_a,
            self.only_b,
            percentile(&self.diffs, 0.5),
            percentile(&self.diffs, 0.99),
            self.diffs.last().copied().unwrap_or(f64::NAN),
            self.within
        )
    }
}

fn main() {
    // The load before we start: other work on the machine makes the times noisy.
    let load = std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_default();
    let args: Vec<u32> = std::env::args()
        .skip(1)
        .map(|a| a.parse().expect("WIDTH HEIGHT RUNS"))
        .collect();
    let (w, h, runs) = match args[..] {
        [w, h, r] => (w, h, r as usize),
        [] => (320, 180, 5),
        _ => panic!("usage: saft-csg [WIDTH HEIGHT RUNS]"),
    };
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let scene = raymarch::scene::load(&here.join("csg.json")).expect("csg.json loads");
    let mut settings = scene.render;
    (settings.width, settings.height, settings.samples) = (w, h, 1);
    let sdf = scene.compile(settings.accel).expect("csg.json compiles");

    let mut graph = Graph::default();
    let root = saft_part(&mut graph);
    let program = saft::compile(&graph, root);
    let mut saft_sd = saft::to_sd_func(&program);

    // 1. The two fields at random points around the part.
    let mut seed = 7u64;
    let mut counters = Counters::default();
    let mut field_max = 0.0f32;
    let n_points = 100_000;
    for _ in 0..n_points {
        let p = raymarch::glam::Vec3::new(
            unit(&mut seed) * 3.0 - 1.5,
            unit(&mut seed) * 1.6 - 0.5,
            unit(&mut seed) * 2.2 - 1.1,
        );
        let a = sdf.distance(p, &mut counters);
        let b = saft_sd(sv(p));
        field_max = field_max.max((a - b).abs());
    }

    // The rays: raymarch's camera, through each pixel centre.
    let frame = scene.camera.frame();
    let rays: Vec<Ray> = (0..h)
        .flat_map(|j| (0..w).map(move |i| (i, j)))
        .map(|(i, j)| scene.camera.ray(&frame, i as f32 + 0.5, j as f32 + 0.5, w, h))
        .collect();

    // 2 and 3. saft: depth per pixel, timed. `refined` also keeps t + dist
    // at each hit: the last safe step raymarch takes for free.
    let t_max = settings.max_distance;
    let opts = Options::default();
    let mut saft_depth = vec![f32::INFINITY; rays.len()];
    let mut saft_refined = vec![f32::INFINITY; rays.len()];
    let mut saft_times = Vec::new();
    for _ in 0..runs + 1 {
        let t = Instant::now();
        for ((d, dr), ray) in saft_depth.iter_mut().zip(saft_refined.iter_mut()).zip(&rays) {
            let r = macaw::Ray3 {
                origin: sv(ray.origin),
                dir: sv(ray.dir),
            };
            let hit = trace(&mut saft_sd, r, 0.0..=t_max, &opts);
            (*d, *dr) = if hit.is_hit {
                let depth = |t| scene.camera.depth(&frame, ray, t);
                (depth(hit.t), depth(hit.t + hit.dist))
            } else {
                (f32::INFINITY, f32::INFINITY)
            };
        }
        saft_times.push(t.elapsed().as_secs_f64());
    }
    saft_times.remove(0); // warm-up

    // saft again, each ray's t range clipped to saft's own bounding box of
    // the part (raymarch clips to its box too; saft's `trace` leaves that to
    // the caller).
    let bb = graph.bounding_box(root);
    let rv = |v: macaw::Vec3| raymarch::glam::Vec3::new(v.x, v.y, v.z);
    let saft_box = raymarch::geom::Aabb::new(rv(bb.min), rv(bb.max)).inflate(1e-3);
    let mut clipped_depth = vec![f32::INFINITY; rays.len()];
    let mut clipped_times = Vec::new();
    let mut saft_points = 0u64;
    for run in 0..runs + 1 {
        if run == 1 {
            // Count the field evaluations once, outside the timed runs.
            let mut counting = |p: macaw::Vec3| {
                saft_points += 1;
                saft_sd(p)
            };
            for ray in &rays {
                if let Some((t0, t1)) = render::march::ray_box(ray, &saft_box) {
                    let r = macaw::Ray3 {
                        origin: sv(ray.origin),
                        dir: sv(ray.dir),
                    };
                    trace(&mut counting, r, t0.max(0.0)..=t1.min(t_max), &opts);
                }
            }
        }
        let t = Instant::now();
        for (d, ray) in clipped_depth.iter_mut().zip(&rays) {
            *d = f32::INFINITY;
            let Some((t0, t1)) = render::march::ray_box(ray, &saft_box) else {
                continue;
            };
            let r = macaw::Ray3 {
                origin: sv(ray.origin),
                dir: sv(ray.dir),
            };
            let hit = trace(&mut saft_sd, r, t0.max(0.0)..=t1.min(t_max), &opts);
            if hit.is_hit {
                *d = scene.camera.depth(&frame, ray, hit.t);
            }
        }
        clipped_times.push(t.elapsed().as_secs_f64());
    }
    clipped_times.remove(0);

    // raymarch, primary rays only (the same work as saft's tracer), with its
    // own hit threshold (the pixel footprint) and with saft's (0.001 t).
    let (angle, size) = scene.camera.pixel_footprint(h);
    let marcher = Marcher::new(
        &sdf,
        settings.max_steps,
        settings.max_distance,
        settings.over_relaxation,
    );
    let primary = |fp: Footprint| {
        let mut depth = vec![f32::INFINITY; rays.len()];
        let mut times = Vec::new();
        let mut counters = Counters::default();
        let mut steps = 0u64;
        for _ in 0..runs + 1 {
            counters = Counters::default();
            steps = 0;
            let t = Instant::now();
            for (d, ray) in depth.iter_mut().zip(&rays) {
                let hit = marcher.march(ray, &fp, &mut counters);
                steps += u64::from(hit.steps);
                *d = if hit.hit {
                    scene.camera.depth(&frame, ray, hit.t)
                } else {
                    f32::INFINITY
                };
            }
            times.push(t.elapsed().as_secs_f64());
        }
        times.remove(0);
        (depth, median(times), counters.evals, steps)
    };
    let own = Footprint {
        angle: angle * settings.hit_scale,
        size: size * settings.hit_scale,
    };
    let (march_depth, march_s, march_evals, march_steps) = primary(own);
    let (matched_depth, matched_s, _, _) = primary(Footprint {
        angle: 0.001,
        size: 0.0,
    });

    // raymarch, the whole frame with its depth AOV.
    let ropts = RenderOptions {
        threads: 1,
        aovs: true,
        ..Default::default()
    };
    let mut frame_times = Vec::new();
    let mut film = None;
    for _ in 0..runs + 1 {
        let (f, stats) = render::render(&scene, &sdf, &settings, &ropts).expect("renders");
        frame_times.push(stats.wall_seconds);
        film = Some(f);
    }
    frame_times.remove(0);
    let film = film.expect("rendered");
    assert!(
        film.depth
            .iter()
            .zip(&march_depth)
            .all(|(a, b)| a == b || (a - b).abs() <= 1e-6 * a.abs()),
        "the depth AOV is the marcher's depth"
    );

    let hit_depths: Vec<f64> = film.depth.iter().filter(|d| d.is_finite()).map(|&d| d as f64).collect();
    let mean_depth = hit_depths.iter().sum::<f64>() / hit_depths.len().max(1) as f64;
    let pixel = (angle * settings.hit_scale) as f64 * mean_depth; // a pixel's footprint at the mean depth
    let as_is = agreement(&film.depth, &saft_depth, pixel);
    let matched = agreement(&matched_depth, &saft_refined, pixel);
    let clipped = agreement(&film.depth, &clipped_depth, pixel);
    let (s_ms, m_ms, mm_ms, f_ms) = (
        median(saft_times) * 1e3,
        march_s * 1e3,
        matched_s * 1e3,
        median(frame_times) * 1e3,
    );
    let c_ms = median(clipped_times) * 1e3;

    let json = format!(
        concat!(
            "{{\n  \"size\": [{w}, {h}],\n  \"runs\": {runs},\n  \"threads\": 1,\n  \"load_average\": \"{load}\",\n",
            "  \"field_max_abs_diff\": {fmax:e},\n  \"field_points\": {np},\n",
            "  \"saft_trace_ms\": {s:.3},\n  \"saft_trace_box_clipped_ms\": {c:.3},\n  \"raymarch_primary_ms\": {m:.3},\n",
            "  \"raymarch_primary_saft_threshold_ms\": {mm:.3},\n  \"raymarch_frame_ms\": {f:.3},\n",
            "  \"ratio_saft_over_raymarch_primary\": {r1:.3},\n  \"ratio_saft_box_clipped_over_raymarch_primary\": {r3:.3},\n",
            "  \"ratio_saft_over_raymarch_frame\": {r2:.3},\n",
            "  \"raymarch_primary_evals\": {ev},\n  \"raymarch_primary_field_evaluations\": {rs},\n",
            "  \"saft_box_clipped_field_evaluations\": {sp},\n",
            "  \"raymarch_ns_per_field_evaluation\": {rns:.1},\n  \"saft_ns_per_field_evaluation\": {sns:.1},\n",
            "  \"pixels\": {px},\n",
            "  \"mean_depth\": {md:.4},\n  \"pixel_footprint_at_mean_depth\": {pt:e},\n",
            "  \"depth_as_is\": {a1},\n  \"depth_saft_box_clipped\": {a3},\n  \"depth_matched_thresholds\": {a2}\n}}\n"
        ),
        w = w,
        h = h,
        runs = runs,
        load = load,
        fmax = field_max,
        np = n_points,
        s = s_ms,
        c = c_ms,
        r3 = c_ms / m_ms,
        a3 = clipped.json(),
        m = m_ms,
        mm = mm_ms,
        f = f_ms,
        r1 = s_ms / m_ms,
        r2 = s_ms / f_ms,
        ev = march_evals,
        rs = march_steps,
        sp = saft_points,
        rns = march_s * 1e9 / march_steps as f64,
        sns = c_ms * 1e6 / saft_points as f64,
        px = (w * h),
        md = mean_depth,
        pt = pixel,
        a1 = as_is.json(),
        a2 = matched.json(),
    );
    std::fs::write(here.join("results.json"), &json).expect("write results.json");
    print!("{json}");

    // depth.png: raymarch | saft | |difference| (red: full at one pixel footprint; yellow: hit by one only).
    let (lo, hi) = hit_depths
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &d| (a.min(d), b.max(d)));
    let shade = |d: f32| {
        if d.is_finite() {
            (255.0 * (1.0 - (d as f64 - lo) / (hi - lo + 1e-9))) as u8
        } else {
            0
        }
    };
    let mut img = image::RgbImage::new(3 * w, h);
    for j in 0..h {
        for i in 0..w {
            let k = (j * w + i) as usize;
            let (a, b) = (film.depth[k], saft_depth[k]);
            img.put_pixel(i, j, image::Rgb([shade(a); 3]));
            img.put_pixel(w + i, j, image::Rgb([shade(b); 3]));
            let diff = match (a.is_finite(), b.is_finite()) {
                (true, true) => image::Rgb([(255.0 * (a - b).abs() as f64 / pixel).min(255.0) as u8, 0, 0]),
                (false, false) => image::Rgb([0, 0, 0]),
                _ => image::Rgb([255, 255, 0]),
            };
            img.put_pixel(2 * w + i, j, diff);
        }
    }
    img.save(here.join("depth.png")).expect("write depth.png");
}
