//! The digital twin as the planner sees it: something that answers evaluation requests.
//!
//! The planner decides which (state, skill) and which transit it needs to know; a [`TwinEvaluator`] answers. In
//! the running system that is a simulator process behind iceoryx2 (`planner_daemon::ipc_twin`); in experiments
//! and tests it is the twin library in this process (`planner_experiment::LocalTwin`) or [`ReplayTwin`], which
//! answers from a table of the twin's own results. Because the twin is deterministic, answering from its recorded results is the same as
//! asking it again.

use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};

use crate::caches::{Evaluated, EvaluationCache};

/// Answers the planner's evaluation requests.
///
/// An answer is an outcome, success or a failure with its evidence. A twin that cannot answer at all (the planner
/// is asked to stop, a service or the journal failed) says why as its [`TwinEvaluator::Stop`]: the learning then
/// stops where it is, before it learns anything from the question, and hands the reason up to its caller. A twin
/// that always answers (in-process, a replay) has [`std::convert::Infallible`] there.
pub trait TwinEvaluator {
    /// Why this twin stopped answering.
    type Stop;
    /// The outcome of `skill` in `state`.
    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<Evaluated, Self::Stop>;
    /// The outcome of the straight transit from the end of `last` (None: home) to the start of `skill`, in `state`.
    fn evaluate_transit(
        &mut self,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Evaluated, Self::Stop>;
}

/// What a call into the learning returns when its twin and robot always answer (their `Stop` is
/// [`std::convert::Infallible`]: in-process, replayed): the value itself, with no stop to handle.
pub trait Answered<T> {
    fn answered(self) -> T;
}

impl<T> Answered<T> for Result<T, std::convert::Infallible> {
    fn answered(self) -> T {
        match self {
            Ok(value) => value,
            Err(never) => match never {},
        }
    }
}

/// A twin that answers from recorded results (an [`EvaluationCache`] filled by the real twin), counting the
/// requests it serves.
#[derive(Debug, Clone)]
pub struct ReplayTwin<'a> {
    results: &'a EvaluationCache,
    fingerprint: u64,
    pub skill_requests: usize,
    pub transit_requests: usize,
}

impl<'a> ReplayTwin<'a> {
    pub fn new(results: &'a EvaluationCache, fingerprint: u64) -> ReplayTwin<'a> {
        ReplayTwin { results, fingerprint, skill_requests: 0, transit_requests: 0 }
    }
}

/// What a replay answers for a request it has no record of: an error, which counts as infeasible and never as a
/// success.
pub fn unrecorded(what: String) -> Evaluated {
    Evaluated::failure(
        Outcome::Error,
        Evidence::new(EvidenceKind::SimulationError, format!("no recorded result for {what}")),
    )
}

impl TwinEvaluator for ReplayTwin<'_> {
    type Stop = std::convert::Infallible;

    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<Evaluated, Self::Stop> {
        self.skill_requests += 1;
        Ok(self
            .results
            .skill(self.fingerprint, state, skill)
            .cloned()
            .unwrap_or_else(|| unrecorded(format!("skill {} in state {:#x}", skill.0, state.0))))
    }

    fn evaluate_transit(
        &mut self,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Evaluated, Self::Stop> {
        self.transit_requests += 1;
        Ok(self
            .results
            .transit(self.fingerprint, state, last, skill)
            .cloned()
            .unwrap_or_else(|| unrecorded(format!("transit {last:?} -> {} in state {:#x}", skill.0, state.0))))
    }
}
