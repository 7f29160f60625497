//! Prints the cells' figures for scene files: `cargo run --example cellstats -- scenes/*.json`.
use raymarch::accel::AccelKind;

fn main() {
    for path in std::env::args().skip(1) {
        let scene = raymarch::scene::load(std::path::Path::new(&path)).expect("scene loads");
        let sdf = scene.compile(AccelKind::Cells);
        let c = sdf.cells.as_ref().expect("cells");
        println!(
            "{path}: nodes {} levels {} grid {:?}+{:?} {:?}",
            sdf.nodes.len(),
            c.levels,
            c.origin,
            c.size,
            c.stats
        );
    }
}
