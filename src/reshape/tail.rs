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
        let (lo, hi) = band(m, dt, e, ie, u_hold);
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

/// The next error y that keeps u (eq. 2, X linear within the period, x held) within
/// `u_hold` at both ends of the period, from the error `e` and its integral `ie`: `lo > hi`
/// where none does.
fn band(m: &AxisModel, dt: f64, e: f64, ie: f64, u_hold: f64) -> (f64, f64) {
    // u at the start and at the end of the period, both linear in the next error y.
    let a0 = m.kp * e + m.ki * ie - m.kd * e / dt;
    let b0 = m.kd / dt;
    let a1 = m.ki * (ie + 0.5 * dt * e) - m.kd * e / dt;
    let b1 = m.kp + 0.5 * m.ki * dt + m.kd / dt;
    // Without kd, u at the period's start does not depend on y.
    let (lo0, hi0) =
        if b0 > 0.0 { ((-u_hold - a0) / b0, (u_hold - a0) / b0) } else { (f64::NEG_INFINITY, f64::INFINITY) };
    (lo0.max((-u_hold - a1) / b1), hi0.min((u_hold - a1) / b1))
}

/// Share of the breakaway edge a pinned tail's drive stays within ([`settle_pinned`]).
const PIN_BAND: f64 = 0.98;
/// The share of the winding at the stop error `c` the standstill is counted on for
/// ([`pin_level`]): the machine's own stop error may differ from the model's by up to half of
/// it (measured: 0.04 to 0.16 um on Test 1, against 0.6 um).
const PIN_RATE_SHARE: f64 = 0.5;
/// The longest share of the standstill a pinned tail may take to wind the drive
/// ([`Pin::most_s`]), a bound on the tail as it runs: where it has not wound the drive as far as
/// asked by then, it goes to the end point all the same and the standstill winds the rest at
/// its full rate. A landing mostly leaves the drive wound towards its approach already (a creep
/// ends with the drive at the friction of a crawl, near the edge), and the tails mostly take far
/// less: g17-g98-g81.ngc's standstills of 12.7 s through the Z sections of each hole cost 1.7 s
/// in all over its 135 s of motion on Test 1.
const PIN_COST_SHARE: f64 = 0.5;
/// The shortest standstill that is pinned, in slow time constants kp / ki: once at the edge,
/// the creep's error decays with that time constant.
const PIN_MIN_TIME_CONSTANTS: f64 = 3.0;

/// The end of a section whose axis then stands for long ([`settle_pinned`]): the axis stands
/// `c` short of the end point `p` (`creep::short_of_end`); the tail leaves the drive wound to
/// at least `wound` (V, on c's side, [`pin_level`]) short of `u_edge`, that side's breakaway
/// edge (V), within `most_s` of winding.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pin {
    pub c: f64,
    pub p: f64,
    pub u_edge: f64,
    pub wound: f64,
    pub most_s: f64,
}

impl Pin {
    /// The pin of an axis standing `c` short of the end point `p` for `seconds` after it, the
    /// edge on c's side at `u_edge`; `None` where the standstill is not pinned ([`pin_level`]).
    pub(crate) fn new(m: &AxisModel, u_edge: f64, c: f64, p: f64, seconds: f64) -> Option<Pin> {
        let wound = pin_level(m, u_edge, c, seconds)?;
        Some(Pin { c, p, u_edge, wound, most_s: PIN_COST_SHARE * seconds })
    }
}

/// How far a tail must wind the drive of an axis standing `c` short of its command for
/// `seconds` (V, on c's side; negative: the standstill winds it from the other side), so that
/// the standstill winds it the rest of the way to the edge `u_edge` and the axis creeps in:
/// the standstill winds at ki c, counted at [`PIN_RATE_SHARE`] of it. `None` where the
/// standstill is shorter than [`PIN_MIN_TIME_CONSTANTS`], or shorter than the winding would
/// take from a drive at rest (the exponential approach to the edge, time constant kp / ki):
/// the standstill is then left as it is. From rest is the worst case, up to ten times what a
/// landing leaves to the tail; the tail itself is bounded by [`Pin::most_s`]. (Held to 30% of
/// the standstill, that estimate left g17-g98-g81.ngc's 12.7 s standstills unpinned on a drive
/// of kp / ki = 2 s, estimated at 7.5 s: 81 um; pinned, 0.75 um for 12 s more of its 151 s.)
pub(crate) fn pin_level(m: &AxisModel, u_edge: f64, c: f64, seconds: f64) -> Option<f64> {
    if m.ki <= 0.0 || m.kp <= 0.0 || u_edge <= 0.0 || c == 0.0 {
        return None;
    }
    let tau = m.kp / m.ki;
    if seconds < PIN_MIN_TIME_CONSTANTS * tau {
        return None;
    }
    let band = PIN_BAND * u_edge;
    let level = (band - PIN_RATE_SHARE * m.ki * c.abs() * seconds).max(-band);
    let from_rest_s = if level > 0.0 { tau * (band / (band - level)).ln() } else { 0.0 };
    (from_rest_s <= seconds).then_some(level)
}

/// The tail of a section that ends with the axis standing short of the end point, for long
/// ([`Pin`]): the errors e_k = X_k - x_end, the axis held, the last one `pin.c` (the command
/// at the end point), with the drive wound at least to `pin.wound` towards the edge on c's
/// side rather than unwound into the band. With the command held at the end point after it,
/// the integrator then carries the drive past the edge within the standstill and the axis
/// creeps in. Winds for `pin.most_s` at most; ends within `max_samples`, with `c` last.
pub(crate) fn settle_pinned(m: &AxisModel, dt: f64, start: EndState, pin: &Pin, max_samples: usize) -> Vec<f64> {
    // Past it the tail winds no further: the command goes to the end point as fast as the band
    // allows.
    let winding = (pin.most_s / dt).ceil() as usize;
    let c = pin.c;
    let dir = c.signum();
    let u_pin = PIN_BAND * pin.u_edge;
    let mut out = Vec::new();
    let (mut e, mut ie) = (start.e, start.ie);
    while out.len() < max_samples {
        let (lo, hi) = band(m, dt, e, ie, u_pin);
        // While the integral alone would leave the band, unwind it as fast as the band allows.
        // Then wind the drive to the level asked on c's side; it ends at the end point once
        // e = c holds within the band, and goes there as fast as the band allows. Where holding
        // e = c would pass the band (the landing's integral wound near the edge), the integral
        // is unwound first.
        let u_held = dir * (m.kp * c + m.ki * ie);
        let fits = lo <= c && c <= hi;
        let wound = u_held >= pin.wound || out.len() >= winding;
        let y = if lo > hi {
            0.5 * (lo + hi)
        } else if !wound {
            if dir > 0.0 { hi } else { lo }
        } else if fits {
            c
        } else if u_held > u_pin {
            if dir > 0.0 { lo } else { hi }
        } else {
            c.clamp(lo, hi)
        };
        ie += 0.5 * dt * (e + y);
        e = y;
        out.push(e);
        if fits && wound {
            return out;
        }
    }
    out.push(c);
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

    /// Checks that u at both ends of every period of `tail` stays within `u_band` (the axis
    /// held); returns the integral the tail leaves.
    fn held_within(m: &AxisModel, dt: f64, start: EndState, tail: &[f64], u_band: f64) -> f64 {
        let (mut e, mut ie) = (start.e, start.ie);
        for &y in tail {
            let s = (y - e) / dt;
            let u0 = m.kp * e + m.ki * ie + m.kd * s;
            ie += 0.5 * dt * (e + y);
            let u1 = m.kp * y + m.ki * ie + m.kd * s;
            assert!(u0.abs() <= u_band * (1.0 + 1e-9) && u1.abs() <= u_band * (1.0 + 1e-9), "{u0} {u1}");
            e = y;
        }
        ie
    }

    /// u of every period of a tail stays within the band and the tail ends at zero.
    fn check(start: EndState, u_hold: f64) -> usize {
        let m = model();
        let dt = 1e-3;
        let tail = settle(&m, dt, start, u_hold, 1e-4, 100_000);
        let ie = held_within(&m, dt, start, &tail, u_hold);
        assert_eq!(tail.last().copied(), Some(0.0));
        assert!((m.ki * ie).abs() <= u_hold);
        tail.len()
    }

    #[test]
    fn a_pinned_tail_ends_at_the_end_point_with_the_drive_wound_as_asked() {
        let (m, dt) = (model(), 1e-3);
        // The axis stands 0.6 um short (below the end point: c > 0), the drive well inside the
        // band; the edge at 60 V.
        for (start, c) in [(EndState { e: 2e-3, ie: -0.01 }, 6e-4), (EndState { e: -1e-3, ie: 0.02 }, -6e-4)] {
            let pin = Pin::new(&m, 60.0, c, 0.0, 30.0).expect("30 s are pinned");
            let tail = settle_pinned(&m, dt, start, &pin, 100_000);
            assert_eq!(tail.last().copied(), Some(c));
            assert!(tail.len() < 100_000);
            // Held throughout: within the pinned band, short of the edge.
            let ie = held_within(&m, dt, start, &tail, PIN_BAND * 60.0);
            // Wound as far as asked on c's side.
            let u = m.kp * c + m.ki * ie;
            assert!(c.signum() * u >= pin.wound * (1.0 - 1e-9), "{u}");
        }
    }

    #[test]
    fn a_landing_wound_past_the_band_is_pinned_at_once() {
        // A landing from 58 mm/s (plotter_owl.gcode on Test 1): the command 0.1 mm behind the
        // axis, the integral at 34 V on c's side. Past the level asked already, the tail only
        // brings the command to the end point (it ran to its 10 s bound once).
        let (m, dt) = (model(), 1e-3);
        let start = EndState { e: -0.106, ie: 0.034 };
        let pin = Pin::new(&m, 60.0, 6e-4, 0.0, 150.0).unwrap();
        let tail = settle_pinned(&m, dt, start, &pin, 10_000);
        assert!(tail.len() < 50, "{}", tail.len());
        assert_eq!(tail.last().copied(), Some(6e-4));
    }

    #[test]
    fn a_pinned_tail_winds_within_its_share_of_the_standstill() {
        // From a drive at rest, 5 s of standstill ask for 57 V of winding, 3.7 s of it: more
        // than the 2.5 s the tail may take. It then goes to the end point within the band,
        // wound as far as it got.
        let (m, dt) = (model(), 1e-3);
        let pin = Pin::new(&m, 60.0, 6e-4, 0.0, 5.0).unwrap();
        let start = EndState { e: 0.0, ie: 0.0 };
        let tail = settle_pinned(&m, dt, start, &pin, 100_000);
        assert!(tail.len() > 2500 && tail.len() < 2600, "{}", tail.len());
        assert_eq!(tail.last().copied(), Some(6e-4));
        let ie = held_within(&m, dt, start, &tail, PIN_BAND * 60.0);
        let u = m.kp * 6e-4 + m.ki * ie;
        assert!(u > 10.0 && u < pin.wound, "{u}");
    }

    #[test]
    fn a_standstill_winds_what_its_length_allows() {
        // Test 1's drive: kp / ki = 1 s, the edge at 60 V, standing 0.6 um short.
        let m = model();
        let (c, edge) = (6e-4, 60.0);
        let band = PIN_BAND * edge;
        // Two minutes and a half wind 45 V at half the rate: the tail winds the rest.
        let level = pin_level(&m, edge, c, 150.0).unwrap();
        assert!((level - (band - 45.0)).abs() < 1e-9, "{level}");
        // Half a minute: 49.8 V to wind in the tail.
        assert!(pin_level(&m, edge, -c, 30.0).is_some_and(|l| (l - (band - 9.0)).abs() < 1e-9));
        // 8 s: 3.2 s of winding from rest, within the standstill; 3 s: 4.2 s, longer than it;
        // under three time constants: never.
        assert!(pin_level(&m, edge, c, 8.0).is_some());
        assert_eq!(pin_level(&m, edge, c, 3.0), None);
        assert_eq!(pin_level(&m, edge, c, 2.9), None);
        // Very long: the standstill winds the drive from the other edge's side of the band.
        assert_eq!(pin_level(&m, edge, c, 1e4), Some(-band));
        // Without an integrator nothing drifts.
        assert_eq!(pin_level(&AxisModel { ki: 0.0, ..m }, edge, c, 150.0), None);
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
