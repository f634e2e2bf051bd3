//! The rotary delta through the binary (CPU backend): eval, ik, fk, sweep (sharded and merged),
//! render, the messages for bad input, and the refusal to mix mechanisms. (What every preset must
//! do through the binary, bench and export included, is in tests/conformance.rs.)

use serde_json::Value;

mod common;
use common::cli::{dexmap, input_error, json_of, run_ok};

const FLAGS: [&str; 12] = [
    "--base",
    "200",
    "--platform",
    "50",
    "--arm",
    "300",
    "--forearm",
    "800",
    "--theta-min",
    "-45",
    "--theta-max",
    "90",
];

#[test]
fn eval_of_the_preset_and_of_the_same_flags_agree() {
    let preset = json_of(&[
        "eval",
        "rotary-delta",
        "--backend",
        "cpu",
        "--res",
        "32",
        "--json",
    ]);
    assert_eq!(preset["design"]["mechanism"], "rotary-delta");
    assert_eq!(preset["design"]["forearm"], 800.0);
    assert!(preset["volume"].as_f64().unwrap() > 0.0);
    let mut args = vec!["eval", "--mechanism", "rotary-delta"];
    args.extend(FLAGS);
    args.extend(["--backend", "cpu", "--res", "32", "--json"]);
    let flags = json_of(&args);
    assert_eq!(flags["volume"], preset["volume"]);
    assert_eq!(flags["gdi"], preset["gdi"]);
    // Ratios of the arm: R/L = 2/3, r/L = 1/6, ℓ/L = 8/3 give the same lengths.
    let ratio = json_of(&[
        "eval",
        "rotary-delta",
        "--ratios",
        "--forearm",
        "2.5",
        "--backend",
        "cpu",
        "--res",
        "16",
        "--json",
    ]);
    assert_eq!(ratio["design"]["forearm"], 750.0);
}

#[test]
fn ik_and_fk_round_trip_on_the_working_branch() {
    let ik = json_of(&["ik", "rotary-delta", "--p", "30,-20,-750", "--json"]);
    assert_eq!(ik["feasible"], true);
    let angles: Vec<f64> = ik["angles_deg"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    let out_of_plane = ik["forearm_out_of_plane_deg"].as_array().unwrap();
    assert!(out_of_plane
        .iter()
        .all(|v| v.as_f64().unwrap().abs() < 30.0));
    let arg = format!("{},{},{}", angles[0], angles[1], angles[2]);
    let fk = json_of(&["fk", "rotary-delta", "--angles", &arg, "--json"]);
    let p: Vec<f64> = fk["p"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    for (got, want) in p.iter().zip([30.0, -20.0, -750.0]) {
        assert!((got - want).abs() < 1e-6, "{p:?}");
    }
    assert_eq!(fk["solutions"].as_array().unwrap().len(), 2);
    assert_eq!(fk["within_limits"], true);
    // A point out of reach names the reason per limb.
    let far = json_of(&["ik", "rotary-delta", "--p", "0,0,-3000", "--json"]);
    assert_eq!(far["feasible"], false);
    assert_eq!(far["reason"], "no_ik");
}

#[test]
fn bad_input_names_the_field_and_the_range() {
    let mut args = vec!["eval", "--mechanism", "rotary-delta"];
    args.extend(FLAGS);
    args[12] = "95";
    let err = input_error(&args);
    assert!(
        err.contains("theta_max") && err.contains("greater than theta_min"),
        "{err}"
    );
    let err = input_error(&["eval", "rotary-delta", "--a", "3"]);
    assert!(
        err.contains("`a`") && err.contains("not a parameter of the rotary-delta"),
        "{err}"
    );
    let err = input_error(&["eval", "rotary-delta", "--ball", "95"]);
    assert!(
        err.contains("ball") && err.contains("0 < ball < 90"),
        "{err}"
    );
    let err = input_error(&["fk", "rotary-delta", "--d", "0,0,0"]);
    assert!(err.contains("--angles"), "{err}");
    let err = input_error(&["fk", "--angles", "0,0,0"]);
    assert!(err.contains("--d d1,d2,d3"), "{err}");
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.toml");
    std::fs::write(&file, "mechanism = \"scara\"\nbase = 1\n").unwrap();
    let err = input_error(&["eval", file.to_str().unwrap()]);
    assert!(
        err.contains("scara") && err.contains("3-puu, rotary-delta"),
        "{err}"
    );
    std::fs::write(
        &file,
        "mechanism = \"rotary-delta\"\nbase = 200\nplatform = 50\narm = 300\nforearm = 800\ntheta_min = -45\ntheta_max = 90\nstroke = 2\n",
    )
    .unwrap();
    let err = input_error(&["eval", file.to_str().unwrap()]);
    assert!(
        err.contains("unknown key `stroke`") && err.contains("line 8"),
        "{err}"
    );
    let grid = dir.path().join("g.toml");
    std::fs::write(&grid, "mechanism = \"rotary-delta\"\na = [1, 2]\n").unwrap();
    let err = input_error(&["sweep", grid.to_str().unwrap(), "--out", "x"]);
    assert!(
        err.contains("key `a`") && err.contains("one mechanism"),
        "{err}"
    );
    std::fs::write(
        &grid,
        "mechanism = \"rotary-delta\"\nfilters = [\"b < a\"]\n",
    )
    .unwrap();
    let err = input_error(&["sweep", grid.to_str().unwrap(), "--out", "x"]);
    assert!(err.contains("names b") || err.contains("names a"), "{err}");
}

/// One run takes designs of one mechanism: a designs file that mixes them is refused.
#[test]
fn mixing_mechanisms_in_one_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("designs.csv");
    std::fs::write(
        &file,
        "name,mechanism,a,b,l,alpha,stroke,base,platform,arm,forearm,theta_min,theta_max\n\
         p,3-puu,6,4,8,75,2,,,,,,\n\
         d,rotary-delta,,,,,,200,50,300,800,-45,90\n",
    )
    .unwrap();
    let err = input_error(&[
        "eval",
        "--designs",
        file.to_str().unwrap(),
        "--backend",
        "cpu",
    ]);
    assert!(err.contains("one mechanism"), "{err}");
}

/// A sharded sweep of the rotary delta's default grid, merged, equals the whole run, and its
/// summary names the delta's optima and groups by ℓ/L.
#[test]
fn sharded_sweep_merges_to_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let run = |out: &str, extra: &[&str]| {
        let mut args = vec![
            "sweep",
            "--mechanism",
            "rotary-delta",
            "--res",
            "32",
            "--backend",
            "cpu",
            "--quiet",
            "--out",
        ];
        let path = dir.path().join(out);
        let path = path.to_str().unwrap().to_string();
        args.push(&path);
        args.extend(extra);
        run_ok(dexmap().args(&args));
        path
    };
    let whole = run("whole", &[]);
    let a = run("a", &["--shard", "1/2"]);
    let b = run("b", &["--shard", "2/2"]);
    let merged = dir.path().join("merged");
    run_ok(
        dexmap()
            .args(["merge", &a, &b, "--quiet", "--out"])
            .arg(&merged),
    );
    let rows = |dir: &std::path::Path| {
        let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
        let mut rdr = csv::Reader::from_reader(text.as_bytes());
        let head = rdr.headers().unwrap().clone();
        let keep: Vec<usize> = (0..head.len())
            .filter(|&i| !["backend", "seconds", "voxels_per_second"].contains(&&head[i]))
            .collect();
        let mut out: Vec<Vec<String>> = rdr
            .records()
            .map(|r| {
                let r = r.unwrap();
                keep.iter().map(|&i| r[i].to_string()).collect()
            })
            .collect();
        out.sort();
        (head, out)
    };
    let (head, whole_rows) = rows(std::path::Path::new(&whole));
    assert_eq!(whole_rows.len(), 540);
    for col in [
        "base",
        "base_ratio",
        "forearm_ratio",
        "theta_min_deg",
        "fail_ball_joint",
    ] {
        assert!(head.iter().any(|h| h == col), "no column {col}");
    }
    assert!(!head.iter().any(|h| h == "alpha_deg"));
    assert_eq!(rows(&merged).1, whole_rows);
    let summary: Value =
        serde_json::from_str(&std::fs::read_to_string(merged.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["mechanism"], "rotary-delta");
    assert_eq!(
        summary["by_alpha"].as_array().unwrap().len(),
        5,
        "one per ℓ/L"
    );
    assert!(!summary["optima"].as_array().unwrap().is_empty());
    // Mixing the delta's shards with a 3-PUU run is refused.
    let puu = dir.path().join("puu");
    run_ok(
        dexmap()
            .args([
                "sweep",
                "--res",
                "8",
                "--backend",
                "cpu",
                "--quiet",
                "--shard",
                "2/2",
                "--out",
            ])
            .arg(&puu),
    );
    let out = dexmap()
        .args(["merge", &a, puu.to_str().unwrap(), "--out"])
        .arg(dir.path().join("mixed"))
        .output()
        .unwrap();
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("grid"));
}

fn summary_of(dir: &std::path::Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap()
}

/// The design index of each w_d's optimum, by weight.
fn optima_of(summary: &Value) -> Vec<(f64, u64)> {
    summary["optima"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| {
            (
                o["wd"].as_f64().unwrap(),
                o["design"]["index"].as_f64().unwrap() as u64,
            )
        })
        .collect()
}

/// With V* the shoulders' prism the default rotary grid's SUR reached 19.8 and one design (d128)
/// led every weight from w_d = 0 to 0.9: the mixed index ignored GDI. With V* the arms'
/// cylinder no design of the grid has SUR > 1, and the optimum moves with w_d (at res 32 as at
/// res 64: d128 up to 0.4, d38 at 0.5, d6 from 0.6).
#[test]
fn default_grid_optima_change_with_the_weight() {
    let dir = tempfile::tempdir().unwrap();
    run_ok(
        dexmap()
            .args([
                "sweep",
                "--mechanism",
                "rotary-delta",
                "--res",
                "32",
                "--backend",
                "cpu",
                "--quiet",
                "--out",
            ])
            .arg(dir.path()),
    );
    let summary = summary_of(dir.path());
    assert_eq!(summary["sur_above_one"], 0, "{}", summary["sur_above_one"]);
    assert_eq!(summary["sur_above_one_excluded"], true);
    let optima = optima_of(&summary);
    let at = |wd: f64| optima.iter().find(|o| o.0 == wd).unwrap().1;
    assert_ne!(at(0.0), at(1.0), "{optima:?}");
    assert_ne!(at(0.0), at(0.9), "{optima:?}");
    let mut distinct: Vec<u64> = optima.iter().map(|o| o.1).collect();
    distinct.sort_unstable();
    distinct.dedup();
    assert!(distinct.len() >= 3, "{optima:?}");
    for o in summary["optima"].as_array().unwrap() {
        let sur = o["design"]["sur"].as_f64().unwrap();
        assert!(sur > 0.0 && sur <= 1.0, "{o}");
    }
}

/// A rotary delta's SUR > 1 designs (long forearms reach outside the arms' cylinder) are left
/// out of the optima and the Pareto front by default, as the 3-PUU's are, and
/// `--keep-sur-above-1` puts them back.
#[test]
fn sur_above_one_is_left_out_for_the_delta_too() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.toml");
    // R = 60 (d0) has SUR ≈ 1.50, R = 200 (d1) ≈ 0.64; both resolved at res 48.
    std::fs::write(
        &grid,
        "mechanism = \"rotary-delta\"\nratios = false\nbase = [60, 200]\nplatform = [20]\n\
         arm = [300]\nforearm = [800]\ntheta_min = [-90]\ntheta_max = [120]\nball = [45]\n\
         filters = []\nres = 48\n",
    )
    .unwrap();
    let run = |name: &str, extra: &[&str]| {
        let path = dir.path().join(name);
        let out = run_ok(
            dexmap()
                .args(["sweep", grid.to_str().unwrap(), "--backend", "cpu", "--out"])
                .arg(&path)
                .args(extra),
        );
        (
            summary_of(&path),
            String::from_utf8_lossy(&out.stdout).to_string(),
        )
    };
    let (summary, text) = run("default", &[]);
    assert!(
        text.contains("SUR > 1 (workspace outside the arms' cylinder)"),
        "{text}"
    );
    assert_eq!(summary["sur_above_one"], 1, "{summary}");
    assert_eq!(summary["sur_above_one_excluded"], true);
    assert_eq!(summary["under_resolved"], 0, "{summary}");
    assert!(optima_of(&summary).iter().all(|o| o.1 == 1), "{summary}");
    for c in summary["pareto_front"].as_array().unwrap() {
        assert!(c["sur"].as_f64().unwrap() <= 1.0, "{c}");
    }
    let (kept, _) = run("keep", &["--keep-sur-above-1"]);
    assert_eq!(kept["sur_above_one_excluded"], false);
    assert_eq!(optima_of(&kept)[0], (0.0, 0), "{kept}");
    assert!(kept["optima"][0]["design"]["sur"].as_f64().unwrap() > 1.0);
}

/// The ball joints' colour (the delta's fourth reason) is in a reason render. (Render and export
/// of every preset: tests/conformance.rs.)
#[test]
fn render_shows_the_deltas_reasons() {
    let dir = tempfile::tempdir().unwrap();
    run_ok(
        dexmap()
            .args([
                "render",
                "rotary-delta",
                "--backend",
                "cpu",
                "--px",
                "64",
                "--slices",
                "2",
                "--color",
                "reason",
                "--quiet",
                "--out",
            ])
            .arg(dir.path()),
    );
    let img = image::open(dir.path().join("slices_z.png"))
        .unwrap()
        .to_rgb8();
    let ball = dexmap::colormap::reason_color(
        dexmap::mechanism::MechanismKind::RotaryDelta,
        dexmap::mechanism::rotary_delta::BALL_JOINT,
    );
    assert!(img.pixels().any(|p| p.0 == ball));
}
