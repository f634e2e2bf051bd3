//! The VTK PolyData points and the STL and OBJ meshes of `export`, read back with readers written
//! from the formats' descriptions (tests/common/files.rs): what they hold, that the surfaces are
//! closed and enclose V, the usable regions, the unit, the refusals and the writes. The PLY and
//! VTI are tested in tests/render.rs.

use dexmap::backend::Backend;
use dexmap::design::{preset, Design};
use dexmap::output::export::{export, files_of, ExportFormat};
use dexmap::regions::RegionSpec;
use std::collections::HashMap;
use std::path::Path;

mod common;
use common::cli::{assert_exit, dexmap};
use common::files::{ply_vertices, read_obj, read_stl, read_vtp};
use common::gpu::gpu;

fn metrics_at(backend: &Backend, d: &Design, res: u32) -> dexmap::metrics::Metrics {
    dexmap::evaluate::evaluate(
        backend,
        std::slice::from_ref(d),
        res,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()
    .remove(0)
}

/// A triangle soup's corners merged where their coordinates are the same bits (what STL readers
/// do), as indexed vertices and triangles.
fn indexed(corners: &[[[f32; 3]; 3]]) -> (Vec<[f64; 3]>, Vec<[usize; 3]>) {
    let mut at: HashMap<[u32; 3], usize> = HashMap::new();
    let mut vertices = Vec::new();
    let triangles = corners
        .iter()
        .map(|t| {
            t.map(|p| {
                *at.entry(p.map(f32::to_bits)).or_insert_with(|| {
                    vertices.push(p.map(f64::from));
                    vertices.len() - 1
                })
            })
        })
        .collect();
    (vertices, triangles)
}

/// What makes a mesh a closed, consistently wound surface: every undirected edge in exactly two
/// triangles, once each way; no triangle with a repeated corner. Returns the edges that fail.
fn open_edges(triangles: &[[usize; 3]]) -> usize {
    let mut directed: HashMap<(usize, usize), u32> = HashMap::new();
    let mut degenerate = 0;
    for t in triangles {
        if t[0] == t[1] || t[1] == t[2] || t[0] == t[2] {
            degenerate += 1;
        }
        for e in 0..3 {
            *directed.entry((t[e], t[(e + 1) % 3])).or_default() += 1;
        }
    }
    degenerate
        + directed
            .iter()
            .filter(|(&(a, b), &n)| n != 1 || directed.get(&(b, a)) != Some(&1))
            .count()
}

/// The enclosed volume by the divergence theorem (positive when the triangles face outward).
fn enclosed(vertices: &[[f64; 3]], triangles: &[[usize; 3]]) -> f64 {
    triangles
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| vertices[i]);
            (a[0] * (b[1] * c[2] - b[2] * c[1]) - a[1] * (b[0] * c[2] - b[2] * c[0])
                + a[2] * (b[0] * c[1] - b[1] * c[0]))
                / 6.0
        })
        .sum()
}

/// Whether `p` lies inside the closed surface: the parity of its crossings with a ray in a
/// direction no lattice line or face takes (Möller–Trumbore).
fn inside(vertices: &[[f64; 3]], triangles: &[[usize; 3]], p: [f64; 3]) -> bool {
    let d = [0.0123, 0.0371, 1.0];
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let mut crossings = 0;
    for t in triangles {
        let [a, b, c] = t.map(|i| vertices[i]);
        let (e1, e2) = (sub(b, a), sub(c, a));
        let q = cross(d, e2);
        let det = dot(e1, q);
        if det.abs() < 1e-300 {
            continue;
        }
        let s = sub(p, a);
        let u = dot(s, q) / det;
        let r = cross(s, e1);
        let v = dot(d, r) / det;
        if u < 0.0 || v < 0.0 || u + v > 1.0 {
            continue;
        }
        if dot(e2, r) / det > 0.0 {
            crossings += 1;
        }
    }
    crossings % 2 == 1
}

fn bounds(vertices: &[[f64; 3]]) -> ([f64; 3], [f64; 3]) {
    vertices.iter().fold(
        ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]),
        |(lo, hi), v| {
            (
                [0, 1, 2].map(|k| lo[k].min(v[k])),
                [0, 1, 2].map(|k| hi[k].max(v[k])),
            )
        },
    )
}

/// How far the surface's volume may lie from V (feasible voxels × voxel volume) at res 48: the
/// surface rounds the voxels' corners and edges by about a voxel, so it encloses a little less,
/// by a share that shrinks as the voxels do (measured at 48: 0.65 % for the 3-PUU presets,
/// 2.5 % for the rotary delta's thinner workspace; at 96: 0.05 % and 0.46 %).
fn volume_tolerance(name: &str) -> f64 {
    if name == "rotary-delta" {
        0.04
    } else {
        0.015
    }
}

/// ParaView and VTK's PLY reader kept only RGB of the PLY (no scalars, 0 cells). The VTP holds a
/// point per feasible voxel centre (the PLY's points, in its order), a vertex cell each, point
/// data inv_condition and fail_reason, and the VTI's field data (unit, design, V, ...).
#[test]
fn vtp_holds_the_feasible_voxels_as_vertex_cells_with_scalars() {
    for name in ["paper-max-volume", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (vtp, ply) = (dir.path().join("w.vtp"), dir.path().join("w.ply"));
        let res = 32;
        let s = export(&Backend::Cpu, &d, res, ExportFormat::Vtp, false, None, &vtp).unwrap();
        export(&Backend::Cpu, &d, res, ExportFormat::Ply, false, None, &ply).unwrap();
        let p = read_vtp(&std::fs::read(&vtp).unwrap());
        let metrics = metrics_at(&Backend::Cpu, &d, res);
        let n = metrics.feasible_voxels as usize;
        assert!(p.compressed, "{name}: zlib as the VTI");
        assert_eq!(p.declared, [n, n, 0], "{name}: points, verts, other cells");
        assert_eq!(s.points, n as u64);
        assert_eq!(p.connectivity, (0..n).map(|i| i as f64).collect::<Vec<_>>());
        assert_eq!(p.offsets, (1..=n).map(|i| i as f64).collect::<Vec<_>>());
        let (names, rows) = ply_vertices(&std::fs::read(&ply).unwrap());
        let col = |c: &str| names.iter().position(|x| x == c).unwrap();
        assert_eq!(rows.len(), n);
        for (i, r) in rows.iter().enumerate() {
            assert_eq!(
                p.points[i],
                [r[col("x")], r[col("y")], r[col("z")]],
                "{name}"
            );
            assert_eq!(p.array("inv_condition")[i], r[col("inv_condition")]);
        }
        assert!(p.array("fail_reason").iter().all(|&r| r == 0.0));
        let mean = p.array("inv_condition").iter().sum::<f64>() / n as f64;
        assert!((mean - metrics.gdi).abs() < 1e-5, "{name}: {mean}");
        assert_eq!(p.strings("unit"), std::slice::from_ref(&d.unit));
        assert_eq!(p.strings("design"), [d.to_string()]);
        assert_eq!(p.strings("fail_reason_names")[0], "feasible");
        assert_eq!(p.number("V"), metrics.volume);
        assert_eq!(p.number("SUR"), metrics.sur);
        // --all: every voxel, NaN exactly where a reason is given.
        let s = export(&Backend::Cpu, &d, res, ExportFormat::Vtp, true, None, &vtp).unwrap();
        let p = read_vtp(&std::fs::read(&vtp).unwrap());
        assert_eq!(p.points.len() as u64, metrics.total_voxels);
        assert_eq!(s.points, metrics.total_voxels);
        let (inv, reason) = (p.array("inv_condition"), p.array("fail_reason"));
        assert!((0..inv.len()).all(|i| inv[i].is_nan() == (reason[i] != 0.0)));
        assert_eq!(reason.iter().filter(|&&r| r == 0.0).count(), n);
    }
}

/// The usable cylinder and box existed only as PNG outlines, and the workspace had no surface
/// for CAD. The STL is its closed, outward-wound surface (every edge in two triangles, once each
/// way, after merging corners as STL readers do) enclosing V within [`volume_tolerance`], and
/// each region is a closed file beside it with the region's size and volume.
#[test]
fn stl_surface_is_watertight_and_encloses_v_with_the_regions_beside_it() {
    for name in ["paper-max-volume", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.stl");
        let res = 48;
        let s = export(
            &Backend::Cpu,
            &d,
            res,
            ExportFormat::Stl,
            false,
            None,
            &path,
        )
        .unwrap();
        let metrics = metrics_at(&Backend::Cpu, &d, res);
        let stl = read_stl(&std::fs::read(&path).unwrap());
        assert!(!stl.header.starts_with(b"solid"), "read as ASCII otherwise");
        let header = String::from_utf8_lossy(&stl.header);
        assert!(header.contains(&format!("unit {}", d.unit)), "{header}");
        let corners: Vec<[[f32; 3]; 3]> =
            stl.triangles.iter().map(|t| [t[1], t[2], t[3]]).collect();
        let (v, t) = indexed(&corners);
        assert!(t.len() > 1000, "{name}: {} triangles", t.len());
        assert_eq!(open_edges(&t), 0, "{name}: not closed");
        let volume = enclosed(&v, &t);
        let rel = volume / metrics.volume - 1.0;
        assert!(
            rel.abs() <= volume_tolerance(name),
            "{name}: encloses {volume}, V {}",
            metrics.volume
        );
        let surface = s.surface.as_ref().unwrap();
        assert!((surface.enclosed_volume - volume).abs() <= 1e-4 * volume);
        assert_eq!(surface.volume, metrics.volume);
        // The stored normals are the triangles' right-hand unit normals.
        for tri in &stl.triangles {
            let [n, a, b, c] = tri.map(|p| p.map(f64::from));
            let (u, w) = (
                [0, 1, 2].map(|k| b[k] - a[k]),
                [0, 1, 2].map(|k| c[k] - a[k]),
            );
            let x = [
                u[1] * w[2] - u[2] * w[1],
                u[2] * w[0] - u[0] * w[2],
                u[0] * w[1] - u[1] * w[0],
            ];
            let len = x.iter().map(|c| c * c).sum::<f64>().sqrt();
            let dot: f64 = (0..3).map(|k| n[k] * x[k] / len).sum();
            assert!(dot > 0.999, "{name}: normal {n:?} against the winding");
        }
        // Within the grid, and reaching within a voxel of the feasible voxels' extent.
        let (lo, hi) = bounds(&v);
        let h = metrics.voxel_size;
        for k in 0..3 {
            assert!(
                lo[k] >= metrics.bbox_min[k] && hi[k] <= metrics.bbox_max[k],
                "{name}"
            );
        }
        assert!(hi[0] - lo[0] > 3.0 * h && hi[2] - lo[2] > 3.0 * h);
        // No voxel lost or added: each feasible centre inside, each other outside (a sample of
        // the grid, every feasible voxel near the surface among them).
        let m = dexmap::mechanism::Mechanism::new(&d);
        let grid = dexmap::evaluate::design_grid(&m, res).unwrap();
        let field = Backend::Cpu
            .field(&m, &dexmap::workspace::SampleGrid::from_voxels(&grid))
            .unwrap();
        let [nx, ny, nz] = grid.dims;
        let mut checked = [0, 0];
        for k in 0..nz {
            for j in 0..ny {
                for i in 0..nx {
                    let feasible = field.reason[field.index(i, j, k)] == 0;
                    if (i + 3 * j + 7 * k) % 11 != 0 {
                        continue;
                    }
                    let c = grid.centre(i, j, k);
                    assert_eq!(
                        inside(&v, &t, [c.x, c.y, c.z]),
                        feasible,
                        "{name}: voxel ({i}, {j}, {k})"
                    );
                    checked[usize::from(feasible)] += 1;
                }
            }
        }
        assert!(checked[0] > 100 && checked[1] > 100, "{checked:?}");
        // The regions, beside it.
        let files = files_of(ExportFormat::Stl, &path);
        assert_eq!(s.files, files, "{name}: both regions fit");
        let regions = &metrics.regions;
        for (file, r, is_cylinder) in [
            (&files[1], regions.cylinder, true),
            (&files[2], regions.cuboid, false),
        ] {
            assert!(r.voxels > 0, "{name}");
            let stl = read_stl(&std::fs::read(file).unwrap());
            let corners: Vec<[[f32; 3]; 3]> =
                stl.triangles.iter().map(|t| [t[1], t[2], t[3]]).collect();
            let (v, t) = indexed(&corners);
            assert_eq!(open_edges(&t), 0, "{}", file.display());
            let (lo, hi) = bounds(&v);
            let tol = 1e-6 * r.width.max(r.z_hi.abs());
            assert!((lo[2] - r.z_lo).abs() <= tol && (hi[2] - r.z_hi).abs() <= tol);
            assert!((hi[0] - 0.5 * r.width).abs() <= tol && (lo[1] + 0.5 * r.width).abs() <= tol);
            let volume = enclosed(&v, &t);
            // The cylinder is a 128-gon inscribed in the circle: 0.04 % less area.
            let rel = if is_cylinder { 1e-3 } else { 1e-5 };
            assert!(
                (volume - r.volume).abs() <= rel * r.volume,
                "{}: {volume} vs {}",
                file.display(),
                r.volume
            );
            if is_cylinder {
                assert!(volume < r.volume, "inscribed, so within the region");
            }
        }
    }
}

/// The OBJ is one file of three named objects (`o` and `g`, which CAD, Blender and trimesh
/// split on): workspace (the STL's surface, closed), usable_cylinder and usable_box (the STL's
/// region files), with comments stating the unit, the design, V and each region.
/// Regression: export laid the provable box's grid, which a compact workspace in a box a
/// thousand times its size (stroke 10⁶) misses: an STL of 0 triangles "enclosing -0" while
/// eval reports V ≈ 30. Export takes eval's grid (grown or fitted), so the file holds what eval
/// counts, in every format.
#[test]
fn export_uses_evals_grid_so_a_huge_stroke_is_not_exported_empty() {
    let d = Design::from_ratios("huge stroke", 3e-6, 2e-6, 4e-6, 75.0, 0.0, 1e6, 20.0).unwrap();
    let res = 32;
    let metrics = metrics_at(&Backend::Cpu, &d, res);
    assert!(metrics.feasible_voxels > 100, "{}", metrics.feasible_voxels);
    let dir = tempfile::tempdir().unwrap();
    for format in [ExportFormat::Stl, ExportFormat::Vti, ExportFormat::Ply] {
        let path = dir.path().join(format!("w.{}", format.extension()));
        let s = export(&Backend::Cpu, &d, res, format, false, None, &path).unwrap();
        assert_eq!(s.feasible, metrics.feasible_voxels, "{format:?}");
        assert_eq!(s.dims, metrics.dims, "{format:?}");
        assert_eq!(s.resolution, metrics.resolution, "{format:?}");
        if let Some(surface) = &s.surface {
            assert!(surface.triangles > 100, "{}", surface.triangles);
            assert_eq!(surface.volume, metrics.volume);
            let rel = surface.enclosed_volume / metrics.volume - 1.0;
            assert!(rel.abs() < 0.2, "encloses {}", surface.enclosed_volume);
        }
    }
}

#[test]
fn obj_holds_the_workspace_and_the_regions_as_named_closed_objects() {
    for name in ["paper-max-sur", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let (obj, stl) = (dir.path().join("w.obj"), dir.path().join("w.stl"));
        let res = 48;
        let s = export(&Backend::Cpu, &d, res, ExportFormat::Obj, false, None, &obj).unwrap();
        assert_eq!(s.files, std::slice::from_ref(&obj), "one file");
        export(&Backend::Cpu, &d, res, ExportFormat::Stl, false, None, &stl).unwrap();
        let text = std::fs::read_to_string(&obj).unwrap();
        let (comments, objects) = read_obj(&text);
        let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
        assert_eq!(names, ["workspace", "usable_cylinder", "usable_box"]);
        assert_eq!(
            text.lines().filter(|l| l.starts_with("g ")).count(),
            3,
            "a group per object"
        );
        assert!(comments
            .iter()
            .any(|c| c == &format!("unit: {} (every coordinate)", d.unit)));
        assert!(comments.iter().any(|c| c.contains(&d.to_string())));
        let metrics = metrics_at(&Backend::Cpu, &d, res);
        assert!(comments
            .iter()
            .any(|c| c.contains(&format!("V = {:?}", metrics.volume))));
        for (o, file) in objects.iter().zip(files_of(ExportFormat::Stl, &stl)) {
            assert_eq!(open_edges(&o.triangles), 0, "{name}: {}", o.name);
            let from_stl = read_stl(&std::fs::read(&file).unwrap());
            let corners: Vec<[[f32; 3]; 3]> = from_stl
                .triangles
                .iter()
                .map(|t| [t[1], t[2], t[3]])
                .collect();
            let (v, t) = indexed(&corners);
            assert_eq!(t.len(), o.triangles.len(), "{}", o.name);
            let (a, b) = (enclosed(&o.vertices, &o.triangles), enclosed(&v, &t));
            assert!((a - b).abs() <= 1e-6 * b.abs(), "{}: {a} vs {b}", o.name);
        }
        let w = &objects[0];
        let rel = enclosed(&w.vertices, &w.triangles) / metrics.volume - 1.0;
        assert!(rel.abs() <= volume_tolerance(name), "{name}: {rel}");
    }
}

/// The mesh is in the design's unit: the same design at ten times the lengths (stroke 20
/// instead of 2) gives a surface ten times as large, enclosing a thousand times the volume.
#[test]
fn mesh_coordinates_are_in_the_designs_unit() {
    let dir = tempfile::tempdir().unwrap();
    let mut surfaces = Vec::new();
    for (stroke, unit) in [(2.0, "cm"), (20.0, "mm")] {
        let mut d = Design::from_ratios("scaled", 3.0, 2.0, 4.0, 75.0, 0.0, stroke, 20.0).unwrap();
        d.unit = unit.to_string();
        let path = dir.path().join(format!("{unit}.obj"));
        export(&Backend::Cpu, &d, 40, ExportFormat::Obj, false, None, &path).unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        let (comments, objects) = read_obj(&text);
        assert!(comments.contains(&format!("unit: {unit} (every coordinate)")));
        let w = &objects[0];
        surfaces.push((enclosed(&w.vertices, &w.triangles), bounds(&w.vertices)));
    }
    let ((v1, (lo1, hi1)), (v10, (lo10, hi10))) = (surfaces[0], surfaces[1]);
    assert!((v10 / v1 - 1000.0).abs() < 5.0, "{v1} then {v10}");
    for k in 0..3 {
        assert!((lo10[k] - 10.0 * lo1[k]).abs() < 1e-3 * (hi10[k] - lo10[k]));
        assert!((hi10[k] - 10.0 * hi1[k]).abs() < 1e-3 * (hi10[k] - lo10[k]));
    }
}

fn run_in(dir: &Path, args: &[&str]) -> std::process::Output {
    dexmap().current_dir(dir).args(args).output().unwrap()
}

fn export_args<'a>(out: &'a str, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec![
        "export",
        "paper-max-sur",
        "--backend",
        "cpu",
        "--res",
        "16",
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    args
}

fn listing(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

/// An --out with an extension of no format was refused with "give --format ply or vti": it
/// names every allowed extension now, and flags that do not apply to a format are refused with
/// the format's reason, writing nothing.
#[test]
fn bad_export_requests_are_refused_naming_what_is_allowed() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let err = assert_exit(&run_in(d, &export_args("w.step", &[])), 2, &["w.step"]);
    assert!(
        err.contains("ending in .ply, .vtp, .vti, .stl or .obj"),
        "{err}"
    );
    let err = assert_exit(&run_in(d, &export_args("w.stl", &["--all"])), 2, &[]);
    assert!(
        err.contains("--all applies to --format ply or vtp"),
        "{err}"
    );
    let err = assert_exit(
        &run_in(d, &export_args("w.vtp", &["--range", "0.1,0.5"])),
        2,
        &[],
    );
    assert!(err.contains("--range applies to --format ply"), "{err}");
    let err = assert_exit(
        &run_in(d, &export_args("w.obj", &["--format", "stl"])),
        2,
        &[],
    );
    assert!(
        err.contains("names a .obj file, but --format is stl"),
        "{err}"
    );
    let err = assert_exit(
        &run_in(d, &export_args("w.txt", &["--format", "mesh"])),
        2,
        &[],
    );
    assert!(err.contains("ply") && err.contains("obj"), "{err}");
    assert!(listing(d).is_empty(), "wrote {:?}", listing(d));
}

/// An STL export writes three files: an existing region file beside it is not replaced without
/// --force (nothing written), every file is written through a temporary name (none left), and
/// the files are the ones printed.
#[test]
fn stl_export_guards_its_region_files_and_leaves_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("w.usable_box.stl"), "precious").unwrap();
    let out = run_in(d, &export_args("w.stl", &[]));
    assert_exit(&out, 2, &["w.usable_box.stl exists", "--force"]);
    assert_eq!(listing(d), ["w.usable_box.stl"]);
    let out = run_in(d, &export_args("w.stl", &["--force"]));
    common::cli::assert_ok(&out);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(
        said.contains("wrote w.stl, w.usable_cylinder.stl, w.usable_box.stl"),
        "{said}"
    );
    assert_eq!(
        listing(d),
        ["w.stl", "w.usable_box.stl", "w.usable_cylinder.stl"]
    );
    assert_ne!(
        std::fs::read(d.join("w.usable_box.stl")).unwrap(),
        b"precious"
    );
}

/// On a full disk (a 64 KiB file-size limit, under the STL's size) the export fails naming the
/// file, and no temporary or half-written file stays.
#[test]
fn a_full_disk_leaves_no_half_written_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let bin = assert_cmd::cargo::cargo_bin("dexmap");
    for file in ["x.stl", "x.obj", "x.vtp"] {
        let script = format!(
            "trap '' XFSZ; ulimit -f 64; exec '{}' export paper-max-volume --backend cpu --res 48 --out {file}",
            bin.display()
        );
        let out = std::process::Command::new("bash")
            .current_dir(dir.path())
            .args(["-c", &script])
            .env_remove("CI")
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(!out.status.success(), "{file}: {err}");
        assert!(err.contains(file) && !err.contains(".tmp"), "{err}");
        assert!(!err.contains("panicked"), "{err}");
        let left: Vec<String> = listing(dir.path())
            .into_iter()
            .filter(|n| !n.starts_with(".dexmap"))
            .collect();
        assert!(left.is_empty(), "{file}: left behind: {left:?}");
    }
}

/// `Backend::field` runs on the GPU too (f32): its STL is as closed, encloses its own V within
/// the same tolerance, and differs from the CPU's surface only by the few boundary voxels where
/// f32 and f64 disagree.
#[test]
fn gpu_mesh_is_closed_and_matches_the_cpus() {
    let Some(gpu) = gpu() else { return };
    for name in ["paper-max-volume", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let res = 48;
        let mut volumes = Vec::new();
        for (backend, file) in [(gpu, "gpu.stl"), (&Backend::Cpu, "cpu.stl")] {
            let path = dir.path().join(file);
            let s = export(backend, &d, res, ExportFormat::Stl, false, None, &path).unwrap();
            let stl = read_stl(&std::fs::read(&path).unwrap());
            let corners: Vec<[[f32; 3]; 3]> =
                stl.triangles.iter().map(|t| [t[1], t[2], t[3]]).collect();
            let (v, t) = indexed(&corners);
            assert_eq!(open_edges(&t), 0, "{name}: {file}");
            let volume = enclosed(&v, &t);
            let own = s.surface.unwrap().volume;
            assert!(
                (volume / own - 1.0).abs() <= volume_tolerance(name),
                "{name} {file}"
            );
            volumes.push(volume);
        }
        assert!(
            (volumes[0] / volumes[1] - 1.0).abs() < 0.01,
            "{name}: GPU {} vs CPU {}",
            volumes[0],
            volumes[1]
        );
    }
}
