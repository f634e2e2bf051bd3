//! Sweep grids: a TOML file that gives each design variable as a value, a list, or a range with a
//! step, plus filters such as `b < a`; and the lazy, numbered enumeration of the designs it spans.

use crate::design::{line_column, Design, DesignInput, Located};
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
    #[error("{origin}: key `{key}` (line {line}, column {column}): {message}")]
    Key {
        origin: String,
        key: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// A usable-region key is wrong (the message names it, with line and column).
    #[error("{0}")]
    Region(String),
    /// The grid spans no design at all.
    #[error("{0}: the grid spans no design (check the ranges and the filters)")]
    Empty(String),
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

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct GridFile {
    #[serde(default)]
    ratios: Option<bool>,
    a: Option<Spanned<Axis>>,
    b: Option<Spanned<Axis>>,
    l: Option<Spanned<Axis>>,
    alpha: Option<Spanned<Axis>>,
    theta: Option<Spanned<Axis>>,
    stroke: Option<Spanned<Axis>>,
    cone: Option<Spanned<Axis>>,
    filters: Option<Vec<Spanned<String>>>,
    res: Option<Spanned<u32>>,
    wd: Option<Spanned<Vec<f64>>>,
    unit: Option<String>,
    require: Option<Spanned<String>>,
    min_inv_cond: Option<Spanned<f64>>,
    minimize: Option<Spanned<String>>,
}

/// The names of the grid variables, in enumeration order (the last varies fastest).
pub const VARIABLES: [&str; 7] = ["a", "b", "l", "alpha", "theta", "stroke", "cone"];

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

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
enum Operand {
    Var(usize),
    Num(f64),
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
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
            if let Some(i) = VARIABLES.iter().position(|v| *v == s) {
                Ok(Operand::Var(i))
            } else if s.parse::<f64>().is_ok_and(|v| !v.is_finite()) {
                Err(format!("filter '{text}': '{s}' is not a finite number"))
            } else {
                s.parse::<f64>().map(Operand::Num).map_err(|_| {
                    format!(
                        "filter '{text}': '{s}' is neither a number nor a variable ({})",
                        VARIABLES.join(", ")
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

    /// Whether the filter holds for values in the order of [`VARIABLES`].
    pub fn holds(&self, values: &[f64; 7]) -> bool {
        let get = |o: Operand| match o {
            Operand::Var(i) => values[i],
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
    /// When true, a, b and l are multiples of the stroke (in the grid and in filters).
    pub ratios: bool,
    /// The values of each variable, in the order of [`VARIABLES`] (by name in sweep.json).
    #[serde(with = "axes_by_name")]
    pub axes: Vec<Vec<f64>>,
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
    pub minimize: Option<crate::regions::Objective>,
}

fn default_unit() -> String {
    "units".to_string()
}

impl SweepGrid {
    /// docs/model.md §7: 0.5 ≤ a/Δd, b/Δd ≤ 4 and 1 ≤ l/Δd ≤ 4 in steps of 0.5, α = 0..105° in steps of
    /// 15°, θ = 0, η = 20°, Δd = 2, b < a: 1568 designs.
    pub fn paper() -> SweepGrid {
        let steps = |from: f64, to: f64, step: f64| range_values(from, to, step).unwrap();
        SweepGrid {
            ratios: true,
            axes: vec![
                steps(0.5, 4.0, 0.5),
                steps(0.5, 4.0, 0.5),
                steps(1.0, 4.0, 0.5),
                steps(0.0, 105.0, 15.0),
                vec![0.0],
                vec![2.0],
                vec![20.0],
            ],
            filters: vec![Filter::parse("b < a").unwrap()],
            res: None,
            wd: None,
            unit: default_unit(),
            require: None,
            min_inv_cond: None,
            minimize: None,
        }
    }

    /// Parses a grid file; `origin` names it in messages. Missing variables take the paper
    /// grid's values.
    pub fn from_toml(text: &str, origin: &str) -> Result<SweepGrid, GridError> {
        let file: GridFile = toml::from_str(text).map_err(|e| GridError::Toml {
            origin: origin.to_string(),
            message: e.to_string().trim_end().to_string(),
        })?;
        let key_error = |key: &str, span: std::ops::Range<usize>, message: String| {
            let (line, column) = line_column(text, span.start);
            GridError::Key {
                origin: origin.to_string(),
                key: key.to_string(),
                line,
                column,
                message,
            }
        };
        let mut grid = SweepGrid::paper();
        grid.ratios = file.ratios.unwrap_or(true);
        let given = [
            file.a,
            file.b,
            file.l,
            file.alpha,
            file.theta,
            file.stroke,
            file.cone,
        ];
        let mut spans: [Option<std::ops::Range<usize>>; 7] = Default::default();
        for (k, axis) in given.into_iter().enumerate() {
            let Some(axis) = axis else { continue };
            let span = axis.span();
            spans[k] = Some(span.clone());
            let values = match axis.into_inner() {
                Axis::One(v) => vec![v],
                Axis::List(v) => v,
                Axis::Range(RangeSpec { from, to, step }) => range_values(from, to, step)
                    .map_err(|m| key_error(VARIABLES[k], span.clone(), m))?,
                Axis::Other(v) => {
                    return Err(key_error(
                        VARIABLES[k],
                        span,
                        format!("{v} is not a number, a list of numbers, or a table with exactly the keys from, to and step"),
                    ))
                }
            };
            if values.is_empty() {
                return Err(key_error(VARIABLES[k], span, "no values".into()));
            }
            for &v in &values {
                if !v.is_finite() {
                    return Err(key_error(VARIABLES[k], span, format!("{v} is not finite")));
                }
            }
            grid.axes[k] = values;
        }
        // Without a `filters` key the §7 filter b < a stays; `filters = []` removes it.
        if let Some(filters) = file.filters {
            grid.filters.clear();
            for f in filters {
                let span = f.span();
                grid.filters
                    .push(Filter::parse(f.get_ref()).map_err(|m| key_error("filters", span, m))?);
            }
        }
        if let Some(res) = file.res {
            let span = res.span();
            let v = res.into_inner();
            if !crate::workspace::RESOLUTION_RANGE.contains(&v) {
                return Err(key_error(
                    "res",
                    span,
                    format!("{v} is out of range 8..=1024"),
                ));
            }
            grid.res = Some(v);
        }
        if let Some(wd) = file.wd {
            let span = wd.span();
            let v = wd.into_inner();
            if v.is_empty() {
                return Err(key_error(
                    "wd",
                    span,
                    "is empty: give at least one weight, e.g. wd = [0, 0.5, 1]".into(),
                ));
            }
            if let Some(w) = v.iter().find(|w| !(0.0..=1.0).contains(*w)) {
                return Err(key_error(
                    "wd",
                    span,
                    format!("{w} is out of range: weights must be in [0, 1]"),
                ));
            }
            grid.wd = Some(v);
        }
        if let Some(unit) = file.unit {
            grid.unit = unit;
        }
        let regions = crate::design::file_regions(text, origin, file.require, file.min_inv_cond)
            .map_err(|e| GridError::Region(e.to_string()))?;
        grid.require = regions.require;
        grid.min_inv_cond = regions.min_inv_cond;
        if let Some(m) = file.minimize {
            let span = m.span();
            grid.minimize = Some(
                crate::regions::Objective::parse(m.get_ref())
                    .map_err(|e| key_error("minimize", span, e.to_string()))?,
            );
        }
        // Every value through the design rules, the other variables at harmless values.
        let base = [2.0, 1.0, 2.0, 45.0, 0.0, 2.0, 20.0];
        for (k, values) in grid.axes.iter().enumerate() {
            for &v in values {
                let mut probe = base;
                probe[k] = v;
                if let Err(e) = grid.design_from(&probe, "probe") {
                    return Err(key_error(
                        VARIABLES[k],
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
        let text = std::fs::read_to_string(path).map_err(|source| GridError::Io {
            path: path.to_string(),
            cause: source,
        })?;
        SweepGrid::from_toml(&text, path)
    }

    /// The design of one combination of values (in the order of [`VARIABLES`]).
    pub fn design_from(
        &self,
        v: &[f64; 7],
        name: &str,
    ) -> Result<Design, crate::design::DesignError> {
        DesignInput {
            name: Some(name.to_string()),
            values: VARIABLES
                .iter()
                .zip(v)
                .map(|(key, &value)| {
                    let ratio = self.ratios && matches!(*key, "a" | "b" | "l");
                    (key.to_string(), Located::length(value, ratio))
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
    fn combinations(&self) -> impl Iterator<Item = [f64; 7]> + '_ {
        let total: u64 = self.axes.iter().map(|a| a.len() as u64).product();
        (0..total).filter_map(move |mut flat| {
            let mut v = [0.0; 7];
            for k in (0..7).rev() {
                let n = self.axes[k].len() as u64;
                v[k] = self.axes[k][(flat % n) as usize];
                flat /= n;
            }
            self.filters.iter().all(|f| f.holds(&v)).then_some(v)
        })
    }

    /// Every combination that passes the filters, numbered from 0 in enumeration order (the last
    /// variable fastest). Lazy: nothing is stored per design.
    pub fn designs(&self) -> impl Iterator<Item = (u64, Design)> + '_ {
        self.combinations().enumerate().map(|(i, v)| {
            let d = self
                .design_from(&v, &format!("d{i}"))
                .expect("grid values were validated");
            (i as u64, d)
        })
    }

    /// Value combinations before the filters: what `count` has to go through.
    pub fn combinations_total(&self) -> u64 {
        self.axes
            .iter()
            .map(|a| a.len() as u64)
            .fold(1u64, u64::saturating_mul)
    }

    /// The number of designs the grid spans (counting the filtered combinations only, so that
    /// an enormous grid is counted in seconds, not built).
    pub fn count(&self) -> u64 {
        self.combinations().count() as u64
    }

    /// The bounds of each variable (for the local search of `--refine`).
    pub fn bounds(&self) -> BTreeMap<&'static str, (f64, f64)> {
        VARIABLES
            .iter()
            .zip(&self.axes)
            .map(|(k, a)| {
                let lo = a.iter().cloned().fold(f64::INFINITY, f64::min);
                let hi = a.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
                (*k, (lo, hi))
            })
            .collect()
    }
}

/// The grid's axes in sweep.json: a table from variable name to its values, in the order of
/// [`VARIABLES`], rather than an anonymous list of lists.
mod axes_by_name {
    use super::VARIABLES;
    use serde::de::Error;
    use serde::ser::SerializeMap;
    use serde::{Deserialize, Deserializer, Serializer};
    use std::collections::BTreeMap;

    pub fn serialize<S: Serializer>(axes: &[Vec<f64>], s: S) -> Result<S::Ok, S::Error> {
        let mut m = s.serialize_map(Some(axes.len()))?;
        for (name, values) in VARIABLES.iter().zip(axes) {
            m.serialize_entry(name, values)?;
        }
        m.end()
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<Vec<f64>>, D::Error> {
        let mut m = BTreeMap::<String, Vec<f64>>::deserialize(d)?;
        VARIABLES
            .iter()
            .map(|name| m.remove(*name).ok_or_else(|| D::Error::missing_field(name)))
            .collect()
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
    fn filters_parse() {
        let f = Filter::parse("b < a").unwrap();
        assert!(f.holds(&[2.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!(!f.holds(&[1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]));
        assert!(Filter::parse("l >= 2.5")
            .unwrap()
            .holds(&[0.0, 0.0, 2.5, 0.0, 0.0, 0.0, 0.0]));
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
