//! `--refine`: a local pattern search (Hooke–Jeeves style, continuous variables within the grid's
//! bounds and filters) from the best grid design of each weight w_d.

use super::evaluate_batch;
use super::grid::{SweepGrid, VARIABLES};
use super::summary::{Candidate, Refined, Summary};
use super::{SweepError, INTERRUPTED};
use crate::backend::Backend;
use crate::design::Design;
use crate::metrics::{mixed_index, Metrics};
use std::sync::atomic::Ordering;

/// Halvings of the step before the search stops, and the most evaluations per start.
const HALVINGS: u32 = 4;
const MAX_EVALUATIONS: u64 = 240;

fn values_of(grid: &SweepGrid, c: &Candidate) -> [f64; 7] {
    let (a, b, l) = if grid.ratios {
        (c.a_ratio, c.b_ratio, c.l_ratio)
    } else {
        (c.a, c.b, c.l)
    };
    [a, b, l, c.alpha_deg, c.theta_deg, c.stroke, c.cone_deg]
}

fn candidate_of(index: u64, m: &Metrics) -> Candidate {
    let d = &m.design;
    Candidate {
        index,
        a: d.a,
        b: d.b,
        l: d.l,
        a_ratio: d.a_ratio(),
        b_ratio: d.b_ratio(),
        l_ratio: d.l_ratio(),
        alpha_deg: d.alpha_deg,
        theta_deg: d.theta_deg,
        stroke: d.stroke,
        cone_deg: d.cone_deg,
        volume: m.volume,
        volume_per_stroke3: m.volume_per_stroke3,
        gdi: m.gdi,
        sur: m.sur,
    }
}

/// Refines each distinct grid optimum of the summary; the result's `design.index` is the index
/// of the grid design the search started from.
pub fn refine_optima(
    backend: &Backend,
    grid: &SweepGrid,
    summary: &Summary,
    resolution: u32,
) -> Result<Vec<Refined>, SweepError> {
    // Variables that the grid varies (the stroke only scales the results when a, b, l are ratios).
    let free: Vec<usize> = (0..7)
        .filter(|&k| grid.axes[k].len() > 1 && !(grid.ratios && VARIABLES[k] == "stroke"))
        .collect();
    let bounds = grid.bounds();
    let mut out = Vec::new();
    for opt in &summary.optima {
        if opt.design.volume <= 0.0 {
            continue;
        }
        let wd = opt.wd;
        let mut x = values_of(grid, &opt.design);
        let mut best = opt.mixed;
        let mut best_c = opt.design.clone();
        let mut step: Vec<f64> = free
            .iter()
            .map(|&k| {
                let (lo, hi) = bounds[VARIABLES[k]];
                (hi - lo) / (grid.axes[k].len() - 1) as f64 / 2.0
            })
            .collect();
        let mut evaluations = 0u64;
        let mut halvings = 0;
        while halvings <= HALVINGS && evaluations < MAX_EVALUATIONS && !free.is_empty() {
            if INTERRUPTED.load(Ordering::SeqCst) {
                return Err(SweepError::Interrupted {
                    done: summary.designs,
                    total: summary.designs,
                });
            }
            let mut trial: Vec<Design> = Vec::new();
            for (f, &k) in free.iter().enumerate() {
                let (lo, hi) = bounds[VARIABLES[k]];
                for sign in [-1.0, 1.0] {
                    let mut y = x;
                    y[k] = (x[k] + sign * step[f]).clamp(lo, hi);
                    if y[k] == x[k] || !grid.filters.iter().all(|flt| flt.holds(&y)) {
                        continue;
                    }
                    if let Ok(d) = grid.design_from(&y, "refined") {
                        trial.push(d);
                    }
                }
            }
            if trial.is_empty() {
                break;
            }
            evaluations += trial.len() as u64;
            let metrics = evaluate_batch(backend, &trial, resolution, &[wd], true)?;
            let winner = metrics
                .iter()
                .map(|m| (mixed_index(m.gdi, m.sur, wd), m))
                .max_by(|p, q| p.0.total_cmp(&q.0));
            match winner {
                Some((v, m)) if v > best + 1e-12 => {
                    best = v;
                    best_c = candidate_of(opt.design.index, m);
                    x = values_of(grid, &best_c);
                }
                _ => {
                    step.iter_mut().for_each(|s| *s /= 2.0);
                    halvings += 1;
                }
            }
        }
        out.push(Refined {
            wd,
            grid_mixed: opt.mixed,
            refined_mixed: best,
            improvement: best - opt.mixed,
            evaluations,
            design: best_c,
        });
    }
    Ok(out)
}
