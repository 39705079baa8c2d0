//! `gcode-reshape batch DIR --machine M -o OUTDIR [--jobs N]`: every program under DIR to the
//! same relative path under OUTDIR, in parallel; a failing job does not stop the others.

use std::io::IsTerminal as _;
use std::path::{Path, PathBuf};
use std::time::Duration;

use gcode_reshape::machine::Profile;
use gcode_reshape::pipeline::post::{Keep, PostOptions, post_with};
use gcode_reshape::report::Report;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use rayon::prelude::*;

use super::{CmdResult, Failed, Rendered, file_error, read_text, render, write_atomic};
use crate::PostArgs;

/// File endings that `batch` takes as G-code programs.
const PROGRAM_EXTENSIONS: [&str; 4] = ["nc", "ngc", "tap", "gcode"];

/// The outcome of one job, printed in the summary.
struct JobReport {
    rel: PathBuf,
    /// Rendered diagnostics (errors and warnings), printed after the bars are gone.
    diagnostics: Rendered,
    ok: bool,
    /// The job's figures (sections, cycle time, the twin's tracking error), when it ran.
    figures: Option<Report>,
}

pub fn run(dir: &Path, args: &PostArgs, output: &Path, jobs: Option<usize>) -> CmdResult {
    let (_, profile) = super::load_profile(&args.machine)?;
    let options = super::post_options(args, &profile)?;
    let mut files = Vec::new();
    collect_programs(dir, dir, &mut files).map_err(|e| file_error(dir, format!("cannot read the folder: {e}")))?;
    files.sort();
    if files.is_empty() {
        eprintln!("{}: error: no .nc, .ngc, .tap or .gcode file under this folder", dir.display());
        return Err(Failed);
    }
    let threads = jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| file_error(dir, format!("cannot start {threads} jobs: {e}")))?;

    let bars = MultiProgress::with_draw_target(if std::io::stderr().is_terminal() && !args.quiet {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let total = bars.add(ProgressBar::new(files.len() as u64));
    total.set_style(
        ProgressStyle::with_template("{prefix:>8} [{bar:30}] {pos}/{len} jobs  {elapsed_precise}")
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
    );
    total.set_prefix("batch");

    let reports: Vec<JobReport> = pool.install(|| {
        files
            .par_iter()
            .map(|rel| {
                let bar = bars.insert_before(&total, ProgressBar::new(1000));
                bar.set_style(
                    ProgressStyle::with_template("{prefix:>8} [{bar:30}] {percent:>3}%  {msg}")
                        .unwrap_or_else(|_| ProgressStyle::default_bar())
                        .progress_chars("=> "),
                );
                bar.set_prefix("job");
                bar.set_message(rel.display().to_string());
                bar.enable_steady_tick(Duration::from_millis(200));
                let report = run_job(dir, output, rel, &profile, &options, &bar);
                bar.finish_and_clear();
                bars.remove(&bar);
                total.inc(1);
                report
            })
            .collect()
    });
    total.finish_and_clear();

    let mut failed = 0;
    for r in &reports {
        r.diagnostics.print();
        failed += usize::from(!r.ok);
    }
    println!("{}", summary_header());
    for r in &reports {
        println!("{}", summary_line(r));
    }
    println!("{} jobs, {} ok, {} failed", reports.len(), reports.len() - failed, failed);
    if failed == 0 { Ok(()) } else { Err(Failed) }
}

/// Posts one program; writes its output whole or not at all.
fn run_job(
    dir: &Path,
    output: &Path,
    rel: &Path,
    profile: &Profile,
    options: &PostOptions,
    bar: &ProgressBar,
) -> JobReport {
    let input = dir.join(rel);
    let name = input.display().to_string();
    let fail = |diagnostics: Rendered| JobReport { rel: rel.to_path_buf(), diagnostics, ok: false, figures: None };
    let Ok(src) = read_text(&input) else {
        return fail(Rendered::default());
    };
    let mut progress = |done: f64, total: f64| {
        if total > 0.0 {
            bar.set_position((1000.0 * done / total) as u64);
        }
    };
    let subs = gcode_reshape::interp::lang::SubFiles::gather(&src, &super::sub_files(&input));
    let options = &PostOptions { subs, ..options.clone() };
    // The figures of the summary are built section by section as the job streams.
    match post_with(&src, profile, options, Keep::Report, &mut progress) {
        Ok(out) => {
            let target = output.join(rel);
            let written = target
                .parent()
                .map_or(Ok(()), std::fs::create_dir_all)
                .map_err(|e| file_error(&target, format!("cannot create the folder: {e}")))
                .and_then(|_| write_atomic(&target, out.text.as_bytes()));
            JobReport {
                rel: rel.to_path_buf(),
                diagnostics: render(&name, &src, &out.warnings),
                ok: written.is_ok(),
                figures: out.figures,
            }
        }
        Err(diags) => fail(render(&name, &src, &diags)),
    }
}

const JOB_WIDTH: usize = 40;

fn summary_header() -> String {
    format!(
        "{:<JOB_WIDTH$} {:>8} {:>12} {:>11} {:>11} {:>13} status",
        "job", "sections", "cycle (s)", "before (um)", "after (um)", "beyond limits"
    )
}

/// One job of the summary: relative path first and status last (scripts rely on both); the
/// tracking errors are the largest over the axes of the twin's runs of the planned trajectory
/// (before) and of the written command (after), "-" where the profile has no `plant`; the axes
/// whose command goes beyond their velocity or acceleration limits (a controller that enforces
/// its own would clip it), "-" for none.
fn summary_line(r: &JobReport) -> String {
    let status = if r.ok { "ok" } else { "FAILED" };
    let dash = || "-".to_string();
    let (sections, cycle, before, after, beyond) = match (&r.figures, r.ok) {
        (Some(f), true) => {
            let worst = |pick: fn(&gcode_reshape::report::AxisReport) -> Option<f64>| {
                f.axes.iter().filter_map(pick).reduce(f64::max).map_or_else(dash, |v| format!("{v:.1}"))
            };
            (
                f.sections.to_string(),
                format!("{:.3}", f.cycle_time_s),
                worst(|a| a.before.map(|e| e.max_um)),
                worst(|a| a.after.map(|e| e.max_um)),
                Some(f.axes.iter().filter(|a| a.exceeds_limits).map(|a| a.axis.to_uppercase()).collect::<String>())
                    .filter(|s| !s.is_empty())
                    .unwrap_or_else(dash),
            )
        }
        _ => (dash(), dash(), dash(), dash(), dash()),
    };
    format!("{:<JOB_WIDTH$} {sections:>8} {cycle:>12} {before:>11} {after:>11} {beyond:>13} {status}", r.rel.display())
}

/// Every program file under `dir`, as paths relative to `root`. Links are not followed.
fn collect_programs(root: &Path, dir: &Path, out: &mut Vec<PathBuf>) -> std::io::Result<()> {
    for entry in std::fs::read_dir(dir)? {
        let entry = entry?;
        let path = entry.path();
        let kind = entry.file_type()?;
        if kind.is_dir() {
            collect_programs(root, &path, out)?;
        } else if kind.is_file() && is_program(&path) {
            out.push(path.strip_prefix(root).unwrap_or(&path).to_path_buf());
        }
    }
    Ok(())
}

fn is_program(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| PROGRAM_EXTENSIONS.iter().any(|x| x.eq_ignore_ascii_case(e)))
}
