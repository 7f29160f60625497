//! Prints the cells' figures for scene files: `cargo run --example cellstats -- scenes/*.json`.
//!
//! With `--digest`, also a hash of what every finest cell's centre looks up
//! (kind, bound, box and program, and the finest table's program): it does not depend on how the build lays
//! out its blocks and numbers its programs, so a change to the build that
//! must not change the cells keeps it.
use raymarch::accel::AccelKind;
use raymarch::field::cells::{Cells, Lookup};
use std::hash::{Hash, Hasher};

fn digest(c: &Cells) -> u64 {
    let mut h = std::collections::hash_map::DefaultHasher::new();
    let n = 1u32 << (2 * c.levels);
    for z in 0..n {
        for y in 0..n {
            for x in 0..n {
                let p = c.origin + (glam::Vec3::new(x as f32, y as f32, z as f32) + 0.5) * c.size / n as f32;
                // The finest table's answer, then the levels'.
                c.code_at(p).map(bytemuck::cast_slice::<_, u8>).hash(&mut h);
                match c.lookup(p) {
                    Lookup::Empty(b, cell, code) => {
                        (0u8, b.to_bits(), cell.min.to_array().map(f32::to_bits)).hash(&mut h);
                        bytemuck::cast_slice::<_, u8>(code).hash(&mut h);
                    }
                    Lookup::Program(code) => {
                        1u8.hash(&mut h);
                        bytemuck::cast_slice::<_, u8>(code).hash(&mut h);
                    }
                    Lookup::Outside => 2u8.hash(&mut h),
                }
            }
        }
    }
    h.finish()
}

fn main() {
    let with_digest = std::env::args().any(|a| a == "--digest");
    for path in std::env::args().skip(1).filter(|a| a != "--digest") {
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
        if with_digest {
            println!("digest {:016x}", digest(c));
        }
    }
}
