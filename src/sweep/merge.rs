//! `dexmap merge`: shard folders joined into what one unsharded run writes (rows merged by index
//! in one streaming pass, each checked against its grid design), then the same summary, plots
//! and confirmations.

use super::*;

/// How `merge` joins shard folders.
#[derive(Debug, Clone, Copy)]
pub struct MergeOptions {
    /// Overwrite results already in the output folder (never a shard folder).
    pub force: bool,
    /// Merge the shards that are there even if some are missing or unfinished (marked partial).
    pub allow_partial: bool,
    /// The plots' format (default: the shards').
    pub plot_format: Option<crate::output::plots::PlotFormat>,
    /// Confirm the optima over the merged results to this tolerance (default: the grid file's
    /// `tol`, if it sets one), up to `max_res`.
    pub tol: Option<f64>,
    pub max_res: u32,
    /// Merge shards (or rows) computed on different kinds of backend: GPU f32 with CPU f64.
    pub mixed_backends: bool,
}

impl Default for MergeOptions {
    fn default() -> Self {
        MergeOptions {
            force: false,
            allow_partial: false,
            plot_format: None,
            tol: None,
            max_res: 256,
            mixed_backends: false,
        }
    }
}

/// Joins shard folders into `out`: rows merged by index (each shard file is in index order), then
/// the same summary and plots as one unsharded run. With a tolerance ([`MergeOptions::tol`],
/// else the grid file's `tol`), the optima are confirmed over the merged results as `sweep
/// --tol` does (each shard's own confirmation saw only its designs), on the backend `select`
/// gives (asked for only then).
pub fn merge(
    select: impl FnOnce() -> Result<Backend, crate::gpu::GpuError>,
    dirs: &[PathBuf],
    out: &Path,
    options: &MergeOptions,
) -> Result<SweepReport, SweepError> {
    let &MergeOptions {
        force,
        allow_partial,
        plot_format,
        tol: confirm,
        max_res,
        mixed_backends,
    } = options;
    let start = std::time::Instant::now();
    if dirs.is_empty() {
        return Err(SweepError::Mismatch(
            "merge needs at least one folder".into(),
        ));
    }
    let same_folder = |d: &PathBuf| match (fs::canonicalize(d), fs::canonicalize(out)) {
        (Ok(a), Ok(b)) => a == b,
        _ => false,
    };
    if dirs.iter().any(same_folder) {
        return Err(SweepError::Mismatch(format!(
            "--out {} is one of the shard folders; merge into a new folder",
            out.display()
        )));
    }
    let existing = Some(out.join(RESULTS))
        .filter(|p| p.exists())
        .or_else(|| outputs_in(out));
    if let (false, Some(old)) = (force, existing) {
        return Err(SweepError::Mismatch(format!(
            "{} exists: pass --force to overwrite it, or choose another --out",
            old.display()
        )));
    }
    let mut metas = Vec::new();
    for d in dirs {
        let p = d.join(META);
        let m: SweepMeta =
            serde_json::from_slice(&fs::read(&p).map_err(input_err(&p))?).map_err(|e| {
                SweepError::Csv {
                    path: p.display().to_string(),
                    message: e.to_string(),
                }
            })?;
        if m.split_by_older_rule() {
            return Err(m.older_rule_refusal(d));
        }
        if let Some(first) = metas.first() {
            if !m.same_sweep(first) {
                let differ = m.differences(first);
                return Err(SweepError::Mismatch(format!(
                    "{} holds another sweep than {} ({}: {})",
                    d.display(),
                    dirs[0].display(),
                    if differ.len() == 1 {
                        "this setting differs"
                    } else {
                        "these settings differ"
                    },
                    differ.join("; ")
                )));
            }
        }
        if let (Some(first), false) = (metas.first(), mixed_backends) {
            if let (Some(a), Some(b)) = (&m.backend, &first.backend) {
                if a != b {
                    return Err(SweepError::Mismatch(format!(
                        "{} was computed on {} and {} on {}: merging would mix f32 (gpu) and f64 (cpu) rows (pass --mixed-backends to allow it)",
                        d.display(),
                        kind_text(a),
                        dirs[0].display(),
                        kind_text(b)
                    )));
                }
            }
        }
        metas.push(m);
    }
    // A merge that may re-evaluate (--tol, a requirement's confirmation) must do so as the
    // shards' rows were evaluated.
    let may_evaluate =
        confirm.or(metas[0].grid.tol).is_some() || metas[0].rows.regions.require.is_some();
    if let Some(on) = metas
        .iter()
        .find_map(|m| m.symmetry)
        .filter(|&on| may_evaluate && on != crate::symmetry::enabled())
    {
        return Err(SweepError::Mismatch(format!(
            "the shards were evaluated with symmetry {} but this merge would re-evaluate designs (--tol or the requirement's confirmation) with symmetry {}: {}",
            symmetry_text(on),
            symmetry_text(!on),
            if on {
                "run merge without --no-symmetry"
            } else {
                "pass --no-symmetry to merge too"
            }
        )));
    }
    // The folders must be exactly shards 1..n of one split, each finished.
    let split = |m: &SweepMeta| m.shard.map_or((1, 1), |s| (s.k, s.n));
    let n = split(&metas[0]).1;
    let mut seen: std::collections::BTreeMap<u64, &PathBuf> = Default::default();
    let mut problems = Vec::new();
    for (d, m) in dirs.iter().zip(&metas) {
        let (k, nk) = split(m);
        if nk != n {
            return Err(SweepError::Mismatch(format!(
                "{} is shard {k}/{nk} but {} is shard {}/{n}: shards of different splits cannot be merged",
                d.display(),
                dirs[0].display(),
                split(&metas[0]).0
            )));
        }
        if let Some(other) = seen.insert(k, d) {
            return Err(SweepError::Mismatch(format!(
                "shard {k}/{n} is given twice: {} and {}",
                other.display(),
                d.display()
            )));
        }
        if !m.finished {
            problems.push(format!(
                "shard {k}/{n} in {} is unfinished (finish it with `dexmap sweep --resume`)",
                d.display()
            ));
        }
    }
    problems.extend(
        (1..=n)
            .filter(|k| !seen.contains_key(k))
            .map(|k| format!("shard {k}/{n} is missing")),
    );
    if !problems.is_empty() && !allow_partial {
        return Err(SweepError::Mismatch(format!(
            "{} (--allow-partial merges what is there and marks the result partial)",
            problems.join("; ")
        )));
    }
    fs::create_dir_all(out).map_err(io_err(out))?;
    let _lock = crate::output::io::FolderLock::acquire(out)?;
    super::check_output_names(out, plot_format.unwrap_or(metas[0].plot_format))?;
    // k-way merge by index; memory holds one row per shard.
    let mut readers = Vec::new();
    let mut header = None;
    for d in dirs {
        let p = d.join(RESULTS);
        let (r, h) = open_results(&p, true)?;
        if header.get_or_insert_with(|| h.clone()) != &h {
            return Err(SweepError::Mismatch(format!(
                "{} has other columns",
                p.display()
            )));
        }
        readers.push(r.into_records());
    }
    let header = header.expect("at least one folder");
    let width = header.len();
    let next = |r: &mut csv::StringRecordsIntoIter<fs::File>| -> Option<(u64, csv::StringRecord)> {
        r.next()
            .and_then(Result::ok)
            .filter(|rec| rec.len() == width)
            .and_then(|rec| Some((rec.get(0)?.parse().ok()?, rec)))
    };
    let mut heads: Vec<Option<(u64, csv::StringRecord)>> = readers.iter_mut().map(next).collect();
    let mut per_shard = vec![0u64; dirs.len()];
    let target = out.join(RESULTS);
    let mut rows = 0u64;
    let mut missing = Missing::default();
    let mut repeated: Vec<String> = Vec::new();
    let first = &metas[0];
    let check = results::RowCheck::new(&first.rows, &header);
    // The backend kind of each row, for folders whose sweep.json does not record it (or
    // records it wrongly): the first row's kind, and where it came from.
    let backend_col = header.iter().position(|h| h == "backend");
    let mut first_kind: Option<(&'static str, String, usize)> = None;
    let written = crate::output::io::write_atomic_with(&target, |file| -> Result<(), SweepError> {
        let mut w = csv::Writer::from_writer(file);
        w.write_record(&header).map_err(csv_error(&target))?;
        // The grid's designs, walked alongside the merged rows (both in index order): each row
        // is checked against the design at its index, and the indices no row has are missing.
        let mut designs = first.grid.designs();
        let mut last: Option<(u64, usize)> = None;
        let mut previous: Vec<Option<u64>> = vec![None; dirs.len()];
        while let Some(s) = (0..heads.len())
            .filter(|&s| heads[s].is_some())
            .min_by_key(|&s| heads[s].as_ref().map(|(i, _)| *i))
        {
            let (index, rec) = heads[s].take().expect("chosen among Some");
            let path = dirs[s].join(RESULTS);
            let line = rec.position().map_or(0, csv::Position::line);
            let bad = |message: String| SweepError::Csv {
                path: path.display().to_string(),
                message: format!("line {line}, {message}"),
            };
            if let (Some(c), false) = (backend_col, mixed_backends) {
                let kind = backend_kind(rec.get(c).unwrap_or(""));
                match &first_kind {
                    None => first_kind = Some((kind, rec[c].to_string(), s)),
                    Some((k, name, at)) if *k != kind => {
                        return Err(bad(format!(
                            "design {index} was computed on {} but a row of {} on {name}: merging would mix f32 (gpu) and f64 (cpu) rows (pass --mixed-backends to allow it)",
                            &rec[c],
                            dirs[*at].display()
                        )));
                    }
                    Some(_) => {}
                }
            }
            if let Some(p) = previous[s].filter(|&p| index <= p) {
                return Err(bad(format!(
                    "design {index} comes after design {p}: the rows are out of order or repeated (the file was edited)"
                )));
            }
            previous[s] = Some(index);
            per_shard[s] += 1;
            if let Some((_, other)) = last.filter(|&(i, _)| i == index) {
                // Refused after the pass, which also finds the design whose row it replaced.
                if repeated.len() < Missing::SHOWN {
                    repeated.push(format!(
                        "design {index} has a row in both {} and {}",
                        dirs[other].display(),
                        dirs[s].display()
                    ));
                }
                heads[s] = next(&mut readers[s]);
                continue;
            }
            loop {
                match designs.next() {
                    Some((i, _)) if i < index => missing.add(i),
                    Some((_, d)) => {
                        if let Some(why) = check.check(&rec, &d) {
                            return Err(bad(format!("design {index}: {why}")));
                        }
                        break;
                    }
                    None => {
                        return Err(bad(format!(
                            "design {index} is not in the grid, which has {} designs",
                            first.grid_designs
                        )))
                    }
                }
            }
            w.write_record(&rec).map_err(csv_error(&target))?;
            rows += 1;
            last = Some((index, s));
            heads[s] = next(&mut readers[s]);
        }
        for (i, _) in designs {
            missing.add(i);
        }
        w.flush().map_err(io_err(&target))
    });
    // A shard whose file holds fewer rows than it finished with was cut or edited afterwards.
    let short: Vec<String> = dirs
        .iter()
        .zip(&metas)
        .zip(&per_shard)
        .filter(|((_, m), &got)| m.finished && got != m.rows_written)
        .map(|((d, m), got)| {
            format!(
                "{} holds {got} complete rows but finished with {}",
                d.display(),
                m.rows_written
            )
        })
        .collect();
    let written = written.and_then(|()| {
        if !repeated.is_empty() {
            // Never a partial merge: a shard's file was edited, or the shards overlap.
            Err(SweepError::Mismatch(format!(
                "{}{} (a row was replaced by another design's, or the shards overlap)",
                repeated.join("; "),
                if missing.count > 0 {
                    format!("; {}", missing.describe())
                } else {
                    String::new()
                }
            )))
        } else if allow_partial {
            Ok(())
        } else if !short.is_empty() {
            Err(SweepError::Mismatch(short.join("; ")))
        } else if missing.count > 0 {
            Err(SweepError::Mismatch(format!(
                "{} (a row was deleted or replaced by another design's; --allow-partial merges the rest and marks the result partial)",
                missing.describe()
            )))
        } else {
            Ok(())
        }
    });
    if written.is_err() {
        // No unchecked result is left behind (nor a half-written temporary: see write_atomic_with).
        let _ = fs::remove_file(&target);
    }
    written?;
    let partial = rows < first.grid_designs;
    // The kinds of backend of the rows merged (several only with --mixed-backends).
    let mut kinds: Vec<&str> = metas
        .iter()
        .filter_map(|m| m.backend.as_deref())
        .flat_map(|k| k.split('+'))
        .collect();
    kinds.sort_unstable();
    kinds.dedup();
    let meta = SweepMeta {
        shard: None,
        shard_designs: first.grid_designs,
        // Finished only once the summary (and any confirmation, which an interrupt may stop)
        // is written: below.
        finished: false,
        rows_written: rows,
        partial,
        plot_format: plot_format.unwrap_or(first.plot_format),
        backend: (!kinds.is_empty()).then(|| kinds.join("+")),
        symmetry: metas.iter().find_map(|m| m.symmetry),
        ..first.clone()
    };
    write_atomic(
        &out.join(META),
        &serde_json::to_vec_pretty(&meta).expect("serialisable"),
    )?;
    if partial {
        problems.push(missing.describe());
        eprintln!(
            "dexmap: merged {rows} of {} designs (partial): {}",
            first.grid_designs,
            problems.join("; ")
        );
    }
    let after = AfterPass {
        refine: false,
        tol: confirm.or(first.grid.tol),
        max_res,
        confirm_required: !partial,
    };
    let backend = match (
        after.tol,
        after.confirm_required && first.rows.regions.require.is_some(),
    ) {
        (None, false) => Backend::Cpu,
        _ => select()?,
    };
    let report = finish_folder(&backend, out, &meta, after, 0, rows, start)?;
    let finished = SweepMeta {
        finished: !partial,
        ..meta
    };
    write_atomic(
        &out.join(META),
        &serde_json::to_vec_pretty(&finished).expect("serialisable"),
    )?;
    Ok(report)
}

/// "gpu (f32)", "cpu (f64)", "cpu+gpu (both)": a recorded backend kind, for messages.
fn kind_text(kind: &str) -> String {
    match kind {
        "gpu" => "gpu (f32)".into(),
        "cpu" => "cpu (f64)".into(),
        k => format!("{k} (f32 and f64 rows)"),
    }
}

/// The designs a merge found no row for: the first few and how many.
#[derive(Debug, Default)]
struct Missing {
    first: Vec<u64>,
    count: u64,
}

impl Missing {
    const SHOWN: usize = 8;

    fn add(&mut self, index: u64) {
        if self.first.len() < Self::SHOWN {
            self.first.push(index);
        }
        self.count += 1;
    }

    /// "no row for designs 5, 9 (2 in all)", the first few named.
    fn describe(&self) -> String {
        let shown: Vec<String> = self.first.iter().map(u64::to_string).collect();
        let more = if self.count > self.first.len() as u64 {
            ", ..."
        } else {
            ""
        };
        format!(
            "no row for design{} {}{more} ({} in all)",
            if self.count == 1 { "" } else { "s" },
            shown.join(", "),
            self.count
        )
    }
}
