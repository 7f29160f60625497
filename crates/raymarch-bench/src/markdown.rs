//! `results.md`: the same numbers as `results.json`, as markdown tables,
//! and a reader that parses the tables back (for the tests, and for anyone
//! comparing two runs).

use crate::results::{Case, PhasesMs, Results};
use std::fmt::Write;

/// Columns of the main table, in order.
pub const MAIN_COLUMNS: [&str; 17] = [
    "scene",
    "objects",
    "accel",
    "threads",
    "median ms",
    "min ms",
    "max ms",
    "device ms",
    "load ms",
    "compile ms",
    "accel build ms",
    "upload ms",
    "rays",
    "steps",
    "evals",
    "visits",
    "evals/ray",
];

/// Columns of the phase table, in order.
pub const PHASE_COLUMNS: [&str; 9] = [
    "scene",
    "accel",
    "threads",
    "pruning ms",
    "primary ms",
    "normals ms",
    "shadows ms",
    "ao ms",
    "shading ms",
];

/// Decimals of the millisecond columns.
pub const MS_DECIMALS: usize = 3;
/// Decimals of the per-ray column.
pub const RATIO_DECIMALS: usize = 2;

fn cell(s: &str) -> String {
    s.replace('|', "\\|")
}

fn f(x: f64, decimals: usize) -> String {
    format!("{x:.decimals$}")
}

fn row(out: &mut String, cells: &[String]) {
    out.push('|');
    for c in cells {
        let _ = write!(out, " {c} |");
    }
    out.push('\n');
}

/// The main table's cells for one case.
pub fn main_row(c: &Case) -> Vec<String> {
    let m = |x| f(x, MS_DECIMALS);
    vec![
        cell(&c.scene),
        c.objects.to_string(),
        cell(&c.accel),
        c.threads.to_string(),
        m(c.frame_ms.median),
        m(c.frame_ms.min),
        m(c.frame_ms.max),
        c.device_ms.map_or("–".into(), |d| m(d.median)),
        m(c.load_ms),
        m(c.compile_ms),
        m(c.accel_build_ms),
        m(c.prepare_ms),
        c.counts.rays().to_string(),
        c.counts.steps().to_string(),
        c.counts.evals.to_string(),
        c.counts.visits.to_string(),
        f(c.evals_per_ray, RATIO_DECIMALS),
    ]
}

/// The phase table's cells for one case.
pub fn phase_row(c: &Case) -> Vec<String> {
    let mut v = vec![cell(&c.scene), cell(&c.accel), c.threads.to_string()];
    v.extend(c.phases_ms.values().iter().map(|&x| f(x, MS_DECIMALS)));
    v
}

/// The whole `results.md`.
pub fn render(r: &Results) -> String {
    let m = &r.machine;
    let s = &r.settings;
    let mut out = String::new();
    out.push_str("# raymarch benchmark\n\n");
    let size = match s.size {
        Some([w, h]) => format!("{w}×{h}"),
        None => "each scene's own size".into(),
    };
    let samples = r.cases.first().map_or(1, |c| c.samples);
    let _ = writeln!(out, "- Date: {}", m.date);
    let _ = writeln!(out, "- Commit: `{}`", m.git_commit);
    let _ = writeln!(out, "- CPU: {} ({} logical cores)", m.cpu, m.logical_cores);
    let _ = writeln!(out, "- OS: {}", m.os);
    let _ = writeln!(out, "- Load average at the start (1, 5, 15 min): {}", m.load_average);
    let _ = writeln!(out, "- Backend: {} on {}", s.backend, s.device);
    if s.setup_ms > 0.0 {
        let _ = writeln!(out, "- Shader and pipeline compile: {:.1} ms (once)", s.setup_ms);
    }
    let _ = writeln!(
        out,
        "- Frames: {size}, {samples} spp; {} warm-up and {} timed per case ({} build)",
        s.warmup, s.runs, m.build
    );
    let _ = writeln!(out, "- Command: `{}`", m.command);
    out.push_str("\n## Frame time and work\n\n");
    let header: Vec<String> = MAIN_COLUMNS.iter().map(|s| s.to_string()).collect();
    row(&mut out, &header);
    row(&mut out, &vec!["---".to_string(); MAIN_COLUMNS.len()]);
    for c in &r.cases {
        row(&mut out, &main_row(c));
    }
    out.push_str(
        "\nFrame time is wall-clock time per frame (median, fastest and slowest of the timed runs). \
         On the GPU it runs from submit to completion, without readback; device ms is the median by the device's timestamps. \
         Loading, compiling, building the accelerator and the GPU upload happen once per scene and accelerator, outside the frame time. \
         Objects are the primitives of the compiled scene, the ground plane included. \
         Rays and steps count primary and shadow rays; evals are primitive distance evaluations in every phase \
         (marching, normals, shadows, AO); visits are accelerator nodes visited; evals/ray = evals / rays.\n",
    );
    if !r.skipped.is_empty() {
        out.push_str("\nSkipped (the backend cannot render them):\n\n");
        for k in &r.skipped {
            let _ = writeln!(out, "- {} {}: {}", k.scene, k.accel, k.reason);
        }
    }
    out.push_str("\n## Time by phase\n\n");
    let header: Vec<String> = PHASE_COLUMNS.iter().map(|s| s.to_string()).collect();
    row(&mut out, &header);
    row(&mut out, &vec!["---".to_string(); PHASE_COLUMNS.len()]);
    for c in &r.cases {
        row(&mut out, &phase_row(c));
    }
    let _ = writeln!(
        out,
        "\nThread-milliseconds of one more frame after the timed ones, rendered with the clock on (the timed \
         frames run without it, since its reads cost time), summed over the worker threads, each phase timed \
         block by block of rays: {}. \
         Pruning is the wall-clock time of re-pruning the cells for a timed frame's pose, averaged (an animated scene \
         with the cells accelerator on the CPU; it counts in the frame time); a static scene's cells are \
         built once, in the accel build time.",
        PhasesMs::NAMES.join(", ")
    );
    let svgs: Vec<&String> = r.charts.iter().filter(|c| c.ends_with(".svg")).collect();
    if !svgs.is_empty() {
        out.push_str("\n## Charts\n\n");
        for c in svgs {
            let stem = c.trim_end_matches(".svg");
            let _ = writeln!(out, "![{stem}]({c})\n");
        }
    }
    out
}

/// A markdown table: its header cells and its rows.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    /// Header cells.
    pub header: Vec<String>,
    /// Body rows (the `---` separator removed).
    pub rows: Vec<Vec<String>>,
}

impl Table {
    /// Index of the column named `name`.
    pub fn column(&self, name: &str) -> Option<usize> {
        self.header.iter().position(|h| h == name)
    }
}

fn split_row(line: &str) -> Vec<String> {
    let inner = line.trim().trim_start_matches('|');
    let inner = inner.strip_suffix('|').unwrap_or(inner);
    let mut cells = Vec::new();
    let mut cur = String::new();
    let mut chars = inner.chars().peekable();
    while let Some(ch) = chars.next() {
        match ch {
            '\\' if chars.peek() == Some(&'|') => {
                cur.push('|');
                chars.next();
            }
            '|' => cells.push(std::mem::take(&mut cur).trim().to_string()),
            _ => cur.push(ch),
        }
    }
    cells.push(cur.trim().to_string());
    cells
}

/// Every table in `md`, in order.
pub fn parse_tables(md: &str) -> Vec<Table> {
    let mut tables = Vec::new();
    let mut lines = md.lines().peekable();
    while let Some(line) = lines.next() {
        if !line.trim_start().starts_with('|') {
            continue;
        }
        let is_sep = |l: &str| {
            let c = split_row(l);
            !c.is_empty()
                && c.iter()
                    .all(|x| !x.is_empty() && x.chars().all(|ch| "-: ".contains(ch)))
        };
        if !lines.peek().is_some_and(|l| is_sep(l)) {
            continue;
        }
        lines.next();
        let header = split_row(line);
        let mut rows = Vec::new();
        while let Some(l) = lines.peek() {
            if !l.trim_start().starts_with('|') {
                break;
            }
            rows.push(split_row(l));
            lines.next();
        }
        tables.push(Table { header, rows });
    }
    tables
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_parse_back_with_escaped_pipes() {
        let md = "text\n\n| a | b |\n|---|---|\n| 1 | x\\|y |\n| 2 | z |\n\nmore\n| c |\n|:-:|\n| 3 |\n";
        let t = parse_tables(md);
        assert_eq!(t.len(), 2);
        assert_eq!(t[0].header, ["a", "b"]);
        assert_eq!(t[0].rows, [vec!["1", "x|y"], vec!["2", "z"]]);
        assert_eq!(t[1].column("c"), Some(0));
        assert_eq!(t[1].rows, [vec!["3"]]);
    }
}
