//! `twinplan feasibility` without a complete sequence under the margin: the fewest tight skills that, allowed, give
//! one, so that the worker knows which passes the cell's geometry cannot clear and how close each comes.
//!
//! Allowing a skill is answering its `tight` keys as successes: the map is walked again from the keys already
//! evaluated (`explore_by_keys_from`), so no physics runs again but for the states that allowing opens, whose own
//! tight keys of the allowed skills are allowed in turn until no new one appears. Sets are tried by size, the
//! smallest first, and within a size in the order of the skills' ids; the first set that gives a complete sequence
//! is named.

use std::collections::BTreeMap;

use ipc_types::{AssemblyState, Outcome, PartId};
use num_bigint::BigUint;
use serde::Serialize;
use twin_sim::key_map::Limits;
use twin_sim::{Evaluation, KeyMap, Twin};

use super::Count;

/// The most tight skills whose sets are tried: 2^12 walks of the map at most.
const MOST_CANDIDATES: usize = 12;
/// Rounds of allowing the tight keys that an allowed skill's newly reached states evaluate.
const MOST_ROUNDS: usize = 16;

#[derive(Debug, Serialize)]
pub(crate) struct FewestTight {
    /// The skills to allow, each with how many of its keys are tight and its closest pass among them.
    pub skills: Vec<TightSkill>,
    /// The complete sequences once they are allowed.
    pub complete_sequences: Option<Count>,
}

#[derive(Debug, Serialize)]
pub(crate) struct TightSkill {
    pub skill: String,
    pub tight_keys: usize,
    /// Metres: the least room of its tight keys.
    pub clearance_m: Option<f64>,
    /// That key's evidence message.
    pub message: String,
}

/// The fewest tight skills to allow for a complete sequence, or None when no set of at most `MOST_CANDIDATES` does
/// (a warning says when there were more to try).
pub(crate) fn fewest(twin: &Twin<'_>, map: &KeyMap, jobs: usize, limits: &Limits) -> Option<FewestTight> {
    let candidates: Vec<PartId> = (0..map.keys.len())
        .filter(|&s| map.keys[s].values().any(|e| e.outcome == Outcome::Tight))
        .map(|s| PartId(u8::try_from(s).unwrap_or(u8::MAX)))
        .collect();
    if candidates.len() > MOST_CANDIDATES {
        tracing::warn!(
            tight_skills = candidates.len(),
            "more tight skills than the {MOST_CANDIDATES} whose sets are tried: the fewest to allow is not sought"
        );
        return None;
    }
    for size in 1..=candidates.len() {
        for set in subsets(candidates.len(), size) {
            let allowed: Vec<PartId> = set.iter().map(|&i| candidates[i]).collect();
            let Some(sequences) = allowing(twin, map, &allowed, jobs, limits) else { continue };
            let skills = allowed.iter().map(|&s| tight_skill(twin, map, s)).collect();
            return Some(FewestTight { skills, complete_sequences: Some(Count(sequences)) });
        }
    }
    None
}

/// The map with `allowed`'s tight keys answered as successes, and its complete sequences when there are any.
fn allowing(twin: &Twin<'_>, map: &KeyMap, allowed: &[PartId], jobs: usize, limits: &Limits) -> Option<BigUint> {
    let mut known: Vec<BTreeMap<AssemblyState, Evaluation>> = map
        .keys
        .iter()
        .enumerate()
        // A widened skill's keys are of the whole cell, not of its set: the walk finds its own.
        .map(|(s, keys)| if map.widened.iter().any(|w| w.index() == s) { BTreeMap::new() } else { keys.clone() })
        .collect();
    for _ in 0..MOST_ROUNDS {
        for skill in allowed {
            for evaluation in known[skill.index()].values_mut().filter(|e| e.outcome == Outcome::Tight) {
                evaluation.outcome = Outcome::Success;
            }
        }
        let walked = twin_sim::explore_by_keys_from(twin, known, jobs, limits, &|_, _| {});
        if allowed.iter().any(|s| walked.keys[s.index()].values().any(|e| e.outcome == Outcome::Tight)) {
            known = walked.keys;
            continue;
        }
        let sequences = walked.counts().complete_sequences.exact?;
        return (sequences > BigUint::ZERO).then_some(sequences);
    }
    tracing::warn!("allowing tight skills did not settle in {MOST_ROUNDS} rounds");
    None
}

/// An allowed skill as the worker reads it: its tight keys in the original map and the closest among them.
fn tight_skill(twin: &Twin<'_>, map: &KeyMap, skill: PartId) -> TightSkill {
    let tight: BTreeMap<AssemblyState, &Evaluation> =
        map.keys[skill.index()].iter().filter(|(_, e)| e.outcome == Outcome::Tight).map(|(k, e)| (*k, e)).collect();
    // Keys ascend: of equal clearances the first key is kept.
    let closest = tight.values().fold(None, |best: Option<&Evaluation>, e| match (best, e.evidence.clearance) {
        (Some(b), Some(c)) if b.evidence.clearance.is_some_and(|d| d <= c) => Some(b),
        (_, Some(_)) => Some(e),
        (best, None) => best,
    });
    TightSkill {
        skill: twin.cell().part(skill).name.clone(),
        tight_keys: tight.len(),
        clearance_m: closest.and_then(|e| e.evidence.clearance),
        message: closest.map_or_else(String::new, |e| e.evidence.message.clone()),
    }
}

/// The `size`-element subsets of `0..n`, in lexicographic order.
fn subsets(n: usize, size: usize) -> Vec<Vec<usize>> {
    let mut out = Vec::new();
    let mut current = Vec::with_capacity(size);
    fn extend(start: usize, n: usize, size: usize, current: &mut Vec<usize>, out: &mut Vec<Vec<usize>>) {
        if current.len() == size {
            out.push(current.clone());
            return;
        }
        for i in start..n {
            current.push(i);
            extend(i + 1, n, size, current, out);
            current.pop();
        }
    }
    extend(0, n, size, &mut current, &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::subsets;

    #[test]
    fn subsets_come_smallest_first_in_order() {
        assert_eq!(subsets(3, 1), vec![vec![0], vec![1], vec![2]]);
        assert_eq!(subsets(3, 2), vec![vec![0, 1], vec![0, 2], vec![1, 2]]);
        assert_eq!(subsets(3, 3), vec![vec![0, 1, 2]]);
        assert_eq!(subsets(4, 2).len(), 6);
    }
}
