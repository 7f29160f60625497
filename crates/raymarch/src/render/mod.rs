//! The CPU renderer: sphere tracing, shading, and the film with its AOVs.
//!
//! [`render`] cuts the image into tiles, renders them on a rayon pool, and
//! returns the [`Film`] and the [`RenderStats`]. The picture is identical,
//! bit for bit, for every thread count: each pixel depends only on itself.

pub mod camera;
pub mod film;
pub mod frames;
pub mod light;
pub mod march;
pub mod settings;
pub mod shade;
mod tiles;

pub use camera::{Camera, CameraFrame, Projection, Ray};
pub use film::Film;
pub use light::{Environment, Light};
pub use march::{Footprint, Hit, Marcher};
pub use settings::RenderSettings;

use crate::accel::Counters;
use crate::field::CompiledSdf;
pub use crate::material::Material;
use glam::Vec3;
use serde::Serialize;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

/// How to run a render (not part of the picture).
#[derive(Clone, Copy, Default)]
pub struct RenderOptions<'a> {
    /// Worker threads; 0 uses every core.
    pub threads: usize,
    /// Fill the depth, normal and step AOVs (from the pixel-centre ray).
    pub aovs: bool,
    /// Measure time by phase (costs a few clock reads per sample).
    pub timing: bool,
    /// Called with (pixels done, pixels total) after each tile.
    pub progress: Option<&'a (dyn Fn(u64, u64) + Sync)>,
    /// Set to stop the render; it then returns [`RenderError::Cancelled`].
    pub cancel: Option<&'a AtomicBool>,
}

/// Why a render did not finish.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// A setting is out of range.
    #[error("render.{0}: {1}")]
    Settings(&'static str, String),
    /// The camera is invalid.
    #[error("camera.{0}: {1}")]
    Camera(&'static str, String),
    /// The cancel flag was set.
    #[error("the render was cancelled")]
    Cancelled,
    /// The thread pool could not start.
    #[error("cannot start {0} render threads: {1}")]
    Threads(usize, String),
}

/// Time by phase, in seconds summed over the worker threads (what runs for
/// a whole band of rays at once, the march, the normals' taps, the shadow
/// rays and AO, is timed band by band; the rest per ray, sampled: one
/// primary ray in eight is timed and counted eight times).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Phases {
    /// Marching primary rays.
    pub primary: f64,
    /// Normals and the material at the hit.
    pub normals: f64,
    /// Soft-shadow rays.
    pub shadows: f64,
    /// Ambient occlusion.
    pub ao: f64,
    /// The BRDF, fog, sky and tone mapping.
    pub shading: f64,
}

impl std::ops::AddAssign for Phases {
    fn add_assign(&mut self, o: Phases) {
        self.primary += o.primary;
        self.normals += o.normals;
        self.shadows += o.shadows;
        self.ao += o.ao;
        self.shading += o.shading;
    }
}

/// What a render did.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct RenderStats {
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel.
    pub samples: u32,
    /// Worker threads used.
    pub threads: usize,
    /// Accelerator used.
    pub accel: String,
    /// Primary rays traced.
    pub primary_rays: u64,
    /// Shadow rays traced.
    pub shadow_rays: u64,
    /// Primary rays that hit a surface.
    pub hits: u64,
    /// Sphere-tracing steps of primary rays.
    pub primary_steps: u64,
    /// Steps of shadow rays.
    pub shadow_steps: u64,
    /// Distance evaluations that refined primary hits onto the surface
    /// (beside `primary_steps`; see [`Marcher::refine`]).
    pub refine_steps: u64,
    /// Primitive distance evaluations, all phases.
    pub evals: u64,
    /// Accelerator nodes visited, all phases.
    pub visits: u64,
    /// Time by phase (thread-seconds; zero unless timing was requested).
    pub phases: Phases,
    /// Wall-clock time of the render, in seconds.
    pub wall_seconds: f64,
    /// The pruning phase, with `--accel cells`: the build's wall time (done
    /// before the render, and again for every frame of an animation), its
    /// cells, programs and bytes.
    pub cells: Option<crate::field::cells::CellStats>,
}

impl RenderStats {
    pub(crate) fn add_tile(&mut self, t: &TileStats) {
        self.primary_rays += t.primary_rays;
        self.shadow_rays += t.shadow_rays;
        self.hits += t.hits;
        self.primary_steps += t.primary_steps;
        self.shadow_steps += t.shadow_steps;
        self.refine_steps += t.refine_steps;
        self.evals += t.counters.evals;
        self.visits += t.counters.visits;
        self.phases += t.phases;
    }
}

#[derive(Default)]
pub(crate) struct TileStats {
    primary_rays: u64,
    shadow_rays: u64,
    hits: u64,
    primary_steps: u64,
    shadow_steps: u64,
    refine_steps: u64,
    /// Primary rays shaded so far (the clock samples by this number).
    shaded: u64,
    counters: Counters,
    phases: Phases,
}

/// With timing on, one primary ray in this many is timed phase by phase and
/// counted this many times: reading the clock six times a ray cost about a
/// tenth of a small scene's frame, and one ray in eight still 2.8 % of the
/// common scene's (the first column of every other row of a tile now).
const TIMED_EVERY: u64 = 32;

/// Reads the clock between phases when timing is on and this ray is sampled.
struct Clock(Option<Instant>);

impl Clock {
    fn new(on: bool, ray: u64) -> Clock {
        Clock((on && ray.is_multiple_of(TIMED_EVERY)).then(Instant::now))
    }
    #[inline]
    fn lap(&mut self, into: &mut f64) {
        if let Some(t) = self.0 {
            let now = Instant::now();
            *into += (now - t).as_secs_f64() * TIMED_EVERY as f64;
            self.0 = Some(now);
        }
    }
}

/// What the renderer reads of a scene besides its compiled SDF: the camera,
/// the lights and the environment. A loaded [`crate::scene::Scene`] gives
/// one (`&scene` converts), so `render` never needs the scene description.
#[derive(Clone, Copy, Debug)]
pub struct Stage<'a> {
    /// The camera.
    pub camera: &'a Camera,
    /// The lights.
    pub lights: &'a [Light],
    /// Sky, ambient light and fog.
    pub environment: &'a Environment,
}

/// Per-render constants shared by every pixel.
pub(crate) struct Integrator<'a> {
    sdf: &'a CompiledSdf,
    camera: Camera,
    frame: CameraFrame,
    lights: &'a [Light],
    env: Environment,
    settings: RenderSettings,
    footprint: Footprint,
    marcher: Marcher<'a>,
    timing: bool,
}

/// A pixel's result: colour and, from the centre ray, the AOVs.
pub(crate) struct PixelOut {
    pub color: Vec3,
    pub depth: f32,
    pub normal: Vec3,
    pub steps: u32,
}

impl<'a> Integrator<'a> {
    fn new(stage: Stage<'a>, sdf: &'a CompiledSdf, settings: &RenderSettings, timing: bool) -> Integrator<'a> {
        let (angle, size) = stage.camera.pixel_footprint(settings.height);
        Integrator {
            sdf,
            camera: *stage.camera,
            frame: stage.camera.frame(),
            lights: stage.lights,
            env: *stage.environment,
            settings: *settings,
            footprint: Footprint {
                angle: angle * settings.hit_scale,
                size: size * settings.hit_scale,
            },
            marcher: Marcher {
                refine: settings.refine,
                ..Marcher::new(sdf, settings.max_steps, settings.max_distance, settings.over_relaxation)
            },
            timing,
        }
    }

    /// Renders the pixels `x0..x1` of rows `y0..y1` (a band of a tile) into
    /// `px`, row by row: the mean radiance of each pixel's samples, and the
    /// AOVs. The band's primary rays are traced together
    /// ([`Marcher::march_all`]), then the hits' normal taps, their shadow
    /// rays and their AO taps, each all together; then each ray is shaded.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn pixels(
        &self,
        x0: u32,
        x1: u32,
        y0: u32,
        y1: u32,
        aovs: bool,
        st: &mut TileStats,
        px: &mut Vec<PixelOut>,
    ) {
        let n = self.settings.samples;
        let cols = (n as f32).sqrt().ceil() as u32;
        let rows = n.div_ceil(cols);
        let (w, h) = (self.settings.width, self.settings.height);
        let npx = ((x1 - x0) * (y1 - y0)) as usize;
        let mut rays = Vec::with_capacity(npx * n as usize);
        for j in y0..y1 {
            for i in x0..x1 {
                for k in 0..n {
                    let sx = ((k % cols) as f32 + 0.5) / cols as f32;
                    let sy = ((k / cols) as f32 + 0.5) / rows as f32;
                    rays.push(self.camera.ray(&self.frame, i as f32 + sx, j as f32 + sy, w, h));
                }
            }
        }
        let mut hits = vec![Hit::miss(0); rays.len()];
        let start = self.timing.then(Instant::now);
        self.marcher
            .march_all(&rays, &self.footprint, &mut hits, &mut st.counters);
        if let Some(t) = start {
            st.phases.primary += t.elapsed().as_secs_f64();
        }
        for hit in &hits {
            st.primary_rays += 1;
            st.primary_steps += hit.steps as u64;
            st.refine_steps += hit.refine as u64;
        }
        // With several samples, the AOVs come from a ray through the
        // pixel's centre, traced apart (not counted as a primary ray).
        let centres: Vec<(Ray, Hit)> = if aovs && n > 1 {
            let mut rays = Vec::with_capacity(npx);
            for j in y0..y1 {
                for i in x0..x1 {
                    rays.push(self.camera.ray(&self.frame, i as f32 + 0.5, j as f32 + 0.5, w, h));
                }
            }
            let mut hits = vec![Hit::miss(0); rays.len()];
            self.marcher
                .march_all(&rays, &self.footprint, &mut hits, &mut Counters::default());
            rays.into_iter().zip(hits).collect()
        } else {
            Vec::new()
        };
        // Each hit's normal, surface and lights, its AO and its shadow rays,
        // each for the whole band at once; then each ray's colour.
        let base = st.shaded;
        st.shaded += rays.len() as u64;
        let mut sh = BandShading::default();
        let start = self.timing.then(Instant::now);
        let at: Vec<(Vec3, f32)> = (rays.iter().zip(&hits).filter(|(_, hit)| hit.hit))
            .map(|(ray, hit)| (ray.at(hit.t), self.normal_step(hit)))
            .collect();
        let mut gradients = shade::normals(self.sdf, &at, &mut st.counters).into_iter();
        if let Some(t) = start {
            st.phases.normals += t.elapsed().as_secs_f64();
        }
        let surfs: Vec<Option<Surf>> = (rays.iter().zip(&hits).enumerate())
            .map(|(r, (ray, hit))| {
                let gradient = hit.hit.then(|| gradients.next()).flatten();
                self.surface_lights(ray, hit, gradient, base + r as u64, st, &mut sh)
            })
            .collect();
        let start = self.timing.then(Instant::now);
        let mut aos = vec![1.0; rays.len()];
        if self.settings.ao {
            let (lit, at): (Vec<usize>, Vec<(Vec3, Vec3)>) = (rays.iter().zip(&hits).zip(&surfs).enumerate())
                .filter_map(|(r, ((ray, hit), s))| s.as_ref().map(|s| (r, (ray.at(hit.t), s.n))))
                .unzip();
            for (r, ao) in lit
                .into_iter()
                .zip(shade::ambient_occlusions(self.sdf, &at, &mut st.counters))
            {
                aos[r] = ao;
            }
        }
        if let Some(t) = start {
            st.phases.ao += t.elapsed().as_secs_f64();
        }
        let start = self.timing.then(Instant::now);
        shade::soft_shadows(self.sdf, &mut sh.shadows, &mut st.counters);
        if let Some(t) = start {
            st.phases.shadows += t.elapsed().as_secs_f64();
        }
        for s in &sh.shadows {
            st.shadow_rays += 1;
            st.shadow_steps += s.result().1 as u64;
        }
        let per = n as usize;
        for (x, (rays, hits)) in rays.chunks(per).zip(hits.chunks(per)).enumerate() {
            let mut sum = Vec3::ZERO;
            let mut out = PixelOut {
                color: Vec3::ZERO,
                depth: f32::INFINITY,
                normal: Vec3::ZERO,
                steps: 0,
            };
            for (k, (ray, &hit)) in rays.iter().zip(hits).enumerate() {
                let r = x * per + k;
                sum += self.radiance(ray, hit, &surfs[r], aos[r], &sh, base + r as u64, st);
                if k == 0 && n == 1 {
                    self.fill_aov(&mut out, ray, hit, surfs[r].as_ref().map(|s| s.n));
                }
            }
            if let Some((ray, hit)) = centres.get(x) {
                let mut c = Counters::default();
                let nrm = hit.hit.then(|| {
                    let gradient = shade::normal(self.sdf, ray.at(hit.t), self.normal_step(hit), &mut c);
                    self.surface_at(ray, hit, gradient, &mut c).0
                });
                self.fill_aov(&mut out, ray, *hit, nrm);
            }
            out.color = sum * (self.settings.exposure / n as f32);
            px.push(out);
        }
    }

    fn fill_aov(&self, out: &mut PixelOut, ray: &Ray, hit: Hit, nrm: Option<Vec3>) {
        out.steps = hit.steps;
        if hit.hit {
            out.depth = self.camera.depth(&self.frame, ray, hit.t);
            out.normal = nrm.unwrap_or(Vec3::ZERO);
        }
    }

    /// The tetrahedron normal's step at a hit: half its footprint.
    fn normal_step(&self, hit: &Hit) -> f32 {
        (0.5 * self.footprint.at(hit.t)).max(1e-4)
    }

    /// The shading normal and the material at a hit: the tetrahedron normal
    /// of the field (`gradient`), replaced or blended by smooth meshes' interpolated
    /// normals where they make the surface ([`crate::material::Surface`]).
    fn surface_at(&self, ray: &Ray, hit: &Hit, gradient: Vec3, c: &mut Counters) -> (Vec3, Material) {
        let s = self.sdf.surface_sample(ray.at(hit.t), c);
        (s.shading_normal(gradient), s.material)
    }

    /// The shading normal and material at a primary ray's hit (none for a
    /// miss: no `gradient`, the hit's tetrahedron normal), and the lights
    /// that may reach it, appended to `sh.lit`; with shadows, each one's
    /// shadow ray is appended to `sh.shadows` (traced later, together with
    /// the rest of the band's). `i` numbers the ray for the clock.
    fn surface_lights(
        &self,
        ray: &Ray,
        hit: &Hit,
        gradient: Option<Vec3>,
        i: u64,
        st: &mut TileStats,
        sh: &mut BandShading,
    ) -> Option<Surf> {
        let gradient = gradient?;
        let mut clock = Clock::new(self.timing, i);
        st.hits += 1;
        let p = ray.at(hit.t);
        let eps = self.footprint.at(hit.t);
        let (n, m) = self.surface_at(ray, hit, gradient, &mut st.counters);
        let origin = p + n * (2.0 * eps).max(2e-3);
        let first = sh.lit.len();
        for light in self.lights {
            let (l, dist, radiance, k) = light.incident(p);
            if n.dot(l) <= 0.0 || radiance.max_element() <= 0.0 {
                continue;
            }
            let mut shadow = NO_SHADOW;
            if self.settings.shadows {
                let sray = Ray { origin, dir: l };
                let max_t = self.marcher.shadow_end(&sray, dist);
                shadow = sh.shadows.len();
                sh.shadows
                    .push(shade::Shadow::new(origin, l, 0.0, max_t, k, self.settings.max_steps));
            }
            sh.lit.push((l, radiance, shadow));
        }
        clock.lap(&mut st.phases.normals);
        Some(Surf {
            n,
            m,
            lit: first..sh.lit.len(),
        })
    }

    /// Radiance along one primary ray that the march stopped at `hit`, with
    /// its surface and lights from [`Integrator::surface_lights`] and its
    /// shadow rays traced. `i` numbers the ray for the clock.
    #[allow(clippy::too_many_arguments)]
    fn radiance(
        &self,
        ray: &Ray,
        hit: Hit,
        surf: &Option<Surf>,
        ao: f32,
        sh: &BandShading,
        i: u64,
        st: &mut TileStats,
    ) -> Vec3 {
        let mut clock = Clock::new(self.timing, i);
        let Some(Surf { n, m, lit: ref lights }) = *surf else {
            let sky = self.env.sky(ray.dir);
            clock.lap(&mut st.phases.shading);
            return sky;
        };
        let mut direct = Vec3::ZERO;
        let mut lit = [(Vec3::ZERO, Vec3::ZERO); 8];
        let mut nlit = 0;
        for &(l, radiance, shadow) in &sh.lit[lights.clone()] {
            let vis = if shadow == NO_SHADOW {
                1.0
            } else {
                sh.shadows[shadow].result().0
            };
            if vis > 0.0 {
                if nlit < lit.len() {
                    lit[nlit] = (l, radiance * vis);
                    nlit += 1;
                } else {
                    direct += shade::brdf(&m, n, -ray.dir, l) * radiance * vis;
                }
            }
        }

        for &(l, e) in &lit[..nlit] {
            direct += shade::brdf(&m, n, -ray.dir, l) * e;
        }
        let ambient =
            self.env.sky(n) * (self.env.ambient * ao * (0.5 + 0.5 * n.y)) * m.color * (1.0 - 0.5 * m.metallic);
        let mut color = direct + ambient + m.emission;
        let fog = shade::fog_transmittance(self.env.fog_density, hit.t);
        if fog < 1.0 {
            color = self.env.fog_color.unwrap_or(self.env.horizon).lerp(color, fog);
        }
        clock.lap(&mut st.phases.shading);
        color
    }
}

/// A light that may reach a hit: its direction, its radiance there, and
/// its shadow ray in [`BandShading::shadows`] (or [`NO_SHADOW`]).
type LitBy = (Vec3, Vec3, usize);

/// "This light casts no shadow ray" (shadows are off).
const NO_SHADOW: usize = usize::MAX;

/// The lights and shadow rays of one band's hits.
#[derive(Default)]
struct BandShading {
    lit: Vec<LitBy>,
    shadows: Vec<shade::Shadow>,
}

/// A primary hit's shading normal, material and lights (a range of
/// [`BandShading::lit`]).
struct Surf {
    n: Vec3,
    m: Material,
    lit: std::ops::Range<usize>,
}

/// Renders the scene compiled as `sdf`, seen and lit as `stage` says (a
/// `&Scene` will do), with `settings`.
pub fn render<'a>(
    stage: impl Into<Stage<'a>>,
    sdf: &'a CompiledSdf,
    settings: &RenderSettings,
    opts: &RenderOptions,
) -> Result<(Film, RenderStats), RenderError> {
    settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
    let stage = stage.into();
    stage.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
    let start = Instant::now();
    let integrator = Integrator::new(stage, sdf, settings, opts.timing);
    let (film, mut stats, threads) = tiles::render_tiles(&integrator, settings.width, settings.height, opts)?;
    stats.width = settings.width;
    stats.height = settings.height;
    stats.samples = settings.samples;
    stats.threads = threads;
    stats.accel = sdf.accels.kind.to_string();
    stats.wall_seconds = start.elapsed().as_secs_f64();
    stats.cells = sdf.cells.as_ref().map(|c| c.stats);
    Ok((film, stats))
}

#[cfg(test)]
pub(crate) mod tests;
