//! The canned cycles G81, G82, G83, G85, G86 and G89 expanded into their moves exactly as
//! LinuxCNC's interpreter makes them (`convert_cycle_xy` and `convert_cycle_g8x` of its
//! interp_cycles.cc), with G98/G99 and L repeats; every move keeps the cycle block's span.
//! G73, the tapping cycles and the boring cycles G87 (back boring) and G88 (manual retract) are refused
//! by the code table (`syntax::codes`).

use crate::AXES;

use super::state::{Effect, Interp};
use super::words::Words;
use super::{Event, Feed, Move, Pass, Rapids, Traced};
use crate::diag::Diagnostic;
use crate::geometry::{Curve, Line, Plane, Vec3};
use crate::syntax::Block;
use crate::syntax::codes::{self, G81, G82, G83, G85, G86, G89, G99, GGroup};

/// LinuxCNC's G83 rapid back down to above the last depth: 0.010 inch (0.254 mm).
const G83_RAPID_DELTA_MM: f64 = 0.254;

/// The most moves one cycle block may make (a bound on its memory, like `max_iterations`'s
/// on loops).
const MAX_STEPS: usize = 100_000;

/// The words a canned cycle keeps between blocks (as written, program units).
#[derive(Clone, Copy, Debug, Default)]
pub struct Sticky {
    r: Option<f64>,
    z: Option<f64>,
    p: Option<f64>,
    q: Option<f64>,
    /// The initial level G98 returns to: Z where the cycles began (kept from one cycle code
    /// to the next until a motion mode that is not a cycle).
    pub(super) il: Option<f64>,
}

/// The canned cycles this interpreter expands.
pub(super) fn is_cycle(code: u32) -> bool {
    matches!(code, G81 | G82 | G83 | G85 | G86 | G89)
}

/// One move of an expanded cycle (program coordinates, mm).
enum Step {
    Rapid([f64; AXES]),
    Feed([f64; AXES]),
    Dwell(f64),
    /// A block of the spindle's (G86 stops it at the bottom and starts it again at the top).
    Spindle(&'static str),
}

impl Interp<'_> {
    /// The moves of a block in a canned cycle's motion mode.
    pub(super) fn cycle(&mut self, b: &Block, w: &Words, motion: u32, e: &mut Effect) -> Result<(), Diagnostic> {
        let span = w.motion_span();
        let name = codes::g_name(motion);
        if self.plane != Plane::XY {
            return Err(Diagnostic::error(span, format!("{name} outside the XY plane is not supported"))
                .with_hint("select G17 before the cycle"));
        }
        if self.inverse_time {
            return Err(Diagnostic::error(span, format!("{name} under inverse time feed (G93)"))
                .with_hint("write G94 and an F before the cycle"));
        }
        if let Some(r) = w.rotary() {
            // LinuxCNC's words.
            let letter = (r.letter as char).to_ascii_lowercase();
            return Err(Diagnostic::error(r.span, format!("Cannot put an {letter} in canned cycle"))
                .with_hint("rotary axes do not move in drilling cycles"));
        }
        let feed = self.feed(w, b.span, motion)?;
        let s = self.scale();
        let sticky = |v: Option<f64>, old: Option<f64>| v.or(old);
        let word = |l: u8| w.get(l).map(|x| x.value);
        self.cycle.r = sticky(word(b'R'), self.cycle.r);
        self.cycle.z = sticky(word(b'Z'), self.cycle.z);
        self.cycle.p = sticky(word(b'P'), self.cycle.p);
        self.cycle.q = sticky(word(b'Q'), self.cycle.q);
        let Some(r_word) = self.cycle.r else {
            return Err(Diagnostic::error(span, format!("{name} without an R word (the retract plane)"))
                .with_hint("give R, the height the cycle starts and retracts to"));
        };
        let Some(z_word) = self.cycle.z else {
            return Err(Diagnostic::error(span, format!("{name} without a Z word (the bottom of the hole)")));
        };
        let repeats = match w.get(b'L') {
            None => 1,
            Some(l) if l.value >= 1.0 && l.value.fract() == 0.0 && l.value <= 1e6 => l.value as u64,
            Some(l) if l.value == 0.0 => return Err(Diagnostic::error(l.span, "Cannot do zero repeats of cycle")),
            Some(l) => return Err(Diagnostic::error(l.span, "L word of a canned cycle must be a whole number >= 1")),
        };
        let spindle = match (motion, self.spindle) {
            (G86, Some(3)) => Some("M3"),
            (G86, Some(_)) => Some("M4"),
            (G86, None) => {
                return Err(Diagnostic::error(span, "Spindle not turning in G86")
                    .with_hint("start the spindle (M3 or M4) before the cycle"));
            }
            _ => None,
        };
        let dwell = match motion {
            G82 | G89 => match self.cycle.p {
                Some(p) if p >= 0.0 => Some(p),
                Some(_) => return Err(Diagnostic::error(w.get(b'P').map_or(span, |p| p.span), "negative dwell time")),
                None => {
                    return Err(Diagnostic::error(
                        span,
                        format!("{name} without a P word (the dwell at the bottom, s)"),
                    ));
                }
            },
            _ => None,
        };
        let peck = match motion {
            G83 => match self.cycle.q {
                Some(q) if q > 0.0 => Some(q * s),
                _ => {
                    return Err(Diagnostic::error(
                        w.get(b'Q').map_or(span, |q| q.span),
                        "G83 needs a positive Q word (the peck depth)",
                    ));
                }
            },
            _ => None,
        };
        let old_z = *self.cycle.il.get_or_insert(self.pos[2]);
        let (r, bottom, inc, mut at) = if self.incremental {
            let r = r_word * s + old_z;
            let inc = [word(b'X').unwrap_or(0.0) * s, word(b'Y').unwrap_or(0.0) * s];
            (r, r + z_word * s, inc, [self.pos[0], self.pos[1]])
        } else {
            let at = [word(b'X').map_or(self.pos[0], |x| x * s), word(b'Y').map_or(self.pos[1], |y| y * s)];
            (r_word * s, z_word * s, [0.0; 2], at)
        };
        if r < bottom {
            return Err(Diagnostic::error(
                span,
                format!("{name}: the R plane ({r_word}) is below the bottom Z ({z_word})"),
            )
            .with_hint("R must be at or above Z"));
        }
        // LinuxCNC 2.9: below the R plane, straight up to it first; the first repeat goes to the
        // hole at the current Z where that is above R, every other at the clear plane.
        let mut steps = Vec::new();
        let mut old_cc = old_z;
        let mut current = self.pos[2];
        if old_cc < r {
            steps.push(Step::Rapid([self.pos[0], self.pos[1], r]));
            old_cc = r;
            current = r;
        }
        let retract_r = self.return_mode() == Some(G99) || self.return_mode().is_none();
        let clear = if retract_r { r } else { old_cc };
        for repeat in 0..repeats {
            at = [at[0] + inc[0], at[1] + inc[1]];
            let p = |z: f64| [at[0], at[1], z];
            let level = if repeat == 0 && current > r { current } else { clear };
            steps.push(Step::Rapid(p(level)));
            if level > r {
                steps.push(Step::Rapid(p(r)));
            }
            match motion {
                G83 => {
                    let delta = peck.unwrap_or(1.0);
                    let mut depth = r - delta;
                    while depth > bottom {
                        steps.push(Step::Feed(p(depth)));
                        steps.push(Step::Rapid(p(r)));
                        steps.push(Step::Rapid(p(depth + G83_RAPID_DELTA_MM)));
                        depth -= delta;
                        if steps.len() > MAX_STEPS {
                            return Err(Diagnostic::error(span, format!("G83 makes more than {MAX_STEPS} moves"))
                                .with_hint("a larger peck depth Q"));
                        }
                    }
                    steps.push(Step::Feed(p(bottom)));
                    steps.push(Step::Rapid(p(clear)));
                }
                G85 => {
                    steps.push(Step::Feed(p(bottom)));
                    steps.push(Step::Feed(p(r)));
                    steps.push(Step::Rapid(p(clear)));
                }
                G86 => {
                    steps.push(Step::Feed(p(bottom)));
                    if let Some(d) = self.cycle.p.filter(|&d| d > 0.0) {
                        steps.push(Step::Dwell(d));
                    }
                    steps.push(Step::Spindle("M5"));
                    steps.push(Step::Rapid(p(clear)));
                    steps.push(Step::Spindle(spindle.unwrap_or("M3")));
                }
                G89 => {
                    steps.push(Step::Feed(p(bottom)));
                    steps.push(Step::Dwell(dwell.unwrap_or(0.0)));
                    steps.push(Step::Feed(p(clear)));
                }
                _ => {
                    steps.push(Step::Feed(p(bottom)));
                    if let Some(d) = dwell {
                        steps.push(Step::Dwell(d));
                    }
                    steps.push(Step::Rapid(p(clear)));
                }
            }
            if steps.len() > MAX_STEPS {
                return Err(Diagnostic::error(span, format!("{name} makes more than {MAX_STEPS} moves"))
                    .with_hint("fewer repeats (L)"));
            }
        }
        self.check_known(b.span, [true; AXES]);
        for k in 0..AXES {
            self.known[k] = true;
        }
        // The block's words but the cycle's pass through first (G98, M8...); then the moves.
        e.stop = true;
        for l in [b'X', b'Y', b'Z', b'R', b'L', b'P', b'Q', b'F'] {
            if let Some(word) = w.get(l) {
                e.motion_spans.push(word.span);
            }
        }
        if let Some((_, s)) = w.g(GGroup::Motion) {
            e.motion_spans.push(s);
        }
        e.cycle = Some(steps_to_moves(steps, feed, b, self.pos));
        Ok(())
    }

    /// Places a cycle's moves: each rapid a dense section or the controller's G0 (as the G0
    /// blocks of the program are), each feed move a section of its own, each dwell a G4.
    pub(super) fn cycle_moves(&mut self, b: &Block, moves: Vec<CycleMove>) {
        for m in moves {
            match m {
                CycleMove::Spindle(text) => {
                    self.close_section();
                    if self.options.trace {
                        self.trace.push(Traced::Block { text: text.to_string(), line: b.line });
                    }
                    self.items.push(super::Item::Pass(Pass { text: text.to_string(), line: b.line }));
                }
                CycleMove::Dwell(s) => {
                    self.close_section();
                    let text = format!("G4 P{}", super::fmt_g4(s));
                    if self.options.trace {
                        self.trace.push(Traced::Block { text: text.clone(), line: b.line });
                    }
                    self.items.push(super::Item::Pass(Pass { text, line: b.line }));
                    self.items.push(super::Item::Event(Event::Dwell { s }));
                }
                CycleMove::Move(mv) => {
                    let to = mv.curve.end_point();
                    let to = [to.x, to.y, to.z];
                    if to == self.pos {
                        continue;
                    }
                    self.trace_move(&mv, [false; crate::AXES]);
                    if mv.feed == Feed::Rapid {
                        self.cycle_rapid(b, mv);
                    } else {
                        self.close_section();
                        self.push_move(mv);
                        self.close_section();
                    }
                }
            }
        }
    }

    fn cycle_rapid(&mut self, b: &Block, mv: Move) {
        let from = self.pos;
        let to = mv.curve.end_point();
        let to = [to.x, to.y, to.z];
        self.close_section();
        if self.machine_known && self.options.rapids == Rapids::Dense {
            self.push_move(mv);
            self.close_section();
            return;
        }
        // The controller's own G0, written in the program's units and distance mode.
        let s = self.scale();
        let mut text = String::from("G0");
        for (a, &l) in crate::AXIS_NAMES.iter().enumerate().take(AXES) {
            if to[a] != from[a] {
                let v = if self.incremental { (to[a] - from[a]) / s } else { to[a] / s };
                text.push(' ');
                text.push(l);
                crate::emit::push_shortest(&mut text, v);
            }
        }
        self.items.push(super::Item::Pass(Pass { text, line: b.line }));
        self.items.push(super::Item::Event(Event::Rapid {
            from: Vec3::from(from),
            to: Vec3::from(to),
            known: self.machine_known,
        }));
        self.pos = to;
        self.machine_known = true;
    }
}

/// A move of an expanded cycle, with its block's line and span.
pub(super) enum CycleMove {
    Move(Move),
    Dwell(f64),
    Spindle(&'static str),
}

/// The steps as moves chained from `start`: each starts where the one before ends.
fn steps_to_moves(steps: Vec<Step>, feed: Feed, b: &Block, start: [f64; AXES]) -> Vec<CycleMove> {
    let mut at = Vec3::from(start);
    steps
        .into_iter()
        .map(|s| match s {
            Step::Dwell(d) => CycleMove::Dwell(d),
            Step::Spindle(t) => CycleMove::Spindle(t),
            Step::Rapid(p) | Step::Feed(p) => {
                let f = if matches!(s, Step::Rapid(_)) { Feed::Rapid } else { feed };
                let (p0, p1) = (at, Vec3::from(p));
                at = p1;
                CycleMove::Move(Move { curve: Curve::Line(Line { p0, p1 }), feed: f, line: b.line, span: b.span })
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use crate::interp::{Options, Traced, front_end};

    /// The end points of the traced motions (machine coordinates), or the first error.
    fn check(src: &str, expected: &str) {
        let options = Options { trace: true, ..Options::default() };
        let (t, d) = front_end(src, &options, &|_| None);
        let got = match d.iter().find(|d| d.is_error()) {
            Some(e) => format!("error: {}", e.message),
            None => t
                .trace
                .iter()
                .filter_map(|s| match s {
                    Traced::Motion(m, _) => {
                        let p = m.curve.end_point();
                        let kind = if m.feed == crate::interp::Feed::Rapid { "r" } else { "f" };
                        Some(format!("{kind}{},{},{}", p.x, p.y, p.z))
                    }
                    Traced::Block { text, .. } if text.starts_with("G4") => Some(text.clone()),
                    _ => None,
                })
                .collect::<Vec<_>>()
                .join(" "),
        };
        assert_eq!(got, expected, "\n{src}");
    }

    #[test]
    fn cycles_as_linuxcnc_makes_them() {
        let head = "G21 G90 G17\nG0 X0 Y0 Z10\nF60\n";
        check(&format!("{head}G81 X1 Z-1 R2\nM2\n"), "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 r1,0,2");
        check(&format!("{head}G98 G82 X1 Z-1 R2 P0.5\nM2\n"), "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 G4 P0.5 r1,0,10");
        check(&format!("{head}G98 G85 X1 Z-1 R2\nM2\n"), "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 f1,0,2 r1,0,10");
        check(&format!("{head}G98 G89 X1 Z-1 R2 P1\nM2\n"), "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 G4 P1 f1,0,10");
        // L repeats in G91: each one offset by X; R and Z from the initial level.
        check(
            &format!("{head}G91 G81 X1 Z-3 R-8 L2\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 r1,0,2 r2,0,2 f2,0,-1 r2,0,2",
        );
        // Below R: straight up to it first.
        check("G21 G90\nG0 X0 Y0 Z0\nF60\nG81 X1 Z-1 R2\nM2\n", "r0,0,0 r0,0,2 r1,0,2 f1,0,-1 r1,0,2");
    }

    #[test]
    fn refused_cycles() {
        let head = "G21 G90 G17\nG0 X0 Y0 Z10\nF60\n";
        check(&format!("{head}G81 X1 Z-1\nM2\n"), "error: G81 without an R word (the retract plane)");
        check(&format!("{head}G81 X1 Z3 R2\nM2\n"), "error: G81: the R plane (2) is below the bottom Z (3)");
        check(&format!("{head}G81 X1 Z-1 R2 L0\nM2\n"), "error: Cannot do zero repeats of cycle");
        check(&format!("{head}G83 X1 Z-1 R2\nM2\n"), "error: G83 needs a positive Q word (the peck depth)");
        check(&format!("{head}G82 X1 Z-1 R2\nM2\n"), "error: G82 without a P word (the dwell at the bottom, s)");
        check(&format!("{head}G18 G81 X1 Z-1 R2\nM2\n"), "error: G81 outside the XY plane is not supported");
        check(&format!("{head}G86 X1 Z-1 R2\nM2\n"), "error: Spindle not turning in G86");
        check(&format!("{head}G73 X1 Z-1 R2 Q1\nM2\n"), "error: G73: chip-break peck drilling not supported");
    }
}
