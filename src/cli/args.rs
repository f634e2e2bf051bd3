//! The command line's schema: every command and flag (clap), the flags generated from the
//! mechanisms' parameter tables, and the parsers that check a flag's value on its own. What
//! the flags mean together (flags over files over defaults) is `settings.rs`'s.

use crate::backend::BackendChoice;
use crate::mechanism::MechanismKind;
use crate::metrics::DEFAULT_WEIGHTS;
use clap::{Args, Parser, Subcommand};
use std::collections::BTreeMap;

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
    /// On the CPU, evaluate every grid voxel by voxel. By default a grid of more than 2^21 voxels
    /// (finer than res 128) is evaluated hierarchically, unless --min-inv-cond is set: cells that no constraint surface cuts are
    /// settled whole and their Σ1/κ taken by quadrature, its error added to GDI's (the same V,
    /// fail counts and regions; GDI within its error; faster on fine grids).
    #[arg(long, global = true)]
    pub dense: bool,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Evaluate one design: workspace volume, GDI, SUR and the mixed index on a voxel grid.
    Eval(EvalArgs),
    /// Inverse kinematics at a platform position: the actuators' values (3-PUU slider
    /// displacements, rotary-delta arm angles), the joints' angles, feasibility.
    Ik(IkArgs),
    /// Forward kinematics from the actuators' values (--d for the 3-PUU, --angles for the rotary
    /// delta): the working solution and all real ones.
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
    /// Write a design's voxels with 1/κ and fail reason as PLY, VTK PolyData (.vtp) or ImageData
    /// (.vti), or its workspace's closed surface and usable cylinder and box as STL or OBJ.
    Export(ExportArgs),
    /// Print a shell completion script (bash, zsh, fish, elvish, powershell) to standard output.
    Completions {
        /// The shell to complete for.
        shell: clap_complete::Shell,
    },
    /// Print a manual page (roff) to standard output: `dexmap man > dexmap.1`, and a command's
    /// own page (its options), as the first one's list names them: `dexmap man eval >
    /// dexmap-eval.1`.
    Man {
        /// The command whose page to print (eval, sweep, ...); without it, dexmap's own page.
        command: Option<String>,
    },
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
    /// picture, to compare designs); by default the range of the workspace's 1/κ, padded by 2 %
    /// of it (at least 0.005) either way.
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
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
    /// ply (point cloud), vtp (VTK points), vti (VTK ImageData), stl or obj (the workspace's
    /// closed surface in the design's unit; the usable cylinder and box as the OBJ's objects
    /// usable_cylinder and usable_box, or as <stem>.usable_cylinder.stl and
    /// <stem>.usable_box.stl beside the STL); without it, taken from --out's extension.
    #[arg(long, value_enum)]
    pub format: Option<crate::output::export::ExportFormat>,
    /// Voxels along the longest box edge (8..=256).
    #[arg(long, default_value_t = 64, value_parser = parse_export_res)]
    pub res: u32,
    /// Output file (default: <design name>.<format>).
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
    /// PLY, VTP: every voxel, not only the feasible ones (an infeasible one's 1/κ is NaN in a
    /// VTP, 0 in a PLY, which has no missing value: its fail_reason tells it apart).
    #[arg(long)]
    pub all: bool,
    /// PLY: the 1/κ range of the colours, LO,HI with 0 <= LO < HI <= 1 (as render's --range); by
    /// default the range of the feasible voxels' 1/κ, padded by 2 % of it (at least 0.005) either
    /// way, as the renders pick it.
    #[arg(long, value_parser = parse_range, allow_hyphen_values = true)]
    pub range: Option<crate::colormap::ColorRange>,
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
    /// rotary delta's arm cylinder; V* no longer bounds it) in the optima, the largest workspace
    /// and regions, the Pareto front, the best per α and --refine; by default they are left out.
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
    #[arg(long, default_value_t = 256, value_parser = parse_max_resolution)]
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
    #[arg(long, default_value_t = 256, value_parser = parse_max_resolution)]
    pub max_res: u32,
    /// Evaluator of --tol's re-evaluations: auto, gpu, or cpu (chosen only when there are any).
    #[arg(long, value_enum, default_value_t = BackendChoice::Auto)]
    pub backend: BackendChoice,
    /// Merge shards computed on different kinds of backend (GPU f32 and CPU f64) into one file;
    /// refused by default.
    #[arg(long)]
    pub mixed_backends: bool,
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
    /// multiples of the mechanism's reference length (the stroke; the arm); with `eval
    /// --designs`, also the rows that give no `ratios` of their own.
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
pub(crate) fn all_params() -> Vec<&'static crate::mechanism::ParamSpec> {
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

fn parse_resolution(s: &str) -> Result<u32, String> {
    parse_resolution_of("--res", s)
}

fn parse_max_resolution(s: &str) -> Result<u32, String> {
    parse_resolution_of("--max-res", s)
}

/// A resolution flag's value, its range named with the flag (--max-res was refused as "res must
/// be 8..=1024").
fn parse_resolution_of(flag: &str, s: &str) -> Result<u32, String> {
    let v: u32 = s
        .parse()
        .map_err(|_| format!("'{s}' is not a whole number"))?;
    crate::workspace::check_resolution(flag, v)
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

fn parse_number(s: &str) -> Result<f64, String> {
    s.parse().map_err(|_| format!("'{s}' is not a number"))
}

fn parse_tol(s: &str) -> Result<f64, String> {
    crate::metrics::check_fraction("tol", parse_number(s)?)
}

fn parse_rel_error(s: &str) -> Result<f64, String> {
    crate::metrics::check_fraction("max_rel_error", parse_number(s)?)
}

fn parse_weight(s: &str) -> Result<f64, String> {
    crate::metrics::check_weight(parse_number(s)?)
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
    #[arg(long, default_value_t = 256, value_parser = parse_max_resolution)]
    pub max_res: u32,
    /// Print one JSON object instead of a table (with --designs: one JSON line per design).
    #[arg(long)]
    pub json: bool,
    /// Evaluate many designs in one call: a CSV file whose first line is a header naming the
    /// keys (name, unit, mechanism, ratios, and the parameters: a, b, l, alpha, theta, stroke,
    /// cone for the 3-PUU; base, platform, forearm, arm, theta_min, theta_max, ball for the
    /// rotary delta), JSON lines or a JSON array of objects with those keys (each key once), `-`
    /// for standard input; ratios is true or false (1 or 0). --ratios applies to the rows that
    /// give no ratios of their own (a row's own ratios wins; an empty cell gives none). Each row
    /// overrides the design given (or fills in from scratch); one CSV row (or JSON line) per
    /// design comes out, in order.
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
