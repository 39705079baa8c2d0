//! The dense writer (SPEC.md "The dense output"): passthrough blocks verbatim and in order,
//! each motion section as `G93`, one `G1` per period, then `G94` and the feed in force.
//! Inside a section stand only its dense blocks, comments and motion-synchronised outputs
//! (M62-M65, M67/M68) on their own lines, and S words on the dense block that starts at their
//! instant (SPEC.md "Clean dense sections"; the interpreter places everything else outside).
//!
//! A section of a G20 program is written in mm, between a `G21` before its `G93` and a `G20`
//! after its `G94` (before the feed is restored), except in the Fanuc dialect.
//!
//! Every block of a section writes every axis the section moves, at the profile's decimals,
//! with `F` = 60000 / period_ms (G93 needs F on every block). Increments (G91) are differences
//! of the rounded absolute positions, so rounding never drifts. Numbers are written as fixed
//! point from their rounded integer: no allocation per number, no `-0.0000`, the same bytes on
//! every run.

pub mod expand;
mod number;

use crate::interp::{Inline, Item, OutputMode, Pass, Section, Toolpath};
use crate::{AXES, AXIS_NAMES};

pub use number::{push_fixed, push_shortest};

/// The samples to write for one section: the command (possibly longer than the trajectory,
/// with a tail at rest) and where each move ends in it (for the inline blocks).
#[derive(Clone, Copy, Debug)]
pub struct Dense<'a> {
    pub command: &'a [[f64; AXES]],
    pub move_end_sample: &'a [usize],
}

/// How numbers are written.
#[derive(Clone, Debug, PartialEq)]
pub struct Format {
    /// The machine profile's name, for the header.
    pub machine: String,
    pub period_ms: f64,
    pub decimals: u32,
}

/// The header comment naming the tool and the profile.
pub fn header(machine: &str) -> String {
    format!("(gcode-reshape {}, machine {machine})\n", env!("CARGO_PKG_VERSION"))
}

/// How many items come before the header: a leading `%` tape marker must stay the first line.
pub fn before_header(toolpath: &Toolpath) -> usize {
    match toolpath.items.first() {
        Some(Item::Pass(p)) if p.text.trim() == "%" => 1,
        _ => 0,
    }
}

/// Starts a dense program: the leading tape marker, if any, then the header. Returns the
/// number of items written.
pub fn start(out: &mut String, toolpath: &Toolpath, machine: &str) -> usize {
    let lead = before_header(toolpath);
    for item in &toolpath.items[..lead] {
        if let Item::Pass(p) = item {
            pass(out, p);
        }
    }
    out.push_str(&header(machine));
    lead
}

/// The whole dense program: `sections` holds one entry per `Item::Section`, in order.
pub fn program(toolpath: &Toolpath, sections: &[Dense], format: &Format) -> String {
    let samples: usize = sections.iter().map(|d| d.command.len()).sum();
    let mut out = String::with_capacity(64 * samples + 64 * toolpath.items.len() + 64);
    let lead = start(&mut out, toolpath, &format.machine);
    let mut next = sections.iter();
    for item in &toolpath.items[lead..] {
        match item {
            Item::Pass(p) => pass(&mut out, p),
            Item::Event(_) => {}
            Item::Section(s) => {
                let dense = next.next().expect("one Dense per section");
                section(&mut out, s, dense, format);
            }
        }
    }
    out
}

/// Writes one passthrough block: its text as it stands.
/// A dwell of `s` seconds, to the millisecond above (LinuxCNC waits for the motion to finish
/// before it dwells, so `G4` also stops the machine exactly where the move before it ends).
/// Returns the seconds written.
pub fn dwell(out: &mut String, s: f64) -> f64 {
    let written = (s * 1e3 - 1e-9).ceil().max(0.0) / 1e3;
    out.push_str(&format!("G4 P{written:.3}\n"));
    written
}

pub fn pass(out: &mut String, p: &Pass) {
    out.push_str(&p.text);
    out.push('\n');
}

/// How a section's coordinates are rounded, as (written units per mm, last written digits per
/// unit). SPEC.md: `decimals` digits in every emitted coordinate. The units are the dense
/// blocks' ([`OutputMode::writes_inch`]): a G20 program's are written in mm
/// ([`OutputMode::dense_mm`]) except for Fanuc controls, whose inches at 4 decimals are 2.54 um
/// steps.
pub fn quantum(output: &OutputMode, decimals: u32) -> (f64, f64) {
    (if output.writes_inch() { 1.0 / 25.4 } else { 1.0 }, 10f64.powi(decimals as i32))
}

/// The position that a written coordinate commands, mm: `x` rounded as the section writes it.
pub fn written_mm(x: f64, output: &OutputMode, decimals: u32) -> f64 {
    round_written(x, quantum(output, decimals))
}

/// `x`, mm, rounded to the [`quantum`] `(scale, pow)` of a section's coordinates: the position
/// its written digits command.
pub fn round_written(x: f64, (scale, pow): (f64, f64)) -> f64 {
    (x * scale * pow).round() / pow / scale
}

/// The written step of a section's coordinates, mm.
pub fn step_mm(output: &OutputMode, decimals: u32) -> f64 {
    let (scale, pow) = quantum(output, decimals);
    1.0 / pow / scale
}

/// The axes a section's command moves: the ones its dense blocks write (a section that moves
/// none is written as its inline blocks alone).
pub fn moved_axes(cmd: &[[f64; AXES]]) -> [bool; AXES] {
    let mut moved = [false; AXES];
    if let Some(first) = cmd.first() {
        for p in cmd {
            for a in 0..AXES {
                moved[a] |= p[a] != first[a];
            }
        }
    }
    moved
}

/// The section whose command this is writes dense blocks (it moves some axis; a command that
/// moves none is written as its inline blocks alone).
pub fn writes_dense(cmd: &[[f64; AXES]]) -> bool {
    cmd.len() > 1 && moved_axes(cmd).contains(&true)
}

/// Writes one section.
pub fn section(out: &mut String, s: &Section, dense: &Dense, format: &Format) {
    section_in(out, s, dense, format, PARALLEL_BLOCKS);
}

/// [`section`], in two halves at once from `parallel_from` samples.
fn section_in(out: &mut String, s: &Section, dense: &Dense, format: &Format, parallel_from: usize) {
    let cmd = dense.command;
    let moved = moved_axes(cmd);
    // The sample at which `n` moves are done (0: the section's start).
    let done_at = |n: usize| if n == 0 { 0 } else { dense.move_end_sample.get(n - 1).copied().unwrap_or(0) };
    let due = |kind: Inline| -> Vec<(usize, &str)> {
        s.inline.iter().filter(|p| p.kind == kind).map(|p| (done_at(p.after_moves), p.pass.text.as_str())).collect()
    };
    let (lines, spindle) = (due(Inline::Line), due(Inline::Spindle));
    if cmd.len() < 2 || !moved.iter().any(|&m| m) {
        for (_, text) in &lines {
            out.push_str(text);
            out.push('\n');
        }
        if let Some((_, w)) = spindle.last() {
            out.push_str(w);
            out.push('\n');
        }
        return;
    }
    let mut feed = String::new();
    push_shortest(&mut feed, 60000.0 / format.period_ms);
    let start = [s.start.x, s.start.y, s.start.z];
    let w = Blocks { cmd, start, moved, lines: &lines, spindle: &spindle, feed: &feed, format, output: &s.output };
    if s.output.dense_mm {
        out.push_str("G21\n");
    }
    out.push_str("G93\n");
    let n = cmd.len();
    for (_, text) in &lines[..w.flushed_after(0)] {
        out.push_str(text);
        out.push('\n');
    }
    if n < parallel_from.max(3) {
        w.write(out, 1..n);
    } else {
        // Two halves at once, the second written as the first leaves it.
        let mid = n / 2;
        let mut second = String::with_capacity(out.capacity().saturating_sub(out.len()) / 2);
        rayon::join(|| w.write(out, 1..mid), || w.write(&mut second, mid..n));
        out.push_str(&second);
    }
    for (_, text) in &lines[w.flushed_after(n - 1)..] {
        out.push_str(text);
        out.push('\n');
    }
    if !s.output.inverse_time {
        out.push_str("G94\n");
    }
    // The program's units again before its feed (an F is read in the units in force).
    if s.output.dense_mm {
        out.push_str("G20\n");
    }
    if let Some(f) = s.output.feed.filter(|_| !s.output.inverse_time) {
        out.push('F');
        push_shortest(out, f);
        out.push('\n');
    }
    // An S word whose instant the motion never reached (its move took no period) stands after it.
    if let Some((_, w)) = spindle[w.taken_before(n - 1)..].last() {
        out.push_str(w);
        out.push('\n');
    }
}

/// Dense blocks from which a section's text is written in two halves at once.
const PARALLEL_BLOCKS: usize = 65_536;

/// The dense blocks of a section, written by any range of samples as the whole run writes them.
struct Blocks<'a> {
    cmd: &'a [[f64; AXES]],
    start: [f64; AXES],
    moved: [bool; AXES],
    /// The inline lines, each due after the dense block of its sample, and the S words, each
    /// riding on the first block after its sample (the last of a block's wins).
    lines: &'a [(usize, &'a str)],
    spindle: &'a [(usize, &'a str)],
    feed: &'a str,
    format: &'a Format,
    output: &'a OutputMode,
}

impl Blocks<'_> {
    /// How many inline lines stand once block `k` is written (the first ones due by then).
    fn flushed_after(&self, k: usize) -> usize {
        self.lines.iter().take_while(|l| l.0 <= k).count()
    }

    /// How many S words blocks up to `k` have taken.
    fn taken_before(&self, k: usize) -> usize {
        self.spindle.iter().take_while(|w| w.0 < k).count()
    }

    /// Blocks `ks` (from 1), each followed by the inline lines due after it.
    fn write(&self, out: &mut String, ks: std::ops::Range<usize>) {
        let d = self.format.decimals;
        let (scale, pow) = quantum(self.output, d);
        let units = |x: f64| (x * scale * pow).round();
        let before = if ks.start <= 1 { self.start } else { self.cmd[ks.start - 1] };
        let mut prev: [f64; AXES] = std::array::from_fn(|a| units(before[a]));
        let (mut line, mut word) = (self.flushed_after(ks.start - 1), self.taken_before(ks.start - 1));
        for k in ks {
            let p = &self.cmd[k];
            out.push_str("G1");
            for a in 0..AXES {
                if !self.moved[a] {
                    continue;
                }
                out.push(' ');
                out.push(AXIS_NAMES[a]);
                let n = units(p[a]);
                let v = if self.output.incremental { n - prev[a] } else { n };
                push_fixed(out, v, d);
                prev[a] = n;
            }
            out.push_str(" F");
            out.push_str(self.feed);
            let mut s_word = None;
            while word < self.spindle.len() && self.spindle[word].0 < k {
                s_word = Some(self.spindle[word].1);
                word += 1;
            }
            if let Some(w) = s_word {
                out.push(' ');
                out.push_str(w);
            }
            out.push('\n');
            while line < self.lines.len() && self.lines[line].0 <= k {
                out.push_str(self.lines[line].1);
                out.push('\n');
                line += 1;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Vec3;
    use crate::interp::{InlinePass, OutputMode, Pass};

    fn pass(text: &str) -> Pass {
        Pass { text: text.into(), line: 1 }
    }

    fn check(output: OutputMode, cmd: &[[f64; AXES]], ends: &[usize], expected: &str) {
        let s = Section {
            start: Vec3::new(cmd[0][0], cmd[0][1], cmd[0][2]),
            moves: Vec::new(),
            inline: vec![InlinePass { after_moves: 1, pass: pass("(after move 0)"), kind: Inline::Line }],
            output,
        };
        let tp = Toolpath {
            items: vec![Item::Pass(pass("G0 X0")), Item::Section(s), Item::Pass(pass("M30"))],
            trace: Vec::new(),
        };
        let f = Format { machine: "m".into(), period_ms: 1.0, decimals: 4 };
        let got = program(&tp, &[Dense { command: cmd, move_end_sample: ends }], &f);
        let want = format!("(gcode-reshape {}, machine m)\nG0 X0\n{expected}M30\n", env!("CARGO_PKG_VERSION"));
        assert_eq!(got, want);
    }

    const MM: OutputMode =
        OutputMode { inch: false, dense_mm: false, incremental: false, inverse_time: false, feed: Some(9000.0) };

    #[test]
    fn absolute_mm() {
        let cmd = [[0.0, 1.0, 5.0], [0.00004, 1.0, 5.0], [-0.00006, 1.5, 5.0], [-0.00004, 2.0, 5.0]];
        check(
            MM,
            &cmd,
            &[2, 3],
            "G93\nG1 X0.0000 Y1.0000 F60000\nG1 X-0.0001 Y1.5000 F60000\n(after move 0)\nG1 X0.0000 Y2.0000 F60000\nG94\nF9000\n",
        );
    }

    #[test]
    fn incremental_inch_inverse_time() {
        let out = OutputMode { inch: true, dense_mm: false, incremental: true, inverse_time: true, feed: Some(10.0) };
        // 0.0254 mm steps are 0.001 in; the increments sum to the rounded end exactly.
        let cmd = [[0.0, 0.0, 0.0], [0.0254, 0.0, 0.0], [0.0508, 0.0, 0.0], [0.127, 0.0, 0.0]];
        check(out, &cmd, &[0, 3], "G93\n(after move 0)\nG1 X0.0010 F60000\nG1 X0.0010 F60000\nG1 X0.0030 F60000\n");
    }

    #[test]
    fn a_g20_section_is_written_in_mm_between_g21_and_g20() {
        let out = OutputMode { inch: true, dense_mm: true, incremental: false, inverse_time: false, feed: Some(10.0) };
        // 0.00006 mm is 0.0001 mm written, where 4 decimals of an inch would write 0.0000.
        let cmd = [[25.4, 0.0, 0.0], [25.40006, 0.0, 0.0], [25.5, 0.0, 0.0]];
        check(
            out.clone(),
            &cmd,
            &[0, 2],
            "G21\nG93\n(after move 0)\nG1 X25.4001 F60000\nG1 X25.5000 F60000\nG94\nG20\nF10\n",
        );
        let out = OutputMode { inverse_time: true, ..out };
        check(out, &cmd, &[0, 2], "G21\nG93\n(after move 0)\nG1 X25.4001 F60000\nG1 X25.5000 F60000\nG20\n");
    }

    #[test]
    fn a_section_written_in_two_halves_is_the_section_written_in_one() {
        // Lines and S words due before, at and after the cut (sample 20 of 41), several at one
        // sample, at the start and at the last sample; absolute and incremental, mm and inch.
        let n = 41;
        let cmd: Vec<[f64; AXES]> = (0..n).map(|k| [0.01 * k as f64, 0.5, 0.003 * (k * k) as f64]).collect();
        let ends: Vec<usize> = vec![0, 3, 19, 20, 20, 21, 40, 40];
        let inline: Vec<InlinePass> = (0..=ends.len())
            .flat_map(|m| {
                let kind = if m % 2 == 0 { Inline::Line } else { Inline::Spindle };
                let text = if kind == Inline::Line { format!("(after move {m})") } else { format!("S{}", 100 * m) };
                [
                    InlinePass { after_moves: m, pass: pass(&text), kind },
                    InlinePass { after_moves: m, pass: pass("(and)"), kind: Inline::Line },
                ]
            })
            .collect();
        for output in [MM, OutputMode { inch: true, incremental: true, ..MM }] {
            let s = Section { start: Vec3::new(0.0, 0.5, 0.0), moves: Vec::new(), inline: inline.clone(), output };
            let dense = Dense { command: &cmd, move_end_sample: &ends };
            let f = Format { machine: "m".into(), period_ms: 1.0, decimals: 4 };
            let mut one = String::new();
            section_in(&mut one, &s, &dense, &f, usize::MAX);
            assert!(one.contains("S700") && one.contains("(after move 8)"), "{one}");
            for from in [3, n] {
                let mut two = String::new();
                section_in(&mut two, &s, &dense, &f, from);
                assert_eq!(one, two, "from {from}");
            }
        }
    }

    #[test]
    fn a_section_without_motion_writes_only_its_passes() {
        check(MM, &[[1.0, 2.0, 3.0]], &[0], "(after move 0)\n");
    }
}
