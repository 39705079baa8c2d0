//! `gcode-reshape check FILE...`: parse and interpret, print every diagnostic.

use std::path::PathBuf;

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::Options;
use gcode_reshape::pipeline::front_end;

use super::{CmdResult, Failed, print_diags, read_text};

pub fn run(inputs: &[PathBuf], block_delete: bool) -> CmdResult {
    let options = Options { block_delete };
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
