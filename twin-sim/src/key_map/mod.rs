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
use counts::{GroupFigures, Layer};
pub use rules::{Literal, Rule, rule_of};
pub use transits::{KeyedTransit, TransitWalk};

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

/// Walks one group's reachable states layer by layer, evaluating the keys each layer needs, and counts them; a
/// group with more states than the limit is left unwalked and its skills' keys are the subsets of their sets.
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
    let mut outcomes: Vec<Outcomes> =
        skills.iter().map(|&s| Outcomes::of(locality.skill_set(s), &keys[s.index()])).collect();
    let mut layers: Vec<Layer> = Vec::new();
    let mut walked = 0usize;
    let mut layer: Vec<u64> = vec![0];
    let mut stopped: Option<String> = None;
    while !layer.is_empty() {
        // One pass over the layer: the successes its known keys give, and the pairs whose keys are not known yet.
        let (mut successes, pending) = known_successes(&layer, &skills, &outcomes, jobs);
        let mut needed: Vec<(PartId, AssemblyState)> = Vec::new();
        for &(i, s) in &pending {
            if outcomes[s].look(layer[i]) == UNKNOWN {
                let skill = skills[s];
                outcomes[s].mark(layer[i], REQUESTED);
                needed.push((skill, AssemblyState(layer[i] & locality.skill_set(skill).0)));
            }
        }
        // Checked before the layer is evaluated: a skill whose outcome depends on most of the group (a cover on
        // every peg) has as many keys as the group has states, and the walk would cost what the full map costs.
        let crowded = skills.iter().zip(&outcomes).find(|(_, o)| o.known > limits.keys_per_skill);
        if let Some((skill, _)) = crowded {
            stopped = Some(format!("{} needs more than {} keys in it", cell.part(*skill).name, limits.keys_per_skill));
            break;
        }
        if walked + layer.len() > limits.states_per_group {
            stopped = Some(format!("it has more than {} reachable states", limits.states_per_group));
            break;
        }
        needed.sort_unstable();
        evaluate_keys(twin, needed.clone(), jobs, keys, counter);
        for (skill, key) in needed {
            if let (Some(s), Some(e)) = (skills.iter().position(|k| *k == skill), keys[skill.index()].get(&key)) {
                outcomes[s].mark(key.0, if e.outcome.is_success() { SUCCEEDS } else { FAILS });
            }
        }
        for (i, s) in pending {
            if outcomes[s].look(layer[i]) == SUCCEEDS {
                successes[i] |= 1 << skills[s].0;
            }
        }
        // The successors through one skill are in ascending order already (adding one bit keeps the order of the
        // states without it): the next layer merges one run a skill.
        let mut runs: Vec<Vec<u64>> = vec![Vec::new(); 64];
        for (&state, &succeeding) in layer.iter().zip(&successes) {
            let mut bits = succeeding;
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                runs[k].push(state | 1 << k);
            }
        }
        let next = merge_runs(runs, jobs);
        walked += layer.len();
        layers.push(Layer { states: std::mem::replace(&mut layer, next), successes });
    }
    if let Some(why) = stopped {
        limited.push(format!(
            "the group of {} parts ({}) is not walked: {why}; the figures that need it are bounds",
            group.count(),
            names(cell, group),
        ));
        drop(layers);
        evaluate_subsets(twin, locality, &skills, jobs, limits, keys, limited, counter);
        return Group { parts: group, states: None, figures: None };
    }
    let keep = walked <= limits.states_kept_per_group;
    if !keep {
        limited.push(format!(
            "the group of {} parts ({}) is counted exactly but its {walked} states are not kept (more than {}): \
             its transits are not checked",
            group.count(),
            names(cell, group),
            limits.states_kept_per_group,
        ));
    }
    let (figures, states) = counts::count_layers(&layers, group, keep, jobs);
    Group { parts: group, states, figures: Some(figures) }
}

/// The skills of `skills` that succeed in each state of `layer` as far as `outcomes` knows, and the (state index,
/// skill index) pairs whose keys are not known yet; over `jobs` threads, each a contiguous part of the layer, so
/// the result is the same for any number.
fn known_successes(
    layer: &[u64],
    skills: &[PartId],
    outcomes: &[Outcomes],
    jobs: usize,
) -> (Vec<u64>, Vec<(usize, usize)>) {
    let mut index_of = [usize::MAX; 64];
    for (s, skill) in skills.iter().enumerate() {
        index_of[skill.index() % 64] = s;
    }
    let group = skills.iter().fold(0u64, |g, s| g | 1 << s.0);
    let chunk = layer.len().div_ceil(jobs.max(1)).max(1 << 14);
    let parts: Vec<(usize, &[u64])> = layer.chunks(chunk).enumerate().map(|(c, states)| (c * chunk, states)).collect();
    let answers = map_in_threads(parts, jobs, |(first, states)| {
        let mut successes = Vec::with_capacity(states.len());
        let mut pending = Vec::new();
        for (i, &state) in states.iter().enumerate() {
            let mut succeeding = 0u64;
            let mut missing = group & !state;
            while missing != 0 {
                let k = missing.trailing_zeros();
                missing &= missing - 1;
                let s = index_of[k as usize];
                match outcomes[s].look(state) {
                    SUCCEEDS => succeeding |= 1 << k,
                    FAILS => {}
                    _ => pending.push((first + i, s)),
                }
            }
            successes.push(succeeding);
        }
        (successes, pending)
    });
    let mut successes = Vec::with_capacity(layer.len());
    let mut pending = Vec::new();
    for (s, p) in answers {
        successes.extend(s);
        pending.extend(p);
    }
    (successes, pending)
}

/// The ascending, distinct union of ascending runs: merged two by two, the pairs of each round over `jobs`
/// threads.
fn merge_runs(mut runs: Vec<Vec<u64>>, jobs: usize) -> Vec<u64> {
    runs.retain(|r| !r.is_empty());
    while runs.len() > 1 {
        let mut pairs = Vec::with_capacity(runs.len() / 2);
        let mut left_over = None;
        let mut rest = runs.into_iter();
        while let Some(a) = rest.next() {
            match rest.next() {
                Some(b) => pairs.push((a, b)),
                None => left_over = Some(a),
            }
        }
        runs = map_in_threads(pairs, jobs, |(a, b)| merge_two(&a, &b));
        runs.extend(left_over);
    }
    // Each run holds distinct states (one skill's successors of distinct states), so the last one is the union.
    runs.pop().unwrap_or_default()
}

fn merge_two(a: &[u64], b: &[u64]) -> Vec<u64> {
    let mut merged = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() && j < b.len() {
        let (x, y) = (a[i], b[j]);
        if x <= y {
            merged.push(x);
            i += 1;
            if x == y {
                j += 1;
            }
        } else {
            merged.push(y);
            j += 1;
        }
    }
    merged.extend_from_slice(&a[i..]);
    merged.extend_from_slice(&b[j..]);
    merged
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

/// One skill's evaluated outcomes by key, for the walk's millions of look-ups: a table indexed by the key's bits
/// within the skill's set when the set is small, a hash map otherwise.
struct Outcomes {
    set: u64,
    /// For each byte of a state that the set reaches: its shift, and for each value of that byte its bits of the
    /// table's index (the set's parts numbered from its lowest).
    bytes: Vec<(u32, [u32; 256])>,
    table: OutcomeTable,
    /// Keys evaluated or requested.
    known: usize,
}

enum OutcomeTable {
    Dense(Vec<u8>),
    Sparse(std::collections::HashMap<u64, u8>),
}

const UNKNOWN: u8 = 0;
const REQUESTED: u8 = 1;
const SUCCEEDS: u8 = 2;
const FAILS: u8 = 3;

/// The widest set whose outcomes are a dense table (a byte each of its 2^20 keys: 1 MiB).
const DENSE_BITS: u32 = 20;

impl Outcomes {
    fn of(set: AssemblyState, evaluated: &BTreeMap<AssemblyState, Evaluation>) -> Outcomes {
        let table = if set.count() <= DENSE_BITS {
            OutcomeTable::Dense(vec![UNKNOWN; 1 << set.count()])
        } else {
            OutcomeTable::Sparse(std::collections::HashMap::new())
        };
        let mut bytes = Vec::new();
        let mut rank = 0u32;
        for byte in 0..8u32 {
            let mask = (set.0 >> (8 * byte)) & 0xff;
            if mask == 0 {
                continue;
            }
            let mut bits = [0u32; 256];
            for (value, index) in bits.iter_mut().enumerate() {
                for (r, bit) in (rank..).zip((0..8).filter(|b| mask & 1 << b != 0)) {
                    if value & 1 << bit != 0 {
                        *index |= 1 << r;
                    }
                }
            }
            rank += mask.count_ones();
            bytes.push((8 * byte, bits));
        }
        let mut outcomes = Outcomes { set: set.0, bytes, table, known: 0 };
        for (key, e) in evaluated {
            outcomes.mark(key.0, if e.outcome.is_success() { SUCCEEDS } else { FAILS });
        }
        outcomes
    }

    fn index(&self, state: u64) -> usize {
        self.bytes.iter().fold(0usize, |i, (shift, bits)| i | bits[((state >> shift) & 0xff) as usize] as usize)
    }

    /// What is known of the key of `state`.
    fn look(&self, state: u64) -> u8 {
        match &self.table {
            OutcomeTable::Dense(table) => table[self.index(state)],
            OutcomeTable::Sparse(map) => map.get(&(state & self.set)).copied().unwrap_or(UNKNOWN),
        }
    }

    fn mark(&mut self, state: u64, value: u8) {
        let index = self.index(state);
        let slot = match &mut self.table {
            OutcomeTable::Dense(table) => &mut table[index],
            OutcomeTable::Sparse(map) => map.entry(state & self.set).or_insert(UNKNOWN),
        };
        if *slot == UNKNOWN {
            self.known += 1;
        }
        *slot = value;
    }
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
