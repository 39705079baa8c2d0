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
        let (n0, n1) = (&nodes[i], &nodes[i + 1]);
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

pub fn profile<G: Grid + ?Sized>(nodes: &G, acc_max: &[f64; AXES]) -> Profile {
    profile_scaled(nodes, acc_max, None)
}

/// The profile with the acceleration limits of each interval scaled by the smaller of its two
/// nodes' factors in `scale` (the jerk-limited planner lowers them where jerk needs it);
/// `None` is [`profile`] exactly.
pub fn profile_scaled<G: Grid + ?Sized>(nodes: &G, acc_max: &[f64; AXES], scale: Option<&[f64]>) -> Profile {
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
    k[n - 1] = nodes[n - 1].cap.max(0.0);
    for i in (0..n - 1).rev() {
        let (n0, n1) = (&nodes[i], &nodes[i + 1]);
        if is_join(n0, n1) {
            k[i] = n0.cap.min(k[i + 1]);
            continue;
        }
        let ds2 = 2.0 * (n1.s - n0.s);
        let b = bands(n0, n1, &acc_of(i));
        let mut ub = n0.cap.min(b.cap);
        for j in 0..b.n {
            let k1 = 1.0 + ds2 * b.d[j];
            if k1 > 0.0 {
                // Decelerating as hard as allowed must still land inside the next set.
                ub = ub.min((k[i + 1] + ds2 * b.c[j]) / k1);
            } else if k1 < 0.0 {
                // Accelerating as little as allowed must not drive v below zero.
                ub = ub.min(ds2 * b.c[j] / -k1);
            }
        }
        k[i] = ub.max(0.0);
    }
    // The forward pass overwrites the bound k[i + 1] with v[i + 1] once it has read it.
    let mut v = k;
    for i in 0..n - 1 {
        let (n0, n1) = (&nodes[i], &nodes[i + 1]);
        if is_join(n0, n1) {
            v[i + 1] = v[i].min(v[i + 1]);
            continue;
        }
        let ds2 = 2.0 * (n1.s - n0.s);
        let b = band_lines(n0, n1, &acc_of(i));
        let mut hi = f64::INFINITY;
        for j in 0..b.n {
            hi = hi.min(b.c[j] + b.d[j] * v[i]);
        }
        let u = hi.min((v[i + 1] - v[i]) / ds2);
        v[i + 1] = (v[i] + ds2 * u).max(0.0);
    }
    Profile { v }
}
