//! Tables a user can trust: results.csv, `eval --designs` and summary.json say what each row is
//! (mechanism, unit), leave empty what a design does not have (never 0 or NaN), type integers and
//! booleans, read back through `--resume` and `merge`, and `merge` refuses shards evaluated in
//! ways that change the numbers. Each test is named for what it guards.

use serde_json::Value;
use std::path::Path;

mod common;
use common::cli::{assert_exit, assert_ok, dexmap};

/// 12 designs of which 6 cannot be assembled (|a − b| > l: a = 2 or 4 with l = 1, and a = 4 with
/// l = 3), so that their workspace is empty.
const GRID_WITH_EMPTY: &str =
    "a = [2.0, 4.0]\nb = 0.5\nl = [1.0, 3.0, 4.0]\nalpha = [45, 75]\nres = 12\nunit = \"mm\"\n";

/// The columns that may be missing for a design without a workspace, and one that never is.
const EMPTY_FOR_NO_WORKSPACE: [&str; 11] = [
    "gdi",
    "sur",
    "mixed_0.5",
    "max_abs_z",
    "robot_size",
    "gdi_err",
    "sur_rel_err",
    "voxel_size",
    "bbox_min_z",
    "nx",
    "cyl_mean_inv_cond",
];

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    dexmap().current_dir(dir).args(args).output().unwrap()
}

fn sweep_in(dir: &Path, out: &str, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "sweep",
        "g.toml",
        "--backend",
        "cpu",
        "--quiet",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    run_in(dir, &args)
}

/// The header and rows of a results file.
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    let head = rdr.headers().unwrap().iter().map(str::to_string).collect();
    let rows = rdr
        .records()
        .map(|r| r.unwrap().iter().map(str::to_string).collect())
        .collect();
    (head, rows)
}

/// The rows without the columns that say how the run went (timing, evaluator).
fn design_cells(path: &Path) -> Vec<Vec<String>> {
    let (head, rows) = table(path);
    let keep: Vec<usize> = (0..head.len())
        .filter(|&i| !dexmap::sweep::RUN_COLUMNS.contains(&head[i].as_str()))
        .collect();
    rows.iter()
        .map(|r| keep.iter().map(|&i| r[i].clone()).collect())
        .collect()
}

fn write_rows(path: &Path, head: &[String], rows: &[Vec<String>]) {
    let mut w = csv::Writer::from_path(path).unwrap();
    w.write_record(head).unwrap();
    for r in rows {
        w.write_record(r).unwrap();
    }
    w.flush().unwrap();
}

fn copy_folder(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for f in ["results.csv", "sweep.json"] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
}

fn json_file(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// Empty workspaces wrote 0.0 for GDI, SUR, the mixed indices, max|p_z|, V*, their errors and
/// the regions' 1/κ (so a mean of GDI over designs was biased), and 0 for a grid never laid.
/// Now those cells are empty, never 0 or NaN, and they read back: `--resume` and `merge` take
/// them and give what one run writes; an empty cell in a column every design has is refused.
#[test]
fn empty_cells_round_trip_through_resume_and_merge() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    assert_ok(&sweep_in(d, "whole", &[]));
    let (head, rows) = table(&d.join("whole/results.csv"));
    let at = |name: &str| head.iter().position(|h| h == name).unwrap();
    let empty: Vec<&Vec<String>> = rows
        .iter()
        .filter(|r| r[at("assembled")] == "false")
        .collect();
    assert_eq!(empty.len(), 6);
    for r in &empty {
        for name in EMPTY_FOR_NO_WORKSPACE {
            assert_eq!(r[at(name)], "", "{name} of design {}", r[0]);
        }
        assert_eq!(r[at("volume")], "0.0");
        assert_eq!(r[at("feasible_voxels")], "0");
        assert_eq!(r[at("cyl_diameter")], "0.0");
    }
    for r in rows.iter().filter(|r| r[at("assembled")] == "true") {
        for name in ["gdi", "sur", "voxel_size", "nx", "max_abs_z"] {
            assert!(!r[at(name)].is_empty(), "{name} of design {}", r[0]);
        }
    }
    assert!(rows.iter().flatten().all(|c| !c.contains("NaN")));

    // --resume of the first 5 rows gives the whole run.
    copy_folder(&d.join("whole"), &d.join("resumed"));
    write_rows(&d.join("resumed/results.csv"), &head, &rows[..5]);
    assert_ok(&sweep_in(d, "resumed", &["--resume"]));
    assert_eq!(
        design_cells(&d.join("resumed/results.csv")),
        design_cells(&d.join("whole/results.csv"))
    );
    // Shards merged give the whole run, and the same summary.
    for k in 1..=2 {
        assert_ok(&sweep_in(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/2")],
        ));
    }
    assert_ok(&run_in(d, &["merge", "s1", "s2", "--out", "merged"]));
    assert_eq!(
        design_cells(&d.join("merged/results.csv")),
        design_cells(&d.join("whole/results.csv"))
    );
    assert_eq!(
        json_file(&d.join("merged/summary.json")),
        json_file(&d.join("whole/summary.json"))
    );

    // An empty cell where every design has a value is refused by both, naming the column.
    let volume_emptied = |rows: &[Vec<String>]| -> Vec<Vec<String>> {
        let mut rows = rows.to_vec();
        let i = rows
            .iter()
            .position(|r| r[at("assembled")] == "true")
            .unwrap();
        rows[i][at("volume")].clear();
        rows
    };
    copy_folder(&d.join("whole"), &d.join("bad"));
    write_rows(
        &d.join("bad/results.csv"),
        &head,
        &volume_emptied(&rows[..5]),
    );
    let o = sweep_in(d, "bad", &["--resume"]);
    assert_exit(&o, 2, &["column volume is empty"]);
    copy_folder(&d.join("s2"), &d.join("bad2"));
    let (h2, r2) = table(&d.join("s2/results.csv"));
    write_rows(&d.join("bad2/results.csv"), &h2, &volume_emptied(&r2));
    let o = run_in(d, &["merge", "s1", "bad2", "--out", "m2"]);
    assert_exit(&o, 2, &["column volume is empty"]);
    assert!(!d.join("m2/results.csv").exists());
}

/// Concatenated results.csv files of two sweeps could not be told apart: no column said the
/// mechanism or the length unit. Now `mechanism` (as `--mechanism` spells it) and `unit` follow
/// `name` in every row of both mechanisms' sweeps and of `eval --designs`.
#[test]
fn rows_name_their_mechanism_and_unit() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    assert_ok(&sweep_in(d, "puu", &[]));
    std::fs::write(
        d.join("rd.toml"),
        "mechanism = \"rotary-delta\"\nforearm = [700, 800]\nunit = \"in\"\n",
    )
    .unwrap();
    assert_ok(&run_in(
        d,
        &[
            "sweep",
            "rd.toml",
            "--backend",
            "cpu",
            "--res",
            "12",
            "--quiet",
            "--out",
            "rd",
        ],
    ));
    for (folder, mechanism, unit) in [("puu", "3-puu", "mm"), ("rd", "rotary-delta", "in")] {
        let (head, body) = table(&d.join(folder).join("results.csv"));
        assert_eq!(
            head[..4],
            ["index", "name", "mechanism", "unit"],
            "{folder}"
        );
        assert!(!body.is_empty(), "{folder}");
        assert!(
            body.iter().all(|r| r[2] == mechanism && r[3] == unit),
            "{folder}"
        );
        let summary = json_file(&d.join(folder).join("summary.json"));
        assert_eq!(summary["mechanism"], mechanism, "{folder}");
        assert_eq!(summary["unit"], unit, "{folder}");
    }
    // eval --designs: the same columns, and an empty workspace's GDI empty.
    std::fs::write(
        d.join("designs.csv"),
        "name,a,b,l,alpha,stroke\nfits,2,0.5,3,45,2\nnone,4,0.5,1,45,2\n",
    )
    .unwrap();
    let o = run_in(
        d,
        &[
            "eval",
            "--designs",
            "designs.csv",
            "--backend",
            "cpu",
            "--res",
            "12",
        ],
    );
    assert_ok(&o);
    let mut rdr = csv::Reader::from_reader(&o.stdout[..]);
    let head: Vec<String> = rdr.headers().unwrap().iter().map(str::to_string).collect();
    let at = |name: &str| head.iter().position(|h| h == name).unwrap();
    let rows: Vec<csv::StringRecord> = rdr.records().map(Result::unwrap).collect();
    assert_eq!(rows.len(), 2);
    for r in &rows {
        assert_eq!((&r[at("mechanism")], &r[at("unit")]), ("3-puu", "units"));
    }
    assert!(!rows[0][at("gdi")].is_empty());
    assert_eq!(&rows[1][at("gdi")], "");
    assert_eq!(&rows[1][at("volume")], "0.0");
}

/// summary.json wrote every value of a design as a float (`"feasible_voxels": 1234.0`,
/// `"under_resolved": 0.0`). Now counts, indices and resolutions are JSON integers, flags JSON
/// booleans, real numbers floats; and the summary still reads back.
#[test]
fn summary_json_types_integers_and_booleans() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    assert_ok(&sweep_in(d, "s", &["--keep-under-resolved"]));
    let v = json_file(&d.join("s/summary.json"));
    for key in ["designs", "non_empty", "resolution", "under_resolved"] {
        assert!(v[key].is_u64(), "{key}: {}", v[key]);
    }
    let design = &v["optima"][0]["design"];
    for key in [
        "index",
        "feasible_voxels",
        "total_voxels",
        "resolution",
        "nx",
        "box_growths",
        "fail_no_ik",
    ] {
        assert!(design[key].is_u64(), "{key}: {}", design[key]);
    }
    for key in [
        "assembled",
        "under_resolved",
        "sur_above_one",
        "fitted_grid",
    ] {
        assert!(design[key].is_boolean(), "{key}: {}", design[key]);
    }
    for key in ["gdi", "sur", "volume", "a", "alpha_deg", "mixed_0.5"] {
        assert!(design[key].is_f64(), "{key}: {}", design[key]);
    }
    assert!(v["pareto_front"]
        .as_array()
        .unwrap()
        .iter()
        .all(|c| c["index"].is_u64() && c["assembled"] == true));
    let summary: dexmap::sweep::summary::Summary = serde_json::from_value(v.clone()).unwrap();
    let optimum = &summary.optima[0].design;
    assert_eq!(
        optimum.get("feasible_voxels"),
        design["feasible_voxels"].as_u64().unwrap() as f64
    );
    assert_eq!(optimum.get("assembled"), 1.0);
    // Written again, it is the same JSON.
    assert_eq!(serde_json::to_value(&summary).unwrap(), v);
}

/// `eval --json` of a design without a workspace wrote GDI, SUR, max|p_z|, V*, their errors, the
/// voxel size and box and the regions' place and 1/κ as 0. Now they are `null` (V is 0, and the
/// counts are counts).
#[test]
fn eval_json_writes_null_for_what_an_empty_workspace_lacks() {
    let eval = |a: &str| -> Value {
        let o = dexmap()
            .args([
                "eval",
                "--a",
                a,
                "--b",
                "0.5",
                "--l",
                "1",
                "--alpha",
                "45",
                "--stroke",
                "2",
                "--backend",
                "cpu",
                "--res",
                "12",
                "--json",
            ])
            .output()
            .unwrap();
        assert_ok(&o);
        serde_json::from_slice(&o.stdout).unwrap()
    };
    let v = eval("4");
    assert_eq!(v["assembled"], false);
    for key in [
        "gdi",
        "sur",
        "max_abs_z",
        "robot_size",
        "voxel_size",
        "bbox_min",
        "dims",
    ] {
        assert!(v[key].is_null(), "{key}: {}", v[key]);
    }
    for key in ["gdi", "gdi_rel", "sur", "sur_rel", "volume_rel"] {
        assert!(
            v["errors"][key].is_null(),
            "errors.{key}: {}",
            v["errors"][key]
        );
    }
    assert!(v["mixed"].as_object().unwrap().values().all(Value::is_null));
    for key in ["z_lo", "z_hi", "mean_inv_cond", "min_inv_cond"] {
        assert!(v["regions"]["cylinder"][key].is_null(), "cylinder.{key}");
    }
    assert_eq!(v["volume"], 0.0);
    assert_eq!(v["feasible_voxels"], 0);
    assert_eq!(v["regions"]["cylinder"]["width"], 0.0);
    assert!(!v.to_string().contains("NaN"));
    // A design with a workspace has every one of them.
    let v = eval("1.2");
    assert_eq!(v["assembled"], true);
    for key in ["gdi", "sur", "max_abs_z", "voxel_size"] {
        assert!(v[key].is_f64(), "{key}: {}", v[key]);
    }
    assert!(v["regions"]["cylinder"]["mean_inv_cond"].is_f64());
}

/// Each row's backend cell rewritten, as if the folder had been computed elsewhere.
fn with_backend(path: &Path, backend: &str) {
    let (head, mut rows) = table(path);
    let at = head.iter().position(|h| h == "backend").unwrap();
    for r in &mut rows {
        r[at] = backend.to_string();
    }
    write_rows(path, &head, &rows);
}

/// `merge` joined a shard evaluated on the GPU (f32) with one evaluated on the CPU (f64) without a
/// word, mixing two precisions in one file. Now sweep.json records the kind and `merge` refuses,
/// naming both shards and their backends (exit 2); rows say it too where sweep.json does not;
/// `--mixed-backends` allows it, and the merged sweep.json says "cpu+gpu".
#[test]
fn merge_refuses_cpu_and_gpu_shards() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    for k in 1..=2 {
        assert_ok(&sweep_in(
            d,
            &format!("s{k}"),
            &["--shard", &format!("{k}/2")],
        ));
    }
    assert_eq!(json_file(&d.join("s1/sweep.json"))["backend"], "cpu");
    // s2 as a GPU run writes it.
    copy_folder(&d.join("s2"), &d.join("g2"));
    with_backend(&d.join("g2/results.csv"), "gpu: llvmpipe (Vulkan)");
    let meta = std::fs::read_to_string(d.join("s2/sweep.json")).unwrap();
    assert!(meta.contains("\"backend\": \"cpu\""));
    std::fs::write(
        d.join("g2/sweep.json"),
        meta.replace("\"backend\": \"cpu\"", "\"backend\": \"gpu\""),
    )
    .unwrap();
    let o = run_in(d, &["merge", "s1", "g2", "--out", "m"]);
    assert_exit(
        &o,
        2,
        &[
            "g2 was computed on gpu (f32) and s1 on cpu (f64)",
            "--mixed-backends",
        ],
    );
    assert!(!d.join("m/results.csv").exists());
    // A folder whose sweep.json does not record it (an older version's) is told by its rows.
    copy_folder(&d.join("g2"), &d.join("h2"));
    std::fs::write(
        d.join("h2/sweep.json"),
        meta.replace("\"backend\": \"cpu\",", ""),
    )
    .unwrap();
    let o = run_in(d, &["merge", "s1", "h2", "--out", "m"]);
    assert_exit(
        &o,
        2,
        &[
            "computed on gpu: llvmpipe (Vulkan)",
            "s1",
            "--mixed-backends",
        ],
    );
    assert!(!d.join("m/results.csv").exists());
    // Asked for, the mix is merged and recorded.
    assert_ok(&run_in(
        d,
        &["merge", "s1", "g2", "--mixed-backends", "--out", "m"],
    ));
    assert_eq!(json_file(&d.join("m/sweep.json"))["backend"], "cpu+gpu");
}

/// `merge` joined a `--no-symmetry` shard with a default one without a word (fail counts by
/// reason, and a voxel within rounding of a limit, may differ), and `--resume` continued a folder
/// with the other setting. Now sweep.json records it and both refuse, naming both settings
/// (exit 2); shards of one setting merge, recording it, and a merge that re-evaluates (`--tol`)
/// must use their setting.
#[test]
fn merge_refuses_mixed_symmetry() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    assert_ok(&sweep_in(d, "s1", &["--shard", "1/2", "--no-symmetry"]));
    assert_ok(&sweep_in(d, "s2", &["--shard", "2/2"]));
    assert_eq!(json_file(&d.join("s1/sweep.json"))["symmetry"], false);
    assert_eq!(json_file(&d.join("s2/sweep.json"))["symmetry"], true);
    let o = run_in(d, &["merge", "s1", "s2", "--out", "m"]);
    assert_exit(
        &o,
        2,
        &[
            "s2 holds another sweep than s1",
            "symmetry on vs off (--no-symmetry)",
        ],
    );
    assert!(!d.join("m/results.csv").exists());
    let o = sweep_in(d, "s1", &["--shard", "1/2", "--resume"]);
    assert_exit(&o, 2, &["symmetry off (--no-symmetry) vs on"]);
    // One setting throughout merges, and the merged folder records it.
    assert_ok(&sweep_in(d, "s2n", &["--shard", "2/2", "--no-symmetry"]));
    assert_ok(&run_in(d, &["merge", "s1", "s2n", "--out", "m"]));
    assert_eq!(json_file(&d.join("m/sweep.json"))["symmetry"], false);
    // A merge that re-evaluates does so as the shards were evaluated.
    let o = run_in(
        d,
        &[
            "merge",
            "s1",
            "s2n",
            "--tol",
            "0.5",
            "--backend",
            "cpu",
            "--out",
            "t",
        ],
    );
    assert_exit(
        &o,
        2,
        &[
            "symmetry off (--no-symmetry)",
            "pass --no-symmetry to merge too",
        ],
    );
    assert_ok(&run_in(
        d,
        &[
            "merge",
            "s1",
            "s2n",
            "--tol",
            "0.5",
            "--backend",
            "cpu",
            "--no-symmetry",
            "--out",
            "t",
        ],
    ));
}

/// Shards that differ in resolution or weights were named only as "another sweep"; the message
/// names each setting with both shards' values.
#[test]
fn merge_names_both_shards_resolution_and_weights() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("g.toml"), GRID_WITH_EMPTY).unwrap();
    assert_ok(&sweep_in(d, "s1", &["--shard", "1/2"]));
    assert_ok(&sweep_in(
        d,
        "s2",
        &["--shard", "2/2", "--res", "16", "--wd", "0.5"],
    ));
    let o = run_in(d, &["merge", "s1", "s2", "--out", "m"]);
    assert_exit(
        &o,
        2,
        &[
            "s2 holds another sweep than s1",
            "resolution 16 vs 12",
            "weights [0.5] vs",
        ],
    );
}
