//! The device, the pipelines, and running frames: dispatch rounds,
//! timestamps and readback.

use crate::device::{block, Device, Request};
use crate::error::GpuError;
use crate::layout::{self, GpuPixel, Params, StackLimits};
use crate::needs;
use crate::shader::{self, Stacks};
use crate::upload::{Bindings, Buffers, GpuScene, MAX_SCRATCH_SLOTS};
use bytemuck::Zeroable;
use raymarch::field::CompiledSdf;
use raymarch::render::{Film, RenderError, RenderOptions, RenderSettings};
use raymarch::scene::Scene;
use serde::Serialize;
use std::sync::atomic::Ordering;
use std::time::Instant;

/// Steps per invocation and dispatch with [`Stacks::Scratch`] at first;
/// lowered whenever the driver stops a loop early, to half of it or three
/// quarters of the steps the driver allowed (see `stack_scratch.wgsl`).
pub const STEP_BUDGET: i32 = 24000;

/// How to open the device.
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Lowers the device's `max_storage_buffer_binding_size` (and
    /// `max_buffer_size`) to this many bytes, e.g. to test the limit errors.
    pub max_buffer_bytes: Option<u64>,
    /// Prefer a low-power adapter over a discrete GPU.
    pub low_power: bool,
    /// Refuse software drivers (lavapipe, llvmpipe, SwiftShader) with
    /// [`GpuError::SoftwareOnly`], before compiling anything: what
    /// `--backend auto` asks for, since on the same cores the CPU backend is faster.
    pub hardware_only: bool,
    /// Where the evaluator keeps its stacks; by default private arrays on a
    /// GPU and a scratch buffer on a CPU driver (lavapipe, llvmpipe).
    pub stacks: Option<Stacks>,
    /// The sizes of those stacks (see [`StackLimits::default`]).
    pub limits: StackLimits,
}

/// What one GPU render did and how long each part took.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GpuStats {
    /// The adapter ([`GpuRenderer::adapter_info`]).
    pub adapter: String,
    /// Accelerator used by the shader: `naive`, `bvh` or `cells`.
    pub accel: String,
    /// Image width.
    pub width: u32,
    /// Image height.
    pub height: u32,
    /// Samples per pixel.
    pub samples: u32,
    /// Compiling the shader and the pipeline, once, when the renderer was created.
    pub compile_seconds: f64,
    /// Checking the scene and uploading its buffers (wall clock, until the device has them).
    pub upload_seconds: f64,
    /// The frame: from submitting the dispatches to their completion (wall clock, readback excluded).
    pub frame_seconds: f64,
    /// The frame as the device's timestamps measure it, when the adapter has timestamp queries.
    pub gpu_seconds: Option<f64>,
    /// Copying the pixels back and unpacking them into the [`raymarch::render::Film`].
    pub readback_seconds: f64,
    /// Bands of rows the frame was rendered in.
    pub bands: u32,
    /// Dispatches, all bands and rounds together (more than `bands` only
    /// with [`Stacks::Scratch`]).
    pub dispatches: u32,
}

/// The distance and material at one point, as the GPU evaluates them ([`GpuRenderer::probe`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Probe {
    /// The distance (the evaluator of the marching loop).
    pub distance: f32,
    /// The distance from the material evaluator (the same tree, carrying materials).
    pub surface_distance: f32,
    /// The blended base colour.
    pub color: glam::Vec3,
    /// The blended roughness.
    pub roughness: f32,
    /// The blended metalness.
    pub metallic: f32,
}

struct Timestamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    period_ns: f64,
}

/// Most rounds of one band with [`Stacks::Scratch`] before giving up.
const MAX_ROUNDS: u32 = 1 << 20;

/// The GPU renderer: the device and the compiled kernels, created once
/// and used for any number of scenes and frames.
pub struct GpuRenderer {
    pub(crate) device: Device,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    bindings: Bindings,
    pipeline: wgpu::ComputePipeline,
    probe: Option<wgpu::ComputePipeline>,
    /// Steps per dispatch with [`Stacks::Scratch`]; lowered when the driver stops loops early.
    budget: i32,
    compile_seconds: f64,
    timestamps: Option<Timestamps>,
}

/// What the dispatches of one frame took.
#[derive(Default)]
pub(crate) struct Ran {
    wall: f64,
    gpu: Option<f64>,
    dispatches: u32,
}

impl GpuRenderer {
    /// Opens the best adapter (a discrete GPU first, a software driver such
    /// as lavapipe last) and compiles the pipeline.
    pub fn new() -> Result<GpuRenderer, GpuError> {
        GpuRenderer::with_options(&GpuOptions::default())
    }

    /// [`GpuRenderer::new`] with options.
    pub fn with_options(opts: &GpuOptions) -> Result<GpuRenderer, GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        GpuRenderer::with_instance(&instance, opts, None)
    }

    /// Opens an adapter of `instance` that can present to `surface` (when
    /// given) and compiles the pipeline.
    pub(crate) fn with_instance(
        instance: &wgpu::Instance,
        opts: &GpuOptions,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<GpuRenderer, GpuError> {
        let request = Request {
            max_buffer_bytes: opts.max_buffer_bytes,
            low_power: opts.low_power,
            hardware_only: opts.hardware_only,
        };
        let device = Device::open(instance, &request, surface)?;
        let stacks = opts.stacks.unwrap_or(if device.is_software() {
            Stacks::Scratch
        } else {
            Stacks::Private
        });
        let start = Instant::now();
        let src = shader::source(stacks, &opts.limits);
        let state_size = shader::state_size(&src)?;
        let bindings = Bindings::new(&device, stacks, opts.limits, state_size)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raymarch render"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raymarch"),
            bind_group_layouts: &[Some(&bindings.layout)],
            immediate_size: 0,
        });
        let pipeline = device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some("raymarch render"),
            layout: Some(&pipeline_layout),
            module: &module,
            entry_point: Some("main"),
            compilation_options: Default::default(),
            cache: None,
        });
        if let Some(e) = block(scope.pop()) {
            return Err(GpuError::Shader(e.to_string()));
        }
        let compile_seconds = start.elapsed().as_secs_f64();

        use wgpu::BufferUsages as U;
        let timestamps = device.has_timestamps().then(|| Timestamps {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("frame"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: device.buffer("timestamps", 16, U::QUERY_RESOLVE | U::COPY_SRC),
            read: device.buffer("timestamps read", 16, U::MAP_READ | U::COPY_DST),
            period_ns: device.queue.get_timestamp_period() as f64,
        });
        let r = GpuRenderer {
            device,
            module,
            pipeline_layout,
            bindings,
            pipeline,
            probe: None,
            budget: STEP_BUDGET,
            compile_seconds,
            timestamps,
        };
        r.device.take_error()?;
        Ok(r)
    }

    /// The adapter: name, backend and device type, e.g.
    /// `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub fn adapter_info(&self) -> String {
        self.device.adapter_info()
    }

    /// True on a software driver (lavapipe, llvmpipe, SwiftShader): a CPU
    /// pretending to be a GPU, usually slower than the CPU backend.
    pub fn is_software(&self) -> bool {
        self.device.is_software()
    }

    /// The device's limits (the adapter's, lowered by [`GpuOptions`]).
    pub fn limits(&self) -> wgpu::Limits {
        self.device.limits()
    }

    /// Seconds spent compiling the shader and pipeline when the renderer was created.
    pub fn compile_seconds(&self) -> f64 {
        self.compile_seconds
    }

    /// Where the evaluator keeps its stacks on this device.
    pub fn stacks(&self) -> Stacks {
        self.bindings.stacks
    }

    /// The sizes of the evaluator's stacks in the compiled shader.
    pub fn stack_limits(&self) -> StackLimits {
        self.bindings.limits
    }

    /// True when frames are also timed by device timestamps.
    pub fn has_timestamps(&self) -> bool {
        self.timestamps.is_some()
    }

    /// Checks `sdf` against the shader's limits and uploads it with the
    /// camera, lights and `settings`, ready for [`GpuRenderer::render_uploaded`].
    pub fn upload(
        &mut self,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
    ) -> Result<GpuScene, GpuError> {
        GpuScene::upload(&self.device, &self.bindings, scene, sdf, settings)
    }

    /// Updates an uploaded scene for a new camera, settings or time without
    /// uploading it again: the uniform block is recomputed and the node
    /// array rewritten (animated nodes move; boxes, links and accelerators
    /// do not). Returns `false`, changing nothing, when `sdf` or the image
    /// size is not the one uploaded: upload it again then.
    pub fn refresh(
        &mut self,
        s: &mut GpuScene,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
    ) -> Result<bool, GpuError> {
        s.refresh(&self.device, scene, sdf, settings)
    }

    /// Runs `pipeline` over `groups` workgroups until every invocation is
    /// done: one dispatch on a GPU; with [`Stacks::Scratch`], rounds of
    /// `budget` steps until no invocation is left (the budget is lowered, and
    /// the band starts over, if the driver stopped a loop early).
    /// `reset` is written again when the rounds start over (the probe's input).
    fn run(
        &mut self,
        pipeline: &wgpu::ComputePipeline,
        b: &Buffers,
        mut p: Params,
        groups: (u32, u32),
        reset: Option<&[u8]>,
    ) -> Result<Ran, GpuError> {
        let mut ran = Ran {
            gpu: self.timestamps.as_ref().map(|_| 0.0),
            ..Ran::default()
        };
        p.budget = if b.resumable.is_some() { self.budget } else { i32::MAX };
        p.round = 0;
        loop {
            self.device.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&p));
            if let Some(r) = &b.resumable {
                // pending, stopped, fewest steps before a stop, unused.
                self.device
                    .queue
                    .write_buffer(&r.status, 0, bytemuck::cast_slice(&[0u32, 0, u32::MAX, 0]));
            }
            let mut enc = self.device.create_command_encoder(&Default::default());
            {
                let mut pass = enc.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("raymarch"),
                    timestamp_writes: self.timestamps.as_ref().map(|t| wgpu::ComputePassTimestampWrites {
                        query_set: &t.set,
                        beginning_of_pass_write_index: Some(0),
                        end_of_pass_write_index: Some(1),
                    }),
                });
                pass.set_pipeline(pipeline);
                pass.set_bind_group(0, &b.bind_group, &[]);
                pass.dispatch_workgroups(groups.0, groups.1, 1);
            }
            if let Some(t) = &self.timestamps {
                enc.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
                enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 16);
            }
            if let Some(r) = &b.resumable {
                enc.copy_buffer_to_buffer(&r.status, 0, &r.status_read, 0, 16);
            }
            let cmd = enc.finish();
            let start = Instant::now();
            self.device.queue.submit([cmd]);
            self.device.wait()?;
            ran.wall += start.elapsed().as_secs_f64();
            ran.dispatches += 1;
            if let Some(t) = &self.timestamps {
                let v: Vec<u64> = bytemuck::pod_collect_to_vec(&self.device.read_buffer(&t.read, 16)?);
                let g = v[1].saturating_sub(v[0]) as f64 * t.period_ns * 1e-9;
                ran.gpu = ran.gpu.map(|a| a + g);
            }
            let Some(r) = &b.resumable else {
                return Ok(ran);
            };
            let status: Vec<u32> = bytemuck::pod_collect_to_vec(&self.device.read_buffer(&r.status_read, 16)?);
            let (pending, stopped, steps) = (status[0], status[1], status[2]);
            if std::env::var_os("RAYMARCH_GPU_ROUNDS").is_some() {
                eprintln!(
                    "raymarch-gpu: round {} of {} steps: {pending} pending, {stopped} stopped by the driver (after {steps} steps)",
                    p.round, p.budget
                );
            }
            if stopped > 0 {
                // The driver ended loops before the budget did: start over
                // with less, well below the steps it allowed.
                if self.budget <= 16 {
                    return Err(GpuError::Gpu(format!(
                        "the driver stops the kernel's loops even after {} steps",
                        self.budget
                    )));
                }
                let allowed = i32::try_from(steps).unwrap_or(i32::MAX);
                self.budget = (self.budget / 2).min(allowed / 4 * 3).max(16);
                p.budget = self.budget;
                p.round = 0;
                if let Some(bytes) = reset {
                    self.device.queue.write_buffer(&b.pixels, 0, bytes);
                }
                continue;
            }
            if pending == 0 {
                return Ok(ran);
            }
            p.round += 1;
            if p.round >= MAX_ROUNDS {
                return Err(GpuError::Gpu(format!(
                    "{pending} invocations still running after {MAX_ROUNDS} rounds"
                )));
            }
        }
    }

    /// Renders the frame of an uploaded scene into its pixel buffer, band by
    /// band, calling `band` after each (row, rows).
    pub(crate) fn frame(
        &mut self,
        s: &GpuScene,
        aovs: bool,
        mut band: impl FnMut(&mut GpuRenderer, u32, u32) -> Result<(), GpuError>,
    ) -> Result<Ran, GpuError> {
        let mut total = Ran {
            gpu: self.timestamps.as_ref().map(|_| 0.0),
            ..Ran::default()
        };
        let pipeline = self.pipeline.clone();
        let h = s.params.height;
        let mut row0 = 0;
        while row0 < h {
            let rows = s.band_rows.min(h - row0);
            let mut p = s.params;
            p.row_offset = row0;
            if row0 % layout::WORKGROUP.1 == 0 {
                p.flags |= layout::P_BLOCK;
            }
            if aovs {
                p.flags |= layout::P_AOVS;
            }
            let groups = (
                p.width.div_ceil(layout::WORKGROUP.0),
                rows.div_ceil(layout::WORKGROUP.1),
            );
            let r = self.run(&pipeline, &s.buffers, p, groups, None)?;
            total.wall += r.wall;
            total.gpu = total.gpu.zip(r.gpu).map(|(a, b)| a + b);
            total.dispatches += r.dispatches;
            band(self, row0, rows)?;
            row0 += rows;
        }
        Ok(total)
    }

    /// Renders one frame of an uploaded scene and reads it back.
    pub fn render_uploaded(&mut self, s: &GpuScene, aovs: bool) -> Result<(Film, GpuStats), GpuError> {
        let opts = RenderOptions {
            aovs,
            ..Default::default()
        };
        self.render_uploaded_with(s, &opts)
    }

    /// [`GpuRenderer::render_uploaded`] with the CPU renderer's options:
    /// `aovs`, `progress` (after each band of rows) and `cancel` (checked
    /// between bands: [`RenderError::Cancelled`]); `threads` and `timing`
    /// mean nothing here.
    pub fn render_uploaded_with(&mut self, s: &GpuScene, opts: &RenderOptions) -> Result<(Film, GpuStats), GpuError> {
        let (w, h) = (s.params.width, s.params.height);
        let mut film = Film::new(w, h);
        let mut readback = 0.0;
        let mut bands = 0;
        let cancelled = || opts.cancel.is_some_and(|c| c.load(Ordering::Relaxed));
        if cancelled() {
            return Err(RenderError::Cancelled.into());
        }
        let ran = self.frame(s, opts.aovs, |r, row0, rows| {
            let start = Instant::now();
            let size = rows as u64 * w as u64 * std::mem::size_of::<GpuPixel>() as u64;
            let px: Vec<GpuPixel> = r.device.read_back(&s.buffers.pixels, &s.buffers.staging, size)?;
            let base = row0 as usize * w as usize;
            for (k, p) in px.iter().enumerate() {
                let i = base + k;
                film.color[i] = glam::Vec3::from_array(p.color);
                film.depth[i] = p.depth;
                film.normal[i] = glam::Vec3::from_array(p.normal);
                film.steps[i] = p.steps;
            }
            readback += start.elapsed().as_secs_f64();
            bands += 1;
            if let Some(progress) = opts.progress {
                progress((row0 + rows) as u64 * w as u64, h as u64 * w as u64);
            }
            if cancelled() {
                return Err(RenderError::Cancelled.into());
            }
            Ok(())
        })?;
        let stats = GpuStats {
            adapter: self.adapter_info(),
            accel: s.accel.clone(),
            width: w,
            height: h,
            samples: s.params.samples,
            compile_seconds: self.compile_seconds,
            upload_seconds: s.upload_seconds,
            frame_seconds: ran.wall,
            gpu_seconds: ran.gpu,
            readback_seconds: readback,
            bands,
            dispatches: ran.dispatches,
        };
        Ok((film, stats))
    }

    /// Uploads `scene` (compiled as `sdf`), renders it with `settings` and
    /// reads the [`Film`] back: linear colour after exposure, and, when
    /// `aovs` is set or with one sample per pixel, depth, normals and steps.
    pub fn render(
        &mut self,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
        aovs: bool,
    ) -> Result<(Film, GpuStats), GpuError> {
        let s = self.upload(scene, sdf, settings)?;
        self.render_uploaded(&s, aovs)
    }

    /// [`GpuRenderer::render`] with the CPU renderer's options (see
    /// [`GpuRenderer::render_uploaded_with`]).
    pub fn render_with(
        &mut self,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
        opts: &RenderOptions,
    ) -> Result<(Film, GpuStats), GpuError> {
        let s = self.upload(scene, sdf, settings)?;
        self.render_uploaded_with(&s, opts)
    }

    /// Renders one frame of an uploaded scene without reading it back:
    /// (wall seconds from submit to completion, device-timestamp seconds
    /// when the adapter has them). What benchmarks time.
    pub fn time_frame(&mut self, s: &GpuScene) -> Result<(f64, Option<f64>), GpuError> {
        let r = self.frame(s, false, |_, _, _| Ok(()))?;
        Ok((r.wall, r.gpu))
    }

    /// Evaluates `sdf` at `points` on the GPU: the distance and the blended
    /// material, as [`CompiledSdf::distance`] and [`CompiledSdf::surface`]
    /// give them on the CPU. For tests and debugging.
    pub fn probe(&mut self, sdf: &CompiledSdf, points: &[glam::Vec3]) -> Result<Vec<Probe>, GpuError> {
        needs::check(sdf, &self.bindings.limits)?;
        let pipeline = match &self.probe {
            Some(p) => p.clone(),
            None => {
                let scope = self.device.push_error_scope(wgpu::ErrorFilter::Validation);
                let p = self.device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
                    label: Some("raymarch probe"),
                    layout: Some(&self.pipeline_layout),
                    module: &self.module,
                    entry_point: Some("probe"),
                    compilation_options: Default::default(),
                    cache: None,
                });
                if let Some(e) = block(scope.pop()) {
                    return Err(GpuError::Shader(e.to_string()));
                }
                self.probe = Some(p.clone());
                p
            }
        };
        let chunk = if self.bindings.stacks == Stacks::Scratch {
            MAX_SCRATCH_SLOTS as usize
        } else {
            points.len().max(1)
        };
        let mut out = Vec::with_capacity(points.len());
        for pts in points.chunks(chunk) {
            let mut params = Params::zeroed();
            params.width = pts.len() as u32;
            params.height = 1;
            params.slots = pts.len() as u32;
            layout::set_program(&mut params, sdf);
            let input: Vec<GpuPixel> = pts
                .iter()
                .map(|p| GpuPixel {
                    color: p.to_array(),
                    ..GpuPixel::zeroed()
                })
                .collect();
            let bytes = bytemuck::cast_slice::<GpuPixel, u8>(&input);
            let b = Buffers::new(&self.device, &self.bindings, sdf, &[], &params, pts.len() as u64)?;
            self.device.queue.write_buffer(&b.pixels, 0, bytes);
            self.run(&pipeline, &b, params, ((pts.len() as u32).div_ceil(64), 1), Some(bytes))?;
            let o: Vec<GpuPixel> = self.device.read_back(&b.pixels, &b.staging, bytes.len() as u64)?;
            out.extend(o.iter().map(|o| Probe {
                distance: o.depth,
                surface_distance: f32::from_bits(o.steps),
                color: glam::Vec3::from_array(o.normal),
                roughness: o.color[0],
                metallic: o.color[1],
            }));
        }
        Ok(out)
    }
}
