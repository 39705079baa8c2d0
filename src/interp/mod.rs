//! `Program` -> `Toolpath`: modal state (units, distance mode, plane, feed, motion mode)
//! turns blocks into motion sections of curves and passthrough blocks kept with their exact
//! source text, in order. All coordinates are absolute program coordinates in mm.

mod arc;
mod cycle;
mod cycle_steps;
pub mod lang;
mod motion;
mod nurbs;
pub mod offsets;
mod place;
mod spline;
mod state;
mod trace;
mod words;

pub use arc::{fmt_g4, radii_agree};
pub use offsets::ToolTable;
pub use spline::linuxcnc_knots;

use crate::diag::{Diagnostic, Span};
use crate::geometry::{Curve, Vec3};
use crate::syntax::Program;

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Options {
    /// Block delete switch: when on, blocks starting with `/` are skipped. Off by default.
    pub block_delete: bool,
    /// Whose start-up modal state the program assumes.
    pub dialect: Dialect,
    /// The bound on loop iterations and calls in all (profile key `max_iterations`);
    /// `None`: `lang::DEFAULT_MAX_ITERATIONS`.
    pub max_iterations: Option<u64>,
    /// How G0 rapids are written (`--rapids`).
    pub rapids: Rapids,
    /// The tool table G43 reads (profile key `tool_table`); without one, G43 H leaves the
    /// tool's Z position unknown (and `expand` refuses it).
    pub tools: Option<std::sync::Arc<ToolTable>>,
    /// Record every motion in machine coordinates for `expand` (`Toolpath::trace`).
    pub trace: bool,
    /// Where the machine stands when the program starts, at rest with its drives' integrators
    /// empty (`--start`, mm, machine coordinates = the program's before any offset is set):
    /// the program's first rapid then starts where the post knows the machine is, and is
    /// dense like any other (SPEC.md: a dense section always starts where the machine is
    /// known to stand). `None`: not known; the first positioning move is the controller's.
    pub start: Option<crate::geometry::Vec3>,
    /// Tool changes and pauses (T, M6, M0, M1, M60) leave the machine where it stands, its
    /// drives holding (`--pauses hold`): the machine's state stays known through them, so
    /// the rapid after them is dense too. Off: each makes the state unknown (SPEC.md).
    pub pauses_hold: bool,
}

/// How G0 rapids reach the machine (`--rapids`, SPEC.md "The whole timeline").
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Rapids {
    /// Each G0 whose start is known is a section of its own: one `Feed::Rapid` move, planned
    /// at the axes' limits, reshaped and written as dense blocks, its text a comment before it.
    #[default]
    Dense,
    /// G0 passes through as the controller's own rapid ([`Event::Rapid`] after it).
    Controller,
}

impl Rapids {
    /// The names the command line takes.
    pub const NAMES: [(&'static str, Rapids); 2] = [("dense", Rapids::Dense), ("controller", Rapids::Controller)];
}

/// The controller a program is written for (profile key `dialect`, `--dialect`): today its
/// start-up modal state.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Dialect {
    /// LinuxCNC: no motion mode at start-up (an axis word before any G0/G1 is an error).
    #[default]
    Linuxcnc,
    /// Grbl: starts in G0, so axis words before any motion code are a rapid.
    Grbl,
    /// Fanuc-style controls: start in G0 (their common power-up default).
    Fanuc,
}

impl Dialect {
    /// The names the profile and the command line take.
    pub const NAMES: [(&'static str, Dialect); 3] =
        [("linuxcnc", Dialect::Linuxcnc), ("grbl", Dialect::Grbl), ("fanuc", Dialect::Fanuc)];

    pub fn from_name(name: &str) -> Option<Dialect> {
        Dialect::NAMES.iter().find(|(n, _)| *n == name).map(|(_, d)| *d)
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct Toolpath {
    pub items: Vec<Item>,
    /// With `Options::trace`: the program as the interpreter understood it, in order.
    pub trace: Vec<Traced>,
}

/// One step of the program as the interpreter understood it (`expand`).
#[derive(Clone, Debug, PartialEq)]
pub enum Traced {
    /// What of a block is neither motion nor offsets, units or modes the trace resolves: its
    /// M, S, T, G4 and plane words and its comments (messages with their values).
    Block { text: String, line: u32 },
    /// A motion in absolute machine coordinates, mm (a rapid has `Feed::Rapid`), and the axes
    /// its block names.
    Motion(Move, [bool; crate::AXES]),
}

#[derive(Clone, Debug, PartialEq)]
pub enum Item {
    /// A block (or the non-motion remainder of one) written out unchanged; the machine stands here.
    Pass(Pass),
    /// A run of feed moves from rest to rest (or one dense rapid).
    Section(Section),
    /// What the pass before it does to the machine's motion and state (nothing is written).
    Event(Event),
}

/// The timeline between sections (SPEC.md "The whole timeline"): what a passthrough block does
/// to the machine besides standing still.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Event {
    /// The machine stands for this long (G4).
    Dwell { s: f64 },
    /// The controller's own G0 from `from` to `to` (mm, absolute), a straight line rest to
    /// rest. `known`: the post knows where it starts and how the drives stand there; else
    /// `from` is the position the program assumes.
    Rapid { from: Vec3, to: Vec3, known: bool },
    /// After it the machine's state is not known: a pause (M0, M1, M60), a tool change, or a
    /// move the post does not follow (G28/G30, G53). The next section starts from rest.
    Unknown,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Pass {
    /// Exact source text of the block, without the line ending (for a feed block that also
    /// holds other words, the block with its motion words removed).
    pub text: String,
    /// 1-based source line.
    pub line: u32,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Section {
    /// Where the machine stands when the section starts (mm, absolute).
    pub start: Vec3,
    pub moves: Vec<Move>,
    /// What of the blocks inside the section may stand among its dense blocks (SPEC.md "Clean
    /// dense sections"): comments and motion-synchronised outputs on their own lines, S words
    /// on the dense block at their instant. Everything else of those blocks is written before
    /// or after the section.
    pub inline: Vec<InlinePass>,
    /// How the dense blocks of this section must be written to fit the program around them.
    pub output: OutputMode,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Move {
    pub curve: Curve,
    pub feed: Feed,
    /// 1-based source line and span of the block.
    pub line: u32,
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Feed {
    /// G94: path feed in mm/s (already converted from the program's units per minute).
    Rate { mm_s: f64 },
    /// G93: the block takes this long.
    InverseTime { duration_s: f64 },
    /// G0: as fast as the axes' velocity and acceleration limits allow.
    Rapid,
}

#[derive(Clone, Debug, PartialEq)]
pub struct InlinePass {
    /// Its instant: once this many moves of the section are done (0: the section's start).
    pub after_moves: usize,
    pub pass: Pass,
    pub kind: Inline,
}

/// How an inline block is written inside a section.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Inline {
    /// Its text on a line of its own (a comment, an M62-M65 or M67/M68 output), before the
    /// dense block that starts at its instant.
    Line,
    /// An S word (the text, `S1000`), written on the dense block that starts at its instant.
    Spindle,
}

#[derive(Clone, Debug, PartialEq)]
pub struct OutputMode {
    /// G20 in force: the program's coordinates are in inches.
    pub inch: bool,
    /// G20 in force, and the dense blocks written in mm all the same, the section standing
    /// between a `G21` and a `G20` (4 decimals of an inch are 2.54 um steps, far coarser than
    /// the corrections; of a mm, 0.1 um). Every dialect but Fanuc's: Fanuc and Haas controls
    /// take the units at the program's start only.
    pub dense_mm: bool,
    /// G91 in force: coordinates are written as increments.
    pub incremental: bool,
    /// G93 was in force in the input (then no `G94` follows the section).
    pub inverse_time: bool,
    /// The F word in force after the section, as the program wrote it (its units per minute), to restore after `G94`.
    pub feed: Option<f64>,
}

impl OutputMode {
    /// The dense blocks' coordinates are in inches.
    pub fn writes_inch(&self) -> bool {
        self.inch && !self.dense_mm
    }
}

/// Interprets a parsed program. Never panics; errors are reported with the block's span.
pub fn interpret(program: &Program, src: &str, options: &Options) -> (Toolpath, Vec<Diagnostic>) {
    state::Interp::new(src, options).run(program)
}

/// Parses and interprets a whole text: a program in the RS274/NGC language (parameters,
/// expressions, O-words: `syntax::ngc::uses_language`) is run by `lang`, loading the
/// subroutine files `o<name> call` names through `subs`; any other streams through
/// `syntax::parse_each` and [`Interpreter`]. The diagnostics of both stages come out together,
/// in source order.
pub fn front_end(src: &str, options: &Options, subs: lang::Resolver) -> (Toolpath, Vec<Diagnostic>) {
    if crate::syntax::ngc::uses_language(src) {
        return lang::run(src, options, subs);
    }
    // Each block is interpreted as the parser hands it over: the program is never held whole.
    let mut interpreter = Interpreter::new(src, options);
    let (_, tail, mut diags) = crate::syntax::parse_each(src, &mut |b| interpreter.block(b));
    let (toolpath, more) = interpreter.finish(tail);
    diags.extend(more);
    diags.sort_by_key(|d| d.span.start);
    (toolpath, diags)
}

/// [`interpret`] block by block, as the parser hands them over (see `syntax::parse_each`):
/// the program is never held whole.
pub struct Interpreter<'a> {
    state: state::Interp<'a>,
    last_line: u32,
}

impl<'a> Interpreter<'a> {
    pub fn new(src: &'a str, options: &'a Options) -> Self {
        Interpreter { state: state::Interp::new(src, options), last_line: 0 }
    }

    /// The next block of the program.
    pub fn block(&mut self, b: &crate::syntax::Block) {
        self.last_line = b.line;
        self.state.block(b);
    }

    /// The toolpath, after the last block; `tail` is the text after the program end.
    pub fn finish(self, tail: crate::diag::Span) -> (Toolpath, Vec<Diagnostic>) {
        self.state.finish(self.last_line, tail)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::render_all;
    use crate::geometry::Curve;

    fn run(src: &str) -> (Toolpath, Vec<Diagnostic>) {
        let (p, mut d) = crate::syntax::parse(src);
        let (t, more) = interpret(&p, src, &Options::default());
        d.extend(more);
        (t, d)
    }

    /// The toolpath as one line per item: `P text` for a pass, `S start -> end (n moves, inline)`.
    fn check(src: &str, expected: &str) {
        let (t, d) = run(src);
        let errors = render_all("t", src, &d);
        let mut out = String::new();
        for item in &t.items {
            match item {
                Item::Pass(p) => out.push_str(&format!("P{} {}\n", p.line, p.text)),
                Item::Event(e) => out.push_str(&format!("E {e:?}\n")),
                Item::Section(s) => {
                    let end = s.moves.last().map(|m| m.curve.end_point()).unwrap_or(s.start);
                    out.push_str(&format!(
                        "S ({},{},{}) -> ({},{},{}) moves={} inline={:?} inch={} inc={} g93={} f={:?}\n",
                        s.start.x,
                        s.start.y,
                        s.start.z,
                        end.x,
                        end.y,
                        end.z,
                        s.moves.len(),
                        s.inline.iter().map(|i| (i.after_moves, i.pass.text.as_str())).collect::<Vec<_>>(),
                        s.output.inch,
                        s.output.incremental,
                        s.output.inverse_time,
                        s.output.feed
                    ));
                }
            }
        }
        out.push_str(&errors);
        assert_eq!(out.trim_end(), expected.trim_end(), "\n{src}");
    }

    #[test]
    fn sections_and_passes() {
        check(
            "G21 G90\nG0 X0 Y0 Z0\nG1 X10 F600 (cut)\n(mid)\nF300\nY10\nM8\nG1 X0 M30\n%\n",
            "P1 G21 G90\nP2 G0 X0 Y0 Z0\nS (0,0,0) -> (10,10,0) moves=2 inline=[(1, \"(cut)\"), (1, \"(mid)\")] inch=false inc=false g93=false f=Some(300.0)\nP7 M8\nS (10,10,0) -> (0,10,0) moves=1 inline=[] inch=false inc=false g93=false f=Some(300.0)\nP8 M30\nP9 %",
        );
    }

    #[test]
    fn rapids_from_a_known_start_are_sections_of_their_own() {
        // SPEC.md "The whole timeline": the first positioning move passes through (its start
        // is not known), the next G0 is a dense rapid with its text as a comment before it and
        // its other words before that; after a tool change the first G0 passes again, given its
        // modal G0; a dwell and a pause are events of the timeline.
        check(
            "G0 X1 Y1 Z5\nN5 G0 Z1 M8 (down)\nG1 Z0 F60\nG4 P0.5\nT2 M6\nG0 Z3\nX2\nM0\nY2\nM30\n",
            "P1 G0 X1 Y1 Z5\nE Rapid { from: [[0.0, 0.0, 0.0]], to: [[1.0, 1.0, 5.0]], known: false }\n\
             P2 (N5 G0 Z1 M8 [down])\nP2 N5   M8\nS (1,1,5) -> (1,1,1) moves=1 inline=[] inch=false inc=false g93=false f=None\n\
             S (1,1,1) -> (1,1,0) moves=1 inline=[] inch=false inc=false g93=false f=Some(60.0)\nP4 G4 P0.5\nE Dwell { s: 0.5 }\n\
             P5 T2 M6\nE Unknown\nP6 G0 Z3\nE Rapid { from: [[1.0, 1.0, 0.0]], to: [[1.0, 1.0, 3.0]], known: false }\n\
             P7 (X2)\nS (1,1,3) -> (2,1,3) moves=1 inline=[] inch=false inc=false g93=false f=Some(60.0)\nP8 M0\nE Unknown\n\
             P9 G0 Y2\nE Rapid { from: [[2.0, 1.0, 3.0]], to: [[2.0, 2.0, 3.0]], known: false }\nP10 M30",
        );
        // Under --rapids controller every G0 passes through as it stands, from a known start an
        // event the post predicts.
        let src = "G0 X1 Y1 Z5\nZ1\nM30\n";
        let (p, _) = crate::syntax::parse(src);
        let options = Options { rapids: Rapids::Controller, ..Options::default() };
        let (t, _) = interpret(&p, src, &options);
        assert_eq!(t.items[2], Item::Pass(Pass { text: "Z1".into(), line: 2 }));
        assert_eq!(
            t.items[3],
            Item::Event(Event::Rapid { from: Vec3::new(1.0, 1.0, 5.0), to: Vec3::new(1.0, 1.0, 1.0), known: true })
        );
    }

    #[test]
    fn only_comments_outputs_and_spindle_words_stay_inside_a_section() {
        // SPEC.md "Clean dense sections": a plane code that changes nothing goes after the
        // section (with its N), the words of a zero-length move, an N alone and an F nowhere (the
        // feed in force is restored after the section); S rides on the motion at its instant,
        // M62 stays at its instant, M3 ends the section. After the last move, blocks pass as
        // they stand.
        check(
            "G17 G0 X0 Y0\nN10 G1 X1 F600 S100 (a)\nN20\nG1 X1\nN30 G17 S200\nF300\nX2 (b)\nM62 P1\nG1 X3 F400 (c)\nM3 S300\nX4\nG1 X4 F500\nM30\n",
            "P1 G17 G0 X0 Y0\nS (0,0,0) -> (3,0,0) moves=3 inline=[(0, \"S100\"), (1, \"(a)\"), (1, \"S200\"), (2, \"(b)\"), (2, \"M62 P1\"), (3, \"(c)\")] inch=false inc=false g93=false f=Some(400.0)\nP5 N30 G17\nP10 M3 S300\nS (3,0,0) -> (4,0,0) moves=1 inline=[] inch=false inc=false g93=false f=Some(400.0)\nP12 G1 X4 F500\nP13 M30",
        );
    }

    #[test]
    fn units_and_modes() {
        check(
            "G20 G0 X0 Y0 Z0\nG91 G1 X1 F10\nX1\nG90\nG93 G1 X0 F2\n",
            "P1 G20 G0 X0 Y0 Z0\nP2 G91\nS (0,0,0) -> (50.8,0,0) moves=2 inline=[] inch=true inc=true g93=false f=Some(10.0)\nP4 G90\nP5 G93\nS (50.8,0,0) -> (0,0,0) moves=1 inline=[] inch=true inc=false g93=true f=Some(2.0)\nt:5:1: warning: the program has neither M2/M30 nor a closing '%'\n  = hint: it is read to the end of the file; add M30 to make the end explicit",
        );
    }

    #[test]
    fn errors() {
        check(
            "G0 X0 Y0\nG1 X1\nG2 X1 F100\nG0 X0 Y0\nG1 X1 A5 F100\nG61 R1\nM2\n",
            "P1 G0 X0 Y0\nP4 G0 X0 Y0\nP7 M2\n\
             t:2:1: error: Cannot do G1 with zero feed rate\n  = hint: set the feed with an F word before the first feed move\n\
             t:3:1: error: R, I, J and K words all missing for arc\n  = hint: give the centre with I J or the radius with R\n\
             t:5:7: error: rotary axis word A5 in a feed move: rotary axes are not supported yet\n  = hint: rotary words pass through only in G0 and other blocks that do not cut\n\
             t:6:5: error: R word with no G code that uses it",
        );
    }

    #[test]
    fn zero_length_moves_keep_their_time_only_under_inverse_time() {
        check(
            "G0 X0 Y0\nG93 G1 X1 F60000\nX1 F60000\nX2 F60000\nG94 G1 X2 F600\nX3\nM30\n",
            "P1 G0 X0 Y0\nP2 G93\nS (0,0,0) -> (2,0,0) moves=3 inline=[] inch=false inc=false g93=true f=Some(60000.0)\nP5 G94 G1 X2 F600\nS (2,0,0) -> (3,0,0) moves=1 inline=[] inch=false inc=false g93=false f=Some(600.0)\nP7 M30",
        );
    }

    #[test]
    fn arcs_and_splines() {
        let (t, d) = run("G0 X0 Y0 Z0\nG3 X0 Y0 I5 Z-2 P2 F100\nG5 X10 Y0 I2 J2 P-2 Q2\nG5.1 X20 Y0 I5 J5\nM2\n");
        assert!(!crate::diag::has_errors(&d), "{d:?}");
        let Item::Section(s) = &t.items[1] else { panic!("{:?}", t.items) };
        assert_eq!(s.moves.len(), 3);
        let Curve::Arc(a) = &s.moves[0].curve else { panic!() };
        assert!((a.sweep - 4.0 * std::f64::consts::PI).abs() < 1e-12);
        assert_eq!(a.end, Vec3::new(0.0, 0.0, -2.0));
        let Curve::Nurbs(n) = &s.moves[1].curve else { panic!() };
        assert_eq!(n.points[1], Vec3::new(2.0, 2.0, -2.0));
        assert_eq!(n.points[2], Vec3::new(8.0, 2.0, -2.0));
    }

    #[test]
    fn nurbs_blocks() {
        let src = "G0 X0 Y0 Z0\nF100\nG5.2 P1 L3\nX0 Y1 P1\nX2 Y2 P1\nX2 Y0 P1\nX0 Y0 P2\nG5.3\nG6.2 P3 K0 X0 Y0 R1\nX1 Y1 R1 K0\nX2 Y0 R2 K0\nX3 Y1 R1 K1\nK2\nK2\nK2\nM2\n";
        let (t, d) = run(src);
        assert!(!crate::diag::has_errors(&d), "{d:?}");
        let kinds: Vec<_> = t.items.iter().map(|i| matches!(i, Item::Section(_))).collect();
        let Item::Section(s) = &t.items[2] else { panic!("{kinds:?}") };
        assert_eq!(s.moves.len(), 2);
        let Curve::Nurbs(a) = &s.moves[0].curve else { panic!() };
        assert_eq!((a.degree, a.points.len(), a.knots.len()), (2, 5, 8));
        assert_eq!(a.weights, vec![1.0, 1.0, 1.0, 1.0, 2.0]);
        let Curve::Nurbs(b) = &s.moves[1].curve else { panic!() };
        assert_eq!(b.knots, vec![0.0, 0.0, 0.0, 1.0, 2.0, 2.0, 2.0]);
        assert_eq!(b.weights, vec![1.0, 1.0, 2.0, 1.0]);
    }

    #[test]
    fn known_positions() {
        let warned = |src: &str| run(src).1.iter().any(|d| d.message.starts_with("feed move from a position"));
        assert!(warned("G0 X0 Y0 Z0\nG43 H1\nG1 Z-1 F100\nM2\n"));
        assert!(!warned("G0 X0 Y0 Z0\nG43 H1\nG1 X1 F100\nM2\n"));
        assert!(!warned("G92 X0 Y0 Z0\nG1 X1 F100\nM2\n"));
        // G28 ends at its stored position (#5161-#5163, 0 at the start): known.
        assert!(!warned("G0 X0 Y0 Z0\nG28\nG1 X1 F100\nM2\n"));
        let (t, d) = run("G0 X0 Y0 Z0 A90\nG1 X1 F100\nM2\n");
        assert!(!crate::diag::has_errors(&d), "{d:?}");
        assert_eq!(t.items.len(), 3);
    }

    #[test]
    fn a_known_start_makes_the_first_rapid_dense() {
        let src = "G21 G90\nG0 X10 Y5 Z2\nG1 X20 F600\nM30\n";
        let (p, _) = crate::syntax::parse(src);
        let sections = |t: &Toolpath| t.items.iter().filter(|i| matches!(i, Item::Section(_))).count();
        // Unknown start: the first G0 is the controller's (an event), one section (the cut).
        let (t, d) = interpret(&p, src, &Options::default());
        assert!(d.is_empty(), "{d:?}");
        assert!(t.items.iter().any(|i| matches!(i, Item::Event(Event::Rapid { known: false, .. }))));
        assert_eq!(sections(&t), 1);
        // Known start: the G0 is a dense section from there, then the cut.
        let start = Some(Vec3::new(0.0, 0.0, 50.0));
        let (t, d) = interpret(&p, src, &Options { start, ..Options::default() });
        assert!(d.is_empty(), "{d:?}");
        assert_eq!(sections(&t), 2);
        let Some(Item::Section(s)) = t.items.iter().find(|i| matches!(i, Item::Section(_))) else { panic!() };
        assert_eq!(s.start, Vec3::new(0.0, 0.0, 50.0));
        assert!(s.moves.iter().all(|m| m.feed == Feed::Rapid));
        // A tool change makes the state unknown again, unless it holds the machine in place.
        let src = "G21 G90\nG0 X10 Y5 Z2\nT1 M6\nG0 X20\nG1 X30 F600\nM30\n";
        let (p, _) = crate::syntax::parse(src);
        let (t, _) = interpret(&p, src, &Options { start, ..Options::default() });
        assert!(t.items.iter().any(|i| matches!(i, Item::Event(Event::Unknown))));
        assert_eq!(sections(&t), 2);
        let (t, _) = interpret(&p, src, &Options { start, pauses_hold: true, ..Options::default() });
        assert!(!t.items.iter().any(|i| matches!(i, Item::Event(Event::Unknown))));
        assert_eq!(sections(&t), 3);
    }

    #[test]
    fn grbl_and_fanuc_start_in_g0() {
        let src = "G21 G90\nX10 Y5\nG1 X20 F600\nM30\n";
        let (_, d) = run(src);
        assert_eq!(d[0].message, "X word with no motion mode in force (G80 or none yet)");
        for dialect in [Dialect::Grbl, Dialect::Fanuc] {
            let (p, _) = crate::syntax::parse(src);
            let (t, d) = interpret(&p, src, &Options { dialect, ..Options::default() });
            assert!(d.is_empty(), "{d:?}");
            let Some(Item::Section(s)) = t.items.iter().find(|i| matches!(i, Item::Section(_))) else { panic!() };
            assert_eq!(s.start, Vec3::new(10.0, 5.0, 0.0));
        }
        assert_eq!(Dialect::from_name("grbl"), Some(Dialect::Grbl));
        assert_eq!(Dialect::from_name("mach3"), None);
    }

    #[test]
    fn feed_across_units() {
        let (t, _) = run("G20 G0 X0 Y0 Z0\nF10\nG21\nG1 X1\nM2\n");
        let Some(Item::Section(s)) = t.items.iter().find(|i| matches!(i, Item::Section(_))) else { panic!() };
        assert_eq!(s.moves[0].feed, Feed::Rate { mm_s: 10.0 * 25.4 / 60.0 });
        assert_eq!(s.output.feed, Some(254.0));
    }
}
