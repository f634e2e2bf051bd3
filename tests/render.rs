//! Renders and exports: GPU and CPU pictures agree, a golden image guards against regressions,
//! reason colouring and the top view are drawn, and PLY / VTI files parse back to the field.

use dexmap::backend::Backend;
use dexmap::colormap::{self, ColorMode};
use dexmap::design::{preset, Design};
use dexmap::mechanism::Mechanism;
use dexmap::mechanism::MechanismKind;
use dexmap::output::export::{export, ExportFormat};
use dexmap::output::render::{render, Axis, Outline, RenderOptions, TopView};
use dexmap::regions::RegionSpec;
use std::path::Path;

mod common;
use common::cli::{dexmap, exits, run_ok};
use common::files::{ply_vertices, read_vti};
use common::gpu::gpu;

fn options(out: &Path, px: u32, slices: u32, color: ColorMode) -> RenderOptions {
    RenderOptions {
        out: out.to_path_buf(),
        slices,
        axis: Axis::Z,
        px,
        color,
        top_layers: 32,
        // The golden images predate outlines: keep them plain here (outlines are tested apart).
        outline: Outline::None,
        top: TopView::Best,
        res: 48,
        regions: RegionSpec::default(),
        // The golden images predate the automatic range: keep 0..1.
        range: Some(dexmap::colormap::ColorRange::FULL),
    }
}

fn load(path: &Path) -> image::RgbImage {
    image::open(path).unwrap().to_rgb8()
}

/// Mean absolute difference per channel, in 0..255 units.
fn mean_abs_diff(a: &image::RgbImage, b: &image::RgbImage) -> f64 {
    assert_eq!(a.dimensions(), b.dimensions());
    let total: u64 = a
        .as_raw()
        .iter()
        .zip(b.as_raw())
        .map(|(x, y)| u64::from(x.abs_diff(*y)))
        .sum();
    total as f64 / a.as_raw().len() as f64
}

/// Mean absolute difference per channel between the GPU's off-screen picture and the CPU's:
/// under 0.5 (of 255); pixels differ only where a voxel is within rounding of a limit or 1/κ
/// rounds to the next palette entry.
#[test]
fn gpu_and_cpu_pictures_agree() {
    let Some(gpu) = gpu() else { return };
    // The third has a 1/κ floor inside its range: hatch and contour on both backends.
    for (design, color, floor) in [
        (preset("paper-max-sur").unwrap(), ColorMode::Dexterity, 0.0),
        (
            Design::from_ratios("twisted", 2.0, 1.0, 3.0, 50.0, 15.0, 2.0, 20.0).unwrap(),
            ColorMode::Reason,
            0.0,
        ),
        (preset("linear-delta").unwrap(), ColorMode::Dexterity, 0.5),
    ] {
        let (c, g) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
        let with_floor = |dir: &Path| {
            let mut o = options(dir, 160, 4, color);
            o.regions.min_inv_cond = floor;
            o
        };
        render(&Backend::Cpu, &design, &with_floor(c.path())).unwrap();
        render(gpu, &design, &with_floor(g.path())).unwrap();
        for name in ["slices_z.png", "top.png"] {
            let d = mean_abs_diff(&load(&c.path().join(name)), &load(&g.path().join(name)));
            assert!(d < 0.5, "{} {name}: mean abs diff {d}", design.name);
        }
    }
}

/// The golden image was made by the CPU path of this commit (`DEXMAP_BLESS=1` rewrites it).
#[test]
fn golden_image_of_paper_max_sur() {
    let golden =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/golden/paper-max-sur-slices_z.png");
    let dir = tempfile::tempdir().unwrap();
    render(
        &Backend::Cpu,
        &preset("paper-max-sur").unwrap(),
        &options(dir.path(), 96, 4, ColorMode::Reason),
    )
    .unwrap();
    let made = dir.path().join("slices_z.png");
    if std::env::var_os("DEXMAP_BLESS").is_some() {
        std::fs::copy(&made, &golden).unwrap();
    }
    let d = mean_abs_diff(&load(&golden), &load(&made));
    assert!(d < 1.0, "mean abs diff from the golden image: {d}");
}

/// Colours in the picture are the palette's: feasible pixels viridis, unreachable ones the
/// reason colours (reason mode) or the neutral grey (dexterity mode).
#[test]
fn reason_mode_uses_reason_colours() {
    let d = preset("paper-max-volume").unwrap();
    let count = |color: ColorMode, rgb: [u8; 3]| {
        let dir = tempfile::tempdir().unwrap();
        render(&Backend::Cpu, &d, &options(dir.path(), 96, 4, color)).unwrap();
        load(&dir.path().join("slices_z.png"))
            .pixels()
            .filter(|p| p.0 == rgb)
            .count()
    };
    let stroke_high = colormap::reason_color(
        MechanismKind::Puu3,
        dexmap::kinematics::FailReason::StrokeHigh as u8,
    );
    // Beyond the legend swatch, many panel pixels are stroke-high in reason mode, none otherwise.
    assert!(count(ColorMode::Reason, stroke_high) > 1000);
    assert!(count(ColorMode::Dexterity, stroke_high) < 400);
    assert!(count(ColorMode::Dexterity, colormap::NEUTRAL) > 1000);
}

#[test]
fn palette_matches_between_cpu_twin_and_gpu_upload() {
    let p = colormap::palette(MechanismKind::Puu3);
    assert_eq!(p.len(), 256 + 1 + 5 + 3);
    assert_eq!(p[0].to_le_bytes()[..3], colormap::viridis(0.0));
    assert_eq!(p[255].to_le_bytes()[..3], colormap::viridis(1.0));
    assert_eq!(p[256].to_le_bytes()[..3], colormap::NEUTRAL);
    // The floor's colours follow the reasons, where the shader looks for them.
    assert_eq!(colormap::FLOOR_ENTRIES, 262);
    for (i, c) in [
        colormap::BELOW_FLOOR_STRIPE,
        colormap::BELOW_FLOOR_GROUND,
        colormap::FLOOR_CONTOUR,
    ]
    .iter()
    .enumerate()
    {
        assert_eq!(p[colormap::FLOOR_ENTRIES + i].to_le_bytes()[..3], *c);
    }
}

#[test]
fn empty_design_is_refused_with_a_message() {
    let d = Design::from_ratios("empty", 4.0, 0.5, 1.0, 45.0, 0.0, 2.0, 20.0).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let e = render(
        &Backend::Cpu,
        &d,
        &options(dir.path(), 64, 2, ColorMode::Dexterity),
    )
    .unwrap_err();
    assert!(e.to_string().contains("cannot be assembled"), "{e}");
}

/// Seen: `dexmap render` of a design that cannot be assembled said why but exited 1, the code
/// of an I/O or GPU failure; it is the input's fault (exit 2), as for a bad flag, and nothing is
/// written.
#[test]
fn render_of_a_design_with_nothing_to_draw_exits_as_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("pictures");
    let design = [
        "--a", "10", "--b", "1", "--l", "2", "--alpha", "60", "--stroke", "1",
    ];
    exits(
        dexmap()
            .args(["render", "--backend", "cpu"])
            .args(design)
            .arg("--out")
            .arg(&out),
        2,
        &["cannot be assembled", "nothing to render"],
    );
    exits(
        dexmap()
            .args(["export", "--backend", "cpu"])
            .args(design)
            .arg("--out")
            .arg(dir.path().join("workspace.ply")),
        2,
        &["cannot be assembled"],
    );
    let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert!(left.is_empty(), "{left:?}");
}

/// The PLY keeps the standard `quality` and RGB properties (which MeshLab and VTK's reader keep)
/// next to the named ones.
#[test]
fn ply_export_parses_to_the_feasible_voxels() {
    let d = preset("paper-max-sur").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.ply");
    let s = export(&Backend::Cpu, &d, 32, ExportFormat::Ply, false, None, &path).unwrap();
    let (names, rows) = ply_vertices(&std::fs::read(&path).unwrap());
    let col = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (quality, inv, reason) = (col("quality"), col("inv_condition"), col("fail_reason"));
    let (red, blue) = (col("red"), col("blue"));
    let metrics = &dexmap::evaluate::evaluate(
        &Backend::Cpu,
        std::slice::from_ref(&d),
        32,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert_eq!(rows.len() as u64, metrics.feasible_voxels);
    assert_eq!(s.feasible, metrics.feasible_voxels);
    let mean = rows.iter().map(|r| r[inv]).sum::<f64>() / rows.len() as f64;
    assert!(
        (mean - metrics.gdi).abs() < 1e-5,
        "{mean} vs GDI {}",
        metrics.gdi
    );
    assert!(rows
        .iter()
        .all(|r| r[reason] == 0.0 && r[quality] == r[inv]));
    // Colours are the renders' viridis: not all one colour, and varying with 1/κ.
    assert!(rows
        .iter()
        .any(|r| r[red] != rows[0][red] || r[blue] != rows[0][blue]));
    // --all writes every voxel, with reasons.
    let s = export(&Backend::Cpu, &d, 32, ExportFormat::Ply, true, None, &path).unwrap();
    let (_, rows) = ply_vertices(&std::fs::read(&path).unwrap());
    assert_eq!(rows.len() as u64, metrics.total_voxels);
    assert_eq!(s.points, metrics.total_voxels);
    let by_reason = |r: f64| rows.iter().filter(|x| x[reason] == r).count() as u64;
    // The evaluation counts a θ = 0 design's mirror half from the evaluated one
    // (dexmap::symmetry): the infeasible total is exact, its split by reason approximate.
    let infeasible: u64 = metrics.fail_counts.values().sum();
    assert_eq!(
        (1..=5).map(|r| by_reason(f64::from(r))).sum::<u64>(),
        infeasible
    );
    for (code, key) in [(3.0, "stroke_high"), (1.0, "no_ik"), (2.0, "stroke_low")] {
        let (file, counted) = (by_reason(code), metrics.fail_counts[key]);
        assert!(
            file.abs_diff(counted) <= file / 20 + 50,
            "{key}: {file} in the file, {counted} counted"
        );
    }
}

/// The metrics `eval` reports for a design at `res`.
fn metrics_at(d: &Design, res: u32) -> dexmap::metrics::Metrics {
    dexmap::evaluate::evaluate(
        &Backend::Cpu,
        std::slice::from_ref(d),
        res,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()
    .remove(0)
}

/// Infeasible cells held inv_condition = 0, so that ParaView's default Threshold on it kept every
/// cell (V 4.38 times too large) and its colour range started at 0. They are NaN now, VTK's "no
/// value", exactly where fail_reason != 0, and the finite cells are V.
#[test]
fn vti_cells_outside_the_workspace_are_nan() {
    for name in ["paper-max-volume", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.vti");
        let res = 40;
        export(
            &Backend::Cpu,
            &d,
            res,
            ExportFormat::Vti,
            false,
            None,
            &path,
        )
        .unwrap();
        let img = read_vti(&std::fs::read(&path).unwrap());
        let (inv, reason) = (img.cells("inv_condition"), img.cells("fail_reason"));
        assert!(
            (0..inv.len()).all(|i| inv[i].is_nan() == (reason[i] != 0.0)),
            "{name}: NaN exactly outside the workspace"
        );
        assert!(
            reason.iter().any(|&r| r != 0.0),
            "{name}: some cell outside"
        );
        let finite: Vec<f64> = inv.iter().copied().filter(|v| v.is_finite()).collect();
        assert!(finite.iter().all(|&v| v > 0.0 && v <= 1.0), "{name}");
        let metrics = metrics_at(&d, res);
        let volume = finite.len() as f64 * img.spacing.iter().product::<f64>();
        assert!(
            (volume - metrics.volume).abs() <= 1e-9 * metrics.volume,
            "{name}: {volume} vs V {}",
            metrics.volume
        );
    }
}

/// At res 128 the raw file was 6.3 MB (5 bytes a voxel); zlib blocks as VTK writes them bring it
/// to a fraction, and they read back (block header, zlib streams) to the evaluated field.
#[test]
fn vti_is_zlib_compressed_and_reads_back() {
    let d = preset("paper-max-volume").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.vti");
    let s = export(&Backend::Cpu, &d, 64, ExportFormat::Vti, false, None, &path).unwrap();
    let bytes = std::fs::read(&path).unwrap();
    let img = read_vti(&bytes);
    assert!(img.compressed);
    let cells = s.dims.iter().map(|&n| n as u64).product::<u64>();
    assert!(
        (bytes.len() as u64) < 5 * cells / 3,
        "{} bytes for {cells} cells",
        bytes.len()
    );
    for (header, size) in img.block_headers.iter().zip([4 * cells, cells]) {
        let (blocks, block, last) = (header[0], header[1], header[2]);
        assert_eq!(header.len() as u64, 3 + blocks);
        assert_eq!((blocks - u64::from(last != 0)) * block + last, size);
    }
    // The arrays are the evaluated field, voxel for voxel.
    let m = Mechanism::new(&d);
    let grid = dexmap::evaluate::design_grid(&m, 64).unwrap();
    let field = Backend::Cpu
        .field(&m, &dexmap::workspace::SampleGrid::from_voxels(&grid))
        .unwrap();
    let (inv, reason) = (img.cells("inv_condition"), img.cells("fail_reason"));
    assert_eq!(inv.len(), field.inv_cond.len());
    for i in 0..inv.len() {
        assert_eq!(reason[i], f64::from(field.reason[i]), "cell {i}");
        if field.reason[i] == 0 {
            assert_eq!(inv[i], f64::from(field.inv_cond[i]), "cell {i}");
        }
    }
}

/// The file said nothing of what it held: the unit, the design, V, GDI, SUR (and their errors)
/// and the names of fail_reason's codes are field data now, as eval reports them.
#[test]
fn vti_field_data_names_unit_design_and_reasons() {
    for name in ["paper-max-volume", "rotary-delta"] {
        let d = preset(name).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.vti");
        let res = 32;
        export(
            &Backend::Cpu,
            &d,
            res,
            ExportFormat::Vti,
            false,
            None,
            &path,
        )
        .unwrap();
        let img = read_vti(&std::fs::read(&path).unwrap());
        let metrics = metrics_at(&d, res);
        assert_eq!(img.strings("unit"), std::slice::from_ref(&d.unit));
        assert_eq!(img.strings("design"), [d.to_string()]);
        assert_eq!(img.strings("mechanism"), [d.mechanism.to_string()]);
        let mut names = vec!["feasible".to_string()];
        names.extend(d.mechanism.reasons().iter().map(|r| r.key.to_string()));
        assert_eq!(img.strings("fail_reason_names"), names.as_slice());
        let legend = img.strings("fail_reason_legend")[0].clone();
        assert!(legend.starts_with("0=feasible,1=no_ik,"), "{legend}");
        for (key, v) in [
            ("V", metrics.volume),
            ("V_error", metrics.errors.volume),
            ("GDI", metrics.gdi),
            ("GDI_error", metrics.errors.gdi),
            ("SUR", metrics.sur),
            ("SUR_error", metrics.errors.sur),
        ] {
            assert_eq!(img.number(key), v, "{name}: {key}");
        }
        let finite = img
            .cells("inv_condition")
            .iter()
            .filter(|v| v.is_finite())
            .count();
        let volume = finite as f64 * img.spacing.iter().product::<f64>();
        assert!(
            (volume - img.number("V")).abs() <= 1e-9 * volume,
            "{name}: the finite cells are the V the file states"
        );
    }
}

/// The PLY's colours were viridis on the absolute 0..1 scale, so that paper-max-volume (1/κ
/// 0.16..0.21) used 7 of its entries. They take the renders' automatic range now (around the
/// feasible voxels' min..max), so that they span most of the palette, and a given
/// range (render's --range) is honoured.
#[test]
fn ply_colours_span_the_render_range() {
    let d = preset("paper-max-volume").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.ply");
    export(&Backend::Cpu, &d, 48, ExportFormat::Ply, false, None, &path).unwrap();
    let (names, rows) = ply_vertices(&std::fs::read(&path).unwrap());
    let col = |name: &str| names.iter().position(|n| n == name).unwrap();
    let (inv, rgb) = (
        col("inv_condition"),
        [col("red"), col("green"), col("blue")],
    );
    let colour = |r: &Vec<f64>| rgb.map(|c| r[c] as u8);
    let lo = rows.iter().map(|r| r[inv]).fold(f64::INFINITY, f64::min);
    let hi = rows
        .iter()
        .map(|r| r[inv])
        .fold(f64::NEG_INFINITY, f64::max);
    assert!(hi - lo < 0.1, "a narrow 1/κ range: {lo}..{hi}");
    let range = colormap::ColorRange::around(lo, hi);
    for r in &rows {
        let entry = range.entry(r[inv] as f32);
        assert_eq!(colour(r), colormap::viridis(entry as f64 / 255.0));
    }
    let entries: std::collections::BTreeSet<usize> =
        rows.iter().map(|r| range.entry(r[inv] as f32)).collect();
    let (first, last) = (*entries.first().unwrap(), *entries.last().unwrap());
    // The renders pad the range by 2 % of its span, at least 0.005 either way.
    assert!(last - first >= 200, "entries {first}..{last}");
    let distinct: std::collections::BTreeSet<[u8; 3]> = rows.iter().map(colour).collect();
    assert!(distinct.len() > 100, "{} colours", distinct.len());
    // A fixed range, as render's --range, colours on it instead.
    let full = colormap::ColorRange::FULL;
    export(
        &Backend::Cpu,
        &d,
        48,
        ExportFormat::Ply,
        false,
        Some(full),
        &path,
    )
    .unwrap();
    let (_, rows) = ply_vertices(&std::fs::read(&path).unwrap());
    for r in &rows {
        let entry = full.entry(r[inv] as f32);
        assert_eq!(colour(r), colormap::viridis(entry as f64 / 255.0));
    }
}

/// ParaView's Threshold (fail_reason = 0) then Integrate Variables gave 34.90 or 26.53 for a
/// design whose V is 30.588, because the voxels were points. As cells, the volume of the cells
/// with fail_reason = 0 is exactly V, their mean 1/κ is GDI, and the grid is the evaluation's.
#[test]
fn vti_cells_integrate_to_the_volume() {
    let d = preset("paper-max-volume").unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("w.vti");
    let res = 64;
    let s = export(
        &Backend::Cpu,
        &d,
        res,
        ExportFormat::Vti,
        false,
        None,
        &path,
    )
    .unwrap();
    let img = read_vti(&std::fs::read(&path).unwrap());
    let metrics = &dexmap::evaluate::evaluate(
        &Backend::Cpu,
        std::slice::from_ref(&d),
        res,
        &[0.5],
        &RegionSpec::default(),
    )
    .unwrap()[0];
    assert_eq!(img.points, s.dims.map(|n| n as usize + 1));
    assert_eq!(s.dims, metrics.dims);
    for k in 0..3 {
        assert!((img.spacing[k] - metrics.voxel_size).abs() < 1e-12);
        assert!((img.origin[k] - metrics.bbox_min[k]).abs() < 1e-12);
    }
    let array = |n: &str| &img.cell_arrays.iter().find(|a| a.0 == n).unwrap().1;
    let (inv, reason) = (array("inv_condition"), array("fail_reason"));
    let cell = img.spacing.iter().product::<f64>();
    let feasible: Vec<usize> = (0..reason.len()).filter(|&i| reason[i] == 0.0).collect();
    let volume = feasible.len() as f64 * cell;
    assert!(
        (volume - metrics.volume).abs() <= 1e-9 * metrics.volume,
        "{volume} vs {}",
        metrics.volume
    );
    let mean = feasible.iter().map(|&i| inv[i]).sum::<f64>() / feasible.len() as f64;
    assert!(
        (mean - metrics.gdi).abs() < 1e-5,
        "{mean} vs {}",
        metrics.gdi
    );
}

/// The label font: a DEXMAP_FONT that cannot be read, or is not a font, is a clear error, an
/// environment setting's (exit 2, as the README's exit codes have it; it was exit 1), refused
/// before any work by `render` and `sweep`, no panic, no image; a bad --px is refused as input
/// (exit 2).
#[test]
fn font_and_input_errors_through_the_binary() {
    let dir = tempfile::tempdir().unwrap();
    let not_a_font = dir.path().join("font.ttf");
    std::fs::write(&not_a_font, b"not a font").unwrap();
    for (font, needle) in [
        (dir.path().join("missing.ttf"), "cannot read the font"),
        (not_a_font, "not a valid TrueType font"),
    ] {
        exits(
            dexmap()
                .env("DEXMAP_FONT", &font)
                .args([
                    "render",
                    "--backend",
                    "cpu",
                    "--px",
                    "32",
                    "--slices",
                    "1",
                    "--out",
                ])
                .arg(dir.path().join("out")),
            2,
            &[needle, "DEXMAP_FONT"],
        );
        assert!(!dir.path().join("out/slices_z.png").exists());
        exits(
            dexmap()
                .env("DEXMAP_FONT", &font)
                .args(["sweep", "--backend", "cpu", "--res", "8", "--out"])
                .arg(dir.path().join("sweep")),
            2,
            &[needle],
        );
        assert!(!dir.path().join("sweep").exists());
    }
    exits(dexmap().args(["render", "--px", "4"]), 2, &["16..=2048"]);
}

/// Pixels of one exact colour in an image.
fn count_colour(img: &image::RgbImage, c: [u8; 3]) -> usize {
    img.pixels().filter(|p| p.0 == c).count()
}

/// The usable cylinder is outlined (black over white) on the slices that cut it and on the top
/// view, and the build view shows fewer reachable (x, y) than the best-over-z view: only those
/// feasible at every z of the region. The GPU's build view agrees with the CPU's.
#[test]
fn outlines_and_build_view() {
    let design = preset("linear-delta").unwrap();
    let plain = tempfile::tempdir().unwrap();
    render(
        &Backend::Cpu,
        &design,
        &options(plain.path(), 160, 4, ColorMode::Dexterity),
    )
    .unwrap();
    let outlined = tempfile::tempdir().unwrap();
    let mut o = options(outlined.path(), 160, 4, ColorMode::Dexterity);
    o.outline = Outline::Cylinder;
    render(&Backend::Cpu, &design, &o).unwrap();
    for name in ["slices_z.png", "top.png"] {
        let (p, q) = (
            load(&plain.path().join(name)),
            load(&outlined.path().join(name)),
        );
        // The outline adds black pixels inside the panels (the frame and text are there in both).
        assert!(
            count_colour(&q, [0, 0, 0]) > count_colour(&p, [0, 0, 0]) + 100,
            "{name}: no outline drawn"
        );
    }
    let build = tempfile::tempdir().unwrap();
    let mut b = options(build.path(), 160, 1, ColorMode::Dexterity);
    b.top = TopView::Build;
    render(&Backend::Cpu, &design, &b).unwrap();
    let grey = dexmap::colormap::NEUTRAL;
    let (best, built) = (
        load(&plain.path().join("top.png")),
        load(&build.path().join("top.png")),
    );
    assert!(
        count_colour(&built, grey) > count_colour(&best, grey) + 1000,
        "the build view should leave more (x, y) unreachable"
    );
    if let Some(gpu) = gpu() {
        let g = tempfile::tempdir().unwrap();
        let mut bg = options(g.path(), 160, 1, ColorMode::Dexterity);
        bg.top = TopView::Build;
        render(gpu, &design, &bg).unwrap();
        let d = mean_abs_diff(&built, &load(&g.path().join("top.png")));
        assert!(d < 0.5, "build view: GPU and CPU differ by {d}");
    }
}

/// Regression (issue: outputs that survive the designer's own tools): the colour bar was fixed at
/// 0..1, so a design whose 1/κ spans 0.15..0.21 came out one flat colour. By default it now spans
/// the workspace's range (stated on the bar), `--range` fixes it, and GPU and CPU colour alike
/// under both.
#[test]
fn colour_bar_spans_the_workspace_range_by_default() {
    use dexmap::colormap::ColorRange;
    use dexmap::kinematics::Puu3;
    use dexmap::output::render::feasible_extent;
    let design = preset("paper-max-volume").unwrap();
    let m = Puu3::new(&design);
    let (extent, [lo, hi]) = feasible_extent(&Backend::Cpu, &Mechanism::Puu3(m.clone()))
        .unwrap()
        .unwrap();
    assert!(0.1 < lo && lo < hi && hi < 0.3, "{lo} {hi}");
    let auto = ColorRange::around(lo, hi);
    assert!(f64::from(auto.lo) <= lo && f64::from(auto.hi) >= hi);
    // A slice through the middle of the workspace, as `render` samples it.
    let z = 0.5 * (extent.min[2] + extent.max[2]);
    let grid = dexmap::workspace::SampleGrid {
        origin: [extent.min[0], extent.min[1], z],
        steps: [
            [(extent.max[0] - extent.min[0]) / 127.0, 0.0, 0.0],
            [0.0, (extent.max[1] - extent.min[1]) / 127.0, 0.0],
            [0.0, 0.0, 1.0],
        ],
        dims: [128, 128, 1],
    };
    let colours = |b: &Backend, r: ColorRange| {
        let rgb = b
            .render(
                &Mechanism::Puu3(m.clone()),
                &grid,
                dexmap::backend::Through::Slice,
                ColorMode::Dexterity,
                r,
            )
            .unwrap();
        let distinct: std::collections::BTreeSet<&[u8]> = rgb.chunks(3).collect();
        (distinct.len(), rgb)
    };
    let (full, _) = colours(&Backend::Cpu, ColorRange::FULL);
    let (spread, cpu_rgb) = colours(&Backend::Cpu, auto);
    assert!(
        spread >= 8 * full,
        "{spread} colours against {full} on 0..1"
    );
    if let Some(gpu) = gpu() {
        let (_, gpu_rgb) = colours(gpu, auto);
        let differ = cpu_rgb
            .chunks(3)
            .zip(gpu_rgb.chunks(3))
            .filter(|(c, g)| c != g)
            .count();
        // f32 and f64 1/κ may round to neighbouring palette entries.
        assert!(differ * 50 < cpu_rgb.len() / 3, "{differ} pixels differ");
    }
    // Through the binary: the range is checked.
    for bad in ["0.5,0.2", "0,2", "x", "0.1"] {
        exits(
            dexmap().args(["render", "--range", bad, "--backend", "cpu"]),
            2,
            &["LO,HI"],
        );
    }
}

/// Seen when tried as a new user: the colour bar of `render linear-delta --top build --require
/// cylinder=100,150` spans 0.427 .. 0.592 and its ticks, 0.05 apart, read 0.6, 0.5, 0.5 (one
/// decimal, from the span alone). Each tick keeps the decimals it needs.
#[test]
fn colour_bar_ticks_keep_the_decimals_they_need() {
    use dexmap::output::render::tick_label;
    let ticks: Vec<String> = [0.45, 0.5, 0.55, 0.6].iter().map(tick_label).collect();
    assert_eq!(ticks, ["0.45", "0.5", "0.55", "0.6"]);
    assert_eq!(tick_label(&0.425), "0.425");
    assert_eq!(tick_label(&1.0), "1");
    assert_eq!(tick_label(&-0.0), "0");
    assert_eq!(tick_label(&0.30000000000000004), "0.3");
}

/// Seen when tried as a new user: at `--px 256` the top view (one panel) sat in the upper half
/// of a 680 px tall image, the lower half blank, because the colour bar kept its 460 px. A
/// single row of panels gets a bar as tall as the row (down to 240 px) and an image no taller
/// than that needs.
#[test]
fn a_single_row_of_panels_has_no_blank_half() {
    let out = tempfile::tempdir().unwrap();
    render(
        &Backend::Cpu,
        &preset("paper-max-volume").unwrap(),
        &options(out.path(), 256, 2, ColorMode::Reason),
    )
    .unwrap();
    for name in ["top.png", "slices_z.png"] {
        let (_, h) = load(&out.path().join(name)).dimensions();
        // title 50 + bar 240 + legend 170, or the row itself (256 + 80 + 50).
        assert_eq!(h, 460, "{name}");
    }
}

/// The palette's 256 scale colours (viridis), as RGB.
fn scale_colours() -> Vec<[u8; 3]> {
    colormap::palette(MechanismKind::Puu3)[..256]
        .iter()
        .map(|c| c.to_le_bytes()[..3].try_into().unwrap())
        .collect()
}

/// A slice through the middle of the workspace, as `render` samples it.
fn middle_slice(extent: &dexmap::workspace::Aabb, n: u32) -> dexmap::workspace::SampleGrid {
    let z = 0.5 * (extent.min[2] + extent.max[2]);
    let step = |a: usize| (extent.max[a] - extent.min[a]) / f64::from(n - 1);
    dexmap::workspace::SampleGrid {
        origin: [extent.min[0], extent.min[1], z],
        steps: [[step(0), 0.0, 0.0], [0.0, step(1), 0.0], [0.0, 0.0, 1.0]],
        dims: [n, n, 1],
    }
}

/// Issue (renders that show the weak spots): `render --min-inv-cond 0.3` did not show where
/// 1/κ < 0.3. Feasible points below the floor are now hatched (two greys that are no scale
/// colour) with a white contour at k: every pixel of such a point is a hatch or contour colour,
/// never a scale colour, and every point at or above k keeps its palette entry (or the contour
/// along the edge). In the picture, the colour bar is hatched below k, and only there, with a
/// line at k; without a floor neither shows. The GPU colours it alike.
#[test]
fn floor_marks_the_points_below_it_off_the_colour_scale() {
    use dexmap::backend::Through;
    use dexmap::colormap::{
        ColorRange, BELOW_FLOOR_GROUND, BELOW_FLOOR_STRIPE, FLOOR_CONTOUR, NEUTRAL,
    };
    use dexmap::output::render::feasible_extent;
    let design = preset("linear-delta").unwrap();
    let m = Mechanism::new(&design);
    let (extent, [lo, hi]) = feasible_extent(&Backend::Cpu, &m).unwrap().unwrap();
    let k = 0.5;
    assert!(
        lo < k && k < hi,
        "the floor should cut the workspace's 1/κ {lo} .. {hi}"
    );
    let scale = scale_colours();
    let marks = [BELOW_FLOOR_STRIPE, BELOW_FLOOR_GROUND, FLOOR_CONTOUR];
    for c in marks {
        assert!(
            !scale.contains(&c) && c != NEUTRAL,
            "{c:?} is a scale colour"
        );
    }
    let plain = ColorRange::around(lo, hi);
    let range = plain.with_floor(k);
    let grid = middle_slice(&extent, 128);
    let field = Backend::Cpu.field(&m, &grid).unwrap();
    let shade = |b: &Backend, r: ColorRange| {
        b.render(&m, &grid, Through::Slice, ColorMode::Dexterity, r)
            .unwrap()
    };
    let rgb = shade(&Backend::Cpu, range);
    let [nx, ny, _] = grid.dims;
    let (mut below, mut hatched) = (0, 0);
    for j in 0..ny {
        for i in 0..nx {
            let s = field.index(i, j, 0);
            let o = (((ny - 1 - j) * nx + i) * 3) as usize;
            let px: [u8; 3] = rgb[o..o + 3].try_into().unwrap();
            let v = field.inv_cond[s];
            if field.reason[s] != 0 {
                assert_eq!(px, NEUTRAL, "unreachable ({i}, {j})");
            } else if v < k as f32 {
                below += 1;
                assert!(marks.contains(&px), "({i}, {j}) 1/κ {v} < k drawn {px:?}");
                hatched += usize::from(px != FLOOR_CONTOUR);
            } else {
                assert!(
                    px == FLOOR_CONTOUR || px == scale[range.entry(v)],
                    "({i}, {j}) 1/κ {v} >= k drawn {px:?}"
                );
            }
        }
    }
    assert!(
        hatched > 500 && below > hatched,
        "{hatched} hatched of {below}"
    );
    // Without the floor the same points are on the scale.
    let unmarked = shade(&Backend::Cpu, plain);
    assert!(unmarked
        .chunks(3)
        .all(|c| c == NEUTRAL || scale.contains(&c.try_into().unwrap())));
    if let Some(gpu) = gpu() {
        let g = shade(gpu, range);
        let differ = rgb
            .chunks(3)
            .zip(g.chunks(3))
            .filter(|(c, g)| c != g)
            .count();
        assert!(differ * 50 < rgb.len() / 3, "{differ} pixels differ");
    }

    // The picture: hatched panels, and a colour bar hatched below a line at k.
    let bar_marks = |floor: f64| {
        let dir = tempfile::tempdir().unwrap();
        let mut o = options(dir.path(), 160, 4, ColorMode::Dexterity);
        o.range = None;
        o.regions.min_inv_cond = floor;
        render(&Backend::Cpu, &design, &o).unwrap();
        let img = load(&dir.path().join("slices_z.png"));
        let (w, h) = img.dimensions();
        let side = w - 200;
        let stripes = |x0: u32, x1: u32| -> Vec<u32> {
            (0..h)
                .flat_map(|y| (x0..x1).map(move |x| (x, y)))
                .filter(|&(x, y)| img.get_pixel(x, y).0 == BELOW_FLOOR_STRIPE)
                .map(|(_, y)| y)
                .collect()
        };
        // Rows of the side column with a black run across the bar (the line at k), and the
        // columns of that run.
        let run_in = |y: u32| {
            let mut run = 0;
            for x in side..w {
                run = if img.get_pixel(x, y).0 == [0, 0, 0] {
                    run + 1
                } else {
                    0
                };
                if run >= 40 {
                    let mut end = x;
                    while end + 1 < w && img.get_pixel(end + 1, y).0 == [0, 0, 0] {
                        end += 1;
                    }
                    return Some((x + 1 - run, end + 1));
                }
            }
            None
        };
        let lines: Vec<u32> = (0..h).filter(|&y| run_in(y).is_some()).collect();
        // The bar's hatch: under the line's columns (not the "k" mark's text on its left).
        let bar = lines.first().map_or(vec![], |&y| {
            let (x0, x1) = run_in(y).unwrap();
            stripes(x0, x1)
        });
        (stripes(0, side).len(), bar, lines)
    };
    let (panel_stripes, side_stripes, lines) = bar_marks(k);
    assert!(panel_stripes > 1000, "{panel_stripes} hatched panel pixels");
    assert!(
        side_stripes.len() > 1000,
        "{} hatched bar pixels",
        side_stripes.len()
    );
    let line = *lines.first().expect("no line at k on the colour bar");
    assert!(lines.iter().all(|&y| y <= line + 2), "{lines:?}");
    // Hatched below the line only.
    assert!(
        side_stripes.iter().all(|&y| y > line),
        "hatch above k: line {lines:?}, hatch from {:?}",
        side_stripes.iter().min()
    );
    // Without a floor: no bar marks, and in the panels only the odd anti-aliased label pixel.
    let (panel_stripes, bar, lines) = bar_marks(0.0);
    assert!(panel_stripes < 50 && bar.is_empty() && lines.is_empty());
}

/// Issue (renders that show the weak spots): the default top view was the best 1/κ over z,
/// which hides the weak spots. With a floor (or a requirement) it is the worst 1/κ over the
/// usable cylinder's (the required region's) z range, so it differs from the best-over-z view,
/// is nowhere better than it, and says so in its title; without either, the default is the
/// picture it was.
#[test]
fn worst_over_z_is_the_default_top_view_with_a_floor() {
    use dexmap::colormap::{BELOW_FLOOR_GROUND, BELOW_FLOOR_STRIPE, NEUTRAL};
    let design = preset("linear-delta").unwrap();
    let top = |floor: f64, top: TopView| {
        let dir = tempfile::tempdir().unwrap();
        // px 512 keeps both titles on one line, so the pictures have one layout.
        let mut o = options(dir.path(), 512, 1, ColorMode::Dexterity);
        o.regions.min_inv_cond = floor;
        o.top = top;
        let made = render(&Backend::Cpu, &design, &o).unwrap();
        (load(&dir.path().join("top.png")), made.titles[1].clone())
    };
    let (worst, worst_title) = top(0.5, TopView::Auto);
    let (best, best_title) = top(0.5, TopView::Best);
    assert!(
        worst_title.contains("worst 1/κ over the usable cylinder's z range"),
        "{worst_title}"
    );
    assert!(best_title.contains("best 1/κ over all z"), "{best_title}");
    assert_eq!(worst.dimensions(), best.dimensions());
    // Each pixel as 1/κ's palette entry (0..1 here): a hatched one just below the floor's,
    // an unreachable one below all.
    let scale = scale_colours();
    let below = dexmap::colormap::ColorRange::FULL.entry(0.5) as i32 - 1;
    let order = |p: [u8; 3]| match p {
        _ if p == NEUTRAL => Some(-1),
        _ if p == BELOW_FLOOR_STRIPE || p == BELOW_FLOOR_GROUND => Some(below),
        _ => scale.iter().position(|&c| c == p).map(|i| i as i32),
    };
    // Compared inside the box of the best view's coloured pixels (no text there).
    let coloured: Vec<(u32, u32)> = best
        .enumerate_pixels()
        .filter(|(_, _, p)| order(p.0).is_some_and(|o| o >= 0))
        .map(|(x, y, _)| (x, y))
        .collect();
    let (x0, x1) = coloured
        .iter()
        .fold((u32::MAX, 0), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (y0, y1) = coloured
        .iter()
        .fold((u32::MAX, 0), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let (mut worse, mut better, mut compared) = (0, 0, 0);
    for y in y0..=y1 {
        for x in x0..=x1 {
            let (Some(w), Some(b)) = (
                order(worst.get_pixel(x, y).0),
                order(best.get_pixel(x, y).0),
            ) else {
                continue;
            };
            compared += 1;
            worse += usize::from(w < b - 2);
            // The two views sample z at different layers: two palette entries of slack, and a
            // few points within sampling of the floor.
            better += usize::from(w > b + 2);
        }
    }
    assert!(
        compared > 50_000 && worse * 10 > compared,
        "{worse} worse of {compared}"
    );
    assert!(better * 2000 < compared, "{better} better of {compared}");
    // Without a floor or a requirement the default is still the best over z.
    let (auto_plain, plain_title) = top(0.0, TopView::Auto);
    let (best_plain, _) = top(0.0, TopView::Best);
    assert_eq!(mean_abs_diff(&auto_plain, &best_plain), 0.0);
    assert!(!plain_title.contains("worst"), "{plain_title}");
}

/// Issue (renders that show the weak spots): a requirement that does not fit lost its outline
/// silently. It is now drawn dashed in the warning colour at its best z (the widest placement of
/// its height), on the slices and the top view, with "does not hold (margins)" in the titles; a
/// requirement that holds has no warning colour.
#[test]
fn a_requirement_that_does_not_hold_is_still_outlined_in_the_warning_colour() {
    use dexmap::output::render::WARNING;
    use dexmap::regions::{Answer, Requirement};
    let design = preset("linear-delta").unwrap();
    let draw = |require: &str| {
        let dir = tempfile::tempdir().unwrap();
        let mut o = options(dir.path(), 160, 4, ColorMode::Dexterity);
        o.outline = Outline::Cylinder;
        o.top = TopView::Auto;
        o.regions.require = Some(Requirement::parse(require, "").unwrap());
        let made = render(&Backend::Cpu, &design, &o).unwrap();
        let warned: Vec<usize> = ["slices_z.png", "top.png"]
            .iter()
            .map(|n| count_colour(&load(&dir.path().join(n)), WARNING))
            .collect();
        (made, warned)
    };
    let (fails, warned) = draw("cylinder=140,150");
    let fit = fails.required.expect("the requirement's answer");
    assert_eq!(fit.answer, Answer::Fails);
    assert!(warned.iter().all(|&n| n > 300), "warning pixels {warned:?}");
    let margins = format!("does not hold ({})", fit.margins_text("mm"));
    for t in &fails.titles {
        assert!(t.contains(&margins), "{t}");
    }
    assert!(
        fails.titles[1].contains("worst 1/κ over the required region's z range"),
        "{}",
        fails.titles[1]
    );
    let (holds, warned) = draw("cylinder=100,150");
    assert_eq!(holds.required.unwrap().answer, Answer::Holds);
    assert_eq!(warned, [0, 0]);
    assert!(holds.titles.iter().all(|t| !t.contains("does not hold")));
}

/// Where a requirement that does not hold is drawn: centred on the widest region of its height
/// (the placement it would have), or on the fallback z when no region has that height; one that
/// holds is drawn where it is placed. Undecided is a warning too.
#[test]
fn a_failing_requirement_is_drawn_at_its_best_z() {
    use dexmap::output::render::required_to_draw;
    use dexmap::regions::{Answer, Fix, Region, Requirement};
    let design = preset("linear-delta").unwrap();
    let regions = |require: &str| {
        let q = Requirement::parse(require, "").unwrap();
        let spec = RegionSpec {
            min_inv_cond: 0.0,
            fix: Some(Fix::Height(q.height)),
            require: Some(q),
        };
        dexmap::evaluate::evaluate(&Backend::Cpu, std::slice::from_ref(&design), 48, &[], &spec)
            .unwrap()[0]
            .regions
    };
    let r = regions("cylinder=140,150");
    let f = r.required.unwrap();
    assert_eq!((f.answer, f.placed.voxels), (Answer::Fails, 0));
    assert!(r.cylinder.voxels > 0 && r.cylinder.width < 140.0);
    let d = required_to_draw(&f, &r.cylinder, 0.0);
    assert!((d.z_lo - r.cylinder.z_lo).abs() < 1e-9 && (d.z_hi - r.cylinder.z_hi).abs() < 1e-9);
    assert_eq!(
        (d.width, d.warning()),
        (140.0, Some("required: does not hold"))
    );
    let undecided = dexmap::regions::RequiredFit {
        answer: Answer::Undecided,
        ..f
    };
    assert_eq!(
        required_to_draw(&undecided, &r.cylinder, 0.0).warning(),
        Some("required: undecided")
    );
    // Taller than any region: centred on the fallback.
    let d = required_to_draw(&f, &Region::default(), -200.0);
    assert!(
        (d.z_lo + 275.0).abs() < 1e-9 && (d.z_hi + 125.0).abs() < 1e-9,
        "{d:?}"
    );
    let r = regions("cylinder=100,150");
    let f = r.required.unwrap();
    let d = required_to_draw(&f, &r.cylinder, 0.0);
    assert_eq!(
        (d.z_lo, d.z_hi, d.warns()),
        (f.placed.z_lo, f.placed.z_hi, false)
    );
}

/// `render --require` prints the requirement's answer and margins, the line `eval` prints.
#[test]
fn render_prints_the_requirement_as_eval_does() {
    let dir = tempfile::tempdir().unwrap();
    let run = |args: &[&str]| {
        let out = run_ok(dexmap().args(args).args([
            "linear-delta",
            "--backend",
            "cpu",
            "--res",
            "48",
            "--require",
            "cylinder=140,150",
        ]));
        let text = String::from_utf8_lossy(&out.stdout).to_string();
        text.lines()
            .find(|l| l.starts_with("required"))
            .unwrap_or_else(|| panic!("no required line in {text}"))
            .to_string()
    };
    let out = dir.path().join("out");
    let rendered = run(&[
        "render",
        "--px",
        "32",
        "--slices",
        "1",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(
        rendered.contains("cylinder=140,150: does not hold, diameter margin"),
        "{rendered}"
    );
    assert_eq!(rendered, run(&["eval"]));
}

/// Regression (issue: silently wrong at huge scale): `render` of a 3-PUU with a stroke of 10⁶
/// said the workspace was empty, its res-64 layout pass laid over a provable box a thousand
/// times the workspace's size. It now takes the grid the evaluation fits to the workspace.
#[test]
fn huge_stroke_workspace_is_rendered() {
    let dir = tempfile::tempdir().unwrap();
    let stroke = 1e6;
    let d = Design::from_ratios(
        "huge stroke",
        3.0 / stroke,
        2.0 / stroke,
        4.0 / stroke,
        75.0,
        0.0,
        stroke,
        20.0,
    )
    .unwrap();
    render(
        &Backend::Cpu,
        &d,
        &options(dir.path(), 32, 2, ColorMode::Dexterity),
    )
    .unwrap();
    assert!(dir.path().join("slices_z.png").is_file());
}
