//! The bottom of the GPU crate: the wgpu adapter, device and queue, the
//! device's limits, buffers made on it (sized against those limits),
//! errors the driver reports, and read-back. It knows nothing of scenes,
//! shaders or frames.

use crate::error::GpuError;
use std::sync::{mpsc, Arc, Mutex};

/// Waits for a wgpu future (adapter and device requests, error scopes).
pub(crate) fn block<F: std::future::Future>(f: F) -> F::Output {
    pollster::block_on(f)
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

/// How to choose the adapter and open the device.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Request {
    /// Lowers the storage-binding and buffer-size limits to this many bytes.
    pub max_buffer_bytes: Option<u64>,
    /// Prefer a low-power adapter over a discrete GPU.
    pub low_power: bool,
    /// Refuse software drivers with [`GpuError::SoftwareOnly`].
    pub hardware_only: bool,
}

/// An open device: adapter, device and queue, and the errors the driver
/// reported that nobody has taken yet. It reads as the `wgpu::Device`
/// (`create_*`, `limits`, error scopes).
pub(crate) struct Device {
    pub adapter: wgpu::Adapter,
    device: wgpu::Device,
    pub queue: wgpu::Queue,
    info: wgpu::AdapterInfo,
    errors: Arc<Mutex<Vec<String>>>,
}

impl std::ops::Deref for Device {
    type Target = wgpu::Device;
    fn deref(&self) -> &wgpu::Device {
        &self.device
    }
}

fn describe(info: &wgpu::AdapterInfo) -> String {
    format!("{} ({:?}, {:?})", info.name, info.backend, info.device_type)
}

impl Device {
    /// Opens the best adapter of `instance` (a discrete GPU first, unless
    /// `low_power`; a software driver such as lavapipe last) that can
    /// present to `surface` when given, with timestamp queries when it has them.
    pub fn open(
        instance: &wgpu::Instance,
        request: &Request,
        surface: Option<&wgpu::Surface<'_>>,
    ) -> Result<Device, GpuError> {
        let power = if request.low_power {
            wgpu::PowerPreference::LowPower
        } else {
            wgpu::PowerPreference::HighPerformance
        };
        let adapter_for = |fallback| {
            block(instance.request_adapter(&wgpu::RequestAdapterOptions {
                power_preference: power,
                force_fallback_adapter: fallback,
                compatible_surface: surface,
                ..Default::default()
            }))
        };
        let adapter = match adapter_for(false) {
            Ok(a) => a,
            Err(e) => adapter_for(true).map_err(|_| GpuError::NoAdapter(e.to_string()))?,
        };
        let info = adapter.get_info();
        if request.hardware_only && info.device_type == wgpu::DeviceType::Cpu {
            return Err(GpuError::SoftwareOnly(describe(&info)));
        }
        let mut limits = adapter.limits();
        if let Some(max) = request.max_buffer_bytes {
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
        Ok(Device {
            adapter,
            device,
            queue,
            info,
            errors,
        })
    }

    /// The adapter: name, backend and device type.
    pub fn adapter_info(&self) -> String {
        describe(&self.info)
    }

    /// True on a software driver (lavapipe, llvmpipe, SwiftShader).
    pub fn is_software(&self) -> bool {
        self.info.device_type == wgpu::DeviceType::Cpu
    }

    /// True when the device was opened with timestamp queries.
    pub fn has_timestamps(&self) -> bool {
        self.features().contains(wgpu::Features::TIMESTAMP_QUERY)
    }

    /// The error the device reported since the last call, if any.
    pub fn take_error(&self) -> Result<(), GpuError> {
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

    /// Refuses a `buffer` of `size` bytes that the device's limits do not allow.
    pub fn check_size(&self, buffer: &'static str, size: u64) -> Result<(), GpuError> {
        let l = self.limits();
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

    /// An uninitialized buffer.
    pub fn buffer(&self, label: &str, size: u64, usage: wgpu::BufferUsages) -> wgpu::Buffer {
        self.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        })
    }

    /// A storage buffer holding `bytes` (also usable as `usage`), within the device's limits.
    pub fn storage_buffer(
        &self,
        name: &'static str,
        bytes: &[u8],
        usage: wgpu::BufferUsages,
    ) -> Result<wgpu::Buffer, GpuError> {
        use wgpu::util::DeviceExt;
        self.check_size(name, bytes.len() as u64)?;
        Ok(self.create_buffer_init(&wgpu::util::BufferInitDescriptor {
            label: Some(name),
            contents: bytes,
            usage: wgpu::BufferUsages::STORAGE | usage,
        }))
    }

    /// Waits until the device is idle; returns the error it reported meanwhile.
    pub fn wait(&self) -> Result<(), GpuError> {
        self.poll(wgpu::PollType::wait_indefinitely())
            .map_err(|e| GpuError::Gpu(e.to_string()))?;
        self.take_error()
    }

    /// The first `size` bytes of the mappable buffer `b`.
    pub fn read_buffer(&self, b: &wgpu::Buffer, size: u64) -> Result<Vec<u8>, GpuError> {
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

    /// Copies the first `size` bytes of `src` into the mappable `staging`
    /// buffer and reads them as records of `T`.
    pub fn read_back<T: bytemuck::Pod>(
        &self,
        src: &wgpu::Buffer,
        staging: &wgpu::Buffer,
        size: u64,
    ) -> Result<Vec<T>, GpuError> {
        let mut enc = self.create_command_encoder(&Default::default());
        enc.copy_buffer_to_buffer(src, 0, staging, 0, size);
        self.queue.submit([enc.finish()]);
        Ok(bytemuck::pod_collect_to_vec(&self.read_buffer(staging, size)?))
    }
}
