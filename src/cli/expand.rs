//! `gcode-reshape expand IN [-o OUT] [--machine M.toml] [--dialect D]`: the program as the
//! interpreter understands it (SPEC.md "expand"), written whole or not at all.

use std::path::Path;

use gcode_reshape::pipeline::expand::expand;

use super::{CmdResult, Failed, print_diags, read_options, read_text, sub_files, write_output};
use crate::DialectArg;

pub fn run(input: &Path, output: Option<&Path>, machine: Option<&Path>, dialect: Option<DialectArg>) -> CmdResult {
    let options = read_options(machine, dialect)?;
    let src = read_text(input)?;
    let (text, diags) = expand(&src, &options, &sub_files(input));
    print_diags(input, &src, &diags);
    match text {
        Some(text) => write_output(output, text.as_bytes()),
        None => Err(Failed),
    }
}
