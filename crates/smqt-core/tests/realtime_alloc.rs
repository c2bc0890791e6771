//! Zero heap allocations in real-time allocator solves (construction is allowed to allocate; it
//! does not either, but only the solves are counted). Counted per thread by
//! `allocation_counter`'s global allocator, so the test harness's own threads cannot pollute the
//! count (a process-wide counter saw 4 harness allocations in CI). Covers feasible (cones
//! inactive and active), infeasible (soft problem), the iteration bound, rank 5 (N = 2) and
//! non-finite inputs.
use smqt_core::alloc::{Allocate, AllocationStatus, AllocatorConfig, RealtimeAllocator};
use smqt_core::{ModelParams, Real, SmqtModel, Vec3, Wrench};

fn wrenches(k: usize) -> Wrench {
    let t = k as Real * 0.01;
    match k % 10 {
        // non-finite
        7 => Wrench::new(Vec3::new(Real::NAN, 0.0, 0.0), Vec3::zeros()),
        // huge
        8 => Wrench::new(Vec3::new(1e12, 0.0, 0.0), Vec3::zeros()),
        // infeasible for every model here (upwards force)
        9 => Wrench::new(Vec3::new(0.0, 0.0, -30.0), Vec3::new(0.3, 0.0, 0.0)),
        // aggressive lateral force (cones active)
        5 | 6 => Wrench::new(
            Vec3::new(15.0 * t.cos(), 10.0, 20.0),
            Vec3::new(0.0, 0.4, 0.1),
        ),
        // near hover
        _ => Wrench::new(
            Vec3::new(2.0 * t.sin(), 1.0 * t.cos(), 20.0),
            Vec3::new(0.0, 0.2 * t.sin(), 0.05),
        ),
    }
}

fn count<const N: usize>(alloc: &mut RealtimeAllocator<N>) -> (usize, [usize; 4]) {
    let mut statuses = [0usize; 4];
    std::hint::black_box(alloc.allocate(&wrenches(0)));
    let stats = allocation_counter::measure(|| {
        for k in 0..2000 {
            let a = alloc.allocate(std::hint::black_box(&wrenches(k)));
            statuses[match a.status {
                AllocationStatus::Optimal => 0,
                AllocationStatus::BestEffort => 1,
                AllocationStatus::MaxIterations => 2,
                AllocationStatus::Error => 3,
            }] += 1;
            std::hint::black_box(a);
        }
    });
    (stats.count_total as usize, statuses)
}

#[test]
fn realtime_solves_do_not_allocate() {
    let s2 = SmqtModel::new(ModelParams::s2qt_prototype()).unwrap();
    let s3 = SmqtModel::new(ModelParams::s3qt()).unwrap();
    let mut narrow = ModelParams::s3qt();
    for a in narrow.attachments.iter_mut() {
        a.phi = 25f64.to_radians();
    }
    let narrow = SmqtModel::new(narrow).unwrap();
    let c2 = AllocatorConfig::<2>::default();
    let c3 = AllocatorConfig::<3>::default();
    let bounded = AllocatorConfig::<3> {
        max_iterations: 2,
        ..AllocatorConfig::default()
    };
    let mut a2 = RealtimeAllocator::new(&s2, c2).unwrap();
    let mut a3 = RealtimeAllocator::new(&s3, c3).unwrap();
    let mut an = RealtimeAllocator::new(&narrow, c3).unwrap();
    let mut ab = RealtimeAllocator::new(&narrow, bounded).unwrap();

    let (n2, st2) = count(&mut a2);
    let (n3, st3) = count(&mut a3);
    let (nn, stn) = count(&mut an);
    let (nb, stb) = count(&mut ab);
    assert_eq!(n2, 0, "N=2 allocated {n2} times");
    assert_eq!(n3, 0, "N=3 allocated {n3} times");
    assert_eq!(nn, 0, "narrow cones allocated {nn} times");
    assert_eq!(nb, 0, "bounded iterations allocated {nb} times");
    // every path was exercised
    for st in [st2, st3, stn] {
        assert!(st[1] > 0 && st[3] > 0, "{st:?}");
    }
    assert!(st3[0] > 0 && stn[0] > 0, "{st3:?} {stn:?}");
    assert!(stb[2] > 0, "{stb:?}");
    // the counter is live: a boxed value counts once (so the zeros above are not vacuous)
    let probe = allocation_counter::measure(|| {
        std::hint::black_box(Box::new(1u64));
    });
    assert_eq!(probe.count_total, 1);
}
