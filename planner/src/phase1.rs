//! Phase 1 as a loop: twin episodes of the DT agent until the greedy agent can make no more mistakes.
//!
//! The same loop runs in-process (experiments, tests) and in the planner daemon against simulator processes, so
//! both learn the same PP table from the same seed. The caller sees each episode as it ends (to journal the
//! boundary, publish status, write snapshots) and may stop the loop, with a reason of the twin's kind.

use crate::agents::{DtAgent, TwinEpisode};
use crate::learning::LearningState;
use crate::twin::TwinEvaluator;

/// Why phase 1 ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Phase1End {
    /// The greedy agent can no longer make a mistake.
    Settled,
    /// `max_episodes` twin episodes were run first.
    EpisodeLimit,
}

/// Runs twin episodes until phase 1 settles or `max_episodes` have run in total. A twin that stops, or an
/// `after_episode` that returns a reason, ends the loop with that reason.
pub fn learn<T: TwinEvaluator + ?Sized>(
    ls: &mut LearningState,
    twin: &mut T,
    max_episodes: u64,
    mut after_episode: impl FnMut(&mut LearningState, &mut T, &TwinEpisode) -> Result<(), T::Stop>,
) -> Result<Phase1End, T::Stop> {
    let agent = DtAgent::new(&ls.params);
    loop {
        if ls.phase1_settled() {
            return Ok(Phase1End::Settled);
        }
        if ls.counters.twin_episodes >= max_episodes {
            return Ok(Phase1End::EpisodeLimit);
        }
        let episode = agent.episode(ls, &mut AsDyn(twin), None)?;
        after_episode(ls, twin, &episode)?;
    }
}

/// Lets a `?Sized` evaluator be passed where the agent wants `&mut dyn TwinEvaluator`.
struct AsDyn<'t, T: ?Sized>(&'t mut T);

impl<T: TwinEvaluator + ?Sized> TwinEvaluator for AsDyn<'_, T> {
    type Stop = T::Stop;

    fn evaluate_skill(
        &mut self,
        state: ipc_types::AssemblyState,
        skill: ipc_types::PartId,
    ) -> Result<crate::Evaluated, T::Stop> {
        self.0.evaluate_skill(state, skill)
    }

    fn evaluate_transit(
        &mut self,
        state: ipc_types::AssemblyState,
        last: Option<ipc_types::PartId>,
        skill: ipc_types::PartId,
    ) -> Result<crate::Evaluated, T::Stop> {
        self.0.evaluate_transit(state, last, skill)
    }
}
