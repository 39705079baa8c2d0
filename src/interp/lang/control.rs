//! The O-word statements run: conditions, loops (each backward jump counted against the
//! bound), calls and returns, and the loading of subroutine files.

use std::rc::Rc;

use super::eval::{eval, integer};
use super::flow::Source;
use super::{Frame, MAX_CALL_DEPTH, Next, Run};
use crate::diag::Diagnostic;
use crate::syntax::ngc::{self, Line, OKind, OWord};

impl Run<'_, '_> {
    /// One more loop iteration or call; an error once the bound is passed.
    fn count(&mut self, s: usize, l: &Line, o: &OWord) -> bool {
        self.iterations += 1;
        if self.iterations > self.max_iterations {
            let d = Diagnostic::error(
                o.span,
                format!(
                    "o{} stopped after {} loop iterations in all: the program may loop forever",
                    o.label, self.max_iterations
                ),
            )
            .with_hint("the profile key `max_iterations` raises the bound");
            self.error(s, l, d);
            return false;
        }
        true
    }

    pub(super) fn oword(&mut self, source: &Source, s: usize, pc: usize, o: &OWord) -> Next {
        let l = &source.lines[pc];
        let (_, line_no) = self.site(s, l);
        let view = self.view(line_no);
        let mut args = Vec::with_capacity(o.args.len());
        for a in &o.args {
            match eval(a, &self.params, &view) {
                Ok(v) => args.push(v),
                Err(d) => {
                    self.error(s, l, d);
                    return Next::Abort;
                }
            }
        }
        let cond = args.first().is_some_and(|v| *v != 0.0);
        let label = &*o.label;
        let missing = |me: &mut Self, what: &str| {
            let d = Diagnostic::error(
                o.span,
                format!("o{label} {} without its {what}", ngc::keyword(o.kind).to_ascii_lowercase()),
            );
            me.error(s, l, d);
            Next::Abort
        };
        use OKind::*;
        match o.kind {
            Sub => match source.subs.get(label) {
                Some(&(_, end)) => Next::At(s, end + 1),
                None => Next::Abort,
            },
            EndSub | Return => {
                let Some(f) = self.frames.pop() else {
                    // An endsub without its sub was reported when the text was indexed.
                    if o.kind == EndSub {
                        return Next::At(s, pc + 1);
                    }
                    return missing(self, "sub (it is not inside a called subroutine)");
                };
                self.params.leave(&f.saved);
                self.params.value = args.first().copied().unwrap_or(0.0);
                self.params.value_returned = !args.is_empty();
                let depth = self.frames.len();
                self.repeats.retain(|r| r.0 <= depth);
                Next::At(f.back.0, f.back.1)
            }
            Call => self.call(s, pc, l, o, &args),
            If => {
                if cond {
                    return Next::At(s, pc + 1);
                }
                // The next branch whose condition holds, or the else, or the end.
                let mut at = pc;
                loop {
                    let Some(k) = source.next(label, at, &[ElseIf, Else, EndIf]) else { return missing(self, "endif") };
                    let Some(p) = &source.lines[k].oword else { return Next::Abort };
                    if p.kind != ElseIf {
                        return Next::At(s, k + 1);
                    }
                    match p.args.first().map(|a| eval(a, &self.params, &view)) {
                        Some(Ok(v)) if v != 0.0 => return Next::At(s, k + 1),
                        Some(Err(d)) => {
                            self.error(s, &source.lines[k], d);
                            return Next::Abort;
                        }
                        _ => at = k,
                    }
                }
            }
            // A branch that ran reaches the next elseif or else: on to the end.
            ElseIf | Else => match source.next(label, pc, &[EndIf]) {
                Some(k) => Next::At(s, k + 1),
                None => missing(self, "endif"),
            },
            EndIf | Do => Next::At(s, pc + 1),
            While if source.closes_do(pc) => {
                if !cond {
                    return Next::At(s, pc + 1);
                }
                if !self.count(s, l, o) {
                    return Next::Abort;
                }
                match source.prev(label, pc, &[Do]) {
                    Some(k) => Next::At(s, k + 1),
                    None => missing(self, "do"),
                }
            }
            While => {
                if cond {
                    return Next::At(s, pc + 1);
                }
                match source.next(label, pc, &[EndWhile]) {
                    Some(k) => Next::At(s, k + 1),
                    None => missing(self, "endwhile"),
                }
            }
            EndWhile => {
                if !self.count(s, l, o) {
                    return Next::Abort;
                }
                match source.prev_open_while(label, pc) {
                    Some(k) => Next::At(s, k),
                    None => missing(self, "while"),
                }
            }
            Repeat => {
                let n = match integer(args[0], o.span, "repeat count") {
                    Ok(n) => n,
                    Err(d) => {
                        self.error(s, l, d);
                        return Next::Abort;
                    }
                };
                if n <= 0 {
                    return match source.next(label, pc, &[EndRepeat]) {
                        Some(k) => Next::At(s, k + 1),
                        None => missing(self, "endrepeat"),
                    };
                }
                self.repeats.push((self.frames.len(), o.label.clone(), pc, n as u64));
                Next::At(s, pc + 1)
            }
            EndRepeat => {
                let depth = self.frames.len();
                let Some(r) = self.repeats.iter_mut().rev().find(|r| r.0 == depth && *r.1 == *label) else {
                    return missing(self, "repeat");
                };
                r.3 -= 1;
                let (left, start) = (r.3, r.2);
                if left == 0 {
                    self.repeats.retain(|r| !(r.0 == depth && *r.1 == *label));
                    return Next::At(s, pc + 1);
                }
                if !self.count(s, l, o) {
                    return Next::Abort;
                }
                Next::At(s, start + 1)
            }
            Break | Continue => {
                let Some(k) = source.next(label, pc, &[EndWhile, EndRepeat, While]) else {
                    return missing(self, "loop");
                };
                let end = source.lines[k].oword.as_ref().map(|p| p.kind);
                if o.kind == Continue {
                    return Next::At(s, k);
                }
                if end == Some(EndRepeat) {
                    let depth = self.frames.len();
                    self.repeats.retain(|r| !(r.0 == depth && *r.1 == *label));
                }
                Next::At(s, k + 1)
            }
        }
    }

    /// `o... call [args]`: the sub of this source or the main program, or the file `name.ngc`.
    fn call(&mut self, s: usize, pc: usize, l: &Line, o: &OWord, args: &[f64]) -> Next {
        let label = &*o.label;
        let found = [s, 0].into_iter().find_map(|k| self.sources[k].subs.get(label).map(|&(a, _)| (k, a)));
        let target = match found {
            Some(t) => Some(t),
            None => self.load(s, l, o),
        };
        let Some((ts, start)) = target else {
            if !self.diags.iter().any(|d| d.span == self.site(s, l).0 && d.is_error()) {
                let d = Diagnostic::error(o.span, format!("o{label} call: no subroutine o{label} is defined"))
                    .with_hint(if o.named {
                        let file = label.trim_start_matches('<').trim_end_matches('>');
                        format!("define it with o{label} sub ... o{label} endsub, or put {file}.ngc beside the program")
                    } else {
                        format!("define it with o{label} sub ... o{label} endsub")
                    });
                self.error(s, l, d);
            }
            return Next::Abort;
        };
        if self.frames.len() >= MAX_CALL_DEPTH {
            let d = Diagnostic::error(
                o.span,
                format!("o{label} call nested {MAX_CALL_DEPTH} deep: the program may recurse forever"),
            );
            self.error(s, l, d);
            return Next::Abort;
        }
        if !self.count(s, l, o) {
            return Next::Abort;
        }
        let site = if s == 0 { Some((l.span, l.line)) } else { None };
        let saved = self.params.enter(args);
        self.frames.push(Frame { label: o.label.clone(), back: (s, pc + 1), saved, site });
        Next::At(ts, start + 1)
    }

    /// Loads `name.ngc` for `o<name> call`, once; `None` (with a located error where the file
    /// is there but wrong) where it does not define the sub.
    fn load(&mut self, s: usize, l: &Line, o: &OWord) -> Option<(usize, usize)> {
        if !o.named {
            return None;
        }
        let label = &*o.label;
        let file = label.trim_start_matches('<').trim_end_matches('>');
        let k = match self.files.get(label) {
            Some(&k) => k,
            None => {
                let text = (self.subs)(file)?;
                let name = format!("{file}.ngc");
                let (lines, _, diags) = ngc::parse_lines(&text);
                let (src, more) = Source::new(name, text, lines);
                let k = self.sources.len();
                self.sources.push(Rc::new(src));
                self.files.insert(label.into(), k);
                for d in diags.into_iter().chain(more) {
                    self.error(k, l, d);
                }
                k
            }
        };
        match self.sources[k].subs.get(label) {
            Some(&(a, _)) => Some((k, a)),
            None => {
                let d = Diagnostic::error(o.span, format!("{file}.ngc does not define o{label} sub"));
                self.error(s, l, d);
                None
            }
        }
    }
}
