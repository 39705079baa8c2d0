//! Profiles good and bad: each rejection at its key's line and column.

use super::*;
use crate::diag::line_col_messages;

/// The Test 1 profile without trained friction, fixed here so that line numbers stay put.
const GOOD: &str = r#"# The seed paper's Test 1 machine (Guo, Zhang, Gao, Tables 1 and 2): J 0.003, B 0.006.
# The Stribeck speed ws = 1000 rad/s is not given by the paper. The z axis is not in the
# paper either: it is given the same drive so that 3-axis samples post-process.
name = "paper-test1"
period_ms = 1.0
feed_max_mm_s = 150.0
chord_error_mm = 0.001
corner_tolerance_mm = 0.0
decimals = 4

[axes.x]
vel_max_mm_s = 150.0
acc_max_mm_s2 = 3000.0
ka = 5.0
kt = 2.0
rg = 0.005
J = 0.003
B = 0.006
kp = 1000.0
ki = 1000.0
kd = 10.0

[axes.x.plant]
fc = 500.0
fs = 100.0
fv = 0.05
ws = 1000.0
encoder_mm = 0.0001

[axes.y]
vel_max_mm_s = 150.0
acc_max_mm_s2 = 3000.0
ka = 5.0
kt = 2.0
rg = 0.005
J = 0.003
B = 0.006
kp = 1000.0
ki = 1000.0
kd = 10.0

[axes.y.plant]
fc = 500.0
fs = 100.0
fv = 0.05
ws = 1000.0
encoder_mm = 0.0001

[axes.z]
vel_max_mm_s = 150.0
acc_max_mm_s2 = 3000.0
ka = 5.0
kt = 2.0
rg = 0.005
J = 0.003
B = 0.006
kp = 1000.0
ki = 1000.0
kd = 10.0

[axes.z.plant]
fc = 500.0
fs = 100.0
fv = 0.05
ws = 1000.0
encoder_mm = 0.0001
"#;

/// Loads `src` and expects its errors rendered "LINE:COL: MESSAGE", in order.
fn check(src: &str, expected: &[&str]) {
    let got = load(src).err().map_or_else(Vec::new, |d| line_col_messages(src, &d));
    assert_eq!(got, expected);
}

/// The good profile with the first `from` replaced by `to`.
fn edit(from: &str, to: &str) -> String {
    assert!(GOOD.contains(from), "{from}");
    GOOD.replacen(from, to, 1)
}

#[test]
fn shipped_profiles_load() {
    for src in [GOOD, include_str!("../../machines/paper-test1.toml"), include_str!("../../machines/paper-test2.toml")]
    {
        let p = load(src).unwrap();
        assert_eq!(p.period_s(), 0.001);
        for ax in p.axes.iter() {
            let ax = ax.as_ref().unwrap();
            assert_eq!(ax.model.kp, 1000.0);
            assert_eq!(ax.plant.unwrap().stribeck.fc, 500.0);
            assert_eq!(ax.plant.unwrap().encoder_mm, 0.0001);
        }
    }
    let p = load(GOOD).unwrap();
    assert_eq!(p.axes[0].as_ref().unwrap().model.J, 0.003);
    assert_eq!(p.limits().acc_max_mm_s2, [3000.0; 3]);
}

#[test]
fn unknown_and_missing_keys() {
    check(
        &edit("kp = 1000.0", "kpp = 1000.0"),
        &[
            "19:1: unknown field `kpp`, expected one of `vel_max_mm_s`, `acc_max_mm_s2`, `jerk_max_mm_s3`, `travel_mm`, `ka`, `kt`, `rg`, `J`, `B`, `kp`, `ki`, `kd`, `plant`, `friction`",
        ],
    );
    check(
        &edit("fc = 500.0", "fcc = 500.0"),
        &["24:1: unknown field `fcc`, expected one of `fc`, `fs`, `fv`, `ws`, `encoder_mm`"],
    );
    check(
        &edit("decimals = 4\n", "decimals = 4\nspeed = 3\n"),
        &[
            "10:1: unknown field `speed`, expected one of `name`, `period_ms`, `feed_max_mm_s`, `chord_error_mm`, `corner_tolerance_mm`, `decimals`, `dialect`, `max_iterations`, `tool_table`, `job_motion_max_s`, `job_samples_max`, `job_section_samples_max`, `job_output_max_mb`, `axes`",
        ],
    );
    check(&edit("kp = 1000.0\n", ""), &["11:1: missing field `kp`"]);
    check(&edit("ws = 1000.0\n", ""), &["23:1: missing field `ws`"]);
    check(&edit("J = 0.003", "J = \"a\""), &["17:5: invalid type: string \"a\", expected f64"]);
    check(&edit("decimals = 4", "decimals = 4.5"), &["9:12: invalid type: floating point `4.5`, expected i64"]);
    check(&edit("[axes.z]", "[axes.q]"), &["61:7: missing field `vel_max_mm_s`"]);
}

#[test]
fn non_positive_values() {
    check(&edit("J = 0.003", "J = 0.0"), &["17:1: `J` must be a positive number, found 0"]);
    check(&edit("rg = 0.005", "rg = -0.005"), &["16:1: `rg` must be a positive number, found -0.005"]);
    check(&edit("ka = 5.0", "ka = 0"), &["14:1: `ka` must be a positive number, found 0"]);
    check(&edit("kt = 2.0", "  kt   =   -2"), &["15:3: `kt` must be a positive number, found -2"]);
    check(&edit("B = 0.006", "B = -1"), &["18:1: `B` must be zero or positive, found -1"]);
    check(
        &edit("vel_max_mm_s = 150.0", "vel_max_mm_s = 0"),
        &["12:1: `vel_max_mm_s` must be a positive number, found 0"],
    );
    check(
        &edit("acc_max_mm_s2 = 3000.0", "acc_max_mm_s2 = -3"),
        &["13:1: `acc_max_mm_s2` must be a positive number, found -3"],
    );
    check(
        &edit("feed_max_mm_s = 150.0", "feed_max_mm_s = 0.0"),
        &["6:1: `feed_max_mm_s` must be a positive number, found 0"],
    );
    check(&edit("period_ms = 1.0", "period_ms = nan"), &["5:1: `period_ms` must be a positive number, found NaN"]);
    check(&edit("ws = 1000.0", "ws = 0.0"), &["27:1: `ws` must be a positive number, found 0"]);
    check(
        &edit("encoder_mm = 0.0001", "encoder_mm = -1e-4"),
        &["28:1: `encoder_mm` must be zero or positive, found -0.0001"],
    );
    check(&edit("decimals = 4", "decimals = 12"), &["9:1: `decimals` must be 0 to 9, found 12"]);
    // Every error at once.
    check(
        &edit("J = 0.003", "J = 0.0").replacen("rg = 0.005", "rg = 0", 2),
        &[
            "16:1: `rg` must be a positive number, found 0",
            "17:1: `J` must be a positive number, found 0",
            "35:1: `rg` must be a positive number, found 0",
        ],
    );
}

#[test]
fn unstable_gains() {
    let hint = "the roots of kd s^2 + kp s + ki must lie in the left half plane: kp > 0, ki >= 0, kd >= 0";
    // ki = 0: a PD drive, reshaped like the others.
    check(&edit("ki = 1000.0", "ki = 0.0"), &[]);
    check(
        &edit("ki = 1000.0", "ki = -10.0"),
        &["20:1: PID gains kp 1000, ki -10, kd 10 make the inverse unstable: a root at s = 0.009999"],
    );
    check(
        &edit("kp = 1000.0", "kp = -1.0"),
        &["19:1: PID gains kp -1, ki 1000, kd 10 make the inverse unstable: complex roots with real part 0.050000"],
    );
    check(
        &edit("kd = 10.0", "kd = -1.0"),
        &[
            "21:1: PID gains kp 1000, ki 1000, kd -1 make the inverse unstable: kd < 0 gives a root in the right half plane",
        ],
    );
    let d = load(&edit("ki = 1000.0", "ki = -10.0")).unwrap_err();
    assert_eq!(d[0].hints, [hint]);
    // kd = 0 is a first-order inverse, fine with kp, ki > 0.
    check(&edit("kd = 10.0", "kd = 0.0"), &[]);
    // Stable inverse, unstable loop: Routh (B + K kd) K kp <= J K ki.
    check(
        &edit("ki = 1000.0", "ki = 1e7"),
        &[
            "21:1: the closed loop J s^3 + (B + K kd) s^2 + K kp s + K ki is unstable: (B + K kd) K kp = 25.3 <= J K ki = 1500",
        ],
    );
}

#[test]
fn axes() {
    check(
        &GOOD[..GOOD.find("[axes.x]").unwrap()].replace("decimals = 4", "decimals = 4\naxes = {}"),
        &["10:8: the profile has no axis"],
    );
    let only_x = &GOOD[..GOOD.find("[axes.y]").unwrap()];
    let p = load(only_x).unwrap();
    assert!(p.axes[0].is_some() && p.axes[1].is_none() && p.axes[2].is_none());
    let no_plant = only_x.replace("[axes.x.plant]", "").replacen(
        "fc = 500.0\nfs = 100.0\nfv = 0.05\nws = 1000.0\nencoder_mm = 0.0001\n",
        "",
        1,
    );
    assert!(load(&no_plant).unwrap().axes[0].as_ref().unwrap().plant.is_none());
    check(&format!("{only_x}\n[axes.a]\nvel_max_mm_s = 1\n"), &["31:1: missing field `acc_max_mm_s2`"]);
    check(
        &edit("[axes.x]\nvel_max_mm_s = 150.0\n", "[axes.x]\nvel_max_mm_s = 150.0\ntravel_mm = [5.0, -5.0]\n"),
        &["13:1: `travel_mm` must be [min, max] with min < max, found [5, -5]"],
    );
}

#[test]
fn jerk_limits_reach_the_planner() {
    let with = |v: &str| edit("acc_max_mm_s2 = 3000.0\n", &format!("acc_max_mm_s2 = 3000.0\njerk_max_mm_s3 = {v}\n"));
    let p = load(&with("1e5")).unwrap();
    assert_eq!(p.axes[0].as_ref().unwrap().jerk_max_mm_s3, Some(1e5));
    assert_eq!(p.limits().jerk_max_mm_s3, [Some(1e5), None, None]);
    assert_eq!(load(GOOD).unwrap().limits().jerk_max_mm_s3, [None; 3]);
    check(&with("0.0"), &["14:1: `jerk_max_mm_s3` must be a positive number, found 0"]);
    check(&with("-2e5"), &["14:1: `jerk_max_mm_s3` must be a positive number, found -200000"]);
    check(&with("inf"), &["14:1: `jerk_max_mm_s3` must be a positive number, found inf"]);
    check(&with("nan"), &["14:1: `jerk_max_mm_s3` must be a positive number, found NaN"]);
    check(&with("\"fast\""), &["14:18: invalid type: string \"fast\", expected f64"]);
}
