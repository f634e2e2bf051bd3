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

use serde::{Deserialize, Serialize};

mod profile;
mod search;
mod text;

pub use profile::{bins_of, half_width, LayerProfile, Profile, ProfileLayout, ShapeProfile};
pub use search::{find_regions, find_regions_with};
pub use text::{decimals_for, length_text, margin_text, region_text, volume_text};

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

#[cfg(test)]
mod tests {
    use super::*;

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
}
