//! A friction model tabulated over the speeds of one section: the exact method evaluates
//! friction some fifty times a sample, and a trained network costs far more per call than a
//! table look-up. Two uniform grids per branch, a fine one near omega = 0 (where Stribeck
//! friction changes fastest) and a coarse one out to the section's top speed, with linear
//! interpolation; outside them the model itself answers.

use crate::servo::Friction;

/// Intervals of each grid.
const INTERVALS: usize = 1024;
/// The fine grid spans this fraction of the coarse one.
const FINE: f64 = 1.0 / 8.0;

struct Grid {
    lo: f64,
    inv_h: f64,
    /// Both branches, index `i + (INTERVALS + 1) * usize::from(dir > 0.0)`: one slice, so
    /// the look-up picks its branch by an offset rather than a branch.
    both: Vec<f64>,
}

impl Grid {
    fn new(f: &dyn Friction, half_width: f64) -> Grid {
        let h = 2.0 * half_width / INTERVALS as f64;
        let at = |i: usize| -half_width + i as f64 * h;
        Grid {
            lo: -half_width,
            inv_h: 1.0 / h,
            both: (0..=INTERVALS)
                .map(|i| f.torque_branch(at(i), -1.0))
                .chain((0..=INTERVALS).map(|i| f.torque_branch(at(i), 1.0)))
                .collect(),
        }
    }

    #[inline(always)]
    fn get(&self, omega: f64, dir: f64) -> Option<f64> {
        let s = (omega - self.lo) * self.inv_h;
        if !(0.0..INTERVALS as f64).contains(&s) {
            return None;
        }
        let i = s as usize;
        let t = s - i as f64;
        let v = &self.both[(INTERVALS + 1) * usize::from(dir > 0.0)..];
        let (a, b) = (v[i], v[i + 1]);
        Some(a + t * (b - a))
    }
}

/// `f` tabulated for |omega| up to `omega_max`.
pub(crate) struct Table<'a> {
    f: &'a dyn Friction,
    fine: Grid,
    coarse: Grid,
    breakaway: [f64; 2],
}

impl<'a> Table<'a> {
    pub(crate) fn new(f: &'a dyn Friction, omega_max: f64) -> Table<'a> {
        Table {
            f,
            fine: Grid::new(f, omega_max * FINE),
            coarse: Grid::new(f, omega_max),
            breakaway: [f.breakaway(-1.0), f.breakaway(1.0)],
        }
    }
}

impl Friction for Table<'_> {
    fn torque(&self, omega: f64) -> f64 {
        if omega == 0.0 { 0.0 } else { self.torque_branch(omega, omega.signum()) }
    }

    fn breakaway(&self, dir: f64) -> f64 {
        self.breakaway[usize::from(dir > 0.0)]
    }

    #[inline(always)]
    fn torque_branch(&self, omega: f64, dir: f64) -> f64 {
        match self.fine.get(omega, dir) {
            Some(t) => t,
            None => match self.coarse.get(omega, dir) {
                Some(t) => t,
                None => self.outside(omega, dir),
            },
        }
    }
}

impl Table<'_> {
    /// Beyond both grids: the model itself (rare; kept out of the model's inner loop).
    #[cold]
    #[inline(never)]
    fn outside(&self, omega: f64, dir: f64) -> f64 {
        self.f.torque_branch(omega, dir)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::servo::Stribeck;

    #[test]
    fn the_table_follows_stribeck_friction_within_a_hundredth_of_a_newton_metre() {
        let s = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };
        let t = Table::new(&s, 32000.0);
        for k in -4000..=4000 {
            let omega = k as f64 * 9.7;
            for dir in [-1.0, 1.0] {
                assert!((t.torque_branch(omega, dir) - s.torque_branch(omega, dir)).abs() < 0.01, "{omega} {dir}");
            }
        }
        assert_eq!(t.torque(0.0), 0.0);
        assert_eq!(t.torque(50000.0), s.torque(50000.0));
        assert_eq!(t.breakaway(1.0), 600.0);
    }
}
