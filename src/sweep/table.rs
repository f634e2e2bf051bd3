//! The text a sweep prints at its end, from its summary: the optima with their errors, the
//! largest workspace and regions, the grid bounds they sit on, and a requirement's ranking,
//! confirmation and answer in the designer's terms.

use super::summary::{BoundFlag, Candidate, RequiredSummary, Summary};
use crate::mechanism::MechanismKind;
use crate::metrics::{mixed_index, weight_key};

impl BoundFlag {
    /// "b = 30 mm is the grid's lower bound: the optimum may lie beyond it".
    pub fn text(&self, kind: MechanismKind, unit: &str) -> String {
        let p = kind
            .params()
            .iter()
            .find(|p| p.key == self.parameter)
            .expect("a parameter of the mechanism");
        let value = if self.ratio {
            format!(
                "{}/{} = {}",
                self.parameter,
                kind.reference_symbol(),
                self.value
            )
        } else {
            match p.kind {
                crate::mechanism::ParamKind::Angle => {
                    format!("{} = {}°", self.parameter, self.value)
                }
                crate::mechanism::ParamKind::Length => format!(
                    "{} = {}",
                    self.parameter,
                    crate::regions::length_text(self.value, display_unit(unit))
                ),
            }
        };
        format!(
            "{value} is the grid's {} bound: the optimum may lie beyond it",
            self.bound
        )
    }
}

/// The unit as text shows it: a grid without one ("units") prints bare numbers.
pub fn display_unit(unit: &str) -> &str {
    if unit == "units" {
        ""
    } else {
        unit
    }
}

impl Summary {
    /// The table printed at the end of a sweep: the optimum of each w_d, the largest workspace,
    /// usable cylinder and box, and with a requirement the most compact designs that hold it.
    pub fn table(&self) -> String {
        let kind = self.mechanism;
        // The parameters' columns, and how each volume is shown: as the grid gave its lengths,
        // ratios (V over the reference length cubed) or lengths in the unit.
        let columns: Vec<(String, &str, Option<usize>)> = if self.ratios {
            kind.summary_columns()
                .iter()
                .map(|&(header, column, decimals)| (header.to_string(), column, Some(decimals)))
                .collect()
        } else {
            kind.ranking_columns()
                .iter()
                .map(|&(label, column)| match column.ends_with("_deg") {
                    true => (format!("{label}°"), column, Some(1)),
                    false => (label.to_string(), column, None),
                })
                .collect()
        };
        let reference = kind.reference_length();
        let unit = display_unit(&self.unit);
        let cube = if self.ratios {
            format!("V/{}³", kind.reference_symbol())
        } else if unit.is_empty() {
            "V".to_string()
        } else {
            format!("V {unit}³")
        };
        // Ratios fit in 6 characters; lengths in a unit get 7.
        let width = if self.ratios { 6 } else { 7 };
        let mut s = format!("{:>5}  ", "w_d");
        for (header, _, _) in &columns {
            s.push_str(&format!("{header:>width$} "));
        }
        s.push_str(&format!(
            " {:>17} {:>15} {:>15} {:>15}  {:>10} {:>10}  {}\n",
            format!("{cube} ± err"),
            "GDI ± err",
            "SUR ± err",
            "mixed ± err",
            format!("cyl{cube}"),
            format!("box{cube}"),
            "design"
        ));
        let ratios = self.ratios;
        let per = |c: &Candidate| {
            if ratios {
                c.get(reference).powi(3)
            } else {
                1.0
            }
        };
        let region = |v: f64| {
            if ratios {
                format!("{v:>10.4}")
            } else {
                format!("{:>10}", four_digits(v))
            }
        };
        let mut row = |label: String, mixed: Option<(f64, f64)>, c: &Candidate| {
            s.push_str(&format!("{label:>5}  "));
            for (_, column, decimals) in &columns {
                let v = c.get(column);
                match decimals {
                    Some(d) => s.push_str(&format!("{v:>width$.d$} ")),
                    None => s.push_str(&format!("{:>width$} ", four_digits(v))),
                }
            }
            s.push_str(&format!(
                " {:>17} {:>15} {:>15} {:>15}  {} {}  d{}\n",
                match ratios {
                    true => plus_minus(c.volume_per_stroke3(), c.get("volume_err") / per(c)),
                    false => plus_minus(c.volume(), c.get("volume_err")),
                },
                plus_minus(c.gdi(), c.get("gdi_err")),
                plus_minus(c.sur(), c.get("sur_err")),
                mixed.map_or("-".to_string(), |(m, e)| plus_minus(m, e)),
                region(c.get("cyl_volume") / per(c)),
                region(c.get("box_volume") / per(c)),
                c.index
            ));
        };
        let mixed_err =
            |wd: f64, c: &Candidate| mixed_index(c.get("gdi_err"), c.get("sur_err"), wd);
        for o in &self.optima {
            row(weight_key(o.wd), Some((o.mixed, o.mixed_err)), &o.design);
        }
        for (label, c) in [
            ("maxV", &self.largest_volume),
            ("maxCy", &self.largest_cylinder),
            ("maxBx", &self.largest_box),
        ] {
            if let Some(c) = c {
                row(label.into(), None, c);
            }
        }
        for r in &self.refined {
            row(
                format!("r{}", weight_key(r.wd)),
                Some((r.refined_mixed, mixed_err(r.wd, &r.design))),
                &r.design,
            );
        }
        if self.optima.is_empty() && self.largest_volume.is_none() {
            // The lines below say which designs were left out, and why.
            s.push_str("    none: no design has a workspace that ranks\n");
        }
        // The grid bounds the optima sit on, one line per design.
        let unit = display_unit(&self.unit);
        let mut on_bounds: Vec<(String, Vec<String>, &[BoundFlag])> = Vec::new();
        let flagged = self
            .optima
            .iter()
            .map(|o| {
                (
                    format!("d{}", o.design.index),
                    weight_key(o.wd),
                    &o.at_bounds[..],
                )
            })
            .chain(self.refined.iter().map(|r| {
                (
                    format!("d{} (refined)", r.design.index),
                    weight_key(r.wd),
                    &r.at_bounds[..],
                )
            }));
        for (design, wd, flags) in flagged.filter(|f| !f.2.is_empty()) {
            match on_bounds.iter_mut().find(|(d, _, _)| *d == design) {
                Some((_, weights, _)) => weights.push(wd),
                None => on_bounds.push((design, vec![wd], flags)),
            }
        }
        let bound_notes: Vec<String> = on_bounds
            .iter()
            .map(|(design, weights, flags)| {
                format!(
                    "{design}, the optimum of w_d {}: {}",
                    weights.join(", "),
                    bounds_text(kind, flags, unit)
                )
            })
            .collect();
        for n in &bound_notes {
            s.push_str(&format!("  bound: {n}\n"));
        }
        if let (Some(tol), false) = (self.tol, self.confirmed.is_empty()) {
            let open = self.confirmed.iter().filter(|c| !c.settled).count();
            s.push_str(&format!(
                "optima {} with --tol {tol} ({} evaluations):\n",
                match open {
                    0 => "confirmed".to_string(),
                    n => format!("looked for ({n} not confirmed: --max-res stopped them)"),
                },
                self.confirmed[0].evaluations
            ));
            let designs = |n: usize| format!("{n} design{}", if n == 1 { "" } else { "s" });
            for c in &self.confirmed {
                s.push_str(&format!(
                    "  w_d {:<4} d{:<6} at res {:<4} η = {:.6} ± {:.2e}  {}\n",
                    weight_key(c.wd),
                    c.design,
                    c.resolution,
                    c.mixed,
                    c.mixed_err,
                    if c.separated {
                        "separated from every other design".to_string()
                    } else if c.settled {
                        format!(
                            "{} still within its error, which is below the tolerance",
                            designs(c.contenders - 1)
                        )
                    } else {
                        format!(
                            "NOT confirmed: {} still within its error, above the tolerance (a higher --max-res may settle it)",
                            designs(c.contenders - 1)
                        )
                    }
                ));
            }
        }
        if self.under_resolved_excluded && self.under_resolved > 0 {
            s.push_str(&format!(
                "{} under-resolved designs (too few feasible voxels or too large an error at this resolution; see under_resolved in results.csv) are left out of the optima, the largest workspace and regions, the Pareto front and the best per {} (--keep-under-resolved keeps them; a finer --res resolves them)\n",
                self.under_resolved,
                kind.spec().group_symbol
            ));
        }
        if self.sur_above_one_excluded && self.sur_above_one > 0 {
            s.push_str(&format!(
                "{} designs with SUR > 1 (workspace outside the {}) are left out of the optima, the largest workspace and regions, the Pareto front and the best per {} (--keep-sur-above-1 keeps them)\n",
                self.sur_above_one,
                kind.spec().robot_space,
                kind.spec().group_symbol
            ));
        }
        if let Some(req) = &self.required {
            s.push_str(&self.required_table(req));
        }
        s
    }
}

impl Summary {
    /// The requirement's part of the table: how many designs hold it (and how many this
    /// resolution cannot decide), the most compact ones with their margins' intervals, the
    /// confirmation on finer grids, and the answer in the designer's terms.
    fn required_table(&self, req: &RequiredSummary) -> String {
        let kind = self.mechanism;
        let unit = display_unit(&self.unit);
        let width = format!("req_{}_margin", req.requirement.shape.width_name());
        let mut s = format!(
            "required {} (1/κ >= {}): holds for {} of {} designs at res {}, {} undecided there (a margin's interval contains 0: under-resolved for the requirement); most compact by {}:\n",
            req.requirement,
            req.min_inv_cond,
            req.holding,
            self.designs,
            self.resolution,
            req.undecided,
            req.minimize
        );
        let objective_unit = objective_unit(&req.minimize, unit);
        let margins = |c: &Candidate| {
            let m = |key: &str| {
                crate::regions::margin_text(
                    c.get(key),
                    c.get(&format!("{key}_lo")),
                    c.get(&format!("{key}_hi")),
                    unit,
                )
            };
            format!(
                "{} {}, height {}",
                req.requirement.shape.width_name(),
                m(&width),
                m("req_height_margin")
            )
        };
        let listing = |s: &mut String, list: &[Candidate]| {
            let mut previous: Option<&Candidate> = None;
            for (rank, c) in list.iter().enumerate() {
                // Designs whose objectives lie within each other's error are no order (≈), and
                // equal ones are tied (=, ranked by index; seen unmarked among marked
                // neighbours).
                let mark = match previous {
                    Some(p) if c.get("objective") == p.get("objective") => "=",
                    Some(p)
                        if c.get("objective") - c.get("objective_err")
                            <= p.get("objective") + p.get("objective_err") =>
                    {
                        "≈"
                    }
                    _ => " ",
                };
                s.push_str(&format!(
                    "  {:>2}.{} d{:<6} {} = {}  {}  margins: {}\n",
                    rank + 1,
                    mark,
                    c.index,
                    req.minimize,
                    objective_text(c, &objective_unit),
                    parameters_text(kind, c, unit),
                    margins(c),
                ));
                previous = Some(c);
            }
        };
        listing(&mut s, &req.ranking);
        if !req.undecided_ranking.is_empty() {
            s.push_str(&format!(
                "undecided at res {} (listed apart; a finer --res decides them), most compact:\n",
                self.resolution
            ));
            let n = req.undecided_ranking.len().min(3);
            listing(&mut s, &req.undecided_ranking[..n]);
        }
        if let Some(c) = &req.confirmation {
            s.push_str(&format!(
                "confirmed on finer grids (up to --max-res {}; {} evaluations, {:.2} s):\n",
                c.max_res, c.evaluations, c.seconds
            ));
            for k in &c.checks {
                let what = if k.refined { "refined " } else { "" };
                s.push_str(&format!(
                    "  {what}d{:<6} {} at res {}: {}\n",
                    k.design,
                    match k.answer {
                        crate::regions::Answer::Holds => "holds",
                        crate::regions::Answer::Fails => "FAILS",
                        crate::regions::Answer::Undecided => "still UNDECIDED",
                    },
                    k.resolution,
                    k.margins.text(req.requirement.shape, unit),
                ));
            }
        }
        match req.winner() {
            Some(w) => {
                let at = req.winner_check().map_or(
                        format!("at res {} (not confirmed on a finer grid)", self.resolution),
                        |k| {
                            if k.resolution > self.resolution {
                                format!("confirmed at res {}", k.resolution)
                            } else {
                                format!("at res {}: not re-evaluated, as --max-res is not above --res", k.resolution)
                            }
                        },
                    );
                s.push_str(&format!(
                    "answer: d{} holds {} ({at}), {} = {}\n  {}\n",
                    w.index,
                    req.requirement,
                    req.minimize,
                    objective_text(w, &objective_unit),
                    parameters_text(kind, w, unit)
                ));
                if let Some(f) = firmware_text(kind, w, unit) {
                    s.push_str(&format!("  {f}\n"));
                }
                if !req.winner_at_bounds.is_empty() {
                    s.push_str(&format!(
                        "  bound: {}\n",
                        bounds_text(kind, &req.winner_at_bounds, unit)
                    ));
                }
            }
            None if !req.ranking.is_empty() => s.push_str(&format!(
                "answer: none of the {} most compact designs that hold at res {} held on a finer grid (see above): widen the grid or raise --res\n",
                req.ranking.len(),
                self.resolution
            )),
            None => {}
        }
        if let Some(r) = &self.refined_required {
            let confirmed = req
                .confirmation
                .as_ref()
                .map(|c| c.refined_winner == Some(r.design.index));
            s.push_str(&format!(
                "refined (from d{}): d{} {} = {} ({}, {} evaluations)\n  {}\n",
                r.from_design,
                r.design.index,
                req.minimize,
                objective_text(&r.design, &objective_unit),
                match confirmed {
                    Some(true) => "confirmed to hold on a finer grid",
                    Some(false) => "NOT confirmed: it did not hold on a finer grid",
                    None => "not confirmed on a finer grid",
                },
                r.evaluations,
                parameters_text(kind, &r.design, unit)
            ));
            if let Some(f) = firmware_text(kind, &r.design, unit) {
                s.push_str(&format!("  {f}\n"));
            }
            if !r.at_bounds.is_empty() {
                s.push_str(&format!(
                    "  bound: {}\n",
                    bounds_text(kind, &r.at_bounds, unit)
                ));
            }
        }
        s
    }
}

/// "b = 30 mm is the grid's lower bound, stroke = 400 mm its upper bound: the optimum may lie
/// beyond them".
pub fn bounds_text(kind: MechanismKind, flags: &[BoundFlag], unit: &str) -> String {
    if let [one] = flags {
        return one.text(kind, unit);
    }
    let parts: Vec<String> = flags
        .iter()
        .map(|b| {
            let t = b.text(kind, unit);
            let cut = t.find(" is the grid's").unwrap_or(t.len());
            format!("{} ({})", &t[..cut], b.bound)
        })
        .collect();
    format!(
        "{} are the grid's bounds: the optimum may lie beyond them",
        parts.join(", ")
    )
}

/// "0.512 ± 0.004": a value with its error, to the digits the error supports.
fn plus_minus(v: f64, err: f64) -> String {
    let d = if err > 0.0 {
        crate::regions::decimals_for(err).min(5)
    } else {
        4
    };
    format!("{v:.d$} ± {err:.d$}")
}

/// The unit of an objective: a volume for V*, a length for a sum of lengths.
fn objective_unit(minimize: &str, unit: &str) -> String {
    if unit.is_empty() {
        String::new()
    } else if minimize == "robot_size" {
        format!("{unit}³")
    } else {
        unit.to_string()
    }
}

/// A length or volume in the unit of an absolute grid, to four significant digits ("130.0",
/// "6.000", "1.254e7"): a table's column of any scale.
fn four_digits(v: f64) -> String {
    let a = v.abs();
    if a == 0.0 {
        "0".to_string()
    } else if (1e-3..1e7).contains(&a) {
        let d = (3 - a.log10().floor() as i32).clamp(0, 6) as usize;
        format!("{v:.d$}")
    } else {
        format!("{v:.3e}")
    }
}

/// An objective's value with its error and unit.
fn objective_text(c: &Candidate, unit: &str) -> String {
    let (v, e) = (c.get("objective"), c.get("objective_err"));
    let unit = if unit.is_empty() {
        String::new()
    } else {
        format!(" {unit}")
    };
    if e > 0.0 {
        format!("{}{unit}", plus_minus(v, e))
    } else {
        format!("{}{unit}", crate::regions::length_text(v, ""))
    }
}

/// A design's parameters in its unit: "a = 130 mm, b = 30 mm, l = 210 mm, α = 90°, stroke = 250 mm".
fn parameters_text(kind: MechanismKind, c: &Candidate, unit: &str) -> String {
    kind.ranking_columns()
        .iter()
        .map(|(label, column)| {
            let v = c.get(column);
            if column.ends_with("_deg") {
                format!("{label} = {v}°")
            } else {
                format!("{label} = {}", crate::regions::length_text(v, unit))
            }
        })
        .collect::<Vec<_>>()
        .join(", ")
}

/// A linear delta's (α = 90°) firmware settings: delta radius a − b, diagonal rod l, carriage
/// travel Δd.
fn firmware_text(kind: MechanismKind, c: &Candidate, unit: &str) -> Option<String> {
    if kind != MechanismKind::Puu3 || c.get("alpha_deg") != 90.0 {
        return None;
    }
    let len = |v: f64| crate::regions::length_text(v, unit);
    Some(format!(
        "as a linear delta's firmware takes it: delta radius {}, diagonal rod {}, carriage travel {}",
        len(c.get("a") - c.get("b")),
        len(c.get("l")),
        len(c.get("stroke"))
    ))
}
