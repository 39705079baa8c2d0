//! The digital twin: the closed loop of one axis (PID on the position error, current
//! amplifier, motor, transmission, friction with stiction) and the sensor log. Knows nothing
//! of G-code.

pub mod log;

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
