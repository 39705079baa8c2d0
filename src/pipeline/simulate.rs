//! `simulate`: run a program through the digital twin of the profile.
//!
//! The program is posted by `post` itself (`--no-reshape` unless `--reshape`: its plan, its
//! reshaping, its dwells, its command rounded as each section writes it) and the
//! whole of it is one continuous run of each moved axis's model with the profile's `plant`
//! friction (SPEC.md "The whole timeline"): the dense sections (cuts and dense rapids), the
//! controller's rapids between them (a straight line rest to rest at the axes' limits, then
//! the dwell the post wrote after it), dwells as time passing; the drives never reset, so
//! each section starts from the state everything before it left. The tracking error is the
//! desired position minus the simulated one over the samples of the cuts (the reshaped
//! command's tail included, where the desired position holds the end). The sensor log holds
//! every sample of the run.

use crate::AXES;
use crate::diag::{Diagnostic, has_errors};
use crate::emit;
use crate::geometry::Vec3;
use crate::interp::{self, Event, Feed, Item, Section};
use crate::machine::Profile;
use crate::plan::Limits;
use crate::servo::log::{LoggedAxis, SensorLog, decimals_for};
use crate::servo::{self, DEFAULT_SUBSTEPS};

use rayon::prelude::*;

use super::Progress;
use super::post::{Keep, PostOptions};
use super::timeline::{Frame, rapid_samples};

use crate::AXIS_KEYS as NAMES;

#[derive(Clone, Debug, PartialEq)]
pub struct SimulateOptions {
    /// `--reshape`: reshape each section first, with post's method and friction options.
    pub reshape: Option<PostOptions>,
    pub interp: interp::Options,
    /// RK4 sub-steps per period.
    pub substeps: usize,
    /// Subroutine files the program calls (`o<name> call`), read by the binary.
    pub subs: crate::interp::lang::SubFiles,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            reshape: None,
            interp: interp::Options::default(),
            substeps: DEFAULT_SUBSTEPS,
            subs: Default::default(),
        }
    }
}

/// The tracking error of one axis over the whole program.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisError {
    /// Axis index (0 = x).
    pub axis: usize,
    /// Largest |desired - simulated|, um.
    pub max_um: f64,
    /// RMS of desired - simulated over every simulated sample, um.
    pub rms_um: f64,
    /// Time of the largest error on the log's clock (sections back to back from 0), s.
    pub at_s: f64,
    /// Source line of the block the largest error happens in.
    pub line: u32,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SimulateOutput {
    /// One entry per axis that moves, in axis order.
    pub axes: Vec<AxisError>,
    /// The sensor log of every simulated sample (positions at the encoder's resolution).
    pub log: SensorLog,
    /// Digits after the point that show the logged positions exactly.
    pub pos_decimals: usize,
    pub warnings: Vec<Diagnostic>,
}

impl SimulateOutput {
    /// The figures as a fixed-decimal table, one header line and one line per axis.
    pub fn table(&self) -> String {
        let mut out = format!("{:<4} {:>10} {:>10} {:>9} {:>6}\n", "axis", "max_um", "rms_um", "at_s", "line");
        for a in &self.axes {
            out.push_str(&format!(
                "{:<4} {:>10.3} {:>10.3} {:>9.3} {:>6}\n",
                NAMES[a.axis], a.max_um, a.rms_um, a.at_s, a.line
            ));
        }
        out
    }
}

/// Running figures of one axis's error: where the largest is (sample, line).
type Acc = crate::report::PeakRms<(usize, u32)>;

/// The whole program as the twin runs it, sample by sample (SPEC.md "The whole timeline"):
/// the command the controller gets, the position it is meant to give, and whether the sample
/// belongs to a cut (a feed move of the program) with its source line.
#[derive(Default)]
struct Run {
    cmd: Vec<[f64; AXES]>,
    desired: Vec<[f64; AXES]>,
    cut: Vec<bool>,
    line: Vec<u32>,
    /// The machine point of the program's origin in force (the offset changes the program
    /// made since its start): `cmd` and `desired` are in one frame throughout.
    shift: [f64; AXES],
}

impl Run {
    /// A sample, `cmd` and `desired` in the program's coordinates in force.
    fn push(&mut self, cmd: [f64; AXES], desired: [f64; AXES], cut: bool, line: u32) {
        self.push_in_frame(self.machine(cmd), self.machine(desired), cut, line);
    }

    /// A sample in the run's own frame.
    fn push_in_frame(&mut self, cmd: [f64; AXES], desired: [f64; AXES], cut: bool, line: u32) {
        self.cmd.push(cmd);
        self.desired.push(desired);
        self.cut.push(cut);
        self.line.push(line);
    }

    fn machine(&self, p: [f64; AXES]) -> [f64; AXES] {
        std::array::from_fn(|a| p[a] + self.shift[a])
    }

    /// The program names the point where the command stands `at` from now on (its offsets
    /// changed: the machine did not move).
    fn rename(&mut self, at: [f64; AXES]) {
        if let Some(last) = self.cmd.last() {
            self.shift = std::array::from_fn(|a| last[a] - at[a]);
        }
    }

    fn last(&self) -> Option<[f64; AXES]> {
        self.cmd.last().copied()
    }

    /// The command held for `periods` samples (a dwell, the machine standing).
    fn hold(&mut self, periods: usize) {
        let Some(p) = self.last() else { return };
        let line = self.line.last().copied().unwrap_or(0);
        for _ in 0..periods {
            self.push_in_frame(p, p, false, line);
        }
    }

    /// The controller's rapid to `to`: a straight line at the axes' limits from where the
    /// command stands.
    fn rapid(&mut self, to: [f64; AXES], limits: &Limits) {
        let Some(from) = self.last() else { return };
        let to = self.machine(to);
        if from == to {
            return;
        }
        let line = self.line.last().copied().unwrap_or(0);
        if let Ok(points) = rapid_samples(Vec3::from(from), Vec3::from(to), limits) {
            for p in points.into_iter().skip(1) {
                self.push_in_frame(p, p, false, line);
            }
        }
    }
}

/// Runs the program through the profile's model. Errors are diagnostics on the program's text.
///
/// The whole program is one continuous run of the model machine: the sections as `post`
/// writes them (`--no-reshape` without `--reshape`), the controller's rapids between them (a
/// straight line rest to rest at the axes' limits, then the dwell the post wrote), dwells as
/// time passing, the drives never reset. The tracking error is measured over the cuts.
pub fn simulate(
    src: &str,
    profile: &Profile,
    options: &SimulateOptions,
    progress: Progress,
) -> Result<SimulateOutput, Vec<Diagnostic>> {
    let (toolpath, diags) = interp::front_end(src, &options.interp, &|n| options.subs.get(n));
    if has_errors(&diags) {
        return Err(diags);
    }
    let limits = profile.limits();
    let dt = profile.period_s();
    let post = match &options.reshape {
        Some(p) => PostOptions { interp: options.interp.clone(), subs: options.subs.clone(), ..p.clone() },
        None => PostOptions {
            no_reshape: true,
            interp: options.interp.clone(),
            subs: options.subs.clone(),
            ..PostOptions::default()
        },
    };
    // The command is the one `post` writes: its plan, its reshaping, its rounding, its dwells.
    let out = super::post::post_with(src, profile, &post, Keep::Sections, &mut |_, _| {})?;
    let mut run = Run::default();
    let mut sections = out.sections.iter();
    let mut dwells = out.dwells.iter();
    let mut moved = [false; AXES];
    let mut errors = Vec::new();
    let mut reported = [false; AXES];
    let mut frame = Frame::default();
    for item in &toolpath.items {
        match item {
            Item::Pass(_) => {}
            Item::Event(Event::Dwell { s }) => run.hold((s / dt).round() as usize),
            Item::Event(e @ Event::Unknown) => {
                frame.event(e);
            }
            Item::Event(e @ Event::Rapid { to, .. }) => {
                if let Some(at) = frame.event(e) {
                    run.rename(at);
                }
                run.rapid([to.x, to.y, to.z], &limits);
                run.hold((dwells.next().copied().unwrap_or(0.0) / dt).round() as usize);
            }
            Item::Section(section) => {
                let Some(o) = sections.next() else { continue };
                let traj = &o.trajectory;
                if traj.points.len() < 2 {
                    continue;
                }
                let cmd = written(o.command(), section, profile);
                // A section that starts elsewhere follows a move the post did not (the program's
                // first rapid, a G53 or G28 move): the controller's rapid there.
                if run.last().is_none() {
                    run.push(cmd[0], traj.points[0], false, section.moves[0].line);
                }
                run.rapid(cmd[0], &limits);
                frame.section();
                let cut = !section.moves.iter().all(|m| m.feed == Feed::Rapid);
                let end = traj.points[traj.points.len() - 1];
                for (k, c) in cmd.iter().enumerate().skip(1) {
                    let mv = traj.move_of_sample(k.min(traj.points.len() - 1));
                    run.push(
                        *c,
                        traj.points.get(k).copied().unwrap_or(end),
                        cut,
                        section.moves.get(mv).map_or(0, |m| m.line),
                    );
                }
                for a in (0..AXES).filter(|&a| traj.moved_axes()[a]) {
                    moved[a] = true;
                    if profile.axes[a].as_ref().and_then(|ax| ax.plant.as_ref()).is_none() && !reported[a] {
                        reported[a] = true;
                        let k = traj.points.iter().position(|p| p[a] != traj.points[0][a]).unwrap_or(0);
                        let mv = &section.moves[traj.move_of_sample(k).min(section.moves.len() - 1)];
                        errors.push(
                            Diagnostic::error(
                                mv.span,
                                format!("axis {} moves but the profile has no `plant` for it", NAMES[a]),
                            )
                            .with_hint(format!(
                                "`simulate` needs the model machine's friction: add [axes.{}.plant]",
                                NAMES[a]
                            )),
                        );
                    }
                }
            }
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let n = run.cmd.len();
    progress(0.0, n as f64 * dt);
    // The axes are independent: each runs the whole program, in parallel.
    let runs: Vec<(usize, servo::AxisRun)> = (0..AXES)
        .filter(|&a| moved[a])
        .collect::<Vec<_>>()
        .into_par_iter()
        .map(|a| {
            let ax = profile.axes[a].as_ref().expect("moved axes are in the profile");
            let plant = ax.plant.expect("checked above");
            let cmd: Vec<f64> = run.cmd.iter().map(|q| q[a]).collect();
            (a, servo::run_with(&ax.model, &plant.stribeck, &cmd, dt, options.substeps))
        })
        .collect();
    let mut axes = Vec::new();
    let mut logged = Vec::new();
    for (a, r) in runs {
        let plant = profile.axes[a].as_ref().and_then(|ax| ax.plant).expect("checked above");
        let mut acc = Acc::default();
        for k in (0..n).filter(|&k| run.cut[k]) {
            acc.add(run.desired[k][a] - r.pos[k], || (k, run.line[k]));
        }
        axes.push(AxisError {
            axis: a,
            max_um: acc.max * 1e3,
            rms_um: acc.rms() * 1e3,
            at_s: acc.at.0 as f64 * dt,
            line: acc.at.1,
        });
        logged.push(LoggedAxis {
            name: NAMES[a].to_string(),
            cmd: run.cmd.iter().map(|q| q[a]).collect(),
            pos: r.pos.iter().map(|&x| quantise(x, plant.encoder_mm)).collect(),
            u: r.u,
        });
    }
    progress(n as f64 * dt, n as f64 * dt);
    let pos_decimals = (0..AXES)
        .filter(|&a| moved[a])
        .filter_map(|a| profile.axes[a].as_ref()?.plant)
        .map(|p| if p.encoder_mm > 0.0 { decimals_for(p.encoder_mm) } else { 6 })
        .max()
        .unwrap_or(4);
    // The post's warnings hold the front end's.
    let warnings = out.warnings;
    Ok(SimulateOutput { axes, log: SensorLog { period_s: dt, t0: 0.0, axes: logged }, pos_decimals, warnings })
}

/// The position an encoder of resolution `res_mm` reads (exact when `res_mm` is 0).
fn quantise(x: f64, res_mm: f64) -> f64 {
    if res_mm > 0.0 { (x / res_mm).round() * res_mm } else { x }
}

/// The command as the section writes it: each moved axis rounded to the profile's decimals in
/// the units its dense blocks are written in (`OutputMode::writes_inch`: mm, but for a G20
/// section under the Fanuc dialect).
fn written(cmd: &[[f64; AXES]], section: &Section, profile: &Profile) -> Vec<[f64; AXES]> {
    let moved = emit::moved_axes(cmd);
    let q = emit::quantum(&section.output, profile.decimals);
    cmd.iter().map(|p| std::array::from_fn(|a| if moved[a] { emit::round_written(p[a], q) } else { p[a] })).collect()
}
