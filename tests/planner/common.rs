//! Helpers shared by the planner's tests (tests/planner.rs, tests/planner_jerk.rs): runs of
//! moves to plan, the point of a curve nearest a sample, distances to a polyline, a CAM raster.

use gcode_reshape::AXES;
use gcode_reshape::diag::Span;
use gcode_reshape::geometry::{Curve, Line, Vec3};
use gcode_reshape::interp::{Feed, Move};

/// What `plan::plan` takes: a start point and moves (none of a `Section`'s emitter fields).
pub struct Run {
    pub start: Vec3,
    pub moves: Vec<Move>,
}

/// A run of `moves`, starting where the first one starts.
pub fn section(moves: Vec<Move>) -> Run {
    Run { start: moves[0].curve.start_point(), moves }
}

/// Lines through `points` at `mm_s`.
pub fn polyline(points: &[Vec3], mm_s: f64) -> Run {
    section(
        points
            .windows(2)
            .map(|w| Move {
                curve: Curve::Line(Line { p0: w[0], p1: w[1] }),
                feed: Feed::Rate { mm_s },
                line: 1,
                span: Span::default(),
            })
            .collect(),
    )
}

pub fn v(p: &[f64; AXES]) -> Vec3 {
    Vec3::new(p[0], p[1], p[2])
}

/// The parameter of the point of `curve` nearest `p`, searched from `u_prev` onwards over
/// `window`, and the distance.
pub fn project(curve: &Curve, p: Vec3, u_prev: f64, window: f64) -> (f64, f64) {
    let (a, b) = curve.domain();
    let (mut best_u, mut best_d) = (u_prev, f64::INFINITY);
    for i in 0..=64 {
        let u = (u_prev + window * i as f64 / 64.0).min(b).max(a);
        let d = (curve.point(u) - p).norm();
        if d < best_d {
            (best_u, best_d) = (u, d);
        }
    }
    let mut u = best_u;
    for _ in 0..30 {
        let d = curve.derivs(u);
        let r = d.p - p;
        let fp = d.d1.norm_squared() + r.dot(&d.d2);
        if fp <= 0.0 {
            break;
        }
        u = (u - r.dot(&d.d1) / fp).clamp(a, b);
    }
    (u, (curve.point(u) - p).norm().min(best_d))
}

pub fn distance_to_polyline(p: Vec3, pts: &[Vec3]) -> f64 {
    pts.windows(2)
        .map(|w| {
            let seg = w[1] - w[0];
            let x = ((p - w[0]).dot(&seg) / seg.norm_squared()).clamp(0.0, 1.0);
            (p - (w[0] + seg * x)).norm()
        })
        .fold(f64::INFINITY, f64::min)
}

/// A CAM-like raster: 0.1 mm G1 steps over a wavy surface, with turns at the ends of rows.
pub fn raster(rows: usize, row_mm: f64) -> Vec<Vec3> {
    let mut pts = Vec::new();
    for r in 0..rows {
        let y = r as f64 * 0.5;
        let n = (row_mm / 0.1).round() as usize;
        for i in 0..=n {
            let i = if r % 2 == 0 { i } else { n - i };
            let x = i as f64 * 0.1;
            pts.push(Vec3::new(x, y, 0.5 * (x * 0.3).sin() * (y * 0.2).cos()));
        }
    }
    pts
}

/// Points for property tests: a box of 40 x 40 x 4 mm.
pub fn point() -> impl proptest::strategy::Strategy<Value = Vec3> {
    use proptest::prelude::*;
    (-20.0..20.0f64, -20.0..20.0f64, -2.0..2.0f64).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}
