//! `post`: plan, reshape and emit a whole program. Whole or nothing: any error fails the job.

use crate::diag::{Diagnostic, Span, has_errors};
use crate::emit::{self, Dense};
use crate::interp::{Item, Section, Toolpath};
use crate::machine::{AxisProfile, Profile};
use crate::plan::{self, Trajectory};
use crate::reshape::{self, AxisDrive, Method};
use crate::servo::{Friction, NoFriction};
use crate::{AXES, AXIS_NAMES};

use super::{Progress, front_end};

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOptions {
    /// `--no-reshape`: write the planned trajectory itself.
    pub no_reshape: bool,
    pub method: Method,
    /// `--friction none`: reshape for inertia and damping alone.
    pub friction_none: bool,
    pub interp: crate::interp::Options,
}

/// What `post` produced: the program text, warnings, and the figures of the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOutput {
    pub text: String,
    pub warnings: Vec<Diagnostic>,
    /// Per motion section, in program order: the planned trajectory and the command written.
    pub sections: Vec<SectionOutput>,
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
}

impl PostOutput {
    /// The figures of `--report` (the digital twin runs where the profile has a `plant`).
    pub fn report(&self, profile: &Profile) -> crate::report::Report {
        let runs: Vec<crate::report::SectionRun> = self
            .sections
            .iter()
            .map(|s| crate::report::SectionRun {
                trajectory: &s.trajectory,
                command: s.command(),
                move_lines: s.move_lines.clone(),
            })
            .collect();
        crate::report::build(profile, &runs)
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
}

/// Runs the main job on one program. Errors are diagnostics on the program's text (with the
/// warnings found before them).
pub fn post(
    src: &str,
    profile: &Profile,
    options: &PostOptions,
    progress: Progress,
) -> Result<PostOutput, Vec<Diagnostic>> {
    let (toolpath, mut diags) = front_end(src, &options.interp);
    if has_errors(&diags) {
        return Err(diags);
    }
    diags.extend(check_axes(&toolpath, profile, options));
    if has_errors(&diags) {
        return Err(diags);
    }
    let limits = profile.limits();
    let mut sections = Vec::new();
    for s in sections_of(&toolpath) {
        match plan::plan_section(s, &limits) {
            Ok(t) => sections.push(SectionOutput {
                trajectory: t,
                command: Vec::new(),
                move_lines: s.moves.iter().map(|m| m.line).collect(),
            }),
            Err(d) => diags.push(d),
        }
    }
    if has_errors(&diags) {
        return Err(diags);
    }
    let total: f64 = sections.iter().map(|s| s.duration_s()).sum();
    let mut done = 0.0;
    progress(done, total);
    for (s, out) in sections_of(&toolpath).zip(&mut sections) {
        if !options.no_reshape {
            let drives = drives(s, profile, options.friction_none);
            out.command =
                reshape::reshape_section(&out.trajectory.points, out.trajectory.period_s, &drives, options.method);
        }
        done += out.duration_s();
        progress(done.min(total), total);
    }
    let dense: Vec<Dense> = sections
        .iter()
        .map(|s| Dense { command: s.command(), move_end_sample: &s.trajectory.move_end_sample })
        .collect();
    let format =
        emit::Format { machine: profile.name.clone(), period_ms: profile.period_ms, decimals: profile.decimals };
    let text = emit::program(&toolpath, &dense, &format);
    Ok(PostOutput { text, warnings: diags, sections })
}

fn sections_of(toolpath: &Toolpath) -> impl Iterator<Item = &Section> {
    toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None })
}

/// Axes moved by a section.
fn moved_axes(s: &Section) -> [bool; AXES] {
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
    if options.no_reshape || options.friction_none {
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
fn friction_of(ax: &AxisProfile) -> Option<&dyn Friction> {
    // The single place where the learned friction model is plugged into the reshaper.
    ax.friction.as_ref().map(|snn| snn as &dyn Friction)
}

fn drives<'a>(s: &Section, profile: &'a Profile, friction_none: bool) -> [Option<AxisDrive<'a>>; AXES] {
    let moved = moved_axes(s);
    std::array::from_fn(|a| {
        let ax = profile.axes[a].as_ref().filter(|_| moved[a])?;
        let friction: &dyn Friction = if friction_none { &NoFriction } else { friction_of(ax)? };
        Some(AxisDrive { model: ax.model, friction })
    })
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
        }
        r
    }

    fn no_reshape() -> PostOptions {
        PostOptions { no_reshape: true, ..Default::default() }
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
}
