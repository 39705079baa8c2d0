//! `gcode-reshape post`.

use std::path::Path;

use super::{CmdResult, Failed};
use crate::PostArgs;

pub fn run(input: &Path, args: &PostArgs, output: Option<&Path>) -> CmdResult {
    let _ = (input, args, output);
    eprintln!("error: `post` is not built yet");
    Err(Failed)
}
