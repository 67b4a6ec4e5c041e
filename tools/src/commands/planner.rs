//! `twinplan planner`: the planner role.

use std::time::Duration;

use anyhow::anyhow;
use planner::Hyperparameters;
use planner::daemon::{PlannerEnd, PlannerOptions, run as run_planner};
use serde::Serialize;

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, PlannerArgs};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct PlannerSummary {
    end: String,
    phase1: Phase1Summary,
    journal_records: u64,
    requests_sent: u64,
    timeouts: u64,
    refused_cells: u64,
    answered_from_journal: u64,
    torn_record_dropped: bool,
    dropped_twin_results: Option<usize>,
    dropped_timings: Option<usize>,
}

#[derive(Debug, Serialize)]
struct Phase1Summary {
    episodes: u64,
    evaluations: usize,
}

pub fn run(global: &Global, args: &PlannerArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let options = PlannerOptions {
        data: args.data.clone(),
        ipc_prefix: global.ipc_prefix.clone(),
        ipc_root: args.ipc_root.clone(),
        seed: args.seed,
        params: Hyperparameters::default(),
        phase1_max_episodes: args.phase1_episodes,
        eval_timeout: Duration::from_millis(args.eval_timeout_ms.max(1)),
        snapshot_every: args.snapshot_every,
    };
    let report = run_planner(&loaded.cell, &options)
        .map_err(|e| if e.is_bad_data() { Failure::BadInput(anyhow!(e)) } else { Failure::Internal(anyhow!(e)) })?;
    let summary = PlannerSummary {
        end: match report.end {
            PlannerEnd::Phase1(end) => format!("phase1 {end:?}").to_lowercase(),
            PlannerEnd::TerminationRequested => "termination requested".into(),
        },
        phase1: Phase1Summary {
            episodes: report.twin_episodes,
            evaluations: report.state.evaluations.skill_count() + report.state.evaluations.transit_count(),
        },
        journal_records: report.journal_records,
        requests_sent: report.stats.sent,
        timeouts: report.stats.timeouts,
        refused_cells: report.stats.refused_cells,
        answered_from_journal: report.stats.replayed,
        torn_record_dropped: report.torn_record_dropped,
        dropped_twin_results: report.changed_cell.map(|d| d.twin_results),
        dropped_timings: report.changed_cell.map(|d| d.timings),
    };
    emit(global, &summary, |s| {
        println!("planner: {} after {} twin episodes, {} evaluations", s.end, s.phase1.episodes, s.phase1.evaluations);
        println!(
            "  journal: {} records; {} requests sent, {} timed out, {} answered from the journal",
            s.journal_records, s.requests_sent, s.timeouts, s.answered_from_journal
        );
    })
}
