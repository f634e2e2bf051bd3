//! `--refine`: a local pattern search (Hooke–Jeeves style, continuous variables within the grid's
//! bounds and filters) from the best grid design of each weight w_d, and, with a requirement,
//! from the most compact design that holds it (the objective made smaller, the requirement kept
//! as a constraint).

use super::grid::{SweepGrid, Values, MAX_VARIABLES};
use super::summary::{Candidate, Refined, RefinedRequired, Summary};
use super::{candidate_of, evaluate_batch, RowSpec, SweepError, INTERRUPTED};
use crate::backend::Backend;
use crate::design::Design;
use crate::metrics::{mixed_index, Metrics};
use std::sync::atomic::Ordering;

/// Halvings of the step before the search stops, and the most evaluations per start.
const HALVINGS: u32 = 4;
const MAX_EVALUATIONS: u64 = 240;

/// A candidate's values of the grid's variables (the ratios where the grid gives ratios).
fn values_of(grid: &SweepGrid, c: &Candidate) -> Values {
    let mut v = [0.0; MAX_VARIABLES];
    for (x, p) in v.iter_mut().zip(grid.mechanism.params()) {
        *x = if grid.ratios && p.ratio {
            c.get(&format!("{}_ratio", p.column))
        } else {
            c.get(p.column)
        };
    }
    v
}

/// The best point a search found: its score, candidate, and the evaluations it took, and every
/// step it accepted with its design, last first.
struct Found {
    score: f64,
    candidate: Candidate,
    evaluations: u64,
    path: Vec<(Candidate, Design)>,
}

/// Where a search runs: the evaluator, the grid it stays within, the resolution and row
/// settings, and the designs already done (for the interruption message).
struct Context<'a> {
    backend: &'a Backend,
    grid: &'a SweepGrid,
    resolution: u32,
    rows: RowSpec,
    done: u64,
}

/// Pattern search from `start` (score `start_score`), maximising `score` (None: not allowed).
fn search(
    cx: &Context,
    start: &Candidate,
    start_score: f64,
    score: impl Fn(&Metrics) -> Option<f64>,
) -> Result<Found, SweepError> {
    let Context {
        backend,
        grid,
        resolution,
        ref rows,
        done,
    } = *cx;
    // Variables that the grid varies (the reference length only scales the results when the
    // others are ratios of it).
    let reference = grid.mechanism.reference_length();
    let variables = grid.variables();
    let n = variables.len();
    let free: Vec<usize> = (0..n)
        .filter(|&k| grid.axes[k].1.len() > 1 && !(grid.ratios && variables[k] == reference))
        .collect();
    let bounds = grid.bounds();
    let columns = rows.columns();
    let mut x = values_of(grid, start);
    let mut best = Found {
        score: start_score,
        candidate: start.clone(),
        evaluations: 0,
        path: Vec::new(),
    };
    let mut step: Vec<f64> = free
        .iter()
        .map(|&k| {
            let (lo, hi) = bounds[variables[k]];
            (hi - lo) / (grid.axes[k].1.len() - 1) as f64 / 2.0
        })
        .collect();
    let mut halvings = 0;
    while halvings <= HALVINGS && best.evaluations < MAX_EVALUATIONS && !free.is_empty() {
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedRefine { designs: done });
        }
        let mut trial: Vec<Design> = Vec::new();
        for (f, &k) in free.iter().enumerate() {
            let (lo, hi) = bounds[variables[k]];
            for sign in [-1.0, 1.0] {
                let mut y = x;
                y[k] = (x[k] + sign * step[f]).clamp(lo, hi);
                if y[k] == x[k] || !grid.admits(&y[..n]) {
                    continue;
                }
                if let Ok(d) = grid.design_from(&y[..n], "refined") {
                    trial.push(d);
                }
            }
        }
        if trial.is_empty() {
            break;
        }
        best.evaluations += trial.len() as u64;
        let metrics = evaluate_batch(backend, &trial, resolution, rows, true)?;
        // After the step too, so that a Ctrl-C during the last one is not ignored.
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedRefine { designs: done });
        }
        let winner = metrics
            .iter()
            .zip(&trial)
            .filter_map(|(m, d)| Some((score(m)?, m, d)))
            .max_by(|p, q| p.0.total_cmp(&q.0));
        match winner {
            Some((v, m, d)) if v > best.score + 1e-12 * best.score.abs().max(1e-300) => {
                best.score = v;
                best.candidate = candidate_of(start.index, m, &columns);
                best.path.insert(0, (best.candidate.clone(), d.clone()));
                x = values_of(grid, &best.candidate);
            }
            _ => {
                step.iter_mut().for_each(|s| *s /= 2.0);
                halvings += 1;
            }
        }
    }
    Ok(best)
}

/// Refines each distinct grid optimum of the summary; the result's `design.index` is the index
/// of the grid design the search started from.
pub fn refine_optima(
    backend: &Backend,
    grid: &SweepGrid,
    summary: &Summary,
    resolution: u32,
    rows: &RowSpec,
) -> Result<Vec<Refined>, SweepError> {
    let mut out = Vec::new();
    for opt in &summary.optima {
        if opt.design.volume() <= 0.0 {
            continue;
        }
        let wd = opt.wd;
        let cx = Context {
            backend,
            grid,
            resolution,
            rows: RowSpec {
                weights: vec![wd],
                ..rows.clone()
            },
            done: summary.designs,
        };
        // A SUR > 1 design is no better: the workspace has left V* (the base prism, the rotary
        // delta's arm cylinder), the way a search "improves" by driving a toward b.
        let exclude = summary.sur_above_one_excluded;
        // Nor is a design too coarse to rank (unless --keep-under-resolved).
        let coarse = summary.under_resolved_excluded;
        let found = search(&cx, &opt.design, opt.mixed, |m| {
            ((!exclude || m.sur <= 1.0) && (!coarse || !m.under_resolved))
                .then(|| mixed_index(m.gdi, m.sur, wd))
        })?;
        out.push(Refined {
            wd,
            grid_mixed: opt.mixed,
            refined_mixed: found.score,
            improvement: found.score - opt.mixed,
            evaluations: found.evaluations,
            from_design: opt.design.index,
            design: found.candidate,
            at_bounds: Vec::new(),
        });
    }
    Ok(out)
}

/// With a requirement: a search from `start` (the most compact design that holds it) at
/// `resolution` (the one that confirmed it), making the
/// objective smaller among designs that still hold it: whose margins' intervals stay at or above
/// 0 at every step (an undecided design is no step).
pub fn refine_required(
    backend: &Backend,
    grid: &SweepGrid,
    summary: &Summary,
    start: &Candidate,
    resolution: u32,
    rows: &RowSpec,
) -> Result<Option<RefinedRequired>, SweepError> {
    let (Some(_), Some(objective)) = (&summary.required, &rows.objective) else {
        return Ok(None);
    };
    let grid_objective = start.get("objective");
    let cx = Context {
        backend,
        grid,
        resolution,
        rows: rows.clone(),
        done: summary.designs,
    };
    let coarse = summary.under_resolved_excluded;
    let found = search(&cx, start, -grid_objective, |m| {
        m.regions
            .required
            .filter(|f| f.holds && !(coarse && m.under_resolved))
            .map(|_| -objective.value(m))
    })?;
    Ok(Some(RefinedRequired {
        grid_objective,
        refined_objective: -found.score,
        evaluations: found.evaluations,
        from_design: start.index,
        design: found.candidate,
        at_bounds: Vec::new(),
        path: found.path,
    }))
}
