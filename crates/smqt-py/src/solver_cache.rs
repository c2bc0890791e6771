//! The allocators behind `smqt.allocate` and `smqt.Allocator` ([`Solver`], [`AnySolver`] over
//! every supported size) and the per-model cache of pristine solvers ([`SolverCache`]) that an
//! `smqt.Model` holds so that the stateless `smqt.allocate` does not rebuild a solver per call.
//!
//! This module depends on neither `model` nor `alloc`: `model` holds a cache, `alloc` builds the
//! solvers and runs them.

use std::collections::HashMap;

use smqt_core::alloc::{Allocate, Allocation, ClarabelAllocator, RealtimeAllocator};
use smqt_core::{Real, Wrench};

/// Which solver.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Method {
    /// `realtime`: semi-smooth Newton on the 6-variable dual (smqt-core, no heap).
    Realtime,
    /// `clarabel`: the interior-point reference solver.
    Clarabel,
    /// `closed-form`: the S2QT closed form (eqs. 14-16), N = 2 only.
    ClosedForm,
}

/// One allocator of size N.
pub enum Solver<const N: usize> {
    /// real-time dual Newton
    Realtime(Box<RealtimeAllocator<N>>),
    /// clarabel
    Clarabel(Box<ClarabelAllocator<N>>),
    /// the S2QT closed form (only ever built for N = 2), with a reader of its last error
    ClosedForm(
        Box<dyn Allocate<N> + Send>,
        Box<dyn Fn() -> Option<String> + Send>,
    ),
}

impl<const N: usize> Solver<N> {
    /// Allocates `w` (tool frame; N, N·m).
    pub fn allocate(&mut self, w: &Wrench) -> Allocation<N> {
        match self {
            Solver::Realtime(a) => a.allocate(w),
            Solver::Clarabel(a) => a.allocate(w),
            Solver::ClosedForm(a, _) => a.allocate(w),
        }
    }

    /// Forgets the warm start (only the real-time solver has one).
    pub fn reset(&mut self) {
        if let Solver::Realtime(a) = self {
            a.reset();
        }
    }

    /// Why the closed form gave no exact solution on its last call (closed form only).
    pub fn last_message(&self) -> Option<String> {
        match self {
            Solver::ClosedForm(_, last) => last(),
            _ => None,
        }
    }
}

smqt_sim::sized_enum! {
    /// An allocator of any supported size (match it with `smqt_sim::dispatch_sized!`).
    pub enum AnySolver(Solver)
}

/// What a cached solver is built from: the method and the bit patterns of the thrust limits and
/// weights (empty when not given).
pub type SolverKey = (Method, Vec<u64>, Vec<u64>);

/// Pristine solvers of one model, keyed by [`SolverKey`]; at most [`SolverCache::CAPACITY`]
/// (then emptied), so that a sweep over many weights cannot grow it without bound.
#[derive(Default)]
pub struct SolverCache {
    map: HashMap<SolverKey, AnySolver>,
}

impl SolverCache {
    /// The most solvers kept.
    pub const CAPACITY: usize = 32;

    /// The solver for `key`, built by `build` if it is not cached (a failed build caches
    /// nothing).
    pub fn get_or_build<E>(
        &mut self,
        key: SolverKey,
        build: impl FnOnce() -> Result<AnySolver, E>,
    ) -> Result<&mut AnySolver, E> {
        if !self.map.contains_key(&key) && self.map.len() >= Self::CAPACITY {
            self.map.clear();
        }
        Ok(match self.map.entry(key) {
            std::collections::hash_map::Entry::Occupied(e) => e.into_mut(),
            std::collections::hash_map::Entry::Vacant(e) => e.insert(build()?),
        })
    }

    /// Number of cached solvers.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// True when nothing is cached.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }
}

/// The key of a thrust-limit or weight vector: its bit patterns (so that equal inputs share a
/// solver), empty when not given.
pub fn bits(v: Option<&[Real]>) -> Vec<u64> {
    v.map(|v| v.iter().map(|x| x.to_bits()).collect())
        .unwrap_or_default()
}
