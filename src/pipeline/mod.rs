//! The jobs the binary runs, as library calls: text and profile in, text and figures out.
//! No file, terminal or clock here: progress is a callback.

pub mod bounds;
pub mod post;
pub mod safety;
pub mod simulate;
pub mod timeline;
pub mod train;

use crate::diag::Diagnostic;
use crate::interp::{self, Toolpath};
use crate::syntax;

/// Parse and interpret: the front end shared by every command. The diagnostics of both
/// stages together, in source order (a stable sort: on one line, the parser's first).
pub fn front_end(src: &str, options: &interp::Options) -> (Toolpath, Vec<Diagnostic>) {
    // Each block is interpreted as the parser hands it over: the program is never held whole.
    let mut interpreter = interp::Interpreter::new(src, options);
    let (_, tail, mut diags) = syntax::parse_each(src, &mut |b| interpreter.block(b));
    let (toolpath, more) = interpreter.finish(tail);
    diags.extend(more);
    diags.sort_by_key(|d| d.span.start);
    (toolpath, diags)
}

/// Progress of a long job: `done` out of `total` seconds of motion.
pub type Progress<'a> = &'a mut dyn FnMut(f64, f64);
