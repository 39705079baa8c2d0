//! Number formatting for the dense output, without allocating per number.

/// Writes `n / 10^decimals` where `n` is an integer-valued f64 (the rounded value in units of
/// the last digit): `-12345, 4` -> `-1.2345`. Zero is never written with a minus sign.
pub fn push_fixed(out: &mut String, n: f64, decimals: u32) {
    if n.is_nan() || n.abs() >= 9.0e15 {
        // Out of the exact integer range: such a coordinate is not a machine position.
        out.push_str(&format!("{:.*}", decimals as usize, n / 10f64.powi(decimals as i32)));
        return;
    }
    let neg = n < 0.0;
    let mut m = n.abs() as u64;
    let mut buf = [0u8; 24];
    let mut i = buf.len();
    let mut digits = 0;
    while m > 0 || digits <= decimals {
        if digits == decimals && decimals > 0 {
            i -= 1;
            buf[i] = b'.';
        }
        i -= 1;
        buf[i] = b'0' + (m % 10) as u8;
        m /= 10;
        digits += 1;
    }
    if neg && n != 0.0 {
        out.push('-');
    }
    out.push_str(std::str::from_utf8(&buf[i..]).expect("ASCII digits"));
}

/// Writes the shortest decimal that reads back as `x` (ryu), without a trailing `.0`.
pub fn push_shortest(out: &mut String, x: f64) {
    let mut b = ryu::Buffer::new();
    let s = b.format(if x == 0.0 { 0.0 } else { x });
    out.push_str(s.strip_suffix(".0").unwrap_or(s));
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(n: f64, d: u32, expected: &str) {
        let mut s = String::new();
        push_fixed(&mut s, n, d);
        assert_eq!(s, expected);
    }

    #[test]
    fn fixed() {
        check(-12345.0, 4, "-1.2345");
        check(5.0, 4, "0.0005");
        check(-0.0, 4, "0.0000");
        check(0.0, 0, "0");
        check(-7.0, 0, "-7");
        check(1234567.0, 3, "1234.567");
        check(-50.0, 1, "-5.0");
    }

    #[test]
    fn shortest() {
        for (x, e) in [(60000.0, "60000"), (120000.0, "120000"), (9000.5, "9000.5"), (-0.0, "0")] {
            let mut s = String::new();
            push_shortest(&mut s, x);
            assert_eq!(s, e);
        }
    }
}
