//! The model-based strategy, `model`: the fastest feasible plan in far fewer physical episodes than the paper's
//! Q-learning, by planning over everything the twin and the robot have said instead of learning values one sample
//! at a time.
//!
//! - Phase 1 maps the twin completely before the robot moves ([`TwinMap`]): twin episodes from the empty state that
//!   evaluate every skill of each state they pass (and the transit into each feasible one from the skill just
//!   done), then walk on to a state below which something is still unknown: along the cheapest completion by the
//!   learner's estimated times where it has the twin's prior, so that a map built beside the robot reaches the
//!   likely best plans first. Each (state, skill) and each transit is evaluated once; the map is complete when
//!   nothing reachable is unknown.
//! - Phase 2 keeps a model of the robot's timing ([`Estimates`]): the time of a skill after a given previous skill,
//!   shared over every state (the simulated robot's timing model of docs/controller.md: it depends on the two
//!   skills, not on what is assembled). With the twin's estimate ([`DurationPrior`], the nominal transit and
//!   motion: biased, since the controller has parameters the twin does not see) a pair's time is the nominal
//!   motion times its skill's factor, plus the nominal transit times one transit factor, plus the pair's own
//!   term; the factors have a joint Gaussian posterior that every measurement informs.
//! - Each exploring physical episode follows, of the plans that could still be best, the one whose measurement is
//!   expected to improve the plan the learner would then choose the most ([`most_informative_plan`], the knowledge
//!   gradient), over a dynamic program on the feasible states ([`StateGraph`]). Without the twin's prior it
//!   follows optimistic costs (posterior mean minus β standard deviations).
//! - The stopping rule ([`stop_check`]) needs no ground truth: over joint posterior draws of every pair's time
//!   (the pairs of one skill move with its factor), the share in which the greedy plan (the dynamic program on
//!   posterior means) is within the tolerance of the best plan of the same draw. Once that share reaches the
//!   confidence, exploration stops, and by default every later episode follows the greedy plan (exploit-only),
//!   which still refines the times of what it executes.
//!
//! With pre-training the learner sends only skills the twin passed (skill and transit), in states from which the
//! twin has found a completion: never an infeasible skill, never a dead end. Without it (no twin: no map, no
//! prior) the same learner treats every untried skill as possible and learns feasibility on the robot, a failure
//! ending the episode.
//!
//! Sans-IO and deterministic: every random choice (the unguided map's walk, the posterior draws) comes from
//! [`LearningState::rng`](crate::learning::LearningState::rng), every map is ordered, and ties go to the lowest skill id.

mod estimates;
mod explore;
mod graph;
mod learner;
mod map;
mod parameters;
mod prior;
mod searched;
mod stopping;
#[cfg(test)]
mod tests;

use ipc_types::PartId;

pub use estimates::Estimates;
pub use explore::most_informative_plan;
pub use graph::{Edge, StateGraph, plan_pairs, plan_pairs_after};
pub use learner::{ModelLearner, PlanProof, Review};
pub use map::TwinMap;
pub use parameters::{AfterStop, ExploreRule, ModelParams};
pub use prior::DurationPrior;
pub use searched::RULE_KEYS;
pub use searched::{by_search, prove};
pub use stopping::{StopCheck, StopQuestion, stop_check};

/// The cost of a step from a table by [`pair_index`], as the search takes it (a pair outside the table may not be
/// taken).
pub fn pair_cost(parts: usize, costs: &[f64]) -> impl Fn(Option<PartId>, PartId) -> f64 + '_ {
    move |last, skill| costs.get(pair_index(parts, last, skill)).copied().unwrap_or(f64::INFINITY)
}

/// The index of the pair (skill after `last`) among `(parts + 1) * parts`: row 0 for the first skill (from home).
pub fn pair_index(parts: usize, last: Option<PartId>, skill: PartId) -> usize {
    last.map_or(0, |j| j.index() + 1) * parts + skill.index()
}
