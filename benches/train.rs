//! Benchmark of the train stage (criterion): one axis of a 60 s excitation log of the paper's
//! Test 1 machine (0.1 um encoder), from the parsed log to the trained SNN (goal: under 2 s).

use criterion::{Criterion, criterion_group, criterion_main};
use gcode_reshape::machine;
use gcode_reshape::pipeline::train::{TrainOptions, train};
use gcode_reshape::servo::Stribeck;
use gcode_reshape::snn::synth;

fn bench(c: &mut Criterion) {
    let src = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/machines/paper-test1.toml")).unwrap();
    let profile = machine::load(&src).unwrap();
    let model = profile.axes[0].as_ref().unwrap().model;
    let truth = Stribeck { fc: 500.0, fs: 100.0, fv: 0.05, ws: 1000.0 };
    let mut log = synth::excitation_log(60.0, &model, &truth, 1e-4, 150.0, 3000.0);
    log.axes.truncate(1);
    let mut group = c.benchmark_group("train");
    group.sample_size(10);
    group.bench_function("one axis, 60 s log", |b| {
        b.iter(|| train(&src, &profile, &log, &TrainOptions::default()).unwrap())
    });
    let identify = TrainOptions { identify_dynamics: true, ..TrainOptions::default() };
    group.bench_function("one axis, 60 s log, --identify-dynamics", |b| {
        b.iter(|| train(&src, &profile, &log, &identify).unwrap())
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
