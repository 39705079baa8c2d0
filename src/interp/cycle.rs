//! The canned cycles G74, G81-G89 positioned at each hole as LinuxCNC 2.9's interpreter
//! does (`convert_cycle` and `convert_cycle_xy` of its interp_cycles.cc, its CYCLE_MACRO),
//! with G98/G99 and L repeats, the words each needs where the motion mode changes, and its
//! errors; each repeat's moves are `cycle_steps.rs`. Every move keeps the cycle block's span;
//! the spindle, orientation, override and stop blocks between them pass through in order. G73
//! and G76 are refused by the code table (`syntax::codes`), G87 with the spindle turning
//! counterclockwise here (no M19 writes the orientation LinuxCNC commands then).

use crate::AXES;

use super::cycle_steps::{self, Hole, Step};
use super::state::{Effect, Interp};
use super::words::Words;
use super::{Event, Feed, Move, Pass, Rapids, Traced};
use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Line, Plane, Vec3};
use crate::syntax::Block;
use crate::syntax::codes::{self, G74, G81, G82, G83, G84, G85, G86, G87, G88, G89, G99, GGroup};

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
    /// G87's I, J, K.
    ijk: [Option<f64>; 3],
    /// The initial level G98 returns to: Z where the cycles began (kept from one cycle code
    /// to the next until a motion mode that is not a cycle).
    pub(super) il: Option<f64>,
}

/// The canned cycles this interpreter expands.
pub(super) fn is_cycle(code: u32) -> bool {
    matches!(code, G74 | G81 | G82 | G83 | G84 | G85 | G86 | G87 | G88 | G89)
}

impl Interp<'_> {
    /// The moves of a block in a canned cycle's motion mode; `same_mode`: the motion mode
    /// before the block was this cycle already (else R, Z and the cycle's own words must be in
    /// the block, as in LinuxCNC).
    pub(super) fn cycle(
        &mut self,
        b: &Block,
        w: &Words,
        motion: u32,
        same_mode: bool,
        e: &mut Effect,
    ) -> Result<(), Diagnostic> {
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
        let word = |l: u8| w.get(l).map(|x| x.value);
        // Where the mode changes, the block must give what the cycle needs (LinuxCNC's
        // convert_cycle and convert_cycle_xy, in their order).
        let missing = |l: u8| !same_mode && !w.has(l);
        if missing(b'R') {
            return Err(Diagnostic::error(span, format!("{name} without an R word (the retract plane)"))
                .with_hint("give R, the height the cycle starts and retracts to, in the block that starts the cycle"));
        }
        let repeats = match w.get(b'L') {
            None => 1,
            Some(l) if l.value >= 1.0 && l.value.fract() == 0.0 && l.value <= 1e6 => l.value as u64,
            Some(l) if l.value == 0.0 => return Err(Diagnostic::error(l.span, "Cannot do zero repeats of cycle")),
            Some(l) => return Err(Diagnostic::error(l.span, "L word of a canned cycle must be a whole number >= 1")),
        };
        if missing(b'Z') {
            return Err(Diagnostic::error(span, format!("{name} without a Z word (the bottom of the hole)")));
        }
        self.sticky(w);
        let (Some(r_word), Some(z_word)) = (self.cycle.r, self.cycle.z) else {
            return Err(Diagnostic::error(span, format!("{name} without an R word (the retract plane)")));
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
        let mut hole = self.hole_words(w, motion, same_mode, span)?;
        hole.bottom = bottom;
        hole.r = r;
        if motion == G87 {
            let k = self.cycle.ijk[2].unwrap_or(0.0) * s;
            hole.middle = if self.incremental { bottom + k } else { k };
        }
        if motion == G83 && (r - bottom) / hole.peck > (MAX_STEPS / 3) as f64 {
            return Err(Diagnostic::error(span, format!("G83 makes more than {MAX_STEPS} moves"))
                .with_hint("a larger peck depth Q"));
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
        hole.clear = clear;
        let ij = [self.cycle.ijk[0].unwrap_or(0.0) * s, self.cycle.ijk[1].unwrap_or(0.0) * s];
        for repeat in 0..repeats {
            at = [at[0] + inc[0], at[1] + inc[1]];
            let p = |z: f64| [at[0], at[1], z];
            let level = if repeat == 0 && current > r { current } else { clear };
            steps.push(Step::Rapid(p(level)));
            if level > r {
                steps.push(Step::Rapid(p(r)));
            }
            hole.at = at;
            hole.offset = [at[0] + ij[0], at[1] + ij[1]];
            cycle_steps::repeat(motion, &hole, &mut steps);
            if steps.len() > MAX_STEPS {
                return Err(Diagnostic::error(span, format!("{name} makes more than {MAX_STEPS} moves"))
                    .with_hint("fewer repeats (L)"));
            }
        }
        if motion == G88 {
            // LinuxCNC's interpreter takes the spindle at the clear plane after the stop (the
            // operator's manual retract); the machine stands at the bottom. The retract is made
            // a rapid, so that what follows starts where LinuxCNC assumes.
            steps.push(Step::Rapid([at[0], at[1], clear]));
        }
        self.check_known(b.span, [true; AXES]);
        for k in 0..AXES {
            self.known[k] = true;
        }
        // The block's words but the cycle's pass through first (G98, M8...); then the moves.
        e.stop = true;
        for l in [b'X', b'Y', b'Z', b'R', b'L', b'P', b'Q', b'I', b'J', b'K', b'F'] {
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

    /// Keeps the block's R, Z, P, Q, I, J, K for the blocks after it.
    fn sticky(&mut self, w: &Words) {
        let c = &mut self.cycle;
        for (l, slot) in [(b'R', &mut c.r), (b'Z', &mut c.z), (b'P', &mut c.p), (b'Q', &mut c.q)] {
            if let Some(x) = w.get(l) {
                *slot = Some(x.value);
            }
        }
        for (k, l) in [b'I', b'J', b'K'].into_iter().enumerate() {
            if let Some(x) = w.get(l) {
                c.ijk[k] = Some(x.value);
            }
        }
    }

    /// The cycle's own words (P, Q, I J K) and the spindle it needs, as LinuxCNC checks them.
    fn hole_words(&self, w: &Words, motion: u32, same_mode: bool, span: Span) -> Result<Hole, Diagnostic> {
        let name = codes::g_name(motion);
        let mut hole = Hole { overrides: self.overrides, ..Hole::default() };
        if matches!(motion, G82 | G86 | G88 | G89) && !same_mode && !w.has(b'P') {
            return Err(Diagnostic::error(span, format!("{name} without a P word (the dwell at the bottom, s)"))
                .with_hint(format!("give P in the block that starts {name} (P0 for none)")));
        }
        if matches!(motion, G74 | G82 | G84 | G86 | G88 | G89) {
            hole.dwell = match self.cycle.p {
                Some(p) if p < 0.0 => {
                    return Err(Diagnostic::error(w.get(b'P').map_or(span, |p| p.span), "negative dwell time"));
                }
                p => p.unwrap_or(0.0),
            };
        }
        if motion == G83 {
            hole.peck = match self.cycle.q {
                Some(q) if q > 0.0 && (same_mode || w.has(b'Q')) => q * self.scale(),
                _ => {
                    return Err(Diagnostic::error(
                        w.get(b'Q').map_or(span, |q| q.span),
                        "G83 needs a positive Q word (the peck depth)",
                    ));
                }
            };
        }
        let no_ijk = [b'I', b'J', b'K'].into_iter().find(|&l| motion == G87 && !same_mode && !w.has(l));
        if let Some(l) = no_ijk {
            let what = if l == b'K' { "the top of the back bore" } else { "the offset the tool enters the hole at" };
            return Err(Diagnostic::error(span, format!("{} word missing with G87 ({what})", l as char))
                .with_hint("G87 needs I, J (from the hole) and K in the block that starts it"));
        }
        // The spindle, checked at the hole in LinuxCNC (after the moves to it).
        hole.spindle = match (motion, self.spindle) {
            (G84, Some(3)) | (G74, Some(4)) => self.spindle.unwrap_or(3),
            (G84, Some(_)) => {
                return Err(Diagnostic::error(span, "Spindle turning counterclockwise in G84")
                    .with_hint("G84 taps right-hand: start the spindle with M3 (G74 taps left-hand with M4)"));
            }
            (G74, Some(_)) => {
                return Err(Diagnostic::error(span, "Spindle turning clockwise in G74")
                    .with_hint("G74 taps left-hand: start the spindle with M4 (G84 taps right-hand with M3)"));
            }
            (G87, Some(4)) => {
                return Err(Diagnostic::error(
                    span,
                    "G87 with the spindle turning counterclockwise (M4) is not supported",
                )
                .with_hint("LinuxCNC then orients the spindle with a mode no M19 writes; back bore with M3"));
            }
            (G74 | G84 | G86 | G87 | G88, None) => {
                return Err(Diagnostic::error(span, format!("Spindle not turning in {name}"))
                    .with_hint("start the spindle (M3 or M4) before the cycle"));
            }
            (_, d) => d.unwrap_or(3),
        };
        Ok(hole)
    }

    /// Places a cycle's moves: each rapid a dense section or the controller's G0 (as the G0
    /// blocks of the program are), each run of feed moves a section of its own (G85's and G87's
    /// reversals inside it, as expand's G1 blocks make them), each dwell a G4, each of its
    /// other blocks (`Step::Pass`, G88's stop) a passthrough block.
    pub(super) fn cycle_moves(&mut self, b: &Block, moves: Vec<CycleMove>) {
        for m in moves {
            match m {
                CycleMove::Pass(text) => self.cycle_pass(b, text),
                CycleMove::Stop => {
                    // As M0: the machine's state is not known after it (SPEC.md "The whole
                    // timeline"), the next rapid is the controller's.
                    self.cycle_pass(b, "M0");
                    self.machine_known = false;
                    self.items.push(super::Item::Event(Event::Unknown));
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
                        self.push_move(mv);
                    }
                }
            }
        }
        self.close_section();
    }

    /// A non-motion block of the cycle, between its moves.
    fn cycle_pass(&mut self, b: &Block, text: &str) {
        self.close_section();
        if self.options.trace {
            self.trace.push(Traced::Block { text: text.to_string(), line: b.line });
        }
        self.items.push(super::Item::Pass(Pass { text: text.to_string(), line: b.line }));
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
    Pass(&'static str),
    Stop,
}

/// The steps as moves chained from `start`: each starts where the one before ends.
fn steps_to_moves(steps: Vec<Step>, feed: Feed, b: &Block, start: [f64; AXES]) -> Vec<CycleMove> {
    let mut at = Vec3::from(start);
    steps
        .into_iter()
        .map(|s| match s {
            Step::Dwell(d) => CycleMove::Dwell(d),
            Step::Pass(t) => CycleMove::Pass(t),
            Step::Stop => CycleMove::Stop,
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
    use crate::interp::{Event, Item, Options, Pass, Traced, front_end};

    /// The end points of the traced motions (machine coordinates) with the cycle's blocks
    /// between them (G4, the spindle's, the overrides', the stop), or the first error.
    fn check(src: &str, expected: &str) {
        let options = Options { trace: true, ..Options::default() };
        let (t, d) = front_end(src, &options, &|_| None);
        let got = match d.iter().find(|d| d.is_error()) {
            Some(e) => format!("error: {}", e.message),
            None => {
                // The cycles' blocks: those on a line that moves, after the first positioning.
                let moving: Vec<u32> = t
                    .trace
                    .iter()
                    .filter_map(|s| if let Traced::Motion(m, _) = s { Some(m.line) } else { None })
                    .filter(|&l| l > 2)
                    .collect();
                t.trace
                    .iter()
                    .filter_map(|s| match s {
                        Traced::Motion(m, _) => {
                            let p = m.curve.end_point();
                            let kind = if m.feed == crate::interp::Feed::Rapid { "r" } else { "f" };
                            Some(format!("{kind}{},{},{}", p.x, p.y, p.z))
                        }
                        Traced::Block { text, line } if moving.contains(line) => Some(text.clone()),
                        _ => None,
                    })
                    .collect::<Vec<_>>()
                    .join(" ")
            }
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
    fn tapping_reverses_the_spindle_at_the_bottom_with_the_overrides_off() {
        // rs274: DISABLE_FEED_OVERRIDE, DISABLE_SPEED_OVERRIDE, feed in, STOP, START reversed,
        // DWELL, feed out to the clear plane, STOP, START forward, the overrides on again.
        let head = "G21 G90 G17\nG0 X0 Y0 Z10\nF60 S500\n";
        check(
            &format!("{head}M3\nG98 G84 X1 Z-1 R2 P0.5\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 M50 P0 M51 P0 f1,0,-1 M5 M4 G4 P0.5 f1,0,10 M5 M3 M50 P1 M51 P1",
        );
        check(
            &format!("{head}M4\nG99 G74 X1 Z-1 R2\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 M50 P0 M51 P0 f1,0,-1 M5 M3 f1,0,2 M5 M4 M50 P1 M51 P1",
        );
        // An override off before the cycle stays off after it (M49, then M50 turns the feed's
        // on); L repeats in G91; no dwell for P0.
        check(
            &format!("{head}M3 M49\nM50\nG99 G91 G84 X1 Z-3 R-8 L2 P0\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 M50 P0 M51 P0 f1,0,-1 M5 M4 f1,0,2 M5 M3 M50 P1 \
             r2,0,2 M50 P0 M51 P0 f2,0,-1 M5 M4 f2,0,2 M5 M3 M50 P1",
        );
        // G84 takes the P of the cycle before, across G80 (rs274: DWELL(0.7) in both).
        check(
            &format!("{head}M3\nG82 X1 Z-1 R2 P0.7\nG80\nG84 X2 Z-1 R2\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 G4 P0.7 r1,0,2 r2,0,2 M50 P0 M51 P0 f2,0,-1 M5 M4 G4 P0.7 f2,0,2 M5 M3 \
             M50 P1 M51 P1",
        );
    }

    #[test]
    fn back_boring_goes_down_beside_the_hole_with_the_spindle_oriented() {
        let head = "G21 G90 G17\nG0 X0 Y0 Z10\nF60 S500 M3\n";
        check(
            &format!("{head}G98 G87 X2 Y1 Z-5 R2 I1 J0.5 K-2\nM2\n"),
            "r0,0,10 r2,1,10 r2,1,2 r3,1.5,2 M5 M19 R0 P2 r3,1.5,-5 r2,1,-5 M3 f2,1,-2 f2,1,-5 M5 M19 R0 P2 \
             r3,1.5,-5 r3,1.5,10 r2,1,10 M3",
        );
        // G91: K from the bottom, I J from each hole.
        check(
            &format!("{head}G99 G91 G87 X1 Z-3 R-8 I-1 J0 K2 L2\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 r0,0,2 M5 M19 R0 P2 r0,0,-1 r1,0,-1 M3 f1,0,1 f1,0,-1 M5 M19 R0 P2 \
             r0,0,-1 r0,0,2 r1,0,2 M3 r2,0,2 r1,0,2 M5 M19 R0 P2 r1,0,-1 r2,0,-1 M3 f2,0,1 f2,0,-1 M5 M19 R0 P2 \
             r1,0,-1 r1,0,2 r2,0,2 M3",
        );
    }

    #[test]
    fn g88_stops_the_program_at_the_bottom() {
        // rs274: feed, DWELL, STOP_SPINDLE_TURNING, PROGRAM_STOP, START; the next repeat from
        // the bottom; after the block the spindle is where LinuxCNC's interpreter takes it, the
        // clear plane (the manual retract, made a rapid).
        let head = "G21 G90 G17\nG0 X0 Y0 Z10\nF60 S500 M4\n";
        check(
            &format!("{head}G99 G91 G88 X1 Z-3 R-8 P0.5 L2\nM2\n"),
            "r0,0,10 r1,0,10 r1,0,2 f1,0,-1 G4 P0.5 M5 M0 M4 r2,0,2 f2,0,-1 G4 P0.5 M5 M0 M4 r2,0,2",
        );
        // The stop is a pause of the timeline: the machine's state is not known after it, so
        // the retract is the controller's G0.
        let src = format!("{head}G98 G88 X1 Z-1 R2 P0\nM2\n");
        let (t, d) = front_end(&src, &Options::default(), &|_| None);
        assert!(!crate::diag::has_errors(&d), "{d:?}");
        let at = t.items.iter().position(|i| *i == Item::Pass(Pass { text: "M0".into(), line: 4 })).expect("M0");
        assert_eq!(t.items[at + 1], Item::Event(Event::Unknown));
        assert_eq!(t.items[at + 2], Item::Pass(Pass { text: "M4".into(), line: 4 }));
        assert_eq!(t.items[at + 3], Item::Pass(Pass { text: "G0 Z10".into(), line: 4 }));
        assert!(matches!(t.items[at + 4], Item::Event(Event::Rapid { known: false, .. })), "{:?}", t.items[at + 4]);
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
        check(&format!("{head}G86 X1 Z-1 R2 P0\nM2\n"), "error: Spindle not turning in G86");
        check(&format!("{head}G73 X1 Z-1 R2 Q1\nM2\n"), "error: G73: chip-break peck drilling not supported");
        check(&format!("{head}G76 P1 Z-1\nM2\n"), "error: G76: the threading cycle not supported");
        // A new cycle code needs its R, Z, P, Q, I J K in its block, as in LinuxCNC.
        check(&format!("{head}G81 X1 Z-1 R2\nG82 X2 P1\nM2\n"), "error: G82 without an R word (the retract plane)");
        check(
            &format!("{head}G81 X1 Z-1 R2\nG82 X2 R2 P1\nM2\n"),
            "error: G82 without a Z word (the bottom of the hole)",
        );
        check(
            &format!("{head}G82 X1 Z-1 R2 P1\nG89 X2 Z-1 R2\nM2\n"),
            "error: G89 without a P word (the dwell at the bottom, s)",
        );
        // Tapping and boring.
        check(&format!("{head}G84 X1 Z-1 R2\nM2\n"), "error: Spindle not turning in G84");
        check(&format!("{head}M4\nG84 X1 Z-1 R2\nM2\n"), "error: Spindle turning counterclockwise in G84");
        check(&format!("{head}M3\nG74 X1 Z-1 R2\nM2\n"), "error: Spindle turning clockwise in G74");
        check(&format!("{head}M4\nG74 X1 Z-1 R2 L2\nM2\n"), "error: L word with no G code that uses it");
        check(
            &format!("{head}M3\nG87 X1 Z-1 R2 J1 K0\nM2\n"),
            "error: I word missing with G87 (the offset the tool enters the hole at)",
        );
        check(
            &format!("{head}M3\nG87 X1 Z-1 R2 I1 J1\nM2\n"),
            "error: K word missing with G87 (the top of the back bore)",
        );
        check(&format!("{head}M3\nG87 X1 Z-1 R2 I1 J1 K0 P1\nM2\n"), "error: P word with no G code that uses it");
        check(&format!("{head}G87 X1 Z-1 R2 I1 J1 K0\nM2\n"), "error: Spindle not turning in G87");
        check(
            &format!("{head}M4\nG87 X1 Z-1 R2 I1 J1 K0\nM2\n"),
            "error: G87 with the spindle turning counterclockwise (M4) is not supported",
        );
        check(&format!("{head}M3\nG88 X1 Z-1 R2\nM2\n"), "error: G88 without a P word (the dwell at the bottom, s)");
        check(&format!("{head}G88 X1 Z-1 R2 P1\nM2\n"), "error: Spindle not turning in G88");
    }
}
