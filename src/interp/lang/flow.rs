//! The O-words of one source text, indexed once: which lines open and close each
//! subroutine, and each label's O-word lines in order, so that a jump (a false condition, a
//! loop's end, a break) finds its partner line by binary search rather than by scanning.

use std::collections::HashMap;

use crate::diag::{Diagnostic, Span};
use crate::syntax::ngc::{Line, OKind};

/// One source: the main program or a subroutine file, its lines and their O-word index.
pub struct Source {
    /// The file's name as written in diagnostics (`name.ngc`), empty for the main program.
    pub name: String,
    pub text: String,
    pub lines: Vec<Line>,
    /// A sub's label -> the lines of its `sub` and `endsub`.
    pub subs: HashMap<Box<str>, (usize, usize)>,
    /// Each label's O-word lines, in order.
    labels: HashMap<Box<str>, Vec<usize>>,
    /// The `while` lines that close a `do` (the others open a while loop).
    do_ends: Vec<usize>,
}

impl Source {
    /// Indexes the lines; an error names a sub that is never closed, or nested.
    pub fn new(name: String, text: String, lines: Vec<Line>) -> (Source, Vec<Diagnostic>) {
        let mut diags = Vec::new();
        let mut subs = HashMap::new();
        let mut labels: HashMap<Box<str>, Vec<usize>> = HashMap::new();
        let mut open_sub: Option<(Box<str>, usize, Span)> = None;
        let mut open_do: Vec<Box<str>> = Vec::new();
        let mut do_ends = Vec::new();
        for (i, l) in lines.iter().enumerate() {
            let Some(o) = &l.oword else { continue };
            labels.entry(o.label.clone()).or_default().push(i);
            match o.kind {
                OKind::Sub => {
                    if let Some((label, _, _)) = &open_sub {
                        diags.push(
                            Diagnostic::error(
                                o.span,
                                format!("subroutine o{} defined inside subroutine o{label}", o.label),
                            )
                            .with_hint("close the first with endsub before the next sub"),
                        );
                    } else {
                        open_sub = Some((o.label.clone(), i, o.span));
                    }
                }
                OKind::EndSub => match open_sub.take() {
                    Some((label, start, _)) if label == o.label => {
                        subs.insert(label, (start, i));
                    }
                    Some((label, start, span)) => {
                        diags.push(Diagnostic::error(o.span, format!("endsub o{} closes sub o{label}", o.label)));
                        open_sub = Some((label, start, span));
                    }
                    None => diags.push(Diagnostic::error(o.span, format!("endsub o{} without its sub", o.label))),
                },
                OKind::Do => open_do.push(o.label.clone()),
                OKind::While => {
                    if let Some(k) = open_do.iter().rposition(|d| *d == o.label) {
                        open_do.remove(k);
                        do_ends.push(i);
                    }
                }
                _ => {}
            }
        }
        if let Some((label, _, span)) = open_sub {
            diags.push(
                Diagnostic::error(span, format!("subroutine o{label} is never closed"))
                    .with_hint(format!("end it with o{label} endsub")),
            );
        }
        (Source { name, text, lines, subs, labels, do_ends }, diags)
    }

    pub fn closes_do(&self, i: usize) -> bool {
        self.do_ends.binary_search(&i).is_ok()
    }

    /// The first O-word line after `i` with `label` and one of `kinds` (a `While` in `kinds`
    /// matches only a `while` that closes a `do`).
    pub fn next(&self, label: &str, i: usize, kinds: &[OKind]) -> Option<usize> {
        let list = self.labels.get(label)?;
        let from = list.partition_point(|&k| k <= i);
        list[from..].iter().copied().find(|&k| self.matches(k, kinds))
    }

    /// The last O-word line before `i` with `label` and one of `kinds`.
    pub fn prev(&self, label: &str, i: usize, kinds: &[OKind]) -> Option<usize> {
        let list = self.labels.get(label)?;
        let to = list.partition_point(|&k| k < i);
        list[..to].iter().rev().copied().find(|&k| self.matches(k, kinds))
    }

    /// The `while` line before `i` with `label` that opens a while loop (not a do's end).
    pub fn prev_open_while(&self, label: &str, i: usize) -> Option<usize> {
        let list = self.labels.get(label)?;
        let to = list.partition_point(|&k| k < i);
        list[..to]
            .iter()
            .rev()
            .copied()
            .find(|&k| self.lines[k].oword.as_ref().is_some_and(|o| o.kind == OKind::While) && !self.closes_do(k))
    }

    fn matches(&self, k: usize, kinds: &[OKind]) -> bool {
        let Some(o) = &self.lines[k].oword else { return false };
        kinds.contains(&o.kind) && (o.kind != OKind::While || self.closes_do(k))
    }
}
