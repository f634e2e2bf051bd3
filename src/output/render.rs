//! Off-screen pictures of a design's workspace: a montage of cross-sections coloured by 1/κ (or,
//! where unreachable, by the failing constraint), and a top view. The panels come from
//! [`Backend::render`] (on the GPU: field mode, then a colouring compute pass into a texture);
//! this module lays them out with axes, a colour bar, a legend and a title (plotters) and writes
//! PNGs through a temporary name.

use super::font::ensure_font;
use super::io::{encode_png, write_all_atomic, FolderLock, LockError};
use crate::backend::{Backend, Through};
use crate::colormap::{
    hatch, viridis, ColorMode, ColorRange, BELOW_FLOOR_GROUND, FLOOR_CONTOUR, NEUTRAL,
};
use crate::design::Design;
use crate::evaluate::design_grid;
use crate::gpu::GpuError;
use crate::mechanism::Mechanism;
use crate::regions::{Answer, Fix, Region, RegionSpec, Regions, RequiredFit, Shape};
use crate::workspace::{Aabb, SampleGrid};
use plotters::prelude::*;
use std::path::PathBuf;

/// Errors of `render` and `export`.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    /// The design has no workspace, so there is nothing to draw.
    #[error("{0}")]
    Empty(String),
    /// The evaluator failed.
    #[error(transparent)]
    Gpu(#[from] GpuError),
    /// Another run holds the output folder.
    #[error(transparent)]
    Lock(#[from] LockError),
    /// Drawing, encoding or writing an image failed (the font included).
    #[error("{0}")]
    Draw(String),
}

/// The axis a montage cuts across.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
    /// The panel's horizontal and vertical world axes.
    fn panel_axes(self) -> (usize, usize) {
        match self {
            Axis::X => (1, 2),
            Axis::Y => (0, 2),
            Axis::Z => (0, 1),
        }
    }
}

const AXIS_NAMES: [&str; 3] = ["x", "y", "z"];

/// Which region `render` outlines.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Outline {
    Cylinder,
    Box,
    None,
}

/// What the top view shows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum TopView {
    /// `worst` with a requirement or a 1/κ floor (when there is a region to take z from), else
    /// `best`.
    Auto,
    /// The best 1/κ over all z of the workspace.
    Best,
    /// The worst 1/κ over the z range of the required region (at its best z, whether it holds or
    /// not), or of the usable cylinder when there is no requirement: unreachable where some z of
    /// that range is.
    Worst,
    /// The (x, y) feasible at every z of the outlined region, coloured by the worst 1/κ there.
    Build,
}

/// The warning colour of a required region that does not hold (or is undecided): a dashed
/// outline over white, distinct from viridis and from the reason colours.
pub const WARNING: [u8; 3] = [255, 60, 0];

/// Options of `dexmap render`.
#[derive(Debug, Clone)]
pub struct RenderOptions {
    pub out: PathBuf,
    pub slices: u32,
    pub axis: Axis,
    /// Pixels along each side of a panel.
    pub px: u32,
    pub color: ColorMode,
    /// Layers sampled along z for the top view.
    pub top_layers: u32,
    pub outline: Outline,
    pub top: TopView,
    /// Resolution of the evaluation that finds the outlined region.
    pub res: u32,
    /// Region settings (a requirement there is outlined instead of the usable region; a floor
    /// `min_inv_cond` > 0 hatches the feasible points below it).
    pub regions: RegionSpec,
    /// The 1/κ the colour bar spans (`--range`), or None for the range the workspace has.
    pub range: Option<ColorRange>,
}

/// A region to draw: its shape, width (diameter or side) and z range, and what it is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drawn {
    pub shape: Shape,
    pub width: f64,
    pub z_lo: f64,
    pub z_hi: f64,
    pub label: &'static str,
    /// A requirement's answer (None for a usable region): one that does not hold is drawn in
    /// [`WARNING`], dashed.
    pub answer: Option<Answer>,
}

impl Drawn {
    /// Whether it is drawn as a warning (a requirement that fails or is undecided).
    pub fn warns(&self) -> bool {
        self.warning().is_some()
    }

    /// The legend of its warning outline, or None when it is not one.
    pub fn warning(&self) -> Option<&'static str> {
        match self.answer? {
            Answer::Holds => None,
            Answer::Fails => Some("required: does not hold"),
            Answer::Undecided => Some("required: undecided"),
        }
    }
}

impl Drawn {
    /// The outline where the plane `axis = at` cuts the region, in the panel's (u, v)
    /// coordinates, or None where it does not.
    fn section(&self, axis: Axis, at: f64) -> Option<Vec<(f64, f64)>> {
        let half = 0.5 * self.width;
        let closed = |pts: Vec<(f64, f64)>| {
            let mut p = pts;
            p.push(p[0]);
            p
        };
        let rect = |u0: f64, u1: f64, v0: f64, v1: f64| {
            closed(vec![(u0, v0), (u1, v0), (u1, v1), (u0, v1)])
        };
        match axis {
            Axis::Z if at < self.z_lo || at > self.z_hi => None,
            Axis::Z => Some(self.footprint()),
            Axis::X | Axis::Y => {
                let reach = match self.shape {
                    Shape::Cylinder if at.abs() < half => (half * half - at * at).sqrt(),
                    Shape::Box if at.abs() <= half => half,
                    _ => return None,
                };
                Some(rect(-reach, reach, self.z_lo, self.z_hi))
            }
        }
    }

    /// The (x, y) outline of the region.
    fn footprint(&self) -> Vec<(f64, f64)> {
        let half = 0.5 * self.width;
        match self.shape {
            Shape::Cylinder => (0..=128)
                .map(|i| {
                    let t = f64::from(i) / 128.0 * std::f64::consts::TAU;
                    (half * t.cos(), half * t.sin())
                })
                .collect(),
            Shape::Box => vec![
                (-half, -half),
                (half, -half),
                (half, half),
                (-half, half),
                (-half, -half),
            ],
        }
    }
}

/// Where a requirement is drawn: at its placement when it fits the lattice (it holds, or is
/// undecided and fits), else centred on the z range of `widest`, the widest region of the
/// required shape and height however narrow (the placement it would have), or, when no region
/// has that height, centred on `centre_z`.
pub fn required_to_draw(f: &RequiredFit, widest: &Region, centre_z: f64) -> Drawn {
    let q = &f.requirement;
    let mid = if f.placed.voxels > 0 {
        0.5 * (f.placed.z_lo + f.placed.z_hi)
    } else if widest.voxels > 0 {
        0.5 * (widest.z_lo + widest.z_hi)
    } else {
        centre_z
    };
    Drawn {
        shape: q.shape,
        width: q.width,
        z_lo: mid - 0.5 * q.height,
        z_hi: mid + 0.5 * q.height,
        label: "required",
        answer: Some(f.answer),
    }
}

/// The region `render` outlines: with a requirement, the required one (see
/// [`required_to_draw`]; `widest` is the widest region of its shape and height, as found with
/// `fix = Height(H)`, and `centre_z` the fallback), else the usable cylinder or box; None when
/// there is none to draw.
pub fn region_to_draw(
    regions: &Regions,
    outline: Outline,
    widest: &Region,
    centre_z: f64,
) -> Option<Drawn> {
    if let Some(f) = &regions.required {
        return Some(required_to_draw(f, widest, centre_z));
    }
    let (shape, r) = match outline {
        Outline::Cylinder => (Shape::Cylinder, regions.cylinder),
        Outline::Box => (Shape::Box, regions.cuboid),
        Outline::None => return None,
    };
    (r.voxels > 0).then_some(Drawn {
        shape,
        width: r.width,
        z_lo: r.z_lo,
        z_hi: r.z_hi,
        label: "usable",
        answer: None,
    })
}

/// The box of the feasible voxel centres at a coarse resolution, padded by two coarse voxels,
/// or None when the workspace is empty.
/// The box of the feasible points of a coarse field (res 64) and the range of their 1/κ.
pub fn feasible_extent(
    backend: &Backend,
    m: &Mechanism,
) -> Result<Option<(Aabb, [f64; 2])>, GpuError> {
    let Some(mut grid) = design_grid(m, 64) else {
        return Ok(None);
    };
    let mut field = backend.field(m, &SampleGrid::from_voxels(&grid))?;
    // A workspace small against its provable box (a huge stroke or link) can fall between the
    // box grid's points: take the grid the evaluation fits to it, which finds it at any scale.
    if !field.reason.contains(&0) {
        let spec = crate::regions::RegionSpec::default();
        let evaluated =
            crate::evaluate::evaluate_mechanisms(backend, std::slice::from_ref(m), 64, &spec)?;
        match evaluated
            .first()
            .and_then(|e| e.grid.filter(|_| e.sums.feasible > 0))
        {
            Some(fitted) => {
                grid = fitted;
                field = backend.field(m, &SampleGrid::from_voxels(&grid))?;
            }
            None => return Ok(None),
        }
    }
    let mut b = Aabb {
        min: [f64::INFINITY; 3],
        max: [f64::NEG_INFINITY; 3],
    };
    let mut inv_cond = [f64::INFINITY, f64::NEG_INFINITY];
    let [nx, ny, nz] = grid.dims;
    for k in 0..nz {
        for j in 0..ny {
            for i in 0..nx {
                let s = field.index(i, j, k);
                if field.reason[s] == 0 {
                    let v = f64::from(field.inv_cond[s]);
                    inv_cond = [inv_cond[0].min(v), inv_cond[1].max(v)];
                    let p = grid.centre(i, j, k);
                    for a in 0..3 {
                        b.min[a] = b.min[a].min(p[a]);
                        b.max[a] = b.max[a].max(p[a]);
                    }
                }
            }
        }
    }
    if b.is_empty() {
        return Ok(None);
    }
    let pad = 2.0 * grid.voxel_size;
    Ok(Some((
        Aabb {
            min: b.min.map(|v| v - pad),
            max: b.max.map(|v| v + pad),
        },
        inv_cond,
    )))
}

/// A square panel lattice: `px × px` points over the square around the extent's (u, v) centre,
/// at `w` along the cut axis (or, for the top view, `layers` points through the extent's z).
fn panel_grid(extent: &Aabb, axis: Axis, at: f64, px: u32, layers: u32) -> (SampleGrid, [f64; 4]) {
    let (u, v) = axis.panel_axes();
    let side = (extent.max[u] - extent.min[u]).max(extent.max[v] - extent.min[v]);
    let cu = 0.5 * (extent.min[u] + extent.max[u]);
    let cv = 0.5 * (extent.min[v] + extent.max[v]);
    let h = side / f64::from(px);
    let mut origin = [0.0; 3];
    origin[u] = cu - side / 2.0 + h / 2.0;
    origin[v] = cv - side / 2.0 + h / 2.0;
    let w = axis.index();
    let mut steps = [[0.0; 3]; 3];
    steps[0][u] = h;
    steps[1][v] = h;
    if layers > 1 {
        let dz = (extent.max[w] - extent.min[w]) / f64::from(layers);
        origin[w] = extent.min[w] + dz / 2.0;
        steps[2][w] = dz;
    } else {
        origin[w] = at;
    }
    (
        SampleGrid {
            origin,
            steps,
            dims: [px, px, layers.max(1)],
        },
        [
            cu - side / 2.0,
            cu + side / 2.0,
            cv - side / 2.0,
            cv + side / 2.0,
        ],
    )
}

fn title(d: &Design, what: &str) -> String {
    // A design without a unit gives its lengths as they are ("units" says nothing).
    let unit = if d.unit == "units" {
        String::new()
    } else {
        format!(" ({})", d.unit)
    };
    let values: Vec<String> = d
        .mechanism
        .params()
        .iter()
        .zip(&d.values)
        .map(|(p, v)| {
            let degree = if p.kind == crate::mechanism::ParamKind::Angle {
                "°"
            } else {
                ""
            };
            format!("{}={v}{degree}", p.symbol)
        })
        .collect();
    format!("{}: {}{unit} — {what}", d.name, values.join(" "))
}

/// Words of `text` on lines of at most `max` characters (a longer word on its own line).
fn wrap(text: &str, max: usize) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        if !line.is_empty() && line.chars().count() + 1 + word.chars().count() > max {
            lines.push(std::mem::take(&mut line));
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    lines.push(line);
    lines
}

/// A panel's pixels resized (nearest neighbour) to the plotting area it is drawn into.
fn resize(rgb: &[u8], px: u32, w: u32, h: u32) -> Vec<u8> {
    let mut out = Vec::with_capacity((w * h * 3) as usize);
    for y in 0..h {
        let sy = (u64::from(y) * u64::from(px) / u64::from(h.max(1))) as u32;
        for x in 0..w {
            let sx = (u64::from(x) * u64::from(px) / u64::from(w.max(1))) as u32;
            let o = ((sy * px + sx) * 3) as usize;
            out.extend_from_slice(&rgb[o..o + 3]);
        }
    }
    out
}

type DrawResult<T> = Result<T, Box<dyn std::error::Error>>;

fn warning() -> RGBColor {
    RGBColor(WARNING[0], WARNING[1], WARNING[2])
}

struct Panel {
    caption: String,
    rgb: Vec<u8>,
    range: [f64; 4],
    /// A region's outline in the panel's (u, v) coordinates.
    outline: Option<Vec<(f64, f64)>>,
    /// The legend of a warning outline (a requirement that does not hold: dashed, in WARNING).
    warn: Option<&'static str>,
}

/// A colour-bar tick: as many decimals as the tick needs, up to four, so that ticks 0.05 apart
/// read 0.45, 0.5, 0.55 (a fixed count from the bar's span alone once printed 0.5 for both 0.45
/// and 0.5).
pub fn tick_label(v: &f64) -> String {
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" {
        "0".into()
    } else {
        s.into()
    }
}

/// Draws panels in a grid with a colour bar (and a reason legend) on the right.
fn compose(
    panels: &[Panel],
    px: u32,
    axes: (usize, usize),
    design: &Design,
    what: &str,
    (color, range): (ColorMode, ColorRange),
) -> DrawResult<Vec<u8>> {
    ensure_font()?;
    let n = panels.len() as u32;
    let cols = (f64::from(n).sqrt().ceil() as u32).max(1);
    let rows = n.div_ceil(cols);
    let (panel_w, panel_h) = (px + 90, px + 80);
    let side_w = 200;
    let width = cols * panel_w + side_w;
    // The title shrinks to fit a narrow image (one panel) rather than being cut off, down to 9 px;
    // one longer than that (a requirement's margins) wraps onto lines of 13 px.
    let text = title(design, what);
    let fit = f64::from(width) / (text.chars().count() as f64 * 0.56);
    let title_lines = if fit >= 9.0 {
        vec![text]
    } else {
        wrap(&text, (f64::from(width) / (13.0 * 0.56)) as usize)
    };
    let title_h = if title_lines.len() == 1 {
        50
    } else {
        16 + 18 * title_lines.len() as u32
    };
    // Room for the colour bar (460 px) and under it a legend of up to five reasons and the
    // unreachable swatch; a single row of panels (the top view) gets a bar as tall as it is,
    // down to 240 px, rather than a blank lower half (seen when tried as a new user, --px 256).
    // The floor's hatch and a failing requirement's outline add legend entries.
    let floor_shown = range.floor > 0.0;
    let warns = panels.iter().find_map(|p| p.outline.as_ref().and(p.warn));
    let legend_h = 170 + 26 * (u32::from(floor_shown) + u32::from(warns.is_some()));
    let floor = if rows == 1 {
        title_h + 240 + legend_h
    } else {
        680
    };
    let height = (rows * panel_h + title_h).max(floor);
    let bar_h = (height - title_h - legend_h).min(460);
    let mut buf = vec![255u8; (width * height * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = if let [text] = &title_lines[..] {
            root.titled(text, ("sans-serif", fit.clamp(9.0, 20.0)))?
        } else {
            let (top, rest) = root.split_vertically(title_h);
            for (i, line) in title_lines.iter().enumerate() {
                top.draw_text(
                    line,
                    &("sans-serif", 13).into_font().color(&BLACK).pos(
                        plotters::style::text_anchor::Pos::new(
                            plotters::style::text_anchor::HPos::Center,
                            plotters::style::text_anchor::VPos::Top,
                        ),
                    ),
                    (width as i32 / 2, 8 + 18 * i as i32),
                )?;
            }
            rest
        };
        let (grid_area, side) = root.split_horizontally(cols * panel_w);
        // The panels keep their square plotting areas when the image is taller than they are
        // (the colour bar and legend need the height): circles stay circles.
        let grid_area = if grid_area.dim_in_pixel().1 > rows * panel_h {
            grid_area.split_vertically(rows * panel_h).0
        } else {
            grid_area
        };
        let cells = grid_area.split_evenly((rows as usize, cols as usize));
        // A design without a unit has lengths, not "units".
        let unit = if design.unit == "units" {
            "length"
        } else {
            design.unit.as_str()
        };
        // Labels grow with the panels, so that they stay legible on large images.
        let label = (f64::from(px) / 40.0).clamp(12.0, 28.0) as u32;
        for (cell, p) in cells.iter().zip(panels) {
            let [u0, u1, v0, v1] = p.range;
            let mut chart = ChartBuilder::on(cell)
                .caption(&p.caption, ("sans-serif", label + 4))
                .margin(8)
                .x_label_area_size(label * 3 + 4)
                .y_label_area_size(label * 5 + 4)
                .build_cartesian_2d(u0..u1, v0..v1)?;
            chart
                .configure_mesh()
                .disable_mesh()
                .x_desc(format!("{} ({unit})", AXIS_NAMES[axes.0]))
                .y_desc(format!("{} ({unit})", AXIS_NAMES[axes.1]))
                .x_labels(5)
                .y_labels(5)
                .label_style(("sans-serif", label))
                .draw()?;
            let (w, h) = chart.plotting_area().dim_in_pixel();
            let img = BitMapElement::with_owned_buffer((u0, v1), (w, h), resize(&p.rgb, px, w, h))
                .ok_or("panel buffer size")?;
            chart.draw_series(std::iter::once(img))?;
            match &p.outline {
                Some(line) if p.warn.is_some() => {
                    // A requirement that does not hold: dashes in the warning colour on white.
                    chart.draw_series(std::iter::once(PathElement::new(
                        line.clone(),
                        WHITE.stroke_width(5),
                    )))?;
                    chart.draw_series(std::iter::once(
                        plotters::element::DashedPathElement::new(
                            line.clone(),
                            12,
                            6,
                            warning().stroke_width(3),
                        ),
                    ))?;
                }
                Some(line) => {
                    // White under black, so that the outline shows on every colour of the map.
                    chart.draw_series(std::iter::once(PathElement::new(
                        line.clone(),
                        WHITE.stroke_width(4),
                    )))?;
                    chart.draw_series(std::iter::once(PathElement::new(
                        line.clone(),
                        BLACK.stroke_width(2),
                    )))?;
                }
                None => {}
            }
        }
        // Colour bar: 1/κ from the range's low end (bottom) to its high end (top), stated in
        // its caption; the margins leave room for the end ticks' labels.
        let (bar_lo, bar_hi) = (f64::from(range.lo), f64::from(range.hi));
        let (bar_area, legend_area) = side.split_vertically(bar_h);
        // With a floor, room on the left of the bar for its "k" mark (the bar as wide as without).
        let (margin_left, margin_right) = if floor_shown { (40, 46) } else { (16, 70) };
        let mut bar = ChartBuilder::on(&bar_area)
            .margin_top(24)
            .margin_right(margin_right)
            .margin_left(margin_left)
            .margin_bottom(16)
            .right_y_label_area_size(60)
            .caption(
                format!("1/κ, {bar_lo:.3} .. {bar_hi:.3}"),
                ("sans-serif", 15),
            )
            .build_cartesian_2d(0.0..1.0, bar_lo..bar_hi)?;
        bar.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_labels(6)
            .y_label_formatter(&tick_label)
            .label_style(("sans-serif", 12))
            .draw()?;
        let steps = 200;
        bar.draw_series((0..steps).map(|i| {
            let f = |k: i32| bar_lo + (bar_hi - bar_lo) * f64::from(k) / f64::from(steps);
            let c = viridis((f64::from(i) + 0.5) / f64::from(steps));
            Rectangle::new(
                [(0.0, f(i)), (1.0, f(i + 1))],
                RGBColor(c[0], c[1], c[2]).filled(),
            )
        }))?;
        let floor = f64::from(range.floor);
        if floor_shown && floor > bar_lo {
            // The part of the bar below the floor, hatched as the image draws those points, and
            // a line at k with its mark on the left.
            let top = floor.min(bar_hi);
            let (x0, y0) = bar.backend_coord(&(0.0, top));
            let (x1, y1) = bar.backend_coord(&(1.0, bar_lo));
            let (w, h) = ((x1 - x0).max(1) as u32, (y1 - y0).max(1) as u32);
            let mut rgb = Vec::with_capacity((w * h * 3) as usize);
            for y in 0..h {
                for x in 0..w {
                    rgb.extend_from_slice(&hatch(x, y));
                }
            }
            let img = BitMapElement::with_owned_buffer((0.0, top), (w, h), rgb)
                .ok_or("colour bar buffer size")?;
            bar.draw_series(std::iter::once(img))?;
            if floor <= bar_hi {
                bar.draw_series(std::iter::once(PathElement::new(
                    vec![(0.0, floor), (1.0, floor)],
                    BLACK.stroke_width(2),
                )))?;
                let (bx, by) = bar_area.get_base_pixel();
                let (_, yk) = bar.backend_coord(&(0.0, floor));
                bar_area.draw(&Text::new(
                    "k ▸",
                    (x0 - bx - 22, yk - by - 8),
                    ("sans-serif", 14),
                ))?;
            }
        }
        // Legend of what unreachable points look like (and, with a floor, the points below it).
        let mut entries: Vec<(String, [u8; 3])> = match color {
            ColorMode::Dexterity => vec![("unreachable".into(), NEUTRAL)],
            ColorMode::Reason => design
                .mechanism
                .reasons()
                .iter()
                .map(|r| (r.label.to_string(), r.colour))
                .collect(),
        };
        if floor_shown {
            entries.push((
                format!("1/κ < k = {}", tick_label(&floor)),
                BELOW_FLOOR_GROUND,
            ));
        }
        if let Some(label) = warns {
            entries.push((label.into(), WARNING));
        }
        for (i, (label, c)) in entries.iter().enumerate() {
            let y = 10 + 26 * i as i32;
            if floor_shown && i == entries.len() - 1 - usize::from(warns.is_some()) {
                // The hatch swatch, with a contour edge as in the image.
                let swatch: Vec<u8> = (0..18u32)
                    .flat_map(|y| {
                        (0..18u32)
                            .flat_map(move |x| if x < 2 { FLOOR_CONTOUR } else { hatch(x, y) })
                    })
                    .collect();
                legend_area.draw(
                    &BitMapElement::with_owned_buffer((12, y), (18, 18), swatch)
                        .ok_or("swatch buffer size")?,
                )?;
            } else {
                legend_area.draw(&Rectangle::new(
                    [(12, y), (30, y + 18)],
                    RGBColor(c[0], c[1], c[2]).filled(),
                ))?;
            }
            legend_area.draw(&Rectangle::new([(12, y), (30, y + 18)], BLACK))?;
            legend_area.draw(&Text::new(label.as_str(), (38, y + 2), ("sans-serif", 14)))?;
        }
        root.present()?;
    }
    encode_png(width, height, buf)
}

/// What `render` made: the pictures and, with a requirement, its answer and margins (which the
/// CLI prints as `eval` does).
#[derive(Debug, Clone)]
pub struct Rendered {
    pub paths: Vec<PathBuf>,
    /// Each picture's title, in the order of `paths`.
    pub titles: Vec<String>,
    pub required: Option<RequiredFit>,
}

/// Writes `slices_<axis>.png` and `top.png` into `opts.out`; returns their paths and the
/// requirement's answer.
pub fn render(
    backend: &Backend,
    design: &Design,
    opts: &RenderOptions,
) -> Result<Rendered, RenderError> {
    let m = Mechanism::new(design);
    if !m.defined() {
        let why = design.mechanism.unassembled_reason();
        return Err(RenderError::Empty(format!(
            "{}: {why}, so the workspace is empty and there is nothing to render",
            design.name
        )));
    }
    let (extent, inv_cond) = feasible_extent(backend, &m)?.ok_or_else(|| {
        RenderError::Empty(format!(
            "{}: the workspace is empty (the res-64 pass that lays out the pictures, whatever --res, found no feasible voxel in its box, nor around its home pose); nothing to render",
            design.name
        ))
    })?;
    std::fs::create_dir_all(&opts.out)
        .map_err(|e| RenderError::Draw(format!("{}: {e}", opts.out.display())))?;
    let _lock = FolderLock::acquire(&opts.out)?;
    let slices_path = opts
        .out
        .join(format!("slices_{}.png", AXIS_NAMES[opts.axis.index()]));
    let top_path = opts.out.join("top.png");
    let draw_err = |e: Box<dyn std::error::Error>| RenderError::Draw(e.to_string());

    // The top view: `auto` is the worst 1/κ over z with a requirement or a floor (the weak spots
    // show), else the best (today's picture).
    let floor = opts.regions.min_inv_cond;
    let judged = opts.regions.require.is_some() || floor > 0.0;
    let mut top_mode = match opts.top {
        TopView::Auto if judged => TopView::Worst,
        TopView::Auto => TopView::Best,
        t => t,
    };

    // The region to outline, from a full evaluation at opts.res.
    let wants_region = opts.outline != Outline::None
        || matches!(top_mode, TopView::Build | TopView::Worst)
        || opts.regions.require.is_some();
    let centre_z = 0.5 * (extent.min[2] + extent.max[2]);
    let (drawn, regions) = if wants_region {
        // With a requirement the usable regions are found at its height: the widest of them is
        // where a requirement that does not fit is drawn (the placement it would have). Its own
        // answer does not depend on that.
        let spec = match opts.regions.require {
            Some(q) => RegionSpec {
                fix: Some(Fix::Height(q.height)),
                ..opts.regions
            },
            None => opts.regions,
        };
        let metrics =
            crate::evaluate::evaluate(backend, std::slice::from_ref(design), opts.res, &[], &spec)?;
        let regions = metrics[0].regions;
        let widest = match spec.require.map(|q| q.shape) {
            Some(Shape::Box) => regions.cuboid,
            _ => regions.cylinder,
        };
        let outline = match (opts.outline, top_mode) {
            (Outline::None, TopView::Build) => Outline::Cylinder,
            (o, _) => o,
        };
        (
            region_to_draw(&regions, outline, &widest, centre_z),
            Some(regions),
        )
    } else {
        (None, None)
    };
    let required = regions.and_then(|r| r.required);
    // The z range of the worst-over-z view: the required region's (as drawn, at its best z),
    // else the usable cylinder's (under the floor).
    let worst_z = match (&drawn, &regions) {
        (Some(d), _) if d.answer.is_some() => Some((d.z_lo, d.z_hi, "the required region's z")),
        (_, Some(r)) if r.cylinder.voxels > 0 => {
            Some((r.cylinder.z_lo, r.cylinder.z_hi, "the usable cylinder's z"))
        }
        _ => None,
    };
    let mut auto_fallback = false;
    if top_mode == TopView::Worst && worst_z.is_none() {
        if opts.top == TopView::Auto {
            top_mode = TopView::Best;
            auto_fallback = true;
        } else {
            return Err(RenderError::Empty(format!(
                "{}: no required region and no usable cylinder at res {}, so there is no z range for the worst-over-z view (--top best draws the best over all z)",
                design.name, opts.res
            )));
        }
    }
    if top_mode == TopView::Build && drawn.is_none() {
        return Err(RenderError::Empty(format!(
            "{}: no usable (or required) region at res {}, so there is no build view to draw",
            design.name, opts.res
        )));
    }
    let region_note = |d: &Drawn| {
        let mut note = format!(
            "{} {} {} {}",
            d.label,
            d.shape.key(),
            d.shape.width_name(),
            crate::regions::length_text(d.width, &design.unit)
        );
        if let (true, Some(f)) = (d.warns(), &required) {
            let verdict = match f.answer {
                Answer::Undecided => "undecided",
                _ => "does not hold",
            };
            note.push_str(&format!(
                " {verdict} ({}), drawn at its best z",
                f.margins_text(&design.unit)
            ));
        }
        note
    };
    let floor_note = if floor > 0.0 {
        format!("; 1/κ < {} hatched", tick_label(&floor))
    } else {
        String::new()
    };

    // The colour bar spans the workspace's 1/κ (from the coarse field, padded) unless fixed; the
    // feasible points below the floor are drawn apart from it.
    let colours = opts
        .range
        .unwrap_or_else(|| ColorRange::around(inv_cond[0], inv_cond[1]))
        .with_floor(floor);
    let w = opts.axis.index();
    let (lo, hi) = (extent.min[w], extent.max[w]);
    let mut panels = Vec::new();
    for s in 0..opts.slices {
        let at = lo + (f64::from(s) + 0.5) / f64::from(opts.slices) * (hi - lo);
        let (grid, range) = panel_grid(&extent, opts.axis, at, opts.px, 1);
        panels.push(Panel {
            caption: format!("{} = {at:.4}", AXIS_NAMES[w]),
            rgb: backend.render(&m, &grid, Through::Slice, opts.color, colours)?,
            range,
            outline: drawn.and_then(|d| d.section(opts.axis, at)),
            warn: drawn.and_then(|d| d.warning()),
        });
    }
    let mut what = match opts.color {
        ColorMode::Dexterity => format!("{} sections, 1/κ", AXIS_NAMES[w]),
        ColorMode::Reason => format!("{} sections, 1/κ and failing constraint", AXIS_NAMES[w]),
    };
    what.push_str(&floor_note);
    if let Some(d) = &drawn {
        what.push_str(&format!("; outline: {}", region_note(d)));
    }
    let slices = compose(
        &panels,
        opts.px,
        opts.axis.panel_axes(),
        design,
        &what,
        (opts.color, colours),
    )
    .map_err(draw_err)?;

    // A top-view lattice through [z_lo, z_hi], sampled at its ends and evenly between.
    let through = |z_lo: f64, z_hi: f64| {
        let mut z_extent = extent;
        z_extent.min[2] = z_lo;
        z_extent.max[2] = z_hi;
        let (mut grid, range) = panel_grid(&z_extent, Axis::Z, 0.0, opts.px, opts.top_layers);
        let layers = opts.top_layers.max(2);
        grid.dims[2] = layers;
        grid.origin[2] = z_lo;
        grid.steps[2][2] = (z_hi - z_lo) / f64::from(layers - 1);
        (grid, range)
    };
    let outline_note = |what: String| match &drawn {
        Some(d) => format!("{what}; outline: {}", region_note(d)),
        None => what,
    };
    // The worst 1/κ over a z range at each (x, y) (grey where some z of it is unreachable): the
    // build view and the worst-over-z view, which differ in where the range comes from.
    let worst_over = |z_lo: f64, z_hi: f64, caption: String| -> Result<Panel, RenderError> {
        let (grid, range) = through(z_lo, z_hi);
        Ok(Panel {
            caption,
            rgb: backend.render(
                &m,
                &grid,
                Through::AllFeasible,
                ColorMode::Dexterity,
                colours,
            )?,
            range,
            outline: drawn.map(|d| d.footprint()),
            warn: drawn.and_then(|d| d.warning()),
        })
    };
    let (top, top_what) = match (top_mode, drawn, worst_z) {
        (TopView::Build, Some(d), _) => (
            worst_over(
                d.z_lo,
                d.z_hi,
                format!("all z in [{:.4}, {:.4}]: worst 1/κ", d.z_lo, d.z_hi),
            )?,
            outline_note(format!("build view{floor_note}")),
        ),
        (TopView::Worst, _, Some((z_lo, z_hi, whose))) => (
            worst_over(
                z_lo,
                z_hi,
                format!("worst 1/κ over z ∈ [{z_lo:.4}, {z_hi:.4}]"),
            )?,
            outline_note(format!(
                "top view, worst 1/κ over {whose} range{floor_note}"
            )),
        ),
        _ => {
            let (grid, range) = panel_grid(&extent, Axis::Z, 0.0, opts.px, opts.top_layers);
            let fallback = if auto_fallback {
                " (no region to take a z range from for the worst)"
            } else {
                ""
            };
            (
                Panel {
                    caption: format!(
                        "best 1/κ over z ∈ [{:.3}, {:.3}]",
                        extent.min[2], extent.max[2]
                    ),
                    rgb: backend.render(&m, &grid, Through::Best, ColorMode::Dexterity, colours)?,
                    range,
                    outline: drawn.map(|d| d.footprint()),
                    warn: drawn.and_then(|d| d.warning()),
                },
                outline_note(if judged {
                    format!("top view, best 1/κ over all z{fallback}{floor_note}")
                } else {
                    "top view".to_string()
                }),
            )
        }
    };
    let top = compose(
        std::slice::from_ref(&top),
        opts.px,
        Axis::Z.panel_axes(),
        design,
        &top_what,
        (ColorMode::Dexterity, colours),
    )
    .map_err(draw_err)?;
    // Both pictures or neither (seen: a full disk left slices_z.png without top.png).
    write_all_atomic(&[(slices_path.clone(), slices), (top_path.clone(), top)])
        .map_err(|e| RenderError::Draw(e.to_string()))?;
    Ok(Rendered {
        paths: vec![slices_path, top_path],
        titles: vec![title(design, &what), title(design, &top_what)],
        required,
    })
}
