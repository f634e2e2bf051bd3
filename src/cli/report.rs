//! The text reports: the table of `eval`, a requirement's line (`eval` and `render`), and the
//! summary a sweep or a merge ends with.

use crate::design::fixed;
use crate::metrics::Metrics;
use crate::regions::{length_text, region_text, Answer, RequiredFit, Shape};
use crate::sweep::SweepReport;
use std::fmt::Write as _;
use std::path::Path;

/// A number to six decimals, or to seven significant digits where six decimals would show
/// nothing of it (V/Δd³ of a stroke of 10⁶, V of a design in metres).
fn six(x: f64) -> String {
    if x != 0.0 && x.abs() < 1e-3 {
        format!("{x:.6e}")
    } else {
        format!("{x:.6}")
    }
}

/// The human-readable table of `dexmap eval`.
pub fn metrics_table(m: &Metrics) -> String {
    let mut s = String::new();
    let mut line = |k: &str, v: String| s.push_str(&format!("{k:<12} {v}\n"));
    line("design", m.design.to_string());
    line("backend", m.backend.clone());
    // Where that is why it is empty (a 3-PUU that cannot be assembled; a rotary delta's
    // workspace does not depend on its reference pose).
    if !m.has_grid() && !crate::mechanism::Mechanism::new(&m.design).defined() {
        line(
            "workspace",
            format!("empty: {}", m.design.mechanism.unassembled_reason()),
        );
    }
    // What a design lacks (JSON null, an empty CSV cell) says so here too, never 0.
    const NO_VOXEL: &str = "none: no feasible voxel";
    if !m.has_grid() {
        line(
            "grid",
            "none: the workspace is empty for certain".to_string(),
        );
    } else {
        // Decimals enough for the voxel's own digits (seen: "voxels of 0.00000" and a box of
        // zeros for a design a micrometre wide), and never a "-0.0000".
        let places = |at_least: i32| {
            (at_least - 2 - m.voxel_size.log10().floor() as i32).clamp(at_least, 17) as usize
        };
        let (voxel, corner) = (places(5), places(4));
        let point = |p: &[f64; 3]| p.map(|x| fixed(x, corner)).join(", ");
        line(
            "grid",
            format!(
                "{} x {} x {} voxels of {} (res {}), box [{}] .. [{}]{}",
                m.dims[0],
                m.dims[1],
                m.dims[2],
                fixed(m.voxel_size, voxel),
                m.resolution,
                point(&m.bbox_min),
                point(&m.bbox_max),
                match (m.fitted_grid, m.box_growths) {
                    (true, 0) => " (fitted to a thin workspace)".to_string(),
                    (true, g) => format!(" (fitted to a thin workspace, grown {g}x)"),
                    (false, 0) => String::new(),
                    (false, g) => format!(" (grown {g}x)"),
                }
            ),
        );
    }
    let e = &m.errors;
    let pm = |abs: f64, rel: f64| format!(" ± {abs:.2e} ({:.2} %)", 100.0 * rel);
    // Lengths and volumes with the design's unit (and litres beside mm or cm).
    let unit = m.design.unit.as_str();
    let (length, cubed) = if unit.is_empty() {
        (String::new(), String::new())
    } else {
        (format!(" {unit}"), format!(" {unit}³"))
    };
    let litres = |v: f64| match unit {
        "mm" | "cm" => format!(", {}", crate::regions::volume_text(v, unit)),
        _ => String::new(),
    };
    // An empty workspace's V is 0 with no relative error (JSON's volume_rel is null).
    let error = if m.has_workspace() {
        format!(" ± {:.2e}{cubed} ({:.2} %)", e.volume, 100.0 * e.volume_rel)
    } else {
        cubed.clone()
    };
    line(
        "volume",
        format!(
            "V = {}{error}{}   V/{}³ = {}",
            six(m.volume),
            litres(m.volume),
            m.design.mechanism.reference_symbol(),
            six(m.volume_per_stroke3)
        ),
    );
    if !m.has_workspace() {
        for key in ["GDI", "max|p_z|", "V*", "SUR", "mixed"] {
            line(key, NO_VOXEL.to_string());
        }
    } else {
        line("GDI", format!("{:.6}{}", m.gdi, pm(e.gdi, e.gdi_rel)));
        line("max|p_z|", format!("{}{length}", six(m.max_abs_z)));
        line(
            "V*",
            format!("{}{cubed}{}", six(m.robot_size), litres(m.robot_size)),
        );
        if !m.has_sur() {
            line("SUR", "none: V* is 0".to_string());
            line("mixed", "none: V* is 0".to_string());
        } else {
            line(
                "SUR",
                format!(
                    "{}{}{}",
                    six(m.sur),
                    pm(e.sur, e.sur_rel),
                    if m.sur_above_one {
                        format!(
                    "   ABOVE 1: the workspace leaves the {} (a sweep leaves such designs out of its optima)",
                    m.design.mechanism.spec().robot_space
                )
                    } else {
                        String::new()
                    }
                ),
            );
            line(
                "mixed",
                m.mixed
                    .iter()
                    .map(|(w, v)| format!("w_d={w}: {v:.6}"))
                    .collect::<Vec<_>>()
                    .join("   "),
            );
        }
    }
    let unit = &m.design.unit;
    let r = &m.regions;
    let floor = if r.min_inv_cond > 0.0 {
        format!("   (1/κ >= {})", r.min_inv_cond)
    } else {
        String::new()
    };
    line(
        "usable",
        format!(
            "cylinder {}{floor}",
            region_text(Shape::Cylinder, &r.cylinder, unit)
        ),
    );
    line(
        "",
        format!("box      {}", region_text(Shape::Box, &r.cuboid, unit)),
    );
    if let Some(f) = &r.required {
        line("required", required_text(f, unit));
    }
    line(
        "voxels",
        format!("{} feasible of {}", m.feasible_voxels, m.total_voxels),
    );
    if m.under_resolved {
        line(
            "trust",
            if m.feasible_voxels == 0 {
                "UNDER-RESOLVED: no voxel of the grid is feasible, yet the home pose is: the workspace is thinner than a voxel here (or of no volume); raise --res".to_string()
            } else if m.fitted_locally {
                "UNDER-RESOLVED: the grid was fitted around the home pose only (no probe of the whole box saw the workspace), so parts elsewhere may be missed; raise --res".to_string()
            } else {
                "UNDER-RESOLVED: too few feasible voxels or too large an error (--min-voxels, --max-rel-error); raise --res".to_string()
            },
        );
    }
    line(
        "fails",
        m.fail_counts
            .iter()
            .map(|(k, v)| format!("{k}: {v}"))
            .collect::<Vec<_>>()
            .join("   "),
    );
    line(
        "time",
        format!(
            "{:.4} s   {:.1} M voxels/s",
            m.seconds,
            m.voxels_per_second / 1e6
        ),
    );
    s
}

/// A requirement's answer, margins and placement, as `eval` and `render` print it:
/// "cylinder=100,150: holds, diameter margin +12 mm (…), height margin …; placed at z …".
pub fn required_text(f: &RequiredFit, unit: &str) -> String {
    let q = &f.requirement;
    let margins = f.margins_text(unit);
    let placed = || {
        format!(
            "placed at z {} .. {}, 1/κ mean {:.4} min {:.4}",
            length_text(f.placed.z_lo, unit),
            length_text(f.placed.z_hi, unit),
            f.placed.mean_inv_cond,
            f.placed.min_inv_cond
        )
    };
    match f.answer {
        Answer::Holds => format!("{q}: holds, {margins}; {}", placed()),
        Answer::Fails => format!("{q}: does not hold, {margins}"),
        Answer::Undecided => format!(
            "{q}: UNDECIDED at this resolution (a margin's interval contains 0), {margins}{}; a finer --res (or --tol) decides it",
            if f.placed.voxels > 0 {
                format!("; fits the lattice, {}", placed())
            } else {
                String::new()
            }
        ),
    }
}

/// What `sweep` and `merge` print at the end: the summary table, the counts, the confirmation's
/// and refinement's share, and the files written into `out`.
pub fn sweep_report(report: &SweepReport, out: &Path) -> String {
    let mut s = report.summary.table();
    let _ = writeln!(
        s,
        "{} designs ({} evaluated now, {} already done), {} with a workspace; {} on the Pareto front; {:.2} s",
        report.summary.designs,
        report.evaluated,
        report.skipped,
        report.summary.non_empty,
        report.summary.pareto_front.len(),
        report.seconds
    );
    if let Some(c) = report
        .summary
        .required
        .as_ref()
        .and_then(|r| r.confirmation.as_ref())
    {
        let _ = writeln!(
            s,
            "confirming the requirement's answer on finer grids took {:.2} s of the run's {:.2} s ({:.1} %)",
            c.seconds,
            report.seconds,
            100.0 * c.seconds / report.seconds.max(1e-9)
        );
    }
    for r in &report.summary.refined {
        let _ = writeln!(
            s,
            "refined w_d={}: {:.6} -> {:.6} (+{:.6}) in {} evaluations",
            crate::metrics::weight_key(r.wd),
            r.grid_mixed,
            r.refined_mixed,
            r.improvement,
            r.evaluations
        );
    }
    let _ = writeln!(
        s,
        "wrote {}/{{results.csv, summary.json, sweep.json}} and {}",
        out.display(),
        report
            .plots
            .iter()
            .map(|p| p
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned())
            .collect::<Vec<_>>()
            .join(", ")
    );
    s
}
