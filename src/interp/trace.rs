//! What `expand` keeps of each block besides its motion (`Traced::Block`): the words that
//! neither move, nor set offsets, units, distance or feed modes (the trace resolves those),
//! and the comments, messages with their values. The stops (M0, M1, M2, M30, M60) come after
//! the block's motion, as LinuxCNC executes them.

use super::Traced;
use super::state::Interp;
use crate::syntax::Block;
use crate::syntax::codes::{self, GGroup};

/// The program stops, executed after the block's motion.
fn stop_after(m: u32) -> bool {
    matches!(m, 0 | 1 | 2 | 30 | 60)
}

impl Interp<'_> {
    /// The block's kept words but the stops, and its comments, before its motion.
    pub(super) fn trace_before(&mut self, b: &Block, text: &str) {
        if self.options.trace {
            let kept = kept_words(b, text, false);
            if !kept.is_empty() {
                self.trace.push(Traced::Block { text: kept, line: b.line });
            }
        }
    }

    /// The block's stops, after its motion.
    pub(super) fn trace_after(&mut self, b: &Block, text: &str) {
        if self.options.trace {
            let kept = kept_words(b, text, true);
            if !kept.is_empty() {
                self.trace.push(Traced::Block { text: kept, line: b.line });
            }
        }
    }
}

/// The words of `b` (text `text`) that `expand` writes: the stops alone (`stops`) or all the
/// others with the comments.
fn kept_words(b: &Block, text: &str, stops: bool) -> String {
    let base = b.span.start;
    let word_text = |s: crate::diag::Span| {
        text.get(s.start.saturating_sub(base)..s.end.saturating_sub(base)).unwrap_or("").to_string()
    };
    let g = |group: GGroup| {
        b.words.iter().any(|w| w.letter == b'G' && w.code().and_then(codes::g_code).is_some_and(|(g, _)| g == group))
    };
    let m_codes: Vec<u32> = b.words.iter().filter(|w| w.letter == b'M').map(|w| w.code().unwrap_or(0) / 10).collect();
    let g4 = b.words.iter().any(|w| w.letter == b'G' && w.code() == Some(codes::G4));
    let path = g(GGroup::PathControl);
    let m_args = m_codes.iter().any(|&m| !stop_after(m));
    let mut out: Vec<String> = Vec::new();
    for w in &b.words {
        let keep = match w.letter {
            b'M' => stop_after(w.code().unwrap_or(0) / 10) == stops,
            _ if stops => false,
            b'G' => match w.code().and_then(codes::g_code) {
                Some((GGroup::NonModal, _)) => w.code() == Some(codes::G4),
                Some((group, _)) => matches!(
                    group,
                    GGroup::Plane
                        | GGroup::PathControl
                        | GGroup::SpindleMode
                        | GGroup::CutterComp
                        | GGroup::LatheDiameter
                        | GGroup::Polar
                        | GGroup::Rotation
                ),
                None => false,
            },
            b'S' | b'T' => true,
            b'P' => g4 || path || (m_args && !g(GGroup::Motion) && !g(GGroup::NonModal)),
            b'Q' => path || (m_args && !g(GGroup::Motion)),
            b'E' => m_args,
            b'L' => m_codes.contains(&66),
            _ => false,
        };
        if keep {
            out.push(word_text(w.span));
        }
    }
    if !stops {
        for c in &b.comments {
            out.push(word_text(c.span));
        }
    }
    out.join(" ")
}
