//! The physical twin as the planner sees it: something that executes one skill and says how long it took.
//!
//! The planner decides which skill to send; a [`PhysicalTwin`] executes it. In the running system that is the
//! robot bridge (the daemon module, later); in experiments it is [`SimulatedRobot`], served in-process by the
//! timing model of docs/controller.md (`robot_bridge::timing`) over a world whose physics is the twin's recorded results.

use ipc_types::{AssemblyState, ExecOutcome, Outcome, PartId};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use robot_bridge::TimingModel;

use crate::caches::EvaluationCache;
pub use crate::flags::FlagChange;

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
pub trait PhysicalTwin {
    /// Executes `skill` in `state`, the robot standing where `last` ended (None: home).
    fn execute(&mut self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Execution;

    /// Flags the cell's operators set or cleared since the last call: the agent applies them before each choice.
    /// A robot without operators (experiments) has none.
    fn operator_flags(&mut self) -> Vec<FlagChange> {
        Vec::new()
    }
}

/// The in-process robot of experiments: physics as the twin recorded it (no reality gap), times from the timing
/// model, noise from its own generator (the controller's, not the planner's).
#[derive(Debug)]
pub struct SimulatedRobot<'a> {
    world: &'a EvaluationCache,
    fingerprint: u64,
    timing: &'a TimingModel,
    rng: ChaCha8Rng,
    /// Skills executed so far.
    pub executed: u64,
}

impl<'a> SimulatedRobot<'a> {
    /// A robot in the world of `world`'s results for cell `fingerprint`, its noise seeded by `noise_seed`.
    pub fn new(world: &'a EvaluationCache, fingerprint: u64, timing: &'a TimingModel, noise_seed: u64) -> Self {
        SimulatedRobot { world, fingerprint, timing, rng: ChaCha8Rng::seed_from_u64(noise_seed), executed: 0 }
    }
}

impl PhysicalTwin for SimulatedRobot<'_> {
    fn execute(&mut self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Execution {
        self.executed += 1;
        let transit = self.world.transit(self.fingerprint, state, last, skill);
        let motion = self.world.skill(self.fingerprint, state, skill);
        // The move into the skill comes first: a collision there stops the robot before the skill begins.
        match (transit, motion) {
            (Some(t), _) if !t.outcome.is_success() => {
                Execution::Failed { outcome: t.outcome, message: t.evidence.message.clone() }
            }
            (_, Some(m)) if !m.outcome.is_success() => {
                Execution::Failed { outcome: m.outcome, message: m.evidence.message.clone() }
            }
            (Some(_), Some(_)) => Execution::Completed { duration_s: self.timing.sample(last, skill, &mut self.rng) },
            _ => Execution::Failed {
                outcome: Outcome::Error,
                message: format!("the simulated world has no result for skill {} in {:#x}", skill.0, state.0),
            },
        }
    }
}
