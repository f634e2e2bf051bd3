//! A requirement sweep's answer a designer can build from. The most compact design that holds the
//! requirement at the sweep's resolution, and every design whose objective is within its error
//! (and the `--refine` result), are evaluated again at twice the resolution, and again, until
//! their answer is decided (holds or fails) or the resolution reaches `--max-res`: a design that
//! holds only at the grid's resolution is never reported as holding. Where the leader fails on
//! the finer grid, the next most compact takes its place. Also: the grid bounds an optimum sits on.

use super::grid::SweepGrid;
use super::summary::{BoundFlag, Candidate, Check, Confirmation, Summary, REFINED_TRIES};
use super::{evaluate_batch, RowSpec, SweepError, INTERRUPTED};
use crate::backend::Backend;
use crate::design::Design;
use crate::regions::{Answer, Margins, RequiredFit};

use std::collections::{BTreeMap, BTreeSet};
use std::sync::atomic::Ordering;

/// Confirms the refined design, stepping back along its search where the last step does not hold
/// on the finer grid: `path` is the search's accepted steps with their designs, last first,
/// evaluated at `from`; their ids start at `first_id`. Adds the checks to `confirmation`.
pub fn confirm_refined(
    backend: &Backend,
    rows: &RowSpec,
    from: u32,
    path: &[(Candidate, Design)],
    first_id: u64,
    confirmation: &mut Confirmation,
) -> Result<(), SweepError> {
    let start = std::time::Instant::now();
    let mut evaluations = 0;
    for (k, (c, d)) in path.iter().take(REFINED_TRIES).enumerate() {
        let decided = decide(
            backend,
            std::slice::from_ref(d),
            from,
            confirmation.max_res,
            rows,
            &mut evaluations,
        )?;
        let id = first_id + k as u64;
        let check = match &decided[0] {
            Some((fit, res)) => Check::of(id, true, c, fit, *res),
            None => Check {
                design: id,
                refined: true,
                ..grid_check(c, from)
            },
        };
        let ok = check.confirmed();
        confirmation.checks.push(check);
        if ok {
            confirmation.refined_winner = Some(id);
            break;
        }
    }
    confirmation.evaluations += evaluations;
    confirmation.seconds += start.elapsed().as_secs_f64();
    Ok(())
}

/// The answer of each design at doubling resolutions from `from` until decided, up to `max_res`:
/// (its fit, the resolution), in the order given.
fn decide(
    backend: &Backend,
    designs: &[Design],
    from: u32,
    max_res: u32,
    rows: &RowSpec,
    evaluations: &mut u64,
) -> Result<Vec<Option<(RequiredFit, u32)>>, SweepError> {
    let mut out: Vec<Option<(RequiredFit, u32)>> = vec![None; designs.len()];
    let mut pending: Vec<usize> = (0..designs.len()).collect();
    let mut res = from;
    while !pending.is_empty() && res < max_res {
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedConfirm);
        }
        res = res.saturating_mul(2).min(max_res);
        let batch: Vec<Design> = pending.iter().map(|&i| designs[i].clone()).collect();
        let metrics = evaluate_batch(backend, &batch, res, rows, true)?;
        // Checked after the level too: a Ctrl-C during the last one was acknowledged and then
        // ignored (the run finished and exited 0).
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedConfirm);
        }
        *evaluations += metrics.len() as u64;
        let mut still = Vec::new();
        for (&i, m) in pending.iter().zip(&metrics) {
            let fit = m.regions.required.unwrap_or_else(|| {
                RequiredFit::missing(rows.regions.require.expect("a requirement"))
            });
            out[i] = Some((fit, res));
            if fit.answer == Answer::Undecided {
                still.push(i);
            }
        }
        pending = still;
    }
    Ok(out)
}

/// Confirms a requirement sweep's answer: the ranking's leader and every design within its
/// objective's error, the next ones where those fail, and the designs the sweep's resolution left
/// undecided that are more compact than the confirmed one (the most compact that holds on the
/// finer grid wins).
pub fn confirm_required(
    backend: &Backend,
    grid: &SweepGrid,
    summary: &Summary,
    rows: &RowSpec,
    max_res: u32,
) -> Result<Option<Confirmation>, SweepError> {
    let Some(req) = &summary.required else {
        return Ok(None);
    };
    let start = std::time::Instant::now();
    let from = summary.resolution;
    let ranking = &req.ranking;
    let wanted: BTreeSet<u64> = ranking
        .iter()
        .chain(&req.undecided_ranking)
        .map(|c| c.index)
        .collect();
    let by_index: BTreeMap<u64, Design> = if wanted.is_empty() {
        BTreeMap::new()
    } else {
        grid.designs().filter(|(i, _)| wanted.contains(i)).collect()
    };
    let check = |group: &[&Candidate], evaluations: &mut u64| {
        check_all(backend, group, &by_index, from, max_res, rows, evaluations)
    };
    let mut checks = Vec::new();
    let mut winner = None;
    let mut evaluations = 0;
    let mut next = 0;
    while next < ranking.len() && winner.is_none() {
        // The leader and every design whose objective's interval reaches the leader's.
        let lead = &ranking[next];
        let reach = lead.get("objective") + lead.get("objective_err");
        let group: Vec<&Candidate> = ranking[next..]
            .iter()
            .enumerate()
            .take_while(|(k, c)| *k == 0 || c.get("objective") - c.get("objective_err") <= reach)
            .map(|(_, c)| c)
            .collect();
        next += group.len();
        let (found, first) = check(&group, &mut evaluations)?;
        checks.extend(found);
        winner = winner.or(first);
    }
    // The designs this resolution could not decide that are more compact than the winner (all
    // of the ranked ones when none won): a finer grid may show that they hold.
    let bar = winner
        .and_then(|w| ranking.iter().find(|c| c.index == w))
        .map_or(f64::INFINITY, |w| w.get("objective"));
    let closer: Vec<&Candidate> = req
        .undecided_ranking
        .iter()
        .filter(|c| c.get("objective") < bar)
        .collect();
    // The list is sorted by the objective: the first that holds is the most compact.
    let (found, better) = check(&closer, &mut evaluations)?;
    checks.extend(found);
    winner = better.or(winner);
    Ok(Some(Confirmation {
        max_res,
        checks,
        winner,
        refined_winner: None,
        evaluations,
        seconds: start.elapsed().as_secs_f64(),
    }))
}

/// The checks of grid designs (their rows `group`, their designs in `by_index`), in order, and
/// the first of them confirmed to hold.
fn check_all(
    backend: &Backend,
    group: &[&Candidate],
    by_index: &BTreeMap<u64, Design>,
    from: u32,
    max_res: u32,
    rows: &RowSpec,
    evaluations: &mut u64,
) -> Result<(Vec<Check>, Option<u64>), SweepError> {
    if group.is_empty() {
        return Ok((Vec::new(), None));
    }
    let designs: Vec<Design> = group.iter().map(|c| by_index[&c.index].clone()).collect();
    let decided = decide(backend, &designs, from, max_res, rows, evaluations)?;
    let checks: Vec<Check> = group
        .iter()
        .zip(decided)
        .map(|(c, d)| match d {
            Some((fit, res)) => Check::of(c.index, false, c, &fit, res),
            // No room to re-evaluate (--max-res = --res): the sweep's answer stands.
            None => grid_check(c, from),
        })
        .collect();
    let first = checks.iter().find(|k| k.confirmed()).map(|k| k.design);
    Ok((checks, first))
}

/// A design's check from its sweep row alone.
fn grid_check(c: &Candidate, resolution: u32) -> Check {
    let width = ["req_diameter_margin", "req_width_margin"]
        .into_iter()
        .find(|k| c.values.contains_key(*k))
        .unwrap_or("req_diameter_margin");
    let margins = Margins {
        width_margin: c.get(width),
        width_margin_lo: c.get(&format!("{width}_lo")),
        width_margin_hi: c.get(&format!("{width}_hi")),
        height_margin: c.get("req_height_margin"),
        height_margin_lo: c.get("req_height_margin_lo"),
        height_margin_hi: c.get("req_height_margin_hi"),
    };
    Check {
        design: c.index,
        refined: false,
        objective: c.get("objective"),
        objective_err: c.get("objective_err"),
        answer: margins.answer(),
        resolution,
        margins,
    }
}

/// The grid bounds a design sits on: per variable the grid varies, whether its value is the
/// grid's lowest or highest (an optimum there may lie beyond the grid).
pub fn bounds_of(grid: &SweepGrid, c: &Candidate) -> Vec<BoundFlag> {
    let bounds = grid.bounds();
    let mut out = Vec::new();
    for ((key, values), p) in grid.axes.iter().zip(grid.mechanism.params()) {
        if values.len() < 2 || (grid.ratios && p.key == grid.mechanism.reference_length()) {
            continue;
        }
        let ratio = grid.ratios && p.ratio;
        let v = if ratio {
            c.get(&format!("{}_ratio", p.column))
        } else {
            c.get(p.column)
        };
        let (lo, hi) = bounds[p.key];
        // A refined value can sit on a bound too (the search clamps to it); the tolerance takes
        // a ratio's rounding from the CSV.
        let near = |b: f64| (v - b).abs() <= 1e-9 * b.abs().max(1.0);
        let side = if near(lo) {
            "lower"
        } else if near(hi) {
            "upper"
        } else {
            continue;
        };
        out.push(BoundFlag {
            parameter: key.clone(),
            ratio,
            value: v,
            bound: side.to_string(),
        });
    }
    out
}

/// Marks every reported optimum (each weight's, the requirement's confirmed winner or leader,
/// the refined ones) with the grid bounds it sits on.
pub fn flag_bounds(summary: &mut Summary, grid: &SweepGrid) {
    for o in &mut summary.optima {
        o.at_bounds = bounds_of(grid, &o.design);
    }
    for r in &mut summary.refined {
        r.at_bounds = bounds_of(grid, &r.design);
    }
    if let Some(r) = &mut summary.refined_required {
        r.at_bounds = bounds_of(grid, &r.design);
    }
    if let Some(req) = &mut summary.required {
        req.winner_at_bounds = req.winner().map_or(Vec::new(), |w| bounds_of(grid, w));
    }
}
