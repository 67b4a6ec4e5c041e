//! The feasibility map by keys: each distinct key of each skill evaluated once, the states walked without
//! holding every (state, skill) pair.
//!
//! A skill's outcome is a function of its key, the state masked by its interaction set (`locality`), so two states
//! with the same key need one evaluation. Parts whose sets never meet form groups that never interact; a state of
//! the cell is a state of each group, and the figures of the whole cell compose from the groups' (`counts`). Each
//! group's reachable states are walked layer by layer, every key a layer needs evaluated once over worker threads,
//! until the group has more states than the walk may hold; a group too large is left unwalked, its skills'
//! keys taken from the subsets of their sets instead, and the cell's figures that need it become bounds. The
//! transits of complete paths are keyed the same way (`transits`), and each skill's rule is written in words from
//! its keys (`rules`).

mod counts;
mod rules;
mod transits;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use ipc_types::{AssemblyState, PartId};

use crate::evaluate::{Evaluation, Twin};
use crate::locality::Locality;

pub use counts::{Counts, Figure};
pub use rules::{Literal, Rule, rule_of};
pub use transits::{KeyedTransit, TransitWalk};

/// How much the map may hold and try.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// The most states one group's walk may hold; a larger group is not walked.
    pub states_per_group: usize,
    /// The most keys one skill may need: in a group's walk (beyond it the group is not walked), and in a group
    /// that is not walked (the subsets of its set).
    pub keys_per_skill: usize,
    /// The most keys tried for one transit (from, to).
    pub keys_per_transit: usize,
}

impl Default for Limits {
    fn default() -> Limits {
        Limits { states_per_group: 1 << 21, keys_per_skill: 1 << 14, keys_per_transit: 1 << 12 }
    }
}

/// One reachable state of a group: which of the group's skills succeed there, and how many orders complete the
/// group from it.
#[derive(Debug, Clone)]
pub(crate) struct GroupState {
    pub successes: AssemblyState,
    pub completions: num_bigint::BigUint,
}

/// Parts that never interact with the rest, and their reachable states when they were walked.
#[derive(Debug, Clone)]
pub struct Group {
    pub parts: AssemblyState,
    /// Every reachable state of the group (its parts only), None when there were too many to walk.
    pub(crate) states: Option<BTreeMap<AssemblyState, GroupState>>,
}

impl Group {
    pub fn walked(&self) -> bool {
        self.states.is_some()
    }

    pub fn reachable_states(&self) -> Option<usize> {
        self.states.as_ref().map(BTreeMap::len)
    }
}

/// The map of one cell by keys.
#[derive(Debug, Clone)]
pub struct KeyMap {
    pub parts: usize,
    /// The sets the keys are of (a skill whose part left its region has the whole cell as its set).
    pub locality: Locality,
    pub groups: Vec<Group>,
    /// Each skill's evaluated keys (ascending).
    pub keys: Vec<BTreeMap<AssemblyState, Evaluation>>,
    /// What the limits stopped, one sentence each.
    pub limited: Vec<String>,
    /// Evaluations whose part left its region, so that their skill's set was widened to the whole cell.
    pub widened: Vec<PartId>,
}

/// Progress: evaluations done, evaluations known to be needed so far.
pub type Progress<'p> = &'p (dyn Fn(usize, usize) + Sync);

/// Maps `twin`'s cell by keys with `jobs` worker threads.
pub fn explore_by_keys(twin: &Twin<'_>, jobs: usize, limits: &Limits, progress: Progress<'_>) -> KeyMap {
    let parts = twin.cell().part_count();
    let mut locality = twin.locality().clone();
    let mut keys: Vec<BTreeMap<AssemblyState, Evaluation>> = vec![BTreeMap::new(); parts];
    let mut widened = Vec::new();
    let counter = Counter { done: AtomicUsize::new(0), known: AtomicUsize::new(0), progress };
    // A widened set changes the groups: walk again with it (a part leaving its region is rare; each pass widens at
    // least one more skill, so this ends).
    loop {
        let mut groups = Vec::new();
        let mut limited = Vec::new();
        let mut fell_back = BTreeSet::new();
        for parts_of_group in locality.groups() {
            let group = walk_group(twin, &locality, parts_of_group, jobs, limits, &mut keys, &mut limited, &counter);
            groups.push(group);
        }
        for (skill, evaluated) in keys.iter().enumerate() {
            if evaluated.values().any(|e| e.full_scene_fallback) {
                fell_back.insert(PartId(u8::try_from(skill).unwrap_or(u8::MAX)));
            }
        }
        let new: Vec<PartId> = fell_back.into_iter().filter(|s| !widened.contains(s)).collect();
        if new.is_empty() {
            return KeyMap { parts, locality, groups, keys, limited, widened };
        }
        for skill in new {
            tracing::info!(skill = skill.0, "a part left its interaction region: its set is the whole cell");
            locality.widen(skill);
            keys[skill.index()].clear();
            widened.push(skill);
        }
    }
}

struct Counter<'p> {
    done: AtomicUsize,
    known: AtomicUsize,
    progress: Progress<'p>,
}

/// Walks one group's reachable states, evaluating the keys each layer needs; a group with more states than the
/// limit is left unwalked and its skills' keys are the subsets of their sets.
#[allow(clippy::too_many_arguments)]
fn walk_group(
    twin: &Twin<'_>,
    locality: &Locality,
    group: AssemblyState,
    jobs: usize,
    limits: &Limits,
    keys: &mut [BTreeMap<AssemblyState, Evaluation>],
    limited: &mut Vec<String>,
    counter: &Counter<'_>,
) -> Group {
    let cell = twin.cell();
    let skills: Vec<PartId> = group.parts().collect();
    let mut states: BTreeMap<AssemblyState, GroupState> = BTreeMap::new();
    let mut layer = vec![AssemblyState::EMPTY];
    let mut stopped: Option<String> = None;
    while !layer.is_empty() {
        let mut needed: BTreeSet<(PartId, AssemblyState)> = BTreeSet::new();
        for &state in &layer {
            for &skill in skills.iter().filter(|s| !state.contains(**s)) {
                let key = locality.skill_key(state, skill);
                if !keys[skill.index()].contains_key(&key) {
                    needed.insert((skill, key));
                }
            }
        }
        // Checked before the layer is evaluated: a skill whose outcome depends on most of the group (a cover on
        // every peg) has as many keys as the group has states, and the walk would cost what the full map costs.
        let crowded = skills
            .iter()
            .find(|s| keys[s.index()].len() + needed.iter().filter(|(k, _)| k == *s).count() > limits.keys_per_skill);
        if let Some(skill) = crowded {
            stopped = Some(format!("{} needs more than {} keys in it", cell.part(*skill).name, limits.keys_per_skill));
            break;
        }
        if states.len() + layer.len() > limits.states_per_group {
            stopped = Some(format!("it has more than {} reachable states", limits.states_per_group));
            break;
        }
        evaluate_keys(twin, needed.into_iter().collect(), jobs, keys, counter);
        let mut next = BTreeSet::new();
        for &state in &layer {
            let mut successes = AssemblyState::EMPTY;
            for &skill in skills.iter().filter(|s| !state.contains(**s)) {
                let key = locality.skill_key(state, skill);
                if keys[skill.index()].get(&key).is_some_and(|e| e.outcome.is_success()) {
                    successes = successes.with(skill);
                    next.insert(state.with(skill));
                }
            }
            states.insert(state, GroupState { successes, completions: num_bigint::BigUint::default() });
        }
        layer = next.into_iter().collect();
    }
    if let Some(why) = stopped {
        limited.push(format!(
            "the group of {} parts ({}) is not walked: {why}; the figures that need it are bounds",
            group.count(),
            names(cell, group),
        ));
        evaluate_subsets(twin, locality, &skills, jobs, limits, keys, limited, counter);
        return Group { parts: group, states: None };
    }
    counts::complete(&mut states, group);
    Group { parts: group, states: Some(states) }
}

/// The keys of the skills of an unwalked group: every subset of each set without the skill's own part, up to the
/// limit per skill.
#[allow(clippy::too_many_arguments)]
fn evaluate_subsets(
    twin: &Twin<'_>,
    locality: &Locality,
    skills: &[PartId],
    jobs: usize,
    limits: &Limits,
    keys: &mut [BTreeMap<AssemblyState, Evaluation>],
    limited: &mut Vec<String>,
    counter: &Counter<'_>,
) {
    let cell = twin.cell();
    let mut needed = Vec::new();
    for &skill in skills {
        let others: Vec<PartId> = locality.skill_set(skill).parts().filter(|p| *p != skill).collect();
        let subsets = 1u128 << others.len().min(127);
        if subsets > limits.keys_per_skill as u128 {
            limited.push(format!(
                "{}'s interaction set has {} other parts: its {} subsets cannot all be tried (at most {})",
                cell.part(skill).name,
                others.len(),
                subsets,
                limits.keys_per_skill
            ));
            continue;
        }
        for bits in 0..subsets as u64 {
            let key = others
                .iter()
                .enumerate()
                .filter(|(i, _)| bits & (1 << i) != 0)
                .fold(AssemblyState::EMPTY, |k, (_, p)| k.with(*p));
            if !keys[skill.index()].contains_key(&key) {
                needed.push((skill, key));
            }
        }
    }
    evaluate_keys(twin, needed, jobs, keys, counter);
}

/// Evaluates `needed` over `jobs` threads into `keys`; results are stored by key, so the map is the same for any
/// number of threads.
fn evaluate_keys(
    twin: &Twin<'_>,
    needed: Vec<(PartId, AssemblyState)>,
    jobs: usize,
    keys: &mut [BTreeMap<AssemblyState, Evaluation>],
    counter: &Counter<'_>,
) {
    let results = in_parallel(&needed, jobs, counter, |&(skill, key)| twin.evaluate_skill(key, skill));
    for ((skill, key), evaluation) in needed.into_iter().zip(results) {
        keys[skill.index()].insert(key, evaluation);
    }
}

/// `evaluate` of every item of `work` over `jobs` threads, in the order of `work`.
fn in_parallel<T: Sync>(
    work: &[T],
    jobs: usize,
    counter: &Counter<'_>,
    evaluate: impl Fn(&T) -> Evaluation + Sync,
) -> Vec<Evaluation> {
    let known = counter.known.fetch_add(work.len(), Ordering::Relaxed) + work.len();
    let results: Vec<Mutex<Option<Evaluation>>> = work.iter().map(|_| Mutex::new(None)).collect();
    let next = AtomicUsize::new(0);
    std::thread::scope(|scope| {
        for _ in 0..jobs.max(1).min(work.len()) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(item) = work.get(i) else { break };
                    let evaluation = evaluate(item);
                    if let Ok(mut slot) = results[i].lock() {
                        *slot = Some(evaluation);
                    }
                    (counter.progress)(counter.done.fetch_add(1, Ordering::Relaxed) + 1, known);
                }
            });
        }
    });
    results
        .into_iter()
        .map(|slot| slot.into_inner().ok().flatten().unwrap_or_else(Evaluation::did_not_finish))
        .collect()
}

pub(crate) fn names(cell: &ipc_types::cell::Cell, set: AssemblyState) -> String {
    set.parts().map(|p| cell.part(p).name.as_str()).collect::<Vec<_>>().join(", ")
}

impl KeyMap {
    /// The group `part` belongs to.
    pub fn group_of(&self, part: PartId) -> Option<&Group> {
        self.groups.iter().find(|g| g.parts.contains(part))
    }

    /// How many keys were evaluated, skills only.
    pub fn evaluations(&self) -> usize {
        self.keys.iter().map(BTreeMap::len).sum()
    }

    /// Every evaluated key of every skill, by skill then key.
    pub fn evaluated(&self) -> impl Iterator<Item = (PartId, AssemblyState, &Evaluation)> {
        self.keys.iter().enumerate().flat_map(|(skill, keys)| {
            let skill = PartId(u8::try_from(skill).unwrap_or(u8::MAX));
            keys.iter().map(move |(key, e)| (skill, *key, e))
        })
    }
}

impl KeyMap {
    /// Up to `limit` reachable, incomplete states where no skill succeeds, the most assembled first: in each group
    /// a state where none of its skills succeeds (its full state among them), not all of them full. Empty when
    /// some group was not walked.
    pub fn stuck_states(&self, limit: usize) -> Vec<AssemblyState> {
        let Some(per_group) = self
            .groups
            .iter()
            .map(|g| {
                g.states.as_ref().map(|states| {
                    let mut idle: Vec<AssemblyState> =
                        states.iter().filter(|(_, s)| s.successes.count() == 0).map(|(k, _)| *k).collect();
                    idle.sort_by_key(|s| (std::cmp::Reverse(s.count()), s.0));
                    idle
                })
            })
            .collect::<Option<Vec<_>>>()
        else {
            return Vec::new();
        };
        let full = AssemblyState::full(self.parts);
        let mut stuck = vec![AssemblyState::EMPTY];
        for idle in &per_group {
            // Enough partial products to fill the limit after the full state is dropped.
            stuck = stuck
                .iter()
                .flat_map(|s| idle.iter().map(move |g| AssemblyState(s.0 | g.0)))
                .take(limit.saturating_add(1))
                .collect();
        }
        stuck.retain(|s| *s != full);
        stuck.sort_by_key(|s| (std::cmp::Reverse(s.count()), s.0));
        stuck.truncate(limit);
        stuck
    }
}
