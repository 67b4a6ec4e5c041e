//! The planner's learning state, and what it can conclude from what it has been told.
//!
//! [`LearningState`] is everything a snapshot must hold to continue a run as if it had never stopped: both
//! Q-tables, both caches, the operator's flags, the hyperparameters and the one random generator. Its methods
//! answer the questions the agents ask: which skills the physical twin may choose from, whether a
//! state has a known completion, and whether phase 1 can still make a mistake.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{AssemblyState, Outcome, PartId};
use serde::{Deserialize, Serialize};

use crate::caches::{EvaluationCache, TimingCache};
use crate::flags::{FlagChange, OperatorFlags};
use crate::params::Hyperparameters;
use crate::rng::SeededRng;
use crate::tables::{EtState, EtTable, PpTable, unassembled};
use crate::twin::TwinEvaluator;

/// Which cell the learning is about: its two fingerprints (their 64-bit truncations) and its size.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct CellKey {
    pub fingerprint: u64,
    pub motion_fingerprint: u64,
    pub parts: usize,
}

impl CellKey {
    pub fn of(cell: &ipc_types::Cell) -> CellKey {
        CellKey {
            fingerprint: cell.fingerprint.short(),
            motion_fingerprint: cell.motion_fingerprint.short(),
            parts: cell.part_count(),
        }
    }

    pub fn full(&self) -> AssemblyState {
        AssemblyState::full(self.parts)
    }
}

/// How much the planner has asked of the twin and the robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Counters {
    /// Skill evaluations requested (each (state, skill) at most once).
    pub skill_evaluations: u64,
    /// Transit evaluations requested (each (state, last, skill) at most once).
    pub transit_evaluations: u64,
    pub twin_episodes: u64,
    pub physical_episodes: u64,
}

/// Known completions, remembered between questions. A found completion stays valid until a flag removes a skill;
/// "none found" only until the twin reports a new success.
#[derive(Debug, Clone, Default)]
struct CompletionMemo {
    known: BTreeSet<EtState>,
    none: BTreeMap<EtState, u64>,
    /// Bumped by every new successful skill evaluation and every flag change.
    generation: u64,
}

/// Everything the planner has learned in one run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct LearningState {
    pub cell: CellKey,
    pub params: Hyperparameters,
    pub pp: PpTable,
    pub et: EtTable,
    pub evaluations: EvaluationCache,
    pub timings: TimingCache,
    pub flags: OperatorFlags,
    pub rng: SeededRng,
    pub counters: Counters,
    /// When each part is in its kit: the cell's, set by whoever loads the cell (never snapshotted, so a changed
    /// supply line takes effect at the next start). Every plan's time is its completion time under it.
    #[serde(skip)]
    pub supply: crate::supply::Supply,
    #[serde(skip)]
    memo: CompletionMemo,
}

impl LearningState {
    /// Applies an operator's flag change (set: out of the allowed set, its PP value propagated upstream).
    pub fn apply_flag(&mut self, change: &FlagChange) {
        if change.set {
            self.flag_fail_within(change.state, change.skill, change.exact_state);
        } else {
            self.flag_clear(change.state, change.skill);
        }
    }

    pub fn new(cell: CellKey, params: Hyperparameters, seed: u64) -> LearningState {
        LearningState {
            cell,
            params,
            pp: PpTable::default(),
            et: EtTable::default(),
            evaluations: EvaluationCache::default(),
            timings: TimingCache::default(),
            flags: OperatorFlags::default(),
            rng: SeededRng::from_seed(seed),
            counters: Counters::default(),
            supply: crate::supply::Supply::none(),
            memo: CompletionMemo::default(),
        }
    }

    /// The same learning where skills wait for their parts as `supply` says.
    #[must_use]
    pub fn with_supply(self, supply: crate::supply::Supply) -> LearningState {
        LearningState { supply, ..self }
    }

    pub fn parts(&self) -> usize {
        self.cell.parts
    }

    /// The outcome of `skill` in `state`, asking the twin only if it is not known yet.
    pub fn skill<S>(
        &mut self,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        state: AssemblyState,
        skill: PartId,
    ) -> Result<Outcome, S> {
        if let Some(known) = self.known_skill(state, skill) {
            return Ok(known);
        }
        let result = twin.evaluate_skill(state, skill)?;
        let outcome = result.outcome;
        self.counters.skill_evaluations += 1;
        if self.evaluations.insert_skill(self.cell.fingerprint, state, skill, result) && outcome.is_success() {
            self.memo.generation += 1;
        }
        Ok(outcome)
    }

    /// The outcome of the transit from `last` into `skill` in `state`, asking the twin only if it is not known.
    pub fn transit<S>(
        &mut self,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Outcome, S> {
        if let Some(known) = self.known_transit(state, last, skill) {
            return Ok(known);
        }
        let result = twin.evaluate_transit(state, last, skill)?;
        let outcome = result.outcome;
        self.counters.transit_evaluations += 1;
        self.evaluations.insert_transit(self.cell.fingerprint, state, last, skill, result);
        Ok(outcome)
    }

    /// Asks the twin for every key of each skill whose set has at most `max_keys` of them (the subsets of its set
    /// without its own part), so that its rule is known whole: which parts it needs and which close it off. The
    /// searches then see every pair no plan can hold and every step into a dead end that the rule makes, which the
    /// keys reached along one plan do not tell. Returns how many of the keys asked now failed.
    pub fn learn_rules<S>(&mut self, twin: &mut dyn TwinEvaluator<Stop = S>, max_keys: usize) -> Result<u32, S> {
        let mut failures = 0u32;
        for skill in unassembled(AssemblyState::EMPTY, self.parts()) {
            let new = self.known_skill(AssemblyState::EMPTY, skill).is_none();
            if !self.skill(twin, AssemblyState::EMPTY, skill)?.is_success() && new {
                failures += 1;
            }
            let Some(set) = self.evaluations.skill_set(self.cell.fingerprint, skill) else { continue };
            let others = set.masked(self.cell.full()).without(skill);
            if others.count() >= usize::BITS || 1usize << others.count() > max_keys {
                continue;
            }
            let mut subset = others.0;
            loop {
                let key = AssemblyState(subset);
                let new = self.known_skill(key, skill).is_none();
                if !self.skill(twin, key, skill)?.is_success() && new {
                    failures += 1;
                }
                if subset == 0 {
                    break;
                }
                subset = (subset - 1) & others.0;
            }
        }
        Ok(failures)
    }

    pub fn known_skill(&self, state: AssemblyState, skill: PartId) -> Option<Outcome> {
        self.evaluations.skill(self.cell.fingerprint, state, skill).map(|e| e.outcome)
    }

    pub fn known_transit(&self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Option<Outcome> {
        self.evaluations.transit(self.cell.fingerprint, state, last, skill).map(|e| e.outcome)
    }

    /// Whether the twin has passed both `skill` in `at.state` and the transit into it from `at.last`, and no
    /// operator has flagged it: the test a skill must pass before it may be sent to the robot.
    pub fn vetted(&self, at: EtState, skill: PartId) -> bool {
        self.known_skill(at.state, skill) == Some(Outcome::Success)
            && self.known_transit(at.state, at.last, skill) == Some(Outcome::Success)
            && !self.flags.is_flagged(at.state, skill)
    }

    /// The skills the physical twin may choose from at `at`: evaluated `success` in this state, with a
    /// passed transit from the last skill, not flagged, and leading to a state from which the twin has found a
    /// completion. A PP value of 0 alone is never enough: an untried pair reads 0 too. Transits the question needs
    /// are asked of the twin (the twin explores the physical twin's frontier first); skills are not.
    pub fn allowed<S>(&mut self, twin: &mut dyn TwinEvaluator<Stop = S>, at: EtState) -> Result<Vec<PartId>, S> {
        let mut out = Vec::new();
        for k in unassembled(at.state, self.parts()) {
            if self.known_skill(at.state, k) != Some(Outcome::Success) || self.flags.is_flagged(at.state, k) {
                continue;
            }
            if self.transit(twin, at.state, at.last, k)? != Outcome::Success {
                continue;
            }
            if self.completable(twin, at.after(k))? {
                out.push(k);
            }
        }
        Ok(out)
    }

    /// Whether the twin has found a way from `at` to the full assembly: successful, unflagged skills with passed
    /// transits all the way.
    pub fn completable<S>(&mut self, twin: &mut dyn TwinEvaluator<Stop = S>, at: EtState) -> Result<bool, S> {
        if at.assembled() == self.cell.full() || self.memo.known.contains(&at) {
            return Ok(true);
        }
        if self.memo.none.get(&at) == Some(&self.memo.generation) {
            return Ok(false);
        }
        for k in unassembled(at.state, self.parts()) {
            if self.known_skill(at.state, k) != Some(Outcome::Success) || self.flags.is_flagged(at.state, k) {
                continue;
            }
            // A step after which some skill has no way left (every future key of it a known failure) is a dead end
            // whatever follows: the keys' rules decide it here, without walking the states below it.
            if !self.evaluations.leaves_a_way(self.cell.fingerprint, at.state, k, self.parts(), false) {
                continue;
            }
            if self.transit(twin, at.state, at.last, k)? == Outcome::Success && self.completable(twin, at.after(k))? {
                self.memo.known.insert(at);
                return Ok(true);
            }
        }
        // Transits asked above never bump the generation: only new skill successes can change this answer.
        self.memo.none.insert(at, self.memo.generation);
        Ok(false)
    }

    /// Whether phase 1's greedy agent can no longer make a mistake: from the empty state, every skill it could pick
    /// (the best PP value, ties included) is a known success with a passed transit, leading to a state where the
    /// same holds, down to the full assembly. Asks nothing of the twin. Only meaningful with ε = 0.
    pub fn phase1_settled(&self) -> bool {
        let mut seen = BTreeSet::new();
        self.settled_from(EtState::START, &mut seen)
    }

    fn settled_from(&self, at: EtState, seen: &mut BTreeSet<EtState>) -> bool {
        if at.assembled() == self.cell.full() || !seen.insert(at) {
            return true;
        }
        let candidates: Vec<PartId> = unassembled(at.state, self.parts())
            .filter(|&k| self.known_transit(at.state, at.last, k).is_none_or(Outcome::is_success))
            .collect();
        let Some(best) = candidates.iter().map(|&k| self.pp.get(at.state, k)).reduce(f64::max) else {
            return false;
        };
        if best < 0.0 {
            return false;
        }
        candidates.into_iter().filter(|&k| self.pp.get(at.state, k) == best).all(|k| {
            self.known_skill(at.state, k) == Some(Outcome::Success)
                && !self.flags.is_flagged(at.state, k)
                && self.known_transit(at.state, at.last, k) == Some(Outcome::Success)
                && self.settled_from(at.after(k), seen)
        })
    }

    /// An operator flags `skill` in `state` as failing on the robot, in every state with the same key (the state
    /// masked by the skill's interaction set as the twin answered it; the state alone where the twin never
    /// answered): it leaves the allowed set, its PP value becomes `-w`, and the loss is propagated upstream through
    /// the known successes, so that a state whose every completion used it becomes a dead end. False if it was
    /// flagged already.
    pub fn flag_fail(&mut self, state: AssemblyState, skill: PartId) -> bool {
        self.flag_fail_within(state, skill, false)
    }

    /// [`Self::flag_fail`], or with `exact_state` for `state` alone (for the rare cause the twin's set misses).
    pub fn flag_fail_within(&mut self, state: AssemblyState, skill: PartId, exact_state: bool) -> bool {
        let set = crate::flags::covered_set(&self.evaluations, self.cell.fingerprint, state, skill, exact_state);
        if !self.flags.fail(state, skill, set) {
            return false;
        }
        self.pp.set(state, skill, -self.params.mistake_weight);
        self.propagate_pp(state);
        self.memo = CompletionMemo { generation: self.memo.generation + 1, ..CompletionMemo::default() };
        true
    }

    /// Clears an operator's flag; the skill's PP value returns to what the twin's result says, and is propagated.
    pub fn flag_clear(&mut self, state: AssemblyState, skill: PartId) -> bool {
        if !self.flags.clear(state, skill) {
            return false;
        }
        let value = match self.known_skill(state, skill) {
            Some(Outcome::Success) => self.params.phase1.gamma * self.pp.value(state.with(skill), self.parts()),
            Some(_) => -self.params.mistake_weight,
            None => 0.0,
        };
        self.pp.set(state, skill, value);
        self.propagate_pp(state);
        self.memo = CompletionMemo { generation: self.memo.generation + 1, ..CompletionMemo::default() };
        true
    }

    /// Re-applies phase 1's success rule (`Q(p, j) = γ max Q(p + j, ·)`) to every known, unflagged success leading
    /// into a state whose value may have changed, and onwards upstream.
    fn propagate_pp(&mut self, from: AssemblyState) {
        let parts = self.parts();
        let gamma = self.params.phase1.gamma;
        let mut work = vec![from];
        while let Some(state) = work.pop() {
            let value = gamma * self.pp.value(state, parts);
            for j in state.parts() {
                let before = state.without(j);
                if self.known_skill(before, j) != Some(Outcome::Success) || self.flags.is_flagged(before, j) {
                    continue;
                }
                if self.pp.get(before, j) != value {
                    self.pp.set(before, j, value);
                    work.push(before);
                }
            }
        }
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::caches::Evaluated;
    use crate::twin::Answered;
    use crate::twin::ReplayTwin;
    use ipc_types::{Evidence, EvidenceKind};

    pub(crate) const FP: u64 = 0xfeed;

    /// A three-part world: part 0 first (1 and 2 fall without it); then 1 and 2 in either order. Every transit
    /// passes.
    pub(crate) fn tiny_world() -> EvaluationCache {
        let mut w = EvaluationCache::default();
        let fail = || Evaluated::failure(Outcome::PostconditionFailed, Evidence::new(EvidenceKind::NotAtGoal, "fell"));
        let ok = Evaluated::success;
        let table: [(u128, u8, bool); 7] = [
            (0b000, 0, true),
            (0b000, 1, false),
            (0b000, 2, false),
            (0b001, 1, true),
            (0b001, 2, true),
            (0b011, 2, true),
            (0b101, 1, true),
        ];
        for (state, k, success) in table {
            let (state, k) = (AssemblyState(state), PartId(k));
            w.insert_skill(FP, state, k, if success { ok() } else { fail() });
            if success {
                let lasts: Vec<Option<PartId>> =
                    if state.0 == 0 { vec![None] } else { state.parts().map(Some).collect() };
                for last in lasts {
                    w.insert_transit(FP, state, last, k, ok());
                }
            }
        }
        w
    }

    pub(crate) fn tiny_state(seed: u64) -> LearningState {
        let key = CellKey { fingerprint: FP, motion_fingerprint: 1, parts: 3 };
        LearningState::new(key, Hyperparameters { mistake_weight: 1.0, ..Hyperparameters::default() }, seed)
    }

    /// Everything about the tiny world known, as phase 1 would end.
    pub(crate) fn learned(world: &EvaluationCache) -> LearningState {
        let mut ls = tiny_state(1);
        let mut twin = ReplayTwin::new(world, FP);
        for (s, k, _) in world.skills_of(FP).map(|(s, k, e)| (s, k, e.outcome)).collect::<Vec<_>>() {
            let outcome = ls.skill(&mut twin, s, k).answered();
            ls.pp.set(s, k, if outcome.is_success() { 0.0 } else { -1.0 });
        }
        ls
    }

    #[test]
    fn a_flag_makes_states_upstream_dead_ends() {
        let world = tiny_world();
        let mut ls = learned(&world);
        let mut twin = ReplayTwin::new(&world, FP);
        let (s0, s01, s02) = (AssemblyState(0b001), AssemblyState(0b011), AssemblyState(0b101));
        assert_eq!(ls.allowed(&mut twin, EtState::START).answered(), vec![PartId(0)]);
        // The last skill of one branch fails on the robot: that branch's state is a dead end, the other one stays.
        assert!(ls.flag_fail(s01, PartId(2)));
        assert!(!ls.flag_fail(s01, PartId(2)));
        assert_eq!(ls.pp.get(s01, PartId(2)), -1.0);
        assert_eq!(ls.pp.get(s0, PartId(1)), -1.0);
        assert_eq!(ls.pp.get(s0, PartId(2)), 0.0);
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(0)), 0.0);
        let at = EtState { state: s0, last: Some(PartId(0)) };
        assert_eq!(ls.allowed(&mut twin, at).answered(), vec![PartId(2)]);
        // The other branch fails too: now part 0's state, upstream, is a dead end and nothing is allowed at all.
        ls.flag_fail(s02, PartId(1));
        assert_eq!(ls.pp.get(s0, PartId(2)), -1.0);
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(0)), -1.0);
        assert!(ls.allowed(&mut twin, EtState::START).answered().is_empty());
        // Clearing a flag gives the values back.
        assert!(ls.flag_clear(s01, PartId(2)));
        assert_eq!(ls.pp.get(s01, PartId(2)), 0.0);
        assert_eq!(ls.pp.get(s0, PartId(1)), 0.0);
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(0)), 0.0);
        assert_eq!(ls.allowed(&mut twin, EtState::START).answered(), vec![PartId(0)]);
    }

    #[test]
    fn a_pp_value_of_zero_is_not_enough_to_be_allowed() {
        let world = tiny_world();
        let mut ls = tiny_state(1);
        let mut twin = ReplayTwin::new(&world, FP);
        // Only the first skill known: its next state has no known completion, so nothing is allowed yet, though
        // every PP value reads 0.
        ls.skill(&mut twin, AssemblyState::EMPTY, PartId(0)).answered();
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(0)), 0.0);
        assert!(ls.allowed(&mut twin, EtState::START).answered().is_empty());
        // The twin finds one completion: the first skill becomes allowed, and after it only that branch.
        ls.skill(&mut twin, AssemblyState(0b001), PartId(2)).answered();
        ls.skill(&mut twin, AssemblyState(0b101), PartId(1)).answered();
        assert_eq!(ls.allowed(&mut twin, EtState::START).answered(), vec![PartId(0)]);
        let at = EtState { state: AssemblyState(0b001), last: Some(PartId(0)) };
        assert_eq!(ls.allowed(&mut twin, at).answered(), vec![PartId(2)]);
        assert!(ls.vetted(at, PartId(2)));
        assert!(!ls.vetted(at, PartId(1)));
    }

    #[test]
    fn the_learning_state_round_trips_with_its_generator() {
        let world = tiny_world();
        let mut ls = learned(&world);
        ls.rng.unit();
        ls.flag_fail(AssemblyState(0b011), PartId(2));
        ls.timings.record(1, AssemblyState::EMPTY, None, PartId(0), 2.5);
        let json = serde_json::to_string(&ls).unwrap();
        let mut back: LearningState = serde_json::from_str(&json).unwrap();
        assert_eq!(back.pp, ls.pp);
        assert_eq!(back.evaluations, ls.evaluations);
        assert_eq!(back.flags, ls.flags);
        assert_eq!(back.timings, ls.timings);
        assert_eq!(back.rng.below(1000), ls.rng.below(1000));
    }
}
