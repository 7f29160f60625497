//! Uploading a compiled scene onto a [`Device`]: the bindings the kernels
//! read ([`Bindings`]), the buffers (the compiled scene byte for byte), the
//! bands a frame is split into to fit the device's limits, and the uniform
//! block ([`GpuScene`]).

use crate::device::{block, buffer_entry, Device};
use crate::error::GpuError;
use crate::layout::{self, GpuLight, GpuMaterial, GpuPixel, Params, StackLimits, MESH_BINDING, PROGRAM_BINDING};
use crate::needs;
use crate::shader::Stacks;
use raymarch::field::CompiledSdf;
use raymarch::render::{RenderError, RenderSettings};
use raymarch::scene::Scene;
use std::time::Instant;
use wgpu::util::DeviceExt;

/// Most pixels one dispatch renders; larger images are rendered in bands of
/// rows (also when the pixel buffer would exceed the device's limits).
pub const MAX_BAND_PIXELS: u64 = 1 << 22;

/// Most invocations of one dispatch with [`Stacks::Scratch`]: each holds
/// [`StackLimits::scratch_words`] words of stacks and its `State`.
pub const MAX_SCRATCH_SLOTS: u64 = 8192;

/// What the kernels bind, fixed when they are compiled: the scene's
/// bind-group layout, where the evaluator keeps its stacks, their sizes,
/// and the size of the shader's `State`.
pub(crate) struct Bindings {
    pub layout: wgpu::BindGroupLayout,
    pub stacks: Stacks,
    pub limits: StackLimits,
    /// Bytes of the shader's `State` in a storage array.
    pub state_size: u64,
}

impl Bindings {
    /// The scene's bind-group layout on `device`: the uniform block, six
    /// read-only scene buffers, the pixels, with [`Stacks::Scratch`] the
    /// scratch, state and status buffers, the meshes at [`MESH_BINDING`]
    /// and the program at [`PROGRAM_BINDING`].
    pub fn new(device: &Device, stacks: Stacks, limits: StackLimits, state_size: u64) -> Result<Bindings, GpuError> {
        let storage_buffers = if stacks == Stacks::Scratch { 12 } else { 9 };
        let max = device.limits().max_storage_buffers_per_shader_stage;
        if max < storage_buffers {
            return Err(GpuError::Device {
                adapter: device.adapter_info(),
                message: format!("the kernel binds {storage_buffers} storage buffers, the device allows {max}"),
            });
        }
        let entry = |binding, ty| buffer_entry(binding, wgpu::ShaderStages::COMPUTE, ty);
        let storage = |read_only| wgpu::BufferBindingType::Storage { read_only };
        let mut entries = vec![entry(0, wgpu::BufferBindingType::Uniform)];
        entries.extend((1..7).map(|b| entry(b, storage(true))));
        entries.push(entry(7, storage(false)));
        if stacks == Stacks::Scratch {
            entries.extend((8..11).map(|b| entry(b, storage(false))));
        }
        entries.push(entry(MESH_BINDING, storage(true)));
        entries.push(entry(PROGRAM_BINDING, storage(true)));
        let layout = device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raymarch scene"),
            entries: &entries,
        });
        Ok(Bindings {
            layout,
            stacks,
            limits,
            state_size,
        })
    }
}

/// A scene uploaded to the device, ready to render frames
/// ([`GpuRenderer::upload`](crate::GpuRenderer::upload),
/// [`GpuRenderer::render_uploaded`](crate::GpuRenderer::render_uploaded)).
pub struct GpuScene {
    pub(crate) params: Params,
    pub(crate) buffers: Buffers,
    pub(crate) band_rows: u32,
    pub(crate) accel: String,
    pub(crate) upload_seconds: f64,
}

impl GpuScene {
    /// Bytes uploaded for the scene: nodes, indices, materials, lights,
    /// accelerators and the uniform block (not the pixel and scratch buffers).
    pub fn scene_bytes(&self) -> u64 {
        self.buffers.bytes
    }

    /// Checking and uploading took this long.
    pub fn upload_seconds(&self) -> f64 {
        self.upload_seconds
    }

    /// Rows rendered per dispatch.
    pub fn band_rows(&self) -> u32 {
        self.band_rows
    }

    /// Checks `sdf` against the shader's limits and uploads it with the
    /// camera, lights and `settings` for kernels that bind `bindings`.
    pub(crate) fn upload(
        device: &Device,
        bindings: &Bindings,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
    ) -> Result<GpuScene, GpuError> {
        let start = Instant::now();
        settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
        scene.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
        needs::check(sdf, &bindings.limits)?;
        let lights: Vec<GpuLight> = scene.lights.iter().map(GpuLight::from).collect();
        let mut params = layout::params(scene, sdf, settings);

        // Bands of rows: each fits the pixel buffer's limits (and the scratch slots).
        let w = settings.width as u64;
        let px_size = std::mem::size_of::<GpuPixel>() as u64;
        let l = device.limits();
        let max_bytes = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        let mut band_rows = (max_bytes / (w * px_size))
            .min(MAX_BAND_PIXELS / w)
            .min(settings.height as u64);
        if bindings.stacks == Stacks::Scratch {
            band_rows = band_rows.min((MAX_SCRATCH_SLOTS / w).max(1));
        }
        // Whole workgroups of rows, so that every band's workgroups are the
        // CPU's blocks (layout::P_BLOCK).
        let wg = layout::WORKGROUP.1 as u64;
        if band_rows > wg {
            band_rows -= band_rows % wg;
        }
        if band_rows == 0 {
            return Err(GpuError::BufferLimit {
                buffer: "pixels",
                size: w * px_size,
                limit: max_bytes,
                limit_name: "max_storage_buffer_binding_size",
            });
        }
        let band_rows = band_rows as u32;
        params.slots = band_rows * settings.width;
        let buffers = Buffers::new(device, bindings, sdf, &lights, &params, params.slots as u64)?;
        Ok(GpuScene {
            params,
            buffers,
            band_rows,
            accel: sdf.accels.kind.to_string(),
            upload_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Updates the scene for a new camera, settings or time without
    /// uploading it again (see [`GpuRenderer::refresh`](crate::GpuRenderer::refresh)).
    pub(crate) fn refresh(
        &mut self,
        device: &Device,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
    ) -> Result<bool, GpuError> {
        settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
        scene.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
        let bytes = pad_to(&sdf.nodes);
        if settings.width != self.params.width
            || settings.height != self.params.height
            || bytes.len() as u64 != self.buffers.nodes.size()
            || sdf.accels.kind.to_string() != self.accel
            || (sdf.cells.is_some() && sdf.is_animated())
        {
            return Ok(false);
        }
        let mut params = layout::params(scene, sdf, settings);
        params.slots = self.params.slots;
        self.params = params;
        if sdf.is_animated() {
            device.queue.write_buffer(&self.buffers.nodes, 0, &bytes);
        }
        Ok(true)
    }
}

/// The buffers of one upload.
pub(crate) struct Buffers {
    pub uniform: wgpu::Buffer,
    /// The node array (rewritten when animated nodes move).
    pub nodes: wgpu::Buffer,
    pub pixels: wgpu::Buffer,
    pub staging: wgpu::Buffer,
    pub bind_group: wgpu::BindGroup,
    pub bytes: u64,
    /// With [`Stacks::Scratch`]: the stacks, the States and the status counters.
    pub resumable: Option<Resumable>,
}

pub(crate) struct Resumable {
    _scratch: wgpu::Buffer,
    _states: wgpu::Buffer,
    pub status: wgpu::Buffer,
    pub status_read: wgpu::Buffer,
}

/// Bindings are never empty, and a runtime-sized array holds at least one element.
fn pad_to<T: bytemuck::Pod>(v: &[T]) -> Vec<u8> {
    let mut b = bytemuck::cast_slice::<T, u8>(v).to_vec();
    let min = std::mem::size_of::<T>().max(16);
    if b.len() < min {
        b.resize(min, 0);
    }
    b
}

impl Buffers {
    /// Creates the scene's buffers (the compiled scene byte for byte), the
    /// pixel buffer for `pixels` pixels (or probe points), the scratch
    /// buffers with [`Stacks::Scratch`], and the bind group; waits until the
    /// device has them.
    pub fn new(
        device: &Device,
        bindings: &Bindings,
        sdf: &CompiledSdf,
        lights: &[GpuLight],
        params: &Params,
        pixels: u64,
    ) -> Result<Buffers, GpuError> {
        let acc = &sdf.accels;
        let bvh = layout::walks_bvh(sdf);
        // links ++ always ++ BVH items ++ program spans: four u32 arrays in one binding (offsets in Params).
        let spans = &sdf.program.spans;
        let mut indices: Vec<u32> =
            Vec::with_capacity(sdf.links.len() + acc.always.len() + acc.bvh.items.len() + spans.len());
        indices.extend_from_slice(&sdf.links);
        indices.extend_from_slice(&acc.always);
        indices.extend_from_slice(&acc.bvh.items);
        indices.extend_from_slice(spans);
        let materials: Vec<GpuMaterial> = sdf.materials.iter().map(GpuMaterial::from).collect();
        let pixel_bytes = pixels.max(1) * std::mem::size_of::<GpuPixel>() as u64;
        device.check_size("pixels", pixel_bytes)?;
        let scope = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        use wgpu::BufferUsages as U;
        let storage = |name, bytes: &[u8]| device.storage_buffer(name, bytes, U::empty());
        let nodes = device.storage_buffer("nodes", &pad_to(&sdf.nodes), U::COPY_DST)?;
        let indices_buf = storage(
            "indices (links, union always-lists, BVH items, program spans)",
            &pad_to(&indices),
        )?;
        let program = storage("program", &pad_to(&layout::program_buffer(sdf)))?;
        let materials_buf = storage("materials", &pad_to(&materials))?;
        let lights_buf = storage("lights", &pad_to(lights))?;
        let unions = storage("unions", &pad_to(if bvh { &acc.unions[..] } else { &[] }))?;
        let bvh_buf = storage("bvh", &pad_to(if bvh { &acc.bvh.nodes[..] } else { &[] }))?;
        let meshes = storage("meshes", &pad_to(&layout::mesh_buffer(sdf)))?;
        let uniform = device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(params),
            usage: U::UNIFORM | U::COPY_DST,
        });
        let buffer = |label, size, usage| device.buffer(label, size, usage);
        let pixels_buf = buffer("pixels", pixel_bytes, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let staging = buffer("pixels read", pixel_bytes, U::MAP_READ | U::COPY_DST);
        let resumable = if bindings.stacks == Stacks::Scratch {
            let slots = params.slots.max(1) as u64;
            let scratch_bytes = slots * bindings.limits.scratch_words() as u64 * 4;
            device.check_size("scratch", scratch_bytes)?;
            let state_bytes = slots * bindings.state_size;
            device.check_size("states", state_bytes)?;
            Some(Resumable {
                _scratch: buffer("scratch", scratch_bytes, U::STORAGE),
                _states: buffer("states", state_bytes, U::STORAGE),
                status: buffer("status", 16, U::STORAGE | U::COPY_DST | U::COPY_SRC),
                status_read: buffer("status read", 16, U::MAP_READ | U::COPY_DST),
            })
        } else {
            None
        };
        let mut bound = vec![
            &uniform,
            &nodes,
            &indices_buf,
            &materials_buf,
            &lights_buf,
            &unions,
            &bvh_buf,
            &pixels_buf,
        ];
        if let Some(r) = &resumable {
            bound.extend([&r._scratch, &r._states, &r.status]);
        }
        let mut entries: Vec<wgpu::BindGroupEntry> = bound
            .iter()
            .enumerate()
            .map(|(i, b)| wgpu::BindGroupEntry {
                binding: i as u32,
                resource: b.as_entire_binding(),
            })
            .collect();
        entries.push(wgpu::BindGroupEntry {
            binding: MESH_BINDING,
            resource: meshes.as_entire_binding(),
        });
        entries.push(wgpu::BindGroupEntry {
            binding: PROGRAM_BINDING,
            resource: program.as_entire_binding(),
        });
        let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raymarch scene"),
            layout: &bindings.layout,
            entries: &entries,
        });
        if let Some(e) = block(scope.pop()) {
            return Err(GpuError::Gpu(format!("uploading the scene: {e}")));
        }
        // Make sure the data is on the device before the clock stops.
        device.queue.submit([]);
        device.wait()?;
        let bytes = bound[..7].iter().map(|b| b.size()).sum::<u64>() + meshes.size() + program.size();
        Ok(Buffers {
            uniform,
            nodes,
            pixels: pixels_buf,
            staging,
            bind_group,
            bytes,
            resumable,
        })
    }
}
