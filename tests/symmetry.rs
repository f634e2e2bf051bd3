//! Half the work by symmetry (`dexmap::symmetry`): a design mirror symmetric in y evaluated by
//! halves gives what every voxel gives, up to rounding: the feasible count, Σ1/κ, max|p_z|, the
//! boundary and error-estimate sums, the usable regions, and the fail counts reason by reason
//! (a twin counts its own). Designs that are not symmetric are evaluated whole.

use dexmap::cpu::reduce_with_symmetry;
use dexmap::design::{preset, Design};
use dexmap::evaluate::design_grid;
use dexmap::mechanism::Mechanism;
use dexmap::regions::{find_regions, RegionSpec};

mod common;
use common::Rng;

fn designs() -> Vec<Design> {
    let mut rng = Rng(0x5e11);
    let mut out: Vec<Design> = (0..12)
        .map(|i| {
            let a = rng.range(1.0, 4.0);
            Design::from_ratios(
                &format!("p{i}"),
                a,
                rng.range(0.5, a),
                rng.range(1.5, 4.0),
                rng.range(0.0, 105.0),
                0.0,
                2.0,
                20.0,
            )
            .unwrap()
        })
        .collect();
    out.extend((0..8).map(|_| common::random_delta(&mut rng)));
    out.push(preset("paper-max-volume").unwrap());
    out.push(preset("rotary-delta").unwrap());
    out
}

#[test]
fn halves_give_what_every_voxel_gives() {
    let spec = RegionSpec {
        min_inv_cond: 0.2,
        ..RegionSpec::default()
    };
    let mut checked = 0;
    for d in designs() {
        let m = Mechanism::new(&d);
        let Some(grid) = design_grid(&m, 40) else {
            continue;
        };
        assert!(
            dexmap::symmetry::mirrored(&m, &grid),
            "{d}: grid not centred"
        );
        let (half, hp) = reduce_with_symmetry(&m, &grid, spec.min_inv_cond, true);
        let (full, fp) = reduce_with_symmetry(&m, &grid, spec.min_inv_cond, false);
        if full.feasible == 0 {
            assert_eq!(half.feasible, 0);
            continue;
        }
        checked += 1;
        let name = &d.name;
        assert_eq!(half.feasible, full.feasible, "{name}");
        assert_eq!(half.boundary_feasible, full.boundary_feasible, "{name}");
        assert_eq!(half.max_abs_z, full.max_abs_z, "{name}");
        let rel = (half.sum_inv_cond - full.sum_inv_cond).abs() / full.sum_inv_cond;
        assert!(
            rel < 1e-9,
            "{name}: Σ1/κ {} vs {}",
            half.sum_inv_cond,
            full.sum_inv_cond
        );
        assert_eq!(half.refined_voxels, full.refined_voxels, "{name}");
        assert!(
            (half.fraction_excess - full.fraction_excess).abs() < 1e-9,
            "{name}"
        );
        // Reason by reason too: a twin counts its own reason (limbs 2 and 3 traded). Seen when
        // tried as a new user: the linear delta's no-IK count was 1414 by halves against 795.
        assert_eq!(half.fail_counts, full.fail_counts, "{name}");
        assert_eq!(half.feasible_cells, full.feasible_cells, "{name}");
        let (hr, fr) = (
            find_regions(&hp, &grid, &spec),
            find_regions(&fp, &grid, &spec),
        );
        assert_eq!(hr.cylinder.voxels, fr.cylinder.voxels, "{name}");
        assert_eq!(hr.cuboid.width, fr.cuboid.width, "{name}");
        assert!((hr.cylinder.mean_inv_cond - fr.cylinder.mean_inv_cond).abs() < 1e-9);
        // (a mirrored centre equals the grid's own to within an ulp, and so does its 1/κ)
        assert!(
            (hr.cylinder.min_inv_cond - fr.cylinder.min_inv_cond).abs() < 1e-12,
            "{name}"
        );
        assert!(
            (hr.cuboid.min_inv_cond - fr.cuboid.min_inv_cond).abs() < 1e-12,
            "{name}"
        );
    }
    assert!(checked >= 16, "only {checked} designs with a workspace");
}

#[test]
fn a_twisted_3puu_is_evaluated_whole() {
    let d = Design::from_ratios("twisted", 3.0, 2.0, 4.0, 75.0, 10.0, 2.0, 20.0).unwrap();
    let m = Mechanism::new(&d);
    let grid = design_grid(&m, 32).unwrap();
    assert!(!dexmap::symmetry::mirrored(&m, &grid));
    assert_eq!(
        reduce_with_symmetry(&m, &grid, 0.0, true).0,
        reduce_with_symmetry(&m, &grid, 0.0, false).0
    );
}

#[test]
fn no_symmetry_gives_the_same_numbers_through_the_binary() {
    let eval = |extra: &[&str]| {
        let mut cmd = assert_cmd::Command::cargo_bin("dexmap").unwrap();
        cmd.env_remove("CI");
        let out = cmd
            .args([
                "eval",
                "rotary-delta",
                "--backend",
                "cpu",
                "--res",
                "48",
                "--json",
            ])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success());
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        (v["volume"].as_f64().unwrap(), v["gdi"].as_f64().unwrap())
    };
    let (v, g) = eval(&[]);
    let (v0, g0) = eval(&["--no-symmetry"]);
    assert_eq!(v, v0);
    assert!((g - g0).abs() < 1e-12, "{g} vs {g0}");
}

/// The GPU's halves agree with its whole grids as the CPU's do (lavapipe in CI, failing there
/// rather than skipping when no adapter exists).
#[test]
fn gpu_halves_give_what_every_voxel_gives() {
    let gpu = match dexmap::gpu::GpuEvaluator::new() {
        Ok(g) => g,
        Err(e) if dexmap::backend::in_ci() => panic!("CI=true but no GPU adapter: {e}"),
        Err(e) => {
            eprintln!("no GPU adapter ({e}): GPU symmetry test not run");
            return;
        }
    };
    let spec = RegionSpec {
        min_inv_cond: 0.2,
        ..RegionSpec::default()
    };
    let mechanisms: Vec<Mechanism> = designs().iter().map(Mechanism::new).collect();
    let jobs: Vec<(&Mechanism, dexmap::workspace::VoxelGrid)> = mechanisms
        .iter()
        .filter_map(|m| Some((m, design_grid(m, 40)?)))
        .collect();
    let limit = gpu.max_workgroups_per_dispatch();
    let half = gpu.reduce_with(&jobs, &spec, limit, true).unwrap();
    let full = gpu.reduce_with(&jobs, &spec, limit, false).unwrap();
    for (((h, hr), (f, fr)), (m, grid)) in half.iter().zip(&full).zip(&jobs) {
        let name = format!("{:?} {:?}", m.kind(), grid.dims);
        // f32 on both sides: a voxel within rounding of a limit may differ from its twin.
        assert!(
            h.feasible.abs_diff(f.feasible) <= 2 + f.feasible / 2000,
            "{name}: {} vs {}",
            h.feasible,
            f.feasible
        );
        if f.feasible > 0 {
            let (hg, fg) = (
                h.sum_inv_cond / h.feasible as f64,
                f.sum_inv_cond / f.feasible as f64,
            );
            assert!((hg - fg).abs() < 1e-4, "{name}: GDI {hg} vs {fg}");
            assert_eq!(h.max_abs_z, f.max_abs_z, "{name}");
            assert_eq!(h.feasible_cells, f.feasible_cells, "{name}");
            assert!(
                h.refined_voxels.abs_diff(f.refined_voxels) <= 4 + f.refined_voxels / 50,
                "{name}"
            );
            assert!(
                hr.cylinder.voxels.abs_diff(fr.cylinder.voxels) <= 2 + fr.cylinder.voxels / 100,
                "{name}"
            );
        }
        assert_eq!(
            h.fail_counts.iter().sum::<u64>() + h.feasible,
            f.fail_counts.iter().sum::<u64>() + f.feasible,
            "{name}"
        );
        // Each reason within what the voxels that f32 classifies otherwise can move.
        for (r, (a, b)) in h.fail_counts.iter().zip(&f.fail_counts).enumerate() {
            assert!(
                a.abs_diff(*b) <= 2 + b / 2000,
                "{name}: reason {} {a} vs {b}",
                r + 1
            );
        }
    }
}
