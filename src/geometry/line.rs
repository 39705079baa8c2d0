//! The straight line, parameter u in [0, 1].

use super::{Derivs, Line, Vec3};

impl Line {
    pub fn point(&self, u: f64) -> Vec3 {
        if u >= 1.0 {
            return self.p1;
        }
        if u <= 0.0 {
            return self.p0;
        }
        self.p0 + (self.p1 - self.p0) * u
    }

    pub fn derivs(&self, u: f64) -> Derivs {
        Derivs { p: self.point(u), d1: self.p1 - self.p0, d2: Vec3::zeros() }
    }

    pub fn length(&self) -> f64 {
        (self.p1 - self.p0).norm()
    }
}
