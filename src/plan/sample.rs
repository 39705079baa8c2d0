//! Sampling at t = k * period. The profile's time law is integrated exactly on each grid
//! interval (constant path acceleration), the duration of each stretch between the run's
//! exact stops rounded up to whole periods by a uniform slow-down (speeds times lambda <= 1,
//! accelerations times lambda^2) and its time law averaged over [`RAMP_PERIODS`] samples
//! ([`sample_ramped`]), and each
//! sample's arc length mapped to the curve parameter by quintic Hermite interpolation of u(s)
//! (u, du/ds, d2u/ds2 at the grid nodes), so every sample lies on the exact curve and its
//! place along it is right to well under a nanometre (the second differences see 4 e / T^2).

use super::grid::{Grid, Nodes};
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
    let n0 = &path.nodes.node(i);
    let next = (i + 1 < path.nodes.len()).then(|| path.nodes.node(i + 1));
    let Some(n1) = next.as_ref().filter(|n1| n1.piece == n0.piece && n1.s > n0.s) else {
        return path.pieces[n0.piece as usize].point(n0.u);
    };
    let h = n1.s - n0.s;
    let x = ((s - n0.s) / h).clamp(0.0, 1.0);
    let piece = &path.pieces[n0.piece as usize];
    let smooth = n0.m > 0.0 && n1.m > 0.0 && n0.m.max(n1.m) <= HERMITE_M_RATIO * n0.m.min(n1.m);
    let u = if x >= 1.0 {
        n1.u
    } else if smooth {
        hermite(n0, n1, h, x)
    } else {
        by_arc_length(piece, n0.u, n1.u, x)
    };
    piece.point(u)
}

/// Intervals whose du/ds changes by more than this factor between their nodes (next to a point
/// where the curve's parameter speed vanishes: a NURBS that starts on a repeated control
/// point) are mapped by [`by_arc_length`]: the Hermite of u(s) there misplaces a sample by
/// most of the interval (trident-xy-yz-zx.ngc: 1.5 um along the curve mapped to 3 nm).
const HERMITE_M_RATIO: f64 = 4.0;

/// The parameter in [u0, u1] at the share `x` of the interval's arc length, the length by the
/// 5-point Gauss-Legendre rule on the parameter speed, solved by bisection.
fn by_arc_length(piece: &super::path::Piece, u0: f64, u1: f64, x: f64) -> f64 {
    let length = |b: f64| crate::geometry::length::gauss5(&mut |u| piece.derivs(u).d1.norm(), u0, b);
    let target = x * length(u1);
    let (mut lo, mut hi) = (u0, u1);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if length(mid) < target {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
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
    if nodes.len() < 2 {
        // A run too short to plan (moves of a few nm): it still ends at its programmed end.
        let mut points = vec![arr(start)];
        if end != start {
            points.push(arr(end));
        }
        return RunSamples { points, move_end: vec![0; path.move_end_s.len()] };
    }
    samples_of(path, &time_law(nodes, prof, period_s), start, end)
}

/// The samples of a run from its time law `at` (each sample's grid interval and arc length, the
/// end excluded, at least one): its points from `start` to `end`, both exact, and its moves'
/// ends.
fn samples_of(path: &Path, at: &[(usize, f64)], start: Vec3, end: Vec3) -> RunSamples {
    let steps = at.len();
    let mut move_end = vec![0; path.move_end_s.len()];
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
    let (dt, creep) = durations(nodes, prof, period_s);
    law_between(nodes, prof, &dt, creep, 0, nodes.len() - 1, period_s)
}

/// Each grid interval's time under the profile, and whether the run is crossed at the creep
/// speed throughout (a profile whose time is not finite: speeds that underflow on a degenerate
/// curve, crossed slowly rather than sampled into an endless vector).
fn durations<G: Grid + Sync + ?Sized>(nodes: &G, prof: &Profile, period_s: f64) -> (Vec<f64>, bool) {
    let n = nodes.len();
    let dt_of = |i: usize, creep: bool| {
        let ds = nodes.node(i + 1).s - nodes.node(i).s;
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
    // division).
    let mut dt: Vec<f64> = Vec::with_capacity(n - 1);
    dt.par_extend((0..n - 1).into_par_iter().with_min_len(4096).map(|i| dt_of(i, false)));
    let total = dt.iter().fold(0.0, |t, d| t + d);
    let creep = (total / period_s).partial_cmp(&1e9) != Some(std::cmp::Ordering::Less);
    if creep {
        for (i, d) in dt.iter_mut().enumerate() {
            *d = dt_of(i, true);
        }
    }
    (dt, creep)
}

/// The time law from node `a` to node `b` (a < b), started at t = 0 at node a: each sample's
/// grid interval and arc length at t = k * period, k = 0..steps (node b, at `steps`,
/// excluded), the stretch's time rounded up to whole periods by a uniform slow-down.
fn law_between<G: Grid + Sync + ?Sized>(
    nodes: &G,
    prof: &Profile,
    dt: &[f64],
    creep: bool,
    a: usize,
    b: usize,
    period_s: f64,
) -> Vec<(usize, f64)> {
    // The time at each node, t_{i+1} = t_i + dt_i, summed once for the total and again (the
    // same sums, so the same values) as the samples advance.
    let total = dt[a..b].iter().fold(0.0, |t, d| t + d);
    let steps = periods(total, period_s);
    let lambda = total / (steps as f64 * period_s);
    // Each sample's interval and arc length, in order (cheap); its point on the curve (the
    // costly part) is the caller's.
    let mut at = Vec::with_capacity(steps + 1);
    let mut i = a;
    // t_i and t_{i+1}.
    let (mut t0, mut t1) = (0.0, dt[a]);
    for k in 0..steps {
        let tau = lambda * k as f64 * period_s;
        while i < b - 1 && t1 <= tau {
            i += 1;
            t0 = t1;
            t1 = t0 + dt[i];
        }
        let tl = tau - t0;
        let (n0, n1) = (&nodes.node(i), &nodes.node(i + 1));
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

/// Samples over which a run's time law is averaged between its stops where the profile sets
/// no jerk limit (`sample_ramped`).
pub(super) const RAMP_PERIODS: usize = 20;
/// A stretch is averaged over at most this share of its samples, so that it grows by at most
/// about a tenth (a raster whose 0.1 mm steps stop at their corners, on paper-test1: 353 s of
/// motion, 542 s with every stretch 19 ms longer, 366 s so).
pub(super) const RAMP_SHARE: usize = 10;

/// A run planned by the feed profile, its acceleration changes spread over [`RAMP_PERIODS`]
/// samples and each of its stops on a sample.
///
/// The command is linear between samples, so the drive's torque can only step at a sample (its
/// kd term): an acceleration that jumps between two samples cannot be followed exactly. The
/// reshaped axis misses there by a fraction of A dt^2, 0.45 um in its own model where a
/// 4 mm/s plunge at 3000 mm/s^2 starts to stop on the Test 2 machine, and where the axis then
/// stops and sticks nothing later mends it. So each stretch between the run's exact stops is
/// timed on its own, rounded up to whole periods (its stop on a sample), and its time law
/// averaged over the window (as the jerk-limited planner does, `jerk.rs`): the acceleration
/// ramps over the window instead of jumping. On the corpus (README "Real jobs") the averaging
/// is what helps, not the stops on samples: with every stretch averaged, windows of 1, 4, 10,
/// 20 and 30 samples left 56, 73, 72, 76 and 77 of the 82 programs at or under 1 um on the
/// Test 2 machine (56 before).
/// Averaging keeps the path speed and the tangential acceleration within what
/// the profile reaches over the window; on a curve a speed dip (a corner, a slow piece) would
/// be crossed a little faster, so each averaged stretch is checked against the static caps and
/// the axes' limits at its samples, and a stretch that exceeds them keeps its plain time law.
/// Each stretch grows by its window less one sample: [`RAMP_PERIODS`], or a [`RAMP_SHARE`]th of
/// the stretch's samples where that is fewer (a short stretch between two stops would otherwise
/// take twice its time).
///
/// The run's last stretch keeps its plain law: its stop is the section's, and the standstill
/// after it (a dwell, the sections that move the other axes) is not crept through
/// (`reshape/creep.rs` works inside a section), so what the machine carries through it is the
/// stop's error, which the integrator multiplies by the standstill's length. An averaged stop
/// comes to rest with the drive's torque near the breakaway, where the fraction of a
/// newton-metre of friction the trained model misses decides where it sticks: long-dwell.nc
/// stopped 0.16 um past its point on the Test 1 machine and took off 4.7 um off after the
/// minute's dwell, against 0.04 um and 1.0 um with the plain stop. The stops inside a section
/// are followed by a creep, which pins the drive whatever the stop's error.
pub fn sample_ramped(path: &Path, prof: Profile, limits: &super::Limits, start: Vec3, end: Vec3) -> RunSamples {
    let nodes = &path.nodes;
    let n = nodes.len();
    let period_s = limits.period_s;
    if n < 2 {
        return sample_planned(path, &prof, period_s, start, end);
    }
    let (dt, creep) = durations(nodes, &prof, period_s);
    if creep {
        // Crossed at the creep speed throughout: one law, as `sample_planned` makes it.
        let at = law_between(nodes, &prof, &dt, true, 0, n - 1, period_s);
        drop((prof, dt));
        return samples_of(path, &at, start, end);
    }
    let at = ramped_law(nodes, &prof, &dt, limits);
    // The profile and the intervals' durations (8 bytes a node each, 22 MB on a raster at F1500)
    // are not held beside the samples.
    drop((prof, dt));
    samples_of(path, &at, start, end)
}

/// The time law of [`sample_ramped`] on a grid of at least two nodes whose `dt` are the
/// intervals' durations: each stretch between the run's exact stops averaged where its samples
/// stay within the limits.
fn ramped_law(nodes: &Nodes, prof: &Profile, dt: &[f64], limits: &super::Limits) -> Vec<(usize, f64)> {
    let n = nodes.len();
    let period_s = limits.period_s;
    // Stretches between the run's exact stops, by their first and last node.
    let mut bounds = vec![0];
    bounds.extend((1..n - 1).filter(|&i| prof.v[i] <= 0.0));
    bounds.push(n - 1);
    let mut at: Vec<(usize, f64)> = Vec::new();
    for w in bounds.windows(2) {
        let (a, b) = (w[0], w[1]);
        if nodes.node(b).s <= nodes.node(a).s {
            continue;
        }
        let plain = law_between(nodes, prof, dt, false, a, b, period_s);
        // The run's last stretch stops as planned (see above).
        if b == n - 1 {
            at.extend(plain);
            continue;
        }
        let mut s: Vec<f64> = plain.iter().map(|&(_, s)| s).collect();
        s.push(nodes.node(b).s);
        let window = RAMP_PERIODS.min(s.len() / RAMP_SHARE);
        if window < 2 {
            at.extend(plain);
            continue;
        }
        let sf = average(&s, window);
        let ramped = intervals(nodes, a, b, &sf[..sf.len() - 1]);
        if within_limits(nodes, &ramped, nodes.node(b).s, limits) {
            at.extend(ramped);
        } else {
            at.extend(plain);
        }
    }
    if at.is_empty() {
        // No stretch with a length (nodes a few ulps apart): the run is its end.
        at.push((0, nodes.node(0).s));
    }
    at
}

/// The grid interval (a node index of the whole path) and arc length of every sample of the
/// time law `sf` of the stretch from node `a` to node `b` (nondecreasing, within the stretch).
pub(super) fn intervals<G: Grid + ?Sized>(nodes: &G, a: usize, b: usize, sf: &[f64]) -> Vec<(usize, f64)> {
    let mut i = a;
    sf.iter()
        .map(|&s| {
            while i + 1 < b && nodes.node(i + 1).s <= s {
                i += 1;
            }
            (i, s.clamp(nodes.node(i).s, nodes.node(i + 1).s.max(nodes.node(i).s)))
        })
        .collect()
}

/// Whether the samples `at` of a stretch (its end at arc length `s_end` after them) keep the
/// static speed caps and the axes' velocity and acceleration limits, from the grid's tangent
/// and curvature at both nodes of each sample's interval (x' s' and x' s'' + x'' s'^2).
fn within_limits<G: Grid + Sync + ?Sized>(nodes: &G, at: &[(usize, f64)], s_end: f64, limits: &super::Limits) -> bool {
    let t = limits.period_s;
    let s = |k: usize| at.get(k).map_or(s_end, |&(_, s)| s);
    (1..at.len()).into_par_iter().with_min_len(4096).all(|k| {
        let i = at[k].0;
        let (back, fwd) = ((s(k) - s(k - 1)) / t, (s(k + 1) - s(k)) / t);
        let v = back.max(fwd);
        let acc = (fwd - back) / t;
        let (n0, n1) = (&nodes.node(i), &nodes.node(i + 1));
        if v * v > n0.cap.max(n1.cap) * (1.0 + 1e-9) {
            return false;
        }
        (0..AXES).all(|a| {
            [n0, n1].iter().all(|nd| {
                nd.tan[a].abs() * v <= limits.vel_max_mm_s[a] * (1.0 + 1e-9)
                    && (nd.tan[a] * acc + nd.curv[a] * v * v).abs() <= limits.acc_max_mm_s2[a]
            })
        })
    })
}

/// The moving average of `m` samples of `s`, padded with its first value before and its last
/// after: `s.len() + m - 1` samples from s[0] to s[last], both exact. A running sum of the
/// deviations from a reference value, restarted (summed afresh) every block so that rounding
/// cannot drift: O(len) whatever m, blocks in parallel, the same values on every run.
pub(super) fn average(s: &[f64], m: usize) -> Vec<f64> {
    let n = s.len();
    let last = n - 1;
    let at = |k: isize| s[k.clamp(0, last as isize) as usize];
    let len = n + m - 1;
    let block = m.max(1024);
    let mut out = vec![0.0; len];
    out.par_chunks_mut(block).enumerate().for_each(|(b, chunk)| {
        let k0 = (b * block) as isize;
        let r = at(k0);
        let mut sum: f64 = (0..m as isize).map(|j| at(k0 - j) - r).sum();
        for (i, o) in chunk.iter_mut().enumerate() {
            let k = k0 + i as isize;
            if i > 0 {
                sum += (at(k) - r) - (at(k - m as isize) - r);
            }
            *o = r + sum / m as f64;
        }
    });
    out[0] = s[0];
    out[len - 1] = s[last];
    out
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
            while node + 2 < path.nodes.len() && path.nodes.node(node + 1).s <= s {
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
