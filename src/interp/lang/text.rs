//! An executed line written out as a plain block: its words with their values, its N word
//! and comments as written, `(DEBUG,...)` and `(PRINT,...)` with their parameters substituted
//! as LinuxCNC does (`#n` and `#<name>` by the value with six decimals, an undefined name by
//! `######`); `(MSG,...)` is LinuxCNC's own and keeps its text.

use super::eval::{MAX_PARAM, Params, View};
use crate::diag::Span;
use crate::syntax::ngc::Line;

/// The block's text, and for each piece of it (absolute span, as if the text stood at the
/// line's offset) the span in the source it came from.
pub fn concrete(src: &str, l: &Line, values: &[f64], p: &Params, view: &View) -> (String, Vec<(Span, Span)>) {
    let base = l.span.start;
    let mut out = String::with_capacity(l.span.end - l.span.start + 8);
    let mut pieces = Vec::with_capacity(l.words.len() + l.comments.len() + 1);
    let mut push = |out: &mut String, piece: &str, from: Span| {
        if !out.is_empty() && !out.ends_with('/') {
            out.push(' ');
        }
        let start = base + out.len();
        out.push_str(piece);
        pieces.push((Span::new(start, base + out.len()), from));
    };
    if l.deleted {
        out.push('/');
    }
    if l.percent {
        out.push('%');
    }
    if let Some(n) = l.number {
        push(&mut out, src.get(n.start..n.end).unwrap_or(""), n);
    }
    // Words and comments in source order.
    let (mut w, mut c) = (0, 0);
    while w < l.words.len() || c < l.comments.len() {
        let word_first = match (l.words.get(w), l.comments.get(c)) {
            (Some(a), Some(b)) => a.span.start < b.span.start,
            (Some(_), None) => true,
            _ => false,
        };
        if word_first {
            let word = &l.words[w];
            let text = format!("{}{}", word.letter as char, values[w]);
            push(&mut out, &text, word.span);
            w += 1;
        } else {
            let com = l.comments[c];
            let text = src.get(com.span.start..com.span.end).unwrap_or("");
            let text = substitute(text, p, view);
            push(&mut out, &text, com.span);
            c += 1;
        }
    }
    (out, pieces)
}

/// A comment's text, `(DEBUG,...)` and `(PRINT,...)` with their parameters substituted.
pub fn substitute(comment: &str, p: &Params, view: &View) -> String {
    let Some(body) = comment.strip_prefix('(') else { return comment.to_string() };
    let head = body.trim_start_matches([' ', '\t']);
    let lower = head.get(..6).map(str::to_ascii_lowercase);
    if !matches!(lower.as_deref(), Some("debug,") | Some("print,")) || !comment.contains('#') {
        return comment.to_string();
    }
    let mut out = String::with_capacity(comment.len() + 16);
    let b = comment.as_bytes();
    let mut i = 0;
    while i < b.len() {
        if b[i] != b'#' {
            let ch = comment[i..].chars().next().unwrap_or(' ');
            out.push(ch);
            i += ch.len_utf8();
            continue;
        }
        if b.get(i + 1) == Some(&b'<') {
            if let Some(k) = comment[i + 2..].find('>') {
                let name: String = comment[i + 2..i + 2 + k]
                    .chars()
                    .filter(|c| !c.is_whitespace())
                    .flat_map(char::to_lowercase)
                    .collect();
                match p.named(&name, view) {
                    Some(v) => out.push_str(&format!("{v:.6}")),
                    None => out.push_str("######"),
                }
                i += k + 3;
                continue;
            }
        } else {
            let digits = b[i + 1..].iter().take_while(|c| c.is_ascii_digit()).count();
            if digits > 0 {
                let n: usize = comment[i + 1..i + 1 + digits].parse().unwrap_or(0);
                if (1..=MAX_PARAM).contains(&n) {
                    out.push_str(&format!("{:.6}", p.get(n, view)));
                } else {
                    out.push_str("######");
                }
                i += 1 + digits;
                continue;
            }
        }
        out.push('#');
        i += 1;
    }
    out
}

/// 1-based line and column of byte `at` in `text`.
pub fn line_col(text: &str, at: usize) -> (usize, usize) {
    let at = at.min(text.len());
    let before = &text.as_bytes()[..at];
    let line = before.iter().filter(|&&c| c == b'\n').count() + 1;
    let start = before.iter().rposition(|&c| c == b'\n').map_or(0, |k| k + 1);
    (line, String::from_utf8_lossy(&before[start..]).chars().count() + 1)
}
