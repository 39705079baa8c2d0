//! Friction samples from a sensor log (the paper's eq. 10): the measured position differentiated
//! by a Savitzky-Golay filter, samples that carry no slip friction left out, then
//! T_f,k = ka kt u_k - (J xddot_k + B xdot_k) / rg at omega_k = xdot_k / rg.
//!
//! Why Savitzky-Golay: the position is quantised at the encoder resolution q (0.1 um at 1 ms),
//! so a plain second difference has an error of up to 2 q / dt^2 = 200 mm/s^2 per sample. A
//! local polynomial fit over a window of 2M + 1 samples (Savitzky-Golay) is a linear filter
//! whose noise gain is known in closed form, so the window can be chosen from q and dt alone;
//! with a quartic the bias is that of the sixth derivative only (the cubic and quintic terms
//! cancel on a symmetric window), and the fit's own residual tells whether the polynomial
//! followed the motion inside the window. A smoothing spline would need a smoothing parameter
//! tuned to the same noise and gives no per-sample check; the filter is also a plain
//! convolution, fast on a 60 s log.
//!
//! Which samples are left out (each one counted in [`Selection`]):
//! - `edge`: the first and last M samples, whose window is incomplete;
//! - `slow`: |xdot| below a few encoder counts per window (standstill and sticking phases,
//!   where the friction is static, not the slip curve);
//! - `reversal`: within 2M samples of where the smoothed velocity changes sign or drops to
//!   `slow` (the friction jumps there, so xddot is discontinuous and no polynomial fits it);
//! - `misfit`: the window's fit residual exceeds what quantisation alone explains (a fast
//!   transient, e.g. the start of an acceleration, that the polynomial cannot follow: its
//!   xddot would be biased).

use nalgebra::DMatrix;

use crate::servo::AxisModel;

/// Degree of the local polynomial.
pub const ORDER: usize = 4;
/// Target standard deviation of the quantisation noise in the estimated xddot, mm/s^2 (the
/// same window serves the J regression of snn::identify: a narrower one, noisier but less
/// smoothed, made J worse, not better, on the twin's logs).
pub const ACC_NOISE_MM_S2: f64 = 2.0;
/// A window's residual RMS may be this many times the RMS of uniform quantisation (q / sqrt 12).
pub const MISFIT_FACTOR: f64 = 2.0;

/// The filter for one window: derivative weights and an orthonormal basis of the polynomials.
#[derive(Clone, Debug, PartialEq)]
pub struct SavitzkyGolay {
    /// Half-width M: the window is 2M + 1 samples.
    pub half: usize,
    /// Weights of the first and second derivative at the centre, per sample and per sample^2.
    d1: Vec<f64>,
    d2: Vec<f64>,
    /// Orthonormal columns spanning the polynomials up to ORDER on the window, row-major by sample.
    basis: Vec<[f64; ORDER + 1]>,
}

impl SavitzkyGolay {
    pub fn new(half: usize) -> Self {
        let n = 2 * half + 1;
        let m = half as f64;
        let v = DMatrix::from_fn(n, ORDER + 1, |k, i| ((k as f64 - m) / m).powi(i as i32));
        let vtv = v.tr_mul(&v);
        let inv = vtv.try_inverse().expect("Vandermonde of distinct points has full rank");
        let rows = inv * v.transpose();
        let d1 = (0..n).map(|k| rows[(1, k)] / m).collect();
        let d2 = (0..n).map(|k| 2.0 * rows[(2, k)] / (m * m)).collect();
        let q = v.qr().q();
        let basis = (0..n)
            .map(|k| {
                let mut r = [0.0; ORDER + 1];
                for (i, ri) in r.iter_mut().enumerate() {
                    *ri = q[(k, i)];
                }
                r
            })
            .collect();
        SavitzkyGolay { half, d1, d2, basis }
    }

    /// Noise gain of the second derivative: the xddot noise is q / sqrt(12) times this / dt^2.
    pub fn d2_gain(&self) -> f64 {
        self.d2.iter().map(|w| w * w).sum::<f64>().sqrt()
    }

    /// The smallest window whose xddot noise from quantisation at `encoder_mm` is within
    /// `acc_noise_mm_s2` (normally [`ACC_NOISE_MM_S2`]).
    pub fn for_encoder(encoder_mm: f64, period_s: f64, acc_noise_mm_s2: f64) -> Self {
        let sigma = encoder_mm / 12f64.sqrt();
        let mut half = ORDER;
        loop {
            let sg = SavitzkyGolay::new(half);
            if sigma * sg.d2_gain() / (period_s * period_s) <= acc_noise_mm_s2 || half >= 500 {
                return sg;
            }
            half += 1 + half / 8;
        }
    }
}

/// The encoder resolution seen in a position record: the smallest non-zero first or second
/// difference between samples (an upper bound of the true resolution: at a speed that is not
/// a whole number of counts per sample the second differences are single counts), at least
/// 1 nm.
pub fn encoder_step(pos: &[f64]) -> f64 {
    let first = pos.windows(2).map(|w| (w[1] - w[0]).abs());
    let second = pos.windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]).abs());
    let step = first.chain(second).filter(|&d| d > 1e-9).fold(f64::INFINITY, f64::min);
    if step.is_finite() { step.max(1e-6) } else { 1e-6 }
}

/// Velocity (mm/s), acceleration (mm/s^2) and fit residual RMS (mm) at every sample; zero on
/// the M samples at each end.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Derivatives {
    pub xdot: Vec<f64>,
    pub xddot: Vec<f64>,
    pub misfit: Vec<f64>,
}

pub fn differentiate(pos: &[f64], period_s: f64, sg: &SavitzkyGolay) -> Derivatives {
    let n = pos.len();
    let m = sg.half;
    let mut d = Derivatives { xdot: vec![0.0; n], xddot: vec![0.0; n], misfit: vec![0.0; n] };
    if n < 2 * m + 1 {
        return d;
    }
    let dof = (2 * m + 1 - (ORDER + 1)) as f64;
    for k in m..n - m {
        let w = &pos[k - m..=k + m];
        let centre = pos[k];
        let (mut v, mut a, mut yy) = (0.0, 0.0, 0.0);
        let mut proj = [0.0; ORDER + 1];
        for (j, &y) in w.iter().enumerate() {
            let y = y - centre;
            v += sg.d1[j] * y;
            a += sg.d2[j] * y;
            yy += y * y;
            for (p, b) in proj.iter_mut().zip(&sg.basis[j]) {
                *p += b * y;
            }
        }
        let rss = (yy - proj.iter().map(|p| p * p).sum::<f64>()).max(0.0);
        d.xdot[k] = v / period_s;
        d.xddot[k] = a / (period_s * period_s);
        d.misfit[k] = (rss / dof).sqrt();
    }
    d
}

/// Which samples were kept, and why the others were not.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    pub keep: Vec<bool>,
    pub edge: usize,
    pub slow: usize,
    pub reversal: usize,
    pub misfit: usize,
}

impl Selection {
    pub fn used(&self) -> usize {
        self.keep.iter().filter(|&&k| k).count()
    }
}

/// Applies the rules of the module doc to the derivatives of a record of encoder step `q`.
pub fn select(d: &Derivatives, half: usize, q: f64, period_s: f64) -> Selection {
    let n = d.xdot.len();
    let v_min = 3.0 * q / (half as f64 * period_s);
    // -1, 0, +1: direction of motion, 0 for `slow` (and the incomplete edges).
    let dir: Vec<i8> = (0..n)
        .map(|k| {
            let v = d.xdot[k];
            if k < half || k + half >= n || v.abs() < v_min { 0 } else { v.signum() as i8 }
        })
        .collect();
    // Distance (in samples) to the nearest change of `dir`, both ways.
    let mut near = vec![usize::MAX; n];
    let mut last = None;
    for k in 0..n {
        if k > 0 && dir[k] != dir[k - 1] {
            last = Some(k);
        }
        if let Some(l) = last {
            near[k] = k - l;
        }
    }
    let mut next = None;
    for k in (0..n).rev() {
        if k + 1 < n && dir[k] != dir[k + 1] {
            next = Some(k);
        }
        if let Some(l) = next {
            near[k] = near[k].min(l - k);
        }
    }
    let misfit_max = MISFIT_FACTOR * q / 12f64.sqrt();
    let mut s = Selection { keep: vec![false; n], ..Selection::default() };
    for k in 0..n {
        if k < half || k + half >= n {
            s.edge += 1;
        } else if dir[k] == 0 {
            s.slow += 1;
        } else if near[k] <= 2 * half {
            s.reversal += 1;
        } else if d.misfit[k] > misfit_max {
            s.misfit += 1;
        } else {
            s.keep[k] = true;
        }
    }
    s
}

/// Friction samples of one axis: omega (rad/s) and T_f (Nm) where `keep`, eq. 10.
#[allow(non_snake_case)]
pub fn friction_samples(model: &AxisModel, u: &[f64], d: &Derivatives, keep: &[bool]) -> (Vec<f64>, Vec<f64>) {
    let AxisModel { ka, kt, rg, J, B, .. } = *model;
    let mut omega = Vec::new();
    let mut torque = Vec::new();
    for k in 0..u.len() {
        if keep[k] {
            omega.push(d.xdot[k] / rg);
            torque.push(ka * kt * u[k] - (J * d.xddot[k] + B * d.xdot[k]) / rg);
        }
    }
    (omega, torque)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_on_a_quartic() {
        let sg = SavitzkyGolay::new(10);
        let dt = 1e-3;
        let f = |t: f64| 1.0 + 2.0 * t + 3.0 * t * t - 40.0 * t.powi(3) + 50.0 * t.powi(4);
        let pos: Vec<f64> = (0..100).map(|k| f(k as f64 * dt)).collect();
        let d = differentiate(&pos, dt, &sg);
        let t = 50.0 * dt;
        assert!((d.xdot[50] - (2.0 + 6.0 * t - 120.0 * t * t + 200.0 * t.powi(3))).abs() < 1e-8);
        assert!((d.xddot[50] - (6.0 - 240.0 * t + 600.0 * t * t)).abs() < 1e-5);
        assert!(d.misfit[50] < 1e-9);
    }

    #[test]
    fn window_from_the_encoder() {
        let sg = SavitzkyGolay::for_encoder(1e-4, 1e-3, ACC_NOISE_MM_S2);
        let noise = 1e-4 / 12f64.sqrt() * sg.d2_gain() / 1e-6;
        assert!(noise <= ACC_NOISE_MM_S2, "noise {noise}");
        assert!(sg.half >= 8 && sg.half < 40, "half {}", sg.half);
        assert!(SavitzkyGolay::for_encoder(1e-5, 1e-3, ACC_NOISE_MM_S2).half < sg.half);
    }

    #[test]
    fn quantised_ramp_is_kept_reversal_is_not() {
        let q = 1e-4;
        let dt = 1e-3;
        // 10 mm/s forward for 1 s, then back.
        let pos: Vec<f64> = (0..2000)
            .map(|k| {
                let t = k as f64 * dt;
                let x = if t < 1.0 { 10.03 * t } else { 20.06 - 10.03 * t };
                (x / q).round() * q
            })
            .collect();
        let sg = SavitzkyGolay::for_encoder(encoder_step(&pos), dt, ACC_NOISE_MM_S2);
        let d = differentiate(&pos, dt, &sg);
        assert!((encoder_step(&pos) - q).abs() < 1e-9);
        assert!((d.xdot[500] - 10.03).abs() < 0.01 && d.xddot[500].abs() < 10.0);
        let s = select(&d, sg.half, encoder_step(&pos), dt);
        assert!(s.keep[500] && s.keep[1500] && !s.keep[1000]);
        assert!(s.used() > 1600, "used {}", s.used());
    }
}
