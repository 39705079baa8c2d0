//! The digital twin: the closed loop of one axis (PID on the position error, current
//! amplifier, motor, transmission, friction with stiction) and the sensor log. Knows nothing
//! of G-code.

pub mod axis;
pub mod log;

pub use axis::{AxisRun, DEFAULT_SUBSTEPS, Stepper, run, run_with, step, step_with};

/// Dynamics and controller of one axis, in the paper's units (mm, s, V, Nm; omega = xdot / rg).
#[derive(Clone, Copy, Debug, PartialEq)]
#[allow(non_snake_case)]
pub struct AxisModel {
    pub ka: f64,
    pub kt: f64,
    pub rg: f64,
    pub J: f64,
    pub B: f64,
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

/// Friction torque of an axis as a function of the motor speed.
pub trait Friction {
    /// T_f(omega) in Nm for omega != 0 (signed: opposes the motion).
    fn torque(&self, omega: f64) -> f64;
    /// Breakaway torque magnitude (Nm) for starting in direction `dir` (+1 or -1): a standing
    /// axis stays put while the drive torque toward `dir` is within it.
    fn breakaway(&self, dir: f64) -> f64;
    /// T_f on the branch of motion direction `dir` (+1 or -1), continued past omega = 0 to
    /// the other side. The integrator evaluates friction only on the branch of the current
    /// direction, so that RK4 stages near a velocity zero crossing do not see the jump of
    /// sign(omega); the crossing itself is located. The default holds the limit T_f(0 dir);
    /// a smooth continuation (as `Stribeck` has) is better.
    fn torque_branch(&self, omega: f64, dir: f64) -> f64 {
        if omega * dir > 0.0 { self.torque(omega) } else { self.torque(dir * f64::MIN_POSITIVE) }
    }
}

/// The Stribeck friction of the model machine (SPEC.md, eq. 23 of the paper).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stribeck {
    pub fc: f64,
    pub fs: f64,
    pub fv: f64,
    pub ws: f64,
}

impl Friction for Stribeck {
    fn torque(&self, omega: f64) -> f64 {
        if omega == 0.0 {
            return 0.0;
        }
        (self.fc + self.fs * (-(omega / self.ws).powi(2)).exp() + self.fv * omega.abs()) * omega.signum()
    }
    fn breakaway(&self, _dir: f64) -> f64 {
        self.fc + self.fs
    }
    fn torque_branch(&self, omega: f64, dir: f64) -> f64 {
        // eq. 23 with sign(omega) = dir and |omega| = dir omega: smooth through omega = 0.
        // For r > 50, fs exp(-r) < 2e-22 fs is below half an ulp of fc whenever fc >= 1e-5 fs,
        // so skipping the exp there changes no bit of the result, only the speed.
        let q = omega * (1.0 / self.ws);
        let r = q * q;
        let stribeck = if r > 50.0 && self.fc >= 1e-5 * self.fs { 0.0 } else { self.fs * (-r).exp() };
        dir * (self.fc + stribeck) + self.fv * omega
    }
}

/// No friction at all (`--friction none`, and the linear-loop tests).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct NoFriction;

impl Friction for NoFriction {
    fn torque(&self, _omega: f64) -> f64 {
        0.0
    }
    fn breakaway(&self, _dir: f64) -> f64 {
        0.0
    }
    fn torque_branch(&self, _omega: f64, _dir: f64) -> f64 {
        0.0
    }
}

/// State of one axis loop.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct AxisState {
    /// Position, mm.
    pub x: f64,
    /// Velocity, mm/s.
    pub v: f64,
    /// Integral of the position error e = X - x, mm s.
    pub ie: f64,
}

impl AxisState {
    /// At rest at `x` with no integral action.
    pub fn at_rest(x: f64) -> Self {
        AxisState { x, v: 0.0, ie: 0.0 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const PLANT: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };

    #[test]
    fn stribeck_branch_is_the_torque_on_its_side() {
        for omega in [1e-9, 0.5, 10.0, 999.0, 1000.0, 2500.0, 7071.0, 7072.0, 30000.0, 1e7] {
            for sign in [1.0, -1.0] {
                let w = sign * omega;
                let (a, b) = (PLANT.torque(w), PLANT.torque_branch(w, sign));
                assert!((a - b).abs() <= 1e-12 * a.abs(), "{w}: {a} vs {b}");
            }
        }
        // Through zero, smooth, from the limit value fc + fs.
        assert_eq!(PLANT.torque_branch(0.0, 1.0), 600.0);
        assert_eq!(PLANT.torque_branch(0.0, -1.0), -600.0);
        assert!((PLANT.torque_branch(-1.0, 1.0) - (600.0 - 0.05)).abs() < 1e-3);
        assert_eq!(PLANT.torque(0.0), 0.0);
        assert_eq!(PLANT.breakaway(1.0), 600.0);
    }

    #[test]
    fn default_branch_holds_the_limit() {
        struct Coulomb;
        impl Friction for Coulomb {
            fn torque(&self, omega: f64) -> f64 {
                300.0 * omega.signum()
            }
            fn breakaway(&self, _dir: f64) -> f64 {
                300.0
            }
        }
        assert_eq!(Coulomb.torque_branch(5.0, 1.0), 300.0);
        assert_eq!(Coulomb.torque_branch(-5.0, 1.0), 300.0);
        assert_eq!(Coulomb.torque_branch(5.0, -1.0), -300.0);
    }
}
