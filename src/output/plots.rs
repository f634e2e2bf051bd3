//! Sweep plots (plotters, PNG or SVG): GDI against SUR with the Pareto front, the w_d optima and
//! their error bars, and the best GDI, best SUR and largest volume against α.

use super::font::ensure_font;
use super::io::{save_png, save_svg};
use crate::sweep::results::{candidate, for_each_row};
use crate::sweep::summary::Summary;
use plotters::prelude::*;
use std::path::{Path, PathBuf};

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// The file format of the sweep plots.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    clap::ValueEnum,
    serde::Serialize,
    serde::Deserialize,
)]
#[serde(rename_all = "lowercase")]
pub enum PlotFormat {
    /// PNG images.
    #[default]
    Png,
    /// SVG drawings (vector, for papers).
    Svg,
    /// Both.
    Both,
}

/// The stems of the plots a sweep writes ([`sweep_plots`]).
pub const PLOT_STEMS: [&str; 2] = ["gdi_vs_sur", "best_vs_alpha"];

impl PlotFormat {
    /// The file names of the sweep's plots in this format.
    pub fn files(self) -> Vec<String> {
        let extensions: &[&str] = match self {
            PlotFormat::Png => &["png"],
            PlotFormat::Svg => &["svg"],
            PlotFormat::Both => &["png", "svg"],
        };
        PLOT_STEMS
            .iter()
            .flat_map(|stem| extensions.iter().map(move |e| format!("{stem}.{e}")))
            .collect()
    }
}

/// Draws one plot of `size` pixels into `stem`.png and/or `stem`.svg (each written through a
/// temporary name); returns the paths written.
macro_rules! draw_plot {
    ($stem:expr, $size:expr, $format:expr, |$root:ident| $body:expr) => {{
        let (w, h): (u32, u32) = $size;
        let mut written = Vec::new();
        if $format != PlotFormat::Svg {
            let mut buf = vec![255u8; (w * h * 3) as usize];
            {
                let $root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
                $body?;
                $root.present()?;
            }
            let path = $stem.with_extension("png");
            save_png(&path, w, h, buf)?;
            written.push(path);
        }
        if $format != PlotFormat::Png {
            let mut text = String::new();
            {
                let $root = SVGBackend::with_string(&mut text, (w, h)).into_drawing_area();
                $body?;
                $root.present()?;
            }
            let path = $stem.with_extension("svg");
            save_svg(&path, &text)?;
            written.push(path);
        }
        PlotResult::Ok(written)
    }};
}

/// Writes `gdi_vs_sur` and `best_vs_alpha` (PNG, SVG or both) into `out`; returns their paths.
pub fn sweep_plots(
    results: &Path,
    summary: &Summary,
    out: &Path,
    format: PlotFormat,
) -> PlotResult<Vec<PathBuf>> {
    ensure_font()?;
    let mut paths = draw_plot!(out.join(PLOT_STEMS[0]), (1000, 760), format, |root| {
        gdi_vs_sur(&root, results, summary)
    })?;
    paths.extend(draw_plot!(
        out.join(PLOT_STEMS[1]),
        (900, 1100),
        format,
        |root| { best_vs_alpha(&root, summary) }
    )?);
    Ok(paths)
}

/// The weights of the optima at places `won` in the summary's list, neighbours in the list
/// written as one run ("0–0.5, 0.7"), so that the key stays short for many weights.
fn weight_runs(summary: &Summary, won: &[usize]) -> String {
    let key = |n: usize| crate::metrics::weight_key(summary.optima[n].wd);
    let mut runs: Vec<String> = Vec::new();
    let mut start = 0;
    for i in 0..won.len() {
        if i + 1 == won.len() || won[i + 1] != won[i] + 1 {
            runs.push(if i > start {
                format!("{}–{}", key(won[start]), key(won[i]))
            } else {
                key(won[i])
            });
            start = i + 1;
        }
    }
    runs.join(", ")
}

/// Letters that tag the distinct optima on the plot, keyed in a box beside the legend.
const TAGS: &str = "ABCDEFGHIJKLMNOPQRSTUVWXYZ";

fn gdi_vs_sur<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    results: &Path,
    summary: &Summary,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    let (w, h) = root.dim_in_pixel();
    root.fill(&WHITE)?;
    let max_sur = summary
        .pareto_front
        .iter()
        .map(|c| c.sur())
        .fold(0.0, f64::max)
        .max(1e-6)
        * 1.08;
    let max_gdi = summary
        .pareto_front
        .iter()
        .map(|c| c.gdi())
        .fold(0.0, f64::max)
        .max(1e-6)
        * 1.08;
    let mut chart = ChartBuilder::on(root)
        .caption(
            format!(
                "GDI against SUR: {} designs at res {}",
                summary.designs, summary.resolution
            ),
            ("sans-serif", 24),
        )
        .margin(16)
        .x_label_area_size(50)
        .y_label_area_size(70)
        .build_cartesian_2d(0.0..max_sur, 0.0..max_gdi)?;
    chart
        .configure_mesh()
        .x_desc("SUR = V / V*  (dimensionless)")
        .y_desc("GDI = mean 1/κ  (dimensionless)")
        .label_style(("sans-serif", 15))
        .draw()?;
    // Every design with a workspace (16 bytes each: the one part of a sweep held in memory).
    let mut points = Vec::new();
    for_each_row(results, |hd, r| {
        if let Some(c) = candidate(hd, r).filter(|c| c.volume() > 0.0) {
            points.push((c.sur(), c.gdi()));
        }
    })?;
    let grey = RGBColor(150, 150, 150);
    chart
        .draw_series(points.into_iter().map(|p| Circle::new(p, 2, grey.filled())))?
        .label("design")
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, grey.filled()));
    let front: Vec<(f64, f64)> = summary
        .pareto_front
        .iter()
        .map(|c| (c.sur(), c.gdi()))
        .collect();
    chart
        .draw_series(LineSeries::new(front.clone(), RED.stroke_width(2)))?
        .label("Pareto front")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
    chart.draw_series(front.iter().map(|p| Circle::new(*p, 4, RED.filled())))?;
    // Error bars (± the estimates of `sur_err` and `gdi_err`) on the front and the optima,
    // where they are long enough to see (over 2 pixels).
    let (px_x, px_y) = (max_sur / f64::from(w), max_gdi / f64::from(h));
    let dark = RGBColor(90, 20, 20);
    for c in summary
        .pareto_front
        .iter()
        .chain(summary.optima.iter().map(|o| &o.design))
    {
        let (x, y, ex, ey) = (c.sur(), c.gdi(), c.get("sur_err"), c.get("gdi_err"));
        if ex > 2.0 * px_x {
            chart.draw_series(std::iter::once(ErrorBar::new_horizontal(
                y,
                x - ex,
                x,
                x + ex,
                dark.stroke_width(1),
                6,
            )))?;
        }
        if ey > 2.0 * px_y {
            chart.draw_series(std::iter::once(ErrorBar::new_vertical(
                x,
                y - ey,
                y,
                y + ey,
                dark.stroke_width(1),
                6,
            )))?;
        }
    }
    chart
        .draw_series(
            summary
                .optima
                .iter()
                .map(|o| TriangleMarker::new((o.design.sur(), o.design.gdi()), 9, BLUE.filled())),
        )?
        .label("best for w_d (tag: see the key)")
        .legend(|(x, y)| TriangleMarker::new((x + 10, y), 7, BLUE.filled()));
    // Each distinct optimum gets a letter beside its marker (below it when it sits in the upper
    // half, where the front runs above), and the key lists the weights it wins: labels never
    // collide with each other or run along the front.
    // (design, the optima it wins by their place in the list, its point)
    let mut tagged: Vec<(u64, Vec<usize>, (f64, f64))> = Vec::new();
    for (n, o) in summary.optima.iter().enumerate() {
        match tagged.iter_mut().find(|l| l.0 == o.design.index) {
            Some(l) => l.1.push(n),
            None => tagged.push((o.design.index, vec![n], (o.design.sur(), o.design.gdi()))),
        }
    }
    // Each tag goes to the first spot around its marker that covers no optimum's marker and no
    // tag placed before it.
    let markers: Vec<(i32, i32)> = tagged.iter().map(|t| chart.backend_coord(&t.2)).collect();
    let mut placed: Vec<(i32, i32)> = Vec::new();
    let free = |x: i32, y: i32, placed: &[(i32, i32)]| {
        let clear = |(a, b): (i32, i32), r: i32| (x + 6 - a).abs() > r || (y + 8 - b).abs() > r;
        markers.iter().all(|&m| clear(m, 14))
            && placed.iter().all(|&(a, b)| clear((a + 6, b + 8), 16))
    };
    for (&(mx, my), tag) in markers.iter().zip(TAGS.chars()) {
        let spots = [
            (8, -22),
            (8, 6),
            (-22, -22),
            (-22, 6),
            (8, -40),
            (-22, -40),
            (26, -8),
            (-40, -8),
        ];
        let (dx, dy) = spots
            .iter()
            .copied()
            .find(|&(dx, dy)| free(mx + dx, my + dy, &placed))
            .unwrap_or(spots[0]);
        placed.push((mx + dx, my + dy));
        root.draw(&Text::new(
            tag.to_string(),
            (mx + dx, my + dy),
            ("sans-serif", 16).into_font().color(&BLUE),
        ))?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    // The key, under the legend.
    let lines: Vec<String> = tagged
        .iter()
        .zip(TAGS.chars())
        .map(|((index, won, _), tag)| format!("{tag}: d{index}, w_d {}", weight_runs(summary, won)))
        .collect();
    let x = w as i32 - 300;
    let y0 = 130;
    root.draw(&Rectangle::new(
        [
            (x - 8, y0 - 6),
            (w as i32 - 24, y0 + 20 * lines.len() as i32 + 2),
        ],
        ShapeStyle::from(&WHITE.mix(0.85)).filled(),
    ))?;
    for (i, line) in lines.iter().enumerate() {
        root.draw(&Text::new(
            line.as_str(),
            (x, y0 + 20 * i as i32),
            ("sans-serif", 14).into_font().color(&BLUE),
        ))?;
    }
    Ok(())
}

fn best_vs_alpha<DB: DrawingBackend>(
    root: &DrawingArea<DB, plotters::coord::Shift>,
    summary: &Summary,
) -> PlotResult<()>
where
    DB::ErrorType: 'static,
{
    root.fill(&WHITE)?;
    let kind = summary.mechanism;
    let (_, x_label) = kind.group_column();
    let what = kind.spec().group_phrase;
    let cube = format!("V/{}³", kind.reference_symbol());
    let cube_axis = format!("V / {}³ (dimensionless)", kind.reference_symbol());
    let largest = format!("largest {cube}");
    let root = root.titled(
        &format!(
            "Best indices against {what} ({} designs; bars: ± the error estimates)",
            summary.designs
        ),
        ("sans-serif", 22),
    )?;
    let panels = root.split_evenly((3, 1));
    let alphas: Vec<f64> = summary.by_alpha.iter().map(|a| a.alpha_deg).collect();
    let lo = alphas.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = alphas.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
    let (lo, hi) = if alphas.is_empty() {
        (0.0, 105.0)
    } else if hi > lo {
        // Half a step of room either side, so that the end points are not on the frame.
        let pad = (hi - lo) / (2.0 * (alphas.len() - 1).max(1) as f64);
        (lo - pad, hi + pad)
    } else {
        (lo - 1.0, hi + 1.0)
    };
    // Ticks at the α values swept (whole degrees, few enough to read), not at round numbers.
    let ticks: Vec<i32> = if alphas.len() <= 16 && alphas.iter().all(|a| a.fract() == 0.0) {
        alphas.iter().map(|&a| a as i32).collect()
    } else {
        Vec::new()
    };
    // (caption, axis title, colour, points) of each panel; the caption names the series, so no
    // legend box covers a point.
    type Panel<'a> = (&'a str, &'a str, RGBColor, Vec<(f64, f64)>, Vec<f64>);
    let series: [Panel; 3] = [
        (
            "best GDI",
            "GDI (dimensionless)",
            RGBColor(31, 119, 180),
            summary
                .by_alpha
                .iter()
                .map(|a| (a.alpha_deg, a.best_gdi))
                .collect(),
            summary.by_alpha.iter().map(|a| a.best_gdi_err).collect(),
        ),
        (
            "best SUR",
            "SUR (dimensionless)",
            RGBColor(214, 39, 40),
            summary
                .by_alpha
                .iter()
                .map(|a| (a.alpha_deg, a.best_sur))
                .collect(),
            summary.by_alpha.iter().map(|a| a.best_sur_err).collect(),
        ),
        (
            largest.as_str(),
            cube_axis.as_str(),
            RGBColor(44, 160, 44),
            summary
                .by_alpha
                .iter()
                .map(|a| (a.alpha_deg, a.max_volume_per_stroke3))
                .collect(),
            summary
                .by_alpha
                .iter()
                .map(|a| a.max_volume_per_stroke3_err)
                .collect(),
        ),
    ];
    for (panel, (name, unit, color, pts, errs)) in panels.iter().zip(series) {
        let top = pts
            .iter()
            .zip(&errs)
            .map(|(p, e)| p.1 + e)
            .fold(0.0, f64::max)
            .max(1e-6)
            * 1.1;
        // The same panel over either x coordinate: α in degrees (f64), or whole degrees (i32)
        // with a tick at each value swept.
        macro_rules! panel {
            ($x:expr, $pts:expr) => {{
                let mut chart = ChartBuilder::on(panel)
                    .caption(name, ("sans-serif", 17).into_font().color(&color))
                    .margin(14)
                    .x_label_area_size(44)
                    .y_label_area_size(70)
                    .build_cartesian_2d($x, 0.0..top)?;
                chart
                    .configure_mesh()
                    .x_desc(x_label)
                    .y_desc(unit)
                    .label_style(("sans-serif", 14))
                    .draw()?;
                let pts = $pts;
                chart.draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?;
                chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))?;
                // Each best value's error bar (± that design's estimate).
                chart.draw_series(pts.iter().zip(&errs).map(|(p, e)| {
                    ErrorBar::new_vertical(p.0, p.1 - e, p.1, p.1 + e, color.stroke_width(1), 8)
                }))?;
            }};
        }
        if ticks.is_empty() {
            panel!(lo..hi, pts);
        } else {
            let (ilo, ihi) = (lo.floor() as i32, hi.ceil() as i32);
            panel!(
                (ilo..ihi).with_key_points(ticks.clone()),
                pts.iter().map(|&(a, v)| (a as i32, v)).collect::<Vec<_>>()
            );
        }
    }
    Ok(())
}
