//! gcode-reshape: G-code post-processor that reshapes the kinematic trajectory so that a
//! PID-driven CNC axis with friction tracks the programmed path (Guo, Zhang, Gao).
//!
//! One pipeline, one direction:
//! text -syntax-> Program -interp-> Toolpath -plan-> Trajectory -reshape-> Trajectory -emit-> text.
//! The library does no I/O and reads no clock; the binary (src/main.rs, src/cli/) does.

pub mod diag;
pub mod emit;
pub mod geometry;
pub mod interp;
pub mod linuxcnc;
pub mod machine;
pub mod pipeline;
pub mod plan;
pub mod report;
pub mod reshape;
pub mod servo;
pub mod snn;
pub mod syntax;

/// Number of axes handled today: x, y, z (index 0, 1, 2).
pub const AXES: usize = 3;
/// Axis letters in index order, as G-code writes them. The one table of axis names: the
/// three-axis assumption lives here and in [`AXES`].
pub const AXIS_NAMES: [char; AXES] = ['X', 'Y', 'Z'];
/// Axis names in index order, as profiles, sensor logs and reports write them.
pub const AXIS_KEYS: [&str; AXES] = ["x", "y", "z"];

/// The index of the axis that profiles and logs call `name`.
pub fn axis_index(name: &str) -> Option<usize> {
    AXIS_KEYS.iter().position(|&k| k == name)
}
