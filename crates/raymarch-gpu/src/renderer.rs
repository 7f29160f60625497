//! The device, the pipelines, and running frames: dispatch rounds,
//! timestamps and readback.

use crate::layout::{self, GpuPixel, Params, StackLimits};
use crate::upload::{bases, Buffers, GpuScene};
use crate::{shader, GpuError, GpuOptions, GpuStats, Probe, Stacks, MAX_SCRATCH_SLOTS, STEP_BUDGET};
use bytemuck::Zeroable;
use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::render::{Film, RenderError, RenderOptions, RenderSettings};
use raymarch::scene::Scene;
use std::sync::atomic::Ordering;
use std::sync::{mpsc, Arc, Mutex};
use std::time::Instant;

pub(crate) fn block<F: std::future::Future>(f: F) -> F::Output {
    pollster::block_on(f)
}

struct Timestamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    period_ns: f64,
}

/// Most rounds of one band with [`Stacks::Scratch`] before giving up.
const MAX_ROUNDS: u32 = 1 << 20;

/// The GPU renderer: adapter, device and compiled pipeline, created once
/// and used for any number of scenes and frames.
pub struct GpuRenderer {
    pub(crate) adapter: wgpu::Adapter,
    pub(crate) device: wgpu::Device,
    pub(crate) queue: wgpu::Queue,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pub(crate) layout: wgpu::BindGroupLayout,
    pipeline: wgpu::ComputePipeline,
    probe: Option<wgpu::ComputePipeline>,
    info: wgpu::AdapterInfo,
    pub(crate) stacks: Stacks,
    pub(crate) limits: StackLimits,
    /// Bytes of the shader's `State` in a storage array.
    pub(crate) state_size: u64,
    /// Steps per dispatch with [`Stacks::Scratch`]; halved when the driver stops loops early.
    budget: i32,
    compile_seconds: f64,
    timestamps: Option<Timestamps>,
    errors: Arc<Mutex<Vec<String>>>,
}

/// What the dispatches of one frame took.
#[derive(Default)]
pub(crate) struct Ran {
    wall: f64,
    gpu: Option<f64>,
    dispatches: u32,
}

/// A bind-group layout entry for a whole buffer (uniform or storage).
pub(crate) fn buffer_entry(
    binding: u32,
    visibility: wgpu::ShaderStages,
    ty: wgpu::BufferBindingType,
) -> wgpu::BindGroupLayoutEntry {
    wgpu::BindGroupLayoutEntry {
        binding,
        visibility,
        ty: wgpu::BindingType::Buffer {
            ty,
            has_dynamic_offset: false,
            min_binding_size: None,
        },
        count: None,
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

/// The size of the WGSL struct `State` as an array element.
fn state_size(src: &str) -> Result<u64, GpuError> {
    let module = naga::front::wgsl::parse_str(src).map_err(|e| GpuError::Shader(e.emit_to_string(src)))?;
    let mut layouter = naga::proc::Layouter::default();
    layouter
        .update(module.to_ctx())
        .map_err(|e| GpuError::Shader(e.to_string()))?;
    let (h, _) = module
        .types
        .iter()
        .find(|(_, t)| t.name.as_deref() == Some("State"))
        .ok_or_else(|| GpuError::Shader("no State struct".into()))?;
    Ok(layouter[h].to_stride() as u64)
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
        let power = if opts.low_power {
            wgpu::PowerPreference::LowPower
        } else {
            wgpu::PowerPreference::HighPerformance
        };
        let request = |fallback| {
            block(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: power,
                force_fallback_adapter: fallback,
                compatible_surface: surface,
                ..Default::default()
            }))
        };
        let adapter = match request(false) {
            Ok(a) => a,
            Err(e) => request(true).map_err(|_| GpuError::NoAdapter(e.to_string()))?,
        };
        let info = adapter.get_info();
        if opts.hardware_only && info.device_type == wgpu::DeviceType::Cpu {
            return Err(GpuError::SoftwareOnly(describe(&info)));
        }
        let mut limits = adapter.limits();
        if let Some(max) = opts.max_buffer_bytes {
            limits.max_storage_buffer_binding_size = limits.max_storage_buffer_binding_size.min(max);
            limits.max_buffer_size = limits.max_buffer_size.min(max);
        }
        let features = adapter.features() & wgpu::Features::TIMESTAMP_QUERY;
        let (device, queue) = block(adapter.request_device(&wgpu::DeviceDescriptor {
            label: Some("raymarch"),
            required_features: features,
            required_limits: limits,
            ..Default::default()
        }))
        .map_err(|e| GpuError::Device {
            adapter: describe(&info),
            message: e.to_string(),
        })?;
        let errors = Arc::new(Mutex::new(Vec::new()));
        let sink = errors.clone();
        device.on_uncaptured_error(Arc::new(move |e: wgpu::Error| {
            if let Ok(mut v) = sink.lock() {
                v.push(e.to_string());
            }
        }));

        let stacks = opts.stacks.unwrap_or(if info.device_type == wgpu::DeviceType::Cpu {
            Stacks::Scratch
        } else {
            Stacks::Private
        });
        let storage_buffers = if stacks == Stacks::Scratch { 11 } else { 8 };
        if device.limits().max_storage_buffers_per_shader_stage < storage_buffers {
            return Err(GpuError::Device {
                adapter: describe(&info),
                message: format!(
                    "the kernel binds {storage_buffers} storage buffers, the device allows {}",
                    device.limits().max_storage_buffers_per_shader_stage
                ),
            });
        }
        let start = Instant::now();
        let src = shader::source(stacks, &opts.limits);
        let state_size = state_size(&src)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raymarch render"),
            source: wgpu::ShaderSource::Wgsl(src.into()),
        });
        let entry = |binding, ty| buffer_entry(binding, wgpu::ShaderStages::COMPUTE, ty);
        let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
        let mut entries = vec![entry(0, wgpu::BufferBindingType::Uniform)];
        entries.extend((1..7).map(|b| entry(b, storage(true))));
        entries.push(entry(7, storage(false)));
        if stacks == Stacks::Scratch {
            entries.extend((8..11).map(|b| entry(b, storage(false))));
        }
        entries.push(entry(layout::MESH_BINDING, storage(true)));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raymarch scene"),
            entries: &entries,
        });
        let pipeline_layout = device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raymarch"),
            bind_group_layouts: &[Some(&layout)],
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

        let timestamps = features.contains(wgpu::Features::TIMESTAMP_QUERY).then(|| Timestamps {
            set: device.create_query_set(&wgpu::QuerySetDescriptor {
                label: Some("frame"),
                ty: wgpu::QueryType::Timestamp,
                count: 2,
            }),
            resolve: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps"),
                size: 16,
                usage: wgpu::BufferUsages::QUERY_RESOLVE | wgpu::BufferUsages::COPY_SRC,
                mapped_at_creation: false,
            }),
            read: device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("timestamps read"),
                size: 16,
                usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                mapped_at_creation: false,
            }),
            period_ns: queue.get_timestamp_period() as f64,
        });
        let r = GpuRenderer {
            adapter,
            device,
            queue,
            module,
            pipeline_layout,
            layout,
            pipeline,
            probe: None,
            info,
            stacks,
            limits: opts.limits,
            state_size,
            budget: STEP_BUDGET,
            compile_seconds,
            timestamps,
            errors,
        };
        r.take_error()?;
        Ok(r)
    }

    /// The adapter: name, backend and device type, e.g.
    /// `llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)`.
    pub fn adapter_info(&self) -> String {
        describe(&self.info)
    }

    /// True on a software driver (lavapipe, llvmpipe, SwiftShader): a CPU
    /// pretending to be a GPU, usually slower than the CPU backend.
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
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
        self.stacks
    }

    /// The sizes of the evaluator's stacks in the compiled shader.
    pub fn stack_limits(&self) -> StackLimits {
        self.limits
    }

    /// True when frames are also timed by device timestamps.
    pub fn has_timestamps(&self) -> bool {
        self.timestamps.is_some()
    }

    fn take_error(&self) -> Result<(), GpuError> {
        let mut v = self
            .errors
            .lock()
            .map_err(|_| GpuError::Gpu("the error log is poisoned".into()))?;
        if v.is_empty() {
            Ok(())
        } else {
            let msg = v.join("; ");
            v.clear();
            Err(GpuError::Gpu(msg))
        }
    }

    /// An uninitialized buffer.
    pub(crate) fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    pub(crate) fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Gpu(e.to_string()))?;
        self.take_error()
    }

    pub(crate) fn read_buffer(&self, b: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
        let (tx, rx) = mpsc::channel();
        b.slice(..size).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send(r);
        });
        self.wait()?;
        rx.recv()
            .map_err(|_| GpuError::Gpu("the buffer was never mapped".into()))?
            .map_err(|e| GpuError::Gpu(format!("mapping a buffer: {e}")))?;
        let data = b
            .slice(..size)
            .get_mapped_range()
            .map_err(|e| GpuError::Gpu(format!("mapping a buffer: {e}")))?
            .to_vec();
        b.unmap();
        Ok(data)
    }

    /// Runs `pipeline` over `groups` workgroups until every invocation is
    /// done: one dispatch on a GPU; with [`Stacks::Scratch`], rounds of
    /// `budget` steps until no invocation is left (the budget halves, and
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
            self.queue.write_buffer(&b.uniform, 0, bytemuck::bytes_of(&p));
            if let Some(r) = &b.resumable {
                self.queue.write_buffer(&r.status, 0, &[0u8; 16]);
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
            self.queue.submit([cmd]);
            self.wait()?;
            ran.wall += start.elapsed().as_secs_f64();
            ran.dispatches += 1;
            if let Some(t) = &self.timestamps {
                let v: Vec<u64> = bytemuck::pod_collect_to_vec(&self.read_buffer(&t.read, 16)?);
                let g = v[1].saturating_sub(v[0]) as f64 * t.period_ns * 1e-9;
                ran.gpu = ran.gpu.map(|a| a + g);
            }
            let Some(r) = &b.resumable else {
                return Ok(ran);
            };
            let status: Vec<u32> = bytemuck::pod_collect_to_vec(&self.read_buffer(&r.status_read, 16)?);
            let (pending, stopped) = (status[0], status[1]);
            if stopped > 0 {
                // The driver ended loops before the budget did: start over with less.
                if self.budget <= 16 {
                    return Err(GpuError::Gpu(format!(
                        "the driver stops the kernel's loops even after {} steps",
                        self.budget
                    )));
                }
                self.budget /= 2;
                p.budget = self.budget;
                p.round = 0;
                if let Some(bytes) = reset {
                    self.queue.write_buffer(&b.pixels, 0, bytes);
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
            let mut enc = r.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&s.buffers.pixels, 0, &s.buffers.staging, 0, size);
            r.queue.submit([enc.finish()]);
            let px: Vec<GpuPixel> = bytemuck::pod_collect_to_vec(&r.read_buffer(&s.buffers.staging, size)?);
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
        layout::check(sdf, &self.limits)?;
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
        let chunk = if self.stacks == Stacks::Scratch {
            MAX_SCRATCH_SLOTS as usize
        } else {
            points.len().max(1)
        };
        let mut out = Vec::with_capacity(points.len());
        for pts in points.chunks(chunk) {
            let (always_base, items_base) = bases(sdf);
            let mut params = Params::zeroed();
            params.width = pts.len() as u32;
            params.height = 1;
            params.root = sdf.root;
            params.always_base = always_base;
            params.items_base = items_base;
            params.slots = pts.len() as u32;
            if sdf.accels.kind == AccelKind::Bvh {
                params.flags |= layout::P_ACCEL;
            }
            let input: Vec<GpuPixel> = pts
                .iter()
                .map(|p| GpuPixel {
                    color: p.to_array(),
                    ..GpuPixel::zeroed()
                })
                .collect();
            let bytes = bytemuck::cast_slice::<GpuPixel, u8>(&input);
            let b = self.upload_buffers(sdf, &[], &params, pts.len() as u64)?;
            self.queue.write_buffer(&b.pixels, 0, bytes);
            self.run(&pipeline, &b, params, ((pts.len() as u32).div_ceil(64), 1), Some(bytes))?;
            let mut enc = self.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&b.pixels, 0, &b.staging, 0, bytes.len() as u64);
            self.queue.submit([enc.finish()]);
            let o: Vec<GpuPixel> = bytemuck::pod_collect_to_vec(&self.read_buffer(&b.staging, bytes.len() as u64)?);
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
