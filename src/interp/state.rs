//! The walk over the blocks: modal state, the words each block may hold, the moves it makes,
//! and where its text goes (a passthrough block, or inline in a section).

use super::arc::{ArcInput, Centre, RADIUS_TOLERANCE_MM, make_arc};
use super::spline::{Dialect, NurbsBlock, bezier};
use super::{Feed, Inline, InlinePass, Item, Move, Options, OutputMode, Pass, Section, Toolpath};
use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Line, Plane, Vec3};
use crate::syntax::codes::{self, GGroup};
use crate::syntax::{Block, Program, Word};

const GROUPS: usize = GGroup::NurbsEnd as usize + 1;
const AXIS_LETTERS: [u8; 3] = [b'X', b'Y', b'Z'];

/// The words of one block, by letter and by modal group (indices into the block's words).
struct Words<'b> {
    words: &'b [Word],
    letter: [u8; 26],
    g: [u8; GROUPS],
}

const NONE: u8 = u8::MAX;

impl<'b> Words<'b> {
    fn new(b: &'b Block) -> Self {
        let mut w = Words { words: &b.words, letter: [NONE; 26], g: [NONE; GROUPS] };
        for (i, word) in b.words.iter().enumerate().take(usize::from(NONE)) {
            let i = i as u8;
            match word.letter {
                b'G' => {
                    if let Some((group, _)) = word.code().and_then(codes::g_code) {
                        // G80 beside another motion code: the other one is the block's motion.
                        let slot = &mut w.g[group as usize];
                        if *slot == NONE || word.code() != Some(800) {
                            *slot = i;
                        }
                    }
                }
                b'M' => {}
                l if l.is_ascii_uppercase() => w.letter[(l - b'A') as usize] = i,
                _ => {}
            }
        }
        w
    }
    fn get(&self, l: u8) -> Option<Word> {
        self.words.get(usize::from(self.letter[(l - b'A') as usize])).copied()
    }
    fn has(&self, l: u8) -> bool {
        self.letter[(l - b'A') as usize] != NONE
    }
    fn g(&self, group: GGroup) -> Option<(u32, Span)> {
        self.words.get(usize::from(self.g[group as usize])).and_then(|w| w.code().map(|c| (c, w.span)))
    }
    /// The M words with their codes.
    fn ms(&self) -> impl Iterator<Item = (u32, Word)> + '_ {
        self.words.iter().filter(|w| w.letter == b'M').map(|w| (w.code().unwrap_or(0) / 10, *w))
    }
    fn has_m(&self, codes: &[u32]) -> bool {
        self.ms().any(|(c, _)| codes.contains(&c))
    }
    fn axes(&self) -> bool {
        AXIS_LETTERS.iter().any(|&l| self.has(l))
    }
    /// The first rotary axis word (A, B, C).
    fn rotary(&self) -> Option<Word> {
        [b'A', b'B', b'C'].iter().find_map(|&l| self.get(l))
    }
}

/// Word spans without allocating (a block has few words).
#[derive(Default)]
struct Spans {
    spans: [Span; 24],
    n: usize,
}

impl Spans {
    fn push(&mut self, s: Span) {
        if self.n < self.spans.len() {
            self.spans[self.n] = s;
            self.n += 1;
        }
    }
    fn sorted(&mut self) -> &[Span] {
        let s = &mut self.spans[..self.n];
        s.sort_unstable();
        s
    }
}

pub struct Interp<'a> {
    src: &'a str,
    options: &'a Options,
    pub diags: Vec<Diagnostic>,
    pub items: Vec<Item>,
    pos: [f64; 3],
    known: [bool; 3],
    warned_unknown: bool,
    inch: bool,
    incremental: bool,
    ijk_absolute: bool,
    inverse_time: bool,
    plane: Plane,
    /// Motion mode as G code times 10; `None` after G80 and at the start.
    motion: Option<u32>,
    /// The F word in force, as written (program units per minute, or 1/min under G93).
    feed_raw: Option<f64>,
    /// mm per program unit when F was read (F stays the same speed across G20/G21).
    feed_scale: f64,
    /// Modal state of the other groups (value times 10), `None` when not known.
    modal: [Option<u32>; GROUPS],
    section: Option<Section>,
    /// Blocks that do not stop the machine, read since the last move of the open section.
    pending: Vec<Pending>,
    /// What of the blocks inside the open section is written after it (SPEC.md "Clean dense
    /// sections": modal words without an effect there, kept in order).
    deferred: Vec<Pass>,
    nurbs: Option<NurbsBlock>,
    /// The P Q offsets of the previous block when it was a G5 (for a G5 without I J).
    last_g5_pq: Option<[f64; 2]>,
}

/// What one block does.
#[derive(Default)]
struct Effect {
    mv: Option<Move>,
    /// Source spans of the words the move consumes (cut from the passthrough remainder).
    motion_spans: Spans,
    /// The block stops the machine before its motion (M, T, G4, G0, mode changes...).
    stop: bool,
    /// The block stops the machine after its motion (M0, M1, M2, M30, M60).
    stop_after: bool,
    /// The block's motion words were consumed without a move yet (a NURBS block opens).
    consumed: bool,
}

impl<'a> Interp<'a> {
    pub fn new(src: &'a str, options: &'a Options) -> Self {
        let mut modal = [None; GROUPS];
        modal[GGroup::CutterComp as usize] = Some(400);
        modal[GGroup::CoordSystem as usize] = Some(540);
        modal[GGroup::LatheDiameter as usize] = Some(80);
        modal[GGroup::Polar as usize] = Some(150);
        modal[GGroup::Rotation as usize] = Some(690);
        Interp {
            src,
            options,
            diags: Vec::new(),
            items: Vec::new(),
            pos: [0.0; 3],
            known: [false; 3],
            warned_unknown: false,
            inch: false,
            incremental: false,
            ijk_absolute: false,
            inverse_time: false,
            plane: Plane::XY,
            motion: None,
            feed_raw: None,
            feed_scale: 1.0,
            modal,
            section: None,
            pending: Vec::new(),
            deferred: Vec::new(),
            nurbs: None,
            last_g5_pq: None,
        }
    }

    pub fn run(mut self, program: &Program) -> (Toolpath, Vec<Diagnostic>) {
        for b in &program.blocks {
            self.block(b);
        }
        self.finish(program.blocks.last().map_or(0, |b| b.line), program.tail)
    }

    /// Ends the program after its last block (on line `last_line`; 0 without blocks), with
    /// the text after the program end (`tail`) passed through.
    pub fn finish(mut self, last_line: u32, tail: Span) -> (Toolpath, Vec<Diagnostic>) {
        if let Some(n) = self.nurbs.take() {
            self.diags.push(Diagnostic::error(n.span, "NURBS block not finished at the end of the program"));
        }
        self.close_section();
        self.tail(last_line, tail);
        (Toolpath { items: self.items }, self.diags)
    }

    /// The F in force in the units in force (as the program would write it now).
    fn feed_in_units(&self) -> Option<f64> {
        let f = self.feed_raw?;
        Some(if self.inverse_time || self.feed_scale == self.scale() { f } else { f * self.feed_scale / self.scale() })
    }

    fn scale(&self) -> f64 {
        if self.inch { 25.4 } else { 1.0 }
    }

    fn text(&self, span: Span) -> &'a str {
        self.src.get(span.start..span.end).unwrap_or("")
    }

    fn error(&mut self, span: Span, message: impl Into<String>) {
        self.diags.push(Diagnostic::error(span, message));
    }

    /// The text after the program end, line by line, passed through unread.
    fn tail(&mut self, last: u32, tail: Span) {
        let tail = self.text(tail);
        for (line, l) in (last + 1..).zip(tail.split_inclusive('\n')) {
            let l = l.strip_suffix('\n').unwrap_or(l);
            let l = l.strip_suffix('\r').unwrap_or(l);
            self.items.push(Item::Pass(Pass { text: l.to_string(), line }));
        }
    }

    fn close_section(&mut self) {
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

    fn stop_pass(&mut self, line: u32, text: &str) {
        self.close_section();
        self.items.push(Item::Pass(Pass { text: text.to_string(), line }));
    }

    /// A block that does not stop the machine: `verbatim` is its text as a passthrough block
    /// (without the `cut` words its motion consumed, where a NURBS took them). Inside a section
    /// it waits for the next move, which takes what may stand inside; at the section's end it
    /// passes through as it stands.
    fn non_stop(&mut self, b: &Block, verbatim: String, cut: &[Span]) {
        let pass = Pass { text: verbatim, line: b.line };
        if self.section.is_some() {
            let inside = Inside::of(b, self.text(b.span), cut);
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

    pub fn block(&mut self, b: &Block) {
        let text = self.text(b.span);
        if b.percent || (b.deleted && self.options.block_delete) {
            self.stop_pass(b.line, text);
            return;
        }
        let w = Words::new(b);
        if self.nurbs.is_some() && self.nurbs_continue(b, &w, text) {
            return;
        }
        if b.words.is_empty() {
            self.non_stop(b, text.to_string(), &[]);
            return;
        }
        if b.words.iter().all(|w| w.letter == b'O') {
            self.stop_pass(b.line, text);
            return;
        }
        let was_g5 = self.last_g5_pq.take();
        let mut e = Effect::default();
        match self.effect(b, &w, was_g5, &mut e) {
            Ok(()) => self.emit(b, text, &mut e),
            Err(d) => self.diags.push(d),
        }
    }

    /// Places a block's text and moves: a passthrough before, inline in, or after a section.
    fn emit(&mut self, b: &Block, text: &str, e: &mut Effect) {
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
                self.non_stop(b, rest, spans);
            }
            return;
        }
        let spans = e.motion_spans.sorted();
        let Some(mv) = e.mv.take() else {
            if e.stop || e.stop_after {
                self.stop_pass(b.line, text);
            } else {
                // A zero-length move passes its words (SPEC.md: dropped where they have no
                // effect) and, where a section goes on after it, nothing of its motion.
                self.non_stop(b, text.to_string(), spans);
            }
            return;
        };
        let rest = !blank_outside(text, b.span.start, spans);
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

    fn push_move(&mut self, m: Move) {
        let start = m.curve.start_point();
        let end = m.curve.end_point();
        if self.section.is_none() {
            self.section = Some(Section {
                start,
                moves: Vec::new(),
                inline: Vec::new(),
                output: OutputMode {
                    inch: self.inch,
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
    }

    /// Warns once when a feed move moves an axis from a position the program never set.
    fn check_known(&mut self, span: Span, moved: [bool; 3]) {
        if (0..3).all(|a| self.known[a] || !moved[a]) {
            return;
        }
        if !self.warned_unknown {
            self.warned_unknown = true;
            let names: Vec<String> = (0..3)
                .filter(|&a| !self.known[a] && moved[a])
                .map(|a| format!("{}={}", AXIS_LETTERS[a] as char, self.pos[a] / self.scale()))
                .collect();
            self.diags.push(
                Diagnostic::warning(span, format!("feed move from a position the program has not set (assumed {})", names.join(" ")))
                    .with_hint("program a G0 to the start point first; work and tool offsets, G28 and G53 leave the position unknown"),
            );
        }
        for (known, moved) in self.known.iter_mut().zip(moved) {
            *known |= moved;
        }
    }

    /// The axes a block moves: its axis words, and the plane's axes for arcs and splines.
    fn moved_axes(&self, w: &Words, motion: u32) -> [bool; 3] {
        let mut moved = AXIS_LETTERS.map(|l| w.has(l));
        if motion != 10 {
            let (u, v, _) = self.plane.axes();
            moved[u] = true;
            moved[v] = true;
        }
        moved
    }

    fn mark_unknown(&mut self, w: &Words) {
        let given: Vec<usize> = (0..3).filter(|&a| w.has(AXIS_LETTERS[a])).collect();
        if given.is_empty() {
            self.known = [false; 3];
        } else {
            for a in given {
                self.known[a] = false;
            }
        }
    }

    /// The end point of a move from the axis words, mm absolute.
    fn target(&self, w: &Words) -> [f64; 3] {
        let s = self.scale();
        let mut t = self.pos;
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if let Some(word) = w.get(l) {
                t[a] = if self.incremental { self.pos[a] + word.value * s } else { word.value * s };
            }
        }
        t
    }

    fn set_known(&mut self, w: &Words) {
        if self.incremental {
            return;
        }
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if w.has(l) {
                self.known[a] = true;
            }
        }
    }

    /// Which words the block's codes use; an error names the first word nothing uses.
    fn check_words(&self, w: &Words, motion: Option<u32>, axes_owner: bool) -> Result<(), Diagnostic> {
        let non_modal = w.g(GGroup::NonModal).map(|g| g.0);
        let any_m = w.ms().next().is_some();
        let path = w.g(GGroup::PathControl).map(|g| g.0);
        let arc = matches!(motion, Some(20) | Some(30));
        let err = |l: u8, what: &str| {
            let word = w.get(l).expect("checked letter");
            Err(Diagnostic::error(word.span, format!("{} word with no {what} that uses it", l as char)))
        };
        if (w.axes() || w.rotary().is_some()) && !axes_owner && motion.is_none() {
            let word = AXIS_LETTERS.iter().find_map(|&l| w.get(l)).or(w.rotary()).expect("an axis");
            return Err(Diagnostic::error(
                word.span,
                format!("{} word with no motion mode in force (G80 or none yet)", word.letter as char),
            )
            .with_hint("write G0 or G1 before the coordinates"));
        }
        if w.has(b'E') && !w.has_m(&[66, 67, 68]) {
            return Err(Diagnostic::error(w.get(b'E').expect("E").span, "E word with no M code that uses it")
                .with_hint("printer extrusion (E) is not supported"));
        }
        if w.has(b'D') {
            return err(b'D', "G code");
        }
        if w.has(b'H') && w.g(GGroup::ToolLength).is_none() && !any_m {
            return err(b'H', "G code");
        }
        let nurbs = matches!(motion, Some(52) | Some(62));
        if w.has(b'L') && !(non_modal == Some(100) || motion == Some(52) || w.has_m(&[66])) {
            return err(b'L', "G code");
        }
        let p_users =
            matches!(non_modal, Some(40) | Some(100)) || path == Some(640) || arc || nurbs || motion == Some(50);
        if w.has(b'P') && !p_users && !any_m {
            return err(b'P', "G code");
        }
        if w.has(b'Q') && !(path == Some(640) || motion == Some(50) || motion == Some(62) || any_m) {
            return err(b'Q', "G code");
        }
        if w.has(b'R') {
            if path.is_some() && w.has_m(&[19]) {
                return Err(Diagnostic::error(
                    w.get(b'R').expect("R").span,
                    "R word is ambiguous on a line with both G64 and M19 - use separate lines",
                ));
            }
            if !(arc || motion == Some(62) || non_modal == Some(100) || path == Some(640) || w.has_m(&[19])) {
                return err(b'R', "G code");
            }
        }
        for l in [b'I', b'J', b'K'] {
            let used = arc || (l != b'K' && matches!(motion, Some(50) | Some(51))) || (l == b'K' && motion == Some(62));
            if w.has(l) && !used {
                return err(l, "G code");
            }
        }
        Ok(())
    }

    /// Applies the block to the modal state and makes its moves, in LinuxCNC's order of execution.
    fn effect(&mut self, b: &Block, w: &Words, was_g5: Option<[f64; 2]>, e: &mut Effect) -> Result<(), Diagnostic> {
        let non_modal = w.g(GGroup::NonModal);
        let axes_owner = matches!(non_modal, Some((100 | 280 | 300 | 520 | 920, _)));
        let block_motion = w.g(GGroup::Motion);
        let moving_words = w.axes() || w.rotary().is_some() || [b'I', b'J', b'K', b'R'].iter().any(|&l| w.has(l));
        let motion = match block_motion {
            Some((800, _)) => None,
            Some((c, _)) => Some(c),
            None if moving_words && !axes_owner => self.motion,
            None => self.motion.filter(|_| false),
        };
        let motion_for_words = if axes_owner && block_motion.is_none() { None } else { motion };
        self.check_words(w, motion_for_words, axes_owner)?;
        if let Some(span) = w.g(GGroup::NurbsEnd).map(|g| g.1) {
            return Err(Diagnostic::error(span, "G5.3 without a G5.2 NURBS block to end"));
        }
        // Modes first: the F word is read in the units in force after this block's G20/G21.
        if let Some((c, _)) = w.g(GGroup::Units) {
            let inch = c == 200;
            e.stop |= inch != self.inch;
            self.inch = inch;
        }
        if let Some((c, _)) = w.g(GGroup::FeedMode) {
            e.stop = true;
            self.inverse_time = c == 930;
        }
        if let Some((c, _)) = w.g(GGroup::Distance) {
            let inc = c == 910;
            e.stop |= inc != self.incremental;
            self.incremental = inc;
        }
        if let Some((c, _)) = w.g(GGroup::ArcDistance) {
            let abs = c == 901;
            e.stop |= abs != self.ijk_absolute;
            self.ijk_absolute = abs;
        }
        if let Some((c, _)) = w.g(GGroup::Plane) {
            let plane = match c {
                170 => Plane::XY,
                180 => Plane::ZX,
                _ => Plane::YZ,
            };
            e.stop |= plane != self.plane;
            self.plane = plane;
        }
        for group in [
            GGroup::CutterComp,
            GGroup::CoordSystem,
            GGroup::PathControl,
            GGroup::SpindleMode,
            GGroup::LatheDiameter,
            GGroup::Polar,
            GGroup::Rotation,
            GGroup::ReturnMode,
        ] {
            if let Some((c, _)) = w.g(group) {
                if self.modal[group as usize] != Some(c) {
                    e.stop = true;
                    if group == GGroup::CoordSystem {
                        self.known = [false; 3];
                    }
                }
                self.modal[group as usize] = Some(c);
            }
        }
        if w.g(GGroup::ToolLength).is_some() {
            e.stop = true;
            self.known[2] = false;
        }
        if let Some(f) = w.get(b'F') {
            self.feed_raw = Some(f.value);
            self.feed_scale = self.scale();
        }
        e.stop |= w.has(b'T');
        for (code, word) in w.ms() {
            if matches!(code, 0 | 1 | 2 | 30 | 60) {
                e.stop_after = true;
            } else if !synced_output(code) {
                e.stop = true;
            }
            if code == 99 {
                self.diags.push(
                    Diagnostic::warning(word.span, "M99 outside a subprogram: passed through")
                        .with_hint("a Fanuc control restarts the program at M99; end it with M30 instead"),
                );
            }
        }
        if let Some((c, span)) = non_modal {
            e.stop = true;
            self.non_modal(c, span, w)?;
        }
        let mut mode_changed = false;
        if let Some((c, _)) = block_motion {
            let m = if c == 800 { None } else { Some(c) };
            mode_changed = m != self.motion;
            self.motion = m;
        }
        // A new motion mode stops the machine only when the block does not move with it.
        let Some(motion) = motion else {
            e.stop |= mode_changed;
            return Ok(());
        };
        if axes_owner || !(moving_words || matches!(motion, 52 | 62)) {
            e.stop |= mode_changed;
            return Ok(());
        }
        if motion == 0 {
            e.stop = true;
            let t = self.target(w);
            self.pos = t;
            if matches!(non_modal, Some((530, _))) {
                self.mark_unknown(w);
            } else {
                self.set_known(w);
            }
            return Ok(());
        }
        if let Some(r) = w.rotary() {
            return Err(Diagnostic::error(
                r.span,
                format!(
                    "rotary axis word {} in a feed move: rotary axes are not supported yet",
                    self.text(r.span).trim()
                ),
            )
            .with_hint("rotary words pass through only in G0 and other blocks that do not cut"));
        }
        if matches!(non_modal, Some((530, _))) {
            return Err(Diagnostic::error(
                non_modal.expect("G53").1,
                "feed moves in machine coordinates (G53 with G1, G2, G3) are not supported",
            )
            .with_hint("use G53 only with G0"));
        }
        if let Some((_, span)) = block_motion {
            e.motion_spans.push(span);
        }
        for l in [b'X', b'Y', b'Z', b'I', b'J', b'K', b'R', b'P', b'Q', b'L', b'F'] {
            if let Some(word) = w.get(l) {
                e.motion_spans.push(word.span);
            }
        }
        match motion {
            52 | 62 => {
                self.nurbs_open(b, w, motion)?;
                e.consumed = true;
            }
            _ => {
                let curve = self.curve(w, motion, was_g5)?;
                let feed = self.feed(w, b.span, motion)?;
                self.check_known(b.span, self.moved_axes(w, motion));
                self.set_known(w);
                // A zero-length move under G93 is a dwell of its programmed duration (a dense
                // program repeats a point while an axis holds still): it keeps its block.
                let timed = matches!(feed, Feed::InverseTime { .. });
                let zero = matches!(&curve, Curve::Line(l) if l.p0 == l.p1);
                if !zero || timed {
                    e.mv = Some(Move { curve, feed, line: b.line, span: b.span });
                }
            }
        }
        Ok(())
    }

    fn non_modal(&mut self, c: u32, span: Span, w: &Words) -> Result<(), Diagnostic> {
        match c {
            40 => match w.get(b'P') {
                None => return Err(Diagnostic::error(span, "G4 without a P word (the dwell time in seconds)")),
                Some(p) if p.value < 0.0 => return Err(Diagnostic::error(p.span, "negative dwell time")),
                _ => {}
            },
            280 | 300 | 520 => self.mark_unknown(w),
            100 | 921 | 922 | 923 => self.known = [false; 3],
            920 => {
                if !w.axes() {
                    return Err(Diagnostic::error(span, "G92 without axis words"));
                }
                let s = self.scale();
                for (a, &l) in AXIS_LETTERS.iter().enumerate() {
                    if let Some(word) = w.get(l) {
                        self.pos[a] = word.value * s;
                        self.known[a] = true;
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }

    fn feed(&self, w: &Words, span: Span, motion: u32) -> Result<Feed, Diagnostic> {
        let what = || if matches!(motion, 20 | 30) { "arc".to_string() } else { codes::g_name(motion) };
        if self.inverse_time {
            return match w.get(b'F') {
                Some(f) if f.value > 0.0 => Ok(Feed::InverseTime { duration_s: 60.0 / f.value }),
                Some(f) => Err(Diagnostic::error(f.span, "inverse time feed F must be positive")),
                None => Err(Diagnostic::error(span, format!("F word missing with inverse time {} move", what()))
                    .with_hint("under G93 every feed move needs its own F (1/minutes)")),
            };
        }
        match self.feed_raw {
            Some(f) if f > 0.0 => Ok(Feed::Rate { mm_s: f * self.feed_scale / 60.0 }),
            _ if matches!(motion, 20 | 30) => Err(Diagnostic::error(span, "Cannot make arc with zero feed rate")),
            _ => Err(Diagnostic::error(span, format!("Cannot do {} with zero feed rate", what()))
                .with_hint("set the feed with an F word before the first feed move")),
        }
    }

    /// The curve of a G1, G2, G3, G5 or G5.1 block.
    fn curve(&mut self, w: &Words, motion: u32, was_g5: Option<[f64; 2]>) -> Result<Curve, Diagnostic> {
        let start = Vec3::from(self.pos);
        let end = Vec3::from(self.target(w));
        let s = self.scale();
        let val = |l: u8| w.get(l).map(|x| x.value * s);
        match motion {
            10 => Ok(Curve::Line(Line { p0: start, p1: end })),
            20 | 30 => self.arc(w, motion, start, end).map(Curve::Arc),
            50 | 51 => {
                let span = w.g(GGroup::Motion).map_or_else(|| first_span(w), |g| g.1);
                if self.plane != Plane::XY {
                    return Err(Diagnostic::error(
                        span,
                        format!("{} splines need the XY plane (G17)", codes::g_name(motion)),
                    ));
                }
                let dz = end.z - start.z;
                let ij = match (val(b'I'), val(b'J')) {
                    (None, None) if motion == 50 => match was_g5 {
                        Some([p, q]) => [-p, -q],
                        None => {
                            return Err(Diagnostic::error(span, "G5 without I and J must follow another G5")
                                .with_hint("give I J, the first control point relative to the start"));
                        }
                    },
                    (None, None) => {
                        return Err(Diagnostic::error(
                            span,
                            "G5.1 needs I or J (the control point relative to the start)",
                        ));
                    }
                    (i, j) => [i.unwrap_or(0.0), j.unwrap_or(0.0)],
                };
                if motion == 51 && ij == [0.0, 0.0] {
                    return Err(Diagnostic::error(span, "G5.1 with I and J both zero: the control point is the start"));
                }
                if motion == 51 {
                    let c = Vec3::new(start.x + ij[0], start.y + ij[1], start.z + dz / 2.0);
                    return Ok(Curve::Nurbs(bezier(vec![start, c, end])));
                }
                let (Some(p), Some(q)) = (val(b'P'), val(b'Q')) else {
                    return Err(Diagnostic::error(
                        span,
                        "G5 needs both P and Q (the second control point relative to the end)",
                    ));
                };
                self.last_g5_pq = Some([p, q]);
                let c1 = Vec3::new(start.x + ij[0], start.y + ij[1], start.z + dz / 3.0);
                let c2 = Vec3::new(end.x + p, end.y + q, start.z + 2.0 * dz / 3.0);
                Ok(Curve::Nurbs(bezier(vec![start, c1, c2, end])))
            }
            _ => Err(Diagnostic::error(first_span(w), format!("{} is not a feed move", codes::g_name(motion)))),
        }
    }

    fn arc(&self, w: &Words, motion: u32, start: Vec3, end: Vec3) -> Result<crate::geometry::Arc, Diagnostic> {
        let s = self.scale();
        let span = w.g(GGroup::Motion).map_or_else(|| first_span(w), |g| g.1);
        let (lu, lv, wrong, plane_name) = match self.plane {
            Plane::XY => (b'I', b'J', b'K', "XY"),
            Plane::ZX => (b'K', b'I', b'J', "XZ"),
            Plane::YZ => (b'J', b'K', b'I', "YZ"),
        };
        if let Some(x) = w.get(wrong) {
            return Err(Diagnostic::error(
                x.span,
                format!("{} word given for arc in {plane_name} plane", wrong as char),
            ));
        }
        let centre = match (w.get(b'R'), w.has(lu) || w.has(lv)) {
            (Some(r), true) => return Err(Diagnostic::error(r.span, "Mixed radius-ijk format for arc")),
            (Some(r), false) => Centre::Radius(r.value * s),
            (None, true) => {
                let get = |l: u8| w.get(l).map_or(0.0, |x| x.value * s);
                Centre::Offsets { u: get(lu), v: get(lv), absolute: self.ijk_absolute }
            }
            (None, false) => {
                return Err(Diagnostic::error(span, "R, I, J and K words all missing for arc")
                    .with_hint(format!("give the centre with {} {} or the radius with R", lu as char, lv as char)));
            }
        };
        let turns = match w.get(b'P') {
            None => 1,
            Some(p) if p.value >= 1.0 && p.value.fract() == 0.0 && p.value < 1e6 => p.value as u32,
            Some(p) => return Err(Diagnostic::error(p.span, "P word of an arc (turns) must be a positive integer")),
        };
        make_arc(&ArcInput { plane: self.plane, clockwise: motion == 20, start, end, centre, turns, inch: self.inch })
            .map_err(|m| Diagnostic::error(span, m))
    }

    fn nurbs_open(&mut self, b: &Block, w: &Words, motion: u32) -> Result<(), Diagnostic> {
        let span = w.g(GGroup::Motion).map_or(b.span, |g| g.1);
        let name = codes::g_name(motion);
        if self.incremental {
            return Err(Diagnostic::error(span, format!("{name} NURBS need absolute coordinates (G90)")));
        }
        self.feed(w, b.span, motion)?;
        self.check_known(b.span, self.moved_axes(w, motion));
        let start = Vec3::from(self.pos);
        let mut n = NurbsBlock {
            dialect: if motion == 52 { Dialect::G52 } else { Dialect::G62 },
            order: 3,
            points: vec![start],
            weights: vec![1.0],
            knots: Vec::new(),
            end_knots: 0,
            line: b.line,
            span: b.span,
            feed_raw: self.feed_raw,
        };
        if motion == 52 {
            if let Some(l) = w.get(b'L') {
                if l.value.fract() != 0.0 || l.value < 1.0 || l.value > 100.0 {
                    return Err(Diagnostic::error(l.span, "L (NURBS order) must be a whole number from 1 to 100"));
                }
                // LinuxCNC takes the order from L only when it exceeds the default 3.
                n.order = (l.value as usize).max(3);
            }
            let weight = w.get(b'P').map_or(1.0, |p| p.value);
            if w.axes() {
                n.points.push(Vec3::from(self.target(w)));
                n.weights.push(weight);
            } else {
                n.weights[0] = weight;
            }
        } else {
            let order = w.get(b'P').map_or(f64::NAN, |p| p.value);
            if !(order.fract() == 0.0 && (2.0..=100.0).contains(&order)) {
                return Err(Diagnostic::error(
                    span,
                    "G6.2 needs P, the NURBS order (degree + 1), a whole number from 2 to 100",
                ));
            }
            n.order = order as usize;
            let first = Vec3::from(self.target(w));
            if (first - start).norm() > RADIUS_TOLERANCE_MM {
                return Err(Diagnostic::error(
                    span,
                    format!(
                        "the first G6.2 control point is not the current position ({:.4} mm away)",
                        (first - start).norm()
                    ),
                )
                .with_hint("the NURBS starts where the tool stands: move there first"));
            }
            let Some(k) = w.get(b'K') else {
                return Err(Diagnostic::error(span, "G6.2 control point without its knot K"));
            };
            n.knots.push(k.value);
            n.weights[0] = w.get(b'R').map_or(1.0, |r| r.value);
        }
        self.nurbs = Some(n);
        Ok(())
    }

    /// A block while a NURBS block is open. Returns false when the block is not part of it
    /// (the NURBS is then reported unfinished and the block is interpreted normally).
    fn nurbs_continue(&mut self, b: &Block, w: &Words, text: &str) -> bool {
        let Some(mut n) = self.nurbs.take() else { return false };
        let end = w.g(GGroup::NurbsEnd);
        let motion = w.g(GGroup::Motion).map(|g| g.0);
        let only = |allowed: &[u8]| b.words.iter().all(|x| allowed.contains(&x.letter));
        n.span = n.span.join(b.span);
        let s = self.scale();
        let point = |prev: Vec3| {
            let mut p = prev;
            for (a, &l) in AXIS_LETTERS.iter().enumerate() {
                if let Some(x) = w.get(l) {
                    p[a] = x.value * s;
                }
            }
            p
        };
        match n.dialect {
            Dialect::G52 if end.is_some() && b.words.len() == 1 => {
                let span = end.expect("G5.3").1;
                self.nurbs_finish(n, b, text, span);
                return true;
            }
            Dialect::G52 if motion.is_none_or(|m| m == 52) && only(b"GXYZP") && end.is_none() => {
                if !b.words.is_empty() {
                    let last = *n.points.last().expect("a point");
                    n.points.push(point(last));
                    n.weights.push(w.get(b'P').map_or(1.0, |p| p.value));
                }
                self.non_stop_rest(b, text);
                self.nurbs = Some(n);
                return true;
            }
            Dialect::G62 if motion.is_none_or(|m| m == 62) && only(b"GXYZRK") && end.is_none() => {
                let Some(k) = w.get(b'K') else {
                    if b.words.is_empty() {
                        self.non_stop_rest(b, text);
                        self.nurbs = Some(n);
                        return true;
                    }
                    self.error(b.span, "G6.2 control point without its knot K");
                    return true;
                };
                n.knots.push(k.value);
                if w.axes() || w.has(b'R') {
                    if n.end_knots > 0 {
                        self.error(b.span, "G6.2 control point after the closing knot-only blocks");
                        return true;
                    }
                    let last = *n.points.last().expect("a point");
                    n.points.push(point(last));
                    n.weights.push(w.get(b'R').map_or(1.0, |r| r.value));
                    self.non_stop_rest(b, text);
                } else {
                    n.end_knots += 1;
                    if n.end_knots == n.order {
                        self.nurbs_finish(n, b, text, k.span);
                        return true;
                    }
                    self.non_stop_rest(b, text);
                }
                self.nurbs = Some(n);
                return true;
            }
            _ => {}
        }
        let msg = match n.dialect {
            Dialect::G52 => "G5.2 NURBS block not closed with G5.3 before this block".to_string(),
            Dialect::G62 => {
                format!(
                    "G6.2 NURBS not finished: {} of its {} closing knot-only blocks (K) before this block",
                    n.end_knots, n.order
                )
            }
        };
        self.error(b.span, msg);
        false
    }

    /// The comments and N word of a control point block: inline (they do not stop the machine).
    fn non_stop_rest(&mut self, b: &Block, text: &str) {
        let spans: Vec<Span> = b.words.iter().map(|w| w.span).collect();
        let rest = remainder(text, b.span.start, &spans);
        if !rest.trim().is_empty() {
            self.non_stop(b, rest, &spans);
        }
    }

    fn nurbs_finish(&mut self, n: NurbsBlock, b: &Block, text: &str, word: Span) {
        let curve = match n.finish() {
            Ok(c) => c,
            Err(m) => {
                self.error(n.span, m);
                return;
            }
        };
        let feed = match (self.inverse_time, n.feed_raw) {
            (true, Some(f)) => Feed::InverseTime { duration_s: 60.0 / f },
            (_, Some(f)) => Feed::Rate { mm_s: f * self.feed_scale / 60.0 },
            (_, None) => Feed::Rate { mm_s: 0.0 },
        };
        let mut e = Effect {
            mv: Some(Move { curve: Curve::Nurbs(curve), feed, line: n.line, span: n.span }),
            motion_spans: Spans::default(),
            stop: false,
            stop_after: false,
            consumed: true,
        };
        for w in b.words.iter().map(|w| w.span).chain(std::iter::once(word)) {
            e.motion_spans.push(w);
        }
        self.emit(b, text, &mut e);
    }
}

/// LinuxCNC's motion-synchronised outputs (M62-M65 digital, M67/M68 analog): they take effect
/// with the next motion and do not stop the machine.
fn synced_output(m: u32) -> bool {
    matches!(m, 62..=65 | 67 | 68)
}

/// A block read inside the open section, waiting for the next move.
struct Pending {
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
fn remainder(text: &str, base: usize, cut: &[Span]) -> String {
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

fn first_span(w: &Words) -> Span {
    w.words.iter().filter(|x| x.letter != b'G' && x.letter != b'M').map(|x| x.span).min().unwrap_or_default()
}
