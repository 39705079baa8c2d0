//! `expand` as a library call (SPEC.md "expand"): the program run through the front end with
//! its trace on, written by `emit::expand`.

use crate::diag::{Diagnostic, has_errors};
use crate::interp::{Options, front_end, lang};

/// The expanded program, or `None` when the program has errors; with every diagnostic.
pub fn expand(src: &str, options: &Options, subs: lang::Resolver) -> (Option<String>, Vec<Diagnostic>) {
    let options = Options { trace: true, ..options.clone() };
    let (toolpath, diags) = front_end(src, &options, subs);
    if has_errors(&diags) {
        return (None, diags);
    }
    (Some(crate::emit::expand::write(&toolpath.trace)), diags)
}
