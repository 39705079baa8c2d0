//! `expand` (SPEC.md "expand") against LinuxCNC's interpreter and against `post`:
//!
//! - every corpus program that `expand` accepts and LinuxCNC's `rs274 -g` runs makes the same
//!   motions: the end points of every traverse, feed and arc, in order, in machine coordinates
//!   (rs274 prints program coordinates and the offsets it sets: SET_G5X_OFFSET, SET_G92_OFFSET,
//!   USE_TOOL_LENGTH_OFFSET; both sides with the same tool table). Runs where rs274 is
//!   installed; in CI (`CI=true`) its absence is a failure, as the corpus's;
//! - the output of `expand` is a program that `check` accepts and that `post --no-reshape`
//!   turns into the same dense blocks as the input (the samples, and programs with offsets and
//!   canned cycles).

#[path = "shared/corpus.rs"]
mod shared_corpus;
use shared_corpus::{SUBROUTINE_FILES, corpus, files};

use std::path::Path;
use std::process::Command;

use gcode_reshape::diag::has_errors;
use gcode_reshape::interp::{Options, ToolTable, Traced, front_end};
use gcode_reshape::pipeline::expand::expand;
use gcode_reshape::pipeline::post::{PostOptions, post};

const RS274: &str = "/usr/bin/rs274";
const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// The tool table both interpreters read.
const TOOLS: &str = "T1 P1 Z12.5 D6\nT2 P2 Z-3.25 D3\nT3 P3 Z40 D10\nT4 P4 Z7.5\nT5 P5 Z2\nT6 P6 Z6\nT10 P10 Z10\n";

/// LinuxCNC 2.9's rs274 keeps the tool table it loads in shared memory: two of this file's tests
/// running it at once fail each other's runs (seen as corpus programs silently not compared).
/// One at a time, as in tests/clean_sections.rs.
static RS274_ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs rs274 with `args`, alone.
fn run_rs274(args: &[&std::ffi::OsStr], dir: &Path) -> std::io::Result<std::process::Output> {
    let _one = RS274_ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    Command::new(RS274).args(args).current_dir(dir).output()
}

/// Programs whose motion is not compared, and why.
const NOT_COMPARED: &[(&str, &str)] = &[
    ("G6/", "Fanuc's G6.2 NURBS, which rs274 does not take"),
    // `T1 M06 G43 H1` on one line: after M6 the stand-alone rs274 takes the position back from
    // its canon in the coordinates before the G43 (LinuxCNC itself reads the machine's).
    ("nc_files/skeleton.ngc", "rs274's position after M6 with G43 on the same line"),
    // Arcs within LinuxCNC's inch tolerance of the end radius, beyond its mm one: written in
    // mm as pieces of the same spiral, more motions than rs274's (`inch_spirals_in_pieces`).
    ("good-arc.big.imperial.center-format.ngc", "an inch spiral written in pieces"),
    ("good-arc.small.imperial.center-format.ngc", "an inch spiral written in pieces"),
];

/// End points, in order, consecutive repeats dropped.
fn push(moves: &mut Vec<[f64; 3]>, p: [f64; 3]) {
    if moves.last().is_none_or(|q| (0..3).any(|i| (p[i] - q[i]).abs() > 1e-6)) {
        moves.push(p);
    }
}

/// rs274's motions in machine coordinates, mm; `None` where it makes a NURBS or a probe.
fn theirs(out: &str) -> Option<Vec<[f64; 3]>> {
    let (mut g5x, mut g92, mut tool, mut k) = ([0.0; 3], [0.0; 3], [0.0; 3], 1.0);
    let mut plane = 0;
    let mut moves = vec![[0.0; 3]];
    for l in out.lines() {
        let args = |name: &str| -> Option<Vec<f64>> {
            let i = l.find(name)?;
            let inner = &l[i + name.len()..l.rfind(')')?];
            Some(inner.split([',', ' ']).filter_map(|x| x.trim().parse().ok()).collect())
        };
        if l.contains("NURBS") || l.contains("PROBE") || l.contains("RIGID_TAP") {
            return None;
        }
        if l.contains("USE_LENGTH_UNITS(CANON_UNITS_INCHES") {
            k = 25.4;
        } else if l.contains("USE_LENGTH_UNITS(CANON_UNITS_MM") {
            k = 1.0;
        }
        plane = if l.contains("SELECT_PLANE(CANON_PLANE_XZ") {
            1
        } else if l.contains("SELECT_PLANE(CANON_PLANE_YZ") {
            2
        } else if l.contains("SELECT_PLANE(CANON_PLANE_XY") {
            0
        } else {
            plane
        };
        let mach = |p: [f64; 3], g5x: [f64; 3], g92: [f64; 3], tool: [f64; 3]| -> [f64; 3] {
            std::array::from_fn(|a| (p[a] + g5x[a] + g92[a] + tool[a]) * k)
        };
        if let Some(a) = args("SET_G5X_OFFSET(") {
            g5x = [a[1], a[2], a[3]];
        } else if let Some(a) = args("SET_G92_OFFSET(") {
            g92 = [a[0], a[1], a[2]];
        } else if let Some(a) = args("USE_TOOL_LENGTH_OFFSET(") {
            tool = [a[0], a[1], a[2]];
        } else if let Some(a) = args("STRAIGHT_TRAVERSE(").or_else(|| args("STRAIGHT_FEED(")) {
            push(&mut moves, mach([a[0], a[1], a[2]], g5x, g92, tool));
        } else if let Some(a) = args("ARC_FEED(") {
            let p = match plane {
                0 => [a[0], a[1], a[5]],
                1 => [a[1], a[5], a[0]],
                _ => [a[5], a[0], a[1]],
            };
            push(&mut moves, mach(p, g5x, g92, tool));
        }
    }
    Some(moves)
}

/// The motions of an expand output: every G0/G1/G2/G3/G5 block's end point; `None` where it
/// holds a multi-block NURBS.
fn ours(text: &str) -> Option<Vec<[f64; 3]>> {
    let mut at = [0.0; 3];
    let mut moves = vec![at];
    for l in text.lines() {
        if l.starts_with('(') || !l.split(' ').any(|w| ["G0", "G1", "G2", "G3", "G5", "G5.1"].contains(&w)) {
            if l.contains("G5.2") || l.contains("G6.2") {
                return None;
            }
            continue;
        }
        for w in l.split(' ') {
            let axis = ["X", "Y", "Z"].iter().position(|a| w.starts_with(a));
            if let (Some(a), Ok(v)) = (axis, w[1..].parse::<f64>()) {
                at[a] = v;
            }
        }
        push(&mut moves, at);
    }
    Some(moves)
}

fn tools() -> Options {
    let table = ToolTable::parse(TOOLS).expect("the test's tool table");
    Options { tools: Some(std::sync::Arc::new(table)), ..Options::default() }
}

/// Where two lists of end points differ (rs274 prints 4 decimals in the program's units: an
/// inch's is 2.5 um).
fn differ(a: &[[f64; 3]], b: &[[f64; 3]]) -> Result<Option<usize>, String> {
    if a.len() != b.len() {
        return Err(format!("{} motions, rs274 {}", a.len(), b.len()));
    }
    for (k, (p, q)) in a.iter().zip(b).enumerate() {
        if (0..3).any(|i| (p[i] - q[i]).abs() > 2e-3 * q[i].abs().max(1.0)) {
            return Err(format!("motion {k}: ours {p:?}, rs274 {q:?}"));
        }
    }
    Ok(None)
}

/// Ok(None): not compared (expand refuses it, or it makes what the comparison does not read).
fn compare(path: &Path, tbl: &Path) -> Result<Option<usize>, String> {
    let Ok(src) = std::fs::read_to_string(path) else { return Ok(None) };
    let dir = path.parent().expect("a folder");
    let subs = |name: &str| std::fs::read_to_string(dir.join(format!("{name}.ngc"))).ok();
    let (text, _) = expand(&src, &tools(), &subs);
    let Some(text) = text else { return Ok(None) };
    let Some(a) = ours(&text) else { return Ok(None) };
    // rs274 keeps its tool table in shared memory, which an rs274 run at the same time (another
    // test, another user) may replace: a difference is run again before it counts.
    let mut verdict = Ok(None);
    for _ in 0..3 {
        let out = run_rs274(&["-t".as_ref(), tbl.as_os_str(), "-g".as_ref(), path.as_os_str()], dir);
        let out = out.map_err(|e| e.to_string())?;
        if !out.status.success() {
            return Ok(None);
        }
        let Some(b) = theirs(&String::from_utf8_lossy(&out.stdout)) else { return Ok(None) };
        verdict = differ(&a, &b);
        if verdict.is_ok() {
            break;
        }
    }
    verdict?;
    // The output is itself a program the front end accepts.
    let (_, diags) = front_end(&text, &Options::default(), &|_| None);
    if has_errors(&diags) {
        return Err(format!("check refuses the output: {:?}", diags.iter().find(|d| d.is_error())));
    }
    Ok(Some(a.len()))
}

#[test]
fn expand_moves_as_rs274_does() {
    let Some(root) = corpus() else { return };
    if !Path::new(RS274).exists() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{RS274} is absent, and CI=true");
        println!("note: {RS274} is absent; the comparison with LinuxCNC is skipped");
        return;
    }
    let tmp = std::env::temp_dir().join(format!("expand-test-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let tbl = tmp.join("tools.tbl");
    // rs274 reads its tool table in its machine units, inches.
    let inch: String = TOOLS
        .lines()
        .map(|l| {
            let words: Vec<String> = l
                .split(' ')
                .map(|w| match w.strip_prefix('Z') {
                    Some(z) => format!("Z{}", z.parse::<f64>().expect("a number") / 25.4),
                    None => w.to_string(),
                })
                .collect();
            words.join(" ") + "\n"
        })
        .collect();
    std::fs::write(&tbl, inch).expect("tool table");
    let mut all = Vec::new();
    files(&root, &mut all);
    // The samples too (samples/drill-offsets.nc: G10 L2, G55, G81 with L in G91, G83).
    files(&Path::new(ROOT).join("samples"), &mut all);
    let (mut compared, mut motions, mut failures) = (0, 0, Vec::new());
    for p in all.iter().filter(|p| p.extension().is_some_and(|e| e == "ngc" || e == "nc")) {
        let name = p.to_string_lossy();
        if name.contains("/interp/bad/")
            || name.contains("samples/err/")
            || NOT_COMPARED.iter().any(|n| name.contains(n.0))
            || SUBROUTINE_FILES.iter().any(|n| name.contains(n))
        {
            continue;
        }
        match compare(p, &tbl) {
            Ok(Some(n)) => {
                compared += 1;
                motions += n;
            }
            Ok(None) => {}
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    println!("expand against rs274: {compared} programs, {motions} motions, {} differ", failures.len());
    assert!(failures.is_empty(), "{} programs differ:\n{}", failures.len(), failures.join("\n"));
    assert!(compared >= 50, "compared only {compared}");
}

/// The dense sections of `post --no-reshape`: each section's samples (mm, absolute).
fn dense(src: &str, profile: &gcode_reshape::machine::Profile) -> Vec<Vec<[f64; 3]>> {
    let options = PostOptions { no_reshape: true, ..PostOptions::default() };
    let out = post(src, profile, &options, &mut |_, _| {}).unwrap_or_else(|d| panic!("post refused: {d:?}\n{src}"));
    out.sections.iter().map(|s| s.command().to_vec()).collect()
}

/// The dense sections of `post --no-reshape` of `src` and of its expand output.
fn posts(name: &str, src: &str, profile: &gcode_reshape::machine::Profile) -> [Vec<Vec<[f64; 3]>>; 2] {
    let (text, diags) = expand(src, &Options::default(), &|_| None);
    let text = text.unwrap_or_else(|| panic!("{name}: expand refused it: {diags:?}"));
    let (_, diags) = front_end(&text, &Options::default(), &|_| None);
    assert!(!has_errors(&diags), "{name}: check refuses the output: {diags:?}\n{text}");
    let (a, b) = (dense(src, profile), dense(&text, profile));
    assert!(!a.is_empty(), "{name}: no dense sections");
    [a, b]
}

/// The worst distance between two runs of samples of the same length.
fn worst(p: &[[f64; 3]], q: &[[f64; 3]]) -> f64 {
    p.iter().zip(q).flat_map(|(x, y)| (0..3).map(move |i| (x[i] - y[i]).abs())).fold(0.0, f64::max)
}

fn same_post(name: &str, src: &str, profile: &gcode_reshape::machine::Profile) {
    // The expand output's coordinates are rounded to 1 nm.
    same_post_within(name, src, profile, 1e-5);
}

/// [`same_post`] to `tol_mm`.
fn same_post_within(name: &str, src: &str, profile: &gcode_reshape::machine::Profile, tol_mm: f64) {
    let [a, b] = posts(name, src, profile);
    assert_eq!(a.len(), b.len(), "{name}: {} dense sections, from its expand output {}", a.len(), b.len());
    for (k, (p, q)) in a.iter().zip(&b).enumerate() {
        assert_eq!(p.len(), q.len(), "{name}: section {k} has {} samples, from its expand output {}", p.len(), q.len());
        let worst = worst(p, q);
        assert!(worst < tol_mm, "{name}: section {k} is {worst} mm off from its expand output's");
    }
}

#[test]
fn post_of_expand_is_post_of_the_input() {
    let profile_src = std::fs::read_to_string(Path::new(ROOT).join("machines/paper-test1.toml")).expect("profile");
    let profile = gcode_reshape::machine::load(&profile_src).expect("profile loads");
    for name in ["corners", "helix", "between-moves", "dwell-between", "short-cuts", "alternate"] {
        let src = std::fs::read_to_string(Path::new(ROOT).join(format!("samples/{name}.nc"))).expect("sample");
        same_post(name, &src, &profile);
    }
    // Offsets and cycles: the input's dense blocks are in its program coordinates, the expand
    // output's in machine coordinates; with the offsets zero where the sections run, both agree.
    let drilling = "G21 G90 G17 G94\nG0 X0 Y0 Z5\nF300\nG99 G81 X10 Y5 Z-2 R1\nX20\nG98 G83 X30 Z-3 R1 Q1.2\nG80\nG0 Z5\nG1 X0 Y0 F600\nM30\n";
    same_post("drilling", drilling, &profile);
    // Tapping and boring: their spindle, override, orientation and stop blocks pass through;
    // G85's and G87's feed moves up and down are one section, as the expand output's G1s.
    let g85 = "G21 G90 G17\nG0 X0 Y0 Z5\nF300\nG98 G85 X10 Z-2 R1 L2\nG80\nM2\n";
    for (name, src) in [("tapping", TAPPING), ("boring", BORING), ("cycles in inches", CYCLES_INCH), ("g85", g85)] {
        same_post(name, src, &profile);
    }
}

#[test]
fn expand_resolves_offsets_cycles_and_messages() {
    let src = "G21 G90\nG10 L2 P2 X10 Y20 Z5\nG55 G0 X1 Y1 Z1\n#1 = 3\n(DEBUG, one #1)\nG92 X0 Y0\nG1 X2 F100\nG20 G1 X0.1\nG53 G0 Z0\nG21 G54 G0 X0 Y0\nG81 X1 Y1 Z-1 R2 F60\nG80\nG2 X3 Y1 I1 J0 F120\nM2\n";
    let (text, diags) = expand(src, &Options::default(), &|_| None);
    assert!(!has_errors(&diags), "{diags:?}");
    // G92's offset (1, 1, 0) stays in force in G54; the cycle starts with the rise to R.
    let expected = "G21 G90 G94\nG0 X11.000000 Y21.000000 Z6.000000\n(DEBUG, one 3.000000)\nG1 X13.000000 F100.000000\n\
                    G1 X13.540000\nG0 Z0.000000\nG0 X1.000000 Y1.000000\nG0 Z2.000000\nG0 X2.000000 Y2.000000\n\
                    G1 Z-1.000000 F60.000000\nG0 Z2.000000\nG17 G2 X4.000000 I1.000000 J0.000000 F120.000000\nM2\n";
    assert_eq!(text.as_deref(), Some(expected));
}

#[test]
fn offsets_as_rs274_sets_them() {
    // Each motion's machine X as `rs274 -g` makes it (its program X plus the offsets it sets).
    let src = "G21 G90\nG0 X1 Y0 Z0\n#5221 = 10\nG0 X2\nG54\nG0 X3\nG10 L20 P0 X0\nG0 X1\nG92 X5\nG0 X6\nG92.2\nG0 X6\nG92.3\nG0 X6\nG52 X1\nG0 X6\nG28.1\nG0 X0\nG28 X2\nM2\n";
    let (text, diags) = expand(src, &Options::default(), &|_| None);
    assert!(!has_errors(&diags), "{diags:?}");
    let xs: Vec<f64> = ours(&text.expect("expanded")).expect("motions").iter().skip(1).map(|p| p[0]).collect();
    assert_eq!(xs, [1.0, 2.0, 3.0, 4.0, 5.0, 9.0, 5.0, 10.0, 4.0, 6.0, 10.0]);
}

#[test]
fn the_offset_parameters_read_as_rs274_sets_them() {
    // rs274's stand-alone machine is in inches (5 mm reads 0.196850 there); ours is in mm.
    let src = "G21 G90\nG0 X0 Y0 Z0\nG10 L2 P2 X5\n(DEBUG, #5241)\nG55\n(DEBUG, #5220 #<_coord_system>)\nG92 X1\n(DEBUG, #5211 #5210)\n#5161 = 7\nG28\n(DEBUG, #<_x> #5420)\nG92.1\n(DEBUG, #5211 #5210)\nM2\n";
    assert_eq!(
        debug_lines(src, &Options::default()),
        [
            "(DEBUG, 5.000000)",
            "(DEBUG, 2.000000 550.000000)",
            "(DEBUG, -6.000000 1.000000)",
            "(DEBUG, 8.000000 8.000000)",
            "(DEBUG, 0.000000 0.000000)"
        ]
    );
}

#[test]
fn g86_stops_the_spindle_at_the_bottom_and_starts_it_again() {
    // As rs274 -g: feed, dwell, STOP_SPINDLE_TURNING, traverse to the initial level (G98),
    // START_SPINDLE_COUNTERCLOCKWISE.
    let src = "G21 G90 G17\nG0 X0 Y0 Z10\nF100 S1000 M4\nG98 G86 X2 Z-1 R2 P0.5\nM2\n";
    let (text, diags) = expand(src, &Options::default(), &|_| None);
    assert!(!has_errors(&diags), "{diags:?}");
    assert!(
        text.as_deref().unwrap_or("").ends_with(
            "S1000 M4\nG0 X2.000000\nG0 Z2.000000\nG1 Z-1.000000 F100.000000\nG4 P0.5\nM5\nG0 Z10.000000\nM4\nM2\n"
        ),
        "{text:?}"
    );
    let (_, diags) = expand("G0 X0 Y0 Z10\nF100\nG86 X2 Z-1 R2 P0\nM2\n", &Options::default(), &|_| None);
    assert_eq!(diags.first().map(|d| d.message.as_str()), Some("Spindle not turning in G86"));
}

#[test]
fn the_tool_parameters_read_the_loaded_tools_entry() {
    // #5400-#5413 of the tool M6 loaded, as `rs274 -t` prints them for the same table (checked
    // by hand: `T2 P2 X1.5 Y-2 Z12.5 A0.5 D6 I10 J20 Q3` gives these values); zero before M6.
    let table = ToolTable::parse("T2 P2 X1.5 Y-2 Z12.5 A0.5 D6 I10 J20 Q3 ;\nT1 P1 Z3\n").unwrap();
    let options = Options { tools: Some(std::sync::Arc::new(table)), ..Options::default() };
    let src = "G21\n(DEBUG, #5400 #5403 #5410)\nT2 M6\n(DEBUG, #5400 #5401 #5402 #5403 #5404 #5410 #5411 #5412 #5413)\nT1 M6\n(DEBUG, #5403 #5410)\nM2\n";
    assert_eq!(
        debug_lines(src, &options),
        [
            "(DEBUG, 0.000000 0.000000 0.000000)",
            "(DEBUG, 2.000000 1.500000 -2.000000 12.500000 0.500000 6.000000 10.000000 20.000000 3.000000)",
            "(DEBUG, 3.000000 0.000000)",
        ]
    );
}

/// The (DEBUG,...) lines of `src`'s expand output.
fn debug_lines(src: &str, options: &Options) -> Vec<String> {
    let (text, diags) = expand(src, options, &|_| None);
    assert!(!has_errors(&diags), "{diags:?}");
    text.unwrap_or_default().lines().filter(|l| l.starts_with("(DEBUG")).map(str::to_string).collect()
}

/// What of rs274's canon is neither motion nor setting, in order: the spindle's calls, the
/// overrides', the dwells (but zero ones, which expand leaves out) and the program stops.
fn canon_calls(out: &str) -> Vec<String> {
    const CALLS: [&str; 6] =
        ["SPINDLE_TURNING", "START_SPINDLE", "ORIENT_SPINDLE", "_OVERRIDE", "DWELL(", "PROGRAM_STOP"];
    out.lines()
        .filter_map(|l| l.split_once("N..... ").map(|(_, c)| c.trim().to_string()))
        .filter(|c| CALLS.iter().any(|k| c.contains(k)) && c != "DWELL(0.0000)")
        .collect()
}

/// `rs274 -g` of a program text: its motions (as `theirs`) and its other calls. An rs274 run
/// at the same time (another test's, with its tool table in shared memory) may make this one
/// fail: a failure is run again before it counts.
fn rs274_of(src: &str, dir: &Path, name: &str) -> (Vec<[f64; 3]>, Vec<String>) {
    let path = dir.join(name);
    std::fs::write(&path, src).expect("program");
    let mut failure = String::new();
    for _ in 0..3 {
        let out = run_rs274(&["-g".as_ref(), path.as_os_str()], dir).expect("rs274 runs");
        let (stdout, stderr) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
        if out.status.success() && !stderr.lines().any(|l| !l.is_empty() && l != "executing") {
            return (theirs(&stdout).expect("straight moves"), canon_calls(&stdout));
        }
        failure = format!("{}: {stderr}", out.status);
    }
    panic!("rs274 refuses {name}: {failure}\n{src}");
}

/// Tapping (G84, G74) with G98/G99, L repeats, G90 and G91, the overrides off before G74.
const TAPPING: &str = "G21 G90 G17\nG0 X0 Y0 Z10\nF120 S800 M3\nG98 G84 X5 Y5 Z-4 R2 P0.2\nG99 X10 L2\n\
                       G91 G84 X5 Y-2 Z-6 R-8 L3\nG90 G80\nM4 M49\nM51 P1\nG99 G74 X20 Y0 Z-3 R1\n\
                       G98 G91 G74 X2 Z-4 R-1\nG90 G80 G0 Z10\nM5\nM2\n";
/// Back boring (G87) and boring with a manual retract (G88), as `TAPPING`.
const BORING: &str = "G21 G90 G17\nG0 X0 Y0 Z10\nF100 S600 M3\nG98 G87 X5 Y5 Z-8 R2 I1.5 J0 K-5\nG99 G87 X15 L2\n\
                      G91 G87 X5 Z-10 R-8 I0 J-1 K2 L2\nG90 G80 G0 Z10\nM4\nG98 G88 X30 Y0 Z-3 R2 P0.5\n\
                      G99 G91 G88 X4 Z-5 R-8 P0 L2\nG90 G80 G0 Z10\nM2\n";
/// The four in inches.
const CYCLES_INCH: &str = "G20 G90 G17\nG0 X0 Y0 Z0.5\nF5 S500 M3\nG98 G84 X1 Y1 Z-0.25 R0.1 L2\n\
                           G91 G87 X0.5 Z-0.5 R-0.4 I0.1 J0.1 K0.2\nG90 G99 G88 X2 Z-0.2 R0.1 P1\nG80 G0 Z1\nM2\n";

#[test]
fn tapping_and_boring_cycles_as_rs274_makes_them() {
    // G84/G74 (tapping), G87 (back boring), G88 (boring, manual out) with G98/G99, L repeats,
    // G90 and G91, the overrides off before a cycle: the motions of `expand` are rs274's, and
    // rs274 makes of expand's output the same motions and, in the same order, the same spindle,
    // override, orientation, dwell and stop calls as of the input. G88's manual retract (the
    // last motion of its block, to where LinuxCNC's interpreter takes the spindle) is expand's
    // own: LinuxCNC makes its next motion from the bottom of the hole.
    if !Path::new(RS274).exists() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{RS274} is absent, and CI=true");
        println!("note: {RS274} is absent; the comparison with LinuxCNC is skipped");
        return;
    }
    let tmp = std::env::temp_dir().join(format!("expand-cycles-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let (mut motions, mut calls) = (0, 0);
    for (name, src) in [("tapping", TAPPING), ("boring", BORING), ("inch", CYCLES_INCH)] {
        let (text, diags) = expand(src, &Options::default(), &|_| None);
        let text = text.unwrap_or_else(|| panic!("{name}: expand refused it: {diags:?}"));
        let (_, diags) = front_end(&text, &Options::default(), &|_| None);
        assert!(!has_errors(&diags), "{name}: check refuses the output: {diags:?}\n{text}");
        // Our motions, G88's retracts left out, against rs274's of the input.
        let options = Options { trace: true, ..Options::default() };
        let (t, _) = front_end(src, &options, &|_| None);
        let g88_lines: Vec<u32> = (1..).zip(src.lines()).filter(|(_, l)| l.contains("G88")).map(|(n, _)| n).collect();
        let traced: Vec<_> =
            t.trace.iter().filter_map(|s| if let Traced::Motion(m, _) = s { Some(m) } else { None }).collect();
        let mut ours = vec![[0.0; 3]];
        for (k, m) in traced.iter().enumerate() {
            let last_of_line = traced.get(k + 1).is_none_or(|n| n.line != m.line);
            if last_of_line && g88_lines.contains(&m.line) {
                continue;
            }
            let p = m.curve.end_point();
            push(&mut ours, [p.x, p.y, p.z]);
        }
        let (input_moves, input_calls) = rs274_of(src, &tmp, &format!("{name}.ngc"));
        if let Err(e) = differ(&ours, &input_moves) {
            panic!("{name}: {e}\nours {ours:?}\nrs274 {input_moves:?}");
        }
        // rs274 of the output: expand's own motions, and the input's calls in the input's order.
        let (output_moves, output_calls) = rs274_of(&text, &tmp, &format!("{name}.out.ngc"));
        if let Err(e) = differ(&ours_of(&text), &output_moves) {
            panic!("{name}: rs274 of the output: {e}\n{text}");
        }
        assert_eq!(output_calls, input_calls, "{name}: the calls of rs274 of the output\n{text}");
        motions += input_moves.len();
        calls += input_calls.len();
    }
    let _ = std::fs::remove_dir_all(&tmp);
    println!("G74/G84/G87/G88 against rs274: {motions} motions, {calls} other calls");
    assert!(motions > 100 && calls > 100, "{motions} motions, {calls} calls");
}

/// [`ours`] of a text that has no multi-block NURBS.
fn ours_of(text: &str) -> Vec<[f64; 3]> {
    ours(text).expect("no NURBS")
}

#[test]
fn inch_spirals_in_pieces() {
    // LinuxCNC's two inch arcs whose radii to start and end differ within its inch tolerance
    // and beyond its mm one (by 7.1 mm and 71 um): expand writes each as arcs about the same
    // centre, each within the mm tolerance. rs274 takes the output; its arcs end where
    // rs274's of the input does, and post makes of it what it makes of the input.
    let Some(root) = corpus() else { return };
    let dir = root.join("linuxcnc/tests/interp/good");
    let tmp = std::env::temp_dir().join(format!("expand-spirals-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).expect("temp dir");
    let rs274 = Path::new(RS274).exists();
    for (name, pieces) in [("big", 3), ("small", 2)] {
        let file = format!("good-arc.{name}.imperial.center-format.ngc");
        let src = std::fs::read_to_string(dir.join(&file)).expect("corpus program");
        let (text, diags) = expand(&src, &Options::default(), &|_| None);
        let text = text.unwrap_or_else(|| panic!("{name}: expand refused it: {diags:?}"));
        let (_, diags) = front_end(&text, &Options::default(), &|_| None);
        assert!(!has_errors(&diags), "{name}: check refuses the output: {diags:?}\n{text}");
        let written = ours_of(&text);
        assert_eq!(written.len(), 1 + pieces, "{name}: {text}");
        if rs274 {
            let (input, _) = rs274_of(&src, &tmp, &file);
            let (output, _) = rs274_of(&text, &tmp, &format!("{name}.out.ngc"));
            differ(&written, &output).unwrap_or_else(|e| panic!("{name}: rs274 of the output: {e}\n{text}"));
            let (a, b) = (input.last().expect("motions"), output.last().expect("motions"));
            assert!((0..3).all(|i| (a[i] - b[i]).abs() < 1e-3), "{name}: ends at {b:?}, rs274 of the input {a:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&tmp);
    // At a feed post plans in a test's time, the small one's post is its expand output's, to
    // 0.1 um: the pieces join at a tangent, which the planner plans as a join (58 nm here).
    let profile_src = std::fs::read_to_string(Path::new(ROOT).join("machines/paper-test1.toml")).expect("profile");
    let profile = gcode_reshape::machine::load(&profile_src).expect("profile loads");
    let fast = "G20\nF20\ng0x0y0z0\ng2 x5.000 y0 i[2.500 - [0.00099 * sqrt[2]]]\nm2\n";
    same_post_within("small inch spiral", fast, &profile, 1e-4);
}
