//! The whole timeline (SPEC.md "The whole timeline"): the state each axis's model stands in
//! between sections, carried through dwells, the controller's own rapids and the blocks that
//! leave the machine's state unknown, so that each section is reshaped from the state that
//! everything before it left.
//!
//! `post` carries it with the reshaper's own dynamics and friction (the profile's model and
//! trained SNN, never `plant`). `simulate` runs the plant through the same timeline in one
//! continuous run, with the same plan of the controller's rapids (`rapid_samples`).

use crate::AXES;
use crate::geometry::{Curve, Line, Vec3};
use crate::interp::{Event, Feed, Item, Move, Toolpath};
use crate::machine::Profile;
use crate::plan::{self, Limits};
use crate::reshape::AxisDrive;
use crate::servo::{self, AxisState};

/// The longest settling dwell written after a controller rapid, s.
pub const SETTLE_MAX_S: f64 = 2.0;
/// An axis is settled once it stands within this of the rapid's end, mm (0.1 um)...
const SETTLED_MM: f64 = 1e-4;
/// Periods after which an axis that stands off the end counts as stuck there.
const STUCK_PERIODS: usize = 20;
/// ... for this many periods.
const SETTLED_PERIODS: usize = 5;
/// A section may start where the state says the axis stands within this, mm: farther, the
/// state is not the one the section continues (a move the post does not follow).
const SAME_PLACE_MM: f64 = 0.01;

/// Where the model stands between sections.
#[derive(Clone, Debug)]
pub struct Timeline {
    /// Each axis's state; `None` where it is not known (the next section starts from rest).
    pub state: [Option<AxisState>; AXES],
    /// The command each axis holds (the last sample written).
    pub command: [f64; AXES],
}

impl Default for Timeline {
    fn default() -> Self {
        Timeline { state: [None; AXES], command: [0.0; AXES] }
    }
}

/// Whether a twin that runs the whole program in one frame must name its position anew at a
/// rapid: the rapid's start is not where the twin's command stands after an offset change (the
/// machine did not move). A rapid the post may not start from while the state is carried (no
/// pause, tool change, G28/G30 or G53 move since the last section) is such a change; after those
/// the start differs because the machine moved as the post did not follow, and the twin runs
/// the controller's rapid from where it stands.
#[derive(Clone, Copy, Debug, Default)]
pub struct Frame {
    carried: bool,
}

impl Frame {
    /// At an event between sections: where the program names the twin's position from now
    /// on, if it names it anew.
    pub fn event(&mut self, event: &Event) -> Option<[f64; AXES]> {
        match *event {
            Event::Unknown => {
                self.carried = false;
                None
            }
            Event::Rapid { from, known, .. } => {
                let renamed = (!known && self.carried).then(|| from.into());
                self.carried |= known;
                renamed
            }
            Event::Dwell { .. } => None,
        }
    }

    /// After a section.
    pub fn section(&mut self) {
        self.carried = true;
    }
}

/// One axis's model standing at the command `command`, the same machine point named `at`
/// (an offset change): position and command move with it, the velocity and integral stay.
pub fn name_anew(s: &mut AxisState, command: &mut f64, at: f64) {
    s.x += at - *command;
    *command = at;
}

/// The planned samples of the controller's G0 from `from` to `to`: a straight line rest to
/// rest at the axes' limits (SPEC.md), the same plan as a dense rapid's.
pub fn rapid_samples(from: Vec3, to: Vec3, limits: &Limits) -> Result<Vec<[f64; AXES]>, crate::diag::Diagnostic> {
    let mv = Move {
        curve: Curve::Line(Line { p0: from, p1: to }),
        feed: Feed::Rapid,
        line: 0,
        span: crate::diag::Span::default(),
    };
    plan::plan(from, &[mv], limits).map(|t| t.points)
}

impl Timeline {
    /// The states a section starting at `start` is reshaped from: the known ones where the
    /// axis stands there, rest at `start` elsewhere.
    pub fn start_of(&self, start: [f64; AXES]) -> [AxisState; AXES] {
        std::array::from_fn(|a| match self.state[a] {
            Some(s)
                if (s.x - start[a]).abs() <= SAME_PLACE_MM && (self.command[a] - start[a]).abs() <= SAME_PLACE_MM =>
            {
                s
            }
            _ => AxisState::at_rest(start[a]),
        })
    }

    /// After a section whose command ends at `end` with the model in `state`.
    pub fn after_section(&mut self, end: [f64; AXES], state: [AxisState; AXES]) {
        self.command = end;
        self.state = state.map(Some);
    }

    /// After an event between sections. A controller rapid is run through the model and then
    /// held until every axis stands: the periods of that settling dwell are returned (the post
    /// writes them as a G4).
    pub fn event(&mut self, event: &Event, twins: &[Option<AxisDrive>; AXES], limits: &Limits) -> Option<usize> {
        match *event {
            Event::Unknown => {
                *self = Timeline::default();
                None
            }
            Event::Dwell { s } => {
                let periods = (s / limits.period_s).round() as usize;
                for ((state, twin), &x_cmd) in self.state.iter_mut().zip(twins).zip(&self.command) {
                    *state = state.map(|st| stand(twin.as_ref(), st, x_cmd, periods, limits.period_s));
                }
                None
            }
            Event::Rapid { from, to, known } => {
                // A rapid whose start the post may not assume (it stays the controller's) still
                // follows the state carried here where there is one: after an offset change
                // the machine stands where it stood, its position named anew, and the rapid
                // runs as the program's offsets say (SPEC.md: the state is given up only at
                // the program's start, pauses and tool changes). With nothing carried (the
                // first positioning move, after a pause) nothing is predicted: a stop, then
                // rest at its end.
                let carried = self.state.iter().any(Option::is_some);
                let points = match rapid_samples(from, to, limits) {
                    Ok(points) if known || carried => points,
                    _ => {
                        *self = Timeline::default();
                        return Some(0);
                    }
                };
                if !known {
                    self.rename(from.into());
                }
                Some(self.run_rapid(&points, twins, limits.period_s))
            }
        }
    }

    /// The same machine point named `at` (an offset change between): the command and the
    /// states move with it, the drives' velocity and integral stay.
    fn rename(&mut self, at: [f64; AXES]) {
        for ((state, command), at) in self.state.iter_mut().zip(&mut self.command).zip(at) {
            match state {
                Some(s) => name_anew(s, command, at),
                None => *command = at,
            }
        }
    }

    /// Runs the model through a rapid's samples from the known states (rest at its start
    /// elsewhere), then holds the end until each axis has stood still for a few periods:
    /// the settling periods.
    fn run_rapid(&mut self, points: &[[f64; AXES]], twins: &[Option<AxisDrive>; AXES], dt: f64) -> usize {
        let Some(&first) = points.first() else { return 0 };
        let end = *points.last().expect("a rapid has samples");
        let start = self.start_of(first);
        let max = (SETTLE_MAX_S / dt).ceil() as usize;
        let mut runs: [Option<(AxisState, usize)>; AXES] = [None; AXES];
        for a in 0..AXES {
            let Some(t) = &twins[a] else { continue };
            let substeps = crate::reshape::auto_substeps(&t.model, dt);
            let mut s = start[a];
            for w in points.windows(2) {
                servo::step(&t.model, t.friction, &mut s, w[0][a], w[1][a], dt, substeps);
            }
            // Settled: standing within 0.1 um of the end for a few periods, or held off it by
            // stiction for longer (the integrator then takes seconds to move it: the cut starts
            // from there, the reshaper knowing it).
            let (mut still, mut k) = (0, 0);
            let settled = |still: usize, s: &AxisState| {
                still >= STUCK_PERIODS || (still >= SETTLED_PERIODS && (s.x - end[a]).abs() < SETTLED_MM)
            };
            while !settled(still, &s) && k < max {
                servo::step(&t.model, t.friction, &mut s, end[a], end[a], dt, substeps);
                still = if s.v == 0.0 { still + 1 } else { 0 };
                k += 1;
            }
            runs[a] = Some((s, k));
        }
        let settle = runs.iter().flatten().map(|r| r.1).max().unwrap_or(0);
        // Every axis stands through the whole dwell: those that settled sooner hold longer.
        for a in 0..AXES {
            self.state[a] = runs[a].map(|(s, k)| stand(twins[a].as_ref(), s, end[a], settle - k, dt));
        }
        self.command = end;
        settle
    }
}

/// For each section of the toolpath, in order, and each axis: how long at least the axis stands
/// still after the section, s, before it next moves (a lower bound: the dwells, and the sections
/// that do not move it at their programmed lengths and feeds, `bounds::section_min_s`; a
/// controller's rapid that moves it, or a state the post cannot know, ends it). At the
/// program's end, 0: nothing follows that a creep would serve.
pub fn standing_after(toolpath: &Toolpath, profile: &Profile) -> Vec<[f64; AXES]> {
    let mut t = [0.0f64; AXES];
    let mut out = Vec::new();
    for item in toolpath.items.iter().rev() {
        match item {
            Item::Pass(_) => {}
            Item::Event(Event::Dwell { s }) => t.iter_mut().for_each(|v| *v += s),
            Item::Event(Event::Rapid { from, to, .. }) => {
                let (from, to): ([f64; AXES], [f64; AXES]) = ((*from).into(), (*to).into());
                for a in (0..AXES).filter(|&a| from[a] != to[a]) {
                    t[a] = 0.0;
                }
            }
            Item::Event(Event::Unknown) => t = [0.0; AXES],
            Item::Section(s) => {
                out.push(t);
                let moved = super::post::moved_axes(s);
                let d = super::bounds::section_min_s(s, profile);
                for a in 0..AXES {
                    t[a] = if moved[a] { 0.0 } else { t[a] + d };
                }
            }
        }
    }
    out.reverse();
    out
}

/// An axis standing while its command holds at `x_cmd` for `periods`: run through its drive's
/// model where it has one ([`crate::reshape::stand`]), held otherwise.
pub fn stand(twin: Option<&AxisDrive>, s: AxisState, x_cmd: f64, periods: usize, dt: f64) -> AxisState {
    match twin {
        Some(t) => crate::reshape::stand(t, s, x_cmd, periods, dt),
        None => crate::reshape::hold(s, x_cmd, periods as f64 * dt),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::{AxisModel, Stribeck};

    const PLANT: Stribeck = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };

    fn limits() -> Limits {
        Limits {
            period_s: 1e-3,
            feed_max_mm_s: 150.0,
            chord_error_mm: 1e-3,
            corner_tolerance_mm: 0.0,
            vel_max_mm_s: [150.0; AXES],
            acc_max_mm_s2: [3000.0; AXES],
            jerk_max_mm_s3: [None; AXES],
        }
    }

    fn twins() -> [Option<AxisDrive<'static>>; AXES] {
        let model = AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 };
        std::array::from_fn(|_| Some(AxisDrive { model, friction: &PLANT }))
    }

    /// A timeline after a section that ended at `end`, each drive holding some torque there.
    fn after_section(end: [f64; AXES]) -> Timeline {
        let mut t = Timeline::default();
        t.after_section(end, end.map(|x| AxisState { x: x - 2e-4, v: 0.0, ie: 0.03 }));
        t
    }

    #[test]
    fn an_offset_change_keeps_the_drives_state_through_the_controllers_rapid() {
        // The section ended at X10 in G54; G55 names that point X-30 (its origin 40 mm on),
        // and the controller's G0 goes on to X0 of G55: 30 mm, as from X10 to X40 in G54.
        let (twins, limits) = (twins(), limits());
        let mut renamed = after_section([10.0, 0.0, 2.0]);
        let rapid = Event::Rapid { from: Vec3::new(-30.0, 0.0, 2.0), to: Vec3::new(0.0, 0.0, 2.0), known: false };
        let settle = renamed.event(&rapid, &twins, &limits);
        let mut same = after_section([10.0, 0.0, 2.0]);
        let known = Event::Rapid { from: Vec3::new(10.0, 0.0, 2.0), to: Vec3::new(40.0, 0.0, 2.0), known: true };
        assert_eq!(settle, same.event(&known, &twins, &limits));
        assert!(settle.is_some_and(|n| n > 0), "{settle:?}");
        for a in 0..AXES {
            let (r, s) = (renamed.state[a].unwrap(), same.state[a].unwrap());
            let shift = if a == 0 { 40.0 } else { 0.0 };
            // The same run but for the rounding of positions 40 mm apart.
            let close = (r.x + shift - s.x).abs() < 1e-9 && (r.v - s.v).abs() < 1e-9 && (r.ie - s.ie).abs() < 1e-9;
            assert!(close, "{r:?} {s:?}");
            assert_eq!(renamed.command[a] + shift, same.command[a]);
        }
        // Y and Z did not move and stand as the section left them, their torque held.
        assert_eq!(renamed.state[1].unwrap().x, -2e-4);
        assert!(renamed.state[1].unwrap().ie >= 0.03);
    }

    #[test]
    fn a_rapid_from_where_nothing_is_carried_predicts_nothing() {
        // The program's first positioning move, or the first after a pause or a tool change.
        let (twins, limits) = (twins(), limits());
        let mut t = Timeline::default();
        let rapid = Event::Rapid { from: Vec3::new(0.0, 0.0, 0.0), to: Vec3::new(5.0, 5.0, 2.0), known: false };
        assert_eq!(t.event(&rapid, &twins, &limits), Some(0));
        assert!(t.state.iter().all(Option::is_none));
        let mut t = after_section([1.0, 1.0, 1.0]);
        t.event(&Event::Unknown, &twins, &limits);
        assert_eq!(t.event(&rapid, &twins, &limits), Some(0));
        assert!(t.state.iter().all(Option::is_none));
    }
}
