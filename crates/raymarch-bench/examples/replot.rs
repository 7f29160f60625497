//! Redraws `results.md` and the charts of a benchmark folder from its
//! `results.json` (left as it is), without running anything again: after a
//! change to the charts or the tables.
//!
//! `cargo run --release -p raymarch-bench --example replot -- docs/figures`

use std::path::PathBuf;

fn main() {
    let dir = PathBuf::from(std::env::args().nth(1).unwrap_or_else(|| "docs/figures".into()));
    let text = std::fs::read_to_string(dir.join("results.json")).expect("read results.json");
    let mut results: raymarch_bench::Results = serde_json::from_str(&text).expect("parse results.json");
    let before = results.charts.clone();
    raymarch_bench::write_report(&dir, &mut results).expect("write the outputs");
    if results.charts != before {
        eprintln!("note: the chart files changed; results.json still lists the old ones");
    }
    eprintln!("{}: results.md and {} chart files", dir.display(), results.charts.len());
}
