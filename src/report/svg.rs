//! The report as an SVG picture (plotters): the tracking error of each axis over time before
//! and after reshaping (the paper's Fig. 15/16), and the programmed path against the command
//! around the largest deviation (Fig. 11-14).

use plotters::prelude::*;

use super::{CornerView, Report, Series};

const PANEL_W: u32 = 560;
const PANEL_H: u32 = 300;
const FONT: &str = "sans-serif";

/// Renders the report; a drawing error yields an SVG holding its message.
pub fn svg(report: &Report) -> String {
    let rows = report.series.len() as u32 + u32::from(report.corner.is_some());
    let mut out = String::new();
    let result = draw(&mut out, report, rows.max(1));
    match result {
        Ok(()) => out,
        Err(e) => {
            format!("<svg xmlns=\"http://www.w3.org/2000/svg\"><text x=\"10\" y=\"20\">report: {e}</text></svg>\n")
        }
    }
}

type DrawResult = Result<(), Box<dyn std::error::Error>>;

fn draw(out: &mut String, report: &Report, rows: u32) -> DrawResult {
    let root = SVGBackend::with_string(out, (2 * PANEL_W, rows * PANEL_H + 40)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "gcode-reshape report: machine {}, {} section(s), cycle time {:.3} s",
        report.machine, report.sections, report.cycle_time_s
    );
    let (top, body) = root.split_vertically(40);
    top.draw_text(&title, &(FONT, 20).into_font().color(&BLACK), (12, 10))?;
    let panels = body.split_evenly((rows as usize, 2));
    for (i, s) in report.series.iter().enumerate() {
        if report.reshaped {
            error_panel(&panels[2 * i], s, true)?;
            error_panel(&panels[2 * i + 1], s, false)?;
        } else {
            // Nothing to compare: the tracking error of the planned trajectory alone.
            let (left, _) = body.split_evenly((rows as usize, 1))[i].split_horizontally(2 * PANEL_W);
            error_panel(&left, s, true)?;
        }
    }
    if let Some(c) = &report.corner {
        let row = report.series.len();
        corner_panel(&panels[2 * row], c, false)?;
        corner_panel(&panels[2 * row + 1], c, true)?;
    }
    root.present()?;
    Ok(())
}

fn symmetric_range(values: &[f64]) -> f64 {
    let m = values.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if m > 0.0 { m * 1.1 } else { 1.0 }
}

fn error_panel(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, s: &Series, before: bool) -> DrawResult {
    let (values, label, color) = if before {
        (&s.before_um, "before (planned trajectory as command)", RED)
    } else {
        (&s.after_um, "after (reshaped command)", BLUE)
    };
    let t_end = s.t_s.last().copied().unwrap_or(1.0).max(1e-3);
    let y = symmetric_range(values);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("axis {}: tracking error {}", s.axis, if before { "before" } else { "after" }), (FONT, 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(0.0..t_end, -y..y)?;
    chart.configure_mesh().x_desc("time (s)").y_desc("tracking error (um)").label_style((FONT, 12)).draw()?;
    chart
        .draw_series(LineSeries::new(s.t_s.iter().copied().zip(values.iter().copied()), &color))?
        .label(label)
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

/// The path and the command near the largest deviation; `zoom` shows the deviation itself
/// (command minus path, um) along the window.
fn corner_panel(area: &DrawingArea<SVGBackend, plotters::coord::Shift>, c: &CornerView, zoom: bool) -> DrawResult {
    if zoom {
        let dev: Vec<(f64, f64)> = c
            .path_mm
            .iter()
            .zip(&c.command_mm)
            .enumerate()
            .map(|(i, (p, q))| (i as f64, ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() * 1e3))
            .collect();
        let y = dev.iter().fold(0.0f64, |m, d| m.max(d.1)).max(1e-3) * 1.1;
        let mut chart = ChartBuilder::on(area)
            .caption(format!("command - path near line {} (t = {:.3} s)", c.at.line, c.at.t_s), (FONT, 16))
            .margin(12)
            .x_label_area_size(36)
            .y_label_area_size(64)
            .build_cartesian_2d(0.0..dev.len().max(2) as f64, 0.0..y)?;
        chart
            .configure_mesh()
            .x_desc("sample in window (periods)")
            .y_desc("distance (um)")
            .label_style((FONT, 12))
            .draw()?;
        chart
            .draw_series(LineSeries::new(dev, &BLUE))?
            .label("|command - programmed path|")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .label_font((FONT, 12))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()?;
        return Ok(());
    }
    let all = c.path_mm.iter().chain(&c.command_mm);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in all {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    // Equal scales on both axes, so that the shape of the corner is true.
    let half = ((x1 - x0).max(y1 - y0) * 0.55).max(1e-3);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let mut chart = ChartBuilder::on(area)
        .caption(format!("largest command deviation, near line {}", c.at.line), (FONT, 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(cx - half..cx + half, cy - half..cy + half)?;
    chart
        .configure_mesh()
        .x_desc(format!("{} (mm)", c.axes[0]))
        .y_desc(format!("{} (mm)", c.axes[1]))
        .label_style((FONT, 12))
        .draw()?;
    let pts = |v: &[[f64; 2]]| v.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>();
    chart
        .draw_series(LineSeries::new(pts(&c.path_mm), &BLACK))?
        .label("programmed path")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
    chart
        .draw_series(LineSeries::new(pts(&c.command_mm), &BLUE))?
        .label("reshaped command")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLUE));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}
