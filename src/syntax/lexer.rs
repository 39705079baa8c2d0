//! One line of G-code -> its words and comments (nom parsers over `&str`). The grammar is
//! grammar/gcode.ebnf; each function names the rule it parses. Blanks (space, tab) are
//! ignored everywhere outside comments, also inside numbers, as LinuxCNC does.

use nom::bytes::complete::take_while;
use nom::error::{ErrorKind, ParseError};
use nom::{IResult, Parser};

use super::{Comment, CommentKind, Word};
use crate::diag::Span;

/// Why a line was rejected: where (relative to the line), what, and a hint.
#[derive(Debug)]
pub struct LexError<'a> {
    pub at: &'a str,
    pub len: usize,
    pub message: String,
    pub hint: Option<&'static str>,
}

impl<'a> ParseError<&'a str> for LexError<'a> {
    fn from_error_kind(input: &'a str, kind: ErrorKind) -> Self {
        LexError { at: input, len: 1, message: format!("unexpected text ({kind:?})"), hint: None }
    }
    fn append(_: &'a str, _: ErrorKind, other: Self) -> Self {
        other
    }
}

type Res<'a, T> = IResult<&'a str, T, LexError<'a>>;

pub const CAM_HINT_PARAM: &str = "the CAM post must expand parameters into plain numbers";
pub const CAM_HINT_EXPR: &str = "the CAM post must evaluate expressions into plain numbers";
pub const CAM_HINT_OWORD: &str = "the CAM post must expand subroutines, loops and conditions into plain blocks";

fn fail<'a, T>(at: &'a str, len: usize, message: String, hint: Option<&'static str>) -> Res<'a, T> {
    Err(nom::Err::Failure(LexError { at, len: len.max(1).min(at.len().max(1)), message, hint }))
}

fn is_blank(c: char) -> bool {
    c == ' ' || c == '\t'
}

/// `blank = { " " | "\t" }`
pub fn blanks(i: &str) -> Res<'_, &str> {
    take_while(is_blank).parse(i)
}

/// `paren_comment = "(" { any char but "(" ")" } ")"` — closed on its own line, not nested.
pub fn paren_comment(i: &str) -> Res<'_, &str> {
    let body = &i[1..];
    match body.find(['(', ')']) {
        Some(k) if body.as_bytes()[k] == b')' => Ok((&body[k + 1..], &i[..k + 2])),
        Some(k) => fail(
            &body[k..],
            1,
            "nested comment: '(' inside a comment".into(),
            Some("comments do not nest: close the first one with ')' before opening another"),
        ),
        None => fail(
            i,
            1,
            "comment not closed: '(' without ')' on this line".into(),
            Some("comments end at the line's end: add ')'"),
        ),
    }
}

/// `number = [ "+" | "-" ] ( digit { digit } [ "." { digit } ] | "." digit { digit } )`, with
/// blanks allowed between any two of its characters. Returns the value and the length up to
/// its last character; `Err::Error` when no digit is there.
pub fn number(i: &str) -> Res<'_, f64> {
    let b = i.as_bytes();
    let mut k = 0;
    let mut end = 0;
    let mut digits = 0u32;
    let mut dot = false;
    let mut negative = false;
    // Exact while the mantissa stays below 2^53: then mantissa / 10^frac is one correctly
    // rounded division, the same value `str::parse` gives.
    let mut mantissa: u64 = 0;
    let mut frac = 0i32;
    let mut exact = true;
    if k < b.len() && (b[k] == b'+' || b[k] == b'-') {
        negative = b[k] == b'-';
        k += 1;
        end = k;
    }
    loop {
        let mut j = k;
        while j < b.len() && (b[j] == b' ' || b[j] == b'\t') {
            j += 1;
        }
        if j >= b.len() {
            break;
        }
        let c = b[j];
        if c.is_ascii_digit() {
            digits += 1;
            if mantissa < (1u64 << 53) / 10 - 1 {
                mantissa = mantissa * 10 + u64::from(c - b'0');
                frac += i32::from(dot);
            } else {
                exact = false;
            }
        } else if c == b'.' && !dot {
            dot = true;
        } else {
            break;
        }
        k = j + 1;
        end = k;
    }
    if digits == 0 {
        return Err(nom::Err::Error(LexError { at: i, len: 1, message: "no number".into(), hint: None }));
    }
    let value = if exact && frac <= 22 {
        const POW10: [f64; 23] = [
            1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15, 1e16, 1e17, 1e18,
            1e19, 1e20, 1e21, 1e22,
        ];
        let v = mantissa as f64 / POW10[frac as usize];
        Some(if negative { -v } else { v })
    } else {
        let s: String = i[..end].chars().filter(|c| !is_blank(*c)).collect();
        s.parse::<f64>().ok()
    };
    match value {
        Some(v) if v.is_finite() => Ok((&i[end..], v)),
        _ => fail(i, end, format!("number {} is out of range", &i[..end.min(40)]), None),
    }
}

/// What a line holds besides its words and comments.
#[derive(Default)]
pub struct LineInfo {
    pub deleted: bool,
    pub percent: bool,
    pub number: Option<Word>,
    /// Offset (in the line) of the first control character treated as a blank.
    pub control_char: Option<usize>,
}

/// `line = [ "/" ] { blank | comment | word } [ ";" comment_text ]` or a `%` tape marker line.
/// Words and comments are appended to the given vectors (cleared first); spans are absolute
/// (`base` is the offset of the line in the file).
pub fn line<'a>(
    text: &'a str,
    base: usize,
    words: &mut Vec<Word>,
    comments: &mut Vec<Comment>,
) -> Result<LineInfo, LexError<'a>> {
    words.clear();
    comments.clear();
    let mut info = LineInfo::default();
    let off = |rest: &str| base + text.len() - rest.len();
    let (mut rest, _) = blanks(text).map_err(unwrap_err)?;
    if let Some(r) = rest.strip_prefix('/') {
        info.deleted = true;
        rest = r;
    } else if let Some(r) = rest.strip_prefix('%') {
        info.percent = true;
        rest = r;
    }
    loop {
        let (r, _) = blanks(rest).map_err(unwrap_err)?;
        rest = r;
        let Some(c) = rest.chars().next() else { break };
        match c {
            '(' => {
                let (r, com) = paren_comment(rest).map_err(unwrap_err)?;
                comments.push(Comment { kind: CommentKind::Paren, span: Span::new(off(rest), off(rest) + com.len()) });
                rest = r;
            }
            ';' => {
                comments
                    .push(Comment { kind: CommentKind::Semicolon, span: Span::new(off(rest), off(rest) + rest.len()) });
                break;
            }
            _ if info.percent => {
                return Err(err(
                    rest,
                    1,
                    "text after '%' on a tape marker line".into(),
                    Some("a '%' line holds only '%' and comments"),
                ));
            }
            'A'..='Z' | 'a'..='z' => {
                let (r, w) = word(rest, off(rest)).map_err(unwrap_err)?;
                rest = r;
                if w.letter == b'N' {
                    if info.number.is_some() {
                        return Err(err(rest_at(text, w.span.start - base), 1, "two N words on one line".into(), None));
                    }
                    info.number = Some(w);
                } else {
                    words.push(w);
                }
            }
            '#' => return Err(err(rest, 1, "parameters ('#') are not supported".into(), Some(CAM_HINT_PARAM))),
            '[' => return Err(err(rest, 1, "expressions ('[...]') are not supported".into(), Some(CAM_HINT_EXPR))),
            '@' | '^' => {
                return Err(err(
                    rest,
                    1,
                    format!("polar coordinate word '{c}' is not supported"),
                    Some("the CAM post must write the points in cartesian X Y"),
                ));
            }
            '*' => {
                return Err(err(
                    rest,
                    1,
                    "checksums ('*') are not supported".into(),
                    Some("remove the '*NN' checksum"),
                ));
            }
            '$' => return Err(err(rest, 1, "'$' (spindle selector) is not supported".into(), None)),
            c if c.is_control() || c == '\u{feff}' => {
                info.control_char.get_or_insert(off(rest) - base);
                rest = &rest[c.len_utf8()..];
            }
            c => {
                return Err(err(rest, c.len_utf8(), format!("unexpected character '{c}'"), None));
            }
        }
    }
    Ok(info)
}

fn rest_at(text: &str, k: usize) -> &str {
    text.get(k..).unwrap_or("")
}

fn err<'a>(at: &'a str, len: usize, message: String, hint: Option<&'static str>) -> LexError<'a> {
    LexError { at, len: len.max(1), message, hint }
}

fn unwrap_err(e: nom::Err<LexError<'_>>) -> LexError<'_> {
    match e {
        nom::Err::Error(e) | nom::Err::Failure(e) => e,
        nom::Err::Incomplete(_) => LexError { at: "", len: 0, message: "incomplete input".into(), hint: None },
    }
}

/// `word = letter number`; the letter is upper-cased. Diagnoses what stands in place of the
/// number when there is none (parameters, expressions, functions, the letter O for zero).
pub fn word(i: &str, offset: usize) -> Res<'_, Word> {
    let letter = i.as_bytes()[0].to_ascii_uppercase();
    let after = &i[1..];
    if letter == b'O' {
        return program_number(i, offset);
    }
    // Words of more than one letter: firmware commands (GET_POSITION), functions (sin[).
    let run = after.bytes().take_while(|c| c.is_ascii_alphabetic() || *c == b'_').count();
    if run > 0 {
        let next = after.as_bytes()[0].to_ascii_uppercase();
        if (letter == b'G' || letter == b'M')
            && next == b'O'
            && after[1..].starts_with(|c: char| c.is_ascii_digit() || c == 'o' || c == 'O')
        {
            return fail(
                after,
                1,
                format!("{} has no number: '{}' is the letter O", letter as char, &after[..1]),
                Some("write the digit 0 (zero), not the letter O"),
            );
        }
        let name = &i[..run + 1];
        if after[run..].trim_start_matches(is_blank).starts_with('[') {
            return fail(i, run + 1, format!("function {name}[...] is not supported"), Some(CAM_HINT_EXPR));
        }
        if run >= 2 || after.as_bytes()[run..].first() == Some(&b'_') {
            return fail(
                i,
                run + 1,
                format!("unknown word '{name}': not RS274/NGC G-code"),
                Some("printer firmware commands are not supported"),
            );
        }
    }
    let (rest, _) = blanks(after)?;
    match rest.chars().next() {
        Some('#') => return fail(rest, 1, "parameters ('#') are not supported".into(), Some(CAM_HINT_PARAM)),
        Some('[') => return fail(rest, 1, "expressions ('[...]') are not supported".into(), Some(CAM_HINT_EXPR)),
        _ => {}
    }
    match number(rest) {
        Ok((r, value)) => {
            // An exponent right after the digits (`1e5`, `2.5E-3`) is not G-code.
            let b = r.as_bytes();
            if b.first().is_some_and(|c| *c == b'e' || *c == b'E') {
                let k = if b.get(1).is_some_and(|c| *c == b'+' || *c == b'-') { 2 } else { 1 };
                if b.get(k).is_some_and(u8::is_ascii_digit) {
                    return fail(
                        r,
                        k + 1,
                        format!("number with an exponent after {}: exponents are not G-code", &i[..i.len() - r.len()]),
                        Some("write the number as a plain decimal (an E word needs a blank before it)"),
                    );
                }
            }
            let len = i.len() - r.len();
            Ok((r, Word { letter, value, span: Span::new(offset, offset + len) }))
        }
        Err(nom::Err::Error(_)) => {
            let run = rest.bytes().take_while(u8::is_ascii_alphabetic).count();
            if run > 0 && rest[run..].trim_start_matches(is_blank).starts_with('[') {
                return fail(
                    rest,
                    run,
                    format!("function {}[...] is not supported", &rest[..run]),
                    Some(CAM_HINT_EXPR),
                );
            }
            let found = match rest.chars().next() {
                None => "the end of the line".to_string(),
                Some(c) => format!("'{c}'"),
            };
            fail(i, 1, format!("{} word has no number (found {found})", letter as char), None)
        }
        Err(e) => Err(e),
    }
}

/// `program_number = "O" number { blank | paren_comment } end` (a Fanuc program number
/// header); any other O-word (subroutines, loops, conditions) is rejected here.
fn program_number(i: &str, offset: usize) -> Res<'_, Word> {
    let oword = || fail(i, 1, "O-words (subroutines and control flow) are not supported".into(), Some(CAM_HINT_OWORD));
    let Ok((rest, _)) = blanks(&i[1..]) else { return oword() };
    let Ok((r, value)) = number(rest) else { return oword() };
    let mut tail = r;
    loop {
        tail = tail.trim_start_matches(is_blank);
        if tail.is_empty() || tail.starts_with(';') {
            break;
        }
        if tail.starts_with('(') {
            match paren_comment(tail) {
                Ok((t, _)) => tail = t,
                Err(_) => break,
            }
        } else {
            return oword();
        }
    }
    Ok((r, Word { letter: b'O', value, span: Span::new(offset, offset + i.len() - r.len()) }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn num(s: &str) -> Option<(f64, usize)> {
        number(s).ok().map(|(r, v)| (v, s.len() - r.len()))
    }

    #[test]
    fn numbers() {
        assert_eq!(num("1.5 Y"), Some((1.5, 3)));
        assert_eq!(num("- 1 0 . 5Y"), Some((-10.5, 9)));
        assert_eq!(num(".5"), Some((0.5, 2)));
        assert_eq!(num("5."), Some((5.0, 2)));
        assert_eq!(num("+2"), Some((2.0, 2)));
        assert_eq!(num("1..5"), Some((1.0, 2)));
        assert_eq!(num("."), None);
        assert_eq!(num("-"), None);
        for t in ["0.1", "123.456", "-0.3", "2.85", "99999.99999", "0.000001", "12345678901234567890.5"] {
            assert_eq!(num(t).map(|n| n.0), t.parse().ok(), "{t}");
        }
    }

    fn check(line_text: &str, expected: &str) {
        let mut w = Vec::new();
        let mut c = Vec::new();
        let got = match line(line_text, 0, &mut w, &mut c) {
            Ok(_) => w.iter().map(|w| format!("{}{}", w.letter as char, w.value)).collect::<Vec<_>>().join(" "),
            Err(e) => format!("{}: {}", line_text.len() - e.at.len() + 1, e.message),
        };
        assert_eq!(got, expected, "{line_text}");
    }

    #[test]
    fn lines() {
        check("g1x1 y-2.5 (c) f 1 0 0", "G1 X1 Y-2.5 F100");
        check("G0 X1 ; rest (", "G0 X1");
        check("G0 (open", "4: comment not closed: '(' without ')' on this line");
        check("G0 (a (b) )", "7: nested comment: '(' inside a comment");
        check("GOO Z.5", "2: G has no number: 'O' is the letter O");
        check("G0 X#1", "5: parameters ('#') are not supported");
        check("G0 X[1+2]", "5: expressions ('[...]') are not supported");
        check("G0 X EXISTS[1]", "6: function EXISTS[...] is not supported");
        check("GET_POSITION", "1: unknown word 'GET_POSITION': not RS274/NGC G-code");
        check("G1 X1e5", "6: number with an exponent after X1: exponents are not G-code");
        check("G1 X", "4: X word has no number (found the end of the line)");
        check("X1 Y", "4: Y word has no number (found the end of the line)");
        check("G1 X1 ?", "7: unexpected character '?'");
    }
}
