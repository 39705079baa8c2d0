//! Benchmark of the plan stage (criterion): planning and sampling throughput in samples/s on
//! the butterfly (one NURBS, exact stop at its ends) and on a dense CAM raster of 0.1 mm G1
//! steps over a wavy surface with corner blending (0.01 mm).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gcode_reshape::diag::Span;
use gcode_reshape::geometry::{Curve, Line, Vec3};
use gcode_reshape::interp::{Feed, Move};
use gcode_reshape::plan::plan;

#[path = "../tests/planner/butterfly.rs"]
mod butterfly;

use butterfly::paper_limits as limits;

fn raster() -> Vec<Move> {
    let mut pts = Vec::new();
    for r in 0..20 {
        let y = r as f64 * 0.5;
        for i in 0..=500 {
            let i = if r % 2 == 0 { i } else { 500 - i };
            let x = i as f64 * 0.1;
            pts.push(Vec3::new(x, y, 0.5 * (x * 0.3).sin() * (y * 0.2).cos()));
        }
    }
    pts.windows(2)
        .map(|w| Move {
            curve: Curve::Line(Line { p0: w[0], p1: w[1] }),
            feed: Feed::Rate { mm_s: 150.0 },
            line: 1,
            span: Span::default(),
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let cases = [
        (
            "plan/butterfly",
            vec![Move {
                curve: Curve::Nurbs(butterfly::nurbs()),
                feed: Feed::Rate { mm_s: 150.0 },
                line: 1,
                span: Span::default(),
            }],
            limits(0.0),
        ),
        ("plan/raster-0.1mm-blended", raster(), limits(0.01)),
    ];
    for (name, moves, l) in &cases {
        // Each case starts where its first move starts.
        let start = moves[0].curve.start_point();
        let n = plan(start, moves, l).expect("plans").points.len();
        let mut g = c.benchmark_group(*name);
        g.throughput(Throughput::Elements(n as u64));
        g.bench_function("samples", |b| b.iter(|| plan(start, std::hint::black_box(moves), l).unwrap()));
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
