//! A group's own numbering of its parts: bit `i` of a group-local state is the group's `i`-th part in id order.
//!
//! A cell's states are 128-bit sets, but the walk and the counts hold millions of one group's states at once: in
//! the group's own numbering a group of up to 64 parts needs one `u64` a state, whatever its parts' ids, so the
//! layers stay at 16 bytes a state (the state and the mask of the skills that succeed there) and the bit tricks of
//! the walk stay single machine words. The cell's states are met only at the edges: the keys evaluated, the map of
//! states kept, the idle states listed.

use ipc_types::{AssemblyState, PartId};

/// The parts of one group and the way between its local states and the cell's.
#[derive(Debug, Clone)]
pub(super) struct GroupBits {
    /// Local bit `i` is `parts[i]`.
    parts: Vec<PartId>,
}

impl GroupBits {
    /// The most parts a group's local state holds.
    pub(super) const MAX_PARTS: usize = 64;

    /// The numbering of `group`'s parts; None for a group of more than [`GroupBits::MAX_PARTS`] parts.
    pub(super) fn of(group: AssemblyState) -> Option<GroupBits> {
        let parts: Vec<PartId> = group.parts().collect();
        (parts.len() <= GroupBits::MAX_PARTS).then_some(GroupBits { parts })
    }

    /// Every part of the group, locally.
    pub(super) fn full(&self) -> u64 {
        if self.parts.len() >= 64 { u64::MAX } else { (1u64 << self.parts.len()) - 1 }
    }

    /// The group's parts of `state`, locally (parts outside the group are dropped).
    pub(super) fn local(&self, state: AssemblyState) -> u64 {
        self.parts.iter().enumerate().filter(|(_, p)| state.contains(**p)).fold(0, |bits, (i, _)| bits | 1 << i)
    }

    /// The cell's state of a local one.
    pub(super) fn global(&self, local: u64) -> AssemblyState {
        let mut state = AssemblyState::EMPTY;
        let mut rest = local;
        while rest != 0 {
            state = state.with(self.parts[rest.trailing_zeros() as usize]);
            rest &= rest - 1;
        }
        state
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_group_of_parts_beyond_the_64th_walks_in_one_word() {
        let group = AssemblyState::EMPTY.with(PartId(3)).with(PartId(70)).with(PartId(127));
        let bits = GroupBits::of(group).unwrap_or_else(|| panic!("three parts fit"));
        assert_eq!(bits.full(), 0b111);
        let state = AssemblyState::EMPTY.with(PartId(70)).with(PartId(127)).with(PartId(5));
        assert_eq!(bits.local(state), 0b110, "part 5 is not of the group");
        assert_eq!(bits.global(0b110), AssemblyState::EMPTY.with(PartId(70)).with(PartId(127)));
        assert_eq!(bits.global(bits.full()), group);
        let wide = AssemblyState::full(65);
        assert!(GroupBits::of(wide).is_none());
        assert_eq!(GroupBits::of(AssemblyState::full(64)).map(|b| b.full()), Some(u64::MAX));
    }
}
