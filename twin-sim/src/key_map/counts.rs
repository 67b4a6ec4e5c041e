//! The map's figures, exact: within a group by a dynamic program over its walked states layer by layer, for the
//! cell by composition of groups that never interact.
//!
//! A group's walk keeps each layer (the states with k parts) as a sorted list of states and, for each, the mask of
//! its skills that succeed: 16 bytes a state. The counts then run from the fullest layer back to the empty state,
//! holding the completions (orders that complete the group from a state) of two layers only, so a group of tens of
//! millions of states is counted exactly without a map per state.
//!
//! A state of the cell is a state of each group, reachable exactly when each is, and on a complete path exactly
//! when each is; a complete sequence interleaves one complete sequence of each group, so the cell has the
//! multinomial of the group sizes times the product of the groups' counts. Counts are big integers: 24
//! independent parts already have 24! orders, more than 2^64. A group too large to walk has no exact figures; its
//! bounds (every subset reachable, every order complete) make the cell's figures bounds.

use std::collections::BTreeMap;

use ipc_types::AssemblyState;
use num_bigint::BigUint;
use num_traits::{One, ToPrimitive, Zero};

use super::local::GroupBits;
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

/// One layer of a group's walk: its states in ascending order and, for each, the skills that succeed there, both
/// in the group's own numbering (`GroupBits`).
#[derive(Debug, Clone, Default)]
pub(crate) struct Layer {
    pub states: Vec<u64>,
    pub successes: Vec<u64>,
}

/// The most states where no skill succeeds that a group keeps (the most assembled first), for `stuck_states`.
pub(crate) const IDLE_KEPT: usize = 4096;

/// One group's figures (or its bounds when it was not walked).
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct GroupFigures {
    pub size: u32,
    pub reachable: BigUint,
    pub feasible: BigUint,
    pub complete: BigUint,
    pub on_path: BigUint,
    pub pairs_on_path: BigUint,
    pub answered: BigUint,
    /// Up to `IDLE_KEPT` reachable states where none of the group's skills succeeds, the most assembled first
    /// (then ascending); the group's full state among them when it is reached.
    pub idle: Vec<AssemblyState>,
}

/// Completions of one layer: machine integers while they fit, which they do but for groups with astronomically
/// many orders; then the pass runs again in big integers.
trait Tally: Clone + Zero + One + Send + Sync {
    fn checked_sum(&self, other: &Self) -> Option<Self>;
    fn to_big(&self) -> BigUint;
}

impl Tally for u128 {
    fn checked_sum(&self, other: &u128) -> Option<u128> {
        self.checked_add(*other)
    }

    fn to_big(&self) -> BigUint {
        BigUint::from(*self)
    }
}

impl Tally for BigUint {
    fn checked_sum(&self, other: &BigUint) -> Option<BigUint> {
        Some(self + other)
    }

    fn to_big(&self) -> BigUint {
        self.clone()
    }
}

/// The exact figures of a walked group from its layers (the empty state's first), and, when `keep` is set, its map
/// of states with their completions.
pub(crate) fn count_layers(
    layers: &[Layer],
    group: &GroupBits,
    keep: bool,
    jobs: usize,
) -> (GroupFigures, Option<BTreeMap<AssemblyState, GroupState>>) {
    count_with::<u128>(layers, group, keep, jobs)
}

/// `count_layers` with `S` as the machine integer of the fuller layers.
fn count_with<S: Tally>(
    layers: &[Layer],
    bits: &GroupBits,
    keep: bool,
    jobs: usize,
) -> (GroupFigures, Option<BTreeMap<AssemblyState, GroupState>>) {
    let group = bits.full();
    let size = group.count_ones();
    let mut figures = GroupFigures {
        size,
        reachable: BigUint::zero(),
        feasible: BigUint::zero(),
        complete: BigUint::zero(),
        on_path: BigUint::zero(),
        pairs_on_path: BigUint::zero(),
        answered: BigUint::zero(),
        idle: Vec::new(),
    };
    let mut map = keep.then(BTreeMap::new);
    let mut tally = LayerTally::default();
    // The completions of the layer after the current one: machine integers while they fit (the fuller layers,
    // where most states are), big integers from the first layer whose counts overflow on.
    let mut next: (&[u64], Completions<S>) = (&[], Completions::Small(Vec::new()));
    for layer in layers.iter().rev() {
        let completions = match &next.1 {
            Completions::Small(after) => match layer_pass::<S>(layer, next.0, after, group, jobs) {
                Some((counts, t)) => (Completions::Small(counts), t),
                None => {
                    let after: Vec<BigUint> = after.iter().map(Tally::to_big).collect();
                    let (counts, t) = big_pass(layer, next.0, &after, group, jobs);
                    (Completions::Big(counts), t)
                }
            },
            Completions::Big(after) => {
                let (counts, t) = big_pass(layer, next.0, after, group, jobs);
                (Completions::Big(counts), t)
            }
        };
        let (completions, t) = completions;
        tally.add(&t);
        for (i, (&state, &successes)) in layer.states.iter().zip(&layer.successes).enumerate() {
            if successes == 0 && figures.idle.len() < IDLE_KEPT {
                figures.idle.push(bits.global(state));
            }
            if let Some(map) = map.as_mut() {
                let completions = completions.big(i);
                map.insert(bits.global(state), GroupState { successes: bits.global(successes), completions });
            }
        }
        if layer.states.first() == Some(&0) {
            figures.complete = completions.big(0);
        }
        next = (&layer.states, completions);
    }
    figures.reachable = BigUint::from(tally.reachable);
    figures.on_path = BigUint::from(tally.on_path);
    figures.feasible = BigUint::from(tally.feasible);
    figures.pairs_on_path = BigUint::from(tally.pairs_on_path);
    figures.answered = BigUint::from(tally.answered);
    (figures, map)
}

/// One layer's completions.
enum Completions<S> {
    Small(Vec<S>),
    Big(Vec<BigUint>),
}

impl<S: Tally> Completions<S> {
    fn big(&self, i: usize) -> BigUint {
        match self {
            Completions::Small(counts) => counts.get(i).map_or_else(BigUint::zero, Tally::to_big),
            Completions::Big(counts) => counts.get(i).cloned().unwrap_or_default(),
        }
    }
}

/// A layer's part of the group's figures (u64: a group has far fewer than 2^64 / 64 states).
#[derive(Debug, Default, Clone, Copy)]
struct LayerTally {
    reachable: u64,
    on_path: u64,
    feasible: u64,
    pairs_on_path: u64,
    answered: u64,
}

impl LayerTally {
    fn add(&mut self, other: &LayerTally) {
        self.reachable += other.reachable;
        self.on_path += other.on_path;
        self.feasible += other.feasible;
        self.pairs_on_path += other.pairs_on_path;
        self.answered += other.answered;
    }
}

fn big_pass(layer: &Layer, next: &[u64], after: &[BigUint], group: u64, jobs: usize) -> (Vec<BigUint>, LayerTally) {
    // Big integers do not overflow, so the pass always gives its counts.
    layer_pass::<BigUint>(layer, next, after, group, jobs)
        .unwrap_or_else(|| (vec![BigUint::zero(); layer.states.len()], LayerTally::default()))
}

/// `pass` over `jobs` threads, each a contiguous part of the layer; the same result for any number.
fn layer_pass<T: Tally>(
    layer: &Layer,
    next: &[u64],
    after: &[T],
    group: u64,
    jobs: usize,
) -> Option<(Vec<T>, LayerTally)> {
    let chunk = layer.states.len().div_ceil(jobs.max(1)).max(1 << 14);
    let parts: Vec<(&[u64], &[u64])> = layer.states.chunks(chunk).zip(layer.successes.chunks(chunk)).collect();
    let passes = super::map_in_threads(parts, jobs, |(states, successes)| pass(states, successes, next, after, group));
    let mut completions = Vec::with_capacity(layer.states.len());
    let mut tally = LayerTally::default();
    for part in passes {
        let (counts, t) = part?;
        completions.extend(counts);
        tally.add(&t);
    }
    Some((completions, tally))
}

/// The completions of each of `states` (with their `successes`) from those of the next layer (`next`, `after`),
/// and their tally; None when a count overflows `T`.
fn pass<T: Tally>(
    states: &[u64],
    successes: &[u64],
    next: &[u64],
    after: &[T],
    group: u64,
) -> Option<(Vec<T>, LayerTally)> {
    let size = group.count_ones();
    let mut tally = LayerTally::default();
    let mut completions: Vec<T> = Vec::with_capacity(states.len());
    // The successors through one skill rise with the states (adding one bit keeps the order of the states without
    // it), so each skill's place in the next layer only moves forward, from where the first state would stand.
    let start = states.first().map_or(0, |first| next.partition_point(|s| s < first));
    let mut cursors = [start; 64];
    for (&state, &successes) in states.iter().zip(successes) {
        let mut sum = if state == group { T::one() } else { T::zero() };
        let mut bits = successes;
        while bits != 0 {
            let k = bits.trailing_zeros() as usize;
            bits &= bits - 1;
            let target = state | 1 << k;
            cursors[k] = gallop(next, cursors[k], target);
            if next.get(cursors[k]) == Some(&target) {
                let count = &after[cursors[k]];
                if !count.is_zero() {
                    tally.pairs_on_path += 1;
                    sum = sum.checked_sum(count)?;
                }
            }
        }
        tally.reachable += 1;
        tally.feasible += u64::from(successes.count_ones());
        tally.answered += u64::from(size - state.count_ones());
        if !sum.is_zero() {
            tally.on_path += 1;
        }
        completions.push(sum);
    }
    Some((completions, tally))
}

/// The first index at or after `from` whose state is at least `target` (all before `from` are less): steps that
/// double, then a binary search within the last one.
fn gallop(states: &[u64], from: usize, target: u64) -> usize {
    let (mut low, mut high, mut step) = (from, from, 1);
    while high < states.len() && states[high] < target {
        low = high + 1;
        high += step;
        step *= 2;
    }
    let high = high.min(states.len());
    low + states[low..high].partition_point(|&s| s < target)
}

/// The bounds of a group that was not walked: every subset reachable, every order complete.
pub(crate) fn bounds(size: u32) -> GroupFigures {
    let subsets = BigUint::one() << size;
    let pairs = BigUint::from(size) * (BigUint::one() << size.saturating_sub(1));
    GroupFigures {
        size,
        reachable: subsets.clone(),
        feasible: pairs.clone(),
        complete: factorial(size),
        on_path: subsets,
        pairs_on_path: pairs.clone(),
        answered: pairs,
        idle: Vec::new(),
    }
}

fn figures(group: &Group) -> GroupFigures {
    group.figures.clone().unwrap_or_else(|| bounds(group.parts.count()))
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

impl GroupFigures {
    /// The group's reachable states as a machine integer (a walked group has far fewer than 2^64).
    pub(crate) fn reachable_states(&self) -> Option<usize> {
        self.reachable.to_usize()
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

    /// The layers of a group given as (state, successes) pairs.
    fn layers(states: &[(u64, u64)]) -> Vec<Layer> {
        let deepest = states.iter().map(|(s, _)| s.count_ones()).max().unwrap_or(0);
        let mut layers = vec![Layer::default(); deepest as usize + 1];
        let mut sorted = states.to_vec();
        sorted.sort_unstable();
        for (s, ok) in sorted {
            let layer = &mut layers[s.count_ones() as usize];
            layer.states.push(s);
            layer.successes.push(ok);
        }
        layers
    }

    /// The group-local numbering of the parts `parts` (a group of at most 64).
    fn bits(parts: u128) -> GroupBits {
        GroupBits::of(AssemblyState(parts)).unwrap_or_else(|| panic!("{parts:#x}: too many parts"))
    }

    /// The group of `parts` with its reachable `states` and their successes, in the cell's numbering.
    fn group(parts: u128, states: &[(u128, u128)]) -> Group {
        let numbering = bits(parts);
        let local: Vec<(u64, u64)> = states
            .iter()
            .map(|&(s, ok)| (numbering.local(AssemblyState(s)), numbering.local(AssemblyState(ok))))
            .collect();
        let (figures, states) = count_layers(&layers(&local), &numbering, true, 2);
        Group { parts: AssemblyState(parts), states, figures: Some(figures) }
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
            evaluating_s: 0.0,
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
        assert_eq!(a.figures.as_ref().map(|f| f.idle.clone()), Some(vec![AssemblyState(0b11), AssemblyState(0b10)]));
        let map = KeyMap {
            parts: 2,
            locality: crate::locality::Locality::everything(2),
            groups: vec![a],
            keys: vec![BTreeMap::new(); 2],
            limited: vec![],
            widened: vec![],
            evaluating_s: 0.0,
        };
        let counts = map.counts();
        assert_eq!(counts.complete_sequences.exact, Some(BigUint::one()));
        assert_eq!(counts.dead_end_states.exact, Some(BigUint::one()));
        assert_eq!(counts.pairs_on_complete_paths.exact, Some(BigUint::from(2u32)));
    }

    #[test]
    fn gallop_finds_the_first_state_not_below_the_target() {
        let states: Vec<u64> = (0..100).map(|i| 3 * i).collect();
        for from in [0, 1, 7, 50, 99, 100] {
            for target in [0, 1, 3, 29, 30, 31, 150, 297, 298, 1000] {
                let expected = states.partition_point(|&s| s < target).max(from);
                assert_eq!(gallop(&states, from, target), expected, "from {from}, target {target}");
            }
        }
    }

    /// Machine integers of a tiny width, to see the switch to big integers without 2^35 states.
    impl Tally for u8 {
        fn checked_sum(&self, other: &u8) -> Option<u8> {
            self.checked_add(*other)
        }

        fn to_big(&self) -> BigUint {
            BigUint::from(*self)
        }
    }

    /// Six parts in any order: 720 orders, past a u8 in the layers nearest the empty state; the pass in the small
    /// type says so, the figures are exact in big integers from there on, and each state's completions are the
    /// orders of its missing parts.
    #[test]
    fn a_count_past_the_machine_integer_goes_on_in_big_integers() {
        let full = 0b11_1111u64;
        let states: Vec<(u64, u64)> = (0..=full).map(|s| (s, !s & full)).collect();
        let layers = layers(&states);
        // The layer of one part placed completes in 5! = 120 orders each, within a u8; the empty state's 720 not.
        let ones: Vec<u8> = vec![120; layers[1].states.len()];
        assert!(pass::<u8>(&layers[0].states, &layers[0].successes, &layers[1].states, &ones, full).is_none());
        let (figures, map) = count_with::<u8>(&layers, &bits(full.into()), true, 1);
        assert_eq!(figures, count_layers(&layers, &bits(full.into()), false, 2).0);
        assert_eq!(figures.complete, BigUint::from(720u32));
        assert_eq!(figures.reachable, BigUint::from(64u32));
        assert_eq!(figures.feasible, BigUint::from(6u32 * 32));
        let map = map.unwrap_or_default();
        for (state, s) in &map {
            let missing = 6 - state.count();
            assert_eq!(s.completions, factorial(missing), "{state:?}");
        }
    }

    /// Seventeen parts in any order: its middle layers are split between threads, and the figures do not depend
    /// on how.
    #[test]
    fn a_layer_split_between_threads_counts_the_same() {
        let full = (1u64 << 17) - 1;
        let states: Vec<(u64, u64)> = (0..=full).map(|s| (s, !s & full)).collect();
        let layers = layers(&states);
        assert!(layers.iter().any(|l| l.states.len() > 1 << 14), "a layer large enough to split");
        let (one, _) = count_layers(&layers, &bits(full.into()), false, 1);
        let (three, _) = count_layers(&layers, &bits(full.into()), false, 3);
        assert_eq!(one.complete, factorial(17));
        assert_eq!(one, three);
    }

    /// Eight parts in any order: 8! orders.
    #[test]
    fn eight_free_parts_have_eight_factorial_orders() {
        let full = 0b1111_1111u64;
        let states: Vec<(u64, u64)> = (0..=full).map(|s| (s, !s & full)).collect();
        let layers = layers(&states);
        let (figures, _) = count_layers(&layers, &bits(full.into()), false, 2);
        assert_eq!(figures.complete, factorial(8));
    }
}
