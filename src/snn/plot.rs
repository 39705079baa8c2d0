//! The friction figure of `train --plot` (the paper's Fig. 5 against Fig. 6, 17 and 18): the
//! learned SNN curve over the data points, and beside it a single BPNN fitted to the same data.
//! Returns SVG text; writing it is the binary's job.

use plotters::prelude::*;

use super::{Bpnn, Snn};
use crate::servo::Friction;

/// At most this many data points are drawn per panel (evenly strided), to keep the file small.
const MAX_POINTS: usize = 1500;

/// One axis's panel pair: its name, the data, the SNN and the single-network fit.
pub struct FrictionFigure<'a> {
    pub axis: &'a str,
    pub omega: &'a [f64],
    pub torque: &'a [f64],
    pub snn: &'a Snn,
    pub single: &'a Bpnn,
}

/// Draws two rows of two panels per axis: the whole trained range, then the tenth of it
/// around omega = 0 where the jump is. `Err` carries the drawing library's message.
pub fn friction_svg(figures: &[FrictionFigure]) -> Result<String, String> {
    let mut svg = String::new();
    {
        let height = 800 * figures.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (1200, height)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| e.to_string())?;
        let rows = root.split_evenly((2 * figures.len().max(1), 2));
        for (i, f) in figures.iter().enumerate() {
            let snn_curve = |o: f64| f.snn.torque(o);
            let single_curve = |o: f64| f.single.eval(o);
            let lo = f.omega.iter().copied().fold(f64::INFINITY, f64::min).min(-1.0);
            let hi = f.omega.iter().copied().fold(f64::NEG_INFINITY, f64::max).max(1.0);
            let near = 0.05 * (hi - lo);
            for (row, (a, b), what) in [(0, (lo, hi), ""), (1, (-near, near), ", near omega = 0")] {
                let k = 4 * i + 2 * row;
                let title = format!("axis {}: SNN, one BPNN per direction{what}", f.axis);
                panel(&rows[k], f, &title, (a, b), &snn_curve)?;
                panel(&rows[k + 1], f, &format!("axis {}: single BPNN{what}", f.axis), (a, b), &single_curve)?;
            }
        }
        root.present().map_err(|e| e.to_string())?;
    }
    Ok(svg)
}

fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    f: &FrictionFigure,
    title: &str,
    (lo, hi): (f64, f64),
    curve: &dyn Fn(f64) -> f64,
) -> Result<(), String> {
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| e.to_string();
    let inside = |o: f64| (lo..=hi).contains(&o);
    let shown = || f.omega.iter().zip(f.torque).filter(|(o, _)| inside(**o)).map(|(_, &t)| t);
    let tlo = shown().fold(f64::INFINITY, f64::min).min(-1.0);
    let thi = shown().fold(f64::NEG_INFINITY, f64::max).max(1.0);
    let pad = 0.05 * (thi - tlo);
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(lo..hi, (tlo - pad)..(thi + pad))
        .map_err(err)?;
    chart.configure_mesh().x_desc("omega (rad/s)").y_desc("friction torque T_f (Nm)").draw().map_err(err)?;
    let stride = f.omega.len().div_ceil(MAX_POINTS).max(1);
    let points =
        f.omega.iter().zip(f.torque).step_by(stride).map(|(&o, &t)| Circle::new((o, t), 1, BLUE.mix(0.4).filled()));
    chart
        .draw_series(points)
        .map_err(err)?
        .label("data (eq. 10)")
        .legend(|(x, y)| Circle::new((x + 10, y), 3, BLUE.filled()));
    // The curve on each side of zero separately, so the jump is drawn as a jump.
    let n = 600;
    for (a, b) in [(lo, -1e-9), (1e-9, hi)] {
        let line = (0..=n).map(|i| {
            let o = a + (b - a) * i as f64 / n as f64;
            (o, curve(o))
        });
        let s = chart.draw_series(LineSeries::new(line, RED.stroke_width(2))).map_err(err)?;
        if a == lo {
            s.label("fit").legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED.stroke_width(2)));
        }
    }
    chart.configure_series_labels().background_style(WHITE.mix(0.8)).border_style(BLACK).draw().map_err(err)?;
    Ok(())
}
