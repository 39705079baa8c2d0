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

    /// The arc as `n` arcs about the same centre, each 1/n of its sweep, of its change of
    /// radius and of its axial travel: the same curve (a spiral's pieces are pieces of it).
    pub fn split(&self, n: usize) -> Vec<Arc> {
        let n = n.max(1);
        let dr = self.r1 - self.r0;
        (0..n)
            .map(|k| {
                let (u0, u1) = (k as f64 / n as f64, (k + 1) as f64 / n as f64);
                Arc {
                    r0: self.r0 + u0 * dr,
                    r1: if k + 1 == n { self.r1 } else { self.r0 + u1 * dr },
                    theta0: self.theta0 + u0 * self.sweep,
                    sweep: self.sweep / n as f64,
                    start: self.point(u0),
                    end: self.point(u1),
                    ..*self
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Plane;

    #[test]
    fn a_split_spiral_is_the_same_curve() {
        let a = Arc {
            plane: Plane::XY,
            center: [1.0, 0.0],
            r0: 1.0,
            r1: 1.3,
            theta0: std::f64::consts::PI,
            sweep: -3.0,
            start: Vec3::new(0.0, 0.0, 0.0),
            end: Vec3::new(
                1.0 + 1.3 * (std::f64::consts::PI - 3.0).cos(),
                1.3 * (std::f64::consts::PI - 3.0).sin(),
                2.0,
            ),
        };
        let pieces = a.split(3);
        assert_eq!((pieces[0].start, pieces[2].end), (a.start, a.end));
        for (k, p) in pieces.iter().enumerate() {
            for j in 0..=4 {
                let u = j as f64 / 4.0;
                let whole = a.point((k as f64 + u) / 3.0);
                assert!((p.point(u) - whole).norm() < 1e-12, "piece {k} at {u}");
            }
        }
    }
}
