//! `dexmap sweep` (a grid of designs into a results folder) and `dexmap merge` (shard folders
//! into one).

use super::args::{MergeArgs, SweepArgs};
use super::report::sweep_report;
use super::settings::{merge_options, sweep_options};
use super::ErrorClass;
use super::InputError;
use crate::backend::Backend;
use crate::sweep::{self, SweepError};
use anyhow::Result;

/// Ctrl-C / SIGTERM: the first asks the sweep to stop after the batch in flight (the CSV stays
/// whole); a second one ends the process at once.
fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if sweep::INTERRUPTED.swap(true, std::sync::atomic::Ordering::SeqCst) {
            crate::output::io::remove_in_flight();
            std::process::exit(ErrorClass::Interrupted.code().into());
        }
        eprintln!("dexmap: stopping after the batch in flight (again to stop now)");
    });
}

pub(super) fn sweep(args: SweepArgs) -> Result<()> {
    let opts = sweep_options(&args)?;
    super::check_out_folder(&opts.out)?;
    // The plots need the font: find out now, not after the sweep.
    crate::output::font::ensure_font().map_err(InputError)?;
    let backend = Backend::select(args.backend)?;
    install_interrupt_handler();
    let report = match sweep::run(&backend, &opts) {
        // A write that failed mid-run (a full disk) leaves every batch written before it.
        Err(SweepError::Io { path, cause })
            if path.ends_with(sweep::RESULTS)
                && matches!(
                    cause.kind(),
                    std::io::ErrorKind::StorageFull | std::io::ErrorKind::QuotaExceeded
                ) =>
        {
            return Err(anyhow::anyhow!(
                "{path}: {cause}; the rows written before it are kept: `--resume` goes on from there once the cause is fixed"
            ))
        }
        other => other?,
    };
    out!("{}", sweep_report(&report, &opts.out));
    Ok(())
}

pub(super) fn merge(args: MergeArgs) -> Result<()> {
    super::check_out_folder(&args.out)?;
    crate::output::font::ensure_font().map_err(InputError)?;
    // The merge re-evaluates only for --tol (or a grid file's tol), on the backend asked for.
    let report = sweep::merge(
        || Backend::select(args.backend),
        &args.dirs,
        &args.out,
        &merge_options(&args),
    )?;
    out!("{}", sweep_report(&report, &args.out));
    Ok(())
}
