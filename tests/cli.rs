//! Integration tests of the `dexmap` binary (CPU backend only): JSON output of eval, ik and fk,
//! and the messages and exit codes for bad input. (What every preset must do through the binary,
//! bench included, is in tests/conformance.rs.)

use serde_json::Value;
use std::io::Write;

mod common;
use common::cli::{assert_exit, dexmap, exits, input_error, json_of, nulls, run_ok, stdout_of};

fn num(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} is not a number: {v}"))
}

fn triple(v: &Value) -> [f64; 3] {
    let a = v.as_array().unwrap_or_else(|| panic!("not an array: {v}"));
    assert_eq!(a.len(), 3, "{v}");
    std::array::from_fn(|i| a[i].as_f64().unwrap())
}

fn temp_toml(text: &str) -> tempfile::NamedTempFile {
    let mut f = tempfile::Builder::new().suffix(".toml").tempfile().unwrap();
    f.write_all(text.as_bytes()).unwrap();
    f
}

/// `dexmap eval --backend cpu --json` prints one JSON object with every documented key, plausible
/// values, and no null or NaN anywhere.
#[test]
fn eval_json_has_every_key_and_no_nulls() {
    let v = json_of(&["eval", "--backend", "cpu", "--json"]);
    for key in [
        "volume",
        "volume_per_stroke3",
        "gdi",
        "sur",
        "robot_size",
        "max_abs_z",
        "feasible_voxels",
        "total_voxels",
        "voxel_size",
        "bbox_min",
        "bbox_max",
        "resolution",
        "backend",
        "seconds",
        "voxels_per_second",
        "mixed",
        "fail_counts",
    ] {
        assert!(v.get(key).is_some(), "missing key {key} in {v}");
    }
    let mut bad = Vec::new();
    nulls(&v, "", &mut bad);
    assert!(bad.is_empty(), "null or non-finite values at {bad:?}");
    assert!(
        v["backend"].as_str().unwrap().starts_with("cpu"),
        "{}",
        v["backend"]
    );
    assert_eq!(v["resolution"], 64);
    assert_eq!(v["design"]["name"], "paper-max-volume");
    let volume = num(&v, "volume");
    assert!(volume > 0.0);
    assert!((num(&v, "volume_per_stroke3") - volume / 8.0).abs() <= 1e-12 * volume);
    let gdi = num(&v, "gdi");
    let sur = num(&v, "sur");
    assert!(
        gdi > 0.0 && gdi <= 1.0 && sur > 0.0 && sur <= 1.0,
        "gdi {gdi}, sur {sur}"
    );
    let feasible = v["feasible_voxels"].as_u64().unwrap();
    let total = v["total_voxels"].as_u64().unwrap();
    assert!(feasible > 0 && feasible < total);
    let h = num(&v, "voxel_size");
    assert!((volume - feasible as f64 * h * h * h).abs() <= 1e-9 * volume);
    let fails: u64 = v["fail_counts"]
        .as_object()
        .unwrap()
        .values()
        .map(|x| x.as_u64().unwrap())
        .sum();
    assert_eq!(feasible + fails, total);
    let mixed = v["mixed"].as_object().unwrap();
    assert_eq!(mixed.len(), 3, "{mixed:?}");
    assert!((mixed["0.5"].as_f64().unwrap() - 0.5 * (gdi + sur)).abs() < 1e-12);
    let (lo, hi) = (triple(&v["bbox_min"]), triple(&v["bbox_max"]));
    assert!((0..3).all(|k| lo[k] < hi[k]));
    assert!(num(&v, "seconds") >= 0.0 && num(&v, "voxels_per_second") > 0.0);
}

/// A negative `a` is refused with exit code 2 and a message that names `a` and its range.
#[test]
fn negative_a_is_an_input_error() {
    let err = input_error(&[
        "eval",
        "--backend",
        "cpu",
        "--a",
        "-1",
        "--b",
        "0",
        "--l",
        "2",
        "--alpha",
        "45",
        "--stroke",
        "1",
    ]);
    assert!(err.contains("a = -1"), "{err}");
    assert!(err.contains("> 0"), "{err}");
}

/// A cone limit of 95° is refused, naming `cone` and its range.
#[test]
fn cone_out_of_range_is_an_input_error() {
    let err = input_error(&["eval", "--backend", "cpu", "--cone", "95"]);
    assert!(err.contains("cone"), "{err}");
    assert!(err.contains("0 < cone < 90"), "{err}");
}

/// Resolutions outside 8..=1024 are refused by the argument parser, naming the flag and the
/// range (seen: --max-res 5000 was refused as "res must be 8..=1024").
#[test]
fn resolution_out_of_range_is_an_input_error() {
    for res in ["4", "2000"] {
        let err = input_error(&["eval", "--backend", "cpu", "--res", res]);
        assert!(err.contains("--res must be 8..=1024"), "--res {res}: {err}");
        for command in ["eval", "sweep"] {
            let err = input_error(&[command, "--backend", "cpu", "--max-res", res]);
            assert!(
                err.contains("--max-res must be 8..=1024"),
                "--max-res {res}: {err}"
            );
        }
    }
}

/// Seen: `--unit ""` was taken, and a unit with a newline broke the text table's layout. A
/// unit is 1 to 32 characters without control characters, from a flag or a file (a name may be
/// anything: it is escaped where printed).
#[test]
fn unusable_units_are_refused() {
    for unit in ["", "m\nm", "m\tm", &"x".repeat(33)] {
        let err = input_error(&[
            "eval",
            "paper-max-volume",
            "--backend",
            "cpu",
            "--unit",
            unit,
        ]);
        assert!(
            err.contains("unit must be 1 to 32 characters"),
            "{unit:?}: {err}"
        );
    }
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("d.toml");
    std::fs::write(
        &file,
        "unit = \"\"\nratios = true\na = 3\nb = 2\nl = 4\nalpha = 75\nstroke = 2\n",
    )
    .unwrap();
    let err = input_error(&["eval", "--backend", "cpu", file.to_str().unwrap()]);
    assert!(err.contains("unit must be 1 to 32 characters"), "{err}");
    // A unit of 32 characters, and one of letters beyond ASCII, are fine.
    for unit in ["µm", &"x".repeat(32)] {
        run_ok(
            dexmap()
                .args(["eval", "paper-max-volume", "--backend", "cpu", "--res", "8"])
                .args(["--unit", unit]),
        );
    }
}

/// NaN lengths are refused (a NaN must never reach the evaluation).
#[test]
fn nan_is_an_input_error() {
    let err = input_error(&[
        "eval",
        "--backend",
        "cpu",
        "--a",
        "nan",
        "--b",
        "0",
        "--l",
        "2",
        "--alpha",
        "45",
        "--stroke",
        "1",
    ]);
    assert!(err.contains("a = NaN"), "{err}");
    assert!(err.contains("finite"), "{err}");
}

/// An unknown preset name is refused and the message lists the presets.
#[test]
fn unknown_preset_is_an_input_error() {
    let err = input_error(&["eval", "--backend", "cpu", "no-such-design"]);
    assert!(err.contains("no-such-design"), "{err}");
    assert!(err.contains("paper-max-volume"), "{err}");
}

/// A TOML design file with a syntax error is refused with its line and column.
#[test]
fn toml_syntax_error_names_line_and_column() {
    let f = temp_toml("stroke = 2\na = 1\nb = = 0.5\nl = 3\nalpha = 45\n");
    let err = input_error(&["eval", "--backend", "cpu", f.path().to_str().unwrap()]);
    assert!(err.contains("line 3"), "{err}");
    assert!(err.contains("column"), "{err}");
}

/// A TOML design file with `l = -3` on line 4 is refused naming `l`, the line and the range.
#[test]
fn toml_value_error_names_the_line() {
    let f = temp_toml("stroke = 2\na = 1\nb = 0.5\nl = -3\nalpha = 45\n");
    let err = input_error(&["eval", "--backend", "cpu", f.path().to_str().unwrap()]);
    assert!(err.contains("l = -3"), "{err}");
    assert!(err.contains("line 4"), "{err}");
    assert!(err.contains("> 0"), "{err}");
}

/// IK at the home pose of paper-max-volume: feasible, every d = 0 and every cone angle 0.
#[test]
fn ik_at_home_pose() {
    let v = json_of(&[
        "ik",
        "paper-max-volume",
        "--p",
        "0,0,-7.745966692414834",
        "--json",
    ]);
    assert_eq!(v["feasible"], true, "{v}");
    assert_eq!(v["assembled"], true);
    for d in triple(&v["d"]) {
        assert!(d.abs() < 1e-9, "d = {d}");
    }
    let cones = v["cone_angles_deg"].as_array().unwrap();
    assert_eq!(cones.len(), 3);
    for c in cones {
        let c = c.as_array().unwrap();
        for g in c {
            assert!(g.as_f64().unwrap().abs() < 1e-6, "cone angle {g}");
        }
    }
    let k = num(&v, "inverse_condition");
    assert!(k > 0.0 && k <= 1.0);
}

/// IK at an unreachable point gives JSON with null displacements (not NaN), infeasible. (The
/// rails are lines, so a point straight above the base, like (0, 0, 20), is still reachable at
/// some d outside the stroke; (30, 0, 0) is farther than l from every rail.)
#[test]
fn ik_at_unreachable_point() {
    let v = json_of(&["ik", "paper-max-volume", "--p", "30,0,0", "--json"]);
    assert_eq!(v["feasible"], false);
    assert_eq!(v["reason"], "no_ik");
    let d = v["d"].as_array().unwrap();
    assert_eq!(d.len(), 3);
    assert!(d.iter().any(Value::is_null), "{v}");
    assert!(v["inverse_condition"].is_null());
}

/// A point reachable by every limb but outside the stroke is reported as such, with numbers.
#[test]
fn ik_outside_the_stroke() {
    let v = json_of(&["ik", "paper-max-volume", "--p", "0,0,20", "--json"]);
    assert_eq!(v["feasible"], false);
    assert_eq!(v["reason"], "stroke_low");
    for d in triple(&v["d"]) {
        assert!(d < -1.0, "d = {d} is within the stroke");
    }
}

/// `ik`'s text, pinned as the binary printed it before its report carried reason codes and its
/// text lines were made apart from it (`Model::ik_lines`): both mechanisms, every limb verdict
/// (ok, one reason, unreachable), both assembly modes and none, an unassembled design.
#[test]
fn ik_text_is_unchanged_since_the_report_carries_codes() {
    let cases: [(&[&str], &str); 6] = [
        (
            &["ik", "paper-max-volume", "--p", "0,0,-7.745966692414834"],
            "design       paper-max-volume: a=6 b=4 l=8 alpha=75° theta=0° stroke=2 cone=20° (a/Δd=3.0000 b/Δd=2.0000 l/Δd=4.0000)\n\
             p            [0, 0, -7.745966692414834]\n\
             limb 1       d = 0.000000000   cone angles 0.0000°, 0.0000°   ok\n\
             limb 2       d = 0.000000000   cone angles 0.0000°, 0.0000°   ok\n\
             limb 3       d = 0.000000000   cone angles 0.0000°, 0.0000°   ok\n\
             feasible     true   1/κ = 0.182574\n\
             ",
        ),
        (
            &["ik", "paper-max-volume", "--p", "4,0,-7"],
            "design       paper-max-volume: a=6 b=4 l=8 alpha=75° theta=0° stroke=2 cone=20° (a/Δd=3.0000 b/Δd=2.0000 l/Δd=4.0000)\n\
             p            [4, 0, -7]\n\
             limb 1       d = -0.826204801   cone angles -0.0000°, 27.3787°   cone_axis2\n\
             limb 2       d = 0.883767802   cone angles 25.6589°, -15.3293°   cone_axis1\n\
             limb 3       d = 0.883767802   cone angles -25.6589°, -15.3293°   cone_axis1\n\
             feasible     false\n\
             ",
        ),
        (
            &["ik", "--a", "5", "--b", "1", "--l", "2", "--alpha", "45", "--stroke", "2", "--p", "0,0,-1"],
            "design       custom: a=5 b=1 l=2 alpha=45° theta=0° stroke=2 cone=20° (a/Δd=2.5000 b/Δd=0.5000 l/Δd=1.0000)\n\
             p            [0, 0, -1]\n\
             limb 1       d = unreachable   cone angles -   no_ik\n\
             limb 2       d = unreachable   cone angles -   no_ik\n\
             limb 3       d = unreachable   cone angles -   no_ik\n\
             workspace    empty: the home pose cannot be assembled (l < |a_1 - b_1|)\n\
             feasible     false\n\
             ",
        ),
        (
            &["ik", "rotary-delta", "--p", "0,0,-3000"],
            "design       rotary-delta (rotary-delta): base=200 platform=50 forearm=800 arm=300 theta_min=-45° theta_max=90° ball=30° (base/L=0.6667 platform/L=0.1667 forearm/L=2.6667)\n\
             p            [0, 0, -3000]\n\
             limb 1       θ = unreachable   forearm out of plane -   no_ik\n\
             limb 2       θ = unreachable   forearm out of plane -   no_ik\n\
             limb 3       θ = unreachable   forearm out of plane -   no_ik\n\
             feasible     false\n\
             ",
        ),
        (
            &["ik", "rotary-delta", "--p", "0,0,500"],
            "design       rotary-delta (rotary-delta): base=200 platform=50 forearm=800 arm=300 theta_min=-45° theta_max=90° ball=30° (base/L=0.6667 platform/L=0.1667 forearm/L=2.6667)\n\
             p            [0, 0, 500]\n\
             limb 1       θ = 45.674269292°   forearm out of plane 0.0000°   ok\n\
             limb 2       θ = 45.674269292°   forearm out of plane 0.0000°   ok\n\
             limb 3       θ = 45.674269292°   forearm out of plane 0.0000°   ok\n\
             mode         upper: the arms at these angles hold the platform at their lower FK solution instead (upper_mode)\n\
             feasible     false\n\
             ",
        ),
        (
            &["ik", "rotary-delta", "--p", "30,-20,-750"],
            "design       rotary-delta (rotary-delta): base=200 platform=50 forearm=800 arm=300 theta_min=-45° theta_max=90° ball=30° (base/L=0.6667 platform/L=0.1667 forearm/L=2.6667)\n\
             p            [30, -20, -750]\n\
             limb 1       θ = 12.524621379°   forearm out of plane -1.4325°   ok\n\
             limb 2       θ = 19.363312816°   forearm out of plane -1.1446°   ok\n\
             limb 3       θ = 15.591672721°   forearm out of plane 2.5778°   ok\n\
             mode         lower: the working FK solution of these angles\n\
             feasible     true   1/κ = 0.458703\n\
             ",
        ),
    ];
    for (args, want) in cases {
        assert_eq!(stdout_of(args), want, "dexmap {}", args.join(" "));
    }
}

/// `ik --json` names each limb's reasons and the point's by key (the report carries codes;
/// the command line names them from the mechanism's spec).
#[test]
fn ik_json_names_the_reasons_by_key() {
    let v = json_of(&["ik", "paper-max-volume", "--p", "4,0,-7", "--json"]);
    assert_eq!(
        v["reasons"],
        serde_json::json!([["cone_axis2"], ["cone_axis1"], ["cone_axis1"]])
    );
    assert_eq!(v["reason"], "cone_axis2");
    let v = json_of(&["ik", "rotary-delta", "--p", "0,400,-400", "--json"]);
    assert_eq!(
        v["reasons"],
        serde_json::json!([["ball_joint"], ["no_ik"], []])
    );
    assert_eq!(v["reason"], "ball_joint");
    let v = json_of(&["ik", "rotary-delta", "--p", "0,0,500", "--json"]);
    assert_eq!(v["reasons"], serde_json::json!([[], [], []]));
    assert_eq!(v["reason"], "upper_mode");
}

/// FK at mid-stroke of paper-max-volume: the working solution is (0, 0, −√60), and there are two
/// real solutions, mirror images about z = 0.
#[test]
fn fk_at_mid_stroke() {
    let v = json_of(&["fk", "paper-max-volume", "--d", "0,0,0", "--json"]);
    let p = triple(&v["p"]);
    let z = -(60f64).sqrt();
    assert!(
        p[0].abs() < 1e-12 && p[1].abs() < 1e-12 && (p[2] - z).abs() < 1e-12,
        "{p:?}"
    );
    let sols = v["solutions"].as_array().unwrap();
    assert_eq!(sols.len(), 2, "{v}");
    assert_eq!(triple(&sols[0]), p);
    assert!((triple(&sols[1])[2] + z).abs() < 1e-12);
    assert_eq!(v["within_stroke"], true);
}

/// `--ratios` with a/Δd = 3, b/Δd = 2, l/Δd = 4, α = 75°, Δd = 2 is the paper-max-volume preset:
/// the same volume, GDI and SUR.
#[test]
fn ratios_flags_equal_the_preset() {
    let flags = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--res",
        "32",
        "--ratios",
        "--a",
        "3",
        "--b",
        "2",
        "--l",
        "4",
        "--alpha",
        "75",
        "--stroke",
        "2",
        "--json",
    ]);
    let preset = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--res",
        "32",
        "paper-max-volume",
        "--json",
    ]);
    for key in ["volume", "gdi", "sur", "feasible_voxels"] {
        let (a, b) = (num(&flags, key), num(&preset, key));
        assert!((a - b).abs() <= 1e-12 * b.abs(), "{key}: {a} vs {b}");
    }
    assert!(num(&preset, "volume") > 0.0);
    assert_eq!(flags["design"]["a"], 6.0);
}

/// The subcommands that `dexmap --help` lists (without `help` itself).
fn subcommands() -> Vec<String> {
    let out = dexmap().arg("--help").output().unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    text.lines()
        .skip_while(|l| !l.starts_with("Commands:"))
        .skip(1)
        .take_while(|l| !l.trim().is_empty())
        .filter_map(|l| l.split_whitespace().next())
        .filter(|c| *c != "help")
        .map(str::to_string)
        .collect()
}

/// `--help` of dexmap and of every subcommand it lists exits 0 and prints usage.
#[test]
fn help_exits_zero() {
    let subs = subcommands();
    for required in ["eval", "ik", "fk", "bench", "info"] {
        assert!(
            subs.iter().any(|s| s == required),
            "{required} not in {subs:?}"
        );
    }
    for sub in std::iter::once(None).chain(subs.iter().map(Some)) {
        let mut cmd = dexmap();
        if let Some(s) = sub {
            cmd.arg(s);
        }
        let out = cmd.arg("--help").output().unwrap();
        assert!(out.status.success(), "{sub:?} --help failed");
        let text = String::from_utf8(out.stdout).unwrap();
        assert!(text.contains("Usage"), "{sub:?}: {text}");
    }
}

/// Seen: a workspace thinner than a voxel (no feasible voxel, the home pose feasible: flagged
/// under-resolved) said "tol 0.01 reached", its V and GDI unknown; an unassembled design's
/// empty workspace still reaches any tol (there is nothing to resolve).
#[test]
fn tol_is_not_reached_by_a_grid_that_shows_no_voxel_of_a_workspace() {
    let thin = [
        "--a", "1e-9", "--b", "0", "--l", "1e9", "--alpha", "75", "--stroke", "1e-9",
    ];
    let v = json_of(
        &[
            &[
                "eval",
                "--backend",
                "cpu",
                "--tol",
                "0.01",
                "--max-res",
                "64",
                "--json",
            ][..],
            &thin[..],
        ]
        .concat(),
    );
    assert_eq!(v["feasible_voxels"], 0);
    assert_eq!(v["home_feasible"], true);
    assert_eq!(v["tol"]["reached"], false, "{}", v["tol"]);
    let text = stdout_of(
        &[
            &[
                "eval",
                "--backend",
                "cpu",
                "--tol",
                "0.01",
                "--max-res",
                "64",
            ][..],
            &thin[..],
        ]
        .concat(),
    );
    assert!(text.contains("tol          0.01 NOT reached"), "{text}");
    let empty = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--tol",
        "0.01",
        "--json",
        "--a",
        "10",
        "--b",
        "1",
        "--l",
        "2",
        "--alpha",
        "60",
        "--stroke",
        "1",
    ]);
    assert_eq!(empty["assembled"], false);
    assert_eq!(empty["tol"]["reached"], true);
}

/// The help's hand-written lists name every preset and every mechanism there is: a new preset
/// or mechanism must be added to them (clap's "possible values" list themselves, these do not).
#[test]
fn help_names_every_preset_and_mechanism() {
    let help = |args: &[&str]| {
        let out = run_ok(dexmap().args(args).arg("--help"));
        String::from_utf8(out.stdout).unwrap()
    };
    for sub in ["eval", "render", "export", "ik"] {
        let text = help(&[sub]);
        for name in dexmap::design::preset_names() {
            assert!(
                text.contains(name),
                "{sub} --help does not name the preset {name}"
            );
        }
    }
    let sweep = help(&["sweep"]);
    let eval = help(&["eval"]);
    for kind in dexmap::mechanism::MechanismKind::ALL {
        let name = clap::ValueEnum::to_possible_value(&kind)
            .unwrap()
            .get_name()
            .to_string();
        assert!(
            sweep.contains(&format!("{name} or")) || sweep.contains(&format!("or {name}")),
            "sweep --help does not name the mechanism {name} in its list"
        );
        assert!(
            eval.contains(&format!("{name} or")) || eval.contains(&format!("or {name}")),
            "eval --help does not name the mechanism {name} in its list"
        );
    }
}

/// `--ratios` applies to the flags only (cli/settings.rs: "a file states its own `ratios`"; --a help:
/// "absolute, or a/Δd with --ratios"): overriding `a` of the absolute linear-delta preset with
/// `--ratios --a 0.5` gives a = 0.5·300 = 150 and keeps the file's absolute b = 40, l = 250.
#[test]
fn ratios_flag_does_not_rescale_file_values() {
    let v = json_of(&[
        "ik",
        "linear-delta",
        "--ratios",
        "--a",
        "0.5",
        "--p",
        "0,0,-200",
        "--json",
    ]);
    let d = &v["design"];
    assert_eq!(d["a"], 150.0, "{d}");
    assert_eq!(d["b"], 40.0, "{d}");
    assert_eq!(d["l"], 250.0, "{d}");
}

/// `dexmap eval --json > /dev/full` panicked (exit 101); now it is an error with a message, and a
/// reader that closes the pipe early (`| head`) ends dexmap quietly.
#[test]
fn full_or_closed_standard_output_never_panics() {
    let full = std::fs::OpenOptions::new()
        .write(true)
        .open("/dev/full")
        .unwrap();
    let out = std::process::Command::new(assert_cmd::cargo::cargo_bin("dexmap"))
        .args(["eval", "--backend", "cpu", "--json"])
        .env_remove("CI")
        .stdout(full)
        .output()
        .unwrap();
    assert_exit(&out, 1, &["cannot write to standard output"]);
    // A closed pipe: the reader takes one line and goes.
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    let script = format!("'{}' sweep --backend cpu --res 8 --out \"$(mktemp -d)/s\" | head -c 10 > /dev/null; echo ${{PIPESTATUS[0]}}", bin.display());
    let piped = std::process::Command::new("bash")
        .args(["-c", &script])
        .env_remove("CI")
        .output()
        .unwrap();
    let status = String::from_utf8_lossy(&piped.stdout).trim().to_string();
    let err = String::from_utf8_lossy(&piped.stderr);
    assert_eq!(status, "0", "{err}");
    assert!(
        !err.contains("panicked") && !err.contains("Broken pipe"),
        "{err}"
    );
}

/// Conventions of cargo, ripgrep and fd: -q, -j, completions, a man page, and the export
/// format from the file's extension.
#[test]
fn command_line_conventions() {
    let quiet = run_ok(
        dexmap()
            .args(["-q", "sweep", "--backend", "cpu", "--res", "8", "--out"])
            .arg(tempfile::tempdir().unwrap().path().join("s")),
    );
    assert_eq!(
        String::from_utf8_lossy(&quiet.stderr),
        "",
        "-q printed notices"
    );
    let one = dexmap()
        .args(["-j", "1", "eval", "--backend", "cpu", "--json"])
        .output()
        .unwrap();
    let v: Value = serde_json::from_slice(&one.stdout).unwrap();
    assert_eq!(v["backend"], "cpu (f64, 1 threads)");
    exits(dexmap().args(["-j", "0", "eval"]), 2, &[]);
    for shell in ["bash", "zsh", "fish"] {
        let c = dexmap().args(["completions", shell]).output().unwrap();
        assert!(c.status.success() && c.stdout.len() > 1000, "{shell}");
    }
    let man = dexmap().arg("man").output().unwrap();
    let man = String::from_utf8_lossy(&man.stdout).into_owned();
    assert!(
        man.contains(".TH dexmap 1") && man.contains("dexmap\\-eval(1)"),
        "{man}"
    );
    // Seen: the page named dexmap-eval(1) and the others, which nothing wrote.
    let eval = stdout_of(&["man", "eval"]);
    assert!(
        eval.contains(".TH dexmap-eval 1") && eval.contains("\\-\\-res"),
        "{eval}"
    );
    assert!(input_error(&["man", "nope"]).contains("man nope: no such command"));
    let dir = tempfile::tempdir().unwrap();
    run_ok(dexmap().current_dir(dir.path()).args([
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--res",
        "12",
        "--out",
        "w.vti",
    ]));
    let vti = std::fs::read(dir.path().join("w.vti")).unwrap();
    assert!(vti.windows(9).any(|w| w == b"ImageData"));
    exits(
        dexmap().current_dir(dir.path()).args([
            "export",
            "paper-max-sur",
            "--backend",
            "cpu",
            "--out",
            "w.txt",
        ]),
        2,
        &[],
    );
    // Seen when tried as a new user: `--format ply --out pmv.vti` wrote a PLY file under a
    // .vti name (exit 0), which ParaView would then fail to read.
    let err = input_error(&[
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--format",
        "ply",
        "--out",
        dir.path().join("p.vti").to_str().unwrap(),
    ]);
    assert!(
        err.contains("names a .vti file, but --format is ply"),
        "{err}"
    );
    assert!(!dir.path().join("p.vti").exists());
    // --range colours a PLY; a .vti holds 1/κ itself.
    let err = input_error(&[
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--range",
        "0.1,0.5",
        "--out",
        dir.path().join("r.vti").to_str().unwrap(),
    ]);
    assert!(err.contains("--range applies to --format ply"), "{err}");
    assert!(!dir.path().join("r.vti").exists());
}

/// Seen when tried as a new user: a `ratios` cell other than `true` or `1` (`yes`, `TRUE`,
/// `maybe`) was read as false, so the row's lengths were taken as absolute and off by the
/// factor Δd, without a word. A truth value in any case is taken; anything else is refused,
/// naming the field, the line and what it takes.
#[test]
fn eval_designs_refuses_a_ratios_cell_that_is_not_a_truth_value() {
    let eval = |cell: &str| {
        let file = temp_toml(&format!(
            "a,b,l,alpha,stroke,ratios\n1.5,0.5,3,60,2,{cell}\n"
        ));
        dexmap()
            .args([
                "eval",
                "--backend",
                "cpu",
                "--res",
                "16",
                "--json",
                "--designs",
            ])
            .arg(file.path())
            .output()
            .unwrap()
    };
    for cell in ["yes", "maybe", "no"] {
        let needle = format!("line 2: ratios = '{cell}' must be true or false");
        assert_exit(&eval(cell), 2, &[&needle]);
    }
    let a_of = |cell: &str| {
        let out = eval(cell);
        assert!(out.status.success(), "{cell}");
        let v: Value = serde_json::from_slice(&out.stdout).unwrap();
        v["design"]["a"].as_f64().unwrap()
    };
    for cell in ["true", "TRUE", "True", "1"] {
        assert_eq!(a_of(cell), 3.0, "{cell}: a = 1.5 Δd with Δd = 2");
    }
    for cell in ["false", "0", ""] {
        assert_eq!(a_of(cell), 1.5, "{cell}");
    }
}

/// External optimisers evaluate lists of designs: `eval --designs` (CSV or JSON lines, `-` for
/// stdin) gives, row for row, what separate `eval` calls give, without a process per design.
#[test]
fn eval_designs_equals_separate_evals() {
    let rows = [
        ("3", "2", "4", "75", "0"),
        ("1.5", "0.5", "3", "60", "0"),
        ("2", "1", "3", "50", "15"),
    ];
    let mut csv_text = String::from("a,b,l,alpha,theta,stroke,ratios\n");
    let mut jsonl = String::new();
    for (a, b, l, alpha, theta) in rows {
        csv_text.push_str(&format!("{a},{b},{l},{alpha},{theta},2,true\n"));
        jsonl.push_str(&format!(
            "{{\"a\": {a}, \"b\": {b}, \"l\": {l}, \"alpha\": {alpha}, \"theta\": {theta}, \"stroke\": 2, \"ratios\": true}}\n"
        ));
    }
    let file = temp_toml(&csv_text);
    let out = run_ok(
        dexmap()
            .args(["eval", "--backend", "cpu", "--res", "32", "--designs"])
            .arg(file.path()),
    );
    let mut rdr = csv::Reader::from_reader(out.stdout.as_slice());
    let head = rdr.headers().unwrap().clone();
    let col = |name: &str| head.iter().position(|h| h == name).unwrap();
    let records: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(records.len(), 3);
    let lines = run_ok(
        dexmap()
            .args([
                "eval",
                "--backend",
                "cpu",
                "--res",
                "32",
                "--json",
                "--designs",
                "-",
            ])
            .write_stdin(jsonl),
    );
    let lines: Vec<Value> = String::from_utf8_lossy(&lines.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for (i, (a, b, l, alpha, theta)) in rows.into_iter().enumerate() {
        let single = json_of(&[
            "eval",
            "--backend",
            "cpu",
            "--res",
            "32",
            "--json",
            "--ratios",
            "--a",
            a,
            "--b",
            b,
            "--l",
            l,
            "--alpha",
            alpha,
            "--theta",
            theta,
            "--stroke",
            "2",
        ]);
        // serde_json's default float parsing can be one ulp off: compare to 1e-14.
        let same = |x: f64, y: f64| (x - y).abs() <= 1e-14 * y.abs();
        for key in ["volume", "gdi", "sur"] {
            let from_csv: f64 = records[i][col(key)].parse().unwrap();
            assert!(same(from_csv, num(&single, key)), "row {i} {key}");
            assert!(
                same(num(&lines[i], key), num(&single, key)),
                "line {i} {key}"
            );
        }
        let cyl: f64 = records[i][col("cyl_volume")].parse().unwrap();
        assert!(same(
            cyl,
            single["regions"]["cylinder"]["volume"].as_f64().unwrap()
        ));
    }
    // The design flags apply to every row that does not set the value itself.
    let flagged = run_ok(
        dexmap()
            .args([
                "eval",
                "--backend",
                "cpu",
                "--res",
                "32",
                "--stroke",
                "2",
                "--designs",
                "-",
            ])
            .write_stdin("a,b,l,alpha,ratios\n3,2,4,75,true\n"),
    );
    let text = String::from_utf8_lossy(&flagged.stdout).into_owned();
    assert!(
        text.lines().nth(1).unwrap().contains(",6.0,4.0,8.0,"),
        "{text}"
    );
    exits(
        dexmap()
            .args(["eval", "--backend", "cpu", "--designs", "-"])
            .write_stdin("a,b,l,alpha,stroke\n1,2,-3,45,1\n"),
        2,
        &["line 2"],
    );
}

/// eval states how far to trust V, GDI and SUR (absolute and relative, in the table and the JSON),
/// flags an under-resolved design by the thresholds given, and refuses bad thresholds.
#[test]
fn eval_reports_error_estimates_and_the_under_resolved_flag() {
    let v = json_of(&["eval", "--backend", "cpu", "--json"]);
    let e = &v["errors"];
    for key in ["volume", "volume_rel", "gdi", "gdi_rel", "sur", "sur_rel"] {
        assert!(num(e, key) > 0.0 && num(e, key).is_finite(), "{key}: {e}");
    }
    approx::assert_relative_eq!(
        num(e, "volume_rel"),
        num(e, "volume") / num(&v, "volume"),
        max_relative = 1e-12
    );
    assert_eq!(v["under_resolved"], Value::Bool(false));
    let flagged = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--json",
        "--min-voxels",
        "1000000000",
    ]);
    assert_eq!(flagged["under_resolved"], Value::Bool(true));
    let flagged = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--json",
        "--max-rel-error",
        "0.001",
    ]);
    assert_eq!(flagged["under_resolved"], Value::Bool(true));
    let text = stdout_of(&["eval", "--backend", "cpu"]);
    assert!(text.contains("V = 30.588361 ± "), "{text}");
    assert!(text.contains(" units³ ("), "{text}");
    // Seen when tried as a new user: a design in mm printed V and V* as bare numbers beside
    // regions in litres.
    let mm = stdout_of(&["eval", "linear-delta", "--backend", "cpu"]);
    assert!(
        mm.contains("V = 3201062.278606 ± 2.86e4 mm³ (0.89 %), 3.201 L"),
        "{mm}"
    );
    assert!(mm.contains(" mm\n") && mm.contains("V*"), "{mm}");
    assert!(!text.contains("UNDER-RESOLVED"), "{text}");
    assert!(
        stdout_of(&["eval", "--backend", "cpu", "--min-voxels", "1000000000"])
            .contains("UNDER-RESOLVED")
    );
    for bad in ["0", "-0.1", "1.5", "nan", "x"] {
        let err = input_error(&["eval", "--max-rel-error", bad]);
        assert!(
            err.contains("max-rel-error") || err.contains("max_rel_error"),
            "{err}"
        );
    }
}

/// Seen when tried as a new user: `eval paper-max-volume --stroke 4` doubled a, b and l too
/// (the preset's lengths are multiples of the stroke), without a word. A notice names them;
/// lengths given as flags are kept, and an absolute design gives none.
#[test]
fn changing_the_stroke_of_a_ratio_design_says_what_scales() {
    let stderr = |args: &[&str]| String::from_utf8(run_ok(dexmap().args(args)).stderr).unwrap();
    let base = ["eval", "--backend", "cpu", "--res", "16"];
    let err = stderr(&[&base[..], &["paper-max-volume", "--stroke", "4"]].concat());
    assert!(
        err.contains("a, b, l of this design are given as multiples of stroke"),
        "{err}"
    );
    let err = stderr(
        &[
            &base[..],
            &["paper-max-volume", "--stroke", "4", "--a", "3"],
        ]
        .concat(),
    );
    assert!(err.contains("b, l of this design are"), "{err}");
    assert!(
        !stderr(&[&base[..], &["linear-delta", "--stroke", "400"]].concat()).contains("multiples")
    );
    assert!(
        stderr(&[&["-q"][..], &base, &["paper-max-volume", "--stroke", "4"]].concat()).is_empty()
    );
}

/// `eval --tol` picks the resolution: it doubles --res until V and GDI are known to the
/// tolerance, and stops at --max-res.
#[test]
fn eval_tol_picks_the_resolution() {
    let v = json_of(&["eval", "--backend", "cpu", "--json", "--tol", "0.005"]);
    assert_eq!(num(&v, "resolution"), 128.0);
    assert!(num(&v["errors"], "volume_rel") <= 0.005 && num(&v["errors"], "gdi_rel") <= 0.005);
    let capped = json_of(&[
        "eval",
        "--backend",
        "cpu",
        "--json",
        "--tol",
        "0.0001",
        "--max-res",
        "96",
    ]);
    assert_eq!(num(&capped, "resolution"), 96.0);
    for bad in ["0", "2", "x"] {
        let err = input_error(&["eval", "--tol", bad]);
        assert!(err.contains("tol"), "{err}");
    }
    // Seen when tried as a new user: a tolerance that --max-res stops short of was not said to
    // be missed (the rotary delta at res 256: V ± 0.73 % for --tol 0.005), and a --max-res
    // below --res was taken, refining nothing.
    assert_eq!(v["tol"]["reached"], Value::Bool(true));
    assert_eq!(capped["tol"]["reached"], Value::Bool(false));
    assert_eq!(num(&capped["tol"], "max_res"), 96.0);
    let missed = run_ok(dexmap().args([
        "eval",
        "--backend",
        "cpu",
        "--tol",
        "0.0001",
        "--max-res",
        "96",
    ]));
    let stderr = String::from_utf8_lossy(&missed.stderr);
    assert!(
        stderr.contains("--tol 0.0001 not reached by --max-res 96"),
        "{stderr}"
    );
    let stdout = String::from_utf8_lossy(&missed.stdout);
    assert!(
        stdout.contains("NOT reached by --max-res at res 96"),
        "{stdout}"
    );
    let err = input_error(&["eval", "--tol", "0.01", "--max-res", "32"]);
    assert!(err.contains("--max-res 32 is below --res 64"), "{err}");
    let err = input_error(&["sweep", "--res", "32", "--tol", "0.01", "--max-res", "16"]);
    assert!(err.contains("--max-res 16 is below --res 32"), "{err}");
}

/// One mapping of errors to exit codes, wrapped or not: usage and bad input 2, I/O and runtime
/// 1, interrupted 130, a closed standard output 0 (the binary's cases are in robustness.rs).
#[test]
fn exit_codes_follow_one_table() {
    use dexmap::cli::{exit_code, ClosedOutput, InputError};
    use dexmap::gpu::GpuError;
    use dexmap::output::io::LockError;
    use dexmap::output::render::RenderError;
    use dexmap::sweep::SweepError;
    let io = || std::io::Error::other("x");
    let bad_setting = || GpuError::BadSetting {
        name: "DEXMAP_GPU_TIMEOUT",
        value: "abc".into(),
        range: "a number",
    };
    let cases: Vec<(anyhow::Error, u8)> = vec![
        (InputError("x".into()).into(), 2),
        (
            dexmap::design::DesignInput::load("no-such-preset")
                .unwrap_err()
                .into(),
            2,
        ),
        (SweepError::Mismatch("x".into()).into(), 2),
        (
            SweepError::Csv {
                path: "p".into(),
                message: "m".into(),
            }
            .into(),
            2,
        ),
        (
            SweepError::Input {
                path: "sweep.json".into(),
                cause: io(),
            }
            .into(),
            2,
        ),
        (bad_setting().into(), 2),
        (SweepError::Gpu(bad_setting()).into(), 2),
        (RenderError::Gpu(bad_setting()).into(), 2),
        (
            SweepError::Io {
                path: "p".into(),
                cause: io(),
            }
            .into(),
            1,
        ),
        (SweepError::Gpu(GpuError::Timeout(1.0)).into(), 1),
        (RenderError::Draw("x".into()).into(), 1),
        (RenderError::Empty("x".into()).into(), 2),
        (anyhow::anyhow!("anything else"), 1),
        // An output that is no folder or no regular file: input; a lock that is a link: I/O.
        (LockError::Unfit("x".into()).into(), 2),
        (SweepError::Lock(LockError::Unfit("x".into())).into(), 2),
        (RenderError::Lock(LockError::Unfit("x".into())).into(), 2),
        (
            SweepError::Lock(LockError::Unsafe {
                lock: "l".into(),
                kind: "a symbolic link",
            })
            .into(),
            1,
        ),
        (
            RenderError::Lock(LockError::Unsafe {
                lock: "l".into(),
                kind: "a folder",
            })
            .into(),
            1,
        ),
        (SweepError::Interrupted { done: 1, total: 2 }.into(), 130),
        (SweepError::InterruptedRefine { designs: 2 }.into(), 130),
        (SweepError::InterruptedConfirm.into(), 130),
        (ClosedOutput.into(), 0),
    ];
    for (e, code) in &cases {
        assert_eq!(exit_code(e), *code, "{e}");
    }
}

/// Regression: the text table of an empty workspace printed GDI, max|p_z|, V*, SUR and the
/// mixed index as 0 and a 0 × 0 × 0 grid, where the JSON has null and the CSV an empty cell.
#[test]
fn eval_text_of_an_empty_workspace_says_none_not_zero() {
    let text = stdout_of(&[
        "eval",
        "--a",
        "1",
        "--b",
        "2",
        "--l",
        "0.5",
        "--alpha",
        "60",
        "--stroke",
        "2",
        "--backend",
        "cpu",
    ]);
    for key in ["GDI", "max|p_z|", "V*", "SUR", "mixed"] {
        let line = text
            .lines()
            .find(|l| l.starts_with(&format!("{key:<12} ")))
            .unwrap_or_else(|| panic!("no {key} line in\n{text}"));
        assert!(line.contains("none: no feasible voxel"), "{line}");
        assert!(!line.contains("0.000000"), "{line}");
    }
    assert!(text.contains("grid         none: the workspace is empty for certain"));
    // A design with a workspace keeps its numbers.
    let text = stdout_of(&[
        "eval",
        "paper-max-volume",
        "--res",
        "24",
        "--backend",
        "cpu",
    ]);
    assert!(
        text.lines().any(|l| l.starts_with("GDI          0.")),
        "{text}"
    );
}

/// Seen: `bench` of a design that cannot be assembled timed nothing ("0 voxels ... 0.000e0
/// voxels/s") and exited 0; it is refused as bad input, saying why.
#[test]
fn bench_of_an_empty_workspace_is_refused() {
    exits(
        dexmap()
            .args(["bench", "--backend", "cpu", "--runs", "1"])
            .args([
                "--a", "10", "--b", "1", "--l", "2", "--alpha", "60", "--stroke", "1",
            ]),
        2,
        &["cannot be assembled", "no voxels to time"],
    );
}

/// Seen in the text reports: "voxels of 0.00000" and a box of zeros for a design a micrometre
/// wide, "-0.000000000" in an FK solution, a tolerance of 1e-300 written out in 300 digits, and
/// "± 0.00e0 (0.00 %)" after the V of an empty workspace (whose JSON error is null).
#[test]
fn text_reports_show_every_number_readably() {
    let tiny = stdout_of(&[
        "eval",
        "--backend",
        "cpu",
        "--a",
        "1e-6",
        "--b",
        "0",
        "--l",
        "1e-6",
        "--alpha",
        "75",
        "--stroke",
        "1e-6",
    ]);
    let grid = tiny.lines().find(|l| l.starts_with("grid")).unwrap();
    assert!(!grid.contains("of 0.00000 "), "{grid}");
    assert!(grid.contains("voxels of 0.0000000266"), "{grid}");
    assert!(
        !grid.contains("[-0.0000,") && !grid.contains(" -0.0000,"),
        "{grid}"
    );
    let fk = stdout_of(&["fk", "paper-max-volume", "--d", "5,5,5"]);
    assert!(
        fk.contains("p            [0.000000000, 0.000000000, -12.79"),
        "{fk}"
    );
    assert!(!fk.contains("-0.000000000"), "{fk}");
    let tol = stdout_of(&[
        "eval",
        "paper-max-volume",
        "--backend",
        "cpu",
        "--res",
        "8",
        "--max-res",
        "8",
        "--tol",
        "1e-300",
    ]);
    assert!(tol.contains("tol          1e-300 NOT reached"), "{tol}");
    let empty = stdout_of(&[
        "eval",
        "--backend",
        "cpu",
        "--a",
        "10",
        "--b",
        "1",
        "--l",
        "2",
        "--alpha",
        "60",
        "--stroke",
        "1",
    ]);
    let volume = empty.lines().find(|l| l.starts_with("volume")).unwrap();
    assert!(!volume.contains('%') && !volume.contains('±'), "{volume}");
}

/// Seen: `eval --designs` named a bad CSV row by its count plus one, not its line: "line 3" for
/// a row on line 5 after two blank lines, and for one after a quoted cell of two lines.
#[test]
fn a_bad_csv_row_is_named_by_its_own_line() {
    let dir = tempfile::tempdir().unwrap();
    let head = "name,a,b,l,alpha,stroke,ratios\n";
    for (body, line) in [
        ("x,3,2,4,75,2,true\n\n\ny,3,2,4,275,2,true\n", 5),
        ("\"x\ny\",3,2,4,75,2,true\nz,3,2,4,275,2,true\n", 4),
        ("x,3,2,4,75,2,true\r\n\r\nz,3,2,4,275,2,true\r\n", 4),
        ("x,3,2,4,275,2,true\n", 2),
    ] {
        let file = dir.path().join("d.csv");
        std::fs::write(&file, format!("{head}{body}")).unwrap();
        let err = input_error(&[
            "eval",
            "--backend",
            "cpu",
            "--designs",
            file.to_str().unwrap(),
        ]);
        assert!(
            err.contains(&format!("d.csv line {line})")),
            "{body:?}: {err}"
        );
    }
}
