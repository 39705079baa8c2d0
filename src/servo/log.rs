//! The sensor log (SPEC.md): `t` then `A_cmd`, `A_pos`, `A_u` per logged axis, one row per
//! interpolation period. Parsing and writing are text in, text out.

/// One logged axis.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedAxis {
    /// Lower-case axis name as in the profile: "x", "y", "z".
    pub name: String,
    pub cmd: Vec<f64>,
    pub pos: Vec<f64>,
    pub u: Vec<f64>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorLog {
    pub period_s: f64,
    /// Time of the first row, s.
    pub t0: f64,
    pub axes: Vec<LoggedAxis>,
}
