//! Design sweeps: evaluate every design of a grid in large batches, stream one CSV row per design,
//! and summarise. Resumable (`--resume` skips the rows already written), shardable (`--shard k/n`
//! takes whole θ = 0 classes, see [`shard`]), and mergeable (`merge` joins shard folders into
//! what one unsharded run writes).

pub mod confirm;
pub mod error;
pub mod grid;
mod merge;
pub mod objective;
pub mod refine;
pub mod required;
pub mod results;
pub mod shard;
pub mod summary;
pub mod table;

use crate::backend::Backend;
use crate::design::Design;
use crate::evaluate::{evaluate_mechanisms, metrics_of};
use crate::mechanism::Mechanism;
use crate::metrics::Metrics;
use grid::SweepGrid;
pub use objective::{ranking_objective, Objective, RankingError};
use serde::{Deserialize, Serialize};
pub use shard::{Shard, ShardPlan, ShardRule};
use std::collections::HashMap;
use std::fs;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use summary::{Keep, Summary, SummaryBuilder};

// The error type and the results schema, at the paths they have always had.
pub use error::SweepError;
use error::{input_err, io_err};
pub use results::{
    candidate, candidate_of, for_each_row, header, RowSpec, RUN_COLUMNS, TEXT_COLUMNS,
};
use results::{csv_error, open_results, row};

pub use merge::{merge, MergeOptions};

pub const RESULTS: &str = "results.csv";
pub const META: &str = "sweep.json";
pub const SUMMARY: &str = "summary.json";

/// The default weights of a sweep: 0, 0.1, ..., 1.
pub fn default_weights() -> Vec<f64> {
    (0..=10).map(|i| f64::from(i) / 10.0).collect()
}

/// `sweep.json`: what a results folder holds, so that `--resume` and `merge` can check it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepMeta {
    pub grid: SweepGrid,
    pub resolution: u32,
    /// Weights, region settings and objective.
    #[serde(flatten)]
    pub rows: RowSpec,
    pub shard: Option<Shard>,
    /// How the sweep was split into shards: "classes" (whole θ = 0 classes); a folder without
    /// the field was split by index mod n, and is refused as a shard.
    #[serde(default = "ShardRule::unrecorded")]
    pub shard_rule: ShardRule,
    /// Designs of the whole grid, and of this shard.
    pub grid_designs: u64,
    pub shard_designs: u64,
    /// Set when the run finished: every design of the shard has its row.
    #[serde(default)]
    pub finished: bool,
    /// Rows in results.csv when the run finished.
    #[serde(default)]
    pub rows_written: u64,
    /// A merge of fewer than all shards (`merge --allow-partial`).
    #[serde(default)]
    pub partial: bool,
    /// Keep SUR > 1 designs in the optima (`--keep-sur-above-1`); a summary setting, not compared
    /// between folders.
    #[serde(default)]
    pub keep_sur_above_one: bool,
    /// Keep under-resolved designs in the optima (`--keep-under-resolved`); likewise.
    #[serde(default)]
    pub keep_under_resolved: bool,
    /// The plots' file format (`--format`); likewise.
    #[serde(default)]
    pub plot_format: crate::output::plots::PlotFormat,
    /// The kind of evaluator of the rows: "cpu" (f64) or "gpu" (f32), or "cpu+gpu" where
    /// `--resume --mixed-backends` added rows of the other kind; absent in a folder of an older
    /// version. `merge` refuses to mix kinds without `--mixed-backends`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub backend: Option<String>,
    /// Whether the evaluators used the mirror symmetry (false: `--no-symmetry`, which may move
    /// a count by a voxel within rounding of a limit); absent in a folder of an older version.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub symmetry: Option<bool>,
}

/// The kind of a backend by its name (`Backend::name`, a row's `backend` cell): "gpu" (f32) or
/// "cpu" (f64).
pub fn backend_kind(name: &str) -> &'static str {
    if name.starts_with("gpu") {
        "gpu"
    } else {
        "cpu"
    }
}

/// "on" or "off (--no-symmetry)", for messages.
fn symmetry_text(on: bool) -> &'static str {
    if on {
        "on"
    } else {
        "off (--no-symmetry)"
    }
}

impl SweepMeta {
    /// What differs between two folders' settings, for messages ("resolution 64 vs 96").
    fn differences(&self, other: &SweepMeta) -> Vec<String> {
        let mut d = Vec::new();
        if self.grid != other.grid {
            d.push("the grid".to_string());
        }
        if self.resolution != other.resolution {
            d.push(format!(
                "resolution {} vs {}",
                self.resolution, other.resolution
            ));
        }
        if self.rows.weights != other.rows.weights {
            d.push(format!(
                "weights {:?} vs {:?}",
                self.rows.weights, other.rows.weights
            ));
        }
        if self.rows.regions != other.rows.regions || self.rows.objective != other.rows.objective {
            d.push("region settings (--require, --min-inv-cond, --region-*, --minimize)".into());
        }
        if self.rows.trust != other.rows.trust {
            d.push("under-resolved thresholds (--min-voxels, --max-rel-error)".into());
        }
        if let Some((a, b)) = self.symmetry_differs(other) {
            d.push(format!(
                "symmetry {} vs {}",
                symmetry_text(a),
                symmetry_text(b)
            ));
        }
        if self.shard != other.shard {
            let show =
                |s: Option<Shard>| s.map_or("none".to_string(), |s| format!("{}/{}", s.k, s.n));
            d.push(format!(
                "shard {} vs {}",
                show(self.shard),
                show(other.shard)
            ));
        }
        d
    }

    /// Whether the folder is a shard split by an older rule than this version's: its rows are
    /// not the designs this version gives the shard (one shard of one is all designs anyway).
    fn split_by_older_rule(&self) -> bool {
        self.shard.is_some_and(|s| s.n > 1) && self.shard_rule != ShardRule::Classes
    }

    /// The refusal of a folder split by an older rule.
    fn older_rule_refusal(&self, folder: &Path) -> SweepError {
        let s = self
            .shard
            .map_or(String::new(), |s| format!(" {}/{}", s.k, s.n));
        SweepError::Mismatch(format!(
            "{} holds shard{s} of a sweep split by an older rule (designs by index mod n); shards now take whole θ = 0 classes, so its rows are not this version's shard: re-run every shard of that sweep (`dexmap sweep --shard k/n --force`, or into new folders) and merge those",
            folder.display()
        ))
    }

    /// The two symmetry settings where both folders record one and they differ.
    fn symmetry_differs(&self, other: &SweepMeta) -> Option<(bool, bool)> {
        match (self.symmetry, other.symmetry) {
            (Some(a), Some(b)) if a != b => Some((a, b)),
            _ => None,
        }
    }

    /// Whether two folders hold parts of the same sweep, evaluated the same way (the backend's
    /// kind apart: `merge --mixed-backends` may mix it).
    fn same_sweep(&self, other: &SweepMeta) -> bool {
        self.grid == other.grid
            && self.resolution == other.resolution
            && self.rows == other.rows
            && self.symmetry_differs(other).is_none()
    }
}

/// Options of one sweep run.
pub struct SweepOptions {
    pub grid: SweepGrid,
    pub out: PathBuf,
    pub resolution: u32,
    /// Weights, region settings and objective of the rows.
    pub rows: RowSpec,
    pub resume: bool,
    pub force: bool,
    pub shard: Option<Shard>,
    /// Designs per backend call; memory is bounded by this, not by the size of the sweep.
    pub batch: usize,
    /// Evaluate each θ = 0 class (same a - b, l, α, Δd, η) once.
    pub share_classes: bool,
    pub refine: bool,
    /// `--tol`: confirm each optimum at the resolution it needs, up to `max_res`.
    pub tol: Option<f64>,
    pub max_res: u32,
    /// Let `--resume` add rows from another kind of backend than the rows already there.
    pub mixed_backends: bool,
    /// Size batches by time (about half a second each, at most `batch` designs) rather than
    /// always `batch` designs.
    pub adaptive_batches: bool,
    /// Keep SUR > 1 designs in the optima, the Pareto front and `--refine`.
    pub keep_sur_above_one: bool,
    /// Keep under-resolved designs there too.
    pub keep_under_resolved: bool,
    /// The plots' file format.
    pub plot_format: crate::output::plots::PlotFormat,
    /// Stop after this many designs (tests use it to simulate an interruption).
    pub stop_after: Option<u64>,
}

/// Set by Ctrl-C / SIGTERM; the sweep stops after the batch in flight.
pub static INTERRUPTED: AtomicBool = AtomicBool::new(false);

/// Evaluations of θ = 0 classes (same a − b, l, α, Δd, η: bit-identical mechanisms, see
/// `Mechanism::new`) kept across the batches of one run, so that small batches (for a moving
/// progress bar and a prompt Ctrl-C) lose none of the sharing. Bounded: cleared when full.
#[derive(Default)]
pub struct ClassCache {
    done: HashMap<crate::mechanism::ClassKey, crate::evaluate::Evaluated>,
    /// Mechanisms evaluated through this cache (each class once, each design without a class).
    evaluations: u64,
}

impl ClassCache {
    /// Mechanisms evaluated so far (what the sharing saved is the designs minus this).
    pub fn evaluations(&self) -> u64 {
        self.evaluations
    }
}

/// The time an adaptive batch aims at.
const BATCH_SECONDS: f64 = 0.5;

/// Classes a cache holds before it starts over (each a few hundred bytes).
const CLASS_CACHE_LIMIT: usize = 1 << 16;

/// The mechanism's exact class sharing, where it has one (`crate::mechanism::class_key`).
fn class_key(d: &Design) -> Option<crate::mechanism::ClassKey> {
    crate::mechanism::class_key(d)
}

/// Evaluates a batch of designs. With `share_classes`, designs of one exact class (for the
/// 3-PUU: θ = 0 and the same (a - b, l, α, Δd, η)) have bit-identical models, so one evaluation
/// serves the whole class; V*, SUR and the mixed index are then computed per design.
pub fn evaluate_batch(
    backend: &Backend,
    designs: &[Design],
    resolution: u32,
    spec: &RowSpec,
    share_classes: bool,
) -> Result<Vec<Metrics>, crate::gpu::GpuError> {
    evaluate_batch_cached(
        backend,
        designs,
        resolution,
        spec,
        share_classes,
        &mut ClassCache::default(),
    )
}

/// [`evaluate_batch`] with classes evaluated in earlier batches taken from `cache` (a design
/// that reuses one has `seconds` 0: it cost nothing).
pub fn evaluate_batch_cached(
    backend: &Backend,
    designs: &[Design],
    resolution: u32,
    spec: &RowSpec,
    share_classes: bool,
    cache: &mut ClassCache,
) -> Result<Vec<Metrics>, crate::gpu::GpuError> {
    let mechanisms: Vec<Mechanism> = designs.iter().map(Mechanism::new).collect();
    // Per design: a cached evaluation, or the index of its class among those evaluated now.
    enum Source {
        Cached(Box<crate::evaluate::Evaluated>),
        New(usize),
    }
    let mut source = Vec::with_capacity(designs.len());
    let mut unique: Vec<usize> = Vec::new();
    let mut seen: HashMap<crate::mechanism::ClassKey, usize> = HashMap::new();
    for (i, d) in designs.iter().enumerate() {
        let key = class_key(d).filter(|_| share_classes);
        if let Some(e) = key.and_then(|k| cache.done.get(&k)) {
            source.push(Source::Cached(Box::new(*e)));
            continue;
        }
        let class = match key {
            Some(k) => *seen.entry(k).or_insert_with(|| {
                unique.push(i);
                unique.len() - 1
            }),
            None => {
                unique.push(i);
                unique.len() - 1
            }
        };
        source.push(Source::New(class));
    }
    let reps: Vec<Mechanism> = unique.iter().map(|&i| mechanisms[i].clone()).collect();
    let evaluated = evaluate_mechanisms(backend, &reps, resolution, &spec.regions)?;
    cache.evaluations += reps.len() as u64;
    if share_classes {
        if cache.done.len() + unique.len() > CLASS_CACHE_LIMIT {
            cache.done.clear();
        }
        for (&i, e) in unique.iter().zip(&evaluated) {
            if let Some(k) = class_key(&designs[i]) {
                cache.done.insert(k, *e);
            }
        }
    }
    // A class's time is shared among its members in this batch, so that the seconds column adds up.
    let mut members = vec![0u32; unique.len()];
    for s in &source {
        if let Source::New(c) = s {
            members[*c] += 1;
        }
    }
    let name = backend.name();
    Ok(designs
        .iter()
        .zip(&mechanisms)
        .zip(&source)
        .map(|((d, m), s)| {
            let (mut e, class_seconds) = match s {
                Source::Cached(e) => (**e, e.seconds),
                Source::New(c) => (evaluated[*c], evaluated[*c].seconds),
            };
            e.seconds = match s {
                Source::Cached(_) => 0.0,
                Source::New(c) => e.seconds / f64::from(members[*c]),
            };
            let mut metrics = metrics_of(d, m, &e, e.resolution, &spec.weights, &name);
            metrics.judge(&spec.trust);
            // The voxels evaluated for the class over the time it took: a design that shared
            // its class's evaluation did not evaluate its voxels again.
            if let (Some(g), true) = (e.grid, class_seconds > 0.0) {
                metrics.voxels_per_second = g.total() as f64 / class_seconds;
            }
            metrics
        })
        .collect())
}

/// Whether a design's requirement, if it has one, is decided (holds or fails).
pub fn decided(m: &Metrics) -> bool {
    m.regions
        .required
        .is_none_or(|f| f.answer != crate::regions::Answer::Undecided)
}

/// Whether a design's figures meet `--tol`: V and GDI within `tol` (relative) and its
/// requirement, if any, decided; a workspace empty for certain has nothing to resolve, but one
/// whose home pose is feasible and that no voxel shows (thinner than a voxel) has V and GDI
/// unknown, not known to `tol`.
pub fn meets_tol(m: &Metrics, tol: f64) -> bool {
    if m.feasible_voxels == 0 {
        return !m.home_feasible;
    }
    m.errors.volume_rel <= tol && m.errors.gdi_rel <= tol && decided(m)
}

/// `eval --tol` for many designs: each evaluated at `resolution`, then the ones whose figures do
/// not meet `tol` ([`meets_tol`]) again at twice the resolution, and so on up to `max_res`.
/// Without `tol`, one evaluation. Each design's metrics come with whether it met `tol` (None
/// without one), in input order.
pub fn evaluate_to_tol(
    backend: &Backend,
    designs: &[Design],
    resolution: u32,
    tol: Option<f64>,
    max_res: u32,
    spec: &RowSpec,
    cache: &mut ClassCache,
) -> Result<Vec<(Metrics, Option<bool>)>, crate::gpu::GpuError> {
    let first = evaluate_batch_cached(backend, designs, resolution, spec, true, cache)?;
    let Some(tol) = tol else {
        return Ok(first.into_iter().map(|m| (m, None)).collect());
    };
    let mut out: Vec<Metrics> = first;
    let mut res = resolution;
    loop {
        // A workspace empty for certain meets any tol; one that no voxel shows yet (thinner
        // than a voxel) is tried finer, as any design that does not meet it.
        let open: Vec<usize> = (0..out.len())
            .filter(|&i| !meets_tol(&out[i], tol))
            .collect();
        if open.is_empty() || res >= max_res {
            break;
        }
        res = (res * 2).min(max_res);
        let again: Vec<Design> = open.iter().map(|&i| designs[i].clone()).collect();
        // `cache` holds evaluations at the first resolution: each finer one has its own.
        let finer = evaluate_batch(backend, &again, res, spec, true)?;
        for (i, m) in open.into_iter().zip(finer) {
            out[i] = m;
        }
    }
    Ok(out
        .into_iter()
        .map(|m| {
            let reached = meets_tol(&m, tol);
            (m, Some(reached))
        })
        .collect())
}

/// Writes `bytes` to `path` through a temporary name ([`crate::output::io::write_atomic`]).
fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), SweepError> {
    Ok(crate::output::io::write_atomic(path, bytes)?)
}

/// The summary of a results file.
pub fn summarise(
    path: &Path,
    resolution: u32,
    spec: &RowSpec,
    keep: Keep,
) -> Result<Summary, SweepError> {
    let mut b = SummaryBuilder::new(resolution, spec).keep(keep);
    let mut bad = None;
    for_each_row(path, |h, r| match candidate(h, r) {
        Some(c) => b.add(c),
        None => bad = bad.take().or(Some(r.iter().collect::<Vec<_>>().join(","))),
    })?;
    if let Some(line) = bad {
        return Err(SweepError::Csv {
            path: path.display().to_string(),
            message: format!("row with missing or invalid numbers: {line}"),
        });
    }
    Ok(b.finish())
}

/// What a finished run reports.
pub struct SweepReport {
    pub summary: Summary,
    pub evaluated: u64,
    /// Mechanisms the grid pass evaluated for them (a θ = 0 class once; 0 for a merge).
    pub evaluations: u64,
    pub skipped: u64,
    pub seconds: f64,
    pub plots: Vec<PathBuf>,
}

/// The first of a sweep's own files (besides results.csv) that exists in `folder`.
fn outputs_in(folder: &Path) -> Option<PathBuf> {
    [SUMMARY, META, "gdi_vs_sur.png", "best_vs_alpha.png"]
        .iter()
        .map(|n| folder.join(n))
        .find(|p| p.exists())
}

/// Each file a run or a merge writes into `out`, refused before any work where it is a folder, a
/// FIFO or a device (seen: a folder named gdi_vs_sur.png failed the run after its whole
/// evaluation, as "not a file name").
pub(crate) fn check_output_names(
    out: &Path,
    plot_format: crate::output::plots::PlotFormat,
) -> Result<(), SweepError> {
    let files = [RESULTS, SUMMARY, META].map(String::from);
    for name in files.into_iter().chain(plot_format.files()) {
        if let Some(why) = crate::output::io::unfit_output_file(&out.join(name)) {
            return Err(crate::output::io::LockError::Unfit(why).into());
        }
    }
    Ok(())
}

/// Runs a sweep into `opts.out`.
pub fn run(backend: &Backend, opts: &SweepOptions) -> Result<SweepReport, SweepError> {
    let start = std::time::Instant::now();
    fs::create_dir_all(&opts.out).map_err(io_err(&opts.out))?;
    // One run at a time in a folder: a second `--resume` would interleave its rows.
    let _lock = crate::output::io::FolderLock::acquire(&opts.out)?;
    check_output_names(&opts.out, opts.plot_format)?;
    let results = opts.out.join(RESULTS);
    let meta_path = opts.out.join(META);
    let combinations = opts.grid.combinations_total();
    if combinations > 10_000_000 {
        crate::notice(&format!(
            "dexmap: counting the designs among {combinations} combinations of the grid's values (about {:.0} s)",
            combinations as f64 / 1.5e8
        ));
    }
    let grid_designs = opts.grid.count();
    // A shard takes whole θ = 0 classes: one pass over the grid's designs decides which.
    let plan = opts.shard.map(|s| {
        if grid_designs > 1_000_000 {
            crate::notice(&format!(
                "dexmap: dividing the θ = 0 classes of {grid_designs} designs among {} shards (about {:.0} s)",
                s.n,
                grid_designs as f64 / 5e5
            ));
        }
        ShardPlan::new(&opts.grid, s.n)
    });
    let shard_designs = match (&plan, opts.shard) {
        (Some(p), Some(s)) => p.designs_in(s.k),
        _ => grid_designs,
    };
    // The designs of this run, numbered as in the whole grid, in index order.
    let this_run = || -> Box<dyn Iterator<Item = (u64, Design)> + '_> {
        match (&plan, opts.shard) {
            (Some(p), Some(s)) => Box::new(p.designs(s.k)),
            _ => Box::new(opts.grid.designs()),
        }
    };
    // About a kilobyte a row (some 80 columns of shortest round-trip numbers).
    let csv_mb = shard_designs as f64 * 1.0e-3;
    crate::notice(&format!(
        "dexmap: sweeping {shard_designs} designs{} at res {} on {} (results.csv about {})",
        opts.shard.map_or(String::new(), |s| format!(
            " (shard {}/{} of {grid_designs})",
            s.k, s.n
        )),
        opts.resolution,
        backend.name(),
        if csv_mb >= 1000.0 {
            format!("{:.1} GB", csv_mb / 1000.0)
        } else {
            format!("{csv_mb:.1} MB")
        }
    ));
    let mut meta = SweepMeta {
        grid: opts.grid.clone(),
        resolution: opts.resolution,
        rows: opts.rows.clone(),
        shard: opts.shard,
        shard_rule: ShardRule::Classes,
        grid_designs,
        shard_designs,
        finished: false,
        rows_written: 0,
        partial: false,
        keep_sur_above_one: opts.keep_sur_above_one,
        keep_under_resolved: opts.keep_under_resolved,
        plot_format: opts.plot_format,
        backend: Some(backend_kind(&backend.name()).to_string()),
        symmetry: Some(crate::symmetry::enabled()),
    };

    // What is already done: with --resume, the indices in the CSV (a cut-off last line dropped).
    let mut done = std::collections::HashSet::new();
    if results.exists() && opts.resume {
        let old: SweepMeta = serde_json::from_slice(
            &fs::read(&meta_path).map_err(input_err(&meta_path))?,
        )
        .map_err(|e| SweepError::Csv {
            path: meta_path.display().to_string(),
            message: e.to_string(),
        })?;
        if old.split_by_older_rule() {
            return Err(old.older_rule_refusal(&opts.out));
        }
        let differ = old.differences(&meta);
        if !differ.is_empty() {
            return Err(SweepError::Mismatch(format!(
                "{} holds another sweep ({}: {}); use another --out",
                opts.out.display(),
                if differ.len() == 1 {
                    "this setting differs"
                } else {
                    "these settings differ"
                },
                differ.join("; ")
            )));
        }
        let rows = checked_rows(&results, &opts.rows, &backend.name(), opts.mixed_backends)?;
        // Rows of the other kind kept (`--mixed-backends`): the folder holds both from now on.
        let kinds_before = old.backend.as_deref();
        if !rows.is_empty() && kinds_before.is_some_and(|k| Some(k) != meta.backend.as_deref()) {
            meta.backend = Some("cpu+gpu".to_string());
        }
        if rows.len() as u64 > shard_designs {
            return Err(SweepError::Csv {
                path: results.display().to_string(),
                message: format!(
                    "holds {} rows but the sweep has {shard_designs} designs (rows from another file?); start over with --force",
                    rows.len()
                ),
            });
        }
        // The rows must be the first designs of the shard, in order: rows are written batch by
        // batch in index order, so anything else is a file that was edited or mixed up.
        // Each row is also checked against the design it claims (one pass over the designs).
        let check =
            results::RowCheck::new(&opts.rows, &csv::StringRecord::from(header(&opts.rows)));
        for (n, (r, (want, design))) in rows.iter().zip(this_run()).enumerate() {
            let got: u64 = r[0].parse().expect("checked_rows parsed it");
            if let (true, Some(why)) = (got == want, check.check(r, &design)) {
                return Err(SweepError::Csv {
                    path: results.display().to_string(),
                    message: format!("line {}, {why}; start over with --force", n + 2),
                });
            }
            if got != want {
                return Err(SweepError::Csv {
                    path: results.display().to_string(),
                    message: format!(
                        "row {} is design {got}, but the sweep's row {} is design {want} (a row is missing, repeated or out of order); start over with --force",
                        n + 2,
                        n + 1
                    ),
                });
            }
        }
        // Rewrite the complete rows only, dropping a partial last line a kill may have left.
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(header(&opts.rows)).expect("in memory");
        for r in &rows {
            w.write_record(r).expect("in memory");
            done.insert(r[0].parse::<u64>().expect("checked_rows parsed it"));
        }
        write_atomic(&results, &w.into_inner().expect("in memory"))?;
    } else if results.exists() && !opts.force {
        return Err(SweepError::Mismatch(format!(
            "{} exists: pass --resume to finish that sweep, --force to start over, or another --out",
            results.display()
        )));
    } else {
        // A folder without results.csv may still hold another run's summary and plots.
        if let (false, Some(old)) = (opts.force, outputs_in(&opts.out)) {
            return Err(SweepError::Mismatch(format!(
                "{} exists: pass --force to replace it, or choose another --out",
                old.display()
            )));
        }
        // sweep.json first: a kill between the two leaves a folder `--resume` can take.
        write_atomic(
            &meta_path,
            &serde_json::to_vec_pretty(&meta).expect("serialisable"),
        )?;
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(header(&opts.rows)).expect("in memory");
        write_atomic(&results, &w.into_inner().expect("in memory"))?;
        let _ = fs::remove_file(opts.out.join(SUMMARY));
    }
    write_atomic(
        &meta_path,
        &serde_json::to_vec_pretty(&meta).expect("serialisable"),
    )?;

    let todo = shard_designs.saturating_sub(done.len() as u64);
    let bar = indicatif::ProgressBar::new(todo);
    if crate::QUIET.load(Ordering::Relaxed) {
        bar.set_draw_target(indicatif::ProgressDrawTarget::hidden());
    }
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{spinner} [{elapsed_precise}] {wide_bar} {pos}/{len} designs  {per_sec}  ETA {eta}",
        )
        .expect("valid template"),
    );
    let mut file = fs::OpenOptions::new()
        .append(true)
        .open(&results)
        .map_err(io_err(&results))?;
    let mut pending = this_run().filter(|(i, _)| !done.contains(i));
    let mut evaluated = 0u64;
    let columns = opts.rows.columns();
    let mut cache = ClassCache::default();
    // Batches sized by time: about half a second each, so that the bar moves and Ctrl-C is
    // honoured promptly whatever the resolution; never more than --batch designs (memory).
    let mut batch_size = if opts.adaptive_batches {
        opts.batch.min(4)
    } else {
        opts.batch
    };
    loop {
        let batch: Vec<(u64, Design)> = pending.by_ref().take(batch_size).collect();
        if batch.is_empty() {
            break;
        }
        let designs: Vec<Design> = batch.iter().map(|(_, d)| d.clone()).collect();
        let t = std::time::Instant::now();
        let metrics = evaluate_batch_cached(
            backend,
            &designs,
            opts.resolution,
            &opts.rows,
            opts.share_classes,
            &mut cache,
        )?;
        if opts.adaptive_batches {
            let took = t.elapsed().as_secs_f64().max(1e-4);
            let next = (batch.len() as f64 * BATCH_SECONDS / took).round() as usize;
            batch_size = next.clamp(1, (4 * batch.len()).max(1)).min(opts.batch);
        }
        let mut w = csv::Writer::from_writer(Vec::new());
        for ((i, _), m) in batch.iter().zip(&metrics) {
            w.write_record(row(*i, m, &columns)).expect("in memory");
        }
        // One write per batch, then flush: a kill leaves at most one partial line at the end.
        file.write_all(&w.into_inner().expect("in memory"))
            .and_then(|_| file.flush())
            .map_err(io_err(&results))?;
        evaluated += batch.len() as u64;
        bar.inc(batch.len() as u64);
        let stop = opts.stop_after.is_some_and(|n| evaluated >= n);
        let all_done = done.len() as u64 + evaluated >= shard_designs;
        if (INTERRUPTED.load(Ordering::SeqCst) || stop) && !all_done {
            bar.abandon();
            drop(file);
            // The summary and plots of what finished, marked partial (sweep.json stays
            // unfinished, so `merge` refuses the folder until `--resume` completes it).
            let partial = SweepMeta {
                partial: true,
                ..meta.clone()
            };
            // A failure here (a full disk) must not hide the interruption and its exit code.
            if let Err(e) = finish_folder(
                backend,
                &opts.out,
                &partial,
                AfterPass::default(),
                evaluated,
                done.len() as u64,
                start,
            ) {
                eprintln!("dexmap: the partial summary could not be written: {e}");
            }
            return Err(SweepError::Interrupted {
                done: done.len() as u64 + evaluated,
                total: shard_designs,
            });
        }
    }
    bar.finish_and_clear();
    drop(file);
    let mut report = finish_folder(
        backend,
        &opts.out,
        &meta,
        AfterPass {
            refine: opts.refine,
            tol: opts.tol,
            max_res: opts.max_res,
            confirm_required: true,
        },
        evaluated,
        done.len() as u64,
        start,
    )?;
    report.evaluations = cache.evaluations();
    // Only now is the folder a finished shard that `merge` takes.
    let finished = SweepMeta {
        finished: true,
        rows_written: done.len() as u64 + evaluated,
        ..meta
    };
    write_atomic(
        &meta_path,
        &serde_json::to_vec_pretty(&finished).expect("serialisable"),
    )?;
    Ok(report)
}

/// The rows of a results file to resume, checked: the header this run writes, every row
/// complete with parseable numbers (no NaN), and only the last line allowed to be cut short
/// (what a kill leaves). Rows from another kind of backend (CPU f64 against GPU f32) are refused
/// unless `mixed` is set.
fn checked_rows(
    path: &Path,
    spec: &RowSpec,
    backend: &str,
    mixed: bool,
) -> Result<Vec<csv::StringRecord>, SweepError> {
    let bad = |message: String| SweepError::Csv {
        path: path.display().to_string(),
        message,
    };
    if fs::metadata(path).map_err(input_err(path))?.len() == 0 {
        return Err(bad(
            "is empty (not even a header): remove it or start over with --force".into(),
        ));
    }
    let (mut rdr, head) = open_results(path, true)?;
    if head.iter().collect::<Vec<_>>() != header(spec) {
        return Err(bad(
            "has other columns than this sweep writes (another version or other settings); use another --out or --force".into(),
        ));
    }
    let mut records: Vec<Result<csv::StringRecord, csv::Error>> = rdr.records().collect();
    // A kill inside the last field leaves a line of full width but no newline: it is torn too.
    let ends_cleanly = fs::read(path)
        .map_err(input_err(path))?
        .last()
        .is_none_or(|&b| b == b'\n');
    if !ends_cleanly {
        records.pop();
    }
    let kind = backend_kind;
    let backend_col = head.iter().position(|h| h == "backend");
    let mut rows = Vec::new();
    for (n, rec) in records.iter().enumerate() {
        let last = n + 1 == records.len();
        let line = n + 2;
        let rec = match rec {
            Ok(r) if r.len() == head.len() => r,
            // A torn last line: a kill in the middle of a write.
            _ if last => break,
            _ => return Err(bad(format!("line {line} is not a complete row"))),
        };
        if rec[0].parse::<u64>().is_err() || candidate(&head, rec).is_none() {
            return Err(bad(format!(
                "line {line}, {}; start over with --force",
                results::refusal(&head, rec)
            )));
        }
        if let (Some(c), false) = (backend_col, mixed) {
            if kind(&rec[c]) != kind(backend) {
                return Err(bad(format!(
                    "line {line} was computed on {} and this run uses {backend}: resuming would mix f32 and f64 rows (pass --mixed-backends to allow it)",
                    &rec[c]
                )));
            }
        }
        rows.push(rec.clone());
    }
    Ok(rows)
}

/// What a run does after the grid pass: `--refine`, and `--tol` up to `--max-res`.
#[derive(Debug, Clone, Copy, Default)]
struct AfterPass {
    refine: bool,
    tol: Option<f64>,
    max_res: u32,
    /// Re-evaluate a requirement's answer at finer resolutions, up to `max_res`.
    confirm_required: bool,
}

/// Writes summary.json and the plots of a results folder (after a run or a merge).
fn finish_folder(
    backend: &Backend,
    out: &Path,
    meta: &SweepMeta,
    after: AfterPass,
    evaluated: u64,
    skipped: u64,
    start: std::time::Instant,
) -> Result<SweepReport, SweepError> {
    let results = out.join(RESULTS);
    let mut summary = summarise(
        &results,
        meta.resolution,
        &meta.rows,
        Keep {
            sur_above_one: meta.keep_sur_above_one,
            under_resolved: meta.keep_under_resolved,
        },
    )?;
    summary.partial = meta.partial;
    let keep = Keep {
        sur_above_one: meta.keep_sur_above_one,
        under_resolved: meta.keep_under_resolved,
    };
    summary.unit = meta.grid.unit.clone();
    summary.ratios = meta.grid.ratios;
    // The steps after the grid pass. Interrupted, the summary of what they had done is still
    // written, marked partial, and the plots with it (seen: no summary.json, and with --force
    // an earlier run's plots beside the new results.csv), before the interruption's error.
    let interrupted = match after_pass(backend, meta, after, &results, keep, &mut summary) {
        Ok(()) => None,
        Err(
            e @ (SweepError::InterruptedRefine { .. }
            | SweepError::InterruptedConfirm
            | SweepError::InterruptedTol),
        ) => {
            summary.partial = true;
            Some(e)
        }
        Err(e) => return Err(e),
    };
    required::flag_bounds(&mut summary, &meta.grid);
    let written = write_atomic(
        &out.join(SUMMARY),
        &serde_json::to_vec_pretty(&summary).expect("serialisable"),
    )
    .and_then(|()| {
        crate::output::plots::sweep_plots(&results, &summary, out, meta.plot_format).map_err(|e| {
            SweepError::Io {
                path: out.display().to_string(),
                cause: std::io::Error::other(e.to_string()),
            }
        })
    });
    let plots = match (interrupted, written) {
        (None, written) => written?,
        // A failure here (a full disk) must not hide the interruption and its exit code.
        (Some(e), Err(w)) => {
            eprintln!("dexmap: the partial summary could not be written: {w}");
            return Err(e);
        }
        (Some(e), Ok(_)) => return Err(e),
    };
    Ok(SweepReport {
        summary,
        evaluated,
        evaluations: 0,
        skipped,
        seconds: start.elapsed().as_secs_f64(),
        plots,
    })
}

/// The steps of a run after its grid pass, into `summary`: `--tol`'s confirmation of the optima,
/// `--refine`, a requirement's answer confirmed on finer grids and its refinement.
fn after_pass(
    backend: &Backend,
    meta: &SweepMeta,
    after: AfterPass,
    results: &Path,
    keep: Keep,
    summary: &mut Summary,
) -> Result<(), SweepError> {
    if let Some(tol) = after.tol {
        summary.confirmed = confirm::confirm_optima(
            backend,
            &meta.grid,
            results,
            meta.resolution,
            &meta.rows,
            keep,
            tol,
            after.max_res,
        )?;
        summary.tol = Some(tol);
    }
    // Refined designs get ids past the grid's: one per weight, then the requirement's search's
    // steps.
    let mut next_id = meta.grid_designs;
    if after.refine {
        summary.refined =
            refine::refine_optima(backend, &meta.grid, summary, meta.resolution, &meta.rows)?;
        for r in &mut summary.refined {
            r.design.index = next_id;
            next_id += 1;
        }
    }
    // A requirement's answer confirmed on finer grids (a shard leaves it to the merge, which
    // sees every design) ...
    let confirm = after.confirm_required && meta.shard.is_none();
    let max_res = after.max_res.max(meta.resolution);
    if confirm {
        let confirmation =
            required::confirm_required(backend, &meta.grid, summary, &meta.rows, max_res)?;
        if let Some(req) = &mut summary.required {
            req.confirmation = confirmation;
        }
    }
    // ... then `--refine` from the confirmed winner, at the resolution that confirmed it (every
    // step holding there), and its result confirmed on a finer grid in turn.
    if after.refine {
        let (start, resolution) = summary
            .required
            .as_ref()
            .map_or((None, meta.resolution), |r| {
                let at = r.winner_check().map_or(meta.resolution, |k| k.resolution);
                (r.winner().cloned(), at)
            });
        if let Some(start) = start {
            let mut refined = refine::refine_required(
                backend, &meta.grid, summary, &start, resolution, &meta.rows,
            )?;
            if let (true, Some(r), Some(c)) = (
                confirm,
                refined.as_mut(),
                summary
                    .required
                    .as_mut()
                    .and_then(|q| q.confirmation.as_mut()),
            ) {
                // Interrupted here, the requirement's answer is confirmed: what stopped is the
                // refinement's confirmation, and `--resume --refine` redoes it.
                required::confirm_refined(backend, &meta.rows, resolution, &r.path, next_id, c)
                    .map_err(|e| match e {
                        SweepError::InterruptedConfirm => SweepError::InterruptedRefine {
                            designs: meta.grid_designs,
                        },
                        e => e,
                    })?;
                // The refined design is the last step that held on the finer grid (the last
                // step itself when none did: its check says so).
                let k = c.refined_winner.map_or(0, |id| (id - next_id) as usize);
                if let Some((cand, _)) = r.path.get(k) {
                    r.design = cand.clone();
                    r.refined_objective = cand.get("objective");
                    r.design.index = next_id + k as u64;
                }
            } else if let Some(r) = refined.as_mut().filter(|r| !r.path.is_empty()) {
                r.design.index = next_id;
            }
            summary.refined_required = refined;
        }
    }
    Ok(())
}

/// Lines of a results file (for tests and tools): header first.
pub fn lines(path: &Path) -> std::io::Result<Vec<String>> {
    BufReader::new(fs::File::open(path)?).lines().collect()
}
