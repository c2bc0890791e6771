//! Design-optimisation benchmarks (issue #23, docs/DESIGN_OPTIMISATION.md "Speed"): the inner
//! problem — the largest tip load along one direction, one SOCP assembled by smqt-core and solved
//! by clarabel (`design::max_load`) — beside clarabel's general allocation path
//! (`ClarabelAllocator`, the minimum-norm SOCP (6)-(7) on the same model), and one objective
//! evaluation of the optimiser: the guaranteed tip force over a 200-direction Fibonacci sphere
//! (200 SOCPs). The whole N = 4 optimisation is timed by `designs/bench.sh` (a run of the CLI).
//!
//! Run: `cargo bench --bench design`.

mod common;

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

use smqt::core::alloc::{Allocate, AllocatorConfig, ClarabelAllocator};
use smqt::core::design::{self, directions, WeightedDirection};
use smqt::core::{Rot3, SmqtModel, Vec3};

/// The S3QT preset's tool and quadrotors with N attachments evenly spaced on its 0.45 m circle
/// (axes 30° outward, φ = 65°: the preset's geometry for N = 3).
fn model<const N: usize>() -> SmqtModel<N> {
    common::ring::<N>(0.45, 30.0, 65.0)
}

fn inner<const N: usize>(c: &mut Criterion) {
    let m = model::<N>();
    let level = Rot3::identity();
    let w = design::tip_force_direction(&m, &level, &Vec3::new(0.6, 0.0, -0.8));
    let mut g = c.benchmark_group("design/inner");
    g.bench_function(BenchmarkId::new("max_load", N), |b| {
        b.iter(|| design::max_load(black_box(&m), &level, black_box(&w)))
    });
    let mut alloc = ClarabelAllocator::new(m, AllocatorConfig::default()).expect("clarabel");
    let hover = m.hover_wrench();
    g.bench_function(BenchmarkId::new("clarabel_allocation", N), |b| {
        b.iter(|| alloc.allocate(black_box(&hover)))
    });
    g.finish();
}

fn objective(c: &mut Criterion) {
    let m = model::<4>();
    let set: Vec<WeightedDirection> = directions::fibonacci_sphere(200)
        .into_iter()
        .map(|direction| WeightedDirection {
            direction,
            weight: 1.0,
        })
        .collect();
    let mut g = c.benchmark_group("design/objective");
    g.sample_size(10);
    g.bench_function("guaranteed_tip_force/N=4/200 directions", |b| {
        b.iter(|| design::guaranteed_tip_force(black_box(&m), &Rot3::identity(), &set))
    });
    g.finish();
}

fn benches(c: &mut Criterion) {
    inner::<3>(c);
    inner::<4>(c);
    objective(c);
}

criterion_group!(design_benches, benches);
criterion_main!(design_benches);
