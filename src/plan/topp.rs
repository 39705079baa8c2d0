//! The feed profile by phase-plane reachability (TOPP-RA): on the arc-length grid, the squared
//! path speed v = sdot^2 at the nodes and a constant path acceleration sddot on each interval.
//! A backward pass computes the largest v from which the end can still be reached at rest, a
//! forward pass then takes the largest acceleration that stays inside that set.
//!
//! Each axis's acceleration x_a'(s) sddot + x_a''(s) v (tangential and centripetal together)
//! is bounded exactly at both ends of every interval, the end's v being v_i + 2 ds sddot, so the
//! constraints are linear in (sddot, v_i) and each is a band sddot in [-c + d v, c + d v].

use super::grid::Grid;
use super::path::{ACC_MARGIN, Node};
use crate::AXES;

/// The profile: v at every node (sddot on every interval follows from it, [`Profile::acc`]).
pub struct Profile {
    pub v: Vec<f64>,
}

impl Profile {
    /// sddot on the interval from node `i` (0 on a join).
    #[inline]
    pub fn acc<G: Grid + ?Sized>(&self, nodes: &G, i: usize) -> f64 {
        let (n0, n1) = (&nodes.node(i), &nodes.node(i + 1));
        if is_join(n0, n1) {
            return 0.0;
        }
        let ds2 = 2.0 * (n1.s - n0.s);
        (self.v[i + 1] - self.v[i]) / ds2
    }
}

/// The bands of one interval and the cap on v_i they imply.
struct Bands {
    c: [f64; 2 * AXES],
    d: [f64; 2 * AXES],
    n: usize,
    cap: f64,
}

fn bands(n0: &Node, n1: &Node, acc: &[f64; AXES]) -> Bands {
    let mut b = band_lines(n0, n1, acc);
    for j in 0..b.n {
        for k in 0..b.n {
            if b.d[j] > b.d[k] {
                b.cap = b.cap.min((b.c[j] + b.c[k]) / (b.d[j] - b.d[k]));
            }
        }
    }
    b
}

/// The bands alone, with the cap from the axes whose tangent vanishes only (the forward pass
/// does not need the cap the bands imply).
fn band_lines(n0: &Node, n1: &Node, acc: &[f64; AXES]) -> Bands {
    let ds = n1.s - n0.s;
    let mut b = Bands { c: [0.0; 2 * AXES], d: [0.0; 2 * AXES], n: 0, cap: f64::INFINITY };
    for (a, &acc_a) in acc.iter().enumerate() {
        for (p, q) in [(n0.tan[a], n0.curv[a]), (n1.tan[a] + 2.0 * ds * n1.curv[a], n1.curv[a])] {
            if p.abs() <= 1e-12 {
                if q != 0.0 {
                    b.cap = b.cap.min(acc_a / q.abs());
                }
                continue;
            }
            b.c[b.n] = acc_a / p.abs();
            b.d[b.n] = -q / p;
            b.n += 1;
        }
    }
    b
}

/// A zero-length interval joins two pieces at the same point: v passes unchanged.
fn is_join(n0: &Node, n1: &Node) -> bool {
    n0.piece != n1.piece || n1.s <= n0.s
}

pub fn profile<G: Grid + Sync + ?Sized>(nodes: &G, acc_max: &[f64; AXES]) -> Profile {
    profile_scaled(nodes, acc_max, None)
}

/// The profile with the acceleration limits of each interval scaled by the smaller of its two
/// nodes' factors in `scale` (the jerk-limited planner lowers them where jerk needs it);
/// `None` is [`profile`] exactly.
///
/// Each pass is a recurrence along the grid, but most of an interval's work (its bands, the
/// cap they imply, a dozen divisions) does not depend on it: that part is computed for the
/// next `CHUNK` intervals on the other thread while the recurrence runs through the current
/// ones, the same operations in the same order as one pass would do them (the same bits).
pub fn profile_scaled<G: Grid + Sync + ?Sized>(nodes: &G, acc_max: &[f64; AXES], scale: Option<&[f64]>) -> Profile {
    let acc: [f64; AXES] = std::array::from_fn(|a| acc_max[a] * ACC_MARGIN);
    let acc_of = |i: usize| match scale {
        None => acc,
        Some(f) => {
            let f = f[i].min(f[i + 1]);
            std::array::from_fn(|a| acc[a] * f)
        }
    };
    let n = nodes.len();
    let mut k = vec![0.0; n];
    if n == 0 {
        return Profile { v: k };
    }
    k[n - 1] = nodes.node(n - 1).cap.max(0.0);
    // Backward: interval i's bound k[i] from k[i + 1].
    let back = |i: usize| {
        let (n0, n1) = (&nodes.node(i), &nodes.node(i + 1));
        if is_join(n0, n1) {
            return Back { join: true, ub: n0.cap, n: 0, a: [0.0; 2 * AXES], k1: [0.0; 2 * AXES] };
        }
        let ds2 = 2.0 * (n1.s - n0.s);
        let b = bands(n0, n1, &acc_of(i));
        let mut out = Back { join: false, ub: n0.cap.min(b.cap), n: b.n, a: [0.0; 2 * AXES], k1: [0.0; 2 * AXES] };
        for j in 0..b.n {
            let k1 = 1.0 + ds2 * b.d[j];
            out.k1[j] = k1;
            // k1 < 0: the bound does not depend on k[i + 1] (kept in its place in the order).
            out.a[j] = if k1 < 0.0 { ds2 * b.c[j] / -k1 } else { ds2 * b.c[j] };
        }
        out
    };
    let intervals = n - 1;
    let chunks: Vec<std::ops::Range<usize>> =
        (0..intervals.div_ceil(CHUNK)).map(|c| c * CHUNK..((c + 1) * CHUNK).min(intervals)).collect();
    let chunks_back: Vec<std::ops::Range<usize>> = chunks.iter().rev().cloned().collect();
    pipelined(&chunks_back, &back, |range, pre: &[Back]| {
        for i in range.clone().rev() {
            let p = &pre[i - range.start];
            if p.join {
                k[i] = p.ub.min(k[i + 1]);
                continue;
            }
            let mut ub = p.ub;
            for j in 0..p.n {
                let k1 = p.k1[j];
                if k1 > 0.0 {
                    // Decelerating as hard as allowed must still land inside the next set.
                    ub = ub.min((k[i + 1] + p.a[j]) / k1);
                } else if k1 < 0.0 {
                    // Accelerating as little as allowed must not drive v below zero.
                    ub = ub.min(p.a[j]);
                }
            }
            k[i] = ub.max(0.0);
        }
    });
    // The forward pass overwrites the bound k[i + 1] with v[i + 1] once it has read it.
    let mut v = k;
    let fwd = |i: usize| {
        let (n0, n1) = (&nodes.node(i), &nodes.node(i + 1));
        if is_join(n0, n1) {
            return Fwd { join: true, ds2: 0.0, n: 0, c: [0.0; 2 * AXES], d: [0.0; 2 * AXES] };
        }
        let ds2 = 2.0 * (n1.s - n0.s);
        let b = band_lines(n0, n1, &acc_of(i));
        Fwd { join: false, ds2, n: b.n, c: b.c, d: b.d }
    };
    pipelined(&chunks, &fwd, |range, pre: &[Fwd]| {
        for i in range.clone() {
            let p = &pre[i - range.start];
            if p.join {
                v[i + 1] = v[i].min(v[i + 1]);
                continue;
            }
            let mut hi = f64::INFINITY;
            for j in 0..p.n {
                hi = hi.min(p.c[j] + p.d[j] * v[i]);
            }
            let u = hi.min((v[i + 1] - v[i]) / p.ds2);
            v[i + 1] = (v[i] + p.ds2 * u).max(0.0);
        }
    });
    Profile { v }
}

/// Intervals whose independent part a pass computes ahead of its recurrence.
const CHUNK: usize = 4096;

/// What the backward pass needs of an interval besides k[i + 1]: the node's cap with the
/// bands' (or the node's cap alone on a join), and per band its k1 and either ds2 c (k1 > 0)
/// or the bound it sets by itself (k1 < 0).
#[derive(Clone, Copy)]
struct Back {
    join: bool,
    ub: f64,
    n: usize,
    a: [f64; 2 * AXES],
    k1: [f64; 2 * AXES],
}

/// What the forward pass needs of an interval besides v[i] and v[i + 1].
#[derive(Clone, Copy)]
struct Fwd {
    join: bool,
    ds2: f64,
    n: usize,
    c: [f64; 2 * AXES],
    d: [f64; 2 * AXES],
}

/// Runs `serial` over `chunks` in order, each with the values `pre` gives for its intervals,
/// computing the next chunk's values (in parallel) while `serial` runs through the current one.
fn pipelined<T: Send + Sync + Copy>(
    chunks: &[std::ops::Range<usize>],
    pre: &(impl Fn(usize) -> T + Sync),
    mut serial: impl FnMut(std::ops::Range<usize>, &[T]) + Send,
) {
    use rayon::prelude::*;
    let compute = |r: &std::ops::Range<usize>, out: &mut Vec<T>| {
        out.clear();
        out.par_extend(r.clone().into_par_iter().with_min_len(512).map(pre));
    };
    let (mut now, mut next) = (Vec::with_capacity(CHUNK), Vec::with_capacity(CHUNK));
    let Some(first) = chunks.first() else {
        return;
    };
    compute(first, &mut now);
    for (c, range) in chunks.iter().enumerate() {
        match chunks.get(c + 1) {
            Some(r) => {
                rayon::join(|| serial(range.clone(), &now), || compute(r, &mut next));
            }
            None => serial(range.clone(), &now),
        }
        std::mem::swap(&mut now, &mut next);
    }
}
