//! One group's walk: its reachable states layer by layer (each next layer from `successors`), each key a
//! layer needs evaluated once, and, for a group too large to walk, its skills' keys on the subsets of their sets.

use std::collections::BTreeMap;

use ipc_types::{AssemblyState, PartId};

use super::counts::{self, Layer};
use super::local::GroupBits;
use super::successors::Successors;
use super::{Counter, Group, Limits, in_parallel, map_in_threads, names};
use crate::evaluate::{Evaluation, Twin};
use crate::locality::Locality;

/// Walks one group's reachable states layer by layer, evaluating the keys each layer needs, and counts them; a
/// group with more states than the limit (or more parts than a local state holds) is left unwalked and its skills'
/// keys are the subsets of their sets. The walk's states are local to the group (`GroupBits`): bit `s` is
/// `skills[s]`.
#[allow(clippy::too_many_arguments)]
pub(super) fn walk_group(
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
    let Some(bits) = GroupBits::of(group) else {
        let why = format!("it has more than {} parts, the most a walk holds in one word a state", GroupBits::MAX_PARTS);
        return unwalked(twin, locality, group, &skills, &why, jobs, limits, keys, limited, counter);
    };
    let mut outcomes: Vec<Outcomes> =
        skills.iter().map(|&s| Outcomes::of(&bits, locality.skill_set(s), &keys[s.index()])).collect();
    let mut layers: Vec<Layer> = Vec::new();
    let mut walked = 0usize;
    let mut layer: Vec<u64> = vec![0];
    let mut stopped: Option<String> = None;
    let mut successors = Successors::default();
    while !layer.is_empty() {
        // One pass over the layer: the successes its known keys give, and the pairs whose keys are not known yet.
        let (mut successes, pending) = known_successes(&layer, bits.full(), &outcomes, jobs);
        let mut needed: Vec<(PartId, AssemblyState)> = Vec::new();
        for &(i, s) in &pending {
            if outcomes[s].look(layer[i]) == UNKNOWN {
                outcomes[s].mark(layer[i], REQUESTED);
                needed.push((skills[s], bits.global(layer[i] & outcomes[s].set)));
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
                outcomes[s].mark(bits.local(key), if e.outcome.is_success() { SUCCEEDS } else { FAILS });
            }
        }
        for (i, s) in pending {
            if outcomes[s].look(layer[i]) == SUCCEEDS {
                successes[i] |= 1 << s;
            }
        }
        // A state of the next layer has at most one parent per part it holds (`layers.len() + 1` of them), so these
        // successors (`edges`) make at least `edges / (layers.len() + 1)` distinct states. When that alone passes the
        // limit, the next turn would stop the walk for certain: it stops here instead, before the runs are built
        // (one entry per success, several times the next layer's states, gigabytes in a group far beyond).
        let edges: usize = successes.iter().map(|s| s.count_ones() as usize).sum();
        if walked + layer.len() + edges.div_ceil(layers.len() + 1) > limits.states_per_group {
            stopped = Some(format!("it has more than {} reachable states", limits.states_per_group));
            break;
        }
        let next = successors.next_layer(&layer, &successes, jobs);
        walked += layer.len();
        layers.push(Layer { states: std::mem::replace(&mut layer, next), successes });
    }
    if let Some(why) = stopped {
        drop(layers);
        return unwalked(twin, locality, group, &skills, &why, jobs, limits, keys, limited, counter);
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
    let (figures, states) = counts::count_layers(&layers, &bits, keep, jobs);
    Group { parts: group, states, figures: Some(figures) }
}

/// A group that is not walked, and why: said in `limited`, its skills' keys the subsets of their sets.
#[allow(clippy::too_many_arguments)]
fn unwalked(
    twin: &Twin<'_>,
    locality: &Locality,
    group: AssemblyState,
    skills: &[PartId],
    why: &str,
    jobs: usize,
    limits: &Limits,
    keys: &mut [BTreeMap<AssemblyState, Evaluation>],
    limited: &mut Vec<String>,
    counter: &Counter<'_>,
) -> Group {
    limited.push(format!(
        "the group of {} parts ({}) is not walked: {why}; the figures that need it are bounds",
        group.count(),
        names(twin.cell(), group),
    ));
    evaluate_subsets(twin, locality, skills, jobs, limits, keys, limited, counter);
    Group { parts: group, states: None, figures: None }
}

/// The skills of the group (local bits of `group`) that succeed in each state of `layer` as far as `outcomes`
/// knows, and the (state index, skill index) pairs whose keys are not known yet; over `jobs` threads, each a
/// contiguous part of the layer, so the result is the same for any number.
fn known_successes(layer: &[u64], group: u64, outcomes: &[Outcomes], jobs: usize) -> (Vec<u64>, Vec<(usize, usize)>) {
    let chunk = layer.len().div_ceil(jobs.max(1)).max(1 << 14);
    let parts: Vec<(usize, &[u64])> = layer.chunks(chunk).enumerate().map(|(c, states)| (c * chunk, states)).collect();
    let answers = map_in_threads(parts, jobs, |(first, states)| {
        let mut successes = vec![0u64; states.len()];
        let mut pending = Vec::new();
        // Skill by skill over a block of states that stays in the first-level cache: one skill's table is then read
        // for a whole block at a time (sorted states give nearby keys), instead of every table for every state.
        for (b, block) in states.chunks(LOOK_UP_BLOCK).enumerate() {
            let offset = b * LOOK_UP_BLOCK;
            let succeeding = &mut successes[offset..offset + block.len()];
            let mut skills = group;
            while skills != 0 {
                let s = skills.trailing_zeros() as usize;
                skills &= skills - 1;
                let bit = 1u64 << s;
                let outcomes = &outcomes[s];
                for (i, &state) in block.iter().enumerate() {
                    if state & bit != 0 {
                        continue;
                    }
                    match outcomes.look(state) {
                        SUCCEEDS => succeeding[i] |= bit,
                        FAILS => {}
                        _ => pending.push((first + offset + i, s)),
                    }
                }
            }
        }
        // `pending` is in the blocks' skill-by-skill order: nothing depends on it, the keys it asks for are sorted.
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

/// States a block of `known_successes` holds: 32 KiB, a first-level cache.
const LOOK_UP_BLOCK: usize = 4096;

/// One skill's evaluated outcomes by key (group-local), for the walk's millions of look-ups: a table indexed by the
/// key's bits within the skill's set when the set is small, a hash map otherwise.
struct Outcomes {
    /// The skill's interaction set, locally.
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
    fn of(bits: &GroupBits, set: AssemblyState, evaluated: &BTreeMap<AssemblyState, Evaluation>) -> Outcomes {
        let set = bits.local(set);
        let table = if set.count_ones() <= DENSE_BITS {
            OutcomeTable::Dense(vec![UNKNOWN; 1 << set.count_ones()])
        } else {
            OutcomeTable::Sparse(std::collections::HashMap::new())
        };
        let mut bytes = Vec::new();
        let mut rank = 0u32;
        for byte in 0..8u32 {
            let mask = (set >> (8 * byte)) & 0xff;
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
        let mut outcomes = Outcomes { set, bytes, table, known: 0 };
        for (key, e) in evaluated {
            outcomes.mark(bits.local(*key), if e.outcome.is_success() { SUCCEEDS } else { FAILS });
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
