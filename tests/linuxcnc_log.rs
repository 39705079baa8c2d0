//! The sensor log recorded on LinuxCNC (issue #13, item 4). Where LinuxCNC 2.9 is installed
//! (with `CI=true` its absence fails the test), `tests/linuxcnc/record` runs
//! samples/excitation.nc on the configuration of `linuxcnc-config --drives pid` (LinuxCNC's
//! `pid` with the profile's gains) whose machine is a model axis per joint made of HAL
//! components (`plant_hal`: inertia, damping, viscous and Coulomb friction), records it with
//! the recipe NAME-log.hal and halsampler, and `train --log-format halsampler` learns from
//! that capture. The capture must hold the loop's real following error, and the trained
//! friction and the identified J must be the HAL plant's. Then a short program's job, reshaped
//! with the trained profile and not, plays on the same plant: reshaping must cut its tracking
//! error. About four minutes: LinuxCNC runs the excitation's 239 s in real time.

use std::path::Path;
use std::process::Command;

use gcode_reshape::linuxcnc::{capture, post_job};
use gcode_reshape::machine::{self, AxisProfile, Profile};
use gcode_reshape::pipeline::post::PostOptions;
use gcode_reshape::servo::Friction;
use gcode_reshape::servo::log::SensorLog;
use gcode_reshape::{AXES, AXIS_KEYS};

#[path = "linuxcnc/present.rs"]
mod present;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const MACHINE: &str = "machines/paper-test1.toml";

/// The HAL plant's Coulomb friction is fc sat(omega / omega0): linear below omega0 so that the
/// plant's explicit step (one per servo period) stays stable through zero speed; omega0 makes
/// the friction's own step T fc / (J omega0) 1 / 1.2 of a period.
fn omega0(ax: &AxisProfile, period_s: f64) -> f64 {
    1.2 * coulomb(ax) * period_s / ax.model.J
}

fn coulomb(ax: &AxisProfile) -> f64 {
    ax.plant.as_ref().expect("the test machine has a plant").stribeck.fc
}

fn viscous(ax: &AxisProfile) -> f64 {
    ax.plant.as_ref().expect("the test machine has a plant").stribeck.fv
}

/// The HAL plant's friction torque, Nm, at motor speed omega (rad/s), beyond the profile's B.
fn plant_friction(ax: &AxisProfile, period_s: f64, omega: f64) -> f64 {
    coulomb(ax) * (omega / omega0(ax, period_s)).clamp(-1.0, 1.0) + viscous(ax) * omega
}

/// A model axis per joint, in HAL: J v' = rg ka kt u - (B + fv) v - rg fc sat(v / (rg omega0)),
/// x' = v (v in mm/s), each step explicit in u and v, then x from the new v. Reads the pid
/// output gr-u-L, writes the encoder gr-pos-L; its functions stand first in the servo thread.
fn plant_hal(profile: &Profile) -> String {
    let axes: Vec<(&str, &AxisProfile)> =
        (0..AXES).filter_map(|a| profile.axes[a].as_ref().map(|ax| (AXIS_KEYS[a], ax))).collect();
    let names = |parts: &[&str]| {
        let n: Vec<String> =
            axes.iter().flat_map(|(k, _)| parts.iter().map(move |p| format!("plant-{p}-{k}"))).collect();
        n.join(",")
    };
    let mut hal = format!(
        "loadrt scale names={}\nloadrt limit1 names={}\nloadrt integ names={}\n",
        names(&["u", "v", "c"]),
        names(&["sat"]),
        names(&["vel", "pos"])
    );
    let mut position = 1;
    for (k, ax) in &axes {
        let m = &ax.model;
        let v0 = m.rg * omega0(ax, profile.period_s());
        for f in ["sat", "c", "v", "u", "vel", "pos"] {
            hal.push_str(&format!("addf plant-{f}-{k} servo-thread {position}\n"));
            position += 1;
        }
        hal.push_str(&format!(
            "setp plant-sat-{k}.min {}\nsetp plant-sat-{k}.max {v0}\n\
             setp plant-c-{k}.gain {}\nsetp plant-c-{k}.offset 0\n\
             setp plant-v-{k}.gain {}\nsetp plant-u-{k}.gain {}\n\
             net gr-u-{k} => plant-u-{k}.in\n\
             net plant-a-{k} plant-u-{k}.out => plant-vel-{k}.in\n\
             net plant-v-{k} plant-vel-{k}.out => plant-sat-{k}.in plant-v-{k}.in plant-pos-{k}.in\n\
             net plant-slip-{k} plant-sat-{k}.out => plant-c-{k}.in\n\
             net plant-coulomb-{k} plant-c-{k}.out => plant-v-{k}.offset\n\
             net plant-rest-{k} plant-v-{k}.out => plant-u-{k}.offset\n\
             net gr-pos-{k} plant-pos-{k}.out\n",
            -v0,
            -m.rg * coulomb(ax) / (m.J * v0),
            -(m.B + viscous(ax)) / m.J,
            m.rg * m.ka * m.kt / m.J,
        ));
    }
    hal
}

/// Runs `tests/linuxcnc/record` (with `extra` after its arguments) and reads its capture.
fn record(program: &Path, machine: &Path, plant: &Path, capture_path: &Path, extra: &[&str]) -> SensorLog {
    let root = Path::new(ROOT);
    let out = Command::new(root.join("tests/linuxcnc/record"))
        .arg(program)
        .arg("--machine")
        .arg(machine)
        .arg("--plant")
        .arg(plant)
        .arg("-o")
        .arg(capture_path)
        .args(extra)
        .env("GCODE_RESHAPE", env!("CARGO_BIN_EXE_gcode-reshape"))
        .current_dir(root)
        .output()
        .expect("tests/linuxcnc/record runs");
    assert!(out.status.success(), "record failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(capture_path).unwrap();
    let profile = machine::load(&std::fs::read_to_string(machine).unwrap()).unwrap();
    capture::sensor_log(&text, &profile).expect("the capture reads as a sensor log")
}

/// A cut from the homed machine's rest at X0 Y0: lines and an arc at 100 mm/s.
const CUT: &str = "G21 G90 G17\nG0 X0 Y0\nG1 X20 Y10 F6000\nG1 X0 Y20\nG2 X0 Y0 I0 J-10\nM2\n";

/// The largest |position - planned| per logged axis over the played section, the planned
/// trajectory `lag` periods late (the section starts at the capture's last row before the
/// command moves; the planned trajectory holds its end after it).
fn tracking_error_mm(log: &SensorLog, planned: &[[f64; AXES]], lag: usize) -> Vec<f64> {
    let first = &log.axes[0];
    let moving = (0..first.cmd.len()).find(|&k| log.axes.iter().any(|a| a.cmd[k] != a.cmd[0])).expect("it moves");
    let k0 = moving - 1 + lag;
    log.axes
        .iter()
        .map(|a| {
            let i = AXIS_KEYS.iter().position(|k| *k == a.name).unwrap();
            (k0..a.pos.len())
                .map(|k| (a.pos[k] - planned[(k - k0).min(planned.len() - 1)][i]).abs())
                .fold(0.0, f64::max)
        })
        .collect()
}

#[test]
fn excitation_recorded_on_linuxcnc_trains_the_hal_plants_friction() {
    if !present::linuxcnc_here() {
        return;
    }
    let root = Path::new(ROOT);
    let profile = machine::load(&std::fs::read_to_string(root.join(MACHINE)).unwrap()).unwrap();
    let period_s = profile.period_s();
    let tmp = std::env::temp_dir().join(format!("gr-linuxcnc-log-{}", std::process::id()));
    std::fs::create_dir_all(&tmp).unwrap();
    let (plant, capture_path, trained) = (tmp.join("plant.hal"), tmp.join("capture.txt"), tmp.join("trained.toml"));
    std::fs::write(&plant, plant_hal(&profile)).unwrap();
    let log = record(&root.join("samples/excitation.nc"), &root.join(MACHINE), &plant, &capture_path, &[]);
    assert!(log.len() as f64 * period_s > 230.0, "{} rows", log.len());
    for a in &log.axes {
        let lag = a.cmd.iter().zip(&a.pos).map(|(c, p)| (c - p).abs()).fold(0.0, f64::max);
        eprintln!("axis {}: {} rows, following error up to {:.1} um", a.name, a.cmd.len(), lag * 1e3);
        assert!(lag > 0.2 && lag < 1.0, "axis {}: following error up to {:.1} um", a.name, lag * 1e3);
    }

    let out = Command::new(env!("CARGO_BIN_EXE_gcode-reshape"))
        .args(["train", "--machine", MACHINE, "--log-format", "halsampler", "--identify-dynamics", "--log"])
        .arg(&capture_path)
        .arg("-o")
        .arg(&trained)
        .current_dir(root)
        .output()
        .unwrap();
    assert!(out.status.success(), "train failed:\n{}", String::from_utf8_lossy(&out.stderr));
    eprintln!("{}", String::from_utf8_lossy(&out.stdout));
    let trained_path = trained;
    let trained = machine::load(&std::fs::read_to_string(&trained_path).unwrap()).unwrap();
    for (a, (ax, new)) in profile.axes.iter().zip(&trained.axes).enumerate() {
        let (Some(ax), Some(new)) = (ax, new) else { continue };
        let snn = new.friction.as_ref().expect("trained");
        let j_err = new.model.J / ax.model.J - 1.0;
        eprintln!("axis {}: J {} -> {} ({:+.2}%)", AXIS_KEYS[a], ax.model.J, new.model.J, 100.0 * j_err);
        assert!(j_err.abs() < 0.02, "axis {}: J {}", AXIS_KEYS[a], new.model.J);
        for omega in [-25000.0, -15000.0, -5000.0, -1000.0, 1000.0, 5000.0, 15000.0, 25000.0] {
            let (got, want) = (snn.torque(omega), plant_friction(ax, period_s, omega));
            let err = got / want - 1.0;
            eprintln!("  omega {omega:>7}: T_f {got:9.2} Nm, plant {want:9.2} Nm ({:+.2}%)", 100.0 * err);
            assert!(err.abs() < 0.01, "axis {}: T_f({omega}) = {got} Nm, the plant's {want}", AXIS_KEYS[a]);
        }
    }

    // The trained profile's job of a short cut on the same plant, reshaped and not.
    let cut = tmp.join("cut.nc");
    std::fs::write(&cut, CUT).unwrap();
    let options = PostOptions { no_reshape: true, ..Default::default() };
    let (out, _) = post_job(CUT, &trained, &options, "job.ngc", &mut |_, _| {}).unwrap();
    let planned = out.sections[0].command();
    let runs = [("reshaped", &[][..]), ("unshaped", &["--no-reshape"][..])];
    let errors: Vec<[Vec<f64>; 2]> = runs
        .iter()
        .map(|(name, post)| {
            let extra: Vec<&str> = ["--job"].iter().chain(post.iter()).copied().collect();
            let log = record(&cut, &trained_path, &plant, &tmp.join(format!("{name}.txt")), &extra);
            let e = [tracking_error_mm(&log, planned, 0), tracking_error_mm(&log, planned, 1)];
            eprintln!(
                "{name}: tracking error x / y {:.1} / {:.1} um; against the planned trajectory one period late \
                 {:.1} / {:.1} um",
                e[0][0] * 1e3,
                e[0][1] * 1e3,
                e[1][0] * 1e3,
                e[1][1] * 1e3
            );
            e
        })
        .collect();
    let _ = std::fs::remove_dir_all(&tmp);
    for a in 0..2 {
        // The profile's loop is continuous, LinuxCNC's is sampled (its command held one period,
        // the derivative a backward difference): the reshaped command arrives about one period
        // late, and what is left of the error is mostly that lag.
        assert!(errors[0][0][a] < 0.5 * errors[1][0][a], "{errors:?}");
        assert!(errors[0][1][a] < 0.06 && errors[0][1][a] < 0.25 * errors[1][1][a], "{errors:?}");
    }
}
