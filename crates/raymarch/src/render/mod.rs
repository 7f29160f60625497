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
pub use tiles::{BAND, TILE};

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
    /// Measure time by phase (costs six clock reads a block of rays).
    pub timing: bool,
    /// Called with (pixels done, pixels total) after each band of rows.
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

/// Time by phase, in seconds summed over the worker threads, each timed
/// block by block (a block's rays go through each phase together).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct Phases {
    /// Marching primary rays.
    pub primary: f64,
    /// Normals, the material at the hit and the lights that may reach it.
    pub normals: f64,
    /// Soft-shadow rays.
    pub shadows: f64,
    /// Ambient occlusion.
    pub ao: f64,
    /// The BRDF, fog and sky, and writing the film.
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
    counters: Counters,
    phases: Phases,
}

/// Reads the clock between phases when timing is on.
struct Clock(Option<Instant>);

impl Clock {
    fn new(on: bool) -> Clock {
        Clock(on.then(Instant::now))
    }
    /// Adds the time since the last lap to `into`.
    #[inline]
    fn lap(&mut self, into: &mut f64) {
        if let Some(t) = self.0 {
            let now = Instant::now();
            *into += (now - t).as_secs_f64();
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
    /// Each sample's offset in its pixel: a grid of ⌈√n⌉ columns.
    offsets: Vec<(f32, f32)>,
}

/// A band of the film that one render task writes: `BAND` rows (fewer at
/// the bottom) of each layer, `width` pixels a row.
pub(crate) struct BandOut<'f> {
    pub color: &'f mut [Vec3],
    pub depth: &'f mut [f32],
    pub normal: &'f mut [Vec3],
    pub steps: &'f mut [u32],
    pub width: u32,
}

/// The buffers of one block's rays, hits and shading, kept by a render task
/// and reused block after block (a frame allocates them once a task, not
/// once a block).
#[derive(Default)]
pub(crate) struct BandBuffers {
    rays: Vec<Ray>,
    hits: Vec<Hit>,
    centres: Vec<Ray>,
    centre_hits: Vec<Hit>,
    at: Vec<(Vec3, f32)>,
    taps: shade::Taps,
    gradients: Vec<Vec3>,
    surfs: Vec<Option<Surf>>,
    aos: Vec<f32>,
    ao_rays: Vec<usize>,
    ao_at: Vec<(Vec3, Vec3)>,
    ao: Vec<f32>,
    sh: BandShading,
    /// Each ray's radiance.
    radiance: Vec<Vec3>,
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
            offsets: sample_offsets(settings.samples),
        }
    }

    /// Renders the pixels `x0..x1` of rows `y0..y1` (a block of `out`'s
    /// band, whose first row is `y0`) into `out`: the mean radiance of each
    /// pixel's samples, and the AOVs. The block's primary rays are traced
    /// together ([`Marcher::march_all`]), then the hits' normal taps, their
    /// shadow rays and their AO taps, each all together; then each ray is
    /// shaded. Every pixel of the block is written, in all four layers.
    #[allow(clippy::too_many_arguments)]
    pub(crate) fn pixels(
        &self,
        x0: u32,
        x1: u32,
        y0: u32,
        y1: u32,
        aovs: bool,
        st: &mut TileStats,
        b: &mut BandBuffers,
        out: &mut BandOut,
    ) {
        let BandBuffers {
            rays,
            hits,
            centres,
            centre_hits,
            at,
            taps,
            gradients,
            surfs,
            aos,
            ao_rays,
            ao_at,
            ao,
            sh,
            radiance,
        } = b;
        let n = self.settings.samples;
        let (w, h) = (self.settings.width, self.settings.height);
        let mut clock = Clock::new(self.timing);
        rays.clear();
        for j in y0..y1 {
            for i in x0..x1 {
                for &(sx, sy) in &self.offsets {
                    rays.push(self.camera.ray(&self.frame, i as f32 + sx, j as f32 + sy, w, h));
                }
            }
        }
        hits.clear();
        hits.resize(rays.len(), Hit::miss(0));
        if !self.marcher.block_misses(rays, &self.footprint) {
            self.marcher.march_all(rays, &self.footprint, hits, &mut st.counters);
        }
        for hit in hits.iter() {
            st.primary_rays += 1;
            st.primary_steps += hit.steps as u64;
            st.refine_steps += hit.refine as u64;
        }
        // With several samples, the AOVs come from a ray through the
        // pixel's centre, traced apart (not counted as a primary ray).
        centres.clear();
        centre_hits.clear();
        if aovs && n > 1 {
            for j in y0..y1 {
                for i in x0..x1 {
                    centres.push(self.camera.ray(&self.frame, i as f32 + 0.5, j as f32 + 0.5, w, h));
                }
            }
            centre_hits.resize(centres.len(), Hit::miss(0));
            if !self.marcher.block_misses(centres, &self.footprint) {
                self.marcher
                    .march_all(centres, &self.footprint, centre_hits, &mut Counters::default());
            }
        }
        clock.lap(&mut st.phases.primary);
        // Each hit's normal, surface and lights, its AO and its shadow rays,
        // each for the whole block at once (a block of misses has none);
        // then each ray's colour.
        sh.lit.clear();
        sh.shadows.clear();
        surfs.clear();
        if !hits.iter().any(|h| h.hit) {
            surfs.resize_with(rays.len(), || None);
        } else {
            at.clear();
            at.extend(
                (rays.iter().zip(hits.iter()).filter(|(_, hit)| hit.hit))
                    .map(|(ray, hit)| (ray.at(hit.t), self.normal_step(hit))),
            );
            shade::normals(self.sdf, at, taps, gradients, &mut st.counters);
            let mut next = gradients.iter();
            for (ray, hit) in rays.iter().zip(hits.iter()) {
                let gradient = if hit.hit { next.next().copied() } else { None };
                surfs.push(self.surface_lights(ray, hit, gradient, st, sh));
            }
            clock.lap(&mut st.phases.normals);
            aos.clear();
            aos.resize(rays.len(), 1.0);
            if self.settings.ao {
                ao_rays.clear();
                ao_at.clear();
                for (r, ((ray, hit), s)) in rays.iter().zip(hits.iter()).zip(surfs.iter()).enumerate() {
                    if let Some(s) = s {
                        ao_rays.push(r);
                        ao_at.push((ray.at(hit.t), s.n));
                    }
                }
                shade::ambient_occlusions(self.sdf, ao_at, taps, ao, &mut st.counters);
                for (&r, &a) in ao_rays.iter().zip(ao.iter()) {
                    aos[r] = a;
                }
            }
            clock.lap(&mut st.phases.ao);
            shade::soft_shadows(self.sdf, &mut sh.shadows, &mut st.counters);
            clock.lap(&mut st.phases.shadows);
            for s in &sh.shadows {
                st.shadow_rays += 1;
                st.shadow_steps += s.result().1 as u64;
            }
        }
        // Each ray's radiance: the sky where it missed; its lights, the
        // ambient term and emission, through the fog, where it hit.
        radiance.clear();
        radiance.extend(rays.iter().zip(surfs.iter()).enumerate().map(|(r, (ray, s))| {
            let Some(s) = s else { return self.env.sky(ray.dir) };
            let mut direct = Vec3::ZERO;
            for &(l, e, shadow) in &sh.lit[s.lit.clone()] {
                let vis = if shadow == NO_SHADOW {
                    1.0
                } else {
                    sh.shadows[shadow].result().0
                };
                if vis > 0.0 {
                    direct += shade::brdf(&s.m, s.n, -ray.dir, l) * (e * vis);
                }
            }
            self.surface_radiance(direct, hits[r].t, s, aos[r])
        }));
        // The film, row by row: each pixel's mean radiance, and the AOVs of
        // its ray (one sample) or of the ray through its centre.
        let per = n as usize;
        let scale = self.settings.exposure / n as f32;
        let tw = (x1 - x0) as usize;
        let width = out.width as usize;
        let (aov_rays, aov_hits) = if n == 1 {
            (&rays[..], &hits[..])
        } else {
            (&centres[..], &centre_hits[..])
        };
        for j in 0..(y1 - y0) as usize {
            let film = j * width + x0 as usize..j * width + x0 as usize + tw;
            let px = j * tw..(j + 1) * tw;
            let samples = radiance[px.start * per..px.end * per].chunks(per);
            for (c, rad) in out.color[film.clone()].iter_mut().zip(samples) {
                let mut sum = Vec3::ZERO;
                for &r in rad {
                    sum += r;
                }
                *c = sum * scale;
            }
            let (depth, normal, steps) = (
                &mut out.depth[film.clone()],
                &mut out.normal[film.clone()],
                &mut out.steps[film],
            );
            let Some((rays, hits)) = aov_rays.get(px.clone()).zip(aov_hits.get(px.clone())) else {
                depth.fill(f32::INFINITY);
                normal.fill(Vec3::ZERO);
                steps.fill(0);
                continue;
            };
            for (i, (ray, hit)) in rays.iter().zip(hits).enumerate() {
                (depth[i], normal[i], steps[i]) = if !hit.hit {
                    (f32::INFINITY, Vec3::ZERO, hit.steps)
                } else {
                    let nrm = if n == 1 {
                        surfs[px.start + i].as_ref().map_or(Vec3::ZERO, |s| s.n)
                    } else {
                        let mut c = Counters::default();
                        let gradient = shade::normal(self.sdf, ray.at(hit.t), self.normal_step(hit), &mut c);
                        self.surface_at(ray, hit, gradient, &mut c).0
                    };
                    (self.camera.depth(&self.frame, ray, hit.t), nrm, hit.steps)
                };
            }
        }
        clock.lap(&mut st.phases.shading);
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
    /// the rest of the band's).
    fn surface_lights(
        &self,
        ray: &Ray,
        hit: &Hit,
        gradient: Option<Vec3>,
        st: &mut TileStats,
        sh: &mut BandShading,
    ) -> Option<Surf> {
        let gradient = gradient?;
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
        Some(Surf {
            n,
            m,
            lit: first..sh.lit.len(),
        })
    }

    /// Radiance from a primary ray's hit at distance `t` with surface `s`
    /// and AO `ao`, given `direct`, its lights' reflected radiance: plus the
    /// ambient term and emission, through the fog.
    fn surface_radiance(&self, direct: Vec3, t: f32, s: &Surf, ao: f32) -> Vec3 {
        let (n, m) = (s.n, &s.m);
        let ambient =
            self.env.sky(n) * (self.env.ambient * ao * (0.5 + 0.5 * n.y)) * m.color * (1.0 - 0.5 * m.metallic);
        let mut color = direct + ambient + m.emission;
        let fog = shade::fog_transmittance(self.env.fog_density, t);
        if fog < 1.0 {
            color = self.env.fog_color.unwrap_or(self.env.horizon).lerp(color, fog);
        }
        color
    }
}

/// The offsets in its pixel of each of `n` samples: the cell centres of a
/// grid of ⌈√n⌉ columns and as many rows as they need, row by row.
fn sample_offsets(n: u32) -> Vec<(f32, f32)> {
    let cols = (n as f32).sqrt().ceil() as u32;
    let rows = n.div_ceil(cols);
    (0..n)
        .map(|k| {
            let sx = ((k % cols) as f32 + 0.5) / cols as f32;
            let sy = ((k / cols) as f32 + 0.5) / rows as f32;
            (sx, sy)
        })
        .collect()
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
    let mut film = Film::new(0, 0);
    let stats = render_into(stage, sdf, settings, opts, &mut film)?;
    Ok((film, stats))
}

/// Runs `f` on the CPU backend's pool of `threads` threads (0: one a
/// core), the one [`render`] draws with: a cell build
/// ([`crate::CompiledSdf::build_accels`]) or an animation's re-pruning
/// ([`crate::CompiledSdf::set_time`]) inside it keeps to those threads, as
/// `--threads` promises, rather than taking every core.
pub fn on_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R, RenderError> {
    Ok(tiles::pool(threads)?.install(f))
}

/// [`render`] into `film`, which keeps its memory from frame to frame when
/// its size stays the same (a frame loop's film: the bench's, the
/// viewer's). It is resized to the settings' size, and every pixel of its
/// four layers is written. After an error its contents are unspecified.
pub fn render_into<'a>(
    stage: impl Into<Stage<'a>>,
    sdf: &'a CompiledSdf,
    settings: &RenderSettings,
    opts: &RenderOptions,
    film: &mut Film,
) -> Result<RenderStats, RenderError> {
    settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
    let stage = stage.into();
    stage.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
    let start = Instant::now();
    let integrator = Integrator::new(stage, sdf, settings, opts.timing);
    film.resize(settings.width, settings.height);
    let (mut stats, threads) = tiles::render_tiles(&integrator, film, opts)?;
    stats.width = settings.width;
    stats.height = settings.height;
    stats.samples = settings.samples;
    stats.threads = threads;
    stats.accel = sdf.accels.kind.to_string();
    stats.wall_seconds = start.elapsed().as_secs_f64();
    stats.cells = sdf.cells.as_ref().map(|c| c.stats);
    Ok(stats)
}

#[cfg(test)]
pub(crate) mod tests;
