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
mod format;
mod inspect;
mod record;

pub(crate) use format::sync_dir;
use format::{Frame, encode, frame, next_frame, read_bytes, scan};
pub use format::{read, read_header};
pub use inspect::{FlagInForce, Inspection, Integrity, Rejection, SampleGroup, inspect};
pub use record::*;

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// Bumped when a record's meaning changes.
pub const JOURNAL_VERSION: u32 = 1;
const MAGIC: [u8; 8] = *b"TWPLJRNL";
/// No record is larger than this; a length beyond it is corruption, not a reason to allocate.
const MAX_RECORD: u32 = 1 << 20;
pub const FILE_NAME: &str = "journal.tpj";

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
                        Record::Flag { .. }
                        | Record::ScopedFlag { .. }
                        | Record::RequestBlock { .. }
                        | Record::SupplyChange { .. }
                        | Record::PartArrival { .. } => true,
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

#[cfg(test)]
mod tests {
    use ipc_types::{AssemblyState, Evidence, EvidenceKind, ExecOutcome, Outcome, PartId};
    use ipc_wire::{EvalQuery, PlannerPhase};
    use planner::caches::Evaluated;
    use serde::{Deserialize, Serialize};

    use super::*;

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
        // An answer for its state alone was journalled with 64 ones when states were 64 bits: it still is one.
        let every = UntypedRecord::KeyedEvaluation {
            query: EvalQuery::Skill { state: AssemblyState(0b110), skill: PartId(4) },
            interaction_set: u64::MAX,
            outcome: Outcome::Success,
            evidence: Evidence::none(),
            sim_time_s: 0.5,
        };
        let bytes = postcard::to_allocvec(&every).expect("the old record encodes");
        let read: Record = postcard::from_bytes(&bytes).expect("an old record decodes");
        assert_eq!(read.evaluation().map(|e| e.interaction_set), Some(AssemblyState::EVERY_PART));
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
