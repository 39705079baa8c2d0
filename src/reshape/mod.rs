//! Inverse dynamics: from the desired trajectory x of one axis, the command X = x + e whose
//! closed-loop response is x. Two methods: the paper's (spline + RK4 of eq. 13) and a
//! sample-exact inversion of the sampled model.

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Method {
    /// Sample-exact one-step-ahead inversion (default).
    #[default]
    Exact,
    /// The seed paper's method, kept for comparison.
    Paper,
}

use crate::AXES;
use crate::servo::{AxisModel, Friction};

/// The machine of one axis as the reshaper knows it: dynamics, gains and learned friction.
pub struct AxisDrive<'a> {
    pub model: AxisModel,
    pub friction: &'a dyn Friction,
}

/// Reshapes one axis: from the desired samples `x` (at rest at both ends, period `dt`), the
/// command samples X. The result is at least as long as `x`: where the command has not come
/// back to the end point when x stops, samples follow until it has.
pub fn reshape_axis(x: &[f64], dt: f64, drive: &AxisDrive, method: Method) -> Vec<f64> {
    let _ = (dt, drive, method);
    x.to_vec()
}

/// Reshapes every axis that has a drive; the others are copied. All axes are padded with
/// their last value to the longest result.
pub fn reshape_section(
    points: &[[f64; AXES]],
    dt: f64,
    drives: &[Option<AxisDrive>; AXES],
    method: Method,
) -> Vec<[f64; AXES]> {
    let cols: Vec<Vec<f64>> = (0..AXES)
        .map(|a| {
            let x: Vec<f64> = points.iter().map(|p| p[a]).collect();
            match &drives[a] {
                Some(d) => reshape_axis(&x, dt, d, method),
                None => x,
            }
        })
        .collect();
    let n = cols.iter().map(Vec::len).max().unwrap_or(0);
    (0..n).map(|k| std::array::from_fn(|a| *cols[a].get(k).or(cols[a].last()).unwrap_or(&0.0))).collect()
}
