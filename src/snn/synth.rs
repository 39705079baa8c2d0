//! An excitation command and its sensor log from the digital twin's axis loop (src/servo), for
//! the tests and benches of the training: no planner and no G-code needed, positions quantised
//! at the encoder resolution as `simulate --log` writes them.

use crate::servo::log::{LoggedAxis, SensorLog};
use crate::servo::{self, AxisModel, Friction};

/// Runs `cmd` (one position per period, linear in between) through the digital twin's axis
/// loop from rest at `cmd[0]`; returns the logged axis with positions rounded to `encoder_mm`.
pub fn simulate_axis(
    name: &str,
    model: &AxisModel,
    friction: &dyn Friction,
    encoder_mm: f64,
    cmd: &[f64],
    period_s: f64,
) -> LoggedAxis {
    let run = servo::run(model, friction, cmd, period_s, servo::DEFAULT_SUBSTEPS);
    let pos =
        run.pos.iter().map(|&x| if encoder_mm > 0.0 { (x / encoder_mm).round() * encoder_mm } else { x }).collect();
    LoggedAxis { name: name.to_string(), cmd: cmd.to_vec(), pos, u: run.u }
}

/// One cosine stroke repeated: x = x0 + amp (1 - cos(w t)) for `cycles` full periods, so it
/// starts and ends at rest at x0, with peak speed amp w and peak acceleration amp w^2.
fn strokes(out: &mut Vec<f64>, amp: f64, w: f64, cycles: f64, period_s: f64) {
    let x0 = out.last().copied().unwrap_or(0.0);
    let n = (cycles * std::f64::consts::TAU / w / period_s).round() as usize;
    for k in 1..=n {
        let t = k as f64 * period_s;
        out.push(x0 + amp * (1.0 - (w * t).cos()));
    }
}

fn dwell(out: &mut Vec<f64>, seconds: f64, period_s: f64) {
    let x = out.last().copied().unwrap_or(0.0);
    out.extend(std::iter::repeat_n(x, (seconds / period_s).round() as usize));
}

/// An excitation command of about `seconds` s: cosine strokes in both directions whose peak
/// speeds span 0.5 to `v_max` mm/s (each stroke sweeps every speed below its peak, slowly near
/// the reversals, which covers the Stribeck region) at accelerations up to `a_max`, with
/// dwells between them. `phase` shifts the pattern so that two axes do not move alike.
pub fn excitation(seconds: f64, v_max: f64, a_max: f64, period_s: f64, phase: usize) -> Vec<f64> {
    let peaks = [0.5, 1.0, 2.0, 4.0, 8.0, 15.0, 30.0, 60.0, 100.0, 1.0];
    let mut out = vec![0.0];
    let mut i = phase;
    while (out.len() as f64) * period_s < seconds {
        let vp = (peaks[i % peaks.len()] / 150.0 * v_max).min(v_max);
        let vp = if i % peaks.len() == 8 { v_max } else { vp };
        // Slow strokes take about 1.5 s, fast ones are limited by the acceleration.
        // Every third stroke at most of the acceleration limit (for the inertia), the others
        // slow (about 1.5 s per stroke) for plenty of time at low speed.
        let w = if i % 3 == 2 { 0.8 * a_max / vp } else { vp / (0.25 * vp.max(1.0)) };
        let w = w.min(a_max / vp).clamp(0.5, 30.0);
        let amp = vp / w;
        let sign = if i.is_multiple_of(2) { 1.0 } else { -1.0 };
        strokes(&mut out, sign * amp, w, 1.0 + (i % 3) as f64, period_s);
        dwell(&mut out, 0.05, period_s);
        i += 1;
    }
    out
}

/// A two-axis log (x and y) of the excitation through [`simulate_axis`].
pub fn excitation_log(
    seconds: f64,
    model: &AxisModel,
    friction: &dyn Friction,
    encoder_mm: f64,
    v_max: f64,
    a_max: f64,
) -> SensorLog {
    let period_s = 1e-3;
    let axes = ["x", "y"]
        .iter()
        .enumerate()
        .map(|(i, name)| {
            let cmd = excitation(seconds, v_max, a_max, period_s, 3 * i);
            simulate_axis(name, model, friction, encoder_mm, &cmd, period_s)
        })
        .map(|mut a| {
            let n = (seconds / period_s) as usize;
            a.cmd.truncate(n);
            a.pos.truncate(n);
            a.u.truncate(n);
            a
        })
        .collect();
    SensorLog { period_s, t0: 0.0, axes }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn excitation_respects_its_limits() {
        let cmd = excitation(20.0, 150.0, 3000.0, 1e-3, 0);
        let v = cmd.windows(2).map(|w| (w[1] - w[0]).abs() / 1e-3).fold(0.0, f64::max);
        assert!(v <= 150.0 * 1.001 && v > 100.0, "v {v}");
    }
}
