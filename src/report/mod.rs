//! The job report of `post --report`: per axis, the tracking error the digital twin predicts
//! before and after reshaping, the largest deviation of the reshaped command from the
//! programmed path, and the command's peak velocity and acceleration against the axis limits.
//! Figures are values; `json` and `svg` render them as text (no I/O here).

mod svg;

pub use svg::svg;

use rayon::prelude::*;
use serde::Serialize;

use crate::machine::{Profile, limits};
use crate::plan::Trajectory;
use crate::servo;
use crate::{AXES, AXIS_KEYS};

/// One planned and reshaped section, as the report needs it.
pub struct SectionRun<'a> {
    pub trajectory: &'a Trajectory,
    /// The command samples written for the section (at least as long as the trajectory).
    pub command: &'a [[f64; AXES]],
    /// Source line of each move of the section.
    pub move_lines: Vec<u32>,
    /// A cut, not a dense rapid: only cuts count in the tracking error (as in `simulate`); the
    /// twin runs through both.
    pub cut: bool,
}

/// Where a figure happens: program time (s, sections back to back) and the block's line.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct At {
    pub t_s: f64,
    pub line: u32,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct ErrorStats {
    pub max_um: f64,
    pub rms_um: f64,
    pub at: At,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct AxisReport {
    pub axis: String,
    /// Tracking error of the twin run with the planned trajectory itself (no reshaping).
    pub before: Option<ErrorStats>,
    /// Tracking error of the twin run with the written command.
    pub after: Option<ErrorStats>,
    /// Largest |X - x| of the written command from the programmed trajectory.
    pub deviation_max_um: f64,
    pub deviation_at: At,
    pub command_vel_peak_mm_s: f64,
    pub vel_max_mm_s: f64,
    pub command_acc_peak_mm_s2: f64,
    pub acc_max_mm_s2: f64,
    /// The command asks for more than the axis limits: a controller enforcing its own
    /// limits would clip it and the compensation would be lost there.
    pub exceeds_limits: bool,
}

/// Time series for the plots, at most `SERIES_POINTS` points each, peaks kept.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Series {
    pub axis: String,
    pub t_s: Vec<f64>,
    pub before_um: Vec<f64>,
    pub after_um: Vec<f64>,
}

/// The programmed path and the command around the largest deviation, in the plane of the two
/// axes that move most there (the paper's Fig. 11-14).
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct CornerView {
    pub axes: [String; 2],
    pub at: At,
    pub path_mm: Vec<[f64; 2]>,
    pub command_mm: Vec<[f64; 2]>,
}

#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct Report {
    pub machine: String,
    pub sections: usize,
    pub cycle_time_s: f64,
    /// The command differs from the planned trajectory (false under `--no-reshape`).
    pub reshaped: bool,
    pub axes: Vec<AxisReport>,
    pub series: Vec<Series>,
    pub corner: Option<CornerView>,
}

const SERIES_POINTS: usize = 4000;
/// Half-width of the corner view, in samples.
const CORNER_HALF_WINDOW: usize = 60;

/// The largest magnitude of a series, where it happens, and the sums for its RMS (the
/// report's and `simulate`'s error figures).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct PeakRms<T> {
    pub max: f64,
    pub at: T,
    sum_sq: f64,
    n: usize,
}

impl<T> PeakRms<T> {
    /// `at` is asked only when `v` is a new largest value: finding a sample's block is a
    /// search, and most samples are not the largest.
    pub fn add(&mut self, v: f64, at: impl FnOnce() -> T) {
        if v.abs() > self.max {
            self.max = v.abs();
            self.at = at();
        }
        self.sum_sq += v * v;
        self.n += 1;
    }

    pub fn rms(&self) -> f64 {
        if self.n == 0 { 0.0 } else { (self.sum_sq / self.n as f64).sqrt() }
    }
}

type Acc = PeakRms<At>;

impl Acc {
    fn stats(&self) -> ErrorStats {
        ErrorStats { max_um: round3(self.max * 1e3), rms_um: round3(self.rms() * 1e3), at: self.at }
    }
}

fn round3(v: f64) -> f64 {
    (v * 1e3).round() / 1e3
}

fn round_at(at: At) -> At {
    At { t_s: (at.t_s * 1e4).round() / 1e4, line: at.line }
}

/// Computes the report. The twin runs where the profile has a `plant` for the axis.
pub fn build(profile: &Profile, sections: &[SectionRun]) -> Report {
    let mut b = Builder::new(profile);
    for s in sections {
        b.add(s);
    }
    b.finish()
}

/// The report built section by section, so that a streaming job can drop each section once
/// it is written: what it keeps is per axis the running figures, the error series (three
/// numbers a sample, decimated at the end) and the corner view of its largest deviation so far.
/// `Builder::new`, `add` for each section in program order, then `finish` gives what
/// [`build`] gives for the same sections.
pub struct Builder<'p> {
    profile: &'p Profile,
    dt: f64,
    sections: usize,
    cycle_s: f64,
    reshaped: bool,
    /// Program time at the start of the next section.
    t0: f64,
    axes: [AxisFigures; AXES],
    /// The continuous twin (SPEC.md "The whole timeline"): each axis's plant state and the
    /// command it was last given, unshaped (before) and reshaped (after), carried from one
    /// section to the next through the events between them; `None` until the axis first runs.
    twin: [Option<[(servo::AxisState, f64); 2]>; AXES],
    /// The profile's limits, which the controller's rapids are planned at.
    limits: crate::plan::Limits,
}

#[derive(Default)]
struct AxisFigures {
    moved: bool,
    before: Option<Acc>,
    after: Option<Acc>,
    dev: Acc,
    vel_peak: f64,
    acc_peak: f64,
    series: Series,
    /// The largest deviation so far and the view around it.
    corner: Option<(f64, CornerView)>,
}

impl AxisFigures {
    /// A section where the axis stands: its twin stays exactly where it stands (stuck, no
    /// error), so zero error, deviation and speed, without running it.
    fn add_standing(&mut self, s: &SectionRun, n: usize, t0: f64, dt: f64) {
        for acc in [&mut self.before, &mut self.after].into_iter().flatten() {
            acc.n += n;
        }
        self.dev.n += n;
        if self.before.is_some() {
            self.series.t_s.extend((0..n).map(|k| t0 + k as f64 * dt));
            self.series.before_um.resize(self.series.before_um.len() + n, 0.0);
            self.series.after_um.resize(self.series.after_um.len() + n, 0.0);
        }
        if self.corner.is_none() && n > 0 {
            self.corner = Some((0.0, corner_view(s, 0, t0, dt)));
        }
    }
}

impl<'p> Builder<'p> {
    pub fn new(profile: &'p Profile) -> Self {
        Builder {
            profile,
            dt: profile.period_s(),
            sections: 0,
            cycle_s: 0.0,
            reshaped: false,
            t0: 0.0,
            axes: std::array::from_fn(|a| AxisFigures {
                series: Series { axis: AXIS_KEYS[a].to_string(), ..Series::default() },
                ..AxisFigures::default()
            }),
            twin: [None; AXES],
            limits: profile.limits(),
        }
    }

    /// Time passing between sections with the twin running on: after the controller's rapid
    /// to `rapid_to` where there is one (a straight line rest to rest at the axes' limits, from
    /// the command the twin was last given), the command held for `hold_periods` (a dwell, the
    /// post's settling dwell).
    pub fn between(&mut self, rapid_to: Option<[f64; AXES]>, hold_periods: usize) {
        for kind in 0..2 {
            let points = rapid_to.map(|to| self.rapid(kind, to)).unwrap_or_default();
            self.step_twins(kind, &points, hold_periods);
        }
    }

    /// The program names the twins' position `at` from now on (an offset change,
    /// `timeline::Frame`): each twin's position and command move with it, in one frame.
    pub fn rename(&mut self, at: [f64; AXES]) {
        for (twin, at) in self.twin.iter_mut().zip(at) {
            for (state, last) in twin.iter_mut().flatten() {
                crate::pipeline::timeline::name_anew(state, last, at);
            }
        }
    }

    /// The controller's rapid of twin `kind` (0 unshaped, 1 reshaped) from the commands it was
    /// last given to `to` (axes it has not run yet are there already).
    fn rapid(&self, kind: usize, to: [f64; AXES]) -> Vec<[f64; AXES]> {
        let from: [f64; AXES] = std::array::from_fn(|a| self.twin[a].map_or(to[a], |t| t[kind].1));
        if from == to {
            return Vec::new();
        }
        crate::pipeline::timeline::rapid_samples(from.into(), to.into(), &self.limits).unwrap_or_default()
    }

    /// Runs twin `kind` of each axis through the samples `points` (their first is where it
    /// stands), then holds the last command for `hold_periods`.
    fn step_twins(&mut self, kind: usize, points: &[[f64; AXES]], hold_periods: usize) {
        let dt = self.dt;
        for a in 0..AXES {
            let (Some(twin), Some(ax)) = (self.twin[a].as_mut(), self.profile.axes[a].as_ref()) else { continue };
            let Some(plant) = ax.plant.map(|p| p.stribeck) else { continue };
            let (state, last) = &mut twin[kind];
            for p in points.iter().skip(1) {
                servo::step_with(&ax.model, &plant, state, *last, p[a], dt, servo::DEFAULT_SUBSTEPS);
                *last = p[a];
            }
            for _ in 0..hold_periods {
                servo::step_with(&ax.model, &plant, state, *last, *last, dt, servo::DEFAULT_SUBSTEPS);
            }
        }
    }

    /// Adds the next section; the twin runs here, once before and once after, per moved axis.
    pub fn add(&mut self, s: &SectionRun) {
        let dt = self.dt;
        let n = section_samples(s);
        self.sections += 1;
        self.reshaped |= s.command != s.trajectory.points.as_slice();
        let moved = s.trajectory.moved_axes();
        let t0 = self.t0;
        // An axis that stands and has never run stands at rest: no error, without running it.
        // Once it has run, its twin runs on (a standing axis's drive may still creep).
        let standing: [bool; AXES] = std::array::from_fn(|a| {
            self.twin[a].is_none()
                && !moved[a]
                && s.command.iter().all(|p| s.trajectory.points.first().is_some_and(|q| p[a] == q[a]))
        });
        // The twin's runs, before and after for each axis that moves, are independent: in
        // parallel (the same numbers whatever the scheduling).
        let columns: Vec<Option<Vec<f64>>> = (0..2 * AXES)
            .map(|j| {
                let a = j / 2;
                let points = if j % 2 == 0 { &s.trajectory.points[..] } else { s.command };
                self.profile.axes[a]
                    .as_ref()
                    .filter(|_| !standing[a])
                    .map(|_| (0..n).map(|k| sample(points, k)[a]).collect())
            })
            .collect();
        // Each from the state the twin was left in (rest at the column's start the first
        // time), after the controller's rapid to the section's start where the command stands
        // elsewhere (the program's first rapid, a G53 or G28 move).
        let starts = [sample(&s.trajectory.points, 0), sample(s.command, 0)];
        for (kind, start) in starts.into_iter().enumerate() {
            let points = self.rapid(kind, start);
            self.step_twins(kind, &points, 0);
        }
        let twins = self.twin;
        let mut ends: Vec<Option<(servo::AxisState, f64)>> = vec![None; 2 * AXES];
        let mut runs: Vec<Option<Vec<f64>>> = columns
            .par_iter()
            .zip(ends.par_iter_mut())
            .enumerate()
            .map(|(j, (col, end))| {
                let ax = self.profile.axes[j / 2].as_ref()?;
                let plant = ax.plant?.stribeck;
                let col = col.as_ref()?;
                let first = *col.first()?;
                let mut state = twins[j / 2].map_or(servo::AxisState::at_rest(first), |t| t[j % 2].0);
                let mut pos = Vec::with_capacity(col.len());
                pos.push(state.x);
                for w in col.windows(2) {
                    servo::step_with(&ax.model, &plant, &mut state, w[0], w[1], dt, servo::DEFAULT_SUBSTEPS);
                    pos.push(state.x);
                }
                *end = Some((state, *col.last()?));
                Some(pos)
            })
            .collect();
        for a in 0..AXES {
            if let (Some(before), Some(after)) = (ends[2 * a], ends[2 * a + 1]) {
                self.twin[a] = Some([before, after]);
            }
        }
        let mut columns = columns.into_iter();
        for (a, ax) in self.profile.axes.iter().enumerate() {
            let (desired, command) = (columns.next().flatten(), columns.next().flatten());
            let (run_before, run_after) = (runs[2 * a].take(), runs[2 * a + 1].take());
            let Some(ax) = ax else { continue };
            let fig = &mut self.axes[a];
            let plant = ax.plant.map(|p| p.stribeck);
            if plant.is_some() && fig.before.is_none() {
                (fig.before, fig.after) = (Some(Acc::default()), Some(Acc::default()));
            }
            let (Some(desired), Some(command)) = (desired, command) else {
                fig.add_standing(s, n, t0, dt);
                continue;
            };
            fig.moved |= moved[a];
            let at = |k: usize| {
                let m = s.trajectory.move_of_sample(k.min(s.trajectory.points.len().saturating_sub(1)));
                At { t_s: t0 + k as f64 * dt, line: s.move_lines.get(m).copied().unwrap_or(0) }
            };
            if let (Some(pos_before), Some(pos_after), Some(before), Some(after)) =
                (run_before, run_after, fig.before.as_mut(), fig.after.as_mut())
            {
                for (k, ((&x, &pb), &pa)) in desired.iter().zip(&pos_before).zip(&pos_after).enumerate() {
                    // A dense rapid's samples are plotted at zero and left out of the figures.
                    let (b, e) = if s.cut { (x - pb, x - pa) } else { (0.0, 0.0) };
                    if s.cut {
                        before.add(b, || at(k));
                        after.add(e, || at(k));
                    }
                    fig.series.t_s.push(t0 + k as f64 * dt);
                    fig.series.before_um.push(b * 1e3);
                    fig.series.after_um.push(e * 1e3);
                }
            }
            let mut best: Option<(f64, usize)> = None;
            for k in 0..n {
                let d = command[k] - desired[k];
                if best.is_none_or(|(bd, _)| d.abs() > bd) {
                    best = Some((d.abs(), k));
                }
                fig.dev.add(d, || at(k));
            }
            // The peaks that post's warnings read too (from and to rest at the section's ends).
            let peak = |p: Option<(usize, f64)>| p.map_or(0.0, |(_, v)| v.abs());
            fig.vel_peak = fig.vel_peak.max(peak(limits::velocity_peak(&command, dt)));
            fig.acc_peak = fig.acc_peak.max(peak(limits::acceleration_peak(&command, dt)));
            if let Some((d, k)) = best
                && fig.corner.as_ref().is_none_or(|(bd, _)| d > *bd)
            {
                fig.corner = Some((d, corner_view(s, k, t0, dt)));
            }
        }
        self.t0 += n.saturating_sub(1) as f64 * dt;
        self.cycle_s += n.saturating_sub(1) as f64 * dt;
    }

    pub fn finish(self) -> Report {
        let mut report = Report {
            machine: self.profile.name.clone(),
            sections: self.sections,
            cycle_time_s: round3(self.cycle_s),
            reshaped: self.reshaped,
            ..Report::default()
        };
        let mut best_corner: Option<(f64, CornerView)> = None;
        for (fig, ax) in self.axes.into_iter().zip(&self.profile.axes) {
            let (true, Some(ax)) = (fig.moved, ax) else { continue };
            let (vel_peak, acc_peak) = (fig.vel_peak, fig.acc_peak);
            report.axes.push(AxisReport {
                axis: fig.series.axis.clone(),
                before: fig.before.as_ref().map(|acc| round_stats(acc.stats())),
                after: fig.after.as_ref().map(|acc| round_stats(acc.stats())),
                deviation_max_um: fig.dev.stats().max_um,
                deviation_at: round_at(fig.dev.stats().at),
                command_vel_peak_mm_s: round3(vel_peak),
                vel_max_mm_s: ax.vel_max_mm_s,
                command_acc_peak_mm_s2: round3(acc_peak),
                acc_max_mm_s2: ax.acc_max_mm_s2,
                exceeds_limits: ax.exceeds_velocity(vel_peak) || ax.exceeds_acceleration(acc_peak),
            });
            if fig.before.is_some() {
                report.series.push(decimate(fig.series));
            }
            if let Some((d, view)) = fig.corner
                && best_corner.as_ref().is_none_or(|(bd, _)| d > *bd)
            {
                best_corner = Some((d, view));
            }
        }
        report.corner = best_corner.filter(|_| report.reshaped).map(|(_, view)| view);
        report
    }
}

fn round_stats(s: ErrorStats) -> ErrorStats {
    ErrorStats { at: round_at(s.at), ..s }
}

/// Sample `k`, or the last one past the end.
fn sample(points: &[[f64; AXES]], k: usize) -> [f64; AXES] {
    points.get(k).or(points.last()).copied().unwrap_or([0.0; AXES])
}

/// Keeps at most SERIES_POINTS points: in each bucket, the sample with the largest |before|
/// and the one with the largest |after| (so the peaks survive).
fn decimate(s: Series) -> Series {
    let n = s.t_s.len();
    let keep = |v: &[f64], i: usize| (v[i] * 1e3).round() / 1e3;
    if n <= SERIES_POINTS {
        let idx: Vec<usize> = (0..n).collect();
        return pick(&s, &idx, keep);
    }
    let buckets = SERIES_POINTS / 2;
    let mut idx = Vec::with_capacity(SERIES_POINTS);
    for b in 0..buckets {
        let (lo, hi) = (b * n / buckets, ((b + 1) * n / buckets).max(b * n / buckets + 1));
        let arg = |v: &[f64]| (lo..hi).max_by(|&i, &j| v[i].abs().total_cmp(&v[j].abs())).unwrap_or(lo);
        let (i, j) = (arg(&s.before_um), arg(&s.after_um));
        idx.push(i.min(j));
        if i != j {
            idx.push(i.max(j));
        }
    }
    pick(&s, &idx, keep)
}

fn pick(s: &Series, idx: &[usize], keep: impl Fn(&[f64], usize) -> f64) -> Series {
    Series {
        axis: s.axis.clone(),
        t_s: idx.iter().map(|&i| (s.t_s[i] * 1e4).round() / 1e4).collect(),
        before_um: idx.iter().map(|&i| keep(&s.before_um, i)).collect(),
        after_um: idx.iter().map(|&i| keep(&s.after_um, i)).collect(),
    }
}

/// Samples of a section as written: the command with its tail, or the trajectory.
fn section_samples(s: &SectionRun) -> usize {
    s.command.len().max(s.trajectory.points.len())
}

fn corner_view(s: &SectionRun, k: usize, t0: f64, dt: f64) -> CornerView {
    let n = section_samples(s);
    let (lo, hi) = (k.saturating_sub(CORNER_HALF_WINDOW), (k + CORNER_HALF_WINDOW + 1).min(n));
    // The two axes that move most in the window.
    let mut span: Vec<(f64, usize)> = (0..AXES)
        .map(|a| {
            let vals = (lo..hi).map(|i| sample(&s.trajectory.points, i)[a]);
            let (mn, mx) = vals.fold((f64::MAX, f64::MIN), |(mn, mx), v| (mn.min(v), mx.max(v)));
            (mx - mn, a)
        })
        .collect();
    span.sort_by(|p, q| q.0.total_cmp(&p.0).then(p.1.cmp(&q.1)));
    let (mut a0, mut a1) = (span[0].1, span[1].1);
    if a0 > a1 {
        std::mem::swap(&mut a0, &mut a1);
    }
    let r4 = |v: f64| (v * 1e4).round() / 1e4;
    let m = s.trajectory.move_of_sample(k.min(s.trajectory.points.len().saturating_sub(1)));
    CornerView {
        axes: [AXIS_KEYS[a0].to_string(), AXIS_KEYS[a1].to_string()],
        at: round_at(At { t_s: t0 + k as f64 * dt, line: s.move_lines.get(m).copied().unwrap_or(0) }),
        path_mm: (lo..hi).map(|i| sample(&s.trajectory.points, i)).map(|p| [r4(p[a0]), r4(p[a1])]).collect(),
        command_mm: (lo..hi).map(|i| sample(s.command, i)).map(|p| [r4(p[a0]), r4(p[a1])]).collect(),
    }
}

/// The report as pretty JSON (fixed rounding: same bytes every run).
pub fn json(report: &Report) -> String {
    let mut s = serde_json::to_string_pretty(report).unwrap_or_else(|e| format!("{{\"error\": \"{e}\"}}"));
    s.push('\n');
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    fn profile() -> Profile {
        crate::machine::load(include_str!("../../machines/paper-test1.toml")).expect("shipped profile")
    }

    /// A smooth x move of 10 mm and back, 1 ms samples, from rest to rest.
    fn trajectory() -> Trajectory {
        let n = 2001;
        let points = (0..n)
            .map(|k| {
                let s = k as f64 / (n - 1) as f64;
                [10.0 * (1.0 - (2.0 * std::f64::consts::PI * s).cos()) / 2.0, 0.0, 0.0]
            })
            .collect();
        Trajectory { period_s: 1e-3, points, move_end_sample: vec![n - 1] }
    }

    #[test]
    fn unshaped_command_has_no_deviation_and_lags() {
        let t = trajectory();
        let r = build(&profile(), &[SectionRun { trajectory: &t, command: &t.points, move_lines: vec![7], cut: true }]);
        assert_eq!(r.axes.len(), 1);
        let x = &r.axes[0];
        assert_eq!(x.axis, "x");
        assert_eq!(x.deviation_max_um, 0.0);
        let (b, a) = (x.before.unwrap(), x.after.unwrap());
        assert_eq!(b, a, "same command, same response");
        assert!(b.max_um > 10.0, "a PID axis with friction lags: {b:?}");
        assert_eq!(b.at.line, 7);
        assert!((r.cycle_time_s - 2.0).abs() < 1e-9);
        assert!(!x.exceeds_limits);
    }

    #[test]
    fn json_and_svg_are_deterministic_and_labelled() {
        let t = trajectory();
        // A command that leads the path by 5 periods stands in for a reshaped one.
        let lead: Vec<[f64; AXES]> = (0..t.points.len()).map(|k| t.points[(k + 5).min(t.points.len() - 1)]).collect();
        let run =
            || build(&profile(), &[SectionRun { trajectory: &t, command: &lead, move_lines: vec![3], cut: true }]);
        let (r1, r2) = (run(), run());
        assert!(r1.reshaped && r1.corner.is_some());
        assert!(r1.axes[0].deviation_max_um > 1.0);
        assert_eq!(json(&r1), json(&r2));
        let s = svg(&r1);
        assert!(s.starts_with("<svg"), "{}", &s[..s.len().min(200)]);
        for label in ["time (s)", "tracking error (um)", "before", "after", "programmed path"] {
            assert!(s.contains(label), "svg lacks {label}");
        }
    }

    #[test]
    fn a_standing_axis_stays_exactly_put_in_the_twin() {
        // What lets `Builder::add` skip the twin for an axis that stands in a section.
        let p = profile();
        let ax = p.axes[0].as_ref().unwrap();
        let f = ax.plant.unwrap().stribeck;
        let run = servo::run(&ax.model, &f, &[12.3456; 500], p.period_s(), servo::DEFAULT_SUBSTEPS);
        assert!(run.pos.iter().all(|&x| x == 12.3456));
    }
}
