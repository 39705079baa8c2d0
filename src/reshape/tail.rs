//! The end of a section: after the desired motion stops, the samples that bring the command
//! back to the programmed end point while the axis stands still there.
//!
//! A standing axis is held by stiction as long as the drive torque ka kt u stays within the
//! breakaway torque, so at rest any u within that band is as good as u = 0. The tail uses
//! this freedom: period by period it picks the error e = X - x_end closest to zero for which
//! u (eq. 2, with X linear within the period and x held) stays within `u_hold` at both ends
//! of the period, and it ends at the first sample where e = 0 can be held for ever, i.e.
//! where e is zero and |ki ∫e| is within `u_hold`. Where the integral term alone is beyond
//! most of the band, e is first driven against it (u at the band's far edge) to unwind it. With no stiction (`u_hold` = 0) the only
//! way to stand is u = 0: the PID law is then integrated with u = 0 until |e| is below the
//! tolerance, which takes seconds (the slow root near -1 1/s of kd s^2 + kp s + ki).

use crate::servo::AxisModel;

/// Where the tail starts: the error and its integral at the last sample of the motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct EndState {
    pub e: f64,
    pub ie: f64,
}

/// Share of the hold band above which the integral term is unwound first.
const UNWIND: f64 = 0.8;

/// The errors e_k = X_k - x_end of the samples after the end of motion, the last one zero.
/// `tol_mm` is the error under which the tail may end, `max_samples` a bound on its length.
pub(crate) fn settle(
    m: &AxisModel,
    dt: f64,
    start: EndState,
    u_hold: f64,
    tol_mm: f64,
    max_samples: usize,
) -> Vec<f64> {
    if start.e.abs() < tol_mm && (m.ki * start.ie).abs() <= u_hold {
        return if start.e == 0.0 { Vec::new() } else { vec![0.0] };
    }
    if u_hold <= 0.0 {
        return settle_free(m, dt, start, tol_mm, max_samples);
    }
    let mut out = Vec::new();
    let (mut e, mut ie) = (start.e, start.ie);
    while out.len() < max_samples {
        // u at the start and at the end of the period, both linear in the next error y.
        let a0 = m.kp * e + m.ki * ie - m.kd * e / dt;
        let b0 = m.kd / dt;
        let a1 = m.ki * (ie + 0.5 * dt * e) - m.kd * e / dt;
        let b1 = m.kp + 0.5 * m.ki * dt + m.kd / dt;
        // Without kd, u at the period's start does not depend on y.
        let (lo0, hi0) =
            if b0 > 0.0 { ((-u_hold - a0) / b0, (u_hold - a0) / b0) } else { (f64::NEG_INFINITY, f64::INFINITY) };
        let lo = lo0.max((-u_hold - a1) / b1);
        let hi = hi0.min((u_hold - a1) / b1);
        // While the integral alone would leave the band, unwind it as fast as the band allows;
        // then take the error nearest zero.
        let y = if lo > hi {
            0.5 * (lo + hi)
        } else if m.ki * ie > UNWIND * u_hold {
            lo
        } else if m.ki * ie < -UNWIND * u_hold {
            hi
        } else {
            0.0f64.clamp(lo, hi)
        };
        let y = if y.abs() < tol_mm && lo <= 0.0 && 0.0 <= hi { 0.0 } else { y };
        ie += 0.5 * dt * (e + y);
        e = y;
        out.push(e);
        if e == 0.0 && (m.ki * ie).abs() <= u_hold {
            return out;
        }
    }
    out.push(0.0);
    out
}

/// Without stiction: the PID law with u = 0 (RK4, four sub-steps a period) until |e| < tol.
fn settle_free(m: &AxisModel, dt: f64, start: EndState, tol_mm: f64, max_samples: usize) -> Vec<f64> {
    let mut out = Vec::new();
    let (mut e, mut ie) = (start.e, start.ie);
    if m.kd == 0.0 {
        // A PI drive: kp e + ki ie = 0, so ie decays as exp(-ki t / kp) and e = -ki ie / kp.
        let decay = (-m.ki * dt / m.kp).exp();
        while out.len() < max_samples {
            ie *= decay;
            e = -m.ki * ie / m.kp;
            if e.abs() < tol_mm {
                break;
            }
            out.push(e);
        }
        out.push(0.0);
        return out;
    }
    let f = |e: f64, ie: f64| ((-m.kp * e - m.ki * ie) / m.kd, e);
    let h = dt / 4.0;
    while out.len() < max_samples {
        for _ in 0..4 {
            let k1 = f(e, ie);
            let k2 = f(e + 0.5 * h * k1.0, ie + 0.5 * h * k1.1);
            let k3 = f(e + 0.5 * h * k2.0, ie + 0.5 * h * k2.1);
            let k4 = f(e + h * k3.0, ie + h * k3.1);
            e += h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
            ie += h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        }
        if e.abs() < tol_mm {
            break;
        }
        out.push(e);
    }
    out.push(0.0);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> AxisModel {
        AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 }
    }

    /// u of every period of a tail stays within the band and the tail ends at zero.
    fn check(start: EndState, u_hold: f64) -> usize {
        let m = model();
        let dt = 1e-3;
        let tail = settle(&m, dt, start, u_hold, 1e-4, 100_000);
        let (mut e, mut ie) = (start.e, start.ie);
        for &y in &tail {
            let s = (y - e) / dt;
            let u0 = m.kp * e + m.ki * ie + m.kd * s;
            ie += 0.5 * dt * (e + y);
            let u1 = m.kp * y + m.ki * ie + m.kd * s;
            assert!(u0.abs() <= u_hold * (1.0 + 1e-9) && u1.abs() <= u_hold * (1.0 + 1e-9), "{u0} {u1}");
            e = y;
        }
        assert_eq!(tail.last().copied(), Some(0.0));
        assert!((m.ki * ie).abs() <= u_hold);
        tail.len()
    }

    #[test]
    fn a_small_error_is_taken_back_at_once() {
        assert_eq!(check(EndState { e: 0.001, ie: 0.0 }, 30.0), 1);
    }

    #[test]
    fn a_large_error_is_ramped_down_within_the_band() {
        let n = check(EndState { e: 0.05, ie: 0.0 }, 30.0);
        assert!((10..40).contains(&n), "{n}");
    }

    #[test]
    fn a_large_integral_is_unwound() {
        // ki ie = 50 V against a 30 V band: e of about -80 um unwinds it within a second.
        let n = check(EndState { e: 0.0, ie: 0.05 }, 30.0);
        assert!((2..1000).contains(&n), "{n}");
    }

    #[test]
    fn without_stiction_the_tail_follows_the_slow_root() {
        let m = model();
        // On the slow eigenvector (ie = e / s with s = -1.0102): e = 0.01 exp(-1.01 t) reaches
        // 1e-4 mm after about 4.56 s.
        let tail = settle(&m, 1e-3, EndState { e: 0.01, ie: -0.01 / 1.0102 }, 0.0, 1e-4, 100_000);
        assert!((4400..4700).contains(&tail.len()), "{}", tail.len());
    }
}
