//! The rotary delta's `ik` and `fk` reports (`crate::mechanism::report`): arm angles and the
//! forearms' out-of-plane angles per limb, and the assembly mode.

use crate::geometry::Vec3;
use crate::mechanism::report::{FkReport, IkLines, IkReport, IkValue};
use crate::mechanism::rotary_delta::kinematics::{self as model, RotaryDelta};

/// Each arm's angle on the working branch (elbow out), the forearm's out-of-plane angle
/// asin(f_i·t_i), the constraints each limb fails, and which FK solution of its own arm angles
/// the point is.
pub fn ik_report(m: &RotaryDelta, p: &Vec3) -> IkReport {
    let mut angles = Vec::new();
    let mut out_of_plane = Vec::new();
    let mut reasons: Vec<Vec<u8>> = Vec::new();
    for limb in &m.limbs {
        let mut r = Vec::new();
        match model::inverse_kinematics(m, limb, p) {
            None => {
                r.push(model::NO_IK);
                angles.push(None);
                out_of_plane.push(None);
            }
            Some(pose) => {
                if pose.pseudo < m.pseudo_min {
                    r.push(model::ANGLE_LOW);
                }
                if pose.pseudo > m.pseudo_max {
                    r.push(model::ANGLE_HIGH);
                }
                if p.dot(&limb.tangent).abs() > m.ball_reach {
                    r.push(model::BALL_JOINT);
                }
                angles.push(Some(pose.angle().to_degrees()));
                let s = pose.forearm_dir.dot(&limb.tangent).clamp(-1.0, 1.0);
                out_of_plane.push(Some(s.asin().to_degrees()));
            }
        }
        reasons.push(r);
    }
    // Which FK solution of its own arm angles p is (where every arm reaches it): the working
    // lower one, or the upper one, where the arms would drive the platform elsewhere.
    let mode = match model::inverse_kinematics_all(m, p) {
        [Some(a), Some(b), Some(c)] => {
            Some(model::working_mode([&a.forearm_dir, &b.forearm_dir, &c.forearm_dir]).0 < 0.0)
        }
        _ => None,
    };
    IkReport {
        members: vec![
            ("angles_deg", per_limb(&angles)),
            ("forearm_out_of_plane_deg", per_limb(&out_of_plane)),
            (
                "mode",
                IkValue::Text(mode.map(|lower| if lower { "lower" } else { "upper" })),
            ),
        ],
        reasons,
        assembled: m.reference.is_some(),
        point: model::evaluate_point(m, p),
    }
}

/// The text of [`ik_report`]'s limbs (θ_i and the out-of-plane angle, or "unreachable" where
/// θ_i is NaN) and of its assembly mode.
pub fn ik_lines(report: &IkReport) -> IkLines {
    let angles = report.numbers("angles_deg");
    let out_of_plane = report.numbers("forearm_out_of_plane_deg");
    let limbs = (0..3)
        .map(|i| {
            if angles[i].is_nan() {
                return "θ = unreachable   forearm out of plane -".to_string();
            }
            format!(
                "θ = {}°   forearm out of plane {:.4}°",
                crate::mechanism::fixed(angles[i], 9),
                out_of_plane[i]
            )
        })
        .collect();
    let upper_key = super::spec::REASONS[usize::from(model::UPPER_MODE) - 1].key;
    let notes = match report.text("mode") {
        Some("lower") => vec![(
            "mode",
            "lower: the working FK solution of these angles".to_string(),
        )],
        Some("upper") => vec![(
            "mode",
            format!(
                "upper: the arms at these angles hold the platform at their lower FK solution instead ({upper_key})"
            ),
        )],
        _ => Vec::new(),
    };
    IkLines { limbs, notes }
}

/// One number a limb, NaN where it does not reach.
fn per_limb(values: &[Option<f64>]) -> IkValue {
    IkValue::Numbers {
        shape: &[3],
        values: values.iter().map(|v| v.unwrap_or(f64::NAN)).collect(),
    }
}

/// Both platform positions of the arm angles (degrees), the lower one working.
pub fn fk_report(m: &RotaryDelta, angles: [f64; 3]) -> FkReport {
    let (lo, hi) = (m.params.theta_min, m.params.theta_max);
    FkReport {
        input: angles,
        input_key: "angles_deg",
        input_label: "angles",
        input_text: format!("[{}°, {}°, {}°]", angles[0], angles[1], angles[2]),
        solutions: model::forward_kinematics(m, angles.map(f64::to_radians)),
        within: (
            "within_limits",
            angles.iter().all(|a| (lo..=hi).contains(a)),
        ),
        outside_note: format!("some θ_i is outside the limits [{lo}°, {hi}°]"),
    }
}
