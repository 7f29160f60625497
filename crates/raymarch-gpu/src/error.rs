//! What can go wrong on the GPU path. Nothing here panics: every failure of
//! the adapter, the device, the shader, the limits or the scene comes back
//! as a [`GpuError`].

use raymarch::render::RenderError;

/// Why the GPU backend could not render.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No adapter (GPU or software Vulkan driver) was found.
    #[error(
        "no GPU adapter found ({0}); install a Vulkan driver (on Debian, `mesa-vulkan-drivers` provides \
         the lavapipe software driver) or use the CPU backend"
    )]
    NoAdapter(String),
    /// Only a software driver was found, and [`crate::GpuOptions::hardware_only`] was asked.
    #[error("only a software GPU adapter was found ({0})")]
    SoftwareOnly(String),
    /// The adapter refused to open a device.
    #[error("cannot open a device on {adapter}: {message}")]
    Device {
        /// The adapter, as [`crate::GpuRenderer::adapter_info`] names it.
        adapter: String,
        /// The driver's reason.
        message: String,
    },
    /// The WGSL shader did not compile (a bug in this crate, or a driver bug).
    #[error("the render shader did not compile: {0}")]
    Shader(String),
    /// A buffer is larger than the device allows.
    #[error("the {buffer} buffer needs {size} bytes, more than the device's {limit_name} of {limit} bytes")]
    BufferLimit {
        /// Which buffer: `nodes`, `indices`, `materials`, `lights`, `unions`, `bvh`, `meshes` or `pixels`.
        buffer: &'static str,
        /// Its size in bytes.
        size: u64,
        /// The limit in bytes.
        limit: u64,
        /// The name of the limit (`max_storage_buffer_binding_size` or `max_buffer_size`).
        limit_name: &'static str,
    },
    /// The scene is nested deeper than the shader's fixed-size stacks hold.
    #[error("the scene needs {needed} {what}, but the GPU shader holds at most {limit}")]
    TooDeep {
        /// What ran out, e.g. "levels of operator nesting".
        what: &'static str,
        /// What the scene needs.
        needed: u32,
        /// What the shader holds.
        limit: u32,
    },
    /// The compiled scene is not well formed (an index out of range, a cycle).
    #[error("the compiled scene is invalid: {0}")]
    InvalidScene(String),
    /// The scene uses something the GPU backend does not implement.
    #[error("not supported on the GPU: {0}")]
    Unsupported(String),
    /// A render setting or the camera is out of range (the same checks as the CPU renderer).
    #[error(transparent)]
    Settings(#[from] RenderError),
    /// The device reported an error while rendering (validation, out of memory, device lost).
    #[error("GPU error: {0}")]
    Gpu(String),
}

impl GpuError {
    /// True when this scene (or accelerator) cannot run on this device
    /// although the device works: unsupported, too deep for the stacks, or
    /// over a buffer limit. `--backend auto` then renders on the CPU, and
    /// `raymarch bench` skips the case.
    pub fn is_unsupported_scene(&self) -> bool {
        matches!(
            self,
            GpuError::Unsupported(_) | GpuError::TooDeep { .. } | GpuError::BufferLimit { .. }
        )
    }

    /// Why `--backend auto` did not take the GPU, in a few words.
    pub fn why_not(&self) -> String {
        match self {
            GpuError::NoAdapter(_) => "no GPU adapter found".into(),
            e => e.to_string(),
        }
    }
}
