//! `Section` -> `Trajectory`: a feedrate-limited, near time-optimal motion sampled at the
//! interpolation period, from rest at the section's start to rest at its end.

use crate::AXES;
use crate::diag::Diagnostic;
use crate::interp::Section;

/// Everything the planner honours, in mm and s.
#[derive(Clone, Debug, PartialEq)]
pub struct Limits {
    pub period_s: f64,
    pub feed_max_mm_s: f64,
    pub chord_error_mm: f64,
    pub corner_tolerance_mm: f64,
    pub vel_max_mm_s: [f64; AXES],
    pub acc_max_mm_s2: [f64; AXES],
    pub jerk_max_mm_s3: [Option<f64>; AXES],
}

/// Positions of every axis at t = k * period_s, k = 0..points.len().
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Trajectory {
    pub period_s: f64,
    /// Sample 0 is the section's start, the last sample its end; both at rest.
    pub points: Vec<[f64; AXES]>,
    /// For each move of the section, the index of the first sample at or after the instant the
    /// move ends (for inline passthrough blocks and to name the block a sample belongs to).
    pub move_end_sample: Vec<usize>,
}

impl Trajectory {
    /// Axes whose position changes anywhere in the trajectory.
    pub fn moved_axes(&self) -> [bool; AXES] {
        let mut moved = [false; AXES];
        if let Some(first) = self.points.first() {
            for p in &self.points {
                for a in 0..AXES {
                    moved[a] |= p[a] != first[a];
                }
            }
        }
        moved
    }

    /// The samples of one axis.
    pub fn axis(&self, a: usize) -> Vec<f64> {
        self.points.iter().map(|p| p[a]).collect()
    }

    /// Index of the move that sample `k` belongs to.
    pub fn move_of_sample(&self, k: usize) -> usize {
        self.move_end_sample.partition_point(|&e| e < k).min(self.move_end_sample.len().saturating_sub(1))
    }
}

/// Plans and samples one section.
pub fn plan_section(section: &Section, limits: &Limits) -> Result<Trajectory, Diagnostic> {
    let _ = (section, limits);
    Err(Diagnostic::error(crate::diag::Span::default(), "planner not built yet"))
}
