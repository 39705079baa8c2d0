//! The structured neural network (SNN) of the paper's section 3: one small back-propagation
//! network per speed interval between friction jump points. Knows nothing of G-code.
//!
//! Stored in the profile as the `[axes.A.friction]` table:
//!
//! ```toml
//! [axes.x.friction]
//! jumps = [0.0]                 # jump points, rad/s, ascending: len(pieces) = len(jumps) + 1
//!
//! [[axes.x.friction.pieces]]    # piece 0: omega < jumps[0]; piece i: jumps[i-1] < omega < jumps[i]
//! omega_range = [-29990.0, -12.5]  # speeds of the training data, rad/s (evaluation is clamped to it)
//! samples = 24133                  # training samples
//! rms_nm = 1.9                     # fit error against the training data, Nm
//! max_err_nm = 11.0
//!
//! [axes.x.friction.pieces.net]     # the BPNN (see bpnn.rs): y = sig(c + sum v_j sig(w_j x + b_j))
//! omega_norm = [-29990.0, -12.5]   # input range mapped onto [0.1, 0.9]
//! torque_norm = [-2099.0, -598.0]  # output range mapped onto [0.1, 0.9]
//! w = [...]
//! b = [...]
//! v = [...]
//! c = 0.4
//! ```

pub mod bpnn;
pub mod data;
pub mod identify;
pub mod plot;
pub mod synth;

use std::sync::atomic::{AtomicU64, Ordering};

use serde::{Deserialize, Serialize};

use crate::servo::Friction;
pub use bpnn::{Bpnn, Training};

/// A trained friction model of one axis, as stored in the profile's `[axes.A.friction]` table.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, try_from = "RawSnn")]
pub struct Snn {
    /// Jump points of the friction curve, rad/s, ascending.
    pub jumps: Vec<f64>,
    /// The longest standstill in the training log after which the axis moved again, s
    /// (written by `train`; `post` warns where a job stands longer before a take-off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub standstill_max_s: Option<f64>,
    /// One piece per interval between jumps, in ascending order of speed.
    pub pieces: Vec<Piece>,
    #[serde(skip)]
    clamps: ClampCounter,
}

/// One interval of the SNN and the network that covers it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Piece {
    /// [min, max] of the training data's omega, rad/s: the network is trusted only here.
    pub omega_range: [f64; 2],
    /// Number of training samples.
    pub samples: u64,
    /// RMS of the fit against its training data, Nm.
    pub rms_nm: f64,
    /// Largest fit error against its training data, Nm.
    pub max_err_nm: f64,
    pub net: Bpnn,
}

/// The same fields, checked before they become an [`Snn`].
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSnn {
    jumps: Vec<f64>,
    #[serde(default)]
    standstill_max_s: Option<f64>,
    pieces: Vec<Piece>,
}

impl TryFrom<RawSnn> for Snn {
    type Error = String;
    fn try_from(raw: RawSnn) -> Result<Snn, String> {
        if let Some(s) = raw.standstill_max_s
            && !(s >= 0.0 && s.is_finite())
        {
            return Err(format!("friction: standstill_max_s must be a number of seconds >= 0, found {s}"));
        }
        let snn = Snn {
            jumps: raw.jumps,
            standstill_max_s: raw.standstill_max_s,
            pieces: raw.pieces,
            clamps: ClampCounter::default(),
        };
        snn.check()?;
        Ok(snn)
    }
}

/// Counts of clamped evaluations: `outer` beyond the fastest trained speed of either direction
/// (the job is faster than the log), `inner` between a jump and the slowest trained speed
/// (expected near every reversal).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ClampCounts {
    pub inner: u64,
    pub outer: u64,
}

/// Atomic so that a profile can be shared by threads; equal whatever the counts.
#[derive(Debug, Default)]
struct ClampCounter {
    inner: AtomicU64,
    outer: AtomicU64,
}

impl Clone for ClampCounter {
    fn clone(&self) -> Self {
        ClampCounter::default()
    }
}

impl PartialEq for ClampCounter {
    fn eq(&self, _: &Self) -> bool {
        true
    }
}

impl Snn {
    /// Builds an SNN from its pieces; checks the same rules as loading from a profile.
    pub fn new(jumps: Vec<f64>, pieces: Vec<Piece>) -> Result<Snn, String> {
        Snn::try_from(RawSnn { jumps, standstill_max_s: None, pieces })
    }

    fn check(&self) -> Result<(), String> {
        if self.pieces.len() != self.jumps.len() + 1 {
            return Err(format!(
                "friction: {} jump point(s) need {} pieces, found {}",
                self.jumps.len(),
                self.jumps.len() + 1,
                self.pieces.len()
            ));
        }
        if self.jumps.windows(2).any(|w| w[0] >= w[1]) || self.jumps.iter().any(|j| !j.is_finite()) {
            return Err("friction: `jumps` must be finite and strictly ascending".into());
        }
        for (i, p) in self.pieces.iter().enumerate() {
            let n = p.net.w.len();
            if n == 0 || p.net.b.len() != n || p.net.v.len() != n {
                return Err(format!("friction: piece {i}: `w`, `b` and `v` must have the same, non-zero length"));
            }
            let finite = p.net.w.iter().chain(&p.net.b).chain(&p.net.v).all(|x| x.is_finite()) && p.net.c.is_finite();
            if !finite {
                return Err(format!("friction: piece {i}: the network weights must be finite numbers"));
            }
            for (key, r) in
                [("omega_range", p.omega_range), ("omega_norm", p.net.omega_norm), ("torque_norm", p.net.torque_norm)]
            {
                if r[0] >= r[1] || !r[0].is_finite() || !r[1].is_finite() {
                    return Err(format!("friction: piece {i}: `{key}` must be [min, max] with min < max"));
                }
            }
            let (lo, hi) = self.interval(i);
            if p.omega_range[0] < lo || p.omega_range[1] > hi {
                return Err(format!("friction: piece {i}: `omega_range` leaves the interval between its jump points"));
            }
        }
        Ok(())
    }

    /// The open interval of piece `i` between its jump points.
    pub fn interval(&self, i: usize) -> (f64, f64) {
        let lo = if i == 0 { f64::NEG_INFINITY } else { self.jumps[i - 1] };
        let hi = self.jumps.get(i).copied().unwrap_or(f64::INFINITY);
        (lo, hi)
    }

    /// The piece whose interval holds `omega` (a speed exactly at a jump goes to the piece
    /// above it).
    fn piece_of(&self, omega: f64) -> usize {
        self.jumps.partition_point(|&j| j <= omega)
    }

    /// [slowest, fastest] trained omega over all pieces, rad/s.
    pub fn trained_range(&self) -> [f64; 2] {
        let lo = self.pieces.iter().map(|p| p.omega_range[0]).fold(f64::INFINITY, f64::min);
        let hi = self.pieces.iter().map(|p| p.omega_range[1]).fold(f64::NEG_INFINITY, f64::max);
        [lo, hi]
    }

    /// The network's value at `omega` clamped into its piece's trained range, and whether the
    /// clamp was an outer (beyond the trained speeds) or inner one.
    fn eval_clamped(&self, omega: f64) -> (f64, Option<bool>) {
        let p = &self.pieces[self.piece_of(omega)];
        let [lo, hi] = p.omega_range;
        let [glo, ghi] = self.trained_range();
        let clamp = if omega < lo {
            Some(omega < glo)
        } else if omega > hi {
            Some(omega > ghi)
        } else {
            None
        };
        (p.net.eval(omega.clamp(lo, hi)), clamp)
    }

    /// Clamped evaluations counted since the last reset.
    pub fn clamp_counts(&self) -> ClampCounts {
        ClampCounts {
            inner: self.clamps.inner.load(Ordering::Relaxed),
            outer: self.clamps.outer.load(Ordering::Relaxed),
        }
    }

    pub fn reset_clamp_counts(&self) {
        self.clamps.inner.store(0, Ordering::Relaxed);
        self.clamps.outer.store(0, Ordering::Relaxed);
    }
}

impl Friction for Snn {
    /// T_f(omega): the network of omega's piece, clamped to the piece's trained range (and the
    /// clamp counted); 0 at rest.
    fn torque(&self, omega: f64) -> f64 {
        if omega == 0.0 || self.pieces.is_empty() {
            return 0.0;
        }
        let (t, clamp) = self.eval_clamped(omega);
        match clamp {
            Some(true) => self.clamps.outer.fetch_add(1, Ordering::Relaxed),
            Some(false) => self.clamps.inner.fetch_add(1, Ordering::Relaxed),
            None => 0,
        };
        t
    }

    /// On the branch of `dir` past omega = 0: the inner edge's value held (not counted).
    fn torque_branch(&self, omega: f64, dir: f64) -> f64 {
        if omega * dir > 0.0 {
            self.torque(omega)
        } else if self.pieces.is_empty() {
            0.0
        } else {
            self.eval_clamped(dir.signum() * f64::MIN_POSITIVE).0
        }
    }

    /// The learned curve's limit at omega -> 0 in direction `dir`: the value at the inner edge
    /// of the piece next to zero on that side (not counted as a clamp).
    fn breakaway(&self, dir: f64) -> f64 {
        if self.pieces.is_empty() {
            return 0.0;
        }
        let omega = if dir < 0.0 { -f64::MIN_POSITIVE } else { f64::MIN_POSITIVE };
        self.eval_clamped(omega).0.abs()
    }
}

/// How to build an SNN from friction samples.
#[derive(Clone, Debug, PartialEq)]
pub struct SnnConfig {
    /// Jump points, rad/s, ascending (default: one at omega = 0).
    pub jumps: Vec<f64>,
    /// Hidden neurons of each piece's network.
    pub hidden: usize,
    pub training: Training,
    pub seed: u64,
    /// Fewest samples a piece may be trained on.
    pub min_samples: usize,
}

impl Default for SnnConfig {
    fn default() -> Self {
        SnnConfig { jumps: vec![0.0], hidden: 8, training: Training::default(), seed: 0x5EED, min_samples: 50 }
    }
}

/// Fit statistics of a network against (omega, torque) data: (RMS, max abs error), Nm.
pub fn fit_error(f: impl Fn(f64) -> f64, omega: &[f64], torque: &[f64]) -> (f64, f64) {
    let mut sum = 0.0;
    let mut max: f64 = 0.0;
    for (&o, &t) in omega.iter().zip(torque) {
        let e = f(o) - t;
        sum += e * e;
        max = max.max(e.abs());
    }
    ((sum / omega.len().max(1) as f64).sqrt(), max)
}

/// Trains one BPNN per interval between the jump points, each on its own samples. Fails
/// (naming the interval) when an interval has fewer than `min_samples` samples.
pub fn train(omega: &[f64], torque: &[f64], config: &SnnConfig) -> Result<Snn, String> {
    let n_pieces = config.jumps.len() + 1;
    let mut split: Vec<(Vec<f64>, Vec<f64>)> = vec![(Vec::new(), Vec::new()); n_pieces];
    let shell = Snn {
        jumps: config.jumps.clone(),
        standstill_max_s: None,
        pieces: Vec::new(),
        clamps: ClampCounter::default(),
    };
    for (&o, &t) in omega.iter().zip(torque) {
        if config.jumps.contains(&o) {
            continue;
        }
        let s = &mut split[shell.piece_of(o)];
        s.0.push(o);
        s.1.push(t);
    }
    let mut pieces = Vec::with_capacity(n_pieces);
    for (i, (o, t)) in split.iter().enumerate() {
        if o.len() < config.min_samples.max(2) {
            let (lo, hi) = shell.interval(i);
            return Err(format!(
                "only {} usable samples with {lo} < omega < {hi} rad/s (at least {} needed): the log must move \
                 the axis over this speed range",
                o.len(),
                config.min_samples.max(2)
            ));
        }
        let net = Bpnn::train(o, t, config.hidden, config.training, config.seed.wrapping_add(i as u64));
        let (rms_nm, max_err_nm) = fit_error(|x| net.eval(x), o, t);
        let range = net.omega_norm;
        pieces.push(Piece { omega_range: range, samples: o.len() as u64, rms_nm, max_err_nm, net });
    }
    Snn::new(config.jumps.clone(), pieces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::Stribeck;

    const TRUTH: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };

    fn samples() -> (Vec<f64>, Vec<f64>) {
        let mut o = Vec::new();
        for i in 0..2000 {
            let s = 20.0 * (1500.0_f64).powf(i as f64 / 1999.0);
            o.push(s);
            o.push(-s);
        }
        let t = o.iter().map(|&w| TRUTH.torque(w)).collect();
        (o, t)
    }

    #[test]
    fn learns_a_stribeck_curve_with_its_jump() {
        let (o, t) = samples();
        let snn = train(&o, &t, &SnnConfig::default()).unwrap();
        let (rms, _) = fit_error(|w| snn.torque(w), &o, &t);
        assert!(rms < 2.0, "rms {rms}");
        assert!((snn.breakaway(1.0) - TRUTH.torque(20.0)).abs() < 5.0);
        assert!((snn.breakaway(-1.0) + TRUTH.torque(-20.0)).abs() < 5.0);
    }

    #[test]
    fn clamps_and_counts() {
        let (o, t) = samples();
        let snn = train(&o, &t, &SnnConfig::default()).unwrap();
        snn.reset_clamp_counts();
        let edge = snn.torque(30000.0);
        assert_eq!(snn.torque(1e6), edge);
        assert_eq!(snn.torque(5.0), snn.torque(20.0));
        assert_eq!(snn.clamp_counts(), ClampCounts { inner: 1, outer: 1 });
        assert_eq!(snn.torque(0.0), 0.0);
    }

    #[test]
    fn round_trips_through_toml() {
        let (o, t) = samples();
        let snn = train(&o, &t, &SnnConfig { hidden: 3, ..SnnConfig::default() }).unwrap();
        let text = toml::to_string(&snn).unwrap();
        let back: Snn = toml::from_str(&text).unwrap();
        assert_eq!(back, snn);
        assert_eq!(back.torque(777.0), snn.torque(777.0));
    }

    #[test]
    fn rejects_malformed_tables() {
        let (o, t) = samples();
        let snn = train(&o, &t, &SnnConfig { hidden: 3, ..SnnConfig::default() }).unwrap();
        let text = toml::to_string(&snn).unwrap();
        let bad = text.replacen("jumps = [0.0]", "jumps = [0.0, 1.0]", 1);
        assert!(toml::from_str::<Snn>(&bad).unwrap_err().to_string().contains("pieces"));
        let bad = format!("{text}\nextra = 1\n");
        assert!(toml::from_str::<Snn>(&bad).is_err());
    }

    #[test]
    fn too_few_samples_in_a_piece_is_an_error() {
        let o: Vec<f64> = (1..100).map(f64::from).collect();
        let t: Vec<f64> = o.iter().map(|&w| TRUTH.torque(w)).collect();
        assert!(train(&o, &t, &SnnConfig::default()).unwrap_err().contains("-inf < omega < 0"));
    }
}
