//! The RS274/NGC language: programs with parameters, expressions or O-words. Their lines
//! (`syntax::ngc`) are run with a program counter (calls, conditions and loops jump), each
//! executed line evaluated into a plain block (its text with the values written out) that
//! the block interpreter (`state.rs`) takes as it takes a parsed one. A move keeps the span
//! of the source line that made it; a subroutine file's moves keep the span of the call in the
//! main program. Programs without the language never come here (`uses_language`).

mod control;
mod eval;
mod flow;
mod text;

use std::collections::HashMap;
use std::rc::Rc;

use super::offsets;
use super::state::Interp;
use super::{Options, Toolpath};
use crate::diag::{Diagnostic, Span};
use crate::syntax::ngc::{self, Line, OKind};
use crate::syntax::{Block, ProgramEnd, check_block, lexer};
use eval::{Params, View, eval};
use flow::Source;

/// Loops run at most this many iterations in all, and calls nest at most this deep, unless the
/// options say otherwise: a program that loops or recurses forever is stopped, located.
pub const DEFAULT_MAX_ITERATIONS: u64 = 1_000_000;
pub const MAX_CALL_DEPTH: usize = 100;

/// The text of subroutine file `name.ngc` (`o<name> call`), or `None` where there is none.
pub type Resolver<'r> = &'r dyn Fn(&str) -> Option<String>;

/// Subroutine files by name (`o<name> call` loads `name.ngc`), read beforehand by the binary
/// for the jobs that take options rather than a resolver (`post`, `batch`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SubFiles(std::collections::BTreeMap<String, String>);

impl SubFiles {
    pub fn get(&self, name: &str) -> Option<String> {
        self.0.get(name).cloned()
    }

    /// The files that `src` calls and those they call in turn, through `read`.
    pub fn gather(src: &str, read: Resolver) -> SubFiles {
        let mut files = SubFiles::default();
        let mut todo = vec![src.to_string()];
        while let Some(text) = todo.pop() {
            if !ngc::uses_language(&text) {
                continue;
            }
            let (lines, _, _) = ngc::parse_lines(&text);
            for o in lines.iter().filter_map(|l| l.oword.as_ref()) {
                let name = o.label.trim_start_matches('<').trim_end_matches('>');
                if o.kind != OKind::Call || !o.named || files.0.contains_key(name) {
                    continue;
                }
                if let Some(t) = read(name) {
                    files.0.insert(name.to_string(), t.clone());
                    todo.push(t);
                }
            }
        }
        files
    }
}

/// Interprets a program in the language; see the module doc.
pub fn run(src: &str, options: &Options, subs: Resolver) -> (Toolpath, Vec<Diagnostic>) {
    let (lines, tail, mut diags) = ngc::parse_lines(src);
    let last_line = lines.last().map_or(0, |l| l.line);
    let last_span = lines.iter().rev().find(|l| !src[l.span.start..l.span.end].trim().is_empty()).map(|l| l.span);
    let (main, more) = Source::new(String::new(), src.to_string(), lines);
    // Subroutines nested or never closed: the flow is not known, nothing runs.
    let structure_ok = more.is_empty();
    diags.extend(more);
    let mut r = Run {
        interp: Interp::new(src, options),
        params: Params::default(),
        sources: vec![Rc::new(main)],
        files: HashMap::new(),
        frames: Vec::new(),
        repeats: Vec::new(),
        diags,
        reported: Default::default(),
        iterations: 0,
        max_iterations: options.max_iterations.unwrap_or(DEFAULT_MAX_ITERATIONS),
        seen_words: false,
        opened: false,
        subs,
    };
    let end = if structure_ok { r.exec() } else { Ended::Aborted };
    let tail = match end {
        Ended::End(ProgramEnd::Percent { .. }) => tail,
        // The text after M2/M30 passes through unread, unless subroutines are defined there.
        Ended::End(ProgramEnd::M2M30 { block }) => {
            let main = &r.sources[0];
            match main.lines.get(block) {
                Some(l) if !main.lines[block..].iter().any(|l| l.oword.is_some()) => {
                    let after = src[l.span.end..].find('\n').map_or(src.len(), |k| l.span.end + k + 1);
                    Span::new(after, src.len())
                }
                _ => Span::new(src.len(), src.len()),
            }
        }
        Ended::RanOut => {
            r.diags.push(
                Diagnostic::warning(last_span.unwrap_or_default(), "the program has neither M2/M30 nor a closing '%'")
                    .with_hint("it is read to the end of the file; add M30 to make the end explicit"),
            );
            Span::new(src.len(), src.len())
        }
        Ended::Aborted => Span::new(src.len(), src.len()),
    };
    let Run { interp, mut diags, .. } = r;
    let (toolpath, more) = interp.finish(last_line, tail);
    diags.extend(more);
    diags.sort_by_key(|d| d.span.start);
    (toolpath, diags)
}

/// A subroutine call in progress.
struct Frame {
    label: Box<str>,
    /// Where to go on return: the caller's source and the line after the call.
    back: (usize, usize),
    saved: [f64; 30],
    /// The call in the main program that this call descends from (its span and line).
    site: Option<(Span, u32)>,
}

struct Run<'a, 'r> {
    interp: Interp<'a>,
    params: Params,
    sources: Vec<Rc<Source>>,
    /// Subroutine files loaded, by name -> index in `sources`.
    files: HashMap<Box<str>, usize>,
    frames: Vec<Frame>,
    /// The repeat loops in progress: call depth, label, `repeat` line, iterations left.
    repeats: Vec<(usize, Box<str>, usize, u64)>,
    diags: Vec<Diagnostic>,
    /// The places (source, span) already reported.
    reported: std::collections::HashSet<(usize, Span)>,
    iterations: u64,
    max_iterations: u64,
    seen_words: bool,
    /// An opening `%` was read.
    opened: bool,
    subs: Resolver<'r>,
}

/// How a run ended.
enum Ended {
    /// M2/M30 (`block`: its line in the main program, `usize::MAX` elsewhere) or a closing `%`.
    End(ProgramEnd),
    /// The main program's lines ran out.
    RanOut,
    /// An error the run could not go on after.
    Aborted,
}

/// Where execution goes after a line.
enum Next {
    At(usize, usize),
    End(ProgramEnd),
    /// An error the run cannot go on after (the flow is not known).
    Abort,
}

impl Run<'_, '_> {
    /// Runs from the first line of the main program to its end.
    fn exec(&mut self) -> Ended {
        let (mut s, mut pc) = (0, 0);
        loop {
            let source = Rc::clone(&self.sources[s]);
            let Some(line) = source.lines.get(pc) else {
                if let Some(f) = self.frames.last() {
                    let span =
                        self.sources[s].subs.get(&f.label).map_or_else(Span::default, |&(a, _)| source.lines[a].span);
                    self.diags.push(Diagnostic::error(
                        span,
                        format!("subroutine o{} runs past the end of its text", f.label),
                    ));
                    return Ended::Aborted;
                }
                return Ended::RanOut;
            };
            let next = match &line.oword {
                Some(o) => self.oword(&source, s, pc, o),
                None => self.plain(&source, s, pc, line),
            };
            match next {
                Next::At(a, b) => (s, pc) = (a, b),
                Next::End(e) => return Ended::End(e),
                Next::Abort => return Ended::Aborted,
            }
        }
    }

    /// Where a line of source `s` is reported: its own span in the main program, the call's
    /// for a subroutine file.
    fn site(&self, s: usize, l: &Line) -> (Span, u32) {
        if s == 0 {
            return (l.span, l.line);
        }
        self.frames.iter().rev().find_map(|f| f.site).unwrap_or((l.span, l.line))
    }

    fn view(&self, line: u32) -> View {
        let i = &self.interp;
        let k = i.scale();
        View {
            pos: [i.pos[0] / k, i.pos[1] / k, i.pos[2] / k],
            inch: i.inch,
            incremental: i.incremental,
            inverse_time: i.inverse_time,
            feed: i.feed_in_units().unwrap_or(0.0),
            plane: match i.plane {
                crate::geometry::Plane::XY => 170,
                crate::geometry::Plane::ZX => 180,
                crate::geometry::Plane::YZ => 190,
            },
            coord: i.coord_system(),
            motion: i.motion_mode().map_or(-1.0, f64::from),
            line,
            tool: i.tool_parameters(),
        }
    }

    /// An error at `span`, with the subroutine file's location where the line is not the main
    /// program's.
    fn error(&mut self, s: usize, l: &Line, mut d: Diagnostic) {
        // One diagnostic per place of a source: a loop repeats its line's error at most once.
        if !self.reported.insert((s, d.span)) {
            return;
        }
        if s != 0 {
            let src = &self.sources[s];
            let (line, col) = text::line_col(&src.text, d.span.start);
            d.message = format!("{}:{line}:{col}: {}", src.name, d.message);
            d.span = self.site(s, l).0;
        }
        self.diags.push(d);
    }

    /// A line without an O-word: its values, then its assignments, then its block.
    fn plain(&mut self, source: &Source, s: usize, pc: usize, l: &Line) -> Next {
        let next = Next::At(s, pc + 1);
        let (site, line_no) = self.site(s, l);
        if l.deleted && self.interp.block_delete() {
            let b = Block { span: site, line: line_no, deleted: true, ..Block::default() };
            self.interp.block_evaluated(&b, &source.text[l.span.start..l.span.end]);
            return next;
        }
        let view = self.view(line_no);
        // Every value of the line is read before any of its parameters is set.
        let mut values = Vec::with_capacity(l.words.len());
        for w in &l.words {
            match eval(&w.value, &self.params, &view) {
                Ok(v) if v.is_finite() => values.push(v),
                Ok(v) => {
                    let d = Diagnostic::error(
                        w.span,
                        format!("{} word's value {v} is not a finite number", w.letter as char),
                    );
                    self.error(s, l, d);
                    return next;
                }
                Err(d) => {
                    self.error(s, l, d);
                    return next;
                }
            }
        }
        let mut sets = Vec::with_capacity(l.assigns.len());
        for a in &l.assigns {
            let target = match &a.target {
                crate::syntax::expr::Expr::Param(i, span) => {
                    eval(i, &self.params, &view).and_then(|n| eval::param_number(n, *span)).map(Target::Numbered)
                }
                crate::syntax::expr::Expr::Named(n, _) => Ok(Target::Named(n.clone())),
                _ => Ok(Target::Numbered(0)),
            };
            match (target, eval(&a.value, &self.params, &view)) {
                (Ok(t), Ok(v)) => sets.push((t, v)),
                (Err(d), _) | (_, Err(d)) => {
                    self.error(s, l, d);
                    return next;
                }
            }
        }
        for (t, v) in sets {
            match t {
                Target::Numbered(n) => {
                    self.params.set(n, v);
                    // The offsets' parameters live with the block interpreter's offsets.
                    if (offsets::FIRST..=offsets::LAST).contains(&n) {
                        self.interp.off.set(n, v);
                    }
                }
                Target::Named(n) => self.params.set_named(&n, v),
            }
        }
        if l.words.is_empty() && l.comments.is_empty() && !l.percent && l.number.is_none() && !l.assigns.is_empty() {
            return next;
        }
        let (concrete, pieces) = text::concrete(&source.text, l, &values, &self.params, &view);
        let base = site.start;
        let mut words = Vec::with_capacity(l.words.len());
        let mut comments = Vec::with_capacity(l.comments.len());
        let info = match lexer::line(&concrete, base, &mut words, &mut comments) {
            Ok(info) => info,
            Err(e) => {
                let d =
                    Diagnostic::error(l.span, format!("the evaluated line '{concrete}' is not G-code: {}", e.message));
                self.error(s, l, d);
                return next;
            }
        };
        let map = |span: Span| {
            pieces.iter().find(|p| p.0.start <= span.start && span.start < p.0.end).map_or(l.span, |p| p.1)
        };
        if let Err(mut d) = check_block(&concrete, base, &words, self.seen_words) {
            d.span = map(d.span);
            self.error(s, l, d);
            return next;
        }
        self.seen_words |= !words.is_empty();
        self.tools(&words);
        let ends = words.iter().any(|w| w.letter == b'M' && matches!(w.code(), Some(20) | Some(300)));
        let b = Block {
            span: site,
            line: line_no,
            deleted: info.deleted,
            number: info.number,
            words,
            comments,
            percent: info.percent,
        };
        let before = self.interp.diags.len();
        self.interp.block_evaluated(&b, &concrete);
        if self.interp.off.dirty {
            self.interp.off.dirty = false;
            for n in offsets::FIRST..=offsets::LAST {
                self.params.set(n, self.interp.off.get(n));
            }
        }
        let new: Vec<Diagnostic> = self.interp.diags.drain(before..).collect();
        for mut d in new {
            if d.span != site {
                d.span = map(d.span);
            }
            self.error(s, l, d);
        }
        if l.percent {
            if self.opened || self.seen_words {
                return Next::End(ProgramEnd::Percent { span: l.span });
            }
            self.opened = true;
        }
        if ends {
            return Next::End(ProgramEnd::M2M30 { block: if s == 0 { pc } else { usize::MAX } });
        }
        next
    }

    /// The tool numbers the system parameters read: T selects, M6 changes.
    fn tools(&mut self, words: &[crate::syntax::Word]) {
        if let Some(t) = words.iter().find(|w| w.letter == b'T') {
            self.params.selected_tool = t.value;
        }
        if words.iter().any(|w| w.letter == b'M' && w.code() == Some(60)) && self.params.selected_tool >= 0.0 {
            self.params.current_tool = self.params.selected_tool;
        }
    }
}

enum Target {
    Numbered(usize),
    Named(Box<str>),
}

#[cfg(test)]
mod tests;
