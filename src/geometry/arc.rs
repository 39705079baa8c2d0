//! Circular arc and helix, parameter u in [0, 1]: angle, radius and the axial coordinate all
//! go linearly in u, and the ends are the programmed points bit for bit.

use super::{Arc, Derivs, Vec3};

impl Arc {
    fn axial(&self) -> (f64, f64) {
        let w = self.plane.axes().2;
        (self.start[w], self.end[w] - self.start[w])
    }

    pub fn point(&self, u: f64) -> Vec3 {
        if u <= 0.0 {
            return self.start;
        }
        if u >= 1.0 {
            return self.end;
        }
        self.derivs(u).p
    }

    pub fn derivs(&self, u: f64) -> Derivs {
        let (iu, iv, iw) = self.plane.axes();
        let (w0, dw) = self.axial();
        let dr = self.r1 - self.r0;
        let (r, th) = (self.r0 + u * dr, self.theta0 + u * self.sweep);
        let (sn, cs) = th.sin_cos();
        let k = self.sweep;
        let mut p = Vec3::zeros();
        let mut d1 = Vec3::zeros();
        let mut d2 = Vec3::zeros();
        p[iu] = self.center[0] + r * cs;
        p[iv] = self.center[1] + r * sn;
        p[iw] = w0 + u * dw;
        d1[iu] = dr * cs - r * k * sn;
        d1[iv] = dr * sn + r * k * cs;
        d1[iw] = dw;
        d2[iu] = -2.0 * dr * k * sn - r * k * k * cs;
        d2[iv] = 2.0 * dr * k * cs - r * k * k * sn;
        if u <= 0.0 {
            p = self.start;
        } else if u >= 1.0 {
            p = self.end;
        }
        Derivs { p, d1, d2 }
    }

    pub fn length(&self) -> f64 {
        let (_, dw) = self.axial();
        if self.r0 == self.r1 {
            return (self.r0 * self.sweep).hypot(dw);
        }
        let tol = 1e-12 * (self.r0.abs() + self.r1.abs() + dw.abs()).max(1e-3);
        super::length::integrate(&mut |u| self.derivs(u).d1.norm(), 0.0, 1.0, tol)
    }
}
