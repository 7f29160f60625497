//! Scene generators for the figures: N objects, seeded and reproducible.
//!
//! The output is a scene file (JSON text), so a generated scene goes through
//! the same parser as any other. The same family, count and seed give the
//! same bytes on every machine: the generator uses its own small PRNG
//! (SplitMix64) and formats numbers with a fixed precision.

use serde_json::{json, Value};
use std::f64::consts::PI;

/// A family of generated scenes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Family {
    /// Random spheres and boxes in a fixed 8 × 8 × 8 volume; sizes shrink as
    /// N^(-1/3) so the filled fraction stays at 10 %.
    Random,
    /// A city: boxes and cylinders of random heights on a square grid.
    City,
    /// A blob of smooth-unioned spheres.
    Blob,
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "random" => Ok(Family::Random),
            "city" => Ok(Family::City),
            "blob" => Ok(Family::Blob),
            _ => Err(format!("unknown family {s:?} (random, city, blob)")),
        }
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014): small, fast, and fixed forever.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    fn f(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
}

/// Rounds to 4 decimals so the JSON is short and identical everywhere.
fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn v3(x: f64, y: f64, z: f64) -> Value {
    json!([r4(x), r4(y), r4(z)])
}

const PALETTE: [&str; 5] = ["coral", "amber", "jade", "sky", "violet"];

fn materials() -> Value {
    json!({
        "ground": {"color": [0.5, 0.5, 0.48], "roughness": 0.9},
        "coral": {"color": [0.85, 0.3, 0.22], "roughness": 0.45},
        "amber": {"color": [0.9, 0.6, 0.15], "roughness": 0.35},
        "jade": {"color": [0.2, 0.65, 0.45], "roughness": 0.3},
        "sky": {"color": [0.25, 0.5, 0.85], "roughness": 0.4},
        "violet": {"color": [0.55, 0.35, 0.8], "roughness": 0.5}
    })
}

/// Generates a scene of `count` objects (plus a ground plane) as JSON text.
pub fn generate(family: Family, count: usize, seed: u64) -> String {
    let mut rng = Rng(seed ^ 0x5EED_0000_0000_0000 ^ (count as u64).wrapping_mul(0x1000_0000_01B3));
    let mut objects = Vec::with_capacity(count + 1);
    let n = count.max(1) as f64;
    let (camera, render) = match family {
        Family::Random => {
            // Half spheres, half boxes; each object has volume 0.1 · 512 / N.
            let side = 8.0;
            let vol = 0.1 * side * side * side / n;
            let r = (3.0 * vol / (4.0 * PI)).cbrt();
            let half = 0.5 * vol.cbrt();
            for i in 0..count {
                let c = v3(rng.range(-4.0, 4.0), rng.range(0.0, 8.0), rng.range(-4.0, 4.0));
                let mat = PALETTE[i % PALETTE.len()];
                let s = rng.range(0.6, 1.4);
                if i % 2 == 0 {
                    objects.push(json!({"sphere": {"radius": r4(r * s)}, "translate": c, "material": mat}));
                } else {
                    let h = half * s;
                    let rot = json!({"euler": [r4(rng.range(0.0, 90.0)), r4(rng.range(0.0, 90.0)), 0.0]});
                    objects.push(json!({"box": {"half_size": [r4(h), r4(h), r4(h)]}, "translate": c, "rotate": rot, "material": mat}));
                }
            }
            (
                json!({"position": [9.5, 9.0, -13.0], "look_at": [0, 3.6, 0], "fov_y": 42}),
                json!({"max_distance": 60}),
            )
        }
        Family::City => {
            let cells = n.sqrt().ceil() as usize;
            let pitch = 1.0;
            let off = 0.5 * (cells as f64 - 1.0) * pitch;
            for i in 0..count {
                let (gx, gz) = ((i % cells) as f64 * pitch - off, (i / cells) as f64 * pitch - off);
                let h = 0.3 + 2.5 * rng.f().powi(3);
                let mat = PALETTE[i % PALETTE.len()];
                if rng.f() < 0.75 {
                    let (wx, wz) = (rng.range(0.25, 0.42), rng.range(0.25, 0.42));
                    objects.push(json!({"box": {"half_size": [r4(wx), r4(0.5 * h), r4(wz)]}, "translate": v3(gx, 0.5 * h, gz), "material": mat}));
                } else {
                    let rad = rng.range(0.2, 0.4);
                    objects.push(json!({"cylinder": {"radius": r4(rad), "half_height": r4(0.5 * h)}, "translate": v3(gx, 0.5 * h, gz), "material": mat}));
                }
            }
            let e = off + 1.0;
            (
                json!({"position": [0.9 * e, 0.55 * e + 3.0, -1.1 * e], "look_at": [0, 0, 0], "fov_y": 45}),
                json!({"max_distance": 8.0 * e + 20.0}),
            )
        }
        Family::Blob => {
            // Spheres in a ball whose volume grows with N; blended with k ∝ radius.
            let r = 0.25;
            let ball = 1.2 * r * n.cbrt();
            let mut spheres = Vec::with_capacity(count);
            for i in 0..count {
                let (u, v, w) = (rng.f(), rng.f(), rng.f());
                let (theta, phi, rho) = (2.0 * PI * u, (2.0 * v - 1.0).acos(), ball * w.cbrt());
                let c = v3(
                    rho * phi.sin() * theta.cos(),
                    ball + r + rho * phi.cos(),
                    rho * phi.sin() * theta.sin(),
                );
                spheres.push(json!({"sphere": {"radius": r4(r * rng.range(0.7, 1.3))}, "translate": c, "material": PALETTE[i % PALETTE.len()]}));
            }
            objects.push(json!({"smooth_union": {"k": r4(0.3 * r), "children": spheres}}));
            let e = ball + r;
            (
                json!({"position": [0.0, 1.3 * e, -3.4 * e], "look_at": [0, e, 0], "fov_y": 40}),
                json!({"max_distance": 10.0 * e + 10.0}),
            )
        }
    };
    objects.push(json!({"plane": {"normal": [0, 1, 0], "offset": 0}, "material": "ground"}));
    let scene = json!({
        "camera": camera,
        "lights": [
            {"type": "directional", "direction": [0.5, -1.0, 0.4], "color": [1.0, 0.96, 0.9], "intensity": 2.0, "softness": 12},
        ],
        "materials": materials(),
        "render": render,
        "root": {"union": objects}
    });
    let mut s = serde_json::to_string(&scene).expect("generated scene serializes");
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_bytes_other_seed_other_bytes() {
        for f in [Family::Random, Family::City, Family::Blob] {
            let a = generate(f, 200, 7);
            assert_eq!(a, generate(f, 200, 7), "{f:?}");
            assert_ne!(a, generate(f, 200, 8), "{f:?}");
        }
    }

    #[test]
    fn generated_scenes_parse_with_the_requested_count() {
        for f in [Family::Random, Family::City, Family::Blob] {
            for n in [1, 10, 1000] {
                let scene = crate::scene::parse(&generate(f, n, 1)).unwrap_or_else(|e| panic!("{f:?} {n}: {e}"));
                let sdf = scene.compile(crate::accel::AccelKind::Naive);
                let prims = sdf.nodes.iter().filter(|x| crate::op::is_leaf(x.op)).count();
                assert_eq!(prims, n + 1, "{f:?} {n}: objects plus the ground");
            }
        }
    }

    #[test]
    fn random_family_keeps_the_filled_fraction() {
        // Sum of object volumes stays ≈ 10 % of the 512-unit volume for any N.
        for n in [10, 1000] {
            let scene = crate::scene::parse(&generate(Family::Random, n, 3)).unwrap();
            let sdf = scene.compile(crate::accel::AccelKind::Naive);
            let vol: f64 = sdf
                .nodes
                .iter()
                .map(|x| match x.op {
                    crate::op::SPHERE => 4.0 / 3.0 * PI * (x.params[0] as f64).powi(3),
                    crate::op::BOX => 8.0 * (x.params[0] * x.params[1] * x.params[2]) as f64,
                    _ => 0.0,
                })
                .sum();
            let frac = vol / 512.0;
            assert!((0.07..0.15).contains(&frac), "N={n}: filled fraction {frac}");
        }
    }
}
