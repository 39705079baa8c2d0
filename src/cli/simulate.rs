//! `gcode-reshape simulate`: the tracking error table to stdout, the sensor log to `--log`.

use std::path::Path;

use gcode_reshape::pipeline::post::{PostOptions, post};
use gcode_reshape::pipeline::simulate::{SimulateOptions, simulate};
use gcode_reshape::report;
use gcode_reshape::servo::log;

use super::{
    CmdResult, Failed, MotionProgress, file_error, load_profile, print_diags, read_text, shape_options, write_atomic,
};
use crate::ShapeArgs;

pub fn run(
    input: &Path,
    machine: &Path,
    shape: &ShapeArgs,
    reshape: bool,
    log_path: Option<&Path>,
    plot: Option<&Path>,
) -> CmdResult {
    if let Some(p) = plot.filter(|p| p.extension().is_none_or(|e| e != "svg")) {
        return Err(file_error(p, "the plot must be an .svg file"));
    }
    let src = read_text(input)?;
    let (_, profile) = load_profile(machine)?;
    let mut shaping = shape_options(shape, machine, &profile)?;
    shaping.subs = gcode_reshape::interp::lang::SubFiles::gather(&src, &super::sub_files(input));
    let options = SimulateOptions {
        reshape: reshape.then(|| shaping.clone()),
        interp: shaping.interp.clone(),
        subs: shaping.subs.clone(),
        ..Default::default()
    };
    let mut bar = MotionProgress::new("simulate");
    let result = simulate(&src, &profile, &options, &mut |done, total| bar.update(done, total));
    bar.finish();
    let out = match result {
        Ok(out) => out,
        Err(diags) => {
            print_diags(input, &src, &diags);
            return Err(Failed);
        }
    };
    print_diags(input, &src, &out.warnings);
    if let Some(path) = log_path {
        if out.log.axes.is_empty() {
            return Err(file_error(input, "no axis moves: there is no sensor log to write"));
        }
        write_atomic(path, log::write(&out.log, out.pos_decimals).as_bytes())?;
    }
    if let Some(path) = plot {
        // The same twin runs as `post --report`: before (and after, with --reshape) per axis.
        let post_options = PostOptions { no_reshape: !reshape, ..shaping };
        let posted = post(&src, &profile, &post_options, &mut |_, _| {}).map_err(|diags| {
            print_diags(input, &src, &diags);
            Failed
        })?;
        write_atomic(path, report::svg(&posted.report(&profile)).as_bytes())?;
    }
    print!("{}", out.table());
    Ok(())
}
