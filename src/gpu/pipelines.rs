//! Compiling a mechanism's shader entry points (off the caller's thread, under the GPU timeout),
//! and the pool of buffers the reduce dispatches reuse.

use super::error::scoped;
use super::shaders::{self, KernelShape};
use super::GpuError;
use crate::mechanism::MechanismKind;
use std::time::Duration;

/// Buffers kept between dispatches, by label: a batch that fits in the one it finds reuses it,
/// and a larger batch replaces it with one of the next power of two bytes, so that a sweep of
/// many batches allocates each buffer a few times rather than once per batch.
#[derive(Default)]
pub(super) struct BufferPool {
    buffers: Vec<(&'static str, wgpu::Buffer)>,
}

impl BufferPool {
    /// The buffer `label` with at least `size` bytes and `usage` (rounded up to a power of
    /// two, but never past what the device may bind, so that rounding cannot fail a batch
    /// that fits).
    pub(super) fn get(
        &mut self,
        device: &wgpu::Device,
        label: &'static str,
        size: u64,
        usage: wgpu::BufferUsages,
    ) -> wgpu::Buffer {
        let limits = device.limits();
        let cap = if usage.contains(wgpu::BufferUsages::UNIFORM) {
            limits.max_uniform_buffer_binding_size
        } else {
            limits.max_storage_buffer_binding_size
        }
        .min(limits.max_buffer_size);
        let size = size.max(256).next_power_of_two().min(cap).max(size);
        let slot = self.buffers.iter().position(|(l, _)| *l == label);
        if let Some(i) = slot {
            let b = &self.buffers[i].1;
            if b.size() >= size && b.usage() == usage {
                return b.clone();
            }
            self.buffers.swap_remove(i).1.destroy();
        }
        let buffer = device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size,
            usage,
            mapped_at_creation: false,
        });
        self.buffers.push((label, buffer.clone()));
        buffer
    }
}

/// One entry point of a mechanism's module, compiled in an error scope.
fn compile(
    device: &wgpu::Device,
    kind: MechanismKind,
    module_name: &str,
    entry: &str,
    shape: KernelShape,
) -> Result<wgpu::ComputePipeline, GpuError> {
    scoped(device, || {
        let module = device.create_shader_module(wgpu::ShaderModuleDescriptor {
            label: Some(entry),
            source: wgpu::ShaderSource::Wgsl(shaders::module(kind, module_name, shape).into()),
        });
        device.create_compute_pipeline(&wgpu::ComputePipelineDescriptor {
            label: Some(entry),
            layout: None,
            module: &module,
            entry_point: Some(entry),
            compilation_options: Default::default(),
            cache: None,
        })
    })
}

/// Set when a shader compile is left running on its thread past the timeout ([`compile_all`]):
/// the driver is still inside its compiler, so the process must end without the C library's exit
/// handlers, which would tear the compiler down under that thread (seen as a crash at exit on
/// lavapipe). `cli::exit` reads it.
static COMPILE_ABANDONED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);

/// Whether a shader compile was left running past the timeout (see `COMPILE_ABANDONED`).
pub fn compile_abandoned() -> bool {
    COMPILE_ABANDONED.load(std::sync::atomic::Ordering::SeqCst)
}

/// Entry points (module, entry) of a mechanism's modules, compiled on a thread of their own and
/// waited for up to `timeout`: a driver's shader compiler can take minutes (a GL compile of these
/// kernels was seen to take 171 s), and the timeout that bounds any GPU work bounds it too. A
/// compile past the timeout is left to finish on its thread; the caller gets the error.
pub(super) fn compile_all(
    device: &wgpu::Device,
    kind: MechanismKind,
    entries: &[(&'static str, &'static str)],
    shape: KernelShape,
    timeout: Duration,
) -> Result<Vec<wgpu::ComputePipeline>, GpuError> {
    let (device, entries) = (device.clone(), entries.to_vec());
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let compiled: Result<Vec<_>, GpuError> = entries
            .iter()
            .map(|&(module_name, entry)| compile(&device, kind, module_name, entry, shape))
            .collect();
        // The receiver is gone when the wait timed out: nobody needs the pipelines then.
        let _ = tx.send(compiled);
    });
    match rx.recv_timeout(timeout) {
        Ok(compiled) => compiled,
        Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
            COMPILE_ABANDONED.store(true, std::sync::atomic::Ordering::SeqCst);
            Err(GpuError::CompileTimeout(timeout.as_secs_f64()))
        }
        Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => Err(GpuError::Internal(
            "the shader compiling thread stopped without a result".into(),
        )),
    }
}
