//! The path of one run of feed moves as pieces (the programmed curves, lines and curves cut
//! back by corner blends, and the blends) and the arc-length grid of each piece: at each node
//! the unit tangent and curvature vector (the path's first and second derivatives in arc
//! length), the curve parameter and du/ds for the s -> u map, and the static cap on the
//! squared path speed. The corners are `corner.rs`; the grid of a whole run, built in two
//! halves at once when it is long, is `grid.rs`.

use super::Limits;
use super::corner::Corner;
use super::grid::{Halves, Nodes};
use crate::AXES;
use crate::geometry::blend::Blend;
use crate::geometry::{Curve, Derivs, Line, Vec3};
use crate::interp::{Feed, Move};

/// Shorter moves are skipped (they take no time and have no direction), mm.
pub(super) const MIN_LENGTH_MM: f64 = 1e-9;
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
    /// The blend of a corner between two lines.
    Corner(Corner),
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
            Piece::Corner(c) => c.blend().point(u),
            Piece::Blend(b) => b.point(u),
        }
    }
    pub(super) fn derivs(&self, u: f64) -> Derivs {
        match self {
            Piece::Curve(c) | Piece::Sub(c, ..) => c.derivs(u),
            Piece::Line(l) => l.derivs(u),
            Piece::Corner(c) => c.blend().derivs(u),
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

/// A node as the grid keeps it: where it is, its cap, and which shape it has. The nodes of a
/// line share one shape (they differ only in s and u): 32 bytes a node there, against 96 for a
/// node with a shape of its own.
#[derive(Clone, Copy, Debug)]
pub(super) struct Slot {
    pub s: f64,
    pub u: f64,
    pub cap: f64,
    pub piece: u32,
    shape: u32,
}

/// The derivatives of a node: du/ds, d2u/ds2, dx/ds and d2x/ds2.
#[derive(Clone, Copy, Debug)]
struct Shape {
    m: f64,
    k: f64,
    tan: [f64; AXES],
    curv: [f64; AXES],
}

/// Grid nodes as they are kept (see [`Slot`]), read as [`Node`]s.
#[derive(Default)]
pub struct Store {
    pub(super) slots: Vec<Slot>,
    shapes: Vec<Shape>,
}

impl Store {
    pub(super) fn with_capacity(nodes: usize) -> Self {
        Store { slots: Vec::with_capacity(nodes), shapes: Vec::with_capacity(nodes) }
    }

    pub fn len(&self) -> usize {
        self.slots.len()
    }

    pub fn is_empty(&self) -> bool {
        self.slots.is_empty()
    }

    #[inline]
    pub fn node(&self, i: usize) -> Node {
        let sl = &self.slots[i];
        let sh = &self.shapes[sl.shape as usize];
        Node { s: sl.s, u: sl.u, m: sh.m, k: sh.k, piece: sl.piece, tan: sh.tan, curv: sh.curv, cap: sl.cap }
    }

    /// Appends a node with a shape of its own, or (`shared`) with the shape of the node before.
    fn push(&mut self, n: Node, shared: bool) {
        if !shared || self.shapes.is_empty() {
            self.shapes.push(Shape { m: n.m, k: n.k, tan: n.tan, curv: n.curv });
        }
        let shape = (self.shapes.len() - 1) as u32;
        self.slots.push(Slot { s: n.s, u: n.u, cap: n.cap, piece: n.piece, shape });
    }
}

/// The path of a run of moves and its grid.
pub struct Path<'a> {
    pub pieces: Halves<Piece<'a>>,
    pub nodes: Nodes,
    /// For each move of the run, the arc length where it ends (at a blended corner: the
    /// blend's midpoint, nearest the corner).
    pub move_end_s: Vec<f64>,
}

/// The speed a move asks for, within the machine's feed limit.
pub(super) fn feed_mm_s(m: &Move, limits: &Limits) -> f64 {
    match m.feed {
        Feed::Rate { mm_s } => mm_s.min(limits.feed_max_mm_s),
        // A rapid is limited by each axis alone: no path speed is above their sum.
        Feed::Rapid => limits.vel_max_mm_s.iter().sum(),
        // Timed moves are not planned; the feed only sets the grid's spacing.
        Feed::InverseTime { .. } => limits.feed_max_mm_s,
    }
}

/// `v` scaled to length 1; a zero vector stays zero (a degenerate move has no direction).
pub(super) fn unit(v: Vec3) -> Vec3 {
    let n = v.norm();
    if n > 0.0 { v / n } else { v }
}

/// A grid under construction: its pieces and nodes.
pub(super) struct Built<'a> {
    pub pieces: Vec<Piece<'a>>,
    pub nodes: Store,
}

/// Appends the grid of one piece starting at arc length `s0`, its first node capped at
/// `first_cap`, with at least `min_steps` steps on a line (two, so that a line between two
/// stops has a node between them that may move); returns its end's arc length.
pub(super) fn add_piece<'a>(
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
            path.nodes.push(Node { u, s: s0 + len * (u - a) / (b - a), ..template }, i > 0);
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
    path.nodes.slots[first].cap = path.nodes.slots[first].cap.min(first_cap);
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
    path.nodes.push(make_node(piece, index, a, s0, feed, limits, None), false);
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
        let node = path.nodes.node(path.nodes.len() - 1);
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
        path.nodes.push(next, false);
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
    use crate::geometry::Vec3;

    #[test]
    fn a_lines_nodes_share_one_shape_and_a_curves_have_their_own() {
        let limits = crate::plan::tests::limits();
        let mut path = Built { pieces: Vec::new(), nodes: Store::default() };
        let line = Line { p0: Vec3::zeros(), p1: Vec3::new(10.0, 5.0, 0.0) };
        let end = add_piece(&mut path, Piece::Line(line.clone()), 0.0, 100.0, &limits, f64::INFINITY, 2);
        let on_line = path.nodes.len();
        assert!(on_line > 100 && path.nodes.shapes.len() == 1, "{on_line} nodes, {} shapes", path.nodes.shapes.len());
        let corner = Corner::between(&line, &Line { p0: line.p1, p1: Vec3::new(10.0, 15.0, 0.0) }, 0.5);
        add_piece(&mut path, Piece::Corner(corner), end, 100.0, &limits, f64::INFINITY, 2);
        assert_eq!(path.nodes.shapes.len(), 1 + path.nodes.len() - on_line);
        // Read back as the nodes they were made from.
        let first = path.nodes.node(0);
        let last = path.nodes.node(on_line - 1);
        assert_eq!((first.s, first.u, last.u, first.tan, last.tan), (0.0, 0.0, 1.0, last.tan, first.tan));
        assert!((last.s - 125f64.sqrt()).abs() < 1e-12 && first.m == last.m);
    }
}
