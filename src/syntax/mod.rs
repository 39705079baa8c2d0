//! G-code text -> `Program`: blocks of words, every node with its byte span. Parsing never
//! fails: it returns the program and the diagnostics of every bad line (the line is dropped
//! from the program and parsing goes on at the next line). The dialect is grammar/gcode.ebnf.

pub mod codes;
pub mod expr;
pub mod lexer;
pub mod ngc;

use crate::diag::{Diagnostic, Span};
use codes::Support;
use rayon::prelude::*;

/// A parsed program: the blocks up to the program end, in source order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Program {
    pub blocks: Vec<Block>,
    /// How the program ended; `None` when the text ran out with neither M2/M30 nor a closing `%`.
    pub end: Option<ProgramEnd>,
    /// The text after the program end (M2/M30 or closing `%`), not read: kept to be copied
    /// through verbatim. Empty when the program ran to the end of the text.
    pub tail: Span,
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

/// Texts from this size are parsed in parallel, in pieces of about `PIECE_BYTES`, a few
/// pieces at a time (the next ones while the blocks of these are handed over).
const PARALLEL_FROM_BYTES: usize = 1 << 20;
const PIECE_BYTES: usize = 1 << 17;
const PIECES_AT_ONCE: usize = 2;

/// Parses a whole program. Never panics; see the module doc.
pub fn parse(src: &str) -> (Program, Vec<Diagnostic>) {
    let mut blocks = Vec::with_capacity(src.len() / 24);
    let (end, tail, diags) = parse_each(src, &mut |b| blocks.push(b.clone()));
    (Program { blocks, end, tail }, diags)
}

/// [`parse`] handing each block, in source order, to `each` rather than keeping them: returns
/// the program end (`M2M30 { block }` counts the blocks handed over), the text after it, and
/// the diagnostics.
///
/// A large text is cut at line ends into pieces parsed in parallel, each as if a block with
/// words came before it (the only state a line's parse depends on, besides its line number,
/// which is added afterwards). When the first piece has no such block the text is parsed
/// again in one go, so the result is always the one-pass parse.
pub fn parse_each(src: &str, each: &mut (dyn FnMut(&Block) + Send)) -> (Option<ProgramEnd>, Span, Vec<Diagnostic>) {
    // The whole text as one piece.
    let one_pass = |each: &mut (dyn FnMut(&Block) + Send)| {
        let mut merge = Merge::default();
        merge.add(Piece::parse(src, 0, src.len(), false), each);
        merge.finish(src)
    };
    if src.len() < PARALLEL_FROM_BYTES {
        return one_pass(each);
    }
    let mut cuts = vec![0];
    while let Some(&last) = cuts.last() {
        let target = last + PIECE_BYTES;
        if target >= src.len() {
            break;
        }
        match src.as_bytes()[target..].iter().position(|&b| b == b'\n') {
            Some(k) if target + k + 1 < src.len() => cuts.push(target + k + 1),
            _ => break,
        }
    }
    cuts.push(src.len());
    let ranges: Vec<(usize, usize)> = cuts.windows(2).map(|w| (w[0], w[1])).collect();
    let groups: Vec<&[(usize, usize)]> = ranges.chunks(PIECES_AT_ONCE).collect();
    let parse_group = |g: usize| -> Vec<Piece> {
        groups[g].par_iter().enumerate().map(|(i, &(a, b))| Piece::parse(src, a, b, g > 0 || i > 0)).collect()
    };
    let mut current = parse_group(0);
    if !current[0].seen_words && current[0].end.is_none() {
        return one_pass(each);
    }
    let mut merge = Merge::default();
    // Each group's blocks are handed over while the next group is parsed.
    for g in 0..groups.len() {
        let (ended, next) = rayon::join(
            || current.into_iter().any(|piece| merge.add(piece, each)),
            || (g + 1 < groups.len()).then(|| parse_group(g + 1)),
        );
        if ended {
            break;
        }
        current = next.unwrap_or_default();
    }
    merge.finish(src)
}

/// Joins the pieces of a parse, in order, up to the first program end.
#[derive(Default)]
struct Merge {
    blocks: usize,
    diags: Vec<Diagnostic>,
    lines: u32,
    control_warned: bool,
    pos: usize,
    last_line: Span,
    end: Option<ProgramEnd>,
}

impl Merge {
    /// Adds the next piece, its blocks handed to `each`; true when the program ends in it.
    fn add(&mut self, piece: Piece, each: &mut (dyn FnMut(&Block) + Send)) -> bool {
        let first = self.blocks;
        self.blocks += piece.blocks.len();
        // One block, refilled for each: no allocation per block.
        let mut b = Block::default();
        for f in &piece.blocks {
            (b.span, b.line, b.deleted, b.number, b.percent) =
                (f.span, f.line.saturating_add(self.lines), f.deleted, f.number, f.percent);
            b.words.clear();
            b.words.extend_from_slice(&piece.words[f.words.0..f.words.0 + f.words.1]);
            b.comments.clear();
            b.comments.extend_from_slice(&piece.comments[f.comments.0..f.comments.0 + f.comments.1]);
            each(&b);
        }
        for (i, d) in piece.diags.into_iter().enumerate() {
            if piece.control == Some(i) {
                if self.control_warned {
                    continue;
                }
                self.control_warned = true;
            }
            self.diags.push(d);
        }
        self.lines = self.lines.saturating_add(piece.lines);
        if piece.last_line != Span::default() {
            self.last_line = piece.last_line;
        }
        self.pos = piece.pos;
        if let Some(end) = piece.end {
            self.end = Some(match end {
                ProgramEnd::M2M30 { block } => ProgramEnd::M2M30 { block: first + block },
                e => e,
            });
        }
        self.end.is_some()
    }

    fn finish(mut self, src: &str) -> (Option<ProgramEnd>, Span, Vec<Diagnostic>) {
        let tail = Span::new(self.pos.min(src.len()), src.len());
        if self.end.is_none() {
            self.diags.push(
                Diagnostic::warning(self.last_line, "the program has neither M2/M30 nor a closing '%'")
                    .with_hint("it is read to the end of the file; add M30 to make the end explicit"),
            );
        }
        (self.end, tail, self.diags)
    }
}

/// A block of a piece, its words and comments as (start, count) in the piece's vectors.
struct Flat {
    span: Span,
    line: u32,
    deleted: bool,
    number: Option<Word>,
    words: (usize, usize),
    comments: (usize, usize),
    percent: bool,
}

/// The parse of a run of whole lines.
struct Piece {
    /// The blocks, their words and comments in `words` and `comments` (one vector each for
    /// the piece rather than two per block).
    blocks: Vec<Flat>,
    words: Vec<Word>,
    comments: Vec<Comment>,
    diags: Vec<Diagnostic>,
    /// Index in `diags` of the control-character warning (only the file's first is kept).
    control: Option<usize>,
    lines: u32,
    seen_words: bool,
    last_line: Span,
    /// The program end, with `block` an index into this piece's blocks.
    end: Option<ProgramEnd>,
    /// Where reading stopped.
    pos: usize,
}

impl Piece {
    /// Parses the lines of `src[start..stop]` (`stop` at a line start or the end of the text),
    /// as if a block with words came before `start` when `after_words`.
    fn parse(src: &str, start: usize, stop: usize, after_words: bool) -> Piece {
        let mut piece = Piece {
            blocks: Vec::with_capacity((stop - start) / 24),
            words: Vec::with_capacity((stop - start) / 8),
            comments: Vec::new(),
            diags: Vec::new(),
            control: None,
            lines: 0,
            seen_words: false,
            last_line: Span::default(),
            end: None,
            pos: start,
        };
        let mut words = Vec::with_capacity(16);
        let mut comments = Vec::with_capacity(4);
        let mut opened_percent = false;
        let bytes = src.as_bytes();
        let mut pos = start;
        while pos < stop {
            let nl = bytes[pos..stop].iter().position(|&b| b == b'\n').map_or(stop, |k| pos + k);
            let next = (nl + 1).min(stop);
            let end = if nl > pos && bytes[nl - 1] == b'\r' { nl - 1 } else { nl };
            piece.lines = piece.lines.saturating_add(1);
            let text = &src[pos..end];
            let span = Span::new(pos, end);
            if !text.trim().is_empty() {
                piece.last_line = span;
            }
            let seen_words = after_words || piece.seen_words;
            let info = match lexer::line(text, pos, &mut words, &mut comments) {
                Ok(info) => info,
                Err(e) => {
                    let start = (pos + text.len().saturating_sub(e.at.len())).min(end);
                    let mut stop = (start + e.len).min(end).max(start);
                    while !src.is_char_boundary(stop) {
                        stop += 1;
                    }
                    let d = Diagnostic::error(Span::new(start, stop), e.message);
                    let d = match e.hint {
                        Some(h) => d.with_hint(h),
                        None => d,
                    };
                    // A word before the lexical error may name an unsupported feature first.
                    piece.diags.push(match check_block(src, 0, &words, seen_words) {
                        Err(earlier) if earlier.span.start < start => earlier,
                        _ => d,
                    });
                    pos = next;
                    continue;
                }
            };
            if let Some(k) = info.control_char
                && piece.control.is_none()
            {
                let c = text[k..].chars().next().unwrap_or(' ');
                piece.control = Some(piece.diags.len());
                piece.diags.push(Diagnostic::warning(
                    Span::new(pos + k, pos + k + c.len_utf8()),
                    format!("control character U+{:04X} ignored", c as u32),
                ));
            }
            if let Err(d) = check_block(src, 0, &words, seen_words) {
                piece.diags.push(d);
                pos = next;
                continue;
            }
            // M2 or M30 (`code` is the value times 10).
            let ends = words.iter().any(|w| w.letter == b'M' && matches!(w.code(), Some(20) | Some(300)));
            piece.seen_words |= !words.is_empty();
            let percent = info.percent;
            piece.blocks.push(Flat {
                span,
                line: piece.lines,
                deleted: info.deleted,
                number: info.number,
                words: (piece.words.len(), words.len()),
                comments: (piece.comments.len(), comments.len()),
                percent,
            });
            piece.words.extend_from_slice(&words);
            piece.comments.extend_from_slice(&comments);
            pos = next;
            if percent {
                // Only a `%` before any block with words opens the program.
                if !opened_percent && !after_words && piece.blocks.iter().all(|b| b.percent || b.words.1 == 0) {
                    opened_percent = true;
                } else {
                    piece.end = Some(ProgramEnd::Percent { span });
                    break;
                }
            } else if ends {
                piece.end = Some(ProgramEnd::M2M30 { block: piece.blocks.len() - 1 });
                break;
            }
        }
        piece.pos = pos;
        piece
    }
}

/// The rules on the words of one block: one word per letter (but G and M), known and
/// supported codes, one code per modal group, no unsupported axis or O-word.
/// `src` is the text from offset `base` (the whole source, base 0; or one evaluated line).
pub(crate) fn check_block(src: &str, base: usize, words: &[Word], seen_words: bool) -> Result<(), Diagnostic> {
    let mut letters = 0u32;
    let mut g_groups: [Option<u32>; codes::GGroup::NurbsEnd as usize + 1] = Default::default();
    let mut m_groups: [Option<u32>; 10] = [None; 10];
    let text =
        |w: &Word| src.get(w.span.start - base..w.span.end - base).unwrap_or("").split_whitespace().collect::<String>();
    for w in words {
        match w.letter {
            b'G' => {
                let Some(code) = w.code() else {
                    return Err(Diagnostic::error(w.span, format!("{} is not a G code", text(w)))
                        .with_hint("G codes have at most one decimal (G6.2, G59.3)"));
                };
                let name = codes::g_name(code);
                let Some((group, support)) = codes::g_code(code) else {
                    return Err(Diagnostic::error(w.span, format!("unknown G code {name}")));
                };
                if let (Support::Unsupported(_), codes::G70 | codes::G71) = (support, code) {
                    return Err(Diagnostic::error(w.span, format!("{name}: lathe cycles not supported"))
                        .with_hint("in older dialects G70/G71 mean inch/metric units: write G20/G21"));
                }
                if let Support::Unsupported(feature) = support {
                    return Err(Diagnostic::error(w.span, format!("{name}: {feature} not supported"))
                        .with_hint(format!("the CAM post must expand {feature} into G0/G1/G2/G3 moves")));
                }
                // G80 beside another motion code is accepted (CAM headers write `G0 G80`).
                let g80 = |c: u32| c == codes::G80;
                if let Some(other) =
                    g_groups[group as usize].filter(|c| !(group == codes::GGroup::Motion && (g80(*c) || g80(code))))
                {
                    return Err(Diagnostic::error(
                        w.span,
                        format!(
                            "{} and {name} on one line are both in the {} modal group",
                            codes::g_name(other),
                            group.name()
                        ),
                    ));
                }
                if g_groups[group as usize].is_none_or(g80) {
                    g_groups[group as usize] = Some(code);
                }
            }
            b'M' => {
                let code = w.code().filter(|c| c.is_multiple_of(10)).map(|c| c / 10);
                let Some(code) = code else {
                    return Err(Diagnostic::error(w.span, format!("{} is not an M code", text(w))));
                };
                if code == 98 {
                    return Err(Diagnostic::error(w.span, "subprogram calls (M98) are not supported")
                        .with_hint(lexer::CAM_HINT_OWORD));
                }
                if let Some(g) = codes::m_group(code) {
                    if let Some(other) = m_groups[g as usize] {
                        return Err(Diagnostic::error(
                            w.span,
                            format!("M{other} and M{code} on one line are in the same modal group"),
                        ));
                    }
                    m_groups[g as usize] = Some(code);
                }
            }
            l => {
                let bit = 1u32 << (l - b'A');
                if letters & bit != 0 {
                    return Err(Diagnostic::error(w.span, format!("two {} words on one line", l as char)));
                }
                letters |= bit;
                match l {
                    b'U' | b'V' | b'W' => {
                        return Err(Diagnostic::error(
                            w.span,
                            format!("axis word {}: the U, V and W axes are not supported", text(w)),
                        )
                        .with_hint("only the X, Y and Z axes are supported"));
                    }
                    b'O' if seen_words || words.len() > 1 => {
                        return Err(Diagnostic::error(
                            w.span,
                            format!("O-word {}: subroutines and control flow are not supported", text(w)),
                        )
                        .with_hint(lexer::CAM_HINT_OWORD));
                    }
                    _ => {}
                }
            }
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::render_all;

    fn check(src: &str, expected: &str) {
        let (_, diags) = parse(src);
        let errors: Vec<_> = diags.into_iter().filter(|d| d.is_error()).collect();
        assert_eq!(render_all("t", src, &errors).trim_end(), expected, "{src}");
    }

    #[test]
    fn blocks() {
        let (p, d) = parse("%\r\nN10 G1 X1 (a)\r\n/G0 Y2\n%\nG1 X5\n");
        assert!(d.is_empty(), "{d:?}");
        assert_eq!(p.blocks.len(), 4);
        assert_eq!(p.blocks[1].number.map(|w| w.value), Some(10.0));
        assert_eq!(p.blocks[1].words.len(), 2);
        assert_eq!(p.blocks[1].comments.len(), 1);
        assert!(p.blocks[2].deleted);
        assert_eq!(p.blocks[2].line, 3);
        assert!(matches!(p.end, Some(ProgramEnd::Percent { .. })));
        assert_eq!(&"%\r\nN10 G1 X1 (a)\r\n/G0 Y2\n%\nG1 X5\n"[p.tail.start..], "G1 X5\n");
    }

    #[test]
    fn errors() {
        check(
            "G1 X1 X2\nG73 X1\nG0 G1 X1\nO100 sub\nG1 U5\n",
            "t:1:7: error: two X words on one line\n\
             t:2:1: error: G73: chip-break peck drilling not supported\n  = hint: the CAM post must expand chip-break peck drilling into G0/G1/G2/G3 moves\n\
             t:3:4: error: G0 and G1 on one line are both in the motion modal group\n\
             t:4:1: error: O-words (subroutines and control flow) are not supported\n  = hint: the CAM post must expand subroutines, loops and conditions into plain blocks\n\
             t:5:4: error: axis word U5: the U, V and W axes are not supported\n  = hint: only the X, Y and Z axes are supported",
        );
        check(
            "G1.25 X1\nG123\nM98 P1\n",
            "t:1:1: error: G1.25 is not a G code\n  = hint: G codes have at most one decimal (G6.2, G59.3)\nt:2:1: error: unknown G code G123\nt:3:1: error: subprogram calls (M98) are not supported\n  = hint: the CAM post must expand subroutines, loops and conditions into plain blocks",
        );
    }

    #[test]
    fn program_number_and_end() {
        let (p, d) = parse("%\nO1000 (name)\nG0 X1\nM30\n%\n");
        assert!(!has(&d), "{d:?}");
        assert_eq!(p.blocks.len(), 4);
        assert_eq!(p.end, Some(ProgramEnd::M2M30 { block: 3 }));
        let (_, d) = parse("G0 X1\n");
        assert_eq!(d.len(), 1);
        assert!(!d[0].is_error());
    }

    /// The one-pass parse, for comparison with the parallel one.
    fn serial(src: &str) -> (Program, Vec<Diagnostic>) {
        let mut merge = Merge::default();
        let mut blocks = Vec::new();
        merge.add(Piece::parse(src, 0, src.len(), false), &mut |b| blocks.push(b.clone()));
        let (end, tail, diags) = merge.finish(src);
        (Program { blocks, end, tail }, diags)
    }

    /// A text over the parallel threshold: `head`, then many lines of words, errors and
    /// control characters, then `end`.
    fn big(head: &str, end: &str) -> String {
        let mut s = String::from(head);
        let mut k = 0;
        while s.len() < 3 * PARALLEL_FROM_BYTES {
            k += 1;
            s.push_str(&format!("N{k} G1 X{}.5 Y-{} (step)\r\n", k % 97, k % 13));
            match k % 5000 {
                17 => s.push_str("G1 X1 X2\n"),
                18 => s.push_str("G1 X\u{7}3\n"),
                19 => s.push_str("O100 sub\n"),
                20 => s.push_str("%\n"),
                21 => s.push_str("(unclosed\n"),
                _ => {}
            }
            if k % 1000 == 0 {
                s.push_str("\n   \n; a comment line\n");
            }
        }
        s.push_str(end);
        s
    }

    #[test]
    fn parallel_parse_is_the_one_pass_parse() {
        for (head, end) in
            [("%\nO1000\nG21 G90\n", "M30\n%\nafter the end\n"), ("G21\n", ""), ("", "G1 X1 (no end, no newline)")]
        {
            let src = big(head, end);
            let (p, d) = parse(&src);
            let (q, e) = serial(&src);
            assert_eq!(p.blocks.len(), q.blocks.len());
            assert!(p == q, "the programs differ");
            assert_eq!(d, e);
        }
        // The program ends in an early piece: the rest is the tail, read by neither.
        let mut src = String::from("G21\n");
        src.push_str(&"G1 X1 Y2\n".repeat(PIECE_BYTES / 9 + 1000));
        src.push_str("M30\n");
        src.push_str(&"G1 X1 X1\n".repeat(PARALLEL_FROM_BYTES / 9));
        let (p, d) = parse(&src);
        assert_eq!((p.clone(), d.clone()), serial(&src));
        assert!(matches!(p.end, Some(ProgramEnd::M2M30 { .. })) && !has(&d));
        // A first piece of comments only: the `%` and O-word rules need the one-pass parse.
        let mut src = "(header)\n".repeat(PIECE_BYTES / 9 + 1000);
        src.push_str("%\nO1000\n");
        src.push_str(&"G1 X1 Y2\n".repeat(PARALLEL_FROM_BYTES / 9));
        let (p, d) = parse(&src);
        assert_eq!((p.clone(), d.clone()), serial(&src));
        assert!(p.end.is_none() && !has(&d));
    }

    fn has(d: &[Diagnostic]) -> bool {
        crate::diag::has_errors(d)
    }
}
