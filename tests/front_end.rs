//! The front end (parse + interpret) on real programs: every file of the shared corpus,
//! LinuxCNC's own interpreter tests (bad programs and expected motion), the samples with
//! their inline expectations, and random inputs (proptest).

#[path = "shared/corpus.rs"]
mod shared_corpus;
use shared_corpus::{corpus, files};

use std::path::{Path, PathBuf};

use gcode_reshape::diag::{Diagnostic, LineIndex, Severity, has_errors};
use gcode_reshape::geometry::{Curve, Plane};
use gcode_reshape::interp::{Item, Options, Toolpath};
use gcode_reshape::pipeline::front_end;
use proptest::prelude::*;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn run(src: &str) -> (Toolpath, Vec<Diagnostic>) {
    front_end(src, &Options::default())
}

/// [`run`] of the program at `path`, its subroutine files read beside it.
fn run_at(src: &str, path: &Path) -> (Toolpath, Vec<Diagnostic>) {
    let dir = path.parent().expect("a folder").to_path_buf();
    gcode_reshape::interp::front_end(src, &Options::default(), &|name| {
        std::fs::read_to_string(dir.join(format!("{name}.ngc"))).ok()
    })
}

fn first_error(src: &str, diags: &[Diagnostic]) -> Option<(usize, usize, String)> {
    let idx = LineIndex::new(src);
    diags
        .iter()
        .filter(|d| d.is_error())
        .map(|d| (idx.line_col(src, d.span.start), d.message.clone()))
        .min_by_key(|x| x.0)
        .map(|((l, c), m)| (l, c, m))
}

fn assert_spans_inside(src: &str, diags: &[Diagnostic]) {
    for d in diags {
        assert!(
            d.span.start <= d.span.end && d.span.end <= src.len(),
            "span {:?} outside 0..{}: {}",
            d.span,
            src.len(),
            d.message
        );
        assert!(
            src.is_char_boundary(d.span.start) && src.is_char_boundary(d.span.end),
            "span {:?} not on a char boundary",
            d.span
        );
    }
}

fn is_program(p: &Path) -> bool {
    matches!(p.extension().and_then(|e| e.to_str()), Some("nc" | "ngc" | "tap" | "gcode" | "txt"))
}

/// An independent scan for the first unsupported feature of a program, as (line, column):
/// parameters, expressions, polar words, O-words (but a lone program number), firmware
/// commands, U V W axes, E words, M98, and the G codes of canned cycles, cutter compensation,
/// probing, threading, lathe cycles, polar coordinates, rotation, scaling, feed per rev.
fn first_feature(src: &str) -> Option<(usize, usize)> {
    const UNSUPPORTED_G: [u32; 20] =
        [410, 411, 420, 421, 730, 760, 330, 331, 382, 383, 384, 385, 310, 700, 710, 160, 680, 510, 950, 70];
    let mut seen_words = false;
    let mut opened = false;
    for (n, raw) in src.lines().enumerate() {
        // Comments blanked, columns kept.
        let mut depth = false;
        let mut clean: Vec<u8> = Vec::with_capacity(raw.len());
        let mut semi = false;
        for c in raw.bytes() {
            if semi {
                clean.push(b' ');
                continue;
            }
            match c {
                b'(' if !depth => {
                    depth = true;
                    clean.push(b' ');
                }
                b')' if depth => {
                    depth = false;
                    clean.push(b' ');
                }
                b';' if !depth => {
                    semi = true;
                    clean.push(b' ');
                }
                _ if depth => clean.push(b' '),
                c => clean.push(c.to_ascii_uppercase()),
            }
        }
        let line = String::from_utf8_lossy(&clean).to_string();
        let t = line.trim();
        if t.starts_with('%') {
            if opened || seen_words {
                return None;
            }
            opened = true;
            continue;
        }
        let b = line.as_bytes();
        let col = |i: usize| raw[..i.min(raw.len())].chars().count() + 1;
        let mut hits: Vec<usize> = Vec::new();
        for (i, &c) in b.iter().enumerate() {
            if matches!(c, b'#' | b'[' | b'@' | b'^') {
                hits.push(i);
            }
        }
        // O-words other than a lone program number as the first block.
        if let Some(i) = b.iter().position(|c| !c.is_ascii_whitespace())
            && b[i] == b'O'
        {
            let rest = line[i + 1..].trim_start();
            let num = rest.trim_start_matches(|c: char| c.is_ascii_digit() || c == '.' || c == ' ');
            if seen_words || !num.trim().is_empty() || rest.is_empty() {
                hits.push(i);
            }
        }
        let mut i = 0;
        while i < b.len() {
            let c = b[i];
            if c.is_ascii_alphabetic()
                && b.get(i + 1).is_some_and(|d| d.is_ascii_alphabetic() || *d == b'_')
                && !(c == b'G' || c == b'M')
            {
                hits.push(i);
                break;
            }
            if c.is_ascii_alphabetic() {
                let num: String = line[i + 1..]
                    .chars()
                    .take_while(|c| c.is_ascii_digit() || *c == '.' || *c == ' ' || *c == '-' || *c == '+')
                    .filter(|c| *c != ' ')
                    .collect();
                let v: Option<f64> = num.parse().ok();
                match (c, v) {
                    (b'G', Some(v)) if UNSUPPORTED_G.contains(&((v * 10.0).round() as u32)) => hits.push(i),
                    (b'M', Some(98.0)) => hits.push(i),
                    (b'U' | b'V' | b'W', Some(_)) => hits.push(i),
                    (b'E', Some(_)) if !(line.contains("M66") || line.contains("M67") || line.contains("M68")) => {
                        hits.push(i)
                    }
                    _ => {}
                }
            }
            i += 1;
        }
        if let Some(&i) = hits.iter().min() {
            return Some((n + 1, col(i)));
        }
        seen_words |= b.iter().any(|c| c.is_ascii_alphabetic());
        // Reading stops after M2 / M30.
        let mut k = 0;
        while let Some(j) = line[k..].find('M') {
            let num: String = line[k + j + 1..]
                .chars()
                .take_while(|c| c.is_ascii_digit() || *c == ' ')
                .filter(|c| *c != ' ')
                .collect();
            if matches!(num.parse::<u32>(), Ok(2) | Ok(30)) {
                return None;
            }
            k += j + 1;
        }
    }
    None
}

/// Programs without unsupported features that are wrong in themselves (LinuxCNC rejects them
/// too): path, line, and a part of our message.
const KNOWN_FAULTS: &[(&str, usize, &str)] = &[
    // LinuxCNC's polar words (X^...), after the cycle on the line before.
    ("linuxcnc/nc_files/hole-circle.ngc", 10, "polar coordinate word '^' is not supported"),
    // The NIST cycle test's G87 after M4 (LinuxCNC orients the spindle with a mode no M19 writes).
    ("async-gcode-nist/example3.gcode", 19, "G87 with the spindle turning counterclockwise (M4)"),
    // Rotated coordinate systems are refused.
    ("linuxcnc/tests/interp/rotation/g53/g53.ngc", 2, "coordinate system rotation (G10 L2 R) is not supported"),
    ("fanuc-haas-style/lduran2/SQUARE.nc", 9, "is the letter O"),
    ("fanuc-haas-style/lduran2/steps.nc", 9, "is the letter O"),
    ("gcode-rs/tests/data/program_1.gcode", 9, "zero feed rate"),
    ("gcode-rs/tests/data/_ffcp_end.gcode", 7, "unknown G code G162"),
    ("fanuc-haas-style/norn93/3_heatsink_peck_pockets.gcode", 12, "nested comment"),
    ("cncjs/examples/gcode/Circle_Diamond_Square_Calibration.gcode", 624, "Radius to end of arc differs"),
    ("cncjs/examples/gcode/full-circle-without-xyz.gcode", 11, "R, I, J and K words all missing"),
    ("freecad/test_linuxcnc_00.ngc", 17, "zero feed rate"),
    ("gcode-rs/tests/data/_cncwebsim_fresa.gcode", 10, "zero feed rate"),
    ("gcode-rs/tests/data/_fresa.gcode", 10, "zero feed rate"),
    ("gcode-rs/tests/data/reprap_25000_cnc.gcode", 6, "zero feed rate"),
    ("gcode-rs/tests/data/reprap_cnc.gcode", 6, "zero feed rate"),
    ("gcode-rs/tests/data/_gcodeLexer_samples.ngc", 8, "comment not closed"),
    ("gcode-rs/tests/data/_samples.ngc", 8, "comment not closed"),
    ("klipper/test/klippy/sdcard_loop/big.gcode", 2, "L word with no G code"),
    ("pygcode/linuxcnc-ok/Colt.tap", 20, "Radius to end of arc differs"),
    ("pygcode/unsupported-original/Circular_Pocket.tap", 4, "unknown G code G40.1"),
    ("pygcode/unsupported-original/DB25.tap", 4, "unknown G code G40.1"),
    ("pygcode/unsupported-original/Mach3_write.tap", 1, "unknown G code G50"),
    ("pygcode/unsupported-original/Mach4_write.tap", 1, "unknown G code G50"),
];

/// Programs in the RS274/NGC language that the front end refuses: path, line, and a part of
/// our message (a feature it does not support, or a fault of the program).
const LANGUAGE_REFUSED: &[(&str, usize, &str)] = &[
    ("fanuc-haas-style/lduran2/SQUARE.nc", 9, "is the letter O"),
    ("fanuc-haas-style/lduran2/steps.nc", 9, "is the letter O"),
    ("fanuc-haas-style/stcline/MAZE_TEMPLATE-G91.nc", 2, "O-word without a label (found '[')"),
    ("gcode-rs/tests/data/_gcodeLexer_samples.ngc", 8, "comment not closed: '(' without ')' on this l"),
    ("gcode-rs/tests/data/_samples.ngc", 8, "comment not closed: '(' without ')' on this l"),
    ("linuxcnc/nc_files/cone.ngc", 17, "rotary axis word C-180 in a feed move: rotary"),
    ("linuxcnc/nc_files/daisy.ngc", 63, "rotary axis word A0 in a feed move: rotary ax"),
    ("linuxcnc/nc_files/g76.ngc", 25, "G41: cutter radius compensation not supported"),
    ("linuxcnc/nc_files/lathe_g70_71_demo.ngc", 28, "G71.1: lathe cycles not supported"),
    ("linuxcnc/nc_files/mmount.ngc", 42, "G41: cutter radius compensation not supported"),
    ("linuxcnc/nc_files/nestedcall.ngc", 11, "unknown O-word keyword 'callsub'"),
    ("linuxcnc/nc_files/plasmac/imperial_squares.ngc", 13, "named parameter #<_hal[plasmac.cut-feed-rate]"),
    ("linuxcnc/nc_files/plasmac/metric_circles.ngc", 13, "named parameter #<_hal[plasmac.cut-feed-rate]"),
    ("linuxcnc/nc_files/plasmac/metric_wrench.ngc", 9, "named parameter #<_hal[plasmac.cut-feed-rate]"),
    ("linuxcnc/nc_files/polar.ngc", 10, "unexpected character '^'"),
    ("linuxcnc/tests/interp/g10/g10-with-g92/test.ngc", 3, "coordinate system rotation (G10 L2 R) is not supported"),
    ("linuxcnc/nc_files/spiral.ngc", 9, "unexpected character '@'"),
    ("linuxcnc/nc_files/threading.ngc", 36, "G33: spindle-synchronized motion (threading) "),
    ("linuxcnc/nc_files/useful-subroutines.ngc", 24, "G41: cutter radius compensation not supported"),
    ("linuxcnc/nc_files/x-trim.ngc", 8, "o<touchoff> call: no subroutine o<touchoff> i"),
    ("linuxcnc/tests/interp/cam-nisley/cam.ngc", 74, "G42: cutter radius compensation not supported"),
    ("linuxcnc/tests/interp/crazy-paths/test.ngc", 5, "G41.1: cutter radius compensation not support"),
    ("linuxcnc/tests/interp/inside-corners/test.ngc", 13, "G41.1: cutter radius compensation not support"),
    ("linuxcnc/tests/interp/inverse-time-with-comp/inverse.ngc", 4, "G42.1: cutter radius compensation not support"),
    ("linuxcnc/tests/interp/m98m99/05-M98-loops/test.ngc", 8, "subprogram calls (M98) are not supported"),
    (
        "linuxcnc/tests/interp/m98m99/06-error-mixed-sub-styles/O...-called-with-O..._call.ngc",
        4,
        "o1 call: no subroutine o1 is defined",
    ),
    (
        "linuxcnc/tests/interp/m98m99/06-error-mixed-sub-styles/O...-ended-with-O..._endsub.ngc",
        8,
        "endsub o1 without its sub",
    ),
    (
        "linuxcnc/tests/interp/m98m99/06-error-mixed-sub-styles/O...-sub-called-with-M98.ngc",
        4,
        "subprogram calls (M98) are not supported",
    ),
    (
        "linuxcnc/tests/interp/m98m99/06-error-mixed-sub-styles/O...-sub-ended-with-M99.ngc",
        6,
        "subroutine o1 is never closed",
    ),
    (
        "linuxcnc/tests/interp/m98m99/11-main-program-oword/test-illegal-sub-after-percent.ngc",
        7,
        "o2 call: no subroutine o2 is defined",
    ),
];

#[test]
fn corpus_programs() {
    let Some(root) = corpus() else { return };
    let mut all = Vec::new();
    files(&root, &mut all);
    let (mut accepted, mut rejected, mut failures) = (0, 0, Vec::new());
    let (mut language, mut seen_refused) = (0, Vec::new());
    for p in &all {
        let Ok(bytes) = std::fs::read(p) else { continue };
        let src = String::from_utf8_lossy(&bytes).into_owned();
        let (_, diags) = run_at(&src, p);
        assert_spans_inside(&src, &diags);
        // LinuxCNC's bad programs have their own test below.
        if !is_program(p) || p.to_string_lossy().contains("tests/interp/bad") {
            continue;
        }
        let name = p.strip_prefix(&root).expect("under root").to_string_lossy().replace('\\', "/");
        let ours = first_error(&src, &diags);
        if ours.is_some() {
            rejected += 1
        } else {
            accepted += 1
        }
        if gcode_reshape::syntax::ngc::uses_language(&src) {
            // A program in the language: accepted, or refused where the table says.
            language += 1;
            seen_refused.push(name.clone());
            let ok = match (LANGUAGE_REFUSED.iter().find(|k| k.0 == name), &ours) {
                (Some(&(_, line, text)), Some((l, _, m))) => *l == line && m.contains(text),
                (None, None) => true,
                _ => false,
            };
            if !ok {
                failures.push(format!("{name}: in the language, ours {ours:?}"));
            }
            continue;
        }
        let known = KNOWN_FAULTS.iter().find(|k| k.0 == name);
        let ok = match (known, first_feature(&src), &ours) {
            (Some(&(_, line, text)), _, Some((l, _, m))) => *l == line && m.contains(text),
            (Some(_), _, None) => false,
            (None, Some((line, col)), Some((l, c, _))) => (line, col) == (*l, *c),
            (None, Some(_), None) => false,
            (None, None, ours) => ours.is_none(),
        };
        if !ok {
            failures.push(format!("{name}: feature {:?}, ours {ours:?}", first_feature(&src)));
        }
    }
    assert!(accepted > 90 && rejected > 40, "accepted {accepted}, rejected {rejected}");
    let unseen: Vec<_> = LANGUAGE_REFUSED.iter().filter(|k| !seen_refused.contains(&k.0.to_string())).collect();
    assert!(language > 60 && unseen.is_empty(), "{language} in the language; not in it: {unseen:?}");
    assert!(failures.is_empty(), "{} programs:\n{}", failures.len(), failures.join("\n"));
}

/// Evaluates LinuxCNC's bracket expressions of numbers, + - * / and sqrt, as the tests use.
fn eval(s: &[u8], i: &mut usize) -> f64 {
    fn skip(s: &[u8], i: &mut usize) {
        while *i < s.len() && s[*i] == b' ' {
            *i += 1;
        }
    }
    fn atom(s: &[u8], i: &mut usize) -> f64 {
        skip(s, i);
        if s[*i] == b'[' {
            *i += 1;
            let v = eval(s, i);
            skip(s, i);
            *i += 1;
            return v;
        }
        if s[*i..].starts_with(b"sqrt") {
            *i += 4;
            return atom(s, i).sqrt();
        }
        let start = *i;
        while *i < s.len() && (s[*i].is_ascii_digit() || s[*i] == b'.') {
            *i += 1;
        }
        std::str::from_utf8(&s[start..*i]).expect("ascii").parse().expect("number")
    }
    fn term(s: &[u8], i: &mut usize) -> f64 {
        let mut v = atom(s, i);
        loop {
            skip(s, i);
            match s.get(*i) {
                Some(b'*') => {
                    *i += 1;
                    v *= atom(s, i);
                }
                Some(b'/') => {
                    *i += 1;
                    v /= atom(s, i);
                }
                _ => return v,
            }
        }
    }
    let mut v = term(s, i);
    loop {
        skip(s, i);
        match s.get(*i) {
            Some(b'+') => {
                *i += 1;
                v += term(s, i);
            }
            Some(b'-') => {
                *i += 1;
                v -= term(s, i);
            }
            _ => return v,
        }
    }
}

/// The program with each top-level `[...]` outside comments replaced by its value.
fn substitute(src: &str) -> String {
    let mut out = String::new();
    for line in src.lines() {
        let b = line.as_bytes();
        let mut k = 0;
        while k < b.len() {
            if b[k] == b';' || b[k] == b'(' {
                out.push_str(&line[k..]);
                break;
            }
            if b[k] == b'[' {
                let v = eval(b, &mut k);
                out.push_str(&format!("{v}"));
                continue;
            }
            out.push(b[k] as char);
            k += 1;
        }
        out.push('\n');
    }
    out
}

/// LinuxCNC tests/interp/bad: the line of LinuxCNC's fault, and a part of our message there
/// (or of our first error, earlier, when the program uses a feature we do not support).
const BAD: &[(&str, usize, &str)] = &[
    ("a-in-canned-cycle.ngc", 3, "Cannot put an a in canned cycle"),
    ("a-in-canned-cycle2.ngc", 2, "Cannot put an a in canned cycle"),
    ("ccomp-arcexit.ngc", 7, "cutter radius compensation"),
    ("ccomp-gouging.ngc", 8, "cutter radius compensation"),
    ("exists-1.ngc", 2, "expected '#' in EXISTS[...]"),
    ("exists-2.ngc", 2, "expected ']' closing EXISTS[...]"),
    ("exists-3.ngc", 3, "parameter number #99999 is out of range"),
    ("exists-4.ngc", 2, "a number or <name> must follow '#'"),
    ("exists-5.ngc", 2, "named parameter not terminated"),
    ("exists-6.ngc", 2, "expected a value"),
    ("exists-7.ngc", 2, "expected ']' closing EXISTS[...]"),
    ("g64-m19-r-ambiguous.ngc", 2, "R word is ambiguous on a line with both G64 and M19"),
    ("g64-r-on-g61.ngc", 2, "R word with no G code that uses it"),
    ("nested.ngc", 6, "subroutine o2 defined inside subroutine o1"),
    ("no-feed-rate.ngc", 2, "Cannot do G1 with zero feed rate"),
    ("no-ijr.ngc", 2, "R, I, J and K words all missing for arc"),
    ("probe-no-axes.ngc", 2, "probing"),
];

#[test]
fn linuxcnc_bad_programs() {
    let Some(root) = corpus() else { return };
    let dir = root.join("linuxcnc/tests/interp/bad");
    let mut seen = 0;
    for p in std::fs::read_dir(&dir).expect("bad dir").flatten().map(|e| e.path()) {
        if p.extension().and_then(|e| e.to_str()) != Some("ngc") {
            continue;
        }
        let name = p.file_name().expect("name").to_string_lossy().to_string();
        let src = std::fs::read_to_string(&p).expect("read");
        let linuxcnc = src.lines().next().expect("line 1");
        let linuxcnc = linuxcnc.trim_start_matches(';').trim_start_matches('(').trim_end_matches(')');
        seen += 1;
        if name.starts_with("bad-arc.") {
            // Our front end has no expressions: evaluate them here, then the message must be
            // LinuxCNC's own, on line 6.
            let plain = substitute(&src);
            let (_, diags) = run(&plain);
            let (l, _, m) = first_error(&plain, &diags).unwrap_or_else(|| panic!("{name} accepted"));
            assert_eq!((l, m.as_str()), (6, linuxcnc), "{name}");
            let (_, diags) = run(&src);
            assert!(has_errors(&diags), "{name} accepted");
            continue;
        }
        let &(_, line, text) = BAD.iter().find(|b| b.0 == name).unwrap_or_else(|| panic!("{name} not in the table"));
        let (_, diags) = run(&src);
        let idx = LineIndex::new(&src);
        let errors: Vec<(usize, &str)> = diags
            .iter()
            .filter(|d| d.is_error())
            .map(|d| (idx.line_col(&src, d.span.start).0, d.message.as_str()))
            .collect();
        let first = errors.iter().min_by_key(|e| e.0).unwrap_or_else(|| panic!("{name} accepted ({linuxcnc})"));
        assert!(
            first.0 <= line && first.1.contains(text),
            "{name}: LinuxCNC '{linuxcnc}' line {line}, ours {errors:?}"
        );
        assert!(errors.iter().any(|e| e.0 == line) || first.0 < line, "{name}: no error on line {line}: {errors:?}");
    }
    assert!(seen >= BAD.len() + 6, "only {seen} bad programs found");
}

/// One motion record of a LinuxCNC canon log, in program units: kind, end point, centre.
#[derive(Debug)]
struct Canon {
    arc: bool,
    end: [f64; 3],
    centre: [f64; 2],
    turn: i32,
}

fn parse_canon(text: &str) -> Vec<Canon> {
    let mut out = Vec::new();
    for l in text.lines() {
        let args = |name: &str| -> Option<Vec<f64>> {
            let i = l.find(name)?;
            let inner = &l[i + name.len()..l.rfind(')')?];
            Some(inner.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        };
        if let Some(a) = args("STRAIGHT_FEED(") {
            out.push(Canon { arc: false, end: [a[0], a[1], a[2]], centre: [0.0; 2], turn: 0 });
        } else if let Some(a) = args("ARC_FEED(") {
            // XY plane: first = X, second = Y, axis = Z.
            out.push(Canon { arc: true, end: [a[0], a[1], a[5]], centre: [a[2], a[3]], turn: a[4] as i32 });
        }
    }
    out
}

fn our_canon(t: &Toolpath) -> Vec<Canon> {
    let mut out = Vec::new();
    for item in &t.items {
        let Item::Section(s) = item else { continue };
        let k = if s.output.inch { 25.4 } else { 1.0 };
        // Dense rapids are G0s, which rs274 prints as STRAIGHT_TRAVERSE.
        for m in s.moves.iter().filter(|m| m.feed != gcode_reshape::interp::Feed::Rapid) {
            match &m.curve {
                Curve::Arc(a) if a.plane == Plane::XY => {
                    let turn = (a.sweep.abs() / std::f64::consts::TAU).ceil() as i32 * a.sweep.signum() as i32;
                    out.push(Canon {
                        arc: true,
                        end: [a.end.x / k, a.end.y / k, a.end.z / k],
                        centre: [a.center[0] / k, a.center[1] / k],
                        turn,
                    });
                }
                c => {
                    let e = c.end_point() / k;
                    out.push(Canon {
                        arc: matches!(c, Curve::Arc(_)),
                        end: [e.x, e.y, e.z],
                        centre: [0.0; 2],
                        turn: 0,
                    });
                }
            }
        }
    }
    out
}

/// LinuxCNC's cases that the front end accepts but does not yet interpret as LinuxCNC does.
const NOT_COMPARED: &[(&str, &str)] = &[
    ("g10/g10-with-g92/", "rotated coordinate systems (G10 L2 R) are refused"),
    // Offset parameters are kept in machine units: that test's machine is in inches, ours in mm.
    ("unit-conversion/", "offset parameters in the test machine's inches (ours: mm), rotary positions not tracked"),
];

/// The MESSAGE calls of a canon log, in order.
fn their_messages(text: &str) -> Vec<String> {
    text.lines().filter_map(|l| Some(l[l.find("MESSAGE(\"")? + 9..l.rfind("\")")?].to_string())).collect()
}

/// Our messages: the text after `(MSG,` and `(DEBUG,` in the passthrough and inline comments.
fn our_messages(t: &Toolpath) -> Vec<String> {
    let mut texts = Vec::new();
    for item in &t.items {
        match item {
            Item::Pass(p) => texts.push(p.text.clone()),
            Item::Section(s) => texts.extend(s.inline.iter().map(|i| i.pass.text.clone())),
            Item::Event(_) => {}
        }
    }
    let mut out = Vec::new();
    for text in texts {
        let mut rest = text.as_str();
        while let Some(k) = rest.find('(') {
            let Some(e) = rest[k..].find(')') else { break };
            let body = rest[k + 1..k + e].trim_start();
            let lower = body.to_ascii_lowercase();
            if lower.starts_with("msg,") || lower.starts_with("debug,") {
                out.push(body[body.find(',').expect("comma") + 1..].to_string());
            }
            rest = &rest[k + e + 1..];
        }
    }
    out
}

#[test]
fn linuxcnc_expected_motion() {
    let Some(root) = corpus() else { return };
    let interp = root.join("linuxcnc/tests/interp");
    let mut cases: Vec<(PathBuf, PathBuf)> = Vec::new();
    let mut all = Vec::new();
    files(&interp, &mut all);
    for p in &all {
        let name = p.to_string_lossy();
        if name.ends_with(".ngc.expected") {
            cases.push((PathBuf::from(name.trim_end_matches(".expected")), p.clone()));
        } else if p.file_name().is_some_and(|n| n == "expected") {
            let dir = p.parent().expect("dir");
            let ngcs: Vec<_> =
                all.iter().filter(|q| q.parent() == Some(dir) && q.extension().is_some_and(|e| e == "ngc")).collect();
            if let [one] = ngcs.as_slice() {
                cases.push(((*one).clone(), p.clone()));
            }
        }
    }
    let mut compared = Vec::new();
    for (ngc, expected) in &cases {
        if let Some((_, why)) = NOT_COMPARED.iter().find(|n| ngc.to_string_lossy().contains(n.0)) {
            println!("note: {} not compared: {why}", ngc.display());
            continue;
        }
        let src = std::fs::read_to_string(ngc).expect("read ngc");
        let (t, diags) = run_at(&src, ngc);
        if has_errors(&diags) {
            continue;
        }
        let expected = std::fs::read_to_string(expected).expect("read expected");
        assert_eq!(our_messages(&t), their_messages(&expected), "{}: messages", ngc.display());
        let theirs = parse_canon(&expected);
        let ours = our_canon(&t);
        assert_eq!(ours.len(), theirs.len(), "{}: {ours:?} vs {theirs:?}", ngc.display());
        for (a, b) in ours.iter().zip(&theirs) {
            let close = |x: f64, y: f64| (x - y).abs() < 6e-5;
            assert!(a.arc == b.arc && (0..3).all(|i| close(a.end[i], b.end[i])), "{}: {a:?} vs {b:?}", ngc.display());
            if a.arc {
                assert!(
                    close(a.centre[0], b.centre[0]) && close(a.centre[1], b.centre[1]) && a.turn == b.turn,
                    "{}: {a:?} vs {b:?}",
                    ngc.display()
                );
            }
        }
        compared.push(ngc.display().to_string());
    }
    // The six good-arc cases, the ones without motion (g6164, fractional line numbers) and
    // the language's: exists, flowsnake (recursive subroutines), return-value, g53.
    assert!(compared.len() >= 12, "compared only {compared:?}");
}

#[test]
fn samples_are_clean() {
    let mut all = Vec::new();
    files(&Path::new(ROOT).join("samples"), &mut all);
    let mut n = 0;
    for p in all.iter().filter(|p| p.extension().is_some_and(|e| e == "nc") && !p.to_string_lossy().contains("/err/")) {
        let src = std::fs::read_to_string(p).expect("read sample");
        let (t, diags) = run(&src);
        assert!(diags.is_empty(), "{}: {diags:?}", p.display());
        assert!(t.items.iter().any(|i| matches!(i, Item::Section(_))), "{} has no motion", p.display());
        n += 1;
    }
    assert!(n >= 4);
}

#[test]
fn butterfly_sample() {
    let src = std::fs::read_to_string(Path::new(ROOT).join("samples/butterfly.nc")).expect("butterfly.nc");
    let (t, diags) = run(&src);
    assert!(diags.is_empty(), "{diags:?}");
    let sections: Vec<_> =
        t.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None }).collect();
    assert_eq!(sections.len(), 1);
    let Curve::Nurbs(n) = &sections[0].moves[0].curve else { panic!("not a NURBS") };
    assert_eq!((n.degree, n.points.len(), n.knots.len()), (3, 51, 55));
    assert_eq!(n.weights[14], 5.0);
    assert_eq!(sections[0].moves[0].feed, gcode_reshape::interp::Feed::Rate { mm_s: 150.0 });
}

#[test]
fn error_samples() {
    let mut all = Vec::new();
    files(&Path::new(ROOT).join("samples/err"), &mut all);
    let mut n = 0;
    for p in all.iter().filter(|p| p.extension().is_some_and(|e| e == "nc")) {
        let src = std::fs::read_to_string(p).expect("read");
        let expected: Vec<&str> = src.lines().map_while(|l| l.strip_prefix("; expect: ")).collect();
        assert!(!expected.is_empty(), "{} has no '; expect:' line", p.display());
        let (_, diags) = run(&src);
        let idx = LineIndex::new(&src);
        let got: Vec<String> = diags
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .map(|d| {
                let (l, c) = idx.line_col(&src, d.span.start);
                format!("{l}:{c}: error: {}", d.message)
            })
            .collect();
        assert_eq!(got, expected, "{}", p.display());
        n += 1;
    }
    assert!(n >= 5);
}

fn corpus_texts() -> Vec<String> {
    let Some(root) = corpus() else { return vec!["G0 X0\nG1 X1 F100\nM30\n".to_string()] };
    let mut all = Vec::new();
    files(&root, &mut all);
    all.iter()
        .filter(|p| is_program(p))
        .filter_map(|p| std::fs::read(p).ok())
        .filter(|b| b.len() < 20_000)
        .map(|b| String::from_utf8_lossy(&b).into_owned())
        .collect()
}

fn check_any(src: &str) {
    // A mutated loop bound may make a program loop long: a lower bound keeps each case short.
    let options = Options { max_iterations: Some(20_000), ..Options::default() };
    let (t, diags) = gcode_reshape::interp::front_end(src, &options, &|_| None);
    assert_spans_inside(src, &diags);
    for item in &t.items {
        if let Item::Section(s) = item {
            assert!(!s.moves.is_empty());
            for m in &s.moves {
                assert!(m.span.end <= src.len());
            }
        }
    }
}

const ALPHABET: &[u8] = b"GMXYZIJKRPQFSTNOL0123456789.-+ \t\n\r()%;/#[]eE";

proptest! {
    #![proptest_config(ProptestConfig { cases: 512, ..ProptestConfig::default() })]

    #[test]
    fn random_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        check_any(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_gcode_like(bytes in proptest::collection::vec(proptest::sample::select(ALPHABET), 0..400)) {
        check_any(std::str::from_utf8(&bytes).expect("ascii"));
    }

    #[test]
    fn corpus_mutations(file in any::<prop::sample::Index>(), edits in proptest::collection::vec((any::<prop::sample::Index>(), 0u8..3, proptest::sample::select(ALPHABET)), 1..12)) {
        let texts = CORPUS.with(|c| c.clone());
        let mut b = texts[file.index(texts.len())].clone().into_bytes();
        for (at, op, c) in edits {
            let i = at.index(b.len() + 1);
            match op {
                0 => b.insert(i, c),
                1 if i < b.len() => { b.remove(i); }
                _ if i < b.len() => b[i] = c,
                _ => b.push(c),
            }
        }
        check_any(&String::from_utf8_lossy(&b));
    }
}

thread_local! {
    static CORPUS: std::rc::Rc<Vec<String>> = std::rc::Rc::new(corpus_texts());
}
