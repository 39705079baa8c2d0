//! The corners of a path: how two moves join (tangent, a stop or a speed cap, or a blend
//! within the corner tolerance), the blends between lines (kept by their corner and
//! directions), the blends with curves, and how far each blend cuts back the moves it joins.

use super::Limits;
use super::path::{MIN_LENGTH_MM, unit};
use crate::AXES;
use crate::geometry::blend::{self, Blend};
use crate::geometry::{Curve, Line, Vec3};
use crate::interp::Move;

/// Joins whose tangents differ by less than this (rad) are tangent: they pass without stop.
const TANGENT_RAD: f64 = 1e-7;
/// Joins up to this angle (rad) are near-tangent: without a corner tolerance they are blended
/// within `KINK_TOLERANCE_MM` (or, where no such blend fits, passed at a speed whose velocity
/// jump fits in one period); beyond it the machine stops exactly.
const NEAR_TANGENT_RAD: f64 = 0.01;
/// The blend of a near-tangent join when the profile asks for exact stops, mm: 0.01 um, a
/// tenth of the last digit written in mm with 4 decimals.
const KINK_TOLERANCE_MM: f64 = 1e-5;
/// Sharper turns than this (rad; reversals and near-reversals) stop exactly even when
/// blending: a blend would double back on itself.
const MAX_BLEND_RAD: f64 = 0.9 * std::f64::consts::PI;
/// Share of the acceleration limit the velocity jump of a near-tangent join may use (the
/// planner keeps `1 - ACC_MARGIN` of every limit free for it).
const JUMP_SHARE: f64 = 0.004;

/// The blend of a corner between two lines (`Blend::new` of these). Kept by its corner and
/// directions, 80 bytes rather than the 144 of its control points: a dense raster has one per
/// step, and the control points are cheap to make again at each evaluation.
pub struct Corner {
    c: Vec3,
    t1: Vec3,
    t2: Vec3,
    h: f64,
}

impl Corner {
    /// The blend with parameter `h` (see `Blend::new`) of the corner where `l1` meets `l2`.
    pub fn between(l1: &Line, l2: &Line, h: f64) -> Corner {
        Corner { c: l1.p1, t1: unit(l1.p1 - l1.p0), t2: unit(l2.p1 - l2.p0), h }
    }

    #[inline]
    pub fn blend(&self) -> Blend {
        Blend::new(self.c, self.t1, self.t2, self.h)
    }
}

pub enum Join {
    Tangent,
    /// Cap on the squared speed through the join.
    Cap(f64),
    /// Blend between two lines with parameter `a` (see `Blend::new`).
    Blend(f64),
    /// Blend of a corner with an arc or a spline on either side.
    Curved(Box<Curved>),
}

/// The blend of a corner between curves, and where it leaves and joins them.
pub struct Curved {
    pub blend: Blend,
    /// The parameter of the incoming curve where the blend leaves it, and of the outgoing
    /// curve where the blend joins it.
    u_prev: f64,
    u_next: f64,
    /// The arc lengths cut off the incoming curve's end and the outgoing curve's start, mm.
    d_prev: f64,
    d_next: f64,
}

fn end_tangent(c: &Curve, at_end: bool) -> Vec3 {
    let (a, b) = c.domain();
    let d = c.derivs(if at_end { b } else { a });
    if d.d1.norm() > 0.0 {
        return unit(d.d1);
    }
    // A degenerate end derivative (repeated control points): step a little inside.
    let u = if at_end { b - 1e-9 * (b - a) } else { a + 1e-9 * (b - a) };
    unit(c.derivs(u).d1)
}

pub fn classify(prev: &Move, next: &Move, limits: &Limits) -> Join {
    let (t1, t2) = (end_tangent(&prev.curve, true), end_tangent(&next.curve, false));
    let gap = t2 - t1;
    let angle = 2.0 * (0.5 * gap.norm()).min(1.0).asin();
    if angle <= TANGENT_RAD {
        return Join::Tangent;
    }
    // Without a corner tolerance, a near-tangent join (the rounding of CAM end points) is
    // still blended, within a tolerance far below any written digit.
    let tol = if limits.corner_tolerance_mm > 0.0 {
        limits.corner_tolerance_mm
    } else if angle <= NEAR_TANGENT_RAD {
        KINK_TOLERANCE_MM
    } else {
        0.0
    };
    if let (Curve::Line(l1), Curve::Line(l2)) = (&prev.curve, &next.curve)
        && tol > 0.0
        && angle < MAX_BLEND_RAD
    {
        // Each line gives at most half its length to the blend at either end.
        let reach = 2.0 * blend::REACH;
        let h = Blend::a_for_tolerance(t1, t2, tol).min(l1.length() / reach).min(l2.length() / reach);
        return Join::Blend(h);
    }
    if tol > 0.0
        && angle < MAX_BLEND_RAD
        && let Some(c) = curved_blend(&prev.curve, &next.curve, t1, t2, tol)
    {
        return Join::Curved(Box::new(c));
    }
    if angle > NEAR_TANGENT_RAD {
        return Join::Cap(0.0);
    }
    // v |t2_a - t1_a| / T <= share * A_a: the velocity jump, spread over one period.
    let mut cap = f64::INFINITY;
    for a in 0..AXES {
        let g = gap[a].abs();
        if g > 0.0 {
            cap = cap.min(JUMP_SHARE * limits.acc_max_mm_s2[a] * limits.period_s / g);
        }
    }
    Join::Cap(cap * cap)
}

/// The parameter of `c` (of arc length `len`) at arc length `d` from its start (`from_end`:
/// from its end), for `d` within `len`: Newton's method on the length, kept inside a
/// bisection bracket.
fn param_at_distance(c: &Curve, len: f64, d: f64, from_end: bool) -> f64 {
    let (a, b) = c.domain();
    let tol = 1e-12 * (1.0 + d);
    let (mut lo, mut hi) = (a, b);
    let len = len.max(1e-300);
    let mut u = if from_end { b - (b - a) * d / len } else { a + (b - a) * d / len };
    for _ in 0..60 {
        u = u.clamp(lo, hi);
        let len = if from_end { c.length_between(u, b, 1e-3 * tol) } else { c.length_between(a, u, 1e-3 * tol) };
        let err = len - d;
        if err.abs() <= tol {
            break;
        }
        // The length grows with u from the start, shrinks with u from the end.
        if (err > 0.0) != from_end {
            hi = u;
        } else {
            lo = u;
        }
        let speed = c.derivs(u).d1.norm();
        let step = if from_end { err / speed } else { -err / speed };
        let next = u + step;
        u = if speed > 0.0 && next > lo && next < hi { next } else { 0.5 * (lo + hi) };
    }
    u
}

/// The blend of the corner where `prev` ends and `next` starts (unit tangents `t1`, `t2`
/// there), when either is not a line: both curves are cut back by a length chosen as for two
/// lines (then shortened while the blend cuts the corner by more than `tol` or is not regular)
/// and joined by the quintic with their positions, tangents and curvatures at the cuts.
fn curved_blend(prev: &Curve, next: &Curve, t1: Vec3, t2: Vec3, tol: f64) -> Option<Curved> {
    let corner = prev.end_point();
    let (l1, l2) = (prev.length(), next.length());
    let (_, b1) = prev.domain();
    let (a2, _) = next.domain();
    let k1 = prev.derivs(b1).arc_length_derivs().1.norm();
    let k2 = next.derivs(a2).arc_length_derivs().1.norm();
    let mut d = (blend::REACH * Blend::a_for_tolerance(t1, t2, tol)).min(0.5 * l1).min(0.5 * l2);
    // Within a small turn of either curve: the blend replaces a nearly straight stretch.
    let kappa = k1.max(k2);
    if kappa > 0.0 {
        d = d.min(0.25 / kappa);
    }
    let attempt = |d: f64| {
        let u_prev = param_at_distance(prev, l1, d, true);
        let u_next = param_at_distance(next, l2, d, false);
        let (dp, dn) = (prev.derivs(u_prev), next.derivs(u_next));
        let ((ta, ka), (tb, kb)) = (dp.arc_length_derivs(), dn.arc_length_derivs());
        let scale = 2.0 * d;
        let bl = Blend::hermite(dp.p, ta, ka, dn.p, tb, kb, scale);
        let (cut, speed) = bl.nearest_and_min_speed(corner, scale);
        (cut <= tol && speed > 0.2).then_some(Curved { blend: bl, u_prev, u_next, d_prev: d, d_next: d })
    };
    // The first length that works, shortening by 0.7; then the longest one found by
    // bisection below the one that failed (a longer blend is a faster corner).
    let mut failed = None;
    for _ in 0..40 {
        if d <= MIN_LENGTH_MM {
            return None;
        }
        if let Some(mut best) = attempt(d) {
            if let Some(mut hi) = failed {
                let mut lo = d;
                for _ in 0..8 {
                    let mid = 0.5 * (lo + hi);
                    match attempt(mid) {
                        Some(c) => (best, lo) = (c, mid),
                        None => hi = mid,
                    }
                }
            }
            return Some(best);
        }
        failed = Some(d);
        d *= 0.7;
    }
    None
}

/// What a corner blend cuts off the move before it (`before_join`) or after it: the length,
/// and the parameter where the move now ends or starts.
pub fn cut_of(join: &Join, before_join: bool) -> Option<(f64, f64)> {
    match join {
        Join::Blend(a) => Some((blend::REACH * a, f64::NAN)),
        Join::Curved(c) if before_join => Some((c.d_prev, c.u_prev)),
        Join::Curved(c) => Some((c.d_next, c.u_next)),
        _ => None,
    }
}
