//! `dexmap eval`: one design (with `--tol`, at the resolution it needs), or many from
//! `--designs` (a CSV file or JSON lines, one row out per design).

use super::args::EvalArgs;
use super::report::metrics_table;
use super::settings::EvalSettings;
use super::InputError;
use crate::backend::Backend;
use crate::design::{show_number, Design, DesignInput};
use crate::mechanism::MechanismKind;
use crate::sweep::decided;
use anyhow::Result;

pub(super) fn eval(args: EvalArgs) -> Result<()> {
    if let Some(source) = &args.designs {
        return eval_many(&args, source);
    }
    let EvalSettings {
        design,
        regions,
        weights,
        trust,
        res,
        tol,
        max_res,
        backend,
        json,
    } = EvalSettings::from_args(&args)?;
    let backend = Backend::select(backend)?;
    let rows = crate::sweep::RowSpec {
        mechanism: design.mechanism,
        weights,
        regions,
        objective: None,
        trust,
    };
    let (metrics, reached) = crate::sweep::evaluate_to_tol(
        &backend,
        std::slice::from_ref(&design),
        res,
        tol,
        max_res,
        &rows,
        &mut crate::sweep::ClassCache::default(),
    )?
    .pop()
    .expect("one design in, one metrics out");
    if let (Some(tol), Some(false), 0) = (tol, reached, metrics.feasible_voxels) {
        crate::notice(&format!(
            "--tol {} not reached by --max-res {max_res}: no voxel of the grid shows the workspace there (thinner than a voxel), so V and GDI are unknown",
            show_number(tol)
        ));
    } else if let (Some(tol), Some(false)) = (tol, reached) {
        crate::notice(&format!(
            "--tol {} not reached by --max-res {}: V ± {:.2} %, GDI ± {:.2} % there{} (a higher --max-res may reach it)",
            show_number(tol),
            max_res,
            100.0 * metrics.errors.volume_rel,
            100.0 * metrics.errors.gdi_rel,
            if decided(&metrics) {
                ""
            } else {
                ", and the requirement still undecided"
            }
        ));
    }
    if json {
        let mut value = serde_json::to_value(&metrics)?;
        if let (Some(tol), Some(reached), Some(object)) = (tol, reached, value.as_object_mut()) {
            object.insert(
                "tol".into(),
                serde_json::json!({ "tol": tol, "max_res": max_res, "reached": reached }),
            );
        }
        outln!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        out!("{}", metrics_table(&metrics));
        if let (Some(tol), Some(reached)) = (tol, reached) {
            outln!(
                "{:<12} {} {} at res {}",
                "tol",
                show_number(tol),
                if reached {
                    "reached"
                } else {
                    "NOT reached by --max-res"
                },
                metrics.resolution
            );
        }
    }
    Ok(())
}

/// `eval --designs`: many designs in one batch, one CSV row or JSON line each, in order.
fn eval_many(args: &EvalArgs, source: &str) -> Result<()> {
    let text = if source == "-" {
        crate::read_stream_capped(std::io::stdin().lock(), crate::DESIGNS_CAP)
            .map_err(|e| InputError(format!("cannot read standard input: {e}")))?
    } else {
        crate::read_capped(std::path::Path::new(source), crate::DESIGNS_CAP)
            .map_err(|e| InputError(format!("cannot read {source}: {e}")))?
    };
    // The rows override the design given and its flags.
    let base = args.design.rows_base()?;
    let origin = if source == "-" {
        "standard input"
    } else {
        source
    };
    let designs = designs_of(&text, origin, &base, args.design.ratios)?;
    let spec = args.regions.spec(&base.regions)?;
    let backend = Backend::select(args.backend)?;
    // One table needs one set of columns: one mechanism per run.
    let mechanism = designs
        .first()
        .map_or(MechanismKind::default(), |d| d.mechanism);
    if let Some(other) = designs.iter().find(|d| d.mechanism != mechanism) {
        return Err(InputError(format!(
            "{origin}: design {} is a {} but the first is a {mechanism}: one run takes designs of one mechanism",
            other.name, other.mechanism
        ))
        .into());
    }
    let rows = crate::sweep::RowSpec {
        mechanism,
        weights: crate::metrics::unique_weights(&args.wd),
        regions: spec,
        objective: None,
        trust: args.trust.trust(),
    };
    let columns = rows.columns();
    if !args.json {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.write_record(crate::sweep::header(&rows))
            .expect("in memory");
        out!(
            "{}",
            String::from_utf8_lossy(&w.into_inner().expect("in memory"))
        );
    }
    let mut cache = crate::sweep::ClassCache::default();
    let mut index = 0u64;
    for chunk in designs.chunks(2048) {
        let metrics = crate::sweep::evaluate_batch_cached(
            &backend, chunk, args.res, &rows, true, &mut cache,
        )?;
        for m in &metrics {
            if args.json {
                outln!("{}", serde_json::to_string(m)?);
            } else {
                let mut w = csv::Writer::from_writer(Vec::new());
                let cells: Vec<String> = std::iter::once(index.to_string())
                    .chain(columns.iter().map(|c| (c.get)(m).text()))
                    .collect();
                w.write_record(&cells).expect("in memory");
                out!(
                    "{}",
                    String::from_utf8_lossy(&w.into_inner().expect("in memory"))
                );
            }
            index += 1;
        }
    }
    Ok(())
}

/// A JSON object's keys and values in the order written, duplicates kept (so that they can be
/// refused: a map would keep the last without a word).
struct Pairs(Vec<(String, serde_json::Value)>);

impl<'de> serde::Deserialize<'de> for Pairs {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Visit;
        impl<'de> serde::de::Visitor<'de> for Visit {
            type Value = Pairs;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                write!(f, "a JSON object")
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                mut map: A,
            ) -> Result<Pairs, A::Error> {
                let mut pairs = Vec::new();
                while let Some(entry) = map.next_entry::<String, serde_json::Value>()? {
                    pairs.push(entry);
                }
                Ok(Pairs(pairs))
            }
        }
        d.deserialize_map(Visit)
    }
}

/// The byte ranges of the elements of the JSON array `text` (already checked to parse).
fn array_elements(text: &str) -> Vec<std::ops::Range<usize>> {
    let (mut depth, mut in_string, mut escaped) = (0usize, false, false);
    let mut start: Option<usize> = None;
    let mut out = Vec::new();
    for (i, c) in text.char_indices() {
        if in_string {
            match (escaped, c) {
                (true, _) => escaped = false,
                (false, '\\') => escaped = true,
                (false, '"') => in_string = false,
                _ => {}
            }
            continue;
        }
        match c {
            '"' => in_string = true,
            '[' | '{' => depth += 1,
            _ => {}
        }
        if depth == 1 && (c == ',' || c == ']') {
            if let Some(s) = start.take() {
                out.push(s..i);
            }
        } else if depth >= 1 && start.is_none() && !c.is_whitespace() && !(depth == 1 && c == '[') {
            start = Some(i);
        }
        if c == ']' || c == '}' {
            depth = depth.saturating_sub(1);
        }
    }
    out
}

/// The designs of an `eval --designs` input, each row over `base`; errors name the line. A row
/// without a `ratios` value of its own takes `ratios` (the `--ratios` flag).
fn designs_of(text: &str, origin: &str, base: &DesignInput, ratios: bool) -> Result<Vec<Design>> {
    let keys = crate::design::row_keys();
    let bad = |line: usize, message: String| InputError(format!("{origin} line {line}: {message}"));
    let known = || format!("known: {}", keys.join(", "));
    // A key once per row: a second value would replace the first without a word.
    let once = |line: usize, fields: &[(String, String)]| -> Result<(), InputError> {
        crate::design::repeated_key(fields).map_or(Ok(()), |m| Err(bad(line, m)))
    };
    // Rows as (line, key → text value).
    let mut rows: Vec<(usize, Vec<(String, String)>)> = Vec::new();
    // A null is a value not given, as an empty CSV cell is.
    let fields_of = |pairs: Pairs| -> Vec<(String, String)> {
        pairs
            .0
            .into_iter()
            .filter(|(_, v)| !v.is_null())
            .map(|(k, v)| (k, v.as_str().map_or_else(|| v.to_string(), str::to_string)))
            .collect()
    };
    let trimmed = text.trim_start();
    if trimmed.starts_with('[') {
        // A JSON array of objects, one design each.
        if let Err(e) = serde_json::from_str::<Vec<serde_json::Value>>(text) {
            return Err(bad(
                e.line(),
                format!(
                    "not a JSON array of objects: {e} (or give one object per line: JSON lines)"
                ),
            )
            .into());
        }
        for range in array_elements(text) {
            let line = crate::design::line_column(text, range.start).0;
            let pairs: Pairs = serde_json::from_str(&text[range])
                .map_err(|e| bad(line, format!("not a JSON object: {e}")))?;
            let fields = fields_of(pairs);
            once(line, &fields)?;
            rows.push((line, fields));
        }
    } else if trimmed.starts_with('{') {
        for (n, line) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let pairs: Pairs = serde_json::from_str(line)
                .map_err(|e| bad(n + 1, format!("not a JSON object: {e}")))?;
            let fields = fields_of(pairs);
            once(n + 1, &fields)?;
            rows.push((n + 1, fields));
        }
    } else if !trimmed.is_empty() {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let head: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(1, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        // The first line names the columns: a file of values alone would be read as a header
        // with no rows.
        if let Some(k) = head
            .iter()
            .find(|k| !keys.contains(&k.strip_suffix("_deg").unwrap_or(k)))
        {
            return Err(bad(
                1,
                format!(
                    "`{k}` is not a key: the first line must be a header naming the keys of the columns ({})",
                    known()
                ),
            )
            .into());
        }
        let head_fields: Vec<(String, String)> =
            head.iter().map(|k| (k.clone(), String::new())).collect();
        once(1, &head_fields)?;
        // A record's own line, from the byte it starts at (seen: its count plus one, wrong
        // after a blank line or a cell of several lines; the reader's line count skips blank
        // lines too).
        let line_at = |byte: u64| {
            // The reader's position is where it began: before the blank lines it skipped.
            let start = text.as_bytes()[(byte as usize).min(text.len())..]
                .iter()
                .position(|&b| b != b'\n' && b != b'\r')
                .map_or(text.len(), |n| byte as usize + n);
            crate::design::line_column(text, start).0
        };
        let mut record = csv::StringRecord::new();
        loop {
            let line = line_at(rdr.position().byte());
            match rdr.read_record(&mut record) {
                Ok(false) => break,
                Ok(true) => {}
                Err(e) => {
                    let at = e.position().map_or(line, |p| line_at(p.byte()));
                    return Err(bad(at, e.to_string()).into());
                }
            }
            let line = record.position().map_or(line, |p| line_at(p.byte()));
            rows.push((
                line,
                head.iter()
                    .cloned()
                    .zip(record.iter().map(str::to_string))
                    .collect(),
            ));
        }
    }
    if rows.is_empty() {
        return Err(InputError(format!(
            "no designs in {origin}: give a header line and one row per design (CSV), or one JSON object per design"
        ))
        .into());
    }
    let mut out = Vec::with_capacity(rows.len());
    for (line, fields) in rows {
        let design = crate::design::design_of_row(
            &fields,
            base,
            ratios,
            &format!("{origin} line {line}"),
            &format!("row{}", out.len()),
            &|field| format!("a design or --{}", field.replace('_', "-")),
        )?;
        out.push(design);
    }
    Ok(out)
}
