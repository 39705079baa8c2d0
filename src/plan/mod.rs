//! A start point and moves (a `Section`'s) -> `Trajectory`: a feedrate-limited, near
//! time-optimal motion sampled at the interpolation period, from rest at the start to rest at
//! the end. `plan` is the entry; `plan_section` takes the interpreter's section.

mod corner;
mod grid;
mod jerk;
mod path;
mod sample;
mod topp;

use crate::diag::Diagnostic;
use crate::geometry::{Curve, Vec3};
use crate::interp::{Feed, Move, Section};
use crate::{AXES, AXIS_NAMES};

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

/// Plans and samples one section: [`plan`] of its start and its moves (the rest of a
/// `Section` is for the emitter).
pub fn plan_section(section: &Section, limits: &Limits) -> Result<Trajectory, Diagnostic> {
    plan(section.start, &section.moves, limits)
}

/// Plans and samples `moves` from `start` (where the first one starts): each run of moves
/// under a feed rate by the time-optimal profile (from rest to rest, stopping at corners it
/// cannot pass), each run under inverse time with its programmed block durations. Fails (with
/// the block's span) on a move along an axis without limits or with non-finite coordinates.
pub fn plan(start: Vec3, moves: &[Move], limits: &Limits) -> Result<Trajectory, Diagnostic> {
    for m in moves {
        check_move(m, limits)?;
    }
    let mut traj = Trajectory {
        period_s: limits.period_s,
        points: vec![[start.x, start.y, start.z]],
        move_end_sample: Vec::with_capacity(moves.len()),
    };
    let mut first = 0;
    while first < moves.len() {
        let timed = is_timed(&moves[first]);
        let len = moves[first..].iter().take_while(|m| is_timed(m) == timed).count();
        // The run's moves (the loop goes on over all of them).
        let moves = &moves[first..first + len];
        let last = traj.points[traj.points.len() - 1];
        let start = Vec3::new(last[0], last[1], last[2]);
        let run = if timed {
            let path = grid::build(moves, limits, false, true);
            sample::sample_timed(&path, moves, limits.period_s, start)
        } else {
            let jerk = limits.jerk_max_mm_s3.iter().any(Option::is_some);
            // The jerk-limited planner copies each stretch of the grid; the grid is built in one
            // piece for it (a grid built in halves differs in its arc lengths' last bits).
            let path = grid::build(moves, limits, true, !jerk);
            let end = moves.last().map_or(start, |m| m.curve.end_point());
            if jerk {
                jerk::sample_limited(&path, limits, start, end).ok_or_else(|| {
                    Diagnostic::error(moves[0].span, "the planner could not keep `jerk_max_mm_s3` on this run of moves")
                        .with_hint("raise the jerk limit or lower the feed")
                })?
            } else {
                let prof = topp::profile(&path.nodes, &limits.acc_max_mm_s2);
                sample::sample_ramped(&path, prof, limits, start, end)
            }
        };
        let offset = traj.points.len() - 1;
        if offset == 0 && run.points.first() == traj.points.first() {
            // The first run starts at `start`: its samples are the trajectory's.
            traj.points = run.points;
        } else {
            traj.points.extend_from_slice(&run.points[1..]);
        }
        traj.move_end_sample.extend(run.move_end.iter().map(|k| k + offset));
        first += len;
    }
    Ok(traj)
}

fn is_timed(m: &Move) -> bool {
    matches!(m.feed, Feed::InverseTime { .. })
}

fn check_move(m: &Move, limits: &Limits) -> Result<(), Diagnostic> {
    let moved = m.curve.moved_axes();
    for a in 0..AXES {
        if moved[a] && !(limits.acc_max_mm_s2[a] > 0.0 && limits.vel_max_mm_s[a] > 0.0) {
            return Err(Diagnostic::error(
                m.span,
                format!("the move goes along {} but the machine has no limits for that axis", AXIS_NAMES[a]),
            ));
        }
    }
    let finite = match &m.curve {
        Curve::Line(l) => l.p0.iter().chain(l.p1.iter()).all(|x| x.is_finite()),
        Curve::Arc(c) => c
            .start
            .iter()
            .chain(c.end.iter())
            .chain(&c.center)
            .chain(&[c.r0, c.r1, c.theta0, c.sweep])
            .all(|x| x.is_finite()),
        Curve::Nurbs(n) => {
            if let Err(e) = n.validate() {
                return Err(Diagnostic::error(m.span, format!("the spline cannot be evaluated: {e}")));
            }
            n.points.iter().flat_map(|p| p.iter()).all(|x| x.is_finite())
        }
    };
    if !finite {
        return Err(Diagnostic::error(m.span, "the move has a point that is not a finite number"));
    }
    let ok = match m.feed {
        Feed::Rate { mm_s } => mm_s > 0.0 && mm_s.is_finite(),
        Feed::InverseTime { duration_s } => duration_s > 0.0 && duration_s.is_finite(),
        Feed::Rapid => true,
    };
    if !ok {
        return Err(Diagnostic::error(m.span, "the move has no positive feed"));
    }
    Ok(())
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::Line;

    /// The seed paper's limits (150 mm/s, 3000 mm/s^2 per axis, 1 ms), exact stops, no jerk.
    pub(crate) fn limits() -> Limits {
        Limits {
            period_s: 1e-3,
            feed_max_mm_s: 150.0,
            chord_error_mm: 0.001,
            corner_tolerance_mm: 0.0,
            vel_max_mm_s: [150.0; AXES],
            acc_max_mm_s2: [3000.0; AXES],
            jerk_max_mm_s3: [None; AXES],
        }
    }

    fn line(p0: [f64; 3], p1: [f64; 3], feed: Feed) -> Move {
        let (p0, p1) = (Vec3::from(p0), Vec3::from(p1));
        Move { curve: Curve::Line(Line { p0, p1 }), feed, line: 1, span: Default::default() }
    }

    fn planned(moves: Vec<Move>) -> Trajectory {
        plan(moves[0].curve.start_point(), &moves, &limits()).unwrap()
    }

    /// Checks the number of periods and the move ends of a plan.
    fn check(moves: Vec<Move>, periods: usize, move_ends: &[usize]) {
        let t = planned(moves);
        assert_eq!(t.points.len() - 1, periods, "periods");
        assert_eq!(t.move_end_sample, move_ends);
    }

    const R150: Feed = Feed::Rate { mm_s: 150.0 };

    #[test]
    fn a_long_line_is_a_trapezoid_ramped_unless_it_ends_the_run() {
        // L / F + F / A at the planner's margin on A: 0.6667 + 0.0503 s.
        let ideal = 100.0 / 150.0 + 150.0 / (3000.0 * path::ACC_MARGIN);
        // Alone, it ends the run: its stop is the section's, planned as it is.
        let t = planned(vec![line([0.0; 3], [100.0, 0.0, 0.0], R150)]);
        let time = (t.points.len() - 1) as f64 * 1e-3;
        assert!((time - ideal).abs() < 2e-3, "{time} vs {ideal}");
        assert_eq!(t.points.last().unwrap(), &[100.0, 0.0, 0.0]);
        // Followed by a corner that stops: averaged over the window, one period less longer.
        let t =
            planned(vec![line([0.0; 3], [100.0, 0.0, 0.0], R150), line([100.0, 0.0, 0.0], [100.0, 10.0, 0.0], R150)]);
        let k = t.move_end_sample[0];
        let time = k as f64 * 1e-3;
        let ramped = ideal + (sample::RAMP_PERIODS - 1) as f64 * 1e-3;
        assert!((time - ramped).abs() < 2e-3, "{time} vs {ramped}");
        assert_eq!(t.points[k], [100.0, 0.0, 0.0]);
        // Its acceleration never jumps: it ramps over the window, within the limit.
        let x = t.axis(0);
        let d2: Vec<f64> = x[..=k + 1].windows(3).map(|w| (w[2] - 2.0 * w[1] + w[0]) / 1e-6).collect();
        assert!(d2.iter().all(|a| a.abs() <= 3000.0), "acceleration beyond the limit");
        let step = d2.windows(2).map(|w| (w[1] - w[0]).abs()).fold(0.0, f64::max);
        assert!(step <= 2.0 * 3000.0 / sample::RAMP_PERIODS as f64 * 1.01, "the acceleration steps by {step}");
    }

    #[test]
    fn each_stop_inside_a_run_falls_on_a_sample() {
        // Two lines at a right angle stop at the corner (corner_tolerance 0).
        let t = planned(vec![line([0.0; 3], [10.0, 0.0, 0.0], R150), line([10.0, 0.0, 0.0], [10.0, 10.0, 0.0], R150)]);
        let k = t.move_end_sample[0];
        assert_eq!(t.points[k], [10.0, 0.0, 0.0]);
        assert!(t.points[k - 1][0] < 10.0 && t.points[k + 1][1] > 0.0);
    }

    #[test]
    fn timed_blocks_that_are_not_whole_periods_are_stretched_evenly() {
        let g93 = Feed::InverseTime { duration_s: 1.5e-3 };
        check(vec![line([0.0; 3], [0.1, 0.0, 0.0], g93), line([0.1, 0.0, 0.0], [0.2, 0.0, 0.0], g93)], 3, &[2, 3]);
    }

    #[test]
    fn runs_of_both_kinds_follow_each_other() {
        let g93 = Feed::InverseTime { duration_s: 2e-3 };
        let t = planned(vec![line([0.0; 3], [1.0, 0.0, 0.0], R150), line([1.0, 0.0, 0.0], [1.0, 0.2, 0.0], g93)]);
        let n = t.points.len();
        assert_eq!(t.move_end_sample, vec![n - 3, n - 1]);
        assert_eq!(t.points[n - 3], [1.0, 0.0, 0.0]);
        assert_eq!(t.points[n - 2], [1.0, 0.1, 0.0]);
    }

    #[test]
    fn moves_of_a_few_nanometres_still_end_at_their_end_point() {
        let (a, b) = ([1e-9, 0.0, 0.0], [2e-9, 0.0, 0.0]);
        let t = planned(vec![line([0.0; 3], a, R150), line(a, b, R150)]);
        assert_eq!(t.points.first().unwrap(), &[0.0; 3]);
        assert_eq!(t.points.last().unwrap(), &b);
    }

    #[test]
    fn a_move_that_goes_nowhere_ends_where_the_one_before_ends() {
        let p = [1.0, 0.0, 0.0];
        let t = planned(vec![line([0.0; 3], p, R150), line(p, p, R150), line(p, [1.0, 1.0, 0.0], R150)]);
        assert_eq!(t.move_end_sample[0], t.move_end_sample[1]);
        assert_eq!(t.points[t.move_end_sample[0]], p);
    }

    #[test]
    fn a_section_without_motion_is_one_sample() {
        check(vec![line([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], R150)], 0, &[0]);
    }
}
