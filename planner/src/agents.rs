//! The paper's agents (sections 4.3 to 4.5).
//!
//! - [`DtAgent`], phase 1: Q-learning on the PP table in the twin, greedy with random ties, reward `-w` for a
//!   failed skill and 0 for a success, the action set the skills of the parts not yet assembled. In phase 2b the
//!   same agent keeps exploring and applies a second rule to the ET table, the PT agent's, with the mean measured
//!   time from the timing cache as reward, wherever a measurement exists.
//! - [`PtAgent`], phase 2a: Q-learning on the ET table on the physical twin, ε-greedy among the allowed skills,
//!   reward `-t` for a skill that took `t` seconds. Without pre-training (the paper's section 5.2) the same agent
//!   chooses among every unassembled part's skill, with the combined reward: `-w` for a failed skill (terminal),
//!   `-t` for a success.
//!
//! Agents act on a [`LearningState`] and draw every random choice from its generator.

use ipc_types::{AssemblyState, Outcome, PartId};
use serde::{Deserialize, Serialize};

use crate::learning::LearningState;
use crate::params::{Hyperparameters, Phase1Variant, QParams};
use crate::physical::{Execution, PhysicalTwin};
use crate::tables::{EtState, unassembled};
use crate::twin::TwinEvaluator;

/// The digital twin's agent.
#[derive(Debug, Clone, Copy)]
pub struct DtAgent {
    pub params: QParams,
    pub mistake_weight: f64,
    pub variant: Phase1Variant,
}

/// What one twin episode did.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct TwinEpisode {
    /// Physically impossible skills (or transits) the agent tried.
    pub failures: u32,
    /// The episode assembled the product without a mistake.
    pub valid: bool,
    /// Skills performed successfully.
    pub steps: u32,
    /// Second-rule updates applied to the ET table (phase 2b).
    pub et_updates: u32,
}

impl DtAgent {
    pub fn new(params: &Hyperparameters) -> DtAgent {
        DtAgent { params: params.phase1, mistake_weight: params.mistake_weight, variant: params.phase1_variant }
    }

    /// One episode in the twin from the empty state. With `second_rule` (phase 2b), each successful step whose
    /// (state, last, skill) the robot has measured also updates the ET table as that PT agent would, with the mean
    /// measured time as reward.
    pub fn episode<S>(
        &self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        second_rule: Option<&PtAgent>,
    ) -> Result<TwinEpisode, S> {
        let parts = ls.parts();
        let full = ls.cell.full();
        let w = self.mistake_weight;
        let p = self.params;
        let mut at = EtState::START;
        let mut episode = TwinEpisode { failures: 0, valid: false, steps: 0, et_updates: 0 };
        // The continue-after-failure reading needs a bound: every skill of every state once, at most.
        let max_attempts = parts * (parts + 1);
        let mut attempts = 0;
        ls.counters.twin_episodes += 1;
        while at.assembled() != full && attempts < max_attempts {
            attempts += 1;
            let Some(k) = self.choose(ls, at) else {
                break;
            };
            let s = at.state;
            let possible = !ls.flags.is_flagged(s, k) && ls.skill(twin, s, k)?.is_success();
            if !possible {
                episode.failures += 1;
                let q = ls.pp.get(s, k);
                match self.variant {
                    Phase1Variant::Terminal => {
                        ls.pp.set(s, k, p.update(q, -w));
                        return Ok(episode);
                    }
                    Phase1Variant::Continue => {
                        let target = -w + p.gamma * ls.pp.value(s, parts);
                        ls.pp.set(s, k, p.update(q, target));
                        if self.all_known_to_fail(ls, at) {
                            return Ok(episode);
                        }
                        continue;
                    }
                }
            }
            if !ls.transit(twin, s, at.last, k)?.is_success() {
                // The skill is possible, the move into it from this last skill is not: the PP table (state only)
                // keeps the skill's value; the transit cache remembers, and `choose` avoids it from now on.
                episode.failures += 1;
                match self.variant {
                    Phase1Variant::Terminal => return Ok(episode),
                    Phase1Variant::Continue => continue,
                }
            }
            let next = at.after(k);
            let target = p.gamma * ls.pp.value(next.state, parts);
            let q = ls.pp.get(s, k);
            ls.pp.set(s, k, p.update(q, target));
            if let Some(pt) = second_rule
                && let Some(mean) = ls.timings.mean(ls.cell.motion_fingerprint, s, at.last, k)
            {
                pt.learn(ls, twin, at, k, -mean)?;
                episode.et_updates += 1;
            }
            episode.steps += 1;
            at = next;
        }
        episode.valid = at.assembled() == full && episode.failures == 0;
        Ok(episode)
    }

    /// Greedy on the PP table with random ties (ε-greedy if ε > 0), among the unassembled parts' skills whose
    /// transit from the last skill is not known to fail.
    fn choose(&self, ls: &mut LearningState, at: EtState) -> Option<PartId> {
        let candidates: Vec<PartId> = unassembled(at.state, ls.parts())
            .filter(|&k| ls.known_transit(at.state, at.last, k).is_none_or(Outcome::is_success))
            .collect();
        if ls.rng.chance(self.params.epsilon) {
            return ls.rng.choose(&candidates);
        }
        let best = candidates.iter().map(|&k| ls.pp.get(at.state, k)).reduce(f64::max)?;
        let ties: Vec<PartId> = candidates.into_iter().filter(|&k| ls.pp.get(at.state, k) == best).collect();
        ls.rng.choose(&ties)
    }

    fn all_known_to_fail(&self, ls: &LearningState, at: EtState) -> bool {
        unassembled(at.state, ls.parts()).all(|k| {
            ls.flags.is_flagged(at.state, k)
                || ls.known_skill(at.state, k).is_some_and(|o| !o.is_success())
                || ls.known_transit(at.state, at.last, k).is_some_and(|o| !o.is_success())
        })
    }
}

/// Which skills the physical twin's agent chooses from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ActionSet {
    /// The allowed skills (with pre-training): passed by the twin, skill and transit, not flagged, completable.
    Allowed,
    /// Every unassembled part's skill (without pre-training).
    Unassembled,
}

/// The physical twin's agent.
#[derive(Debug, Clone, Copy)]
pub struct PtAgent {
    pub params: QParams,
    pub mistake_weight: f64,
    pub actions: ActionSet,
}

/// One executed skill.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Step {
    pub state: AssemblyState,
    pub last: Option<PartId>,
    pub skill: PartId,
    /// Measured seconds; None if the skill failed or was interrupted.
    pub duration_s: Option<f64>,
    /// The twin had not passed it (skill, transit) before it was sent, or an operator had flagged it.
    pub unvetted: bool,
    /// It failed on the robot.
    pub failed: bool,
}

/// What one physical episode did (`default()`: an episode that has not done anything yet).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct PhysicalEpisode {
    pub steps: Vec<Step>,
    /// Sum of the measured durations, and of the waits for parts not yet in their kits: the assembly's duration.
    pub total_time_s: f64,
    /// Of `total_time_s`, the time the robot waited for parts (`LearningState::supply`; absent in older logs).
    #[serde(default)]
    pub waited_s: f64,
    /// Sum of the rewards received.
    pub reward: f64,
    pub completed: bool,
    /// Skills that failed on the robot.
    pub failed: u32,
    /// The episode ended because no skill was allowed (a dead end the agent walked into).
    pub stuck: bool,
    /// The episode ended because the robot was lost mid-skill.
    pub interrupted: bool,
    /// The learner held no complete plan at the episode's start, so nothing was sent (absent in older logs).
    #[serde(default)]
    pub no_plan: bool,
    /// What the operators said of the supply during the episode, in the order taken (absent in older logs).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub supply_changes: Vec<SupplyTaken>,
}

/// A supply change as an episode took it: the part, when it is (or was) in its kit on the episode's clock, and
/// after how many of the episode's steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SupplyTaken {
    pub part: PartId,
    /// Seconds after the assembly's start.
    pub arrival_s: f64,
    /// The operator said it arrived (else: it is late, expected then).
    pub arrived: bool,
    /// Steps the episode had sent when the change was taken.
    pub after_steps: u32,
}

impl PhysicalEpisode {
    /// The skills the learner should not have sent, the one definition behind every `infeasible_executed` figure
    /// (`run`, `experiment`, the sweep). With the twin's map (`pretrained`): every skill the twin had not passed,
    /// skill and transit, or that an operator had flagged when it was sent; a skill the twin had passed that then
    /// failed on the robot is the reality gap (it gets flagged), not the learner sending an infeasible skill.
    /// Without the map there is nothing to have passed: every skill that failed on the robot.
    pub fn infeasible_executed(&self, pretrained: bool) -> u64 {
        self.steps.iter().filter(|s| if pretrained { s.unvetted } else { s.failed }).count() as u64
    }
}

/// How one step sent to the robot ended, as the agent's own learning needs it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum StepEnd {
    Completed {
        duration_s: f64,
    },
    /// The skill failed on the robot: the episode ends.
    Failed,
    /// The robot was lost mid-skill: the skill teaches nothing, and the episode ends.
    Interrupted,
}

impl PhysicalEpisode {
    /// Takes the operators' supply changes at this point of the episode into `ls.supply` (each part's arrival on
    /// the episode's clock, from its time so far), so that the waits of the skills to come and every plan made from
    /// here count with them; whether there was any.
    pub fn take_supply<S>(
        &mut self,
        ls: &mut LearningState,
        robot: &mut dyn PhysicalTwin<Stop = S>,
    ) -> Result<bool, S> {
        let changes = robot.supply_changes(self.total_time_s)?;
        for change in &changes {
            let arrival_s = self.total_time_s + change.eta_s;
            ls.supply = ls.supply.with_arrival(change.part, arrival_s, ls.parts());
            let after_steps = u32::try_from(self.steps.len()).unwrap_or(u32::MAX);
            self.supply_changes.push(SupplyTaken {
                part: change.part,
                arrival_s,
                arrived: change.arrived(),
                after_steps,
            });
        }
        Ok(!changes.is_empty())
    }

    /// Sends `skill` to the robot in `at` and records what it did, the same for every strategy: the step (and
    /// whether the twin had vetted it), a measured time in the episode's totals and in the timing cache (exact
    /// and shared), a failure's penalty `mistake_weight` in the reward, an interruption. What the operators said of
    /// the supply while the robot held the skill for its part is taken before the skill's wait is counted: the
    /// skill started once they said so (counted from the skill's start on the episode's clock, which is all it
    /// knows of that moment).
    pub fn execute<S>(
        &mut self,
        ls: &mut LearningState,
        robot: &mut dyn PhysicalTwin<Stop = S>,
        at: EtState,
        skill: PartId,
        mistake_weight: f64,
    ) -> Result<StepEnd, S> {
        let unvetted = !ls.vetted(at, skill);
        let step = |duration_s, failed| Step { state: at.state, last: at.last, skill, duration_s, unvetted, failed };
        let execution = robot.execute(ls, at.state, at.last, skill)?;
        self.take_supply(ls, robot)?;
        Ok(match execution {
            Execution::Completed { duration_s } => {
                ls.timings.record(ls.cell.motion_fingerprint, at.state, at.last, skill, duration_s);
                self.steps.push(step(Some(duration_s), false));
                if ls.supply.waits() {
                    // The skill started once its part was there: the wait is the assembly's, not the skill's.
                    self.waited_s += ls.supply.wait(self.total_time_s, skill);
                    self.total_time_s = ls.supply.after(self.total_time_s, skill, duration_s);
                } else {
                    self.total_time_s += duration_s;
                }
                self.reward -= duration_s;
                StepEnd::Completed { duration_s }
            }
            Execution::Failed { .. } => {
                self.steps.push(step(None, true));
                self.failed += 1;
                self.reward -= mistake_weight;
                StepEnd::Failed
            }
            Execution::Interrupted { .. } => {
                self.steps.push(step(None, false));
                self.interrupted = true;
                StepEnd::Interrupted
            }
        })
    }
}

impl PtAgent {
    pub fn new(params: &Hyperparameters, actions: ActionSet) -> PtAgent {
        PtAgent { params: params.phase2, mistake_weight: params.mistake_weight, actions }
    }

    /// The skills this agent may choose from at `at`.
    pub fn actions<S>(
        &self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        at: EtState,
    ) -> Result<Vec<PartId>, S> {
        match self.actions {
            ActionSet::Allowed => ls.allowed(twin, at),
            ActionSet::Unassembled => Ok(unassembled(at.state, ls.parts()).collect()),
        }
    }

    /// The update rule on the ET table: `Q(at, k) <- (1 - α) Q + α (reward + γ max Q(at + k, ·))`, the max over
    /// the actions of the next state (0 in the full state).
    pub fn learn<S>(
        &self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        at: EtState,
        k: PartId,
        reward: f64,
    ) -> Result<(), S> {
        let next = at.after(k);
        let next_actions = if next.assembled() == ls.cell.full() { Vec::new() } else { self.actions(ls, twin, next)? };
        let target = reward + self.params.gamma * ls.et.value(next, &next_actions);
        let q = ls.et.get(at, k);
        ls.et.set(at, k, self.params.update(q, target));
        Ok(())
    }

    /// One assembly on the physical twin from the empty state.
    pub fn episode<S>(
        &self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
        robot: &mut dyn PhysicalTwin<Stop = S>,
    ) -> Result<PhysicalEpisode, S> {
        let full = ls.cell.full();
        let mut at = EtState::START;
        let mut ep = PhysicalEpisode::default();
        ls.counters.physical_episodes += 1;
        while at.assembled() != full {
            for change in robot.operator_flags(ls)? {
                ls.apply_flag(&change);
            }
            ep.take_supply(ls, robot)?;
            let actions = self.actions(ls, twin, at)?;
            let Some(k) = self.choose(ls, at, &actions) else {
                ep.stuck = true;
                return Ok(ep);
            };
            match ep.execute(ls, robot, at, k, self.mistake_weight)? {
                StepEnd::Completed { duration_s } => {
                    self.learn(ls, twin, at, k, -duration_s)?;
                    at = at.after(k);
                }
                StepEnd::Failed => {
                    // A mistake ends the episode: the product is mis-assembled and the cell must be reset.
                    let q = ls.et.get(at, k);
                    ls.et.set(at, k, self.params.update(q, -self.mistake_weight));
                    if self.actions == ActionSet::Allowed {
                        // The reality gap: the operator removes the skill from the allowed set (paper, §4.4).
                        // One failure on the robot is evidence about this state: the flag covers it alone (an
                        // operator can widen it to the skill's key).
                        ls.flag_fail_within(at.state, k, true);
                    }
                    return Ok(ep);
                }
                StepEnd::Interrupted => return Ok(ep),
            }
        }
        ep.completed = true;
        Ok(ep)
    }

    /// ε-greedy on the ET table among `actions`, ties at random.
    fn choose(&self, ls: &mut LearningState, at: EtState, actions: &[PartId]) -> Option<PartId> {
        if ls.rng.chance(self.params.epsilon) {
            return ls.rng.choose(actions);
        }
        let best = actions.iter().map(|&k| ls.et.get(at, k)).reduce(f64::max)?;
        let ties: Vec<PartId> = actions.iter().copied().filter(|&k| ls.et.get(at, k) == best).collect();
        ls.rng.choose(&ties)
    }

    /// The plan the agent would follow without exploring: the best ET value at each step, ties to the lowest id,
    /// only through the actions it may take. Draws nothing from the generator. Ends early (incomplete) where no
    /// action is left.
    pub fn greedy_plan<S>(
        &self,
        ls: &mut LearningState,
        twin: &mut dyn TwinEvaluator<Stop = S>,
    ) -> Result<Vec<PartId>, S> {
        let full = ls.cell.full();
        let mut at = EtState::START;
        let mut plan = Vec::new();
        while at.assembled() != full {
            let actions = self.actions(ls, twin, at)?;
            let mut best: Option<(PartId, f64)> = None;
            for k in actions {
                let q = ls.et.get(at, k);
                if best.is_none_or(|(_, b)| q > b) {
                    best = Some((k, q));
                }
            }
            let Some((k, _)) = best else {
                break;
            };
            plan.push(k);
            at = at.after(k);
        }
        Ok(plan)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::tests::{FP, tiny_state, tiny_world};
    use crate::physical::Execution;
    use crate::twin::Answered;
    use crate::twin::ReplayTwin;

    /// A robot on which every skill takes one second more than its id, and part 2 right after part 0 is slow.
    struct Bench;

    impl PhysicalTwin for Bench {
        type Stop = std::convert::Infallible;

        fn execute(
            &mut self,
            _: &LearningState,
            _: AssemblyState,
            last: Option<PartId>,
            skill: PartId,
        ) -> Result<Execution, Self::Stop> {
            let slow = if last == Some(PartId(0)) && skill == PartId(2) { 5.0 } else { 0.0 };
            Ok(Execution::Completed { duration_s: 1.0 + f64::from(skill.0) + slow })
        }
    }

    /// Phase 1 until the greedy agent can no longer fail.
    fn settle(ls: &mut LearningState, twin: &mut ReplayTwin<'_>) {
        let dt = DtAgent::new(&ls.params);
        while !ls.phase1_settled() {
            dt.episode(ls, twin, None).answered();
        }
    }

    #[test]
    fn phase_1_learns_the_tiny_world_and_then_never_fails() {
        let world = tiny_world();
        let mut ls = tiny_state(3);
        let mut twin = ReplayTwin::new(&world, FP);
        let dt = DtAgent::new(&ls.params);
        let mut episodes = Vec::new();
        while !ls.phase1_settled() {
            episodes.push(dt.episode(&mut ls, &mut twin, None).answered());
            assert!(episodes.len() < 100);
        }
        // Two failing first skills: at least two failed episodes, each ending at its failure (terminal).
        assert!(episodes.iter().filter(|e| e.failures == 1).count() >= 2);
        assert!(episodes.iter().all(|e| e.failures <= 1));
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(1)), -1.0);
        assert_eq!(ls.pp.get(AssemblyState::EMPTY, PartId(0)), 0.0);
        for _ in 0..20 {
            let e = dt.episode(&mut ls, &mut twin, None).answered();
            assert!(e.valid && e.failures == 0);
        }
    }

    #[test]
    fn the_continue_reading_goes_on_after_a_failure() {
        let world = tiny_world();
        let mut ls = tiny_state(3);
        ls.params.phase1_variant = Phase1Variant::Continue;
        let mut twin = ReplayTwin::new(&world, FP);
        let dt = DtAgent::new(&ls.params);
        // Whatever it tries first, the episode ends with the assembly complete.
        let e = dt.episode(&mut ls, &mut twin, None).answered();
        assert_eq!(e.steps, 3);
        assert!(e.failures <= 2);
    }

    #[test]
    fn the_physical_agent_only_sends_vetted_skills_and_finds_the_fast_order() {
        let world = tiny_world();
        let mut ls = tiny_state(5);
        let mut twin = ReplayTwin::new(&world, FP);
        settle(&mut ls, &mut twin);
        let mut pt = PtAgent::new(&ls.params, ActionSet::Allowed);
        pt.params.epsilon = 0.0;
        for _ in 0..10 {
            let ep = pt.episode(&mut ls, &mut twin, &mut Bench).answered();
            assert!(ep.completed && ep.steps.iter().all(|s| !s.unvetted));
        }
        // 0, 1, 2 costs 1 + 2 + 3 = 6; 0, 2, 1 costs 1 + 8 + 2 = 11.
        assert_eq!(pt.greedy_plan(&mut ls, &mut twin).answered(), vec![PartId(0), PartId(1), PartId(2)]);
        assert!(ls.timings.mean(1, AssemblyState(0b001), Some(PartId(0)), PartId(2)) == Some(8.0));
    }

    /// A twin that answers from the tiny world until it has answered `left` questions, then stops.
    struct Stopping<'w> {
        replay: ReplayTwin<'w>,
        left: usize,
    }

    impl TwinEvaluator for Stopping<'_> {
        type Stop = &'static str;

        fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<crate::Evaluated, &'static str> {
            self.left = self.left.checked_sub(1).ok_or("stopped")?;
            Ok(self.replay.evaluate_skill(state, skill).answered())
        }

        fn evaluate_transit(
            &mut self,
            state: AssemblyState,
            last: Option<PartId>,
            skill: PartId,
        ) -> Result<crate::Evaluated, &'static str> {
            self.left = self.left.checked_sub(1).ok_or("stopped")?;
            Ok(self.replay.evaluate_transit(state, last, skill).answered())
        }
    }

    #[test]
    fn a_twin_that_stops_ends_the_episode_with_its_reason_and_nothing_is_learned_from_the_question() {
        let world = tiny_world();
        let mut ls = tiny_state(3);
        let dt = DtAgent::new(&ls.params);
        let pp_before = ls.pp.clone();
        let mut stopped_at_once = Stopping { replay: ReplayTwin::new(&world, FP), left: 0 };
        assert_eq!(dt.episode(&mut ls, &mut stopped_at_once, None), Err("stopped"));
        assert_eq!(ls.evaluations.skill_count() + ls.evaluations.transit_count(), 0, "the question is not recorded");
        assert_eq!(ls.pp, pp_before, "nothing learned from a question never answered");
        // Stopped later in the episode, what was answered before is kept: the journal has it too.
        let mut later = Stopping { replay: ReplayTwin::new(&world, FP), left: 4 };
        let mut episodes = 0;
        while dt.episode(&mut ls, &mut later, None).is_ok() {
            episodes += 1;
        }
        assert_eq!(ls.evaluations.skill_count() + ls.evaluations.transit_count(), 4, "after {episodes} episodes");
    }

    /// A robot that loses every skill it is sent.
    struct Unplugged;

    impl PhysicalTwin for Unplugged {
        type Stop = std::convert::Infallible;

        fn execute(
            &mut self,
            _: &LearningState,
            _: AssemblyState,
            _: Option<PartId>,
            _: PartId,
        ) -> Result<Execution, Self::Stop> {
            Ok(Execution::Interrupted { why: "the bridge lost the controller".into() })
        }
    }

    #[test]
    fn an_interrupted_skill_ends_the_episode_and_a_stopping_robot_ends_it_with_its_reason() {
        let world = tiny_world();
        let mut ls = tiny_state(5);
        let mut twin = ReplayTwin::new(&world, FP);
        settle(&mut ls, &mut twin);
        let pt = PtAgent::new(&ls.params, ActionSet::Allowed);
        let ep = pt.episode(&mut ls, &mut twin, &mut Unplugged).answered();
        assert!(ep.interrupted && !ep.completed && ep.steps.len() == 1);
        assert!(ls.timings.is_empty(), "an interrupted skill teaches nothing");

        struct Terminated;
        impl PhysicalTwin for Terminated {
            type Stop = &'static str;
            fn execute(
                &mut self,
                _: &LearningState,
                _: AssemblyState,
                _: Option<PartId>,
                _: PartId,
            ) -> Result<Execution, &'static str> {
                Err("terminated")
            }
        }
        let et_before = format!("{:?}", ls.et);
        let mut answering = Stopping { replay: ReplayTwin::new(&world, FP), left: usize::MAX };
        let stopped = pt.episode(&mut ls, &mut answering, &mut Terminated);
        assert_eq!(stopped, Err("terminated"));
        assert_eq!(format!("{:?}", ls.et), et_before, "nothing learned from a skill that never ran");
    }

    #[test]
    fn infeasible_executed_counts_what_the_twin_had_not_passed_not_the_reality_gap() {
        let step = |unvetted, failed| Step {
            state: AssemblyState::EMPTY,
            last: None,
            skill: PartId(0),
            duration_s: None,
            unvetted,
            failed,
        };
        let ep = PhysicalEpisode {
            steps: vec![step(false, false), step(true, false), step(false, true), step(true, true)],
            ..PhysicalEpisode::default()
        };
        assert_eq!(ep.infeasible_executed(true), 2, "the two the twin had not passed");
        assert_eq!(ep.infeasible_executed(false), 2, "the two that failed");
    }
}
