//! A job for LinuxCNC (SPEC.md "LinuxCNC"): the post's program with each dense section replaced
//! by the stream that plays it, sample for sample, and the streams themselves.
//!
//! A section's `G93`, its dense `G1` blocks and `G94` become `G93`, its inline comments,
//! `M100 P<n> Q<rows>` (play stream n: the drives take row k at servo period k), `G0` to the
//! section's end (LinuxCNC's planner catches up while the drives are held there), `M101`
//! (hand the drives back) and `G94`: every other line of the program stays as `post` wrote it,
//! so whatever the post puts around a section (passthrough, rapids, dwells) is kept. The
//! section's written digits are the stream's: each row holds the positions the dense block
//! would command, in mm, the S in force (an S word along the cut rides on the stream, as on
//! the dense block at its instant), then `active` = 1 and `feed`; one last row repeats the end
//! with feed = 0 (the hold until M101).

use crate::diag::Diagnostic;
use crate::emit::{self, push_fixed, push_shortest};
use crate::interp::{Feed, Inline, Section};
use crate::machine::Profile;
use crate::pipeline::post::SectionOutput;
use crate::{AXES, AXIS_KEYS, AXIS_NAMES};

/// A job: the program and its streams, stream n (1-based) at `streams[n - 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Job {
    pub program: String,
    pub streams: Vec<Stream>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Stream {
    /// The file's text: `#` lines, then one row per servo period.
    pub text: String,
    /// Rows (the `Q` of its M100): the section's command samples and the hold row.
    pub rows: usize,
    /// The rows belong to a feed move of the program (not a rapid).
    pub feed: bool,
}

/// The file name of stream `n` of the program file `program`: beside it, the program's name
/// without its extension, then `.n.stream` (`job.ngc` -> `job.1.stream`), as M100 finds it.
pub fn stream_name(program: &str, n: usize) -> String {
    let stem = match program.rfind('.') {
        Some(i) if i > 0 => &program[..i],
        _ => program,
    };
    format!("{stem}.{n}.stream")
}

/// The job from `post`'s text and sections: `sections` the interpreter's motion sections and
/// `outputs` what `post` kept of each (`Keep::Sections`), in program order; `program` the file
/// name the job is written to (for the streams' headers). A section that sets S or a
/// motion-synchronised output along its cut is refused: the stream does not carry them yet.
pub fn job(
    text: &str,
    sections: &[&Section],
    outputs: &[SectionOutput],
    profile: &Profile,
    program: &str,
) -> Result<Job, Vec<Diagnostic>> {
    assert_eq!(sections.len(), outputs.len(), "post keeps one output per section");
    let refused: Vec<Diagnostic> = sections.iter().filter_map(|s| refusal(s)).collect();
    if !refused.is_empty() {
        return Err(refused);
    }
    // The sections that write dense blocks, as the emitter decides.
    let mut dense = sections
        .iter()
        .zip(outputs)
        .filter(|(_, o)| o.command().len() > 1 && emit::moved_axes(o.command()).contains(&true))
        .peekable();
    let mut feed_word = String::from("F");
    push_shortest(&mut feed_word, 60000.0 / profile.period_ms);
    let is_dense = |line: &str| line.starts_with("G1 ") && line.split_whitespace().any(|w| w == feed_word);
    let mut out = String::with_capacity(text.len() / 8 + 1024);
    let mut streams = Vec::new();
    let mut lines = text.split_inclusive('\n');
    while let Some(line) = lines.next() {
        out.push_str(line);
        if line.trim_end() != "G93" || dense.peek().is_none() {
            continue;
        }
        // The emitter's G93 is the one whose next line past the comments is a dense block.
        let mut ahead = lines.clone().skip_while(|l| !is_dense(l) && is_comment(l));
        if !ahead.next().is_some_and(is_dense) {
            continue;
        }
        let (s, o) = dense.next().expect("peeked");
        let blocks = o.command().len() - 1;
        let mut seen = 0;
        while seen < blocks {
            let l = lines.next().expect("the emitter writes one dense block per command sample");
            if is_dense(l) {
                seen += 1;
            } else {
                out.push_str(l);
            }
        }
        let n = streams.len() + 1;
        let stream = stream(s, o, profile, program, n);
        out.push_str(&format!("M100 P{n} Q{}\n", stream.rows));
        // The last S along the cut becomes LinuxCNC's own before the drives are handed back
        // (the stream holds it meanwhile), so that nothing changes at the hand-over.
        if let Some(p) = s.inline.iter().rev().find(|p| p.kind == Inline::Spindle) {
            out.push_str(p.pass.text.trim());
            out.push('\n');
        }
        out.push_str(&catch_up(s, o.command(), profile.decimals));
        out.push_str("M101\n");
        streams.push(stream);
    }
    assert!(dense.next().is_none(), "every dense section of the text was found");
    Ok(Job { program: out, streams })
}

/// What the stream route cannot play of a section: motion-synchronised outputs along the cut.
fn refusal(s: &Section) -> Option<Diagnostic> {
    let p = s.inline.iter().find(|p| p.kind == Inline::Line && !is_comment(&p.pass.text))?;
    let m = &s.moves[p.after_moves.min(s.moves.len() - 1)];
    Some(
        Diagnostic::error(
            m.span,
            format!(
                "`{}` sets a motion-synchronised output along a streamed cut, which a LinuxCNC job does not play yet",
                p.pass.text.trim()
            ),
        )
        .with_hint(
            "set it before or after the cut, or run the plain program of `gcode-reshape post` (dense G1 blocks)",
        ),
    )
}

/// A line that is only a comment (and perhaps an N word).
fn is_comment(line: &str) -> bool {
    let mut rest = String::new();
    let mut depth = 0;
    for c in line.chars() {
        match c {
            ';' if depth == 0 => break,
            '(' => depth += 1,
            ')' => depth -= 1,
            _ if depth == 0 => rest.push(c),
            _ => {}
        }
    }
    let rest = rest.trim();
    rest.is_empty() || (rest.starts_with(['N', 'n']) && rest[1..].trim().chars().all(|c| c.is_ascii_digit()))
}

/// A section is a cut unless every move of it is a rapid.
fn is_feed(s: &Section) -> bool {
    !s.moves.iter().all(|m| m.feed == Feed::Rapid)
}

fn stream(s: &Section, o: &SectionOutput, profile: &Profile, program: &str, n: usize) -> Stream {
    let cmd = o.command();
    let feed = is_feed(s);
    let axes: Vec<usize> = (0..AXES).filter(|&a| profile.axes[a].is_some()).collect();
    let rows = cmd.len() + 1;
    let (scale, pow) = emit::quantum(s.output.inch, profile.decimals);
    let mut text = String::with_capacity(rows * 12 * (axes.len() + 1) + 256);
    text.push_str(&format!(
        "# gcode-reshape {} stream {n} of {program}: the {} from line {}, {rows} rows of {} ms\n",
        env!("CARGO_PKG_VERSION"),
        if feed { "cut" } else { "rapid" },
        s.moves.first().map_or(0, |m| m.line),
        profile.period_ms
    ));
    text.push_str(&format!("# quantum_mm: {}\n", 1.0 / pow / scale));
    let columns: Vec<&str> = axes.iter().map(|&a| AXIS_KEYS[a]).collect();
    text.push_str(&format!("# columns: {} s active feed\n", columns.join(" ")));
    // The S in force at each row: `=` (the one in force when the stream starts, which M100
    // reads from LinuxCNC), then each S along the cut from its instant on: the row where the
    // dense block that carries it starts.
    let done_at = |n: usize| if n == 0 { 0 } else { o.trajectory.move_end_sample.get(n - 1).copied().unwrap_or(0) };
    let mut spindle = s.inline.iter().filter(|p| p.kind == Inline::Spindle).peekable();
    let mut speed = "=";
    let row = |text: &mut String, p: &[f64; AXES], speed: &str, feed: bool| {
        for &a in &axes {
            push_shortest(text, emit::written_mm(p[a], s.output.inch, profile.decimals));
            text.push(' ');
        }
        text.push_str(speed);
        text.push_str(if feed { " 1 1\n" } else { " 1 0\n" });
    };
    for (k, p) in cmd.iter().enumerate() {
        while let Some(w) = spindle.next_if(|w| done_at(w.after_moves) <= k) {
            speed = w.pass.text.trim().trim_start_matches(['S', 's']);
        }
        row(&mut text, p, speed, feed);
    }
    row(&mut text, cmd.last().expect("a dense section has samples"), speed, false);
    Stream { text, rows, feed }
}

/// The `G0` that takes LinuxCNC's planner from the section's start to its end, written as the
/// dense blocks would write the end (units, decimals, absolute or incremental).
fn catch_up(s: &Section, cmd: &[[f64; AXES]], decimals: u32) -> String {
    let moved = emit::moved_axes(cmd);
    let (scale, pow) = emit::quantum(s.output.inch, decimals);
    let units = |x: f64| (x * scale * pow).round();
    let start = [s.start.x, s.start.y, s.start.z];
    let end = cmd.last().expect("a dense section has samples");
    let mut line = String::from("G0");
    for a in (0..AXES).filter(|&a| moved[a]) {
        line.push(' ');
        line.push(AXIS_NAMES[a]);
        let n = units(end[a]);
        push_fixed(&mut line, if s.output.incremental { n - units(start[a]) } else { n }, decimals);
    }
    line.push('\n');
    line
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine;
    use crate::pipeline::post::PostOptions;

    const PROFILE: &str = include_str!("../../machines/paper-test1.toml");

    fn post(src: &str) -> Result<(crate::pipeline::post::PostOutput, Job), Vec<Diagnostic>> {
        let profile = machine::load(PROFILE).unwrap();
        let options = PostOptions { no_reshape: true, ..Default::default() };
        super::super::post_job(src, &profile, &options, "part.ngc", &mut |_, _| {})
    }

    /// The job's program after its header line, each section's rows in `{rows}` order.
    fn check(src: &str, expected: &str) {
        let (out, job) = post(src).unwrap();
        let rows: Vec<usize> = out.sections.iter().map(|s| s.command().len() + 1).collect();
        let mut expected = expected.to_string();
        for r in &rows {
            expected = expected.replacen("{rows}", &r.to_string(), 1);
        }
        let program = job.program.split_once('\n').unwrap().1;
        assert_eq!(program, expected);
        assert_eq!(job.streams.iter().map(|s| s.rows).collect::<Vec<_>>(), rows);
        for (s, o) in job.streams.iter().zip(&out.sections) {
            let data: Vec<&str> = s.text.lines().filter(|l| !l.starts_with('#')).collect();
            assert_eq!(data.len(), s.rows);
            assert!(s.text.contains("\n# columns: x y z s active feed\n"), "{}", s.text);
            let end = o.command().last().unwrap();
            let end = format!("{} {} {} = 1", end[0], end[1], end[2]);
            assert_eq!(data[s.rows - 2], format!("{end} {}", s.feed as u8), "the last sample is the end");
            assert_eq!(data[s.rows - 1], format!("{end} 0"), "then the hold");
        }
    }

    #[test]
    fn each_dense_section_becomes_its_stream() {
        // A cut, a dense rapid (its start is known), a cut; a rapid from an unknown Z stays
        // LinuxCNC's own G0.
        let src = "G21 G90\nG0 X0 Y0 Z0\n(cut)\nG1 X2 F6000\nG1 Y1\nG0 X5\nG1 Y0.5 F600\nM30\n";
        check(
            src,
            "G21 G90\nG0 X0 Y0 Z0\n(cut)\nG93\nM100 P1 Q{rows}\nG0 X2.0000 Y1.0000\nM101\nG94\nF6000\n(G0 X5)\n\
             G93\nM100 P2 Q{rows}\nG0 X5.0000\nM101\nG94\nF6000\nG93\nM100 P3 Q{rows}\nG0 Y0.5000\nM101\nG94\nF600\nM30\n",
        );
        let (_, job) = post(src).unwrap();
        assert_eq!(job.streams.iter().map(|s| s.feed).collect::<Vec<_>>(), [true, false, true]);
        assert!(job.streams[1].text.contains(": the rapid from line 6,"), "{}", job.streams[1].text);
        assert!(job.streams[1].text.lines().filter(|l| !l.starts_with('#')).all(|l| l.ends_with(" = 1 0")));
        check(
            "G21 G90\nG0 X0 Y0\nG1 X2 F6000\nG0 Z1\nG1 Z0.5 F600\nM30\n",
            "G21 G90\nG0 X0 Y0\nG93\nM100 P1 Q{rows}\nG0 X2.0000\nM101\nG94\nF6000\nG0 Z1\nG4 P0.000\n\
             G93\nM100 P2 Q{rows}\nG0 Z0.5000\nM101\nG94\nF600\nM30\n",
        );
    }

    #[test]
    fn the_catch_up_is_written_as_the_dense_blocks() {
        // Incremental: from the section's start. Inches: in inches at the profile's decimals.
        check(
            "G21 G90\nG0 X1 Y1\nG91\nG1 X2 F6000\nM30\n",
            "G21 G90\nG0 X1 Y1\nG4 P0.000\nG91\nG93\nM100 P1 Q{rows}\nG0 X2.0000\nM101\nG94\nF6000\nM30\n",
        );
        check(
            "G20 G90\nG0 X0 Y0\nG1 X0.1 F60\nM30\n",
            "G20 G90\nG0 X0 Y0\nG93\nM100 P1 Q{rows}\nG0 X0.1000\nM101\nG94\nF60\nM30\n",
        );
        let (_, job) = post("G20 G90\nG0 X0 Y0\nG1 X0.1 F60\nM30\n").unwrap();
        assert!(job.streams[0].text.contains("\n2.54 0 0 = 1 0\n"), "rows in mm");
        assert!(job.streams[0].text.contains("\n# quantum_mm: 0.00254\n"));
    }

    #[test]
    fn comments_along_the_cut_go_before_the_stream() {
        check(
            "G21 G90\nG0 X0 Y0\nG1 X1 F6000\n(half)\nG1 X2\nM30\n",
            "G21 G90\nG0 X0 Y0\nG93\n(half)\nM100 P1 Q{rows}\nG0 X2.0000\nM101\nG94\nF6000\nM30\n",
        );
    }

    #[test]
    fn a_program_in_g93_keeps_its_mode() {
        check(
            "G21 G90\nG0 X0 Y0\nG93\nG1 X1 F600\nM30\n",
            "G21 G90\nG0 X0 Y0\nG93\nG93\nM100 P1 Q{rows}\nG0 X1.0000\nM101\nM30\n",
        );
    }

    #[test]
    fn an_s_along_the_cut_rides_on_the_stream() {
        let src = "G21 G90\nG0 X0 Y0\nM3 S1000\nG1 X1 F6000\nS2000\nG1 X2\nM30\n";
        let (out, job) = post(src).unwrap();
        assert!(job.program.contains("\nM100 P1 Q"), "{}", job.program);
        assert!(job.program.contains("\nS2000\nG0 X2.0000\nM101\n"), "{}", job.program);
        let rows: Vec<&str> = job.streams[0].text.lines().filter(|l| !l.starts_with('#')).collect();
        // From the row where the dense block that carries it starts.
        let dense = crate::pipeline::post::post(
            src,
            &machine::load(PROFILE).unwrap(),
            &PostOptions { no_reshape: true, ..Default::default() },
            &mut |_, _| {},
        )
        .unwrap()
        .text;
        let first = dense.lines().filter(|l| l.starts_with("G1 ")).position(|l| l.ends_with(" S2000")).unwrap();
        assert!(rows[..first].iter().all(|r| r.contains(" = ")), "{:?}", &rows[first - 2..first + 1]);
        assert!(rows[first..].iter().all(|r| r.contains(" 2000 ")), "{:?}", &rows[first - 2..first + 1]);
        assert_eq!(rows.len(), out.sections[0].command().len() + 1);
    }

    #[test]
    fn refuses_what_a_stream_does_not_carry() {
        let src = "G21 G90\nG0 X0 Y0\nG1 X1 F6000\nM62 P1\nG1 X2\nM30\n";
        let diags = post(src).unwrap_err();
        assert_eq!(diags.len(), 1);
        assert!(diags[0].message.contains("`M62 P1` sets a motion-synchronised output"), "{}", diags[0].message);
        assert_eq!(&src[diags[0].span.start..diags[0].span.end], "G1 X2");
    }

    #[test]
    fn stream_names_and_comments() {
        assert_eq!(stream_name("job.ngc", 3), "job.3.stream");
        assert_eq!(stream_name("a.b.nc", 1), "a.b.1.stream");
        assert_eq!(stream_name("job", 1), "job.1.stream");
        assert_eq!(stream_name(".job", 1), ".job.1.stream");
        for (line, comment) in
            [("(a)", true), ("N10 (a) ; b", true), ("; x", true), ("M62 P1", false), ("N10 M63 P1", false)]
        {
            assert_eq!(is_comment(line), comment, "{line}");
        }
    }
}
