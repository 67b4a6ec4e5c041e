//! The truth about one cell, which every learning figure is measured against: the twin's answer for every
//! reachable (state, skill) and transit, and the fastest plan under the true expected times.
//!
//! Two ways to it, one meaning. Up to [`SMALL_CELL_PARTS`] parts, [`Truth::build`] walks every reachable state,
//! and the exact dynamic program gives the fastest, the slowest and the best γ-discounted plan. Beyond, a cell has
//! too many states to walk: [`keyed_truth`] starts from the twin's map by keys (the reachable keys of every skill,
//! and of every transit where the groups' states were few enough to keep) and asks the twin for any other key the
//! moment a search, a learner or the robot needs it ([`World`]), so that no limit of the map makes a state look
//! impossible; the best-first search of `planner::search` proves the fastest plan without enumerating a state. The
//! slowest and the discounted plan, which only the small cells' figures use, are not computed there.

use std::collections::BTreeSet;
use std::sync::Arc;

use controller_sim::TimingModel;
use ipc_types::{AssemblyState, PartId};
use planner::agents::PhysicalEpisode;
use planner::caches::{Evaluated, EvaluationCache};
use planner::learning::CellKey;
use planner::optimum::{Optimum, Plan, solve_supplied, step_costs};
use planner::search::{Costs, SearchLimits, Searched, best_plan_over_known};
use planner::supply::Supply;
use planner::tables::{EtState, unassembled};
use planner::twin::{Answered, TwinEvaluator};
use twin_sim::Twin;
use twin_sim::key_map::{Limits, TransitWalk};

use crate::world::World;

/// The most parts for which the truth walks every state and solves the dynamic program.
pub const SMALL_CELL_PARTS: usize = planner::search::STATE_WALK_PARTS;

/// Which states lie on complete sequences, where the truth walked them all.
#[derive(Debug, Clone)]
pub struct Walked {
    /// States reachable from the empty one through successful skills (the empty and the full one included).
    pub reachable: BTreeSet<AssemblyState>,
    /// Reachable states that lie on a complete sequence (the dead ends are the others, the full one aside).
    pub on_complete_path: BTreeSet<AssemblyState>,
}

/// The truth about one cell.
#[derive(Debug, Clone)]
pub struct Truth<'t> {
    pub cell: CellKey,
    /// The twin's answers, by key: every reachable pair and transit, recorded or asked when first needed.
    pub world: Arc<World<'t>>,
    /// Every reachable state, on small cells; None where the truth was searched, not walked.
    pub walked: Option<Walked>,
    /// Fastest, slowest and best-discounted plans under the true expected times, with phase 2's γ (only the
    /// fastest where the truth was searched).
    pub optimum: Optimum,
    /// How the search proved the fastest plan, where it did.
    pub search: Option<Searched>,
    /// When each part is in its kit: the fastest plan, every plan's expected time and so every regret are by
    /// completion time, waits included ([`Truth::with_supply`]; none by default).
    pub supply: Supply,
}

impl Truth<'static> {
    /// Explores every reachable state layer by layer, taking results from `known` where it has them and asking
    /// `twin` for the rest (each key once), then solves the optimum with `timing`'s true expected times.
    pub fn build(
        cell: CellKey,
        known: EvaluationCache,
        twin: &mut dyn TwinEvaluator<Stop = std::convert::Infallible>,
        timing: &TimingModel,
        gamma: f64,
    ) -> Truth<'static> {
        let fp = cell.fingerprint;
        let mut results = known;
        let mut reachable = BTreeSet::from([AssemblyState::EMPTY]);
        let mut layer = vec![AssemblyState::EMPTY];
        while !layer.is_empty() {
            let mut next = BTreeSet::new();
            for &state in &layer {
                // The skills that can have been the last one into `state`.
                let lasts: Vec<Option<PartId>> = if state == AssemblyState::EMPTY {
                    vec![None]
                } else {
                    state
                        .parts()
                        .filter(|&j| {
                            let before = state.without(j);
                            results.skill(fp, before, j).is_some_and(|e| e.outcome.is_success())
                        })
                        .map(Some)
                        .collect()
                };
                for k in unassembled(state, cell.parts) {
                    if results.skill(fp, state, k).is_none() {
                        let result = twin.evaluate_skill(state, k).answered();
                        results.insert_skill(fp, state, k, result);
                    }
                    if !results.skill(fp, state, k).is_some_and(|e| e.outcome.is_success()) {
                        continue;
                    }
                    next.insert(state.with(k));
                    for &last in &lasts {
                        if results.transit(fp, state, last, k).is_none() {
                            let result = twin.evaluate_transit(state, last, k).answered();
                            results.insert_transit(fp, state, last, k, result);
                        }
                    }
                }
            }
            reachable.extend(next.iter().copied());
            layer = next.into_iter().collect();
        }
        let full = cell.full();
        let mut on_complete_path = BTreeSet::new();
        let mut by_size: Vec<AssemblyState> = reachable.iter().copied().collect();
        by_size.sort_by_key(|s| std::cmp::Reverse(s.count()));
        for state in by_size {
            let completes = state == full
                || unassembled(state, cell.parts).any(|k| {
                    results.skill(fp, state, k).is_some_and(|e| e.outcome.is_success())
                        && on_complete_path.contains(&state.with(k))
                });
            if completes {
                on_complete_path.insert(state);
            }
        }
        let walked = Some(Walked { reachable, on_complete_path });
        let world = Arc::new(World::recorded(fp, results, true));
        let mut truth =
            Truth { cell, world, walked, optimum: Optimum::none(gamma), search: None, supply: Supply::none() };
        truth.optimum = truth.solve(timing, gamma, &BTreeSet::new());
        truth
    }

    /// The truth over recorded answers that hold by key for every reachable state (the twin's map by keys, whole):
    /// the fastest plan proven by the search, within `limits`.
    pub fn searched(
        cell: CellKey,
        results: EvaluationCache,
        timing: &TimingModel,
        gamma: f64,
        limits: SearchLimits,
    ) -> Truth<'static> {
        let world = Arc::new(World::recorded(cell.fingerprint, results, true));
        Truth::searched_in(cell, world, timing, gamma, limits)
    }
}

impl<'t> Truth<'t> {
    /// The truth over `world`: the fastest plan proven by the search, within `limits`.
    pub fn searched_in(
        cell: CellKey,
        world: Arc<World<'t>>,
        timing: &TimingModel,
        gamma: f64,
        limits: SearchLimits,
    ) -> Truth<'t> {
        let mut truth =
            Truth { cell, world, walked: None, optimum: Optimum::none(gamma), search: None, supply: Supply::none() };
        let found = truth.search_from(EtState::START, timing, &BTreeSet::new(), limits);
        truth.optimum.fastest = found.plan.clone().map(|(skills, cost)| Plan { skills, cost });
        truth.search = Some(found);
        truth
    }

    /// The same truth where skills wait for their parts as `supply` says: the fastest (and, walked, the slowest)
    /// plan by completion time, solved or searched again. Without any late part, the truth as it was.
    #[must_use]
    pub fn with_supply(self, supply: Supply, timing: &TimingModel) -> Truth<'t> {
        if !supply.waits() {
            return self;
        }
        let mut truth = Truth { supply, ..self };
        match truth.walked {
            Some(_) => truth.optimum = truth.solve(timing, truth.optimum.gamma, &BTreeSet::new()),
            None => {
                let found = truth.search_from(EtState::START, timing, &BTreeSet::new(), SearchLimits::default());
                truth.optimum.fastest = found.plan.clone().map(|(skills, cost)| Plan { skills, cost });
                truth.search = Some(found);
            }
        }
        truth
    }

    /// The skills that may be taken at `at` in this world, except `excluded` (state, skill) pairs.
    fn steps(&self, at: EtState, excluded: &BTreeSet<(AssemblyState, PartId)>) -> Vec<PartId> {
        let fp = self.cell.fingerprint;
        let (parts, absent_fails) = (self.cell.parts, self.absent_fails());
        unassembled(at.state, parts)
            .filter(|&k| !excluded.contains(&(at.state, k)) && self.world.passes(at, k))
            .filter(|&k| {
                self.walked.is_some() || self.world.read(|a| a.leaves_a_way(fp, at.state, k, parts, absent_fails))
            })
            .collect()
    }

    /// Whether a skill key the answers lack counts as a failure in the rules: where every reachable one is
    /// recorded (a walk, or a map whose skills were all answered), a missing one is never reached.
    fn absent_fails(&self) -> bool {
        self.walked.is_none() && self.world.skills_complete()
    }

    fn solve(&self, timing: &TimingModel, gamma: f64, excluded: &BTreeSet<(AssemblyState, PartId)>) -> Optimum {
        solve_supplied(self.cell.parts, gamma, &self.supply, &mut |at: EtState| {
            self.steps(at, excluded).into_iter().map(|k| (k, timing.expected(at.last, k))).collect()
        })
    }

    fn search_from(
        &self,
        from: EtState,
        timing: &TimingModel,
        excluded: &BTreeSet<(AssemblyState, PartId)>,
        limits: SearchLimits,
    ) -> Searched {
        let cost = |last: Option<PartId>, k: PartId| timing.expected(last, k);
        let costs = self.costs(&cost);
        best_plan_over_known(self.cell.parts, from, &costs, &mut |at| self.steps(at, excluded), limits)
    }

    /// The search's costs under `cost`, without the pairs the answers' rules leave out of every plan.
    fn costs(&self, cost: &dyn Fn(Option<PartId>, PartId) -> f64) -> Costs {
        let fp = self.cell.fingerprint;
        let absent_fails = self.absent_fails();
        let costs =
            self.world.read(|a| Costs::ruled(self.cell.parts, cost, &|j, k| a.may_follow(fp, j, k, absent_fails)));
        costs.with_supply(&self.supply)
    }

    /// The least-cost complete plan in this world under other pair costs (the twin's own estimate, say), proven
    /// by the search.
    pub fn best_under(&self, cost: &dyn Fn(Option<PartId>, PartId) -> f64) -> Option<(Vec<PartId>, f64)> {
        let costs = self.costs(cost);
        let none = BTreeSet::new();
        best_plan_over_known(
            self.cell.parts,
            EtState::START,
            &costs,
            &mut |at| self.steps(at, &none),
            SearchLimits::default(),
        )
        .plan
    }

    /// The same truth with the optimum of another discount (the fastest and slowest plans do not change); a
    /// searched truth has no discounted plan to change.
    #[must_use]
    pub fn with_gamma(&self, timing: &TimingModel, gamma: f64) -> Truth<'t> {
        match self.walked {
            Some(_) => Truth { optimum: self.solve(timing, gamma, &BTreeSet::new()), ..self.clone() },
            None => Truth { optimum: Optimum { gamma, ..self.optimum.clone() }, ..self.clone() },
        }
    }

    /// The fastest plan that avoids `excluded` (state, skill) pairs: the best a cell can still do once operators (or
    /// the learning) flagged them.
    pub fn fastest_without(&self, timing: &TimingModel, excluded: &BTreeSet<(AssemblyState, PartId)>) -> Option<Plan> {
        match self.walked {
            Some(_) => self.solve(timing, self.optimum.gamma, excluded).fastest,
            None => {
                let found = self.search_from(EtState::START, timing, excluded, SearchLimits::default());
                found.plan.map(|(skills, cost)| Plan { skills, cost })
            }
        }
    }

    /// Whether a complete sequence leads on from `at` (a step into a state from which none does enters a dead
    /// end). Walked: the state is on a complete path. Searched: the search finds a completion (a search stopped by
    /// its limit without one counts as a completion not ruled out).
    pub fn completes(&self, timing: &TimingModel, at: EtState) -> bool {
        match &self.walked {
            Some(w) => w.on_complete_path.contains(&at.assembled()),
            None => {
                let limits = SearchLimits { expansions: 20_000, ..SearchLimits::default() };
                let found = self.search_from(at, timing, &BTreeSet::new(), limits);
                found.plan.is_some() || !found.proven
            }
        }
    }

    /// Whether `episode` completed a skill into a state from which no completion is left: a dead end the learner
    /// walked into (the one definition behind every `dead_ends_entered`).
    pub fn entered_dead_end(&self, timing: &TimingModel, episode: &PhysicalEpisode) -> bool {
        episode.steps.iter().any(|s| {
            s.duration_s.is_some() && !self.completes(timing, EtState { state: s.state, last: s.last }.after(s.skill))
        })
    }

    /// The true expected time of `plan` on the simulated controller, when it is a feasible complete plan here:
    /// its completion time, the waits for parts included.
    pub fn expected_time(&self, timing: &TimingModel, plan: &[PartId]) -> Option<f64> {
        self.feasible(plan).then(|| self.completion(timing, plan))
    }

    /// The completion time of `plan` under the true expected times and the supply (the sum of the skills' times
    /// where nothing waits).
    pub fn completion(&self, timing: &TimingModel, plan: &[PartId]) -> f64 {
        let costs = step_costs(plan, &|at, k| timing.expected(at.last, k));
        if self.supply.waits() { self.supply.completion(plan.iter().copied().zip(costs)) } else { costs.iter().sum() }
    }

    /// The time `plan` waits for parts under the true expected times.
    pub fn waited(&self, timing: &TimingModel, plan: &[PartId]) -> f64 {
        let costs = step_costs(plan, &|at, k| timing.expected(at.last, k));
        self.supply.waited(plan.iter().copied().zip(costs))
    }

    /// Whether the fastest plan is proven: always where the truth walked every state (the dynamic program is
    /// exact); where it was searched, when the search finished.
    pub fn optimum_proven(&self) -> bool {
        self.search.as_ref().is_none_or(|s| s.proven)
    }

    /// How far above the true optimum the fastest plan can be at most, percent (0 when proven).
    pub fn optimum_gap_pct(&self) -> Option<f64> {
        match &self.search {
            Some(s) => s.gap_pct(),
            None => self.optimum.fastest.as_ref().map(|_| 0.0),
        }
    }

    /// Dead-end states among the reachable ones, where the truth walked them.
    pub fn dead_end_states(&self) -> Option<usize> {
        let w = self.walked.as_ref()?;
        let full = self.cell.full();
        Some(w.reachable.iter().filter(|s| **s != full && !w.on_complete_path.contains(s)).count())
    }

    /// Reachable states, where the truth walked them.
    pub fn reachable_states(&self) -> Option<usize> {
        self.walked.as_ref().map(|w| w.reachable.len())
    }

    /// Whether `plan` is a complete sequence the world allows (every skill and transit feasible).
    pub fn feasible(&self, plan: &[PartId]) -> bool {
        let mut at = EtState::START;
        for &k in plan {
            if at.state.contains(k) || !self.world.passes(at, k) {
                return false;
            }
            at = at.after(k);
        }
        at.assembled() == self.cell.full()
    }
}

/// The truth of `twin`'s cell: walked up to [`SMALL_CELL_PARTS`] parts; beyond, from the twin's map by keys
/// (`jobs` worker threads), asking the twin for whatever else is needed, and searched. `progress` sees evaluations
/// done and known to be needed.
pub fn keyed_truth<'t>(
    twin: &'t Twin<'t>,
    cell: CellKey,
    timing: &TimingModel,
    gamma: f64,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Truth<'t> {
    if cell.parts <= SMALL_CELL_PARTS {
        return Truth::build(cell, EvaluationCache::default(), &mut crate::LocalTwin(twin), timing, gamma);
    }
    let (results, skills_complete) = keyed_results(twin, cell, jobs, progress);
    let world = Arc::new(World::asking(twin, results, skills_complete));
    Truth::searched_in(cell, world, timing, gamma, SearchLimits::default())
}

/// The twin's answers for the reachable keys of every skill, and of every transit where each group's states were
/// few enough to keep (the map by keys), as the planner keeps answers: each with the interaction set it holds over;
/// and whether every skill's keys are there (false where a skill's set had more subsets than the map may try).
pub fn keyed_results(
    twin: &Twin<'_>,
    cell: CellKey,
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> (EvaluationCache, bool) {
    // A group with more states than the transits' walk keeps is not walked at all: its skills are answered on the
    // subsets of their sets (fewer evaluations than its states), its transits when a search reaches them.
    let limits = Limits { states_per_group: twin_sim::key_map::STATES_KEPT_FOR_TRANSITS, ..Limits::default() };
    keyed_results_within(twin, cell, jobs, &limits, progress)
}

/// [`keyed_results`] under other limits of the map: whatever they are, the answers mean the same, only fewer of
/// them are recorded up front.
pub fn keyed_results_within(
    twin: &Twin<'_>,
    cell: CellKey,
    jobs: usize,
    limits: &Limits,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> (EvaluationCache, bool) {
    let map = twin_sim::explore_by_keys(twin, jobs, limits, progress);
    let mut results = EvaluationCache::default();
    let fp = cell.fingerprint;
    for (skill, keys) in map.keys.iter().enumerate() {
        let Ok(skill) = u8::try_from(skill).map(PartId) else { continue };
        let set = map.locality.skill_set(skill);
        for (key, e) in keys {
            let result = Evaluated::failure(e.outcome, e.evidence.clone()).within(set);
            results.insert_skill(fp, *key, skill, result);
        }
    }
    let mut limited = Vec::new();
    if let Some(transits) = map.transits(twin, TransitWalk::Reachable, jobs, limits, &mut limited, progress) {
        for t in transits {
            let set = map.locality.transit_set(t.from, t.to);
            let result = Evaluated::failure(t.evaluation.outcome, t.evaluation.evidence.clone()).within(set);
            results.insert_transit(fp, t.key, t.from, t.to, result);
        }
    }
    // What the map could not hold is asked of the twin when needed: a limit here costs time, never a state.
    for why in map.limited.iter().chain(&limited) {
        tracing::info!(why = %why, "the truth asks the twin for what its map by keys does not hold");
    }
    // A walked group has every reachable key of its skills; an unwalked one every subset of each set, unless the set
    // had more subsets than the map may try. A skill widened to the whole cell has keys that are whole states.
    let subsets_tried = |k: PartId| {
        let others = map.locality.skill_set(k).count().saturating_sub(1);
        others < usize::BITS && 1usize << others <= limits.keys_per_skill
    };
    let skills_complete =
        map.widened.is_empty() && map.groups.iter().all(|g| g.walked() || g.parts.parts().all(subsets_tried));
    (results, skills_complete)
}
