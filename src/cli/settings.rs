//! From the parsed flags to the settings each command runs with, validated in one step: flags
//! over a file's keys (a design file, a grid file) over the defaults. A command takes its
//! settings from here and checks no flag itself; the rules for single values (a resolution, a
//! weight, a length) are the library's, which checks the files' keys by the same functions.

use super::args::{
    DesignArgs, EvalArgs, ExportArgs, MergeArgs, RegionArgs, RenderArgs, SweepArgs, TrustArgs,
};
use super::InputError;
use crate::backend::BackendChoice;
use crate::design::{Design, DesignError, DesignInput, FileRegions, Located};
use crate::mechanism::MechanismKind;
use crate::metrics::Trust;
use crate::output::export::ExportFormat;
use crate::regions::{check_length, check_min_inv_cond, Fix, RegionError, RegionSpec, Requirement};
use crate::sweep::{
    grid::SweepGrid, ranking_objective, MergeOptions, Objective, RankingError, SweepOptions,
};
use anyhow::Result;
use std::path::PathBuf;

impl RegionArgs {
    /// The settings, flags over the file's keys.
    pub fn spec(&self, file: &FileRegions) -> Result<RegionSpec, RegionError> {
        let fix = match (self.region_height, self.region_width) {
            (Some(h), _) => Some(Fix::Height(check_length(
                "region_height",
                h,
                " (--region-height)",
            )?)),
            (None, Some(w)) => Some(Fix::Width(check_length(
                "region_width",
                w,
                " (--region-width)",
            )?)),
            (None, None) => None,
        };
        Ok(RegionSpec {
            min_inv_cond: match self.min_inv_cond {
                Some(k) => check_min_inv_cond(k, " (--min-inv-cond)")?,
                None => file.min_inv_cond.unwrap_or(0.0),
            },
            fix,
            require: match &self.require {
                Some(r) => Some(Requirement::parse(r, " (--require)")?),
                None => file.require,
            },
        })
    }
}

impl DesignArgs {
    /// The design and the usable-region keys of its file.
    pub fn resolve_with_regions(&self) -> Result<(Design, FileRegions), DesignError> {
        // The file is read once: its region keys survive the flags (which carry none).
        let input = self.input()?;
        let regions = input.regions.clone();
        Ok((input.validate()?, regions))
    }

    /// The values the flags give (lengths as ratios with --ratios).
    pub fn flags(&self) -> DesignInput {
        DesignInput {
            mechanism: self.mechanism.map(|k| (k, " (--mechanism)".to_string())),
            values: self
                .params
                .values
                .iter()
                .map(|(&key, &value)| {
                    (
                        key.to_string(),
                        Located {
                            value,
                            location: format!(" (--{})", key.replace('_', "-")),
                            ratio: self.ratios,
                        },
                    )
                })
                .collect(),
            unit: self.unit.clone(),
            ..DesignInput::default()
        }
    }

    /// The design: the preset or file (or the mechanism's default preset) with the flags over
    /// it, validated.
    pub fn resolve(&self) -> Result<Design, DesignError> {
        self.input()?.validate()
    }

    /// The design's values before validation: the preset or file (or the mechanism's default
    /// preset), with the flags over it.
    fn input(&self) -> Result<DesignInput, DesignError> {
        // A bad flag value is the error to report, before anything the flags leave missing.
        self.flags().check_finite()?;
        let kind = self.mechanism.unwrap_or_default();
        let any_core_flag = kind
            .params()
            .iter()
            .any(|p| p.default.is_none() && self.params.values.contains_key(p.key));
        let base = match (&self.design, any_core_flag) {
            (Some(name), _) => DesignInput::load(name)?,
            (None, false) => DesignInput::load(default_preset(kind))?,
            (None, true) => DesignInput {
                name: Some("custom".into()),
                ..Default::default()
            },
        };
        // --ratios applies to the flags; a file states its own `ratios` (each value keeps its scale).
        let flags = self.flags();
        // A design whose lengths are multiples of the reference length (the stroke, or the
        // rotary delta's arm) scales them with it: say so where a flag changes that length
        // alone (seen when tried as a new user: `paper-max-volume --stroke 4` doubled a, b, l).
        let reference = base
            .mechanism
            .as_ref()
            .map_or(kind, |(k, _)| *k)
            .reference_length();
        let scaled: Vec<&str> = base
            .values
            .iter()
            .filter(|(key, v)| v.ratio && !flags.values.contains_key(key.as_str()))
            .map(|(key, _)| key.as_str())
            .collect();
        if flags.values.contains_key(reference) && !scaled.is_empty() {
            crate::notice(&format!(
                "dexmap: {} of this design {} given as multiples of {reference}, so {} with --{reference} (give them as flags to keep them)",
                scaled.join(", "),
                if scaled.len() == 1 { "is" } else { "are" },
                if scaled.len() == 1 { "it scales" } else { "they scale" },
            ));
        }
        Ok(base.overridden_by(flags))
    }

    /// What the rows of `eval --designs` override: the design given (or nothing) with the flags
    /// over it (`--stroke 0.05` applies to every row that has no stroke of its own).
    pub fn rows_base(&self) -> Result<DesignInput, DesignError> {
        Ok(match &self.design {
            Some(name) => DesignInput::load(name)?,
            None => DesignInput::default(),
        }
        .overridden_by(self.flags()))
    }
}

/// The preset a command uses for a mechanism when given no design.
fn default_preset(kind: MechanismKind) -> &'static str {
    kind.default_preset()
}

impl TrustArgs {
    /// The thresholds, flags over the defaults.
    pub fn trust(&self) -> Trust {
        self.trust_over(None, None)
    }

    /// The thresholds, flags over a grid file's values over the defaults.
    pub fn trust_over(&self, min_voxels: Option<u64>, max_rel_error: Option<f64>) -> Trust {
        Trust {
            min_voxels: self
                .min_voxels
                .or(min_voxels)
                .unwrap_or(crate::metrics::DEFAULT_MIN_VOXELS),
            max_rel_error: self
                .max_rel_error
                .or(max_rel_error)
                .unwrap_or(crate::metrics::DEFAULT_MAX_REL_ERROR),
        }
    }
}

/// `--tol` doubles the resolution from `--res` up to `--max-res`: one below it could refine
/// nothing, and would stop at once without saying so.
fn check_max_res(tol: Option<f64>, res: u32, max_res: u32) -> Result<()> {
    match tol {
        Some(_) if max_res < res => Err(InputError(format!(
            "--max-res {max_res} is below --res {res}: --tol refines from --res up to --max-res, so --max-res must be at least --res (a grid file's res and tol count as --res and --tol)"
        ))
        .into()),
        _ => Ok(()),
    }
}

/// `eval` of one design (`eval --designs` reads its rows in `eval.rs`).
pub struct EvalSettings {
    pub design: Design,
    pub regions: RegionSpec,
    /// The weights w_d, each once.
    pub weights: Vec<f64>,
    pub trust: Trust,
    /// The first resolution; `--tol` doubles it up to `max_res`.
    pub res: u32,
    pub tol: Option<f64>,
    pub max_res: u32,
    pub backend: BackendChoice,
    pub json: bool,
}

impl EvalSettings {
    pub fn from_args(args: &EvalArgs) -> Result<EvalSettings> {
        check_max_res(args.tol, args.res, args.max_res)?;
        let (design, file_regions) = args.design.resolve_with_regions()?;
        Ok(EvalSettings {
            regions: args.regions.spec(&file_regions)?,
            design,
            weights: crate::metrics::unique_weights(&args.wd),
            trust: args.trust.trust(),
            res: args.res,
            tol: args.tol,
            max_res: args.max_res,
            backend: args.backend,
            json: args.json,
        })
    }
}

/// `sweep`: the flags over the grid file's keys (or the mechanism's default grid) over the
/// defaults.
pub fn sweep_options(args: &SweepArgs) -> Result<SweepOptions> {
    let grid = match &args.grid {
        Some(path) => SweepGrid::load(path)?,
        None => SweepGrid::default_for(args.mechanism.unwrap_or_default()),
    };
    let regions = args.regions.spec(&FileRegions {
        require: grid.require,
        min_inv_cond: grid.min_inv_cond,
    })?;
    let given = args.minimize.as_deref().map(Objective::parse).transpose()?;
    let objective =
        ranking_objective(given, grid.minimize.clone(), grid.mechanism, regions.require)
            .map_err(|e| match e {
                RankingError::Objective(e) => anyhow::Error::from(e),
                RankingError::NoRequirement => InputError(
                    "--minimize ranks the designs that hold a required region: give --require cylinder=D,H or box=W,H (or require in the grid file)".into(),
                )
                .into(),
            })?;
    let resolution = args.res.or(grid.res).unwrap_or(64);
    let tol = args.tol.or(grid.tol);
    check_max_res(tol, resolution, args.max_res)?;
    Ok(SweepOptions {
        resolution,
        rows: crate::sweep::RowSpec {
            mechanism: grid.mechanism,
            weights: crate::metrics::unique_weights(
                &args
                    .wd
                    .clone()
                    .or(grid.wd.clone())
                    .unwrap_or_else(crate::sweep::default_weights),
            ),
            regions,
            objective,
            trust: args.trust.trust_over(grid.min_voxels, grid.max_rel_error),
        },
        grid,
        out: args.out.clone(),
        resume: args.resume,
        force: args.force,
        shard: args.shard,
        batch: args.batch as usize,
        share_classes: !args.no_class_sharing,
        refine: args.refine,
        tol,
        max_res: args.max_res,
        mixed_backends: args.mixed_backends,
        adaptive_batches: true,
        keep_sur_above_one: args.keep_sur_above_one,
        keep_under_resolved: args.keep_under_resolved,
        plot_format: args.format,
        stop_after: None,
    })
}

/// `merge`: the flags (a grid file's `tol` is the default of `--tol`, which the merge reads from
/// the shards' sweep.json).
pub fn merge_options(args: &MergeArgs) -> MergeOptions {
    MergeOptions {
        force: args.force,
        allow_partial: args.allow_partial,
        plot_format: args.format,
        tol: args.tol,
        max_res: args.max_res,
        mixed_backends: args.mixed_backends,
    }
}

/// `render`: the design, and the pictures to draw of it.
pub struct RenderSettings {
    pub design: Design,
    pub options: crate::output::render::RenderOptions,
    /// Replace pictures already in `options.out`.
    pub force: bool,
    pub backend: BackendChoice,
}

impl RenderSettings {
    pub fn from_args(args: RenderArgs) -> Result<RenderSettings> {
        let (design, file_regions) = args.design.resolve_with_regions()?;
        let regions = args.regions.spec(&file_regions)?;
        Ok(RenderSettings {
            design,
            options: crate::output::render::RenderOptions {
                out: args.out,
                slices: args.slices,
                axis: args.axis,
                px: args.px,
                color: args.color,
                top_layers: 64,
                outline: args.outline,
                top: args.top,
                res: args.res,
                regions,
                range: args.range,
            },
            force: args.force,
            backend: args.backend,
        })
    }
}

/// `export`: the design, the format (`--format`, else `--out`'s extension) and the file.
pub struct ExportSettings {
    pub design: Design,
    pub format: ExportFormat,
    /// `--out`, else `<design name>.<format>`.
    pub path: PathBuf,
    pub res: u32,
    pub all: bool,
    /// `--range`: the PLY's colour range (None: the feasible voxels').
    pub range: Option<crate::colormap::ColorRange>,
    pub force: bool,
    pub backend: BackendChoice,
}

impl ExportSettings {
    pub fn from_args(args: ExportArgs) -> Result<ExportSettings> {
        let design = args.design.resolve()?;
        let by_extension = args.out.as_deref().and_then(ExportFormat::of_path);
        let format = match (args.format, by_extension, &args.out) {
            (Some(f), _, _) | (None, Some(f), _) => f,
            (None, None, Some(out)) => {
                return Err(InputError(format!(
                    "--out {}: the file's extension names no export format: give an --out ending in {}, or --format",
                    out.display(),
                    ExportFormat::extensions_text()
                ))
                .into())
            }
            (None, None, None) => {
                return Err(InputError(format!(
                    "give --format (ply, vtp, vti, stl or obj), or an --out file ending in {}",
                    ExportFormat::extensions_text()
                ))
                .into())
            }
        };
        // A file named for another format would open in the wrong reader.
        if let (Some(named), Some(out)) = (by_extension, &args.out) {
            if named != format {
                return Err(InputError(format!(
                    "--out {} names a .{} file, but --format is {}: give an --out ending in .{2}, or leave --format out",
                    out.display(),
                    named.extension(),
                    format.extension(),
                ))
                .into());
            }
        }
        if args.all && !format.is_points() {
            return Err(InputError(format!(
                "--all applies to --format ply or vtp: {}",
                if format == ExportFormat::Vti {
                    "a .vti always holds every voxel"
                } else {
                    "a mesh is the workspace's surface"
                }
            ))
            .into());
        }
        if args.range.is_some() && format != ExportFormat::Ply {
            return Err(InputError(format!(
                "--range applies to --format ply: a .{} holds no colours",
                format.extension()
            ))
            .into());
        }
        let ext = format.extension();
        let path = args.out.unwrap_or_else(|| {
            // The stem capped, so that a long name stays a valid file name.
            let stem: String = crate::output::export::file_stem_of(&design.name)
                .chars()
                .take(100)
                .collect();
            format!("{stem}.{ext}").into()
        });
        Ok(ExportSettings {
            design,
            format,
            path,
            res: args.res,
            all: args.all,
            range: args.range,
            force: args.force,
            backend: args.backend,
        })
    }
}
