//! `gcode-reshape batch`.

use std::path::Path;

use super::{CmdResult, Failed};
use crate::PostArgs;

pub fn run(dir: &Path, args: &PostArgs, output: &Path, jobs: Option<usize>) -> CmdResult {
    let _ = (dir, args, output, jobs);
    eprintln!("error: `batch` is not built yet");
    Err(Failed)
}
