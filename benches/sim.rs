//! Simulator benchmarks (issue #4).
//!
//! `cargo bench --bench sim`
//!
//! Group `plant_step`: one physics step of each engine at hover with the rotors commanded,
//! S2QT and S3QT (`plant_step/{rapier,reduced}_{s2qt,s3qt}`), dt = 1 ms. The goal for the
//! reduced engine is < ~3 µs per step (a mainstream C physics engine on the same 4-body model).
//!
//! (Closed-loop "one simulated second" benches go in their own group below.)
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use smqt::core::{ModelParams, Rot3, SmqtModel, ToolState, Vec3};
use smqt::sim::plant::rapier::RapierPlant;
use smqt::sim::plant::reduced::ReducedPlant;
use smqt::sim::plant::{Plant, PlantConfig, PlantInit};

/// Steps a plant at hover (commands re-sent every step, as the runner does). Should the state
/// ever leave the runaway bounds over the millions of steps criterion runs, the plant is rebuilt.
fn bench_plant<const N: usize, P: Plant<N>>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
    name: &str,
    make: impl Fn() -> P,
) {
    let mut plant = make();
    let cmd = plant.rotor_thrusts();
    c.bench_function(name, |b| {
        b.iter(|| {
            plant.set_rotor_commands(black_box(&cmd)).unwrap();
            if plant.step(black_box(1e-3)).is_err() {
                plant = make();
            }
        })
    });
    black_box(plant.state());
}

fn plant_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_step");
    let config = PlantConfig::default();
    let tool0 = ToolState::at_rest(Vec3::new(0.0, 0.0, -2.0), Rot3::identity());
    let s2 = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let s3 = SmqtModel::new(ModelParams::s3qt()).unwrap();
    let i2 = PlantInit::hover(&s2, tool0);
    let i3 = PlantInit::hover(&s3, tool0);
    bench_plant(&mut g, "reduced_s2qt", || {
        ReducedPlant::new(s2, &config, &i2).unwrap()
    });
    bench_plant(&mut g, "reduced_s3qt", || {
        ReducedPlant::new(s3, &config, &i3).unwrap()
    });
    bench_plant(&mut g, "rapier_s2qt", || {
        RapierPlant::new(s2, &config, &i2).unwrap()
    });
    bench_plant(&mut g, "rapier_s3qt", || {
        RapierPlant::new(s3, &config, &i3).unwrap()
    });
    g.finish();
}

criterion_group!(plants, plant_step);

// ---------------------------------------------------------------------------------------------
// Closed loop: one simulated second (scenario/runner section).
//
// Group `closed_loop_1s`: `smqt::sim::runner::run_scenario` for 1 s of hover (the built-in gust
// scenarios with the gust removed): 1 kHz physics, 500 Hz attitude control, 200 Hz tool control
// with the real-time allocator, 200 Hz motion capture with noise and 5 ms latency, no recording
// (`NullRecorder`). Includes building the plant and the control stack. Time per iteration = wall
// time per simulated second; real-time factor = 1 s / that. Goal: rapier S3QT ≥ 200×.
// ---------------------------------------------------------------------------------------------

fn closed_loop_one_second(c: &mut Criterion) {
    use smqt::sim::plant::PlantKind;
    use smqt::sim::record::NullRecorder;
    use smqt::sim::runner::{run_scenario, RunOptions};
    let mut g = c.benchmark_group("closed_loop_1s");
    g.sample_size(20);
    for (name, builtin, engine) in [
        ("rapier_s2qt", "s2qt-gust", PlantKind::Rapier),
        ("rapier_s3qt", "s3qt-gust", PlantKind::Rapier),
        ("reduced_s2qt", "s2qt-gust", PlantKind::Reduced),
        ("reduced_s3qt", "s3qt-gust", PlantKind::Reduced),
    ] {
        let mut s = smqt::sim::scenario::builtin(builtin).unwrap();
        s.duration = 1.0;
        s.disturbances.wind.gusts.clear();
        s.engine = engine;
        s.pass = None;
        let opts = RunOptions::default();
        g.bench_function(name, |b| {
            b.iter(|| black_box(run_scenario(black_box(&s), &mut NullRecorder, &opts).unwrap()))
        });
    }
    g.finish();
}

criterion_group!(closed_loop, closed_loop_one_second);

criterion_main!(plants, closed_loop);
