//! The 3-PUU's `ik` and `fk` reports (`crate::mechanism::report`): slider displacements and
//! U-joint cone angles per limb.

use crate::geometry::Vec3;
use crate::mechanism::puu3::kinematics::{
    cone_angles, evaluate_point, forward_kinematics, inverse_kinematics_all, FailReason, Puu3,
};
use crate::mechanism::report::{FkReport, IkLines, IkReport, IkValue};

/// Each limb's slider displacement d_i and cone angles, and the constraints it fails.
pub fn ik_report(m: &Puu3, p: &Vec3) -> IkReport {
    let poses = inverse_kinematics_all(m, p);
    let mut reasons: Vec<Vec<u8>> = Vec::new();
    let mut d_out = Vec::new();
    let mut cones = Vec::new();
    for (limb, pose) in m.limbs.iter().zip(&poses) {
        let mut r = Vec::new();
        match pose {
            None => {
                r.push(FailReason::NoIk as u8);
                d_out.push(None);
                cones.push(None);
            }
            Some(pose) => {
                if pose.d < -m.half_stroke {
                    r.push(FailReason::StrokeLow as u8);
                }
                if pose.d > m.half_stroke {
                    r.push(FailReason::StrokeHigh as u8);
                }
                let g = cone_angles(limb, &pose.link_dir);
                if g[0].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis1 as u8);
                }
                if g[1].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis2 as u8);
                }
                d_out.push(Some(pose.d));
                cones.push(Some([g[0].to_degrees(), g[1].to_degrees()]));
            }
        }
        reasons.push(r);
    }
    IkReport {
        members: vec![
            (
                "d",
                IkValue::Numbers {
                    shape: &[3],
                    values: d_out.iter().map(|d| d.unwrap_or(f64::NAN)).collect(),
                },
            ),
            (
                "cone_angles_deg",
                IkValue::Numbers {
                    shape: &[3, 2],
                    values: cones
                        .iter()
                        .flat_map(|c| c.unwrap_or([f64::NAN; 2]))
                        .collect(),
                },
            ),
        ],
        reasons,
        assembled: m.home.is_some(),
        point: evaluate_point(m, p).map_err(|r| r as u8),
    }
}

/// The text of [`ik_report`]'s limbs: d_i and the cone angles, or "unreachable" (d_i NaN).
pub fn ik_lines(report: &IkReport) -> IkLines {
    let d = report.numbers("d");
    let cones = report.numbers("cone_angles_deg");
    let limbs = (0..3)
        .map(|i| {
            if d[i].is_nan() {
                return "d = unreachable   cone angles -".to_string();
            }
            let c = &cones[2 * i..2 * i + 2];
            format!(
                "d = {}   cone angles {:.4}°, {:.4}°",
                crate::mechanism::fixed(d[i], 9),
                c[0],
                c[1]
            )
        })
        .collect();
    IkLines {
        limbs,
        notes: Vec::new(),
    }
}

/// The platform positions of slider displacements `d`.
pub fn fk_report(m: &Puu3, d: [f64; 3]) -> FkReport {
    FkReport {
        input: d,
        input_key: "d",
        input_label: "d",
        input_text: format!("[{}, {}, {}]", d[0], d[1], d[2]),
        solutions: forward_kinematics(m, d),
        within: ("within_stroke", d.iter().all(|d| d.abs() <= m.half_stroke)),
        outside_note: format!("some d_i is outside the stroke [-{0}, {0}]", m.half_stroke),
    }
}
