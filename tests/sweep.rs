//! Sweeps: GPU and CPU agree on the optima; shards merged equal one run; an interrupted then resumed
//! run equals an uninterrupted one; class sharing changes nothing; bad grid files are refused.

use dexmap::backend::Backend;
use dexmap::regions::RegionSpec;
use dexmap::sweep::grid::SweepGrid;
use dexmap::sweep::summary::Summary;
use dexmap::sweep::{self, Shard, SweepError, SweepOptions, RUN_COLUMNS};
use std::path::Path;

mod common;
use common::cli::{assert_exit, assert_ok, dexmap, exits, run_ok};

const SMALL_GRID: &str = r#"
ratios = true
a = { from = 1.0, to = 3.0, step = 1.0 }
b = [0.5, 1.5]
l = [2.0, 3.0]
alpha = { from = 30, to = 90, step = 30 }
filters = ["b < a"]
"#;

fn options(out: &Path) -> SweepOptions {
    SweepOptions {
        grid: SweepGrid::from_toml(SMALL_GRID, "small.toml").unwrap(),
        out: out.to_path_buf(),
        resolution: 24,
        rows: sweep::RowSpec {
            weights: vec![0.0, 0.5, 1.0],
            ..Default::default()
        },
        resume: false,
        force: false,
        shard: None,
        batch: 5,
        share_classes: true,
        refine: false,
        tol: None,
        max_res: 256,
        mixed_backends: false,
        adaptive_batches: false,
        keep_sur_above_one: false,
        keep_under_resolved: false,
        plot_format: Default::default(),
        stop_after: None,
    }
}

/// Regression (issue: numbers that say how far to trust them): `sweep --res 24` on the default
/// grid crowned d599 from 2 feasible voxels. Now no optimum is an under-resolved design, the
/// summary counts the ones it left out, the dexterity optima are those of res 64, and
/// `--keep-under-resolved` lets them back in.
#[test]
fn a_coarse_sweep_names_no_under_resolved_optimum() {
    let run = |res: &str, extra: &[&str]| {
        let dir = tempfile::tempdir().unwrap();
        let mut args = vec!["sweep", "--backend", "cpu", "--res", res, "--out"];
        let out = dir.path().join("out");
        args.push(out.to_str().unwrap());
        args.extend_from_slice(extra);
        dexmap().args(&args).assert().success();
        let summary: Summary =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        let mut rdr = csv::Reader::from_path(out.join(sweep::RESULTS)).unwrap();
        let column = rdr
            .headers()
            .unwrap()
            .iter()
            .position(|h| h == "under_resolved")
            .unwrap();
        let flags: Vec<bool> = rdr
            .records()
            .map(|r| &r.unwrap()[column] == "true")
            .collect();
        (summary, flags, dir)
    };
    let (coarse, flags, _d1) = run("24", &[]);
    assert!(coarse.under_resolved_excluded);
    assert_eq!(
        coarse.under_resolved,
        flags.iter().filter(|&&f| f).count() as u64
    );
    assert!(coarse.under_resolved > 0);
    for o in &coarse.optima {
        assert!(
            !flags[o.design.index as usize],
            "w_d {}: d{} is under-resolved",
            o.wd, o.design.index
        );
    }
    for c in &coarse.pareto_front {
        assert!(
            !flags[c.index as usize],
            "d{} on the front is under-resolved",
            c.index
        );
    }
    // Seen when tried as a new user: `maxV`, `maxCy` and `maxBx` named d53, under-resolved at
    // res 24 (V/Δd³ 5.05 where the best per α said 3.78).
    for (what, c) in [
        ("largest volume", &coarse.largest_volume),
        ("largest cylinder", &coarse.largest_cylinder),
        ("largest box", &coarse.largest_box),
    ] {
        let c = c.as_ref().unwrap();
        assert!(
            !flags[c.index as usize],
            "{what}: d{} is under-resolved",
            c.index
        );
    }
    let (fine, _, _d2) = run("64", &[]);
    for (c, f) in coarse.optima.iter().zip(&fine.optima) {
        if c.wd >= 0.6 {
            assert_eq!(c.design.index, f.design.index, "w_d {}", c.wd);
        }
    }
    let (kept, flags, _d3) = run("24", &["--keep-under-resolved"]);
    assert!(!kept.under_resolved_excluded);
    assert!(kept.optima.iter().any(|o| flags[o.design.index as usize]));
}

/// The rows of a results file with the run-dependent columns (backend, timing) blanked.
fn design_rows(dir: &Path) -> Vec<Vec<String>> {
    let mut rdr = csv::Reader::from_path(dir.join(sweep::RESULTS)).unwrap();
    let header = rdr.headers().unwrap().clone();
    let run: Vec<usize> = header
        .iter()
        .enumerate()
        .filter(|(_, h)| RUN_COLUMNS.contains(h))
        .map(|(i, _)| i)
        .collect();
    rdr.records()
        .map(|r| {
            r.unwrap()
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    if run.contains(&i) {
                        String::new()
                    } else {
                        v.to_string()
                    }
                })
                .collect()
        })
        .collect()
}

fn summary(dir: &Path) -> Summary {
    serde_json::from_slice(&std::fs::read(dir.join(sweep::SUMMARY)).unwrap()).unwrap()
}

#[test]
fn small_grid_writes_results_summary_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let report = sweep::run(&Backend::Cpu, &options(dir.path())).unwrap();
    // a ∈ {1,2,3}, b ∈ {0.5,1.5} with b < a: 5 pairs; × 2 l × 3 α = 30.
    assert_eq!(report.summary.designs, 30);
    assert_eq!(design_rows(dir.path()).len(), 30);
    let s = summary(dir.path());
    assert_eq!(s.optima.len(), 3);
    assert!(!s.pareto_front.is_empty());
    assert_eq!(s.by_alpha.len(), 3);
    // The w_d = 1 optimum has the best GDI of all rows, the w_d = 0 one the best SUR.
    let best_gdi = s.pareto_front.iter().map(|c| c.gdi()).fold(0.0, f64::max);
    assert_eq!(s.optima[2].design.gdi(), best_gdi);
    for name in ["gdi_vs_sur.png", "best_vs_alpha.png"] {
        let img = image::open(dir.path().join(name)).unwrap();
        assert!(img.width() >= 800 && img.height() >= 700, "{name}");
    }
}

/// `--format svg` (and `both`): the plots as SVG drawings for papers, with the same content: the
/// optima's tags and key, and the α ticks at the values swept.
#[test]
fn plots_in_svg() {
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.plot_format = dexmap::output::plots::PlotFormat::Both;
    let report = sweep::run(&Backend::Cpu, &o).unwrap();
    assert_eq!(report.plots.len(), 4);
    for name in ["gdi_vs_sur", "best_vs_alpha"] {
        assert!(dir.path().join(format!("{name}.png")).exists());
        let svg = std::fs::read_to_string(dir.path().join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"),
            "{name}"
        );
    }
    let svg = std::fs::read_to_string(dir.path().join("gdi_vs_sur.svg")).unwrap();
    let s = summary(dir.path());
    for o in &s.optima {
        assert!(
            svg.contains(&format!("d{}, w_d", o.design.index)),
            "the key names d{}",
            o.design.index
        );
    }
    // The small grid sweeps α = 30, 60, 90: those are the ticks.
    let alpha = std::fs::read_to_string(dir.path().join("best_vs_alpha.svg")).unwrap();
    let texts: Vec<&str> = alpha
        .split("<text")
        .skip(1)
        .filter_map(|t| Some(t.split_once('>')?.1.split("</text>").next()?.trim()))
        .collect();
    for tick in ["30", "60", "90"] {
        assert_eq!(
            texts.iter().filter(|t| **t == tick).count(),
            3,
            "{tick}: {texts:?}"
        );
    }
    let only = tempfile::tempdir().unwrap();
    let mut o = options(only.path());
    o.plot_format = dexmap::output::plots::PlotFormat::Svg;
    sweep::run(&Backend::Cpu, &o).unwrap();
    assert!(!only.path().join("gdi_vs_sur.png").exists());
    assert!(only.path().join("gdi_vs_sur.svg").exists());
}

#[test]
fn class_sharing_gives_the_same_rows() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    sweep::run(&Backend::Cpu, &options(a.path())).unwrap();
    let mut o = options(b.path());
    o.share_classes = false;
    sweep::run(&Backend::Cpu, &o).unwrap();
    assert_eq!(design_rows(a.path()), design_rows(b.path()));
}

#[test]
fn merged_shards_equal_one_run() {
    let whole = tempfile::tempdir().unwrap();
    sweep::run(&Backend::Cpu, &options(whole.path())).unwrap();
    let shards: Vec<tempfile::TempDir> = (0..3).map(|_| tempfile::tempdir().unwrap()).collect();
    for (k, dir) in shards.iter().enumerate() {
        let mut o = options(dir.path());
        o.shard = Some(Shard {
            k: k as u64 + 1,
            n: 3,
        });
        let r = sweep::run(&Backend::Cpu, &o).unwrap();
        assert_eq!(r.summary.designs, 10);
    }
    let merged = tempfile::tempdir().unwrap();
    let dirs: Vec<_> = shards.iter().map(|d| d.path().to_path_buf()).collect();
    let cpu = || Ok(Backend::Cpu);
    let plain = sweep::MergeOptions::default();
    sweep::merge(cpu, &dirs, merged.path(), &plain).unwrap();
    // A second merge into the same folder, or into a shard folder, is refused.
    assert!(matches!(
        sweep::merge(cpu, &dirs, merged.path(), &plain),
        Err(SweepError::Mismatch(_))
    ));
    assert!(matches!(
        sweep::merge(
            cpu,
            &dirs,
            &dirs[0],
            &sweep::MergeOptions {
                force: true,
                ..plain
            }
        ),
        Err(SweepError::Mismatch(_))
    ));
    assert_eq!(design_rows(merged.path()), design_rows(whole.path()));
    assert_eq!(summary(merged.path()), summary(whole.path()));
}

/// Regression (16 shards of a 90 090-design sweep cost 5.6 × the CPU of one run): `--shard k/n`
/// took designs by index mod n and so split the θ = 0 classes, each shard evaluating its own
/// copy of a class. Now a shard takes whole classes: the shards together evaluate exactly what
/// one run does, every class lies in one shard, and the designs without a class (θ ≠ 0) are
/// dealt out one by one.
#[test]
fn shards_take_whole_classes_and_evaluate_no_more_than_one_run() {
    // The small grid at θ = 0 (classes of one and two designs) and at θ = 5° (no class).
    let grid =
        SweepGrid::from_toml(&format!("{SMALL_GRID}theta = [0, 5]\n"), "mixed.toml").unwrap();
    let with_grid = |dir: &Path| SweepOptions {
        grid: grid.clone(),
        ..options(dir)
    };
    let whole = tempfile::tempdir().unwrap();
    let one = sweep::run(&Backend::Cpu, &with_grid(whole.path())).unwrap();
    // 30 designs in 18 classes, and 30 without one.
    assert_eq!((one.evaluated, one.evaluations), (60, 48));
    let class_of: Vec<Option<[u64; 5]>> = grid
        .designs()
        .map(|(_, d)| dexmap::mechanism::class_key(&d))
        .collect();
    let n = 5;
    // The grid tells the rules apart: by index mod 5 the shards would evaluate some classes twice.
    let by_index: usize = (0..n)
        .map(|k| {
            let mut keys: Vec<_> = (k as usize..60)
                .step_by(n as usize)
                .map(|i| class_of[i])
                .collect();
            let keyless = keys.iter().filter(|c| c.is_none()).count();
            keys.retain(Option::is_some);
            keys.sort_unstable();
            keys.dedup();
            keys.len() + keyless
        })
        .sum();
    assert!(by_index as u64 > one.evaluations, "{by_index}");
    let mut shard_of_class = std::collections::HashMap::new();
    let (mut evaluations, mut keyless, mut rows) = (0, Vec::new(), Vec::new());
    for k in 1..=n {
        let dir = tempfile::tempdir().unwrap();
        let mut o = with_grid(dir.path());
        o.shard = Some(Shard { k, n });
        let r = sweep::run(&Backend::Cpu, &o).unwrap();
        evaluations += r.evaluations;
        let indices: Vec<usize> = design_rows(dir.path())
            .iter()
            .map(|r| r[0].parse().unwrap())
            .collect();
        assert!(indices.windows(2).all(|w| w[0] < w[1]), "in index order");
        for &i in &indices {
            if let Some(key) = class_of[i] {
                let first = *shard_of_class.entry(key).or_insert(k);
                assert_eq!(first, k, "design {i}'s class is in shards {first} and {k}");
            }
        }
        keyless.push(indices.iter().filter(|&&i| class_of[i].is_none()).count());
        rows.extend(indices);
    }
    assert_eq!(
        evaluations, one.evaluations,
        "the shards evaluated more than one run"
    );
    assert_eq!(shard_of_class.len(), 18);
    rows.sort_unstable();
    assert_eq!(
        rows,
        (0..60).collect::<Vec<_>>(),
        "every design in one shard"
    );
    // 30 designs without a class over 5 shards: 6 each.
    assert_eq!(keyless, [6; 5]);
}

/// The shards' design counts for 16 shards: the classes by size keep them within the largest
/// class of each other (the default sweep's largest class has 7 designs, the printer's 3), and
/// the rotary delta's designs, which have no class, within one.
#[test]
fn shards_are_balanced_by_designs() {
    let printer = SweepGrid::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/assets/grids/linear-delta-printer.toml"
    ))
    .unwrap();
    let grids = [
        ("default", SweepGrid::paper(), 7),
        ("printer", printer, 3),
        ("rotary delta", SweepGrid::rotary_delta(), 1),
    ];
    let spread = |plan: &sweep::ShardPlan, n: u64| {
        let sizes: Vec<u64> = (1..=n).map(|k| plan.designs_in(k)).collect();
        let (lo, hi) = (*sizes.iter().min().unwrap(), *sizes.iter().max().unwrap());
        (lo, hi)
    };
    for (name, grid, largest) in &grids {
        let plan = sweep::ShardPlan::new(grid, 16);
        assert!(plan.by_size());
        assert_eq!(plan.total(), grid.count());
        let (lo, hi) = spread(&plan, 16);
        let hashed = spread(&sweep::ShardPlan::by_hash(grid, 16), 16);
        eprintln!(
            "{name}: {} designs, 16 shards of {lo}..{hi} designs by size ({}..{} by hash)",
            plan.total(),
            hashed.0,
            hashed.1
        );
        assert!(hi - lo <= *largest, "{name}: {lo}..{hi}");
        // A shard's designs are those its plan counted.
        assert_eq!(plan.designs(3).count() as u64, plan.designs_in(3));
    }
}

/// A shard folder written by the older rule (designs by index mod n; its sweep.json has no
/// `shard_rule`) holds other designs than this version's shard: `merge` and `--resume` refuse
/// it (exit 2) and say to re-run it.
#[test]
fn shards_split_by_the_older_rule_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.toml");
    std::fs::write(&grid, SMALL_GRID).unwrap();
    let run = |args: &[&str]| {
        dexmap()
            .args(args)
            .args(["--backend", "cpu", "--quiet"])
            .current_dir(dir.path())
            .output()
            .unwrap()
    };
    for k in ["1", "2"] {
        let shard = format!("{k}/2");
        let out = run(&[
            "sweep", "g.toml", "--res", "24", "--shard", &shard, "--out", k,
        ]);
        assert_ok(&out);
        let meta = dir.path().join(k).join(sweep::META);
        let mut v: serde_json::Value =
            serde_json::from_slice(&std::fs::read(&meta).unwrap()).unwrap();
        assert_eq!(v["shard_rule"], "classes");
        // What an older version wrote: no rule.
        v.as_object_mut().unwrap().remove("shard_rule");
        std::fs::write(&meta, serde_json::to_vec_pretty(&v).unwrap()).unwrap();
    }
    let refused = ["split by an older rule", "re-run"];
    assert_exit(&run(&["merge", "1", "2", "--out", "merged"]), 2, &refused);
    assert!(!dir.path().join("merged").join(sweep::RESULTS).exists());
    assert_exit(
        &run(&[
            "sweep", "g.toml", "--res", "24", "--shard", "1/2", "--out", "1", "--resume",
        ]),
        2,
        &refused,
    );
    // Re-run, the shards merge again.
    for k in ["1", "2"] {
        let shard = format!("{k}/2");
        assert_ok(&run(&[
            "sweep", "g.toml", "--res", "24", "--shard", &shard, "--out", k, "--force",
        ]));
    }
    assert_ok(&run(&["merge", "1", "2", "--out", "merged"]));
}

#[test]
fn interrupted_then_resumed_equals_uninterrupted() {
    let whole = tempfile::tempdir().unwrap();
    sweep::run(&Backend::Cpu, &options(whole.path())).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.stop_after = Some(12);
    match sweep::run(&Backend::Cpu, &o) {
        Err(SweepError::Interrupted { done, total }) => assert_eq!((done, total), (15, 30)),
        other => panic!(
            "expected an interruption, got {:?}",
            other.map(|r| r.evaluated)
        ),
    }
    // A kill in the middle of a write leaves a partial last line; resume must drop it.
    let results = dir.path().join(sweep::RESULTS);
    let mut text = std::fs::read_to_string(&results).unwrap();
    text.push_str("15,d15,2,0.5,3,1,0.25");
    std::fs::write(&results, text).unwrap();
    // Without --resume the folder is not overwritten.
    assert!(matches!(
        sweep::run(&Backend::Cpu, &options(dir.path())),
        Err(SweepError::Mismatch(_))
    ));
    let mut o = options(dir.path());
    o.resume = true;
    let r = sweep::run(&Backend::Cpu, &o).unwrap();
    assert_eq!((r.evaluated, r.skipped), (15, 15));
    assert_eq!(design_rows(dir.path()), design_rows(whole.path()));
    assert_eq!(summary(dir.path()), summary(whole.path()));
    // Resuming with other settings is refused.
    let mut o = options(dir.path());
    o.resume = true;
    o.resolution = 32;
    assert!(matches!(
        sweep::run(&Backend::Cpu, &o),
        Err(SweepError::Mismatch(_))
    ));
}

/// A real SIGINT through the binary: the CSV stays valid and `--resume` completes it.
#[test]
fn sigint_leaves_a_valid_csv_that_resume_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    let mut child = std::process::Command::new(&bin)
        .args([
            "sweep",
            "--backend",
            "cpu",
            "--res",
            "40",
            "--batch",
            "4",
            "--no-class-sharing",
            "--wd",
            "0,1",
            "--out",
        ])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let results = out.join(sweep::RESULTS);
    let t = std::time::Instant::now();
    while std::fs::read_to_string(&results).map_or(0, |s| s.lines().count()) < 10 {
        assert!(t.elapsed().as_secs() < 60, "sweep wrote no rows");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    assert!(!status.success(), "an interrupted sweep must not exit 0");
    let rows = design_rows(&out);
    assert!(rows.len() >= 9 && rows.len() < 1568, "{} rows", rows.len());
    run_ok(
        dexmap()
            .args([
                "sweep",
                "--backend",
                "cpu",
                "--res",
                "40",
                "--batch",
                "4",
                "--no-class-sharing",
                "--wd",
                "0,1",
                "--resume",
                "--out",
            ])
            .arg(&out),
    );
    let rows = design_rows(&out);
    assert_eq!(rows.len(), 1568);
    let indices: Vec<u64> = rows.iter().map(|r| r[0].parse().unwrap()).collect();
    assert_eq!(indices, (0..1568).collect::<Vec<u64>>());
}

#[test]
fn gpu_and_cpu_find_the_same_optima() {
    let Some(gpu) = common::gpu::gpu() else {
        return;
    };
    let (c, g) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let mut o = options(c.path());
    o.resolution = 40;
    sweep::run(&Backend::Cpu, &o).unwrap();
    o.out = g.path().to_path_buf();
    sweep::run(gpu, &o).unwrap();
    let (sc, sg) = (summary(c.path()), summary(g.path()));
    for (a, b) in sc.optima.iter().zip(&sg.optima) {
        assert_eq!(a.design.index, b.design.index, "w_d = {}", a.wd);
        assert!(
            (a.mixed - b.mixed).abs() < 2e-3,
            "w_d = {}: {} vs {}",
            a.wd,
            a.mixed,
            b.mixed
        );
    }
    assert_eq!(
        sc.largest_volume.unwrap().index,
        sg.largest_volume.unwrap().index
    );
}

#[test]
fn refine_does_not_get_worse_than_the_grid() {
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.refine = true;
    o.rows.weights = vec![0.0, 1.0];
    let r = sweep::run(&Backend::Cpu, &o).unwrap();
    assert_eq!(r.summary.refined.len(), 2);
    for x in &r.summary.refined {
        assert!(x.improvement >= 0.0 && x.refined_mixed >= x.grid_mixed);
        assert!(x.evaluations > 0);
        let d = &x.design;
        assert!(
            d.get("b_ratio") < d.get("a_ratio"),
            "the filter b < a holds"
        );
        assert!((1.0..=3.0).contains(&d.get("a_ratio")) && (30.0..=90.0).contains(&d.alpha_deg()));
    }
}

fn grid_error(text: &str) -> String {
    SweepGrid::from_toml(text, "bad.toml")
        .unwrap_err()
        .to_string()
}

#[test]
fn bad_grid_files_name_key_line_and_column() {
    let e = grid_error("a = { from = 1, to = 3, step = 0 }\n");
    assert!(
        e.contains("`a`") && e.contains("line 1") && e.contains("step"),
        "{e}"
    );
    let e = grid_error("ratios = true\nl = [1.0, 2.0]\nfilters = [\"c < a\"]\n");
    assert!(e.contains("`filters`") && e.contains("line 3"), "{e}");
    let e = grid_error("alpha = \"steep\"\n");
    assert!(e.contains("alpha") && e.contains("line 1"), "{e}");
    let e = grid_error("a = [1.0]\nq = 3\n");
    assert!(e.contains("q") && e.contains("line 2"), "{e}");
    let e = grid_error("ratios = true\nb = [5.0]\na = [1.0]\nfilters = [\"b < a\"]\n");
    assert!(e.contains("no design"), "{e}");
    let e = grid_error("l = [-1.0, 2.0]\n");
    assert!(e.contains("`l`") && e.contains("> 0"), "{e}");
    let e = grid_error("res = 4\n");
    assert!(e.contains("`res`") && e.contains("8..=1024"), "{e}");
}

#[test]
fn bad_grid_file_through_the_binary_exits_2() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.toml");
    std::fs::write(&path, "a = { from = 3, to = 1, step = 0.5 }\n").unwrap();
    exits(
        dexmap()
            .args(["sweep", "--backend", "cpu", "--out"])
            .arg(dir.path().join("o"))
            .arg(&path),
        2,
        &["`a`", "line 1"],
    );
    exits(dexmap().args(["sweep", "--shard", "4/3"]), 2, &[]);
}

/// A shard with no designs (more shards than designs) finishes with an empty summary and plots.
#[test]
fn empty_shard_finishes() {
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.shard = Some(Shard { k: 31, n: 31 });
    let r = sweep::run(&Backend::Cpu, &o).unwrap();
    assert_eq!(r.summary.designs, 0);
    assert!(r.summary.by_alpha.is_empty() && r.summary.optima.is_empty());
    assert!(dir.path().join("best_vs_alpha.png").exists());
    let merged = tempfile::tempdir().unwrap();
    // One shard of 31 is a partial merge.
    let options = sweep::MergeOptions {
        force: true,
        allow_partial: true,
        ..Default::default()
    };
    let r = sweep::merge(
        || Ok(Backend::Cpu),
        &[dir.path().to_path_buf()],
        merged.path(),
        &options,
    )
    .unwrap();
    assert_eq!(r.summary.designs, 0);
    assert!(r.summary.partial);
}

/// The mixed columns follow the weights as given, whatever their order.
#[test]
fn mixed_columns_follow_the_given_weights() {
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.rows.weights = vec![1.0, 0.0];
    sweep::run(&Backend::Cpu, &o).unwrap();
    let mut rdr = csv::Reader::from_path(dir.path().join(sweep::RESULTS)).unwrap();
    let h = rdr.headers().unwrap().clone();
    let col = |name: &str| h.iter().position(|c| c == name).unwrap();
    let (gdi, sur, m1, m0) = (col("gdi"), col("sur"), col("mixed_1"), col("mixed_0"));
    for r in rdr.records() {
        let r = r.unwrap();
        assert_eq!(r[m1], r[gdi]);
        assert_eq!(r[m0], r[sur]);
    }
}

/// Repeated weights on the command line count once; the CSV stays rectangular.
#[test]
fn repeated_weights_count_once() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.toml");
    std::fs::write(&grid, SMALL_GRID).unwrap();
    run_ok(
        dexmap()
            .args([
                "sweep",
                "--backend",
                "cpu",
                "--res",
                "8",
                "--wd",
                "0.5,0.5,1",
                "--out",
            ])
            .arg(dir.path().join("o"))
            .arg(&grid),
    );
    let rows = design_rows(&dir.path().join("o"));
    assert_eq!(rows.len(), 30);
    let header = sweep::lines(&dir.path().join("o").join(sweep::RESULTS)).unwrap()[0].clone();
    assert_eq!(header.matches("mixed_").count(), 2, "{header}");
}

/// Regression (found by trying): a grid of absolute lengths (`ratios = false`, in mm) printed
/// its table in ratios (a/Δd, V/Δd³) while its `bound:` lines were in mm. Its table now shows
/// the lengths and volumes in its unit; a grid of ratios keeps the ratios.
#[test]
fn an_absolute_grid_prints_its_table_in_its_unit() {
    let dir = tempfile::tempdir().unwrap();
    let table = |name: &str, grid: &str| {
        let path = dir.path().join(format!("{name}.toml"));
        std::fs::write(&path, grid).unwrap();
        let out = dir.path().join(name);
        let args = ["-q", "sweep", "--backend", "cpu", "--res", "48", "--out"];
        let mut cmd = dexmap();
        cmd.args(args).arg(&out).arg(&path);
        String::from_utf8(run_ok(&mut cmd).stdout).unwrap()
    };
    let absolute = table(
        "mm",
        "ratios = false\nunit = \"mm\"\na = [5, 6]\nb = 4\nl = 8\nalpha = 75\nstroke = 2\n",
    );
    let header = absolute.lines().next().unwrap();
    for column in [" a ", " stroke ", "V mm³ ± err", "cylV mm³"] {
        assert!(header.contains(column), "{column:?} in {header}");
    }
    assert!(!header.contains("Δd"), "{header}");
    // a = 5 or 6 as given (a/Δd would be 2.5 or 3), and V in mm³ (V/Δd³ is 8 times less).
    let optimum = absolute.lines().nth(1).unwrap();
    let a: f64 = optimum.split_whitespace().nth(1).unwrap().parse().unwrap();
    assert!(a == 5.0 || a == 6.0, "{optimum}");
    let ratios = table(
        "ratios",
        "a = [2.5, 3]\nb = 2\nl = 4\nalpha = 75\nstroke = 2\n",
    );
    let header = ratios.lines().next().unwrap();
    assert!(
        header.contains("a/Δd") && header.contains("V/Δd³ ± err"),
        "{header}"
    );
    let v = |t: &str| -> f64 {
        t.lines()
            .nth(1)
            .unwrap()
            .split_whitespace()
            .nth(6)
            .unwrap()
            .parse()
            .unwrap()
    };
    let (v_mm, v_ratio) = (v(&absolute), v(&ratios));
    assert!(
        (v_mm / v_ratio - 8.0).abs() < 1e-2,
        "{v_mm} mm³ against {v_ratio} Δd³"
    );
}

/// Results do not depend on the absolute size: the same ratios at Δd = 2 and Δd = 1e-9.
#[test]
fn results_are_scale_free() {
    use dexmap::design::Design;
    let eval = |stroke: f64| {
        let d = Design::from_ratios("s", 1.5, 0.5, 3.0, 60.0, 0.0, stroke, 20.0).unwrap();
        dexmap::evaluate::evaluate(&Backend::Cpu, &[d], 32, &[0.5], &RegionSpec::default())
            .unwrap()
            .remove(0)
    };
    let (a, b) = (eval(2.0), eval(1e-9));
    assert_eq!(a.feasible_voxels, b.feasible_voxels);
    assert!((a.volume_per_stroke3 - b.volume_per_stroke3).abs() < 1e-9 * a.volume_per_stroke3);
    assert!((a.sur - b.sur).abs() < 1e-9 * a.sur && (a.gdi - b.gdi).abs() < 1e-12);
}

/// Writing to a folder path is an error that leaves no temporary file behind.
#[test]
fn atomic_write_to_a_folder_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    assert!(dexmap::output::io::write_atomic(dir.path(), b"x").is_err());
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 0);
    let parent = dir.path().parent().unwrap();
    let stray = parent.join(format!(
        "{}.tmp",
        dir.path().file_name().unwrap().to_string_lossy()
    ));
    assert!(!stray.exists());
}

/// A requirement in a sweep: every row says whether the design holds it, the summary counts the
/// rows that do and lists the most compact ones by the objective, the CSV and the summary agree,
/// and `--refine` makes the most compact one smaller without losing the requirement.
#[test]
fn required_region_ranks_the_designs_that_hold_it() {
    use dexmap::regions::{RegionSpec, Requirement};
    use dexmap::sweep::Objective;
    let dir = tempfile::tempdir().unwrap();
    let mut o = options(dir.path());
    o.rows.regions = RegionSpec {
        min_inv_cond: 0.1,
        fix: None,
        require: Some(Requirement::parse("cylinder=1,0.4", "").unwrap()),
    };
    o.rows.objective = Some(Objective::parse("a + 0.5*l").unwrap());
    o.refine = true;
    o.rows.weights = vec![1.0];
    let r = sweep::run(&Backend::Cpu, &o).unwrap();
    let req = r.summary.required.as_ref().expect("a requirement summary");
    // From the CSV itself: which rows hold, and their objective.
    let mut rdr = csv::Reader::from_path(dir.path().join(sweep::RESULTS)).unwrap();
    let head = rdr.headers().unwrap().clone();
    let at = |name: &str| head.iter().position(|h| h == name).unwrap();
    let (holds, obj, a, l) = (at("req_holds"), at("objective"), at("a"), at("l"));
    let coarse = at("under_resolved");
    // Every holding design is counted; the under-resolved ones are not ranked.
    let mut held = 0u64;
    let mut holding: Vec<(f64, u64)> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.unwrap();
        let objective: f64 = rec[obj].parse().unwrap();
        let (a, l): (f64, f64) = (rec[a].parse().unwrap(), rec[l].parse().unwrap());
        assert!((objective - (a + 0.5 * l)).abs() < 1e-12);
        if &rec[holds] == "true" {
            held += 1;
            if &rec[coarse] == "false" {
                holding.push((objective, rec[0].parse().unwrap()));
            }
        }
    }
    assert!(
        holding.len() >= 2 && holding.len() < 30,
        "{} hold",
        holding.len()
    );
    assert_eq!(req.holding, held);
    holding.sort_by(|p, q| p.0.total_cmp(&q.0).then(p.1.cmp(&q.1)));
    let ranked: Vec<u64> = req.ranking.iter().map(|c| c.index).collect();
    let expected: Vec<u64> = holding.iter().take(ranked.len()).map(|x| x.1).collect();
    assert_eq!(ranked, expected);
    assert!(req
        .ranking
        .iter()
        .all(|c| c.get("req_width_margin") >= 0.0 && c.get("req_height_margin") >= 0.0));
    let refined = r.summary.refined_required.as_ref().expect("refined");
    assert!(refined.refined_objective <= refined.grid_objective);
    assert_eq!(
        refined.design.get("req_holds"),
        1.0,
        "the refined design still holds it"
    );
    assert!(r.summary.table().contains("holds for"));
    // Resuming with another requirement is refused.
    let mut o2 = options(dir.path());
    o2.resume = true;
    o2.rows = o.rows.clone();
    o2.rows.regions.require = Some(Requirement::parse("box=1,0.4", "").unwrap());
    assert!(matches!(
        sweep::run(&Backend::Cpu, &o2),
        Err(SweepError::Mismatch(_))
    ));
}

/// Regression (a requeued job): a second `sweep --resume` on a folder while the first still runs
/// is refused with the holder's PID and exit 2, and the first finishes with every row.
#[test]
#[ignore = "slow: run with --include-ignored"]
fn two_concurrent_runs_on_one_folder() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    let mut first = std::process::Command::new(&bin)
        .args(["sweep", "--backend", "cpu", "--res", "160", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    // Wait until the first run holds the folder (its PID is in the lock file).
    let lock = out.join(dexmap::output::io::LOCK_FILE);
    let pid = first.id().to_string();
    let start = std::time::Instant::now();
    while std::fs::read_to_string(&lock).map_or(true, |s| s.trim() != pid) {
        assert!(
            start.elapsed().as_secs() < 60,
            "the first run never took the lock"
        );
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    let second = dexmap()
        .args([
            "sweep",
            "--backend",
            "cpu",
            "--res",
            "160",
            "--resume",
            "--out",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let still_running = first.try_wait().unwrap().is_none();
    assert_exit(&second, 2, &["in use", &pid]);
    assert!(
        still_running,
        "the first run ended before the second was tried; slow the first down"
    );
    assert!(first.wait().unwrap().success());
    assert_eq!(sweep::lines(&out.join(sweep::RESULTS)).unwrap().len(), 1569);
    // Once the first has ended, the folder is free again (no stale lock).
    run_ok(
        dexmap()
            .args([
                "sweep",
                "--backend",
                "cpu",
                "--res",
                "160",
                "--resume",
                "--out",
            ])
            .arg(&out),
    );
}

/// The type a reader infers for a CSV column (the way pandas and polars do).
fn column_types(path: &Path) -> Vec<(String, &'static str)> {
    let mut rdr = csv::Reader::from_path(path).unwrap();
    let head: Vec<String> = rdr.headers().unwrap().iter().map(str::to_string).collect();
    let mut kinds: Vec<&'static str> = vec!["int"; head.len()];
    for rec in rdr.records() {
        for (k, v) in kinds.iter_mut().zip(rec.unwrap().iter()) {
            let this = if v == "true" || v == "false" {
                "bool"
            } else if v.parse::<i64>().is_ok() {
                "int"
            } else if v.parse::<f64>().is_ok() {
                "float"
            } else {
                "str"
            };
            // int widens to float; anything else mixed is a string column.
            *k = match (*k, this) {
                (a, b) if a == b => a,
                ("int", "float") | ("float", "int") => "float",
                _ => "str",
            };
        }
    }
    head.into_iter().zip(kinds).collect()
}

/// Lengths and angles came out as integers when whole ("2", not "2.0"), so two sweeps had
/// different column types; every real-valued column is now a float in every sweep. sweep.json
/// names the axes and writes filters as the user wrote them, and by_alpha names its designs.
#[test]
fn csv_column_types_do_not_depend_on_the_values() {
    let whole = "a = [2, 3]\nb = [1]\nl = [4]\nalpha = [60, 90]\nstroke = 2\nres = 12\n";
    let fractional =
        "a = [2.5, 3.5]\nb = [0.5]\nl = [3.5]\nalpha = [62.5]\nstroke = 1.5\nres = 12\n";
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    for (dir, text) in [(&a, whole), (&b, fractional)] {
        let mut o = options(dir.path());
        o.grid = SweepGrid::from_toml(text, "g.toml").unwrap();
        o.resolution = 12;
        sweep::run(&Backend::Cpu, &o).unwrap();
    }
    let (ta, tb) = (
        column_types(&a.path().join(sweep::RESULTS)),
        column_types(&b.path().join(sweep::RESULTS)),
    );
    assert_eq!(ta, tb);
    let kind = |name: &str| ta.iter().find(|(n, _)| n == name).unwrap().1;
    for real in [
        "a",
        "b",
        "l",
        "alpha_deg",
        "stroke",
        "cone_deg",
        "volume",
        "cyl_diameter",
    ] {
        assert_eq!(kind(real), "float", "{real}");
    }
    assert_eq!(kind("feasible_voxels"), "int");
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.path().join(sweep::META)).unwrap()).unwrap();
    assert_eq!(meta["grid"]["filters"][0], "b < a");
    assert_eq!(
        meta["grid"]["axes"]["alpha"],
        serde_json::json!([60.0, 90.0])
    );
    let s = summary(a.path());
    assert!(s.by_alpha.iter().all(|x| x.best_gdi_design < 4));
}

/// With --res 192 the 1568-design sweep ran as one batch, so its bar never moved and Ctrl-C at
/// 3 s stopped only at the end, leaving no summary. Batches now take about half a second: a
/// SIGINT ends the run within a few seconds, with the summary and plots of what finished,
/// marked partial.
#[test]
fn sigint_on_a_long_sweep_stops_promptly_with_a_partial_summary() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("run");
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    let mut child = std::process::Command::new(&bin)
        .args(["sweep", "--backend", "cpu", "--res", "192", "--out"])
        .arg(&out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let results = out.join(sweep::RESULTS);
    let t = std::time::Instant::now();
    while std::fs::read_to_string(&results).map_or(0, |s| s.lines().count()) < 3 {
        assert!(t.elapsed().as_secs() < 60, "sweep wrote no rows");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    let sent = std::time::Instant::now();
    std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    let status = child.wait().unwrap();
    let took = sent.elapsed().as_secs_f64();
    assert_eq!(status.code(), Some(130));
    assert!(
        took < 8.0,
        "the sweep took {took:.1} s to stop after SIGINT"
    );
    let s = summary(&out);
    assert!(s.partial, "the summary is not marked partial");
    assert!(s.designs > 0 && s.designs < 1568, "{} designs", s.designs);
    assert!(out.join("gdi_vs_sur.png").exists());
}

/// `--tol 0.005` from res 32 on the default grid confirms, for every weight, the optimum that a
/// full res-256 sweep names (run once to pin them: d53 for w_d ≤ 0.5, d364 for 0.6 and d596 from
/// 0.7 on; that sweep took 191 s on the 2-core VM), at a resolution of at most 256, with far fewer
/// evaluations than a quarter of the grid.
#[test]
fn tol_confirms_the_optima_of_a_res_256_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    dexmap()
        .args([
            "sweep",
            "--backend",
            "cpu",
            "--res",
            "32",
            "--tol",
            "0.005",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let summary: Summary =
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap();
    assert_eq!(summary.tol, Some(0.005));
    assert_eq!(summary.confirmed.len(), 11);
    for c in &summary.confirmed {
        let res_256 = if c.wd <= 0.5 {
            53
        } else if c.wd < 0.65 {
            364
        } else {
            596
        };
        assert_eq!(c.design, res_256, "w_d {}", c.wd);
        assert!((32..=256).contains(&c.resolution), "{c:?}");
        assert!(c.separated || c.mixed_err <= 0.005 * c.mixed, "{c:?}");
        assert!(c.settled, "{c:?}");
        assert!(c.evaluations < 1568 / 4, "{c:?}");
    }
    // Where the grid pass's leader was not clear, a finer resolution settled it.
    assert!(summary.confirmed.iter().any(|c| c.resolution > 32));
}

/// The 3-PUU's results are those it gave before the mechanism architecture (issue 12), bit for
/// bit: the default sweep at res 24 on the CPU, every voxel evaluated (`--no-symmetry`), hashes (FNV-1a over results.csv without the run
/// columns) to the value the binary of commit ffbee7e gave. If a change moves it on purpose,
/// say why in the commit and pin the new value; if not, the change altered the 3-PUU's numbers.
/// Re-pinned once, for 1/κ in SIMD lanes with a polynomial for cos(acos(r)/3) (issue 13): against
/// the binary before it, no count, volume or optimum moved; GDI, the mixed indices and the
/// regions' 1/κ moved by at most 4.4e-14 relative, the GDI error by 4.5e-13. Re-pinned a second
/// time for the boundary trigger of the error estimates (issue 9: the voxels refined are those
/// with a 6-neighbour of the other class, not those the near test flags): against the binary
/// before it, only the error columns (931 of 1568 rows) and 18 designs' under-resolved flag moved;
/// every count, volume, GDI, region and optimum is the same. Re-pinned a third time for the rule
/// that a design whose home pose is feasible is never empty (issue 24): against the binary before
/// it, only the under-resolved flag of the 15 designs with l = a − b (a workspace of no volume,
/// no feasible voxel) moved, false to true; every other cell is the same.
/// The `mechanism` and `unit` columns and the empty cells of metrics a design does not have
/// (issue 24) changed the file but no number: the old pin holds for the file as it was written
/// before (those columns dropped, an empty cell read as the 0 it was), and a second pin guards
/// the file as it is written now.
#[test]
fn the_3puu_results_are_unchanged_by_the_mechanism_architecture() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    dexmap()
        .args([
            "sweep",
            "--backend",
            "cpu",
            "--res",
            "24",
            "--quiet",
            "--no-symmetry",
            "--out",
        ])
        .arg(&out)
        .assert()
        .success();
    let mut rdr = csv::Reader::from_path(out.join(sweep::RESULTS)).unwrap();
    let head = rdr.headers().unwrap().clone();
    let keep: Vec<usize> = (0..head.len())
        .filter(|&i| !RUN_COLUMNS.contains(&&head[i]))
        .collect();
    // The file as written before issue 24: without `mechanism` and `unit`, a missing metric
    // written as 0 (an integer column's as "0").
    let before: Vec<usize> = keep
        .iter()
        .copied()
        .filter(|&i| !["mechanism", "unit"].contains(&&head[i]))
        .collect();
    let zero = |i: usize| {
        if ["nx", "ny", "nz"].contains(&&head[i]) {
            "0"
        } else {
            "0.0"
        }
    };
    let mut text = String::new();
    let mut old = String::new();
    let line = |out: &mut String, cells: Vec<&str>| {
        out.push_str(&cells.join(","));
        out.push('\n');
    };
    line(&mut text, keep.iter().map(|&i| &head[i]).collect());
    line(&mut old, before.iter().map(|&i| &head[i]).collect());
    for r in rdr.records() {
        let r = r.unwrap();
        line(&mut text, keep.iter().map(|&i| &r[i]).collect());
        let cell = |i: usize| if r[i].is_empty() { zero(i) } else { &r[i] };
        line(&mut old, before.iter().map(|&i| cell(i)).collect());
    }
    let fnv = |t: &str| {
        t.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| {
            (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
        })
    };
    assert_eq!(old.len(), 1_327_929);
    assert_eq!(
        fnv(&old),
        0x6888_c6fc_23a2_1f0e,
        "results.csv's numbers changed"
    );
    assert_eq!(text.len(), 1_314_672, "results.csv changed");
    assert_eq!(fnv(&text), 0x4608_6901_1725_55db, "results.csv changed");
}

/// A grid file may set the under-resolved thresholds and `tol`; the flags override them.
#[test]
fn grid_files_set_min_voxels_max_rel_error_and_tol() {
    let dir = tempfile::tempdir().unwrap();
    let grid = dir.path().join("g.toml");
    std::fs::write(
        &grid,
        "a = [2, 3]\nb = 1\nl = [3, 4]\nalpha = [45, 75]\nmin_voxels = 1000000\ntol = 0.5\n",
    )
    .unwrap();
    let run = |out: &str, extra: &[&str]| -> Summary {
        let out = dir.path().join(out);
        dexmap()
            .arg("sweep")
            .arg(&grid)
            .args(["--backend", "cpu", "--res", "16", "--quiet", "--out"])
            .arg(&out)
            .args(extra)
            .assert()
            .success();
        serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap()).unwrap()
    };
    let from_file = run("file", &[]);
    assert_eq!(from_file.under_resolved, from_file.non_empty);
    assert_eq!(from_file.tol, Some(0.5));
    let flags = run("flags", &["--min-voxels", "1", "--max-rel-error", "1"]);
    assert_eq!(flags.under_resolved, 0);
    std::fs::write(&grid, "max_rel_error = 2\n").unwrap();
    exits(
        dexmap()
            .arg("sweep")
            .arg(&grid)
            .args(["--backend", "cpu", "--out"])
            .arg(dir.path().join("bad")),
        2,
        &["max_rel_error must be 0 < max_rel_error <= 1"],
    );
}

/// `merge --tol` confirms the optima over the merged results: the same as one unsharded
/// `sweep --tol`, each confirmation naming the backend that made it.
#[test]
fn merge_with_tol_confirms_like_one_sweep() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        run_ok(dexmap().args(args).arg("--quiet").current_dir(dir.path()));
    };
    let pass = ["--backend", "cpu", "--res", "24"];
    let tol = ["--tol", "0.01", "--max-res", "48"];
    run(&[&["sweep", "--out", "whole"][..], &pass, &tol].concat());
    run(&[&["sweep", "--out", "s1", "--shard", "1/2"][..], &pass].concat());
    run(&[&["sweep", "--out", "s2", "--shard", "2/2"][..], &pass].concat());
    run(&[
        &["merge", "s1", "s2", "--out", "merged", "--backend", "cpu"][..],
        &tol,
    ]
    .concat());
    let confirmed = |folder: &str| {
        let text = std::fs::read_to_string(dir.path().join(folder).join(sweep::SUMMARY)).unwrap();
        let v: serde_json::Value = serde_json::from_str(&text).unwrap();
        v["confirmed"].clone()
    };
    let (whole, merged) = (confirmed("whole"), confirmed("merged"));
    assert!(whole.as_array().is_some_and(|a| !a.is_empty()), "{whole}");
    assert_eq!(whole, merged);
    for c in merged.as_array().unwrap() {
        assert!(c["backend"].as_str().unwrap().starts_with("cpu"), "{c}");
    }
    // Without a tolerance the merge evaluates nothing and confirms nothing.
    run(&["merge", "s1", "s2", "--out", "plain"]);
    assert!(confirmed("plain").as_array().is_none_or(|a| a.is_empty()));
}
