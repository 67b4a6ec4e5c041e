//! The map's figures, exact: within a group by a dynamic program over its walked states, for the cell by
//! composition of groups that never interact.
//!
//! A state of the cell is a state of each group, reachable exactly when each is, and on a complete path exactly
//! when each is; a complete sequence interleaves one complete sequence of each group, so the cell has the
//! multinomial of the group sizes times the product of the groups' counts. Counts are big integers: 24
//! independent parts already have 24! orders, more than 2^64. A group too large to walk has no exact figures; its
//! bounds (every subset reachable, every order complete) make the cell's figures bounds.

use std::collections::BTreeMap;

use ipc_types::AssemblyState;
use num_bigint::BigUint;
use num_traits::{One, Zero};

use super::{Group, GroupState, KeyMap};

/// One figure of the map: exact when every group it needs was walked, and always an upper bound.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Figure {
    pub exact: Option<BigUint>,
    /// Equal to `exact` when there is one.
    pub bound: BigUint,
}

/// The map's figures, as docs/commands.md (`feasibility`) defines them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Counts {
    pub reachable_states: Figure,
    pub feasible_pairs: Figure,
    pub complete_sequences: Figure,
    pub pairs_on_complete_paths: Figure,
    pub dead_end_states: Figure,
    /// The (reachable state, skill not yet done) pairs that the evaluated keys answered.
    pub pairs_answered: Figure,
}

/// Fills in each walked state's number of completions, the fullest states first (a state's successors all have
/// one more part).
pub(crate) fn complete(states: &mut BTreeMap<AssemblyState, GroupState>, group: AssemblyState) {
    let mut order: Vec<AssemblyState> = states.keys().copied().collect();
    order.sort_by_key(|s| std::cmp::Reverse(s.count()));
    for state in order {
        let completions = if state == group {
            BigUint::one()
        } else {
            let successes = states.get(&state).map_or(AssemblyState::EMPTY, |s| s.successes);
            successes
                .parts()
                .filter_map(|k| states.get(&state.with(k)).map(|s| s.completions.clone()))
                .fold(BigUint::zero(), |sum, c| sum + c)
        };
        if let Some(s) = states.get_mut(&state) {
            s.completions = completions;
        }
    }
}

/// One group's figures (or its bounds when it was not walked).
struct GroupFigures {
    size: u32,
    reachable: BigUint,
    feasible: BigUint,
    complete: BigUint,
    on_path: BigUint,
    pairs_on_path: BigUint,
    answered: BigUint,
}

fn figures(group: &Group) -> GroupFigures {
    let size = group.parts.count();
    let Some(states) = &group.states else {
        let subsets = BigUint::one() << size;
        let pairs = BigUint::from(size) * (BigUint::one() << size.saturating_sub(1));
        return GroupFigures {
            size,
            reachable: subsets.clone(),
            feasible: pairs.clone(),
            complete: factorial(size),
            on_path: subsets,
            pairs_on_path: pairs.clone(),
            answered: pairs,
        };
    };
    let on_path = |s: &AssemblyState| states.get(s).is_some_and(|g| !g.completions.is_zero());
    let mut f = GroupFigures {
        size,
        reachable: BigUint::from(states.len()),
        feasible: BigUint::zero(),
        complete: states.get(&AssemblyState::EMPTY).map_or_else(BigUint::zero, |s| s.completions.clone()),
        on_path: BigUint::from(states.keys().filter(|s| on_path(s)).count()),
        pairs_on_path: BigUint::zero(),
        answered: BigUint::zero(),
    };
    for (state, s) in states {
        f.feasible += s.successes.count();
        f.pairs_on_path += s.successes.parts().filter(|k| on_path(&state.with(*k))).count();
        f.answered += size - state.count();
    }
    f
}

fn factorial(n: u32) -> BigUint {
    (1..=n).fold(BigUint::one(), |p, k| p * k)
}

/// `Σ_g own(g) · Π_{h≠g} others(h)`: a pair of one group with any state of the others.
fn spread(
    groups: &[GroupFigures],
    own: impl Fn(&GroupFigures) -> &BigUint,
    others: impl Fn(&GroupFigures) -> &BigUint,
) -> BigUint {
    let mut total = BigUint::zero();
    for (g, group) in groups.iter().enumerate() {
        let rest = groups.iter().enumerate().filter(|(h, _)| *h != g).fold(BigUint::one(), |p, (_, x)| p * others(x));
        total += own(group) * rest;
    }
    total
}

impl KeyMap {
    pub fn counts(&self) -> Counts {
        let all_walked = self.groups.iter().all(Group::walked);
        let groups: Vec<GroupFigures> = self.groups.iter().map(figures).collect();
        let product = |of: &dyn Fn(&GroupFigures) -> &BigUint| groups.iter().fold(BigUint::one(), |p, g| p * of(g));
        let reachable = product(&|g| &g.reachable);
        let on_path = product(&|g| &g.on_path);
        let total: u32 = groups.iter().map(|g| g.size).sum();
        let interleavings = groups.iter().fold(factorial(total), |m, g| m / factorial(g.size));
        let complete = interleavings * product(&|g| &g.complete);
        let figure = |value: BigUint| Figure { exact: all_walked.then(|| value.clone()), bound: value };
        let dead_ends = if all_walked { &reachable - &on_path } else { reachable.clone() };
        Counts {
            feasible_pairs: figure(spread(&groups, |g| &g.feasible, |g| &g.reachable)),
            pairs_on_complete_paths: figure(spread(&groups, |g| &g.pairs_on_path, |g| &g.on_path)),
            pairs_answered: figure(spread(&groups, |g| &g.answered, |g| &g.reachable)),
            reachable_states: figure(reachable),
            complete_sequences: figure(complete),
            dead_end_states: figure(dead_ends),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn factorials_are_exact_beyond_two_to_the_128() {
        // 35! = 10333147966386144929666651337523200000000 > 2^128 (about 3.4e38).
        assert_eq!(factorial(35).to_string(), "10333147966386144929666651337523200000000");
        assert_eq!(factorial(0), BigUint::one());
    }

    fn group(parts: u64, states: &[(u64, u64)]) -> Group {
        let mut map: BTreeMap<AssemblyState, GroupState> = states
            .iter()
            .map(|&(s, ok)| {
                (AssemblyState(s), GroupState { successes: AssemblyState(ok), completions: BigUint::zero() })
            })
            .collect();
        complete(&mut map, AssemblyState(parts));
        Group { parts: AssemblyState(parts), states: Some(map) }
    }

    #[test]
    fn independent_groups_interleave() {
        // Group a: parts 0 and 1, 1 only after 0 (one order). Group b: part 2 alone. Orders: 3!/(2!·1!) · 1 · 1 = 3.
        let a = group(0b011, &[(0b000, 0b001), (0b001, 0b010), (0b011, 0)]);
        let b = group(0b100, &[(0b000, 0b100), (0b100, 0)]);
        let map = KeyMap {
            parts: 3,
            locality: crate::locality::Locality::everything(3),
            groups: vec![a, b],
            keys: vec![BTreeMap::new(); 3],
            limited: vec![],
            widened: vec![],
        };
        let counts = map.counts();
        assert_eq!(counts.complete_sequences.exact, Some(BigUint::from(3u32)));
        // States: 3 of a times 2 of b.
        assert_eq!(counts.reachable_states.exact, Some(BigUint::from(6u32)));
        // Feasible pairs: a's 2 pairs in each of b's 2 states, b's 1 pair in each of a's 3 states.
        assert_eq!(counts.feasible_pairs.exact, Some(BigUint::from(7u32)));
        assert_eq!(counts.dead_end_states.exact, Some(BigUint::zero()));
        // Answered: a's (0:2 + 1:1 + 2:0) = 3 pairs times 2, b's (1 + 0) times 3.
        assert_eq!(counts.pairs_answered.exact, Some(BigUint::from(9u32)));
    }

    #[test]
    fn a_dead_end_is_a_reachable_state_on_no_complete_path() {
        // Parts 0 and 1: 1 first blocks 0 for good. States: {}, {0}, {1}, {0,1}; {1} is a dead end.
        let a = group(0b11, &[(0b00, 0b11), (0b01, 0b10), (0b10, 0), (0b11, 0)]);
        let map = KeyMap {
            parts: 2,
            locality: crate::locality::Locality::everything(2),
            groups: vec![a],
            keys: vec![BTreeMap::new(); 2],
            limited: vec![],
            widened: vec![],
        };
        let counts = map.counts();
        assert_eq!(counts.complete_sequences.exact, Some(BigUint::one()));
        assert_eq!(counts.dead_end_states.exact, Some(BigUint::one()));
        assert_eq!(counts.pairs_on_complete_paths.exact, Some(BigUint::from(2u32)));
    }
}
