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
mod local;
mod rules;
mod successors;
mod transits;
mod walk;

use std::collections::{BTreeMap, BTreeSet};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use ipc_types::{AssemblyState, PartId};

use crate::evaluate::{Evaluation, Twin};
use crate::locality::Locality;

use counts::GroupFigures;
pub use counts::{Counts, Figure};
pub use rules::{Literal, Rule, rule_of};
pub use transits::{KeyedTransit, TransitWalk};
use walk::walk_group;

/// How much the map may hold and try.
#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// The most states one group's walk may hold (16 bytes each, in layers); a larger group is not walked.
    pub states_per_group: usize,
    /// The most states of one group kept as a map of states (what transits and the planner's truth read); a
    /// group with more is counted exactly but its states are not kept.
    pub states_kept_per_group: usize,
    /// The most keys one skill may need: in a group's walk (beyond it the group is not walked), and in a group
    /// that is not walked (the subsets of its set).
    pub keys_per_skill: usize,
    /// The most keys tried for one transit (from, to).
    pub keys_per_transit: usize,
}

/// The default most states of one group's walk: 2^27, about 134 million. The layers hold 16 bytes a state (2 GiB
/// at the limit) and the largest layer's successors and completions a few GiB more while it is built and counted:
/// within a 24 GiB machine that the map shares with the planner and the twin's workers.
pub const STATES_PER_GROUP: usize = 1 << 27;

/// The default most states of one group kept as a map: 2^21, about 2 million, some 100 bytes each with their
/// completions as big integers; what the planner's truth walks.
pub const STATES_KEPT_PER_GROUP: usize = 1 << 21;

/// The most states of one group that `feasibility` keeps by default to check its transits: the transits' walk goes
/// through the group's states once for each pair of its skills, so a group of 32 parts and 150 000 states takes
/// about a minute on two cores, one of 40 parts and 2 million states several.
pub const STATES_KEPT_FOR_TRANSITS: usize = 1 << 16;

impl Default for Limits {
    fn default() -> Limits {
        Limits {
            states_per_group: STATES_PER_GROUP,
            states_kept_per_group: STATES_KEPT_PER_GROUP,
            keys_per_skill: 1 << 14,
            keys_per_transit: 1 << 12,
        }
    }
}

/// One reachable state of a group: which of the group's skills succeed there, and how many orders complete the
/// group from it.
#[derive(Debug, Clone)]
pub(crate) struct GroupState {
    pub successes: AssemblyState,
    pub completions: num_bigint::BigUint,
}

/// Parts that never interact with the rest, their exact figures when they were walked, and their reachable states
/// when there were few enough to keep.
#[derive(Debug, Clone)]
pub struct Group {
    pub parts: AssemblyState,
    /// Every reachable state of the group (its parts only), None when there were too many to walk or to keep.
    pub(crate) states: Option<BTreeMap<AssemblyState, GroupState>>,
    /// The group's exact figures, None when it was not walked.
    pub(crate) figures: Option<GroupFigures>,
}

impl Group {
    /// Whether the group's states were walked, so that its figures are exact.
    pub fn walked(&self) -> bool {
        self.figures.is_some()
    }

    /// Whether its states are kept as a map (what transits need), not only counted.
    pub fn kept(&self) -> bool {
        self.states.is_some()
    }

    pub fn reachable_states(&self) -> Option<usize> {
        self.figures.as_ref().and_then(GroupFigures::reachable_states)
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
    /// Wall seconds spent evaluating keys (the rest of the map's time walks and counts states).
    pub evaluating_s: f64,
}

/// Progress: evaluations done, evaluations known to be needed so far.
pub type Progress<'p> = &'p (dyn Fn(usize, usize) + Sync);

/// Maps `twin`'s cell by keys with `jobs` worker threads.
pub fn explore_by_keys(twin: &Twin<'_>, jobs: usize, limits: &Limits, progress: Progress<'_>) -> KeyMap {
    explore_by_keys_from(twin, Vec::new(), jobs, limits, progress)
}

/// Maps `twin`'s cell by keys as [`explore_by_keys`] does, taking the answers of `known` (each skill's keys under
/// its set in `twin`'s locality, as a journal holds them) instead of evaluating them again: a report of a run
/// re-evaluates only the keys the run never asked. The twin is deterministic, so the map is the one
/// `explore_by_keys` makes.
pub fn explore_by_keys_from(
    twin: &Twin<'_>,
    known: Vec<BTreeMap<AssemblyState, Evaluation>>,
    jobs: usize,
    limits: &Limits,
    progress: Progress<'_>,
) -> KeyMap {
    let parts = twin.cell().part_count();
    let mut locality = twin.locality().clone();
    let mut keys: Vec<BTreeMap<AssemblyState, Evaluation>> = vec![BTreeMap::new(); parts];
    for (skill, answers) in known.into_iter().enumerate().take(parts) {
        let set = locality.skill_set(PartId(u8::try_from(skill).unwrap_or(u8::MAX)));
        // An answer that does not stand for its key (another set, a part that left its region) is asked again.
        keys[skill] =
            answers.into_iter().filter(|(key, e)| key.masked(set) == *key && !e.full_scene_fallback).collect();
    }
    let mut widened = Vec::new();
    let counter =
        Counter { done: AtomicUsize::new(0), known: AtomicUsize::new(0), progress, evaluating: Mutex::new(0.0) };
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
            let evaluating_s = counter.evaluating.into_inner().unwrap_or(0.0);
            return KeyMap { parts, locality, groups, keys, limited, widened, evaluating_s };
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
    /// Wall seconds inside `in_parallel`.
    evaluating: Mutex<f64>,
}

/// `work` mapped by `f` over up to `jobs` threads, each a contiguous share, the results in the order of `work`.
pub(crate) fn map_in_threads<T: Send, R: Send>(work: Vec<T>, jobs: usize, f: impl Fn(T) -> R + Sync) -> Vec<R> {
    let threads = jobs.max(1).min(work.len());
    if threads <= 1 {
        return work.into_iter().map(f).collect();
    }
    let share = work.len().div_ceil(threads);
    let mut shares: Vec<Vec<T>> = Vec::with_capacity(threads);
    let mut rest = work;
    while !rest.is_empty() {
        let tail = rest.split_off(share.min(rest.len()));
        shares.push(std::mem::replace(&mut rest, tail));
    }
    let f = &f;
    std::thread::scope(|scope| {
        let handles: Vec<_> =
            shares.into_iter().map(|share| scope.spawn(move || share.into_iter().map(f).collect::<Vec<R>>())).collect();
        // A worker that panicked loses its share: the panic goes on in this thread rather than a short result.
        handles.into_iter().flat_map(|h| h.join().unwrap_or_else(|e| std::panic::resume_unwind(e))).collect()
    })
}

/// `evaluate` of every item of `work` over `jobs` threads, in the order of `work`.
fn in_parallel<T: Sync>(
    work: &[T],
    jobs: usize,
    counter: &Counter<'_>,
    evaluate: impl Fn(&T) -> Evaluation + Sync,
) -> Vec<Evaluation> {
    let started = std::time::Instant::now();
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
    if let Ok(mut evaluating) = counter.evaluating.lock() {
        *evaluating += started.elapsed().as_secs_f64();
    }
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

/// One reachable state of the cell as the map holds it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct MapState {
    pub state: AssemblyState,
    /// The skills that succeed there.
    pub successes: AssemblyState,
    /// Some complete sequence passes through it (else it is a dead end).
    pub on_complete_path: bool,
}

impl KeyMap {
    /// Every reachable state of the cell, ascending, composed from its groups' kept states (a state of the cell is
    /// one state of each group): what a picture of the map draws. None when some group's states were not kept, or
    /// when the cell has more than `limit` states.
    pub fn cell_states(&self, limit: usize) -> Option<Vec<MapState>> {
        let kept: Vec<&BTreeMap<AssemblyState, GroupState>> =
            self.groups.iter().map(|g| g.states.as_ref()).collect::<Option<_>>()?;
        let total = kept.iter().try_fold(1usize, |n, g| n.checked_mul(g.len()))?;
        if total > limit {
            return None;
        }
        let mut states =
            vec![MapState { state: AssemblyState::EMPTY, successes: AssemblyState::EMPTY, on_complete_path: true }];
        for group in kept {
            states = states
                .iter()
                .flat_map(|s| {
                    group.iter().map(move |(g, gs)| MapState {
                        state: AssemblyState(s.state.0 | g.0),
                        successes: AssemblyState(s.successes.0 | gs.successes.0),
                        on_complete_path: s.on_complete_path && !num_traits::Zero::is_zero(&gs.completions),
                    })
                })
                .collect();
        }
        states.sort_by_key(|s| s.state);
        Some(states)
    }
}

impl KeyMap {
    /// Up to `limit` reachable, incomplete states where no skill succeeds, the most assembled first: in each group
    /// a state where none of its skills succeeds (its full state among them), not all of them full. Empty when
    /// some group was not walked; each group keeps its first `IDLE_KEPT` such states, so a `limit` beyond that may
    /// list fewer.
    pub fn stuck_states(&self, limit: usize) -> Vec<AssemblyState> {
        let Some(per_group) =
            self.groups.iter().map(|g| g.figures.as_ref().map(|f| f.idle.clone())).collect::<Option<Vec<_>>>()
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
