//! `--tol`: the optima at the resolution they need. After the grid pass, for each weight w_d the
//! designs whose interval of the mixed index η = w_d·GDI + (1 − w_d)·SUR overlaps the leader's
//! are evaluated again at twice the resolution, and again, until the leader's interval is clear of
//! every other's or its relative error is below the tolerance, or the resolution reaches
//! `--max-res`.

use super::grid::SweepGrid;
use super::summary::{Confirmed, Keep};
use super::{candidate, evaluate_batch, for_each_row, RowSpec, SweepError, INTERRUPTED};
use crate::backend::Backend;
use crate::metrics::{mixed_index, Metrics};

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;
use std::sync::atomic::Ordering;

/// η and its error of one design at one resolution, or None when it may not lead (SUR > 1 or
/// under-resolved, unless kept).
#[derive(Debug, Clone, Copy)]
struct Score {
    mixed: f64,
    err: f64,
}

fn score(wd: f64, gdi: f64, sur: f64, gdi_err: f64, sur_err: f64) -> Score {
    Score {
        mixed: mixed_index(gdi, sur, wd),
        // The error mixes as the index does.
        err: mixed_index(gdi_err, sur_err, wd),
    }
}

fn eligible(keep: Keep, sur: f64, under_resolved: bool) -> bool {
    (keep.sur_above_one || sur <= 1.0) && (keep.under_resolved || !under_resolved)
}

/// The leader of a set of scores and the indices whose intervals reach its.
fn contest(scores: &BTreeMap<u64, Score>) -> Option<(u64, Score, BTreeSet<u64>)> {
    let (&leader, &best) = scores
        .iter()
        .max_by(|a, b| a.1.mixed.total_cmp(&b.1.mixed).then_with(|| b.0.cmp(a.0)))?;
    let floor = best.mixed - best.err;
    let rivals = scores
        .iter()
        .filter(|(&i, s)| i != leader && s.mixed + s.err >= floor)
        .map(|(&i, _)| i)
        .collect();
    Some((leader, best, rivals))
}

/// Where one weight stands at a resolution: its leader, with the designs out of contention
/// dropped from `s` (they stay out as the intervals shrink), and whether it is still open (some
/// rival within the leader's error, and that error above the tolerance).
fn stand(
    wd: f64,
    s: &mut BTreeMap<u64, Score>,
    resolution: u32,
    tol: f64,
) -> Option<(Confirmed, bool)> {
    let (leader, best, rivals) = contest(s)?;
    s.retain(|i, _| *i == leader || rivals.contains(i));
    let open = !rivals.is_empty() && best.err > tol * best.mixed.abs();
    let confirmed = Confirmed {
        wd,
        design: leader,
        resolution,
        mixed: best.mixed,
        mixed_err: best.err,
        separated: rivals.is_empty(),
        contenders: rivals.len() + 1,
        settled: !open,
        evaluations: 0,
        backend: String::new(),
    };
    Some((confirmed, open))
}

/// Confirms the optimum of every weight of `rows` from the grid pass's results at `resolution`.
#[allow(clippy::too_many_arguments)]
pub fn confirm_optima(
    backend: &Backend,
    grid: &SweepGrid,
    results: &Path,
    resolution: u32,
    rows: &RowSpec,
    keep: Keep,
    tol: f64,
    max_res: u32,
) -> Result<Vec<Confirmed>, SweepError> {
    // Two passes over the grid pass's results, so that memory holds only the contenders: the
    // leader's floor η − U per weight, then every design whose η + U reaches it.
    let each = |f: &mut dyn FnMut(u64, usize, Score)| {
        for_each_row(results, |h, r| {
            let Some(c) = candidate(h, r) else { return };
            if c.volume() <= 0.0 || !eligible(keep, c.sur(), c.get("under_resolved") == 1.0) {
                return;
            }
            for (w, &wd) in rows.weights.iter().enumerate() {
                f(
                    c.index,
                    w,
                    score(wd, c.gdi(), c.sur(), c.get("gdi_err"), c.get("sur_err")),
                );
            }
        })
    };
    let mut leaders: Vec<Option<(u64, Score)>> = vec![None; rows.weights.len()];
    each(&mut |i, w, v| {
        let better =
            leaders[w].is_none_or(|(j, b)| v.mixed > b.mixed || (v.mixed == b.mixed && i < j));
        if better {
            leaders[w] = Some((i, v));
        }
    })?;
    let mut scores: Vec<BTreeMap<u64, Score>> = vec![BTreeMap::new(); rows.weights.len()];
    each(&mut |i, w, v| {
        if let Some((_, b)) = leaders[w] {
            if v.mixed + v.err >= b.mixed - b.err {
                scores[w].insert(i, v);
            }
        }
    })?;
    let mut out: Vec<Option<Confirmed>> = vec![None; rows.weights.len()];
    let mut active: Vec<usize> = Vec::new();
    for (w, s) in scores.iter_mut().enumerate() {
        if let Some((c, open)) = stand(rows.weights[w], s, resolution, tol) {
            out[w] = Some(c);
            if open {
                active.push(w);
            }
        }
    }
    let mut res = resolution;
    let mut evaluations = 0u64;
    let mut names: BTreeMap<u32, String> = BTreeMap::new();
    while !active.is_empty() && res < max_res {
        // An interrupted confirmation leaves optima open: the run is not finished.
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedTol);
        }
        res = (res * 2).min(max_res);
        let wanted: BTreeSet<u64> = active
            .iter()
            .flat_map(|&w| scores[w].keys().copied())
            .collect();
        let designs: Vec<(u64, crate::design::Design)> =
            grid.designs().filter(|(i, _)| wanted.contains(i)).collect();
        let batch: Vec<crate::design::Design> = designs.iter().map(|(_, d)| d.clone()).collect();
        let metrics: Vec<Metrics> = evaluate_batch(backend, &batch, res, rows, true)?;
        // After the level too, so that a Ctrl-C during the last one is not ignored.
        if INTERRUPTED.load(Ordering::SeqCst) {
            return Err(SweepError::InterruptedTol);
        }
        evaluations += metrics.len() as u64;
        // The backend as the rows name it at this resolution (the CPU's: hierarchical or not).
        if let Some(m) = metrics.first() {
            names.insert(res, m.backend.clone());
        }
        let by_index: BTreeMap<u64, &Metrics> =
            designs.iter().map(|(i, _)| *i).zip(&metrics).collect();
        active.retain(|&w| {
            let wd = rows.weights[w];
            let s = &mut scores[w];
            // The new scores; a design that may no longer lead drops out.
            s.retain(|i, v| {
                let m = by_index[i];
                let ok = m.volume > 0.0 && eligible(keep, m.sur, m.under_resolved);
                if ok {
                    *v = score(wd, m.gdi, m.sur, m.errors.gdi, m.errors.sur);
                }
                ok
            });
            let standing = stand(wd, s, res, tol);
            let open = standing.as_ref().is_some_and(|(_, open)| *open);
            out[w] = standing.map(|(c, _)| c);
            open
        });
    }
    Ok(out
        .into_iter()
        .flatten()
        .map(|c| Confirmed {
            evaluations,
            backend: names
                .get(&c.resolution)
                .cloned()
                .unwrap_or_else(|| backend.name()),
            ..c
        })
        .collect())
}
