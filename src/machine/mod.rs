//! The machine profile (SPEC.md): serde types, validated once at the edge with diagnostics at
//! the key's line and column. After `load` the numerical core takes plain values.

use std::collections::BTreeMap;

use serde::Deserialize;
use toml::Spanned;

mod check;
pub mod limits;
#[cfg(test)]
mod tests;

use check::{Checker, span_of};

use crate::diag::{Diagnostic, Span};
use crate::interp::Dialect;
use crate::plan::Limits;
use crate::servo::{AxisModel, Stribeck};
use crate::snn::Snn;
use crate::{AXES, axis_index};

/// A validated machine profile.
#[derive(Clone, Debug, PartialEq)]
pub struct Profile {
    pub name: String,
    pub period_ms: f64,
    pub feed_max_mm_s: f64,
    pub chord_error_mm: f64,
    pub corner_tolerance_mm: f64,
    pub decimals: u32,
    /// Indexed by axis (0 = x, 1 = y, 2 = z); `None` where the profile has no such axis.
    pub axes: [Option<AxisProfile>; AXES],
    /// How large a job may be (keys `job_motion_max_s`, `job_samples_max`, `job_section_samples_max`, `job_output_max_mb`).
    pub job: JobBounds,
    /// The controller the programs are written for (key `dialect`, default `"linuxcnc"`).
    pub dialect: Dialect,
    /// The bound on a program's loop iterations and calls in all (key `max_iterations`,
    /// default `interp::lang::DEFAULT_MAX_ITERATIONS`).
    pub max_iterations: Option<u64>,
    /// The tool table's path as written (key `tool_table`, LinuxCNC's .tbl format, relative to
    /// the profile); the binary reads it.
    pub tool_table: Option<String>,
}

/// The bounds on one job's size: beyond them a job is refused before it is planned, so that
/// no program (a feed of 0.00001, a coordinate of 1e9) makes it run for hours or exhaust memory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JobBounds {
    /// Motion time of the whole job, s.
    pub motion_max_s: f64,
    /// Dense samples of the whole job.
    pub samples_max: u64,
    /// Dense samples of one section: a section is planned and reshaped whole, at about 250
    /// bytes a sample, so this bounds the job's memory.
    pub section_samples_max: u64,
    /// Size of the written program, MB (2^20 bytes).
    pub output_max_mb: f64,
}

impl Default for JobBounds {
    /// An eight-hour shift of motion at the paper's 1 ms period, and the program it writes;
    /// a section of some 67 minutes at 1 ms (about 1 GB while it is planned).
    fn default() -> Self {
        JobBounds {
            motion_max_s: 8.0 * 3600.0,
            samples_max: 30_000_000,
            section_samples_max: 4_000_000,
            output_max_mb: 2048.0,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct AxisProfile {
    pub vel_max_mm_s: f64,
    pub acc_max_mm_s2: f64,
    pub jerk_max_mm_s3: Option<f64>,
    /// Allowed travel [min, max] in program coordinates, mm.
    pub travel_mm: Option<[f64; 2]>,
    pub model: AxisModel,
    pub plant: Option<Plant>,
    pub friction: Option<Snn>,
}

/// The model machine's friction and encoder (read only by `simulate`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plant {
    pub stribeck: Stribeck,
    pub encoder_mm: f64,
}

impl Profile {
    pub fn period_s(&self) -> f64 {
        self.period_ms * 1e-3
    }

    /// The planner's limits. Axes the profile lacks get zero limits (a move on them is refused
    /// before planning).
    pub fn limits(&self) -> Limits {
        let mut vel = [0.0; AXES];
        let mut acc = [0.0; AXES];
        let mut jerk = [None; AXES];
        for (a, ax) in self.axes.iter().enumerate() {
            if let Some(ax) = ax {
                vel[a] = ax.vel_max_mm_s;
                acc[a] = ax.acc_max_mm_s2;
                jerk[a] = ax.jerk_max_mm_s3;
            }
        }
        Limits {
            period_s: self.period_s(),
            feed_max_mm_s: self.feed_max_mm_s,
            chord_error_mm: self.chord_error_mm,
            corner_tolerance_mm: self.corner_tolerance_mm,
            vel_max_mm_s: vel,
            acc_max_mm_s2: acc,
            jerk_max_mm_s3: jerk,
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProfile {
    name: String,
    period_ms: Spanned<f64>,
    feed_max_mm_s: Spanned<f64>,
    chord_error_mm: Spanned<f64>,
    #[serde(default)]
    corner_tolerance_mm: Option<Spanned<f64>>,
    decimals: Spanned<i64>,
    #[serde(default)]
    dialect: Option<Spanned<String>>,
    #[serde(default)]
    max_iterations: Option<Spanned<f64>>,
    #[serde(default)]
    tool_table: Option<String>,
    #[serde(default)]
    job_motion_max_s: Option<Spanned<f64>>,
    #[serde(default)]
    job_samples_max: Option<Spanned<f64>>,
    job_section_samples_max: Option<Spanned<f64>>,
    #[serde(default)]
    job_output_max_mb: Option<Spanned<f64>>,
    axes: Spanned<BTreeMap<String, Spanned<RawAxis>>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
#[allow(non_snake_case)]
struct RawAxis {
    vel_max_mm_s: Spanned<f64>,
    acc_max_mm_s2: Spanned<f64>,
    #[serde(default)]
    jerk_max_mm_s3: Option<Spanned<f64>>,
    #[serde(default)]
    travel_mm: Option<Spanned<[f64; 2]>>,
    ka: Spanned<f64>,
    kt: Spanned<f64>,
    rg: Spanned<f64>,
    J: Spanned<f64>,
    B: Spanned<f64>,
    kp: Spanned<f64>,
    ki: Spanned<f64>,
    kd: Spanned<f64>,
    #[serde(default)]
    plant: Option<RawPlant>,
    #[serde(default)]
    friction: Option<Snn>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlant {
    fc: Spanned<f64>,
    fs: Spanned<f64>,
    fv: Spanned<f64>,
    ws: Spanned<f64>,
    encoder_mm: Spanned<f64>,
}

/// Reads and validates a profile. Every problem found is reported, each at its key.
pub fn load(src: &str) -> Result<Profile, Vec<Diagnostic>> {
    let raw: RawProfile = toml::from_str(src).map_err(|e| {
        let span = e.span().map_or(Span::default(), |r| Span::new(r.start, r.end));
        vec![
            Diagnostic::error(span, e.message().trim().to_string())
                .with_hint("see SPEC.md \"The machine profile\" for the accepted keys"),
        ]
    })?;
    let mut c = Checker::new(src);
    let period_ms = c.positive("period_ms", &raw.period_ms);
    let feed_max_mm_s = c.positive("feed_max_mm_s", &raw.feed_max_mm_s);
    let chord_error_mm = c.positive("chord_error_mm", &raw.chord_error_mm);
    let corner_tolerance_mm =
        raw.corner_tolerance_mm.as_ref().map_or(0.0, |v| c.non_negative("corner_tolerance_mm", v));
    let decimals = *raw.decimals.get_ref();
    if !(0..=9).contains(&decimals) {
        c.error_at_key(&raw.decimals, format!("`decimals` must be 0 to 9, found {decimals}"));
    }
    let dialect = match &raw.dialect {
        None => Dialect::default(),
        Some(d) => Dialect::from_name(d.get_ref()).unwrap_or_else(|| {
            let names: Vec<String> = Dialect::NAMES.iter().map(|(n, _)| format!("\"{n}\"")).collect();
            c.error_at_key(d, format!("`dialect` must be {}, found \"{}\"", names.join(", "), d.get_ref()));
            Dialect::default()
        }),
    };
    let max_iterations = raw.max_iterations.as_ref().map(|v| c.positive("max_iterations", v).min(1e15) as u64);
    let defaults = JobBounds::default();
    let job = JobBounds {
        motion_max_s: raw
            .job_motion_max_s
            .as_ref()
            .map_or(defaults.motion_max_s, |v| c.positive("job_motion_max_s", v)),
        samples_max: raw
            .job_samples_max
            .as_ref()
            .map_or(defaults.samples_max, |v| c.positive("job_samples_max", v) as u64),
        section_samples_max: raw
            .job_section_samples_max
            .as_ref()
            .map_or(defaults.section_samples_max, |v| c.positive("job_section_samples_max", v) as u64),
        output_max_mb: raw
            .job_output_max_mb
            .as_ref()
            .map_or(defaults.output_max_mb, |v| c.positive("job_output_max_mb", v)),
    };
    let mut axes: [Option<AxisProfile>; AXES] = Default::default();
    for (name, ax) in raw.axes.get_ref() {
        let Some(a) = axis_index(name) else {
            c.diags.push(
                Diagnostic::error(span_of(ax), format!("unknown axis `{name}`"))
                    .with_hint("axes are x, y and z (rotary axes are not supported yet)"),
            );
            continue;
        };
        let ax = ax.get_ref();
        let model = AxisModel {
            ka: c.positive("ka", &ax.ka),
            kt: c.positive("kt", &ax.kt),
            rg: c.positive("rg", &ax.rg),
            J: c.positive("J", &ax.J),
            B: c.non_negative("B", &ax.B),
            kp: c.finite("kp", &ax.kp),
            ki: c.finite("ki", &ax.ki),
            kd: c.finite("kd", &ax.kd),
        };
        c.gains(&model, &ax.kp, &ax.ki, &ax.kd);
        let plant = ax.plant.as_ref().map(|p| Plant {
            stribeck: Stribeck {
                fc: c.non_negative("fc", &p.fc),
                fs: c.non_negative("fs", &p.fs),
                fv: c.non_negative("fv", &p.fv),
                ws: c.positive("ws", &p.ws),
            },
            encoder_mm: c.non_negative("encoder_mm", &p.encoder_mm),
        });
        let travel_mm = ax.travel_mm.as_ref().map(|t| {
            let [lo, hi] = *t.get_ref();
            if lo.partial_cmp(&hi) != Some(std::cmp::Ordering::Less) {
                c.error_at_key(t, format!("`travel_mm` must be [min, max] with min < max, found [{lo}, {hi}]"));
            }
            [lo, hi]
        });
        axes[a] = Some(AxisProfile {
            vel_max_mm_s: c.positive("vel_max_mm_s", &ax.vel_max_mm_s),
            acc_max_mm_s2: c.positive("acc_max_mm_s2", &ax.acc_max_mm_s2),
            jerk_max_mm_s3: ax.jerk_max_mm_s3.as_ref().map(|j| c.positive("jerk_max_mm_s3", j)),
            travel_mm,
            model,
            plant,
            friction: ax.friction.clone(),
        });
    }
    if axes.iter().all(Option::is_none) {
        c.diags
            .push(Diagnostic::error(span_of(&raw.axes), "the profile has no axis").with_hint("add an [axes.x] table"));
    }
    if !c.diags.is_empty() {
        c.diags.sort_by_key(|d| d.span.start);
        return Err(c.diags);
    }
    Ok(Profile {
        name: raw.name,
        period_ms,
        feed_max_mm_s,
        chord_error_mm,
        corner_tolerance_mm,
        decimals: decimals as u32,
        axes,
        job,
        dialect,
        max_iterations,
        tool_table: raw.tool_table,
    })
}
