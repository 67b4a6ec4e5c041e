//! The feasibility map: every state reachable from the empty assembly through successful skills, with every
//! (state, skill) pair evaluated once.
//!
//! This is the ground truth that learning is checked against. States are explored layer by layer (a layer is the
//! states with the same number of parts assembled); the pairs of a layer are spread over worker threads, and
//! results are stored by their position in the layer, so the map is the same for any number of threads.

use std::collections::BTreeMap;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use ipc_types::{AssemblyState, Outcome, PartId};

use crate::evaluate::{Evaluation, Twin};

/// One evaluated pair.
#[derive(Debug, Clone)]
pub struct Pair {
    pub state: AssemblyState,
    pub skill: PartId,
    pub evaluation: Evaluation,
}

/// Every reachable state's pairs, in exploration order (layer by layer, states ascending, skills ascending).
#[derive(Debug, Clone)]
pub struct FeasibilityMap {
    pub parts: usize,
    pub pairs: Vec<Pair>,
}

/// Progress of an exploration: pairs evaluated so far, and pairs known so far.
pub type Progress<'p> = &'p (dyn Fn(usize, usize) + Sync);

/// Explores the map of `twin`'s cell with `jobs` worker threads, every pair evaluated (in its skill's
/// interaction set: the same answers as the full scene's).
pub fn explore(twin: &Twin<'_>, jobs: usize, progress: Progress<'_>) -> FeasibilityMap {
    explore_with(twin, jobs, progress, &|state, skill| twin.evaluate_skill(state, skill))
}

/// The same map with every pair evaluated in the full scene: the path before locality, kept as the reference
/// that benchmarks and the equivalence tests measure against.
pub fn explore_in_full_scene(twin: &Twin<'_>, jobs: usize, progress: Progress<'_>) -> FeasibilityMap {
    explore_with(twin, jobs, progress, &|state, skill| twin.evaluate_skill_in_full_scene(state, skill))
}

fn explore_with(
    twin: &Twin<'_>,
    jobs: usize,
    progress: Progress<'_>,
    evaluate: &(dyn Fn(AssemblyState, PartId) -> Evaluation + Sync),
) -> FeasibilityMap {
    let parts = twin.cell().part_count();
    let jobs = jobs.max(1);
    let mut layer = vec![AssemblyState::EMPTY];
    let mut pairs = Vec::new();
    let done = AtomicUsize::new(0);
    while !layer.is_empty() {
        let work: Vec<(AssemblyState, PartId)> = layer
            .iter()
            .flat_map(|&state| twin.cell().part_ids().filter(move |&id| !state.contains(id)).map(move |id| (state, id)))
            .collect();
        let known = done.load(Ordering::Relaxed) + work.len();
        let results: Vec<Mutex<Option<Evaluation>>> = work.iter().map(|_| Mutex::new(None)).collect();
        let next = AtomicUsize::new(0);
        std::thread::scope(|scope| {
            for _ in 0..jobs.min(work.len().max(1)) {
                scope.spawn(|| {
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(&(state, skill)) = work.get(i) else {
                            break;
                        };
                        let evaluation = evaluate(state, skill);
                        if let Ok(mut slot) = results[i].lock() {
                            *slot = Some(evaluation);
                        }
                        progress(done.fetch_add(1, Ordering::Relaxed) + 1, known);
                    }
                });
            }
        });
        let mut successors = Vec::new();
        for ((state, skill), slot) in work.into_iter().zip(results) {
            let evaluation = slot.into_inner().ok().flatten().unwrap_or_else(Evaluation::did_not_finish);
            if evaluation.outcome.is_success() {
                successors.push(state.with(skill));
            }
            pairs.push(Pair { state, skill, evaluation });
        }
        successors.sort_unstable();
        successors.dedup();
        layer = successors;
    }
    FeasibilityMap { parts, pairs }
}

/// The map's figures, as docs/commands.md (`feasibility`) defines them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MapSummary {
    pub reachable_states: usize,
    pub feasible_pairs: usize,
    pub complete_sequences: u128,
    pub pairs_on_complete_paths: usize,
    pub dead_end_states: usize,
    pub evaluations: usize,
    pub failures_by_outcome: BTreeMap<&'static str, usize>,
}

impl FeasibilityMap {
    /// Every reachable state (the empty one, and each reached by a successful skill) with its successful skills.
    pub fn successes(&self) -> BTreeMap<AssemblyState, Vec<PartId>> {
        let mut out: BTreeMap<AssemblyState, Vec<PartId>> = BTreeMap::new();
        out.insert(AssemblyState::EMPTY, Vec::new());
        for pair in &self.pairs {
            if pair.evaluation.outcome.is_success() {
                out.entry(pair.state).or_default().push(pair.skill);
                out.entry(pair.state.with(pair.skill)).or_default();
            }
        }
        out
    }

    /// Whether each reachable state lies on a path to the full assembly, and how many complete paths leave it.
    pub fn completions(&self) -> BTreeMap<AssemblyState, u128> {
        let successes = self.successes();
        let full = AssemblyState::full(self.parts);
        let mut count: BTreeMap<AssemblyState, u128> = BTreeMap::new();
        // Larger states first: a state's successors all have one more part.
        let mut states: Vec<AssemblyState> = successes.keys().copied().collect();
        states.sort_by_key(|s| std::cmp::Reverse(s.count()));
        for state in states {
            let n = if state == full {
                1
            } else {
                successes[&state].iter().map(|&k| count.get(&state.with(k)).copied().unwrap_or(0)).sum()
            };
            count.insert(state, n);
        }
        count
    }

    pub fn summary(&self) -> MapSummary {
        let successes = self.successes();
        let completions = self.completions();
        let full = AssemblyState::full(self.parts);
        let on_path = |s: &AssemblyState| completions.get(s).copied().unwrap_or(0) > 0;
        let mut failures_by_outcome = BTreeMap::new();
        for pair in &self.pairs {
            if !pair.evaluation.outcome.is_success() {
                *failures_by_outcome.entry(pair.evaluation.outcome.name()).or_insert(0) += 1;
            }
        }
        MapSummary {
            reachable_states: successes.len(),
            feasible_pairs: self.pairs.iter().filter(|p| p.evaluation.outcome.is_success()).count(),
            complete_sequences: completions.get(&AssemblyState::EMPTY).copied().unwrap_or(0),
            pairs_on_complete_paths: self
                .pairs
                .iter()
                .filter(|p| p.evaluation.outcome.is_success() && on_path(&p.state.with(p.skill)))
                .count(),
            dead_end_states: successes.keys().filter(|s| **s != full && !on_path(s)).count(),
            evaluations: self.pairs.len(),
            failures_by_outcome,
        }
    }
}

/// A skill that succeeds in no reachable state: how it fails most often, and the first failure's evidence.
#[derive(Debug, Clone)]
pub struct NeverSucceeds {
    pub skill: PartId,
    /// Its most common outcome over the reachable states (ties: the lower code).
    pub most_common: Outcome,
    /// How many of its evaluations ended so, of how many.
    pub count: usize,
    pub evaluations: usize,
    /// The first evaluation of it (exploration order: fewest parts assembled first), its state and evidence.
    pub first_state: AssemblyState,
    pub first_evidence: ipc_types::Evidence,
}

/// Why a map has no complete sequence: the skills that never succeed, and the states where the search got stuck
/// (reached, not complete, and no skill succeeds there), the most assembled first.
#[derive(Debug, Clone)]
pub struct NoCompleteSequence {
    pub never_succeeds: Vec<NeverSucceeds>,
    pub stuck: Vec<AssemblyState>,
}

impl FeasibilityMap {
    /// The explanation of a map without a complete sequence; None when it has one.
    pub fn why_no_complete_sequence(&self) -> Option<NoCompleteSequence> {
        if self.completions().get(&AssemblyState::EMPTY).copied().unwrap_or(0) > 0 {
            return None;
        }
        let mut never_succeeds = Vec::new();
        for skill in (0..self.parts).filter_map(|i| u8::try_from(i).ok()).map(PartId) {
            let tried: Vec<&Pair> = self.pairs.iter().filter(|p| p.skill == skill).collect();
            if tried.is_empty() || tried.iter().any(|p| p.evaluation.outcome.is_success()) {
                continue;
            }
            let mut by_outcome: BTreeMap<u8, usize> = BTreeMap::new();
            for p in &tried {
                *by_outcome.entry(p.evaluation.outcome.code()).or_insert(0) += 1;
            }
            let (code, count) = by_outcome.iter().fold((0, 0), |best, (&c, &n)| if n > best.1 { (c, n) } else { best });
            let first = tried[0];
            never_succeeds.push(NeverSucceeds {
                skill,
                most_common: Outcome::from_code(code).unwrap_or(Outcome::Error),
                count,
                evaluations: tried.len(),
                first_state: first.state,
                first_evidence: first.evaluation.evidence.clone(),
            });
        }
        let full = AssemblyState::full(self.parts);
        let mut stuck: Vec<AssemblyState> = self
            .successes()
            .into_iter()
            .filter(|(state, ok)| *state != full && ok.is_empty())
            .map(|(state, _)| state)
            .collect();
        stuck.sort_by_key(|s| (std::cmp::Reverse(s.count()), s.0));
        Some(NoCompleteSequence { never_succeeds, stuck })
    }
}

/// A transit checked on a complete path: from the end of `from` (None: home) to the start of `to`, in `state`.
#[derive(Debug, Clone)]
pub struct Transit {
    pub state: AssemblyState,
    pub from: Option<PartId>,
    pub to: PartId,
    pub evaluation: Evaluation,
}

impl FeasibilityMap {
    /// Every transit that a complete sequence makes: between each pair of consecutive skills on a complete path
    /// (and from home to each first skill), evaluated in the state where it happens.
    pub fn transits_on_complete_paths(&self, twin: &Twin<'_>) -> Vec<Transit> {
        let completions = self.completions();
        let on_path = |s: AssemblyState| completions.get(&s).copied().unwrap_or(0) > 0;
        let edges: Vec<(AssemblyState, PartId)> = self
            .pairs
            .iter()
            .filter(|p| p.evaluation.outcome.is_success() && on_path(p.state.with(p.skill)))
            .map(|p| (p.state, p.skill))
            .collect();
        let mut transits = Vec::new();
        for &(state, to) in &edges {
            let previous: Vec<Option<PartId>> = if state == AssemblyState::EMPTY {
                vec![None]
            } else {
                // A skill `from` that led into `state` on a complete path.
                edges.iter().filter(|(before, from)| before.with(*from) == state).map(|&(_, from)| Some(from)).collect()
            };
            for from in previous {
                let evaluation = twin.evaluate_transit(state, from, to);
                transits.push(Transit { state, from, to, evaluation });
            }
        }
        transits
    }
}

impl FeasibilityMap {
    /// Every transit a learning agent can ask of the twin: into each successful skill of each reachable state,
    /// from home in the empty state, else from the end of each skill that led into that state with success. The
    /// agent reaches a state only through successful skills, and asks a transit only into a skill the twin passed
    /// there, so it asks no other. Ordered like the pairs (state, then skill), then by the skill before.
    pub fn transits_into_feasible_skills(&self, twin: &Twin<'_>) -> Vec<Transit> {
        let succeeded = |p: &&Pair| p.evaluation.outcome.is_success();
        let mut transits = Vec::new();
        for pair in self.pairs.iter().filter(succeeded) {
            let (state, to) = (pair.state, pair.skill);
            let previous: Vec<Option<PartId>> = if state == AssemblyState::EMPTY {
                vec![None]
            } else {
                let mut before: Vec<PartId> = self
                    .pairs
                    .iter()
                    .filter(succeeded)
                    .filter(|p| p.state.with(p.skill) == state)
                    .map(|p| p.skill)
                    .collect();
                before.sort_unstable();
                before.into_iter().map(Some).collect()
            };
            for from in previous {
                let evaluation = twin.evaluate_transit(state, from, to);
                transits.push(Transit { state, from, to, evaluation });
            }
        }
        transits
    }
}
