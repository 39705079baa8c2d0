//! The one definition of an axis's velocity and acceleration limits on a sampled command, read
//! by `post`'s warnings and by the report alike: the peaks of its first and second differences
//! (at rest before and after it), beyond the limit by more than float noise.

use super::AxisProfile;

/// Relative margin before a limit counts as exceeded (float noise of the differences).
const LIMIT_MARGIN: f64 = 1e-6;

/// The largest first difference of `x` over `dt` (the velocity of period k, ending at sample
/// k + 1) and its k.
pub fn velocity_peak(x: &[f64], dt: f64) -> Option<(usize, f64)> {
    peak_of(|k| (x[k + 1] - x[k]) / dt, x.len().saturating_sub(1))
}

/// The largest second difference of `x` over `dt^2`, at rest before and after `x` (the step
/// into its first period counts), and its sample.
pub fn acceleration_peak(x: &[f64], dt: f64) -> Option<(usize, f64)> {
    let rest = |k: usize| x[k.saturating_sub(1).min(x.len() - 1)];
    peak_of(|k| (rest(k + 2) - 2.0 * rest(k + 1) + rest(k)) / (dt * dt), x.len())
}

/// The index in `0..n` where `f` is largest in magnitude, and its value there.
fn peak_of(f: impl Fn(usize) -> f64, n: usize) -> Option<(usize, f64)> {
    (0..n).map(|k| (k, f(k))).fold(None, |best, (k, v)| match best {
        Some((_, b)) if f64::abs(b) >= v.abs() => best,
        _ => Some((k, v)),
    })
}

impl AxisProfile {
    /// A velocity (mm/s, either sign) beyond the axis's limit.
    pub fn exceeds_velocity(&self, v_mm_s: f64) -> bool {
        v_mm_s.abs() > self.vel_max_mm_s * (1.0 + LIMIT_MARGIN)
    }

    /// An acceleration (mm/s^2, either sign) beyond the axis's limit.
    pub fn exceeds_acceleration(&self, a_mm_s2: f64) -> bool {
        a_mm_s2.abs() > self.acc_max_mm_s2 * (1.0 + LIMIT_MARGIN)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peaks_count_the_steps_from_and_to_rest() {
        // 0, 1, 3 at dt = 1: velocities 1, 2; accelerations from rest 0 -> 0: 0, 1, 1, then the
        // stop after the last sample, -2.
        let x = [0.0, 1.0, 3.0];
        assert_eq!(velocity_peak(&x, 1.0), Some((1, 2.0)));
        assert_eq!(acceleration_peak(&x, 1.0), Some((2, -2.0)));
        assert_eq!(velocity_peak(&[5.0], 1.0), None);
    }
}
