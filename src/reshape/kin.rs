//! Kinematics of the desired samples: derivatives by central differences and where the
//! motion of a section ends.

/// Sample `k` of `x`, continued at rest before the first and after the last sample.
fn at(x: &[f64], k: isize) -> f64 {
    x[k.clamp(0, x.len() as isize - 1) as usize]
}

/// Velocities at the samples by central differences (the plan is exact: no noise to filter).
pub(crate) fn velocities(x: &[f64], dt: f64) -> Vec<f64> {
    (0..x.len() as isize).map(|k| (at(x, k + 1) - at(x, k - 1)) / (2.0 * dt)).collect()
}

/// Accelerations at the samples by central second differences.
pub(crate) fn accelerations(x: &[f64], dt: f64) -> Vec<f64> {
    (0..x.len() as isize).map(|k| (at(x, k + 1) - 2.0 * at(x, k) + at(x, k - 1)) / (dt * dt)).collect()
}

/// The first index from which every sample equals the last one: the axis stands from there.
pub(crate) fn motion_end(x: &[f64]) -> usize {
    let Some(&last) = x.last() else {
        return 0;
    };
    x.iter().rposition(|&v| v != last).map_or(0, |k| k + 1)
}

/// Sign of a value as -1, 0 or +1.
pub(crate) fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derivatives_of_a_parabola_are_exact_inside() {
        let dt = 1e-3;
        let x: Vec<f64> = (0..10).map(|k| 1500.0 * (k as f64 * dt).powi(2)).collect();
        let v = velocities(&x, dt);
        let a = accelerations(&x, dt);
        assert!((v[5] - 3000.0 * 5.0 * dt).abs() < 1e-9);
        assert!((a[5] - 3000.0).abs() < 1e-6);
    }

    #[test]
    fn motion_end_finds_the_first_standing_sample() {
        assert_eq!(motion_end(&[0.0, 1.0, 2.0, 2.0, 2.0]), 2);
        assert_eq!(motion_end(&[0.0, 1.0]), 1);
        assert_eq!(motion_end(&[3.0, 3.0]), 0);
        assert_eq!(motion_end(&[]), 0);
    }
}
