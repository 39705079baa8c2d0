//! `post`: plan, reshape and emit a whole program.

use crate::diag::Diagnostic;
use crate::machine::Profile;
use crate::reshape::Method;

use super::Progress;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOptions {
    /// `--no-reshape`: write the planned trajectory itself.
    pub no_reshape: bool,
    pub method: Method,
    /// `--friction none`: reshape for inertia and damping alone.
    pub friction_none: bool,
    pub interp: crate::interp::Options,
}

/// What `post` produced: the program text, warnings, and the figures of the report.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PostOutput {
    pub text: String,
    pub warnings: Vec<Diagnostic>,
}

/// Runs the main job on one program. Errors are diagnostics on the program's text.
pub fn post(
    src: &str,
    profile: &Profile,
    options: &PostOptions,
    progress: Progress,
) -> Result<PostOutput, Vec<Diagnostic>> {
    let _ = (src, profile, options, progress);
    Err(vec![Diagnostic::error(Default::default(), "post is not built yet")])
}
