//! The model-based strategy, `model`: the fastest feasible plan in far fewer physical episodes than the paper's
//! Q-learning, by planning over everything the twin and the robot have said instead of learning values one sample
//! at a time.
//!
//! - Phase 1 maps the twin completely before the robot moves ([`TwinMap`]): twin episodes from the empty state that
//!   evaluate every skill of each state they pass (and the transit into each feasible one from the skill just
//!   done), then walk on to a state below which something is still unknown. Each (state, skill) and each transit
//!   is evaluated once; the map is complete when nothing reachable is unknown.
//! - Phase 2 keeps a model of the robot's timing ([`Estimates`]): the time of a skill after a given previous skill,
//!   shared over every state (the simulated robot's timing model of docs/controller.md: it depends on the two skills, not on what is assembled),
//!   with the twin's own estimate ([`DurationPrior`], the nominal time: biased, since the controller has parameters
//!   the twin does not see) as prior, shifted by the offset measured for the same skill after other skills; a
//!   Gaussian posterior per pair, its noise and its spread estimated from the measurements.
//! - Each physical episode follows the plan of a dynamic program over the feasible states ([`StateGraph`]) on
//!   optimistic costs (posterior mean minus β standard deviations): what is unmeasured looks as good as it
//!   plausibly can, so it is tried where it could change the plan, and only there.
//! - The stopping rule ([`stop_check`]) needs no ground truth: over posterior draws of every pair's time, the share
//!   in which the greedy plan (the dynamic program on posterior means) is within the tolerance of the best plan of
//!   the same draw. Once that share reaches the confidence, exploration stops, and by default every later episode
//!   follows the greedy plan (exploit-only), which still refines the times of what it executes.
//!
//! With pre-training the learner sends only skills the twin passed (skill and transit), in states from which the
//! twin has found a completion: never an infeasible skill, never a dead end. Without it (no twin: no map, no
//! prior) the same learner treats every untried skill as possible and learns feasibility on the robot, a failure
//! ending the episode.
//!
//! Sans-IO and deterministic: every random choice (the map's walk, the posterior draws) comes from
//! [`LearningState::rng`], every map is ordered, and ties go to the lowest skill id.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{AssemblyState, Outcome, PartId};
use serde::{Deserialize, Serialize};

use crate::agents::{PhysicalEpisode, Step, TwinEpisode};
use crate::caches::TimingCache;
use crate::learning::LearningState;
use crate::physical::{Execution, PhysicalTwin};
use crate::rng::SeededRng;
use crate::stamp::Stamp;
use crate::tables::{EtState, unassembled};
use crate::twin::TwinEvaluator;

/// What the learner does once its stopping rule has fired.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AfterStop {
    /// Follow the greedy plan from then on (it still refines the times of what it executes).
    Exploit,
    /// Keep exploring optimistically; the rule only reports.
    Explore,
}

/// The model-based learner's settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ModelParams {
    /// Optimism: an exploring episode follows the plan of least `mean - beta * sd`.
    pub beta: f64,
    /// The stopping rule's tolerance, relative (the convergence tolerance of `experiment`, 0.5 %).
    pub tolerance: f64,
    /// Exploration stops once the posterior probability that the greedy plan is within the tolerance of the best
    /// reaches this.
    pub confidence: f64,
    /// Posterior draws per check of the stopping rule.
    pub samples: usize,
    pub after_stop: AfterStop,
    /// Prior relative spread of one pair's time around the twin's estimate shifted by its skill's offset (the
    /// hidden per-pair effects: docs/controller.md allows up to 10 % of a skill's nominal time).
    pub prior_spread: f64,
    /// Prior relative spread of a skill's offset from the twin's estimate, before the skill is measured.
    pub prior_offset_spread: f64,
    /// Prior relative standard deviation of one measurement (the learner estimates it from repeats).
    pub prior_noise: f64,
}

impl Default for ModelParams {
    fn default() -> ModelParams {
        ModelParams {
            beta: 1.0,
            tolerance: 0.005,
            confidence: 0.95,
            samples: 256,
            after_stop: AfterStop::Exploit,
            prior_spread: 0.03,
            prior_offset_spread: 0.05,
            prior_noise: 0.03,
        }
    }
}

impl ModelParams {
    pub fn check(&self) -> Result<(), crate::PlannerError> {
        let bad = |name: &str, value: f64, expected: &str| crate::PlannerError::InvalidParameter {
            name: format!("model {name}"),
            value,
            expected: expected.to_string(),
        };
        if !(self.beta.is_finite() && self.beta >= 0.0) {
            return Err(bad("beta", self.beta, "at least 0"));
        }
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(bad("tolerance", self.tolerance, "at least 0"));
        }
        if !(self.confidence > 0.0 && self.confidence <= 1.0) {
            return Err(bad("confidence", self.confidence, "in (0, 1]"));
        }
        if self.samples == 0 {
            return Err(bad("samples", 0.0, "at least 1"));
        }
        for (name, v) in [
            ("prior spread", self.prior_spread),
            ("prior offset spread", self.prior_offset_spread),
            ("prior noise", self.prior_noise),
        ] {
            if !(v.is_finite() && v > 0.0 && v < 1.0) {
                return Err(bad(name, v, "in (0, 1)"));
            }
        }
        Ok(())
    }
}

/// The index of the pair (skill after `last`) among `(parts + 1) * parts`: row 0 for the first skill (from home).
pub fn pair_index(parts: usize, last: Option<PartId>, skill: PartId) -> usize {
    last.map_or(0, |j| j.index() + 1) * parts + skill.index()
}

/// The twin's own estimate of every pair's duration, in seconds: what it computes from the cell alone (the
/// nominal time of the timing model in docs/controller.md), without the controller's hidden parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct DurationPrior {
    parts: usize,
    seconds: Vec<f64>,
}

impl DurationPrior {
    pub fn from_fn(parts: usize, estimate: impl Fn(Option<PartId>, PartId) -> f64) -> DurationPrior {
        let ids = || (0..parts).filter_map(|i| u8::try_from(i).ok()).map(PartId);
        let mut seconds = vec![0.0; (parts + 1) * parts];
        for last in std::iter::once(None).chain(ids().map(Some)) {
            for k in ids() {
                seconds[pair_index(parts, last, k)] = estimate(last, k);
            }
        }
        DurationPrior { parts, seconds }
    }

    pub fn get(&self, last: Option<PartId>, skill: PartId) -> f64 {
        self.by_index(pair_index(self.parts, last, skill))
    }

    /// The estimate of the pair of [`pair_index`] `pair`.
    pub fn by_index(&self, pair: usize) -> f64 {
        self.seconds.get(pair).copied().unwrap_or(0.0)
    }
}

/// Pseudo-count of the priors on the noise and on the spread: they weigh as much as this many measurements.
const PRIOR_WEIGHT: f64 = 4.0;

/// The posterior of every pair's expected duration, seconds, by [`pair_index`].
#[derive(Debug, Clone, PartialEq)]
pub struct Estimates {
    pub parts: usize,
    pub mean: Vec<f64>,
    pub sd: Vec<f64>,
    /// Measurements of each pair, over every state.
    pub measured: Vec<u64>,
    /// The estimated relative standard deviation of one measurement.
    pub noise: f64,
    /// The estimated relative spread of a pair around its skill's offset.
    pub spread: f64,
}

impl Estimates {
    /// The posterior from the shared measurements of `motion` in `timings`, with `prior` (the twin's estimate) or
    /// without (then the prior of a pair is the mean of its skill's other measured pairs, and a pair of a skill
    /// never measured costs nothing: the optimism of knowing nothing).
    pub fn new(
        timings: &TimingCache,
        motion: u64,
        parts: usize,
        prior: Option<&DurationPrior>,
        params: &ModelParams,
    ) -> Estimates {
        let n = (parts + 1) * parts;
        let skill_of = |p: usize| p % parts.max(1);
        let mut count = vec![0u64; n];
        let mut mean = vec![0.0; n];
        let mut m2 = vec![0.0; n];
        for ((last, k), w) in timings.shared_of(motion) {
            if k.index() >= parts || last.is_some_and(|j| j.index() >= parts) {
                continue;
            }
            let p = pair_index(parts, last, k);
            (count[p], mean[p], m2[p]) = (w.count, w.mean, w.m2);
        }
        // The noise, relative, pooled over the repeated pairs.
        let (mut ss, mut dof) = (PRIOR_WEIGHT * params.prior_noise.powi(2), PRIOR_WEIGHT);
        for p in 0..n {
            if count[p] >= 2 && mean[p] > 0.0 {
                ss += m2[p] / mean[p].powi(2);
                dof += (count[p] - 1) as f64;
            }
        }
        let noise = (ss / dof).sqrt();
        // Each measured pair's excess over its baseline (the twin's estimate, or nothing), summed per skill.
        let base = |p: usize| prior.map_or(0.0, |pr| pr.by_index(p));
        let measured: Vec<usize> = (0..n).filter(|&p| count[p] > 0).collect();
        let mut excess_sum = vec![0.0; parts];
        let mut pairs_of = vec![0usize; parts];
        for &p in &measured {
            excess_sum[skill_of(p)] += mean[p] - base(p);
            pairs_of[skill_of(p)] += 1;
        }
        // Globally: the relative excess over the twin's estimate (with a prior), or the mean time (without).
        let total_base: f64 = measured.iter().map(|&p| base(p)).sum();
        let total_mean: f64 = measured.iter().map(|&p| mean[p]).sum();
        let global = if prior.is_some() {
            if total_base > 0.0 { total_mean / total_base - 1.0 } else { 0.0 }
        } else if measured.is_empty() {
            0.0
        } else {
            total_mean / measured.len() as f64
        };
        // The scale a relative spread applies to.
        let scale = |p: usize, mu: f64| if prior.is_some() { base(p) } else { mu };
        // The spread of a pair around its skill's offset, from pairs of skills measured in at least two pairs.
        let (mut tt, mut tn) = (PRIOR_WEIGHT * params.prior_spread.powi(2), PRIOR_WEIGHT);
        for &p in &measured {
            let k = skill_of(p);
            let m = pairs_of[k];
            if m < 2 {
                continue;
            }
            let e = mean[p] - base(p);
            let others = (excess_sum[k] - e) / (m - 1) as f64;
            let s = scale(p, base(p) + others);
            if s <= 0.0 {
                continue;
            }
            let r = (e - others) / s;
            tt += r * r * (m - 1) as f64 / m as f64 - noise * noise / count[p] as f64;
            tn += 1.0;
        }
        let spread = (tt / tn).max(0.005f64.powi(2)).sqrt();
        let mut out_mean = vec![0.0; n];
        let mut out_sd = vec![0.0; n];
        for p in 0..n {
            let k = skill_of(p);
            let own = count[p] > 0;
            let (m, sum) =
                if own { (pairs_of[k] - 1, excess_sum[k] - (mean[p] - base(p))) } else { (pairs_of[k], excess_sum[k]) };
            // The prior of this pair, from the other pairs of its skill, else from every measured pair.
            let (mu0, var0) = if m > 0 {
                let mu = base(p) + sum / m as f64;
                (mu, (spread * scale(p, mu)).powi(2) * (1.0 + 1.0 / m as f64))
            } else if prior.is_some() {
                let mu = base(p) * (1.0 + global);
                (mu, (spread.powi(2) + params.prior_offset_spread.powi(2)) * base(p).powi(2))
            } else if measured.is_empty() {
                (0.0, 0.0)
            } else {
                (global, (params.prior_offset_spread * global).powi(2))
            };
            let (mu, var) = if own {
                let sigma2 = (noise * mean[p]).powi(2) / count[p] as f64;
                if var0 > 0.0 && sigma2 > 0.0 {
                    let precision = 1.0 / var0 + 1.0 / sigma2;
                    ((mu0 / var0 + mean[p] / sigma2) / precision, 1.0 / precision)
                } else {
                    (mean[p], sigma2)
                }
            } else {
                (mu0, var0)
            };
            out_mean[p] = mu.max(0.0);
            out_sd[p] = var.max(0.0).sqrt();
        }
        Estimates { parts, mean: out_mean, sd: out_sd, measured: count, noise, spread }
    }

    /// The optimistic cost of each pair: mean minus `beta` standard deviations, never below zero.
    pub fn optimistic(&self, beta: f64) -> Vec<f64> {
        self.mean.iter().zip(&self.sd).map(|(m, s)| (m - beta * s).max(0.0)).collect()
    }
}

/// One edge of the state graph: a skill from one node (state and last skill) to the next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Edge {
    pub to: u32,
    pub skill: PartId,
    /// The pair's [`pair_index`].
    pub pair: u32,
    /// Known to be feasible: vetted by the twin, or (without pre-training) done on the robot.
    pub known: bool,
}

/// The feasible part of phase 2's state space as far as the learner knows it: nodes (state, last skill) reachable
/// from the start, each with its possible skills in id order. Every edge adds one part, so the nodes in reverse
/// discovery order are a topological order, and a dynamic program over it is one pass.
#[derive(Debug, Clone, PartialEq)]
pub struct StateGraph {
    parts: usize,
    nodes: Vec<EtState>,
    /// Edges of node i: `edges[first[i]..first[i + 1]]`.
    first: Vec<usize>,
    edges: Vec<Edge>,
}

/// Node 0 is the start.
const START: usize = 0;
const NONE: usize = usize::MAX;

impl StateGraph {
    /// Explores from the start, breadth first, the edges `edges_of` gives for each node (skill, known feasible).
    pub fn build(parts: usize, mut edges_of: impl FnMut(EtState) -> Vec<(PartId, bool)>) -> StateGraph {
        let full = AssemblyState::full(parts);
        let mut nodes = vec![EtState::START];
        let mut index: BTreeMap<EtState, u32> = BTreeMap::from([(EtState::START, 0)]);
        let mut first = Vec::new();
        let mut edges = Vec::new();
        let mut i = 0;
        while i < nodes.len() {
            let at = nodes[i];
            first.push(edges.len());
            if at.state != full {
                for (k, known) in edges_of(at) {
                    let next = at.after(k);
                    let to = *index.entry(next).or_insert_with(|| {
                        nodes.push(next);
                        u32::try_from(nodes.len() - 1).unwrap_or(u32::MAX)
                    });
                    let pair = u32::try_from(pair_index(parts, at.last, k)).unwrap_or(u32::MAX);
                    edges.push(Edge { to, skill: k, pair, known });
                }
            }
            i += 1;
        }
        first.push(edges.len());
        StateGraph { parts, nodes, first, edges }
    }

    /// The graph of what the twin has vetted (skill and transit passed, not flagged): pre-training.
    pub fn vetted(ls: &LearningState) -> StateGraph {
        StateGraph::build(ls.parts(), |at| {
            unassembled(at.state, ls.parts()).filter(|&k| ls.vetted(at, k)).map(|k| (k, true)).collect()
        })
    }

    /// Without pre-training: every skill of an unassembled part that has not failed on the robot in that node;
    /// known where the robot has done it.
    pub fn belief(ls: &LearningState, failed: &BTreeSet<(EtState, PartId)>) -> StateGraph {
        let motion = ls.cell.motion_fingerprint;
        StateGraph::build(ls.parts(), |at| {
            unassembled(at.state, ls.parts())
                .filter(|&k| !failed.contains(&(at, k)))
                .map(|k| (k, ls.timings.get(motion, at.state, at.last, k).is_some()))
                .collect()
        })
    }

    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    pub fn edge_count(&self) -> usize {
        self.edges.len()
    }

    fn edges_of(&self, node: usize) -> &[Edge] {
        &self.edges[self.first[node]..self.first[node + 1]]
    }

    /// The least cost from every node to the full assembly with `cost(edge)` per edge (infinite: not usable), and
    /// the edge each node takes (the lowest skill id among equals). `value` and `choice` are reused buffers.
    pub fn solve(&self, cost: impl Fn(&Edge) -> f64, value: &mut Vec<f64>, choice: &mut Vec<usize>) {
        let full = AssemblyState::full(self.parts);
        value.clear();
        value.resize(self.nodes.len(), f64::INFINITY);
        choice.clear();
        choice.resize(self.nodes.len(), NONE);
        for i in (0..self.nodes.len()).rev() {
            if self.nodes[i].state == full {
                value[i] = 0.0;
                continue;
            }
            let base = self.first[i];
            for (j, e) in self.edges_of(i).iter().enumerate() {
                let v = cost(e) + value[e.to as usize];
                if v < value[i] {
                    value[i] = v;
                    choice[i] = base + j;
                }
            }
        }
    }

    /// The plan of least total cost from the start, and that cost; None if no complete plan is usable.
    pub fn best_plan(&self, cost: impl Fn(&Edge) -> f64) -> Option<(Vec<PartId>, f64)> {
        self.best_plan_from(EtState::START, cost)
    }

    /// The plan of least total cost from node `at` (a state the robot is in) to the full assembly.
    pub fn best_plan_from(&self, at: EtState, cost: impl Fn(&Edge) -> f64) -> Option<(Vec<PartId>, f64)> {
        let from = self.nodes.iter().position(|n| *n == at)?;
        let (mut value, mut choice) = (Vec::new(), Vec::new());
        self.solve(cost, &mut value, &mut choice);
        self.follow(from, &value, &choice)
    }

    fn follow(&self, from: usize, value: &[f64], choice: &[usize]) -> Option<(Vec<PartId>, f64)> {
        let total = *value.get(from)?;
        if !total.is_finite() {
            return None;
        }
        let mut plan = Vec::new();
        let mut node = from;
        while let Some(e) = choice.get(node).and_then(|&c| self.edges.get(c)) {
            plan.push(e.skill);
            node = e.to as usize;
        }
        Some((plan, total))
    }
}

/// The pair indices of a plan's steps, from the start.
pub fn plan_pairs(parts: usize, plan: &[PartId]) -> Vec<usize> {
    let mut last = None;
    plan.iter()
        .map(|&k| {
            let p = pair_index(parts, last, k);
            last = Some(k);
            p
        })
        .collect()
}

/// What the stopping rule found.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StopCheck {
    /// The share of posterior draws in which the plan is within the tolerance of the draw's best plan.
    pub p_within: f64,
    /// The mean over the draws of the plan's excess over the draw's best, percent: the learner's own estimate of
    /// its regret.
    pub expected_regret_pct: f64,
}

/// A standard normal draw (Box-Muller) from two uniform draws of `rng`.
fn standard_normal(rng: &mut SeededRng) -> f64 {
    let u1 = 1.0 - rng.unit();
    let u2 = rng.unit();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

/// The stopping rule's statistic, from the learner's own estimates only: up to `samples` draws of every pair's
/// time from the posterior (independent normals, never below 0); in each, the best plan over `graph` (every edge
/// usable: what is untried counts as possible) and the cost of `plan`.
///
/// With `confidence`, the draws end as soon as more than `(1 - confidence) * samples` of them have the plan
/// outside the tolerance: the rule cannot fire then, whatever the remaining draws say, and the figures are those
/// of the draws made. Without, all `samples` are drawn.
pub fn stop_check(
    graph: &StateGraph,
    estimates: &Estimates,
    plan: &[PartId],
    tolerance: f64,
    samples: usize,
    confidence: Option<f64>,
    rng: &mut SeededRng,
) -> StopCheck {
    let pairs = plan_pairs(estimates.parts, plan);
    let mut draw = vec![0.0; estimates.mean.len()];
    let (mut value, mut choice) = (Vec::new(), Vec::new());
    let (mut within, mut regret) = (0usize, 0.0);
    let allowed_misses = confidence.map_or(f64::INFINITY, |c| (1.0 - c) * samples as f64);
    let mut drawn = 0usize;
    while drawn < samples {
        drawn += 1;
        for (p, d) in draw.iter_mut().enumerate() {
            *d = (estimates.mean[p] + estimates.sd[p] * standard_normal(rng)).max(0.0);
        }
        graph.solve(|e: &Edge| draw[e.pair as usize], &mut value, &mut choice);
        let best = value.get(START).copied().unwrap_or(f64::INFINITY);
        let cost: f64 = pairs.iter().map(|&p| draw[p]).sum();
        if cost <= best * (1.0 + tolerance) + 1e-9 {
            within += 1;
        }
        if best.is_finite() && best > 0.0 {
            regret += (cost - best) / best;
        }
        if (drawn - within) as f64 > allowed_misses {
            break;
        }
    }
    let n = drawn.max(1) as f64;
    StopCheck { p_within: within as f64 / n, expected_regret_pct: 100.0 * regret / n }
}

/// Phase 1 of the model strategy: the twin's complete map, in twin episodes.
#[derive(Debug, Clone, Default)]
pub struct TwinMap {
    /// Nodes below which everything is known.
    done: BTreeSet<EtState>,
}

impl TwinMap {
    /// Whether nothing reachable from the start is unknown. Asks nothing of the twin.
    pub fn is_complete(&mut self, ls: &LearningState) -> bool {
        self.is_done(ls, EtState::START, &mut BTreeMap::new())
    }

    /// One twin episode: from the start, evaluate every skill of the state (and the transit from the last skill
    /// into each feasible one) where that is not known yet, then walk on by a feasible skill to a node below which
    /// something is unknown, chosen at random; until the full assembly, or a node with nothing unknown below it
    /// (a dead end the twin has now mapped, or a known part of the map). Failures are the impossible skills and
    /// transits evaluated; valid means the walk reached the full assembly.
    pub fn episode(&mut self, ls: &mut LearningState, twin: &mut dyn TwinEvaluator) -> TwinEpisode {
        let full = ls.cell.full();
        let mut at = EtState::START;
        let mut ep = TwinEpisode { failures: 0, valid: false, steps: 0, et_updates: 0 };
        ls.counters.twin_episodes += 1;
        loop {
            if at.state == full {
                ep.valid = true;
                break;
            }
            let mut feasible = Vec::new();
            for k in unassembled(at.state, ls.parts()) {
                let new = ls.known_skill(at.state, k).is_none();
                let ok = ls.skill(twin, at.state, k).is_success();
                if new && !ok {
                    ep.failures += 1;
                }
                if !ok || ls.flags.is_flagged(at.state, k) {
                    continue;
                }
                let new = ls.known_transit(at.state, at.last, k).is_none();
                let ok = ls.transit(twin, at.state, at.last, k).is_success();
                if new && !ok {
                    ep.failures += 1;
                }
                if ok {
                    feasible.push(k);
                }
            }
            let mut memo = BTreeMap::new();
            // The last skill completes the assembly even where nothing is left to learn.
            let open: Vec<PartId> = feasible
                .into_iter()
                .filter(|&k| at.after(k).state == full || !self.is_done(ls, at.after(k), &mut memo))
                .collect();
            let Some(k) = ls.rng.choose(&open) else {
                self.done.insert(at);
                break;
            };
            ep.steps += 1;
            at = at.after(k);
        }
        ep
    }

    fn is_done(&mut self, ls: &LearningState, at: EtState, memo: &mut BTreeMap<EtState, bool>) -> bool {
        if at.state == ls.cell.full() || self.done.contains(&at) {
            return true;
        }
        if let Some(&known) = memo.get(&at) {
            return known;
        }
        let mut done = true;
        for k in unassembled(at.state, ls.parts()) {
            match ls.known_skill(at.state, k) {
                None => done = false,
                Some(o) if !o.is_success() || ls.flags.is_flagged(at.state, k) => {}
                Some(_) => match ls.known_transit(at.state, at.last, k) {
                    None => done = false,
                    Some(Outcome::Success) => done = done && self.is_done(ls, at.after(k), memo),
                    Some(_) => {}
                },
            }
            if !done {
                break;
            }
        }
        if done {
            self.done.insert(at);
        }
        memo.insert(at, done);
        done
    }
}

/// What the learner concluded after a physical episode.
#[derive(Debug, Clone, PartialEq)]
pub struct Review {
    /// The plan of least posterior-mean time through what is known to be feasible.
    pub greedy: Option<Vec<PartId>>,
    /// Its posterior-mean total time.
    pub estimated_s: Option<f64>,
    /// The stopping rule's statistic, while the learner was still exploring.
    pub check: Option<StopCheck>,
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

    /// The plan of least posterior-mean time through what is known to be feasible, and that time.
    pub fn greedy_plan(&mut self, ls: &LearningState) -> Option<(Vec<PartId>, f64)> {
        let est = self.estimates(ls);
        let graph = self.graph(ls);
        graph.best_plan(|e: &Edge| if e.known { est.mean[e.pair as usize] } else { f64::INFINITY })
    }

    /// The plan the next episode follows: optimistic while exploring, greedy after the stop in exploit mode.
    pub fn next_plan(&mut self, ls: &LearningState) -> Option<Vec<PartId>> {
        self.next_plan_from(ls, EtState::START)
    }

    /// The same from `at`, a state the robot is in (after an operator's flag changed the plan mid-episode).
    pub fn next_plan_from(&mut self, ls: &LearningState, at: EtState) -> Option<Vec<PartId>> {
        let est = self.estimates(ls);
        let exploring = self.exploring();
        let optimistic = est.optimistic(self.params.beta);
        let graph = self.graph(ls);
        if exploring {
            graph.best_plan_from(at, |e: &Edge| optimistic[e.pair as usize]).map(|(p, _)| p)
        } else {
            graph
                .best_plan_from(at, |e: &Edge| if e.known { est.mean[e.pair as usize] } else { f64::INFINITY })
                .map(|(p, _)| p)
        }
    }

    /// One assembly on the robot, following [`Self::next_plan`]. Measured times go to the timing cache (exact and,
    /// through it, shared); a failure ends the episode: with pre-training the skill is flagged (the reality gap,
    /// as the paper's operator does), without it the learner remembers it failed there.
    pub fn episode(&mut self, ls: &mut LearningState, robot: &mut dyn PhysicalTwin) -> PhysicalEpisode {
        ls.counters.physical_episodes += 1;
        let mut ep = PhysicalEpisode::default();
        for change in robot.operator_flags() {
            change.apply(ls);
        }
        let Some(plan) = self.next_plan(ls) else {
            ep.stuck = true;
            return ep;
        };
        let motion = ls.cell.motion_fingerprint;
        let mut at = EtState::START;
        let mut plan: std::collections::VecDeque<PartId> = plan.into();
        while let Some(mut k) = plan.pop_front() {
            for change in robot.operator_flags() {
                change.apply(ls);
            }
            if ls.flags.is_flagged(at.state, k) {
                // Flagged while the episode ran: plan again from where the product is, without the pair, so the
                // assembly goes on; only when no way on is left does the episode end (the operator resets the cell).
                match self.next_plan_from(ls, at) {
                    Some(rest) if !rest.is_empty() => {
                        plan = rest.into();
                        k = plan.pop_front().unwrap_or(k);
                    }
                    _ => {
                        ep.interrupted = true;
                        return ep;
                    }
                }
            }
            let unvetted = !ls.vetted(at, k);
            let step =
                |duration_s, failed| Step { state: at.state, last: at.last, skill: k, duration_s, unvetted, failed };
            match robot.execute(at.state, at.last, k) {
                Execution::Completed { duration_s } => {
                    ls.timings.record(motion, at.state, at.last, k, duration_s);
                    ep.steps.push(step(Some(duration_s), false));
                    ep.total_time_s += duration_s;
                    ep.reward -= duration_s;
                    at = at.after(k);
                }
                Execution::Failed { .. } => {
                    ep.steps.push(step(None, true));
                    ep.failed += 1;
                    ep.reward -= ls.params.mistake_weight;
                    if self.pretrained {
                        ls.flag_fail(at.state, k);
                    } else {
                        if self.failed.insert((at, k)) {
                            self.failed_stamp = Stamp::fresh();
                        }
                    }
                    return ep;
                }
                Execution::Interrupted { .. } => {
                    ep.steps.push(step(None, false));
                    ep.interrupted = true;
                    return ep;
                }
            }
        }
        ep.completed = at.state == ls.cell.full();
        ep
    }

    /// After physical episode `episode`: the greedy plan, and while exploring the stopping rule, which stops
    /// exploration once it reaches the confidence. With pre-training the rule waits for the twin's map to be
    /// complete (`map_complete`): over a partial map, its confidence would say nothing of the states not mapped.
    pub fn review(&mut self, ls: &mut LearningState, episode: u64, map_complete: bool) -> Review {
        let est = self.estimates(ls);
        let greedy = {
            let graph = self.graph(ls);
            graph.best_plan(|e: &Edge| if e.known { est.mean[e.pair as usize] } else { f64::INFINITY })
        };
        let mut check = None;
        if self.stopped_at.is_none()
            && (map_complete || !self.pretrained)
            && let Some((plan, _)) = &greedy
        {
            let p = self.params;
            let c = stop_check(self.graph(ls), &est, plan, p.tolerance, p.samples, Some(p.confidence), &mut ls.rng);
            if c.p_within >= p.confidence {
                self.stopped_at = Some(episode);
            }
            check = Some(c);
        }
        let (greedy, estimated_s) = greedy.map_or((None, None), |(p, t)| (Some(p), Some(t)));
        Review { greedy, estimated_s, check }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::learning::tests::{FP, tiny_state, tiny_world};
    use crate::twin::ReplayTwin;

    const P0: PartId = PartId(0);
    const P1: PartId = PartId(1);
    const P2: PartId = PartId(2);

    /// The tiny world's graph: part 0 first, then 1 and 2 in either order.
    fn tiny_graph() -> StateGraph {
        StateGraph::build(3, |at| match at.state.0 {
            0b000 => vec![(P0, true)],
            0b001 => vec![(P1, true), (P2, true)],
            0b011 => vec![(P2, true)],
            0b101 => vec![(P1, true)],
            _ => vec![],
        })
    }

    /// Estimates with the given means and standard deviations per pair (others free and certain).
    fn estimates(pairs: &[(Option<PartId>, PartId, f64, f64)]) -> Estimates {
        let n = 4 * 3;
        let mut e = Estimates {
            parts: 3,
            mean: vec![0.0; n],
            sd: vec![0.0; n],
            measured: vec![0; n],
            noise: 0.02,
            spread: 0.03,
        };
        for &(last, k, m, s) in pairs {
            let p = pair_index(3, last, k);
            e.mean[p] = m;
            e.sd[p] = s;
        }
        e
    }

    #[test]
    fn the_cached_graph_follows_a_flag_cleared_and_another_set_in_its_place() {
        let world = tiny_world();
        let mut ls = crate::learning::tests::learned(&world);
        let mut twin = ReplayTwin::new(&world, FP);
        for (state, last, k) in [
            (0b000, None, P0),
            (0b001, Some(P0), P1),
            (0b001, Some(P0), P2),
            (0b011, Some(P1), P2),
            (0b101, Some(P2), P1),
        ] {
            assert!(ls.transit(&mut twin, AssemblyState(state), last, k).is_success());
        }
        let mut learner = ModelLearner::new(ModelParams::default(), None, true);
        let s0 = AssemblyState(0b001);
        // Flag A: 2 after 0 fails on the robot, so the only way is 0, 1, 2.
        assert!(ls.flag_fail(s0, P2));
        assert_eq!(learner.greedy_plan(&ls).map(|p| p.0), Some(vec![P0, P1, P2]));
        // Clear A, flag B (1 after 0): as many flags as before, and the only way is now 0, 2, 1. A graph cached by
        // counts still routed through B here.
        assert!(ls.flag_clear(s0, P2));
        assert!(ls.flag_fail(s0, P1));
        assert_eq!(learner.greedy_plan(&ls).map(|p| p.0), Some(vec![P0, P2, P1]));
        assert_eq!(learner.greedy_plan(&ls).map(|p| p.0), Some(vec![P0, P2, P1]), "and cached, it stays right");
    }

    #[test]
    fn the_dynamic_program_finds_the_cheapest_order_on_the_estimates() {
        let g = tiny_graph();
        // 0, 1, 2 costs 1 + 5 + 1 = 7; 0, 2, 1 costs 1 + 2 + 4.5 = 7.5.
        let est = estimates(&[
            (None, P0, 1.0, 0.0),
            (Some(P0), P1, 5.0, 0.0),
            (Some(P0), P2, 2.0, 3.0),
            (Some(P1), P2, 1.0, 0.0),
            (Some(P2), P1, 4.5, 0.0),
        ]);
        let (plan, cost) = g.best_plan(|e: &Edge| est.mean[e.pair as usize]).unwrap();
        assert_eq!(plan, vec![P0, P1, P2]);
        assert!((cost - 7.0).abs() < 1e-12);
        // Optimism: the uncertain pair (2 after 0) looks 3 s cheaper at beta = 1, and the other order wins.
        let optimistic = est.optimistic(1.0);
        let (plan, cost) = g.best_plan(|e: &Edge| optimistic[e.pair as usize]).unwrap();
        assert_eq!(plan, vec![P0, P2, P1]);
        assert!((cost - 5.5).abs() < 1e-12);
        // An unusable edge is never taken; without any usable completion there is no plan.
        let banned = pair_index(3, Some(P0), P1) as u32;
        let (plan, _) = g.best_plan(|e: &Edge| if e.pair == banned { f64::INFINITY } else { 1.0 }).unwrap();
        assert_eq!(plan, vec![P0, P2, P1]);
        assert_eq!(g.best_plan(|_: &Edge| f64::INFINITY), None);
        assert_eq!(plan_pairs(3, &[P0, P2, P1]), vec![0, 3 + 2, 3 * 3 + 1]);
    }

    #[test]
    fn the_stopping_rule_waits_for_the_evidence() {
        let g = tiny_graph();
        let mut rng = SeededRng::from_seed(5);
        // The two orders differ by 0.5 s in 7: far beyond 0.5 % if the estimates are sure.
        let sure = estimates(&[
            (None, P0, 1.0, 0.01),
            (Some(P0), P1, 5.0, 0.01),
            (Some(P0), P2, 2.5, 0.01),
            (Some(P1), P2, 1.0, 0.01),
            (Some(P2), P1, 4.0, 0.01),
        ]);
        let c = stop_check(&g, &sure, &[P0, P1, P2], 0.005, 200, None, &mut rng);
        assert!(c.p_within > 0.99, "{c:?}");
        assert!(c.expected_regret_pct < 0.01);
        // The wrong plan: certainly 0.5 s worse.
        let c = stop_check(&g, &sure, &[P0, P2, P1], 0.005, 200, None, &mut rng);
        assert!(c.p_within < 0.01, "{c:?}");
        assert!((c.expected_regret_pct - 100.0 * 0.5 / 7.0).abs() < 0.1);
        // The same means, but the pair that decides (2 after 0) barely known: the rule cannot stop yet.
        let unsure = estimates(&[
            (None, P0, 1.0, 0.01),
            (Some(P0), P1, 5.0, 0.01),
            (Some(P0), P2, 2.5, 1.0),
            (Some(P1), P2, 1.0, 0.01),
            (Some(P2), P1, 4.0, 0.01),
        ]);
        let c = stop_check(&g, &unsure, &[P0, P1, P2], 0.005, 400, None, &mut rng);
        assert!(c.p_within > 0.5 && c.p_within < 0.8, "{c:?}");
    }

    #[test]
    fn estimates_start_from_the_twin_and_follow_the_measurements() {
        let mut ls = tiny_state(1);
        // The twin says 10 s for everything after home and 4 s otherwise; the robot is 10 % slower on part 0.
        let prior = DurationPrior::from_fn(3, |last, _| if last.is_none() { 10.0 } else { 4.0 });
        let params = ModelParams::default();
        let fresh = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
        assert_eq!(fresh.mean[pair_index(3, None, P1)], 10.0);
        assert_eq!(fresh.mean[pair_index(3, Some(P2), P1)], 4.0);
        assert!(fresh.sd[pair_index(3, Some(P2), P1)] > 0.1);
        for _ in 0..3 {
            ls.timings.record(1, AssemblyState::EMPTY, None, P0, 11.0);
        }
        ls.timings.record(1, AssemblyState(0b110), Some(P1), P0, 4.4);
        let est = Estimates::new(&ls.timings, 1, 3, Some(&prior), &params);
        // Measured: close to the measurement. Unmeasured pairs of part 0 inherit its offset; others the global one.
        assert!((est.mean[pair_index(3, None, P0)] - 11.0).abs() < 0.2, "{est:?}");
        let unmeasured = est.mean[pair_index(3, Some(P2), P0)];
        assert!(unmeasured > 4.3 && unmeasured < 5.6, "{unmeasured}");
        assert!(est.sd[pair_index(3, None, P0)] < fresh.sd[pair_index(3, None, P0)]);
        assert!(est.mean[pair_index(3, Some(P0), P1)] > 4.0);
        assert_eq!(est.measured[pair_index(3, None, P0)], 3);
        // Without a twin: a measured pair is mostly its measurement, a skill never measured gets the mean of
        // every measured pair; with nothing measured at all, everything is free.
        let bare = Estimates::new(&ls.timings, 1, 3, None, &params);
        let m = bare.mean[pair_index(3, None, P0)];
        assert!(m > 10.0 && m <= 11.0 + 1e-9, "{m}");
        assert!((bare.mean[pair_index(3, None, P1)] - 7.7).abs() < 1e-9);
        let nothing = Estimates::new(&TimingCache::default(), 1, 3, None, &params);
        assert!(nothing.mean.iter().chain(&nothing.sd).all(|&x| x == 0.0));
    }

    /// A noise-free robot: skill k takes 10 + k seconds, and part 1 right after part 0 one second more (a
    /// joint-space effect the twin cannot see).
    struct Robot;

    impl PhysicalTwin for Robot {
        fn execute(&mut self, _: AssemblyState, last: Option<PartId>, skill: PartId) -> Execution {
            let slow = if last == Some(P0) && skill == P1 { 1.0 } else { 0.0 };
            Execution::Completed { duration_s: 10.0 + f64::from(skill.0) + slow }
        }
    }

    /// Learns the tiny world with the twin's estimate 10 + k for every pair: both orders tie for the twin (34 s
    /// against 33 s on the robot: 0, 2, 1 is faster). Returns each episode's plan, the greedy plan after it, and
    /// the episode after which the rule fired.
    type Learned = (Vec<Vec<PartId>>, Vec<Option<Vec<PartId>>>, Option<u64>);

    fn learn_tiny(seed: u64) -> Learned {
        let world = tiny_world();
        let mut ls = tiny_state(seed);
        let mut twin = ReplayTwin::new(&world, FP);
        let mut map = TwinMap::default();
        while !map.is_complete(&ls) {
            map.episode(&mut ls, &mut twin);
        }
        let prior = DurationPrior::from_fn(3, |_, k| 10.0 + f64::from(k.0));
        let mut learner = ModelLearner::new(ModelParams::default(), Some(prior), true);
        // The twin's own plan: the tie goes to the lowest id.
        assert_eq!(learner.greedy_plan(&ls).map(|(p, _)| p), Some(vec![P0, P1, P2]));
        let (mut plans, mut greedy) = (Vec::new(), Vec::new());
        for e in 1..=30 {
            let ep = learner.episode(&mut ls, &mut Robot);
            assert!(ep.completed && ep.steps.iter().all(|s| !s.unvetted && !s.failed));
            plans.push(ep.steps.iter().map(|s| s.skill).collect());
            greedy.push(learner.review(&mut ls, e, true).greedy);
        }
        (plans, greedy, learner.stopped_at)
    }

    #[test]
    fn the_learner_measures_what_could_be_better_stops_and_then_exploits() {
        let (plans, greedy, stopped) = learn_tiny(4);
        // The twin's plan first: its pair of part 1 after part 0 is slow, so optimism tries the other order, whose
        // pairs are still unmeasured, and keeps it.
        assert_eq!(plans[0], vec![P0, P1, P2]);
        assert_eq!(plans[1], vec![P0, P2, P1]);
        assert!(greedy[1..].iter().all(|g| g.as_deref() == Some(&[P0, P2, P1][..])), "{greedy:?}");
        let stopped = stopped.unwrap_or_else(|| panic!("the rule never fired: {greedy:?}"));
        assert!(stopped < 30);
        // Exploit-only after the stop: the greedy plan every time.
        assert!(plans[stopped as usize..].iter().all(|p| p == &[P0, P2, P1]));
        // A function of its seed.
        assert_eq!(learn_tiny(4), (plans, greedy, Some(stopped)));
    }

    #[test]
    fn the_stopping_rule_stops_drawing_once_it_cannot_fire() {
        let g = tiny_graph();
        let est = estimates(&[
            (None, P0, 1.0, 0.01),
            (Some(P0), P1, 5.0, 0.01),
            (Some(P0), P2, 2.5, 0.01),
            (Some(P1), P2, 1.0, 0.01),
            (Some(P2), P1, 4.0, 0.01),
        ]);
        let (mut a, mut b) = (SeededRng::from_seed(9), SeededRng::from_seed(9));
        let all = stop_check(&g, &est, &[P0, P2, P1], 0.005, 200, None, &mut a);
        let early = stop_check(&g, &est, &[P0, P2, P1], 0.005, 200, Some(0.95), &mut b);
        assert_eq!((all.p_within, early.p_within), (0.0, 0.0));
        // Eleven draws outside the tolerance are more than 5 % of 200 may be: the rule has its answer.
        assert!(b.position() < a.position() / 10, "{} {}", b.position(), a.position());
    }

    #[test]
    fn the_map_is_complete_after_a_few_twin_episodes_and_evaluates_everything_once() {
        let world = tiny_world();
        let mut ls = tiny_state(2);
        let mut twin = ReplayTwin::new(&world, FP);
        let mut map = TwinMap::default();
        let mut episodes = Vec::new();
        while !map.is_complete(&ls) {
            episodes.push(map.episode(&mut ls, &mut twin));
            assert!(episodes.len() < 10);
        }
        // Every skill once, and the transits from each skill that can have come last (5 of the world's 7).
        assert_eq!(twin.skill_requests, world.skill_count());
        assert_eq!(twin.transit_requests, 5);
        assert_eq!(ls.counters.transit_evaluations, 5);
        assert_eq!(episodes.iter().map(|e| e.failures).sum::<u32>(), 2);
        assert!(episodes[0].valid, "{episodes:?}");
        // Both orders of the tiny world, one per episode.
        assert_eq!(episodes.len(), 2);
    }
}
