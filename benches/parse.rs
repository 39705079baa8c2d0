//! Benchmark of the front end (parse + interpret) on the largest program of the shared
//! corpus, reported as throughput in bytes per second (criterion prints MB/s... as MiB/s).

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use gcode_reshape::interp::{self, Options};
use gcode_reshape::syntax;

const LARGEST: &str =
    concat!(env!("CARGO_MANIFEST_DIR"), "/../shared/corpus/gcode-rs/tests/data/makerblock_tinycnc.gcode");

fn bench(c: &mut Criterion) {
    let Ok(src) = std::fs::read_to_string(LARGEST) else {
        println!("note: {LARGEST} is absent; nothing to benchmark");
        return;
    };
    let mut g = c.benchmark_group("front_end");
    g.throughput(Throughput::Bytes(src.len() as u64));
    g.bench_function("parse", |b| b.iter(|| syntax::parse(std::hint::black_box(&src))));
    g.bench_function("parse+interpret", |b| {
        b.iter(|| {
            let (program, _) = syntax::parse(std::hint::black_box(&src));
            interp::interpret(&program, &src, &Options::default())
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
