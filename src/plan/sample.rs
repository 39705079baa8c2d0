//! Sampling at t = k * period. The profile's time law is integrated exactly on each grid
//! interval (constant path acceleration), the duration rounded up to whole periods by a
//! uniform slow-down (speeds times lambda <= 1, accelerations times lambda^2), and each
//! sample's arc length mapped to the curve parameter by quintic Hermite interpolation of u(s)
//! (u, du/ds, d2u/ds2 at the grid nodes), so every sample lies on the exact curve and its
//! place along it is right to well under a nanometre (the second differences see 4 e / T^2).

use super::grid::Grid;
use super::path::{Node, Path};
use super::topp::Profile;
use crate::AXES;
use crate::geometry::Vec3;
use crate::interp::{Feed, Move};
use rayon::prelude::*;

/// The speed of the fallback for an interval the profile leaves at rest at both ends, mm/s.
const CREEP_MM_S: f64 = 1.0;

/// The samples of one run of moves, from its first point to its last, both included.
pub struct RunSamples {
    pub points: Vec<[f64; AXES]>,
    /// Per move of the run: the first sample at or after its end.
    pub move_end: Vec<usize>,
}

pub(super) fn arr(p: Vec3) -> [f64; AXES] {
    [p.x, p.y, p.z]
}

/// The point at arc length `s` within the grid interval starting at node `i`.
pub(super) fn point_at(path: &Path, i: usize, s: f64) -> Vec3 {
    let n0 = &path.nodes[i];
    let Some(n1) = path.nodes.get(i + 1).filter(|n1| n1.piece == n0.piece && n1.s > n0.s) else {
        return path.pieces[n0.piece as usize].point(n0.u);
    };
    let h = n1.s - n0.s;
    let x = ((s - n0.s) / h).clamp(0.0, 1.0);
    let u = if x >= 1.0 { n1.u } else { hermite(n0, n1, h, x) };
    path.pieces[n0.piece as usize].point(u)
}

fn hermite(n0: &Node, n1: &Node, h: f64, x: f64) -> f64 {
    let (x2, x3) = (x * x, x * x * x);
    let (x4, x5) = (x3 * x, x3 * x2);
    let h2 = h * h;
    let u = (1.0 - 10.0 * x3 + 15.0 * x4 - 6.0 * x5) * n0.u
        + (x - 6.0 * x3 + 8.0 * x4 - 3.0 * x5) * h * n0.m
        + 0.5 * (x2 - 3.0 * x3 + 3.0 * x4 - x5) * h2 * n0.k
        + 0.5 * (x3 - 2.0 * x4 + x5) * h2 * n1.k
        + (-4.0 * x3 + 7.0 * x4 - 3.0 * x5) * h * n1.m
        + (10.0 * x3 - 15.0 * x4 + 6.0 * x5) * n1.u;
    // The parameter stays within the interval (Hermite can overshoot where m varies fast).
    u.clamp(n0.u.min(n1.u), n0.u.max(n1.u))
}

/// Whole periods for a duration, tolerating the rounding of a sum of period-long blocks.
fn periods(duration_s: f64, period_s: f64) -> usize {
    (duration_s / period_s - 1e-6).ceil().max(1.0) as usize
}

pub(super) fn mark_move_ends(move_end_s: &[f64], s: f64, k: usize, next: &mut usize, out: &mut [usize]) {
    while *next < out.len() && s >= move_end_s[*next] - 1e-9 {
        out[*next] = k;
        *next += 1;
    }
}

/// A run planned by the feed profile.
pub fn sample_planned(path: &Path, prof: &Profile, period_s: f64, start: Vec3, end: Vec3) -> RunSamples {
    let nodes = &path.nodes;
    let n = nodes.len();
    let mut move_end = vec![0; path.move_end_s.len()];
    if n < 2 {
        // A run too short to plan (moves of a few nm): it still ends at its programmed end.
        let mut points = vec![arr(start)];
        if end != start {
            points.push(arr(end));
        }
        return RunSamples { points, move_end };
    }
    let at = time_law(nodes, prof, period_s);
    let steps = at.len();
    let mut next = 0;
    for (k, &(_, s)) in at.iter().enumerate() {
        mark_move_ends(&path.move_end_s, s, k, &mut next, &mut move_end);
    }
    mark_move_ends(&path.move_end_s, f64::INFINITY, steps, &mut next, &mut move_end);
    let mut points: Vec<[f64; AXES]> = Vec::with_capacity(steps + 1);
    points.push(arr(start));
    points.par_extend(at[1..].par_iter().with_min_len(4096).map(|&(i, s)| arr(point_at(path, i, s))));
    points.push(arr(end));
    RunSamples { points, move_end }
}

/// The time law of a profile on a grid of at least two nodes: each sample's grid interval and
/// arc length at t = k * period, k = 0..steps (the end, at `steps`, excluded).
pub(super) fn time_law<G: Grid + Sync + ?Sized>(nodes: &G, prof: &Profile, period_s: f64) -> Vec<(usize, f64)> {
    let n = nodes.len();
    // The time at each node, t_{i+1} = t_i + dt_i, summed once for the total and again (the
    // same sums, so the same values) as the samples advance; dt_i is kept per interval.
    // A profile whose time is not finite (speeds that underflow on a degenerate curve) is
    // crossed at the creep speed throughout rather than sampled into an endless vector.
    let dt_of = |i: usize, creep: bool| {
        let ds = nodes[i + 1].s - nodes[i].s;
        let sum = prof.v[i].sqrt() + prof.v[i + 1].sqrt();
        // Both ends at rest cannot happen on a planned interval (every piece has a node that
        // may move between its ends); should it, cross the interval at a slow constant speed.
        if ds <= 0.0 {
            0.0
        } else if sum > 0.0 && !creep {
            2.0 * ds / sum
        } else {
            ds / CREEP_MM_S
        }
    };
    // Each interval's time, computed on both threads (the costly part: two roots and a
    // division), then summed in order.
    let mut dt: Vec<f64> = Vec::with_capacity(n - 1);
    dt.par_extend((0..n - 1).into_par_iter().with_min_len(4096).map(|i| dt_of(i, false)));
    let total = dt.iter().fold(0.0, |t, d| t + d);
    let creep = (total / period_s).partial_cmp(&1e9) != Some(std::cmp::Ordering::Less);
    if creep {
        for (i, d) in dt.iter_mut().enumerate() {
            *d = dt_of(i, true);
        }
    }
    let total = if creep { dt.iter().fold(0.0, |t, d| t + d) } else { total };
    let steps = periods(total, period_s);
    let lambda = total / (steps as f64 * period_s);
    // Each sample's interval and arc length, in order (cheap); its point on the curve (the
    // costly part) is the caller's.
    let mut at = Vec::with_capacity(steps + 1);
    let mut i = 0;
    // t_i and t_{i+1}.
    let (mut t0, mut t1) = (0.0, dt[0]);
    for k in 0..steps {
        let tau = lambda * k as f64 * period_s;
        while i < n - 2 && t1 <= tau {
            i += 1;
            t0 = t1;
            t1 = t0 + dt[i];
        }
        let tl = tau - t0;
        let (n0, n1) = (&nodes[i], &nodes[i + 1]);
        let s = if creep || (prof.v[i] == 0.0 && prof.v[i + 1] == 0.0) {
            n0.s + CREEP_MM_S * tl
        } else {
            n0.s + prof.v[i].sqrt() * tl + 0.5 * prof.acc(nodes, i) * tl * tl
        };
        let s = s.clamp(n0.s, n1.s.max(n0.s));
        at.push((i, s));
    }
    at
}

/// A run under inverse time (G93): every move takes its programmed duration at constant
/// speed; a sample that falls on a block end (to a millionth of a period) is that block's end
/// point exactly, so a dense program of period-long blocks comes out block for block.
pub fn sample_timed(path: &Path, moves: &[Move], period_s: f64, start: Vec3) -> RunSamples {
    let dur: Vec<f64> = moves
        .iter()
        .map(|m| match m.feed {
            Feed::InverseTime { duration_s } => duration_s,
            Feed::Rate { .. } | Feed::Rapid => 0.0,
        })
        .collect();
    let mut ends = Vec::with_capacity(moves.len());
    let mut acc = 0.0;
    for d in &dur {
        acc += d;
        ends.push(acc);
    }
    let total = acc;
    let steps = periods(total, period_s);
    let lambda = total / (steps as f64 * period_s);
    let eps = 1e-6 * period_s;
    let mut move_end = vec![0; moves.len()];
    let mut points = Vec::with_capacity(steps + 1);
    let (mut j, mut node, mut marked) = (0, 0, 0);
    for k in 0..=steps {
        let tau = lambda * k as f64 * period_s;
        while j + 1 < moves.len() && ends[j] < tau - eps {
            j += 1;
        }
        while marked < moves.len() && ends[marked] <= tau + eps {
            move_end[marked] = k;
            marked += 1;
        }
        let p = if k == 0 {
            start
        } else if k == steps || (ends[j] - tau).abs() <= eps {
            moves[j].curve.end_point()
        } else {
            let s0 = if j == 0 { 0.0 } else { path.move_end_s[j - 1] };
            let s1 = path.move_end_s[j];
            let t0 = ends[j] - dur[j];
            let s = s0 + (s1 - s0) * ((tau - t0) / dur[j]).clamp(0.0, 1.0);
            while node + 2 < path.nodes.len() && path.nodes[node + 1].s <= s {
                node += 1;
            }
            if path.nodes.is_empty() { moves[j].curve.end_point() } else { point_at(path, node, s) }
        };
        points.push(arr(p));
    }
    for m in move_end.iter_mut().skip(marked) {
        *m = steps;
    }
    RunSamples { points, move_end }
}
