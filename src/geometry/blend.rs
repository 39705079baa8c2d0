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
