//! One control tick for S2QT and S3QT, and each part alone (issue: smqt-core benchmarks).
//!
//! `cargo bench --bench control_tick`
//!
//! - `tool_controller/{s2qt,s3qt}`: Theorem 1 / Theorem 2 law (wrench + diagnostics incl. V);
//! - `allocation/s2qt_closed_form`: eqs. (14)-(16);
//! - `allocation/s3qt_realtime`: the real-time SOCP solver, warm;
//! - `attitude_mixer/one_quad`: thrust-direction control + mixer for one quadrotor;
//! - `tick/{s2qt_closed_form,s3qt_realtime}`: the whole on-board tick (controller, allocation,
//!   N × attitude control + mixer);
//! - `tick/s3qt_without_socp`: the S3QT tick with the allocation excepted.
use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use smqt::core::alloc::realtime::RealtimeAllocator;
use smqt::core::alloc::{Allocate, AllocatorConfig, ClosedFormAllocator};
use smqt::core::attitude::{
    thrust_direction_control, AttitudeGains, AttitudeParams, QuadAttitudeState, ThrustCommand,
    YawPolicy,
};
use smqt::core::control::{S2qtController, S3qtController, ToolController, ToolReference};
use smqt::core::mixer::{Mixer, ThrustTorque};
use smqt::core::stack::ControlStack;
use smqt::core::{ModelParams, Rot3, SmqtModel, ToolState, Vec3};

fn state_near(model_tip: Vec3) -> ToolState {
    let attitude = Rot3::from_euler_angles(0.05, -0.03, 0.1);
    ToolState {
        position: Vec3::new(0.1, -0.05, -1.0) - attitude * model_tip,
        velocity: Vec3::new(0.2, -0.1, 0.05),
        attitude,
        omega: Vec3::new(0.1, -0.2, 0.05),
    }
}

fn quads<const N: usize>() -> [QuadAttitudeState; N] {
    [QuadAttitudeState {
        attitude: Rot3::from_euler_angles(0.1, -0.05, 0.0),
        omega: Vec3::new(0.3, -0.1, 0.2),
    }; N]
}

fn bench(c: &mut Criterion) {
    let s2 = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    let s3 = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let c2 = S2qtController::new(s2, S2qtController::default_gains()).unwrap();
    let c3 = S3qtController::new(s3, S3qtController::<3>::default_gains()).unwrap();
    let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -1.0), Rot3::identity());
    let x2 = state_near(s2.tip());
    let x3 = state_near(s3.tip());

    let mut g = c.benchmark_group("tool_controller");
    g.bench_function("s2qt", |b| {
        b.iter(|| c2.update(black_box(&x2), black_box(&reference), None))
    });
    g.bench_function("s3qt", |b| {
        b.iter(|| c3.update(black_box(&x3), black_box(&reference), None))
    });
    g.finish();

    let (w2, _) = c2.update(&x2, &reference, None).unwrap();
    let (w3, _) = c3.update(&x3, &reference, None).unwrap();
    let mut g = c.benchmark_group("allocation");
    let mut cf = ClosedFormAllocator::new(s2, &AllocatorConfig::default()).unwrap();
    g.bench_function("s2qt_closed_form", |b| {
        b.iter(|| cf.allocate(black_box(&w2)))
    });
    let mut rt = RealtimeAllocator::new(&s3, AllocatorConfig::default()).unwrap();
    g.bench_function("s3qt_realtime", |b| b.iter(|| rt.allocate(black_box(&w3))));
    g.finish();

    let params =
        AttitudeParams::for_quadrotor(&s3.params().quadrotors[0], AttitudeGains::default())
            .unwrap();
    let mixer = Mixer::new(&s3.params().quadrotors[0]).unwrap();
    let q = quads::<1>()[0];
    let cmd = ThrustCommand::new(Vec3::new(0.5, -0.3, 7.5), x3.attitude, YawPolicy::ToolNorth);
    let mut g = c.benchmark_group("attitude_mixer");
    g.bench_function("one_quad", |b| {
        b.iter(|| {
            let out = thrust_direction_control(&params, black_box(&cmd), black_box(&q));
            mixer.mix(&ThrustTorque {
                thrust: out.thrust,
                torque: out.torque,
            })
        })
    });
    g.finish();

    let mut g = c.benchmark_group("tick");
    let mut stack2 = ControlStack::new(
        c2,
        ClosedFormAllocator::new(s2, &AllocatorConfig::default()).unwrap(),
        AttitudeGains::default(),
        YawPolicy::ToolNorth,
    )
    .unwrap();
    let q2 = quads::<2>();
    g.bench_function("s2qt_closed_form", |b| {
        b.iter(|| stack2.tick(black_box(&x2), black_box(&reference), None, black_box(&q2)))
    });
    let mut stack3 = ControlStack::new(
        c3,
        RealtimeAllocator::new(&s3, AllocatorConfig::default()).unwrap(),
        AttitudeGains::default(),
        YawPolicy::ToolNorth,
    )
    .unwrap();
    let q3 = quads::<3>();
    g.bench_function("s3qt_realtime", |b| {
        b.iter(|| stack3.tick(black_box(&x3), black_box(&reference), None, black_box(&q3)))
    });
    // the S3QT tick with the SOCP excepted: Theorem 2 + 3 × (thrust-direction control + mixer)
    let gammas = stack3.tick(&x3, &reference, None, &q3).0.allocation.gammas;
    g.bench_function("s3qt_without_socp", |b| {
        b.iter(|| {
            let w = c3.update(black_box(&x3), black_box(&reference), None);
            let q = stack3
                .attitude()
                .tick(black_box(&gammas), &x3.attitude, black_box(&q3));
            (w, q)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
