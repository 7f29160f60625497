//! # raymarch-gpu
//!
//! The GPU backend of raymarch: the [`CompiledSdf`] is uploaded as it is
//! (nodes, links, accelerators, BVH), and one WGSL compute kernel sphere
//! traces every pixel with the same camera, marching, shading and AOVs as
//! the CPU renderer ([`raymarch::render::render`]). The result is the same
//! [`Film`], linear colour included, so PNG and EXR output are shared.
//!
//! ```
//! use raymarch::accel::AccelKind;
//! use raymarch_gpu::GpuRenderer;
//!
//! let scene = raymarch::scene::parse(r#"{
//!     "camera": {"position": [0, 1, -4], "look_at": [0, 0.5, 0]},
//!     "lights": [{"type": "directional", "direction": [0.3, -1, 0.5]}],
//!     "root": {"union": [
//!         {"sphere": {"radius": 0.5}, "translate": [0, 0.5, 0]},
//!         {"plane": {"normal": [0, 1, 0]}}
//!     ]}
//! }"#).unwrap();
//! let sdf = scene.compile(AccelKind::Bvh).unwrap();
//! let mut settings = scene.render;
//! (settings.width, settings.height) = (32, 18);
//!
//! match GpuRenderer::new() {
//!     Ok(mut gpu) => {
//!         let (film, stats) = gpu.render(&scene, &sdf, &settings, true).unwrap();
//!         // The centre pixel sees the sphere, about 3.5 units away.
//!         let d = film.depth[(9 * 32 + 16) as usize];
//!         assert!((d - 3.5).abs() < 0.1, "{d}");
//!         println!("{}: {:.1} ms", gpu.adapter_info(), stats.frame_seconds * 1e3);
//!     }
//!     // No adapter on this machine: the error says how to get one.
//!     Err(e) => eprintln!("{e}"),
//! }
//! ```
//!
//! The WGSL design (a stack machine over the node array, its limits) is
//! described in `shaders/eval.wgsl` and [`layout`].
#![warn(missing_docs)]

mod error;
pub mod layout;
pub mod shader;

pub use error::GpuError;

use bytemuck::Zeroable;
pub use layout::StackLimits;
use layout::{GpuLight, GpuMaterial, GpuPixel, Params};
use raymarch::compile::CompiledSdf;
use raymarch::render::{Film, RenderError, RenderSettings};
use raymarch::scene::Scene;
use serde::Serialize;
use std::sync::{mpsc, Arc, Mutex};
use std::time::Instant;
use wgpu::util::DeviceExt;

/// Most pixels one dispatch renders; larger images are rendered in bands of
/// rows (also when the pixel buffer would exceed the device's limits).
pub const MAX_BAND_PIXELS: u64 = 1 << 22;

/// Most invocations of one dispatch with [`Stacks::Scratch`]: the scratch
/// buffer holds [`StackLimits::scratch_words`] words for each.
pub const MAX_SCRATCH_SLOTS: u64 = 8192;

pub use shader::Stacks;

/// How to open the device.
#[derive(Clone, Debug, Default)]
pub struct GpuOptions {
    /// Lowers the device's `max_storage_buffer_binding_size` (and
    /// `max_buffer_size`) to this many bytes, e.g. to test the limit errors.
    pub max_buffer_bytes: Option<u64>,
    /// Prefer a low-power adapter over a discrete GPU.
    pub low_power: bool,
    /// Where the evaluator keeps its stacks; by default private arrays on a
    /// GPU and a scratch buffer on a CPU driver (lavapipe, llvmpipe).
    pub stacks: Option<Stacks>,
    /// The sizes of those stacks (the default holds every scene up to 32
    /// levels of nesting).
    pub limits: StackLimits,
}

/// What one GPU render did and how long each part took.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct GpuStats {
    /// The adapter ([`GpuRenderer::adapter_info`]).
    pub adapter: String,
    /// Accelerator used by the shader: `naive` or `bvh`.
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
    /// Copying the pixels back and unpacking them into the [`Film`].
    pub readback_seconds: f64,
    /// Dispatches (bands of rows) the frame took.
    pub bands: u32,
}

/// Per-frame times of a benchmark ([`GpuRenderer::time_frames`]).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct FrameTimes {
    /// The adapter.
    pub adapter: String,
    /// Shader and pipeline compilation (once per renderer).
    pub compile_seconds: f64,
    /// Checking and uploading the scene (once per scene).
    pub upload_seconds: f64,
    /// The untimed first frame (some drivers finish compiling the pipeline there).
    pub warm_up_seconds: f64,
    /// Wall-clock seconds of each timed frame, submit to completion, no readback.
    pub frames: Vec<f64>,
    /// Device timestamps of each timed frame, when available.
    pub gpu_frames: Option<Vec<f64>>,
}

struct Timestamps {
    set: wgpu::QuerySet,
    resolve: wgpu::Buffer,
    read: wgpu::Buffer,
    period_ns: f64,
}

/// The GPU renderer: adapter, device and compiled pipeline, created once
/// and used for any number of scenes and frames.
pub struct GpuRenderer {
    device: wgpu::Device,
    queue: wgpu::Queue,
    module: wgpu::ShaderModule,
    pipeline_layout: wgpu::PipelineLayout,
    pipeline: wgpu::ComputePipeline,
    probe: Option<wgpu::ComputePipeline>,
    layout: wgpu::BindGroupLayout,
    info: wgpu::AdapterInfo,
    stacks: Stacks,
    limits: StackLimits,
    compile_seconds: f64,
    timestamps: Option<Timestamps>,
    errors: Arc<Mutex<Vec<String>>>,
}

/// A scene uploaded to the device, ready to render frames
/// ([`GpuRenderer::upload`], [`GpuRenderer::render_uploaded`]).
pub struct GpuScene {
    params: Params,
    uniform: wgpu::Buffer,
    pixels: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    _scratch: Option<wgpu::Buffer>,
    band_rows: u32,
    accel: String,
    upload_seconds: f64,
    bytes: u64,
}

impl GpuScene {
    /// Bytes uploaded for the scene (every buffer but the pixels).
    pub fn scene_bytes(&self) -> u64 {
        self.bytes
    }

    /// Checking and uploading took this long.
    pub fn upload_seconds(&self) -> f64 {
        self.upload_seconds
    }
}

fn block<F: std::future::Future>(f: F) -> F::Output {
    pollster::block_on(f)
}

fn pad_to<T: bytemuck::Pod>(v: &[T]) -> Vec<u8> {
    let mut b = bytemuck::cast_slice::<T, u8>(v).to_vec();
    // Bindings are never empty, and a runtime-sized array holds at least one element.
    let min = std::mem::size_of::<T>().max(16);
    if b.len() < min {
        b.resize(min, 0);
    }
    b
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
        let power = if opts.low_power {
            wgpu::PowerPreference::LowPower
        } else {
            wgpu::PowerPreference::HighPerformance
        };
        let request = |fallback| {
            block(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: power,
                force_fallback_adapter: fallback,
                compatible_surface: None,
                ..Default::default()
            }))
        };
        let adapter = match request(false) {
            Ok(a) => a,
            Err(e) => request(true).map_err(|_| GpuError::NoAdapter(e.to_string()))?,
        };
        let info = adapter.get_info();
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
        let start = Instant::now();
        let scope = device.push_error_scope(wgpu::ErrorFilter::Validation);
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raymarch render"),
            source: wgpu::ShaderSource::Wgsl(shader::source(stacks, &opts.limits).into()),
        });
        let storage = |binding, read_only| wgpu::BindGroupLayoutEntry {
            binding,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Storage { read_only },
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        };
        let mut entries = vec![wgpu::BindGroupLayoutEntry {
            binding: 0,
            visibility: wgpu::ShaderStages::COMPUTE,
            ty: wgpu::BindingType::Buffer {
                ty: wgpu::BufferBindingType::Uniform,
                has_dynamic_offset: false,
                min_binding_size: None,
            },
            count: None,
        }];
        entries.extend((1..7).map(|b| storage(b, true)));
        entries.push(storage(7, false));
        if stacks == Stacks::Scratch {
            entries.push(storage(8, false));
        }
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
            device,
            queue,
            module,
            pipeline_layout,
            pipeline,
            probe: None,
            layout,
            info,
            stacks,
            limits: opts.limits,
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
        let mut v = self.errors.lock().map_err(|_| GpuError::Gpu("the error log is poisoned".into()))?;
        if v.is_empty() {
            Ok(())
        } else {
            let msg = v.join("; ");
            v.clear();
            Err(GpuError::Gpu(msg))
        }
    }

    fn wait(&self) -> Result<(), GpuError> {
        self.device
            .poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Gpu(e.to_string()))?;
        self.take_error()
    }

    fn storage_buffer(&self, name: &'static str, bytes: &[u8]) -> Result<wgpu::Buffer, GpuError> {
        self.check_size(name, bytes.len() as u64)?;
        Ok(self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(name),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE,
        }))
    }

    fn check_size(&self, buffer: &'static str, size: u64) -> Result<(), GpuError> {
        let l = self.device.limits();
        let binding = l.max_storage_buffer_binding_size;
        if size > binding {
            return Err(GpuError::BufferLimit {
                buffer,
                size,
                limit: binding,
                limit_name: "max_storage_buffer_binding_size",
            });
        }
        if size > l.max_buffer_size {
            return Err(GpuError::BufferLimit {
                buffer,
                size,
                limit: l.max_buffer_size,
                limit_name: "max_buffer_size",
            });
        }
        Ok(())
    }

    /// Checks `sdf` against the shader's limits and uploads it with the
    /// camera, lights and `settings`, ready for [`GpuRenderer::render_uploaded`].
    pub fn upload(&mut self, scene: &Scene, sdf: &CompiledSdf, settings: &RenderSettings) -> Result<GpuScene, GpuError> {
        let start = Instant::now();
        settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
        scene.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
        layout::check(sdf, &self.limits)?;
        let bvh = sdf.accels.kind == raymarch::accel::AccelKind::Bvh;
        let lights: Vec<GpuLight> = scene.lights.iter().map(GpuLight::from).collect();
        let (always_base, items_base) = bases(sdf);
        let params = layout::params(scene, sdf, settings, always_base, items_base);

        let w = settings.width as u64;
        let px_size = std::mem::size_of::<GpuPixel>() as u64;
        let l = self.device.limits();
        let max_bytes = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        let mut band_rows = (max_bytes / (w * px_size)).min(MAX_BAND_PIXELS / w).min(settings.height as u64);
        if self.stacks == Stacks::Scratch {
            band_rows = band_rows.min((MAX_SCRATCH_SLOTS / w).max(1));
        }
        let band_rows = band_rows as u32;
        if band_rows == 0 {
            return Err(GpuError::BufferLimit {
                buffer: "pixels",
                size: w * px_size,
                limit: max_bytes,
                limit_name: "max_storage_buffer_binding_size",
            });
        }
        let pixel_bytes = band_rows as u64 * w * px_size;
        let mut params = params;
        params.slots = band_rows * settings.width;

        let b = self.upload_buffers(sdf, &lights, &params, pixel_bytes)?;
        Ok(GpuScene {
            params,
            uniform: b.uniform,
            pixels: b.pixels,
            staging: b.staging,
            bind_group: b.bind_group,
            _scratch: b._scratch,
            band_rows,
            accel: if bvh { "bvh".into() } else { "naive".into() },
            upload_seconds: start.elapsed().as_secs_f64(),
            bytes: b.bytes,
        })
    }

    /// Creates the scene's buffers (the compiled scene byte for byte) and
    /// the bind group, and waits until the device has them.
    fn upload_buffers(
        &self,
        sdf: &CompiledSdf,
        lights: &[GpuLight],
        params: &Params,
        pixel_bytes: u64,
    ) -> Result<Uploaded, GpuError> {
        let acc = &sdf.accels;
        let bvh = acc.kind == raymarch::accel::AccelKind::Bvh;
        // links ++ always ++ BVH items: three u32 arrays in one binding (offsets in Params).
        let mut indices: Vec<u32> = Vec::with_capacity(sdf.links.len() + acc.always.len() + acc.bvh.items.len());
        indices.extend_from_slice(&sdf.links);
        indices.extend_from_slice(&acc.always);
        indices.extend_from_slice(&acc.bvh.items);
        debug_assert_eq!(params.always_base as usize, sdf.links.len());
        debug_assert_eq!(params.items_base as usize, sdf.links.len() + acc.always.len());
        let materials: Vec<GpuMaterial> = sdf.materials.iter().map(GpuMaterial::from).collect();
        self.check_size("pixels", pixel_bytes)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let nodes = self.storage_buffer("nodes", &pad_to(&sdf.nodes))?;
        let indices_buf = self.storage_buffer("indices (links, union always-lists, BVH items)", &pad_to(&indices))?;
        let materials_buf = self.storage_buffer("materials", &pad_to(&materials))?;
        let lights_buf = self.storage_buffer("lights", &pad_to(lights))?;
        let unions = self.storage_buffer("unions", &pad_to(if bvh { &acc.unions[..] } else { &[] }))?;
        let bvh_buf = self.storage_buffer("bvh", &pad_to(if bvh { &acc.bvh.nodes[..] } else { &[] }))?;
        let uniform = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let pixels = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pixels"),
            size: pixel_bytes,
            usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let staging = self.device.create_buffer(&wgpu::BufferDescriptor {
            label: Some("pixels read"),
            size: pixel_bytes,
            usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
            mapped_at_creation: false,
        });
        let scratch = if self.stacks == Stacks::Scratch {
            let size = params.slots.max(1) as u64 * self.limits.scratch_words() as u64 * 4;
            self.check_size("scratch", size)?;
            Some(self.device.create_buffer(&wgpu::BufferDescriptor {
                label: Some("scratch"),
                size,
                usage: wgpu::BufferUsages::STORAGE,
                mapped_at_creation: false,
            }))
        } else {
            None
        };
        let mut buffers = vec![&uniform, &nodes, &indices_buf, &materials_buf, &lights_buf, &unions, &bvh_buf, &pixels];
        buffers.extend(scratch.as_ref());
        let entries: Vec<wgpu::BindGroupEntry> = buffers
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raymarch scene"),
            layout: &self.layout,
            entries: &entries,
        });
        if let Some(e) = block(scope.pop()) {
            return Err(GpuError::Gpu(format!("uploading the scene: {e}")));
        }
        // Make sure the data is on the device before the clock stops.
        self.queue.submit([]);
        self.wait()?;
        let bytes = buffers[..7].iter().map(|b| b.size()).sum();
        Ok(Uploaded {
            uniform,
            pixels,
            staging,
            bind_group,
            bytes,
            _scratch: scratch,
        })
    }

    /// Renders band `row0..row0 + rows`: (wall seconds, timestamp seconds).
    fn dispatch(&mut self, s: &GpuScene, aovs: bool, row0: u32, rows: u32) -> Result<(f64, Option<f64>), GpuError> {
        let mut p = s.params;
        p.row_offset = row0;
        if aovs {
            p.flags |= layout::P_AOVS;
        }
        self.queue.write_buffer(&s.uniform, 0, bytemuck::bytes_of(&p));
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
            pass.set_pipeline(&self.pipeline);
            pass.set_bind_group(0, &s.bind_group, &[]);
            pass.dispatch_workgroups(p.width.div_ceil(layout::WORKGROUP.0), rows.div_ceil(layout::WORKGROUP.1), 1);
        }
        if let Some(t) = &self.timestamps {
            enc.resolve_query_set(&t.set, 0..2, &t.resolve, 0);
            enc.copy_buffer_to_buffer(&t.resolve, 0, &t.read, 0, 16);
        }
        let cmd = enc.finish();
        let start = Instant::now();
        self.queue.submit([cmd]);
        self.wait()?;
        let wall = start.elapsed().as_secs_f64();
        let gpu = match &self.timestamps {
            Some(t) => {
                let ts = self.read_buffer(&t.read, 16)?;
                let v: Vec<u64> = bytemuck::pod_collect_to_vec(&ts);
                Some(v[1].saturating_sub(v[0]) as f64 * t.period_ns * 1e-9)
            }
            None => None,
        };
        Ok((wall, gpu))
    }

    fn read_buffer(&self, b: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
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

    /// Renders one frame of an uploaded scene and reads it back.
    pub fn render_uploaded(&mut self, s: &GpuScene, aovs: bool) -> Result<(Film, GpuStats), GpuError> {
        let (w, h) = (s.params.width, s.params.height);
        let mut film = Film::new(w, h);
        let mut stats = GpuStats {
            adapter: self.adapter_info(),
            accel: s.accel.clone(),
            width: w,
            height: h,
            samples: s.params.samples,
            compile_seconds: self.compile_seconds,
            upload_seconds: s.upload_seconds,
            ..Default::default()
        };
        let mut gpu_total = Some(0.0);
        let mut row0 = 0;
        while row0 < h {
            let rows = s.band_rows.min(h - row0);
            let (wall, gpu) = self.dispatch(s, aovs, row0, rows)?;
            stats.frame_seconds += wall;
            gpu_total = gpu_total.zip(gpu).map(|(a, b)| a + b);
            stats.bands += 1;

            let start = Instant::now();
            let size = rows as u64 * w as u64 * std::mem::size_of::<GpuPixel>() as u64;
            let mut enc = self.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(&s.pixels, 0, &s.staging, 0, size);
            self.queue.submit([enc.finish()]);
            let bytes = self.read_buffer(&s.staging, size)?;
            let px: Vec<GpuPixel> = bytemuck::pod_collect_to_vec(&bytes);
            let base = row0 as usize * w as usize;
            for (k, p) in px.iter().enumerate() {
                let i = base + k;
                film.color[i] = glam::Vec3::from_array(p.color);
                film.depth[i] = p.depth;
                film.normal[i] = glam::Vec3::from_array(p.normal);
                film.steps[i] = p.steps;
            }
            stats.readback_seconds += start.elapsed().as_secs_f64();
            row0 += rows;
        }
        stats.gpu_seconds = gpu_total;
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

    /// Evaluates `sdf` at `points` on the GPU: the distance and the blended
    /// material, as [`CompiledSdf::distance`] and [`CompiledSdf::surface`]
    /// give them on the CPU. For tests and debugging.
    pub fn probe(&mut self, sdf: &CompiledSdf, points: &[glam::Vec3]) -> Result<Vec<Probe>, GpuError> {
        layout::check(sdf, &self.limits)?;
        if points.is_empty() {
            return Ok(Vec::new());
        }
        if self.probe.is_none() {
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
            self.probe = Some(p);
        }
        let (always_base, items_base) = bases(sdf);
        let mut params = Params::zeroed();
        params.width = points.len() as u32;
        params.height = 1;
        params.root = sdf.root;
        params.always_base = always_base;
        params.items_base = items_base;
        params.slots = points.len() as u32;
        if sdf.accels.kind == raymarch::accel::AccelKind::Bvh {
            params.flags |= layout::P_ACCEL;
        }
        let input: Vec<GpuPixel> = points
            .iter()
            .map(|p| GpuPixel {
                color: p.to_array(),
                ..GpuPixel::zeroed()
            })
            .collect();
        let bytes = bytemuck::cast_slice::<GpuPixel, u8>(&input);
        let b = self.upload_buffers(sdf, &[], &params, bytes.len() as u64)?;
        self.queue.write_buffer(&b.pixels, 0, bytes);
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_compute_pass(&Default::default());
            pass.set_pipeline(self.probe.as_ref().expect("created above"));
            pass.set_bind_group(0, &b.bind_group, &[]);
            pass.dispatch_workgroups((points.len() as u32).div_ceil(64), 1, 1);
        }
        enc.copy_buffer_to_buffer(&b.pixels, 0, &b.staging, 0, bytes.len() as u64);
        self.queue.submit([enc.finish()]);
        let out = self.read_buffer(&b.staging, bytes.len() as u64)?;
        Ok(bytemuck::pod_collect_to_vec::<u8, GpuPixel>(&out)
            .iter()
            .map(|o| Probe {
                distance: o.depth,
                surface_distance: f32::from_bits(o.steps),
                color: glam::Vec3::from_array(o.normal),
                roughness: o.color[0],
                metallic: o.color[1],
            })
            .collect())
    }

    /// Benchmark: uploads once, renders one untimed warm-up frame, then
    /// `runs` timed frames (no readback, no AOV ray).
    pub fn time_frames(
        &mut self,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
        runs: usize,
    ) -> Result<FrameTimes, GpuError> {
        let s = self.upload(scene, sdf, settings)?;
        let frame = |r: &mut GpuRenderer| -> Result<(f64, Option<f64>), GpuError> {
            let (mut wall, mut gpu) = (0.0, Some(0.0));
            let mut row0 = 0;
            while row0 < s.params.height {
                let rows = s.band_rows.min(s.params.height - row0);
                let (w, g) = r.dispatch(&s, false, row0, rows)?;
                wall += w;
                gpu = gpu.zip(g).map(|(a, b)| a + b);
                row0 += rows;
            }
            Ok((wall, gpu))
        };
        let warm = Instant::now();
        frame(self)?;
        let warm_up_seconds = warm.elapsed().as_secs_f64();
        let mut out = FrameTimes {
            warm_up_seconds,
            adapter: self.adapter_info(),
            compile_seconds: self.compile_seconds,
            upload_seconds: s.upload_seconds,
            frames: Vec::with_capacity(runs),
            gpu_frames: self.timestamps.is_some().then(Vec::new),
        };
        for _ in 0..runs {
            let (w, g) = frame(self)?;
            out.frames.push(w);
            if let (Some(v), Some(g)) = (out.gpu_frames.as_mut(), g) {
                v.push(g);
            }
        }
        Ok(out)
    }
}

/// Where the always lists and the BVH items start in the `indices` buffer.
fn bases(sdf: &CompiledSdf) -> (u32, u32) {
    let l = sdf.links.len() as u32;
    (l, l + sdf.accels.always.len() as u32)
}

struct Uploaded {
    uniform: wgpu::Buffer,
    pixels: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    bytes: u64,
    _scratch: Option<wgpu::Buffer>,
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

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}
