//! Lines of the RS274/NGC language: words whose values are expressions, parameter
//! assignments and O-word statements (LinuxCNC's "O Codes" chapter). Programs without any
//! of these never come here: `uses_language` sends them to the plain parser (`lexer`), which
//! streams. A line is parsed once; the interpreter evaluates it each time it runs.

use super::expr::{Cursor, Expr, ParseErr, bracketed, named, parameter, value};
use super::{Comment, CommentKind};
use crate::diag::{Diagnostic, Span};

/// One line of a program in the language.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Line {
    /// The line's text without its line ending.
    pub span: Span,
    pub line: u32,
    pub deleted: bool,
    pub percent: bool,
    /// The N word's span (its text is kept as written).
    pub number: Option<Span>,
    pub words: Vec<LWord>,
    /// `#n = value`, `#<name> = value`, in source order.
    pub assigns: Vec<Assign>,
    pub comments: Vec<Comment>,
    pub oword: Option<OWord>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct LWord {
    /// Upper-case ASCII letter.
    pub letter: u8,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Assign {
    /// A `Param` or `Named` expression.
    pub target: Expr,
    pub value: Expr,
    pub span: Span,
}

#[derive(Clone, Debug, PartialEq)]
pub struct OWord {
    /// `100` for `o100`, `<name>` (lower-cased) for `o<name>`: `o` and the label name it.
    pub label: Box<str>,
    /// `o<name>` rather than `o100` (a call of a name may load a file).
    pub named: bool,
    pub kind: OKind,
    /// The bracketed arguments: a call's, or the one condition, count or return value.
    pub args: Vec<Expr>,
    /// From the `o` to the keyword's end.
    pub span: Span,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OKind {
    Sub,
    EndSub,
    Call,
    Return,
    If,
    ElseIf,
    Else,
    EndIf,
    While,
    EndWhile,
    Do,
    Break,
    Continue,
    Repeat,
    EndRepeat,
}

const KEYWORDS: [(&str, OKind); 15] = [
    ("ENDSUB", OKind::EndSub),
    ("SUB", OKind::Sub),
    ("CALL", OKind::Call),
    ("RETURN", OKind::Return),
    ("ELSEIF", OKind::ElseIf),
    ("ELSE", OKind::Else),
    ("ENDIF", OKind::EndIf),
    ("IF", OKind::If),
    ("ENDWHILE", OKind::EndWhile),
    ("WHILE", OKind::While),
    ("DO", OKind::Do),
    ("BREAK", OKind::Break),
    ("CONTINUE", OKind::Continue),
    ("ENDREPEAT", OKind::EndRepeat),
    ("REPEAT", OKind::Repeat),
];

pub const KEYWORD_NAMES: &str =
    "sub endsub call return if elseif else endif while endwhile do break continue repeat endrepeat";

/// True when the text uses the language (a `#`, a `[` or an O-word statement outside
/// comments): such a program is read by `parse_lines`, any other by the plain parser. A
/// false positive only costs speed; the result is the same.
pub fn uses_language(src: &str) -> bool {
    // The bytes the scan acts on; the others (digits, most letters, spaces) are skipped in a
    // tight loop: this runs over the whole text before it is parsed.
    const SPECIAL: [bool; 256] = {
        let mut t = [false; 256];
        let mut k = 0;
        let bytes = b"\n();#[oO";
        while k < bytes.len() {
            t[bytes[k] as usize] = true;
            k += 1;
        }
        t
    };
    let b = src.as_bytes();
    let mut i = 0;
    let mut in_paren = false;
    while i < b.len() {
        if !SPECIAL[b[i] as usize] {
            i += 1;
            continue;
        }
        match b[i] {
            b'\n' => in_paren = false,
            b'(' => in_paren = true,
            b')' => in_paren = false,
            b';' if !in_paren => {
                while i < b.len() && b[i] != b'\n' {
                    i += 1;
                }
                continue;
            }
            // `#` in a comment: a (DEBUG,...) or (PRINT,...) to substitute, perhaps.
            b'#' => return true,
            b'[' if !in_paren => return true,
            b'o' | b'O' if !in_paren => {
                // An O followed by a label and a keyword letter (not a bare program number).
                let mut k = i + 1;
                while k < b.len() && matches!(b[k], b' ' | b'\t') {
                    k += 1;
                }
                if k < b.len() && b[k] == b'<' {
                    return true;
                }
                let mut digits = 0;
                while k < b.len() && matches!(b[k], b'0'..=b'9' | b' ' | b'\t' | b'.') {
                    digits += usize::from(b[k].is_ascii_digit());
                    k += 1;
                }
                if digits > 0 && k < b.len() && b[k].is_ascii_alphabetic() {
                    return true;
                }
            }
            _ => {}
        }
        i += 1;
    }
    false
}

/// Parses every line up to a closing `%` (or the end of the text): the lines, the span of the
/// text after the closing `%`, and the diagnostics of the lines that did not parse (those lines
/// are left out).
pub fn parse_lines(src: &str) -> (Vec<Line>, Span, Vec<Diagnostic>) {
    let mut lines = Vec::new();
    let mut diags = Vec::new();
    let mut pos = 0;
    let mut number = 0u32;
    let mut opened = false;
    let mut seen_words = false;
    let bytes = src.as_bytes();
    while pos < src.len() {
        let nl = bytes[pos..].iter().position(|&b| b == b'\n').map_or(src.len(), |k| pos + k);
        let end = if nl > pos && bytes[nl - 1] == b'\r' { nl - 1 } else { nl };
        number += 1;
        let text = &src[pos..end];
        let next = (nl + 1).min(src.len());
        match line(text, pos) {
            Ok(mut l) => {
                l.line = number;
                if l.percent {
                    if !opened && !seen_words {
                        opened = true;
                    } else {
                        lines.push(l);
                        return (lines, Span::new(next, src.len()), diags);
                    }
                }
                seen_words |= !l.words.is_empty() || l.oword.is_some() || !l.assigns.is_empty();
                lines.push(l);
            }
            Err(e) => {
                let d = Diagnostic::error(e.span, e.message);
                diags.push(match e.hint {
                    Some(h) => d.with_hint(h),
                    None => d,
                });
            }
        }
        pos = next;
        if nl == src.len() {
            break;
        }
    }
    (lines, Span::new(src.len(), src.len()), diags)
}

/// One line (`base`: its offset in the file).
pub fn line(text: &str, base: usize) -> Result<Line, ParseErr> {
    let mut c = Cursor::new(text, base);
    let mut l = Line { span: Span::new(base, base + text.len()), ..Line::default() };
    match c.peek() {
        Some(b'/') => {
            l.deleted = true;
            c.at += 1;
        }
        Some(b'%') => {
            l.percent = true;
            c.at += 1;
        }
        _ => {}
    }
    loop {
        let at = c.at;
        let Some(ch) = c.peek() else { break };
        let at_word = c.at;
        match ch {
            b'(' => {
                let body = &c.rest()[1..];
                match body.find(['(', ')']) {
                    Some(k) if body.as_bytes()[k] == b')' => {
                        let start = c.at;
                        c.at += k + 2;
                        l.comments.push(Comment { kind: CommentKind::Paren, span: c.span_from(start) });
                    }
                    Some(k) => {
                        return c.err(
                            c.at + 1 + k,
                            1,
                            "nested comment: '(' inside a comment",
                            Some("comments do not nest: close the first one with ')' before opening another"),
                        );
                    }
                    None => {
                        return c.err(
                            c.at,
                            1,
                            "comment not closed: '(' without ')' on this line",
                            Some("comments end at the line's end: add ')'"),
                        );
                    }
                }
            }
            b';' => {
                let start = c.at;
                c.at = text.len();
                l.comments.push(Comment { kind: CommentKind::Semicolon, span: c.span_from(start) });
                break;
            }
            _ if l.percent => {
                return c.err(
                    c.at,
                    1,
                    "text after '%' on a tape marker line",
                    Some("a '%' line holds only '%' and comments"),
                );
            }
            b'[' if l.oword.as_ref().is_some_and(|o| o.kind == OKind::Call) => {
                let arg = bracketed(&mut c)?;
                if let Some(o) = &mut l.oword {
                    o.args.push(arg);
                }
            }
            b'#' => {
                let target = parameter(&mut c)?;
                if c.peek() != Some(b'=') {
                    let found = c.found();
                    return c.err(
                        c.at,
                        1,
                        format!("expected '=' after the parameter, found {found}"),
                        Some("a parameter on its own is set with #1 = value"),
                    );
                }
                c.at += 1;
                let v = value(&mut c)?;
                l.assigns.push(Assign { target, value: v, span: c.span_from(at_word) });
            }
            b'O' | b'o' if l.words.is_empty() && l.assigns.is_empty() && l.oword.is_none() => {
                c.at += 1;
                match oword(&mut c, at_word)? {
                    Some(o) => l.oword = Some(o),
                    // A program number (`O1000`, a Fanuc header).
                    None => {
                        let (r, v) = match super::lexer::number(c.rest()) {
                            Ok(x) => x,
                            Err(_) => {
                                return c.err(
                                    at_word,
                                    1,
                                    "O-word without a label",
                                    Some("write o100 or o<name> and a keyword"),
                                );
                            }
                        };
                        c.at = text.len() - r.len();
                        l.words.push(LWord { letter: b'O', value: Expr::Num(v), span: c.span_from(at_word) });
                    }
                }
            }
            b'O' | b'o' => {
                return c.err(c.at, 1, "O-word after other words", Some("an O-word stands first on its line"));
            }
            ch if ch.is_ascii_alphabetic() => {
                let letter = ch.to_ascii_uppercase();
                if l.oword.is_some() {
                    return c.err(
                        c.at,
                        1,
                        format!("{} word on an O-word line", letter as char),
                        Some("an O-word line holds only the O-word, its arguments and comments"),
                    );
                }
                c.at += 1;
                let v = if expression_follows(&c) {
                    value(&mut c)?
                } else {
                    // A plain number: the plain lexer's word, with its diagnostics.
                    match super::lexer::word(&text[at_word..], base + at_word) {
                        Ok((r, w)) => {
                            c.at = text.len() - r.len();
                            Expr::Num(w.value)
                        }
                        Err(nom::Err::Error(e) | nom::Err::Failure(e)) => {
                            let from = text.len() - e.at.len();
                            return Err(ParseErr {
                                span: Span::new(base + from, base + (from + e.len.max(1)).min(text.len()).max(from)),
                                message: e.message,
                                hint: e.hint.map(str::to_string),
                            });
                        }
                        Err(nom::Err::Incomplete(_)) => return c.err(at_word, 1, "incomplete word", None),
                    }
                };
                if letter == b'N' {
                    if l.number.is_some() {
                        return c.err(at_word, 1, "two N words on one line", None);
                    }
                    l.number = Some(c.span_from(at_word));
                } else {
                    l.words.push(LWord { letter, value: v, span: c.span_from(at_word) });
                }
            }
            c2 if c2.is_ascii_control() || c2 >= 0x80 => {
                let ch = c.rest().chars().next().unwrap_or(' ');
                if ch.is_control() || ch == '\u{feff}' {
                    c.at += ch.len_utf8();
                } else {
                    return c.err(c.at, ch.len_utf8(), format!("unexpected character '{ch}'"), None);
                }
            }
            _ => {
                let ch = c.rest().chars().next().unwrap_or(' ');
                return c.err(c.at, ch.len_utf8(), format!("unexpected character '{ch}'"), None);
            }
        }
        debug_assert!(c.at > at);
    }
    if let Some(o) = &l.oword {
        let (min, max) = match o.kind {
            OKind::Call => (0, usize::MAX),
            OKind::If | OKind::ElseIf | OKind::While | OKind::Repeat => (1, 1),
            OKind::Return | OKind::EndSub => (0, 1),
            _ => (0, 0),
        };
        let at = o.span.end - base;
        if o.args.len() < min {
            return c.err(at, 1, format!("expected '[' opening the {} expression", keyword(o.kind)), None);
        }
        if o.args.len() > max {
            return c.err(at, 1, format!("too many [...] arguments for '{}'", keyword(o.kind)), None);
        }
    }
    Ok(l)
}

/// After a word's letter: a value of the language rather than a plain number (`#`, `[`, a
/// function, a sign before one of these).
fn expression_follows(c: &Cursor) -> bool {
    let rest = c.rest().trim_start_matches([' ', '\t']);
    let rest = rest.strip_prefix(['+', '-']).map_or(rest, |r| r.trim_start_matches([' ', '\t']));
    match rest.as_bytes().first() {
        Some(b'#' | b'[') => true,
        Some(l) if l.is_ascii_alphabetic() => {
            let name: String =
                rest.chars().take_while(char::is_ascii_alphabetic).collect::<String>().to_ascii_uppercase();
            super::expr::FUNCTION_NAMES.split(' ').any(|f| f == name)
        }
        _ => false,
    }
}

/// After the `o`: a label and a keyword with its arguments; `None` when only a number follows
/// (a program number), the cursor left after the `o`.
fn oword(c: &mut Cursor, at: usize) -> Result<Option<OWord>, ParseErr> {
    let (label, named_label) = if c.peek() == Some(b'<') {
        (format!("<{}>", named(c)?).into_boxed_str(), true)
    } else {
        let start = c.at;
        let Ok((r, v)) = super::lexer::number(c.rest()) else {
            let found = c.found();
            return c.err(c.at, 1, format!("O-word without a label (found {found})"), Some("write o100 or o<name>"));
        };
        let after = c.text.len() - r.len();
        let mut probe = Cursor { text: c.text, base: c.base, at: after };
        if !probe.peek().is_some_and(|b| b.is_ascii_alphabetic()) {
            c.at = start;
            return Ok(None);
        }
        c.at = after;
        if v.fract() != 0.0 || v < 0.0 {
            return c.err(start, after - start, "O-word label must be a whole number or <name>", None);
        }
        (format!("{}", v as u64).into_boxed_str(), false)
    };
    c.skip_blanks();
    let kw_at = c.at;
    let Some(&(_, kind)) = KEYWORDS.iter().find(|(k, _)| c.eat_word(k)) else {
        let (w, end) = c.letters();
        return c.err(
            kw_at,
            end.saturating_sub(kw_at),
            format!("unknown O-word keyword '{}'", w.to_ascii_lowercase()),
            Some(&format!("the keywords: {KEYWORD_NAMES}")),
        );
    };
    // `else` must not swallow the start of `elseif`, `sub` of `subx`: a keyword ends at a non-letter.
    if c.text.as_bytes().get(c.at).is_some_and(|b| b.is_ascii_alphabetic()) {
        let (w, end) = {
            c.at = kw_at;
            c.letters()
        };
        return c.err(
            kw_at,
            end - kw_at,
            format!("unknown O-word keyword '{}'", w.to_ascii_lowercase()),
            Some(&format!("the keywords: {KEYWORD_NAMES}")),
        );
    }
    let span = c.span_from(at);
    let mut args = Vec::new();
    while c.peek() == Some(b'[') {
        args.push(bracketed(c)?);
    }
    Ok(Some(OWord { label, named: named_label, kind, args, span }))
}

pub fn keyword(kind: OKind) -> &'static str {
    KEYWORDS.iter().find(|(_, k)| *k == kind).map_or("", |(n, _)| n)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(text: &str, expected: &str) {
        let got = match line(text, 0) {
            Ok(l) => {
                let mut s = String::new();
                for w in &l.words {
                    s.push_str(&format!("{}{:?} ", w.letter as char, w.value));
                }
                s.push_str(&format!("assigns={} comments={}", l.assigns.len(), l.comments.len()));
                if let Some(o) = &l.oword {
                    s.push_str(&format!(" o{}:{:?} args={}", o.label, o.kind, o.args.len()));
                }
                s
            }
            Err(e) => format!("{}: {}", e.span.start + 1, e.message),
        };
        assert_eq!(got, expected, "{text}");
    }

    #[test]
    fn lines() {
        check("G1 X#1 (c)", "GNum(1.0) XParam(Num(1.0), Span { start: 4, end: 6 }) assigns=0 comments=1");
        check("#1=2 #<a> = [#1 + 1]", "assigns=2 comments=0");
        check("o100 sub", "assigns=0 comments=0 o100:Sub args=0");
        check("O<Foo> CALL [1] [2] (x)", "assigns=0 comments=1 o<foo>:Call args=2");
        check("o1 else", "assigns=0 comments=0 o1:Else args=0");
        check("o1 elseif [1]", "assigns=0 comments=0 o1:ElseIf args=1");
        check("o1 while [1 lt 2]", "assigns=0 comments=0 o1:While args=1");
        check("o2 endrepeat", "assigns=0 comments=0 o2:EndRepeat args=0");
        check("O1000", "ONum(1000.0) assigns=0 comments=0");
        check("o1 frob", "4: unknown O-word keyword 'frob'");
        check("o1 if", "6: expected '[' opening the IF expression");
        check("o1 if [1] [2]", "6: too many [...] arguments for 'IF'");
        check("o<f> call [1] (c) [2]", "assigns=0 comments=1 o<f>:Call args=2");
        check("o1 sub X1", "8: X word on an O-word line");
        check("#1", "3: expected '=' after the parameter, found the end of the line");
        check("G1 X[1", "5: expression not closed: '[' without ']'");
        check("GET_POSITION", "1: unknown word 'GET_POSITION': not RS274/NGC G-code");
        check("G0 X1 o1 sub", "7: O-word after other words");
    }

    #[test]
    fn language_detection() {
        assert!(!uses_language("G1 X1 ([x])\nO1000\nG0 X0 ; #\n"));
        assert!(uses_language("(debug, #1)\n"));
        assert!(uses_language("G1 X#1\n"));
        assert!(uses_language("o100 sub\n"));
        assert!(uses_language("O<x> call\n"));
        assert!(uses_language("G1 X[1+2]\n"));
        assert!(!uses_language("GOO Z5\n"));
    }
}
