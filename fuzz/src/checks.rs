//! What each fuzz target asserts, as plain functions of the input bytes: a violated property is a
//! panic. Shared by the cargo-fuzz targets (`fuzz/fuzz_targets/*.rs`) and by the root package's
//! `tests/fuzz_regressions.rs`, which replays every file of `fuzz/regressions/<target>/` through
//! the same function under `cargo test` (no nightly needed).

use smqt_core::alloc::{
    Allocate, AllocationStatus, AllocatorConfig, ClarabelAllocator, RealtimeAllocator,
};
use smqt_core::{ModelParams, SmqtModel, Vec3, Vec6, Wrench};

/// Scenario text → parse + validate → compile, through the public entries the CLI and Python use
/// (`Scenario::from_toml_str`, `Scenario::compile`): any bytes give `Ok` or an error, never a
/// panic.
pub fn scenario(data: &[u8]) {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = smqt_sim::scenario::Scenario::from_toml_str(text) {
        let _ = s.compile();
    }
}

/// The MCAP log reader on arbitrary bytes (`smqt summary` / `smqt plot` read through it): `Ok` or
/// an error, never a panic.
pub fn log_reader(data: &[u8]) {
    let _ = smqt_sim::mcap_log::read_log_bytes(data);
}

/// Reads the fuzz input as a stream of numbers; past the end it yields zeros.
struct Bytes<'a>(&'a [u8]);

impl Bytes<'_> {
    fn u8(&mut self) -> u8 {
        match self.0.split_first() {
            Some((b, rest)) => {
                self.0 = rest;
                *b
            }
            None => 0,
        }
    }
    /// A value in [lo, hi] (16-bit resolution).
    fn in_range(&mut self, lo: f64, hi: f64) -> f64 {
        let v = u16::from_le_bytes([self.u8(), self.u8()]);
        lo + (hi - lo) * f64::from(v) / f64::from(u16::MAX)
    }
    /// Any f64 bit pattern (NaN, ±inf, subnormals, 1e308 …).
    fn raw(&mut self) -> f64 {
        f64::from_le_bytes(std::array::from_fn(|_| self.u8()))
    }
    fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

/// A model derived from the bytes within the valid ranges of `ModelParams` (masses, attachments,
/// cone axes and half-angles, thrust limits), or `None` when the constructor refuses it.
fn model<const N: usize>(b: &mut Bytes<'_>) -> Option<SmqtModel<N>> {
    let base = ModelParams::<3>::s3qt();
    let mut quads = [base.quadrotors[0]; N];
    let mut attachments = [base.attachments[0]; N];
    for (q, a) in quads.iter_mut().zip(attachments.iter_mut()) {
        q.mass = b.in_range(0.05, 5.0);
        q.rotor_thrust_max = b.in_range(0.5, 20.0);
        a.r = Vec3::new(
            b.in_range(-1.0, 1.0),
            b.in_range(-1.0, 1.0),
            b.in_range(-0.3, 0.3),
        );
        let p = Vec3::new(
            b.in_range(-1.0, 1.0),
            b.in_range(-1.0, 1.0),
            b.in_range(-1.0, 1.0),
        );
        a.p = if p.norm() > 1e-3 {
            p.normalize()
        } else {
            Vec3::z()
        };
        a.phi = b.in_range(0.01, 1.55);
    }
    let params = ModelParams {
        tool: smqt_core::RigidBody {
            mass: b.in_range(0.01, 10.0),
            inertia: base.tool.inertia * b.in_range(0.1, 10.0),
        },
        quadrotors: quads,
        attachments,
        gravity: b.in_range(0.0, 20.0),
        tip: Vec3::new(
            b.in_range(-2.0, 2.0),
            b.in_range(-2.0, 2.0),
            b.in_range(-2.0, 2.0),
        ),
    };
    SmqtModel::new(params).ok()
}

/// A wrench: either any bit patterns (first byte odd) or finite values scaled to ±10^k N.
fn wrench(b: &mut Bytes<'_>) -> Wrench {
    let v = if b.u8() % 2 == 1 {
        Vec6::from_fn(|_, _| b.raw())
    } else {
        let scale = 10f64.powi(i32::from(b.u8() % 8) - 2);
        Vec6::from_fn(|_, _| b.in_range(-scale, scale))
    };
    Wrench::from_vector(&v)
}

fn assert_sane<const N: usize>(who: &str, w: &Wrench, a: &smqt_core::alloc::Allocation<N>) {
    let finite = a.gammas.iter().all(|g| g.iter().all(|x| x.is_finite()));
    assert!(
        finite,
        "{who}: non-finite command {:?} (status {:?}) for wrench {w:?}",
        a.gammas, a.status
    );
    let input_finite = w.force.iter().chain(w.moment.iter()).all(|x| x.is_finite());
    if !input_finite {
        assert_eq!(
            a.status,
            AllocationStatus::Error,
            "{who}: non-finite wrench {w:?}"
        );
    }
}

fn allocator_n<const N: usize>(b: &mut Bytes<'_>) {
    let Some(m) = model::<N>(b) else {
        return;
    };
    let config = AllocatorConfig::<N> {
        thrust_limits: b.u8() & 3 != 0, // three in four
        ..AllocatorConfig::default()
    };
    let mut rt = RealtimeAllocator::new(&m, config).expect("the default config is valid");
    let mut socp = ClarabelAllocator::new(m, config).ok();
    // a few wrenches in a row (warm starts), at least one
    for _ in 0..4 {
        let w = wrench(b);
        assert_sane("realtime", &w, &rt.allocate(&w));
        if let Some(s) = socp.as_mut() {
            assert_sane("clarabel", &w, &s.allocate(&w));
        }
        if b.is_empty() {
            break;
        }
    }
}

/// The allocators (real-time and clarabel) for a valid model derived from the bytes and any
/// finite or non-finite wrenches: no panic, every command finite, and status `Error` for a
/// non-finite wrench.
pub fn allocator(data: &[u8]) {
    let mut b = Bytes(data);
    let n = smqt_sim::sizes::QUAD_COUNTS[usize::from(b.u8()) % smqt_sim::sizes::QUAD_COUNTS.len()];
    smqt_sim::with_quad_count!(n, N => allocator_n::<N>(&mut b), else ());
}
