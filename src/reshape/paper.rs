//! The seed paper's method (section 4.2), kept as the reference to compare against: the
//! desired drive torque T_d = (J xddot + B xdot) / rg + T_f^(omega) (eq. 12 and 4) at the
//! samples, u = T_d / (ka kt) (5) represented by natural cubic splines (eq. 14) on the pieces
//! between friction jumps (sign changes of the sampled velocity), and
//! kd e'' + kp e' + ki e = u' (eq. 13) integrated by fixed-step RK4 (one step a period)
//! from rest. Across a jump u' is the jump spread over the period that holds it: the jump is
//! placed at a sample, not where the velocity really crosses zero, which is where this
//! method loses its accuracy.

use super::kin::{accelerations, sign, velocities};
use super::spline::Spline;
use super::tail::EndState;
use crate::servo::{AxisModel, Friction};

/// The errors e_k at the samples of `x` and the state at its last sample.
pub(crate) fn errors<F: Friction + ?Sized>(x: &[f64], dt: f64, m: &AxisModel, f: &F) -> (Vec<f64>, EndState) {
    let n = x.len();
    let mut v = velocities(x, dt);
    let mut a = accelerations(x, dt);
    // The section starts at rest: u = 0 at its first sample, a jump to the motion after it.
    if n > 0 {
        (v[0], a[0]) = (0.0, 0.0);
    }
    let kakt = m.ka * m.kt;
    let u: Vec<f64> = (0..n).map(|k| ((m.J * a[k] + m.B * v[k]) / m.rg + f.torque(v[k] / m.rg)) / kakt).collect();
    // Pieces: runs of samples with the same sign of velocity; piece[k] is the spline of k.
    let mut splines: Vec<(usize, Spline)> = Vec::new();
    let mut piece = vec![0usize; n];
    let mut start = 0;
    for k in 1..=n {
        if k == n || sign(v[k]) != sign(v[start]) {
            splines.push((start, Spline::natural(&u[start..k], dt)));
            piece[start..k].fill(splines.len() - 1);
            start = k;
        }
    }
    let mut e = vec![0.0; n];
    let (mut ek, mut dek) = (0.0, 0.0);
    for k in 0..n.saturating_sub(1) {
        let du = |tau: f64| {
            if piece[k] == piece[k + 1] {
                let (p0, s) = &splines[piece[k]];
                s.slope(k - p0, tau)
            } else {
                (u[k + 1] - u[k]) / dt
            }
        };
        // eq. 13 as a first-order system in (e, e').
        let rhs = |tau: f64, e: f64, de: f64| (de, (du(tau) - m.kp * de - m.ki * e) / m.kd);
        let h = dt;
        let k1 = rhs(0.0, ek, dek);
        let k2 = rhs(0.5 * h, ek + 0.5 * h * k1.0, dek + 0.5 * h * k1.1);
        let k3 = rhs(0.5 * h, ek + 0.5 * h * k2.0, dek + 0.5 * h * k2.1);
        let k4 = rhs(h, ek + h * k3.0, dek + h * k3.1);
        ek += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        dek += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        e[k + 1] = ek;
    }
    let u_end = u.last().copied().unwrap_or(0.0);
    let ie = if m.ki != 0.0 { (u_end - m.kp * ek - m.kd * dek) / m.ki } else { 0.0 };
    (e, EndState { e: ek, ie })
}
