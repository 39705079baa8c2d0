//! The digital and analog outputs along a stream (LinuxCNC's M62-M65 and M67/M68): the sample
//! at which each takes effect, the stream's columns that carry them, and the immediate lines
//! that leave LinuxCNC's own outputs where the stream leaves them.
//!
//! LinuxCNC's G-code manual ("M62 to M65", "M67 Synchronized Analog Output", "M68"): M62, M63
//! and M67 are queued and change the output "at the beginning of the next motion command"
//! (its planner, tp.c, toggles them in the servo period that makes the first step of that
//! motion); M64, M65 and M68 happen "immediately as they are received by the motion
//! controller" (the task waits for the motion before them to finish). Along a stream the
//! instant of a line inside the section is sample d (the machine at the end of the moves
//! before it; the next dense block starts there): a synchronised output takes effect at row
//! d + 1, the next dense block's first step, an immediate one at row d. A synchronised output
//! set before the section and not yet taken by a motion (the usual `M62 P0` before a cut) is
//! taken by the section's first dense block: row 1; the job then leaves it out of LinuxCNC's
//! queue (its words become a comment), where a catch-up `G0` of zero length (a closed contour)
//! would leave it for the next motion after the stream (seen on LinuxCNC).

use std::ops::Range;

use super::config::{ANALOG_OUTPUTS, DIGITAL_OUTPUTS};
use crate::emit::push_shortest;
use crate::syntax::{self, Word};

/// One output a line sets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Output {
    /// Digital (M62-M65 P..) or analog (M67/M68 E.. Q..).
    pub digital: bool,
    pub index: usize,
    /// 1 or 0 for a digital output, Q for an analog one.
    pub value: f64,
    /// Synchronised with motion (M62, M63, M67), else immediate (M64, M65, M68).
    pub synced: bool,
}

impl Output {
    /// The stream column's name: `d0`, `a1`.
    pub fn column(&self) -> String {
        format!("{}{}", if self.digital { 'd' } else { 'a' }, self.index)
    }

    /// Its words, as LinuxCNC's manual writes them (`M62 P0`, `M67 E1 Q2.5`).
    pub fn text(&self) -> String {
        let mut t = if self.digital {
            let m = match (self.synced, self.value != 0.0) {
                (true, true) => 62,
                (true, false) => 63,
                (false, true) => 64,
                (false, false) => 65,
            };
            format!("M{m} P{}", self.index)
        } else {
            format!("M6{} E{} Q", if self.synced { 7 } else { 8 }, self.index)
        };
        if !self.digital {
            push_shortest(&mut t, self.value);
        }
        t
    }

    /// The immediate line that sets it to `value` in LinuxCNC (M64/M65 P.., M68 E.. Q..).
    fn immediate(digital: bool, index: usize, value: f64) -> String {
        if digital {
            format!("M6{} P{index}\n", if value != 0.0 { 4 } else { 5 })
        } else {
            let mut q = String::new();
            push_shortest(&mut q, value);
            format!("M68 E{index} Q{q}\n")
        }
    }
}

/// An output a line sets (a refusal where the stream cannot carry it) and the byte ranges of
/// its words in the line, its M word first.
pub type Found = (Result<Output, String>, Vec<Range<usize>>);

/// The outputs the block on `line` sets, and whether the block moves the machine (its outputs
/// then come first: LinuxCNC's order of execution sets them before the block's motion).
pub fn read_line(line: &str) -> (Vec<Found>, bool) {
    let (program, _) = syntax::parse(line);
    let Some(b) = program.blocks.first() else { return (Vec::new(), false) };
    let value = |l: u8| b.words.iter().find(|w| w.letter == l).map(|w| w.value);
    let span = |w: &Word| w.span.start..w.span.end;
    let outputs = b
        .words
        .iter()
        .filter_map(|w| {
            let o = output(w, &value)?;
            let args: &[u8] = if w.value < 66.5 { b"P" } else { b"EQ" };
            let words =
                std::iter::once(span(w)).chain(b.words.iter().filter(|a| args.contains(&a.letter)).map(span)).collect();
            Some((o, words))
        })
        .collect();
    let code = |w: &Word, c: u32| w.letter == b'G' && w.code() == Some(c);
    let owner = b.words.iter().any(|w| [100, 520, 920, 431].iter().any(|&c| code(w, c)));
    let home = b.words.iter().any(|w| code(w, 280) || code(w, 300));
    let axes = b.words.iter().any(|w| b"XYZABCUVW".contains(&w.letter));
    (outputs, home || (axes && !owner))
}

/// The output an M word sets, if it is one of M62-M65, M67, M68.
fn output(w: &Word, value: &dyn Fn(u8) -> Option<f64>) -> Option<Result<Output, String>> {
    let m = (w.letter == b'M').then(|| w.code().filter(|c| c % 10 == 0).map(|c| c / 10)).flatten()?;
    if !matches!(m, 62..=65 | 67 | 68) {
        return None;
    }
    let digital = m <= 65;
    let (letter, count) = if digital { (b'P', DIGITAL_OUTPUTS) } else { (b'E', ANALOG_OUTPUTS) };
    let kind = if digital { "digital" } else { "analog" };
    let check = || {
        let n = value(letter).ok_or(format!("M{m} without its {} word", letter as char))?;
        if n < 0.0 || n.fract() != 0.0 || n >= count as f64 {
            return Err(format!(
                "{} names {kind} output {n}, and the LinuxCNC configuration streams {kind} outputs 0-{}",
                letter as char,
                count - 1
            ));
        }
        let v = if digital {
            f64::from(u8::from(matches!(m, 62 | 64)))
        } else {
            value(b'Q').ok_or(format!("M{m} without its Q word (the value)"))?
        };
        Ok(Output { digital, index: n as usize, value: v, synced: matches!(m, 62 | 63 | 67) })
    };
    Some(check())
}

/// The synchronised outputs set since the controller's last motion, which LinuxCNC applies at
/// the start of the next one: read from the program's lines outside the streams, taken by
/// the next stream.
#[derive(Default)]
pub struct Waiting(Vec<Queued>);

/// A synchronised output queued before a stream, and where its words stand in the job's text.
#[derive(Clone, Debug, PartialEq)]
pub struct Queued {
    pub output: Output,
    words: Vec<Range<usize>>,
}

impl Waiting {
    /// Reads `line`, which stands at byte `at` of the job's text.
    pub fn read(&mut self, line: &str, at: usize) {
        let (outputs, moves) = read_line(line);
        // An output beyond the configuration's is not streamed: LinuxCNC's own pin, as it sets it.
        for (o, words) in outputs {
            if let Ok(output) = o.map_err(|_| ()).and_then(|o| if o.synced { Ok(o) } else { Err(()) }) {
                let words = words.into_iter().map(|r| r.start + at..r.end + at).collect();
                self.0.push(Queued { output, words });
            }
        }
        if moves {
            self.0.clear();
        }
    }

    pub fn take(&mut self) -> Vec<Queued> {
        std::mem::take(&mut self.0)
    }
}

/// Makes the words of the `queued` outputs in `text` a comment (`(M62 P0: stream 3)`): stream
/// `n` plays them, LinuxCNC's queue must not keep them.
pub fn into_comments(text: &mut String, queued: &[Queued], n: usize) {
    let mut edits: Vec<(Range<usize>, String)> = Vec::new();
    for q in queued {
        for (i, r) in q.words.iter().enumerate() {
            if i == 0 {
                edits.push((r.clone(), format!("({}: stream {n})", q.output.text())));
            } else {
                // An argument word goes with the blank before it.
                let blank = r.start > 0 && matches!(text.as_bytes()[r.start - 1], b' ' | b'\t');
                edits.push((r.start - usize::from(blank)..r.end, String::new()));
            }
        }
    }
    edits.sort_by_key(|e| std::cmp::Reverse(e.0.start));
    for (r, with) in edits {
        text.replace_range(r, &with);
    }
}

/// The outputs along one stream: each change at its row, in program order.
pub struct Along {
    /// (digital, index) of each column, digital first, by index.
    columns: Vec<(bool, usize)>,
    /// (row, column, value), by row, program order kept within a row.
    changes: Vec<(usize, usize, f64)>,
    next: usize,
    /// Each column's value at the current row (`None`: the one in force when the stream starts).
    now: Vec<Option<f64>>,
}

impl Along {
    /// `changes`: each output with the row it takes effect at, in program order.
    pub fn new(changes: &[(usize, Output)]) -> Along {
        let mut columns: Vec<(bool, usize)> = changes.iter().map(|(_, o)| (!o.digital, o.index)).collect();
        columns.sort();
        columns.dedup();
        let columns: Vec<(bool, usize)> = columns.into_iter().map(|(analog, i)| (!analog, i)).collect();
        let mut changes: Vec<(usize, usize, f64)> = changes
            .iter()
            .map(|&(row, o)| (row, columns.iter().position(|&c| c == (o.digital, o.index)).unwrap(), o.value))
            .collect();
        changes.sort_by_key(|c| c.0);
        let now = vec![None; columns.len()];
        Along { columns, changes, next: 0, now }
    }

    /// The columns' names, each with a space before it (` d0 a0`).
    pub fn header(&self) -> String {
        self.columns.iter().map(|&(d, i)| format!(" {}{i}", if d { 'd' } else { 'a' })).collect()
    }

    /// Appends row `k`'s values (rows in order), each with a space before it.
    pub fn push_row(&mut self, text: &mut String, k: usize) {
        while let Some(&(_, c, v)) = self.changes.get(self.next).filter(|c| c.0 <= k) {
            self.now[c] = Some(v);
            self.next += 1;
        }
        for v in &self.now {
            text.push(' ');
            match v {
                Some(v) => push_shortest(text, *v),
                None => text.push('='),
            }
        }
    }

    /// The immediate lines that set LinuxCNC's outputs to the stream's last values (after
    /// every change has been pushed).
    pub fn hand_over(&self) -> String {
        let last = |c: usize| self.changes.iter().rev().find(|ch| ch.1 == c).map(|ch| ch.2);
        let mut out = String::new();
        for (c, &(digital, index)) in self.columns.iter().enumerate() {
            if let Some(v) = last(c) {
                out.push_str(&Output::immediate(digital, index, v));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn out(digital: bool, index: usize, value: f64, synced: bool) -> Output {
        Output { digital, index, value, synced }
    }

    #[test]
    fn lines_read_as_linuxcnc_executes_them() {
        let check = |line: &str, outputs: &[Output], moves: bool| {
            let (o, m) = read_line(line);
            assert_eq!(o.into_iter().map(|(o, _)| o.unwrap()).collect::<Vec<_>>(), outputs, "{line}");
            assert_eq!(m, moves, "{line}");
        };
        check("M62 P0 (gate on)", &[out(true, 0, 1.0, true)], false);
        check("n10 m63 p3", &[out(true, 3, 0.0, true)], false);
        check("M64 P1", &[out(true, 1, 1.0, false)], false);
        check("M65 P1", &[out(true, 1, 0.0, false)], false);
        check("M67 E0 Q2.5", &[out(false, 0, 2.5, true)], false);
        check("M68 E3 Q-1", &[out(false, 3, -1.0, false)], false);
        check("G0 X5 M62 P2", &[out(true, 2, 1.0, true)], true);
        for (line, moves) in [("G28", true), ("G30 Z1", true), ("G53 G0 Z0", true), ("G92 X0", false)] {
            check(line, &[], moves);
        }
        for (line, moves) in [("G10 L2 P1 X1", false), ("G28.1", false), ("M3 S100", false), ("(X1)", false)] {
            check(line, &[], moves);
        }
        let refused = |line: &str| read_line(line).0.into_iter().next().unwrap().0.unwrap_err();
        assert_eq!(
            refused("M62 P4"),
            "P names digital output 4, and the LinuxCNC configuration streams digital outputs 0-3"
        );
        assert_eq!(refused("M62"), "M62 without its P word");
        assert_eq!(refused("M67 E1"), "M67 without its Q word (the value)");
        assert!(refused("M68 E0.5 Q1").starts_with("E names analog output 0.5"));
    }

    #[test]
    fn waiting_outputs_are_taken_by_the_next_motion() {
        let mut w = Waiting::default();
        let mut text = String::new();
        let read = |w: &mut Waiting, text: &mut String, lines: &[&str]| {
            for line in lines {
                w.read(line, text.len());
                text.push_str(line);
                text.push('\n');
            }
        };
        read(&mut w, &mut text, &["M62 P0", "M64 P1", "G4 P1", "N5 M67 (power) E0 Q3 (laser)"]);
        let q = w.take();
        let outputs: Vec<Output> = q.iter().map(|q| q.output).collect();
        assert_eq!(outputs, [out(true, 0, 1.0, true), out(false, 0, 3.0, true)]);
        into_comments(&mut text, &q, 1);
        assert_eq!(text, "(M62 P0: stream 1)\nM64 P1\nG4 P1\nN5 (M67 E0 Q3: stream 1) (power) (laser)\n");
        read(&mut w, &mut text, &["M62 P0", "G0 X1", "M63 P1 G0 X2", "M63 P2"]);
        assert_eq!(w.take().iter().map(|q| q.output).collect::<Vec<_>>(), [out(true, 2, 0.0, true)]);
        assert_eq!(w.take(), []);
        for o in [out(true, 1, 1.0, false), out(true, 1, 0.0, true), out(false, 2, 0.5, false)] {
            assert_eq!(read_line(&o.text()).0[0].0, Ok(o), "{}", o.text());
        }
    }

    #[test]
    fn columns_rows_and_the_hand_over() {
        let mut a = Along::new(&[
            (1, out(false, 2, 1.5, true)),
            (1, out(true, 1, 1.0, true)),
            (3, out(true, 1, 0.0, false)),
            (3, out(false, 2, 0.25, true)),
            (3, out(true, 1, 1.0, true)),
        ]);
        assert_eq!(a.header(), " d1 a2");
        let mut text = String::new();
        for k in 0..5 {
            a.push_row(&mut text, k);
            text.push('\n');
        }
        // Within a row the program's order: the last change wins.
        assert_eq!(text, " = =\n 1 1.5\n 1 1.5\n 1 0.25\n 1 0.25\n");
        assert_eq!(a.hand_over(), "M64 P1\nM68 E2 Q0.25\n");
        assert_eq!(Along::new(&[]).hand_over(), "");
    }
}
