//! G-code text -> `Program`: blocks of words, every node with its byte span. Parsing never
//! fails: it returns the program and the diagnostics of every bad line (the line is dropped
//! from the program and parsing goes on at the next line). The dialect is grammar/gcode.ebnf.

use crate::diag::{Diagnostic, Span};

/// A parsed program: the blocks up to the program end, in source order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    pub blocks: Vec<Block>,
    /// How the program ended; `None` when the text ran out with neither M2/M30 nor a closing `%`.
    pub end: Option<ProgramEnd>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ProgramEnd {
    /// M2 or M30 in block `block` (an index into `Program::blocks`); text after it is not read.
    M2M30 { block: usize },
    /// The closing `%` line; text after it is not read.
    Percent { span: Span },
}

/// One line of the program.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Block {
    /// The line's text without its line ending.
    pub span: Span,
    /// 1-based line number in the file.
    pub line: u32,
    /// The line starts with `/` (block delete).
    pub deleted: bool,
    /// The N word, if any.
    pub number: Option<Word>,
    /// The words in source order, letters upper-cased; N is in `number`, not here.
    pub words: Vec<Word>,
    pub comments: Vec<Comment>,
    /// A `%` tape marker line.
    pub percent: bool,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Word {
    /// Upper-case ASCII letter.
    pub letter: u8,
    pub value: f64,
    /// From the letter to the end of the number.
    pub span: Span,
}

impl Word {
    /// The value times 10 as an integer code, when the value is a multiple of 0.1 to within
    /// 0.001 (G6.2 -> 62, G06.2 -> 62, G1 -> 10); `None` otherwise.
    pub fn code(&self) -> Option<u32> {
        let t = self.value * 10.0;
        let r = t.round();
        (r >= 0.0 && (t - r).abs() <= 0.01 && r < 1.0e6).then_some(r as u32)
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CommentKind {
    /// `( ... )`
    Paren,
    /// `; ...` to the end of the line
    Semicolon,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Comment {
    pub kind: CommentKind,
    /// The whole comment including its delimiters.
    pub span: Span,
}

/// Parses a whole program. Never panics; see the module doc.
pub fn parse(src: &str) -> (Program, Vec<Diagnostic>) {
    let _ = src;
    (Program::default(), vec![Diagnostic::error(Span::default(), "parser not built yet")])
}
