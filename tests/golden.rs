//! Golden outputs: every samples/*.nc through the built binary with machines/paper-test1.toml
//! and `--no-reshape`, diffed byte for byte against tests/golden/<name>.no-reshape.nc, and
//! reshaped with the shipped trained profiles, against tests/golden/<name>.<machine>.nc
//! (paper-test1 for every sample, paper-test2 for the butterfly); outputs over 1 MB are kept as
//! a digest (`UPDATE_GOLDEN=1 cargo test --release --test golden` rewrites them all; read the
//! diff before committing). Each `--no-reshape` output is also checked as a dense program:
//! per-axis second differences within the acceleration limit, path speed within the feed cap
//! (both plus output rounding). Each reshaped output is checked against it: the same blocks
//! other than G1 in the same order (passthrough, the G93/G94 framing), every section at least
//! as long and ending on exactly the same point; and it parses back with no diagnostic, into
//! sections whose planned samples are its G1 blocks one per period.

use std::path::{Path, PathBuf};
use std::process::Command;

use gcode_reshape::AXES;
use gcode_reshape::interp::{Item, Options};
use gcode_reshape::machine;
use gcode_reshape::pipeline::front_end;
use gcode_reshape::plan;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const PERIOD_S: f64 = 1e-3;
const ACC_MAX: f64 = 3000.0;
const FEED_MAX: f64 = 150.0;
/// Half a unit of the last written digit (decimals = 4), mm.
const ROUNDING_MM: f64 = 0.5e-4;
/// Outputs longer than this are kept as a digest and their first lines, not whole.
const WHOLE_MAX_BYTES: usize = 1 << 20;
const HEAD_LINES: usize = 400;

fn samples() -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(Path::new(ROOT).join("samples"))
        .map(|d| {
            d.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.extension().is_some_and(|e| e == "nc")).collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

fn post(sample: &Path) -> (bool, String, String) {
    post_with(sample, "paper-test1", &["--no-reshape"])
}

fn post_with(sample: &Path, machine: &str, extra: &[&str]) -> (bool, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_gcode-reshape"))
        .arg("post")
        .arg(sample)
        .arg("--machine")
        .arg(Path::new(ROOT).join(format!("machines/{machine}.toml")))
        .args(extra)
        .output()
        .expect("the binary runs");
    (
        out.status.success(),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

/// The G1 positions of each G93 section of a dense program (mm, as paper-test1 writes; the
/// increments of a G91 section summed from 0).
fn dense_sections(text: &str) -> Vec<Vec<[Option<f64>; 3]>> {
    let mut sections = Vec::new();
    let mut cur: Option<Vec<[Option<f64>; 3]>> = None;
    let mut incremental = false;
    let mut sum = [0.0; 3];
    for line in text.lines() {
        match line {
            "G93" => {
                cur = Some(Vec::new());
                sum = [0.0; 3];
            }
            "G94" => sections.extend(cur.take()),
            l if l.starts_with("G1 ") => {
                let mut p = [None; 3];
                for w in l.split(' ').skip(1) {
                    let a = match w.as_bytes()[0] {
                        b'X' => 0,
                        b'Y' => 1,
                        b'Z' => 2,
                        _ => continue,
                    };
                    let v: f64 = w[1..].parse().expect("a number");
                    p[a] = Some(if incremental {
                        sum[a] += v;
                        sum[a]
                    } else {
                        v
                    });
                }
                if let Some(c) = cur.as_mut() {
                    c.push(p);
                }
            }
            l => {
                let code = |c: &str| l.split(|ch: char| !ch.is_ascii_alphanumeric()).any(|w| w == c);
                if code("G91") {
                    incremental = true;
                } else if code("G90") {
                    incremental = false;
                }
            }
        }
    }
    sections.extend(cur);
    sections
}

fn check_dense(name: &str, text: &str) {
    for (i, s) in dense_sections(text).iter().enumerate() {
        for a in 0..3 {
            let x: Vec<f64> = s.iter().filter_map(|p| p[a]).collect();
            if x.len() != s.len() {
                continue;
            }
            for w in x.windows(3) {
                let acc = (w[2] - 2.0 * w[1] + w[0]).abs() / (PERIOD_S * PERIOD_S);
                let allowed = 1.01 * ACC_MAX + 4.0 * ROUNDING_MM / (PERIOD_S * PERIOD_S);
                assert!(acc <= allowed, "{name}: section {i}, axis {a}: acceleration {acc} mm/s^2");
            }
        }
        // Each axis within its velocity limit (a dense rapid's path is faster than the feed
        // limit on a diagonal, as a G0 is).
        for w in s.windows(2) {
            for (p1, p0) in w[1].iter().zip(&w[0]) {
                let d = (p1.unwrap_or(0.0) - p0.unwrap_or(0.0)).abs();
                let allowed = 1.01 * FEED_MAX + 2.0 * ROUNDING_MM / PERIOD_S;
                assert!(d / PERIOD_S <= allowed, "{name}: section {i}: axis speed {} mm/s", d / PERIOD_S);
            }
        }
    }
}

/// A long output as its size, an FNV-1a hash of its bytes, and its first lines.
fn digest(text: &str) -> String {
    let hash = text.bytes().fold(0xcbf2_9ce4_8422_2325u64, |h, b| (h ^ b as u64).wrapping_mul(0x0100_0000_01b3));
    let head: String = text.split_inclusive('\n').take(HEAD_LINES).collect();
    format!(
        "(bytes {}, lines {}, fnv1a64 {hash:016x}; the first {HEAD_LINES} lines follow)\n{head}",
        text.len(),
        text.lines().count()
    )
}

/// Compares an output with its golden file (or writes it under UPDATE_GOLDEN); a difference
/// is pushed to `failures`.
fn compare(name: &str, kind: &str, text: String, failures: &mut Vec<String>) {
    let dir = Path::new(ROOT).join("tests/golden");
    let (golden, text) = if text.len() > WHOLE_MAX_BYTES {
        (dir.join(format!("{name}.{kind}.digest")), digest(&text))
    } else {
        (dir.join(format!("{name}.{kind}.nc")), text)
    };
    if std::env::var_os("UPDATE_GOLDEN").is_some() {
        std::fs::write(&golden, &text).expect("write golden");
        return;
    }
    match std::fs::read_to_string(&golden) {
        Ok(want) if want == text => {}
        Ok(want) => {
            let line = want.lines().zip(text.lines()).position(|(a, b)| a != b).map_or(0, |i| i + 1);
            failures.push(format!("{name}: differs from {} at line {line}", golden.display()));
        }
        Err(_) => failures.push(format!("{name}: no golden output {} (run with UPDATE_GOLDEN=1)", golden.display())),
    }
}

#[test]
fn samples_match_their_golden_outputs() {
    let list = samples();
    if list.is_empty() {
        eprintln!("no samples/*.nc yet: nothing to compare");
        return;
    }
    let mut failures = Vec::new();
    for sample in &list {
        let name = sample.file_stem().unwrap().to_string_lossy().into_owned();
        let (ok, plain, stderr) = post(sample);
        assert!(ok, "{name}: post failed:\n{stderr}");
        check_dense(&name, &plain);
        let mut machines = vec!["paper-test1"];
        if name == "butterfly" {
            // The Test 2 machine, and a PI drive (kd = 0).
            machines.extend(["paper-test2", "paper-test1-pi"]);
        }
        for m in machines {
            let (ok, shaped, stderr) = post_with(sample, m, &[]);
            assert!(ok, "{name}: post --machine {m} failed:\n{stderr}");
            check_reshaped(&format!("{name} on {m}"), &shaped, &plain);
            check_parses_back(&format!("{name} on {m}"), &shaped, m);
            compare(&name, m, shaped, &mut failures);
        }
        compare(&name, "no-reshape", plain, &mut failures);
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// The lines of a dense program other than its G1 blocks and its header comment, each with the
/// number of G1 blocks before it in its G93 section (inline passthrough), or None outside one.
fn frame(text: &str) -> Vec<(&str, Option<usize>)> {
    let mut in_section: Option<usize> = None;
    let mut out = Vec::new();
    let mut after_rapid = false;
    for l in text.lines().skip(1) {
        // The dwell after the controller's G0 settles the reshaper's model (SPEC.md): its
        // length is the reshaped run's own, the planned run's a stop alone.
        let l = if after_rapid && l.starts_with("G4 P") { "G4 P(settling)" } else { l };
        after_rapid = l.starts_with("G0 ") || l.starts_with("G00 ");
        match l {
            l if l.starts_with("G1 ") => {
                if let Some(n) = in_section.as_mut() {
                    *n += 1;
                }
                continue;
            }
            "G93" => in_section = Some(0),
            "G94" => in_section = None,
            _ => {}
        }
        out.push((l, in_section));
    }
    out
}

/// A reshaped output against the `--no-reshape` one of the same program: the same framing
/// and passthrough, each section at least as long, ending on the same point exactly.
fn check_reshaped(name: &str, shaped: &str, plain: &str) {
    // The header is the first line, or the second after a leading `%` tape marker.
    let header = shaped.strip_prefix("%\n").unwrap_or(shaped);
    assert!(header.starts_with("(gcode-reshape "), "{name}: header");
    assert_eq!(frame(shaped), frame(plain), "{name}: blocks other than G1 differ, or inline ones moved");
    let (s, p) = (dense_sections(shaped), dense_sections(plain));
    assert_eq!(s.len(), p.len(), "{name}: sections");
    for (i, (s, p)) in s.iter().zip(&p).enumerate() {
        assert!(s.len() >= p.len(), "{name}: section {i} is shorter reshaped ({} < {})", s.len(), p.len());
        let (end_s, end_p) = (s.last().unwrap(), p.last().unwrap());
        for a in 0..3 {
            let (x, y) = (end_s[a].unwrap_or(0.0), end_p[a].unwrap_or(0.0));
            assert!((x - y).abs() < 1e-9, "{name}: section {i} ends at {end_s:?}, the program at {end_p:?}");
        }
    }
}

/// A dense output read back: no diagnostic, and each section planned gives one sample per G1
/// block, on the block's end point (a zero-length block, where the command holds still, keeps
/// its period).
fn check_parses_back(name: &str, text: &str, machine: &str) {
    let (toolpath, diags) = front_end(text, &Options::default());
    assert!(diags.is_empty(), "{name}: {diags:?}");
    let src = std::fs::read_to_string(Path::new(ROOT).join(format!("machines/{machine}.toml"))).unwrap();
    let limits = machine::load(&src).unwrap().limits();
    let sections: Vec<_> =
        toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None }).collect();
    let dense = dense_sections(text);
    assert_eq!(sections.len(), dense.len(), "{name}: sections read back");
    for (i, (s, d)) in sections.iter().zip(&dense).enumerate() {
        assert_eq!(s.moves.len(), d.len(), "{name}: section {i}: moves read back");
        let t = plan::plan_section(s, &limits).unwrap();
        assert_eq!(t.points.len() - 1, d.len(), "{name}: section {i}: periods of the planned blocks");
        let end: Vec<[f64; AXES]> = s.moves.iter().map(|m| m.curve.end_point().into()).collect();
        assert_eq!(t.points[1..], end[..], "{name}: section {i}: samples on the block ends");
    }
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    if let Some(sample) = samples().first() {
        assert_eq!(post(sample).1, post(sample).1);
    }
}
