//! Zero heap allocations in a whole control tick — tool controller, allocation, N attitude
//! controllers and mixers — counted per thread by `allocation_counter`'s global allocator, so
//! the test harness's own threads (output capture, timers) cannot pollute the count.
use smqt_core::alloc::{Allocate, AllocatorConfig, ClosedFormAllocator};
use smqt_core::attitude::{AttitudeGains, QuadAttitudeState, YawPolicy};
use smqt_core::control::{S2qtController, S3qtController, ToolController, ToolReference};
use smqt_core::stack::ControlStack;
use smqt_core::{ModelParams, Real, Rot3, SmqtModel, ToolState, Vec3};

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
            let t = k as Real * 1e-3;
            let attitude = Rot3::from_euler_angles(0.1 * t.sin(), -0.05 * t.cos(), 0.2 * t);
            let state = ToolState {
                position: Vec3::new(0.3 * t.sin(), 0.1, -1.0) - attitude * tip,
                velocity: Vec3::new(0.1, -0.2 * t.cos(), 0.05),
                attitude,
                omega: Vec3::new(0.1, 0.2, -0.1 * t),
            };
            // every 100th tick a NaN state: the error path must not allocate either
            let state = if k % 100 == 99 {
                ToolState {
                    velocity: Vec3::new(Real::NAN, 0.0, 0.0),
                    ..state
                }
            } else {
                state
            };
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

    // the counter itself works: a Vec allocates (so a zero above cannot be vacuous)
    let probe = allocation_counter::measure(|| {
        let v: Vec<u8> = Vec::with_capacity(16);
        std::hint::black_box(&v);
    });
    assert_eq!((probe.count_total, probe.bytes_total), (1, 16));
}
