//! Arc length by adaptive Gauss-Legendre quadrature of the parametric speed |C'(u)|.

/// 5-point Gauss-Legendre nodes and weights on [-1, 1].
const NODES: [f64; 5] =
    [-0.906_179_845_938_664, -0.538_469_310_105_683_1, 0.0, 0.538_469_310_105_683_1, 0.906_179_845_938_664];
const WEIGHTS: [f64; 5] = [
    0.236_926_885_056_189_1,
    0.478_628_670_499_366_5,
    0.568_888_888_888_888_9,
    0.478_628_670_499_366_5,
    0.236_926_885_056_189_1,
];

/// The 5-point rule on [a, b].
pub fn gauss5(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> f64 {
    let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
    let mut sum = 0.0;
    for (x, w) in NODES.iter().zip(WEIGHTS) {
        sum += w * f(m + h * x);
    }
    sum * h
}

/// 3-point Gauss-Legendre nodes (+-sqrt(3/5), 0) and weights (5/9, 8/9).
const NODES3: [f64; 3] = [-0.774_596_669_241_483_4, 0.0, 0.774_596_669_241_483_4];
const WEIGHTS3: [f64; 3] = [5.0 / 9.0, 8.0 / 9.0, 5.0 / 9.0];

/// The 3-point rule on [a, b] (exact for degree 5): for the short steps of a grid whose
/// integrand barely changes across a step.
pub fn gauss3(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64) -> f64 {
    let (m, h) = (0.5 * (a + b), 0.5 * (b - a));
    let mut sum = 0.0;
    for (x, w) in NODES3.iter().zip(WEIGHTS3) {
        sum += w * f(m + h * x);
    }
    sum * h
}

/// Most bisections one integral may make: a near-singular curve (NURBS weights of 1e-9 and
/// 1e6 side by side) must cost milliseconds, not minutes; smooth curves stop far earlier.
const BISECTIONS: u32 = 1 << 14;

/// Integral of `f` over [a, b] to within about `tol` (absolute), by bisection where the
/// 5-point rule on the halves disagrees with the rule on the whole.
pub fn integrate(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64, tol: f64) -> f64 {
    let whole = gauss5(f, a, b);
    let mut budget = BISECTIONS;
    refine(f, a, b, whole, tol, 0, &mut budget)
}

fn refine(f: &mut impl FnMut(f64) -> f64, a: f64, b: f64, whole: f64, tol: f64, depth: u32, budget: &mut u32) -> f64 {
    let m = 0.5 * (a + b);
    let (left, right) = (gauss5(f, a, m), gauss5(f, m, b));
    if (left + right - whole).abs() <= tol || depth >= 40 || m <= a || m >= b || *budget == 0 {
        return left + right;
    }
    *budget -= 1;
    refine(f, a, m, left, 0.5 * tol, depth + 1, budget) + refine(f, m, b, right, 0.5 * tol, depth + 1, budget)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(mut f: impl FnMut(f64) -> f64, a: f64, b: f64, expected: f64) {
        let got = integrate(&mut f, a, b, 1e-12);
        assert!((got - expected).abs() < 1e-10, "got {got}, expected {expected}");
    }

    #[test]
    fn integrates() {
        check(|x| x.powi(9), 0.0, 1.0, 0.1);
        check(f64::sin, 0.0, std::f64::consts::PI, 2.0);
        check(|x| (1.0 - x * x).max(0.0).sqrt(), -1.0, 1.0, std::f64::consts::FRAC_PI_2);
    }

    #[test]
    fn a_nearly_singular_integrand_stops_at_the_budget() {
        let mut calls = 0u64;
        let got = integrate(
            &mut |x: f64| {
                calls += 1;
                1.0 / (x.abs() + 1e-300)
            },
            -1.0,
            1.0,
            1e-12,
        );
        assert!(got.is_finite() && got > 0.0);
        assert!(calls < 20 * u64::from(BISECTIONS), "{calls} evaluations");
    }
}
