//! `gcode-reshape check FILE... [--machine M.toml] [--dialect D]`: parse and interpret, print
//! every diagnostic.

use std::path::{Path, PathBuf};

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::Options;
use gcode_reshape::interp::front_end;

use super::{CmdResult, Failed, print_diags, read_options, read_text, sub_files};
use crate::DialectArg;

pub fn run(inputs: &[PathBuf], block_delete: bool, machine: Option<&Path>, dialect: Option<DialectArg>) -> CmdResult {
    let options = Options { block_delete, ..read_options(machine, dialect)? };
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
