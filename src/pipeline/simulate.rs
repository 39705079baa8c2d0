//! `simulate`: run a program through the digital twin of the profile.
//!
//! Each motion section is planned (a dense G93 program runs with its own block timing), or
//! with `--reshape` posted by `post` itself (its plan, reshaping and checks; the command
//! rounded as it is written, in the section's units), and run from rest at its start through the model of each moved axis
//! with the profile's `plant` friction. The tracking error is the desired (planned) position
//! minus the simulated one at every sample of the section: the planned samples, or the
//! reshaped command's samples when they are more (the reshaped command comes back to the end
//! point after the motion; the desired position holds its end there). No samples beyond the
//! command are simulated: the figures and the sensor log cover exactly what the controller
//! runs. Sections follow each other in the log with a continuous time; the machine's moves
//! between them (rapids, dwells) are not simulated.

use crate::AXES;
use crate::diag::{Diagnostic, has_errors};
use crate::emit;
use crate::interp::{self, Item, Section};
use crate::machine::Profile;
use crate::plan::{self, Trajectory};
use crate::servo::log::{LoggedAxis, SensorLog, decimals_for};
use crate::servo::{self, DEFAULT_SUBSTEPS};

use rayon::prelude::*;

use super::Progress;
use super::post::{Keep, PostOptions};

use crate::AXIS_KEYS as NAMES;

#[derive(Clone, Debug, PartialEq)]
pub struct SimulateOptions {
    /// `--reshape`: reshape each section first, with post's method and friction options.
    pub reshape: Option<PostOptions>,
    pub interp: interp::Options,
    /// RK4 sub-steps per period.
    pub substeps: usize,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions { reshape: None, interp: interp::Options::default(), substeps: DEFAULT_SUBSTEPS }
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

/// A planned section and the command the controller gets for it.
struct Planned<'a> {
    section: &'a Section,
    traj: Trajectory,
    cmd: Vec<[f64; AXES]>,
}

/// Runs the program through the profile's model. Errors are diagnostics on the program's text.
pub fn simulate(
    src: &str,
    profile: &Profile,
    options: &SimulateOptions,
    progress: Progress,
) -> Result<SimulateOutput, Vec<Diagnostic>> {
    let (toolpath, diags) = super::front_end(src, &options.interp);
    if has_errors(&diags) {
        return Err(diags);
    }
    super::bounds::JobSize::check_programmed(&toolpath, profile).map_err(|d| vec![d])?;
    let mut size = super::bounds::JobSize::new(profile.job);
    let limits = profile.limits();
    let dt = profile.period_s();
    let sections = toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None });
    let mut errors = Vec::new();
    let mut planned = Vec::new();
    if let Some(post) = &options.reshape {
        // The command is the one `post` writes: its plan, its reshaping, its rounding.
        let post = PostOptions { interp: options.interp, ..post.clone() };
        let out = super::post::post_with(src, profile, &post, Keep::Sections, &mut |_, _| {})?;
        for (section, o) in sections.zip(out.sections) {
            if o.trajectory.points.len() >= 2 {
                let cmd = written(o.command(), section, profile);
                planned.push(Planned { section, traj: o.trajectory, cmd });
            }
        }
    } else {
        for section in sections {
            match plan::plan_section(section, &limits) {
                Ok(traj) if traj.points.len() >= 2 => {
                    size.add_section(section, traj.points.len(), dt, 0).map_err(|d| vec![d])?;
                    planned.push(Planned { section, cmd: traj.points.clone(), traj });
                }
                Ok(_) => {}
                Err(d) => errors.push(d),
            }
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let mut moved = [false; AXES];
    for Planned { traj, .. } in &planned {
        for (m, t) in moved.iter_mut().zip(traj.moved_axes()) {
            *m |= t;
        }
    }
    // One error per axis without a plant, at the first move that moves it.
    let mut reported = [false; AXES];
    for Planned { section, traj, .. } in &planned {
        for a in (0..AXES).filter(|&a| traj.moved_axes()[a]) {
            if profile.axes[a].as_ref().and_then(|ax| ax.plant.as_ref()).is_none() && !reported[a] {
                reported[a] = true;
                let k = traj.points.iter().position(|p| p[a] != traj.points[0][a]).unwrap_or(0);
                let mv = &section.moves[traj.move_of_sample(k).min(section.moves.len() - 1)];
                errors.push(
                    Diagnostic::error(
                        mv.span,
                        format!("axis {} moves but the profile has no `plant` for it", NAMES[a]),
                    )
                    .with_hint(format!("`simulate` needs the model machine's friction: add [axes.{}.plant]", NAMES[a])),
                );
            }
        }
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    let total_s: f64 = planned.iter().map(|p| p.cmd.len() as f64 * dt).sum();
    let mut acc = [Acc::default(); AXES];
    let mut logged: Vec<LoggedAxis> = (0..AXES)
        .filter(|&a| moved[a])
        .map(|a| LoggedAxis { name: NAMES[a].to_string(), ..Default::default() })
        .collect();
    let mut sample0 = 0;
    for p in &planned {
        let n = p.cmd.len();
        // The axes are independent: simulate them in parallel, gather in axis order.
        let runs: Vec<(usize, Vec<f64>, servo::AxisRun)> = (0..AXES)
            .filter(|&a| moved[a])
            .collect::<Vec<_>>()
            .into_par_iter()
            .map(|a| {
                let ax = profile.axes[a].as_ref().expect("moved axes are in the profile");
                let plant = ax.plant.expect("checked above");
                let cmd: Vec<f64> = p.cmd.iter().map(|q| q[a]).collect();
                let r = servo::run_with(&ax.model, &plant.stribeck, &cmd, dt, options.substeps);
                (a, cmd, r)
            })
            .collect();
        for (slot, (a, cmd, r)) in runs.into_iter().enumerate() {
            let plant = profile.axes[a].as_ref().and_then(|ax| ax.plant).expect("checked above");
            let end = p.traj.points[p.traj.points.len() - 1][a];
            let acc = &mut acc[a];
            for k in 0..n {
                let desired = p.traj.points.get(k).map_or(end, |q| q[a]);
                acc.add(desired - r.pos[k], || {
                    let mv = p.traj.move_of_sample(k.min(p.traj.points.len() - 1));
                    (sample0 + k, p.section.moves.get(mv).map_or(0, |m| m.line))
                });
            }
            let log = &mut logged[slot];
            log.cmd.extend_from_slice(&cmd);
            log.pos.extend(r.pos.iter().map(|&x| quantise(x, plant.encoder_mm)));
            log.u.extend_from_slice(&r.u);
        }
        sample0 += n;
        progress(sample0 as f64 * dt, total_s);
    }
    let axes = (0..AXES)
        .filter(|&a| moved[a])
        .map(|a| {
            let s = acc[a];
            AxisError { axis: a, max_um: s.max * 1e3, rms_um: s.rms() * 1e3, at_s: s.at.0 as f64 * dt, line: s.at.1 }
        })
        .collect();
    let pos_decimals = (0..AXES)
        .filter(|&a| moved[a])
        .filter_map(|a| profile.axes[a].as_ref()?.plant)
        .map(|p| if p.encoder_mm > 0.0 { decimals_for(p.encoder_mm) } else { 6 })
        .max()
        .unwrap_or(4);
    Ok(SimulateOutput { axes, log: SensorLog { period_s: dt, t0: 0.0, axes: logged }, pos_decimals, warnings: diags })
}

/// The position an encoder of resolution `res_mm` reads (exact when `res_mm` is 0).
fn quantise(x: f64, res_mm: f64) -> f64 {
    if res_mm > 0.0 { (x / res_mm).round() * res_mm } else { x }
}

/// The command as the section writes it: each moved axis rounded to the profile's decimals in
/// the section's units (a G20 section in inches).
fn written(cmd: &[[f64; AXES]], section: &Section, profile: &Profile) -> Vec<[f64; AXES]> {
    let moved = emit::moved_axes(cmd);
    cmd.iter()
        .map(|p| {
            std::array::from_fn(|a| {
                if moved[a] { emit::written_mm(p[a], section.output.inch, profile.decimals) } else { p[a] }
            })
        })
        .collect()
}
