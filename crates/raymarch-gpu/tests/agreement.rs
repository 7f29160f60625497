//! The GPU image agrees with the CPU reference on every scene in `scenes/`
//! and on scenes built here. Tolerances (see common/mod.rs): colour PSNR
//! ≥ 40 dB on the 8-bit sRGB image, depth within 1e-3 relative on ≥ 99.5 %
//! of pixels, steps within ±2 on ≥ 99 % of pixels.

mod common;
#[path = "../../raymarch/tests/common/icosphere.rs"]
mod icosphere;

use common::{at_size, compare, cpu_vs_gpu, gpu, write_diff};
use raymarch::accel::AccelKind;
use raymarch::generate::Family;
use serde_json::json;

#[test]
fn every_scene_file_matches_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "json"))
        .collect();
    files.sort();
    assert!(!files.is_empty(), "no scenes in {}", dir.display());
    let mut bad = Vec::new();
    for f in &files {
        let name = f.file_stem().unwrap().to_string_lossy().into_owned();
        let scene = raymarch::scene::load(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        let s = at_size(&scene, 64, 36);
        let a = cpu_vs_gpu(&mut g, &name, &scene, AccelKind::Bvh, &s);
        if !a.ok() {
            bad.push(format!("{name}: {a}"));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// A ring of `n` small objects of alternating shapes and materials.
fn ring(n: usize, radius: f32, y: f32, size: f32) -> Vec<serde_json::Value> {
    let mats = ["red", "gold", "chrome", "glow"];
    (0..n)
        .map(|i| {
            let a = i as f32 / n as f32 * std::f32::consts::TAU;
            let t = [radius * a.cos(), y, radius * a.sin()];
            let m = mats[i % mats.len()];
            match i % 3 {
                0 => json!({"sphere": {"radius": size}, "translate": t, "material": m}),
                1 => json!({"box": {"half_size": [size, 0.8 * size, size]}, "translate": t, "rotate": {"euler": [20.0 * i as f32, 35.0, 0]}, "material": m}),
                _ => json!({"ellipsoid": {"radii": [size, 0.6 * size, 0.8 * size]}, "translate": t, "round": 0.02, "material": m}),
            }
        })
        .collect()
}

/// Everything the integrator does: ten lights (more than the eight kept
/// for after AO), point lights, fog with its own colour, supersampling with
/// the centre AOV ray, over-relaxation, exposure, metals and emission; and
/// in the tree nested accelerated unions, a BVH over a smooth union with
/// materials, infinite repetition (an unbounded child: the "always" list),
/// non-uniform scale, twist, onion and round over a bound.
fn features(projection: &str) -> String {
    let mut lights =
        vec![json!({"type": "directional", "direction": [0.4, -1.0, 0.3], "intensity": 1.2, "softness": 10})];
    for i in 0..9 {
        let a = i as f32 * 0.7;
        lights.push(json!({"type": "point", "position": [3.0 * a.cos(), 2.5 + 0.2 * i as f32, 3.0 * a.sin()], "color": [0.5 + 0.05 * i as f32, 0.6, 0.8], "intensity": 1.5, "softness": 6 + 2 * i}));
    }
    let mut inner = ring(10, 0.9, 0.25, 0.12);
    inner.push(json!({"torus": {"major": 0.4, "minor": 0.08}, "translate": [0, 0.3, 0], "material": "gold"}));
    let mut outer = ring(12, 2.2, 0.35, 0.25);
    outer.push(json!({"union": inner}));
    let blob: Vec<_> = (0..12)
        .map(|i| {
            let a = i as f32 * 0.52;
            let m = ["red", "gold", "glow"][i % 3];
            json!({"sphere": {"radius": 0.18 + 0.01 * i as f32}, "translate": [0.3 * a.cos(), 1.0 + 0.05 * i as f32, 0.3 * a.sin()], "material": m})
        })
        .collect();
    let scene = json!({
        "camera": {"position": [2.5, 3.0, -5.5], "look_at": [0, 0.6, 0], "fov_y": 48, "projection": projection, "height": 5.0},
        "lights": lights,
        "materials": {
            "red": {"color": [0.8, 0.2, 0.15], "roughness": 0.4},
            "gold": {"color": [0.9, 0.7, 0.3], "roughness": 0.25, "metallic": 1.0},
            "chrome": {"color": [0.9, 0.9, 0.92], "roughness": 0.08, "metallic": 1.0},
            "glow": {"color": [0.2, 0.5, 0.9], "roughness": 0.6, "emission": [0.2, 0.4, 0.9]},
            "floor": {"color": [0.5, 0.5, 0.45], "roughness": 0.9}
        },
        "environment": {"fog_density": 0.06, "fog_color": [0.55, 0.5, 0.45], "ambient": 0.35},
        "render": {"samples": 4, "over_relaxation": 1.5, "exposure": 1.3, "max_steps": 300, "max_distance": 40},
        "root": {"union": [
            {"union": outer},
            {"smooth_union": {"k": 0.08, "blend": "cubic", "children": blob}},
            {"repeat": {"spacing": [0, 0, 1.5], "child": {"capsule": {"a": [0, 0, 0], "b": [0, 0.5, 0], "radius": 0.06}}}, "translate": [-3.2, 0, 0], "material": "chrome"},
            {"twist": {"rate": 1.5, "child": {"box": {"half_size": [0.2, 0.5, 0.2]}}}, "scale": [1.0, 1.4, 0.8], "translate": [3.0, 0.7, 1.5], "material": "red"},
            {"sphere": {"radius": 0.35}, "onion": 0.03, "translate": [-1.5, 0.35, -1.6], "material": "gold"},
            {"plane": {"normal": [0, 1, 0]}, "material": "floor"}
        ]}
    });
    scene.to_string()
}

/// The CPU's film and the GPU's of `sdf`, with the AOVs.
fn films(
    g: &mut raymarch_gpu::GpuRenderer,
    scene: &raymarch::scene::Scene,
    sdf: &raymarch::field::CompiledSdf,
    s: &raymarch::render::RenderSettings,
) -> (raymarch::render::Film, raymarch::render::Film) {
    let opts = raymarch::render::RenderOptions {
        aovs: true,
        ..Default::default()
    };
    let (cpu, _) = raymarch::render::render(scene, sdf, s, &opts).unwrap();
    (cpu, g.render(scene, sdf, s, true).unwrap().0)
}

/// The common CSG scene of `../shared/peers`, orthographic from above.
const CREEPING: &str = include_str!("../../raymarch/tests/data/creeping.json");

/// The clearance test runs on the GPU as on the CPU, ray by ray and block
/// by block (a workgroup is a CPU block, `Marcher::block_misses`): on the
/// common scene, where it ends the creeping misses and clears the tiles
/// beside the shape at no step, the step counts are equal on all but a few
/// pixels (a bound at the margin may fall either way; at 96×96 the CPU
/// clears 8 blocks, 512 pixels, whose rays would each take a step without
/// the block test). Supersampled, the samples' rays and the centre rays of
/// the AOVs are cleared apart.
#[test]
fn the_clearance_test_matches_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let scene = raymarch::scene::parse(CREEPING).unwrap();
    let mut four = at_size(&scene, 40, 40);
    four.samples = 4;
    for (accel, s) in [
        (AccelKind::Naive, at_size(&scene, 96, 96)),
        (AccelKind::Cells, at_size(&scene, 96, 96)),
        (AccelKind::Cells, four),
    ] {
        let sdf = scene.compile(accel);
        assert!(raymarch::field::interval::bounded(&sdf, &sdf.program));
        let (cpu, film) = films(&mut g, &scene, &sdf, &s);
        let a = compare(&cpu, &film);
        let equal = cpu.steps.iter().zip(&film.steps).filter(|(x, y)| x == y).count();
        assert!(a.ok(), "{accel}: {a}");
        assert!(
            equal as f64 >= 0.999 * cpu.steps.len() as f64,
            "{accel}: {equal} of {} step counts equal",
            cpu.steps.len()
        );
    }
}

#[test]
fn built_scenes_match_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let mut cases: Vec<(String, String)> = vec![
        ("features-perspective".into(), features("perspective")),
        ("features-orthographic".into(), features("orthographic")),
        ("blob-60".into(), raymarch::generate::generate(Family::Blob, 60, 3)),
        ("city-150".into(), raymarch::generate::generate(Family::City, 150, 4)),
    ];
    // The common CSG scene (../shared/peers): rays beside the box's faces
    // and through the hole end as misses by the clearance test, on both.
    cases.push(("creeping".into(), CREEPING.into()));
    // No shadows and no AO, one sample: the AOVs come from the only ray.
    let mut plain: serde_json::Value = serde_json::from_str(&cases[0].1).unwrap();
    plain["render"] = json!({"samples": 1, "shadows": false, "ao": false});
    cases.push(("features-plain".into(), plain.to_string()));
    let mut bad = Vec::new();
    for (name, text) in &cases {
        let scene = raymarch::scene::parse(text).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Supersampled scenes render fewer pixels (lavapipe is slow); the
        // naive loop is checked on the cheaper ones (tests/bvh.rs compares
        // it with the BVH everywhere).
        let (w, h, accels): (u32, u32, &[AccelKind]) = if scene.render.samples > 1 {
            (32, 18, &[AccelKind::Bvh])
        } else {
            (64, 36, &[AccelKind::Naive, AccelKind::Bvh])
        };
        let s = at_size(&scene, w, h);
        for &accel in accels {
            let a = cpu_vs_gpu(&mut g, &format!("{name}-{accel}"), &scene, accel, &s);
            if !a.ok() {
                let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/gpu-diff");
                let _ = std::fs::write(dir.join(format!("{name}.json")), text);
                bad.push(format!("{name} {accel}: {a}"));
            }
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}

/// Smooth-shaded meshes (`"shading": "smooth"`): an icosphere with file
/// normals under a rotation and a non-uniform scale, the same subtracted from
/// a box (its normals turned inwards), mirrored, and a cube without normals
/// (crease-angle normals) in a smooth union with a sphere (the normals
/// blended). Colour, depth and steps within the agreement tolerances, and
/// the normal AOVs within 1e-3 (length of the difference) on ≥ 99 % of the
/// pixels both hit; the scene shaded flat differs (so the case tests the
/// smooth normals).
#[test]
fn smooth_meshes_match_the_cpu() {
    let Some(mut g) = gpu() else { return };
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("ico.obj"), icosphere::icosphere(3, true).0).unwrap();
    let mut cube = String::new();
    for i in 0..8 {
        let c = |b: u32| if i & b != 0 { 0.3 } else { -0.3 };
        cube += &format!("v {} {} {}\n", c(1), c(2), c(4));
    }
    cube += "f 1 5 7 3\nf 2 4 8 6\nf 1 2 6 5\nf 3 7 8 4\nf 1 3 4 2\nf 5 6 8 7\n";
    std::fs::write(dir.path().join("cube.obj"), cube).unwrap();
    let scene_text = |shading: &str| {
        let mesh = |path: &str| json!({"path": path, "shading": shading});
        json!({
            "camera": {"position": [0.6, 2.2, -4.2], "look_at": [0, 0.5, 0], "fov_y": 50},
            "lights": [{"type": "directional", "direction": [-0.5, -1.0, 0.4], "intensity": 1.5, "softness": 12}],
            "render": {"samples": 1},
            "root": {"union": [
                {"mesh": mesh("ico.obj"), "scale": [0.8, 0.5, 0.6], "rotate": {"axis": [1, 2, 0.5], "degrees": 40}, "translate": [-1.2, 0.6, 0]},
                {"subtract": [
                    {"box": {"half_size": [0.5, 0.4, 0.5]}, "translate": [1.1, 0.4, 0]},
                    {"mesh": mesh("ico.obj"), "scale": 0.45, "translate": [1.1, 0.8, -0.2]}
                ]},
                {"mirror": {"axes": "x", "child": {"mesh": mesh("ico.obj"), "scale": 0.2, "translate": [0.5, 0.2, -1.2]}}},
                {"smooth_union": {"k": 0.15, "children": [
                    {"mesh": mesh("cube.obj"), "rotate": {"axis": [0, 1, 0], "degrees": 30}, "translate": [0, 0.3, 0.9]},
                    {"sphere": {"radius": 0.25}, "translate": [0.25, 0.6, 0.9]}
                ]}},
                {"plane": {"normal": [0, 1, 0], "offset": 0}}
            ]}
        })
        .to_string()
    };
    let smooth = raymarch::scene::parse_in(&scene_text("smooth"), dir.path()).unwrap();
    let flat = raymarch::scene::parse_in(&scene_text("flat"), dir.path()).unwrap();
    let s = at_size(&smooth, 64, 36);
    let mut bad = Vec::new();
    for accel in [AccelKind::Naive, AccelKind::Bvh] {
        let sdf = smooth.compile(accel);
        let (cpu, gpu_film) = films(&mut g, &smooth, &sdf, &s);
        let a = compare(&cpu, &gpu_film);
        let both: Vec<usize> = (0..cpu.depth.len())
            .filter(|&k| cpu.depth[k].is_finite() && gpu_film.depth[k].is_finite())
            .collect();
        let close = both
            .iter()
            .filter(|&&k| (cpu.normal[k] - gpu_film.normal[k]).length() <= 1e-3)
            .count();
        let frac = close as f64 / both.len() as f64;
        eprintln!(
            "smooth meshes ({accel}): {a}; normals within 1e-3 on {:.2} % of {} pixels",
            100.0 * frac,
            both.len()
        );
        if !a.ok() || frac < 0.99 {
            write_diff(&format!("smooth-meshes-{accel}"), &cpu, &gpu_film);
            bad.push(format!("{accel}: {a}, normals {frac}"));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
    // The flat scene's normals differ from the smooth one's on the meshes.
    let render_cpu = |scene: &raymarch::scene::Scene| {
        let sdf = scene.compile(AccelKind::Bvh);
        raymarch::render::render(
            scene,
            &sdf,
            &s,
            &raymarch::render::RenderOptions {
                aovs: true,
                ..Default::default()
            },
        )
        .unwrap()
        .0
    };
    let (a, b) = (render_cpu(&smooth), render_cpu(&flat));
    let differ = (0..a.normal.len())
        .filter(|&k| (a.normal[k] - b.normal[k]).length() > 1e-2)
        .count();
    assert!(differ >= 100, "smooth and flat differ on only {differ} pixels");
}
