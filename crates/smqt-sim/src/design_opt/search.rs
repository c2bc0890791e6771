//! The outer search (feature `optimize`): CMA-ES (the `cmaes` crate) or particle swarm (the
//! `argmin` crate's SPSO-2011 variant) over the normalised decision space $[0,1]^d$ of
//! [`super::problem`], seeded.
//!
//! **Reproducible on any number of cores.** Each generation's candidates are drawn from the
//! seeded generator on one thread, in order; only their evaluations run in parallel (rayon),
//! each a pure function of its candidate (clarabel is deterministic), and the costs are
//! collected in candidate order. So the same file and seed give the same design bit for bit,
//! whatever the thread count (the test `same_seed_same_design_on_one_and_two_threads`).
//!
//! Box bounds by repair: CMA-ES samples all of $\mathbb R^d$ and each sample is reflected into
//! the box ([`super::problem::reflect`]; a periodic variable — an outline's arc length — is
//! wrapped, [`super::problem::wrap`]) before it is scored; PSO clamps (argmin). Both see the
//! penalised cost of [`super::problem`].

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::particleswarm::ParticleSwarm;
use rand::SeedableRng;

use super::problem::Problem;
use super::spec::{Algorithm, OptimizerSpec};

/// What a search returns.
#[derive(Clone, Debug, PartialEq)]
pub struct SearchResult {
    /// The best point found, in $[0,1]^d$ (repaired).
    pub x: Vec<f64>,
    /// Its cost.
    pub cost: f64,
    /// Objective evaluations spent.
    pub evaluations: u64,
    /// Generations (CMA-ES) or iterations (PSO, counting the initial swarm).
    pub generations: u64,
}

/// Default PSO swarm size (SPSO 2011 uses 40 for any d; 20 keeps more generations in a small
/// budget, and the comparison in docs/DESIGN_OPTIMISATION.md was run with it).
pub const PSO_PARTICLES: u64 = 20;

/// Runs the search of `opt` on `problem` from `start` (CMA-ES's initial mean; PSO ignores it).
pub fn search<const N: usize>(
    problem: &Problem<N>,
    opt: &OptimizerSpec,
    start: &[f64],
) -> Result<SearchResult, String> {
    let d = problem.dimension();
    if d == 0 {
        // nothing to search: the start is the design
        let cost = problem.evaluate(start).cost;
        return Ok(SearchResult {
            x: start.to_vec(),
            cost,
            evaluations: 1,
            generations: 0,
        });
    }
    match opt.algorithm {
        Algorithm::Cmaes => cmaes_search(problem, opt, start),
        Algorithm::Pso => pso_search(problem, opt),
    }
}

fn cmaes_search<const N: usize>(
    problem: &Problem<N>,
    opt: &OptimizerSpec,
    start: &[f64],
) -> Result<SearchResult, String> {
    let d = problem.dimension();
    let objective = |x: &cmaes::DVector<f64>| {
        let y = problem.repair(x.as_slice());
        problem.evaluate(&y).cost
    };
    let mut options = cmaes::CMAESOptions::new(start.to_vec(), opt.initial_step)
        .max_function_evals(opt.budget as usize)
        .seed(opt.seed);
    if let Some(p) = opt.population {
        options = options.population_size(p as usize);
    }
    let mut es = options
        .build(objective)
        .map_err(|e| format!("CMA-ES options (d = {d}): {e:?}"))?;
    let _ = es.run_parallel();
    let best = es
        .overall_best_individual()
        .ok_or_else(|| "CMA-ES evaluated no candidate".to_string())?;
    Ok(SearchResult {
        x: problem.repair(best.point.as_slice()),
        cost: best.value,
        evaluations: es.function_evals() as u64,
        generations: es.generation() as u64,
    })
}

/// The cost function argmin sees (its bulk evaluation is parallel: feature `rayon`).
struct Cost<'a, const N: usize>(&'a Problem<N>);

impl<const N: usize> CostFunction for Cost<'_, N> {
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, x: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.0.evaluate(x).cost)
    }
}

fn pso_search<const N: usize>(
    problem: &Problem<N>,
    opt: &OptimizerSpec,
) -> Result<SearchResult, String> {
    let d = problem.dimension();
    let particles = opt
        .population
        .unwrap_or(PSO_PARTICLES)
        .min(opt.budget)
        .max(2);
    // the initial swarm is one evaluation per particle, then one per particle per iteration
    let iterations = (opt.budget / particles).saturating_sub(1);
    let solver = ParticleSwarm::new((vec![0.0; d], vec![1.0; d]), particles as usize)
        .with_rng_generator(rand_chacha::ChaCha8Rng::seed_from_u64(opt.seed));
    let res = Executor::new(Cost(problem), solver)
        .configure(|s| s.max_iters(iterations))
        .run()
        .map_err(|e| format!("particle swarm: {e}"))?;
    let state = res.state();
    let best = state
        .get_best_param()
        .ok_or_else(|| "particle swarm evaluated no candidate".to_string())?;
    let x: Vec<f64> = best.position.iter().map(|v| v.clamp(0.0, 1.0)).collect();
    Ok(SearchResult {
        cost: best.cost,
        x,
        evaluations: particles * (state.get_iter() + 1),
        generations: state.get_iter() + 1,
    })
}
