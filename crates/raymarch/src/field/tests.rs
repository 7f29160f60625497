//! The cells against the full program: random trees of every operator, the
//! reference scenes, and animation re-pruning.

use super::cells::{Cells, Lookup};
use super::CompiledSdf;
use crate::accel::testing::{config, random_scene, Rng};
use crate::accel::{AccelKind, Counters};
use crate::compile::CompileLimits;
use crate::material::Material;
use crate::sdf::shape::{Capsule, Shape};
use crate::sdf::{Blend, Sdf};
use glam::Vec3;
use proptest::prelude::*;

/// A random leaf: a primitive under a random transform.
fn leaf(r: &mut Rng, spread: f32) -> Sdf {
    let s = match r.below(5) {
        0 => Sdf::sphere(r.range(0.2, 0.8)),
        1 => Sdf::cuboid(Vec3::new(r.range(0.1, 0.6), r.range(0.1, 0.6), r.range(0.1, 0.6))),
        2 => Sdf::torus(r.range(0.3, 0.6), r.range(0.05, 0.2)),
        3 => Sdf::cylinder(r.range(0.1, 0.4), r.range(0.2, 0.6)),
        _ => Sdf::Shape(Shape::Capsule(Capsule {
            a: Vec3::ZERO,
            b: Vec3::new(r.range(-0.5, 0.5), r.range(-0.5, 0.5), r.range(-0.5, 0.5)),
            radius: r.range(0.05, 0.3),
        })),
    };
    placed(r, s, spread)
}

/// `s` under a random translation within `spread`, and at times a rotation or a scale.
fn placed(r: &mut Rng, s: Sdf, spread: f32) -> Sdf {
    let s = s.translate(spread * r.in_ball());
    if r.chance(0.3) {
        s.rotate(r.rotation())
    } else if r.chance(0.2) {
        s.scale(Vec3::splat(r.range(0.5, 2.0)))
    } else {
        s
    }
}

fn blend(r: &mut Rng) -> Blend {
    if r.chance(0.5) {
        Blend::Quadratic
    } else {
        Blend::Cubic
    }
}

/// Combines a few items with a random operator of every kind the language has.
fn combine(r: &mut Rng, mut kids: Vec<Sdf>) -> Sdf {
    let k = r.range(0.02, 0.3);
    let one = |kids: &mut Vec<Sdf>| kids.pop().unwrap();
    match r.below(16) {
        0..=2 => Sdf::Union(kids),
        3..=5 => Sdf::SmoothUnion {
            k,
            blend: blend(r),
            children: kids,
        },
        6 => Sdf::Intersect(kids),
        7 => Sdf::Subtract(kids),
        8 => Sdf::Xor(kids),
        9 => Sdf::SmoothIntersect {
            k,
            blend: blend(r),
            children: kids,
        },
        10 => Sdf::SmoothSubtract {
            k,
            blend: blend(r),
            children: kids,
        },
        11 => Sdf::Union(kids)
            .round(r.range(0.0, 0.1))
            .material(1 + r.below(3) as u32),
        12 => Sdf::Union(kids).onion(r.range(0.02, 0.1)),
        13 => match r.below(3) {
            0 => Sdf::Elongate(
                Vec3::new(r.range(0.0, 0.3), 0.0, r.range(0.0, 0.3)),
                Box::new(one(&mut kids)),
            ),
            1 => Sdf::Mirror([true, false, r.chance(0.5)], Box::new(one(&mut kids))),
            _ => Sdf::Union(vec![
                one(&mut kids),
                Sdf::Repeat {
                    spacing: Vec3::new(r.range(1.5, 3.0), 0.0, 0.0),
                    count: Some([3, 1, 1]),
                    child: Box::new(Sdf::sphere(r.range(0.2, 0.5)).translate(0.1 * r.in_ball())),
                }
                .translate(r.in_ball()),
            ]),
        },
        14 => {
            if r.chance(0.5) {
                Sdf::Twist(r.range(-0.5, 0.5), Box::new(one(&mut kids)))
            } else {
                Sdf::Bend(r.range(-0.3, 0.3), Box::new(one(&mut kids)))
            }
        }
        _ => Sdf::SmoothUnion {
            k,
            blend: blend(r),
            children: kids,
        }
        .translate(0.2 * r.in_ball()),
    }
}

/// A random tree of `n` leaves: a balanced-ish binary CSG tree when `chain`
/// is false, else a left chain (depth about n).
fn random_tree(seed: u64, n: usize, chain: bool) -> Sdf {
    let mut r = Rng::new(seed);
    let spread = 1.0 + (n as f32).cbrt();
    if chain {
        let mut acc = leaf(&mut r, spread);
        for _ in 1..n {
            let l = leaf(&mut r, spread);
            acc = if r.chance(0.8) {
                Sdf::SmoothUnion {
                    k: r.range(0.02, 0.2),
                    blend: blend(&mut r),
                    children: vec![acc, l],
                }
            } else {
                combine(&mut r, vec![acc, l])
            };
        }
        return acc;
    }
    let mut pool: Vec<Sdf> = (0..n).map(|_| leaf(&mut r, spread)).collect();
    while pool.len() > 1 {
        let take = (2 + r.below(3)).min(pool.len());
        let at = r.below(pool.len() - take + 1);
        let kids: Vec<Sdf> = pool.drain(at..at + take).collect();
        pool.push(combine(&mut r, kids));
    }
    pool.pop().unwrap()
}

fn compile(sdf: &Sdf, kind: AccelKind) -> CompiledSdf {
    let materials = (0..4)
        .map(|i| Material {
            color: Vec3::splat(0.2 * i as f32),
            ..Material::default()
        })
        .collect();
    CompiledSdf::with(sdf, materials, kind, CompileLimits::default()).unwrap()
}

/// Every sampled point of the grid: the cell's program gives the full
/// program's distance and material bit for bit, and an empty cell's bound is
/// below |f| with f's sign (f itself a bound where twist or bend make it one).
fn check_cells(
    naive: &CompiledSdf,
    cells: &CompiledSdf,
    seed: u64,
    points: usize,
) -> Result<(u64, u64), TestCaseError> {
    let g: &Cells = cells.cells.as_deref().unwrap();
    let mut r = Rng::new(seed ^ 0xce11);
    let (mut cn, mut cc) = (Counters::default(), Counters::default());
    let (mut in_programs, mut in_empty) = (0, 0);
    for _ in 0..points {
        let u = Vec3::new(r.unit(), r.unit(), r.unit());
        let p = g.origin + u * g.size;
        let (d, m) = naive.surface(p, &mut cn);
        let (dc, mc) = cells.surface(p, &mut cc);
        prop_assert_eq!(d.to_bits(), dc.to_bits(), "at {:?}: full {} vs cells {}", p, d, dc);
        prop_assert_eq!(m, mc, "material at {:?}", p);
        prop_assert_eq!(cells.surface_sample(p, &mut cc), m, "surface sample at {:?}", p);
        // The finest cells' table (Cells::finest) answers as the levels do.
        let walked = match g.lookup(p) {
            Lookup::Program(code) | Lookup::Empty(_, _, code) => Some(code.as_ptr()),
            Lookup::Outside => None,
        };
        prop_assert_eq!(g.code_at(p).map(<[_]>::as_ptr), walked, "program at {:?}", p);
        match g.lookup(p) {
            Lookup::Empty(b, cell, _) => {
                in_empty += 1;
                prop_assert!(cell.contains(p), "{:?} outside its cell {:?}", p, cell);
                prop_assert!(
                    b.abs() <= d.abs() && (b > 0.0) == (d > 0.0),
                    "bound {} vs f {} at {:?}",
                    b,
                    d,
                    p
                );
            }
            Lookup::Program(_) => in_programs += 1,
            Lookup::Outside => {}
        }
    }
    check_lanes(cells, seed, points / 8)?;
    Ok((in_programs, in_empty))
}

/// Points evaluated together on lanes give what each gives alone, bit for
/// bit: a cell's program at [`LANES`] points anywhere (one to all lanes
/// filled), and [`CompiledSdf::distances`] at clusters of nearby points
/// (most share a cell) mixed with far ones (other cells, outside the grid)
/// in every other batch; the rest are clusters alone, which most often run
/// one program on every point (the call's one-program path).
fn check_lanes(cells: &CompiledSdf, seed: u64, batches: usize) -> Result<(), TestCaseError> {
    use super::lanes::{lane_safe, LANES};
    let g: &Cells = cells.cells.as_deref().unwrap();
    let mut r = Rng::new(seed ^ 0x1a5e);
    let mut c = Counters::default();
    let point = |r: &mut Rng| g.origin + Vec3::new(r.range(-0.1, 1.1), r.range(-0.1, 1.1), r.range(-0.1, 1.1)) * g.size;
    for b in 0..batches {
        let centre = point(&mut r);
        let h = g.size.length() * [1e-4, 1e-2, 0.1][b % 3];
        let ps: Vec<Vec3> = (0..1 + b % (2 * LANES + 3))
            .map(|i| {
                if i % 5 == 4 && b % 2 == 0 {
                    point(&mut r)
                } else {
                    centre + h * r.in_ball()
                }
            })
            .collect();
        let mut out = vec![0.0; ps.len()];
        cells.distances(&ps, &mut out, &mut c);
        for (&p, &d) in ps.iter().zip(&out) {
            let alone = cells.distance(p, &mut c);
            prop_assert_eq!(
                d.to_bits(),
                alone.to_bits(),
                "at {:?}: together {} vs alone {}",
                p,
                d,
                alone
            );
        }
        if let Some(code) = g.code_at(centre) {
            prop_assert!(lane_safe(code), "a cell program runs on lanes");
            let n = 1 + b % LANES;
            let mut out = [0.0; LANES];
            cells.run_lanes(code, &ps[..n.min(ps.len())], &mut out[..n.min(ps.len())], &mut c);
            for (&p, &d) in ps.iter().zip(&out[..n.min(ps.len())]) {
                let alone = cells.run_code::<()>(code, p, &mut c).0;
                prop_assert_eq!(d.to_bits(), alone.to_bits(), "lanes at {:?}: {} vs {}", p, d, alone);
            }
        }
    }
    Ok(())
}

/// A random binary tree of `n` leaves of the operators
/// [`super::interval::bounded`] takes: every boolean and smooth blend of two,
/// rounds and onions, over primitives under transforms, on a plane at times.
fn bounded_tree(seed: u64, n: usize) -> Sdf {
    let mut r = Rng::new(seed);
    let mut pool: Vec<Sdf> = (0..n)
        .map(|_| {
            let s = match r.below(4) {
                0 => Sdf::sphere(r.range(0.2, 0.8)),
                1 => Sdf::cuboid(Vec3::new(r.range(0.1, 0.6), r.range(0.1, 0.6), r.range(0.1, 0.6))),
                2 => Sdf::cylinder(r.range(0.1, 0.4), r.range(0.2, 0.6)),
                _ => Sdf::cuboid(Vec3::splat(r.range(0.2, 0.5))).round(r.range(0.01, 0.1)),
            };
            placed(&mut r, s, 1.5)
        })
        .collect();
    if n > 1 && r.chance(0.3) {
        pool[0] = Sdf::plane(r.in_ball().normalize_or(Vec3::Y), r.range(-1.0, 1.0));
    }
    while pool.len() > 1 {
        let b = pool.pop().unwrap();
        let a = pool.swap_remove(r.below(pool.len()));
        let k = r.range(0.02, 0.3);
        // Mostly the newest subtree first, as a left fold: the value stack
        // of a right-deep tree grows with it, past what is bounded.
        let kids = if r.chance(0.9) { vec![b, a] } else { vec![a, b] };
        pool.push(match r.below(9) {
            0 => Sdf::Union(kids),
            1 => Sdf::SmoothUnion {
                k,
                blend: blend(&mut r),
                children: kids,
            },
            2 => Sdf::Intersect(kids),
            3 => Sdf::Subtract(kids),
            4 => Sdf::Xor(kids),
            5 => Sdf::SmoothIntersect {
                k,
                blend: blend(&mut r),
                children: kids,
            },
            6 => Sdf::SmoothSubtract {
                k,
                blend: blend(&mut r),
                children: kids,
            },
            7 => Sdf::Union(kids).round(r.range(0.0, 0.1)),
            _ => Sdf::Union(kids).onion(r.range(0.02, 0.1)).translate(0.2 * r.in_ball()),
        });
    }
    pool.pop().unwrap()
}

/// Boxes about the scene, thin ones (a ray's stretch) among them: where
/// the program is bounded, its bounds hold its value at points of the box.
fn check_intervals(sdf: &CompiledSdf, seed: u64, boxes: usize) -> Result<(), TestCaseError> {
    let scene = sdf.bounds();
    let around = if scene.is_finite() && !scene.is_empty() {
        scene.inflate(0.2 * scene.extent().max_element())
    } else {
        crate::geom::Aabb::new(Vec3::splat(-5.0), Vec3::splat(5.0))
    };
    let mut r = Rng::new(seed ^ 0x1a7e);
    let mut c = Counters::default();
    for i in 0..boxes {
        let centre = around.min + Vec3::new(r.unit(), r.unit(), r.unit()) * around.extent();
        let reach = around.extent().max_element() * r.range(0.001, 0.3);
        let half = if i % 2 == 0 {
            // A ray's stretch: a segment in a random direction.
            (reach * r.in_ball()).abs()
        } else {
            reach * Vec3::new(r.unit(), r.unit(), r.unit())
        };
        let b = crate::geom::Aabb::new(centre - half, centre + half);
        let iv = sdf.interval(&sdf.program.code, &b);
        prop_assert!(iv.lo <= iv.hi, "{:?} over {:?}", iv, b);
        for _ in 0..24 {
            let p = b.min + Vec3::new(r.unit(), r.unit(), r.unit()) * (b.max - b.min);
            let d = sdf.distance(p, &mut c);
            let tol = 1e-4 * (1.0 + d.abs());
            prop_assert!(
                d >= iv.lo - tol && d <= iv.hi + tol,
                "f = {} outside {:?} at {:?} in {:?}",
                d,
                iv,
                p,
                b
            );
        }
    }
    Ok(())
}

proptest! {
    #![proptest_config(config(24))]

    #[test]
    fn intervals_hold_the_field(seed in any::<u64>(), n in 1usize..17) {
        let sdf = compile(&bounded_tree(seed, n), AccelKind::Naive);
        // Rarely, a right-leaning tree's values outgrow the stack.
        prop_assume!(super::interval::bounded(&sdf, &sdf.program));
        check_intervals(&sdf, seed, 200)?;
    }

    #[test]
    fn pruned_programs_equal_the_full_program(seed in any::<u64>(), n in 2usize..400, chain in any::<bool>()) {
        let sdf = random_tree(seed, n, chain);
        let naive = compile(&sdf, AccelKind::Naive);
        let cells = compile(&sdf, AccelKind::Cells);
        check_cells(&naive, &cells, seed, 400)?;
    }

    #[test]
    fn random_scenes_with_planes_and_repetitions_prune_exactly(seed in any::<u64>(), n in 1usize..300) {
        let sc = random_scene(seed, n);
        let with = |k| CompiledSdf::with(&sc.sdf, sc.materials.clone(), k, CompileLimits::default()).unwrap();
        let (naive, cells) = (with(AccelKind::Naive), with(AccelKind::Cells));
        check_cells(&naive, &cells, seed, 400)?;
    }
}

#[test]
fn a_deep_chain_prunes_to_a_few_primitives_a_cell() {
    let sdf = random_tree(7, 300, true);
    let naive = compile(&sdf, AccelKind::Naive);
    let cells = compile(&sdf, AccelKind::Cells);
    let (programs, empty) = check_cells(&naive, &cells, 7, 4000).unwrap();
    let g = cells.cells.as_ref().unwrap();
    assert!(
        g.full_lanes,
        "a chain of smooth unions runs on lanes outside the grid too"
    );
    let s = g.stats;
    assert!(programs > 0 && empty > 0, "{programs} program samples, {empty} empty");
    assert!(
        s.mean_leaves * 10.0 < s.full_leaves as f64,
        "mean {} leaves a cell against {} in full",
        s.mean_leaves,
        s.full_leaves
    );
}

/// A primitive under a translation alone is one instruction
/// ([`kind::TRANSLATED`]) that gives what its PUSH, LEAF and POP give, bit
/// for bit, alone, on lanes and as a bound over a box, and the primitive's
/// own value at the moved point; a rotated or scaled primitive and a
/// translated union keep their point maps.
#[test]
fn a_translated_primitive_is_one_instruction_with_the_same_bits() {
    use crate::compile::program::{kind, Instr};
    use crate::sdf::shape;
    let t = Vec3::new(0.3, -1.25, 2.0);
    let sdf = Sdf::smooth_union(
        0.1,
        vec![
            Sdf::cuboid(Vec3::new(0.5, 0.25, 0.75)).translate(t),
            Sdf::sphere(0.5).scale(Vec3::new(2.0, 1.0, 0.5)),
            Sdf::torus(0.5, 0.1).rotate(glam::Quat::from_rotation_y(0.7)),
            Sdf::union(vec![Sdf::sphere(0.2), Sdf::sphere(0.3).translate(-t)]).translate(t),
        ],
    );
    let c = compile(&sdf, AccelKind::Naive);
    let code = &c.program.code;
    let count = |k: u32| code.iter().filter(|i| i.kind() == k).count();
    // The box and the inner sphere; the scale, the rotation and the union's
    // translation keep PUSH and POP.
    assert_eq!(
        (count(kind::TRANSLATED), count(kind::PUSH), count(kind::POP)),
        (2, 3, 3),
        "{code:?}"
    );
    let mut r = Rng::new(3);
    let mut n = Counters::default();
    for ins in code.iter().filter(|i| i.kind() == kind::TRANSLATED) {
        let fused = [*ins];
        let apart = [
            Instr::new(kind::PUSH, 0, ins.node),
            Instr::new(kind::LEAF, ins.arg(), ins.node + 1),
            Instr::new(kind::POP, 0, ins.node),
        ];
        let (leaf, k) = (&c.nodes[ins.node as usize + 1], &c.nodes[ins.node as usize].params);
        let offset = Vec3::new(k[4], k[5], k[6]);
        let ps: Vec<Vec3> = (0..8).map(|_| offset + 2.0 * r.in_ball()).collect();
        let (mut one, mut three) = ([0.0; 8], [0.0; 8]);
        c.run_lanes(&fused, &ps, &mut one, &mut n);
        c.run_lanes(&apart, &ps, &mut three, &mut n);
        for (l, &p) in ps.iter().enumerate() {
            let want = shape::eval(leaf.op, &leaf.params, p - offset).to_bits();
            let got = (
                c.run_code::<()>(&fused, p, &mut n).0,
                c.run_code::<()>(&apart, p, &mut n).0,
            );
            assert_eq!((got.0.to_bits(), got.1.to_bits()), (want, want), "alone at {p:?}");
            assert_eq!(
                (one[l].to_bits(), three[l].to_bits()),
                (want, want),
                "on lanes at {p:?}"
            );
        }
        let b = crate::geom::Aabb::new(offset - 0.5, offset + 0.25);
        let (i, j) = (c.interval(&fused, &b), c.interval(&apart, &b));
        assert_eq!(
            (i.lo.to_bits(), i.hi.to_bits()),
            (j.lo.to_bits(), j.hi.to_bits()),
            "{i:?} vs {j:?}"
        );
        assert!(i.lo < 0.0 && i.hi > 0.0, "the box holds the surface: {i:?}");
    }
}

/// A binary smooth union raised to its box is one instruction
/// ([`kind::SMOOTH2_RAISED`]) that gives what its SMOOTH2 and RAISE give,
/// bit for bit, alone, on lanes and as a bound over a box.
#[test]
fn a_raised_smooth_pair_is_one_instruction_with_the_same_bits() {
    use crate::compile::program::{kind, Instr};
    let mut r = Rng::new(5);
    // A left chain: every prefix is a bound, raised to its box.
    let mut chain = Sdf::sphere(0.3);
    for _ in 0..6 {
        chain = Sdf::smooth_union(0.2, vec![chain, Sdf::sphere(r.range(0.2, 0.4)).translate(r.in_ball())]);
    }
    let sdf = Sdf::union(vec![chain, Sdf::cuboid(Vec3::splat(0.2)).translate(Vec3::X * 2.0)]);
    let c = compile(&sdf, AccelKind::Naive);
    let fused = &c.program.code;
    let apart: Vec<Instr> = fused
        .iter()
        .flat_map(|&i| match i.kind() {
            kind::SMOOTH2_RAISED => vec![
                Instr::new(kind::SMOOTH2, i.arg(), i.node),
                Instr::new(kind::RAISE, 0, i.node),
            ],
            _ => vec![i],
        })
        .collect();
    let raised = fused.iter().filter(|i| i.kind() == kind::SMOOTH2_RAISED).count();
    assert_eq!((raised, apart.len() - fused.len()), (6, 6), "{fused:?}");
    let mut n = Counters::default();
    for _ in 0..16 {
        let ps: Vec<Vec3> = (0..8).map(|_| 2.5 * r.in_ball()).collect();
        let (mut one, mut two) = ([0.0; 8], [0.0; 8]);
        c.run_lanes(fused, &ps, &mut one, &mut n);
        c.run_lanes(&apart, &ps, &mut two, &mut n);
        for (l, &p) in ps.iter().enumerate() {
            let want = c.run_code::<()>(&apart, p, &mut n).0.to_bits();
            assert_eq!(c.run_code::<()>(fused, p, &mut n).0.to_bits(), want, "alone at {p:?}");
            assert_eq!((one[l].to_bits(), two[l].to_bits()), (want, want), "on lanes at {p:?}");
        }
        let b = crate::geom::Aabb::new(ps[0], ps[0]).union(crate::geom::Aabb::new(ps[1], ps[1]));
        let (i, j) = (c.interval(fused, &b), c.interval(&apart, &b));
        assert_eq!(
            (i.lo.to_bits(), i.hi.to_bits()),
            (j.lo.to_bits(), j.hi.to_bits()),
            "{i:?} vs {j:?}"
        );
    }
}

/// A split leaves out of its program the raises whose boxes hold it
/// (`Ctx::drop_raises`). Along a chain of binary smooth unions, whose every
/// prefix is raised to its box, the cells keep 0.64 of the raises that
/// programs of their lengths cut from the full one would hold (1.18 without
/// the drops: pruning drops leaves, not raises). Only a raise that compares
/// the scene's point may go: under a translation, the boxes of a union of
/// squashed spheres (bounds, raised) fall in the scene beside the spheres,
/// and a split inside one of them that dropped its raise would answer
/// below the full program on the spheres' side (checked: such a drop fails
/// here, bit for bit).
#[test]
fn splits_drop_the_raises_that_change_nothing() {
    use crate::compile::program::kind;
    let raises = |code: &[crate::compile::program::Instr]| {
        code.iter()
            .filter(|i| matches!(i.kind(), kind::RAISE | kind::SMOOTH2_RAISED))
            .count()
    };
    let chain = random_tree(5, 200, true);
    let cells = compile(&chain, AccelKind::Cells);
    check_cells(&compile(&chain, AccelKind::Naive), &cells, 5, 2000).unwrap();
    let g = cells.cells.as_ref().unwrap();
    let (whole, len) = (raises(&cells.program.code), cells.program.code.len());
    let (mut kept, mut full) = (0, 0);
    for i in 0..g.programs.len() as u32 {
        kept += raises(g.program(i));
        full += whole * g.program(i).len() / len;
    }
    assert!(
        kept * 4 < full * 3,
        "{kept} raises in the cells against {full} in as long full programs"
    );

    let mut r = Rng::new(9);
    for _ in 0..6 {
        let squashed = |r: &mut Rng| Vec3::new(r.range(1.4, 1.8), r.range(1.1, 1.4), r.range(1.1, 1.4));
        let local = Sdf::Union(vec![
            Sdf::sphere(1.0).scale(squashed(&mut r)),
            Sdf::sphere(0.2)
                .scale(squashed(&mut r))
                .translate(Vec3::new(0.0, 0.0, 1.2)),
        ]);
        let sdf = Sdf::Union(vec![
            local.translate(Vec3::new(r.range(0.3, 0.5), r.range(-0.1, 0.1), 0.0)),
            Sdf::sphere(0.2).translate(Vec3::new(-1.8, 0.0, 0.0)),
        ]);
        let seed = r.below(1000) as u64;
        check_cells(
            &compile(&sdf, AccelKind::Naive),
            &compile(&sdf, AccelKind::Cells),
            seed,
            20_000,
        )
        .unwrap();
    }
}

/// A grid of spheres joined row by row as a left chain of binary unions
/// (the form `forest`'s trees take) prunes as well as the same spheres in
/// one n-ary union: the spheres before a near one are tested against every
/// later sphere through the caps, not only against the next. A pairwise
/// test keeps the whole prefix wherever the chain's running minimum falls
/// by less than the cell's size from one sphere to the next. Here, with
/// hard unions, the chain keeps exactly the n-ary union's 1.81 primitives
/// a cell (2.13 with the pairwise test); with one union in four smooth, 2.27
/// (2.90 with the pairwise test).
#[test]
fn a_left_chain_of_unions_prunes_as_an_n_ary_union() {
    let mut r = Rng::new(3);
    let spheres: Vec<Sdf> = (0..256)
        .map(|i| {
            let at = Vec3::new((i % 16) as f32, 0.0, (i / 16) as f32) + 0.2 * r.in_ball();
            Sdf::sphere(r.range(0.25, 0.4)).translate(at)
        })
        .collect();
    let flat = compile(&Sdf::Union(spheres.clone()), AccelKind::Cells);
    let flat = flat.cells.as_ref().unwrap().stats.mean_leaves;
    for smooth in [0.0, 0.25] {
        let chain = spheres
            .iter()
            .cloned()
            .reduce(|a, b| {
                if r.chance(smooth) {
                    Sdf::SmoothUnion {
                        k: 0.05,
                        blend: Blend::Quadratic,
                        children: vec![a, b],
                    }
                } else {
                    Sdf::Union(vec![a, b])
                }
            })
            .unwrap();
        let cells = compile(&chain, AccelKind::Cells);
        check_cells(&compile(&chain, AccelKind::Naive), &cells, 11, 4000).unwrap();
        let mean = cells.cells.as_ref().unwrap().stats.mean_leaves;
        let most = if smooth == 0.0 { flat * (1.0 + 1e-9) } else { 1.3 * flat };
        assert!(
            mean <= most,
            "{}: the chain keeps {mean} primitives a cell, the n-ary union {flat}",
            if smooth == 0.0 { "hard" } else { "one in four smooth" }
        );
    }
}

/// The tracer's steps towards a surface run the programs of the empty cells
/// near it, which are refined while they stay long (`cells::EMPTY_NEAR`):
/// on a forest of binary smooth unions, a point within a cell's diagonal of
/// the surface runs a program about as short as the cells the surface
/// enters, not a coarse cell's (forest:100: 4.5 primitives against 4.4 in
/// the cells with surface; 26.2 before that refinement).
#[test]
fn empty_cells_near_the_surface_keep_short_programs() {
    let text = crate::generate::generate(crate::generate::Family::Forest, 100, 1);
    let sdf = crate::scene::parse(&text).unwrap().compile(AccelKind::Cells);
    let g = sdf.cells.as_deref().unwrap();
    let mut r = Rng::new(5);
    let (mut near, mut sum) = (0usize, 0usize);
    for _ in 0..50_000 {
        let p = g.origin + Vec3::new(r.unit(), r.unit(), r.unit()) * g.size;
        if let Lookup::Empty(b, cell, code) = g.lookup(p) {
            if b > 0.0 && b <= (cell.max - cell.min).length() {
                near += 1;
                sum += super::cells::leaves(code);
            }
        }
    }
    let mean = sum as f64 / near.max(1) as f64;
    assert!(near > 1000, "only {near} samples near the surface");
    assert!(
        mean <= 1.5 * g.stats.mean_leaves,
        "near the surface, empty cells run {mean:.1} primitives against {:.1} in the cells with surface",
        g.stats.mean_leaves
    );
}

/// The grid covers where the surface can be: a long cylinder subtracted
/// from a small union (the common CSG scene of `../shared/peers/`) does not
/// stretch it along the cylinder, whose box is twenty times the surface's
/// (the grid was 24 units deep for a surface 1 deep, its cells 0.38 long).
#[test]
fn a_subtracted_primitive_does_not_stretch_the_grid() {
    let text = r#"{"camera": {"position": [0, 0, 5], "look_at": [0, 0, 0]}, "root": {"subtract": [
        {"union": [
            {"sphere": {"radius": 0.5}, "translate": [-0.6, 0, 0]},
            {"sphere": {"radius": 0.5}, "translate": [0.6, 0, 0]},
            {"box": {"half_size": [0.4, 0.4, 0.4]}}]},
        {"cylinder": {"radius": 0.2, "half_height": 10}, "rotate": {"axis": [1, 0, 0], "degrees": 90}}]}}"#;
    let scene = crate::scene::parse(text).unwrap();
    let naive = scene.compile(AccelKind::Naive);
    let cells = scene.compile(AccelKind::Cells);
    let g = cells.cells.as_deref().unwrap();
    // The root's box (the union's: [-1.1, 1.1] × [-0.5, 0.5]²), with the
    // grid's margin of a tenth of its extent and the little growth.
    let root = cells.bounds();
    let room = root.inflate(0.11 * root.extent().max_element());
    assert!(
        room.contains(g.origin) && room.contains(g.origin + g.size),
        "grid {:?} + {:?} beyond {room:?}",
        g.origin,
        g.size
    );
    check_cells(&naive, &cells, 7, 3000).unwrap();
}

#[test]
fn thousands_of_nodes_and_depth_a_thousand() {
    for (seed, n, chain) in [(1, 3000, false), (2, 400, true)] {
        let sdf = random_tree(seed, n, chain);
        let naive = compile(&sdf, AccelKind::Naive);
        let cells = compile(&sdf, AccelKind::Cells);
        check_cells(&naive, &cells, seed, 2000).unwrap();
    }
}

#[test]
fn animation_prunes_again_every_frame() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes/animated.json");
    let scene = crate::scene::load(std::path::Path::new(path)).unwrap();
    let mut naive = scene.compile(AccelKind::Naive);
    let mut cells = scene.compile(AccelKind::Cells);
    for t in [0.0, 0.7, 1.9, 3.3] {
        naive.set_time(t);
        cells.set_time(t);
        check_cells(&naive, &cells, 11, 2000).unwrap();
    }
}

#[test]
fn every_reference_scene_prunes_exactly() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../../scenes");
    for f in ["showcase.json", "csg.json", "city.json", "blobs.json", "mesh.json"] {
        let scene = crate::scene::load(&std::path::Path::new(dir).join(f)).unwrap();
        let naive = scene.compile(AccelKind::Naive);
        let cells = scene.compile(AccelKind::Cells);
        check_cells(&naive, &cells, 3, 3000).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
}

/// A 10,000-deep chain (binary smooth unions and every other operator)
/// compiles, prunes exactly and renders: nothing recurses on the tree's depth.
#[test]
fn a_ten_thousand_deep_chain_renders() {
    let sdf = random_tree(10, 10_000, true);
    let naive = compile(&sdf, AccelKind::Naive);
    let cells = compile(&sdf, AccelKind::Cells);
    drop(sdf);
    check_cells(&naive, &cells, 10, 300).unwrap();
    let b = cells.bounds();
    let centre = if b.is_finite() { b.center() } else { Vec3::ZERO };
    let camera = crate::render::camera::Camera {
        position: centre + Vec3::new(0.0, 5.0, -60.0),
        look_at: centre,
        ..Default::default()
    };
    let settings = crate::render::settings::RenderSettings {
        width: 32,
        height: 18,
        ..Default::default()
    };
    let stage = crate::render::Stage {
        camera: &camera,
        lights: &[],
        environment: &Default::default(),
    };
    let (film, stats) = crate::render::render(stage, &cells, &settings, &Default::default()).unwrap();
    assert!(stats.hits > 0, "no pixel of the chain hit");
    assert!(film.depth.iter().any(|d| d.is_finite()));
}

#[test]
fn a_union_larger_than_the_grid_limit_runs_its_bvh_everywhere() {
    let mut r = Rng::new(7);
    let n = super::cells::MAX_GRID_LEAVES + 1;
    let spheres: Vec<Sdf> = (0..n)
        .map(|_| Sdf::sphere(r.range(0.05, 0.2)).translate(20.0 * r.in_ball()))
        .collect();
    let sdf = Sdf::Union(spheres);
    let cells = compile(&sdf, AccelKind::Cells);
    let naive = compile(&sdf, AccelKind::Naive);
    let grid = cells.cells.as_ref().expect("cells");
    assert_eq!((grid.levels, grid.stats.full_leaves), (0, n as u64));
    let mut c = Counters::default();
    for _ in 0..2000 {
        let p = 25.0 * r.in_ball();
        assert!(matches!(grid.lookup(p), Lookup::Outside));
        let (a, b) = (cells.surface(p, &mut c), naive.surface(p, &mut c));
        assert_eq!((a.0.to_bits(), a.1), (b.0.to_bits(), b.1), "at {p}");
    }
    // The BVH answered: far fewer evaluations than the naive loop's.
    let (mut cb, mut cn) = (Counters::default(), Counters::default());
    let p = Vec3::new(1.0, 2.0, 3.0);
    cells.distance(p, &mut cb);
    naive.distance(p, &mut cn);
    assert!(cb.evals * 100 < cn.evals, "{} against {}", cb.evals, cn.evals);
}

/// The cells are the same whatever the threads that build them: on one
/// thread (`--threads 1`, [`crate::render::on_threads`]) and on four,
/// the same entries, programs and code, for generated csg and forest
/// scenes (deep trees of every operator).
#[test]
fn the_cells_are_the_same_on_one_thread_and_on_four() {
    use crate::generate::{generate, Family};
    for family in [Family::Csg, Family::Forest] {
        let scene = crate::scene::parse(&generate(family, 200, 3)).unwrap();
        let build = |threads| {
            crate::render::on_threads(threads, || {
                assert_eq!(rayon::current_num_threads(), threads, "the build's pool");
                scene.compile(AccelKind::Cells)
            })
            .unwrap()
        };
        let (one, four) = (build(1), build(4));
        let (a, b) = (one.grid().unwrap(), four.grid().unwrap());
        assert!(a.stats.programs > 1000, "{family:?}: {} programs", a.stats.programs);
        assert_eq!(a.entries, b.entries, "{family:?}");
        assert_eq!(a.programs, b.programs, "{family:?}");
        assert_eq!(a.materials, b.materials, "{family:?}");
        assert_eq!(a.finest, b.finest, "{family:?}");
        assert!(a.code == b.code, "{family:?}: the programs' code");
    }
}
