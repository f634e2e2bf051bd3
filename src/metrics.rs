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
/// E_G = (Σw + Σ(f − χ)w)/(N + Σ(f − χ)) − GDI, U_G = 2·|E_G| + 0.05·√P·GDI/N, plus
/// Q/N where Σ1/κ was summed cell by cell by quadrature with the estimate Q (the hierarchical
/// evaluation; Q = 0 from the dense ones). SUR = V/V* also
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
        let gdi_err = GDI_CHANGE_FACTOR * gdi_change.abs()
            + GDI_FLOOR_FACTOR * refined.sqrt() * gdi / n
            + s.inv_cond_error / n;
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

/// Every index of one design's workspace. Its JSON (`eval --json`) writes `null` for what does
/// not exist for the design, as [`Metrics::has_workspace`], [`Metrics::has_sur`] and
/// [`Metrics::has_grid`] say (the fields themselves hold 0 there, which the rankings use).
#[derive(Debug, Clone)]
pub struct Metrics {
    pub design: Design,
    /// Whether the home (3-PUU) or reference (rotary delta) pose can be assembled; when not, a
    /// 3-PUU's workspace is empty, while a rotary delta's does not depend on it.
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
    /// Whether the workspace has a feasible voxel: GDI, max|p_z|, V* and their errors exist
    /// only then (an empty workspace has no mean 1/κ: a 0 would bias every mean over designs).
    pub fn has_workspace(&self) -> bool {
        self.feasible_voxels > 0
    }

    /// Whether SUR = V/V* exists (and so the mixed index): a workspace with V* > 0.
    pub fn has_sur(&self) -> bool {
        self.has_workspace() && self.robot_size > 0.0
    }

    /// Whether a grid was laid: a design whose workspace is empty for certain (its home pose
    /// cannot be assembled) has none, and so no voxel size, box or dimensions.
    pub fn has_grid(&self) -> bool {
        self.dims != [0; 3]
    }
}

/// The JSON of [`Metrics`]: every field under its name, `null` for a metric that does not exist
/// for the design (the same rules as the CSV's empty cells, [`columns`]).
impl Serialize for Metrics {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        // Every field, so that a new one cannot be left out of the JSON without a word.
        let Metrics {
            design,
            assembled,
            volume,
            volume_per_stroke3,
            gdi,
            robot_size,
            max_abs_z,
            sur,
            sur_above_one,
            mixed,
            feasible_voxels,
            errors,
            under_resolved,
            total_voxels,
            voxel_size,
            bbox_min,
            bbox_max,
            resolution,
            dims,
            box_growths,
            fitted_grid,
            fitted_locally,
            home_feasible,
            fail_counts,
            regions,
            backend,
            seconds,
            voxels_per_second,
        } = self;
        let (workspace, has_sur, laid) = (self.has_workspace(), self.has_sur(), self.has_grid());
        let some = |x: &f64, exists: bool| exists.then_some(*x);
        let mut m = s.serialize_map(None)?;
        m.serialize_entry("design", design)?;
        m.serialize_entry("assembled", assembled)?;
        m.serialize_entry("volume", volume)?;
        m.serialize_entry("volume_per_stroke3", volume_per_stroke3)?;
        m.serialize_entry("gdi", &some(gdi, workspace))?;
        m.serialize_entry("robot_size", &some(robot_size, workspace))?;
        m.serialize_entry("max_abs_z", &some(max_abs_z, workspace))?;
        m.serialize_entry("sur", &some(sur, has_sur))?;
        m.serialize_entry("sur_above_one", sur_above_one)?;
        let mixed: BTreeMap<&String, Option<f64>> =
            mixed.iter().map(|(k, v)| (k, some(v, has_sur))).collect();
        m.serialize_entry("mixed", &mixed)?;
        m.serialize_entry("feasible_voxels", feasible_voxels)?;
        let mut e = BTreeMap::new();
        e.insert("volume", Some(errors.volume));
        e.insert("volume_rel", some(&errors.volume_rel, workspace));
        e.insert("gdi", some(&errors.gdi, workspace));
        e.insert("gdi_rel", some(&errors.gdi_rel, workspace));
        e.insert("sur", some(&errors.sur, has_sur));
        e.insert("sur_rel", some(&errors.sur_rel, has_sur));
        m.serialize_entry("errors", &e)?;
        m.serialize_entry("under_resolved", under_resolved)?;
        m.serialize_entry("total_voxels", total_voxels)?;
        m.serialize_entry("voxel_size", &some(voxel_size, laid))?;
        m.serialize_entry("bbox_min", &laid.then_some(bbox_min))?;
        m.serialize_entry("bbox_max", &laid.then_some(bbox_max))?;
        m.serialize_entry("resolution", resolution)?;
        m.serialize_entry("dims", &laid.then_some(dims))?;
        m.serialize_entry("box_growths", box_growths)?;
        m.serialize_entry("fitted_grid", fitted_grid)?;
        m.serialize_entry("fitted_locally", fitted_locally)?;
        m.serialize_entry("home_feasible", home_feasible)?;
        m.serialize_entry("fail_counts", fail_counts)?;
        m.serialize_entry("regions", regions)?;
        m.serialize_entry("backend", backend)?;
        m.serialize_entry("seconds", seconds)?;
        m.serialize_entry("voxels_per_second", voxels_per_second)?;
        m.end()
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

/// One value of a column. In JSON (summary.json's designs) each is its own type: a float, an
/// integer, a boolean, a string, or `null` for [`Cell::Missing`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Cell {
    // Read back in this order: an integer before a float (JSON `3` is a count, `3.0` a float).
    /// A count, an index or a resolution.
    Int(u64),
    /// A real number (always finite or ±inf as written; never NaN).
    Num(f64),
    /// true / false.
    Flag(bool),
    /// Text (a name, a unit, an answer in words).
    Text(String),
    /// A metric that does not exist for the design (the GDI of an empty workspace, the 1/κ of a
    /// region that holds no voxel): an empty CSV cell, `null` in JSON, never 0 or NaN.
    Missing,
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
            Cell::Missing => String::new(),
        }
    }
    /// The value as a number (a flag as 1 / 0), None for text and a missing value.
    pub fn number(&self) -> Option<f64> {
        match self {
            Cell::Num(v) => Some(*v),
            Cell::Int(v) => Some(*v as f64),
            Cell::Flag(v) => Some(f64::from(u8::from(*v))),
            Cell::Text(_) | Cell::Missing => None,
        }
    }
    /// The cell of a CSV text as [`Cell::text`] writes it: empty is missing, `true` / `false` a
    /// flag, digits alone an integer (a float is always written with a point or an exponent),
    /// any other number a float; None for NaN and what is no number.
    pub fn parse_number(text: &str) -> Option<Cell> {
        match text {
            "" => Some(Cell::Missing),
            "true" => Some(Cell::Flag(true)),
            "false" => Some(Cell::Flag(false)),
            t if t.bytes().all(|b| b.is_ascii_digit()) => t.parse().ok().map(Cell::Int),
            t => t.parse::<f64>().ok().filter(|x| !x.is_nan()).map(Cell::Num),
        }
    }
    /// `Num(x)` where the metric exists, else [`Cell::Missing`].
    pub fn num_if(x: f64, exists: bool) -> Cell {
        if exists {
            Cell::Num(x)
        } else {
            Cell::Missing
        }
    }
}

/// Reads a column's value from a design's metrics.
pub type Getter = Box<dyn Fn(&Metrics) -> Cell + Send + Sync>;

/// A per-design metric: its name (CSV header, candidate key), its unit, whether it may be
/// missing, and how it is read from the metrics. [`columns`] is the one list: the CSV header and
/// rows, the sweep's candidates and the region lines of the printed tables all come from it, so
/// a new metric is added there.
pub struct Column {
    pub name: String,
    pub unit: Unit,
    /// Whether some designs have no value ([`Cell::Missing`], an empty cell): a read-back row
    /// may leave only these empty.
    pub optional: bool,
    pub get: Getter,
}

fn col(name: &str, unit: Unit, get: impl Fn(&Metrics) -> Cell + Send + Sync + 'static) -> Column {
    Column {
        name: name.to_string(),
        unit,
        optional: false,
        get: Box::new(get),
    }
}

/// A column some designs have no value for (its getter gives [`Cell::Missing`] there).
fn opt_col(
    name: &str,
    unit: Unit,
    get: impl Fn(&Metrics) -> Cell + Send + Sync + 'static,
) -> Column {
    Column {
        optional: true,
        ..col(name, unit, get)
    }
}

/// A region's columns: its size (0 when none fits), and where it lies and its 1/κ only when it
/// holds a voxel centre.
fn region_columns(prefix: &str, width: &str, pick: fn(&Regions) -> Region) -> Vec<Column> {
    let num = |f: fn(&Region) -> f64| move |m: &Metrics| Cell::Num(f(&pick(&m.regions)));
    let placed = |f: fn(&Region) -> f64| {
        move |m: &Metrics| {
            let r = pick(&m.regions);
            Cell::num_if(f(&r), !r.is_empty())
        }
    };
    vec![
        col(&format!("{prefix}_{width}"), Unit::Length, num(|r| r.width)),
        col(&format!("{prefix}_height"), Unit::Length, num(|r| r.height)),
        opt_col(&format!("{prefix}_z_lo"), Unit::Length, placed(|r| r.z_lo)),
        opt_col(&format!("{prefix}_z_hi"), Unit::Length, placed(|r| r.z_hi)),
        col(&format!("{prefix}_volume"), Unit::Volume, num(|r| r.volume)),
        opt_col(
            &format!("{prefix}_mean_inv_cond"),
            Unit::Number,
            placed(|r| r.mean_inv_cond),
        ),
        opt_col(
            &format!("{prefix}_min_inv_cond"),
            Unit::Number,
            placed(|r| r.min_inv_cond),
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
    // Where it holds (see the `has_*` of [`Metrics`]), else missing.
    let when = |f: fn(&Metrics) -> f64, exists: fn(&Metrics) -> bool| {
        move |m: &Metrics| Cell::num_if(f(m), exists(m))
    };
    // The design's name, its mechanism (as `--mechanism` spells it) and its length unit: with
    // them, the parameters and `resolution`, a row names what it is in a table of several
    // sweeps' rows.
    let mut c = vec![
        col("name", Unit::Text, |m| Cell::Text(m.design.name.clone())),
        col("mechanism", Unit::Text, |m| {
            Cell::Text(m.design.mechanism.key().to_string())
        }),
        col("unit", Unit::Text, |m| Cell::Text(m.design.unit.clone())),
    ];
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
        opt_col("gdi", Unit::Number, when(|m| m.gdi, Metrics::has_workspace)),
        opt_col("sur", Unit::Number, when(|m| m.sur, Metrics::has_sur)),
        // SUR > 1: the workspace leaves V* (left out of sweep optima by default).
        col("sur_above_one", Unit::Flag, |m| Cell::Flag(m.sur_above_one)),
        opt_col(
            "robot_size",
            Unit::Volume,
            when(|m| m.robot_size, Metrics::has_workspace),
        ),
        opt_col(
            "max_abs_z",
            Unit::Length,
            when(|m| m.max_abs_z, Metrics::has_workspace),
        ),
        // How far to trust V, GDI and SUR (see Errors), and whether that is too coarse to rank.
        col("volume_err", Unit::Volume, num(|m| m.errors.volume)),
        opt_col(
            "volume_rel_err",
            Unit::Number,
            when(|m| m.errors.volume_rel, Metrics::has_workspace),
        ),
        opt_col(
            "gdi_err",
            Unit::Number,
            when(|m| m.errors.gdi, Metrics::has_workspace),
        ),
        opt_col(
            "gdi_rel_err",
            Unit::Number,
            when(|m| m.errors.gdi_rel, Metrics::has_workspace),
        ),
        opt_col(
            "sur_err",
            Unit::Number,
            when(|m| m.errors.sur, Metrics::has_sur),
        ),
        opt_col(
            "sur_rel_err",
            Unit::Number,
            when(|m| m.errors.sur_rel, Metrics::has_sur),
        ),
        col("under_resolved", Unit::Flag, |m| {
            Cell::Flag(m.under_resolved)
        }),
    ]);
    for &w in weights {
        let key = weight_key(w);
        c.push(opt_col(&format!("mixed_{key}"), Unit::Number, move |m| {
            Cell::num_if(m.mixed[&key], m.has_sur())
        }));
    }
    c.extend([
        col("feasible_voxels", Unit::Count, int(|m| m.feasible_voxels)),
        col("total_voxels", Unit::Count, int(|m| m.total_voxels)),
        opt_col(
            "voxel_size",
            Unit::Length,
            when(|m| m.voxel_size, Metrics::has_grid),
        ),
    ]);
    for (end, pick) in [("min", 0), ("max", 1)] {
        for (k, axis) in ["x", "y", "z"].into_iter().enumerate() {
            c.push(opt_col(
                &format!("bbox_{end}_{axis}"),
                Unit::Length,
                move |m| {
                    let b = if pick == 0 { m.bbox_min } else { m.bbox_max };
                    Cell::num_if(b[k], m.has_grid())
                },
            ));
        }
    }
    c.push(col("resolution", Unit::Count, |m| {
        Cell::Int(u64::from(m.resolution))
    }));
    for (k, axis) in ["nx", "ny", "nz"].into_iter().enumerate() {
        c.push(opt_col(axis, Unit::Count, move |m| {
            if m.has_grid() {
                Cell::Int(u64::from(m.dims[k]))
            } else {
                Cell::Missing
            }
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
        // A requirement's margins exist for every design (one without a workspace misses by
        // the whole requirement); its placement only where it fits.
        let margin = |f: fn(&RequiredFit) -> f64| {
            move |m: &Metrics| {
                m.regions
                    .required
                    .map_or(Cell::Missing, |r| Cell::Num(f(&r)))
            }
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
            move |m: &Metrics| {
                m.regions
                    .required
                    .filter(|r| !r.placed.is_empty())
                    .map_or(Cell::Missing, |r| Cell::Num(f(&r.placed)))
            }
        };
        c.push(opt_col("req_z_lo", Unit::Length, placed(|r| r.z_lo)));
        c.push(opt_col("req_z_hi", Unit::Length, placed(|r| r.z_hi)));
        c.push(opt_col(
            "req_mean_inv_cond",
            Unit::Number,
            placed(|r| r.mean_inv_cond),
        ));
        c.push(opt_col(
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

    /// What [`Cell::text`] writes, [`Cell::parse_number`] reads back as the same cell; JSON
    /// keeps each type (an integer as an integer, a missing value as null).
    #[test]
    fn cells_round_trip_through_csv_text_and_json() {
        for c in [
            Cell::Num(2.0),
            Cell::Num(-0.5),
            Cell::Num(1e-300),
            Cell::Num(f64::INFINITY),
            Cell::Int(0),
            Cell::Int(1234),
            Cell::Flag(true),
            Cell::Flag(false),
            Cell::Missing,
        ] {
            assert_eq!(Cell::parse_number(&c.text()), Some(c.clone()), "{c:?}");
            if c != Cell::Num(f64::INFINITY) {
                let json = serde_json::to_value(&c).unwrap();
                assert_eq!(serde_json::from_value::<Cell>(json).unwrap(), c);
            }
        }
        assert_eq!(Cell::Num(2.0).text(), "2.0");
        assert_eq!(Cell::Missing.text(), "");
        assert!(serde_json::to_value(Cell::Int(3)).unwrap().is_u64());
        assert!(serde_json::to_value(Cell::Num(3.0)).unwrap().is_f64());
        assert!(serde_json::to_value(Cell::Flag(true)).unwrap().is_boolean());
        assert!(serde_json::to_value(Cell::Missing).unwrap().is_null());
        for bad in ["NaN", "abc", "1,5", "-"] {
            assert_eq!(Cell::parse_number(bad), None, "{bad}");
        }
    }

    /// Only the columns declared optional give a missing value, whatever the design: checked on
    /// a design with nothing evaluated (every metric that can be missing is), for both
    /// mechanisms, with a requirement and V* as the objective.
    #[test]
    fn only_optional_columns_are_ever_missing() {
        use crate::regions::{RequiredFit, Requirement};
        for kind in MechanismKind::ALL {
            let requirement = Requirement::parse("cylinder=1,0.5", "").unwrap();
            let spec = RegionSpec {
                require: Some(requirement),
                ..RegionSpec::default()
            };
            let design = crate::design::preset(kind.default_preset()).unwrap();
            assert_eq!(design.mechanism, kind);
            // As an evaluation leaves a design without a workspace: a requirement's answer.
            let regions = Regions {
                required: Some(RequiredFit::missing(requirement)),
                ..Regions::default()
            };
            let m = Metrics::from_sums(
                &design,
                false,
                None,
                0,
                &Sums::default(),
                &regions,
                0,
                &[0.0, 1.0],
                "",
                0.0,
            );
            let objective = crate::sweep::Objective::RobotSize.columns();
            let columns = columns(kind, &[0.0, 1.0], &spec, objective);
            let missing: Vec<&str> = columns
                .iter()
                .filter(|c| (c.get)(&m) == Cell::Missing)
                .map(|c| c.name.as_str())
                .collect();
            for c in &columns {
                assert!(
                    c.optional || !missing.contains(&c.name.as_str()),
                    "{kind}: {} is missing but not optional",
                    c.name
                );
            }
            for name in [
                "gdi",
                "sur",
                "mixed_1",
                "voxel_size",
                "nx",
                "req_z_lo",
                "objective",
            ] {
                assert!(missing.contains(&name), "{kind}: {name} is not missing");
            }
            for name in [
                "volume",
                "feasible_voxels",
                "req_width_margin",
                "cyl_volume",
            ] {
                assert!(!missing.contains(&name), "{kind}: {name} is missing");
            }
        }
    }

    #[test]
    fn weight_keys_are_short() {
        assert_eq!(weight_key(0.0), "0");
        assert_eq!(weight_key(0.5), "0.5");
        assert_eq!(weight_key(1.0), "1");
        assert_eq!(weight_key(0.1), "0.1");
    }
}
