//! The transits of the map by keys: each (from, to, key) evaluated once.
//!
//! A transit from the end of `from` to the start of `to` happens in a state where `from` was the last skill and
//! `to` is next. Its outcome depends on the state masked by its set, which may reach into several groups; a state
//! of the cell is a state of each group, so the keys that occur are the products of what each group contributes:
//! `from`'s group its states where `from` can have been last, `to`'s group its states where `to` can come next
//! (one group giving both when they share it), every other group that the set meets its states. On complete paths
//! (`OnCompletePaths`) every state must lie on one; for what a learning agent can ask (`Reachable`) reaching it is
//! enough.

use std::borrow::Cow;
use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::sync::atomic::AtomicUsize;

use ipc_types::{AssemblyState, PartId};

use super::{Counter, GroupState, KeyMap, Limits, Progress, in_parallel, names};
use crate::evaluate::{Evaluation, Twin};

/// Which transits: those a complete sequence makes, or every one a learning agent can ask.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TransitWalk {
    OnCompletePaths,
    Reachable,
}

/// One evaluated transit key: from the end of `from` (None: home) to the start of `to`, the state masked by the
/// transit's set.
#[derive(Debug, Clone)]
pub struct KeyedTransit {
    pub from: Option<PartId>,
    pub to: PartId,
    pub key: AssemblyState,
    pub evaluation: Evaluation,
}

/// One group's states seen from its transits: for each state, the skills that can have been last into it and the
/// skills that can come next; and for each skill, the states (ascending) where it can have been last and where it
/// can come next, so that a pair's keys come from those lists and not from every state of the group (a cell of
/// four 24-part rows has 9 216 pairs).
struct Ends {
    states: Vec<AssemblyState>,
    nexts: BTreeMap<AssemblyState, AssemblyState>,
    last_in: BTreeMap<PartId, Vec<AssemblyState>>,
    next_in: BTreeMap<PartId, Vec<AssemblyState>>,
}

impl Ends {
    fn of(states: &BTreeMap<AssemblyState, GroupState>, walk: TransitWalk) -> Ends {
        let valid = |s: &AssemblyState| {
            states.get(s).is_some_and(|g| walk == TransitWalk::Reachable || !num_traits::Zero::is_zero(&g.completions))
        };
        let mut ends =
            Ends { states: Vec::new(), nexts: BTreeMap::new(), last_in: BTreeMap::new(), next_in: BTreeMap::new() };
        let mut lasts: BTreeMap<AssemblyState, AssemblyState> = BTreeMap::new();
        for (state, group_state) in states.iter().filter(|(s, _)| valid(s)) {
            ends.states.push(*state);
            let nexts = group_state.successes.parts().filter(|k| valid(&state.with(*k)));
            let nexts = nexts.fold(AssemblyState::EMPTY, AssemblyState::with);
            ends.nexts.insert(*state, nexts);
            for k in nexts.parts() {
                ends.next_in.entry(k).or_default().push(*state);
                let into = lasts.entry(state.with(k)).or_insert(AssemblyState::EMPTY);
                *into = into.with(k);
            }
        }
        for (state, into) in lasts {
            for k in into.parts() {
                ends.last_in.entry(k).or_default().push(state);
            }
        }
        ends
    }

    /// The states where `part` can have been last (ascending).
    fn last_in(&self, part: PartId) -> &[AssemblyState] {
        self.last_in.get(&part).map_or(&[], Vec::as_slice)
    }

    /// The states where `part` can come next (ascending).
    fn next_in(&self, part: PartId) -> &[AssemblyState] {
        self.next_in.get(&part).map_or(&[], Vec::as_slice)
    }

    fn next(&self, state: AssemblyState, part: PartId) -> bool {
        self.nexts.get(&state).is_some_and(|n| n.contains(part))
    }
}

impl KeyMap {
    /// Every transit key of `walk`, evaluated once each; None when some group's states were not walked or not kept
    /// (they are not known, so neither are the keys that occur).
    pub fn transits(
        &self,
        twin: &Twin<'_>,
        walk: TransitWalk,
        jobs: usize,
        limits: &Limits,
        limited: &mut Vec<String>,
        progress: Progress<'_>,
    ) -> Option<Vec<KeyedTransit>> {
        let cell = twin.cell();
        let ends: Vec<Ends> =
            self.groups.iter().map(|g| g.states.as_ref().map(|s| Ends::of(s, walk))).collect::<Option<_>>()?;
        if walk == TransitWalk::OnCompletePaths && ends.iter().any(|e| e.states.is_empty()) {
            return Some(Vec::new());
        }
        let group_index = |p: PartId| self.groups.iter().position(|g| g.parts.contains(p));
        let mut needed: BTreeSet<(Option<PartId>, PartId, AssemblyState)> = BTreeSet::new();
        // A group that a transit's set meets but neither of its skills belongs to gives all its states, masked: the
        // same projection for every transit whose set meets the group in the same parts.
        let mut passed_over: BTreeMap<(usize, u128), BTreeSet<u128>> = BTreeMap::new();
        for to in cell.part_ids() {
            let Some(gt) = group_index(to) else { continue };
            if ends[gt].next(AssemblyState::EMPTY, to) {
                needed.insert((None, to, AssemblyState::EMPTY));
            }
            for from in cell.part_ids().filter(|f| *f != to) {
                let Some(gf) = group_index(from) else { continue };
                if ends[gf].last_in(from).is_empty() {
                    continue;
                }
                let set = self.locality.transit_set(Some(from), to);
                let project = |states: &mut dyn Iterator<Item = &AssemblyState>| -> BTreeSet<u128> {
                    states.map(|s| s.0 & set.0).collect()
                };
                let mut factors: Vec<Cow<'_, BTreeSet<u128>>> = Vec::new();
                if gf == gt {
                    let ends = &ends[gf];
                    factors.push(Cow::Owned(project(&mut ends.last_in(from).iter().filter(|s| ends.next(**s, to)))));
                } else {
                    factors.push(Cow::Owned(project(&mut ends[gf].last_in(from).iter())));
                    factors.push(Cow::Owned(project(&mut ends[gt].next_in(to).iter())));
                }
                let over: Vec<(usize, u128)> = (self.groups.iter().enumerate())
                    .map(|(h, group)| (h, group.parts.0 & set.0))
                    .filter(|&(h, met)| h != gf && h != gt && met != 0)
                    .collect();
                for &(h, met) in &over {
                    passed_over.entry((h, met)).or_insert_with(|| ends[h].states.iter().map(|s| s.0 & met).collect());
                }
                factors.extend(over.iter().filter_map(|key| passed_over.get(key)).map(Cow::Borrowed));
                if factors.iter().any(|f| f.is_empty()) {
                    continue;
                }
                let combinations = factors.iter().try_fold(1usize, |n, f| n.checked_mul(f.len()));
                if combinations.is_none_or(|n| n > limits.keys_per_transit) {
                    limited.push(format!(
                        "the transit from {} to {} has more than {} keys (its set: {}): they are not all checked",
                        cell.part(from).name,
                        cell.part(to).name,
                        limits.keys_per_transit,
                        names(cell, set)
                    ));
                    continue;
                }
                let mut keys = vec![0u128];
                for factor in &factors {
                    keys = keys.iter().flat_map(|k| factor.iter().map(move |f| k | f)).collect();
                }
                needed.extend(keys.into_iter().map(|k| (Some(from), to, AssemblyState(k))));
            }
        }
        let work: Vec<(Option<PartId>, PartId, AssemblyState)> = needed.into_iter().collect();
        let counter =
            Counter { done: AtomicUsize::new(0), known: AtomicUsize::new(0), progress, evaluating: Mutex::new(0.0) };
        let results = in_parallel(&work, jobs, &counter, |&(from, to, key)| twin.evaluate_transit(key, from, to));
        Some(
            work.into_iter()
                .zip(results)
                .map(|((from, to, key), evaluation)| KeyedTransit { from, to, key, evaluation })
                .collect(),
        )
    }
}
