//! The jerk-limited planner (a profile's `jerk_max_mm_s3`) against its contract: on the
//! samples, per-axis velocity, acceleration (second differences / T^2) and jerk (third
//! differences / T^3) within 1% of their limits, the run from rest to rest, every sample on the
//! exact curve; on lines, arcs, a helix, the butterfly NURBS and a blended dense G1 raster;
//! and the cycle time against the jerk-limited time-optimal where it is known in closed form.

#[path = "planner/butterfly.rs"]
#[allow(dead_code)] // only its limits: the curve is read from samples/butterfly.nc here
mod butterfly;
#[path = "planner/common.rs"]
mod common;

use common::{distance_to_polyline, point, polyline, project, raster, section, v};
use gcode_reshape::AXES;
use gcode_reshape::diag::Span;
use gcode_reshape::geometry::{Arc, Curve, Line, Plane, Vec3};
use gcode_reshape::interp::{Feed, Item, Move, Options, Section};
use gcode_reshape::machine;
use gcode_reshape::pipeline::front_end;
use gcode_reshape::plan::{Limits, Trajectory, plan, plan_section};

const ROOT: &str = env!("CARGO_MANIFEST_DIR");

fn mv(curve: Curve, mm_s: f64) -> Move {
    Move { curve, feed: Feed::Rate { mm_s }, line: 1, span: Span::default() }
}

fn line(p0: Vec3, p1: Vec3) -> Curve {
    Curve::Line(Line { p0, p1 })
}

/// A shipped profile's limits with every axis's jerk limit set to `jerk`.
fn profile_limits(name: &str, jerk: Option<f64>) -> Limits {
    let src = std::fs::read_to_string(format!("{ROOT}/machines/{name}.toml")).unwrap();
    let mut l = machine::load(&src).unwrap().limits();
    l.jerk_max_mm_s3 = [jerk; AXES];
    l
}

fn seconds(t: &Trajectory) -> f64 {
    (t.points.len() - 1) as f64 * t.period_s
}

/// Largest ratios to the limits over the samples, padded at rest with three copies of the
/// first and last sample: (axis velocity, axis acceleration, axis jerk, path speed / feed).
#[allow(clippy::needless_range_loop)] // axis-indexed, as the limits are
fn ratios(t: &Trajectory, l: &Limits, feed: f64) -> [f64; 4] {
    let dt = t.period_s;
    let n = t.points.len();
    let p = |q: usize| &t.points[q.saturating_sub(3).min(n - 1)];
    let mut r = [0.0f64; 4];
    for q in 3..n + 6 {
        let (x0, x1, x2, x3) = (p(q), p(q - 1), p(q - 2), p(q - 3));
        r[3] = r[3].max((v(x0) - v(x1)).norm() / dt / feed.min(l.feed_max_mm_s));
        for a in 0..AXES {
            r[0] = r[0].max((x0[a] - x1[a]).abs() / dt / l.vel_max_mm_s[a]);
            r[1] = r[1].max((x0[a] - 2.0 * x1[a] + x2[a]).abs() / (dt * dt) / l.acc_max_mm_s2[a]);
            if let Some(j) = l.jerk_max_mm_s3[a] {
                r[2] = r[2].max((x0[a] - 3.0 * x1[a] + 3.0 * x2[a] - x3[a]).abs() / (dt * dt * dt) / j);
            }
        }
    }
    r
}

/// Plans `moves` from `start`, then checks the limits within 1%, the ends and determinism.
fn plan_checked(start: Vec3, moves: &[Move], l: &Limits, feed: f64) -> Trajectory {
    let t = plan(start, moves, l).unwrap();
    let r = ratios(&t, l, feed);
    assert!(r.iter().all(|&r| r <= 1.01), "ratios (vel, acc, jerk, speed) {r:?}");
    assert_eq!(v(&t.points[0]), start);
    assert_eq!(v(t.points.last().unwrap()), moves.last().unwrap().curve.end_point());
    assert!(t.move_end_sample.windows(2).all(|w| w[0] <= w[1]));
    // The last move ends with three samples at rest (two added: see `sample_limited`).
    let n = t.points.len();
    assert_eq!(*t.move_end_sample.last().unwrap(), n - 3);
    assert!(t.points[n - 3..].iter().all(|p| p == &t.points[n - 1]));
    assert_eq!(plan(start, moves, l).unwrap(), t, "deterministic");
    t
}

fn assert_on_curve(t: &Trajectory, curve: &Curve, window: f64) {
    let mut u = curve.domain().0;
    for p in &t.points {
        let (u1, d) = project(curve, v(p), u, window);
        assert!(d <= 1e-7, "sample {p:?} is {d} mm off the curve");
        u = u1;
    }
}

/// The jerk-limited time-optimal rest-to-rest time of a line of length `len` along one axis
/// with speed `v`, acceleration `a` and jerk `j` limits, when `v` is reached (`a` too when
/// a^2 / j <= v, else the acceleration peaks at sqrt(v j)).
fn s_curve_time(len: f64, v: f64, a: f64, j: f64) -> f64 {
    let a = a.min((v * j).sqrt());
    assert!(len >= v * (v / a + a / j));
    len / v + v / a + a / j
}

#[test]
fn a_long_line_is_the_time_optimal_s_curve() {
    for (jerk, dir) in [
        (1e5, Vec3::new(1.0, 0.0, 0.0)),
        (1e6, Vec3::new(1.0, 0.0, 0.0)),
        (1e4, Vec3::new(1.0, 0.0, 0.0)),
        (1e5, Vec3::new(0.6, 0.8, 0.0)),
    ] {
        let mut l = butterfly::paper_limits(0.0);
        l.jerk_max_mm_s3 = [Some(jerk); AXES];
        let s = polyline(&[Vec3::zeros(), dir * 100.0], 150.0);
        let t = plan_checked(s.start, &s.moves, &l, 150.0);
        for p in &t.points {
            assert!(distance_to_polyline(v(p), &[Vec3::zeros(), dir * 100.0]) < 1e-12);
        }
        let time = seconds(&t);
        let plain = seconds(&plan(s.start, &s.moves, &butterfly::paper_limits(0.0)).unwrap());
        // Along the diagonal, y's limits bind: path acceleration 3000 / 0.8, path jerk J / 0.8.
        let best = s_curve_time(100.0, 150.0, 3000.0 / dir.x.max(dir.y), jerk / dir.x.max(dir.y));
        eprintln!(
            "100 mm line, jerk {jerk:e}, direction {dir:?}: {time:.4} s, without jerk {plain:.4} s, S-curve {best:.4} s"
        );
        assert!(time >= plain);
        assert!((time / best - 1.0).abs() < 0.01, "{time} vs the optimum {best}");
    }
}

#[test]
fn short_lines_and_exact_stops_keep_the_jerk_limit() {
    let mut l = butterfly::paper_limits(0.0);
    l.jerk_max_mm_s3 = [Some(1e5); AXES];
    // Too short to reach the feed or the acceleration, then corners that stop exactly.
    let pts = [
        Vec3::zeros(),
        Vec3::new(1.0, 0.0, 0.0),
        Vec3::new(1.0, 10.0, 0.0),
        Vec3::new(-5.0, 2.0, 1.0),
        Vec3::new(-5.0, 2.0, 1.01),
    ];
    let s = polyline(&pts, 150.0);
    let t = plan_checked(s.start, &s.moves, &l, 150.0);
    for (j, c) in pts[1..].iter().enumerate() {
        assert!((v(&t.points[t.move_end_sample[j]]) - c).norm() < 1e-6, "move {j} ends at rest at its corner");
    }
    for p in &t.points {
        assert!(distance_to_polyline(v(p), &pts) < 1e-9);
    }
    // The rest-to-rest optimum of the first 1 mm (four jerk phases of (L / 2J)^(1/3)) is 68 ms.
    let first = t.move_end_sample[0] as f64 * 1e-3;
    eprintln!("1 mm from rest to rest: {first:.3} s, optimum {:.3} s", 4.0 * (1.0f64 / 2e5).cbrt());
    assert!(first < 1.25 * 4.0 * (1.0f64 / 2e5).cbrt(), "{first}");
}

#[test]
fn feed_changes_keep_each_moves_feed() {
    let mut l = butterfly::paper_limits(0.0);
    l.jerk_max_mm_s3 = [Some(2e5); AXES];
    let x = |x: f64| Vec3::new(x, 0.0, 0.0);
    let s = section(vec![
        mv(line(x(0.0), x(20.0)), 150.0),
        mv(line(x(20.0), x(30.0)), 40.0),
        mv(line(x(30.0), x(50.0)), 120.0),
    ]);
    let t = plan_checked(s.start, &s.moves, &l, 150.0);
    // Periods inside the slow move (from the first sample after its start to the last before
    // its end) keep its feed.
    let (k0, k1) = (t.move_end_sample[0], t.move_end_sample[1]);
    for k in k0 + 1..k1 {
        let speed = (v(&t.points[k]) - v(&t.points[k - 1])).norm() / 1e-3;
        assert!(speed <= 40.0 * 1.01, "sample {k}: {speed} mm/s in the F40 move");
    }
}

#[test]
fn arcs_and_a_helix_keep_the_jerk_limit() {
    for jerk in [1e5, 1e6] {
        let mut l = butterfly::paper_limits(0.0);
        l.jerk_max_mm_s3 = [Some(jerk); AXES];
        let helix = Curve::Arc(Arc {
            plane: Plane::XY,
            center: [10.0, 0.0],
            r0: 5.0,
            r1: 5.0,
            theta0: 0.0,
            sweep: -4.0 * std::f64::consts::PI,
            start: Vec3::new(15.0, 0.0, 0.0),
            end: Vec3::new(15.0, 0.0, -2.0),
        });
        let t = plan_checked(helix.start_point(), &[mv(helix.clone(), 100.0)], &l, 100.0);
        assert_on_curve(&t, &helix, 0.01);
        let plain = seconds(&plan(helix.start_point(), &[mv(helix, 100.0)], &butterfly::paper_limits(0.0)).unwrap());
        eprintln!("helix, jerk {jerk:e}: {:.3} s, without jerk {plain:.3} s", seconds(&t));
        // A small arc tangent to a line, in another plane: no stop at the join.
        let r = 0.5;
        let arc = Curve::Arc(Arc {
            plane: Plane::ZX,
            center: [0.0, 0.0],
            r0: r,
            r1: r,
            theta0: 0.0,
            sweep: 2.5,
            start: Vec3::new(0.0, 0.0, r),
            end: Vec3::new(r * 2.5f64.sin(), 0.0, r * 2.5f64.cos()),
        });
        let lead = line(Vec3::new(-3.0, 0.0, r), Vec3::new(0.0, 0.0, r));
        let s = section(vec![mv(lead, 150.0), mv(arc.clone(), 150.0)]);
        let t = plan_checked(s.start, &s.moves, &l, 150.0);
        let k = t.move_end_sample[0];
        assert!((v(&t.points[k]) - v(&t.points[k - 1])).norm() > 1e-4, "the tangent join is passed without a stop");
    }
}

#[test]
fn the_butterfly_keeps_the_jerk_limit_near_its_time() {
    let src = std::fs::read_to_string(format!("{ROOT}/samples/butterfly.nc")).unwrap();
    let (toolpath, diags) = front_end(&src, &Options::default());
    assert!(diags.is_empty(), "{diags:?}");
    let sections: Vec<&Section> =
        toolpath.items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None }).collect();
    let nurbs = sections.iter().find(|s| matches!(s.moves[0].curve, Curve::Nurbs(_))).expect("the spline's section");
    let curve = nurbs.moves[0].curve.clone();
    let plain = seconds(&plan_section(nurbs, &profile_limits("paper-test1", None)).unwrap());
    for (jerk, slack) in [(1e4, 3.0), (1e5, 1.3), (1e6, 1.1)] {
        let l = profile_limits("paper-test1", Some(jerk));
        let t = plan_checked(nurbs.start, &nurbs.moves, &l, 150.0);
        assert_on_curve(&t, &curve, 0.01);
        let time = seconds(&t);
        eprintln!(
            "butterfly, jerk {jerk:e}: {time:.3} s, without jerk {plain:.3} s, ratios {:?}",
            ratios(&t, &l, 150.0)
        );
        assert!(time >= plain && time <= slack * plain, "{time} s against {plain} s without the jerk limit");
    }
}

#[test]
fn a_blended_dense_raster_keeps_the_jerk_limit() {
    let pts = raster(3, 20.0);
    let s = polyline(&pts, 100.0);
    let plain = seconds(&plan(s.start, &s.moves, &profile_limits("cam-3axis", None)).unwrap());
    for jerk in [1e5, 1e6] {
        let l = profile_limits("cam-3axis", Some(jerk));
        let t = plan_checked(s.start, &s.moves, &l, 100.0);
        for p in &t.points {
            let d = distance_to_polyline(v(p), &pts);
            assert!(d <= l.corner_tolerance_mm + 1e-9, "{d}");
        }
        let time = seconds(&t);
        eprintln!("raster, jerk {jerk:e}: {time:.3} s, without jerk {plain:.3} s");
        assert!(time < 2.0 * plain, "{time} s against {plain} s");
    }
}

#[test]
fn timed_blocks_keep_their_durations_beside_jerk_limited_ones() {
    let mut l = butterfly::paper_limits(0.0);
    l.jerk_max_mm_s3 = [Some(1e5); AXES];
    let g93 = Feed::InverseTime { duration_s: 2e-3 };
    let x = |x: f64| Vec3::new(x, 0.0, 0.0);
    let moves = vec![
        mv(line(x(0.0), x(5.0)), 150.0),
        Move { curve: line(x(5.0), Vec3::new(5.0, 0.2, 0.0)), feed: g93, line: 2, span: Span::default() },
    ];
    let t = plan(moves[0].curve.start_point(), &moves, &l).unwrap();
    let n = t.points.len();
    // The jerk-limited line ends with three samples at rest, then the two timed periods.
    assert_eq!(t.move_end_sample, vec![n - 5, n - 1]);
    for k in n - 5..n - 2 {
        assert_eq!(v(&t.points[k]), x(5.0));
    }
    assert_eq!(v(&t.points[n - 2]), Vec3::new(5.0, 0.1, 0.0));
}

#[test]
fn every_sample_program_keeps_the_jerk_limit() {
    let mut names: Vec<_> = std::fs::read_dir(format!("{ROOT}/samples"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|x| x == "nc"))
        .collect();
    names.sort();
    for machine in ["paper-test1", "cam-3axis"] {
        let l = profile_limits(machine, Some(1e5));
        let plain_l = profile_limits(machine, None);
        for name in &names {
            let src = std::fs::read_to_string(name).unwrap();
            let (toolpath, _) = front_end(&src, &Options::default());
            let (mut time, mut plain) = (0.0, 0.0);
            for item in &toolpath.items {
                let Item::Section(s) = item else { continue };
                let t = plan_section(s, &l).unwrap();
                plain += seconds(&plan_section(s, &plain_l).unwrap());
                time += seconds(&t);
                if s.moves.iter().all(|m| matches!(m.feed, Feed::Rate { .. })) {
                    let feed = s
                        .moves
                        .iter()
                        .map(|m| if let Feed::Rate { mm_s } = m.feed { mm_s } else { 0.0 })
                        .fold(0.0, f64::max);
                    let r = ratios(&t, &l, feed);
                    assert!(r.iter().all(|&r| r <= 1.01), "{name:?} on {machine}: ratios {r:?}");
                }
            }
            eprintln!("{machine} {:?}: {time:.3} s, without jerk {plain:.3} s", name.file_name().unwrap());
        }
    }
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // A fixed seed: the same cases on every run.
        #![proptest_config(ProptestConfig {
            cases: 24,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261213),
            ..ProptestConfig::default()
        })]

        /// Any polyline, with or without blending, at any jerk limit keeps every limit.
        #[test]
        fn a_polyline_never_exceeds_a_limit(
            pts in proptest::collection::vec(point(), 2..6),
            feed in 5.0..200.0f64,
            blend in proptest::bool::ANY,
            log_jerk in 4.0..6.5f64,
        ) {
            let mut l = butterfly::paper_limits(if blend { 0.02 } else { 0.0 });
            l.jerk_max_mm_s3 = [Some(10f64.powf(log_jerk)); AXES];
            let s = polyline(&pts, feed);
            plan_checked(s.start, &s.moves, &l, feed);
        }

        /// Arcs of any radius and sweep in any plane, joined to lines.
        #[test]
        fn an_arc_never_exceeds_a_limit(
            r in 0.05..30.0f64,
            sweep in -7.0..7.0f64,
            dw in -3.0..3.0f64,
            plane in 0..3usize,
            feed in 5.0..200.0f64,
            log_jerk in 4.0..6.5f64,
        ) {
            let plane = [Plane::XY, Plane::ZX, Plane::YZ][plane];
            let (iu, iv, iw) = plane.axes();
            let mut start = Vec3::zeros();
            start[iu] = r;
            let mut end = Vec3::zeros();
            end[iu] = r * sweep.cos();
            end[iv] = r * sweep.sin();
            end[iw] = dw;
            let arc = Curve::Arc(Arc { plane, center: [0.0, 0.0], r0: r, r1: r, theta0: 0.0, sweep, start, end });
            let lead = line(start + Vec3::new(1.0, 2.0, 0.5), start);
            let s = section(vec![mv(lead, feed), mv(arc, feed)]);
            let mut l = butterfly::paper_limits(0.0);
            l.jerk_max_mm_s3 = [Some(10f64.powf(log_jerk)); AXES];
            plan_checked(s.start, &s.moves, &l, feed);
        }
    }
}
