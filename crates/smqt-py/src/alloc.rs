//! `smqt.allocate` and `smqt.Allocator`: the thrust allocation SOCP (6)-(7),
//!
//! min ½ Σ wᵢ|Γᵢ|²  s.t.  Σ Γᵢ = F_d,  Σ rᵢ × Γᵢ = M_d,  pᵢᵀΓᵢ ≥ |Γᵢ| cos φᵢ,  |Γᵢ| ≤ λ_max,i,
//!
//! solved by the real-time dual Newton solver, clarabel, or the S2QT closed form (eq. 16).

use pyo3::prelude::*;
use smqt_core::alloc::{
    Allocate, Allocation, AllocationStatus, AllocatorConfig, ClarabelAllocator,
    ClosedFormAllocator, RealtimeAllocator,
};
use smqt_core::{Real, SmqtModel, Wrench};
use smqt_sim::dispatch_sized;
use smqt_sim::sizes::AnyModel;

use crate::convert::{self, py_vec3s, py_vec6};
use crate::errors;
use crate::model::PyModel;
use crate::solver_cache::{bits, SolverKey};
pub use crate::solver_cache::{AnySolver, Method, Solver};

impl Method {
    /// Parses the Python spelling (`closed_form` is accepted too).
    pub fn parse(s: &str) -> PyResult<Self> {
        match s {
            "realtime" => Ok(Method::Realtime),
            "clarabel" => Ok(Method::Clarabel),
            "closed-form" | "closed_form" => Ok(Method::ClosedForm),
            _ => Err(errors::config(format!(
                "method: unknown allocator `{s}`; valid: realtime, clarabel, closed-form"
            ))),
        }
    }
    /// The Python spelling.
    pub fn name(self) -> &'static str {
        match self {
            Method::Realtime => "realtime",
            Method::Clarabel => "clarabel",
            Method::ClosedForm => "closed-form",
        }
    }
}

/// The status as a Python string.
pub fn status_name(s: AllocationStatus) -> &'static str {
    match s {
        AllocationStatus::Optimal => "optimal",
        AllocationStatus::BestEffort => "best_effort",
        AllocationStatus::MaxIterations => "max_iterations",
        AllocationStatus::Error => "error",
    }
}

/// Wraps the closed-form allocator so that its last error can be read after `allocate`.
struct ClosedFormCell(std::sync::Arc<std::sync::Mutex<ClosedFormAllocator>>);

impl Allocate<2> for ClosedFormCell {
    fn allocate(&mut self, wrench: &Wrench) -> Allocation<2> {
        match self.0.lock() {
            Ok(mut a) => a.allocate(wrench),
            Err(p) => p.into_inner().allocate(wrench),
        }
    }
}

/// Options shared by `allocate` and `Allocator`.
#[derive(Clone, Debug, PartialEq)]
pub struct Options {
    /// The solver.
    pub method: Method,
    /// None: the model's λ_max,i; Some(λ) per quadrotor (∞ = no limit).
    pub thrust_max: Option<Vec<Real>>,
    /// Objective weights wᵢ (None = 1).
    pub weights: Option<Vec<Real>>,
}

impl Options {
    fn key(&self) -> SolverKey {
        (
            self.method,
            bits(self.thrust_max.as_deref()),
            bits(self.weights.as_deref()),
        )
    }
}

fn config_of<const N: usize>(opts: &Options, thrust_limits: bool) -> AllocatorConfig<N> {
    let mut config = AllocatorConfig::<N>::default();
    if let Some(w) = &opts.weights {
        config.weights.copy_from_slice(w);
    }
    config.thrust_limits = thrust_limits;
    config
}

fn build_n<const N: usize>(
    model: &SmqtModel<N>,
    opts: &Options,
    thrust_limits: bool,
) -> PyResult<Solver<N>> {
    let config = config_of::<N>(opts, thrust_limits);
    match opts.method {
        Method::Realtime => RealtimeAllocator::new(model, config)
            .map(|a| Solver::Realtime(Box::new(a)))
            .map_err(|e| errors::config(e.to_string())),
        Method::Clarabel => ClarabelAllocator::new(*model, config)
            .map(|a| Solver::Clarabel(Box::new(a)))
            .map_err(|e| errors::config(format!("clarabel: {e}"))),
        Method::ClosedForm => Err(errors::config(format!(
            "method: closed-form is the S2QT closed form (eq. 16) and needs N = 2 quadrotors; \
             this model has N = {N}"
        ))),
    }
}

/// `model` with every quadrotor's total thrust limit set to `lambda_max[i]` (N), i.e.
/// `rotor_thrust_max = lambda_max / 4`.
fn with_thrust_max(model: &AnyModel, lambda_max: &[Real]) -> PyResult<AnyModel> {
    fn re<const N: usize>(m: &SmqtModel<N>, l: &[Real]) -> PyResult<Box<SmqtModel<N>>> {
        let mut p = *m.params();
        for (q, l) in p.quadrotors.iter_mut().zip(l) {
            q.rotor_thrust_max = l / 4.0;
        }
        SmqtModel::new(p)
            .map(Box::new)
            .map_err(|e| errors::config(format!("thrust_max: {e}")))
    }
    Ok(smqt_sim::with_model!(model, m => AnyModel::from(re(m, lambda_max)?)))
}

/// Builds the allocator for `model` under `opts` (validated by [`parse_options`]).
pub fn build(model: &AnyModel, opts: &Options) -> PyResult<AnySolver> {
    // thrust limits: the model's, none (all ∞), or a rebuilt model with the given λ_max
    let no_limits = opts
        .thrust_max
        .as_ref()
        .is_some_and(|t| t.iter().all(|x| x.is_infinite()));
    let model = match &opts.thrust_max {
        Some(t) if !no_limits => {
            if t.iter().any(|x| x.is_infinite()) {
                return Err(errors::config(
                    "thrust_max: give every quadrotor a finite limit, or inf for all",
                ));
            }
            with_thrust_max(model, t)?
        }
        _ => model.clone(),
    };
    let limits = !no_limits;
    Ok(match &model {
        AnyModel::N2(m) if opts.method == Method::ClosedForm => {
            let config = config_of::<2>(opts, limits);
            let allocator = ClosedFormAllocator::new(**m, &config)
                .map_err(|e| errors::config(e.to_string()))?;
            let cell = std::sync::Arc::new(std::sync::Mutex::new(allocator));
            let reader = cell.clone();
            let last_error = move || {
                reader
                    .lock()
                    .ok()
                    .and_then(|a| a.last_error())
                    .map(|e| e.to_string())
            };
            AnySolver::N2(Solver::ClosedForm(
                Box::new(ClosedFormCell(cell)),
                Box::new(last_error),
            ))
        }
        _ => smqt_sim::with_model!(&model, m => AnySolver::from(build_n(m, opts, limits)?)),
    })
}

/// Reads `method`, `thrust_max` (None, a scalar or (N,), N) and `weights` ((N,), > 0).
pub fn parse_options(
    n: usize,
    method: &str,
    thrust_max: Option<&Bound<'_, PyAny>>,
    weights: Option<&Bound<'_, PyAny>>,
) -> PyResult<Options> {
    let method = Method::parse(method)?;
    let thrust_max = match thrust_max {
        None => None,
        Some(t) if t.is_none() => None,
        Some(t) => {
            let a = convert::to_array(t, "thrust_max")?;
            let v = match a.shape.as_slice() {
                [] => vec![a.data[0]; n],
                [k] if *k == n => a.data,
                s => {
                    return Err(errors::input(format!(
                        "thrust_max: expected a scalar or shape ({n},), got shape {s:?}"
                    )))
                }
            };
            if v.iter().any(|x| x.is_nan() || *x <= 0.0) {
                return Err(errors::config(
                    "thrust_max: must be positive (N); inf for no limit",
                ));
            }
            Some(v)
        }
    };
    let weights = match weights {
        None => None,
        Some(w) if w.is_none() => None,
        Some(w) => {
            let v = convert::array_of_shape(w, "weights", &[n])?;
            if v.iter().any(|x| *x <= 0.0) {
                return Err(errors::config("weights: must be positive and finite"));
            }
            Some(v)
        }
    };
    Ok(Options {
        method,
        thrust_max,
        weights,
    })
}

/// The result of one allocation.
#[pyclass(module = "smqt", name = "AllocationResult", frozen, get_all)]
pub struct PyAllocation {
    /// Thrusts Γᵢ, tool frame (N), shape (N, 3). Every Γᵢ is in its joint cone (and thrust ball).
    pub gammas: Py<PyAny>,
    /// "optimal" (the wrench is produced), "best_effort" (it cannot be: Γ solves the soft
    /// problem ½Σwᵢ|Γᵢ|² + ρ/2|W_r(BΓ − w)|²), "max_iterations" or "error".
    pub status: &'static str,
    /// Wrench residual BΓ − [F_d; M_d], tool frame (N, N·m), shape (6,).
    pub residual: Py<PyAny>,
    /// Solver iterations (0 for the closed form).
    pub iterations: u32,
    /// Objective ½ Σ wᵢ|Γᵢ|² at Γ (N²).
    pub objective: f64,
    /// A lower bound on the optimal objective from the dual, when the method has one.
    pub dual_bound: Option<f64>,
    /// The method that produced it.
    pub method: &'static str,
    /// Why the closed form gave no exact solution (closed-form only), else None.
    pub message: Option<String>,
}

#[pymethods]
impl PyAllocation {
    /// True when status is "optimal".
    #[getter]
    fn feasible(&self) -> bool {
        self.status == "optimal"
    }
    /// Thrust magnitudes λᵢ = |Γᵢ| (N), shape (N,).
    #[getter]
    fn thrusts<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let g = self.gammas.bind(py);
        let np = py.import("numpy")?;
        np.getattr("linalg")?
            .getattr("norm")?
            .call((g,), Some(&[("axis", 1)].into_py_dict(py)?))
    }
    fn __repr__(&self, py: Python<'_>) -> String {
        let res = self
            .residual
            .bind(py)
            .call_method0("__abs__")
            .and_then(|a| a.call_method0("max"))
            .and_then(|m| m.extract::<f64>())
            .unwrap_or(f64::NAN);
        format!(
            "AllocationResult(method='{}', status='{}', iterations={}, objective={:.6e}, max|residual|={:.3e})",
            self.method, self.status, self.iterations, self.objective, res
        )
    }
}

use pyo3::types::IntoPyDict;

fn to_py<const N: usize>(
    py: Python<'_>,
    a: &Allocation<N>,
    method: Method,
    message: Option<String>,
) -> PyResult<PyAllocation> {
    Ok(PyAllocation {
        gammas: py_vec3s(py, &a.gammas)?.unbind(),
        status: status_name(a.status),
        residual: py_vec6(py, &a.residual.to_vector()).unbind(),
        iterations: a.iterations,
        objective: a.objective,
        dual_bound: a.dual_bound,
        method: method.name(),
        message,
    })
}

/// Runs one allocation and wraps the result.
pub fn run(
    py: Python<'_>,
    solver: &mut AnySolver,
    method: Method,
    wrench: &Wrench,
    fresh: bool,
) -> PyResult<PyAllocation> {
    macro_rules! go {
        ($s:expr) => {{
            if fresh {
                $s.reset();
            }
            let a = $s.allocate(wrench);
            to_py(py, &a, method, $s.last_message())
        }};
    }
    dispatch_sized!(solver, AnySolver, s => go!(s))
}

fn wrench_arg(force: &Bound<'_, PyAny>, moment: &Bound<'_, PyAny>) -> PyResult<Wrench> {
    Ok(Wrench::new(
        convert::vec3(force, "force")?,
        convert::vec3(moment, "moment")?,
    ))
}

fn strict_check(r: PyAllocation, strict: bool, wrench: &Wrench) -> PyResult<PyAllocation> {
    if strict && r.status != "optimal" {
        let w = wrench.to_vector();
        let detail = r
            .message
            .clone()
            .map(|m| format!(": {m}"))
            .unwrap_or_default();
        return Err(errors::infeasible(format!(
            "the wrench [F; M] = [{:.4}, {:.4}, {:.4}; {:.4}, {:.4}, {:.4}] (tool frame, N, N·m) \
             cannot be produced under the joint cones and thrust limits (status {}){detail}",
            w[0], w[1], w[2], w[3], w[4], w[5], r.status
        )));
    }
    Ok(r)
}

/// Allocates the tool-frame wrench [F_d; M_d] to thrusts Γᵢ by the SOCP (6)-(7).
///
/// `force` F_d (3,), tool frame (N); `moment` M_d (3,), tool frame, about the tool's centre of mass
/// (N·m). `method`: "realtime" (default; semi-smooth Newton on the 6-variable dual, the flight
/// code), "clarabel" (interior point) or "closed-form" (S2QT, eq. 16, N = 2). `thrust_max`: None
/// uses the model's limits λ_max,i = 4 f_max; a scalar or (N,) array overrides them (N); `inf`
/// removes them. `weights`: objective weights wᵢ > 0, shape (N,). `strict`: raise InfeasibleError
/// instead of returning a best-effort result when the wrench cannot be produced.
///
/// Stateless: every call starts from the same (cold) solver state, so equal inputs give equal
/// results. Use `smqt.Allocator` for warm-started sequences.
#[pyfunction]
#[pyo3(signature = (model, force, moment, method="realtime", thrust_max=None, weights=None, strict=false))]
#[allow(clippy::too_many_arguments)]
pub fn allocate(
    py: Python<'_>,
    model: &Bound<'_, PyAny>,
    force: &Bound<'_, PyAny>,
    moment: &Bound<'_, PyAny>,
    method: &str,
    thrust_max: Option<&Bound<'_, PyAny>>,
    weights: Option<&Bound<'_, PyAny>>,
    strict: bool,
) -> PyResult<PyAllocation> {
    let model = PyModel::arg(model)?;
    let m = &model.get().inner;
    let wrench = wrench_arg(force, moment)?;
    let opts = parse_options(m.quad_count(), method, thrust_max, weights)?;
    let mut cache = model.get().cache.lock().unwrap_or_else(|p| p.into_inner());
    let solver = cache.get_or_build(opts.key(), || build(m, &opts))?;
    let r = run(py, solver, opts.method, &wrench, true)?;
    drop(cache);
    strict_check(r, strict, &wrench)
}

/// A stateful allocator: built once for a model, warm-started from its previous solution on each
/// call (what a flight computer runs every control tick). Same options as `smqt.allocate`.
#[pyclass(module = "smqt", name = "Allocator")]
pub struct PyAllocator {
    solver: std::sync::Mutex<AnySolver>,
    opts: Options,
    n: usize,
}

#[pymethods]
impl PyAllocator {
    #[new]
    #[pyo3(signature = (model, method="realtime", thrust_max=None, weights=None))]
    fn new(
        model: &Bound<'_, PyAny>,
        method: &str,
        thrust_max: Option<&Bound<'_, PyAny>>,
        weights: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Self> {
        let model = PyModel::arg(model)?;
        let m = &model.get().inner;
        let opts = parse_options(m.quad_count(), method, thrust_max, weights)?;
        Ok(Self {
            solver: std::sync::Mutex::new(build(m, &opts)?),
            n: m.quad_count(),
            opts,
        })
    }

    /// Allocates [F_d; M_d] (tool frame; N and N·m), warm-started from the previous call.
    #[pyo3(signature = (force, moment, strict=false))]
    fn allocate(
        &self,
        py: Python<'_>,
        force: &Bound<'_, PyAny>,
        moment: &Bound<'_, PyAny>,
        strict: bool,
    ) -> PyResult<PyAllocation> {
        let wrench = wrench_arg(force, moment)?;
        let mut s = self.solver.lock().unwrap_or_else(|p| p.into_inner());
        let r = run(py, &mut s, self.opts.method, &wrench, false)?;
        drop(s);
        strict_check(r, strict, &wrench)
    }

    /// Forgets the warm start (the next call starts cold).
    fn reset(&self) {
        let mut s = self.solver.lock().unwrap_or_else(|p| p.into_inner());
        dispatch_sized!(&mut *s, AnySolver, s => s.reset())
    }

    /// The method ("realtime", "clarabel" or "closed-form").
    #[getter]
    fn method(&self) -> &'static str {
        self.opts.method.name()
    }

    /// Number of quadrotors.
    #[getter]
    fn n(&self) -> usize {
        self.n
    }

    fn __repr__(&self) -> String {
        format!(
            "Allocator(method='{}', n={})",
            self.opts.method.name(),
            self.n
        )
    }
}
