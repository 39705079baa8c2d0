//! The jerk-limited time law, for profiles with a per-axis `jerk_max_mm_s3`: the TOPP profile's
//! time law s_k is averaged over a window of m samples (padded at rest before and after, so
//! the run grows by m - 1 samples and still ends at rest), which bounds the third difference
//! of s by the spread of its second differences over m (|D3 s_f| <= (max D2 s - min D2 s) / m),
//! and the samples stay x(s_f(t_k)) on the exact curve. On a line m = A / (J T) gives the
//! jerk-limited S-curve. Curves add the geometric terms 3 x'' s' s'' + x''' s'^3 and the
//! averaging mixes the speeds of nearby points, so every pass is verified on its samples
//! (per-axis differences against velocity, acceleration and jerk, the path speed against the
//! grid's static caps) and, where violated, TOPP runs again with lower speed caps or lower
//! accelerations there; a bounded number of passes, then a plain error.
//!
//! Each stretch is first planned with accelerations of at most sqrt(V J) per axis (V its top
//! speed: where the jerk limit decides, the S-curve of least time peaks there) and the window
//! that ramp needs; fixes lower a node's speed cap or acceleration limit below what the
//! profile does there now, by a fraction of the excess per pass.
//!
//! The run is split at its exact stops (interior nodes capped at rest): averaging across a
//! stop would round the corner's velocity, so each stretch between stops is planned alone,
//! and ends with two more samples at rest (a 2-period dwell): the jerk of the samples across
//! a stop is then that of each stretch against rest, within the limit, not their sum.

use rayon::prelude::*;

use super::Limits;
use super::grid::Nodes;
use super::path::{ACC_MARGIN, Node, Path};
use super::sample::{self, RunSamples, arr, average, mark_move_ends, point_at, time_law};
use super::topp::{self, Profile};
use crate::AXES;
use crate::geometry::Vec3;

/// Longest averaging window, samples (a jerk limit that needs more, A / (J T) over a quarter
/// of an hour at 1 ms, is refused as not kept).
const MAX_WINDOW: usize = 1 << 20;
/// Passes that tighten only where the samples exceed a limit; later passes also slow the whole
/// stretch down.
const LOCAL_PASSES: usize = 40;
const MAX_PASSES: usize = 60;
/// Tightening aims this far under the limit that was exceeded.
const TARGET: f64 = 0.99;
/// Multiple of the jerk limit the first pass's speed caps allow the geometric term x''' s'^3
/// alone. Only a first guess, erring on the side of speed (the difference quotient overstates
/// the samples' third differences on short features, and the tangential term partly cancels
/// it): the verified passes lower the caps where the samples need it (2 gave the shortest
/// verified times on the butterfly and the rasters among 1, 1.5, 2 and 3).
const GEOMETRIC_SHARE: f64 = 2.0;
/// Each pass moves this power of the way to the fix a sample asks for (a full step overshoots:
/// the fixes of neighbouring samples overlap).
const STEP: f64 = 0.5;
/// Slow-down of every node per pass once the local passes are spent.
const GLOBAL_FACTOR: f64 = 0.8;

/// The averaging window: the smallest m for which a trapezoid's acceleration ramp (0 to the
/// planner's share of `acc`) keeps every axis's jerk limit, A / m per period; `None` beyond
/// [`MAX_WINDOW`].
pub fn window(limits: &Limits, acc: &[f64; AXES]) -> Option<usize> {
    let mut m = 1.0f64;
    for (&acc_a, jerk) in acc.iter().zip(&limits.jerk_max_mm_s3) {
        if let Some(j) = jerk {
            let need = acc_a * ACC_MARGIN / (j * limits.period_s);
            // A zero or non-finite limit comes only from a profile that was not checked.
            if !(need >= 0.0 && need <= MAX_WINDOW as f64) {
                return None;
            }
            m = m.max((need * (1.0 - 1e-12)).ceil());
        }
    }
    Some(m as usize)
}

/// Plans and samples a run of feed moves under the jerk limits as well. `None` when some
/// stretch still exceeds a limit after the last pass.
pub fn sample_limited(path: &Path, limits: &Limits, start: Vec3, end: Vec3) -> Option<RunSamples> {
    let nodes = &path.nodes;
    let n = nodes.len();
    if n < 2 {
        return Some(sample::sample_planned(path, &Profile { v: Vec::new() }, limits.period_s, start, end));
    }
    window(limits, &limits.acc_max_mm_s2)?;
    let caps = first_caps(nodes, limits);
    // Stretches between exact stops, by their first and last node.
    let mut bounds = vec![0];
    bounds.extend((1..n - 1).filter(|&i| nodes.node(i).cap <= 0.0));
    bounds.push(n - 1);
    let mut points: Vec<[f64; AXES]> = vec![arr(start)];
    let mut move_end = vec![0; path.move_end_s.len()];
    let mut next = 0;
    mark_move_ends(&path.move_end_s, 0.0, 0, &mut next, &mut move_end);
    for w in bounds.windows(2) {
        let (a, b) = (w[0], w[1]);
        if nodes.node(b).s <= nodes.node(a).s {
            continue;
        }
        let p0 = points[points.len() - 1];
        let p1 = if b == n - 1 { arr(end) } else { arr(point_at(path, b, nodes.node(b).s)) };
        let (acc, m) = stretch_acc(copy_of(nodes, a, b), limits, &caps[a..=b])?;
        let st = Stretch { path, nodes, limits, a, b, m, acc, caps: &caps[a..=b] };
        let (sf, pts) = st.plan(p0, p1)?;
        let offset = points.len() - 1;
        for (k, &s) in sf.iter().enumerate() {
            mark_move_ends(&path.move_end_s, s, k + offset, &mut next, &mut move_end);
        }
        points.extend_from_slice(&pts[1..]);
        // Two more samples at rest: each stretch's samples keep the limits against three at
        // rest on either side (see `verify`), so whatever follows from rest keeps them too.
        points.extend_from_slice(&[p1, p1]);
    }
    if points.len() == 1 && end != start {
        points.push(arr(end));
    }
    mark_move_ends(&path.move_end_s, f64::INFINITY, points.len() - 1, &mut next, &mut move_end);
    Some(RunSamples { points, move_end })
}

/// The first pass's speed caps: the grid's static caps, and the geometric jerk x''' v^3 within
/// a share of each axis's limit, x''' from the change of the curvature vector over the distance
/// three periods cover (the samples see no shorter feature: a blend crossed within a period
/// turns the velocity without a jerk of its own), the speed that distance takes refined once.
fn first_caps(nodes: &Nodes, limits: &Limits) -> Vec<f64> {
    let n = nodes.len();
    let static_caps: Vec<f64> = (0..n).map(|i| nodes.node(i).cap).collect();
    let mut caps = static_caps.clone();
    for _ in 0..2 {
        let mut next = static_caps.clone();
        let mut j = 0;
        for i in 0..n {
            let reach = 3.0 * limits.period_s * caps[i].sqrt().min(limits.feed_max_mm_s);
            j = j.max(i);
            let (ni, mut nj) = (nodes.node(i), nodes.node(j));
            while j + 1 < n && nj.s - ni.s < reach {
                j += 1;
                nj = nodes.node(j);
            }
            let ds = (nj.s - ni.s).max(reach);
            if ds <= 0.0 {
                continue;
            }
            for a in 0..AXES {
                let Some(jm) = limits.jerk_max_mm_s3[a] else { continue };
                let g = (nj.curv[a] - ni.curv[a]).abs() / ds;
                if g > 0.0 {
                    let cap = (GEOMETRIC_SHARE * jm / g).powf(2.0 / 3.0);
                    next[i] = next[i].min(cap);
                    next[j] = next[j].min(cap);
                }
            }
        }
        caps = next;
    }
    caps
}

/// The accelerations a stretch is planned with, and its window. Where the jerk limit rather
/// than the acceleration limit decides (A^2 / J above the axis's top speed V), the S-curve of
/// least time accelerates at most sqrt(V J): so does the stretch, with the window that gives.
fn stretch_acc(mut work: Vec<Node>, limits: &Limits, caps: &[f64]) -> Option<([f64; AXES], usize)> {
    for (w, &c) in work.iter_mut().zip(caps) {
        w.cap = c;
    }
    let prof = topp::profile(&work, &limits.acc_max_mm_s2);
    let mut acc = limits.acc_max_mm_s2;
    // The window is for the axes that move in the stretch.
    let mut ramps = [0.0; AXES];
    for a in 0..AXES {
        let Some(j) = limits.jerk_max_mm_s3[a] else { continue };
        let top = work.iter().zip(&prof.v).map(|(w, v)| w.tan[a].abs() * v.max(0.0).sqrt()).fold(0.0, f64::max);
        if top > 0.0 {
            acc[a] = acc[a].min((top * j).sqrt());
            ramps[a] = acc[a];
        }
    }
    Some((acc, window(limits, &ramps)?))
}

/// Nodes `a..=b` of the grid, to be planned with caps and accelerations of their own.
fn copy_of(nodes: &Nodes, a: usize, b: usize) -> Vec<Node> {
    (a..=b).map(|i| nodes.node(i)).collect()
}

/// One stretch of the run between exact stops: nodes `a..=b`, at rest at both ends.
struct Stretch<'p, 'a> {
    path: &'p Path<'a>,
    /// The whole grid of the path.
    nodes: &'p Nodes,
    limits: &'p Limits,
    a: usize,
    b: usize,
    m: usize,
    /// The accelerations planned with (at most the limits).
    acc: [f64; AXES],
    /// First-pass speed caps of nodes a..=b.
    caps: &'p [f64],
}

/// What one sample asks of the nodes near it: factors on their speed caps and accelerations.
struct Fix {
    k: usize,
    cap: f64,
    acc: f64,
}

impl Stretch<'_, '_> {
    /// The averaged time law and its samples (from `p0` to `p1`, both exact).
    fn plan(&self, p0: [f64; AXES], p1: [f64; AXES]) -> Option<(Vec<f64>, Vec<[f64; AXES]>)> {
        let mut work = copy_of(self.nodes, self.a, self.b);
        let n = work.len();
        let s_end = work[n - 1].s;
        for (w, &c) in work.iter_mut().zip(self.caps) {
            w.cap = c;
        }
        let mut acc_f = vec![1.0; n];
        for pass in 0..MAX_PASSES {
            let prof = topp::profile_scaled(&work, &self.acc, Some(&acc_f));
            let mut su: Vec<f64> = time_law(&work, &prof, self.limits.period_s).iter().map(|&(_, s)| s).collect();
            su.push(s_end);
            let sf = average(&su, self.m);
            let at = sample::intervals(self.nodes, self.a, self.b, &sf);
            let mut points: Vec<[f64; AXES]> = Vec::with_capacity(sf.len());
            points.push(p0);
            points.par_extend(
                at[1..at.len() - 1].par_iter().with_min_len(4096).map(|&(i, s)| arr(point_at(self.path, i, s))),
            );
            points.push(p1);
            let fixes = self.verify(&sf, &at, &points);
            if fixes.is_empty() {
                return Some((sf, points));
            }
            let used = self.used(&work, &prof);
            self.tighten(&fixes, &su, &prof, &used, &mut work, &mut acc_f);
            if pass >= LOCAL_PASSES {
                for (w, f) in work.iter_mut().zip(acc_f.iter_mut()) {
                    w.cap *= GLOBAL_FACTOR;
                    *f *= GLOBAL_FACTOR;
                }
            }
        }
        None
    }

    /// The share of each node's acceleration limit (as the profile saw it) the profile uses,
    /// over the intervals either side.
    fn used(&self, work: &[Node], prof: &Profile) -> Vec<f64> {
        let n = work.len();
        let mut used = vec![0.0f64; n];
        for i in 0..n - 1 {
            let acc = prof.acc(work, i);
            for (j, v) in [(i, prof.v[i]), (i + 1, prof.v[i + 1])] {
                for a in 0..AXES {
                    let lim = self.acc[a] * ACC_MARGIN;
                    if lim > 0.0 {
                        let x = (work[j].tan[a] * acc + work[j].curv[a] * v).abs() / lim;
                        used[i] = used[i].max(x);
                        used[i + 1] = used[i + 1].max(x);
                    }
                }
            }
        }
        used
    }

    /// The static cap on the squared speed at arc length `s` in interval `i`, linear between
    /// the nodes (as the profile's v is), the stretch's ends (at rest) left out.
    fn static_cap(&self, i: usize, s: f64) -> f64 {
        let (n0, n1) = (self.nodes.node(i), self.nodes.node(i + 1));
        let (c0, c1) = match (i == self.a, i + 1 == self.b) {
            (true, true) => return f64::INFINITY,
            (true, false) => (n1.cap, n1.cap),
            (false, true) => (n0.cap, n0.cap),
            (false, false) => (n0.cap, n1.cap),
        };
        if n1.s <= n0.s {
            return c0.min(c1);
        }
        let x = ((s - n0.s) / (n1.s - n0.s)).clamp(0.0, 1.0);
        c0 + (c1 - c0) * x
    }

    /// The samples against the limits, padded at rest with three samples on either side.
    #[allow(clippy::needless_range_loop)] // axis-indexed, as the limits are
    fn verify(&self, sf: &[f64], at: &[(usize, f64)], points: &[[f64; AXES]]) -> Vec<Fix> {
        let l = self.limits;
        let t = l.period_s;
        let len = points.len();
        let pad = |q: usize| q.saturating_sub(3).min(len - 1);
        let mut fixes = Vec::new();
        for q in 1..len + 6 {
            let k = pad(q);
            let p = |d: usize| &points[pad(q.saturating_sub(d))];
            let s = |d: usize| sf[pad(q.saturating_sub(d))];
            let (x0, x1, x2, x3) = (p(0), p(1), p(2), p(3));
            let d2s = s(0) - 2.0 * s(1) + s(2);
            let d3s = s(0) - 3.0 * s(1) + 3.0 * s(2) - s(3);
            let tan = &self.nodes.node(at[k].0).tan;
            let mut fix = Fix { k, cap: 1.0, acc: 1.0 };
            for a in 0..AXES {
                let vel = (x0[a] - x1[a]).abs() / t;
                if l.vel_max_mm_s[a] > 0.0 && vel > l.vel_max_mm_s[a] {
                    fix.cap = fix.cap.min((TARGET * l.vel_max_mm_s[a] / vel).powi(2));
                }
                let acc = x0[a] - 2.0 * x1[a] + x2[a];
                let ratio = acc.abs() / (t * t) / l.acc_max_mm_s2[a];
                if l.acc_max_mm_s2[a] > 0.0 && ratio > 1.0 {
                    if (tan[a] * d2s).abs() > 0.5 * acc.abs() {
                        fix.acc = fix.acc.min(TARGET / ratio);
                    } else {
                        fix.cap = fix.cap.min(TARGET / ratio);
                    }
                }
                if let Some(jm) = l.jerk_max_mm_s3[a] {
                    let jerk = x0[a] - 3.0 * x1[a] + 3.0 * x2[a] - x3[a];
                    let ratio = jerk.abs() / (t * t * t) / jm;
                    if ratio > 1.0 {
                        if (tan[a] * d3s).abs() > 0.5 * jerk.abs() {
                            fix.acc = fix.acc.min(TARGET / ratio);
                        } else {
                            fix.cap = fix.cap.min((TARGET / ratio).powf(2.0 / 3.0));
                        }
                    }
                }
            }
            if q >= 4 && q - 3 < len {
                // The path speed of the period ending at sample k against the static caps.
                let v2 = ((sf[k] - sf[k - 1]) / t).powi(2);
                let cap = self.static_cap(at[k].0, at[k].1).max(self.static_cap(at[k - 1].0, at[k - 1].1));
                if v2 > cap {
                    fix.cap = fix.cap.min(TARGET * cap / v2);
                }
            }
            if fix.cap < 1.0 || fix.acc < 1.0 {
                fixes.push(fix);
            }
        }
        fixes
    }

    /// Lowers the speed caps and accelerations of the nodes the fixed samples are made of (the
    /// unaveraged samples of their window), relative to what the profile does there now: a
    /// cap below the node's current speed, an acceleration limit below its current use.
    fn tighten(&self, fixes: &[Fix], su: &[f64], prof: &Profile, used: &[f64], work: &mut [Node], acc_f: &mut [f64]) {
        let n = work.len();
        let last = su.len() - 1;
        let mut cap_new = vec![1.0f64; n];
        let mut acc_new = vec![1.0f64; n];
        for f in fixes {
            let lo = su[f.k.saturating_sub(self.m + 3).min(last)];
            let hi = su[f.k.min(last)];
            let i0 = work.partition_point(|nd| nd.s < lo).saturating_sub(1);
            let i1 = work.partition_point(|nd| nd.s <= hi).min(n - 1);
            for i in i0..=i1 {
                cap_new[i] = cap_new[i].min(f.cap);
                acc_new[i] = acc_new[i].min(f.acc);
            }
        }
        for i in 0..n {
            if cap_new[i] < 1.0 {
                work[i].cap = work[i].cap.min(cap_new[i].powf(STEP) * prof.v[i]);
            }
            if acc_new[i] < 1.0 {
                acc_f[i] = acc_f[i].min(acc_new[i].powf(STEP) * used[i].max(0.25 * acc_f[i]));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn averaging_bounds_the_third_difference_and_keeps_the_ends() {
        // Bang-bang second differences +1, -1 (and the stop at the end, in the padding): the
        // average's third difference is at most their spread over m, and the running sums
        // agree with summing each window afresh.
        for (n, ms) in [(40, &[1, 2, 5, 8][..]), (6000, &[700, 1024, 1025, 3000][..])] {
            let h = n / 2;
            let s: Vec<f64> = (0..n)
                .map(|k| if k < h { 0.5 * (k * k) as f64 } else { (h * h) as f64 - 0.5 * ((n - k) * (n - k)) as f64 })
                .collect();
            let padded: Vec<f64> = [s[0], s[0]].into_iter().chain(s.iter().copied()).chain([s[n - 1]; 2]).collect();
            let d2 = padded.windows(3).map(|w| w[2] - 2.0 * w[1] + w[0]);
            let spread = d2.clone().fold(f64::MIN, f64::max) - d2.fold(f64::MAX, f64::min);
            for &m in ms {
                let f = average(&s, m);
                assert_eq!(f.len(), n + m - 1);
                assert_eq!((f[0], f[f.len() - 1]), (s[0], s[n - 1]));
                let worst = f.windows(4).map(|w| (w[3] - 3.0 * w[2] + 3.0 * w[1] - w[0]).abs()).fold(0.0, f64::max);
                // Rounding: a few units in the last place of the largest value.
                let ulps = 1e-14 * s[n - 1];
                assert!(worst <= spread / m as f64 + ulps, "n {n} m {m}: {worst}");
                assert!(f.windows(2).all(|w| w[1] >= w[0] - ulps));
                for k in (1..f.len() - 1).step_by(97) {
                    let direct =
                        (0..m).map(|j| s[(k as isize - j as isize).clamp(0, n as isize - 1) as usize]).sum::<f64>();
                    assert!((f[k] - direct / m as f64).abs() <= 1e-9 * s[n - 1], "n {n} m {m} k {k}");
                }
            }
        }
    }

    #[test]
    fn the_window_makes_the_ramp_keep_the_limit() {
        let mut l = Limits { jerk_max_mm_s3: [Some(1e5), None, None], ..crate::plan::tests::limits() };
        assert_eq!(window(&l, &l.acc_max_mm_s2), Some(30));
        l.jerk_max_mm_s3[1] = Some(1e6);
        assert_eq!(window(&l, &l.acc_max_mm_s2), Some(30));
        l.jerk_max_mm_s3 = [Some(1e9); AXES];
        assert_eq!(window(&l, &l.acc_max_mm_s2), Some(1));
        l.jerk_max_mm_s3[2] = Some(1e-6);
        assert_eq!(window(&l, &l.acc_max_mm_s2), None);
    }
}
