//! `gcode-reshape train`: reads the profile and the log, trains, writes the profile (whole or
//! not at all) and the figure, prints the figures per axis.

use std::path::Path;

use gcode_reshape::diag::Diagnostic;
use gcode_reshape::linuxcnc::capture;
use gcode_reshape::pipeline::train::{self, TrainError, TrainOptions};
use gcode_reshape::servo::log;

use crate::LogFormat;

use super::{CmdResult, Failed, file_error, load_profile, print_diags, read_text, write_atomic};

pub fn run(
    machine: &Path,
    log_path: &Path,
    format: LogFormat,
    output: Option<&Path>,
    identify_dynamics: bool,
    plot: Option<&Path>,
) -> CmdResult {
    let (src, profile) = load_profile(machine)?;
    let log_src = read_text(log_path)?;
    let parsed = match format {
        LogFormat::Csv => log::parse(&log_src).map_err(|diags| with_capture_hint(&log_src, diags)),
        LogFormat::Halsampler => capture::sensor_log(&log_src, &profile),
    };
    let sensor_log = parsed.map_err(|diags| {
        print_diags(log_path, &log_src, &diags);
        Failed
    })?;
    let options = TrainOptions { identify_dynamics, plot: plot.is_some(), ..TrainOptions::default() };
    let out = train::train(&src, &profile, &sensor_log, &options).map_err(|e| match e {
        TrainError::Log(diags) => {
            print_diags(log_path, &log_src, &diags);
            Failed
        }
        TrainError::Axis { axis, message } => file_error(log_path, format!("axis {axis}: {message}")),
        TrainError::Plot(message) => file_error(plot.unwrap_or(log_path), format!("cannot draw: {message}")),
    })?;
    for r in &out.axes {
        let s = &r.selection;
        println!(
            "axis {}: {} of {} samples used (left out: {} standstill or sticking, {} near a reversal, {} misfit, {} at \
             the ends; window {} samples for a {:.3} um encoder)",
            r.axis,
            s.used(),
            r.samples_total,
            s.slow,
            s.reversal,
            s.misfit,
            s.edge,
            r.window,
            r.encoder_mm * 1e3
        );
        println!(
            "  omega {:.1} to {:.1} rad/s; SNN fit RMS {:.3} Nm, max error {:.3} Nm ({} pieces); log's kd kick {:+.3}",
            r.omega_range[0],
            r.omega_range[1],
            r.rms_nm,
            r.max_err_nm,
            r.snn.pieces.len(),
            r.kick
        );
        if plot.is_some() {
            println!(
                "  single BPNN on the same data: RMS {:.3} Nm, max error {:.3} Nm",
                r.single_rms_nm, r.single_max_err_nm
            );
        }
        if let Some(d) = &r.dynamics {
            println!(
                "  J {} -> {} (identified); B {} kept: B is not separable from the viscous friction, B + fv = {:.6} \
                 (omega > 0) {:.6} (omega < 0) Nm s/rad",
                d.J_old, d.J_new, d.B, d.found.viscous[0], d.found.viscous[1]
            );
        }
    }
    for a in &out.idle {
        println!("axis {a}: does not move in the log: not trained, left as it was");
    }
    if let (Some(p), Some(svg)) = (plot, &out.svg) {
        write_atomic(p, svg.as_bytes())?;
    }
    write_atomic(output.unwrap_or(machine), out.text.as_bytes())
}

/// A CSV log whose first line is all numbers is likely a halsampler capture: say so on its
/// first diagnostic.
fn with_capture_hint(src: &str, mut diags: Vec<Diagnostic>) -> Vec<Diagnostic> {
    let first = src.lines().find(|l| !l.trim().is_empty()).unwrap_or_default();
    let numbers = !first.contains(',') && first.split_whitespace().all(|f| f.parse::<f64>().is_ok());
    if numbers && !first.trim().is_empty() && !diags.is_empty() {
        let d = diags.remove(0);
        diags.insert(
            0,
            d.with_hint("this looks like halsampler's capture of the LinuxCNC recipe: add --log-format halsampler"),
        );
    }
    diags
}
