//! Finding a wgpu adapter: `WGPU_BACKEND` picks the backends (through wgpu's own env handling) and
//! `WGPU_ADAPTER_NAME` a name; otherwise the most capable adapter that can run compute shaders.

use super::GpuError;
use serde::Serialize;

/// What `dexmap info` shows of an adapter.
#[derive(Debug, Clone, Serialize)]
pub struct AdapterSummary {
    pub name: String,
    pub backend: String,
    pub device_type: String,
    pub driver: String,
    pub compute: bool,
    pub max_storage_buffer_binding_size: u64,
    pub max_buffer_size: u64,
    pub max_compute_workgroups_per_dimension: u32,
    pub max_compute_invocations_per_workgroup: u32,
    pub max_compute_workgroup_storage_size: u32,
    pub max_storage_buffers_per_shader_stage: u32,
    /// Voxels per thread the reduce kernel takes on it: `DEXMAP_VOXELS_PER_THREAD` where set, else
    /// the adapter's default (`crate::gpu::shaders::voxels_per_thread`).
    pub voxels_per_thread: u32,
    /// The subgroup sizes it reports (min, max), and whether the reduce kernel adds its sums by
    /// subgroup operations on it: `DEXMAP_SUBGROUPS` where set (1 where the adapter has none is
    /// an error of the evaluator, shown as false here), else where it offers them
    /// ([`super::has_subgroups`]).
    pub subgroup_sizes: [u32; 2],
    pub subgroups: bool,
}

pub fn summary(adapter: &wgpu::Adapter) -> AdapterSummary {
    let info = adapter.get_info();
    // As the evaluator would take it; `DEXMAP_SUBGROUPS=1` where the adapter has none (its
    // error) is shown as the tree.
    let (vpt, subgroups) = (
        super::voxels_per_thread_setting().ok().flatten(),
        super::subgroups_setting().ok().flatten(),
    );
    let shape = super::kernel_shape(adapter, vpt, subgroups)
        .or_else(|_| super::kernel_shape(adapter, vpt, Some(false)))
        .expect("the tree is always offered");
    let limits = adapter.limits();
    AdapterSummary {
        name: info.name,
        backend: format!("{:?}", info.backend),
        device_type: format!("{:?}", info.device_type),
        driver: format!("{} {}", info.driver, info.driver_info)
            .trim()
            .to_string(),
        compute: supports_compute(adapter),
        max_storage_buffer_binding_size: limits.max_storage_buffer_binding_size,
        max_buffer_size: limits.max_buffer_size,
        max_compute_workgroups_per_dimension: limits.max_compute_workgroups_per_dimension,
        max_compute_invocations_per_workgroup: limits.max_compute_invocations_per_workgroup,
        max_compute_workgroup_storage_size: limits.max_compute_workgroup_storage_size,
        max_storage_buffers_per_shader_stage: limits.max_storage_buffers_per_shader_stage,
        voxels_per_thread: shape.voxels_per_thread,
        subgroup_sizes: [info.subgroup_min_size, info.subgroup_max_size],
        subgroups: shape.subgroups,
    }
}

fn supports_compute(adapter: &wgpu::Adapter) -> bool {
    let caps = adapter.get_downlevel_capabilities();
    let limits = adapter.limits();
    caps.flags.contains(wgpu::DownlevelFlags::COMPUTE_SHADERS)
        && limits.max_compute_invocations_per_workgroup >= 256
        && limits.max_storage_buffers_per_shader_stage >= 3
        && limits.max_compute_workgroup_storage_size >= 16 * 1024
}

/// The instance, honouring WGPU_BACKEND and the other variables wgpu reads.
pub fn instance() -> wgpu::Instance {
    wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env())
}

/// Every adapter of the instance's backends.
pub fn all_adapters(instance: &wgpu::Instance) -> Vec<wgpu::Adapter> {
    pollster::block_on(instance.enumerate_adapters(wgpu::Backends::all()))
}

fn rank(adapter: &wgpu::Adapter) -> (u8, u8) {
    let info = adapter.get_info();
    let kind = match info.device_type {
        wgpu::DeviceType::DiscreteGpu => 0,
        wgpu::DeviceType::IntegratedGpu => 1,
        wgpu::DeviceType::VirtualGpu => 2,
        wgpu::DeviceType::Cpu => 3,
        wgpu::DeviceType::Other => 4,
    };
    let backend = match info.backend {
        wgpu::Backend::Vulkan | wgpu::Backend::Metal | wgpu::Backend::Dx12 => 0,
        _ => 1,
    };
    (kind, backend)
}

/// Whether `--backend auto` takes this adapter: a software rasteriser (lavapipe, llvmpipe) is
/// slower than the CPU path on the same cores, so only when WGPU_ADAPTER_NAME asks for it.
pub fn auto_takes(adapter: &wgpu::Adapter) -> bool {
    adapter.get_info().device_type != wgpu::DeviceType::Cpu
        || std::env::var_os("WGPU_ADAPTER_NAME").is_some()
}

/// The names wgpu takes in `WGPU_BACKEND` (wgpu ignores any other with a log line nobody sees).
const BACKEND_NAMES: [&str; 11] = [
    "vulkan", "vk", "dx12", "d3d12", "metal", "mtl", "opengl", "gles", "gl", "webgpu", "noop",
];

/// Refuses a `WGPU_BACKEND` that names no backend wgpu knows: it would find no adapter and
/// send the user after the wrong fix.
pub fn check_backend_env() -> Result<(), GpuError> {
    let Some(raw) = std::env::var_os("WGPU_BACKEND") else {
        return Ok(());
    };
    let text = raw.to_string_lossy().into_owned();
    let known = |t: &str| BACKEND_NAMES.contains(&t.trim().to_lowercase().as_str());
    if text.split(',').all(known) {
        Ok(())
    } else {
        Err(GpuError::BadSetting {
            name: "WGPU_BACKEND",
            value: text,
            range: "a comma-separated list of vulkan, gl, metal, dx12 or webgpu",
        })
    }
}

/// The adapter dexmap uses: the first whose name contains WGPU_ADAPTER_NAME (case-insensitive)
/// when that is set, else the best-ranked adapter that can run the compute shaders.
pub fn choose(adapters: Vec<wgpu::Adapter>) -> Result<wgpu::Adapter, GpuError> {
    check_backend_env()?;
    let names: Vec<String> = adapters
        .iter()
        .map(|a| {
            let i = a.get_info();
            format!("{} ({:?})", i.name, i.backend)
        })
        .collect();
    let mut usable: Vec<wgpu::Adapter> = adapters.into_iter().filter(supports_compute).collect();
    if let Ok(wanted) = std::env::var("WGPU_ADAPTER_NAME") {
        let wanted_lower = wanted.to_lowercase();
        return usable
            .into_iter()
            .find(|a| a.get_info().name.to_lowercase().contains(&wanted_lower))
            .ok_or_else(|| {
                GpuError::NoAdapter(format!(
                    "no adapter with compute support matches WGPU_ADAPTER_NAME={wanted}; found: {}",
                    list_or_none(&names)
                ))
            });
    }
    usable.sort_by_key(rank);
    let hint = match std::env::var("WGPU_BACKEND") {
        Ok(b) if !b.to_lowercase().contains("vulkan") && !b.to_lowercase().contains("vk") => {
            format!("; WGPU_BACKEND={b} limits the search to those backends")
        }
        _ => {
            "; on Debian, `apt-get install mesa-vulkan-drivers` gives the lavapipe software adapter"
                .to_string()
        }
    };
    usable.into_iter().next().ok_or_else(|| {
        GpuError::NoAdapter(format!(
            "no adapter with compute shaders was found (adapters seen: {}){hint}",
            list_or_none(&names)
        ))
    })
}

fn list_or_none(names: &[String]) -> String {
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}
