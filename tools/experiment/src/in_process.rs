//! The twin and the robot served in this process, for experiments and tests: the twin library itself, and a
//! simulated robot whose physics is the twin's answers (the experiment's [`World`]) and whose times come from the controller
//! simulator's timing model (docs/controller.md), so that an experiment and `twinplan controller-sim` can never
//! disagree on how long a skill takes.

use std::convert::Infallible;

use controller_sim::TimingModel;
use ipc_types::{AssemblyState, PartId};
use planner::{Evaluated, Execution, PhysicalTwin, TwinEvaluator};

use crate::world::World;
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
    world: &'a World<'a>,
    timing: &'a TimingModel,
    rng: ChaCha8Rng,
    /// Skills executed so far.
    pub executed: u64,
}

impl<'a> SimulatedRobot<'a> {
    /// A robot in `world`, its noise seeded by `noise_seed`.
    pub fn new(world: &'a World<'a>, timing: &'a TimingModel, noise_seed: u64) -> Self {
        SimulatedRobot { world, timing, rng: ChaCha8Rng::seed_from_u64(noise_seed), executed: 0 }
    }
}

impl PhysicalTwin for SimulatedRobot<'_> {
    type Stop = Infallible;

    fn execute(
        &mut self,
        _: &planner::learning::LearningState,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, Infallible> {
        self.executed += 1;
        // The move into the skill comes first: a collision there stops the robot before the skill begins. A world
        // without a twin answers a key it has no record of with an error, which fails here like any collision.
        let transit = self.world.transit(state, last, skill);
        if !transit.outcome.is_success() {
            return Ok(Execution::Failed { outcome: transit.outcome, message: transit.evidence.message });
        }
        let motion = self.world.skill(state, skill);
        if !motion.outcome.is_success() {
            return Ok(Execution::Failed { outcome: motion.outcome, message: motion.evidence.message });
        }
        Ok(Execution::Completed { duration_s: self.timing.sample(last, skill, &mut self.rng) })
    }
}
