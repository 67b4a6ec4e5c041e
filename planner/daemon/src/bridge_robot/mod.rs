//! The robot as the planner daemon sees it: the bridge process behind iceoryx2.
//!
//! A skill is sent once. Its result is journalled (fsynced) before the agent learns from it and only then
//! acknowledged to the bridge, which keeps it in its outbox until then; so a result is learned exactly once
//! whichever process dies when. At start-up, everything the journal says the robot did is *replayed* to the agent
//! in order (the learning is deterministic, so it asks for the same skills again), and before acting the planner
//! collects what the bridge still holds: results it never journalled (it died between the bridge's answer and its
//! own fsync) are journalled and replayed last. If the bridge goes away while a skill runs, the planner asks the
//! restarted bridge what it holds: the skill's result if it was stored, otherwise the skill is lost by design (it
//! is in the controller's log, not in the journal) and the episode is interrupted. A request the bridge answers
//! `busy` (not connected, a stop not yet acknowledged) ran nothing and is sent again once the bridge is idle.
//!
//! Each life of the planner sends ids from a block of its own, journalled before its first request, so an id is
//! never sent twice however fast lives follow each other; a result in the outbox under an id this journal never
//! reserved, or journalled for another execution, is journalled as unclaimed and never learned. A completed
//! skill's time is checked before it is learned ([`crate::samples`]); one that fails is journalled as rejected.
//!
//! Here: the bridge's client (status, requests). Apart: `live` (the live run of a skill), `outbox` (what the
//! bridge holds until the planner acknowledges it), `replay` (the journal's past and how a choice is matched to it),
//! `journalled` (a result made durable before anything learns from it), `desk` (the operators' side: status,
//! flags, reset-done), `supply` (the assembly's supply as the bridge is told it).

use std::collections::VecDeque;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_services::open::{self, BridgeClient, BridgeExecService, EventService, Node, ServiceError, failure};
use ipc_types::{AssemblyState, PartId};
use ipc_wire::{
    BridgeAnswer, BridgeQuery, BridgeReply, BridgeReport, BridgeRequest, BridgeState, BridgeStatus, CellFingerprint,
    EVENT_REQUEST, MotionFingerprint, ServiceNames, Waiting,
};

use crate::DaemonError;
use crate::journal::{JournalError, REQUEST_BLOCK, Record, SharedJournal};
use crate::operators::{DeskError, FlagChange, OperatorDesk, OperatorState};
use crate::samples::SampleCheck;
use planner::learning::LearningState;
use planner::physical::{Execution, PhysicalTwin};
use planner::supply::SupplyChange;

mod desk;
mod journalled;
mod live;
mod outbox;
mod replay;
mod supply;

pub use replay::{Past, PastExecution};
use replay::{rejected, replay_choice};

#[derive(Debug, thiserror::Error)]
pub enum BridgeRobotError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("stopped by a termination request")]
    Terminated,
    #[error("the bridge refuses this planner's requests: {0}")]
    Refused(String),
    #[error(transparent)]
    Desk(#[from] DeskError),
}

/// Counters for the status, the report and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RobotStats {
    /// Skills sent to the bridge by this process.
    pub sent: u64,
    /// Executions served again from the journal.
    pub replayed: u64,
    /// Results found in the bridge's outbox that this planner had not journalled.
    pub collected: u64,
    /// Results found in the outbox that were already journalled (acknowledged again, learned once).
    pub already_journalled: u64,
    /// Skills lost with the bridge (not in the journal, by design).
    pub lost: u64,
    /// Replayed executions that no longer matched the agent's choice (the cell changed): imported as measurements.
    pub diverged: u64,
    /// Completed skills whose measured time failed its checks ([`crate::samples`]): journalled as rejected, not
    /// learned.
    pub samples_rejected: u64,
    /// Results in the outbox this planner did not send (their id outside its blocks, or journalled for another
    /// execution): journalled as unclaimed, not learned.
    pub unclaimed: u64,
    /// Parts' arrivals measured by their presence inputs and journalled.
    pub arrivals_measured: u64,
}

/// A result as the bridge gave it: the record, the controller's words, and when the skill's part's presence input
/// rose (seconds after the assembly's first skill; None: the part has no input).
pub(super) type Collected = (ipc_types::ExecutionRecord, String, Option<f64>);

pub struct BridgeRobot {
    node: Node,
    names: ServiceNames,
    cell_fingerprint: CellFingerprint,
    motion_fingerprint: MotionFingerprint,
    parts: usize,
    _service: BridgeExecService,
    client: BridgeClient,
    _requested: EventService,
    notifier: Notifier<ipc::Service>,
    _answered: EventService,
    answered: Listener<ipc::Service>,
    _status: open::BridgeStatusService,
    status: Subscriber<ipc::Service, BridgeStatus, ()>,
    latest: Option<BridgeReport>,
    /// Also what decides whether a result is new: it holds every request id it has an execution record for.
    journal: SharedJournal,
    replay: VecDeque<Past>,
    /// The next request id, and the end of this life's block (None until the block is journalled).
    next_request: u64,
    block_end: Option<u64>,
    check: SampleCheck,
    /// The physical episode being run (for the bridge's records).
    pub episode: u64,
    exec_timeout: Duration,
    pub stats: RobotStats,
    /// Wall time spent waiting for the bridge on skills sent live (the move home included): the robot's share of an
    /// episode, the rest being the planner's.
    pub on_robot: Duration,
    /// Executions replayed out of step with the agent, for the caller to put in the timing cache.
    pub diverged: Vec<PastExecution>,
    /// Parts' arrivals measured and journalled by this life since the caller last took them.
    pub measured: Vec<(PartId, f64)>,
    desk: OperatorDesk,
    /// What the operators said, and the plan they may ask for.
    pub operators: OperatorState,
    /// Every protective stop of this run, as (state, skill): the skill the controller stopped, in that state.
    pub stops: Vec<(AssemblyState, PartId)>,
    /// Skills sent to the robot in the current episode, and the episode they were counted for.
    step: (u64, u16),
    part_names: Vec<String>,
    /// The supply of the assembly in progress as the bridge is told it ([`supply`]).
    supply: supply::LiveSupply,
}

impl std::fmt::Debug for BridgeRobot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("BridgeRobot").field("stats", &self.stats).field("replay", &self.replay.len()).finish()
    }
}

/// How long an acknowledgement or a collect may take: they touch only the bridge's disk.
const BOOKKEEPING_TIMEOUT: Duration = Duration::from_secs(10);
const POLL: Duration = Duration::from_millis(50);

enum Exchange {
    Answer(BridgeAnswer),
    /// The bridge process that had the request is gone.
    BridgeRestarted,
    TimedOut,
}

impl BridgeRobot {
    /// A robot behind the bridge of `cell`, replaying `past` first. Its request ids come from a block it journals
    /// before its first request.
    pub fn new(
        node: Node,
        cell: &ipc_types::Cell,
        journal: SharedJournal,
        past: Vec<Past>,
        exec_timeout: Duration,
        desk: OperatorDesk,
    ) -> Result<BridgeRobot, BridgeRobotError> {
        let names = ServiceNames::new(&cell.name);
        let service = open::bridge_exec(&node, &names)?;
        let exec_name = names.bridge_exec();
        let client = service.client_builder().create().map_err(failure("client", &exec_name))?;
        let requested_name = names.bridge_requested();
        let requested = open::bridge_event(&node, &requested_name)?;
        let notifier = requested.notifier_builder().create().map_err(failure("notifier", &requested_name))?;
        let answered_name = names.bridge_answered();
        let answered_service = open::bridge_event(&node, &answered_name)?;
        let answered = answered_service.listener_builder().create().map_err(failure("listener", &answered_name))?;
        let status_name = names.bridge_status();
        let status_service = open::bridge_status(&node, &names)?;
        let status = status_service.subscriber_builder().create().map_err(failure("subscriber", &status_name))?;
        let robot = BridgeRobot {
            node,
            names,
            cell_fingerprint: CellFingerprint::of(cell),
            motion_fingerprint: MotionFingerprint::of(cell),
            parts: cell.part_count(),
            _service: service,
            client,
            _requested: requested,
            notifier,
            _answered: answered_service,
            answered,
            _status: status_service,
            status,
            latest: None,
            journal,
            replay: past.into(),
            next_request: 0,
            block_end: None,
            check: SampleCheck::new(cell),
            episode: 0,
            exec_timeout,
            stats: RobotStats::default(),
            on_robot: Duration::ZERO,
            diverged: Vec::new(),
            measured: Vec::new(),
            desk,
            operators: OperatorState::default(),
            stops: Vec::new(),
            step: (0, 0),
            part_names: cell.parts.iter().map(|p| p.name.clone()).collect(),
            supply: supply::LiveSupply::of(cell),
        };
        robot.publish_supply();
        Ok(robot)
    }

    /// Executions still to replay.
    pub fn replaying(&self) -> bool {
        self.replay.iter().any(|p| matches!(p, Past::Execution(_)))
    }

    /// The bridge's latest status, if one was heard.
    pub fn bridge(&mut self) -> Option<BridgeReport> {
        self.read_status();
        self.latest
    }

    fn terminated(&self) -> bool {
        matches!(self.node.wait(Duration::ZERO), Err(NodeWaitFailure::TerminationRequest))
    }

    fn read_status(&mut self) {
        while let Ok(Some(sample)) = self.status.receive() {
            match sample.payload().decode() {
                Ok(report) if report.cell_fingerprint == self.cell_fingerprint => self.latest = Some(report),
                Ok(report) => {
                    tracing::warn!(theirs = %report.cell_fingerprint, "a bridge of another cell")
                }
                Err(why) => tracing::warn!(%why, "unreadable bridge status"),
            }
        }
    }

    /// Waits until a bridge of this cell is connected to its controller and free to run a motion.
    pub fn wait_for_bridge(
        &mut self,
        known: &LearningState,
        idle_only: bool,
    ) -> Result<BridgeReport, BridgeRobotError> {
        let mut said = None;
        loop {
            self.read_status();
            if let Some(r) = self.latest {
                let ready = match r.state {
                    BridgeState::Idle => true,
                    BridgeState::Faulted | BridgeState::Executing => !idle_only,
                    BridgeState::Disconnected | BridgeState::Connecting => false,
                };
                if ready {
                    if r.state != BridgeState::Faulted && self.desk.board().now().waiting == Waiting::Acknowledge.code()
                    {
                        self.desk.board().waiting(Waiting::Nothing, None);
                    }
                    return Ok(r);
                }
                if said != Some(r.state) {
                    if r.state == BridgeState::Faulted {
                        // The controller holds the arm until an operator has looked: say which skill it stopped.
                        let stopped = self.stops.last().copied();
                        self.desk.board().waiting(Waiting::Acknowledge, stopped);
                        tracing::warn!(
                            fault = r.fault.map_or("none", |f| f.name()),
                            skill = %stopped.map_or("none", |(_, k)| self.part_name(k)),
                            assembled = %stopped.map_or("unknown".into(), |(s, _)| self.parts_text(s)),
                            "the bridge is faulted: waiting for an operator's `twinplan ack`"
                        );
                    } else if r.state == BridgeState::Executing {
                        // The bridge's status lags its answer by up to a publishing period: after every skill the
                        // next one waits for it, an event too ordinary for the info log (one line a skill).
                        tracing::debug!(state = %r.state, pid = r.pid, "waiting for the bridge to be ready");
                    } else {
                        tracing::info!(state = %r.state, pid = r.pid, "waiting for the bridge to be ready");
                    }
                    said = Some(r.state);
                }
            } else if said.is_none() {
                tracing::info!("waiting for a bridge of this cell");
                said = Some(BridgeState::Disconnected);
            }
            if self.terminated() {
                return Err(BridgeRobotError::Terminated);
            }
            self.serve_operators(known, false)?;
            std::thread::sleep(POLL * 4);
        }
    }

    fn part_name(&self, skill: PartId) -> &str {
        self.part_names.get(skill.index()).map_or("?", String::as_str)
    }

    fn parts_text(&self, state: AssemblyState) -> String {
        let names: Vec<&str> = state.parts().map(|k| self.part_name(k)).collect();
        if names.is_empty() { "nothing".into() } else { names.join(", ") }
    }

    /// The next request id of this life's block. The block is journalled (fsynced) before its first id goes out,
    /// above every block and execution the journal holds: an id a previous life sent, answered or not, is never
    /// sent again, whatever the clock and however fast the restarts.
    fn request_id(&mut self) -> Result<u64, BridgeRobotError> {
        if self.block_end.is_none_or(|end| self.next_request >= end) {
            let first = self.journal.borrow().next_block();
            self.journal.borrow_mut().append(&Record::RequestBlock { first })?;
            tracing::info!(first = first.0, "request ids reserved");
            self.next_request = first.0;
            self.block_end = Some(first.0.saturating_add(REQUEST_BLOCK));
        }
        let id = self.next_request;
        self.next_request += 1;
        Ok(id)
    }

    /// Sends one request and waits for its answer, for a restart of the bridge, or for `timeout`.
    fn exchange(
        &mut self,
        known: &LearningState,
        request: BridgeRequest,
        timeout: Duration,
    ) -> Result<Exchange, BridgeRobotError> {
        let name = self.names.bridge_exec();
        let pid = self.latest.map(|r| r.pid);
        let pending = self.client.send_copy(request).map_err(failure("send", &name))?;
        self.notifier.notify_with_custom_event_id(EventId::new(EVENT_REQUEST)).map_err(failure("notify", &name))?;
        let deadline = Instant::now() + timeout;
        loop {
            while let Some(response) = pending.receive().map_err(failure("receive", &name))? {
                let reply: BridgeReply = *response.payload();
                if !reply.answers(&request) {
                    continue;
                }
                return match reply.decode(self.parts) {
                    Ok(answer) => Ok(Exchange::Answer(answer)),
                    Err(why) => Err(BridgeRobotError::Refused(format!("an unreadable answer: {why}"))),
                };
            }
            self.read_status();
            if pid.is_some() && self.latest.map(|r| r.pid) != pid {
                tracing::warn!(request = request.request_id, "the bridge was restarted while it had the request");
                return Ok(Exchange::BridgeRestarted);
            }
            if self.terminated() {
                return Err(BridgeRobotError::Terminated);
            }
            self.serve_operators(known, false)?;
            let now = Instant::now();
            if now >= deadline {
                self.node.try_cleanup_dead_nodes();
                return Ok(Exchange::TimedOut);
            }
            let listen = self.names.bridge_answered();
            ipc_services::open::wait_on(&self.answered, (deadline - now).min(POLL), &listen)?;
        }
    }

    fn ask(
        &mut self,
        known: &LearningState,
        query: BridgeQuery,
        timeout: Duration,
    ) -> Result<Exchange, BridgeRobotError> {
        let id = self.request_id()?;
        let request = BridgeRequest::new(id, self.cell_fingerprint, self.motion_fingerprint, self.episode, query);
        self.exchange(known, request, timeout)
    }
}

impl PhysicalTwin for BridgeRobot {
    type Stop = DaemonError;

    fn operator_flags(&mut self, known: &LearningState) -> Result<Vec<FlagChange>, DaemonError> {
        Ok(self.flags_due(known, None)?)
    }

    fn supply_changes(&mut self, elapsed_s: f64) -> Result<Vec<SupplyChange>, DaemonError> {
        Ok(self.supply_due(elapsed_s))
    }

    /// A skill the bridge lost is an interruption (it teaches nothing); a termination request, the bridge refusing
    /// this planner, a service or the journal failing stop the learning here.
    fn execute(
        &mut self,
        known: &LearningState,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, DaemonError> {
        let replayed = replay_choice(&mut self.replay, state, last, skill);
        self.operators.pending.extend(replayed.flags);
        self.supply.due.extend(replayed.supply);
        for past in replayed.diverged {
            tracing::warn!(request = past.request_id.0, "a journalled execution no longer matches the learning");
            self.stats.diverged += 1;
            self.diverged.push(past);
        }
        if let Some(execution) = replayed.execution {
            self.stats.replayed += 1;
            return Ok(execution);
        }
        if known.flags.is_flagged(state, skill) {
            // The agent chose before the flag reached it; the robot never runs a flagged pair.
            return Ok(Execution::Interrupted { why: "an operator flagged this skill here: not sent".into() });
        }
        let sent = Instant::now();
        let execution = self.live(known, state, last, skill);
        let after = match &execution {
            Ok(Execution::Completed { .. }) => state.with(skill),
            _ => state,
        };
        self.desk.board().between_skills(after);
        self.on_robot += sent.elapsed();
        Ok(execution?)
    }
}
