//! Shading: normals, soft shadows, ambient occlusion, a GGX BRDF, fog and
//! tone mapping.

use super::march::FLIGHT;
use crate::accel::Counters;
use crate::field::CompiledSdf;
use crate::material::Material;
use glam::Vec3;
use std::f32::consts::PI;

/// The tetrahedron technique's four offsets.
const TETRA: [Vec3; 4] = [
    Vec3::new(1.0, -1.0, -1.0),
    Vec3::new(-1.0, -1.0, 1.0),
    Vec3::new(-1.0, 1.0, -1.0),
    Vec3::new(1.0, 1.0, 1.0),
];

/// Surface normal by the tetrahedron technique: four evaluations, taken
/// together (iq, <https://iquilezles.org/articles/normalsSDF/>).
#[inline]
pub fn normal(sdf: &CompiledSdf, p: Vec3, h: f32, c: &mut Counters) -> Vec3 {
    let mut d = [0.0; 4];
    sdf.distances(&TETRA.map(|k| p + k * h), &mut d, c);
    tetra_normal(&d)
}

/// Tap points and their distances: the buffers of [`normals`] and
/// [`ambient_occlusions`], kept by the caller from call to call.
#[derive(Default)]
pub struct Taps {
    points: Vec<Vec3>,
    d: Vec<f32>,
}

impl Taps {
    /// Evaluates `points`, filled by `fill`, together; their distances.
    fn run(&mut self, sdf: &CompiledSdf, c: &mut Counters, fill: impl FnOnce(&mut Vec<Vec3>)) -> &[f32] {
        self.points.clear();
        fill(&mut self.points);
        self.d.clear();
        self.d.resize(self.points.len(), 0.0);
        sdf.distances(&self.points, &mut self.d, c);
        &self.d
    }
}

/// [`normal`] at each `(p, h)` of `at` into `out`, every tap evaluated
/// together.
pub fn normals(sdf: &CompiledSdf, at: &[(Vec3, f32)], taps: &mut Taps, out: &mut Vec<Vec3>, c: &mut Counters) {
    let d = taps.run(sdf, c, |ps| {
        ps.reserve(4 * at.len());
        for &(p, h) in at {
            ps.extend(TETRA.iter().map(|&k| p + k * h));
        }
    });
    out.clear();
    out.extend(d.chunks(4).map(tetra_normal));
}

/// The normal from the four taps' distances.
#[inline]
fn tetra_normal(d: &[f32]) -> Vec3 {
    let n = TETRA.iter().zip(d).fold(Vec3::ZERO, |acc, (&k, &d)| acc + k * d);
    n.try_normalize().unwrap_or(Vec3::Y)
}

/// A soft shadow towards a light along `dir`, from `ro`, up to `max_t`,
/// part-way through its march ([`soft_shadows`] traces it): its result is 1
/// where lit, 0 in full shadow. Uses the improved penumbra estimate of
/// Aaltonen (GDC 2018), as in iq's "soft shadows" article; `k` sets the
/// penumbra's sharpness.
#[derive(Clone, Copy, Debug)]
pub struct Shadow {
    ro: Vec3,
    dir: Vec3,
    max_t: f32,
    k: f32,
    max_steps: u32,
    res: f32,
    ph: f32,
    t: f32,
    steps: u32,
    blocked: bool,
}

impl Shadow {
    /// A shadow ray from `ro` along `dir` between `min_t` and `max_t`.
    pub fn new(ro: Vec3, dir: Vec3, min_t: f32, max_t: f32, k: f32, max_steps: u32) -> Shadow {
        Shadow {
            ro,
            dir,
            max_t,
            k,
            max_steps,
            res: 1.0,
            ph: 1e20,
            t: min_t,
            steps: 0,
            blocked: false,
        }
    }

    /// The point whose distance the ray needs next; none once it is done.
    #[inline]
    pub fn point(&self) -> Option<Vec3> {
        (!self.blocked && self.steps < self.max_steps && self.t < self.max_t).then(|| self.ro + self.dir * self.t)
    }

    /// Takes the distance `h` at [`Shadow::point`].
    // iq calcSoftshadow (improved): y = h^2/(2 ph); d = sqrt(h^2 - y^2); res = min(res, k d / max(0, t - y))
    #[inline]
    pub fn advance(&mut self, h: f32) {
        let t = self.t;
        self.steps += 1;
        if h < 1e-4 * (1.0 + t) {
            self.blocked = true;
            return;
        }
        let y = h * h / (2.0 * self.ph);
        let d = (h * h - y * y).max(0.0).sqrt();
        self.res = self.res.min(self.k * d / (t - y).max(1e-6));
        self.ph = h;
        self.t = t + h.max(1e-3 * (1.0 + t));
    }

    /// The visibility (1 lit, 0 in full shadow) and the steps taken.
    pub fn result(&self) -> (f32, u32) {
        if self.blocked {
            return (0.0, self.steps);
        }
        let r = self.res.clamp(0.0, 1.0);
        (r * r * (3.0 - 2.0 * r), self.steps)
    }
}

/// Traces every shadow ray of `rays` to its end, [`FLIGHT`] at a time:
/// each step evaluates the points of the rays in flight together
/// ([`CompiledSdf::distances`]), and a ray that ends hands its place to the
/// next. Each ray's result is what it gets traced alone (the distances are
/// the same bit for bit).
pub fn soft_shadows(sdf: &CompiledSdf, rays: &mut [Shadow], c: &mut Counters) {
    if rays.is_empty() {
        return;
    }
    let mut lane = [usize::MAX; FLIGHT];
    let mut next = 0;
    loop {
        let mut ps = [Vec3::ZERO; FLIGHT];
        let mut at = [0usize; FLIGHT];
        let mut m = 0;
        for slot in &mut lane {
            if *slot == usize::MAX || rays[*slot].point().is_none() {
                *slot = usize::MAX;
                while next < rays.len() {
                    next += 1;
                    if rays[next - 1].point().is_some() {
                        *slot = next - 1;
                        break;
                    }
                }
            }
            if let Some(p) = rays.get(*slot).and_then(Shadow::point) {
                (ps[m], at[m], m) = (p, *slot, m + 1);
            }
        }
        if m == 0 {
            return;
        }
        let mut h = [0.0; FLIGHT];
        sdf.distances(&ps[..m], &mut h[..m], c);
        for (&r, &h) in at[..m].iter().zip(&h) {
            rays[r].advance(h);
        }
    }
}

/// Ambient occlusion from five taps along the normal at each `(p, n)` of
/// `at`, into `out`, every tap evaluated together
/// (iq, <https://iquilezles.org/articles/nvscene2008/rwwtt.pdf>). 1 is open.
// iq calcAO: h_i = 0.01 + 0.12 i/4; occ += (h_i - d(p + h_i n)) · 0.95^i; 1 - 3 occ
pub fn ambient_occlusions(
    sdf: &CompiledSdf,
    at: &[(Vec3, Vec3)],
    taps: &mut Taps,
    out: &mut Vec<f32>,
    c: &mut Counters,
) {
    let h: [f32; 5] = std::array::from_fn(|i| 0.01 + 0.12 * i as f32 / 4.0);
    let d = taps.run(sdf, c, |ps| {
        ps.reserve(5 * at.len());
        for &(p, n) in at {
            ps.extend(h.iter().map(|&h| p + n * h));
        }
    });
    out.clear();
    out.extend(d.chunks(5).map(|d| {
        let mut occ = 0.0;
        let mut sca = 1.0;
        for (h, d) in h.into_iter().zip(d) {
            occ += (h - d) * sca;
            sca *= 0.95;
        }
        (1.0 - 3.0 * occ).clamp(0.0, 1.0)
    }));
}

/// Reflected radiance for one light: Lambert diffuse plus a GGX specular
/// lobe (Trowbridge–Reitz D, Smith–Schlick G, Schlick F), times π so that a
/// white light of intensity 1 on a white matte surface facing it gives 1.
#[inline]
pub fn brdf(m: &Material, n: Vec3, v: Vec3, l: Vec3) -> Vec3 {
    let nl = n.dot(l);
    if nl <= 0.0 {
        return Vec3::ZERO;
    }
    let h = (v + l).normalize_or_zero();
    let nv = n.dot(v).max(1e-4);
    let nh = n.dot(h).max(0.0);
    let vh = v.dot(h).max(0.0);
    let a = (m.roughness * m.roughness).max(1e-3);
    let a2 = a * a;
    let dd = nh * nh * (a2 - 1.0) + 1.0;
    let d = a2 / (PI * dd * dd);
    let kk = (m.roughness + 1.0).powi(2) / 8.0;
    let g = (nv / (nv * (1.0 - kk) + kk)) * (nl / (nl * (1.0 - kk) + kk));
    let f0 = Vec3::splat(0.04).lerp(m.color, m.metallic);
    let f = f0 + (Vec3::ONE - f0) * (1.0 - vh).powi(5);
    let spec = f * (d * g / (4.0 * nv * nl).max(1e-4));
    let diffuse = (Vec3::ONE - f) * (1.0 - m.metallic) * m.color / PI;
    (diffuse + spec) * (PI * nl)
}

/// Exponential distance fog: the fraction of the surface colour kept at distance `t`.
#[inline]
pub fn fog_transmittance(density: f32, t: f32) -> f32 {
    if density <= 0.0 {
        1.0
    } else {
        (-density * t).exp()
    }
}

/// ACES filmic tone curve (Narkowicz 2015 fit).
#[inline]
pub fn tonemap(x: Vec3) -> Vec3 {
    let (a, b, c, d, e) = (2.51, 0.03, 2.43, 0.59, 0.14);
    ((x * (a * x + b)) / (x * (c * x + d) + e)).clamp(Vec3::ZERO, Vec3::ONE)
}

/// The sRGB transfer function (IEC 61966-2-1), linear [0, 1] to encoded [0, 1].
#[inline]
pub fn srgb_encode(x: f32) -> f32 {
    if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    }
}

/// Linear HDR radiance to an 8-bit sRGB pixel: tone map, encode, quantize.
#[inline]
pub fn to_srgb8(c: Vec3) -> [u8; 3] {
    let t = tonemap(c);
    [t.x, t.y, t.z].map(|v| (srgb_encode(v) * 255.0 + 0.5).clamp(0.0, 255.0) as u8)
}
