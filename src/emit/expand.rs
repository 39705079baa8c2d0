//! `expand` (SPEC.md "expand"): the program as the interpreter understood it, as text. `G21
//! G90 G94` first, then each traced step in order: the kept words of a block on a line of
//! their own, each motion as one block in absolute machine coordinates (mm, `DECIMALS` fixed
//! digits): G0/G1 with every axis it moves, arcs as G2/G3 with I J K from their start (and
//! their plane code; a spiral whose radii differ beyond LinuxCNC's mm tolerance, an inch arc
//! within its inch one, as the fewest pieces of it about its centre that are each within
//! it), splines as the interpreter keeps them (a cubic Bezier as G5, a quadratic one as
//! G5.1, other NURBS as G5.2 ... G5.3 where their knots are LinuxCNC's and as G6.2 with
//! their knots otherwise). Feed moves keep their feed mode: G93 blocks with their F, the
//! others in G94 with F in mm/min, written when it changes.

use crate::geometry::{Arc, Curve, Nurbs, Plane, Vec3};
use crate::interp::{Feed, Move, Traced, linuxcnc_knots, radii_agree};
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

/// How many arcs about its centre an arc is written as: one, or, for a spiral whose radii to
/// its start and end differ beyond LinuxCNC's mm tolerance (an inch arc within the inch one),
/// the fewest whose radii, as the written digits give them, are each within it.
fn pieces(a: &Arc) -> usize {
    let (u, v, _) = a.plane.axes();
    let round = |x: f64| digits(x) / 10f64.powi(DECIMALS as i32);
    let fits = |p: &Arc| {
        // The reader's centre: the written start plus the written I J.
        let (su, sv) = (round(p.start[u]), round(p.start[v]));
        let (iu, iv) = (round(p.center[0] - p.start[u]), round(p.center[1] - p.start[v]));
        let r1 = (round(p.end[u]) - (su + iu)).hypot(round(p.end[v]) - (sv + iv));
        radii_agree(iu.hypot(iv), r1, false)
    };
    (1..=MAX_PIECES).find(|&n| a.split(n).iter().all(fits)).unwrap_or(MAX_PIECES)
}

/// The most arcs one arc is written as (LinuxCNC's inch tolerance is 2.54 times its mm one:
/// three do).
const MAX_PIECES: usize = 8;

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
                let pieces = a.split(pieces(a));
                for (k, piece) in pieces.iter().enumerate() {
                    if k > 0 {
                        self.out.push('\n');
                    }
                    self.arc(piece, named);
                    if let Some(f) = f.take() {
                        self.num('F', f);
                    }
                }
            }
            Curve::Nurbs(n) => self.nurbs(n, start, end, f.take()),
        }
        if let Some(f) = f {
            self.num('F', f);
        }
        self.out.push('\n');
    }

    /// An arc block: its plane, G2 or G3, the axes to its end, I J (K) from its start, P for
    /// its turns.
    fn arc(&mut self, a: &Arc, named: [bool; AXES]) {
        let (u, v, _) = a.plane.axes();
        self.out.push_str(match a.plane {
            Plane::XY => "G17",
            Plane::ZX => "G18",
            Plane::YZ => "G19",
        });
        self.out.push_str(if a.sweep < 0.0 { " G2" } else { " G3" });
        let mut plane_axes = named;
        (plane_axes[u], plane_axes[v]) = (true, true);
        self.axes(a.start, a.end, plane_axes);
        let centre = [a.center[0] - a.start[u], a.center[1] - a.start[v]];
        for (axis, c) in [(u, centre[0]), (v, centre[1])] {
            self.num(['I', 'J', 'K'][axis], c);
        }
        let turns = (a.sweep.abs() / std::f64::consts::TAU - 1e-9).ceil().max(1.0);
        if turns > 1.0 {
            self.out.push_str(&format!(" P{turns}"));
        }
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

#[cfg(test)]
mod tests {
    use crate::geometry::Curve;
    use crate::interp::{Options, Traced, front_end};

    /// The arcs of a trace.
    fn arcs(trace: &[Traced]) -> Vec<crate::geometry::Arc> {
        let arc = |t: &Traced| match t {
            Traced::Motion(m, _) => match &m.curve {
                Curve::Arc(a) => Some(a.clone()),
                _ => None,
            },
            _ => None,
        };
        trace.iter().filter_map(arc).collect()
    }

    #[test]
    fn an_inch_spiral_beyond_the_mm_tolerance_is_written_as_pieces_of_it() {
        // LinuxCNC's good-arc.small.imperial: the radii differ by 0.0028 in (71 um), within the
        // inch tolerance, beyond the mm one; written as two arcs about its centre, each within it.
        for (src, n) in [
            ("G20 F1\nG0 X0 Y0 Z0\nG2 X5 Y0 I2.4986\nM2\n", 2),
            ("G20 F1\nG0 X0 Y0 Z0\nG2 X600 I300.14\nM2\n", 3),
            ("G20 F1\nG0 X0 Y0 Z0\nG3 X1 Y0 I0.4995 Z-1 P2\nM2\n", 1),
        ] {
            let options = Options { trace: true, ..Options::default() };
            let (t, d) = front_end(src, &options, &|_| None);
            assert!(d.is_empty(), "{d:?}");
            let text = super::write(&t.trace);
            let (back, d) = front_end(&text, &options, &|_| None);
            assert!(d.is_empty(), "{d:?}\n{text}");
            let (whole, pieces) = (&arcs(&t.trace)[0], arcs(&back.trace));
            assert_eq!(pieces.len(), n, "{text}");
            for (k, p) in pieces.iter().enumerate() {
                let on = whole.point((k + 1) as f64 / n as f64);
                assert!((p.end - on).norm() < 1e-6, "piece {k} ends {:?}, the spiral {on:?}\n{text}", p.end);
                assert!((p.center[0] - whole.center[0]).abs() < 1e-5 && (p.center[1] - whole.center[1]).abs() < 1e-5);
            }
        }
    }
}
