//! `dexmap bench`: the evaluation's throughput on a backend.

use super::args::BenchArgs;
use super::InputError;
use crate::backend::Backend;
use crate::evaluate::evaluate;
use crate::metrics::DEFAULT_WEIGHTS;
use crate::regions::RegionSpec;
use anyhow::Result;
use serde_json::json;
use std::time::Instant;

pub(super) fn bench(args: BenchArgs) -> Result<()> {
    let design = args.design.resolve()?;
    // Nothing to time where the workspace is empty for certain (seen: "0 voxels ... 0.000e0
    // voxels/s", exit 0): refused as a render of it is.
    let m = crate::mechanism::Mechanism::new(&design);
    if crate::evaluate::design_grid(&m, args.res).is_none() {
        let why = if m.defined() {
            "no pose is reachable for certain"
        } else {
            design.mechanism.unassembled_reason()
        };
        return Err(InputError(format!(
            "{}: {why}, so the workspace is empty and there are no voxels to time",
            design.name
        ))
        .into());
    }
    let backend = Backend::select(args.backend)?;
    let designs = vec![design.clone(); args.batch as usize];
    // Warm-up: pipelines, caches, thread pool.
    let spec = RegionSpec::default();
    evaluate(&backend, &designs, args.res, &DEFAULT_WEIGHTS, &spec)?;
    let mut best = f64::INFINITY;
    let mut voxels = 0u64;
    // As the reports name it: the CPU's says where it took the hierarchical evaluation.
    let mut name = backend.name();
    for _ in 0..args.runs {
        let t = Instant::now();
        let metrics = evaluate(&backend, &designs, args.res, &DEFAULT_WEIGHTS, &spec)?;
        best = best.min(t.elapsed().as_secs_f64());
        voxels = metrics.iter().map(|m| m.total_voxels).sum();
        if let Some(m) = metrics.first() {
            name.clone_from(&m.backend);
        }
    }
    let vps = voxels as f64 / best;
    if args.json {
        let v = json!({
            "design": design.name,
            "backend": name,
            "resolution": args.res,
            "batch": args.batch,
            "runs": args.runs,
            "total_voxels": voxels,
            "seconds": best,
            "voxels_per_second": vps,
            "designs_per_second": f64::from(args.batch) / best,
            "voxels_per_thread": match &backend {
                Backend::Gpu(g) => Some(g.voxels_per_thread()),
                Backend::Cpu => None,
            },
            "sums": match &backend {
                Backend::Gpu(g) => Some(g.kernel_shape().sums()),
                Backend::Cpu => None,
            },
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {}", design.name);
        outln!("backend      {name}");
        if let Backend::Gpu(g) = &backend {
            outln!("kernel       {}", g.kernel_shape());
        }
        outln!(
            "work         {} design(s) at res {}: {} voxels",
            args.batch,
            args.res,
            voxels
        );
        outln!("best of {}    {:.4} s", args.runs, best);
        outln!("voxels/s     {:.3e}", vps);
    }
    Ok(())
}
