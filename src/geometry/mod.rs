//! Curves of the toolpath: line, circular arc and helix, rational NURBS (Bezier splines are
//! NURBS with a single span). Position, derivatives, curvature and arc length.

use nalgebra::Vector3;

pub type Vec3 = Vector3<f64>;

#[derive(Clone, Debug, PartialEq)]
pub enum Curve {
    Line(Line),
    Arc(Arc),
    Nurbs(Nurbs),
}

#[derive(Clone, Debug, PartialEq)]
pub struct Line {
    pub p0: Vec3,
    pub p1: Vec3,
}

/// The plane of an arc (G17, G18, G19) as axis indices (u, v, w): the arc turns in (u, v),
/// counterclockwise seen from +w, and moves linearly along w (helix).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Plane {
    /// G17: u = X, v = Y, w = Z
    XY,
    /// G18: u = Z, v = X, w = Y
    ZX,
    /// G19: u = Y, v = Z, w = X
    YZ,
}

impl Plane {
    pub fn axes(self) -> (usize, usize, usize) {
        match self {
            Plane::XY => (0, 1, 2),
            Plane::ZX => (2, 0, 1),
            Plane::YZ => (1, 2, 0),
        }
    }
}

/// A circular arc or helix. The radius goes linearly (in angle) from `r0` at the start to `r1`
/// at the end, so that an end point off the circle within the interpreter's tolerance is still
/// reached exactly (as LinuxCNC's spiral arcs do); for a true circle `r0 == r1`.
#[derive(Clone, Debug, PartialEq)]
pub struct Arc {
    pub plane: Plane,
    /// Centre in (u, v) of the plane.
    pub center: [f64; 2],
    pub r0: f64,
    pub r1: f64,
    /// Start angle in the plane, rad.
    pub theta0: f64,
    /// Signed sweep, rad: > 0 counterclockwise seen from +w (G3), < 0 clockwise (G2); full turns included.
    pub sweep: f64,
    /// The exact programmed start and end points (the curve's ends are these, bit for bit).
    pub start: Vec3,
    pub end: Vec3,
}

/// A rational NURBS curve with a clamped knot vector (`knots.len() == points.len() + degree + 1`).
#[derive(Clone, Debug, PartialEq)]
pub struct Nurbs {
    pub degree: usize,
    pub knots: Vec<f64>,
    pub points: Vec<Vec3>,
    pub weights: Vec<f64>,
}

mod arc;
pub mod blend;
pub mod length;
mod line;
mod nurbs;

use crate::AXES;

/// Position and its first two derivatives with respect to the curve's parameter.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Derivs {
    pub p: Vec3,
    pub d1: Vec3,
    pub d2: Vec3,
}

impl Derivs {
    /// Curvature |C' x C''| / |C'|^3 (0 where the parameter speed vanishes).
    pub fn curvature(&self) -> f64 {
        let s = self.d1.norm();
        if s == 0.0 { 0.0 } else { self.d1.cross(&self.d2).norm() / (s * s * s) }
    }

    /// Unit tangent and the second derivative with respect to arc length, d2x/ds2
    /// (the curvature vector), from the parametric derivatives.
    pub fn arc_length_derivs(&self) -> (Vec3, Vec3) {
        let s2 = self.d1.norm_squared();
        if s2 == 0.0 {
            return (Vec3::zeros(), Vec3::zeros());
        }
        let t = self.d1 / s2.sqrt();
        let n = (self.d2 - t * t.dot(&self.d2)) / s2;
        (t, n)
    }
}

impl Curve {
    /// The parameter range: [0, 1] for lines and arcs, the knot range for a NURBS.
    pub fn domain(&self) -> (f64, f64) {
        match self {
            Curve::Nurbs(n) => n.domain(),
            _ => (0.0, 1.0),
        }
    }

    pub fn point(&self, u: f64) -> Vec3 {
        match self {
            Curve::Line(c) => c.point(u),
            Curve::Arc(c) => c.point(u),
            Curve::Nurbs(c) => c.point(u),
        }
    }

    pub fn derivs(&self, u: f64) -> Derivs {
        match self {
            Curve::Line(c) => c.derivs(u),
            Curve::Arc(c) => c.derivs(u),
            Curve::Nurbs(c) => c.derivs(u),
        }
    }

    pub fn curvature(&self, u: f64) -> f64 {
        self.derivs(u).curvature()
    }

    /// The exact first point (bit for bit what the program gave).
    pub fn start_point(&self) -> Vec3 {
        match self {
            Curve::Line(c) => c.p0,
            Curve::Arc(c) => c.start,
            Curve::Nurbs(c) => c.points[0],
        }
    }

    /// The exact last point.
    pub fn end_point(&self) -> Vec3 {
        match self {
            Curve::Line(c) => c.p1,
            Curve::Arc(c) => c.end,
            Curve::Nurbs(c) => c.points[c.points.len() - 1],
        }
    }

    /// Total arc length, mm.
    pub fn length(&self) -> f64 {
        match self {
            Curve::Line(c) => c.length(),
            Curve::Arc(c) => c.length(),
            Curve::Nurbs(c) => c.length(),
        }
    }

    /// Arc length from parameter `u0` to `u1` (u0 <= u1) by adaptive Gauss-Legendre.
    pub fn length_between(&self, u0: f64, u1: f64, tol: f64) -> f64 {
        match self {
            Curve::Line(c) => c.length() * (u1 - u0),
            _ => length::integrate(&mut |u| self.derivs(u).d1.norm(), u0, u1, tol),
        }
    }

    /// True when the whole curve lies within `tol` of its start (a move that goes nowhere).
    pub fn is_point(&self, tol: f64) -> bool {
        let a = self.start_point();
        match self {
            Curve::Line(c) => c.length() <= tol,
            Curve::Arc(c) => c.r0.abs().max(c.r1.abs()) * c.sweep.abs() <= tol && (c.end - a).norm() <= tol,
            Curve::Nurbs(c) => c.points.iter().all(|p| (p - a).norm() <= tol),
        }
    }

    /// Axes whose coordinate changes somewhere along the curve.
    pub fn moved_axes(&self) -> [bool; AXES] {
        let (a, b) = (self.start_point(), self.end_point());
        let mut moved: [bool; AXES] = std::array::from_fn(|i| a[i] != b[i]);
        match self {
            Curve::Line(_) => {}
            Curve::Arc(c) => {
                let (u, v, _) = c.plane.axes();
                if c.sweep != 0.0 {
                    moved[u] = true;
                    moved[v] = true;
                }
            }
            Curve::Nurbs(c) => {
                for p in &c.points {
                    for i in 0..AXES {
                        moved[i] |= p[i] != a[i];
                    }
                }
            }
        }
        moved
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    fn helix() -> Curve {
        Curve::Arc(Arc {
            plane: Plane::XY,
            center: [0.0, 0.0],
            r0: 2.0,
            r1: 2.0,
            theta0: 0.0,
            sweep: 2.5 * PI,
            start: Vec3::new(2.0, 0.0, 0.0),
            end: Vec3::new(0.0, 2.0, 1.0),
        })
    }

    #[test]
    fn helix_geometry() {
        let c = helix();
        assert_eq!(c.point(0.0), Vec3::new(2.0, 0.0, 0.0));
        assert_eq!(c.point(1.0), Vec3::new(0.0, 2.0, 1.0));
        let len = (2.0 * 2.5 * PI).hypot(1.0);
        assert!((c.length() - len).abs() < 1e-12);
        // Helix curvature r / (r^2 + c^2) with pitch c = dz/dtheta.
        let pitch = 1.0 / (2.5 * PI);
        let kappa = 2.0 / (4.0 + pitch * pitch);
        assert!((c.curvature(0.37) - kappa).abs() < 1e-12);
        assert_eq!(c.moved_axes(), [true, true, true]);
    }

    #[test]
    fn spiral_arc_reaches_its_end() {
        let c = Curve::Arc(Arc {
            plane: Plane::ZX,
            center: [0.0, 0.0],
            r0: 1.0,
            r1: 1.5,
            theta0: 0.0,
            sweep: -PI / 2.0,
            start: Vec3::new(0.0, 0.0, 1.0),
            end: Vec3::new(-1.5, 0.0, 0.0),
        });
        let near_end = c.point(1.0 - 1e-12);
        assert!((near_end - c.end_point()).norm() < 1e-9);
        let numeric = c.length_between(0.0, 1.0, 1e-13);
        assert!((numeric - c.length()).abs() < 1e-12);
        let d = c.derivs(0.5);
        let h = 1e-6;
        let fd = (c.point(0.5 + h) - c.point(0.5 - h)) / (2.0 * h);
        assert!((fd - d.d1).norm() < 1e-7);
    }

    #[test]
    fn arc_length_derivatives() {
        let d = helix().derivs(0.2);
        let (t, n) = d.arc_length_derivs();
        assert!((t.norm() - 1.0).abs() < 1e-14);
        assert!(t.dot(&n).abs() < 1e-12);
        assert!((n.norm() - d.curvature()).abs() < 1e-12);
    }
}
