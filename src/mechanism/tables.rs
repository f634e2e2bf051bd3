//! The shapes of what a mechanism declares in its folder's `spec.rs`: its parameter table
//! ([`ParamSpec`], the one source of design keys, flags, CSV columns, ranges and ratios), its
//! fail reasons ([`ReasonSpec`]) and the rest of its [`MechanismSpec`] (texts, default grid and
//! preset, WGSL source). It depends on nothing of dexmap, so that each `spec.rs` can use it and
//! `crate::mechanism::params` can list them.

/// Absolute lengths dexmap accepts (a, l and the stroke; b may also be 0).
pub const MIN_LENGTH: f64 = 1e-9;
pub const MAX_LENGTH: f64 = 1e9;

/// Whether `v` is a length dexmap accepts, MIN_LENGTH..=MAX_LENGTH (so finite): a design's
/// positive lengths, a region's fixed height or width, a requirement's sizes.
pub fn is_length(v: f64) -> bool {
    (MIN_LENGTH..=MAX_LENGTH).contains(&v)
}

/// `v` to `decimals` places, without the sign of a value that rounds to zero ("-0.000000000"
/// for an FK solution's -1e-17 read as a negative number).
pub fn fixed(v: f64, decimals: usize) -> String {
    let text = format!("{v:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => text,
    }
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
    /// A value that passes every rule between parameters whatever the others are (θ_min's
    /// lowest, θ_max's highest): what a sweep grid's values are checked against, one at a time.
    pub probe: f64,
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

/// The colours of a mechanism's reasons 1..=5 in reason renders, by place in its order, the
/// same for every mechanism: grey for no IK, orange and red for the actuators' low and high
/// limits, violet and pink for the joints' (and the rotary delta's assembly mode).
pub const REASON_COLOURS: [[u8; 3]; FAIL_SLOTS] = [
    [60, 60, 60],
    [232, 120, 40],
    [200, 30, 45],
    [150, 110, 220],
    [240, 130, 200],
];

/// Every mechanism's first reason (`crate::kernel::NO_IK`).
pub const NO_IK_REASON: ReasonSpec = ReasonSpec {
    key: "no_ik",
    label: "no IK solution",
    colour: REASON_COLOURS[0],
};

/// The most fail reasons any mechanism has: the size of the per-reason count arrays on both
/// backends.
pub const FAIL_SLOTS: usize = 5;

/// A parameter-free length test for a [`ParamSpec::ok`]: > 0.
pub fn positive(v: f64) -> bool {
    v > 0.0
}

/// A parameter-free length test for a [`ParamSpec::ok`]: ≥ 0.
pub fn non_negative(v: f64) -> bool {
    v >= 0.0
}

/// An exact class's key (see [`MechanismSpec::class_key`]): the bits of the values that fix
/// the model.
pub type ClassKey = [u64; 5];

/// The values of one variable of a default sweep grid.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum GridAxis {
    /// from, from + step, ..., to.
    Steps(f64, f64, f64),
    /// One value.
    Value(f64),
}

/// A constant of a mechanism's WGSL, given from its Rust value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum WgslConstant {
    U32(u32),
    /// Written as the f32 that WGSL reads back to the same value.
    F32(f64),
}

/// A design's values by parameter key (absolute lengths, angles in degrees): what a
/// mechanism's declared functions read a design through, so that they need no `Design`.
pub type Values<'a> = &'a dyn Fn(&str) -> f64;

/// A rule between parameters that one table row cannot state alone (θ_min < θ_max): given a
/// design's values by key, Ok, or each field it can blame with its value and what it must be,
/// so that a message names the one the user set.
pub type ValuesCheck = fn(Values) -> Result<(), Vec<(&'static str, f64, &'static str)>>;

/// Everything a mechanism declares as data, in its folder's `spec.rs`; `MechanismKind::spec`
/// lists them. Its behaviour (the model, kernel, GPU record and ik/fk reports) is the
/// `crate::kernel::Model` and `crate::kernel::VoxelKernel` its model implements.
#[derive(Debug)]
pub struct MechanismSpec {
    /// The name in design files and on the command line ("3-puu").
    pub key: &'static str,
    /// The parameter table, in the order of the CSV columns (the ratio parameters first).
    pub params: &'static [ParamSpec],
    /// The fail reasons, code = index + 1 (at most [`FAIL_SLOTS`]).
    pub reasons: &'static [ReasonSpec],
    /// Rules between parameters.
    pub check_values: ValuesCheck,
    /// Why a design can have an empty workspace: its reference pose cannot be assembled.
    pub unassembled_reason: &'static str,
    /// The key of the length the ratio parameters are multiples of (and V is reported per the
    /// cube of: `volume_per_stroke3`) ...
    pub reference_length: &'static str,
    /// ... and its symbol in labels ("Δd").
    pub reference_symbol: &'static str,
    /// The column a sweep's "best per value" groups designs by, its label ...
    pub group_column: (&'static str, &'static str),
    /// ... its symbol in running text ("α") ...
    pub group_symbol: &'static str,
    /// ... and a phrase naming it ("the actuator layout angle α").
    pub group_phrase: &'static str,
    /// What the robot size V* of SUR is the volume of ("base prism"), for "SUR > 1" notes.
    pub robot_space: &'static str,
    /// The robot size V*: the volume that holds the machine down to the workspace's lowest
    /// point, from the design's values by key and max|p_z|.
    pub robot_size: fn(Values, f64) -> f64,
    /// The key of a design's exact class, from its values by key: designs with the same key
    /// have bit-identical models, so a sweep evaluates one of them for all (None: no class).
    pub class_key: fn(Values) -> Option<ClassKey>,
    /// The design columns of a sweep's summary table: (header, CSV column, decimals).
    pub summary_columns: &'static [(&'static str, &'static str, usize)],
    /// The absolute values a ranking of compact designs lists: (label, CSV column).
    pub ranking_columns: &'static [(&'static str, &'static str)],
    /// Its presets compiled into the binary (`assets/designs/`), as (name, TOML text); the
    /// first is what a command uses when given no design of this mechanism.
    pub presets: &'static [(&'static str, &'static str)],
    /// The default sweep grid, in ratios: one axis per parameter, in table order ...
    pub default_grid: &'static [GridAxis],
    /// ... and its filter.
    pub default_filter: &'static str,
    /// The flag `fk` takes the actuator values from ("d", "angles") ...
    pub fk_flag: &'static str,
    /// ... and the message when it is missing.
    pub fk_missing: &'static str,
    /// The mechanism's WGSL file (`shaders/<name>.wgsl`): its `Design` struct and per-point test
    /// ...
    pub wgsl: &'static str,
    /// ... and the constants of its own that it reads from the generated prelude (the shared
    /// ones, such as the reasons' codes and the sub-points' reach, are there for every one).
    pub wgsl_constants: &'static [(&'static str, WgslConstant)],
}
