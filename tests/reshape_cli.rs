//! Reshaping end to end, through the binary and the library: the paper's Test 3 (a profile
//! whose J is 25% high and B 25% low, trained from the true machine's own log, with and without
//! `--identify-dynamics`, on both shipped machines), inline passthrough of a reshaped program, the timing of a dense
//! program that repeats a point, and the safety checks on a real reshaped command. Figures:
//! `cargo test --release --test reshape_cli -- --nocapture`.

use std::path::{Path, PathBuf};
use std::process::Command;

use gcode_reshape::AXES;
use gcode_reshape::interp::{Dialect, Item, Options};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::front_end;
use gcode_reshape::pipeline::post::{PostOptions, PostOutput, post};
use gcode_reshape::pipeline::safety::{SafetyState, check_section};
use gcode_reshape::pipeline::simulate::{SimulateOptions, simulate};
use gcode_reshape::plan;
use gcode_reshape::servo::{DEFAULT_SUBSTEPS, run};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
const TRUE_MACHINE: &str = include_str!("../machines/paper-test1.toml");
const BUTTERFLY: &str = include_str!("../samples/butterfly.nc");

/// A short excitation (5.7 s of motion): crawls and circles from 1 to 150 mm/s both ways on x
/// and y, and straight lines that start and stop at full acceleration (for J).
const EXCITATION: &str = "G21 G90 G17\nG0 X0 Y0 Z0\n\
    G1 X0.3 F60\nG1 X0\nG1 Y0.3\nG1 Y0\n\
    G2 X0 Y0 I1 J0 F600\nG3 X0 Y0 I1 J0\n\
    G2 X0 Y0 I4 J0 F3000\nG3 X0 Y0 I4 J0\n\
    G2 X0 Y0 I10 J0 F9000\nG3 X0 Y0 I10 J0\n\
    G1 X20 Y15\nG1 X0 Y0\nG1 X25\nG1 X0\nG1 Y25\nG1 Y0\nM30\n";

/// A scratch folder of this test.
fn scratch(name: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("reshape-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn binary(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_gcode-reshape")).args(args).output().unwrap();
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8(out.stdout).unwrap()
}

fn load(src: &str) -> Profile {
    machine::load(src).unwrap_or_else(|d| panic!("{d:?}"))
}

fn post_with(src: &str, profile: &Profile, options: &PostOptions) -> PostOutput {
    post(src, profile, options, &mut |_, _| {}).unwrap_or_else(|d| panic!("{d:?}"))
}

/// The profile with J times `j`, B times `b` on every axis and no trained friction.
fn mistaken(src: &str, j: f64, b: f64) -> String {
    let mut doc: toml_edit::DocumentMut = src.parse().unwrap();
    let axes = doc["axes"].as_table_mut().unwrap();
    for (_, axis) in axes.iter_mut() {
        let axis = axis.as_table_mut().unwrap();
        axis.remove("friction");
        for (key, factor) in [("J", j), ("B", b)] {
            let v = axis[key].as_float().unwrap();
            axis[key] = toml_edit::value(v * factor);
        }
    }
    doc.to_string()
}

/// Largest tracking error per axis (um) of the TRUE machine's twin (its model and its plant's
/// friction) running each section's written command, against the planned trajectory (held at
/// its end point while the command's tail runs).
fn twin_error_um(out: &PostOutput, truth: &Profile) -> [f64; AXES] {
    let mut worst = [0.0f64; AXES];
    for s in &out.sections {
        let cmd = s.command();
        let t = &s.trajectory;
        let moved = t.moved_axes();
        for a in (0..AXES).filter(|&a| moved[a]) {
            let ax = truth.axes[a].as_ref().unwrap();
            let x: Vec<f64> = cmd.iter().map(|p| p[a]).collect();
            let r = run(&ax.model, &ax.plant.unwrap().stribeck, &x, t.period_s, DEFAULT_SUBSTEPS);
            let end = t.points[t.points.len() - 1][a];
            for (k, pos) in r.pos.iter().enumerate() {
                let desired = t.points.get(k).map_or(end, |p| p[a]);
                worst[a] = worst[a].max((desired - pos).abs() * 1e3);
            }
        }
    }
    worst
}

/// Test 3 of the paper on the machine of `truth_src`: its log, a profile with J 25% high and B
/// 25% low trained from it with and without `--identify-dynamics`, the butterfly reshaped with
/// both and run on the true machine's twin. The largest tracking errors per axis (um):
/// unshaped, reshaped with the wrong J, reshaped with the identified J.
fn test3(name: &str, truth_src: &str) -> [[f64; AXES]; 3] {
    let dir = scratch(name);
    let p = |name: &str| dir.join(name).to_string_lossy().into_owned();
    std::fs::write(p("exc.nc"), EXCITATION).unwrap();
    std::fs::write(p("true.toml"), truth_src).unwrap();
    std::fs::write(p("wrong.toml"), mistaken(truth_src, 1.25, 0.75)).unwrap();
    binary(&["simulate", &p("exc.nc"), "--machine", &p("true.toml"), "--log", &p("true.csv")]);
    binary(&["train", "--machine", &p("wrong.toml"), "--log", &p("true.csv"), "-o", &p("a.toml")]);
    let printed = binary(&[
        "train",
        "--machine",
        &p("wrong.toml"),
        "--log",
        &p("true.csv"),
        "-o",
        &p("b.toml"),
        "--identify-dynamics",
    ]);
    let truth = load(truth_src);
    let a = load(&std::fs::read_to_string(p("a.toml")).unwrap());
    let b = load(&std::fs::read_to_string(p("b.toml")).unwrap());
    for ax in 0..2 {
        let (true_j, wrong_j) = (truth.axes[ax].as_ref().unwrap().model.J, a.axes[ax].as_ref().unwrap().model.J);
        let found_j = b.axes[ax].as_ref().unwrap().model.J;
        assert!((wrong_j / true_j - 1.25).abs() < 1e-12, "without identification J stays wrong");
        assert!((found_j / true_j - 1.0).abs() < 0.01, "J {found_j} identified, true {true_j}:\n{printed}");
    }
    let unshaped =
        twin_error_um(&post_with(BUTTERFLY, &truth, &PostOptions { no_reshape: true, ..Default::default() }), &truth);
    let shaped_a = twin_error_um(&post_with(BUTTERFLY, &a, &PostOptions::default()), &truth);
    let shaped_b = twin_error_um(&post_with(BUTTERFLY, &b, &PostOptions::default()), &truth);
    eprintln!("Test 3 on {name}, butterfly, largest tracking error x / y of the true machine's twin:");
    eprintln!("  unshaped {:.1} / {:.1} um", unshaped[0], unshaped[1]);
    eprintln!("  J +25% B -25%, trained: {:.2} / {:.2} um", shaped_a[0], shaped_a[1]);
    eprintln!("  the same with --identify-dynamics: {:.3} / {:.3} um", shaped_b[0], shaped_b[1]);
    let _ = std::fs::remove_dir_all(&dir);
    [unshaped, shaped_a, shaped_b]
}

#[test]
fn test3_wrong_dynamics_trained_from_the_true_machines_log() {
    // The bars: 5 times below the unshaped error with the wrong J and B, 30 times with the
    // identified J. B needs no identification: its error is a viscous torque the SNN learns
    // with the friction (B omega and fv omega are one regressor). The error of J is not learnt:
    // its share of the tracking error, 0.25 J a / (rg ka kt kp), is 45 um at 3000 mm/s^2 on the
    // Test 1 machine but 150 um on the Test 2 machine (J 0.01), where the unshaped error is
    // 940 um: there the wrong J alone allows about 4 times, and the bar is held only with
    // `--identify-dynamics`.
    let machines =
        [("paper-test1", TRUE_MACHINE, 5.0), ("paper-test2", include_str!("../machines/paper-test2.toml"), 3.5)];
    for (name, src, wrong_bar) in machines {
        let [unshaped, wrong, identified] = test3(name, src);
        for ax in 0..2 {
            let (u, w, i) = (unshaped[ax], wrong[ax], identified[ax]);
            assert!(u > 300.0, "{name} axis {ax}: unshaped {u} um");
            assert!(wrong_bar * w <= u, "{name} axis {ax}: {u} um -> {w} um with the wrong J and B");
            assert!(30.0 * i <= u, "{name} axis {ax}: {u} um -> {i} um with the identified J");
        }
    }
}

#[test]
fn a_dense_program_that_repeats_a_point_keeps_its_timing() {
    // Three G93 blocks of one period each, the middle one standing still.
    let src = "G21 G90 G17\nG0 X0 Y0\nG93\nG1 X0.001 Y0 F60000\nG1 X0.001 Y0 F60000\nG1 X0.002 Y0 F60000\nG94\nM30\n";
    let (toolpath, diags) = front_end(src, &Options::default());
    assert!(diags.is_empty(), "{diags:?}");
    let Some(Item::Section(s)) = toolpath.items.iter().find(|i| matches!(i, Item::Section(_))) else { panic!() };
    assert_eq!(s.moves.len(), 3);
    let t = plan::plan_section(s, &load(TRUE_MACHINE).limits()).unwrap();
    let x: Vec<f64> = t.points.iter().map(|p| p[0]).collect();
    assert_eq!(x, [0.0, 0.001, 0.001, 0.002]);
    assert_eq!(t.move_end_sample, [1, 2, 3]);
    // The twin runs it block for block: one logged sample per block and the start.
    let sim = simulate(src, &load(TRUE_MACHINE), &SimulateOptions::default(), &mut |_, _| {}).unwrap();
    assert_eq!(sim.log.len(), 4);
}

#[test]
fn a_reshaped_program_keeps_inline_blocks_at_their_move_ends() {
    let dir = scratch("inline");
    let job = dir.join("job.nc").to_string_lossy().into_owned();
    std::fs::write(&job, "G21 G90 G17\nG0 X0 Y0\nG1 X5 F6000\n(mid)\nG1 Y5\n(last)\nM30\n").unwrap();
    let machine = format!("{ROOT}/machines/paper-test1.toml");
    let shaped = binary(&["post", &job, "--machine", &machine]);
    let plain = binary(&["post", &job, "--machine", &machine, "--no-reshape"]);
    let at = |text: &str, what: &str| text.lines().position(|l| l == what).unwrap();
    // The comment follows the sample where X ends, in both; the reshaped section is longer (its
    // tail) and ends on the programmed end point.
    assert_eq!(at(&shaped, "(mid)"), at(&plain, "(mid)"));
    assert!(at(&shaped, "G94") > at(&plain, "G94"));
    assert_eq!(shaped.lines().nth(at(&shaped, "G94") - 1), Some("G1 X5.0000 Y5.0000 F60000"));
    assert!(shaped.ends_with("G94\nF6000\n(last)\nM30\n"));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The first section of a program, its post output and the section itself.
fn first_section(src: &str, profile: &Profile) -> (gcode_reshape::interp::Section, PostOutput) {
    let out = post_with(src, profile, &PostOptions::default());
    let (toolpath, _) = front_end(src, &Options::default());
    let mut sections = toolpath.items.into_iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None });
    (sections.next().unwrap(), out)
}

#[test]
fn safety_of_reshaped_commands() {
    // On a slow circle friction dominates and the reshaped command runs outside the path at
    // each axis reversal (by about the friction's share of the error, 20 um on the helix at
    // 15 mm/s): a travel that holds the path with 10 um to spare does not hold the command.
    let profile = load(TRUE_MACHINE);
    let helix = include_str!("../samples/helix.nc");
    let (s, out) = first_section(helix, &profile);
    let o = &out.sections[0];
    let mut tight = profile.clone();
    tight.axes[0].as_mut().unwrap().travel_mm = Some([-7.01, 7.01]);
    let diags = check_section(&s, &o.trajectory, o.command(), &tight, &mut SafetyState::default());
    let errors: Vec<_> = diags.iter().filter(|d| d.is_error()).collect();
    assert_eq!(errors.len(), 1, "{diags:#?}");
    let e = errors[0];
    eprint!("{}", gcode_reshape::diag::render_all("helix.nc", helix, std::slice::from_ref(e)));
    assert!(
        e.message.starts_with("the reshaped command leaves the X travel [-7.01, 7.01] mm by 0.01"),
        "{}",
        e.message
    );
    assert!(helix[e.span.start..].starts_with("G3 X7 Y0"), "{}", &helix[e.span.start..e.span.end]);
    // The planned path itself keeps the travel.
    assert!(check_section(&s, &o.trajectory, &o.trajectory.points, &tight, &mut SafetyState::default()).is_empty());

    // The butterfly at 150 mm/s stays within the speeds the shipped friction was trained on; its
    // command jumps in velocity at the friction reversals, far beyond 3000 mm/s^2.
    let (s, out) = first_section(BUTTERFLY, &profile);
    let o = &out.sections[0];
    // It is a figure of the job (its summary line), not a warning.
    let mut seen = SafetyState::default();
    let warnings = check_section(&s, &o.trajectory, o.command(), &profile, &mut seen);
    assert!(warnings.is_empty(), "{warnings:#?}");
    let beyond = seen.beyond_limits(&profile);
    eprintln!("the reshaped butterfly on paper-test1 beyond the limits: {beyond:?}");
    for axis in [0, 1] {
        assert!(beyond.iter().any(|b| b.axis == axis && b.what == "acceleration" && b.peak > 10_000.0), "{beyond:?}");
    }
}

#[test]
fn post_ends_with_its_summary_line_unless_quiet() {
    let machine = format!("{ROOT}/machines/paper-test1.toml");
    let sample = format!("{ROOT}/samples/butterfly.nc");
    let stderr = |extra: &[&str]| {
        let out = Command::new(env!("CARGO_BIN_EXE_gcode-reshape"))
            .args(["post", &sample, "--machine", &machine, "-o", "-"])
            .args(extra)
            .output()
            .unwrap();
        assert!(out.status.success());
        String::from_utf8(out.stderr).unwrap()
    };
    let line = stderr(&[]);
    let last = line.lines().last().unwrap_or_default();
    assert!(
        last.starts_with(&format!(
            "{sample}: 1 section, 3127 dense blocks, 3.127 s of motion; predicted tracking error (trained model): X "
        )),
        "{line}"
    );
    assert!(stderr(&["-q"]).lines().all(|l| !l.contains("dense blocks")));
    assert!(stderr(&["--no-reshape"]).trim_end().ends_with("3103 dense blocks, 3.103 s of motion, not reshaped"));
}

#[test]
fn an_inch_program_is_written_in_mm_where_the_controller_takes_it_and_warned_of_where_not() {
    let profile = machine::load(TRUE_MACHINE).expect("profile");
    let src = "G20 G90 G17\nG0 X0 Y0 Z0\nG1 X1 F20\nG1 Y1\nG0 Z0.1\nG1 X0 Y0 Z0 F20\nM30\n";
    let coarse = |o: &PostOutput| {
        o.warnings.iter().filter(|d| d.message.contains("decimals of an inch, steps of 2.54 um")).count()
    };
    // LinuxCNC and Grbl: each dense section in mm (0.1 um steps), between a G21 and a G20
    // that comes before the program's feed is restored.
    for dialect in [Dialect::Linuxcnc, Dialect::Grbl] {
        let options = PostOptions { interp: Options { dialect, ..Default::default() }, ..Default::default() };
        let out = post(src, &profile, &options, &mut |_, _| {}).expect("posts");
        assert_eq!(coarse(&out), 0, "{:?}", out.warnings);
        assert_eq!(out.text.matches("G21\nG93\n").count(), 3, "{}", out.text);
        assert_eq!(out.text.matches("G94\nG20\nF20\n").count(), 3, "{}", out.text);
        // The first cut goes to X1 inch: 25.4000 mm as written.
        assert!(out.text.contains("\nG1 X25.4000 "), "{}", out.text);
    }
    // Fanuc and Haas controls take the units at the program's start only: the program's
    // inches throughout, 2.54 um steps, said once.
    let fanuc = PostOptions { interp: Options { dialect: Dialect::Fanuc, ..Default::default() }, ..Default::default() };
    let out = post(src, &profile, &fanuc, &mut |_, _| {}).expect("posts");
    assert_eq!(coarse(&out), 1, "{:?}", out.warnings);
    assert!(!out.text.contains("G21"), "{}", out.text);
    let plain = PostOptions { no_reshape: true, ..fanuc.clone() };
    assert_eq!(coarse(&post(src, &profile, &plain, &mut |_, _| {}).expect("posts")), 0);
    let fine = Profile { decimals: 6, ..profile.clone() };
    assert_eq!(coarse(&post(src, &fine, &fanuc, &mut |_, _| {}).expect("posts")), 0);
    // A metric program at 4 decimals writes 0.1 um steps: nothing to say, no unit change.
    let metric = src.replace("G20", "G21");
    let out = post(&metric, &profile, &fanuc, &mut |_, _| {}).expect("posts");
    assert_eq!(coarse(&out), 0);
    assert_eq!(out.text.matches("G21").count(), 1);
}

#[test]
fn a_rotary_move_on_the_modal_g0_after_a_dense_rapid_stays_a_rapid() {
    // `A90` alone moves the rotary axis in the motion mode in force, G0 in the program; the
    // dense blocks before it leave G1 in force, so it is written with its G0 (as the
    // controller's XYZ rapids that rely on the modal G0 are), not run as a G1 at the feed.
    let profile = machine::load(TRUE_MACHINE).expect("profile");
    let src = "G21 G90\nG0 X0 Y0 Z0\nG1 X1 F100\nG0 X2\nA90\nG1 X3\nM30\n";
    let out = post(src, &profile, &PostOptions::default(), &mut |_, _| {}).expect("posts");
    assert!(out.text.contains("\nG94\nF100\nG0 A90\n"), "{}", out.text);
}
