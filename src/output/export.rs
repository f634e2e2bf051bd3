//! 3-D export of a design's voxels: PLY point clouds (MeshLab, CloudCompare) and VTK ImageData
//! `.vti` (ParaView), each with 1/κ and the fail reason per voxel. Files are written through a
//! temporary name.

use super::io::{write_atomic, FileLock};
use super::render::RenderError;
use crate::backend::Backend;
use crate::colormap::ColorRange;
use crate::design::Design;
use crate::evaluate::design_grid;
use crate::mechanism::{Mechanism, MechanismKind};
use crate::metrics::Metrics;
use crate::workspace::{SampleGrid, VoxelGrid};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

/// Accepted voxel resolutions of an export (the field is held in memory: 5 bytes a voxel).
pub const EXPORT_RESOLUTION: std::ops::RangeInclusive<u32> = 8..=256;

/// File formats of `dexmap export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// Binary little-endian PLY: per point (voxel centre) x, y, z, quality (1/κ, float), red,
    /// green, blue (the renders' colours and 1/κ range), inv_condition (float), fail_reason
    /// (uchar).
    Ply,
    /// VTK XML ImageData, zlib-compressed: the whole grid, cell data (one value a voxel)
    /// inv_condition (Float32, NaN outside the workspace) and fail_reason (UInt8), field data
    /// with the unit, the design, V, GDI, SUR and the reason codes' names.
    Vti,
}

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportSummary {
    pub points: u64,
    pub feasible: u64,
    pub dims: [u32; 3],
    pub voxel_size: f64,
}

/// A design's name as a file stem: letters, digits, '-', '_' and '.' kept, anything else
/// (path separators included) made '_', no leading dot, and "design" for an empty name, so
/// that a name never writes outside the folder or a hidden file.
pub fn file_stem_of(name: &str) -> String {
    let cleaned: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "-_.".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    let trimmed = cleaned.trim_start_matches('.');
    if trimmed.is_empty() {
        "design".to_string()
    } else {
        trimmed.to_string()
    }
}

/// Evaluates the design's voxel grid at `res` in field mode and writes it to `path`. A PLY holds
/// the feasible voxels, or every voxel with `all`, coloured over `range` (None: the range of the
/// feasible voxels' 1/κ, as the renders pick it); a VTI always holds the whole grid.
pub fn export(
    backend: &Backend,
    design: &Design,
    res: u32,
    format: ExportFormat,
    all: bool,
    range: Option<ColorRange>,
    path: &Path,
) -> Result<ExportSummary, RenderError> {
    // The file itself is locked for the write (its lock removed after); see FileLock.
    let _lock = FileLock::acquire(path)?;
    let m = Mechanism::new(design);
    let grid = design_grid(&m, res).ok_or_else(|| {
        RenderError::Empty(format!(
            "{}: the workspace is empty; nothing to export",
            design.name
        ))
    })?;
    let field = backend.field(&m, &SampleGrid::from_voxels(&grid))?;
    let feasible = field.reason.iter().filter(|&&r| r == 0).count() as u64;
    let bytes = match format {
        ExportFormat::Ply => {
            let range = range.unwrap_or_else(|| feasible_range(&field));
            ply(&grid, &field, design.mechanism, all, range)
        }
        ExportFormat::Vti => {
            // V, GDI, SUR and their errors as `eval` reports them at this resolution.
            let metrics = crate::evaluate::evaluate(
                backend,
                std::slice::from_ref(design),
                res,
                &[],
                &crate::regions::RegionSpec::default(),
            )?
            .pop();
            vti(&grid, &field, design, metrics.as_ref())
        }
    };
    write_atomic(path, &bytes).map_err(|e| RenderError::Draw(e.to_string()))?;
    Ok(ExportSummary {
        points: match format {
            ExportFormat::Ply if !all => feasible,
            _ => grid.total(),
        },
        feasible,
        dims: grid.dims,
        voxel_size: grid.voxel_size,
    })
}

/// The renders' automatic colour range: around the min..max of 1/κ over the feasible voxels.
fn feasible_range(field: &crate::cpu::Field) -> ColorRange {
    let (lo, hi) = field
        .inv_cond
        .iter()
        .zip(&field.reason)
        .filter(|(_, &r)| r == 0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (&v, _)| {
            (lo.min(f64::from(v)), hi.max(f64::from(v)))
        });
    if lo <= hi {
        ColorRange::around(lo, hi)
    } else {
        ColorRange::FULL
    }
}

/// The colour of a voxel in the renders' palette: the viridis entry of its 1/κ on `range` where
/// feasible, the reason's colour where not.
fn voxel_colour(kind: MechanismKind, range: &ColorRange, inv_cond: f32, reason: u8) -> [u8; 3] {
    match reason {
        0 => crate::colormap::viridis(range.entry(inv_cond) as f64 / 255.0),
        code => crate::colormap::reason_color(kind, code),
    }
}

/// Binary little-endian PLY: per point x, y, z, the standard `quality` (1/κ) and `red`, `green`,
/// `blue` (the renders' palette) that MeshLab and VTK's reader keep, and the named
/// `inv_condition` and `fail_reason` for readers that take custom properties.
fn ply(
    grid: &VoxelGrid,
    field: &crate::cpu::Field,
    kind: MechanismKind,
    all: bool,
    range: ColorRange,
) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let mut body = Vec::new();
    let mut count = 0u64;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let s = field.index(i, j, k);
                if !all && field.reason[s] != 0 {
                    continue;
                }
                let p = grid.centre(i, j, k);
                let v = field.inv_cond[s];
                for x in [p.x as f32, p.y as f32, p.z as f32, v] {
                    body.extend_from_slice(&x.to_le_bytes());
                }
                body.extend_from_slice(&voxel_colour(kind, &range, v, field.reason[s]));
                body.extend_from_slice(&v.to_le_bytes());
                body.push(field.reason[s]);
                count += 1;
            }
        }
    }
    let reasons: Vec<String> = kind
        .reasons()
        .iter()
        .enumerate()
        .map(|(i, r)| format!("{} {}", i + 1, r.key))
        .collect();
    let reasons = reasons.join(", ");
    let (lo, hi) = (range.lo, range.hi);
    let header = format!(
        "ply\nformat binary_little_endian 1.0\ncomment dexmap {kind} workspace voxels; quality = inv_condition = 1/kappa; fail_reason 0 = feasible, {reasons}\ncomment colours: viridis over 1/kappa {lo} .. {hi}\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty float inv_condition\nproperty uchar fail_reason\nend_header\n"
    );
    let mut out = header.into_bytes();
    out.extend(body);
    out
}

/// The uncompressed size of the blocks of a compressed array (VTK's default).
const BLOCK: usize = 1 << 15;

/// One array's bytes as VTK's zlib-compressed binary: a UInt64 header [number of blocks, block
/// size, size of the last block when partial (0 when full), each block's compressed size], then
/// each block compressed on its own (zlib streams).
fn compressed(raw: &[u8]) -> Vec<u8> {
    let blocks: Vec<Vec<u8>> = raw
        .par_chunks(BLOCK)
        .map(|b| {
            let mut z = flate2::write::ZlibEncoder::new(Vec::new(), flate2::Compression::default());
            // Writing into a Vec cannot fail.
            z.write_all(b).expect("in memory");
            z.finish().expect("in memory")
        })
        .collect();
    let mut out = Vec::new();
    let header = [blocks.len(), BLOCK, raw.len() % BLOCK]
        .into_iter()
        .chain(blocks.iter().map(Vec::len));
    for n in header {
        out.extend_from_slice(&(n as u64).to_le_bytes());
    }
    for b in blocks {
        out.extend(b);
    }
    out
}

/// A string in a VTK XML ascii String array: its bytes as numbers, then 0.
fn vtk_string(s: &str) -> String {
    s.bytes()
        .map(|b| b.to_string())
        .chain(std::iter::once("0".to_string()))
        .collect::<Vec<_>>()
        .join(" ")
}

/// The field data (one value for the whole file) of a VTI: the unit, the design, V, GDI, SUR
/// and their errors (from the evaluation at the export's resolution), and the fail codes' names.
fn field_data(design: &Design, metrics: Option<&Metrics>) -> String {
    let mut s = String::new();
    let mut string = |name: &str, values: &[String]| {
        let text: Vec<String> = values.iter().map(|v| vtk_string(v)).collect();
        let _ = writeln!(
            s,
            "      <Array type=\"String\" Name=\"{name}\" NumberOfTuples=\"{}\" format=\"ascii\">{}</Array>",
            values.len(),
            text.join(" ")
        );
    };
    string("unit", std::slice::from_ref(&design.unit));
    string("design", &[design.to_string()]);
    string("mechanism", &[design.mechanism.to_string()]);
    let mut names = vec!["feasible".to_string()];
    names.extend(design.mechanism.reasons().iter().map(|r| r.key.to_string()));
    let legend: Vec<String> = names
        .iter()
        .enumerate()
        .map(|(i, n)| format!("{i}={n}"))
        .collect();
    string("fail_reason_names", &names);
    string("fail_reason_legend", &[legend.join(",")]);
    if let Some(m) = metrics {
        for (name, v) in [
            ("V", m.volume),
            ("V_error", m.errors.volume),
            ("GDI", m.gdi),
            ("GDI_error", m.errors.gdi),
            ("SUR", m.sur),
            ("SUR_error", m.errors.sur),
        ] {
            if v.is_finite() {
                let _ = writeln!(
                    s,
                    "      <DataArray type=\"Float64\" Name=\"{name}\" NumberOfTuples=\"1\" format=\"ascii\">{v:?}</DataArray>"
                );
            }
        }
    }
    s
}

/// VTK XML ImageData with the voxels as **cells**: dims + 1 points per axis from the grid's
/// corner, so that ParaView's Threshold on fail_reason = 0 (or on inv_condition, NaN outside the
/// workspace as VTK's readers take "no value") and Integrate Variables give exactly V. The two
/// cell arrays are zlib-compressed binary in an appended section ([`compressed`]); the field
/// data ([`field_data`]) is ascii.
fn vti(
    grid: &VoxelGrid,
    field: &crate::cpu::Field,
    design: &Design,
    metrics: Option<&Metrics>,
) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let h = grid.voxel_size;
    let o = grid.origin;
    let extent = format!("0 {nx} 0 {ny} 0 {nz}");
    let inv: Vec<u8> = field
        .inv_cond
        .iter()
        .zip(&field.reason)
        .flat_map(|(&v, &r)| if r == 0 { v } else { f32::NAN }.to_le_bytes())
        .collect();
    let inv = compressed(&inv);
    let reason = compressed(&field.reason);
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">"
    );
    let _ = writeln!(
        s,
        "  <ImageData WholeExtent=\"{extent}\" Origin=\"{:?} {:?} {:?}\" Spacing=\"{h:?} {h:?} {h:?}\">",
        o[0], o[1], o[2]
    );
    let _ = writeln!(s, "    <FieldData>");
    s.push_str(&field_data(design, metrics));
    let _ = writeln!(s, "    </FieldData>");
    let _ = writeln!(s, "    <Piece Extent=\"{extent}\">");
    let _ = writeln!(s, "      <CellData Scalars=\"inv_condition\">");
    let _ = writeln!(
        s,
        "        <DataArray type=\"Float32\" Name=\"inv_condition\" format=\"appended\" offset=\"0\"/>"
    );
    let _ = writeln!(
        s,
        "        <DataArray type=\"UInt8\" Name=\"fail_reason\" format=\"appended\" offset=\"{}\"/>",
        inv.len()
    );
    let _ = writeln!(s, "      </CellData>");
    let _ = writeln!(s, "    </Piece>");
    let _ = writeln!(s, "  </ImageData>");
    let _ = write!(s, "  <AppendedData encoding=\"raw\">\n   _");
    let mut out = s.into_bytes();
    out.extend(inv);
    out.extend(reason);
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    out
}
