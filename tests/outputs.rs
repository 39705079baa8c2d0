//! Output targets that are not regular files: `-o` onto a pipe (or a device such as
//! /dev/null) is written in place, never replaced by a plain file.

use std::io::Read as _;
use std::process::Command;

const BIN: &str = env!("CARGO_BIN_EXE_gcode-reshape");
const ROOT: &str = env!("CARGO_MANIFEST_DIR");

#[test]
fn a_pipe_stays_a_pipe() {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-fifo-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let fifo = dir.join("out.fifo");
    let made = Command::new("mkfifo").arg(&fifo).status();
    if !made.is_ok_and(|s| s.success()) {
        println!("note: no mkfifo here; skipped");
        return;
    }
    let reader = {
        let fifo = fifo.clone();
        std::thread::spawn(move || {
            let mut text = Vec::new();
            std::fs::File::open(&fifo).unwrap().read_to_end(&mut text).unwrap();
            text
        })
    };
    let args = |out: &str| {
        vec![
            "post".to_string(),
            format!("{ROOT}/samples/corners.nc"),
            "--machine".into(),
            format!("{ROOT}/machines/paper-test1.toml"),
            "--no-reshape".into(),
            "-o".into(),
            out.to_string(),
        ]
    };
    let run = Command::new(BIN).args(args(fifo.to_str().unwrap())).output().unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let through_pipe = reader.join().unwrap();
    let to_stdout = Command::new(BIN).args(args("-")).output().unwrap();
    assert_eq!(through_pipe, to_stdout.stdout);
    use std::os::unix::fs::FileTypeExt as _;
    assert!(std::fs::metadata(&fifo).unwrap().file_type().is_fifo(), "the pipe was replaced by a file");
    let _ = std::fs::remove_dir_all(&dir);
}

/// Text that is not UTF-8 is refused at the line and column of its first bad byte.
#[test]
fn a_non_utf8_program_is_located() {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-utf8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("latin1.nc");
    std::fs::write(&file, b"G21\nG0 X1 (caf\xe9)\nM30\n").unwrap();
    let run = Command::new(BIN).arg("check").arg(&file).output().unwrap();
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(
        stderr.starts_with(&format!("{}:2:11: error: not UTF-8 text: byte 0xE9 is not valid UTF-8", file.display())),
        "{stderr}"
    );
    // Binary input: the first bad byte, whichever it is.
    let file = dir.join("binary.nc");
    std::fs::write(&file, b"G21\nG0 X1\n\x7fELF\x00\x02\xff\n").unwrap();
    let run = Command::new(BIN).arg("check").arg(&file).output().unwrap();
    assert_eq!(run.status.code(), Some(1));
    let stderr = String::from_utf8_lossy(&run.stderr);
    assert!(stderr.starts_with(&format!("{}:3:5: error: binary input: byte 0x00 (NUL)", file.display())), "{stderr}");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `expand` writes its output whole or not at all, and reads the profile's tool table
/// (relative to the profile) for G43.
#[test]
fn expand_reads_the_tool_table_and_writes_whole_or_nothing() {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-expand-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let profile = std::fs::read_to_string(format!("{ROOT}/machines/paper-test1.toml")).unwrap();
    let profile = profile.replacen("\n", "\ntool_table = \"tools.tbl\"\n", 1);
    std::fs::write(dir.join("m.toml"), profile).unwrap();
    std::fs::write(dir.join("tools.tbl"), "T1 P1 Z10.5 ;probe\n").unwrap();
    std::fs::write(dir.join("p.ngc"), "G21 G90\nG0 X0 Y0 Z0\nT1 M6\nG43 H1\nG0 Z5\nM30\n").unwrap();
    let out = dir.join("out.ngc");
    std::fs::write(&out, "old").unwrap();
    // Without the table: refused, and the old output stays.
    let run = Command::new(BIN).arg("expand").arg(dir.join("p.ngc")).arg("-o").arg(&out).output().unwrap();
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("p.ngc:4:1: error: G43 needs the tool table"));
    assert_eq!(std::fs::read_to_string(&out).unwrap(), "old");
    let run = Command::new(BIN)
        .arg("expand")
        .arg(dir.join("p.ngc"))
        .arg("--machine")
        .arg(dir.join("m.toml"))
        .arg("-o")
        .arg(&out)
        .output()
        .unwrap();
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    let text = std::fs::read_to_string(&out).unwrap();
    assert_eq!(text, "G21 G90 G94\nG0 X0.000000 Y0.000000 Z0.000000\nT1 M6\nG0 Z15.500000\nM30\n");
    let _ = std::fs::remove_dir_all(&dir);
}

/// `check --dialect grbl` reads axis words before any motion code as Grbl does (a rapid); the
/// profile's `dialect` key does the same, and `--dialect` overrides it.
#[test]
fn the_dialect_decides_the_start_up_motion_mode() {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-dialect-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("grbl.nc");
    std::fs::write(&file, "G21 G90\nX10 Y5\nG1 X20 F600\nM30\n").unwrap();
    let profile = std::fs::read_to_string(format!("{ROOT}/machines/paper-test1.toml")).unwrap();
    let grbl = dir.join("grbl.toml");
    std::fs::write(&grbl, profile.replacen("name = \"paper-test1\"", "name = \"paper-test1\"\ndialect = \"grbl\"", 1))
        .unwrap();
    let check = |extra: &[&str]| Command::new(BIN).arg("check").arg(&file).args(extra).output().unwrap().status.code();
    assert_eq!(check(&[]), Some(1));
    assert_eq!(check(&["--dialect", "grbl"]), Some(0));
    assert_eq!(check(&["--machine", grbl.to_str().unwrap()]), Some(0));
    assert_eq!(check(&["--machine", grbl.to_str().unwrap(), "--dialect", "linuxcnc"]), Some(1));
    let _ = std::fs::remove_dir_all(&dir);
}

/// `o<name> call` reads name.ngc beside the program, in `check` and `post` alike; without the
/// file the call is a located error.
#[test]
fn subroutine_files_beside_the_program() {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-subs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let program = dir.join("part.ngc");
    std::fs::write(&program, "G21 G90\nG0 X0 Y0 Z0\no<edge> call [10]\no<edge> call [20]\nM30\n").unwrap();
    std::fs::write(dir.join("edge.ngc"), "o<edge> sub\nG1 X#1 F600\no<edge> endsub\n").unwrap();
    let machine = format!("{ROOT}/machines/paper-test1.toml");
    let check = Command::new(BIN).arg("check").arg(&program).output().unwrap();
    assert!(check.status.success(), "{}", String::from_utf8_lossy(&check.stderr));
    let post = Command::new(BIN)
        .args(["post", program.to_str().unwrap(), "--machine", &machine, "--no-reshape", "-q"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&post.stdout);
    assert!(post.status.success(), "{}", String::from_utf8_lossy(&post.stderr));
    assert!(text.lines().any(|l| l.starts_with("G1 X20.0000")), "{text}");
    std::fs::remove_file(dir.join("edge.ngc")).unwrap();
    let check = Command::new(BIN).arg("check").arg(&program).output().unwrap();
    let err = String::from_utf8_lossy(&check.stderr);
    assert!(!check.status.success() && err.contains("part.ngc:3:1: error: o<edge> call: no subroutine"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
