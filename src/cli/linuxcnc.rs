//! `gcode-reshape linuxcnc IN --machine M -o JOB.ngc [post's options]`: the job for LinuxCNC,
//! the program and its streams beside it, all or nothing; `gcode-reshape linuxcnc-config
//! --machine M -o DIR [--drives pid]`: the LinuxCNC configuration of the profile.

use std::path::{Path, PathBuf};

use gcode_reshape::linuxcnc;

use super::post::{report_kind, report_text};
use super::{
    CmdResult, Failed, MotionProgress, file_error, load_profile, post_options, print_diags, read_text, write_all_atomic,
};
use crate::PostArgs;

pub fn job(input: &Path, args: &PostArgs, output: &Path) -> CmdResult {
    let (_, profile) = load_profile(&args.machine)?;
    let src = read_text(input)?;
    let svg = report_kind(args)?;
    let Some(name) = output.file_name().and_then(|n| n.to_str()).filter(|_| output.as_os_str() != "-") else {
        return Err(file_error(output, "the job's program needs a file name (its streams are written beside it)"));
    };
    let mut options = post_options(args, &profile)?;
    options.subs = gcode_reshape::interp::lang::SubFiles::gather(&src, &super::sub_files(input));
    let mut bar = MotionProgress::new("linuxcnc").hidden(args.quiet);
    let result = linuxcnc::post_job(&src, &profile, &options, name, &mut |done, total| bar.update(done, total));
    bar.finish();
    let (out, job) = match result {
        Ok(r) => r,
        Err(diags) => {
            print_diags(input, &src, &diags);
            return Err(Failed);
        }
    };
    print_diags(input, &src, &out.warnings);
    let paths: Vec<PathBuf> =
        (1..=job.streams.len()).map(|n| output.with_file_name(linuxcnc::stream_name(name, n))).collect();
    let mut files: Vec<(&Path, &[u8])> = vec![(output, job.program.as_bytes())];
    files.extend(paths.iter().zip(&job.streams).map(|(p, s)| (p.as_path(), s.text.as_bytes())));
    let report = svg.map(|svg| report_text(&out, &profile, svg));
    if let (Some(path), Some(text)) = (args.report.as_deref(), &report) {
        files.push((path, text.as_bytes()));
    }
    write_all_atomic(&files)?;
    if !args.quiet {
        eprintln!(
            "{}: {}; {} beside {}",
            input.display(),
            out.summary.line(),
            plural(job.streams.len(), "stream"),
            output.display()
        );
    }
    Ok(())
}

pub fn config(machine: &Path, dir: &Path, drives: linuxcnc::Drives) -> CmdResult {
    let (_, profile) = load_profile(machine)?;
    let files = linuxcnc::config_with(&profile, drives).map_err(|e| file_error(machine, e))?;
    std::fs::create_dir_all(dir).map_err(|e| file_error(dir, format!("cannot create the folder: {e}")))?;
    let paths: Vec<PathBuf> = files.iter().map(|f| dir.join(&f.name)).collect();
    let contents: Vec<(&Path, &[u8])> =
        paths.iter().zip(&files).map(|(p, f)| (p.as_path(), f.text.as_bytes())).collect();
    write_all_atomic(&contents)?;
    for (path, _) in paths.iter().zip(&files).filter(|(_, f)| f.executable) {
        set_executable(path)?;
    }
    eprintln!(
        "{}: LinuxCNC configuration of `{}`; run it with `linuxcnc {}`",
        dir.display(),
        profile.name,
        paths[0].display()
    );
    Ok(())
}

fn set_executable(path: &Path) -> CmdResult {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .map_err(|e| file_error(path, format!("cannot make it executable: {e}")))
}

fn plural(n: usize, what: &str) -> String {
    format!("{n} {what}{}", if n == 1 { "" } else { "s" })
}
