//! Clean dense sections (SPEC.md): every program of the shared corpus that the front end
//! accepts, posted with the shipped machines, reshaped and not. Between a `G93` and the end of
//! its section there is nothing but the section's dense `G1` blocks, each with its F (and its S
//! where the program sets one), comments and LinuxCNC's motion-synchronised outputs. Where
//! LinuxCNC's stand-alone interpreter `rs274` is installed (CI installs it; with `CI=true` its
//! absence fails the test), every output of a program that rs274 accepts is accepted too, its
//! rapids are the input's that stay the controller's (the others are dense rapids that end where
//! the input's do), and its feed moves are the ones our own front end reads in it.

#[path = "shared/corpus.rs"]
mod shared_corpus;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::{Item, Options, Rapids, Section};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::front_end;
use gcode_reshape::pipeline::post::{Keep, PostOptions, post_with};
use rayon::prelude::*;
use shared_corpus::{corpus, files};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

/// The posts each program gets: machine and `--no-reshape`.
/// Outputs larger than this are not read by rs274 (it reads some 4 MB/s; the largest corpus
/// outputs are over 100 MB): said in a note, checked for clean sections all the same.
const RS274_MAX_BYTES: usize = 16 << 20;

const RUNS: [(&str, bool); 5] =
    [("paper-test1", false), ("paper-test1", true), ("paper-test2", false), ("cam-3axis", false), ("cam-3axis", true)];

fn profile(name: &str) -> Profile {
    let src = std::fs::read_to_string(format!("{ROOT}/machines/{name}.toml")).expect("a shipped profile");
    machine::load(&src).expect("the shipped profile loads")
}

fn in_ci() -> bool {
    std::env::var("CI").is_ok_and(|v| v == "true")
}

/// `rs274` on PATH, or `None` with a note (a failure in CI, which installs it).
fn rs274() -> Option<PathBuf> {
    let found =
        std::env::var_os("PATH").and_then(|p| std::env::split_paths(&p).map(|d| d.join("rs274")).find(|p| p.is_file()));
    if found.is_none() {
        assert!(!in_ci(), "rs274 is not installed: .ci/run installs linuxcnc-uspace, which brings it");
        println!("note: rs274 (LinuxCNC's interpreter) is not installed; the rs274 checks are skipped");
    }
    found
}

/// One canonical move that rs274 printed: `kind` the call's name, `args` its printed
/// arguments, `mm` the end point in mm (from the length units in force).
#[derive(Debug)]
struct Canon {
    kind: String,
    args: String,
    mm: [f64; 3],
}

/// rs274 run on `path`. A run that ends before it started (it writes `executing` to stderr
/// once it has; seen once in CI, with nothing printed) or dies of a signal (a SIGBUS seen on a
/// loaded machine) says nothing of the program, which rs274 refuses with exit 1 and a
/// message: such a run is made again, at most twice, with a note.
/// LinuxCNC 2.9's rs274 keeps the tool table it loads in shared memory (its `tooldata`), so two
/// at once with different tables can see each other's: one at a time.
static RS274_ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn run_rs274(rs274: &Path, path: &Path, tools: &Path) -> Result<std::process::Output, String> {
    let mut attempt = 0;
    loop {
        let _one = RS274_ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
        let out = Command::new(rs274)
            .arg("-t")
            .arg(tools)
            .arg("-g")
            .arg(path)
            .stdin(Stdio::null())
            .output()
            .map_err(|e| format!("rs274 does not run: {e}"))?;
        let started = String::from_utf8_lossy(&out.stderr).contains("executing");
        if out.status.success() || (started && out.status.code().is_some()) || attempt == 2 {
            return Ok(out);
        }
        println!("note: rs274 on {} ended ({}) without a verdict; run again", path.display(), out.status);
        attempt += 1;
    }
}

/// LinuxCNC's interpreter on `path`: its canonical moves, or its error message.
fn canon(rs274: &Path, path: &Path, tools: &Path) -> Result<Vec<Canon>, String> {
    let out = run_rs274(rs274, path, tools)?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let said: Vec<&str> = stderr.lines().filter(|l| !l.trim().is_empty() && *l != "executing").take(2).collect();
        let last = stdout.lines().last().unwrap_or("");
        return Err(format!("{} ({}; its last output line: {last:?})", said.join(" | "), out.status));
    }
    let mut scale = 1.0;
    let mut moves = Vec::new();
    for line in stdout.lines() {
        // `   12 N..... CALL(args)`, or the block's own N number in place of the dots.
        let mut fields = line.trim_start().splitn(3, ' ');
        let (Some(_), Some(n), Some(call)) = (fields.next(), fields.next(), fields.next()) else { continue };
        if !n.starts_with('N') {
            continue;
        }
        let call = call.trim();
        let Some((kind, args)) = call.split_once('(') else { continue };
        let args = args.trim_end_matches(')');
        match kind {
            "USE_LENGTH_UNITS" => {
                scale = match args {
                    "CANON_UNITS_INCHES" => 25.4,
                    "CANON_UNITS_CM" => 10.0,
                    _ => 1.0,
                }
            }
            "STRAIGHT_TRAVERSE" | "STRAIGHT_FEED" | "ARC_FEED" => {
                let v: Vec<f64> = args.split(',').filter_map(|a| a.trim().parse().ok()).collect();
                // ARC_FEED(first_end, second_end, first_axis, second_axis, rotation, axis_end, ...):
                // its end point in XYZ is known only with the plane; a dense output has none.
                let mm = if kind == "ARC_FEED" { [f64::NAN; 3] } else { [v[0] * scale, v[1] * scale, v[2] * scale] };
                moves.push(Canon { kind: kind.to_string(), args: args.to_string(), mm });
            }
            _ => {}
        }
    }
    Ok(moves)
}

/// A tool table with every tool number the program names (T words), and T0 to T99.
fn tool_table(src: &str, path: &Path) {
    let mut max = 99;
    let bytes = src.as_bytes();
    for (i, c) in bytes.iter().enumerate() {
        if c.eq_ignore_ascii_case(&b'T') {
            let digits: String = bytes[i + 1..].iter().take_while(|b| b.is_ascii_digit()).map(|&b| b as char).collect();
            if let Ok(t) = digits.parse::<u32>() {
                max = max.max(t.min(10_000));
            }
        }
    }
    let table: String = (0..=max).map(|t| format!("T{t} P{t} D0.1 Z0 ;\n")).collect();
    std::fs::write(path, table).expect("the tool table is written");
}

/// Whether a line (comments removed) may stand inside a dense section: a dense G1 with its F
/// and maybe an S, or a motion-synchronised output.
fn dense_line(code: &str) -> bool {
    // A word: its letter, then a number (a sign only where `signed`).
    let word = |w: &str, letters: &str, signed: bool| {
        let Some(l) = w.chars().next().filter(|l| letters.contains(*l)) else { return false };
        let n = &w[l.len_utf8()..];
        let n = if signed { n.strip_prefix('-').unwrap_or(n) } else { n };
        !n.is_empty() && n.bytes().all(|b| b.is_ascii_digit() || b == b'.') && n.parse::<f64>().is_ok()
    };
    let words: Vec<&str> = code.split(' ').collect();
    match words.as_slice() {
        ["G1", rest @ ..] => {
            let axes = rest.iter().take_while(|w| word(w, "XYZ", true)).count();
            axes > 0
                && match &rest[axes..] {
                    [f] => word(f, "F", false),
                    [f, s] => word(f, "F", false) && word(s, "S", false),
                    _ => false,
                }
        }
        [m, p] if ["M62", "M63", "M64", "M65"].contains(m) => word(p, "P", false),
        [m, e, q] if ["M67", "M68"].contains(m) => word(e, "E", false) && word(q, "Q", true),
        _ => false,
    }
}

/// The text of a line without its comments.
fn code_of(line: &str) -> String {
    let mut out = String::new();
    let mut depth = 0;
    for c in line.chars() {
        match c {
            ';' if depth == 0 => break,
            '(' => depth += 1,
            ')' if depth > 0 => depth -= 1,
            c if depth == 0 => out.push(c),
            _ => {}
        }
    }
    out.trim().to_string()
}

/// The clean-section rule on one output: each section that moves is a `G93`, its dense blocks
/// (one per period of its command, `blocks[i]`) with only comments and synchronised outputs
/// between them, then `G94` unless the program was in inverse time.
fn check_clean(text: &str, sections: &[(&Section, usize)]) -> Result<(), String> {
    let mut lines = text.lines().enumerate();
    for (i, &(s, blocks)) in sections.iter().enumerate() {
        if blocks == 0 {
            continue;
        }
        lines.find(|(_, l)| code_of(l) == "G93").ok_or(format!("section {i}: no G93"))?;
        let mut seen = 0;
        for (n, l) in lines.by_ref() {
            let code = code_of(l);
            if code.starts_with("G1 ") {
                if !dense_line(&code) {
                    return Err(format!("line {}: not a dense block: {l}", n + 1));
                }
                seen += 1;
                if seen == blocks {
                    break;
                }
            } else if !(code.is_empty() || dense_line(&code)) {
                return Err(format!("line {}: inside section {i}: {l}", n + 1));
            }
        }
        if seen < blocks {
            return Err(format!("section {i}: {seen} of its {blocks} dense blocks"));
        }
        if s.output.inverse_time {
            continue;
        }
        for (n, l) in lines.by_ref() {
            let code = code_of(l);
            if code == "G94" {
                break;
            }
            if !(code.is_empty() || dense_line(&code)) {
                return Err(format!("line {}: after the dense blocks of section {i}, before G94: {l}", n + 1));
            }
        }
    }
    Ok(())
}

/// Feed moves that rs274 prints as moving, in mm: our own front end's reading of a program.
fn our_feeds(text: &str) -> Vec<[f64; 3]> {
    // The output's G0s are rapids, not feed moves: read as the controller's.
    let (toolpath, _) = front_end(text, &Options { rapids: Rapids::Controller, ..Options::default() });
    let mut out = Vec::new();
    for item in &toolpath.items {
        if let Item::Section(s) = item {
            let mut at: [f64; 3] = s.start.into();
            for m in &s.moves {
                let end: [f64; 3] = m.curve.end_point().into();
                // A move rs274 prints as the point before (its 4 decimals of a mm, the units
                // of the dense blocks) is none to it: the first block of a section after a
                // standstill, whose ramp starts below the written digits, restating an axis
                // the program set in inches (-0.0984 in is -2.49936 mm, written -2.4994).
                let printed = |v: f64| (v * 1e4).round();
                if (0..3).any(|k| printed(end[k]) != printed(at[k])) {
                    out.push(end);
                }
                at = end;
            }
        }
    }
    out
}

/// What one program gave: outputs made, outputs rs274 read, and what went wrong, a line each.
#[derive(Default)]
struct Checked {
    outputs: usize,
    read_by_rs274: usize,
    failures: Vec<String>,
}

/// One program through every run.
fn check_program(path: &Path, profiles: &[Profile], rs274: Option<&Path>, dir: &Path) -> Checked {
    let mut checked = Checked::default();
    let Ok(src) = std::fs::read_to_string(path) else { return checked };
    // Programs in the RS274/NGC language are held to rs274 by tests/language.rs; posting them
    // is the same pipeline past the front end, and LinuxCNC's arc tests among them (radii of
    // kilometres, days of motion) would take this test's time and memory.
    if gcode_reshape::syntax::ngc::uses_language(&src) {
        return checked;
    }
    let (toolpath, diags) = front_end(&src, &Options::default());
    if has_errors(&diags) {
        return checked;
    }
    let name = path.display().to_string();
    let stem = name.replace(['/', '.'], "_");
    let tools = dir.join(format!("{stem}.tbl"));
    tool_table(&src, &tools);
    let input = rs274.and_then(|rs| canon(rs, path, &tools).ok());
    let failures = &mut checked.failures;
    for (run, (profile, &(machine, no_reshape))) in profiles.iter().zip(&RUNS).enumerate() {
        let what = format!("{name} on {machine}{}", if no_reshape { " --no-reshape" } else { "" });
        let options = PostOptions { no_reshape, ..PostOptions::default() };
        let out = match post_with(&src, profile, &options, Keep::Sections, &mut |_, _| {}) {
            Ok(out) => out,
            Err(d) => {
                // A job beyond the machine's travel or limits is refused, rightly; say which.
                println!("note: {what}: not posted: {}", d.iter().find(|d| d.is_error()).map_or("", |d| &d.message));
                continue;
            }
        };
        checked.outputs += 1;
        let sections: Vec<(&Section, usize)> = toolpath
            .items
            .iter()
            .filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None })
            .zip(&out.sections)
            .map(|(s, o)| {
                let c = o.command();
                let moves = c.first().is_some_and(|f| c.iter().any(|p| p != f));
                (s, if moves { c.len() - 1 } else { 0 })
            })
            .collect();
        if let Err(e) = check_clean(&out.text, &sections) {
            failures.push(format!("{what}: {e}"));
            continue;
        }
        let (Some(rs), Some(input)) = (rs274, &input) else { continue };
        if out.text.len() > RS274_MAX_BYTES {
            println!("note: {what}: {} MB, not read by rs274", out.text.len() >> 20);
            continue;
        }
        checked.read_by_rs274 += 1;
        let written = dir.join(format!("{stem}.{run}.ngc"));
        std::fs::write(&written, &out.text).expect("the output is written");
        let output = match canon(rs, &written, &tools) {
            Ok(c) => c,
            Err(e) => {
                failures.push(format!("{what}: rs274 takes the input but refuses the output: {e}"));
                continue;
            }
        };
        let _ = std::fs::remove_file(&written);
        let traverses = |c: &[Canon]| {
            c.iter().filter(|m| m.kind == "STRAIGHT_TRAVERSE").map(|m| m.args.clone()).collect::<Vec<_>>()
        };
        // The controller's own rapids are the input's, in order; every other input rapid is a
        // dense rapid of the output (SPEC.md "The whole timeline"), whose blocks end at its end.
        let (ins, outs) = (traverses(input), traverses(&output));
        let mut theirs = ins.iter();
        if !outs.iter().all(|o| theirs.any(|i| i == o)) {
            failures.push(format!("{what}: rs274 reads rapids in the output that the input does not make"));
            continue;
        }
        let near =
            |a: [f64; 3], b: [f64; 3]| (0..3).all(|k| (a[k] - b[k]).abs() <= 3e-3 || (a[k].is_nan() && b[k].is_nan()));
        let mut written = output.iter();
        if let Some(m) =
            input.iter().filter(|m| m.kind == "STRAIGHT_TRAVERSE").find(|m| !written.any(|o| near(o.mm, m.mm)))
        {
            failures.push(format!("{what}: the input's rapid to {:?} is not in the output", m.mm));
            continue;
        }
        let mut feeds = Vec::new();
        let mut at = [f64::NAN; 3];
        for m in output.iter() {
            if m.kind != "STRAIGHT_TRAVERSE" && m.mm != at {
                feeds.push(m.mm);
            }
            at = m.mm;
        }
        let ours = our_feeds(&out.text);
        // rs274 prints 4 decimals of the units in force: half a unit of the 4th, in inches at most.
        let tolerance = 0.5e-4 * 25.4 + 1e-9;
        if feeds.len() != ours.len() {
            failures.push(format!(
                "{what}: rs274 reads {} feed moves in the output, we read {}",
                feeds.len(),
                ours.len()
            ));
        } else if let Some(i) = (0..feeds.len()).find(|&i| (0..3).any(|a| (feeds[i][a] - ours[i][a]).abs() > tolerance))
        {
            failures.push(format!("{what}: feed move {i}: rs274 reads {:?}, we read {:?}", feeds[i], ours[i]));
        }
    }
    checked
}

#[test]
fn every_corpus_output_has_clean_sections_that_linuxcnc_takes() {
    let Some(root) = corpus() else { return };
    let rs274 = rs274();
    let profiles: Vec<Profile> = RUNS.iter().map(|(m, _)| profile(m)).collect();
    let mut programs = Vec::new();
    files(&root, &mut programs);
    let dir = std::env::temp_dir().join(format!("gcode-reshape-clean-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("a scratch folder");
    let results: Vec<Checked> =
        programs.par_iter().map(|p| check_program(p, &profiles, rs274.as_deref(), &dir)).collect();
    let _ = std::fs::remove_dir_all(&dir);
    let outputs: usize = results.iter().map(|r| r.outputs).sum();
    let read: usize = results.iter().map(|r| r.read_by_rs274).sum();
    let failures: Vec<&String> = results.iter().flat_map(|r| &r.failures).collect();
    println!("{outputs} outputs checked, {read} of them read by rs274 too");
    // 56 plain programs are accepted today (those in the RS274/NGC language are left out, see
    // check_program), and every one posts on the shipped machines; rs274 takes most of them as
    // input (a broken rs274 must not pass for a clean corpus).
    assert!(outputs >= 50 * RUNS.len(), "only {outputs} outputs were made");
    assert!(rs274.is_none() || read >= 25 * RUNS.len(), "rs274 read only {read} outputs");
    assert!(
        failures.is_empty(),
        "{} failures:\n{}",
        failures.len(),
        failures.iter().map(|s| s.as_str()).collect::<Vec<_>>().join("\n")
    );
}

#[test]
fn dense_lines() {
    for ok in ["G1 X1.0000 F60000", "G1 X-1.0000 Y2.0000 Z0.5000 F60000 S1000", "M62 P1", "M67 E0 Q-2.5"] {
        assert!(dense_line(ok), "{ok}");
    }
    for bad in ["G1 X1.0000", "F300", "G17", "N100", "G1 X1.0000 F60000 M3", "G01 X1 F600", "S1000"] {
        assert!(!dense_line(bad), "{bad}");
    }
    assert_eq!(code_of("G1 X1 (a (b)) F2 ; c"), "G1 X1  F2");
}

#[test]
fn a_block_inside_a_section_is_found() {
    let (toolpath, _) = front_end("G0 X0 Y0\nG1 X1 F600\nM30\n", &Options::default());
    let Some(Item::Section(s)) = toolpath.items.iter().find(|i| matches!(i, Item::Section(_))) else { panic!() };
    let clean = "G0 X0 Y0\nG93\nG1 X0.5000 F60000\n(c)\nM62 P1\nG1 X1.0000 F60000 S100\nG94\nF600\nM30\n";
    assert_eq!(check_clean(clean, &[(s, 2)]), Ok(()));
    for dirty in ["G1 X1 Y0", "F300", "N10", "G17", "S100"] {
        assert!(check_clean(&clean.replace("(c)", dirty), &[(s, 2)]).is_err(), "{dirty}");
    }
    // After the last dense block and before G94, too; and a section cut short.
    assert!(check_clean(&clean.replace("G94", "F300\nG94"), &[(s, 2)]).is_err());
    assert!(check_clean(clean, &[(s, 3)]).is_err());
}
