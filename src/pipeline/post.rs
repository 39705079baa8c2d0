//! `post`: plan, reshape and emit a whole program. Whole or nothing: any error fails the job.
//!
//! The job streams: the program is parsed and interpreted once, then each motion section is
//! planned, reshaped (its axes in parallel), written and, unless the caller keeps it, dropped
//! before the next; the report, when asked for, is built section by section. Memory follows
//! the longest section and the output text, not the whole job's trajectories.

use crate::diag::{Diagnostic, Span, has_errors};
use crate::emit::{self, Dense};
use crate::interp::{Event, Feed, Item, Section, Toolpath};
use crate::machine::{AxisProfile, Profile};
use crate::plan::{self, Trajectory};
use crate::report::{self, Report, SectionRun};
use crate::reshape::{self, AxisDrive, Method, Prediction};
use crate::servo::{AxisState, Friction, NoFriction};
use crate::{AXES, AXIS_NAMES};

use super::Progress;
use super::bounds::{JobSize, section_min_s};
use super::timeline::Timeline;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOptions {
    /// `--no-reshape`: write the planned trajectory itself.
    pub no_reshape: bool,
    pub method: Method,
    /// `--friction none`: reshape for inertia and damping alone.
    pub friction_none: bool,
    pub interp: crate::interp::Options,
    /// The subroutine files `o<name> call` may load (`interp::lang::SubFiles`).
    pub subs: crate::interp::lang::SubFiles,
}

/// What [`post_with`] keeps of each section once it is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Keep {
    /// Every section's trajectory and command, in [`PostOutput::sections`] (memory grows with
    /// the job): what [`post`] does, for callers that look at the samples.
    #[default]
    Sections,
    /// The report's figures alone, built section by section, in [`PostOutput::figures`].
    Report,
    /// Nothing: the text alone.
    Nothing,
}

/// What `post` produced: the program text, warnings, and the figures of the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOutput {
    pub text: String,
    pub warnings: Vec<Diagnostic>,
    /// Per motion section, in program order: the planned trajectory and the command written
    /// (under [`Keep::Sections`]; empty otherwise).
    pub sections: Vec<SectionOutput>,
    /// The report, when built as the job went ([`Keep::Report`]).
    pub figures: Option<Report>,
    /// The job in one line's figures (SPEC.md "Summary").
    pub summary: Summary,
    /// The dwell written after each of the controller's rapids, s, in program order (the
    /// settling the model needs before the next cut; 0: a stop alone).
    pub dwells: Vec<f64>,
}

/// What a job wrote, and what the reshaper's model predicts of it (SPEC.md "Summary").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    /// Sections written as dense blocks.
    pub sections: usize,
    /// Dense blocks written, one per period.
    pub blocks: usize,
    /// Their motion time, s.
    pub motion_s: f64,
    /// Reshaped (not `--no-reshape`), and with which friction: `None` for `--friction none`.
    pub reshaped: Option<bool>,
    /// Per axis, the largest tracking error over the job that the reshaper's model predicts,
    /// unshaped and reshaped: where the axis was reshaped.
    pub predicted: [Option<Prediction>; AXES],
    /// Where the reshaped command exceeds an axis's velocity or acceleration limit.
    pub beyond_limits: Vec<super::safety::BeyondLimit>,
}

impl Summary {
    /// The line `post` ends a job with, fixed decimals.
    pub fn line(&self) -> String {
        let plural = |n: usize, what: &str| format!("{n} {what}{}", if n == 1 { "" } else { "s" });
        let mut line = format!(
            "{}, {}, {:.3} s of motion",
            plural(self.sections, "section"),
            plural(self.blocks, "dense block"),
            self.motion_s
        );
        let predicted: Vec<String> = (0..AXES)
            .filter_map(|a| {
                let p = self.predicted[a]?;
                Some(format!("{} {:.3} -> {:.3} um", AXIS_NAMES[a], p.unshaped_mm * 1e3, p.reshaped_mm * 1e3))
            })
            .collect();
        match self.reshaped {
            None => line.push_str(", not reshaped"),
            Some(_) if predicted.is_empty() => {}
            Some(friction) => {
                let model = if friction { "trained model" } else { "model without friction" };
                line.push_str(&format!("; predicted tracking error ({model}): {}", predicted.join(", ")));
            }
        }
        if !self.beyond_limits.is_empty() {
            let beyond: Vec<String> = self
                .beyond_limits
                .iter()
                .map(|b| format!("{} {} {:.1} {} (limit {:.1})", AXIS_NAMES[b.axis], b.what, b.peak, b.unit, b.limit))
                .collect();
            line.push_str(&format!(
                "; the command goes beyond the axis limits (a controller that enforces its own would clip it): {}",
                beyond.join(", ")
            ));
        }
        line
    }

    fn add(&mut self, command: &[[f64; AXES]], period_s: f64, predicted: &[Option<Prediction>; AXES]) {
        // As the emitter decides: a section that moves no axis writes no dense block.
        if emit::moved_axes(command).contains(&true) {
            self.sections += 1;
            self.blocks += command.len() - 1;
            self.motion_s += (command.len() - 1) as f64 * period_s;
        }
        for (sum, p) in self.predicted.iter_mut().zip(predicted) {
            if let Some(p) = p {
                *sum = Some(sum.map_or(*p, |s| s.max(*p)));
            }
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SectionOutput {
    /// The desired trajectory x (the planner's samples).
    pub trajectory: Trajectory,
    /// The reshaped command X, at least as long as the trajectory; empty under `--no-reshape`
    /// (the command is then the trajectory itself: see `command()`).
    pub command: Vec<[f64; AXES]>,
    /// Source line of each move of the section.
    pub move_lines: Vec<u32>,
    /// The section is a cut (not a dense rapid): its tracking error counts.
    pub cut: bool,
}

impl PostOutput {
    /// The figures of `--report` (the digital twin runs where the profile has a `plant`): the
    /// ones built during the job, or else built now from the kept sections.
    pub fn report(&self, profile: &Profile) -> Report {
        if let Some(r) = &self.figures {
            return r.clone();
        }
        let runs: Vec<SectionRun> = self.sections.iter().map(SectionOutput::run).collect();
        report::build(profile, &runs)
    }
}

impl SectionOutput {
    /// The samples written to the program.
    pub fn command(&self) -> &[[f64; AXES]] {
        if self.command.is_empty() { &self.trajectory.points } else { &self.command }
    }

    /// Motion time of the written blocks, s.
    pub fn duration_s(&self) -> f64 {
        self.command().len().saturating_sub(1) as f64 * self.trajectory.period_s
    }

    fn run(&self) -> SectionRun<'_> {
        SectionRun {
            trajectory: &self.trajectory,
            command: self.command(),
            move_lines: self.move_lines.clone(),
            cut: self.cut,
        }
    }
}

/// Runs the main job on one program, keeping every section ([`Keep::Sections`]). Errors are
/// diagnostics on the program's text (with the warnings found before them).
pub fn post(
    src: &str,
    profile: &Profile,
    options: &PostOptions,
    progress: Progress,
) -> Result<PostOutput, Vec<Diagnostic>> {
    post_with(src, profile, options, Keep::Sections, progress)
}

/// [`post`], keeping of each section only what `keep` says. The text is the same whatever is
/// kept. Progress is by motion time: the sections not yet planned count at their programmed
/// feed (a lower bound), replaced by their planned time as the job reaches them, so the total
/// grows a little as the job goes.
pub fn post_with(
    src: &str,
    profile: &Profile,
    options: &PostOptions,
    keep: Keep,
    progress: Progress,
) -> Result<PostOutput, Vec<Diagnostic>> {
    let (toolpath, mut diags) = crate::interp::front_end(src, &options.interp, &|n| options.subs.get(n));
    if has_errors(&diags) {
        return Err(diags);
    }
    diags.extend(check_axes(&toolpath, profile, options));
    if let Err(d) = JobSize::check_programmed(&toolpath, profile) {
        diags.push(d);
    }
    if has_errors(&diags) {
        return Err(diags);
    }
    let mut size = JobSize::new(profile.job);
    let limits = profile.limits();
    let format =
        emit::Format { machine: profile.name.clone(), period_ms: profile.period_ms, decimals: profile.decimals };
    let estimates: Vec<f64> = sections_of(&toolpath).map(|s| section_min_s(s, profile)).collect();
    let mut remaining: f64 = estimates.iter().sum();
    let mut done = 0.0;
    progress(done, remaining);
    let mut text = String::new();
    let lead = emit::start(&mut text, &toolpath, &format.machine);
    let mut builder = (keep == Keep::Report).then(|| report::Builder::new(profile));
    let mut kept = Vec::new();
    // After a planning error the remaining sections are only planned, for their diagnostics.
    let mut failed = false;
    let mut safety = super::safety::SafetyState::job(!options.no_reshape, !options.friction_none);
    let mut summary =
        Summary { reshaped: (!options.no_reshape).then_some(!options.friction_none), ..Summary::default() };
    let mut estimates = estimates.into_iter();
    let sections: Vec<&Section> = sections_of(&toolpath).collect();
    let plan_at = |i: usize| sections.get(i).map(|s| plan::plan_section(s, &limits));
    // The reshaper's model of each axis, carried through the whole timeline.
    let twins: [Option<AxisDrive>; AXES] = std::array::from_fn(|a| {
        let ax = profile.axes[a].as_ref().filter(|_| !options.no_reshape)?;
        let friction: &(dyn Friction + Sync) = if options.friction_none { &NoFriction } else { friction_of(ax)? };
        Some(AxisDrive { model: ax.model, friction })
    });
    let mut timeline = Timeline::default();
    // How long each axis stands after each section: an axis that stands for long creeps in
    // through the section's end (`reshape::Options::stands_after`); only the reshaper asks.
    let standing = if options.no_reshape { Vec::new() } else { super::timeline::standing_after(&toolpath, profile) };
    let mut dwells = Vec::new();
    // The report's twin runs in one frame through offset changes, as `simulate`'s does.
    let mut frame = super::timeline::Frame::default();
    // The plan of the next section is made while this one is reshaped (on the other cores).
    let mut next_plan = plan_at(0);
    let mut next = 1;
    for item in &toolpath.items[lead..] {
        let s = match item {
            Item::Pass(p) => {
                emit::pass(&mut text, p);
                continue;
            }
            Item::Event(event) => {
                let periods = timeline.event(event, &twins, &limits).filter(|_| !failed).unwrap_or(0);
                if matches!(event, Event::Rapid { .. }) {
                    // The controller stops exactly at the rapid's end (a dwell waits for the
                    // motion to finish), and stands until the model has settled.
                    let s = emit::dwell(&mut text, periods as f64 * limits.period_s);
                    dwells.push(s);
                }
                // The controller's rapid moves the axes on its own: their standstills start again.
                safety.stand(if let Event::Dwell { s } = event { Some(*s) } else { None });
                // The report's twin runs on through the event, as `simulate`'s does.
                let renamed = frame.event(event);
                if let Some(b) = &mut builder {
                    if let Some(at) = renamed {
                        b.rename(at);
                    }
                    match *event {
                        Event::Dwell { s } => b.between(None, (s / limits.period_s).round() as usize),
                        Event::Rapid { to, .. } => b.between(Some([to.x, to.y, to.z]), periods),
                        Event::Unknown => {}
                    }
                }
                continue;
            }
            Item::Section(s) => s,
        };
        remaining -= estimates.next().unwrap_or(0.0);
        let trajectory = match next_plan.take().expect("a plan for every section") {
            Ok(t) => Some(t).filter(|_| !failed),
            Err(d) => {
                diags.push(d);
                failed = true;
                None
            }
        };
        let Some(trajectory) = trajectory else {
            (next_plan, next) = (plan_at(next), next + 1);
            continue;
        };
        if let Err(d) = size.add_section(s, trajectory.points.len(), trajectory.period_s, text.len()) {
            diags.push(d);
            return Err(diags);
        }
        // Within a long section, the bar moves at its stages too (shares of a section's work
        // on a dense raster: planning 40%, reshaping 45%, checks and text the rest).
        let planned = trajectory.points.len().saturating_sub(1) as f64 * trajectory.period_s;
        let total = done + planned + remaining.max(0.0);
        progress(done + 0.40 * planned, total);
        let start = timeline.start_of(trajectory.points[0]);
        let (shaped, following) = rayon::join(
            || {
                if options.no_reshape {
                    reshape::SectionShape::default()
                } else {
                    let after = standing.get(next - 1).copied().unwrap_or([0.0; AXES]);
                    reshape_command(s, &trajectory, &twins, options, &start, format.decimals, after)
                }
            },
            || plan_at(next),
        );
        let reshape::SectionShape { command, predicted, end } = shaped;
        if !options.no_reshape {
            // The axes hold the section's last command as written.
            let last = command.last().copied().unwrap_or(trajectory.points[trajectory.points.len() - 1]);
            let q = emit::quantum(&s.output, format.decimals);
            timeline.after_section(last.map(|x| emit::round_written(x, q)), end);
        }
        (next_plan, next) = (following, next + 1);
        frame.section();
        progress(done + 0.85 * planned, total);
        let move_lines = if keep == Keep::Nothing { Vec::new() } else { s.moves.iter().map(|m| m.line).collect() };
        let cut = !s.moves.iter().all(|m| m.feed == Feed::Rapid);
        let out = SectionOutput { trajectory, command, move_lines, cut };
        let dense = Dense { command: out.command(), move_end_sample: &out.trajectory.move_end_sample };
        text.reserve(40 * dense.command.len());
        // The checks and the text of the section are independent: both at once.
        let (checked, ()) = rayon::join(
            || super::safety::check_section(s, &out.trajectory, out.command(), profile, &mut safety),
            || emit::section(&mut text, s, &dense, &format),
        );
        diags.extend(checked);
        summary.add(out.command(), out.trajectory.period_s, &predicted);
        if let Some(b) = &mut builder {
            b.add(&out.run());
        }
        done += out.duration_s();
        progress(done, done + remaining.max(0.0));
        if keep == Keep::Sections {
            kept.push(out);
        }
    }
    if has_errors(&diags) {
        return Err(diags);
    }
    progress(done, done);
    summary.beyond_limits = safety.beyond_limits(profile);
    Ok(PostOutput {
        text,
        warnings: diags,
        sections: kept,
        figures: builder.map(report::Builder::finish),
        summary,
        dwells,
    })
}

/// The reshaped command of a planned section: each moved axis reshaped with its learned
/// friction (or none, `--friction none`), the others copied; and what the reshaper's model
/// predicts of each reshaped axis.
fn reshape_command(
    s: &Section,
    t: &Trajectory,
    twins: &[Option<AxisDrive>; AXES],
    options: &PostOptions,
    start: &[AxisState; AXES],
    decimals: u32,
    stands_after: [f64; AXES],
) -> reshape::SectionShape {
    let moved = moved_axes(s);
    let drives: [Option<AxisDrive>; AXES] = std::array::from_fn(|a| {
        let t = twins[a].as_ref().filter(|_| moved[a])?;
        Some(AxisDrive { model: t.model, friction: t.friction })
    });
    // The command is written at the profile's decimals in the units of the dense blocks
    // (`OutputMode::writes_inch`).
    let quantum = emit::quantum(&s.output, decimals);
    let opts = reshape::Options {
        predict: true,
        resolution_mm: emit::step_mm(&s.output, decimals),
        written: Some(quantum),
        stands_after,
        ..reshape::Options::default()
    };
    let mut shaped = reshape::reshape_section_from(&t.points, t.period_s, &drives, options.method, &opts, start);
    // An axis the section does not move stands through it, holding its torque against the
    // command as written.
    let periods = shaped.command.len().saturating_sub(1);
    for a in (0..AXES).filter(|&a| !moved[a]) {
        let x_cmd = emit::round_written(t.points[0][a], quantum);
        shaped.end[a] = super::timeline::stand(twins[a].as_ref(), start[a], x_cmd, periods, t.period_s);
    }
    shaped
}

fn sections_of(toolpath: &Toolpath) -> impl Iterator<Item = &Section> {
    toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None })
}

/// Axes moved by a section.
pub(super) fn moved_axes(s: &Section) -> [bool; AXES] {
    let mut moved = [false; AXES];
    for m in &s.moves {
        let ma = m.curve.moved_axes();
        for a in 0..AXES {
            moved[a] |= ma[a];
        }
    }
    moved
}

/// Every moved axis must be in the profile, and (when reshaping with friction) trained.
fn check_axes(toolpath: &Toolpath, profile: &Profile, options: &PostOptions) -> Vec<Diagnostic> {
    let mut diags = Vec::new();
    let mut first_move: [Option<Span>; AXES] = [None; AXES];
    for s in sections_of(toolpath) {
        for m in &s.moves {
            let moved = m.curve.moved_axes();
            for a in 0..AXES {
                if !moved[a] {
                    continue;
                }
                if profile.axes[a].is_none() {
                    let name = AXIS_NAMES[a];
                    diags.push(
                        Diagnostic::error(
                            m.span,
                            format!("the block moves axis {name} but machine `{}` has no {name} axis", profile.name),
                        )
                        .with_hint(format!(
                            "add an [axes.{}] table to the profile, or post with a profile that has the axis",
                            name.to_ascii_lowercase()
                        )),
                    );
                }
                first_move[a].get_or_insert(m.span);
            }
        }
    }
    if options.no_reshape {
        return diags;
    }
    for a in 0..AXES {
        if let (Some(span), Some(ax)) = (first_move[a], &profile.axes[a])
            && let Err(why) = reshape::invertible(&ax.model, options.method)
        {
            // Writing the planned trajectory as if it were reshaped would hide it.
            diags.push(Diagnostic::error(span, format!("axis {} cannot be reshaped: {why}", AXIS_NAMES[a])).with_hint(
                "the exact method (the default) reshapes PID, PI and PD drives; post with --no-reshape to write the planned trajectory unshaped",
            ));
        }
    }
    if options.friction_none {
        return diags;
    }
    for a in 0..AXES {
        if let (Some(span), Some(ax)) = (first_move[a], &profile.axes[a])
            && friction_of(ax).is_none()
        {
            diags.push(
                Diagnostic::error(
                    span,
                    format!("axis {} moves but the profile has no trained friction", AXIS_NAMES[a]),
                )
                .with_hint(
                    "train it from the machine's log with `gcode-reshape train --machine M.toml --log LOG.csv`, \
                         or reshape for inertia and damping alone with `--friction none`",
                ),
            );
        }
    }
    diags
}

/// The friction the reshaper uses for an axis: the trained SNN of its profile.
fn friction_of(ax: &AxisProfile) -> Option<&(dyn Friction + Sync)> {
    // The single place where the learned friction model is plugged into the reshaper.
    ax.friction.as_ref().map(|snn| snn as &(dyn Friction + Sync))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine;

    const PROFILE: &str = include_str!("../../machines/paper-test1.toml");
    const PROGRAM: &str = "G21 G90 G17\nG0 X0 Y0\nG1 X2 F6000\nG1 Y1\nM30\n";

    fn run(src: &str, profile: &Profile, options: &PostOptions) -> Result<PostOutput, Vec<Diagnostic>> {
        let mut calls = Vec::new();
        let r = post(src, profile, options, &mut |done, total| calls.push((done, total)));
        if r.is_ok() {
            assert_eq!(calls.last().map(|c| c.0), calls.last().map(|c| c.1), "progress ends at the total");
            assert!(calls.windows(2).all(|w| w[1].0 >= w[0].0), "progress never goes back: {calls:?}");
            assert!(calls.iter().all(|c| c.0 <= c.1), "never beyond the total: {calls:?}");
            // Each section reports its planning, its reshaping and its end as it goes.
            let sections =
                sections_of(&crate::interp::front_end(src, &options.interp, &|n| options.subs.get(n)).0).count();
            assert_eq!(calls.len(), 2 + 3 * sections, "{calls:?}");
        }
        r
    }

    fn no_reshape() -> PostOptions {
        PostOptions { no_reshape: true, ..Default::default() }
    }

    #[test]
    fn the_summary_line() {
        let profile = machine::load(PROFILE).unwrap();
        let out = run(PROGRAM, &profile, &no_reshape()).unwrap();
        let s = &out.summary;
        assert_eq!((s.sections, s.blocks), (1, out.sections[0].command().len() - 1));
        assert_eq!(
            s.line(),
            format!("1 section, {} dense blocks, {:.3} s of motion, not reshaped", s.blocks, s.motion_s)
        );
        // Reshaped: the model's prediction of each moved axis, unshaped and reshaped.
        let out = run(PROGRAM, &profile, &PostOptions::default()).unwrap();
        let p = out.summary.predicted;
        let (x, y) = (p[0].unwrap(), p[1].unwrap());
        assert!(p[2].is_none());
        assert!(x.unshaped_mm > 0.05 && x.reshaped_mm < 1e-3 && y.reshaped_mm < 1e-3, "{p:?}");
        assert!(
            out.summary.line().contains("; predicted tracking error (trained model): X "),
            "{}",
            out.summary.line()
        );
        let none = run(PROGRAM, &profile, &PostOptions { friction_none: true, ..Default::default() }).unwrap();
        assert!(none.summary.line().contains("(model without friction)"), "{}", none.summary.line());
    }

    #[test]
    fn writes_the_planned_trajectory() {
        let profile = machine::load(PROFILE).unwrap();
        let out = run(PROGRAM, &profile, &no_reshape()).unwrap();
        assert_eq!(out.sections.len(), 1);
        let t = &out.sections[0].trajectory;
        let text = &out.text;
        assert!(text.starts_with("(gcode-reshape "));
        assert!(text.contains("\nG0 X0 Y0\nG93\nG1 X"));
        assert!(text.ends_with("G1 X2.0000 Y1.0000 F60000\nG94\nF6000\nM30\n"), "{}", &text[text.len() - 80..]);
        assert_eq!(text.lines().filter(|l| l.starts_with("G1 ")).count(), t.points.len() - 1);
        assert_eq!(run(PROGRAM, &profile, &no_reshape()).unwrap().text, *text, "same bytes every run");
    }

    #[test]
    fn refuses_an_axis_the_machine_lacks() {
        let mut profile = machine::load(PROFILE).unwrap();
        profile.axes[2] = None;
        let src = "G0 X0 Y0 Z0\nG1 Z-1 F600\nM30\n";
        let diags = run(src, &profile, &no_reshape()).unwrap_err();
        let d = diags.iter().find(|d| d.is_error()).unwrap();
        assert!(d.message.contains("axis Z"), "{}", d.message);
        assert_eq!(&src[d.span.start..d.span.start + 2], "G1");
    }

    #[test]
    fn reshaping_needs_a_trained_friction_or_friction_none() {
        let mut profile = machine::load(PROFILE).unwrap();
        for ax in profile.axes.iter_mut().flatten() {
            ax.friction = None;
        }
        let diags = run(PROGRAM, &profile, &PostOptions::default()).unwrap_err();
        let d = diags.iter().find(|d| d.is_error()).unwrap();
        assert!(d.message.contains("no trained friction"), "{}", d.message);
        assert!(d.hints[0].contains("gcode-reshape train") && d.hints[0].contains("--friction none"));
        let out = run(PROGRAM, &profile, &PostOptions { friction_none: true, ..Default::default() }).unwrap();
        assert!(out.sections[0].command().len() >= out.sections[0].trajectory.points.len());
    }

    #[test]
    fn streaming_keeps_the_text_and_the_report() {
        let profile = machine::load(PROFILE).unwrap();
        // Three sections (the G0 between the cuts is one), x standing in the last two.
        let src = "G21 G90\nG0 X0 Y0\nG1 X2 F6000\nG1 Y1\nG0 X2 Y3\nG1 Y5 F3000\nM30\n";
        let options = PostOptions::default();
        let whole = run(src, &profile, &options).unwrap();
        assert_eq!(whole.sections.len(), 3);
        let mut calls = Vec::new();
        let mut post_keeping = |keep| post_with(src, &profile, &options, keep, &mut |d, t| calls.push((d, t))).unwrap();
        let bare = post_keeping(Keep::Nothing);
        let figures = post_keeping(Keep::Report);
        assert_eq!(bare.text, whole.text);
        assert!(bare.sections.is_empty() && bare.figures.is_none());
        assert_eq!(figures.text, whole.text);
        assert!(figures.sections.is_empty());
        let report = figures.figures.clone().unwrap();
        assert_eq!(report, whole.report(&profile), "the same figures built as the job went");
        assert_eq!(figures.report(&profile), report);
        assert_eq!(report.sections, 3);
        assert!(report.axes.iter().all(|a| a.before.is_some_and(|b| b.max_um > 1.0)));
        // Progress: totals are at least the lower bound, and the last call is done == total.
        assert!(calls.iter().all(|&(d, t)| d <= t + 1e-12));
        assert_eq!(calls.last().map(|c| c.0), calls.last().map(|c| c.1));
    }

    #[test]
    fn a_planning_error_fails_the_job_with_every_diagnostic() {
        let mut profile = machine::load(PROFILE).unwrap();
        if let Some(z) = profile.axes[2].as_mut() {
            z.acc_max_mm_s2 = 0.0;
        }
        let src = "G0 X0 Y0 Z0\nG1 Z-1 F600\nG0 Z1\nG1 X1 F600\nG0 Z2\nG1 Z3 F600\nM30\n";
        let diags = run(src, &profile, &no_reshape()).unwrap_err();
        let lines: Vec<&str> =
            diags.iter().filter(|d| d.is_error()).map(|d| &src[d.span.start..d.span.start + 6]).collect();
        // The dense rapids move Z too: every section that moves Z is named, the X cut is not.
        assert_eq!(
            lines,
            ["G1 Z-1", "G0 Z1\n", "G0 Z2\n", "G1 Z3 "],
            "the bad sections are named, the good one is not"
        );
    }
}
