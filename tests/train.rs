//! Friction training on logs of the digital twin's axis loop: the SNN against the true Stribeck
//! curve and against a single BPNN, `--identify-dynamics`, and bad logs through the binary.

use std::path::PathBuf;
use std::process::Command;

use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::train::{AxisReport, TrainOptions, train};
use gcode_reshape::servo::log::{self, SensorLog};
use gcode_reshape::servo::{Friction, Stribeck};
use gcode_reshape::snn::synth;

const TRUTH: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };

fn profile_src(name: &str) -> String {
    std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/machines/").to_string() + name).unwrap()
}

/// A 20 s excitation log of the profile's x axis model with the paper's friction and a 0.1 um
/// encoder: axes x and y, or x alone.
fn twin_log(profile: &Profile, axes: usize) -> SensorLog {
    let model = profile.axes[0].as_ref().unwrap().model;
    let mut log = synth::excitation_log(20.0, &model, &TRUTH, 1e-4, 150.0, 3000.0);
    log.axes.truncate(axes);
    log
}

/// (RMS over the trained range, max within 10 % of the range around 0) of `f` against the truth.
fn errors(f: impl Fn(f64) -> f64, r: &AxisReport) -> (f64, f64) {
    let [lo, hi] = r.omega_range;
    let n = 6000;
    let mut sum = 0.0;
    for i in 0..=n {
        let o = lo + (hi - lo) * i as f64 / n as f64;
        sum += (f(o) - TRUTH.torque(o)).powi(2);
    }
    let near = 0.1 * (hi - lo) / 2.0;
    let max = (0..=n)
        .map(|i| -near + 2.0 * near * i as f64 / n as f64)
        .filter(|&o| o != 0.0)
        .map(|o| (f(o) - TRUTH.torque(o)).abs())
        .fold(0.0, f64::max);
    ((sum / (n + 1) as f64).sqrt(), max)
}

#[test]
fn snn_learns_the_stribeck_curve_and_beats_a_single_bpnn() {
    let src = profile_src("paper-test1.toml");
    let profile = machine::load(&src).unwrap();
    let options = TrainOptions { compare: true, ..TrainOptions::default() };
    let out = train(&src, &profile, &twin_log(&profile, 2), &options).unwrap();
    assert_eq!(out.axes.len(), 2);
    for r in &out.axes {
        let (rms, near) = errors(|o| r.snn.torque(o), r);
        let single = r.single.as_ref().unwrap();
        let (_, single_near) = errors(|o| single.eval(o), r);
        // Bar: 1 % of fc + fs = 6 Nm; measured about 0.1 Nm.
        assert!(rms < 0.01 * 600.0 / 5.0, "axis {}: RMS {rms} Nm against the truth", r.axis);
        assert!(near * 5.0 < single_near, "axis {}: near zero SNN {near} Nm, single BPNN {single_near} Nm", r.axis);
        assert!(r.omega_range[0] < -29000.0 && r.omega_range[1] > 29000.0, "{:?}", r.omega_range);
        assert!((r.snn.breakaway(1.0) - 600.0).abs() < 3.0 && (r.snn.breakaway(-1.0) - 600.0).abs() < 3.0);
        assert!(r.selection.used() > r.samples_total / 2);
    }
}

#[test]
fn identify_dynamics_finds_j_from_a_wrong_profile() {
    let src = profile_src("paper-test1.toml");
    let truth = machine::load(&src).unwrap();
    let log = twin_log(&truth, 1);
    // J 25 % high and B 25 % low on every axis (the paper's Test 3).
    let wrong = src.replace("J = 0.003", "J = 0.00375").replace("B = 0.006", "B = 0.0045");
    let profile = machine::load(&wrong).unwrap();
    let options = TrainOptions { identify_dynamics: true, ..TrainOptions::default() };
    let out = train(&wrong, &profile, &log, &options).unwrap();
    for r in &out.axes {
        let d = r.dynamics.as_ref().unwrap();
        assert!((d.J_new / 0.003 - 1.0).abs() < 0.02, "axis {}: J {}", r.axis, d.J_new);
        // B cannot be told from the viscous friction (both multiply omega): the sum is found,
        // B is kept, and the SNN absorbs the difference.
        assert_eq!(d.B, 0.0045);
        assert!((d.found.viscous[0] - 0.056).abs() < 0.056 * 0.02, "{:?}", d.found);
        // So what reshaping uses, (J xddot + B xdot)/rg + T_f^, matches the machine.
        let o = 10000.0;
        let used = 0.0045 * o + r.snn.torque(o);
        let true_total = 0.006 * o + TRUTH.torque(o);
        assert!((used - true_total).abs() < 6.0, "axis {}: {used} against {true_total}", r.axis);
    }
    let trained = machine::load(&out.text).unwrap();
    let j = trained.axes[0].as_ref().unwrap().model.J;
    assert!((j / 0.003 - 1.0).abs() < 0.02, "written J {j}");
}

#[test]
fn profile_text_is_kept_and_friction_replaced() {
    // The shipped profile without its friction tables (the state before any training).
    let mut doc: toml_edit::DocumentMut = profile_src("paper-test2.toml").parse().unwrap();
    for a in ["x", "y", "z"] {
        doc["axes"][a].as_table_mut().unwrap().remove("friction");
    }
    let src = doc.to_string();
    let profile = machine::load(&src).unwrap();
    let out = train(&src, &profile, &twin_log(&profile, 2), &TrainOptions::default()).unwrap();
    // Every line of the original is still there, in order.
    let mut new_lines = out.text.lines();
    for line in src.lines() {
        assert!(new_lines.any(|l| l == line), "lost line {line:?}");
    }
    let trained = machine::load(&out.text).unwrap();
    assert!(trained.axes[0].as_ref().unwrap().friction.is_some());
    assert!(trained.axes[2].as_ref().unwrap().friction.is_none(), "z is not in the log");
    // Training again replaces the tables instead of adding more.
    let again = train(&out.text, &trained, &twin_log(&trained, 2), &TrainOptions::default()).unwrap();
    assert_eq!(again.text.matches("[axes.x.friction]").count(), 1);
    assert_eq!(again.text.lines().count(), out.text.lines().count());
}

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_gcode-reshape"))
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("gcode-reshape-train-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn bad_logs_are_rejected_with_their_line_and_nothing_written() {
    let src = profile_src("paper-test1.toml");
    let profile = machine::load(&src).unwrap();
    let mut good = synth::excitation_log(2.0, &profile.axes[0].as_ref().unwrap().model, &TRUTH, 1e-4, 150.0, 3000.0);
    good.axes.truncate(1);
    let text = log::write(&good, 4);
    let lines: Vec<&str> = text.lines().collect();
    let with_line = |k: usize, new: &str| {
        let mut l = lines.clone();
        l[k] = new;
        l.join("\n") + "\n"
    };
    let row5: Vec<&str> = lines[5].split(',').collect();
    let cases = [
        ("nan", with_line(5, &format!("{},{},abc,{}", row5[0], row5[1], row5[3])), ":6:"),
        ("short", with_line(5, &format!("{},{},{}", row5[0], row5[1], row5[2])), ":6:"),
        ("jump", with_line(5, &format!("9.000,{},{},{}", row5[1], row5[2], row5[3])), ":6:"),
        ("missing", text.replacen("x_u", "y_u", 1), ":1:"),
        ("unknown axis", text.replace("x_", "z_"), ""),
    ];
    let dir = scratch("bad");
    let machine = dir.join("m.toml");
    for (what, log_text, at) in cases {
        let log_path = dir.join("log.csv");
        std::fs::write(&log_path, &log_text).unwrap();
        let unknown = what == "unknown axis";
        let prof = if unknown {
            src.replace("[axes.z]", "[axes.q]").split("[axes.q]").next().unwrap().to_string()
        } else {
            src.clone()
        };
        std::fs::write(&machine, &prof).unwrap();
        let out_path = dir.join("new.toml");
        let _ = std::fs::remove_file(&out_path);
        let run = bin()
            .args(["train", "--machine"])
            .arg(&machine)
            .arg("--log")
            .arg(&log_path)
            .arg("-o")
            .arg(&out_path)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&run.stderr);
        assert_eq!(run.status.code(), Some(1), "{what}: {stderr}");
        let expected = format!("log.csv{}", if at.is_empty() { ":1:" } else { at });
        assert!(stderr.contains(&expected), "{what}: expected {expected} in {stderr}");
        assert!(!out_path.exists(), "{what}: an output was written");
        assert_eq!(std::fs::read_to_string(&machine).unwrap(), prof, "{what}: the profile changed");
    }
}

#[test]
fn train_command_writes_profile_and_plot() {
    let src = profile_src("paper-test1.toml");
    let profile = machine::load(&src).unwrap();
    let dir = scratch("ok");
    let machine = dir.join("m.toml");
    std::fs::write(&machine, &src).unwrap();
    let log_path = dir.join("log.csv");
    std::fs::write(&log_path, log::write(&twin_log(&profile, 2), 4)).unwrap();
    let plot = dir.join("f.svg");
    let run = bin()
        .args(["train", "--machine"])
        .arg(&machine)
        .arg("--log")
        .arg(&log_path)
        .arg("--plot")
        .arg(&plot)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    assert!(run.status.success(), "{}", String::from_utf8_lossy(&run.stderr));
    assert!(stdout.contains("axis x:") && stdout.contains("SNN fit RMS"), "{stdout}");
    let svg = std::fs::read_to_string(&plot).unwrap();
    assert!(svg.contains("<svg") && svg.contains("omega (rad/s)") && svg.contains("single BPNN"));
    let trained = machine::load(&std::fs::read_to_string(&machine).unwrap()).unwrap();
    assert!(trained.axes[1].as_ref().unwrap().friction.is_some());
}
