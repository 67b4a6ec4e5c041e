//! The exact optimum an experiment is measured against.
//!
//! A dynamic program over the feasible states of phase 2 (bitmask and last skill, the Held-Karp state), with the
//! true expected time of each (state, last, skill) as cost: the fastest complete plan, the slowest one (for the
//! spread between them), and the plan that is best for the objective the paper's agents optimise, the
//! γ-discounted sum of times, which is not the fastest in general. Each node is solved once, so the program is
//! `O(nodes × parts)`: for 9 parts at most 2^9 × 10 nodes.

use std::collections::BTreeMap;

use ipc_types::PartId;

use crate::supply::Supply;
use crate::tables::EtState;

/// A complete plan and its cost.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    pub skills: Vec<PartId>,
    pub cost: f64,
}

/// The extremes of the feasible plans.
#[derive(Debug, Clone, PartialEq)]
pub struct Optimum {
    /// The least total time; None if no complete plan exists.
    pub fastest: Option<Plan>,
    /// The greatest total time among complete plans.
    pub slowest: Option<Plan>,
    /// The least γ-discounted sum of times (`cost` is that sum).
    pub discounted: Option<Plan>,
    pub gamma: f64,
}

impl Optimum {
    /// No plan known yet, under discount `gamma`.
    pub fn none(gamma: f64) -> Optimum {
        Optimum { fastest: None, slowest: None, discounted: None, gamma }
    }

    /// How much slower the slowest plan is than the fastest, in percent.
    pub fn spread_pct(&self) -> Option<f64> {
        match (&self.fastest, &self.slowest) {
            (Some(f), Some(s)) if f.cost > 0.0 => Some(100.0 * (s.cost - f.cost) / f.cost),
            _ => None,
        }
    }
}

/// The best choice at a node for each objective: (value, skill).
#[derive(Debug, Clone, Copy)]
struct Node {
    fastest: (f64, Option<PartId>),
    slowest: (f64, Option<PartId>),
    discounted: (f64, Option<PartId>),
}

struct Solver<'e> {
    parts: usize,
    gamma: f64,
    edges: &'e mut dyn FnMut(EtState) -> Vec<(PartId, f64)>,
    memo: BTreeMap<EtState, Option<Node>>,
}

impl Solver<'_> {
    /// The node's values, None if no complete plan leaves it.
    fn node(&mut self, at: EtState) -> Option<Node> {
        if at.assembled() == ipc_types::AssemblyState::full(self.parts) {
            return Some(Node { fastest: (0.0, None), slowest: (0.0, None), discounted: (0.0, None) });
        }
        if let Some(known) = self.memo.get(&at) {
            return *known;
        }
        let mut best: Option<Node> = None;
        for (k, cost) in (self.edges)(at) {
            let Some(next) = self.node(at.after(k)) else {
                continue;
            };
            let fastest = cost + next.fastest.0;
            let slowest = cost + next.slowest.0;
            let discounted = cost + self.gamma * next.discounted.0;
            let node = best.get_or_insert(Node {
                fastest: (fastest, Some(k)),
                slowest: (slowest, Some(k)),
                discounted: (discounted, Some(k)),
            });
            // Strict comparisons: among equal plans the first edge (the lowest id, edges in id order) wins.
            if fastest < node.fastest.0 {
                node.fastest = (fastest, Some(k));
            }
            if slowest > node.slowest.0 {
                node.slowest = (slowest, Some(k));
            }
            if discounted < node.discounted.0 {
                node.discounted = (discounted, Some(k));
            }
        }
        self.memo.insert(at, best);
        best
    }

    fn plan(&mut self, pick: fn(&Node) -> (f64, Option<PartId>)) -> Option<Plan> {
        let start = self.node(EtState::START)?;
        let cost = pick(&start).0;
        let mut skills = Vec::new();
        let mut at = EtState::START;
        while let Some(node) = self.node(at) {
            let Some(k) = pick(&node).1 else {
                break;
            };
            skills.push(k);
            at = at.after(k);
        }
        Some(Plan { skills, cost })
    }
}

/// Solves the plans from the empty state, where `edges(at)` lists the feasible skills at `at` (in id order) with
/// the expected time of each.
pub fn solve(parts: usize, gamma: f64, edges: &mut dyn FnMut(EtState) -> Vec<(PartId, f64)>) -> Optimum {
    let mut solver = Solver { parts, gamma, edges, memo: BTreeMap::new() };
    Optimum {
        fastest: solver.plan(|n| n.fastest),
        slowest: solver.plan(|n| n.slowest),
        discounted: solver.plan(|n| n.discounted),
        gamma,
    }
}

/// [`solve`] where skills wait for their parts (`supply`): the fastest and the slowest plan by completion time,
/// waits included, from a forward pass that keeps the earliest (and the latest) completion of every node, which is
/// exact because finishing a prefix earlier never makes the rest finish later ([`crate::supply`]). The discounted
/// plan stays on the skills' own times: it is the paper's agents' objective, which knows no supply. Without any
/// late part, exactly [`solve`].
pub fn solve_supplied(
    parts: usize,
    gamma: f64,
    supply: &Supply,
    edges: &mut dyn FnMut(EtState) -> Vec<(PartId, f64)>,
) -> Optimum {
    let mut optimum = solve(parts, gamma, edges);
    if supply.waits() {
        let (fastest, slowest) = by_completion(parts, supply, edges);
        optimum.fastest = fastest;
        optimum.slowest = slowest;
    }
    optimum
}

/// The earliest and the latest completion of each node reached, with the step that reached it so.
#[derive(Debug, Clone, Copy)]
struct Reached {
    earliest: (f64, Option<(EtState, PartId)>),
    latest: (f64, Option<(EtState, PartId)>),
}

/// The fastest and the slowest complete plan by completion time under `supply`, layer by layer from the empty
/// state (each step adds one part, so a layer is every node of one size). Ties go to the node first in order and
/// then to the lowest skill id.
fn by_completion(
    parts: usize,
    supply: &Supply,
    edges: &mut dyn FnMut(EtState) -> Vec<(PartId, f64)>,
) -> (Option<Plan>, Option<Plan>) {
    let start = Reached { earliest: (0.0, None), latest: (0.0, None) };
    let mut reached: BTreeMap<EtState, Reached> = BTreeMap::from([(EtState::START, start)]);
    let mut layer = vec![EtState::START];
    for _ in 0..parts {
        let mut next: BTreeMap<EtState, Reached> = BTreeMap::new();
        for &at in &layer {
            let Some(here) = reached.get(&at).copied() else { continue };
            for (k, cost) in edges(at) {
                let to = at.after(k);
                let early = supply.after(here.earliest.0, k, cost);
                let late = supply.after(here.latest.0, k, cost);
                let node = next
                    .entry(to)
                    .or_insert(Reached { earliest: (early, Some((at, k))), latest: (late, Some((at, k))) });
                if early < node.earliest.0 {
                    node.earliest = (early, Some((at, k)));
                }
                if late > node.latest.0 {
                    node.latest = (late, Some((at, k)));
                }
            }
        }
        layer = next.keys().copied().collect();
        reached.extend(next);
    }
    let full = ipc_types::AssemblyState::full(parts);
    let complete: Vec<(EtState, Reached)> =
        reached.iter().filter(|(at, _)| at.assembled() == full).map(|(at, r)| (*at, *r)).collect();
    let walk_back = |end: EtState, pick: fn(&Reached) -> Option<(EtState, PartId)>| {
        let mut skills = Vec::new();
        let mut at = end;
        while let Some((from, k)) = reached.get(&at).and_then(pick) {
            skills.push(k);
            at = from;
        }
        skills.reverse();
        skills
    };
    let fastest = complete
        .iter()
        .min_by(|a, b| a.1.earliest.0.total_cmp(&b.1.earliest.0))
        .map(|(at, r)| Plan { skills: walk_back(*at, |r| r.earliest.1), cost: r.earliest.0 });
    let slowest = complete
        .iter()
        .rev()
        .max_by(|a, b| a.1.latest.0.total_cmp(&b.1.latest.0))
        .map(|(at, r)| Plan { skills: walk_back(*at, |r| r.latest.1), cost: r.latest.0 });
    (fastest, slowest)
}

/// The cost of each step of `plan` from the empty state.
pub fn step_costs(plan: &[PartId], cost: &dyn Fn(EtState, PartId) -> f64) -> Vec<f64> {
    let mut at = EtState::START;
    plan.iter()
        .map(|&k| {
            let c = cost(at, k);
            at = at.after(k);
            c
        })
        .collect()
}

/// Whether a plan of `cost` is within `tolerance` (relative) of `best`: the one test behind every "converged" and
/// "within the tolerance" figure, with a margin for the rounding of sums of times.
pub fn within_tolerance(cost: f64, best: f64, tolerance: f64) -> bool {
    cost <= best * (1.0 + tolerance) + 1e-9
}

/// `Σ γ^i c_i`.
pub fn discounted_sum(costs: &[f64], gamma: f64) -> f64 {
    costs.iter().rev().fold(0.0, |acc, c| c + gamma * acc)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::AssemblyState;

    /// Three parts: part 0 first (the others fail in the empty state); then 1 and 2 in either order. Costs by
    /// (last, skill): the order 0, 1, 2 costs 1 + 5 + 1 = 7; the order 0, 2, 1 costs 1 + 2 + 4.5 = 7.5.
    /// With γ = 0.5: 1 + 0.5·5 + 0.25·1 = 3.75 against 1 + 0.5·2 + 0.25·4.5 = 3.125. So the discounted objective
    /// prefers the slower plan, the paper's γ = 0.68 trap in miniature.
    fn tiny(at: EtState) -> Vec<(PartId, f64)> {
        let cost = |last: Option<PartId>, k: u8| match (last.map(|p| p.0), k) {
            (None, 0) => 1.0,
            (Some(0), 1) => 5.0,
            (Some(0), 2) => 2.0,
            (Some(1), 2) => 1.0,
            (Some(2), 1) => 4.5,
            _ => f64::NAN,
        };
        if at.assembled() == AssemblyState::EMPTY {
            return vec![(PartId(0), cost(None, 0))];
        }
        (0..3u8).filter(|&k| !at.state.contains(PartId(k))).map(|k| (PartId(k), cost(at.last, k))).collect()
    }

    #[test]
    fn the_dynamic_program_finds_the_hand_computed_optimum() {
        let o = solve(3, 0.5, &mut tiny);
        let spread = o.spread_pct().unwrap();
        let fastest = o.fastest.unwrap();
        assert_eq!(fastest.skills, vec![PartId(0), PartId(1), PartId(2)]);
        assert!((fastest.cost - 7.0).abs() < 1e-12);
        let slowest = o.slowest.unwrap();
        assert_eq!(slowest.skills, vec![PartId(0), PartId(2), PartId(1)]);
        assert!((slowest.cost - 7.5).abs() < 1e-12);
        let discounted = o.discounted.unwrap();
        assert_eq!(discounted.skills, vec![PartId(0), PartId(2), PartId(1)]);
        assert!((discounted.cost - 3.125).abs() < 1e-12);
        assert!((spread - 100.0 * 0.5 / 7.0).abs() < 1e-9);
    }

    #[test]
    fn dead_ends_are_not_plans() {
        // Part 1 after part 0 leads to a state where part 2 is impossible.
        let mut edges = |at: EtState| -> Vec<(PartId, f64)> {
            match at.state.0 {
                0b000 => vec![(PartId(0), 1.0)],
                0b001 => vec![(PartId(1), 1.0), (PartId(2), 3.0)],
                0b011 => vec![],
                0b101 => vec![(PartId(1), 1.0)],
                _ => vec![],
            }
        };
        let o = solve(3, 1.0, &mut edges);
        assert_eq!(o.fastest.as_ref().map(|p| p.skills.clone()), Some(vec![PartId(0), PartId(2), PartId(1)]));
        assert_eq!(o.fastest.map(|p| p.cost), Some(5.0));
        assert_eq!(o.slowest.map(|p| p.cost), Some(5.0));
        let mut none = |_: EtState| -> Vec<(PartId, f64)> { vec![] };
        assert_eq!(solve(2, 1.0, &mut none).fastest, None);
    }

    #[test]
    fn plan_costs_follow_the_plan() {
        let costs = step_costs(&[PartId(0), PartId(2), PartId(1)], &|at, k| {
            tiny(at).into_iter().find(|(j, _)| *j == k).map_or(f64::NAN, |(_, c)| c)
        });
        assert_eq!(costs, vec![1.0, 2.0, 4.5]);
        assert!((discounted_sum(&costs, 0.5) - 3.125).abs() < 1e-12);
    }
}
