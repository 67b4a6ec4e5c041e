//! The twin and the robot served in this process, for experiments and tests: the twin library itself, and a
//! simulated robot whose physics is the twin's recorded results and whose times come from the controller
//! simulator's timing model (docs/controller.md), so that an experiment and `twinplan controller-sim` can never
//! disagree on how long a skill takes.

use std::convert::Infallible;

use controller_sim::TimingModel;
use ipc_types::{AssemblyState, Outcome, PartId};
use planner::{Evaluated, EvaluationCache, Execution, PhysicalTwin, TwinEvaluator};
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;

/// The twin library, asked in this process.
#[derive(Debug)]
pub struct LocalTwin<'t, 'c>(pub &'t twin_sim::Twin<'c>);

impl TwinEvaluator for LocalTwin<'_, '_> {
    type Stop = Infallible;

    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<Evaluated, Infallible> {
        let e = self.0.evaluate_skill(state, skill);
        let set = self.0.locality().answer_set(skill, e.full_scene_fallback);
        Ok(Evaluated { outcome: e.outcome, evidence: e.evidence, interaction_set: set })
    }

    fn evaluate_transit(
        &mut self,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Evaluated, Infallible> {
        let e = self.0.evaluate_transit(state, last, skill);
        let set = self.0.locality().transit_set(last, skill);
        Ok(Evaluated { outcome: e.outcome, evidence: e.evidence, interaction_set: set })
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
    type Stop = Infallible;

    fn execute(&mut self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Result<Execution, Infallible> {
        self.executed += 1;
        let transit = self.world.transit(self.fingerprint, state, last, skill);
        let motion = self.world.skill(self.fingerprint, state, skill);
        // The move into the skill comes first: a collision there stops the robot before the skill begins.
        Ok(match (transit, motion) {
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
        })
    }
}
