//! The closed loop of one axis, integrated in time: PID on the position error (eq. 2),
//! amplifier and motor (5), torque balance (4) and the mechanics (3), with friction and
//! Karnopp-style stiction whose events (velocity zero crossing, breakaway) are located inside
//! the step. The command is linear within each interpolation period.
//!
//! Equations, per axis, in the paper's units (mm, s, V, Nm; omega = xdot / rg):
//!
//! ```text
//! e   = X - x,   de/dt = X' - xdot      (X' constant within a period: X is linear)
//! u   = kp e + ki ∫e dt + kd de/dt      (2, no derivative filter)
//! T_d = ka kt u                         (5)
//! T_n = T_d - T_f(omega)                (4)
//! J xddot = -B xdot + rg T_n            (3)
//! ```
//!
//! While moving, the state (x, xdot, ∫e) is integrated by classical RK4 on a fixed grid of
//! `substeps` sub-steps per period. When xdot reaches zero inside a sub-step, the crossing
//! instant is found by a root search on the velocity of the RK4 step; there the axis sticks
//! (xdot = 0, x held) if the drive torque is within the breakaway band, or goes on in the
//! direction of the drive torque. While stuck, ∫e and T_d are polynomials in time (X is
//! linear, x constant), so the instant T_d leaves the band is solved in closed form.

use super::{AxisModel, AxisState, Friction};

/// Sub-steps per interpolation period used by `simulate`. Converged: on a 150 mm/s,
/// 3000 mm/s^2 reversal motion with the Test 1 and Test 2 machines, doubling it changes the
/// tracking error by far less than 0.01 um (see the tests below).
pub const DEFAULT_SUBSTEPS: usize = 20;

/// The simulated response to a command sequence: `pos[k]` and `u[k]` at t = k * dt.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct AxisRun {
    /// Position x, mm (not quantised).
    pub pos: Vec<f64>,
    /// Control voltage u, V. `u[0]` is the value at rest before the motion (0), `u[k]` for
    /// k >= 1 the value at the end of period k-1 (with that period's command slope X').
    pub u: Vec<f64>,
}

/// Constants of the loop for one period: the gains, the command line X(t) = cmd0 + xd t,
/// the friction, and eq. 3-5 folded into coefficients of the acceleration.
struct Loop<'a, F: Friction + ?Sized> {
    f: &'a F,
    kp: f64,
    ki: f64,
    kd: f64,
    kakt: f64,
    cmd0: f64,
    xd: f64,
    /// xddot = ce e + ci ie + cd de/dt - (B/J) xdot - rj T_f: (3) with T_n = ka kt u - T_f.
    ce: f64,
    ci: f64,
    /// cd X' and cd + B / J: de/dt = X' - xdot folded with the damping.
    cd_xd: f64,
    cdb: f64,
    rj: f64,
    inv_rg: f64,
}

impl<'a, F: Friction + ?Sized> Loop<'a, F> {
    /// The period's loop from the stepper's constants (no division: they are the run's).
    fn new(st: &Stepper<'a, F>, cmd0: f64, xd: f64) -> Self {
        Loop {
            f: st.f,
            kp: st.m.kp,
            ki: st.m.ki,
            kd: st.m.kd,
            kakt: st.kakt,
            cmd0,
            xd,
            ce: st.ce,
            ci: st.ci,
            cd_xd: st.kkd * xd,
            cdb: st.cdb,
            rj: st.rj,
            inv_rg: st.inv_rg,
        }
    }

    /// Control voltage at time t into the period (eq. 2).
    fn u(&self, t: f64, s: &AxisState) -> f64 {
        let e = self.cmd0 + self.xd * t - s.x;
        self.kp * e + self.ki * s.ie + self.kd * (self.xd - s.v)
    }

    /// Time derivative of (x, v, ie) while moving on the friction branch `dir`.
    #[inline(always)]
    fn deriv(&self, t: f64, s: &AxisState, dir: f64) -> (f64, f64, f64) {
        let e = self.cmd0 + self.xd * t - s.x;
        let tf = self.f.torque_branch(s.v * self.inv_rg, dir);
        // (2)-(5): J xddot = -B xdot + rg (ka kt u - T_f).
        // Summed so that the friction term, the longest dependency chain, comes last.
        let a = (self.ce * e + self.ci * s.ie + (self.cd_xd - self.cdb * s.v)) - self.rj * tf;
        (s.v, a, e)
    }

    /// One classical RK4 step of length h from time t.
    fn rk4(&self, t: f64, s: &AxisState, h: f64, dir: f64) -> AxisState {
        let at = |k: (f64, f64, f64), c: f64| AxisState { x: s.x + c * k.0, v: s.v + c * k.1, ie: s.ie + c * k.2 };
        let k1 = self.deriv(t, s, dir);
        let k2 = self.deriv(t + 0.5 * h, &at(k1, 0.5 * h), dir);
        let k3 = self.deriv(t + 0.5 * h, &at(k2, 0.5 * h), dir);
        let k4 = self.deriv(t + h, &at(k3, h), dir);
        let w = h / 6.0;
        AxisState {
            x: s.x + w * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            v: s.v + w * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
            ie: s.ie + w * (k1.2 + 2.0 * k2.2 + 2.0 * k3.2 + k4.2),
        }
    }

    /// The length s in (0, h] of the RK4 step after which the velocity reaches zero, given
    /// that dir * v > 0 at 0 and dir * v <= 0 at h (Illinois regula falsi).
    fn zero_crossing(&self, t: f64, s: &AxisState, h: f64, dir: f64, v_end: f64) -> f64 {
        let (mut a, mut ga) = (0.0, dir * s.v);
        let (mut b, mut gb) = (h, dir * v_end);
        let mut side = 0;
        for _ in 0..100 {
            if gb == 0.0 || b - a <= 1e-13 * h {
                break;
            }
            let c = (b - (gb * (b - a)) / (gb - ga)).clamp(a, b);
            // Keep the new point strictly inside the bracket so that it always shrinks.
            let c = if c <= a || c >= b { 0.5 * (a + b) } else { c };
            let gc = dir * self.rk4(t, s, c, dir).v;
            if gc > 0.0 {
                (a, ga) = (c, gc);
                if side == -1 {
                    gb *= 0.5;
                }
                side = -1;
            } else {
                (b, gb) = (c, gc);
                if side == 1 {
                    ga *= 0.5;
                }
                side = 1;
            }
        }
        b
    }
}

/// Smallest tau in [0, tmax] at which p(tau) = c0 + c1 tau + c2 tau^2 (with p(0) <= 0)
/// becomes positive, if any.
fn first_positive(c0: f64, c1: f64, c2: f64, tmax: f64) -> Option<f64> {
    if c0 > 0.0 {
        return Some(0.0);
    }
    let dp = |t: f64| c1 + 2.0 * c2 * t;
    // At most two roots, kept in a fixed array: this runs every period an axis stands still.
    let mut roots = [f64::NAN; 2];
    if c2 == 0.0 {
        if c1 != 0.0 {
            roots[0] = -c0 / c1;
        }
    } else {
        let disc = c1 * c1 - 4.0 * c2 * c0;
        if disc >= 0.0 {
            // Numerically stable pair of roots.
            let q = -0.5 * (c1 + if c1 >= 0.0 { disc.sqrt() } else { -disc.sqrt() });
            roots = if q != 0.0 { [q / c2, c0 / q] } else { [0.0, f64::NAN] };
        }
    }
    if roots[1] < roots[0] {
        roots.swap(0, 1);
    }
    // An exit is a root where p rises through zero. A double root (dp = 0) is an exit only
    // when p opens upward, which with p(0) <= 0 means the root is at 0.
    roots
        .into_iter()
        .filter(|r| r.is_finite() && *r >= 0.0 && *r <= tmax)
        .find(|&r| dp(r) > 0.0 || (dp(r) == 0.0 && c2 > 0.0))
}

/// Advances one interpolation period: the command goes linearly from `cmd0` to `cmd1` over
/// `dt` (as a controller runs dense G1 blocks). Returns the control voltage u at the end of
/// the step (with this period's slope X' = (cmd1 - cmd0) / dt in the derivative term).
///
/// `s` is updated in place. An axis with `s.v == 0.0` is standing: it stays put while the
/// drive torque ka kt u is within [-f.breakaway(-1), f.breakaway(+1)] and breaks away in the
/// direction of the drive torque beyond it. A moving axis is integrated by `substeps` RK4
/// sub-steps of dt / substeps (fixed grid, split at events). When its velocity reaches zero
/// the crossing is located and the axis sticks there if the drive torque is within the band.
/// Two velocity zero crossings within one sub-step are not resolved (a reversal and back
/// within dt / substeps).
pub fn step(m: &AxisModel, f: &dyn Friction, s: &mut AxisState, cmd0: f64, cmd1: f64, dt: f64, substeps: usize) -> f64 {
    step_with(m, f, s, cmd0, cmd1, dt, substeps)
}

/// [`step`] for a friction type known at compile time (no dynamic call in the inner loop).
pub fn step_with<F: Friction + ?Sized>(
    m: &AxisModel,
    f: &F,
    s: &mut AxisState,
    cmd0: f64,
    cmd1: f64,
    dt: f64,
    substeps: usize,
) -> f64 {
    Stepper::new(m, f, dt, substeps).step(s, cmd0, cmd1)
}

/// [`step_with`] for many periods of one model: the loop's constants, the friction's
/// breakaway band and the sub-step length are computed once, not once a period (a model run
/// steps hundreds of thousands of periods; `post` on the CAM raster took some 5% less CPU).
pub struct Stepper<'a, F: Friction + ?Sized> {
    m: &'a AxisModel,
    f: &'a F,
    dt: f64,
    substeps: usize,
    h: f64,
    kakt: f64,
    ce: f64,
    ci: f64,
    kkd: f64,
    cdb: f64,
    rj: f64,
    inv_rg: f64,
    hi: f64,
    lo: f64,
}

impl<'a, F: Friction + ?Sized> Stepper<'a, F> {
    pub fn new(m: &'a AxisModel, f: &'a F, dt: f64, substeps: usize) -> Self {
        assert!(substeps >= 1 && dt > 0.0, "step needs dt > 0 and at least one sub-step");
        let kakt = m.ka * m.kt;
        let k = m.rg * kakt / m.J;
        Stepper {
            m,
            f,
            dt,
            substeps,
            h: dt / substeps as f64,
            kakt,
            ce: k * m.kp,
            ci: k * m.ki,
            kkd: k * m.kd,
            cdb: k * m.kd + m.B / m.J,
            rj: m.rg / m.J,
            inv_rg: 1.0 / m.rg,
            hi: f.breakaway(1.0),
            lo: -f.breakaway(-1.0),
        }
    }

    /// One period from `s`, as [`step_with`].
    #[inline]
    pub fn step(&self, s: &mut AxisState, cmd0: f64, cmd1: f64) -> f64 {
        let (m, dt, substeps, h) = (self.m, self.dt, self.substeps, self.h);
        let lp = Loop::new(self, cmd0, (cmd1 - cmd0) / dt);
        let (hi, lo) = (self.hi, self.lo);
        let grid = |k: usize| if k >= substeps { dt } else { k as f64 * h };
        let mut t = 0.0;
        let mut k_next = 1; // index of the next grid point after t
        // Without a stiction band (no Coulomb or static friction, e.g. `--friction none`) the
        // friction is continuous through omega = 0: a velocity zero is no event, and locating one
        // at every sub-step of an axis that stands (its velocity a rounding error either way)
        // tripled the cost of a model run.
        let smooth = hi == 0.0 && lo == 0.0;
        // Friction branch: +1 or -1 while moving, 0 while stuck.
        let mut dir = if s.v != 0.0 {
            s.v.signum()
        } else if smooth {
            1.0
        } else {
            0.0
        };
        while t < dt {
            if dir == 0.0 {
                // Stuck: x and v held, ie and u are polynomials of tau = time since t.
                let e0 = cmd0 + lp.xd * t - s.x;
                let c0 = lp.u(t, s);
                let c1 = m.kp * lp.xd + m.ki * e0;
                let c2 = 0.5 * m.ki * lp.xd;
                let rest = dt - t;
                let up = first_positive(lp.kakt * c0 - hi, lp.kakt * c1, lp.kakt * c2, rest);
                let down = first_positive(lo - lp.kakt * c0, -lp.kakt * c1, -lp.kakt * c2, rest);
                let (tau, d) = match (up, down) {
                    (Some(a), Some(b)) if b < a => (b, -1.0),
                    (Some(a), _) => (a, 1.0),
                    (None, Some(b)) => (b, -1.0),
                    (None, None) => (rest, 0.0),
                };
                s.ie += e0 * tau + 0.5 * lp.xd * tau * tau;
                s.v = 0.0;
                t = if d == 0.0 { dt } else { t + tau };
                dir = d;
                while k_next < substeps && grid(k_next) <= t {
                    k_next += 1;
                }
                continue;
            }
            let t_next = grid(k_next);
            let hs = t_next - t;
            let new = lp.rk4(t, s, hs, dir);
            if dir * new.v > 0.0 || smooth {
                *s = new;
                t = t_next;
                k_next += 1;
                if new.v != 0.0 {
                    dir = new.v.signum();
                }
            } else if s.v == 0.0 {
                // Just broke away (or reversed) but the net torque does not carry it: standing again.
                *s = AxisState { v: 0.0, ..new };
                t = t_next;
                k_next += 1;
                dir = 0.0;
            } else {
                let sc = lp.zero_crossing(t, s, hs, dir, new.v);
                *s = AxisState { v: 0.0, ..lp.rk4(t, s, sc, dir) };
                t = if sc >= hs { t_next } else { t + sc };
                if sc >= hs {
                    k_next += 1;
                }
                let td = lp.kakt * lp.u(t, s);
                dir = if (lo..=hi).contains(&td) { 0.0 } else { td.signum() };
            }
        }
        lp.u(dt, s)
    }
}

/// Runs a whole command sequence from rest at `cmd[0]` (x = cmd[0], v = 0, no integral);
/// `pos[k]`, `u[k]` at t = k * dt, each period by [`step`].
pub fn run(m: &AxisModel, f: &dyn Friction, cmd: &[f64], dt: f64, substeps: usize) -> AxisRun {
    run_with(m, f, cmd, dt, substeps)
}

/// [`run`] for a friction type known at compile time.
pub fn run_with<F: Friction + ?Sized>(m: &AxisModel, f: &F, cmd: &[f64], dt: f64, substeps: usize) -> AxisRun {
    let mut out = AxisRun { pos: Vec::with_capacity(cmd.len()), u: Vec::with_capacity(cmd.len()) };
    let Some(&first) = cmd.first() else {
        return out;
    };
    let mut s = AxisState::at_rest(first);
    out.pos.push(s.x);
    out.u.push(0.0);
    let st = Stepper::new(m, f, dt, substeps);
    for w in cmd.windows(2) {
        let u = st.step(&mut s, w[0], w[1]);
        out.pos.push(s.x);
        out.u.push(u);
    }
    out
}

#[cfg(test)]
mod tests {
    use nalgebra::{Complex, Matrix3, SMatrix};

    use super::*;
    use crate::servo::{NoFriction, Stribeck};

    /// The paper's Test 1 (J 0.003, B 0.006) and Test 2 (J 0.01, B 0.02) axes.
    fn model(test: u32) -> AxisModel {
        let (j, b) = if test == 1 { (0.003, 0.006) } else { (0.01, 0.02) };
        AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: j, B: b, kp: 1000.0, ki: 1000.0, kd: 10.0 }
    }

    const PLANT: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };
    const DT: f64 = 1e-3;

    /// A smooth reversal motion: x = A (1 - cos wt) with A w = 150 mm/s, A w^2 = 3000 mm/s^2,
    /// two cycles, then 0.2 s holding.
    fn reversal() -> Vec<f64> {
        let w = 20.0;
        let a = 150.0 / w;
        let moving = (2.0 * std::f64::consts::TAU / w / DT).round() as usize;
        (0..moving + 200).map(|k| a * (1.0 - (w * (k.min(moving) as f64) * DT).cos())).collect()
    }

    fn tracking_error(m: &AxisModel, f: &dyn Friction, cmd: &[f64], substeps: usize) -> Vec<f64> {
        let r = run(m, f, cmd, DT, substeps);
        cmd.iter().zip(&r.pos).map(|(c, p)| c - p).collect()
    }

    fn max_diff(a: &[f64], b: &[f64]) -> f64 {
        a.iter().zip(b).map(|(p, q)| (p - q).abs()).fold(0.0, f64::max)
    }

    #[test]
    fn converged_at_default_substeps() {
        let cmd = reversal();
        for test in [1, 2] {
            let m = model(test);
            let e1 = tracking_error(&m, &PLANT, &cmd, DEFAULT_SUBSTEPS);
            let e2 = tracking_error(&m, &PLANT, &cmd, 2 * DEFAULT_SUBSTEPS);
            let d = max_diff(&e1, &e2);
            assert!(d < 1e-5, "Test {test}: substeps N vs 2N differ by {d} mm");
            // The motion really exercises the loop: hundreds of um of tracking error.
            let peak = e1.iter().fold(0.0f64, |a, e| a.max(e.abs()));
            assert!(peak > 0.1, "Test {test}: peak tracking error {peak} mm");
        }
    }

    /// Exact response of the frictionless loop to a command linear within each period: the
    /// state (x, v, ie, X, X') evolves by exp(A dt) over a period.
    fn exact_linear(m: &AxisModel, cmd: &[f64], dt: f64) -> Vec<f64> {
        let k = m.ka * m.kt * m.rg;
        let mut a = SMatrix::<f64, 5, 5>::zeros();
        a[(0, 1)] = 1.0;
        a[(1, 0)] = -k * m.kp / m.J;
        a[(1, 1)] = -(m.B + k * m.kd) / m.J;
        a[(1, 2)] = k * m.ki / m.J;
        a[(1, 3)] = k * m.kp / m.J;
        a[(1, 4)] = k * m.kd / m.J;
        a[(2, 0)] = -1.0;
        a[(2, 3)] = 1.0;
        a[(3, 4)] = 1.0;
        let phi = (a * dt).exp();
        let mut z = nalgebra::SVector::<f64, 5>::new(cmd[0], 0.0, 0.0, cmd[0], 0.0);
        let mut pos = vec![cmd[0]];
        for w in cmd.windows(2) {
            z[3] = w[0];
            z[4] = (w[1] - w[0]) / dt;
            z = phi * z;
            pos.push(z[0]);
        }
        pos
    }

    #[test]
    fn linear_loop_matches_matrix_exponential() {
        let cmd = reversal();
        for test in [1, 2] {
            let m = model(test);
            let sim = run(&m, &NoFriction, &cmd, DT, DEFAULT_SUBSTEPS).pos;
            let d = max_diff(&sim, &exact_linear(&m, &cmd, DT));
            assert!(d < 1e-9, "Test {test}: {d} mm from the exact solution");
        }
    }

    #[test]
    fn ramp_steady_state_error() {
        // E(s)/X(s) = s^2 (J s + B) / (J s^3 + (B + K kd) s^2 + K kp s + K ki): the loop is
        // type 2, so a ramp is followed with no steady-state error, and a parabola
        // X = A t^2 / 2 with the error B A / (K ki).
        let m = model(1);
        let k = m.ka * m.kt * m.rg;
        let n = 30_000; // 30 s: the slowest pole (about -1.01 /s) has died out to 1e-13
        let ramp: Vec<f64> = (0..n).map(|i| 10.0 * i as f64 * DT).collect();
        let e = tracking_error(&m, &NoFriction, &ramp, DEFAULT_SUBSTEPS);
        assert!(e[n - 1].abs() < 1e-9, "ramp error {}", e[n - 1]);
        let acc = 3.0;
        let parabola: Vec<f64> = (0..n).map(|i| 0.5 * acc * (i as f64 * DT).powi(2)).collect();
        let e = tracking_error(&m, &NoFriction, &parabola, DEFAULT_SUBSTEPS);
        // The command is the parabola's chords, above it by A dt^2 / 12 on average, which
        // the loop passes with its DC gain of 1.
        let expected = m.B * acc / (k * m.ki) - acc * DT * DT / 12.0;
        assert!((e[n - 1] - expected).abs() < 1e-9, "parabola error {} vs {expected}", e[n - 1]);
    }

    /// Unit step response of x/X = K (kd s^2 + kp s + ki) / den(s) by partial fractions over
    /// the closed-loop poles (eigenvalues of den's companion matrix).
    fn step_response(m: &AxisModel, t: f64) -> f64 {
        let k = m.ka * m.kt * m.rg;
        let den = [m.J, m.B + k * m.kd, k * m.kp, k * m.ki];
        let num = [k * m.kd, k * m.kp, k * m.ki];
        let companion =
            Matrix3::new(-den[1] / den[0], -den[2] / den[0], -den[3] / den[0], 1.0, 0.0, 0.0, 0.0, 1.0, 0.0);
        let poles = companion.complex_eigenvalues();
        let mut x = Complex::new(1.0, 0.0); // residue at s = 0: num(0) / den(0) = 1
        for &p in poles.iter() {
            let n = p * p * num[0] + p * num[1] + num[2];
            let dd = p * p * 3.0 * den[0] + p * 2.0 * den[1] + den[2];
            x += n / (p * dd) * (p * t).exp();
        }
        x.re
    }

    #[test]
    fn step_response_matches_partial_fractions() {
        // X jumps by 1 mm in 1 ns (a step for the loop), then holds.
        for test in [1, 2] {
            let m = model(test);
            let mut s = AxisState::at_rest(0.0);
            let jump = 1e-9;
            step(&m, &NoFriction, &mut s, 0.0, 1.0, jump, DEFAULT_SUBSTEPS);
            let mut worst = 0.0f64;
            for k in 1..=3000 {
                step(&m, &NoFriction, &mut s, 1.0, 1.0, DT, DEFAULT_SUBSTEPS);
                let exact = step_response(&m, k as f64 * DT + jump);
                worst = worst.max((s.x - exact).abs());
            }
            assert!(worst < 1e-6, "Test {test}: {worst} mm from the analytic step response");
        }
    }

    /// Holds a slow 1 s ramp of `offset` mm and then `offset` for 1 s, with ki = 0 so that the
    /// drive torque settles at ka kt kp offset. Returns the final position.
    fn hold(offset: f64) -> f64 {
        let m = AxisModel { ki: 0.0, ..model(1) };
        let cmd: Vec<f64> = (0..=2000).map(|k| offset * (k as f64 / 1000.0).min(1.0)).collect();
        *run(&m, &PLANT, &cmd, DT, DEFAULT_SUBSTEPS).pos.last().unwrap()
    }

    #[test]
    fn stiction_holds_within_breakaway() {
        // Breakaway fc + fs = 600 Nm; ka kt kp = 10000 Nm/mm, kd X' adds 5 Nm on the ramp.
        assert_eq!(hold(0.0585), 0.0); // 585 + 5.85 Nm: stays put
        assert_eq!(hold(-0.0585), 0.0);
        assert!(hold(0.0605) > 0.0); // 605 Nm at the end: moves
        assert!(hold(-0.0605) < 0.0);
    }

    #[test]
    fn breakaway_instant_is_exact() {
        // From rest, X = r t: T_d = ka kt (kp r t + ki r t^2 / 2 + kd r) reaches 600 at t_b.
        let m = model(1);
        let r = 1.0;
        let kakt = m.ka * m.kt;
        let (a, b, c) = (kakt * m.ki * r / 2.0, kakt * m.kp * r, kakt * m.kd * r - 600.0);
        let tb = (-b + (b * b - 4.0 * a * c).sqrt()) / (2.0 * a);
        let cmd: Vec<f64> = (0..100).map(|k| r * k as f64 * DT).collect();
        let pos = run(&m, &PLANT, &cmd, DT, DEFAULT_SUBSTEPS).pos;
        let kb = (tb / DT).ceil() as usize;
        assert!(pos[..kb].iter().all(|&p| p == 0.0));
        assert!(pos[kb] > 0.0);
        // Just after breakaway, x grows with the cube of the time since t_b: the slope of
        // T_d (jerk) decides it, J x''' = rg dT_d/dt.
        let dtd = b + 2.0 * a * tb;
        let tau = kb as f64 * DT - tb;
        let x3 = m.rg * dtd / m.J * tau.powi(3) / 6.0;
        assert!((pos[kb] - x3).abs() < 0.05 * x3, "{} vs {x3}", pos[kb]);
    }

    /// Friction with a direction-dependent breakaway, to check the band's two sides.
    struct Asymmetric;
    impl Friction for Asymmetric {
        fn torque(&self, omega: f64) -> f64 {
            if omega > 0.0 { 300.0 } else { -600.0 }
        }
        fn breakaway(&self, dir: f64) -> f64 {
            if dir > 0.0 { 300.0 } else { 600.0 }
        }
    }

    #[test]
    fn breakaway_depends_on_direction() {
        let m = AxisModel { ki: 0.0, ..model(1) };
        let run_to = |offset: f64| {
            let cmd: Vec<f64> = (0..=2000).map(|k| offset * (k as f64 / 1000.0).min(1.0)).collect();
            *run(&m, &Asymmetric, &cmd, DT, DEFAULT_SUBSTEPS).pos.last().unwrap()
        };
        assert!(run_to(0.035) > 0.0); // 350 Nm > 300 toward +
        assert_eq!(run_to(-0.035), 0.0); // 350 Nm < 600 toward -
        assert!(run_to(-0.065) < 0.0);
    }

    #[test]
    fn reversal_sticks_and_restarts() {
        // At the reversals of the motion the axis stands for a while (the breakaway band is
        // wide) and holds its position exactly.
        let cmd = reversal();
        let pos = run(&model(1), &PLANT, &cmd, DT, DEFAULT_SUBSTEPS).pos;
        let held = pos.windows(2).filter(|w| w[0] == w[1]).count();
        assert!(held > 10, "{held} samples held");
    }

    #[test]
    fn first_positive_roots() {
        let check = |c: [f64; 3], tmax: f64, expected: Option<f64>| {
            let got = first_positive(c[0], c[1], c[2], tmax);
            match (got, expected) {
                (Some(g), Some(e)) => assert!((g - e).abs() < 1e-12, "{c:?}: {g} vs {e}"),
                _ => assert_eq!(got, expected, "{c:?}"),
            }
        };
        check([-1.0, 1.0, 0.0], 2.0, Some(1.0));
        check([-1.0, 1.0, 0.0], 0.5, None);
        check([-1.0, 0.0, 1.0], 2.0, Some(1.0));
        check([-1.0, 0.0, -1.0], 2.0, None);
        check([-1.0, 3.0, -2.0], 2.0, Some(0.5)); // rises through 0 at 0.5, falls at 1
        check([0.0, 0.0, 1.0], 1.0, Some(0.0));
        check([0.0, -1.0, 0.0], 1.0, None);
        check([0.5, 0.0, 0.0], 1.0, Some(0.0));
        check([-1.0, 2.0, -1.0], 2.0, None); // touches zero at 1 and falls back
    }
}
