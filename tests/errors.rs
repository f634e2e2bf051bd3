//! The error estimates (issue: numbers that say how far to trust them): the 3-PUU's calibration
//! against a fine grid, the under-resolved flag, and the estimates' own invariants. (The near
//! test against every sub-point, and a smaller calibration, for every mechanism:
//! tests/conformance.rs.)

use dexmap::backend::Backend;
use dexmap::design::{preset, Design};
use dexmap::evaluate::{evaluate, evaluate_mechanisms};
use dexmap::kinematics::Puu3;
use dexmap::mechanism::Mechanism;
use dexmap::metrics::{Metrics, Trust};
use dexmap::regions::RegionSpec;

mod common;
use common::Rng;

/// Random assembled designs over docs/model.md §7's ranges (b < a, Δd = 2), one in five with
/// θ ≠ 0. A different seed from the designs the factors were fitted on.
fn calibration_designs(count: usize) -> Vec<Design> {
    let mut rng = Rng(0x5eed_e77b);
    let mut out = Vec::new();
    while out.len() < count {
        let d = common::random_section7(&mut rng, &format!("c{}", out.len()));
        if Puu3::new(&d).home.is_some() {
            out.push(d);
        }
    }
    out
}

/// The converged values the estimates are judged against: V and GDI averaged over grids of
/// res 192 laid at two random offsets (a grid laid as dexmap lays it, mirror symmetric in y,
/// errs alike at every resolution where the workspace has a crease in that plane, so a symmetric
/// fine grid would share part of the error it judges), and max|p_z| the largest of theirs. Their
/// error is about (64/192)² = 1/9 of res 64's, small enough to judge the intervals.
struct Reference {
    volume: f64,
    gdi: f64,
    sur: f64,
}

const FINE: u32 = 192;

fn references(designs: &[Design]) -> Vec<Reference> {
    let mechanisms: Vec<Mechanism> = designs.iter().map(Mechanism::new).collect();
    let settled =
        evaluate_mechanisms(&Backend::Cpu, &mechanisms, FINE, &RegionSpec::default()).unwrap();
    let mut rng = Rng(0x0ff5e7);
    designs
        .iter()
        .zip(&mechanisms)
        .zip(&settled)
        .map(|((d, m), e)| {
            let Some(g) = e.grid else {
                return Reference {
                    volume: 0.0,
                    gdi: 0.0,
                    sur: 0.0,
                };
            };
            let h = g.voxel_size;
            let (mut volume, mut sum, mut count, mut max_z) = (0.0, 0.0, 0u64, e.sums.max_abs_z);
            for _ in 0..2 {
                let mut shifted = g;
                shifted.dims = g.dims.map(|n| n + 2);
                for k in 0..3 {
                    shifted.origin[k] -= h * (1.0 + rng.next());
                }
                let s = dexmap::cpu::reduce_sums_only(m, &shifted);
                volume += 0.5 * s.feasible as f64 * h.powi(3);
                sum += s.sum_inv_cond;
                count += s.feasible;
                max_z = max_z.max(s.max_abs_z);
            }
            let robot_size = 3.0 * 3f64.sqrt() / 4.0 * d.value("a") * d.value("a") * max_z;
            Reference {
                volume,
                gdi: sum / count as f64,
                sur: volume / robot_size,
            }
        })
        .collect()
}

struct Judged {
    covered: usize,
    total: usize,
    median_half_width: f64,
    median_actual: f64,
}

fn judge(
    coarse: &[Metrics],
    fine: &[Reference],
    pick: impl Fn(&Metrics) -> (f64, f64),
    reference: impl Fn(&Reference) -> f64,
) -> Judged {
    let mut covered = 0;
    let mut widths = Vec::new();
    let mut actual = Vec::new();
    for (c, f) in coarse.iter().zip(fine) {
        if c.feasible_voxels == 0 || c.under_resolved {
            continue;
        }
        let (value, half_width) = pick(c);
        let error = (reference(f) - value).abs();
        if std::env::var("DEXMAP_CALIB_DEBUG").is_ok() && error > half_width {
            eprintln!(
                "miss {} res {}: value {value} ref {} ± {half_width} (error {error}) n {} {:?}",
                c.design.name,
                c.resolution,
                reference(f),
                c.feasible_voxels,
                c.design
            );
        }
        covered += usize::from(error <= half_width);
        widths.push(half_width);
        actual.push(error);
    }
    let median = |v: &mut Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v[v.len() / 2]
    };
    Judged {
        covered,
        total: widths.len(),
        median_half_width: median(&mut widths),
        median_actual: median(&mut actual),
    }
}

/// Over 120 random designs at res 32 and 64, the converged V, GDI and SUR lie inside the stated
/// intervals for at least 95 % of the designs that are not flagged under-resolved (at least 100
/// of them), and the intervals are not vacuous: their median half-width is at most 4 times the
/// median actual error. (Every mechanism's smaller calibration: tests/conformance.rs.)
#[test]
#[ignore = "slow: run with --include-ignored"]
fn intervals_hold_the_converged_value_for_95_percent_of_designs() {
    let designs = calibration_designs(120);
    let spec = RegionSpec::default();
    let fine = references(&designs);
    let mut report = String::new();
    let mut failures = Vec::new();
    for res in [32, 64] {
        let coarse = evaluate(&Backend::Cpu, &designs, res, &[], &spec).unwrap();
        let flagged = coarse.iter().filter(|m| m.under_resolved).count();
        report.push_str(&format!(
            "res {res}: {flagged} of {} designs under-resolved\n",
            coarse.len()
        ));
        type Pick = fn(&Metrics) -> (f64, f64);
        type Ref = fn(&Reference) -> f64;
        let picks: [(&str, Pick, Ref); 3] = [
            ("V", |m| (m.volume, m.errors.volume), |r| r.volume),
            ("GDI", |m| (m.gdi, m.errors.gdi), |r| r.gdi),
            ("SUR", |m| (m.sur, m.errors.sur), |r| r.sur),
        ];
        for (name, pick, reference) in picks {
            let j = judge(&coarse, &fine, pick, reference);
            let coverage = j.covered as f64 / j.total as f64;
            let ratio = j.median_half_width / j.median_actual;
            report.push_str(&format!(
                "res {res} {name}: {}/{} covered ({:.1} %), median ± {:.3e} vs median error {:.3e} (ratio {ratio:.2})\n",
                j.covered,
                j.total,
                100.0 * coverage,
                j.median_half_width,
                j.median_actual
            ));
            if j.total < 100 {
                failures.push(format!("res {res} {name}: only {} designs", j.total));
            }
            if coverage < 0.95 {
                failures.push(format!("res {res} {name}: coverage {coverage:.3}"));
            }
            if ratio > 4.0 {
                failures.push(format!("res {res} {name}: ratio {ratio:.2}"));
            }
        }
    }
    eprint!("{report}");
    assert!(failures.is_empty(), "{failures:?}\n{report}");
}

#[test]
fn estimates_shrink_with_resolution_and_scale_with_the_design() {
    let d = preset("paper-max-volume").unwrap();
    let spec = RegionSpec::default();
    let at = |d: &Design, res| {
        evaluate(&Backend::Cpu, std::slice::from_ref(d), res, &[], &spec).unwrap()[0].clone()
    };
    // Per design the error is quasi-random from one resolution to the next, so the estimate
    // need not fall at every doubling; over a factor of 4 it does.
    let (m32, m64, m128, m256) = (at(&d, 32), at(&d, 64), at(&d, 128), at(&d, 256));
    for (coarse, fine) in [(&m32, &m128), (&m64, &m256)] {
        assert!(
            fine.errors.volume_rel < coarse.errors.volume_rel,
            "{:?} {:?}",
            coarse.errors,
            fine.errors
        );
        assert!(fine.errors.gdi < coarse.errors.gdi);
        assert!(fine.errors.sur_rel < coarse.errors.sur_rel);
    }
    assert!(m64.errors.volume > 0.0 && m64.errors.gdi > 0.0 && m64.errors.sur > 0.0);
    // A design scaled by 10 has the same grid scaled: relative errors are the same, absolute
    // volume errors 1000 times larger.
    let mut big = d.clone();
    big.set("a", big.value("a") * 10.0);
    big.set("b", big.value("b") * 10.0);
    big.set("l", big.value("l") * 10.0);
    big.set("stroke", big.value("stroke") * 10.0);
    let b64 = at(&big, 64);
    approx::assert_relative_eq!(
        b64.errors.volume_rel,
        m64.errors.volume_rel,
        max_relative = 1e-6
    );
    approx::assert_relative_eq!(b64.errors.gdi, m64.errors.gdi, max_relative = 1e-6);
    approx::assert_relative_eq!(
        b64.errors.volume,
        1000.0 * m64.errors.volume,
        max_relative = 1e-6
    );
}

#[test]
fn under_resolved_follows_the_thresholds() {
    let d = preset("paper-max-volume").unwrap();
    let mut m = evaluate(&Backend::Cpu, &[d], 32, &[], &RegionSpec::default()).unwrap()[0].clone();
    m.judge(&Trust::default());
    assert!(!m.under_resolved, "{:?}", m.errors);
    m.judge(&Trust {
        min_voxels: m.feasible_voxels + 1,
        ..Trust::default()
    });
    assert!(m.under_resolved);
    m.judge(&Trust {
        max_rel_error: m.errors.volume_rel * 0.5,
        ..Trust::default()
    });
    assert!(m.under_resolved);
    // An empty workspace is empty, not under-resolved.
    let empty = Design::from_ratios("e", 4.0, 0.5, 1.0, 45.0, 0.0, 2.0, 20.0).unwrap();
    let e = &evaluate(&Backend::Cpu, &[empty], 24, &[], &RegionSpec::default()).unwrap()[0];
    assert_eq!(e.feasible_voxels, 0);
    assert!(!e.under_resolved);
    assert_eq!(e.errors.volume, 0.0);
}

/// The boundary trigger of the error estimates (`cpu::reduce` refines only the voxels with a
/// 6-neighbour of the other class) misses almost nothing: over the presets of both mechanisms
/// and random §7 designs, at res 32 and 48, by halves and with every voxel, its Σ(f − χ) is that
/// of every voxel of the grid with all eight sub-points tested, within 2 voxels and 1e-3 of the
/// feasible ones. (The planes of the 3-PUU's flagged constraints may misjudge the odd sub-point
/// too: the tolerance holds both.)
#[test]
fn the_boundary_trigger_finds_the_share_of_every_voxel_but_a_few() {
    use dexmap::subvoxel::sub_voxel_fraction_exact_by;
    let mut designs: Vec<Design> = ["paper-max-volume", "paper-max-sur", "linear-delta"]
        .iter()
        .map(|n| preset(n).unwrap())
        .collect();
    designs.extend(calibration_designs(6));
    designs.push(preset("rotary-delta").unwrap());
    let mut worst: f64 = 0.0;
    for d in &designs {
        let m = Mechanism::new(d);
        for res in [32, 48] {
            let Some(grid) = dexmap::evaluate::design_grid(&m, res) else {
                continue;
            };
            let [nx, ny, nz] = grid.dims;
            let mut every = 0.0;
            for k in 0..nz {
                for j in 0..ny {
                    for i in 0..nx {
                        let p = grid.centre(i, j, k);
                        let chi = f64::from(u8::from(m.evaluate_point(&p).is_ok()));
                        let f = sub_voxel_fraction_exact_by(&p, grid.voxel_size, |q| {
                            m.evaluate_point(q).is_ok()
                        });
                        every += f - chi;
                    }
                }
            }
            for symmetry in [false, true] {
                let s = dexmap::cpu::reduce_with_symmetry(&m, &grid, 0.0, symmetry).0;
                let missed = (s.fraction_excess - every).abs();
                worst = worst.max(missed);
                assert!(
                    missed <= 2.0 + 1e-3 * s.feasible as f64,
                    "{} res {res} symmetry {symmetry}: Σ(f − χ) {} against {every} over every \
                     voxel ({} feasible)",
                    d.name,
                    s.fraction_excess,
                    s.feasible
                );
            }
        }
    }
    eprintln!("largest difference: {worst} voxels");
}
