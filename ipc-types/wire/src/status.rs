//! What processes say about themselves: a simulator's announcement and the planner's status.

use super::eval::WireState;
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
pub const MAX_PLAN: usize = ipc_types::ids::MAX_PARTS;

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
// v3 added the supply of the assembly in progress (`supply_changed`, `supply_arrived`, `arrivals_s`), v4 widened
// every set of parts to 128 (`WireState`) and the plan and arrivals with them.
#[type_name("twinplan.PlannerStatus.v4")]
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
    /// The physical episode in progress or last run, counted from 1; 0 before phase 2.
    pub episode: u64,
    /// The product's assembled parts now (an `AssemblyState`'s bits): before the running skill while one runs.
    pub assembled: WireState,
    /// When the plan last changed, milliseconds since the Unix epoch; 0 while it never did.
    pub plan_changed_unix_ms: u64,
    /// With `waiting` = ack: the state the stopped skill ran in (an `AssemblyState`'s bits); else 0.
    pub stopped_assembled: WireState,
    /// Skills sent to the robot in this episode, the running one included.
    pub step: u16,
    /// The skill the robot runs now (its part id), `NO_SKILL` between skills.
    pub running_skill: u8,
    /// A [`Waiting`] code: what waits on an operator.
    pub waiting: u8,
    /// With `waiting` = ack: the skill the controller stopped (its part id, in the state `stopped_assembled`);
    /// else `NO_SKILL`.
    pub stopped_skill: u8,
    pub reserved_live: [u8; 3],
    /// Why the plan last changed, in words (text).
    pub plan_change_why: [u8; PLAN_CHANGE_WHY_LEN],
    /// The parts (bits by part id) whose arrival an operator changed for the assembly in progress
    /// (`twinplan supply late|arrived`).
    pub supply_changed: WireState,
    /// Of those, the parts an operator said arrived.
    pub supply_arrived: WireState,
    /// Each part's arrival in force for the assembly in progress, seconds after its start (the cell's
    /// `available_at` unless changed; 0: there from the start); `MAX_PLAN` entries, the cell's part count of them
    /// meaningful.
    pub arrivals_s: [f64; MAX_PLAN],
}

/// Bytes of `PlannerStatus.plan_change_why`.
pub const PLAN_CHANGE_WHY_LEN: usize = 96;

/// What the planner waits for from an operator (`PlannerStatus.waiting`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Waiting {
    Nothing,
    /// The product must come off the cell: `twinplan reset-done`.
    ResetDone,
    /// The controller stopped the arm: an operator inspects the cell and says `twinplan ack`.
    Acknowledge,
}

impl Waiting {
    pub const ALL: [Waiting; 3] = [Waiting::Nothing, Waiting::ResetDone, Waiting::Acknowledge];

    pub const fn code(self) -> u8 {
        match self {
            Waiting::Nothing => 0,
            Waiting::ResetDone => 1,
            Waiting::Acknowledge => 2,
        }
    }

    pub fn from_code(code: u8) -> Option<Waiting> {
        Waiting::ALL.into_iter().find(|w| w.code() == code)
    }

    /// The operator's command that ends the wait.
    pub fn command(self) -> Option<&'static str> {
        match self {
            Waiting::Nothing => None,
            Waiting::ResetDone => Some("twinplan reset-done"),
            Waiting::Acknowledge => Some("twinplan ack"),
        }
    }
}

impl PlannerStatus {
    /// A status with nothing known yet: no plan, no episode, nothing running.
    pub fn empty(cell_fingerprint: CellFingerprint) -> PlannerStatus {
        PlannerStatus {
            cell_fingerprint,
            sequence: 0,
            twin_episodes: 0,
            physical_episodes: 0,
            evaluations: 0,
            plan_expected_time_s: 0.0,
            plan: [u8::MAX; MAX_PLAN],
            plan_len: 0,
            phase: PlannerPhase::Starting.code(),
            simulators_alive: 0,
            valid_sequence_known: 0,
            simulation_errors: 0,
            reserved: [0; 2],
            episode: 0,
            assembled: [0; 2],
            plan_changed_unix_ms: 0,
            stopped_assembled: [0; 2],
            step: 0,
            running_skill: super::NO_SKILL,
            waiting: Waiting::Nothing.code(),
            stopped_skill: super::NO_SKILL,
            reserved_live: [0; 3],
            plan_change_why: [0; PLAN_CHANGE_WHY_LEN],
            supply_changed: [0; 2],
            supply_arrived: [0; 2],
            arrivals_s: [0.0; MAX_PLAN],
        }
    }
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

    #[test]
    fn every_wait_has_its_own_code_and_only_a_real_wait_names_a_command() {
        for wait in Waiting::ALL {
            assert_eq!(Waiting::from_code(wait.code()), Some(wait));
            assert_eq!(wait.command().is_some(), wait != Waiting::Nothing);
        }
        assert_eq!(Waiting::from_code(3), None);
    }
}
