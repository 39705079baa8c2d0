//! Inverse dynamics: from the desired trajectory x of one axis, the command X = x + e whose
//! closed-loop response is x. Two methods: the paper's (spline + RK4 of eq. 13) and a
//! sample-exact inversion of the sampled model.
//!
//! Both share the end of a section (`tail.rs`): the command comes back to the programmed end
//! point while the axis stands there, held by stiction, in as few periods as the breakaway
//! torque allows (10 to 44 ms on the butterfly; without stiction, `--friction none`, the PID
//! law's slow root makes it seconds).
//!
//! Measured against the twin with the reshaper given the plant's own friction
//! (`cargo test --release --test reshape -- --nocapture`), on the butterfly planned at
//! 150 mm/s and 3000 mm/s^2, largest tracking error, x / y:
//!
//! | machine | unshaped | paper | exact | Test 3 (J +25%, B -25%), exact |
//! | --- | --- | --- | --- | --- |
//! | Test 1 | 400 / 376 um | 7.0 / 3.2 um | 0.22 / 0.18 um | 53 / 51 um |
//! | Test 2 | 940 / 957 um | 14.4 / 2.1 um | 0.22 / 0.18 um | 233 / 239 um |
//!
//! With the shipped profiles' trained friction (SNN) instead of the plant's: 0.24 / 0.19 um
//! (Test 1) and 0.23 / 0.22 um (Test 2). A friction known 1% too high costs 2.2 to 2.7 um
//! (1% of 2000 Nm at 150 mm/s is 2 V of u, 2 um of e).

mod creep;
mod exact;
mod kin;
mod paper;
mod spline;
mod table;
mod tail;

pub use exact::Refinement;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Sample-exact inversion of the sampled model (default): the PID law integrated with
    /// sub-sample reversals, then corrected on the model until it meets every sample.
    #[default]
    Exact,
    /// The seed paper's method, kept for comparison.
    Paper,
}

use crate::AXES;
use crate::servo::{AxisModel, AxisState, Friction};

/// The machine of one axis as the reshaper knows it: dynamics, gains and learned friction.
pub struct AxisDrive<'a> {
    pub model: AxisModel,
    pub friction: &'a (dyn Friction + Sync),
}

/// Residuals of the exact method's iteration from which its samples are repaired one step ahead
/// (`exact::repair`), mm. Below it stand the 0.1 to 0.3 um that a command linear between the
/// samples leaves at the plan's acceleration jumps (`exact.rs`), which a one-step solve could
/// only trade for the alternating mode, at the cost of a root solve per sample.
const REPAIR_FROM_MM: f64 = 3e-4;

/// Sections from this many samples on run the exact method with the friction tabulated
/// (`table.rs`: 4100 evaluations to build, against some 50 a sample without it).
const TABULATE_FROM: usize = 1000;

/// Least learning iterations of the exact method for a drive without kd: its inverse has no
/// low-pass of its own (its gain near the Nyquist frequency is some 240 times the loop's on the
/// paper's machines), so Q alone keeps the update smooth and it converges more slowly.
const PI_ITERATIONS: usize = 30;
/// Samples of the windows fitted at the take-off and the stop of a drive without kd.
const PI_WINDOW: usize = 40;
/// Samples before a section's stop from which the state it leaves is run on the command as
/// written (`Options::written`).
const WRITTEN_WINDOW: usize = 200;

/// Tuning of the reshaper; the defaults are the product's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Options {
    /// RK4 sub-steps per period of the model inside the exact method; 0 picks them from the
    /// loop's speed ([`auto_substeps`]). The twin locates its friction events inside a
    /// sub-step, so the count changes only its RK4 error: on the shipped machines the reshaped
    /// command's tracking error in the twin (20 sub-steps) is the same to 1 nm with 2 to 20 of
    /// them in the reshaper, which runs the model several times per sample.
    pub substeps: usize,
    /// Most model simulations of the exact method's learning iteration.
    pub max_iterations: usize,
    /// The exact method stops when the model matches every sample within this, mm.
    pub tolerance_mm: f64,
    /// Fraction of the breakaway torque that the tail lets the drive use while the axis stands.
    pub hold_fraction: f64,
    /// The tail ends once |e| is below this, mm (0.1 um).
    pub settle_mm: f64,
    /// Longest tail, s.
    pub max_tail_s: f64,
    /// Also predict the tracking error of the reshaped command with the reshaper's own model
    /// ([`Reshaped::predicted_mm`]; a model run more for the paper's method) and, in
    /// [`reshape_section_with`], of the unshaped one.
    pub predict: bool,
    /// Where the axis does not stand at the section's first point when it starts (after the
    /// controller's rapid, whose settling dwell reached its bound with the axis still off or
    /// creeping), the exact method brings it onto the planned path over this long, s, instead
    /// of asking for the path from the first period (a gap of microns closed in one period:
    /// a command that alternates by tenths of a millimetre).
    pub catch_up_s: f64,
    /// The step of the written command, mm (0: not rounded). A creep into a standstill
    /// (`creep.rs`) needs steps well below its distance; coarser output stands as planned.
    pub resolution_mm: f64,
    /// The quantum `(scale, pow)` of the written command (`emit::quantum`; `None`: not
    /// rounded). The state a section leaves ([`Reshaped::end`]) is the model's on the command
    /// as written over its last 200 samples before the stop: where the axis
    /// stands after it decides what its integrator does through the standstill that follows,
    /// and the rounding moves that by hundredths of a micron (tenths, in inches at 4 decimals).
    pub written: Option<(f64, f64)>,
    /// How long each axis stands after the section at least, s (`post` looks ahead: through
    /// dwells and the sections that move the other axes; 0 where it does not know). Where that
    /// is long, the axis's last stop lands short and its tail leaves the drive wound towards
    /// the breakaway edge, so that the standstill creeps in (`tail::pin_level`).
    pub stands_after: [f64; AXES],
}

impl Default for Options {
    fn default() -> Self {
        Options {
            substeps: 0,
            max_iterations: 3,
            tolerance_mm: 1e-5,
            hold_fraction: 0.5,
            settle_mm: 1e-4,
            max_tail_s: 10.0,
            predict: false,
            catch_up_s: 0.05,
            resolution_mm: 0.0,
            written: None,
            stands_after: [0.0; AXES],
        }
    }
}

impl Options {
    /// The position the command `x` gives as written ([`Options::written`]), mm.
    fn written_mm(&self, x: f64) -> f64 {
        self.written.map_or(x, |q| crate::emit::round_written(x, q))
    }
}

/// Sub-steps for the reshaper's model: the step times the sum of the closed-loop pole
/// magnitudes, (B + rg ka kt kd) / J, within 0.1 per sub-step (RK4 error far below 1e-9 of
/// the motion), at least 2, at most the twin's [`crate::servo::DEFAULT_SUBSTEPS`].
pub fn auto_substeps(m: &AxisModel, dt: f64) -> usize {
    // The damping's rate, or the loop's natural frequency where it is larger (a drive with
    // little or no kd).
    let k = m.rg * m.ka * m.kt;
    let rate = ((m.B + k * m.kd) / m.J).max((k * m.kp / m.J).sqrt());
    ((dt * rate / 0.1).ceil() as usize).clamp(2, crate::servo::DEFAULT_SUBSTEPS)
}

/// One reshaped axis.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Reshaped {
    /// The command samples X, at least as many as the desired ones.
    pub cmd: Vec<f64>,
    /// Samples appended after the desired ones to bring the command back to the end point.
    pub tail: usize,
    /// What the exact method's iteration reached (default for the paper's method).
    pub refinement: Refinement,
    /// With [`Options::predict`]: the tracking error the model predicts for the reshaped
    /// command, mm (the unshaped one is [`predict_unshaped`]'s).
    pub predicted_mm: Option<f64>,
    /// The model's state at the command's last sample: where the next section starts from.
    pub end: AxisState,
}

/// The tracking error that the reshaper's own model (the profile's dynamics and the friction it
/// was given, never the twin's `plant`) predicts for an axis, largest over its samples, mm.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Prediction {
    /// With the planned trajectory itself as the command.
    pub unshaped_mm: f64,
    /// With the reshaped command (not rounded to the written digits).
    pub reshaped_mm: f64,
}

impl Prediction {
    /// The larger of two predictions, field by field (over the sections of a job).
    pub fn max(self, o: Prediction) -> Prediction {
        Prediction {
            unshaped_mm: self.unshaped_mm.max(o.unshaped_mm),
            reshaped_mm: self.reshaped_mm.max(o.reshaped_mm),
        }
    }
}

/// Whether the reshaper can invert an axis's loop with `method`. The exact method integrates
/// the PID law kd e' + kp e + ki ∫e = u for e; without kd (a PI or P drive) the law is
/// algebraic in e, e = (u - ki ∫e) / kp, and ∫e follows a first-order ODE, so it needs
/// kp > 0 and ki >= 0. The paper's method integrates kd e'' + kp e' + ki e = u' (eq. 13), which
/// needs kd > 0. `Err` says why, for a diagnostic.
pub fn invertible(m: &AxisModel, method: Method) -> Result<(), String> {
    let pid = m.kp > 0.0 && m.ki >= 0.0 && m.kd >= 0.0 && m.J > 0.0;
    match method {
        Method::Exact if pid => Ok(()),
        Method::Paper if pid && m.kd > 0.0 => Ok(()),
        Method::Paper if pid => Err(format!(
            "the paper's method integrates kd e'' + kp e' + ki e = u', which needs kd > 0; this drive has \
             kp {}, ki {}, kd {} (the exact method, the default, reshapes it)",
            m.kp, m.ki, m.kd
        )),
        _ => Err(format!(
            "the reshaper inverts position loops with kp > 0, ki >= 0 and kd >= 0; this one has kp {}, ki {}, kd {}",
            m.kp, m.ki, m.kd
        )),
    }
}

/// Reshapes one axis: from the desired samples `x` (at rest at both ends, period `dt`), the
/// command samples X. The result is at least as long as `x`: where the command has not come
/// back to the end point when x stops, samples follow until it has.
pub fn reshape_axis(x: &[f64], dt: f64, drive: &AxisDrive, method: Method) -> Vec<f64> {
    reshape_axis_with(x, dt, drive, method, &Options::default()).cmd
}

/// [`reshape_axis`] with explicit options and the figures of the run.
pub fn reshape_axis_with(x: &[f64], dt: f64, drive: &AxisDrive, method: Method, opts: &Options) -> Reshaped {
    let start = AxisState::at_rest(x.first().copied().unwrap_or(0.0));
    reshape_axis_from(x, dt, drive, method, opts, start, 0.0)
}

/// [`reshape_axis_with`] for an axis whose model stands in `start` when the section begins
/// (SPEC.md "The whole timeline": the state everything before it left, the command at `x[0]`)
/// and stands `stands_s` after it at least (0 where nothing is known;
/// [`Options::stands_after`]).
pub fn reshape_axis_from(
    x: &[f64],
    dt: f64,
    drive: &AxisDrive,
    method: Method,
    opts: &Options,
    start: AxisState,
    stands_s: f64,
) -> Reshaped {
    let m = &drive.model;
    let f = drive.friction;
    // Each long standstill after a motion (up to the next one or the section's end) is reached by
    // a creep (`creep.rs`).
    let crept = creep::into_standstills(x, dt, m, opts.resolution_mm);
    let x = crept.as_deref().unwrap_or(x);
    // A long standstill after the section is crept into through the section's end (its command
    // ends at the end point, the axis short of it: `short_of_end`), the tail winding the drive
    // within a share of the standstill (`tail::Pin`). Not for a drive
    // without kd, whose stop is fitted over a window with no tail of its own (`shape`).
    let end_point = x.last().copied();
    let short = (stands_s > 0.0 && method == Method::Exact && m.kd > 0.0)
        .then(|| creep::short_of_end(x, m, opts.resolution_mm))
        .flatten()
        .and_then(|(y, c)| {
            let u_edge = f.breakaway(c.signum()) / (m.ka * m.kt);
            Some((y, tail::Pin::new(m, u_edge, c, end_point?, stands_s)?))
        });
    let pin = short.as_ref().map(|(_, pin)| *pin);
    let x = short.as_ref().map_or(x, |(y, _)| y.as_slice());
    let n = x.len();
    let still = x.windows(2).all(|w| w[0] == w[1]);
    // `post` refuses the loops the method cannot invert (`invertible`).
    if n < 2 || still || invertible(m, method).is_err() || dt <= 0.0 {
        let x_cmd = x.last().map_or(start.x, |&x| opts.written_mm(x));
        let end = stand(drive, start, x_cmd, n.saturating_sub(1), dt);
        return Reshaped { cmd: x.to_vec(), end, ..Default::default() };
    }
    let x_end = x[n - 1];
    // The central-difference velocity is zero from one sample after the motion ends.
    let stop = kin::motion_end(x) + 1;
    let mut xd: Vec<f64> = x[..n.min(stop + 1)].to_vec();
    xd.resize(stop + 1, x_end);
    if method == Method::Exact && n >= TABULATE_FROM {
        let table = table_for(x, dt, m, f);
        shape(n, x_end, &xd, stop, dt, m, &table, method, opts, start, pin)
    } else {
        shape(n, x_end, &xd, stop, dt, m, f, method, opts, start, pin)
    }
}

/// The state of an axis that stands while its command holds at `x_cmd` for `duration_s`: held
/// by stiction, its integral grows with the error it stands at (a drive's held torque). An
/// axis still moving when the hold begins (a controller rapid whose settling reached its bound)
/// is left as it is: an approximation, not a model run.
pub fn hold(s: AxisState, x_cmd: f64, duration_s: f64) -> AxisState {
    if s.v != 0.0 {
        return s;
    }
    AxisState { ie: s.ie + (x_cmd - s.x) * duration_s, ..s }
}

/// Most periods [`stand`] runs the model for (100 s of the command held): beyond, the axis has
/// crept onto its command long since and is [`hold`]'s.
const STAND_MAX_PERIODS: usize = 100_000;

/// The state of an axis whose command holds at `x_cmd` for `periods` periods of `dt`, run
/// through the drive's model: [`hold`] while stiction holds it (the drive's torque drifting
/// with the error it stands at), the model itself where that torque reaches the breakaway and
/// the axis creeps towards its command (or where it was still moving). After a long
/// standstill the machine stands so, its torque at the breakaway edge.
pub fn stand(drive: &AxisDrive, s: AxisState, x_cmd: f64, periods: usize, dt: f64) -> AxisState {
    let (m, f) = (&drive.model, drive.friction);
    if dt <= 0.0 || periods == 0 {
        return s;
    }
    let kakt = m.ka * m.kt;
    let (hi, lo) = (f.breakaway(1.0), -f.breakaway(-1.0));
    // The drive's torque of an axis standing at `s` (no kd term: neither it nor its command moves).
    let torque = |s: &AxisState| kakt * (m.kp * (x_cmd - s.x) + m.ki * s.ie);
    let stepper = crate::servo::Stepper::new(m, f, dt, auto_substeps(m, dt));
    let (mut s, mut left, mut stepped) = (s, periods, 0);
    while left > 0 {
        if stepped >= STAND_MAX_PERIODS {
            // Crept long since: the integrator holds the drive at most at the breakaway edge (it
            // creeps on by nanometres whenever it would exceed it).
            let held = hold(s, x_cmd, left as f64 * dt);
            if held.v != 0.0 || m.ki == 0.0 {
                return held;
            }
            let u = torque(&held);
            let edge = if u > hi {
                hi
            } else if u < lo {
                lo
            } else {
                return held;
            };
            return AxisState { ie: (edge / kakt - m.kp * (x_cmd - held.x)) / m.ki, ..held };
        }
        if s.v == 0.0 {
            // Stuck, the command constant: the drive's torque is linear in time.
            let rate = kakt * m.ki * (x_cmd - s.x);
            let to_edge = if rate > 0.0 {
                (hi - torque(&s)) / rate
            } else if rate < 0.0 {
                (lo - torque(&s)) / rate
            } else {
                f64::INFINITY
            };
            // Whole periods that certainly stay inside the band, in one go.
            let free =
                if to_edge.is_finite() { ((to_edge / dt).floor().max(1.0) as usize - 1).min(left) } else { left };
            if free == left {
                return hold(s, x_cmd, left as f64 * dt);
            }
            s = hold(s, x_cmd, free as f64 * dt);
            left -= free;
        }
        stepper.step(&mut s, x_cmd, x_cmd);
        left -= 1;
        stepped += 1;
    }
    s
}

/// The reshaping proper, from the desired samples `xd` cut one sample after the motion ends
/// (`stop`) of a motion of `n` samples ending at `x_end`, for a friction type known at compile time (the table's
/// look-up is then inlined in the model's inner loop).
#[allow(clippy::too_many_arguments)]
fn shape<F: Friction + ?Sized>(
    n: usize,
    x_end: f64,
    xd: &[f64],
    stop: usize,
    dt: f64,
    m: &AxisModel,
    f: &F,
    method: Method,
    opts: &Options,
    start: AxisState,
    pin: Option<tail::Pin>,
) -> Reshaped {
    // The command starts where the one before left it (the section's first point); the axis may
    // stand elsewhere (`catch_up`).
    let cmd0 = xd[0];
    let caught;
    let (xd, offset_mm) = match method {
        Method::Exact => {
            let (c, off) = catch_up(xd, stop, dt, start, opts.catch_up_s);
            caught = c;
            (caught.as_deref().unwrap_or(xd), off)
        }
        Method::Paper => (xd, 0.0),
    };
    let (e, end) = match method {
        Method::Paper => paper::errors(xd, dt, m, f),
        Method::Exact => exact::pid_law_from(xd, dt, m, f, tail::EndState { e: cmd0 - start.x, ie: start.ie }),
    };
    let mut cmd: Vec<f64> = xd.iter().zip(&e).map(|(x, e)| x + e).collect();
    cmd[0] = cmd0;
    let mut refinement = Refinement::default();
    let substeps = if opts.substeps == 0 { auto_substeps(m, dt) } else { opts.substeps };
    let model = exact::Sampled::new(m, f, dt, substeps, Some(start));
    let kakt = m.ka * m.kt;
    let u_hold = opts.hold_fraction * f.breakaway(1.0).min(f.breakaway(-1.0)) / kakt;
    let max_tail = (opts.max_tail_s / dt).ceil() as usize;
    // `pin`: the axis stands short of the end point (`creep::short_of_end`); the tail ends with
    // the command at the end point exactly and the drive wound towards the edge on that side.
    let with_tail = |cmd: &mut Vec<f64>, end: tail::EndState| match pin {
        Some(pin) => {
            let tail = tail::settle_pinned(m, dt, end, &pin, max_tail);
            cmd.extend(tail.iter().map(|e| x_end + e));
            if let Some(last) = cmd.last_mut() {
                *last = pin.p;
            }
        }
        None => {
            let tail = tail::settle(m, dt, end, u_hold, opts.settle_mm, max_tail);
            cmd.extend(tail.iter().map(|e| x_end + e));
        }
    };
    // The model's state at sample `stepped_to` of the command.
    let (end_state, stepped_to);
    let pd = m.kd > 0.0;
    if method == Method::Exact {
        // The exact method lands the axis at rest on the first sample at the end point, then
        // the tail brings the command back. `finish` does both on a refined command and runs
        // the model from before the landing to the tail's end: the state it leaves, and the
        // largest error there (a command the learning could not see beyond its samples shows
        // it: the alternating mode of the Test 2 machine).
        let m_end = stop - 1;
        let finish = |mut cmd: Vec<f64>, mut states: Vec<AxisState>| {
            let from;
            if pd {
                let span = exact::landed(m_end);
                let unlanded = (cmd[span.clone()].to_vec(), states[span.clone()].to_vec());
                exact::land(xd, &mut cmd, &model, &mut states, m_end);
                cmd.truncate(m_end + 1);
                let landed = tail::EndState { e: cmd[m_end] - x_end, ie: states[m_end].ie };
                with_tail(&mut cmd, landed);
                // A landing from a state far from the one it expects can answer with the
                // alternating mode too (Test 2); the tail alone then brings the command back.
                let around = m_end.saturating_sub(exact::LANDING + exact::ALTERNATION_PERIODS + 2);
                if exact::alternates(&cmd[around..]) {
                    cmd.truncate(m_end + 1);
                    cmd[span.clone()].copy_from_slice(&unlanded.0);
                    states[span].copy_from_slice(&unlanded.1);
                    let end = tail::EndState { e: cmd[m_end] - x_end, ie: states[m_end].ie };
                    with_tail(&mut cmd, end);
                }
                from = m_end.saturating_sub(exact::LANDING + 1);
            } else {
                // A drive without kd is of relative degree two: one period of command moves the
                // axis by dt^2 terms, so two samples cannot stop it (that solve asks for metres).
                // The stop is fitted over a window instead: the last samples of the motion and
                // a tail that then holds the end point, judged while it holds.
                let a = (m_end + 1).saturating_sub(PI_WINDOW).max(1);
                from = a - 1;
                cmd.truncate(m_end + 1);
                cmd.resize(m_end + 1 + 2 * PI_WINDOW, x_end);
                let until = cmd.len();
                exact::window_fit(xd, x_end, &mut cmd, &model, states[from], a, m_end + 1 + PI_WINDOW, until);
            }
            let mut s = states[from];
            let mut worst = 0.0f64;
            for k in from + 1..cmd.len() {
                s = model.advance(&s, cmd[k - 1], cmd[k]);
                worst = worst.max((xd.get(k).unwrap_or(&x_end) - s.x).abs());
            }
            // The state left is the one the command as written leaves.
            if opts.written.is_some() {
                let w0 = from.saturating_sub(WRITTEN_WINDOW);
                s = states[w0];
                for w in cmd[w0..].windows(2) {
                    s = model.advance(&s, opts.written_mm(w[0]), opts.written_mm(w[1]));
                }
            }
            (cmd, s, worst)
        };
        let iterations = if pd { opts.max_iterations } else { opts.max_iterations.max(PI_ITERATIONS) };
        let (r, mut states) = exact::refine(xd, &mut cmd, &model, opts.tolerance_mm, iterations);
        refinement = r;
        if !pd && m_end > 2 * PI_WINDOW {
            // A drive without kd cannot step its torque (no kd e' term), so where the plan asks
            // for a jump (a take-off, a reversal, a stop inside the section) the filtered learning
            // update leaves an error; those stretches are fitted over windows (see `finish`).
            exact::fit_stretches(xd, x_end, &mut cmd, &model, &mut states, REPAIR_FROM_MM, m_end + 1 - PI_WINDOW);
            refinement.residual_mm = (0..=m_end).map(|k| (xd[k] - states[k].x).abs()).fold(0.0, f64::max);
        }
        // One step ahead is unstable for a drive without kd (the sampling zero of relative
        // degree two lies outside the unit circle).
        let repaired = (pd && refinement.residual_mm > REPAIR_FROM_MM).then(|| {
            let (mut c, mut st) = (cmd.clone(), states.clone());
            let left = exact::repair(xd, &mut c, &model, &mut st, REPAIR_FROM_MM, m_end);
            (c, st, left)
        });
        let plain = finish(cmd, states);
        // The repair is kept only where the whole motion, landing and tail included, is
        // closer than without it, and its command does not alternate.
        let chosen = match repaired {
            Some((c, st, left)) if left < refinement.residual_mm => {
                let fixed = finish(c, st);
                // Nor where its command swings with the alternating mode.
                if left.max(fixed.2) < refinement.residual_mm.max(plain.2) && !exact::alternates(&fixed.0) {
                    refinement.residual_mm = left;
                    fixed
                } else {
                    plain
                }
            }
            _ => plain,
        };
        (cmd, end_state) = (chosen.0, chosen.1);
        stepped_to = cmd.len() - 1;
    } else {
        with_tail(&mut cmd, end);
        (end_state, stepped_to) = (start, 0);
    }
    if cmd.len() < n {
        // A pinned tail ends at the end point, the axis short of it.
        cmd.resize(n, pin.map_or(x_end, |pin| pin.p));
    }
    let tail = cmd.len() - n;
    // The exact method's iteration has run the model on its command already: its residual at
    // the samples is the prediction (the landing and the tail only meet the end point).
    // Against the planned path, a catch-up counts as the error it is (its gap at the start).
    let predicted_mm = opts.predict.then(|| {
        if method == Method::Exact {
            refinement.residual_mm.max(offset_mm)
        } else {
            model_error(xd, x_end, &cmd, dt, m, f, opts)
        }
    });
    // The state the command leaves: the model run on to its end (on the command as written).
    let mut s = end_state;
    for w in cmd[stepped_to..].windows(2) {
        s = model.advance(&s, opts.written_mm(w[0]), opts.written_mm(w[1]));
    }
    Reshaped { cmd, tail, refinement, predicted_mm, end: s }
}

/// Where the axis starts off the section's first point `xd[0]`, or still moving (`start`), the
/// desired samples `xd` with the gap closed over `catch_up_s` (at most the motion's `stop`
/// samples): the offset from the axis's position and velocity to the path's, a quintic Hermite
/// that ends with zero velocity and acceleration, added to the path; `None` where the axis
/// stands still within [`CATCH_UP_FROM_MM`] of the point. Also the gap, mm.
fn catch_up(xd: &[f64], stop: usize, dt: f64, start: AxisState, catch_up_s: f64) -> (Option<Vec<f64>>, f64) {
    // The planned section starts at rest at its first point.
    let (d0, d1) = (start.x - xd[0], start.v);
    if (d0.abs() <= CATCH_UP_FROM_MM && d1 == 0.0) || catch_up_s.is_nan() || catch_up_s <= 0.0 {
        return (None, 0.0);
    }
    let n = ((catch_up_s / dt).ceil() as usize).clamp(2, stop.max(2));
    let t = n as f64 * dt;
    let mut out = xd.to_vec();
    for (k, x) in out.iter_mut().enumerate().take(n) {
        let s = k as f64 / n as f64;
        let (s2, s3) = (s * s, s * s * s);
        let (s4, s5) = (s3 * s, s3 * s2);
        *x += d0 * (1.0 - 10.0 * s3 + 15.0 * s4 - 6.0 * s5) + d1 * t * (s - 6.0 * s3 + 8.0 * s4 - 3.0 * s5);
    }
    (Some(out), d0.abs())
}

/// A start further than this from the section's first point is caught up ([`catch_up`]), mm.
/// Landings and their tails leave an axis standing within half a micron of the point (held
/// there by stiction), which the first period closes without harm; the controller's rapid
/// leaves tens of microns where its settling dwell reaches its bound.
const CATCH_UP_FROM_MM: f64 = 2e-3;

/// The largest |x - x_model| when the model runs `cmd` (the desired position holds `x_end`
/// after `x`), mm.
fn model_error<F: Friction + ?Sized>(
    x: &[f64],
    x_end: f64,
    cmd: &[f64],
    dt: f64,
    m: &AxisModel,
    f: &F,
    opts: &Options,
) -> f64 {
    let substeps = if opts.substeps == 0 { auto_substeps(m, dt) } else { opts.substeps };
    let pos = crate::servo::run_with(m, f, cmd, dt, substeps).pos;
    pos.iter().enumerate().fold(0.0f64, |e, (k, p)| e.max((x.get(k).unwrap_or(&x_end) - p).abs()))
}

/// The friction tabulated for the model runs of the desired samples `x`: just past their top
/// speed (beyond the table the model itself answers, and a trained network counts evaluations
/// outside its training range as the job's).
fn table_for<'f>(x: &[f64], dt: f64, m: &AxisModel, f: &'f (dyn Friction + Sync)) -> table::Table<'f> {
    let omega_max = kin::velocities(x, dt).iter().fold(0.0f64, |a, v| a.max(v.abs())) / m.rg;
    table::Table::new(f, 1.02 * omega_max + 50.0)
}

/// The tracking error the reshaper's model predicts for the desired samples `x` run as they
/// stand (unshaped), mm: independent of the reshaping, so it runs beside it.
pub fn predict_unshaped(x: &[f64], dt: f64, drive: &AxisDrive, opts: &Options) -> f64 {
    let (m, f) = (&drive.model, drive.friction);
    let Some(&x_end) = x.last() else { return 0.0 };
    if x.len() >= TABULATE_FROM {
        model_error(x, x_end, x, dt, m, &table_for(x, dt, m, f), opts)
    } else {
        model_error(x, x_end, x, dt, m, f, opts)
    }
}

/// Reshapes every axis that has a drive; the others are copied. All axes are padded with
/// their last value to the longest result.
pub fn reshape_section(
    points: &[[f64; AXES]],
    dt: f64,
    drives: &[Option<AxisDrive>; AXES],
    method: Method,
) -> Vec<[f64; AXES]> {
    reshape_section_with(points, dt, drives, method, &Options::default()).0
}

/// [`reshape_section`] with explicit options, and each reshaped axis's prediction (with
/// [`Options::predict`]).
pub fn reshape_section_with(
    points: &[[f64; AXES]],
    dt: f64,
    drives: &[Option<AxisDrive>; AXES],
    method: Method,
    opts: &Options,
) -> (Vec<[f64; AXES]>, [Option<Prediction>; AXES]) {
    let first = points.first().copied().unwrap_or([0.0; AXES]);
    let s = reshape_section_from(points, dt, drives, method, opts, &first.map(AxisState::at_rest));
    (s.command, s.predicted)
}

/// A reshaped section.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SectionShape {
    pub command: Vec<[f64; AXES]>,
    /// Each reshaped axis's prediction (with [`Options::predict`]).
    pub predicted: [Option<Prediction>; AXES],
    /// Each axis's model state at the command's end (the start's, for an axis without a drive).
    pub end: [AxisState; AXES],
}

/// [`reshape_section_with`] from the states the model stands in at the section's start.
pub fn reshape_section_from(
    points: &[[f64; AXES]],
    dt: f64,
    drives: &[Option<AxisDrive>; AXES],
    method: Method,
    opts: &Options,
    start: &[AxisState; AXES],
) -> SectionShape {
    // The axes are independent: in parallel (the result does not depend on the scheduling).
    // The unshaped predictions are tasks of their own, taken after the reshapes: three axes on
    // two cores leave a core idle for a third of the reshaping, which they fill.
    let tasks = if opts.predict { 2 * AXES } else { AXES };
    let mut done: Vec<(Vec<f64>, Option<f64>, f64, AxisState)> = in_order(tasks, |j| {
        let a = j % AXES;
        let x: Vec<f64> = points.iter().map(|p| p[a]).collect();
        match (&drives[a], j < AXES) {
            (Some(d), true) => {
                let r = reshape_axis_from(&x, dt, d, method, opts, start[a], opts.stands_after[a]);
                (r.cmd, r.predicted_mm, 0.0, r.end)
            }
            (Some(d), false) => (Vec::new(), None, predict_unshaped(&x, dt, d, opts), start[a]),
            (None, true) => (x, None, 0.0, start[a]),
            (None, false) => (Vec::new(), None, 0.0, start[a]),
        }
    });
    let unshaped: Vec<f64> = done.drain(AXES..).map(|d| d.2).collect();
    let predicted = std::array::from_fn(|a| {
        done[a].1.map(|reshaped_mm| Prediction { unshaped_mm: unshaped.get(a).copied().unwrap_or(0.0), reshaped_mm })
    });
    let end = std::array::from_fn(|a| done[a].3);
    let cols: Vec<Vec<f64>> = done.into_iter().map(|c| c.0).collect();
    SectionShape { command: merge_axes(&cols), predicted, end }
}

/// `job(0)` to `job(tasks - 1)` on the pool's threads, each thread taking the next job in this
/// order as it finishes one; their results in job order. A parallel iterator splits the jobs
/// between the threads beforehand: on the CAM raster one thread got the reshapes of X and Z
/// (380 ms) and the other that of Y and the three predictions (255 ms).
fn in_order<T: Send>(tasks: usize, job: impl Fn(usize) -> T + Sync) -> Vec<T> {
    use rayon::prelude::*;
    use std::sync::atomic::{AtomicUsize, Ordering};
    let next = AtomicUsize::new(0);
    let threads = rayon::current_num_threads().clamp(1, tasks.max(1));
    let mut done: Vec<(usize, T)> = (0..threads)
        .into_par_iter()
        .flat_map_iter(|_| {
            std::iter::from_fn(|| {
                let j = next.fetch_add(1, Ordering::Relaxed);
                (j < tasks).then(|| (j, job(j)))
            })
            .collect::<Vec<_>>()
        })
        .collect();
    done.sort_by_key(|d| d.0);
    done.into_iter().map(|d| d.1).collect()
}

/// The per-axis results of a section as samples: every axis padded with its last value to the
/// longest (missing axes are 0).
pub fn merge_axes(cols: &[Vec<f64>]) -> Vec<[f64; AXES]> {
    let n = cols.iter().map(Vec::len).max().unwrap_or(0);
    let col = |a: usize| cols.get(a).map_or(&[][..], Vec::as_slice);
    (0..n).map(|k| std::array::from_fn(|a| *col(a).get(k).or(col(a).last()).unwrap_or(&0.0))).collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::{DEFAULT_SUBSTEPS, Stribeck, run};

    const PLANT: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };

    fn model() -> AxisModel {
        AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 }
    }

    /// Reshapes `x` by both methods and checks the contract: starts at x[0], ends at the end
    /// point, at least as long; returns the exact method's largest error in the twin, mm.
    fn check(x: &[f64]) -> f64 {
        let drive = AxisDrive { model: model(), friction: &PLANT };
        let mut worst = 0.0;
        for method in [Method::Paper, Method::Exact] {
            let cmd = reshape_axis(x, 1e-3, &drive, method);
            assert!(cmd.len() >= x.len());
            assert_eq!(cmd.first(), x.first());
            assert_eq!(cmd.last(), x.last());
            let pos = run(&model(), &PLANT, &cmd, 1e-3, DEFAULT_SUBSTEPS).pos;
            let end = x.last().copied().unwrap_or(0.0);
            let err = pos.iter().enumerate().map(|(k, p)| (x.get(k).unwrap_or(&end) - p).abs()).fold(0.0, f64::max);
            if method == Method::Exact {
                worst = err;
            }
        }
        worst
    }

    #[test]
    fn a_standing_axis_is_the_model_standing() {
        // Stopped 10 um short of its command, its drive's torque 20 V from the breakaway edge:
        // the integrator reaches the edge after some 2 s and the axis creeps onto its command.
        // `stand` is the model run period by period (within 1e-12: it jumps over the periods
        // stiction certainly holds); `hold` alone leaves the axis short with its torque beyond the edge.
        let drive = AxisDrive { model: model(), friction: &PLANT };
        let (dt, x_cmd) = (1e-3, 10.0);
        let edge = PLANT.breakaway(1.0) / (5.0 * 2.0);
        let e = 1e-2;
        let s0 = AxisState { x: x_cmd - e, v: 0.0, ie: (edge - 20.0 - 1000.0 * e) / 1000.0 };
        for periods in [1_500, 5_000, 20_000] {
            let mut s = s0;
            let stepper = crate::servo::Stepper::new(&drive.model, drive.friction, dt, auto_substeps(&drive.model, dt));
            for _ in 0..periods {
                stepper.step(&mut s, x_cmd, x_cmd);
            }
            let stood = stand(&drive, s0, x_cmd, periods, dt);
            assert!(
                (stood.x - s.x).abs() < 1e-12 && (stood.ie - s.ie).abs() < 1e-12,
                "{periods}: {stood:?} against {s:?}"
            );
            assert!((stood.v - s.v).abs() < 1e-9, "{periods}: {stood:?} against {s:?}");
        }
        // After 20 s it stands on its command (within a nanometre), its torque at the edge.
        let s = stand(&drive, s0, x_cmd, 20_000, dt);
        assert!((s.x - x_cmd).abs() < 1e-6, "{s:?}");
        assert!((1000.0 * (x_cmd - s.x) + 1000.0 * s.ie - edge).abs() < 0.01, "{s:?}");
        let held = hold(s0, x_cmd, 20.0);
        assert_eq!(held.x, s0.x);
        assert!(1000.0 * e + 1000.0 * held.ie > edge + 100.0);
        // A week of standing: the model for its first 100 s, then held at the edge, never past it.
        let week = stand(&drive, s0, x_cmd, 604_800_000, dt);
        let u = 5.0 * 2.0 * (1000.0 * (x_cmd - week.x) + 1000.0 * week.ie);
        assert!(u.abs() <= PLANT.breakaway(1.0) + 1e-6 && (week.x - x_cmd).abs() < 1e-6, "{week:?}");
        // Within the band all along, `stand` is `hold`.
        assert_eq!(stand(&drive, s0, x_cmd, 1_500, dt), hold(s0, x_cmd, 1.5));
    }

    #[test]
    fn short_and_standing_motions_keep_the_contract() {
        assert_eq!(check(&[]), 0.0);
        assert_eq!(check(&[1.0]), 0.0);
        assert_eq!(check(&[1.0, 1.0, 1.0]), 0.0);
        // 1.5 um in one period from rest to rest: not a motion a plan makes, nor one the axis
        // can follow exactly.
        let e = check(&[0.0, 0.0015]);
        assert!(e < 1.5e-3, "{e}");
        let e = check(&[0.0, 0.0015, 0.003]);
        assert!(e < 1e-3, "{e}");
        let e = check(&[0.0, 0.0015, 0.006, 0.0105, 0.012, 0.012]);
        assert!(e < 1e-3, "{e}");
    }

    #[test]
    fn jobs_taken_in_order_come_back_in_order() {
        assert_eq!(in_order(7, |j| j * j), vec![0, 1, 4, 9, 16, 25, 36]);
        assert!(in_order(0, |j| j).is_empty());
    }

    #[test]
    fn auto_substeps_of_the_shipped_machines() {
        assert_eq!(auto_substeps(&model(), 1e-3), 2);
        let stiff = AxisModel { J: 0.0001, ..model() };
        assert_eq!(auto_substeps(&stiff, 1e-3), 20);
    }
}
