//! The sensor log as LinuxCNC records it with the recipe `NAME-log.hal` (`config::Drives::Pid`):
//! halsampler's rows, whitespace-separated numbers, optionally led by the sample number
//! (`halsampler -t`), then per joint in joint order the drive command (mm), the encoder (mm)
//! and the pid output (the profile's u, V). Read into the `SensorLog` that `train` takes, one
//! row per servo period (`period_ms`).

use crate::diag::{Diagnostic, Span};
use crate::machine::Profile;
use crate::servo::log::{LoggedAxis, SensorLog};
use crate::{AXIS_KEYS, linuxcnc::config::joints};

/// More errors than this in one capture are summarised in one last diagnostic.
const MAX_ERRORS: usize = 20;

/// The capture `src` of the recipe of `profile`'s configuration, as a sensor log. Every bad row
/// is reported at its line (at the bad field where there is one).
pub fn sensor_log(src: &str, profile: &Profile) -> Result<SensorLog, Vec<Diagnostic>> {
    let keys: Vec<&str> = joints(profile).iter().map(|&(a, _)| AXIS_KEYS[a]).collect();
    let signals = 3 * keys.len();
    let mut axes: Vec<LoggedAxis> =
        keys.iter().map(|k| LoggedAxis { name: k.to_string(), ..Default::default() }).collect();
    let mut errors = Vec::new();
    let mut tagged = None;
    let mut last_tag: Option<(i64, Span)> = None;
    let mut start = 0;
    let mut last_line = Span::default();
    for raw in src.split_inclusive('\n') {
        let line_start = start;
        start += raw.len();
        let line = raw.trim_end_matches(['\n', '\r']);
        if line.trim().is_empty() {
            continue;
        }
        last_line = Span::new(line_start, line_start + line.len());
        if errors.len() >= MAX_ERRORS {
            errors
                .push(Diagnostic::error(last_line, format!("more errors from here on (the first {MAX_ERRORS} shown)")));
            break;
        }
        let fields: Vec<(&str, Span)> = line
            .split_whitespace()
            .map(|f| {
                let at = line_start + (f.as_ptr() as usize - line.as_ptr() as usize);
                (f, Span::new(at, at + f.len()))
            })
            .collect();
        let has_tag = fields.len() == signals + 1;
        if !(has_tag || fields.len() == signals) || tagged.is_some_and(|t| t != has_tag) {
            let expected = match tagged {
                Some(true) => format!("{}", signals + 1),
                Some(false) => format!("{signals}"),
                None => format!("{signals}, or {} with halsampler -t", signals + 1),
            };
            let hint = if line.contains(',') {
                "a CSV sensor log (SPEC.md) is read without `--log-format halsampler`".to_string()
            } else {
                format!(
                    "a capture of `{}-log.hal` holds per joint ({}) the drive command, the encoder and the pid output",
                    crate::linuxcnc::config::base_name(profile),
                    keys.join(", ")
                )
            };
            let n = fields.len();
            let message =
                format!("row has {n} field{} where the capture has {expected}", if n == 1 { "" } else { "s" });
            errors.push(Diagnostic::error(last_line, message).with_hint(hint));
            continue;
        }
        tagged = Some(has_tag);
        let mut values = Vec::with_capacity(fields.len());
        for &(text, span) in &fields {
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => errors.push(Diagnostic::error(span, format!("`{text}` is not a number"))),
            }
        }
        if values.len() != fields.len() {
            continue;
        }
        if has_tag {
            let (n, span) = (values[0], fields[0].1);
            if n.fract() != 0.0 {
                errors.push(Diagnostic::error(span, format!("sample number `{}` is not a whole number", fields[0].0)));
                continue;
            }
            let n = n as i64;
            if let Some((prev, _)) = last_tag
                && n != prev + 1
            {
                errors.push(
                    Diagnostic::error(span, format!("sample {n} follows sample {prev}: rows are missing"))
                        .with_hint("the sampler overran (halsampler did not keep up) or the capture holds two runs"),
                );
            }
            last_tag = Some((n, span));
        }
        let values = &values[usize::from(has_tag)..];
        for (axis, v) in axes.iter_mut().zip(values.chunks(3)) {
            axis.cmd.push(v[0]);
            axis.pos.push(v[1]);
            axis.u.push(v[2]);
        }
    }
    let rows = axes.first().map_or(0, |a| a.cmd.len());
    if errors.is_empty() && rows < 2 {
        errors.push(
            Diagnostic::error(last_line, "the capture needs at least two rows")
                .with_hint("start halsampler before the program runs: the recipe samples while it runs"),
        );
    }
    if !errors.is_empty() {
        return Err(errors);
    }
    Ok(SensorLog { period_s: profile.period_s(), t0: 0.0, axes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::line_col_messages;
    use crate::machine;

    fn two_axes() -> Profile {
        let mut p = machine::load(include_str!("../../machines/paper-test1.toml")).unwrap();
        p.axes[1] = None;
        p
    }

    /// Reads `src` with the x/z profile and expects errors rendered as "LINE:COL: MESSAGE".
    fn check(src: &str, expected: &[&str]) {
        let got = sensor_log(src, &two_axes()).err().map_or_else(Vec::new, |d| line_col_messages(src, &d));
        assert_eq!(got, expected, "for\n{src}");
    }

    #[test]
    fn reads_rows_with_and_without_the_sample_number() {
        let log = sensor_log("7 1.0 0.9 2.5 -1 -1 0\n8 1.1 1.0 -3 -1 -1 0.5\n", &two_axes()).unwrap();
        assert_eq!(log.period_s, 0.001);
        assert_eq!(log.axes.len(), 2);
        assert_eq!(
            log.axes[0],
            LoggedAxis { name: "x".into(), cmd: vec![1.0, 1.1], pos: vec![0.9, 1.0], u: vec![2.5, -3.0] }
        );
        assert_eq!(log.axes[1].name, "z");
        assert_eq!(log.axes[1].u, vec![0.0, 0.5]);
        let plain = sensor_log("1.0 0.9 2.5 -1 -1 0\r\n\n1.1 1.0 -3 -1 -1 0.5\r\n", &two_axes()).unwrap();
        assert_eq!(plain.axes, log.axes);
    }

    #[test]
    fn bad_captures() {
        check("", &["1:1: the capture needs at least two rows"]);
        check("1 2 3 4 5 6\n", &["1:1: the capture needs at least two rows"]);
        check("0 1 2 3 4 5 6\n1 1 2 3 4 5\n", &["2:1: row has 6 fields where the capture has 7"]);
        check("1 2 3 4\n", &["1:1: row has 4 fields where the capture has 6, or 7 with halsampler -t"]);
        check("0 1 2 3 4 5 6\n1 1 2 x 4 5 6\n", &["2:7: `x` is not a number"]);
        check("0 1 2 3 4 5 6\n2 1 2 3 4 5 6\n", &["2:1: sample 2 follows sample 0: rows are missing"]);
        check("0 1 2 3 4 5 6\n1.5 1 2 3 4 5 6\n", &["2:1: sample number `1.5` is not a whole number"]);
        check("t,x_cmd,x_pos,x_u\n", &["1:1: row has 1 field where the capture has 6, or 7 with halsampler -t"]);
        let csv = sensor_log("t,x_cmd,x_pos,x_u\n", &two_axes()).unwrap_err();
        assert_eq!(csv[0].hints, ["a CSV sensor log (SPEC.md) is read without `--log-format halsampler`"]);
        let many: String = (0..30).map(|_| "1 2\n").collect();
        let d = sensor_log(&many, &two_axes()).unwrap_err();
        assert_eq!(d.len(), MAX_ERRORS + 1);
        assert_eq!(d[MAX_ERRORS].message, "more errors from here on (the first 20 shown)");
    }
}
