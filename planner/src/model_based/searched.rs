//! The model strategy on cells too large for the state graph: every plan found by the best-first search of
//! [`crate::search`], which asks the twin, by key, only for the nodes it reaches.
//!
//! Up to [`STATE_WALK_PARTS`] parts the learner builds the [`StateGraph`](super::StateGraph) of every feasible
//! node and runs dynamic programs over it. Beyond, a cell has too many states for that (a 24-part cell can have
//! millions), so here the graph is never built: the search's step function is "vetted here" (skill and transit
//! passed by the twin, not flagged), and a key the twin has not answered yet is asked on the spot. Since the twin
//! answers by key, a search touches tens of new keys at most, and the map the paper's phase 1 builds is never
//! needed whole: whatever a plan needs, the search has asked. The same plan therefore never runs into a dead end,
//! and never sends a skill the twin did not pass.
//!
//! The stopping rule needs only a lower bound per posterior draw: the greedy plan is within the tolerance of a
//! draw's best plan when the draw's proven lower bound is at least greedy / (1 + tolerance). A search that stops at
//! its limit before it can say so counts the draw as outside the tolerance (the rule stays on the safe side).

use ipc_types::{Outcome, PartId};

use crate::learning::LearningState;
use crate::rng::SeededRng;
use crate::search::{Costs, SearchLimits, Searched, best_plan_until};
use crate::supply::Supply;
use crate::tables::{EtState, unassembled};
use crate::twin::TwinEvaluator;

use super::{Estimates, StopCheck, StopQuestion, pair_cost};

pub use crate::search::STATE_WALK_PARTS;

/// The most keys of one skill that phase 1 asks the twin for, to know its rule whole, on a cell planned by search.
pub const RULE_KEYS: usize = 1 << 10;

/// Expansions one stopping-rule draw may take to prove its bound.
const DRAW_EXPANSIONS: usize = 20_000;

/// The most posterior draws per check: each is a search here, not a pass over a graph, so a check of `samples`
/// draws would keep the robot waiting; with 32 draws at a confidence of 0.95 a check ends at its second miss.
pub(super) const MAX_DRAWS: usize = 32;

/// Whether `ls`'s cell is planned by search rather than over the state graph.
pub fn by_search(ls: &LearningState) -> bool {
    ls.parts() > STATE_WALK_PARTS
}

/// The skills that may be taken at `at`: with pre-training, those the twin passed there (asked now where the key
/// is not known yet) and no operator flagged; without, every skill not known to have failed there.
/// `new_failures` counts the evaluations asked now that failed.
pub(super) fn steps<S>(
    ls: &mut LearningState,
    twin: &mut dyn TwinEvaluator<Stop = S>,
    pretrained: bool,
    failed: &std::collections::BTreeSet<(EtState, PartId)>,
    at: EtState,
    new_failures: &mut u32,
) -> Result<Vec<PartId>, S> {
    let mut out = Vec::new();
    for k in unassembled(at.state, ls.parts()) {
        if !pretrained {
            if !failed.contains(&(at, k)) {
                out.push(k);
            }
            continue;
        }
        if ls.flags.is_flagged(at.state, k) {
            continue;
        }
        let new = ls.known_skill(at.state, k).is_none();
        if ls.skill(twin, at.state, k)? != Outcome::Success {
            *new_failures += u32::from(new);
            continue;
        }
        let new = ls.known_transit(at.state, at.last, k).is_none();
        if ls.transit(twin, at.state, at.last, k)? != Outcome::Success {
            *new_failures += u32::from(new);
            continue;
        }
        if !ls.evaluations.leaves_a_way(ls.cell.fingerprint, at.state, k, ls.parts(), false) {
            continue;
        }
        out.push(k);
    }
    Ok(out)
}

/// What an exploring episode's search may take: its optimistic costs are uncertain by design, so the best plan the
/// search holds by then (or once it is within 0.1 % of the best) is as good a plan to measure as the proven one,
/// which can take ten times longer.
pub(super) fn exploring_limits() -> SearchLimits {
    SearchLimits { expansions: 30_000, gap: 0.001, ..SearchLimits::default() }
}

/// What the search for the greedy plan (posterior means) may take: within 0.05 % of the best plan, a tenth of the
/// stopping rule's tolerance, it stops; at its budget it answers with its plan and the gap it proved (the review
/// says both), so that the robot does not wait on a proof that changes nothing it would do.
pub(super) fn greedy_limits() -> SearchLimits {
    SearchLimits { expansions: 100_000, gap: 0.000_5, ..SearchLimits::default() }
}

/// The plan of least cost from `at` under `pair_costs` (by [`super::pair_index`]), and that cost, with the proven
/// lower bound; within `limits`, the best plan the search found by then, `hint` (the plan followed before) among
/// the candidates. Skills wait for their parts as `supply` says (as seen from the product's time at `at`): the
/// cost is then the completion time.
#[allow(clippy::too_many_arguments)]
pub(super) fn best_plan_from<S>(
    ls: &mut LearningState,
    twin: &mut dyn TwinEvaluator<Stop = S>,
    pretrained: bool,
    failed: &std::collections::BTreeSet<(EtState, PartId)>,
    at: EtState,
    pair_costs: &[f64],
    supply: &Supply,
    limits: SearchLimits,
    hint: &[PartId],
    new_failures: &mut u32,
) -> Result<Searched, S> {
    let parts = ls.parts();
    let cost = pair_cost(parts, pair_costs);
    let costs = ruled_costs(ls, &cost).with_supply(supply);
    let steps_at = &mut |node| steps(ls, twin, pretrained, failed, node, new_failures);
    best_plan_until(parts, at, &costs, steps_at, limits, hint, &mut || false)
}

/// The fastest complete plan under `pair_costs` (by [`super::pair_index`]) over what the twin passes, with its
/// proven lower bound: the rules of every skill with at most [`RULE_KEYS`] keys asked of the twin first
/// (so that the bound sees the pairs no plan holds), then the search within `limits` or until `stop()`. The one
/// proof behind `twinplan optimum`, for any number of parts.
pub fn prove<S>(
    ls: &mut LearningState,
    twin: &mut dyn TwinEvaluator<Stop = S>,
    pair_costs: &[f64],
    limits: SearchLimits,
    stop: &mut dyn FnMut() -> bool,
) -> Result<Searched, S> {
    ls.learn_rules(twin, RULE_KEYS)?;
    let parts = ls.parts();
    let cost = pair_cost(parts, pair_costs);
    let costs = ruled_costs(ls, &cost).with_supply(&ls.supply);
    let none = std::collections::BTreeSet::new();
    let mut ignored = 0u32;
    best_plan_until(
        parts,
        EtState::START,
        &costs,
        &mut |node| steps(ls, twin, true, &none, node, &mut ignored),
        limits,
        &[],
        stop,
    )
}

/// The search's costs under `cost`, without the pairs the twin's rules leave out of every plan (a key never
/// answered counts as possible: the rules are only as complete as the keys the twin was asked).
pub(super) fn ruled_costs(ls: &LearningState, cost: &dyn Fn(Option<PartId>, PartId) -> f64) -> Costs {
    let fingerprint = ls.cell.fingerprint;
    Costs::ruled(ls.parts(), cost, &|j, k| ls.evaluations.may_follow(fingerprint, j, k, false))
}

/// The stopping rule's statistic by search (see the module's text): up to the question's samples (at most
/// `MAX_DRAWS`) of joint posterior draws; in each, whether the plan is provably within the tolerance of the draw's
/// best plan over what the twin passed.
pub(super) fn stop_check<S>(
    ls: &mut LearningState,
    twin: &mut dyn TwinEvaluator<Stop = S>,
    estimates: &Estimates,
    question: StopQuestion<'_>,
    rng: &mut SeededRng,
) -> Result<StopCheck, S> {
    let parts = ls.parts();
    let none = std::collections::BTreeSet::new();
    let mut ignored = 0u32;
    let supply = ls.supply.clone();
    let (plan, tolerance) = (question.plan, question.tolerance);
    let question = StopQuestion { samples: question.samples.min(MAX_DRAWS), ..question };
    super::stopping::tally_draws(estimates, &supply, question, rng, |draw, cost_of_plan| {
        let cost = pair_cost(parts, draw);
        let costs = ruled_costs(ls, &cost).with_supply(&supply);
        // The draw's best plan is not needed, only whether any plan beats the greedy one by more than the tolerance:
        // a bound that proves none does, or a plan that does (then the draw is a miss at once). The greedy plan
        // itself starts the search, so that only plans cheaper than it are looked at.
        let enough = cost_of_plan / (1.0 + tolerance) - 1e-9;
        let limits = SearchLimits { expansions: DRAW_EXPANSIONS, enough, beaten: enough, ..SearchLimits::default() };
        let steps_at = &mut |n| steps(ls, twin, true, &none, n, &mut ignored);
        let found = best_plan_until(parts, EtState::START, &costs, steps_at, limits, plan, &mut || false)?;
        let bound = found.lower_bound;
        let within = bound.is_finite() && crate::optimum::within_tolerance(cost_of_plan, bound, tolerance);
        // A draw stopped early knows a plan at most this good, and never one worse than the greedy plan itself.
        let best = found.plan.as_ref().map_or(bound, |(_, c)| *c);
        Ok((within, best.min(cost_of_plan)))
    })
}
