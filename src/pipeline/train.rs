//! `train`: learn each logged axis's friction from a sensor log and write it into the profile
//! text as `[axes.A.friction]` (toml_edit: the rest of the file, comments included, stays as it
//! was). With `identify_dynamics`, J is estimated first and written too (see snn::identify for
//! why B is kept).

use toml_edit::{DocumentMut, Item, Table, Value};

use crate::axis_index;
use crate::diag::{Diagnostic, Span};
use crate::machine::Profile;
use crate::servo::AxisModel;
use crate::servo::log::{LoggedAxis, SensorLog};
use crate::snn::data::{self, SavitzkyGolay, Selection};
use crate::snn::identify::{self, Dynamics, Sample};
use crate::snn::plot::{self, FrictionFigure};
use crate::snn::{self, Bpnn, Snn, SnnConfig};

#[derive(Clone, Debug, Default, PartialEq)]
pub struct TrainOptions {
    /// `--identify-dynamics`: estimate J from the log and train with it.
    pub identify_dynamics: bool,
    /// `--plot`: return the friction figure as SVG (implies `compare`).
    pub plot: bool,
    /// Also fit a single BPNN to the same data, for comparison (the paper's Fig. 5).
    pub compare: bool,
    /// Encoder resolution of the log, mm; `None`: read from the positions themselves.
    pub encoder_mm: Option<f64>,
    pub snn: SnnConfig,
}

/// Old and new dynamics of an axis (`--identify-dynamics`).
#[derive(Clone, Debug, PartialEq)]
#[allow(non_snake_case)]
pub struct DynamicsChange {
    pub J_old: f64,
    pub J_new: f64,
    /// B is kept (not separable from the viscous friction).
    pub B: f64,
    pub found: Dynamics,
}

/// What training found on one axis.
#[derive(Clone, Debug, PartialEq)]
pub struct AxisReport {
    pub axis: String,
    /// Rows of the log.
    pub samples_total: usize,
    /// Which samples were used and why the others were not.
    pub selection: Selection,
    /// Savitzky-Golay window (samples) and the encoder resolution it was chosen for (mm).
    pub window: usize,
    pub encoder_mm: f64,
    /// [min, max] omega of the samples used, rad/s.
    pub omega_range: [f64; 2],
    /// SNN fit against the samples used, Nm.
    pub rms_nm: f64,
    pub max_err_nm: f64,
    /// The same for a single BPNN (twice the hidden neurons of one piece) on the same samples,
    /// with `compare` or `plot` (else 0).
    pub single_rms_nm: f64,
    pub single_max_err_nm: f64,
    pub dynamics: Option<DynamicsChange>,
    /// The log's kd-term offset found and taken out of u (see snn::identify::Dynamics::kick).
    pub kick: f64,
    pub snn: Snn,
    pub single: Option<Bpnn>,
    /// The samples used (for the plot): omega (rad/s) and T_f (Nm).
    pub omega: Vec<f64>,
    pub torque: Vec<f64>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct TrainOutput {
    /// The new profile text.
    pub text: String,
    pub axes: Vec<AxisReport>,
    /// Logged axes that never move: not trained, their tables left as they were.
    pub idle: Vec<String>,
    /// The friction figure, when asked for.
    pub svg: Option<String>,
}

#[derive(Clone, Debug, PartialEq)]
pub enum TrainError {
    /// Problems of the log, with spans in the log text (the header is line 1).
    Log(Vec<Diagnostic>),
    /// An axis whose data cannot be trained (too few samples in a speed range).
    Axis { axis: String, message: String },
    /// The figure could not be drawn.
    Plot(String),
}

/// The friction data of one axis with `model`: samples used, their derivatives, the selection.
struct AxisData {
    selection: Selection,
    sg_half: usize,
    encoder_mm: f64,
    derivatives: data::Derivatives,
}

fn prepare(axis: &LoggedAxis, period_s: f64, encoder_mm: Option<f64>) -> AxisData {
    let q = encoder_mm.unwrap_or_else(|| data::encoder_step(&axis.pos));
    let sg = SavitzkyGolay::for_encoder(q, period_s, data::ACC_NOISE_MM_S2);
    let derivatives = data::differentiate(&axis.pos, period_s, &sg);
    let selection = data::select(&derivatives, sg.half, q, period_s);
    AxisData { selection, sg_half: sg.half, encoder_mm: q, derivatives }
}

/// Trains every logged axis; returns the new profile text and the figures. Nothing is
/// returned for writing unless every axis trained.
pub fn train(
    profile_src: &str,
    profile: &Profile,
    log: &SensorLog,
    options: &TrainOptions,
) -> Result<TrainOutput, TrainError> {
    let header = Span::new(0, 0);
    let mut diags = Vec::new();
    for a in &log.axes {
        let known = axis_index(&a.name).is_some_and(|i| profile.axes[i].is_some());
        if !known {
            diags.push(
                Diagnostic::error(
                    header,
                    format!("the log has axis `{}` (column `{}_pos`) but the profile does not", a.name, a.name),
                )
                .with_hint("train with the profile of the machine that wrote this log"),
            );
        }
    }
    if !diags.is_empty() {
        return Err(TrainError::Log(diags));
    }
    let mut doc: DocumentMut = profile_src
        .parse()
        .map_err(|e: toml_edit::TomlError| TrainError::Log(vec![Diagnostic::error(header, format!("profile: {e}"))]))?;
    let mut reports = Vec::new();
    let mut idle = Vec::new();
    for a in &log.axes {
        let ax = profile.axes[axis_index(&a.name).unwrap_or(0)].as_ref().expect("checked above");
        let d = prepare(a, log.period_s, options.encoder_mm);
        if d.selection.used() == 0 && a.pos.iter().all(|&p| p == a.pos[0]) {
            idle.push(a.name.clone());
            continue;
        }
        let report = train_axis(a, &ax.model, d, log.period_s, options)?;
        write_axis(&mut doc, &report);
        reports.push(report);
    }
    let svg = if options.plot {
        let figures: Vec<FrictionFigure> = reports
            .iter()
            .filter_map(|r| {
                let single = r.single.as_ref()?;
                Some(FrictionFigure { axis: &r.axis, omega: &r.omega, torque: &r.torque, snn: &r.snn, single })
            })
            .collect();
        Some(plot::friction_svg(&figures).map_err(TrainError::Plot)?)
    } else {
        None
    };
    Ok(TrainOutput { text: doc.to_string(), axes: reports, idle, svg })
}

fn train_axis(
    a: &LoggedAxis,
    model: &AxisModel,
    d: AxisData,
    period_s: f64,
    options: &TrainOptions,
) -> Result<AxisReport, TrainError> {
    let axis_err = |message: String| TrainError::Axis { axis: a.name.clone(), message };
    let keep = &d.selection.keep;
    let mut model = *model;
    // The regression: J (when asked) and the log's side of the kd kick, with the friction basis.
    let kd_kick = |k: usize| {
        let slope = |i: usize| (a.cmd[i + 1] - a.cmd[i]) / period_s;
        if k >= 1 && k + 1 < a.cmd.len() { model.ka * model.kt * (slope(k) - slope(k - 1)) } else { 0.0 }
    };
    let samples: Vec<Sample> = (0..keep.len())
        .filter(|&k| keep[k])
        .map(|k| {
            let xddot = d.derivatives.xddot[k];
            let td = model.ka * model.kt * a.u[k];
            let td = if options.identify_dynamics { td } else { td - model.J * xddot / model.rg };
            Sample { omega: d.derivatives.xdot[k] / model.rg, xddot, kick: kd_kick(k), td }
        })
        .collect();
    let no_j = || axis_err("the log does not determine J: it needs accelerations at several speeds".into());
    let regress = |samples: &[Sample]| {
        identify::identify(samples, model.rg, options.identify_dynamics).or_else(|| {
            // Without --identify-dynamics the regression only finds the kick: too little data
            // for it leaves the log as it is (the SNN training reports too few samples).
            (!options.identify_dynamics).then_some(Dynamics {
                J: 0.0,
                viscous: [0.0; 2],
                coulomb: [0.0; 2],
                stribeck: [0.0; 2],
                ws: [0.0; 2],
                rms_nm: 0.0,
                kick: 0.0,
            })
        })
    };
    let mut found = regress(&samples).ok_or_else(no_j)?;
    // The kick and J are partly collinear (the measured and the commanded accelerations are
    // alike): when the estimate is near one of the three ways a log can be sampled (-kd/2,
    // 0, +kd/2), take that one exactly and regress again without it.
    let snapped =
        [-0.5, 0.0, 0.5].map(|f| f * model.kd).into_iter().find(|&k| (found.kick - k).abs() <= 0.25 * model.kd);
    if let Some(k) = snapped {
        let fixed: Vec<Sample> = samples.iter().map(|s| Sample { kick: 0.0, td: s.td - k * s.kick, ..*s }).collect();
        found = regress(&fixed).ok_or_else(no_j)?;
        found.kick = k;
    }
    if options.identify_dynamics && !(found.J > 0.0 && found.J.is_finite()) {
        return Err(no_j());
    }
    let kick = found.kick;
    let mut dynamics = None;
    if options.identify_dynamics {
        let j_new = round_sig(found.J, 6);
        dynamics = Some(DynamicsChange { J_old: model.J, J_new: j_new, B: model.B, found });
        model.J = j_new;
    }
    let u: Vec<f64> = (0..a.u.len()).map(|k| a.u[k] - kick * kd_kick(k) / (model.ka * model.kt)).collect();
    let (omega, torque) = data::friction_samples(&model, &u, &d.derivatives, keep);
    let mut snn = snn::train(&omega, &torque, &options.snn).map_err(axis_err)?;
    snn.standstill_max_s = Some(longest_standstill_s(&a.pos, period_s));
    let single = (options.compare || options.plot)
        .then(|| Bpnn::train(&omega, &torque, 2 * options.snn.hidden, options.snn.training, options.snn.seed));
    let (rms_nm, max_err_nm) = snn::fit_error(|o| crate::servo::Friction::torque(&snn, o), &omega, &torque);
    snn.reset_clamp_counts();
    let (single_rms_nm, single_max_err_nm) =
        single.as_ref().map_or((0.0, 0.0), |net| snn::fit_error(|o| net.eval(o), &omega, &torque));
    Ok(AxisReport {
        axis: a.name.clone(),
        samples_total: a.pos.len(),
        kick,
        window: 2 * d.sg_half + 1,
        encoder_mm: d.encoder_mm,
        selection: d.selection,
        omega_range: snn.trained_range(),
        rms_nm,
        max_err_nm,
        single_rms_nm,
        single_max_err_nm,
        dynamics,
        snn,
        single,
        omega,
        torque,
    })
}

/// The longest run of samples at which the logged position `pos` stands (equal readings)
/// before it moves again, s, to the millisecond.
fn longest_standstill_s(pos: &[f64], period_s: f64) -> f64 {
    let (mut longest, mut run) = (0usize, 0usize);
    for w in pos.windows(2) {
        if w[1] == w[0] {
            run += 1;
        } else {
            longest = longest.max(run);
            run = 0;
        }
    }
    (longest as f64 * period_s * 1000.0).round() / 1000.0
}

fn round_sig(x: f64, digits: i32) -> f64 {
    if x == 0.0 || !x.is_finite() {
        return x;
    }
    let scale = 10f64.powi(digits - 1 - x.abs().log10().floor() as i32);
    (x * scale).round() / scale
}

/// Clears the positions and decor that a table parsed from another document carries, so that
/// it is placed after its parent's last table and formatted afresh.
fn detach(t: &mut Table) {
    t.set_position(None);
    t.decor_mut().clear();
    for (_, item) in t.iter_mut() {
        match item {
            Item::Table(sub) => detach(sub),
            Item::ArrayOfTables(arr) => arr.iter_mut().for_each(detach),
            _ => {}
        }
    }
}

/// Replaces (or inserts) `[axes.A.friction]`, and J when it was identified.
fn write_axis(doc: &mut DocumentMut, r: &AxisReport) {
    let text = toml::to_string(&r.snn).expect("an SNN serialises to TOML");
    let mut table = text.parse::<DocumentMut>().expect("toml writes valid TOML").as_table().clone();
    detach(&mut table);
    table.set_implicit(false);
    let Some(axis) = doc.get_mut("axes").and_then(|t| t.get_mut(r.axis.as_str())).and_then(Item::as_table_like_mut)
    else {
        return;
    };
    let old = axis.get("friction").and_then(Item::as_table);
    table.set_position(old.and_then(Table::position));
    table.decor_mut().set_prefix(format!(
        "\n# Written by `gcode-reshape train`: SNN of {} samples, omega {:.0} to {:.0} rad/s, fit RMS {:.2} Nm.\n",
        r.selection.used(),
        r.omega_range[0],
        r.omega_range[1],
        r.rms_nm
    ));
    axis.insert("friction", Item::Table(table));
    if let Some(c) = &r.dynamics
        && let Some(v) = axis.get_mut("J").and_then(Item::as_value_mut)
    {
        let decor = v.decor().clone();
        *v = Value::from(c.J_new);
        *v.decor_mut() = decor;
    }
}
