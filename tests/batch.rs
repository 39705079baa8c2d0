//! `batch` on a folder of good and broken jobs in subfolders: exit 1, every good output
//! present and byte-identical to a single `post`, nothing written for the broken ones, each
//! named in the summary.

use std::path::{Path, PathBuf};
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_gcode-reshape");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

const GOOD_A: &str = "G21 G90 G17\nG0 X0 Y0\n(square)\nG1 X10 F3000\nY10\nX0\nY0\nM30\n";
const GOOD_B: &str = "G21 G90\nG0 X5 Y5\nG2 X15 Y5 I5 J0 F1200\nM5\nG1 X5 Y15 F600\nM30\n";
const BROKEN: &str = "G21 G90\nG0 X0 Y0\nG1 X10 Y[1/0] F600\nM30\n";

#[test]
fn good_and_broken_jobs() {
    let dir = scratch("batch-in");
    let out = scratch("batch-out");
    write(&dir.join("a.nc"), GOOD_A);
    write(&dir.join("deep/er/b.ngc"), GOOD_B);
    write(&dir.join("bad/c.gcode"), BROKEN);
    write(&dir.join("notes.txt"), "not a program\n");
    let machine = format!("{ROOT}/machines/paper-test1.toml");
    let run = Command::new(BIN)
        .args(["batch", dir.to_str().unwrap(), "--machine", &machine, "-o", out.to_str().unwrap(), "--jobs", "2"])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(run.status.code(), Some(1), "a broken job makes the batch fail\n{stdout}\n{stderr}");
    assert!(stderr.contains("c.gcode:3:"), "the broken job's diagnostic names its line: {stderr}");
    for (rel, ok) in [("a.nc", true), ("deep/er/b.ngc", true), ("bad/c.gcode", false)] {
        let line =
            stdout.lines().find(|l| l.starts_with(rel)).unwrap_or_else(|| panic!("{rel} not in summary:\n{stdout}"));
        assert_eq!(line.trim_end().ends_with("ok"), ok, "{line}");
        let written = out.join(rel);
        assert_eq!(written.exists(), ok, "{rel}");
        if ok {
            let single = Command::new(BIN)
                .args(["post", dir.join(rel).to_str().unwrap(), "--machine", &machine])
                .output()
                .unwrap();
            assert!(single.status.success(), "{}", String::from_utf8_lossy(&single.stderr));
            assert_eq!(std::fs::read(&written).unwrap(), single.stdout, "{rel}: batch and post differ");
        }
    }
    assert!(!out.join("notes.txt").exists(), "other files are left alone");
    let leftovers: Vec<_> = walk(&out).into_iter().filter(|p| p.to_string_lossy().contains(".tmp-")).collect();
    assert!(leftovers.is_empty(), "temporary files left: {leftovers:?}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&out);
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    for e in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let p = e.path();
        if p.is_dir() {
            all.extend(walk(&p));
        } else {
            all.push(p);
        }
    }
    all
}

/// A warning that many jobs share gives its hint once per run, under its first job; every job
/// keeps its own warning line.
#[test]
fn each_hint_once_per_run() {
    let dir = scratch("batch-hints");
    let out = scratch("batch-hints-out");
    // A feed move from a position the program never set: a warning with a hint.
    for name in ["a.nc", "b.nc", "c.nc"] {
        write(&dir.join(name), "G21 G90\nG1 X10 F600\nM30\n");
    }
    let machine = format!("{ROOT}/machines/paper-test1.toml");
    let run = Command::new(BIN)
        .args(["batch", dir.to_str().unwrap(), "--machine", &machine, "-o", out.to_str().unwrap(), "--jobs", "2"])
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert_eq!(stderr.matches("warning: feed move from a position the program has not set").count(), 3, "{stderr}");
    assert_eq!(stderr.matches("= hint: program a G0 to the start point first").count(), 1, "{stderr}");
    assert!(stderr.find("a.nc:2:1: warning").unwrap() < stderr.find("= hint").unwrap(), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&out);
}
