//! The 3-PUU's declarations (`crate::mechanism::tables`): its parameter table and fail reasons
//! (docs/model.md §1, §4), texts, default grid (§7) and preset, and its WGSL file.

use crate::mechanism::puu3::kinematics::{class_key, Puu3Params, CURVED_REACH};
use crate::mechanism::tables::{
    is_length, non_negative, positive, GridAxis, MechanismSpec, ParamKind, ParamSpec, ReasonSpec,
    WgslConstant, NO_IK_REASON, REASON_COLOURS,
};

/// What the 3-PUU declares.
pub const SPEC: MechanismSpec = MechanismSpec {
    key: "3-puu",
    params: PARAMS,
    reasons: REASONS,
    check_values: |_| Ok(()),
    unassembled_reason: "the home pose cannot be assembled (l < |a_1 - b_1|)",
    reference_length: "stroke",
    reference_symbol: "Δd",
    group_column: ("alpha_deg", "α (degrees)"),
    group_symbol: "α",
    group_phrase: "the actuator layout angle α",
    robot_space: "base prism",
    // The prism over the base's actuator triangle, (3√3/4) a² max|p_z|.
    robot_size: |value, max_abs_z| {
        let a = value("a");
        3.0 * 3f64.sqrt() / 4.0 * a * a * max_abs_z
    },
    // θ = 0 designs with the same (a − b, l, α, Δd, η) share one (see `Puu3::from_params`).
    class_key: |value| class_key(&Puu3Params::from_values(value)),
    summary_columns: &[
        ("a/Δd", "a_ratio", 3),
        ("b/Δd", "b_ratio", 3),
        ("l/Δd", "l_ratio", 3),
        ("α°", "alpha_deg", 1),
        ("θ°", "theta_deg", 1),
    ],
    ranking_columns: &[
        ("a", "a"),
        ("b", "b"),
        ("l", "l"),
        ("α", "alpha_deg"),
        ("stroke", "stroke"),
    ],
    presets: &[
        (
            "paper-max-volume",
            include_str!("../../../assets/designs/paper-max-volume.toml"),
        ),
        (
            "paper-max-sur",
            include_str!("../../../assets/designs/paper-max-sur.toml"),
        ),
        (
            "linear-delta",
            include_str!("../../../assets/designs/linear-delta.toml"),
        ),
    ],
    // docs/model.md §7: 0.5 ≤ a/Δd, b/Δd ≤ 4 and 1 ≤ l/Δd ≤ 4 in steps of 0.5, α = 0..105° in
    // steps of 15°, θ = 0, Δd = 2, η = 20°, b < a: 1568 designs.
    default_grid: &[
        GridAxis::Steps(0.5, 4.0, 0.5),
        GridAxis::Steps(0.5, 4.0, 0.5),
        GridAxis::Steps(1.0, 4.0, 0.5),
        GridAxis::Steps(0.0, 105.0, 15.0),
        GridAxis::Value(0.0),
        GridAxis::Value(2.0),
        GridAxis::Value(20.0),
    ],
    default_filter: "b < a",
    fk_flag: "d",
    fk_missing: "fk of a 3-PUU needs the slider displacements: --d d1,d2,d3 (--angles is for the rotary delta)",
    wgsl: include_str!("../../../shaders/puu3.wgsl"),
    wgsl_constants: &[("CURVED_REACH", WgslConstant::F32(CURVED_REACH))],
};

pub const PARAMS: &[ParamSpec] = &[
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
        probe: 2.0,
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
        probe: 1.0,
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
        probe: 2.0,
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
        probe: 45.0,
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
        probe: 0.0,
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
        probe: 2.0,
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
        probe: 20.0,
    },
];

pub const REASONS: &[ReasonSpec] = &[
    NO_IK_REASON,
    ReasonSpec {
        key: "stroke_low",
        label: "stroke low",
        colour: REASON_COLOURS[1],
    },
    ReasonSpec {
        key: "stroke_high",
        label: "stroke high",
        colour: REASON_COLOURS[2],
    },
    ReasonSpec {
        key: "cone_axis1",
        label: "cone axis 1",
        colour: REASON_COLOURS[3],
    },
    ReasonSpec {
        key: "cone_axis2",
        label: "cone axis 2",
        colour: REASON_COLOURS[4],
    },
];
