//! Operator flags: "this skill, in this state, fails on the real robot".
//!
//! A skill that passed in simulation can still fail physically (the reality gap of the paper's section 4.4). The
//! operator flags it; from then on it is out of the allowed set, and its PP value is `-w`, which the learning state
//! propagates upstream (`LearningState::flag_fail`): a state whose every completion ran through the flagged skill
//! becomes a dead end, and the skills leading into it lose their 0. The flag stays until an operator clears it.

use std::collections::BTreeMap;

use ipc_types::{AssemblyState, PartId};
use serde::{Deserialize, Serialize};

use crate::caches::EvaluationCache;
use crate::stamp::Stamp;

/// The skills an operator has flagged as failing. A flag covers every state with the key it was set in: the
/// named state masked by the skill's interaction set, as the twin answered it there (docs/commands.md, `flag fail`); with
/// `--exact-state`, or where the twin never answered, the set is every part and the flag covers its state alone.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct OperatorFlags {
    /// (skill, interaction set, key) → the state the operator named.
    #[serde(with = "crate::entries")]
    flagged: BTreeMap<(PartId, AssemblyState, AssemblyState), AssemblyState>,
    #[serde(skip)]
    stamp: Stamp,
}

impl PartialEq for OperatorFlags {
    fn eq(&self, other: &OperatorFlags) -> bool {
        self.flagged == other.flagged
    }
}

impl Eq for OperatorFlags {}

impl OperatorFlags {
    /// Flags `skill` in every state that agrees with `state` on `set`; false if `state` was covered already.
    pub fn fail(&mut self, state: AssemblyState, skill: PartId, set: AssemblyState) -> bool {
        if self.is_flagged(state, skill) {
            return false;
        }
        self.flagged.insert((skill, set, state.masked(set)), state);
        self.stamp = Stamp::fresh();
        true
    }

    /// Applies an operator's change, setting a flag over the set [`covered_set`] reads; false if it changed nothing.
    pub fn apply(&mut self, change: &FlagChange, evaluations: &EvaluationCache, fingerprint: u64) -> bool {
        if change.set {
            let set = covered_set(evaluations, fingerprint, change.state, change.skill, change.exact_state);
            self.fail(change.state, change.skill, set)
        } else {
            self.clear(change.state, change.skill)
        }
    }

    /// Clears every flag of `skill` that covers `state`; false if there was none.
    pub fn clear(&mut self, state: AssemblyState, skill: PartId) -> bool {
        let before = self.flagged.len();
        self.flagged.retain(|&(k, set, key), _| k != skill || state.masked(set) != key);
        let changed = self.flagged.len() != before;
        if changed {
            self.stamp = Stamp::fresh();
        }
        changed
    }

    /// The version of the flags: new after every change.
    pub fn stamp(&self) -> Stamp {
        self.stamp
    }

    /// Whether a flag covers `skill` in `state`.
    pub fn is_flagged(&self, state: AssemblyState, skill: PartId) -> bool {
        self.flagged
            .range(
                (skill, AssemblyState(0), AssemblyState(0))
                    ..=(skill, AssemblyState::EVERY_PART, AssemblyState::EVERY_PART),
            )
            .any(|(&(_, set, key), _)| state.masked(set) == key)
    }

    /// Every flag as (the state the operator named, skill), in (skill, set, key) order.
    pub fn iter(&self) -> impl Iterator<Item = (AssemblyState, PartId)> + '_ {
        self.flagged.iter().map(|(&(skill, _, _), &state)| (state, skill))
    }

    /// Every flag with the interaction set it covers: (named state, skill, set).
    pub fn scopes(&self) -> impl Iterator<Item = (AssemblyState, PartId, AssemblyState)> + '_ {
        self.flagged.iter().map(|(&(skill, set, _), &state)| (state, skill, set))
    }

    pub fn len(&self) -> usize {
        self.flagged.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flagged.is_empty()
    }
}

/// The interaction set a flag on `skill` set in `state` covers: the set of the twin's answer for the pair (every
/// state with its key), or every part (the state alone) with `exact_state` or where the twin never answered. The
/// one place this rule is written: the learning and the operators' desk both read it here.
pub fn covered_set(
    evaluations: &EvaluationCache,
    fingerprint: u64,
    state: AssemblyState,
    skill: PartId,
    exact_state: bool,
) -> AssemblyState {
    match evaluations.skill(fingerprint, state, skill) {
        Some(known) if !exact_state => known.interaction_set,
        _ => AssemblyState::EVERY_PART,
    }
}

/// A change of an operator flag, for the agent to apply before its next choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlagChange {
    pub state: AssemblyState,
    pub skill: PartId,
    pub set: bool,
    /// The flag covers `state` alone, not every state with its key (`flag fail --exact-state`).
    pub exact_state: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_stays_until_cleared() {
        let mut flags = OperatorFlags::default();
        let every = AssemblyState::EVERY_PART;
        assert!(flags.fail(AssemblyState(1), PartId(2), every));
        assert!(!flags.fail(AssemblyState(1), PartId(2), every));
        assert!(flags.is_flagged(AssemblyState(1), PartId(2)));
        assert!(!flags.is_flagged(AssemblyState(0), PartId(2)));
        assert!(flags.clear(AssemblyState(1), PartId(2)));
        assert!(!flags.clear(AssemblyState(1), PartId(2)));
        assert!(flags.is_empty());
    }

    #[test]
    fn a_flag_covers_every_state_with_its_key() {
        let mut flags = OperatorFlags::default();
        // Skill 2's set is parts 0 and 1: part 3's presence changes nothing.
        let set = AssemblyState(0b0011);
        assert!(flags.fail(AssemblyState(0b1001), PartId(2), set));
        assert!(flags.is_flagged(AssemblyState(0b0001), PartId(2)));
        assert!(!flags.fail(AssemblyState(0b0001), PartId(2), set));
        assert!(!flags.is_flagged(AssemblyState(0b0011), PartId(2)));
        assert!(!flags.is_flagged(AssemblyState(0b0001), PartId(4)));
        assert_eq!(flags.iter().collect::<Vec<_>>(), vec![(AssemblyState(0b1001), PartId(2))]);
        // Clearing from another state of the key clears it.
        assert!(flags.clear(AssemblyState(0b0001), PartId(2)));
        assert!(flags.is_empty());
    }
}
