//! raymarch's mesher beside fidget 0.5.1's, on the same shapes.
//!
//! `fidget-mesh-peer compare [RUNS] [DEPTH...]` (default 5 runs, depths 7 8 9):
//! for each shape (the common CSG scene, a sphere, a box) and octree depth d
//! (2^d cells across the cube [−1.25, 1.25]³, fidget's lattice):
//! - fidget: `Octree::build` + `walk_dual` on the JIT shape;
//! - raymarch on the same lattice (`bounds` the cube, `Resolution::Cells(2^d)`);
//! - raymarch at the resolution that gives about fidget's triangle count
//!   (fidget merges cells where the surface is flat; raymarch does not);
//!
//! each timed on 1 and 2 threads (median of RUNS), with the Hausdorff error
//! against the exact surface (`exact.rs`): mesh → surface over the vertices,
//! edge midpoints and centroids of the triangles; surface → mesh over points
//! spread evenly over the surface and along its creases.
//!
//! `fidget-mesh-peer figures SCENE N` meshes a scene file as `raymarch mesh
//! SCENE -o OUT.glb --resolution N` does (default bounds, every core) and
//! prints one row of docs/meshing.md's table: grid, triangles, bricks, the
//! time of meshing and of writing the .glb, and the process's peak memory.

mod exact;

use exact::Shape;
use fidget::mesh::{Octree, Settings};
use fidget::render::{CancelToken, ThreadPool};
use raymarch::accel::{AccelKind, Counters};
use raymarch::geom::Aabb;
use raymarch::glam::{DVec3, Vec3};
use raymarch::meshing::{self, IndexedMesh, MeshOptions, Resolution};
use rayon::prelude::*;
use std::path::Path;
use std::time::Instant;

/// Half the side of fidget's cube (its octree spans [−1, 1]³, scaled).
const HALF: f32 = 1.25;

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Peak resident memory of this process (Linux `VmHWM`), in MiB.
fn peak_mib() -> f64 {
    std::fs::read_to_string("/proc/self/status")
        .ok()
        .and_then(|s| {
            let line = s.lines().find(|l| l.starts_with("VmHWM:"))?.to_string();
            line.split_whitespace().nth(1)?.parse::<f64>().ok()
        })
        .map_or(f64::NAN, |kib| kib / 1024.0)
}

fn pool(threads: usize) -> rayon::ThreadPool {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .expect("a thread pool")
}

/// A mesh as positions and triangles.
struct Tris {
    positions: Vec<Vec3>,
    triangles: Vec<[u32; 3]>,
}

fn fidget_mesh(shape: &fidget::jit::JitShape, depth: u8, threads: Option<&ThreadPool>) -> Tris {
    let settings = Settings {
        depth,
        world_to_model: nalgebra::Matrix4::new_scaling(HALF),
        threads,
        cancel: CancelToken::new(),
    };
    let bound = fidget::shape::BoundShape::try_from(shape.clone()).expect("no variables");
    let octree = Octree::build(&bound, &settings).expect("not cancelled");
    let mesh = octree.walk_dual();
    Tris {
        positions: mesh.vertices.iter().map(|v| Vec3::new(v.x, v.y, v.z)).collect(),
        triangles: mesh
            .triangles
            .iter()
            .map(|t| [t.x as u32, t.y as u32, t.z as u32])
            .collect(),
    }
}

fn raymarch_mesh(sdf: &raymarch::field::CompiledSdf, cells: u32) -> (Tris, meshing::MeshStats) {
    let options = MeshOptions {
        resolution: Resolution::Cells(cells),
        bounds: Some(Aabb::new(Vec3::splat(-HALF), Vec3::splat(HALF))),
    };
    let out = meshing::mesh(sdf, &options, &()).expect("meshes");
    let m = out.mesh;
    (
        Tris {
            positions: m.positions,
            triangles: m.triangles,
        },
        out.stats,
    )
}

/// The error of a mesh against the exact surface.
#[derive(Default)]
struct Error {
    /// Mesh → surface: max, mean, RMS of the exact distance; max of the lower bound |f|.
    m2s: [f64; 3],
    m2s_lower_max: f64,
    /// Points where the exact distance fell below the lower bound (a bug if any).
    below_bound: usize,
    /// Surface → mesh (even samples): max, mean, RMS; max over crease samples.
    s2m: [f64; 3],
    s2m_crease_max: f64,
    /// Watertight and manifold by raymarch's `meshing::check`.
    closed: bool,
    /// Where the largest mesh → surface and surface → mesh distances are.
    worst: [Vec3; 2],
}

impl Error {
    fn hausdorff(&self) -> f64 {
        self.m2s[0].max(self.s2m[0]).max(self.s2m_crease_max)
    }
}

fn stats(d: &[f64]) -> [f64; 3] {
    let n = d.len() as f64;
    let max = d.iter().cloned().fold(0.0, f64::max);
    let mean = d.iter().sum::<f64>() / n;
    let rms = (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
    [max, mean, rms]
}

/// Surface samples and crease candidates of a shape, made once.
struct Reference {
    surface: Vec<Vec3>,
    creases: Vec<Vec3>,
    candidates: exact::Candidates,
}

fn reference(shape: &Shape) -> Reference {
    let (surface, creases) = shape.surface_samples(400_000, 4_000.0, 0x5eed);
    Reference {
        surface: surface.iter().map(|p| p.as_vec3()).collect(),
        creases: creases.iter().map(|p| p.as_vec3()).collect(),
        candidates: shape.candidates(),
    }
}

fn measure(shape: &Shape, r: &Reference, m: &Tris) -> Error {
    let p = |i: u32| m.positions[i as usize].as_dvec3();
    let mut points: Vec<DVec3> = m.positions.iter().map(|v| v.as_dvec3()).collect();
    for t in &m.triangles {
        let [a, b, c] = t.map(p);
        points.extend([(a + b) * 0.5, (b + c) * 0.5, (c + a) * 0.5, (a + b + c) / 3.0]);
    }
    let d: Vec<(f64, f64)> = points.par_iter().map(|&q| shape.distance(&r.candidates, q)).collect();
    let exact: Vec<f64> = d.iter().map(|x| x.0).collect();
    let argmax = |v: &[f64]| (0..v.len()).max_by(|&i, &j| v[i].total_cmp(&v[j])).unwrap_or(0);
    let mut e = Error {
        m2s: stats(&exact),
        m2s_lower_max: d.iter().map(|x| x.1).fold(0.0, f64::max),
        below_bound: d.iter().filter(|x| x.0 < x.1 - 1e-9).count(),
        ..Error::default()
    };
    let tri = raymarch::mesh::TriMesh::new(m.positions.clone(), m.triangles.clone(), "mesh").expect("a mesh");
    let s2m: Vec<f64> = r.surface.par_iter().map(|&q| tri.unsigned_distance(q) as f64).collect();
    e.s2m = stats(&s2m);
    let crease: Vec<f64> = r.creases.par_iter().map(|&q| tri.unsigned_distance(q) as f64).collect();
    e.s2m_crease_max = crease.iter().cloned().fold(0.0, f64::max);
    e.worst[0] = points[argmax(&exact)].as_vec3();
    e.worst[1] = if e.s2m_crease_max > e.s2m[0] {
        r.creases[argmax(&crease)]
    } else {
        r.surface[argmax(&s2m)]
    };
    e.closed = meshing::check(&IndexedMesh {
        positions: m.positions.clone(),
        triangles: m.triangles.clone(),
        ..IndexedMesh::default()
    })
    .is_watertight_manifold();
    e
}

fn load_scene(json: Option<&str>, file: Option<&Path>) -> raymarch::field::CompiledSdf {
    let scene = match (json, file) {
        (_, Some(f)) => raymarch::scene::load(f).expect("the scene loads"),
        (Some(j), None) => raymarch::scene::parse(j).expect("the scene parses"),
        _ => unreachable!(),
    };
    scene.compile(AccelKind::Bvh)
}

/// raymarch's field agrees with the exact description (the same shape).
fn agreement(shape: &Shape, sdf: &raymarch::field::CompiledSdf) -> f64 {
    let mut s = 7u64;
    let mut c = Counters::default();
    (0..20_000)
        .map(|_| {
            let p = DVec3::new(exact::unit(&mut s), exact::unit(&mut s), exact::unit(&mut s)) * 2.5 - 1.25;
            (sdf.distance(p.as_vec3(), &mut c) as f64 - shape.f(p)).abs()
        })
        .fold(0.0, f64::max)
}

struct Row {
    who: String,
    cells: u32,
    triangles: usize,
    vertices: usize,
    seconds: [f64; 2],
    error: Error,
    h: f64,
}

fn print_row(shape: &str, r: &Row) {
    let e = &r.error;
    println!(
        "| {shape} | {} | {} | {} | {} | {:.3} | {:.3} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.2e} | {:.3} | {} |",
        r.who,
        r.cells,
        r.triangles,
        r.vertices,
        r.seconds[0],
        r.seconds[1],
        e.m2s[0],
        e.m2s[2],
        e.s2m[0],
        e.s2m[2],
        e.s2m_crease_max,
        e.hausdorff(),
        e.hausdorff() / r.h,
        if e.closed { "yes" } else { "no" },
    );
    eprintln!(
        "  {shape} {} {}: m2s mean {:.2e}, lower-bound max {:.2e}, below bound {}, s2m mean {:.2e}; worst m2s at {:.3}, s2m at {:.3}",
        r.who, r.cells, e.m2s[1], e.m2s_lower_max, e.below_bound, e.s2m[1], e.worst[0], e.worst[1]
    );
}

fn compare(runs: usize, depths: &[u8]) {
    let here = Path::new(env!("CARGO_MANIFEST_DIR"));
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("load average before: {}", load.trim());
    println!(
        "\n| shape | mesher | cells across | triangles | vertices | 1 thread (s) | 2 threads (s) | m→s max | m→s RMS | s→m max | s→m RMS | s→m creases max | Hausdorff | ÷ cell | closed manifold |"
    );
    println!("|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|");
    let pool2 = ThreadPool::Custom(pool(2));
    let pools = [pool(1), pool(2)];
    for shape in [exact::common(), exact::sphere(), exact::cuboid()] {
        let sdf = if shape.name == "common CSG scene" {
            load_scene(None, Some(&here.join("common-scene.json")))
        } else {
            load_scene(Some(&shape.scene_json()), None)
        };
        eprintln!(
            "{}: raymarch's field and the exact description differ by at most {:.2e} in the cube",
            shape.name,
            agreement(&shape, &sdf)
        );
        let clock = Instant::now();
        let jit = fidget::jit::JitShape::from(shape.tree());
        eprintln!("  fidget JIT shape: {:.1} ms", clock.elapsed().as_secs_f64() * 1e3);
        let reference = reference(&shape);
        eprintln!(
            "  {} surface samples, {} crease samples",
            reference.surface.len(),
            reference.creases.len()
        );
        for &depth in depths {
            let n = 1u32 << depth;
            // Untimed (and warm-up): the meshes whose error is measured, and
            // the resolution at which raymarch gives fidget's triangle count
            // (triangles grow as the square of the resolution).
            let f = fidget_mesh(&jit, depth, None);
            let (r, _) = pools[0].install(|| raymarch_mesh(&sdf, n));
            let matched = (n as f64 * (f.triangles.len() as f64 / r.triangles.len() as f64).sqrt()).round() as u32;
            let mut meshers = vec![("fidget (JIT)".to_string(), n, f), ("raymarch".into(), n, r)];
            if matched != n && matched >= 16 {
                let (m, _) = pools[0].install(|| raymarch_mesh(&sdf, matched));
                meshers.push(("raymarch".into(), matched, m));
            }
            // Timed: the meshers in turn, run after run, so that a change of
            // the machine's load falls on all of them alike.
            let mut times = vec![[Vec::new(), Vec::new()]; meshers.len()];
            let mut phases = vec![[0.0; 4]; meshers.len()];
            for threads in [1usize, 2] {
                for _ in 0..runs {
                    for (k, (_, cells, _)) in meshers.iter().enumerate() {
                        let clock = Instant::now();
                        if k == 0 {
                            let pool = if threads == 1 { None } else { Some(&pool2) };
                            std::hint::black_box(fidget_mesh(&jit, depth, pool));
                        } else {
                            let (_, st) = pools[threads - 1].install(|| raymarch_mesh(&sdf, *cells));
                            phases[k] = st.seconds;
                        }
                        times[k][threads - 1].push(clock.elapsed().as_secs_f64());
                    }
                }
            }
            for (k, (who, cells, m)) in meshers.into_iter().enumerate() {
                if k > 0 {
                    eprintln!("  raymarch {cells}: phases (s) octree, cells, faces, normals+colours {phases:?} (last 2-thread run)", phases = phases[k]);
                }
                let [t1, t2] = std::mem::take(&mut times[k]);
                let row = Row {
                    who,
                    cells,
                    triangles: m.triangles.len(),
                    vertices: m.positions.len(),
                    seconds: [median(t1), median(t2)],
                    error: measure(&shape, &reference, &m),
                    h: 2.0 * HALF as f64 / cells as f64,
                };
                print_row(shape.name, &row);
            }
        }
    }
    let load = std::fs::read_to_string("/proc/loadavg").unwrap_or_default();
    println!("\nload average after: {}", load.trim());
}

fn figures(scene: &Path, n: u32) {
    let sdf = load_scene(None, Some(scene));
    let options = MeshOptions {
        resolution: Resolution::Cells(n),
        bounds: None,
    };
    let clock = Instant::now();
    let out = meshing::mesh(&sdf, &options, &()).expect("meshes");
    let mesh_s = clock.elapsed().as_secs_f64();
    let dir = std::env::temp_dir().join(format!("fidget-mesh-peer-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a temporary folder");
    let path = dir.join("out.glb");
    let clock = Instant::now();
    meshing::write::save(&out.mesh, &path).expect("writes");
    let write_s = clock.elapsed().as_secs_f64();
    let _ = std::fs::remove_dir_all(&dir);
    let [x, y, z] = out.stats.dims;
    let name = scene
        .file_stem()
        .map_or("?".into(), |s| s.to_string_lossy().into_owned());
    println!(
        "| {name} | {n} | {x}×{y}×{z} | {} | {} | {:.2} | {:.2} | {:.0} |",
        out.mesh.triangles.len(),
        out.stats.bricks,
        mesh_s,
        write_s,
        peak_mib()
    );
    eprintln!(
        "phases (s): octree, cells, faces, normals+colours = {:?}",
        out.stats.seconds
    );
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    match args.first().map(String::as_str) {
        Some("figures") if args.len() == 3 => {
            figures(Path::new(&args[1]), args[2].parse().expect("a resolution"));
        }
        Some("compare") => {
            let runs = args.get(1).map_or(5, |s| s.parse().expect("a number of runs"));
            let depths: Vec<u8> = if args.len() > 2 {
                args[2..].iter().map(|s| s.parse().expect("a depth")).collect()
            } else {
                vec![7, 8, 9]
            };
            compare(runs, &depths);
        }
        _ => {
            eprintln!("usage: fidget-mesh-peer compare [RUNS [DEPTH...]] | figures SCENE N");
            std::process::exit(2);
        }
    }
}
