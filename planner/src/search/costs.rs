//! What the search pays and what it may expect to pay: the pair costs (a step's skill after the one before it,
//! with the pairs no complete plan holds left out), the supply's waits, and the admissible, consistent bound of a
//! node from the entry, exit and assignment relaxations (dual potentials by the Hungarian method).

use std::hash::BuildHasherDefault;

use ipc_types::PartId;

use crate::supply::Supply;
use crate::tables::EtState;

/// A deterministic hasher: the search's maps are only looked up, never iterated, so any fixed hasher keeps the search
/// a function of its inputs.
pub(super) type Fixed = BuildHasherDefault<std::collections::hash_map::DefaultHasher>;

/// A relative margin under which two costs count as equal: a plan must beat the incumbent by more than rounding.
pub(super) const RESOLUTION: f64 = 1e-12;

/// The pair costs and the bound derived from them.
pub struct Costs {
    parts: usize,
    /// `cost(last, skill)` by [`pair_slot`]; infinite for a step that may not be taken.
    table: Vec<f64>,
    /// For each skill, its possible predecessors (None: the start) by rising cost.
    entries: Vec<Vec<(Option<PartId>, f64)>>,
    /// For each predecessor (index 0: the start, i + 1: skill i), its possible successors by rising cost.
    exits: Vec<Vec<(PartId, f64)>>,
    /// The assignment relaxation's dual potentials: `entering[k] + leaving[j] <= cost(j, k)` for every pair,
    /// `leaving <= 0` (index 0: the start, i + 1: skill i).
    entering: Vec<f64>,
    leaving: Vec<f64>,
    /// For each skill, its predecessors by rising reduced cost `cost(j, k) - entering[k] - leaving[j]`.
    reduced_entries: Vec<Vec<(Option<PartId>, f64)>>,
    /// When each skill's part arrives, seconds after the search's start node; empty when nothing waits.
    arrivals: Vec<f64>,
}

impl std::fmt::Debug for Costs {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Costs").field("parts", &self.parts).finish_non_exhaustive()
    }
}

/// Where the pair (`skill` after `last`) sits in a table of `(parts + 1) * parts`: row 0 for the first skill.
fn pair_slot(parts: usize, last: Option<PartId>, skill: PartId) -> usize {
    last.map_or(0, |j| j.index() + 1) * parts + skill.index()
}

impl Costs {
    /// `cost(last, skill)`: the cost of `skill` right after `last` (None: first); an infinite cost is a step that
    /// may not be taken.
    pub fn new(parts: usize, cost: &dyn Fn(Option<PartId>, PartId) -> f64) -> Costs {
        Costs::ruled(parts, cost, &|_, _| true)
    }

    /// The same, where `may_follow(j, k)` is false for the pairs that no complete plan can hold (`k` right after
    /// `j`), as the twin's rules say (`EvaluationCache::may_follow`): they cost nothing to a plan, and taking them
    /// out of the relaxations is what makes the bound see that every sub-assembly must be left for another.
    pub fn ruled(
        parts: usize,
        cost: &dyn Fn(Option<PartId>, PartId) -> f64,
        may_follow: &dyn Fn(PartId, PartId) -> bool,
    ) -> Costs {
        let ids: Vec<PartId> = (0..parts).filter_map(|i| u8::try_from(i).ok()).map(PartId).collect();
        let mut table = vec![f64::INFINITY; (parts + 1) * parts];
        for &k in &ids {
            table[pair_slot(parts, None, k)] = cost(None, k);
            for &j in ids.iter().filter(|&&j| j != k) {
                if may_follow(j, k) {
                    table[pair_slot(parts, Some(j), k)] = cost(Some(j), k);
                }
            }
        }
        let cost = |last: Option<PartId>, k: PartId| table[pair_slot(parts, last, k)];
        let by_cost = |a: &f64, b: &f64| a.total_cmp(b);
        let entries: Vec<Vec<(Option<PartId>, f64)>> = ids
            .iter()
            .map(|&k| {
                let mut row: Vec<(Option<PartId>, f64)> = std::iter::once(None)
                    .chain(ids.iter().filter(|&&j| j != k).map(|&j| Some(j)))
                    .map(|j| (j, cost(j, k)))
                    .filter(|(_, c)| c.is_finite())
                    .collect();
                row.sort_by(|a, b| by_cost(&a.1, &b.1));
                row
            })
            .collect();
        let exits = std::iter::once(None)
            .chain(ids.iter().map(|&j| Some(j)))
            .map(|j| {
                let mut row: Vec<(PartId, f64)> = ids
                    .iter()
                    .filter(|&&k| Some(k) != j)
                    .map(|&k| (k, cost(j, k)))
                    .filter(|(_, c)| c.is_finite())
                    .collect();
                row.sort_by(|a, b| by_cost(&a.1, &b.1));
                row
            })
            .collect();
        let (entering, leaving) = assignment_potentials(parts, &cost);
        let reduced_entries = entries
            .iter()
            .enumerate()
            .map(|(k, row)| {
                let mut row: Vec<(Option<PartId>, f64)> = row
                    .iter()
                    .map(|&(j, c)| (j, (c - entering[k] - leaving[j.map_or(0, |j| j.index() + 1)]).max(0.0)))
                    .collect();
                row.sort_by(|a, b| by_cost(&a.1, &b.1));
                row
            })
            .collect();
        Costs { parts, table, entries, exits, entering, leaving, reduced_entries, arrivals: Vec::new() }
    }

    /// The same costs where each skill waits for its part: `supply` as seen from the search's start node
    /// ([`Supply::since`] the time the product has been in the cell). A plan's cost is then its completion time.
    #[must_use]
    pub fn with_supply(self, supply: &Supply) -> Costs {
        let arrivals = if supply.waits() { supply.arrivals(self.parts) } else { Vec::new() };
        Costs { arrivals, ..self }
    }

    /// Whether some skill may wait for its part.
    pub fn waits(&self) -> bool {
        !self.arrivals.is_empty()
    }

    /// When `skill` right after `last` ends, the robot free at `g`: its start is the later of `g` and its part's
    /// arrival. Without waits, `g + step` to the last bit.
    pub fn advance(&self, g: f64, last: Option<PartId>, skill: PartId) -> f64 {
        let step = self.step(last, skill);
        match self.arrivals.get(skill.index()) {
            Some(&arrival) => g.max(arrival) + step,
            None => g + step,
        }
    }

    /// The least completion time of any plan through `at`, reached at `g`: `g` plus the bound on the rest, and,
    /// where skills wait, no less than any remaining part's arrival plus its skill's cheapest entry (it cannot end
    /// before). That second term never decreases along a plan (a step that takes a part ends after that term, and
    /// the cheapest entries of the rest can only rise), so the estimate stays admissible and never falls from a
    /// node to its successor.
    pub fn estimate(&self, at: EtState, g: f64) -> f64 {
        let rest = g + self.bound(at);
        if self.arrivals.is_empty() {
            return rest;
        }
        let remaining = ipc_types::AssemblyState::full(self.parts).0 & !at.state.0;
        let in_rest = |j: PartId| remaining & (1u128 << j.0) != 0;
        let mut latest: f64 = 0.0;
        for k in (0..self.parts).filter(|&i| remaining & (1u128 << i) != 0) {
            let cheapest = self.entries[k].iter().find(|(j, _)| match j {
                None => at.last.is_none() && at.state.0 == 0,
                Some(j) => Some(*j) == at.last || in_rest(*j),
            });
            match cheapest {
                Some((_, c)) => latest = latest.max(self.arrivals[k] + c),
                None => return f64::INFINITY,
            }
        }
        rest.max(latest)
    }

    pub fn step(&self, last: Option<PartId>, skill: PartId) -> f64 {
        self.table.get(pair_slot(self.parts, last, skill)).copied().unwrap_or(f64::INFINITY)
    }

    /// The admissible bound on the rest of a plan from `at` (see the module's text); infinite when some remaining
    /// skill has no possible entry at all.
    pub fn bound(&self, at: EtState) -> f64 {
        let full = ipc_types::AssemblyState::full(self.parts);
        let remaining = full.0 & !at.state.0;
        if remaining == 0 {
            return 0.0;
        }
        let in_rest = |j: PartId| remaining & (1u128 << j.0) != 0;
        let mut entry = 0.0;
        for k in (0..self.parts).filter(|&i| remaining & (1u128 << i) != 0) {
            let cheapest = self.entries[k].iter().find(|(j, _)| match j {
                None => at.last.is_none() && at.state.0 == 0,
                Some(j) => Some(*j) == at.last || in_rest(*j),
            });
            match cheapest {
                Some((_, c)) => entry += c,
                None => return f64::INFINITY,
            }
        }
        let mut exit = 0.0;
        let mut largest: f64 = 0.0;
        let leavers = std::iter::once(at.last.map(|j| j.index() + 1).unwrap_or(0))
            .chain((0..self.parts).filter(|&i| remaining & (1u128 << i) != 0).map(|i| i + 1));
        for from in leavers {
            let cheapest = self.exits[from].iter().find(|(k, _)| in_rest(*k) && from != k.index() + 1);
            if let Some((_, c)) = cheapest {
                exit += c;
                largest = largest.max(*c);
            }
            // A skill with no exit into the rest can only be the final one, which the largest term stands for.
        }
        // The assignment bound: every remaining skill is entered once, and every predecessor left at most once
        // (the leaving potentials are at most 0, so counting all of them, the final one included, stays below).
        let mut assigned = self.leaving[at.last.map_or(0, |j| j.index() + 1)];
        for k in (0..self.parts).filter(|&i| remaining & (1u128 << i) != 0) {
            assigned += self.entering[k] + self.leaving[k + 1];
            let cheapest = self.reduced_entries[k].iter().find(|(j, _)| match j {
                None => at.last.is_none() && at.state.0 == 0,
                Some(j) => Some(*j) == at.last || in_rest(*j),
            });
            assigned += cheapest.map_or(0.0, |(_, c)| *c);
        }
        entry.max(exit - largest).max(assigned)
    }
}

/// Dual potentials of the assignment relaxation (every skill entered once, from the start or another skill, each
/// predecessor used at most once), by the Hungarian method with potentials (Kuhn 1955; the shortest augmenting
/// path form of Jonker and Volgenant): successors are the rows, predecessors (the start and every skill) the
/// columns. Pairs that may not be taken cost a large finite number here, which can only weaken the bound.
fn assignment_potentials(parts: usize, cost: &dyn Fn(Option<PartId>, PartId) -> f64) -> (Vec<f64>, Vec<f64>) {
    let (n, m) = (parts, parts + 1);
    if n == 0 {
        return (Vec::new(), vec![0.0; m]);
    }
    let column = |c: usize| if c == 0 { None } else { u8::try_from(c - 1).ok().map(PartId) };
    let finite_max = (0..n)
        .flat_map(|k| (0..m).map(move |c| (k, c)))
        .filter_map(|(k, c)| {
            let j = column(c);
            let k = PartId(u8::try_from(k).ok()?);
            (j != Some(k)).then(|| cost(j, k)).filter(|x| x.is_finite())
        })
        .fold(0.0f64, f64::max);
    let big = 1e3 * (finite_max + 1.0);
    let a = |k: usize, c: usize| -> f64 {
        let j = column(c);
        match u8::try_from(k).ok().map(PartId) {
            Some(k) if j != Some(k) => Some(cost(j, k)).filter(|x| x.is_finite()).unwrap_or(big),
            _ => big,
        }
    };
    // 1-based arrays, as the method is usually written: row 0 and column 0 are the sentinel.
    let mut u = vec![0.0; n + 1];
    let mut v = vec![0.0; m + 1];
    let mut row_of = vec![0usize; m + 1];
    let mut way = vec![0usize; m + 1];
    for i in 1..=n {
        row_of[0] = i;
        let mut j0 = 0usize;
        let mut min_v = vec![f64::INFINITY; m + 1];
        let mut used = vec![false; m + 1];
        loop {
            used[j0] = true;
            let i0 = row_of[j0];
            let mut delta = f64::INFINITY;
            let mut j1 = 0usize;
            for j in 1..=m {
                if !used[j] {
                    let reduced = a(i0 - 1, j - 1) - u[i0] - v[j];
                    if reduced < min_v[j] {
                        min_v[j] = reduced;
                        way[j] = j0;
                    }
                    if min_v[j] < delta {
                        delta = min_v[j];
                        j1 = j;
                    }
                }
            }
            for j in 0..=m {
                if used[j] {
                    u[row_of[j]] += delta;
                    v[j] -= delta;
                } else {
                    min_v[j] -= delta;
                }
            }
            j0 = j1;
            if row_of[j0] == 0 {
                break;
            }
        }
        loop {
            let j1 = way[j0];
            row_of[j0] = row_of[j1];
            j0 = j1;
            if j0 == 0 {
                break;
            }
        }
    }
    // A hair below the exact duals, so that rounding never lifts the bound above a true cost.
    let entering: Vec<f64> = u[1..].iter().map(|x| x - 1e-9 * x.abs().max(1.0)).collect();
    let leaving: Vec<f64> = v[1..].iter().map(|x| x.min(0.0)).collect();
    (entering, leaving)
}
