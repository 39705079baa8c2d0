//! Robustness of the whole pipeline on odd but valid programs: random programs from a grammar
//! of supported blocks (degenerate arcs, tiny and huge numbers and feeds, inverse time, inch,
//! incremental, helices in every plane, splines with odd weights and knots, comments, M codes),
//! and a table of hand-written nasty programs, each through `post` (`--no-reshape`, reshaped,
//! `--friction none`) with machines/paper-test1.toml. Asserted: no panic, an answer within a
//! time bound, every error span inside the source, no non-finite number in the text, and every
//! section ending exactly at its programmed end point. Cases whose programmed motion would
//! exceed `MOTION_MAX_S` are skipped (a cheap estimate from the interpreted toolpath).

use std::sync::mpsc;
use std::time::Duration;

use gcode_reshape::diag::Diagnostic;
use gcode_reshape::interp::{Feed, Item, Options};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::front_end;
use gcode_reshape::pipeline::post::{PostOptions, post};
use gcode_reshape::pipeline::simulate::{SimulateOptions, simulate};
use proptest::prelude::*;

const ROOT: &str = env!("CARGO_MANIFEST_DIR");
/// Programs whose estimated motion is longer than this are not run, s (keeps the test fast).
const MOTION_MAX_S: f64 = 1.0;
/// Feed cap of paper-test1, mm/s, and its acceleration limit, mm/s^2.
const FEED_MAX: f64 = 150.0;
const ACC_MAX: f64 = 3000.0;

fn profile() -> Profile {
    let src = std::fs::read_to_string(format!("{ROOT}/machines/paper-test1.toml")).expect("profile");
    machine::load(&src).expect("paper-test1 loads")
}

/// A cheap upper estimate of the programmed motion time, s: every move at its feed (capped), plus
/// the time to stop and start at both its ends. `None` when the program does not interpret.
fn motion_estimate_s(src: &str) -> Option<f64> {
    let (toolpath, _) = front_end(src, &Options::default());
    let mut t = 0.0;
    for item in &toolpath.items {
        let Item::Section(s) = item else { continue };
        for m in &s.moves {
            let len = m.curve.length();
            if !len.is_finite() {
                return Some(f64::INFINITY);
            }
            let at_feed = match m.feed {
                Feed::Rate { mm_s } if mm_s > 0.0 => len / mm_s.min(FEED_MAX),
                Feed::Rate { .. } => f64::INFINITY,
                Feed::InverseTime { duration_s } => duration_s.max(len / FEED_MAX),
                Feed::Rapid => len / FEED_MAX,
            };
            t += at_feed + 2.0 * (len / ACC_MAX).sqrt() + 2.0 * FEED_MAX / ACC_MAX;
        }
    }
    Some(t)
}

fn run_bounded<T: Send + 'static>(limit: Duration, f: impl FnOnce() -> T + Send + 'static) -> Option<T> {
    let (tx, rx) = mpsc::channel();
    std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    rx.recv_timeout(limit).ok()
}

fn check_spans(src: &str, diags: &[Diagnostic], what: &str) -> Result<(), String> {
    for d in diags {
        if d.span.start > d.span.end || d.span.end > src.len() {
            return Err(format!("{what}: span {:?} outside the source ({} bytes): {}", d.span, src.len(), d.message));
        }
        if d.message.contains("NaN") {
            return Err(format!("{what}: non-finite number in a diagnostic: {}", d.message));
        }
    }
    Ok(())
}

fn has_non_finite(text: &str) -> Option<&str> {
    text.lines().find(|l| {
        let l = l.to_ascii_lowercase();
        // Comments pass through as written; only the code part is checked.
        let code = l.split('(').next().unwrap_or("").split(';').next().unwrap_or("");
        code.contains("nan") || code.contains("inf")
    })
}

/// Runs `src` through every post variant; `Err` describes the first failed property.
fn check_program(src: &str, profile: &Profile, twin: bool) -> Result<(), String> {
    let Some(estimate) = motion_estimate_s(src) else { return Ok(()) };
    // Also skips a NaN estimate.
    if !matches!(estimate.partial_cmp(&MOTION_MAX_S), Some(std::cmp::Ordering::Less | std::cmp::Ordering::Equal)) {
        return Ok(());
    }
    let limit = Duration::from_secs_f64(10.0 + 2.0 * estimate);
    let variants = [
        ("--no-reshape", PostOptions { no_reshape: true, ..PostOptions::default() }),
        ("reshaped", PostOptions::default()),
        ("--friction none", PostOptions { friction_none: true, ..PostOptions::default() }),
    ];
    for (name, options) in variants {
        let (s, p) = (src.to_string(), profile.clone());
        let result = run_bounded(limit, move || {
            std::panic::catch_unwind(|| post(&s, &p, &options, &mut |_, _| {})).map_err(|e| {
                e.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default()
            })
        });
        let result = match result {
            None => return Err(format!("{name}: no answer within {limit:?}")),
            Some(Err(panic)) => return Err(format!("{name}: panicked: {panic}")),
            Some(Ok(r)) => r,
        };
        match result {
            Err(diags) => {
                check_spans(src, &diags, name)?;
                if diags.is_empty() {
                    return Err(format!("{name}: failed with no diagnostic"));
                }
            }
            Ok(out) => {
                check_spans(src, &out.warnings, name)?;
                if let Some(line) = has_non_finite(&out.text) {
                    return Err(format!("{name}: non-finite number in the output: {line}"));
                }
                let (toolpath, _) = front_end(src, &Options::default());
                let sections: Vec<_> = toolpath
                    .items
                    .iter()
                    .filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None })
                    .collect();
                let mut k = 0;
                for s in sections {
                    let Some(last) = s.moves.last() else { continue };
                    let end = last.curve.end_point();
                    let Some(sec) = out.sections.get(k) else { break };
                    k += 1;
                    for p in sec.command().iter().chain(&sec.trajectory.points) {
                        if p.iter().any(|v| !v.is_finite()) {
                            return Err(format!("{name}: non-finite sample {p:?}"));
                        }
                    }
                    let Some(c) = sec.command().last() else { continue };
                    for a in 0..3 {
                        if (c[a] - end[a]).abs() > 1e-9 * (1.0 + end[a].abs()) {
                            return Err(format!("{name}: section ends at {c:?}, programmed end {end:?}"));
                        }
                    }
                }
            }
        }
    }
    if !twin {
        return Ok(());
    }
    // The digital twin on the same program.
    let (s, p) = (src.to_string(), profile.clone());
    let result = run_bounded(limit, move || {
        std::panic::catch_unwind(|| {
            simulate(&s, &p, &SimulateOptions::default(), &mut |_, _| {})
                .map(|o| o.table())
                .map_err(|d| d.iter().map(|d| (d.span.start, d.span.end)).collect::<Vec<_>>())
        })
        .is_ok_and(|r| match r {
            Ok(table) => !table.to_ascii_lowercase().contains("nan"),
            Err(spans) => spans.iter().all(|&(a, b)| a <= b && b <= s.len()),
        })
    });
    match result {
        None => Err(format!("simulate: no answer within {limit:?}")),
        Some(false) => Err("simulate: panicked, a NaN, or a span outside the source".into()),
        Some(true) => Ok(()),
    }
}

fn num() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => (-200i32..=200).prop_map(|v| v as f64 / 20.0),
        1 => Just(0.0),
        1 => Just(1e-9),
        1 => Just(-1e-9),
        1 => Just(1e-6),
        1 => Just(1e6),
    ]
}

fn feed() -> impl Strategy<Value = f64> {
    prop_oneof![Just(0.001), Just(0.0), Just(1e9), Just(100.0), Just(600.0), Just(3000.0), Just(9000.0)]
}

fn fmt(v: f64) -> String {
    let s = format!("{v}");
    if s.contains('e') { format!("{v:.12}") } else { s }
}

fn xyz(x: Option<f64>, y: Option<f64>, z: Option<f64>) -> String {
    let mut s = String::new();
    for (l, v) in [("X", x), ("Y", y), ("Z", z)] {
        if let Some(v) = v {
            s.push_str(&format!(" {l}{}", fmt(v)));
        }
    }
    s
}

fn block() -> impl Strategy<Value = String> {
    let p = || proptest::option::of(num());
    prop_oneof![
        3 => (p(), p(), p(), proptest::option::of(feed()))
            .prop_map(|(x, y, z, f)| format!("G1{}{}", xyz(x, y, z), f.map(|f| format!(" F{}", fmt(f))).unwrap_or_default())),
        1 => (p(), p(), p()).prop_map(|(x, y, z)| format!("G0{}", xyz(x, y, z))),
        2 => (prop::bool::ANY, p(), p(), p(), num(), num(), proptest::option::of(1u32..4))
            .prop_map(|(cw, x, y, z, i, j, t)| format!(
                "G{}{} I{} J{}{}",
                if cw { 2 } else { 3 },
                xyz(x, y, z),
                fmt(i),
                fmt(j),
                t.map(|t| format!(" P{t}")).unwrap_or_default()
            )),
        1 => (prop::bool::ANY, num(), num(), p(), num())
            .prop_map(|(cw, x, y, z, r)| format!("G{}{} R{}", if cw { 2 } else { 3 }, xyz(Some(x), Some(y), z), fmt(r))),
        1 => (prop::bool::ANY, num(), num(), p())
            .prop_map(|(cw, i, k, y)| format!("G18 G{} I{} K{}{}", if cw { 2 } else { 3 }, fmt(i), fmt(k), xyz(None, y, None))),
        1 => (prop::bool::ANY, num(), num(), p())
            .prop_map(|(cw, j, k, x)| format!("G19 G{} J{} K{}{}", if cw { 2 } else { 3 }, fmt(j), fmt(k), xyz(x, None, None))),
        1 => prop_oneof![
            Just("G17".to_string()), Just("G18".to_string()), Just("G19".to_string()),
            Just("G20".to_string()), Just("G21".to_string()), Just("G90".to_string()),
            Just("G91".to_string()), Just("G94".to_string()),
            Just("(a comment)".to_string()), Just("; semicolon".to_string()),
            Just("M3 S1000".to_string()), Just("M5".to_string()), Just("M8".to_string()),
            Just("G4 P0.01".to_string()), Just("T1 M6".to_string()), Just(String::new()),
        ],
        1 => (feed(), p(), p()).prop_map(|(f, x, y)| format!("G93 G1{} F{}", xyz(x, y, None), fmt(f))),
        1 => (num(), num(), num(), num(), num(), num())
            .prop_map(|(i, j, pp, q, x, y)| format!("G17 G5 I{} J{} P{} Q{}{}", fmt(i), fmt(j), fmt(pp), fmt(q), xyz(Some(x), Some(y), None))),
        1 => (num(), num(), num(), num())
            .prop_map(|(i, j, x, y)| format!("G17 G5.1 I{} J{}{}", fmt(i), fmt(j), xyz(Some(x), Some(y), None))),
        1 => (prop::collection::vec((num(), num(), prop_oneof![Just(1.0), Just(0.01), Just(0.5)]), 3..6), 2u32..5)
            .prop_map(|(pts, l)| {
                let mut s = format!("G17 G5.2 P1 L{l}");
                for (x, y, w) in pts {
                    s.push_str(&format!("\nX{} Y{} P{}", fmt(x), fmt(y), fmt(w)));
                }
                s + "\nG5.3"
            }),
        1 => (prop::collection::vec((num(), num(), prop_oneof![Just(1.0), Just(0.01), Just(2.0)]), 3..6),
              prop::collection::vec(prop_oneof![Just(0.0), Just(1e-9), Just(0.5), Just(1.0), Just(1e6)], 8))
            .prop_map(|(pts, mut knots)| {
                // Order 3, clamped, non-decreasing knots.
                let n = pts.len();
                knots.truncate(n - 3);
                knots.sort_by(f64::total_cmp);
                let hi = knots.last().copied().unwrap_or(0.0).max(1.0);
                let mut k = vec![0.0; 3];
                k.extend(knots);
                k.extend([hi; 3]);
                let mut s = String::new();
                for (idx, (x, y, w)) in pts.iter().enumerate() {
                    let head = if idx == 0 { "G6.2 P3 " } else { "" };
                    s.push_str(&format!("{head}K{} X{} Y{} R{}\n", fmt(k[idx]), fmt(*x), fmt(*y), fmt(*w)));
                }
                for kk in &k[n..] {
                    s.push_str(&format!("K{}\n", fmt(*kk)));
                }
                s.trim_end().to_string()
            }),
    ]
}

fn program() -> impl Strategy<Value = String> {
    prop::collection::vec(block(), 1..10)
        .prop_map(|blocks| format!("G21 G90 G17 G94\nG0 X0 Y0 Z0\nF600\n{}\nM2\n", blocks.join("\n")))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn random_programs_never_panic_hang_or_go_non_finite(src in program()) {
        let profile = profile();
        if let Err(e) = check_program(&src, &profile, false) {
            prop_assert!(false, "{e}\nprogram:\n{src}");
        }
    }
}

/// Hand-written nasty programs.
const NASTY: &[&str] = &[
    // Weights 1e-9 and 1e6 side by side: the arc-length quadrature must stop at its budget.
    "G21 G90\nG0 X0 Y0\nG6.2 P3 K0 X0 Y0 R1 F600\nK0 X1 Y1 R0.000000001\nK0 X2 Y0 R1000000\nK1\nK1\nK1\nM30\n",
    "G1 X0 Y0 F100\n",
    "G0 X0 Y0\nG1 X0 Y0 F100\nG1 X0 Y0\nM2\n",
    "G0 X0 Y0\nG2 X0 Y0 I0 J0 F100\n",
    "G0 X0 Y0\nG2 X0 Y0 R0 F100\n",
    "G0 X0 Y0\nG2 X1 Y0 R0.0000001 F100\n",
    "G0 X0 Y0\nG2 X0 Y0 I1 J0 F100\n",
    "G0 X0 Y0\nG2 X0 Y0 I0.000000001 J0 F100\n",
    "G0 X0 Y0\nG2 X0 Y0 Z5 I1 J0 P3 F6000\n",
    "G0 X0 Y0\nG1 X0.000000001 F100\nG1 X0.000000002\n",
    "G0 X0 Y0\nG1 X1 F0.001\n",
    "G0 X0 Y0\nG1 X0.000001 F0.001\n",
    "G0 X0 Y0\nG1 X1 F0\n",
    "G0 X0 Y0\nG1 X1 F1000000000\n",
    "G0 X0 Y0\nG93 G1 X1 F1000000000\nG94\n",
    "G0 X0 Y0\nG93 G1 X0.000000001 F1000000000\n",
    "G0 X0 Y0\nG93 G1 X1 F0\n",
    "G0 X0 Y0\nG93 G2 X0 Y0 I1 F6000\n",
    "G20 G0 X0 Y0\nG1 X0.1 F1\nG21\nG1 X1\n",
    "G91 G0 X0 Y0\nG1 X1 F600\nG1 X-1\nG2 X0 Y0 I1\n",
    "G18 G0 X0 Z0\nG2 X0 Z0 Y1 I1 K0 F600\n",
    "G19 G0 Y0 Z0\nG3 Y0 Z0 X1 J0 K1 F600\n",
    "G0 X0 Y0\nG5 I0 J0 P0 Q0 X0 Y0 F600\n",
    "G0 X0 Y0\nG5 I0 J0 P0 Q0 X1 Y0 F600\n",
    "G0 X0 Y0\nG5.1 I0 J0 X0 Y0 F600\n",
    "G0 X0 Y0\nF600\nG5.2 P1 L3\nX0 Y0 P1\nX0 Y0 P1\nX0 Y0 P1\nG5.3\n",
    "G0 X0 Y0\nF600\nG5.2 P0.000000001 L3\nX1 Y1 P1000000\nX2 Y0 P0.000000001\nX3 Y0 P1\nG5.3\n",
    "G0 X0 Y0\nF600\nG6.2 P3 K0 X0 Y0 R1\nK0 X0 Y0 R1\nK0 X0 Y0 R1\nK1\nK1\nK1\n",
    "G0 X0 Y0\nF600\nG6.2 P3 K0 X0 Y0 R1\nK0 X1 Y1 R1\nK0 X2 Y0 R1\nK1000000 X3 Y0 R1\nK1000000\nK1000000\nK1000000\n",
    "G0 X1000000 Y0\nG1 X1000000.001 F600\n",
    "G0 X0 Y0\nG1 X0.001 F600\nG1 X0 Y0.001\nG1 X0.001 Y0.001\nG1 X0 Y0\n",
    "G0 X0 Y0\nG2 X0.000000001 Y0 R1000000 F600\n",
    "G0 X0 Y0\nG2 X2 Y0 R1 F600\nG2 X0 Y0 R-1\n",
    "G0 X0 Y0\nG4 P0\nG1 X1 F600\nG4 P0\nM0\nG1 X0\n",
    "(only a comment)\n",
    "",
    "M2\n",
    "G0 X0 Y0\nG1 X1 Y1 Z1 F600 (comment) ; another\nM5\n",
];

#[test]
fn nasty_programs_never_panic_hang_or_go_non_finite() {
    let profile = profile();
    let mut failures = Vec::new();
    for src in NASTY {
        if let Err(e) = check_program(src, &profile, true) {
            failures.push(format!("{e}\nprogram:\n{src}"));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n----\n"));
}

/// Programs whose size alone would decide whether the machine survives them (a feed of 1e-5,
/// a coordinate of 1e9, a million-turn helix): refused before planning, at once, with a
/// located error naming the bound, by `post` and `simulate` alike.
#[test]
fn oversized_jobs_are_refused_before_planning() {
    let profile = profile();
    for (src, line) in [
        ("G21 G90 G94\nG0 X0\nG1 X100 F0.00001\nM30\n", 3),
        ("G21 G90 G94\nG0 X0 Y0\nG1 X10 F600\nG1 X1000000000 F600\nM30\n", 4),
        ("G21 G90\nG0 X0 Y0\nG2 X0 Y0 I10 P999999 F9000\nM30\n", 3),
        ("G21 G90\nG0 X0 Y0\nG93 G1 X1 F0.0001\nM30\n", 3),
    ] {
        let text = src.to_string();
        let (p, s) = (profile.clone(), text.clone());
        let posted =
            run_bounded(Duration::from_secs(10), move || post(&s, &p, &PostOptions::default(), &mut |_, _| {}))
                .unwrap_or_else(|| panic!("post took over 10 s on\n{src}"));
        let (p, s) = (profile.clone(), text.clone());
        let simulated =
            run_bounded(Duration::from_secs(10), move || simulate(&s, &p, &SimulateOptions::default(), &mut |_, _| {}))
                .unwrap_or_else(|| panic!("simulate took over 10 s on\n{src}"));
        for diags in [posted.err(), simulated.err()] {
            let diags = diags.unwrap_or_else(|| panic!("accepted:\n{src}"));
            let e = diags.iter().find(|d| d.is_error()).expect("an error");
            let at = src[..e.span.start].matches('\n').count() + 1;
            assert_eq!(at, line, "{}: {src}", e.message);
            assert!(e.message.contains("beyond the profile's job_motion_max_s"), "{}", e.message);
        }
    }
}
