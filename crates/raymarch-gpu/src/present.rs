//! Presenting frames in a window: the render kernel's pixels are copied,
//! band by band, into a full-frame buffer on the device, and a tiny render
//! pass (`shaders/present.wgsl`) tone maps them onto the window's surface,
//! with an optional overlay blended on top. Nothing goes through the CPU
//! except screenshots ([`GpuRenderer::read_presented`]).

use crate::device::{block, buffer_entry};
use crate::error::GpuError;
use crate::layout::GpuPixel;
use crate::renderer::{GpuOptions, GpuRenderer};
use crate::upload::GpuScene;
use bytemuck::{Pod, Zeroable};
use raymarch::render::Film;
use std::time::Instant;

/// What the window shows of the frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum PresentMode {
    /// The tone-mapped colour.
    Color,
    /// Primary-ray step counts as a heatmap, hottest at `max` steps.
    Steps {
        /// Steps shown as the hottest colour.
        max: u32,
    },
}

#[repr(C)]
#[derive(Clone, Copy, Pod, Zeroable)]
struct PresentParams {
    width: u32,
    height: u32,
    mode: u32,
    overlay_rows: u32,
    heat_max: f32,
    srgb_target: u32,
    win_width: u32,
    win_height: u32,
}

/// Buffers for one frame size.
struct Targets {
    width: u32,
    height: u32,
    frame: wgpu::Buffer,
    overlay: wgpu::Buffer,
    staging: wgpu::Buffer,
    uniform: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
}

/// A window's surface and the pass that shows frames on it
/// ([`GpuRenderer::with_surface`]).
pub struct Presenter {
    surface: wgpu::Surface<'static>,
    config: wgpu::SurfaceConfiguration,
    pipeline: wgpu::RenderPipeline,
    layout: wgpu::BindGroupLayout,
    targets: Option<Targets>,
}

impl Presenter {
    /// The surface's size in pixels.
    pub fn size(&self) -> (u32, u32) {
        (self.config.width, self.config.height)
    }
}

impl GpuRenderer {
    /// Opens a device that can present to `target` (a window), compiles the
    /// render kernel and the present pass, and configures the surface at
    /// `width` × `height`.
    pub fn with_surface(
        opts: &GpuOptions,
        target: impl Into<wgpu::SurfaceTarget<'static>>,
        width: u32,
        height: u32,
    ) -> Result<(GpuRenderer, Presenter), GpuError> {
        let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
        let surface = instance
            .create_surface(target)
            .map_err(|e| GpuError::NoAdapter(format!("cannot create a surface for the window: {e}")))?;
        let gpu = GpuRenderer::with_instance(&instance, opts, Some(&surface))?;
        let mut config = surface
            .get_default_config(&gpu.device.adapter, width.max(1), height.max(1))
            .ok_or_else(|| GpuError::Device {
                adapter: gpu.adapter_info(),
                message: "the adapter cannot present to this window".into(),
            })?;
        // Prefer a format without sRGB encoding: the pass encodes as the PNG writer does.
        let caps = surface.get_capabilities(&gpu.device.adapter);
        if let Some(f) = caps.formats.iter().find(|f| !f.is_srgb()) {
            config.format = *f;
        }
        config.present_mode = wgpu::PresentMode::AutoNoVsync;
        let scope = gpu.device.push_error_scope(wgpu::ErrorFilter::Validation);
        surface.configure(&gpu.device, &config);
        let module = gpu.device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some("raymarch present"),
            source: wgpu::ShaderSource::Wgsl(include_str!("../shaders/present.wgsl").into()),
        });
        let entry = |binding, ty| buffer_entry(binding, wgpu::ShaderStages::FRAGMENT, ty);
        let read = wgpu::BufferBindingType::Storage { read_only: true };
        let layout = gpu.device.create_bind_group_layout(&wgpu::BindGroupLayoutDescriptor {
            label: Some("raymarch present"),
            entries: &[
                entry(0, wgpu::BufferBindingType::Uniform),
                entry(1, read),
                entry(2, read),
            ],
        });
        let pipeline_layout = gpu.device.create_pipeline_layout(&wgpu::PipelineLayoutDescriptor {
            label: Some("raymarch present"),
            bind_group_layouts: &[Some(&layout)],
            immediate_size: 0,
        });
        let pipeline = gpu.device.create_render_pipeline(&wgpu::RenderPipelineDescriptor {
            label: Some("raymarch present"),
            layout: Some(&pipeline_layout),
            vertex: wgpu::VertexState {
                module: &module,
                entry_point: Some("vs"),
                compilation_options: Default::default(),
                buffers: &[],
            },
            primitive: wgpu::PrimitiveState::default(),
            depth_stencil: None,
            multisample: wgpu::MultisampleState::default(),
            fragment: Some(wgpu::FragmentState {
                module: &module,
                entry_point: Some("fs"),
                compilation_options: Default::default(),
                targets: &[Some(wgpu::ColorTargetState {
                    format: config.format,
                    blend: None,
                    write_mask: wgpu::ColorWrites::ALL,
                })],
            }),
            multiview_mask: None,
            cache: None,
        });
        if let Some(e) = block(scope.pop()) {
            return Err(GpuError::Shader(format!("the present pass: {e}")));
        }
        let presenter = Presenter {
            surface,
            config,
            pipeline,
            layout,
            targets: None,
        };
        Ok((gpu, presenter))
    }

    /// Resizes the surface to the window's new size.
    pub fn resize(&self, p: &mut Presenter, width: u32, height: u32) {
        if width == 0 || height == 0 {
            return;
        }
        p.config.width = width;
        p.config.height = height;
        p.surface.configure(&self.device, &p.config);
    }

    fn targets(&self, p: &mut Presenter, width: u32, height: u32) {
        if p.targets
            .as_ref()
            .is_some_and(|t| t.width == width && t.height == height)
        {
            return;
        }
        let px = (width as u64 * height as u64).max(1);
        let buffer = |label, size, usage| self.device.buffer(label, size, usage);
        use wgpu::BufferUsages as U;
        let frame_bytes = px * std::mem::size_of::<GpuPixel>() as u64;
        let frame = buffer("frame", frame_bytes, U::STORAGE | U::COPY_DST | U::COPY_SRC);
        let staging = buffer("frame read", frame_bytes, U::MAP_READ | U::COPY_DST);
        let overlay = buffer("overlay", px * 4, U::STORAGE | U::COPY_DST);
        let uniform = buffer(
            "present params",
            std::mem::size_of::<PresentParams>() as u64,
            U::UNIFORM | U::COPY_DST,
        );
        let bind_group = self.device.create_bind_group(&wgpu::BindGroupDescriptor {
            label: Some("raymarch present"),
            layout: &p.layout,
            entries: &[
                wgpu::BindGroupEntry {
                    binding: 0,
                    resource: uniform.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 1,
                    resource: frame.as_entire_binding(),
                },
                wgpu::BindGroupEntry {
                    binding: 2,
                    resource: overlay.as_entire_binding(),
                },
            ],
        });
        p.targets = Some(Targets {
            width,
            height,
            frame,
            overlay,
            staging,
            uniform,
            bind_group,
        });
    }

    /// Renders a frame of the uploaded scene `s` into the presenter's frame
    /// buffer (not yet shown: see [`GpuRenderer::present`]); returns the
    /// frame's seconds, submit to completion. `aovs` fills the step counts
    /// of a multi-sample frame (one sample always has them).
    pub fn render_to(&mut self, s: &GpuScene, p: &mut Presenter, aovs: bool) -> Result<f64, GpuError> {
        let (w, h) = (s.params.width, s.params.height);
        self.targets(p, w, h);
        let Some(t) = p.targets.as_ref() else {
            return Err(GpuError::Gpu("no frame buffer".into()));
        };
        let start = Instant::now();
        let px = std::mem::size_of::<GpuPixel>() as u64;
        self.frame(s, aovs, |r, row0, rows| {
            let mut enc = r.device.create_command_encoder(&Default::default());
            enc.copy_buffer_to_buffer(
                &s.buffers.pixels,
                0,
                &t.frame,
                row0 as u64 * w as u64 * px,
                rows as u64 * w as u64 * px,
            );
            r.device.queue.submit([enc.finish()]);
            Ok(())
        })?;
        self.device.wait()?;
        Ok(start.elapsed().as_secs_f64())
    }

    /// Shows the last frame of [`GpuRenderer::render_to`] on the surface,
    /// with `overlay` (RGBA8 texels, row-major at the frame's width,
    /// covering its top rows) blended on top. A surface that is out of date
    /// is configured again and the frame skipped.
    pub fn present(&mut self, p: &mut Presenter, mode: PresentMode, overlay: Option<&[u32]>) -> Result<(), GpuError> {
        let Some(t) = p.targets.as_ref() else {
            return Ok(());
        };
        let w = t.width as usize;
        let rows = overlay
            .map(|o| (o.len() / w.max(1)).min(t.height as usize))
            .unwrap_or(0);
        if let Some(o) = overlay {
            self.device
                .queue
                .write_buffer(&t.overlay, 0, bytemuck::cast_slice(&o[..rows * w]));
        }
        let params = PresentParams {
            width: t.width,
            height: t.height,
            mode: matches!(mode, PresentMode::Steps { .. }) as u32,
            overlay_rows: rows as u32,
            heat_max: match mode {
                PresentMode::Steps { max } => max.max(1) as f32,
                PresentMode::Color => 1.0,
            },
            srgb_target: p.config.format.is_srgb() as u32,
            win_width: p.config.width,
            win_height: p.config.height,
        };
        self.device
            .queue
            .write_buffer(&t.uniform, 0, bytemuck::bytes_of(&params));
        let frame = match p.surface.get_current_texture() {
            wgpu::CurrentSurfaceTexture::Success(f) | wgpu::CurrentSurfaceTexture::Suboptimal(f) => f,
            wgpu::CurrentSurfaceTexture::Outdated | wgpu::CurrentSurfaceTexture::Lost => {
                p.surface.configure(&self.device, &p.config);
                return Ok(());
            }
            wgpu::CurrentSurfaceTexture::Timeout | wgpu::CurrentSurfaceTexture::Occluded => return Ok(()),
            wgpu::CurrentSurfaceTexture::Validation => {
                return Err(GpuError::Gpu("acquiring the window's surface failed validation".into()))
            }
        };
        let view = frame.texture.create_view(&Default::default());
        let mut enc = self.device.create_command_encoder(&Default::default());
        {
            let mut pass = enc.begin_render_pass(&wgpu::RenderPassDescriptor {
                label: Some("raymarch present"),
                color_attachments: &[Some(wgpu::RenderPassColorAttachment {
                    view: &view,
                    depth_slice: None,
                    resolve_target: None,
                    ops: wgpu::Operations {
                        load: wgpu::LoadOp::Clear(wgpu::Color::BLACK),
                        store: wgpu::StoreOp::Store,
                    },
                })],
                ..Default::default()
            });
            pass.set_pipeline(&p.pipeline);
            pass.set_bind_group(0, &t.bind_group, &[]);
            pass.draw(0..3, 0..1);
        }
        self.device.queue.submit([enc.finish()]);
        self.device.queue.present(frame);
        self.device.wait()
    }

    /// Reads the presenter's last frame back (colour, depth, normals, steps),
    /// e.g. for a screenshot.
    pub fn read_presented(&self, p: &Presenter) -> Result<Film, GpuError> {
        let Some(t) = p.targets.as_ref() else {
            return Err(GpuError::Gpu("no frame has been rendered".into()));
        };
        let size = t.width as u64 * t.height as u64 * std::mem::size_of::<GpuPixel>() as u64;
        let px: Vec<GpuPixel> = self.device.read_back(&t.frame, &t.staging, size)?;
        let mut film = Film::new(t.width, t.height);
        for (i, p) in px.iter().enumerate() {
            film.color[i] = glam::Vec3::from_array(p.color);
            film.depth[i] = p.depth;
            film.normal[i] = glam::Vec3::from_array(p.normal);
            film.steps[i] = p.steps;
        }
        Ok(film)
    }
}
