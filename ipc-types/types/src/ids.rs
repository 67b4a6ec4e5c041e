//! Part identities and assembly states.
//!
//! A part's id is its 0-based position in the cell file's `[[parts]]` list, so ids are stable for a given file and
//! small enough for a bitmask: an assembly state is the set of assembled parts, bit `i` for part `i`, in one
//! `u128` (the wire carries it as two `u64` words, low word first: see `docs/wire.md`).

use serde::{Deserialize, Serialize};

/// The most parts a cell may have: a state is one `u128`.
pub const MAX_PARTS: usize = 128;

/// A part, and the one skill that handles it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct PartId(pub u8);

impl PartId {
    pub fn index(self) -> usize {
        usize::from(self.0)
    }
}

/// The set of assembled parts.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default, Serialize, Deserialize)]
pub struct AssemblyState(pub u128);

impl AssemblyState {
    pub const EMPTY: AssemblyState = AssemblyState(0);
    /// Every part there can be: as an interaction set, "the outcome may depend on any part" (the exact state).
    pub const EVERY_PART: AssemblyState = AssemblyState(u128::MAX);

    /// Every one of `part_count` parts assembled.
    pub fn full(part_count: usize) -> AssemblyState {
        if part_count >= MAX_PARTS { AssemblyState(u128::MAX) } else { AssemblyState((1u128 << part_count) - 1) }
    }

    pub fn contains(self, part: PartId) -> bool {
        part.index() < MAX_PARTS && self.0 & (1u128 << part.0) != 0
    }

    #[must_use]
    pub fn with(self, part: PartId) -> AssemblyState {
        AssemblyState(self.0 | (1u128 << part.0))
    }

    #[must_use]
    pub fn without(self, part: PartId) -> AssemblyState {
        AssemblyState(self.0 & !(1u128 << part.0))
    }

    /// The parts of `self` that are also in `set`: a state masked by an interaction set is the key an outcome
    /// depends on.
    #[must_use]
    pub fn masked(self, set: AssemblyState) -> AssemblyState {
        AssemblyState(self.0 & set.0)
    }

    pub fn count(self) -> u32 {
        self.0.count_ones()
    }

    /// The assembled parts in id order.
    pub fn parts(self) -> impl Iterator<Item = PartId> {
        let mut rest = self.0;
        std::iter::from_fn(move || {
            if rest == 0 {
                return None;
            }
            let part = rest.trailing_zeros() as u8;
            rest &= rest - 1;
            Some(PartId(part))
        })
    }

    /// The state as the wire and the fingerprints carry it: two words, the low one (parts 0 to 63) first.
    pub fn words(self) -> [u64; 2] {
        [self.0 as u64, (self.0 >> 64) as u64]
    }

    pub fn from_words(words: [u64; 2]) -> AssemblyState {
        AssemblyState(u128::from(words[0]) | u128::from(words[1]) << 64)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn full_state_has_one_bit_per_part() {
        assert_eq!(AssemblyState::full(9).0, 0b1_1111_1111);
        assert_eq!(AssemblyState::full(64).0, u128::from(u64::MAX));
        assert_eq!(AssemblyState::full(128).0, u128::MAX);
        assert_eq!(AssemblyState::full(0), AssemblyState::EMPTY);
    }

    #[test]
    fn parts_are_listed_in_id_order() {
        let state = AssemblyState::EMPTY.with(PartId(5)).with(PartId(1));
        assert_eq!(state.parts().collect::<Vec<_>>(), vec![PartId(1), PartId(5)]);
        assert!(state.contains(PartId(5)) && !state.contains(PartId(2)));
        assert_eq!(state.count(), 2);
        let wide = state.with(PartId(127)).with(PartId(64));
        assert_eq!(wide.parts().collect::<Vec<_>>(), vec![PartId(1), PartId(5), PartId(64), PartId(127)]);
        assert_eq!(wide.words(), [0b10_0010, 1 | 1 << 63]);
        assert_eq!(AssemblyState::from_words(wide.words()), wide);
    }
}
