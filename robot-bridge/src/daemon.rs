//! `twinplan bridge`: the one process that talks to a controller, serving the cell's bridge service over iceoryx2.
//!
//! Requests arrive on `twinplan/<cell>/bridge/exec` (one server only: a second bridge fails to start). A skill is
//! run through the [`Controller`]; its result is written to the outbox (fsynced) *before* it is answered, and stays
//! there until the planner acknowledges it, so that a result survives the bridge, the planner or the message being
//! lost; `collect` hands back the oldest one still there. A request whose id already has a result in the outbox is
//! answered from it and never run twice. Each completed run is also published as a timing sample for observers
//! (learning never takes samples from there), and the bridge's state on `bridge/status`, from a thread of its own
//! (a motion holds the serving loop for its whole length, and a status is wanted most then).
//!
//! While disconnected the bridge keeps trying to connect, with back-off, and answers `busy`; it never exits over
//! a missing controller (systemd would only restart it into the same state). SIGTERM or SIGINT ends the loop after
//! the motion in progress, if any, has ended: a skill is never abandoned half-watched.

use std::path::PathBuf;
use std::sync::{Arc, Mutex, MutexGuard};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use iceoryx2::prelude::*;
use ipc_services::open::{self, BridgeServer, ServeError, ServiceError, failure};
use ipc_services::publish::{LatestPublisher, Publishing};
use ipc_services::serve::serve_until_terminated;
use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, ExecutionRecord, PartId};
use ipc_wire::{
    BridgeInfo, BridgeQuery, BridgeReply, BridgeReport, BridgeRequest, BridgeStatus, CellFingerprint,
    MotionFingerprint, ServiceNames, TimingSample, TransportStatus,
};
use serde::{Deserialize, Serialize};

use crate::controller::{Controller, Execution};
use crate::outbox::{Outbox, OutboxError};
use crate::state::{BridgeState, Motion};
use ur_proto::skill_program::ur_pose;

/// How the bridge process is set up.
#[derive(Debug, Clone)]
pub struct BridgeOptions {
    /// Where the outbox lives (one file per unacknowledged result).
    pub outbox: PathBuf,
    pub ipc_prefix: String,
    pub ipc_root: Option<String>,
    /// The WaitSet's tick: status publication and the longest a lost notification delays a request.
    pub tick: Duration,
}

#[derive(Debug, thiserror::Error)]
pub enum BridgeDaemonError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    /// Another bridge serves this cell's controller (exit status 4, docs/codes.md).
    #[error("another bridge already serves {name}: one controller has one bridge")]
    AlreadyServed { name: String },
    #[error(transparent)]
    Outbox(#[from] OutboxError),
    /// Another bridge works on this data folder (exit status 4, docs/codes.md).
    #[error(transparent)]
    Locked(#[from] ipc_services::data_lock::LockError),
}

impl From<ServeError> for BridgeDaemonError {
    fn from(e: ServeError) -> BridgeDaemonError {
        match e {
            ServeError::AlreadyServed { name, .. } => BridgeDaemonError::AlreadyServed { name },
            ServeError::Service(e) => BridgeDaemonError::Service(e),
        }
    }
}

/// What the outbox keeps for one request: the record and the controller's words about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoredResult {
    pub record: ExecutionRecord,
    pub detail: String,
    /// When the skill's part's presence input rose, seconds after the assembly's first skill (None: no input).
    #[serde(default)]
    pub part_arrived_s: Option<f64>,
}

/// Reconnection waits grow to this.
const MAX_RECONNECT_WAIT: Duration = Duration::from_secs(10);

/// The bridge's serving state: the controller, the outbox and the counters it publishes.
#[derive(Debug)]
pub struct Bridge<C: Controller> {
    controller: C,
    outbox: Outbox,
    cell_fingerprint: CellFingerprint,
    motion_fingerprint: MotionFingerprint,
    parts: usize,
    part_names: Vec<String>,
    /// When each part is in its kit, seconds after an assembly's first skill was asked for (the cell's
    /// `available_at`; a request may say otherwise), and that moment on the controller clock with the request that
    /// was the first skill.
    arrivals: Vec<f64>,
    /// Each part's `present_input`: the controller's digital input that is high while the part is in its kit.
    inputs: Vec<Option<u8>>,
    assembly_start: Option<(u64, f64)>,
    /// The request held for its part, and when its hold began on the controller clock.
    held: Option<(u64, f64)>,
    executed: u64,
    /// Where the status thread reads the bridge's state from; told before a motion holds the loop.
    live: Option<Arc<Mutex<BridgeReport>>>,
    next_connect: Instant,
    reconnect_wait: Duration,
}

impl<C: Controller> Bridge<C> {
    pub fn new(controller: C, outbox: Outbox, cell: &Cell) -> Bridge<C> {
        Bridge {
            controller,
            outbox,
            cell_fingerprint: CellFingerprint::of(cell),
            motion_fingerprint: MotionFingerprint::of(cell),
            parts: cell.part_count(),
            part_names: cell.parts.iter().map(|p| p.name.clone()).collect(),
            arrivals: cell.parts.iter().map(|p| p.available_at).collect(),
            inputs: cell.parts.iter().map(|p| p.present_input).collect(),
            assembly_start: None,
            held: None,
            executed: 0,
            live: None,
            next_connect: Instant::now(),
            reconnect_wait: Duration::from_millis(500),
        }
    }

    pub fn controller(&self) -> &C {
        &self.controller
    }

    /// Tells `live` that a motion starts before it holds the serving loop (the status thread publishes it).
    pub fn publish_to(&mut self, live: Arc<Mutex<BridgeReport>>) {
        self.live = Some(live);
    }

    fn pending(&self) -> u32 {
        self.outbox.count().map_or(u32::MAX, |n| u32::try_from(n).unwrap_or(u32::MAX))
    }

    fn info(&self) -> BridgeInfo {
        BridgeInfo {
            cell_fingerprint: self.cell_fingerprint,
            pid: std::process::id(),
            state: self.controller.state().wire(),
            pending: self.pending(),
        }
    }

    /// Tries to connect when disconnected and the back-off allows.
    pub fn keep_connected(&mut self) {
        if !matches!(self.controller.state(), BridgeState::Disconnected) || Instant::now() < self.next_connect {
            return;
        }
        match self.controller.connect() {
            Ok(()) => self.reconnect_wait = Duration::from_millis(500),
            Err(e) => {
                tracing::warn!(error = %e, retry_in_s = self.reconnect_wait.as_secs_f64(), "controller not reachable");
                self.next_connect = Instant::now() + self.reconnect_wait;
                self.reconnect_wait = (self.reconnect_wait * 2).min(MAX_RECONNECT_WAIT);
            }
        }
    }

    /// The status the bridge publishes.
    pub fn report(&self, sequence: u64, started_unix_ns: u64) -> BridgeReport {
        BridgeReport {
            cell_fingerprint: self.cell_fingerprint,
            sequence,
            executed: self.executed,
            started_unix_ns,
            pid: std::process::id(),
            pending: self.pending(),
            state: self.controller.state().wire(),
            fault: match self.controller.state() {
                BridgeState::Faulted(f) => Some(f.outcome()),
                _ => None,
            },
        }
    }

    /// The answer to one request, and the timing sample to publish if a skill completed.
    pub fn answer(&mut self, request: &BridgeRequest) -> (BridgeReply, Option<TimingSample>) {
        if request.cell_fingerprint != self.cell_fingerprint || request.motion_fingerprint != self.motion_fingerprint {
            tracing::warn!(
                request = request.request_id,
                cell = %request.cell_fingerprint,
                motion = %request.motion_fingerprint,
                "request for another cell or motion"
            );
            let detail =
                format!("the bridge runs cell {} with motion {}", self.cell_fingerprint, self.motion_fingerprint);
            return (BridgeReply::refusal(request, TransportStatus::CellMismatch, &self.info(), &detail), None);
        }
        let query = match request.decode(self.parts) {
            Ok(q) => q,
            Err(why) => {
                tracing::warn!(request = request.request_id, %why, "malformed bridge request");
                let reply = BridgeReply::refusal(request, TransportStatus::Malformed, &self.info(), &why.to_string());
                return (reply, None);
            }
        };
        match query {
            BridgeQuery::Execute { skill, previous, assembled } => {
                self.run(request, Motion::Skill(skill), Some(skill), previous, assembled)
            }
            BridgeQuery::Home => self.run(request, Motion::Home, None, None, AssemblyState::EMPTY),
            BridgeQuery::Acknowledge { request_id } => match self.outbox.acknowledge(request_id) {
                Ok(found) => {
                    tracing::info!(request = request_id, found, "result acknowledged");
                    (BridgeReply::acknowledged(request, found, &self.info()), None)
                }
                Err(e) => (self.busy(request, &e.to_string()), None),
            },
            BridgeQuery::Collect => match self.outbox.pending::<StoredResult>() {
                Ok(pending) => match pending.first() {
                    Some((_, stored)) => {
                        let reply = BridgeReply::result(request, &stored.record, &self.info(), &stored.detail);
                        (reply.with_part_arrived(stored.part_arrived_s), None)
                    }
                    None => (BridgeReply::nothing_to_collect(request, &self.info()), None),
                },
                Err(e) => (self.busy(request, &e.to_string()), None),
            },
            BridgeQuery::ClearFault => {
                let detail = match self.controller.clear_fault() {
                    Ok(()) => "fault cleared".to_string(),
                    Err(e) => e.to_string(),
                };
                (BridgeReply::fault_handled(request, &self.info(), &detail), None)
            }
        }
    }

    /// Holds the skill of `part` until the part is in its kit: its arrival (the request's, else the cell's
    /// `available_at`) after the assembly's first skill was asked for, on the controller clock (so that a simulated
    /// controller's time scale holds for the wait as for the motions); for a part with a `present_input`, until
    /// that digital input is high, whatever the expected arrival, and the arrival measured is when it rose, or
    /// until an operator says it is there (the request then carries an arrival: a sensor stuck low). The
    /// program is sent only then, so its measured time, from its start edge to its stop edge, never includes the
    /// wait: the timing model learns the skill, the planner adds the waits. A controller that cannot be observed is
    /// not waited for (the motion then says what is wrong with it).
    ///
    /// The hold lasts at most [`HOLD_SLICE`] of wall time per request: a part still missing then is answered
    /// `busy` with the part (and the assembly's time so far), so that the planner, which sends the request again at
    /// once, can take what its operators say meanwhile (the part arrived, or is later still).
    fn wait_for_part(&mut self, part: PartId, arrival: Option<f64>, assembled: AssemblyState, request: u64) -> Held {
        let signal = self.inputs.get(part.index()).copied().flatten();
        // For a signalled part the planner sends an arrival only when an operator said the part is there.
        let said_there = signal.is_some() && arrival.is_some();
        let arrival = arrival.unwrap_or_else(|| self.arrivals.get(part.index()).copied().unwrap_or(0.0));
        if arrival <= 0.0 && signal.is_none() {
            // Nothing to wait for, nothing read: a first skill's start edge starts the assembly (`run`).
            return Held::Arrived { measured: None };
        }
        if self.first_of_an_assembly(assembled, request) || self.assembly_start.is_none() {
            self.assembly_start = self.controller.observe().ok().map(|o| (request, o.t));
        }
        let Some((_, start)) = self.assembly_start else { return Held::Arrived { measured: None } };
        let slice = Instant::now() + HOLD_SLICE;
        loop {
            let (now, inputs) = match self.controller.observe() {
                Ok(o) => (o.t, o.inputs),
                Err(e) => {
                    tracing::warn!(request, error = %e, "cannot read the controller clock: not waiting for the part");
                    return Held::Arrived { measured: None };
                }
            };
            let first = match self.held {
                Some((id, since)) if id == request => since,
                _ => {
                    self.held = Some((request, now));
                    now
                }
            };
            let there = match signal {
                Some(input) => inputs >> input & 1 == 1,
                None => now >= start + arrival,
            };
            if !there && said_there {
                // The operator's eyes over a sensor that says otherwise: run it, and measure no arrival (the input
                // never rose, and a 0 would teach a learned arrival that the part was early).
                self.held = None;
                let name = self.part_names.get(part.index()).map_or("?", String::as_str);
                tracing::warn!(
                    request,
                    part = %name,
                    input = ?signal,
                    "an operator said the part is in its kit while its input is low: running its skill, no arrival measured"
                );
                return Held::Arrived { measured: None };
            }
            if there {
                self.held = None;
                let name = self.part_names.get(part.index()).map_or("?", String::as_str);
                if now > first {
                    tracing::info!(request, part = %name, waited_s = now - first, "waited for the part to arrive");
                }
                let measured = signal.map(|input| {
                    let rose = self.controller.input_rose_at(input).map_or(0.0, |t| (t - start).max(0.0));
                    tracing::info!(request, part = %name, input, arrived_s = rose, "the part's input rose");
                    rose
                });
                return Held::Arrived { measured };
            }
            if Instant::now() >= slice {
                return Held::Missing { elapsed_s: now - start, left_s: (start + arrival - now).max(0.0), signal };
            }
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    /// Whether `request`, in state `assembled`, is the first skill of an assembly the bridge has not started yet.
    fn first_of_an_assembly(&self, assembled: AssemblyState, request: u64) -> bool {
        assembled == AssemblyState::EMPTY && self.assembly_start.is_none_or(|(id, _)| id != request)
    }

    fn busy(&self, request: &BridgeRequest, detail: &str) -> BridgeReply {
        BridgeReply::refusal(request, TransportStatus::Busy, &self.info(), detail)
    }

    fn run(
        &mut self,
        request: &BridgeRequest,
        motion: Motion,
        skill: Option<PartId>,
        previous: Option<PartId>,
        assembled: AssemblyState,
    ) -> (BridgeReply, Option<TimingSample>) {
        match self.outbox.get::<StoredResult>(request.request_id) {
            // Asked again (the caller timed out or restarted): the answer it missed, never a second run.
            Ok(Some(stored)) => {
                let reply = BridgeReply::result(request, &stored.record, &self.info(), &stored.detail);
                return (reply.with_part_arrived(stored.part_arrived_s), None);
            }
            Ok(None) => {}
            Err(e) => return (self.busy(request, &e.to_string()), None),
        }
        if let Some(live) = &self.live {
            let mut report = lock(live);
            report.state = ipc_wire::BridgeState::Executing;
            report.sequence += 1;
        }
        let mut part_arrived_s = None;
        if let Some(k) = skill {
            // Validated with the request (`decode`).
            let arrival = request.part_arrival().ok().flatten();
            match self.wait_for_part(k, arrival, assembled, request.request_id) {
                Held::Missing { elapsed_s, left_s, signal } => {
                    let name = self.part_names.get(k.index()).map_or("?", String::as_str);
                    let detail = match signal {
                        Some(input) => format!("part {name} is not in its kit: its input {input} is low"),
                        None => format!("part {name} is not in its kit: {left_s:.1} s to go on the controller clock"),
                    };
                    return (BridgeReply::waiting_for_part(request, k, elapsed_s, &self.info(), &detail), None);
                }
                Held::Arrived { measured } => part_arrived_s = measured,
            }
        }
        let execution: Execution = match self.controller.execute(motion, request.request_id) {
            Ok(e) => e,
            // Nothing ran: the caller asks again once the bridge says it is idle.
            Err(e) => return (self.busy(request, &e.to_string()), None),
        };
        self.executed += 1;
        if skill.is_some() && self.first_of_an_assembly(assembled, request.request_id) {
            self.assembly_start = Some((request.request_id, execution.start_s));
        }
        let record = ExecutionRecord {
            request_id: request.request_id,
            episode: request.episode,
            assembled,
            skill,
            previous,
            outcome: execution.outcome,
            start_s: execution.start_s,
            end_s: execution.end_s,
            duration_s: execution.duration_s(),
            final_pose: execution.final_pose.as_ref().map_or([0.0; 6], ur_pose),
        };
        let stored = StoredResult { record, detail: execution.detail, part_arrived_s };
        if let Err(e) = self.outbox.put(request.request_id, &stored) {
            // The run happened and cost a real assembly: the result still goes out (the planner journals it with
            // its own fsync), but without the outbox's second copy. Say so loudly.
            tracing::error!(request = request.request_id, error = %e, "the result could not be stored in the outbox");
        }
        let skill_name = skill.map_or("home", |k| self.part_names.get(k.index()).map_or("?", String::as_str));
        tracing::info!(request = request.request_id, episode = request.episode, skill = %skill_name,
            outcome = %stored.record.outcome, duration_s = stored.record.duration_s, "result stored");
        // The test hook `TWINPLAN_TEST_BRIDGE_EXIT_AFTER_STORING=N`: the bridge ends as a kill would, with its N-th
        // motion's result stored and not yet answered (once per outbox).
        let marker = self.outbox.dir().with_extension("exit-fired");
        if ipc_services::test_hooks::fires("TWINPLAN_TEST_BRIDGE_EXIT_AFTER_STORING", || self.executed, &marker) {
            ipc_services::test_hooks::exit_as_killed("the bridge, with a result stored and not yet answered");
        }
        let sample = TimingSample::from_record(self.cell_fingerprint, self.motion_fingerprint, &stored.record);
        let reply = BridgeReply::result(request, &stored.record, &self.info(), &stored.detail);
        (reply.with_part_arrived(stored.part_arrived_s), sample)
    }
}

/// How long the bridge holds a request for its part before it answers `busy` and the planner asks again.
const HOLD_SLICE: Duration = Duration::from_millis(100);

/// Whether a skill's part is there.
enum Held {
    /// There: with a presence input, when it rose (seconds after the assembly's start, 0 if before).
    Arrived { measured: Option<f64> },
    /// Not yet: the assembly's time so far and how long the part still is expected away, controller clock, and
    /// the input that says when it is there.
    Missing { elapsed_s: f64, left_s: f64, signal: Option<u8> },
}

/// Why the serving loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BridgeExit {
    TerminationRequested,
}

/// Serves the bridge of `cell` through `controller` until SIGTERM or SIGINT.
pub fn serve<C: Controller>(
    cell: &Cell,
    controller: C,
    options: &BridgeOptions,
) -> Result<BridgeExit, BridgeDaemonError> {
    let names = ServiceNames::new(&cell.name);
    let node = open::node(&options.ipc_prefix, options.ipc_root.as_deref(), "twinplan-bridge")?;
    let server: BridgeServer = open::bridge_server(&node, &names)?;
    // Held for the bridge's life, beside its outbox: two bridges must not share one (another cell's, another
    // prefix's bridge passes the service's check above).
    let _lock = ipc_services::data_lock::lock(&options.outbox.with_extension("lock"), "bridge")?;
    let exec_name = names.bridge_exec();
    let requested_name = names.bridge_requested();
    let requested = open::bridge_event(&node, &requested_name)?;
    let listener = requested.listener_builder().create().map_err(failure("listener", &requested_name))?;
    let answered_name = names.bridge_answered();
    let answered = open::bridge_event(&node, &answered_name)?;
    let notifier = answered.notifier_builder().create().map_err(failure("notifier", &answered_name))?;
    let timing_name = names.timing();
    let timing = open::timing(&node, &names)?;
    let timing_publisher = timing.publisher_builder().create().map_err(failure("publisher", &timing_name))?;
    let outbox = Outbox::open(&options.outbox)?;
    let mut bridge = Bridge::new(controller, outbox, cell);
    let started_unix_ns = SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64);
    let live = Arc::new(Mutex::new(bridge.report(0, started_unix_ns)));
    let _status = start_status_thread(options, &names, live.clone())?;
    bridge.publish_to(live.clone());
    tracing::info!(cell = %cell.name, outbox = %options.outbox.display(), pending = bridge.pending(), pid = std::process::id(), "bridge serving");

    let mut sequence = 0u64;
    ipc_services::supervision::ready(&format!("bridge serving cell {}", cell.name));
    serve_until_terminated(&listener, &requested_name, options.tick, || -> Result<(), BridgeDaemonError> {
        bridge.keep_connected();
        sequence += 1;
        {
            // Past the motion's own counts: the sequence only grows.
            let mut report = lock(&live);
            let next = sequence.max(report.sequence + 1);
            *report = bridge.report(next, started_unix_ns);
            sequence = next;
        }
        let mut answered_any = false;
        while let Some(active) = server.receive().map_err(|e| ServiceError::new("receive", &exec_name, e))? {
            let request = *active.payload();
            let (reply, sample) = bridge.answer(&request);
            active.send_copy(reply).map_err(|e| ServiceError::new("respond", &exec_name, e))?;
            answered_any = true;
            if let Some(sample) = sample {
                timing_publisher.send_copy(sample).map_err(|e| ServiceError::new("publish", &timing_name, e))?;
            }
        }
        if answered_any {
            notifier.notify_with_custom_event_id(EventId::new(1)).map_err(failure("notify", &answered_name))?;
        }
        Ok(())
    })?;
    tracing::info!(executed = bridge.executed, pending = bridge.pending(), "bridge stopping on a termination request");
    Ok(BridgeExit::TerminationRequested)
}

/// The bridge's status lock: the report is plain data, whole even if a holder panicked.
fn lock(live: &Mutex<BridgeReport>) -> MutexGuard<'_, BridgeReport> {
    live.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

/// The node of the thread that publishes the bridge's status (`twinplan status` lists the bridge once).
pub const STATUS_NODE_NAME: &str = "twinplan-bridge-status";

/// How often the status thread publishes.
const PUBLISH_EVERY: Duration = Duration::from_millis(100);

/// Publishes the bridge's latest report from a node of its own until dropped.
fn start_status_thread(
    options: &BridgeOptions,
    names: &ServiceNames,
    live: Arc<Mutex<BridgeReport>>,
) -> Result<LatestPublisher, ServiceError> {
    let publishing = Publishing {
        prefix: options.ipc_prefix.clone(),
        root: options.ipc_root.clone(),
        node_name: STATUS_NODE_NAME,
        service_name: names.bridge_status(),
        every: PUBLISH_EVERY,
    };
    let names = names.clone();
    LatestPublisher::start(
        publishing,
        move |node| open::bridge_status(node, &names),
        live,
        |report: &BridgeReport| (report.sequence, BridgeStatus::new(report)),
    )
}

/// Why a question to the bridge got no usable answer.
#[derive(Debug, thiserror::Error)]
pub enum AskError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("no bridge answered on {service} within {waited_s} s: is it running, and are you its user?")]
    NoAnswer { service: String, waited_s: u64 },
    #[error("an unreadable answer on {service}: {why}")]
    Unreadable { service: String, why: ipc_wire::WireError },
}

/// Asks the bridge of `cell` under `prefix` (and `root`) one thing, as an operator command does (`ack`).
pub fn ask_bridge(
    prefix: &str,
    root: Option<&str>,
    cell: &Cell,
    query: BridgeQuery,
    limit: Duration,
) -> Result<ipc_wire::BridgeAnswer, AskError> {
    let node = open::node(prefix, root, &format!("twinplan-operator-{}", std::process::id()))?;
    let names = ServiceNames::new(&cell.name);
    let service = names.bridge_exec();
    let client = open::bridge_client(&node, &names)?;
    let requested_name = names.bridge_requested();
    let requested = open::bridge_event(&node, &requested_name)?;
    let notifier = requested.notifier_builder().create().map_err(failure("notifier", &requested_name))?;
    let id = u64::from(std::process::id()) << 16;
    let request = BridgeRequest::new(id, CellFingerprint::of(cell), MotionFingerprint::of(cell), 0, query);
    let pending = client.send_copy(request).map_err(failure("send", &service))?;
    notifier.notify_with_custom_event_id(EventId::new(1)).map_err(failure("notify", &requested_name))?;
    let started = Instant::now();
    while started.elapsed() < limit {
        while let Some(response) = pending.receive().map_err(failure("receive", &service))? {
            let reply = *response.payload();
            if reply.answers(&request) {
                return reply.decode(cell.part_count()).map_err(|why| AskError::Unreadable { service, why });
            }
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    Err(AskError::NoAnswer { service, waited_s: limit.as_secs() })
}
