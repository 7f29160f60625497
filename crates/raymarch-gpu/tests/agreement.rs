//! The GPU image agrees with the CPU reference on every scene in `scenes/`
//! and on scenes built here. Tolerances (see common/mod.rs): colour PSNR
//! ≥ 40 dB on the 8-bit sRGB image, depth within 1e-3 relative on ≥ 99.5 %
//! of pixels, steps within ±2 on ≥ 99 % of pixels.

mod common;

use common::{at_size, cpu_vs_gpu, gpu};
use raymarch::accel::AccelKind;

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
