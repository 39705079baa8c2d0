//! `gcode-reshape check FILE... [--machine M.toml] [--dialect D]`: parse and interpret, print
//! every diagnostic.

use std::path::{Path, PathBuf};

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::{Dialect, Options};
use gcode_reshape::pipeline::front_end;

use super::{CmdResult, Failed, load_profile, print_diags, read_text};
use crate::DialectArg;

pub fn run(inputs: &[PathBuf], block_delete: bool, machine: Option<&Path>, dialect: Option<DialectArg>) -> CmdResult {
    // `--dialect` overrides the profile's; with neither, LinuxCNC's (SPEC.md).
    let dialect = match (dialect, machine) {
        (Some(d), _) => d.into(),
        (None, Some(m)) => load_profile(m)?.1.dialect,
        (None, None) => Dialect::default(),
    };
    let options = Options { block_delete, dialect, ..Options::default() };
    let mut ok = true;
    for path in inputs {
        let Ok(src) = read_text(path) else {
            ok = false;
            continue;
        };
        let (_, diags) = front_end(&src, &options);
        print_diags(path, &src, &diags);
        ok &= !has_errors(&diags);
    }
    if ok { Ok(()) } else { Err(Failed) }
}
