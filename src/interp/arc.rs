//! G2/G3 arcs: the centre from IJK or R, LinuxCNC's radius tolerance on the end point, the
//! sweep with P turns, as a `geometry::Arc` (a helix along the plane's third axis).

use std::f64::consts::{PI, TAU};

use crate::geometry::{Arc, Plane, Vec3};

/// Minimum radius (LinuxCNC RADIUS_TOLERANCE): 0.00005 in, in mm.
pub const RADIUS_TOLERANCE_MM: f64 = 0.00005 * 25.4;

/// How the centre is given.
pub enum Centre {
    /// IJK offsets in the plane (u, v), mm; `absolute` for G90.1.
    Offsets { u: f64, v: f64, absolute: bool },
    /// R word, mm; negative for more than half a turn.
    Radius(f64),
}

/// Everything needed to build one arc, in mm.
pub struct ArcInput {
    pub plane: Plane,
    pub clockwise: bool,
    pub start: Vec3,
    pub end: Vec3,
    pub centre: Centre,
    pub turns: u32,
    /// G20 in force: tolerances and messages in inches.
    pub inch: bool,
}

fn axis_letters(plane: Plane) -> (char, char) {
    match plane {
        Plane::XY => ('X', 'Y'),
        Plane::ZX => ('Z', 'X'),
        Plane::YZ => ('Y', 'Z'),
    }
}

/// C's `%.4g`, as LinuxCNC prints abs_err.
pub fn fmt_g4(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let e = x.abs().log10().floor() as i32;
    if !(-4..4).contains(&e) {
        return format!("{x:.3e}");
    }
    let decimals = (3 - e).max(0) as usize;
    let s = format!("{x:.decimals$}");
    if s.contains('.') { s.trim_end_matches('0').trim_end_matches('.').to_string() } else { s }
}

/// LinuxCNC's centre-format tolerance on the radii to the start and to the end (mm) of an arc
/// written in inches (`inch`) or in mm (tests/interp/bad/README.arc-radius-tolerance): the
/// inch tolerance is 2.54 times the mm one, so an inch arc may be beyond the mm one.
pub fn radii_agree(r0: f64, r1: f64, inch: bool) -> bool {
    let t_abs =
        if inch { 2.0 * 0.001 * std::f64::consts::SQRT_2 * 25.4 } else { 2.0 * 0.01 * std::f64::consts::SQRT_2 };
    let t_rel = 0.001;
    let abs_err = (r0 - r1).abs();
    let rel_err = abs_err / r0.max(r1);
    !(abs_err > 100.0 * t_abs || (abs_err > t_abs && rel_err > t_rel))
}

/// Builds the arc or returns LinuxCNC's message for why it cannot be made.
pub fn make_arc(a: &ArcInput) -> Result<Arc, String> {
    let (iu, iv, _) = a.plane.axes();
    let (su, sv) = (a.start[iu], a.start[iv]);
    let (eu, ev) = (a.end[iu], a.end[iv]);
    let scale = if a.inch { 25.4 } else { 1.0 };
    let (cu, cv) = match a.centre {
        Centre::Offsets { u, v, absolute } => {
            if absolute {
                (u, v)
            } else {
                (su + u, sv + v)
            }
        }
        Centre::Radius(r) => centre_from_radius(a, su, sv, eu, ev, r, scale)?,
    };
    let r0 = (su - cu).hypot(sv - cv);
    let r1 = (eu - cu).hypot(ev - cv);
    let (la, lb) = axis_letters(a.plane);
    let p = |x: f64| x / scale;
    let points = format!(
        "start=({la}{:.4},{lb}{:.4}) center=({la}{:.4},{lb}{:.4}) end=({la}{:.4},{lb}{:.4}) r1={:.4} r2={:.4}",
        p(su),
        p(sv),
        p(cu),
        p(cv),
        p(eu),
        p(ev),
        p(r0),
        p(r1)
    );
    if r0 < RADIUS_TOLERANCE_MM || r1 < RADIUS_TOLERANCE_MM {
        return Err(format!("Zero-radius arc: {points}"));
    }
    if let Centre::Offsets { .. } = a.centre {
        let abs_err = (r0 - r1).abs();
        let rel_err = abs_err / r0.max(r1);
        if !radii_agree(r0, r1, a.inch) {
            return Err(format!(
                "Radius to end of arc differs from radius to start: {points} abs_err={} rel_err={:.4}%",
                fmt_g4(p(abs_err)),
                rel_err * 100.0
            ));
        }
    }
    let theta0 = (sv - cv).atan2(su - cu);
    let mut theta1 = (ev - cv).atan2(eu - cu);
    let extra = TAU * (a.turns.saturating_sub(1)) as f64;
    let sweep = if a.clockwise {
        if theta1 >= theta0 {
            theta1 -= TAU;
        }
        theta1 - theta0 - extra
    } else {
        if theta1 <= theta0 {
            theta1 += TAU;
        }
        theta1 - theta0 + extra
    };
    Ok(Arc { plane: a.plane, center: [cu, cv], r0, r1, theta0, sweep, start: a.start, end: a.end })
}

/// LinuxCNC's arc_data_r: the centre on the perpendicular bisector of the chord, on the side
/// the direction and the sign of R choose.
fn centre_from_radius(
    a: &ArcInput,
    su: f64,
    sv: f64,
    eu: f64,
    ev: f64,
    r: f64,
    scale: f64,
) -> Result<(f64, f64), String> {
    if eu == su && ev == sv {
        return Err("Current point same as end point of arc".into());
    }
    let abs_r = r.abs();
    let (mu, mv) = ((eu + su) / 2.0, (ev + sv) / 2.0);
    let mut half = (mu - eu).hypot(mv - ev);
    if half - abs_r > RADIUS_TOLERANCE_MM {
        return Err(format!(
            "Arc radius too small to reach end point: R{} is less than half the chord ({:.4})",
            fmt_g4(r / scale),
            half / scale
        ));
    }
    if abs_r == 0.0 || half / abs_r > 1.0 - 1e-12 {
        half = abs_r;
    }
    let dir = (ev - sv).atan2(eu - su);
    let theta = if (a.clockwise && r > 0.0) || (!a.clockwise && r < 0.0) { dir - PI / 2.0 } else { dir + PI / 2.0 };
    let offset = if abs_r == 0.0 { 0.0 } else { abs_r * (half / abs_r).asin().cos() };
    Ok((mu + offset * theta.cos(), mv + offset * theta.sin()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arc(clockwise: bool, end: [f64; 3], centre: Centre, inch: bool) -> Result<Arc, String> {
        make_arc(&ArcInput {
            plane: Plane::XY,
            clockwise,
            start: Vec3::zeros(),
            end: Vec3::new(end[0], end[1], end[2]),
            centre,
            turns: 1,
            inch,
        })
    }

    #[test]
    fn g4_format() {
        assert_eq!(fmt_g4(0.028571), "0.02857");
        assert_eq!(fmt_g4(3.0), "3");
        assert_eq!(fmt_g4(0.3), "0.3");
        assert_eq!(fmt_g4(2.85714), "2.857");
    }

    #[test]
    fn ijk_and_r() {
        let a = arc(true, [10.0, 0.0, 0.0], Centre::Offsets { u: 5.0, v: 0.0, absolute: false }, false).unwrap();
        assert!((a.sweep + PI).abs() < 1e-12, "{}", a.sweep);
        let full = arc(false, [0.0, 0.0, 0.0], Centre::Offsets { u: 5.0, v: 0.0, absolute: false }, false).unwrap();
        assert!((full.sweep - TAU).abs() < 1e-12);
        let r = arc(false, [10.0, 0.0, 0.0], Centre::Radius(5.0), false).unwrap();
        assert!((r.center[0] - 5.0).abs() < 1e-9 && r.center[1].abs() < 1e-9);
        let big = arc(false, [10.0, 0.0, 0.0], Centre::Radius(-10.0), false).unwrap();
        assert!(big.sweep > PI, "{}", big.sweep);
        let small = arc(false, [0.0, 10.0, 0.0], Centre::Radius(10.0), false).unwrap();
        assert!(small.sweep > 0.0 && small.sweep < PI);
        assert!(
            arc(false, [10.0, 0.0, 0.0], Centre::Radius(4.0), false).unwrap_err().starts_with("Arc radius too small")
        );
    }

    #[test]
    fn linuxcnc_tolerance() {
        let i = 25.0 - 0.0101 * 2f64.sqrt();
        let e = arc(true, [50.0, 0.0, 0.0], Centre::Offsets { u: i, v: 0.0, absolute: false }, false).unwrap_err();
        assert_eq!(
            e,
            "Radius to end of arc differs from radius to start: start=(X0.0000,Y0.0000) center=(X24.9857,Y0.0000) end=(X50.0000,Y0.0000) r1=24.9857 r2=25.0143 abs_err=0.02857 rel_err=0.1142%"
        );
        let ok = 25.0 - 0.0099 * 2f64.sqrt();
        assert!(arc(true, [50.0, 0.0, 0.0], Centre::Offsets { u: ok, v: 0.0, absolute: false }, false).is_ok());
        let big = 3000.0 + 100.0 * 0.0101 * 2f64.sqrt();
        assert!(arc(true, [6000.0, 0.0, 0.0], Centre::Offsets { u: big, v: 0.0, absolute: false }, false).is_err());
    }
}
