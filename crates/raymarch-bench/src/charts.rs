//! Charts of a benchmark, each drawn once as SVG and once as PNG:
//!
//! - `phases-<scene>`: for each scene, a pie of time by phase;
//! - `frame-time`: frame time against object count (log-log), one line per accelerator;
//! - `speedup`: speed-up against thread count, per scene and accelerator, relative to 1 thread;
//! - `evals-per-ray`: SDF evaluations per ray against object count (log-log), one line per accelerator.
//!
//! Text is laid out with the bundled DejaVu Sans (`assets/fonts/`), so the
//! PNGs look the same on every machine.

use crate::results::{Case, PhasesMs, Results};
use crate::BenchError;
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::BTreeMap;
use std::path::Path;

/// The font every chart uses, registered as `sans-serif`.
static FONT: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSans.ttf");

/// Chart size in pixels (and SVG user units).
pub const SIZE: (u32, u32) = (800, 500);

const FAMILY: &str = "sans-serif";

const PALETTE: [RGBColor; 12] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
    RGBColor(0, 0, 128),
    RGBColor(128, 0, 0),
];

const GREY: RGBColor = RGBColor(170, 170, 170);

fn register_font() -> Result<(), BenchError> {
    static ONCE: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let ok = *ONCE.get_or_init(|| plotters::style::register_font(FAMILY, FontStyle::Normal, FONT).is_ok());
    if ok {
        Ok(())
    } else {
        Err(BenchError::Chart("the bundled DejaVu Sans font did not load".into()))
    }
}

/// A line of a line chart.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend entry.
    pub name: String,
    /// Points, sorted by x.
    pub points: Vec<(f64, f64)>,
}

/// What one chart shows.
#[derive(Clone, Debug, PartialEq)]
pub enum Chart {
    /// Shares of a whole.
    Pie {
        /// Caption.
        title: String,
        /// Slice names.
        labels: Vec<String>,
        /// Slice sizes (zero slices are left out).
        values: Vec<f64>,
    },
    /// Lines over x.
    Lines {
        /// Caption.
        title: String,
        /// X axis description.
        x_label: String,
        /// Y axis description.
        y_label: String,
        /// Logarithmic axes.
        log: bool,
        /// Draw y = x (ideal speed-up).
        diagonal: bool,
        /// The lines.
        series: Vec<Series>,
    },
}

/// A chart and the file stem it is written under.
#[derive(Clone, Debug, PartialEq)]
pub struct NamedChart {
    /// File stem (`frame-time`); `.svg` and `.png` are added.
    pub stem: String,
    /// The chart.
    pub chart: Chart,
}

/// A file-name-safe version of a scene name.
pub fn slug(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// For one chart of many cases: the largest thread count measured.
fn max_threads(cases: &[Case]) -> usize {
    cases.iter().map(|c| c.threads).max().unwrap_or(1)
}

/// Lines of `value(case)` against object count, one per accelerator, at `threads`.
fn per_accel(cases: &[Case], threads: usize, value: impl Fn(&Case) -> f64) -> Vec<Series> {
    let mut by: BTreeMap<(usize, String), Vec<(f64, f64)>> = BTreeMap::new();
    let mut order = Vec::new();
    for c in cases.iter().filter(|c| c.threads == threads) {
        if !order.contains(&c.accel) {
            order.push(c.accel.clone());
        }
        let k = order.iter().position(|a| a == &c.accel).unwrap_or(0);
        by.entry((k, c.accel.clone()))
            .or_default()
            .push((c.objects as f64, value(c)));
    }
    by.into_iter()
        .map(|((_, name), mut points)| {
            points.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
            Series { name, points }
        })
        .collect()
}

/// The charts of `r`.
pub fn charts(r: &Results) -> Vec<NamedChart> {
    let cases = &r.cases;
    let mut out = Vec::new();
    // One pie per scene: its first accelerator at its fewest threads.
    let mut scenes: Vec<&str> = Vec::new();
    for c in cases {
        if !scenes.contains(&c.scene.as_str()) {
            scenes.push(&c.scene);
        }
    }
    for s in &scenes {
        let of_scene: Vec<&Case> = cases.iter().filter(|c| c.scene == *s).collect();
        let accel = &of_scene[0].accel;
        let Some(c) = of_scene.iter().filter(|c| &c.accel == accel).min_by_key(|c| c.threads) else {
            continue;
        };
        out.push(NamedChart {
            stem: format!("phases-{}", slug(s)),
            chart: Chart::Pie {
                title: format!(
                    "{s}: time by phase ({}, {} thread{}, {:.1} thread-ms)",
                    c.accel,
                    c.threads,
                    if c.threads == 1 { "" } else { "s" },
                    c.phases_ms.total()
                ),
                labels: PhasesMs::NAMES.iter().map(|n| n.to_string()).collect(),
                values: c.phases_ms.values().to_vec(),
            },
        });
    }
    let t = max_threads(cases);
    out.push(NamedChart {
        stem: "frame-time".into(),
        chart: Chart::Lines {
            title: format!(
                "Frame time against object count ({t} thread{})",
                if t == 1 { "" } else { "s" }
            ),
            x_label: "objects".into(),
            y_label: "median frame time (ms)".into(),
            log: true,
            diagonal: false,
            series: per_accel(cases, t, |c| c.frame_ms.median),
        },
    });
    // Speed-up: per scene and accelerator, relative to 1 thread (or the fewest measured).
    let mut series = Vec::new();
    let mut keys: Vec<(String, String)> = Vec::new();
    for c in cases {
        let k = (c.scene.clone(), c.accel.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    for (scene, accel) in keys {
        let mut pts: Vec<&Case> = cases.iter().filter(|c| c.scene == scene && c.accel == accel).collect();
        pts.sort_by_key(|c| c.threads);
        let base = pts[0].frame_ms.median;
        series.push(Series {
            name: format!("{scene} ({accel})"),
            points: pts
                .iter()
                .map(|c| {
                    let s = if c.frame_ms.median > 0.0 {
                        base / c.frame_ms.median
                    } else {
                        0.0
                    };
                    (c.threads as f64, s)
                })
                .collect(),
        });
    }
    out.push(NamedChart {
        stem: "speedup".into(),
        chart: Chart::Lines {
            title: "Speed-up against threads (relative to 1 thread)".into(),
            x_label: "threads".into(),
            y_label: "speed-up".into(),
            log: false,
            diagonal: true,
            series,
        },
    });
    let t = cases.iter().map(|c| c.threads).min().unwrap_or(1);
    out.push(NamedChart {
        stem: "evals-per-ray".into(),
        chart: Chart::Lines {
            title: "SDF evaluations per ray against object count".into(),
            x_label: "objects".into(),
            y_label: "primitive evaluations per ray".into(),
            log: true,
            diagonal: false,
            series: per_accel(cases, t, |c| c.evals_per_ray),
        },
    });
    out
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw_pie<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    labels: &[String],
    values: &[f64],
) -> DrawResult
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let (w, h) = root.dim_in_pixel();
    root.draw(&Text::new(title.to_string(), (20, 16), (FAMILY, 20).into_font()))?;
    let kept: Vec<(usize, f64)> = values
        .iter()
        .copied()
        .enumerate()
        .filter(|&(_, v)| v > 0.0 && v.is_finite())
        .collect();
    if kept.is_empty() {
        root.draw(&Text::new("no phase time recorded", (20, 60), (FAMILY, 16).into_font()))?;
        return Ok(());
    }
    let total: f64 = kept.iter().map(|k| k.1).sum();
    let sizes: Vec<f64> = kept.iter().map(|k| k.1).collect();
    let colors: Vec<RGBColor> = kept.iter().map(|k| PALETTE[k.0 % PALETTE.len()]).collect();
    // Slices under 3 % get no label on the pie (they overlap); the legend names them all.
    let names: Vec<String> = kept
        .iter()
        .map(|&(i, v)| {
            if v / total >= 0.03 {
                labels[i].clone()
            } else {
                String::new()
            }
        })
        .collect();
    let center = (w as i32 / 3, h as i32 / 2 + 15);
    let radius = (h as f64 * 0.33).min(w as f64 * 0.3);
    let mut pie = Pie::new(&center, &radius, &sizes, &colors, &names);
    pie.start_angle(-90.0);
    pie.label_style((FAMILY, 16).into_font().color(&BLACK));
    pie.label_offset(12.0);
    root.draw(&pie)?;
    // Legend with milliseconds and shares.
    let x = w as i32 * 2 / 3;
    for (row, &(i, v)) in kept.iter().enumerate() {
        let y = 80 + row as i32 * 28;
        root.draw(&Rectangle::new(
            [(x, y), (x + 16, y + 16)],
            PALETTE[i % PALETTE.len()].filled(),
        ))?;
        root.draw(&Text::new(
            format!("{}: {} ms ({:.1} %)", labels[i], num(v), 100.0 * v / total),
            (x + 24, y),
            (FAMILY, 15).into_font(),
        ))?;
    }
    Ok(())
}

/// `v` with few digits: `1000`, `2.5`, `0.05`.
fn num(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let digits = (2 - v.abs().log10().floor() as i32).clamp(0, 6) as usize;
    let s = format!("{v:.digits$}");
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// Labels of a log axis: only at 1, 2 and 5 times a power of ten.
fn log_label(v: &f64) -> String {
    let m = *v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0].iter().any(|k| (m - k).abs() < 1e-6 * k) {
        num(*v)
    } else {
        String::new()
    }
}

/// Labels of a linear axis: only at whole numbers when `whole`.
fn lin_label(whole: bool) -> impl Fn(&f64) -> String {
    move |v: &f64| {
        if !whole || (v - v.round()).abs() < 1e-9 {
            num(*v)
        } else {
            String::new()
        }
    }
}

/// The 1-2-5 values around `x`: the largest at or below, the smallest at or above.
fn nice_125(x: f64) -> (f64, f64) {
    let p = 10f64.powf(x.log10().floor());
    let steps = [1.0, 2.0, 5.0, 10.0];
    let below = steps
        .iter()
        .rev()
        .map(|k| k * p)
        .find(|&v| v <= x * (1.0 + 1e-12))
        .unwrap_or(p);
    let above = steps
        .iter()
        .map(|k| k * p)
        .find(|&v| v >= x * (1.0 - 1e-12))
        .unwrap_or(10.0 * p);
    (below, above)
}

/// Axis range covering `vals`, padded; positive for a log axis, where it
/// ends on 1-2-5 values and holds at least one power of ten (plotters
/// labels a log axis from its first power of ten).
fn axis(vals: impl Iterator<Item = f64>, log: bool, from_zero: bool) -> (f64, f64) {
    let v: Vec<f64> = vals.filter(|x| x.is_finite() && (!log || *x > 0.0)).collect();
    let (mut lo, mut hi) = v
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| (a.min(x), b.max(x)));
    if v.is_empty() {
        (lo, hi) = (1.0, 10.0);
    }
    if log {
        lo = nice_125(lo / 1.15).0;
        hi = nice_125(hi * 1.15).1;
        if 10f64.powf(lo.log10().ceil()) > hi * (1.0 + 1e-12) {
            lo = 10f64.powf(lo.log10().floor());
        }
    } else {
        if from_zero {
            lo = lo.min(0.0);
        }
        let pad = if hi > lo {
            0.08 * (hi - lo)
        } else {
            0.5 * hi.abs().max(1.0)
        };
        (lo, hi) = (if from_zero { lo } else { lo - pad }, hi + pad);
    }
    (lo, hi)
}

macro_rules! lines_body {
    // $l: a `Lines`; $xr, $yr: the axis ranges; $xf, $yf: the label formatters.
    ($root:expr, $l:expr, $xr:expr, $yr:expr, $xf:expr, $yf:expr) => {{
        let l: &Lines = $l;
        // The legend goes in a column at the right, beside the plot, so it never hides a line.
        let mut entries: Vec<(String, RGBColor, u32)> = Vec::new();
        if l.diagonal {
            entries.push(("ideal".into(), GREY, 1));
        }
        for (i, s) in l.series.iter().enumerate() {
            entries.push((s.name.clone(), PALETTE[i % PALETTE.len()], 2));
        }
        let longest = entries.iter().map(|e| e.0.chars().count()).max().unwrap_or(0) as u32;
        let (w, _) = $root.dim_in_pixel();
        let (plot, side) = $root.split_horizontally(w - (44 + 8 * longest).clamp(110, w / 3));
        let mut chart = ChartBuilder::on(&plot)
            .caption(l.title, (FAMILY, 20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(64)
            .build_cartesian_2d($xr, $yr)?;
        chart
            .configure_mesh()
            .x_desc(l.x_label)
            .y_desc(l.y_label)
            .label_style((FAMILY, 13))
            .axis_desc_style((FAMILY, 15))
            .x_label_formatter($xf)
            .y_label_formatter($yf)
            .bold_line_style(RGBColor(205, 205, 205))
            .light_line_style(RGBColor(240, 240, 240))
            .draw()?;
        if l.diagonal {
            let d: Vec<(f64, f64)> = l.xs.iter().map(|&x| (x, x)).collect();
            chart.draw_series(LineSeries::new(d, GREY.stroke_width(1)))?;
        }
        for (i, s) in l.series.iter().enumerate() {
            let color = PALETTE[i % PALETTE.len()];
            chart.draw_series(LineSeries::new(s.points.iter().copied(), color.stroke_width(2)))?;
            chart.draw_series(s.points.iter().map(|&p| Circle::new(p, 4, color.filled())))?;
        }
        for (row, (name, color, width)) in entries.iter().enumerate() {
            let y = 60 + 22 * row as i32;
            side.draw(&PathElement::new(vec![(4, y), (28, y)], color.stroke_width(*width)))?;
            side.draw(&Text::new(name.clone(), (36, y - 8), (FAMILY, 13).into_font()))?;
        }
    }};
}

/// A line chart ready to draw.
struct Lines<'a> {
    title: &'a str,
    x_label: &'a str,
    y_label: &'a str,
    diagonal: bool,
    series: &'a [Series],
    /// Every x of every series, sorted, without repeats.
    xs: &'a [f64],
}

fn draw_lines<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> DrawResult
where
    DB::ErrorType: 'static,
{
    let Chart::Lines {
        title,
        x_label,
        y_label,
        log,
        diagonal,
        series,
    } = chart
    else {
        return Ok(());
    };
    root.fill(&WHITE)?;
    let mut xs: Vec<f64> = series.iter().flat_map(|s| s.points.iter().map(|p| p.0)).collect();
    xs.sort_by(f64::total_cmp);
    xs.dedup();
    let ys = series.iter().flat_map(|s| s.points.iter().map(|p| p.1));
    let xr = axis(xs.iter().copied(), *log, false);
    let yr = if *diagonal {
        axis(ys.chain(xs.iter().copied()), *log, true)
    } else {
        axis(ys, *log, !log)
    };
    let l = Lines {
        title,
        x_label,
        y_label,
        diagonal: *diagonal,
        series,
        xs: &xs,
    };
    if *log {
        let (xr, yr) = ((xr.0..xr.1).log_scale(), (yr.0..yr.1).log_scale());
        lines_body!(root, &l, xr, yr, &log_label, &log_label);
    } else {
        let whole = xs.iter().all(|x| x.fract() == 0.0);
        lines_body!(root, &l, xr.0..xr.1, yr.0..yr.1, &lin_label(whole), &lin_label(false));
    }
    Ok(())
}

fn draw<DB: DrawingBackend>(root: &DrawingArea<DB, Shift>, chart: &Chart) -> DrawResult
where
    DB::ErrorType: 'static,
{
    match chart {
        Chart::Pie { title, labels, values } => draw_pie(root, title, labels, values)?,
        Chart::Lines { .. } => draw_lines(root, chart)?,
    }
    root.present()?;
    Ok(())
}

/// Writes `chart` as `dir/stem.svg` and `dir/stem.png`; returns the two file names.
pub fn write_chart(dir: &Path, named: &NamedChart) -> Result<[String; 2], BenchError> {
    register_font()?;
    let err = |what: &str, e: Box<dyn std::error::Error>| BenchError::Chart(format!("{}.{what}: {e}", named.stem));
    let svg_name = format!("{}.svg", named.stem);
    let png_name = format!("{}.png", named.stem);
    {
        let mut svg = String::new();
        {
            let root = SVGBackend::with_string(&mut svg, SIZE).into_drawing_area();
            draw(&root, &named.chart).map_err(|e| err("svg", e))?;
        }
        crate::write_file(&dir.join(&svg_name), svg.as_bytes())?;
    }
    let (w, h) = SIZE;
    let mut buf = vec![0u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, SIZE).into_drawing_area();
        draw(&root, &named.chart).map_err(|e| err("png", e))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).expect("buffer is w × h × 3");
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| BenchError::Chart(format!("{png_name}: {e}")))?;
    crate::write_file(&dir.join(&png_name), &png)?;
    Ok([svg_name, png_name])
}

/// Writes every chart of `r` into `dir`; returns the file names.
pub fn write_all(dir: &Path, r: &Results) -> Result<Vec<String>, BenchError> {
    let mut names = Vec::new();
    for c in charts(r) {
        names.extend(write_chart(dir, &c)?);
    }
    Ok(names)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_axes_end_on_nice_values_and_hold_a_decade() {
        assert_eq!(axis([11.0, 1001.0].into_iter(), true, false), (5.0, 2000.0));
        // 20..50 holds no power of ten: widened down to 10.
        assert_eq!(axis([25.0, 40.0].into_iter(), true, false), (10.0, 50.0));
        assert_eq!(nice_125(3.0), (2.0, 5.0));
        assert_eq!(nice_125(10.0), (10.0, 10.0));
    }

    #[test]
    fn labels_are_short() {
        assert_eq!(num(1000.0), "1000");
        assert_eq!(num(2.5), "2.5");
        assert_eq!(num(0.05), "0.05");
        assert_eq!(log_label(&200.0), "200");
        assert_eq!(log_label(&300.0), "");
        assert_eq!(lin_label(true)(&1.5), "");
        assert_eq!(lin_label(true)(&2.0), "2");
    }
}
