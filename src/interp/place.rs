//! Where the text of each block goes in the output: a passthrough block before or after a
//! section, or its parts among the section's dense blocks (SPEC.md "Clean dense sections").

use super::state::{Effect, Interp};
use super::{Inline, InlinePass, Item, Move, OutputMode, Pass, Section};
use crate::diag::Span;
use crate::syntax::Block;

impl Interp<'_> {
    /// Places a block's text and moves: a passthrough before, inline in, or after a section.
    pub(super) fn emit(&mut self, b: &Block, text: &str, e: &mut Effect) {
        if e.mv.is_none() && e.consumed {
            let rest = remainder(text, b.span.start, e.motion_spans.sorted());
            if rest.trim().is_empty() {
                if e.stop {
                    self.close_section();
                }
            } else if e.stop || e.stop_after {
                self.stop_pass(b.line, &rest);
            } else {
                let spans = e.motion_spans.sorted();
                self.non_stop(b, text, rest, spans);
            }
            return;
        }
        let spans = e.motion_spans.sorted();
        if let Some(mv) = e.mv.as_ref().filter(|m| m.feed != super::Feed::Rapid).cloned() {
            self.trace_move(&mv, [false; crate::AXES]);
        }
        let Some(mv) = e.mv.take() else {
            if e.stop || e.stop_after {
                self.stop_pass(b.line, text);
            } else {
                // A zero-length move passes its words (SPEC.md: dropped where they have no
                // effect) and, where a section goes on after it, nothing of its motion.
                self.non_stop(b, text, text.to_string(), spans);
            }
            return;
        };
        let mut rest = !blank_outside(text, b.span.start, spans);
        if let Some(comment) = e.rapid_comment.take() {
            // A dense rapid: its text as a comment, then what of it is not motion (an N alone
            // is not worth a line: the comment holds it).
            self.close_section();
            self.items.push(Item::Pass(Pass { text: comment, line: b.line }));
            let numbered: Vec<Span> = spans.iter().copied().chain(b.number.map(|n| n.span)).collect();
            rest &= !blank_outside(text, b.span.start, &sorted(numbered));
        }
        let remainder_pass = || Pass { text: remainder(text, b.span.start, spans), line: b.line };
        if e.stop || e.stop_after {
            if e.stop {
                self.close_section();
                if rest {
                    self.items.push(Item::Pass(remainder_pass()));
                }
            }
            self.push_move(mv);
            if e.stop_after {
                self.close_section();
                if rest && !e.stop {
                    self.items.push(Item::Pass(remainder_pass()));
                }
            }
            return;
        }
        self.push_move(mv);
        if rest {
            let n = self.section.as_ref().map_or(1, |s| s.moves.len());
            self.place(Inside::of(b, text, spans), n - 1, n, b.line);
        }
    }

    pub(super) fn push_move(&mut self, m: Move) {
        let start = m.curve.start_point();
        let end = m.curve.end_point();
        if self.section.is_none() {
            self.section = Some(Section {
                start,
                moves: Vec::new(),
                inline: Vec::new(),
                output: OutputMode {
                    inch: self.inch,
                    dense_mm: self.inch && self.options.dialect != super::Dialect::Fanuc,
                    incremental: self.incremental,
                    inverse_time: self.inverse_time,
                    feed: None,
                },
            });
        }
        let feed = self.feed_in_units();
        let done = self.section.as_ref().map_or(0, |s| s.moves.len());
        let mut pending = std::mem::take(&mut self.pending);
        for p in pending.drain(..) {
            self.place(p.inside, done, done, p.pass.line);
        }
        self.pending = pending;
        let Some(s) = &mut self.section else { return };
        s.output.feed = feed;
        s.moves.push(m);
        self.pos = [end.x, end.y, end.z];
        self.machine_known = true;
    }

    /// A block that does not stop the machine: `verbatim` is its text as a passthrough block
    /// (without the `cut` words its motion consumed, where a NURBS took them). Inside a section
    /// it waits for the next move, which takes what may stand inside; at the section's end it
    /// passes through as it stands.
    pub(super) fn non_stop(&mut self, b: &Block, text: &str, verbatim: String, cut: &[Span]) {
        let pass = Pass { text: verbatim, line: b.line };
        if self.section.is_some() {
            let inside = Inside::of(b, text, cut);
            self.pending.push(Pending { pass, inside });
        } else {
            self.items.push(Item::Pass(pass));
        }
    }

    /// Places the parts of a block that falls inside the open section: `instant` is the number
    /// of moves done when it takes effect, `comment_at` where its comments go.
    fn place(&mut self, inside: Inside, instant: usize, comment_at: usize, line: u32) {
        let Some(s) = &mut self.section else { return };
        let mut push =
            |after_moves, text, kind| s.inline.push(InlinePass { after_moves, pass: Pass { text, line }, kind });
        if let Some(o) = inside.output {
            push(instant, o, Inline::Line);
        }
        if let Some(v) = inside.spindle {
            push(instant, v, Inline::Spindle);
        }
        if let Some(c) = inside.comment {
            push(comment_at, c, Inline::Line);
        }
        if let Some(r) = inside.rest {
            let pass = Pass { text: r, line };
            // The words of the move that opens the section go before it, the others after it.
            if instant == 0 { self.items.push(Item::Pass(pass)) } else { self.deferred.push(pass) }
        }
    }

    /// A block that stops the machine, passed through as `text` after the open section.
    pub(super) fn stop_pass(&mut self, line: u32, text: &str) {
        self.close_section();
        self.items.push(Item::Pass(Pass { text: text.to_string(), line }));
    }

    /// Ends the open section: out go the section, the words deferred to after it, then the
    /// blocks read after its last move, as they stand.
    pub(super) fn close_section(&mut self) {
        if let Some(s) = self.section.take() {
            self.items.push(Item::Section(s));
        }
        for p in self.deferred.drain(..) {
            self.items.push(Item::Pass(p));
        }
        for p in self.pending.drain(..) {
            self.items.push(Item::Pass(p.pass));
        }
    }

    /// The text after the program end, line by line, passed through unread.
    pub(super) fn tail(&mut self, last: u32, tail: Span) {
        let tail = self.text(tail);
        for (line, l) in (last + 1..).zip(tail.split_inclusive('\n')) {
            let l = l.strip_suffix('\n').unwrap_or(l);
            let l = l.strip_suffix('\r').unwrap_or(l);
            self.items.push(Item::Pass(Pass { text: l.to_string(), line }));
        }
    }
}

/// LinuxCNC's motion-synchronised outputs (M62-M65 digital, M67/M68 analog): they take effect
/// with the next motion and do not stop the machine.
pub(super) fn synced_output(m: u32) -> bool {
    matches!(m, 62..=65 | 67 | 68)
}

/// A block read inside the open section, waiting for the next move.
pub(super) struct Pending {
    /// Its text as a passthrough block, should the section end first.
    pass: Pass,
    inside: Inside,
}

/// The parts of a block inside a section (SPEC.md "Clean dense sections").
#[derive(Default)]
struct Inside {
    /// Its comments, on a line of their own.
    comment: Option<String>,
    /// Its S word, to ride on the dense block at its instant.
    spindle: Option<String>,
    /// Its motion-synchronised output, on a line of its own (`M62 P1`, `M67 E0 Q50`).
    output: Option<String>,
    /// Its other words (with its N number), written before or after the section. F is left
    /// out: the feed in force is restored after the section.
    rest: Option<String>,
}

impl Inside {
    /// The parts of block `b` (text `text`) whose `cut` words its motion consumed.
    fn of(b: &Block, text: &str, cut: &[Span]) -> Inside {
        let base = b.span.start;
        let word_text = |s: Span| text.get(s.start - base..s.end - base).unwrap_or("");
        let mut inside = Inside::default();
        if !b.comments.is_empty() {
            let words: Vec<Span> = b.words.iter().map(|w| w.span).chain(b.number.map(|n| n.span)).collect();
            let c = remainder(text, base, &words);
            let c = c.trim_start_matches(['/', ' ', '\t']);
            if !c.is_empty() {
                inside.comment = Some(c.to_string());
            }
        }
        let value = |l: u8| b.words.iter().find(|w| w.letter == l).map(|w| w.value);
        let number = |letter: char, v: f64| {
            let mut t = String::from(letter);
            crate::emit::push_shortest(&mut t, v);
            t
        };
        let output = b.words.iter().find_map(|w| {
            let m = (w.letter == b'M').then(|| w.code().unwrap_or(0) / 10).filter(|&m| synced_output(m))?;
            let mut t = format!("M{m}");
            let args: &[u8] = if m >= 67 { b"EQ" } else { b"P" };
            for &l in args {
                if let Some(v) = value(l) {
                    t.push(' ');
                    t.push_str(&number(l as char, v));
                }
            }
            Some(t)
        });
        let output_words: &[u8] = if output.is_some() { b"MPEQ" } else { b"" };
        inside.output = output;
        inside.spindle =
            b.words.iter().find(|w| w.letter == b'S' && !cut.contains(&w.span)).map(|w| number('S', w.value));
        let mut rest = String::new();
        for w in &b.words {
            if cut.contains(&w.span) || matches!(w.letter, b'S' | b'F') || output_words.contains(&w.letter) {
                continue;
            }
            if rest.is_empty() {
                if let Some(n) = b.number {
                    rest.push_str(word_text(n.span));
                    rest.push(' ');
                }
            } else {
                rest.push(' ');
            }
            rest.push_str(word_text(w.span));
        }
        inside.rest = (!rest.is_empty()).then_some(rest);
        inside
    }
}

fn sorted(mut spans: Vec<Span>) -> Vec<Span> {
    spans.sort();
    spans
}

/// True when the text outside the (sorted) spans is only blanks.
fn blank_outside(text: &str, base: usize, spans: &[Span]) -> bool {
    let mut at = 0;
    // A leading `/` (block delete, switch off) alone is not worth a passthrough line.
    let blank = |s: &str| s.bytes().all(|c| c == b' ' || c == b'\t' || c == b'/');
    for s in spans {
        let (a, b) = (s.start.saturating_sub(base).min(text.len()), s.end.saturating_sub(base).min(text.len()));
        if a >= at {
            if !blank(text.get(at..a).unwrap_or("")) {
                return false;
            }
            at = b;
        }
    }
    blank(text.get(at..).unwrap_or(""))
}

/// The text of a block with the given word spans cut out (absolute spans, `base` the line's
/// offset), without blanks at its ends.
pub(super) fn remainder(text: &str, base: usize, cut: &[Span]) -> String {
    let mut spans: Vec<Span> = cut.to_vec();
    spans.sort();
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for s in spans {
        let (a, b) = (s.start.saturating_sub(base).min(text.len()), s.end.saturating_sub(base).min(text.len()));
        if a >= at {
            out.push_str(text.get(at..a).unwrap_or(""));
            at = b;
        }
    }
    out.push_str(text.get(at..).unwrap_or(""));
    // The cut words leave their separating blanks behind at the ends: `G17 G3 X1 I1` keeps
    // `G17`, not `G17     `.
    let kept = out.trim();
    if kept.len() == out.len() { out } else { kept.to_string() }
}
