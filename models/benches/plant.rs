//! Cost of the 1 kHz paths: one plant step per damper kind, one whole simulation tick, and the
//! road and comfort-filter steps on their own. `cargo bench -p models --bench plant`.

#![allow(missing_docs)] // criterion_group! generates undocumented items

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use models::comfort::ComfortFilter;
use models::road::RoadGenerator;
use models::{
    DamperModel, Params, PhaseLoads, Plant, RoadClass, SimConfig, Simulation, SpeedProfile,
};

fn benches(c: &mut Criterion) {
    let params = Params::default();
    let mut group = c.benchmark_group("tick_1ms");
    for (name, damper, loads) in [
        (
            "plant_step_hydraulic",
            DamperModel::Hydraulic(params.hydraulic),
            PhaseLoads::SHORT,
        ),
        (
            "plant_step_rec_short",
            DamperModel::Rec(params.rec),
            PhaseLoads::SHORT,
        ),
        (
            "plant_step_rec_harvest",
            DamperModel::Rec(params.rec),
            PhaseLoads::uniform(params.rec.r_i_ohm),
        ),
    ] {
        let mut plant = Plant::new(params.quarter_car, damper, Plant::default_substeps(&damper));
        let mut road = RoadGenerator::new(params.road, 1);
        group.bench_function(name, |b| {
            b.iter(|| {
                let r0 = road.elevation_m();
                let r1 = road.advance(0.0097, RoadClass::C);
                black_box(plant.step(1e-3, r0, r1, black_box(&loads)))
            })
        });
    }
    for (name, damper) in [
        (
            "sim_tick_hydraulic_nedc",
            DamperModel::Hydraulic(params.hydraulic),
        ),
        ("sim_tick_rec_nedc", DamperModel::Rec(params.rec)),
    ] {
        let mut sim = Simulation::new(SimConfig {
            params,
            road_class: RoadClass::C,
            speed: SpeedProfile::Cycle(models::cycle::DriveCycle::nedc()),
            duration_s: 1e9,
            seed: 1,
            damper,
        });
        let loads = PhaseLoads::uniform(20.0);
        group.bench_function(name, |b| {
            b.iter(|| black_box(sim.tick(black_box(&loads)).damper_force_n))
        });
    }
    let mut road = RoadGenerator::new(params.road, 2);
    group.bench_function("road_advance", |b| {
        b.iter(|| road.advance(black_box(0.01), RoadClass::C))
    });
    let mut comfort = ComfortFilter::new();
    group.bench_function("comfort_step", |b| {
        b.iter(|| comfort.step(1e-3, black_box(0.5)))
    });
    group.finish();
}

criterion_group!(plant, benches);
criterion_main!(plant);
