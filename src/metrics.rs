//! The performance indices of docs/model.md §6 from a design's [`Sums`], their error estimates,
//! and the one table of metric columns.

use crate::design::Design;
use crate::mechanism::MechanismKind;
use crate::regions::{Region, RegionSpec, Regions, RequiredFit};
use crate::sums::Sums;
use crate::workspace::VoxelGrid;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;

/// How far to trust V, GDI and SUR at the resolution used: the half-widths of intervals that held
/// the converged value for at least 95 % of the calibration designs (`tests/errors.rs`; README
/// "How far to trust the numbers"), absolute and relative to the value.
///
/// The estimates come from the evaluation itself. Every voxel whose eight sub-points
/// ([`crate::mechanism::puu3::subvoxel::sub_point`]) may not share its centre's feasibility (on the boundary of
/// the classification, with a constraint's surface within the sub-points' reach; see
/// `cpu::reduce` and `reduce.wgsl`) gets its share f of feasible sub-points, so that N + Σ(f − χ) is the count of a lattice twice as fine and
/// E_V = h³·Σ(f − χ) the change of V from refining once. With P such voxels (of N feasible),
/// U_V = 1.5·|E_V| + 0.5·√P·h³ + 0.005·P·h³: 1.5 times the change (the finer lattice errs too,
/// about a quarter as much for smooth boundaries, more where the workspace has creases), a floor for
/// a change that cancels by chance, and a term for the errors that fall only like h (creases in
/// the grid's plane of symmetry). For GDI the shares weight 1/κ at the voxel centres:
/// E_G = (Σw + Σ(f − χ)w)/(N + Σ(f − χ)) − GDI, U_G = 2·|E_G| + 0.05·√P·GDI/N. SUR = V/V* also
/// carries the error of max|p_z| (the top of the workspace lies up to about a voxel beyond the
/// last feasible centre): U_S = SUR·(U_V/V + h/max|p_z|).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct Errors {
    pub volume: f64,
    pub volume_rel: f64,
    pub gdi: f64,
    pub gdi_rel: f64,
    pub sur: f64,
    pub sur_rel: f64,
}

/// The calibrated factors of [`Errors`].
const VOLUME_CHANGE_FACTOR: f64 = 1.5;
const VOLUME_FLOOR_FACTOR: f64 = 0.5;
const VOLUME_CREASE_FACTOR: f64 = 0.005;
const GDI_CHANGE_FACTOR: f64 = 2.0;
const GDI_FLOOR_FACTOR: f64 = 0.05;
const TOP_FACTOR: f64 = 1.0;

impl Errors {
    /// The estimates from a design's sums on a grid of voxel edge h (all 0 for an empty workspace).
    pub fn from_sums(s: &Sums, h: f64, volume: f64, gdi: f64, sur: f64, max_abs_z: f64) -> Errors {
        if s.feasible == 0 {
            return Errors::default();
        }
        let h3 = h * h * h;
        let n = s.feasible as f64;
        let refined = s.refined_voxels as f64;
        let volume_err = VOLUME_CHANGE_FACTOR * (s.fraction_excess * h3).abs()
            + VOLUME_FLOOR_FACTOR * refined.sqrt() * h3
            + VOLUME_CREASE_FACTOR * refined * h3;
        let finer_n = n + s.fraction_excess;
        let gdi_change = if finer_n > 0.0 {
            (s.sum_inv_cond + s.fraction_excess_inv_cond) / finer_n - gdi
        } else {
            gdi
        };
        let gdi_err =
            GDI_CHANGE_FACTOR * gdi_change.abs() + GDI_FLOOR_FACTOR * refined.sqrt() * gdi / n;
        let rel = |e: f64, v: f64| if v > 0.0 { e / v } else { 0.0 };
        let volume_rel = rel(volume_err, volume);
        // A top at z ≈ 0 (SUR's V* vanishing) must not make the ratio infinite.
        let sur_rel = volume_rel + rel(TOP_FACTOR * h, max_abs_z.max(0.5 * h));
        Errors {
            volume: volume_err,
            volume_rel,
            gdi: gdi_err,
            gdi_rel: rel(gdi_err, gdi),
            sur: sur * sur_rel,
            sur_rel,
        }
    }
}

/// When a design's figures are too coarse to rank it: fewer feasible voxels than `min_voxels`,
/// or a relative error of V or GDI above `max_rel_error`. Such designs are flagged
/// (`under_resolved`) and left out of a sweep's optima, Pareto front and refinement starts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trust {
    pub min_voxels: u64,
    pub max_rel_error: f64,
}

impl Default for Trust {
    fn default() -> Self {
        Trust {
            min_voxels: DEFAULT_MIN_VOXELS,
            max_rel_error: DEFAULT_MAX_REL_ERROR,
        }
    }
}

/// Defaults of [`Trust`].
pub const DEFAULT_MIN_VOXELS: u64 = 200;
pub const DEFAULT_MAX_REL_ERROR: f64 = 0.05;

impl Trust {
    /// Whether a design with these figures is under-resolved. A grid with no feasible voxel is
    /// not, by these figures alone: see [`Metrics::judge`], which flags it where the home pose
    /// is feasible.
    pub fn under_resolved(&self, feasible: u64, e: &Errors) -> bool {
        feasible > 0
            && (feasible < self.min_voxels
                || e.volume_rel > self.max_rel_error
                || e.gdi_rel > self.max_rel_error)
    }
}

/// The default weights w_d of the mixed index.
pub const DEFAULT_WEIGHTS: [f64; 3] = [0.0, 0.5, 1.0];

/// Every index of one design's workspace.
#[derive(Debug, Clone, Serialize)]
pub struct Metrics {
    pub design: Design,
    /// Whether the home pose can be assembled; when not, the workspace is empty.
    pub assembled: bool,
    /// Workspace volume V (absolute units³).
    pub volume: f64,
    /// V / Δd³.
    pub volume_per_stroke3: f64,
    /// Global dexterity index: mean 1/κ over the feasible voxels.
    pub gdi: f64,
    /// Robot size V* = (3√3/4) a² max|p_z| (3-PUU), π (R + L)² max|p_z| (rotary delta).
    pub robot_size: f64,
    pub max_abs_z: f64,
    /// Space utility ratio V / V*.
    pub sur: f64,
    /// SUR > 1: the workspace leaves the robot's size V* (a sweep leaves such designs out of its
    /// optima by default).
    pub sur_above_one: bool,
    /// Mixed index η = w_d GDI + (1 - w_d) SUR for each requested w_d (key: w_d as text).
    pub mixed: BTreeMap<String, f64>,
    pub feasible_voxels: u64,
    /// How far to trust V, GDI and SUR (half-widths of ~95 % intervals).
    pub errors: Errors,
    /// Too coarse to rank (see [`Trust`] and [`Metrics::judge`]).
    pub under_resolved: bool,
    pub total_voxels: u64,
    pub voxel_size: f64,
    pub bbox_min: [f64; 3],
    pub bbox_max: [f64; 3],
    /// Voxels along the longest edge (as asked), and along x, y, z (as laid).
    pub resolution: u32,
    pub dims: [u32; 3],
    /// How many times the grid had to grow because its outer layer was not empty.
    pub box_growths: u32,
    /// Whether the grid was fitted to a thin workspace instead of laid over the provable box ...
    pub fitted_grid: bool,
    /// ... around the home pose only (no probe of the whole box saw the workspace), so that a
    /// part elsewhere may be missed: such a design is under-resolved.
    pub fitted_locally: bool,
    /// Whether the home pose is feasible: such a design has a workspace, so a grid that shows no
    /// feasible voxel of it is under-resolved, never empty.
    pub home_feasible: bool,
    pub fail_counts: BTreeMap<&'static str, u64>,
    /// The usable cylinder and box, and the required region when one was given.
    pub regions: Regions,
    pub backend: String,
    pub seconds: f64,
    pub voxels_per_second: f64,
}

/// Formats a weight as a stable JSON key ("0", "0.5", "1").
/// Formats a weight as a JSON key and CSV column suffix: the shortest text that reads back as the
/// same number ("0", "0.5", "0.1234567"), so that distinct weights never share a key.
pub fn weight_key(w: f64) -> String {
    format!("{}", w + 0.0)
}

/// Checks a weight w_d of the mixed index, from `--wd` or a grid file's `wd`: 0 <= w_d <= 1.
pub fn check_weight(w: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&w) {
        Ok(w)
    } else {
        Err(format!(
            "{} is out of range: wd must be 0 <= wd <= 1",
            crate::design::show_number(w)
        ))
    }
}

/// Checks a relative error bound, `tol` or `max_rel_error` (a flag or a grid file's key):
/// 0 < x <= 1.
pub fn check_fraction(key: &str, x: f64) -> Result<f64, String> {
    if x.is_finite() && x > 0.0 && x <= 1.0 {
        Ok(x)
    } else {
        Err(format!(
            "{} is out of range: {key} must be 0 < {key} <= 1",
            crate::design::show_number(x)
        ))
    }
}

/// The weights without repeats, in the order given.
pub fn unique_weights(weights: &[f64]) -> Vec<f64> {
    let mut out: Vec<f64> = Vec::new();
    for &w in weights {
        if !out.contains(&w) {
            out.push(w);
        }
    }
    out
}

/// The mixed index of docs/model.md §6.
pub fn mixed_index(gdi: f64, sur: f64, wd: f64) -> f64 {
    wd * gdi + (1.0 - wd) * sur
}

impl Metrics {
    /// Turns a design's sums on its grid into the indices. `grid` is None when the workspace is
    /// empty for certain and nothing was evaluated.
    #[allow(clippy::too_many_arguments)]
    pub fn from_sums(
        design: &Design,
        assembled: bool,
        grid: Option<&VoxelGrid>,
        resolution: u32,
        sums: &Sums,
        regions: &Regions,
        box_growths: u32,
        weights: &[f64],
        backend: &str,
        seconds: f64,
    ) -> Metrics {
        let voxel_size = grid.map_or(0.0, |g| g.voxel_size);
        let total = grid.map_or(0, |g| g.total());
        let volume = sums.feasible as f64 * voxel_size.powi(3);
        let gdi = if sums.feasible > 0 {
            sums.sum_inv_cond / sums.feasible as f64
        } else {
            0.0
        };
        let max_abs_z = if sums.feasible > 0 {
            sums.max_abs_z
        } else {
            0.0
        };
        let robot_size = crate::mechanism::robot_size(design, max_abs_z);
        let sur = if robot_size > 0.0 {
            volume / robot_size
        } else {
            0.0
        };
        let bounds = grid.map(|g| g.bounds());
        let errors = Errors::from_sums(sums, voxel_size, volume, gdi, sur, max_abs_z);
        Metrics {
            design: design.clone(),
            assembled,
            volume,
            volume_per_stroke3: volume / design.value(design.mechanism.reference_length()).powi(3),
            gdi,
            robot_size,
            max_abs_z,
            sur,
            sur_above_one: sur > 1.0,
            mixed: weights
                .iter()
                .map(|&w| (weight_key(w), mixed_index(gdi, sur, w)))
                .collect(),
            feasible_voxels: sums.feasible,
            errors,
            // Set by [`Metrics::judge`], which also knows how the grid was fitted.
            under_resolved: false,
            total_voxels: total,
            voxel_size,
            bbox_min: bounds.map_or([0.0; 3], |b| b.min),
            bbox_max: bounds.map_or([0.0; 3], |b| b.max),
            resolution,
            dims: grid.map_or([0; 3], |g| g.dims),
            box_growths,
            fitted_grid: false,
            fitted_locally: false,
            home_feasible: false,
            fail_counts: design
                .mechanism
                .reasons()
                .iter()
                .zip(sums.fail_counts)
                .map(|(r, n)| (r.key, n))
                .collect(),
            regions: *regions,
            backend: backend.to_string(),
            seconds,
            voxels_per_second: if seconds > 0.0 {
                total as f64 / seconds
            } else {
                0.0
            },
        }
    }
}

impl Metrics {
    /// The metrics of a design with nothing evaluated: what its design columns (name and
    /// parameters) read, for checking a row read back against its design.
    pub fn of_design(design: &Design) -> Metrics {
        Metrics::from_sums(
            design,
            false,
            None,
            0,
            &Sums::default(),
            &Regions::default(),
            0,
            &[],
            "",
            0.0,
        )
    }
}

impl Metrics {
    /// Flags the design under-resolved or not by these thresholds; also where the grid was fitted
    /// around the home pose only, or shows no feasible voxel though the home pose is feasible
    /// (a workspace thinner than a voxel, or of no volume).
    pub fn judge(&mut self, trust: &Trust) {
        self.under_resolved = self.fitted_locally
            || (self.home_feasible && self.feasible_voxels == 0)
            || trust.under_resolved(self.feasible_voxels, &self.errors);
    }
}

/// What a column's numbers are, for headers, units and the printed tables.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Unit {
    /// A pure number (an index, a ratio, 1/κ).
    Number,
    /// A length in the design's unit.
    Length,
    /// A volume in the design's unit cubed.
    Volume,
    /// Degrees.
    Angle,
    /// A count of voxels or grid steps.
    Count,
    /// true / false (1 / 0 where a number is needed).
    Flag,
    /// Text (the design's name, the backend).
    Text,
    /// Seconds, or per second: how the run went, not the design.
    Run,
}

/// One value of a column.
#[derive(Debug, Clone, PartialEq)]
pub enum Cell {
    Num(f64),
    Int(u64),
    Flag(bool),
    Text(String),
}

impl Cell {
    /// The CSV text: floats in Rust's shortest round-trip form, always with a decimal point or
    /// an exponent ("2.0", not "2"), so that every reader types a real-valued column as float
    /// whatever values one sweep happens to have.
    pub fn text(&self) -> String {
        match self {
            Cell::Num(v) => format!("{v:?}"),
            Cell::Int(v) => v.to_string(),
            Cell::Flag(v) => v.to_string(),
            Cell::Text(v) => v.clone(),
        }
    }
    /// The value as a number (a flag as 1 / 0), None for text.
    pub fn number(&self) -> Option<f64> {
        match self {
            Cell::Num(v) => Some(*v),
            Cell::Int(v) => Some(*v as f64),
            Cell::Flag(v) => Some(f64::from(u8::from(*v))),
            Cell::Text(_) => None,
        }
    }
}

/// Reads a column's value from a design's metrics.
pub type Getter = Box<dyn Fn(&Metrics) -> Cell + Send + Sync>;

/// A per-design metric: its name (CSV header, candidate key), its unit, and how it is read from
/// the metrics. [`columns`] is the one list: the CSV header and rows, the sweep's candidates and
/// the region lines of the printed tables all come from it, so a new metric is added there.
pub struct Column {
    pub name: String,
    pub unit: Unit,
    pub get: Getter,
}

fn col(name: &str, unit: Unit, get: impl Fn(&Metrics) -> Cell + Send + Sync + 'static) -> Column {
    Column {
        name: name.to_string(),
        unit,
        get: Box::new(get),
    }
}

fn region_columns(prefix: &str, width: &str, pick: fn(&Regions) -> Region) -> Vec<Column> {
    let num = |f: fn(&Region) -> f64| move |m: &Metrics| Cell::Num(f(&pick(&m.regions)));
    vec![
        col(&format!("{prefix}_{width}"), Unit::Length, num(|r| r.width)),
        col(&format!("{prefix}_height"), Unit::Length, num(|r| r.height)),
        col(&format!("{prefix}_z_lo"), Unit::Length, num(|r| r.z_lo)),
        col(&format!("{prefix}_z_hi"), Unit::Length, num(|r| r.z_hi)),
        col(&format!("{prefix}_volume"), Unit::Volume, num(|r| r.volume)),
        col(
            &format!("{prefix}_mean_inv_cond"),
            Unit::Number,
            num(|r| r.mean_inv_cond),
        ),
        col(
            &format!("{prefix}_min_inv_cond"),
            Unit::Number,
            num(|r| r.min_inv_cond),
        ),
    ]
}

/// The columns of a design's row, in order, for a run with these weights and region settings
/// (the required-region columns only with a requirement), with the run's own columns `extra`
/// (a sweep's objective: `sweep::Objective::columns`) before the timing ones.
pub fn columns(
    kind: MechanismKind,
    weights: &[f64],
    spec: &RegionSpec,
    extra: Vec<Column>,
) -> Vec<Column> {
    let num = |f: fn(&Metrics) -> f64| move |m: &Metrics| Cell::Num(f(m));
    let int = |f: fn(&Metrics) -> u64| move |m: &Metrics| Cell::Int(f(m));
    let mut c = vec![col("name", Unit::Text, |m| {
        Cell::Text(m.design.name.clone())
    })];
    // The parameters from the mechanism's table: the ratio ones (which come first), their
    // ratios, then the rest.
    let params = kind.params();
    let value = |i: usize| move |m: &Metrics| Cell::Num(m.design.values[i]);
    let unit = |k: crate::mechanism::ParamKind| match k {
        crate::mechanism::ParamKind::Length => Unit::Length,
        crate::mechanism::ParamKind::Angle => Unit::Angle,
    };
    let ratios = params.iter().take_while(|p| p.ratio).count();
    for (i, p) in params[..ratios].iter().enumerate() {
        c.push(col(p.column, unit(p.kind), value(i)));
    }
    let reference = kind
        .param_index(kind.reference_length())
        .expect("in the table");
    for (i, p) in params[..ratios].iter().enumerate() {
        c.push(col(
            &format!("{}_ratio", p.column),
            Unit::Number,
            move |m| Cell::Num(m.design.values[i] / m.design.values[reference]),
        ));
    }
    for (i, p) in params.iter().enumerate().skip(ratios) {
        c.push(col(p.column, unit(p.kind), value(i)));
    }
    c.extend([
        col("assembled", Unit::Flag, |m| Cell::Flag(m.assembled)),
        col("volume", Unit::Volume, num(|m| m.volume)),
        col(
            "volume_per_stroke3",
            Unit::Number,
            num(|m| m.volume_per_stroke3),
        ),
        col("gdi", Unit::Number, num(|m| m.gdi)),
        col("sur", Unit::Number, num(|m| m.sur)),
        // SUR > 1: the workspace leaves V* (left out of sweep optima by default).
        col("sur_above_one", Unit::Flag, |m| Cell::Flag(m.sur_above_one)),
        col("robot_size", Unit::Volume, num(|m| m.robot_size)),
        col("max_abs_z", Unit::Length, num(|m| m.max_abs_z)),
        // How far to trust V, GDI and SUR (see Errors), and whether that is too coarse to rank.
        col("volume_err", Unit::Volume, num(|m| m.errors.volume)),
        col("volume_rel_err", Unit::Number, num(|m| m.errors.volume_rel)),
        col("gdi_err", Unit::Number, num(|m| m.errors.gdi)),
        col("gdi_rel_err", Unit::Number, num(|m| m.errors.gdi_rel)),
        col("sur_err", Unit::Number, num(|m| m.errors.sur)),
        col("sur_rel_err", Unit::Number, num(|m| m.errors.sur_rel)),
        col("under_resolved", Unit::Flag, |m| {
            Cell::Flag(m.under_resolved)
        }),
    ]);
    for &w in weights {
        let key = weight_key(w);
        c.push(col(&format!("mixed_{key}"), Unit::Number, move |m| {
            Cell::Num(m.mixed[&key])
        }));
    }
    c.extend([
        col("feasible_voxels", Unit::Count, int(|m| m.feasible_voxels)),
        col("total_voxels", Unit::Count, int(|m| m.total_voxels)),
        col("voxel_size", Unit::Length, num(|m| m.voxel_size)),
    ]);
    for (end, pick) in [("min", 0), ("max", 1)] {
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            c.push(col(&format!("bbox_{end}_{axis}"), Unit::Length, move |m| {
                Cell::Num(if pick == 0 {
                    m.bbox_min[k]
                } else {
                    m.bbox_max[k]
                })
            }));
        }
    }
    c.push(col("resolution", Unit::Count, |m| {
        Cell::Int(u64::from(m.resolution))
    }));
    for (k, axis) in ["nx", "ny", "nz"].into_iter().enumerate() {
        c.push(col(axis, Unit::Count, move |m| {
            Cell::Int(u64::from(m.dims[k]))
        }));
    }
    c.push(col("box_growths", Unit::Count, |m| {
        Cell::Int(u64::from(m.box_growths))
    }));
    c.push(col("fitted_grid", Unit::Flag, |m| {
        Cell::Flag(m.fitted_grid)
    }));
    for r in kind.reasons() {
        c.push(col(&format!("fail_{}", r.key), Unit::Count, move |m| {
            Cell::Int(m.fail_counts.get(r.key).copied().unwrap_or(0))
        }));
    }
    c.push(col(
        "min_inv_cond",
        Unit::Number,
        num(|m| m.regions.min_inv_cond),
    ));
    c.extend(region_columns("cyl", "diameter", |r| r.cylinder));
    c.extend(region_columns("box", "width", |r| r.cuboid));
    if let Some(req) = spec.require {
        let fit = |m: &Metrics| m.regions.required;
        c.push(col("req_answer", Unit::Text, move |m| {
            Cell::Text(
                fit(m)
                    .map_or(crate::regions::Answer::Fails, |f| f.answer)
                    .key()
                    .to_string(),
            )
        }));
        c.push(col("req_holds", Unit::Flag, move |m| {
            Cell::Flag(fit(m).is_some_and(|f| f.holds))
        }));
        c.push(col("req_undecided", Unit::Flag, move |m| {
            Cell::Flag(fit(m).is_some_and(|f| f.answer == crate::regions::Answer::Undecided))
        }));
        let margin = |f: fn(&RequiredFit) -> f64| {
            move |m: &Metrics| Cell::Num(m.regions.required.map_or(0.0, |r| f(&r)))
        };
        let width = format!("req_{}_margin", req.shape.width_name());
        c.push(col(
            &width,
            Unit::Length,
            margin(|f| f.margins.width_margin),
        ));
        c.push(col(
            &format!("{width}_lo"),
            Unit::Length,
            margin(|f| f.margins.width_margin_lo),
        ));
        c.push(col(
            &format!("{width}_hi"),
            Unit::Length,
            margin(|f| f.margins.width_margin_hi),
        ));
        c.push(col(
            "req_height_margin",
            Unit::Length,
            margin(|f| f.margins.height_margin),
        ));
        c.push(col(
            "req_height_margin_lo",
            Unit::Length,
            margin(|f| f.margins.height_margin_lo),
        ));
        c.push(col(
            "req_height_margin_hi",
            Unit::Length,
            margin(|f| f.margins.height_margin_hi),
        ));
        let placed = |f: fn(&Region) -> f64| {
            move |m: &Metrics| Cell::Num(m.regions.required.map_or(0.0, |r| f(&r.placed)))
        };
        c.push(col("req_z_lo", Unit::Length, placed(|r| r.z_lo)));
        c.push(col("req_z_hi", Unit::Length, placed(|r| r.z_hi)));
        c.push(col(
            "req_mean_inv_cond",
            Unit::Number,
            placed(|r| r.mean_inv_cond),
        ));
        c.push(col(
            "req_min_inv_cond",
            Unit::Number,
            placed(|r| r.min_inv_cond),
        ));
    }
    c.extend(extra);
    c.extend([
        col("backend", Unit::Text, |m| Cell::Text(m.backend.clone())),
        col("seconds", Unit::Run, num(|m| m.seconds)),
        col("voxels_per_second", Unit::Run, num(|m| m.voxels_per_second)),
    ]);
    c
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_are_deduplicated_in_order() {
        assert_eq!(unique_weights(&[1.0, 0.0, 1.0, 0.5]), vec![1.0, 0.0, 0.5]);
        assert_ne!(weight_key(0.1234567), weight_key(0.1234568));
        assert_eq!(weight_key(1e-7), "0.0000001");
    }

    #[test]
    fn weight_keys_are_short() {
        assert_eq!(weight_key(0.0), "0");
        assert_eq!(weight_key(0.5), "0.5");
        assert_eq!(weight_key(1.0), "1");
        assert_eq!(weight_key(0.1), "0.1");
    }
}
