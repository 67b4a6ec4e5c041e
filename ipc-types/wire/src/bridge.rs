//! The robot bridge's messages: the planner (or an operator) asks the one bridge of a controller to run a skill,
//! then collects and acknowledges the results the bridge keeps until the planner has journalled them.
//!
//! A result can outlive the request that asked for it (the caller timed out, or restarted): the bridge keeps every
//! result in its outbox until it is acknowledged, so `collect` returns it later under its own request id.

use super::fingerprints::{CellFingerprint, MotionFingerprint};
use iceoryx2_bb_derive_macros::ZeroCopySend;
use iceoryx2_bb_elementary_traits::zero_copy_send::ZeroCopySend;
use ipc_types::coded_enum;
use serde::{Deserialize, Serialize};

use super::eval::{NO_PREVIOUS, WireState, valid_part, valid_state};
use super::text::{read_text, write_text};
use super::{TransportStatus, WireError};
use ipc_types::execution::{ExecOutcome, ExecutionRecord};
use ipc_types::ids::{AssemblyState, PartId};

/// `skill` of a home move, and of a request or reply that names no skill.
pub const NO_SKILL: u8 = u8::MAX;
/// `outcome` of a reply without a result; `fault` of a status that no fault holds.
pub const NO_OUTCOME: u8 = u8::MAX;
/// Bytes of `BridgeReply::detail`.
pub const DETAIL_LEN: usize = 160;

coded_enum! {
    /// What a caller asks the bridge.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum BridgeCommand: u8 {
        Execute = 0 as "execute",
        Home = 1 as "home",
        Acknowledge = 2 as "acknowledge",
        Collect = 3 as "collect",
        ClearFault = 4 as "clear_fault",
    }
}

coded_enum! {
    /// Where the bridge stands with its controller.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
    #[serde(rename_all = "snake_case")]
    pub enum BridgeState: u8 {
        Disconnected = 0 as "disconnected",
        Connecting = 1 as "connecting",
        Idle = 2 as "idle",
        Executing = 3 as "executing",
        /// A protective or emergency stop holds the bridge until an operator clears it.
        Faulted = 4 as "faulted",
    }
}

/// A validated request, in typed form.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum BridgeQuery {
    /// Run `skill` after `previous` (`None`: the tool is at home) in state `assembled`.
    Execute { skill: PartId, previous: Option<PartId>, assembled: AssemblyState },
    /// Move the tool home before an episode's first skill.
    Home,
    /// The planner journalled the result of `request_id`: the bridge may forget it.
    Acknowledge { request_id: u64 },
    /// Answer with the oldest unacknowledged result, if any.
    Collect,
    /// An operator acknowledged a protective or emergency stop.
    ClearFault,
}

impl BridgeQuery {
    pub fn command(&self) -> BridgeCommand {
        match self {
            BridgeQuery::Execute { .. } => BridgeCommand::Execute,
            BridgeQuery::Home => BridgeCommand::Home,
            BridgeQuery::Acknowledge { .. } => BridgeCommand::Acknowledge,
            BridgeQuery::Collect => BridgeCommand::Collect,
            BridgeQuery::ClearFault => BridgeCommand::ClearFault,
        }
    }
}

/// Planner or operator to bridge: one command.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
// v2 added `part_arrival_s`, v3 states of 128 parts (`WireState`).
#[type_name("twinplan.BridgeRequest.v3")]
#[repr(C)]
pub struct BridgeRequest {
    pub request_id: u64,
    /// The 64-bit cell fingerprint the caller loaded.
    pub cell_fingerprint: CellFingerprint,
    /// The 64-bit motion fingerprint the caller loaded: a bridge that moves the robot differently must not run it.
    pub motion_fingerprint: MotionFingerprint,
    /// The physical episode, for the record.
    pub episode: u64,
    /// State before the skill, bit i = part i; 0 unless `execute`.
    pub assembled: WireState,
    /// For `acknowledge`, the request id being acknowledged; else 0.
    pub subject: u64,
    /// `BridgeCommand` code.
    pub command: u8,
    /// For `execute`, the skill (its part id); else `NO_SKILL`.
    pub skill: u8,
    /// For `execute`, the skill before it (`NO_PREVIOUS`: from home); else `NO_PREVIOUS`.
    pub previous: u8,
    pub reserved: [u8; 5],
    /// For `execute`, when the skill's part is in its kit, seconds after the assembly's first skill was asked for
    /// (0: there from the start); NaN: the bridge's own cell says (`available_at`).
    pub part_arrival_s: f64,
}

impl BridgeRequest {
    pub fn new(
        request_id: u64,
        cell_fingerprint: CellFingerprint,
        motion_fingerprint: MotionFingerprint,
        episode: u64,
        query: BridgeQuery,
    ) -> BridgeRequest {
        let (assembled, subject, skill, previous) = match query {
            BridgeQuery::Execute { skill, previous, assembled } => {
                (assembled.words(), 0, skill.0, previous.map_or(NO_PREVIOUS, |p| p.0))
            }
            BridgeQuery::Acknowledge { request_id } => ([0; 2], request_id, NO_SKILL, NO_PREVIOUS),
            BridgeQuery::Home | BridgeQuery::Collect | BridgeQuery::ClearFault => ([0; 2], 0, NO_SKILL, NO_PREVIOUS),
        };
        BridgeRequest {
            request_id,
            cell_fingerprint,
            motion_fingerprint,
            episode,
            assembled,
            subject,
            command: query.command().code(),
            skill,
            previous,
            reserved: [0; 5],
            part_arrival_s: f64::NAN,
        }
    }

    /// The typed query, if every field the command uses makes sense for a cell of `parts` parts.
    ///
    /// Only codes and ranges are checked: whether the skill may run in that state is the bridge's question.
    pub fn decode(&self, parts: usize) -> Result<BridgeQuery, WireError> {
        let command = BridgeCommand::from_code(self.command)
            .ok_or(WireError::UnknownCode { field: "command", code: self.command })?;
        if command == BridgeCommand::Execute {
            self.part_arrival()?;
        }
        Ok(match command {
            BridgeCommand::Execute => BridgeQuery::Execute {
                skill: valid_part(self.skill, "skill", parts)?,
                previous: optional_part(self.previous, "previous", parts)?,
                assembled: valid_state(self.assembled, parts)?,
            },
            BridgeCommand::Home => BridgeQuery::Home,
            BridgeCommand::Acknowledge => BridgeQuery::Acknowledge { request_id: self.subject },
            BridgeCommand::Collect => BridgeQuery::Collect,
            BridgeCommand::ClearFault => BridgeQuery::ClearFault,
        })
    }
}

/// `NO_PREVIOUS` (or `NO_SKILL`, the same value) as `None`, any other id validated.
fn optional_part(id: u8, field: &'static str, parts: usize) -> Result<Option<PartId>, WireError> {
    if id == NO_PREVIOUS { Ok(None) } else { valid_part(id, field, parts).map(Some) }
}

fn finite(value: f64, field: &'static str) -> Result<f64, WireError> {
    if value.is_finite() { Ok(value) } else { Err(WireError::NotFinite { field, value }) }
}

fn non_negative(value: f64, field: &'static str) -> Result<f64, WireError> {
    let value = finite(value, field)?;
    if value < 0.0 { Err(WireError::Negative { field, value }) } else { Ok(value) }
}

fn flag(value: u8, field: &'static str) -> Result<bool, WireError> {
    match value {
        0 => Ok(false),
        1 => Ok(true),
        code => Err(WireError::UnknownCode { field, code }),
    }
}

/// What every reply says about the bridge that sends it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BridgeInfo {
    /// The fingerprint of the cell the bridge loaded (so a mismatch says which cell it has).
    pub cell_fingerprint: CellFingerprint,
    pub pid: u32,
    /// The bridge's state after the request.
    pub state: BridgeState,
    /// Unacknowledged results left in the outbox after this reply.
    pub pending: u32,
}

/// Bridge to caller: the answer to one `BridgeRequest`.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
// v2 added `waiting_for_part`, v3 `part_arrived_s`, v4 states of 128 parts (`WireState`).
#[type_name("twinplan.BridgeReply.v4")]
#[repr(C)]
pub struct BridgeReply {
    /// The request's id.
    pub request_id: u64,
    /// The bridge's cell fingerprint.
    pub cell_fingerprint: CellFingerprint,
    /// Which execution the result belongs to: the request's own for execute and home, the collected one's for
    /// collect, 0 without a result.
    pub result_request_id: u64,
    /// With a result, the result's episode; else the request's.
    pub episode: u64,
    /// With a result, the state before that run; else the request's.
    pub assembled: WireState,
    /// Controller clock, seconds, at the program's start edge.
    pub start_s: f64,
    /// Controller clock, seconds, at the program's stop edge.
    pub end_s: f64,
    pub duration_s: f64,
    /// x, y, z in metres, rotation vector in radians, world frame.
    pub final_pose: [f64; 6],
    pub pending: u32,
    pub bridge_pid: u32,
    /// `TransportStatus` code.
    pub status: u8,
    /// `ExecOutcome` code when `has_result` is 1, else `NO_OUTCOME`.
    pub outcome: u8,
    /// The request's command, echoed.
    pub command: u8,
    /// With a result, the result's skill (`NO_SKILL` for a home move); else the request's.
    pub skill: u8,
    /// With a result, the result's previous skill; else the request's.
    pub previous: u8,
    pub has_result: u8,
    /// `BridgeState` code after the request.
    pub bridge_state: u8,
    /// For acknowledge: 1 if the result was still in the outbox.
    pub found: u8,
    /// With `busy` for an `execute`: its part (id) is not in its kit yet, nothing ran (send again); else `NO_SKILL`.
    pub waiting_for_part: u8,
    pub reserved: [u8; 7],
    /// With `waiting_for_part`: seconds since the assembly's first skill, controller clock; else 0.
    pub assembly_elapsed_s: f64,
    /// With a skill's result: when its part's `present_input` rose, seconds after the assembly's first skill on the
    /// controller clock (0: it was there before); NaN when the part has no input or the reply has no result.
    pub part_arrived_s: f64,
    /// Why a skill failed or a request was refused.
    pub detail: [u8; DETAIL_LEN],
}

impl BridgeReply {
    pub(super) fn without_result(
        request: &BridgeRequest,
        status: TransportStatus,
        bridge: &BridgeInfo,
        detail: &str,
    ) -> BridgeReply {
        let mut reply = BridgeReply {
            request_id: request.request_id,
            cell_fingerprint: bridge.cell_fingerprint,
            result_request_id: 0,
            episode: request.episode,
            assembled: request.assembled,
            start_s: 0.0,
            end_s: 0.0,
            duration_s: 0.0,
            final_pose: [0.0; 6],
            pending: bridge.pending,
            bridge_pid: bridge.pid,
            status: status.code(),
            outcome: NO_OUTCOME,
            command: request.command,
            skill: request.skill,
            previous: request.previous,
            has_result: 0,
            bridge_state: bridge.state.code(),
            found: 0,
            waiting_for_part: NO_SKILL,
            reserved: [0; 7],
            assembly_elapsed_s: 0.0,
            part_arrived_s: f64::NAN,
            detail: [0; DETAIL_LEN],
        };
        write_text(&mut reply.detail, detail);
        reply
    }

    /// An answer that carries no result, only why: `cell_mismatch`, `busy` or `malformed`.
    pub fn refusal(request: &BridgeRequest, status: TransportStatus, bridge: &BridgeInfo, detail: &str) -> BridgeReply {
        BridgeReply::without_result(request, status, bridge, detail)
    }

    /// A result: of the request itself (execute, home) or of an earlier one (collect).
    pub fn result(request: &BridgeRequest, record: &ExecutionRecord, bridge: &BridgeInfo, detail: &str) -> BridgeReply {
        BridgeReply {
            result_request_id: record.request_id,
            episode: record.episode,
            assembled: record.assembled.words(),
            start_s: record.start_s,
            end_s: record.end_s,
            duration_s: record.duration_s,
            final_pose: record.final_pose,
            outcome: record.outcome.code(),
            skill: record.skill.map_or(NO_SKILL, |s| s.0),
            previous: record.previous.map_or(NO_PREVIOUS, |p| p.0),
            has_result: 1,
            ..BridgeReply::without_result(request, TransportStatus::Ok, bridge, detail)
        }
    }

    /// The answer to an acknowledgement; `found` is false when the result was already gone (acknowledged twice).
    pub fn acknowledged(request: &BridgeRequest, found: bool, bridge: &BridgeInfo) -> BridgeReply {
        BridgeReply { found: u8::from(found), ..BridgeReply::without_result(request, TransportStatus::Ok, bridge, "") }
    }

    /// The answer to a collect when the outbox is empty.
    pub fn nothing_to_collect(request: &BridgeRequest, bridge: &BridgeInfo) -> BridgeReply {
        BridgeReply::without_result(request, TransportStatus::Ok, bridge, "")
    }

    /// The answer to a clear_fault: `bridge.state` says whether the fault is gone, `detail` why not.
    pub fn fault_handled(request: &BridgeRequest, bridge: &BridgeInfo, detail: &str) -> BridgeReply {
        BridgeReply::without_result(request, TransportStatus::Ok, bridge, detail)
    }

    /// Whether this reply answers `request` (a caller drops any other).
    pub fn answers(&self, request: &BridgeRequest) -> bool {
        self.request_id == request.request_id && self.command == request.command
    }

    /// The answer in typed form, if every field it uses validates for a cell of `parts` parts. The result is read
    /// only when the status is `ok` and `has_result` is 1.
    pub fn decode(&self, parts: usize) -> Result<BridgeAnswer, WireError> {
        let status = TransportStatus::from_code(self.status)
            .ok_or(WireError::UnknownCode { field: "status", code: self.status })?;
        let state = BridgeState::from_code(self.bridge_state)
            .ok_or(WireError::UnknownCode { field: "bridge_state", code: self.bridge_state })?;
        let has_result = flag(self.has_result, "has_result")?;
        let found = flag(self.found, "found")?;
        let detail = read_text(&self.detail, "detail")?;
        let result = if status == TransportStatus::Ok && has_result { Some(self.record(parts)?) } else { None };
        let waiting_for = optional_part(self.waiting_for_part, "waiting_for_part", parts)?
            .map(|part| finite(self.assembly_elapsed_s, "assembly_elapsed_s").map(|t| (part, t)))
            .transpose()?;
        let part_arrived_s = match (&result, self.part_arrived_s) {
            (Some(_), t) if !t.is_nan() => Some(non_negative(t, "part_arrived_s")?),
            _ => None,
        };
        Ok(BridgeAnswer { status, result, pending: self.pending, state, found, waiting_for, part_arrived_s, detail })
    }

    fn record(&self, parts: usize) -> Result<ExecutionRecord, WireError> {
        let outcome = ExecOutcome::from_code(self.outcome)
            .ok_or(WireError::UnknownCode { field: "outcome", code: self.outcome })?;
        let mut final_pose = self.final_pose;
        for v in &mut final_pose {
            *v = finite(*v, "final_pose")?;
        }
        Ok(ExecutionRecord {
            request_id: self.result_request_id,
            episode: self.episode,
            assembled: valid_state(self.assembled, parts)?,
            skill: optional_part(self.skill, "skill", parts)?,
            previous: optional_part(self.previous, "previous", parts)?,
            outcome,
            start_s: finite(self.start_s, "start_s")?,
            end_s: finite(self.end_s, "end_s")?,
            duration_s: finite(self.duration_s, "duration_s")?,
            final_pose,
        })
    }
}

/// A validated `BridgeReply`.
#[derive(Debug, Clone, PartialEq)]
pub struct BridgeAnswer {
    pub status: TransportStatus,
    /// The execution result the reply carries, if any.
    pub result: Option<ExecutionRecord>,
    /// Unacknowledged results left in the bridge's outbox.
    pub pending: u32,
    pub state: BridgeState,
    /// For acknowledge: the result was still there.
    pub found: bool,
    /// `busy` because the skill's part is not in its kit yet (nothing ran): the part, and the seconds since the
    /// assembly's first skill on the controller clock.
    pub waiting_for: Option<(PartId, f64)>,
    /// With a skill's result: when its part's presence input rose, seconds after the assembly's first skill on the
    /// controller clock (0: before it); None when the part signals nothing.
    pub part_arrived_s: Option<f64>,
    pub detail: String,
}

/// A completed run's measured time, published for observers. Learning takes times only from replies, whose
/// results are journalled and acknowledged; a sample here may be missed or seen twice.
#[derive(Debug, Clone, Copy, PartialEq, ZeroCopySend)]
// v2: states of 128 parts (`WireState`).
#[type_name("twinplan.TimingSample.v2")]
#[repr(C)]
pub struct TimingSample {
    pub cell_fingerprint: CellFingerprint,
    pub motion_fingerprint: MotionFingerprint,
    pub request_id: u64,
    pub episode: u64,
    pub assembled: WireState,
    pub duration_s: f64,
    pub start_s: f64,
    pub end_s: f64,
    /// `NO_SKILL` for a home move.
    pub skill: u8,
    pub previous: u8,
    pub reserved: [u8; 6],
}

impl TimingSample {
    /// The sample of `record`; `None` unless it completed, since only a completed run has a time to show.
    pub fn from_record(
        cell_fingerprint: CellFingerprint,
        motion_fingerprint: MotionFingerprint,
        record: &ExecutionRecord,
    ) -> Option<TimingSample> {
        record.outcome.is_completed().then(|| TimingSample {
            cell_fingerprint,
            motion_fingerprint,
            request_id: record.request_id,
            episode: record.episode,
            assembled: record.assembled.words(),
            duration_s: record.duration_s,
            start_s: record.start_s,
            end_s: record.end_s,
            skill: record.skill.map_or(NO_SKILL, |s| s.0),
            previous: record.previous.map_or(NO_PREVIOUS, |p| p.0),
            reserved: [0; 6],
        })
    }

    /// The sample in typed form, if it validates for a cell of `parts` parts.
    pub fn decode(&self, parts: usize) -> Result<SkillTiming, WireError> {
        Ok(SkillTiming {
            request_id: self.request_id,
            episode: self.episode,
            assembled: valid_state(self.assembled, parts)?,
            skill: optional_part(self.skill, "skill", parts)?,
            previous: optional_part(self.previous, "previous", parts)?,
            duration_s: finite(self.duration_s, "duration_s")?,
            start_s: finite(self.start_s, "start_s")?,
            end_s: finite(self.end_s, "end_s")?,
        })
    }
}

/// A validated `TimingSample`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SkillTiming {
    pub request_id: u64,
    pub episode: u64,
    pub assembled: AssemblyState,
    /// `None` for a home move.
    pub skill: Option<PartId>,
    pub previous: Option<PartId>,
    pub duration_s: f64,
    pub start_s: f64,
    pub end_s: f64,
}

/// The bridge's view of itself, published with history 1 so a late subscriber sees the latest.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ZeroCopySend)]
#[type_name("twinplan.BridgeStatus.v1")]
#[repr(C)]
pub struct BridgeStatus {
    pub cell_fingerprint: CellFingerprint,
    /// Increases with every status the bridge publishes.
    pub sequence: u64,
    /// Skills run since the bridge started.
    pub executed: u64,
    /// Wall-clock start, nanoseconds since the Unix epoch (for operators; nothing is ordered by it).
    pub started_unix_ns: u64,
    pub pid: u32,
    /// Unacknowledged results in the outbox.
    pub pending: u32,
    /// `BridgeState` code.
    pub state: u8,
    /// `ExecOutcome` code of the fault holding the bridge, `NO_OUTCOME` when none does.
    pub fault: u8,
    pub reserved: [u8; 6],
}

/// A validated `BridgeStatus`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BridgeReport {
    pub cell_fingerprint: CellFingerprint,
    pub sequence: u64,
    pub executed: u64,
    pub started_unix_ns: u64,
    pub pid: u32,
    pub pending: u32,
    pub state: BridgeState,
    pub fault: Option<ExecOutcome>,
}

impl BridgeStatus {
    pub fn new(report: &BridgeReport) -> BridgeStatus {
        BridgeStatus {
            cell_fingerprint: report.cell_fingerprint,
            sequence: report.sequence,
            executed: report.executed,
            started_unix_ns: report.started_unix_ns,
            pid: report.pid,
            pending: report.pending,
            state: report.state.code(),
            fault: report.fault.map_or(NO_OUTCOME, ExecOutcome::code),
            reserved: [0; 6],
        }
    }

    /// The status in typed form, if its codes are known.
    pub fn decode(&self) -> Result<BridgeReport, WireError> {
        let state =
            BridgeState::from_code(self.state).ok_or(WireError::UnknownCode { field: "state", code: self.state })?;
        let fault = if self.fault == NO_OUTCOME {
            None
        } else {
            Some(
                ExecOutcome::from_code(self.fault)
                    .ok_or(WireError::UnknownCode { field: "fault", code: self.fault })?,
            )
        };
        Ok(BridgeReport {
            cell_fingerprint: self.cell_fingerprint,
            sequence: self.sequence,
            executed: self.executed,
            started_unix_ns: self.started_unix_ns,
            pid: self.pid,
            pending: self.pending,
            state,
            fault,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const CELL: CellFingerprint = CellFingerprint(42);
    const MOTION: MotionFingerprint = MotionFingerprint(43);

    const PARTS: usize = 9;

    fn bridge() -> BridgeInfo {
        BridgeInfo { cell_fingerprint: CELL, pid: 1234, state: BridgeState::Idle, pending: 2 }
    }

    fn execute() -> BridgeRequest {
        let query =
            BridgeQuery::Execute { skill: PartId(3), previous: Some(PartId(1)), assembled: AssemblyState(0b0000_0011) };
        BridgeRequest::new(17, CELL, MOTION, 5, query)
    }

    fn record(request_id: u64, skill: Option<PartId>, outcome: ExecOutcome) -> ExecutionRecord {
        ExecutionRecord {
            request_id,
            episode: 5,
            assembled: AssemblyState(0b11),
            skill,
            previous: Some(PartId(1)),
            outcome,
            start_s: 1200.25,
            end_s: 1204.75,
            duration_s: 4.5,
            final_pose: [0.4, -0.1, 0.3, 0.0, 3.1, 0.0],
        }
    }

    #[test]
    fn codes_round_trip_and_unknown_codes_are_refused() {
        for c in BridgeCommand::ALL {
            assert_eq!(BridgeCommand::from_code(c.code()), Some(c));
        }
        for s in BridgeState::ALL {
            assert_eq!(BridgeState::from_code(s.code()), Some(s));
        }
        assert_eq!(BridgeCommand::from_code(5), None);
        assert_eq!(BridgeState::from_code(5), None);
    }

    #[test]
    fn every_command_round_trips_through_the_wire() {
        let queries = [
            BridgeQuery::Execute { skill: PartId(3), previous: Some(PartId(1)), assembled: AssemblyState(0b11) },
            BridgeQuery::Execute { skill: PartId(0), previous: None, assembled: AssemblyState::EMPTY },
            BridgeQuery::Execute { skill: PartId(8), previous: Some(PartId(7)), assembled: AssemblyState::full(8) },
            BridgeQuery::Home,
            BridgeQuery::Acknowledge { request_id: 16 },
            BridgeQuery::Collect,
            BridgeQuery::ClearFault,
        ];
        for query in queries {
            let request = BridgeRequest::new(17, CELL, MOTION, 5, query);
            assert_eq!(request.command, query.command().code());
            assert_eq!(request.decode(PARTS), Ok(query), "{query:?}");
            assert_eq!((request.request_id, request.cell_fingerprint, request.motion_fingerprint), (17, CELL, MOTION));
            assert_eq!(request.episode, 5);
            assert_eq!(request.reserved, [0; 5]);
        }
    }

    #[test]
    fn requests_refuse_unknown_commands_and_ids_beyond_the_cell() {
        let r = execute();
        assert!(matches!(
            BridgeRequest { command: 5, ..r }.decode(PARTS),
            Err(WireError::UnknownCode { field: "command", code: 5 })
        ));
        assert!(matches!(
            BridgeRequest { skill: 9, ..r }.decode(PARTS),
            Err(WireError::OutOfRange { field: "skill", value: 9, parts: PARTS })
        ));
        assert!(matches!(
            BridgeRequest { skill: NO_SKILL, ..r }.decode(PARTS),
            Err(WireError::OutOfRange { field: "skill", .. })
        ));
        assert!(matches!(
            BridgeRequest { previous: 9, ..r }.decode(PARTS),
            Err(WireError::OutOfRange { field: "previous", .. })
        ));
        assert!(matches!(
            BridgeRequest { assembled: [1 << 9, 0], ..r }.decode(PARTS),
            Err(WireError::StateBeyondParts { bits: 0x200, parts: PARTS })
        ));
        // Fields a command does not use are not read.
        let collect = BridgeRequest::new(18, CELL, MOTION, 5, BridgeQuery::Collect);
        assert_eq!(
            BridgeRequest { skill: 200, assembled: [u64::MAX; 2], ..collect }.decode(PARTS),
            Ok(BridgeQuery::Collect)
        );
    }

    #[test]
    fn every_answer_round_trips_through_the_wire() {
        let request = execute();
        let done = record(17, Some(PartId(3)), ExecOutcome::Completed);
        let reply = BridgeReply::result(&request, &done, &bridge(), "");
        assert!(reply.answers(&request));
        assert_eq!(
            reply.decode(PARTS),
            Ok(BridgeAnswer {
                status: TransportStatus::Ok,
                result: Some(done.clone()),
                pending: 2,
                state: BridgeState::Idle,
                found: false,
                waiting_for: None,
                part_arrived_s: None,
                detail: String::new(),
            })
        );
        let measured = reply.with_part_arrived(Some(31.25)).decode(PARTS).map(|a| a.part_arrived_s);
        assert_eq!(measured, Ok(Some(31.25)));
        assert!(reply.with_part_arrived(Some(-2.0)).decode(PARTS).is_err(), "an arrival before the start is 0");
        let busy = BridgeReply::refusal(&request, TransportStatus::Busy, &bridge(), "").with_part_arrived(Some(-2.0));
        assert_eq!(busy.decode(PARTS).map(|a| a.part_arrived_s), Ok(None), "read only with a result");
        let late = request.with_part_arrival(12.5);
        assert_eq!(late.part_arrival(), Ok(Some(12.5)));
        assert_eq!(request.part_arrival(), Ok(None), "NaN: as the bridge's cell says");
        assert!(late.with_part_arrival(-1.0).decode(PARTS).is_err());
        let waiting = BridgeReply::waiting_for_part(&late, PartId(2), 3.0, &bridge(), "20 s to go").decode(PARTS);
        assert_eq!(waiting.map(|a| (a.status, a.waiting_for)), Ok((TransportStatus::Busy, Some((PartId(2), 3.0)))));
        assert_eq!((reply.request_id, reply.result_request_id, reply.bridge_pid), (17, 17, 1234));

        let home = BridgeRequest::new(18, CELL, MOTION, 6, BridgeQuery::Home);
        let homed = ExecutionRecord {
            previous: None,
            assembled: AssemblyState::EMPTY,
            ..record(18, None, ExecOutcome::Completed)
        };
        let reply = BridgeReply::result(&home, &homed, &bridge(), "");
        assert_eq!(reply.skill, NO_SKILL);
        assert_eq!(reply.decode(PARTS).map(|a| a.result), Ok(Some(homed)));

        let faulted = BridgeInfo { state: BridgeState::Faulted, ..bridge() };
        let stopped = record(17, Some(PartId(3)), ExecOutcome::ProtectiveStop);
        let why = "protective stop at waypoint 4: joint 3 force limit";
        let answer = BridgeReply::result(&request, &stopped, &faulted, why).decode(PARTS);
        assert_eq!(answer.as_ref().map(|a| (a.result.clone(), a.state)), Ok((Some(stopped), BridgeState::Faulted)));
        assert_eq!(answer.map(|a| a.detail), Ok(why.to_string()));

        // A collect carries an earlier request's result under that request's id.
        let collect = BridgeRequest::new(19, CELL, MOTION, 6, BridgeQuery::Collect);
        let reply = BridgeReply::result(&collect, &done, &bridge(), "");
        assert!(reply.answers(&collect));
        assert_eq!((reply.request_id, reply.result_request_id), (19, 17));
        assert_eq!(reply.decode(PARTS).map(|a| a.result), Ok(Some(done)));
        let empty = BridgeReply::nothing_to_collect(&collect, &BridgeInfo { pending: 0, ..bridge() }).decode(PARTS);
        assert_eq!(empty.map(|a| (a.status, a.result, a.pending)), Ok((TransportStatus::Ok, None, 0)));

        let ack = BridgeRequest::new(20, CELL, MOTION, 6, BridgeQuery::Acknowledge { request_id: 17 });
        for found in [true, false] {
            let reply = BridgeReply::acknowledged(&ack, found, &bridge());
            assert_eq!(reply.result_request_id, 0);
            assert_eq!(reply.decode(PARTS).map(|a| (a.result, a.found)), Ok((None, found)));
        }

        let clear = BridgeRequest::new(21, CELL, MOTION, 6, BridgeQuery::ClearFault);
        let reply = BridgeReply::fault_handled(&clear, &faulted, "emergency stop still pressed");
        let answer = reply.decode(PARTS);
        assert_eq!(
            answer.map(|a| (a.state, a.detail)),
            Ok((BridgeState::Faulted, "emergency stop still pressed".into()))
        );

        for status in [TransportStatus::CellMismatch, TransportStatus::Busy, TransportStatus::Malformed] {
            let refused = BridgeReply::refusal(&request, status, &bridge(), "refused").decode(PARTS);
            assert_eq!(refused.map(|a| (a.status, a.result)), Ok((status, None)));
        }
        // A refusal of a request that did not validate echoes it as received, and still decodes.
        let garbage = BridgeRequest { command: 77, skill: 200, ..request };
        let reply = BridgeReply::refusal(&garbage, TransportStatus::Malformed, &bridge(), "unknown command 77");
        assert!(reply.answers(&garbage) && !reply.answers(&request));
        assert_eq!(reply.decode(PARTS).map(|a| a.status), Ok(TransportStatus::Malformed));
    }

    #[test]
    fn detail_is_cut_to_its_field() {
        let long = "é".repeat(DETAIL_LEN);
        let reply = BridgeReply::refusal(&execute(), TransportStatus::Busy, &bridge(), &long);
        assert_eq!(reply.decode(PARTS).map(|a| a.detail.len()), Ok(DETAIL_LEN));
    }

    #[test]
    fn bad_replies_are_refused() {
        let good = BridgeReply::result(&execute(), &record(17, Some(PartId(3)), ExecOutcome::Completed), &bridge(), "");
        let refused = |reply: BridgeReply| reply.decode(PARTS).err();
        assert!(matches!(
            refused(BridgeReply { outcome: 8, ..good }),
            Some(WireError::UnknownCode { field: "outcome", code: 8 })
        ));
        assert!(matches!(
            refused(BridgeReply { status: 4, ..good }),
            Some(WireError::UnknownCode { field: "status", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { bridge_state: 5, ..good }),
            Some(WireError::UnknownCode { field: "bridge_state", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { has_result: 2, ..good }),
            Some(WireError::UnknownCode { field: "has_result", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { found: 2, ..good }),
            Some(WireError::UnknownCode { field: "found", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { skill: 9, ..good }),
            Some(WireError::OutOfRange { field: "skill", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { previous: 9, ..good }),
            Some(WireError::OutOfRange { field: "previous", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { assembled: [0, 1 << 12], ..good }),
            Some(WireError::StateBeyondParts { .. })
        ));
        assert!(matches!(
            refused(BridgeReply { duration_s: f64::NAN, ..good }),
            Some(WireError::NotFinite { field: "duration_s", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { start_s: f64::INFINITY, ..good }),
            Some(WireError::NotFinite { field: "start_s", .. })
        ));
        assert!(matches!(
            refused(BridgeReply { end_s: f64::NEG_INFINITY, ..good }),
            Some(WireError::NotFinite { field: "end_s", .. })
        ));
        let mut pose = good;
        pose.final_pose[4] = f64::NAN;
        assert!(matches!(refused(pose), Some(WireError::NotFinite { field: "final_pose", .. })));
        let mut text = good;
        text.detail[0] = 0xff;
        assert!(matches!(refused(text), Some(WireError::NotText { field: "detail" })));
        // Without a result, result fields are not read.
        let refusal = BridgeReply::refusal(&execute(), TransportStatus::Busy, &bridge(), "");
        assert!(BridgeReply { outcome: 99, duration_s: f64::NAN, ..refusal }.decode(PARTS).is_ok());
    }

    #[test]
    fn timing_samples_round_trip_and_validate() {
        let done = record(17, Some(PartId(3)), ExecOutcome::Completed);
        let sample = TimingSample::from_record(CELL, MOTION, &done);
        let timing = sample.map(|s| s.decode(PARTS));
        assert_eq!(
            timing,
            Some(Ok(SkillTiming {
                request_id: 17,
                episode: 5,
                assembled: AssemblyState(0b11),
                skill: Some(PartId(3)),
                previous: Some(PartId(1)),
                duration_s: 4.5,
                start_s: 1200.25,
                end_s: 1204.75,
            }))
        );
        assert_eq!(TimingSample::from_record(CELL, MOTION, &record(17, Some(PartId(3)), ExecOutcome::Timeout)), None);
        let Some(s) = sample else { panic!("a completed run has a sample") };
        assert!(matches!(TimingSample { duration_s: f64::NAN, ..s }.decode(PARTS), Err(WireError::NotFinite { .. })));
        assert!(matches!(
            TimingSample { skill: 9, ..s }.decode(PARTS),
            Err(WireError::OutOfRange { field: "skill", .. })
        ));
        assert!(matches!(
            TimingSample { assembled: [1 << 9, 0], ..s }.decode(PARTS),
            Err(WireError::StateBeyondParts { .. })
        ));
    }

    #[test]
    fn status_round_trips_and_validates() {
        let report = BridgeReport {
            cell_fingerprint: CELL,
            sequence: 9,
            executed: 31,
            started_unix_ns: 1_700_000_000_000_000_000,
            pid: 1234,
            pending: 1,
            state: BridgeState::Faulted,
            fault: Some(ExecOutcome::EmergencyStop),
        };
        let status = BridgeStatus::new(&report);
        assert_eq!(status.decode(), Ok(report));
        let idle = BridgeReport { state: BridgeState::Idle, fault: None, ..report };
        assert_eq!(BridgeStatus::new(&idle).fault, NO_OUTCOME);
        assert_eq!(BridgeStatus::new(&idle).decode(), Ok(idle));
        assert!(matches!(
            BridgeStatus { state: 5, ..status }.decode(),
            Err(WireError::UnknownCode { field: "state", .. })
        ));
        assert!(matches!(
            BridgeStatus { fault: 8, ..status }.decode(),
            Err(WireError::UnknownCode { field: "fault", .. })
        ));
    }

    #[test]
    fn records_survive_serde() {
        let done = record(17, None, ExecOutcome::Interrupted);
        let bytes = postcard::to_stdvec(&done).unwrap();
        assert_eq!(postcard::from_bytes::<ExecutionRecord>(&bytes).unwrap(), done);
    }
}
