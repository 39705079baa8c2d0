//! Benchmark of the digital twin: samples per second per axis with the default 20 RK4
//! sub-steps, on a 150 mm/s, 3000 mm/s^2 reversal motion with the Test 1 machine and its
//! Stribeck plant (stick-slip at every reversal), and without friction.
//!
//! `cargo bench --bench simulate -- --warm-up-time 1 --measurement-time 3`; criterion's
//! "thrpt" line is in samples/s (one axis).

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gcode_reshape::servo::{self, AxisModel, DEFAULT_SUBSTEPS, NoFriction, Stribeck};

/// x = A (1 - cos wt), A w = 150 mm/s, A w^2 = 3000 mm/s^2, sampled at 1 ms for 10 s.
fn reversal(n: usize) -> Vec<f64> {
    let w = 20.0;
    let a = 150.0 / w;
    (0..n).map(|k| a * (1.0 - (w * k as f64 * 1e-3).cos())).collect()
}

fn bench(c: &mut Criterion) {
    let m = AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 };
    let plant = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };
    let cmd = reversal(10_000);
    let mut g = c.benchmark_group("simulate");
    g.throughput(Throughput::Elements(cmd.len() as u64));
    g.bench_function("axis_stribeck_20_substeps", |b| {
        b.iter(|| servo::run_with(&m, &plant, black_box(&cmd), 1e-3, DEFAULT_SUBSTEPS))
    });
    g.bench_function("axis_stribeck_20_substeps_dyn", |b| {
        let f: &dyn servo::Friction = &plant;
        b.iter(|| servo::run(&m, f, black_box(&cmd), 1e-3, DEFAULT_SUBSTEPS))
    });
    g.bench_function("axis_frictionless_20_substeps", |b| {
        b.iter(|| servo::run_with(&m, &NoFriction, black_box(&cmd), 1e-3, DEFAULT_SUBSTEPS))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
