//! 3-D export of a design's voxels: PLY point clouds (MeshLab, CloudCompare), VTK PolyData
//! `.vtp` points and ImageData `.vti` (ParaView), each with 1/κ and the fail reason per voxel;
//! and meshes for CAD: the workspace's closed surface with the usable cylinder and box as STL
//! or OBJ ([`super::mesh`]). Files are written through a temporary name.

use super::io::{write_all_atomic, write_atomic, FileLock};
use super::render::RenderError;
use crate::backend::Backend;
use crate::colormap::ColorRange;
use crate::design::Design;
use crate::mechanism::{Mechanism, MechanismKind};
use crate::metrics::Metrics;
use crate::workspace::{SampleGrid, VoxelGrid};
use rayon::prelude::*;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};

/// Accepted voxel resolutions of an export (the field is held in memory: 5 bytes a voxel).
pub const EXPORT_RESOLUTION: std::ops::RangeInclusive<u32> = 8..=256;

/// File formats of `dexmap export`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ExportFormat {
    /// Binary little-endian PLY: per point (voxel centre) x, y, z, quality (1/κ, float), red,
    /// green, blue (the renders' colours and 1/κ range), inv_condition (float), fail_reason
    /// (uchar).
    Ply,
    /// VTK XML PolyData, zlib-compressed: one point per feasible voxel centre (every voxel with
    /// --all) with a vertex cell each, point data inv_condition (Float32, NaN outside the
    /// workspace) and fail_reason (UInt8), field data as the .vti's.
    Vtp,
    /// VTK XML ImageData, zlib-compressed: the whole grid, cell data (one value a voxel)
    /// inv_condition (Float32, NaN outside the workspace) and fail_reason (UInt8), field data
    /// with the unit, the design, V, GDI, SUR and the reason codes' names.
    Vti,
    /// Binary STL of the workspace's closed surface in the design's unit, with the usable
    /// cylinder and box beside it as <stem>.usable_cylinder.stl and <stem>.usable_box.stl.
    Stl,
    /// Wavefront OBJ, one file: the objects workspace (its closed surface), usable_cylinder and
    /// usable_box, in the design's unit.
    Obj,
}

impl ExportFormat {
    pub const ALL: [ExportFormat; 5] = [
        ExportFormat::Ply,
        ExportFormat::Vtp,
        ExportFormat::Vti,
        ExportFormat::Stl,
        ExportFormat::Obj,
    ];

    /// The file extension (and `--format` value).
    pub fn extension(self) -> &'static str {
        match self {
            ExportFormat::Ply => "ply",
            ExportFormat::Vtp => "vtp",
            ExportFormat::Vti => "vti",
            ExportFormat::Stl => "stl",
            ExportFormat::Obj => "obj",
        }
    }

    /// The format a file's extension names (any case), if any.
    pub fn of_path(path: &Path) -> Option<ExportFormat> {
        let ext = path.extension()?.to_str()?.to_lowercase();
        ExportFormat::ALL.into_iter().find(|f| f.extension() == ext)
    }

    /// The extensions, for messages: ".ply, .vtp, .vti, .stl or .obj".
    pub fn extensions_text() -> String {
        let all: Vec<String> = ExportFormat::ALL
            .iter()
            .map(|f| format!(".{}", f.extension()))
            .collect();
        format!(
            "{} or {}",
            all[..all.len() - 1].join(", "),
            all[all.len() - 1]
        )
    }

    /// Whether the file holds points, one a voxel (so that `--all` applies), rather than a
    /// grid or a surface.
    pub fn is_points(self) -> bool {
        matches!(self, ExportFormat::Ply | ExportFormat::Vtp)
    }

    /// Whether the file is a mesh (the workspace's surface and the usable regions).
    pub fn is_mesh(self) -> bool {
        matches!(self, ExportFormat::Stl | ExportFormat::Obj)
    }
}

/// The usable regions a mesh export writes beside the workspace, by name: the OBJ's object
/// names and the STL's file suffixes (`<stem>.<name>.stl`).
pub const REGION_MESHES: [&str; 2] = ["usable_cylinder", "usable_box"];

/// Sides of the polygon a cylinder is written as (inscribed, so within the region): its area
/// is 0.04 % below the circle's.
pub const CYLINDER_SIDES: u32 = 128;

/// Every file an export to `path` may write: `path`, and for STL the usable regions' files
/// beside it (`w.stl` → `w.usable_cylinder.stl`, `w.usable_box.stl`).
pub fn files_of(format: ExportFormat, path: &Path) -> Vec<PathBuf> {
    let mut files = vec![path.to_path_buf()];
    if format == ExportFormat::Stl {
        let stem = path.file_stem().unwrap_or_default().to_string_lossy();
        files.extend(
            REGION_MESHES
                .iter()
                .map(|name| path.with_file_name(format!("{stem}.{name}.stl"))),
        );
    }
    files
}

/// What an export wrote.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExportSummary {
    /// Points (PLY, VTP) or cells (VTI) in the file; for a mesh, the voxels sampled.
    pub points: u64,
    pub feasible: u64,
    pub dims: [u32; 3],
    pub voxel_size: f64,
    /// The grid's resolution: the one asked for, or more where eval's grid needed it (a
    /// workspace thinner than a voxel).
    pub resolution: u32,
    /// The files written, the main one first.
    pub files: Vec<PathBuf>,
    /// A mesh export's workspace surface.
    pub surface: Option<SurfaceSummary>,
}

/// The workspace surface a mesh export wrote, and the regions beside it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct SurfaceSummary {
    pub triangles: u64,
    /// The volume the surface encloses, in the design's unit cubed ...
    pub enclosed_volume: f64,
    /// ... and V of the evaluation at the same resolution (feasible voxels × voxel volume).
    pub volume: f64,
    /// The regions written ([`REGION_MESHES`] names); a region that does not fit is left out.
    pub regions: Vec<&'static str>,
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

/// Evaluates the design's voxel grid at `res` in field mode and writes it to `path`. A PLY or VTP
/// holds the feasible voxels, or every voxel with `all`, a PLY coloured over `range` (None: the
/// range of the feasible voxels' 1/κ, as the renders pick it); a VTI always holds the whole
/// grid; an STL or OBJ holds the workspace's closed surface and the usable regions (see
/// [`files_of`] for the STL's files). A region that does not fit is left out, and an STL file
/// of it from an earlier export removed, so that no file stands for a region this design lacks.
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
    // The evaluation `eval` makes at this resolution, and its grid: the box's, grown where its
    // outer layer was not empty, or one fitted to a thin workspace (which the box's grid may
    // miss altogether), so that the file shows the voxels eval counts.
    let evaluated = crate::evaluate::evaluate_one(backend, &m, res)?;
    let grid = evaluated.grid.ok_or_else(|| {
        // Why it is empty where the model says (a design that cannot be assembled), as `render`
        // and `eval` say it.
        let why = if m.defined() {
            "the workspace is empty".to_string()
        } else {
            format!(
                "{}, so the workspace is empty",
                design.mechanism.unassembled_reason()
            )
        };
        RenderError::Empty(format!("{}: {why}; nothing to export", design.name))
    })?;
    let resolution = evaluated.resolution;
    let field = backend.field(&m, &SampleGrid::from_voxels(&grid))?;
    let feasible = field.reason.iter().filter(|&&r| r == 0).count() as u64;
    // A file of the feasible voxels (or of their surface) with none would hold nothing: refused
    // as `render` refuses to draw it. The VTI, and `--all`, hold the whole grid's fail reasons,
    // which show why it is empty.
    let whole_grid = format == ExportFormat::Vti
        || (all && matches!(format, ExportFormat::Ply | ExportFormat::Vtp));
    if feasible == 0 && !whole_grid {
        return Err(RenderError::Empty(format!(
            "{}: no voxel of its grid at res {resolution} is feasible, so the file would hold nothing (a .vti, or --all for .ply and .vtp, holds the grid's fail reasons)",
            design.name
        )));
    }
    // V, GDI, SUR, their errors and the usable regions as `eval` reports them, for the formats
    // that state them.
    let metrics = (format != ExportFormat::Ply).then(|| {
        crate::evaluate::metrics_of(design, &m, &evaluated, resolution, &[], &backend.name())
    });
    let write = |path: &Path, bytes: &[u8]| {
        write_atomic(path, bytes).map_err(|e| RenderError::Draw(e.to_string()))
    };
    let mut files = vec![path.to_path_buf()];
    let mut surface = None;
    match format {
        ExportFormat::Ply => {
            let range = range.unwrap_or_else(|| feasible_range(&field));
            write(path, &ply(&grid, &field, design.mechanism, all, range))?;
        }
        ExportFormat::Vtp => write(path, &vtp(&grid, &field, design, metrics.as_ref(), all))?,
        ExportFormat::Vti => write(path, &vti(&grid, &field, design, metrics.as_ref()))?,
        ExportFormat::Stl | ExportFormat::Obj => {
            let inside: Vec<bool> = field.reason.iter().map(|&r| r == 0).collect();
            let workspace =
                super::mesh::isosurface(grid.dims, &inside, grid.origin, grid.voxel_size);
            let volume = feasible as f64 * grid.voxel_size.powi(3);
            let regions = metrics.as_ref().map(region_meshes).unwrap_or_default();
            let unit = &design.unit;
            if format == ExportFormat::Obj {
                let mut comments = vec![
                    format!("dexmap export: {design}"),
                    format!("unit: {unit} (every coordinate)"),
                    format!(
                        "workspace: closed surface of the feasible voxels at res {resolution} (voxel {:?} {unit}), enclosing {:?} {unit}^3; V = {volume:?} {unit}^3",
                        grid.voxel_size,
                        workspace.volume()
                    ),
                ];
                comments.extend(regions.iter().map(|r| r.text.clone()));
                let mut meshes = vec![("workspace", &workspace)];
                meshes.extend(regions.iter().map(|r| (r.name, &r.mesh)));
                write(path, &super::mesh::obj(&meshes, &comments))?;
            } else {
                let surface = super::mesh::stl(
                    &workspace,
                    &format!("dexmap workspace surface, unit {unit}: {}", design.name),
                );
                let (mut written, stale) = region_stl_files(path, &regions, unit, &design.name);
                written.insert(0, (path.to_path_buf(), surface));
                // The surface and its regions' files all or none (seen: a full disk left the
                // surface without its regions, and the retry refused the file as existing).
                write_all_atomic(&written).map_err(|e| RenderError::Draw(e.to_string()))?;
                files.extend(written.into_iter().skip(1).map(|(p, _)| p));
                for file in stale {
                    std::fs::remove_file(&file)
                        .map_err(|e| RenderError::Draw(format!("{}: {e}", file.display())))?;
                }
            }
            surface = Some(SurfaceSummary {
                triangles: workspace.triangles.len() as u64,
                enclosed_volume: workspace.volume(),
                volume,
                regions: regions.iter().map(|r| r.name).collect(),
            });
        }
    }
    Ok(ExportSummary {
        points: match format {
            ExportFormat::Ply | ExportFormat::Vtp if !all => feasible,
            _ => grid.total(),
        },
        feasible,
        dims: grid.dims,
        voxel_size: grid.voxel_size,
        resolution,
        files,
        surface,
    })
}

/// The STL files of `regions` beside the workspace's `path` ([`files_of`]), with their bytes,
/// and the files of regions not among them that an earlier export left (to be removed, so that
/// no file stands for a region this design lacks).
fn region_stl_files(
    path: &Path,
    regions: &[RegionMesh],
    unit: &str,
    design_name: &str,
) -> (Vec<(PathBuf, Vec<u8>)>, Vec<PathBuf>) {
    let (mut files, mut stale) = (Vec::new(), Vec::new());
    for (name, file) in REGION_MESHES
        .iter()
        .zip(&files_of(ExportFormat::Stl, path)[1..])
    {
        match regions.iter().find(|r| r.name == *name) {
            Some(r) => {
                let header = format!("dexmap {name}, unit {unit}: {design_name}");
                files.push((file.clone(), super::mesh::stl(&r.mesh, &header)));
            }
            None if file.is_file() => stale.push(file.clone()),
            None => {}
        }
    }
    (files, stale)
}

/// A usable region as a closed mesh, with its name and a line saying what it is.
struct RegionMesh {
    name: &'static str,
    mesh: super::mesh::TriMesh,
    text: String,
}

/// The usable cylinder and box of `metrics` that fit (none fits where no voxel lies inside).
fn region_meshes(metrics: &Metrics) -> Vec<RegionMesh> {
    let r = &metrics.regions;
    let mut out = Vec::new();
    for (name, region) in REGION_MESHES.iter().zip([r.cylinder, r.cuboid]) {
        if region.voxels == 0 || region.width <= 0.0 {
            continue;
        }
        let half = 0.5 * region.width;
        let (mesh, shape) = if *name == "usable_cylinder" {
            (
                super::mesh::cylinder(half, region.z_lo, region.z_hi, CYLINDER_SIDES),
                format!(
                    "diameter {:?} about the z axis ({CYLINDER_SIDES}-gon inscribed)",
                    region.width
                ),
            )
        } else {
            (
                super::mesh::cuboid(half, region.z_lo, region.z_hi),
                format!("width {:?} (|x|, |y| <= {half:?})", region.width),
            )
        };
        out.push(RegionMesh {
            name,
            mesh,
            text: format!(
                "{name}: {shape}, z {:?} .. {:?}, volume {:?}, 1/kappa mean {:?} min {:?}",
                region.z_lo, region.z_hi, region.volume, region.mean_inv_cond, region.min_inv_cond
            ),
        });
    }
    out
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
        "ply\nformat binary_little_endian 1.0\ncomment dexmap {kind} workspace voxels; quality = inv_condition = 1/kappa (0 where fail_reason is not 0: PLY has no value for none); fail_reason 0 = feasible, {reasons}\ncomment colours: viridis over 1/kappa {lo} .. {hi}\nelement vertex {count}\nproperty float x\nproperty float y\nproperty float z\nproperty float quality\nproperty uchar red\nproperty uchar green\nproperty uchar blue\nproperty float inv_condition\nproperty uchar fail_reason\nend_header\n"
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

/// The appended section of a VTK XML file: each array zlib-compressed ([`compressed`]) after
/// the one before, declared in the XML at its offset.
#[derive(Default)]
struct Appended {
    data: Vec<u8>,
}

impl Appended {
    /// Appends `raw` (little-endian values of `vtk_type`) and returns its declaration, with
    /// `attributes` (` Name="..."`, ` NumberOfComponents="3"`).
    fn array(&mut self, vtk_type: &str, attributes: &str, raw: &[u8]) -> String {
        let offset = self.data.len();
        self.data.extend(compressed(raw));
        format!(
            "<DataArray type=\"{vtk_type}\"{attributes} format=\"appended\" offset=\"{offset}\"/>"
        )
    }
}

/// A VTK XML file of `kind` (ImageData, PolyData): the root element, `body` (the element of
/// `kind` with its opening attributes `open`, field data and pieces, indented), then the
/// appended data.
fn vtk_file(kind: &str, open: &str, body: &str, appended: Appended) -> Vec<u8> {
    let mut s = String::new();
    let _ = writeln!(s, "<?xml version=\"1.0\"?>");
    let _ = writeln!(
        s,
        "<VTKFile type=\"{kind}\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\">"
    );
    let _ = writeln!(s, "  <{kind}{open}>");
    s.push_str(body);
    let _ = writeln!(s, "  </{kind}>");
    let _ = write!(s, "  <AppendedData encoding=\"raw\">\n   _");
    let mut out = s.into_bytes();
    out.extend(appended.data);
    out.extend_from_slice(b"\n  </AppendedData>\n</VTKFile>\n");
    out
}

/// 1/κ as the VTK files hold it: NaN (VTK's "no value") outside the workspace.
fn inv_condition_or_nan(v: f32, reason: u8) -> f32 {
    if reason == 0 {
        v
    } else {
        f32::NAN
    }
}

/// VTK XML ImageData with the voxels as **cells**: dims + 1 points per axis from the grid's
/// corner, so that ParaView's Threshold on fail_reason = 0 (or on inv_condition, NaN outside the
/// workspace as VTK's readers take "no value") and Integrate Variables give exactly V. The two
/// cell arrays are zlib-compressed binary in an appended section ([`Appended`]); the field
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
        .flat_map(|(&v, &r)| inv_condition_or_nan(v, r).to_le_bytes())
        .collect();
    let mut appended = Appended::default();
    let inv = appended.array("Float32", " Name=\"inv_condition\"", &inv);
    let reason = appended.array("UInt8", " Name=\"fail_reason\"", &field.reason);
    let mut s = String::new();
    let _ = writeln!(s, "    <FieldData>");
    s.push_str(&field_data(design, metrics));
    let _ = writeln!(s, "    </FieldData>");
    let _ = writeln!(s, "    <Piece Extent=\"{extent}\">");
    let _ = writeln!(s, "      <CellData Scalars=\"inv_condition\">");
    let _ = writeln!(s, "        {inv}");
    let _ = writeln!(s, "        {reason}");
    let _ = writeln!(s, "      </CellData>");
    let _ = writeln!(s, "    </Piece>");
    let open = format!(
        " WholeExtent=\"{extent}\" Origin=\"{:?} {:?} {:?}\" Spacing=\"{h:?} {h:?} {h:?}\"",
        o[0], o[1], o[2]
    );
    vtk_file("ImageData", &open, &s, appended)
}

/// VTK XML PolyData: a point at each feasible voxel centre (every voxel with `all`), each its
/// own vertex cell (so that ParaView draws them and its filters see cells), with point data
/// inv_condition (NaN outside the workspace) and fail_reason, and the VTI's field data.
/// Coordinates are Float32, as the PLY's; the arrays are zlib-compressed as the VTI's.
fn vtp(
    grid: &VoxelGrid,
    field: &crate::cpu::Field,
    design: &Design,
    metrics: Option<&Metrics>,
    all: bool,
) -> Vec<u8> {
    let [nx, ny, nz] = grid.dims;
    let (mut points, mut inv, mut reason) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let s = field.index(i, j, k);
                if !all && field.reason[s] != 0 {
                    continue;
                }
                let p = grid.centre(i, j, k);
                for x in [p.x as f32, p.y as f32, p.z as f32] {
                    points.extend_from_slice(&x.to_le_bytes());
                }
                inv.extend_from_slice(
                    &inv_condition_or_nan(field.inv_cond[s], field.reason[s]).to_le_bytes(),
                );
                reason.push(field.reason[s]);
            }
        }
    }
    let n = reason.len() as u64;
    let connectivity: Vec<u8> = (0..n).flat_map(|i| (i as i64).to_le_bytes()).collect();
    let offsets: Vec<u8> = (1..=n).flat_map(|i| (i as i64).to_le_bytes()).collect();
    let mut appended = Appended::default();
    let inv = appended.array("Float32", " Name=\"inv_condition\"", &inv);
    let reason = appended.array("UInt8", " Name=\"fail_reason\"", &reason);
    let points = appended.array(
        "Float32",
        " Name=\"Points\" NumberOfComponents=\"3\"",
        &points,
    );
    let connectivity = appended.array("Int64", " Name=\"connectivity\"", &connectivity);
    let offsets = appended.array("Int64", " Name=\"offsets\"", &offsets);
    let mut s = String::new();
    let _ = writeln!(s, "    <FieldData>");
    s.push_str(&field_data(design, metrics));
    let _ = writeln!(s, "    </FieldData>");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfVerts=\"{n}\" NumberOfLines=\"0\" NumberOfStrips=\"0\" NumberOfPolys=\"0\">"
    );
    let _ = writeln!(s, "      <PointData Scalars=\"inv_condition\">");
    let _ = writeln!(s, "        {inv}");
    let _ = writeln!(s, "        {reason}");
    let _ = writeln!(s, "      </PointData>");
    let _ = writeln!(s, "      <Points>\n        {points}\n      </Points>");
    let _ = writeln!(
        s,
        "      <Verts>\n        {connectivity}\n        {offsets}\n      </Verts>"
    );
    let _ = writeln!(s, "    </Piece>");
    vtk_file("PolyData", "", &s, appended)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A region that does not fit leaves no file: one an earlier export wrote is to be removed
    /// (`export` removes it once the others are written), the other region's is written.
    #[test]
    fn a_region_that_does_not_fit_leaves_no_stale_file() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.stl");
        let files = files_of(ExportFormat::Stl, &path);
        for f in &files[1..] {
            std::fs::write(f, "from an earlier design").unwrap();
        }
        let cylinder = RegionMesh {
            name: "usable_cylinder",
            mesh: super::super::mesh::cylinder(1.0, 0.0, 1.0, 16),
            text: String::new(),
        };
        let (written, stale) = region_stl_files(&path, &[cylinder], "mm", "d");
        assert_eq!(written.len(), 1);
        assert_eq!(written[0].0, files[1]);
        assert!(written[0].1.starts_with(b"dexmap usable_cylinder, unit mm"));
        assert_eq!(stale, files[2..3], "the box's stale file stays");
        let (written, stale) = region_stl_files(&path, &[], "mm", "d");
        assert!(written.is_empty());
        assert_eq!(stale, files[1..]);
        std::fs::remove_file(&files[1]).unwrap();
        assert_eq!(region_stl_files(&path, &[], "mm", "d").1, files[2..]);
    }
}
