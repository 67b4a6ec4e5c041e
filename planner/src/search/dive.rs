//! The search's incumbents: a depth-first dive to a first plan that remembers the nodes it proved dead, the
//! caller's hint followed where it is allowed, and moves of runs of skills that make a plan cheaper.

use std::collections::{HashMap, HashSet};

use ipc_types::PartId;

use super::costs::{Costs, Fixed, RESOLUTION};
use crate::tables::EtState;

/// The longest run of consecutive skills that [`improve`] moves as one.
const MOVED_RUN: usize = 6;

/// Feasibility checks one [`improve`] may make: a check walks the changed part of the plan.
const IMPROVE_CHECKS: usize = 20_000;

/// A better plan near `plan` (from `from`): moves of a run of up to [`MOVED_RUN`] consecutive skills to another
/// place (Or-opt; costs are asymmetric, so no run is reversed), each kept only if it costs less and every step of
/// the changed part is still one `steps_at` allows, until no move helps. A dive ends at the first plan it meets,
/// often one sub-assembly out of place; this is what brings its incumbent to within rounding of the optimum on
/// the generated cells, so that the search prunes with it.
pub(super) fn improve<S>(
    from: EtState,
    plan: Vec<PartId>,
    cost: f64,
    costs: &Costs,
    steps_at: &mut dyn FnMut(EtState) -> Result<Vec<PartId>, S>,
) -> Result<(Vec<PartId>, f64), S> {
    let total = |p: &[PartId]| -> f64 {
        let mut last = from.last;
        let mut sum = 0.0;
        for &k in p {
            sum = costs.advance(sum, last, k);
            last = Some(k);
        }
        sum
    };
    let mut known: HashMap<EtState, Vec<PartId>, Fixed> = HashMap::default();
    let mut allows = |at: EtState, k: PartId| -> Result<bool, S> {
        if let Some(steps) = known.get(&at) {
            return Ok(steps.contains(&k));
        }
        let steps = steps_at(at)?;
        let ok = steps.contains(&k);
        known.insert(at, steps);
        Ok(ok)
    };
    let (mut plan, mut cost) = (plan, cost);
    let mut checks = 0usize;
    let n = plan.len();
    let mut improved = true;
    while improved && checks < IMPROVE_CHECKS {
        improved = false;
        'moves: for run in 1..=MOVED_RUN.min(n.saturating_sub(1)) {
            for i in 0..=n - run {
                for j in 0..=n - run {
                    if j == i {
                        continue;
                    }
                    let mut candidate: Vec<PartId> = plan[..i].iter().chain(&plan[i + run..]).copied().collect();
                    candidate.splice(j..j, plan[i..i + run].iter().copied());
                    let c = total(&candidate);
                    if c >= cost - RESOLUTION * cost.abs().max(1.0) {
                        continue;
                    }
                    checks += 1;
                    // The steps before the first changed place are the plan's own.
                    let first = i.min(j);
                    let mut at = plan[..first].iter().fold(from, |at, &k| at.after(k));
                    let mut ok = true;
                    for &k in &candidate[first..] {
                        if !allows(at, k)? {
                            ok = false;
                            break;
                        }
                        at = at.after(k);
                    }
                    if ok {
                        (plan, cost) = (candidate, c);
                        improved = true;
                        break 'moves;
                    }
                    if checks >= IMPROVE_CHECKS {
                        break 'moves;
                    }
                }
            }
        }
    }
    Ok((plan, cost))
}

/// `hint`'s order of the skills not yet assembled at `from`, and its cost, where every step of it is one
/// `steps_at` allows and it completes the assembly.
pub(super) fn follow<S>(
    full: ipc_types::AssemblyState,
    from: EtState,
    hint: &[PartId],
    costs: &Costs,
    steps_at: &mut dyn FnMut(EtState) -> Result<Vec<PartId>, S>,
) -> Result<Option<(Vec<PartId>, f64)>, S> {
    if hint.is_empty() {
        return Ok(None);
    }
    let plan: Vec<PartId> = hint.iter().copied().filter(|&k| !from.state.contains(k)).collect();
    let (mut at, mut cost) = (from, 0.0);
    for &k in &plan {
        if at.state.contains(k) || !steps_at(at)?.contains(&k) {
            return Ok(None);
        }
        cost = costs.advance(cost, at.last, k);
        at = at.after(k);
    }
    Ok((at.assembled() == full && cost.is_finite()).then_some((plan, cost)))
}

/// A first complete plan: a depth-first dive that takes, at each node, the step of least cost plus bound (ties
/// to the lowest id), and backs out of a node whose every step was tried, remembering it in `dead` so that no
/// later dive (nor the best-first search) enters it again. With that memory the dive is complete: it finds a plan
/// whenever one exists, unless it visits `budget` nodes first. `g` is the time at `from`: the plan's cost is its
/// completion time from the search's start.
pub(super) fn dive<S>(
    full: ipc_types::AssemblyState,
    from: EtState,
    g: f64,
    costs: &Costs,
    steps_at: &mut dyn FnMut(EtState) -> Result<Vec<PartId>, S>,
    budget: usize,
    dead: &mut HashSet<EtState, Fixed>,
) -> Result<Option<(Vec<PartId>, f64)>, S> {
    // Each level: the node, its cost so far, and its children left to try, best last.
    type Level = (EtState, f64, Vec<(f64, PartId)>);
    let mut stack: Vec<Level> = Vec::new();
    let children = |at: EtState, g: f64, steps: Vec<PartId>| -> Vec<(f64, PartId)> {
        let mut out: Vec<(f64, PartId)> = steps
            .into_iter()
            .map(|k| {
                let f = if costs.waits() {
                    costs.estimate(at.after(k), costs.advance(g, at.last, k))
                } else {
                    costs.step(at.last, k) + costs.bound(at.after(k))
                };
                (f, k)
            })
            .filter(|(f, _)| f.is_finite())
            .collect();
        out.sort_by(|a, b| b.0.total_cmp(&a.0).then(b.1.cmp(&a.1)));
        out
    };
    if dead.contains(&from) {
        return Ok(None);
    }
    let first = steps_at(from)?;
    // Without waits the dive counts from 0 and the caller's time is added once, as it always was.
    let g = if costs.waits() { g } else { 0.0 };
    stack.push((from, g, children(from, g, first)));
    let mut visited = 1usize;
    while let Some((at, g, rest)) = stack.last_mut() {
        if at.assembled() == full {
            let plan: Vec<PartId> = stack.iter().skip(1).filter_map(|(n, _, _)| n.last).collect();
            let cost = stack.last().map_or(0.0, |(_, g, _)| *g);
            return Ok(Some((plan, cost)));
        }
        let (at, g) = (*at, *g);
        match rest.pop() {
            Some((_, k)) => {
                let next = at.after(k);
                if dead.contains(&next) {
                    continue;
                }
                if visited >= budget {
                    return Ok(None);
                }
                visited += 1;
                let steps = steps_at(next)?;
                let g = costs.advance(g, at.last, k);
                stack.push((next, g, children(next, g, steps)));
            }
            None => {
                // Every way on from here was tried: nothing completes from this node.
                dead.insert(at);
                stack.pop();
            }
        }
    }
    Ok(None)
}
