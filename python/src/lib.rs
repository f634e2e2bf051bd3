//! `dexmap._dexmap`: the native module of the Python package. It reads Python designs into the
//! library's [`Design`]s through the same row parser as `eval --designs`
//! ([`dexmap::design::design_of_row`], so the validation and its messages are the library's),
//! evaluates them through the same batch function as the command line, and hands back one
//! numpy array per column of the library's one column table ([`dexmap::metrics::columns`]).
//!
//! Every evaluation runs on a worker thread with the GIL released; the calling thread polls
//! Python's signal handlers every 50 ms and, on KeyboardInterrupt, sets the library's
//! [`dexmap::CANCEL`] (the CPU evaluator stops within a row) and raises it once the worker is
//! back. `python/dexmap/__init__.py` wraps these functions with the documented signatures.

use dexmap::backend::{Backend, BackendChoice};
use dexmap::design::{Design, DesignError, DesignInput};
use dexmap::mechanism::{Mechanism, MechanismKind};
use dexmap::metrics::{Cell, Column, Metrics, Trust, Unit};
use dexmap::regions::{check_min_inv_cond, RegionSpec, Requirement};
use dexmap::sweep::grid::SweepGrid;
use dexmap::sweep::{ranking_objective, ClassCache, Objective, RankingError, RowSpec};
use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyBool, PyDict, PyFloat, PyInt, PyList, PyString, PyTuple};
use std::collections::HashMap;
use std::sync::atomic::Ordering;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::{Duration, Instant};

/// How often the calling thread looks for Ctrl-C while an evaluation runs.
const SIGNAL_POLL: Duration = Duration::from_millis(50);
/// The time a batch aims at (as the sweep's): the GPU cannot stop inside a dispatch, so a
/// KeyboardInterrupt waits at most about this long there.
const BATCH_SECONDS: f64 = 0.5;
/// The most designs in one batch (as the sweep's default `--batch`).
const MAX_BATCH: usize = 2048;

fn value_error(e: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(e.to_string())
}

fn runtime_error(e: impl std::fmt::Display) -> PyErr {
    PyRuntimeError::new_err(e.to_string())
}

// ---------------------------------------------------------------------------------------------
// Running an evaluation: the GIL released, Ctrl-C honoured, one at a time.

/// One evaluation at a time in a process: [`dexmap::CANCEL`], the symmetry and dense switches
/// and the notices' switch are the library's globals.
static EVALUATING: Mutex<()> = Mutex::new(());

/// Runs `work` on a worker thread with the GIL released, polling Python's signal handlers every
/// [`SIGNAL_POLL`]: on KeyboardInterrupt (or any exception a handler raises) the library's
/// cancel flag is set, the worker's result is discarded once it is back (within a row on the
/// CPU, a batch on the GPU), and the exception is raised. `sweep_flag` also sets the sweep's own
/// interruption flag (a sweep into a folder stops after its batch in flight, its files whole).
fn run_cancellable<T: Send>(
    py: Python<'_>,
    sweep_flag: bool,
    (verbose, symmetry, dense): (bool, bool, bool),
    work: impl FnOnce() -> T + Send,
) -> PyResult<T> {
    // Wait for another thread's evaluation, still answering Ctrl-C.
    let _guard = loop {
        match EVALUATING.try_lock() {
            Ok(g) => break g,
            Err(std::sync::TryLockError::Poisoned(p)) => break p.into_inner(),
            Err(std::sync::TryLockError::WouldBlock) => {
                py.detach(|| std::thread::sleep(SIGNAL_POLL));
                py.check_signals()?;
            }
        }
    };
    // This call's settings, under the lock: another thread's call cannot change them mid-way.
    settings(verbose, symmetry);
    // Not before the lock (as the notices' and symmetry's are, for choosing the backend):
    // nothing reads it until the evaluation, which another thread's call must not switch.
    dexmap::hierarchy::set_dense(dense);
    dexmap::CANCEL.store(false, Ordering::SeqCst);
    dexmap::sweep::INTERRUPTED.store(false, Ordering::SeqCst);
    // Set by the worker when it is done (also when it panics: the guard's drop sets it).
    let done = (Mutex::new(false), std::sync::Condvar::new());
    let outcome = std::thread::scope(|scope| {
        struct Finished<'a>(&'a (Mutex<bool>, std::sync::Condvar));
        impl Drop for Finished<'_> {
            fn drop(&mut self) {
                *self.0 .0.lock().unwrap_or_else(|p| p.into_inner()) = true;
                self.0 .1.notify_all();
            }
        }
        let worker = scope.spawn(|| {
            let _finished = Finished(&done);
            work()
        });
        let mut raised: Option<PyErr> = None;
        loop {
            let finished = py.detach(|| {
                let flag = done.0.lock().unwrap_or_else(|p| p.into_inner());
                let (flag, _) = done
                    .1
                    .wait_timeout_while(flag, SIGNAL_POLL, |finished| !*finished)
                    .unwrap_or_else(|p| p.into_inner());
                *flag
            });
            if finished {
                break;
            }
            if raised.is_none() {
                if let Err(e) = py.check_signals() {
                    dexmap::CANCEL.store(true, Ordering::SeqCst);
                    if sweep_flag {
                        dexmap::sweep::INTERRUPTED.store(true, Ordering::SeqCst);
                    }
                    raised = Some(e);
                }
            }
        }
        let result = worker.join();
        (result, raised)
    });
    dexmap::CANCEL.store(false, Ordering::SeqCst);
    dexmap::sweep::INTERRUPTED.store(false, Ordering::SeqCst);
    match outcome {
        (_, Some(e)) => Err(e),
        (Ok(v), None) => Ok(v),
        (Err(panic), None) => {
            let why = panic
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| panic.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_else(|| "unknown".into());
            Err(runtime_error(format!("dexmap panicked: {why}")))
        }
    }
}

/// The library-wide settings of one call: notices on stderr only when `verbose`, evaluation by
/// halves unless `symmetry` is false (also set before choosing a backend, for its notice).
fn settings(verbose: bool, symmetry: bool) {
    dexmap::QUIET.store(!verbose, Ordering::Relaxed);
    dexmap::symmetry::set_enabled(symmetry);
}

/// Runs `f` on a rayon pool of `threads` threads (kept for later calls), or on the global pool
/// (one thread per core).
fn in_pool<T: Send>(threads: Option<usize>, f: impl FnOnce() -> T + Send) -> Result<T, String> {
    static POOLS: OnceLock<Mutex<HashMap<usize, Arc<rayon::ThreadPool>>>> = OnceLock::new();
    let Some(n) = threads else { return Ok(f()) };
    let pool = {
        let mut pools = POOLS
            .get_or_init(Default::default)
            .lock()
            .unwrap_or_else(|p| p.into_inner());
        match pools.get(&n) {
            Some(p) => p.clone(),
            None => {
                let p = Arc::new(
                    rayon::ThreadPoolBuilder::new()
                        .num_threads(n)
                        .build()
                        .map_err(|e| format!("cannot start {n} threads: {e}"))?,
                );
                pools.insert(n, p.clone());
                p
            }
        }
    };
    Ok(pool.install(f))
}

/// Checks `threads`: 1..=1024 (as `--threads`).
fn check_threads(threads: Option<i64>) -> PyResult<Option<usize>> {
    match threads {
        None => Ok(None),
        Some(n) if (1..=1024).contains(&n) => Ok(Some(n as usize)),
        Some(n) => Err(value_error(format!(
            "threads = {n} is out of range: threads must be 1..=1024 (or None: one per core)"
        ))),
    }
}

/// The backend of a choice, made once per process (a GPU device is slow to open).
fn backend(choice: &str) -> PyResult<Arc<Backend>> {
    static BACKENDS: OnceLock<Mutex<HashMap<String, Arc<Backend>>>> = OnceLock::new();
    let parsed = match choice {
        "auto" => BackendChoice::Auto,
        "gpu" => BackendChoice::Gpu,
        "cpu" => BackendChoice::Cpu,
        other => {
            return Err(value_error(format!(
                "backend = '{other}' is unknown: backend must be one of auto, gpu, cpu"
            )))
        }
    };
    let mut backends = BACKENDS
        .get_or_init(Default::default)
        .lock()
        .unwrap_or_else(|p| p.into_inner());
    if let Some(b) = backends.get(choice) {
        return Ok(b.clone());
    }
    let b = Arc::new(Backend::select(parsed).map_err(runtime_error)?);
    backends.insert(choice.to_string(), b.clone());
    Ok(b)
}

// ---------------------------------------------------------------------------------------------
// Designs from Python values.

/// Whether a value is a truth value: Python's bool or numpy's (`numpy.bool`, `numpy.bool_` before
/// numpy 2: a type of that name that is not Python's).
fn is_bool(v: &Bound<'_, PyAny>) -> PyResult<bool> {
    if v.is_instance_of::<PyBool>() {
        return Ok(true);
    }
    let name = v.get_type().name()?;
    Ok(name == "bool_" || name == "bool")
}

/// Whether a value is a whole number: Python's int or any integer type with `__index__` (numpy's
/// `int64`, `uint8`, `longlong`, ...), whose text is then its digits (as a name, `7`, not `7.0`).
/// Truth values are told apart before ([`is_bool`]).
fn is_integer(v: &Bound<'_, PyAny>) -> PyResult<bool> {
    Ok(v.is_instance_of::<PyInt>() || v.hasattr("__index__")?)
}

/// Whether a value is a complex number that is not a real one (Python's `complex`, numpy's
/// `complex64` .. `clongdouble`: `numbers.Complex` but not `numbers.Real`), which a float
/// conversion would take by dropping its imaginary part with only a warning.
fn is_complex(v: &Bound<'_, PyAny>) -> PyResult<bool> {
    let numbers = v.py().import("numbers")?;
    Ok(
        v.is_instance(&numbers.getattr("Complex")?)?
            && !v.is_instance(&numbers.getattr("Real")?)?,
    )
}

/// A dict of columns read once: each key, its values when a column (else None), and the value.
type Columns<'py> = Vec<(String, Option<Vec<Bound<'py, PyAny>>>, Bound<'py, PyAny>)>;

/// A Python value as the text of a design table's cell (None: no value, as an empty cell).
fn cell_text(key: &str, v: &Bound<'_, PyAny>, at: &str) -> PyResult<Option<String>> {
    if v.is_none() {
        return Ok(None);
    }
    if is_bool(v)? {
        return Ok(Some(v.is_truthy()?.to_string()));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(Some(s.extract::<String>()?));
    }
    if is_integer(v)? {
        return Ok(Some(v.str()?.extract::<String>()?));
    }
    if is_complex(v)? {
        return Err(value_error(format!(
            "{at}: {key} = {} is a complex number: give a real one",
            v.repr()?
        )));
    }
    if let Ok(x) = v.extract::<f64>() {
        // Rust's shortest round-trip text: it parses back to the same bits.
        return Ok(Some(format!("{x:?}")));
    }
    Err(value_error(format!(
        "{at}: {key} = {} is not a number, a text or a truth value",
        v.repr()?
    )))
}

/// Whether a dict value is a column (a list, a tuple, a numpy array: anything with a length
/// but text) rather than one value for every row.
fn is_column(v: &Bound<'_, PyAny>) -> bool {
    !(v.is_instance_of::<PyString>() || v.is_none())
        && v.len().is_ok()
        && !v.hasattr("keys").unwrap_or(false)
}

/// One design from its (key, value) pairs: `preset` (a preset name or a design file) is the
/// base, the other keys are those of `eval --designs`.
fn design_of_pairs(
    pairs: &[(String, Bound<'_, PyAny>)],
    at: &str,
    default_name: &str,
) -> PyResult<Design> {
    let mut base = DesignInput::default();
    let mut fields = Vec::with_capacity(pairs.len());
    let mut name = default_name.to_string();
    for (k, v) in pairs {
        if k == "preset" {
            let preset: String = v.extract().map_err(|_| {
                value_error(format!(
                    "{at}: preset must be a preset's name or a design file's path"
                ))
            })?;
            base = DesignInput::load(&preset).map_err(value_error)?;
            name = base.name.clone().unwrap_or(preset);
            continue;
        }
        if let Some(text) = cell_text(k, v, at)? {
            fields.push((k.clone(), text));
        }
    }
    dexmap::design::design_of_row(&fields, &base, false, at, &name, &|field| {
        format!("a `preset` that has `{field}`")
    })
    .map_err(value_error)
}

/// The pairs of a Python dict, keys as text.
fn dict_pairs<'py>(d: &Bound<'py, PyDict>, at: &str) -> PyResult<Vec<(String, Bound<'py, PyAny>)>> {
    d.iter()
        .map(|(k, v)| {
            let k: String = k
                .extract()
                .map_err(|_| value_error(format!("{at}: a design's keys must be text")))?;
            Ok((k, v))
        })
        .collect()
}

/// The designs of `designs`: a preset name (or design file), a dict (one design, or columns of
/// equal length with scalars broadcast), or a list of names and dicts.
fn designs_of(obj: &Bound<'_, PyAny>) -> PyResult<Vec<Design>> {
    if let Ok(s) = obj.cast::<PyString>() {
        return Ok(vec![load_design(&s.extract::<String>()?)?]);
    }
    if let Ok(d) = obj.cast::<PyDict>() {
        let pairs = dict_pairs(d, "design")?;
        let lengths: Vec<(String, usize)> = pairs
            .iter()
            .filter(|(_, v)| is_column(v))
            .map(|(k, v)| Ok((k.clone(), v.len()?)))
            .collect::<PyResult<_>>()?;
        let Some((first_key, n)) = lengths.first().cloned() else {
            return Ok(vec![design_of_pairs(&pairs, "design", "custom")?]);
        };
        if let Some((k, m)) = lengths.iter().find(|(_, m)| *m != n) {
            return Err(value_error(format!(
                "designs: column {k} has {m} values but column {first_key} has {n}: every column must have one value per design (or be a single value for all)"
            )));
        }
        // Columns as lists, read once.
        let columns: Columns<'_> = pairs
            .into_iter()
            .map(|(k, v)| {
                let items = if is_column(&v) {
                    Some(v.try_iter()?.collect::<PyResult<Vec<_>>>()?)
                } else {
                    None
                };
                Ok((k, items, v))
            })
            .collect::<PyResult<_>>()?;
        return (0..n)
            .map(|i| {
                let row: Vec<(String, Bound<'_, PyAny>)> = columns
                    .iter()
                    .map(|(k, items, v)| {
                        (
                            k.clone(),
                            items.as_ref().map_or_else(|| v.clone(), |c| c[i].clone()),
                        )
                    })
                    .collect();
                design_of_pairs(&row, &format!("designs row {i}"), &format!("row{i}"))
            })
            .collect();
    }
    if obj.is_instance_of::<PyList>() || obj.is_instance_of::<PyTuple>() {
        let mut out = Vec::new();
        for (i, item) in obj.try_iter()?.enumerate() {
            let item = item?;
            let at = format!("designs row {i}");
            if let Ok(s) = item.cast::<PyString>() {
                out.push(load_design(&s.extract::<String>()?)?);
            } else if let Ok(d) = item.cast::<PyDict>() {
                out.push(design_of_pairs(
                    &dict_pairs(d, &at)?,
                    &at,
                    &format!("row{i}"),
                )?);
            } else {
                return Err(value_error(format!(
                    "{at}: a design is a preset's name, a design file's path or a dict, not {}",
                    item.get_type().name()?
                )));
            }
        }
        if out.is_empty() {
            return Err(value_error(
                "designs: the list is empty: give at least one design",
            ));
        }
        return Ok(out);
    }
    Err(value_error(format!(
        "designs must be a preset's name, a dict, a dict of columns or a list of those, not {}",
        obj.get_type().name()?
    )))
}

fn load_design(name: &str) -> PyResult<Design> {
    DesignInput::load(name)
        .and_then(|d| d.validate())
        .map_err(|e: DesignError| value_error(e))
}

/// Exactly one design (`field`, `ik`, `fk`).
fn one_design(obj: &Bound<'_, PyAny>) -> PyResult<Design> {
    let mut designs = designs_of(obj)?;
    if designs.len() != 1 {
        return Err(value_error(format!(
            "design: give one design (a preset's name or a dict of single values), not {}",
            designs.len()
        )));
    }
    Ok(designs.remove(0))
}

/// One run's designs are of one mechanism (one table has one set of columns).
fn one_mechanism(designs: &[Design]) -> PyResult<MechanismKind> {
    let kind = designs
        .first()
        .map_or_else(MechanismKind::default, |d| d.mechanism);
    if let Some(other) = designs.iter().find(|d| d.mechanism != kind) {
        return Err(value_error(format!(
            "designs: design {} is a {} but the first is a {kind}: one call takes designs of one mechanism",
            other.name, other.mechanism
        )));
    }
    Ok(kind)
}

// ---------------------------------------------------------------------------------------------
// Results as numpy columns.

/// One column's values, typed by its unit: text as an object array of str, flags as bool,
/// counts as int64, the rest as float64; a missing value (a cell the table leaves empty) as
/// NaN, which makes a flag or count column float64.
fn column_array<'py>(
    py: Python<'py>,
    column: &Column,
    metrics: &[Metrics],
) -> PyResult<Bound<'py, PyAny>> {
    let cells: Vec<Cell> = metrics.iter().map(|m| (column.get)(m)).collect();
    numbers_or_text(
        py,
        column.unit,
        cells.iter().map(|c| (c.number(), c.text())),
    )
}

/// An array from (number, text) cells of a column of `unit`.
fn numbers_or_text<'py>(
    py: Python<'py>,
    unit: Unit,
    cells: impl Iterator<Item = (Option<f64>, String)>,
) -> PyResult<Bound<'py, PyAny>> {
    let cells: Vec<(Option<f64>, String)> = cells.collect();
    if unit == Unit::Text {
        let objects: Vec<Py<PyAny>> = cells
            .into_iter()
            .map(|(_, t)| PyString::new(py, &t).into_any().unbind())
            .collect();
        return Ok(PyArray1::from_vec(py, objects).into_any());
    }
    let numbers: Vec<Option<f64>> = cells.into_iter().map(|(n, _)| n).collect();
    let complete = numbers.iter().all(Option::is_some);
    match unit {
        Unit::Flag if complete => Ok(PyArray1::from_vec(
            py,
            numbers
                .iter()
                .map(|n| n.is_some_and(|v| v != 0.0))
                .collect(),
        )
        .into_any()),
        Unit::Count if complete => Ok(PyArray1::from_vec(
            py,
            numbers.iter().map(|n| n.unwrap_or(0.0) as i64).collect(),
        )
        .into_any()),
        _ => Ok(
            PyArray1::from_vec(py, numbers.iter().map(|n| n.unwrap_or(f64::NAN)).collect())
                .into_any(),
        ),
    }
}

/// The result dict: `index`, then every column of `rows` in the table's order, one array each.
fn results_dict<'py>(
    py: Python<'py>,
    rows: &RowSpec,
    metrics: &[Metrics],
    indices: Vec<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    out.set_item("index", PyArray1::from_vec(py, indices))?;
    for c in rows.columns() {
        out.set_item(&c.name, column_array(py, &c, metrics)?)?;
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// The settings of a call, checked as the command line checks its flags.

fn check_res(key: &str, v: i64) -> PyResult<u32> {
    u32::try_from(v)
        .ok()
        .and_then(|v| dexmap::workspace::check_resolution(key, v).ok())
        .ok_or_else(|| {
            let r = dexmap::workspace::RESOLUTION_RANGE;
            value_error(format!(
                "{key} = {v} is out of range: {key} must be {}..={}",
                r.start(),
                r.end()
            ))
        })
}

fn check_tol(tol: Option<f64>, res: u32, max_res: u32) -> PyResult<Option<f64>> {
    let Some(t) = tol else { return Ok(None) };
    dexmap::metrics::check_fraction("tol", t).map_err(|e| value_error(format!("tol = {e}")))?;
    if max_res < res {
        return Err(value_error(format!(
            "max_res = {max_res} is below res = {res}: tol refines from res up to max_res, so max_res must be at least res"
        )));
    }
    Ok(Some(t))
}

fn check_weights(wd: Option<Vec<f64>>, default: &[f64]) -> PyResult<Vec<f64>> {
    let wd = wd.unwrap_or_else(|| default.to_vec());
    for &w in &wd {
        dexmap::metrics::check_weight(w).map_err(|e| value_error(format!("wd = {e}")))?;
    }
    Ok(dexmap::metrics::unique_weights(&wd))
}

fn region_spec(min_inv_cond: Option<f64>, require: Option<&str>) -> PyResult<RegionSpec> {
    Ok(RegionSpec {
        min_inv_cond: match min_inv_cond {
            Some(k) => check_min_inv_cond(k, " (min_inv_cond)").map_err(value_error)?,
            None => 0.0,
        },
        fix: None,
        require: require
            .map(|r| Requirement::parse(r, " (require)"))
            .transpose()
            .map_err(value_error)?,
    })
}

fn trust(min_voxels: Option<i64>, max_rel_error: Option<f64>) -> PyResult<Trust> {
    let d = Trust::default();
    let min_voxels = match min_voxels {
        None => d.min_voxels,
        Some(n) if n >= 0 => n as u64,
        Some(n) => {
            return Err(value_error(format!(
                "min_voxels = {n} is out of range: min_voxels must be >= 0"
            )))
        }
    };
    let max_rel_error = match max_rel_error {
        None => d.max_rel_error,
        Some(x) => dexmap::metrics::check_fraction("max_rel_error", x)
            .map_err(|e| value_error(format!("max_rel_error = {e}")))?,
    };
    Ok(Trust {
        min_voxels,
        max_rel_error,
    })
}

/// Evaluates `designs` in batches of about [`BATCH_SECONDS`] each (as the sweep sizes them),
/// with one class cache, stopping between batches when cancelled.
fn evaluate_in_batches(
    backend: &Backend,
    designs: &[Design],
    res: u32,
    tol: Option<f64>,
    max_res: u32,
    rows: &RowSpec,
) -> Result<Vec<(Metrics, Option<bool>)>, dexmap::gpu::GpuError> {
    let mut out = Vec::with_capacity(designs.len());
    let mut cache = ClassCache::default();
    let mut batch = 4usize;
    let mut at = 0;
    while at < designs.len() && !dexmap::cancelled() {
        let chunk = &designs[at..(at + batch).min(designs.len())];
        let t = Instant::now();
        out.extend(dexmap::sweep::evaluate_to_tol(
            backend, chunk, res, tol, max_res, rows, &mut cache,
        )?);
        let took = t.elapsed().as_secs_f64().max(1e-4);
        let next = (chunk.len() as f64 * BATCH_SECONDS / took).round() as usize;
        batch = next.clamp(1, (4 * chunk.len()).max(1)).min(MAX_BATCH);
        at += chunk.len();
    }
    Ok(out)
}

// ---------------------------------------------------------------------------------------------
// The functions.

/// The names of the designs shipped with dexmap.
#[pyfunction]
fn presets() -> Vec<&'static str> {
    dexmap::design::preset_names()
}

/// Validates designs without evaluating them: their mechanism, name and parameters.
#[pyfunction]
fn designs<'py>(py: Python<'py>, designs: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyList>> {
    let list = PyList::empty(py);
    for d in designs_of(designs)? {
        let item = PyDict::new(py);
        item.set_item("name", &d.name)?;
        item.set_item("unit", &d.unit)?;
        item.set_item("mechanism", d.mechanism.to_string())?;
        for (p, v) in d.mechanism.params().iter().zip(&d.values) {
            item.set_item(p.key, v)?;
        }
        list.append(item)?;
    }
    Ok(list)
}

/// Metrics of designs in one batch (see dexmap.evaluate): one numpy array per results.csv
/// column, in input order, and `tol_reached` with `tol`.
#[pyfunction]
#[pyo3(signature = (designs, *, res=64, backend="auto", min_inv_cond=0.0, require=None, tol=None,
    max_res=256, symmetry=true, dense=false, threads=None, wd=None, min_voxels=None,
    max_rel_error=None, verbose=false))]
#[allow(clippy::too_many_arguments)]
fn evaluate<'py>(
    py: Python<'py>,
    designs: &Bound<'py, PyAny>,
    res: i64,
    backend: &str,
    min_inv_cond: Option<f64>,
    require: Option<&str>,
    tol: Option<f64>,
    max_res: i64,
    symmetry: bool,
    dense: bool,
    threads: Option<i64>,
    wd: Option<Vec<f64>>,
    min_voxels: Option<i64>,
    max_rel_error: Option<f64>,
    verbose: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let res = check_res("res", res)?;
    let max_res = check_res("max_res", max_res)?;
    let tol = check_tol(tol, res, max_res)?;
    let threads = check_threads(threads)?;
    let designs = designs_of(designs)?;
    let rows = RowSpec {
        mechanism: one_mechanism(&designs)?,
        weights: check_weights(wd, &dexmap::metrics::DEFAULT_WEIGHTS)?,
        regions: region_spec(min_inv_cond, require)?,
        objective: None,
        trust: trust(min_voxels, max_rel_error)?,
    };
    settings(verbose, symmetry);
    let backend = self::backend(backend)?;
    let evaluated = run_cancellable(py, false, (verbose, symmetry, dense), || {
        in_pool(threads, || {
            evaluate_in_batches(&backend, &designs, res, tol, max_res, &rows)
        })
    })?
    .map_err(runtime_error)?
    .map_err(runtime_error)?;
    let (metrics, reached): (Vec<Metrics>, Vec<Option<bool>>) = evaluated.into_iter().unzip();
    let out = results_dict(py, &rows, &metrics, (0..metrics.len() as i64).collect())?;
    if tol.is_some() {
        let reached: Vec<bool> = reached.into_iter().map(|r| r.unwrap_or(false)).collect();
        out.set_item("tol_reached", PyArray1::from_vec(py, reached))?;
    }
    Ok(out)
}

/// The per-voxel field of one design on its grid at `res` (see dexmap.field): the arrays,
/// shaped (nx, ny, nz), and the grid.
#[pyfunction]
#[pyo3(signature = (design, *, res=64, backend="auto", threads=None, verbose=false))]
fn field<'py>(
    py: Python<'py>,
    design: &Bound<'py, PyAny>,
    res: i64,
    backend: &str,
    threads: Option<i64>,
    verbose: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let res = check_res("res", res)?;
    let threads = check_threads(threads)?;
    let design = one_design(design)?;
    settings(verbose, true);
    let backend = self::backend(backend)?;
    let m = Mechanism::new(&design);
    // On eval's grid (grown or fitted), so that the field holds the voxels eval counts.
    let (grid, field) = run_cancellable(py, false, (verbose, true, false), || {
        in_pool(threads, || -> Result<_, dexmap::gpu::GpuError> {
            let grid = dexmap::evaluate::evaluate_one(&backend, &m, res)?.grid;
            let field = match &grid {
                None => None,
                Some(g) => Some(backend.field(&m, &dexmap::workspace::SampleGrid::from_voxels(g))?),
            };
            Ok((grid, field))
        })
    })?
    .map_err(runtime_error)?
    .map_err(runtime_error)?;
    let out = PyDict::new(py);
    let (dims, origin, h) = grid.map_or(([0u32; 3], [0.0; 3], 0.0), |g| {
        (g.dims, g.origin, g.voxel_size)
    });
    let [nx, ny, nz] = dims.map(|d| d as usize);
    // x fastest in memory: a C-order (nz, ny, nx) block, handed over as its transpose.
    let (inv, reason) = match field {
        Some(f) => {
            let inv: Vec<f32> = f
                .inv_cond
                .iter()
                .zip(&f.reason)
                .map(|(&v, &r)| if r == 0 { v } else { f32::NAN })
                .collect();
            (inv, f.reason)
        }
        None => (Vec::new(), Vec::new()),
    };
    let feasible = reason.iter().filter(|&&r| r == 0).count();
    let sum: f64 = inv
        .iter()
        .zip(&reason)
        .filter(|(_, &r)| r == 0)
        .map(|(&v, _)| f64::from(v))
        .sum();
    let inv = Array3::from_shape_vec((nz, ny, nx), inv).map_err(runtime_error)?;
    let reason = Array3::from_shape_vec((nz, ny, nx), reason).map_err(runtime_error)?;
    out.set_item("inv_condition", inv.reversed_axes().into_pyarray(py))?;
    out.set_item("reason", reason.reversed_axes().into_pyarray(py))?;
    out.set_item("reason_names", reason_names(design.mechanism))?;
    out.set_item("origin", origin.to_vec())?;
    out.set_item("spacing", h)?;
    out.set_item("unit", &design.unit)?;
    out.set_item("name", &design.name)?;
    out.set_item("mechanism", design.mechanism.to_string())?;
    out.set_item("feasible_voxels", feasible)?;
    out.set_item("volume", feasible as f64 * h * h * h)?;
    out.set_item(
        "gdi",
        // An empty workspace has no GDI: NaN, as `evaluate` gives it (never 0).
        if feasible > 0 {
            sum / feasible as f64
        } else {
            f64::NAN
        },
    )?;
    out.set_item("resolution", res)?;
    out.set_item("backend", backend.name())?;
    Ok(out)
}

/// The names of a mechanism's fail codes, by code: "feasible" for 0.
fn reason_names(kind: MechanismKind) -> Vec<&'static str> {
    std::iter::once("feasible")
        .chain(kind.reasons().iter().map(|r| r.key))
        .collect()
}

/// An (N, 3) float64 array of points or joint values.
fn rows3(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<[f64; 3]>> {
    let view = a.as_array();
    if view.ncols() != 3 {
        return Err(value_error(format!(
            "{what} must have shape (N, 3), not {:?}",
            view.shape()
        )));
    }
    let rows: Vec<[f64; 3]> = view
        .rows()
        .into_iter()
        .map(|r| [r[0], r[1], r[2]])
        .collect();
    // As the command line's --p, --d and --angles: a NaN or an infinity has no position, and
    // the kinematics of a 1e300 come out NaN (an FK "solution" of NaN was reported ok).
    if let Some((n, row)) = rows
        .iter()
        .enumerate()
        .find(|(_, r)| r.iter().any(|v| !v.is_finite() || v.abs() > 1e12))
    {
        return Err(value_error(format!(
            "{what}[{n}] = [{}, {}, {}] is out of range: each value must be finite, |v| <= 1e12",
            row[0], row[1], row[2]
        )));
    }
    Ok(rows)
}

fn nan_rows(rows: Vec<Option<[f64; 3]>>) -> Array2<f64> {
    let n = rows.len();
    let flat: Vec<f64> = rows
        .into_iter()
        .flat_map(|r| r.unwrap_or([f64::NAN; 3]))
        .collect();
    Array2::from_shape_vec((n, 3), flat).expect("n rows of 3")
}

/// Inverse kinematics of one design at an (N, 3) float64 array of points (see dexmap.ik).
#[pyfunction]
fn ik<'py>(
    py: Python<'py>,
    design: &Bound<'py, PyAny>,
    points: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    use dexmap::geometry::Vec3;
    use dexmap::mechanism::report::IkValue;
    let design = one_design(design)?;
    let points = rows3(&points, "points")?;
    let mechanism = Mechanism::new(&design);
    let (assembled, defined) = (mechanism.assembled(), mechanism.defined());
    let out = PyDict::new(py);
    // One `ik` report a point: its test (as the evaluators do it) and the mechanism's values.
    let model = mechanism.model();
    let reports: Vec<_> = points
        .iter()
        .map(|p| model.ik_report(&Vec3::new(p[0], p[1], p[2])))
        .collect();
    let mut feasible = Vec::with_capacity(points.len());
    let mut reason = Vec::with_capacity(points.len());
    let mut inv = Vec::with_capacity(points.len());
    for report in &reports {
        // A 3-PUU that cannot be assembled has no workspace: every point fails as no IK.
        let (code, v) = match report.point {
            Ok(v) if defined => (0u8, v),
            Ok(_) => (dexmap::kernel::NO_IK, f64::NAN),
            Err(code) => (if defined { code } else { dexmap::kernel::NO_IK }, f64::NAN),
        };
        feasible.push(code == 0);
        reason.push(code);
        inv.push(v);
    }
    // The mechanism's own values, one array (or list, for text) each.
    // With no points, the keys and shapes of a report of the origin.
    let template = match reports.first() {
        Some(first) => first.clone(),
        None => model.ik_report(&Vec3::zeros()),
    };
    for (k, (key, value)) in template.members.iter().enumerate() {
        let column = reports.iter().map(|r| &r.members[k].1);
        match value {
            IkValue::Numbers { shape, .. } => {
                let mut dims = vec![reports.len()];
                dims.extend_from_slice(shape);
                let flat: Vec<f64> = column
                    .flat_map(|v| match v {
                        IkValue::Numbers { values, .. } => values.clone(),
                        // A member keeps its kind from point to point.
                        IkValue::Text(_) => vec![f64::NAN; shape.iter().product()],
                    })
                    .collect();
                let array =
                    numpy::ndarray::ArrayD::from_shape_vec(dims, flat).map_err(runtime_error)?;
                out.set_item(*key, array.into_pyarray(py))?;
            }
            IkValue::Text(_) => {
                let texts: Vec<Option<&str>> = column
                    .map(|v| match v {
                        IkValue::Text(t) => *t,
                        IkValue::Numbers { .. } => None,
                    })
                    .collect();
                out.set_item(*key, texts)?;
            }
        }
    }
    // Every constraint each limb fails, by name, as `dexmap ik --json`'s `reasons` (a point's
    // list of three lists; `reason` is the first code of the point's test).
    let kind = design.mechanism;
    let reasons: Vec<Vec<Vec<&str>>> = reports
        .iter()
        .map(|r| {
            r.reasons
                .iter()
                .map(|codes| codes.iter().map(|&c| kind.reason_key(c)).collect())
                .collect()
        })
        .collect();
    out.set_item("reasons", reasons)?;
    out.set_item("feasible", PyArray1::from_vec(py, feasible))?;
    out.set_item("reason", PyArray1::from_vec(py, reason))?;
    out.set_item("inverse_condition", PyArray1::from_vec(py, inv))?;
    out.set_item("assembled", assembled)?;
    out.set_item("reason_names", reason_names(design.mechanism))?;
    Ok(out)
}

/// Forward kinematics of one design for an (N, 3) float64 array of joint values (see dexmap.fk).
#[pyfunction]
fn fk<'py>(
    py: Python<'py>,
    design: &Bound<'py, PyAny>,
    joints: PyReadonlyArray2<'py, f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let design = one_design(design)?;
    let joints = rows3(&joints, "joints")?;
    let mut p = Vec::with_capacity(joints.len());
    let mut within = Vec::with_capacity(joints.len());
    let out = PyDict::new(py);
    let mechanism = Mechanism::new(&design);
    let mut within_key = "";
    for input in &joints {
        let report = mechanism.model().fk_report(*input);
        p.push(report.solutions.working().map(|v| [v.x, v.y, v.z]));
        within_key = report.within.0;
        within.push(report.within.1);
    }
    if within_key.is_empty() {
        // No rows: the key the mechanism's report gives, from a report of nothing in particular.
        within_key = mechanism.model().fk_report([0.0; 3]).within.0;
    }
    out.set_item(within_key, PyArray1::from_vec(py, within))?;
    let ok: Vec<bool> = p.iter().map(Option::is_some).collect();
    out.set_item("p", nan_rows(p).into_pyarray(py))?;
    out.set_item("ok", PyArray1::from_vec(py, ok))?;
    Ok(out)
}

/// A Python value as a TOML value (a grid given as a dict).
fn toml_value(v: &Bound<'_, PyAny>, key: &str) -> PyResult<toml::Value> {
    if is_bool(v)? {
        return Ok(toml::Value::Boolean(v.is_truthy()?));
    }
    if let Ok(s) = v.cast::<PyString>() {
        return Ok(toml::Value::String(s.extract::<String>()?));
    }
    if v.is_instance_of::<PyInt>() {
        return Ok(toml::Value::Integer(v.extract()?));
    }
    if v.is_instance_of::<PyFloat>() {
        return Ok(toml::Value::Float(v.extract()?));
    }
    if let Ok(d) = v.cast::<PyDict>() {
        let mut t = toml::Table::new();
        for (k, item) in d.iter() {
            let k: String = k.extract()?;
            t.insert(k.clone(), toml_value(&item, &k)?);
        }
        return Ok(toml::Value::Table(t));
    }
    if is_column(v) {
        return Ok(toml::Value::Array(
            v.try_iter()?
                .map(|item| toml_value(&item?, key))
                .collect::<PyResult<_>>()?,
        ));
    }
    // numpy scalars and other numbers.
    if let Ok(i) = v.extract::<i64>() {
        return Ok(toml::Value::Integer(i));
    }
    if let Ok(x) = v.extract::<f64>() {
        return Ok(toml::Value::Float(x));
    }
    Err(value_error(format!(
        "grid: {key} = {} is not a number, text, truth value, list or table",
        v.repr()?
    )))
}

/// A sweep grid: a grid file's path, or a dict of its keys.
fn grid_of(obj: &Bound<'_, PyAny>) -> PyResult<SweepGrid> {
    if let Ok(s) = obj.cast::<PyString>() {
        return SweepGrid::load(&s.extract::<String>()?).map_err(value_error);
    }
    if obj.is_none() {
        return Ok(SweepGrid::paper());
    }
    let Ok(d) = obj.cast::<PyDict>() else {
        return Err(value_error(format!(
            "grid must be a grid file's path or a dict of its keys, not {}",
            obj.get_type().name()?
        )));
    };
    let toml::Value::Table(table) = toml_value(d.as_any(), "grid")? else {
        unreachable!("a dict is a table")
    };
    let text = toml::to_string(&table).map_err(runtime_error)?;
    SweepGrid::from_generated_toml(&text, "the grid dict").map_err(value_error)
}

/// A grid sweep (see dexmap.sweep): in memory without `out`, else into that folder as
/// `dexmap sweep --out`; its rows as numpy arrays.
#[pyfunction]
#[pyo3(signature = (grid=None, *, res=None, backend="auto", out=None, wd=None, require=None,
    min_inv_cond=None, minimize=None, tol=None, max_res=256, refine=false, force=false,
    resume=false, symmetry=true, dense=false, threads=None, min_voxels=None, max_rel_error=None,
    verbose=false))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    grid: Option<&Bound<'py, PyAny>>,
    res: Option<i64>,
    backend: &str,
    out: Option<std::path::PathBuf>,
    wd: Option<Vec<f64>>,
    require: Option<&str>,
    min_inv_cond: Option<f64>,
    minimize: Option<&str>,
    tol: Option<f64>,
    max_res: i64,
    refine: bool,
    force: bool,
    resume: bool,
    symmetry: bool,
    dense: bool,
    threads: Option<i64>,
    min_voxels: Option<i64>,
    max_rel_error: Option<f64>,
    verbose: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let grid = match grid {
        Some(g) => grid_of(g)?,
        None => SweepGrid::paper(),
    };
    let threads = check_threads(threads)?;
    // Keywords over the grid's keys over the defaults, as `dexmap sweep`'s flags.
    let resolution = match res {
        Some(r) => check_res("res", r)?,
        None => grid.res.unwrap_or(64),
    };
    let max_res = check_res("max_res", max_res)?;
    let tol = check_tol(tol.or(grid.tol), resolution, max_res)?;
    let mut regions = region_spec(min_inv_cond.or(grid.min_inv_cond), None)?;
    regions.require = match require {
        Some(r) => Some(Requirement::parse(r, " (require)").map_err(value_error)?),
        None => grid.require,
    };
    let given = minimize
        .map(Objective::parse)
        .transpose()
        .map_err(value_error)?;
    let objective = ranking_objective(given, grid.minimize.clone(), grid.mechanism, regions.require)
        .map_err(|e| match e {
            RankingError::Objective(e) => value_error(e),
            RankingError::NoRequirement => value_error(
                "minimize ranks the designs that hold a required region: give require='cylinder=D,H' or 'box=W,H' (or require in the grid)",
            ),
        })?;
    let t = trust(
        min_voxels.or(grid.min_voxels.map(|n| n as i64)),
        max_rel_error.or(grid.max_rel_error),
    )?;
    let rows = RowSpec {
        mechanism: grid.mechanism,
        weights: check_weights(wd.or(grid.wd.clone()), &dexmap::sweep::default_weights())?,
        regions,
        objective,
        trust: t,
    };
    settings(verbose, symmetry);
    let backend = self::backend(backend)?;
    let Some(out) = out else {
        // No folder: the grid pass alone, in memory, batched as the sweep batches it.
        let designs: Vec<(u64, Design)> = grid.designs().collect();
        let (indices, designs): (Vec<u64>, Vec<Design>) = designs.into_iter().unzip();
        let evaluated = run_cancellable(py, false, (verbose, symmetry, dense), || {
            in_pool(threads, || {
                evaluate_in_batches(&backend, &designs, resolution, None, max_res, &rows)
            })
        })?
        .map_err(runtime_error)?
        .map_err(runtime_error)?;
        let metrics: Vec<Metrics> = evaluated.into_iter().map(|(m, _)| m).collect();
        return results_dict(
            py,
            &rows,
            &metrics,
            indices.into_iter().map(|i| i as i64).collect(),
        );
    };
    // As the command line's --out: a file, or `/`, refused before any work.
    if let Some(why) = dexmap::output::io::unfit_output_folder(&out) {
        return Err(value_error(format!("out = {why}")));
    }
    dexmap::output::font::ensure_font().map_err(value_error)?;
    let opts = dexmap::sweep::SweepOptions {
        grid,
        out: out.clone(),
        resolution,
        rows: rows.clone(),
        resume,
        force,
        shard: None,
        batch: MAX_BATCH,
        share_classes: true,
        refine,
        tol,
        max_res,
        mixed_backends: false,
        adaptive_batches: true,
        keep_sur_above_one: false,
        keep_under_resolved: false,
        plot_format: Default::default(),
        stop_after: None,
    };
    let report = run_cancellable(py, true, (verbose, symmetry, dense), || {
        in_pool(threads, || dexmap::sweep::run(&backend, &opts))
    })?
    .map_err(runtime_error)?;
    match report {
        Ok(_) => {}
        Err(e @ dexmap::sweep::SweepError::Interrupted { .. }) => {
            return Err(PyKeyboardInterrupt::new_err(e.to_string()))
        }
        Err(
            e @ (dexmap::sweep::SweepError::Mismatch(_)
            | dexmap::sweep::SweepError::Csv { .. }
            | dexmap::sweep::SweepError::Input { .. }
            // An `out` that is a file, or a folder another run holds: the input's, as in the
            // command line's exit codes.
            | dexmap::sweep::SweepError::Lock(
                dexmap::output::io::LockError::Unfit(_)
                | dexmap::output::io::LockError::Busy { .. },
            )),
        ) => return Err(value_error(keyword_words(&e.to_string()))),
        Err(e) => return Err(runtime_error(e)),
    }
    read_results(py, &rows, &out.join(dexmap::sweep::RESULTS))
}

/// A library message in the Python keywords' words: the sweep's own messages name the command
/// line's flags (`--resume`, `--force`, `--out`).
fn keyword_words(text: &str) -> String {
    text.replace("--resume", "resume=True")
        .replace("--refine", "refine=True")
        .replace("--force", "force=True")
        .replace("--out", "out")
}

/// A results.csv read back as columns, typed by the table's units.
fn read_results<'py>(
    py: Python<'py>,
    rows: &RowSpec,
    path: &std::path::Path,
) -> PyResult<Bound<'py, PyDict>> {
    let mut rdr = csv::Reader::from_path(path).map_err(runtime_error)?;
    let header: Vec<String> = rdr
        .headers()
        .map_err(runtime_error)?
        .iter()
        .map(str::to_string)
        .collect();
    let records: Vec<csv::StringRecord> = rdr
        .records()
        .collect::<Result<_, _>>()
        .map_err(runtime_error)?;
    let units: HashMap<String, Unit> = rows
        .columns()
        .into_iter()
        .map(|c| (c.name, c.unit))
        .collect();
    let out = PyDict::new(py);
    for (at, name) in header.iter().enumerate() {
        let unit = if name == "index" {
            Unit::Count
        } else {
            units.get(name).copied().unwrap_or(Unit::Number)
        };
        let cells = records.iter().map(|r| {
            let text = r.get(at).unwrap_or("").to_string();
            let number = match text.as_str() {
                "true" => Some(1.0),
                "false" => Some(0.0),
                t => t.parse::<f64>().ok(),
            };
            (number, text)
        });
        out.set_item(name, numbers_or_text(py, unit, cells)?)?;
    }
    Ok(out)
}

/// The native module.
#[pymodule]
fn _dexmap(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(designs, m)?)?;
    m.add_function(wrap_pyfunction!(evaluate, m)?)?;
    m.add_function(wrap_pyfunction!(field, m)?)?;
    m.add_function(wrap_pyfunction!(ik, m)?)?;
    m.add_function(wrap_pyfunction!(fk, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
