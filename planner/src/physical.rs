//! The physical twin as the planner sees it: something that executes one skill and says how long it took.
//!
//! The planner decides which skill to send; a [`PhysicalTwin`] executes it. In the running system that is the
//! robot bridge, over iceoryx2 (crate `planner-daemon`); in experiments it is the simulated robot of
//! `planner-experiment`, timed by the controller simulator's model over a world whose physics is the twin's
//! recorded results.

use ipc_types::{AssemblyState, ExecOutcome, Outcome, PartId};

pub use crate::flags::FlagChange;
use crate::learning::LearningState;
pub use crate::supply::SupplyChange;

/// How one skill ended on the robot.
#[derive(Debug, Clone, PartialEq)]
pub enum Execution {
    /// Done, in this many seconds on the controller's clock (the transit into the skill included).
    Completed { duration_s: f64 },
    /// The skill (or the move into it) failed: a mis-assembled product, or a protective stop.
    Failed { outcome: Outcome, message: String },
    /// The bridge or the controller was lost mid-skill: the skill teaches nothing.
    Interrupted { why: String },
}

impl Execution {
    /// What a robot's outcome means to the learning. A protective stop or a program the controller aborted is
    /// the skill failing on the real robot (the reality gap: it is flagged); anything that says nothing about the
    /// skill (an emergency stop, a lost connection, a timeout, a refusal) interrupts the episode and teaches
    /// nothing.
    pub fn from_outcome(outcome: ExecOutcome, duration_s: f64, detail: &str) -> Execution {
        match outcome {
            ExecOutcome::Completed => Execution::Completed { duration_s },
            // A stop means the arm met something the twin did not (the reality gap); an aborted program, that the
            // skill cannot run as taught on this robot. Either way the skill failed there.
            ExecOutcome::ProtectiveStop => {
                Execution::Failed { outcome: Outcome::Collision, message: format!("{outcome} on the robot: {detail}") }
            }
            ExecOutcome::RuntimeException => {
                Execution::Failed { outcome: Outcome::Error, message: format!("{outcome} on the robot: {detail}") }
            }
            ExecOutcome::EmergencyStop
            | ExecOutcome::ConnectionLost
            | ExecOutcome::Timeout
            | ExecOutcome::Rejected
            | ExecOutcome::Interrupted => Execution::Interrupted { why: format!("{outcome}: {detail}") },
        }
    }
}

/// Executes skills on a robot.
///
/// How a skill ended on the robot is an [`Execution`], an interruption included (the bridge lost the controller:
/// the skill teaches nothing, the episode ends). A robot that cannot go on at all (the planner is asked to stop,
/// the bridge refuses it, the journal failed) says why as its [`PhysicalTwin::Stop`], the same type as the twin's
/// it runs beside, and the learning hands it up to its caller.
pub trait PhysicalTwin {
    /// Why this robot stopped.
    type Stop;

    /// Executes `skill` in `state`, the robot standing where `last` ended (None: home). `known` is what the
    /// learner knows as it sends the skill: a robot with operators answers them from it (the flags in force, the
    /// twin's answers a flag's set is read from) rather than keeping a copy of its own.
    fn execute(
        &mut self,
        known: &LearningState,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, Self::Stop>;

    /// Flags the cell's operators set or cleared since the last call: the agent applies them before each choice.
    /// A robot without operators (experiments) has none.
    fn operator_flags(&mut self, known: &LearningState) -> Result<Vec<FlagChange>, Self::Stop> {
        let _ = known;
        Ok(Vec::new())
    }

    /// What the cell's operators said of the supply since the last call (a part late, a part arrived), the
    /// assembly `elapsed_s` seconds in on the learning's clock: the agent applies them before each choice, right
    /// after the flags, and plans the rest of the assembly with them. A robot without operators has none.
    fn supply_changes(&mut self, elapsed_s: f64) -> Result<Vec<SupplyChange>, Self::Stop> {
        let _ = elapsed_s;
        Ok(Vec::new())
    }
}
