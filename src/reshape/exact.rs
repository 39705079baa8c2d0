//! The sample-exact method (the default). Two stages.
//!
//! 1. The PID law itself, kd e' + kp e + ki ∫e = u (eq. 2 with e = X - x), integrated by RK4
//!    with u = ((J xddot + B xdot) / rg + T_f^(omega)) / (ka kt) (eq. 12, 4, 5): u is never
//!    differentiated, so a friction jump is a jump of e', not an impulse. The velocity is
//!    linear between the samples' central differences and each reversal (xdot = 0) is placed
//!    at its sub-sample instant, where the integration is split and friction changes branch.
//! 2. The samples X_k are then corrected so that the sampled model (the twin's own
//!    `servo::step`, X linear within each period, with the friction the reshaper is given)
//!    answers x_k at every sample: iterative learning on the model, X += Q L (x - x_model),
//!    where L is stage 1's linear inverse (no friction) applied to the residual and Q the
//!    zero-phase [1/4 1/2 1/4] filter.
//!
//! Why not a one-step-ahead root solve of X_{k+1} (x(t_{k+1}) = x_{k+1}, sample by sample):
//! it is exact but unstable for some shipped machines. With X linear within the period the
//! sampled loop has, besides the images of the PID zeros (-1 and -99 1/s), a sampling zero
//! near z = -1; its place is about -(1 + g'(0) dt / (3 g(0))), g the loop's impulse response.
//! For the Test 1 machine it is near -0.977 (inside: the alternating mode decays by 2% a
//! period) but for Test 2 near -1.016: a causal sample-by-sample inversion grows like
//! 1.016^k (seen: 0.01 mm to 160 m within 1.4 s). The exact sample match of a non-minimum-
//! phase sampled system needs a non-causal inverse; the learning iteration is one (it sees the
//! whole section) and its Q filter leaves the Nyquist band, where the sampled loop has almost
//! no gain, at the stage-1 values.
//!
//! Stiction is inside the model (it is the twin's). At the start of a section the first
//! command slope breaks the axis away at once (the plan's acceleration needs more than the
//! breakaway torque); at reversals the acceleration carries the drive torque through the
//! band, so the axis does not stick; where the axis stands, the map X -> x is flat and the
//! residual zero, so the iteration leaves those samples alone. Sticking decides the result
//! only at the end of motion, handled by [`land`] (with [`root_near`] for flat stretches).
//!
//! What is left, 0.1 to 0.2 um on the butterfly after three model runs, sits at the plan's
//! acceleration jumps and at the landing: a jump of u at a sub-sample instant needs a kink of
//! X there, which a command linear between samples cannot have; meeting those samples exactly
//! would take an alternating command, which Q leaves out on purpose.

use super::kin::{sign, velocities};
use super::tail::EndState;
use crate::servo::{self, AxisModel, AxisState, Friction};

/// RK4 sub-steps of stage 1 per period (per part, when a reversal splits it).
const STAGE1_SUBSTEPS: usize = 2;

/// Stage 1: the errors e(t_k) at the samples of `x` and the state at its last sample, from
/// rest with no integral action.
#[cfg(test)]
pub(crate) fn pid_law<F: Friction + ?Sized>(x: &[f64], dt: f64, m: &AxisModel, f: &F) -> (Vec<f64>, EndState) {
    pid_law_from(x, dt, m, f, EndState { e: 0.0, ie: 0.0 })
}

/// [`pid_law`] from the error and integral `start` (an axis standing, held by its drive).
pub(crate) fn pid_law_from<F: Friction + ?Sized>(
    x: &[f64],
    dt: f64,
    m: &AxisModel,
    f: &F,
    start: EndState,
) -> (Vec<f64>, EndState) {
    let n = x.len();
    let mut v = velocities(x, dt);
    if n > 0 {
        v[0] = 0.0; // the section starts at rest
    }
    let kakt = m.ka * m.kt;
    let k_drive = m.rg * kakt;
    let mut e = vec![0.0; n];
    let (mut ek, mut ie) = (start.e, start.ie);
    if n > 0 {
        e[0] = ek;
    }
    let h_std = dt / STAGE1_SUBSTEPS as f64;
    let std_map = substep_map(h_std, m);
    for k in 0..n.saturating_sub(1) {
        let (v0, v1) = (v[k], v[k + 1]);
        let acc = (v1 - v0) / dt;
        let u = |tau: f64, dir: f64| {
            let vt = v0 + acc * tau;
            let tf = if dir == 0.0 { 0.0 } else { f.torque_branch(vt / m.rg, dir) };
            (m.J * acc + m.B * vt) / k_drive + tf / kakt
        };
        let mut parts = [(0.0, dt, 0.0), (dt, dt, 0.0)];
        if sign(v0) * sign(v1) < 0.0 {
            let tr = dt * v0 / (v0 - v1);
            parts = [(0.0, tr, sign(v0)), (tr, dt, sign(v1))];
        } else {
            parts[0].2 = if v0 != 0.0 { sign(v0) } else { sign(v1) };
        }
        for (t0, t1, dir) in parts {
            if t1 <= t0 {
                continue;
            }
            if m.kd == 0.0 {
                // A PI (or P) drive: kp e + ki ie = u is algebraic in e, and ie' = e =
                // (u - ki ie) / kp a first-order ODE (its root -ki / kp is stable).
                (ek, ie) = pi_part(m, &|t| u(t, dir), t0, t1, ie);
                continue;
            }
            let h = (t1 - t0) / STAGE1_SUBSTEPS as f64;
            let map = if h == h_std { std_map } else { substep_map(h, m) };
            // The end of one sub-step is the start of the next: u there is evaluated once.
            let mut u_end: Option<(f64, f64)> = None;
            for j in 0..STAGE1_SUBSTEPS {
                let t = t0 + j as f64 * h;
                let ua = match u_end {
                    Some((tau, val)) if tau == t => val,
                    _ => u(t, dir),
                };
                let um = u(t + 0.5 * h, dir);
                let ue = u(t + h, dir);
                u_end = Some((t + h, ue));
                let z = [ek, ie, ua, um, ue];
                let dot = |c: &[f64; 5]| (c[0] * z[0] + c[1] * z[1]) + (c[2] * z[2] + c[3] * z[3] + c[4] * z[4]);
                (ek, ie) = (dot(&map[0]), dot(&map[1]));
            }
        }
        e[k + 1] = ek;
    }
    (e, EndState { e: ek, ie })
}

/// Stage 1 of a PI drive over the part [t0, t1] of a period with the input `u(t)`: RK4 on
/// ie' = (u - ki ie) / kp from `ie`, and e = (u - ki ie) / kp at its end.
fn pi_part(m: &AxisModel, u: &dyn Fn(f64) -> f64, t0: f64, t1: f64, ie: f64) -> (f64, f64) {
    let h = (t1 - t0) / STAGE1_SUBSTEPS as f64;
    let rhs = |t: f64, ie: f64| (u(t) - m.ki * ie) / m.kp;
    let mut ie = ie;
    for j in 0..STAGE1_SUBSTEPS {
        let t = t0 + j as f64 * h;
        let k1 = rhs(t, ie);
        let k2 = rhs(t + 0.5 * h, ie + 0.5 * h * k1);
        let k3 = rhs(t + 0.5 * h, ie + 0.5 * h * k2);
        let k4 = rhs(t + h, ie + h * k3);
        ie += h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4);
    }
    (rhs(t1, ie), ie)
}

/// One RK4 step of length `h` of the PID law kd e' + kp e + ki ie = u, ie' = e, as the linear
/// map it is of (e, ie, u at the start, middle and end of the step): row 0 gives e, row 1 ie.
/// Its coefficients come from the step itself on unit inputs, so applying it costs ten
/// products and no division (the step divides by kd at every stage).
fn substep_map(h: f64, m: &AxisModel) -> [[f64; 5]; 2] {
    let step = |z: [f64; 5]| law_step(h, m, z[0], z[1], [z[2], z[3], z[4]]);
    let mut map = [[0.0; 5]; 2];
    for i in 0..5 {
        let mut z = [0.0; 5];
        z[i] = 1.0;
        (map[0][i], map[1][i]) = step(z);
    }
    map
}

/// One RK4 step of length `h` of the PID law kd e' + kp e + ki ie = u, ie' = e, from (e, ie),
/// with u at the step's start, middle and end (shared by stage 1 and the learning's inverse).
fn law_step(h: f64, m: &AxisModel, e: f64, ie: f64, u: [f64; 3]) -> (f64, f64) {
    let rhs = |u: f64, e: f64, ie: f64| ((u - m.kp * e - m.ki * ie) / m.kd, e);
    let k1 = rhs(u[0], e, ie);
    let k2 = rhs(u[1], e + 0.5 * h * k1.0, ie + 0.5 * h * k1.1);
    let k3 = rhs(u[1], e + 0.5 * h * k2.0, ie + 0.5 * h * k2.1);
    let k4 = rhs(u[2], e + h * k3.0, ie + h * k3.1);
    (e + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0), ie + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1))
}

/// The sampled model the reshaper inverts: the twin's `servo::step` with the reshaper's
/// dynamics and friction (generic, so that a tabulated friction is inlined in the model's
/// inner loop).
pub(crate) struct Sampled<'a, F: Friction + ?Sized> {
    pub m: &'a AxisModel,
    pub dt: f64,
    /// The state at the first sample; `None`: at rest at the first command.
    pub start: Option<AxisState>,
    /// The loop's constants for the dynamics, the friction, the period and its sub-steps.
    st: servo::Stepper<'a, F>,
}

impl<'a, F: Friction + ?Sized> Sampled<'a, F> {
    pub(crate) fn new(m: &'a AxisModel, f: &'a F, dt: f64, substeps: usize, start: Option<AxisState>) -> Self {
        Sampled { m, dt, start, st: servo::Stepper::new(m, f, dt, substeps) }
    }

    /// The model's state at every sample for the command `cmd`, from `start` (or rest at `cmd[0]`).
    pub(crate) fn simulate(&self, cmd: &[f64], states: &mut Vec<AxisState>) {
        states.clear();
        let Some(&first) = cmd.first() else {
            return;
        };
        let mut s = self.start.unwrap_or(AxisState::at_rest(first));
        states.push(s);
        for w in cmd.windows(2) {
            self.st.step(&mut s, w[0], w[1]);
            states.push(s);
        }
    }

    /// Position after one period from `s` with the command going from `x0` to `x1`.
    fn reach(&self, s: &AxisState, x0: f64, x1: f64) -> f64 {
        self.advance(s, x0, x1).x
    }

    /// The state after one period from `s` with the command going from `x0` to `x1`.
    pub(crate) fn advance(&self, s: &AxisState, x0: f64, x1: f64) -> AxisState {
        let mut s = *s;
        self.st.step(&mut s, x0, x1);
        s
    }
}
/// Stage 1's linear inverse (no friction) of a desired correction `r` of the positions: the
/// command correction whose response is `r`, smoothed by Q.
fn learn(r: &[f64], dt: f64, m: &AxisModel, out: &mut Vec<f64>) {
    let n = r.len();
    out.clear();
    if n == 0 {
        return;
    }
    let at = |k: isize| r[k.clamp(0, n as isize - 1) as usize];
    let k_drive = m.rg * m.ka * m.kt;
    // The input correction at sample k, computed as the integration reaches it (no buffer).
    let du = |k: usize| {
        let k = k as isize;
        let rv = (at(k + 1) - at(k - 1)) / (2.0 * dt);
        let ra = (at(k + 1) - 2.0 * at(k) + at(k - 1)) / (dt * dt);
        (m.J * ra + m.B * rv) / k_drive
    };
    // First the unfiltered correction r + de into `out`, then Q in place.
    out.reserve(n);
    out.push(r[0] + 0.0);
    // The period's STAGE1_SUBSTEPS RK4 steps of this linear, time-invariant ODE (input linear
    // within the period) are one linear map of (e, ie, du_k, slope): its coefficients come
    // from running those steps on unit inputs, so each period costs eight products and no
    // division (the steps themselves divide by kd at every stage).
    let period = |e: f64, ie: f64, du0: f64, slope: f64| {
        let u = |tau: f64| du0 + slope * tau;
        if m.kd == 0.0 {
            return pi_part(m, &u, 0.0, dt, ie);
        }
        let (mut e, mut ie) = (e, ie);
        let h = dt / STAGE1_SUBSTEPS as f64;
        for j in 0..STAGE1_SUBSTEPS {
            let t = j as f64 * h;
            (e, ie) = law_step(h, m, e, ie, [u(t), u(t + 0.5 * h), u(t + h)]);
        }
        (e, ie)
    };
    let (c_e, c_ie, c_du, c_slope) = (
        period(1.0, 0.0, 0.0, 0.0),
        period(0.0, 1.0, 0.0, 0.0),
        period(0.0, 0.0, 1.0, 0.0),
        period(0.0, 0.0, 0.0, 1.0),
    );
    let (mut e, mut ie) = (0.0, 0.0);
    let mut du0 = du(0);
    for k in 0..n - 1 {
        let du1 = du(k + 1);
        let slope = (du1 - du0) / dt;
        (e, ie) = (
            c_e.0 * e + c_ie.0 * ie + (c_du.0 * du0 + c_slope.0 * slope),
            c_e.1 * e + c_ie.1 * ie + (c_du.1 * du0 + c_slope.1 * slope),
        );
        out.push(r[k + 1] + e);
        du0 = du1;
    }
    let mut prev = 0.0;
    for k in 0..n {
        let raw = out[k];
        let next = if k + 1 < n { out[k + 1] } else { raw };
        out[k] = 0.25 * prev + 0.5 * raw + 0.25 * next;
        prev = raw;
    }
}

/// What the learning iteration reached.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Refinement {
    /// Model simulations run.
    pub iterations: usize,
    /// Largest |x_k - x_model(t_k)| left, mm.
    pub residual_mm: f64,
}

/// Stage 2: corrects `cmd` (from stage 1, `cmd[0]` = `x[0]`) in place until the model's
/// response matches `x` at every sample within `tol_mm`, at most `max_iter` simulations, or
/// until an iteration no longer improves it (the best command is kept). Returns the figures
/// and the model's states at the samples for the kept command.
pub(crate) fn refine<F: Friction + ?Sized>(
    x: &[f64],
    cmd: &mut [f64],
    model: &Sampled<F>,
    tol_mm: f64,
    max_iter: usize,
) -> (Refinement, Vec<AxisState>) {
    let n = x.len();
    let mut states = Vec::with_capacity(n);
    let mut best_states = Vec::with_capacity(n);
    let mut r = vec![0.0; n];
    let mut delta = Vec::with_capacity(n);
    let mut best = f64::INFINITY;
    let mut best_cmd = cmd.to_vec();
    let mut out = Refinement::default();
    while out.iterations < max_iter.max(1) {
        model.simulate(cmd, &mut states);
        out.iterations += 1;
        let mut worst = 0.0f64;
        for k in 0..n {
            r[k] = x[k] - states[k].x;
            worst = worst.max(r[k].abs());
        }
        if worst < best {
            best = worst;
            best_cmd.copy_from_slice(cmd);
            std::mem::swap(&mut states, &mut best_states);
        } else {
            break;
        }
        if worst < tol_mm || out.iterations >= max_iter {
            break;
        }
        learn(&r, model.dt, model.m, &mut delta);
        for k in 1..cmd.len() {
            cmd[k] += delta[k];
        }
    }
    cmd.copy_from_slice(&best_cmd);
    out.residual_mm = best;
    (out, best_states)
}

/// Samples after a stretch the iteration left beyond its tolerance that [`repair`] solves too.
const REPAIR_MARGIN: usize = 20;
/// Samples after a stretch over which [`repair`] compares the solved command with the old one.
const REPAIR_HORIZON: usize = 2000;
/// Second differences beyond this, mm (200,000 mm/s^2 at 1 ms, far above the compensation's
/// own peaks on the shipped machines, some 30,000), that change sign every period for [`ALTERNATION_PERIODS`]
/// periods in a row are the alternating mode ([`alternates`]).
const ALTERNATION_MM: f64 = 0.2;
pub(crate) const ALTERNATION_PERIODS: usize = 4;

/// The command `c` swings with the alternating mode: its second difference beyond
/// [`ALTERNATION_MM`] and of the other sign each period, [`ALTERNATION_PERIODS`] periods in a
/// row. One step ahead answers so on a machine whose sampling zero lies outside the unit
/// circle (Test 2): a command swinging by millimetres a period whose response the model, a
/// low-pass, still calls close.
pub(crate) fn alternates(c: &[f64]) -> bool {
    let mut run = 0;
    let mut prev = 0.0f64;
    for w in c.windows(3) {
        let d2 = w[2] - 2.0 * w[1] + w[0];
        let big = d2.abs() > ALTERNATION_MM;
        run = if big && d2 * prev < 0.0 { run + 1 } else { 0 };
        if run >= ALTERNATION_PERIODS {
            return true;
        }
        prev = if big { d2 } else { 0.0 };
    }
    false
}

/// Longest stretch [`repair`] solves sample by sample (on the Test 2 machine the alternating
/// mode of a one-step-ahead inversion grows by 1.6% a period: 1.016^300 is about 100).
const REPAIR_MAX: usize = 300;

/// Where the learning iteration could not meet the samples (the few periods after an axis
/// that stood breaks away, in the Stribeck band, where its linear inverse is wrong and an
/// update that helps there hurts elsewhere): each stretch of samples beyond `tol_mm`, and
/// `REPAIR_MARGIN` samples after it, is solved one step ahead, X_k the root of
/// x_model(t_k; X_k) = x_k as in [`land`]. A solved stretch is kept only where it leaves a
/// smaller residual over itself and the samples after it, up to the next stretch, than the
/// command it replaces (one step ahead excites the alternating mode of the Test 2 machine, which grows
/// 1.6% a period). The samples between stretches keep their command. Runs the model once up
/// to `m_end` (the landing's last sample; the landing itself is [`land`]'s) and updates
/// `states`. Returns the largest residual left before the landing.
pub(crate) fn repair<F: Friction + ?Sized>(
    x: &[f64],
    cmd: &mut [f64],
    model: &Sampled<F>,
    states: &mut [AxisState],
    tol_mm: f64,
    m_end: usize,
) -> f64 {
    let last = m_end.saturating_sub(LANDING + 1).min(states.len().saturating_sub(1)).min(cmd.len().saturating_sub(1));
    // The stretches, from the iteration's residual: [a, b) each.
    let mut stretches = Vec::new();
    let mut k = 1;
    while k <= last {
        if (x[k] - states[k].x).abs() <= tol_mm {
            k += 1;
            continue;
        }
        let a = k;
        let mut b = k + 1;
        while b <= last && b < a + REPAIR_MAX && (b - k) <= REPAIR_MARGIN {
            if (x[b] - states[b].x).abs() > tol_mm {
                k = b;
            }
            b += 1;
        }
        stretches.push((a, b));
        k = b;
    }
    let step = |s: &AxisState, x0: f64, x1: f64| model.advance(s, x0, x1);
    // The largest residual from sample `a` to `until` (exclusive) of the command `c`, whose
    // first value is sample a - 1's, run from state `s`; the run stops where it reaches
    // `bound` (the command is then not kept, whatever follows).
    let run_from = |c: &[f64], s: AxisState, a: usize, until: usize, bound: f64, out: &mut Vec<AxisState>| {
        out.clear();
        let mut s = s;
        let mut worst = 0.0f64;
        for (w, xk) in c.windows(2).zip(&x[a..until]) {
            s = step(&s, w[0], w[1]);
            worst = worst.max((xk - s.x).abs());
            if worst >= bound {
                break;
            }
            out.push(s);
        }
        worst
    };
    let mut next = stretches.into_iter().peekable();
    let mut solved = Vec::new();
    // Until a stretch is replaced, `states` are the model's for `cmd` as they came.
    let mut changed = false;
    let mut k = 1;
    while k <= last {
        let Some(&(a, b)) = next.peek().filter(|&&(a, _)| a == k) else {
            if changed {
                states[k] = step(&states[k - 1], cmd[k - 1], cmd[k]);
            }
            k += 1;
            continue;
        };
        next.next();
        // Judged up to the next stretch (at most `REPAIR_HORIZON` samples on): what a stretch
        // leaves behind shows after it, where the old command goes on.
        let following = next.peek().map_or(last + 1, |&(a, _)| a);
        let horizon = following.min(b + REPAIR_HORIZON).max(b).min(last + 1);
        let s0 = states[a - 1];
        // The old command's residual: `states` hold its run from `s0` up to `horizon` (stepped
        // above, or as they came), the same steps `run_from` would take.
        if changed {
            for j in a..horizon {
                states[j] = step(&states[j - 1], cmd[j - 1], cmd[j]);
            }
        }
        let before = (a..horizon).map(|j| (x[j] - states[j].x).abs()).fold(0.0, f64::max);
        let mut trial = cmd[a - 1..horizon].to_vec();
        let mut s = s0;
        let mut slope = f64::NAN;
        for (i, xj) in (1..).zip(&x[a..b]) {
            let g = |xk: f64| model.reach(&s, trial[i - 1], xk) - xj;
            let g0 = g(trial[i]);
            if g0.abs() > 1e-12 {
                trial[i] = root_from(&g, trial[i], g0, &mut slope);
            }
            s = step(&s, trial[i - 1], trial[i]);
        }
        let after = run_from(&trial, s0, a, horizon, before, &mut solved);
        if after < before {
            cmd[a - 1..horizon].copy_from_slice(&trial);
            states[a..horizon].copy_from_slice(&solved);
            changed = true;
        }
        k = horizon;
    }
    // The samples after the repaired part run on from the new states.
    if changed {
        for k in last + 1..states.len().min(cmd.len()) {
            states[k] = step(&states[k - 1], cmd[k - 1], cmd[k]);
        }
    }
    (1..=last).map(|k| (x[k] - states[k].x).abs()).fold(0.0, f64::max)
}

/// Damped Gauss-Newton (Levenberg-Marquardt) on a window of the command: the samples
/// `cmd[a..b]` are chosen to minimise the squared residual x_model(t_k) - x_k over k in
/// `a..until` (`x` held at `x_end` past its end), the model starting in `s0` at sample a - 1
/// with the command `cmd[a - 1]`; `cmd` holds at least `until` samples. The Jacobian is taken by
/// differences (b - a model runs over the window an iteration). For the take-off and the stop
/// of a drive without kd, where the learning iteration's filtered update cannot follow the
/// breakaway and one step ahead is unstable. Keeps the command only where it is better;
/// returns the largest residual over the window.
#[allow(clippy::too_many_arguments)]
pub(crate) fn window_fit<F: Friction + ?Sized>(
    x: &[f64],
    x_end: f64,
    cmd: &mut [f64],
    model: &Sampled<F>,
    s0: AxisState,
    a: usize,
    b: usize,
    until: usize,
) -> f64 {
    use nalgebra::{DMatrix, DVector};
    let until = until.min(cmd.len());
    let b = b.min(until);
    if a == 0 || a >= b {
        return 0.0;
    }
    let desired = |k: usize| x.get(k).copied().unwrap_or(x_end);
    let residual = |c: &[f64], out: &mut DVector<f64>| {
        let mut s = s0;
        for k in a..until {
            s = model.advance(&s, c[k - 1], c[k]);
            out[k - a] = s.x - desired(k);
        }
    };
    let (rows, cols) = (until - a, b - a);
    let mut r = DVector::zeros(rows);
    residual(cmd, &mut r);
    let worst = |r: &DVector<f64>| r.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let mut trial = cmd.to_vec();
    let mut rt = DVector::zeros(rows);
    let mut jac = DMatrix::zeros(rows, cols);
    let mut lambda = 1e-3;
    let h = 1e-6;
    for _ in 0..WINDOW_ITERATIONS {
        if worst(&r) < 1e-7 {
            break;
        }
        for j in 0..cols {
            trial.copy_from_slice(cmd);
            trial[a + j] += h;
            residual(&trial, &mut rt);
            jac.set_column(j, &((&rt - &r) / h));
        }
        let jtj = jac.transpose() * &jac;
        let jtr = jac.transpose() * &r;
        let scale = jtj.diagonal().max().max(1e-30);
        let mut improved = false;
        for _ in 0..8 {
            let mut m = jtj.clone();
            for d in 0..cols {
                m[(d, d)] += lambda * scale;
            }
            let Some(step) = m.cholesky().map(|c| c.solve(&jtr)) else {
                lambda *= 10.0;
                continue;
            };
            trial.copy_from_slice(cmd);
            for j in 0..cols {
                trial[a + j] -= step[j];
            }
            residual(&trial, &mut rt);
            if rt.norm_squared() < r.norm_squared() {
                cmd.copy_from_slice(&trial);
                std::mem::swap(&mut r, &mut rt);
                lambda = (lambda * 0.3).max(1e-9);
                improved = true;
                break;
            }
            lambda *= 10.0;
        }
        if !improved {
            break;
        }
    }
    worst(&r)
}

/// [`window_fit`] on each stretch of samples before `last` where the model's residual for
/// `cmd` is beyond `tol_mm`, with `WINDOW_MARGIN` samples on either side (at most
/// `WINDOW_MAX` free samples a window), in order, each from the states the windows before
/// it left; `states` (the model's, for `cmd`) is kept up to date.
pub(crate) fn fit_stretches<F: Friction + ?Sized>(
    x: &[f64],
    x_end: f64,
    cmd: &mut [f64],
    model: &Sampled<F>,
    states: &mut [AxisState],
    tol_mm: f64,
    last: usize,
) {
    let n = states.len().min(cmd.len());
    let last = last.min(n);
    let mut k = 1;
    while k < last {
        if (x[k] - states[k].x).abs() <= tol_mm {
            k += 1;
            continue;
        }
        let a = k.saturating_sub(WINDOW_MARGIN).max(1);
        let mut b = k + 1;
        while b < last && b < a + WINDOW_MAX && (x[b] - states[b].x).abs() > tol_mm {
            b += 1;
        }
        let b = (b + WINDOW_MARGIN).min(a + WINDOW_MAX).min(n);
        let until = (b + WINDOW_MARGIN).min(n);
        window_fit(x, x_end, cmd, model, states[a - 1], a, b, until);
        // The states from the window on, up to where the next window may start.
        let next = (b + 1).min(n);
        for j in a..n {
            states[j] = model.advance(&states[j - 1], cmd[j - 1], cmd[j]);
            if j >= next && (x[j] - states[j].x).abs() > tol_mm {
                break;
            }
        }
        k = b.max(k + 1);
    }
    // The samples after the last window run on from the new states.
    let mut j = k.min(n);
    while j < n {
        states[j] = model.advance(&states[j - 1], cmd[j - 1], cmd[j]);
        j += 1;
    }
}

/// Samples on either side of a stretch that [`fit_stretches`] fits, and the most it fits at once.
const WINDOW_MARGIN: usize = 10;
const WINDOW_MAX: usize = 60;

/// Gauss-Newton iterations of [`window_fit`].
const WINDOW_ITERATIONS: usize = 8;

/// Samples before the end of motion that [`land`] solves one by one.
pub(crate) const LANDING: usize = 6;

/// The samples of the command and the states that [`land`] may change for a stop at `m`.
pub(crate) fn landed(m: usize) -> std::ops::RangeInclusive<usize> {
    m.saturating_sub(LANDING).max(1).min(m)..=m
}

/// The landing: the end of the motion, where the axis must stop and stick exactly at the
/// end point (once stuck, nothing later moves it by a fraction of a micron).
///
/// The plan stops at a sub-sample instant with the deceleration still on, but the drive
/// torque can only change its slope at a sample (X is linear within a period), and while it
/// is beyond the breakaway torque a stopping axis does not stick: it reverses. Within the hold
/// band the axis can only coast on friction, more gently than the plan decelerates. So the
/// stop is moved to `m`, the first sample at the end point, and the axis is made to arrive
/// there at rest: (X_{m-1}, X_m) solve x(t_m) = x_end and xdot(t_m) = 0 by Newton's method,
/// at the cost of a small error at t_{m-1} (at most about acc dt^2 / 16, 0.2 um at
/// 3000 mm/s^2 and 1 ms). Before that, X_k for the `LANDING` samples up to m - 2 are roots
/// of x_model(t_k; X_k) = x_k, solved one step ahead (monotone in X_k: relative degree
/// one) by a bracket and Illinois regula falsi to 1e-12 mm; over so few samples the sampling
/// zero near -1 cannot grow. `states` (the model's, for `cmd`) is updated up to `m`.
pub(crate) fn land<F: Friction + ?Sized>(
    x: &[f64],
    cmd: &mut [f64],
    model: &Sampled<F>,
    states: &mut [AxisState],
    m: usize,
) {
    // A one-period motion (no plan makes one) keeps its stage-2 command.
    if m < 2 || m >= x.len() {
        return;
    }
    let step = |s: &AxisState, x0: f64, x1: f64| model.advance(s, x0, x1);
    for k in *landed(m).start()..m - 1 {
        let s = states[k - 1];
        let g = |xk: f64| model.reach(&s, cmd[k - 1], xk) - x[k];
        let g0 = g(cmd[k]);
        if g0.abs() > 1e-12 {
            cmd[k] = root_near(&g, cmd[k], g0);
        }
        states[k] = step(&s, cmd[k - 1], cmd[k]);
    }
    let s0 = states[m - 2];
    let x_end = x[m];
    let dt = model.dt;
    // Residual in mm: position and velocity times dt.
    let resid = |p: [f64; 2]| {
        let s1 = step(&s0, cmd[m - 2], p[0]);
        let s2 = step(&s1, p[0], p[1]);
        [s2.x - x_end, s2.v * dt]
    };
    let mut p = [cmd[m - 1], cmd[m]];
    let mut r = resid(p);
    let norm = |r: [f64; 2]| r[0].abs().max(r[1].abs());
    for _ in 0..30 {
        if norm(r) < 1e-12 {
            break;
        }
        let h = 1e-7;
        let ra = resid([p[0] + h, p[1]]);
        let rb = resid([p[0], p[1] + h]);
        let jac = [[(ra[0] - r[0]) / h, (rb[0] - r[0]) / h], [(ra[1] - r[1]) / h, (rb[1] - r[1]) / h]];
        let det = jac[0][0] * jac[1][1] - jac[0][1] * jac[1][0];
        if det == 0.0 || !det.is_finite() {
            break;
        }
        let d = [(jac[1][1] * r[0] - jac[0][1] * r[1]) / det, (jac[0][0] * r[1] - jac[1][0] * r[0]) / det];
        // Backtracking: stiction makes the map kinked near the solution.
        let mut lambda = 1.0;
        let mut improved = false;
        while lambda > 1e-4 {
            let q = [p[0] - lambda * d[0], p[1] - lambda * d[1]];
            let rq = resid(q);
            if norm(rq) < norm(r) {
                (p, r, improved) = (q, rq, true);
                break;
            }
            lambda *= 0.5;
        }
        if !improved {
            break;
        }
    }
    (cmd[m - 1], cmd[m]) = (p[0], p[1]);
    states[m - 1] = step(&s0, cmd[m - 2], cmd[m - 1]);
    states[m] = step(&states[m - 1], cmd[m - 1], cmd[m]);
}

/// A root of the nondecreasing `g` near `x0` (g(x0) = g0 != 0): bracket by doubling steps
/// away from x0 against the sign of g0, then Illinois regula falsi. Without a bracket within
/// 1 m it returns x0.
fn root_near(g: &dyn Fn(f64) -> f64, x0: f64, g0: f64) -> f64 {
    let mut unknown = f64::NAN;
    root_from(g, x0, g0, &mut unknown)
}

/// How far past the root that the last slope predicts [`root_from`] takes its first step, so
/// that the step brackets it wherever the slope has not grown.
const SLOPE_REACH: f64 = 1.25;

/// [`root_near`] with `slope`, the secant slope of `g` between x0 and the root of the last
/// solve nearby (NaN: none), for the first step: [`SLOPE_REACH`] times as far as the slope
/// puts the root, rather than |g0|, from which the doubling took some 9 steps to bracket a root
/// of one step ahead (a period's response is about a tenth of the command's change). The
/// secant of this solve is left in `slope`.
fn root_from(g: &dyn Fn(f64) -> f64, x0: f64, g0: f64, slope: &mut f64) -> f64 {
    let root = bracket_and_solve(g, x0, g0, *slope);
    *slope = match root {
        Some((c, gc)) if c != x0 => (gc - g0) / (c - x0),
        _ => f64::NAN,
    };
    root.map_or(x0, |r| r.0)
}

/// The root and g there, or `None` without a bracket within 1 m.
fn bracket_and_solve(g: &dyn Fn(f64) -> f64, x0: f64, g0: f64, slope: f64) -> Option<(f64, f64)> {
    let dir = -g0.signum();
    let (mut a, mut ga) = (x0, g0);
    // A slope from a flat stretch (a stuck axis) may put the root beyond the bracket's reach:
    // then the doubling from the residual, as without one.
    let from_slope = SLOPE_REACH * g0.abs() / slope;
    let mut step = if slope > 0.0 && from_slope < 1e3 { from_slope } else { g0.abs().max(1e-9) };
    let (mut b, mut gb) = (x0, g0);
    let mut found = false;
    while step < 1e3 {
        b = x0 + dir * step;
        gb = g(b);
        if gb == 0.0 {
            return Some((b, gb));
        }
        if gb.signum() != ga.signum() {
            found = true;
            break;
        }
        (a, ga) = (b, gb);
        step *= 2.0;
    }
    if !found {
        return None;
    }
    // The values of g at a and b, before Illinois halves the one that stays.
    let (mut ta, mut tb) = (ga, gb);
    let mut side = 0;
    for _ in 0..100 {
        let c = b - gb * (b - a) / (gb - ga);
        let c = if c.is_finite() && (c - a) * (c - b) < 0.0 { c } else { 0.5 * (a + b) };
        let gc = g(c);
        if gc.abs() <= 1e-12 || (b - a).abs() <= 1e-14 {
            return Some((c, gc));
        }
        if gc.signum() == gb.signum() {
            (b, gb, tb) = (c, gc, gc);
            if side == 1 {
                ga *= 0.5;
            }
            side = 1;
        } else {
            (a, ga, ta) = (c, gc, gc);
            if side == -1 {
                gb *= 0.5;
            }
            side = -1;
        }
    }
    Some(if ga.abs() < gb.abs() { (a, ta) } else { (b, tb) })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::NoFriction;

    fn machine(j: f64, b: f64) -> AxisModel {
        AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: j, B: b, kp: 1000.0, ki: 1000.0, kd: 10.0 }
    }

    /// x = 10 (1 - cos 2 pi t) mm, sampled at 1 ms.
    fn wave(n: usize) -> Vec<f64> {
        (0..n).map(|k| 10.0 * (1.0 - (std::f64::consts::TAU * k as f64 * 1e-3).cos())).collect()
    }

    /// The causal sample-by-sample inversion of the linear loop (the model is linear in X_k
    /// without friction, so two evaluations give the root): its largest |X - x|.
    fn one_step_ahead(m: &AxisModel, x: &[f64]) -> f64 {
        let model = Sampled::new(m, &NoFriction, 1e-3, 4, None);
        let mut s = AxisState::at_rest(x[0]);
        let mut prev = x[0];
        let mut worst = 0.0f64;
        for &target in &x[1..] {
            let a = model.reach(&s, prev, 0.0);
            let b = model.reach(&s, prev, 1.0);
            let xk = (target - a) / (b - a);
            servo::step(m, &NoFriction, &mut s, prev, xk, 1e-3, 4);
            prev = xk;
            worst = worst.max((xk - target).abs());
            if !worst.is_finite() || worst > 1e3 {
                break;
            }
        }
        worst
    }

    #[test]
    fn the_substep_map_is_the_rk4_step() {
        let m = machine(0.003, 0.006);
        let h = 5e-4;
        let map = substep_map(h, &m);
        let (e, ie, u) = (1.3e-3, -2.1e-6, [0.7, -0.4, 2.5]);
        let rhs = |u: f64, e: f64, ie: f64| ((u - m.kp * e - m.ki * ie) / m.kd, e);
        let k1 = rhs(u[0], e, ie);
        let k2 = rhs(u[1], e + 0.5 * h * k1.0, ie + 0.5 * h * k1.1);
        let k3 = rhs(u[1], e + 0.5 * h * k2.0, ie + 0.5 * h * k2.1);
        let k4 = rhs(u[2], e + h * k3.0, ie + h * k3.1);
        let direct = [
            e + h / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
            ie + h / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
        ];
        for (row, want) in map.iter().zip(direct) {
            let got = row[0] * e + row[1] * ie + row[2] * u[0] + row[3] * u[1] + row[4] * u[2];
            assert!((got - want).abs() <= 1e-15 * want.abs().max(1e-9), "{got} vs {want}");
        }
    }

    #[test]
    fn one_step_ahead_inversion_diverges_on_test2_but_not_on_test1() {
        // The sampling zero near -1: inside for Test 1, outside for Test 2.
        let x = wave(2000);
        assert!(one_step_ahead(&machine(0.003, 0.006), &x) < 1.0);
        assert!(one_step_ahead(&machine(0.01, 0.02), &x) > 100.0);
    }

    #[test]
    fn refinement_meets_the_samples_of_a_linear_loop() {
        for m in [machine(0.003, 0.006), machine(0.01, 0.02)] {
            let x = wave(1001);
            let model = Sampled::new(&m, &NoFriction, 1e-3, 2, None);
            let (e, _) = pid_law(&x, 1e-3, &m, &NoFriction);
            let mut cmd: Vec<f64> = x.iter().zip(&e).map(|(x, e)| x + e).collect();
            let (r, _) = refine(&x, &mut cmd, &model, 1e-9, 6);
            assert!(r.residual_mm < 2e-5, "{r:?}");
            assert!(cmd.iter().zip(&x).all(|(c, x)| (c - x).abs() < 1.0));
        }
    }

    #[test]
    fn stage_one_alone_is_within_a_micron_on_a_smooth_wave() {
        let m = machine(0.01, 0.02);
        let x = wave(1001);
        let (e, _) = pid_law(&x, 1e-3, &m, &NoFriction);
        let cmd: Vec<f64> = x.iter().zip(&e).map(|(x, e)| x + e).collect();
        let mut states = Vec::new();
        Sampled::new(&m, &NoFriction, 1e-3, 4, None).simulate(&cmd, &mut states);
        let worst = states.iter().zip(&x).map(|(s, x)| (s.x - x).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-3, "{worst}");
    }

    #[test]
    fn the_alternating_mode_is_told_from_a_kick() {
        // A take-off's kick: large second differences, once.
        let kick = [0.0, 0.0, 0.5, 0.6, 0.7, 0.8, 0.9];
        assert!(!alternates(&kick));
        // The mode: 0.4 mm of the other sign every period.
        let swing: Vec<f64> = (0..12).map(|k| 4.7 + if k % 2 == 0 { 0.1 } else { -0.1 }).collect();
        assert!(alternates(&swing));
        // The same, below the threshold: the decaying alternation of one step ahead on Test 1.
        let small: Vec<f64> = (0..12).map(|k| 4.7 + if k % 2 == 0 { 0.01 } else { -0.01 }).collect();
        assert!(!alternates(&small));
    }

    #[test]
    fn the_last_roots_slope_brackets_the_next_in_fewer_steps() {
        // One step ahead's shape: a period's response about a tenth of the command's change.
        let calls = std::cell::Cell::new(0);
        let g = |x: f64| {
            calls.set(calls.get() + 1);
            0.1 * (x - 0.003) + 2.0 * (x - 0.003).powi(3)
        };
        let mut slope = f64::NAN;
        let first = root_from(&g, 0.0, g(0.0), &mut slope);
        assert_eq!(first, root_near(&g, 0.0, g(0.0)), "without a slope, the same steps");
        assert!((first - 0.003).abs() < 1e-9 && slope > 0.09 && slope < 0.11, "{first} {slope}");
        // The next sample's root, a little further on: from the slope the first left, and without.
        let g2 = |x: f64| g(x) - 0.1 * 0.0002;
        calls.set(0);
        let plain = root_near(&g2, first, g2(first));
        // Each count without the call for g at the start.
        let without = calls.replace(0) - 1;
        let next = root_from(&g2, first, g2(first), &mut slope);
        let with = calls.get() - 1;
        assert!((next - 0.0032).abs() < 1e-9 && (next - plain).abs() < 1e-11, "{next} {plain}");
        assert!(with * 2 < without, "{with} evaluations with the slope, {without} without");
        // A slope from a flat stretch that puts the root out of the bracket's reach: the
        // doubling finds it all the same.
        let mut flat = 1e-12;
        assert!((root_from(&g, 0.0, g(0.0), &mut flat) - 0.003).abs() < 1e-9);
    }

    #[test]
    fn a_root_is_found_next_to_a_flat_stretch() {
        // Flat (stuck) between -1 and 1, rising on both sides.
        let g = |x: f64| if x > 1.0 { x - 1.0 } else if x < -1.0 { x + 1.0 } else { 0.0 } - 0.5;
        let r = root_near(&g, 0.0, g(0.0));
        assert!((r - 1.5).abs() < 1e-9, "{r}");
    }
}
