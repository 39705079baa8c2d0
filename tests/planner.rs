//! The planner against its contract: limits at every sample (second differences of the
//! samples against each axis's acceleration, first differences against feed and axis
//! velocity), samples on the exact curve, chord error, corner blending, G93 timing, and the
//! butterfly's cycle time against the time-optimal 3.094 s.

#[path = "planner/butterfly.rs"]
mod butterfly;
#[path = "planner/common.rs"]
mod common;
#[path = "shared/corpus.rs"]
mod shared_corpus;

use butterfly::paper_limits;

use common::{distance_to_polyline, point, polyline, project, raster, section, v};
use gcode_reshape::AXES;
use gcode_reshape::diag::Span;
use gcode_reshape::geometry::{Arc, Curve, Line, Plane, Vec3};
use gcode_reshape::interp::{Feed, Move};
use gcode_reshape::plan::{Limits, Trajectory, plan, plan_section};

fn mv(curve: Curve, feed: Feed) -> Move {
    Move { curve, feed, line: 1, span: Span::default() }
}

/// Largest ratios of the sampled motion to the limits: (axis acceleration / acc_max,
/// path speed / feed, axis speed / vel_max).
#[allow(clippy::needless_range_loop)] // axis-indexed, as the limits are
fn limit_ratios(t: &Trajectory, l: &Limits, feed: f64) -> (f64, f64, f64) {
    let dt = t.period_s;
    let (mut acc, mut speed, mut vel) = (0.0f64, 0.0f64, 0.0f64);
    for w in t.points.windows(2) {
        if feed.is_finite() {
            speed = speed.max((v(&w[1]) - v(&w[0])).norm() / dt / feed.min(l.feed_max_mm_s));
        }
        for a in 0..AXES {
            vel = vel.max((w[1][a] - w[0][a]).abs() / dt / l.vel_max_mm_s[a]);
        }
    }
    for w in t.points.windows(3) {
        for a in 0..AXES {
            acc = acc.max((w[2][a] - 2.0 * w[1][a] + w[0][a]).abs() / (dt * dt) / l.acc_max_mm_s2[a]);
        }
    }
    (acc, speed, vel)
}

fn assert_limits(t: &Trajectory, l: &Limits, feed: f64) {
    let (acc, speed, vel) = limit_ratios(t, l, feed);
    assert!(acc <= 1.01, "axis acceleration {acc} of the limit");
    assert!(speed <= 1.01, "path speed {speed} of the feed");
    assert!(vel <= 1.01, "axis speed {vel} of the limit");
}

fn assert_rest_to_rest(t: &Trajectory, start: Vec3, end: Vec3) {
    assert_eq!(v(&t.points[0]), start);
    assert_eq!(v(t.points.last().unwrap()), end);
    let n = t.points.len();
    assert!((v(&t.points[1]) - start).norm() < 0.5 * 3000.0 * 1e-6 * 2.0, "starts from rest");
    assert!((v(&t.points[n - 2]) - end).norm() < 0.5 * 3000.0 * 1e-6 * 2.0, "ends at rest");
}

/// Every sample on the curve within `tol`, every chord within `chord` of the curve.
fn assert_on_curve(t: &Trajectory, curve: &Curve, window: f64, tol: f64, chord: f64) {
    let (a, _) = curve.domain();
    let mut us = Vec::with_capacity(t.points.len());
    let mut u = a;
    for p in &t.points {
        let (u1, d) = project(curve, v(p), u, window);
        assert!(d <= tol, "sample {p:?} is {d} mm off the curve");
        us.push(u1);
        u = u1;
    }
    let mut worst = 0.0f64;
    for (k, w) in t.points.windows(2).enumerate() {
        let (p0, p1) = (v(&w[0]), v(&w[1]));
        let seg = p1 - p0;
        for i in 1..8 {
            let q = curve.point(us[k] + (us[k + 1] - us[k]) * i as f64 / 8.0);
            let x =
                if seg.norm_squared() > 0.0 { ((q - p0).dot(&seg) / seg.norm_squared()).clamp(0.0, 1.0) } else { 0.0 };
            worst = worst.max((q - (p0 + seg * x)).norm());
        }
    }
    assert!(worst <= chord, "chord error {worst} mm");
}

#[test]
fn butterfly_is_near_time_optimal_and_within_limits() {
    let l = paper_limits(0.0);
    let curve = Curve::Nurbs(butterfly::nurbs());
    let s = section(vec![mv(curve.clone(), Feed::Rate { mm_s: 150.0 })]);
    let t = plan(s.start, &s.moves, &l).unwrap();
    let time = (t.points.len() - 1) as f64 * t.period_s;
    eprintln!("butterfly: {time:.3} s against the time-optimal 3.094 s, limits {:?}", limit_ratios(&t, &l, 150.0));
    assert!(time <= 3.094 * 1.05, "cycle time {time} s");
    assert!(time >= 3.094 * 0.995, "cycle time {time} s beats the optimum: a limit is broken");
    assert_limits(&t, &l, 150.0);
    assert_rest_to_rest(&t, curve.start_point(), curve.end_point());
    assert_on_curve(&t, &curve, 0.01, 1e-7, 0.001 + 1e-9);
    assert_eq!(t.move_end_sample, vec![t.points.len() - 1]);
}

#[test]
fn helix_samples_lie_on_it() {
    let l = paper_limits(0.0);
    let arc = Arc {
        plane: Plane::XY,
        center: [10.0, 0.0],
        r0: 5.0,
        r1: 5.0,
        theta0: 0.0,
        sweep: -4.0 * std::f64::consts::PI,
        start: Vec3::new(15.0, 0.0, 0.0),
        end: Vec3::new(15.0, 0.0, -2.0),
    };
    let curve = Curve::Arc(arc);
    let s = section(vec![mv(curve.clone(), Feed::Rate { mm_s: 100.0 })]);
    let t = plan(s.start, &s.moves, &l).unwrap();
    assert_limits(&t, &l, 100.0);
    assert_rest_to_rest(&t, curve.start_point(), curve.end_point());
    for p in &t.points {
        assert!(((p[0] - 10.0).hypot(p[1]) - 5.0).abs() < 1e-7);
    }
    assert_on_curve(&t, &curve, 0.01, 1e-7, 0.001 + 1e-9);
    // The centripetal limit of a 5 mm radius: v^2 / r <= 3000 mm/s^2 per axis, so about 122 mm/s
    // at most; 100 mm/s is reached: 2 turns of 31.4 mm plus the ramps take about 0.7 s.
    let time = (t.points.len() - 1) as f64 * 1e-3;
    assert!(time < 0.70, "{time}");
}

#[test]
fn corners_stop_exactly_without_tolerance() {
    let l = paper_limits(0.0);
    let pts =
        [Vec3::new(0.0, 0.0, 0.0), Vec3::new(10.0, 0.0, 0.0), Vec3::new(10.0, 10.0, 0.0), Vec3::new(0.0, 10.0, 0.0)];
    let s = polyline(&pts, 150.0);
    let t = plan(s.start, &s.moves, &l).unwrap();
    assert_limits(&t, &l, 150.0);
    assert_rest_to_rest(&t, pts[0], pts[3]);
    for (j, c) in pts[1..].iter().enumerate() {
        let k = t.move_end_sample[j];
        assert!((v(&t.points[k]) - c).norm() < 2e-3, "move {j} ends near its corner");
        // Exact stop: the samples around the corner are within a sample's stroke of it.
        assert!((v(&t.points[k - 1]) - c).norm() < 2e-3);
    }
    // Each 10 mm edge from rest to rest: a triangle profile of 2 sqrt(10 / 3000) = 0.115 s, the
    // first two 10 ms longer (their time laws averaged over a tenth of their 116 samples; the
    // section's last stretch keeps its plain law; each rounded up to whole periods).
    let time = (t.points.len() - 1) as f64 * 1e-3;
    assert!((time - (3.0 * 2.0 * (10.0f64 / 3000.0).sqrt() + 2.0 * 0.010)).abs() < 0.006, "{time}");
}

#[test]
fn near_tangent_joins_pass_at_speed_without_tolerance() {
    // Kinks of 1 mrad (a CAM post's rounding of end points) between 5 mm lines, and a line
    // into an arc 2 mrad off its tangent: no stop, and the path within 0.01 um.
    let l = paper_limits(0.0);
    let mut pts = vec![Vec3::zeros()];
    for k in 1..=8 {
        let th = 1e-3 * k as f64;
        let last = pts[pts.len() - 1];
        pts.push(last + Vec3::new(th.cos(), th.sin(), 0.0) * 5.0);
    }
    let s = polyline(&pts, 150.0);
    let t = plan(s.start, &s.moves, &l).unwrap();
    assert_limits(&t, &l, 150.0);
    let slowest = t.points[60..t.points.len() - 60]
        .windows(2)
        .map(|w| (v(&w[1]) - v(&w[0])).norm() / t.period_s)
        .fold(f64::INFINITY, f64::min);
    assert!(slowest > 149.0, "slowest {slowest} mm/s between the ends");
    for p in &t.points {
        assert!(distance_to_polyline(v(p), &pts) < 1e-5 + 1e-9);
    }
    let arc = xy_arc([10.0, 5.0], 5.0, -0.5 * std::f64::consts::PI + 2e-3, 2.0);
    let p0 = arc.start_point() - Vec3::new(10.0, 0.0, 0.0);
    let f = Feed::Rate { mm_s: 150.0 };
    let moves = vec![mv(Curve::Line(Line { p0, p1: arc.start_point() }), f), mv(arc, f)];
    let t = plan(moves[0].curve.start_point(), &moves, &l).unwrap();
    assert_limits(&t, &l, 150.0);
    let join = t.move_end_sample[0];
    let speed = (v(&t.points[join + 1]) - v(&t.points[join - 1])).norm() / (2.0 * t.period_s);
    // The arc's own centripetal limit: sqrt(3000 * 5) = 122 mm/s.
    assert!(speed > 100.0, "the join is passed at {speed} mm/s");
    let path = trace(&moves, 20_000);
    for p in &t.points {
        assert!(distance_to_polyline(v(p), &path) < 1e-5 + 1e-6);
    }
}

#[test]
fn dense_raster_is_blended_within_tolerance_and_runs_at_speed() {
    let l = paper_limits(0.01);
    let pts = raster(3, 30.0);
    let s = polyline(&pts, 100.0);
    let t = plan(s.start, &s.moves, &l).unwrap();
    assert_limits(&t, &l, 100.0);
    assert_rest_to_rest(&t, pts[0], *pts.last().unwrap());
    for p in &t.points {
        let d = distance_to_polyline(v(p), &pts);
        assert!(d <= 0.01 + 1e-9, "{d}");
    }
    // Three 30 mm rows at up to 100 mm/s: well under a second, where stopping at every step
    // would take 900 * 2 sqrt(0.1 / 3000) = 10 s.
    let time = (t.points.len() - 1) as f64 * 1e-3;
    assert!(time < 1.5, "{time}");
    let mut ends = t.move_end_sample.clone();
    ends.dedup();
    assert!(t.move_end_sample.windows(2).all(|w| w[0] <= w[1]));
}

/// A polyline of `n` chords along each curve of a section, for distances to its path.
fn trace(moves: &[Move], n: usize) -> Vec<Vec3> {
    let mut pts = Vec::new();
    for m in moves {
        let (a, b) = m.curve.domain();
        for i in 0..=n {
            pts.push(m.curve.point(a + (b - a) * i as f64 / n as f64));
        }
    }
    pts
}

fn xy_arc(center: [f64; 2], r: f64, theta0: f64, sweep: f64) -> Curve {
    let at = |th: f64| Vec3::new(center[0] + r * th.cos(), center[1] + r * th.sin(), 0.0);
    Curve::Arc(Arc {
        plane: Plane::XY,
        center,
        r0: r,
        r1: r,
        theta0,
        sweep,
        start: at(theta0),
        end: at(theta0 + sweep),
    })
}

#[test]
fn corners_with_arcs_and_splines_are_blended_within_tolerance() {
    use gcode_reshape::geometry::Nurbs;
    let f = Feed::Rate { mm_s: 100.0 };
    let line = |p0: [f64; 3], p1: [f64; 3]| Curve::Line(Line { p0: Vec3::from(p0), p1: Vec3::from(p1) });
    // A line into an arc at 90 degrees, the arc into a line, two arcs meeting at a kink, and a
    // spline between lines, none of them tangent.
    let pi = std::f64::consts::PI;
    // From (15, 0) turning to -y, then from (20, -5) turning to +y.
    let arc1 = xy_arc([20.0, 0.0], 5.0, pi, 0.5 * pi);
    let arc2 = xy_arc([25.0, -5.0], 5.0, pi, -1.0);
    let (arc1_end, arc2_end) = (arc1.end_point(), arc2.end_point());
    // Each join turns by 90 degrees: the line leaves arc2 square to its end tangent, the
    // spline leaves the line square to it, and the last line leaves the spline square.
    let t_arc2 = Vec3::new((pi - 1.0).sin(), -(pi - 1.0).cos(), 0.0);
    let square = |t: Vec3| Vec3::new(t.y, -t.x, 0.0);
    let spline_start = arc2_end + square(t_arc2) * 3.0;
    let p1 = spline_start - t_arc2 * 3.0;
    let spline = Curve::Nurbs(Nurbs {
        degree: 3,
        knots: vec![0.0, 0.0, 0.0, 0.0, 1.0, 1.0, 1.0, 1.0],
        points: vec![spline_start, p1, p1 + Vec3::new(-2.0, 3.0, 0.0), p1 + Vec3::new(-4.0, 1.0, 0.0)],
        weights: vec![1.0, 1.5, 1.0, 1.0],
    });
    let spline_end = spline.end_point();
    let last = spline_end + square(Vec3::new(-2.0, -2.0, 0.0).normalize()) * 4.0;
    let moves = vec![
        mv(line([0.0, 0.0, 0.0], [15.0, 0.0, 0.0]), f),
        mv(arc1, f),
        mv(arc2, f),
        mv(Curve::Line(Line { p0: arc2_end, p1: spline_start }), f),
        mv(spline, f),
        mv(Curve::Line(Line { p0: spline_end, p1: last }), f),
    ];
    let path = trace(&moves, 20_000);
    let corners: Vec<Vec3> = moves[..moves.len() - 1].iter().map(|m| m.curve.end_point()).collect();
    // The arc1 -> arc2 join (at arc1's end) is a kink of 90 degrees, as are the others.
    assert_eq!(corners[1], arc1_end);
    let planned = |tol: f64| {
        let l = paper_limits(tol);
        let t = plan(moves[0].curve.start_point(), &moves, &l).unwrap();
        assert_limits(&t, &l, 100.0);
        assert_rest_to_rest(&t, Vec3::zeros(), last);
        t
    };
    let stop = planned(0.0);
    let tol = 0.05;
    let t = planned(tol);
    for p in &t.points {
        let d = distance_to_polyline(v(p), &path);
        assert!(d <= tol + 1e-6, "a sample {d} mm off the path");
    }
    let slowest_near = |t: &Trajectory, c: &Vec3| {
        t.points
            .windows(2)
            .filter(|w| (v(&w[0]) - c).norm() < 0.5)
            .map(|w| (v(&w[1]) - v(&w[0])).norm() / t.period_s)
            .fold(f64::INFINITY, f64::min)
    };
    for c in &corners {
        // A 90 degree turn cut by 0.05 mm has a radius near 0.25 mm: some 25 mm/s at
        // 3000 mm/s^2. An exact stop has a sample within a period's stroke of rest.
        let (passed, stopped) = (slowest_near(&t, c), slowest_near(&stop, c));
        assert!(passed > 15.0, "the corner at {c:?} is passed at {passed} mm/s");
        assert!(stopped < 3.0, "the corner at {c:?} is not an exact stop without tolerance: {stopped} mm/s");
        let cut = t.points.iter().map(|p| (v(p) - c).norm()).fold(f64::INFINITY, f64::min);
        assert!(cut <= tol + 0.02, "the path passes {cut} mm from the corner at {c:?}");
    }
    let (t_stop, t_blend) = (stop.points.len() as f64 * 1e-3, t.points.len() as f64 * 1e-3);
    assert!(t_blend < t_stop - 0.02, "blended {t_blend} s against {t_stop} s with stops");
}

/// Every program of the shared corpus that the front end accepts is planned within every
/// limit, with exact stops (paper-test1, near-tangent joins blended within 0.01 um) and with
/// blended corners (cam-3axis, 0.01 mm): real CAM output, arcs and splines between lines.
#[test]
fn every_corpus_program_is_planned_within_the_limits() {
    use gcode_reshape::interp::{Item, Options};
    use gcode_reshape::machine;
    use gcode_reshape::pipeline::front_end;
    use rayon::prelude::*;
    let Some(dir) = shared_corpus::corpus() else { return };
    let mut paths = Vec::new();
    shared_corpus::files(&dir, &mut paths);
    let programs: Vec<(String, String)> =
        paths.iter().filter_map(|p| Some((p.display().to_string(), std::fs::read_to_string(p).ok()?))).collect();
    for name in ["paper-test1", "cam-3axis"] {
        let src = std::fs::read_to_string(format!("{}/machines/{name}.toml", env!("CARGO_MANIFEST_DIR"))).unwrap();
        let l = machine::load(&src).unwrap().limits();
        let results: Vec<(usize, Vec<String>)> = programs
            .par_iter()
            .map(|(path, src)| {
                // Not the programs in the RS274/NGC language (tests/language.rs): LinuxCNC's arc
                // tests among them have radii of kilometres, too long to plan here.
                if gcode_reshape::syntax::ngc::uses_language(src) {
                    return (0, Vec::new());
                }
                let (toolpath, diags) = front_end(src, &Options::default());
                if gcode_reshape::diag::has_errors(&diags) {
                    return (0, Vec::new());
                }
                let mut bad = Vec::new();
                for item in &toolpath.items {
                    let Item::Section(s) = item else { continue };
                    // Timed (G93) blocks keep their durations, whatever they ask of the axes.
                    if s.moves.iter().any(|m| matches!(m.feed, Feed::InverseTime { .. })) {
                        continue;
                    }
                    match plan_section(s, &l) {
                        Err(e) => bad.push(format!("{path}: {}", e.message)),
                        Ok(t) => {
                            // A G0 is limited by each axis alone, not by the feed limit.
                            let rapid = s.moves.iter().all(|m| m.feed == Feed::Rapid);
                            let feed = if rapid { f64::INFINITY } else { l.feed_max_mm_s };
                            let (acc, speed, vel) = limit_ratios(&t, &l, feed);
                            if acc > 1.01 || speed > 1.01 || vel > 1.01 {
                                bad.push(format!(
                                    "{path} (line {}): acc {acc:.4} speed {speed:.4} vel {vel:.4}",
                                    s.moves[0].line
                                ));
                            }
                        }
                    }
                }
                (1, bad)
            })
            .collect();
        let planned: usize = results.iter().map(|r| r.0).sum();
        let bad: Vec<&String> = results.iter().flat_map(|r| &r.1).collect();
        assert!(bad.is_empty(), "{name}: {bad:#?}");
        // 56 plain programs (those in the language are left out above).
        assert!(planned >= 50, "{name}: only {planned} corpus programs accepted");
    }
}

#[test]
fn inverse_time_blocks_keep_their_durations() {
    let l = paper_limits(0.0);
    // A dense program: 1 ms blocks along a circle at 100 mm/s, starting at speed (as a dense
    // program's blocks do: they are the samples of some motion).
    let pts: Vec<Vec3> = (0..=300)
        .map(|k| {
            let th = 0.02 * k as f64;
            Vec3::new(5.0 * th.cos(), 5.0 * th.sin(), 0.0)
        })
        .collect();
    let moves: Vec<Move> = pts
        .windows(2)
        .map(|w| mv(Curve::Line(Line { p0: w[0], p1: w[1] }), Feed::InverseTime { duration_s: 1e-3 }))
        .collect();
    let t = plan(moves[0].curve.start_point(), &moves, &l).unwrap();
    assert_eq!(t.points.len(), pts.len());
    for (p, q) in t.points.iter().zip(&pts) {
        assert_eq!(v(p), *q);
    }
    assert_eq!(t.move_end_sample, (1..pts.len()).collect::<Vec<_>>());
}

#[test]
fn a_move_on_a_missing_axis_is_refused() {
    let mut l = paper_limits(0.0);
    l.acc_max_mm_s2[2] = 0.0;
    l.vel_max_mm_s[2] = 0.0;
    let s = polyline(&[Vec3::zeros(), Vec3::new(1.0, 0.0, 1.0)], 10.0);
    let e = plan(s.start, &s.moves, &l).unwrap_err();
    assert!(e.message.contains("Z"), "{}", e.message);
}

mod properties {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        // A fixed seed: the same cases on every run.
        #![proptest_config(ProptestConfig {
            cases: 48,
            rng_seed: proptest::test_runner::RngSeed::Fixed(20261213),
            ..ProptestConfig::default()
        })]

        /// Any polyline, with or without blending, keeps every limit and ends where it should.
        #[test]
        fn a_polyline_never_exceeds_a_limit(
            pts in proptest::collection::vec(point(), 2..7),
            feed in 5.0..200.0f64,
            blend in proptest::bool::ANY,
        ) {
            let l = paper_limits(if blend { 0.02 } else { 0.0 });
            let s = polyline(&pts, feed);
            let t = plan(s.start, &s.moves, &l).unwrap();
            assert_limits(&t, &l, feed);
            prop_assert_eq!(v(t.points.last().unwrap()), *pts.last().unwrap());
            prop_assert!(t.move_end_sample.windows(2).all(|w| w[0] <= w[1]));
            if !blend {
                for p in &t.points {
                    prop_assert!(distance_to_polyline(v(p), &pts) < 1e-9);
                }
            }
        }

        /// Arcs of any radius and sweep in any plane, joined to lines.
        #[test]
        fn an_arc_never_exceeds_a_limit(
            r in 0.05..30.0f64,
            sweep in -7.0..7.0f64,
            dw in -3.0..3.0f64,
            plane in 0..3usize,
            feed in 5.0..200.0f64,
            blend in proptest::bool::ANY,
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
            let lead = Curve::Line(Line { p0: start + Vec3::new(1.0, 2.0, 0.5), p1: start });
            let s = section(vec![mv(lead, Feed::Rate { mm_s: feed }), mv(arc.clone(), Feed::Rate { mm_s: feed })]);
            let l = paper_limits(if blend { 0.02 } else { 0.0 });
            let t = plan(s.start, &s.moves, &l).unwrap();
            assert_limits(&t, &l, feed);
            prop_assert_eq!(v(t.points.last().unwrap()), end);
            // Blended or not, every sample stays on the path or within the tolerance of it.
            // (Chords of 1/2000 of the sweep are within 5e-5 mm of the arc.)
            let path = trace(&s.moves, 2000);
            for p in t.points.iter().step_by(5) {
                prop_assert!(distance_to_polyline(v(p), &path) <= l.corner_tolerance_mm + 1e-4);
            }
        }
    }
}
