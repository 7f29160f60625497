//! Cells on the GPU (`--accel cells`, raymarch::field::cells): the shader
//! looks up each point's cell and runs its pruned program (outside the grid
//! the outside program, then the full one where a finite child may reach).
//! The CPU renders cells byte-identical to naive (its golden test); here the
//! GPU's cells image must agree with the CPU's cells image at the agreement
//! tolerance (common/mod.rs), and be the same as the GPU's naive image by
//! the CPU test's bar: the same 8-bit sRGB image and the same step counts.

mod common;

use common::{at_size, cpu_vs_gpu, gpu};
use raymarch::accel::AccelKind;
use raymarch::generate::{generate, Family};

#[test]
fn cells_render_the_cpu_cells_image_and_the_gpu_naive_image() {
    let Some(mut g) = gpu() else { return };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../scenes");
    let mut scenes: Vec<(String, raymarch::scene::Scene)> = ["showcase", "blobs", "csg", "city"]
        .iter()
        .map(|n| {
            (
                n.to_string(),
                raymarch::scene::load(&dir.join(format!("{n}.json"))).unwrap(),
            )
        })
        .collect();
    // (Random scenes agree less closely, naive or not: GPU and CPU sin/cos
    // of their rotations differ in the last bits.)
    scenes.push((
        "city-150".into(),
        raymarch::scene::parse(&generate(Family::City, 150, 4)).unwrap(),
    ));
    let mut bad = Vec::new();
    for (name, scene) in &scenes {
        let s = at_size(scene, 48, 27);
        let cells = scene.compile(AccelKind::Cells);
        assert!(cells.cells.as_ref().is_some_and(|c| c.levels > 0), "{name}: no grid");
        let a = cpu_vs_gpu(&mut g, name, scene, AccelKind::Cells, &s);
        if !a.ok() {
            bad.push(format!("{name} cells against the CPU: {a}"));
        }
        let (c, _) = g.render(scene, &cells, &s, true).unwrap();
        let (n, _) = g.render(scene, &scene.compile(AccelKind::Naive), &s, true).unwrap();
        let same = c.to_srgb8() == n.to_srgb8() && c.steps == n.steps;
        eprintln!(
            "{name}: GPU cells and GPU naive images are {}",
            if same { "the same" } else { "different" }
        );
        if !same {
            common::write_diff(&format!("{name}-cells-vs-naive"), &n, &c);
            bad.push(format!("{name}: GPU cells image differs from GPU naive"));
        }
    }
    assert!(bad.is_empty(), "{bad:#?}");
}
