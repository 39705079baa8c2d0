//! Inertia from the log, jointly with the friction, by linear least squares:
//! T_d = J xddot / rg + T_f(omega), T_f on a basis per direction (a constant, a Stribeck term
//! exp(-(omega/ws)^2) with ws picked from a grid by the smallest residual, and a term linear in
//! omega).
//!
//! Why B is not identified: the damping enters as B xdot / rg = B omega, exactly the regressor of
//! the viscous friction fv omega. No log can tell B from fv (the machine's motion depends on
//! B + fv alone), so `identify` reports the sum and the caller keeps the profile's B: the SNN,
//! trained with that B, absorbs the difference, and `T_d = (J xddot + B xdot)/rg + T_f^` of the
//! reshaping is the same for every split.

use nalgebra::{DMatrix, DVector};

/// What the regression found.
#[derive(Clone, Debug, PartialEq)]
#[allow(non_snake_case)]
pub struct Dynamics {
    /// Inertia, in the profile's units.
    pub J: f64,
    /// B + fv for omega > 0 and for omega < 0 (Nm s/rad): damping plus viscous friction.
    pub viscous: [f64; 2],
    /// Coulomb and Stribeck levels (Nm) and Stribeck speeds (rad/s) of the fitted basis, per
    /// direction [positive, negative].
    pub coulomb: [f64; 2],
    pub stribeck: [f64; 2],
    pub ws: [f64; 2],
    /// RMS of the regression residual, Nm.
    pub rms_nm: f64,
    /// The command is linear between samples, so the kd term of u jumps at every sample by
    /// kd (X'_k - X'_{k-1}); a log holds one side of the jump (the twin's the left one), while
    /// the position's smoothed derivatives are central. The logged ka kt u_k equals the
    /// central drive torque plus `kick` times the sample's `kick` regressor: about -kd / 2 for
    /// a left-side log, +kd / 2 for a right-side one, 0 for a mean. Left uncorrected, it acts
    /// as an error of J of (kd / 2) dt ka kt rg (8 % on the paper's machine).
    pub kick: f64,
}

/// Candidate Stribeck speeds, rad/s: a geometric grid from 10 to 1e5.
fn ws_grid() -> Vec<f64> {
    (0..=40).map(|i| 10.0 * 10f64.powf(i as f64 / 10.0)).collect()
}

/// Number of regressors.
const COLS: usize = 8;

/// Regressors of one sample; `ws` per direction [positive, negative]. Column 0 (J) is zero when
/// J is given.
fn row(s: &Sample, rg: f64, ws: [f64; 2], j_free: bool) -> [f64; COLS] {
    let omega = s.omega;
    let (p, n) = if omega > 0.0 { (1.0, 0.0) } else { (0.0, -1.0) };
    let ep = p * (-(omega / ws[0]).powi(2)).exp();
    let en = n * (-(omega / ws[1]).powi(2)).exp();
    let j = if j_free { s.xddot / rg } else { 0.0 };
    [j, p, n, ep, en, omega * p, -omega * n, s.kick]
}

/// One sample of the regression.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// omega = xdot / rg, rad/s.
    pub omega: f64,
    /// xddot, mm/s^2.
    pub xddot: f64,
    /// ka kt (X'_k - X'_{k-1}): the change of the kd term's drive torque per unit of kd at the
    /// sample instant, where the command's slope changes (see [`Dynamics::kick`]).
    pub kick: f64,
    /// The drive torque to explain: ka kt u_k, less J xddot / rg when J is given.
    pub td: f64,
}

/// Least squares on the columns that are not all zero, by the normal equations of the
/// column-scaled problem (the small system is solved by SVD); returns (coefficients, RSS).
fn solve(samples: &[Sample], rg: f64, ws: [f64; 2], j_free: bool) -> Option<([f64; COLS], f64)> {
    let mut ata = [[0.0; COLS]; COLS];
    let mut atb = [0.0; COLS];
    let mut bb = 0.0;
    for s in samples {
        let r = row(s, rg, ws, j_free);
        for i in 0..COLS {
            for j in i..COLS {
                ata[i][j] += r[i] * r[j];
            }
            atb[i] += r[i] * s.td;
        }
        bb += s.td * s.td;
    }
    let cols: Vec<usize> = (0..COLS).filter(|&i| ata[i][i] > 0.0).collect();
    let sc: Vec<f64> = cols.iter().map(|&i| ata[i][i].sqrt()).collect();
    let n = cols.len();
    let m = DMatrix::from_fn(n, n, |a, b| {
        let (i, j) = (cols[a.min(b)], cols[a.max(b)]);
        ata[i][j] / (sc[a] * sc[b])
    });
    let rhs = DVector::from_fn(n, |a, _| atb[cols[a]] / sc[a]);
    let sol = m.clone().svd(true, true).solve(&rhs, 1e-13).ok()?;
    let rss = (bb - 2.0 * sol.dot(&rhs) + sol.dot(&(&m * &sol))).max(0.0);
    let mut coef = [0.0; COLS];
    for (a, &i) in cols.iter().enumerate() {
        coef[i] = sol[a] / sc[a];
    }
    Some((coef, rss))
}

/// Regresses the drive torque on xddot (when `j_free`), the kd-term kick and the friction
/// basis. The samples are those kept for training (no standstill, no reversal). `None` if
/// the problem is singular or too small. With `j_free` false, `td` must already have J xddot
/// / rg taken out, and the returned J is 0.
pub fn identify(samples: &[Sample], rg: f64, j_free: bool) -> Option<Dynamics> {
    if samples.len() < 20 {
        return None;
    }
    let grid = ws_grid();
    let best = |side: Option<usize>, ws0: [f64; 2]| -> Option<([f64; 2], [f64; COLS], f64)> {
        let mut best: Option<([f64; 2], [f64; COLS], f64)> = None;
        for &w in &grid {
            let ws = match side {
                None => [w, w],
                Some(0) => [w, ws0[1]],
                Some(_) => [ws0[0], w],
            };
            if let Some((c, rss)) = solve(samples, rg, ws, j_free)
                && best.as_ref().is_none_or(|b| rss < b.2)
            {
                best = Some((ws, c, rss));
            }
        }
        best
    };
    // A common Stribeck speed first, then each direction's with the other held.
    let (ws, _, _) = best(None, [0.0; 2])?;
    let (ws, _, _) = best(Some(0), ws)?;
    let (ws, c, rss) = best(Some(1), ws)?;
    Some(Dynamics {
        J: c[0],
        viscous: [c[5], c[6]],
        coulomb: [c[1], c[2]],
        stribeck: [c[3], c[4]],
        ws,
        rms_nm: (rss / samples.len() as f64).sqrt(),
        kick: c[7],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn recovers_j_and_an_asymmetric_friction() {
        let rg = 0.005;
        let mut samples = Vec::new();
        for k in 0..4000 {
            let t = k as f64 * 1e-3;
            let v = 120.0 * (3.0 * t).sin() + 1.0;
            let acc = 360.0 * (3.0 * t).cos() + 500.0 * (7.0 * t).sin();
            let w = v / rg;
            let f = if w > 0.0 {
                500.0 + 100.0 * (-(w / 1000.0_f64).powi(2)).exp() + 0.05 * w
            } else {
                -(400.0 + 150.0 * (-(w / 1000.0_f64).powi(2)).exp()) + 0.04 * w
            };
            let kick = 10.0 * 1e-3 * (200.0 * (5.0 * t).cos());
            samples.push(Sample { omega: w, xddot: acc, kick, td: (0.003 * acc + 0.006 * v) / rg + f - 5.0 * kick });
        }
        let d = identify(&samples, rg, true).unwrap();
        assert!((d.kick + 5.0).abs() < 1e-3, "{d:?}");
        assert!((d.J - 0.003).abs() < 1e-6, "{d:?}");
        assert!((d.viscous[0] - 0.056).abs() < 1e-4 && (d.viscous[1] - 0.046).abs() < 1e-4, "{d:?}");
        assert!((d.coulomb[1] - 400.0).abs() < 1.0 && (d.stribeck[1] - 150.0).abs() < 1.0, "{d:?}");
    }
}
