//! Rational NURBS of any degree on a clamped knot vector: the point by de Boor's algorithm in
//! homogeneous coordinates, derivatives from the basis-function derivatives (Piegl and Tiller,
//! A2.3) and the quotient rule of the homogeneous curve.

use super::{Derivs, Nurbs, Vec3};

/// Orders up to this are evaluated with stack scratch; higher ones allocate.
const STACK_ORDER: usize = 8;

impl Nurbs {
    /// The parameter range [knots[degree], knots[n]].
    pub fn domain(&self) -> (f64, f64) {
        (self.knots[self.degree], self.knots[self.points.len()])
    }

    /// Checks the shape of the data: counts, clamped ends, non-decreasing knots, positive weights.
    pub fn validate(&self) -> Result<(), String> {
        let (n, p) = (self.points.len(), self.degree);
        if p == 0 || n < p + 1 {
            return Err(format!("a degree {p} NURBS needs at least {} control points, found {n}", p + 1));
        }
        if self.knots.len() != n + p + 1 {
            return Err(format!(
                "{n} control points of degree {p} need {} knots, found {}",
                n + p + 1,
                self.knots.len()
            ));
        }
        if self.weights.len() != n {
            return Err(format!("{n} control points need {n} weights, found {}", self.weights.len()));
        }
        if self.knots.windows(2).any(|w| w[0] > w[1]) || self.knots.iter().any(|k| !k.is_finite()) {
            return Err("knots must be finite and non-decreasing".into());
        }
        let (k, m) = (&self.knots, self.knots.len());
        if k[..=p].iter().any(|&x| x != k[0]) || k[m - p - 1..].iter().any(|&x| x != k[m - 1]) || k[p] >= k[n] {
            return Err(format!("the knot vector must be clamped: {} equal knots at each end", p + 1));
        }
        if self.weights.iter().any(|w| !(*w > 0.0 && w.is_finite())) {
            return Err("weights must be positive".into());
        }
        Ok(())
    }

    /// The knot span index i with knots[i] <= u < knots[i + 1], degree <= i < n.
    fn span(&self, u: f64) -> usize {
        let (p, n) = (self.degree, self.points.len());
        if u >= self.knots[n] {
            return (p..n).rev().find(|&i| self.knots[i] < self.knots[i + 1]).unwrap_or(n - 1);
        }
        if u <= self.knots[p] {
            return (p..n).find(|&i| self.knots[i] < self.knots[i + 1]).unwrap_or(p);
        }
        // knots[lo] <= u < knots[hi]
        let (mut lo, mut hi) = (p, n);
        while hi - lo > 1 {
            let mid = (lo + hi) / 2;
            if u < self.knots[mid] { hi = mid } else { lo = mid }
        }
        lo
    }

    pub fn point(&self, u: f64) -> Vec3 {
        let (a, b) = self.domain();
        if u <= a {
            return self.points[0];
        }
        if u >= b {
            return self.points[self.points.len() - 1];
        }
        let p = self.degree;
        if p < STACK_ORDER {
            let mut d = [[0.0; 4]; STACK_ORDER];
            self.de_boor(u, &mut d[..=p])
        } else {
            self.de_boor(u, &mut vec![[0.0; 4]; p + 1])
        }
    }

    fn de_boor(&self, u: f64, d: &mut [[f64; 4]]) -> Vec3 {
        let p = self.degree;
        let k = self.span(u);
        for (j, dj) in d.iter_mut().enumerate() {
            let (pt, w) = (self.points[k - p + j], self.weights[k - p + j]);
            *dj = [pt.x * w, pt.y * w, pt.z * w, w];
        }
        for r in 1..=p {
            for j in (r..=p).rev() {
                let (k0, k1) = (self.knots[j + k - p], self.knots[j + 1 + k - r]);
                let alpha = (u - k0) / (k1 - k0);
                let prev = d[j - 1];
                for (x, p) in d[j].iter_mut().zip(prev) {
                    *x = (1.0 - alpha) * p + alpha * *x;
                }
            }
        }
        let h = d[p];
        Vec3::new(h[0] / h[3], h[1] / h[3], h[2] / h[3])
    }

    pub fn derivs(&self, u: f64) -> Derivs {
        let (a, b) = self.domain();
        let uc = u.clamp(a, b);
        let p = self.degree;
        let mut out = if p < STACK_ORDER {
            let mut s = [0.0; 3 * STACK_ORDER + STACK_ORDER * STACK_ORDER + 4 * STACK_ORDER];
            self.derivs_with(uc, &mut s)
        } else {
            self.derivs_with(uc, &mut vec![0.0; 3 * (p + 1) + (p + 1) * (p + 1) + 4 * (p + 1)])
        };
        if u <= a {
            out.p = self.points[0];
        } else if u >= b {
            out.p = self.points[self.points.len() - 1];
        }
        out
    }

    fn derivs_with(&self, u: f64, scratch: &mut [f64]) -> Derivs {
        let p = self.degree;
        let o = p + 1;
        let k = self.span(u);
        let (ders, rest) = scratch.split_at_mut(3 * o);
        let (ndu, rest) = rest.split_at_mut(o * o);
        let (left, rest) = rest.split_at_mut(o);
        let (right, a) = rest.split_at_mut(o);
        basis_ders(&self.knots, p, k, u, ders, ndu, left, right, &mut a[..2 * o]);
        // Homogeneous curve A(u) = sum N w P, w(u) = sum N w and their two derivatives.
        let mut h = [[0.0; 4]; 3];
        for j in 0..o {
            let (pt, w) = (self.points[k - p + j], self.weights[k - p + j]);
            let hp = [pt.x * w, pt.y * w, pt.z * w, w];
            for (d, hd) in h.iter_mut().enumerate() {
                let n = ders[d * o + j];
                for c in 0..4 {
                    hd[c] += n * hp[c];
                }
            }
        }
        let v = |d: usize| Vec3::new(h[d][0], h[d][1], h[d][2]);
        let (w0, w1, w2) = (h[0][3], h[1][3], h[2][3]);
        let c0 = v(0) / w0;
        let c1 = (v(1) - c0 * w1) / w0;
        let c2 = (v(2) - c1 * (2.0 * w1) - c0 * w2) / w0;
        Derivs { p: c0, d1: c1, d2: c2 }
    }

    /// Arc length over the whole domain, span by span.
    pub fn length(&self) -> f64 {
        let (a, b) = self.domain();
        let scale = self.points.iter().map(|p| p.abs().max()).fold(1.0, f64::max);
        let mut total = 0.0;
        let mut lo = a;
        for &k in &self.knots[self.degree + 1..=self.points.len()] {
            if k > lo && k <= b {
                total += super::length::integrate(&mut |u| self.derivs(u).d1.norm(), lo, k, 1e-13 * scale);
                lo = k;
            }
        }
        total
    }
}

/// Basis functions N_{k-p+j,p}(u) and their first two derivatives, into `ders[d * (p + 1) + j]`.
#[allow(clippy::too_many_arguments)]
fn basis_ders(
    knots: &[f64],
    p: usize,
    k: usize,
    u: f64,
    ders: &mut [f64],
    ndu: &mut [f64],
    left: &mut [f64],
    right: &mut [f64],
    a: &mut [f64],
) {
    let o = p + 1;
    ndu[0] = 1.0;
    for j in 1..=p {
        left[j] = u - knots[k + 1 - j];
        right[j] = knots[k + j] - u;
        let mut saved = 0.0;
        for r in 0..j {
            ndu[j * o + r] = right[r + 1] + left[j - r];
            let temp = ndu[r * o + j - 1] / ndu[j * o + r];
            ndu[r * o + j] = saved + right[r + 1] * temp;
            saved = left[j - r] * temp;
        }
        ndu[j * o + j] = saved;
    }
    for j in 0..=p {
        ders[j] = ndu[j * o + p];
    }
    let nd = 2.min(p);
    for d in 1..=2 {
        for j in 0..=p {
            ders[d * o + j] = 0.0;
        }
    }
    for r in 0..=p {
        let (mut s1, mut s2) = (0usize, 1usize);
        a[0] = 1.0;
        for kk in 1..=nd {
            let mut d = 0.0;
            let rk = r as isize - kk as isize;
            let pk = p - kk;
            if r >= kk {
                a[s2 * o] = a[s1 * o] / ndu[(pk + 1) * o + rk as usize];
                d = a[s2 * o] * ndu[rk as usize * o + pk];
            }
            let j1 = if rk >= -1 { 1 } else { (-rk) as usize };
            let j2 = if r as isize - 1 <= pk as isize { kk - 1 } else { p - r };
            for j in j1..=j2 {
                let idx = (rk + j as isize) as usize;
                a[s2 * o + j] = (a[s1 * o + j] - a[s1 * o + j - 1]) / ndu[(pk + 1) * o + idx];
                d += a[s2 * o + j] * ndu[idx * o + pk];
            }
            if r <= pk {
                a[s2 * o + kk] = -a[s1 * o + kk - 1] / ndu[(pk + 1) * o + r];
                d += a[s2 * o + kk] * ndu[r * o + pk];
            }
            ders[kk * o + r] = d;
            std::mem::swap(&mut s1, &mut s2);
        }
    }
    let mut f = p as f64;
    for kk in 1..=nd {
        for j in 0..=p {
            ders[kk * o + j] *= f;
        }
        f *= (p - kk) as f64;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A quarter circle as a rational quadratic.
    fn quarter() -> Nurbs {
        let s = std::f64::consts::FRAC_1_SQRT_2;
        Nurbs {
            degree: 2,
            knots: vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0],
            points: vec![Vec3::new(1.0, 0.0, 0.0), Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0)],
            weights: vec![1.0, s, 1.0],
        }
    }

    /// A cubic with interior knots and weights, against finite differences and de Boor.
    fn wavy() -> Nurbs {
        Nurbs {
            degree: 3,
            knots: vec![0.0, 0.0, 0.0, 0.0, 0.3, 0.5, 1.0, 1.0, 1.0, 1.0],
            points: (0..6).map(|i| Vec3::new(i as f64, ((i * 7) % 5) as f64, 0.5 * i as f64)).collect(),
            weights: vec![1.0, 2.0, 0.5, 3.0, 1.0, 1.2],
        }
    }

    #[test]
    fn circle_is_exact() {
        let c = quarter();
        assert!(c.validate().is_ok());
        for i in 0..=20 {
            let u = i as f64 / 20.0;
            let d = c.derivs(u);
            assert!((d.p.norm() - 1.0).abs() < 1e-14);
            assert!((c.point(u) - d.p).norm() < 1e-14);
            let kappa = d.d1.cross(&d.d2).norm() / d.d1.norm().powi(3);
            assert!((kappa - 1.0).abs() < 1e-12, "kappa {kappa}");
        }
        assert!((c.length() - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    }

    #[test]
    fn derivatives_match_differences() {
        let c = wavy();
        let h = 1e-5;
        for &u in &[0.05, 0.3, 0.41, 0.5, 0.77, 0.99] {
            let d = c.derivs(u);
            assert!((c.point(u) - d.p).norm() < 1e-12);
            let fd1 = (c.point(u + h) - c.point(u - h)) / (2.0 * h);
            let fd2 = (c.derivs(u + h).d1 - c.derivs(u - h).d1) / (2.0 * h);
            assert!((fd1 - d.d1).norm() < 1e-6 * d.d1.norm().max(1.0), "u {u}");
            // At a knot the third derivative jumps: the central difference is only O(h) there.
            assert!((fd2 - d.d2).norm() < 1e-4 * d.d2.norm().max(1.0), "u {u}");
        }
        assert_eq!(c.point(0.0), c.points[0]);
        assert_eq!(c.point(1.0), c.points[5]);
    }

    #[test]
    fn rejects_bad_shapes() {
        let mut c = wavy();
        c.knots[0] = -1.0;
        assert!(c.validate().unwrap_err().contains("clamped"));
        let mut c = wavy();
        c.weights.pop();
        assert!(c.validate().is_err());
    }
}
