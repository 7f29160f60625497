//! Scene generators for the figures: N objects, seeded and reproducible.
//!
//! The output is a scene file (JSON text), so a generated scene goes through
//! the same parser as any other. The same family, count and seed give the
//! same bytes on every machine: the generator uses its own small PRNG
//! (SplitMix64) and formats numbers with a fixed precision.
//!
//! `random`, `city` and `blob` are here; the deep families have a file
//! each: `chain.rs` (a left chain of binary smooth unions), `forest.rs`
//! (trees of nested binary smooth unions) and `csg.rs` (random binary CSG
//! trees). `json.rs` writes and drops their deep values without recursion.

mod chain;
mod csg;
mod forest;
mod json;
#[cfg(test)]
mod tests;

use glam::DVec3;
use serde_json::{json, Map, Value};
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
    /// A molecule: N spheres along a random walk folded into a box, each
    /// about a radius from the last, joined as a left chain of N − 1 binary
    /// smooth unions (N − 1 deep).
    Chain,
    /// A forest on a square patch: trees of a trunk and boxes and spheres of
    /// foliage under nested binary smooth unions, joined by a left chain of
    /// binary unions (about N / 6 trees; 200 primitives nest about 40 deep).
    Forest,
    /// CSG parts on a square patch: random binary trees of union, intersect,
    /// subtract and xor, hard and smooth, over mixed primitives with
    /// transforms, about 5 primitives a part, the parts joined by a random
    /// binary tree of unions.
    Csg,
}

impl Family {
    /// Every family, in the order the help lists them.
    pub const ALL: [Family; 6] = [
        Family::Random,
        Family::City,
        Family::Blob,
        Family::Chain,
        Family::Forest,
        Family::Csg,
    ];

    /// The family's name, as the command line spells it.
    pub fn name(self) -> &'static str {
        match self {
            Family::Random => "random",
            Family::City => "city",
            Family::Blob => "blob",
            Family::Chain => "chain",
            Family::Forest => "forest",
            Family::Csg => "csg",
        }
    }
}

impl std::str::FromStr for Family {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Family::ALL.into_iter().find(|f| f.name() == s).ok_or_else(|| {
            let names: Vec<&str> = Family::ALL.iter().map(|f| f.name()).collect();
            format!("unknown family {s:?} ({})", names.join(", "))
        })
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
    /// Uniform in 0..n (n > 0), by a multiply and a shift (Lemire's method, unbiased enough here).
    fn below(&mut self, n: usize) -> usize {
        ((self.next() as u128 * n as u128) >> 64) as usize
    }
    /// True with probability `p`.
    fn chance(&mut self, p: f64) -> bool {
        self.f() < p
    }
    /// A uniformly random unit vector.
    fn unit(&mut self) -> DVec3 {
        let (z, a) = (self.range(-1.0, 1.0), self.range(0.0, 2.0 * PI));
        let s = (1.0 - z * z).sqrt();
        DVec3::new(s * a.cos(), s * a.sin(), z)
    }
    /// A random orientation, written as a scene file's `rotate`.
    fn rotation(&mut self) -> Value {
        json!({"euler": [r4(self.range(0.0, 360.0)), r4(self.range(0.0, 360.0)), r4(self.range(0.0, 360.0))]})
    }
    /// Splits `total` items among `groups` (≥ 1) groups, one each first and
    /// the rest at random, so the sizes average `total / groups`.
    fn sizes(&mut self, total: usize, groups: usize) -> Vec<usize> {
        let mut sizes = vec![1; groups];
        for _ in groups..total {
            let g = self.below(groups);
            sizes[g] += 1;
        }
        sizes
    }
}

/// Rounds to 4 decimals so the JSON is short and identical everywhere.
fn r4(x: f64) -> f64 {
    (x * 1e4).round() / 1e4
}

fn v3(x: f64, y: f64, z: f64) -> Value {
    json!([r4(x), r4(y), r4(z)])
}

fn dv3(p: DVec3) -> Value {
    v3(p.x, p.y, p.z)
}

/// `{key: value}`. The deep families build their nodes by hand: `json!`
/// copies every value it is given, recursively, which for a chain of N
/// would take O(N²) time and N levels of stack.
fn single(key: &str, value: Value) -> Value {
    let mut m = Map::new();
    m.insert(key.to_owned(), value);
    Value::Object(m)
}

/// A hard binary boolean `{op: [l, r]}`.
fn hard(op: &str, l: Value, r: Value) -> Value {
    single(op, Value::Array(vec![l, r]))
}

/// A smooth binary boolean `{op: {"k": k, "children": [l, r]}}`, with
/// `"blend": "cubic"` when `cubic`.
fn smooth(op: &str, k: f64, cubic: bool, l: Value, r: Value) -> Value {
    let mut m = Map::new();
    m.insert("k".into(), json!(r4(k)));
    if cubic {
        m.insert("blend".into(), json!("cubic"));
    }
    m.insert("children".into(), Value::Array(vec![l, r]));
    single(op, Value::Object(m))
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

/// What a family makes: its objects (the ground plane is added after
/// them), the camera, the render settings and the materials.
struct Parts {
    objects: Vec<Value>,
    camera: Value,
    render: Value,
    materials: Value,
}

/// Generates a scene of `count` objects (plus a ground plane) as JSON text.
///
/// A count of 0 is taken as 1. The deep families (`chain`, `forest`) nest
/// as deep as their count asks: the generator refuses no depth, but a
/// loader may (see `scene::MAX_DEPTH`).
pub fn generate(family: Family, count: usize, seed: u64) -> String {
    let scene = scene_value(family, count, seed);
    let mut s = String::new();
    json::write(&scene, &mut s);
    s.push('\n');
    json::drop_flat(scene);
    s
}

/// The scene [`generate`] writes, as a JSON value. Drop a deep one with
/// [`json::drop_flat`]: `Value`'s own destructor recurses once per level.
fn scene_value(family: Family, count: usize, seed: u64) -> Value {
    let mut rng = Rng(seed ^ 0x5EED_0000_0000_0000 ^ (count as u64).wrapping_mul(0x1000_0000_01B3));
    let count = count.max(1);
    let Parts {
        mut objects,
        camera,
        render,
        materials,
    } = match family {
        Family::Random | Family::City | Family::Blob => classic(family, count, &mut rng),
        Family::Chain => chain::chain(count, &mut rng),
        Family::Forest => forest::forest(count, &mut rng),
        Family::Csg => csg::csg(count, &mut rng),
    };
    objects.push(json!({"plane": {"normal": [0, 1, 0], "offset": 0}, "material": "ground"}));
    let mut scene = json!({
        "camera": camera,
        "lights": [
            {"type": "directional", "direction": [0.5, -1.0, 0.4], "color": [1.0, 0.96, 0.9], "intensity": 2.0, "softness": 12},
        ],
        "materials": materials,
        "render": render,
    });
    // Moved in, not copied by `json!` (see `single`).
    scene["root"] = single("union", Value::Array(objects));
    scene
}

/// The first three families: flat unions of N objects.
fn classic(family: Family, count: usize, rng: &mut Rng) -> Parts {
    let mut objects = Vec::with_capacity(count + 1);
    let n = count as f64;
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
        _ => unreachable!("{family:?} is not a classic family"),
    };
    Parts {
        objects,
        camera,
        render,
        materials: materials(),
    }
}
