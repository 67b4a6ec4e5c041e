//! What happened when the robot ran a skill: the outcome codes of an execution on the physical cell.
//!
//! The twin's [`crate::Outcome`] says whether a skill is physically possible; an execution outcome says whether the
//! robot actually ran it to its end and, if not, why it stopped. Only `completed` carries a measured time: every
//! other outcome teaches the planner nothing about durations. The codes cross shared memory and land in the bridge's
//! outbox and the planner's journal: never renumber.

use crate::coded_enum;
use serde::{Deserialize, Serialize};

use crate::ids::{AssemblyState, PartId};

coded_enum! {
    /// How one skill's run on a controller ended.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum ExecOutcome: u8 {
        /// Ran from its start to its end; the measured duration is valid.
        Completed = 0 as "completed",
        /// The controller stopped the arm (a collision or a force limit); the bridge stays faulted until an operator
        /// acknowledges the stop.
        ProtectiveStop = 1 as "protective_stop",
        /// Someone pressed an emergency stop; the arm is powered off until an operator recovers it.
        EmergencyStop = 2 as "emergency_stop",
        /// The controller refused or aborted the program (a runtime exception at a line of it).
        RuntimeException = 3 as "runtime_exception",
        /// The bridge lost the controller while the skill ran; whether the arm finished is unknown.
        ConnectionLost = 4 as "connection_lost",
        /// The program did not end within its deadline on the controller clock (or its wall-clock guard); it was stopped.
        Timeout = 5 as "timeout",
        /// The controller would not start the program (local control, not powered, a stop not yet cleared).
        Rejected = 6 as "rejected",
        /// The program ended before its last motion without an error: stopped from the pendant or the Dashboard, or
        /// replaced by another program.
        Interrupted = 7 as "interrupted",
    }
}

impl ExecOutcome {
    pub fn is_completed(self) -> bool {
        self == ExecOutcome::Completed
    }
}

/// How finely a duration on the controller's clock is measured: one microsecond, far below any skill's noise.
pub const CLOCK_RESOLUTION_S: f64 = 1e-6;

/// `seconds` to the nearest [`CLOCK_RESOLUTION_S`].
pub fn to_clock_resolution(seconds: f64) -> f64 {
    (seconds / CLOCK_RESOLUTION_S).round() * CLOCK_RESOLUTION_S
}

/// The duration between two readings of the controller's clock, to its resolution. The difference of two floating
/// point readings carries their rounding, which depends on how long the controller has been up; to the microsecond,
/// the same motion measures the same whenever it ran, so a run learns the same from the same robot.
pub fn measured_duration_s(start_s: f64, end_s: f64) -> f64 {
    to_clock_resolution(end_s - start_s)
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

    #[test]
    fn a_duration_measures_the_same_whenever_the_clock_started() {
        let duration = to_clock_resolution(8.419_660_375_998_319);
        // The same motion, started after the controller had been up for a second, half an hour and a day.
        for start in [1.0, 2_104.523_672_6, 86_400.123_457] {
            assert_eq!(measured_duration_s(start, start + duration).to_bits(), duration.to_bits(), "{start}");
        }
        // Without the resolution, the readings' rounding shows.
        assert_ne!((2_104.523_672_6 + duration) - 2_104.523_672_6, duration);
    }
}
