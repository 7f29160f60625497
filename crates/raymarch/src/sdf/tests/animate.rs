//! Animated transforms: keyframe interpolation against the formula computed
//! here, spin and bob, loop and clamp, the swept boxes, and `set_time`.
//! Tolerances: 1e-4 on unit-sized positions and distances.

use crate::accel::AccelKind;
use crate::accel::Counters;
use crate::scene::parse;
use crate::sdf::animate::{Bob, Keyframe, Spin};
use crate::sdf::{Animation, Sdf, Transform};
use glam::{Quat, Vec3, Vec3Swizzles};

const CAMERA: &str = r#""camera": {"position": [0, 1, -4], "look_at": [0, 0, 0]}"#;

fn scene(root: &str) -> String {
    format!("{{{CAMERA}, \"root\": {root}}}")
}

fn dist(sdf: &crate::field::CompiledSdf, p: Vec3) -> f32 {
    sdf.distance(p, &mut Counters::default())
}

/// A sphere of radius 0.5 keyframed through three positions.
const KEYED: &str = r#"{"sphere": {"radius": 0.5}, "animate": {"keyframes": [
    {"time": 0, "translate": [0, 0, 0]},
    {"time": 2, "translate": [4, 2, 0]},
    {"time": 3, "translate": [4, 2, -3]}
]}}"#;

#[test]
fn keyframed_position_is_the_linear_interpolation() {
    let s = parse(&scene(KEYED)).unwrap();
    let mut sdf = s.compile(AccelKind::Bvh);
    let keys = [
        (0.0, Vec3::ZERO),
        (2.0, Vec3::new(4.0, 2.0, 0.0)),
        (3.0, Vec3::new(4.0, 2.0, -3.0)),
    ];
    let expected = |t: f32| -> Vec3 {
        let t = t.clamp(0.0, 3.0);
        let i = if t < 2.0 { 0 } else { 1 };
        let ((t0, p0), (t1, p1)) = (keys[i], keys[i + 1]);
        p0 + (p1 - p0) * ((t - t0) / (t1 - t0))
    };
    for &t in &[-1.0, 0.0, 0.25, 1.0, 1.9, 2.0, 2.5, 3.0, 7.0] {
        sdf.set_time(t);
        let c = expected(t);
        // The centre is 0.5 inside, and a point 1 away is 0.5 outside.
        assert!((dist(&sdf, c) + 0.5).abs() < 1e-4, "t = {t}: centre {c}");
        assert!((dist(&sdf, c + Vec3::Y) - 0.5).abs() < 1e-4, "t = {t}");
        let n = &sdf.nodes[sdf.animated[0].0 as usize];
        let got = Vec3::new(n.params[4], n.params[5], n.params[6]);
        assert!(
            got.abs_diff_eq(c, 1e-5),
            "t = {t}: node translation {got}, expected {c}"
        );
    }
}

#[test]
fn looped_keyframes_repeat_their_range() {
    let looped = KEYED.replace(r#""keyframes""#, r#""loop": true, "keyframes""#);
    let s = parse(&scene(&looped)).unwrap();
    let mut sdf = s.compile(AccelKind::Naive);
    sdf.set_time(4.0); // 4 = 1 (mod 3): halfway to the second key.
    assert!((dist(&sdf, Vec3::new(2.0, 1.0, 0.0)) + 0.5).abs() < 1e-4);
    sdf.set_time(-2.0); // -2 = 1 (mod 3) as well.
    assert!((dist(&sdf, Vec3::new(2.0, 1.0, 0.0)) + 0.5).abs() < 1e-4);
}

#[test]
fn keyframed_rotation_is_the_slerp() {
    let root = r#"{"box": {"half_size": [1, 0.1, 0.1]}, "animate": {"keyframes": [
        {"time": 0, "rotate": {"axis": [0, 0, 1], "degrees": 0}},
        {"time": 1, "rotate": {"axis": [0, 0, 1], "degrees": 90}}
    ]}}"#;
    let s = parse(&scene(root)).unwrap();
    let Sdf::Animate(a, _) = &s.root else {
        panic!("not animated: {:?}", s.root)
    };
    let q1 = Quat::from_rotation_z(std::f32::consts::FRAC_PI_2);
    for &t in &[0.0f32, 0.3, 0.5, 1.0] {
        let q = a.at(t).rotation;
        let want = Quat::IDENTITY.slerp(q1, t);
        assert!(
            q.abs_diff_eq(want, 1e-5) || q.abs_diff_eq(-want, 1e-5),
            "t = {t}: {q} vs {want}"
        );
        // The box's long end is at angle 90°·t.
        let mut sdf = s.compile(AccelKind::Naive);
        sdf.set_time(t);
        let ang = t * std::f32::consts::FRAC_PI_2;
        let end = Vec3::new(ang.cos(), ang.sin(), 0.0);
        assert!(dist(&sdf, end).abs() < 1e-4, "t = {t}");
    }
}

#[test]
fn spin_and_bob_follow_their_formulas() {
    let root = r#"{"box": {"half_size": [1, 0.1, 0.1]}, "translate": [0, 1, 0],
        "animate": {"spin": {"axis": [0, 1, 0], "period": 4}, "bob": {"axis": [0, 2, 0], "amplitude": 0.5, "period": 2}}}"#;
    let s = parse(&scene(root)).unwrap();
    let mut sdf = s.compile(AccelKind::Naive);
    for &t in &[0.0f32, 0.5, 1.0, 1.7, 3.0] {
        sdf.set_time(t);
        let y = 1.0 + 0.5 * (t / 2.0 * std::f32::consts::TAU).sin();
        let ang = t / 4.0 * std::f32::consts::TAU;
        // Rotating +X about +Y by `ang` gives (cos, 0, -sin).
        let end = Vec3::new(ang.cos(), y, -ang.sin());
        assert!(dist(&sdf, end).abs() < 1e-4, "t = {t}: {}", dist(&sdf, end));
    }
}

/// Points on the surface of a unit-ish box in local space.
fn surface_points() -> Vec<Vec3> {
    let mut v = Vec::new();
    for i in 0..5 {
        for j in 0..5 {
            let (a, b) = (i as f32 / 2.0 - 1.0, j as f32 / 2.0 - 1.0);
            for face in [Vec3::X, Vec3::Y, Vec3::Z] {
                let (u, w) = (face.yzx(), face.zxy());
                for s in [-1.0, 1.0] {
                    v.push((face * s + u * a + w * b) * Vec3::new(0.6, 0.3, 0.2));
                }
            }
        }
    }
    v
}

#[test]
fn swept_bounds_hold_the_surface_at_every_sampled_time() {
    let h = Vec3::new(0.6, 0.3, 0.2);
    let key = |time, p: [f32; 3], deg: f32, s: f32| Keyframe {
        time,
        translation: Some(Vec3::from_array(p)),
        rotation: Some(Quat::from_axis_angle(
            Vec3::new(1.0, 2.0, 0.5).normalize(),
            deg.to_radians(),
        )),
        scale: Some(Vec3::new(s, 1.0, 1.0 + s)),
    };
    let cases = [
        Animation {
            keys: vec![
                key(0.0, [0.0, 0.0, 0.0], 0.0, 1.0),
                key(1.0, [3.0, 1.0, 0.0], 120.0, 2.0),
                key(2.5, [-1.0, 0.0, 2.0], 300.0, 0.5),
            ],
            ..Animation::still(Transform::default())
        },
        Animation {
            spin: Some(Spin {
                axis: Vec3::new(0.0, 1.0, 1.0).normalize(),
                period: 1.3,
                phase: 0.2,
            }),
            bob: Some(Bob {
                axis: Vec3::X,
                amplitude: 0.7,
                period: 0.9,
                phase: 0.0,
            }),
            ..Animation::still(Transform::translate(Vec3::new(1.0, 2.0, 3.0)))
        },
        Animation {
            keys: vec![
                Keyframe {
                    rotation: None,
                    ..key(0.0, [0.0, 0.0, 0.0], 0.0, 1.0)
                },
                Keyframe {
                    rotation: None,
                    ..key(2.0, [0.0, 3.0, 0.0], 0.0, 3.0)
                },
            ],
            looped: true,
            bob: Some(Bob {
                axis: Vec3::Z,
                amplitude: 0.3,
                period: 0.7,
                phase: 0.5,
            }),
            ..Animation::still(Transform::rotate(Quat::from_rotation_y(0.7)))
        },
    ];
    for (n, a) in cases.into_iter().enumerate() {
        let sdf = crate::field::CompiledSdf::new(&Sdf::cuboid(h).animate(a.clone())).unwrap();
        let b = sdf.bounds();
        for k in 0..=400 {
            let t = -1.0 + k as f32 * 0.0125;
            let tr = a.at(t);
            for p in surface_points() {
                let w = tr.to_world(p);
                let slack = 1e-4 * (1.0 + w.abs().max_element());
                assert!(
                    (w.cmpge(b.min - slack) & w.cmple(b.max + slack)).all(),
                    "case {n}, t = {t}: {w} outside {b:?}"
                );
            }
        }
    }
}

#[test]
fn set_time_changes_only_transform_parameters() {
    let s = parse(&scene(&format!(
        r#"{{"union": [{KEYED}, {{"plane": {{"normal": [0, 1, 0]}}}}]}}"#
    )))
    .unwrap();
    let mut sdf = s.compile(AccelKind::Bvh);
    let before = sdf.clone();
    sdf.set_time(1.5);
    for (i, (a, b)) in before.nodes.iter().zip(&sdf.nodes).enumerate() {
        assert_eq!(
            (a.bounds_min, a.bounds_max, a.op, a.first, a.count),
            (b.bounds_min, b.bounds_max, b.op, b.first, b.count)
        );
        if sdf.animated.iter().all(|(id, _)| *id as usize != i) {
            assert_eq!(a, b, "node {i} changed");
        }
    }
    assert_ne!(before.nodes, sdf.nodes);
    assert_eq!(before.links, sdf.links);
}

#[test]
fn render_time_in_the_file_poses_the_compiled_scene() {
    let text = scene(KEYED).replacen('{', r#"{"render": {"time": 2},"#, 1);
    let s = parse(&text).unwrap();
    let sdf = s.compile(AccelKind::Naive);
    assert_eq!(sdf.time, 2.0);
    assert!((dist(&sdf, Vec3::new(4.0, 2.0, 0.0)) + 0.5).abs() < 1e-4);
}

fn error_of(root: &str) -> String {
    parse(&scene(root)).unwrap_err().to_string()
}

#[test]
fn bad_animations_are_refused_with_path_and_position() {
    let cases = [
        (
            r#"{"sphere": {"radius": 1}, "animate": {"keyframes": [{"time": 1, "translate": [0, 0, 0]}, {"time": 1, "translate": [1, 0, 0]}]}}"#,
            "root.animate.keyframes[1].time: keyframe times must increase",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"keyframes": []}}"#,
            "root.animate.keyframes: must have at least one keyframe",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {}}"#,
            "root.animate: give at least one of",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"keyframes": [{"time": 0, "translate": [0, 0, 0]}, {"time": 1}]}}"#,
            "root.animate.keyframes[1]: keyframe 0 sets `translate`",
        ),
        (
            r#"{"sphere": {"radius": 1}, "translate": [1, 0, 0], "animate": {"keyframes": [{"time": 0, "translate": [0, 0, 0]}]}}"#,
            "root.translate: `translate` is also keyframed",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"spin": {"axis": [0, 0, 0], "period": 1}}}"#,
            "root.animate.spin.axis: must not be the zero vector",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"spin": {"axis": [0, 1, 0], "period": 0}}}"#,
            "root.animate.spin.period: must be > 0",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"bob": {"axis": [0, 1, 0], "amplitude": -1, "period": 1}}}"#,
            "root.animate.bob.amplitude: must be >= 0",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"keyframes": [{"time": 0, "scale": 0}]}}"#,
            "root.animate.keyframes[0].scale: must be > 0",
        ),
        (
            r#"{"sphere": {"radius": 1}, "animate": {"wobble": 1}}"#,
            "unknown field `wobble`",
        ),
    ];
    for (root, want) in cases {
        let e = error_of(root);
        assert!(e.starts_with("line "), "no position in {e:?}");
        assert!(e.contains(want), "{root}\n  gave {e:?}\n  expected {want:?}");
    }
}

#[test]
fn programmatic_nan_times_are_refused_by_the_compiler() {
    let a = Animation {
        keys: vec![Keyframe {
            time: f32::NAN,
            translation: Some(Vec3::ZERO),
            rotation: None,
            scale: None,
        }],
        ..Animation::still(Transform::default())
    };
    let e = crate::field::CompiledSdf::new(&Sdf::sphere(1.0).animate(a)).unwrap_err();
    assert!(e.to_string().contains("animate.keyframes[0].time"), "{e}");
}
