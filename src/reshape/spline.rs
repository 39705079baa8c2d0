//! Natural cubic spline on a uniform grid (eq. 14 of the paper represents T_d by one).

/// A natural cubic spline through `y` at spacing `h`: its values and second derivatives.
pub(crate) struct Spline {
    y: Vec<f64>,
    m: Vec<f64>,
    h: f64,
}

impl Spline {
    /// Through the points; natural ends (zero second derivative). One point is a constant.
    pub(crate) fn natural(y: &[f64], h: f64) -> Spline {
        let n = y.len();
        let mut m = vec![0.0; n];
        if n >= 3 {
            // M_{i-1} + 4 M_i + M_{i+1} = 6 (y_{i+1} - 2 y_i + y_{i-1}) / h^2 for the inner points,
            // by the Thomas algorithm.
            let inner = n - 2;
            let mut c = vec![0.0; inner];
            let mut d = vec![0.0; inner];
            for i in 0..inner {
                let rhs = 6.0 * (y[i + 2] - 2.0 * y[i + 1] + y[i]) / (h * h);
                let (cp, dp) = if i == 0 { (0.0, 0.0) } else { (c[i - 1], d[i - 1]) };
                let den = 4.0 - cp;
                c[i] = 1.0 / den;
                d[i] = (rhs - dp) / den;
            }
            for i in (0..inner).rev() {
                let next = if i + 1 < inner { m[i + 2] } else { 0.0 };
                m[i + 1] = d[i] - c[i] * next;
            }
        }
        Spline { y: y.to_vec(), m, h }
    }

    /// First derivative at `tau` into interval `i` (between points i and i + 1).
    pub(crate) fn slope(&self, i: usize, tau: f64) -> f64 {
        if self.y.len() < 2 {
            return 0.0;
        }
        let i = i.min(self.y.len() - 2);
        let (h, m0, m1) = (self.h, self.m[i], self.m[i + 1]);
        (self.y[i + 1] - self.y[i]) / h - h * (2.0 * m0 + m1) / 6.0 + m0 * tau + (m1 - m0) * tau * tau / (2.0 * h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_line_has_its_slope_everywhere() {
        let s = Spline::natural(&[1.0, 3.0, 5.0, 7.0], 0.5);
        for i in 0..3 {
            assert!((s.slope(i, 0.2) - 4.0).abs() < 1e-12);
        }
    }

    #[test]
    fn a_smooth_curve_has_accurate_inner_slopes() {
        let h = 0.01;
        let y: Vec<f64> = (0..200).map(|k| (k as f64 * h).sin()).collect();
        let s = Spline::natural(&y, h);
        let t = 100.0 * h + 0.3 * h;
        assert!((s.slope(100, 0.3 * h) - t.cos()).abs() < 1e-6);
    }
}
