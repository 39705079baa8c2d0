//! The digital twin end to end: `simulate` on programs, its sensor log, and its errors, through
//! the library and through the binary.

use std::path::{Path, PathBuf};
use std::process::Command;

use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::post::PostOptions;
use gcode_reshape::pipeline::simulate::{SimulateOptions, SimulateOutput, simulate};
use gcode_reshape::servo::log;

const TEST1: &str = include_str!("../machines/paper-test1.toml");
const TEST2: &str = include_str!("../machines/paper-test2.toml");

/// A short xy job: a line, an arc and back, at the butterfly's feed.
const JOB: &str = "G21 G90 G17\nG0 X0 Y0 Z0\nG1 X50 Y20 F9000\nG2 X70 Y0 R20\nG1 X0 Y0\nM30\n";

fn profile(src: &str) -> Profile {
    machine::load(src).expect("shipped profile")
}

fn run(src: &str, p: &Profile, options: &SimulateOptions) -> SimulateOutput {
    simulate(src, p, options, &mut |_, _| {}).unwrap_or_else(|d| panic!("{d:?}"))
}

#[test]
fn tracking_error_of_a_job() {
    let out = run(JOB, &profile(TEST1), &SimulateOptions::default());
    assert_eq!(out.axes.iter().map(|a| a.axis).collect::<Vec<_>>(), [0, 1]);
    for a in &out.axes {
        // Hundreds of um at 150 mm/s and 3000 mm/s^2 on the paper's Test 1 machine.
        assert!(a.max_um > 100.0 && a.max_um < 1000.0, "{a:?}");
        assert!(a.rms_um > 10.0 && a.rms_um < a.max_um, "{a:?}");
        assert!((3..=5).contains(&a.line), "{a:?}");
    }
    // The heavier Test 2 machine lags more.
    let out2 = run(JOB, &profile(TEST2), &SimulateOptions::default());
    for (a, b) in out.axes.iter().zip(&out2.axes) {
        assert!(b.max_um > a.max_um, "{a:?} vs {b:?}");
    }
}

#[test]
fn table_and_log_are_deterministic_and_parse_back() {
    let p = profile(TEST1);
    let a = run(JOB, &p, &SimulateOptions::default());
    let b = run(JOB, &p, &SimulateOptions::default());
    assert_eq!(a.table(), b.table());
    let text = log::write(&a.log, a.pos_decimals);
    assert_eq!(text, log::write(&b.log, b.pos_decimals));
    let table = a.table();
    let lines: Vec<&str> = table.lines().collect();
    assert_eq!(lines[0].split_whitespace().collect::<Vec<_>>(), ["axis", "max_um", "rms_um", "at_s", "line"]);
    assert_eq!(lines.len(), 3);
    assert!(text.starts_with("t,x_cmd,x_pos,x_u,y_cmd,y_pos,y_u\n0.000,0.000000,0.0000,0.000000,"));
    let back = log::parse(&text).unwrap();
    assert_eq!(back.axes.len(), 2);
    assert_eq!(back.len(), a.log.len());
    assert!((back.period_s - 0.001).abs() < 1e-12);
    // Positions at the encoder's 0.1 um; the figures from the unquantised positions agree.
    let x = back.axis("x").unwrap();
    assert!(x.pos.iter().all(|p| ((p * 1e4) - (p * 1e4).round()).abs() < 1e-6));
    let max_um = x.cmd.iter().zip(&x.pos).map(|(c, p)| (c - p).abs()).fold(0.0, f64::max) * 1e3;
    assert!((max_um - a.axes[0].max_um).abs() < 0.2, "{max_um} vs {}", a.axes[0].max_um);
}

#[test]
fn a_dense_g93_program_runs_with_its_own_timing() {
    // Write the planned command of a line as one G93 block per period: the same motion.
    // (tests/reshape_cli.rs checks that a repeated point, a zero-length G93 block, keeps its period.)
    let p = profile(TEST1);
    let a = run("G21 G90\nG0 X0 Y0 Z0\nG1 X40 Y10 F9000\nM30\n", &p, &SimulateOptions::default());
    let (x, y) = (a.log.axis("x").unwrap(), a.log.axis("y").unwrap());
    let mut dense = String::from("G21 G90 G17\nG0 X0 Y0 Z0\nG93\n");
    for k in 1..x.cmd.len() {
        dense.push_str(&format!("G1 X{:.4} Y{:.4} F60000\n", x.cmd[k], y.cmd[k]));
    }
    dense.push_str("G94\nM30\n");
    let b = run(&dense, &p, &SimulateOptions::default());
    assert_eq!(b.log.len(), a.log.len());
    for (ea, eb) in a.axes.iter().zip(&b.axes) {
        // The 4-decimal command differs from the planned one by at most 0.05 um.
        assert!((ea.max_um - eb.max_um).abs() < 0.1 && (ea.rms_um - eb.rms_um).abs() < 0.1, "{ea:?} {eb:?}");
    }
}

#[test]
fn reshaping_removes_most_of_the_error() {
    let p = profile(TEST1);
    let plain = run(JOB, &p, &SimulateOptions::default());
    let options = SimulateOptions {
        reshape: Some(PostOptions { friction_none: true, ..Default::default() }),
        ..Default::default()
    };
    let shaped = run(JOB, &p, &options);
    for (a, b) in plain.axes.iter().zip(&shaped.axes) {
        // Without the learned friction only inertia and damping are compensated; the
        // friction's share (about fc / (ka kt kp) = 50 um at reversals) stays.
        assert!(b.rms_um < 0.5 * a.rms_um, "{a:?} -> {b:?}");
    }
}

#[test]
fn errors_of_simulate() {
    let p = profile(TEST1);
    // An axis that moves without a plant.
    let no_plant = profile(&TEST1.replacen(
        "[axes.y.plant]\nfc = 500.0\nfs = 100.0\nfv = 0.05\nws = 1000.0\nencoder_mm = 0.0001\n",
        "",
        1,
    ));
    let d = simulate(JOB, &no_plant, &SimulateOptions::default(), &mut |_, _| {}).unwrap_err();
    assert_eq!(d.len(), 1);
    assert_eq!(d[0].message, "axis y moves but the profile has no `plant` for it");
    assert_eq!(&JOB[d[0].span.start..d[0].span.end], "G1 X50 Y20 F9000");
    // --reshape without a trained friction and without --friction none.
    let options = SimulateOptions { reshape: Some(PostOptions::default()), ..Default::default() };
    let mut untrained = p.clone();
    for ax in untrained.axes.iter_mut().flatten() {
        ax.friction = None;
    }
    // It is post's own refusal: simulate --reshape runs post.
    let d = simulate(JOB, &untrained, &options, &mut |_, _| {}).unwrap_err();
    assert_eq!(d[0].message, "axis X moves but the profile has no trained friction");
    // A PI drive (kd = 0) is reshaped by the exact method; the paper's method refuses it
    // rather than simulate it unshaped as if reshaped.
    let mut pi = p.clone();
    for ax in pi.axes.iter_mut().flatten() {
        ax.model.kd = 0.0;
    }
    assert!(simulate(JOB, &pi, &options, &mut |_, _| {}).is_ok());
    let paper = SimulateOptions {
        reshape: Some(PostOptions { method: gcode_reshape::reshape::Method::Paper, ..PostOptions::default() }),
        ..Default::default()
    };
    let d = simulate(JOB, &pi, &paper, &mut |_, _| {}).unwrap_err();
    assert!(
        d[0].message.starts_with("axis X cannot be reshaped: the paper's method integrates kd e'' + kp e' + ki e = u'"),
        "{}",
        d[0].message
    );
    // A program error is reported as such.
    assert!(simulate("G1 X1 Y1 F\n", &p, &SimulateOptions::default(), &mut |_, _| {}).is_err());
}

/// A scratch folder of this test.
fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-twin-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn binary(args: &[&Path]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_gcode-reshape")).args(args).output().unwrap()
}

#[test]
fn the_binary() {
    let dir = scratch("bin");
    let job = dir.join("job.nc");
    std::fs::write(&job, JOB).unwrap();
    let good = dir.join("m.toml");
    std::fs::write(&good, TEST1).unwrap();
    let csv = dir.join("log.csv");
    let sim = |m: &Path, extra: &[&Path]| {
        let mut args: Vec<&Path> = vec![Path::new("simulate"), &job, Path::new("--machine"), m];
        args.extend_from_slice(extra);
        binary(&args)
    };
    let out = sim(&good, &[Path::new("--log"), &csv]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let table = String::from_utf8(out.stdout).unwrap();
    let lib = run(JOB, &profile(TEST1), &SimulateOptions::default());
    assert_eq!(table, lib.table());
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), log::write(&lib.log, lib.pos_decimals));

    // A bad profile: FILE:LINE:COL, exit 1, the old log left as it was.
    std::fs::write(&csv, "old").unwrap();
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, TEST1.replacen("J = 0.003", "J = -0.003", 1)).unwrap();
    let out = sim(&bad, &[Path::new("--log"), &csv]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with(&format!("{}:17:1: error: `J` must be a positive number", bad.display())), "{err}");
    assert!(out.stdout.is_empty());
    assert_eq!(std::fs::read_to_string(&csv).unwrap(), "old");

    let svg = dir.join("p.svg");
    let out = sim(&good, &[Path::new("--plot"), &svg]);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let picture = std::fs::read_to_string(&svg).unwrap();
    assert!(picture.starts_with("<svg") && picture.contains("tracking error (um)"), "{picture:.200}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn butterfly_figures_of_the_paper_machines() {
    // samples/butterfly.nc at 150 mm/s and 3000 mm/s^2: on Test 1 about 400 um on x and
    // 376 um on y; Test 2 (J and B about 3.3 times larger) more than twice that.
    let src = include_str!("../samples/butterfly.nc");
    let one = run(src, &profile(TEST1), &SimulateOptions::default());
    let two = run(src, &profile(TEST2), &SimulateOptions::default());
    let max = |o: &SimulateOutput| o.axes.iter().map(|a| a.max_um).collect::<Vec<_>>();
    let (m1, m2) = (max(&one), max(&two));
    assert_eq!(m1.len(), 2);
    assert!((360.0..440.0).contains(&m1[0]) && (340.0..415.0).contains(&m1[1]), "{m1:?}");
    assert!(m2[0] > 2.0 * m1[0] && m2[1] > 2.0 * m1[1], "{m1:?} {m2:?}");
    assert!(one.axes.iter().all(|a| a.rms_um > 100.0 && a.rms_um < 250.0), "{:?}", one.axes);
}
