//! Benchmark of the post stage (criterion). Reshape: samples per second of `reshape_axis` on
//! a reversal-rich, time-optimal-like axis motion (150 mm/s, 3000 mm/s^2, 1 ms), both
//! methods, Test 1 machine with its Stribeck friction as the learned one, and the exact method
//! with the shipped profile's trained SNN.

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gcode_reshape::reshape::{AxisDrive, Method, reshape_axis};
use gcode_reshape::servo::{AxisModel, Stribeck};

const DT: f64 = 1e-3;

/// Back-and-forth motion: full acceleration through each reversal, cruise at 150 mm/s.
fn motion(reversals: usize) -> Vec<f64> {
    let a = 3000.0;
    let mut pieces = vec![(a, 0.05)];
    for i in 0..reversals {
        let s = if i.is_multiple_of(2) { -1.0 } else { 1.0 };
        pieces.push((0.0, 0.05 + 0.0137 * (i % 5) as f64));
        pieces.push((s * a, 0.1));
    }
    pieces.push((0.0, 0.06));
    pieces.push((if reversals.is_multiple_of(2) { -a } else { a }, 0.05));
    let total: f64 = pieces.iter().map(|p| p.1).sum();
    let n = (total / DT).ceil() as usize + 1;
    (0..n)
        .map(|k| {
            let (mut t, mut x, mut v) = (k as f64 * DT, 0.0, 0.0);
            for &(a, d) in &pieces {
                let s = t.min(d);
                x += v * s + 0.5 * a * s * s;
                v += a * s;
                t -= s;
            }
            x
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let model = AxisModel { ka: 5.0, kt: 2.0, rg: 0.005, J: 0.003, B: 0.006, kp: 1000.0, ki: 1000.0, kd: 10.0 };
    let friction = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };
    let drive = AxisDrive { model, friction: &friction };
    let x = motion(40);
    let mut g = c.benchmark_group("post/reshape_axis");
    g.throughput(Throughput::Elements(x.len() as u64));
    for method in [Method::Exact, Method::Paper] {
        g.bench_function(format!("{method:?}"), |b| b.iter(|| reshape_axis(&x, DT, &drive, method)));
    }
    let profile = gcode_reshape::machine::load(include_str!("../machines/paper-test1.toml")).expect("shipped profile");
    if let Some(ax) = profile.axes[0].as_ref()
        && let Some(snn) = ax.friction.as_ref()
    {
        let drive = AxisDrive { model: ax.model, friction: snn };
        g.bench_function("Exact-SNN", |b| b.iter(|| reshape_axis(&x, DT, &drive, Method::Exact)));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
