//! A job's size against the profile's bounds (`job_motion_max_s`, `job_samples_max`,
//! `job_section_samples_max`, `job_output_max_mb`): checked from the programmed lengths and feeds before anything is
//! planned, then again on the planned samples as the job goes, so that no program makes a job
//! run for hours or exhaust memory. Each refusal names the block, the figure and the bound.

use crate::diag::Diagnostic;
use crate::interp::{Feed, Move, Section, Toolpath};
use crate::machine::{JobBounds, Profile};

/// A lower bound of a move's motion time, s: its length at its feed (capped at the profile's
/// feed), and no axis faster than its velocity limit; a G93 block takes its programmed time.
pub fn move_min_s(m: &Move, profile: &Profile) -> f64 {
    match m.feed {
        Feed::InverseTime { duration_s } => duration_s,
        Feed::Rate { .. } | Feed::Rapid => {
            let (p0, p1) = (m.curve.start_point(), m.curve.end_point());
            let axis =
                profile.axes.iter().enumerate().fold(0.0f64, |t, (a, ax)| {
                    ax.as_ref().map_or(t, |ax| t.max((p1[a] - p0[a]).abs() / ax.vel_max_mm_s))
                });
            let feed = if let Feed::Rate { mm_s } = m.feed { mm_s.min(profile.feed_max_mm_s) } else { f64::INFINITY };
            let path = if feed > 0.0 { m.curve.length() / feed } else { 0.0 };
            path.max(axis)
        }
    }
}

/// A lower bound of a section's motion time, s.
pub fn section_min_s(s: &Section, profile: &Profile) -> f64 {
    s.moves.iter().map(|m| move_min_s(m, profile)).sum()
}

/// The least bytes one dense block of a section takes: `G1`, each moved axis as ` X0.0000`,
/// ` F60000` and the line end.
fn block_min_bytes(s: &Section, profile: &Profile) -> u64 {
    let axes = super::post::moved_axes(s).iter().filter(|&&m| m).count() as u64;
    let point = u64::from(profile.decimals > 0);
    let feed = format!("{}", 60000.0 / profile.period_ms).len() as u64;
    2 + axes * (3 + point + u64::from(profile.decimals)) + 2 + feed + 1
}

/// The job's size so far, against the bounds.
#[derive(Clone, Copy, Debug)]
pub struct JobSize {
    bounds: JobBounds,
    motion_s: f64,
    samples: u64,
}

impl JobSize {
    pub fn new(bounds: JobBounds) -> Self {
        JobSize { bounds, motion_s: 0.0, samples: 0 }
    }

    /// Refuses the job before planning where its programmed motion (a lower bound of the
    /// planned one) is already beyond a bound: the error is at the block that crosses it.
    pub fn check_programmed(toolpath: &Toolpath, profile: &Profile) -> Result<(), Diagnostic> {
        let b = profile.job;
        let period_s = profile.period_s();
        let (mut motion_s, mut samples, mut bytes) = (0.0, 0.0, 0.0);
        for item in &toolpath.items {
            let crate::interp::Item::Section(s) = item else { continue };
            let per_block = block_min_bytes(s, profile) as f64;
            let mut section = 0.0;
            for m in &s.moves {
                let t = move_min_s(m, profile);
                motion_s += t;
                samples += t / period_s;
                section += t / period_s;
                bytes += t / period_s * per_block;
                let beyond = if motion_s > b.motion_max_s {
                    Some(format!(
                        "at least {} of motion, beyond the profile's job_motion_max_s = {} s",
                        secs(motion_s),
                        b.motion_max_s
                    ))
                } else if samples > b.samples_max as f64 {
                    Some(format!(
                        "at least {samples:.0} samples, beyond the profile's job_samples_max = {}",
                        b.samples_max
                    ))
                } else if section > b.section_samples_max as f64 {
                    Some(format!(
                        "at least {section:.0} samples in one section (a run of feed moves without a stop, planned \
                         whole), beyond the profile's job_section_samples_max = {}",
                        b.section_samples_max
                    ))
                } else if bytes / MB > b.output_max_mb {
                    Some(format!(
                        "at least {:.1} MB of output, beyond the profile's job_output_max_mb = {}",
                        bytes / MB,
                        b.output_max_mb
                    ))
                } else {
                    None
                };
                if let Some(what) = beyond {
                    return Err(Diagnostic::error(m.span, format!("the job reaches {what} at this block")).with_hint(
                        "the move's length at its feed (at most feed_max_mm_s) sets that: check its F word and \
                         coordinates, or raise the bound in the profile (see the README)",
                    ));
                }
            }
        }
        Ok(())
    }

    /// Adds a planned section of `samples` samples; an error at its first block where the job
    /// is now beyond a bound (the output written so far is `written` bytes).
    pub fn add_section(
        &mut self,
        s: &Section,
        samples: usize,
        period_s: f64,
        written: usize,
    ) -> Result<(), Diagnostic> {
        self.samples += samples as u64;
        self.motion_s += samples.saturating_sub(1) as f64 * period_s;
        let b = self.bounds;
        let what = if self.motion_s > b.motion_max_s {
            format!(
                "{} of planned motion, beyond the profile's job_motion_max_s = {} s",
                secs(self.motion_s),
                b.motion_max_s
            )
        } else if self.samples > b.samples_max {
            format!("{} planned samples, beyond the profile's job_samples_max = {}", self.samples, b.samples_max)
        } else if samples as u64 > b.section_samples_max {
            format!(
                "{samples} planned samples in one section, beyond the profile's job_section_samples_max = {}",
                b.section_samples_max
            )
        } else if written as f64 / MB > b.output_max_mb {
            format!(
                "{:.1} MB of output, beyond the profile's job_output_max_mb = {}",
                written as f64 / MB,
                b.output_max_mb
            )
        } else {
            return Ok(());
        };
        let span = s.moves.first().map_or_else(Default::default, |m| m.span);
        Err(Diagnostic::error(span, format!("the job reaches {what} with this section"))
            .with_hint("raise the bound in the profile (see the README), or split the program"))
    }
}

const MB: f64 = 1048576.0;

/// A time for a message: seconds, with hours beside them from an hour on.
fn secs(t: f64) -> String {
    if t >= 3600.0 { format!("{t:.0} s ({:.1} h)", t / 3600.0) } else { format!("{t:.1} s") }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::pipeline::front_end;

    fn profile(extra: &str) -> Profile {
        let src = format!(
            "name = \"t\"\nperiod_ms = 1.0\nfeed_max_mm_s = 100.0\nchord_error_mm = 0.001\ndecimals = 4\n{extra}\n\
             [axes.x]\nvel_max_mm_s = 50.0\nacc_max_mm_s2 = 1000.0\nka = 5.0\nkt = 2.0\nrg = 0.005\nJ = 0.003\n\
             B = 0.006\nkp = 1000.0\nki = 1000.0\nkd = 10.0\n"
        );
        crate::machine::load(&src).unwrap()
    }

    fn check(src: &str, extra: &str) -> Result<(), String> {
        let (t, _) = front_end(src, &Default::default());
        JobSize::check_programmed(&t, &profile(extra))
            .map_err(|d| format!("{}: {}", &src[d.span.start..d.span.end], d.message))
    }

    #[test]
    fn programmed_bounds() {
        // The X axis's 50 mm/s bounds the time below, not the 100 mm/s feed cap: 2 s.
        assert_eq!(check("G0 X0\nG1 X100 F6000\nM30\n", "job_motion_max_s = 2.5"), Ok(()));
        assert_eq!(
            check("G0 X0\nG1 X100 F6000\nG1 X0\nM30\n", "job_motion_max_s = 2.5"),
            Err("G1 X0: the job reaches at least 4.0 s of motion, beyond the profile's job_motion_max_s = 2.5 s at this block".into())
        );
        assert_eq!(
            check("G0 X0\nG1 X100 F0.00001\nM30\n", ""),
            Err("G1 X100 F0.00001: the job reaches at least 600000000 s (166666.7 h) of motion, beyond the profile's job_motion_max_s = 28800 s at this block".into())
        );
        assert!(check("G0 X0\nG1 X1 F600\nG1 X1000000000\nM30\n", "").unwrap_err().starts_with("G1 X1000000000: "));
        assert_eq!(
            check("G0 X0\nG1 X100 F6000\nM30\n", "job_samples_max = 1000"),
            Err("G1 X100 F6000: the job reaches at least 2000 samples, beyond the profile's job_samples_max = 1000 at this block".into())
        );
        // 2000 blocks of `G1 X0.0000 F60000` (18 bytes each) are 36 kB at least.
        assert!(
            check("G0 X0\nG1 X100 F6000\nM30\n", "job_output_max_mb = 0.03")
                .unwrap_err()
                .contains("job_output_max_mb = 0.03")
        );
        assert_eq!(check("G0 X0\nG1 X100 F6000\nM30\n", "job_output_max_mb = 0.04"), Ok(()));
        // G93 blocks take their programmed time.
        assert!(check("G0 X0\nG93 G1 X1 F0.001\nM30\n", "").is_err());
        // One section is bounded on its own: two sections of 2000 samples pass 3000 a section.
        let two = "G0 X0\nG1 X100 F6000\nG0 X0\nG1 X100 F6000\nM30\n";
        assert_eq!(check(two, "job_section_samples_max = 3000"), Ok(()));
        assert_eq!(
            check("G0 X0\nG1 X100 F6000\nG1 X0\nM30\n", "job_section_samples_max = 3000"),
            Err("G1 X0: the job reaches at least 4000 samples in one section (a run of feed moves without a stop, \
                 planned whole), beyond the profile's job_section_samples_max = 3000 at this block"
                .into())
        );
    }

    #[test]
    fn planned_bounds() {
        let (t, _) = front_end("G0 X0\nG1 X1 F600\nM30\n", &Default::default());
        let Some(crate::interp::Item::Section(s)) = t.items.get(1) else { panic!("{:?}", t.items) };
        let mut size = JobSize::new(profile("job_samples_max = 100").job);
        assert!(size.add_section(s, 60, 1e-3, 0).is_ok());
        let e = size.add_section(s, 60, 1e-3, 0).unwrap_err();
        assert_eq!(
            e.message,
            "the job reaches 120 planned samples, beyond the profile's job_samples_max = 100 with this section"
        );
    }

    #[test]
    fn bounds_in_the_profile_are_checked() {
        let src = "name = \"t\"\nperiod_ms = 1.0\nfeed_max_mm_s = 100.0\nchord_error_mm = 0.001\ndecimals = 4\n\
                   job_motion_max_s = -1.0\n[axes.x]\nvel_max_mm_s = 50.0\nacc_max_mm_s2 = 1000.0\nka = 5.0\nkt = 2.0\n\
                   rg = 0.005\nJ = 0.003\nB = 0.006\nkp = 1000.0\nki = 1000.0\nkd = 10.0\n";
        let e = crate::machine::load(src).unwrap_err();
        assert_eq!(e[0].message, "`job_motion_max_s` must be a positive number, found -1");
        assert_eq!(profile("job_samples_max = 5000").job.samples_max, 5000);
    }
}
