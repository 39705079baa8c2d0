//! `gcode-reshape linuxcnc` and `linuxcnc-config` through the binary, without LinuxCNC: the
//! job is the program and its streams beside it, all or nothing; the configuration's M-codes
//! are executable.

use std::os::unix::fs::PermissionsExt as _;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("linuxcnc-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_gcode-reshape")).args(args).current_dir(ROOT).output().unwrap()
}

fn names(dir: &Path) -> Vec<String> {
    let mut n: Vec<String> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    n.sort();
    n
}

#[test]
fn the_job_is_the_program_and_its_streams() {
    let dir = scratch("job");
    let job = dir.join("corners.ngc");
    let out =
        run(&["linuxcnc", "samples/corners.nc", "--machine", "machines/paper-test1.toml", "-o", job.to_str().unwrap()]);
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{said}");
    assert!(said.contains("; 3 streams beside "), "{said}");
    assert_eq!(names(&dir), ["corners.1.stream", "corners.2.stream", "corners.3.stream", "corners.ngc"]);
    let program = std::fs::read_to_string(&job).unwrap();
    for n in 1..=3 {
        let stream = std::fs::read_to_string(dir.join(format!("corners.{n}.stream"))).unwrap();
        let rows = stream.lines().filter(|l| !l.starts_with('#')).count();
        assert!(program.contains(&format!("\nM100 P{n} Q{rows}\n")), "stream {n}, {rows} rows");
    }
    assert!(!program.lines().any(|l| l.starts_with("G1 ")), "no dense block is left");
    // A job that fails writes nothing and leaves the old one as it was.
    let bad = dir.join("bad.nc");
    std::fs::write(&bad, "G21 G90\nG0 X0 Y0\nG1 X1 F6000\nM62 P9\nG1 X2\nM30\n").unwrap();
    let out = run(&[
        "linuxcnc",
        bad.to_str().unwrap(),
        "--machine",
        "machines/paper-test1.toml",
        "-o",
        job.to_str().unwrap(),
    ]);
    assert_eq!(out.status.code(), Some(1));
    assert!(
        String::from_utf8_lossy(&out.stderr)
            .contains("bad.nc:5:1: error: `M62 P9` along a streamed cut: P names digital output 9")
    );
    assert_eq!(std::fs::read_to_string(&job).unwrap(), program);
    assert_eq!(names(&dir).len(), 5, "{:?}", names(&dir));
    let out = run(&["linuxcnc", "samples/corners.nc", "--machine", "machines/paper-test1.toml", "-o", "-"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("needs a file name"));
}

#[test]
fn the_configuration_of_a_profile() {
    let dir = scratch("config").join("lcnc");
    let out = run(&["linuxcnc-config", "--machine", "machines/paper-test2.toml", "-o", dir.to_str().unwrap()]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(names(&dir), ["M100", "M101", "gr_stream.py", "paper-test2.hal", "paper-test2.ini", "paper-test2.tbl"]);
    for m in ["M100", "M101"] {
        let mode = std::fs::metadata(dir.join(m)).unwrap().permissions().mode();
        assert_eq!(mode & 0o111, 0o111, "{m} is executable");
    }
    let ini = std::fs::read_to_string(dir.join("paper-test2.ini")).unwrap();
    assert!(ini.contains("\nSERVO_PERIOD = 1000000\n") && ini.contains("\nHALFILE = paper-test2.hal\n"));
}

#[test]
fn pid_configuration_and_its_capture_for_train() {
    let dir = scratch("pid");
    let out = run(&[
        "linuxcnc-config",
        "--machine",
        "machines/paper-test1.toml",
        "--drives",
        "pid",
        "-o",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(names(&dir).contains(&"paper-test1-log.hal".to_string()));
    // A capture is read only with --log-format halsampler; its errors are located.
    let capture = dir.join("capture.txt");
    std::fs::write(&capture, "0 1 1 0 0 0 0 0 0 0\n2 1 1 0 0 0 0 0 0 0\n").unwrap();
    let profile = dir.join("out.toml");
    let train = |format: &str| {
        run(&[
            "train",
            "--machine",
            "machines/paper-test1.toml",
            "--log",
            capture.to_str().unwrap(),
            "--log-format",
            format,
            "-o",
            profile.to_str().unwrap(),
        ])
    };
    let out = train("halsampler");
    let said = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(said.contains("capture.txt:2:1: error: sample 2 follows sample 0: rows are missing"), "{said}");
    let out = train("csv");
    let said = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{said}");
    assert!(said.contains("capture.txt:1:1: error: unknown column"), "{said}");
    assert!(said.contains("= hint: this looks like halsampler's capture of the LinuxCNC recipe"), "{said}");
    assert!(!profile.exists());
}
