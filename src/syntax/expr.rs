//! Expressions of the RS274/NGC language (LinuxCNC's "Expressions" and "Parameters"
//! chapters): `[...]` with binary operators at LinuxCNC's precedence, unary functions,
//! parameter references `#n`, `##n`, `#[...]`, `#<name>`. Parsed here, evaluated by the
//! interpreter (`interp::lang::eval`). Blanks are ignored, letters case-insensitive.

use crate::diag::Span;

#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Num(f64),
    /// `#n`: the number is itself a value (`##1`, `#[1+2]`); the span covers the reference.
    Param(Box<Expr>, Span),
    /// `#<name>`, lower-cased, blanks removed.
    Named(Box<str>, Span),
    Neg(Box<Expr>),
    Func(Func, Box<Expr>, Span),
    /// `ATAN[y]/[x]`, in degrees.
    Atan(Box<Expr>, Box<Expr>),
    /// `EXISTS[#...]`: the reference (a `Param` or `Named`) is not read.
    Exists(Box<Expr>),
    /// The span is the operator's.
    Binary(BinOp, Box<Expr>, Box<Expr>, Span),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    Abs,
    Acos,
    Asin,
    Cos,
    Exp,
    Fix,
    Fup,
    Ln,
    Round,
    Sin,
    Sqrt,
    Tan,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Pow,
    Mul,
    Div,
    Mod,
    Add,
    Sub,
    Eq,
    Ne,
    Gt,
    Ge,
    Lt,
    Le,
    And,
    Or,
    Xor,
}

impl BinOp {
    /// LinuxCNC's precedence: `**` binds tightest, then `* / MOD`, `+ -`, the comparisons,
    /// and `AND OR XOR` loosest; operators of one level associate to the left.
    pub fn precedence(self) -> u8 {
        match self {
            BinOp::Pow => 5,
            BinOp::Mul | BinOp::Div | BinOp::Mod => 4,
            BinOp::Add | BinOp::Sub => 3,
            BinOp::Eq | BinOp::Ne | BinOp::Gt | BinOp::Ge | BinOp::Lt | BinOp::Le => 2,
            BinOp::And | BinOp::Or | BinOp::Xor => 1,
        }
    }
}

const OPERATORS: [(&str, BinOp); 15] = [
    ("**", BinOp::Pow),
    ("*", BinOp::Mul),
    ("/", BinOp::Div),
    ("MOD", BinOp::Mod),
    ("+", BinOp::Add),
    ("-", BinOp::Sub),
    ("EQ", BinOp::Eq),
    ("NE", BinOp::Ne),
    ("GT", BinOp::Gt),
    ("GE", BinOp::Ge),
    ("LT", BinOp::Lt),
    ("LE", BinOp::Le),
    ("AND", BinOp::And),
    ("OR", BinOp::Or),
    ("XOR", BinOp::Xor),
];

const FUNCS: [(&str, Option<Func>); 14] = [
    ("ABS", Some(Func::Abs)),
    ("ACOS", Some(Func::Acos)),
    ("ASIN", Some(Func::Asin)),
    ("ATAN", None),
    ("COS", Some(Func::Cos)),
    ("EXP", Some(Func::Exp)),
    ("FIX", Some(Func::Fix)),
    ("FUP", Some(Func::Fup)),
    ("LN", Some(Func::Ln)),
    ("ROUND", Some(Func::Round)),
    ("SIN", Some(Func::Sin)),
    ("SQRT", Some(Func::Sqrt)),
    ("TAN", Some(Func::Tan)),
    ("EXISTS", None),
];

pub const FUNCTION_NAMES: &str = "ABS ACOS ASIN ATAN COS EXISTS EXP FIX FUP LN ROUND SIN SQRT TAN";

/// Why a line of the language was rejected: where (absolute span), what, and a hint.
#[derive(Clone, Debug, PartialEq)]
pub struct ParseErr {
    pub span: Span,
    pub message: String,
    pub hint: Option<String>,
}

/// A cursor over one line's text; `base` is the line's offset in the file.
pub struct Cursor<'a> {
    pub text: &'a str,
    pub base: usize,
    pub at: usize,
}

impl<'a> Cursor<'a> {
    pub fn new(text: &'a str, base: usize) -> Self {
        Cursor { text, base, at: 0 }
    }

    pub fn skip_blanks(&mut self) {
        let b = self.text.as_bytes();
        while self.at < b.len() && (b[self.at] == b' ' || b[self.at] == b'\t') {
            self.at += 1;
        }
    }

    /// The next character after blanks, not consumed.
    pub fn peek(&mut self) -> Option<u8> {
        self.skip_blanks();
        self.text.as_bytes().get(self.at).copied()
    }

    pub fn rest(&self) -> &'a str {
        &self.text[self.at..]
    }

    /// The absolute span from `from` (an offset in the line) to here.
    pub fn span_from(&self, from: usize) -> Span {
        Span::new(self.base + from, self.base + self.at.max(from + 1).min(self.text.len().max(from + 1)))
    }

    pub fn err<T>(
        &self,
        from: usize,
        len: usize,
        message: impl Into<String>,
        hint: Option<&str>,
    ) -> Result<T, ParseErr> {
        let end = (from + len.max(1)).min(self.text.len()).max(from);
        let mut end = end;
        while !self.text.is_char_boundary(end) {
            end += 1;
        }
        Err(ParseErr {
            span: Span::new(self.base + from, self.base + end.max(from)),
            message: message.into(),
            hint: hint.map(str::to_string),
        })
    }

    /// Consumes `word` (ASCII, case-insensitive, blanks allowed between its letters) when it
    /// comes next.
    pub fn eat_word(&mut self, word: &str) -> bool {
        self.skip_blanks();
        let b = self.text.as_bytes();
        let mut k = self.at;
        for w in word.bytes() {
            while k < b.len() && (b[k] == b' ' || b[k] == b'\t') {
                k += 1;
            }
            if k >= b.len() || !b[k].eq_ignore_ascii_case(&w) {
                return false;
            }
            k += 1;
        }
        self.at = k;
        true
    }

    fn expect(&mut self, c: u8, what: &str) -> Result<(), ParseErr> {
        if self.peek() == Some(c) {
            self.at += 1;
            Ok(())
        } else {
            let found = self.found();
            self.err(self.at, 1, format!("expected '{}' {what}, found {found}", c as char), None)
        }
    }

    pub fn found(&mut self) -> String {
        match self.rest().chars().next() {
            None => "the end of the line".into(),
            Some(c) => format!("'{c}'"),
        }
    }

    /// A run of ASCII letters (and `_`), with blanks between them removed, upper-cased, not
    /// consumed; returns the name and the offset after it.
    pub fn letters(&mut self) -> (String, usize) {
        self.skip_blanks();
        let b = self.text.as_bytes();
        let mut k = self.at;
        let mut name = String::new();
        while k < b.len() && (b[k].is_ascii_alphabetic() || b[k] == b'_') {
            name.push(b[k].to_ascii_uppercase() as char);
            k += 1;
        }
        (name, k)
    }
}

/// `[ expression ]`: the cursor stands on the `[`.
pub fn bracketed(c: &mut Cursor) -> Result<Expr, ParseErr> {
    let open = c.at;
    c.expect(b'[', "opening an expression")?;
    let mut operands = vec![value(c)?];
    let mut ops: Vec<(BinOp, Span)> = Vec::new();
    loop {
        match c.peek() {
            Some(b']') => {
                c.at += 1;
                break;
            }
            None => return c.err(open, 1, "expression not closed: '[' without ']'", Some("add ']'")),
            _ => {}
        }
        let at = c.at;
        let Some(&(_, op)) = OPERATORS.iter().find(|(t, _)| c.eat_word(t)) else {
            let found = c.found();
            return c.err(
                at,
                1,
                format!("expected a binary operator or ']', found {found}"),
                Some("operators: ** * / MOD + - EQ NE GT GE LT LE AND OR XOR"),
            );
        };
        let span = Span::new(c.base + at, c.base + c.at);
        // Reduce while the operator on the stack binds at least as tightly (left association).
        while let Some(&(top, s)) = ops.last() {
            if top.precedence() < op.precedence() {
                break;
            }
            ops.pop();
            reduce(&mut operands, top, s);
        }
        ops.push((op, span));
        operands.push(value(c)?);
    }
    while let Some((op, s)) = ops.pop() {
        reduce(&mut operands, op, s);
    }
    Ok(operands.pop().unwrap_or(Expr::Num(0.0)))
}

fn reduce(operands: &mut Vec<Expr>, op: BinOp, span: Span) {
    let (Some(b), Some(a)) = (operands.pop(), operands.pop()) else { return };
    operands.push(Expr::Binary(op, Box::new(a), Box::new(b), span));
}

/// A value: a number, `[expression]`, a parameter, a signed value or a function call
/// (LinuxCNC's `read_real_value`).
pub fn value(c: &mut Cursor) -> Result<Expr, ParseErr> {
    let at = c.at;
    match c.peek() {
        None => c.err(at, 1, "expected a value, found the end of the line", None),
        Some(b'[') => bracketed(c),
        Some(b'#') => parameter(c),
        Some(s @ (b'+' | b'-')) => {
            let after = c.text.as_bytes()[c.at + 1..].iter().find(|b| **b != b' ' && **b != b'\t').copied();
            if after.is_some_and(|d| d.is_ascii_digit() || d == b'.') {
                number(c)
            } else {
                c.at += 1;
                let v = value(c)?;
                Ok(if s == b'-' { Expr::Neg(Box::new(v)) } else { v })
            }
        }
        Some(l) if l.is_ascii_alphabetic() => function(c),
        Some(_) => number(c),
    }
}

fn number(c: &mut Cursor) -> Result<Expr, ParseErr> {
    let at = c.at;
    match super::lexer::number(c.rest()) {
        Ok((r, v)) => {
            c.at = c.text.len() - r.len();
            Ok(Expr::Num(v))
        }
        Err(nom::Err::Failure(e)) => c.err(at, e.len, e.message, None),
        Err(_) => {
            let found = c.found();
            c.err(
                at,
                1,
                format!("expected a value, found {found}"),
                Some("a value is a number, [expression], #parameter or FUNCTION[...]"),
            )
        }
    }
}

fn function(c: &mut Cursor) -> Result<Expr, ParseErr> {
    let at = c.at;
    let (name, end) = c.letters();
    let Some(&(_, f)) = FUNCS.iter().find(|(n, _)| *n == name) else {
        return c.err(
            at,
            end - at,
            format!("unknown function {name}"),
            Some(&format!("the functions: {FUNCTION_NAMES}")),
        );
    };
    c.at = end;
    if c.peek() != Some(b'[') {
        let found = c.found();
        return c.err(c.at, 1, format!("expected '[' after {name}, found {found}"), None);
    }
    match (f, name.as_str()) {
        (Some(f), _) => {
            let arg = bracketed(c)?;
            Ok(Expr::Func(f, Box::new(arg), c.span_from(at)))
        }
        (None, "ATAN") => {
            let y = bracketed(c)?;
            if c.peek() != Some(b'/') {
                let found = c.found();
                return c.err(
                    c.at,
                    1,
                    format!("expected '/' after ATAN[...], found {found}"),
                    Some("write ATAN[y]/[x]"),
                );
            }
            c.at += 1;
            if c.peek() != Some(b'[') {
                let found = c.found();
                return c.err(
                    c.at,
                    1,
                    format!("expected '[' after ATAN[...]/, found {found}"),
                    Some("write ATAN[y]/[x]"),
                );
            }
            let x = bracketed(c)?;
            Ok(Expr::Atan(Box::new(y), Box::new(x)))
        }
        _ => {
            // EXISTS[#ref]: only a reference, not read.
            c.at += 1;
            if c.peek() != Some(b'#') {
                let found = c.found();
                return c.err(
                    c.at,
                    1,
                    format!("expected '#' in EXISTS[...], found {found}"),
                    Some("write EXISTS[#<name>] or EXISTS[#n]"),
                );
            }
            let r = parameter(c)?;
            if c.peek() != Some(b']') {
                let found = c.found();
                return c.err(
                    c.at,
                    1,
                    format!("expected ']' closing EXISTS[...], found {found}"),
                    Some("EXISTS takes one parameter, not an expression"),
                );
            }
            c.at += 1;
            Ok(Expr::Exists(Box::new(r)))
        }
    }
}

/// `#n`, `##n`, `#[...]` or `#<name>`: the cursor stands on the `#`.
pub fn parameter(c: &mut Cursor) -> Result<Expr, ParseErr> {
    let at = c.at;
    c.expect(b'#', "")?;
    if c.peek() == Some(b'<') {
        let name = named(c)?;
        return Ok(Expr::Named(name, c.span_from(at)));
    }
    if c.peek().is_some_and(|b| b.is_ascii_alphabetic()) {
        let (name, end) = c.letters();
        let hint = format!("a named parameter is written #<{}>", name.to_ascii_lowercase());
        return c.err(at, end - at, format!("parameter #{name}: a number or <name> must follow '#'"), Some(&hint));
    }
    if c.peek().is_none() {
        return c.err(at, 1, "parameter '#' without a number or <name>", Some("write #1 or #<name>"));
    }
    let index = value(c)?;
    Ok(Expr::Param(Box::new(index), c.span_from(at)))
}

/// `<name>` after a `#`: blanks removed, lower-cased (LinuxCNC's names are case-insensitive).
pub fn named(c: &mut Cursor) -> Result<Box<str>, ParseErr> {
    let at = c.at;
    c.expect(b'<', "")?;
    let Some(k) = c.rest().find('>') else {
        return c.err(at, c.text.len() - at, "named parameter not terminated: '<' without '>'", Some("add '>'"));
    };
    let name: String =
        c.rest()[..k].chars().filter(|ch| *ch != ' ' && *ch != '\t').flat_map(char::to_lowercase).collect();
    c.at += k + 1;
    if name.is_empty() {
        return c.err(at, k + 2, "empty parameter name '#<>'", None);
    }
    Ok(name.into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The expression in a prefix form, or the error's column and message.
    fn show(e: &Expr) -> String {
        match e {
            Expr::Num(v) => format!("{v}"),
            Expr::Param(i, _) => format!("#{}", show(i)),
            Expr::Named(n, _) => format!("#<{n}>"),
            Expr::Neg(a) => format!("(neg {})", show(a)),
            Expr::Func(f, a, _) => format!("({f:?} {})", show(a)),
            Expr::Atan(y, x) => format!("(atan {} {})", show(y), show(x)),
            Expr::Exists(r) => format!("(exists {})", show(r)),
            Expr::Binary(op, a, b, _) => format!("({op:?} {} {})", show(a), show(b)),
        }
    }

    fn check(src: &str, expected: &str) {
        let mut c = Cursor::new(src, 0);
        let got = match value(&mut c) {
            Ok(e) => show(&e),
            Err(e) => format!("{}: {}", e.span.start + 1, e.message),
        };
        assert_eq!(got, expected, "{src}");
    }

    #[test]
    fn precedence() {
        check("[1 + 2 * 3]", "(Add 1 (Mul 2 3))");
        check("[1 * 2 + 3]", "(Add (Mul 1 2) 3)");
        check("[2 ** 3 * 2]", "(Mul (Pow 2 3) 2)");
        check("[2 * 3 ** 2]", "(Mul 2 (Pow 3 2))");
        check("[2 ** 3 ** 2]", "(Pow (Pow 2 3) 2)");
        check("[8 - 2 - 1]", "(Sub (Sub 8 2) 1)");
        check("[8 / 2 mod 3]", "(Mod (Div 8 2) 3)");
        check("[1 + 2 LT 4]", "(Lt (Add 1 2) 4)");
        check("[1 LT 2 AND 3 GE 4]", "(And (Lt 1 2) (Ge 3 4))");
        check("[1 or 0 xor 1 and 1]", "(And (Xor (Or 1 0) 1) 1)");
        check("[1 EQ 1 NE 0 GT 1 LE 2]", "(Le (Gt (Ne (Eq 1 1) 0) 1) 2)");
        check("[[1 + 2] * 3]", "(Mul (Add 1 2) 3)");
    }

    #[test]
    fn values() {
        check("-[1]", "(neg 1)");
        check("-1", "-1");
        check("- #1", "(neg #1)");
        check("##2", "##2");
        check("#[1+2]", "#(Add 1 2)");
        check("#< My Name >", "#<myname>");
        check("sin[30]", "(Sin 30)");
        check("ATAN[1]/[2]", "(atan 1 2)");
        check("exists[#<a>]", "(exists #<a>)");
        for (name, f) in FUNCS.iter().filter_map(|(n, f)| f.map(|f| (n, f))) {
            check(&format!("{name}[1]"), &format!("({f:?} 1)"));
        }
    }

    #[test]
    fn errors() {
        check("[1 + 2", "1: expression not closed: '[' without ']'");
        check("[1 ? 2]", "4: expected a binary operator or ']', found '?'");
        check("[1 +]", "5: expected a value, found ']'");
        check("FOO[1]", "1: unknown function FOO");
        check("ATAN[1]", "8: expected '/' after ATAN[...], found the end of the line");
        check("EXISTS[1]", "8: expected '#' in EXISTS[...], found '1'");
        check("EXISTS[#1+#2]", "10: expected ']' closing EXISTS[...], found '+'");
        check("#<foo", "2: named parameter not terminated: '<' without '>'");
        check("#foo", "1: parameter #FOO: a number or <name> must follow '#'");
        check("#", "1: parameter '#' without a number or <name>");
        check("SIN 1", "5: expected '[' after SIN, found '1'");
    }
}
