//! The best plan without enumerating assembly states: a best-first search over (state, last skill) nodes.
//!
//! A step's cost depends on the skill and the one before it (a skill's motion plus the transit into it, as the
//! timing model and the learner's estimates have it), while whether a step is possible depends on what is
//! assembled, through any rule at all: a finger trap is "not after B", a cover "only after A and B", and some
//! states are dead ends. So the problem is a shortest Hamiltonian path whose edges appear and vanish with the
//! state, and the search asks `feasible` only for the nodes it reaches, which is what lets the twin answer by key.
//!
//! The search is A* with an admissible and consistent bound, each node expanded at most once: the largest of three
//! relaxations of the remaining path from (state, last) through the remaining skills R.
//! *Entry*: every skill of R is entered from `last` or from another skill of R, so it costs at least its cheapest
//! such entry. *Exit*: `last` and every skill of R but the final one leave into a skill of R, so the path costs at
//! least the sum of their cheapest exits less the largest one. *Assignment*: with dual potentials of the
//! assignment relaxation (`entering[k] + leaving[j] <= cost(j, k)`, `leaving <= 0`), a path costs at least the sum of
//! its skills' entering and its predecessors' leaving potentials plus each skill's cheapest reduced entry. None looks
//! at feasibility, so all stay below every complete plan; a step from `last` into `k` lowers each by at most its
//! cost, which makes them consistent. Steps that would leave some skill without a way (its every future key a
//! recorded failure) are the caller's to drop, through `feasible`. What the relaxations may see is the caller's
//! too: [`Costs::ruled`] leaves out the pairs no complete plan holds (from the twin's rules), and that is what
//! makes them tight, since otherwise every sub-assembly closes into a cycle of its own and the moves between
//! sub-assemblies, most of what the bound misses, cost it nothing.
//!
//! Anytime: before the first expansion a depth-first dive (cheapest step by cost plus bound) gives an incumbent;
//! it remembers every node it left with no way on, so within its node budget it finds a plan whenever one exists,
//! and neither later dives nor the search enter such a node again. `improve` then moves runs of skills where
//! that is cheaper and still allowed; another dive from the best open node every 20 000 expansions may improve
//! the incumbent again, and the search prunes every node that cannot beat it. When a limit stops the search
//! (expansions, stored nodes, a target gap, or the caller's `stop`), the answer is the incumbent with the proven
//! lower bound (the least `f` still open): its gap says how far from the optimum it can be at most. The search
//! counts expansions and nodes, never time: a caller with a time limit keeps the clock and says `stop` (the core
//! has no clocks).

use std::collections::{BinaryHeap, HashMap, HashSet};

use ipc_types::PartId;

use crate::tables::EtState;

mod costs;
mod dive;

pub use costs::Costs;
use costs::{Fixed, RESOLUTION};
use dive::{dive, follow, improve};

/// The most parts of a cell whose every state is walked (the state graph, the exact dynamic programs, the truth of
/// every reachable state); beyond, plans come from this search.
pub const STATE_WALK_PARTS: usize = 12;

/// How much the search may do.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SearchLimits {
    /// Nodes expanded before the search answers with its incumbent and gap.
    pub expansions: usize,
    /// Nodes the first dive may visit looking for an incumbent (each later dive a hundredth of it).
    pub dive_nodes: usize,
    /// Nodes the search may store (its memory: about [`BYTES_PER_NODE`] bytes each) before it answers with its
    /// incumbent and gap.
    pub stored: usize,
    /// The search may stop once its proven lower bound reaches this (the stopping rule needs no more than "no plan
    /// is cheaper than this"); infinite: search to the optimum.
    pub enough: f64,
    /// The search may stop once its incumbent is proven within this fraction of the optimum (0: to the optimum).
    pub gap: f64,
    /// The search may stop once it holds a plan cheaper than this (the stopping rule's "some plan beats the greedy
    /// one by more than the tolerance" needs no more); minus infinity: never.
    pub beaten: f64,
}

impl Default for SearchLimits {
    fn default() -> SearchLimits {
        SearchLimits {
            expansions: 2_000_000,
            dive_nodes: 1_000_000,
            stored: 8_000_000,
            enough: f64::INFINITY,
            gap: 0.0,
            beaten: f64::NEG_INFINITY,
        }
    }
}

/// What one stored node costs the search, about: the node, its index entry and its open-list entries (measured:
/// 168 bytes a node on `bridged --parts 48 --rows 2` at 8 million nodes, BENCHMARKS.md "Assembly states of 128 parts").
pub const BYTES_PER_NODE: usize = 170;

impl SearchLimits {
    /// Limits that keep the search's memory under `megabytes`.
    pub fn within_memory(self, megabytes: usize) -> SearchLimits {
        SearchLimits { stored: megabytes.saturating_mul(1 << 20) / BYTES_PER_NODE, ..self }
    }
}

/// What a search found.
#[derive(Debug, Clone, PartialEq)]
pub struct Searched {
    /// The best complete plan found and its cost; None if none was found (none exists when `proven`).
    pub plan: Option<(Vec<PartId>, f64)>,
    /// The proven lower bound on every complete plan from the start node (infinite when none exists).
    pub lower_bound: f64,
    /// Whether `plan` is optimal (or, without a plan, whether no complete plan exists).
    pub proven: bool,
    /// Nodes expanded.
    pub expanded: usize,
    /// Nodes stored (the search's memory is this many entries).
    pub stored: usize,
    /// Which limit stopped the search before it proved its answer (None when proven, or stopped by `enough` or
    /// `gap`).
    pub stopped_by: Option<SearchLimit>,
}

/// The limit that stopped a search.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SearchLimit {
    /// [`SearchLimits::expansions`].
    Expansions,
    /// [`SearchLimits::stored`].
    Memory,
    /// The caller's `stop` (a time limit).
    Caller,
}

impl Searched {
    /// How far above the optimum the plan can be at most, in percent; 0 when proven.
    pub fn gap_pct(&self) -> Option<f64> {
        let (_, cost) = self.plan.as_ref()?;
        if self.proven {
            return Some(0.0);
        }
        (self.lower_bound > 0.0).then(|| 100.0 * (cost - self.lower_bound) / self.lower_bound)
    }
}

#[derive(Debug, Clone, Copy)]
struct Node {
    at: EtState,
    g: f64,
    parent: u32,
    skill: Option<PartId>,
    closed: bool,
}

/// An open entry: least `f` first, then the deeper (larger `g`), then the earlier stored, so that the order of
/// expansion is a function of the inputs.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Open {
    f: f64,
    g: f64,
    node: u32,
}

impl Eq for Open {}

impl Ord for Open {
    fn cmp(&self, other: &Open) -> std::cmp::Ordering {
        other.f.total_cmp(&self.f).then(self.g.total_cmp(&other.g)).then(other.node.cmp(&self.node))
    }
}

impl PartialOrd for Open {
    fn partial_cmp(&self, other: &Open) -> Option<std::cmp::Ordering> {
        Some(self.cmp(other))
    }
}

/// Expansions between two dives from the best open node.
const DIVE_EVERY: usize = 20_000;

/// The least-cost complete plan from `from` to the full assembly of `parts`, where `feasible(at)` lists the skills
/// that may be taken at `at` (each node is asked at most once per search). A `feasible` that cannot answer (its
/// twin stopped) ends the search with its reason.
pub fn best_plan<S>(
    parts: usize,
    from: EtState,
    costs: &Costs,
    feasible: &mut dyn FnMut(EtState) -> Result<Vec<PartId>, S>,
    limits: SearchLimits,
) -> Result<Searched, S> {
    best_plan_until(parts, from, costs, feasible, limits, &[], &mut || false)
}

/// Expansions between two questions to a caller's `stop`.
const ASK_STOP_EVERY: usize = 1024;

/// [`best_plan`] that starts from `hint` too and also answers with its incumbent and gap once `stop()` says so
/// (asked every [`ASK_STOP_EVERY`] expansions): a command with a time limit keeps its clock, the search has none.
///
/// `hint` is a plan the caller expects to be good (the one it followed before its costs moved a little): its
/// order of the skills still to come, where `feasible` allows every step, competes with the first dive's plan as
/// the incumbent. It changes what the search returns only where a limit stops it, never the bound it proves.
pub fn best_plan_until<S>(
    parts: usize,
    from: EtState,
    costs: &Costs,
    feasible: &mut dyn FnMut(EtState) -> Result<Vec<PartId>, S>,
    limits: SearchLimits,
    hint: &[PartId],
    stop: &mut dyn FnMut() -> bool,
) -> Result<Searched, S> {
    let full = ipc_types::AssemblyState::full(parts);
    let beats = |f: f64, incumbent: &Option<(Vec<PartId>, f64)>| {
        incumbent.as_ref().is_none_or(|(_, best)| f < best - RESOLUTION * best.abs().max(1.0))
    };
    // Nodes from which nothing completes, as the dives found them: neither a dive nor the search enters them again.
    let mut dead: HashSet<EtState, Fixed> = HashSet::default();
    let mut incumbent = match dive(full, from, 0.0, costs, feasible, limits.dive_nodes, &mut dead)? {
        Some((plan, cost)) => Some(improve(from, plan, cost, costs, feasible)?),
        None => None,
    };
    if let Some((plan, cost)) = follow(full, from, hint, costs, feasible)?
        && beats(cost, &incumbent)
    {
        incumbent = Some(improve(from, plan, cost, costs, feasible)?);
    }
    let mut nodes: Vec<Node> = vec![Node { at: from, g: 0.0, parent: u32::MAX, skill: None, closed: false }];
    let mut index: HashMap<EtState, u32, Fixed> = HashMap::default();
    index.insert(from, 0);
    let mut open = BinaryHeap::new();
    let root = costs.estimate(from, 0.0);
    open.push(Open { f: root, g: 0.0, node: 0 });
    let mut expanded = 0usize;
    let mut lower_bound = root;
    let mut stopped_by = None;
    while let Some(top) = open.pop() {
        let node = nodes[top.node as usize];
        if node.closed || top.g > node.g || dead.contains(&node.at) {
            continue;
        }
        lower_bound = lower_bound.max(top.f);
        if !beats(top.f, &incumbent) {
            // Nothing open can beat the incumbent: it is optimal.
            open.clear();
            break;
        }
        if node.at.assembled() == full {
            incumbent = Some((path_to(&nodes, top.node), node.g));
            open.clear();
            break;
        }
        let asked_to_stop = expanded.is_multiple_of(ASK_STOP_EVERY) && expanded > 0 && stop();
        let close_enough =
            limits.gap > 0.0 && incumbent.as_ref().is_some_and(|(_, best)| lower_bound * (1.0 + limits.gap) >= *best);
        let beaten = incumbent.as_ref().is_some_and(|(_, best)| *best < limits.beaten);
        let enough = lower_bound >= limits.enough || close_enough || beaten;
        if expanded >= limits.expansions || nodes.len() >= limits.stored || enough || asked_to_stop {
            if !enough {
                stopped_by = Some(if asked_to_stop {
                    SearchLimit::Caller
                } else if expanded >= limits.expansions {
                    SearchLimit::Expansions
                } else {
                    SearchLimit::Memory
                });
            }
            open.push(top);
            break;
        }
        expanded += 1;
        nodes[top.node as usize].closed = true;
        if expanded.is_multiple_of(DIVE_EVERY) || (incumbent.is_none() && expanded.is_multiple_of(DIVE_EVERY / 20)) {
            // Anytime: a dive from the most promising open node may improve the incumbent long before the search
            // proves anything, which tightens the gap a stopped search reports (and, while the search holds no
            // plan yet, gives it one).
            let budget = limits.dive_nodes / 100;
            let dived = dive(full, node.at, node.g, costs, feasible, budget, &mut dead)?;
            // A dive that waits counts from the node's time; one that does not, from 0.
            if let Some((rest, cost)) = dived.map(|(rest, c)| (rest, if costs.waits() { c } else { node.g + c }))
                && beats(cost, &incumbent)
            {
                let mut plan = path_to(&nodes, top.node);
                plan.extend(rest);
                incumbent = Some(improve(from, plan, cost, costs, feasible)?);
            }
        }
        for k in feasible(node.at)? {
            let step = costs.step(node.at.last, k);
            if !step.is_finite() {
                continue;
            }
            let next = node.at.after(k);
            if dead.contains(&next) {
                continue;
            }
            let g = costs.advance(node.g, node.at.last, k);
            let f = costs.estimate(next, g);
            if !f.is_finite() || !beats(f, &incumbent) {
                continue;
            }
            match index.get(&next) {
                // Where skills wait, two ways into a node with the same estimate (the arrival term above both)
                // may be expanded in either order, so a closed node reached earlier is opened again: exact with
                // an admissible estimate. Without waits the bound is consistent and a closed node is final.
                Some(&i) if nodes[i as usize].g <= g || (nodes[i as usize].closed && !costs.waits()) => continue,
                Some(&i) => {
                    nodes[i as usize] = Node { at: next, g, parent: top.node, skill: Some(k), closed: false };
                    open.push(Open { f, g, node: i });
                }
                None => {
                    let i = u32::try_from(nodes.len()).unwrap_or(u32::MAX);
                    nodes.push(Node { at: next, g, parent: top.node, skill: Some(k), closed: false });
                    index.insert(next, i);
                    open.push(Open { f, g, node: i });
                }
            }
        }
    }
    let proven = open.is_empty();
    if incumbent.is_none() && !proven {
        // A search stopped without a plan still owes its caller one where one exists: one last dive, from the
        // start, over what the search learned is dead.
        incumbent = dive(full, from, 0.0, costs, feasible, limits.dive_nodes, &mut dead)?;
    }
    let lower_bound = match (&incumbent, proven) {
        (Some((_, cost)), true) => *cost,
        (None, true) => f64::INFINITY,
        (Some((_, cost)), false) => lower_bound.min(*cost),
        (None, false) => lower_bound,
    };
    Ok(Searched { plan: incumbent, lower_bound, proven, expanded, stored: nodes.len(), stopped_by })
}

/// [`best_plan`] where `feasible` always answers (every step is known, or asked of a twin that cannot stop).
pub fn best_plan_over_known(
    parts: usize,
    from: EtState,
    costs: &Costs,
    feasible: &mut dyn FnMut(EtState) -> Vec<PartId>,
    limits: SearchLimits,
) -> Searched {
    let Ok(found) = best_plan::<std::convert::Infallible>(parts, from, costs, &mut |at| Ok(feasible(at)), limits);
    found
}

fn path_to(nodes: &[Node], mut at: u32) -> Vec<PartId> {
    let mut plan = Vec::new();
    while let Some(node) = nodes.get(at as usize) {
        let Some(k) = node.skill else { break };
        plan.push(k);
        at = node.parent;
    }
    plan.reverse();
    plan
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::optimum::solve;
    use crate::rng::SeededRng;
    use crate::supply::Supply;
    use crate::tables::unassembled;
    use crate::twin::Answered;

    /// A seeded random problem: pair costs, and a rule per skill that depends on the state (a few parts it needs, a
    /// few it must come before), so that some states are dead ends.
    fn problem(parts: usize, seed: u64) -> (Vec<f64>, Vec<(u128, u128)>) {
        let mut rng = SeededRng::from_seed(seed);
        let costs = (0..(parts + 1) * parts).map(|_| 1.0 + 9.0 * rng.unit()).collect();
        let rules = (0..parts)
            .map(|k| {
                let mut needs = 0u128;
                let mut before = 0u128;
                for j in 0..parts {
                    if j == k {
                        continue;
                    }
                    let r = rng.unit();
                    if r < 0.08 && j < k {
                        needs |= 1 << j;
                    } else if r < 0.14 {
                        before |= 1 << j;
                    }
                }
                (needs, before)
            })
            .collect();
        (costs, rules)
    }

    fn feasible_by(rules: &[(u128, u128)], parts: usize) -> impl Fn(EtState) -> Vec<PartId> + '_ {
        move |at: EtState| {
            unassembled(at.state, parts)
                .filter(|k| {
                    let (needs, before) = rules[k.index()];
                    at.state.0 & needs == needs && at.state.0 & before == 0
                })
                .collect()
        }
    }

    #[test]
    fn the_search_finds_the_dynamic_programs_optimum() {
        for parts in [1usize, 2, 5, 8, 10] {
            for seed in 0..12u64 {
                let (pair_costs, rules) = problem(parts, seed);
                let cost =
                    |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
                let feasible = feasible_by(&rules, parts);
                let exact = solve(parts, 1.0, &mut |at: EtState| {
                    feasible(at).into_iter().map(|k| (k, cost(at.last, k))).collect()
                });
                let costs = Costs::new(parts, &cost);
                let found = best_plan_over_known(
                    parts,
                    EtState::START,
                    &costs,
                    &mut |at| feasible(at),
                    SearchLimits::default(),
                );
                assert!(found.proven, "{parts} parts, seed {seed}");
                match (exact.fastest, found.plan) {
                    (None, None) => assert_eq!(found.lower_bound, f64::INFINITY),
                    (Some(e), Some((plan, c))) => {
                        assert!((e.cost - c).abs() < 1e-9, "{parts} parts, seed {seed}: {} vs {c}", e.cost);
                        let walked: f64 = crate::optimum::step_costs(&plan, &|at, k| cost(at.last, k)).iter().sum();
                        assert!((walked - c).abs() < 1e-9);
                        assert_eq!(plan.len(), parts);
                    }
                    (e, f) => panic!("{parts} parts, seed {seed}: {e:?} vs {f:?}"),
                }
            }
        }
    }

    /// Every complete plan the rules allow, by enumeration: the brute force the exact planners are checked against.
    fn every_plan(parts: usize, feasible: &dyn Fn(EtState) -> Vec<PartId>) -> Vec<Vec<PartId>> {
        fn extend(
            parts: usize,
            at: EtState,
            prefix: &mut Vec<PartId>,
            feasible: &dyn Fn(EtState) -> Vec<PartId>,
            out: &mut Vec<Vec<PartId>>,
        ) {
            if prefix.len() == parts {
                out.push(prefix.clone());
                return;
            }
            for k in feasible(at) {
                prefix.push(k);
                extend(parts, at.after(k), prefix, feasible, out);
                prefix.pop();
            }
        }
        let mut out = Vec::new();
        extend(parts, EtState::START, &mut Vec::new(), feasible, &mut out);
        out
    }

    /// Arrivals for a seeded problem: about a third of the parts late, by up to half of a plan's typical time.
    fn arrivals(parts: usize, seed: u64) -> Supply {
        let mut rng = SeededRng::from_seed(seed ^ 0x5eed_u64);
        Supply::new((0..parts).map(|_| if rng.unit() < 0.35 { 2.5 * parts as f64 * rng.unit() } else { 0.0 }).collect())
    }

    #[test]
    fn with_waits_the_dynamic_program_and_the_search_find_the_enumerations_fastest_plan() {
        let mut arrival_aware_wins = 0;
        for parts in [1usize, 2, 4, 6, 7] {
            for seed in 0..12u64 {
                let (pair_costs, rules) = problem(parts, seed);
                let cost =
                    |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
                let feasible = feasible_by(&rules, parts);
                let supply = arrivals(parts, seed);
                let completion = |plan: &[PartId]| {
                    let durations = crate::optimum::step_costs(plan, &|at, k| cost(at.last, k));
                    supply.completion(plan.iter().copied().zip(durations))
                };
                let plans = every_plan(parts, &feasible);
                let brute_fastest = plans.iter().map(|p| completion(p)).fold(f64::INFINITY, f64::min);
                let brute_slowest = plans.iter().map(|p| completion(p)).fold(f64::NEG_INFINITY, f64::max);
                let mut edges = |at: EtState| -> Vec<(PartId, f64)> {
                    feasible(at).into_iter().map(|k| (k, cost(at.last, k))).collect()
                };
                let exact = crate::optimum::solve_supplied(parts, 1.0, &supply, &mut edges);
                let costs = Costs::new(parts, &cost).with_supply(&supply);
                let found = best_plan_over_known(
                    parts,
                    EtState::START,
                    &costs,
                    &mut |at| feasible(at),
                    SearchLimits::default(),
                );
                assert!(found.proven, "{parts} parts, seed {seed}");
                let Some(fastest) = exact.fastest else {
                    assert!(plans.is_empty() && found.plan.is_none(), "{parts} parts, seed {seed}");
                    continue;
                };
                let at = format!("{parts} parts, seed {seed}, arrivals {:?}", supply.arrivals(parts));
                assert!((fastest.cost - brute_fastest).abs() < 1e-9, "{at}: {} vs {brute_fastest}", fastest.cost);
                assert!((completion(&fastest.skills) - fastest.cost).abs() < 1e-9, "{at}");
                let slowest = exact.slowest.unwrap_or_else(|| panic!("{at}: no slowest plan"));
                assert!((slowest.cost - brute_slowest).abs() < 1e-9, "{at}: {} vs {brute_slowest}", slowest.cost);
                let (plan, c) = found.plan.unwrap_or_else(|| panic!("{at}: the search found no plan"));
                assert!((c - brute_fastest).abs() < 1e-9, "{at}: the search's {c} vs {brute_fastest}");
                assert!((completion(&plan) - c).abs() < 1e-9, "{at}");
                // The static optimum (skills' times alone) followed blindly never beats the arrival-aware one.
                let blind = solve(parts, 1.0, &mut edges).fastest.map(|p| completion(&p.skills));
                let blind = blind.unwrap_or_else(|| panic!("{at}: no static plan"));
                assert!(blind >= brute_fastest - 1e-9, "{at}");
                if blind > brute_fastest + 1e-6 {
                    arrival_aware_wins += 1;
                }
            }
        }
        // The check above means something only where the orders differ: some of these cells must wait less by
        // planning around the supply.
        assert!(arrival_aware_wins >= 5, "only {arrival_aware_wins} cells gain from knowing the supply");
    }

    #[test]
    fn with_waits_a_search_from_a_later_state_plans_for_the_supply_as_seen_from_then() {
        let parts = 7;
        for seed in 0..8u64 {
            let (pair_costs, rules) = problem(parts, seed);
            let cost =
                |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
            let feasible = feasible_by(&rules, parts);
            let supply = arrivals(parts, seed);
            let Some(first) = feasible(EtState::START).first().copied() else { continue };
            let elapsed = supply.after(0.0, first, cost(None, first));
            let from = EtState::START.after(first);
            let costs = Costs::new(parts, &cost).with_supply(&supply.since(elapsed));
            let found = best_plan_over_known(parts, from, &costs, &mut |at| feasible(at), SearchLimits::default());
            let best_rest = every_plan(parts, &feasible)
                .into_iter()
                .filter(|p| p[0] == first)
                .map(|p| {
                    let durations = crate::optimum::step_costs(&p, &|at, k| cost(at.last, k));
                    supply.completion(p.iter().copied().zip(durations))
                })
                .fold(f64::INFINITY, f64::min);
            match found.plan {
                Some((_, c)) => assert!((elapsed + c - best_rest).abs() < 1e-9, "seed {seed}: {c} vs {best_rest}"),
                None => assert_eq!(best_rest, f64::INFINITY, "seed {seed}"),
            }
        }
    }

    #[test]
    fn the_bound_never_exceeds_the_best_completion() {
        let parts = 7;
        for seed in 0..6u64 {
            let (pair_costs, rules) = problem(parts, seed);
            let cost =
                |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
            let feasible = feasible_by(&rules, parts);
            let costs = Costs::new(parts, &cost);
            let mut edges = |at: EtState| -> Vec<(PartId, f64)> {
                feasible(at).into_iter().map(|k| (k, cost(at.last, k))).collect()
            };
            let o = solve(parts, 1.0, &mut edges);
            if let Some(best) = o.fastest {
                assert!(costs.bound(EtState::START) <= best.cost + 1e-9);
                // Along the best plan, the bound of each node is below the rest of the plan.
                let steps = crate::optimum::step_costs(&best.skills, &|at, k| cost(at.last, k));
                let mut at = EtState::START;
                for (i, &k) in best.skills.iter().enumerate() {
                    let rest: f64 = steps[i..].iter().sum();
                    assert!(costs.bound(at) <= rest + 1e-9, "seed {seed}, step {i}");
                    at = at.after(k);
                }
            }
        }
    }

    #[test]
    fn a_search_with_no_budget_still_answers_with_a_plan_wherever_one_exists() {
        for parts in [6usize, 10, 14] {
            for seed in 0..10u64 {
                let (pair_costs, rules) = problem(parts, seed);
                let cost =
                    |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
                let feasible = feasible_by(&rules, parts);
                let costs = Costs::new(parts, &cost);
                let full = best_plan_over_known(
                    parts,
                    EtState::START,
                    &costs,
                    &mut |at| feasible(at),
                    SearchLimits::default(),
                );
                assert!(full.proven);
                let none = SearchLimits { expansions: 0, ..SearchLimits::default() };
                let stopped = best_plan_over_known(parts, EtState::START, &costs, &mut |at| feasible(at), none);
                // The dive alone is complete: it has a plan exactly where one exists, and a feasible one.
                assert_eq!(stopped.plan.is_some(), full.plan.is_some(), "{parts} parts, seed {seed}");
                if let (Some((plan, c)), Some((_, best))) = (&stopped.plan, &full.plan) {
                    let mut at = EtState::START;
                    for &k in plan {
                        assert!(feasible(at).contains(&k), "{parts} parts, seed {seed}: {plan:?}");
                        at = at.after(k);
                    }
                    assert!(*c >= best - 1e-9 && stopped.lower_bound <= best + 1e-9);
                }
            }
        }
    }

    #[test]
    fn a_hint_is_taken_where_it_is_allowed_and_better_and_ignored_where_it_is_not() {
        for seed in 0..10u64 {
            let parts = 12;
            let (pair_costs, rules) = problem(parts, seed);
            let cost =
                |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
            let feasible = feasible_by(&rules, parts);
            let costs = Costs::new(parts, &cost);
            let exact =
                best_plan_over_known(parts, EtState::START, &costs, &mut |at| feasible(at), SearchLimits::default());
            let Some((optimal, best)) = exact.plan else { continue };
            // No expansion and a dive of one node: only the hint can give the search its plan.
            let starved = SearchLimits { expansions: 0, dive_nodes: 1, ..SearchLimits::default() };
            let mut steps = |at: EtState| Ok::<_, std::convert::Infallible>(feasible(at));
            let hinted =
                best_plan_until(parts, EtState::START, &costs, &mut steps, starved, &optimal, &mut || false).answered();
            let (plan, c) = hinted.plan.unwrap_or_else(|| panic!("seed {seed}: the optimal hint was not taken"));
            assert!((c - best).abs() < 1e-9 && plan.len() == parts, "seed {seed}");
            // The same order with its first two skills swapped is not always allowed; where it is not, it must not
            // become the plan.
            let mut swapped = optimal.clone();
            swapped.swap(0, 1);
            let allowed = {
                let mut at = EtState::START;
                swapped.iter().all(|&k| {
                    let ok = feasible(at).contains(&k);
                    at = at.after(k);
                    ok
                })
            };
            let answer =
                best_plan_until(parts, EtState::START, &costs, &mut steps, starved, &swapped, &mut || false).answered();
            assert_eq!(answer.plan.is_some(), allowed, "seed {seed}");
            // However good the hint, the bound a search proves is its own.
            let full = SearchLimits::default();
            let proven =
                best_plan_until(parts, EtState::START, &costs, &mut steps, full, &swapped, &mut || false).answered();
            assert!(proven.proven && (proven.lower_bound - best).abs() < 1e-9, "seed {seed}");
        }
    }

    #[test]
    fn a_stopped_search_answers_with_its_incumbent_and_a_true_gap() {
        let parts = 12;
        let (pair_costs, _) = problem(parts, 3);
        let cost = |last: Option<PartId>, k: PartId| pair_costs[last.map_or(0, |j| j.index() + 1) * parts + k.index()];
        let costs = Costs::new(parts, &cost);
        let all = |at: EtState| unassembled(at.state, parts).collect::<Vec<_>>();
        let exact = best_plan_over_known(parts, EtState::START, &costs, &mut |at| all(at), SearchLimits::default());
        assert!(exact.proven);
        let (_, optimum) = exact.plan.clone().unwrap();
        let limits = SearchLimits { expansions: 50, ..SearchLimits::default() };
        let stopped = best_plan_over_known(parts, EtState::START, &costs, &mut |at| all(at), limits);
        assert!(!stopped.proven);
        let (_, cost) = stopped.plan.clone().unwrap();
        assert!(stopped.lower_bound <= optimum + 1e-9 && optimum <= cost + 1e-9);
        assert!(stopped.gap_pct().unwrap() >= 100.0 * (cost - optimum) / optimum - 1e-9);
        // No complete plan: proven, with an infinite bound.
        let none = best_plan_over_known(parts, EtState::START, &costs, &mut |_| vec![], SearchLimits::default());
        assert!(none.proven && none.plan.is_none() && none.lower_bound == f64::INFINITY);
    }
}
