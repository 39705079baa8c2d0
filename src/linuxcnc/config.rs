//! The LinuxCNC 2.9 configuration of a profile: INI, HAL and the stream M-codes, filled in from
//! the templates under machines/linuxcnc/ (servo period = `period_ms`, one joint per axis with
//! its limits and following-error bounds). The joints are simulated (the command looped back)
//! or, with `Drives::Pid`, driven by LinuxCNC's `pid` with the profile's gains, and then the
//! sensor-log recipe `NAME-log.hal` comes with them (`capture.rs` reads what it records).

use std::fmt;

use crate::machine::{AxisProfile, Profile};
use crate::servo::Friction as _;
use crate::{AXES, AXIS_KEYS, AXIS_NAMES};

const INI: &str = include_str!("../../machines/linuxcnc/machine.ini.in");
const AXIS_INI: &str = include_str!("../../machines/linuxcnc/axis.ini.in");
const HAL: &str = include_str!("../../machines/linuxcnc/machine.hal.in");
const JOINT_HAL: &str = include_str!("../../machines/linuxcnc/joint.hal.in");
const DOUT_HAL: &str = include_str!("../../machines/linuxcnc/dout.hal.in");
const AOUT_HAL: &str = include_str!("../../machines/linuxcnc/aout.hal.in");
const DRIVE_SIM: &str = include_str!("../../machines/linuxcnc/drive-sim.hal.in");
const DRIVE_PID: &str = include_str!("../../machines/linuxcnc/drive-pid.hal.in");
const LOG_HAL: &str = include_str!("../../machines/linuxcnc/log.hal.in");
const M100: &str = include_str!("../../machines/linuxcnc/M100");
const M101: &str = include_str!("../../machines/linuxcnc/M101");
const STREAM_PY: &str = include_str!("../../machines/linuxcnc/gr_stream.py");

/// Motion's digital and analog outputs (`[EMCMOT] NUM_DIO`, `NUM_AIO`: LinuxCNC's default 4
/// each), M62-M65 P0-3 and M67/M68 E0-3; a stream carries each along a cut.
pub const DIGITAL_OUTPUTS: usize = 4;
pub const ANALOG_OUTPUTS: usize = 4;
/// Rows the streamer's FIFO holds ahead of the one playing (M100 refills it while it plays).
pub const STREAM_DEPTH: usize = 16384;
/// Travel written where the profile has no `travel_mm`: soft limits that never bind.
const NO_TRAVEL_MM: [f64; 2] = [-100_000.0, 100_000.0];
/// FERROR: this many servo periods of travel at the axis's top speed.
const FERROR_PERIODS: f64 = 10.0;
/// On pid drives, FERROR and MIN_FERROR also allow this many times the loop's own following
/// error at the axis's limits (`pid_lag_mm`).
const PID_LAG_MARGIN: f64 = 2.0;
const FERROR_SIM: &str = "# Ten servo periods of travel at the axis's top speed (FERROR), a tenth of it at rest.";
const FERROR_PID: &str =
    "# Ten servo periods of travel at the axis's top speed (FERROR), a tenth of it at rest (MIN_FERROR),
# each plus twice the following error of the pid loop at the axis's limits (README, LinuxCNC).";
/// Rows the sensor log's sampler holds until halsampler takes them (16 s at 1 ms).
pub const LOG_DEPTH: usize = 16384;

/// How the configuration's joints are driven.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Drives {
    /// The drive command looped back as the axis position (the play harness, a dry run).
    #[default]
    Simulated,
    /// LinuxCNC's `pid` per joint with the profile's kp, ki, kd; its output (the profile's u,
    /// V) is the drive's torque or current command, the encoder the feedback. The sensor-log
    /// recipe `NAME-log.hal` comes with it.
    Pid,
}

/// One file of a configuration: its name in the configuration's folder and its text.
#[derive(Clone, Debug, PartialEq)]
pub struct ConfigFile {
    pub name: String,
    pub text: String,
    /// A program LinuxCNC runs (the M-codes): to be written executable.
    pub executable: bool,
}

/// Why a profile has no LinuxCNC configuration.
#[derive(Clone, Debug, PartialEq)]
pub enum ConfigError {
    /// LinuxCNC's servo period is a whole number of nanoseconds.
    ServoPeriod {
        period_ms: f64,
    },
    NoAxis,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter) -> fmt::Result {
        match self {
            ConfigError::ServoPeriod { period_ms } => write!(
                f,
                "`period_ms` = {period_ms} is not a whole number of nanoseconds, which LinuxCNC's SERVO_PERIOD needs"
            ),
            ConfigError::NoAxis => {
                write!(f, "the profile has no axis: a LinuxCNC configuration needs one joint at least")
            }
        }
    }
}

/// The name the configuration's files start with: the profile's name, with anything but
/// letters, digits, `-`, `_` and `.` made `_`.
pub fn base_name(profile: &Profile) -> String {
    let name: String =
        profile.name.chars().map(|c| if c.is_ascii_alphanumeric() || "-_.".contains(c) { c } else { '_' }).collect();
    if name.is_empty() { "machine".into() } else { name }
}

/// The profile's axes as LinuxCNC's joints, in joint order: (axis index, axis).
pub fn joints(profile: &Profile) -> Vec<(usize, &AxisProfile)> {
    profile.axes.iter().enumerate().filter_map(|(a, ax)| ax.as_ref().map(|ax| (a, ax))).collect()
}

/// The following error (mm) that the axis's PID loop needs to drive its top acceleration, its
/// damping and its friction at top speed through kp alone: the torque J a / rg + B omega + T_f
/// over ka kt kp. T_f is the trained friction's, else the model machine's (`plant`), else taken
/// as large as the acceleration torque (an untrained real machine, before its first log).
pub fn pid_lag_mm(ax: &AxisProfile) -> f64 {
    let m = &ax.model;
    let omega = ax.vel_max_mm_s / m.rg;
    let accel_nm = m.J * ax.acc_max_mm_s2 / m.rg;
    let friction_nm = match (&ax.friction, &ax.plant) {
        (Some(snn), _) => snn.torque(omega).abs().max(snn.torque(-omega).abs()),
        (None, Some(plant)) => plant.stribeck.torque(omega).abs(),
        (None, None) => accel_nm,
    };
    (accel_nm + m.B * omega + friction_nm) / (m.ka * m.kt * m.kp)
}

/// The files of the configuration with simulated joints, in a fixed order: `NAME.ini`,
/// `NAME.hal`, `NAME.tbl`, `M100`, `M101`, `gr_stream.py`.
pub fn config(profile: &Profile) -> Result<Vec<ConfigFile>, ConfigError> {
    config_with(profile, Drives::Simulated)
}

/// Where the configuration homes each axis (machine mm): 0, or the end of its travel nearest
/// to 0; 0 for an axis the profile does not have. `--start home` is this position.
pub fn home(profile: &Profile) -> [f64; AXES] {
    std::array::from_fn(|a| match &profile.axes[a] {
        Some(ax) => {
            let [lo, hi] = ax.travel_mm.unwrap_or(NO_TRAVEL_MM);
            0f64.clamp(lo, hi)
        }
        None => 0.0,
    })
}

/// The files of the configuration on `drives`: those of [`config`], and with `Drives::Pid` the
/// sensor-log recipe `NAME-log.hal` last.
pub fn config_with(profile: &Profile, drives: Drives) -> Result<Vec<ConfigFile>, ConfigError> {
    let servo_ns = (profile.period_ms * 1e6).round();
    if !(servo_ns >= 1.0 && (profile.period_ms * 1e6 - servo_ns).abs() < 1e-6) {
        return Err(ConfigError::ServoPeriod { period_ms: profile.period_ms });
    }
    let axes = joints(profile);
    if axes.is_empty() {
        return Err(ConfigError::NoAxis);
    }
    let name = base_name(profile);
    let version = env!("CARGO_PKG_VERSION").to_string();
    let max = |f: fn(&AxisProfile) -> f64| axes.iter().map(|(_, ax)| f(ax)).fold(0.0, f64::max);
    let mut axis_ini = String::new();
    let mut joint_hal = String::new();
    let home = home(profile);
    for (j, &(a, ax)) in axes.iter().enumerate() {
        let [lo, hi] = ax.travel_mm.unwrap_or(NO_TRAVEL_MM);
        let ferror = FERROR_PERIODS * ax.vel_max_mm_s * profile.period_s();
        let (ferror, min_ferror, why) = match drives {
            Drives::Simulated => (ferror.to_string(), (ferror / 10.0).to_string(), FERROR_SIM),
            Drives::Pid => {
                // To the micrometre, upwards: the loop's lag is a bound, not a figure to print.
                let lag = PID_LAG_MARGIN * pid_lag_mm(ax);
                let um = |mm: f64| ((mm * 1e3).ceil() / 1e3).to_string();
                (um(ferror + lag), um(ferror / 10.0 + lag), FERROR_PID)
            }
        };
        axis_ini.push_str(&fill(
            AXIS_INI,
            &[
                ("AXIS", AXIS_NAMES[a].to_string()),
                ("JOINT", j.to_string()),
                ("VEL", ax.vel_max_mm_s.to_string()),
                ("ACC", ax.acc_max_mm_s2.to_string()),
                ("MIN", lo.to_string()),
                ("MAX", hi.to_string()),
                ("HOME", home[a].to_string()),
                ("FERROR_WHY", why.to_string()),
                ("FERROR", ferror),
                ("MIN_FERROR", min_ferror),
            ],
        ));
        let l = AXIS_KEYS[a];
        let (drive_addf, drive) = match drives {
            Drives::Simulated => (format!("addf gr-sim-{l}   servo-thread"), DRIVE_SIM.to_string()),
            Drives::Pid => (
                format!("addf gr-pid-{l}.do-pid-calcs servo-thread"),
                fill(
                    DRIVE_PID,
                    &[
                        ("KP", ax.model.kp.to_string()),
                        ("KI", ax.model.ki.to_string()),
                        ("KD", ax.model.kd.to_string()),
                    ],
                ),
            ),
        };
        joint_hal.push_str(&fill(
            JOINT_HAL,
            &[
                ("DRIVE_ADDF", drive_addf),
                ("DRIVE", drive),
                ("JOINT", j.to_string()),
                ("AXIS", AXIS_NAMES[a].to_string()),
                ("L", l.to_string()),
            ],
        ));
    }
    // Each output: what the machine sees (gr-dout-NN, gr-aout-NN) is the stream's column while
    // a stream plays, motion's pin otherwise. The streamer's pins: the joints, S, active, feed,
    // then the digital outputs, then the analog ones.
    let dout_pin = axes.len() + 3;
    let aout_pin = dout_pin + DIGITAL_OUTPUTS;
    let mut outputs_hal = String::new();
    for i in 0..DIGITAL_OUTPUTS {
        let values = [("NN", format!("{i:02}")), ("PIN", (dout_pin + i).to_string())];
        outputs_hal.push_str(&fill(DOUT_HAL, &values));
    }
    for i in 0..ANALOG_OUTPUTS {
        let values = [("NN", format!("{i:02}")), ("PIN", (aout_pin + i).to_string())];
        outputs_hal.push_str(&fill(AOUT_HAL, &values));
    }
    let aout_mux: Vec<String> = (0..ANALOG_OUTPUTS).map(|i| format!("gr-aout-mux-{i:02}")).collect();
    let letters: Vec<String> = axes.iter().map(|&(a, _)| AXIS_NAMES[a].to_string()).collect();
    let keys: Vec<&str> = axes.iter().map(|&(a, _)| AXIS_KEYS[a]).collect();
    let per_axis = |parts: &[&str]| {
        let names: Vec<String> = keys.iter().flat_map(|k| parts.iter().map(move |p| format!("gr-{p}-{k}"))).collect();
        names.join(",")
    };
    let log_name = format!("{name}-log.hal");
    let pid = drives == Drives::Pid;
    let ini = fill(
        INI,
        &[
            ("LOG_HALFILE", if pid { format!("\nHALFILE = {log_name}") } else { String::new() }),
            ("NAME", name.clone()),
            ("VERSION", version.clone()),
            ("SERVO_NS", (servo_ns as u64).to_string()),
            ("COORDS", letters.join(" ")),
            ("KINS_COORDS", letters.concat()),
            ("JOINTS", axes.len().to_string()),
            ("TRAJ_VEL", max(|ax| ax.vel_max_mm_s).to_string()),
            ("TRAJ_ACC", max(|ax| ax.acc_max_mm_s2).to_string()),
            ("NUM_DIO", DIGITAL_OUTPUTS.to_string()),
            ("NUM_AIO", ANALOG_OUTPUTS.to_string()),
            ("AXES", axis_ini),
        ],
    );
    let hal = fill(
        HAL,
        &[
            ("LOAD_DRIVES", if pid { format!("\nloadrt pid names={}", per_axis(&["pid"])) } else { String::new() }),
            ("NAME", name.clone()),
            ("VERSION", version.clone()),
            ("DEPTH", STREAM_DEPTH.to_string()),
            (
                "CFG",
                format!("{}fbb{}{}", "f".repeat(axes.len()), "b".repeat(DIGITAL_OUTPUTS), "f".repeat(ANALOG_OUTPUTS)),
            ),
            ("DOUT_MUX", ["bb2"; DIGITAL_OUTPUTS].join(",")),
            ("AOUT_MUX", aout_mux.join(",")),
            ("OUTPUTS", outputs_hal),
            ("SPEED", axes.len().to_string()),
            ("ACTIVE", (axes.len() + 1).to_string()),
            ("FEED", (axes.len() + 2).to_string()),
            ("MUX2", per_axis(if pid { &["drive", "gate"] } else { &["drive", "gate", "sim"] })),
            ("SUM2", per_axis(&["back", "fb"])),
            ("JOINTS", joint_hal),
        ],
    );
    let file = |name: String, text: &str, executable| ConfigFile { name, text: text.to_string(), executable };
    let mut files = vec![
        file(format!("{name}.ini"), &ini, false),
        file(format!("{name}.hal"), &hal, false),
        // LinuxCNC needs a tool table; the job's tools are the machinist's to enter.
        file(format!("{name}.tbl"), "T1 P1 Z0 D0 ;placeholder\n", false),
        file("M100".into(), M100, true),
        file("M101".into(), M101, true),
        file(
            "gr_stream.py".into(),
            &fill(
                STREAM_PY,
                &[
                    ("DEPTH", STREAM_DEPTH.to_string()),
                    ("NUM_DIO", DIGITAL_OUTPUTS.to_string()),
                    ("NUM_AIO", ANALOG_OUTPUTS.to_string()),
                ],
            ),
            false,
        ),
    ];
    if pid {
        files.push(file(log_name, &log_hal(&name, &version, &keys), false));
    }
    Ok(files)
}

/// The sensor-log recipe: per joint the drive command, the encoder and the pid output, in the
/// column order that `capture::sensor_log` reads.
fn log_hal(name: &str, version: &str, keys: &[&str]) -> String {
    let mut pins = String::new();
    let mut columns = vec!["the sample number (halsampler -t)".to_string()];
    for (j, k) in keys.iter().enumerate() {
        for (i, signal) in ["cmd", "pos", "u"].iter().enumerate() {
            pins.push_str(&format!("net gr-{signal}-{k} => sampler.0.pin.{}\n", 3 * j + i));
            columns.push(format!("{k}_{signal}"));
        }
    }
    fill(
        LOG_HAL,
        &[
            ("NAME", name.to_string()),
            ("VERSION", version.to_string()),
            ("DEPTH", LOG_DEPTH.to_string()),
            ("CFG", "fff".repeat(keys.len())),
            ("COLUMNS", columns.join(", ")),
            ("PINS", pins.trim_end().to_string()),
        ],
    )
}

/// `template` with each `{{KEY}}` replaced by its value.
fn fill(template: &str, values: &[(&str, String)]) -> String {
    let mut out = template.to_string();
    for (key, value) in values {
        out = out.replace(&format!("{{{{{key}}}}}"), value);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::machine;

    const PROFILE: &str = include_str!("../../machines/paper-test1.toml");

    fn files(profile: &Profile) -> Vec<ConfigFile> {
        let files = config(profile).unwrap();
        for f in &files {
            assert!(!f.text.contains("{{"), "{}: a placeholder is left: {}", f.name, f.text);
        }
        files
    }

    fn text<'a>(files: &'a [ConfigFile], name: &str) -> &'a str {
        &files.iter().find(|f| f.name == name).unwrap_or_else(|| panic!("no {name}")).text
    }

    fn check(ini_or_hal: &str, expected_lines: &[&str]) {
        for l in expected_lines {
            assert!(ini_or_hal.lines().any(|x| x.trim() == *l), "no line `{l}` in\n{ini_or_hal}");
        }
    }

    #[test]
    fn the_paper_machine() {
        let profile = machine::load(PROFILE).unwrap();
        let files = files(&profile);
        let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, ["paper-test1.ini", "paper-test1.hal", "paper-test1.tbl", "M100", "M101", "gr_stream.py"]);
        assert_eq!(files.iter().filter(|f| f.executable).count(), 2);
        let ini = text(&files, "paper-test1.ini");
        check(
            ini,
            &[
                "SERVO_PERIOD = 1000000",
                "COORDINATES = X Y Z",
                "KINEMATICS = trivkins coordinates=XYZ",
                "JOINTS = 3",
                "[AXIS_Z]",
                "[JOINT_2]",
                "MAX_ACCELERATION = 3000",
                "FERROR = 1.5",
                "MIN_FERROR = 0.15",
                "MIN_LIMIT = -100000",
                "HALFILE = paper-test1.hal",
                "NUM_DIO = 4",
                "NUM_AIO = 4",
            ],
        );
        let hal = text(&files, "paper-test1.hal");
        check(text(&files, "gr_stream.py"), &["STREAM_DEPTH = 16384"]);
        check(
            hal,
            &[
                "loadrt streamer depth=16384 cfg=ffffbbbbbbffff",
                "loadrt [EMCMOT]EMCMOT servo_period_nsec=[EMCMOT]SERVO_PERIOD num_joints=[KINS]JOINTS num_dio=[EMCMOT]NUM_DIO num_aio=[EMCMOT]NUM_AIO",
                "loadrt mux_generic config=bb2,bb2,bb2,bb2",
                "net gr-stream-speed  streamer.0.pin.3 => gr-spindle.in1",
                "net gr-stream-active streamer.0.pin.4 => gr-select.in0",
                "net gr-stream-feed   streamer.0.pin.5 => gr-feed.in1",
                "net gr-fb-z       gr-fb-z.out => joint.2.motor-pos-fb",
                "loadrt sum2 names=gr-back-x,gr-fb-x,gr-back-y,gr-fb-y,gr-back-z,gr-fb-z",
                // Each output: the stream's column while it plays, motion's pin otherwise.
                "net gr-motion-dout-00 motion.digital-out-00 => mux-gen.00.in-bit-00",
                "net gr-stream-dout-00 streamer.0.pin.6 => mux-gen.00.in-bit-01",
                "net gr-selected          => mux-gen.03.sel-bit-00",
                "net gr-dout-03        mux-gen.03.out-bit",
                "net gr-motion-aout-00 motion.analog-out-00 => gr-aout-mux-00.in0",
                "net gr-stream-aout-00 streamer.0.pin.10 => gr-aout-mux-00.in1",
                "net gr-stream-aout-03 streamer.0.pin.13 => gr-aout-mux-03.in1",
                "net gr-aout-03        gr-aout-mux-03.out",
                "addf gr-aout-mux-01 servo-thread",
                "addf mux-gen.02 servo-thread",
            ],
        );
        check(text(&files, "gr_stream.py"), &["NUM_DIO = 4", "NUM_AIO = 4"]);
        assert_eq!(files, config(&profile).unwrap(), "the same configuration every time");
    }

    #[test]
    fn any_valid_profile_two_axes_and_travel() {
        let mut profile = machine::load(PROFILE).unwrap();
        profile.name = "my mill/2".into();
        profile.period_ms = 0.25;
        profile.axes[1] = None;
        profile.axes[0].as_mut().unwrap().travel_mm = Some([10.0, 300.0]);
        let files = files(&profile);
        assert_eq!(files[0].name, "my_mill_2.ini");
        let ini = &files[0].text;
        check(ini, &["SERVO_PERIOD = 250000", "COORDINATES = X Z", "KINEMATICS = trivkins coordinates=XZ"]);
        check(ini, &["[JOINT_1]", "MIN_LIMIT = 10", "MAX_LIMIT = 300", "HOME = 10", "FERROR = 0.375"]);
        check(
            &files[1].text,
            &[
                "loadrt streamer depth=16384 cfg=fffbbbbbbffff",
                "net gr-stream-dout-00 streamer.0.pin.5 => mux-gen.00.in-bit-01",
                "net gr-motion-z   joint.1.motor-pos-cmd => gr-drive-z.in0 gr-back-z.in0",
            ],
        );
    }

    #[test]
    fn pid_drives_with_the_profiles_gains_and_the_recipe() {
        let mut profile = machine::load(PROFILE).unwrap();
        profile.axes[1] = None;
        profile.axes[2].as_mut().unwrap().model.kd = 12.5;
        let files = config_with(&profile, Drives::Pid).unwrap();
        for f in &files {
            assert!(!f.text.contains("{{"), "{}: a placeholder is left: {}", f.name, f.text);
        }
        let names: Vec<&str> = files.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names[6], "paper-test1-log.hal");
        let (ini, hal, log) = (&files[0].text, &files[1].text, &files[6].text);
        check(
            ini,
            &["HALFILE = paper-test1.hal", "HALFILE = paper-test1-log.hal", "FERROR = 2.296", "MIN_FERROR = 0.946"],
        );
        check(
            hal,
            &[
                "loadrt pid names=gr-pid-x,gr-pid-z",
                "loadrt mux2 names=gr-spindle,gr-drive-x,gr-gate-x,gr-drive-z,gr-gate-z,gr-aout-mux-00,gr-aout-mux-01,gr-aout-mux-02,gr-aout-mux-03",
                "addf gr-pid-z.do-pid-calcs servo-thread",
                "setp gr-pid-z.Dgain 12.5",
                "setp gr-pid-x.Pgain 1000",
                "net gr-pos-z      => gr-pid-z.feedback gr-gate-z.in0 gr-fb-z.in0",
                "net gr-u-x        gr-pid-x.output",
            ],
        );
        assert!(!hal.contains("gr-sim"), "{hal}");
        check(
            log,
            &[
                "loadrt sampler depth=16384 cfg=ffffff",
                "net gr-log-running halui.program.is-running => sampler.0.enable",
                "net gr-pos-x => sampler.0.pin.1",
                "net gr-u-z => sampler.0.pin.5",
            ],
        );
        // Simulated drives: no pid, no recipe, the FERROR of ten periods.
        let sim = config(&profile).unwrap();
        assert_eq!(sim.len(), 6);
        check(&sim[0].text, &["FERROR = 1.5", "MIN_FERROR = 0.15"]);
        assert!(!sim[0].text.contains("-log.hal") && !sim[1].text.contains("pid"));
    }

    #[test]
    fn refuses_what_linuxcnc_cannot_run() {
        let mut profile = machine::load(PROFILE).unwrap();
        profile.period_ms = 1.0000000001;
        let e = config(&profile).unwrap_err();
        assert!(e.to_string().contains("`period_ms` = 1.0000000001 is not a whole number of nanoseconds"), "{e}");
        profile.period_ms = 1.0;
        profile.axes = [None, None, None];
        assert_eq!(config(&profile).unwrap_err(), ConfigError::NoAxis);
    }
}
