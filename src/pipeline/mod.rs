//! The jobs the binary runs, as library calls: text and profile in, text and figures out.
//! No file, terminal or clock here: progress is a callback.

pub mod bounds;
pub mod expand;
pub mod post;
pub mod safety;
pub mod simulate;
pub mod timeline;
pub mod train;

use crate::diag::Diagnostic;
use crate::interp::{self, Toolpath};

/// Parse and interpret: the front end shared by every command (`interp::front_end`, with no
/// subroutine files). The diagnostics of both stages together, in source order (a stable
/// sort: on one line, the parser's first).
pub fn front_end(src: &str, options: &interp::Options) -> (Toolpath, Vec<Diagnostic>) {
    interp::front_end(src, options, &|_| None)
}

/// Progress of a long job: `done` out of `total` seconds of motion.
pub type Progress<'a> = &'a mut dyn FnMut(f64, f64);
