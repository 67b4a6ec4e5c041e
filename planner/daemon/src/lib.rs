//! `twinplan planner`: the planner as a process. It owns all learning state, keeps it in its data folder, and
//! asks simulator processes (over iceoryx2) what the twin says.
//!
//! Start-up rebuilds the state: the snapshot (if any), then every journal record after it; journalled evaluations
//! answer the agent's questions again without asking a simulator, so a planner killed at any moment and started
//! on the same folder carries on exactly where it was, and records nothing twice. With `--episodes 0`, phase 1 runs
//! alone until the greedy agent can no longer make a mistake (or an episode limit); otherwise a `planner::Session`
//! runs the strategy's phase 1 and then the physical episodes on the robot through the bridge (`bridge_robot`), the
//! twin learning beside them, and each physical episode is a line of `phase2.jsonl`. Every result is journalled
//! before the agent learns from it, each episode boundary after it, with a snapshot every few episodes. Status is
//! published for operators, whose flags reach the agent between skills (`operators`). SIGTERM and SIGINT stop it
//! between two requests; the episode in progress is discarded (everything it asked is in the journal, so it is
//! replayed for free on restart).

pub mod bridge_robot;
pub mod ipc_twin;
pub mod journal;
pub mod learned_arrivals;
pub mod operators;
mod robot_phase;
pub mod samples;
pub mod snapshot;
pub mod status_board;
mod twin_phase;

pub use robot_phase::Phase2Line;
use robot_phase::with_robot;
use twin_phase::twin_only;

use std::path::PathBuf;
use std::time::Duration;

use ipc_services::open::{self, ServiceError};
use ipc_types::Cell;
use ipc_wire::{CellFingerprint, MAX_PLAN, PlannerPhase, PlannerStatus};

use bridge_robot::{BridgeRobotError, RobotStats};
use ipc_types::{AssemblyState, PartId};
use status_board::StatusBoard;

use ipc_twin::{IpcTwin, IpcTwinError, IpcTwinStats};
use journal::{Journal, JournalError, Record};
use planner::caches::EvaluationCache;
use planner::learning::LearningState;
use planner::model_based::ModelParams;
use planner::params::Hyperparameters;
use planner::phase1::Phase1End;
use planner::session::Strategy;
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
    /// Physical episodes on the robot through the bridge; 0 runs phase 1 alone, until it settles.
    pub episodes: u64,
    /// The learning strategy of phase 2 (the paper's system runs phase 1 up to its first valid sequence, then
    /// both in parallel).
    pub strategy: Strategy,
    /// The model strategy's settings.
    pub model: ModelParams,
    /// How long one skill may go unanswered by the bridge (wall clock) before the planner asks what it holds.
    pub exec_timeout: Duration,
    /// Who says the cell is ready for the next assembly.
    pub reset: ResetMode,
}

/// Who takes the product off between two physical episodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ResetMode {
    /// An operator, who says so with `twinplan reset-done`.
    Operator,
    /// Nobody needs to: the simulated robot's products are virtual.
    Automatic,
}

/// Why the planner daemon stopped before its end: a termination request, its data folder, the bridge, a service or
/// the lock (the core's own refusals are `planner::PlannerError`). It is also what the twin and the robot stop the
/// learning with ([`planner::TwinEvaluator::Stop`], [`planner::PhysicalTwin::Stop`]): the learning hands it up
/// unchanged, the episode it cut short discarded.
#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    /// SIGTERM or SIGINT: not a failure. The planner ends as `TerminationRequested`.
    #[error("stopped by a termination request")]
    Terminated,
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error(transparent)]
    Robot(BridgeRobotError),
    #[error("{path}: {source}")]
    Io { path: PathBuf, source: std::io::Error },
    #[error(transparent)]
    Snapshot(#[from] SnapshotError),
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("the data folder does not fit together: {0}")]
    Inconsistent(String),
    /// The journal is gone while what was learned with it is still there (exit status 2, docs/data-folder.md).
    #[error(
        "{shown} is missing, yet its folder holds what was learned with it ({listed}): a new journal would forget it. Restore the journal from a backup, or, to learn this cell afresh, move those out of the folder (docs/data-folder.md, \"A missing journal\")",
        shown = .journal.display(), listed = .found.join(", ")
    )]
    JournalMissing { journal: PathBuf, found: Vec<String> },
    /// Another planner works on this data folder (exit status 4, docs/codes.md).
    #[error(transparent)]
    Locked(#[from] ipc_services::data_lock::LockError),
}

impl From<BridgeRobotError> for DaemonError {
    fn from(e: BridgeRobotError) -> DaemonError {
        match e {
            BridgeRobotError::Terminated => DaemonError::Terminated,
            BridgeRobotError::Service(e) => DaemonError::Service(e),
            BridgeRobotError::Journal(e) => DaemonError::Journal(e),
            e => DaemonError::Robot(e),
        }
    }
}

impl From<IpcTwinError> for DaemonError {
    fn from(e: IpcTwinError) -> DaemonError {
        match e {
            IpcTwinError::Terminated => DaemonError::Terminated,
            IpcTwinError::Service(e) => DaemonError::Service(e),
            IpcTwinError::Journal(e) => DaemonError::Journal(e),
        }
    }
}

impl DaemonError {
    /// Whether the data folder (not the machine) is at fault: the operator must look at it (exit status 2).
    pub fn is_bad_data(&self) -> bool {
        matches!(
            self,
            DaemonError::Journal(
                JournalError::Corrupt { .. }
                    | JournalError::NotAJournal { .. }
                    | JournalError::Version { .. }
                    | JournalError::OtherCell { .. }
            ) | DaemonError::Snapshot(SnapshotError::Unreadable { .. } | SnapshotError::Version { .. })
                | DaemonError::Inconsistent(_)
                | DaemonError::JournalMissing { .. }
        )
    }
}

/// A result that may have been cut short by a termination request: `None` then, every other error as it is.
fn unless_terminated<T>(result: Result<T, DaemonError>) -> Result<Option<T>, DaemonError> {
    match result {
        Ok(value) => Ok(Some(value)),
        Err(DaemonError::Terminated) => Ok(None),
        Err(e) => Err(e),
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
    /// Phase 2, when it ran.
    pub phase2: Option<Phase2Report>,
}

/// What phase 2 did.
#[derive(Debug, Clone)]
pub struct Phase2Report {
    /// Twin episodes before the first physical one.
    pub phase1_episodes: u64,
    /// Every pair out of the allowed set at the end: an operator's flags and those the learning set itself when a
    /// skill failed on the robot.
    pub flags: Vec<(AssemblyState, PartId)>,
    pub episodes: u64,
    /// The greedy plan after the last episode.
    pub plan: Vec<PartId>,
    /// Its expected time from the measurements (the timing cache's means), when every step has one.
    pub plan_expected_time_s: Option<f64>,
    /// Physical episodes that sent the robot no skill.
    pub empty_episodes: u64,
    pub robot: RobotStats,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PlannerEnd {
    Phase1(Phase1End),
    /// Phase 1 ended without a valid sequence: there is nothing the robot may do.
    NoValidSequence,
    /// Every physical episode asked for has run.
    Phase2Done,
    /// Phase 2 found no complete plan (operators' flags or the robot's failures removed the last one): the robot
    /// was sent nothing and the run ends.
    NoCompletePlan,
    TerminationRequested,
}

impl PlannerEnd {
    /// The end in words, as the planner's summary and its log write it.
    pub fn name(self) -> &'static str {
        match self {
            PlannerEnd::Phase1(Phase1End::Settled) => "phase1 settled",
            PlannerEnd::Phase1(Phase1End::EpisodeLimit) => "phase1 episode limit",
            PlannerEnd::TerminationRequested => "termination requested",
            PlannerEnd::NoValidSequence => "no valid sequence",
            PlannerEnd::Phase2Done => "phase2 done",
            PlannerEnd::NoCompletePlan => "no complete plan",
        }
    }
}

/// Runs the planner for `cell` until phase 1 ends (`episodes` 0) or its physical episodes have run, or a
/// termination request.
pub fn run(cell: &Cell, options: &PlannerOptions) -> Result<PlannerReport, DaemonError> {
    // Held for the planner's life: a second planner on this folder would write the same journal.
    let _lock = ipc_services::data_lock::lock(&options.data.join(LOCK_FILE), "planner")?;
    let journal_path = options.data.join(journal::FILE_NAME);
    if !journal_path.exists() {
        let found = learned_without_journal(&options.data)?;
        if !found.is_empty() {
            return Err(DaemonError::JournalMissing { journal: journal_path, found });
        }
    }
    let mut opened = Journal::open(&options.data, cell)?;
    if opened.header_torn {
        tracing::warn!(journal = %opened.journal.path().display(),
            "the journal held less than its header (a crash while it was created): created again, nothing was in it");
    }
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
    // Every journalled evaluation answers again without a simulator; replaying them through the agent rebuilds
    // exactly the state the planner had.
    let recorded = recorded_answers(&opened.records, cell.fingerprint.short());
    let torn_record_dropped = opened.torn_at.is_some();
    let changed_cell = opened.changed_cell;

    let node = open::node(&options.ipc_prefix, options.ipc_root.as_deref(), "twinplan-planner")?;
    let board = StatusBoard::start(&options.ipc_prefix, options.ipc_root.as_deref(), cell)?;
    let records = std::mem::take(&mut opened.records);
    let journal = std::rc::Rc::new(std::cell::RefCell::new(opened.journal));
    let mut twin = IpcTwin::new(node, cell, journal.clone(), recorded, options.eval_timeout)?;
    tracing::info!(cell = %cell.name, journal_records = records.len(), seed = options.seed, pid = std::process::id(), "planner started");
    ipc_services::supervision::ready(&format!("planner learning cell {}", cell.name));
    let report = if options.episodes > 0 {
        let robot_node = open::node(&options.ipc_prefix, options.ipc_root.as_deref(), "twinplan-planner-robot")?;
        with_robot(cell, options, records, &mut twin, journal, robot_node, &board)?
    } else {
        twin_only(cell, options, &records, &mut twin, &board)?
    };
    Ok(PlannerReport { torn_record_dropped, changed_cell, ..report })
}

/// The journal's evaluations as the answers they give: a keyed answer for every state with its key, an older
/// planner's answer for its own state only.
pub fn recorded_answers(records: &[Record], fingerprint: u64) -> EvaluationCache {
    let mut recorded = EvaluationCache::default();
    for answer in records.iter().filter_map(Record::evaluation) {
        let result = answer.evaluated();
        match answer.query {
            ipc_wire::EvalQuery::Skill { state, skill } => {
                recorded.insert_skill(fingerprint, state, skill, result);
            }
            ipc_wire::EvalQuery::Transit { state, previous, skill } => {
                recorded.insert_transit(fingerprint, state, previous, skill, result);
            }
        }
    }
    recorded
}

/// What in `data` was learned with a journal, for a folder whose journal is missing: the files that hold measured
/// or learned data (non-empty), and the bridge's unacknowledged results.
pub fn learned_without_journal(data: &std::path::Path) -> Result<Vec<String>, DaemonError> {
    let io = |path: &std::path::Path| {
        let path = path.to_path_buf();
        move |source| DaemonError::Io { path, source }
    };
    let mut found = Vec::new();
    for name in [PHASE2_LOG, snapshot::FILE_NAME, CONTROLLER_RUNS] {
        let path = data.join(name);
        match std::fs::metadata(&path) {
            Ok(m) if m.len() > 0 => found.push(name.to_string()),
            Ok(_) => {}
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
            Err(e) => return Err(io(&path)(e)),
        }
    }
    let outbox = data.join(OUTBOX);
    match std::fs::read_dir(&outbox) {
        Ok(entries) => {
            let mut results = 0;
            for entry in entries {
                let entry = entry.map_err(io(&outbox))?;
                results += usize::from(entry.path().extension().is_some_and(|e| e == "result"));
            }
            if results > 0 {
                found.push(format!("{OUTBOX}/ ({results} unacknowledged results)"));
            }
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(io(&outbox)(e)),
    }
    Ok(found)
}

/// The controller simulator's run log, when `run` drives the simulated robot (docs/data-folder.md).
pub const CONTROLLER_RUNS: &str = "controller-runs.jsonl";
/// The bridge's outbox folder when it shares the planner's data folder.
pub const OUTBOX: &str = "outbox";

/// The planner's lock file in its data folder (`ipc_services::data_lock`).
pub const LOCK_FILE: &str = "planner.lock";

/// The file of phase 2's episodes, in the data folder.
pub const PHASE2_LOG: &str = "phase2.jsonl";

/// A plan as every twinplan text writes it: its skills' part names joined by " > " (docs/commands.md).
pub fn plan_text(cell: &Cell, plan: &[PartId]) -> String {
    let names: Vec<&str> = plan.iter().filter_map(|k| cell.parts.get(k.index())).map(|p| p.name.as_str()).collect();
    if names.is_empty() { "no plan".to_string() } else { names.join(PLAN_SEPARATOR) }
}

/// What separates the skills of a plan in every text twinplan writes.
pub const PLAN_SEPARATOR: &str = " > ";

/// Parts in words: "a, b" or "nothing".
fn parts_text(cell: &Cell, state: AssemblyState) -> String {
    let names: Vec<&str> = state.parts().filter_map(|k| cell.parts.get(k.index())).map(|p| p.name.as_str()).collect();
    if names.is_empty() { "nothing".to_string() } else { names.join(", ") }
}

fn status_of(
    cell: &Cell,
    ls: &LearningState,
    twin: &IpcTwin,
    sequence: u64,
    phase: PlannerPhase,
    valid: bool,
) -> PlannerStatus {
    PlannerStatus {
        cell_fingerprint: CellFingerprint::of(cell),
        sequence,
        twin_episodes: ls.counters.twin_episodes,
        physical_episodes: ls.counters.physical_episodes,
        evaluations: twin.journal_len(),
        plan_expected_time_s: 0.0,
        plan: [u8::MAX; MAX_PLAN],
        plan_len: 0,
        phase: phase.code(),
        simulators_alive: u8::try_from(twin.alive()).unwrap_or(u8::MAX),
        valid_sequence_known: u8::from(valid),
        simulation_errors: u16::try_from(twin.simulation_errors).unwrap_or(u16::MAX),
        ..PlannerStatus::empty(CellFingerprint::of(cell))
    }
}
