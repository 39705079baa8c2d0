//! The sensor log (SPEC.md): `t` then `A_cmd`, `A_pos`, `A_u` per logged axis, one row per
//! interpolation period. Parsing and writing are text in, text out.

use std::fmt::Write as _;

use crate::diag::{Diagnostic, Span};

/// One logged axis.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LoggedAxis {
    /// Lower-case axis name as in the profile: "x", "y", "z".
    pub name: String,
    pub cmd: Vec<f64>,
    pub pos: Vec<f64>,
    pub u: Vec<f64>,
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SensorLog {
    pub period_s: f64,
    /// Time of the first row, s.
    pub t0: f64,
    pub axes: Vec<LoggedAxis>,
}

impl SensorLog {
    /// Number of rows (samples per axis).
    pub fn len(&self) -> usize {
        self.axes.first().map_or(0, |a| a.cmd.len())
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
    /// The logged axis called `name`, if any.
    pub fn axis(&self, name: &str) -> Option<&LoggedAxis> {
        self.axes.iter().find(|a| a.name == name)
    }
}

/// Axis names a log may hold, in the order they are written.
const AXIS_ORDER: [&str; 6] = ["x", "y", "z", "a", "b", "c"];
/// The three signals of an axis, as column suffixes.
const SIGNALS: [&str; 3] = ["cmd", "pos", "u"];
/// More errors than this in one log are summarised in one last diagnostic.
const MAX_ERRORS: usize = 20;

/// Digits after the point that show a position at resolution `resolution_mm` exactly: at
/// least 4, at most 9.
pub fn decimals_for(resolution_mm: f64) -> usize {
    (4..=9)
        .find(|&d| {
            let scaled = resolution_mm * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(9)
}

/// Digits after the point for `t` at this period: enough to show every multiple, at least 3.
fn time_decimals(period_s: f64) -> usize {
    (3..=9)
        .find(|&d| {
            let scaled = period_s * 10f64.powi(d as i32);
            (scaled - scaled.round()).abs() < 1e-6 * scaled.max(1.0)
        })
        .unwrap_or(9)
}

/// `v` with `decimals` digits after the point, never as "-0.000".
fn push_fixed(out: &mut String, v: f64, decimals: usize) {
    let start = out.len();
    let _ = write!(out, "{v:.decimals$}");
    if out[start..].starts_with('-') && out[start + 1..].bytes().all(|b| b == b'0' || b == b'.') {
        out.remove(start);
    }
}

/// Writes the log as CSV: the header, then one row per period with `t` at enough decimals for
/// the period, positions at `pos_decimals` (see [`decimals_for`]), commands at
/// max(6, pos_decimals) and voltages at 6. The same log gives the same bytes.
pub fn write(log: &SensorLog, pos_decimals: usize) -> String {
    let td = time_decimals(log.period_s);
    let cd = pos_decimals.max(6);
    let n = log.len();
    let mut out = String::with_capacity(32 + n * (12 + 36 * log.axes.len()));
    out.push('t');
    for a in &log.axes {
        for s in SIGNALS {
            let _ = write!(out, ",{}_{s}", a.name);
        }
    }
    out.push('\n');
    for k in 0..n {
        push_fixed(&mut out, log.t0 + k as f64 * log.period_s, td);
        for a in &log.axes {
            out.push(',');
            push_fixed(&mut out, a.cmd[k], cd);
            out.push(',');
            push_fixed(&mut out, a.pos[k], pos_decimals);
            out.push(',');
            push_fixed(&mut out, a.u[k], 6);
        }
        out.push('\n');
    }
    out
}

/// Where a column's values go.
#[derive(Clone, Copy)]
enum Column {
    Time,
    Signal { axis: usize, signal: usize },
}

/// Collects diagnostics, at most [`MAX_ERRORS`] of them plus a summary.
struct Errors {
    list: Vec<Diagnostic>,
    dropped: usize,
}

impl Errors {
    fn push(&mut self, d: Diagnostic) {
        if self.list.len() < MAX_ERRORS {
            self.list.push(d);
        } else {
            self.dropped += 1;
        }
    }
    fn finish(mut self, at: Span) -> Vec<Diagnostic> {
        if self.dropped > 0 {
            self.list.push(Diagnostic::error(at, format!("{} more errors in this log", self.dropped)));
        }
        self.list
    }
}

/// The fields of a line with their byte spans in the whole text.
fn fields(line: &str, line_start: usize) -> Vec<(&str, Span)> {
    let mut out = Vec::new();
    let mut start = 0;
    for part in line.split(',') {
        let lead = part.len() - part.trim_start().len();
        let text = part.trim();
        let s = line_start + start + lead;
        out.push((text, Span::new(s, s + text.len())));
        start += part.len() + 1;
    }
    out
}

/// Reads the header: which column is `t` and which is which axis's signal.
fn header(line: &str, line_start: usize, errors: &mut Errors) -> (Vec<Column>, Vec<String>) {
    let mut columns = Vec::new();
    let mut names: Vec<String> = Vec::new();
    let mut seen: Vec<&str> = Vec::new();
    let mut time = None;
    for (text, span) in fields(line, line_start) {
        if seen.contains(&text) {
            errors.push(Diagnostic::error(span, format!("column `{text}` appears twice in the header")));
        }
        seen.push(text);
        if text == "t" {
            time = Some(span);
            columns.push(Column::Time);
            continue;
        }
        let parsed = text
            .rsplit_once('_')
            .and_then(|(a, s)| Some((AXIS_ORDER.iter().position(|n| *n == a)?, SIGNALS.iter().position(|x| *x == s)?)));
        match parsed {
            Some((axis, signal)) => {
                let name = AXIS_ORDER[axis];
                let idx = names.iter().position(|n| n == name).unwrap_or_else(|| {
                    names.push(name.to_string());
                    names.len() - 1
                });
                columns.push(Column::Signal { axis: idx, signal });
            }
            None => {
                errors.push(
                    Diagnostic::error(span, format!("unknown column `{text}` in the sensor log header"))
                        .with_hint("columns are `t` and, per axis A (x, y, z), `A_cmd`, `A_pos` and `A_u`"),
                );
                columns.push(Column::Signal { axis: usize::MAX, signal: 0 });
            }
        }
    }
    let whole = Span::new(line_start, line_start + line.len());
    if time.is_none() {
        errors.push(Diagnostic::error(whole, "the sensor log header has no `t` column"));
    }
    for (i, name) in names.iter().enumerate() {
        let missing: Vec<String> = (0..3)
            .filter(|&s| {
                !columns.iter().any(|c| matches!(c, Column::Signal { axis, signal } if *axis == i && *signal == s))
            })
            .map(|s| format!("`{name}_{}`", SIGNALS[s]))
            .collect();
        if !missing.is_empty() {
            errors.push(Diagnostic::error(
                whole,
                format!(
                    "axis `{name}` is logged without {}: each axis needs its _cmd, _pos and _u",
                    missing.join(" and ")
                ),
            ));
        }
    }
    if names.is_empty() {
        errors.push(Diagnostic::error(whole, "the sensor log has no axis columns").with_hint("add x_cmd,x_pos,x_u"));
    }
    (columns, names)
}

/// Reads a sensor log. Every bad row is reported at its line (and at the bad field where
/// there is one), up to 20 of them.
pub fn parse(src: &str) -> Result<SensorLog, Vec<Diagnostic>> {
    let mut errors = Errors { list: Vec::new(), dropped: 0 };
    let mut lines = Vec::new();
    let mut start = 0;
    for raw in src.split_inclusive('\n') {
        let line = raw.trim_end_matches(['\n', '\r']);
        lines.push((line, start));
        start += raw.len();
    }
    let mut rows = lines.into_iter().filter(|(l, _)| !l.trim().is_empty());
    let Some((head, head_start)) = rows.next() else {
        return Err(vec![
            Diagnostic::error(Span::default(), "the sensor log is empty")
                .with_hint("a header line `t,x_cmd,x_pos,x_u` comes first"),
        ]);
    };
    let (columns, names) = header(head, head_start, &mut errors);
    let mut axes: Vec<LoggedAxis> =
        names.iter().map(|n| LoggedAxis { name: n.clone(), ..Default::default() }).collect();
    let mut times: Vec<f64> = Vec::new();
    let mut period: Option<f64> = None;
    let mut last_line = Span::new(head_start, head_start + head.len());
    for (line, line_start) in rows {
        let whole = Span::new(line_start, line_start + line.len());
        last_line = whole;
        let f = fields(line, line_start);
        if f.len() != columns.len() {
            let what = if f.len() < columns.len() { "short" } else { "long" };
            errors.push(Diagnostic::error(
                whole,
                format!("row is {what}: {} fields where the header has {}", f.len(), columns.len()),
            ));
            continue;
        }
        let mut values = Vec::with_capacity(f.len());
        let mut ok = true;
        for &(text, span) in &f {
            match text.parse::<f64>() {
                Ok(v) if v.is_finite() => values.push(v),
                _ => {
                    errors.push(Diagnostic::error(span, format!("`{text}` is not a number")));
                    ok = false;
                }
            }
        }
        if !ok {
            continue;
        }
        for (c, (&v, &(_, span))) in columns.iter().zip(values.iter().zip(&f)) {
            match *c {
                Column::Time => {
                    if let Some(&prev) = times.last() {
                        let dt = v - prev;
                        match period {
                            None if dt > 0.0 => period = Some(dt),
                            None => errors.push(Diagnostic::error(
                                span,
                                format!("time {v} does not follow the previous row's {prev}"),
                            )),
                            Some(p) if (dt - p).abs() > 1e-3 * p + 1e-9 => errors.push(
                                Diagnostic::error(span, format!("time {v} is off the constant period of {p} s"))
                                    .with_hint(format!(
                                        "the row before is at {prev} s; one row per period is expected"
                                    )),
                            ),
                            Some(_) => {}
                        }
                    }
                    times.push(v);
                }
                Column::Signal { axis, signal } if axis < axes.len() => {
                    let a = &mut axes[axis];
                    [&mut a.cmd, &mut a.pos, &mut a.u][signal].push(v);
                }
                Column::Signal { .. } => {}
            }
        }
    }
    if errors.list.is_empty() && times.len() < 2 {
        errors.push(Diagnostic::error(last_line, "the sensor log needs at least two rows to show its period"));
    }
    if !errors.list.is_empty() {
        return Err(errors.finish(last_line));
    }
    let n = times.len();
    // The period from the whole span: the rounding of the printed times does not add up.
    let period_s = (times[n - 1] - times[0]) / (n - 1) as f64;
    axes.sort_by_key(|a| AXIS_ORDER.iter().position(|n| *n == a.name));
    Ok(SensorLog { period_s, t0: times[0], axes })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::line_col_messages;

    /// Parses `src` and expects errors rendered as "LINE:COL: MESSAGE", one per error.
    fn check(src: &str, expected: &[&str]) {
        let got = parse(src).err().map_or_else(Vec::new, |d| line_col_messages(src, &d));
        assert_eq!(got, expected, "for\n{src}");
    }

    fn sample() -> SensorLog {
        SensorLog {
            period_s: 0.001,
            t0: 0.0,
            axes: vec![
                LoggedAxis {
                    name: "x".into(),
                    cmd: vec![1.0, 1.25, 1.5],
                    pos: vec![1.0, 1.0, 1.2],
                    u: vec![0.0, -3.5, 1e-7],
                },
                LoggedAxis {
                    name: "y".into(),
                    cmd: vec![0.0, -0.1, -0.2],
                    pos: vec![0.0, -0.0, -0.1],
                    u: vec![0.0, 2.0, 4.0],
                },
            ],
        }
    }

    #[test]
    fn writes_fixed_decimals() {
        assert_eq!(
            write(&sample(), 4),
            "t,x_cmd,x_pos,x_u,y_cmd,y_pos,y_u\n\
             0.000,1.000000,1.0000,0.000000,0.000000,0.0000,0.000000\n\
             0.001,1.250000,1.0000,-3.500000,-0.100000,0.0000,2.000000\n\
             0.002,1.500000,1.2000,0.000000,-0.200000,-0.1000,4.000000\n"
        );
    }

    #[test]
    fn round_trips() {
        let log = sample();
        let back = parse(&write(&log, 4)).unwrap();
        assert_eq!(back.axes.len(), 2);
        assert!((back.period_s - 0.001).abs() < 1e-15);
        assert_eq!(back.axes[0].cmd, log.axes[0].cmd);
        assert_eq!(back.axes[1].pos, vec![0.0, 0.0, -0.1]);
        assert_eq!(back.axes[0].u, vec![0.0, -3.5, 0.0]);
    }

    #[test]
    fn columns_in_any_order_and_any_axes() {
        let log = parse("y_u,t,y_pos,y_cmd\r\n1,0.5,2,3\r\n4,0.501,5,6\r\n\n").unwrap();
        assert_eq!(log.t0, 0.5);
        assert_eq!(log.axes.len(), 1);
        assert_eq!(
            log.axes[0],
            LoggedAxis { name: "y".into(), cmd: vec![3.0, 6.0], pos: vec![2.0, 5.0], u: vec![1.0, 4.0] }
        );
        let log = parse("t,z_cmd,z_pos,z_u,x_cmd,x_pos,x_u\n0,1,2,3,4,5,6\n0.001,1,2,3,4,5,6\n").unwrap();
        assert_eq!(log.axes.iter().map(|a| a.name.as_str()).collect::<Vec<_>>(), ["x", "z"]);
    }

    #[test]
    fn decimals() {
        assert_eq!(decimals_for(0.0001), 4);
        assert_eq!(decimals_for(0.001), 4);
        assert_eq!(decimals_for(0.00025), 5);
        assert_eq!(decimals_for(1e-6), 6);
        assert_eq!(time_decimals(0.001), 3);
        assert_eq!(time_decimals(0.0005), 4);
        assert_eq!(time_decimals(0.000125), 6);
    }

    #[test]
    fn bad_logs() {
        check("", &["1:1: the sensor log is empty"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n", &["2:1: the sensor log needs at least two rows to show its period"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1,2\n", &["3:1: row is short: 3 fields where the header has 4"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1,2,3,4\n", &["3:1: row is long: 5 fields where the header has 4"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1, 2x ,3\n", &["3:10: `2x` is not a number"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1,,3\n", &["3:9: `` is not a number"]);
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1,nan,3\n", &["3:9: `nan` is not a number"]);
        check(
            "t,x_cmd,x_pos,x_u\n0,1,2,3\n0.001,1,2,3\n0.003,1,2,3\n0.004,1,2,3\n",
            &["4:1: time 0.003 is off the constant period of 0.001 s"],
        );
        check("t,x_cmd,x_pos,x_u\n0,1,2,3\n0,1,2,3\n", &["3:1: time 0 does not follow the previous row's 0"]);
        check(
            "t,x_cmd,x_u\n0,1,3\n0.001,1,3\n",
            &["1:1: axis `x` is logged without `x_pos`: each axis needs its _cmd, _pos and _u"],
        );
        check(
            "t,x_cmd,x_poss,x_u\n0,1,2,3\n0.001,1,2,3\n",
            &[
                "1:9: unknown column `x_poss` in the sensor log header",
                "1:1: axis `x` is logged without `x_pos`: each axis needs its _cmd, _pos and _u",
            ],
        );
        check("x_cmd,x_pos,x_u\n1,2,3\n1,2,3\n", &["1:1: the sensor log header has no `t` column"]);
        check("t,x_cmd,x_pos,x_u,x_u\n0,1,2,3,3\n0.001,1,2,3,3\n", &["1:19: column `x_u` appears twice in the header"]);
        check("t\n0\n0.001\n", &["1:1: the sensor log has no axis columns"]);
    }

    #[test]
    fn many_errors_are_summarised() {
        let mut src = String::from("t,x_cmd,x_pos,x_u\n");
        for _ in 0..30 {
            src.push_str("0,1,2\n");
        }
        let d = parse(&src).unwrap_err();
        assert_eq!(d.len(), MAX_ERRORS + 1);
        assert_eq!(d[MAX_ERRORS].message, "10 more errors in this log");
    }
}
