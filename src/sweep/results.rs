//! The schema of `results.csv`: what a row holds ([`RowSpec`], its columns from
//! `crate::metrics::columns`), how a design's metrics become a row or a [`Candidate`], and how the
//! rows are read back. Below the rest of the sweep, so that the summary and the plots read rows
//! without depending on the run.

use super::error::SweepError;
use super::objective::Objective;
use crate::design::Design;
use crate::mechanism::MechanismKind;
use crate::metrics::{Cell, Column, Metrics, Trust, Unit};
use crate::regions::RegionSpec;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::fs;
use std::path::Path;

/// What a sweep's rows hold besides the design: the weights, the region settings and the
/// objective. The CSV columns come from [`crate::metrics::columns`], the one list of metrics, with
/// the objective's ([`Objective::columns`]).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct RowSpec {
    /// The mechanism of every design of the run (its parameter and reason columns).
    #[serde(default)]
    pub mechanism: MechanismKind,
    pub weights: Vec<f64>,
    #[serde(default)]
    pub regions: RegionSpec,
    #[serde(default)]
    pub objective: Option<Objective>,
    /// When a design is too coarse to rank (the `under_resolved` column).
    #[serde(default)]
    pub trust: Trust,
}

impl RowSpec {
    /// The metric columns of a row (without `index`).
    pub fn columns(&self) -> Vec<Column> {
        crate::metrics::columns(
            self.mechanism,
            &self.weights,
            &self.regions,
            self.objective
                .as_ref()
                .map_or_else(Vec::new, Objective::columns),
        )
    }
}

/// The CSV header: `index`, then every metric column.
pub fn header(spec: &RowSpec) -> Vec<String> {
    std::iter::once("index".to_string())
        .chain(spec.columns().into_iter().map(|c| c.name))
        .collect()
}

/// Columns of text (besides the run's): a design's name, mechanism and length unit, a
/// requirement's answer in words (its flags `req_holds` and `req_undecided` carry it as
/// numbers).
pub const TEXT_COLUMNS: [&str; 4] = ["name", "mechanism", "unit", "req_answer"];

/// Columns that depend on the run (timing, evaluator) rather than on the design: everything
/// else must be the same for the same design, whichever way the sweep was run.
pub const RUN_COLUMNS: [&str; 3] = ["backend", "seconds", "voxels_per_second"];

pub(super) fn row(index: u64, m: &Metrics, columns: &[Column]) -> Vec<String> {
    std::iter::once(index.to_string())
        .chain(columns.iter().map(|c| (c.get)(m).text()))
        .collect()
}

/// The candidate of a design's metrics: every numeric column, as the CSV row would give it.
pub fn candidate_of(index: u64, m: &Metrics, columns: &[Column]) -> Candidate {
    Candidate {
        index,
        values: columns
            .iter()
            .filter(|c| c.unit != Unit::Text && c.unit != Unit::Run)
            .map(|c| (c.name.clone(), (c.get)(m)))
            .filter(|(_, v)| !matches!(v, Cell::Text(_)))
            .collect(),
    }
}

pub(super) fn csv_error(path: &Path) -> impl Fn(csv::Error) -> SweepError + '_ {
    move |e| SweepError::Csv {
        path: path.display().to_string(),
        message: e.to_string(),
    }
}

/// Opens a results file and reads its header. `flexible` lets rows of another width through (a
/// line cut short by a kill), for the caller to drop.
pub(super) fn open_results(
    path: &Path,
    flexible: bool,
) -> Result<(csv::Reader<fs::File>, csv::StringRecord), SweepError> {
    let mut rdr = csv::ReaderBuilder::new()
        .flexible(flexible)
        .from_path(path)
        .map_err(csv_error(path))?;
    let header = rdr.headers().cloned().map_err(csv_error(path))?;
    Ok((rdr, header))
}

/// Streams the rows of a results file, in file order.
pub fn for_each_row(
    path: &Path,
    mut f: impl FnMut(&csv::StringRecord, &csv::StringRecord),
) -> Result<(), SweepError> {
    let (mut rdr, header) = open_results(path, false)?;
    for rec in rdr.records() {
        f(&header, &rec.map_err(csv_error(path))?);
    }
    Ok(())
}

/// The candidate of a CSV row: `index` and every numeric column, typed as written (an empty
/// cell is a missing metric); None when a number is bad (NaN included) or the row lacks V.
pub fn candidate(header: &csv::StringRecord, rec: &csv::StringRecord) -> Option<Candidate> {
    let index = rec
        .get(header.iter().position(|h| h == "index")?)?
        .parse()
        .ok()?;
    let mut values = std::collections::BTreeMap::new();
    for (h, v) in header.iter().zip(rec.iter()) {
        // Text, and how the run went, are not a design's values.
        if h == "index" || TEXT_COLUMNS.contains(&h) || RUN_COLUMNS.contains(&h) {
            continue;
        }
        values.insert(h.to_string(), Cell::parse_number(v)?);
    }
    // The summary ranks by these: a row without the columns is not a design's row (GDI and SUR
    // are missing for an empty workspace; V never is).
    for need in ["gdi", "sur", "volume"] {
        values.get(need)?;
    }
    values.get("volume")?.number()?;
    // ... and by the mechanism's group column (α for the 3-PUU).
    MechanismKind::ALL
        .iter()
        .find(|k| values.contains_key(k.group_column().0))?;
    Some(Candidate { index, values })
}

/// Why [`candidate`] refuses a row, for messages: the first cell that is no number (NaN
/// included), else the column the summary needs that is missing or empty.
pub fn refusal(header: &csv::StringRecord, rec: &csv::StringRecord) -> String {
    for (h, v) in header.iter().zip(rec.iter()) {
        if TEXT_COLUMNS.contains(&h) || RUN_COLUMNS.contains(&h) {
            continue;
        }
        let fits = if h == "index" {
            v.parse::<u64>().is_ok()
        } else {
            Cell::parse_number(v).is_some()
        };
        if !fits {
            return format!("column {h}: {v:?} is an invalid number (NaN included)");
        }
    }
    let at = |name: &str| header.iter().position(|h| h == name);
    match ["index", "gdi", "sur", "volume"]
        .iter()
        .find(|n| at(n).is_none())
    {
        Some(n) => format!("has no column {n}"),
        None if rec
            .get(at("volume").expect("found"))
            .is_some_and(str::is_empty) =>
        {
            "column volume is empty, but every design has a value there".into()
        }
        None => "has no parameter column of a mechanism".into(),
    }
}

/// A design of the sweep: its index and every numeric column of its row (the metric table of
/// [`crate::metrics::columns`]: inputs, indices, usable regions, ...), by column name, each of
/// its type (in summary.json: floats, integers, booleans, and `null` for a missing metric).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Candidate {
    pub index: u64,
    #[serde(flatten)]
    pub values: BTreeMap<String, Cell>,
}

impl Candidate {
    /// A column's value as a number (a flag as 1 / 0), None when the design has none (a
    /// missing metric) or the row no such column.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.values.get(name).and_then(Cell::number)
    }
    /// A column's value, 0 where [`Candidate::value`] has none: what the rankings use (an
    /// empty workspace's missing GDI and SUR rank as 0, below every workspace).
    pub fn get(&self, name: &str) -> f64 {
        self.value(name).unwrap_or(0.0)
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

/// What a row read back (by `--resume` or `merge`) is checked against: its design's columns must
/// be the text this version writes for the grid's design at its index, and its metrics must be
/// values a run can write (finite, in range, integers, flags).
pub struct RowCheck {
    /// The design's columns: position in the row, and the column (its getter reads the design).
    design: Vec<(usize, Column)>,
    /// The metric columns: position, name, the rule of its values, and whether a design may
    /// have none (an empty cell).
    metrics: Vec<(usize, String, Rule, bool)>,
}

/// What a metric column's cells must be.
#[derive(Debug, Clone, Copy)]
enum Rule {
    /// true / false.
    Flag,
    /// A non-negative integer.
    Count,
    /// A finite number ≥ 0 (volumes, SUR, errors).
    NonNegative,
    /// A finite number in [0, 1] (GDI).
    Unit,
    /// Any finite number.
    Finite,
    /// Any number, ±inf included (not NaN).
    Number,
    /// Not checked here (text, timings).
    Free,
}

impl RowCheck {
    /// The checks of rows with this header (the header of `spec`, checked by the caller).
    pub fn new(spec: &RowSpec, header: &csv::StringRecord) -> RowCheck {
        let params = spec.mechanism.params();
        let is_design = |name: &str| {
            ["name", "mechanism", "unit"].contains(&name)
                || params
                    .iter()
                    .any(|p| name == p.column || name.strip_suffix("_ratio") == Some(p.column))
        };
        let mut design = Vec::new();
        let mut metrics = Vec::new();
        for c in spec.columns() {
            let Some(at) = header.iter().position(|h| h == c.name) else {
                continue;
            };
            if is_design(&c.name) {
                design.push((at, c));
                continue;
            }
            let name = c.name.as_str();
            let rule = match c.unit {
                Unit::Text | Unit::Run => Rule::Free,
                Unit::Flag => Rule::Flag,
                Unit::Count => Rule::Count,
                Unit::Volume => Rule::NonNegative,
                _ if name == "gdi" => Rule::Unit,
                _ if name == "sur" || name.ends_with("_err") => Rule::NonNegative,
                _ if name.starts_with("mixed_") || name == "volume_per_stroke3" => Rule::Finite,
                _ => Rule::Number,
            };
            metrics.push((at, c.name.clone(), rule, c.optional));
        }
        RowCheck { design, metrics }
    }

    /// Checks a row against the design it claims (the grid's design at its index): None when it
    /// fits, else the column and what is wrong.
    pub fn check(&self, rec: &csv::StringRecord, design: &Design) -> Option<String> {
        let metrics = Metrics::of_design(design);
        for (at, c) in &self.design {
            let want = (c.get)(&metrics).text();
            let got = rec.get(*at).unwrap_or("");
            if got != want {
                return Some(format!(
                    "column {}: {got:?} is not the grid's design {} there ({want:?}); the row was edited or comes from another sweep",
                    c.name, design.name
                ));
            }
        }
        for (at, name, rule, optional) in &self.metrics {
            let v = rec.get(*at).unwrap_or("");
            if v.is_empty() && !matches!(rule, Rule::Free) {
                if *optional {
                    continue;
                }
                return Some(format!(
                    "column {name} is empty, but every design has a value there"
                ));
            }
            let number = || v.parse::<f64>().ok().filter(|x| x.is_finite());
            let reason = match rule {
                Rule::Free => None,
                Rule::Flag => (v != "true" && v != "false").then_some("is not true or false"),
                Rule::Count => v
                    .parse::<u64>()
                    .is_err()
                    .then_some("is not a non-negative integer"),
                Rule::Finite => number().is_none().then_some("is not a finite number"),
                Rule::Number => v
                    .parse::<f64>()
                    .map_or(true, f64::is_nan)
                    .then_some("is not a number"),
                Rule::NonNegative => number()
                    .is_none_or(|x| x < 0.0)
                    .then_some("is not a finite number ≥ 0"),
                Rule::Unit => number()
                    .is_none_or(|x| !(0.0..=1.0).contains(&x))
                    .then_some("is not a number in [0, 1]"),
            };
            if let Some(r) = reason {
                return Some(format!("column {name}: {v:?} {r}"));
            }
        }
        None
    }
}
