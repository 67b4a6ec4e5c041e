//! `twinplan planner`: the planner as a process. It owns all learning state, keeps it in its data folder, and
//! asks simulator processes (over iceoryx2) what the twin says.
//!
//! Start-up rebuilds the state: the snapshot (if any), then every journal record after it; journalled evaluations
//! answer the agent's questions again without asking a simulator, so a planner killed at any moment and started
//! on the same folder carries on exactly where it was, and records nothing twice. Then phase 1 runs until the
//! greedy agent can no longer make a mistake (or an episode limit), journalling each result before the agent
//! learns from it, each episode boundary after it, and a snapshot every few episodes. Status is published for
//! operators. SIGTERM and SIGINT stop it between two requests; the episode in progress is discarded (everything it
//! asked is in the journal, so it is replayed for free on restart).

pub mod ipc_twin;
pub mod journal;
pub mod snapshot;

use std::ops::ControlFlow;
use std::path::PathBuf;
use std::time::Duration;

use iceoryx2::port::publisher::Publisher;
use iceoryx2::prelude::*;
use ipc_types::Cell;
use ipc_types::wire::open::{self, ServiceError, failure};
use ipc_types::wire::{MAX_PLAN, PlannerStatus, ServiceNames};

use crate::caches::{Evaluated, EvaluationCache};
use crate::learning::{CellKey, LearningState};
use crate::params::Hyperparameters;
use crate::phase1::{self, Phase1End};
use ipc_twin::{IpcTwin, IpcTwinError, IpcTwinStats};
use journal::{Journal, JournalError, Record};
use snapshot::SnapshotError;

#[derive(Debug, Clone)]
pub struct PlannerOptions {
    pub data: PathBuf,
    pub ipc_prefix: String,
    pub ipc_root: Option<String>,
    pub seed: u64,
    pub params: Hyperparameters,
    /// Phase 1 stops after this many twin episodes even if not settled.
    pub phase1_max_episodes: u64,
    /// How long to wait for a simulator's answer before asking again elsewhere.
    pub eval_timeout: Duration,
    /// A snapshot every this many twin episodes (and at the end).
    pub snapshot_every: u64,
}

#[derive(Debug, thiserror::Error)]
pub enum PlannerError {
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error(transparent)]
    Snapshot(#[from] SnapshotError),
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("the data folder does not fit together: {0}")]
    Inconsistent(String),
}

impl PlannerError {
    /// Whether the data folder (not the machine) is at fault: the operator must look at it (exit status 2).
    pub fn is_bad_data(&self) -> bool {
        matches!(
            self,
            PlannerError::Journal(
                JournalError::Corrupt { .. }
                    | JournalError::NotAJournal { .. }
                    | JournalError::Version { .. }
                    | JournalError::OtherCell { .. }
            ) | PlannerError::Snapshot(SnapshotError::Unreadable { .. } | SnapshotError::Version { .. })
                | PlannerError::Inconsistent(_)
        )
    }
}

/// What a planner run did.
#[derive(Debug, Clone)]
pub struct PlannerReport {
    pub end: PlannerEnd,
    pub twin_episodes: u64,
    pub journal_records: u64,
    pub stats: IpcTwinStats,
    /// A torn last journal record was cut off at start-up.
    pub torn_record_dropped: bool,
    /// The cell changed since the journal was written: what was dropped at start-up.
    pub changed_cell: Option<journal::Dropped>,
    pub state: LearningState,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerEnd {
    Phase1(Phase1End),
    TerminationRequested,
}

/// Runs the planner for `cell` until phase 1 ends or a termination request.
pub fn run(cell: &Cell, options: &PlannerOptions) -> Result<PlannerReport, PlannerError> {
    let opened = Journal::open(&options.data, cell)?;
    if let Some(at) = opened.torn_at {
        tracing::warn!(journal = %opened.journal.path().display(), offset = at, "dropped a torn last record");
    }
    if let Some(dropped) = opened.changed_cell {
        tracing::warn!(
            twin_results = dropped.twin_results,
            timings = dropped.timings,
            "the cell changed: what no longer applies is re-learned, flags are kept"
        );
        snapshot::remove(&options.data)?;
    }
    let records = opened.records.len() as u64;
    let mut ls = match snapshot::read(&options.data)? {
        Some(s) if s.cell_fingerprint != cell.fingerprint.0 => {
            return Err(PlannerError::Inconsistent(format!(
                "{} was written for another cell than the journal's",
                options.data.join(snapshot::FILE_NAME).display()
            )));
        }
        Some(s) if s.journal_records > records => {
            return Err(PlannerError::Inconsistent(format!(
                "the snapshot covers {} journal records, the journal has {records}",
                s.journal_records
            )));
        }
        Some(s) => {
            tracing::info!(
                records = s.journal_records,
                episodes = s.state.counters.twin_episodes,
                "resuming from a snapshot"
            );
            s.state
        }
        None => LearningState::new(CellKey::of(cell), options.params, options.seed),
    };
    // Every journalled evaluation answers again without a simulator; replaying them through the agent rebuilds
    // exactly the state the planner had.
    let mut recorded = EvaluationCache::default();
    for record in &opened.records {
        if let Record::Evaluation { query, outcome, evidence, .. } = record {
            let result = Evaluated { outcome: *outcome, evidence: evidence.clone() };
            let fp = cell.fingerprint.short();
            match *query {
                ipc_types::wire::EvalQuery::Skill { state, skill } => {
                    recorded.insert_skill(fp, state, skill, result);
                }
                ipc_types::wire::EvalQuery::Transit { state, previous, skill } => {
                    recorded.insert_transit(fp, state, previous, skill, result);
                }
            }
        }
    }
    let torn_record_dropped = opened.torn_at.is_some();
    let changed_cell = opened.changed_cell;

    let node = open::node(&options.ipc_prefix, options.ipc_root.as_deref(), "twinplan-planner")?;
    let names = ServiceNames::new(&cell.name);
    let status_name = names.status();
    let status_service = open::status(&node, &names)?;
    let publisher = status_service.publisher_builder().create().map_err(failure("publisher", &status_name))?;
    let mut twin = IpcTwin::new(node, cell, opened.journal, recorded, options.eval_timeout).map_err(|e| match e {
        IpcTwinError::Service(s) => PlannerError::Service(s),
        IpcTwinError::Journal(j) => PlannerError::Journal(j),
        IpcTwinError::Terminated => PlannerError::Inconsistent("terminated during start-up".into()),
    })?;
    tracing::info!(cell = %cell.name, journal_records = records, seed = options.seed, "planner started");

    let mut sequence = 0u64;
    let mut stopped: Option<Result<(), PlannerError>> = None;
    let mut last_good = ls.clone();
    let end = phase1::learn(&mut ls, &mut twin, options.phase1_max_episodes, |ls, twin, episode| {
        if let Some(failure) = twin.take_failure() {
            // The episode learned from "the planner is stopping": forget it; its questions are journalled.
            *ls = last_good.clone();
            stopped = Some(match failure {
                IpcTwinError::Terminated => Ok(()),
                IpcTwinError::Service(e) => Err(PlannerError::Service(e)),
                IpcTwinError::Journal(e) => Err(PlannerError::Journal(e)),
            });
            return ControlFlow::Break(());
        }
        let boundary = Record::EpisodeEnd { phase: 1, episode: ls.counters.twin_episodes };
        if let Err(e) = twin.journal(&boundary) {
            stopped = Some(Err(e.into()));
            return ControlFlow::Break(());
        }
        if ls.counters.twin_episodes % options.snapshot_every.max(1) == 0
            && let Err(e) = snapshot::write(&options.data, cell, twin.journal_len(), ls)
        {
            stopped = Some(Err(e.into()));
            return ControlFlow::Break(());
        }
        sequence += 1;
        publish(&publisher, cell, ls, twin, sequence, 1, episode.valid);
        last_good = ls.clone();
        ControlFlow::Continue(())
    });
    if let Some(Err(e)) = stopped.take() {
        return Err(e);
    }
    let end = if end == Phase1End::Stopped { PlannerEnd::TerminationRequested } else { PlannerEnd::Phase1(end) };
    snapshot::write(&options.data, cell, twin.journal_len(), &ls)?;
    sequence += 1;
    publish(&publisher, cell, &ls, &twin, sequence, 3, false);
    tracing::info!(end = ?end, episodes = ls.counters.twin_episodes, journal_records = twin.journal_len(), "planner done");
    Ok(PlannerReport {
        end,
        twin_episodes: ls.counters.twin_episodes,
        journal_records: twin.journal_len(),
        stats: twin.stats,
        torn_record_dropped,
        changed_cell,
        state: ls,
    })
}

fn publish(
    publisher: &Publisher<ipc::Service, PlannerStatus, ()>,
    cell: &Cell,
    ls: &LearningState,
    twin: &IpcTwin,
    sequence: u64,
    phase: u8,
    valid: bool,
) {
    let status = PlannerStatus {
        cell_fingerprint: cell.fingerprint.short(),
        sequence,
        twin_episodes: ls.counters.twin_episodes,
        physical_episodes: 0,
        evaluations: twin.journal_len(),
        plan_expected_time_s: 0.0,
        plan: [u8::MAX; MAX_PLAN],
        plan_len: 0,
        phase,
        simulators_alive: u8::try_from(twin.alive()).unwrap_or(u8::MAX),
        valid_sequence_known: u8::from(valid),
        reserved: [0; 4],
    };
    if let Err(e) = publisher.send_copy(status) {
        tracing::warn!(error = ?e, "cannot publish the planner status");
    }
}
