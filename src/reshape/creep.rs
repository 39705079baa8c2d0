//! Long standstills in a section: the axis stops a little short and creeps in.
//!
//! An axis that stands still is held by static friction, and any drive torque within the
//! breakaway band holds it. Which torque it holds is then decided by the integrator, which
//! charges with the error the axis stands at: ka kt ki e a second. The reshaper lands its model
//! on the end point, so the model's error is zero and its torque constant, but the machine
//! stops where the model's small error leaves it, some 0.01 to 0.3 um off, and its drive's
//! torque drifts with that error for the whole standstill. At the take-off the machine's held
//! torque differs from the model's by ka kt ki d T, and the take-off is off by about
//! (ki / kp) d T: 80 s standing 0.03 um off costs 2.8 um on the Test 1 machine, 7 um after a
//! slow approach (measured with the twin; the model alone follows within 0.01 um).
//!
//! The cure is a state that does not depend on d. Where the axis creeps (moves so slowly that
//! friction stays at its breakaway level), its drive's torque is pinned to the breakaway edge
//! of the creeping direction, and the difference between the machine and the model decays
//! with the loop's slow mode (the root near -ki / kp of kd s^2 + kp s + ki): after ten of its
//! time constants both stand at the end point with the torque at the same edge, whatever the
//! stop error was. So the desired motion is changed around each standstill of at least
//! [`MIN_TIME_CONSTANTS`] slow time constants after a motion of the section (up to its next
//! motion or to the section's end, where the tail then starts from the crept state): the
//! approach stops [`CREEP_MM`] short of the end point (more than the stop errors measured, so
//! that the machine stops short too), and the axis creeps the rest of the way in, critically
//! damped with the slow time constant, standing exactly at the end point again well before it
//! takes off (or the section ends). Measured with the twin after 80 s standing (paper-test1 /
//! paper-test2, the trained friction against the plant's, a slow approach, a 0.3 um creep):
//! the take-off 7.2 / 4.7 um off without, 0.07 / 0.05 um with. On the corpus, README
//! "Standstills".
//!
//! The price is the creep itself: the axis stands up to [`CREEP_MM`] short of the programmed
//! point during the first time constants of the standstill, within the tracking error it
//! saves. A drive without an integrator holds no drifting torque and is left alone.

use super::kin::sign;
use crate::servo::AxisModel;

/// How far short of the end point the approach stops before it creeps in, mm. The machine must
/// stop short too, so this must exceed the model's stop errors: 0.03 to 0.1 um after a fast
/// approach, up to 0.6 um after a slow one (a plunge at 2 mm/s, the end of an arc whose axis
/// turns at the end point) on the shipped machines with their trained friction. 0.3 um left
/// those (tball.gcode's plunge: 0.9 -> 5.2 um); 0.6 um is the measured compromise.
const CREEP_MM: f64 = 6e-4;
/// Written steps above this, mm, would round the creep away (an inch program at 4 decimals
/// writes 2.54 um steps): the model would creep where the machine stands.
const MAX_RESOLUTION_MM: f64 = CREEP_MM / 2.0;
/// Standstills shorter than this many slow time constants (kp / ki) stand as planned: the
/// drift they leave, (ki / kp) d T, is small, and the creep would not have settled.
const MIN_TIME_CONSTANTS: f64 = 3.0;
/// The creep is over after this many slow time constants (its remaining distance
/// (1 + t) e^-t of [`CREEP_MM`] below a nanometre), or ends with a taper before the take-off.
const CREEP_TIME_CONSTANTS: f64 = 10.0;
/// The approach leaves the planned motion over its last this many mm to the end point (ten
/// times [`CREEP_MM`]: the distance left then shrinks at least 0.8 times as fast as planned).
const APPROACH_MM: f64 = 10.0 * CREEP_MM;
/// Steps of the desired samples up to this, mm, are a standing axis (the rounding of a
/// programmed coordinate through the path's arithmetic).
const STILL_MM: f64 = 1e-9;

/// The desired samples `x` of one axis with each long standstill inside them reached by a
/// creep ([`CREEP_MM`] short, then in at the slow time constant), or `None` where there is
/// none (or the drive has no integrator). The first and last samples are kept.
pub(crate) fn into_standstills(x: &[f64], dt: f64, m: &AxisModel, resolution_mm: f64) -> Option<Vec<f64>> {
    if m.ki <= 0.0 || m.kp <= 0.0 || dt <= 0.0 || x.len() < 3 || resolution_mm > MAX_RESOLUTION_MM {
        return None;
    }
    let tau = m.kp / m.ki;
    let min_len = (MIN_TIME_CONSTANTS * tau / dt).ceil() as usize;
    let mut out: Option<Vec<f64>> = None;
    // The end of the last run changed (an approach never reaches back into it).
    let mut free_from = 0;
    let mut k = 1;
    while k < x.len() {
        if (x[k] - x[k - 1]).abs() > STILL_MM {
            k += 1;
            continue;
        }
        // A standstill from sample a (the first at the end point) to b (its last sample).
        let a = k - 1;
        let mut b = k;
        while b + 1 < x.len() && (x[b + 1] - x[a]).abs() <= STILL_MM {
            b += 1;
        }
        k = b + 1;
        // A standstill after a motion, up to the next one or to the section's end (the tail then
        // starts from the crept state).
        if a == 0 || b - a < min_len {
            continue;
        }
        let Some((from, dir)) = approach(x, free_from, a) else {
            continue;
        };
        let y = out.get_or_insert_with(|| x.to_vec());
        stretch(x, y, from, a, dir);
        let n_c = ((CREEP_TIME_CONSTANTS * tau / dt).round() as usize).min(b - a);
        for (i, v) in y[a..a + n_c].iter_mut().enumerate() {
            let t = i as f64 * dt / tau;
            // Tapered to zero over the last fifth of the creep where the standstill cuts it short.
            let taper = smoothstep(((n_c - i) as f64 / (0.2 * n_c as f64)).min(1.0));
            *v -= dir * CREEP_MM * (1.0 + t) * (-t).exp() * taper;
        }
        free_from = b + 1;
    }
    out
}

/// The approach to the standstill that starts at sample `a`, from no earlier than `free_from`:
/// where its last [`APPROACH_MM`] begin, and the direction the axis arrives from (past any
/// rounding-level steps before it). `None` for an approach shorter than that (from a
/// standstill a few microns away), which stands as planned.
fn approach(x: &[f64], free_from: usize, a: usize) -> Option<(usize, f64)> {
    let before = x[free_from..a].iter().rev().find(|&&v| (x[a] - v).abs() > STILL_MM)?;
    let reach = |j: usize| (x[a] - x[j]).abs();
    let from = (free_from..a).rev().find(|&j| reach(j) >= APPROACH_MM)? + 1;
    Some((from, sign(x[a] - before)))
}

/// The approach `x[from..a]` in `y` stretched by up to [`CREEP_MM`], monotonically in the
/// farthest distance from the end point seen since (so a slow approach, whose last microns
/// take many periods, never turns back, and one that passes the end point and returns to it is
/// changed continuously).
fn stretch(x: &[f64], y: &mut [f64], from: usize, a: usize, dir: f64) {
    let mut far = 0.0f64;
    for j in (from..a).rev() {
        far = far.max((x[a] - x[j]).abs());
        y[j] -= dir * CREEP_MM * (1.0 - smoothstep(far / APPROACH_MM));
    }
}

/// The desired samples of an axis whose section ends with a stop it then stands at for long
/// (between sections: through dwells and the sections that move the other axes, which the
/// section cannot creep through): the last approach stretched as into a standstill, and the
/// axis standing [`CREEP_MM`] short of the end point from the stop on, the last sample
/// included. With the distance short (the end point less the new end). The tail then ends
/// with the command at the end point and the drive wound towards the approach's breakaway
/// edge as far as the standstill will not wind it (`tail::settle_pinned`, `tail::pin_level`),
/// so that the axis creeps in during the standstill, in the model (`reshape::stand`) as in the
/// machine: both torques pinned to the same edge whatever the stop error was. `None` where the steps written are too coarse, or there is no approach.
pub(crate) fn short_of_end(x: &[f64], m: &AxisModel, resolution_mm: f64) -> Option<(Vec<f64>, f64)> {
    if m.ki <= 0.0 || m.kp <= 0.0 || x.len() < 3 || resolution_mm > MAX_RESOLUTION_MM {
        return None;
    }
    let end = x[x.len() - 1];
    let a = super::kin::motion_end(x);
    if a == 0 || a >= x.len() {
        return None;
    }
    let (from, dir) = approach(x, 0, a)?;
    let mut y = x.to_vec();
    stretch(x, &mut y, from, a, dir);
    for v in &mut y[a..] {
        *v = end - dir * CREEP_MM;
    }
    Some((y, dir * CREEP_MM))
}

/// The quintic smoothstep on [0, 1]: 0 to 1 with zero first and second derivatives at both ends.
fn smoothstep(s: f64) -> f64 {
    let s = s.clamp(0.0, 1.0);
    s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn machine() -> AxisModel {
        AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 }
    }

    #[test]
    fn a_long_standstill_is_reached_short_and_crept_into() {
        let dt = 1e-3;
        // 0 -> 1 mm, 20 s standing, back to 0.
        let mut x: Vec<f64> = (0..=100).map(|k| smoothstep(k as f64 / 100.0)).collect();
        x.extend(std::iter::repeat_n(1.0, 20_000));
        x.extend((0..=100).map(|k| 1.0 - smoothstep(k as f64 / 100.0)));
        let y = into_standstills(&x, dt, &machine(), 1e-4).expect("a long standstill");
        assert_eq!(y[0], x[0]);
        assert_eq!(y.last(), x.last());
        // Short of the end point by the creep's distance where the standstill begins, never past it.
        assert!((y[100] - (1.0 - CREEP_MM)).abs() < 1e-12);
        assert!(y.iter().skip(50).take(20_000).all(|&v| v <= 1.0));
        // Creeping in: never backwards, in by ten time constants.
        assert!(y[100..10_100].windows(2).all(|w| w[1] >= w[0]));
        assert_eq!(y[10_100], 1.0);
        // Unchanged before the approach and after the creep.
        assert_eq!(&y[..50], &x[..50]);
        assert_eq!(&y[10_100..], &x[10_100..]);
    }

    #[test]
    fn an_approach_that_passes_the_end_point_and_returns_is_changed_continuously() {
        let dt = 1e-3;
        // From 20 um below the end point to 2 um past it and back (the end of a G2 whose axis
        // turns just before its end point), then 5 s standing, then a move on.
        let (p, h, l): (f64, f64, f64) = (10.0, 2e-3, 2e-2);
        let sigma = 1.0 / (1.0 + (h / (h + l)).sqrt());
        let mut x: Vec<f64> = (0..=400).map(|k| p + h - (h + l) * (1.0 - k as f64 / 400.0 / sigma).powi(2)).collect();
        x[400] = p;
        x.extend(std::iter::repeat_n(p, 5_000));
        x.extend((1..=100).map(|k| p + smoothstep(k as f64 / 100.0)));
        let y = into_standstills(&x, dt, &machine(), 1e-4).expect("a long standstill");
        // No step of the change beyond what its smoothstep takes over a period.
        let worst = (1..x.len()).map(|k| ((y[k] - x[k]) - (y[k - 1] - x[k - 1])).abs()).fold(0.0, f64::max);
        assert!(worst < 0.05 * CREEP_MM, "the change steps by {worst} mm");
        // It arrives moving down (past the end point and back): short of it is above it.
        assert!(y[401] > p);
    }

    #[test]
    fn the_last_stop_of_a_section_is_reached_short() {
        // 0 -> 1 mm, stopping at the section's end.
        let mut x: Vec<f64> = (0..=100).map(|k| smoothstep(k as f64 / 100.0)).collect();
        x.extend(std::iter::repeat_n(1.0, 3));
        let (y, c) = short_of_end(&x, &machine(), 1e-4).expect("an approach");
        assert_eq!(c, CREEP_MM);
        // Standing short from the stop on, the last sample included; the approach never past it.
        assert!(y[100..].iter().all(|&v| (v - (1.0 - CREEP_MM)).abs() < 1e-12));
        assert!(y.iter().all(|&v| v <= 1.0 - CREEP_MM + 1e-12));
        assert!(y.windows(2).all(|w| w[1] >= w[0]));
        assert_eq!(&y[..50], &x[..50]);
        // Not where the steps written would round it away, nor without an integrator.
        assert_eq!(short_of_end(&x, &machine(), 2.54e-3), None);
        assert_eq!(short_of_end(&x, &AxisModel { ki: 0.0, ..machine() }, 1e-4), None);
    }

    #[test]
    fn short_standstills_and_drives_without_integrator_are_left_alone() {
        let dt = 1e-3;
        let mut x: Vec<f64> = (0..=100).map(|k| smoothstep(k as f64 / 100.0)).collect();
        x.extend(std::iter::repeat_n(1.0, 2_000));
        x.push(0.9);
        assert_eq!(into_standstills(&x, dt, &machine(), 1e-4), None);
        x.splice(101..101, std::iter::repeat_n(1.0, 20_000));
        assert_eq!(into_standstills(&x, dt, &AxisModel { ki: 0.0, ..machine() }, 0.0), None);
        // A standstill the section ends with is crept into too, and ends at the end point.
        x.truncate(20_000);
        let y = into_standstills(&x, dt, &machine(), 1e-4).expect("a long standstill at the end");
        assert_eq!(y.last(), x.last());
        assert!(y[101] < 1.0);
    }
}
