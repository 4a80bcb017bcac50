//! Firmware `step` per 1 ms tick: decode + E2E of the inbound frames, estimate, schedule, encode.
//! `cargo bench -p firmware --bench step`.
#![allow(missing_docs)]

mod fixture;
use criterion::{black_box, criterion_group, criterion_main, Criterion};
use firmware::Firmware;

fn bench(c: &mut Criterion) {
    let frames = fixture::cycle();
    let mut fw = Firmware::new(fixture::config());
    let mut k = 0usize;
    let mut now = 0u64;
    // Warm into Active.
    for _ in 0..fixture::CYCLE {
        fw.step(now, &frames[k % fixture::CYCLE]);
        k += 1;
        now += 1000;
    }
    assert_eq!(fw.state(), firmware::State::Active);
    c.bench_function("firmware_step_1ms", |b| {
        b.iter(|| {
            let out = fw.step(now, black_box(&frames[k % fixture::CYCLE]));
            k += 1;
            now += 1000;
            black_box(out)
        })
    });
    assert_eq!(fw.state(), firmware::State::Active);
}

criterion_group!(step, bench);
criterion_main!(step);
