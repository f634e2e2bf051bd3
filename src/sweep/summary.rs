//! What a sweep tells the designer: the best design for each weight w_d, the largest workspace, the
//! Pareto front of (GDI, SUR), and the best values against α. Built in one streaming pass over
//! `results.csv`, so it needs memory for the answers only, not for every design.

use crate::metrics::{mixed_index, weight_key};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// A design of the sweep with the indices the summary ranks it by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub index: u64,
    pub a: f64,
    pub b: f64,
    pub l: f64,
    pub a_ratio: f64,
    pub b_ratio: f64,
    pub l_ratio: f64,
    pub alpha_deg: f64,
    pub theta_deg: f64,
    pub stroke: f64,
    pub cone_deg: f64,
    pub volume: f64,
    pub volume_per_stroke3: f64,
    pub gdi: f64,
    pub sur: f64,
}

/// The best design for one weight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Optimum {
    pub wd: f64,
    pub mixed: f64,
    pub design: Candidate,
}

/// Best values among the designs with one α.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct AlphaBest {
    pub alpha_deg: f64,
    pub best_gdi: f64,
    pub best_sur: f64,
    pub max_volume_per_stroke3: f64,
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

/// `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// Designs in the results (after merging shards).
    pub designs: u64,
    /// Designs with a non-empty workspace.
    pub non_empty: u64,
    pub resolution: u32,
    pub weights: Vec<f64>,
    pub optima: Vec<Optimum>,
    pub largest_volume: Option<Candidate>,
    /// Designs not dominated in (GDI, SUR), by increasing SUR.
    pub pareto_front: Vec<Candidate>,
    pub by_alpha: Vec<AlphaBest>,
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub refined: Vec<Refined>,
}

/// Builds a [`Summary`] one design at a time. Ties go to the lower index, so the summary does not
/// depend on the order designs arrive in (shards, resumed runs).
pub struct SummaryBuilder {
    resolution: u32,
    weights: Vec<f64>,
    designs: u64,
    non_empty: u64,
    optima: Vec<Option<Optimum>>,
    largest: Option<Candidate>,
    front: Vec<Candidate>,
    by_alpha: BTreeMap<Ordered, AlphaBest>,
}

fn better(new: f64, new_index: u64, old: f64, old_index: u64) -> bool {
    new > old || (new == old && new_index < old_index)
}

impl SummaryBuilder {
    pub fn new(resolution: u32, weights: &[f64]) -> Self {
        SummaryBuilder {
            resolution,
            weights: weights.to_vec(),
            designs: 0,
            non_empty: 0,
            optima: vec![None; weights.len()],
            largest: None,
            front: Vec::new(),
            by_alpha: BTreeMap::new(),
        }
    }

    pub fn add(&mut self, c: Candidate) {
        self.designs += 1;
        if c.volume > 0.0 {
            self.non_empty += 1;
        }
        for (slot, &wd) in self.optima.iter_mut().zip(&self.weights) {
            let mixed = mixed_index(c.gdi, c.sur, wd);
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
        if self
            .largest
            .as_ref()
            .is_none_or(|l| better(c.volume, c.index, l.volume, l.index))
        {
            self.largest = Some(c.clone());
        }
        let entry = self
            .by_alpha
            .entry(Ordered(c.alpha_deg))
            .or_insert(AlphaBest {
                alpha_deg: c.alpha_deg,
                best_gdi: 0.0,
                best_sur: 0.0,
                max_volume_per_stroke3: 0.0,
            });
        entry.best_gdi = entry.best_gdi.max(c.gdi);
        entry.best_sur = entry.best_sur.max(c.sur);
        entry.max_volume_per_stroke3 = entry.max_volume_per_stroke3.max(c.volume_per_stroke3);
        self.add_to_front(c);
    }

    /// Keeps the designs that no other design beats in both GDI and SUR; of equal points, the one
    /// with the lowest index. Empty workspaces never enter.
    fn add_to_front(&mut self, c: Candidate) {
        if c.volume <= 0.0 {
            return;
        }
        let dominates = |p: &Candidate, q: &Candidate| {
            (p.gdi >= q.gdi && p.sur >= q.sur)
                && (p.gdi > q.gdi || p.sur > q.sur || p.index < q.index)
        };
        if self.front.iter().any(|p| dominates(p, &c)) {
            return;
        }
        self.front.retain(|p| !dominates(&c, p));
        self.front.push(c);
    }

    pub fn finish(mut self) -> Summary {
        self.front
            .sort_by(|p, q| p.sur.total_cmp(&q.sur).then(p.index.cmp(&q.index)));
        Summary {
            designs: self.designs,
            non_empty: self.non_empty,
            resolution: self.resolution,
            weights: self.weights,
            optima: self.optima.into_iter().flatten().collect(),
            largest_volume: self.largest,
            pareto_front: self.front,
            by_alpha: self.by_alpha.into_values().collect(),
            refined: Vec::new(),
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
    /// The table printed at the end of a sweep.
    pub fn table(&self) -> String {
        let mut s = format!(
            "{:>5}  {:>6} {:>6} {:>6} {:>6} {:>6}  {:>9} {:>8} {:>8} {:>8}  {}\n",
            "w_d", "a/Δd", "b/Δd", "l/Δd", "α°", "θ°", "V/Δd³", "GDI", "SUR", "η", "design"
        );
        let mut row = |label: String, mixed: Option<f64>, c: &Candidate| {
            s.push_str(&format!(
                "{:>5}  {:>6.3} {:>6.3} {:>6.3} {:>6.1} {:>6.1}  {:>9.4} {:>8.5} {:>8.5} {:>8}  d{}\n",
                label,
                c.a_ratio,
                c.b_ratio,
                c.l_ratio,
                c.alpha_deg,
                c.theta_deg,
                c.volume_per_stroke3,
                c.gdi,
                c.sur,
                mixed.map_or("-".to_string(), |m| format!("{m:.5}")),
                c.index
            ));
        };
        for o in &self.optima {
            row(weight_key(o.wd), Some(o.mixed), &o.design);
        }
        if let Some(c) = &self.largest_volume {
            row("maxV".into(), None, c);
        }
        for r in &self.refined {
            row(
                format!("r{}", weight_key(r.wd)),
                Some(r.refined_mixed),
                &r.design,
            );
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cand(index: u64, gdi: f64, sur: f64) -> Candidate {
        Candidate {
            index,
            a: 1.0,
            b: 0.5,
            l: 2.0,
            a_ratio: 0.5,
            b_ratio: 0.25,
            l_ratio: 1.0,
            alpha_deg: 45.0,
            theta_deg: 0.0,
            stroke: 2.0,
            cone_deg: 20.0,
            volume: 1.0,
            volume_per_stroke3: 0.125,
            gdi,
            sur,
        }
    }

    #[test]
    fn pareto_front_keeps_non_dominated_only() {
        let mut b = SummaryBuilder::new(32, &[0.0, 1.0]);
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
            let mut b = SummaryBuilder::new(32, &[0.0, 0.5, 1.0]);
            for &i in order {
                b.add(cand(i as u64, pts[i].0, pts[i].1));
            }
            b.finish()
        };
        assert_eq!(build(&[0, 1, 2, 3, 4]), build(&[4, 2, 3, 0, 1]));
    }
}
