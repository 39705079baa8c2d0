//! The move a block makes: a rapid, the curve of a feed block (G1, G2, G3, G5, G5.1) with its
//! feed, or the opening of a NURBS block; and which axes the program has put at a known
//! position, to warn of a feed move from a position the program never set.

use crate::AXES;

use super::arc::{ArcInput, Centre, make_arc};
use super::spline::bezier;
use super::state::{Effect, Interp};
use super::words::{AXIS_LETTERS, Words};
use super::{Event, Feed, Move, Rapids};
use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Line, Plane, Vec3};
use crate::syntax::Block;
use crate::syntax::codes::{self, G0, G1, G2, G3, G5, G5_1, G5_2, G6_2, G53, GGroup};

impl Interp<'_> {
    /// The move of a block that moves in mode `motion`: a rapid, a feed move, or the opening
    /// of a NURBS block.
    pub(super) fn make_move(
        &mut self,
        b: &Block,
        w: &Words,
        motion: u32,
        was_g5: Option<[f64; 2]>,
        e: &mut Effect,
    ) -> Result<(), Diagnostic> {
        let g53 = w.g(GGroup::NonModal).filter(|g| g.0 == G53);
        if let Some((_, span)) = g53.filter(|_| self.incremental) {
            return Err(Diagnostic::error(span, "G53 with G91 in force: machine coordinates are absolute")
                .with_hint("write G90 before the G53 move"));
        }
        if motion == G0 {
            self.rapid(b, w, g53.is_some(), e);
            return Ok(());
        }
        if let Some(r) = w.rotary() {
            let mut word = String::from(r.letter as char);
            crate::emit::push_shortest(&mut word, r.value);
            return Err(Diagnostic::error(
                r.span,
                format!("rotary axis word {word} in a feed move: rotary axes are not supported yet"),
            )
            .with_hint("rotary words pass through only in G0 and other blocks that do not cut"));
        }
        if let Some((_, span)) = g53 {
            return Err(Diagnostic::error(
                span,
                "feed moves in machine coordinates (G53 with G1, G2, G3) are not supported",
            )
            .with_hint("use G53 only with G0"));
        }
        if let Some((_, span)) = w.g(GGroup::Motion) {
            e.motion_spans.push(span);
        }
        for l in [b'X', b'Y', b'Z', b'I', b'J', b'K', b'R', b'P', b'Q', b'L', b'F'] {
            if let Some(word) = w.get(l) {
                e.motion_spans.push(word.span);
            }
        }
        if matches!(motion, G5_2 | G6_2) {
            self.nurbs_open(b, w, motion)?;
            e.consumed = true;
            return Ok(());
        }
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
        Ok(())
    }

    /// A G0 block (SPEC.md "The whole timeline"): a dense rapid of its own where its start is
    /// known and `--rapids dense`, else the controller's G0 passed through, with what it does to
    /// the timeline ([`Event::Rapid`] from a known start, [`Event::Unknown`] otherwise).
    fn rapid(&mut self, b: &Block, w: &Words, g53: bool, e: &mut Effect) {
        e.stop = true;
        let start = Vec3::from(self.pos);
        let moved = AXIS_LETTERS.map(|l| w.has(l));
        let from_known = self.machine_known && (0..AXES).all(|a| self.known[a] || !moved[a]);
        let followed = from_known && !g53 && w.rotary().is_none();
        let target = if g53 { self.machine_target(w) } else { self.target(w) };
        self.trace_line(self.pos, target, Feed::Rapid, w);
        self.pos = target;
        self.set_known(w);
        if g53 && self.tool_unknown && w.has(b'Z') {
            self.known[2] = false;
        }
        let end = Vec3::from(self.pos);
        // The dense blocks before it leave G1 in force: the modal G0 that a G0 of the
        // controller's relies on is written (an `A90` alone moves too, though not in XYZ).
        let modal = self.options.rapids == Rapids::Dense && w.g(GGroup::Motion).is_none();
        if end == start {
            if modal && w.rotary().is_some() {
                e.text = Some(with_g0(b, self.block_src(b.span)));
            }
            return;
        }
        if g53 || w.rotary().is_some() {
            e.event = Some(Event::Unknown);
        } else if !followed {
            e.event = Some(Event::Rapid { from: start, to: end, known: false });
        }
        // The next rapid starts where this one ends, unless it was a G53 move.
        self.machine_known = !g53;
        if followed && self.options.rapids == Rapids::Dense {
            e.rapid_comment = Some(comment_of(self.block_src(b.span)));
            for l in [b'X', b'Y', b'Z', b'F'] {
                if let Some(word) = w.get(l) {
                    e.motion_spans.push(word.span);
                }
            }
            if let Some((_, span)) = w.g(GGroup::Motion) {
                e.motion_spans.push(span);
            }
            // The comment line holds its comments; a message keeps its effect where it stands.
            for c in &b.comments {
                let inner = self.block_src(c.span).trim_start_matches(['(', ';']).trim_start().to_ascii_uppercase();
                if !["MSG,", "DEBUG,", "PRINT,", "LOG"].iter().any(|k| inner.starts_with(k)) {
                    e.motion_spans.push(c.span);
                }
            }
            e.stop_after = true;
            e.mv = Some(Move {
                curve: Curve::Line(Line { p0: start, p1: end }),
                feed: Feed::Rapid,
                line: b.line,
                span: b.span,
            });
            return;
        }
        if followed {
            e.event = Some(Event::Rapid { from: start, to: end, known: true });
        }
        if modal {
            e.text = Some(with_g0(b, self.block_src(b.span)));
        }
    }

    /// Warns once when a feed move moves an axis from a position the program never set.
    pub(super) fn check_known(&mut self, span: Span, moved: [bool; AXES]) {
        if (0..AXES).all(|a| self.known[a] || !moved[a]) {
            return;
        }
        if !self.warned_unknown {
            self.warned_unknown = true;
            let names: Vec<String> = (0..AXES)
                .filter(|&a| !self.known[a] && moved[a])
                .map(|a| format!("{}={}", AXIS_LETTERS[a] as char, self.pos[a] / self.scale()))
                .collect();
            self.diags.push(
                Diagnostic::warning(
                    span,
                    format!("feed move from a position the program has not set (assumed {})", names.join(" ")),
                )
                .with_hint("program a G0 to the start point first; a G43 without a tool table leaves Z unknown"),
            );
        }
        for (known, moved) in self.known.iter_mut().zip(moved) {
            *known |= moved;
        }
    }

    /// The axes a block moves: its axis words, and the plane's axes for arcs and splines.
    pub(super) fn moved_axes(&self, w: &Words, motion: u32) -> [bool; AXES] {
        let mut moved = AXIS_LETTERS.map(|l| w.has(l));
        if motion != G1 {
            let (u, v, _) = self.plane.axes();
            moved[u] = true;
            moved[v] = true;
        }
        moved
    }

    /// The end point of a move from the axis words, mm absolute.
    pub(super) fn target(&self, w: &Words) -> [f64; AXES] {
        let s = self.scale();
        let mut t = self.pos;
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if let Some(word) = w.get(l) {
                t[a] = if self.incremental { self.pos[a] + word.value * s } else { word.value * s };
            }
        }
        t
    }

    /// The end point of a G53 move: its axis words are machine coordinates.
    fn machine_target(&self, w: &Words) -> [f64; AXES] {
        let s = self.scale();
        let t = self.off.total();
        let mut p = self.pos;
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if let Some(word) = w.get(l) {
                p[a] = word.value * s - t[a];
            }
        }
        p
    }

    pub(super) fn set_known(&mut self, w: &Words) {
        if self.incremental {
            return;
        }
        for (a, &l) in AXIS_LETTERS.iter().enumerate() {
            if w.has(l) {
                self.known[a] = true;
            }
        }
    }

    pub(super) fn feed(&self, w: &Words, span: Span, motion: u32) -> Result<Feed, Diagnostic> {
        let what = || if matches!(motion, G2 | G3) { "arc".to_string() } else { codes::g_name(motion) };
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
            _ if matches!(motion, G2 | G3) => Err(Diagnostic::error(span, "Cannot make arc with zero feed rate")),
            _ => Err(Diagnostic::error(span, format!("Cannot do {} with zero feed rate", what()))
                .with_hint("set the feed with an F word before the first feed move")),
        }
    }

    /// The curve of a G1, G2, G3, G5 or G5.1 block.
    pub(super) fn curve(&mut self, w: &Words, motion: u32, was_g5: Option<[f64; 2]>) -> Result<Curve, Diagnostic> {
        let start = Vec3::from(self.pos);
        let end = Vec3::from(self.target(w));
        let s = self.scale();
        let val = |l: u8| w.get(l).map(|x| x.value * s);
        match motion {
            G1 => Ok(Curve::Line(Line { p0: start, p1: end })),
            G2 | G3 => self.arc(w, motion, start, end).map(Curve::Arc),
            G5 | G5_1 => {
                let span = w.motion_span();
                if self.plane != Plane::XY {
                    return Err(Diagnostic::error(
                        span,
                        format!("{} splines need the XY plane (G17)", codes::g_name(motion)),
                    ));
                }
                let dz = end.z - start.z;
                let ij = match (val(b'I'), val(b'J')) {
                    (None, None) if motion == G5 => match was_g5 {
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
                if motion == G5_1 && ij == [0.0, 0.0] {
                    return Err(Diagnostic::error(span, "G5.1 with I and J both zero: the control point is the start"));
                }
                if motion == G5_1 {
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
            _ => Err(Diagnostic::error(w.first_span(), format!("{} is not a feed move", codes::g_name(motion)))),
        }
    }

    fn arc(&self, w: &Words, motion: u32, start: Vec3, end: Vec3) -> Result<crate::geometry::Arc, Diagnostic> {
        let s = self.scale();
        let span = w.motion_span();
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
        make_arc(&ArcInput { plane: self.plane, clockwise: motion == G2, start, end, centre, turns, inch: self.inch })
            .map_err(|m| Diagnostic::error(span, m))
    }
}

/// A block's text as a comment on a line of its own: its own comments' parentheses become
/// brackets (a comment cannot hold one; a message inside it must not be shown twice).
fn comment_of(text: &str) -> String {
    let inner: String = text
        .trim()
        .chars()
        .map(|c| match c {
            '(' => '[',
            ')' => ']',
            c => c,
        })
        .collect();
    format!("({inner})")
}

/// A block's text with `G0` written after its block-delete mark and N number.
fn with_g0(b: &Block, text: &str) -> String {
    let base = b.span.start;
    let at = match b.number {
        Some(n) => n.span.end.saturating_sub(base).min(text.len()),
        None => text.len() - text.trim_start_matches([' ', '\t', '/']).len(),
    };
    let (head, tail) = text.split_at(at);
    if b.number.is_some() { format!("{head} G0{tail}") } else { format!("{head}G0 {tail}") }
}
