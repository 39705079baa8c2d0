//! A CAM finishing raster for the benches: zigzag rows of 0.1 mm G1 steps over a wavy surface,
//! in depth passes separated by a retract (each pass is one motion section). Generated, not
//! stored: 120,000 steps are some 3 MB of text.

use std::fmt::Write as _;

/// Steps along a row, and steps of the 0.5 mm stepover between rows.
const ROW_STEPS: usize = 595;
const OVER_STEPS: usize = 5;
const STEP_MM: f64 = 0.1;

/// The raster with `passes` depth passes of `rows` rows each: `passes * rows * 600` G1 steps
/// of 0.1 mm (the Z wave makes a step slightly longer), F9000.
pub fn program(passes: usize, rows: usize) -> String {
    program_at(passes, rows, 9000.0)
}

/// [`program`] at the feed `feed_mm_min` along the rows.
pub fn program_at(passes: usize, rows: usize, feed_mm_min: f64) -> String {
    let mut s = String::with_capacity(passes * rows * 600 * 32 + 256);
    s.push_str("%\n(cam raster: 0.1 mm G1 steps, zigzag rows over a wavy surface)\n");
    s.push_str("G21 G90 G17 G94\nT1 M6\nS12000 M3\nG0 X0 Y0 Z5\n");
    let z = |depth: f64, x: f64, y: f64| {
        let tau = std::f64::consts::TAU;
        depth + 0.3 * (tau * x / 10.0).sin() * (tau * y / 15.0).cos()
    };
    for pass in 0..passes {
        let depth = -0.5 * (pass + 1) as f64;
        let _ = writeln!(s, "(pass {})\nG0 X0 Y0 Z1", pass + 1);
        let _ = writeln!(s, "G1 Z{:.4} F600", z(depth, 0.0, 0.0));
        let _ = writeln!(s, "F{feed_mm_min}");
        let (mut x, mut y) = (0.0f64, 0.0f64);
        for row in 0..rows {
            let dir = if row % 2 == 0 { 1.0 } else { -1.0 };
            for _ in 0..ROW_STEPS {
                x += dir * STEP_MM;
                let _ = writeln!(s, "G1 X{x:.4} Y{y:.4} Z{:.4}", z(depth, x, y));
            }
            for _ in 0..OVER_STEPS {
                y += STEP_MM;
                let _ = writeln!(s, "G1 X{x:.4} Y{y:.4} Z{:.4}", z(depth, x, y));
            }
        }
        s.push_str("G0 Z5\n");
    }
    s.push_str("M5\nM30\n%\n");
    s
}
