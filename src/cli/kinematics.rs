//! `dexmap ik` and `dexmap fk` of any mechanism: the limbs at a platform position, and the
//! platform positions of given actuator values. What each mechanism says of them is its
//! `report.rs` (`crate::mechanism::report`); here they are printed, as text or JSON, alike.

use super::args::{FkArgs, IkArgs};
use super::InputError;
use crate::design::fixed;
use crate::geometry::Vec3;
use crate::mechanism::common::ForwardSolutions;
use crate::mechanism::Mechanism;
use anyhow::Result;
use serde_json::{json, Map, Value};

/// A text line: its label padded to the values' column, then the text.
macro_rules! field {
    ($label:expr, $($text:tt)*) => {
        outln!("{:<13}{}", $label, format!($($text)*))
    };
}

pub(super) fn ik(args: IkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    let m = Mechanism::new(&design);
    let p = Vec3::from(args.p);
    let report = m.model().ik_report(&p);
    let (assembled, defined) = (report.assembled, m.defined());
    let feasible = defined && report.point.is_ok();
    let inv_cond = report.point.ok().filter(|_| defined);
    // The report gives reason codes; what is printed is their keys.
    let kind = design.mechanism;
    let reasons: Vec<Vec<&str>> = report
        .reasons
        .iter()
        .map(|codes| codes.iter().map(|&c| kind.reason_key(c)).collect())
        .collect();
    if args.json {
        let mut v = Map::new();
        for (key, value) in &report.members {
            v.insert(key.to_string(), value.to_json());
        }
        let reason = if !defined {
            Some("not_assembled")
        } else {
            report.point.err().map(|c| kind.reason_key(c))
        };
        for (key, value) in [
            ("design", json!(design)),
            ("p", json!(args.p)),
            ("feasible", json!(feasible)),
            ("assembled", json!(assembled)),
            ("reasons", json!(reasons)),
            ("reason", json!(reason)),
            ("inverse_condition", json!(inv_cond)),
        ] {
            v.insert(key.to_string(), value);
        }
        outln!("{}", serde_json::to_string_pretty(&Value::Object(v))?);
    } else {
        field!("design", "{design}");
        field!("p", "[{}, {}, {}]", p.x, p.y, p.z);
        let lines = m.model().ik_lines(&report);
        for (i, (limb, reasons)) in lines.limbs.iter().zip(&reasons).enumerate() {
            let r = if reasons.is_empty() {
                "ok".to_string()
            } else {
                reasons.join(", ")
            };
            field!(format!("limb {}", i + 1), "{limb}   {r}");
        }
        for (label, text) in &lines.notes {
            field!(label, "{text}");
        }
        if !defined {
            field!(
                "workspace",
                "empty: {}",
                design.mechanism.unassembled_reason()
            );
        }
        field!(
            "feasible",
            "{feasible}{}",
            inv_cond.map_or(String::new(), |v| format!("   1/κ = {v:.6}"))
        );
    }
    Ok(())
}

/// FK's working point, every real solution, and why there is none.
fn fk_points(sol: &ForwardSolutions) -> (Option<[f64; 3]>, Vec<[f64; 3]>, Option<&'static str>) {
    match sol {
        ForwardSolutions::None => (None, vec![], Some("the three spheres do not meet")),
        ForwardSolutions::Degenerate => (
            None,
            vec![],
            Some("degenerate: the sphere centres are collinear, no isolated solution"),
        ),
        ForwardSolutions::Points(p) => (
            sol.working().map(|v| [v.x, v.y, v.z]),
            p.iter().map(|v| [v.x, v.y, v.z]).collect(),
            None,
        ),
    }
}

pub(super) fn fk(args: FkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    let spec = design.mechanism.spec();
    let input = match spec.fk_flag {
        "d" => args.d,
        _ => args.angles,
    };
    let Some(input) = input else {
        return Err(InputError(spec.fk_missing.into()).into());
    };
    let m = Mechanism::new(&design);
    let report = m.model().fk_report(input);
    let (working, solutions, reason) = fk_points(&report.solutions);
    let (within_key, within) = report.within;
    if args.json {
        let mut v = Map::new();
        for (key, value) in [
            ("design", json!(design)),
            (report.input_key, json!(report.input)),
            ("p", json!(working)),
            ("reason", json!(reason)),
            ("solutions", json!(solutions)),
            (within_key, json!(within)),
        ] {
            v.insert(key.to_string(), value);
        }
        outln!("{}", serde_json::to_string_pretty(&Value::Object(v))?);
    } else {
        field!("design", "{design}");
        field!(report.input_label, "{}", report.input_text);
        match working {
            Some(p) => field!(
                "p",
                "[{}, {}, {}]",
                fixed(p[0], 9),
                fixed(p[1], 9),
                fixed(p[2], 9)
            ),
            None => field!("p", "none: {}", reason.unwrap_or("")),
        }
        for (i, s) in solutions.iter().enumerate() {
            field!(
                format!("solution {}", i + 1),
                "[{}, {}, {}]{}",
                fixed(s[0], 9),
                fixed(s[1], 9),
                fixed(s[2], 9),
                if i == 0 { "   (working: lower)" } else { "" }
            );
        }
        if !within {
            field!("note", "{}", report.outside_note);
        }
    }
    Ok(())
}
