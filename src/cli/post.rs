//! `gcode-reshape post IN --machine M [-o OUT] [--no-reshape] [--report R.svg|R.json] ...`.

use std::path::Path;

use gcode_reshape::interp::lang::SubFiles;
use gcode_reshape::machine::Profile;
use gcode_reshape::pipeline::post::{Keep, PostOutput, post_with};
use gcode_reshape::report;

use super::{
    CmdResult, Failed, MotionProgress, file_error, load_profile, post_options, print_diags, read_text, sub_files,
    write_all_atomic, write_output,
};
use crate::PostArgs;

pub fn run(input: &Path, args: &PostArgs, output: Option<&Path>) -> CmdResult {
    let (_, profile) = load_profile(&args.machine)?;
    let src = read_text(input)?;
    let report_kind = report_kind(args)?;
    let mut options = post_options(args, &profile)?;
    options.subs = SubFiles::gather(&src, &sub_files(input));
    let mut bar = MotionProgress::new("post").hidden(args.quiet);
    // Each section is dropped once written; the report's figures are gathered as the job goes.
    let keep = if report_kind.is_some() { Keep::Report } else { Keep::Nothing };
    let result = post_with(&src, &profile, &options, keep, &mut |done, total| bar.update(done, total));
    bar.finish();
    let out: PostOutput = match result {
        Ok(out) => out,
        Err(diags) => {
            print_diags(input, &src, &diags);
            return Err(Failed);
        }
    };
    print_diags(input, &src, &out.warnings);
    if !args.quiet {
        eprintln!("{}: {}", input.display(), out.summary.line());
    }
    let Some((path, svg)) = args.report.as_deref().zip(report_kind) else {
        return write_output(output, out.text.as_bytes());
    };
    let report = report_text(&out, &profile, svg);
    // The program and its report are written together or not at all.
    match output.filter(|o| o.as_os_str() != "-") {
        Some(o) => write_all_atomic(&[(o, out.text.as_bytes()), (path, report.as_bytes())]),
        None => write_all_atomic(&[(path, report.as_bytes())]).and_then(|()| write_output(None, out.text.as_bytes())),
    }
}

/// Whether `--report` asks for an SVG (`Some(true)`), a JSON (`Some(false)`) or nothing.
pub fn report_kind(args: &PostArgs) -> Result<Option<bool>, Failed> {
    match &args.report {
        None => Ok(None),
        Some(r) => match r.extension().and_then(|e| e.to_str()) {
            Some("json") => Ok(Some(false)),
            Some("svg") => Ok(Some(true)),
            _ => Err(file_error(r, "the report must be a .json or .svg file")),
        },
    }
}

/// The report's text, SVG or JSON.
pub fn report_text(out: &PostOutput, profile: &Profile, svg: bool) -> String {
    let r = out.report(profile);
    if svg { report::svg(&r) } else { report::json(&r) }
}
