//! Operator flags: "this skill, in this state, fails on the real robot".
//!
//! A skill that passed in simulation can still fail physically (the reality gap of the paper's section 4.4). The
//! operator flags it; from then on it is out of the allowed set, and its PP value is `-w`, which the learning state
//! propagates upstream (`LearningState::flag_fail`): a state whose every completion ran through the flagged skill
//! becomes a dead end, and the skills leading into it lose their 0. The flag stays until an operator clears it.

use std::collections::BTreeSet;

use ipc_types::{AssemblyState, PartId};
use serde::{Deserialize, Serialize};

use crate::stamp::Stamp;

/// The skills an operator has flagged as failing, by state.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct OperatorFlags {
    flagged: BTreeSet<(AssemblyState, PartId)>,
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
    /// Flags `skill` in `state`; false if it already was.
    pub fn fail(&mut self, state: AssemblyState, skill: PartId) -> bool {
        let changed = self.flagged.insert((state, skill));
        if changed {
            self.stamp = Stamp::fresh();
        }
        changed
    }

    /// Clears the flag; false if there was none.
    pub fn clear(&mut self, state: AssemblyState, skill: PartId) -> bool {
        let changed = self.flagged.remove(&(state, skill));
        if changed {
            self.stamp = Stamp::fresh();
        }
        changed
    }

    /// The version of the flags: new after every change.
    pub fn stamp(&self) -> Stamp {
        self.stamp
    }

    pub fn is_flagged(&self, state: AssemblyState, skill: PartId) -> bool {
        self.flagged.contains(&(state, skill))
    }

    /// Every flag, in (state, skill) order.
    pub fn iter(&self) -> impl Iterator<Item = (AssemblyState, PartId)> + '_ {
        self.flagged.iter().copied()
    }

    pub fn len(&self) -> usize {
        self.flagged.len()
    }

    pub fn is_empty(&self) -> bool {
        self.flagged.is_empty()
    }
}

/// A change of an operator flag, for the agent to apply before its next choice.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FlagChange {
    pub state: AssemblyState,
    pub skill: PartId,
    pub set: bool,
}

impl FlagChange {
    /// Applies the change to the learning (set: out of the allowed set, its PP value propagated upstream).
    pub fn apply(&self, ls: &mut crate::learning::LearningState) {
        if self.set {
            ls.flag_fail(self.state, self.skill);
        } else {
            ls.flag_clear(self.state, self.skill);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flag_stays_until_cleared() {
        let mut flags = OperatorFlags::default();
        assert!(flags.fail(AssemblyState(1), PartId(2)));
        assert!(!flags.fail(AssemblyState(1), PartId(2)));
        assert!(flags.is_flagged(AssemblyState(1), PartId(2)));
        assert!(!flags.is_flagged(AssemblyState(0), PartId(2)));
        assert!(flags.clear(AssemblyState(1), PartId(2)));
        assert!(!flags.clear(AssemblyState(1), PartId(2)));
        assert!(flags.is_empty());
    }
}
