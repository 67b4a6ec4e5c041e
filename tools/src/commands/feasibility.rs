//! `twinplan feasibility`: the full map of what the twin allows, with the figures of docs/commands.md.

use std::collections::BTreeMap;
use std::time::Instant;

use serde::Serialize;

use ipc_types::{Evidence, Outcome};
use twin_sim::{Transit, Twin, explore};

use super::load_cell;
use crate::Outcome as CommandOutcome;
use crate::cli::{FeasibilityArgs, Global};
use crate::exit::Failure;
use crate::output::emit;
use crate::progress::counter;

#[derive(Debug, Serialize)]
struct FeasibilityReport {
    cell: String,
    fingerprint: String,
    parts: usize,
    /// The parts' names by id (a state's bit i is `part_names[i]`).
    part_names: Vec<String>,
    reachable_states: usize,
    feasible_pairs: usize,
    complete_sequences: u128,
    pairs_on_complete_paths: usize,
    dead_end_states: usize,
    evaluations: usize,
    failures_by_outcome: BTreeMap<&'static str, usize>,
    /// Transits between consecutive skills on complete sequences (and from home), and how many fail.
    transits_checked: usize,
    transit_failures: Vec<TransitReport>,
    jobs: usize,
    wall_ms: f64,
    /// Without a complete sequence: why (null when there is one).
    no_complete_sequence: Option<NoCompleteReport>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pairs: Option<Vec<PairReport>>,
    #[serde(skip_serializing_if = "Option::is_none")]
    transits: Option<Vec<TransitReport>>,
}

#[derive(Debug, Serialize)]
struct TransitReport {
    assembled: Vec<String>,
    from: Option<String>,
    to: String,
    outcome: Outcome,
    evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct NoCompleteReport {
    /// Skills that succeed in no reachable state.
    never_succeeds: Vec<NeverSucceedsReport>,
    /// Reachable, incomplete states where no skill succeeds, the most assembled first.
    stuck_states: Vec<Vec<String>>,
}

#[derive(Debug, Serialize)]
struct NeverSucceedsReport {
    skill: String,
    most_common_outcome: Outcome,
    of_evaluations: String,
    first_assembled: Vec<String>,
    first_evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct PairReport {
    assembled: Vec<String>,
    skill: String,
    outcome: Outcome,
    evidence: Evidence,
    sim_time_s: f64,
}

pub fn run(global: &Global, args: &FeasibilityArgs) -> CommandOutcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let twin = Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?;
    let jobs = args.jobs.unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get())).max(1);
    let progress = counter(global, "evaluating");
    let started = Instant::now();
    let map = explore(&twin, jobs, &|done, known| progress.update(done, known));
    let wall_ms = started.elapsed().as_secs_f64() * 1000.0;
    progress.finish();
    let summary = map.summary();
    let names = |state: ipc_types::AssemblyState| state.parts().map(|id| cell.part(id).name.clone()).collect();
    let transit_report = |t: &Transit| TransitReport {
        assembled: names(t.state),
        from: t.from.map(|f| cell.part(f).name.clone()),
        to: cell.part(t.to).name.clone(),
        outcome: t.evaluation.outcome,
        evidence: t.evaluation.evidence.clone(),
    };
    let transits = map.transits_on_complete_paths(&twin);
    let transit_failures =
        transits.iter().filter(|t| !t.evaluation.outcome.is_success()).map(transit_report).collect::<Vec<_>>();
    let listed_transits = args
        .list_transits
        .then(|| map.transits_into_feasible_skills(&twin).iter().map(transit_report).collect::<Vec<_>>());
    let report = FeasibilityReport {
        cell: cell.name.clone(),
        fingerprint: cell.fingerprint.hex16(),
        parts: map.parts,
        part_names: cell.parts.iter().map(|p| p.name.clone()).collect(),
        reachable_states: summary.reachable_states,
        feasible_pairs: summary.feasible_pairs,
        complete_sequences: summary.complete_sequences,
        pairs_on_complete_paths: summary.pairs_on_complete_paths,
        dead_end_states: summary.dead_end_states,
        evaluations: summary.evaluations,
        failures_by_outcome: summary.failures_by_outcome,
        transits_checked: transits.len(),
        transit_failures,
        jobs,
        wall_ms,
        no_complete_sequence: map.why_no_complete_sequence().map(|why| NoCompleteReport {
            never_succeeds: why
                .never_succeeds
                .iter()
                .map(|n| NeverSucceedsReport {
                    skill: cell.part(n.skill).name.clone(),
                    most_common_outcome: n.most_common,
                    of_evaluations: format!("{} of {}", n.count, n.evaluations),
                    first_assembled: names(n.first_state),
                    first_evidence: n.first_evidence.clone(),
                })
                .collect(),
            stuck_states: why.stuck.iter().map(|s| names(*s)).collect(),
        }),
        pairs: args.list.then(|| {
            map.pairs
                .iter()
                .map(|p| PairReport {
                    assembled: names(p.state),
                    skill: cell.part(p.skill).name.clone(),
                    outcome: p.evaluation.outcome,
                    evidence: p.evaluation.evidence.clone(),
                    sim_time_s: p.evaluation.sim_time_s,
                })
                .collect()
        }),
        transits: listed_transits,
    };
    emit(global, &report, |r| {
        println!(
            "cell {} ({} parts), {} evaluations in {:.0} ms with {} jobs",
            r.cell, r.parts, r.evaluations, r.wall_ms, r.jobs
        );
        println!("  reachable states        {}", r.reachable_states);
        println!("  feasible pairs          {}", r.feasible_pairs);
        println!("  complete sequences      {}", r.complete_sequences);
        println!("  pairs on complete paths {}", r.pairs_on_complete_paths);
        println!("  dead-end states         {}", r.dead_end_states);
        for (outcome, n) in &r.failures_by_outcome {
            println!("  {outcome:<23} {n}");
        }
        println!("  transits on complete paths: {} checked, {} failed", r.transits_checked, r.transit_failures.len());
        if let Some(why) = &r.no_complete_sequence {
            println!("no complete sequence:");
            for n in &why.never_succeeds {
                let first = if n.first_assembled.is_empty() {
                    "with nothing assembled".to_string()
                } else {
                    format!("with [{}] assembled", n.first_assembled.join(","))
                };
                println!(
                    "  {} never succeeds: mostly {} ({}); first, {first}: {}",
                    n.skill, n.most_common_outcome, n.of_evaluations, n.first_evidence.message
                );
            }
            // The deepest states say where the search got stuck; all of them are in the JSON.
            const SHOWN: usize = 5;
            for s in why.stuck_states.iter().take(SHOWN) {
                println!("  stuck with [{}] assembled: no skill succeeds there", s.join(","));
            }
            if why.stuck_states.len() > SHOWN {
                println!("  and {} more stuck states (`--format json` lists them)", why.stuck_states.len() - SHOWN);
            }
        }
        for t in &r.transit_failures {
            println!("    {}", t.evidence.message);
        }
        if let Some(pairs) = &r.pairs {
            for p in pairs {
                let state = if p.assembled.is_empty() { "-".to_string() } else { p.assembled.join(",") };
                println!("  [{state}] {} {} {}", p.skill, p.outcome, p.evidence.message);
            }
        }
        if let Some(transits) = &r.transits {
            for t in transits {
                let state = if t.assembled.is_empty() { "-".to_string() } else { t.assembled.join(",") };
                let from = t.from.as_deref().unwrap_or("home");
                println!("  [{state}] {from} -> {} {} {}", t.to, t.outcome, t.evidence.message);
            }
        }
    })
}
