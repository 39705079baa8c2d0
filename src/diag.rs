//! Diagnostics: a message about a byte span of one input, rendered as
//! `FILE:LINE:COL: error: MESSAGE` with `= hint:` lines, like rustc.

use std::fmt::Write as _;

/// A half-open byte range `start..end` of the input text.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Span {
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(start: usize, end: usize) -> Self {
        Span { start, end }
    }
    /// The smallest span covering both.
    pub fn join(self, other: Span) -> Span {
        Span::new(self.start.min(other.start), self.end.max(other.end))
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Severity {
    Error,
    Warning,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Diagnostic {
    pub severity: Severity,
    pub span: Span,
    pub message: String,
    pub hints: Vec<String>,
}

impl Diagnostic {
    pub fn error(span: Span, message: impl Into<String>) -> Self {
        Diagnostic { severity: Severity::Error, span, message: message.into(), hints: Vec::new() }
    }
    pub fn warning(span: Span, message: impl Into<String>) -> Self {
        Diagnostic { severity: Severity::Warning, span, message: message.into(), hints: Vec::new() }
    }
    pub fn with_hint(mut self, hint: impl Into<String>) -> Self {
        self.hints.push(hint.into());
        self
    }
    pub fn is_error(&self) -> bool {
        self.severity == Severity::Error
    }
}

/// True when any diagnostic is an error (warnings do not fail a job).
pub fn has_errors(diags: &[Diagnostic]) -> bool {
    diags.iter().any(Diagnostic::is_error)
}

/// Line starts of a text, to turn byte offsets into 1-based line and column.
pub struct LineIndex {
    starts: Vec<usize>,
}

impl LineIndex {
    pub fn new(src: &str) -> Self {
        let mut starts = vec![0];
        starts.extend(src.bytes().enumerate().filter(|&(_, b)| b == b'\n').map(|(i, _)| i + 1));
        LineIndex { starts }
    }

    /// 1-based line and column (column counted in characters) of a byte offset.
    pub fn line_col(&self, src: &str, offset: usize) -> (usize, usize) {
        let offset = offset.min(src.len());
        let line = self.starts.partition_point(|&s| s <= offset) - 1;
        let start = self.starts[line];
        let col = src.get(start..offset).map_or(offset - start, |s| s.chars().count());
        (line + 1, col + 1)
    }
}

/// Renders one diagnostic as `FILE:LINE:COL: error: MESSAGE` plus its hints, each line ending in `\n`.
pub fn render(file: &str, src: &str, index: &LineIndex, d: &Diagnostic) -> String {
    let (line, col) = index.line_col(src, d.span.start);
    let kind = match d.severity {
        Severity::Error => "error",
        Severity::Warning => "warning",
    };
    let mut out = format!("{file}:{line}:{col}: {kind}: {}\n", d.message);
    for h in &d.hints {
        let _ = writeln!(out, "  = hint: {h}");
    }
    out
}

/// Renders all diagnostics of one file in order.
pub fn render_all(file: &str, src: &str, diags: &[Diagnostic]) -> String {
    // Nothing to say: no index of the lines (some 10 ms on a program of 120,000 lines).
    if diags.is_empty() {
        return String::new();
    }
    let index = LineIndex::new(src);
    diags.iter().map(|d| render(file, src, &index, d)).collect()
}

/// Each diagnostic as `LINE:COL: MESSAGE`, for the tests of the validators.
#[cfg(test)]
pub(crate) fn line_col_messages(src: &str, diags: &[Diagnostic]) -> Vec<String> {
    let index = LineIndex::new(src);
    diags
        .iter()
        .map(|d| {
            let (l, c) = index.line_col(src, d.span.start);
            format!("{l}:{c}: {}", d.message)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(src: &str, offset: usize, expected: (usize, usize)) {
        assert_eq!(LineIndex::new(src).line_col(src, offset), expected);
    }

    #[test]
    fn line_col() {
        check("G1 X1\nG1 Y2\n", 0, (1, 1));
        check("G1 X1\nG1 Y2\n", 6, (2, 1));
        check("G1 X1\nG1 Y2\n", 9, (2, 4));
        check("G1 X1\r\nG1 Y2", 7, (2, 1));
        check("(é) X", 5, (1, 5));
    }

    #[test]
    fn renders_hints() {
        let d = Diagnostic::error(Span::new(3, 5), "bad word").with_hint("write X1.0");
        assert_eq!(render_all("a.nc", "G1 X?\n", &[d]), "a.nc:1:4: error: bad word\n  = hint: write X1.0\n");
    }
}
