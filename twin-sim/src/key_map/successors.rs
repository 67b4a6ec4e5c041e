//! The next layer of a walk: every state one succeeding skill away from a state of this layer, ascending and
//! distinct.
//!
//! The successors through one skill are in ascending order already (adding one bit keeps the order of the states
//! without it), so the next layer is the union of one sorted run a skill. The runs are written once into a scratch
//! buffer sized by counting them first, and merged two by two between that buffer and a second one, each pair's
//! result where its inputs were: a layer of tens of millions of states costs two buffers reused from layer to
//! layer, not a fresh vector for every run and every round of merging (whose page faults and copies cost the walk of
//! a 48-part capped row more time than its look-ups did).

use super::map_in_threads;

/// The walk's two scratch buffers, kept from one layer to the next.
#[derive(Debug, Default)]
pub(super) struct Successors {
    buffers: [Vec<u64>; 2],
}

/// One run in a scratch buffer: where it starts and how many states it holds. The space up to the next run's start
/// is the run's own: a merge writes its result at the start of its first input's space.
#[derive(Debug, Clone, Copy)]
struct Run {
    start: usize,
    len: usize,
}

impl Successors {
    /// The ascending, distinct states `state | 1 << k` for every `k` set in `successes[i]` of `layer[i]`;
    /// `layer` ascending. The pairs of each round of merging are shared over `jobs` threads.
    pub(super) fn next_layer(&mut self, layer: &[u64], successes: &[u64], jobs: usize) -> Vec<u64> {
        let mut per_skill = [0usize; 64];
        for &succeeding in successes {
            let mut bits = succeeding;
            while bits != 0 {
                per_skill[bits.trailing_zeros() as usize] += 1;
                bits &= bits - 1;
            }
        }
        let total: usize = per_skill.iter().sum();
        let mut runs = Vec::new();
        let mut cursor = [0usize; 64];
        let mut start = 0;
        for (k, &len) in per_skill.iter().enumerate() {
            cursor[k] = start;
            if len > 0 {
                runs.push(Run { start, len });
            }
            start += len;
        }
        let [from, to] = &mut self.buffers;
        fit(from, total);
        fit(to, total);
        for (&state, &succeeding) in layer.iter().zip(successes) {
            let mut bits = succeeding;
            while bits != 0 {
                let k = bits.trailing_zeros() as usize;
                bits &= bits - 1;
                from[cursor[k]] = state | 1 << k;
                cursor[k] += 1;
            }
        }
        let (mut from, mut to) = (from, to);
        while runs.len() > 1 {
            runs = merge_round(from, to, &runs, jobs);
            std::mem::swap(&mut from, &mut to);
        }
        runs.first().map_or_else(Vec::new, |run| from[run.start..run.start + run.len].to_vec())
    }
}

/// Makes `buffer` hold `len` states without shrinking below what a larger layer needed, unless it is far larger
/// than needed now (after the widest layer, the space goes back).
fn fit(buffer: &mut Vec<u64>, len: usize) {
    if buffer.len() > 4 * len.max(1 << 16) {
        buffer.truncate(len);
        buffer.shrink_to_fit();
    }
    if buffer.len() < len {
        buffer.resize(len, 0);
    }
}

/// One round: runs `2i` and `2i + 1` of `from` merged into `to` at run `2i`'s start, a last odd run copied as it
/// is; the new runs.
fn merge_round(from: &[u64], to: &mut [u64], runs: &[Run], jobs: usize) -> Vec<Run> {
    // The space of a pair runs from its first run's start to its second's end; pairs are disjoint, so `to` splits
    // into one mutable part per pair.
    let mut work: Vec<(&[u64], &[u64], &mut [u64])> = Vec::with_capacity(runs.len().div_ceil(2));
    let mut starts = Vec::with_capacity(work.capacity());
    let mut rest = to;
    let mut offset = 0;
    for pair in runs.chunks(2) {
        let first = pair[0];
        let end = pair.last().map_or(first.start + first.len, |last| last.start + last.len);
        let (_, tail) = rest.split_at_mut(first.start - offset);
        let (space, tail) = tail.split_at_mut(end - first.start);
        rest = tail;
        offset = end;
        let a = &from[first.start..first.start + first.len];
        let b = pair.get(1).map_or(&[][..], |second| &from[second.start..second.start + second.len]);
        work.push((a, b, space));
        starts.push(first.start);
    }
    let lengths = map_in_threads(work, jobs, |(a, b, out)| merge_into(a, b, out));
    starts.into_iter().zip(lengths).map(|(start, len)| Run { start, len }).collect()
}

/// The ascending, distinct union of `a` and `b` (each ascending and distinct) written to the start of `out`; its
/// length. `out` holds at least `a.len() + b.len()` states.
fn merge_into(a: &[u64], b: &[u64], out: &mut [u64]) -> usize {
    let (mut i, mut j, mut n) = (0, 0, 0);
    while i < a.len() && j < b.len() {
        let (x, y) = (a[i], b[j]);
        out[n] = x.min(y);
        n += 1;
        i += usize::from(x <= y);
        j += usize::from(y <= x);
    }
    let (rest_a, rest_b) = (&a[i..], &b[j..]);
    out[n..n + rest_a.len()].copy_from_slice(rest_a);
    n += rest_a.len();
    out[n..n + rest_b.len()].copy_from_slice(rest_b);
    n + rest_b.len()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;
    use std::collections::BTreeSet;

    fn expected(layer: &[u64], successes: &[u64]) -> Vec<u64> {
        let mut next = BTreeSet::new();
        for (&state, &succeeding) in layer.iter().zip(successes) {
            for k in (0..64).filter(|k| succeeding & 1 << k != 0) {
                next.insert(state | 1 << k);
            }
        }
        next.into_iter().collect()
    }

    proptest! {
        #[test]
        fn the_next_layer_is_every_successor_once_in_order(
            states in proptest::collection::btree_set(0u64..1 << 12, 0..200),
            masks in proptest::collection::vec(any::<u64>(), 200),
            jobs in 1usize..4,
        ) {
            let layer: Vec<u64> = states.into_iter().collect();
            // Only skills not yet in a state can succeed there, within 16 parts.
            let successes: Vec<u64> = layer.iter().zip(&masks).map(|(s, m)| m & 0xffff & !s).collect();
            let mut successors = Successors::default();
            let next = successors.next_layer(&layer, &successes, jobs);
            prop_assert_eq!(&next, &expected(&layer, &successes));
            // The scratch buffers are reused: a second, smaller layer is right too.
            let half = layer.len() / 2;
            let again = successors.next_layer(&layer[..half], &successes[..half], jobs);
            prop_assert_eq!(again, expected(&layer[..half], &successes[..half]));
        }
    }

    #[test]
    fn a_layer_without_successes_has_no_next_layer() {
        let mut successors = Successors::default();
        assert!(successors.next_layer(&[0b1, 0b10], &[0, 0], 2).is_empty());
        assert_eq!(successors.next_layer(&[0], &[0b101], 2), vec![0b1, 0b100]);
    }
}
