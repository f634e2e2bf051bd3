//! Usable regions of a workspace: the largest cylinder about the z axis and the largest centred
//! box with a square footprint inside which every voxel centre is feasible (and, with
//! `--min-inv-cond k`, has 1/κ ≥ k), and whether a required region fits.
//!
//! # How they are found, exactly and in one pass
//!
//! The evaluators (`cpu::reduce`, `reduce.wgsl`) fill a [`Profile`] alongside the sums. For every
//! z layer of the grid it holds, for each shape, the *radial bin of the nearest bad voxel*: bins
//! are Δ = h/2 wide in r = √(x² + y²) for the cylinder and in c = max(|x|, |y|) for the box, so
//! the bin of a centre is ⌊r/Δ + ½⌋. A "bad" voxel is infeasible or below k. Every centre of
//! layer k in a bin below B_k (that layer's nearest bad bin) is good, so a cylinder of radius
//! (B - ½)·Δ fits in the run of layers [k0, k1] exactly when B ≤ min B_k over the run. The largest one is the
//! largest rectangle under the histogram B_k² (volume ∝ B²·layers), found by trying every run.
//!
//! The profile also holds, per layer and bin, Σ1/κ and min 1/κ of the good centres, so the mean
//! and the minimum 1/κ inside the chosen region come out exactly, without a second evaluation;
//! the number of centres per bin is a property of the grid's xy lattice alone (every centre of a
//! region's bins is good), so it is counted here rather than by the evaluators.
//!
//! A reported region's radius is (B - ½)·Δ and its height a whole number of layers h: its lattice
//! points are all good, the nearest bad centre lies within one bin of its side, so it is within
//! about a voxel of the true largest region, and points more than a voxel inside it are feasible.
//! Bins stop at the grid's nearest side (`ProfileLayout::nbins`): a region never reaches past the
//! evaluated grid.

use crate::workspace::VoxelGrid;
use serde::{Deserialize, Serialize};

/// Bin width Δ as a fraction of the voxel edge h.
pub const BIN_FRACTION: f64 = 0.5;

/// Fixed-point scale of the GPU's Σ1/κ per bin (integer atomics keep the sum deterministic).
/// 1/κ ≤ 1 and a bin of one layer holds at most about 4·max(nx, ny) centres, under 16384 even
/// for a res-1024 grid grown four times (2000 voxels a side), so the sum stays below 2³².
pub const GPU_SUM_SCALE: f64 = 262144.0;

/// The two shapes of usable region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Shape {
    /// {x² + y² ≤ r², z_lo ≤ z ≤ z_hi}: a printer's build volume.
    Cylinder,
    /// {|x|, |y| ≤ w/2, z_lo ≤ z ≤ z_hi}: a pick-and-place box.
    Box,
}

impl Shape {
    pub fn key(self) -> &'static str {
        match self {
            Shape::Cylinder => "cylinder",
            Shape::Box => "box",
        }
    }
    /// What "width" means for the shape.
    pub fn width_name(self) -> &'static str {
        match self {
            Shape::Cylinder => "diameter",
            Shape::Box => "width",
        }
    }
}

/// Errors in region settings; each names the field and what is allowed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum RegionError {
    /// `--require` (or `require = ...`) is not `cylinder=D,H` or `box=W,H` with positive sizes.
    #[error("require = '{value}'{location}: {message}; write cylinder=D,H (diameter, height) or box=W,H (width, height), each a finite length with 1e-9 <= value <= 1e9")]
    Require {
        value: String,
        location: String,
        message: String,
    },
    /// `--minimize` is not one of the objectives.
    #[error("minimize = '{text}': {message}; write robot_size, a length parameter, or a weighted sum of lengths such as 2*a + l (3-PUU) or 2*base + forearm (rotary delta)")]
    Minimize { text: String, message: String },
    /// A length or threshold outside its range.
    #[error("{field} = {shown}{location} is out of range: {field} must be {range}", shown = crate::mechanism::params::show_number(*value))]
    OutOfRange {
        field: &'static str,
        value: f64,
        location: String,
        range: &'static str,
    },
}

/// A required working region: the shape and its two sizes, absolute lengths in the design's unit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Requirement {
    pub shape: Shape,
    /// Diameter of a cylinder, side of a box.
    pub width: f64,
    pub height: f64,
}

impl Requirement {
    /// Parses `cylinder=D,H` or `box=W,H`; `location` is appended to messages (" (line 3 ...)").
    pub fn parse(text: &str, location: &str) -> Result<Requirement, RegionError> {
        let err = |message: String| RegionError::Require {
            value: text.to_string(),
            location: location.to_string(),
            message,
        };
        let (shape, sizes) = text
            .split_once('=')
            .ok_or_else(|| err("no '=' between the shape and its sizes".into()))?;
        let shape = match shape.trim() {
            "cylinder" => Shape::Cylinder,
            "box" => Shape::Box,
            other => return Err(err(format!("'{other}' is not a shape (cylinder or box)"))),
        };
        let parts: Vec<&str> = sizes.split(',').map(str::trim).collect();
        if parts.len() != 2 {
            return Err(err(format!("{} sizes given, 2 needed", parts.len())));
        }
        let mut v = [0.0; 2];
        for (slot, (p, name)) in v
            .iter_mut()
            .zip(parts.iter().zip([shape.width_name(), "height"]))
        {
            let x: f64 = p
                .parse()
                .map_err(|_| err(format!("{name} '{p}' is not a number")))?;
            if !crate::mechanism::params::is_length(x) {
                return Err(err(format!("{name} {p} is out of range")));
            }
            *slot = x;
        }
        Ok(Requirement {
            shape,
            width: v[0],
            height: v[1],
        })
    }
}

impl std::fmt::Display for Requirement {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}={},{}", self.shape.key(), self.width, self.height)
    }
}

/// A dimension the user fixes for the usable regions: the widest region of a given height, or the
/// tallest of a given width (a cylinder's diameter, a box's side).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Fix {
    Height(f64),
    Width(f64),
}

/// What to look for besides the sums: the dexterity floor, a fixed dimension, a requirement.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct RegionSpec {
    /// k: a voxel is good when feasible with 1/κ ≥ k (0 = feasible is enough).
    pub min_inv_cond: f64,
    pub fix: Option<Fix>,
    pub require: Option<Requirement>,
}

/// Checks a `--min-inv-cond` value.
pub fn check_min_inv_cond(v: f64, location: &str) -> Result<f64, RegionError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(RegionError::OutOfRange {
            field: "min_inv_cond",
            value: v,
            location: location.to_string(),
            range: "a number with 0 <= min_inv_cond <= 1",
        })
    }
}

/// Checks a fixed region height or width; `location` says where it came from (its flag).
pub fn check_length(field: &'static str, v: f64, location: &str) -> Result<f64, RegionError> {
    if crate::mechanism::params::is_length(v) {
        Ok(v)
    } else {
        Err(RegionError::OutOfRange {
            field,
            value: v,
            location: location.to_string(),
            range: "a finite length with 1e-9 <= value <= 1e9",
        })
    }
}

/// How a grid's profile is laid out: bins of Δ = h/2, as many as fit between the z axis and the
/// grid's nearest side (0 when the axis is outside the grid's footprint); see [`bins_of`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ProfileLayout {
    pub nz: u32,
    pub nbins: u32,
    pub delta: f64,
    /// 1/Δ: evaluators bin a centre as ⌊r · inv_delta⌋.
    pub inv_delta: f64,
}

impl ProfileLayout {
    pub fn of(grid: &VoxelGrid) -> ProfileLayout {
        let h = grid.voxel_size;
        let delta = BIN_FRACTION * h;
        let first = |k: usize| grid.origin[k] + 0.5 * h;
        let last = |k: usize| grid.origin[k] + (f64::from(grid.dims[k]) - 0.5) * h;
        // The outermost centres are the grid's padding: a region stays strictly inside them.
        let reach = (-first(0)).min(last(0)).min(-first(1)).min(last(1));
        let nbins = if reach > 0.0 && delta > 0.0 {
            ((reach / delta + 0.5).floor() as u32).min(4 * grid.dims[0].max(grid.dims[1]))
        } else {
            0
        };
        ProfileLayout {
            nz: grid.dims[2],
            nbins,
            delta,
            inv_delta: 1.0 / delta,
        }
    }

    /// Words of the GPU's profile for this layout (see `reduce.wgsl`).
    pub fn gpu_words(&self) -> u64 {
        u64::from(self.nz) * (2 + 4 * u64::from(self.nbins))
    }
}

/// The cylinder and box bins of a centre at (x, y): ⌊r/Δ + ½⌋ and ⌊max(|x|, |y|)/Δ + ½⌋, as
/// u32 (huge values saturate). The evaluators compute exactly this.
///
/// Bin edges sit at odd multiples of Δ/2 = h/4. Where the lattice is symmetric about an axis
/// (the y axis for θ = 0 designs), its coordinates there are odd multiples of h/2 and no centre
/// lies on an edge; without that shift whole rows sat exactly on edges and f32 and f64 binned
/// them differently. Elsewhere centres lie at arbitrary distances from the edges, and the two
/// paths can still differ by a bin for a centre within rounding of one.
#[inline(always)]
pub fn bins_of(x: f64, y: f64, inv_delta: f64) -> (u32, u32) {
    let r = (x * x + y * y).sqrt();
    let c = x.abs().max(y.abs());
    ((r * inv_delta + 0.5) as u32, (c * inv_delta + 0.5) as u32)
}

/// The half-width (radius) of a region of `bins` bins: its centres are those with r < (b - ½)Δ.
pub fn half_width(bins: u32, delta: f64) -> f64 {
    (f64::from(bins) - 0.5).max(0.0) * delta
}

/// One shape's part of a [`Profile`].
#[derive(Debug, Clone, PartialEq)]
pub struct ShapeProfile {
    /// Per layer: the bin of the nearest bad centre (u32::MAX when none was seen).
    pub bad: Vec<u32>,
    /// Per layer and bin (layer-major): Σ1/κ and min 1/κ of the good centres (min: +∞ if none).
    pub sum: Vec<f64>,
    pub min: Vec<f64>,
}

impl ShapeProfile {
    fn new(layout: &ProfileLayout) -> ShapeProfile {
        let n = layout.nz as usize * layout.nbins as usize;
        ShapeProfile {
            bad: vec![u32::MAX; layout.nz as usize],
            sum: vec![0.0; n],
            min: vec![f64::INFINITY; n],
        }
    }
}

/// What the evaluators reduce for the usable regions of one design on one grid.
#[derive(Debug, Clone, PartialEq)]
pub struct Profile {
    pub layout: ProfileLayout,
    pub cylinder: ShapeProfile,
    pub cuboid: ShapeProfile,
}

impl Profile {
    pub fn new(layout: ProfileLayout) -> Profile {
        Profile {
            layout,
            cylinder: ShapeProfile::new(&layout),
            cuboid: ShapeProfile::new(&layout),
        }
    }

    /// Adds the voxels of another part of the same grid (a GPU design split across dispatches).
    pub fn merge(&mut self, other: &Profile) {
        for (a, b) in [
            (&mut self.cylinder, &other.cylinder),
            (&mut self.cuboid, &other.cuboid),
        ] {
            for (x, y) in a.bad.iter_mut().zip(&b.bad) {
                *x = (*x).min(*y);
            }
            for (x, y) in a.sum.iter_mut().zip(&b.sum) {
                *x += y;
            }
            for (x, y) in a.min.iter_mut().zip(&b.min) {
                *x = x.min(*y);
            }
        }
    }
}

/// The CPU's per-layer accumulator: one z layer's part of a [`Profile`]. `cpu::reduce` hands it
/// each row's feasible voxels and 1/κ ([`LayerProfile::row`]); the nearest bad bins come from
/// the gaps between them.
#[derive(Debug, Clone)]
pub struct LayerProfile {
    pub nbins: u32,
    pub inv_delta: f64,
    pub cyl_bad: u32,
    pub box_bad: u32,
    pub cyl_sum: Vec<f64>,
    pub cyl_min: Vec<f64>,
    pub box_sum: Vec<f64>,
    pub box_min: Vec<f64>,
}

impl LayerProfile {
    pub fn new(layout: &ProfileLayout) -> LayerProfile {
        let n = layout.nbins as usize;
        LayerProfile {
            nbins: layout.nbins,
            inv_delta: layout.inv_delta,
            cyl_bad: u32::MAX,
            box_bad: u32::MAX,
            cyl_sum: vec![0.0; n],
            cyl_min: vec![f64::INFINITY; n],
            box_sum: vec![0.0; n],
            box_min: vec![f64::INFINITY; n],
        }
    }

    /// A good centre at (x, y) with 1/κ = v, binned at once.
    #[inline(always)]
    pub fn good(&mut self, x: f64, y: f64, v: f64) {
        let (rb, cb) = bins_of(x, y, self.inv_delta);
        self.add(rb, cb, v);
    }

    /// One row of the grid at y, whose voxel i has its centre at x0 + i·h (i < nx): the indices
    /// of its feasible voxels in increasing order and their 1/κ (good when ≥ `min_inv_cond`).
    /// Of the infeasible voxels only the nearest on each side of x = 0 matter; they are found
    /// from the gaps in the feasible indices. The bins are computed for the whole row first, in
    /// a loop the compiler vectorises, then added. `weight` 2 adds the row for its mirror row
    /// too (`crate::symmetry`: the same bins, since they depend on |y| only).
    #[allow(clippy::too_many_arguments)]
    pub fn row(
        &mut self,
        y: f64,
        (x0, h, nx): (f64, f64, u32),
        feasible: &[u32],
        values: &[f64],
        min_inv_cond: f64,
        weight: f64,
    ) {
        let x_of = |i: u32| x0 + f64::from(i) * h;
        let mut bad = f64::INFINITY;
        // The voxel index where x = 0 (fractional); the nearest infeasible voxel at or left of
        // it, and at or right of it.
        let axis = -x0 / h;
        let left = axis.floor().min(f64::from(nx) - 1.0);
        if left >= 0.0 {
            let mut j = left as u32;
            let mut pos = feasible.partition_point(|&v| v <= j);
            loop {
                if pos > 0 && feasible[pos - 1] == j {
                    pos -= 1;
                    if j == 0 {
                        break;
                    }
                    j -= 1;
                } else {
                    bad = bad.min(x_of(j).abs());
                    break;
                }
            }
        }
        let right = axis.ceil().max(0.0);
        if right < f64::from(nx) {
            let mut j = right as u32;
            let mut pos = feasible.partition_point(|&v| v < j);
            while j < nx {
                if pos < feasible.len() && feasible[pos] == j {
                    pos += 1;
                    j += 1;
                } else {
                    bad = bad.min(x_of(j).abs());
                    break;
                }
            }
        }
        const CHUNK: usize = 16;
        for (ic, vc) in feasible.chunks(CHUNK).zip(values.chunks(CHUNK)) {
            let mut bins = [(0u32, 0u32); CHUNK];
            for (b, &i) in bins.iter_mut().zip(ic) {
                *b = bins_of(x_of(i), y, self.inv_delta);
            }
            for ((&(rb, cb), &i), &v) in bins.iter().zip(ic).zip(vc) {
                if v >= min_inv_cond {
                    self.add_weighted(rb, cb, v, if weight == 1.0 { v } else { v * weight });
                } else {
                    bad = bad.min(x_of(i).abs());
                }
            }
        }
        if bad.is_finite() {
            self.bad(bad, y);
        }
    }

    #[inline(always)]
    fn add(&mut self, rb: u32, cb: u32, v: f64) {
        self.add_weighted(rb, cb, v, v);
    }

    /// [`Self::add`] of a value counted `sum` / v times in the sums (its minimum once).
    #[inline(always)]
    fn add_weighted(&mut self, rb: u32, cb: u32, v: f64, sum: f64) {
        if rb < self.nbins {
            self.cyl_sum[rb as usize] += sum;
            let m = &mut self.cyl_min[rb as usize];
            *m = m.min(v);
        }
        if cb < self.nbins {
            self.box_sum[cb as usize] += sum;
            let m = &mut self.box_min[cb as usize];
            *m = m.min(v);
        }
    }

    /// A bad centre at (x, y) (for a row, the one nearest to x = 0 is enough).
    #[inline(always)]
    pub fn bad(&mut self, x: f64, y: f64) {
        let (rb, cb) = bins_of(x, y, self.inv_delta);
        self.cyl_bad = self.cyl_bad.min(rb);
        self.box_bad = self.box_bad.min(cb);
    }

    /// Stacks the layers (in z order) into a profile.
    pub fn stack(layout: ProfileLayout, layers: impl IntoIterator<Item = LayerProfile>) -> Profile {
        let mut p = Profile {
            layout,
            cylinder: ShapeProfile {
                bad: Vec::new(),
                sum: Vec::new(),
                min: Vec::new(),
            },
            cuboid: ShapeProfile {
                bad: Vec::new(),
                sum: Vec::new(),
                min: Vec::new(),
            },
        };
        for l in layers {
            p.cylinder.bad.push(l.cyl_bad);
            p.cylinder.sum.extend(l.cyl_sum);
            p.cylinder.min.extend(l.cyl_min);
            p.cuboid.bad.push(l.box_bad);
            p.cuboid.sum.extend(l.box_sum);
            p.cuboid.min.extend(l.box_min);
        }
        p
    }
}

/// One usable (or required) region, in the design's length unit. In JSON, where it lies and its
/// 1/κ are `null` when it holds no voxel centre ([`Region::is_empty`]).
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
pub struct Region {
    /// Diameter of a cylinder, side of a box (0 when no region fits).
    pub width: f64,
    pub height: f64,
    /// Where it lies (0 when empty) ...
    #[serde(deserialize_with = "null_as_zero")]
    pub z_lo: f64,
    #[serde(deserialize_with = "null_as_zero")]
    pub z_hi: f64,
    pub volume: f64,
    /// Mean and minimum 1/κ over the voxel centres inside (0 when empty).
    #[serde(deserialize_with = "null_as_zero")]
    pub mean_inv_cond: f64,
    #[serde(deserialize_with = "null_as_zero")]
    pub min_inv_cond: f64,
    /// Voxel centres inside.
    pub voxels: u64,
}

impl Region {
    /// Whether it holds no voxel centre (no region fits): it has no place and no 1/κ then.
    pub fn is_empty(&self) -> bool {
        self.voxels == 0
    }
}

impl Serialize for Region {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        let placed = |x: f64| (!self.is_empty()).then_some(x);
        let mut r = s.serialize_struct("Region", 8)?;
        r.serialize_field("width", &self.width)?;
        r.serialize_field("height", &self.height)?;
        r.serialize_field("z_lo", &placed(self.z_lo))?;
        r.serialize_field("z_hi", &placed(self.z_hi))?;
        r.serialize_field("volume", &self.volume)?;
        r.serialize_field("mean_inv_cond", &placed(self.mean_inv_cond))?;
        r.serialize_field("min_inv_cond", &placed(self.min_inv_cond))?;
        r.serialize_field("voxels", &self.voxels)?;
        r.end()
    }
}

/// A value that may be `null` (a missing metric, as [`Region`] writes it) read as 0, what the
/// struct holds there.
fn null_as_zero<'de, D: serde::Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    Ok(Option::<f64>::deserialize(d)?.unwrap_or(0.0))
}

/// A requirement's answer at the resolution evaluated, from its margins' intervals.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Answer {
    /// Both margins' intervals lie at or above 0: it holds at finer resolutions too.
    Holds,
    /// A margin's interval lies below 0: it does not fit.
    Fails,
    /// An interval contains 0: this resolution cannot tell; a finer one may.
    Undecided,
}

impl Answer {
    pub fn key(self) -> &'static str {
        match self {
            Answer::Holds => "holds",
            Answer::Fails => "fails",
            Answer::Undecided => "undecided",
        }
    }
}

/// A required region's two margins, each with the interval the converged margin lies in.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Margins {
    /// The widest region of the required height minus the required width (negative: too
    /// narrow), and its interval [lo, hi] ...
    pub width_margin: f64,
    pub width_margin_lo: f64,
    pub width_margin_hi: f64,
    /// ... and the tallest region of the required width minus the required height.
    pub height_margin: f64,
    pub height_margin_lo: f64,
    pub height_margin_hi: f64,
}

impl Margins {
    /// Both margins at −(the requirement's size): nothing of it fits.
    pub fn none_of(requirement: &Requirement) -> Margins {
        let (w, h) = (-requirement.width, -requirement.height);
        Margins {
            width_margin: w,
            width_margin_lo: w,
            width_margin_hi: w,
            height_margin: h,
            height_margin_lo: h,
            height_margin_hi: h,
        }
    }

    /// The answer of the intervals: holds when both lower ends are ≥ 0, fails when an upper end
    /// is below 0, undecided otherwise.
    pub fn answer(&self) -> Answer {
        if self.width_margin_lo >= 0.0 && self.height_margin_lo >= 0.0 {
            Answer::Holds
        } else if self.width_margin_hi < 0.0 || self.height_margin_hi < 0.0 {
            Answer::Fails
        } else {
            Answer::Undecided
        }
    }

    /// "diameter margin +3.2 mm (−5.7 .. +12.1), height margin +61 mm (+49 .. +73)": each to the
    /// digits its interval supports.
    pub fn text(&self, shape: Shape, unit: &str) -> String {
        format!(
            "{} margin {}, height margin {}",
            shape.width_name(),
            margin_text(
                self.width_margin,
                self.width_margin_lo,
                self.width_margin_hi,
                unit
            ),
            margin_text(
                self.height_margin,
                self.height_margin_lo,
                self.height_margin_hi,
                unit
            ),
        )
    }
}

/// Whether a required region fits, and by how much, with how far to trust it.
///
/// The margins come from the lattice, so each carries an interval meant to hold the converged
/// value (see [`find_regions`]): the true boundary lies between the last good centre and the first
/// bad one, within a layer (h) in z and a bin pair (h in width) across.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RequiredFit {
    pub requirement: Requirement,
    /// holds / fails / undecided, from the margins' intervals.
    pub answer: Answer,
    /// Whether the answer is [`Answer::Holds`] (an undecided design does not hold).
    pub holds: bool,
    #[serde(flatten)]
    pub margins: Margins,
    /// Where it fits on the lattice (the widest placement of the required height): the required
    /// sizes with that placement's z range and 1/κ statistics; zero sizes when it does not fit
    /// there. An undecided requirement that fits on the lattice has its placement.
    pub placed: Region,
}

impl RequiredFit {
    /// The answer for a design without a workspace: it does not fit, by the whole requirement.
    pub fn missing(requirement: Requirement) -> RequiredFit {
        RequiredFit {
            requirement,
            answer: Answer::Fails,
            holds: false,
            margins: Margins::none_of(&requirement),
            placed: Region::default(),
        }
    }

    /// The margins' text (see [`Margins::text`]).
    pub fn margins_text(&self, unit: &str) -> String {
        self.margins.text(self.requirement.shape, unit)
    }
}

/// Decimals that show a value to the digits an error of `err` supports: two significant digits
/// of the error (0.1 mm on a 3 mm error, none on a 30 mm one).
pub fn decimals_for(err: f64) -> usize {
    if !(err.is_finite() && err > 0.0) {
        return 4;
    }
    (1 - err.log10().floor() as i32).clamp(0, 6) as usize
}

/// "+3.2 mm (−5.7 .. +12.1)": a margin with its interval, to the digits the interval supports.
pub fn margin_text(m: f64, lo: f64, hi: f64, unit: &str) -> String {
    let d = decimals_for(0.5 * (hi - lo));
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    format!("{m:+.d$}{unit} ({lo:+.d$} .. {hi:+.d$})")
}

/// The usable regions of one design.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Regions {
    /// The dexterity floor k they were found under.
    pub min_inv_cond: f64,
    /// Largest volume (or, with a fixed dimension, widest / tallest).
    pub cylinder: Region,
    #[serde(rename = "box")]
    pub cuboid: Region,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub required: Option<RequiredFit>,
}

/// A run of layers [k0, k0 + layers) with every centre of bins below `bins` good: the
/// lattice centres of a region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RegionCells {
    pub k0: usize,
    pub layers: usize,
    pub bins: u32,
}

/// Bins usable in each layer: the nearest bad bin, capped at the layout's bins, and 0 where the
/// bins below it hold no lattice centre at all (bin 0, r < h/4, is often empty): a region must
/// contain a centre to be known good.
fn usable_bins(s: &ShapeProfile, layout: &ProfileLayout, counts: &[u64]) -> Vec<u32> {
    let first_filled = counts
        .iter()
        .position(|&c| c > 0)
        .map_or(u32::MAX, |b| b as u32);
    s.bad
        .iter()
        .map(|&b| {
            let b = b.min(layout.nbins);
            if b > first_filled {
                b
            } else {
                0
            }
        })
        .collect()
}

/// The run of largest volume ((2·bins − 1)² · layers, as the region's width is (2b − 1)Δ); ties
/// go to the lowest, then the shortest run.
fn largest_run(bins: &[u32]) -> Option<RegionCells> {
    let mut best: Option<(u64, RegionCells)> = None;
    for k0 in 0..bins.len() {
        let mut b = u32::MAX;
        for (k1, &bk) in bins.iter().enumerate().skip(k0) {
            b = b.min(bk);
            if b == 0 {
                break;
            }
            let layers = k1 - k0 + 1;
            let w = 2 * u64::from(b) - 1;
            let v = w * w * layers as u64;
            if best.is_none_or(|(bv, _)| v > bv) {
                best = Some((
                    v,
                    RegionCells {
                        k0,
                        layers,
                        bins: b,
                    },
                ));
            }
        }
    }
    best.map(|(_, r)| r)
}

/// The widest run of exactly `layers` layers (ties: the lowest).
fn widest_run(bins: &[u32], layers: usize) -> Option<RegionCells> {
    if layers == 0 || layers > bins.len() {
        return None;
    }
    let mut best: Option<RegionCells> = None;
    for k0 in 0..=bins.len() - layers {
        let b = *bins[k0..k0 + layers].iter().min().expect("layers > 0");
        if b > 0 && best.is_none_or(|r| b > r.bins) {
            best = Some(RegionCells {
                k0,
                layers,
                bins: b,
            });
        }
    }
    best
}

/// The tallest run whose layers all have at least `need` bins (ties: the lowest).
fn tallest_run(bins: &[u32], need: u32) -> Option<RegionCells> {
    let mut best: Option<RegionCells> = None;
    let mut start = None;
    for k in 0..=bins.len() {
        let ok = k < bins.len() && bins[k] >= need && need > 0;
        match (ok, start) {
            (true, None) => start = Some(k),
            (false, Some(k0)) => {
                let layers = k - k0;
                if best.is_none_or(|r| layers > r.layers) {
                    best = Some(RegionCells {
                        k0,
                        layers,
                        bins: need,
                    });
                }
                start = None;
            }
            _ => {}
        }
    }
    best
}

/// Centres of the xy lattice per bin, for each shape: every layer has the same lattice.
fn lattice_counts(grid: &VoxelGrid, layout: &ProfileLayout) -> (Vec<u64>, Vec<u64>) {
    let n = layout.nbins as usize;
    let (mut cyl, mut cub) = (vec![0u64; n], vec![0u64; n]);
    let h = grid.voxel_size;
    let row0 = grid.centre(0, 0, 0);
    for j in 0..grid.dims[1] {
        let y = grid.centre(0, j, 0).y;
        for i in 0..grid.dims[0] {
            // The same arithmetic as the CPU kernel's centres.
            let x = row0.x + f64::from(i) * h;
            let (rb, cb) = bins_of(x, y, layout.inv_delta);
            if rb < layout.nbins {
                cyl[rb as usize] += 1;
            }
            if cb < layout.nbins {
                cub[cb as usize] += 1;
            }
        }
    }
    (cyl, cub)
}

/// Σ1/κ and min 1/κ of the good centres of a run's layers in the bins below its `bins`, from
/// the profile's per-bin sums and minima.
fn profile_stats(s: &ShapeProfile, layout: &ProfileLayout, run: RegionCells) -> (f64, f64) {
    let nb = layout.nbins as usize;
    let (mut sum, mut min) = (0.0, f64::INFINITY);
    for k in run.k0..run.k0 + run.layers {
        for b in 0..run.bins as usize {
            sum += s.sum[k * nb + b];
            min = min.min(s.min[k * nb + b]);
        }
    }
    (sum, min)
}

/// The statistics and extent of a run as a region of `width` × `height` centred in the run's
/// layers (for a fixed height the run may be a little taller than the region), its Σ1/κ and
/// min 1/κ from `stats`.
#[allow(clippy::too_many_arguments)]
fn region_of(
    run: RegionCells,
    shape: Shape,
    stats: &dyn Fn(Shape, RegionCells) -> (f64, f64),
    counts: &[u64],
    grid: &VoxelGrid,
    width: f64,
    height: f64,
) -> Region {
    let (sum, min) = stats(shape, run);
    let voxels = counts[..run.bins as usize].iter().sum::<u64>() * run.layers as u64;
    let h = grid.voxel_size;
    let run_lo = grid.origin[2] + run.k0 as f64 * h;
    let run_height = run.layers as f64 * h;
    let z_lo = run_lo + 0.5 * (run_height - height);
    let area = match shape {
        Shape::Cylinder => std::f64::consts::PI * 0.25 * width * width,
        Shape::Box => width * width,
    };
    Region {
        width,
        height,
        z_lo,
        z_hi: z_lo + height,
        volume: area * height,
        mean_inv_cond: if voxels > 0 { sum / voxels as f64 } else { 0.0 },
        min_inv_cond: if min.is_finite() { min } else { 0.0 },
        voxels,
    }
}

/// Layers needed for a height (a run of n layers is n·h tall).
fn layers_for(height: f64, h: f64) -> usize {
    let n = (height / h * (1.0 - 1e-12)).ceil();
    if n.is_finite() && n < 1e9 {
        (n as usize).max(1)
    } else {
        usize::MAX
    }
}

/// Bins needed for a width (a region of b bins is (2b - 1)Δ wide).
fn bins_for(width: f64, delta: f64) -> u32 {
    let n = ((0.5 * width / delta + 0.5) * (1.0 - 1e-12)).ceil();
    if n.is_finite() && n < 4e9 {
        (n as u32).max(1)
    } else {
        u32::MAX
    }
}

/// The usable regions (and the required one) of a design from its profile on `grid`.
pub fn find_regions(profile: &Profile, grid: &VoxelGrid, spec: &RegionSpec) -> Regions {
    let stats = |shape: Shape, run: RegionCells| {
        let s = match shape {
            Shape::Cylinder => &profile.cylinder,
            Shape::Box => &profile.cuboid,
        };
        profile_stats(s, &profile.layout, run)
    };
    find_regions_with(profile, grid, spec, &stats)
}

/// [`find_regions`] from a profile's nearest bad bins alone (its sums and minima may be
/// empty), with `stats` giving Σ1/κ (as the profile's sums count it: by halves, a centre of a
/// row evaluated for its mirror row too counts twice) and min 1/κ over the centres of each
/// region chosen: what an evaluator that does not
/// keep every voxel's 1/κ in bins provides (`crate::hierarchy`). The regions' places depend on
/// the bad bins only.
pub fn find_regions_with(
    profile: &Profile,
    grid: &VoxelGrid,
    spec: &RegionSpec,
    stats: &dyn Fn(Shape, RegionCells) -> (f64, f64),
) -> Regions {
    let layout = &profile.layout;
    let (cyl_counts, box_counts) = lattice_counts(grid, layout);
    let h = grid.voxel_size;
    let delta = layout.delta;
    let shape_region = |shape: Shape, s: &ShapeProfile, counts: &[u64]| -> Region {
        let bins = usable_bins(s, layout, counts);
        let width_of = |b: u32| 2.0 * half_width(b, delta);
        let found = match spec.fix {
            None => largest_run(&bins).map(|r| (r, width_of(r.bins), r.layers as f64 * h)),
            Some(Fix::Height(height)) => {
                widest_run(&bins, layers_for(height, h)).map(|r| (r, width_of(r.bins), height))
            }
            Some(Fix::Width(width)) => {
                tallest_run(&bins, bins_for(width, delta)).map(|r| (r, width, r.layers as f64 * h))
            }
        };
        found.map_or(Region::default(), |(run, w, ht)| {
            region_of(run, shape, stats, counts, grid, w, ht)
        })
    };
    let required = spec.require.map(|req| {
        let (s, counts) = match req.shape {
            Shape::Cylinder => (&profile.cylinder, &cyl_counts),
            Shape::Box => (&profile.cuboid, &box_counts),
        };
        let bins = usable_bins(s, layout, counts);
        let need_bins = bins_for(req.width, delta);
        let need_layers = layers_for(req.height, h);
        // The widest region of `layers` layers, and the tallest of `need` bins (0 when none).
        let widest_width = |layers: usize| {
            widest_run(&bins, layers.max(1)).map_or(0.0, |r| 2.0 * half_width(r.bins, delta))
        };
        let tallest_height =
            |need: u32| tallest_run(&bins, need.max(1)).map_or(0.0, |r| r.layers as f64 * h);
        let widest = widest_run(&bins, need_layers);
        let fits = widest.is_some_and(|r| r.bins >= need_bins);
        // The intervals. Across: the nearest bad centre of a layer lies in the bin the region
        // stops at, so the true free radius is within a bin (Δ = h/2) of the lattice's, either
        // side: h in width. Along z: a region of height H spans n = ⌈H/h⌉ layer centres on the
        // lattice, while a true one of that height may need only n − 1 of them or n + 1 to stay
        // between good layers; and a run of n good layers is (n ± 1)·h tall. The width of n ∓ 1
        // layers (and the height of ∓ 1 bins) carries the slope of the boundary at the run's
        // ends, so a region that barely fits has a wide interval.
        let width = widest_width(need_layers);
        let width_lo = (widest_width(need_layers.saturating_add(1)) - h).max(0.0);
        let width_hi = widest_width(need_layers.saturating_sub(1)) + h;
        let height = tallest_height(need_bins);
        let height_lo = (tallest_height(need_bins.saturating_add(1)) - h).max(0.0);
        let height_hi = tallest_height(need_bins.saturating_sub(1)) + h;
        let margins = Margins {
            width_margin: width - req.width,
            width_margin_lo: width_lo - req.width,
            width_margin_hi: width_hi - req.width,
            height_margin: height - req.height,
            height_margin_lo: height_lo - req.height,
            height_margin_hi: height_hi - req.height,
        };
        let answer = margins.answer();
        let placed = match widest {
            Some(r) if fits => region_of(
                RegionCells {
                    bins: need_bins,
                    ..r
                },
                req.shape,
                stats,
                counts,
                grid,
                req.width,
                req.height,
            ),
            _ => Region::default(),
        };
        RequiredFit {
            requirement: req,
            answer,
            holds: answer == Answer::Holds,
            margins,
            placed,
        }
    });
    Regions {
        min_inv_cond: spec.min_inv_cond,
        cylinder: shape_region(Shape::Cylinder, &profile.cylinder, &cyl_counts),
        cuboid: shape_region(Shape::Box, &profile.cuboid, &box_counts),
        required,
    }
}

/// Text for a length with its unit ("182.3 mm").
pub fn length_text(v: f64, unit: &str) -> String {
    if unit.is_empty() {
        return significant(v);
    }
    format!("{} {unit}", significant(v))
}

/// Text for a volume in the unit users think in: litres for mm and cm, the unit cubed otherwise.
pub fn volume_text(v: f64, unit: &str) -> String {
    match unit {
        "mm" => format!("{} L", significant(v * 1e-6)),
        "cm" => format!("{} L", significant(v * 1e-3)),
        "m" => format!("{} m³", significant(v)),
        // A design without a unit has bare numbers (not "³" alone).
        "" => significant(v),
        u => format!("{} {u}³", significant(v)),
    }
}

/// Four significant digits, without an exponent for ordinary sizes.
fn significant(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let mag = v.abs().log10().floor() as i32;
    if (-3..6).contains(&mag) {
        let decimals = (3 - mag).max(0) as usize;
        format!("{v:.decimals$}")
    } else {
        format!("{v:.3e}")
    }
}

/// One line describing a region: "Ø 182.3 mm × 250.0 mm (z -390.1 .. -140.1 mm), 6.525 L,
/// 1/κ mean 0.52 min 0.31".
pub fn region_text(shape: Shape, r: &Region, unit: &str) -> String {
    if r.voxels == 0 {
        return "none".into();
    }
    let w = match shape {
        Shape::Cylinder => format!("Ø {}", length_text(r.width, unit)),
        Shape::Box => format!("{0} × {0}", length_text(r.width, unit)),
    };
    format!(
        "{w} × {} (z {} .. {}), {}, 1/κ mean {:.4} min {:.4}",
        length_text(r.height, unit),
        significant(r.z_lo),
        significant(r.z_hi),
        volume_text(r.volume, unit),
        r.mean_inv_cond,
        r.min_inv_cond
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_on_a_small_histogram() {
        let bins = [0, 3, 4, 4, 2, 5, 5, 5, 0];
        // Scores (2b − 1)²·layers: 7²·2 = 98, 5²·3 = 75, 3²·7 = 63, 9²·3 = 243: the last wins.
        assert_eq!(
            largest_run(&bins),
            Some(RegionCells {
                k0: 5,
                layers: 3,
                bins: 5
            })
        );
        assert_eq!(widest_run(&bins, 2).unwrap().bins, 5);
        assert_eq!(widest_run(&bins, 4).unwrap().bins, 2);
        assert_eq!(widest_run(&bins, 9), None);
        assert_eq!(tallest_run(&bins, 4).unwrap().layers, 3);
        assert_eq!(tallest_run(&bins, 4).unwrap().k0, 5);
        assert_eq!(tallest_run(&bins, 2).unwrap().layers, 7);
        assert_eq!(tallest_run(&bins, 6), None);
        // Ranked by the reported volume, (2b − 1)²·layers, not b²·layers: 3 bins for 10 layers
        // (25·10 = 250) beat 2 bins for 23 (9·23 = 207), which b² (90 vs 92) got wrong.
        let mut bins = vec![3u32; 10];
        bins.push(0);
        bins.extend([2u32; 23]);
        assert_eq!(largest_run(&bins).unwrap().bins, 3);
    }

    #[test]
    fn requirement_parses_and_names_what_is_wrong() {
        let r = Requirement::parse("cylinder=200,250", "").unwrap();
        assert_eq!(
            (r.shape, r.width, r.height),
            (Shape::Cylinder, 200.0, 250.0)
        );
        let r = Requirement::parse(" box = 1.5, 2 ", "").unwrap();
        assert_eq!((r.shape, r.width, r.height), (Shape::Box, 1.5, 2.0));
        for (text, what) in [
            ("sphere=1,2", "not a shape"),
            ("cylinder=1", "1 sizes given"),
            ("cylinder=1,2,3", "3 sizes given"),
            ("cylinder=-1,2", "diameter -1 is out of range"),
            ("box=1,nan", "height nan is out of range"),
            ("box=1,x", "height 'x' is not a number"),
            ("cylinder", "no '='"),
        ] {
            let e = Requirement::parse(text, " (line 2)")
                .unwrap_err()
                .to_string();
            assert!(e.contains(what), "{text}: {e}");
            assert!(e.contains("require"), "{e}");
            assert!(e.contains("(line 2)"), "{e}");
        }
    }

    #[test]
    fn volumes_read_in_litres_for_millimetres() {
        assert_eq!(volume_text(6.5e6, "mm"), "6.500 L");
        assert_eq!(length_text(182.34, "mm"), "182.3 mm");
        assert_eq!(volume_text(30.5883, "units"), "30.59 units³");
        // Seen when tried as a new user: `unit = ""` printed "1.953e6 ³".
        assert_eq!(volume_text(30.5883, ""), "30.59");
        assert_eq!(length_text(182.3, ""), "182.3");
    }
}
