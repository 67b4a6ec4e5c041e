//! The two Q-tables of the paper.
//!
//! The PP table (phase 1, "physically possible") is keyed by the assembled bitmask and the skill; the ET table
//! (phase 2, "execution time") by the bitmask, the last skill and the skill. Both are sparse: a value is stored
//! only once it has been written, so a table's size follows the states learning has visited, and a missing entry
//! reads as the initial value 0 (the paper's initialisation: an untried skill looks possible and free).

use std::collections::BTreeMap;

use ipc_types::{AssemblyState, PartId};
use serde::{Deserialize, Serialize};

/// The state of phase 2: what is assembled, and which skill was performed last (None at the start of an episode,
/// when the robot comes from home).
// Aligned to 8 rather than the state's 16: the searches store millions of these (in their nodes and indexes), and at
// 24 bytes instead of 32 a node costs what it did when states were 64 bits plus one word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[repr(C, packed(8))]
pub struct EtState {
    pub state: AssemblyState,
    pub last: Option<PartId>,
}

impl EtState {
    pub const START: EtState = EtState { state: AssemblyState::EMPTY, last: None };

    /// The assembled parts, by value (the struct is packed: a comparison of its field would take a reference).
    pub fn assembled(self) -> AssemblyState {
        self.state
    }

    /// The state after performing `skill` here.
    #[must_use]
    pub fn after(self, skill: PartId) -> EtState {
        EtState { state: self.state.with(skill), last: Some(skill) }
    }
}

/// The skills of the parts not yet assembled in `state`, in id order: the paper's action set.
pub fn unassembled(state: AssemblyState, parts: usize) -> impl Iterator<Item = PartId> {
    (0..parts.min(ipc_types::ids::MAX_PARTS))
        .filter_map(|i| u8::try_from(i).ok())
        .map(PartId)
        .filter(move |&k| !state.contains(k))
}

/// Phase 1's table: `Q(state, skill)`, 0 for a skill that is possible and leads on to a complete assembly, `-w`
/// (or lower) for one that fails or leads only to failures.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PpTable {
    #[serde(with = "crate::entries")]
    values: BTreeMap<(AssemblyState, PartId), f64>,
}

impl PpTable {
    pub fn get(&self, state: AssemblyState, skill: PartId) -> f64 {
        self.values.get(&(state, skill)).copied().unwrap_or(0.0)
    }

    pub fn set(&mut self, state: AssemblyState, skill: PartId, value: f64) {
        self.values.insert((state, skill), value);
    }

    /// `max_a Q(state, a)` over the unassembled parts' skills; 0 in the full state (the episode is over).
    pub fn value(&self, state: AssemblyState, parts: usize) -> f64 {
        unassembled(state, parts).map(|k| self.get(state, k)).reduce(f64::max).unwrap_or(0.0)
    }

    /// Entries written so far.
    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    /// Every written entry, in key order.
    pub fn iter(&self) -> impl Iterator<Item = ((AssemblyState, PartId), f64)> + '_ {
        self.values.iter().map(|(k, v)| (*k, *v))
    }
}

/// Phase 2's table: `Q((state, last), skill)`, the discounted sum of the negative execution times to come.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct EtTable {
    #[serde(with = "crate::entries")]
    values: BTreeMap<(EtState, PartId), f64>,
}

impl EtTable {
    pub fn get(&self, state: EtState, skill: PartId) -> f64 {
        self.values.get(&(state, skill)).copied().unwrap_or(0.0)
    }

    pub fn set(&mut self, state: EtState, skill: PartId, value: f64) {
        self.values.insert((state, skill), value);
    }

    /// `max_a Q(state, a)` over `actions`; 0 when there is none (the full state).
    pub fn value(&self, state: EtState, actions: &[PartId]) -> f64 {
        actions.iter().map(|&k| self.get(state, k)).reduce(f64::max).unwrap_or(0.0)
    }

    pub fn len(&self) -> usize {
        self.values.len()
    }

    pub fn is_empty(&self) -> bool {
        self.values.is_empty()
    }

    pub fn iter(&self) -> impl Iterator<Item = ((EtState, PartId), f64)> + '_ {
        self.values.iter().map(|(k, v)| (*k, *v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: AssemblyState = AssemblyState(0b001);

    #[test]
    fn unwritten_entries_read_as_zero_and_take_no_room() {
        let mut pp = PpTable::default();
        assert_eq!(pp.get(S, PartId(1)), 0.0);
        assert!(pp.is_empty());
        pp.set(S, PartId(1), -1.0);
        assert_eq!(pp.len(), 1);
        // Part 2 is untried, so the state still looks completable.
        assert_eq!(pp.value(S, 3), 0.0);
        pp.set(S, PartId(2), -1.0);
        assert_eq!(pp.value(S, 3), -1.0);
        assert_eq!(pp.value(AssemblyState::full(3), 3), 0.0);
    }

    #[test]
    fn the_et_table_keys_on_the_last_skill_too() {
        let mut et = EtTable::default();
        let a = EtState { state: S, last: Some(PartId(0)) };
        let b = EtState { state: S, last: None };
        et.set(a, PartId(1), -3.0);
        assert_eq!(et.get(a, PartId(1)), -3.0);
        assert_eq!(et.get(b, PartId(1)), 0.0);
        assert_eq!(et.value(a, &[PartId(1), PartId(2)]), 0.0);
        assert_eq!(et.value(a, &[PartId(1)]), -3.0);
        assert_eq!(et.value(a, &[]), 0.0);
        assert_eq!(EtState::START.after(PartId(2)), EtState { state: AssemblyState(0b100), last: Some(PartId(2)) });
    }

    #[test]
    fn tables_round_trip_through_json_in_key_order() {
        let mut pp = PpTable::default();
        pp.set(AssemblyState(3), PartId(2), -1.0);
        pp.set(AssemblyState(1), PartId(1), 0.0);
        let json = serde_json::to_string(&pp).unwrap();
        assert_eq!(serde_json::from_str::<PpTable>(&json).unwrap(), pp);
        let keys: Vec<_> = pp.iter().map(|(k, _)| k).collect();
        assert_eq!(keys, vec![(AssemblyState(1), PartId(1)), (AssemblyState(3), PartId(2))]);
    }

    #[test]
    fn the_action_set_is_the_unassembled_parts() {
        let left: Vec<_> = unassembled(AssemblyState(0b1010), 5).collect();
        assert_eq!(left, vec![PartId(0), PartId(2), PartId(4)]);
    }
}
