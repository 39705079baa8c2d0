//! One back-propagation network (the paper's BPNN, eq. 9 and 11): one input, one hidden layer
//! of sigmoids, a sigmoid output, inputs and targets normalised into (0, 1). Trained by
//! Levenberg-Marquardt (the default) or by the paper's per-sample gradient steps.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

/// Eq. 11 maps the data range onto (0, 1); we map it onto [NORM_LO, NORM_HI] instead, because a
/// sigmoid output reaches 0 and 1 only at infinite weights: with a margin the extreme targets
/// are reachable with finite weights, and a little extrapolation stays representable.
pub const NORM_LO: f64 = 0.1;
/// Upper end of the normalised range (see [`NORM_LO`]).
pub const NORM_HI: f64 = 0.9;

/// A trained network with its normalisation. `w`, `b`, `v` have one entry per hidden neuron:
/// y = sig(c + sum_j v_j sig(w_j x + b_j)), x and y the normalised input and output.
///
/// The input is normalised after a soft logarithmic warp, s(omega) = sign(omega) omega_scale
/// ln(1 + |omega| / omega_scale) (linear below omega_scale, logarithmic above; omega_scale = 0
/// means no warp, eq. 11 exactly): the Stribeck region is a few percent of the speed range,
/// and linearly normalised it would be squeezed into a sliver of the input that a handful of
/// sigmoids resolve badly (about 15 Nm of error at the dip against under 1 Nm warped).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Bpnn {
    /// Input range [lo, hi] (rad/s) mapped onto [NORM_LO, NORM_HI].
    pub omega_norm: [f64; 2],
    /// Speed (rad/s) above which the input warp is logarithmic; 0: no warp.
    pub omega_scale: f64,
    /// Output range [lo, hi] (Nm) mapped onto [NORM_LO, NORM_HI].
    pub torque_norm: [f64; 2],
    /// Hidden-layer input weights.
    pub w: Vec<f64>,
    /// Hidden-layer biases.
    pub b: Vec<f64>,
    /// Output weights.
    pub v: Vec<f64>,
    /// Output bias.
    pub c: f64,
}

/// How to train a network.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Training {
    /// Levenberg-Marquardt on the sum of squared errors, at most `max_iter` iterations, from
    /// `starts` deterministic initial points (the best is kept).
    LevenbergMarquardt { max_iter: usize, starts: usize },
    /// The paper's training: one gradient step of rate `eta` per sample, `epochs` passes over
    /// the data in a fixed shuffled order.
    Paper { eta: f64, epochs: usize },
}

impl Default for Training {
    fn default() -> Self {
        Training::LevenbergMarquardt { max_iter: 200, starts: 1 }
    }
}

#[inline]
fn sig(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

fn to_norm(x: f64, range: [f64; 2]) -> f64 {
    NORM_LO + (NORM_HI - NORM_LO) * (x - range[0]) / (range[1] - range[0])
}

fn from_norm(y: f64, range: [f64; 2]) -> f64 {
    range[0] + (y - NORM_LO) * (range[1] - range[0]) / (NORM_HI - NORM_LO)
}

/// A small seeded generator (splitmix64): the initial weights are the same on every run.
#[derive(Clone, Debug)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

impl Bpnn {
    /// Number of hidden neurons.
    pub fn hidden(&self) -> usize {
        self.w.len()
    }

    /// The network's output in Nm at `omega` (rad/s), with no clamping of the input.
    pub fn eval(&self, omega: f64) -> f64 {
        from_norm(self.eval_norm(self.input(omega)), self.torque_norm)
    }

    /// The normalised input of `omega`.
    fn input(&self, omega: f64) -> f64 {
        let s = |o: f64| warp(o, self.omega_scale);
        to_norm(s(omega), [s(self.omega_norm[0]), s(self.omega_norm[1])])
    }

    fn eval_norm(&self, x: f64) -> f64 {
        let mut z = self.c;
        for j in 0..self.w.len() {
            z += self.v[j] * sig(self.w[j] * x + self.b[j]);
        }
        sig(z)
    }

    /// Trains a network of `hidden` neurons on (omega, torque) pairs. Deterministic from `seed`.
    /// Needs at least two distinct omegas and torques (checked by the caller).
    pub fn train(omega: &[f64], torque: &[f64], hidden: usize, training: Training, seed: u64) -> Bpnn {
        let omega_norm = range_of(omega);
        let torque_norm = range_of(torque);
        let omega_scale = WARP_FRACTION * omega_norm[0].abs().max(omega_norm[1].abs());
        let shell = Bpnn { omega_norm, omega_scale, torque_norm, w: Vec::new(), b: Vec::new(), v: Vec::new(), c: 0.0 };
        let x: Vec<f64> = omega.iter().map(|&o| shell.input(o)).collect();
        let t: Vec<f64> = torque.iter().map(|&f| to_norm(f, torque_norm)).collect();
        let mut rng = SplitMix64::new(seed);
        let params = match training {
            Training::LevenbergMarquardt { max_iter, starts } => {
                let (x, t, wt) = bins(&x, &t);
                let mut best: Option<(f64, Vec<f64>)> = None;
                for _ in 0..starts.max(1) {
                    let p0 = initial(&x, &t, hidden, &mut rng);
                    let (cost, p) = levenberg_marquardt(&x, &t, &wt, hidden, p0, max_iter);
                    if best.as_ref().is_none_or(|(c, _)| cost < *c) {
                        best = Some((cost, p));
                    }
                }
                best.map(|(_, p)| p).unwrap_or_default()
            }
            Training::Paper { eta, epochs } => {
                let p0 = random_initial(hidden, &mut rng);
                paper_gradient(&x, &t, hidden, p0, eta, epochs, &mut rng)
            }
        };
        Bpnn {
            w: params[..hidden].to_vec(),
            b: params[hidden..2 * hidden].to_vec(),
            v: params[2 * hidden..3 * hidden].to_vec(),
            c: params[3 * hidden],
            ..shell
        }
    }
}

/// omega_scale as a fraction of the largest trained speed.
const WARP_FRACTION: f64 = 0.02;
/// Bins of the normalised input for Levenberg-Marquardt.
const BINS: usize = 2000;

fn warp(omega: f64, scale: f64) -> f64 {
    if scale > 0.0 { omega.signum() * scale * (omega.abs() / scale).ln_1p() } else { omega }
}

/// The data averaged in [`BINS`] equal bins of the normalised input: (mean x, mean t, count).
/// Least squares on the bin means weighted by their counts is least squares on the samples
/// up to the spread within a bin (a bin is 0.04 % of the input range, where the curve is
/// straight): the same fit at a fraction of the cost on a long log.
fn bins(x: &[f64], t: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let mut sx = vec![0.0; BINS];
    let mut st = vec![0.0; BINS];
    let mut n = vec![0.0; BINS];
    for (&xk, &tk) in x.iter().zip(t) {
        let i = (((xk - NORM_LO) / (NORM_HI - NORM_LO) * BINS as f64) as usize).min(BINS - 1);
        sx[i] += xk;
        st[i] += tk;
        n[i] += 1.0;
    }
    let keep: Vec<usize> = (0..BINS).filter(|&i| n[i] > 0.0).collect();
    (
        keep.iter().map(|&i| sx[i] / n[i]).collect(),
        keep.iter().map(|&i| st[i] / n[i]).collect(),
        keep.iter().map(|&i| n[i]).collect(),
    )
}

/// [min, max] of the data, widened when degenerate so that the normalisation is defined.
fn range_of(v: &[f64]) -> [f64; 2] {
    let lo = v.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if hi > lo { [lo, hi] } else { [lo - 0.5, lo + 0.5] }
}

// Parameter layout: [w_0..w_n, b_0..b_n, v_0..v_n, c].
fn forward(p: &[f64], n: usize, x: f64, h: &mut [f64]) -> f64 {
    let mut z = p[3 * n];
    for j in 0..n {
        h[j] = sig(p[j] * x + p[n + j]);
        z += p[2 * n + j] * h[j];
    }
    sig(z)
}

fn logit(y: f64) -> f64 {
    let y = y.clamp(1e-6, 1.0 - 1e-6);
    (y / (1.0 - y)).ln()
}

/// Hidden sigmoids with their centres spread over the input range (random slopes and
/// jitter from the generator), then the output layer solved by linear least squares on the
/// logit of the targets: LM starts near a good fit instead of at a random point.
fn initial(x: &[f64], t: &[f64], n: usize, rng: &mut SplitMix64) -> Vec<f64> {
    let mut p = vec![0.0; 3 * n + 1];
    for j in 0..n {
        let centre = NORM_LO + (NORM_HI - NORM_LO) * (j as f64 + 0.2 + 0.6 * rng.unit()) / n as f64;
        let slope = (4.0 + 12.0 * rng.unit()) * n as f64 * if rng.unit() < 0.5 { -1.0 } else { 1.0 };
        p[j] = slope;
        p[n + j] = -slope * centre;
    }
    // Output layer: minimise |H v + c - logit(t)|^2 (ridge-damped for collinear features).
    let m = x.len();
    let mut a = DMatrix::<f64>::zeros(m, n + 1);
    let mut rhs = DVector::<f64>::zeros(m);
    for k in 0..m {
        for j in 0..n {
            a[(k, j)] = sig(p[j] * x[k] + p[n + j]);
        }
        a[(k, n)] = 1.0;
        rhs[k] = logit(t[k]);
    }
    let mut ata = a.tr_mul(&a);
    for i in 0..=n {
        ata[(i, i)] += 1e-6 * m as f64;
    }
    let atb = a.tr_mul(&rhs);
    if let Some(sol) = ata.cholesky().map(|c| c.solve(&atb)) {
        for j in 0..n {
            p[2 * n + j] = sol[j];
        }
        p[3 * n] = sol[n];
    }
    p
}

fn random_initial(n: usize, rng: &mut SplitMix64) -> Vec<f64> {
    (0..3 * n + 1).map(|_| rng.unit() - 0.5).collect()
}

fn cost_of(x: &[f64], t: &[f64], wt: &[f64], n: usize, p: &[f64], h: &mut [f64]) -> f64 {
    (0..x.len()).map(|k| wt[k] * (forward(p, n, x[k], h) - t[k]).powi(2)).sum::<f64>() * 0.5
}

/// Levenberg-Marquardt with Marquardt's diagonal scaling on the sum of squares weighted by
/// `wt`; returns (final cost, parameters).
fn levenberg_marquardt(
    x: &[f64],
    t: &[f64],
    wt: &[f64],
    n: usize,
    mut p: Vec<f64>,
    max_iter: usize,
) -> (f64, Vec<f64>) {
    let np = 3 * n + 1;
    let m = x.len();
    let mut h = vec![0.0; n];
    let mut jac = DMatrix::<f64>::zeros(m, np);
    let mut r = DVector::<f64>::zeros(m);
    let mut cost = cost_of(x, t, wt, n, &p, &mut h);
    let mut lambda = 1e-3;
    let mut stalls = 0;
    for _ in 0..max_iter {
        for k in 0..m {
            let y = forward(&p, n, x[k], &mut h);
            let sw = wt[k].sqrt();
            r[k] = sw * (y - t[k]);
            let dy = sw * y * (1.0 - y);
            for j in 0..n {
                let dh = dy * p[2 * n + j] * h[j] * (1.0 - h[j]);
                jac[(k, j)] = dh * x[k];
                jac[(k, n + j)] = dh;
                jac[(k, 2 * n + j)] = dy * h[j];
            }
            jac[(k, 3 * n)] = dy;
        }
        let jtj = jac.tr_mul(&jac);
        let g = jac.tr_mul(&r);
        let mut accepted = false;
        while lambda < 1e12 {
            let mut a = jtj.clone();
            for i in 0..np {
                a[(i, i)] += lambda * (jtj[(i, i)] + 1e-12);
            }
            let Some(chol) = a.cholesky() else {
                lambda *= 4.0;
                continue;
            };
            let step = chol.solve(&g);
            let trial: Vec<f64> = p.iter().zip(step.iter()).map(|(pi, si)| pi - si).collect();
            let c = cost_of(x, t, wt, n, &trial, &mut h);
            if c < cost {
                let gain = (cost - c) / cost.max(f64::MIN_POSITIVE);
                p = trial;
                cost = c;
                lambda = (lambda / 3.0).max(1e-12);
                accepted = true;
                stalls = if gain < 1e-7 { stalls + 1 } else { 0 };
                break;
            }
            lambda *= 4.0;
        }
        if !accepted || stalls >= 3 {
            break;
        }
    }
    (cost, p)
}

/// The paper's training: back-propagation, one gradient step per sample.
fn paper_gradient(
    x: &[f64],
    t: &[f64],
    n: usize,
    mut p: Vec<f64>,
    eta: f64,
    epochs: usize,
    rng: &mut SplitMix64,
) -> Vec<f64> {
    let mut order: Vec<usize> = (0..x.len()).collect();
    for i in (1..order.len()).rev() {
        order.swap(i, (rng.next_u64() % (i as u64 + 1)) as usize);
    }
    let mut h = vec![0.0; n];
    for _ in 0..epochs {
        for &k in &order {
            let y = forward(&p, n, x[k], &mut h);
            let delta = (y - t[k]) * y * (1.0 - y);
            for j in 0..n {
                let dh = delta * p[2 * n + j] * h[j] * (1.0 - h[j]);
                p[2 * n + j] -= eta * delta * h[j];
                p[j] -= eta * dh * x[k];
                p[n + j] -= eta * dh;
            }
            p[3 * n] -= eta * delta;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    fn fit_rms(net: &Bpnn, f: impl Fn(f64) -> f64, lo: f64, hi: f64) -> f64 {
        let n = 400;
        let s: f64 = (0..=n)
            .map(|i| {
                let o = lo + (hi - lo) * i as f64 / n as f64;
                (net.eval(o) - f(o)).powi(2)
            })
            .sum();
        (s / (n + 1) as f64).sqrt()
    }

    fn data(f: impl Fn(f64) -> f64, lo: f64, hi: f64, m: usize) -> (Vec<f64>, Vec<f64>) {
        let o: Vec<f64> = (0..m).map(|i| lo + (hi - lo) * i as f64 / (m - 1) as f64).collect();
        let t = o.iter().map(|&o| f(o)).collect();
        (o, t)
    }

    #[test]
    fn splitmix_is_deterministic() {
        let mut a = SplitMix64::new(7);
        let mut b = SplitMix64::new(7);
        assert_eq!(a.next_u64(), b.next_u64());
        assert!((0..1000).map(|_| a.unit()).all(|u| (0.0..1.0).contains(&u)));
    }

    #[test]
    fn lm_fits_a_smooth_friction_branch() {
        let f = |o: f64| 500.0 + 100.0 * (-(o / 1000.0_f64).powi(2)).exp() + 0.05 * o;
        let (o, t) = data(f, 20.0, 30000.0, 3000);
        let net = Bpnn::train(&o, &t, 8, Training::default(), 1);
        let rms = fit_rms(&net, f, 20.0, 30000.0);
        assert!(rms < 1.0, "rms {rms}");
        assert_eq!(net, Bpnn::train(&o, &t, 8, Training::default(), 1));
    }

    #[test]
    fn paper_training_improves_with_epochs() {
        let f = |o: f64| 500.0 + 0.05 * o;
        let (o, t) = data(f, 0.0, 30000.0, 200);
        let rms = |epochs| fit_rms(&Bpnn::train(&o, &t, 4, Training::Paper { eta: 0.6, epochs }, 1), f, 0.0, 30000.0);
        let (early, late) = (rms(2), rms(300));
        assert!(late < early / 3.0, "rms {early} after 2 epochs, {late} after 300");
    }
}
