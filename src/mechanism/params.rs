//! Each mechanism's parameter table (the one source of design keys, flags, CSV columns, ranges and
//! ratios) and its fail reasons, with [`MechanismKind`]: what design files, flags, the sweep's
//! grids and the CSV are driven by. It depends on nothing of dexmap, so that `crate::design`
//! can use it while the models (`crate::mechanism`) take designs.

use serde::Serialize;

/// Absolute lengths dexmap accepts (a, l and the stroke; b may also be 0).
pub const MIN_LENGTH: f64 = 1e-9;
pub const MAX_LENGTH: f64 = 1e9;

/// Whether `v` is a length dexmap accepts, MIN_LENGTH..=MAX_LENGTH (so finite): a design's
/// positive lengths, a region's fixed height or width, a requirement's sizes.
pub fn is_length(v: f64) -> bool {
    (MIN_LENGTH..=MAX_LENGTH).contains(&v)
}

/// A number for a message: plain where that is short, with an exponent where plain would print
/// hundreds of digits (1e300).
pub fn show_number(v: f64) -> String {
    if v != 0.0 && v.is_finite() && !(1e-6..1e16).contains(&v.abs()) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

/// Which mechanism a design is.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Default,
    Serialize,
    serde::Deserialize,
    PartialOrd,
    Ord,
    clap::ValueEnum,
)]
pub enum MechanismKind {
    /// The general 3-PUU translational parallel manipulator (the default).
    #[default]
    #[serde(rename = "3-puu")]
    #[value(name = "3-puu")]
    Puu3,
    /// The rotary delta (Clavel's Delta).
    #[serde(rename = "rotary-delta")]
    #[value(name = "rotary-delta")]
    RotaryDelta,
}

/// Whether a parameter is a length (in the design's unit, possibly a ratio) or an angle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ParamKind {
    Length,
    Angle,
}

/// One row of a mechanism's parameter table.
#[derive(Debug, Clone, Copy)]
pub struct ParamSpec {
    /// The key in design files ...
    pub key: &'static str,
    /// ... and its flag (`--theta-min` for `theta_min`).
    pub flag: &'static str,
    /// Its symbol in titles (`α`, `Δd`).
    pub symbol: &'static str,
    /// The CSV column and JSON key of the value.
    pub column: &'static str,
    pub kind: ParamKind,
    /// For `--help`.
    pub help: &'static str,
    /// The allowed range, as messages state it.
    pub range: &'static str,
    pub ok: fn(f64) -> bool,
    /// The value when none is given (None: the parameter is required).
    pub default: Option<f64>,
    /// Whether it may be given as a multiple of the mechanism's reference length (`ratios`) ...
    pub ratio: bool,
    /// ... and its name then, in messages and CSV columns (`a/stroke`, column `a_ratio`).
    pub ratio_name: &'static str,
}

/// One fail reason of a mechanism: its code is its index + 1 (0 means feasible).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ReasonSpec {
    /// Snake case, for JSON keys, CSV columns (`fail_KEY`) and WGSL constants (upper case).
    pub key: &'static str,
    /// For legends.
    pub label: &'static str,
    /// Its colour in reason renders.
    pub colour: [u8; 3],
}

/// The most fail reasons any mechanism has: the size of the per-reason count arrays on both
/// backends.
pub const FAIL_SLOTS: usize = 5;

fn positive(v: f64) -> bool {
    v > 0.0
}
fn non_negative(v: f64) -> bool {
    v >= 0.0
}

const PUU3_PARAMS: &[ParamSpec] = &[
    ParamSpec {
        key: "a",
        flag: "a",
        symbol: "a",
        column: "a",
        kind: ParamKind::Length,
        help: "Base radius a (absolute, or a/Δd with --ratios).",
        range: "a finite number > 0 (as an absolute length, 1e-9 to 1e9)",
        ok: positive,
        default: None,
        ratio: true,
        ratio_name: "a/stroke",
    },
    ParamSpec {
        key: "b",
        flag: "b",
        symbol: "b",
        column: "b",
        kind: ParamKind::Length,
        help: "Platform radius b (absolute, or b/Δd with --ratios).",
        range: "a finite number >= 0 (as an absolute length, at most 1e9)",
        ok: non_negative,
        default: None,
        ratio: true,
        ratio_name: "b/stroke",
    },
    ParamSpec {
        key: "l",
        flag: "l",
        symbol: "l",
        column: "l",
        kind: ParamKind::Length,
        help: "Link length l (absolute, or l/Δd with --ratios).",
        range: "a finite number > 0 (as an absolute length, 1e-9 to 1e9)",
        ok: positive,
        default: None,
        ratio: true,
        ratio_name: "l/stroke",
    },
    ParamSpec {
        key: "alpha",
        flag: "alpha",
        symbol: "α",
        column: "alpha_deg",
        kind: ParamKind::Angle,
        help: "Actuator layout angle α in degrees.",
        range: "a finite angle in degrees, -180 <= alpha <= 180",
        ok: |v| (-180.0..=180.0).contains(&v),
        default: None,
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "theta",
        flag: "theta",
        symbol: "θ",
        column: "theta_deg",
        kind: ParamKind::Angle,
        help: "Twist angle θ in degrees (default 0).",
        range: "a finite angle in degrees, -180 <= theta <= 180",
        ok: |v| (-180.0..=180.0).contains(&v),
        default: Some(0.0),
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "stroke",
        flag: "stroke",
        symbol: "Δd",
        column: "stroke",
        kind: ParamKind::Length,
        help: "Actuator stroke Δd (absolute).",
        range: "a finite number, 1e-9 <= stroke <= 1e9",
        ok: is_length,
        default: None,
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "cone",
        flag: "cone",
        symbol: "η",
        column: "cone_deg",
        kind: ParamKind::Angle,
        help: "U-joint cone-angle limit η in degrees (default 20).",
        range: "a finite angle in degrees, 0 < cone < 90",
        ok: |v| v > 0.0 && v < 90.0,
        default: Some(20.0),
        ratio: false,
        ratio_name: "",
    },
];

const DELTA_PARAMS: &[ParamSpec] = &[
    ParamSpec {
        key: "base",
        flag: "base",
        symbol: "R",
        column: "base",
        kind: ParamKind::Length,
        help: "Rotary delta: base radius R, centre to each shoulder axis (or R/L with --ratios).",
        range: "a finite number > 0 (as an absolute length, 1e-9 to 1e9)",
        ok: positive,
        default: None,
        ratio: true,
        ratio_name: "base/arm",
    },
    ParamSpec {
        key: "platform",
        flag: "platform",
        symbol: "r",
        column: "platform",
        kind: ParamKind::Length,
        help: "Rotary delta: platform radius r (or r/L with --ratios).",
        range: "a finite number >= 0 (as an absolute length, at most 1e9)",
        ok: non_negative,
        default: None,
        ratio: true,
        ratio_name: "platform/arm",
    },
    ParamSpec {
        key: "forearm",
        flag: "forearm",
        symbol: "ℓ",
        column: "forearm",
        kind: ParamKind::Length,
        help: "Rotary delta: forearm length ℓ, elbow to platform joint (or ℓ/L with --ratios).",
        range: "a finite number > 0 (as an absolute length, 1e-9 to 1e9)",
        ok: positive,
        default: None,
        ratio: true,
        ratio_name: "forearm/arm",
    },
    ParamSpec {
        key: "arm",
        flag: "arm",
        symbol: "L",
        column: "arm",
        kind: ParamKind::Length,
        help: "Rotary delta: upper-arm length L, shoulder axis to elbow (absolute).",
        range: "a finite number, 1e-9 <= arm <= 1e9",
        ok: is_length,
        default: None,
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "theta_min",
        flag: "theta-min",
        symbol: "θmin",
        column: "theta_min_deg",
        kind: ParamKind::Angle,
        help: "Rotary delta: lowest actuated angle θ_min in degrees from the base plane, positive down.",
        range: "a finite angle in degrees, -90 <= theta_min < theta_max",
        ok: |v| (-90.0..135.0).contains(&v),
        default: None,
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "theta_max",
        flag: "theta-max",
        symbol: "θmax",
        column: "theta_max_deg",
        kind: ParamKind::Angle,
        help: "Rotary delta: highest actuated angle θ_max in degrees.",
        range: "a finite angle in degrees, theta_min < theta_max <= 135",
        ok: |v| v > -90.0 && v <= 135.0,
        default: None,
        ratio: false,
        ratio_name: "",
    },
    ParamSpec {
        key: "ball",
        flag: "ball",
        symbol: "η",
        column: "ball_deg",
        kind: ParamKind::Angle,
        help: "Rotary delta: ball-joint limit η, the largest out-of-plane angle of a forearm, degrees (default 30).",
        range: "a finite angle in degrees, 0 < ball < 90",
        ok: |v| v > 0.0 && v < 90.0,
        default: Some(30.0),
        ratio: false,
        ratio_name: "",
    },
];

const PUU3_REASONS: &[ReasonSpec] = &[
    ReasonSpec {
        key: "no_ik",
        label: "no IK solution",
        colour: [60, 60, 60],
    },
    ReasonSpec {
        key: "stroke_low",
        label: "stroke low",
        colour: [232, 120, 40],
    },
    ReasonSpec {
        key: "stroke_high",
        label: "stroke high",
        colour: [200, 30, 45],
    },
    ReasonSpec {
        key: "cone_axis1",
        label: "cone axis 1",
        colour: [150, 110, 220],
    },
    ReasonSpec {
        key: "cone_axis2",
        label: "cone axis 2",
        colour: [240, 130, 200],
    },
];

const DELTA_REASONS: &[ReasonSpec] = &[
    ReasonSpec {
        key: "no_ik",
        label: "no IK solution",
        colour: [60, 60, 60],
    },
    ReasonSpec {
        key: "angle_low",
        label: "arm angle low",
        colour: [232, 120, 40],
    },
    ReasonSpec {
        key: "angle_high",
        label: "arm angle high",
        colour: [200, 30, 45],
    },
    ReasonSpec {
        key: "ball_joint",
        label: "ball joint",
        colour: [150, 110, 220],
    },
    ReasonSpec {
        key: "upper_mode",
        label: "upper assembly mode",
        colour: [240, 130, 200],
    },
];

impl MechanismKind {
    pub const ALL: [MechanismKind; 2] = [MechanismKind::Puu3, MechanismKind::RotaryDelta];

    /// The name in design files and on the command line.
    pub fn key(self) -> &'static str {
        match self {
            MechanismKind::Puu3 => "3-puu",
            MechanismKind::RotaryDelta => "rotary-delta",
        }
    }

    /// The mechanism of a name ("3-puu", "rotary-delta").
    pub fn parse(name: &str) -> Option<MechanismKind> {
        MechanismKind::ALL.into_iter().find(|k| k.key() == name)
    }

    /// The names, for messages.
    pub fn names() -> String {
        MechanismKind::ALL.map(|k| k.key()).join(", ")
    }

    /// The parameter table, in the order of the CSV columns (the ratio parameters first).
    pub fn params(self) -> &'static [ParamSpec] {
        match self {
            MechanismKind::Puu3 => PUU3_PARAMS,
            MechanismKind::RotaryDelta => DELTA_PARAMS,
        }
    }

    /// The fail reasons, code = index + 1.
    pub fn reasons(self) -> &'static [ReasonSpec] {
        match self {
            MechanismKind::Puu3 => PUU3_REASONS,
            MechanismKind::RotaryDelta => DELTA_REASONS,
        }
    }

    /// Why a design of this mechanism can have an empty workspace: its reference pose cannot be
    /// assembled (one text for every report that says so).
    pub fn unassembled_reason(self) -> &'static str {
        match self {
            MechanismKind::Puu3 => "the home pose cannot be assembled (l < |a_1 - b_1|)",
            MechanismKind::RotaryDelta => {
                "the reference pose (every arm at the middle of its range) cannot be assembled"
            }
        }
    }

    /// The key of the length the `ratios` parameters are multiples of (and V is reported per
    /// the cube of: `volume_per_stroke3`).
    pub fn reference_length(self) -> &'static str {
        match self {
            MechanismKind::Puu3 => "stroke",
            MechanismKind::RotaryDelta => "arm",
        }
    }

    /// The symbol of the reference length in labels ("Δd", "L").
    pub fn reference_symbol(self) -> &'static str {
        match self {
            MechanismKind::Puu3 => "Δd",
            MechanismKind::RotaryDelta => "L",
        }
    }

    /// The column a sweep's "best per value" groups its designs by, and its label: the layout
    /// angle α for the 3-PUU, the forearm ratio ℓ/L for the rotary delta.
    pub fn group_column(self) -> (&'static str, &'static str) {
        match self {
            MechanismKind::Puu3 => ("alpha_deg", "α (degrees)"),
            MechanismKind::RotaryDelta => ("forearm_ratio", "ℓ/L"),
        }
    }

    /// The design columns of a sweep's summary table: (header, CSV column, decimals).
    pub fn summary_columns(self) -> &'static [(&'static str, &'static str, usize)] {
        match self {
            MechanismKind::Puu3 => &[
                ("a/Δd", "a_ratio", 3),
                ("b/Δd", "b_ratio", 3),
                ("l/Δd", "l_ratio", 3),
                ("α°", "alpha_deg", 1),
                ("θ°", "theta_deg", 1),
            ],
            MechanismKind::RotaryDelta => &[
                ("R/L", "base_ratio", 3),
                ("r/L", "platform_ratio", 3),
                ("ℓ/L", "forearm_ratio", 3),
                ("θmin°", "theta_min_deg", 1),
                ("θmax°", "theta_max_deg", 1),
            ],
        }
    }

    /// The absolute values a ranking of compact designs lists: (label, CSV column).
    pub fn ranking_columns(self) -> &'static [(&'static str, &'static str)] {
        match self {
            MechanismKind::Puu3 => &[
                ("a", "a"),
                ("b", "b"),
                ("l", "l"),
                ("α", "alpha_deg"),
                ("stroke", "stroke"),
            ],
            MechanismKind::RotaryDelta => &[
                ("R", "base"),
                ("r", "platform"),
                ("L", "arm"),
                ("ℓ", "forearm"),
                ("θmin", "theta_min_deg"),
                ("θmax", "theta_max_deg"),
            ],
        }
    }

    /// The index of a parameter in the table.
    pub fn param_index(self, key: &str) -> Option<usize> {
        self.params().iter().position(|p| p.key == key)
    }

    /// Checks between parameters that a table row cannot state alone; the message names the
    /// field and the allowed range. A failed check gives each field it can blame (theta_min or
    /// theta_max), so that the message names the one the user set.
    #[allow(clippy::type_complexity)]
    pub fn check_values(
        self,
        values: &[f64],
    ) -> Result<(), Vec<(&'static str, f64, &'static str)>> {
        match self {
            MechanismKind::Puu3 => Ok(()),
            MechanismKind::RotaryDelta => {
                let (lo, hi) = (values[4], values[5]);
                if lo < hi {
                    Ok(())
                } else {
                    Err(vec![
                        ("theta_max", hi, "greater than theta_min"),
                        ("theta_min", lo, "less than theta_max"),
                    ])
                }
            }
        }
    }
}

impl std::fmt::Display for MechanismKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.key())
    }
}
