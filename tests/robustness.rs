//! Nothing lost, nothing silently wrong: regression tests for what a hostile new user found. Each
//! test is named for what it guards.

use std::path::Path;

mod common;
use common::cli::{assert_exit, assert_ok, dexmap};
use common::Rng;

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    dexmap().current_dir(dir).args(args).output().unwrap()
}

fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `export --out mydata.csv --format vti` replaced a CSV without a word; now an existing file
/// needs `--force`.
#[test]
fn export_never_replaces_a_file_without_force() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("mydata.csv"), "precious\n").unwrap();
    let args = [
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--format",
        "vti",
        "--res",
        "16",
        "--out",
        "mydata.csv",
    ];
    let out = run_in(dir.path(), &args);
    assert_exit(&out, 2, &["--force"]);
    assert_eq!(
        std::fs::read_to_string(dir.path().join("mydata.csv")).unwrap(),
        "precious\n"
    );
    let mut forced = args.to_vec();
    forced.push("--force");
    assert_ok(&run_in(dir.path(), &forced));
}

/// `render` replaced existing pictures silently.
#[test]
fn render_never_replaces_pictures_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let args = [
        "render",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--px",
        "32",
        "--slices",
        "1",
        "--outline",
        "none",
        "--out",
        "pics",
    ];
    assert_ok(&run_in(dir.path(), &args));
    let again = run_in(dir.path(), &args);
    assert_exit(&again, 2, &["--force"]);
    let mut forced = args.to_vec();
    forced.push("--force");
    assert_ok(&run_in(dir.path(), &forced));
}

/// `sweep` replaced summary.json, sweep.json and the plots of a folder whose results.csv was gone.
#[test]
fn sweep_never_replaces_a_summary_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("s");
    std::fs::create_dir(&out).unwrap();
    std::fs::write(out.join("summary.json"), "{}").unwrap();
    let o = dexmap()
        .args(["sweep", "--backend", "cpu", "--res", "8", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    assert_exit(&o, 2, &["summary.json", "--force"]);
    assert_eq!(
        std::fs::read_to_string(out.join("summary.json")).unwrap(),
        "{}"
    );
}

/// A design's `name` became a file name: `../escape/evil` wrote outside the folder and an empty
/// name wrote a hidden `.ply`.
#[test]
fn design_names_never_leave_the_folder_or_hide() {
    let dir = tempfile::tempdir().unwrap();
    let work = dir.path().join("work");
    std::fs::create_dir(&work).unwrap();
    for (name, expected) in [
        ("../escape/evil", "_escape_evil.ply"),
        ("", "design.ply"),
        ("/abs/x", "_abs_x.ply"),
    ] {
        let file = work.join("d.toml");
        std::fs::write(
            &file,
            format!("name = \"{name}\"\na = 6\nb = 4\nl = 8\nalpha = 75\nstroke = 2\n"),
        )
        .unwrap();
        let out = run_in(
            &work,
            &[
                "export",
                "d.toml",
                "--backend",
                "cpu",
                "--format",
                "ply",
                "--res",
                "16",
            ],
        );
        assert!(out.status.success(), "{name:?}: {}", stderr(&out));
        assert!(work.join(expected).exists(), "{name:?}: no {expected}");
    }
    assert!(
        !dir.path().join("escape").exists(),
        "a file was written outside the folder"
    );
    assert!(!work.join(".ply").exists());
}

/// On a full disk (here a file-size limit, 4 KiB, under the compressed file's 12 KB) a failed
/// write left `x.vti.tmp` behind and named the temporary in its error; now the temporary goes and
/// the message names the user's file.
#[test]
fn a_full_disk_leaves_no_temporary_and_names_the_file() {
    let dir = tempfile::tempdir().unwrap();
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    // SIGXFSZ ignored, so that the write fails with EFBIG instead of killing the process.
    let script = format!(
        "trap '' XFSZ; ulimit -f 4; exec '{}' export paper-max-volume --backend cpu --format vti --res 32 --out x.vti",
        bin.display()
    );
    let out = std::process::Command::new("bash")
        .current_dir(dir.path())
        .args(["-c", &script])
        .env_remove("CI")
        .output()
        .unwrap();
    let err = stderr(&out);
    assert!(!out.status.success(), "{err}");
    assert!(err.contains("x.vti") && !err.contains(".tmp"), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| !n.starts_with(".dexmap"))
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
}

const GRID: &str = "a = [2.0, 3.0]\nb = [0.5, 1.0]\nl = [3.0, 4.0]\nalpha = [45, 75]\nres = 12\n";

fn sweep_into(dir: &Path, grid: &Path, name: &str, extra: &[&str]) -> std::process::Output {
    dexmap()
        .arg("sweep")
        .arg(grid)
        .args(["--backend", "cpu", "--out"])
        .arg(dir.join(name))
        .args(extra)
        .output()
        .unwrap()
}

/// `merge s1 s2 s4` (shard 3 of 4 missing) exited 0 with 3/4 of the designs; shards of /3 and /4
/// mixed, a shard cut short and an unfinished shard were taken too. Now each is refused, naming
/// the shard, and `--allow-partial` merges what is there, marked partial.
#[test]
fn merge_refuses_missing_mixed_short_and_unfinished_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("g.toml");
    std::fs::write(&grid, GRID).unwrap();
    for k in 1..=4 {
        assert_ok(&sweep_into(
            d,
            &grid,
            &format!("s{k}"),
            &["--shard", &format!("{k}/4")],
        ));
    }
    assert_ok(&sweep_into(d, &grid, "t1", &["--shard", "1/3"]));
    let merge = |dirs: &[&str], out: &str, extra: &[&str]| {
        dexmap()
            .arg("merge")
            .args(dirs.iter().map(|n| d.join(n)))
            .arg("--out")
            .arg(d.join(out))
            .args(extra)
            .output()
            .unwrap()
    };
    let missing = merge(&["s1", "s2", "s4"], "m1", &[]);
    assert_exit(&missing, 2, &["shard 3/4 is missing"]);
    let mixed = merge(&["s1", "s2", "t1"], "m2", &[]);
    assert_exit(&mixed, 2, &["different splits"]);
    let twice = merge(&["s1", "s1", "s2", "s3", "s4"], "m3", &[]);
    assert!(stderr(&twice).contains("given twice"), "{}", stderr(&twice));
    // A finished shard whose file lost its last rows.
    let results = d.join("s2").join("results.csv");
    let text = std::fs::read_to_string(&results).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    std::fs::write(&results, lines[..lines.len() - 1].join("\n") + "\n").unwrap();
    let short = merge(&["s1", "s2", "s3", "s4"], "m4", &[]);
    assert_exit(&short, 2, &["finished with"]);
    assert!(
        !d.join("m4").join("results.csv").exists(),
        "a refused merge left results"
    );
    std::fs::write(&results, &text).unwrap();
    // An unfinished shard (its sweep.json says so, as an interrupted run leaves it).
    let meta = d.join("s3").join("sweep.json");
    let m = std::fs::read_to_string(&meta).unwrap();
    std::fs::write(
        &meta,
        m.replace("\"finished\": true", "\"finished\": false"),
    )
    .unwrap();
    let unfinished = merge(&["s1", "s2", "s3", "s4"], "m5", &[]);
    assert!(
        stderr(&unfinished).contains("shard 3/4") && stderr(&unfinished).contains("unfinished"),
        "{}",
        stderr(&unfinished)
    );
    std::fs::write(&meta, m).unwrap();
    // All four, complete: fine. Three with --allow-partial: fine, and marked partial.
    assert_ok(&merge(&["s1", "s2", "s3", "s4"], "ok", &[]));
    let partial = merge(&["s1", "s2", "s4"], "part", &["--allow-partial"]);
    assert_ok(&partial);
    let summary = std::fs::read_to_string(d.join("part").join("summary.json")).unwrap();
    assert!(summary.contains("\"partial\": true"), "{summary}");
}

/// On `--resume`, a duplicated row gave 1569 designs, a NaN cell shrank the Pareto front, a
/// deleted row was re-added out of order and a change of backend mixed f32 and f64 rows. Each is
/// now refused with the line named; only a torn last line is repaired.
#[test]
fn resume_checks_the_rows_it_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("g.toml");
    std::fs::write(&grid, GRID).unwrap();
    assert_ok(&sweep_into(d, &grid, "base", &[]));
    let text = std::fs::read_to_string(d.join("base").join("results.csv")).unwrap();
    let lines: Vec<String> = text.lines().map(str::to_string).collect();
    let head = &lines[0];
    let gdi = head.split(',').position(|h| h == "gdi").unwrap();
    // The header has no quoted cells, so its commas count columns.
    let backend = head.split(',').position(|h| h == "backend").unwrap();
    let edit = |f: &dyn Fn(&mut Vec<String>)| {
        let mut l = lines.clone();
        f(&mut l);
        l.join("\n") + "\n"
    };
    // Through the csv crate: the backend column holds commas and is quoted.
    let set_cell = |line: &str, col: usize, value: &str| {
        let mut rdr = csv::ReaderBuilder::new()
            .has_headers(false)
            .from_reader(line.as_bytes());
        let mut cells: Vec<String> = rdr
            .records()
            .next()
            .unwrap()
            .unwrap()
            .iter()
            .map(str::to_string)
            .collect();
        cells[col] = value.to_string();
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(&cells).unwrap();
        String::from_utf8(w.into_inner().unwrap())
            .unwrap()
            .trim_end()
            .to_string()
    };
    let cases: Vec<(&str, String, &str)> = vec![
        (
            "duplicate",
            edit(&|l| {
                let r = l[3].clone();
                l.insert(3, r);
            }),
            "holds 17 rows but the sweep has 16",
        ),
        (
            "nan",
            edit(&|l| l[4] = set_cell(&l[4], gdi, "NaN")),
            "invalid number",
        ),
        (
            "deleted",
            edit(&|l| {
                l.remove(2);
            }),
            "missing, repeated or out of order",
        ),
        (
            "backend",
            edit(&|l| l[2] = set_cell(&l[2], backend, "gpu: some card (Vulkan)")),
            "--mixed-backends",
        ),
    ];
    let meta = std::fs::read_to_string(d.join("base").join("sweep.json")).unwrap();
    for (name, csv, what) in cases {
        let folder = d.join(name);
        std::fs::create_dir(&folder).unwrap();
        std::fs::write(folder.join("results.csv"), csv).unwrap();
        std::fs::write(folder.join("sweep.json"), &meta).unwrap();
        let out = sweep_into(d, &grid, name, &["--resume"]);
        assert_eq!(out.status.code(), Some(2), "{name}: {}", stderr(&out));
        assert!(stderr(&out).contains(what), "{name}: {}", stderr(&out));
    }
    // The backend change is taken when asked for.
    assert_ok(&sweep_into(
        d,
        &grid,
        "backend",
        &["--resume", "--mixed-backends"],
    ));
    // An empty results.csv says so.
    let empty = d.join("empty");
    std::fs::create_dir(&empty).unwrap();
    std::fs::write(empty.join("results.csv"), "").unwrap();
    std::fs::write(empty.join("sweep.json"), &meta).unwrap();
    let out = sweep_into(d, &grid, "empty", &["--resume"]);
    assert!(stderr(&out).contains("is empty"), "{}", stderr(&out));
}

/// SUR reached 3.3 (max|p_z| small makes V* vanish) and such designs won the w_d = 0 optimum.
/// They are flagged in the row and left out of the optima and the Pareto front by default, the
/// summary says how many, and `--keep-sur-above-1` puts them back.
#[test]
fn sur_above_one_is_flagged_and_left_out_of_the_optima() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("g.toml");
    // a/Δd = 0.5, b = 0, l/Δd = 4, α = 90° has SUR ≈ 3.3; the others are ordinary.
    std::fs::write(
        &grid,
        "a = [0.5, 3.0]\nb = [0.0, 1.0]\nl = [4.0]\nalpha = [60, 90]\nfilters = []\nres = 24\n",
    )
    .unwrap();
    let out = sweep_into(d, &grid, "ex", &[]);
    assert_ok(&out);
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("SUR > 1"), "{text}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(d.join("ex").join("summary.json")).unwrap())
            .unwrap();
    assert!(summary["sur_above_one"].as_u64().unwrap() >= 1, "{summary}");
    for o in summary["optima"].as_array().unwrap() {
        assert!(o["design"]["sur"].as_f64().unwrap() <= 1.0, "{o}");
        assert_eq!(o["design"]["sur_above_one"], false);
    }
    for c in summary["pareto_front"].as_array().unwrap() {
        assert!(c["sur"].as_f64().unwrap() <= 1.0);
    }
    let rows = std::fs::read_to_string(d.join("ex").join("results.csv")).unwrap();
    assert!(rows.lines().next().unwrap().contains("sur_above_one"));
    let kept = sweep_into(d, &grid, "keep", &["--keep-sur-above-1"]);
    assert_ok(&kept);
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(d.join("keep").join("summary.json")).unwrap(),
    )
    .unwrap();
    assert!(
        summary["optima"][0]["design"]["sur"].as_f64().unwrap() > 1.0,
        "{summary}"
    );
}

/// Messages that confused: each now names what is wrong (and exits 2).
#[test]
fn unclear_errors_now_say_what_is_wrong() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let file = |name: &str, text: &str| {
        let p = d.join(name);
        std::fs::write(&p, text).unwrap();
        p.display().to_string()
    };
    let design_without_l = file("d.toml", "a = 6\nb = 4\nalpha = 75\nstroke = 2\n");
    let empty_wd = file("g1.toml", "wd = []\n");
    let range_by = file("g2.toml", "a = { from = 1, to = 3, by = 2 }\n");
    let nan_filter = file("g3.toml", "filters = [\"a < nan\"]\n");
    let out_dir = d.join("o").display().to_string();
    let cases: Vec<(Vec<&str>, &str, &str)> = vec![
        (vec!["eval", "--a", "NaN"], "a = NaN", "missing stroke"),
        (
            vec![
                "eval", "--a", "1e300", "--b", "1", "--l", "2", "--alpha", "45", "--stroke", "1",
            ],
            "a = 1e300",
            "000000000000",
        ),
        (
            vec!["eval", &design_without_l],
            "has no `l`",
            "give a preset",
        ),
        (
            vec!["sweep", &empty_wd, "--out", &out_dir],
            "is empty",
            "must be in [0, 1]",
        ),
        (
            vec!["sweep", &range_by, "--out", &out_dir],
            "exactly the keys from, to and step",
            "\u{0}",
        ),
        (
            vec!["sweep", &nan_filter, "--out", &out_dir],
            "not a finite number",
            "\u{0}",
        ),
        (
            vec![
                "export",
                "paper-max-sur",
                "--format",
                "vti",
                "--all",
                "--out",
                "q.vti",
            ],
            "--all applies to --format ply",
            "\u{0}",
        ),
    ];
    for (args, says, not) in cases {
        let out = run_in(d, &args);
        let err = stderr(&out);
        assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
        assert!(err.contains(says), "{args:?}: {err}");
        assert!(!err.contains(not), "{args:?}: {err}");
    }
    // A system error is said once, not twice ("Not a directory (os error 20): Not a ...").
    // A file as the folder is named as such (no system error at all).
    let out = run_in(d, &["sweep", "--out", "/etc/passwd", "--backend", "cpu"]);
    assert_exit(&out, 2, &["--out /etc/passwd is a file, not a folder"]);
    let out = run_in(
        d,
        &["sweep", "--out", "/etc/passwd/sub", "--backend", "cpu"],
    );
    let err = stderr(&out);
    assert!(
        err.contains("/etc/passwd/sub: Not a directory") && err.matches("os error").count() == 1,
        "{err}"
    );
    let bad_backend = dexmap()
        .env("WGPU_BACKEND", "nonsense")
        .args(["eval", "--backend", "gpu"])
        .output()
        .unwrap();
    let err = assert_exit(&bad_backend, 2, &["WGPU_BACKEND"]);
    assert!(!err.contains("mesa"), "{err}");
}

/// No input panics: random design files, grid files and flag values give exit 0 or 2, never a
/// panic (101), and no NaN in what they print or write.
#[test]
fn random_inputs_never_panic_or_print_nan() {
    let mut rng = Rng(1234);
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let numbers = [
        "2", "0.5", "-1", "0", "1e300", "1e-300", "nan", "inf", "-inf", "90", "180", "4", "\"x\"",
        "true", "[1, 2]",
    ];
    let flag_values = [
        "2", "0.5", "-1", "0", "1e300", "nan", "abc", "", "45", "-180",
    ];
    let keys = [
        "a",
        "b",
        "l",
        "alpha",
        "theta",
        "stroke",
        "cone",
        "min_inv_cond",
    ];
    let (mut evals_ok, mut sweeps_ok) = (0, 0);
    for case in 0..60 {
        // A design file with random keys and values, and maybe a requirement.
        let mut text = String::new();
        // A valid design with some of its values replaced, dropped or left as they are.
        let base = ["6", "4", "8", "75", "0", "2", "20", "0.1"];
        for (k, good) in keys.iter().zip(base) {
            match rng.next_u64() % 6 {
                0 => text.push_str(&format!("{k} = {}\n", rng.pick(&numbers))),
                1 => {}
                _ => text.push_str(&format!("{k} = {good}\n")),
            }
        }
        if rng.one_in(3) {
            text.push_str(&format!(
                "require = \"{}\"\n",
                rng.pick(&[
                    "cylinder=1,1",
                    "box=0,1",
                    "cylinder=nan,1",
                    "sphere=1,1",
                    "box=1e300,1"
                ])
            ));
        }
        if rng.one_in(2) {
            text.push_str("ratios = true\n");
        }
        let file = d.join(format!("d{case}.toml"));
        std::fs::write(&file, &text).unwrap();
        let mut args: Vec<String> = vec![
            "eval".into(),
            file.display().to_string(),
            "--backend".into(),
            "cpu".into(),
            "--res".into(),
            "12".into(),
            "--json".into(),
        ];
        for flag in [
            "--a",
            "--b",
            "--l",
            "--alpha",
            "--stroke",
            "--cone",
            "--min-inv-cond",
            "--region-height",
        ] {
            if rng.one_in(5) {
                args.push(flag.into());
                args.push(rng.pick(&flag_values).into());
            }
        }
        let out = dexmap()
            .args(&args)
            .timeout(std::time::Duration::from_secs(60))
            .output()
            .unwrap();
        let code = out.status.code();
        assert!(
            code == Some(0) || code == Some(2),
            "{text}\n{args:?}: {code:?} {}",
            stderr(&out)
        );
        let stdout = String::from_utf8_lossy(&out.stdout);
        assert!(!stdout.contains("NaN"), "{text}\n{args:?}: {stdout}");
        // `null` only for a metric the design lacks (an empty workspace's GDI, a region that
        // holds no voxel's place), never for a number that went wrong.
        if let Ok(v) = serde_json::from_str::<serde_json::Value>(&stdout) {
            let empty = v["feasible_voxels"] == 0;
            for path in nulls(&v, "") {
                let key = path.rsplit('/').next().unwrap();
                let region = ["z_lo", "z_hi", "mean_inv_cond", "min_inv_cond"].contains(&key);
                assert!(
                    region || (empty && !path.starts_with("/regions")),
                    "{text}\n{args:?}: {path} is null in {stdout}"
                );
            }
        }
        evals_ok += usize::from(code == Some(0));
    }
    let axes = [
        "[2.0, 3.0]",
        "2",
        "{ from = 1, to = 2, step = 0.5 }",
        "{ from = 1, to = 0, step = 1 }",
        "{ from = 0, to = 1, step = 0 }",
        "[]",
        "nan",
        "\"a\"",
        "[1e300]",
        "{ from = 1, to = 2, step = 1, by = 3 }",
    ];
    for case in 0..30 {
        let mut text = String::from("res = 8\n");
        for k in ["a", "b", "l", "alpha", "cone"] {
            if rng.one_in(3) {
                text.push_str(&format!("{k} = {}\n", rng.pick(&axes)));
            }
        }
        if rng.one_in(3) {
            text.push_str(&format!(
                "filters = [\"{}\"]\n",
                rng.pick(&["b < a", "a <", "l >= nan", "x < 1", "a == a"])
            ));
        }
        if rng.one_in(3) {
            text.push_str(&format!(
                "wd = {}\n",
                rng.pick(&["[]", "[0.5]", "[2]", "[nan]"])
            ));
        }
        // Keep a random grid small: at most two values of the variables not given.
        text.push_str("theta = 0\nstroke = 2\n");
        let file = d.join(format!("g{case}.toml"));
        std::fs::write(&file, &text).unwrap();
        let out_dir = d.join(format!("out{case}"));
        let out = dexmap()
            .arg("sweep")
            .arg(&file)
            .args(["--backend", "cpu", "--shard", "1/50", "--out"])
            .arg(&out_dir)
            .timeout(std::time::Duration::from_secs(120))
            .output()
            .unwrap();
        let code = out.status.code();
        assert!(
            code == Some(0) || code == Some(2),
            "{text}: {code:?} {}",
            stderr(&out)
        );
        if code == Some(0) {
            let csv = std::fs::read_to_string(out_dir.join("results.csv")).unwrap();
            assert!(
                !csv.contains("NaN") && !csv.contains(",inf"),
                "{text}: NaN in results"
            );
            sweeps_ok += 1;
        }
    }
    // The random inputs reach the evaluations too, not only the input checks.
    assert!(
        evals_ok >= 3 && sweeps_ok >= 3,
        "{evals_ok} evals and {sweeps_ok} sweeps ran"
    );
}

/// "holds another sweep" did not say what differs; now it names the setting.
#[test]
fn a_different_sweep_in_the_folder_is_named() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("g.toml");
    std::fs::write(&grid, GRID).unwrap();
    assert_ok(&sweep_into(d, &grid, "s", &[]));
    let out = sweep_into(d, &grid, "s", &["--resume", "--res", "16"]);
    assert_exit(&out, 2, &["resolution 12 vs 16"]);
}

/// Interrupting `--refine` said "interrupted after 1568 of 1568 designs"; now it says the grid is
/// done and what `--resume --refine` does.
#[test]
fn an_interrupted_refine_says_the_grid_is_done() {
    use dexmap::backend::Backend;
    use dexmap::sweep::{self, grid::SweepGrid, RowSpec, SweepOptions};
    let _only = IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let opts = SweepOptions {
        grid: SweepGrid::from_toml(GRID, "g.toml").unwrap(),
        out: dir.path().to_path_buf(),
        resolution: 12,
        rows: RowSpec {
            weights: vec![0.0, 1.0],
            ..RowSpec::default()
        },
        resume: false,
        force: false,
        shard: None,
        batch: 64,
        share_classes: true,
        refine: false,
        tol: None,
        max_res: 256,
        mixed_backends: false,
        adaptive_batches: false,
        keep_sur_above_one: false,
        // At res 12 every design is under-resolved; this test is about the interruption.
        keep_under_resolved: true,
        plot_format: Default::default(),
        stop_after: None,
    };
    let report = sweep::run(&Backend::Cpu, &opts).unwrap();
    // The other in-process sweeps wait for IN_PROCESS, so the flag reaches only this search.
    sweep::INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    let err =
        sweep::refine::refine_optima(&Backend::Cpu, &opts.grid, &report.summary, 12, &opts.rows);
    sweep::INTERRUPTED.store(false, std::sync::atomic::Ordering::SeqCst);
    let text = err.unwrap_err().to_string();
    assert!(
        text.contains("during --refine") && text.contains("all 16 designs are done"),
        "{text}"
    );
}

/// Review findings: extra rows after a complete shard were never checked on resume (and could
/// wrap the count of designs left); a grid value with 17 significant digits did not read back
/// from sweep.json exactly, so `--resume` said the grid differed.
#[test]
fn resume_refuses_extra_rows_and_reads_full_precision_grids() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let grid = d.join("g.toml");
    std::fs::write(&grid, format!("{GRID}theta = [0.9452706955539223]\n")).unwrap();
    assert_ok(&sweep_into(d, &grid, "s", &[]));
    let again = sweep_into(d, &grid, "s", &["--resume"]);
    assert_ok(&again);
    let results = d.join("s").join("results.csv");
    let text = std::fs::read_to_string(&results).unwrap();
    let last = text.lines().last().unwrap().to_string();
    std::fs::write(&results, format!("{text}{last}\n")).unwrap();
    let out = sweep_into(d, &grid, "s", &["--resume"]);
    assert_exit(&out, 2, &["rows but the sweep has"]);
}

/// The command lines that write into the folder `out` (relative to `dir`), the cheapest that
/// reach the folder's lock and writes: sweep, render, export and merge (of shards s1, s2 made by
/// [`two_shards`]).
fn writers(out: &str) -> Vec<Vec<String>> {
    let cpu = ["--backend", "cpu", "-q"];
    let with =
        |args: &[&str]| -> Vec<String> { args.iter().chain(&cpu).map(|s| s.to_string()).collect() };
    vec![
        with(&["sweep", "g.toml", "--res", "8", "--out", out]),
        with(&[
            "render",
            "paper-max-sur",
            "--res",
            "8",
            "--px",
            "16",
            "--slices",
            "1",
            "--out",
            out,
        ]),
        with(&[
            "export",
            "paper-max-sur",
            "--res",
            "8",
            "--out",
            &format!("{out}/x.ply"),
        ]),
        with(&["merge", "s1", "s2", "--out", out]),
    ]
}

fn two_shards(d: &Path) {
    std::fs::write(d.join("g.toml"), GRID).unwrap();
    for k in 1..=2 {
        let out = sweep_into(
            d,
            &d.join("g.toml"),
            &format!("s{k}"),
            &["--shard", &format!("{k}/2")],
        );
        assert!(out.status.success(), "{}", stderr(&out));
    }
}

/// A read-only output folder exited 2 when its lock could not be taken but 1 when a write failed,
/// and export's I/O failures exited 2 where sweep's and render's exited 1. Now a folder that
/// cannot be locked or written is an I/O failure, exit 1, in every command that writes.
#[test]
fn io_failures_of_the_output_folder_exit_1_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_shards(d);
    // The lock cannot be taken: its file is a folder (so also where the test runs as root).
    std::fs::create_dir_all(d.join("locked/.dexmap.lock")).unwrap();
    // Nothing can be made: the folder's path runs through a file.
    std::fs::write(d.join("file"), "").unwrap();
    let mut cases = vec!["locked", "file/sub"];
    // A read-only folder, where the test's user cannot write into it (root can).
    let ro = d.join("read-only");
    std::fs::create_dir(&ro).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&ro, std::fs::Permissions::from_mode(0o555)).unwrap();
        if std::fs::write(ro.join("probe"), "").is_err() {
            cases.push("read-only");
        }
    }
    for out in cases {
        for args in writers(out) {
            let o = run_in(d, &args.iter().map(String::as_str).collect::<Vec<_>>());
            let err = stderr(&o);
            assert_eq!(o.status.code(), Some(1), "dexmap {}: {err}", args.join(" "));
            assert!(err.contains(out) && !err.contains("panicked"), "{err}");
        }
    }
}

/// "Another run holds the folder" stays exit 2 (README, "One run per folder") in every command
/// that takes the lock, unlike the I/O failures of the folder.
#[test]
fn a_folder_another_run_holds_exits_2_in_every_command() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_shards(d);
    std::fs::create_dir(d.join("busy")).unwrap();
    // The lock is flock-style: a lock held by this process keeps dexmap out.
    let lock = std::fs::File::create(d.join("busy/.dexmap.lock")).unwrap();
    lock.try_lock().unwrap();
    for args in writers("busy") {
        let o = run_in(d, &args.iter().map(String::as_str).collect::<Vec<_>>());
        let err = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "dexmap {}: {err}", args.join(" "));
        assert!(err.contains("in use by another dexmap run"), "{err}");
    }
}

/// A results folder without its sweep.json exited 2 in `merge` but 1 in `sweep --resume`. It is
/// the user's input, the wrong folder, in both: exit 2, naming the file.
#[test]
fn a_results_folder_without_sweep_json_exits_2_in_merge_and_resume() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_shards(d);
    std::fs::remove_file(d.join("s2/sweep.json")).unwrap();
    let merge = run_in(d, &["merge", "s1", "s2", "--out", "m", "-q"]);
    assert_eq!(merge.status.code(), Some(2), "{}", stderr(&merge));
    assert!(stderr(&merge).contains("sweep.json"), "{}", stderr(&merge));
    let resume = run_in(
        d,
        &[
            "sweep",
            "g.toml",
            "--backend",
            "cpu",
            "-q",
            "--out",
            "s2",
            "--resume",
            "--shard",
            "2/2",
        ],
    );
    assert_eq!(resume.status.code(), Some(2), "{}", stderr(&resume));
    assert!(
        stderr(&resume).contains("sweep.json"),
        "{}",
        stderr(&resume)
    );
}

fn mkfifo(path: &Path) {
    let ok = std::process::Command::new("mkfifo")
        .arg(path)
        .status()
        .unwrap();
    assert!(ok.success(), "mkfifo {}", path.display());
}

fn export_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--format",
        "ply",
        "--res",
        "8",
        "-q",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

/// `export --out /dev/full --force` (as root) replaced the device with a regular file, and the
/// same for a FIFO; `sweep --out /` wrote its files into `/`. Now an existing output that is not
/// a regular file is refused (exit 2, naming it) with or without --force, through a link too,
/// and `/` is refused as an output folder.
#[test]
fn outputs_never_replace_a_fifo_a_device_a_folder_or_fill_the_root() {
    use std::os::unix::fs::FileTypeExt;
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    mkfifo(&d.join("fifo"));
    std::os::unix::fs::symlink("fifo", d.join("link")).unwrap();
    std::fs::create_dir(d.join("folder.ply")).unwrap();
    for (out, kind) in [
        ("fifo", "a FIFO"),
        ("link", "a FIFO"),
        ("folder.ply", "a folder"),
    ] {
        for force in [&[][..], &["--force"][..]] {
            let o = run_in(d, &export_args(out, force));
            assert_exit(&o, 2, &[out, kind, "not a regular file"]);
        }
    }
    assert!(std::fs::metadata(d.join("fifo"))
        .unwrap()
        .file_type()
        .is_fifo());
    assert!(std::fs::symlink_metadata(d.join("link"))
        .unwrap()
        .file_type()
        .is_symlink());
    // A render's picture that is a FIFO is refused too.
    std::fs::create_dir(d.join("pics")).unwrap();
    mkfifo(&d.join("pics/top.png"));
    let o = run_in(
        d,
        &[
            "render",
            "paper-max-sur",
            "--backend",
            "cpu",
            "--px",
            "16",
            "--slices",
            "1",
            "--out",
            "pics",
            "--force",
        ],
    );
    assert_exit(&o, 2, &["top.png", "a FIFO"]);
    // `/` as an output folder: refused before anything is read or written (merge checks its
    // --out first, like sweep and render, which share the check).
    let o = run_in(d, &["merge", "no-such-1", "no-such-2", "--out", "/"]);
    assert_exit(&o, 2, &["root folder"]);
    assert!(dexmap::output::io::unfit_output_folder(Path::new("/")).is_some());
}

/// A `.dexmap.lock` that was a symbolic link was followed: the file it pointed to became a PID.
/// Now a lock that is a link (or a folder) is refused, and the file it points to is untouched.
#[test]
fn a_lock_file_that_is_a_link_is_never_followed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("victim.txt"), "precious\n").unwrap();
    std::fs::create_dir(d.join("lk1")).unwrap();
    std::os::unix::fs::symlink("../victim.txt", d.join("lk1/.dexmap.lock")).unwrap();
    std::fs::write(d.join("g.toml"), GRID).unwrap();
    for args in [
        vec!["sweep", "g.toml", "--backend", "cpu", "-q", "--out", "lk1"],
        vec![
            "render",
            "paper-max-sur",
            "--backend",
            "cpu",
            "--px",
            "16",
            "--slices",
            "1",
            "--out",
            "lk1",
        ],
        export_args("lk1/x.ply", &[]),
    ] {
        let o = run_in(d, &args);
        assert_exit(&o, 1, &["lk1/.dexmap.lock", "symbolic link"]);
    }
    assert_eq!(
        std::fs::read_to_string(d.join("victim.txt")).unwrap(),
        "precious\n"
    );
}

/// `export` left `.dexmap.lock` in the current folder, and two exports to different files of one
/// folder blocked each other. Now an export locks its own file (`<file>.dexmap.lock`, removed
/// after): exports to two files run at once, one file is written by one run at a time, and
/// nothing is left behind.
#[test]
fn export_locks_its_file_not_the_folder_and_leaves_no_lock() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let children: Vec<_> = ["a.ply", "b.ply"]
        .iter()
        .map(|out| {
            std::process::Command::new(assert_cmd::cargo::cargo_bin("dexmap"))
                .current_dir(d)
                .args(export_args(out, &[]))
                .env_remove("CI")
                .stdout(std::process::Stdio::null())
                .stderr(std::process::Stdio::piped())
                .spawn()
                .unwrap()
        })
        .collect();
    for child in children {
        let o = child.wait_with_output().unwrap();
        assert_ok(&o);
    }
    let mut left: Vec<_> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    left.sort();
    assert_eq!(left, ["a.ply", "b.ply"]);
    // The file's lock, held here: that file is refused, another goes on.
    let lock = std::fs::File::create(d.join("a.ply.dexmap.lock")).unwrap();
    lock.try_lock().unwrap();
    let o = run_in(d, &export_args("a.ply", &["--force"]));
    assert_exit(&o, 2, &["a.ply", "in use by another dexmap run"]);
    assert_ok(&run_in(d, &export_args("b.ply", &["--force"])));
}

/// The messages: `--out /proc` said "cannot lock /proc", `--out afile` "File exists (os error
/// 17)", a 300-character name "File name too long", ESC and BEL in a name reached the terminal
/// raw, `--theta-min 95` blamed theta_max, and "this setting differ".
#[test]
fn messages_name_the_output_the_flag_and_escape_control_characters() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID).unwrap();
    if Path::new("/proc/self").exists() {
        let o = run_in(
            d,
            &["sweep", "g.toml", "--backend", "cpu", "--out", "/proc"],
        );
        assert_exit(&o, 1, &["/proc", "not a writable folder"]);
    }
    std::fs::write(d.join("afile"), "").unwrap();
    let o = run_in(
        d,
        &["sweep", "g.toml", "--backend", "cpu", "--out", "afile"],
    );
    assert_exit(&o, 2, &["--out afile is a file, not a folder"]);
    // A long name: the default file name's stem is capped.
    let long = "n".repeat(300);
    std::fs::write(
        d.join("long.toml"),
        format!("name = \"{long}\"\na = 6\nb = 4\nl = 8\nalpha = 75\nstroke = 2\n"),
    )
    .unwrap();
    let o = run_in(
        d,
        &[
            "export",
            "long.toml",
            "--backend",
            "cpu",
            "--format",
            "ply",
            "--res",
            "8",
        ],
    );
    assert_ok(&o);
    assert!(d.join(format!("{}.ply", "n".repeat(100))).exists());
    // Control characters in a name are escaped on stdout and stderr.
    std::fs::write(
        d.join("esc.toml"),
        "name = \"x\\u001b[31mRED\\u0007\"\na = 6\nb = 4\nl = 8\nalpha = 75\nstroke = 2\n",
    )
    .unwrap();
    let o = run_in(d, &["eval", "esc.toml", "--backend", "cpu", "--res", "8"]);
    assert_ok(&o);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("x\\u{1b}[31mRED\\u{7}"), "{out}");
    assert!(!out.contains('\u{1b}') && !out.contains('\u{7}'), "{out}");
    let o = run_in(d, &["eval", "no\u{1b}]0;such\u{7}", "--backend", "cpu"]);
    let err = assert_exit(&o, 2, &["no\\u{1b}]0;such\\u{7}"]);
    assert!(!err.contains('\u{1b}') && !err.contains('\u{7}'), "{err}");
    // The flag the user set is blamed.
    let o = run_in(
        d,
        &[
            "eval",
            "rotary-delta",
            "--theta-min",
            "95",
            "--backend",
            "cpu",
        ],
    );
    assert_exit(&o, 2, &["theta_min = 95 (--theta-min)"]);
    // Grammar.
    let sweep = |extra: &[&str]| {
        let mut args = vec!["sweep", "g.toml", "--backend", "cpu", "-q", "--out", "s"];
        args.extend_from_slice(extra);
        run_in(d, &args)
    };
    assert_ok(&sweep(&[]));
    let o = sweep(&["--resume", "--res", "9"]);
    let err = assert_exit(&o, 2, &["this setting differs"]);
    assert!(!err.contains("setting differ:"), "{err}");
}

/// `eval --res 1024` ran on for 32 s after a SIGINT (as did bench, render, export and merge): now
/// every command stops on the first one, with exit 130 and a last line that says so, leaving
/// neither a temporary nor a lock.
#[test]
fn every_command_stops_on_the_first_sigint() {
    let dir = tempfile::tempdir().unwrap();
    for args in [
        &[
            "eval",
            "paper-max-volume",
            "--backend",
            "cpu",
            "--res",
            "1024",
        ][..],
        &[
            "bench",
            "paper-max-volume",
            "--backend",
            "cpu",
            "--res",
            "512",
            "--runs",
            "20",
        ][..],
    ] {
        let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("dexmap"))
            .current_dir(dir.path())
            .args(args)
            .env_remove("CI")
            .stdout(std::process::Stdio::null())
            .stderr(std::process::Stdio::piped())
            .spawn()
            .unwrap();
        std::thread::sleep(std::time::Duration::from_millis(400));
        let sent = std::process::Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .unwrap();
        assert!(sent.success());
        let start = std::time::Instant::now();
        let status = loop {
            if let Some(s) = child.try_wait().unwrap() {
                break s;
            }
            if start.elapsed().as_secs() > 5 {
                let _ = child.kill();
                panic!("{args:?} still ran 5 s after SIGINT");
            }
            std::thread::sleep(std::time::Duration::from_millis(50));
        };
        let mut err = String::new();
        std::io::Read::read_to_string(&mut child.stderr.take().unwrap(), &mut err).unwrap();
        assert_eq!(status.code(), Some(130), "{args:?}: {err}");
        assert!(err.trim_end().ends_with("interrupted; stopped"), "{err}");
        let left: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert!(left.is_empty(), "{args:?} left {left:?}");
    }
}

/// An endless grid or design file (`/dev/zero`, a FIFO) was read without end (23 GB), and a grid
/// of 4·10¹³ combinations began counting them. Now inputs are read up to a cap and devices
/// refused, naming the cap; a grid beyond 10⁹ combinations is refused at once (exit 2).
#[test]
fn endless_inputs_and_huge_grids_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // Devices are refused without reading them (only opened for their type, never written).
    for args in [
        &["sweep", "/dev/zero", "--backend", "cpu", "--out", "s"][..],
        &["eval", "/dev/zero", "--backend", "cpu"][..],
        &["eval", "--designs", "/dev/zero", "--backend", "cpu"][..],
    ] {
        assert_exit(&run_in(d, args), 2, &["/dev/zero", "a device"]);
    }
    // A file beyond the cap, and standard input beyond the --designs cap.
    std::fs::write(d.join("big.toml"), vec![b'#'; (1 << 20) + 10]).unwrap();
    assert_exit(
        &run_in(d, &["sweep", "big.toml", "--backend", "cpu", "--out", "s"]),
        2,
        &["big.toml", "1 MiB"],
    );
    assert_exit(
        &run_in(d, &["eval", "big.toml", "--backend", "cpu"]),
        2,
        &["big.toml", "1 MiB"],
    );
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("dexmap"))
        .current_dir(d)
        .env_remove("CI")
        .args(["eval", "--designs", "-", "--backend", "cpu"])
        .stdin(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    let feeder = std::thread::spawn(move || {
        let chunk = vec![b'#'; 1 << 20];
        for _ in 0..80 {
            if std::io::Write::write_all(&mut stdin, &chunk).is_err() {
                break;
            }
        }
    });
    let o = child.wait_with_output().unwrap();
    feeder.join().unwrap();
    assert_exit(&o, 2, &["standard input", "64 MiB"]);
    // 10 values of each of 4 parameters and a range of 500001 values: 5·10⁹ combinations.
    std::fs::write(
        d.join("huge.toml"),
        "a = [2.0, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9]\n\
         b = [0.5, 0.51, 0.52, 0.53, 0.54, 0.55, 0.56, 0.57, 0.58, 0.59]\n\
         l = [3.0, 3.1, 3.2, 3.3, 3.4, 3.5, 3.6, 3.7, 3.8, 3.9]\n\
         alpha = [45, 46, 47, 48, 49, 50, 51, 52, 53, 54]\n\
         stroke = { from = 1.0, to = 2.0, step = 0.000002 }\n",
    )
    .unwrap();
    let o = run_in(d, &["sweep", "huge.toml", "--backend", "cpu", "--out", "s"]);
    assert_exit(&o, 2, &["combinations", "1000000000"]);
}

/// The paths ("/regions/cylinder/z_lo") of the nulls in a JSON value.
fn nulls(v: &serde_json::Value, at: &str) -> Vec<String> {
    match v {
        serde_json::Value::Null => vec![at.to_string()],
        serde_json::Value::Object(m) => m
            .iter()
            .flat_map(|(k, x)| nulls(x, &format!("{at}/{k}")))
            .collect(),
        serde_json::Value::Array(a) => a
            .iter()
            .enumerate()
            .flat_map(|(i, x)| nulls(x, &format!("{at}/{i}")))
            .collect(),
        _ => Vec::new(),
    }
}

/// One cell of a CSV line replaced, through the csv crate (the backend column is quoted).
fn with_cell(line: &str, col: usize, value: &str) -> String {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(false)
        .from_reader(line.as_bytes());
    let mut cells: Vec<String> = rdr
        .records()
        .next()
        .unwrap()
        .unwrap()
        .iter()
        .map(str::to_string)
        .collect();
    cells[col] = value.to_string();
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(&cells).unwrap();
    String::from_utf8(w.into_inner().unwrap())
        .unwrap()
        .trim_end()
        .to_string()
}

/// Hand-edited rows were taken by `--resume` and `merge`: `a` = 99 (no longer the design at its
/// index), `gdi` = 7.5 (it became the w_d = 1 optimum), `volume` = inf or 1e400 (the largest
/// volume, `null` in JSON). Each row is now checked against the grid's design at its index and
/// its metrics against what a run writes, and refused naming the line, the column and why.
#[test]
fn resume_and_merge_refuse_rows_that_are_not_their_design() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_shards(d);
    let grid = d.join("g.toml");
    assert_ok(&sweep_into(d, &grid, "base", &[]));
    let column = |folder: &str, name: &str| {
        let text = std::fs::read_to_string(d.join(folder).join("results.csv")).unwrap();
        let head = text.lines().next().unwrap().to_string();
        head.split(',').position(|h| h == name).unwrap()
    };
    let cases = [
        ("a", "99.0", "column a"),
        ("gdi", "7.5", "column gdi"),
        ("volume", "inf", "column volume"),
        ("volume", "1e400", "column volume"),
        ("feasible_voxels", "-3", "column feasible_voxels"),
        ("assembled", "1", "column assembled"),
    ];
    let copy = |from: &str, to: &str| {
        let dst = d.join(to);
        std::fs::create_dir_all(&dst).unwrap();
        for f in ["results.csv", "sweep.json"] {
            std::fs::copy(d.join(from).join(f), dst.join(f)).unwrap();
        }
    };
    for (n, (name, value, what)) in cases.iter().enumerate() {
        // --resume of a whole run, its third row edited.
        let folder = format!("r{n}");
        copy("base", &folder);
        let results = d.join(&folder).join("results.csv");
        let text = std::fs::read_to_string(&results).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[3] = with_cell(&lines[3], column("base", name), value);
        std::fs::write(&results, lines.join("\n") + "\n").unwrap();
        let out = sweep_into(d, &grid, &folder, &["--resume"]);
        let err = assert_exit(&out, 2, &["line 4", what]);
        assert!(!err.contains("finished"), "{err}");
        // merge of two shards, the second row of shard 2 edited.
        let shard = format!("m{n}");
        copy("s2", &shard);
        let results = d.join(&shard).join("results.csv");
        let text = std::fs::read_to_string(&results).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[2] = with_cell(&lines[2], column("s2", name), value);
        std::fs::write(&results, lines.join("\n") + "\n").unwrap();
        let out = dexmap()
            .current_dir(d)
            .args(["merge", "s1", &shard, "--out", &format!("o{n}")])
            .output()
            .unwrap();
        assert_exit(&out, 2, &["line 3", what]);
        assert!(!d.join(format!("o{n}")).join("results.csv").exists());
    }
    // Unedited, both are taken.
    copy("base", "fine");
    assert_ok(&sweep_into(d, &grid, "fine", &["--resume"]));
    assert_ok(&run_in(d, &["merge", "s1", "s2", "--out", "merged"]));
}

/// `merge` of shards where one row was replaced by another design's printed "merged 15 of 16
/// designs (partial): " and exited 0 without `--allow-partial`. A merge is partial only when
/// asked; a replaced or deleted row is refused naming the designs, and `--allow-partial` says
/// which designs are missing.
#[test]
fn merge_is_partial_only_when_asked_and_names_the_missing_designs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    two_shards(d);
    let read = |f: &str| -> Vec<String> {
        std::fs::read_to_string(d.join(f).join("results.csv"))
            .unwrap()
            .lines()
            .map(str::to_string)
            .collect()
    };
    let index = |line: &str| line.split(',').next().unwrap().to_string();
    let (s1, s2) = (read("s1"), read("s2"));
    let copy = |from: &str, to: &str, lines: &[String], rows: Option<usize>| {
        let dst = d.join(to);
        std::fs::create_dir_all(&dst).unwrap();
        std::fs::write(dst.join("results.csv"), lines.join("\n") + "\n").unwrap();
        let meta = std::fs::read_to_string(d.join(from).join("sweep.json")).unwrap();
        // As text: a round trip through serde_json's Value may change the grid's last digits.
        let meta = match rows {
            Some(n) => {
                let at = meta.find("\"rows_written\": ").unwrap() + "\"rows_written\": ".len();
                let end = at + meta[at..].find(|c: char| !c.is_ascii_digit()).unwrap();
                format!("{}{n}{}", &meta[..at], &meta[end..])
            }
            None => meta,
        };
        std::fs::write(dst.join("sweep.json"), meta).unwrap();
    };
    // Shard 1's last row replaced by shard 2's last (a design shard 2 holds too).
    let mut replaced = s1.clone();
    let gone = index(replaced.last().unwrap());
    let dup = index(s2.last().unwrap());
    *replaced.last_mut().unwrap() = s2.last().unwrap().clone();
    copy("s1", "x1", &replaced, None);
    let out = run_in(d, &["merge", "x1", "s2", "--out", "m1"]);
    let err = assert_exit(&out, 2, &[]);
    assert!(err.contains(&format!("design {dup}")), "{err}");
    assert!(!err.contains("(partial)"), "{err}");
    let gone_or_order =
        err.contains(&format!("no row for design {gone}")) || err.contains("out of order");
    assert!(gone_or_order, "{err}");
    // Shard 1's second row deleted, its sweep.json matching: refused, naming the design.
    let mut deleted = s1.clone();
    let lost = index(&deleted.remove(2));
    copy("s1", "x2", &deleted, Some(deleted.len() - 1));
    let out = run_in(d, &["merge", "x2", "s2", "--out", "m2"]);
    assert_exit(&out, 2, &[&format!("no row for design {lost} (1 in all)")]);
    assert!(!d.join("m2").join("results.csv").exists());
    // Asked for, it is partial and says what is missing.
    let out = run_in(d, &["merge", "x2", "s2", "--out", "m3", "--allow-partial"]);
    assert_ok(&out);
    let err = stderr(&out);
    assert!(
        err.contains("(partial)") && err.contains(&format!("no row for design {lost} (1 in all)")),
        "{err}"
    );
    // A missing shard: its designs are named, the first few and how many.
    let out = run_in(d, &["merge", "s1", "--out", "m4", "--allow-partial"]);
    assert_ok(&out);
    let err = stderr(&out);
    let missing = s2.len() - 1;
    assert!(
        err.contains("shard 2/2 is missing")
            && err.contains(&format!("no row for designs {}", index(&s2[1])))
            && err.contains(&format!("({missing} in all)")),
        "{err}"
    );
}

/// Sweeps run in this test binary's process: the tests that set `sweep::INTERRUPTED` hold this,
/// so that the flag reaches only their own sweep.
static IN_PROCESS: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// SIGINT during `sweep --tol` ended with exit 0, `"finished": true` and an optimum "NOT
/// confirmed" that the interrupt left open. Now the run ends interrupted (exit 130), saying that
/// `--resume` redoes the confirmation, sweep.json stays unfinished, and `--resume` confirms.
#[test]
fn an_interrupted_tol_confirmation_leaves_the_run_unfinished() {
    use dexmap::backend::Backend;
    use dexmap::sweep::{self, grid::SweepGrid, RowSpec, SweepOptions};
    let _only = IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    let mut opts = SweepOptions {
        grid: SweepGrid::from_toml(GRID, "g.toml").unwrap(),
        out: dir.path().to_path_buf(),
        resolution: 12,
        rows: RowSpec {
            weights: vec![0.0, 1.0],
            ..RowSpec::default()
        },
        resume: false,
        force: false,
        shard: None,
        // One batch: the grid pass is done before the flag is looked at.
        batch: 64,
        share_classes: true,
        refine: false,
        tol: Some(1e-9),
        max_res: 24,
        mixed_backends: false,
        adaptive_batches: false,
        keep_sur_above_one: true,
        keep_under_resolved: true,
        plot_format: Default::default(),
        stop_after: None,
    };
    sweep::INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    let err = sweep::run(&Backend::Cpu, &opts);
    sweep::INTERRUPTED.store(false, std::sync::atomic::Ordering::SeqCst);
    let err = err
        .err()
        .expect("an interrupted confirmation is no finished run");
    assert!(matches!(err, sweep::SweepError::InterruptedTol), "{err}");
    let text = err.to_string();
    assert!(
        text.contains("--tol") && text.contains("`--resume` redoes the confirmation"),
        "{text}"
    );
    let meta = std::fs::read_to_string(dir.path().join(sweep::META)).unwrap();
    assert!(meta.contains("\"finished\": false"), "{meta}");
    // The summary of the grid pass is there, marked partial (it was not written at all).
    let summary = std::fs::read_to_string(dir.path().join(sweep::SUMMARY)).unwrap();
    assert!(summary.contains("\"partial\": true"), "{summary}");
    // --resume redoes it and finishes.
    opts.resume = true;
    let report = sweep::run(&Backend::Cpu, &opts).unwrap();
    assert_eq!(report.evaluated, 0);
    assert!(!report.summary.confirmed.is_empty());
    let meta = std::fs::read_to_string(dir.path().join(sweep::META)).unwrap();
    assert!(meta.contains("\"finished\": true"), "{meta}");
}

/// Seen: Ctrl-C during `--refine` (or a requirement's confirmation) left no summary.json and no
/// plots, and with `--force` over an earlier run's folder that run's plots stayed beside the new
/// results.csv. Now the summary of the steps done is written, marked partial, with its plots,
/// and the run still ends interrupted.
#[test]
fn an_interrupted_refinement_writes_a_partial_summary_and_its_plots() {
    use dexmap::backend::Backend;
    use dexmap::sweep::{self, grid::SweepGrid, RowSpec, SweepOptions};
    let _only = IN_PROCESS.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    for stale in ["gdi_vs_sur.png", "best_vs_alpha.png", "summary.json"] {
        std::fs::write(dir.path().join(stale), "an earlier run's").unwrap();
    }
    let opts = SweepOptions {
        grid: SweepGrid::from_toml(GRID, "g.toml").unwrap(),
        out: dir.path().to_path_buf(),
        resolution: 12,
        rows: RowSpec {
            weights: vec![0.0, 1.0],
            ..RowSpec::default()
        },
        resume: false,
        force: true,
        shard: None,
        // One batch: the grid pass is done before the flag is looked at.
        batch: 64,
        share_classes: true,
        refine: true,
        tol: None,
        max_res: 24,
        mixed_backends: false,
        adaptive_batches: false,
        keep_sur_above_one: true,
        keep_under_resolved: true,
        plot_format: Default::default(),
        stop_after: None,
    };
    sweep::INTERRUPTED.store(true, std::sync::atomic::Ordering::SeqCst);
    let err = sweep::run(&Backend::Cpu, &opts);
    sweep::INTERRUPTED.store(false, std::sync::atomic::Ordering::SeqCst);
    let err = err
        .err()
        .expect("an interrupted refinement is no finished run");
    assert!(
        matches!(err, sweep::SweepError::InterruptedRefine { designs: 16 }),
        "{err}"
    );
    assert!(err.to_string().contains("marked partial"), "{err}");
    let summary = std::fs::read_to_string(dir.path().join(sweep::SUMMARY)).unwrap();
    assert!(summary.contains("\"partial\": true"), "{summary}");
    for plot in ["gdi_vs_sur.png", "best_vs_alpha.png"] {
        let bytes = std::fs::read(dir.path().join(plot)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{plot} is the earlier run's");
    }
}

/// The `a` of each `--designs` JSON line (`--json` output), in order.
fn designs_a(d: &Path, args: &[&str]) -> Vec<f64> {
    let o = run_in(d, args);
    assert_ok(&o);
    String::from_utf8_lossy(&o.stdout)
        .lines()
        .map(|l| {
            let v: serde_json::Value = serde_json::from_str(l).unwrap();
            v["design"]["a"].as_f64().unwrap()
        })
        .collect()
}

/// `eval --designs FILE --ratios` read a = 3 as 3, not 3 Δd: now `--ratios` applies to the rows
/// that give no `ratios` of their own (none, or an empty cell); a row's own `ratios` wins.
#[test]
fn designs_rows_take_the_ratios_flag_unless_they_say_ratios() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("r.csv"), "a,b,l,alpha,stroke\n3,2,4,75,2\n").unwrap();
    std::fs::write(
        d.join("own.csv"),
        "a,b,l,alpha,stroke,ratios\n6,4,8,75,2,false\n3,2,4,75,2,\n3,2,4,75,2,true\n",
    )
    .unwrap();
    let eval = |file: &'static str, ratios: bool| {
        let mut args = vec!["eval", "--designs", file, "--backend", "cpu", "--res", "8"];
        args.push("--json");
        if ratios {
            args.push("--ratios");
        }
        designs_a(d, &args)
    };
    assert_eq!(eval("r.csv", true), [6.0]);
    assert_eq!(eval("r.csv", false), [3.0]);
    assert_eq!(eval("own.csv", true), [6.0, 6.0, 6.0]);
    // Without --ratios, the empty cell reads as absolute, as before.
    assert_eq!(eval("own.csv", false), [6.0, 3.0, 6.0]);
    let help = dexmap().args(["eval", "--help"]).output().unwrap();
    let help = String::from_utf8_lossy(&help.stdout).replace(char::is_whitespace, "");
    assert!(help.contains("--ratiosappliestotherows"), "{help}");
}

/// A headerless CSV of one row gave 0 designs and exit 0, a header alone exited 0 silently,
/// a column or JSON key given twice kept the last, a JSON array was read as CSV, and an empty
/// cell's error named neither file nor line. Each is now refused (exit 2) naming file, line and
/// key, and a JSON array of objects is read as one design per object.
#[test]
fn designs_files_need_a_header_rows_and_each_key_once() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let files = [
        ("nohead.csv", "3,2,4,75,2\n"),
        ("head.csv", "a,b,l,alpha,stroke\n"),
        ("blank.jsonl", "\n\n"),
        ("dup.csv", "a,b,l,alpha,stroke,a\n6,4,8,75,2,7\n"),
        ("dup_deg.csv", "a,b,l,alpha,stroke,alpha_deg\n6,4,8,75,2,60\n"),
        (
            "dup.jsonl",
            "{\"a\":6,\"b\":4,\"l\":8,\"alpha\":75,\"stroke\":2}\n{\"a\":6,\"b\":4,\"l\":8,\"alpha\":75,\"stroke\":2,\"a\":7}\n",
        ),
        ("empty.csv", "a,b,l,alpha,stroke\n6,4,8,75,2\n6,,8,75,2\n"),
        (
            "array.json",
            "[\n  {\"a\": 6, \"b\": 4, \"l\": 8, \"alpha\": 75, \"stroke\": 2},\n  {\"a\": 5, \"b\": 4, \"l\": 8, \"alpha\": 60, \"stroke\": 2}\n]\n",
        ),
        (
            "array_dup.json",
            "[{\"a\": 6, \"b\": 4, \"l\": 8, \"alpha\": 75, \"stroke\": 2},\n {\"a\": 5, \"b\": 4, \"l\": 8, \"alpha\": 60, \"stroke\": 2, \"b\": 3}]\n",
        ),
        ("array_bad.json", "[{\"a\": 6}, 3]\n"),
    ];
    for (name, text) in files {
        std::fs::write(d.join(name), text).unwrap();
    }
    let eval = |file: &str| {
        run_in(
            d,
            &["eval", "--designs", file, "--backend", "cpu", "--res", "8"],
        )
    };
    let cases: [(&str, &[&str]); 9] = [
        (
            "nohead.csv",
            &["nohead.csv line 1", "`3`", "first line must be a header"],
        ),
        ("head.csv", &["no designs in head.csv"]),
        ("blank.jsonl", &["no designs in blank.jsonl"]),
        ("dup.csv", &["dup.csv line 1", "`a`", "twice"]),
        (
            "dup_deg.csv",
            &["dup_deg.csv line 1", "`alpha_deg`", "twice"],
        ),
        ("dup.jsonl", &["dup.jsonl line 2", "`a`", "twice"]),
        ("empty.csv", &["empty.csv line 3", "missing b", "empty"]),
        ("array_dup.json", &["array_dup.json line 2", "`b`", "twice"]),
        (
            "array_bad.json",
            &["array_bad.json line 1", "not a JSON object"],
        ),
    ];
    for (file, needles) in cases {
        assert_exit(&eval(file), 2, needles);
    }
    let a = designs_a(
        d,
        &[
            "eval",
            "--designs",
            "array.json",
            "--backend",
            "cpu",
            "--res",
            "8",
            "--json",
        ],
    );
    assert_eq!(a, [6.0, 5.0]);
}

/// `--minimize '1e308*a + 1e308*l'` ranked its designs on "= inf": a weight must now be finite
/// and at most 1e6 (so that a weighted sum of lengths up to 1e9 cannot overflow), the message
/// saying the range; a key written twice keeps its summed weight within it.
#[test]
fn minimize_weights_that_could_overflow_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    for (minimize, needle) in [
        ("1e308*a + 1e308*l", "weight 1e308"),
        ("2e6*a", "weight 2000000"),
        ("inf*a", "weight inf"),
        ("1e6*a + 1e6*a", "add up to 2000000"),
    ] {
        let o = run_in(
            d,
            &[
                "sweep",
                "--backend",
                "cpu",
                "--minimize",
                minimize,
                "--out",
                "s",
            ],
        );
        assert_exit(&o, 2, &[needle, "0 <= weight <= 1e6"]);
    }
    std::fs::write(d.join("g.toml"), "minimize = \"1e308*a\"\n").unwrap();
    let o = run_in(d, &["sweep", "g.toml", "--backend", "cpu", "--out", "s"]);
    assert_exit(&o, 2, &["1e308", "0 <= weight <= 1e6"]);
}
