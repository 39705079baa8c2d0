//! `expand` (SPEC.md "expand"): the program as the interpreter understood it, as text. `G21
//! G90 G94` first, then each traced step in order: the kept words of a block on a line of
//! their own, each motion as one block in absolute machine coordinates (mm, `DECIMALS` fixed
//! digits): G0/G1 with every axis it moves, arcs as G2/G3 with I J K from their start (and
//! their plane code), splines as the interpreter keeps them (a cubic Bezier as G5, a
//! quadratic one as G5.1, other NURBS as G5.2 ... G5.3 where their knots are LinuxCNC's and
//! as G6.2 with their knots otherwise). Feed moves keep their feed mode: G93 blocks with
//! their F, the others in G94 with F in mm/min, written when it changes.

use crate::geometry::{Curve, Nurbs, Plane, Vec3};
use crate::interp::{Feed, Move, Traced, linuxcnc_knots};
use crate::{AXES, AXIS_NAMES};

use super::push_fixed;

/// Digits after the point of every number written.
pub const DECIMALS: u32 = 6;

/// The text of a trace (`Toolpath::trace` of a run with `Options::trace`).
pub fn write(trace: &[Traced]) -> String {
    let mut w = Writer { out: String::from("G21 G90 G94\n"), at: [None; AXES], inverse: false, feed: None };
    for t in trace {
        match t {
            Traced::Block { text, .. } => {
                w.out.push_str(text);
                w.out.push('\n');
            }
            Traced::Motion(m, named) => w.motion(m, *named),
        }
    }
    w.out
}

struct Writer {
    out: String,
    /// Where each axis stands as written (`None` before its first word).
    at: [Option<f64>; AXES],
    /// G93 in force in the output.
    inverse: bool,
    /// The F in force in the output (mm/min).
    feed: Option<f64>,
}

/// `x` rounded to the written digits, in units of the last digit.
fn digits(x: f64) -> f64 {
    (x * 10f64.powi(DECIMALS as i32)).round()
}

impl Writer {
    fn num(&mut self, letter: char, x: f64) {
        self.out.push(' ');
        self.out.push(letter);
        push_fixed(&mut self.out, digits(x), DECIMALS);
    }

    /// The axis words to an end point: the axes it moves, and those its block names
    /// (`named`) where the output has not put them there yet.
    fn axes(&mut self, start: Vec3, end: Vec3, named: [bool; AXES]) {
        for a in 0..AXES {
            let moved = digits(start[a]) != digits(end[a]);
            let written = self.at[a].map(digits);
            if (moved || named[a]) && written != Some(digits(end[a])) {
                self.num(AXIS_NAMES[a], end[a]);
                self.at[a] = Some(end[a]);
            }
        }
    }

    /// The feed mode and F of a feed move, before its words.
    fn feed_mode(&mut self, feed: Feed) -> Option<f64> {
        match feed {
            Feed::InverseTime { duration_s } => {
                if !self.inverse {
                    self.out.push_str("G93 ");
                    self.inverse = true;
                }
                self.feed = None;
                Some(60.0 / duration_s)
            }
            Feed::Rate { mm_s } => {
                if self.inverse {
                    self.out.push_str("G94 ");
                    self.inverse = false;
                }
                let f = mm_s * 60.0;
                if self.feed.map(digits) == Some(digits(f)) {
                    return None;
                }
                self.feed = Some(f);
                Some(f)
            }
            Feed::Rapid => None,
        }
    }

    fn motion(&mut self, m: &Move, named: [bool; AXES]) {
        let (start, end) = (m.curve.start_point(), m.curve.end_point());
        if m.feed == Feed::Rapid {
            let before = self.out.len();
            self.out.push_str("G0");
            self.axes(start, end, named);
            if self.out.len() == before + 2 {
                self.out.truncate(before);
            } else {
                self.out.push('\n');
            }
            return;
        }
        let mut f = self.feed_mode(m.feed);
        match &m.curve {
            Curve::Line(_) => {
                self.out.push_str("G1");
                self.axes(start, end, named);
            }
            Curve::Arc(a) => {
                let (u, v, _) = a.plane.axes();
                self.out.push_str(match a.plane {
                    Plane::XY => "G17",
                    Plane::ZX => "G18",
                    Plane::YZ => "G19",
                });
                self.out.push_str(if a.sweep < 0.0 { " G2" } else { " G3" });
                let mut plane_axes = named;
                (plane_axes[u], plane_axes[v]) = (true, true);
                self.axes(start, end, plane_axes);
                let centre = [a.center[0] - start[u], a.center[1] - start[v]];
                for (axis, c) in [(u, centre[0]), (v, centre[1])] {
                    self.num(['I', 'J', 'K'][axis], c);
                }
                let turns = (a.sweep.abs() / std::f64::consts::TAU - 1e-9).ceil().max(1.0);
                if turns > 1.0 {
                    self.out.push_str(&format!(" P{turns}"));
                }
            }
            Curve::Nurbs(n) => self.nurbs(n, start, end, f.take()),
        }
        if let Some(f) = f {
            self.num('F', f);
        }
        self.out.push('\n');
    }

    fn nurbs(&mut self, n: &Nurbs, start: Vec3, end: Vec3, f: Option<f64>) {
        let bezier = |k: usize| n.points.len() == k + 1 && n.degree == k && n.weights.iter().all(|&w| w == 1.0);
        let bezier_knots = n.knots.iter().take(n.degree + 1).all(|&k| k == n.knots[0])
            && n.knots.iter().skip(n.degree + 1).all(|&k| k == *n.knots.last().unwrap_or(&0.0));
        let cubic = bezier(3) && bezier_knots;
        if cubic || (bezier(2) && bezier_knots) {
            // G5: I J the first control point from the start, P Q the second from the end;
            // G5.1: I J its one control point from the start.
            self.out.push_str(if cubic { "G17 G5" } else { "G17 G5.1" });
            let c1 = n.points[1] - start;
            self.num('I', c1.x);
            self.num('J', c1.y);
            if cubic {
                let c2 = n.points[2] - end;
                self.num('P', c2.x);
                self.num('Q', c2.y);
            }
            self.axes(start, end, [true, true, false]);
            if let Some(f) = f {
                self.num('F', f);
            }
            return;
        }
        let order = n.degree + 1;
        let g52 = order >= 3 && n.knots == linuxcnc_knots(n.points.len(), order);
        if g52 {
            // The first control point is where the tool stands: only its weight is written.
            self.out.push_str("G17 G5.2");
            self.num('P', n.weights[0]);
            self.out.push_str(&format!(" L{order}"));
            if let Some(f) = f {
                self.num('F', f);
            }
            for (p, w) in n.points.iter().zip(&n.weights).skip(1) {
                self.out.push('\n');
                self.num('X', p.x);
                self.num('Y', p.y);
                self.num('P', *w);
            }
            self.out.push_str("\nG5.3");
        } else {
            self.out.push_str(&format!("G17 G6.2 P{order}"));
            if let Some(f) = f {
                self.num('F', f);
            }
            for (i, (p, w)) in n.points.iter().zip(&n.weights).enumerate() {
                if i > 0 {
                    self.out.push('\n');
                }
                self.num('X', p.x);
                self.num('Y', p.y);
                self.num('R', *w);
                self.num('K', n.knots[i]);
            }
            for &k in &n.knots[n.points.len()..] {
                self.out.push_str("\nK");
                push_fixed(&mut self.out, digits(k), DECIMALS);
            }
        }
        self.at[0] = Some(end.x);
        self.at[1] = Some(end.y);
    }
}
