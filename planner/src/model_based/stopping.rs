//! The stopping rule: how sure the learner is that its greedy plan is within the tolerance of the best.

use ipc_types::PartId;
use serde::Serialize;

use crate::rng::SeededRng;
use crate::supply::Supply;

use super::graph::START;
use super::{Edge, Estimates, StateGraph, plan_pairs};

/// What the stopping rule found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StopCheck {
    /// The share of posterior draws in which the plan is within the tolerance of the draw's best plan.
    pub p_within: f64,
    /// The mean over the draws of the plan's excess over the draw's best, percent: the learner's own estimate of
    /// its regret.
    pub expected_regret_pct: f64,
}

/// What the stopping rule asks of a plan: is it within `tolerance` (a fraction) of the best plan in at least the
/// `confidence` share of up to `samples` posterior draws? Without `confidence`, every draw is made (the figures
/// alone are wanted); with it, the draws end as soon as more than `(1 - confidence) * samples` of them have the
/// plan outside the tolerance: the rule cannot fire then, whatever the remaining draws say.
#[derive(Debug, Clone, Copy)]
pub struct StopQuestion<'a> {
    pub plan: &'a [PartId],
    pub tolerance: f64,
    pub samples: usize,
    pub confidence: Option<f64>,
}

/// The stopping rule's statistic, from the learner's own estimates only: draws of every pair's time from the
/// posterior ([`Estimates::draw`]: jointly where pairs share what the robot shows); in each, the best plan over
/// `graph` (every edge usable: what is untried counts as possible) and the cost of the plan, both by completion
/// time under `supply`. The figures are those of the draws made.
pub fn stop_check(
    graph: &StateGraph,
    estimates: &Estimates,
    supply: &Supply,
    question: StopQuestion<'_>,
    rng: &mut SeededRng,
) -> StopCheck {
    let (mut value, mut choice) = (Vec::new(), Vec::new());
    let tolerance = question.tolerance;
    let judged = tally_draws::<std::convert::Infallible>(estimates, supply, question, rng, |draw, cost| {
        let best = if supply.waits() {
            graph.least_completion(crate::tables::EtState::START, supply, |e: &Edge| draw[e.pair as usize])
        } else {
            graph.solve(|e: &Edge| draw[e.pair as usize], &mut value, &mut choice);
            value.get(START).copied().unwrap_or(f64::INFINITY)
        };
        Ok((crate::optimum::within_tolerance(cost, best, tolerance), best))
    });
    let Ok(check) = judged;
    check
}

/// The draws of a stopping-rule check, however each is judged: `judge(draw, cost of plan)` says whether the plan is
/// within the tolerance in that draw and what the draw's best plan costs (for the regret estimate), or why it
/// cannot (its twin stopped). The early end with `confidence` is [`StopQuestion`]'s.
pub(super) fn tally_draws<S>(
    estimates: &Estimates,
    supply: &Supply,
    question: StopQuestion<'_>,
    rng: &mut SeededRng,
    mut judge: impl FnMut(&[f64], f64) -> Result<(bool, f64), S>,
) -> Result<StopCheck, S> {
    let StopQuestion { plan, samples, confidence, .. } = question;
    let pairs = plan_pairs(estimates.parts, plan);
    let mut draw = vec![0.0; estimates.mean.len()];
    let (mut within, mut regret) = (0usize, 0.0);
    let allowed_misses = confidence.map_or(f64::INFINITY, |c| (1.0 - c) * samples as f64);
    let mut drawn = 0usize;
    while drawn < samples {
        drawn += 1;
        estimates.draw(rng, &mut draw);
        let cost: f64 = if supply.waits() {
            supply.completion(plan.iter().zip(&pairs).map(|(&k, &p)| (k, draw[p])))
        } else {
            pairs.iter().map(|&p| draw[p]).sum()
        };
        let (is_within, best) = judge(&draw, cost)?;
        if is_within {
            within += 1;
        }
        if best.is_finite() && best > 0.0 {
            regret += (cost - best) / best;
        }
        if (drawn - within) as f64 > allowed_misses {
            break;
        }
    }
    let n = drawn.max(1) as f64;
    Ok(StopCheck { p_within: within as f64 / n, expected_regret_pct: 100.0 * regret / n })
}
