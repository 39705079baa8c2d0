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

type Area<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// One labelled curve of a chart.
struct Curve<'a> {
    label: &'a str,
    color: RGBColor,
    points: Vec<(f64, f64)>,
}

/// A chart of curves with a caption, axis descriptions (with units) and a legend.
fn line_chart(
    area: &Area,
    caption: &str,
    x: std::ops::Range<f64>,
    y: std::ops::Range<f64>,
    desc: [&str; 2],
    curves: Vec<Curve>,
) -> DrawResult {
    let mut chart = ChartBuilder::on(area)
        .caption(caption, (FONT, 16))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(x, y)?;
    chart.configure_mesh().x_desc(desc[0]).y_desc(desc[1]).label_style((FONT, 12)).draw()?;
    for c in curves {
        let color = c.color;
        chart
            .draw_series(LineSeries::new(c.points, &color))?
            .label(c.label)
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font((FONT, 12))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()?;
    Ok(())
}

fn error_panel(area: &Area, s: &Series, before: bool) -> DrawResult {
    let (values, label, color, when) = if before {
        (&s.before_um, "before (planned trajectory as command)", RED, "before")
    } else {
        (&s.after_um, "after (reshaped command)", BLUE, "after")
    };
    let t_end = s.t_s.last().copied().unwrap_or(1.0).max(1e-3);
    let y = symmetric_range(values);
    let points = s.t_s.iter().copied().zip(values.iter().copied()).collect();
    line_chart(
        area,
        &format!("axis {}: tracking error {when}", s.axis),
        0.0..t_end,
        -y..y,
        ["time (s)", "tracking error (um)"],
        vec![Curve { label, color, points }],
    )
}

/// The path and the command near the largest deviation; `zoom` shows the deviation itself
/// (command minus path, um) along the window.
fn corner_panel(area: &Area, c: &CornerView, zoom: bool) -> DrawResult {
    if zoom {
        let dev: Vec<(f64, f64)> = c
            .path_mm
            .iter()
            .zip(&c.command_mm)
            .enumerate()
            .map(|(i, (p, q))| (i as f64, ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2)).sqrt() * 1e3))
            .collect();
        let y = dev.iter().fold(0.0f64, |m, d| m.max(d.1)).max(1e-3) * 1.1;
        let n = dev.len().max(2) as f64;
        return line_chart(
            area,
            &format!("command - path near line {} (t = {:.3} s)", c.at.line, c.at.t_s),
            0.0..n,
            0.0..y,
            ["sample in window (periods)", "distance (um)"],
            vec![Curve { label: "|command - programmed path|", color: BLUE, points: dev }],
        );
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in c.path_mm.iter().chain(&c.command_mm) {
        x0 = x0.min(p[0]);
        x1 = x1.max(p[0]);
        y0 = y0.min(p[1]);
        y1 = y1.max(p[1]);
    }
    // Equal scales on both axes, so that the shape of the corner is true.
    let half = ((x1 - x0).max(y1 - y0) * 0.55).max(1e-3);
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    let pts = |v: &[[f64; 2]]| v.iter().map(|p| (p[0], p[1])).collect::<Vec<_>>();
    line_chart(
        area,
        &format!("largest command deviation, near line {}", c.at.line),
        cx - half..cx + half,
        cy - half..cy + half,
        [&format!("{} (mm)", c.axes[0]), &format!("{} (mm)", c.axes[1])],
        vec![
            Curve { label: "programmed path", color: BLACK, points: pts(&c.path_mm) },
            Curve { label: "reshaped command", color: BLUE, points: pts(&c.command_mm) },
        ],
    )
}
