//! Throughput of the evaluators, in voxels per second (criterion's "elements").
//!
//! - cpu / gpu: paper-max-volume at res 128;
//! - gpu batch: 256 designs of docs/model.md §7's grid at res 64, in one call;
//! - the paper's 1568-design sweep at res 64 (designs per second);
//! - hierarchical against dense evaluation, both presets at res 128, 256 and 512 (CPU).
//!
//! The GPU groups are skipped (with a notice) when no adapter exists; `dexmap bench` and
//! `.ci/gpu-check` are the ways to time a real card.

use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use dexmap::backend::Backend;
use dexmap::design::{preset, Design};
use dexmap::evaluate::evaluate;
use dexmap::gpu::GpuEvaluator;
use dexmap::regions::RegionSpec;
use std::time::Duration;

fn total_voxels(backend: &Backend, designs: &[Design], res: u32) -> u64 {
    evaluate(backend, designs, res, &[0.5], &RegionSpec::default())
        .unwrap()
        .iter()
        .map(|m| m.total_voxels)
        .sum()
}

/// 256 designs from the paper's sweep grid (a, b, l, α), b < a.
fn sweep_designs() -> Vec<Design> {
    let mut out = Vec::new();
    for a in [1.5, 2.5, 3.5, 4.0] {
        for b in [0.5, 1.0, 1.5, 2.0] {
            for l in [1.5, 2.5, 3.0, 4.0] {
                for alpha in [15.0, 30.0, 45.0, 60.0, 75.0, 90.0, 105.0, 0.0] {
                    if b < a && out.len() < 256 {
                        out.push(Design::from_ratios("s", a, b, l, alpha, 0.0, 2.0, 20.0).unwrap());
                    }
                }
            }
        }
    }
    while out.len() < 256 {
        out.push(out[out.len() % 200].clone());
    }
    out
}

fn bench(c: &mut Criterion) {
    let design = vec![preset("paper-max-volume").unwrap()];
    let mut backends = vec![("cpu", Backend::Cpu)];
    match GpuEvaluator::new() {
        Ok(g) => backends.push(("gpu", Backend::Gpu(Box::new(g)))),
        Err(e) => eprintln!("no GPU adapter ({e}): GPU benchmarks skipped"),
    }
    let mut group = c.benchmark_group("single design, res 128");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    for (name, backend) in &backends {
        group.throughput(Throughput::Elements(total_voxels(backend, &design, 128)));
        group.bench_function(*name, |b| {
            b.iter(|| evaluate(backend, &design, 128, &[0.5], &RegionSpec::default()).unwrap())
        });
    }
    group.finish();

    // The two mechanisms' presets on the CPU, the full evaluation (regions and error
    // estimates): the rotary delta is to stay within 1.5 times the 3-PUU's cost per voxel.
    let mut group = c.benchmark_group("mechanisms, cpu, res 128");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(5));
    for name in ["paper-max-volume", "rotary-delta"] {
        let design = vec![preset(name).unwrap()];
        group.throughput(Throughput::Elements(total_voxels(
            &Backend::Cpu,
            &design,
            128,
        )));
        group.bench_function(name, |b| {
            b.iter(|| {
                evaluate(&Backend::Cpu, &design, 128, &[0.5], &RegionSpec::default()).unwrap()
            })
        });
    }
    group.finish();

    let designs = sweep_designs();
    let mut group = c.benchmark_group("256 designs, res 64");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    for (name, backend) in &backends {
        group.throughput(Throughput::Elements(total_voxels(backend, &designs, 64)));
        group.bench_function(*name, |b| {
            b.iter(|| evaluate(backend, &designs, 64, &[0.5], &RegionSpec::default()).unwrap())
        });
    }
    group.finish();

    // The default sweep (docs/model.md §7, 1568 designs) at res 64, class sharing on, as `dexmap
    // sweep` runs it; throughput in designs.
    let grid = dexmap::sweep::grid::SweepGrid::paper();
    let designs: Vec<Design> = grid.designs().map(|(_, d)| d).collect();
    let rows = dexmap::sweep::RowSpec {
        weights: vec![0.5],
        ..Default::default()
    };
    let mut group = c.benchmark_group("paper sweep (1568 designs), res 64");
    group
        .sample_size(10)
        .measurement_time(Duration::from_secs(10));
    group.throughput(Throughput::Elements(designs.len() as u64));
    for (name, backend) in &backends {
        group.bench_function(*name, |b| {
            b.iter(|| dexmap::sweep::evaluate_batch(backend, &designs, 64, &rows, true).unwrap())
        });
    }
    group.finish();

    // What the usable regions cost on the CPU: the plain evaluation (sums only) against the
    // evaluation with the region profile and the region search, paper-max-volume at res 128.
    let m = dexmap::mechanism::Mechanism::new(&design[0]);
    let grid = dexmap::evaluate::design_grid(&m, 128).unwrap();
    let spec = RegionSpec::default();
    let mut group = c.benchmark_group("usable regions, cpu, res 128");
    group
        .sample_size(20)
        .measurement_time(Duration::from_secs(5))
        .throughput(Throughput::Elements(grid.total()));
    group.bench_function("plain", |b| {
        b.iter(|| dexmap::cpu::reduce_sums_only(&m, &grid))
    });
    group.bench_function("with regions", |b| {
        b.iter(|| {
            let (sums, profile) =
                dexmap::cpu::reduce_without_estimates(&m, &grid, spec.min_inv_cond);
            (sums, dexmap::regions::find_regions(&profile, &grid, &spec))
        })
    });
    // What the error estimates cost on top (the sub-points of the voxels on the boundary of the
    // classification), every voxel evaluated like the two above; then the full evaluation every
    // command runs, by halves.
    group.bench_function("with regions and error estimates", |b| {
        b.iter(|| {
            let (sums, profile) =
                dexmap::cpu::reduce_with_symmetry(&m, &grid, spec.min_inv_cond, false);
            (sums, dexmap::regions::find_regions(&profile, &grid, &spec))
        })
    });
    group.bench_function("with regions and error estimates, by halves", |b| {
        b.iter(|| {
            let (sums, profile) = dexmap::cpu::reduce(&m, &grid, spec.min_inv_cond);
            (sums, dexmap::regions::find_regions(&profile, &grid, &spec))
        })
    });
    group.finish();

    // Hierarchical evaluation (dexmap::hierarchy) against the dense one, on both presets at
    // res 128, 256 and 512: the dense sums and regions by halves (`cpu::reduce`, what the CPU
    // backend runs on grids below `HIERARCHICAL_MIN_VOXELS` or with --dense), what it runs on
    // larger ones (`hierarchy::reduce_hierarchical_regions` with quadrature), and the
    // hierarchical sums alone, with Σ1/κ exact and by quadrature. Throughput in fine voxels.
    use dexmap::hierarchy::{
        reduce_hierarchical_regions, reduce_hierarchical_with, HierarchyOptions, InsideSum,
    };
    for name in ["paper-max-volume", "rotary-delta"] {
        let m = dexmap::mechanism::Mechanism::new(&preset(name).unwrap());
        for res in [128, 256, 512] {
            let grid = dexmap::evaluate::design_grid(&m, res).unwrap();
            let spec = RegionSpec::default();
            let mut group = c.benchmark_group(format!("hierarchical, cpu, {name}, res {res}"));
            group
                .sample_size(10)
                .measurement_time(Duration::from_secs(5))
                .throughput(Throughput::Elements(grid.total()));
            group.bench_function("dense, with regions", |b| {
                b.iter(|| {
                    let (sums, profile) = dexmap::cpu::reduce(&m, &grid, 0.0);
                    (sums, dexmap::regions::find_regions(&profile, &grid, &spec))
                })
            });
            let quadrature = HierarchyOptions {
                inside: InsideSum::Quadrature,
                ..HierarchyOptions::default()
            };
            group.bench_function("hierarchical, quadrature, with regions", |b| {
                b.iter(|| reduce_hierarchical_regions(&m, &grid, &quadrature, &spec))
            });
            for (label, inside) in [
                ("hierarchical, exact", InsideSum::Exact),
                ("hierarchical, quadrature", InsideSum::Quadrature),
            ] {
                let options = HierarchyOptions {
                    inside,
                    ..HierarchyOptions::default()
                };
                group.bench_function(label, |b| {
                    b.iter(|| reduce_hierarchical_with(&m, &grid, &options))
                });
            }
            group.finish();
        }
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
