//! The feasible states as the learner knows them, and the dynamic program over them.

use std::collections::{BTreeMap, BTreeSet};

use ipc_types::{AssemblyState, PartId};

use crate::learning::LearningState;
use crate::supply::Supply;
use crate::tables::{EtState, unassembled};

use super::pair_index;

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
pub(super) const START: usize = 0;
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
            if at.assembled() != full {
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

    /// The graph of every skill the twin has not ruled out (an unknown one counts as possible): where the map may
    /// still find a completion.
    pub fn possible(ls: &LearningState) -> StateGraph {
        StateGraph::build(ls.parts(), |at| {
            unassembled(at.state, ls.parts())
                .filter(|&k| {
                    !ls.flags.is_flagged(at.state, k)
                        && ls.known_skill(at.state, k).is_none_or(|o| o.is_success())
                        && ls.known_transit(at.state, at.last, k).is_none_or(|o| o.is_success())
                })
                .map(|k| (k, true))
                .collect()
        })
    }

    /// The index of node `at`, if the graph has it.
    pub fn node_of(&self, at: EtState) -> Option<usize> {
        self.nodes.iter().position(|n| *n == at)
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
            if self.nodes[i].assembled() == full {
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
        let from = self.node_of(at)?;
        let (mut value, mut choice) = (Vec::new(), Vec::new());
        self.solve(cost, &mut value, &mut choice);
        self.follow(from, &value, &choice)
    }

    /// The plan of least completion time from node `at` where skills wait for their parts (`supply` as seen from
    /// the product's time at `at`), and that time; [`Self::best_plan_from`] where nothing waits.
    pub fn best_plan_supplied(
        &self,
        at: EtState,
        supply: &Supply,
        cost: impl Fn(&Edge) -> f64,
    ) -> Option<(Vec<PartId>, f64)> {
        if !supply.waits() {
            return self.best_plan_from(at, cost);
        }
        let from = self.node_of(at)?;
        let (mut time, mut reached_by) = (Vec::new(), Vec::new());
        let end = self.earliest(from, supply, cost, &mut time, &mut reached_by)?;
        let mut plan = Vec::new();
        let mut node = end;
        while node != from {
            let (before, e) = reached_by[node];
            plan.push(self.edges[e].skill);
            node = before;
        }
        plan.reverse();
        Some((plan, time[end]))
    }

    /// The least completion time from node `from` to the full assembly where skills wait for their parts: the
    /// forward pass over the nodes in discovery order (each edge adds a part, so every node is reached only from
    /// earlier ones), keeping each node's earliest completion, which is exact (`crate::supply`). Ties go to the
    /// node discovered first and to the lowest skill id.
    pub fn least_completion(&self, from: EtState, supply: &Supply, cost: impl Fn(&Edge) -> f64) -> f64 {
        let Some(from) = self.node_of(from) else { return f64::INFINITY };
        let (mut time, mut reached_by) = (Vec::new(), Vec::new());
        self.earliest(from, supply, cost, &mut time, &mut reached_by).map_or(f64::INFINITY, |end| time[end])
    }

    /// The forward pass of [`Self::least_completion`] into reused buffers; the full node reached first, if any.
    fn earliest(
        &self,
        from: usize,
        supply: &Supply,
        cost: impl Fn(&Edge) -> f64,
        time: &mut Vec<f64>,
        reached_by: &mut Vec<(usize, usize)>,
    ) -> Option<usize> {
        let full = AssemblyState::full(self.parts);
        time.clear();
        time.resize(self.nodes.len(), f64::INFINITY);
        reached_by.clear();
        reached_by.resize(self.nodes.len(), (NONE, NONE));
        time[from] = 0.0;
        let mut end: Option<usize> = None;
        for i in from..self.nodes.len() {
            if !time[i].is_finite() {
                continue;
            }
            if self.nodes[i].assembled() == full {
                if end.is_none_or(|e| time[i] < time[e]) {
                    end = Some(i);
                }
                continue;
            }
            let base = self.first[i];
            for (j, e) in self.edges_of(i).iter().enumerate() {
                let t = supply.after(time[i], e.skill, cost(e));
                let to = e.to as usize;
                if t < time[to] {
                    time[to] = t;
                    reached_by[to] = (i, base + j);
                }
            }
        }
        end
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
    plan_pairs_after(parts, None, plan)
}

/// The pair indices of a plan's steps, the first after `last`.
pub fn plan_pairs_after(parts: usize, mut last: Option<PartId>, plan: &[PartId]) -> Vec<usize> {
    plan.iter()
        .map(|&k| {
            let p = pair_index(parts, last, k);
            last = Some(k);
            p
        })
        .collect()
}
