//! `dexmap render`: PNG cross-sections and a top view of a design's workspace.

use super::args::RenderArgs;
use super::report::required_text;
use super::settings::RenderSettings;
use super::InputError;
use crate::backend::Backend;
use anyhow::Result;
use std::time::Instant;

pub(super) fn render(args: RenderArgs) -> Result<()> {
    let RenderSettings {
        design,
        options,
        force,
        backend,
    } = RenderSettings::from_args(args)?;
    super::check_out_folder(&options.out)?;
    crate::output::font::ensure_font().map_err(InputError)?;
    let names = [
        format!("slices_{}.png", ["x", "y", "z"][options.axis as usize]),
        "top.png".to_string(),
    ];
    for n in &names {
        super::check_out_file(&options.out.join(n))?;
    }
    if let (false, Some(old)) = (
        force,
        names
            .iter()
            .map(|n| options.out.join(n))
            .find(|p| p.exists()),
    ) {
        return Err(InputError(format!(
            "{} exists: pass --force to replace the pictures in {}, or choose another --out",
            old.display(),
            options.out.display()
        ))
        .into());
    }
    let backend = Backend::select(backend)?;
    let t = Instant::now();
    let made = crate::output::render::render(&backend, &design, &options)?;
    if let Some(f) = &made.required {
        outln!("{:<12} {}", "required", required_text(f, &design.unit));
    }
    for p in &made.paths {
        outln!("wrote {}", p.display());
    }
    outln!(
        "{} on {} in {:.2} s",
        design.name,
        backend.name(),
        t.elapsed().as_secs_f64()
    );
    Ok(())
}
