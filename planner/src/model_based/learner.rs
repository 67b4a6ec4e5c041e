//! The model-based learner of phase 2: plans each physical episode, and reviews what it learned after it.

use std::collections::BTreeSet;

use ipc_types::PartId;

use crate::agents::{PhysicalEpisode, StepEnd};
use crate::learning::LearningState;
use crate::physical::PhysicalTwin;
use crate::stamp::Stamp;
use crate::tables::EtState;
use crate::twin::TwinEvaluator;

use super::{
    AfterStop, DurationPrior, Edge, Estimates, ExploreRule, ModelParams, StateGraph, StopCheck, StopQuestion,
    most_informative_plan, searched, stop_check,
};

/// What the learner concluded after a physical episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Review {
    /// The plan of least posterior-mean time through what is known to be feasible.
    pub greedy: Option<Vec<PartId>>,
    /// Its posterior-mean total time.
    pub estimated_s: Option<f64>,
    /// The stopping rule's statistic, while the learner was still exploring.
    pub check: Option<StopCheck>,
    /// No complete plan is faster than this under the posterior means (the greedy plan's own time when proven).
    pub lower_bound_s: Option<f64>,
    /// Whether the greedy plan is proven the fastest under the posterior means.
    pub proven: bool,
}

/// What the learner's last plan search proved: its lower bound, whether its plan is the best, and whether it
/// proved that no complete plan exists at all (then an episode has nothing to send).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanProof {
    pub lower_bound_s: f64,
    pub proven: bool,
    pub none_exists: bool,
}

impl PlanProof {
    fn of(found: &crate::search::Searched) -> PlanProof {
        PlanProof {
            lower_bound_s: found.lower_bound,
            proven: found.proven,
            none_exists: found.proven && found.plan.is_none(),
        }
    }

    /// A plan from the state graph's dynamic program: exact over what is known.
    fn exact(plan: &Option<(Vec<PartId>, f64)>) -> PlanProof {
        let lower_bound_s = plan.as_ref().map_or(f64::INFINITY, |(_, c)| *c);
        PlanProof { lower_bound_s, proven: true, none_exists: plan.is_none() }
    }
}

/// What the state graph was built from: the versions of the twin's answers, the flags, the robot's failures and
/// (without pre-training, where measured pairs are the known edges) the measured times.
type GraphKey = (Stamp, Stamp, Stamp, Option<Stamp>);

/// The model-based learner of phase 2.
#[derive(Debug, Clone)]
pub struct ModelLearner {
    pub params: ModelParams,
    prior: Option<DurationPrior>,
    /// With the twin's map: send only vetted skills. Without: learn feasibility on the robot.
    pretrained: bool,
    /// Without pre-training: (node, skill) that failed on the robot.
    failed: BTreeSet<(EtState, PartId)>,
    /// The version of `failed`.
    failed_stamp: Stamp,
    /// The physical episode after which the stopping rule fired.
    pub stopped_at: Option<u64>,
    graph: Option<(GraphKey, StateGraph)>,
    /// What the last search for the greedy plan, and for the plan an episode follows, proved.
    pub greedy_proof: Option<PlanProof>,
    pub next_proof: Option<PlanProof>,
    /// The last greedy plan found by search: where the next searches start (the posterior moves a little per
    /// episode, so it is near their answer), which keeps their budgets small without losing what was found.
    hint: Vec<PartId>,
}

impl ModelLearner {
    /// A learner with the twin's map and its duration estimate (`prior`), or without either.
    pub fn new(params: ModelParams, prior: Option<DurationPrior>, pretrained: bool) -> ModelLearner {
        ModelLearner {
            params,
            prior,
            pretrained,
            failed: BTreeSet::new(),
            failed_stamp: Stamp::fresh(),
            stopped_at: None,
            graph: None,
            greedy_proof: None,
            next_proof: None,
            hint: Vec::new(),
        }
    }

    /// Whether the next episode explores.
    pub fn exploring(&self) -> bool {
        self.stopped_at.is_none() || self.params.after_stop == AfterStop::Explore
    }

    fn key(&self, ls: &LearningState) -> GraphKey {
        let measured = (!self.pretrained).then(|| ls.timings.stamp());
        (ls.evaluations.stamp(), ls.flags.stamp(), self.failed_stamp, measured)
    }

    /// The state graph as far as the learner knows it, rebuilt only when what it knows has changed.
    pub fn graph(&mut self, ls: &LearningState) -> &StateGraph {
        let key = self.key(ls);
        if self.graph.as_ref().is_some_and(|(k, _)| *k != key) {
            self.graph = None;
        }
        let (pretrained, failed) = (self.pretrained, &self.failed);
        &self
            .graph
            .get_or_insert_with(|| {
                (key, if pretrained { StateGraph::vetted(ls) } else { StateGraph::belief(ls, failed) })
            })
            .1
    }

    pub fn estimates(&self, ls: &LearningState) -> Estimates {
        Estimates::new(&ls.timings, ls.cell.motion_fingerprint, ls.parts(), self.prior.as_ref(), &self.params)
    }

    /// What the twin's map should be guided by: the posterior-mean time of every pair, where the learner has the
    /// twin's prior (without it there is no map).
    pub fn map_guide(&self, ls: &LearningState) -> Option<Vec<f64>> {
        self.prior.is_some().then(|| self.estimates(ls).mean)
    }

    /// The plan of least posterior-mean time through what is known to be feasible, and that time (its completion
    /// time, waits for parts included, under `ls.supply`). On a cell planned by search, the twin is asked for the
    /// keys the search reaches.
    pub fn greedy_plan<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
    ) -> Result<Option<(Vec<PartId>, f64)>, S> {
        self.greedy_plan_from(ls, twin, EtState::START)
    }

    fn greedy_plan_from<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        at: EtState,
    ) -> Result<Option<(Vec<PartId>, f64)>, S> {
        let est = self.estimates(ls);
        let supply = ls.supply.clone();
        if searched::by_search(ls) {
            let limits = searched::greedy_limits();
            let (pretrained, failed, hint) = (self.pretrained, &self.failed, &self.hint);
            let found =
                searched::best_plan_from(ls, twin, pretrained, failed, at, &est.mean, &supply, limits, hint, &mut 0)?;
            self.greedy_proof = Some(PlanProof::of(&found));
            if at == EtState::START
                && let Some((plan, _)) = &found.plan
            {
                self.hint.clone_from(plan);
            }
            return Ok(found.plan);
        }
        let graph = self.graph(ls);
        let known = |e: &Edge| if e.known { est.mean[e.pair as usize] } else { f64::INFINITY };
        let plan = graph.best_plan_supplied(at, &supply, known);
        self.greedy_proof = Some(PlanProof::exact(&plan));
        Ok(plan)
    }

    /// The plan the next episode follows: while exploring, the most informative plan (with the twin's prior and
    /// the knowledge-gradient rule) or the optimistic one; greedy after the stop in exploit mode.
    pub fn next_plan<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
    ) -> Result<Option<Vec<PartId>>, S> {
        self.next_plan_from(ls, twin, EtState::START, 0.0)
    }

    /// The same from `at`, a state the robot is in `elapsed` seconds into the assembly (after an operator's flag
    /// changed the plan mid-episode): the supply as seen from then. On a cell planned by search, an exploring
    /// episode follows the optimistic plan: the knowledge gradient's dozens of searches per episode would cost the
    /// robot waiting time.
    pub fn next_plan_from<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        at: EtState,
        elapsed: f64,
    ) -> Result<Option<Vec<PartId>>, S> {
        let est = self.estimates(ls);
        let exploring = self.exploring();
        let supply = ls.supply.since(elapsed);
        if searched::by_search(ls) {
            let (costs, limits) = if exploring {
                (est.optimistic(self.params.beta), searched::exploring_limits())
            } else {
                (est.mean, searched::greedy_limits())
            };
            let (pretrained, failed, hint) = (self.pretrained, &self.failed, &self.hint);
            let found =
                searched::best_plan_from(ls, twin, pretrained, failed, at, &costs, &supply, limits, hint, &mut 0)?;
            self.next_proof = Some(PlanProof::of(&found));
            return Ok(found.plan.map(|(p, _)| p));
        }
        let (params, prior) = (self.params, self.prior.clone());
        let graph = self.graph(ls);
        if !exploring {
            let known = |e: &Edge| if e.known { est.mean[e.pair as usize] } else { f64::INFINITY };
            let plan = graph.best_plan_supplied(at, &supply, known);
            self.next_proof = Some(PlanProof::exact(&plan));
            return Ok(plan.map(|(p, _)| p));
        }
        let plan = match (params.explore, &prior) {
            (ExploreRule::KnowledgeGradient, Some(prior)) => {
                most_informative_plan(graph, &est, Some(prior), &params, at, &supply, &mut ls.rng)
            }
            _ => {
                let optimistic = est.optimistic(params.beta);
                graph.best_plan_supplied(at, &supply, |e: &Edge| optimistic[e.pair as usize]).map(|(p, _)| p)
            }
        };
        // Over the state graph, no plan means no feasible node leads to the full assembly.
        let exact = plan.as_ref().map(|p| (p.clone(), 0.0));
        self.next_proof = Some(PlanProof { proven: false, ..PlanProof::exact(&exact) });
        Ok(plan)
    }

    /// One assembly on the robot, following [`Self::next_plan`]. Measured times go to the timing cache (exact and,
    /// through it, shared); a failure ends the episode: with pre-training the skill is flagged (the reality gap,
    /// as the paper's operator does), without it the learner remembers it failed there.
    pub fn episode<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        robot: &mut dyn PhysicalTwin<Stop = S>,
    ) -> Result<PhysicalEpisode, S> {
        ls.counters.physical_episodes += 1;
        let mut ep = PhysicalEpisode::default();
        for change in robot.operator_flags(ls)? {
            ls.apply_flag(&change);
        }
        ep.take_supply(ls, robot)?;
        let Some(plan) = self.next_plan(ls, twin)? else {
            // No plan at the start of an episode: the search proved there is none, or found none within its
            // limits (every search keeps the first plan it finds, so this is rare); either way the robot gets
            // nothing, which the caller must say.
            ep.stuck = true;
            ep.no_plan = true;
            return Ok(ep);
        };
        let mut at = EtState::START;
        let mut plan: std::collections::VecDeque<PartId> = plan.into();
        // The supply changes the plan in hand was made with.
        let mut planned_with = ep.supply_changes.len();
        while let Some(mut k) = plan.pop_front() {
            for change in robot.operator_flags(ls)? {
                ls.apply_flag(&change);
            }
            ep.take_supply(ls, robot)?;
            let supply_changed = ep.supply_changes.len() > planned_with;
            planned_with = ep.supply_changes.len();
            let flagged = ls.flags.is_flagged(at.state, k);
            if flagged || supply_changed {
                // Flagged while the episode ran: plan again from where the product is, without the pair, so the
                // assembly goes on; only when no way on is left does the episode end (the operator resets the cell).
                // A part late or arrived: plan the rest again from here with its new arrival, the plan in hand
                // still valid if the search finds nothing.
                match self.next_plan_from(ls, twin, at, ep.total_time_s)? {
                    Some(rest) if !rest.is_empty() => {
                        plan = rest.into();
                        k = plan.pop_front().unwrap_or(k);
                    }
                    _ if !flagged => {}
                    _ => {
                        ep.interrupted = true;
                        return Ok(ep);
                    }
                }
            }
            match ep.execute(ls, robot, at, k, ls.params.mistake_weight)? {
                StepEnd::Completed { .. } => at = at.after(k),
                StepEnd::Failed => {
                    if self.pretrained {
                        // One failure on the robot is evidence about this state: the flag covers it alone (an
                        // operator can widen it to the skill's key).
                        ls.flag_fail_within(at.state, k, true);
                    } else if self.failed.insert((at, k)) {
                        self.failed_stamp = Stamp::fresh();
                    }
                    return Ok(ep);
                }
                StepEnd::Interrupted => return Ok(ep),
            }
        }
        ep.completed = at.assembled() == ls.cell.full();
        Ok(ep)
    }

    /// After physical episode `episode`: the greedy plan, and while exploring the stopping rule, which stops
    /// exploration once it reaches the confidence. With pre-training the rule waits for the twin's map to be
    /// complete (`map_complete`): over a partial map, its confidence would say nothing of the states not mapped.
    pub fn review<S>(
        &mut self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        episode: u64,
        map_complete: bool,
    ) -> Result<Review, S> {
        let est = self.estimates(ls);
        let greedy = self.greedy_plan(ls, twin)?;
        let mut check = None;
        if self.stopped_at.is_none()
            && (map_complete || !self.pretrained)
            && let Some((plan, _)) = &greedy
        {
            let p = self.params;
            let question =
                StopQuestion { plan, tolerance: p.tolerance, samples: p.samples, confidence: Some(p.confidence) };
            let c = if searched::by_search(ls) {
                // The draws come from the learning's generator, which the search's twin questions leave alone.
                let mut rng = ls.rng.clone();
                let c = searched::stop_check(ls, twin, &est, question, &mut rng)?;
                ls.rng = rng;
                c
            } else {
                let supply = ls.supply.clone();
                let graph = self.graph(ls);
                stop_check(graph, &est, &supply, question, &mut ls.rng)
            };
            if c.p_within >= p.confidence {
                self.stopped_at = Some(episode);
            }
            check = Some(c);
        }
        let (greedy, estimated_s) = greedy.map_or((None, None), |(p, t)| (Some(p), Some(t)));
        let proof = self.greedy_proof.filter(|p| p.lower_bound_s.is_finite());
        let (lower_bound_s, proven) = proof.map_or((None, false), |p| (Some(p.lower_bound_s), p.proven));
        Ok(Review { greedy, estimated_s, check, lower_bound_s, proven })
    }
}
