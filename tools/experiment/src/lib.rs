//! Learning experiments: the paper's strategy in its three variants, over seeded runs, measured against the exact
//! optimum (docs/commands.md, `experiment`).
//!
//! An experiment needs the truth about one cell: every (state, skill) reachable from the empty state and every
//! transit into a feasible skill, as the twin evaluates them ([`Truth`], built once per process and shared by every
//! run, since results depend only on the cell, the state and the skill), and the controller's timing model. Each
//! run then learns from scratch with its own seed: a [`WorldTwin`] answers the planner's evaluation requests from
//! the truth's [`World`] (so each key is simulated once per process, not once per run, and a key the map did not
//! hold is asked of the twin then), and a [`SimulatedRobot`] executes its skills with times from the timing model.
//!
//! Strategies: `paper`, the paper's Q-learning agents ([`planner::agents`]); `model`, the model-based learner
//! ([`planner::model_based`]: the twin's complete map, a timing model with the twin's estimate as prior, exploration
//! by the knowledge gradient, a stopping rule). Both run on the same seeds: run i of either strategy draws its planner's and
//! its robot's generators from the same streams.
//!
//! Variants: `pretrained_parallel`, the paper's system (phase 2 starts at phase 1's first valid
//! sequence, and the twin runs a fixed number of phase-2b episodes after each physical one);
//! `pretrained_sequential`, no parallel twin (phase 1 runs until its greedy policy can no longer fail, then the
//! physical twin learns alone); `no_pretraining`, the physical twin alone with the combined reward of §5.2. For
//! `model` the same three mean: the robot starts at the map's first complete sequence while the twin goes on
//! mapping (the same number of twin episodes after each physical one); the robot starts once the map is complete;
//! no twin at all (no map, no duration prior: feasibility is learned on the robot, a failure costs `w`).
//!
//! Every figure is defined in docs/commands.md (`experiment`); runs are pure functions of the truth, the timing model, the
//! configuration and the run's index, so the caller may spread them over threads in any order.

use std::collections::BTreeMap;

pub mod episode_csv;
mod in_process;
mod truth;
mod world;

use controller_sim::TimingModel;
use ipc_types::PartId;
use planner::agents::TwinEpisode;
use planner::error::PlannerError;
use planner::learning::LearningState;
use planner::model_based::ModelParams;
use planner::nominal::twin_duration_prior;
use planner::optimum::{discounted_sum, step_costs, within_tolerance};
use planner::params::Hyperparameters;
use planner::rng::RunSeeds;
use planner::session::Session;
use planner::twin::Answered;
use serde::Serialize;

pub use episode_csv::{EpisodeRow, Phase};
pub use in_process::{LocalTwin, SimulatedRobot};
pub use planner::session::{Strategy, Variant};
pub use truth::{SMALL_CELL_PARTS, Truth, Walked, keyed_results, keyed_results_within, keyed_truth};
pub use world::{World, WorldTwin};

/// What to run.
#[derive(Debug, Clone)]
pub struct ExperimentConfig {
    pub runs: usize,
    pub seed: u64,
    /// Physical episodes per run.
    pub episodes: usize,
    pub params: Hyperparameters,
    /// Phase 1 gives up after this many twin episodes without reaching its goal (the first valid sequence, or a
    /// policy that can no longer fail).
    pub phase1_max_episodes: usize,
    pub strategies: Vec<Strategy>,
    pub variants: Vec<Variant>,
    /// The model strategy's settings.
    pub model: ModelParams,
}

impl ExperimentConfig {
    pub fn check(&self) -> Result<(), PlannerError> {
        self.params.check()?;
        self.model.check()?;
        if self.runs == 0 || self.episodes == 0 || self.phase1_max_episodes == 0 {
            return Err(PlannerError::InvalidSetting("runs, episodes and phase-1 episodes must be at least 1".into()));
        }
        if self.strategies.is_empty() || self.variants.is_empty() {
            return Err(PlannerError::InvalidSetting("no strategy or no variant to run".into()));
        }
        Ok(())
    }
}

/// One twin episode of a run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TwinRow {
    /// Counted from 1 over the whole run.
    pub episode: u64,
    /// The physical episode it followed (0: before phase 2).
    pub physical_episode: u64,
    pub failures: u32,
    pub valid: bool,
}

/// One physical episode of a run, and the greedy plan after it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PhysicalRow {
    pub episode: u64,
    pub total_time_s: f64,
    pub reward: f64,
    pub completed: bool,
    pub failures: u32,
    /// The greedy plan's true expected time; None if it is not a feasible complete plan.
    pub greedy_expected_s: Option<f64>,
    /// The greedy plan's true expected γ-discounted time.
    pub greedy_discounted_s: Option<f64>,
    /// `greedy_expected_s` against the optimum, in percent.
    pub regret_pct: Option<f64>,
    /// Model strategy, while exploring: the stopping rule's posterior probability that the greedy plan is within
    /// the tolerance of the best.
    pub stop_p_within: Option<f64>,
    /// Model strategy, while exploring: the learner's own estimate of its greedy plan's regret, percent.
    pub estimated_regret_pct: Option<f64>,
}

/// The documented figures of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunFigures {
    pub first_valid_episode: Option<u64>,
    pub phase1_converged_episode: Option<u64>,
    pub converged_episode: Option<u64>,
    pub converged_episode_tight: Option<u64>,
    pub converged_episode_discounted: Option<u64>,
    pub infeasible_executed: u64,
    pub dead_ends_entered: u64,
    pub final_regret_pct: Option<f64>,
    /// Not a documented figure: the share of the second half's physical episodes after which the greedy plan was
    /// within 0.5 % of the optimum (total time, and discounted), a measure that does not depend on the last flip.
    pub share_converged_second_half: Option<f64>,
    pub share_converged_discounted_second_half: Option<f64>,
    pub twin_episodes: u64,
    pub skill_evaluations: u64,
    pub transit_evaluations: u64,
    /// The last greedy plan, as part ids.
    pub final_plan: Vec<u8>,
    /// Model strategy: the physical episode after which the stopping rule fired (None: it did not).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopped_episode: Option<u64>,
    /// Model strategy: the greedy plan's true regret when the rule fired, percent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub regret_at_stop_pct: Option<f64>,
    /// Model strategy: the true regret of the plan the learner would follow before any physical episode (the
    /// twin's duration estimate alone over what it had mapped), percent.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub prior_regret_pct: Option<f64>,
}

/// One run of one variant.
#[derive(Debug, Clone)]
pub struct RunResult {
    pub strategy: Strategy,
    pub variant: Variant,
    pub run: usize,
    pub seed: u64,
    pub twin_rows: Vec<TwinRow>,
    pub physical_rows: Vec<PhysicalRow>,
    pub figures: RunFigures,
}

/// The convergence tolerances of `experiment`'s figures.
pub const CONVERGED_TOLERANCE: f64 = 0.005;
pub const CONVERGED_TOLERANCE_TIGHT: f64 = 0.002;

/// Runs one variant of one strategy, run `run` of the experiment: the same [`Session`] the planner daemon drives,
/// here against the twin's recorded results and the in-process robot.
pub fn run_one(
    truth: &Truth,
    timing: &TimingModel,
    config: &ExperimentConfig,
    strategy: Strategy,
    variant: Variant,
    run: usize,
) -> RunResult {
    let seeds = RunSeeds::of(config.seed, run as u64);
    let params = config.params;
    let pretrained = variant.pretrained();
    let mut ls = LearningState::new(truth.cell, params, seeds.learning).with_supply(truth.supply.clone());
    let mut twin = WorldTwin(&truth.world);
    let mut robot = SimulatedRobot::new(&truth.world, timing, seeds.robot_noise);
    let prior = (strategy == Strategy::Model).then(|| twin_duration_prior(timing.nominal_times()));
    let mut session = Session::new(strategy, variant, &params, config.model, prior);
    let mut twin_rows: Vec<TwinRow> = Vec::new();
    let row = |rows: &mut Vec<TwinRow>, ep: &TwinEpisode, physical: u64| {
        rows.push(TwinRow {
            episode: rows.len() as u64 + 1,
            physical_episode: physical,
            failures: ep.failures,
            valid: ep.valid,
        });
    };

    let max = config.phase1_max_episodes as u64;
    let ready = session
        .phase1(&mut ls, &mut twin, max, |_, _, ep| {
            row(&mut twin_rows, ep, 0);
            Ok(())
        })
        .answered()
        .ready;

    let gamma = params.phase2.gamma;
    let optimum = truth.optimum.fastest.as_ref().map_or(f64::NAN, |p| p.cost);
    let discounted_optimum = truth.optimum.discounted.as_ref().map_or(f64::NAN, |p| p.cost);
    let regret = |t: f64| regret_pct(t, optimum);
    let prior_regret_pct = if pretrained && ready {
        session
            .prior_plan(&mut ls, &mut twin)
            .answered()
            .and_then(|plan| true_times(truth, timing, &plan, gamma).0)
            .map(regret)
    } else {
        None
    };
    let mut physical_rows = Vec::new();
    let mut infeasible = 0u64;
    let mut dead_ends = 0u64;
    let mut regret_at_stop_pct = None;
    let mut final_plan = Vec::new();
    if ready {
        for e in 1..=config.episodes as u64 {
            let step = session.physical(&mut ls, &mut twin, &mut robot, e).answered();
            let ep = &step.episode;
            infeasible += ep.infeasible_executed(variant.pretrained());
            dead_ends += u64::from(truth.entered_dead_end(timing, ep));
            for t in &step.twin_episodes {
                row(&mut twin_rows, t, e);
            }
            let (expected, discounted) = true_times(truth, timing, &step.plan, gamma);
            if session.stopped_at() == Some(e) {
                regret_at_stop_pct = expected.map(regret);
            }
            let check = step.review.as_ref().and_then(|r| r.check);
            physical_rows.push(PhysicalRow {
                episode: e,
                total_time_s: ep.total_time_s,
                reward: ep.reward,
                completed: ep.completed,
                failures: ep.failed,
                greedy_expected_s: expected,
                greedy_discounted_s: discounted,
                regret_pct: expected.map(regret),
                stop_p_within: check.map(|c| c.p_within),
                estimated_regret_pct: check.map(|c| c.expected_regret_pct),
            });
            final_plan = step.plan;
        }
    }

    let phase1_converged = (pretrained && session.twin_done(&ls)).then_some(());
    let measured = RunFigures::measured(&Measured {
        twin_rows: &twin_rows,
        physical_rows: &physical_rows,
        pretrained,
        phase1_converged,
        optimum,
        discounted_optimum,
        infeasible,
        dead_ends,
        ls: &ls,
        final_plan: &final_plan,
    });
    let figures = match strategy {
        Strategy::Paper => measured,
        Strategy::Model => {
            RunFigures { stopped_episode: session.stopped_at(), regret_at_stop_pct, prior_regret_pct, ..measured }
        }
    };
    RunResult { strategy, variant, run, seed: seeds.run, twin_rows, physical_rows, figures }
}

/// How much slower `time` is than `best`, percent (the one definition behind every `regret_pct`, `run`'s
/// included). The optimum's own plan, summed in another order, can differ from it in the last bits: that is no
/// regret.
pub fn regret_pct(time: f64, best: f64) -> f64 {
    let r = 100.0 * (time - best) / best;
    if r.abs() < 1e-9 { 0.0 } else { r }
}

/// The true expected time of `plan` (its completion time, waits for parts included) and its γ-discounted sum of
/// the skills' times, if it is a feasible complete plan.
fn true_times(truth: &Truth, timing: &TimingModel, plan: &[PartId], gamma: f64) -> (Option<f64>, Option<f64>) {
    if !truth.feasible(plan) {
        return (None, None);
    }
    let costs = step_costs(plan, &|at, k| timing.expected(at.last, k));
    (Some(truth.completion(timing, plan)), Some(discounted_sum(&costs, gamma)))
}

/// The plan of the twin's duration estimate alone over the twin's whole map, before any physical episode: what
/// the model strategy would do without measuring anything.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TwinEstimatePlan {
    pub plan: Vec<String>,
    /// The twin's estimate of its time.
    pub estimated_time_s: f64,
    /// Its true expected time on the simulated controller.
    pub expected_time_s: Option<f64>,
    /// Against the optimum, percent.
    pub regret_pct: Option<f64>,
}

/// The [`TwinEstimatePlan`] of `truth` under `timing`; `names` are the part names by id.
pub fn twin_estimate_plan(truth: &Truth, timing: &TimingModel, names: &[String]) -> Option<TwinEstimatePlan> {
    let prior = twin_duration_prior(timing.nominal_times());
    let (plan, estimated) = truth.best_under(&|last, k| prior.get(last, k))?;
    let (expected, _) = true_times(truth, timing, &plan, 1.0);
    let optimum = truth.optimum.fastest.as_ref().map(|p| p.cost);
    let name = |k: &PartId| names.get(k.index()).cloned().unwrap_or_else(|| format!("part{}", k.0));
    Some(TwinEstimatePlan {
        plan: plan.iter().map(name).collect(),
        estimated_time_s: estimated,
        expected_time_s: expected,
        regret_pct: expected.zip(optimum).map(|(t, o)| regret_pct(t, o)),
    })
}

/// Phase 1's `first_valid_episode`: the first twin episode that completes the assembly.
/// What a run's figures are computed from, whatever the strategy.
struct Measured<'a> {
    twin_rows: &'a [TwinRow],
    physical_rows: &'a [PhysicalRow],
    pretrained: bool,
    /// Some when phase 1 ended with nothing left to learn.
    phase1_converged: Option<()>,
    optimum: f64,
    discounted_optimum: f64,
    infeasible: u64,
    dead_ends: u64,
    ls: &'a LearningState,
    final_plan: &'a [PartId],
}

impl RunFigures {
    /// The documented figures of a run; the strategy-specific ones (the stopping rule's) are left empty.
    fn measured(m: &Measured<'_>) -> RunFigures {
        let greedy: Vec<Option<f64>> = m.physical_rows.iter().map(|r| r.greedy_expected_s).collect();
        let greedy_discounted: Vec<Option<f64>> = m.physical_rows.iter().map(|r| r.greedy_discounted_s).collect();
        RunFigures {
            first_valid_episode: m.pretrained.then(|| first_valid(m.twin_rows)).flatten(),
            phase1_converged_episode: m
                .phase1_converged
                .map(|()| m.twin_rows.iter().rev().find(|r| r.failures > 0).map_or(0, |r| r.episode)),
            converged_episode: converged_from(&greedy, m.optimum, CONVERGED_TOLERANCE),
            converged_episode_tight: converged_from(&greedy, m.optimum, CONVERGED_TOLERANCE_TIGHT),
            converged_episode_discounted: converged_from(&greedy_discounted, m.discounted_optimum, CONVERGED_TOLERANCE),
            infeasible_executed: m.infeasible,
            dead_ends_entered: m.dead_ends,
            final_regret_pct: m.physical_rows.last().and_then(|r| r.regret_pct),
            share_converged_second_half: share_within(&greedy, m.optimum, CONVERGED_TOLERANCE),
            share_converged_discounted_second_half: share_within(
                &greedy_discounted,
                m.discounted_optimum,
                CONVERGED_TOLERANCE,
            ),
            twin_episodes: m.twin_rows.len() as u64,
            skill_evaluations: m.ls.counters.skill_evaluations,
            transit_evaluations: m.ls.counters.transit_evaluations,
            final_plan: m.final_plan.iter().map(|k| k.0).collect(),
            stopped_episode: None,
            regret_at_stop_pct: None,
            prior_regret_pct: None,
        }
    }
}

fn first_valid(rows: &[TwinRow]) -> Option<u64> {
    rows.iter().find(|r| r.valid).map(|r| r.episode)
}

/// The first episode (from 1) from which every value stays within `tolerance` (relative) of `target` to the end;
/// None if the last one is not within it. A missing value (no feasible plan) is never within.
pub fn converged_from(values: &[Option<f64>], target: f64, tolerance: f64) -> Option<u64> {
    let within = |v: &Option<f64>| v.is_some_and(|v| within_tolerance(v, target, tolerance));
    let tail = values.iter().rev().take_while(|v| within(v)).count();
    (tail > 0).then(|| (values.len() - tail) as u64 + 1)
}

/// The share of the second half of `values` within `tolerance` of `target`; None for no values.
pub fn share_within(values: &[Option<f64>], target: f64, tolerance: f64) -> Option<f64> {
    let half = &values[values.len() / 2..];
    let within = half.iter().filter(|v| v.is_some_and(|v| within_tolerance(v, target, tolerance))).count();
    (!half.is_empty()).then(|| within as f64 / half.len() as f64)
}

/// The median of `values`, a missing value counting as infinitely late; None if the median itself is missing.
pub fn median(values: impl IntoIterator<Item = Option<f64>>) -> Option<f64> {
    let mut v: Vec<f64> = values.into_iter().map(|x| x.unwrap_or(f64::INFINITY)).collect();
    if v.is_empty() {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let m = if n % 2 == 1 { v[n / 2] } else { (v[n / 2 - 1] + v[n / 2]) / 2.0 };
    m.is_finite().then_some(m)
}

/// `summary.json`, with exactly the keys docs/commands.md lists.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    pub optimal_time_s: Option<f64>,
    pub optimal_plan: Vec<String>,
    /// Whether the optimum is proven (false: the best plan the search found within its limits, at most
    /// `optimum_gap_pct` above the true optimum, against which every regret is then measured).
    pub optimum_proven: bool,
    pub optimum_gap_pct: Option<f64>,
    pub spread_pct: Option<f64>,
    /// The plan the twin's duration estimate alone gives over the whole map, before any physical episode.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub twin_estimate: Option<TwinEstimatePlan>,
    pub strategies: BTreeMap<String, BTreeMap<String, VariantSummary>>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VariantSummary {
    pub phase1: Phase1Summary,
    pub phase2: Phase2Summary,
    /// Strategies with a stopping rule (model): when it fired, and how good the plan was then.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stopping: Option<StoppingSummary>,
}

/// The stopping rule over the runs of one (strategy, variant): medians, a run whose rule never fired counting as
/// infinitely late.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StoppingSummary {
    /// The physical episode after which the rule fired.
    pub stopped_episode: Option<f64>,
    /// Runs in which it fired.
    pub stopped_runs: usize,
    /// Runs in which it fired with the greedy plan truly within 0.5 % of the optimum.
    pub stopped_within_tolerance: usize,
    /// The greedy plan's true regret when it fired, percent (over the runs in which it fired).
    pub regret_at_stop_pct: Option<f64>,
    /// The true regret of the plan before any physical episode (the twin's estimate alone), percent.
    pub prior_regret_pct: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase1Summary {
    pub first_valid_episode: Option<f64>,
    pub converged_episode: Option<f64>,
}

#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Phase2Summary {
    pub converged_episode: Option<f64>,
    pub converged_episode_tight: Option<f64>,
    pub converged_episode_discounted: Option<f64>,
    pub infeasible_executed: Option<f64>,
    pub dead_ends_entered: Option<f64>,
    pub final_regret_pct: Option<f64>,
}

/// The medians over the runs of each (strategy, variant); `names` are the part names by id.
pub fn summarize(truth: &Truth, names: &[String], results: &[RunResult]) -> Summary {
    let mut strategies: BTreeMap<String, BTreeMap<String, VariantSummary>> = BTreeMap::new();
    let mut groups: BTreeMap<(Strategy, Variant), Vec<&RunFigures>> = BTreeMap::new();
    for r in results {
        groups.entry((r.strategy, r.variant)).or_default().push(&r.figures);
    }
    let as_f64 = |v: Option<u64>| v.map(|x| x as f64);
    for ((strategy, variant), figures) in groups {
        let m = |f: &dyn Fn(&RunFigures) -> Option<f64>| median(figures.iter().map(|r| f(r)));
        let summary = VariantSummary {
            phase1: Phase1Summary {
                first_valid_episode: m(&|r| as_f64(r.first_valid_episode)),
                converged_episode: m(&|r| as_f64(r.phase1_converged_episode)),
            },
            phase2: Phase2Summary {
                converged_episode: m(&|r| as_f64(r.converged_episode)),
                converged_episode_tight: m(&|r| as_f64(r.converged_episode_tight)),
                converged_episode_discounted: m(&|r| as_f64(r.converged_episode_discounted)),
                infeasible_executed: m(&|r| Some(r.infeasible_executed as f64)),
                dead_ends_entered: m(&|r| Some(r.dead_ends_entered as f64)),
                final_regret_pct: m(&|r| r.final_regret_pct),
            },
            stopping: (strategy == Strategy::Model).then(|| StoppingSummary {
                stopped_episode: m(&|r| as_f64(r.stopped_episode)),
                stopped_runs: figures.iter().filter(|r| r.stopped_episode.is_some()).count(),
                stopped_within_tolerance: figures
                    .iter()
                    .filter(|r| r.regret_at_stop_pct.is_some_and(|x| x <= 100.0 * CONVERGED_TOLERANCE + 1e-9))
                    .count(),
                regret_at_stop_pct: median(figures.iter().filter_map(|r| r.regret_at_stop_pct).map(Some)),
                prior_regret_pct: m(&|r| r.prior_regret_pct),
            }),
        };
        strategies.entry(strategy.name().to_string()).or_default().insert(variant.name().to_string(), summary);
    }
    let name = |k: &PartId| names.get(k.index()).cloned().unwrap_or_else(|| format!("part{}", k.0));
    Summary {
        optimal_time_s: truth.optimum.fastest.as_ref().map(|p| p.cost),
        optimal_plan: truth.optimum.fastest.as_ref().map(|p| p.skills.iter().map(name).collect()).unwrap_or_default(),
        spread_pct: truth.optimum.spread_pct(),
        optimum_proven: truth.optimum_proven(),
        optimum_gap_pct: truth.optimum_gap_pct(),
        twin_estimate: None,
        strategies,
    }
}

impl RunResult {
    /// The file name the output folder's layout gives this run's CSV: `<strategy>-<variant>-<run>.csv`.
    pub fn csv_name(&self) -> String {
        format!("{}-{}-{}.csv", self.strategy.name(), self.variant.name(), self.run)
    }

    /// The run's per-episode figures as CSV (see [`episode_csv`]), in the order of [`RunResult::episode_rows`].
    pub fn csv(&self) -> Result<String, csv::Error> {
        episode_csv::write(&self.episode_rows())
    }

    /// The run's per-episode figures in the order they happened: phase-1 twin episodes, then each physical episode
    /// followed by the twin episodes run after it.
    pub fn episode_rows(&self) -> Vec<EpisodeRow> {
        let twin_row = |r: &TwinRow| EpisodeRow {
            phase: Phase::Twin,
            episode: r.episode,
            physical_episode: r.physical_episode,
            failures: r.failures,
            valid: u8::from(r.valid),
            total_time_s: None,
            reward: None,
            greedy_expected_time_s: None,
            greedy_discounted_time_s: None,
            regret_pct: None,
            stop_p_within: None,
            estimated_regret_pct: None,
        };
        let mut out = Vec::with_capacity(self.twin_rows.len() + self.physical_rows.len());
        let mut twin = self.twin_rows.iter().peekable();
        while let Some(r) = twin.next_if(|r| r.physical_episode == 0) {
            out.push(twin_row(r));
        }
        for p in &self.physical_rows {
            out.push(EpisodeRow {
                phase: Phase::Physical,
                episode: p.episode,
                physical_episode: p.episode,
                failures: p.failures,
                valid: u8::from(p.completed),
                total_time_s: Some(p.total_time_s),
                reward: Some(p.reward),
                greedy_expected_time_s: p.greedy_expected_s,
                greedy_discounted_time_s: p.greedy_discounted_s,
                regret_pct: p.regret_pct,
                stop_p_within: p.stop_p_within,
                estimated_regret_pct: p.estimated_regret_pct,
            });
            while let Some(r) = twin.next_if(|r| r.physical_episode == p.episode) {
                out.push(twin_row(r));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn convergence_is_the_start_of_the_final_stretch_within_tolerance() {
        let v = [Some(110.0), Some(100.2), Some(101.0), Some(100.4), Some(100.0)];
        assert_eq!(converged_from(&v, 100.0, 0.005), Some(4));
        assert_eq!(converged_from(&v, 100.0, 0.002), Some(5));
        assert_eq!(converged_from(&v, 100.0, 0.02), Some(2));
        assert_eq!(converged_from(&[Some(100.0), None], 100.0, 0.005), None);
        assert_eq!(converged_from(&[], 100.0, 0.005), None);
        assert_eq!(share_within(&v, 100.0, 0.005), Some(2.0 / 3.0));
        assert_eq!(share_within(&[], 100.0, 0.005), None);
    }

    #[test]
    fn the_median_counts_a_missing_value_as_late() {
        assert_eq!(median([Some(3.0), Some(1.0), Some(2.0)]), Some(2.0));
        assert_eq!(median([Some(3.0), Some(1.0), None, Some(2.0)]), Some(2.5));
        assert_eq!(median([Some(1.0), None, None]), None);
        assert_eq!(median([]), None);
    }

    #[test]
    fn names_are_the_contracts() {
        let names: Vec<&str> = Variant::ALL.iter().map(|v| v.name()).collect();
        assert_eq!(names, ["pretrained_parallel", "pretrained_sequential", "no_pretraining"]);
        assert_eq!(Strategy::from_name("paper"), Some(Strategy::Paper));
        assert_eq!(Strategy::from_name("dyna"), None);
    }
}
