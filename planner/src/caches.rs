//! What the planner has been told: the twin's evaluations and the robot's measured times.
//!
//! The evaluation cache holds the outcome and evidence of each (cell fingerprint, skill, key) and of each transit
//! (cell fingerprint, last skill, skill, key), where the key is the state masked by the *interaction set* the twin
//! answered with: the parts whose presence the outcome can depend on (docs/wire.md, `interaction_set`). An answer
//! for one state is then the answer for every state with the same key, so a 24-part cell needs tens of
//! evaluations, not millions. An answer without a set (an older simulator, an older journal) holds for its exact
//! state only ([`AssemblyState::EVERY_PART`]). The twin is deterministic, so a result is recorded once, whichever
//! simulator answered, and never re-asked. The timing cache holds, per (motion fingerprint, state,
//! last skill, skill), the count, mean and variance of the measured durations (Welford's online algorithm), so
//! tightening a tolerance (a new cell fingerprint) keeps every measured time, and a changed waypoint (a new motion
//! fingerprint) starts afresh.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
use serde::{Deserialize, Serialize};

use crate::stamp::Stamp;

/// One evaluation result as the planner keeps it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Evaluated {
    pub outcome: Outcome,
    pub evidence: Evidence,
    /// The parts the outcome can depend on: it holds in every state that agrees with the evaluated one on these.
    /// [`AssemblyState::EVERY_PART`] where the twin said nothing narrower.
    #[serde(default = "every_part")]
    pub interaction_set: AssemblyState,
}

fn every_part() -> AssemblyState {
    AssemblyState::EVERY_PART
}

impl Evaluated {
    pub fn success() -> Evaluated {
        Evaluated { outcome: Outcome::Success, evidence: Evidence::none(), interaction_set: AssemblyState::EVERY_PART }
    }

    pub fn failure(outcome: Outcome, evidence: Evidence) -> Evaluated {
        Evaluated { outcome, evidence, interaction_set: AssemblyState::EVERY_PART }
    }

    /// The same result, holding wherever the parts of `set` are as they were.
    #[must_use]
    pub fn within(self, set: AssemblyState) -> Evaluated {
        Evaluated { interaction_set: set, ..self }
    }
}

/// (cell fingerprint, skill, interaction set, key).
type SkillEntry = (u64, PartId, AssemblyState, AssemblyState);
/// (cell fingerprint, last skill, skill, interaction set, key).
type TransitEntry = (u64, Option<PartId>, PartId, AssemblyState, AssemblyState);
type SetsOf<K> = BTreeMap<K, BTreeSet<AssemblyState>>;

/// The twin's answers, by cell fingerprint and key.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
#[serde(from = "StoredEvaluations", into = "StoredEvaluations")]
pub struct EvaluationCache {
    skills: BTreeMap<SkillEntry, Evaluated>,
    transits: BTreeMap<TransitEntry, Evaluated>,
    /// The interaction sets answered per (fingerprint, skill), so that a lookup masks the state by each.
    skill_sets: SetsOf<(u64, PartId)>,
    /// Per fingerprint, each skill's one set (by skill id; None: no answer yet, or more than one set), derived from
    /// `skill_sets`: the searches ask it for every step of every node, where a map look-up per skill would cost
    /// more than the rest of the step.
    single_sets: BTreeMap<u64, Vec<Option<AssemblyState>>>,
    /// Per (fingerprint, skill, set), the recorded keys as bits, split by outcome, derived from `skills`: whether a
    /// skill can still succeed is asked for every step of every node, and a scan of a few hundred words answers it
    /// where a look-up per subset of the free parts (thousands, each in `skills`) cost most of the search.
    key_index: BTreeMap<(u64, PartId, AssemblyState), KeyIndex>,
    transit_sets: SetsOf<(u64, Option<PartId>, PartId)>,
    stamp: Stamp,
}

/// One skill's recorded keys over one set, as bits.
#[derive(Debug, Clone, Default)]
struct KeyIndex {
    successes: Vec<u128>,
    failures: Vec<u128>,
}

impl KeyIndex {
    fn push(&mut self, key: AssemblyState, success: bool) {
        if success { self.successes.push(key.0) } else { self.failures.push(key.0) }
    }
}

/// What a snapshot holds of the cache: the entries; the sets are rebuilt from them.
#[derive(Serialize, Deserialize)]
struct StoredEvaluations {
    #[serde(with = "crate::entries")]
    skills: BTreeMap<SkillEntry, Evaluated>,
    #[serde(with = "crate::entries")]
    transits: BTreeMap<TransitEntry, Evaluated>,
}

impl From<StoredEvaluations> for EvaluationCache {
    fn from(stored: StoredEvaluations) -> EvaluationCache {
        let mut cache = EvaluationCache::default();
        for ((fp, skill, set, key), e) in &stored.skills {
            cache.skill_sets.entry((*fp, *skill)).or_default().insert(*set);
            cache.key_index.entry((*fp, *skill, *set)).or_default().push(*key, e.outcome.is_success());
        }
        let keys: Vec<(u64, PartId)> = cache.skill_sets.keys().copied().collect();
        for (fp, skill) in keys {
            cache.update_single_set(fp, skill);
        }
        for (fp, last, skill, set, _) in stored.transits.keys() {
            cache.transit_sets.entry((*fp, *last, *skill)).or_default().insert(*set);
        }
        EvaluationCache { skills: stored.skills, transits: stored.transits, ..cache }
    }
}

impl From<EvaluationCache> for StoredEvaluations {
    fn from(cache: EvaluationCache) -> StoredEvaluations {
        StoredEvaluations { skills: cache.skills, transits: cache.transits }
    }
}

impl PartialEq for EvaluationCache {
    fn eq(&self, other: &EvaluationCache) -> bool {
        self.skills == other.skills && self.transits == other.transits
    }
}

impl EvaluationCache {
    /// The version of what the cache holds: new after every insertion.
    pub fn stamp(&self) -> Stamp {
        self.stamp
    }

    /// The twin's answer for `skill` in `state`: the one recorded for any state with the same key.
    pub fn skill(&self, fingerprint: u64, state: AssemblyState, skill: PartId) -> Option<&Evaluated> {
        let sets = self.skill_sets.get(&(fingerprint, skill))?;
        sets.iter().find_map(|&set| self.skills.get(&(fingerprint, skill, set, state.masked(set))))
    }

    /// The twin's answer for the transit from `last` into `skill` in `state`, likewise by key.
    pub fn transit(
        &self,
        fingerprint: u64,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Option<&Evaluated> {
        let sets = self.transit_sets.get(&(fingerprint, last, skill))?;
        sets.iter().find_map(|&set| self.transits.get(&(fingerprint, last, skill, set, state.masked(set))))
    }

    /// Records a skill's evaluation in `state`; false (and the first result kept) if its key was already known.
    pub fn insert_skill(&mut self, fingerprint: u64, state: AssemblyState, skill: PartId, result: Evaluated) -> bool {
        if self.skill(fingerprint, state, skill).is_some() {
            return false;
        }
        let set = result.interaction_set;
        if self.skill_sets.entry((fingerprint, skill)).or_default().insert(set) {
            self.update_single_set(fingerprint, skill);
        }
        let index = self.key_index.entry((fingerprint, skill, set)).or_default();
        index.push(state.masked(set), result.outcome.is_success());
        self.skills.insert((fingerprint, skill, set, state.masked(set)), result);
        self.stamp = Stamp::fresh();
        true
    }

    /// Records a transit's evaluation; false (and the first result kept) if its key was already known.
    pub fn insert_transit(
        &mut self,
        fingerprint: u64,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
        result: Evaluated,
    ) -> bool {
        if self.transit(fingerprint, state, last, skill).is_some() {
            return false;
        }
        let set = result.interaction_set;
        self.transit_sets.entry((fingerprint, last, skill)).or_default().insert(set);
        self.transits.insert((fingerprint, last, skill, set, state.masked(set)), result);
        self.stamp = Stamp::fresh();
        true
    }

    /// Whether the twin passed both `skill` in `at.state` and the transit into it from `at.last`: the one test of
    /// "possible here" that every map, truth and plan applies.
    pub fn passes(&self, fingerprint: u64, at: crate::tables::EtState, skill: PartId) -> bool {
        self.skill(fingerprint, at.state, skill).is_some_and(|e| e.outcome.is_success())
            && self.transit(fingerprint, at.state, at.last, skill).is_some_and(|e| e.outcome.is_success())
    }

    /// The one interaction set `skill`'s answers hold over, where they all hold over the same one (None where the
    /// twin answered nothing for it, or with more than one set, as after a fall-back to the full scene).
    pub fn skill_set(&self, fingerprint: u64, skill: PartId) -> Option<AssemblyState> {
        self.single_sets.get(&fingerprint)?.get(skill.index()).copied().flatten()
    }

    fn update_single_set(&mut self, fingerprint: u64, skill: PartId) {
        let single = self.skill_sets.get(&(fingerprint, skill)).filter(|s| s.len() == 1).and_then(|s| s.first());
        let sets = self.single_sets.entry(fingerprint).or_default();
        if sets.len() <= skill.index() {
            sets.resize(skill.index() + 1, None);
        }
        sets[skill.index()] = single.copied();
    }

    /// Whether `skill` succeeds at some key that agrees with `base` outside `free` (the keys it can have once some
    /// of the parts of `free` are added): false only when every such key is recorded as a failure (with
    /// `absent_fails`, a key never recorded counts as a failure too: the answers hold every reachable key, so one
    /// that is absent is never reached). `base` holds no part of `free`, so the keys that agree with it are exactly
    /// `base` with a subset of `free` added: some is absent when fewer than 2^|free| of them are recorded.
    fn succeeds_within(
        &self,
        fingerprint: u64,
        skill: PartId,
        set: AssemblyState,
        base: AssemblyState,
        free: AssemblyState,
        absent_fails: bool,
    ) -> bool {
        let Some(index) = self.key_index.get(&(fingerprint, skill, set)) else { return !absent_fails };
        let fixed = set.0 & !free.0;
        let agrees = |key: &&u128| **key & fixed == base.0 & fixed;
        if index.successes.iter().any(|k| agrees(&k)) {
            return true;
        }
        if absent_fails {
            return false;
        }
        let recorded = index.failures.iter().filter(agrees).count() as u64;
        free.count() >= 64 || recorded < 1u64 << free.count()
    }

    /// Whether `skill` can still succeed in some state after `state`, with the parts of `later` still to come
    /// (`state` itself included): false only when every key it can have from here on is recorded as a failure
    /// (with `absent_fails`, absent keys count as failures: see [`Self::succeeds_within`]). A finger trap whose
    /// neighbour is placed fails here at once, not only when it is the last skill left.
    pub fn can_still_succeed(
        &self,
        fingerprint: u64,
        state: AssemblyState,
        later: AssemblyState,
        skill: PartId,
        absent_fails: bool,
    ) -> bool {
        let Some(set) = self.skill_set(fingerprint, skill) else { return true };
        let base = state.masked(set);
        let free = AssemblyState(later.masked(set).0 & !(1u128 << skill.0) & !state.0);
        self.succeeds_within(fingerprint, skill, set, base, free, absent_fails)
    }

    /// Whether some complete plan can take `k` right after `j`, as far as the recorded answers tell: false when `j`
    /// never succeeds without `k` in place (`j` needs `k`), or `k` never succeeds with `j` in place (`k` must come
    /// before `j`). Both are rules of the keys, so a search may drop the pair from its relaxations (and its steps)
    /// without losing a plan; with `absent_fails` as in [`Self::succeeds_within`].
    pub fn may_follow(&self, fingerprint: u64, j: PartId, k: PartId, absent_fails: bool) -> bool {
        if let Some(set) = self.skill_set(fingerprint, j)
            && set.contains(k)
        {
            let free = AssemblyState(set.0 & !(1u128 << j.0) & !(1u128 << k.0));
            if !self.succeeds_within(fingerprint, j, set, AssemblyState::EMPTY, free, absent_fails) {
                return false;
            }
        }
        if let Some(set) = self.skill_set(fingerprint, k)
            && set.contains(j)
        {
            let free = AssemblyState(set.0 & !(1u128 << j.0) & !(1u128 << k.0));
            let base = AssemblyState::EMPTY.with(j);
            if !self.succeeds_within(fingerprint, k, set, base, free, absent_fails) {
                return false;
            }
        }
        true
    }

    /// Whether taking `skill` in `state` still leaves every other skill of the `parts` able to succeed later, as
    /// far as the recorded answers tell ([`Self::can_still_succeed`]): only the skills whose sets hold `skill` can
    /// lose their last way, so only those are asked. A search that drops the steps failing this never walks into
    /// the dead end below them.
    pub fn leaves_a_way(
        &self,
        fingerprint: u64,
        state: AssemblyState,
        skill: PartId,
        parts: usize,
        absent_fails: bool,
    ) -> bool {
        let next = state.with(skill);
        let later = AssemblyState(AssemblyState::full(parts).0 & !next.0);
        let Some(sets) = self.single_sets.get(&fingerprint) else { return true };
        later.parts().all(|other| {
            !sets.get(other.index()).copied().flatten().is_some_and(|set| set.contains(skill))
                || self.can_still_succeed(fingerprint, next, later, other, absent_fails)
        })
    }

    /// Distinct skill keys recorded.
    pub fn skill_count(&self) -> usize {
        self.skills.len()
    }

    /// Distinct transit keys recorded.
    pub fn transit_count(&self) -> usize {
        self.transits.len()
    }

    /// Every skill evaluation of `fingerprint` as (key, skill, result), in (skill, set, key) order. The key is the
    /// evaluated state masked by the result's interaction set.
    pub fn skills_of(&self, fingerprint: u64) -> impl Iterator<Item = (AssemblyState, PartId, &Evaluated)> + '_ {
        self.skills
            .range((fingerprint, PartId(0), AssemblyState(0), AssemblyState(0))..)
            .take_while(move |(k, _)| k.0 == fingerprint)
            .map(|(k, v)| (k.3, k.1, v))
    }
}

/// Count, mean and variance of a stream of measurements, updated one at a time (Welford 1962), so that neither
/// the sum of squares nor the list of samples is kept.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Welford {
    pub count: u64,
    pub mean: f64,
    /// Sum of squared differences from the running mean.
    pub m2: f64,
}

impl Welford {
    pub fn push(&mut self, x: f64) {
        self.count += 1;
        let delta = x - self.mean;
        self.mean += delta / self.count as f64;
        self.m2 += delta * (x - self.mean);
    }

    /// The sample variance (n - 1 in the denominator); None below two samples.
    pub fn variance(&self) -> Option<f64> {
        (self.count >= 2).then(|| self.m2 / (self.count - 1) as f64)
    }

    /// Adds another stream's figures, as if its samples had been pushed here (Chan, Golub and LeVeque 1979).
    pub fn merge(&mut self, other: &Welford) {
        if other.count == 0 {
            return;
        }
        let count = self.count + other.count;
        let delta = other.mean - self.mean;
        let share = other.count as f64 / count as f64;
        self.mean += delta * share;
        self.m2 += other.m2 + delta * delta * self.count as f64 * share;
        self.count = count;
    }
}

/// The robot's measured durations, by motion fingerprint.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct TimingCache {
    #[serde(with = "crate::entries")]
    entries: BTreeMap<(u64, AssemblyState, Option<PartId>, PartId), Welford>,
    #[serde(skip)]
    stamp: Stamp,
}

impl PartialEq for TimingCache {
    fn eq(&self, other: &TimingCache) -> bool {
        self.entries == other.entries
    }
}

impl TimingCache {
    pub fn record(&mut self, motion: u64, state: AssemblyState, last: Option<PartId>, skill: PartId, seconds: f64) {
        self.entries.entry((motion, state, last, skill)).or_default().push(seconds);
        self.stamp = Stamp::fresh();
    }

    /// The version of what the cache holds: new after every measurement.
    pub fn stamp(&self) -> Stamp {
        self.stamp
    }

    pub fn get(&self, motion: u64, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Option<&Welford> {
        self.entries.get(&(motion, state, last, skill))
    }

    /// The mean measured duration, where a measurement exists.
    pub fn mean(&self, motion: u64, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Option<f64> {
        self.get(motion, state, last, skill).filter(|w| w.count > 0).map(|w| w.mean)
    }

    /// The measurements of each (last skill, skill) pair under `motion`, pooled over every state in which it was
    /// measured (merged in key order, so the figures are a function of what was recorded): the shared estimate of a
    /// timing model in which a skill's time depends on the skill before it and not on what is assembled, as
    /// docs/controller.md's does. Computed from the exact entries, so snapshots carry nothing more.
    pub fn shared_of(&self, motion: u64) -> BTreeMap<(Option<PartId>, PartId), Welford> {
        let mut out: BTreeMap<(Option<PartId>, PartId), Welford> = BTreeMap::new();
        let from = (motion, AssemblyState(0), None, PartId(0));
        for ((_, _, last, skill), w) in self.entries.range(from..).take_while(|(k, _)| k.0 == motion) {
            out.entry((*last, *skill)).or_default().merge(w);
        }
        out
    }

    /// Distinct (state, last, skill) triples measured.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::EvidenceKind;

    /// A world of `parts` skills whose every key is recorded: skill `k` needs the parts of `needs[k]` and fails
    /// once any part of `closed_by[k]` is in place.
    fn ruled_world(parts: usize, needs: &[u128], closed_by: &[u128]) -> EvaluationCache {
        let mut cache = EvaluationCache::default();
        let set = AssemblyState::full(parts);
        for k in 0..parts {
            let skill = PartId(k as u8);
            for bits in 0..(1u128 << parts) {
                if bits & (1 << k) != 0 {
                    continue;
                }
                let ok = bits & needs[k] == needs[k] && bits & closed_by[k] == 0;
                let result = if ok {
                    Evaluated::success()
                } else {
                    Evaluated::failure(Outcome::Collision, Evidence::new(EvidenceKind::Contact, "ruled"))
                };
                cache.insert_skill(1, AssemblyState(bits), skill, result.within(set));
            }
        }
        cache
    }

    #[test]
    fn a_pair_ruled_out_by_the_keys_is_in_no_complete_order() {
        let parts = 6;
        let mut ruled_out = 0;
        for seed in 0..20u64 {
            let mut rng = crate::rng::SeededRng::from_seed(seed);
            let (mut needs, mut closed_by) = (vec![0u128; parts], vec![0u128; parts]);
            for k in 0..parts {
                for j in 0..parts {
                    let r = rng.unit();
                    if j < k && r < 0.2 {
                        needs[k] |= 1 << j;
                    } else if j != k && r > 0.85 {
                        closed_by[k] |= 1 << j;
                    }
                }
            }
            let cache = ruled_world(parts, &needs, &closed_by);
            // Every complete order, by brute force over the permutations.
            let mut adjacent = std::collections::BTreeSet::new();
            let mut order: Vec<usize> = (0..parts).collect();
            permutations(&mut order, 0, &mut |p: &[usize]| {
                let mut state = 0u128;
                for &k in p {
                    if state & needs[k] != needs[k] || state & closed_by[k] != 0 {
                        return;
                    }
                    state |= 1 << k;
                }
                adjacent.extend(p.windows(2).map(|w| (w[0], w[1])));
            });
            for j in 0..parts {
                for k in (0..parts).filter(|&k| k != j) {
                    let may = cache.may_follow(1, PartId(j as u8), PartId(k as u8), false);
                    assert!(may || !adjacent.contains(&(j, k)), "seed {seed}: {j} then {k} is in a complete order");
                    ruled_out += usize::from(!may);
                }
            }
        }
        assert!(ruled_out > 0, "the rules ruled no pair out: the test shows nothing");
    }

    fn permutations(items: &mut Vec<usize>, from: usize, visit: &mut dyn FnMut(&[usize])) {
        if from == items.len() {
            visit(items);
            return;
        }
        for i in from..items.len() {
            items.swap(from, i);
            permutations(items, from + 1, visit);
            items.swap(from, i);
        }
    }

    #[test]
    fn welford_matches_the_two_pass_figures() {
        let xs = [4.0, 7.0, 13.0, 16.0, 1e-3, 5.5];
        let mut w = Welford::default();
        assert_eq!(w.variance(), None);
        for x in xs {
            w.push(x);
        }
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0);
        assert_eq!(w.count, 6);
        assert!((w.mean - mean).abs() < 1e-12);
        assert!((w.variance().unwrap() - var).abs() < 1e-9);
    }

    #[test]
    fn welford_stays_exact_on_a_large_offset() {
        // The naive sum of squares loses every digit here.
        let mut w = Welford::default();
        for x in [1e9 + 4.0, 1e9 + 7.0, 1e9 + 13.0, 1e9 + 16.0] {
            w.push(x);
        }
        assert!((w.variance().unwrap() - 30.0).abs() < 1e-6);
    }

    #[test]
    fn an_evaluation_is_recorded_once_per_fingerprint() {
        let mut cache = EvaluationCache::default();
        let s = AssemblyState(1);
        let fail = Evaluated::failure(Outcome::Collision, Evidence::new(EvidenceKind::Contact, "hit"));
        assert!(cache.insert_skill(7, s, PartId(1), fail.clone()));
        assert!(!cache.insert_skill(7, s, PartId(1), Evaluated::success()));
        assert_eq!(cache.skill(7, s, PartId(1)), Some(&fail));
        // Another cell (another fingerprint) knows nothing of it.
        assert_eq!(cache.skill(8, s, PartId(1)), None);
        assert!(cache.insert_transit(7, s, Some(PartId(0)), PartId(1), Evaluated::success()));
        assert!(cache.transit(7, s, None, PartId(1)).is_none());
        assert_eq!(cache.skill_count(), 1);
        assert_eq!(cache.transit_count(), 1);
        assert_eq!(cache.skills_of(7).count(), 1);
        assert_eq!(cache.skills_of(8).count(), 0);
        let json = serde_json::to_string(&cache).unwrap();
        assert_eq!(serde_json::from_str::<EvaluationCache>(&json).unwrap(), cache);
    }

    #[test]
    fn an_answer_holds_for_every_state_with_its_key() {
        let mut cache = EvaluationCache::default();
        let set = AssemblyState(0b0110);
        let hit = Evaluated::failure(Outcome::Collision, Evidence::new(EvidenceKind::Contact, "hit")).within(set);
        assert!(cache.insert_skill(7, AssemblyState(0b1010), PartId(0), hit.clone()));
        // Part 3 is outside the set: the same key, the same answer, nothing new recorded.
        assert_eq!(cache.skill(7, AssemblyState(0b0010), PartId(0)), Some(&hit));
        assert!(!cache.insert_skill(7, AssemblyState(0b0010), PartId(0), Evaluated::success()));
        // Part 2 is inside: another key, unknown.
        assert_eq!(cache.skill(7, AssemblyState(0b0100), PartId(0)), None);
        // An answer without a set holds for its own state only, beside the keyed ones.
        assert!(cache.insert_skill(7, AssemblyState(0b0100), PartId(0), Evaluated::success()));
        assert_eq!(cache.skill(7, AssemblyState(0b0100), PartId(0)).map(|e| e.outcome), Some(Outcome::Success));
        assert_eq!(cache.skill(7, AssemblyState(0b1100), PartId(0)), None);
        assert!(cache.insert_transit(7, AssemblyState(0b1010), None, PartId(0), Evaluated::success().within(set)));
        assert!(cache.transit(7, AssemblyState(0b0010), None, PartId(0)).is_some());
        assert!(cache.transit(7, AssemblyState(0b0010), Some(PartId(1)), PartId(0)).is_none());
        assert_eq!(cache.skill_count(), 2);
        // A snapshot rebuilds the sets.
        let json = serde_json::to_string(&cache).unwrap();
        let back: EvaluationCache = serde_json::from_str(&json).unwrap();
        assert_eq!(back, cache);
        assert_eq!(back.skill(7, AssemblyState(0b0010), PartId(0)), Some(&hit));
    }

    #[test]
    fn merged_figures_are_those_of_the_pooled_samples() {
        let (a, b) = ([4.0, 7.0, 13.0], [16.0, 1e-3, 5.5, 9.0]);
        let (mut wa, mut wb, mut all) = (Welford::default(), Welford::default(), Welford::default());
        a.iter().for_each(|&x| wa.push(x));
        b.iter().for_each(|&x| wb.push(x));
        a.iter().chain(&b).for_each(|&x| all.push(x));
        let mut merged = wa;
        merged.merge(&wb);
        merged.merge(&Welford::default());
        assert_eq!(merged.count, all.count);
        assert!((merged.mean - all.mean).abs() < 1e-12);
        assert!((merged.m2 - all.m2).abs() < 1e-9);
        let mut empty = Welford::default();
        empty.merge(&wa);
        assert_eq!(empty, wa);
    }

    #[test]
    fn the_shared_estimate_pools_the_states_of_one_pair() {
        let mut t = TimingCache::default();
        let (s1, s2) = (AssemblyState(1), AssemblyState(5));
        t.record(1, s1, Some(PartId(0)), PartId(1), 2.0);
        t.record(1, s2, Some(PartId(0)), PartId(1), 4.0);
        t.record(1, s2, None, PartId(1), 10.0);
        t.record(2, s1, Some(PartId(0)), PartId(1), 99.0);
        let shared = t.shared_of(1);
        assert_eq!(shared.len(), 2);
        let pair = shared[&(Some(PartId(0)), PartId(1))];
        assert_eq!((pair.count, pair.mean, pair.variance()), (2, 3.0, Some(2.0)));
        assert_eq!(shared[&(None, PartId(1))].count, 1);
        assert_eq!(t.shared_of(2).len(), 1);
        assert!(t.shared_of(3).is_empty());
    }

    #[test]
    fn timings_are_kept_per_motion_fingerprint_and_last_skill() {
        let mut t = TimingCache::default();
        let s = AssemblyState(1);
        t.record(1, s, Some(PartId(0)), PartId(1), 2.0);
        t.record(1, s, Some(PartId(0)), PartId(1), 4.0);
        t.record(1, s, None, PartId(1), 10.0);
        assert_eq!(t.mean(1, s, Some(PartId(0)), PartId(1)), Some(3.0));
        assert_eq!(t.get(1, s, Some(PartId(0)), PartId(1)).and_then(Welford::variance), Some(2.0));
        assert_eq!(t.mean(1, s, None, PartId(1)), Some(10.0));
        assert_eq!(t.mean(2, s, None, PartId(1)), None);
        assert_eq!(t.len(), 2);
    }
}
