//! `twinplan optimum`: the fastest complete plan of a cell, offline, with the lower bound that proves how far from
//! the best it can be at most.
//!
//! The twin is asked in this process, by key, for what the search reaches (and, first, for the whole rule of every
//! skill with few keys: `planner::model_based::prove`), so no walk of the states limits it. The pair costs are the
//! model learner's estimate: the twin's nominal times alone, or with `--data` those and the times a run measured,
//! as the running planner weighs them. The search has no clock of its own: the time limit is this command's.

use std::time::Instant;

use anyhow::anyhow;
use ipc_types::trajectory::NominalTimes;
use planner::model_based::prove;
use planner::nominal::twin_duration_prior;
use planner::search::{SearchLimit, SearchLimits};
use planner::{CellKey, Hyperparameters, LearningState, ModelLearner, ModelParams};
use planner_experiment::LocalTwin;
use serde::Serialize;

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, OptimumArgs};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct OptimumReport {
    cell: String,
    parts: usize,
    /// What the pair costs are: `twin estimate`, or `measured` (the estimate updated by a run's times).
    costs: &'static str,
    /// Measured steps the costs learned from (0 without `--data`).
    measured_steps: usize,
    /// The best plan found, by part name (empty when none was found).
    plan: Vec<String>,
    /// Its expected time under the costs.
    time_s: Option<f64>,
    /// No complete plan is faster than this.
    lower_bound_s: Option<f64>,
    /// How far above the optimum the plan can be at most, in percent (0 when proven).
    gap_pct: Option<f64>,
    /// The plan is the fastest (or, without a plan, the cell has none).
    proven: bool,
    /// Which limit stopped the search before its proof: `time limit`, `memory limit`, `expansions`; null when it
    /// finished.
    stopped_by: Option<&'static str>,
    expansions: usize,
    stored_nodes: usize,
    /// The process's peak resident memory, megabytes (null where the system does not say).
    peak_memory_mb: Option<f64>,
    search_s: f64,
}

pub fn run(global: &Global, args: &OptimumArgs) -> Outcome {
    if !(args.time_limit.is_finite() && args.time_limit > 0.0) {
        return Err(Failure::BadInput(anyhow!("--time-limit {}: give a positive number of seconds", args.time_limit)));
    }
    if !(args.gap.is_finite() && args.gap >= 0.0) {
        return Err(Failure::BadInput(anyhow!("--gap {}: give a percentage of 0 or more", args.gap)));
    }
    if args.memory_limit == 0 {
        return Err(Failure::BadInput(anyhow!("--memory-limit 0: give a positive number of megabytes")));
    }
    let (loaded, origin) = load_cell(global)?;
    let cell = &loaded.cell;
    let twin = twin_sim::Twin::new(cell).map_err(|e| Failure::Failed(anyhow!("cannot build the twin: {e}")))?;
    let mut ls =
        LearningState::new(CellKey::of(cell), Hyperparameters::default(), 0).with_supply(planner::Supply::of(cell));
    let measured_steps = match &args.data {
        Some(dir) => {
            let data = run_report::data::read(dir).map_err(|e| Failure::BadInput(e.into()))?;
            run_report::data::check_cell(&data, cell, &origin).map_err(|e| Failure::BadInput(e.into()))?;
            let mut steps = 0;
            for line in &data.phase2 {
                for s in &line.physical.steps {
                    if let Some(d) = s.duration_s.filter(|d| d.is_finite()) {
                        ls.timings.record(ls.cell.motion_fingerprint, s.state, s.last, s.skill, d);
                        steps += 1;
                    }
                }
            }
            steps
        }
        None => 0,
    };
    let learner = ModelLearner::new(ModelParams::default(), Some(twin_duration_prior(&NominalTimes::new(cell))), true);
    let pair_costs = learner.estimates(&ls).mean;

    let limits = SearchLimits { expansions: usize::MAX, gap: args.gap / 100.0, ..SearchLimits::default() }
        .within_memory(args.memory_limit);
    let spinner = crate::progress::counter(global, "searching for the fastest plan");
    let started = Instant::now();
    let deadline = std::time::Duration::from_secs_f64(args.time_limit);
    let Ok(found) = prove(&mut ls, &mut LocalTwin(&twin), &pair_costs, limits, &mut || started.elapsed() >= deadline);
    let search_s = started.elapsed().as_secs_f64();
    spinner.finish();

    let name = |k: ipc_types::PartId| cell.part(k).name.clone();
    let report = OptimumReport {
        cell: cell.name.clone(),
        parts: cell.part_count(),
        costs: if measured_steps > 0 { "measured" } else { "twin estimate" },
        measured_steps,
        plan: found.plan.as_ref().map(|(p, _)| p.iter().map(|&k| name(k)).collect()).unwrap_or_default(),
        time_s: found.plan.as_ref().map(|(_, t)| *t),
        lower_bound_s: found.lower_bound.is_finite().then_some(found.lower_bound),
        gap_pct: found.gap_pct(),
        proven: found.proven,
        stopped_by: found.stopped_by.map(|s| match s {
            SearchLimit::Caller => "time limit",
            SearchLimit::Memory => "memory limit",
            SearchLimit::Expansions => "expansions",
        }),
        expansions: found.expanded,
        stored_nodes: found.stored,
        peak_memory_mb: peak_memory_mb(),
        search_s,
    };
    if let Some(limit) = report.stopped_by {
        tracing::warn!(limit, gap_pct = ?report.gap_pct, "the search stopped at its limit before proving its plan");
    }
    emit(global, &report, print)?;
    match (&found.plan, found.proven) {
        (Some(_), _) => Ok(()),
        (None, true) => Err(Failure::shown(Failure::Failed(anyhow!("the cell has no complete plan")))),
        (None, false) => Err(Failure::shown(Failure::Failed(anyhow!("no plan found within the limits")))),
    }
}

fn print(r: &OptimumReport) {
    println!(
        "cell {} ({} parts), costs: {}",
        r.cell,
        r.parts,
        match r.costs {
            "measured" => format!("the twin's estimate and {} measured steps", r.measured_steps),
            other => format!("the {other}"),
        }
    );
    match r.time_s {
        Some(t) => {
            println!("plan: {}", r.plan.join(" > "));
            println!("expected time: {t:.2} s");
        }
        None if r.proven => println!("no complete plan: no order of the skills gets through the twin"),
        None => println!("no plan found before the search stopped"),
    }
    let bound = r.lower_bound_s.map_or("none".to_string(), |b| format!("{b:.2} s"));
    let verdict = match (r.proven, r.gap_pct, r.stopped_by) {
        (true, _, _) => "proven optimal".to_string(),
        (false, Some(g), Some(limit)) => format!("at most {g:.2} % above the optimum; stopped by its {limit}"),
        (false, Some(g), None) => format!("at most {g:.2} % above the optimum"),
        (false, None, limit) => format!("gap unknown; stopped by its {}", limit.unwrap_or("limits")),
    };
    println!("lower bound: {bound} ({verdict})");
    let memory = r.peak_memory_mb.map_or("unknown".to_string(), |m| format!("{m:.0} MB"));
    println!(
        "search: {} expansions, {} nodes stored, peak memory {memory}, {:.2} s",
        r.expansions, r.stored_nodes, r.search_s
    );
}

/// The peak resident set of this process (Linux's `VmHWM`), in megabytes.
fn peak_memory_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kilobytes: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kilobytes / 1024.0)
}
