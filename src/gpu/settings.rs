//! The settings the GPU path reads from the environment, each checked into a value or refused
//! with the variable's name and its allowed range.

use super::adapter;
use super::shaders::{self, KernelShape, WORKGROUP_SIZE};
use super::GpuError;
use std::time::Duration;

/// Checks every setting the GPU path reads from the environment (`WGPU_BACKEND`,
/// `DEXMAP_GPU_TIMEOUT`, `DEXMAP_SUBGROUPS`, `DEXMAP_VOXELS_PER_THREAD`) before an adapter is
/// sought, so that a bad value is refused even where `--backend auto` would have fallen back
/// to the CPU (and the value been ignored without a word).
pub fn check_settings() -> Result<(), GpuError> {
    adapter::check_backend_env()?;
    gpu_timeout()?;
    subgroups_setting()?;
    voxels_per_thread_setting()?;
    Ok(())
}

/// How long to wait for the GPU: `DEXMAP_GPU_TIMEOUT` seconds (fractions honoured), 600 when
/// unset; any other value than a number from 0 to 10⁶ is refused rather than ignored.
pub fn gpu_timeout() -> Result<Duration, GpuError> {
    let Some(raw) = std::env::var_os("DEXMAP_GPU_TIMEOUT") else {
        return Ok(Duration::from_secs(600));
    };
    let text = raw.to_string_lossy().into_owned();
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && (0.0..=1e6).contains(&v) => Ok(Duration::from_secs_f64(v)),
        _ => Err(GpuError::BadSetting {
            name: "DEXMAP_GPU_TIMEOUT",
            value: text,
            range: "a number of seconds from 0 to 1000000 (fractions allowed)",
        }),
    }
}

/// Whether the adapter offers the subgroup operations `reduce_subgroups.wgsl` needs: the
/// feature, with subgroups of at least [`shaders::MIN_SUBGROUP_SIZE`] invocations.
pub fn has_subgroups(adapter: &wgpu::Adapter) -> bool {
    adapter.features().contains(wgpu::Features::SUBGROUP)
        && adapter.get_info().subgroup_min_size >= shaders::MIN_SUBGROUP_SIZE
}

/// The reduce kernel's sums when `DEXMAP_SUBGROUPS` sets them (0: the tree in workgroup memory,
/// 1: subgroup operations, an error where the adapter has none), else None: subgroups where the
/// adapter offers them.
pub fn subgroups_setting() -> Result<Option<bool>, GpuError> {
    let Some(raw) = std::env::var_os("DEXMAP_SUBGROUPS") else {
        return Ok(None);
    };
    let text = raw.to_string_lossy().into_owned();
    match text.trim() {
        "0" => Ok(Some(false)),
        "1" => Ok(Some(true)),
        _ => Err(GpuError::BadSetting {
            name: "DEXMAP_SUBGROUPS",
            value: text,
            range: "0 (sums by a tree in workgroup memory) or 1 (by subgroup operations)",
        }),
    }
}

/// The most voxels per thread: a workgroup's feasible count, each voxel counted at most twice,
/// must fit the 16 bits `reduce.wgsl` packs it in (2 · 256 · 64 = 32 768 < 65 536; 128 could
/// overflow into the boundary count), and `refine` packs a boundary voxel's place in its
/// thread's list in 6 bits.
pub const MAX_VOXELS_PER_THREAD: u32 = 64;
const _: () =
    assert!(MAX_VOXELS_PER_THREAD <= 64 && 2 * WORKGROUP_SIZE * MAX_VOXELS_PER_THREAD < 1 << 16);

/// The reduce kernel's voxels per thread when `DEXMAP_VOXELS_PER_THREAD` sets it (a whole number
/// from 1 to 64; for measuring the kernel's shapes on a card), else None: the adapter's default.
pub fn voxels_per_thread_setting() -> Result<Option<u32>, GpuError> {
    let Some(raw) = std::env::var_os("DEXMAP_VOXELS_PER_THREAD") else {
        return Ok(None);
    };
    let text = raw.to_string_lossy().into_owned();
    match text.trim().parse::<u32>() {
        Ok(v) if (1..=MAX_VOXELS_PER_THREAD).contains(&v) => Ok(Some(v)),
        _ => Err(GpuError::BadSetting {
            name: "DEXMAP_VOXELS_PER_THREAD",
            value: text,
            range: "a whole number from 1 to 64",
        }),
    }
}

/// The reduce kernel's shape on `adapter` under the settings given (`DEXMAP_VOXELS_PER_THREAD`,
/// `DEXMAP_SUBGROUPS`, as [`voxels_per_thread_setting`] and [`subgroups_setting`] read them):
/// the voxels per thread set, else the adapter's default; subgroup sums as set (an error where
/// the adapter has none), else where it offers them. One rule for the evaluator and `info`.
pub fn kernel_shape(
    adapter: &wgpu::Adapter,
    voxels_per_thread: Option<u32>,
    subgroups: Option<bool>,
) -> Result<KernelShape, GpuError> {
    let info = adapter.get_info();
    let offered = has_subgroups(adapter);
    let subgroups = match subgroups {
        Some(true) if !offered => {
            return Err(GpuError::Unsupported {
                setting: "DEXMAP_SUBGROUPS=1",
                wanted: "subgroup operations (of 4 or more invocations)",
                adapter: info.name,
            })
        }
        Some(wanted) => wanted,
        None => offered,
    };
    Ok(KernelShape::new(
        voxels_per_thread.unwrap_or_else(|| shaders::voxels_per_thread(info.device_type)),
        subgroups,
    ))
}
