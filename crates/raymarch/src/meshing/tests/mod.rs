//! The mesher against closed forms: sphere, box, torus and a drilled box at
//! resolution 256 (vertices within half a cell of the surface; volume and
//! area within 0.5 %; watertight and manifold; sharp box edges and corners),
//! thin random shapes for the topology, every format read back by an
//! independent reader, and the round trip through a `mesh` node.

use super::*;
use crate::sdf::Sdf;
use glam::{Quat, Vec3};
use std::f64::consts::PI;

fn mesh_at(sdf: &Sdf, n: u32) -> (CompiledSdf, Meshed) {
    let c = CompiledSdf::new(sdf).unwrap();
    let options = MeshOptions {
        resolution: Resolution::Cells(n),
        bounds: None,
    };
    let m = mesh(&c, &options, &()).unwrap();
    (c, m)
}

/// Every vertex within half a cell of the surface, watertight and manifold,
/// volume and area within 0.5 % of `volume` and `area`.
fn assert_close(what: &str, sdf: &Sdf, n: u32, volume: f64, area: f64) -> Meshed {
    let (c, m) = mesh_at(sdf, n);
    let h = m.grid.h;
    let report = check(&m.mesh);
    assert!(report.is_watertight_manifold(), "{what}: {report:?}");
    let mut counters = Counters::default();
    let worst = m
        .mesh
        .positions
        .iter()
        .map(|&p| c.distance(p, &mut counters).abs())
        .fold(0.0f32, f32::max);
    assert!(worst <= 0.5 * h, "{what}: a vertex {worst} from the surface (cell {h})");
    let (v, a) = (m.mesh.volume(), m.mesh.area());
    assert!(
        (v - volume).abs() <= 0.005 * volume,
        "{what}: volume {v}, exact {volume}"
    );
    assert!((a - area).abs() <= 0.005 * area, "{what}: area {a}, exact {area}");
    m
}

#[test]
fn sphere_at_256() {
    let r = 0.9f64;
    assert_close(
        "sphere",
        &Sdf::sphere(r as f32),
        256,
        4.0 / 3.0 * PI * r.powi(3),
        4.0 * PI * r * r,
    );
}

#[test]
fn torus_at_256() {
    let (big, small) = (1.0f64, 0.3f64);
    let sdf = Sdf::torus(big as f32, small as f32).rotate(Quat::from_rotation_x(0.4));
    assert_close(
        "torus",
        &sdf,
        256,
        2.0 * PI * PI * big * small * small,
        4.0 * PI * PI * big * small,
    );
}

#[test]
fn box_at_256_keeps_its_edges_and_corners() {
    let b = Vec3::new(0.8, 0.5, 0.35);
    let (x, y, z) = (b.x as f64, b.y as f64, b.z as f64);
    let m = assert_close(
        "box",
        &Sdf::cuboid(b),
        256,
        8.0 * x * y * z,
        8.0 * (x * y + y * z + z * x),
    );
    let h = m.grid.h;
    let near = |q: Vec3| {
        m.mesh
            .positions
            .iter()
            .map(|&p| (p - q).length())
            .fold(f32::MAX, f32::min)
    };
    for k in 0..8 {
        let corner = b * Vec3::new(
            if k & 1 == 0 { -1.0 } else { 1.0 },
            if k & 2 == 0 { -1.0 } else { 1.0 },
            if k & 4 == 0 { -1.0 } else { 1.0 },
        );
        let d = near(corner);
        assert!(d < 0.01 * h, "corner {corner}: nearest vertex {d} away (cell {h})");
    }
    // Vertices on the edges: along each of the 12 edges, one per cell it crosses.
    for axis in 0..3 {
        for s in 0..4 {
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let mut at = Vec3::ZERO;
            at[u] = if s & 1 == 0 { -b[u] } else { b[u] };
            at[v] = if s & 2 == 0 { -b[v] } else { b[v] };
            let on = m
                .mesh
                .positions
                .iter()
                .filter(|p| {
                    let mut q = **p - at;
                    q[axis] = 0.0;
                    q.length() < 0.01 * h && p[axis].abs() <= b[axis]
                })
                .count();
            let cells = (2.0 * b[axis] / h) as usize;
            assert!(
                on + 2 >= cells,
                "edge {axis}/{s}: {on} vertices on it, {cells} cells along it"
            );
        }
    }
}

#[test]
fn drilled_box_at_256() {
    // A box with a cylinder drilled through it along y.
    let (half, r) = (Vec3::new(0.7, 0.5, 0.6), 0.3f32);
    let sdf = Sdf::cuboid(half).subtract(Sdf::cylinder(r, 1.0));
    let (x, y, z, r) = (half.x as f64, half.y as f64, half.z as f64, r as f64);
    let volume = 8.0 * x * y * z - PI * r * r * 2.0 * y;
    let area = 8.0 * (x * y + y * z + z * x) - 2.0 * PI * r * r + 2.0 * PI * r * 2.0 * y;
    assert_close("drilled box", &sdf, 256, volume, area);
}

/// Random blobs and holes about a cell across: thin walls, tunnels and
/// ambiguous faces everywhere; the mesh must stay a closed manifold.
#[test]
fn thin_random_shapes_stay_manifold() {
    let mut seed = 12345u64;
    let mut rnd = move || {
        seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (seed >> 40) as f32 / (1u64 << 24) as f32
    };
    for case in 0..6 {
        let point = |rnd: &mut dyn FnMut() -> f32| Vec3::new(rnd(), rnd(), rnd()) * 2.0 - 1.0;
        let blobs: Vec<Sdf> = (0..60)
            .map(|_| Sdf::sphere(0.02 + 0.06 * rnd()).translate(point(&mut rnd)))
            .collect();
        let holes: Vec<Sdf> = (0..60)
            .map(|_| Sdf::sphere(0.03 + 0.1 * rnd()).translate(point(&mut rnd)))
            .collect();
        let sdf = Sdf::union(vec![
            Sdf::cuboid(Vec3::splat(0.8))
                .onion(0.02 + 0.02 * case as f32)
                .subtract(Sdf::union(holes)),
            Sdf::union(blobs),
        ]);
        let (_, m) = mesh_at(&sdf, 24 + 8 * case);
        let report = check(&m.mesh);
        assert!(report.is_watertight_manifold(), "case {case}: {report:?}");
    }
}

#[test]
fn every_piece_is_a_cycle() {
    // Every mask and every rule: each sign-changing edge in exactly one
    // piece, at most four pieces, each of at least three edges.
    for mask in 1..255u8 {
        for rules in 0..64u32 {
            let r: [topology::Rule; 6] = std::array::from_fn(|f| {
                if rules >> f & 1 == 1 {
                    topology::Rule::Outside
                } else {
                    topology::Rule::Inside
                }
            });
            let (piece, n) = topology::pieces(mask, r);
            assert!((1..=4).contains(&n), "mask {mask:08b}: {n} pieces");
            for (e, &p) in piece.iter().enumerate() {
                let (a, b) = topology::edge_corners(e);
                let crosses = (mask >> a & 1) != (mask >> b & 1);
                assert_eq!(crosses, p != topology::NONE, "mask {mask:08b} edge {e}");
            }
            for k in 0..n as u8 {
                assert!(piece.iter().filter(|&&p| p == k).count() >= 3);
            }
        }
    }
}

#[test]
fn an_unbounded_scene_is_clipped_and_closed() {
    let sdf = Sdf::union(vec![Sdf::sphere(0.5).translate(Vec3::Y), Sdf::plane(Vec3::Y, 0.0)]);
    let c = CompiledSdf::new(&sdf).unwrap();
    let m = mesh(
        &c,
        &MeshOptions {
            resolution: Resolution::Cells(32),
            bounds: None,
        },
        &(),
    )
    .unwrap();
    assert_eq!(m.warnings.len(), 1, "{:?}", m.warnings);
    assert!(check(&m.mesh).is_watertight_manifold());
    assert!(m.mesh.positions.iter().all(|p| m.grid.bounds().contains(*p)));
    let bare = CompiledSdf::new(&Sdf::plane(Vec3::Y, 0.0)).unwrap();
    assert_eq!(
        mesh(&bare, &MeshOptions::default(), &()).unwrap_err(),
        MeshError::Unbounded
    );
    let given = Aabb::new(Vec3::splat(-1.0), Vec3::splat(1.0));
    let m = mesh(
        &bare,
        &MeshOptions {
            resolution: Resolution::Cells(16),
            bounds: Some(given),
        },
        &(),
    )
    .unwrap();
    assert!(m.warnings.is_empty());
    assert!(check(&m.mesh).is_watertight_manifold());
    // The slab y in [-1, 0] of the box, closed half a cell inside it.
    let inner = 2.0 - m.grid.h as f64;
    assert!(
        (m.mesh.volume() - inner * inner * (inner / 2.0)).abs() < 0.02,
        "{}",
        m.mesh.volume()
    );
}

#[test]
fn resolutions_out_of_range_are_refused() {
    let c = CompiledSdf::new(&Sdf::sphere(1.0)).unwrap();
    for n in [0, 4, 7, MAX_CELLS + 1] {
        let o = MeshOptions {
            resolution: Resolution::Cells(n),
            bounds: None,
        };
        assert!(matches!(mesh(&c, &o, &()), Err(MeshError::Resolution(_))), "{n}");
    }
    let o = MeshOptions {
        resolution: Resolution::CellSize(-1.0),
        bounds: None,
    };
    assert!(matches!(mesh(&c, &o, &()), Err(MeshError::Resolution(_))));
    let o = MeshOptions {
        resolution: Resolution::Cells(8),
        bounds: None,
    };
    assert!(check(&mesh(&c, &o, &()).unwrap().mesh).is_watertight_manifold());
}

mod folds;
mod formats;
mod round_trip;

/// The case the face rule exists for: two cells sharing an ambiguous face,
/// whose inside diagonal connects through the far side of both. Paired
/// around the inside corners, each cell joins the face's two pairs into one
/// piece, and the mesh edge between the two vertices would have four
/// triangles; the rule pairs that face around its outside corners instead.
#[test]
fn an_outside_tunnel_on_both_sides_switches_the_face() {
    use glam::IVec3;
    use topology::{face_rule, pieces, Rule};
    let inside = |g: IVec3| {
        let on_face = [IVec3::new(1, 0, 0), IVec3::new(1, 1, 1)];
        let far = [IVec3::new(0, 0, 0), IVec3::new(0, 1, 1), IVec3::new(0, 1, 0)];
        on_face.contains(&g) || far.contains(&g) || far.iter().any(|&f| f + IVec3::new(2, 0, 0) == g)
    };
    let mask_at = |cell: IVec3| (0..8).fold(0u8, |m, k| m | ((inside(cell + topology::corner(k)) as u8) << k));
    let (a, b) = (IVec3::ZERO, IVec3::X);
    let shared = [1, 0]; // face x = 1: side 1 of cell a, side 0 of cell b
    for (cell, f) in [(a, shared[0]), (b, shared[1])] {
        let mask = mask_at(cell);
        assert_eq!(pieces(mask, [Rule::Inside; 6]).1, 1, "joined under the inside rule");
        assert_eq!(face_rule(inside, cell, mask, f), Rule::Outside);
        let mut rules = [Rule::Inside; 6];
        rules[f] = Rule::Outside;
        assert_eq!(pieces(mask, rules).1, 2, "split under the outside rule");
    }
    // One side alone does not switch the face.
    let one_sided = |g: IVec3| inside(g) && g.x < 2;
    assert_eq!(face_rule(one_sided, a, mask_at(a), 1), Rule::Inside);
}
