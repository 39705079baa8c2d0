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
//! the dense block at its instant), then `active` = 1 and `feed`, then one column per output
//! the section sets (`d<P>` for M62-M65 P, `a<E>` for M67/M68 E; `outputs.rs` says at which
//! row each takes effect); one last row repeats the end with feed = 0 (the hold until M101).
//! `=` in the S or an output column is the value in force when the stream starts, which M100
//! reads from LinuxCNC. The section's output lines are dropped from the program and the
//! synchronised outputs queued before it become comments (the stream plays them at their
//! samples); after the catch-up `G0` the immediate `M64`/`M65`/`M68` of the stream's last
//! values stand before `M101`, so that LinuxCNC's own outputs hold them when the drives and
//! outputs are handed back.

use super::outputs::{self, Along, Output, Waiting};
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
/// name the job is written to (for the streams' headers). A section that sets an output the
/// stream cannot carry (beyond the configuration's outputs, a word missing) is refused.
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
    let mut dense = sections.iter().zip(outputs).filter(|(_, o)| emit::writes_dense(o.command())).peekable();
    let mut feed_word = String::from("F");
    push_shortest(&mut feed_word, 60000.0 / profile.period_ms);
    let is_dense = |line: &str| line.starts_with("G1 ") && line.split_whitespace().any(|w| w == feed_word);
    let mut out = String::with_capacity(text.len() / 8 + 1024);
    let mut streams = Vec::new();
    let mut waiting = Waiting::default();
    let mut lines = text.split_inclusive('\n');
    while let Some(line) = lines.next() {
        out.push_str(line);
        if line.trim_end() != "G93" || dense.peek().is_none() {
            waiting.read(line, out.len() - line.len());
            continue;
        }
        // The emitter's G93 is the one whose next line past the comments and outputs is a
        // dense block.
        let mut ahead = lines.clone().skip_while(|l| !is_dense(l) && (is_comment(l) || is_output(l)));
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
            } else if is_comment(l) {
                out.push_str(l);
            }
        }
        let n = streams.len() + 1;
        // The outputs queued before the section are the stream's (its row 1), not LinuxCNC's.
        let queued = waiting.take();
        outputs::into_comments(&mut out, &queued, n);
        let queued: Vec<Output> = queued.iter().map(|q| q.output).collect();
        let (stream, hand_over) = stream(s, o, &queued, profile, program, n);
        out.push_str(&format!("M100 P{n} Q{}\n", stream.rows));
        // The last S along the cut becomes LinuxCNC's own before the drives are handed back
        // (the stream holds it meanwhile), so that nothing changes at the hand-over; so do
        // the outputs' last values (immediate lines: once the catch-up G0 is done).
        if let Some(p) = s.inline.iter().rev().find(|p| p.kind == Inline::Spindle) {
            out.push_str(p.pass.text.trim());
            out.push('\n');
        }
        out.push_str(&catch_up(s, o.command(), profile.decimals));
        out.push_str(&hand_over);
        out.push_str("M101\n");
        streams.push(stream);
    }
    assert!(dense.next().is_none(), "every dense section of the text was found");
    Ok(Job { program: out, streams })
}

/// The outputs a section sets along its cut, or why the stream cannot carry one (located at the
/// move after it).
fn along(s: &Section) -> Result<Vec<(usize, Output)>, Diagnostic> {
    let mut found = Vec::new();
    for p in s.inline.iter().filter(|p| p.kind == Inline::Line && !is_comment(&p.pass.text)) {
        let (outputs, _) = outputs::read_line(&p.pass.text);
        for (o, _) in outputs {
            let o = o.map_err(|why| {
                let m = &s.moves[p.after_moves.min(s.moves.len() - 1)];
                let message = format!("`{}` along a streamed cut: {why}", p.pass.text.trim());
                Diagnostic::error(m.span, message).with_hint(OUTPUT_HINT)
            })?;
            found.push((p.after_moves, o));
        }
    }
    Ok(found)
}

const OUTPUT_HINT: &str =
    "use an output the configuration streams, or run the plain program of `gcode-reshape post` (dense G1 blocks)";

/// What the stream cannot play of a section: an output it cannot carry.
fn refusal(s: &Section) -> Option<Diagnostic> {
    along(s).err()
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

/// A line the emitter writes for an output along a cut (`M62 P0`, `M67 E0 Q50`).
fn is_output(line: &str) -> bool {
    matches!(line.get(..4), Some("M62 " | "M63 " | "M64 " | "M65 " | "M67 " | "M68 "))
}

/// A section is a cut unless every move of it is a rapid.
fn is_feed(s: &Section) -> bool {
    !s.moves.iter().all(|m| m.feed == Feed::Rapid)
}

/// Stream `n` of section `s` (`waiting`: the synchronised outputs queued before it) and the
/// lines that hand its outputs' last values to LinuxCNC.
fn stream(
    s: &Section,
    o: &SectionOutput,
    waiting: &[Output],
    profile: &Profile,
    program: &str,
    n: usize,
) -> (Stream, String) {
    let cmd = o.command();
    let feed = is_feed(s);
    let axes: Vec<usize> = (0..AXES).filter(|&a| profile.axes[a].is_some()).collect();
    let rows = cmd.len() + 1;
    let (scale, pow) = emit::quantum(&s.output, profile.decimals);
    let mut text = String::with_capacity(rows * 12 * (axes.len() + 1) + 256);
    text.push_str(&format!(
        "# gcode-reshape {} stream {n} of {program}: the {} from line {}, {rows} rows of {} ms\n",
        env!("CARGO_PKG_VERSION"),
        if feed { "cut" } else { "rapid" },
        s.moves.first().map_or(0, |m| m.line),
        profile.period_ms
    ));
    text.push_str(&format!("# quantum_mm: {}\n", 1.0 / pow / scale));
    // The S in force at each row: `=` (the one in force when the stream starts, which M100
    // reads from LinuxCNC), then each S along the cut from its instant on: the row where the
    // dense block that carries it starts.
    let done_at = |n: usize| if n == 0 { 0 } else { o.trajectory.move_end_sample.get(n - 1).copied().unwrap_or(0) };
    // The outputs: the queued ones with the first dense block's step (row 1), those along the
    // cut at their instant d, synchronised ones at d + 1 (`outputs.rs`).
    let queued = waiting.iter().map(|&w| (1, w));
    let inline =
        along(s).expect("refused before").into_iter().map(|(after, w)| (done_at(after) + usize::from(w.synced), w));
    let changes: Vec<(usize, Output)> = queued.chain(inline).map(|(row, w)| (row.min(rows - 1), w)).collect();
    let mut outs = Along::new(&changes);
    let columns: Vec<&str> = axes.iter().map(|&a| AXIS_KEYS[a]).collect();
    text.push_str(&format!("# columns: {} s active feed{}\n", columns.join(" "), outs.header()));
    if !changes.is_empty() {
        text.push_str(
            "# d<P>: digital output P (M62-M65), a<E>: analog output E (M67/M68); M62, M63, M67 take effect at the \
             row after their instant (the next dense block's first step), M64, M65, M68 at it; `=`: in force at the start\n",
        );
    }
    let mut spindle = s.inline.iter().filter(|p| p.kind == Inline::Spindle).peekable();
    let mut speed = "=";
    let mut row = |text: &mut String, k: usize, p: &[f64; AXES], speed: &str, feed: bool| {
        for &a in &axes {
            push_shortest(text, emit::round_written(p[a], (scale, pow)));
            text.push(' ');
        }
        text.push_str(speed);
        text.push_str(if feed { " 1 1" } else { " 1 0" });
        outs.push_row(text, k);
        text.push('\n');
    };
    for (k, p) in cmd.iter().enumerate() {
        while let Some(w) = spindle.next_if(|w| done_at(w.after_moves) <= k) {
            speed = w.pass.text.trim().trim_start_matches(['S', 's']);
        }
        row(&mut text, k, p, speed, feed);
    }
    row(&mut text, cmd.len(), cmd.last().expect("a dense section has samples"), speed, false);
    (Stream { text, rows, feed }, outs.hand_over())
}

/// The `G0` that takes LinuxCNC's planner from the section's start to its end, written as the
/// dense blocks would write the end (units, decimals, absolute or incremental).
fn catch_up(s: &Section, cmd: &[[f64; AXES]], decimals: u32) -> String {
    let moved = emit::moved_axes(cmd);
    let (scale, pow) = emit::quantum(&s.output, decimals);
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
        // Incremental: from the section's start. Inches: in mm between the section's G21 and
        // G20, as its dense blocks were.
        check(
            "G21 G90\nG0 X1 Y1\nG91\nG1 X2 F6000\nM30\n",
            "G21 G90\nG0 X1 Y1\nG4 P0.000\nG91\nG93\nM100 P1 Q{rows}\nG0 X2.0000\nM101\nG94\nF6000\nM30\n",
        );
        check(
            "G20 G90\nG0 X0 Y0\nG1 X0.1 F60\nM30\n",
            "G20 G90\nG0 X0 Y0\nG21\nG93\nM100 P1 Q{rows}\nG0 X2.5400\nM101\nG94\nG20\nF60\nM30\n",
        );
        let (_, job) = post("G20 G90\nG0 X0 Y0\nG1 X0.1 F60\nM30\n").unwrap();
        assert!(job.streams[0].text.contains("\n2.54 0 0 = 1 0\n"), "rows in mm");
        assert!(job.streams[0].text.contains("\n# quantum_mm: 0.0001\n"), "{}", job.streams[0].text);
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
        let dense = plain_post(src);
        let first = dense.lines().filter(|l| l.starts_with("G1 ")).position(|l| l.ends_with(" S2000")).unwrap();
        assert!(rows[..first].iter().all(|r| r.contains(" = ")), "{:?}", &rows[first - 2..first + 1]);
        assert!(rows[first..].iter().all(|r| r.contains(" 2000 ")), "{:?}", &rows[first - 2..first + 1]);
        assert_eq!(rows.len(), out.sections[0].command().len() + 1);
    }

    /// `post --no-reshape`'s text of `src` on the test profile.
    fn plain_post(src: &str) -> String {
        let options = PostOptions { no_reshape: true, ..Default::default() };
        crate::pipeline::post::post(src, &machine::load(PROFILE).unwrap(), &options, &mut |_, _| {}).unwrap().text
    }

    /// The plain program's dense blocks before each line of `section` (1-based) that is `what`.
    fn blocks_before(plain: &str, section: usize, what: &str) -> usize {
        let body = plain.split("G93\n").nth(section).unwrap().split("G94\n").next().unwrap();
        let at = body.lines().position(|l| l == what).unwrap_or_else(|| panic!("no {what} in\n{body}"));
        body.lines().take(at).filter(|l| l.starts_with("G1 ")).count()
    }

    #[test]
    fn outputs_along_the_cut_ride_on_the_stream() {
        let src = "G21 G90\nG0 X0 Y0\nM3 S1000\nM62 P2\nG1 X1 F6000\nM62 P0\nM64 P1\nG1 X2\n\
                   M67 E0 Q2.5\nM65 P1\nS2000\nG1 X3\nM63 P0\nG0 X0\nM30\n";
        let (out, job) = post(src).unwrap();
        let plain = plain_post(src);
        // The plain program writes each output line after the dense blocks of its instant d.
        let on = blocks_before(&plain, 1, "M62 P0");
        let later = blocks_before(&plain, 1, "M67 E0 Q2.5");
        assert_eq!(blocks_before(&plain, 1, "M64 P1"), on);
        assert!(on > 10 && later > on + 10, "{on} {later}");
        // The job: the outputs along the cut and the M62 P2 queued before it are the stream's,
        // the last values LinuxCNC's before M101.
        let rows = out.sections[0].command().len() + 1;
        let expected = format!(
            "(M62 P2: stream 1)\nG93\nM100 P1 Q{rows}\nS2000\nG0 X3.0000\nM64 P0\nM65 P1\nM64 P2\nM68 E0 Q2.5\nM101\nG94\nF6000\n\
             (M63 P0: stream 2)\n(G0 X0)\nG93\nM100 P2 Q{}\nG0 X0.0000\nM65 P0\nM101\nG94\nF6000\nM30\n",
            out.sections[1].command().len() + 1
        );
        assert!(job.program.ends_with(&expected), "{}", job.program);
        let data = |n: usize| -> Vec<Vec<String>> {
            let text = &job.streams[n].text;
            text.lines().filter(|l| !l.starts_with('#')).map(|l| l.split(' ').map(String::from).collect()).collect()
        };
        assert!(job.streams[0].text.contains("\n# columns: x y z s active feed d0 d1 d2 a0\n"));
        // s, d0, d1, d2, a0 of each row: M62/M63/M67 from the row after their instant (the
        // next dense block's first step), M64/M65 and S at it, the queued M62 P2 at row 1.
        let cut = data(0);
        assert_eq!(cut.len(), rows);
        for (k, r) in cut.iter().enumerate() {
            let at = |from: usize, before: &str, after: &str| if k >= from { after.to_string() } else { before.into() };
            let want = [
                at(later, "=", "2000"),
                at(on + 1, "=", "1"),
                if k >= later { "0".into() } else { at(on, "=", "1") },
                at(1, "=", "1"),
                at(later + 1, "=", "2.5"),
            ];
            assert_eq!(r[3..4].iter().chain(&r[6..]).cloned().collect::<Vec<_>>(), want, "row {k}");
        }
        // The dense rapid after the cut takes the queued M63 P0 with its first step.
        assert!(job.streams[1].text.contains("\n# columns: x y z s active feed d0\n"));
        let rapid = data(1);
        assert_eq!(rapid[0][6], "=");
        assert!(rapid[1..].iter().all(|r| r[6] == "0"));
    }

    #[test]
    fn refuses_what_a_stream_does_not_carry() {
        let src = "G21 G90\nG0 X0 Y0\nG1 X1 F6000\nM62 P4\nG1 X2\nM30\n";
        let diags = post(src).unwrap_err();
        assert_eq!(diags.len(), 1);
        assert_eq!(
            diags[0].message,
            "`M62 P4` along a streamed cut: P names digital output 4, and the LinuxCNC configuration streams digital outputs 0-3"
        );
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
