//! `gcode-reshape train`.

use std::path::Path;

use super::{CmdResult, Failed};

pub fn run(
    machine: &Path,
    log: &Path,
    output: Option<&Path>,
    identify_dynamics: bool,
    plot: Option<&Path>,
) -> CmdResult {
    let _ = (machine, log, output, identify_dynamics, plot);
    eprintln!("error: `train` is not built yet");
    Err(Failed)
}
