//! The messages that cross iceoryx2 services, and the names of those services.
//!
//! Only the processes that talk to each other use this crate: the daemons, the operator's commands and the report
//! (which reads journalled queries); the cell model they describe is `ipc-types`'.
//!
//! Every message is a fixed-size `#[repr(C)]` value of plain integers, floats and byte arrays, with explicit
//! reserved bytes where alignment would otherwise leave padding, and an explicit `#[type_name]`: so a process
//! written in C, C++ or Python can serve or call the same service from `docs/wire.md` alone, which lists every
//! size and offset (a test checks the types against that file). Codes travel as raw integers and are validated on
//! receipt: no Rust enum is ever read from shared memory.
//!
//! Every request carries a request id and the fingerprint of the cell it is about; an answer for another cell is a
//! transport status (`cell_mismatch`), never a result.

use ipc_types::coded_enum;

mod bridge;
mod eval;
mod fingerprints;
mod names;
mod operator;
mod status;
mod supply;
mod text;

pub use bridge::{
    BridgeAnswer, BridgeCommand, BridgeInfo, BridgeQuery, BridgeReply, BridgeReport, BridgeRequest, BridgeState,
    BridgeStatus, DETAIL_LEN, NO_OUTCOME, NO_SKILL, SkillTiming, TimingSample,
};
pub use eval::{EVERY_PART, EvalKind, EvalQuery, EvalRequest, EvalResult, NO_PREVIOUS, WireEvidence, WireState};
pub use fingerprints::{CellFingerprint, MotionFingerprint};
pub use names::{EVENT_BRIDGE_ANSWER, EVENT_REQUEST, ServiceNames};
pub use operator::{
    FLAGS_PER_REPLY, FlagEntry, FlagNote, FlagScope, OPERATOR_DETAIL_LEN, OperatorAnswer, OperatorCommand,
    OperatorQuery, OperatorReply, OperatorRequest, PlanBound, REASON_LEN,
};
pub use status::{MAX_PLAN, PLAN_CHANGE_WHY_LEN, PlannerPhase, PlannerStatus, SimAnnouncement, Waiting};
pub use text::{read_text, write_text};

coded_enum! {
    /// Transport statuses: whether an answer carries a result at all. Never cached, never journalled as outcomes.
    #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
    pub enum TransportStatus: u8 {
        Ok = 0 as "ok",
        /// The server loaded another cell (its fingerprint is in the answer).
        CellMismatch = 1 as "cell_mismatch",
        /// The server cannot take the request now; ask again or elsewhere.
        Busy = 2 as "busy",
        /// The request did not validate (unknown code, id out of range, state bits beyond the part count).
        Malformed = 3 as "malformed",
    }
}

/// Why a message read from shared memory was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WireError {
    #[error("field {field}: unknown code {code}")]
    UnknownCode { field: &'static str, code: u8 },
    #[error("field {field}: {value} is out of range (the cell has {parts} parts)")]
    OutOfRange { field: &'static str, value: u64, parts: usize },
    #[error("field state: bits {bits:#x} name parts beyond the cell's {parts}")]
    StateBeyondParts { bits: u128, parts: usize },
    #[error("field interaction_set: bits {bits:#x} name parts beyond the cell's {parts} (only all ones may)")]
    SetBeyondParts { bits: u128, parts: usize },
    #[error("field interaction_set: {bits:#x} lacks the skill's own part {skill}")]
    SetWithoutSkill { bits: u128, skill: u8 },
    #[error("field {field}: not UTF-8 text")]
    NotText { field: &'static str },
    #[error("field {field}: {value} is not a finite number")]
    NotFinite { field: &'static str, value: f64 },
    #[error("field {field}: {value} is negative (seconds from now, 0 or more)")]
    Negative { field: &'static str, value: f64 },
}
