//! The RS274/NGC language against LinuxCNC's own interpreter: every corpus program that uses
//! parameters, expressions or O-words and that the front end accepts makes the same feed moves
//! (end points, in order) as `rs274 -g` prints. Runs where rs274 is installed; in CI
//! (`CI=true`) its absence is a failure.

#[path = "shared/corpus.rs"]
mod shared_corpus;
use shared_corpus::{SUBROUTINE_FILES, corpus, files};

use std::path::Path;
use std::process::Command;

use gcode_reshape::diag::has_errors;
use gcode_reshape::geometry::{Curve, Plane};
use gcode_reshape::interp::{Feed, Item, Options, Toolpath, front_end};
use gcode_reshape::syntax::ngc::uses_language;

const RS274: &str = "/usr/bin/rs274";

/// Programs whose motion is not compared, and why.
const NOT_COMPARED: &[(&str, &str)] = &[
    ("nc_files/offsets.ngc", "rs274 refuses its `M61 Q#<n> G43` (its stand-alone tool table)"),
    ("nc_files/systems.ngc", "G5.1 splines, which rs274 prints as NURBS calls that are not compared"),
    ("unit-conversion/", "rotary positions are not tracked"),
    ("stcline/smiley.nc", "G43 H1 without a tool table: Z is not known (tests/expand.rs compares it with one)"),
    ("G6/Curva_Stella_1_2-xy.ngc", "Fanuc's G6.2 NURBS, which rs274 does not take"),
    // Known difference: LinuxCNC's rules for a main program beside o-subs (M30 before the first
    // sub, no end at the end of the file) are not applied; we accept these.
    ("test-illegal-end-main-with-eof.ngc", "LinuxCNC's main-program rules"),
    ("test-illegal-no-m30-before-osub.ngc", "LinuxCNC's main-program rules"),
];

/// The end points of the feed moves (x, y, z in program units), zero-length ones left out.
fn theirs(out: &str) -> Vec<[f64; 3]> {
    let mut plane = Plane::XY;
    let mut at = [0.0; 3];
    let mut moves = Vec::new();
    for l in out.lines() {
        let args = |name: &str| -> Option<Vec<f64>> {
            let i = l.find(name)?;
            let inner = &l[i + name.len()..l.rfind(')')?];
            Some(inner.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        };
        if l.contains("SELECT_PLANE(CANON_PLANE_XY") {
            plane = Plane::XY;
        } else if l.contains("SELECT_PLANE(CANON_PLANE_XZ") {
            plane = Plane::ZX;
        } else if l.contains("SELECT_PLANE(CANON_PLANE_YZ") {
            plane = Plane::YZ;
        }
        if let Some(a) = args("STRAIGHT_TRAVERSE(") {
            at = [a[0], a[1], a[2]];
        } else if let Some(a) = args("STRAIGHT_FEED(") {
            let p = [a[0], a[1], a[2]];
            if p != at {
                moves.push(p);
            }
            at = p;
        } else if let Some(a) = args("ARC_FEED(") {
            // first, second, ..., axis end: by plane.
            at = match plane {
                Plane::XY => [a[0], a[1], a[5]],
                Plane::ZX => [a[1], a[5], a[0]],
                Plane::YZ => [a[5], a[0], a[1]],
            };
            moves.push(at);
        }
    }
    moves
}

fn ours(t: &Toolpath) -> Vec<[f64; 3]> {
    let mut moves = Vec::new();
    for item in &t.items {
        let Item::Section(s) = item else { continue };
        let k = if s.output.inch { 25.4 } else { 1.0 };
        for m in &s.moves {
            let e = m.curve.end_point() / k;
            if !matches!(&m.curve, Curve::Line(l) if l.p0 == l.p1) && m.feed != Feed::Rapid {
                moves.push([e.x, e.y, e.z]);
            }
        }
    }
    moves
}

fn compare(path: &Path) -> Result<bool, String> {
    let Ok(src) = std::fs::read_to_string(path) else { return Ok(false) };
    if !uses_language(&src) {
        return Ok(false);
    }
    let dir = path.parent().expect("a folder");
    let (t, diags) =
        front_end(&src, &Options::default(), &|name| std::fs::read_to_string(dir.join(format!("{name}.ngc"))).ok());
    if has_errors(&diags) {
        return Ok(false);
    }
    let out = Command::new(RS274).arg("-g").arg(path).current_dir(dir).output().map_err(|e| e.to_string())?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        return Err(format!("rs274 refused it: {}", String::from_utf8_lossy(&out.stderr).lines().last().unwrap_or("")));
    }
    let (a, b) = (ours(&t), theirs(&text));
    if a.len() != b.len() {
        return Err(format!("{} feed moves, rs274 {}", a.len(), b.len()));
    }
    for (k, (p, q)) in a.iter().zip(&b).enumerate() {
        if (0..3).any(|i| (p[i] - q[i]).abs() > 6e-5 * q[i].abs().max(1.0)) {
            return Err(format!("move {k}: ours {p:?}, rs274 {q:?}"));
        }
    }
    Ok(true)
}

#[test]
fn programs_in_the_language_move_as_linuxcnc_does() {
    let Some(root) = corpus() else { return };
    if !Path::new(RS274).exists() {
        assert!(std::env::var("CI").as_deref() != Ok("true"), "{RS274} is absent, and CI=true");
        println!("note: {RS274} is absent; the comparison with LinuxCNC is skipped");
        return;
    }
    let mut all = Vec::new();
    files(&root, &mut all);
    let (mut compared, mut failures) = (0, Vec::new());
    for p in all.iter().filter(|p| p.extension().is_some_and(|e| e == "ngc" || e == "nc")) {
        let name = p.to_string_lossy();
        if name.contains("/interp/bad/")
            || NOT_COMPARED.iter().any(|n| name.contains(n.0))
            || SUBROUTINE_FILES.iter().any(|n| name.contains(n))
        {
            continue;
        }
        match compare(p) {
            Ok(true) => compared += 1,
            Ok(false) => {}
            Err(e) => failures.push(format!("{name}: {e}")),
        }
    }
    assert!(failures.is_empty(), "{} programs differ:\n{}", failures.len(), failures.join("\n"));
    assert!(compared >= 20, "compared only {compared}");
}
