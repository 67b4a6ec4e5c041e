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
use ipc_types::wire::{
    CellFingerprint, FlagNote, FlagScope, OperatorCommand, OperatorQuery, OperatorReply, OperatorRequest,
    PlannerStatus, ServiceNames, TransportStatus,
};
use ipc_types::{AssemblyState, PartId};
use std::collections::BTreeMap;

use crate::journal::{JournalError, Record, SharedJournal};
use crate::status_board::StatusBoard;
use planner::caches::EvaluationCache;
pub use planner::flags::FlagChange;
use planner::flags::OperatorFlags;

/// What the operators said that the planner has not acted on yet, and what it tells them.
#[derive(Debug, Default)]
pub struct OperatorState {
    /// Every operator flag the agent has been given, each with the interaction set it covers.
    pub flags: OperatorFlags,
    /// Flag changes the agent has not applied yet.
    pub pending: Vec<FlagChange>,
    /// An operator said the cell is reset since the last episode.
    pub reset_done: bool,
    /// The latest plan with each step's expected seconds, for `twinplan plan`.
    pub plan: Vec<(PartId, Option<f64>)>,
    /// What the learner proved of that plan, where it proved a bound.
    pub plan_proof: Option<ipc_types::wire::PlanBound>,
    /// Why and when each flag was set, by the state and skill it was set with (`flag list`).
    pub notes: BTreeMap<(AssemblyState, PartId), FlagNote>,
}

/// Each flag's reason and the physical episodes before it, as the journal holds them (their times are not
/// journalled: a flag read back is listed without one).
pub fn notes_from_journal(records: &[Record]) -> BTreeMap<(AssemblyState, PartId), FlagNote> {
    let mut notes = BTreeMap::new();
    let mut episodes = 0u32;
    for record in records {
        if let Record::EpisodeEnd { phase: ipc_types::wire::PlannerPhase::Robot, .. } = record {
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
    /// Applies a change as the learning does (`LearningState::flag_fail_within`): the flag covers the key of the
    /// twin's answer for the pair, or the named state alone with `exact_state` or where the twin never answered.
    pub fn apply(&mut self, change: &FlagChange, answers: &EvaluationCache, fingerprint: CellFingerprint) {
        apply(&mut self.flags, change, answers, fingerprint);
    }

    /// Every flag with the set it covers, in force or taken and not yet given to the agent (read as it would be
    /// applied now).
    pub fn scopes(&self, answers: &EvaluationCache, fingerprint: CellFingerprint) -> Vec<FlagScope> {
        let mut flags = self.flags.clone();
        for change in &self.pending {
            apply(&mut flags, change, answers, fingerprint);
        }
        flags.scopes().collect()
    }

    /// Whether a flag covers the pair, counting the changes not yet given to the agent.
    fn covers(
        &self,
        state: AssemblyState,
        skill: PartId,
        answers: &EvaluationCache,
        fingerprint: CellFingerprint,
    ) -> bool {
        if self.pending.is_empty() {
            return self.flags.is_flagged(state, skill);
        }
        let mut flags = self.flags.clone();
        for change in &self.pending {
            apply(&mut flags, change, answers, fingerprint);
        }
        flags.is_flagged(state, skill)
    }
}

fn apply(flags: &mut OperatorFlags, change: &FlagChange, answers: &EvaluationCache, fingerprint: CellFingerprint) {
    if !change.set {
        flags.clear(change.state, change.skill);
        return;
    }
    let set = match answers.skill(fingerprint.0, change.state, change.skill) {
        Some(known) if !change.exact_state => known.interaction_set,
        _ => AssemblyState::EVERY_PART,
    };
    flags.fail(change.state, change.skill, set);
}

pub struct OperatorDesk {
    /// The planner's status, published by its own thread.
    board: StatusBoard,
    _service: OperatorService,
    server: Server<ipc::Service, OperatorRequest, (), OperatorReply, ()>,
    name: String,
    cell_fingerprint: CellFingerprint,
    parts: usize,
    /// Flag requests received while a skill was out, answered at the next choice.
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
    /// Flags are taken only when `flags_now` (the agent is about to choose, or between episodes): a flag that
    /// arrives while a skill is out waits, unanswered, until then. So every flag in the journal sits right before
    /// the choice it changed, and a restart that replays the journal applies it at the same point.
    pub fn serve(
        &mut self,
        state: &mut OperatorState,
        journal: &SharedJournal,
        answers: &EvaluationCache,
        flags_now: bool,
    ) -> Result<(), DeskError> {
        if flags_now {
            for active in std::mem::take(&mut self.deferred) {
                let request = *active.payload();
                let reply = self.answer(&request, state, journal, answers)?;
                active.send_copy(reply).map_err(|e| ServiceError::new("respond", &self.name, e))?;
            }
        }
        while let Some(active) = self.server.receive().map_err(|e| ServiceError::new("receive", &self.name, e))? {
            let request = *active.payload();
            let is_flag =
                [OperatorCommand::FlagFail.code(), OperatorCommand::FlagClear.code()].contains(&request.command);
            // Only a flag that could be taken waits: a malformed one (or another cell's) is refused at once.
            let valid = request.cell_fingerprint == self.cell_fingerprint && request.decode(self.parts).is_ok();
            if is_flag && !flags_now && valid {
                self.deferred.push(active);
                continue;
            }
            let reply = self.answer(&request, state, journal, answers)?;
            active.send_copy(reply).map_err(|e| ServiceError::new("respond", &self.name, e))?;
        }
        Ok(())
    }

    fn answer(
        &self,
        request: &OperatorRequest,
        state: &mut OperatorState,
        journal: &SharedJournal,
        answers: &EvaluationCache,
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
                let present = state.covers(s, skill, answers, self.cell_fingerprint);
                self.flag(state, journal, change, present, &reason, reply)?
            }
            OperatorQuery::FlagClear { state: s, skill, reason } => {
                let change = FlagChange { state: s, skill, set: false, exact_state: false };
                let present = state.covers(s, skill, answers, self.cell_fingerprint);
                self.flag(state, journal, change, present, &reason, reply)?
            }
            OperatorQuery::FlagList { offset } => {
                let all: Vec<_> = state
                    .scopes(answers, self.cell_fingerprint)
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
        })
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
    Unreadable { service: String, why: ipc_types::wire::WireError },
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
) -> Result<ipc_types::wire::OperatorAnswer, AskError> {
    let flag = matches!(query, OperatorQuery::FlagFail { .. } | OperatorQuery::FlagClear { .. });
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
        let (fp, s) = (CellFingerprint(7), AssemblyState);
        let mut answers = EvaluationCache::default();
        // Skill 2 depends on parts 0, 1 and 2: part 3's presence changes nothing.
        answers.insert_skill(fp.0, s(0b0001), PartId(2), Evaluated::success().within(s(0b0111)));
        let mut operators = OperatorState::default();
        let keyed = FlagChange { state: s(0b1001), skill: PartId(2), set: true, exact_state: false };
        operators.pending.push(keyed);
        assert_eq!(operators.scopes(&answers, fp), vec![(s(0b1001), PartId(2), s(0b0111))], "listed while pending");
        assert!(operators.covers(s(0b0001), PartId(2), &answers, fp), "a pending flag covers its key");
        operators.pending.clear();
        operators.apply(&keyed, &answers, fp);
        assert!(operators.flags.is_flagged(s(0b0001), PartId(2)));
        assert!(!operators.flags.is_flagged(s(0b0011), PartId(2)), "part 1 is in the set: another key");

        let exact = FlagChange { state: s(0b0011), skill: PartId(2), set: true, exact_state: true };
        let unanswered = FlagChange { state: s(0b0001), skill: PartId(5), set: true, exact_state: false };
        operators.apply(&exact, &answers, fp);
        operators.apply(&unanswered, &answers, fp);
        let mut scopes = operators.scopes(&answers, fp);
        scopes.sort();
        let every = AssemblyState::EVERY_PART;
        assert_eq!(
            scopes,
            vec![(s(0b0001), PartId(5), every), (s(0b0011), PartId(2), every), (s(0b1001), PartId(2), s(0b0111))]
        );
        assert!(!operators.covers(s(0b1011), PartId(2), &answers, fp), "an exact flag covers its state alone");

        // A clear from another state of the key clears the keyed flag.
        operators.apply(&FlagChange { set: false, state: s(0b0001), ..keyed }, &answers, fp);
        assert!(!operators.flags.is_flagged(s(0b1001), PartId(2)));
        assert!(operators.flags.is_flagged(s(0b0011), PartId(2)));
    }
}
