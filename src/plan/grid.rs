//! The arc-length grid of a whole run of moves: the joins classified, the pieces and their
//! nodes laid out move by move, and a long run built in two halves at once (on two threads),
//! kept as the two vectors they were built in (`Halves`, read through the `Grid` trait) rather
//! than copied into one.

use super::Limits;
use super::corner::{self, Corner, Join};
use super::path::{Built, MIN_LENGTH_MM, Node, Path, Piece, Store, add_piece, feed_mm_s, unit};
use crate::geometry::{Curve, Line};
use crate::interp::Move;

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
            let j = corner::classify(&moves[w[0]], &moves[w[1]], limits);
            match j {
                Join::Blend(_) | Join::Curved(_) if !blend => Join::Cap(0.0),
                Join::Cap(_) if !blend => Join::Tangent,
                j => j,
            }
        })
        .collect();
    let n = live.len();
    // Where each move ends, NaN until known; each half fills its own moves' share.
    let mut move_end_s = vec![f64::NAN; moves.len()];
    if n < parallel_from.max(2) {
        let part = build_part(moves, &live, &joins, 0..n, limits, n, &mut move_end_s, 0);
        let mut path = Path { pieces: Halves::one(part.path.pieces), nodes: Nodes::one(part.path.nodes), move_end_s };
        finish_path(&mut path);
        return path;
    }
    // Two halves at once, kept as they are built (copying the second after the first would
    // touch its memory twice); the second's arc lengths and piece indices are shifted, and
    // the join caps carried across (a fixed cut: the same bits on any machine).
    let mid = n / 2;
    let split_at = live[mid];
    let (head_ends, tail_ends) = move_end_s.split_at_mut(split_at);
    let (first, mut second) = rayon::join(
        || build_part(moves, &live, &joins, 0..mid, limits, mid, head_ends, 0),
        || build_part(moves, &live, &joins, mid..n, limits, n - mid, tail_ends, split_at),
    );
    let (mut head, tail) = (first.path, &mut second.path);
    let (s0, i0) = (first.end_s, head.pieces.len() as u32);
    if second.back_cap < f64::INFINITY
        && let Some(last) = head.nodes.slots.last_mut()
    {
        last.cap = last.cap.min(second.back_cap);
    }
    for node in &mut tail.nodes.slots {
        node.s += s0;
        node.piece += i0;
    }
    if let Some(i) = second.takes_pending_at {
        let node = &mut tail.nodes.slots[i];
        node.cap = node.cap.min(first.pending_out.unwrap_or(f64::INFINITY));
    }
    for e in &mut move_end_s[split_at..] {
        if !e.is_nan() {
            *e += s0;
        }
    }
    let mut path = Path {
        pieces: Halves { head: head.pieces, tail: std::mem::take(&mut tail.pieces) },
        nodes: Nodes { head: head.nodes, tail: std::mem::take(&mut tail.nodes) },
        move_end_s,
    };
    finish_path(&mut path);
    path
}

/// Live moves from which a run's grid is built in two halves at once.
const PARALLEL_FROM_MOVES: usize = 16_384;

/// The grid of some consecutive live moves, built on its own from arc length 0.
struct Part<'a> {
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
/// after live move k), its vectors sized for `room` moves. Where each of its moves ends (arc
/// length from the part's start) goes into `move_end_s`, the share of the run's moves from
/// move `first_move` on: a part writes only its own moves, so the halves share one vector.
#[allow(clippy::too_many_arguments)]
fn build_part<'a>(
    moves: &'a [Move],
    live: &[usize],
    joins: &[Join],
    ks: std::ops::Range<usize>,
    limits: &Limits,
    room: usize,
    move_end_s: &mut [f64],
    first_move: usize,
) -> Part<'a> {
    let path = Built { pieces: Vec::with_capacity(2 * room), nodes: Store::with_capacity(6 * room) };
    let mut part = Part { path, end_s: 0.0, takes_pending_at: None, pending_out: None, back_cap: f64::INFINITY };
    let path = &mut part.path;
    let mut s = 0.0;
    // A join's cap, for the first node of the next piece; `None` while it is the one pending
    // from the part before.
    let mut pending: Option<f64> = None;
    for k in ks {
        let j = live[k];
        let mv = &moves[j];
        let end = &mut move_end_s[j - first_move];
        let feed = feed_mm_s(mv, limits);
        // What the corner blends cut off the move's start and end: (length, parameter).
        let cut_before = if k > 0 { corner::cut_of(&joins[k - 1], false) } else { None };
        let cut_after = joins.get(k).and_then(|jn| corner::cut_of(jn, true));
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
        *end = s;
        match joins.get(k) {
            Some(Join::Blend(a)) => {
                let next = &moves[live[k + 1]];
                let (Curve::Line(l1), Curve::Line(l2)) = (&mv.curve, &next.curve) else { unreachable!() };
                let f = feed.min(feed_mm_s(next, limits));
                let s0 = s;
                s = add_piece(path, Piece::Corner(Corner::between(l1, l2, *a)), s, f, limits, f64::INFINITY, 2);
                // The blend is symmetric: its midpoint, nearest the corner, is halfway along.
                *end = 0.5 * (s0 + s);
            }
            Some(Join::Curved(c)) => {
                let f = feed.min(feed_mm_s(&moves[live[k + 1]], limits));
                let s0 = s;
                s = add_piece(path, Piece::Blend(Box::new(c.blend.clone())), s, f, limits, f64::INFINITY, 2);
                // The blend's nearest approach to the corner, for the move's end.
                *end = 0.5 * (s0 + s);
            }
            Some(Join::Cap(c)) => {
                match path.nodes.slots.last_mut() {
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
    let nodes = &mut path.nodes;
    if let Some(first) = if nodes.head.is_empty() { &mut nodes.tail } else { &mut nodes.head }.slots.first_mut() {
        first.cap = 0.0;
    }
    if let Some(last) = if nodes.tail.is_empty() { &mut nodes.head } else { &mut nodes.tail }.slots.last_mut() {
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

/// A sequence kept as the two vectors it was built in, indexed as one.
pub struct Halves<T> {
    head: Vec<T>,
    tail: Vec<T>,
}

impl<T> Halves<T> {
    fn one(head: Vec<T>) -> Self {
        Halves { head, tail: Vec::new() }
    }

    #[cfg(test)]
    fn len(&self) -> usize {
        self.head.len() + self.tail.len()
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

/// The nodes of a run's grid as the two stores they were built in.
pub struct Nodes {
    head: Store,
    tail: Store,
}

impl Nodes {
    fn one(head: Store) -> Self {
        Nodes { head, tail: Store::default() }
    }

    pub fn len(&self) -> usize {
        self.head.len() + self.tail.len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    #[inline]
    pub fn node(&self, i: usize) -> Node {
        let h = self.head.len();
        if i < h { self.head.node(i) } else { self.tail.node(i - h) }
    }
}

/// The nodes of a grid, however they are stored.
pub trait Grid {
    fn len(&self) -> usize;
    fn node(&self, i: usize) -> Node;
}

impl Grid for [Node] {
    fn len(&self) -> usize {
        <[Node]>::len(self)
    }
    #[inline]
    fn node(&self, i: usize) -> Node {
        self[i]
    }
}

impl Grid for Vec<Node> {
    fn len(&self) -> usize {
        Vec::len(self)
    }
    #[inline]
    fn node(&self, i: usize) -> Node {
        self[i]
    }
}

impl Grid for Nodes {
    fn len(&self) -> usize {
        Nodes::len(self)
    }
    #[inline]
    fn node(&self, i: usize) -> Node {
        Nodes::node(self, i)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::Span;
    use crate::geometry::Vec3;
    use crate::interp::Feed;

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
                assert!(one.nodes.tail.is_empty() && !two.nodes.tail.is_empty());
                assert_eq!(one.nodes.len(), two.nodes.len());
                assert_eq!(one.pieces.len(), two.pieces.len());
                for i in 0..one.nodes.len() {
                    let (a, b) = (one.nodes.node(i), two.nodes.node(i));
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
