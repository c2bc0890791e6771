//! Allocation benchmarks: the real-time allocator and the reused clarabel allocator on the same
//! problems (one criterion group), N = 2, 3, 4, 6; easy (cones inactive) and hard (cones active);
//! cold (a fresh start every solve: `reset()` for the real-time solver; clarabel has no warm start,
//! its "cold" is the same reused solver) and warm (the same allocator on a slowly varying wrench
//! sequence). Plus the S2QT closed form, and a p50/p99 measurement of the real-time N = 3 solve.
//!
//! Run: `cargo bench --bench allocation` (set `SMQT_BENCH_P99=0` to skip the p99 pass).

mod common;

use std::hint::black_box;
use std::time::Instant;

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion};

use smqt::core::alloc::{
    Allocate, AllocatorConfig, ClarabelAllocator, ClosedFormAllocator, RealtimeAllocator,
};
use smqt::core::model::hummingbird;
use smqt::core::{ModelParams, Real, SmqtModel, Vec3, Wrench};

/// A symmetric model: N joints at 120°/90°/60° spacing on a 0.45 m circle (N = 2: the S2QT
/// prototype), cone axes tilted 20° outward, φ = 40°.
fn model<const N: usize>() -> SmqtModel<N> {
    if N == 2 {
        let p = ModelParams::<2>::s2qt_prototype();
        let params = ModelParams::<N> {
            tool: p.tool,
            quadrotors: [hummingbird(); N],
            attachments: core::array::from_fn(|i| p.attachments[i]),
            gravity: p.gravity,
            tip: p.tip,
        };
        return SmqtModel::new(params).expect("valid");
    }
    common::ring::<N>(0.45, 20.0, 40.0)
}

/// A slowly varying sequence of wrenches around hover. `hard`: a large sideways force and moments
/// that make cones active; easy: small perturbations (cones inactive).
fn sequence<const N: usize>(m: &SmqtModel<N>, hard: bool, len: usize) -> Vec<Wrench> {
    let h = m.hover_wrench();
    (0..len)
        .map(|k| {
            let t = k as Real * 0.01;
            // weight-relative amplitudes: hard pushes the thrusts to (and past) the cone rims
            let weight = h.force.z;
            let (f, mo) = if hard {
                (if N == 2 { 0.6 } else { 0.9 } * weight, 0.1 * weight)
            } else {
                (0.05 * weight, 0.005 * weight)
            };
            let mut w = h;
            w.force += Vec3::new(f * (1.3 * t).sin(), 0.6 * f * (0.7 * t).cos(), 0.0);
            if N > 2 {
                w.moment += Vec3::new(
                    mo * (0.9 * t).cos(),
                    mo * (1.1 * t).sin(),
                    0.5 * mo * t.sin(),
                );
            } else {
                // S2QT: no moment about the joint line (N axis), e₁ᵀM = 0
                w.moment += Vec3::new(0.0, mo * (1.1 * t).sin(), 0.5 * mo * t.sin());
            }
            w
        })
        .collect()
}

fn active_fraction<const N: usize>(m: &SmqtModel<N>, seq: &[Wrench]) -> Real {
    let mut rt = RealtimeAllocator::new(m, AllocatorConfig::default()).unwrap();
    let mut n = 0;
    for w in seq {
        let a = rt.allocate(w);
        if (0..N).any(|i| m.cones()[i].residual(&a.gammas[i]) < 1e-6 * (1.0 + a.gammas[i].norm())) {
            n += 1;
        }
    }
    n as Real / seq.len() as Real
}

fn bench_n<const N: usize>(
    c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>,
) {
    let m = model::<N>();
    let cfg = AllocatorConfig::<N>::default();
    for hard in [false, true] {
        let seq = sequence(&m, hard, 1000);
        let label = if hard { "hard" } else { "easy" };
        eprintln!(
            "N={N} {label}: cones active in {:.0} % of the wrenches",
            100.0 * active_fraction(&m, &seq)
        );
        // real-time, warm: the same allocator along the sequence
        let mut rt = RealtimeAllocator::new(&m, cfg).unwrap();
        let mut k = 0usize;
        c.bench_function(BenchmarkId::new(format!("realtime/warm/{label}"), N), |b| {
            b.iter(|| {
                k = (k + 1) % seq.len();
                black_box(rt.allocate(black_box(&seq[k])))
            })
        });
        // real-time, cold: reset before each solve (no previous dual)
        let mut rt = RealtimeAllocator::new(&m, cfg).unwrap();
        let mut k = 0usize;
        c.bench_function(BenchmarkId::new(format!("realtime/cold/{label}"), N), |b| {
            b.iter(|| {
                k = (k + 7) % seq.len();
                rt.reset();
                black_box(rt.allocate(black_box(&seq[k])))
            })
        });
        // clarabel, reused solver (update_b + solve) on the same sequence; IPM: no warm start
        let mut cl = ClarabelAllocator::new(m, cfg).expect("clarabel");
        let mut k = 0usize;
        c.bench_function(BenchmarkId::new(format!("clarabel/warm/{label}"), N), |b| {
            b.iter(|| {
                k = (k + 1) % seq.len();
                black_box(cl.allocate(black_box(&seq[k])))
            })
        });
        // clarabel, cold: a new allocator (set-up of both solvers) and one solve
        if !hard {
            let mut k = 0usize;
            c.bench_function(
                BenchmarkId::new(format!("clarabel/cold-build/{label}"), N),
                |b| {
                    b.iter(|| {
                        k = (k + 7) % seq.len();
                        let mut cl = ClarabelAllocator::new(m, cfg).expect("clarabel");
                        black_box(cl.allocate(black_box(&seq[k])))
                    })
                },
            );
        }
    }
}

fn bench_closed_form(c: &mut criterion::BenchmarkGroup<'_, criterion::measurement::WallTime>) {
    let m = model::<2>();
    for hard in [false, true] {
        let seq = sequence(&m, hard, 1000);
        let label = if hard { "hard" } else { "easy" };
        let mut cf = ClosedFormAllocator::new(m, &AllocatorConfig::default()).unwrap();
        let mut k = 0usize;
        c.bench_function(BenchmarkId::new(format!("closed_form/{label}"), 2), |b| {
            b.iter(|| {
                k = (k + 1) % seq.len();
                black_box(cf.allocate(black_box(&seq[k])))
            })
        });
    }
}

/// p50 / p99 of single real-time N = 3 solves (warm, hard sequence), timed one by one.
fn p99_realtime_n3() {
    if std::env::var("SMQT_BENCH_P99")
        .map(|v| v == "0")
        .unwrap_or(false)
    {
        return;
    }
    let m = model::<3>();
    for hard in [false, true] {
        let seq = sequence(&m, hard, 1000);
        let mut rt = RealtimeAllocator::new(&m, AllocatorConfig::default()).unwrap();
        for w in seq.iter().take(200) {
            black_box(rt.allocate(w));
        }
        let mut ns: Vec<u128> = Vec::with_capacity(200_000);
        for r in 0..200 {
            for w in &seq {
                let t = Instant::now();
                black_box(rt.allocate(black_box(w)));
                ns.push(t.elapsed().as_nanos());
            }
            if r == 0 {
                ns.clear();
            }
        }
        ns.sort_unstable();
        let q = |p: f64| ns[((ns.len() as f64 - 1.0) * p) as usize] as f64 / 1000.0;
        eprintln!(
            "realtime N=3 warm {}: {} solves, p50 {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, max {:.2} µs",
            if hard { "hard" } else { "easy" },
            ns.len(),
            q(0.5),
            q(0.99),
            q(0.999),
            q(1.0)
        );
    }
}

fn allocation(c: &mut Criterion) {
    p99_realtime_n3();
    let mut g = c.benchmark_group("allocation");
    bench_closed_form(&mut g);
    bench_n::<2>(&mut g);
    bench_n::<3>(&mut g);
    bench_n::<4>(&mut g);
    bench_n::<6>(&mut g);
    g.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2))
        .sample_size(50);
    targets = allocation
}
criterion_main!(benches);
