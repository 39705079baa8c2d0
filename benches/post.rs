//! Benchmarks of `post` (criterion), stage by stage and end to end, on the butterfly
//! (samples/butterfly.nc, one NURBS, paper-test1) and on a CAM raster of 120,000 G1 steps of
//! 0.1 mm in four depth passes (benches/raster.rs, machines/cam-3axis.toml, blended corners).
//! Throughput is in dense samples (periods) per second for every stage but the front end
//! (bytes of program text). Also the reshaper alone: `reshape_axis` on a reversal-rich,
//! time-optimal-like axis motion (150 mm/s, 3000 mm/s^2, 1 ms), both methods, Test 1 machine
//! with its Stribeck friction as the learned one, and the exact method with the shipped
//! profile's trained SNN.
//!
//! `cargo bench --bench post -- --warm-up-time 1 --measurement-time 3`.
//! `GCODE_RESHAPE_RASTER=FILE cargo bench --bench post` writes the raster program to FILE and
//! runs nothing (for timing the binary on it); with `GCODE_RESHAPE_RASTER_PASSES=1` the same
//! 120,000 steps are one section (no retract between depth passes), and with
//! `GCODE_RESHAPE_RASTER_FEED=3000` the rows run at F3000 instead of F9000.

use std::hint::black_box;

use criterion::{Criterion, Throughput, criterion_group};
use gcode_reshape::emit::{self, Dense};
use gcode_reshape::interp::{self, Item, Section};
use gcode_reshape::machine::{self, Profile};
use gcode_reshape::pipeline::front_end;
use gcode_reshape::pipeline::post::{Keep, PostOptions, post_with};
use gcode_reshape::plan::{Trajectory, plan_section};
use gcode_reshape::reshape::{AxisDrive, Method, merge_axes, reshape_axis};
use gcode_reshape::servo::{AxisModel, Friction, Stribeck};

mod raster;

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

/// A job to bench: its name, text and profile.
struct Job {
    name: &'static str,
    src: String,
    profile: Profile,
}

fn jobs() -> Vec<Job> {
    let profile = |text: &str| machine::load(text).expect("shipped profile");
    vec![
        Job {
            name: "butterfly",
            src: include_str!("../samples/butterfly.nc").to_string(),
            profile: profile(include_str!("../machines/paper-test1.toml")),
        },
        Job {
            name: "raster-120k",
            src: raster::program(4, 50),
            profile: profile(include_str!("../machines/cam-3axis.toml")),
        },
    ]
}

fn sections(items: &[Item]) -> Vec<&Section> {
    items.iter().filter_map(|i| if let Item::Section(s) = i { Some(s) } else { None }).collect()
}

/// The reshaped command of a section with the profile's trained friction, axis by axis.
fn reshape(t: &Trajectory, profile: &Profile) -> Vec<[f64; gcode_reshape::AXES]> {
    let moved = t.moved_axes();
    let cols: Vec<Vec<f64>> = (0..gcode_reshape::AXES)
        .map(|a| {
            let x = t.axis(a);
            match (&profile.axes[a], moved[a]) {
                (Some(ax), true) => {
                    let friction: &(dyn Friction + Sync) = ax.friction.as_ref().expect("trained profile");
                    reshape_axis(&x, t.period_s, &AxisDrive { model: ax.model, friction }, Method::Exact)
                }
                _ => x,
            }
        })
        .collect();
    merge_axes(&cols)
}

fn stages(c: &mut Criterion) {
    let interp_options = interp::Options::default();
    for job in jobs() {
        let (toolpath, _) = front_end(&job.src, &interp_options);
        let limits = job.profile.limits();
        let secs = sections(&toolpath.items);
        let plans: Vec<Trajectory> = secs.iter().map(|s| plan_section(s, &limits).expect("plans")).collect();
        let samples: usize = plans.iter().map(|t| t.points.len()).sum();
        let commands: Vec<_> = plans.iter().map(|t| reshape(t, &job.profile)).collect();
        let written: usize = commands.iter().map(Vec::len).sum();
        let mut g = c.benchmark_group(format!("post/{}", job.name));
        if job.src.len() > 1_000_000 {
            g.sample_size(10);
        }
        g.throughput(Throughput::Bytes(job.src.len() as u64));
        g.bench_function("parse+interpret", |b| b.iter(|| front_end(black_box(&job.src), &interp_options)));
        g.throughput(Throughput::Elements(samples as u64));
        g.bench_function("plan", |b| {
            b.iter(|| secs.iter().map(|s| plan_section(black_box(s), &limits).expect("plans")).collect::<Vec<_>>())
        });
        g.bench_function("reshape", |b| {
            b.iter(|| plans.iter().map(|t| reshape(black_box(t), &job.profile)).collect::<Vec<_>>())
        });
        g.throughput(Throughput::Elements(written as u64));
        let format = emit::Format {
            machine: job.profile.name.clone(),
            period_ms: job.profile.period_ms,
            decimals: job.profile.decimals,
        };
        let dense: Vec<Dense> = commands
            .iter()
            .zip(&plans)
            .map(|(c, t)| Dense { command: c, move_end_sample: &t.move_end_sample })
            .collect();
        g.bench_function("emit", |b| b.iter(|| emit::program(black_box(&toolpath), &dense, &format)));
        let options = PostOptions::default();
        g.bench_function("post", |b| {
            b.iter(|| post_with(black_box(&job.src), &job.profile, &options, Keep::Nothing, &mut |_, _| {}).unwrap())
        });
        g.finish();
    }
}

fn reshape_axis_bench(c: &mut Criterion) {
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

criterion_group!(benches, stages, reshape_axis_bench);

fn main() {
    if let Some(path) = std::env::var_os("GCODE_RESHAPE_RASTER") {
        // GCODE_RESHAPE_RASTER_PASSES=1: the same 120,000 steps as one section of 200 rows.
        let passes = std::env::var("GCODE_RESHAPE_RASTER_PASSES").ok().and_then(|p| p.parse().ok()).unwrap_or(4);
        let passes: usize = if passes == 1 { 1 } else { 4 };
        // GCODE_RESHAPE_RASTER_FEED=3000: the rows at F3000 (one pass: issue #15's raster, a
        // 240 s section of about 246,000 samples).
        let feed = std::env::var("GCODE_RESHAPE_RASTER_FEED").ok().and_then(|f| f.parse().ok()).unwrap_or(9000.0);
        std::fs::write(&path, raster::program_at(passes, 200 / passes, feed)).expect("writes the raster program");
        return;
    }
    benches();
    Criterion::default().configure_from_args().final_summary();
}
