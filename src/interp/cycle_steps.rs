//! One repeat of a canned cycle at its hole, as LinuxCNC 2.9's `convert_cycle_g81` ...
//! `convert_cycle_g89` make it (interp_cycles.cc): its moves and, in their order, the blocks
//! between them that stop, reverse, orient and restart the spindle, turn the overrides off
//! and on, and stop the program. `cycle.rs` positions the tool at the hole first.

use crate::AXES;
use crate::syntax::codes::{G74, G82, G83, G84, G85, G86, G87, G88, G89};

/// LinuxCNC's G83 rapid back down to above the last depth: 0.010 inch (0.254 mm).
const G83_RAPID_DELTA_MM: f64 = 0.254;

/// One step of an expanded cycle (program coordinates, mm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Step {
    Rapid([f64; AXES]),
    Feed([f64; AXES]),
    Dwell(f64),
    /// A non-motion block of the cycle's, written as it stands: the spindle (`M5`, `M3`, `M4`),
    /// its orientation (`M19`), the feed and speed overrides (`M50`, `M51`).
    Pass(&'static str),
    /// G88's program stop (`M0`), for the operator to retract the spindle.
    Stop,
}

/// What one repeat at a hole needs (program coordinates, mm).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Hole {
    pub at: [f64; 2],
    /// The R plane, where the feed starts.
    pub r: f64,
    /// Where the repeat ends: R (G99) or the initial level (G98).
    pub clear: f64,
    pub bottom: f64,
    /// G83's peck depth.
    pub peck: f64,
    /// The dwell at the bottom (G82, G84, G86, G88, G89), s; 0 for none.
    pub dwell: f64,
    /// G87: where the tool goes down beside the hole (X + I, Y + J) and the top of the back
    /// bore (K).
    pub offset: [f64; 2],
    pub middle: f64,
    /// The spindle's direction, 3 or 4 (M3, M4), for the cycles that stop and restart it.
    pub spindle: u32,
    /// The feed and speed overrides are on before the cycle (G74/G84 turn them off, then on
    /// again only where they were).
    pub overrides: [bool; 2],
}

/// The block that starts the spindle in direction `m` (3 or 4).
fn start(m: u32) -> &'static str {
    if m == 4 { "M4" } else { "M3" }
}

/// The steps of one repeat of `motion` at `h`, the tool standing at (X, Y, R).
pub(super) fn repeat(motion: u32, h: &Hole, steps: &mut Vec<Step>) {
    let p = |z: f64| [h.at[0], h.at[1], z];
    let beside = |z: f64| [h.offset[0], h.offset[1], z];
    let dwell = |steps: &mut Vec<Step>| {
        if h.dwell > 0.0 {
            steps.push(Step::Dwell(h.dwell));
        }
    };
    match motion {
        G83 => {
            let mut depth = h.r - h.peck;
            while depth > h.bottom {
                steps.push(Step::Feed(p(depth)));
                steps.push(Step::Rapid(p(h.r)));
                steps.push(Step::Rapid(p(depth + G83_RAPID_DELTA_MM)));
                depth -= h.peck;
            }
            steps.push(Step::Feed(p(h.bottom)));
            steps.push(Step::Rapid(p(h.clear)));
        }
        G74 | G84 => {
            // Tapping: overrides off, in at the feed, the spindle reversed at the bottom, out at
            // the feed to the clear plane, the spindle forward again.
            let (forward, reverse) = if motion == G84 { (3, 4) } else { (4, 3) };
            steps.push(Step::Pass("M50 P0"));
            steps.push(Step::Pass("M51 P0"));
            steps.push(Step::Feed(p(h.bottom)));
            steps.push(Step::Pass("M5"));
            steps.push(Step::Pass(start(reverse)));
            dwell(steps);
            steps.push(Step::Feed(p(h.clear)));
            steps.push(Step::Pass("M5"));
            steps.push(Step::Pass(start(forward)));
            if h.overrides[0] {
                steps.push(Step::Pass("M50 P1"));
            }
            if h.overrides[1] {
                steps.push(Step::Pass("M51 P1"));
            }
        }
        G85 => {
            steps.push(Step::Feed(p(h.bottom)));
            steps.push(Step::Feed(p(h.r)));
            steps.push(Step::Rapid(p(h.clear)));
        }
        G86 => {
            steps.push(Step::Feed(p(h.bottom)));
            dwell(steps);
            steps.push(Step::Pass("M5"));
            steps.push(Step::Rapid(p(h.clear)));
            steps.push(Step::Pass(start(h.spindle)));
        }
        G87 => {
            // Back boring: beside the hole the spindle is stopped and oriented, the tool goes down
            // through the hole at the rapid, under the hole the spindle starts and the tool feeds
            // up to K and back; stopped and oriented again, it leaves the way it came.
            // ORIENT_SPINDLE(0, 0, 2) is what `M19 R0 P2` makes where the INI's ORIENT_OFFSET is 0
            // (M19 adds it, G87 does not); `cycle.rs` refuses M4's mode 3.
            steps.push(Step::Rapid(beside(h.r)));
            steps.push(Step::Pass("M5"));
            steps.push(Step::Pass("M19 R0 P2"));
            steps.push(Step::Rapid(beside(h.bottom)));
            steps.push(Step::Rapid(p(h.bottom)));
            steps.push(Step::Pass(start(h.spindle)));
            steps.push(Step::Feed(p(h.middle)));
            steps.push(Step::Feed(p(h.bottom)));
            steps.push(Step::Pass("M5"));
            steps.push(Step::Pass("M19 R0 P2"));
            steps.push(Step::Rapid(beside(h.bottom)));
            steps.push(Step::Rapid(beside(h.clear)));
            steps.push(Step::Rapid(p(h.clear)));
            steps.push(Step::Pass(start(h.spindle)));
        }
        G88 => {
            // The tool stays at the bottom through the stop: LinuxCNC's next move starts there.
            steps.push(Step::Feed(p(h.bottom)));
            dwell(steps);
            steps.push(Step::Pass("M5"));
            steps.push(Step::Stop);
            steps.push(Step::Pass(start(h.spindle)));
        }
        G89 => {
            steps.push(Step::Feed(p(h.bottom)));
            steps.push(Step::Dwell(h.dwell));
            steps.push(Step::Feed(p(h.clear)));
        }
        _ => {
            // G81, G82.
            steps.push(Step::Feed(p(h.bottom)));
            if motion == G82 {
                steps.push(Step::Dwell(h.dwell));
            }
            steps.push(Step::Rapid(p(h.clear)));
        }
    }
}
