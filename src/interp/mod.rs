//! `Program` -> `Toolpath`: modal state (units, distance mode, plane, feed, motion mode)
//! turns blocks into motion sections of curves and passthrough blocks kept with their exact
//! source text, in order. All coordinates are absolute program coordinates in mm.

use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Vec3};
use crate::syntax::Program;

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Options {
    /// Block delete switch: when on, blocks starting with `/` are skipped. Off by default.
    pub block_delete: bool,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Toolpath {
    pub items: Vec<Item>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// A block (or the non-motion remainder of one) written out unchanged; the machine stands here.
    Pass(Pass),
    /// A run of feed moves from rest to rest.
    Section(Section),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Pass {
    /// Exact source text of the block, without the line ending (for a feed block that also
    /// holds other words, the block with its motion words removed).
    pub text: String,
    /// 1-based source line.
    pub line: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// Where the machine stands when the section starts (mm, absolute).
    pub start: Vec3,
    pub moves: Vec<Move>,
    /// Blocks inside the section that do not stop the machine (comments, F or S alone):
    /// written when the motion reaches the end of move `after_move`.
    pub inline: Vec<InlinePass>,
    /// How the dense blocks of this section must be written to fit the program around them.
    pub output: OutputMode,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    pub curve: Curve,
    pub feed: Feed,
    /// 1-based source line and span of the block.
    pub line: u32,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Feed {
    /// G94: path feed in mm/s (already converted from the program's units per minute).
    Rate { mm_s: f64 },
    /// G93: the block takes this long.
    InverseTime { duration_s: f64 },
}

#[derive(Clone, Debug, PartialEq)]
pub struct InlinePass {
    pub after_move: usize,
    pub pass: Pass,
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputMode {
    /// G20 in force: coordinates are written in inches.
    pub inch: bool,
    /// G91 in force: coordinates are written as increments.
    pub incremental: bool,
    /// G93 was in force in the input (then no `G94` follows the section).
    pub inverse_time: bool,
    /// The F word in force after the section, as the program wrote it (its units per minute), to restore after `G94`.
    pub feed: Option<f64>,
}

/// Interprets a parsed program. Never panics; errors are reported with the block's span.
pub fn interpret(program: &Program, src: &str, options: &Options) -> (Toolpath, Vec<Diagnostic>) {
    let _ = (program, src, options);
    (Toolpath::default(), vec![Diagnostic::error(Span::default(), "interpreter not built yet")])
}
