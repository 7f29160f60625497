//! Uploading a compiled scene: the buffers, the device's limits, and the
//! bind group the kernels read.

use crate::layout::{self, GpuLight, GpuMaterial, GpuPixel, Params, MESH_BINDING};
use crate::renderer::{block, GpuRenderer};
use crate::{GpuError, Stacks, MAX_BAND_PIXELS, MAX_SCRATCH_SLOTS};
use raymarch::accel::AccelKind;
use raymarch::field::CompiledSdf;
use raymarch::render::{RenderError, RenderSettings};
use raymarch::scene::Scene;
use std::time::Instant;
use wgpu::util::DeviceExt;

/// A scene uploaded to the device, ready to render frames
/// ([`GpuRenderer::upload`], [`GpuRenderer::render_uploaded`]).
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

/// Where the always lists and the BVH items start in the `indices` buffer.
pub(crate) fn bases(sdf: &CompiledSdf) -> (u32, u32) {
    let l = sdf.links.len() as u32;
    (l, l + sdf.accels.always.len() as u32)
}

impl GpuRenderer {
    pub(crate) fn check_size(&self, buffer: &'static str, size: u64) -> Result<(), GpuError> {
        let l = self.device.limits();
        if size > l.max_storage_buffer_binding_size {
            return Err(GpuError::BufferLimit {
                buffer,
                size,
                limit: l.max_storage_buffer_binding_size,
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

    fn storage_buffer(&self, name: &'static str, bytes: &[u8]) -> Result<wgpu::Buffer, GpuError> {
        self.storage_buffer_with(name, bytes, wgpu::BufferUsages::empty())
    }

    fn storage_buffer_with(
        &self,
        name: &'static str,
        bytes: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        self.check_size(name, bytes.len() as u64)?;
        Ok(self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(name),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE | usage,
        }))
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
        settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
        scene.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
        let bytes = pad_to(&sdf.nodes);
        if settings.width != s.params.width
            || settings.height != s.params.height
            || bytes.len() as u64 != s.buffers.nodes.size()
            || (sdf.accels.kind == AccelKind::Bvh) != (s.accel == "bvh")
        {
            return Ok(false);
        }
        let (always_base, items_base) = bases(sdf);
        let mut params = layout::params(scene, sdf, settings, always_base, items_base);
        params.slots = s.params.slots;
        s.params = params;
        if sdf.is_animated() {
            self.queue.write_buffer(&s.buffers.nodes, 0, &bytes);
        }
        Ok(true)
    }

    /// Checks `sdf` against the shader's limits and uploads it with the
    /// camera, lights and `settings`, ready for [`GpuRenderer::render_uploaded`].
    pub fn upload(
        &mut self,
        scene: &Scene,
        sdf: &CompiledSdf,
        settings: &RenderSettings,
    ) -> Result<GpuScene, GpuError> {
        let start = Instant::now();
        settings.validate().map_err(|(f, m)| RenderError::Settings(f, m))?;
        scene.camera.validate().map_err(|(f, m)| RenderError::Camera(f, m))?;
        layout::check(sdf, &self.limits)?;
        let lights: Vec<GpuLight> = scene.lights.iter().map(GpuLight::from).collect();
        let (always_base, items_base) = bases(sdf);
        let mut params = layout::params(scene, sdf, settings, always_base, items_base);

        // Bands of rows: each fits the pixel buffer's limits (and the scratch slots).
        let w = settings.width as u64;
        let px_size = std::mem::size_of::<GpuPixel>() as u64;
        let l = self.device.limits();
        let max_bytes = l.max_storage_buffer_binding_size.min(l.max_buffer_size);
        let mut band_rows = (max_bytes / (w * px_size))
            .min(MAX_BAND_PIXELS / w)
            .min(settings.height as u64);
        if self.stacks == Stacks::Scratch {
            band_rows = band_rows.min((MAX_SCRATCH_SLOTS / w).max(1));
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
        let buffers = self.upload_buffers(sdf, &lights, &params, params.slots as u64)?;
        Ok(GpuScene {
            params,
            buffers,
            band_rows,
            accel: if sdf.accels.kind == AccelKind::Bvh {
                "bvh"
            } else {
                "naive"
            }
            .into(),
            upload_seconds: start.elapsed().as_secs_f64(),
        })
    }

    /// Creates the scene's buffers (the compiled scene byte for byte), the
    /// pixel buffer for `pixels` pixels (or probe points), the scratch
    /// buffers with [`Stacks::Scratch`], and the bind group; waits until the
    /// device has them.
    pub(crate) fn upload_buffers(
        &self,
        sdf: &CompiledSdf,
        lights: &[GpuLight],
        params: &Params,
        pixels: u64,
    ) -> Result<Buffers, GpuError> {
        let acc = &sdf.accels;
        let bvh = acc.kind == AccelKind::Bvh;
        // links ++ always ++ BVH items: three u32 arrays in one binding (offsets in Params).
        let mut indices: Vec<u32> = Vec::with_capacity(sdf.links.len() + acc.always.len() + acc.bvh.items.len());
        indices.extend_from_slice(&sdf.links);
        indices.extend_from_slice(&acc.always);
        indices.extend_from_slice(&acc.bvh.items);
        let materials: Vec<GpuMaterial> = sdf.materials.iter().map(GpuMaterial::from).collect();
        let pixel_bytes = pixels.max(1) * std::mem::size_of::<GpuPixel>() as u64;
        self.check_size("pixels", pixel_bytes)?;
        let scope = self.device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
        let nodes = self.storage_buffer_with("nodes", &pad_to(&sdf.nodes), wgpu::BufferUsages::COPY_DST)?;
        let indices_buf = self.storage_buffer("indices (links, union always-lists, BVH items)", &pad_to(&indices))?;
        let materials_buf = self.storage_buffer("materials", &pad_to(&materials))?;
        let lights_buf = self.storage_buffer("lights", &pad_to(lights))?;
        let unions = self.storage_buffer("unions", &pad_to(if bvh { &acc.unions[..] } else { &[] }))?;
        let bvh_buf = self.storage_buffer("bvh", &pad_to(if bvh { &acc.bvh.nodes[..] } else { &[] }))?;
        let meshes = self.storage_buffer("meshes", &pad_to(&layout::mesh_buffer(sdf)))?;
        let uniform = self.device.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some("params"),
            contents: bytemuck::bytes_of(params),
            usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
        });
        let buffer = |label, size, usage| self.buffer(label, size, usage);
        use wgpu::BufferUsages as U;
        let pixels_buf = buffer("pixels", pixel_bytes, U::STORAGE | U::COPY_SRC | U::COPY_DST);
        let staging = buffer("pixels read", pixel_bytes, U::MAP_READ | U::COPY_DST);
        let resumable = if self.stacks == Stacks::Scratch {
            let slots = params.slots.max(1) as u64;
            let scratch_bytes = slots * self.limits.scratch_words() as u64 * 4;
            self.check_size("scratch", scratch_bytes)?;
            let state_bytes = slots * self.state_size;
            self.check_size("states", state_bytes)?;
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
        let bytes = bound[..7].iter().map(|b| b.size()).sum::<u64>() + meshes.size();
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
