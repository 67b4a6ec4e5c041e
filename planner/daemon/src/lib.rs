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
pub mod operators;
pub mod samples;
pub mod snapshot;
pub mod status_board;

use std::path::PathBuf;
use std::time::Duration;

use ipc_services::open::{self, ServiceError};
use ipc_types::Cell;
use ipc_types::trajectory::NominalTimes;
use ipc_types::wire::{CellFingerprint, MAX_PLAN, PlannerPhase, PlannerStatus};

use bridge_robot::{BridgeRobot, BridgeRobotError, Past, RobotStats};
use ipc_types::{AssemblyState, PartId};
use operators::OperatorDesk;
use status_board::StatusBoard;

use ipc_twin::{IpcTwin, IpcTwinError, IpcTwinStats};
use journal::{Journal, JournalError, Record};
use planner::caches::EvaluationCache;
use planner::learning::{CellKey, LearningState};
use planner::model_based::ModelParams;
use planner::nominal::{assembly_time_bound, twin_duration_prior};
use planner::params::Hyperparameters;
use planner::phase1::{self, Phase1End};
use planner::rng::RunSeeds;
use planner::session::{Session, Strategy, Variant};
use planner::supply::Supply;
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

/// What the planner does at the end of every twin episode, in phase 1 alone and before the robot alike: the
/// supervisor hears it is alive, the journal gets the episode's end (unless it holds it already: a state rebuilt
/// from an older point re-runs episodes whose ends are journalled), operators see the status and, with a robot,
/// their flags reach the twin's next episode (journalled after this end, so live and replay agree); without a
/// robot, a snapshot every few episodes.
struct TwinEpisodeEnd<'a> {
    cell: &'a Cell,
    /// The twin episodes whose ends the journal holds.
    journalled: u64,
    /// The last twin episode that ended whole: the counter of the learning counts the one a stop cut short too.
    ended: u64,
    sequence: u64,
}

/// Who hears of a twin episode's end besides the journal.
enum Listeners<'a> {
    /// Phase 1 alone: the status, and a snapshot every `every` episodes into `data`.
    StatusAndSnapshots { board: &'a StatusBoard, data: &'a std::path::Path, every: u64 },
    /// Before the robot: the operator desk, whose flags apply now.
    Operators(&'a mut BridgeRobot),
}

impl TwinEpisodeEnd<'_> {
    fn record(
        &mut self,
        ls: &mut LearningState,
        twin: &mut IpcTwin,
        listeners: &mut Listeners<'_>,
        valid: bool,
    ) -> Result<(), DaemonError> {
        ipc_services::supervision::alive();
        let episode = ls.counters.twin_episodes;
        self.ended = episode;
        if episode > self.journalled {
            twin.journal(&Record::EpisodeEnd { phase: PlannerPhase::Twin, episode })?;
        }
        self.sequence += 1;
        match listeners {
            Listeners::StatusAndSnapshots { board, data, every } => {
                if episode.is_multiple_of((*every).max(1)) {
                    snapshot::write(data, self.cell, twin.journal_len(), ls)?;
                }
                board.counts(&status_of(self.cell, ls, twin, self.sequence, PlannerPhase::Twin, valid), String::new);
            }
            Listeners::Operators(robot) => {
                robot.operator_flags_now(episode)?.iter().for_each(|c| ls.apply_flag(c));
                robot.publish(status_of(self.cell, ls, twin, self.sequence, PlannerPhase::Twin, valid));
            }
        }
        Ok(())
    }
}

/// Phase 1 alone, resumed from the snapshot (if any) and the journal, until the greedy agent can no longer make a
/// mistake or the episode limit. A termination request ends it without a last snapshot: the episode it cut short
/// is half learned, and the last snapshot and the journal rebuild the state before it.
fn twin_only(
    cell: &Cell,
    options: &PlannerOptions,
    records: &[Record],
    twin: &mut IpcTwin,
    board: &StatusBoard,
) -> Result<PlannerReport, DaemonError> {
    let journal_records = records.len() as u64;
    let mut ls = match snapshot::read(&options.data)? {
        Some(s) if s.cell_fingerprint != cell.fingerprint.0 => {
            return Err(DaemonError::Inconsistent(format!(
                "{} was written for another cell than the journal's",
                options.data.join(snapshot::FILE_NAME).display()
            )));
        }
        Some(s) if s.journal_records > journal_records => {
            return Err(DaemonError::Inconsistent(format!(
                "the snapshot covers {} journal records, the journal has {journal_records}",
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
    let journalled = journalled_episodes(records, PlannerPhase::Twin);
    let mut ends = TwinEpisodeEnd { cell, journalled, ended: ls.counters.twin_episodes, sequence: 0 };
    let mut listeners = Listeners::StatusAndSnapshots { board, data: &options.data, every: options.snapshot_every };
    let learned = phase1::learn(&mut ls, twin, options.phase1_max_episodes, |ls, twin, episode| {
        ends.record(ls, twin, &mut listeners, episode.valid)
    });
    let end = match unless_terminated(learned)? {
        Some(end) => {
            snapshot::write(&options.data, cell, twin.journal_len(), &ls)?;
            PlannerEnd::Phase1(end)
        }
        None => PlannerEnd::TerminationRequested,
    };
    board.counts(&status_of(cell, &ls, twin, ends.sequence + 1, PlannerPhase::Finished, false), String::new);
    tracing::info!(end = end.name(), episodes = ends.ended, journal_records = twin.journal_len(), "planner done");
    Ok(PlannerReport {
        end,
        twin_episodes: ends.ended,
        journal_records: twin.journal_len(),
        stats: twin.stats,
        torn_record_dropped: false,
        changed_cell: None,
        state: ls,
        phase2: None,
    })
}

/// The last episode of `phase` whose end the journal holds (0: none).
fn journalled_episodes(records: &[Record], phase: PlannerPhase) -> u64 {
    records
        .iter()
        .filter_map(|r| match r {
            Record::EpisodeEnd { phase: p, episode } if *p == phase => Some(*episode),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}

/// The journal's evaluations as the answers they give: a keyed answer for every state with its key, an older
/// planner's answer for its own state only.
pub fn recorded_answers(records: &[Record], fingerprint: u64) -> EvaluationCache {
    let mut recorded = EvaluationCache::default();
    for answer in records.iter().filter_map(Record::evaluation) {
        let result = answer.evaluated();
        match answer.query {
            ipc_types::wire::EvalQuery::Skill { state, skill } => {
                recorded.insert_skill(fingerprint, state, skill, result);
            }
            ipc_types::wire::EvalQuery::Transit { state, previous, skill } => {
                recorded.insert_transit(fingerprint, state, previous, skill, result);
            }
        }
    }
    recorded
}

/// One line of `phase2.jsonl`: a physical episode as the report and `twinplan run` read it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Phase2Line {
    pub episode: u64,
    pub twin_episodes: u64,
    pub physical: planner::agents::PhysicalEpisode,
    /// The greedy plan after the episode, by part id.
    pub plan: Vec<u8>,
    /// When the episode ended (wall clock, milliseconds since the Unix epoch): for operators and stall figures.
    #[serde(default)]
    pub finished_unix_ms: u64,
    /// Wall seconds of the episode not spent waiting for the robot: choosing and planning between its skills, the
    /// twin's episodes beside it and the review after it; what the robot waited for. None in lines of a planner
    /// that did not measure it.
    #[serde(default)]
    pub planning_s: Option<f64>,
    /// No complete plan is faster than this under the learner's estimate after the episode (the plan's own time
    /// when proven); None where the learner has no such bound (the paper's agents, older lines).
    #[serde(default)]
    pub plan_lower_bound_s: Option<f64>,
    /// Whether the plan is proven the fastest under the learner's estimate after the episode.
    #[serde(default)]
    pub plan_proven: bool,
    /// The plan's own time under that estimate (what `plan_lower_bound_s` bounds); None as above.
    #[serde(default)]
    pub plan_estimated_s: Option<f64>,
}

impl Phase2Line {
    /// How far above the fastest complete plan the plan can be at most under the learner's estimate, percent (0
    /// when proven); None without a bound.
    pub fn plan_gap_pct(&self) -> Option<f64> {
        let (lower_bound_s, estimated_s) = (self.plan_lower_bound_s?, self.plan_estimated_s?);
        Some(ipc_types::wire::PlanBound { lower_bound_s, estimated_s, proven: self.plan_proven }.gap_pct())
    }
}

/// Phase 1 by the strategy's rule for the paper's system (up to the first valid sequence), then `episodes`
/// physical episodes through the bridge with the twin learning in parallel. Start-up replays everything the
/// journal holds through the same [`Session`], so the state after a restart is the one before it.
fn with_robot(
    cell: &Cell,
    options: &PlannerOptions,
    records: Vec<Record>,
    twin: &mut IpcTwin,
    journal: journal::SharedJournal,
    robot_node: open::Node,
    board: &StatusBoard,
) -> Result<PlannerReport, DaemonError> {
    let seeds = RunSeeds::of(options.seed, 0);
    // The twin's estimate, from the cell alone: the controller's own timing is what the robot measures.
    let nominal = NominalTimes::new(cell);
    let mut params = options.params;
    params.mistake_weight = Hyperparameters::for_assembly_time(assembly_time_bound(&nominal)).mistake_weight;
    let mut ls = LearningState::new(CellKey::of(cell), params, seeds.learning).with_supply(Supply::of(cell));
    let prior = (options.strategy == Strategy::Model).then(|| twin_duration_prior(&nominal));
    let mut session = Session::new(options.strategy, Variant::PretrainedParallel, &params, options.model, prior);
    let phase2_before = journalled_episodes(&records, PlannerPhase::Robot);
    let journalled = journalled_episodes(&records, PlannerPhase::Twin);
    let mut ends = TwinEpisodeEnd { cell, journalled, ended: 0, sequence: 0 };
    let past = Past::from_journal(&records);
    let flag_notes = operators::notes_from_journal(&records);
    // The journal's records are all in `past` and the caches now: holding them for the run would grow with it.
    drop(records);
    tracing::info!(
        executions = past.len(),
        physical_episodes = phase2_before,
        strategy = options.strategy.name(),
        "replaying the journal"
    );
    let desk = OperatorDesk::new(&robot_node, cell, board.clone())?;
    let mut robot = BridgeRobot::new(robot_node, cell, journal, past, options.exec_timeout, desk, twin.answers())?;
    robot.operators.notes = flag_notes;
    // `twin_episodes`: those that ended whole (a termination in phase 1 cuts one short, which the learning's counter
    // counts from its start).
    let report = |end, twin_episodes, ls: LearningState, twin: &IpcTwin, phase2| PlannerReport {
        end,
        twin_episodes,
        journal_records: twin.journal_len(),
        stats: twin.stats,
        torn_record_dropped: false,
        changed_cell: None,
        state: ls,
        phase2,
    };

    let mut listeners = Listeners::Operators(&mut robot);
    let phase1 = session.phase1(&mut ls, twin, options.phase1_max_episodes, |ls, twin, episode| {
        ends.record(ls, twin, &mut listeners, episode.valid)
    });
    let Some(phase1) = unless_terminated(phase1)? else {
        return Ok(report(PlannerEnd::TerminationRequested, ends.ended, ls, twin, None));
    };
    if !phase1.ready {
        tracing::warn!(episodes = ls.counters.twin_episodes, "phase 1 found no valid sequence: nothing for the robot");
        return Ok(report(PlannerEnd::NoValidSequence, ls.counters.twin_episodes, ls, twin, None));
    }

    // Phase 2 starts against a connected bridge, after taking in what it still holds.
    if unless_terminated(robot.start().map_err(DaemonError::from))?.is_none() {
        return Ok(report(PlannerEnd::TerminationRequested, ls.counters.twin_episodes, ls, twin, None));
    }
    let phase1_episodes = ls.counters.twin_episodes;
    let log_path = options.data.join(PHASE2_LOG);
    let mut log = Phase2Log::open(&log_path)?;
    let mut plan = Vec::new();
    let mut end = PlannerEnd::Phase2Done;
    let mut empty_episodes = 0u64;
    let mut sequence = ends.sequence + 1;
    board.counts(&status_of(cell, &ls, twin, sequence, PlannerPhase::Robot, true), String::new);
    for e in 1..=options.episodes {
        ipc_services::supervision::alive();
        robot.episode = e;
        board.episode_starts(e);
        let flags_before: std::collections::BTreeSet<_> = ls.flags.iter().collect();
        let stops_before = robot.stops.len();
        let (sent_before, replaying_before) = (robot.stats.sent, robot.replaying());
        let (started, on_robot_before) = (std::time::Instant::now(), robot.on_robot);
        let Some(step) = unless_terminated(session.physical(&mut ls, twin, &mut robot, e))? else {
            end = PlannerEnd::TerminationRequested;
            break;
        };
        let planning_s = started.elapsed().saturating_sub(robot.on_robot - on_robot_before).as_secs_f64();
        for past in robot.diverged.drain(..) {
            if let planner::physical::Execution::Completed { duration_s } = past.execution {
                ls.timings.record(ls.cell.motion_fingerprint, past.state, past.last, past.skill, duration_s);
            }
        }
        plan = step.plan.clone();
        if e > phase2_before {
            twin.journal(&Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: e })?;
        }
        log.append(&Phase2Line {
            episode: e,
            twin_episodes: ls.counters.twin_episodes,
            physical: step.episode.clone(),
            plan: step.plan.iter().map(|k| k.0).collect(),
            finished_unix_ms: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
            planning_s: Some(planning_s),
            plan_lower_bound_s: step.review.as_ref().and_then(|r| r.lower_bound_s),
            plan_proven: step.review.as_ref().is_some_and(|r| r.proven),
            plan_estimated_s: step.review.as_ref().and_then(|r| r.estimated_s),
        })?;
        if step.episode.steps.is_empty() {
            empty_episodes += 1;
            tracing::warn!(
                episode = e,
                no_plan = step.episode.no_plan,
                "physical episode executed nothing: the robot got no skill"
            );
        }
        if step.episode.no_plan {
            if session.next_proof().is_none_or(|p| p.none_exists) {
                tracing::error!(
                    episode = e,
                    "no complete plan: the twin's answers and the flags leave no order that assembles every part"
                );
            } else {
                tracing::error!(
                    episode = e,
                    "no complete plan found within the search's limits (that none exists is not proven): \
                     `twinplan optimum` searches longer"
                );
            }
            end = PlannerEnd::NoCompletePlan;
            break;
        }
        sequence += 1;
        let why = || {
            let flags_after: std::collections::BTreeSet<_> = ls.flags.iter().collect();
            plan_change_why(cell, e, &robot.stops[stops_before..], &flags_before, &flags_after)
        };
        board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::Robot), why);
        tracing::info!(
            episode = e,
            completed = step.episode.completed,
            time_s = step.episode.total_time_s,
            planning_s,
            replayed = robot.replaying(),
            plan = %plan_text(cell, &plan),
            "physical episode done"
        );
        robot.operators.plan = plan_times(&ls, &plan);
        robot.operators.plan_proof = step.review.as_ref().and_then(|r| {
            let (lower_bound_s, estimated_s) = (r.lower_bound_s?, r.estimated_s?);
            Some(ipc_types::wire::PlanBound { lower_bound_s, estimated_s, proven: r.proven })
        });
        // The product comes off before the next assembly; after a restart, the episode the planner was in when it
        // stopped waits too (the operator cannot know the planner caught up).
        let ran_live = robot.stats.sent > sent_before || (replaying_before && !robot.replaying());
        if options.reset == ResetMode::Operator && ran_live && e < options.episodes {
            board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::WaitingForReset), String::new);
            if unless_terminated(robot.wait_for_reset().map_err(DaemonError::from))?.is_none() {
                end = PlannerEnd::TerminationRequested;
                break;
            }
        }
    }
    let plan_expected_time_s = expected_time(&ls, &plan);
    sequence += 1;
    board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::Finished), String::new);
    let phase2 = Phase2Report {
        phase1_episodes,
        flags: ls.flags.iter().collect(),
        episodes: ls.counters.physical_episodes,
        plan,
        plan_expected_time_s,
        empty_episodes,
        robot: robot.stats,
    };
    tracing::info!(end = end.name(), episodes = phase2.episodes, "planner done");
    Ok(report(end, ls.counters.twin_episodes, ls, twin, Some(phase2)))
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

/// `phase2.jsonl`, appended a line per physical episode; a restart skips the lines it already has.
struct Phase2Log {
    path: PathBuf,
    lines: u64,
}

impl Phase2Log {
    fn open(path: &std::path::Path) -> Result<Phase2Log, DaemonError> {
        let lines = match std::fs::read_to_string(path) {
            Ok(text) => text.lines().count() as u64,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(source) => return Err(DaemonError::Io { path: path.to_path_buf(), source }),
        };
        Ok(Phase2Log { path: path.to_path_buf(), lines })
    }

    fn append(&mut self, line: &Phase2Line) -> Result<(), DaemonError> {
        use std::io::Write;
        if line.episode <= self.lines {
            return Ok(());
        }
        let io = |source| DaemonError::Io { path: self.path.clone(), source };
        let text = serde_json::to_string(line).map_err(|e| io(std::io::Error::other(e)))?;
        let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&self.path).map_err(io)?;
        writeln!(file, "{text}").map_err(io)?;
        self.lines = line.episode;
        Ok(())
    }
}

/// Each step of `plan` with its measured mean, where there is one.
fn plan_times(ls: &LearningState, plan: &[PartId]) -> Vec<(PartId, Option<f64>)> {
    let mut at = planner::tables::EtState::START;
    plan.iter()
        .map(|&k| {
            let t = ls.timings.get(ls.cell.motion_fingerprint, at.state, at.last, k).map(|w| w.mean);
            at = at.after(k);
            (k, t)
        })
        .collect()
}

/// The plan's expected time from the measured means, if every step of it was measured: its completion time, the
/// waits for parts included.
fn expected_time(ls: &LearningState, plan: &[PartId]) -> Option<f64> {
    let mut at = planner::tables::EtState::START;
    let mut total = 0.0;
    for &k in plan {
        let mean = ls.timings.get(ls.cell.motion_fingerprint, at.state, at.last, k)?.mean;
        total = ls.supply.after(total, k, mean);
        at = at.after(k);
    }
    (!plan.is_empty()).then_some(total)
}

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

/// Why the plan changed after physical episode `episode`, in words: a protective stop in it, the flags it brought,
/// or the times it measured.
fn plan_change_why(
    cell: &Cell,
    episode: u64,
    stops: &[(AssemblyState, PartId)],
    flags_before: &std::collections::BTreeSet<(AssemblyState, PartId)>,
    flags_after: &std::collections::BTreeSet<(AssemblyState, PartId)>,
) -> String {
    let name = |k: PartId| cell.parts.get(k.index()).map_or("?", |p| p.name.as_str());
    if let Some((state, skill)) = stops.first() {
        return format!(
            "episode {episode}: protective stop of {} with {} assembled",
            name(*skill),
            parts_text(cell, *state)
        );
    }
    if let Some((state, skill)) = flags_after.difference(flags_before).next() {
        return format!("episode {episode}: {} flagged with {} assembled", name(*skill), parts_text(cell, *state));
    }
    if let Some((state, skill)) = flags_before.difference(flags_after).next() {
        return format!(
            "episode {episode}: the flag on {} with {} assembled cleared",
            name(*skill),
            parts_text(cell, *state)
        );
    }
    format!("episode {episode}: the times it measured")
}

fn plan_status(
    cell: &Cell,
    ls: &LearningState,
    twin: &IpcTwin,
    sequence: u64,
    plan: &[PartId],
    phase: PlannerPhase,
) -> PlannerStatus {
    let mut status = status_of(cell, ls, twin, sequence, phase, true);
    for (slot, k) in status.plan.iter_mut().zip(plan) {
        *slot = k.0;
    }
    status.plan_len = u8::try_from(plan.len()).unwrap_or(u8::MAX);
    status.plan_expected_time_s = expected_time(ls, plan).unwrap_or(0.0);
    status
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
