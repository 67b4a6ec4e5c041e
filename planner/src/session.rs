//! One learning run, driven an episode at a time: the same code in `experiment` (in-process twin and robot) and in
//! the planner daemon (simulators and the bridge over iceoryx2), so that both learn the same plan from the same
//! seed.
//!
//! A [`Session`] holds a strategy's agents (the paper's DT and PT agents, or the model-based learner with its twin
//! map) and knows its variant's phase-1 rule: the paper's system starts phase 2 at the first valid twin episode and
//! keeps the twin learning in parallel, a fixed number of twin episodes per physical one (a parameter,
//! not "as fast as it can"); the sequential variant first lets phase 1 finish; without pre-training there is no
//! phase 1. Everything the agents learn lives in the caller's [`LearningState`]; the session adds only the agents'
//! own memory (the model learner's failures and stop).

use ipc_types::PartId;

use crate::agents::{ActionSet, DtAgent, PhysicalEpisode, PtAgent, TwinEpisode};
use crate::learning::LearningState;
use crate::model_based::{DurationPrior, ModelLearner, ModelParams, Review, TwinMap};
use crate::params::Hyperparameters;
use crate::physical::PhysicalTwin;
use crate::twin::TwinEvaluator;

/// A learning strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Strategy {
    /// The paper's Q-learning agents.
    Paper,
    /// The model-based learner of [`crate::model_based`].
    Model,
}

impl Strategy {
    pub const ALL: [Strategy; 2] = [Strategy::Paper, Strategy::Model];

    pub fn name(self) -> &'static str {
        match self {
            Strategy::Paper => "paper",
            Strategy::Model => "model",
        }
    }

    pub fn from_name(name: &str) -> Option<Strategy> {
        Strategy::ALL.into_iter().find(|s| s.name() == name)
    }
}

/// The three variants of `experiment` (docs/commands.md).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Variant {
    PretrainedParallel,
    PretrainedSequential,
    NoPretraining,
}

impl Variant {
    pub const ALL: [Variant; 3] = [Variant::PretrainedParallel, Variant::PretrainedSequential, Variant::NoPretraining];

    pub fn name(self) -> &'static str {
        match self {
            Variant::PretrainedParallel => "pretrained_parallel",
            Variant::PretrainedSequential => "pretrained_sequential",
            Variant::NoPretraining => "no_pretraining",
        }
    }

    pub fn pretrained(self) -> bool {
        self != Variant::NoPretraining
    }
}

#[derive(Debug, Clone)]
enum Agents {
    Paper { dt: DtAgent, pt: PtAgent },
    Model { map: TwinMap, learner: Box<ModelLearner> },
}

/// How phase 1 ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Phase1Outcome {
    /// Phase 2 may start: a valid sequence is known (or the variant needs none).
    pub ready: bool,
}

/// One physical episode, the twin episodes that ran beside it, and the plan after them.
#[derive(Debug, Clone)]
pub struct PhysicalStep {
    pub episode: PhysicalEpisode,
    pub twin_episodes: Vec<TwinEpisode>,
    /// The greedy plan after the episode (empty when none is known).
    pub plan: Vec<PartId>,
    /// The model learner's review (its estimate and stopping statistic); None for the paper's agents.
    pub review: Option<Review>,
}

#[derive(Debug, Clone)]
pub struct Session {
    pub strategy: Strategy,
    pub variant: Variant,
    agents: Agents,
    twin_episodes_per_physical: usize,
}

impl Session {
    /// A run of `strategy` in `variant`; `prior` is the twin's duration estimate, which only the model strategy
    /// uses, and only when pre-trained.
    pub fn new(
        strategy: Strategy,
        variant: Variant,
        params: &Hyperparameters,
        model: ModelParams,
        prior: Option<DurationPrior>,
    ) -> Session {
        let agents = match strategy {
            Strategy::Paper => {
                let actions = if variant.pretrained() { ActionSet::Allowed } else { ActionSet::Unassembled };
                Agents::Paper { dt: DtAgent::new(params), pt: PtAgent::new(params, actions) }
            }
            Strategy::Model => Agents::Model {
                map: TwinMap::default(),
                learner: Box::new(ModelLearner::new(
                    model,
                    prior.filter(|_| variant.pretrained()),
                    variant.pretrained(),
                )),
            },
        };
        Session { strategy, variant, agents, twin_episodes_per_physical: params.twin_episodes_per_physical }
    }

    /// One twin episode; in phase 2 the paper's DT agent also applies its second rule (phase 2b).
    pub fn twin_episode<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        phase2: bool,
    ) -> Result<TwinEpisode, S> {
        match &mut self.agents {
            Agents::Paper { dt, pt } => dt.episode(ls, twin, phase2.then_some(&*pt)),
            Agents::Model { map, learner } => map_episode(map, learner, ls, twin),
        }
    }

    /// Whether the twin has nothing left to learn: the paper's greedy agent can no longer fail, or the model
    /// strategy's map is complete.
    pub fn twin_done(&mut self, ls: &LearningState) -> bool {
        match &mut self.agents {
            Agents::Paper { .. } => ls.phase1_settled(),
            Agents::Model { map, .. } => map.is_complete(ls),
        }
    }

    /// Phase 1 by the variant's rule, at most until `ls` has counted `max_episodes` twin episodes. `after` sees
    /// each episode and may stop the loop with its reason, as the twin may.
    pub fn phase1<T: TwinEvaluator>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut T,
        max_episodes: u64,
        mut after: impl FnMut(&mut LearningState, &mut T, &TwinEpisode) -> Result<(), T::Stop>,
    ) -> Result<Phase1Outcome, T::Stop> {
        if !self.variant.pretrained() {
            return Ok(Phase1Outcome { ready: true });
        }
        let parallel = self.variant == Variant::PretrainedParallel;
        let mut valid = false;
        loop {
            // The model's map may be complete before it starts (a restart); the paper's agent always runs once.
            let finished = match self.strategy {
                Strategy::Model => self.twin_done(ls),
                Strategy::Paper => false,
            };
            if finished || ls.counters.twin_episodes >= max_episodes || (parallel && valid) {
                break;
            }
            let episode = self.twin_episode(ls, &mut *twin, false)?;
            valid |= episode.valid;
            after(ls, twin, &episode)?;
            if !parallel && self.strategy == Strategy::Paper && ls.phase1_settled() {
                break;
            }
        }
        Ok(Phase1Outcome { ready: valid })
    }

    /// Physical episode `e` (from 1) on `robot`, then the twin's parallel episodes, then the plan.
    pub fn physical<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        robot: &mut dyn PhysicalTwin<Stop = S>,
        e: u64,
    ) -> Result<PhysicalStep, S> {
        let parallel = self.variant == Variant::PretrainedParallel;
        let n = self.twin_episodes_per_physical;
        let mut twin_episodes = Vec::new();
        match &mut self.agents {
            Agents::Paper { dt, pt } => {
                // An operator's supply change holds for its assembly: the cell's supply again after it.
                let supply = ls.supply.clone();
                let episode = pt.episode(ls, twin, robot);
                ls.supply = supply;
                let episode = episode?;
                if parallel {
                    for _ in 0..n {
                        twin_episodes.push(dt.episode(ls, twin, Some(&*pt))?);
                    }
                }
                let plan = pt.greedy_plan(ls, twin)?;
                Ok(PhysicalStep { episode, twin_episodes, plan, review: None })
            }
            Agents::Model { map, learner } => {
                let supply = ls.supply.clone();
                let episode = learner.episode(ls, twin, robot);
                ls.supply = supply;
                let episode = episode?;
                if parallel {
                    for _ in 0..n {
                        if map.is_complete(ls) {
                            break;
                        }
                        twin_episodes.push(map_episode(map, learner, ls, twin)?);
                    }
                }
                let map_complete = !self.variant.pretrained() || map.is_complete(ls);
                let review = learner.review(ls, twin, e, map_complete)?;
                let plan = review.greedy.clone().unwrap_or_default();
                Ok(PhysicalStep { episode, twin_episodes, plan, review: Some(review) })
            }
        }
    }

    /// The model learner's greedy plan before any physical episode (its prior alone); None for the paper's agents.
    pub fn prior_plan<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
    ) -> Result<Option<Vec<PartId>>, S> {
        match &mut self.agents {
            Agents::Paper { .. } => Ok(None),
            Agents::Model { learner, .. } => Ok(learner.greedy_plan(ls, twin)?.map(|(plan, _)| plan)),
        }
    }

    /// What the model learner's last search for an episode's plan proved (None for the paper's agents, and before
    /// any search): whether "no plan" means that none exists or that none was found within the limits.
    pub fn next_proof(&self) -> Option<crate::model_based::PlanProof> {
        match &self.agents {
            Agents::Paper { .. } => None,
            Agents::Model { learner, .. } => learner.next_proof,
        }
    }

    /// The physical episode after which the model learner's stopping rule fired.
    pub fn stopped_at(&self) -> Option<u64> {
        match &self.agents {
            Agents::Paper { .. } => None,
            Agents::Model { learner, .. } => learner.stopped_at,
        }
    }
}

/// One twin episode of the model strategy's map: guided by the learner's estimated times where it has the twin's
/// prior (see [`TwinMap::guided_episode`]), at random without.
fn map_episode<S>(
    map: &mut TwinMap,
    learner: &ModelLearner,
    ls: &mut LearningState,
    twin: &mut dyn TwinEvaluator<Stop = S>,
) -> Result<TwinEpisode, S> {
    match learner.map_guide(ls) {
        Some(costs) => map.guided_episode(ls, twin, &costs),
        None => map.episode(ls, twin),
    }
}
