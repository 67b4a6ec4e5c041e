//! The twin as the planner daemon sees it: simulator processes behind iceoryx2.
//!
//! Each simulator serves its own evaluation service and announces itself; this evaluator keeps a link to every
//! simulator of this cell it heard from, sends each query to one of them (round robin over the live ones), waits
//! for the answer on the "answered" event with a timeout, and on a timeout cleans dead nodes and sends the same
//! request again, elsewhere. An answer is journalled (and fsynced) before the agent sees it; a query answered
//! before a restart is answered from the journal and never asked again. A simulator that loaded another cell is
//! never asked: it is logged once and ignored until it re-announces with this cell's fingerprint.
//!
//! A simulator that dies while it holds a request (its node is found dead while the planner waits: a segfault or
//! an abort in a dependency, which the twin's own guard cannot catch) is counted against that request; the request
//! goes to the next simulator, and after the second death the pair is answered `error` ("the simulator died
//! twice evaluating it"), journalled like any answer, so that learning carries on past a pair that kills every
//! simulator it reaches, and a restarted planner replays the same decision from its journal.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use iceoryx2::node::NodeWaitFailure;
use iceoryx2::port::client::Client;
use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use ipc_services::open::{self, EvalService, EventService, Node, ServiceError, failure};
use ipc_types::{AssemblyState, PartId};
use ipc_wire::{
    CellFingerprint, EVENT_REQUEST, EvalQuery, EvalRequest, EvalResult, ServiceNames, SimAnnouncement, TransportStatus,
};

use crate::DaemonError;
use crate::journal::{JournalError, Record, SharedJournal};
use planner::caches::{Evaluated, EvaluationCache};
use planner::twin::TwinEvaluator;

/// Why the evaluator could not answer.
#[derive(Debug, thiserror::Error)]
pub enum IpcTwinError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Journal(#[from] JournalError),
    #[error("stopped by a termination request")]
    Terminated,
}

/// A link to one simulator.
struct SimLink {
    pid: u32,
    fingerprint: CellFingerprint,
    _service: EvalService,
    _requested: EventService,
    client: Client<ipc::Service, EvalRequest, (), EvalResult, ()>,
    notifier: Notifier<ipc::Service>,
    /// Timed out since its last announcement: not asked again until it announces anew.
    suspect: bool,
}

/// Counters for the status and the tests.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct IpcTwinStats {
    pub sent: u64,
    pub answered: u64,
    pub timeouts: u64,
    pub refused_cells: u64,
    pub replayed: u64,
    /// Simulators found dead while they held a request.
    pub deaths: u64,
    /// Pairs answered `error` because simulators died twice on them.
    pub died_twice: u64,
}

/// How many simulator deaths on one request make its pair an `error`.
pub const DEATHS_PER_REQUEST: u32 = 2;

/// How often the planner, waiting for an answer, looks whether the simulator it asked is still alive.
const LIVENESS_EVERY: Duration = Duration::from_millis(100);

/// How one request to one simulator ended. Short-lived and returned once per exchange: the answer's size is fine.
#[allow(clippy::large_enum_variant)]
enum Exchange {
    Answered(EvalResult),
    /// Timed out or refused: ask again elsewhere.
    Retry,
    /// The simulator's process died holding the request.
    Died {
        pid: u32,
    },
}

pub struct IpcTwin {
    node: Node,
    names: ServiceNames,
    fingerprint: CellFingerprint,
    parts: usize,
    sims: BTreeMap<u32, SimLink>,
    mismatched: BTreeMap<u32, u64>,
    announcements: Subscriber<ipc::Service, SimAnnouncement, ()>,
    _announced: EventService,
    announced: Listener<ipc::Service>,
    _answered: EventService,
    answered: Listener<ipc::Service>,
    journal: SharedJournal,
    /// Results journalled before a restart, answered without asking.
    recorded: EvaluationCache,
    next_request: u64,
    turn: u64,
    timeout: Duration,
    pub stats: IpcTwinStats,
    /// Skill pairs the journal holds as `error` (replayed and new): the status shows them.
    pub simulation_errors: u64,
}

impl std::fmt::Debug for IpcTwin {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IpcTwin")
            .field("sims", &self.sims.keys().collect::<Vec<_>>())
            .field("stats", &self.stats)
            .finish()
    }
}

impl IpcTwin {
    pub fn new(
        node: Node,
        cell: &ipc_types::Cell,
        journal: SharedJournal,
        recorded: EvaluationCache,
        timeout: Duration,
    ) -> Result<IpcTwin, IpcTwinError> {
        let names = ServiceNames::new(&cell.name);
        let announce_name = names.announcements();
        let announcements = open::announcements(&node, &names)?
            .subscriber_builder()
            .create()
            .map_err(failure("subscriber", &announce_name))?;
        let announced_name = names.announced();
        let announced_service = open::event(&node, &announced_name)?;
        let announced = announced_service.listener_builder().create().map_err(failure("listener", &announced_name))?;
        let answered_name = names.eval_answered();
        let answered_service = open::event(&node, &answered_name)?;
        let answered = answered_service.listener_builder().create().map_err(failure("listener", &answered_name))?;
        let fingerprint = CellFingerprint::of(cell);
        let simulation_errors =
            recorded.skills_of(fingerprint.0).filter(|(_, _, e)| e.outcome == ipc_types::Outcome::Error).count() as u64;
        Ok(IpcTwin {
            node,
            names,
            fingerprint,
            parts: cell.part_count(),
            sims: BTreeMap::new(),
            mismatched: BTreeMap::new(),
            announcements,
            _announced: announced_service,
            announced,
            _answered: answered_service,
            answered,
            journal,
            recorded,
            // Request ids only need to be unique within this planner process's life.
            next_request: 1,
            turn: 0,
            timeout,
            stats: IpcTwinStats::default(),
            simulation_errors,
        })
    }

    /// Appends a record that is not an evaluation (an episode boundary).
    pub fn journal(&mut self, record: &Record) -> Result<(), JournalError> {
        self.journal.borrow_mut().append(record).map(drop)
    }

    /// Records in the journal.
    pub fn journal_len(&self) -> u64 {
        self.journal.borrow().len()
    }

    /// Simulators heard from and not suspected dead.
    pub fn alive(&self) -> usize {
        self.sims.values().filter(|s| !s.suspect).count()
    }

    fn terminated(&self) -> bool {
        matches!(self.node.wait(Duration::ZERO), Err(NodeWaitFailure::TerminationRequest))
    }

    /// Reads the announcements that arrived and links every simulator of this cell.
    fn refresh(&mut self) -> Result<(), IpcTwinError> {
        let name = self.names.announcements();
        while let Some(sample) = self.announcements.receive().map_err(failure("receive", &name))? {
            let a = *sample.payload();
            if a.instance >= open::MAX_SIMULATORS {
                tracing::warn!(
                    instance = a.instance,
                    pid = a.pid,
                    "announcement with an out-of-range instance ignored"
                );
                continue;
            }
            if a.cell_fingerprint != self.fingerprint {
                if self.mismatched.insert(a.instance, a.pid as u64) != Some(a.pid as u64) {
                    self.stats.refused_cells += 1;
                    tracing::warn!(
                        instance = a.instance,
                        pid = a.pid,
                        theirs = %a.cell_fingerprint,
                        ours = %self.fingerprint,
                        "simulator loaded another cell: refused"
                    );
                }
                self.sims.remove(&a.instance);
                continue;
            }
            self.mismatched.remove(&a.instance);
            let known =
                self.sims.get(&a.instance).is_some_and(|s| s.pid == a.pid && s.fingerprint == a.cell_fingerprint);
            if known {
                continue;
            }
            let link = self.link(a)?;
            tracing::info!(instance = a.instance, pid = a.pid, "simulator linked");
            self.sims.insert(a.instance, link);
        }
        Ok(())
    }

    fn link(&self, a: SimAnnouncement) -> Result<SimLink, IpcTwinError> {
        let eval_name = self.names.eval(a.instance);
        let service = open::eval(&self.node, &self.names, a.instance)?;
        let client = service.client_builder().create().map_err(failure("client", &eval_name))?;
        let requested_name = self.names.eval_requested(a.instance);
        let requested = open::event(&self.node, &requested_name)?;
        let notifier = requested.notifier_builder().create().map_err(failure("notifier", &requested_name))?;
        Ok(SimLink {
            pid: a.pid,
            fingerprint: a.cell_fingerprint,
            _service: service,
            _requested: requested,
            client,
            notifier,
            suspect: false,
        })
    }

    /// The next simulator to ask, round robin over the live ones; waits for one if there is none.
    fn pick(&mut self) -> Result<u32, IpcTwinError> {
        let mut waiting_since: Option<Instant> = None;
        loop {
            self.refresh()?;
            let live: Vec<u32> = self.sims.iter().filter(|(_, s)| !s.suspect).map(|(i, _)| *i).collect();
            if !live.is_empty() {
                let choice = live[(self.turn % live.len() as u64) as usize];
                self.turn += 1;
                return Ok(choice);
            }
            // Every simulator missed a deadline. One that is only slow (a loaded machine) must be asked again, or
            // the planner would wait for a new one forever: after one more timeout's wait, the suspects get another
            // chance. A dead one times out again (its node is cleaned away on every timeout) and a restarted one
            // announces itself anew.
            let suspects = self.sims.values().any(|s| s.suspect);
            if suspects && waiting_since.is_some_and(|t| t.elapsed() >= self.timeout) {
                tracing::info!(suspects = self.sims.len(), "no simulator left but suspects: asking them again");
                for sim in self.sims.values_mut() {
                    sim.suspect = false;
                }
                continue;
            }
            if self.terminated() {
                return Err(IpcTwinError::Terminated);
            }
            ipc_services::supervision::alive();
            if waiting_since.is_none() {
                tracing::info!("waiting for a simulator of this cell");
                waiting_since = Some(Instant::now());
            }
            let name = self.names.announced();
            open::wait_on(&self.announced, Duration::from_millis(200), &name)?;
        }
    }

    /// Asks until some simulator answers `query` with a result; journals it before returning it.
    fn ask(&mut self, query: EvalQuery) -> Result<Evaluated, IpcTwinError> {
        if let Some(found) = recorded(&self.recorded, self.fingerprint.0, query) {
            self.stats.replayed += 1;
            return Ok(found);
        }
        let request_id = self.next_request;
        self.next_request += 1;
        let request = EvalRequest::new(request_id, self.fingerprint, query);
        let mut died: Vec<u32> = Vec::new();
        loop {
            let instance = self.pick()?;
            let (outcome, evidence, sim_time_s, interaction_set) = match self.exchange(instance, request)? {
                Exchange::Answered(result) => {
                    let set = result.interaction_set(query.skill(), self.parts);
                    match result.result().and_then(|(o, e, t)| Ok((o, e, t, set?))) {
                        Ok(r) => r,
                        Err(why) => {
                            let pid = result.server_pid;
                            tracing::warn!(instance, pid, request = request_id, %why, "invalid result: asking again");
                            continue;
                        }
                    }
                }
                Exchange::Retry => continue,
                Exchange::Died { pid } => {
                    self.stats.deaths += 1;
                    died.push(pid);
                    tracing::warn!(instance, pid, request = request_id, query = ?query, deaths = died.len(),
                        "the simulator died holding a request");
                    if died.len() < DEATHS_PER_REQUEST as usize {
                        continue;
                    }
                    self.stats.died_twice += 1;
                    let pids: Vec<String> = died.iter().map(u32::to_string).collect();
                    let evidence = ipc_types::Evidence::new(
                        ipc_types::EvidenceKind::SimulationError,
                        format!(
                            "the simulator died twice evaluating it (processes {}): recorded as error, not asked again",
                            pids.join(" and ")
                        ),
                    );
                    tracing::error!(request = request_id, query = ?query,
                        "simulators died twice on one pair: it is journalled as error and learning goes on");
                    // No simulator said what the failure depends on: it holds for this state alone.
                    (ipc_types::Outcome::Error, evidence, 0.0, AssemblyState::EVERY_PART)
                }
            };
            self.journal.borrow_mut().append(&Record::KeyedEvaluationWithClearance {
                query,
                interaction_set,
                outcome,
                evidence: evidence.clone(),
                sim_time_s,
            })?;
            self.stats.answered += 1;
            if outcome == ipc_types::Outcome::Error && matches!(query, EvalQuery::Skill { .. }) {
                self.simulation_errors += 1;
            }
            return Ok(Evaluated::failure(outcome, evidence).within(interaction_set));
        }
    }

    /// Whether the process of simulator `instance` has died; its link and node are then cleaned away, so that the
    /// restarted simulator's announcement links anew.
    fn dead(&mut self, instance: u32) -> Option<u32> {
        let pid = self.sims.get(&instance)?.pid;
        match open::process_alive(&self.node, pid) {
            Ok(true) => None,
            Ok(false) => {
                self.sims.remove(&instance);
                let cleaned = self.node.try_cleanup_dead_nodes();
                tracing::debug!(instance, pid, cleaned = cleaned.cleanups, "dead simulator unlinked");
                Some(pid)
            }
            Err(e) => {
                tracing::warn!(instance, pid, error = %e, "cannot tell whether the simulator lives");
                None
            }
        }
    }

    /// One request to one simulator: its valid answer, a retry (timed out, refused: ask again elsewhere), or its
    /// death.
    fn exchange(&mut self, instance: u32, request: EvalRequest) -> Result<Exchange, IpcTwinError> {
        let eval_name = self.names.eval(instance);
        let Some(link) = self.sims.get(&instance) else { return Ok(Exchange::Retry) };
        let pending = link.client.send_copy(request).map_err(failure("send", &eval_name))?;
        link.notifier
            .notify_with_custom_event_id(EventId::new(EVENT_REQUEST))
            .map_err(failure("notify", &eval_name))?;
        self.stats.sent += 1;
        let deadline = Instant::now() + self.timeout;
        let mut look_at = Instant::now() + LIVENESS_EVERY;
        let answered_name = self.names.eval_answered();
        loop {
            while let Some(response) = pending.receive().map_err(failure("receive", &eval_name))? {
                let result = *response.payload();
                if result.request_id != request.request_id {
                    continue;
                }
                match result.status() {
                    Ok(TransportStatus::Ok) if result.query(self.parts).ok() == request.query(self.parts).ok() => {
                        return Ok(Exchange::Answered(result));
                    }
                    Ok(TransportStatus::CellMismatch) => {
                        tracing::warn!(
                            instance,
                            theirs = %result.cell_fingerprint,
                            "simulator answered for another cell"
                        );
                        self.stats.refused_cells += 1;
                        self.sims.remove(&instance);
                        return Ok(Exchange::Retry);
                    }
                    other => {
                        tracing::warn!(instance, request = request.request_id, status = ?other, "simulator could not answer");
                        return Ok(Exchange::Retry);
                    }
                }
            }
            if self.terminated() {
                return Err(IpcTwinError::Terminated);
            }
            ipc_services::supervision::alive();
            let now = Instant::now();
            if now >= look_at {
                look_at = now + LIVENESS_EVERY;
                if let Some(pid) = self.dead(instance) {
                    return Ok(Exchange::Died { pid });
                }
            }
            if now >= deadline {
                self.stats.timeouts += 1;
                if let Some(pid) = self.dead(instance) {
                    return Ok(Exchange::Died { pid });
                }
                let cleaned = self.node.try_cleanup_dead_nodes();
                tracing::warn!(
                    instance,
                    request = request.request_id,
                    cleaned = cleaned.cleanups,
                    "no answer in time: asking again"
                );
                if let Some(link) = self.sims.get_mut(&instance) {
                    link.suspect = true;
                }
                return Ok(Exchange::Retry);
            }
            open::wait_on(&self.answered, (deadline - now).min(Duration::from_millis(50)), &answered_name)?;
        }
    }
}

fn recorded(cache: &EvaluationCache, fingerprint: u64, query: EvalQuery) -> Option<Evaluated> {
    match query {
        EvalQuery::Skill { state, skill } => cache.skill(fingerprint, state, skill).cloned(),
        EvalQuery::Transit { state, previous, skill } => cache.transit(fingerprint, state, previous, skill).cloned(),
    }
}

impl TwinEvaluator for IpcTwin {
    type Stop = DaemonError;

    fn evaluate_skill(&mut self, state: AssemblyState, skill: PartId) -> Result<Evaluated, DaemonError> {
        // A termination request, a service or the journal failing stops the learning right here: the question is
        // never answered with a made-up outcome.
        Ok(self.ask(EvalQuery::Skill { state, skill })?)
    }

    fn evaluate_transit(
        &mut self,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Evaluated, DaemonError> {
        Ok(self.ask(EvalQuery::Transit { state, previous: last, skill })?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::{Evidence, EvidenceKind, Outcome};

    fn skill(state: u128, skill: u8) -> EvalQuery {
        EvalQuery::Skill { state: AssemblyState(state), skill: PartId(skill) }
    }

    #[test]
    fn a_journalled_keyed_answer_answers_every_state_with_its_key_and_an_old_one_its_own_state() {
        let fp = 7;
        let records = vec![
            Record::Evaluation {
                query: skill(0b0001, 2),
                outcome: Outcome::Collision,
                evidence: Evidence::new(EvidenceKind::Contact, "finger hits the peg"),
                sim_time_s: 1.0,
            },
            // Skill 4 depends on parts 0, 1 and 4: part 3's presence changes nothing.
            Record::KeyedEvaluation {
                query: skill(0b1001, 4),
                interaction_set: AssemblyState(0b1_0011),
                outcome: Outcome::Success,
                evidence: Evidence::none(),
                sim_time_s: 2.0,
            },
        ];
        let cache = crate::recorded_answers(&records, fp);
        let outcome = |q| recorded(&cache, fp, q).map(|e| e.outcome);
        assert_eq!(outcome(skill(0b0001, 2)), Some(Outcome::Collision));
        assert_eq!(outcome(skill(0b0101, 2)), None, "an older planner's answer holds for its own state only");
        assert_eq!(outcome(skill(0b0001, 4)), Some(Outcome::Success), "the same key: answered without a simulator");
        assert_eq!(outcome(skill(0b0101, 4)), Some(Outcome::Success));
        assert_eq!(outcome(skill(0b0011, 4)), None, "part 1 is in the set: another key");
        let answer = recorded(&cache, fp, skill(0b1101, 4)).map(|e| e.interaction_set);
        assert_eq!(answer, Some(AssemblyState(0b1_0011)), "the set travels with the answer");
    }
}
