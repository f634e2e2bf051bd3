//! What a requirement sweep ranks its designs by: `--minimize` (`minimize = ...` in a grid
//! file), the robot's overall size or a weighted sum of its lengths. The sweep adds its columns
//! to the rows ([`Objective::columns`]); [`crate::metrics`] knows nothing of it.

use crate::mechanism::{MechanismKind, ParamKind};
use crate::metrics::{Cell, Column, Metrics, Unit};
use crate::regions::{RegionError, Requirement};
use serde::{Deserialize, Serialize};

/// The largest weight of a `--minimize` sum: with lengths at most 1e9 the sum stays finite.
pub const MAX_WEIGHT: f64 = 1e6;

/// What `--minimize` makes small among the designs that hold a requirement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// The overall size V* (`robot_size`): (3√3/4) a² max|p_z| for the 3-PUU, π (R + L)² max|p_z|
    /// for the rotary delta.
    RobotSize,
    /// A weighted sum of length parameters, such as w_a·a + w_l·l + w_s·Δd or 2·base + forearm
    /// (one term per parameter, in the order written).
    Lengths(Vec<(String, f64)>),
}

/// Why a sweep has no objective to rank by ([`ranking_objective`]).
#[derive(Debug, thiserror::Error)]
pub enum RankingError {
    /// The objective names a length the grid's mechanism lacks.
    #[error(transparent)]
    Objective(#[from] RegionError),
    /// An objective was asked for, but no region is required: it ranks only the designs that
    /// hold one. Each front end says how to require one (`--require`, `require=`).
    #[error("minimize ranks the designs that hold a required region, and none is required")]
    NoRequirement,
}

/// The objective a sweep ranks by: `given` (a flag or a keyword) over the grid file's
/// `minimize`, checked against the grid's mechanism, and the overall size V* where a region is
/// required and neither names one (a requirement always ranks by something); None where no
/// region is required. One place for `dexmap sweep` and the Python `sweep()`.
pub fn ranking_objective(
    given: Option<Objective>,
    grid_minimize: Option<Objective>,
    kind: MechanismKind,
    require: Option<Requirement>,
) -> Result<Option<Objective>, RankingError> {
    let objective = given.or(grid_minimize);
    if let Some(o) = &objective {
        o.check(kind)?;
    }
    match (require, objective) {
        (None, Some(_)) => Err(RankingError::NoRequirement),
        (None, None) => Ok(None),
        (Some(_), o) => Ok(Some(o.unwrap_or(Objective::RobotSize))),
    }
}

impl Objective {
    /// Parses `robot_size`, a length parameter's key (`a`, `stroke`, `forearm`), or a weighted
    /// sum such as `2*a + l + 0.5*stroke` (weights finite, 0 <= w <= 1e6, [`MAX_WEIGHT`]: a
    /// weight such as 1e308 made the sum overflow to inf and the designs rank on "= inf"). Which
    /// keys a design has is checked by [`Objective::check`] against its mechanism.
    pub fn parse(text: &str) -> Result<Objective, RegionError> {
        let err = |message: String| RegionError::Minimize {
            text: text.to_string(),
            message,
        };
        let t = text.trim();
        if t == "robot_size" {
            return Ok(Objective::RobotSize);
        }
        let lengths: Vec<&'static str> = MechanismKind::ALL
            .iter()
            .flat_map(|k| k.params())
            .filter(|p| p.kind == ParamKind::Length)
            .map(|p| p.key)
            .collect();
        let mut terms: Vec<(String, f64)> = Vec::new();
        for term in t.split('+').map(str::trim) {
            let (weight, name) = match term.split_once('*') {
                Some((x, n)) => (
                    x.trim()
                        .parse::<f64>()
                        .map_err(|_| err(format!("weight '{}' is not a number", x.trim())))?,
                    n.trim(),
                ),
                None => (1.0, term),
            };
            if !(weight.is_finite() && (0.0..=MAX_WEIGHT).contains(&weight)) {
                return Err(err(format!(
                    "weight {} must be a finite number with 0 <= weight <= 1e6",
                    crate::design::show_number(weight)
                )));
            }
            if !lengths.contains(&name) {
                return Err(err(format!(
                    "'{name}' is not a length parameter ({})",
                    lengths.join(", ")
                )));
            }
            match terms.iter_mut().find(|(n, _)| n == name) {
                Some((_, w)) => *w += weight,
                None => terms.push((name.to_string(), weight)),
            }
        }
        // A key written twice sums its weights: the sum keeps to the bound too.
        if let Some((name, w)) = terms.iter().find(|(_, w)| *w > MAX_WEIGHT) {
            return Err(err(format!(
                "the weights of '{name}' add up to {}: each weight must be a finite number with 0 <= weight <= 1e6",
                crate::design::show_number(*w)
            )));
        }
        if terms.iter().all(|(_, w)| *w == 0.0) {
            return Err(err("all weights are 0".into()));
        }
        Ok(Objective::Lengths(terms))
    }

    /// Checks that a mechanism has every length the objective names.
    pub fn check(&self, kind: MechanismKind) -> Result<(), RegionError> {
        if let Objective::Lengths(terms) = self {
            if let Some((name, _)) = terms.iter().find(|(n, _)| kind.param_index(n).is_none()) {
                let own: Vec<&str> = kind
                    .params()
                    .iter()
                    .filter(|p| p.kind == ParamKind::Length)
                    .map(|p| p.key)
                    .collect();
                return Err(RegionError::Minimize {
                    text: self.to_string(),
                    message: format!(
                        "the {kind} has no length '{name}' (its lengths: {})",
                        own.join(", ")
                    ),
                });
            }
        }
        Ok(())
    }

    /// The objective of a design (smaller is more compact). A weighted sum of lengths is always
    /// finite: each weight is at most [`MAX_WEIGHT`] (1e6, once per parameter) and each length
    /// at most [`crate::design::MAX_LENGTH`] (1e9), so each term stays below 1e15. The weight
    /// bound of [`Objective::parse`] is the guard, so no error path is needed here; a non-finite
    /// sum would be a bug (asserted in debug builds).
    pub fn value(&self, m: &Metrics) -> f64 {
        let d = &m.design;
        match self {
            Objective::RobotSize => m.robot_size,
            Objective::Lengths(terms) => {
                let value: f64 = terms
                    .iter()
                    // Checked against the mechanism when the run was set up (0 otherwise).
                    .map(|(key, w)| w * d.mechanism.param_index(key).map_or(0.0, |i| d.values[i]))
                    .sum();
                debug_assert!(
                    value.is_finite(),
                    "objective {self} = {value} for {}",
                    d.name
                );
                value
            }
        }
    }

    /// How far to trust [`Objective::value`]: a weighted sum of lengths is exact (the inputs),
    /// V* carries the error of max|p_z| (the top of the workspace lies up to about a voxel
    /// beyond the last feasible centre, as in SUR's error).
    pub fn error(&self, m: &Metrics) -> f64 {
        match self {
            Objective::RobotSize if m.max_abs_z > 0.0 => {
                m.robot_size * m.voxel_size / m.max_abs_z.max(0.5 * m.voxel_size)
            }
            _ => 0.0,
        }
    }

    /// Whether the design has the objective: V* only with a workspace (it needs max|p_z|), a
    /// sum of lengths always.
    pub fn exists(&self, m: &Metrics) -> bool {
        match self {
            Objective::RobotSize => m.has_workspace(),
            Objective::Lengths(_) => true,
        }
    }

    /// Whether the objective is a volume (V*) rather than a length.
    pub fn is_volume(&self) -> bool {
        matches!(self, Objective::RobotSize)
    }

    /// Its columns in a sweep's rows: `objective` and how far to trust it, `objective_err` (0 for
    /// lengths, which are inputs), in the objective's unit.
    pub fn columns(&self) -> Vec<Column> {
        let unit = if self.is_volume() {
            Unit::Volume
        } else {
            Unit::Length
        };
        let (of, err) = (self.clone(), self.clone());
        vec![
            Column {
                name: "objective".into(),
                unit,
                optional: self.is_volume(),
                get: Box::new(move |m| Cell::num_if(of.value(m), of.exists(m))),
            },
            Column {
                name: "objective_err".into(),
                unit,
                optional: self.is_volume(),
                get: Box::new(move |m| Cell::num_if(err.error(m), err.exists(m))),
            },
        ]
    }
}

impl std::fmt::Display for Objective {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Objective::RobotSize => write!(f, "robot_size"),
            Objective::Lengths(terms) => {
                let terms: Vec<String> = terms
                    .iter()
                    .filter(|(_, w)| *w != 0.0)
                    .map(|(n, w)| {
                        if *w == 1.0 {
                            n.to_string()
                        } else {
                            format!("{w}*{n}")
                        }
                    })
                    .collect();
                write!(f, "{}", terms.join(" + "))
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectives_parse() {
        assert_eq!(
            Objective::parse("robot_size").unwrap(),
            Objective::RobotSize
        );
        assert_eq!(
            Objective::parse("2*a + l + 0.5 * stroke").unwrap(),
            Objective::Lengths(vec![
                ("a".into(), 2.0),
                ("l".into(), 1.0),
                ("stroke".into(), 0.5)
            ])
        );
        assert_eq!(Objective::parse("a").unwrap().to_string(), "a");
        // Any mechanism's lengths parse; the mechanism of the run decides which it has.
        let delta = Objective::parse("2*base + forearm").unwrap();
        assert!(delta.check(MechanismKind::RotaryDelta).is_ok());
        let e = delta.check(MechanismKind::Puu3).unwrap_err().to_string();
        assert!(e.contains("no length 'base'"), "{e}");
        for bad in [
            "volume",
            "x*a",
            "-1*a",
            "0*a",
            "",
            "1e308*a",
            "2e6*a",
            "inf*a",
            "1e6*a + 1e6*a",
        ] {
            let e = Objective::parse(bad).unwrap_err().to_string();
            assert!(e.contains("minimize"), "{bad}: {e}");
        }
    }
}
