//! The 3-PUU's `ik` and `fk` reports (`crate::mechanism::report`): slider displacements and
//! U-joint cone angles per limb.

use crate::geometry::Vec3;
use crate::mechanism::puu3::kinematics::{
    cone_angles, evaluate_point, forward_kinematics, inverse_kinematics_all, FailReason, Puu3,
};
use crate::mechanism::report::{FkReport, IkReport, IkValue};

/// Each limb's slider displacement d_i and cone angles, and the constraints it fails.
pub fn ik_report(m: &Puu3, p: &Vec3) -> IkReport {
    let poses = inverse_kinematics_all(m, p);
    let mut reasons: Vec<Vec<&'static str>> = Vec::new();
    let mut d_out = Vec::new();
    let mut cones = Vec::new();
    for (limb, pose) in m.limbs.iter().zip(&poses) {
        let mut r = Vec::new();
        match pose {
            None => {
                r.push(FailReason::NoIk.key());
                d_out.push(None);
                cones.push(None);
            }
            Some(pose) => {
                if pose.d < -m.half_stroke {
                    r.push(FailReason::StrokeLow.key());
                }
                if pose.d > m.half_stroke {
                    r.push(FailReason::StrokeHigh.key());
                }
                let g = cone_angles(limb, &pose.link_dir);
                if g[0].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis1.key());
                }
                if g[1].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis2.key());
                }
                d_out.push(Some(pose.d));
                cones.push(Some([g[0].to_degrees(), g[1].to_degrees()]));
            }
        }
        reasons.push(r);
    }
    let limbs = (0..3)
        .map(|i| {
            let d = d_out[i].map_or("unreachable".to_string(), |d| format!("{d:.9}"));
            let c = cones[i].map_or("-".to_string(), |c| format!("{:.4}°, {:.4}°", c[0], c[1]));
            format!("d = {d}   cone angles {c}")
        })
        .collect();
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
        limbs,
        reasons,
        notes: Vec::new(),
        assembled: m.home.is_some(),
        point: evaluate_point(m, p).map_err(FailReason::key),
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
