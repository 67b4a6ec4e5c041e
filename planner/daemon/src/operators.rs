//! The planner's operator desk: the `planner/command` service through which the cell's people flag failed skills,
//! say the cell is reset, and ask for the plan.
//!
//! The planner is busy running skills, so the desk is polled wherever it waits (for the bridge's answer, for the
//! bridge to be ready, for the reset) and before each skill is chosen. A flag is journalled (fsynced) before it is
//! acknowledged, so an accepted flag survives any crash; it reaches the agent before its next choice and the robot
//! adapter refuses to send a flagged pair even if asked.

use iceoryx2::active_request::ActiveRequest;
use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use ipc_services::open::{self, Node, OperatorService, ServiceError};
use ipc_types::{AssemblyState, PartId};
use ipc_wire::{
    CellFingerprint, FlagNote, FlagScope, OperatorCommand, OperatorQuery, OperatorReply, OperatorRequest,
    PlannerStatus, ServiceNames, TransportStatus,
};
use std::borrow::Cow;
use std::collections::BTreeMap;

use crate::journal::{JournalError, Record, SharedJournal};
use crate::status_board::StatusBoard;
pub use planner::flags::FlagChange;
use planner::flags::OperatorFlags;
use planner::learning::LearningState;
use planner::supply::SupplyChange;

/// What the operators said that the planner has not acted on yet, and what it tells them. The flags in force are
/// the learner's own ([`LearningState::flags`]): the desk reads them from it, never from a copy.
#[derive(Debug, Default)]
pub struct OperatorState {
    /// Flag changes the agent has not applied yet.
    pub pending: Vec<FlagChange>,
    /// An operator said the cell is reset since the last episode.
    pub reset_done: bool,
    /// The latest plan with each step's expected seconds, for `twinplan plan`.
    pub plan: Vec<(PartId, Option<f64>)>,
    /// What the learner proved of that plan, where it proved a bound.
    pub plan_proof: Option<ipc_wire::PlanBound>,
    /// Why and when each flag was set, by the state and skill it was set with (`flag list`).
    pub notes: BTreeMap<(AssemblyState, PartId), FlagNote>,
    /// Supply changes journalled and not yet given to the learning, each with whether it was taken while the
    /// bridge held a skill for its part.
    pub supply_pending: Vec<(SupplyChange, bool)>,
}

/// Each flag's reason and the physical episodes before it, as the journal holds them (their times are not
/// journalled: a flag read back is listed without one).
pub fn notes_from_journal(records: &[Record]) -> BTreeMap<(AssemblyState, PartId), FlagNote> {
    let mut notes = BTreeMap::new();
    let mut episodes = 0u32;
    for record in records {
        if let Record::EpisodeEnd { phase: ipc_wire::PlannerPhase::Robot, .. } = record {
            episodes += 1;
        }
        if let Some((change, reason)) = record.flag_change()
            && change.set
        {
            let note = FlagNote { reason: reason.to_string(), set_unix_ms: None, after_physical_episodes: episodes };
            notes.insert((change.state, change.skill), note);
        }
    }
    notes
}

impl OperatorState {
    /// The learner's flags as they will be once it has the changes it has not been given yet.
    fn flags_after_pending<'a>(&self, known: &'a LearningState) -> Cow<'a, OperatorFlags> {
        if self.pending.is_empty() {
            return Cow::Borrowed(&known.flags);
        }
        let mut flags = known.flags.clone();
        for change in &self.pending {
            flags.apply(change, &known.evaluations, known.cell.fingerprint);
        }
        Cow::Owned(flags)
    }

    /// Every flag with the set it covers, in force or taken and not yet given to the agent.
    pub fn scopes(&self, known: &LearningState) -> Vec<FlagScope> {
        self.flags_after_pending(known).scopes().collect()
    }

    /// Whether a flag covers the pair, counting the changes not yet given to the agent.
    fn covers(&self, state: AssemblyState, skill: PartId, known: &LearningState) -> bool {
        self.flags_after_pending(known).is_flagged(state, skill)
    }
}

/// Whether `command` is one of the supply commands.
fn is_supply(command: u8) -> bool {
    [OperatorCommand::SupplyLate.code(), OperatorCommand::SupplyArrived.code()].contains(&command)
}

pub struct OperatorDesk {
    /// The planner's status, published by its own thread.
    board: StatusBoard,
    _service: OperatorService,
    server: Server<ipc::Service, OperatorRequest, (), OperatorReply, ()>,
    name: String,
    cell_fingerprint: CellFingerprint,
    parts: usize,
    /// Part names, for the answers.
    part_names: Vec<String>,
    /// Flag and supply requests received while a skill was out, answered at the next choice.
    deferred: Vec<ActiveRequest<ipc::Service, OperatorRequest, (), OperatorReply, ()>>,
}

impl std::fmt::Debug for OperatorDesk {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("OperatorDesk").field("service", &self.name).finish()
    }
}

impl OperatorDesk {
    pub fn new(node: &Node, cell: &ipc_types::Cell, board: StatusBoard) -> Result<OperatorDesk, ServiceError> {
        let names = ServiceNames::new(&cell.name);
        let name = names.planner_command();
        let service = open::planner_commands(node, &names)?;
        let server = service.server_builder().create().map_err(open::failure("server", &name))?;
        Ok(OperatorDesk {
            board,
            _service: service,
            server,
            name,
            cell_fingerprint: CellFingerprint::of(cell),
            parts: cell.part_count(),
            part_names: cell.parts.iter().map(|p| p.name.clone()).collect(),
            deferred: Vec::new(),
        })
    }

    /// Publishes the planner's counters, phase and plan.
    pub fn publish(&self, status: PlannerStatus) {
        self.board.counts(&status, String::new);
    }

    /// The board the planner's status is published from.
    pub fn board(&self) -> &StatusBoard {
        &self.board
    }

    /// Answers every waiting request, changing `state` (and the journal) as they say.
    ///
    /// Flags and supply changes are taken only when `flags_now` (the agent is about to choose, or between
    /// episodes): one that arrives while a skill is out waits, unanswered, until then. So every flag in the journal
    /// sits right before the choice it changed, and a restart that replays the journal applies it at the same
    /// point. `supply_held`: the bridge holds the next skill for its part (nothing runs), so supply changes are
    /// taken now too, and the bridge hears of them at once.
    pub fn serve(
        &mut self,
        state: &mut OperatorState,
        journal: &SharedJournal,
        known: &LearningState,
        flags_now: bool,
        supply_held: bool,
    ) -> Result<(), DeskError> {
        let takes = |command: u8| flags_now || (supply_held && is_supply(command));
        if flags_now || supply_held {
            for active in std::mem::take(&mut self.deferred) {
                let request = *active.payload();
                if !takes(request.command) {
                    self.deferred.push(active);
                    continue;
                }
                let reply = self.answer(&request, state, journal, known, flags_now)?;
                active.send_copy(reply).map_err(|e| ServiceError::new("respond", &self.name, e))?;
            }
        }
        while let Some(active) = self.server.receive().map_err(|e| ServiceError::new("receive", &self.name, e))? {
            let request = *active.payload();
            let is_flag =
                [OperatorCommand::FlagFail.code(), OperatorCommand::FlagClear.code()].contains(&request.command);
            // Only a flag that could be taken waits: a malformed one (or another cell's) is refused at once.
            let valid = request.cell_fingerprint == self.cell_fingerprint && request.decode(self.parts).is_ok();
            if (is_flag || is_supply(request.command)) && !takes(request.command) && valid {
                self.deferred.push(active);
                continue;
            }
            let reply = self.answer(&request, state, journal, known, flags_now)?;
            active.send_copy(reply).map_err(|e| ServiceError::new("respond", &self.name, e))?;
        }
        Ok(())
    }

    fn answer(
        &self,
        request: &OperatorRequest,
        state: &mut OperatorState,
        journal: &SharedJournal,
        known: &LearningState,
        at_choice: bool,
    ) -> Result<OperatorReply, DeskError> {
        let reply = |status, accepted, detail: &str| {
            OperatorReply::new(request, self.cell_fingerprint, status, accepted, detail)
        };
        if request.cell_fingerprint != self.cell_fingerprint {
            let detail = format!("the planner learns cell {}", self.cell_fingerprint);
            return Ok(reply(TransportStatus::CellMismatch, false, &detail));
        }
        let query = match request.decode(self.parts) {
            Ok(q) => q,
            Err(why) => return Ok(reply(TransportStatus::Malformed, false, &why.to_string())),
        };
        Ok(match query {
            OperatorQuery::FlagFail { state: s, skill, reason, exact_state } => {
                let change = FlagChange { state: s, skill, set: true, exact_state };
                let present = state.covers(s, skill, known);
                self.flag(state, journal, change, present, &reason, reply)?
            }
            OperatorQuery::FlagClear { state: s, skill, reason } => {
                let change = FlagChange { state: s, skill, set: false, exact_state: false };
                let present = state.covers(s, skill, known);
                self.flag(state, journal, change, present, &reason, reply)?
            }
            OperatorQuery::FlagList { offset } => {
                let all: Vec<_> = state
                    .scopes(known)
                    .into_iter()
                    .map(|scope| {
                        let note = state.notes.get(&(scope.0, scope.1)).cloned().unwrap_or_default();
                        (scope, note)
                    })
                    .collect();
                reply(TransportStatus::Ok, true, "").with_flags(&all, offset as usize)
            }
            OperatorQuery::ResetDone => {
                state.reset_done = true;
                tracing::info!("an operator says the cell is reset");
                reply(TransportStatus::Ok, true, "reset taken")
            }
            OperatorQuery::Plan => {
                reply(TransportStatus::Ok, true, "").with_plan(&state.plan).with_proof(state.plan_proof)
            }
            OperatorQuery::SupplyLate { part, eta_s } => {
                self.supply(state, journal, SupplyChange { part, eta_s }, !at_choice, reply)?
            }
            OperatorQuery::SupplyArrived { part } => {
                self.supply(state, journal, SupplyChange { part, eta_s: 0.0 }, !at_choice, reply)?
            }
        })
    }

    /// Takes one supply change: journalled first, then the learning and the bridge are told.
    fn supply(
        &self,
        state: &mut OperatorState,
        journal: &SharedJournal,
        change: SupplyChange,
        while_held: bool,
        reply: impl Fn(TransportStatus, bool, &str) -> OperatorReply,
    ) -> Result<OperatorReply, DeskError> {
        let SupplyChange { part, eta_s } = change;
        journal.borrow_mut().append(&Record::SupplyChange { part, eta_s, while_held })?;
        state.supply_pending.push((change, while_held));
        let name = self.part_names.get(part.index()).map_or("?", String::as_str);
        tracing::info!(part = %name, eta_s, while_held, "operator's supply change stored");
        let detail = if change.arrived() {
            format!("taken: {name} arrived")
        } else {
            format!("taken: {name} expected in {eta_s} s")
        };
        Ok(reply(TransportStatus::Ok, true, &detail))
    }

    /// Sets or clears one flag: journalled first, then the agent is told (in force from then on, with the
    /// interaction set the agent reads for it).
    fn flag(
        &self,
        state: &mut OperatorState,
        journal: &SharedJournal,
        change: FlagChange,
        present: bool,
        reason: &str,
        reply: impl Fn(TransportStatus, bool, &str) -> OperatorReply,
    ) -> Result<OperatorReply, DeskError> {
        let FlagChange { state: s, skill, set, exact_state } = change;
        if !set && !present {
            return Ok(reply(TransportStatus::Ok, false, "no such flag"));
        }
        if set && present {
            return Ok(reply(TransportStatus::Ok, true, "already flagged"));
        }
        let record = Record::ScopedFlag { state: s, skill, set, exact_state, reason: reason.to_string() };
        journal.borrow_mut().append(&record)?;
        state.pending.push(change);
        if set {
            let now = std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis());
            let note = FlagNote {
                reason: reason.to_string(),
                set_unix_ms: Some(u64::try_from(now).unwrap_or(u64::MAX)),
                after_physical_episodes: u32::try_from(self.board.now().physical_episodes).unwrap_or(u32::MAX),
            };
            state.notes.insert((s, skill), note);
        }
        tracing::info!(state = s.0, skill = skill.0, set, exact_state, reason = %reason, "operator flag stored");
        Ok(reply(TransportStatus::Ok, true, if set { "flag stored" } else { "flag cleared" }))
    }
}

#[derive(Debug, thiserror::Error)]
pub enum DeskError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Journal(#[from] JournalError),
}

/// Why an operator's question got no usable answer.
#[derive(Debug, thiserror::Error)]
pub enum AskError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error("no planner answered on {service} within {waited_s} s: is it running, and are you its user?")]
    NoAnswer { service: String, waited_s: u64 },
    #[error("an unreadable answer on {service}: {why}")]
    Unreadable { service: String, why: ipc_wire::WireError },
}

/// How long an operator waits for most answers.
pub const ANSWER_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(5);
/// How long a flag may wait: the planner takes flags between skills, so a skill in progress (or a bridge that is
/// away) delays the answer.
pub const FLAG_TIMEOUT: std::time::Duration = std::time::Duration::from_secs(600);

/// Asks the planner of `cell` under `prefix` (and `root`) one thing, as an operator command does; `slow` is called
/// once if the answer takes longer than [`ANSWER_TIMEOUT`] (a flag waits for the end of a skill).
pub fn ask_planner(
    prefix: &str,
    root: Option<&str>,
    cell: &ipc_types::Cell,
    query: &OperatorQuery,
    slow: impl FnOnce(),
) -> Result<ipc_wire::OperatorAnswer, AskError> {
    // A flag or a supply change waits for the end of a skill.
    let flag = matches!(
        query,
        OperatorQuery::FlagFail { .. }
            | OperatorQuery::FlagClear { .. }
            | OperatorQuery::SupplyLate { .. }
            | OperatorQuery::SupplyArrived { .. }
    );
    let node = open::node(prefix, root, &format!("twinplan-operator-{}", std::process::id()))?;
    let names = ServiceNames::new(&cell.name);
    let service = names.planner_command();
    let port = open::planner_commands(&node, &names)?;
    let client = port.client_builder().create().map_err(open::failure("client", &service))?;
    let request = OperatorRequest::new(u64::from(std::process::id()), CellFingerprint::of(cell), query);
    let pending = client.send_copy(request).map_err(open::failure("send", &service))?;
    let started = std::time::Instant::now();
    let limit = if flag { FLAG_TIMEOUT } else { ANSWER_TIMEOUT };
    let mut slow = Some(slow);
    while started.elapsed() < limit {
        if started.elapsed() > ANSWER_TIMEOUT
            && let Some(tell) = slow.take()
        {
            tell();
        }
        while let Some(response) = pending.receive().map_err(open::failure("receive", &service))? {
            let reply = *response.payload();
            if reply.request_id == request.request_id {
                return reply.decode(cell.part_count()).map_err(|why| AskError::Unreadable { service, why });
            }
        }
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
    Err(AskError::NoAnswer { service, waited_s: limit.as_secs() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use planner::caches::Evaluated;

    #[test]
    fn a_flag_covers_the_key_of_the_twins_answer_unless_exact_or_unanswered() {
        let s = AssemblyState;
        let cell = planner::learning::CellKey { fingerprint: 7, motion_fingerprint: 8, parts: 6 };
        let mut known = LearningState::new(cell, planner::params::Hyperparameters::default(), 1);
        // Skill 2 depends on parts 0, 1 and 2: part 3's presence changes nothing.
        known.evaluations.insert_skill(7, s(0b0001), PartId(2), Evaluated::success().within(s(0b0111)));
        let mut operators = OperatorState::default();
        let keyed = FlagChange { state: s(0b1001), skill: PartId(2), set: true, exact_state: false };
        operators.pending.push(keyed);
        assert_eq!(operators.scopes(&known), vec![(s(0b1001), PartId(2), s(0b0111))], "listed while pending");
        assert!(operators.covers(s(0b0001), PartId(2), &known), "a pending flag covers its key");
        assert!(!known.flags.is_flagged(s(0b0001), PartId(2)), "pending: not the learner's yet");
        operators.pending.clear();
        known.apply_flag(&keyed);
        assert!(operators.covers(s(0b0001), PartId(2), &known), "the learner's flag, read from the learner");
        assert!(!operators.covers(s(0b0011), PartId(2), &known), "part 1 is in the set: another key");

        let exact = FlagChange { state: s(0b0011), skill: PartId(2), set: true, exact_state: true };
        let unanswered = FlagChange { state: s(0b0001), skill: PartId(5), set: true, exact_state: false };
        operators.pending.extend([exact, unanswered]);
        let mut scopes = operators.scopes(&known);
        scopes.sort();
        let every = AssemblyState::EVERY_PART;
        assert_eq!(
            scopes,
            vec![(s(0b0001), PartId(5), every), (s(0b0011), PartId(2), every), (s(0b1001), PartId(2), s(0b0111))]
        );
        assert!(!operators.covers(s(0b1011), PartId(2), &known), "an exact flag covers its state alone");

        // A clear from another state of the key clears the keyed flag, and not the exact one.
        operators.pending.push(FlagChange { set: false, state: s(0b0001), ..keyed });
        assert!(!operators.covers(s(0b1001), PartId(2), &known));
        assert!(operators.covers(s(0b0011), PartId(2), &known));
    }
}
