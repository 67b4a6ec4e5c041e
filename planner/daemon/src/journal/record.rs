//! What the journal holds: its header (which cell), and one record per evaluation result, timing sample, operator
//! flag and episode boundary, in postcard; a record's meaning never changes without a new journal version.

use ipc_types::{AssemblyState, Evidence, ExecOutcome, Outcome, PartId};
use ipc_wire::{EvalQuery, PlannerPhase};
use planner::caches::Evaluated;
use planner::flags::FlagChange;
use planner::supply::SupplyChange;
use serde::{Deserialize, Serialize};

use super::{JOURNAL_VERSION, MAGIC, evidence_v1};

/// The first record: which cell this journal belongs to.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Header {
    pub magic: [u8; 8],
    pub version: u32,
    pub cell_fingerprint: [u8; 32],
    pub motion_fingerprint: [u8; 32],
    pub parts: Vec<String>,
}

impl Header {
    pub fn of(cell: &ipc_types::Cell) -> Header {
        Header {
            magic: MAGIC,
            version: JOURNAL_VERSION,
            cell_fingerprint: cell.fingerprint.0,
            motion_fingerprint: cell.motion_fingerprint.0,
            parts: cell.parts.iter().map(|p| p.name.clone()).collect(),
        }
    }
}

/// The id of the bridge request an execution record is about (the wire's `request_id`): the journal holds at most
/// one execution record per id. Encoded as the `u64` it wraps, as ids and states are throughout the journal
/// (`PartId` as its `u8`, `AssemblyState` as its `u64`): postcard writes a newtype as its field, so the typed records
/// read and write the bytes of the journals written before them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
pub struct RequestId(pub u64);

impl std::fmt::Display for RequestId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.0.fmt(f)
    }
}

/// One thing learned.
// Records are written one at a time and read once at start-up: their size in memory does not matter.
#[allow(clippy::large_enum_variant)]
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Record {
    /// The twin's answer to one query, whichever simulator gave it.
    Evaluation {
        query: EvalQuery,
        outcome: Outcome,
        #[serde(with = "evidence_v1")]
        evidence: Evidence,
        sim_time_s: f64,
    },
    /// A measured execution time on the robot, keyed by the motion fingerprint.
    Timing { request_id: RequestId, state: AssemblyState, last: Option<PartId>, skill: PartId, seconds: f64 },
    /// An operator set (or cleared) a failed-skill flag.
    Flag { state: AssemblyState, skill: PartId, set: bool, reason: String },
    /// An episode ended (phase 1: twin episodes; phase 2: physical episodes).
    EpisodeEnd { phase: PlannerPhase, episode: u64 },
    /// A skill sent to the robot did not complete: why, so that a restart replays the same episode.
    ExecutionEnded {
        request_id: RequestId,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
        outcome: ExecOutcome,
        detail: String,
    },
    // New variants go last: postcard numbers variants by position, so the records above keep decoding.
    /// The twin's answer to one query and the parts it depends on: it holds for every state that agrees with the
    /// query's on `interaction_set` (`AssemblyState::EVERY_PART`: the query's state only). What every evaluation is
    /// written as now; an [`Record::Evaluation`] of an older planner holds for its exact state.
    KeyedEvaluation {
        query: EvalQuery,
        interaction_set: AssemblyState,
        outcome: Outcome,
        #[serde(with = "evidence_v1")]
        evidence: Evidence,
        sim_time_s: f64,
    },
    /// An operator set (or cleared) a failed-skill flag: with `exact_state`, for `state` alone; else for every state
    /// with its key (the interaction set is the twin's answer's, read when the flag is applied, so a replay reads
    /// the same one). What every flag is written as now; a [`Record::Flag`] of an older planner covered its state
    /// alone.
    ScopedFlag { state: AssemblyState, skill: PartId, set: bool, exact_state: bool, reason: String },
    /// The block of request ids one life of the planner sends: `first` up to `first + REQUEST_BLOCK`. Journalled
    /// before the first request of that life, and each life's block starts above every block and every execution
    /// the journal holds, so no two lives ever send one id, however fast they follow each other.
    RequestBlock { first: RequestId },
    /// A skill that completed on the robot but whose measured time is not learned: `reason` says which check it
    /// failed (see [`crate::samples`]). The request's execution record (held once, as any): the agent learns that
    /// the episode was interrupted, and nothing about the skill's time.
    RejectedSample {
        request_id: RequestId,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
        seconds: f64,
        reason: String,
    },
    /// A result found in the bridge's outbox that this journal cannot take as one of its own requests' (its id is
    /// outside every block the journal reserved, or journalled for another execution): kept as found, never
    /// learned, never the request's execution record.
    UnclaimedResult {
        request_id: RequestId,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
        outcome: ExecOutcome,
        seconds: f64,
        reason: String,
    },
    /// A [`Record::KeyedEvaluation`] whose evidence can carry the clearance under the cell's margin (`tight`):
    /// what every evaluation is written as now. The older forms hold the evidence without it.
    KeyedEvaluationWithClearance {
        query: EvalQuery,
        interaction_set: AssemblyState,
        outcome: Outcome,
        evidence: Evidence,
        sim_time_s: f64,
    },
    /// An operator said part `part` is late, expected `eta_s` seconds from when the learning takes it (0: it
    /// arrived), for the assembly in progress (or the next, between two). Journalled when the planner takes it: at
    /// a choice, like a flag, or (`while_held`) while the bridge held the next skill for its part: the word reaches
    /// the learning as that skill's execution returns (a replay puts it there).
    SupplyChange { part: PartId, eta_s: f64, while_held: bool },
    /// When part `part` was measured in its kit for request `request_id`'s skill: its `present_input` rose
    /// `arrival_s` seconds after the assembly's first skill on the controller clock (0: before). Journalled with
    /// the skill's result, before it is acknowledged; kept whatever the cell's change (supply is in neither
    /// fingerprint).
    PartArrival { request_id: RequestId, part: PartId, arrival_s: f64 },
}

/// How many request ids one block holds: one life of a planner sends fewer (two per skill and one per collect);
/// a life that used them all reserves the next block.
pub const REQUEST_BLOCK: u64 = 1 << 32;
/// Where the first block starts: above every id a planner that numbered requests from its start second ever sent
/// (the second shifted by 20 bits stays below it until the year 2.2 billion).
pub const FIRST_BLOCK: u64 = 1 << 56;

/// An interaction set as journalled: before states were 128 bits wide, "every part" (the query's state alone) was
/// written as 64 ones, which reads back as the first 64 parts; it means every part still. (A set of exactly the
/// first 64 parts of a larger cell reads so too: its answer then holds for its state alone, which asks the twin
/// again where the set would have shared the answer, and is never wrong.)
fn widened(set: AssemblyState) -> AssemblyState {
    if set.0 == u128::from(u64::MAX) { AssemblyState::EVERY_PART } else { set }
}

/// An evaluation record of either form, read one way.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JournalledEvaluation<'r> {
    pub query: EvalQuery,
    pub interaction_set: AssemblyState,
    pub outcome: Outcome,
    pub evidence: &'r Evidence,
    pub sim_time_s: f64,
}

impl Record {
    /// The operator's flag change, if this is one, and its reason (an older `Flag` keeps its meaning: its state
    /// alone).
    pub fn flag_change(&self) -> Option<(FlagChange, &str)> {
        match self {
            Record::Flag { state, skill, set, reason } => {
                Some((FlagChange { state: *state, skill: *skill, set: *set, exact_state: true }, reason))
            }
            Record::ScopedFlag { state, skill, set, exact_state, reason } => {
                Some((FlagChange { state: *state, skill: *skill, set: *set, exact_state: *exact_state }, reason))
            }
            _ => None,
        }
    }
}

impl Record {
    /// The operator's supply change, if this is one, and whether it was taken while the bridge held a skill.
    pub fn supply_change(&self) -> Option<(SupplyChange, bool)> {
        match self {
            Record::SupplyChange { part, eta_s, while_held } => {
                Some((SupplyChange { part: *part, eta_s: *eta_s }, *while_held))
            }
            _ => None,
        }
    }
}

impl Record {
    /// A measured arrival, if this is one: the part and its seconds after the assembly's start.
    pub fn part_arrival(&self) -> Option<(PartId, f64)> {
        match self {
            Record::PartArrival { part, arrival_s, .. } => Some((*part, *arrival_s)),
            _ => None,
        }
    }
}

impl JournalledEvaluation<'_> {
    /// The answer as the planner keeps it.
    pub fn evaluated(&self) -> Evaluated {
        Evaluated::failure(self.outcome, self.evidence.clone()).within(self.interaction_set)
    }
}

impl Record {
    /// Whether the record is about the twin's physics (dropped when the cell's outcome fingerprint changes).
    pub fn is_twin_result(&self) -> bool {
        self.evaluation().is_some()
    }

    /// The twin's answer, if this is one (an old `Evaluation` as an answer for its exact state).
    pub fn evaluation(&self) -> Option<JournalledEvaluation<'_>> {
        match self {
            Record::Evaluation { query, outcome, evidence, sim_time_s } => Some(JournalledEvaluation {
                query: *query,
                interaction_set: AssemblyState::EVERY_PART,
                outcome: *outcome,
                evidence,
                sim_time_s: *sim_time_s,
            }),
            Record::KeyedEvaluation { query, interaction_set, outcome, evidence, sim_time_s }
            | Record::KeyedEvaluationWithClearance { query, interaction_set, outcome, evidence, sim_time_s } => {
                Some(JournalledEvaluation {
                    query: *query,
                    interaction_set: widened(*interaction_set),
                    outcome: *outcome,
                    evidence,
                    sim_time_s: *sim_time_s,
                })
            }
            _ => None,
        }
    }

    /// The request id of a record of what the robot did with one request (a timing sample, or an execution that
    /// did not complete): the id the journal holds at most once.
    pub fn execution_request(&self) -> Option<RequestId> {
        match self {
            Record::Timing { request_id, .. }
            | Record::ExecutionEnded { request_id, .. }
            | Record::RejectedSample { request_id, .. } => Some(*request_id),
            _ => None,
        }
    }

    /// What an execution record (see [`Record::execution_request`]) says was run.
    pub fn executed(&self) -> Option<Executed> {
        match self {
            Record::Timing { state, last, skill, .. }
            | Record::ExecutionEnded { state, last, skill, .. }
            | Record::RejectedSample { state, last, skill, .. } => Some((*state, *last, *skill)),
            _ => None,
        }
    }
}

/// What an execution record says was run: the state, the skill before, the skill.
pub type Executed = (AssemblyState, Option<PartId>, PartId);
