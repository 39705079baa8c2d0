//! `gcode-reshape check FILE... [--machine M.toml] [--dialect D]`: parse and interpret, print
//! every diagnostic.

use std::path::{Path, PathBuf};

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::front_end;
use gcode_reshape::interp::{Dialect, Options};

use super::{CmdResult, Failed, load_profile, print_diags, read_text, sub_files};
use crate::DialectArg;

pub fn run(inputs: &[PathBuf], block_delete: bool, machine: Option<&Path>, dialect: Option<DialectArg>) -> CmdResult {
    // `--dialect` overrides the profile's; with neither, LinuxCNC's (SPEC.md).
    let profile = machine.map(load_profile).transpose()?.map(|p| p.1);
    let dialect = match (dialect, &profile) {
        (Some(d), _) => d.into(),
        (None, Some(p)) => p.dialect,
        (None, None) => Dialect::default(),
    };
    let max_iterations = profile.and_then(|p| p.max_iterations);
    let options = Options { block_delete, dialect, max_iterations, ..Options::default() };
    let mut ok = true;
    for path in inputs {
        let Ok(src) = read_text(path) else {
            ok = false;
            continue;
        };
        let (_, diags) = front_end(&src, &options, &sub_files(path));
        print_diags(path, &src, &diags);
        ok &= !has_errors(&diags);
    }
    if ok { Ok(()) } else { Err(Failed) }
}
