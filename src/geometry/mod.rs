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
