//! The path of one run of feed moves as pieces (the programmed curves, lines and curves cut
//! back by corner blends, and the blends) and its arc-length grid: at each node the unit
//! tangent and curvature vector (the path's first and second derivatives in arc length), the
//! curve parameter and du/ds for the s -> u map, and the static cap on the squared path speed.
//! A long run's grid is built in two halves at once and kept as the two vectors (`Halves`).

use super::Limits;
use crate::AXES;
use crate::geometry::blend::{self, Blend};
use crate::geometry::{Curve, Derivs, Line, Vec3};
use crate::interp::{Feed, Move};

/// Shorter moves are skipped (they take no time and have no direction), mm.
const MIN_LENGTH_MM: f64 = 1e-9;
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
/// The planner keeps per-axis accelerations within this share of the limit (the rest absorbs
/// the grid's discretisation and the velocity jumps of near-tangent joins).
pub const ACC_MARGIN: f64 = 0.995;
/// Largest tangent turn between grid nodes on a curve, rad.
const TURN_PER_NODE: f64 = 0.1;
/// Least grid steps on a blend between curves.
const BLEND_STEPS: f64 = 16.0;
/// Grid steps per period of travel at the speed the curve allows.
const NODES_PER_PERIOD: f64 = 2.0;

pub enum Piece<'a> {
    Curve(&'a Curve),
    /// A programmed curve cut short by the blends of its corners: its parameters [u0, u1].
    Sub(&'a Curve, f64, f64),
    Line(Line),
    /// The blend of a corner between two lines (`Blend::new` of these; kept by its corner and
    /// directions, 80 bytes rather than the 144 of its control points: a dense raster has one
    /// per step).
    Corner {
        c: Vec3,
        t1: Vec3,
        t2: Vec3,
        h: f64,
    },
    /// The blend of a corner with an arc or a spline on either side.
    Blend(Box<Blend>),
}

impl Piece<'_> {
    pub fn domain(&self) -> (f64, f64) {
        match self {
            Piece::Curve(c) => c.domain(),
            Piece::Sub(_, u0, u1) => (*u0, *u1),
            _ => (0.0, 1.0),
        }
    }
    pub fn point(&self, u: f64) -> Vec3 {
        match self {
            Piece::Curve(c) | Piece::Sub(c, ..) => c.point(u),
            Piece::Line(l) => l.point(u),
            Piece::Corner { c, t1, t2, h } => Blend::new(*c, *t1, *t2, *h).point(u),
            Piece::Blend(b) => b.point(u),
        }
    }
    fn derivs(&self, u: f64) -> Derivs {
        match self {
            Piece::Curve(c) | Piece::Sub(c, ..) => c.derivs(u),
            Piece::Line(l) => l.derivs(u),
            Piece::Corner { c, t1, t2, h } => Blend::new(*c, *t1, *t2, *h).derivs(u),
            Piece::Blend(b) => b.derivs(u),
        }
    }
    fn is_line(&self) -> bool {
        matches!(self, Piece::Line(_) | Piece::Curve(Curve::Line(_)))
    }
}

/// One grid node.
#[derive(Clone, Copy, Debug, Default)]
pub struct Node {
    /// Arc length from the run's start, mm.
    pub s: f64,
    /// Curve parameter of the piece the node belongs to, and du/ds there.
    pub u: f64,
    pub m: f64,
    /// d2u/ds2, for the quintic Hermite s -> u map.
    pub k: f64,
    pub piece: u32,
    /// dx/ds and d2x/ds2.
    pub tan: [f64; AXES],
    pub curv: [f64; AXES],
    /// Static cap on the squared path speed: feed, axis velocities, chord error, joins.
    pub cap: f64,
}

/// The path of a run of moves and its grid.
pub struct Path<'a> {
    pub pieces: Halves<Piece<'a>>,
    pub nodes: Halves<Node>,
    /// For each move of the run, the arc length where it ends (at a blended corner: the
    /// blend's midpoint, nearest the corner).
    pub move_end_s: Vec<f64>,
}

enum Join {
    Tangent,
    /// Cap on the squared speed through the join.
    Cap(f64),
    /// Blend between two lines with parameter `a` (see `Blend::new`).
    Blend(f64),
    /// Blend of a corner with an arc or a spline on either side.
    Curved(Box<Curved>),
}

/// The blend of a corner between curves, and where it leaves and joins them.
struct Curved {
    blend: Blend,
    /// The parameter of the incoming curve where the blend leaves it, and of the outgoing
    /// curve where the blend joins it.
    u_prev: f64,
    u_next: f64,
    /// The arc lengths cut off the incoming curve's end and the outgoing curve's start, mm.
    d_prev: f64,
    d_next: f64,
}

fn feed_mm_s(m: &Move, limits: &Limits) -> f64 {
    match m.feed {
        Feed::Rate { mm_s } => mm_s.min(limits.feed_max_mm_s),
        // Timed moves are not planned; the feed only sets the grid's spacing.
        Feed::InverseTime { .. } => limits.feed_max_mm_s,
    }
}

fn unit(v: Vec3) -> Vec3 {
    let n = v.norm();
    if n > 0.0 { v / n } else { v }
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

fn classify(prev: &Move, next: &Move, limits: &Limits) -> Join {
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

/// Builds the pieces and grid of a run of moves (all under `Feed::Rate` or all timed).
pub fn build<'a>(moves: &'a [Move], limits: &Limits, blend: bool, split: bool) -> Path<'a> {
    build_in(moves, limits, blend, if split { PARALLEL_FROM_MOVES } else { usize::MAX })
}

/// [`build`], in two halves from `parallel_from` live moves.
fn build_in<'a>(moves: &'a [Move], limits: &Limits, blend: bool, parallel_from: usize) -> Path<'a> {
    let live: Vec<usize> = (0..moves.len()).filter(|&j| !moves[j].curve.is_point(MIN_LENGTH_MM)).collect();
    let joins: Vec<Join> = live
        .windows(2)
        .map(|w| {
            let j = classify(&moves[w[0]], &moves[w[1]], limits);
            match j {
                Join::Blend(_) | Join::Curved(_) if !blend => Join::Cap(0.0),
                Join::Cap(_) if !blend => Join::Tangent,
                j => j,
            }
        })
        .collect();
    let n = live.len();
    if n < parallel_from.max(2) {
        let part = build_part(moves, &live, &joins, 0..n, limits, n);
        let mut path = Path {
            pieces: Halves::one(part.path.pieces),
            nodes: Halves::one(part.path.nodes),
            move_end_s: part.path.move_end_s,
        };
        finish_path(&mut path);
        return path;
    }
    // Two halves at once, kept as they are built (copying the second after the first would
    // touch its memory twice); the second's arc lengths and piece indices are shifted, and
    // the join caps carried across (a fixed cut: the same bits on any machine).
    let mid = n / 2;
    let (first, mut second) = rayon::join(
        || build_part(moves, &live, &joins, 0..mid, limits, mid),
        || build_part(moves, &live, &joins, mid..n, limits, n - mid),
    );
    let (mut head, tail) = (first.path, &mut second.path);
    let (s0, i0) = (first.end_s, head.pieces.len() as u32);
    if second.back_cap < f64::INFINITY
        && let Some(last) = head.nodes.last_mut()
    {
        last.cap = last.cap.min(second.back_cap);
    }
    for node in &mut tail.nodes {
        node.s += s0;
        node.piece += i0;
    }
    if let Some(i) = second.takes_pending_at {
        let node = &mut tail.nodes[i];
        node.cap = node.cap.min(first.pending_out.unwrap_or(f64::INFINITY));
    }
    for (e, &f) in head.move_end_s.iter_mut().zip(&tail.move_end_s) {
        if !f.is_nan() {
            *e = f + s0;
        }
    }
    let mut path = Path {
        pieces: Halves { head: head.pieces, tail: std::mem::take(&mut tail.pieces) },
        nodes: Halves { head: head.nodes, tail: std::mem::take(&mut tail.nodes) },
        move_end_s: head.move_end_s,
    };
    finish_path(&mut path);
    path
}

/// Live moves from which a run's grid is built in two halves at once.
const PARALLEL_FROM_MOVES: usize = 16_384;

/// The grid of some consecutive live moves, built on its own from arc length 0.
struct Part<'a> {
    /// `move_end_s` is NaN for the moves of the other parts.
    path: Built<'a>,
    end_s: f64,
    /// The node whose cap still takes the join cap pending from the part before.
    takes_pending_at: Option<usize>,
    /// The join cap left pending at the end; `None`: the one from before passes through.
    pending_out: Option<f64>,
    /// A join cap for the last node of the part before (a join met before any node here).
    back_cap: f64,
}

/// The part of the grid of the live moves `ks` (indices into `live`; `joins[k]` is the join
/// after live move k), its vectors sized for `room` moves.
fn build_part<'a>(
    moves: &'a [Move],
    live: &[usize],
    joins: &[Join],
    ks: std::ops::Range<usize>,
    limits: &Limits,
    room: usize,
) -> Part<'a> {
    let path = Built {
        pieces: Vec::with_capacity(2 * room),
        nodes: Vec::with_capacity(6 * room),
        move_end_s: vec![f64::NAN; moves.len()],
    };
    let mut part = Part { path, end_s: 0.0, takes_pending_at: None, pending_out: None, back_cap: f64::INFINITY };
    let path = &mut part.path;
    let mut s = 0.0;
    // A join's cap, for the first node of the next piece; `None` while it is the one pending
    // from the part before.
    let mut pending: Option<f64> = None;
    for k in ks {
        let j = live[k];
        let mv = &moves[j];
        let feed = feed_mm_s(mv, limits);
        // What the corner blends cut off the move's start and end: (length, parameter).
        let cut_before = if k > 0 { cut_of(&joins[k - 1], false) } else { None };
        let cut_after = joins.get(k).and_then(|jn| cut_of(jn, true));
        let (a, b) = mv.curve.domain();
        let piece = match &mv.curve {
            Curve::Line(l) if cut_before.is_some() || cut_after.is_some() => {
                let d = unit(l.p1 - l.p0);
                let (d0, d1) = (cut_before.map_or(0.0, |c| c.0), cut_after.map_or(0.0, |c| c.0));
                Piece::Line(Line { p0: l.p0 + d * d0, p1: l.p1 - d * d1 })
            }
            c if cut_before.is_some() || cut_after.is_some() => {
                Piece::Sub(c, cut_before.map_or(a, |c| c.1), cut_after.map_or(b, |c| c.1))
            }
            c => Piece::Curve(c),
        };
        let blended = cut_before.is_some() || cut_after.is_some();
        if !matches!(&piece, Piece::Line(l) if l.length() <= MIN_LENGTH_MM * 1e-3) {
            if pending.is_none() {
                part.takes_pending_at = Some(path.nodes.len());
            }
            // A line that runs into a blend has room to move on a single grid step.
            let steps = if blended { 1 } else { 2 };
            s = add_piece(path, piece, s, feed, limits, pending.unwrap_or(f64::INFINITY), steps);
            pending = Some(f64::INFINITY);
        }
        path.move_end_s[j] = s;
        match joins.get(k) {
            Some(Join::Blend(a)) => {
                let next = &moves[live[k + 1]];
                let (Curve::Line(l1), Curve::Line(l2)) = (&mv.curve, &next.curve) else { unreachable!() };
                let corner = Piece::Corner { c: l1.p1, t1: unit(l1.p1 - l1.p0), t2: unit(l2.p1 - l2.p0), h: *a };
                let f = feed.min(feed_mm_s(next, limits));
                let s0 = s;
                s = add_piece(path, corner, s, f, limits, f64::INFINITY, 2);
                // The blend is symmetric: its midpoint, nearest the corner, is halfway along.
                path.move_end_s[j] = 0.5 * (s0 + s);
            }
            Some(Join::Curved(c)) => {
                let f = feed.min(feed_mm_s(&moves[live[k + 1]], limits));
                let s0 = s;
                s = add_piece(path, Piece::Blend(Box::new(c.blend.clone())), s, f, limits, f64::INFINITY, 2);
                // The blend's nearest approach to the corner, for the move's end.
                path.move_end_s[j] = 0.5 * (s0 + s);
            }
            Some(Join::Cap(c)) => {
                match path.nodes.last_mut() {
                    Some(last) => last.cap = last.cap.min(*c),
                    None => part.back_cap = part.back_cap.min(*c),
                }
                pending = Some(*c);
            }
            _ => {}
        }
    }
    part.end_s = s;
    part.pending_out = pending;
    part
}

/// The run starts and ends at rest; a move that adds no piece ends where the one before ends.
fn finish_path(path: &mut Path) {
    if let Some(first) = path.nodes.first_mut() {
        first.cap = 0.0;
    }
    if let Some(last) = path.nodes.last_mut() {
        last.cap = 0.0;
    }
    let mut prev = 0.0;
    for e in &mut path.move_end_s {
        if e.is_nan() {
            *e = prev;
        }
        prev = *e;
    }
}

/// A grid under construction: pieces, nodes, and where each move ends (NaN until known).
struct Built<'a> {
    pieces: Vec<Piece<'a>>,
    nodes: Vec<Node>,
    move_end_s: Vec<f64>,
}

/// A sequence kept as the two vectors it was built in, indexed as one.
pub struct Halves<T> {
    head: Vec<T>,
    tail: Vec<T>,
}

impl<T> Halves<T> {
    fn one(head: Vec<T>) -> Self {
        Halves { head, tail: Vec::new() }
    }

    pub fn len(&self) -> usize {
        self.head.len() + self.tail.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    pub fn get(&self, i: usize) -> Option<&T> {
        if i < self.head.len() { self.head.get(i) } else { self.tail.get(i - self.head.len()) }
    }

    fn first_mut(&mut self) -> Option<&mut T> {
        if self.head.is_empty() { self.tail.first_mut() } else { self.head.first_mut() }
    }

    fn last_mut(&mut self) -> Option<&mut T> {
        if self.tail.is_empty() { self.head.last_mut() } else { self.tail.last_mut() }
    }

    /// The whole as one slice, when it was built in one piece (`build` without `split`).
    pub fn flat(&self) -> Option<&[T]> {
        self.tail.is_empty().then_some(&self.head[..])
    }
}

impl<T> std::ops::Index<usize> for Halves<T> {
    type Output = T;

    #[inline]
    fn index(&self, i: usize) -> &T {
        let h = self.head.len();
        if i < h { &self.head[i] } else { &self.tail[i - h] }
    }
}

/// The nodes of a grid, however they are stored.
pub trait Grid: std::ops::Index<usize, Output = Node> {
    fn len(&self) -> usize;
}

impl Grid for [Node] {
    fn len(&self) -> usize {
        <[Node]>::len(self)
    }
}

impl Grid for Vec<Node> {
    fn len(&self) -> usize {
        Vec::len(self)
    }
}

impl Grid for Halves<Node> {
    fn len(&self) -> usize {
        Halves::len(self)
    }
}

/// What a corner blend cuts off the move before it (`before_join`) or after it: the length,
/// and the parameter where the move now ends or starts.
fn cut_of(join: &Join, before_join: bool) -> Option<(f64, f64)> {
    match join {
        Join::Blend(a) => Some((blend::REACH * a, f64::NAN)),
        Join::Curved(c) if before_join => Some((c.d_prev, c.u_prev)),
        Join::Curved(c) => Some((c.d_next, c.u_next)),
        _ => None,
    }
}

/// Appends the grid of one piece starting at arc length `s0`, its first node capped at
/// `first_cap`, with at least `min_steps` steps on a line (two, so that a line between two
/// stops has a node between them that may move); returns its end's arc length.
fn add_piece<'a>(
    path: &mut Built<'a>,
    piece: Piece<'a>,
    s0: f64,
    feed: f64,
    limits: &Limits,
    first_cap: f64,
    min_steps: usize,
) -> f64 {
    let index = path.pieces.len() as u32;
    let first = path.nodes.len();
    let (a, b) = piece.domain();
    let h_max = (feed * limits.period_s / NODES_PER_PERIOD).max(1e-6);
    let end_s = if piece.is_line() {
        let d = piece.derivs(a);
        let len = d.d1.norm();
        let n = ((len / h_max).ceil() as usize).max(min_steps);
        // On a line every node has the same derivatives: only u and s differ.
        let template = make_node(&piece, index, a, s0, feed, limits, Some(&d));
        for i in 0..=n {
            let u = if i == n { b } else { a + (b - a) * i as f64 / n as f64 };
            path.nodes.push(Node { u, s: s0 + len * (u - a) / (b - a), ..template });
        }
        s0 + len
    } else {
        // A blend between curves turns its curvature from one side's to the other's within
        // a short length: a finer grid there (the limits hold at the nodes).
        let h_max = match &piece {
            Piece::Blend(b) => h_max.min(b.length() / BLEND_STEPS),
            _ => h_max,
        };
        march(path, &piece, index, a, b, s0, feed, h_max, limits)
    };
    path.nodes[first].cap = path.nodes[first].cap.min(first_cap);
    path.pieces.push(piece);
    end_s
}

#[allow(clippy::too_many_arguments)]
fn march(
    path: &mut Built,
    piece: &Piece,
    index: u32,
    a: f64,
    b: f64,
    s0: f64,
    feed: f64,
    h_max: f64,
    limits: &Limits,
) -> f64 {
    let first = path.nodes.len();
    let acc_hi = limits.acc_max_mm_s2.iter().cloned().fold(0.0, f64::max);
    let (mut u, mut s) = (a, s0);
    path.nodes.push(make_node(piece, index, a, s0, feed, limits, None));
    // The step wanted where the curvature is `kappa`: a fraction of a period's travel at the
    // speed the curve allows, and a small turn of the tangent.
    let target = |kappa: f64| {
        let mut v_est = feed;
        if kappa > 0.0 {
            v_est = v_est
                .min((2.0 * acc_hi / kappa).sqrt())
                .min((8.0 * limits.chord_error_mm / kappa).sqrt() / limits.period_s);
        }
        let mut h = (v_est * limits.period_s / NODES_PER_PERIOD).min(h_max);
        if kappa > 0.0 {
            h = h.min(TURN_PER_NODE / kappa);
        }
        h.max(1e-7)
    };
    let norm = |c: &[f64; AXES]| c.iter().map(|c| c * c).sum::<f64>().sqrt();
    while u < b {
        let node = path.nodes[path.nodes.len() - 1];
        let h = target(norm(&node.curv));
        // |C'| and its derivative (C' . C'') / |C'| at the start, from the node's du/ds and d2u/ds2.
        let (f0, df0) = if node.m > 0.0 { (1.0 / node.m, -node.k / (node.m * node.m * node.m)) } else { (0.0, 0.0) };
        let mut du = if node.m > 0.0 && node.m.is_finite() { h * node.m } else { 1e-6 * (b - a) };
        if path.nodes.len() == first + 1 {
            // At least two steps per piece, so that a piece between two stops has room to move.
            du = du.min(0.5 * (b - a));
        }
        let mut tries = 0;
        let (u1, next) = loop {
            let u1 = if u + du >= b - 1e-12 * (b - a) { b } else { u + du };
            let end = piece.derivs(u1);
            let f1 = end.d1.norm();
            let df1 = if f1 > 0.0 { end.d1.dot(&end.d2) / f1 } else { 0.0 };
            // The corrected trapezoid rule (Hermite cubic of the speed): as accurate as
            // Simpson's on a short step, from the derivatives the nodes have anyway.
            let hu = u1 - u;
            let ds = 0.5 * hu * (f0 + f1) + hu * hu / 12.0 * (df0 - df1);
            let next = make_node(piece, index, u1, s + ds, feed, limits, Some(&end));
            // The step must also suit the far end (it may run into a sharp bend) and must not
            // jump over one (the tangent turns little across it).
            let dot: f64 = (0..AXES).map(|a| node.tan[a] * next.tan[a]).sum();
            let turn_ok = 1.0 - dot <= 2.0 * TURN_PER_NODE * TURN_PER_NODE;
            if (ds <= 1.5 * h.min(target(norm(&next.curv))) && turn_ok) || tries >= 40 {
                break (u1, next);
            }
            du *= 0.5;
            tries += 1;
        };
        s = next.s;
        u = u1;
        path.nodes.push(next);
    }
    s
}

fn make_node(piece: &Piece, index: u32, u: f64, s: f64, feed: f64, limits: &Limits, d: Option<&Derivs>) -> Node {
    let d = d.copied().unwrap_or_else(|| piece.derivs(u));
    let (t, n) = d.arc_length_derivs();
    let speed = d.d1.norm();
    let mut cap = feed * feed;
    for a in 0..AXES {
        if t[a] != 0.0 {
            let v = limits.vel_max_mm_s[a] / t[a].abs();
            cap = cap.min(v * v);
        }
    }
    let kappa = n.norm();
    if kappa > 0.0 {
        cap = cap.min(8.0 * limits.chord_error_mm / (kappa * limits.period_s * limits.period_s));
    }
    Node {
        s,
        u,
        m: if speed > 0.0 { 1.0 / speed } else { 0.0 },
        k: if speed > 0.0 { -d.d1.dot(&d.d2) / (speed * speed * speed * speed) } else { 0.0 },
        piece: index,
        tan: [t.x, t.y, t.z],
        curv: [n.x, n.y, n.z],
        cap,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Span;

    /// Lines through `pts` at 100 mm/s.
    fn lines(pts: &[Vec3]) -> Vec<Move> {
        pts.windows(2)
            .map(|w| Move {
                curve: Curve::Line(Line { p0: w[0], p1: w[1] }),
                feed: Feed::Rate { mm_s: 100.0 },
                line: 1,
                span: Span::default(),
            })
            .collect()
    }

    #[test]
    fn a_grid_built_in_two_halves_is_the_grid_built_in_one() {
        // Square corners (stops without tolerance, blends with), kinks of a few mrad, steps
        // short enough for two blends to take the whole line, and a reversal.
        let mut pts = vec![Vec3::zeros()];
        for k in 0..23 {
            let last = pts[pts.len() - 1];
            let step = match k % 6 {
                0 => Vec3::new(1.0, 0.0, 0.0),
                1 => Vec3::new(0.0, 1.0, 0.0),
                2 => Vec3::new(0.1, 0.0003, 0.0),
                3 => Vec3::new(0.1, 0.0, 0.0002),
                4 => Vec3::new(-0.5, 0.0, 0.0),
                _ => Vec3::new(0.3, 0.2, 0.1),
            };
            pts.push(last + step);
        }
        for tol in [0.0, 0.01] {
            let limits = Limits { corner_tolerance_mm: tol, ..crate::plan::tests::limits() };
            for len in [9, 12, 17, 24] {
                let moves = lines(&pts[..len]);
                let one = build_in(&moves, &limits, true, usize::MAX);
                let two = build_in(&moves, &limits, true, 2);
                assert!(one.nodes.flat().is_some() && two.nodes.flat().is_none());
                assert_eq!(one.nodes.len(), two.nodes.len());
                assert_eq!(one.pieces.len(), two.pieces.len());
                for i in 0..one.nodes.len() {
                    let (a, b) = (&one.nodes[i], &two.nodes[i]);
                    assert_eq!((a.piece, a.u, a.cap, a.tan, a.curv), (b.piece, b.u, b.cap, b.tan, b.curv), "node {i}");
                    assert!((a.s - b.s).abs() < 1e-12, "{} {}", a.s, b.s);
                    assert_eq!(one.pieces[a.piece as usize].point(a.u), two.pieces[b.piece as usize].point(b.u));
                }
                for (a, b) in one.move_end_s.iter().zip(&two.move_end_s) {
                    assert!((a - b).abs() < 1e-12, "{a} {b}");
                }
                // And so are the profile and the samples, to rounding.
                let profile = |p: &Path| crate::plan::topp::profile(&p.nodes, &limits.acc_max_mm_s2);
                let (p1, p2) = (profile(&one), profile(&two));
                for (a, b) in p1.v.iter().zip(&p2.v) {
                    assert!((a - b).abs() <= 1e-9 * a.abs().max(1.0), "{a} {b}");
                }
            }
        }
    }
}
