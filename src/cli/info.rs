//! `dexmap info`: the GPU adapters, the one dexmap would choose, and their limits.

use super::args::InfoArgs;
use crate::gpu::adapter;
use anyhow::Result;
use serde_json::json;

pub(super) fn info(args: InfoArgs) -> Result<()> {
    // The settings the adapters' summaries depend on, refused as `eval` refuses them (exit 2).
    crate::gpu::check_settings()?;
    let instance = adapter::instance();
    let adapters = adapter::all_adapters(&instance);
    let summaries: Vec<_> = adapters.iter().map(adapter::summary).collect();
    let chosen = adapter::choose(adapters).map(|a| {
        let auto = if adapter::auto_takes(&a) {
            "gpu"
        } else {
            "cpu"
        };
        (adapter::summary(&a), auto)
    });
    if args.json {
        let v = json!({
            "adapters": summaries,
            "chosen": chosen.as_ref().ok().map(|(c, _)| c),
            "auto": chosen.as_ref().map_or("cpu", |(_, auto)| *auto),
            "error": chosen.as_ref().err().map(|e| e.to_string()),
            "cpu_threads": rayon::current_num_threads(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if summaries.is_empty() {
        outln!("no GPU adapters found");
    }
    for s in &summaries {
        outln!("adapter      {} ({}, {})", s.name, s.backend, s.device_type);
        outln!("  driver     {}", s.driver);
        outln!("  compute    {}", if s.compute { "yes" } else { "no" });
        outln!(
            "  limits     storage binding {} MiB, buffer {} MiB, {} workgroups/dim, {} invocations/workgroup, {} KiB workgroup storage, {} storage buffers/stage",
            s.max_storage_buffer_binding_size >> 20,
            s.max_buffer_size >> 20,
            s.max_compute_workgroups_per_dimension,
            s.max_compute_invocations_per_workgroup,
            s.max_compute_workgroup_storage_size >> 10,
            s.max_storage_buffers_per_shader_stage
        );
        outln!(
            "  reduce     {} voxels a thread, sums by {} (subgroups of {}..{})",
            s.voxels_per_thread,
            if s.subgroups { "subgroups" } else { "tree" },
            s.subgroup_sizes[0],
            s.subgroup_sizes[1]
        );
    }
    match chosen {
        Ok((c, auto)) => {
            outln!(
                "chosen       {} ({}): what --backend gpu uses",
                c.name,
                c.backend
            );
            outln!(
                "auto         {}",
                if auto == "gpu" {
                    "the chosen adapter"
                } else {
                    "the CPU path: the chosen adapter is a software one, slower here (WGPU_ADAPTER_NAME or --backend gpu takes it)"
                }
            );
        }
        Err(e) => {
            outln!("chosen       none: {e}");
            outln!("auto         the CPU path (an error where CI=true)");
        }
    }
    outln!("cpu threads  {}", rayon::current_num_threads());
    Ok(())
}
