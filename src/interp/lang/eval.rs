//! Parameters and the value of an expression (LinuxCNC's "Numbered Parameters", "Named
//! Parameters" and "Expressions"): numbered `#1`-`#5399`, local and global named ones, the
//! system parameters read from the interpreter's state, and every operator and function.

use std::collections::HashMap;

use crate::diag::{Diagnostic, Span};
use crate::syntax::expr::{BinOp, Expr, Func};

/// The highest numbered parameter (#1-#5399 the program's, above them the system's).
pub const MAX_PARAM: usize = 5602;
/// LinuxCNC's tolerance of `EQ` and `NE`, and of a value read as an integer.
const TOLERANCE_EQUAL: f64 = 0.0001;

/// What the system parameters read of the interpreter's state, taken before each line.
#[derive(Clone, Copy, Debug, Default)]
pub struct View {
    /// The position in program units.
    pub pos: [f64; 3],
    pub inch: bool,
    pub incremental: bool,
    pub inverse_time: bool,
    /// The F in force, program units per minute.
    pub feed: f64,
    /// The plane as G code times 10 (170, 180, 190).
    pub plane: u32,
    /// The coordinate system as G code times 10 (540 ... 593).
    pub coord: u32,
    /// The motion mode as G code times 10, -1 with none.
    pub motion: f64,
    pub line: u32,
    /// #5401-#5413: the loaded tool's entry in the tool table.
    pub tool: [f64; 13],
}

/// Every parameter of a run.
pub struct Params {
    numbered: Vec<f64>,
    globals: HashMap<Box<str>, f64>,
    /// The named locals of each call level (0: the main program).
    locals: Vec<HashMap<Box<str>, f64>>,
    pub current_tool: f64,
    pub selected_tool: f64,
    /// `#<_value>` and `#<_value_returned>`: what the last subroutine returned.
    pub value: f64,
    pub value_returned: bool,
}

impl Default for Params {
    fn default() -> Self {
        let mut numbered = vec![0.0; MAX_PARAM + 1];
        // The coordinate system in force: G54.
        numbered[5220] = 1.0;
        Params {
            numbered,
            globals: HashMap::new(),
            locals: vec![HashMap::new()],
            current_tool: 0.0,
            selected_tool: -1.0,
            value: 0.0,
            value_returned: false,
        }
    }
}

impl Params {
    pub fn call_level(&self) -> usize {
        self.locals.len() - 1
    }

    /// A call: `args` become #1, #2, ... (the rest of #1-#30 zero); returns what they were.
    pub fn enter(&mut self, args: &[f64]) -> [f64; 30] {
        let mut saved = [0.0; 30];
        saved.copy_from_slice(&self.numbered[1..31]);
        for (k, p) in self.numbered[1..31].iter_mut().enumerate() {
            *p = args.get(k).copied().unwrap_or(0.0);
        }
        self.locals.push(HashMap::new());
        saved
    }

    pub fn leave(&mut self, saved: &[f64; 30]) {
        self.numbered[1..31].copy_from_slice(saved);
        if self.locals.len() > 1 {
            self.locals.pop();
        }
    }

    /// The value of `#n` (`view` for the system parameters of the state).
    pub fn get(&self, n: usize, view: &View) -> f64 {
        match n {
            5220 => f64::from(coord_index(view.coord)),
            5400 => self.current_tool,
            5401..=5413 => view.tool[n - 5401],
            5420..=5422 => view.pos[n - 5420],
            5423..=5428 => 0.0,
            _ => self.numbered.get(n).copied().unwrap_or(0.0),
        }
    }

    /// The value of `#<name>`; `None` when it is not defined.
    pub fn named(&self, name: &str, view: &View) -> Option<f64> {
        if name.starts_with('_') {
            if let Some(v) = self.globals.get(name) {
                return Some(*v);
            }
            return self.system(name, view);
        }
        self.locals.last().and_then(|l| l.get(name)).copied()
    }

    fn system(&self, name: &str, view: &View) -> Option<f64> {
        let b = |x: bool| if x { 1.0 } else { 0.0 };
        Some(match name {
            "_x" | "_y" | "_z" => view.pos[usize::from(name.as_bytes()[1] - b'x')],
            "_a" | "_b" | "_c" | "_u" | "_v" | "_w" => 0.0,
            "_abs_x" | "_abs_y" | "_abs_z" => view.pos[usize::from(name.as_bytes()[5] - b'x')],
            "_metric" => b(!view.inch),
            "_imperial" => b(view.inch),
            "_absolute" => b(!view.incremental),
            "_incremental" => b(view.incremental),
            "_inverse_time" => b(view.inverse_time),
            "_units_per_minute" => b(!view.inverse_time),
            "_units_per_rev" => 0.0,
            "_feed" => view.feed,
            "_rpm" => 0.0,
            "_plane" => f64::from(view.plane),
            "_coord_system" => f64::from(view.coord),
            "_motion_mode" => view.motion,
            "_current_tool" => self.current_tool,
            "_selected_tool" => self.selected_tool,
            "_call_level" => self.call_level() as f64,
            "_value" => self.value,
            "_value_returned" => b(self.value_returned),
            "_line" => f64::from(view.line),
            "_task" => 0.0,
            "_vmajor" => 2.9,
            "_vminor" => 0.0,
            _ => return None,
        })
    }

    pub fn set(&mut self, n: usize, v: f64) {
        if let Some(p) = self.numbered.get_mut(n) {
            *p = v;
        }
    }

    pub fn set_named(&mut self, name: &str, v: f64) {
        if name.starts_with('_') {
            self.globals.insert(name.into(), v);
        } else if let Some(l) = self.locals.last_mut() {
            l.insert(name.into(), v);
        }
    }
}

/// G54 -> 1 ... G59.3 -> 9.
fn coord_index(code: u32) -> u32 {
    match code {
        540..=590 => (code - 540) / 10 + 1,
        591..=593 => code - 591 + 7,
        _ => 1,
    }
}

/// A value read as an integer (a parameter number, a repeat count): within LinuxCNC's tolerance
/// of a whole number.
pub fn integer(v: f64, span: Span, what: &str) -> Result<i64, Diagnostic> {
    let r = v.round();
    if (v - r).abs() > TOLERANCE_EQUAL || !r.is_finite() || r.abs() > 1e15 {
        return Err(Diagnostic::error(span, format!("{what} {v} is not a whole number")));
    }
    Ok(r as i64)
}

/// A parameter reference's number, checked against the range.
pub fn param_number(v: f64, span: Span) -> Result<usize, Diagnostic> {
    let n = integer(v, span, "parameter number")?;
    if n < 1 || n > MAX_PARAM as i64 {
        return Err(Diagnostic::error(span, format!("parameter number #{n} is out of range"))
            .with_hint(format!("numbered parameters are #1 to #{MAX_PARAM}")));
    }
    Ok(n as usize)
}

/// The value of `e`.
pub fn eval(e: &Expr, p: &Params, view: &View) -> Result<f64, Diagnostic> {
    Ok(match e {
        Expr::Num(v) => *v,
        Expr::Param(i, span) => p.get(param_number(eval(i, p, view)?, *span)?, view),
        Expr::Named(name, span) => match p.named(name, view) {
            Some(v) => v,
            None => {
                return Err(Diagnostic::error(*span, format!("named parameter #<{name}> is not defined"))
                    .with_hint(format!("set it before reading it: #<{name}> = ...")));
            }
        },
        Expr::Neg(a) => -eval(a, p, view)?,
        Expr::Exists(r) => match &**r {
            Expr::Named(name, _) => f64::from(u8::from(p.named(name, view).is_some())),
            Expr::Param(i, _) => {
                let n = eval(i, p, view)?;
                f64::from(u8::from(n.round() >= 1.0 && n.round() <= MAX_PARAM as f64))
            }
            other => eval(other, p, view)?,
        },
        Expr::Atan(y, x) => eval(y, p, view)?.atan2(eval(x, p, view)?).to_degrees(),
        Expr::Func(f, a, span) => func(*f, eval(a, p, view)?, *span)?,
        Expr::Binary(op, a, b, span) => binary(*op, eval(a, p, view)?, eval(b, p, view)?, *span)?,
    })
}

fn func(f: Func, x: f64, span: Span) -> Result<f64, Diagnostic> {
    let bad = |what: &str| Err(Diagnostic::error(span, format!("{what} (the argument is {x})")));
    Ok(match f {
        Func::Abs => x.abs(),
        Func::Acos if !(-1.0..=1.0).contains(&x) => return bad("ACOS of a value outside [-1, 1]"),
        Func::Acos => x.acos().to_degrees(),
        Func::Asin if !(-1.0..=1.0).contains(&x) => return bad("ASIN of a value outside [-1, 1]"),
        Func::Asin => x.asin().to_degrees(),
        Func::Cos => x.to_radians().cos(),
        Func::Exp => x.exp(),
        Func::Fix => x.floor(),
        Func::Fup => x.ceil(),
        Func::Ln if x <= 0.0 => return bad("LN of zero or a negative value"),
        Func::Ln => x.ln(),
        // Half away from zero, as LinuxCNC rounds.
        Func::Round => x.round(),
        Func::Sin => x.to_radians().sin(),
        Func::Sqrt if x < 0.0 => return bad("SQRT of a negative value"),
        Func::Sqrt => x.sqrt(),
        Func::Tan => x.to_radians().tan(),
    })
}

fn binary(op: BinOp, a: f64, b: f64, span: Span) -> Result<f64, Diagnostic> {
    let truth = |x: bool| if x { 1.0 } else { 0.0 };
    Ok(match op {
        BinOp::Pow if a < 0.0 && b.floor() != b => {
            return Err(Diagnostic::error(span, format!("{a} ** {b}: a negative value to a non-integer power")));
        }
        BinOp::Pow => a.powf(b),
        BinOp::Mul => a * b,
        BinOp::Div | BinOp::Mod if b == 0.0 => {
            return Err(
                Diagnostic::error(span, "division by zero").with_hint("the right-hand side of / and MOD must not be 0")
            );
        }
        BinOp::Div => a / b,
        // LinuxCNC's MOD: the remainder made non-negative.
        BinOp::Mod => {
            let r = a % b;
            if r < 0.0 { r + b.abs() } else { r }
        }
        BinOp::Add => a + b,
        BinOp::Sub => a - b,
        BinOp::Eq => truth((a - b).abs() < TOLERANCE_EQUAL),
        BinOp::Ne => truth((a - b).abs() >= TOLERANCE_EQUAL),
        BinOp::Gt => truth(a > b),
        BinOp::Ge => truth(a >= b),
        BinOp::Lt => truth(a < b),
        BinOp::Le => truth(a <= b),
        BinOp::And => truth(a != 0.0 && b != 0.0),
        BinOp::Or => truth(a != 0.0 || b != 0.0),
        BinOp::Xor => truth((a != 0.0) != (b != 0.0)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::syntax::expr::{Cursor, value};

    fn run(src: &str) -> Result<f64, String> {
        let mut p = Params::default();
        p.set(1, 2.0);
        p.set(2, 99999.0);
        p.set_named("a", 5.0);
        let view = View { pos: [1.0, 2.0, 3.0], coord: 550, ..View::default() };
        let e = value(&mut Cursor::new(src, 0)).map_err(|e| e.message)?;
        eval(&e, &p, &view).map_err(|d| format!("{}: {}", d.span.start + 1, d.message))
    }

    fn check(src: &str, expected: f64) {
        let got = run(src).unwrap_or_else(|e| panic!("{src}: {e}"));
        assert!((got - expected).abs() < 1e-9, "{src}: {got} != {expected}");
    }

    fn check_err(src: &str, expected: &str) {
        assert_eq!(run(src), Err(expected.to_string()), "{src}");
    }

    #[test]
    fn operators() {
        check("[2 ** 3]", 8.0);
        check("[2 ** 3 ** 2]", 64.0);
        check("[2 * 3 ** 2]", 18.0);
        check("[7 / 2]", 3.5);
        check("[7 MOD 3]", 1.0);
        check("[-7 MOD 3]", 2.0);
        check("[7.5 MOD 2]", 1.5);
        check("[1 + 2 * 3]", 7.0);
        check("[10 - 4 - 3]", 3.0);
        check("[1 EQ 1.00001]", 1.0);
        check("[1 EQ 1.001]", 0.0);
        check("[1 NE 1.001]", 1.0);
        check("[1 NE 1]", 0.0);
        check("[2 GT 1]", 1.0);
        check("[1 GT 1]", 0.0);
        check("[1 GE 1]", 1.0);
        check("[1 LT 1]", 0.0);
        check("[1 LE 1]", 1.0);
        check("[1 AND 0]", 0.0);
        check("[2 AND 3]", 1.0);
        check("[0 OR 0]", 0.0);
        check("[0 OR 3]", 1.0);
        check("[1 XOR 1]", 0.0);
        check("[1 XOR 0]", 1.0);
        // Comparisons below arithmetic, logic below comparisons.
        check("[1 + 1 EQ 2]", 1.0);
        check("[1 LT 2 AND 2 LT 1]", 0.0);
        check("[0 AND 0 OR 1]", 1.0);
        check("-[2 + 3]", -5.0);
        check("[- 2 ** 2]", 4.0);
    }

    #[test]
    fn functions() {
        check("ABS[-2.5]", 2.5);
        check("ACOS[0]", 90.0);
        check("ASIN[1]", 90.0);
        check("ATAN[1]/[1]", 45.0);
        check("ATAN[1]/[-1]", 135.0);
        check("COS[60]", 0.5);
        check("EXP[1]", std::f64::consts::E);
        check("FIX[-2.5]", -3.0);
        check("FUP[-2.5]", -2.0);
        check("FIX[2.5]", 2.0);
        check("FUP[2.1]", 3.0);
        check("LN[1]", 0.0);
        check("ROUND[2.5]", 3.0);
        check("ROUND[-2.5]", -3.0);
        check("ROUND[2.4]", 2.0);
        check("SIN[30]", 0.5);
        check("SQRT[16]", 4.0);
        check("TAN[45]", 1.0);
        check("EXISTS[#<a>]", 1.0);
        check("EXISTS[#<b>]", 0.0);
        check("EXISTS[#1]", 1.0);
        check("EXISTS[#99999]", 0.0);
        check("EXISTS[##2]", 0.0);
    }

    #[test]
    fn parameters() {
        check("#1", 2.0);
        check("##1", 99999.0);
        check("#[#1 * 1]", 99999.0);
        check("#3", 0.0);
        check("#<a>", 5.0);
        check("#<_x>", 1.0);
        check("#5422", 3.0);
        check("#5220", 2.0);
        check("#<_coord_system>", 550.0);
        check("#<_metric>", 1.0);
        check_err("#<b>", "1: named parameter #<b> is not defined");
        check_err("###2", "2: parameter number #99999 is out of range");
        check("#5399", 0.0);
        check_err("#0", "1: parameter number #0 is out of range");
        check_err("#1.5", "1: parameter number 1.5 is not a whole number");
    }

    #[test]
    fn errors() {
        check_err("[1 / 0]", "4: division by zero");
        check_err("[1 MOD [2 - 2]]", "4: division by zero");
        check_err("[-8 ** 0.5]", "5: -8 ** 0.5: a negative value to a non-integer power");
        check_err("SQRT[-1]", "1: SQRT of a negative value (the argument is -1)");
        check_err("LN[0]", "1: LN of zero or a negative value (the argument is 0)");
        check_err("ACOS[2]", "1: ACOS of a value outside [-1, 1] (the argument is 2)");
        check_err("ASIN[-2]", "1: ASIN of a value outside [-1, 1] (the argument is -2)");
    }

    #[test]
    fn calls_keep_parameters_local() {
        let mut p = Params::default();
        p.set(1, 7.0);
        p.set(31, 9.0);
        p.set_named("loc", 1.0);
        p.set_named("_glob", 2.0);
        let saved = p.enter(&[3.0]);
        let v = View::default();
        assert_eq!((p.get(1, &v), p.get(2, &v), p.get(31, &v)), (3.0, 0.0, 9.0));
        assert_eq!((p.named("loc", &v), p.named("_glob", &v), p.call_level()), (None, Some(2.0), 1));
        p.set_named("_glob", 4.0);
        p.leave(&saved);
        assert_eq!((p.get(1, &v), p.named("loc", &v), p.named("_glob", &v)), (7.0, Some(1.0), Some(4.0)));
    }
}
