//! A required region's answer a designer can build from: margins whose intervals hold the
//! converged margin, and an answer (holds / fails / undecided) that a finer grid does not reverse.

use dexmap::backend::Backend;
use dexmap::design::Design;
use dexmap::evaluate::evaluate;
use dexmap::kinematics::Puu3;
use dexmap::metrics::Metrics;
use dexmap::regions::{Answer, Fix, RegionSpec, RequiredFit, Requirement, Shape};

mod common;
use common::Rng;

/// The resolution whose margins stand for the converged ones: its own error is about a sixth of
/// res 32's.
const FINE: u32 = 192;

fn eval_one(d: &Design, res: u32, spec: &RegionSpec) -> Metrics {
    evaluate(&Backend::Cpu, std::slice::from_ref(d), res, &[], spec)
        .unwrap()
        .remove(0)
}

/// A random assembled §7 design (one in five with θ ≠ 0), a requirement near the edge of what
/// it holds at the fine resolution (a height of 30–90 % of its largest usable region's, a width
/// of 80–110 % of the widest region of that height), with a dexterity floor for one in three.
fn cases(count: usize) -> Vec<(Design, RegionSpec)> {
    let mut rng = Rng(0x7e9_0173d);
    let mut out = Vec::new();
    while out.len() < count {
        let a = rng.range(0.5, 4.0);
        let b = rng.range(0.5, a.max(0.51));
        let l = rng.range(1.0, 4.0);
        let alpha = rng.range(0.0, 105.0);
        let theta = if rng.next() < 0.2 {
            rng.range(-30.0, 30.0)
        } else {
            0.0
        };
        let d = Design::from_ratios("c", a, b, l, alpha, theta, 2.0, 20.0).unwrap();
        if Puu3::new(&d).home.is_none() {
            continue;
        }
        let shape = if rng.next() < 0.5 {
            Shape::Cylinder
        } else {
            Shape::Box
        };
        let floor = if rng.next() < 1.0 / 3.0 { 0.2 } else { 0.0 };
        let fine = eval_one(
            &d,
            FINE,
            &RegionSpec {
                min_inv_cond: floor,
                ..RegionSpec::default()
            },
        );
        let largest = match shape {
            Shape::Cylinder => fine.regions.cylinder,
            Shape::Box => fine.regions.cuboid,
        };
        if largest.voxels == 0 || fine.under_resolved {
            continue;
        }
        let height = largest.height * rng.range(0.3, 0.9);
        let at_height = eval_one(
            &d,
            FINE,
            &RegionSpec {
                min_inv_cond: floor,
                fix: Some(Fix::Height(height)),
                require: None,
            },
        );
        let widest = match shape {
            Shape::Cylinder => at_height.regions.cylinder.width,
            Shape::Box => at_height.regions.cuboid.width,
        };
        let width = widest * rng.range(0.8, 1.1);
        if width <= 0.0 {
            continue;
        }
        out.push((
            d,
            RegionSpec {
                min_inv_cond: floor,
                fix: None,
                require: Some(Requirement {
                    shape,
                    width,
                    height,
                }),
            },
        ));
    }
    out
}

fn fit(m: &Metrics) -> RequiredFit {
    m.regions.required.expect("a requirement was given")
}

/// Calibration: over 40 random designs and requirements near their edge, at res 32 and 64, the
/// margins' intervals hold the fine grid's margins for at least 95 % of the designs, and no
/// design is answered `holds` where the fine grid says it fails, or `fails` where it holds.
#[test]
fn margin_intervals_hold_the_converged_margins() {
    let cases = cases(40);
    let debug = std::env::var("DEXMAP_CALIB_DEBUG").is_ok();
    for res in [32, 64] {
        let (mut covered, mut total, mut wrong, mut undecided) = (0, 0, 0, 0);
        let mut widths = Vec::new();
        let mut actual = Vec::new();
        for (d, spec) in &cases {
            let coarse = eval_one(d, res, spec);
            if coarse.under_resolved {
                continue;
            }
            let fine = fit(&eval_one(d, FINE, spec));
            let c = fit(&coarse);
            for (value, lo, hi, truth) in [
                (
                    c.width_margin,
                    c.width_margin_lo,
                    c.width_margin_hi,
                    fine.width_margin,
                ),
                (
                    c.height_margin,
                    c.height_margin_lo,
                    c.height_margin_hi,
                    fine.height_margin,
                ),
            ] {
                total += 1;
                let inside = (lo..=hi).contains(&truth);
                covered += usize::from(inside);
                widths.push(0.5 * (hi - lo) / coarse.voxel_size);
                actual.push((truth - value).abs() / coarse.voxel_size);
                if debug && !inside {
                    eprintln!(
                        "res {res} {:?} {:?}: {value:+.4} [{lo:+.4}, {hi:+.4}] vs fine {truth:+.4} (h {:.4})",
                        d.values,
                        spec.require,
                        coarse.voxel_size
                    );
                }
            }
            let fine_holds = fine.width_margin >= 0.0 && fine.height_margin >= 0.0;
            match c.answer {
                Answer::Holds => wrong += usize::from(!fine_holds),
                Answer::Fails => wrong += usize::from(fine_holds),
                Answer::Undecided => undecided += 1,
            }
        }
        widths.sort_by(f64::total_cmp);
        actual.sort_by(f64::total_cmp);
        let (w, a) = (widths[widths.len() / 2], actual[actual.len() / 2]);
        if debug {
            eprintln!(
                "res {res}: {covered}/{total} margins covered, {wrong} answers reversed, {undecided} undecided; median half-width {w:.2} h, median error {a:.2} h"
            );
        }
        assert!(
            covered as f64 >= 0.95 * total as f64,
            "res {res}: the intervals hold only {covered} of {total} margins"
        );
        assert_eq!(
            wrong, 0,
            "res {res}: {wrong} answers that the fine grid reverses"
        );
        assert!(
            w <= 2.0,
            "res {res}: median half-width {w:.2} voxels: the intervals are needlessly wide"
        );
    }
}
