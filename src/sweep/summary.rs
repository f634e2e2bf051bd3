//! What a sweep tells the designer: the best design for each weight w_d, the largest workspace, the
//! Pareto front of (GDI, SUR), and the best values against α. Built in one streaming pass over
//! `results.csv`, so it needs memory for the answers only, not for every design.

use super::RowSpec;
use crate::mechanism::MechanismKind;
use crate::metrics::{mixed_index, weight_key};
use crate::regions::Requirement;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A design of the sweep: its index and every numeric column of its row (the metric table of
/// [`crate::metrics::columns`]: inputs, indices, usable regions, ...), by column name.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub index: u64,
    #[serde(flatten)]
    pub values: BTreeMap<String, f64>,
}

impl Candidate {
    /// A column's value (0 when the row has no such column).
    pub fn get(&self, name: &str) -> f64 {
        self.values.get(name).copied().unwrap_or(0.0)
    }
    pub fn gdi(&self) -> f64 {
        self.get("gdi")
    }
    pub fn sur(&self) -> f64 {
        self.get("sur")
    }
    pub fn volume(&self) -> f64 {
        self.get("volume")
    }
    pub fn volume_per_stroke3(&self) -> f64 {
        self.get("volume_per_stroke3")
    }
    pub fn alpha_deg(&self) -> f64 {
        self.get("alpha_deg")
    }
    /// The value of the mechanism's group column (α for the 3-PUU; see
    /// `MechanismKind::group_column`).
    pub fn group_value(&self, kind: MechanismKind) -> f64 {
        self.get(kind.group_column().0)
    }
}

fn is_default_mechanism(k: &MechanismKind) -> bool {
    *k == MechanismKind::default()
}

/// How many designs a requirement's summary lists, most compact first.
pub const RANKED: usize = 10;

/// The designs that hold a required region, ranked by the objective (smallest first).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RequiredSummary {
    pub requirement: Requirement,
    pub min_inv_cond: f64,
    /// The objective, as `--minimize` takes it.
    pub minimize: String,
    /// Designs that hold the requirement.
    pub holding: u64,
    /// The most compact of them (at most [`RANKED`]), ties to the lower index.
    pub ranking: Vec<Candidate>,
}

/// The best design for one weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    pub wd: f64,
    pub mixed: f64,
    pub design: Candidate,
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
    pub design: Candidate,
}

/// The `--refine` result for a requirement: the most compact holding design of the grid made
/// more compact by a local search that keeps the requirement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RefinedRequired {
    pub grid_objective: f64,
    pub refined_objective: f64,
    pub evaluations: u64,
    /// The refined design (`index` is that of the grid design the search started from).
    pub design: Candidate,
}

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The mechanism of the designs (absent for the 3-PUU).
    #[serde(default, skip_serializing_if = "is_default_mechanism")]
    pub mechanism: MechanismKind,
    /// Whether the results are a merge of only some of the shards (`merge --allow-partial`).
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub partial: bool,
    /// Designs in the results (after merging shards).
    pub designs: u64,
    /// Designs with SUR > 1 (the workspace leaves V*: the base prism, the rotary delta's arm
    /// cylinder), and whether they were left out of the optima and the Pareto front (the
    /// default; `--keep-sur-above-1` keeps them).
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
    pub confirmed: Vec<super::confirm::Confirmed>,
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
        if c.sur() > 1.0 {
            self.sur_above_one += 1;
            if !self.keep.sur_above_one {
                self.add_outside_optima(c, true, true);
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
                    design: c.clone(),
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
            });
        // Ties go to the lower index, as everywhere in the summary.
        for (best, design, v) in [
            (&mut entry.best_gdi, &mut entry.best_gdi_design, c.gdi()),
            (&mut entry.best_sur, &mut entry.best_sur_design, c.sur()),
            (
                &mut entry.max_volume_per_stroke3,
                &mut entry.max_volume_design,
                c.volume_per_stroke3(),
            ),
        ] {
            if better(v, c.index, *best, *design) || (*best == 0.0 && v > 0.0) {
                *best = v;
                *design = c.index;
            }
        }
        self.add_to_front(c);
    }

    /// The parts of [`Self::add`] that are not rankings by the indices: the largest regions, the
    /// requirement's ranking and the per-α bests (a SUR > 1 design still has its V and regions).
    /// The largest workspace and regions (when `resolved`: an under-resolved design's V and
    /// regions are not known well enough to crown it), and the requirement's count and (when
    /// `rank`) ranking.
    fn add_outside_optima(&mut self, c: Candidate, rank: bool, resolved: bool) {
        let largest = [
            (&mut self.largest, "volume"),
            (&mut self.largest_cylinder, "cyl_volume"),
            (&mut self.largest_box, "box_volume"),
        ];
        for (slot, key) in largest.into_iter().filter(|_| resolved) {
            let v = c.get(key);
            if v > 0.0
                && slot
                    .as_ref()
                    .is_none_or(|l| better(v, c.index, l.get(key), l.index))
            {
                *slot = Some(c.clone());
            }
        }
        if self.spec.regions.require.is_some() && c.get("req_holds") == 1.0 {
            self.holding += 1;
            if rank {
                self.rank(c);
            }
        }
    }

    /// Keeps the [`RANKED`] smallest objectives (ties to the lower index).
    fn rank(&mut self, c: Candidate) {
        let key = |c: &Candidate| (c.get("objective"), c.index);
        let pos = self.ranking.partition_point(|r| {
            key(r).0 < key(&c).0 || (key(r).0 == key(&c).0 && r.index < c.index)
        });
        if pos < RANKED {
            self.ranking.insert(pos, c);
            self.ranking.truncate(RANKED);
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
            });
        Summary {
            mechanism: self.spec.mechanism,
            partial: false,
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

impl Summary {
    /// The table printed at the end of a sweep: the optimum of each w_d, the largest workspace,
    /// usable cylinder and box, and with a requirement the most compact designs that hold it.
    pub fn table(&self) -> String {
        let kind = self.mechanism;
        let columns = kind.summary_columns();
        let reference = kind.reference_length();
        let cube = format!("V/{}³", kind.reference_symbol());
        let mut s = format!("{:>5}  ", "w_d");
        for (header, _, _) in columns {
            s.push_str(&format!("{header:>6} "));
        }
        s.push_str(&format!(
            " {:>9} {:>8} {:>8} {:>8}  {:>10} {:>10}  {}\n",
            cube,
            "GDI",
            "SUR",
            "mixed",
            format!("cyl{cube}"),
            format!("box{cube}"),
            "design"
        ));
        let mut row = |label: String, mixed: Option<f64>, c: &Candidate| {
            s.push_str(&format!("{label:>5}  "));
            for (_, column, decimals) in columns {
                s.push_str(&format!("{:>6.*} ", *decimals, c.get(column)));
            }
            s.push_str(&format!(
                " {:>9.4} {:>8.5} {:>8.5} {:>8}  {:>10.4} {:>10.4}  d{}\n",
                c.volume_per_stroke3(),
                c.gdi(),
                c.sur(),
                mixed.map_or("-".to_string(), |m| format!("{m:.5}")),
                c.get("cyl_volume") / c.get(reference).powi(3),
                c.get("box_volume") / c.get(reference).powi(3),
                c.index
            ));
        };
        for o in &self.optima {
            row(weight_key(o.wd), Some(o.mixed), &o.design);
        }
        for (label, c) in [
            ("maxV", &self.largest_volume),
            ("maxCy", &self.largest_cylinder),
            ("maxBx", &self.largest_box),
        ] {
            if let Some(c) = c {
                row(label.into(), None, c);
            }
        }
        for r in &self.refined {
            row(
                format!("r{}", weight_key(r.wd)),
                Some(r.refined_mixed),
                &r.design,
            );
        }
        if let Some(r) = &self.refined_required {
            row("rReq".into(), None, &r.design);
        }
        if let (Some(tol), false) = (self.tol, self.confirmed.is_empty()) {
            let open = self.confirmed.iter().filter(|c| !c.settled).count();
            s.push_str(&format!(
                "optima {} with --tol {tol} ({} evaluations):\n",
                match open {
                    0 => "confirmed".to_string(),
                    n => format!("looked for ({n} not confirmed: --max-res stopped them)"),
                },
                self.confirmed[0].evaluations
            ));
            let designs = |n: usize| format!("{n} design{}", if n == 1 { "" } else { "s" });
            for c in &self.confirmed {
                s.push_str(&format!(
                    "  w_d {:<4} d{:<6} at res {:<4} η = {:.6} ± {:.2e}  {}\n",
                    weight_key(c.wd),
                    c.design,
                    c.resolution,
                    c.mixed,
                    c.mixed_err,
                    if c.separated {
                        "separated from every other design".to_string()
                    } else if c.settled {
                        format!(
                            "{} still within its error, which is below the tolerance",
                            designs(c.contenders - 1)
                        )
                    } else {
                        format!(
                            "NOT confirmed: {} still within its error, above the tolerance (a higher --max-res may settle it)",
                            designs(c.contenders - 1)
                        )
                    }
                ));
            }
        }
        if self.under_resolved_excluded && self.under_resolved > 0 {
            s.push_str(&format!(
                "{} under-resolved designs (too few feasible voxels or too large an error at this resolution; see under_resolved in results.csv) are left out of the optima, the largest workspace and regions, the Pareto front and the best per {} (--keep-under-resolved keeps them; a finer --res resolves them)\n",
                self.under_resolved,
                match kind {
                    MechanismKind::Puu3 => "α",
                    MechanismKind::RotaryDelta => "ℓ/L",
                }
            ));
        }
        if self.sur_above_one_excluded && self.sur_above_one > 0 {
            s.push_str(&format!(
                "{} designs with SUR > 1 (workspace outside the {}) are left out of the optima and the Pareto front (--keep-sur-above-1 keeps them)\n",
                self.sur_above_one,
                match kind {
                    MechanismKind::Puu3 => "base prism",
                    MechanismKind::RotaryDelta => "arms' cylinder",
                }
            ));
        }
        if let Some(req) = &self.required {
            s.push_str(&format!(
                "required {} (1/κ >= {}): held by {} of {} designs; most compact by {}:\n",
                req.requirement, req.min_inv_cond, req.holding, self.designs, req.minimize
            ));
            let width = format!("req_{}_margin", req.requirement.shape.width_name());
            for (rank, c) in req.ranking.iter().enumerate() {
                let values: String = kind
                    .ranking_columns()
                    .iter()
                    .map(|(label, column)| {
                        let v = c.get(column);
                        if column.ends_with("_deg") {
                            format!("{label} = {v:<5.1} ")
                        } else {
                            format!("{label} = {v:<9.4} ")
                        }
                    })
                    .collect();
                s.push_str(&format!(
                    "  {:>2}. d{:<6} {} = {:<12.6} {values}margins: {} {:+.4}, height {:+.4}\n",
                    rank + 1,
                    c.index,
                    req.minimize,
                    c.get("objective"),
                    req.requirement.shape.width_name(),
                    c.get(&width),
                    c.get("req_height_margin"),
                ));
            }
        }
        s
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
            values: values.iter().map(|(k, v)| (k.to_string(), *v)).collect(),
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
