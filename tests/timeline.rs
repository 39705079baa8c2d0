//! The whole timeline (SPEC.md "The whole timeline"), measured with the digital twin in one
//! continuous run of each program (rapids, dwells and sections; the drives never reset), on
//! the hard cases of real jobs shipped as samples: an X/Y alternation, a long dwell between
//! cuts, rapids between short cuts, a plunge, a circle at 1 mm/s while Z stands and a retract.
//! The reshaper knows the friction only from each profile's trained SNN; the twin runs the
//! true plant.

use gcode_reshape::interp::{self, Rapids};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::post::{Keep, PostOptions, post_with};
use gcode_reshape::pipeline::simulate::{SimulateOptions, simulate};

#[path = "shared/corpus.rs"]
#[allow(dead_code)] // `files` is the other tests'
mod corpus;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const MACHINES: [&str; 3] = ["paper-test1", "paper-test2", "cam-3axis"];

fn profile(name: &str) -> Profile {
    machine::load(&std::fs::read_to_string(format!("{ROOT}/machines/{name}.toml")).unwrap()).unwrap()
}

fn sample(name: &str) -> String {
    std::fs::read_to_string(format!("{ROOT}/samples/{name}.nc")).unwrap()
}

/// The largest tracking error over the cuts of a continuous run, um, over every axis.
fn worst_um(src: &str, p: &Profile, reshape: bool, rapids: Rapids) -> f64 {
    let interp = interp::Options { rapids, ..interp::Options::default() };
    let options = SimulateOptions {
        reshape: reshape.then(|| PostOptions { interp: interp.clone(), ..Default::default() }),
        interp,
        ..Default::default()
    };
    let out = simulate(src, p, &options, &mut |_, _| {}).unwrap_or_else(|d| panic!("{d:?}"));
    out.axes.iter().map(|a| a.max_um).fold(0.0, f64::max)
}

#[test]
fn hard_cases_of_real_jobs_in_one_continuous_run() {
    // Bounds with some room over what is measured (README): alternate 0.71 um, dwell-between
    // 0.14 um, short-cuts 0.66 um, plunge-cut-retract 0.27 to 1.2 um (its Z retract after a
    // standstill of a minute, in the Stribeck band), standstill 0.61 to 0.99 um (3.4 to 15 um
    // before the creep into standstills), long-dwell 0.63 / 0.62 / 0.64 um (1.05 / 1.85 /
    // 0.72 um before its standstills were crept into through the sections' ends; 11.0 / 2.4 /
    // 1.8 um before the model stood where the command as written leaves it), cure-dwells 0.63 /
    // 0.62 / 0.64 um (8.3 / 14.3 / 5.4 um before the creep), inch 0.80 / 0.84 / 0.61 um (1.8 /
    // 2.0 / 1.8 um with its dense blocks in inches at 4 decimals, 2.54 um steps).
    let cases = [
        ("alternate", 1.0),
        ("dwell-between", 0.5),
        ("short-cuts", 1.0),
        ("plunge-cut-retract", 2.0),
        ("standstill", 1.0),
        ("long-dwell", 1.0),
        ("cure-dwells", 1.0),
        ("inch", 1.0),
    ];
    for machine in MACHINES {
        let p = profile(machine);
        for (name, bound) in cases {
            let src = sample(name);
            let unshaped = worst_um(&src, &p, false, Rapids::Dense);
            let reshaped = worst_um(&src, &p, true, Rapids::Dense);
            println!("{name} on {machine}: unshaped {unshaped:.3} um, reshaped {reshaped:.3} um");
            assert!(reshaped <= bound, "{name} on {machine}: {reshaped} um");
            assert!(unshaped >= 40.0 * reshaped, "{name} on {machine}: {unshaped} against {reshaped} um");
        }
    }
}

/// A standstill of minutes after a section is crept into through the section's end: the last
/// stop lands short, the tail winds the drive towards the breakaway edge as far as the
/// standstill will not, so that the axis creeps in during it whatever its own stop error. The
/// tail's winding is allowed 30% of the standstill from a drive at rest; the landings leave
/// it wound towards their approach and cost far less (held here to 5%).
#[test]
fn long_standstills_cost_little_motion_time() {
    let p = profile("paper-test1");
    let motion_s = |src: &str, no_reshape: bool| {
        let options = PostOptions { no_reshape, ..Default::default() };
        post_with(src, &p, &options, Keep::Nothing, &mut |_, _| {}).unwrap().summary.motion_s
    };
    // Dwells of 60 and 30 s (long-dwell), 120 and 120 s (cure-dwells): measured 7.36 -> 8.20 s
    // and 7.36 -> 6.97 s of motion (the pinned tail of a long standstill is shorter than the
    // plain one), against 6.06 s as planned.
    for (name, standing_s) in [("long-dwell", 90.0), ("cure-dwells", 240.0)] {
        let src = sample(name);
        let (planned, reshaped) = (motion_s(&src, true), motion_s(&src, false));
        println!("{name}: {planned:.3} s planned, {reshaped:.3} s reshaped");
        assert!(reshaped <= planned + 1.0 + 0.05 * standing_s, "{name}: {planned} -> {reshaped} s");
    }
}

#[test]
fn dense_rapids_start_every_cut_where_the_rapid_left_it() {
    // The rapids between short cuts, each the controller's or a dense section of ours.
    let src = sample("short-cuts");
    for machine in MACHINES {
        let p = profile(machine);
        let dense = worst_um(&src, &p, true, Rapids::Dense);
        let controller = worst_um(&src, &p, true, Rapids::Controller);
        println!("short-cuts on {machine}: dense rapids {dense:.3} um, the controller's {controller:.3} um");
        assert!(dense * 10.0 < controller, "{machine}: {dense} against {controller} um");
    }
}

#[test]
fn controller_rapids_stop_and_settle_before_the_cut() {
    let p = profile("paper-test1");
    let src = sample("short-cuts");
    let interp = interp::Options { rapids: Rapids::Controller, ..interp::Options::default() };
    let out = post_with(
        &src,
        &p,
        &PostOptions { interp: interp.clone(), ..Default::default() },
        Keep::Nothing,
        &mut |_, _| {},
    )
    .unwrap();
    let lines: Vec<&str> = out.text.lines().collect();
    // Every G0 is written as the program wrote it, and a dwell follows it at once.
    let rapids: Vec<usize> = (0..lines.len()).filter(|&i| lines[i].starts_with("G0 ")).collect();
    assert_eq!(rapids.len(), 7, "{}", out.text);
    for &i in &rapids {
        assert!(lines[i + 1].starts_with("G4 P"), "{}: {}", lines[i], lines[i + 1]);
    }
    // The first rapid's start is not known: a stop alone. The others wait for the model to stand.
    assert_eq!(out.dwells.len(), 7);
    assert_eq!(out.dwells[0], 0.0);
    assert!(out.dwells[1..].iter().all(|&s| s > 0.0 && s <= 2.0), "{:?}", out.dwells);
    // --no-reshape writes the same sections with no settling dwell, the stops alone.
    let plain = PostOptions { no_reshape: true, interp, ..Default::default() };
    let out = post_with(&src, &p, &plain, Keep::Nothing, &mut |_, _| {}).unwrap();
    assert!(out.dwells.iter().all(|&s| s == 0.0), "{:?}", out.dwells);
}

#[test]
fn a_cut_after_the_controllers_rapid_catches_up_smoothly() {
    // The settling dwell after the controller's G0 Z2 reaches its bound with the axis 10 um
    // short and still creeping. Asked to be on the path from the first period, the exact method
    // (its repair, one step ahead) wrote a command alternating by 0.24 mm a period (236 mm/s,
    // 448,000 mm/s^2 on a 150 mm/s, 3000 mm/s^2 axis); the catch-up brings the axis onto the
    // path over 50 ms instead.
    let p = profile("paper-test1");
    let src = "G21 G90\nG0 X0 Y0 Z10\nG0 Z2\nG1 Z-1 F100\nG0 Z10\nM2\n";
    for rapids in [Rapids::Controller, Rapids::Dense] {
        let options = PostOptions { interp: interp::Options { rapids, ..Default::default() }, ..Default::default() };
        let out = post_with(src, &p, &options, Keep::Sections, &mut |_, _| {}).unwrap();
        let z = p.axes[2].as_ref().unwrap();
        for s in &out.sections {
            let c: Vec<f64> = s.command().iter().map(|q| q[2]).collect();
            let dt = p.period_s();
            let v = c.windows(2).map(|w| ((w[1] - w[0]) / dt).abs()).fold(0.0, f64::max);
            let a = c.windows(3).map(|w| ((w[2] - 2.0 * w[1] + w[0]) / (dt * dt)).abs()).fold(0.0, f64::max);
            println!("{rapids:?}: Z command up to {v:.1} mm/s, {a:.0} mm/s^2");
            assert!(v <= z.vel_max_mm_s, "{rapids:?}: {v} mm/s");
            assert!(a <= 10.0 * z.acc_max_mm_s2, "{rapids:?}: {a} mm/s^2");
        }
    }
}

#[test]
fn no_command_swings_with_the_alternating_mode() {
    // tball's Z on the Test 2 machine (its sampling zero outside the unit circle): a stop's
    // landing and the repair, one step ahead from a state they did not expect, wrote Z
    // swinging between 2.5 and 6.8 mm a period (second differences of 8.7 mm, 2,000,000
    // mm/s^2 in the summary). Such a command is now dropped for the one without the landing or
    // the repair: the largest second difference left is 0.04 mm on Z.
    let Some(dir) = corpus::corpus() else { return };
    let src = std::fs::read_to_string(dir.join("cncjs/examples/gcode/tball/tball.gcode")).unwrap();
    let p = profile("paper-test2");
    let out = post_with(&src, &p, &PostOptions::default(), Keep::Sections, &mut |_, _| {}).unwrap();
    let swing = out
        .sections
        .iter()
        .flat_map(|s| s.command().windows(3).map(|w| (w[2][2] - 2.0 * w[1][2] + w[0][2]).abs()))
        .fold(0.0, f64::max);
    println!("tball on paper-test2: Z's largest second difference {swing:.4} mm");
    assert!(swing < 0.2, "{swing} mm");
}

#[test]
fn drives_without_kd_or_without_ki_are_reshaped() {
    // machines/paper-test1-pi.toml: the Test 1 machine with kd = 0, a PI drive barely damped
    // (it rings at 20 Hz unshaped); and the same machine with ki = 0, a PD drive. Measured
    // (README): the butterfly 0.63 um on PI against 581 um unshaped, 0.23 um on PD against 361.
    let src = std::fs::read_to_string(format!("{ROOT}/samples/butterfly.nc")).unwrap();
    let pi = profile("paper-test1-pi");
    assert!(pi.axes.iter().flatten().all(|a| a.model.kd == 0.0));
    let text = std::fs::read_to_string(format!("{ROOT}/machines/paper-test1.toml")).unwrap();
    let pd = machine::load(&text.replace("ki = 1000.0", "ki = 0.0")).unwrap();
    for (name, p, bound) in [("PI", &pi, 1.0), ("PD", &pd, 0.5)] {
        let unshaped = worst_um(&src, p, false, Rapids::Dense);
        let reshaped = worst_um(&src, p, true, Rapids::Dense);
        println!("butterfly on the {name} drive: unshaped {unshaped:.3} um, reshaped {reshaped:.3} um");
        assert!(reshaped <= bound, "{name}: {reshaped} um");
        assert!(unshaped >= 300.0 * reshaped, "{name}: {unshaped} against {reshaped} um");
    }
    // A plunge, a slow cut and a retract on the PI drive: far below unshaped, not yet within
    // a micron (its stops and take-offs in the twin's friction, which the model only learned).
    let src = sample("plunge-cut-retract");
    let (unshaped, reshaped) = (worst_um(&src, &pi, false, Rapids::Dense), worst_um(&src, &pi, true, Rapids::Dense));
    println!("plunge-cut-retract on the PI drive: unshaped {unshaped:.3} um, reshaped {reshaped:.3} um");
    assert!(reshaped * 10.0 <= unshaped, "{reshaped} against {unshaped} um");
}

#[test]
fn the_report_runs_the_same_continuous_twin_as_simulate() {
    // post --report's figures (the command as computed) against simulate --reshape (the
    // command as written, 4 decimals): the same continuous run through rapids and dwells,
    // the error counted over the cuts, in one frame through offset changes (offset-change).
    // Measured: short-cuts z 0.515 against 0.521 um.
    let p = profile("paper-test1");
    for name in ["short-cuts", "dwell-between", "plunge-cut-retract", "offset-change"] {
        let src = sample(name);
        let out = post_with(&src, &p, &PostOptions::default(), Keep::Report, &mut |_, _| {}).unwrap();
        let report = out.report(&p);
        let options = SimulateOptions { reshape: Some(PostOptions::default()), ..Default::default() };
        let sim = simulate(&src, &p, &options, &mut |_, _| {}).unwrap();
        for a in &report.axes {
            let after = a.after.as_ref().unwrap().max_um;
            let i = gcode_reshape::AXIS_KEYS.iter().position(|k| *k == a.axis).unwrap();
            let s = sim.axes.iter().find(|e| e.axis == i).unwrap().max_um;
            println!("{name} {}: report {after:.3} um, simulate {s:.3} um", a.axis);
            assert!((after - s).abs() <= 0.05 + 0.1 * s, "{name} {}: {after} against {s}", a.axis);
        }
    }
}

#[test]
fn a_chain_of_standstills_on_a_slow_loop_stays_pinned() {
    // g17-g98-g81.ngc: X and Y stand 12.7 s through the Z sections of each hole, and a stop
    // difference between the model and the machine grows from hole to hole unless each
    // standstill is crept into (README "Standstills between sections"). On the slow loop
    // (kp / ki = 2 s) the tail's winding from a drive at rest was estimated at 7.5 s, over
    // the 30% of the standstill it was once held to: left unpinned, 80.9 um; now 0.75 um for
    // 150.7 -> 163.1 s of motion.
    let Some(dir) = corpus::corpus() else { return };
    let src = std::fs::read_to_string(dir.join("linuxcnc/tests/interp/g81/g17/g98/g17-g98-g81.ngc")).unwrap();
    let p = profile("slow-loop");
    let reshaped = worst_um(&src, &p, true, Rapids::Dense);
    println!("g17-g98-g81 on slow-loop: {reshaped:.3} um");
    assert!(reshaped <= 1.0, "{reshaped} um");
}
