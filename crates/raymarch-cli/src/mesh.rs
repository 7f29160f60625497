//! `raymarch mesh`: flags to [`raymarch::meshing`] options, a progress bar, the summary line.

use crate::{bad_input, failure, load_scene, AccelArg, Failure, PathArgs};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use raymarch::accel::AccelKind;
use raymarch::geom::Aabb;
use raymarch::glam::Vec3;
use raymarch::meshing::{self, write::MeshFormat, MeshOptions, Resolution};
use raymarch_gpu::session;
use std::path::PathBuf;
use std::time::Instant;

#[derive(clap::Args)]
pub struct MeshArgs {
    /// Scene file (JSON); the built-in showcase when omitted
    scene: Option<PathBuf>,
    /// Output mesh: .glb, .gltf, .obj, .stl or .ply (written atomically)
    #[arg(short, long)]
    output: PathBuf,
    /// Cells along the longest side of the bounds, at least 8 [default: 256]
    #[arg(long, value_name = "N", conflicts_with = "cell")]
    resolution: Option<u32>,
    /// The side of a cell, in scene units (instead of --resolution)
    #[arg(long, value_name = "SIZE")]
    cell: Option<f32>,
    /// The box to mesh, x0,y0,z0,x1,y1,z1; the mesh is closed where the box cuts the scene
    /// [default: the box of the scene's finite parts, grown by 2 cells]
    #[arg(long, value_name = "X0,Y0,Z0,X1,Y1,Z1", value_parser = parse_bounds, allow_hyphen_values = true)]
    bounds: Option<Aabb>,
    /// Time in seconds for animated scenes (default: the scene's render.time)
    #[arg(long)]
    time: Option<f32>,
    /// Accelerator of the field's evaluations (default: the scene's render.accel, cells unless it
    /// says otherwise); every one gives the same mesh, bit for bit
    #[arg(long, value_enum)]
    accel: Option<AccelArg>,
    /// Check the mesh is watertight and manifold before writing it (fails otherwise)
    #[arg(long)]
    check: bool,
    /// Print warnings only: no progress bar, no summary
    #[arg(short, long)]
    quiet: bool,
    #[command(flatten)]
    paths: PathArgs,
}

fn parse_bounds(s: &str) -> Result<Aabb, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|x| x.trim().parse::<f32>().map_err(|e| format!("{x:?}: {e}")))
        .collect::<Result<_, _>>()?;
    if v.len() != 6 {
        return Err(format!("six numbers x0,y0,z0,x1,y1,z1, got {}", v.len()));
    }
    Ok(Aabb::new(Vec3::new(v[0], v[1], v[2]), Vec3::new(v[3], v[4], v[5])))
}

/// The progress bar: one phase at a time, hidden with `--quiet`.
struct Bar(ProgressBar);

impl meshing::Progress for Bar {
    fn phase(&self, name: &str, total: u64) {
        self.0.set_length(total);
        self.0.set_position(0);
        self.0.set_message(name.to_string());
    }
    fn advance(&self, n: u64) {
        self.0.inc(n);
    }
}

/// Peak resident memory of this process, from Linux's `/proc/self/status`.
fn peak_memory() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

pub fn run(a: MeshArgs) -> Result<(), Failure> {
    if MeshFormat::from_path(&a.output).is_none() {
        return Err(bad_input(format!(
            "{}: unknown mesh format (use .glb, .gltf, .obj, .stl or .ply)",
            a.output.display()
        )));
    }
    session::check_output_dir(&a.output).map_err(bad_input)?;
    let scene = load_scene(a.scene.as_deref(), a.paths)?;
    // The cells' pruned programs give the full program's value bit for bit
    // in their cells: the same mesh, from shorter evaluations.
    let start = Instant::now();
    let mut sdf = scene.compile(a.accel.map_or(scene.render.accel, AccelKind::from));
    if let Some(t) = a.time {
        sdf.set_time(t);
    }
    let resolution = match (a.resolution, a.cell) {
        (_, Some(h)) => Resolution::CellSize(h),
        (n, None) => Resolution::Cells(n.unwrap_or(256)),
    };
    let options = MeshOptions {
        resolution,
        bounds: a.bounds,
    };
    let target = if a.quiet {
        ProgressDrawTarget::hidden()
    } else {
        ProgressDrawTarget::stderr()
    };
    let bar = Bar(ProgressBar::with_draw_target(Some(0), target));
    bar.0.set_style(
        ProgressStyle::with_template("[{elapsed_precise}] {msg:20} {wide_bar} {pos}/{len}").expect("valid template"),
    );
    let out = meshing::mesh(&sdf, &options, &bar).map_err(bad_input)?;
    bar.0.finish_and_clear();
    for w in &out.warnings {
        eprintln!("warning: {w}");
    }
    let verdict = if a.check {
        let report = meshing::check(&out.mesh);
        if !report.is_watertight_manifold() {
            return Err(Failure(
                crate::EXIT_FAILURE,
                format!("the mesh is not a closed manifold: {report:?}"),
            ));
        }
        ", watertight and manifold"
    } else {
        ""
    };
    meshing::write::save(&out.mesh, &a.output).map_err(failure)?;
    if !a.quiet {
        let [x, y, z] = out.stats.dims;
        let memory = peak_memory().map_or(String::new(), |b| format!(", peak memory {} MiB", b >> 20));
        eprintln!(
            "{}: {} vertices, {} triangles{verdict}; grid {x}×{y}×{z} (cell {}), {} bricks, {:.2} s{memory}",
            a.output.display(),
            out.mesh.positions.len(),
            out.mesh.triangles.len(),
            out.stats.cell,
            out.stats.bricks,
            start.elapsed().as_secs_f64(),
        );
    }
    Ok(())
}
