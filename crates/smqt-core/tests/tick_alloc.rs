//! Zero heap allocations in a whole control tick — tool controller, allocation, N attitude
//! controllers and mixers — counted per thread by `allocation_counter`'s global allocator, so
//! the test harness's own threads (output capture, timers) cannot pollute the count. Also the
//! tick with the robust layer (docs/ROBUST.md: observer, predictor, command history), through
//! the calls the simulation's shared tick makes (`ToolStack::tick_measured`,
//! `AttitudeStack::tick`, `ToolStack::record_applied`).
use smqt_core::alloc::{Allocate, AllocatorConfig, ClosedFormAllocator};
use smqt_core::attitude::{AttitudeGains, QuadAttitudeState, YawPolicy};
use smqt_core::control::{S2qtController, S3qtController, ToolController, ToolReference};
use smqt_core::robust::{Robust, RobustConfig};
use smqt_core::stack::{AttitudeStack, ControlStack, Measurement, ToolStack};
use smqt_core::{ModelParams, Real, Rot3, SmqtModel, ToolState, Vec3};

/// The state of tick `k` (1 ms apart): a slow sweep, and every 100th a NaN velocity (the error
/// path must not allocate either).
fn state_at(k: usize, tip: Vec3) -> ToolState {
    let t = k as Real * 1e-3;
    let attitude = Rot3::from_euler_angles(0.1 * t.sin(), -0.05 * t.cos(), 0.2 * t);
    let state = ToolState {
        position: Vec3::new(0.3 * t.sin(), 0.1, -1.0) - attitude * tip,
        velocity: Vec3::new(0.1, -0.2 * t.cos(), 0.05),
        attitude,
        omega: Vec3::new(0.1, 0.2, -0.1 * t),
    };
    if k % 100 == 99 {
        ToolState {
            velocity: Vec3::new(Real::NAN, 0.0, 0.0),
            ..state
        }
    } else {
        state
    }
}

/// 1000 robust ticks at 1 kHz on measurements 30 ms old, with the thrusts as produced recorded
/// between them (at the attitude loop's 2 kHz): allocations (count, bytes), and how many ticks
/// predicted over a positive horizon with a finite estimate (so the layer really ran).
fn run_robust_ticks<const N: usize, C: ToolController<N>, A: Allocate<N>>(
    tool: &mut ToolStack<N, C, A>,
    attitude: &AttitudeStack<N>,
    tip: Vec3,
) -> (usize, usize, usize) {
    let quads = [QuadAttitudeState {
        attitude: Rot3::from_euler_angles(0.1, 0.0, 0.0),
        omega: Vec3::new(0.2, -0.1, 0.0),
    }; N];
    let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -1.0), Rot3::identity());
    let measurement = |k: usize| Measurement {
        state: state_at(k, tip),
        time: k as Real * 1e-3 - 0.030,
        tip_force_world: Some(Vec3::new(0.5, 0.0, 0.0)),
    };
    // warm up once outside the counted region
    std::hint::black_box(tool.tick_measured(0.0, &measurement(0), &reference, true));
    let mut ran = 0usize;
    let stats = allocation_counter::measure(|| {
        for k in 1..=1000 {
            let now = k as Real * 1e-3;
            let tick = tool.tick_measured(now, &measurement(k), &reference, true);
            if let Some(r) = tick.robust {
                ran += usize::from(
                    r.horizon > 0.0 && r.estimate.to_vector().iter().all(|v| v.is_finite()),
                );
            }
            let quad = attitude.tick(&tick.allocation.gammas, &tool_attitude(&tick), &quads);
            std::hint::black_box(&quad);
            tool.record_applied(now + 5e-4, &tick.allocation.gammas);
        }
    });
    (stats.count_total as usize, stats.bytes_total as usize, ran)
}

fn tool_attitude<const N: usize>(tick: &smqt_core::stack::ToolTick<N>) -> Rot3 {
    tick.robust
        .map_or_else(Rot3::identity, |r| r.predicted.attitude)
}

/// The one setting of docs/ROBUST.md (prediction and the second-order observer, K₁ 15, K₂ 400,
/// lead 30 ms): every stage of the layer runs.
fn robust_config() -> RobustConfig {
    RobustConfig {
        predict: true,
        observer_gain: 15.0,
        observer_integral_gain: 400.0,
        observer_lead: 0.03,
        ..RobustConfig::default()
    }
}

fn run_ticks<const N: usize, C: ToolController<N>, A: Allocate<N>>(
    stack: &mut ControlStack<N, C, A>,
    tip: Vec3,
) -> (usize, usize) {
    let quads = [QuadAttitudeState {
        attitude: Rot3::from_euler_angles(0.1, 0.0, 0.0),
        omega: Vec3::new(0.2, -0.1, 0.0),
    }; N];
    let reference = ToolReference::hold(Vec3::new(0.0, 0.0, -1.0), Rot3::identity());
    // warm up once outside the counted region (lazy statics of the test harness, if any)
    let s0 = ToolState::at_rest(-tip, Rot3::identity());
    std::hint::black_box(stack.tick(&s0, &reference, None, &quads));
    let mut statuses = 0usize;
    let stats = allocation_counter::measure(|| {
        for k in 0..1000 {
            let state = state_at(k, tip);
            let (tool, quad) =
                stack.tick(&state, &reference, Some(Vec3::new(0.5, 0.0, 0.0)), &quads);
            statuses += tool.allocation.iterations as usize;
            std::hint::black_box(&quad);
        }
    });
    std::hint::black_box(statuses);
    (stats.count_total as usize, stats.bytes_total as usize)
}

#[test]
fn a_whole_control_tick_allocates_nothing() {
    let s2 = SmqtModel::new(ModelParams::<2>::s2qt_prototype()).unwrap();
    let mut stack2 = ControlStack::new(
        S2qtController::new(s2, S2qtController::default_gains()).unwrap(),
        ClosedFormAllocator::new(s2, &AllocatorConfig::default()).unwrap(),
        AttitudeGains::default(),
        YawPolicy::ToolNorth,
    )
    .unwrap();
    let (count, bytes) = run_ticks(&mut stack2, s2.tip());
    assert_eq!((count, bytes), (0, 0), "S2QT tick (closed form) allocated");

    let s3 = SmqtModel::new(ModelParams::<3>::s3qt()).unwrap();
    let mut stack3 = ControlStack::new(
        S3qtController::new(s3, S3qtController::<3>::default_gains()).unwrap(),
        smqt_core::alloc::realtime::RealtimeAllocator::new(&s3, AllocatorConfig::default())
            .unwrap(),
        AttitudeGains::default(),
        YawPolicy::ToolNorth,
    )
    .unwrap();
    let (count, bytes) = run_ticks(&mut stack3, s3.tip());
    assert_eq!(
        (count, bytes),
        (0, 0),
        "S3QT tick (real-time SOCP) allocated"
    );

    // the same ticks with the robust layer (prediction over 30 ms, observer at K_o = 5 1/s)
    let robust2 = ToolStack::new(
        S2qtController::new(s2, S2qtController::default_gains()).unwrap(),
        ClosedFormAllocator::new(s2, &AllocatorConfig::default()).unwrap(),
    )
    .with_robust(Robust::new(robust_config()).unwrap());
    let attitude2 =
        AttitudeStack::new(&s2, AttitudeGains::default(), YawPolicy::ToolNorth).unwrap();
    let (count, bytes, ran) = run_robust_ticks(&mut robust2.clone(), &attitude2, s2.tip());
    assert_eq!((count, bytes), (0, 0), "robust S2QT tick allocated");
    assert!(
        ran >= 980,
        "robust S2QT layer ran in only {ran} of 1000 ticks"
    );
    let robust3 = ToolStack::new(
        S3qtController::new(s3, S3qtController::<3>::default_gains()).unwrap(),
        smqt_core::alloc::realtime::RealtimeAllocator::new(&s3, AllocatorConfig::default())
            .unwrap(),
    )
    .with_robust(Robust::new(robust_config()).unwrap());
    let attitude3 =
        AttitudeStack::new(&s3, AttitudeGains::default(), YawPolicy::ToolNorth).unwrap();
    let (count, bytes, ran) = run_robust_ticks(&mut robust3.clone(), &attitude3, s3.tip());
    assert_eq!((count, bytes), (0, 0), "robust S3QT tick allocated");
    assert!(
        ran >= 980,
        "robust S3QT layer ran in only {ran} of 1000 ticks"
    );

    // the counter itself works: a Vec allocates (so a zero above cannot be vacuous)
    let probe = allocation_counter::measure(|| {
        let v: Vec<u8> = Vec::with_capacity(16);
        std::hint::black_box(&v);
    });
    assert_eq!((probe.count_total, probe.bytes_total), (1, 16));
}
