//! The corner blend: a quintic Bezier whose first three and last three control points lie on
//! the incoming and outgoing lines, so it joins both with the same tangent and zero curvature
//! (curvature-continuous), symmetric about the corner's bisector. The control points are
//! spaced evenly (at 5h, 3h and h from the corner on each line), so that for the small turns of
//! dense CAM chains the parameter is nearly proportional to arc length.

use super::{Derivs, Vec3};

#[derive(Clone, Debug, PartialEq)]
pub struct Blend {
    pub b: [Vec3; 6],
}

/// The blend's nearest approach to the corner is its midpoint: C + 30 h (t2 - t1) / 32.
const MID_FACTOR: f64 = 30.0 / 32.0;
/// The blend leaves each line this many times `h` from the corner.
pub const REACH: f64 = 5.0;

impl Blend {
    /// The blend of the corner `c` between unit directions `t1` (in) and `t2` (out), leaving the
    /// lines `REACH * h` before and after the corner.
    pub fn new(c: Vec3, t1: Vec3, t2: Vec3, h: f64) -> Blend {
        Blend {
            b: [c - t1 * (5.0 * h), c - t1 * (3.0 * h), c - t1 * h, c + t2 * h, c + t2 * (3.0 * h), c + t2 * (5.0 * h)],
        }
    }

    /// The quintic that leaves `p0` with unit tangent `t0` and curvature vector `k0` (d2x/ds2)
    /// and arrives at `p1` with `t1` and `k1`: position, tangent and curvature continuous at
    /// both ends (the blend of a corner between curves). `scale` is the length of its
    /// parameter derivative at the ends; the line-line blend is this one with zero curvature
    /// and a scale of twice the distance of its ends from the corner.
    pub fn hermite(p0: Vec3, t0: Vec3, k0: Vec3, p1: Vec3, t1: Vec3, k1: Vec3, scale: f64) -> Blend {
        let (v0, v1) = (t0 * scale, t1 * scale);
        let (a0, a1) = (k0 * (scale * scale), k1 * (scale * scale));
        Blend { b: [p0, p0 + v0 / 5.0, p0 + v0 * 0.4 + a0 / 20.0, p1 - v1 * 0.4 + a1 / 20.0, p1 - v1 / 5.0, p1] }
    }

    /// The distance from `c` to the nearest point of the blend (its cut of a corner at `c`),
    /// and the smallest speed |dB/du| along it relative to `scale` (near zero: a cusp).
    pub fn nearest_and_min_speed(&self, c: Vec3, scale: f64) -> (f64, f64) {
        const N: usize = 128;
        let (mut best, mut at, mut speed) = (f64::INFINITY, 0.0, f64::INFINITY);
        for i in 0..=N {
            let u = i as f64 / N as f64;
            let d = self.derivs(u);
            speed = speed.min(d.d1.norm() / scale);
            let r = (d.p - c).norm();
            if r < best {
                (best, at) = (r, u);
            }
        }
        // Golden-section search on the bracket around the best sample.
        let g = 0.5 * (5f64.sqrt() - 1.0);
        let (mut a, mut b) = ((at - 1.0 / N as f64).max(0.0), (at + 1.0 / N as f64).min(1.0));
        for _ in 0..60 {
            let (x1, x2) = (b - g * (b - a), a + g * (b - a));
            if (self.point(x1) - c).norm() < (self.point(x2) - c).norm() {
                b = x2;
            } else {
                a = x1;
            }
        }
        (best.min((self.point(0.5 * (a + b)) - c).norm()), speed)
    }

    /// The largest `h` whose blend stays within `tol` of the corner.
    pub fn a_for_tolerance(t1: Vec3, t2: Vec3, tol: f64) -> f64 {
        let gap = (t2 - t1).norm();
        if gap <= 0.0 { f64::INFINITY } else { tol / (MID_FACTOR * gap) }
    }

    /// Distance of the blend's midpoint from the corner.
    pub fn deviation(&self) -> f64 {
        let mid = self.point(0.5);
        let corner = corner_of(&self.b);
        (mid - corner).norm()
    }

    pub fn point(&self, u: f64) -> Vec3 {
        if u <= 0.0 {
            return self.b[0];
        }
        if u >= 1.0 {
            return self.b[5];
        }
        bernstein(&self.b, u)
    }

    pub fn derivs(&self, u: f64) -> Derivs {
        let b = &self.b;
        let d1: [Vec3; 5] = std::array::from_fn(|i| (b[i + 1] - b[i]) * 5.0);
        let d2: [Vec3; 4] = std::array::from_fn(|i| (b[i + 2] - b[i + 1] * 2.0 + b[i]) * 20.0);
        Derivs { p: self.point(u), d1: bernstein(&d1, u), d2: bernstein(&d2, u) }
    }

    pub fn length(&self) -> f64 {
        let scale = self.b.iter().map(|p| p.abs().max()).fold(1.0, f64::max);
        super::length::integrate(&mut |u| self.derivs(u).d1.norm(), 0.0, 1.0, 1e-14 * scale)
    }
}

/// The corner point: where the control polygon's two lines meet (b2 + h t1).
fn corner_of(b: &[Vec3; 6]) -> Vec3 {
    b[2] + (b[2] - b[1]) * 0.5
}

/// Bernstein form by de Casteljau.
fn bernstein<const N: usize>(pts: &[Vec3; N], u: f64) -> Vec3 {
    let mut q = *pts;
    for r in 1..N {
        for i in 0..N - r {
            q[i] = q[i] * (1.0 - u) + q[i + 1] * u;
        }
    }
    q[0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_line_blend_is_the_hermite_blend_without_curvature() {
        let c = Vec3::new(1.0, 2.0, 0.0);
        let (t1, t2) = (Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.6, 0.8, 0.0));
        let bl = Blend::new(c, t1, t2, 0.1);
        let z = Vec3::zeros();
        let he = Blend::hermite(bl.b[0], t1, z, bl.b[5], t2, z, 1.0);
        for (p, q) in bl.b.iter().zip(&he.b) {
            assert!((p - q).norm() < 1e-15, "{p:?} {q:?}");
        }
        let (cut, speed) = bl.nearest_and_min_speed(c, 1.0);
        assert!((cut - bl.deviation()).abs() < 1e-12 && speed > 0.5);
    }

    #[test]
    fn the_hermite_blend_matches_curvature_at_both_ends() {
        let (p0, t0, k0) = (Vec3::new(0.0, 0.0, 0.0), Vec3::new(1.0, 0.0, 0.0), Vec3::new(0.0, 0.5, 0.0));
        let (p1, t1, k1) = (Vec3::new(1.0, 1.0, 0.0), Vec3::new(0.0, 1.0, 0.0), Vec3::new(-2.0, 0.0, 0.0));
        let bl = Blend::hermite(p0, t0, k0, p1, t1, k1, 1.3);
        for (u, p, t, k) in [(0.0, p0, t0, k0), (1.0, p1, t1, k1)] {
            let d = bl.derivs(u);
            let (tan, curv) = d.arc_length_derivs();
            assert!((d.p - p).norm() < 1e-15);
            assert!((tan - t).norm() < 1e-14, "{tan:?}");
            assert!((curv - k).norm() < 1e-12, "{curv:?} vs {k:?}");
        }
    }

    #[test]
    fn stays_within_tolerance_and_joins_smoothly() {
        let c = Vec3::new(1.0, 2.0, 0.0);
        let t1 = Vec3::new(1.0, 0.0, 0.0);
        let t2 = Vec3::new(0.6, 0.8, 0.0);
        let a = Blend::a_for_tolerance(t1, t2, 0.01);
        let bl = Blend::new(c, t1, t2, a);
        assert!((bl.deviation() - 0.01).abs() < 1e-12);
        for i in 0..=100 {
            assert!((bl.point(i as f64 / 100.0) - c).norm() >= 0.01 - 1e-12);
        }
        for (u, t) in [(0.0, t1), (1.0, t2)] {
            let d = bl.derivs(u);
            assert!(d.d1.normalize().dot(&t) > 1.0 - 1e-14);
            assert!(d.d1.cross(&d.d2).norm() < 1e-12, "curvature at the ends is zero");
        }
    }
}
