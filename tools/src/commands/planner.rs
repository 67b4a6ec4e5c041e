//! `twinplan planner`: the planner role.

use std::time::Duration;

use anyhow::anyhow;
use planner::{Hyperparameters, ModelParams};
use planner_daemon::{DaemonError, PlannerOptions, ResetMode, run as run_planner};
use serde::Serialize;

use super::load_cell;
use crate::Outcome;
use crate::cli::{Global, PlannerArgs};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize, serde::Deserialize)]
pub struct PlannerSummary {
    pub end: String,
    pub phase1: Phase1Summary,
    pub journal_records: u64,
    pub requests_sent: u64,
    pub timeouts: u64,
    pub refused_cells: u64,
    pub answered_from_journal: u64,
    pub torn_record_dropped: bool,
    pub dropped_twin_results: Option<usize>,
    pub dropped_timings: Option<usize>,
    pub phase2: Option<Phase2Summary>,
}

#[derive(Debug, Serialize, serde::Deserialize)]
pub struct Phase2Summary {
    pub phase1_episodes: u64,
    /// The pairs out of the allowed set at the end (operators' and learned), as state bits and skill ids.
    pub flags: Vec<(u128, u8)>,
    pub episodes: u64,
    pub plan: Vec<String>,
    pub plan_expected_time_s: Option<f64>,
    /// Physical episodes that sent the robot no skill.
    #[serde(default)]
    pub empty_episodes: u64,
    pub skills_sent: u64,
    pub replayed_from_journal: u64,
    pub collected_from_bridge: u64,
    pub lost_with_the_bridge: u64,
    /// Completed skills of this life whose measured time failed its checks (journalled as rejected, not learned).
    #[serde(default)]
    pub samples_rejected: u64,
    /// Results in the bridge's outbox this planner did not send (journalled as unclaimed, not learned).
    #[serde(default)]
    pub unclaimed_results: u64,
}

#[derive(Debug, Serialize, serde::Deserialize)]
pub struct Phase1Summary {
    pub episodes: u64,
    pub evaluations: usize,
}

pub fn run(global: &Global, args: &PlannerArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    if !(args.exec_timeout_s.is_finite() && args.exec_timeout_s > 0.0) {
        return Err(Failure::BadInput(anyhow!(
            "--exec-timeout-s {}: give a positive number of seconds",
            args.exec_timeout_s
        )));
    }
    let options = PlannerOptions {
        data: args.data.clone(),
        ipc_prefix: global.ipc_prefix.clone(),
        ipc_root: args.ipc_root.clone(),
        seed: args.seed,
        params: Hyperparameters::default(),
        phase1_max_episodes: args.phase1_episodes,
        eval_timeout: Duration::from_millis(args.eval_timeout_ms.max(1)),
        snapshot_every: args.snapshot_every,
        episodes: args.episodes,
        strategy: args.strategy.into(),
        model: ModelParams::default(),
        exec_timeout: Duration::from_secs_f64(args.exec_timeout_s),
        reset: match args.reset {
            crate::cli::Reset::Operator => ResetMode::Operator,
            crate::cli::Reset::Auto => ResetMode::Automatic,
        },
    };
    // A folder another planner holds is refused before anything is written into it (the planner takes the lock for
    // its life below; this look only spares the kept cell).
    drop(ipc_services::data_lock::lock(&args.data.join(planner_daemon::LOCK_FILE), "planner").map_err(
        |e| match e {
            ipc_services::data_lock::LockError::Held { .. } => Failure::Refused(anyhow!(e)),
            e => Failure::BadInput(anyhow!(e)),
        },
    )?);
    // One planner per prefix, whatever its data folder (a second one on the same folder was told so above): two
    // would both learn from the same simulators and send the same bridge their skills. The lock is in iceoryx2's
    // folder, beside the prefix's services, and held for this process's life.
    let _prefix_lock = super::hold_prefix_lock(global, args.ipc_root.as_deref(), "planner", "planner")?;
    // The data folder keeps the cell its journal was learned for (a journal of another cell is refused below, and
    // its kept cell stays as it was).
    let journal = args.data.join(planner_daemon::journal::FILE_NAME);
    let same_parts = |h: planner_daemon::journal::Header| h.parts.iter().eq(loaded.cell.parts.iter().map(|p| &p.name));
    if !journal.exists() || planner_daemon::journal::read_header(&journal).is_ok_and(same_parts) {
        std::fs::create_dir_all(&args.data)
            .map_err(|e| Failure::BadInput(anyhow!("--data {}: {e}", args.data.display())))?;
        super::keep_cell(global, &loaded.cell, &args.data)?;
    }
    let names: Vec<String> = loaded.cell.parts.iter().map(|p| p.name.clone()).collect();
    let report = run_planner(&loaded.cell, &options).map_err(|e| match e {
        DaemonError::Locked(ipc_services::data_lock::LockError::Held { .. }) => Failure::Refused(anyhow!(e)),
        e if e.is_bad_data() => Failure::BadInput(anyhow!(e)),
        DaemonError::Service(e) => Failure::of_service(&e).unwrap_or_else(|| Failure::Internal(anyhow!(e))),
        e => Failure::unexpected(anyhow!(e)),
    })?;
    let summary = PlannerSummary {
        end: report.end.name().into(),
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
        phase2: report.phase2.as_ref().map(|p| Phase2Summary {
            phase1_episodes: p.phase1_episodes,
            flags: p.flags.iter().map(|(s, k)| (s.0, k.0)).collect(),
            episodes: p.episodes,
            plan: p.plan.iter().map(|k| names.get(k.index()).cloned().unwrap_or_default()).collect(),
            plan_expected_time_s: p.plan_expected_time_s,
            empty_episodes: p.empty_episodes,
            skills_sent: p.robot.sent,
            replayed_from_journal: p.robot.replayed,
            collected_from_bridge: p.robot.collected,
            lost_with_the_bridge: p.robot.lost,
            samples_rejected: p.robot.samples_rejected,
            unclaimed_results: p.robot.unclaimed,
        }),
    };
    emit(global, &summary, |s| {
        println!("planner: {} after {} twin episodes, {} evaluations", s.end, s.phase1.episodes, s.phase1.evaluations);
        println!(
            "  journal: {} records; {} requests sent, {} timed out, {} answered from the journal",
            s.journal_records, s.requests_sent, s.timeouts, s.answered_from_journal
        );
        if let Some(p) = &s.phase2 {
            println!(
                "  phase 2: {} physical episodes; plan {}",
                p.episodes,
                p.plan.join(planner_daemon::PLAN_SEPARATOR)
            );
            if p.empty_episodes > 0 {
                println!("  {} physical episodes sent the robot nothing", p.empty_episodes);
            }
            if p.samples_rejected + p.unclaimed_results > 0 {
                println!(
                    "  measured times not learned: {} rejected, {} unclaimed (`twinplan journal` says why)",
                    p.samples_rejected, p.unclaimed_results
                );
            }
        }
    })?;
    // The job was not done where the robot got nothing to do: a supervisor and a script must see it.
    match report.end {
        planner_daemon::PlannerEnd::NoValidSequence | planner_daemon::PlannerEnd::NoCompletePlan => {
            Err(Failure::shown(Failure::Failed(anyhow!(
                "no complete plan: the twin found no order that assembles every part"
            ))))
        }
        _ => Ok(()),
    }
}
