//! A required region's answer a designer can build from: margins whose intervals hold the
//! converged margin, and an answer (holds / fails / undecided) that a finer grid does not reverse.

use dexmap::backend::Backend;
use dexmap::design::Design;
use dexmap::evaluate::evaluate;
use dexmap::kinematics::Puu3;
use dexmap::metrics::Metrics;
use dexmap::regions::{Answer, Fix, RegionSpec, RequiredFit, Requirement, Shape};

mod common;
use common::cli::{eval_json, stdout_of};
use common::Rng;

/// The resolution whose margins stand for the converged ones: its own error is about a sixth of
/// res 32's.
const FINE: u32 = 192;

fn eval_one(d: &Design, res: u32, spec: &RegionSpec) -> Metrics {
    evaluate(&Backend::Cpu, std::slice::from_ref(d), res, &[], spec)
        .unwrap()
        .remove(0)
}

/// A random assembled §7 design (one in five with θ ≠ 0), a requirement near the edge of what
/// it holds at the fine resolution (a height of 30–90 % of its largest usable region's, a width
/// of 80–110 % of the widest region of that height), with a dexterity floor for one in three.
fn cases(count: usize) -> Vec<(Design, RegionSpec)> {
    let mut rng = Rng(0x7e9_0173d);
    let mut out = Vec::new();
    while out.len() < count {
        let d = common::random_section7(&mut rng, "c");
        if Puu3::new(&d).home.is_none() {
            continue;
        }
        let shape = if rng.next() < 0.5 {
            Shape::Cylinder
        } else {
            Shape::Box
        };
        let floor = if rng.next() < 1.0 / 3.0 { 0.2 } else { 0.0 };
        let fine = eval_one(
            &d,
            FINE,
            &RegionSpec {
                min_inv_cond: floor,
                ..RegionSpec::default()
            },
        );
        let largest = match shape {
            Shape::Cylinder => fine.regions.cylinder,
            Shape::Box => fine.regions.cuboid,
        };
        if largest.voxels == 0 || fine.under_resolved {
            continue;
        }
        let height = largest.height * rng.range(0.3, 0.9);
        let at_height = eval_one(
            &d,
            FINE,
            &RegionSpec {
                min_inv_cond: floor,
                fix: Some(Fix::Height(height)),
                require: None,
            },
        );
        let widest = match shape {
            Shape::Cylinder => at_height.regions.cylinder.width,
            Shape::Box => at_height.regions.cuboid.width,
        };
        let width = widest * rng.range(0.8, 1.1);
        if width <= 0.0 {
            continue;
        }
        out.push((
            d,
            RegionSpec {
                min_inv_cond: floor,
                fix: None,
                require: Some(Requirement {
                    shape,
                    width,
                    height,
                }),
            },
        ));
    }
    out
}

fn fit(m: &Metrics) -> RequiredFit {
    m.regions.required.expect("a requirement was given")
}

/// Calibration: over 40 random designs and requirements near their edge, at res 32 and 64, the
/// margins' intervals hold the fine grid's margins for at least 95 % of the designs, and no
/// design is answered `holds` where the fine grid says it fails, or `fails` where it holds.
#[test]
#[ignore = "slow: run with --include-ignored"]
fn margin_intervals_hold_the_converged_margins() {
    let cases = cases(40);
    let debug = std::env::var("DEXMAP_CALIB_DEBUG").is_ok();
    for res in [32, 64] {
        let (mut covered, mut total, mut wrong, mut undecided) = (0, 0, 0, 0);
        let mut widths = Vec::new();
        let mut actual = Vec::new();
        for (d, spec) in &cases {
            let coarse = eval_one(d, res, spec);
            if coarse.under_resolved {
                continue;
            }
            let fine = fit(&eval_one(d, FINE, spec));
            let c = fit(&coarse);
            for (value, lo, hi, truth) in [
                (
                    c.margins.width_margin,
                    c.margins.width_margin_lo,
                    c.margins.width_margin_hi,
                    fine.margins.width_margin,
                ),
                (
                    c.margins.height_margin,
                    c.margins.height_margin_lo,
                    c.margins.height_margin_hi,
                    fine.margins.height_margin,
                ),
            ] {
                total += 1;
                let inside = (lo..=hi).contains(&truth);
                covered += usize::from(inside);
                widths.push(0.5 * (hi - lo) / coarse.voxel_size);
                actual.push((truth - value).abs() / coarse.voxel_size);
                if debug && !inside {
                    eprintln!(
                        "res {res} {:?} {:?}: {value:+.4} [{lo:+.4}, {hi:+.4}] vs fine {truth:+.4} (h {:.4})",
                        d.values,
                        spec.require,
                        coarse.voxel_size
                    );
                }
            }
            let fine_holds = fine.margins.width_margin >= 0.0 && fine.margins.height_margin >= 0.0;
            match c.answer {
                Answer::Holds => wrong += usize::from(!fine_holds),
                Answer::Fails => wrong += usize::from(fine_holds),
                Answer::Undecided => undecided += 1,
            }
        }
        widths.sort_by(f64::total_cmp);
        actual.sort_by(f64::total_cmp);
        let (w, a) = (widths[widths.len() / 2], actual[actual.len() / 2]);
        if debug {
            eprintln!(
                "res {res}: {covered}/{total} margins covered, {wrong} answers reversed, {undecided} undecided; median half-width {w:.2} h, median error {a:.2} h"
            );
        }
        assert!(
            covered as f64 >= 0.95 * total as f64,
            "res {res}: the intervals hold only {covered} of {total} margins"
        );
        assert_eq!(
            wrong, 0,
            "res {res}: {wrong} answers that the fine grid reverses"
        );
        assert!(
            w <= 2.0,
            "res {res}: median half-width {w:.2} voxels: the intervals are needlessly wide"
        );
    }
}

/// The printer of the README's grid at a = 127.5, b = 30, l = 207.5, Δd = 240 mm (2a + Δd + l =
/// 702.5 mm), where `--refine` once ended: Ø 150 × 150 mm with 1/κ ≥ 0.3.
const BARELY: [&str; 16] = [
    "--a",
    "127.5",
    "--b",
    "30",
    "--l",
    "207.5",
    "--alpha",
    "90",
    "--stroke",
    "240",
    "--cone",
    "30",
    "--min-inv-cond",
    "0.3",
    "--require",
    "cylinder=150,150",
];

/// Seen when tried as a new user: `sweep … --refine` reported this design as holding with a
/// diameter margin of +0.011 mm at res 64, and `eval --require` at res 96 and 128 said it does
/// not. Its lattice still fits at res 64, but the answer is undecided there, and at res 128 the
/// lattice no longer fits.
#[test]
fn a_design_that_fits_only_the_coarse_lattice_is_not_reported_holding() {
    let mut args = BARELY.to_vec();
    args.extend(["--res", "64"]);
    let coarse = eval_json(&args);
    let fit = &coarse["regions"]["required"];
    assert!(fit["width_margin"].as_f64().unwrap() >= 0.0, "{fit}");
    assert!(fit["placed"]["voxels"].as_u64().unwrap() > 0, "{fit}");
    assert_eq!(fit["answer"], "undecided", "{fit}");
    assert_eq!(fit["holds"], false, "{fit}");
    let lo = fit["width_margin_lo"].as_f64().unwrap();
    let hi = fit["width_margin_hi"].as_f64().unwrap();
    assert!(lo < 0.0 && hi > 0.0, "{fit}");
    let mut args = BARELY.to_vec();
    args.extend(["--res", "128"]);
    let fine = &eval_json(&args)["regions"]["required"];
    assert!(fine["width_margin"].as_f64().unwrap() < 0.0, "{fine}");
    assert_ne!(fine["answer"], "holds", "{fine}");
    // --tol doubles until the answer is decided (or says that --max-res stopped it).
    let mut args = BARELY.to_vec();
    args.extend(["--res", "64", "--tol", "0.05", "--max-res", "256"]);
    let tol = eval_json(&args);
    let answer = &tol["regions"]["required"]["answer"];
    assert!(tol["resolution"].as_u64().unwrap() > 64, "{tol}");
    assert_eq!(
        tol["tol"]["reached"] == true,
        answer != "undecided",
        "{answer} {}",
        tol["tol"]
    );
}

/// The margins are printed to the digits their intervals support (not 0.0001 mm on 3 mm voxels),
/// with the interval.
#[test]
fn margins_print_with_their_intervals_to_supported_digits() {
    let text = stdout_of(&[
        "eval",
        "linear-delta",
        "--backend",
        "cpu",
        "--require",
        "cylinder=100,150",
        "--min-inv-cond",
        "0.45",
    ]);
    let line = text.lines().find(|l| l.starts_with("required")).unwrap();
    assert!(
        line.contains("holds, diameter margin +12.3 mm (+5.5 .. +19.1)"),
        "{line}"
    );
    assert!(!line.contains("12.26"), "{line}");
}

/// A design given by flags takes its unit from `--unit`, and SUR above 1 is flagged in eval's
/// text and JSON as in a sweep's CSV.
#[test]
fn unit_flag_and_sur_above_one_in_eval() {
    let flags = [
        "--a", "100", "--b", "30", "--l", "200", "--alpha", "90", "--stroke", "250", "--cone", "30",
    ];
    let mut args = vec!["eval", "--backend", "cpu", "--unit", "mm", "--res", "32"];
    args.extend(flags);
    let text = stdout_of(&args);
    assert!(text.contains(" mm³") && text.contains(" L"), "{text}");
    assert!(
        text.contains("ABOVE 1: the workspace leaves the base prism"),
        "{text}"
    );
    let mut args = vec!["--res", "32"];
    args.extend(flags);
    let json = eval_json(&args);
    assert_eq!(json["sur_above_one"], true, "{}", json["sur"]);
    assert!(json["sur"].as_f64().unwrap() > 1.0);
}

/// The README's printer example: the most compact design that holds its build cylinder is
/// confirmed on a finer grid, as is `--refine`'s result; both still hold when evaluated on their
/// own at res 128; the winner sits on the grid's lower bound of b, and the summary says so; every
/// figure of the optima carries its error.
#[test]
#[ignore = "slow: run with --include-ignored"]
fn the_printer_examples_answer_holds_at_res_128() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("printer");
    let (text, summary) = refined_sweep("assets/grids/linear-delta-printer.toml", &out);
    let req = &summary["required"];
    let confirmation = &req["confirmation"];
    let winner = confirmation["winner"].as_u64().expect("a confirmed winner");
    let checks = confirmation["checks"].as_array().unwrap();
    let check = checks
        .iter()
        .find(|k| k["design"] == winner && k["refined"] == false)
        .unwrap();
    assert_eq!(check["answer"], "holds");
    assert!(check["resolution"].as_u64().unwrap() >= 128, "{check}");
    let grid_designs = summary["designs"].as_u64().unwrap();
    let refined = &summary["refined_required"];
    let refined_id = refined["design"]["index"].as_u64().unwrap();
    assert!(
        refined_id >= grid_designs,
        "a refined design has its own id"
    );
    assert_eq!(confirmation["refined_winner"], refined_id, "{confirmation}");
    // The winner and the refined design, evaluated on their own at res 128.
    for design in confirmed_designs(&summary) {
        let fit = eval_at_128(&design, "cylinder=150,150");
        assert_eq!(fit["answer"], "holds", "{design}: {fit}");
    }
    // The bound flag, in the summary and the table.
    let bounds = req["winner_at_bounds"].as_array().unwrap();
    assert!(
        bounds
            .iter()
            .any(|b| b["parameter"] == "b" && b["bound"] == "lower"),
        "{bounds:?}"
    );
    assert!(
        text.contains("b = 30.00 mm is the grid's lower bound"),
        "{text}"
    );
    // The answer in the designer's terms.
    assert!(
        text.contains("as a linear delta's firmware takes it: delta radius"),
        "{text}"
    );
    assert!(text.contains("2*a + stroke + l = 7"), "{text}");
    // Errors wherever a figure is shown.
    for o in summary["optima"].as_array().unwrap() {
        assert!(o["mixed_err"].as_f64().unwrap() > 0.0, "{o}");
    }
    for a in summary["by_alpha"].as_array().unwrap() {
        assert!(a["best_gdi_err"].as_f64().unwrap() > 0.0, "{a}");
        assert!(a["best_sur_err"].as_f64().unwrap() > 0.0, "{a}");
        assert!(
            a["max_volume_per_stroke3_err"].as_f64().unwrap() > 0.0,
            "{a}"
        );
    }
    assert!(text.contains("GDI ± err"), "{text}");
}

/// Seen when tried as a new user: a grid for a Ø 200 × 250 mm cylinder with 1/κ ≥ 0.3 refined
/// 1020 -> 970.3 mm with a margin of +0.0040 mm on 8.9 mm voxels, which res 96 (−3.59 mm) and
/// res 128 (−5.36 mm) reversed. Now the answer and the refined design are each confirmed on a
/// finer grid, and both hold when evaluated on their own at res 128.
#[test]
#[ignore = "slow: run with --include-ignored"]
fn a_refined_build_cylinder_answer_survives_a_finer_grid() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("printer200.toml");
    std::fs::write(
        &grid,
        r#"ratios = false
unit = "mm"
a = { from = 150, to = 310, step = 20 }
b = [30, 50]
l = { from = 250, to = 500, step = 50 }
alpha = 90
theta = 0
stroke = { from = 300, to = 550, step = 50 }
cone = 30
filters = ["b < a"]
require = "cylinder=200,250"
min_inv_cond = 0.3
minimize = "2*a + stroke + l"
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    let (_, summary) = refined_sweep(grid.to_str().unwrap(), &out);
    let held = confirmed_designs(&summary);
    assert!(!held.is_empty(), "{}", summary["required"]["confirmation"]);
    for design in &held {
        let fit = eval_at_128(design, "cylinder=200,250");
        assert_eq!(fit["answer"], "holds", "{design}: {fit}");
        // A margin is never claimed below its error: the interval lies above 0.
        assert!(fit["width_margin_lo"].as_f64().unwrap() >= 0.0, "{fit}");
    }
}

/// `sweep GRID --refine` on the CPU into `out`: its printed table and summary.json.
fn refined_sweep(grid: &str, out: &std::path::Path) -> (String, serde_json::Value) {
    let text = stdout_of(&[
        "sweep",
        grid,
        "--backend",
        "cpu",
        "--refine",
        "--out",
        out.to_str().unwrap(),
    ]);
    let summary =
        serde_json::from_slice(&std::fs::read(out.join("summary.json")).unwrap()).unwrap();
    (text, summary)
}

/// The rows of the designs a requirement sweep's summary says hold on a finer grid: the winner
/// (from the holding or the undecided ranking) and the refined design.
fn confirmed_designs(summary: &serde_json::Value) -> Vec<serde_json::Value> {
    let req = &summary["required"];
    let confirmation = &req["confirmation"];
    let mut held = Vec::new();
    if let Some(w) = confirmation["winner"].as_u64() {
        let row = req["ranking"]
            .as_array()
            .unwrap()
            .iter()
            .chain(req["undecided_ranking"].as_array().unwrap())
            .find(|c| c["index"] == w)
            .unwrap();
        held.push(row.clone());
    }
    if confirmation["refined_winner"].is_u64() {
        held.push(summary["refined_required"]["design"].clone());
    }
    held
}

/// A linear delta's (α = 90°, η = 30°, 1/κ ≥ 0.3) requirement answer at res 128, from its row.
fn eval_at_128(design: &serde_json::Value, require: &str) -> serde_json::Value {
    let v = |k: &str| design[k].as_f64().unwrap().to_string();
    let json = eval_json(&[
        "--a",
        &v("a"),
        "--b",
        &v("b"),
        "--l",
        &v("l"),
        "--alpha",
        "90",
        "--stroke",
        &v("stroke"),
        "--cone",
        "30",
        "--min-inv-cond",
        "0.3",
        "--require",
        require,
        "--res",
        "128",
    ]);
    json["regions"]["required"].clone()
}

/// Seen: in a requirement sweep's ranking, designs of exactly equal objective were listed in
/// strict order, unmarked, while neighbours within each other's error were marked `≈`. Equal
/// ones are now marked `=` (tied, by index), those within error `≈`.
#[test]
fn equal_objectives_are_marked_tied_in_the_ranking() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.toml");
    // Two b for each a: objectives 2a + l + stroke equal in pairs, exact (inputs).
    std::fs::write(
        &grid,
        "ratios = true\na = [3.0, 3.5]\nb = [1.5, 2.0]\nl = [4.0]\nalpha = [75]\nres = 32\nrequire = \"cylinder=0.5,0.2\"\nminimize = \"2*a + l + stroke\"\n",
    )
    .unwrap();
    let text = stdout_of(&[
        "sweep",
        grid.to_str().unwrap(),
        "--backend",
        "cpu",
        "--max-res",
        "32",
        "--out",
        dir.path().join("out").to_str().unwrap(),
    ]);
    let ranked: Vec<&str> = text
        .lines()
        .filter(|l| {
            l.contains("2*a + l + stroke = ")
                && l.trim_start().starts_with(|c: char| c.is_ascii_digit())
        })
        .collect();
    assert_eq!(ranked.len(), 4, "{text}");
    let marks: Vec<char> = ranked
        .iter()
        .map(|l| {
            l.trim_start()
                .split('.')
                .nth(1)
                .unwrap()
                .chars()
                .next()
                .unwrap()
        })
        .collect();
    assert_eq!(marks, [' ', '=', ' ', '='], "{text}");
}
