//! Scene generator for the `scene_render` fuzz target: turns the fuzzer's
//! bytes, through [`arbitrary::Unstructured`], into the JSON text of a scene
//! that is valid but extreme: random trees of every primitive, operator and
//! modifier, with numbers drawn from the edges of what the scene format
//! accepts (coordinates up to 1e6, sizes down to 1e-6, angles of 1e6
//! degrees, tiny and huge repetition), unusual cameras (inside an object,
//! nearly along `up`, a million units away) and lights.
//!
//! The generator does not promise validity: some scenes are refused (a
//! round box whose radius is larger than the box, a repeated child wider
//! than its cell...), which exercises the validation too. Those that load
//! are compiled with every accelerator and rendered at 8×8.

use arbitrary::{Result, Unstructured};
use serde_json::{json, Map, Value};

/// The render settings every fuzzed scene gets: 8×8 pixels, few steps.
pub const SIDE: u32 = 8;
/// Most sphere-tracing steps per ray in a fuzzed render.
pub const MAX_STEPS: u32 = 48;

/// Most nodes the generator makes in one scene.
const MAX_NODES: usize = 80;
/// Deepest tree the generator makes: deeper than a file may nest (about
/// 63 nodes), so that the depth limit is reached too.
const MAX_DEPTH: usize = 70;

/// Signed values that are legal coordinates, angles or rates, biased to
/// the extremes.
const SIGNED: &[f64] = &[
    0.0, 1.0, -1.0, 0.5, -0.5, 2.0, -3.0, 1e6, -1e6, 999_999.9, -999_999.9, 1e-30, -1e-30, 1e-6, -1e-6, 1e-7, 123.456,
    1e3, -1e3, 1e5, 0.1, 90.0, 180.0, -180.0, 360.0, 720.0, 1.0000001, 0.9999999, 65504.0, 999_999.94,
];

/// Legal positive sizes, biased to the extremes.
const SIZES: &[f64] = &[
    1e-6, 1.1e-6, 2e-6, 1e-5, 1e-4, 1e-3, 0.01, 0.1, 0.25, 0.5, 0.999, 1.0, 1.5, 2.0, 3.0, 10.0, 100.0, 1e3, 1e4, 1e5,
    5e5, 999_999.0, 1e6,
];

struct Gen<'a, 'b> {
    u: &'a mut Unstructured<'b>,
    nodes: usize,
    materials: Vec<String>,
}

fn num(v: f64) -> Value {
    // Through f32, as the scene reader will see it, written with the fewest
    // digits that read back as that f32 (`0.1`, not `0.10000000149011612`).
    let f = v as f32;
    let short: f64 = format!("{f}").parse().unwrap_or(0.0);
    serde_json::Number::from_f64(short)
        .map(Value::Number)
        .unwrap_or(json!(0))
}

impl Gen<'_, '_> {
    fn signed(&mut self) -> Result<f64> {
        Ok(if self.u.ratio(3, 4)? {
            *self.u.choose(SIGNED)?
        } else {
            let f: f32 = self.u.arbitrary()?;
            if f.is_finite() {
                f.clamp(-1e6, 1e6) as f64
            } else {
                0.0
            }
        })
    }

    fn size(&mut self) -> Result<f64> {
        Ok(if self.u.ratio(3, 4)? {
            *self.u.choose(SIZES)?
        } else {
            let f: f32 = self.u.arbitrary()?;
            if f.is_finite() {
                (f.abs() as f64).clamp(1e-6, 1e6)
            } else {
                1.0
            }
        })
    }

    fn non_negative(&mut self) -> Result<f64> {
        Ok(if self.u.ratio(1, 4)? { 0.0 } else { self.size()? })
    }

    /// A number in [0, 1].
    fn unit(&mut self) -> Result<f64> {
        Ok(match self.u.int_in_range(0u8..=5)? {
            0 => 0.0,
            1 => 1.0,
            2 => 1e-30,
            3 => 0.999_999_9,
            _ => self.u.int_in_range(0u32..=1000)? as f64 / 1000.0,
        })
    }

    fn vec3(&mut self) -> Result<Value> {
        Ok(json!([num(self.signed()?), num(self.signed()?), num(self.signed()?)]))
    }

    fn size3(&mut self) -> Result<Value> {
        Ok(json!([num(self.size()?), num(self.size()?), num(self.size()?)]))
    }

    fn color(&mut self) -> Result<Value> {
        Ok(json!([num(self.unit()?), num(self.unit()?), num(self.unit()?)]))
    }

    /// A direction: usually an axis or a diagonal, sometimes anything.
    fn direction(&mut self) -> Result<Value> {
        const DIRS: &[[f64; 3]] = &[
            [0.0, 1.0, 0.0],
            [0.0, -1.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 0.0, -1.0],
            [1.0, 1.0, 1.0],
            [1e-6, 1.0, 0.0],
            [1e6, 1e-6, 0.0],
            [0.0, 1e-3, 1.0],
        ];
        if self.u.ratio(2, 3)? {
            let d = self.u.choose(DIRS)?;
            Ok(json!([num(d[0]), num(d[1]), num(d[2])]))
        } else {
            self.vec3()
        }
    }

    fn shape(&mut self) -> Result<(&'static str, Value)> {
        let s = self.size()?;
        Ok(match self.u.int_in_range(0u8..=20)? {
            0 => (
                "plane",
                json!({"normal": self.direction()?, "offset": num(self.signed()?)}),
            ),
            1 => ("sphere", json!({"radius": num(s)})),
            2 => ("box", json!({"half_size": self.size3()?})),
            3 => {
                let h = [self.size()?, self.size()?, self.size()?];
                let min = h.iter().cloned().fold(f64::INFINITY, f64::min);
                let r = min * self.unit()?;
                (
                    "round_box",
                    json!({"half_size": [num(h[0]), num(h[1]), num(h[2])], "radius": num(r)}),
                )
            }
            4 => {
                let h = [self.size()?, self.size()?, self.size()?];
                let min = h.iter().cloned().fold(f64::INFINITY, f64::min);
                let t = (min * self.unit()?).max(min * 1e-3);
                (
                    "box_frame",
                    json!({"half_size": [num(h[0]), num(h[1]), num(h[2])], "thickness": num(t)}),
                )
            }
            5 => ("torus", json!({"major": num(s), "minor": num(self.size()?)})),
            6 => {
                let angle = *self.u.choose(&[1e-6, 0.5, 45.0, 90.0, 179.999, 180.0])?;
                (
                    "capped_torus",
                    json!({"major": num(s), "minor": num(self.size()?), "angle": num(angle)}),
                )
            }
            7 => (
                "link",
                json!({"half_length": num(self.non_negative()?), "major": num(s), "minor": num(self.size()?)}),
            ),
            8 => ("cylinder", json!({"radius": num(s), "half_height": num(self.size()?)})),
            9 => ("infinite_cylinder", json!({"radius": num(s)})),
            10 => (
                "capsule",
                json!({"a": self.vec3()?, "b": self.vec3()?, "radius": num(s)}),
            ),
            11 => {
                let (b, t) = (self.non_negative()?, self.non_negative()?);
                let t = if b + t == 0.0 { 1.0 } else { t };
                (
                    "capped_cone",
                    json!({"half_height": num(s), "bottom_radius": num(b), "top_radius": num(t)}),
                )
            }
            12 => {
                let (b, t) = (self.size()?, self.size()?);
                let h = (b - t).abs() * 1.01 + self.size()?;
                (
                    "round_cone",
                    json!({"bottom_radius": num(b), "top_radius": num(t), "height": num(h)}),
                )
            }
            13 => ("pyramid", json!({"base": num(s), "height": num(self.size()?)})),
            14 => ("octahedron", json!({"size": num(s)})),
            15 => ("hex_prism", json!({"radius": num(s), "half_length": num(self.size()?)})),
            16 => (
                "tri_prism",
                json!({"half_side": num(s), "half_length": num(self.size()?)}),
            ),
            17 => ("ellipsoid", json!({"radii": self.size3()?})),
            18 => (
                "triangle",
                json!({"a": self.vec3()?, "b": self.vec3()?, "c": self.vec3()?}),
            ),
            19 => {
                // A planar quad: a rectangle of sides s and t in a random axis plane.
                let t = self.size()?;
                let o = [self.signed()?, self.signed()?, self.signed()?];
                let ax = self.u.int_in_range(0usize..=2)?;
                let p = |du: f64, dv: f64| {
                    let mut v = o;
                    v[ax] += du;
                    v[(ax + 1) % 3] += dv;
                    json!([num(v[0]), num(v[1]), num(v[2])])
                };
                (
                    "quad",
                    json!({"a": p(0.0, 0.0), "b": p(s, 0.0), "c": p(s, t), "d": p(0.0, t)}),
                )
            }
            _ => {
                let cut = s * (2.0 * self.unit()? - 1.0) * 0.999;
                ("cut_sphere", json!({"radius": num(s), "cut": num(cut)}))
            }
        })
    }

    fn children(&mut self, depth: usize) -> Result<Value> {
        let n = self.u.int_in_range(1usize..=4)?;
        let mut out = Vec::with_capacity(n);
        for _ in 0..n {
            out.push(self.node(depth + 1)?);
        }
        Ok(Value::Array(out))
    }

    fn node(&mut self, depth: usize) -> Result<Value> {
        self.nodes += 1;
        let leaf = depth >= MAX_DEPTH || self.nodes >= MAX_NODES || self.u.is_empty();
        let mut m = Map::new();
        let op = if leaf { 0 } else { self.u.int_in_range(0u8..=12)? };
        match op {
            0 => {
                let (k, v) = self.shape()?;
                m.insert(k.into(), v);
            }
            1..=4 => {
                let key = ["union", "intersect", "subtract", "xor"][op as usize - 1];
                m.insert(key.into(), self.children(depth)?);
            }
            5..=7 => {
                let key = ["smooth_union", "smooth_intersect", "smooth_subtract"][op as usize - 5];
                let blend = if self.u.arbitrary()? { "quadratic" } else { "cubic" };
                let k = self.non_negative()?;
                let children = self.children(depth)?;
                m.insert(key.into(), json!({"k": num(k), "blend": blend, "children": children}));
            }
            8 => {
                let size = json!([
                    num(self.non_negative()?),
                    num(self.non_negative()?),
                    num(self.non_negative()?)
                ]);
                m.insert("elongate".into(), json!({"size": size, "child": self.node(depth + 1)?}));
            }
            9 => {
                let axes = *self.u.choose(&["x", "y", "z", "xy", "xz", "yz", "xyz"])?;
                m.insert("mirror".into(), json!({"axes": axes, "child": self.node(depth + 1)?}));
            }
            10 => {
                // Spacing wide enough for the child often enough: a size per axis, some 0.
                let mut spacing = [0.0; 3];
                for s in &mut spacing {
                    if self.u.ratio(2, 3)? {
                        *s = self.size()?;
                    }
                }
                if spacing.iter().all(|&s| s == 0.0) {
                    spacing[1] = 4.0;
                }
                let mut r = json!({"spacing": [num(spacing[0]), num(spacing[1]), num(spacing[2])]});
                if self.u.arbitrary()? {
                    let c = |g: &mut Self| -> Result<u32> {
                        Ok(*g.u.choose(&[1u32, 2, 3, 7, 100, 1000, 1_000_000, 4_000_000_000])?)
                    };
                    r["count"] = json!([c(self)?, c(self)?, c(self)?]);
                }
                r["child"] = self.node(depth + 1)?;
                m.insert("repeat".into(), r);
            }
            _ => {
                let key = if op == 11 { "twist" } else { "bend" };
                let rate = self.signed()?;
                m.insert(key.into(), json!({"rate": num(rate), "child": self.node(depth + 1)?}));
            }
        }
        // Modifiers.
        if self.u.ratio(1, 3)? {
            m.insert("translate".into(), self.vec3()?);
        }
        if self.u.ratio(1, 4)? {
            let r = match self.u.int_in_range(0u8..=2)? {
                0 => json!({"axis": self.direction()?, "degrees": num(self.signed()?)}),
                1 => json!({"euler": self.vec3()?}),
                _ => {
                    json!({"quaternion": [num(self.signed()?), num(self.signed()?), num(self.signed()?), num(self.signed()?)]})
                }
            };
            m.insert("rotate".into(), r);
        }
        if self.u.ratio(1, 5)? {
            let s = if self.u.arbitrary()? {
                num(self.size()?)
            } else {
                self.size3()?
            };
            m.insert("scale".into(), s);
        }
        if self.u.ratio(1, 6)? {
            m.insert("round".into(), num(self.non_negative()?));
        }
        if self.u.ratio(1, 8)? {
            m.insert("onion".into(), num(self.non_negative()?));
        }
        if !self.materials.is_empty() && self.u.ratio(1, 4)? {
            let name = self.u.choose(&self.materials)?.clone();
            m.insert("material".into(), json!(name));
        }
        Ok(Value::Object(m))
    }

    fn camera(&mut self) -> Result<Value> {
        let up = if self.u.ratio(1, 4)? {
            self.direction()?
        } else {
            json!([0, 1, 0])
        };
        let (position, look_at) = match self.u.int_in_range(0u8..=6)? {
            0 => (json!([0, 1, -5]), json!([0, 0, 0])),
            // Inside whatever sits at the origin.
            1 => (json!([0, 0, 0]), json!([0, 0, 1])),
            2 => (json!([1e-6, 0, 0]), json!([0, 1e-3, 0])),
            // Almost straight down the up vector.
            3 => (json!([0, 5, 0.001]), json!([0, 0, 0])),
            4 => (json!([1e6, 1e6, -1e6]), json!([0, 0, 0])),
            5 => (json!([0, 0, -1e6]), json!([0, 0, 1e6])),
            _ => (self.vec3()?, self.vec3()?),
        };
        let mut c = json!({"position": position, "look_at": look_at, "up": up});
        if self.u.arbitrary()? {
            c["projection"] = json!("orthographic");
            c["height"] = num(self.size()?);
        } else {
            c["fov_y"] = num(*self.u.choose(&[1e-6, 0.01, 40.0, 90.0, 179.9])?);
        }
        Ok(c)
    }

    fn light(&mut self) -> Result<Value> {
        let mut l = if self.u.arbitrary()? {
            json!({"type": "directional", "direction": self.direction()?})
        } else {
            json!({"type": "point", "position": self.vec3()?})
        };
        l["color"] = self.color()?;
        l["intensity"] = num(*self.u.choose(&[0.0, 1.0, 1e-30, 1e6])?);
        l["softness"] = num(self.size()?);
        Ok(l)
    }

    fn scene(&mut self) -> Result<Value> {
        let mut materials = Map::new();
        for name in ["a", "b", "default"] {
            if self.u.ratio(1, 2)? {
                let m = json!({
                    "color": self.color()?,
                    "roughness": num(self.unit()?),
                    "metallic": num(self.unit()?),
                    "emission": [num(self.unit()? * 1e6), 0, num(self.unit()?)],
                });
                materials.insert(name.into(), m);
                if name != "default" {
                    self.materials.push(name.into());
                }
            }
        }
        let camera = self.camera()?;
        let mut lights = Vec::new();
        for _ in 0..self.u.int_in_range(0u8..=3)? {
            lights.push(self.light()?);
        }
        let accel = *self.u.choose(&["naive", "bvh", "kdtree"])?;
        let render = json!({
            "width": SIDE,
            "height": SIDE,
            "samples": self.u.int_in_range(1u32..=2)?,
            "max_steps": self.u.int_in_range(1u32..=MAX_STEPS)?,
            "max_distance": num(*self.u.choose(&[1e-6, 1.0, 100.0, 1e6])?),
            "shadows": self.u.arbitrary::<bool>()?,
            "ao": self.u.arbitrary::<bool>()?,
            "over_relaxation": num(*self.u.choose(&[1.0, 1.5, 1.999_999])?),
            "hit_scale": num(*self.u.choose(&[1e-6, 1.0, 1e3])?),
            "exposure": num(*self.u.choose(&[1e-6, 1.0, 1e6])?),
            "accel": accel,
        });
        let env = json!({
            "ambient": num(self.unit()?),
            "fog_density": num(*self.u.choose(&[0.0, 1e-6, 1.0, 1e6])?),
        });
        let root = self.node(0)?;
        Ok(json!({
            "camera": camera,
            "lights": lights,
            "materials": materials,
            "environment": env,
            "render": render,
            "root": root,
        }))
    }
}

/// The JSON text of a scene made from the fuzzer's bytes.
pub fn scene_json(u: &mut Unstructured) -> Result<String> {
    let mut g = Gen {
        u,
        nodes: 0,
        materials: Vec::new(),
    };
    let v = g.scene()?;
    Ok(serde_json::to_string(&v).expect("a JSON value serializes"))
}
