//! The multi-block NURBS of LinuxCNC (G5.2 ... G5.3) and Fanuc (G6.2 ... its closing knots):
//! the control points are gathered block by block into a `NurbsBlock` (`spline.rs`), and the
//! curve is made and placed as one move when the last block is read.

use super::arc::RADIUS_TOLERANCE_MM;
use super::place::remainder;
use super::spline::{Dialect, NurbsBlock};
use super::state::{Effect, Interp};
use super::words::{AXIS_LETTERS, Spans, Words};
use super::{Feed, Move};
use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Vec3};
use crate::syntax::Block;
use crate::syntax::codes::{self, G5_2, G6_2, GGroup};

impl Interp<'_> {
    /// Opens a NURBS block at its first block (G5.2 or G6.2): the feed and the order, and its
    /// first control points, the first of them where the tool stands.
    pub(super) fn nurbs_open(&mut self, b: &Block, w: &Words, motion: u32) -> Result<(), Diagnostic> {
        let span = w.g(GGroup::Motion).map_or(b.span, |g| g.1);
        let name = codes::g_name(motion);
        if self.incremental {
            return Err(Diagnostic::error(span, format!("{name} NURBS need absolute coordinates (G90)")));
        }
        self.feed(w, b.span, motion)?;
        self.check_known(b.span, self.moved_axes(w, motion));
        let start = Vec3::from(self.pos);
        let mut n = NurbsBlock {
            dialect: if motion == G5_2 { Dialect::G52 } else { Dialect::G62 },
            order: 3,
            points: vec![start],
            weights: vec![1.0],
            knots: Vec::new(),
            end_knots: 0,
            line: b.line,
            span: b.span,
            feed_raw: self.feed_raw,
        };
        if motion == G5_2 {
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
    pub(super) fn nurbs_continue(&mut self, b: &Block, w: &Words, text: &str) -> bool {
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
            Dialect::G52 if motion.is_none_or(|m| m == G5_2) && only(b"GXYZP") && end.is_none() => {
                if !b.words.is_empty() {
                    let last = *n.points.last().expect("a point");
                    n.points.push(point(last));
                    n.weights.push(w.get(b'P').map_or(1.0, |p| p.value));
                }
                self.non_stop_rest(b, text);
                self.nurbs = Some(n);
                return true;
            }
            Dialect::G62 if motion.is_none_or(|m| m == G6_2) && only(b"GXYZRK") && end.is_none() => {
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
            self.non_stop(b, text, rest, &spans);
        }
    }

    /// Makes the curve at the last block `b` of a NURBS block (`word` its G5.3 or last K) and
    /// places it as one move.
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
            ..Effect::default()
        };
        for w in b.words.iter().map(|w| w.span).chain(std::iter::once(word)) {
            e.motion_spans.push(w);
        }
        self.emit(b, text, &mut e);
    }
}
