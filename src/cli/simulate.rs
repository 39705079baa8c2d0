//! `gcode-reshape simulate`.

use std::path::Path;

use super::{CmdResult, Failed};
use crate::ShapeArgs;

pub fn run(
    input: &Path,
    machine: &Path,
    reshape: Option<&ShapeArgs>,
    log: Option<&Path>,
    plot: Option<&Path>,
) -> CmdResult {
    let _ = (input, machine, reshape, log, plot);
    eprintln!("error: `simulate` is not built yet");
    Err(Failed)
}
