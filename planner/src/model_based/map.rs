//! Phase 1 of the model strategy: the twin's complete map.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{Outcome, PartId};

use crate::agents::TwinEpisode;
use crate::learning::LearningState;
use crate::tables::{EtState, unassembled};
use crate::twin::TwinEvaluator;

use super::explore::RESOLUTION;
use super::searched::RULE_KEYS;
use super::{Edge, StateGraph, pair_index};

/// Phase 1 of the model strategy: the twin's complete map, in twin episodes.
#[derive(Debug, Clone, Default)]
pub struct TwinMap {
    /// Nodes below which everything is known.
    done: BTreeSet<EtState>,
    /// On a cell planned by search: a search has run, asking the twin for every key it reached. Every later
    /// plan is searched the same way, so nothing is left for a map to learn in advance.
    searched: bool,
}

impl TwinMap {
    /// Whether nothing reachable from the start is unknown. Asks nothing of the twin.
    pub fn is_complete(&mut self, ls: &LearningState) -> bool {
        if super::by_search(ls) {
            return self.searched;
        }
        self.is_done(ls, EtState::START, &mut BTreeMap::new())
    }

    /// One twin episode: from the start, evaluate every skill of the state (and the transit from the last skill
    /// into each feasible one) where that is not known yet, then walk on by a feasible skill to a node below which
    /// something is unknown, chosen at random; until the full assembly, or a node with nothing unknown below it
    /// (a dead end the twin has now mapped, or a known part of the map). Failures are the impossible skills and
    /// transits evaluated; valid means the walk reached the full assembly.
    pub fn episode<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
    ) -> Result<TwinEpisode, S> {
        self.walk(ls, twin, None)
    }

    /// The same walk, guided by `costs` (seconds per pair, by pair index) instead of chance: at each node, the
    /// skill on the cheapest completion as far as the twin has not ruled anything out (every skill not known to
    /// fail counts as possible), ties to the lowest id. While the robot learns beside the twin, the map then
    /// reaches the states of the plans that are likely best first, and the robot can use them episodes earlier.
    pub fn guided_episode<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        costs: &[f64],
    ) -> Result<TwinEpisode, S> {
        self.walk(ls, twin, Some(costs))
    }

    fn walk<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        costs: Option<&[f64]>,
    ) -> Result<TwinEpisode, S> {
        if super::by_search(ls) {
            return self.search(ls, twin, costs);
        }
        let guide = costs.map(|costs| {
            let graph = StateGraph::possible(ls);
            let (mut value, mut choice) = (Vec::new(), Vec::new());
            graph.solve(|e: &Edge| costs.get(e.pair as usize).copied().unwrap_or(0.0), &mut value, &mut choice);
            (graph, value, costs)
        });
        let full = ls.cell.full();
        let mut at = EtState::START;
        // Where skills wait for their parts, the cheapest completion depends on when a node is reached: the walk
        // keeps the time of its guide's costs and asks the forward pass for the rest.
        let supply = ls.supply.clone();
        let mut elapsed = 0.0;
        let mut ep = TwinEpisode { failures: 0, valid: false, steps: 0, et_updates: 0 };
        ls.counters.twin_episodes += 1;
        loop {
            if at.assembled() == full {
                ep.valid = true;
                break;
            }
            let mut feasible = Vec::new();
            for k in unassembled(at.state, ls.parts()) {
                let new = ls.known_skill(at.state, k).is_none();
                let ok = ls.skill(twin, at.state, k)?.is_success();
                if new && !ok {
                    ep.failures += 1;
                }
                if !ok || ls.flags.is_flagged(at.state, k) {
                    continue;
                }
                let new = ls.known_transit(at.state, at.last, k).is_none();
                let ok = ls.transit(twin, at.state, at.last, k)?.is_success();
                if new && !ok {
                    ep.failures += 1;
                }
                if ok {
                    feasible.push(k);
                }
            }
            let mut memo = BTreeMap::new();
            // The last skill completes the assembly even where nothing is left to learn.
            let open: Vec<PartId> = feasible
                .into_iter()
                .filter(|&k| at.after(k).assembled() == full || !self.is_done(ls, at.after(k), &mut memo))
                .collect();
            let next = match &guide {
                Some((graph, value, costs)) => open
                    .iter()
                    .map(|&k| {
                        let pair = pair_index(ls.parts(), at.last, k);
                        let step = costs.get(pair).copied().unwrap_or(0.0);
                        if supply.waits() {
                            let then = supply.after(elapsed, k, step);
                            let cost = |e: &Edge| costs.get(e.pair as usize).copied().unwrap_or(0.0);
                            return (then + graph.least_completion(at.after(k), &supply.since(then), cost), k);
                        }
                        let rest = graph.node_of(at.after(k)).map_or(f64::INFINITY, |n| value[n]);
                        (step + rest, k)
                    })
                    // Within rounding of each other (symmetric parts, times that differ in their last bits
                    // between a run and its replay) the lower id goes first.
                    .fold(None, |best: Option<(f64, PartId)>, (v, k)| {
                        let margin = |b: f64| if b.is_finite() { RESOLUTION * b.abs().max(1.0) } else { 0.0 };
                        let better = best.is_none_or(|(b, _)| v < b - margin(b));
                        if better { Some((v, k)) } else { best }
                    })
                    .map(|(_, k)| k),
                None => ls.rng.choose(&open),
            };
            let Some(k) = next else {
                self.done.insert(at);
                break;
            };
            ep.steps += 1;
            if let Some((_, _, costs)) = &guide {
                elapsed =
                    supply.after(elapsed, k, costs.get(pair_index(ls.parts(), at.last, k)).copied().unwrap_or(0.0));
            }
            at = at.after(k);
        }
        Ok(ep)
    }

    /// The twin episode of a cell planned by search: the best plan over what the twin passes, under `costs` (every
    /// pair alike without), asking the twin for each key the search reaches. Valid when a plan was found.
    fn search<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        costs: Option<&[f64]>,
    ) -> Result<TwinEpisode, S> {
        ls.counters.twin_episodes += 1;
        let mut failures = ls.learn_rules(twin, RULE_KEYS)?;
        let pairs = (ls.parts() + 1) * ls.parts();
        let uniform = vec![1.0; pairs];
        let none = BTreeSet::new();
        let found = super::searched::best_plan_from(
            ls,
            twin,
            true,
            &none,
            EtState::START,
            costs.unwrap_or(&uniform),
            // The map looks for what the twin has not answered: the supply does not change which keys those are.
            &crate::supply::Supply::none(),
            crate::search::SearchLimits::default(),
            &[],
            &mut failures,
        )?
        .plan;
        self.searched = true;
        let steps = found.as_ref().map_or(0, |(plan, _)| u32::try_from(plan.len()).unwrap_or(u32::MAX));
        Ok(TwinEpisode { failures, valid: found.is_some(), steps, et_updates: 0 })
    }

    fn is_done(&mut self, ls: &LearningState, at: EtState, memo: &mut BTreeMap<EtState, bool>) -> bool {
        if at.assembled() == ls.cell.full() || self.done.contains(&at) {
            return true;
        }
        if let Some(&known) = memo.get(&at) {
            return known;
        }
        let mut done = true;
        for k in unassembled(at.state, ls.parts()) {
            match ls.known_skill(at.state, k) {
                None => done = false,
                Some(o) if !o.is_success() || ls.flags.is_flagged(at.state, k) => {}
                Some(_) => match ls.known_transit(at.state, at.last, k) {
                    None => done = false,
                    Some(Outcome::Success) => done = done && self.is_done(ls, at.after(k), memo),
                    Some(_) => {}
                },
            }
            if !done {
                break;
            }
        }
        if done {
            self.done.insert(at);
        }
        memo.insert(at, done);
        done
    }
}
