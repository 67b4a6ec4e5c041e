//! What processes say about themselves: a simulator's announcement and the planner's status.

use super::fingerprints::CellFingerprint;
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;

/// What the planner is doing: `PlannerStatus.phase` carries its code, and a journal's episode boundary the code of
/// the phase whose episode ended (docs/wire.md, docs/data-folder.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PlannerPhase {
    Starting,
    /// Phase 1: the twin learns feasibility.
    Twin,
    /// Phase 2: the robot learns times, the twin beside it.
    Robot,
    Finished,
    /// Between two physical episodes, until an operator says the cell is ready (`reset_done`).
    WaitingForReset,
}

impl PlannerPhase {
    pub const ALL: [PlannerPhase; 5] = [
        PlannerPhase::Starting,
        PlannerPhase::Twin,
        PlannerPhase::Robot,
        PlannerPhase::Finished,
        PlannerPhase::WaitingForReset,
    ];

    pub const fn code(self) -> u8 {
        match self {
            PlannerPhase::Starting => 0,
            PlannerPhase::Twin => 1,
            PlannerPhase::Robot => 2,
            PlannerPhase::Finished => 3,
            PlannerPhase::WaitingForReset => 4,
        }
    }

    pub fn from_code(code: u8) -> Option<PlannerPhase> {
        PlannerPhase::ALL.into_iter().find(|p| p.code() == code)
    }

    /// The phase as `twinplan status` shows it.
    pub fn name(self) -> &'static str {
        match self {
            PlannerPhase::Starting => "starting",
            PlannerPhase::Twin => "phase 1",
            PlannerPhase::Robot => "phase 2",
            PlannerPhase::Finished => "finished",
            PlannerPhase::WaitingForReset => "waiting for reset-done",
        }
    }
}

/// A phase is stored as its code, one byte (a journal's episode boundary): a code no phase has is refused by name.
impl serde::Serialize for PlannerPhase {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        serializer.serialize_u8(self.code())
    }
}

impl<'de> serde::Deserialize<'de> for PlannerPhase {
    fn deserialize<D: serde::Deserializer<'de>>(deserializer: D) -> Result<PlannerPhase, D::Error> {
        let code = u8::deserialize(deserializer)?;
        PlannerPhase::from_code(code).ok_or_else(|| {
            serde::de::Error::invalid_value(
                serde::de::Unexpected::Unsigned(code.into()),
                &"a planner phase code, 0 to 4",
            )
        })
    }
}

/// The longest plan the status carries: one skill per part.
pub const MAX_PLAN: usize = crate::ids::MAX_PARTS;

/// A twin simulator says it serves `twinplan/<cell>/twin/<instance>/eval` for this cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("twinplan.SimAnnouncement.v1")]
#[repr(C)]
pub struct SimAnnouncement {
    pub cell_fingerprint: CellFingerprint,
    /// Wall-clock start, nanoseconds since the Unix epoch (for operators; nothing is ordered by it).
    pub started_unix_ns: u64,
    pub pid: u32,
    pub instance: u32,
}

/// The planner's view of the run, published with history 1 so a late subscriber sees the latest.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
#[type_name("twinplan.PlannerStatus.v1")]
#[repr(C)]
pub struct PlannerStatus {
    pub cell_fingerprint: CellFingerprint,
    /// Increases with every status the planner publishes.
    pub sequence: u64,
    pub twin_episodes: u64,
    pub physical_episodes: u64,
    /// Evaluations recorded in the journal.
    pub evaluations: u64,
    /// Expected time of the best plan, seconds; meaningful when `plan_len > 0`.
    pub plan_expected_time_s: f64,
    /// The best plan's skills in order; `plan_len` of them are meaningful.
    pub plan: [u8; MAX_PLAN],
    pub plan_len: u8,
    /// A [`PlannerPhase`] code.
    pub phase: u8,
    /// Simulators the planner heard from and considers alive.
    pub simulators_alive: u8,
    /// 1 once phase 1 has found a complete valid sequence.
    pub valid_sequence_known: u8,
    /// Skill pairs journalled `error`: the simulation could not run them (a panic inside the twin, a simulator that
    /// died twice on them); they count as infeasible.
    pub simulation_errors: u16,
    pub reserved: [u8; 2],
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_phase_has_its_own_code_and_no_other_code_is_a_phase() {
        let codes: std::collections::BTreeSet<u8> = PlannerPhase::ALL.iter().map(|p| p.code()).collect();
        assert_eq!(codes.len(), PlannerPhase::ALL.len());
        for phase in PlannerPhase::ALL {
            assert_eq!(PlannerPhase::from_code(phase.code()), Some(phase));
        }
        assert_eq!(PlannerPhase::from_code(5), None);
    }
}
