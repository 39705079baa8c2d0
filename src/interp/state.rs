//! The walk over the blocks: the interpreter's state, and each block applied to the modal
//! state in LinuxCNC's order of execution. The moves themselves are in `motion.rs`, where
//! their text goes in `place.rs`, the NURBS blocks in `nurbs.rs`.

use crate::AXES;

use super::offsets::{self, Offsets, ToolTable};
use super::place::{Pending, synced_output};
use super::spline::NurbsBlock;
use super::words::{AXIS_LETTERS, GROUPS, Spans, Words};
use super::{Item, Move, Options, Pass, Section, Toolpath};
use crate::diag::{Diagnostic, Span};
use crate::geometry::Plane;
use crate::syntax::codes::*;
use crate::syntax::{Block, Program};

/// The interpreter between blocks: the modal state, where the tool stands, the open section
/// and what of the blocks read waits to be placed in it.
pub struct Interp<'a> {
    src: &'a str,
    pub(super) options: &'a Options,
    pub(super) diags: Vec<Diagnostic>,
    pub(super) items: Vec<Item>,
    pub(super) pos: [f64; AXES],
    pub(super) known: [bool; AXES],
    /// Where the machine stands and how its drives hold is known (SPEC.md "The whole
    /// timeline"): not at the start, nor after a pause, a tool change or a move the post does
    /// not follow, until the next move from a known point.
    pub(super) machine_known: bool,
    pub(super) warned_unknown: bool,
    pub(super) inch: bool,
    pub(super) incremental: bool,
    pub(super) ijk_absolute: bool,
    pub(super) inverse_time: bool,
    pub(super) plane: Plane,
    /// Motion mode as G code times 10; `None` after G80 and at the start.
    motion: Option<u32>,
    /// The F word in force, as written (program units per minute, or 1/min under G93).
    pub(super) feed_raw: Option<f64>,
    /// mm per program unit when F was read (F stays the same speed across G20/G21).
    pub(super) feed_scale: f64,
    /// Modal state of the other groups (value times 10), `None` when not known.
    modal: [Option<u32>; GROUPS],
    pub(super) section: Option<Section>,
    /// Blocks that do not stop the machine, read since the last move of the open section.
    pub(super) pending: Vec<Pending>,
    /// What of the blocks inside the open section is written after it (SPEC.md "Clean dense
    /// sections": modal words without an effect there, kept in order).
    pub(super) deferred: Vec<Pass>,
    pub(super) nurbs: Option<NurbsBlock>,
    /// The P Q offsets of the previous block when it was a G5 (for a G5 without I J).
    pub(super) last_g5_pq: Option<[f64; 2]>,
    /// The block's span and evaluated text while a line of the language is interpreted.
    evaluated: Option<(Span, String)>,
    /// Work offsets, G92, tool length and the stored positions (`offsets.rs`).
    pub(super) off: Offsets,
    /// The tool table G43 reads, G10 L1/L10 write (`None`: no table in the profile).
    pub(super) tools: Option<ToolTable>,
    /// The tool T selected and the one M6 loaded (0: none).
    pub(super) tool_selected: Option<u32>,
    pub(super) tool_loaded: u32,
    /// A G43 without a tool table: the tool offset is not known (machine Z is not known).
    pub(super) tool_unknown: bool,
    /// The spindle's direction (M3 or M4; `None` stopped), which G86 restarts.
    pub(super) spindle: Option<u32>,
    /// The feed and speed overrides are on (M48-M51), which G74/G84 turn off and on again.
    pub(super) overrides: [bool; 2],
    /// The canned cycle's sticky words (`cycle.rs`).
    pub(super) cycle: super::cycle::Sticky,
    /// With `Options::trace`: the program as understood (`Toolpath::trace`).
    pub(super) trace: Vec<super::Traced>,
}

/// What one block does.
#[derive(Default)]
pub(super) struct Effect {
    pub(super) mv: Option<Move>,
    /// Source spans of the words the move consumes (cut from the passthrough remainder).
    pub(super) motion_spans: Spans,
    /// The block stops the machine before its motion (M, T, G4, G0, mode changes...).
    pub(super) stop: bool,
    /// The block stops the machine after its motion (M0, M1, M2, M30, M60).
    pub(super) stop_after: bool,
    /// The block's motion words were consumed without a move yet (a NURBS block opens).
    pub(super) consumed: bool,
    /// A dense rapid: the block's text, as the comment written before its section.
    pub(super) rapid_comment: Option<String>,
    /// The block's text as it passes through, where it differs from the source (a rapid
    /// that relies on the modal G0 is given its G0).
    pub(super) text: Option<String>,
    /// What the block does to the timeline, after its passthrough.
    pub(super) event: Option<super::Event>,
    /// The moves of a canned cycle, placed after the block's other words.
    pub(super) cycle: Option<Vec<super::cycle::CycleMove>>,
}

impl<'a> Interp<'a> {
    pub fn new(src: &'a str, options: &'a Options) -> Self {
        let mut modal = [None; GROUPS];
        modal[GGroup::CutterComp as usize] = Some(G40);
        modal[GGroup::CoordSystem as usize] = Some(G54);
        modal[GGroup::LatheDiameter as usize] = Some(G8);
        modal[GGroup::Polar as usize] = Some(G15);
        modal[GGroup::Rotation as usize] = Some(G69);
        Interp {
            src,
            options,
            diags: Vec::new(),
            items: Vec::new(),
            pos: options.start.map_or([0.0; 3], |p| [p.x, p.y, p.z]),
            known: [options.start.is_some(); 3],
            machine_known: options.start.is_some(),
            warned_unknown: false,
            inch: false,
            incremental: false,
            ijk_absolute: false,
            inverse_time: false,
            plane: Plane::XY,
            motion: match options.dialect {
                super::Dialect::Linuxcnc => None,
                super::Dialect::Grbl | super::Dialect::Fanuc => Some(G0),
            },
            feed_raw: None,
            feed_scale: 1.0,
            modal,
            section: None,
            pending: Vec::new(),
            deferred: Vec::new(),
            nurbs: None,
            last_g5_pq: None,
            evaluated: None,
            off: Offsets::default(),
            tools: options.tools.as_deref().cloned(),
            tool_selected: None,
            tool_loaded: 0,
            tool_unknown: false,
            spindle: None,
            overrides: [true; 2],
            cycle: Default::default(),
            trace: Vec::new(),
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
        (Toolpath { items: self.items, trace: self.trace }, self.diags)
    }

    /// The F in force in the units in force (as the program would write it now).
    pub(super) fn feed_in_units(&self) -> Option<f64> {
        let f = self.feed_raw?;
        Some(if self.inverse_time || self.feed_scale == self.scale() { f } else { f * self.feed_scale / self.scale() })
    }

    pub(super) fn block_delete(&self) -> bool {
        self.options.block_delete
    }

    /// The coordinate system in force as G code times 10 (540 for G54).
    pub(super) fn coord_system(&self) -> u32 {
        self.modal[GGroup::CoordSystem as usize].unwrap_or(G54)
    }

    /// The motion mode as G code times 10; `None` after G80 and at the start.
    pub(super) fn motion_mode(&self) -> Option<u32> {
        self.motion
    }

    pub(super) fn scale(&self) -> f64 {
        if self.inch { 25.4 } else { 1.0 }
    }

    /// The text of `span` of the block being interpreted: the evaluated line's for a line of
    /// the language (`block_evaluated`), else the source's.
    pub(super) fn block_src(&self, span: Span) -> &str {
        match &self.evaluated {
            Some((line, text)) if span == *line => text,
            Some((line, text)) => {
                let at = |k: usize| k.saturating_sub(line.start).min(text.len());
                text.get(at(span.start)..at(span.end)).unwrap_or("")
            }
            None => self.text(span),
        }
    }

    /// [`Interp::block_text`] of an evaluated line of the language (its words' spans index
    /// `text` from `b.span.start`).
    pub(super) fn block_evaluated(&mut self, b: &Block, text: &str) {
        self.evaluated = Some((b.span, text.to_string()));
        self.block_text(b, text);
        self.evaluated = None;
    }

    pub(super) fn text(&self, span: Span) -> &'a str {
        self.src.get(span.start..span.end).unwrap_or("")
    }

    pub(super) fn error(&mut self, span: Span, message: impl Into<String>) {
        self.diags.push(Diagnostic::error(span, message));
    }

    pub fn block(&mut self, b: &Block) {
        self.block_text(b, self.text(b.span));
    }

    /// [`Interp::block`] of a block whose text is `text` rather than the source's (a line
    /// of the language, its values evaluated: `b`'s word spans index `text` from
    /// `b.span.start`).
    pub fn block_text(&mut self, b: &Block, text: &str) {
        if b.percent || (b.deleted && self.options.block_delete) {
            self.stop_pass(b.line, text);
            return;
        }
        let w = Words::new(b);
        if self.nurbs.is_some() && self.nurbs_continue(b, &w, text) {
            return;
        }
        if b.words.is_empty() {
            self.trace_before(b, text);
            self.non_stop(b, text, text.to_string(), &[]);
            return;
        }
        if b.words.iter().all(|w| w.letter == b'O') {
            self.stop_pass(b.line, text);
            return;
        }
        let was_g5 = self.last_g5_pq.take();
        self.trace_before(b, text);
        let mut e = Effect::default();
        match self.effect(b, &w, was_g5, &mut e) {
            Ok(()) => {
                if let Some(moves) = e.cycle.take() {
                    let rest = super::place::remainder(text, b.span.start, e.motion_spans.sorted());
                    if rest.trim().is_empty() {
                        self.close_section();
                    } else {
                        self.stop_pass(b.line, &rest);
                    }
                    self.cycle_moves(b, moves);
                    self.trace_after(b, text);
                    return;
                }
                let given = e.text.take();
                self.emit(b, given.as_deref().unwrap_or(text), &mut e);
                self.trace_after(b, text);
                if let Some(event) = e.event.take() {
                    self.close_section();
                    self.items.push(Item::Event(event));
                }
            }
            Err(d) => self.diags.push(d),
        }
    }

    /// Which words the block's codes use; an error names the first word nothing uses.
    fn check_words(&self, w: &Words, motion: Option<u32>, axes_owner: bool) -> Result<(), Diagnostic> {
        let non_modal = w.g(GGroup::NonModal).map(|g| g.0);
        let any_m = w.ms().next().is_some();
        let path = w.g(GGroup::PathControl).map(|g| g.0);
        let arc = matches!(motion, Some(G2 | G3));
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
        let nurbs = matches!(motion, Some(G5_2 | G6_2));
        let cycle = motion.is_some_and(super::cycle::is_cycle);
        // LinuxCNC takes L with G81-G89 only, not G74.
        let l_cycle = cycle && motion != Some(G74);
        if w.has(b'L') && !(non_modal == Some(G10) || motion == Some(G5_2) || l_cycle || w.has_m(&[66])) {
            return err(b'L', "G code");
        }
        let p_users = matches!(non_modal, Some(G4 | G10))
            || path == Some(G64)
            || arc
            || nurbs
            || matches!(motion, Some(G5 | G74 | G82 | G84 | G86 | G88 | G89));
        if w.has(b'P') && !p_users && !any_m {
            return err(b'P', "G code");
        }
        if w.has(b'Q') && !(path == Some(G64) || matches!(motion, Some(G5 | G6_2 | G83)) || any_m) {
            return err(b'Q', "G code");
        }
        if w.has(b'R') {
            if path.is_some() && w.has_m(&[19]) {
                return Err(Diagnostic::error(
                    w.get(b'R').expect("R").span,
                    "R word is ambiguous on a line with both G64 and M19 - use separate lines",
                ));
            }
            if !(arc || cycle || motion == Some(G6_2) || non_modal == Some(G10) || path == Some(G64) || w.has_m(&[19]))
            {
                return err(b'R', "G code");
            }
        }
        for l in [b'I', b'J', b'K'] {
            let used = arc
                || (l != b'K' && matches!(motion, Some(G5 | G5_1)))
                || (l == b'K' && motion == Some(G6_2))
                || motion == Some(G87);
            if w.has(l) && !used {
                return err(l, "G code");
            }
        }
        Ok(())
    }

    /// Applies the block to the modal state and makes its moves, in LinuxCNC's order of execution.
    fn effect(&mut self, b: &Block, w: &Words, was_g5: Option<[f64; 2]>, e: &mut Effect) -> Result<(), Diagnostic> {
        let non_modal = w.g(GGroup::NonModal);
        // These codes take the block's axis words as their own arguments, not as a move.
        let axes_owner = matches!(non_modal, Some((G10 | G28 | G30 | G52 | G92, _)))
            || matches!(w.g(GGroup::ToolLength), Some((G43_1, _)));
        let block_motion = w.g(GGroup::Motion);
        let moving_words = w.axes() || w.rotary().is_some() || [b'I', b'J', b'K', b'R'].iter().any(|&l| w.has(l));
        let motion = match block_motion {
            Some((G80, _)) => None,
            Some((c, _)) => Some(c),
            None if moving_words && !axes_owner => self.motion,
            None => None,
        };
        let motion_for_words = if axes_owner && block_motion.is_none() { None } else { motion };
        self.check_words(w, motion_for_words, axes_owner)?;
        if let Some(span) = w.g(GGroup::NurbsEnd).map(|g| g.1) {
            return Err(Diagnostic::error(span, "G5.3 without a G5.2 NURBS block to end"));
        }
        // Tools first (T, M6, M61 come before G43 in LinuxCNC's order), then modes: the F
        // word is read in the units in force after this block's G20/G21.
        self.track_tools(w);
        self.modes(w, e)?;
        if let Some(f) = w.get(b'F') {
            self.feed_raw = Some(f.value);
            self.feed_scale = self.scale();
        }
        self.tool_and_m_words(w, e);
        if let Some((c, span)) = non_modal {
            e.stop = true;
            self.non_modal(c, span, w, e)?;
        }
        let before = self.motion;
        let mode_changed = self.set_motion_mode(block_motion);
        // A new motion mode stops the machine only when the block does not move with it.
        let Some(motion) = motion.filter(|&m| !axes_owner && (moving_words || matches!(m, G5_2 | G6_2))) else {
            e.stop |= mode_changed;
            return Ok(());
        };
        if super::cycle::is_cycle(motion) {
            return self.cycle(b, w, motion, before == Some(motion), e);
        }
        self.make_move(b, w, motion, was_g5, e)
    }

    /// The canned cycles' return mode (G98, G99) as G code times 10; `None`: not set (G99's).
    pub(super) fn return_mode(&self) -> Option<u32> {
        self.modal[GGroup::ReturnMode as usize]
    }

    /// The block's modal G codes but its motion; a change of one stops the machine.
    fn modes(&mut self, w: &Words, e: &mut Effect) -> Result<(), Diagnostic> {
        if let Some((c, _)) = w.g(GGroup::Units) {
            let inch = c == G20;
            e.stop |= inch != self.inch;
            self.inch = inch;
        }
        if let Some((c, _)) = w.g(GGroup::FeedMode) {
            e.stop = true;
            self.inverse_time = c == G93;
        }
        if let Some((c, _)) = w.g(GGroup::Distance) {
            let inc = c == G91;
            e.stop |= inc != self.incremental;
            self.incremental = inc;
        }
        if let Some((c, _)) = w.g(GGroup::ArcDistance) {
            let abs = c == G90_1;
            e.stop |= abs != self.ijk_absolute;
            self.ijk_absolute = abs;
        }
        if let Some((c, _)) = w.g(GGroup::Plane) {
            let plane = match c {
                G17 => Plane::XY,
                G18 => Plane::ZX,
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
                }
                self.modal[group as usize] = Some(c);
                // Selecting another system reads its origin from the parameters (the one in
                // force again: nothing, as in LinuxCNC).
                let k = offsets::system_of(c);
                if group == GGroup::CoordSystem && k != self.off.system {
                    self.shift(|o| o.select(k));
                }
            }
        }
        if let Some((c, span)) = w.g(GGroup::ToolLength) {
            e.stop = true;
            self.tool_length(c, span, w)?;
        }
        Ok(())
    }

    /// The T and M words: all but the motion-synchronised outputs stop the machine, the program
    /// stops and ends (M0, M1, M2, M30, M60) after the block's motion.
    fn tool_and_m_words(&mut self, w: &Words, e: &mut Effect) {
        e.stop |= w.has(b'T');
        let hold = self.options.pauses_hold;
        if (w.has(b'T') || w.has_m(&[6])) && !hold {
            self.unknown_after(e);
        }
        for (code, word) in w.ms() {
            if matches!(code, 0 | 1 | 60) && !hold {
                self.unknown_after(e);
            }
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
    }

    /// After this block the machine's state is not known (SPEC.md "The whole timeline").
    pub(super) fn unknown_after(&mut self, e: &mut Effect) {
        self.machine_known = false;
        e.event = Some(super::Event::Unknown);
    }

    fn non_modal(&mut self, c: u32, span: Span, w: &Words, e: &mut Effect) -> Result<(), Diagnostic> {
        match c {
            G4 => match w.get(b'P') {
                None => return Err(Diagnostic::error(span, "G4 without a P word (the dwell time in seconds)")),
                Some(p) if p.value < 0.0 => return Err(Diagnostic::error(p.span, "negative dwell time")),
                Some(p) => {
                    e.event.get_or_insert(super::Event::Dwell { s: p.value });
                }
            },
            G28 | G30 => {
                self.home(c, w, e)?;
                self.unknown_after(e);
            }
            G28_1 | G30_1 => {
                let m = self.machine_pos();
                self.off.store(if c == G28_1 { offsets::G28_BASE } else { offsets::G30_BASE }, m);
            }
            G52 | G92 => self.axis_offsets(c, span, w)?,
            G92_1 | G92_2 => self.shift(|o| o.clear_g92(c == G92_2)),
            G92_3 => self.shift(|o| o.restore_g92()),
            G10 => self.g10(span, w)?,
            _ => {}
        }
        Ok(())
    }

    /// Sets the motion mode the block names (none after G80); true when that changes it.
    fn set_motion_mode(&mut self, block_motion: Option<(u32, Span)>) -> bool {
        let Some((c, _)) = block_motion else { return false };
        let m = if c == G80 { None } else { Some(c) };
        if !super::cycle::is_cycle(c) {
            self.cycle.il = None;
        }
        let changed = m != self.motion;
        self.motion = m;
        changed
    }
}
