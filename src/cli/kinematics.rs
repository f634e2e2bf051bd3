//! `dexmap ik` and `dexmap fk` of both mechanisms: the limbs at a platform position, and the
//! platform positions of given actuator values.

use super::args::{FkArgs, IkArgs};
use super::InputError;
use crate::design::Design;
use crate::mechanism::puu3::kinematics::{
    cone_angles, evaluate_point, forward_kinematics, inverse_kinematics_all, FailReason,
    ForwardSolutions, Puu3, Vec3,
};
use crate::mechanism::rotary_delta::{self, RotaryDelta};
use crate::mechanism::MechanismKind;
use anyhow::Result;
use serde_json::json;

pub(super) fn ik(args: IkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    if design.mechanism == MechanismKind::RotaryDelta {
        return ik_rotary_delta(&args, &design);
    }
    let m = Puu3::new(&design);
    let p = Vec3::from(args.p);
    let poses = inverse_kinematics_all(&m, &p);
    let mut reasons: Vec<Vec<&str>> = Vec::new();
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
    let assembled = m.home.is_some();
    let point = evaluate_point(&m, &p);
    let feasible = assembled && point.is_ok();
    let inv_cond = point.ok().filter(|_| assembled);
    if args.json {
        let v = json!({
            "design": design,
            "p": args.p,
            "d": d_out,
            "cone_angles_deg": cones,
            "feasible": feasible,
            "assembled": assembled,
            "reasons": reasons,
            "reason": if !assembled { Some("not_assembled") } else { point.err().map(FailReason::key) },
            "inverse_condition": inv_cond,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("p            [{}, {}, {}]", p.x, p.y, p.z);
        for i in 0..3 {
            let d = d_out[i].map_or("unreachable".to_string(), |d| format!("{d:.9}"));
            let c = cones[i].map_or("-".to_string(), |c| format!("{:.4}°, {:.4}°", c[0], c[1]));
            let r = if reasons[i].is_empty() {
                "ok".to_string()
            } else {
                reasons[i].join(", ")
            };
            outln!("limb {}       d = {d}   cone angles {c}   {r}", i + 1);
        }
        if !assembled {
            outln!(
                "workspace    empty: {}",
                MechanismKind::Puu3.unassembled_reason()
            );
        }
        outln!(
            "feasible     {feasible}{}",
            inv_cond.map_or(String::new(), |v| format!("   1/κ = {v:.6}"))
        );
    }
    Ok(())
}

/// FK's working point, every real solution, and why there is none, for both mechanisms.
fn fk_points(sol: &ForwardSolutions) -> (Option<Vec3>, Vec<[f64; 3]>, Option<&'static str>) {
    match sol {
        ForwardSolutions::None => (None, vec![], Some("the three spheres do not meet")),
        ForwardSolutions::Degenerate => (
            None,
            vec![],
            Some("degenerate: the sphere centres are collinear, no isolated solution"),
        ),
        ForwardSolutions::Points(p) => (
            sol.working(),
            p.iter().map(|v| [v.x, v.y, v.z]).collect(),
            None,
        ),
    }
}

/// The text lines of FK's working point and solutions.
fn print_fk_points(
    working: Option<[f64; 3]>,
    solutions: &[[f64; 3]],
    reason: Option<&str>,
) -> Result<()> {
    match working {
        Some(p) => outln!("p            [{:.9}, {:.9}, {:.9}]", p[0], p[1], p[2]),
        None => outln!("p            none: {}", reason.unwrap_or("")),
    }
    for (i, s) in solutions.iter().enumerate() {
        outln!(
            "solution {}   [{:.9}, {:.9}, {:.9}]{}",
            i + 1,
            s[0],
            s[1],
            s[2],
            if i == 0 { "   (working: lower)" } else { "" }
        );
    }
    Ok(())
}

pub(super) fn fk(args: FkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    if design.mechanism == MechanismKind::RotaryDelta {
        return fk_rotary_delta(&args, &design);
    }
    let Some(d) = args.d else {
        return Err(InputError(
            "fk of a 3-PUU needs the slider displacements: --d d1,d2,d3 (--angles is for the rotary delta)"
                .into(),
        )
        .into());
    };
    let m = Puu3::new(&design);
    let sol = forward_kinematics(&m, d);
    let (working, solutions, reason) = fk_points(&sol);
    let in_stroke = d.iter().all(|d| d.abs() <= m.half_stroke);
    let working_arr = working.map(|v| [v.x, v.y, v.z]);
    if args.json {
        let v = json!({
            "design": design,
            "d": d,
            "p": working_arr,
            "reason": reason,
            "solutions": solutions,
            "within_stroke": in_stroke,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("d            [{}, {}, {}]", d[0], d[1], d[2]);
        print_fk_points(working_arr, &solutions, reason)?;
        if !in_stroke {
            outln!(
                "note         some d_i is outside the stroke [-{0}, {0}]",
                m.half_stroke
            );
        }
    }
    Ok(())
}

/// `ik` of a rotary delta: each arm's angle on the working branch (elbow out), the forearm's
/// out-of-plane angle asin(f_i·t_i), and the constraints each limb fails.
fn ik_rotary_delta(args: &IkArgs, design: &Design) -> Result<()> {
    let m = RotaryDelta::new(&rotary_delta::DeltaParams::of(design));
    let p = Vec3::from(args.p);
    let reasons_of = MechanismKind::RotaryDelta.reasons();
    let key = |code: u8| reasons_of[usize::from(code) - 1].key;
    let mut angles = Vec::new();
    let mut out_of_plane = Vec::new();
    let mut reasons: Vec<Vec<&str>> = Vec::new();
    for limb in &m.limbs {
        let mut r = Vec::new();
        match rotary_delta::inverse_kinematics(&m, limb, &p) {
            None => {
                r.push(key(rotary_delta::NO_IK));
                angles.push(None);
                out_of_plane.push(None);
            }
            Some(pose) => {
                if pose.pseudo < m.pseudo_min {
                    r.push(key(rotary_delta::ANGLE_LOW));
                }
                if pose.pseudo > m.pseudo_max {
                    r.push(key(rotary_delta::ANGLE_HIGH));
                }
                if p.dot(&limb.tangent).abs() > m.ball_reach {
                    r.push(key(rotary_delta::BALL_JOINT));
                }
                angles.push(Some(pose.angle().to_degrees()));
                let s = pose.forearm_dir.dot(&limb.tangent).clamp(-1.0, 1.0);
                out_of_plane.push(Some(s.asin().to_degrees()));
            }
        }
        reasons.push(r);
    }
    let assembled = m.reference.is_some();
    let point = rotary_delta::evaluate_point(&m, &p);
    let feasible = assembled && point.is_ok();
    let inv_cond = point.ok().filter(|_| assembled);
    // Which FK solution of its own arm angles p is (where every arm reaches it): the working
    // lower one, or the upper one, where the arms would drive the platform elsewhere.
    let mode = match rotary_delta::inverse_kinematics_all(&m, &p) {
        [Some(a), Some(b), Some(c)] => Some(
            rotary_delta::working_mode([&a.forearm_dir, &b.forearm_dir, &c.forearm_dir]).0 < 0.0,
        ),
        _ => None,
    };
    if args.json {
        let v = json!({
            "design": design,
            "p": args.p,
            "angles_deg": angles,
            "forearm_out_of_plane_deg": out_of_plane,
            "mode": mode.map(|lower| if lower { "lower" } else { "upper" }),
            "feasible": feasible,
            "assembled": assembled,
            "reasons": reasons,
            "reason": if !assembled { Some("not_assembled") } else { point.err().map(key) },
            "inverse_condition": inv_cond,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("p            [{}, {}, {}]", p.x, p.y, p.z);
        for i in 0..3 {
            let a = angles[i].map_or("unreachable".to_string(), |a| format!("{a:.9}°"));
            let o = out_of_plane[i].map_or("-".to_string(), |o| format!("{o:.4}°"));
            let r = if reasons[i].is_empty() {
                "ok".to_string()
            } else {
                reasons[i].join(", ")
            };
            outln!(
                "limb {}       θ = {a}   forearm out of plane {o}   {r}",
                i + 1
            );
        }
        match mode {
            Some(true) => outln!("mode         lower: the working FK solution of these angles"),
            Some(false) => outln!(
                "mode         upper: the arms at these angles hold the platform at their lower FK solution instead ({})",
                key(rotary_delta::UPPER_MODE)
            ),
            None => {}
        }
        if !assembled {
            outln!(
                "workspace    empty: {}",
                MechanismKind::RotaryDelta.unassembled_reason()
            );
        }
        outln!(
            "feasible     {feasible}{}",
            inv_cond.map_or(String::new(), |v| format!("   1/κ = {v:.6}"))
        );
    }
    Ok(())
}

/// `fk` of a rotary delta: both solutions for the arm angles, the lower one marked working.
fn fk_rotary_delta(args: &FkArgs, design: &Design) -> Result<()> {
    let Some(angles) = args.angles else {
        return Err(InputError(
            "fk of a rotary delta needs the arm angles: --angles θ1,θ2,θ3 in degrees (--d is for the 3-PUU)"
                .into(),
        )
        .into());
    };
    let m = RotaryDelta::new(&rotary_delta::DeltaParams::of(design));
    let sol = rotary_delta::forward_kinematics(&m, angles.map(f64::to_radians));
    let (working, solutions, reason) = fk_points(&sol);
    let (lo, hi) = (m.params.theta_min, m.params.theta_max);
    let in_range = angles.iter().all(|a| (lo..=hi).contains(a));
    let working_arr = working.map(|v| [v.x, v.y, v.z]);
    if args.json {
        let v = json!({
            "design": design,
            "angles_deg": angles,
            "p": working_arr,
            "reason": reason,
            "solutions": solutions,
            "within_limits": in_range,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!(
            "angles       [{}°, {}°, {}°]",
            angles[0],
            angles[1],
            angles[2]
        );
        print_fk_points(working_arr, &solutions, reason)?;
        if !in_range {
            outln!("note         some θ_i is outside the limits [{lo}°, {hi}°]");
        }
    }
    Ok(())
}
