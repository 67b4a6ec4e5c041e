//! Phase 1 of the model strategy: the twin's complete map.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{Outcome, PartId};

use crate::agents::TwinEpisode;
use crate::learning::LearningState;
use crate::tables::{EtState, unassembled};
use crate::twin::TwinEvaluator;

/// Phase 1 of the model strategy: the twin's complete map, in twin episodes.
#[derive(Debug, Clone, Default)]
pub struct TwinMap {
    /// Nodes below which everything is known.
    done: BTreeSet<EtState>,
}

impl TwinMap {
    /// Whether nothing reachable from the start is unknown. Asks nothing of the twin.
    pub fn is_complete(&mut self, ls: &LearningState) -> bool {
        self.is_done(ls, EtState::START, &mut BTreeMap::new())
    }

    /// One twin episode: from the start, evaluate every skill of the state (and the transit from the last skill
    /// into each feasible one) where that is not known yet, then walk on by a feasible skill to a node below which
    /// something is unknown, chosen at random; until the full assembly, or a node with nothing unknown below it
    /// (a dead end the twin has now mapped, or a known part of the map). Failures are the impossible skills and
    /// transits evaluated; valid means the walk reached the full assembly.
    pub fn episode(&mut self, ls: &mut LearningState, twin: &mut dyn TwinEvaluator) -> TwinEpisode {
        let full = ls.cell.full();
        let mut at = EtState::START;
        let mut ep = TwinEpisode { failures: 0, valid: false, steps: 0, et_updates: 0 };
        ls.counters.twin_episodes += 1;
        loop {
            if at.state == full {
                ep.valid = true;
                break;
            }
            let mut feasible = Vec::new();
            for k in unassembled(at.state, ls.parts()) {
                let new = ls.known_skill(at.state, k).is_none();
                let ok = ls.skill(twin, at.state, k).is_success();
                if new && !ok {
                    ep.failures += 1;
                }
                if !ok || ls.flags.is_flagged(at.state, k) {
                    continue;
                }
                let new = ls.known_transit(at.state, at.last, k).is_none();
                let ok = ls.transit(twin, at.state, at.last, k).is_success();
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
                .filter(|&k| at.after(k).state == full || !self.is_done(ls, at.after(k), &mut memo))
                .collect();
            let Some(k) = ls.rng.choose(&open) else {
                self.done.insert(at);
                break;
            };
            ep.steps += 1;
            at = at.after(k);
        }
        ep
    }

    fn is_done(&mut self, ls: &LearningState, at: EtState, memo: &mut BTreeMap<EtState, bool>) -> bool {
        if at.state == ls.cell.full() || self.done.contains(&at) {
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
