//! The seam between callers and evaluators: every caller (eval, bench, sweep, render) asks a
//! [`Backend`] for sums or fields and does not know whether the CPU or the GPU answers.

use crate::colormap::{colorize, ColorMode, ColorRange};
use crate::cpu::{self, Field};
use crate::gpu::{adapter, GpuError, GpuEvaluator};
use crate::mechanism::Mechanism;
use crate::regions::{RegionSpec, Regions};
use crate::sums::Sums;
use crate::workspace::{SampleGrid, VoxelGrid};

/// Which evaluator to use, as given by `--backend`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendChoice {
    /// A hardware GPU adapter when one exists, else the CPU with a one-line notice. A software
    /// adapter (lavapipe) is used only when WGPU_ADAPTER_NAME names it. With CI=true, finding no
    /// adapter at all is an error.
    Auto,
    /// The GPU; an error when no adapter exists.
    Gpu,
    /// The f64 CPU reference.
    Cpu,
}

// How a rendered lattice's third axis is combined, beside the lattices (so that the GPU
// evaluator below this module does not depend on it).
pub use crate::workspace::Through;

/// An evaluator: the f64 CPU reference or a GPU device.
pub enum Backend {
    Cpu,
    Gpu(Box<GpuEvaluator>),
}

impl Drop for Backend {
    /// A device whose work ran past `DEXMAP_GPU_TIMEOUT` would block its drop until that work
    /// ends (minutes, for a long job): it is leaked instead, so the error reaches the user at the
    /// timeout. The process is about to end with that error anyway.
    fn drop(&mut self) {
        if matches!(self, Backend::Gpu(g) if g.timed_out()) {
            std::mem::forget(std::mem::replace(self, Backend::Cpu));
        }
    }
}

/// Whether this process runs in CI, where a missing GPU adapter is an error and never a fallback.
pub fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true" || v == "1")
}

impl Backend {
    pub fn select(choice: BackendChoice) -> Result<Backend, GpuError> {
        match choice {
            BackendChoice::Cpu => Ok(Backend::Cpu),
            BackendChoice::Gpu => {
                crate::gpu::check_settings()?;
                Ok(Backend::Gpu(Box::new(GpuEvaluator::new()?)))
            }
            BackendChoice::Auto => {
                crate::gpu::check_settings()?;
                let instance = adapter::instance();
                match adapter::choose(adapter::all_adapters(&instance)) {
                    Ok(a) if !adapter::auto_takes(&a) => {
                        crate::notice(&format!(
                            "dexmap: only a software adapter ({}); using the CPU path, which is faster here (--backend gpu forces the adapter)",
                            a.get_info().name
                        ));
                        Ok(Backend::Cpu)
                    }
                    Ok(a) => Ok(Backend::Gpu(Box::new(GpuEvaluator::on(a)?))),
                    Err(e) if in_ci() => Err(e),
                    Err(e) => {
                        crate::notice(&format!(
                            "dexmap: no usable GPU adapter ({e}); using the CPU"
                        ));
                        Ok(Backend::Cpu)
                    }
                }
            }
        }
    }

    /// "cpu (f64, N threads)" or "gpu: <adapter> (<backend>)".
    pub fn name(&self) -> String {
        match self {
            Backend::Cpu => format!("cpu (f64, {} threads)", rayon::current_num_threads()),
            Backend::Gpu(g) => g.name(),
        }
    }

    /// Sums over every voxel of every job, and each job's usable regions under `spec`.
    pub fn reduce(
        &self,
        jobs: &[(&Mechanism, VoxelGrid)],
        spec: &RegionSpec,
    ) -> Result<Vec<(Sums, Regions)>, GpuError> {
        match self {
            Backend::Cpu => Ok(jobs
                .iter()
                .map(|(m, g)| crate::hierarchy::reduce_regions(m, g, spec))
                .collect()),
            Backend::Gpu(g) => g.reduce(jobs, spec),
        }
    }

    /// RGB pixels (rows from +y down) of a 2-D lattice coloured by 1/κ, or, through the
    /// lattice's third axis, by the best 1/κ (the top view) or by the worst where every point is
    /// feasible (the build view). The GPU makes the image off-screen; the CPU makes the same
    /// picture from the f64 reference.
    pub fn render(
        &self,
        m: &Mechanism,
        grid: &SampleGrid,
        through: Through,
        mode: ColorMode,
        range: ColorRange,
    ) -> Result<Vec<u8>, GpuError> {
        let field = match self {
            _ if !m.defined() => Field::unreachable([grid.dims[0], grid.dims[1], 1]),
            Backend::Gpu(g) => return g.render(m, grid, through, mode == ColorMode::Reason, range),
            Backend::Cpu => match through {
                Through::Slice => cpu::field(m, grid),
                Through::Best => cpu::field_max_z(m, grid),
                Through::AllFeasible => cpu::field_min_z(m, grid),
            },
        };
        Ok(colorize(&field, m.kind(), mode, range))
    }

    /// 1/κ and the fail code at every point. A 3-PUU whose home pose cannot be assembled has no
    /// workspace at all (docs/model.md §5): every point of its field is infeasible, coded NoIk.
    pub fn field(&self, m: &Mechanism, grid: &SampleGrid) -> Result<Field, GpuError> {
        if !m.defined() {
            return Ok(Field::unreachable(grid.dims));
        }
        match self {
            Backend::Cpu => Ok(cpu::field(m, grid)),
            Backend::Gpu(g) => g.field(m, grid),
        }
    }
}
