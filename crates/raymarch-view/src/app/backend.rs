//! Who draws the frames: the GPU renders into the window's wgpu surface;
//! the CPU renders coarse while the view changes and refines while it is
//! still, presented with softbuffer. `auto` is [`choose_backend`].

use super::App;
use crate::{BackendKind, ViewError};
use raymarch::accel::AccelKind;
use raymarch::render::{self, Film, RenderOptions};
use raymarch_gpu::{choose_backend, Auto, AutoNotice, GpuOptions, GpuRenderer, GpuScene, PresentMode, Presenter};
use std::num::NonZeroU32;
use std::sync::Arc;
use std::time::Instant;
use winit::window::Window;

/// The CPU renderer and the window's softbuffer.
pub(super) struct Cpu {
    pub(super) _context: softbuffer::Context<Arc<Window>>,
    pub(super) surface: softbuffer::Surface<Arc<Window>, Arc<Window>>,
    /// The last film and the divisor of the window size it was rendered at.
    pub(super) film: Option<(Film, u32)>,
}

/// The GPU renderer, the window's surface, and the scene as uploaded.
pub(super) struct Gpu {
    pub(super) gpu: GpuRenderer,
    pub(super) presenter: Presenter,
    pub(super) uploaded: Option<GpuScene>,
}

/// The renderer the window got ([`App::start_renderer`]).
pub(super) enum Renderer {
    Cpu(Box<Cpu>),
    Gpu(Box<Gpu>),
}

impl App {
    /// Opens the renderer `--backend` asks for on `window`.
    pub(super) fn start_renderer(&mut self, window: Arc<Window>) -> Result<Renderer, ViewError> {
        let (w, h) = self.size();
        let cpu = |window: Arc<Window>| -> Result<Renderer, ViewError> {
            let context = softbuffer::Context::new(window.clone())
                .map_err(|e| ViewError::Backend(format!("CPU backend: {e}")))?;
            let surface = softbuffer::Surface::new(&context, window)
                .map_err(|e| ViewError::Backend(format!("CPU backend: {e}")))?;
            Ok(Renderer::Cpu(Box::new(Cpu {
                _context: context,
                surface,
                film: None,
            })))
        };
        let gpu = |window: Arc<Window>, opts: &GpuOptions| {
            GpuRenderer::with_surface(opts, window, w, h).map(|(gpu, presenter)| {
                Renderer::Gpu(Box::new(Gpu {
                    gpu,
                    presenter,
                    uploaded: None,
                }))
            })
        };
        match self.opts.backend {
            BackendKind::Cpu => cpu(window),
            BackendKind::Gpu => {
                gpu(window, &GpuOptions::default()).map_err(|e| ViewError::Backend(format!("GPU backend: {e}")))
            }
            // A software adapter is slower than the CPU backend (`--backend gpu` uses it anyway).
            BackendKind::Auto => match choose_backend(|opts| gpu(window.clone(), opts)) {
                Auto::Gpu(r) => Ok(r),
                Auto::Cpu(why) => {
                    eprintln!("{}", AutoNotice::UsingCpu(&why));
                    cpu(window)
                }
            },
        }
    }

    pub(super) fn is_gpu(&self) -> bool {
        matches!(self.renderer, Some(Renderer::Gpu(_)))
    }

    pub(super) fn backend_name(&self) -> String {
        match &self.renderer {
            Some(Renderer::Gpu(g)) => format!("gpu {}", g.gpu.adapter_info()),
            Some(Renderer::Cpu(_)) => "cpu".into(),
            None => "none".into(),
        }
    }

    /// The accelerator the renderer can use: the GPU has no kdtree.
    pub(super) fn effective_accel(&self) -> AccelKind {
        if self.is_gpu() && self.accel == AccelKind::Kdtree {
            AccelKind::Bvh
        } else {
            self.accel
        }
    }

    /// Renders the window's `width` × `height` divided by `div` into
    /// `film` (whose memory a frame of the same size reuses).
    pub(super) fn cpu_render(&mut self, width: u32, height: u32, div: u32, film: &mut Film) -> Result<(), ViewError> {
        let (rw, rh) = (width.div_ceil(div), height.div_ceil(div));
        let settings = self.settings(rw, rh, div == 1);
        let opts = RenderOptions {
            aovs: self.heat,
            ..Default::default()
        };
        let start = Instant::now();
        render::render_into(&self.scene, &self.sdf, &settings, &opts, film)
            .map_err(|e| ViewError::Frame(e.to_string()))?;
        self.render_seconds = start.elapsed().as_secs_f64();
        Ok(())
    }

    /// One CPU frame: coarse while the view changes, twice finer each
    /// frame while it is still, until full resolution.
    pub(super) fn cpu_frame(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let Some(Renderer::Cpu(cpu)) = &self.renderer else {
            return Ok(());
        };
        let shown = cpu
            .film
            .as_ref()
            .map(|(f, d)| (*d, f.width == w.div_ceil(*d) && f.height == h.div_ceil(*d)));
        let div = match shown {
            _ if self.dirty => self.opts.cpu_scale,
            Some((d, true)) if d > 1 => (d / 2).max(1),
            Some((_, true)) => 0,
            _ => self.opts.cpu_scale,
        };
        self.dirty = false;
        if div > 0 {
            // The last film's memory, for a frame of its size (a failed
            // frame leaves none shown).
            let last = match &mut self.renderer {
                Some(Renderer::Cpu(cpu)) => cpu.film.take(),
                _ => None,
            };
            let mut film = last.map_or_else(|| Film::new(0, 0), |(f, _)| f);
            self.cpu_render(w, h, div, &mut film)?;
            if let Some(Renderer::Cpu(cpu)) = &mut self.renderer {
                cpu.film = Some((film, div));
            }
        }
        self.cpu_present()
    }

    pub(super) fn cpu_present(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let Some(Renderer::Cpu(cpu)) = &self.renderer else {
            return Ok(());
        };
        let Some((film, _)) = &cpu.film else { return Ok(()) };
        let mut rgb = self.image(film, w, h);
        if let Some(o) = self.overlay_for(w, h, film.width, film.height) {
            o.blend_onto(&mut rgb);
        }
        let Some(Renderer::Cpu(cpu)) = &mut self.renderer else {
            return Ok(());
        };
        let (Some(nw), Some(nh)) = (NonZeroU32::new(w), NonZeroU32::new(h)) else {
            return Ok(());
        };
        cpu.surface
            .resize(nw, nh)
            .map_err(|e| ViewError::Frame(e.to_string()))?;
        let mut buf = cpu.surface.buffer_mut().map_err(|e| ViewError::Frame(e.to_string()))?;
        for (d, s) in buf.iter_mut().zip(rgb.chunks_exact(3)) {
            *d = (s[0] as u32) << 16 | (s[1] as u32) << 8 | s[2] as u32;
        }
        buf.present().map_err(|e| ViewError::Frame(e.to_string()))
    }

    pub(super) fn gpu_frame(&mut self) -> Result<(), ViewError> {
        let (w, h) = self.size();
        let settings = self.settings(w, h, true);
        let mode = if self.heat {
            PresentMode::Steps { max: self.heat_max() }
        } else {
            PresentMode::Color
        };
        let overlay = self.overlay_for(w, h, w, h);
        self.dirty = false;
        let Some(Renderer::Gpu(g)) = &mut self.renderer else {
            return Ok(());
        };
        let gpu_err = |e: raymarch_gpu::GpuError| ViewError::Frame(format!("GPU: {e}"));
        let fresh = match &mut g.uploaded {
            Some(s) => g.gpu.refresh(s, &self.scene, &self.sdf, &settings).map_err(gpu_err)?,
            None => false,
        };
        if !fresh {
            g.uploaded = Some(g.gpu.upload(&self.scene, &self.sdf, &settings).map_err(gpu_err)?);
        }
        let Some(s) = &g.uploaded else { return Ok(()) };
        self.render_seconds = g
            .gpu
            .render_to(s, &mut g.presenter, self.heat && settings.samples > 1)
            .map_err(gpu_err)?;
        g.gpu
            .present(&mut g.presenter, mode, overlay.as_ref().map(|o| &o.texels[..]))
            .map_err(gpu_err)
    }

    /// The film the window shows, at full resolution (the CPU renders it
    /// when what it shows is coarser or out of date).
    pub(super) fn shown_film(&mut self) -> Result<Film, ViewError> {
        let (w, h) = self.size();
        Ok(match &self.renderer {
            Some(Renderer::Gpu(g)) => g
                .gpu
                .read_presented(&g.presenter)
                .map_err(|e| ViewError::Frame(format!("GPU: {e}")))?,
            Some(Renderer::Cpu(cpu)) => match &cpu.film {
                Some((f, 1)) if !self.dirty && f.width == w && f.height == h => f.clone(),
                _ => {
                    let mut f = Film::new(0, 0);
                    self.cpu_render(w, h, 1, &mut f)?;
                    if let Some(Renderer::Cpu(cpu)) = &mut self.renderer {
                        cpu.film = Some((f.clone(), 1));
                    }
                    f
                }
            },
            None => return Err(ViewError::Frame("no frame to write".into())),
        })
    }
}
