//! Sweep grids: a TOML file that gives each parameter of a mechanism (`mechanism = "..."`, the
//! 3-PUU by default) as a value, a list, or a range with a step, plus filters such as `b < a`;
//! and the lazy, numbered enumeration of the designs it spans.

use crate::design::{line_column, Design, DesignInput, Located};
use crate::mechanism::{GridAxis, MechanismKind};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use toml::Spanned;

/// Errors in a grid file; each names the key and, where known, the line and column.
#[derive(Debug, thiserror::Error)]
pub enum GridError {
    /// The TOML text could not be parsed.
    #[error("{origin}: {message}")]
    Toml { origin: String, message: String },
    /// A key has a value of the wrong shape or out of range.
    #[error("{origin}: key `{key}`{at}: {message}")]
    Key {
        origin: String,
        key: String,
        /// Where it stands: " (line L, column C)" in a file, empty in generated text.
        at: String,
        message: String,
    },
    /// A usable-region key is wrong (the message names it, with line and column in a file).
    #[error("{0}")]
    Region(String),
    /// The grid spans no design at all.
    #[error("{0}: the grid spans no design (check the ranges and the filters)")]
    Empty(String),
    /// The grid has more value combinations (before its filters) than a sweep can go through.
    #[error("{origin}: the grid has {combinations} combinations of values (before its filters), more than the limit of {limit}: use fewer values or coarser steps, or split it into several grids")]
    TooLarge {
        origin: String,
        combinations: u64,
        limit: u64,
    },
    /// A grid file could not be read.
    #[error("cannot read grid file {path}: {cause}")]
    Io {
        path: String,
        /// The system error, in the message (not a separate source, which would print it twice).
        cause: std::io::Error,
    },
}

/// One variable of the grid: a single value, a list, or `{ from, to, step }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum Axis {
    One(f64),
    List(Vec<f64>),
    Range(RangeSpec),
    /// Anything else, refused with a message that says what is allowed.
    Other(toml::Value),
}

/// `{ from, to, step }`, and no other key (a `by = 2` is a mistake, not something to ignore).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RangeSpec {
    from: f64,
    to: f64,
    step: f64,
}

/// The keys of a grid file besides the mechanism's parameters.
const GRID_KEYS: [&str; 12] = [
    "mechanism",
    "ratios",
    "filters",
    "res",
    "wd",
    "unit",
    "require",
    "min_inv_cond",
    "minimize",
    "min_voxels",
    "max_rel_error",
    "tol",
];

/// The most value combinations (before the filters) a grid may have: counting 10⁹ takes seconds.
pub const MAX_COMBINATIONS: u64 = 1_000_000_000;

/// The most parameters a mechanism has: the size of a combination's value array.
pub const MAX_VARIABLES: usize = 8;

/// The values of one combination, in the order of the mechanism's parameter table (the first
/// `n` of them used).
pub type Values = [f64; MAX_VARIABLES];

/// The keys of every mechanism's parameters (what a filter may name).
fn all_variables() -> Vec<&'static str> {
    let mut out: Vec<&'static str> = Vec::new();
    for kind in MechanismKind::ALL {
        for p in kind.params() {
            if !out.contains(&p.key) {
                out.push(p.key);
            }
        }
    }
    out
}

/// A comparison between two variables or a variable and a number, such as `b < a`. In
/// sweep.json it is written as the user wrote it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct Filter {
    pub text: String,
    lhs: Operand,
    op: Op,
    rhs: Operand,
}

impl From<Filter> for String {
    fn from(f: Filter) -> String {
        f.text
    }
}

impl TryFrom<String> for Filter {
    type Error = String;
    fn try_from(text: String) -> Result<Filter, String> {
        Filter::parse(&text)
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Operand {
    /// A parameter's key (of some mechanism's table; the grid checks it is of its own), and its
    /// index in each mechanism's table, so that testing a combination looks nothing up.
    Var(&'static str, [Option<usize>; MechanismKind::ALL.len()]),
    Num(f64),
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

impl Filter {
    /// Parses `x op y` with x, y a variable name or a number and op one of < <= > >= == !=.
    pub fn parse(text: &str) -> Result<Filter, String> {
        let ops = [
            ("<=", Op::Le),
            (">=", Op::Ge),
            ("==", Op::Eq),
            ("!=", Op::Ne),
            ("<", Op::Lt),
            (">", Op::Gt),
        ];
        let (pos, sym, op) = ops
            .iter()
            .filter_map(|(sym, op)| text.find(sym).map(|p| (p, *sym, *op)))
            .min_by_key(|(p, sym, _)| (*p, std::cmp::Reverse(sym.len())))
            .ok_or_else(|| format!("filter '{text}' has no comparison (< <= > >= == !=)"))?;
        let operand = |s: &str| -> Result<Operand, String> {
            let s = s.trim();
            let variables = all_variables();
            if let Some(key) = variables.iter().find(|v| **v == s) {
                Ok(Operand::Var(
                    key,
                    MechanismKind::ALL.map(|k| k.param_index(key)),
                ))
            } else if s.parse::<f64>().is_ok_and(|v| !v.is_finite()) {
                Err(format!("filter '{text}': '{s}' is not a finite number"))
            } else {
                s.parse::<f64>().map(Operand::Num).map_err(|_| {
                    // By mechanism: a grid sweeps one, and takes only its variables.
                    let by_mechanism: Vec<String> = MechanismKind::ALL
                        .iter()
                        .map(|k| {
                            let keys: Vec<&str> = k.params().iter().map(|p| p.key).collect();
                            format!("{k}: {}", keys.join(", "))
                        })
                        .collect();
                    format!(
                        "filter '{text}': '{s}' is neither a number nor a variable ({})",
                        by_mechanism.join("; ")
                    )
                })
            }
        };
        Ok(Filter {
            text: text.trim().to_string(),
            lhs: operand(&text[..pos])?,
            op,
            rhs: operand(&text[pos + sym.len()..])?,
        })
    }

    /// The variables the filter names.
    fn variables(&self) -> impl Iterator<Item = &'static str> {
        [self.lhs, self.rhs].into_iter().filter_map(|o| match o {
            Operand::Var(k, _) => Some(k),
            Operand::Num(_) => None,
        })
    }

    /// Whether the filter holds for values in the order of `kind`'s parameter table (a
    /// variable the mechanism lacks reads as NaN, for which no comparison holds: the grid
    /// refuses such filters when it is read).
    pub fn holds(&self, kind: MechanismKind, values: &[f64]) -> bool {
        let get = |o: Operand| match o {
            Operand::Var(_, index) => index[kind as usize].map_or(f64::NAN, |i| values[i]),
            Operand::Num(v) => v,
        };
        let (l, r) = (get(self.lhs), get(self.rhs));
        match self.op {
            Op::Lt => l < r,
            Op::Le => l <= r,
            Op::Gt => l > r,
            Op::Ge => l >= r,
            Op::Eq => l == r,
            Op::Ne => l != r,
        }
    }
}

/// A validated sweep grid.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepGrid {
    /// The mechanism of every design of the grid.
    #[serde(default)]
    pub mechanism: MechanismKind,
    /// When true, the parameters that allow it (a, b, l; base, platform, forearm) are
    /// multiples of the mechanism's reference length (in the grid and in filters).
    pub ratios: bool,
    /// The values of each variable, in the order of the mechanism's parameter table (by name
    /// in sweep.json).
    #[serde(with = "axes_by_name")]
    pub axes: Vec<(String, Vec<f64>)>,
    pub filters: Vec<Filter>,
    /// Resolution and weights given in the file (the command line overrides them).
    pub res: Option<u32>,
    pub wd: Option<Vec<f64>>,
    /// The length unit of every design ("units" when not given).
    #[serde(default = "default_unit")]
    pub unit: String,
    /// Region settings and objective given in the file (the command line overrides them).
    #[serde(default)]
    pub require: Option<crate::regions::Requirement>,
    #[serde(default)]
    pub min_inv_cond: Option<f64>,
    #[serde(default)]
    pub minimize: Option<super::objective::Objective>,
    /// The under-resolved thresholds and `--tol` given in the file (the command line overrides
    /// them).
    #[serde(default)]
    pub min_voxels: Option<u64>,
    #[serde(default)]
    pub max_rel_error: Option<f64>,
    #[serde(default)]
    pub tol: Option<f64>,
}

fn default_unit() -> String {
    "units".to_string()
}

impl SweepGrid {
    /// docs/model.md §7: 0.5 ≤ a/Δd, b/Δd ≤ 4 and 1 ≤ l/Δd ≤ 4 in steps of 0.5, α = 0..105° in steps of
    /// 15°, θ = 0, η = 20°, Δd = 2, b < a: 1568 designs (the 3-PUU's default grid).
    pub fn paper() -> SweepGrid {
        SweepGrid::default_for(MechanismKind::Puu3)
    }

    /// The rotary delta's default grid, lengths as multiples of the arm L = 300: R/L 0.4..1 and
    /// r/L 0.1..0.3 (r < R), ℓ/L 1.5..3.5, θ_min −60..−30°, θ_max 60..90°, η = 30°: 540 designs.
    pub fn rotary_delta() -> SweepGrid {
        SweepGrid::default_for(MechanismKind::RotaryDelta)
    }

    /// The default grid of a mechanism (`MechanismSpec::default_grid`: what `sweep` runs
    /// without a grid file, and what a grid file's missing variables take).
    pub fn default_for(kind: MechanismKind) -> SweepGrid {
        let spec = kind.spec();
        let values = spec
            .default_grid
            .iter()
            .map(|axis| match *axis {
                GridAxis::Steps(from, to, step) => {
                    range_values(from, to, step).expect("a mechanism's default grid is valid")
                }
                GridAxis::Value(v) => vec![v],
            })
            .collect();
        let filter = Filter::parse(spec.default_filter).expect("a mechanism's default filter");
        SweepGrid::with_axes(kind, values, vec![filter])
    }

    fn with_axes(kind: MechanismKind, values: Vec<Vec<f64>>, filters: Vec<Filter>) -> SweepGrid {
        SweepGrid {
            mechanism: kind,
            ratios: true,
            axes: kind
                .params()
                .iter()
                .map(|p| p.key.to_string())
                .zip(values)
                .collect(),
            filters,
            res: None,
            wd: None,
            unit: default_unit(),
            require: None,
            min_inv_cond: None,
            minimize: None,
            min_voxels: None,
            max_rel_error: None,
            tol: None,
        }
    }

    /// The keys of the grid's variables, in enumeration order (the last varies fastest).
    pub fn variables(&self) -> Vec<&'static str> {
        self.mechanism.params().iter().map(|p| p.key).collect()
    }

    /// Parses a grid file; `origin` names it in messages, with each wrong key's line and column.
    /// Missing variables take the values of the mechanism's default grid.
    pub fn from_toml(text: &str, origin: &str) -> Result<SweepGrid, GridError> {
        SweepGrid::parse(text, origin, true)
    }

    /// [`SweepGrid::from_toml`] of a text the caller generated (from a Python dict): messages
    /// name the key and `origin`, not a line and column the user never saw.
    pub fn from_generated_toml(text: &str, origin: &str) -> Result<SweepGrid, GridError> {
        SweepGrid::parse(text, origin, false)
    }

    fn parse(text: &str, origin: &str, positions: bool) -> Result<SweepGrid, GridError> {
        let toml_error = |e: toml::de::Error| GridError::Toml {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        };
        let file: BTreeMap<String, Spanned<toml::Value>> =
            toml::from_str(text).map_err(toml_error)?;
        let key_error = |key: &str, span: std::ops::Range<usize>, message: String| {
            let at = if positions {
                let (line, column) = line_column(text, span.start);
                format!(" (line {line}, column {column})")
            } else {
                String::new()
            };
            GridError::Key {
                origin: origin.to_string(),
                key: key.to_string(),
                at,
                message,
            }
        };
        // One key's value as a type (the span names it in messages).
        fn typed<T: serde::de::DeserializeOwned>(
            v: &Spanned<toml::Value>,
        ) -> Result<Spanned<T>, String> {
            T::deserialize(v.get_ref().clone())
                .map(|t| Spanned::new(v.span(), t))
                .map_err(|e| e.to_string().trim_end().to_string())
        }
        let get = |key: &str| file.get(key).cloned();
        let kind = match get("mechanism") {
            None => MechanismKind::default(),
            Some(v) => {
                let name: Spanned<String> =
                    typed(&v).map_err(|m| key_error("mechanism", v.span(), m))?;
                MechanismKind::parse(name.get_ref()).ok_or_else(|| {
                    key_error(
                        "mechanism",
                        v.span(),
                        format!(
                            "'{}' is unknown: it must be one of {} (one mechanism per sweep)",
                            name.get_ref(),
                            MechanismKind::names()
                        ),
                    )
                })?
            }
        };
        let variables: Vec<&'static str> = kind.params().iter().map(|p| p.key).collect();
        for (key, v) in &file {
            if !GRID_KEYS.contains(&key.as_str()) && !variables.contains(&key.as_str()) {
                let known: Vec<&str> = variables.iter().copied().chain(GRID_KEYS).collect();
                return Err(key_error(
                    key,
                    v.span(),
                    format!(
                        "unknown key for a {kind} grid (known: {}); a grid sweeps one mechanism",
                        known.join(", ")
                    ),
                ));
            }
        }
        let mut grid = SweepGrid::default_for(kind);
        grid.ratios = match get("ratios") {
            None => true,
            Some(v) => *typed::<bool>(&v)
                .map_err(|m| key_error("ratios", v.span(), m))?
                .get_ref(),
        };
        let mut spans: Vec<Option<std::ops::Range<usize>>> = vec![None; variables.len()];
        for (k, key) in variables.iter().enumerate() {
            let Some(v) = get(key) else { continue };
            let span = v.span();
            spans[k] = Some(span.clone());
            let axis: Axis = Axis::deserialize(v.get_ref().clone())
                .map_err(|e| key_error(key, span.clone(), e.to_string()))?;
            let values = match axis {
                Axis::One(v) => vec![v],
                Axis::List(v) => v,
                Axis::Range(RangeSpec { from, to, step }) => range_values(from, to, step)
                    .map_err(|m| key_error(key, span.clone(), m))?,
                Axis::Other(v) => {
                    return Err(key_error(
                        key,
                        span,
                        format!("{v} is not a number, a list of numbers, or a table with exactly the keys from, to and step"),
                    ))
                }
            };
            if values.is_empty() {
                return Err(key_error(key, span, "no values".into()));
            }
            for &v in &values {
                if !v.is_finite() {
                    return Err(key_error(key, span, format!("{v} is not finite")));
                }
            }
            grid.axes[k].1 = values;
        }
        let filters: Option<Vec<Spanned<String>>> = match get("filters") {
            None => None,
            Some(v) => Some(
                typed::<Vec<String>>(&v)
                    .map_err(|m| key_error("filters", v.span(), m))?
                    .into_inner()
                    .into_iter()
                    .map(|f| Spanned::new(v.span(), f))
                    .collect(),
            ),
        };
        let res: Option<Spanned<u32>> = get("res")
            .map(|v| typed(&v).map_err(|m| key_error("res", v.span(), m)))
            .transpose()?;
        let wd: Option<Spanned<Vec<f64>>> = get("wd")
            .map(|v| typed(&v).map_err(|m| key_error("wd", v.span(), m)))
            .transpose()?;
        // The rule a design file's unit keeps ([`crate::design::check_unit`]).
        let unit: Option<String> = get("unit")
            .map(|v| {
                let unit = typed::<String>(&v).map_err(|m| key_error("unit", v.span(), m))?;
                crate::design::check_unit(unit.get_ref())
                    .map_err(|e| key_error("unit", v.span(), e.to_string()))?;
                Ok::<_, GridError>(unit)
            })
            .transpose()?
            .map(Spanned::into_inner);
        let require: Option<Spanned<String>> = get("require")
            .map(|v| typed(&v).map_err(|m| key_error("require", v.span(), m)))
            .transpose()?;
        let min_inv_cond: Option<Spanned<f64>> = get("min_inv_cond")
            .map(|v| typed(&v).map_err(|m| key_error("min_inv_cond", v.span(), m)))
            .transpose()?;
        // A fraction in (0, 1], for max_rel_error and tol.
        let fraction = |key: &str| -> Result<Option<f64>, GridError> {
            let Some(v) = get(key) else {
                return Ok(None);
            };
            let x = *typed::<f64>(&v)
                .map_err(|m| key_error(key, v.span(), m))?
                .get_ref();
            crate::metrics::check_fraction(key, x)
                .map(Some)
                .map_err(|m| key_error(key, v.span(), m))
        };
        grid.max_rel_error = fraction("max_rel_error")?;
        grid.tol = fraction("tol")?;
        grid.min_voxels = get("min_voxels")
            .map(|v| {
                typed::<u64>(&v)
                    .map(Spanned::into_inner)
                    .map_err(|m| key_error("min_voxels", v.span(), m))
            })
            .transpose()?;
        let minimize: Option<Spanned<String>> = get("minimize")
            .map(|v| typed(&v).map_err(|m| key_error("minimize", v.span(), m)))
            .transpose()?;
        // Without a `filters` key the default grid's filter (b < a) stays; `filters = []`
        // removes it.
        if let Some(filters) = filters {
            grid.filters.clear();
            for f in filters {
                let span = f.span();
                let filter = Filter::parse(f.get_ref())
                    .map_err(|m| key_error("filters", span.clone(), m))?;
                if let Some(v) = filter.variables().find(|v| !variables.contains(v)) {
                    return Err(key_error(
                        "filters",
                        span,
                        format!(
                            "filter '{}' names {v}, which the {kind} has not (its variables: {})",
                            filter.text,
                            variables.join(", ")
                        ),
                    ));
                }
                grid.filters.push(filter);
            }
        }
        if let Some(res) = res {
            let span = res.span();
            let v = crate::workspace::check_resolution("res", res.into_inner())
                .map_err(|m| key_error("res", span, m))?;
            grid.res = Some(v);
        }
        if let Some(wd) = wd {
            let span = wd.span();
            let v = wd.into_inner();
            if v.is_empty() {
                return Err(key_error(
                    "wd",
                    span,
                    "is empty: give at least one weight, e.g. wd = [0, 0.5, 1]".into(),
                ));
            }
            for &w in &v {
                crate::metrics::check_weight(w).map_err(|m| key_error("wd", span.clone(), m))?;
            }
            grid.wd = Some(v);
        }
        if let Some(unit) = unit {
            grid.unit = unit;
        }
        let regions = crate::design::file_regions(text, origin, positions, require, min_inv_cond)
            .map_err(|e| GridError::Region(e.to_string()))?;
        grid.require = regions.require;
        grid.min_inv_cond = regions.min_inv_cond;
        if let Some(m) = minimize {
            let span = m.span();
            let objective = super::objective::Objective::parse(m.get_ref())
                .and_then(|o| o.check(kind).map(|()| o))
                .map_err(|e| key_error("minimize", span, e.to_string()))?;
            grid.minimize = Some(objective);
        }
        // Refused before any counting: 4e13 combinations took days just to count.
        let combinations = grid.combinations_total();
        if combinations > MAX_COMBINATIONS {
            return Err(GridError::TooLarge {
                origin: origin.to_string(),
                combinations,
                limit: MAX_COMBINATIONS,
            });
        }
        // Every value through the design rules, the other variables at harmless values
        // (between parameters, such as θ_min < θ_max, the combinations that break a rule are
        // left out, as a filter would).
        let base: Vec<f64> = kind.params().iter().map(|p| p.probe).collect();
        for (k, (key, values)) in grid.axes.iter().enumerate() {
            for &v in values {
                let mut probe = base.clone();
                probe[k] = v;
                if let Err(e) = grid.design_from(&probe, "probe") {
                    return Err(key_error(
                        key,
                        spans[k].clone().unwrap_or(0..0),
                        e.to_string(),
                    ));
                }
            }
        }
        if grid.combinations().next().is_none() {
            return Err(GridError::Empty(origin.to_string()));
        }
        Ok(grid)
    }

    pub fn load(path: &str) -> Result<SweepGrid, GridError> {
        let text =
            crate::read_capped(std::path::Path::new(path), crate::TOML_CAP).map_err(|source| {
                GridError::Io {
                    path: path.to_string(),
                    cause: source,
                }
            })?;
        SweepGrid::from_toml(&text, path)
    }

    /// The design of one combination of values (in the order of the parameter table).
    pub fn design_from(&self, v: &[f64], name: &str) -> Result<Design, crate::design::DesignError> {
        DesignInput {
            name: Some(name.to_string()),
            mechanism: Some((self.mechanism, String::new())),
            values: self
                .mechanism
                .params()
                .iter()
                .zip(v)
                .map(|(p, &value)| {
                    let ratio = self.ratios && p.ratio;
                    (p.key.to_string(), Located::length(value, ratio))
                })
                .collect(),
            ..DesignInput::default()
        }
        .validate()
        .map(|mut d| {
            d.unit.clone_from(&self.unit);
            d
        })
    }

    /// The value combinations that pass the filters, in enumeration order (the last variable
    /// fastest), without building designs.
    fn combinations(&self) -> impl Iterator<Item = Values> + '_ {
        let total: u64 = self.axes.iter().map(|a| a.1.len() as u64).product();
        let n = self.axes.len();
        (0..total).filter_map(move |mut flat| {
            let mut v = [0.0; MAX_VARIABLES];
            for k in (0..n).rev() {
                let len = self.axes[k].1.len() as u64;
                v[k] = self.axes[k].1[(flat % len) as usize];
                flat /= len;
            }
            self.admits(&v[..n]).then_some(v)
        })
    }

    /// Whether a combination passes the filters and the mechanism's rules between parameters.
    pub fn admits(&self, v: &[f64]) -> bool {
        let kind = self.mechanism;
        self.filters.iter().all(|f| f.holds(kind, v)) && self.within_rules(v)
    }

    /// The mechanism's rules between parameters (θ_min < θ_max), on the values as given.
    fn within_rules(&self, v: &[f64]) -> bool {
        self.mechanism.check_values(v).is_ok()
    }

    /// Every combination that passes the filters, numbered from 0 in enumeration order (the last
    /// variable fastest). Lazy: nothing is stored per design.
    pub fn designs(&self) -> impl Iterator<Item = (u64, Design)> + '_ {
        let n = self.axes.len();
        self.combinations().enumerate().map(move |(i, v)| {
            let d = self
                .design_from(&v[..n], &format!("d{i}"))
                .expect("grid values were validated");
            (i as u64, d)
        })
    }

    /// Value combinations before the filters: what `count` has to go through.
    pub fn combinations_total(&self) -> u64 {
        self.axes
            .iter()
            .map(|a| a.1.len() as u64)
            .fold(1u64, u64::saturating_mul)
    }

    /// The number of designs the grid spans (counting the filtered combinations only, so that
    /// an enormous grid is counted in seconds, not built).
    pub fn count(&self) -> u64 {
        self.combinations().count() as u64
    }

    /// The bounds of each variable (for the local search of `--refine`).
    pub fn bounds(&self) -> BTreeMap<&'static str, (f64, f64)> {
        self.variables()
            .into_iter()
            .zip(self.axes.iter().map(|a| &a.1))
            .map(|(k, a)| {
                let lo = a.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                (k, (lo, hi))
            })
            .collect()
    }
}

/// The grid's axes in sweep.json: a table from variable name to its values, in the order of
/// the parameter table, rather than an anonymous list of lists (read back in the file's order).
mod axes_by_name {
    use serde::de::{MapAccess, Visitor};
    use serde::ser::SerializeMap;
    use serde::{Deserializer, Serializer};

    pub fn serialize<S: Serializer>(axes: &[(String, Vec<f64>)], s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(axes.len()))?;
        for (name, values) in axes {
            m.serialize_entry(name, values)?;
        }
        m.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(
        d: D,
    ) -> Result<Vec<(String, Vec<f64>)>, D::Error> {
        struct InOrder;
        impl<'de> Visitor<'de> for InOrder {
            type Value = Vec<(String, Vec<f64>)>;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table from variable name to its values")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(entry) = map.next_entry()? {
                    out.push(entry);
                }
                Ok(out)
            }
        }
        d.deserialize_map(InOrder)
    }
}

/// from, from + step, ..., up to `to` (inclusive within rounding).
fn range_values(from: f64, to: f64, step: f64) -> Result<Vec<f64>, String> {
    if !(from.is_finite() && to.is_finite() && step.is_finite()) {
        return Err("from, to and step must be finite".into());
    }
    if step <= 0.0 {
        return Err(format!("step = {step} must be > 0"));
    }
    if to < from {
        return Err(format!("to = {to} must be >= from = {from}"));
    }
    let count = ((to - from) / step + 1e-9).floor() + 1.0;
    if count.is_nan() || count > 1_000_000.0 {
        return Err(format!("{count} values; at most 1000000 per variable"));
    }
    let n = count as u64;
    // from + i·step rounded to 12 significant digits, so that 0.1 steps give 0.3, not
    // 0.30000000000000004, and two grids with the same numbers give the same designs.
    Ok((0..n)
        .map(|i| {
            let v = from + i as f64 * step;
            format!("{v:.11e}").parse().unwrap()
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_grid_has_1568_designs() {
        assert_eq!(SweepGrid::paper().count(), 1568);
    }

    #[test]
    fn rotary_delta_grid_has_540_designs() {
        let g = SweepGrid::rotary_delta();
        assert_eq!(g.count(), 540);
        let (_, d) = g.designs().next().unwrap();
        assert_eq!(d.mechanism, MechanismKind::RotaryDelta);
        assert_eq!(d.value("base"), 0.4 * 300.0);
    }

    #[test]
    fn filters_parse() {
        let k = MechanismKind::Puu3;
        let f = Filter::parse("b < a").unwrap();
        assert!(f.holds(k, &[2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!(!f.holds(k, &[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!(Filter::parse("l >= 2.5")
            .unwrap()
            .holds(k, &[0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0]));
        assert!(Filter::parse("c < a").is_err());
        assert!(Filter::parse("a b").is_err());
    }

    #[test]
    fn ranges_are_clean_decimals() {
        assert_eq!(
            range_values(0.0, 0.3, 0.1).unwrap(),
            vec![0.0, 0.1, 0.2, 0.3]
        );
        assert!(range_values(1.0, 0.0, 0.1).is_err());
        assert!(range_values(0.0, 1.0, 0.0).is_err());
        assert!(range_values(1.0, 2.0, 1e-300)
            .unwrap_err()
            .contains("at most"));
        assert_eq!(
            range_values(1e-13, 3e-13, 1e-13).unwrap(),
            vec![1e-13, 2e-13, 3e-13]
        );
    }
}
