//! The rotary delta's declarations (`crate::mechanism::tables`): its parameter table and fail
//! reasons (docs/model-rotary-delta.md), texts, default grid and preset, and its WGSL file.

use crate::mechanism::tables::{
    is_length, non_negative, positive, GridAxis, MechanismSpec, ParamKind, ParamSpec, ReasonSpec,
    WgslConstant, NO_IK_REASON, REASON_COLOURS,
};

/// The near-test bit of the constraint of the whole point (the assembly mode), above the 5 bits
/// of each of the three limbs (bits 0..14).
pub const MODE_BIT: u32 = 1 << 15;

/// What the rotary delta declares.
pub const SPEC: MechanismSpec = MechanismSpec {
    key: "rotary-delta",
    params: PARAMS,
    reasons: REASONS,
    check_values: |value| {
        let (lo, hi) = (value("theta_min"), value("theta_max"));
        if lo < hi {
            Ok(())
        } else {
            Err(vec![
                ("theta_max", hi, "greater than theta_min"),
                ("theta_min", lo, "less than theta_max"),
            ])
        }
    },
    unassembled_reason:
        "the reference pose (every arm at the middle of its range) cannot be assembled",
    reference_length: "arm",
    reference_symbol: "L",
    group_column: ("forearm_ratio", "ℓ/L"),
    group_symbol: "ℓ/L",
    group_phrase: "the forearm ratio ℓ/L",
    robot_space: "arms' cylinder",
    // The cylinder the arms sweep, π (R + L)² max|p_z|: an arm reaches R + L from the axis when
    // horizontal (the shoulders' prism, (3√3/4) R² max|p_z|, made SUR > 1 the rule).
    robot_size: |value, max_abs_z| {
        let reach = value("base") + value("arm");
        std::f64::consts::PI * reach * reach * max_abs_z
    },
    class_key: |_| None,
    summary_columns: &[
        ("R/L", "base_ratio", 3),
        ("r/L", "platform_ratio", 3),
        ("ℓ/L", "forearm_ratio", 3),
        ("θmin°", "theta_min_deg", 1),
        ("θmax°", "theta_max_deg", 1),
    ],
    ranking_columns: &[
        ("R", "base"),
        ("r", "platform"),
        ("L", "arm"),
        ("ℓ", "forearm"),
        ("θmin", "theta_min_deg"),
        ("θmax", "theta_max_deg"),
    ],
    presets: &[(
        "rotary-delta",
        include_str!("../../../assets/designs/rotary-delta.toml"),
    )],
    // Lengths as multiples of the arm L = 300: R/L 0.4..1 and r/L 0.1..0.3 (r < R), ℓ/L
    // 1.5..3.5, θ_min −60..−30°, θ_max 60..90°, η = 30°: 540 designs.
    default_grid: &[
        GridAxis::Steps(0.4, 1.0, 0.2),
        GridAxis::Steps(0.1, 0.3, 0.1),
        GridAxis::Steps(1.5, 3.5, 0.5),
        GridAxis::Value(300.0),
        GridAxis::Steps(-60.0, -30.0, 15.0),
        GridAxis::Steps(60.0, 90.0, 15.0),
        GridAxis::Value(30.0),
    ],
    default_filter: "platform < base",
    fk_flag: "angles",
    fk_missing: "fk of a rotary delta needs the arm angles: --angles θ1,θ2,θ3 in degrees (--d is for the 3-PUU)",
    wgsl: include_str!("../../../shaders/rotary_delta.wgsl"),
    wgsl_constants: &[("MODE_BIT", WgslConstant::U32(MODE_BIT))],
};

pub const PARAMS: &[ParamSpec] = &[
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
        probe: 0.6,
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
        probe: 0.2,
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
        probe: 2.5,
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
        probe: 300.0,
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
        probe: -90.0,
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
        probe: 135.0,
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
        probe: 30.0,
    },
];

pub const REASONS: &[ReasonSpec] = &[
    NO_IK_REASON,
    ReasonSpec {
        key: "angle_low",
        label: "arm angle low",
        colour: REASON_COLOURS[1],
    },
    ReasonSpec {
        key: "angle_high",
        label: "arm angle high",
        colour: REASON_COLOURS[2],
    },
    ReasonSpec {
        key: "ball_joint",
        label: "ball joint",
        colour: REASON_COLOURS[3],
    },
    ReasonSpec {
        key: "upper_mode",
        label: "upper assembly mode",
        colour: REASON_COLOURS[4],
    },
];
