//! Exploration by what a measurement can change: the knowledge gradient over plans.
//!
//! An exploring episode measures every pair of the plan it follows, once. Of the plans that could still be the
//! best (the best plans of posterior draws, the greedy plan and the optimistic one), it follows the one whose
//! measurement is expected to lower the estimated time of the plan the learner would then choose the most:
//! `E[mean'(greedy) - min over plans of mean']`, the knowledge gradient of Frazier, Powell and Dayanik (2009) with a
//! whole plan as one measurement. The expectation is over what-if outcomes drawn from the joint posterior (each
//! pair's time times its noise); every candidate is scored on the same outcomes, so candidates differ by what they
//! measure, not by the luck of their draws.
//! A plan whose pairs are all known well changes nothing and scores 0; where nothing can change the plan, the
//! optimistic plan is followed.

use std::collections::BTreeSet;

use ipc_types::PartId;

use crate::rng::SeededRng;
use crate::supply::Supply;
use crate::tables::EtState;

use super::estimates::standard_normal;
use super::{DurationPrior, Edge, Estimates, ModelParams, StateGraph, plan_pairs_after};

/// Relative differences of times below this are rounding, not knowledge.
pub(super) const RESOLUTION: f64 = 1e-9;

/// Costs of the edges known to be feasible; the others are not usable.
fn usable(costs: &[f64]) -> impl Fn(&Edge) -> f64 + '_ {
    move |e: &Edge| if e.known { costs[e.pair as usize] } else { f64::INFINITY }
}

/// The plan from `at` whose measurement is expected to improve the chosen plan the most (see the module's docs),
/// or the optimistic one where no measurement is expected to change anything; None if no plan is usable. Plans are
/// compared by completion time under `supply` (as seen from the product's time at `at`).
pub fn most_informative_plan(
    graph: &StateGraph,
    estimates: &Estimates,
    prior: Option<&DurationPrior>,
    params: &ModelParams,
    at: EtState,
    supply: &Supply,
    rng: &mut SeededRng,
) -> Option<Vec<PartId>> {
    let optimistic = estimates.optimistic(params.beta);
    let (fallback, _) = graph.best_plan_supplied(at, supply, usable(&optimistic))?;
    let (greedy, _) = graph.best_plan_supplied(at, supply, usable(&estimates.mean))?;
    let mut candidates = BTreeSet::from([greedy.clone(), fallback.clone()]);
    let mut draw = vec![0.0; estimates.mean.len()];
    for _ in 0..params.candidate_draws {
        estimates.draw(rng, &mut draw);
        if let Some((plan, _)) = graph.best_plan_supplied(at, supply, usable(&draw)) {
            candidates.insert(plan);
        }
    }
    if candidates.len() == 1 {
        return Some(fallback);
    }
    // What-if outcomes of measuring every pair once: a posterior draw of the times, each with its noise.
    let outcomes: Vec<Vec<f64>> = (0..params.outcome_draws)
        .map(|_| {
            estimates.draw(rng, &mut draw);
            draw.iter().map(|&t| (t * (1.0 + estimates.noise * standard_normal(rng))).max(0.0)).collect()
        })
        .collect();
    let greedy_pairs = plan_pairs_after(estimates.parts, at.last, &greedy);
    // Gains within rounding of each other must not decide: the measured times of a run and of its replay through
    // processes differ in their last bits, and the plan must not.
    let resolution = RESOLUTION * greedy_pairs.iter().map(|&p| estimates.mean[p]).sum::<f64>().max(1.0);
    let mut best: Option<(f64, &Vec<PartId>)> = None;
    for plan in &candidates {
        let pairs = plan_pairs_after(estimates.parts, at.last, plan);
        let mut gain = 0.0;
        for outcome in &outcomes {
            let after = estimates.with_measured(pairs.iter().map(|&p| (p, outcome[p])), prior, params);
            let Some((_, best_after)) = graph.best_plan_supplied(at, supply, usable(&after.mean)) else {
                continue;
            };
            let greedy_after: f64 = if supply.waits() {
                supply.completion(greedy.iter().zip(&greedy_pairs).map(|(&k, &p)| (k, after.mean[p])))
            } else {
                greedy_pairs.iter().map(|&p| after.mean[p]).sum()
            };
            gain += greedy_after - best_after;
        }
        let gain = gain / outcomes.len().max(1) as f64;
        if best.is_none_or(|(g, _)| gain > g + resolution) {
            best = Some((gain, plan));
        }
    }
    match best {
        Some((gain, plan)) if gain > resolution => Some(plan.clone()),
        _ => Some(fallback),
    }
}
