//! What a sweep tells the designer: the best design for each weight w_d, the largest workspace, the
//! Pareto front of (GDI, SUR), and the best values against α. Built in one streaming pass over
//! `results.csv`, so it needs memory for the answers only, not for every design.

use super::results::RowSpec;
use crate::mechanism::MechanismKind;
use crate::metrics::mixed_index;
use crate::regions::{Answer, Margins, RequiredFit, Requirement};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

// A row as the summary reads it, at the path it has always had.
pub use super::results::Candidate;

/// How many designs a requirement's summary lists, most compact first.
pub const RANKED: usize = 10;

/// The designs that hold a required region, ranked by the objective (smallest first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RequiredSummary {
    pub requirement: Requirement,
    pub min_inv_cond: f64,
    /// The objective, as `--minimize` takes it.
    pub minimize: String,
    /// Designs that hold the requirement (both margins' intervals at or above 0).
    pub holding: u64,
    /// The most compact of them (at most [`RANKED`]), ties to the lower index.
    pub ranking: Vec<Candidate>,
    /// Designs whose answer this resolution cannot decide (a margin's interval contains 0): they
    /// count as under-resolved for the requirement and are ranked apart.
    #[serde(default)]
    pub undecided: u64,
    #[serde(default)]
    pub undecided_ranking: Vec<Candidate>,
    /// The answer re-evaluated at doubling resolutions (see `sweep::required`); absent in a
    /// shard's summary (the merge confirms) and where nothing holds.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub confirmation: Option<Confirmation>,
    /// The grid bounds the winner sits on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub winner_at_bounds: Vec<BoundFlag>,
}

impl RequiredSummary {
    /// The confirmation's check of the winner (None without a confirmation).
    pub fn winner_check(&self) -> Option<&Check> {
        let w = self.winner()?.index;
        self.confirmation
            .as_ref()?
            .checks
            .iter()
            .find(|k| k.design == w && !k.refined)
    }

    /// The answer: the most compact design confirmed to hold on a finer grid, or without a
    /// confirmation (a shard's summary) the most compact that holds at the sweep's resolution.
    pub fn winner(&self) -> Option<&Candidate> {
        match &self.confirmation {
            Some(c) => c.winner.and_then(|w| {
                self.ranking
                    .iter()
                    .chain(&self.undecided_ranking)
                    .find(|r| r.index == w)
            }),
            None => self.ranking.first(),
        }
    }
}

/// A grid bound an optimum sits on: the optimum may lie beyond it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct BoundFlag {
    /// The grid variable (its key: `a`, `alpha`, `forearm`) ...
    pub parameter: String,
    /// ... whether the grid gives it as a ratio of the reference length ...
    pub ratio: bool,
    /// ... its value, as the grid gives it, and which bound: "lower" or "upper".
    pub value: f64,
    pub bound: String,
}

/// The best design for one weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    pub wd: f64,
    pub mixed: f64,
    /// How far to trust `mixed`: w_d·U_GDI + (1 − w_d)·U_SUR.
    #[serde(default)]
    pub mixed_err: f64,
    pub design: Candidate,
    /// The grid bounds the optimum sits on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub at_bounds: Vec<BoundFlag>,
}

/// Best values among the designs with one value of the mechanism's group column (α for the
/// 3-PUU, ℓ/L for the rotary delta; the field keeps α's name).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlphaBest {
    pub alpha_deg: f64,
    pub best_gdi: f64,
    pub best_sur: f64,
    pub max_volume_per_stroke3: f64,
    /// The designs (indices) that reached each best value.
    #[serde(default)]
    pub best_gdi_design: u64,
    #[serde(default)]
    pub best_sur_design: u64,
    #[serde(default)]
    pub max_volume_design: u64,
    /// The error bars of the three best values (those designs' `gdi_err`, `sur_err`, and
    /// `volume_err` over the reference length cubed).
    #[serde(default)]
    pub best_gdi_err: f64,
    #[serde(default)]
    pub best_sur_err: f64,
    #[serde(default)]
    pub max_volume_per_stroke3_err: f64,
}

/// A local-search result started from a grid optimum (`--refine`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Refined {
    pub wd: f64,
    pub grid_mixed: f64,
    pub refined_mixed: f64,
    /// refined_mixed - grid_mixed (≥ 0).
    pub improvement: f64,
    pub evaluations: u64,
    /// The grid design the search started from.
    #[serde(default)]
    pub from_design: u64,
    /// The refined design (its `index` an id past the grid's designs).
    pub design: Candidate,
    /// The grid bounds it sits on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub at_bounds: Vec<BoundFlag>,
}

/// The `--refine` result for a requirement: the most compact holding design of the grid made
/// more compact by a local search that keeps the requirement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefinedRequired {
    pub grid_objective: f64,
    pub refined_objective: f64,
    pub evaluations: u64,
    /// The grid design the search started from.
    #[serde(default)]
    pub from_design: u64,
    /// The refined design: the search's last step (its `index` an id past the grid's designs),
    /// or, where the confirmation stepped back, the last step that holds on the finer grid.
    pub design: Candidate,
    /// The grid bounds it sits on.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub at_bounds: Vec<BoundFlag>,
    /// The search's accepted steps, last first, with their designs (for the confirmation).
    #[serde(skip)]
    pub path: Vec<(Candidate, crate::design::Design)>,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The mechanism of the designs (as `--mechanism` spells it; a summary written before it
    /// was always there, which is a 3-PUU's when absent, reads as the 3-PUU).
    #[serde(default)]
    pub mechanism: MechanismKind,
    /// Whether the results are a merge of only some of the shards (`merge --allow-partial`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
    /// The designs' length unit ("units" when the grid names none).
    #[serde(default)]
    pub unit: String,
    /// Whether the grid gave its lengths as ratios: the table then shows the ratios and V over
    /// the reference length cubed, else the lengths and volumes in the unit. A summary written
    /// before this key reads as ratios, which its table showed.
    #[serde(default = "ratios_by_default")]
    pub ratios: bool,
    /// Designs in the results (after merging shards).
    pub designs: u64,
    /// Designs with SUR > 1 (the workspace leaves V*: the base prism, the rotary delta's arm
    /// cylinder), and whether they were left out of the optima, the largest workspace and
    /// regions, the Pareto front and the best per α (the default; `--keep-sur-above-1` keeps
    /// them).
    #[serde(default)]
    pub sur_above_one: u64,
    #[serde(default)]
    pub sur_above_one_excluded: bool,
    /// Designs flagged under-resolved (too few feasible voxels or too large an error for their
    /// figures to rank them), and whether they were left out of the optima, the Pareto front, the
    /// best per α and the refinement starts (the default; `--keep-under-resolved` keeps them).
    #[serde(default)]
    pub under_resolved: u64,
    #[serde(default)]
    pub under_resolved_excluded: bool,
    /// Designs with a non-empty workspace.
    pub non_empty: u64,
    pub resolution: u32,
    pub weights: Vec<f64>,
    pub optima: Vec<Optimum>,
    pub largest_volume: Option<Candidate>,
    /// The designs with the largest usable cylinder and box (by volume; with a fixed dimension,
    /// the widest or tallest), under `min_inv_cond`.
    #[serde(default)]
    pub largest_cylinder: Option<Candidate>,
    #[serde(default)]
    pub largest_box: Option<Candidate>,
    #[serde(default)]
    pub min_inv_cond: f64,
    /// With a requirement: how many designs hold it and the most compact ones.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub required: Option<RequiredSummary>,
    /// Designs not dominated in (GDI, SUR), by increasing SUR.
    pub pareto_front: Vec<Candidate>,
    pub by_alpha: Vec<AlphaBest>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refined: Vec<Refined>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub refined_required: Option<RefinedRequired>,
    /// With `--tol`: each weight's optimum at the resolution that confirmed it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tol: Option<f64>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub confirmed: Vec<Confirmed>,
}

fn ratios_by_default() -> bool {
    true
}

/// The designs a summary counts but by default leaves out of its optima: those with SUR > 1
/// (the workspace leaves V*, the base prism or the rotary delta's arm cylinder, which no longer
/// bounds it) and the under-resolved.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Keep {
    pub sur_above_one: bool,
    pub under_resolved: bool,
}

/// Builds a [`Summary`] one design at a time. Ties go to the lower index, so the summary does not
/// depend on the order designs arrive in (shards, resumed runs).
pub struct SummaryBuilder {
    resolution: u32,
    weights: Vec<f64>,
    spec: RowSpec,
    designs: u64,
    non_empty: u64,
    optima: Vec<Option<Optimum>>,
    largest: Option<Candidate>,
    largest_cylinder: Option<Candidate>,
    largest_box: Option<Candidate>,
    holding: u64,
    ranking: Vec<Candidate>,
    undecided: u64,
    undecided_ranking: Vec<Candidate>,
    sur_above_one: u64,
    under_resolved: u64,
    keep: Keep,
    front: Vec<Candidate>,
    by_alpha: BTreeMap<Ordered, AlphaBest>,
}

fn better(new: f64, new_index: u64, old: f64, old_index: u64) -> bool {
    new > old || (new == old && new_index < old_index)
}

impl SummaryBuilder {
    pub fn new(resolution: u32, spec: &RowSpec) -> Self {
        SummaryBuilder {
            resolution,
            weights: spec.weights.clone(),
            spec: spec.clone(),
            designs: 0,
            non_empty: 0,
            optima: vec![None; spec.weights.len()],
            largest: None,
            largest_cylinder: None,
            largest_box: None,
            holding: 0,
            ranking: Vec::new(),
            undecided: 0,
            undecided_ranking: Vec::new(),
            sur_above_one: 0,
            under_resolved: 0,
            keep: Keep::default(),
            front: Vec::new(),
            by_alpha: BTreeMap::new(),
        }
    }

    /// Which designs that are counted but by default left out of the optima, the Pareto front
    /// and the best per α to keep in them instead.
    pub fn keep(mut self, keep: Keep) -> Self {
        self.keep = keep;
        self
    }

    pub fn add(&mut self, c: Candidate) {
        self.designs += 1;
        if c.volume() > 0.0 {
            self.non_empty += 1;
        }
        let under_resolved = c.get("under_resolved") == 1.0;
        self.under_resolved += u64::from(under_resolved);
        if under_resolved && !self.keep.under_resolved {
            self.sur_above_one += u64::from(c.sur() > 1.0);
            self.add_outside_optima(c, false, false);
            return;
        }
        // An empty workspace has no GDI or SUR (empty cells, read as 0): nothing ranks it, and
        // it holds no requirement (seen: named every optimum, at "0.0000 ± 0.0000", of a grid
        // whose only workspace was under-resolved).
        if c.volume() <= 0.0 {
            self.add_outside_optima(c, false, false);
            return;
        }
        if c.sur() > 1.0 {
            self.sur_above_one += 1;
            if !self.keep.sur_above_one {
                // Out of the largest workspace and regions too, as the README and the best per
                // α have it (seen: maxV crowned a SUR > 1 design the best per α left out).
                self.add_outside_optima(c, true, false);
                return;
            }
        }
        for (slot, &wd) in self.optima.iter_mut().zip(&self.weights) {
            let mixed = mixed_index(c.gdi(), c.sur(), wd);
            let replace = match slot {
                None => true,
                Some(o) => better(mixed, c.index, o.mixed, o.design.index),
            };
            if replace {
                *slot = Some(Optimum {
                    wd,
                    mixed,
                    // The error mixes as the index does.
                    mixed_err: mixed_index(c.get("gdi_err"), c.get("sur_err"), wd),
                    design: c.clone(),
                    at_bounds: Vec::new(),
                });
            }
        }
        self.add_outside_optima(c.clone(), true, true);
        let entry = self
            .by_alpha
            .entry(Ordered(c.group_value(self.spec.mechanism)))
            .or_insert(AlphaBest {
                alpha_deg: c.group_value(self.spec.mechanism),
                best_gdi: 0.0,
                best_sur: 0.0,
                max_volume_per_stroke3: 0.0,
                best_gdi_design: c.index,
                best_sur_design: c.index,
                max_volume_design: c.index,
                best_gdi_err: 0.0,
                best_sur_err: 0.0,
                max_volume_per_stroke3_err: 0.0,
            });
        // The volume's error over the reference length cubed, as V/Δd³ is V over it.
        let volume_scale = if c.volume() > 0.0 {
            c.volume_per_stroke3() / c.volume()
        } else {
            0.0
        };
        // Ties go to the lower index, as everywhere in the summary.
        for (best, design, err, v, e) in [
            (
                &mut entry.best_gdi,
                &mut entry.best_gdi_design,
                &mut entry.best_gdi_err,
                c.gdi(),
                c.get("gdi_err"),
            ),
            (
                &mut entry.best_sur,
                &mut entry.best_sur_design,
                &mut entry.best_sur_err,
                c.sur(),
                c.get("sur_err"),
            ),
            (
                &mut entry.max_volume_per_stroke3,
                &mut entry.max_volume_design,
                &mut entry.max_volume_per_stroke3_err,
                c.volume_per_stroke3(),
                c.get("volume_err") * volume_scale,
            ),
        ] {
            if better(v, c.index, *best, *design) || (*best == 0.0 && v > 0.0) {
                *best = v;
                *design = c.index;
                *err = e;
            }
        }
        self.add_to_front(c);
    }

    /// The parts of [`Self::add`] that are not rankings by the indices: the largest workspace and regions (when `crown`: an under-resolved design's V and regions
    /// are not known well enough to crown it, a SUR > 1 design is left out of them as of the
    /// optima), and the requirement's count and (when `rank`) ranking.
    fn add_outside_optima(&mut self, c: Candidate, rank: bool, crown: bool) {
        let largest = [
            (&mut self.largest, "volume"),
            (&mut self.largest_cylinder, "cyl_volume"),
            (&mut self.largest_box, "box_volume"),
        ];
        for (slot, key) in largest.into_iter().filter(|_| crown) {
            let v = c.get(key);
            if v > 0.0
                && slot
                    .as_ref()
                    .is_none_or(|l| better(v, c.index, l.get(key), l.index))
            {
                *slot = Some(c.clone());
            }
        }
        if self.spec.regions.require.is_some() {
            if c.get("req_holds") == 1.0 {
                self.holding += 1;
                if rank {
                    rank_into(&mut self.ranking, c);
                }
            } else if c.get("req_undecided") == 1.0 {
                self.undecided += 1;
                if rank {
                    rank_into(&mut self.undecided_ranking, c);
                }
            }
        }
    }

    /// Keeps the designs that no other design beats in both GDI and SUR; of equal points, the one
    /// with the lowest index. Empty workspaces never enter.
    fn add_to_front(&mut self, c: Candidate) {
        if c.volume() <= 0.0 {
            return;
        }
        let dominates = |p: &Candidate, q: &Candidate| {
            (p.gdi() >= q.gdi() && p.sur() >= q.sur())
                && (p.gdi() > q.gdi() || p.sur() > q.sur() || p.index < q.index)
        };
        if self.front.iter().any(|p| dominates(p, &c)) {
            return;
        }
        self.front.retain(|p| !dominates(&c, p));
        self.front.push(c);
    }

    pub fn finish(mut self) -> Summary {
        self.front
            .sort_by(|p, q| p.sur().total_cmp(&q.sur()).then(p.index.cmp(&q.index)));
        let required = self
            .spec
            .regions
            .require
            .map(|requirement| RequiredSummary {
                requirement,
                min_inv_cond: self.spec.regions.min_inv_cond,
                minimize: self
                    .spec
                    .objective
                    .as_ref()
                    .map_or_else(|| "robot_size".into(), |o| o.to_string()),
                holding: self.holding,
                ranking: self.ranking,
                undecided: self.undecided,
                undecided_ranking: self.undecided_ranking,
                confirmation: None,
                winner_at_bounds: Vec::new(),
            });
        Summary {
            mechanism: self.spec.mechanism,
            partial: false,
            unit: String::new(),
            ratios: true,
            designs: self.designs,
            sur_above_one: self.sur_above_one,
            sur_above_one_excluded: !self.keep.sur_above_one,
            under_resolved: self.under_resolved,
            under_resolved_excluded: !self.keep.under_resolved,
            non_empty: self.non_empty,
            resolution: self.resolution,
            weights: self.weights,
            optima: self.optima.into_iter().flatten().collect(),
            largest_volume: self.largest,
            largest_cylinder: self.largest_cylinder,
            largest_box: self.largest_box,
            min_inv_cond: self.spec.regions.min_inv_cond,
            required,
            pareto_front: self.front,
            by_alpha: self.by_alpha.into_values().collect(),
            refined: Vec::new(),
            refined_required: None,
            tol: None,
            confirmed: Vec::new(),
        }
    }
}

// The records of the confirmations (`--tol`: `super::confirm`; a requirement:
// `super::required`), kept here with the rest of summary.json so that the summary depends on
// neither.

/// One weight's optimum as `--tol` confirmed it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confirmed {
    pub wd: f64,
    /// The index of the grid design that leads.
    pub design: u64,
    /// The resolution its figures come from, and η ± its error there.
    pub resolution: u32,
    pub mixed: f64,
    pub mixed_err: f64,
    /// Whether the leader's interval is clear of every other's (else it stopped on the tolerance
    /// or on `--max-res`), and how many designs were still in contention.
    pub separated: bool,
    pub contenders: usize,
    /// Whether it is confirmed: separated, or its error below the tolerance (relative to η).
    /// False where `--max-res` (or an interruption) stopped the doubling first.
    #[serde(default)]
    pub settled: bool,
    /// Evaluations made for this confirmation (all weights share them).
    pub evaluations: u64,
    /// The backend of those evaluations (the command's: `sweep --tol` uses the grid pass's).
    #[serde(default)]
    pub backend: String,
}

/// How many of the refined search's steps the confirmation tries, from the last one back.
pub const REFINED_TRIES: usize = 4;

/// One design's requirement answer re-evaluated at finer resolutions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Check {
    /// The design's id: its grid index, or for a refined design an id past the grid's designs.
    pub design: u64,
    /// Whether it is a `--refine` result rather than a grid design.
    pub refined: bool,
    pub objective: f64,
    pub objective_err: f64,
    /// The answer where it was decided (or at `--max-res` when still undecided there) ...
    pub answer: Answer,
    /// ... at this resolution (the sweep's own when `--max-res` left no room to re-evaluate).
    pub resolution: u32,
    /// The margins there, with their intervals.
    #[serde(flatten)]
    pub margins: Margins,
}

impl Check {
    pub(super) fn of(
        design: u64,
        refined: bool,
        c: &Candidate,
        fit: &RequiredFit,
        resolution: u32,
    ) -> Check {
        Check {
            design,
            refined,
            objective: c.get("objective"),
            objective_err: c.get("objective_err"),
            answer: fit.answer,
            resolution,
            margins: fit.margins,
        }
    }

    /// Whether the finer grid confirmed that it holds.
    pub fn confirmed(&self) -> bool {
        self.answer == Answer::Holds
    }
}

/// The confirmation of a requirement sweep's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Confirmation {
    /// The finest resolution it could go to.
    pub max_res: u32,
    /// Every design re-evaluated, grid designs most compact first, then the refined ones.
    pub checks: Vec<Check>,
    /// The most compact grid design confirmed to hold (None: none of the ranked ones did).
    pub winner: Option<u64>,
    /// The refined design confirmed to hold (the search's last step that did), if any.
    pub refined_winner: Option<u64>,
    /// Designs evaluated, and the seconds it took.
    pub evaluations: u64,
    pub seconds: f64,
}

/// Keeps the [`RANKED`] smallest objectives of a ranking (ties to the lower index).
fn rank_into(ranking: &mut Vec<Candidate>, c: Candidate) {
    let key = |c: &Candidate| (c.get("objective"), c.index);
    let pos = ranking
        .partition_point(|r| key(r).0 < key(&c).0 || (key(r).0 == key(&c).0 && r.index < c.index));
    if pos < RANKED {
        ranking.insert(pos, c);
        ranking.truncate(RANKED);
    }
}

/// A float as a BTreeMap key in natural order.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Ordered(f64);
impl Eq for Ordered {}
impl PartialOrd for Ordered {
    fn partial_cmp(&self, other: &Self) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Ordered {
    fn cmp(&self, other: &Self) -> std::cmp::Ordering {
        self.0.total_cmp(&other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(index: u64, gdi: f64, sur: f64) -> Candidate {
        let values = [
            ("a", 1.0),
            ("b", 0.5),
            ("l", 2.0),
            ("alpha_deg", 45.0),
            ("volume", 1.0),
            ("volume_per_stroke3", 0.125),
            ("gdi", gdi),
            ("sur", sur),
        ];
        Candidate {
            index,
            values: values
                .iter()
                .map(|(k, v)| (k.to_string(), crate::metrics::Cell::Num(*v)))
                .collect(),
        }
    }

    fn spec(weights: &[f64]) -> RowSpec {
        RowSpec {
            weights: weights.to_vec(),
            ..RowSpec::default()
        }
    }

    #[test]
    fn pareto_front_keeps_non_dominated_only() {
        let mut b = SummaryBuilder::new(32, &spec(&[0.0, 1.0]));
        for (i, (g, s)) in [(0.5, 0.1), (0.4, 0.2), (0.3, 0.05), (0.1, 0.3), (0.4, 0.2)]
            .into_iter()
            .enumerate()
        {
            b.add(cand(i as u64, g, s));
        }
        let s = b.finish();
        let idx: Vec<u64> = s.pareto_front.iter().map(|c| c.index).collect();
        assert_eq!(idx, vec![0, 1, 3]);
        assert_eq!(s.optima[0].design.index, 3); // w_d = 0: best SUR
        assert_eq!(s.optima[1].design.index, 0); // w_d = 1: best GDI
    }

    fn with(mut c: Candidate, key: &str, v: f64) -> Candidate {
        c.values
            .insert(key.to_string(), crate::metrics::Cell::Num(v));
        c
    }

    /// Seen: `maxV` crowned a design of SUR > 1 that the best per α left out (the README leaves
    /// such designs out of the largest workspace and regions too); `--keep-sur-above-1` keeps it.
    #[test]
    fn sur_above_one_is_left_out_of_the_largest_workspace() {
        let big = with(with(cand(0, 0.3, 1.5), "volume", 9.0), "cyl_volume", 5.0);
        let small = with(with(cand(1, 0.2, 0.4), "volume", 2.0), "cyl_volume", 1.0);
        for keep in [false, true] {
            let mut b = SummaryBuilder::new(32, &spec(&[0.0])).keep(Keep {
                sur_above_one: keep,
                ..Keep::default()
            });
            b.add(big.clone());
            b.add(small.clone());
            let s = b.finish();
            let want = if keep { 0 } else { 1 };
            assert_eq!(s.largest_volume.unwrap().index, want, "keep {keep}");
            assert_eq!(s.largest_cylinder.unwrap().index, want, "keep {keep}");
            assert_eq!(s.by_alpha[0].max_volume_design, want, "keep {keep}");
            assert_eq!(s.sur_above_one, 1);
        }
    }

    /// Seen: with no design to rank (one under-resolved, the others empty), every optimum and the
    /// best per α named an empty workspace at "0.0000 ± 0.0000", its missing GDI and SUR read
    /// as 0. An empty workspace ranks nowhere.
    #[test]
    fn an_empty_workspace_is_never_an_optimum() {
        let empty = |i: u64| {
            let mut c = cand(i, 0.0, 0.0);
            for key in ["gdi", "sur", "volume_per_stroke3"] {
                c.values.remove(key);
            }
            with(c, "volume", 0.0)
        };
        let mut b = SummaryBuilder::new(32, &spec(&[0.0, 1.0]));
        b.add(empty(0));
        b.add(empty(1));
        let s = b.finish();
        assert!(s.optima.is_empty(), "{:?}", s.optima);
        assert!(s.by_alpha.is_empty());
        assert!(s.largest_volume.is_none() && s.pareto_front.is_empty());
        assert_eq!(s.designs, 2);
        assert_eq!(s.non_empty, 0);
        // With one workspace among them, it is every optimum.
        let mut b = SummaryBuilder::new(32, &spec(&[0.0, 1.0]));
        b.add(empty(0));
        b.add(cand(1, 0.1, 0.1));
        b.add(empty(2));
        let s = b.finish();
        assert!(s.optima.iter().all(|o| o.design.index == 1));
        assert_eq!(s.by_alpha[0].best_gdi_design, 1);
    }

    #[test]
    fn order_of_arrival_does_not_matter() {
        let pts = [(0.5, 0.1), (0.4, 0.2), (0.4, 0.2), (0.1, 0.3), (0.2, 0.2)];
        let build = |order: &[usize]| {
            let mut b = SummaryBuilder::new(32, &spec(&[0.0, 0.5, 1.0]));
            for &i in order {
                b.add(cand(i as u64, pts[i].0, pts[i].1));
            }
            b.finish()
        };
        assert_eq!(build(&[0, 1, 2, 3, 4]), build(&[4, 2, 3, 0, 1]));
    }
}
