//! LinuxCNC plays a job sample for sample (SPEC.md "LinuxCNC", issue #13). Where LinuxCNC 2.9
//! is installed (CI installs it; with `CI=true` its absence fails the test),
//! `tests/linuxcnc/play` runs shipped samples through the job and configuration that
//! `gcode-reshape linuxcnc` and `linuxcnc-config` write, and the capture must hold each
//! computed command sample for sample, to its written digits, flagged `feed` 1 exactly there;
//! the profile's twin (`servo::run` with its plant) driven by the capture must be within
//! 0.1 um of the twin driven by the computed command. About real time: a few seconds per
//! second of motion, so the samples here are the short ones.

use std::path::{Path, PathBuf};
use std::process::Command;

use gcode_reshape::emit;
use gcode_reshape::interp::OutputMode;
use gcode_reshape::linuxcnc::{Job, post_job};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::post::{PostOptions, PostOutput};
use gcode_reshape::servo::{self, DEFAULT_SUBSTEPS};
use gcode_reshape::{AXES, AXIS_NAMES};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

#[path = "linuxcnc/present.rs"]
mod present;

/// One row of a capture, as written.
struct Row {
    pos: [String; AXES],
    feed: bool,
    /// The signals of `GR_PLAY_PINS`, in its order, as halsampler printed them.
    extra: Vec<String>,
}

fn play(sample: &str, machine: &str, name: &str) -> Option<Vec<Row>> {
    play_with(sample, machine, name, None, &[]).map(|(rows, _)| rows)
}

/// `play`, with `GR_PLAY_EVENT` when given and the HAL signals `pins` (`NAME:b` or `NAME:f`)
/// recorded after SPEC.md's columns: the rows and play's stderr.
fn play_with(
    sample: &str,
    machine: &str,
    name: &str,
    event: Option<&str>,
    pins: &[&str],
) -> Option<(Vec<Row>, String)> {
    if !present::linuxcnc_here() {
        return None;
    }
    let csv = std::env::temp_dir().join(format!("gr-linuxcnc-{}-{name}.csv", std::process::id()));
    let out = Command::new(Path::new(ROOT).join("tests/linuxcnc/play"))
        .args([sample, "--machine", machine, "-o"])
        .arg(&csv)
        .env("GCODE_RESHAPE", env!("CARGO_BIN_EXE_gcode-reshape"))
        .env("GR_PLAY_EVENT", event.unwrap_or(""))
        .env("GR_PLAY_PINS", pins.join(" "))
        .current_dir(ROOT)
        .output()
        .expect("tests/linuxcnc/play runs");
    assert!(out.status.success(), "play {sample} failed:\n{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&csv).expect("the capture is written");
    let _ = std::fs::remove_file(&csv);
    let mut lines = text.lines();
    let header: String = std::iter::once("t,x,y,z,feed")
        .chain(pins.iter().map(|p| p.split(':').next().unwrap()))
        .collect::<Vec<_>>()
        .join(",");
    assert_eq!(lines.next(), Some(header.as_str()));
    let rows: Vec<Row> = lines
        .enumerate()
        .map(|(k, l)| {
            let f: Vec<&str> = l.split(',').collect();
            assert_eq!(f.len(), 5 + pins.len(), "row {k}: {l}");
            assert_eq!(f[0], format!("{:.6}", k as f64 * 1e-3), "row {k}: one row per servo period");
            let extra = f[5..].iter().map(|v| v.to_string()).collect();
            Row { pos: [f[1].into(), f[2].into(), f[3].into()], feed: f[4] == "1", extra }
        })
        .collect();
    Some((rows, String::from_utf8_lossy(&out.stderr).into_owned()))
}

/// How the streams' commands are written: in mm (a G20 program's dense sections are too).
const MM: OutputMode = OutputMode { inch: false, dense_mm: false, incremental: false, inverse_time: false, feed: None };

/// The job as the harness wrote it (`--start home --pauses hold`: the machine stands where
/// homing left it, and a tool change leaves it there), computed here again.
fn computed(sample: &Path, profile: &Profile) -> (PostOutput, Job) {
    let src = std::fs::read_to_string(sample).unwrap();
    let [x, y, z] = gcode_reshape::linuxcnc::home(profile);
    let options = PostOptions {
        interp: gcode_reshape::interp::Options {
            dialect: profile.dialect,
            start: Some(gcode_reshape::geometry::Vec3::new(x, y, z)),
            pauses_hold: true,
            ..Default::default()
        },
        ..Default::default()
    };
    post_job(&src, profile, &options, "job.ngc", &mut |_, _| {}).unwrap()
}

/// The runs of consecutive `feed` rows: (first row, length).
fn feed_runs(rows: &[Row]) -> Vec<(usize, usize)> {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for (k, r) in rows.iter().enumerate() {
        match runs.last_mut() {
            Some((start, len)) if r.feed && *start + *len == k => *len += 1,
            _ if r.feed => runs.push((k, 1)),
            _ => {}
        }
    }
    runs
}

fn check(sample: &str, machine: &str, name: &str) {
    let Some(rows) = play(sample, machine, name) else { return };
    let root = PathBuf::from(ROOT);
    let profile = machine::load(&std::fs::read_to_string(root.join(machine)).unwrap()).unwrap();
    let (out, job) = computed(&root.join(sample), &profile);
    // Each stream's computed command as written (in mm: a G20 program's dense sections are
    // written in mm too), in program order:
    // a cut is the next run of feed rows; a rapid, the next stretch of rows that holds it.
    let dense: Vec<_> = out.sections.iter().filter(|s| emit::writes_dense(s.command())).collect();
    let streams: Vec<(bool, Vec<[f64; AXES]>)> = dense
        .iter()
        .map(|s| s.command())
        .zip(&job.streams)
        .map(|(c, s)| (s.feed, c.iter().map(|p| p.map(|x| emit::written_mm(x, &MM, profile.decimals))).collect()))
        .collect();
    assert_eq!(streams.len(), job.streams.len());
    let written = |p: &[f64; AXES]| -> [String; AXES] { p.map(|x| format!("{:.6}", x + 0.0)) }; // -0 is written 0
    let holds = |k: usize, cmd: &[[f64; AXES]]| {
        k + cmd.len() <= rows.len() && cmd.iter().enumerate().all(|(i, p)| rows[k + i].pos == written(p))
    };
    let runs = feed_runs(&rows);
    let mut cuts = runs.iter();
    let mut placed: Vec<(usize, &[[f64; AXES]])> = Vec::new();
    let mut cursor = 0;
    for (i, (feed, cmd)) in streams.iter().enumerate() {
        let start = if *feed {
            let &(start, len) = cuts.next().unwrap_or_else(|| panic!("{sample}: no feed rows for stream {}", i + 1));
            assert_eq!(len, cmd.len(), "{sample}: stream {} plays its {} samples as feed", i + 1, cmd.len());
            assert!(start >= cursor);
            start
        } else {
            (cursor..rows.len())
                .find(|&k| holds(k, cmd))
                .unwrap_or_else(|| panic!("{sample}: rapid stream {} not in the capture", i + 1))
        };
        for (k, p) in cmd.iter().enumerate() {
            assert_eq!(rows[start + k].pos, written(p), "{sample}: stream {}, sample {k}", i + 1);
            assert_eq!(rows[start + k].feed, *feed, "{sample}: stream {}, sample {k}: feed", i + 1);
        }
        cursor = start + cmd.len();
        placed.push((start, cmd));
    }
    assert!(cuts.next().is_none(), "{sample}: feed rows outside the streamed cuts");
    // The twin: driven by the capture, and by the capture with each cut replaced by its
    // computed command.
    let period_s = profile.period_s();
    for a in 0..AXES {
        let Some(ax) = &profile.axes[a] else { continue };
        let Some(plant) = &ax.plant else { continue };
        let captured: Vec<f64> = rows.iter().map(|r| r.pos[a].parse().unwrap()).collect();
        let mut exact = captured.clone();
        for &(start, cmd) in &placed {
            for (k, p) in cmd.iter().enumerate() {
                exact[start + k] = p[a];
            }
        }
        let run = |cmd: &[f64]| servo::run(&ax.model, &plant.stribeck, cmd, period_s, DEFAULT_SUBSTEPS).pos;
        let (by_capture, by_command) = (run(&captured), run(&exact));
        let worst = by_capture.iter().zip(&by_command).map(|(c, e)| (c - e).abs()).fold(0.0, f64::max);
        assert!(worst < 1e-4, "{sample}: axis {}: the twins differ by {:.3} um", AXIS_NAMES[a], worst * 1e3);
        // What the outside check judges: the machine driven by the capture, from rest where the
        // capture starts, against the planned path over every cut, the first included.
        let mut path = 0.0f64;
        for (&(start, _), (s, (feed, _))) in placed.iter().zip(dense.iter().zip(&streams)) {
            if !*feed {
                continue;
            }
            let planned = &s.trajectory.points;
            let end = planned[planned.len() - 1][a];
            for k in 0..s.command().len() {
                let want = planned.get(k).map_or(end, |p| p[a]);
                path = path.max((by_capture[start + k] - want).abs());
            }
        }
        println!("{sample}: axis {}: the twin on the capture within {:.3} um of the path", AXIS_NAMES[a], path * 1e3);
        assert!(path < 1e-3, "{sample}: axis {}: {:.3} um off the path over the cuts", AXIS_NAMES[a], path * 1e3);
    }
}

#[test]
fn butterfly_on_paper_test1() {
    check("samples/butterfly.nc", "machines/paper-test1.toml", "butterfly-1");
}

#[test]
fn butterfly_on_paper_test2() {
    check("samples/butterfly.nc", "machines/paper-test2.toml", "butterfly-2");
}

#[test]
fn corners_on_paper_test1() {
    check("samples/corners.nc", "machines/paper-test1.toml", "corners");
}

#[test]
fn an_inch_program_on_paper_test1() {
    check("samples/inch.nc", "machines/paper-test1.toml", "inch");
}

#[test]
fn helix_on_paper_test1() {
    check("samples/helix.nc", "machines/paper-test1.toml", "helix");
}

#[test]
fn an_abort_stops_the_stream_at_once_and_hands_the_drives_back() {
    let (sample, machine) = ("samples/butterfly.nc", "machines/paper-test1.toml");
    let Some((rows, said)) = play_with(sample, machine, "abort", Some("abort:0.5"), &[]) else { return };
    let root = PathBuf::from(ROOT);
    let profile = machine::load(&std::fs::read_to_string(root.join(machine)).unwrap()).unwrap();
    let (out, job) = computed(&root.join(sample), &profile);
    // The cut: the first stream of a feed move (the rapid from home comes before it).
    let dense = out.sections.iter().filter(|s| emit::writes_dense(s.command()));
    let cut = dense.zip(&job.streams).find(|(_, s)| s.feed).map(|(o, _)| o).expect("the butterfly is a cut");
    let cmd: Vec<[String; AXES]> = cut
        .command()
        .iter()
        .map(|p| p.map(|x| format!("{:.6}", emit::written_mm(x, &MM, profile.decimals) + 0.0)))
        .collect();
    let runs = feed_runs(&rows);
    assert_eq!(runs.len(), 1, "{said}");
    let (start, len) = runs[0];
    // Up to the abort the command as computed; from then on the drives hold where they were
    // (an instantaneous stop) until the MDI move `G91 G1 X1 F600` after machine on takes them
    // on from there at 10 um per period: no jump back to where motion stood.
    let moved = (start + 1..start + len).filter(|&k| rows[k].pos != rows[k - 1].pos).max().unwrap();
    let played = moved - start + 1;
    assert!(played > 300 && played < cmd.len() - 1000, "stopped after {played} of {} samples", cmd.len());
    for k in 0..played {
        assert_eq!(rows[start + k].pos, cmd[k], "sample {k}");
    }
    let mm = |r: &Row| r.pos.clone().map(|p| p.parse::<f64>().unwrap());
    let steps =
        rows[moved..].windows(2).map(|w| (0..AXES).map(|a| (mm(&w[1])[a] - mm(&w[0])[a]).abs()).fold(0.0, f64::max));
    let step = steps.fold(0.0, f64::max);
    assert!(step < 0.0101, "a step of {step} mm after the stop");
    let (stop, last) = (mm(&rows[moved]), mm(rows.last().unwrap()));
    assert!((last[0] - stop[0] - 1.0).abs() < 1e-6 && last[1] == stop[1], "{stop:?} -> {last:?}");
    assert!(said.contains("M100: stopped by signal"), "{said}");
    assert!(said.contains("\"mdi_moved_mm\": [1.0, 0.0, 0.0]"), "LinuxCNC drives the joints again: {said}");
}

/// A CAM program's start: a tool change, then the first rapid; later a program stop (M0, which
/// the harness resumes as an operator would). The configuration's M6 does not move the
/// machine, so with `--pauses hold` (the harness's default) the state before them holds and the
/// rapid after them is a stream too: the cuts are on the path (0.15 um here; with the
/// controller's own G0 after an unknown state the first cut was 39.5 um off).
#[test]
fn a_tool_change_in_place_keeps_the_machine_state() {
    let src = "G21 G90 G17 G94\nT1 M6\nS8000 M3\nG0 X10 Y5 Z2\nG1 Z-1 F300\nG1 X30 Y10 F1500\nG0 Z2\n\
               M0 (check the part)\nG0 X10 Y20\nG1 Z-1 F300\nG1 X30\nG0 Z5\nM5\nM30\n";
    let path = std::env::temp_dir().join(format!("gr-linuxcnc-{}-m6.nc", std::process::id()));
    std::fs::write(&path, src).unwrap();
    check(path.to_str().unwrap(), "machines/paper-test1.toml", "m6");
    let _ = std::fs::remove_file(&path);
}

/// Plays the program `src` on Test 1 recording `pins`: the capture, play's stderr, the profile
/// and the job as computed.
fn play_program(src: &str, name: &str, pins: &[&str]) -> Option<(Vec<Row>, String, Profile, PostOutput, Job)> {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("linuxcnc-{name}-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let sample = dir.join(format!("{name}.nc"));
    std::fs::write(&sample, src).unwrap();
    let machine = "machines/paper-test1.toml";
    let played = play_with(sample.to_str().unwrap(), machine, name, None, pins);
    let profile = machine::load(&std::fs::read_to_string(Path::new(ROOT).join(machine)).unwrap()).unwrap();
    let (out, job) = computed(&sample, &profile);
    let _ = std::fs::remove_dir_all(&dir);
    played.map(|(rows, said)| (rows, said, profile, out, job))
}

/// The plain program's dense blocks before the line `what` in the first section that has it:
/// the instant d of an output line there (the emitter writes it after the dense blocks of its
/// instant).
fn blocks_before(plain: &str, what: &str) -> usize {
    let body = plain
        .split("G93\n")
        .skip(1)
        .map(|s| s.split("G94\n").next().unwrap())
        .find(|b| b.lines().any(|l| l == what))
        .unwrap_or_else(|| panic!("no {what} in a section"));
    let at = body.lines().position(|l| l == what).unwrap();
    body.lines().take(at).filter(|l| l.starts_with("G1 ")).count()
}

/// The rows from `from` on where column `c` of the extra signals changes.
fn changes(rows: &[Row], c: usize, from: usize) -> Vec<usize> {
    (from.max(1)..rows.len()).filter(|&k| rows[k].extra[c] != rows[k - 1].extra[c]).collect()
}

#[test]
fn outputs_and_s_along_a_cut_change_at_their_samples() {
    // A laser or plasma cut: the power (M68 E0) and a gate queued (M62 P2) before it; along it a
    // synchronised gate (M62 P0), an immediate output (M64/M65 P1), a synchronised analog
    // value (M67 E0) and a new S at one instant; M63 P0 after it, taken by the dense rapid.
    let src = "G21 G90 G17\nG0 X0 Y0 Z0\nM3 S1000\nM68 E0 Q1.5\nM62 P2\nG1 X1 F6000\nM62 P0\nM64 P1\nG1 X2\n\
               M67 E0 Q2.5\nM65 P1\nS2000\nG1 X3 Y1\nM63 P0\nG0 X0 Y0\nM30\n";
    let pins = ["gr-dout-00:b", "gr-dout-01:b", "gr-dout-02:b", "gr-aout-00:f", "gr-spindle-speed:f"];
    let Some((rows, said, profile, out, job)) = play_program(src, "outputs", &pins) else { return };
    assert_eq!(job.streams.len(), 2, "the cut and the dense rapid back");
    // The cut is the capture's one run of feed rows (its samples as computed); the rapid, the
    // next stretch of rows that holds its command.
    let runs = feed_runs(&rows);
    assert_eq!(runs.len(), 1, "{said}");
    let (cut, len) = runs[0];
    let cmd = |n: usize| -> Vec<[String; AXES]> {
        out.sections[n]
            .command()
            .iter()
            .map(|p| p.map(|x| format!("{:.6}", emit::written_mm(x, &MM, profile.decimals) + 0.0)))
            .collect()
    };
    assert_eq!(len, cmd(0).len());
    let rapid_cmd = cmd(1);
    let rapid = (cut + len..rows.len())
        .find(|&k| {
            k + rapid_cmd.len() <= rows.len() && rapid_cmd.iter().enumerate().all(|(i, p)| rows[k + i].pos == *p)
        })
        .expect("the rapid's stream is in the capture");
    let (on, later) = (blocks_before(&out.text, "M62 P0"), blocks_before(&out.text, "M67 E0 Q2.5"));
    assert_eq!(blocks_before(&out.text, "M64 P1"), on);
    assert_eq!(blocks_before(&out.text, "M65 P1"), later);
    assert!(on > 10 && later > on + 10, "{on} {later}");
    // Before the stream the values set before the section (the queued M62 P2 not yet taken).
    let before: Vec<&str> = rows[cut - 1].extra.iter().map(String::as_str).collect();
    assert_eq!(before, ["0", "0", "0", "1.500000", "1000.000000"]);
    // From the stream's start on, each change at its row: M62/M63/M67 at the row after their
    // instant (the next dense block's first step; the queued ones: row 1), M64/M65 and S at it;
    // nothing at the hand-overs. The spindle stops at M30, after the rapid's hand-over.
    assert_eq!(changes(&rows, 0, cut), [cut + on + 1, rapid + 1], "gr-dout-00");
    assert_eq!(changes(&rows, 1, cut), [cut + on, cut + later], "gr-dout-01");
    assert_eq!(changes(&rows, 2, cut), [cut + 1], "gr-dout-02");
    assert_eq!(changes(&rows, 3, cut), [cut + later + 1], "gr-aout-00");
    let speed = changes(&rows, 4, cut);
    assert_eq!(speed[0], cut + later, "S along the cut at its sample: {speed:?}");
    assert!(speed[1..].iter().all(|&k| k > rapid + rapid_cmd.len()) && speed.len() <= 2, "{speed:?}");
    let at = |k: usize| rows[k].extra.iter().map(String::as_str).collect::<Vec<_>>();
    assert_eq!(at(cut + later + 1), ["1", "0", "1", "2.500000", "2000.000000"]);
    assert_eq!(at(rapid + rapid_cmd.len()), ["0", "0", "1", "2.500000", "2000.000000"]);
}

#[test]
fn a_closed_contour_leaves_no_output_queued_after_it() {
    // The gate queued before a closed contour is the stream's: LinuxCNC's catch-up G0 has zero
    // length there and would keep it queued for the next motion (the dense rapid's catch-up,
    // which showed it at that rapid's hand-back: the gate on again after the cut).
    let src = "G21 G90 G17\nG0 X0 Y0 Z0\nG0 X1 Y1\nM62 P0\nG1 X3 F6000\nG1 Y3\nM63 P0\nG1 X1\nG1 Y1\n\
               G4 P0.1\nG0 X0 Y0\nM30\n";
    let Some((rows, said, _, out, job)) = play_program(src, "closed", &["gr-dout-00:b"]) else { return };
    // Stream 1 is the rapid from home to X1 Y1 (the harness's `--start home`), stream 2 the cut.
    assert!(job.program.contains("\n(M62 P0: stream 2)\nG93\nM100 P2 "), "{}", job.program);
    let runs = feed_runs(&rows);
    assert_eq!(runs.len(), 1, "{said}");
    let (cut, len) = runs[0];
    assert_eq!(len, out.sections[1].command().len());
    let off = blocks_before(&out.text, "M63 P0");
    assert_eq!(
        changes(&rows, 0, 0),
        [cut + 1, cut + off + 1],
        "gr-dout-00 on with the cut, off at M63, then never again"
    );
}
