//! The planner's journal: everything learned, appended as checksummed records and on disk before it is used.
//!
//! A file `journal.tpj` in the data folder: a header record naming the cell (both fingerprints and the part
//! names), then one record per evaluation result, timing sample, operator flag and episode boundary. A record is
//! `[length: u32 LE][crc32 of the body: u32 LE][body: postcard]`. Each append is followed by `fsync` (data), so a
//! result is durable before the planner acts on it or acknowledges it.
//!
//! Opening checks everything: a torn last record (a crash mid-append) is cut off with a warning; a bad record
//! anywhere else, another format version, or another cell stops with an error that says where. A cell with the
//! same parts but a changed outcome fingerprint keeps its timing samples and flags (measured on the real robot,
//! keyed by the motion fingerprint) and drops the twin's results, which are re-learned; a changed motion
//! fingerprint drops the measured times instead.
//!
//! A request's result is learned once: the journal refuses a second execution record (a timing sample, or an
//! execution that did not complete) for a request id it already holds, at append time, whichever path of the
//! planner offers it ([`Appended::AlreadyHeld`]). [`inspect`] is the journal as operators and tests see it.

mod evidence_v1;
mod inspect;

pub use inspect::{FlagInForce, Inspection, Integrity, Rejection, SampleGroup, inspect};

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use ipc_types::wire::{EvalQuery, PlannerPhase};
use ipc_types::{AssemblyState, Evidence, ExecOutcome, Outcome, PartId};
use planner::caches::Evaluated;
use planner::flags::FlagChange;
use serde::{Deserialize, Serialize};

/// Bumped when a record's meaning changes.
pub const JOURNAL_VERSION: u32 = 1;
const MAGIC: [u8; 8] = *b"TWPLJRNL";
/// No record is larger than this; a length beyond it is corruption, not a reason to allocate.
const MAX_RECORD: u32 = 1 << 20;
pub const FILE_NAME: &str = "journal.tpj";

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
}

/// How many request ids one block holds: one life of a planner sends fewer (two per skill and one per collect);
/// a life that used them all reserves the next block.
pub const REQUEST_BLOCK: u64 = 1 << 32;
/// Where the first block starts: above every id a planner that numbered requests from its start second ever sent
/// (the second shifted by 20 bits stays below it until the year 2.2 billion).
pub const FIRST_BLOCK: u64 = 1 << 56;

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
                    interaction_set: *interaction_set,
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

/// What [`Journal::append`] did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Appended {
    /// The record is on disk.
    Written,
    /// An execution record for a request id the journal already holds: nothing was written, and the result must
    /// not be learned again.
    AlreadyHeld,
}

/// The one journal of a planner process, shared by the twin's and the robot's adapters (each appends what it
/// learned before the agent sees it).
pub type SharedJournal = std::rc::Rc<std::cell::RefCell<Journal>>;

#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    #[error("journal {path}: {source}")]
    Io { path: PathBuf, source: io::Error },
    #[error(
        "journal {path}: record {index} at byte {offset} is corrupt ({why}); the records after it are intact, so this is not a torn write: stopping rather than guessing"
    )]
    Corrupt { path: PathBuf, index: u64, offset: u64, why: String },
    #[error("journal {path}: not a twinplan journal (bad header: {why})")]
    NotAJournal { path: PathBuf, why: String },
    #[error("journal {path}: format version {found}, this twinplan reads version {JOURNAL_VERSION}")]
    Version { path: PathBuf, found: u32 },
    #[error("journal {path} belongs to another cell (parts {found:?}, this cell has {expected:?})")]
    OtherCell { path: PathBuf, found: Vec<String>, expected: Vec<String> },
}

/// What opening found.
#[derive(Debug)]
pub struct Opened {
    pub journal: Journal,
    /// Every record after the header, in order.
    pub records: Vec<Record>,
    /// A torn last record was cut off (its bytes at this offset).
    pub torn_at: Option<u64>,
    /// The cell changed (same parts): what no longer applied was dropped and the journal rewritten.
    pub changed_cell: Option<Dropped>,
    /// The file held less than a whole header (a crash while an older planner created it, before anything was
    /// journalled): it was created again.
    pub header_torn: bool,
}

/// What a changed cell made obsolete.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Dropped {
    /// Evaluations, when the physics changed (outcome fingerprint).
    pub twin_results: usize,
    /// Measured times, when the motions changed (motion fingerprint).
    pub timings: usize,
}

/// An open journal, appending.
#[derive(Debug)]
pub struct Journal {
    file: File,
    path: PathBuf,
    records: u64,
    /// The request ids of every execution record in the file (8 bytes and the set's overhead per measured skill:
    /// each is a real assembly step, so this grows by megabytes only over years of a cell's work).
    executions: BTreeMap<RequestId, Executed>,
    /// The first id of every request block, in journal order (ascending).
    blocks: Vec<RequestId>,
}

/// What an execution record says was run: the state, the skill before, the skill.
pub type Executed = (AssemblyState, Option<PartId>, PartId);

fn execution_ids(records: &[Record]) -> BTreeMap<RequestId, Executed> {
    let mut ids = BTreeMap::new();
    for record in records {
        if let (Some(id), Some(executed)) = (record.execution_request(), record.executed()) {
            ids.entry(id).or_insert(executed);
        }
    }
    ids
}

fn request_blocks(records: &[Record]) -> Vec<RequestId> {
    records
        .iter()
        .filter_map(|r| match r {
            Record::RequestBlock { first } => Some(*first),
            _ => None,
        })
        .collect()
}

/// Whether `bytes` can only be a journal whose creation a crash cut short: less than a whole header frame, or
/// nothing but zeros (what a file system may leave of an unsynced write). Nothing was ever journalled in it: the
/// header is made durable before the first record is appended.
fn never_written(bytes: &[u8]) -> bool {
    bytes.iter().all(|b| *b == 0) || matches!(next_frame(bytes, 0), Frame::Torn)
}

impl Journal {
    /// Opens (or creates) the journal in `dir` for `cell`.
    pub fn open(dir: &Path, cell: &ipc_types::Cell) -> Result<Opened, JournalError> {
        let path = dir.join(FILE_NAME);
        let io = |source| JournalError::Io { path: path.clone(), source };
        std::fs::create_dir_all(dir).map_err(io)?;
        let header = Header::of(cell);
        if !path.exists() {
            // Created aside and renamed into place: a crash at any byte of it leaves no journal, or a whole one.
            let journal = Journal::rewrite(&path, &header, &[])?;
            return Ok(Opened { journal, records: Vec::new(), torn_at: None, changed_cell: None, header_torn: false });
        }
        let bytes = read_bytes(&path)?;
        if never_written(&bytes) {
            let journal = Journal::rewrite(&path, &header, &[])?;
            return Ok(Opened { journal, records: Vec::new(), torn_at: None, changed_cell: None, header_torn: true });
        }
        let scan = scan(&path, &bytes)?.strict()?;
        let found: Header = scan.header;
        if found.magic != MAGIC {
            return Err(JournalError::NotAJournal { path, why: "wrong magic".into() });
        }
        if found.version != JOURNAL_VERSION {
            return Err(JournalError::Version { path, found: found.version });
        }
        if found.parts != header.parts {
            return Err(JournalError::OtherCell { path, found: found.parts, expected: header.parts });
        }
        if found.cell_fingerprint != header.cell_fingerprint || found.motion_fingerprint != header.motion_fingerprint {
            // Same parts, changed cell: the twin's results hold only for the same physics, the measured times
            // only for the same motions; the operator's flags always hold. Episode boundaries are re-run.
            let physics_same = found.cell_fingerprint == header.cell_fingerprint;
            let motions_same = found.motion_fingerprint == header.motion_fingerprint;
            let mut dropped = Dropped::default();
            let kept: Vec<Record> = scan
                .records
                .into_iter()
                .filter(|r| {
                    let keep = match r {
                        Record::Evaluation { .. }
                        | Record::KeyedEvaluation { .. }
                        | Record::KeyedEvaluationWithClearance { .. } => physics_same,
                        Record::Timing { .. }
                        | Record::ExecutionEnded { .. }
                        | Record::RejectedSample { .. }
                        | Record::UnclaimedResult { .. } => motions_same,
                        // Ids stay unique whatever else the cell's change dropped.
                        Record::Flag { .. } | Record::ScopedFlag { .. } | Record::RequestBlock { .. } => true,
                        Record::EpisodeEnd { .. } => false,
                    };
                    if !keep {
                        match r {
                            Record::Evaluation { .. }
                            | Record::KeyedEvaluation { .. }
                            | Record::KeyedEvaluationWithClearance { .. } => dropped.twin_results += 1,
                            Record::Timing { .. } => dropped.timings += 1,
                            _ => {}
                        }
                    }
                    keep
                })
                .collect();
            let journal = Journal::rewrite(&path, &header, &kept)?;
            return Ok(Opened {
                journal,
                records: kept,
                torn_at: scan.torn_at,
                changed_cell: Some(dropped),
                header_torn: false,
            });
        }
        if let Some(end) = scan.torn_at {
            let file = OpenOptions::new().write(true).open(&path).map_err(io)?;
            file.set_len(end).and_then(|()| file.sync_all()).map_err(io)?;
        }
        let file = OpenOptions::new().append(true).open(&path).map_err(io)?;
        let records = scan.records.len() as u64;
        let executions = execution_ids(&scan.records);
        let blocks = request_blocks(&scan.records);
        Ok(Opened {
            journal: Journal { file, path, records, executions, blocks },
            records: scan.records,
            torn_at: scan.torn_at,
            changed_cell: None,
            header_torn: false,
        })
    }

    fn create(path: &Path, header: &Header, records: &[Record]) -> Result<Journal, JournalError> {
        let io = |source| JournalError::Io { path: path.to_path_buf(), source };
        let mut file = OpenOptions::new().create(true).truncate(true).write(true).open(path).map_err(io)?;
        let mut out = Vec::new();
        frame(&mut out, &encode(header));
        for r in records {
            frame(&mut out, &encode(r));
        }
        file.write_all(&out).and_then(|()| file.sync_all()).map_err(io)?;
        sync_dir(path).map_err(io)?;
        file.seek(SeekFrom::End(0)).map_err(io)?;
        let executions = execution_ids(records);
        let blocks = request_blocks(records);
        Ok(Journal { file, path: path.to_path_buf(), records: records.len() as u64, executions, blocks })
    }

    /// Replaces the journal with `records` under a new header, atomically (write aside, fsync, rename).
    fn rewrite(path: &Path, header: &Header, records: &[Record]) -> Result<Journal, JournalError> {
        let io = |source| JournalError::Io { path: path.to_path_buf(), source };
        let aside = path.with_extension("tpj.new");
        drop(Journal::create(&aside, header, records)?);
        std::fs::rename(&aside, path).map_err(io)?;
        sync_dir(path).map_err(io)?;
        let file = OpenOptions::new().append(true).open(path).map_err(io)?;
        let executions = execution_ids(records);
        let blocks = request_blocks(records);
        Ok(Journal { file, path: path.to_path_buf(), records: records.len() as u64, executions, blocks })
    }

    /// The test hook `TWINPLAN_TEST_JOURNAL_FULL_AT=N`: the append that would write record N fails as a full file
    /// system would, once per data folder (a marker beside the journal remembers it fired).
    fn injected_full(&self) -> Result<(), JournalError> {
        let Some(at) = ipc_services::test_hooks::armed_number("TWINPLAN_TEST_JOURNAL_FULL_AT") else {
            return Ok(());
        };
        let marker = self.path.with_extension("tpj.full-fired");
        if self.records + 1 < at || marker.exists() {
            return Ok(());
        }
        let _ = File::create(&marker);
        Err(JournalError::Io {
            path: self.path.clone(),
            source: io::Error::new(io::ErrorKind::StorageFull, "no space left on device (test hook)"),
        })
    }

    /// Appends `record` and makes it durable before returning; refuses an execution record for a request id the
    /// journal already holds.
    pub fn append(&mut self, record: &Record) -> Result<Appended, JournalError> {
        let request = record.execution_request().zip(record.executed());
        if request.is_some_and(|(id, _)| self.executions.contains_key(&id)) {
            return Ok(Appended::AlreadyHeld);
        }
        self.injected_full()?;
        let mut out = Vec::new();
        frame(&mut out, &encode(record));
        let io = |source| JournalError::Io { path: self.path.clone(), source };
        self.file.write_all(&out).map_err(io)?;
        self.file.sync_data().map_err(|source| JournalError::Io { path: self.path.clone(), source })?;
        self.records += 1;
        if let Some((id, executed)) = request {
            self.executions.insert(id, executed);
        }
        if let Record::RequestBlock { first } = record {
            self.blocks.push(*first);
        }
        Ok(Appended::Written)
    }

    /// The first id of the next block of request ids: above every block and every execution the journal holds.
    pub fn next_block(&self) -> RequestId {
        let after_blocks = self.blocks.last().map_or(FIRST_BLOCK, |b| b.0.saturating_add(REQUEST_BLOCK));
        let after_executions = self.last_execution().map_or(0, |id| id.0.saturating_add(1));
        RequestId(after_blocks.max(after_executions).max(FIRST_BLOCK))
    }

    /// Whether `request_id` may be one this journal's planner sent: inside one of its blocks, or from before the
    /// first (a planner that numbered its requests otherwise; with no block yet, every id).
    pub fn claims(&self, request_id: RequestId) -> bool {
        match self.blocks.first() {
            None => true,
            Some(first) if request_id < *first => true,
            Some(_) => self.blocks.iter().any(|b| b.0 <= request_id.0 && request_id.0 - b.0 < REQUEST_BLOCK),
        }
    }

    /// Whether the journal holds an execution record for `request_id`.
    pub fn holds_execution(&self, request_id: RequestId) -> bool {
        self.executions.contains_key(&request_id)
    }

    /// What the journal's execution record for `request_id` says was run, if it holds one.
    pub fn execution(&self, request_id: RequestId) -> Option<Executed> {
        self.executions.get(&request_id).copied()
    }

    /// How many execution records the journal holds (one per request id).
    pub fn execution_count(&self) -> usize {
        self.executions.len()
    }

    /// The largest request id of an execution record, if any.
    pub fn last_execution(&self) -> Option<RequestId> {
        self.executions.last_key_value().map(|(id, _)| *id)
    }

    /// Records after the header.
    pub fn len(&self) -> u64 {
        self.records
    }

    pub fn is_empty(&self) -> bool {
        self.records == 0
    }

    pub fn path(&self) -> &Path {
        &self.path
    }
}

/// Reads a journal file's records without opening it for writing (for tests and reports).
pub fn read(path: &Path) -> Result<(Header, Vec<Record>), JournalError> {
    let scan = scan(path, &read_bytes(path)?)?.strict()?;
    Ok((scan.header, scan.records))
}

/// Reads only a journal's header (which cell it belongs to), without reading its records.
pub fn read_header(path: &Path) -> Result<Header, JournalError> {
    let io = |source| JournalError::Io { path: path.to_path_buf(), source };
    let not_a_journal = |why: String| JournalError::NotAJournal { path: path.to_path_buf(), why };
    let mut file = File::open(path).map_err(io)?;
    let mut head = [0u8; 8];
    file.read_exact(&mut head).map_err(|_| not_a_journal("the header is incomplete".into()))?;
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
    if length > MAX_RECORD {
        return Err(not_a_journal(format!("header length {length}")));
    }
    let mut frame = head.to_vec();
    frame.resize(8 + length as usize, 0);
    file.read_exact(&mut frame[8..]).map_err(|_| not_a_journal("the header is incomplete".into()))?;
    match next_frame(&frame, 0) {
        Frame::Complete { body, .. } => postcard::from_bytes(body).map_err(|e| not_a_journal(e.to_string())),
        Frame::Torn => Err(not_a_journal("the header is incomplete".into())),
        Frame::Bad(why) => Err(not_a_journal(why)),
    }
}

fn read_bytes(path: &Path) -> Result<Vec<u8>, JournalError> {
    let mut bytes = Vec::new();
    File::open(path)
        .and_then(|mut f| f.read_to_end(&mut bytes))
        .map_err(|source| JournalError::Io { path: path.to_path_buf(), source })?;
    Ok(bytes)
}

/// What a pass over a journal's bytes found: the records up to the end, a torn tail, or a corrupt record.
struct Scan {
    header: Header,
    /// Every intact record before the end (or before the corrupt one).
    records: Vec<Record>,
    torn_at: Option<u64>,
    /// A damaged record with intact records after it: where the scan stopped.
    corrupt: Option<JournalError>,
}

impl Scan {
    /// The scan, unless it stopped at a corrupt record: the planner never acts on a journal it cannot read whole.
    fn strict(self) -> Result<Scan, JournalError> {
        match self.corrupt {
            Some(e) => Err(e),
            None => Ok(self),
        }
    }
}

/// Reads every record after the header. Only an unreadable header is an error here; a corrupt record ends the
/// scan with what came before it (see [`Scan::strict`]).
fn scan(path: &Path, bytes: &[u8]) -> Result<Scan, JournalError> {
    let not_a_journal = |why: String| JournalError::NotAJournal { path: path.to_path_buf(), why };
    let (header, mut offset) = match next_frame(bytes, 0) {
        Frame::Complete { body, next } => {
            let header: Header = postcard::from_bytes(body).map_err(|e| not_a_journal(e.to_string()))?;
            (header, next)
        }
        Frame::Torn => return Err(not_a_journal("the header is incomplete".into())),
        Frame::Bad(why) => return Err(not_a_journal(why)),
    };
    let mut records = Vec::new();
    let corrupt = |records, index, offset: usize, why| Scan {
        header: header.clone(),
        records,
        torn_at: None,
        corrupt: Some(JournalError::Corrupt { path: path.to_path_buf(), index, offset: offset as u64, why }),
    };
    while offset < bytes.len() {
        let index = records.len() as u64 + 1;
        let frame = next_frame(bytes, offset);
        // A frame that runs past the end, or a bad frame that ends the file, is a torn write (a crash can leave zeros
        // there), unless an intact record follows: then the damage is in the middle (a flipped length byte makes a
        // frame look torn), and cutting the file there would lose every record after it.
        let torn = match &frame {
            Frame::Torn => true,
            Frame::Bad(_) => is_last_frame(bytes, offset),
            Frame::Complete { .. } => false,
        };
        if torn {
            if let Some(at) = intact_record_after(bytes, offset) {
                let why = format!("its frame is damaged, yet an intact record follows at byte {at}");
                return Ok(corrupt(records, index, offset, why));
            }
            return Ok(Scan { header, records, torn_at: Some(offset as u64), corrupt: None });
        }
        match frame {
            Frame::Complete { body, next } => match postcard::from_bytes::<Record>(body) {
                Ok(record) => {
                    records.push(record);
                    offset = next;
                }
                Err(e) => return Ok(corrupt(records, index, offset, format!("undecodable body: {e}"))),
            },
            Frame::Torn => return Ok(Scan { header, records, torn_at: Some(offset as u64), corrupt: None }),
            Frame::Bad(why) => return Ok(corrupt(records, index, offset, why)),
        }
    }
    Ok(Scan { header, records, torn_at: None, corrupt: None })
}

enum Frame<'a> {
    Complete {
        body: &'a [u8],
        next: usize,
    },
    /// The bytes end inside the frame.
    Torn,
    Bad(String),
}

fn next_frame(bytes: &[u8], offset: usize) -> Frame<'_> {
    let Some(head) = bytes.get(offset..offset + 8) else { return Frame::Torn };
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]);
    let crc = u32::from_le_bytes([head[4], head[5], head[6], head[7]]);
    if length > MAX_RECORD {
        return Frame::Bad(format!("length {length} exceeds the largest record ({MAX_RECORD})"));
    }
    let start = offset + 8;
    let end = start + length as usize;
    let Some(body) = bytes.get(start..end) else { return Frame::Torn };
    if crc32fast::hash(body) != crc {
        return Frame::Bad("checksum mismatch".into());
    }
    Frame::Complete { body, next: end }
}

/// The offset of the first intact record (its checksum matches and it decodes) after `offset`, if any.
fn intact_record_after(bytes: &[u8], offset: usize) -> Option<usize> {
    (offset + 1..bytes.len().saturating_sub(8)).find(|&p| match next_frame(bytes, p) {
        Frame::Complete { body, .. } => !body.is_empty() && postcard::from_bytes::<Record>(body).is_ok(),
        _ => false,
    })
}

/// Whether the bad frame at `offset` is the file's last: nothing decodable follows where its length says it ends.
fn is_last_frame(bytes: &[u8], offset: usize) -> bool {
    let Some(head) = bytes.get(offset..offset + 8) else { return true };
    let length = u32::from_le_bytes([head[0], head[1], head[2], head[3]]) as usize;
    offset.saturating_add(8).saturating_add(length) >= bytes.len()
}

fn encode<T: Serialize>(value: &T) -> Vec<u8> {
    // Serialising our own plain types into a Vec cannot fail.
    postcard::to_allocvec(value).unwrap_or_default()
}

fn frame(out: &mut Vec<u8>, body: &[u8]) {
    let length = u32::try_from(body.len()).unwrap_or(u32::MAX);
    out.extend_from_slice(&length.to_le_bytes());
    out.extend_from_slice(&crc32fast::hash(body).to_le_bytes());
    out.extend_from_slice(body);
}

/// Makes a rename or a creation in `path`'s folder durable.
pub(crate) fn sync_dir(path: &Path) -> io::Result<()> {
    match path.parent() {
        Some(dir) if !dir.as_os_str().is_empty() => File::open(dir)?.sync_all(),
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::EvidenceKind;

    fn cell() -> ipc_types::Cell {
        ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
    }

    /// `Record` as it was before its ids were typed: bare integers, the same variants in the same order. Journals
    /// on disk were written with it.
    // As `Record`: a test value's size in memory does not matter.
    #[allow(clippy::large_enum_variant)]
    #[derive(Debug, Serialize, Deserialize)]
    enum UntypedRecord {
        Evaluation {
            query: EvalQuery,
            outcome: Outcome,
            #[serde(with = "super::evidence_v1")]
            evidence: Evidence,
            sim_time_s: f64,
        },
        Timing {
            request_id: u64,
            state: u64,
            last: Option<u8>,
            skill: u8,
            seconds: f64,
        },
        Flag {
            state: u64,
            skill: u8,
            set: bool,
            reason: String,
        },
        EpisodeEnd {
            phase: u8,
            episode: u64,
        },
        ExecutionEnded {
            request_id: u64,
            state: u64,
            last: Option<u8>,
            skill: u8,
            outcome: ExecOutcome,
            detail: String,
        },
        KeyedEvaluation {
            query: EvalQuery,
            interaction_set: u64,
            outcome: Outcome,
            #[serde(with = "super::evidence_v1")]
            evidence: Evidence,
            sim_time_s: f64,
        },
        ScopedFlag {
            state: u64,
            skill: u8,
            set: bool,
            exact_state: bool,
            reason: String,
        },
    }

    #[test]
    fn records_written_before_the_ids_were_typed_decode_the_same_and_encode_to_the_same_bytes() {
        let pairs = [
            (
                UntypedRecord::Timing { request_id: u64::MAX, state: 0b101, last: Some(2), skill: 7, seconds: 4.5 },
                Record::Timing {
                    request_id: RequestId(u64::MAX),
                    state: AssemblyState(0b101),
                    last: Some(PartId(2)),
                    skill: PartId(7),
                    seconds: 4.5,
                },
            ),
            (
                UntypedRecord::Timing { request_id: 300, state: 0, last: None, skill: 0, seconds: 0.25 },
                Record::Timing {
                    request_id: RequestId(300),
                    state: AssemblyState::EMPTY,
                    last: None,
                    skill: PartId(0),
                    seconds: 0.25,
                },
            ),
            (
                UntypedRecord::Flag { state: 1 << 63, skill: 63, set: true, reason: "jig".into() },
                Record::Flag { state: AssemblyState(1 << 63), skill: PartId(63), set: true, reason: "jig".into() },
            ),
            (
                UntypedRecord::EpisodeEnd { phase: 2, episode: 1 << 40 },
                Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: 1 << 40 },
            ),
            (
                UntypedRecord::ExecutionEnded {
                    request_id: 1 << 52,
                    state: 0b11,
                    last: Some(1),
                    skill: 3,
                    outcome: ExecOutcome::ProtectiveStop,
                    detail: "stop".into(),
                },
                Record::ExecutionEnded {
                    request_id: RequestId(1 << 52),
                    state: AssemblyState(0b11),
                    last: Some(PartId(1)),
                    skill: PartId(3),
                    outcome: ExecOutcome::ProtectiveStop,
                    detail: "stop".into(),
                },
            ),
            (
                UntypedRecord::KeyedEvaluation {
                    query: EvalQuery::Skill { state: AssemblyState(0b110), skill: PartId(4) },
                    interaction_set: 0b1_0100,
                    outcome: Outcome::Collision,
                    evidence: Evidence::none(),
                    sim_time_s: 1.5,
                },
                Record::KeyedEvaluation {
                    query: EvalQuery::Skill { state: AssemblyState(0b110), skill: PartId(4) },
                    interaction_set: AssemblyState(0b1_0100),
                    outcome: Outcome::Collision,
                    evidence: Evidence::none(),
                    sim_time_s: 1.5,
                },
            ),
            (
                UntypedRecord::ScopedFlag {
                    state: 1 << 62,
                    skill: 9,
                    set: false,
                    exact_state: true,
                    reason: "x".into(),
                },
                Record::ScopedFlag {
                    state: AssemblyState(1 << 62),
                    skill: PartId(9),
                    set: false,
                    exact_state: true,
                    reason: "x".into(),
                },
            ),
        ];
        for (old, new) in pairs {
            let bytes = postcard::to_allocvec(&old).expect("the old record encodes");
            assert_eq!(postcard::from_bytes::<Record>(&bytes).expect("an old record decodes"), new, "{old:?}");
            assert_eq!(encode(&new), bytes, "{new:?} is written as before");
        }
        // The phase of an episode's end is typed now: a code no phase has is refused, not carried along.
        let unknown = postcard::to_allocvec(&UntypedRecord::EpisodeEnd { phase: 9, episode: 1 }).expect("encodes");
        assert!(postcard::from_bytes::<Record>(&unknown).is_err(), "phase 9 is no phase");
        // One record's bytes spelled out, so that a change to both shapes at once is caught too.
        let timing = Record::Timing {
            request_id: RequestId(300),
            state: AssemblyState(5),
            last: Some(PartId(2)),
            skill: PartId(7),
            seconds: 1.0,
        };
        let mut expected = vec![1, 0xac, 0x02, 5, 1, 2, 7];
        expected.extend(1.0f64.to_le_bytes());
        assert_eq!(encode(&timing), expected);
    }

    fn evaluation(skill: u8) -> Record {
        Record::Evaluation {
            query: EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(skill) },
            outcome: Outcome::Collision,
            evidence: Evidence::new(EvidenceKind::Contact, format!("skill {skill}")),
            sim_time_s: 1.25,
        }
    }

    fn timing() -> Record {
        Record::Timing {
            request_id: RequestId(9),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(3),
            seconds: 4.5,
        }
    }

    fn flag() -> Record {
        Record::Flag { state: AssemblyState(1), skill: PartId(6), set: true, reason: "finger hit the peg".into() }
    }

    fn written(dir: &Path, records: &[Record]) -> PathBuf {
        let opened = Journal::open(dir, &cell()).expect("a new journal");
        let mut journal = opened.journal;
        for r in records {
            journal.append(r).expect("append");
        }
        dir.join(FILE_NAME)
    }

    /// The bytes an older planner wrote for an evaluation: `Record::Evaluation` is variant 0, and a record's
    /// fields follow in order.
    #[test]
    fn an_old_evaluation_record_still_decodes_and_reads_as_an_exact_answer() {
        /// The evidence as it was then: every field before `clearance`, in order.
        #[derive(Serialize)]
        struct OldEvidence {
            kind: EvidenceKind,
            message: String,
            pair: Option<[String; 2]>,
            segment: Option<usize>,
            segment_label: Option<String>,
            waypoint: Option<usize>,
            time_of_impact: Option<f64>,
            depth: Option<f64>,
            gripper_pose: Option<ipc_types::PoseRecord>,
            part_pose: Option<ipc_types::PoseRecord>,
            gripper_opening: Option<f64>,
            position_error: Option<f64>,
            angle_error: Option<f64>,
        }
        #[derive(Serialize)]
        enum OldRecord {
            Evaluation { query: EvalQuery, outcome: Outcome, evidence: OldEvidence, sim_time_s: f64 },
        }
        let query = EvalQuery::Skill { state: AssemblyState(0b101), skill: PartId(1) };
        let evidence = Evidence::new(EvidenceKind::Contact, "finger hits the peg");
        let old_evidence = OldEvidence {
            kind: EvidenceKind::Contact,
            message: "finger hits the peg".into(),
            pair: None,
            segment: None,
            segment_label: None,
            waypoint: None,
            time_of_impact: None,
            depth: None,
            gripper_pose: None,
            part_pose: None,
            gripper_opening: None,
            position_error: None,
            angle_error: None,
        };
        let old = OldRecord::Evaluation { query, outcome: Outcome::Collision, evidence: old_evidence, sim_time_s: 2.0 };
        let record: Record = postcard::from_bytes(&encode(&old)).expect("an old record decodes");
        let seen = record.evaluation().expect("an evaluation");
        assert_eq!(
            (seen.query, seen.outcome, seen.interaction_set),
            (query, Outcome::Collision, AssemblyState::EVERY_PART)
        );
        assert_eq!(seen.evaluated(), Evaluated::failure(Outcome::Collision, evidence));

        let keyed = Record::KeyedEvaluation {
            query,
            interaction_set: AssemblyState(0b011),
            outcome: Outcome::Success,
            evidence: Evidence::none(),
            sim_time_s: 1.0,
        };
        let back: Record = postcard::from_bytes(&encode(&keyed)).expect("decodes");
        assert_eq!(back, keyed);
        assert_eq!(back.evaluation().map(|e| e.interaction_set), Some(AssemblyState(0b011)));
        assert!(back.is_twin_result());

        // Today's record keeps a tight answer's clearance; the older forms never held one.
        let mut tight = Evidence::new(EvidenceKind::Clearance, "finger_left passes 0.5 mm from block_c");
        tight.clearance = Some(0.0005);
        let cleared = Record::KeyedEvaluationWithClearance {
            query,
            interaction_set: AssemblyState(0b011),
            outcome: Outcome::Tight,
            evidence: tight.clone(),
            sim_time_s: 1.0,
        };
        let back: Record = postcard::from_bytes(&encode(&cleared)).expect("decodes");
        assert_eq!(back.evaluation().map(|e| e.evidence.clone()), Some(tight));
    }

    #[test]
    fn an_old_flag_record_keeps_its_meaning_and_a_scoped_one_says_its_scope() {
        let (old, reason) = flag().flag_change().map(|(c, r)| (c, r.to_string())).expect("a flag");
        assert_eq!((old.state, old.skill, old.set), (AssemblyState(1), PartId(6), true));
        assert!(old.exact_state, "an older planner's flag covered its own state only");
        assert_eq!(reason, "finger hit the peg");
        let keyed = Record::ScopedFlag {
            state: AssemblyState(1),
            skill: PartId(6),
            set: true,
            exact_state: false,
            reason: String::new(),
        };
        let back: Record = postcard::from_bytes(&encode(&keyed)).expect("decodes");
        assert_eq!(back.flag_change().map(|(c, _)| c.exact_state), Some(false));
        assert!(evaluation(0).flag_change().is_none());
    }

    #[test]
    fn records_survive_a_reopen_in_order() {
        let dir = tempfile::tempdir().expect("temp dir");
        let records =
            vec![evaluation(0), timing(), flag(), Record::EpisodeEnd { phase: PlannerPhase::Twin, episode: 1 }];
        written(dir.path(), &records);
        let opened = Journal::open(dir.path(), &cell()).expect("reopen");
        assert_eq!(opened.records, records);
        assert_eq!(opened.journal.len(), 4);
        assert!(opened.torn_at.is_none() && opened.changed_cell.is_none());
    }

    #[test]
    fn a_torn_last_record_is_dropped_and_the_file_cut() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = written(dir.path(), &[evaluation(0), evaluation(1)]);
        let full = std::fs::metadata(&path).expect("size").len();
        let file = OpenOptions::new().write(true).open(&path).expect("open");
        file.set_len(full - 3).expect("tear the last record");
        let opened = Journal::open(dir.path(), &cell()).expect("a torn tail is not fatal");
        assert_eq!(opened.records, vec![evaluation(0)]);
        assert!(opened.torn_at.is_some());
        let mut journal = opened.journal;
        journal.append(&evaluation(2)).expect("append after the cut");
        assert_eq!(read(&path).expect("read").1, vec![evaluation(0), evaluation(2)]);
    }

    #[test]
    fn a_corrupt_record_before_the_end_stops_with_its_place() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = written(dir.path(), &[evaluation(0), evaluation(1), evaluation(2)]);
        let mut bytes = std::fs::read(&path).expect("read");
        let header_len = 8 + u32::from_le_bytes([bytes[0], bytes[1], bytes[2], bytes[3]]) as usize;
        bytes[header_len + 8 + 2] ^= 0xff; // a byte inside the first record's body
        std::fs::write(&path, &bytes).expect("write");
        match Journal::open(dir.path(), &cell()) {
            Err(JournalError::Corrupt { index, offset, .. }) => {
                assert_eq!(index, 1);
                assert_eq!(offset, header_len as u64);
            }
            other => panic!("expected a corrupt record, got {other:?}"),
        }
    }

    #[test]
    fn another_version_or_another_cell_is_refused() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join(FILE_NAME);
        let mut other = Header::of(&cell());
        other.version = JOURNAL_VERSION + 1;
        drop(Journal::create(&path, &other, &[]).expect("write"));
        assert!(matches!(Journal::open(dir.path(), &cell()), Err(JournalError::Version { .. })));

        let mut other = Header::of(&cell());
        other.parts.pop();
        drop(Journal::create(&path, &other, &[]).expect("write"));
        assert!(matches!(Journal::open(dir.path(), &cell()), Err(JournalError::OtherCell { .. })));

        std::fs::write(&path, b"not a journal at all").expect("write");
        assert!(matches!(Journal::open(dir.path(), &cell()), Err(JournalError::NotAJournal { .. })));
    }

    proptest::proptest! {
        /// A crash at any byte of a journal's creation (an older planner wrote it in place; a file system may leave
        /// zeros of an unsynced write) leaves a folder the planner starts from, empty as it was.
        #[test]
        fn a_journal_cut_anywhere_in_its_header_is_created_again(cut in 0usize..400, zeros in proptest::bool::ANY) {
            let dir = tempfile::tempdir().expect("temp dir");
            let path = dir.path().join(FILE_NAME);
            let mut whole = Vec::new();
            frame(&mut whole, &encode(&Header::of(&cell())));
            let cut = cut % whole.len();
            let bytes = if zeros { vec![0; cut] } else { whole[..cut].to_vec() };
            std::fs::write(&path, &bytes).expect("write");
            let opened = Journal::open(dir.path(), &cell()).expect("the planner starts");
            proptest::prop_assert!(opened.records.is_empty() && opened.header_torn);
            let mut journal = opened.journal;
            journal.append(&timing()).expect("append");
            proptest::prop_assert_eq!(read(&path).expect("a whole journal").1, vec![timing()]);
        }
    }

    #[test]
    fn a_new_journal_appears_whole_or_not_at_all() {
        let dir = tempfile::tempdir().expect("temp dir");
        // What a crash while writing it aside leaves: the aside file, never the journal itself.
        std::fs::write(dir.path().join("journal.tpj.new"), b"TWP").expect("write");
        let opened = Journal::open(dir.path(), &cell()).expect("a new journal");
        assert!(opened.records.is_empty() && !opened.header_torn);
        assert!(!dir.path().join("journal.tpj.new").exists(), "renamed into place");
        assert_eq!(read(&dir.path().join(FILE_NAME)).expect("whole").0, Header::of(&cell()));
        // A header whose bytes are all there but wrong is still not a journal: only a cut one is created again.
        let mut whole = Vec::new();
        frame(&mut whole, &encode(&Header::of(&cell())));
        whole[12] ^= 0xff;
        std::fs::write(dir.path().join(FILE_NAME), &whole).expect("write");
        assert!(matches!(Journal::open(dir.path(), &cell()), Err(JournalError::NotAJournal { .. })));
    }

    #[test]
    fn each_block_of_request_ids_starts_above_every_block_and_execution_and_claims_its_own() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut journal = Journal::open(dir.path(), &cell()).expect("new").journal;
        assert!(journal.claims(RequestId(5)), "no block yet: an older planner's ids are its own");
        let first = journal.next_block();
        assert_eq!(first, RequestId(FIRST_BLOCK));
        journal.append(&Record::RequestBlock { first }).expect("append");
        // A life that journalled its block and died before sending anything: the next one starts above it anyway.
        let second = journal.next_block();
        assert_eq!(second.0, FIRST_BLOCK + REQUEST_BLOCK);
        journal.append(&Record::RequestBlock { first: second }).expect("append");
        let sample = Record::Timing {
            request_id: RequestId(second.0 + REQUEST_BLOCK + 7),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(3),
            seconds: 4.5,
        };
        journal.append(&sample).expect("append");
        assert_eq!(journal.next_block().0, second.0 + REQUEST_BLOCK + 8, "above the highest execution too");
        assert!(journal.claims(RequestId(first.0 + 3)) && journal.claims(RequestId(second.0)));
        assert!(journal.claims(RequestId(12)), "below the first block: an older planner's");
        assert!(!journal.claims(RequestId(second.0 + REQUEST_BLOCK)), "beyond every block: not this planner's");
        assert_eq!(journal.execution(sample.execution_request().expect("an id")), sample.executed());
        drop(journal);
        // The blocks are read back, and survive a changed cell with everything else that keeps ids unique.
        let reopened = Journal::open(dir.path(), &cell()).expect("reopen").journal;
        assert_eq!(reopened.next_block().0, second.0 + REQUEST_BLOCK + 8);
        assert!(!reopened.claims(RequestId(second.0 + REQUEST_BLOCK)));
    }

    #[test]
    fn changed_physics_keeps_timings_and_flags_and_drops_the_twins_results() {
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join(FILE_NAME);
        let mut before = Header::of(&cell());
        before.cell_fingerprint[0] ^= 1; // the same parts and motions, other physics
        drop(Journal::create(&path, &before, &[evaluation(0), timing(), flag(), evaluation(1)]).expect("write"));
        let opened = Journal::open(dir.path(), &cell()).expect("reopen under the new fingerprint");
        assert_eq!(opened.records, vec![timing(), flag()]);
        assert_eq!(opened.changed_cell, Some(Dropped { twin_results: 2, timings: 0 }));
        assert_eq!(read(&path).expect("read").0, Header::of(&cell()), "the journal now names the new cell");

        let mut moved = Header::of(&cell());
        moved.cell_fingerprint[0] ^= 1;
        moved.motion_fingerprint[0] ^= 1; // and the motions changed: the measured times no longer apply
        drop(Journal::create(&path, &moved, &[evaluation(0), timing(), flag()]).expect("write"));
        let opened = Journal::open(dir.path(), &cell()).expect("reopen");
        assert_eq!(opened.records, vec![flag()]);
        assert_eq!(opened.changed_cell, Some(Dropped { twin_results: 1, timings: 1 }));

        let mut moved_only = Header::of(&cell());
        moved_only.motion_fingerprint[0] ^= 1; // same physics, other motions: the twin's results still hold
        drop(Journal::create(&path, &moved_only, &[evaluation(0), timing(), flag()]).expect("write"));
        let opened = Journal::open(dir.path(), &cell()).expect("reopen");
        assert_eq!(opened.records, vec![evaluation(0), flag()]);
    }
}
