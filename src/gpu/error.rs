//! The GPU path's errors, and the error scopes that turn wgpu's reports into them.

/// GPU failures, each reported as an error rather than a panic or a hang.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No usable adapter (or none matching WGPU_ADAPTER_NAME).
    #[error("{0}")]
    NoAdapter(String),
    /// The adapter refused to create a device.
    #[error("could not create a device on {adapter}: {message}")]
    RequestDevice { adapter: String, message: String },
    /// wgpu reported a validation error (a bug in dexmap, or a limit it did not respect).
    #[error("GPU validation error: {0}")]
    Validation(String),
    /// The device ran out of memory.
    #[error("GPU out of memory: {0}")]
    OutOfMemory(String),
    /// Another error reported by wgpu.
    #[error("GPU internal error: {0}")]
    Internal(String),
    /// The device was lost (driver reset, GPU removed).
    #[error("GPU device lost: {0}")]
    DeviceLost(String),
    /// The GPU did not finish in time.
    #[error("GPU work did not finish within {0} s (set DEXMAP_GPU_TIMEOUT to wait longer)")]
    Timeout(f64),
    /// The driver's shader compiler did not finish in time.
    #[error("the GPU driver did not finish compiling dexmap's shaders within {0} s (set DEXMAP_GPU_TIMEOUT to wait longer, or use --backend cpu)")]
    CompileTimeout(f64),
    /// An environment setting has a value dexmap cannot use.
    #[error("{name} = '{value}' is out of range: {name} must be {range}")]
    BadSetting {
        name: &'static str,
        value: String,
        range: &'static str,
    },
    /// Reading results back failed.
    #[error("could not read GPU results back: {0}")]
    Readback(String),
    /// A setting asked for what the adapter does not offer.
    #[error("{setting} asks for {wanted}, which {adapter} does not offer")]
    Unsupported {
        setting: &'static str,
        wanted: &'static str,
        adapter: String,
    },
}

impl From<wgpu::Error> for GpuError {
    fn from(e: wgpu::Error) -> Self {
        match e {
            wgpu::Error::OutOfMemory { .. } => GpuError::OutOfMemory(e.to_string()),
            wgpu::Error::Validation { description, .. } => GpuError::Validation(description),
            wgpu::Error::Internal { description, .. } => GpuError::Internal(description),
        }
    }
}

/// Runs `f` inside out-of-memory and validation error scopes and returns the first error.
pub(super) fn scoped<T>(device: &wgpu::Device, f: impl FnOnce() -> T) -> Result<T, GpuError> {
    let oom = device.push_error_scope(wgpu::ErrorFilter::OutOfMemory);
    let validation = device.push_error_scope(wgpu::ErrorFilter::Validation);
    let out = f();
    let v = pollster::block_on(validation.pop());
    let o = pollster::block_on(oom.pop());
    match v.or(o) {
        Some(e) => Err(e.into()),
        None => Ok(out),
    }
}
