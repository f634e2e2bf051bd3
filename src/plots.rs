//! Sweep plots (plotters, PNG): GDI against SUR with the Pareto front and the w_d optima, and the
//! best GDI, best SUR and largest volume against α.

use crate::sweep::summary::Summary;
use crate::sweep::{candidate, for_each_row, write_atomic};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// DejaVu Sans, shipped in `assets/fonts/` (its licence is beside it), so that labels never
/// depend on what fonts a machine has. `DEXMAP_FONT` may name another TTF file.
const FONT: &[u8] = include_bytes!("../assets/fonts/DejaVuSans.ttf");

/// Registers the label font once; an error names the file when `DEXMAP_FONT` is unusable.
pub fn ensure_font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes: &'static [u8] = match std::env::var("DEXMAP_FONT") {
            Ok(path) => {
                let data = std::fs::read(&path)
                    .map_err(|e| format!("DEXMAP_FONT={path}: cannot read the font: {e}"))?;
                Box::leak(data.into_boxed_slice())
            }
            Err(_) => FONT,
        };
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| "the label font is not a valid TrueType font (DEXMAP_FONT)".to_string())
    })
    .clone()
}

type PlotResult<T> = Result<T, Box<dyn std::error::Error>>;

/// Encodes an RGB buffer as PNG through a temporary name.
pub fn save_png(path: &Path, width: u32, height: u32, rgb: Vec<u8>) -> PlotResult<()> {
    let img = image::RgbImage::from_raw(width, height, rgb).ok_or("image buffer size")?;
    let mut bytes = std::io::Cursor::new(Vec::new());
    img.write_to(&mut bytes, image::ImageFormat::Png)?;
    write_atomic(path, bytes.get_ref())?;
    Ok(())
}

/// Writes `gdi_vs_sur.png` and `best_vs_alpha.png` into `out`; returns their paths.
pub fn sweep_plots(results: &Path, summary: &Summary, out: &Path) -> PlotResult<Vec<PathBuf>> {
    ensure_font()?;
    let a = out.join("gdi_vs_sur.png");
    gdi_vs_sur(results, summary, &a)?;
    let b = out.join("best_vs_alpha.png");
    best_vs_alpha(summary, &b)?;
    Ok(vec![a, b])
}

fn gdi_vs_sur(results: &Path, summary: &Summary, path: &Path) -> PlotResult<()> {
    let (w, h) = (1000u32, 760u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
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
        let mut chart = ChartBuilder::on(&root)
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
        let bars = summary
            .pareto_front
            .iter()
            .chain(summary.optima.iter().map(|o| &o.design));
        let dark = RGBColor(90, 20, 20);
        for c in bars {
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
                summary.optima.iter().map(|o| {
                    TriangleMarker::new((o.design.sur(), o.design.gdi()), 9, BLUE.filled())
                }),
            )?
            .label("best for w_d (label: w_d)")
            .legend(|(x, y)| TriangleMarker::new((x + 10, y), 7, BLUE.filled()));
        // Label each distinct optimum with the weights it wins.
        let mut labelled: Vec<(u64, Vec<String>, (f64, f64))> = Vec::new();
        for o in &summary.optima {
            let key = crate::metrics::weight_key(o.wd);
            match labelled.iter_mut().find(|l| l.0 == o.design.index) {
                Some(l) => l.1.push(key),
                None => {
                    labelled.push((o.design.index, vec![key], (o.design.sur(), o.design.gdi())))
                }
            }
        }
        // Labels in the right third of the plot end at their point instead of starting there, so
        // that they stay inside the frame.
        chart.draw_series(labelled.iter().map(|(_, ws, p)| {
            let right = p.0 > max_sur * 0.66;
            let anchor = if right { HPos::Right } else { HPos::Left };
            let text = if right {
                format!("w_d={} ", ws.join(","))
            } else {
                format!(" w_d={}", ws.join(","))
            };
            let style = ("sans-serif", 14)
                .into_font()
                .color(&BLUE)
                .pos(Pos::new(anchor, VPos::Bottom));
            Text::new(text, *p, style)
        }))?;
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 15))
            .draw()?;
        root.present()?;
    }
    save_png(path, w, h, buf)
}

fn best_vs_alpha(summary: &Summary, path: &Path) -> PlotResult<()> {
    let (w, h) = (900u32, 1100u32);
    let mut buf = vec![255u8; (w * h * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE)?;
        let root = root.titled(
            &format!(
                "Best indices against the actuator layout angle α ({} designs)",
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
            (lo, hi)
        } else {
            (lo - 1.0, hi + 1.0)
        };
        // (legend, axis title, colour, points) of each panel.
        type Panel<'a> = (&'a str, &'a str, RGBColor, Vec<(f64, f64)>);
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
            ),
            (
                "largest V/Δd³",
                "V / Δd³ (dimensionless)",
                RGBColor(44, 160, 44),
                summary
                    .by_alpha
                    .iter()
                    .map(|a| (a.alpha_deg, a.max_volume_per_stroke3))
                    .collect(),
            ),
        ];
        for (panel, (name, unit, color, pts)) in panels.iter().zip(series) {
            let top = pts.iter().map(|p| p.1).fold(0.0, f64::max).max(1e-6) * 1.1;
            let mut chart = ChartBuilder::on(panel)
                .margin(14)
                .x_label_area_size(44)
                .y_label_area_size(70)
                .build_cartesian_2d(lo..hi, 0.0..top)?;
            chart
                .configure_mesh()
                .x_desc("α (degrees)")
                .y_desc(unit)
                .label_style(("sans-serif", 14))
                .draw()?;
            chart
                .draw_series(LineSeries::new(pts.clone(), color.stroke_width(2)))?
                .label(name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                });
            chart.draw_series(pts.iter().map(|p| Circle::new(*p, 4, color.filled())))?;
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperRight)
                .background_style(WHITE.mix(0.85))
                .border_style(BLACK)
                .label_font(("sans-serif", 15))
                .draw()?;
        }
        root.present()?;
    }
    save_png(path, w, h, buf)
}
