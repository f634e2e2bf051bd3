//! The `dexmap` command line: argument parsing, and the text and JSON each command prints.

use crate::backend::{Backend, BackendChoice};
use crate::design::{Design, DesignError, DesignInput, FileRegions, Located, DEFAULT_PRESET};
use crate::evaluate::evaluate;
use crate::gpu::adapter;
use crate::kinematics::{
    cone_angles, evaluate_point, forward_kinematics, inverse_kinematics_all, FailReason,
    ForwardSolutions, Puu3, Vec3,
};
use crate::mechanism::rotary_delta::{self, RotaryDelta};
use crate::mechanism::MechanismKind;
use crate::metrics::{Metrics, DEFAULT_WEIGHTS};
use crate::regions::{
    check_length, check_min_inv_cond, length_text, region_text, Answer, Fix, RegionError,
    RegionSpec, Requirement, Shape,
};
use crate::sweep::Objective;
use crate::workspace::RESOLUTION_RANGE;
use anyhow::Result;
use clap::{Args, Parser, Subcommand};
use serde_json::json;
use std::collections::BTreeMap;
use std::time::Instant;

/// Workspace and dexterity maps of translational parallel manipulators (the 3-PUU, the rotary delta).
#[derive(Debug, Parser)]
#[command(name = "dexmap", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
    /// No notices and no progress bars on stderr (errors are still printed).
    #[arg(short, long, global = true)]
    pub quiet: bool,
    /// CPU threads for the evaluation (default: one per core).
    #[arg(short = 'j', long, global = true, value_parser = clap::value_parser!(u16).range(1..=4096))]
    pub threads: Option<u16>,
    /// Evaluate every voxel, also where the design is mirror symmetric in y (by default such a
    /// design's grid is evaluated by halves: the same V, GDI and regions, fail counts by reason
    /// approximate).
    #[arg(long, global = true)]
    pub no_symmetry: bool,
}

/// Writes to standard output; a write that fails (a full disk, `> /dev/full`) is an error with a
/// message, and a closed pipe (`| head`) ends the program quietly, never a panic.
macro_rules! outln {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        writeln!(std::io::stdout().lock(), $($arg)*).map_err(crate::cli::output_error)?
    }};
}
macro_rules! out {
    ($($arg:tt)*) => {{
        use std::io::Write as _;
        write!(std::io::stdout().lock(), $($arg)*).map_err(crate::cli::output_error)?
    }};
}

/// Standard output was closed by the reader (`dexmap ... | head`): nothing more to say.
#[derive(Debug, thiserror::Error)]
#[error("standard output was closed")]
pub struct ClosedOutput;

/// The error for a failed write to standard output.
pub fn output_error(e: std::io::Error) -> anyhow::Error {
    if e.kind() == std::io::ErrorKind::BrokenPipe {
        ClosedOutput.into()
    } else {
        anyhow::anyhow!("cannot write to standard output: {e}")
    }
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate one design: workspace volume, GDI, SUR and the mixed index on a voxel grid.
    Eval(EvalArgs),
    /// Inverse kinematics at a platform position: slider displacements, cone angles, feasibility.
    Ik(IkArgs),
    /// Forward kinematics from slider displacements: the working solution and all real ones.
    Fk(FkArgs),
    /// Time the evaluation of a design (after a warm-up) and print voxels per second.
    Bench(BenchArgs),
    /// List the GPU adapters, the one dexmap would choose, and the limits that matter here.
    Info(InfoArgs),
    /// Evaluate a grid of designs (docs/model.md §7's 1568 by default): results.csv, summary.json
    /// with the optima per w_d and the Pareto front, and plots.
    Sweep(SweepArgs),
    /// Combine the folders of `sweep --shard k/n` runs into the results of one unsharded run.
    Merge(MergeArgs),
    /// PNG cross-sections of a design's workspace coloured by 1/κ, and a top view.
    ///
    /// With --min-inv-cond k the feasible points of 1/κ < k are hatched in grey, off the colour
    /// scale, with a white contour at k, and the colour bar is hatched below k and marked "k". A
    /// --require region is outlined where it is placed; one that does not hold (or is undecided)
    /// is still drawn, dashed in orange-red, at its best z (the widest placement of its height),
    /// and the title gives its margins. Its answer is printed as `eval` prints it.
    Render(RenderArgs),
    /// Write a design's voxels with 1/κ and fail reason as PLY or VTK ImageData (.vti).
    Export(ExportArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to standard output.
    Completions {
        /// The shell to complete for.
        shell: clap_complete::Shell,
    },
    /// Print the manual page (roff) to standard output: `dexmap man > dexmap.1`.
    Man,
}

fn parse_px(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    if (16..=2048).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{v} is out of range: px must be 16..=2048"))
    }
}

fn parse_export_res(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    let r = crate::output::export::EXPORT_RESOLUTION;
    if r.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is out of range: res must be {}..={}",
            r.start(),
            r.end()
        ))
    }
}

#[derive(Debug, Args)]
pub struct RenderArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// Output folder for slices_<axis>.png and top.png.
    #[arg(long, default_value = "render-out")]
    pub out: std::path::PathBuf,
    /// Number of cross-sections, evenly spaced through the workspace along --axis (1..=64).
    #[arg(long, default_value_t = 9, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub slices: u32,
    /// The axis the sections cut across.
    #[arg(long, value_enum, default_value_t = crate::output::render::Axis::Z)]
    pub axis: crate::output::render::Axis,
    /// Pixels along each side of a panel (16..=2048), independent of any voxel resolution.
    #[arg(long, default_value_t = 512, value_parser = parse_px)]
    pub px: u32,
    /// Colour unreachable points in one grey (dexterity) or by the failing constraint (reason).
    #[arg(long, value_enum, default_value_t = crate::colormap::ColorMode::Dexterity)]
    pub color: crate::colormap::ColorMode,
    /// Evaluator: auto, gpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// The region outlined on the slices and the top view: the usable cylinder, the usable box,
    /// or none (a --require outlines the required region instead).
    #[arg(long, value_enum, default_value_t = crate::output::render::Outline::Cylinder)]
    pub outline: crate::output::render::Outline,
    /// Top view: best (the best 1/κ over all z of the workspace), worst (the worst 1/κ over the
    /// z range of the required region, at its best z even when it does not hold, or of the
    /// usable cylinder without --require; unreachable where some z there is), or build (the
    /// (x, y) feasible at every z of the outlined region, coloured by the worst 1/κ there: what
    /// a printer can print). The default, auto, is worst with --require or --min-inv-cond > 0
    /// (so the weak spots show), else best.
    #[arg(long, value_enum, default_value_t = crate::output::render::TopView::Auto)]
    pub top: crate::output::render::TopView,
    /// Voxels along the longest box edge of the evaluation that finds the outlined region.
    #[arg(long, default_value_t = 64, value_parser = parse_resolution)]
    pub res: u32,
    /// Replace the pictures if they exist in --out.
    #[arg(long)]
    pub force: bool,
    /// The 1/κ range of the colour bar, LO,HI with 0 <= LO < HI <= 1 (the same for every
    /// picture, to compare designs); by default the range of the workspace's 1/κ.
    #[arg(long, value_parser = parse_range)]
    pub range: Option<crate::colormap::ColorRange>,
    #[command(flatten)]
    pub regions: RegionArgs,
}

fn parse_range(s: &str) -> Result<crate::colormap::ColorRange, String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    let bad = || format!("'{s}' is not a range: give LO,HI with 0 <= LO < HI <= 1 (e.g. 0.2,0.6)");
    let [lo, hi] = parts[..] else {
        return Err(bad());
    };
    let (lo, hi): (f64, f64) = (
        lo.parse().map_err(|_| bad())?,
        hi.parse().map_err(|_| bad())?,
    );
    if lo.is_finite() && hi.is_finite() && 0.0 <= lo && lo < hi && hi <= 1.0 {
        Ok(crate::colormap::ColorRange {
            lo: lo as f32,
            hi: hi as f32,
            floor: 0.0,
        })
    } else {
        Err(bad())
    }
}

#[derive(Debug, Args)]
pub struct ExportArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// ply (point cloud) or vti (VTK ImageData); without it, taken from --out's extension.
    #[arg(long, value_enum)]
    pub format: Option<crate::output::export::ExportFormat>,
    /// Voxels along the longest box edge (8..=256).
    #[arg(long, default_value_t = 64, value_parser = parse_export_res)]
    pub res: u32,
    /// Output file (default: <design name>.<format>).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// PLY: every voxel, not only the feasible ones.
    #[arg(long)]
    pub all: bool,
    /// Replace the output file if it exists.
    #[arg(long)]
    pub force: bool,
    /// Evaluator: auto, gpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
}

#[derive(Debug, Args)]
pub struct SweepArgs {
    /// A TOML grid file (mechanism = "3-puu" or "rotary-delta"; each of the mechanism's
    /// parameters as a value, a list, or { from, to, step }; filters = ["b < a"]; ratios = true).
    /// Without it: the mechanism's default grid (the paper's 1568 designs for the 3-PUU).
    pub grid: Option<String>,
    /// The mechanism of the default grid when no grid file is given (3-puu or rotary-delta).
    #[arg(long, value_enum, conflicts_with = "grid")]
    pub mechanism: Option<MechanismKind>,
    /// Output folder.
    #[arg(long, default_value = "sweep-out")]
    pub out: std::path::PathBuf,
    /// Voxels along the longest box edge of each design (8..=1024; default 64, or the file's res).
    #[arg(long, value_parser = parse_resolution)]
    pub res: Option<u32>,
    /// Weights w_d for the optima, comma-separated in [0, 1] (default 0, 0.1, ..., 1).
    #[arg(long, value_delimiter = ',', value_parser = parse_weight)]
    pub wd: Option<Vec<f64>>,
    /// Evaluator: auto, gpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Finish an interrupted sweep in --out without redoing the designs already in results.csv.
    #[arg(long)]
    pub resume: bool,
    /// Overwrite the results already in --out.
    #[arg(long, conflicts_with = "resume")]
    pub force: bool,
    /// Evaluate only shard k of n, e.g. --shard 3/8: a shard takes whole θ = 0 classes (designs
    /// that share one evaluation), balanced by designs, and deals out the designs without a
    /// class one by one, so the n shards together evaluate no more than one run does.
    #[arg(long)]
    pub shard: Option<crate::sweep::Shard>,
    /// After the grid, a local search from each w_d optimum within the grid's bounds (with a
    /// requirement also from its confirmed answer, keeping it held; its result is confirmed on a
    /// finer grid in turn).
    #[arg(long)]
    pub refine: bool,
    /// At most this many designs per evaluator call (memory grows with this, not with the
    /// sweep); batches are sized to take about half a second each within it.
    #[arg(long, default_value_t = 2048, value_parser = clap::value_parser!(u32).range(1..=1_000_000))]
    pub batch: u32,
    /// Evaluate every design even where a θ = 0 class (same a - b, l, α, Δd, η) was evaluated.
    #[arg(long)]
    pub no_class_sharing: bool,
    /// With --resume: allow rows from another kind of backend (GPU f32 and CPU f64) in one file.
    #[arg(long, requires = "resume")]
    pub mixed_backends: bool,
    /// Keep designs with SUR > 1 (the workspace leaves the robot size V*: the base prism, the
    /// rotary delta's arm cylinder; V* no longer bounds it) in the optima, the Pareto front and
    /// --refine; by default they are left out.
    #[arg(long = "keep-sur-above-1")]
    pub keep_sur_above_one: bool,
    /// Keep under-resolved designs (see --min-voxels and --max-rel-error) in the optima, the
    /// Pareto front, the best per α (ℓ/L for the rotary delta) and --refine; by default they
    /// are left out.
    #[arg(long)]
    pub keep_under_resolved: bool,
    /// Confirm each optimum at the resolution it needs: the designs whose interval of η overlaps
    /// the leader's are evaluated again at twice the resolution, and again, until the leader is
    /// clear of the rest or its relative error is below TOL (e.g. 0.005), up to --max-res.
    #[arg(long, value_parser = parse_tol, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// The finest resolution --tol goes to, and the confirmation of a requirement's answer
    /// (which doubles from --res until each design's answer is decided).
    #[arg(long, default_value_t = 256, value_parser = parse_resolution)]
    pub max_res: u32,
    #[command(flatten)]
    pub trust: TrustArgs,
    /// The plots' file format: png, svg (vector, for papers) or both.
    #[arg(long, value_enum, default_value_t = crate::output::plots::PlotFormat::Png)]
    pub format: crate::output::plots::PlotFormat,
    #[command(flatten)]
    pub regions: RegionArgs,
    /// With a requirement: what makes a design compact, smallest first: robot_size (V*, the
    /// default), a, l, stroke, or a weighted sum of a, b, l, stroke such as "2*a + l".
    #[arg(long)]
    pub minimize: Option<String>,
}

#[derive(Debug, Args)]
pub struct MergeArgs {
    /// Shard folders written by `dexmap sweep --shard k/n --out DIR`.
    #[arg(required = true)]
    pub dirs: Vec<std::path::PathBuf>,
    /// Output folder for the merged results, summary and plots.
    #[arg(long, default_value = "sweep-out")]
    pub out: std::path::PathBuf,
    /// Overwrite results already in --out (never one of the shard folders).
    #[arg(long)]
    pub force: bool,
    /// Merge the shards that are there even if some are missing or unfinished; the result is
    /// marked partial (summary.json and sweep.json).
    #[arg(long)]
    pub allow_partial: bool,
    /// The plots' file format: png, svg (vector, for papers) or both (default: the shards').
    #[arg(long, value_enum)]
    pub format: Option<crate::output::plots::PlotFormat>,
    /// Confirm each optimum over the merged results at the resolution it needs, as `sweep
    /// --tol` does (default: the grid file's `tol`, if it sets one); each shard's own
    /// confirmation saw only its designs.
    #[arg(long, value_parser = parse_tol, allow_hyphen_values = true)]
    pub tol: Option<f64>,
    /// The finest resolution --tol goes to, and the confirmation of a requirement's answer.
    #[arg(long, default_value_t = 256, value_parser = parse_resolution)]
    pub max_res: u32,
    /// Evaluator of --tol's re-evaluations: auto, gpu, or cpu (chosen only when there are any).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
}

/// A design: a preset name or TOML file, optionally with fields overridden by flags.
#[derive(Debug, Args, Clone)]
pub struct DesignArgs {
    /// Preset name (paper-max-volume, paper-max-sur, linear-delta, rotary-delta) or path of a
    /// TOML design file. Without it and without the required flags of the mechanism
    /// (--a/--b/--l/--alpha/--stroke for the 3-PUU), that mechanism's default preset is used.
    pub design: Option<String>,
    /// The mechanism of a design given by flags (3-puu or rotary-delta; default: the file's, or
    /// 3-puu).
    #[arg(long, value_enum)]
    pub mechanism: Option<MechanismKind>,
    #[command(flatten)]
    pub params: ParamFlags,
    /// Read the length flags that allow it (--a, --b, --l; --base, --platform, --forearm) as
    /// multiples of the mechanism's reference length (the stroke; the arm).
    #[arg(long)]
    pub ratios: bool,
    /// The length unit of the design's lengths, for reports, labels and requirements ("mm";
    /// overrides a file's or preset's `unit`; a design given by flags alone has none).
    #[arg(long)]
    pub unit: Option<String>,
}

/// One flag per parameter of every mechanism's table (`--a`, `--theta-min`, ...).
#[derive(Debug, Clone, Default)]
pub struct ParamFlags {
    /// The values given, by parameter key.
    pub values: BTreeMap<&'static str, f64>,
}

/// Every parameter key of every mechanism, once, with its help.
fn all_params() -> Vec<&'static crate::mechanism::ParamSpec> {
    let mut out: Vec<&'static crate::mechanism::ParamSpec> = Vec::new();
    for kind in MechanismKind::ALL {
        for p in kind.params() {
            if !out.iter().any(|q| q.key == p.key) {
                out.push(p);
            }
        }
    }
    out
}

impl clap::FromArgMatches for ParamFlags {
    fn from_arg_matches(matches: &clap::ArgMatches) -> Result<Self, clap::Error> {
        let mut values = BTreeMap::new();
        for p in all_params() {
            if let Some(v) = matches.get_one::<f64>(p.key) {
                values.insert(p.key, *v);
            }
        }
        Ok(ParamFlags { values })
    }
    fn update_from_arg_matches(&mut self, matches: &clap::ArgMatches) -> Result<(), clap::Error> {
        *self = Self::from_arg_matches(matches)?;
        Ok(())
    }
}

impl Args for ParamFlags {
    fn augment_args(cmd: clap::Command) -> clap::Command {
        all_params().into_iter().fold(cmd, |cmd, p| {
            cmd.arg(
                clap::Arg::new(p.key)
                    .long(p.flag)
                    .value_parser(clap::value_parser!(f64))
                    .allow_hyphen_values(true)
                    .help(p.help),
            )
        })
    }
    fn augment_args_for_update(cmd: clap::Command) -> clap::Command {
        Self::augment_args(cmd)
    }
}

/// Usable-region settings shared by eval, sweep and render.
#[derive(Debug, Args, Clone, Default)]
pub struct RegionArgs {
    /// Dexterity floor k of the usable regions: a voxel counts when it is feasible with 1/κ >= k
    /// (0..=1; default 0, or the file's min_inv_cond).
    #[arg(long, allow_hyphen_values = true)]
    pub min_inv_cond: Option<f64>,
    /// Report the widest usable cylinder and box of this height instead of the largest ones.
    #[arg(long, allow_hyphen_values = true, conflicts_with = "region_width")]
    pub region_height: Option<f64>,
    /// Report the tallest usable cylinder of this diameter and box of this width.
    #[arg(long, allow_hyphen_values = true)]
    pub region_width: Option<f64>,
    /// A required region, cylinder=D,H or box=W,H (absolute lengths in the design's unit): does
    /// the design hold it somewhere along z, and with what margins (or the file's require).
    #[arg(long)]
    pub require: Option<String>,
}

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

    pub fn resolve(&self) -> Result<Design, DesignError> {
        self.input()?.validate()
    }

    /// The design's values before validation: the preset or file (or the mechanism's default
    /// preset), with the flags over it.
    fn input(&self) -> Result<DesignInput, DesignError> {
        // A bad flag value is the error to report, before anything the flags leave missing.
        for (&field, &v) in &self.params.values {
            if !v.is_finite() {
                return Err(DesignError::OutOfRange {
                    field,
                    value: v,
                    range: all_params()
                        .into_iter()
                        .find(|p| p.key == field)
                        .map_or("a finite number", |p| p.range),
                    location: format!(" (--{})", field.replace('_', "-")),
                });
            }
        }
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
}

/// The preset a command uses for a mechanism when given no design.
fn default_preset(kind: MechanismKind) -> &'static str {
    match kind {
        MechanismKind::Puu3 => DEFAULT_PRESET,
        MechanismKind::RotaryDelta => "rotary-delta",
    }
}

fn parse_resolution(s: &str) -> Result<u32, String> {
    let v: u32 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    if RESOLUTION_RANGE.contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{v} is out of range: res must be {}..={}",
            RESOLUTION_RANGE.start(),
            RESOLUTION_RANGE.end()
        ))
    }
}

/// When a design's figures are too coarse to rank it (the `under_resolved` flag).
#[derive(Debug, Args)]
pub struct TrustArgs {
    /// A design with fewer feasible voxels than this is under-resolved (default 200, or the
    /// grid file's min_voxels).
    #[arg(long)]
    pub min_voxels: Option<u64>,
    /// A design whose V or GDI has a larger relative error estimate than this (0 < x <= 1) is
    /// under-resolved (default 0.05, or the grid file's max_rel_error).
    #[arg(long, value_parser = parse_rel_error, allow_hyphen_values = true)]
    pub max_rel_error: Option<f64>,
}

impl TrustArgs {
    pub fn trust(&self) -> crate::metrics::Trust {
        self.trust_over(None, None)
    }

    /// The thresholds, flags over a grid file's values over the defaults.
    pub fn trust_over(
        &self,
        min_voxels: Option<u64>,
        max_rel_error: Option<f64>,
    ) -> crate::metrics::Trust {
        crate::metrics::Trust {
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

fn parse_tol(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!("{s} is out of range: tol must be 0 < tol <= 1"))
    }
}

fn parse_rel_error(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 && v <= 1.0 {
        Ok(v)
    } else {
        Err(format!(
            "{s} is out of range: max_rel_error must be 0 < max_rel_error <= 1"
        ))
    }
}

fn parse_weight(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!("{s} is out of range: wd must be 0 <= wd <= 1"))
    }
}

fn parse_triple(s: &str) -> Result<[f64; 3], String> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != 3 {
        return Err(format!(
            "'{s}' must be three comma-separated numbers, like 0,0,-7"
        ));
    }
    let mut out = [0.0; 3];
    for (o, p) in out.iter_mut().zip(&parts) {
        let v: f64 = p.parse().map_err(|_| format!("'{p}' is not a number"))?;
        if !v.is_finite() || v.abs() > 1e12 {
            return Err(format!(
                "'{p}' is out of range: each value must be finite, |v| <= 1e12"
            ));
        }
        *o = v;
    }
    Ok(out)
}

#[derive(Debug, Args)]
pub struct EvalArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// Voxels along the longest edge of the workspace box (8..=1024).
    #[arg(long, default_value_t = 64, value_parser = parse_resolution)]
    pub res: u32,
    /// Weights w_d of the mixed index η = w_d·GDI + (1 - w_d)·SUR, comma-separated, each in [0, 1].
    #[arg(long, value_delimiter = ',', value_parser = parse_weight, default_values_t = DEFAULT_WEIGHTS)]
    pub wd: Vec<f64>,
    /// Evaluator: auto (GPU if an adapter exists, else CPU), gpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    #[command(flatten)]
    pub regions: RegionArgs,
    #[command(flatten)]
    pub trust: TrustArgs,
    /// Pick the resolution: double --res until the relative errors of V and GDI are below TOL
    /// (e.g. 0.005), up to --max-res.
    #[arg(long, value_parser = parse_tol, allow_hyphen_values = true, conflicts_with = "designs")]
    pub tol: Option<f64>,
    /// The finest resolution --tol goes to (with --require, --tol also doubles until the
    /// requirement's answer is decided).
    #[arg(long, default_value_t = 256, value_parser = parse_resolution)]
    pub max_res: u32,
    /// Print one JSON object instead of a table (with --designs: one JSON line per design).
    #[arg(long)]
    pub json: bool,
    /// Evaluate many designs in one call: a CSV file with a header (name, unit, mechanism,
    /// ratios, and the parameters: a, b, l, alpha, theta, stroke, cone for the 3-PUU; base,
    /// platform, forearm, arm, theta_min, theta_max, ball for the rotary delta) or JSON lines
    /// with those keys, `-` for standard input; ratios is true or false (1 or 0). Each
    /// row overrides the design given (or fills in from scratch); one CSV row (or JSON line)
    /// per design comes out, in order.
    #[arg(long)]
    pub designs: Option<String>,
}

#[derive(Debug, Args)]
pub struct IkArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// Platform position x,y,z (absolute units).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub p: [f64; 3],
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct FkArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// 3-PUU: slider displacements d1,d2,d3 (absolute units; the stroke is [-Δd/2, Δd/2]).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub d: Option<[f64; 3]>,
    /// Rotary delta: arm angles θ1,θ2,θ3 in degrees (from the base plane, positive down).
    #[arg(long, value_parser = parse_triple, allow_hyphen_values = true)]
    pub angles: Option<[f64; 3]>,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct BenchArgs {
    #[command(flatten)]
    pub design: DesignArgs,
    /// Voxels along the longest box edge (8..=1024).
    #[arg(long, default_value_t = 128, value_parser = parse_resolution)]
    pub res: u32,
    /// Designs evaluated together in one batch (copies of the design).
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..=100_000))]
    pub batch: u32,
    /// Evaluator: auto, gpu, or cpu.
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Timed runs after the warm-up (the best is reported).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u32).range(1..=1000))]
    pub runs: u32,
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

#[derive(Debug, Args)]
pub struct InfoArgs {
    /// Print JSON.
    #[arg(long)]
    pub json: bool,
}

/// An error that is the user's input, not the program: exit code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct InputError(pub String);

/// Runs a parsed command line.
pub fn run(cli: Cli) -> Result<()> {
    crate::QUIET.store(cli.quiet, std::sync::atomic::Ordering::Relaxed);
    crate::symmetry::set_enabled(!cli.no_symmetry);
    if let Some(n) = cli.threads {
        rayon::ThreadPoolBuilder::new()
            .num_threads(usize::from(n))
            .build_global()
            .map_err(|e| anyhow::anyhow!("cannot start {n} threads: {e}"))?;
    }
    match cli.command {
        Command::Eval(args) => eval(args),
        Command::Ik(args) => ik(args),
        Command::Fk(args) => fk(args),
        Command::Bench(args) => bench(args),
        Command::Info(args) => info(args),
        Command::Sweep(args) => sweep(args),
        Command::Merge(args) => merge(args),
        Command::Render(args) => render(args),
        Command::Export(args) => export(args),
        Command::Completions { shell } => {
            use clap::CommandFactory;
            let mut text = Vec::new();
            clap_complete::generate(shell, &mut Cli::command(), "dexmap", &mut text);
            out!("{}", String::from_utf8_lossy(&text));
            Ok(())
        }
        Command::Man => {
            use clap::CommandFactory;
            let mut text = Vec::new();
            clap_mangen::Man::new(Cli::command())
                .render(&mut text)
                .map_err(output_error)?;
            out!("{}", String::from_utf8_lossy(&text));
            Ok(())
        }
    }
}

fn render(args: RenderArgs) -> Result<()> {
    let (design, file_regions) = args.design.resolve_with_regions()?;
    let spec = args.regions.spec(&file_regions)?;
    crate::output::font::ensure_font().map_err(anyhow::Error::msg)?;
    let names = [
        format!("slices_{}.png", ["x", "y", "z"][args.axis as usize]),
        "top.png".to_string(),
    ];
    if let (false, Some(old)) = (
        args.force,
        names.iter().map(|n| args.out.join(n)).find(|p| p.exists()),
    ) {
        return Err(InputError(format!(
            "{} exists: pass --force to replace the pictures in {}, or choose another --out",
            old.display(),
            args.out.display()
        ))
        .into());
    }
    let backend = Backend::select(args.backend)?;
    let opts = crate::output::render::RenderOptions {
        out: args.out,
        slices: args.slices,
        axis: args.axis,
        px: args.px,
        color: args.color,
        top_layers: 64,
        outline: args.outline,
        top: args.top,
        res: args.res,
        regions: spec,
        range: args.range,
    };
    let t = Instant::now();
    let made = crate::output::render::render(&backend, &design, &opts)?;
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

/// A requirement's answer, margins and placement, as `eval` and `render` print it:
/// "cylinder=100,150: holds, diameter margin +12 mm (…), height margin …; placed at z …".
fn required_text(f: &crate::regions::RequiredFit, unit: &str) -> String {
    let q = &f.requirement;
    let margins = f.margins_text(unit);
    let placed = || {
        format!(
            "placed at z {} .. {}, 1/κ mean {:.4} min {:.4}",
            length_text(f.placed.z_lo, unit),
            length_text(f.placed.z_hi, unit),
            f.placed.mean_inv_cond,
            f.placed.min_inv_cond
        )
    };
    match f.answer {
        Answer::Holds => format!("{q}: holds, {margins}; {}", placed()),
        Answer::Fails => format!("{q}: does not hold, {margins}"),
        Answer::Undecided => format!(
            "{q}: UNDECIDED at this resolution (a margin's interval contains 0), {margins}{}; a finer --res (or --tol) decides it",
            if f.placed.voxels > 0 {
                format!("; fits the lattice, {}", placed())
            } else {
                String::new()
            }
        ),
    }
}

fn export(args: ExportArgs) -> Result<()> {
    let design = args.design.resolve()?;
    use crate::output::export::ExportFormat;
    let by_extension =
        args.out
            .as_ref()
            .and_then(|p| match p.extension()?.to_str()?.to_lowercase().as_str() {
                "ply" => Some(ExportFormat::Ply),
                "vti" => Some(ExportFormat::Vti),
                _ => None,
            });
    let format = args.format.or(by_extension).ok_or_else(|| {
        InputError("give --format ply or vti, or an --out file ending in .ply or .vti".into())
    })?;
    // A file named for the other format would open in the wrong reader.
    if let (Some(named), Some(out)) = (by_extension, &args.out) {
        if named != format {
            return Err(InputError(format!(
                "--out {} names a .{} file, but --format is {}: give an --out ending in .{2}, or leave --format out",
                out.display(),
                if named == ExportFormat::Ply { "ply" } else { "vti" },
                if format == ExportFormat::Ply { "ply" } else { "vti" },
            ))
            .into());
        }
    }
    if args.all && format == ExportFormat::Vti {
        return Err(InputError(
            "--all applies to --format ply: a .vti always holds every voxel".into(),
        )
        .into());
    }
    let backend = Backend::select(args.backend)?;
    let ext = match format {
        crate::output::export::ExportFormat::Ply => "ply",
        crate::output::export::ExportFormat::Vti => "vti",
    };
    let path = args.out.unwrap_or_else(|| {
        format!(
            "{}.{ext}",
            crate::output::export::file_stem_of(&design.name)
        )
        .into()
    });
    if path.exists() && !args.force {
        return Err(InputError(format!(
            "{} exists: pass --force to replace it, or choose another --out",
            path.display()
        ))
        .into());
    }
    let s = crate::output::export::export(&backend, &design, args.res, format, args.all, &path)?;
    outln!(
        "wrote {}: {} points ({} feasible) of a {} x {} x {} grid, voxel {:.5} {}",
        path.display(),
        s.points,
        s.feasible,
        s.dims[0],
        s.dims[1],
        s.dims[2],
        s.voxel_size,
        design.unit
    );
    Ok(())
}

/// Ctrl-C / SIGTERM: the first asks the sweep to stop after the batch in flight (the CSV stays
/// whole); a second one ends the process at once.
fn install_interrupt_handler() {
    let _ = ctrlc::set_handler(|| {
        if crate::sweep::INTERRUPTED.swap(true, std::sync::atomic::Ordering::SeqCst) {
            std::process::exit(130);
        }
        eprintln!("dexmap: stopping after the batch in flight (again to stop now)");
    });
}

fn sweep(args: SweepArgs) -> Result<()> {
    use crate::sweep::{self, grid::SweepGrid, SweepError, SweepOptions};
    let grid = match &args.grid {
        Some(path) => SweepGrid::load(path).map_err(|e| InputError(e.to_string()))?,
        None => SweepGrid::default_for(args.mechanism.unwrap_or_default()),
    };
    // The plots need the font: find out now, not after the sweep.
    crate::output::font::ensure_font().map_err(anyhow::Error::msg)?;
    let regions = args.regions.spec(&FileRegions {
        require: grid.require,
        min_inv_cond: grid.min_inv_cond,
    })?;
    let objective = match &args.minimize {
        Some(text) => Some(Objective::parse(text)?),
        None => grid.minimize.clone(),
    };
    if let Some(o) = &objective {
        o.check(grid.mechanism)?;
    }
    if objective.is_some() && regions.require.is_none() {
        return Err(InputError(
            "--minimize ranks the designs that hold a required region: give --require cylinder=D,H or box=W,H (or require in the grid file)".into(),
        )
        .into());
    }
    // A requirement always ranks by something: the overall size V* unless told otherwise.
    let objective = regions
        .require
        .map(|_| objective.unwrap_or(Objective::RobotSize));
    let resolution = args.res.or(grid.res).unwrap_or(64);
    check_max_res(args.tol.or(grid.tol), resolution, args.max_res)?;
    let backend = Backend::select(args.backend)?;
    let grid_tol = grid.tol;
    let opts = SweepOptions {
        resolution,
        rows: sweep::RowSpec {
            mechanism: grid.mechanism,
            weights: crate::metrics::unique_weights(
                &args
                    .wd
                    .clone()
                    .or(grid.wd.clone())
                    .unwrap_or_else(sweep::default_weights),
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
        tol: args.tol.or(grid_tol),
        max_res: args.max_res,
        mixed_backends: args.mixed_backends,
        adaptive_batches: true,
        keep_sur_above_one: args.keep_sur_above_one,
        keep_under_resolved: args.keep_under_resolved,
        plot_format: args.format,
        stop_after: None,
    };
    install_interrupt_handler();
    let report = match sweep::run(&backend, &opts) {
        Err(e @ (SweepError::Mismatch(_) | SweepError::Csv { .. })) => {
            return Err(InputError(e.to_string()).into())
        }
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
    print_report(&report, &opts.out)?;
    Ok(())
}

fn merge(args: MergeArgs) -> Result<()> {
    // The merge re-evaluates only for --tol (or a grid file's tol), on the backend asked for.
    use crate::sweep::SweepError;
    crate::output::font::ensure_font().map_err(anyhow::Error::msg)?;
    let options = crate::sweep::MergeOptions {
        force: args.force,
        allow_partial: args.allow_partial,
        plot_format: args.format,
        tol: args.tol,
        max_res: args.max_res,
    };
    let report = match crate::sweep::merge(
        || Backend::select(args.backend),
        &args.dirs,
        &args.out,
        &options,
    ) {
        Err(e @ (SweepError::Mismatch(_) | SweepError::Io { .. } | SweepError::Csv { .. })) => {
            return Err(InputError(e.to_string()).into())
        }
        other => other?,
    };
    print_report(&report, &args.out)?;
    Ok(())
}

fn print_report(report: &crate::sweep::SweepReport, out: &std::path::Path) -> Result<()> {
    out!("{}", report.summary.table());
    outln!(
        "{} designs ({} evaluated now, {} already done), {} with a workspace; {} on the Pareto front; {:.2} s",
        report.summary.designs,
        report.evaluated,
        report.skipped,
        report.summary.non_empty,
        report.summary.pareto_front.len(),
        report.seconds
    );
    if let Some(c) = report
        .summary
        .required
        .as_ref()
        .and_then(|r| r.confirmation.as_ref())
    {
        outln!(
            "confirming the requirement's answer on finer grids took {:.2} s of the run's {:.2} s ({:.1} %)",
            c.seconds,
            report.seconds,
            100.0 * c.seconds / report.seconds.max(1e-9)
        );
    }
    for r in &report.summary.refined {
        outln!(
            "refined w_d={}: {:.6} -> {:.6} (+{:.6}) in {} evaluations",
            crate::metrics::weight_key(r.wd),
            r.grid_mixed,
            r.refined_mixed,
            r.improvement,
            r.evaluations
        );
    }
    outln!(
        "wrote {}/{{results.csv, summary.json, sweep.json}} and {}",
        out.display(),
        report
            .plots
            .iter()
            .map(|p| p
                .file_name()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned())
            .collect::<Vec<_>>()
            .join(", ")
    );
    Ok(())
}

/// The exit code for an error: 2 for bad input (and an output folder another run holds), 130
/// for an interrupted sweep, 1 otherwise.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    let bad_setting = |g: &crate::gpu::GpuError| {
        matches!(
            g,
            crate::gpu::GpuError::BadSetting { .. } | crate::gpu::GpuError::Unsupported { .. }
        )
    };
    let bad_env = e
        .downcast_ref::<crate::gpu::GpuError>()
        .is_some_and(bad_setting)
        || matches!(
            e.downcast_ref::<crate::sweep::SweepError>(),
            Some(crate::sweep::SweepError::Gpu(g)) if bad_setting(g)
        )
        || matches!(
            e.downcast_ref::<crate::output::render::RenderError>(),
            Some(crate::output::render::RenderError::Gpu(g)) if bad_setting(g)
        );
    let locked = matches!(
        e.downcast_ref::<crate::sweep::SweepError>(),
        Some(crate::sweep::SweepError::Lock(_))
    ) || matches!(
        e.downcast_ref::<crate::output::render::RenderError>(),
        Some(crate::output::render::RenderError::Lock(_))
    );
    if e.downcast_ref::<DesignError>().is_some()
        || e.downcast_ref::<InputError>().is_some()
        || e.downcast_ref::<RegionError>().is_some()
        || locked
        || bad_env
    {
        2
    } else if matches!(
        e.downcast_ref::<crate::sweep::SweepError>(),
        Some(
            crate::sweep::SweepError::Interrupted { .. }
                | crate::sweep::SweepError::InterruptedRefine { .. }
                | crate::sweep::SweepError::InterruptedConfirm
        )
    ) {
        130
    } else {
        1
    }
}

/// The designs of an `eval --designs` input, each row over `base`; errors name the line.
fn designs_of(text: &str, origin: &str, base: &DesignInput) -> Result<Vec<Design>> {
    let keys: Vec<&str> = ["name", "unit", "mechanism", "ratios"]
        .into_iter()
        .chain(all_params().into_iter().map(|p| p.key))
        .collect();
    let bad = |line: usize, message: String| InputError(format!("{origin} line {line}: {message}"));
    // Rows as (line, key → text value).
    let mut rows: Vec<(usize, Vec<(String, String)>)> = Vec::new();
    if text.trim_start().starts_with('{') {
        for (n, line) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let v: serde_json::Map<String, serde_json::Value> = serde_json::from_str(line)
                .map_err(|e| bad(n + 1, format!("not a JSON object: {e}")))?;
            // A null is a value not given, as an empty CSV cell is.
            let fields = v
                .into_iter()
                .filter(|(_, v)| !v.is_null())
                .map(|(k, v)| (k, v.as_str().map_or_else(|| v.to_string(), str::to_string)))
                .collect();
            rows.push((n + 1, fields));
        }
    } else {
        let mut rdr = csv::ReaderBuilder::new()
            .trim(csv::Trim::All)
            .from_reader(text.as_bytes());
        let head: Vec<String> = rdr
            .headers()
            .map_err(|e| bad(1, e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        for (n, rec) in rdr.records().enumerate() {
            let rec = rec.map_err(|e| bad(n + 2, e.to_string()))?;
            rows.push((
                n + 2,
                head.iter()
                    .cloned()
                    .zip(rec.iter().map(str::to_string))
                    .collect(),
            ));
        }
    }
    let mut out = Vec::with_capacity(rows.len());
    for (line, fields) in rows {
        let mut input = DesignInput::default();
        // Anything but a plain truth value is refused: read as false, it would leave every
        // length of the row off by the factor Δd without a word.
        let ratios = match fields.iter().find(|(k, _)| k == "ratios") {
            None => false,
            Some((_, v)) => match v.to_ascii_lowercase().as_str() {
                "true" | "1" => true,
                "false" | "0" | "" => false,
                _ => {
                    return Err(bad(
                        line,
                        format!("ratios = '{v}' must be true or false (or 1 or 0; empty is false)"),
                    )
                    .into())
                }
            },
        };
        for (key, value) in &fields {
            let key = key.strip_suffix("_deg").unwrap_or(key);
            if !keys.contains(&key) {
                return Err(bad(
                    line,
                    format!("unknown key `{key}` (known: {})", keys.join(", ")),
                )
                .into());
            }
            let number = || -> Result<f64> {
                value
                    .parse::<f64>()
                    .map_err(|_| bad(line, format!("{key} = '{value}' is not a number")).into())
            };
            let located = |v: f64, ratio: bool| Located {
                value: v,
                location: format!(" ({origin} line {line})"),
                ratio,
            };
            match key {
                "name" => input.name = Some(value.clone()),
                "unit" => input.unit = Some(value.clone()),
                "ratios" => {}
                "mechanism" => {
                    let kind = MechanismKind::parse(value).ok_or_else(|| {
                        bad(
                            line,
                            format!(
                                "mechanism = '{value}' is unknown: it must be one of {}",
                                MechanismKind::names()
                            ),
                        )
                    })?;
                    input.mechanism = Some((kind, format!(" ({origin} line {line})")));
                }
                // An empty cell gives no value (a table of several mechanisms' designs leaves
                // the others' columns empty).
                _ if value.is_empty() => {}
                _ => {
                    let v = located(number()?, ratios);
                    input.values.insert(key.to_string(), v);
                }
            }
        }
        if input.name.is_none() {
            input.name = Some(format!("row{}", out.len()));
        }
        let design = base.clone().overridden_by(input).validate()?;
        out.push(design);
    }
    Ok(out)
}

/// `eval --designs`: many designs in one batch, one CSV row or JSON line each, in order.
fn eval_many(args: &EvalArgs, source: &str) -> Result<()> {
    let text = if source == "-" {
        std::io::read_to_string(std::io::stdin())
            .map_err(|e| InputError(format!("cannot read standard input: {e}")))?
    } else {
        std::fs::read_to_string(source)
            .map_err(|e| InputError(format!("cannot read {source}: {e}")))?
    };
    // The rows override the design given and its flags (--stroke 0.05 applies to every row
    // that has no stroke of its own).
    let base = match &args.design.design {
        Some(name) => DesignInput::load(name)?,
        None => DesignInput::default(),
    }
    .overridden_by(args.design.flags());
    let origin = if source == "-" {
        "standard input"
    } else {
        source
    };
    let designs = designs_of(&text, origin, &base)?;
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

fn eval(args: EvalArgs) -> Result<()> {
    if let Some(source) = &args.designs {
        return eval_many(&args, source);
    }
    check_max_res(args.tol, args.res, args.max_res)?;
    let (design, file_regions) = args.design.resolve_with_regions()?;
    let spec = args.regions.spec(&file_regions)?;
    let backend = Backend::select(args.backend)?;
    let weights = crate::metrics::unique_weights(&args.wd);
    let trust = args.trust.trust();
    let mut res = args.res;
    let metrics = loop {
        let mut m = evaluate(
            &backend,
            std::slice::from_ref(&design),
            res,
            &weights,
            &spec,
        )?
        .pop()
        .expect("one design in, one metrics out");
        m.judge(&trust);
        let Some(tol) = args.tol else { break m };
        // With a requirement, --tol also doubles until its answer is decided.
        let resolved = m.errors.volume_rel <= tol && m.errors.gdi_rel <= tol && decided(&m);
        if resolved || res >= args.max_res || m.feasible_voxels == 0 {
            break m;
        }
        res = (res * 2).min(args.max_res);
    };
    // Whether --tol was met (an empty workspace has nothing to resolve).
    let reached = args.tol.map(|tol| {
        metrics.feasible_voxels == 0
            || (metrics.errors.volume_rel <= tol
                && metrics.errors.gdi_rel <= tol
                && decided(&metrics))
    });
    if let (Some(tol), Some(false)) = (args.tol, reached) {
        crate::notice(&format!(
            "--tol {tol} not reached by --max-res {}: V ± {:.2} %, GDI ± {:.2} % there{} (a higher --max-res may reach it)",
            args.max_res,
            100.0 * metrics.errors.volume_rel,
            100.0 * metrics.errors.gdi_rel,
            if decided(&metrics) {
                ""
            } else {
                ", and the requirement still undecided"
            }
        ));
    }
    if args.json {
        let mut value = serde_json::to_value(&metrics)?;
        if let (Some(tol), Some(reached), Some(object)) = (args.tol, reached, value.as_object_mut())
        {
            object.insert(
                "tol".into(),
                serde_json::json!({ "tol": tol, "max_res": args.max_res, "reached": reached }),
            );
        }
        outln!("{}", serde_json::to_string_pretty(&value)?);
    } else {
        out!("{}", metrics_table(&metrics));
        if let (Some(tol), Some(reached)) = (args.tol, reached) {
            outln!(
                "{:<12} {tol} {} at res {}",
                "tol",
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

/// Whether a design's requirement, if it has one, is decided (holds or fails).
fn decided(m: &Metrics) -> bool {
    m.regions
        .required
        .is_none_or(|f| f.answer != Answer::Undecided)
}

/// The human-readable table of `dexmap eval`.
pub fn metrics_table(m: &Metrics) -> String {
    let mut s = String::new();
    let mut line = |k: &str, v: String| s.push_str(&format!("{k:<12} {v}\n"));
    line("design", m.design.to_string());
    line("backend", m.backend.clone());
    if !m.assembled {
        line(
            "workspace",
            match m.design.mechanism {
                MechanismKind::Puu3 => "empty: the home pose cannot be assembled (l < |a_1 - b_1|)",
                MechanismKind::RotaryDelta => {
                    "empty: the reference pose (every arm mid-range) cannot be assembled"
                }
            }
            .into(),
        );
    }
    line(
        "grid",
        format!(
            "{} x {} x {} voxels of {:.5} (res {}), box [{:.4}, {:.4}, {:.4}] .. [{:.4}, {:.4}, {:.4}]{}",
            m.dims[0],
            m.dims[1],
            m.dims[2],
            m.voxel_size,
            m.resolution,
            m.bbox_min[0],
            m.bbox_min[1],
            m.bbox_min[2],
            m.bbox_max[0],
            m.bbox_max[1],
            m.bbox_max[2],
            match (m.fitted_grid, m.box_growths) {
                (true, 0) => " (fitted to a thin workspace)".to_string(),
                (true, g) => format!(" (fitted to a thin workspace, grown {g}x)"),
                (false, 0) => String::new(),
                (false, g) => format!(" (grown {g}x)"),
            }
        ),
    );
    let e = &m.errors;
    let pm = |abs: f64, rel: f64| format!(" ± {abs:.2e} ({:.2} %)", 100.0 * rel);
    // Lengths and volumes with the design's unit (and litres beside mm or cm).
    let unit = m.design.unit.as_str();
    let (length, cubed) = if unit.is_empty() {
        (String::new(), String::new())
    } else {
        (format!(" {unit}"), format!(" {unit}³"))
    };
    let litres = |v: f64| match unit {
        "mm" | "cm" => format!(", {}", crate::regions::volume_text(v, unit)),
        _ => String::new(),
    };
    line(
        "volume",
        format!(
            "V = {:.6} ± {:.2e}{cubed} ({:.2} %){}   V/{}³ = {:.6}",
            m.volume,
            e.volume,
            100.0 * e.volume_rel,
            litres(m.volume),
            m.design.mechanism.reference_symbol(),
            m.volume_per_stroke3
        ),
    );
    line("GDI", format!("{:.6}{}", m.gdi, pm(e.gdi, e.gdi_rel)));
    line("max|p_z|", format!("{:.6}{length}", m.max_abs_z));
    line(
        "V*",
        format!("{:.6}{cubed}{}", m.robot_size, litres(m.robot_size)),
    );
    line(
        "SUR",
        format!(
            "{:.6}{}{}",
            m.sur,
            pm(e.sur, e.sur_rel),
            if m.sur_above_one {
                match m.design.mechanism {
                    MechanismKind::Puu3 => "   ABOVE 1: the workspace leaves the base prism (a sweep leaves such designs out of its optima)",
                    MechanismKind::RotaryDelta => "   ABOVE 1: the workspace leaves the arms' cylinder (a sweep leaves such designs out of its optima)",
                }
            } else {
                ""
            }
        ),
    );
    line(
        "mixed",
        m.mixed
            .iter()
            .map(|(w, v)| format!("w_d={w}: {v:.6}"))
            .collect::<Vec<_>>()
            .join("   "),
    );
    let unit = &m.design.unit;
    let r = &m.regions;
    let floor = if r.min_inv_cond > 0.0 {
        format!("   (1/κ >= {})", r.min_inv_cond)
    } else {
        String::new()
    };
    line(
        "usable",
        format!(
            "cylinder {}{floor}",
            region_text(Shape::Cylinder, &r.cylinder, unit)
        ),
    );
    line(
        "",
        format!("box      {}", region_text(Shape::Box, &r.cuboid, unit)),
    );
    if let Some(f) = &r.required {
        line("required", required_text(f, unit));
    }
    line(
        "voxels",
        format!("{} feasible of {}", m.feasible_voxels, m.total_voxels),
    );
    if m.under_resolved {
        line(
            "trust",
            if m.fitted_locally {
                "UNDER-RESOLVED: the grid was fitted around the home pose only (no probe of the whole box saw the workspace), so parts elsewhere may be missed; raise --res".to_string()
            } else {
                "UNDER-RESOLVED: too few feasible voxels or too large an error (--min-voxels, --max-rel-error); raise --res".to_string()
            },
        );
    }
    line(
        "fails",
        m.fail_counts
            .iter()
            .map(|(k, v)| format!("{k}: {v}"))
            .collect::<Vec<_>>()
            .join("   "),
    );
    line(
        "time",
        format!(
            "{:.4} s   {:.1} M voxels/s",
            m.seconds,
            m.voxels_per_second / 1e6
        ),
    );
    s
}

fn ik(args: IkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    if design.mechanism == MechanismKind::RotaryDelta {
        return ik_rotary_delta(&args, &design);
    }
    let m = Puu3::new(&design);
    let p = Vec3::from(args.p);
    let poses = inverse_kinematics_all(&m, &p);
    let mut reasons: Vec<Vec<&str>> = Vec::new();
    let mut d_out = Vec::new();
    let mut cones = Vec::new();
    for (limb, pose) in m.limbs.iter().zip(&poses) {
        let mut r = Vec::new();
        match pose {
            None => {
                r.push(FailReason::NoIk.key());
                d_out.push(None);
                cones.push(None);
            }
            Some(pose) => {
                if pose.d < -m.half_stroke {
                    r.push(FailReason::StrokeLow.key());
                }
                if pose.d > m.half_stroke {
                    r.push(FailReason::StrokeHigh.key());
                }
                let g = cone_angles(limb, &pose.link_dir);
                if g[0].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis1.key());
                }
                if g[1].abs() > m.sin_cone.asin() {
                    r.push(FailReason::ConeAxis2.key());
                }
                d_out.push(Some(pose.d));
                cones.push(Some([g[0].to_degrees(), g[1].to_degrees()]));
            }
        }
        reasons.push(r);
    }
    let assembled = m.home.is_some();
    let point = evaluate_point(&m, &p);
    let feasible = assembled && point.is_ok();
    let inv_cond = point.ok().filter(|_| assembled);
    if args.json {
        let v = json!({
            "design": design,
            "p": args.p,
            "d": d_out,
            "cone_angles_deg": cones,
            "feasible": feasible,
            "assembled": assembled,
            "reasons": reasons,
            "reason": if !assembled { Some("not_assembled") } else { point.err().map(FailReason::key) },
            "inverse_condition": inv_cond,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("p            [{}, {}, {}]", p.x, p.y, p.z);
        for i in 0..3 {
            let d = d_out[i].map_or("unreachable".to_string(), |d| format!("{d:.9}"));
            let c = cones[i].map_or("-".to_string(), |c| format!("{:.4}°, {:.4}°", c[0], c[1]));
            let r = if reasons[i].is_empty() {
                "ok".to_string()
            } else {
                reasons[i].join(", ")
            };
            outln!("limb {}       d = {d}   cone angles {c}   {r}", i + 1);
        }
        if !assembled {
            outln!("workspace    empty: the home pose cannot be assembled");
        }
        outln!(
            "feasible     {feasible}{}",
            inv_cond.map_or(String::new(), |v| format!("   1/κ = {v:.6}"))
        );
    }
    Ok(())
}

/// FK's working point, every real solution, and why there is none, for both mechanisms.
fn fk_points(sol: &ForwardSolutions) -> (Option<Vec3>, Vec<[f64; 3]>, Option<&'static str>) {
    match sol {
        ForwardSolutions::None => (None, vec![], Some("the three spheres do not meet")),
        ForwardSolutions::Degenerate => (
            None,
            vec![],
            Some("degenerate: the sphere centres are collinear, no isolated solution"),
        ),
        ForwardSolutions::Points(p) => (
            sol.working(),
            p.iter().map(|v| [v.x, v.y, v.z]).collect(),
            None,
        ),
    }
}

/// The text lines of FK's working point and solutions.
fn print_fk_points(
    working: Option<[f64; 3]>,
    solutions: &[[f64; 3]],
    reason: Option<&str>,
) -> Result<()> {
    match working {
        Some(p) => outln!("p            [{:.9}, {:.9}, {:.9}]", p[0], p[1], p[2]),
        None => outln!("p            none: {}", reason.unwrap_or("")),
    }
    for (i, s) in solutions.iter().enumerate() {
        outln!(
            "solution {}   [{:.9}, {:.9}, {:.9}]{}",
            i + 1,
            s[0],
            s[1],
            s[2],
            if i == 0 { "   (working: lower)" } else { "" }
        );
    }
    Ok(())
}

fn fk(args: FkArgs) -> Result<()> {
    let design = args.design.resolve()?;
    if design.mechanism == MechanismKind::RotaryDelta {
        return fk_rotary_delta(&args, &design);
    }
    let Some(d) = args.d else {
        return Err(InputError(
            "fk of a 3-PUU needs the slider displacements: --d d1,d2,d3 (--angles is for the rotary delta)"
                .into(),
        )
        .into());
    };
    let m = Puu3::new(&design);
    let sol = forward_kinematics(&m, d);
    let (working, solutions, reason) = fk_points(&sol);
    let in_stroke = d.iter().all(|d| d.abs() <= m.half_stroke);
    let working_arr = working.map(|v| [v.x, v.y, v.z]);
    if args.json {
        let v = json!({
            "design": design,
            "d": d,
            "p": working_arr,
            "reason": reason,
            "solutions": solutions,
            "within_stroke": in_stroke,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("d            [{}, {}, {}]", d[0], d[1], d[2]);
        print_fk_points(working_arr, &solutions, reason)?;
        if !in_stroke {
            outln!(
                "note         some d_i is outside the stroke [-{0}, {0}]",
                m.half_stroke
            );
        }
    }
    Ok(())
}

/// `ik` of a rotary delta: each arm's angle on the working branch (elbow out), the forearm's
/// out-of-plane angle asin(f_i·t_i), and the constraints each limb fails.
fn ik_rotary_delta(args: &IkArgs, design: &Design) -> Result<()> {
    let m = RotaryDelta::new(&rotary_delta::DeltaParams::of(design));
    let p = Vec3::from(args.p);
    let reasons_of = MechanismKind::RotaryDelta.reasons();
    let key = |code: u8| reasons_of[usize::from(code) - 1].key;
    let mut angles = Vec::new();
    let mut out_of_plane = Vec::new();
    let mut reasons: Vec<Vec<&str>> = Vec::new();
    for limb in &m.limbs {
        let mut r = Vec::new();
        match rotary_delta::inverse_kinematics(&m, limb, &p) {
            None => {
                r.push(key(rotary_delta::NO_IK));
                angles.push(None);
                out_of_plane.push(None);
            }
            Some(pose) => {
                if pose.pseudo < m.pseudo_min {
                    r.push(key(rotary_delta::ANGLE_LOW));
                }
                if pose.pseudo > m.pseudo_max {
                    r.push(key(rotary_delta::ANGLE_HIGH));
                }
                if p.dot(&limb.tangent).abs() > m.ball_reach {
                    r.push(key(rotary_delta::BALL_JOINT));
                }
                angles.push(Some(pose.angle().to_degrees()));
                let s = pose.forearm_dir.dot(&limb.tangent).clamp(-1.0, 1.0);
                out_of_plane.push(Some(s.asin().to_degrees()));
            }
        }
        reasons.push(r);
    }
    let assembled = m.reference.is_some();
    let point = rotary_delta::evaluate_point(&m, &p);
    let feasible = assembled && point.is_ok();
    let inv_cond = point.ok().filter(|_| assembled);
    // Which FK solution of its own arm angles p is (where every arm reaches it): the working
    // lower one, or the upper one, where the arms would drive the platform elsewhere.
    let mode = match rotary_delta::inverse_kinematics_all(&m, &p) {
        [Some(a), Some(b), Some(c)] => Some(
            rotary_delta::working_mode([&a.forearm_dir, &b.forearm_dir, &c.forearm_dir]).0 < 0.0,
        ),
        _ => None,
    };
    if args.json {
        let v = json!({
            "design": design,
            "p": args.p,
            "angles_deg": angles,
            "forearm_out_of_plane_deg": out_of_plane,
            "mode": mode.map(|lower| if lower { "lower" } else { "upper" }),
            "feasible": feasible,
            "assembled": assembled,
            "reasons": reasons,
            "reason": if !assembled { Some("not_assembled") } else { point.err().map(key) },
            "inverse_condition": inv_cond,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!("p            [{}, {}, {}]", p.x, p.y, p.z);
        for i in 0..3 {
            let a = angles[i].map_or("unreachable".to_string(), |a| format!("{a:.9}°"));
            let o = out_of_plane[i].map_or("-".to_string(), |o| format!("{o:.4}°"));
            let r = if reasons[i].is_empty() {
                "ok".to_string()
            } else {
                reasons[i].join(", ")
            };
            outln!(
                "limb {}       θ = {a}   forearm out of plane {o}   {r}",
                i + 1
            );
        }
        match mode {
            Some(true) => outln!("mode         lower: the working FK solution of these angles"),
            Some(false) => outln!(
                "mode         upper: the arms at these angles hold the platform at their lower FK solution instead ({})",
                key(rotary_delta::UPPER_MODE)
            ),
            None => {}
        }
        if !assembled {
            outln!("workspace    empty: the reference pose cannot be assembled");
        }
        outln!(
            "feasible     {feasible}{}",
            inv_cond.map_or(String::new(), |v| format!("   1/κ = {v:.6}"))
        );
    }
    Ok(())
}

/// `fk` of a rotary delta: both solutions for the arm angles, the lower one marked working.
fn fk_rotary_delta(args: &FkArgs, design: &Design) -> Result<()> {
    let Some(angles) = args.angles else {
        return Err(InputError(
            "fk of a rotary delta needs the arm angles: --angles θ1,θ2,θ3 in degrees (--d is for the 3-PUU)"
                .into(),
        )
        .into());
    };
    let m = RotaryDelta::new(&rotary_delta::DeltaParams::of(design));
    let sol = rotary_delta::forward_kinematics(&m, angles.map(f64::to_radians));
    let (working, solutions, reason) = fk_points(&sol);
    let (lo, hi) = (m.params.theta_min, m.params.theta_max);
    let in_range = angles.iter().all(|a| (lo..=hi).contains(a));
    let working_arr = working.map(|v| [v.x, v.y, v.z]);
    if args.json {
        let v = json!({
            "design": design,
            "angles_deg": angles,
            "p": working_arr,
            "reason": reason,
            "solutions": solutions,
            "within_limits": in_range,
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {design}");
        outln!(
            "angles       [{}°, {}°, {}°]",
            angles[0],
            angles[1],
            angles[2]
        );
        print_fk_points(working_arr, &solutions, reason)?;
        if !in_range {
            outln!("note         some θ_i is outside the limits [{lo}°, {hi}°]");
        }
    }
    Ok(())
}

fn bench(args: BenchArgs) -> Result<()> {
    let design = args.design.resolve()?;
    let backend = Backend::select(args.backend)?;
    let designs = vec![design.clone(); args.batch as usize];
    // Warm-up: pipelines, caches, thread pool.
    let spec = RegionSpec::default();
    evaluate(&backend, &designs, args.res, &DEFAULT_WEIGHTS, &spec)?;
    let mut best = f64::INFINITY;
    let mut voxels = 0u64;
    for _ in 0..args.runs {
        let t = Instant::now();
        let metrics = evaluate(&backend, &designs, args.res, &DEFAULT_WEIGHTS, &spec)?;
        best = best.min(t.elapsed().as_secs_f64());
        voxels = metrics.iter().map(|m| m.total_voxels).sum();
    }
    let vps = voxels as f64 / best;
    if args.json {
        let v = json!({
            "design": design.name,
            "backend": backend.name(),
            "resolution": args.res,
            "batch": args.batch,
            "runs": args.runs,
            "total_voxels": voxels,
            "seconds": best,
            "voxels_per_second": vps,
            "designs_per_second": f64::from(args.batch) / best,
            "voxels_per_thread": match &backend {
                Backend::Gpu(g) => Some(g.voxels_per_thread()),
                Backend::Cpu => None,
            },
            "sums": match &backend {
                Backend::Gpu(g) => Some(g.kernel_shape().sums()),
                Backend::Cpu => None,
            },
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
    } else {
        outln!("design       {}", design.name);
        outln!("backend      {}", backend.name());
        if let Backend::Gpu(g) = &backend {
            outln!("kernel       {}", g.kernel_shape());
        }
        outln!(
            "work         {} design(s) at res {}: {} voxels",
            args.batch,
            args.res,
            voxels
        );
        outln!("best of {}    {:.4} s", args.runs, best);
        outln!("voxels/s     {:.3e}", vps);
    }
    Ok(())
}

fn info(args: InfoArgs) -> Result<()> {
    let instance = adapter::instance();
    let adapters = adapter::all_adapters(&instance);
    let summaries: Vec<_> = adapters.iter().map(adapter::summary).collect();
    let chosen = adapter::choose(adapters).map(|a| {
        let auto = if adapter::auto_takes(&a) {
            "gpu"
        } else {
            "cpu"
        };
        (adapter::summary(&a), auto)
    });
    if args.json {
        let v = json!({
            "adapters": summaries,
            "chosen": chosen.as_ref().ok().map(|(c, _)| c),
            "auto": chosen.as_ref().map_or("cpu", |(_, auto)| *auto),
            "error": chosen.as_ref().err().map(|e| e.to_string()),
            "cpu_threads": rayon::current_num_threads(),
        });
        outln!("{}", serde_json::to_string_pretty(&v)?);
        return Ok(());
    }
    if summaries.is_empty() {
        outln!("no GPU adapters found");
    }
    for s in &summaries {
        outln!("adapter      {} ({}, {})", s.name, s.backend, s.device_type);
        outln!("  driver     {}", s.driver);
        outln!("  compute    {}", if s.compute { "yes" } else { "no" });
        outln!(
            "  limits     storage binding {} MiB, buffer {} MiB, {} workgroups/dim, {} invocations/workgroup, {} KiB workgroup storage, {} storage buffers/stage",
            s.max_storage_buffer_binding_size >> 20,
            s.max_buffer_size >> 20,
            s.max_compute_workgroups_per_dimension,
            s.max_compute_invocations_per_workgroup,
            s.max_compute_workgroup_storage_size >> 10,
            s.max_storage_buffers_per_shader_stage
        );
        outln!(
            "  reduce     {} voxels a thread, sums by {} (subgroups of {}..{})",
            s.voxels_per_thread,
            if s.subgroups { "subgroups" } else { "tree" },
            s.subgroup_sizes[0],
            s.subgroup_sizes[1]
        );
    }
    match chosen {
        Ok((c, auto)) => {
            outln!(
                "chosen       {} ({}): what --backend gpu uses",
                c.name,
                c.backend
            );
            outln!(
                "auto         {}",
                if auto == "gpu" {
                    "the chosen adapter"
                } else {
                    "the CPU path: the chosen adapter is a software one, slower here (WGPU_ADAPTER_NAME or --backend gpu takes it)"
                }
            );
        }
        Err(e) => {
            outln!("chosen       none: {e}");
            outln!("auto         the CPU path (an error where CI=true)");
        }
    }
    outln!("cpu threads  {}", rayon::current_num_threads());
    Ok(())
}
