//! Range and stability checks of a profile's values, each reported at its key's line and
//! column.

use toml::Spanned;

use crate::diag::{Diagnostic, Span};
use crate::servo::AxisModel;

pub(super) fn span_of<T>(s: &Spanned<T>) -> Span {
    let r = s.span();
    Span::new(r.start, r.end)
}

/// The span of the key of `key = value` given the value's span: back over blanks, the `=`,
/// blanks and the key (bare or quoted). The value's own span when the text is not that shape
/// (a value inside an inline table or array).
fn key_span(src: &str, value: Span) -> Span {
    let b = src.as_bytes();
    let mut i = value.start.min(b.len());
    let skip_blanks = |mut i: usize| {
        while i > 0 && (b[i - 1] == b' ' || b[i - 1] == b'\t') {
            i -= 1;
        }
        i
    };
    i = skip_blanks(i);
    if i == 0 || b[i - 1] != b'=' {
        return value;
    }
    let end = skip_blanks(i - 1);
    let mut start = end;
    if start > 0 && (b[start - 1] == b'"' || b[start - 1] == b'\'') {
        let q = b[start - 1];
        start -= 1;
        while start > 0 && b[start - 1] != q {
            start -= 1;
        }
        start = start.saturating_sub(1);
    } else {
        while start > 0 && (b[start - 1].is_ascii_alphanumeric() || b"_-.".contains(&b[start - 1])) {
            start -= 1;
        }
    }
    if start == end { value } else { Span::new(start, end) }
}

/// Collects the errors of one profile.
pub(super) struct Checker<'a> {
    src: &'a str,
    pub diags: Vec<Diagnostic>,
}

impl<'a> Checker<'a> {
    pub fn new(src: &'a str) -> Self {
        Checker { src, diags: Vec::new() }
    }

    /// An error at the key of the spanned value.
    pub fn error_at_key<T>(&mut self, v: &Spanned<T>, message: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(key_span(self.src, span_of(v)), message));
        self.diags.last_mut().expect("just pushed")
    }

    pub fn positive(&mut self, key: &str, v: &Spanned<f64>) -> f64 {
        let x = *v.get_ref();
        if !(x > 0.0 && x.is_finite()) {
            self.error_at_key(v, format!("`{key}` must be a positive number, found {x}"));
        }
        x
    }

    pub fn non_negative(&mut self, key: &str, v: &Spanned<f64>) -> f64 {
        let x = *v.get_ref();
        if !(x >= 0.0 && x.is_finite()) {
            self.error_at_key(v, format!("`{key}` must be zero or positive, found {x}"));
        }
        x
    }

    pub fn finite(&mut self, key: &str, v: &Spanned<f64>) -> f64 {
        let x = *v.get_ref();
        if !x.is_finite() {
            self.error_at_key(v, format!("`{key}` must be a finite number, found {x}"));
        }
        x
    }

    /// The PID gains: the inverse of the controller, kd s^2 + kp s + ki, must be Hurwitz
    /// (reshaping integrates it), and the closed loop J s^3 + (B + K kd) s^2 + K kp s + K ki
    /// (K = ka kt rg) must be stable (Routh: all coefficients positive and
    /// (B + K kd) K kp > J K ki).
    pub fn gains(&mut self, m: &AxisModel, kp: &Spanned<f64>, ki: &Spanned<f64>, kd: &Spanned<f64>) {
        let hint = "the roots of kd s^2 + kp s + ki must lie in the left half plane: kp > 0, ki >= 0, kd >= 0";
        let unstable =
            |why: String| format!("PID gains kp {}, ki {}, kd {} make the inverse unstable: {why}", m.kp, m.ki, m.kd);
        if m.kd < 0.0 {
            self.error_at_key(kd, unstable("kd < 0 gives a root in the right half plane".into()))
                .hints
                .push(hint.into());
        } else if m.kp <= 0.0 {
            let why =
                if m.kd == 0.0 && m.kp == 0.0 { "kp = kd = 0 leave no zero to cancel".into() } else { root_text(m) };
            self.error_at_key(kp, unstable(why)).hints.push(hint.into());
        } else if m.ki < 0.0 {
            // ki = 0 (a PD or P drive) leaves e's law first order or algebraic: fine.
            self.error_at_key(ki, unstable(root_text(m))).hints.push(hint.into());
        }
        let k = m.ka * m.kt * m.rg;
        let (a3, a2, a1, a0) = (m.J, m.B + k * m.kd, k * m.kp, k * m.ki);
        let positive = [a3, a2, a1, a0].iter().all(|&a| a > 0.0);
        if positive && a2 * a1 <= a3 * a0 {
            self.error_at_key(
                kd,
                format!(
                    "the closed loop J s^3 + (B + K kd) s^2 + K kp s + K ki is unstable: (B + K kd) K kp = {} <= J K ki = {}",
                    a2 * a1,
                    a3 * a0
                ),
            )
            .hints
            .push("raise kd or kp, or lower ki".into());
        }
    }
}

/// "a root at s = ..." for kd s^2 + kp s + ki with a root at or right of the axis.
fn root_text(m: &AxisModel) -> String {
    let (a, b, c) = (m.kd, m.kp, m.ki);
    let root = if a == 0.0 {
        -c / b
    } else {
        let disc = b * b - 4.0 * a * c;
        if disc < 0.0 {
            return format!("complex roots with real part {:.6}", -b / (2.0 * a) + 0.0);
        }
        // The larger root, by the cancellation-free pair q / a, c / q.
        let q = -0.5 * (b + if b >= 0.0 { disc.sqrt() } else { -disc.sqrt() });
        if q == 0.0 { 0.0 } else { (q / a).max(c / q) }
    };
    format!("a root at s = {:.6}", root + 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_spans() {
        let check = |src: &str, value_at: usize, expected: &str| {
            let v = Span::new(value_at, src.len());
            let k = key_span(src, v);
            assert_eq!(&src[k.start..k.end], expected, "{src}");
        };
        check("a\nkp = 10", 7, "kp");
        check("kp=10", 3, "kp");
        check("\"k p\" = 1", 8, "\"k p\"");
        check("x = [1, 2]", 8, "2]"); // inside an array: the value itself
    }
}
