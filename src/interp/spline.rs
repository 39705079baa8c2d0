//! Splines as `geometry::Nurbs`: G5 cubic and G5.1 quadratic Bezier (one span), LinuxCNC
//! G5.2/G5.3 NURBS blocks (uniform clamped knots) and Fanuc G6.2 NURBS (knots given).

use crate::diag::Span;
use crate::geometry::{Nurbs, Vec3};

/// A Bezier curve through its control points (degree = points - 1), one span.
pub fn bezier(points: Vec<Vec3>) -> Nurbs {
    let degree = points.len() - 1;
    let mut knots = vec![0.0; degree + 1];
    knots.extend(std::iter::repeat_n(1.0, degree + 1));
    let weights = vec![1.0; points.len()];
    Nurbs { degree, knots, points, weights }
}

/// LinuxCNC's nurbs_G5_knot_vector_creator for `count` control points of order `k`:
/// k zeros, then 1, 2, ..., then k equal end knots.
pub fn linuxcnc_knots(count: usize, k: usize) -> Vec<f64> {
    let n = count - 1;
    (0..=n + k)
        .map(|i| {
            if i < k {
                0.0
            } else if i <= n {
                (i - k + 1) as f64
            } else {
                (n + 2 - k) as f64
            }
        })
        .collect()
}

/// Which dialect a NURBS block being read is in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Dialect {
    /// LinuxCNC G5.2 ... G5.3: P weights, L order, knots by rule.
    G52,
    /// Fanuc G6.2: P order, K knots, R weights; the last `order` blocks hold only K.
    G62,
}

/// A NURBS block being read, control point by control point.
#[derive(Clone, Debug)]
pub struct NurbsBlock {
    pub dialect: Dialect,
    pub order: usize,
    pub points: Vec<Vec3>,
    pub weights: Vec<f64>,
    pub knots: Vec<f64>,
    /// Fanuc: knot-only blocks read so far.
    pub end_knots: usize,
    /// The opening block's span and line, and the span so far.
    pub line: u32,
    pub span: Span,
    /// Feed in force at the opening block (raw F value, program units per minute or 1/min).
    pub feed_raw: Option<f64>,
}

impl NurbsBlock {
    /// The curve, or why the data do not make one.
    pub fn finish(&self) -> Result<Nurbs, String> {
        let k = self.order;
        let n = self.points.len();
        if k < 2 {
            return Err(format!("NURBS order {k} is too low: the order (degree + 1) must be at least 2"));
        }
        if n < k {
            return Err(format!("NURBS of order {k} needs at least {k} control points, it has {n}"));
        }
        if let Some(w) = self.weights.iter().find(|w| **w <= 0.0 || !w.is_finite()) {
            return Err(format!("NURBS weight {w} must be positive"));
        }
        let knots = match self.dialect {
            Dialect::G52 => linuxcnc_knots(n, k),
            Dialect::G62 => {
                let knots = self.knots.clone();
                if knots.len() != n + k {
                    return Err(format!(
                        "G6.2 NURBS with {n} control points of order {k} needs {} knots, it has {}",
                        n + k,
                        knots.len()
                    ));
                }
                if knots.windows(2).any(|w| w[1] < w[0]) {
                    return Err("G6.2 knots (K) must not decrease".into());
                }
                if knots[..k].iter().any(|x| *x != knots[0]) || knots[n..].iter().any(|x| *x != knots[n + k - 1]) {
                    return Err(format!("G6.2 knots must begin and end with {k} equal knots (a clamped NURBS)"));
                }
                if knots[0] == knots[n + k - 1] {
                    return Err("G6.2 knots span an empty range".into());
                }
                knots
            }
        };
        Ok(Nurbs { degree: k - 1, knots, points: self.points.clone(), weights: self.weights.clone() })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn knots() {
        assert_eq!(linuxcnc_knots(4, 3), vec![0.0, 0.0, 0.0, 1.0, 2.0, 2.0, 2.0]);
        assert_eq!(linuxcnc_knots(3, 3), vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let b = bezier(vec![Vec3::zeros(), Vec3::x(), Vec3::y(), Vec3::z()]);
        assert_eq!(b.knots.len(), 8);
        assert_eq!(b.degree, 3);
    }
}
