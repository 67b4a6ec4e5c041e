//! The twin's answers as an experiment's truth and its in-process robot see them: what the map by keys evaluated
//! up front, and any other key, asked of the twin the first time it is needed and remembered.
//!
//! A map by keys cannot always hold every key a learner or a search will ask: a group with millions of states is
//! counted but its states are not kept, so its transits are not enumerated. Were an unrecorded key an
//! impossibility, that limit would make the truth blind (no optimum, every plan infeasible). Here it is a question
//! for the twin instead, whose answer depends only on the cell, the key and the skill: the world is the same
//! whatever order runs ask in, and however many threads share it.

use std::sync::{PoisonError, RwLock};

use ipc_types::{AssemblyState, PartId};
use planner::caches::{Evaluated, EvaluationCache};
use planner::tables::EtState;
use planner::twin::{TwinEvaluator, unrecorded};
use twin_sim::Twin;

/// The twin's answers for one cell, asked on demand where a twin is at hand.
#[derive(Debug)]
pub struct World<'t> {
    fingerprint: u64,
    twin: Option<&'t Twin<'t>>,
    answers: RwLock<EvaluationCache>,
    /// Whether every reachable skill key is recorded, so that a key never recorded is never reached (what lets the
    /// truth's rules treat it as a failure).
    skills_complete: bool,
}

impl World<'static> {
    /// A world of recorded answers only (a whole walk, or a test's table): a key it lacks is an error, which
    /// counts as infeasible and never as a success.
    pub fn recorded(fingerprint: u64, answers: EvaluationCache, skills_complete: bool) -> World<'static> {
        World { fingerprint, twin: None, answers: RwLock::new(answers), skills_complete }
    }
}

impl<'t> World<'t> {
    /// A world that starts from `answers` and asks `twin` for every key they lack.
    pub fn asking(twin: &'t Twin<'t>, answers: EvaluationCache, skills_complete: bool) -> World<'t> {
        World {
            fingerprint: twin.cell().fingerprint.short(),
            twin: Some(twin),
            answers: RwLock::new(answers),
            skills_complete,
        }
    }

    pub fn fingerprint(&self) -> u64 {
        self.fingerprint
    }

    /// Whether a skill key never recorded is one no run reaches (see the field).
    pub fn skills_complete(&self) -> bool {
        self.skills_complete
    }

    /// Reads what is recorded so far (a lock is held while `read` runs: it must not ask the world itself).
    pub fn read<T>(&self, read: impl FnOnce(&EvaluationCache) -> T) -> T {
        read(&self.answers.read().unwrap_or_else(PoisonError::into_inner))
    }

    /// A copy of what is recorded so far.
    pub fn snapshot(&self) -> EvaluationCache {
        self.read(Clone::clone)
    }

    /// The twin's answer for `skill` in `state`.
    pub fn skill(&self, state: AssemblyState, skill: PartId) -> Evaluated {
        let fp = self.fingerprint;
        if let Some(e) = self.read(|a| a.skill(fp, state, skill).cloned()) {
            return e;
        }
        let Some(twin) = self.twin else {
            return unrecorded(format!("skill {} in {:#x}", skill.0, state.0));
        };
        // Evaluated outside the lock: other threads go on reading meanwhile, and one that asks the same key
        // computes the same answer, of which the first recorded is kept.
        let e = twin.evaluate_skill(state, skill);
        let set = twin.locality().answer_set(skill, e.full_scene_fallback);
        let result = Evaluated { outcome: e.outcome, evidence: e.evidence, interaction_set: set };
        self.record(|a| {
            a.insert_skill(fp, state, skill, result.clone());
        });
        result
    }

    /// The twin's answer for the transit from `last` into `skill` in `state`.
    pub fn transit(&self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Evaluated {
        let fp = self.fingerprint;
        if let Some(e) = self.read(|a| a.transit(fp, state, last, skill).cloned()) {
            return e;
        }
        let Some(twin) = self.twin else {
            return unrecorded(format!("the transit from {last:?} into skill {} in {:#x}", skill.0, state.0));
        };
        let e = twin.evaluate_transit(state, last, skill);
        let set = twin.locality().transit_set(last, skill);
        let result = Evaluated { outcome: e.outcome, evidence: e.evidence, interaction_set: set };
        self.record(|a| {
            a.insert_transit(fp, state, last, skill, result.clone());
        });
        result
    }

    /// Whether the twin passes both `skill` at `at` and the transit into it: the one "possible here" of
    /// [`EvaluationCache::passes`], asked where it is not recorded.
    pub fn passes(&self, at: EtState, skill: PartId) -> bool {
        // Recorded answers are read in place (the searches ask this for every step of every node); only a key not
        // recorded yet goes to the twin.
        let fp = self.fingerprint;
        let skill_passes = self.read(|a| a.skill(fp, at.state, skill).map(|e| e.outcome.is_success()));
        if !skill_passes.unwrap_or_else(|| self.skill(at.state, skill).outcome.is_success()) {
            return false;
        }
        let transit_passes = self.read(|a| a.transit(fp, at.state, at.last, skill).map(|e| e.outcome.is_success()));
        transit_passes.unwrap_or_else(|| self.transit(at.state, at.last, skill).outcome.is_success())
    }

    fn record(&self, write: impl FnOnce(&mut EvaluationCache)) {
        write(&mut self.answers.write().unwrap_or_else(PoisonError::into_inner));
    }
}

/// The world as a twin to a learner: every request answered from it (and through it, by the twin).
#[derive(Debug)]
pub struct WorldTwin<'w, 't>(pub &'w World<'t>);

impl TwinEvaluator for WorldTwin<'_, '_> {
    type Stop = std::convert::Infallible;

    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<Evaluated, Self::Stop> {
        Ok(self.0.skill(state, skill))
    }

    fn evaluate_transit(
        &mut self,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Evaluated, Self::Stop> {
        Ok(self.0.transit(state, last, skill))
    }
}
