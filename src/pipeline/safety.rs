//! Safety checks of a section's written command against the machine: its travel (an error:
//! nothing is written), the speeds the friction network was trained on, and the controller's
//! own velocity and acceleration limits (G93 blocks: warnings; the reshaped command's peaks: a
//! figure of the job). Pure functions, called per section.

use crate::diag::{Diagnostic, Span};
use crate::interp::{Feed, Section};
use crate::machine::limits::{acceleration_peak, velocity_peak};
use crate::machine::{AxisProfile, Profile};
use crate::plan::Trajectory;
use crate::{AXES, AXIS_NAMES};

/// Excess over the travel that counts, mm (well under any written digit).
const TRAVEL_EPS_MM: f64 = 1e-9;

/// What a job has already warned about: each warning comes once per axis per job. One per job,
/// made before its first section.
#[derive(Clone, Debug, PartialEq)]
pub struct SafetyState {
    /// The command is reshaped with the trained friction (not `--no-reshape`, not
    /// `--friction none`): only then do the trained speeds matter.
    uses_friction: bool,
    /// The command is reshaped (not `--no-reshape`): it differs from the trajectory and is
    /// checked on its own.
    reshaped: bool,
    range_warned: [bool; AXES],
    /// The reshaped command's largest |velocity| and |acceleration| per axis so far (a figure
    /// of the job's summary where it exceeds the axis's limits, not a warning: nearly every
    /// reshaped job has it).
    vel_peak: [f64; AXES],
    acc_peak: [f64; AXES],
    /// Inverse-time (G93) blocks beyond an axis's velocity or acceleration limit.
    timed_warned: [bool; AXES],
    /// How long each axis has stood since it last moved, s (`None`: not known, after a state the
    /// post cannot know), and whether a take-off after a standstill longer than the training
    /// log's has been warned of.
    standing_s: [Option<f64>; AXES],
    standstill_warned: [bool; AXES],
    /// A reshaped section written at a step too coarse for the reshaping has been warned of.
    step_warned: bool,
}

impl SafetyState {
    /// The state of a job whose command is (`uses_friction`) or is not reshaped with the
    /// profile's trained friction.
    pub fn new(uses_friction: bool) -> Self {
        SafetyState::job(true, uses_friction)
    }

    /// The state of a job whose command is `reshaped` or is the trajectory itself
    /// (`--no-reshape`), with or without the trained friction.
    pub fn job(reshaped: bool, uses_friction: bool) -> Self {
        SafetyState {
            uses_friction: uses_friction && reshaped,
            reshaped,
            range_warned: [false; AXES],
            vel_peak: [0.0; AXES],
            acc_peak: [0.0; AXES],
            timed_warned: [false; AXES],
            standing_s: [None; AXES],
            standstill_warned: [false; AXES],
            step_warned: false,
        }
    }

    /// Time passing between sections (a dwell, the controller's settling) with every axis
    /// standing; `None`: what the machine did is not known (a tool change, a pause, the
    /// controller's own moves), and the standstills start again.
    pub fn stand(&mut self, s: Option<f64>) {
        for t in &mut self.standing_s {
            *t = match (s, *t) {
                (Some(s), Some(t)) => Some(t + s),
                _ => None,
            };
        }
    }
}

/// A reshaped command's peak beyond an axis's limit, over a job.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BeyondLimit {
    pub axis: usize,
    /// "velocity" or "acceleration".
    pub what: &'static str,
    pub peak: f64,
    pub limit: f64,
    pub unit: &'static str,
}

impl SafetyState {
    /// Where the reshaped command of the job so far exceeds an axis's velocity or acceleration
    /// limit (a controller that enforces its own limits would clip it and lose the
    /// compensation there), in axis order.
    pub fn beyond_limits(&self, profile: &Profile) -> Vec<BeyondLimit> {
        let mut out = Vec::new();
        for (axis, ax) in profile.axes.iter().enumerate() {
            let Some(ax) = ax else { continue };
            if ax.exceeds_velocity(self.vel_peak[axis]) {
                let (peak, limit) = (self.vel_peak[axis], ax.vel_max_mm_s);
                out.push(BeyondLimit { axis, what: "velocity", peak, limit, unit: "mm/s" });
            }
            if ax.exceeds_acceleration(self.acc_peak[axis]) {
                let (peak, limit) = (self.acc_peak[axis], ax.acc_max_mm_s2);
                out.push(BeyondLimit { axis, what: "acceleration", peak, limit, unit: "mm/s^2" });
            }
        }
        out
    }
}

impl Default for SafetyState {
    /// A job reshaped with the trained friction (post's default).
    fn default() -> Self {
        SafetyState::new(true)
    }
}

/// Checks one section's command (the samples written, the reshaped X or the trajectory itself
/// under `--no-reshape`) against the profile: an error per axis whose command leaves its
/// `travel_mm`; once per job and axis, a warning where the desired speeds leave the omega range
/// of the trained friction and where G93 blocks ask for more than the axis's limits. Each
/// diagnostic names the block (the span of the move) where it happens. The reshaped command's
/// peaks are kept in `seen` ([`SafetyState::beyond_limits`]) for the job's summary.
/// The standstills of axis `a` in a section whose desired samples are `xd` (the command
/// `samples` long), the first one continuing the standstill the section began with: a warning,
/// once per job and axis, at the first take-off after one longer than any in the log the
/// friction was trained on; then the standstill after the axis's last motion, carried on.
fn check_standstill(
    a: usize,
    ax: &crate::machine::AxisProfile,
    xd: &[f64],
    samples: usize,
    dt: f64,
    seen: &mut SafetyState,
    block: &dyn Fn(usize) -> crate::diag::Span,
) -> Option<Diagnostic> {
    let trained = ax.friction.as_ref().and_then(|f| f.standstill_max_s);
    // Each take-off (the first sample of a motion after a standstill) with the standstill
    // before it, s; `None` where it began before what the post knows.
    let mut found = None;
    let mut stood = seen.standing_s[a];
    let mut still_from = 0usize;
    let mut moving = false;
    for (k, w) in xd.windows(2).enumerate() {
        let moves = w[1] != w[0];
        if moves && !moving {
            let t = stood.map(|t| t + (k - still_from) as f64 * dt);
            if let (Some(t), Some(limit)) = (t, trained)
                && found.is_none()
                && t > limit.max(STANDSTILL_FLOOR_S)
            {
                found = Some((k + 1, t, limit));
            }
            stood = Some(0.0);
        }
        if !moves && moving {
            still_from = k;
        }
        moving = moves;
    }
    seen.standing_s[a] = if moving {
        Some(0.0)
    } else {
        stood.map(|t| t + (samples.saturating_sub(1).saturating_sub(still_from)) as f64 * dt)
    };
    let (k, t, limit) = found.filter(|_| !seen.standstill_warned[a])?;
    seen.standstill_warned[a] = true;
    Some(
        Diagnostic::warning(
            block(k),
            format!(
                "axis {} moves here after standing {t:.1} s, longer than any standstill in the log its \
                 friction was trained on ({limit:.1} s): how the drive holds and breaks away after so long \
                 was not measured",
                AXIS_NAMES[a]
            ),
        )
        .with_hint(
            "record the machine's log with standstills as long as the job's (a G4 between moves of the excitation \
             program) and train again",
        ),
    )
}

/// Written steps from this, mm, lose what the reshaping corrects: its figures are tenths of a
/// micron (an inch program at 4 decimals writes 2.54 um steps).
const COARSE_STEP_MM: f64 = 1e-3;

/// A reshaped section written at a step coarser than [`COARSE_STEP_MM`] (once a job): the
/// rounding alone is up to half a step of tracking error, and more where an axis stands.
fn check_step(
    section: &Section,
    profile: &Profile,
    seen: &mut SafetyState,
    block: &dyn Fn(usize) -> Span,
) -> Option<Diagnostic> {
    let step = crate::emit::step_mm(&section.output, profile.decimals);
    if !seen.reshaped || seen.step_warned || step < COARSE_STEP_MM {
        return None;
    }
    seen.step_warned = true;
    let unit = if section.output.writes_inch() { "an inch" } else { "a mm" };
    Some(
        Diagnostic::warning(
            block(0),
            format!(
                "the reshaped command is written at {} decimals of {unit}, steps of {:.2} um: its corrections are \
                 tenths of a micron, and the rounding alone costs up to half a step",
                profile.decimals,
                step * 1e3
            ),
        )
        .with_hint(if section.output.writes_inch() {
            "set `decimals = 6` in the profile for inch programs (0.025 um steps)"
        } else {
            "set `decimals = 4` or more in the profile"
        }),
    )
}

/// Standstills up to this long are not warned of, whatever the log had, s.
const STANDSTILL_FLOOR_S: f64 = 1.0;

pub fn check_section(
    section: &Section,
    trajectory: &Trajectory,
    command: &[[f64; AXES]],
    profile: &Profile,
    seen: &mut SafetyState,
) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let block = |k: usize| block_of(section, trajectory, k);
    let dt = trajectory.period_s;
    diags.extend(check_step(section, profile, seen, &block));
    let moved = trajectory.moved_axes();
    let timed = section.moves.iter().any(|m| matches!(m.feed, Feed::InverseTime { .. }));
    for (a, ax) in profile.axes.iter().enumerate() {
        let Some(ax) = ax else { continue };
        let name = AXIS_NAMES[a];
        let x: Vec<f64> = command.iter().map(|p| p[a]).collect();
        if let Some(travel) = ax.travel_mm {
            diags.extend(check_travel(name, &x, &trajectory.axis(a), travel, &block));
        }
        if seen.uses_friction {
            diags.extend(check_standstill(a, ax, &trajectory.axis(a), command.len(), dt, seen, &block));
        }
        if !moved[a] && x.windows(2).all(|w| w[0] == w[1]) {
            continue;
        }
        if let Some(snn) = ax.friction.as_ref().filter(|_| seen.uses_friction && !seen.range_warned[a]) {
            let [lo, hi] = snn.trained_range();
            let xd = trajectory.axis(a);
            let beyond = (0..xd.len()).find(|&k| {
                let omega = central_velocity(&xd, k, dt) / ax.model.rg;
                omega < lo || omega > hi
            });
            if let Some(k) = beyond {
                seen.range_warned[a] = true;
                let peak = (0..xd.len())
                    .map(|k| central_velocity(&xd, k, dt) / ax.model.rg)
                    .fold(0.0f64, |m, w| if w.abs() > m.abs() { w } else { m });
                diags.push(
                    Diagnostic::warning(
                        block(k),
                        format!(
                            "axis {name} runs at omega {peak:.0} rad/s, outside the range its friction was trained on \
                             ({lo:.0} to {hi:.0} rad/s): the friction there is extrapolated"
                        ),
                    )
                    .with_hint(
                        "log the machine at speeds that cover the job's and train again, \
                         or lower the feed",
                    ),
                );
            }
        }
        // The planner keeps every limit; inverse-time blocks keep their programmed durations
        // instead, whatever they ask of the axes.
        if timed && !seen.timed_warned[a] {
            let xd = trajectory.axis(a);
            if let Some((k, what, peak, limit, unit)) = beyond_limits(&xd, dt, ax) {
                seen.timed_warned[a] = true;
                diags.push(
                    Diagnostic::warning(
                        block(k),
                        format!(
                            "the inverse-time (G93) blocks ask axis {name} for {what} {peak:.1} {unit}, above its \
                             {limit:.1} {unit}: timed blocks keep their programmed durations, the planner does not \
                             slow them"
                        ),
                    )
                    .with_hint("give those blocks longer durations (a smaller F under G93), or program them under G94"),
                );
            }
        }
        if !seen.reshaped {
            continue;
        }
        if let Some((_, v)) = velocity_peak(&x, dt) {
            seen.vel_peak[a] = seen.vel_peak[a].max(v.abs());
        }
        if let Some((_, acc)) = acceleration_peak(&x, dt) {
            seen.acc_peak[a] = seen.acc_peak[a].max(acc.abs());
        }
    }
    diags
}

/// The first of the velocity and acceleration limits that `x` exceeds: (sample, what, peak,
/// limit, unit).
fn beyond_limits(x: &[f64], dt: f64, ax: &AxisProfile) -> Option<(usize, &'static str, f64, f64, &'static str)> {
    if let Some((k, peak)) = velocity_peak(x, dt)
        && ax.exceeds_velocity(peak)
    {
        return Some((k + 1, "velocity", peak.abs(), ax.vel_max_mm_s, "mm/s"));
    }
    if let Some((k, peak)) = acceleration_peak(x, dt)
        && ax.exceeds_acceleration(peak)
    {
        return Some((k, "acceleration", peak.abs(), ax.acc_max_mm_s2, "mm/s^2"));
    }
    None
}

/// The span of the move that command sample `k` belongs to; samples past the trajectory (the
/// tail that brings the command back) belong to the section's last move.
fn block_of(section: &Section, trajectory: &Trajectory, k: usize) -> Span {
    let k = k.min(trajectory.points.len().saturating_sub(1));
    let m = trajectory.move_of_sample(k);
    section.moves.get(m).or(section.moves.last()).map_or_else(Span::default, |m| m.span)
}

/// Velocity at sample `k` by central differences, at rest beyond both ends.
fn central_velocity(x: &[f64], k: usize, dt: f64) -> f64 {
    let at = |i: isize| x[i.clamp(0, x.len() as isize - 1) as usize];
    let k = k as isize;
    (at(k + 1) - at(k - 1)) / (2.0 * dt)
}

/// An error when an axis's command leaves its travel: at the block of the largest excess.
fn check_travel(
    axis: char,
    command: &[f64],
    desired: &[f64],
    [lo, hi]: [f64; 2],
    block: &impl Fn(usize) -> Span,
) -> Option<Diagnostic> {
    let excess = |v: f64| (lo - v).max(v - hi);
    let (k, worst) = command
        .iter()
        .enumerate()
        .map(|(k, &v)| (k, excess(v)))
        .fold((0, f64::NEG_INFINITY), |best, cur| if cur.1 > best.1 { cur } else { best });
    if worst <= TRAVEL_EPS_MM {
        return None;
    }
    let programmed = desired.iter().any(|&v| excess(v) > TRAVEL_EPS_MM);
    let what = if programmed { "the programmed path" } else { "the reshaped command" };
    let side = if command[k] < lo { "below" } else { "above" };
    let hint = if programmed {
        "move the part or the program's work offset so that the path lies inside the travel".to_string()
    } else {
        format!(
            "the reshaped command leaves the path by up to the tracking error it removes (at a slow reversal, \
             the friction's share of it): keep the path {worst:.4} mm further from the {axis} limit"
        )
    };
    Some(
        Diagnostic::error(
            block(k),
            format!(
                "{what} leaves the {axis} travel [{lo}, {hi}] mm by {worst:.4} mm ({axis} {:.4} mm, {side} the limit)",
                command[k]
            ),
        )
        .with_hint(hint),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{Curve, Line, Vec3};
    use crate::interp::{Move, OutputMode};
    use crate::machine;

    const PROFILE: &str = include_str!("../../machines/paper-test1.toml");

    /// A section of straight X moves through `xs` (the move of block i spans bytes 10 i ..
    /// 10 i + 9), each from rest to rest in `n` periods along a half cosine.
    fn section(xs: &[f64], n: usize) -> (Section, Trajectory) {
        let mut moves = Vec::new();
        let mut points = vec![[xs[0], 0.0, 0.0]];
        let mut move_end_sample = Vec::new();
        for (i, w) in xs.windows(2).enumerate() {
            let (p0, p1) = (Vec3::new(w[0], 0.0, 0.0), Vec3::new(w[1], 0.0, 0.0));
            moves.push(Move {
                curve: Curve::Line(Line { p0, p1 }),
                feed: Feed::Rate { mm_s: 100.0 },
                line: i as u32 + 2,
                span: Span::new(10 * i, 10 * i + 9),
            });
            for j in 1..=n {
                let f = 0.5 - 0.5 * (std::f64::consts::PI * j as f64 / n as f64).cos();
                points.push([w[0] + (w[1] - w[0]) * f, 0.0, 0.0]);
            }
            move_end_sample.push(points.len() - 1);
        }
        let start = Vec3::new(xs[0], 0.0, 0.0);
        let output = OutputMode { inch: false, dense_mm: false, incremental: false, inverse_time: false, feed: None };
        let s = Section { start, moves, inline: Vec::new(), output };
        (s, Trajectory { period_s: 1e-3, points, move_end_sample })
    }

    /// Checks the diagnostics of one section's command (the trajectory plus `offset(k)` on X at
    /// sample k) as `severity@span.start: message` lines, after `edit`ing the profile; the
    /// expected lines are matched as prefixes.
    fn check(
        xs: &[f64],
        n: usize,
        offset: impl Fn(usize) -> f64,
        edit: impl Fn(&mut Profile),
        seen: &mut SafetyState,
        expected: &[&str],
    ) {
        let mut profile = machine::load(PROFILE).unwrap();
        edit(&mut profile);
        let (s, t) = section(xs, n);
        let command: Vec<[f64; AXES]> =
            t.points.iter().enumerate().map(|(k, p)| [p[0] + offset(k), p[1], p[2]]).collect();
        let got: Vec<String> = check_section(&s, &t, &command, &profile, seen)
            .iter()
            .map(|d| format!("{}@{}: {}", if d.is_error() { "error" } else { "warning" }, d.span.start, d.message))
            .collect();
        assert_eq!(got.len(), expected.len(), "{got:#?}");
        for (g, e) in got.iter().zip(expected) {
            assert!(g.starts_with(e), "{g}\n  does not start with\n{e}");
        }
    }

    fn travel(lo: f64, hi: f64) -> impl Fn(&mut Profile) {
        move |p: &mut Profile| p.axes[0].as_mut().unwrap().travel_mm = Some([lo, hi])
    }

    #[test]
    fn a_command_within_everything_is_quiet() {
        check(&[0.0, 10.0, 5.0], 200, |_| 0.0, travel(-1.0, 11.0), &mut SafetyState::default(), &[]);
    }

    #[test]
    fn leaving_the_travel_is_an_error_at_the_worst_block() {
        // The command overshoots the turn at 10 (sample 200, the end of block 0) by 25 um.
        let bump = |k: usize| if k == 200 { 0.025 } else { 0.0 };
        let big = |p: &mut Profile| {
            travel(-1.0, 10.01)(p);
            p.axes[0].as_mut().unwrap().acc_max_mm_s2 = 1e6;
        };
        check(
            &[0.0, 10.0, 5.0],
            200,
            bump,
            big,
            &mut SafetyState::default(),
            &["error@0: the reshaped command leaves the X travel [-1, 10.01] mm by 0.0150 mm (X 10.0250 mm, above"],
        );
        check(
            &[0.0, 10.0, 5.0],
            200,
            |_| 0.0,
            travel(6.0, 20.0),
            &mut SafetyState::default(),
            &["error@0: the programmed path leaves the X travel [6, 20] mm by 6.0000 mm (X 0.0000 mm, below"],
        );
    }

    #[test]
    fn speeds_beyond_the_trained_range_warn_once_per_axis_per_job() {
        // 16 mm in 100 ms peaks at 251 mm/s, omega 50000 rad/s, beyond the trained 30933; the
        // range is passed first in block 1 (bytes 10..19).
        let mut seen = SafetyState::default();
        let fast = |p: &mut Profile| {
            let ax = p.axes[0].as_mut().unwrap();
            (ax.vel_max_mm_s, ax.acc_max_mm_s2) = (1000.0, 1e5);
        };
        let warn = "warning@10: axis X runs at omega 50";
        check(&[0.0, 1.0, 17.0], 100, |_| 0.0, fast, &mut seen, &[warn]);
        check(&[0.0, 1.0, 17.0], 100, |_| 0.0, fast, &mut seen, &[]);
        check(&[0.0, 1.0, 17.0], 100, |_| 0.0, fast, &mut SafetyState::default(), &[warn]);
        // Not when the friction is not used (`--no-reshape`, `--friction none`).
        check(&[0.0, 1.0, 17.0], 100, |_| 0.0, fast, &mut SafetyState::new(false), &[]);
    }

    #[test]
    fn a_take_off_after_a_standstill_longer_than_the_logs_warns_once() {
        let trained =
            |p: &mut Profile| p.axes[0].as_mut().unwrap().friction.as_mut().unwrap().standstill_max_s = Some(1.5);
        // The first standstill of a job began before the post knew the axis: not counted.
        let mut seen = SafetyState::default();
        check(&[1.0, 1.0, 2.0], 2000, |_| 0.0, trained, &mut seen, &[]);
        // 2 s standing inside a section (the zero-length move, block 1), then a take-off in
        // block 2 (bytes 20..29).
        let warn = "warning@20: axis X moves here after standing 2.0 s, longer than any standstill in the log its \
                    friction was trained on (1.5 s)";
        check(&[0.0, 1.0, 1.0, 2.0], 2000, |_| 0.0, trained, &mut seen, &[warn]);
        check(&[0.0, 1.0, 1.0, 2.0], 2000, |_| 0.0, trained, &mut seen, &[]);
        // Carried over sections and dwells: 1 s after the last motion, a dwell of 1 s.
        let mut seen = SafetyState::default();
        check(&[0.0, 1.0, 1.0], 1000, |_| 0.0, trained, &mut seen, &[]);
        seen.stand(Some(1.0));
        check(&[1.0, 2.0], 1000, |_| 0.0, trained, &mut seen, &["warning@0: axis X moves here after standing 2.0 s"]);
        // Not after a state the post cannot know, nor where the log said nothing.
        let mut seen = SafetyState::default();
        check(&[0.0, 1.0, 1.0], 1000, |_| 0.0, trained, &mut seen, &[]);
        seen.stand(None);
        check(&[1.0, 1.0, 1.0, 2.0], 1000, |_| 0.0, trained, &mut seen, &[]);
        check(&[0.0, 1.0, 1.0, 1.0, 2.0], 1000, |_| 0.0, |_| {}, &mut SafetyState::default(), &[]);
    }

    #[test]
    fn a_command_beyond_the_axis_limits_is_a_figure_of_the_job() {
        // A step of 10 um at sample 100 (block 0) adds 10 mm/s to the peak 78.5 mm/s there,
        // and +-10000 mm/s^2 around it: no warning, the job's figures.
        let step = |k: usize| if k >= 100 { 0.01 } else { 0.0 };
        let slow = |p: &mut Profile| p.axes[0].as_mut().unwrap().vel_max_mm_s = 80.0;
        let mut seen = SafetyState::default();
        check(&[0.0, 10.0, 12.0], 200, step, slow, &mut seen, &[]);
        let mut profile = machine::load(PROFILE).unwrap();
        slow(&mut profile);
        let beyond = seen.beyond_limits(&profile);
        let text: Vec<String> = beyond.iter().map(|b| format!("{} {:.1} {}", b.what, b.peak, b.limit)).collect();
        assert_eq!(text.len(), 2, "{text:?}");
        assert_eq!(text[0], "velocity 88.5 80");
        assert!(text[1].starts_with("acceleration 100"), "{text:?}");
        // A command that leaves its start point with a step of 5 um more than the path (0.6 um):
        // 5617 mm/s^2 from rest.
        let lead = |k: usize| if k >= 1 { 0.005 } else { 0.0 };
        let mut seen = SafetyState::default();
        check(&[0.0, 10.0], 200, lead, |_| {}, &mut seen, &[]);
        let beyond = seen.beyond_limits(&machine::load(PROFILE).unwrap());
        assert_eq!(beyond.len(), 1);
        assert_eq!(format!("{:.1}", beyond[0].peak), "5616.8");
        // The planned trajectory itself (--no-reshape) is not a reshaped command.
        let mut plain = SafetyState::job(false, false);
        check(&[0.0, 10.0], 200, lead, |_| {}, &mut plain, &[]);
        assert!(plain.beyond_limits(&machine::load(PROFILE).unwrap()).is_empty());
    }

    #[test]
    fn inverse_time_blocks_beyond_the_limits_warn_and_an_unshaped_command_is_not_called_reshaped() {
        // 10 mm in 20 ms along a half cosine: 785 mm/s at its peak (782 over a period).
        let (mut s, t) = section(&[0.0, 10.0, 10.5], 20);
        let profile = machine::load(PROFILE).unwrap();
        let run = |s: &Section, seen: &mut SafetyState| -> Vec<String> {
            check_section(s, &t, &t.points, &profile, seen).iter().map(|d| d.message.clone()).collect()
        };
        // Planned (G94) blocks: the planner answers for the limits; the command is the plan.
        assert_eq!(run(&s, &mut SafetyState::job(false, true)), Vec::<String>::new());
        for m in &mut s.moves {
            m.feed = Feed::InverseTime { duration_s: 0.02 };
        }
        let mut seen = SafetyState::job(false, true);
        let got = run(&s, &mut seen);
        assert_eq!(got.len(), 1, "{got:#?}");
        assert!(
            got[0]
                .starts_with("the inverse-time (G93) blocks ask axis X for velocity 782.2 mm/s, above its 150.0 mm/s"),
            "{}",
            got[0]
        );
        assert!(run(&s, &mut seen).is_empty(), "once per axis per job");
        // Reshaped, the command's peaks are the job's figures too (here it is the plan itself).
        let mut reshaped = SafetyState::job(true, false);
        let got = run(&s, &mut reshaped);
        assert_eq!(got.len(), 1, "{got:#?}");
        let beyond = reshaped.beyond_limits(&profile);
        assert_eq!((beyond[0].what, format!("{:.1}", beyond[0].peak)), ("velocity", "782.2".to_string()));
        // Not reshaped: the plan is not called a reshaped command.
        assert!(seen.beyond_limits(&profile).is_empty());
    }

    #[test]
    fn the_tail_belongs_to_the_last_block() {
        let (s, t) = section(&[0.0, 1.0, 2.0], 10);
        assert_eq!(block_of(&s, &t, t.points.len() + 30), Span::new(10, 19));
        assert_eq!(block_of(&s, &t, 0), Span::new(0, 9));
    }
}
