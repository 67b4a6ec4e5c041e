//! What happened when the robot ran a skill: the outcome codes of an execution on the physical cell.
//!
//! The twin's [`crate::Outcome`] says whether a skill is physically possible; an execution outcome says whether the
//! robot actually ran it to its end and, if not, why it stopped. Only `completed` carries a measured time: every
//! other outcome teaches the planner nothing about durations. The codes cross shared memory and land in the bridge's
//! outbox and the planner's journal: never renumber.

use serde::{Deserialize, Serialize};

use crate::ids::{AssemblyState, PartId};

/// How one skill's run on a controller ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ExecOutcome {
    /// Ran from its start to its end; the measured duration is valid.
    Completed,
    /// The controller stopped the arm (a collision or a force limit); the bridge stays faulted until an operator
    /// acknowledges the stop.
    ProtectiveStop,
    /// Someone pressed an emergency stop; the arm is powered off until an operator recovers it.
    EmergencyStop,
    /// The controller refused or aborted the program (a runtime exception at a line of it).
    RuntimeException,
    /// The bridge lost the controller while the skill ran; whether the arm finished is unknown.
    ConnectionLost,
    /// The program did not end within its deadline on the controller clock (or its wall-clock guard); it was stopped.
    Timeout,
    /// The controller would not start the program (local control, not powered, a stop not yet cleared).
    Rejected,
    /// The program ended before its last motion without an error: stopped from the pendant or the Dashboard, or
    /// replaced by another program.
    Interrupted,
}

impl ExecOutcome {
    pub const ALL: [ExecOutcome; 8] = [
        ExecOutcome::Completed,
        ExecOutcome::ProtectiveStop,
        ExecOutcome::EmergencyStop,
        ExecOutcome::RuntimeException,
        ExecOutcome::ConnectionLost,
        ExecOutcome::Timeout,
        ExecOutcome::Rejected,
        ExecOutcome::Interrupted,
    ];

    /// The wire code (`docs/wire.md`).
    pub fn code(self) -> u8 {
        match self {
            ExecOutcome::Completed => 0,
            ExecOutcome::ProtectiveStop => 1,
            ExecOutcome::EmergencyStop => 2,
            ExecOutcome::RuntimeException => 3,
            ExecOutcome::ConnectionLost => 4,
            ExecOutcome::Timeout => 5,
            ExecOutcome::Rejected => 6,
            ExecOutcome::Interrupted => 7,
        }
    }

    /// The outcome of a wire code; `None` for a code nobody defined.
    pub fn from_code(code: u8) -> Option<ExecOutcome> {
        ExecOutcome::ALL.into_iter().find(|o| o.code() == code)
    }

    pub fn name(self) -> &'static str {
        match self {
            ExecOutcome::Completed => "completed",
            ExecOutcome::ProtectiveStop => "protective_stop",
            ExecOutcome::EmergencyStop => "emergency_stop",
            ExecOutcome::RuntimeException => "runtime_exception",
            ExecOutcome::ConnectionLost => "connection_lost",
            ExecOutcome::Timeout => "timeout",
            ExecOutcome::Rejected => "rejected",
            ExecOutcome::Interrupted => "interrupted",
        }
    }

    pub fn is_completed(self) -> bool {
        self == ExecOutcome::Completed
    }
}

impl std::fmt::Display for ExecOutcome {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// One run on the controller as the bridge reports it: what it keeps in its outbox until the planner acknowledges
/// it, and what the planner journals before it learns from it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ExecutionRecord {
    /// The request that ran it: the key of the outbox and of the acknowledgement.
    pub request_id: u64,
    /// The physical episode it belongs to, as the caller numbered it.
    pub episode: u64,
    /// The state before the run.
    pub assembled: AssemblyState,
    /// The skill run; `None` for a home move.
    pub skill: Option<PartId>,
    /// The skill before it in the episode; `None` when the tool started from home.
    pub previous: Option<PartId>,
    pub outcome: ExecOutcome,
    /// Controller clock (RTDE timestamp, seconds) at the program's start edge; 0 when it never started.
    pub start_s: f64,
    /// Controller clock at the program's stop edge; 0 when it is unknown.
    pub end_s: f64,
    /// The measured duration, seconds; a time worth learning from only when the outcome is `completed`.
    pub duration_s: f64,
    /// The tool's pose at the end: x, y, z in metres, then the rotation vector in radians, in the cell's world frame.
    pub final_pose: [f64; 6],
}

impl ExecutionRecord {
    pub fn is_home(&self) -> bool {
        self.skill.is_none()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_round_trip_and_unknown_codes_are_refused() {
        for o in ExecOutcome::ALL {
            assert_eq!(ExecOutcome::from_code(o.code()), Some(o));
        }
        assert_eq!(ExecOutcome::from_code(8), None);
        assert_eq!(ExecOutcome::from_code(255), None);
    }
}
