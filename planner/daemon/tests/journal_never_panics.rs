//! The journal decoder (`Journal::open`, `journal::read`) fed arbitrary, truncated and corrupted files: an error that
//! names the file and where, or the journal with its torn tail cut; never a panic, and never an intact record lost.
//!
//! The planner crate has no proptest among its dev-dependencies, so the properties are checked exhaustively where
//! that is cheap (every truncation length, every byte of a valid journal flipped) and over inputs drawn from the
//! project's own seeded generator elsewhere; a failing case prints its seed and its input's place.

// Test helpers outside #[test] functions may fail the test by panicking.
#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::path::{Path, PathBuf};

use ipc_types::{AssemblyState, Cell, Evidence, EvidenceKind, ExecOutcome, Outcome, PartId, PoseRecord};
use ipc_wire::{EvalQuery, PlannerPhase};
use planner::rng::SeededRng;
use planner_daemon::journal::{self, FILE_NAME, Header, Journal, JournalError, Record, RequestId};

fn cell() -> Cell {
    ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
}

/// A few records of every `Record` variant, with every optional field both present and absent.
fn records() -> Vec<Record> {
    let mut full = Evidence::new(EvidenceKind::Contact, "pendulum: finger_left hits round_peg_left — déjà vu");
    full.pair = Some(["gripper:finger_left".into(), "round_peg_left:body".into()]);
    full.segment = Some(5);
    full.segment_label = Some("descend to goal".into());
    full.waypoint = Some(4);
    full.time_of_impact = Some(0.25);
    full.depth = Some(0.005);
    full.gripper_pose = Some(PoseRecord { position: [0.1, 0.2, 0.3], quaternion_wxyz: [0.0, 1.0, 0.0, 0.0] });
    full.part_pose = Some(PoseRecord { position: [-0.1, 0.0, 1e-9], quaternion_wxyz: [1.0, 0.0, 0.0, 0.0] });
    full.gripper_opening = Some(0.02);
    full.position_error = Some(1e-4);
    full.angle_error = Some(0.01);
    let plate = AssemblyState::EMPTY.with(PartId(0));
    vec![
        Record::Evaluation {
            query: EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) },
            outcome: Outcome::Success,
            evidence: Evidence::none(),
            sim_time_s: 1.25,
        },
        Record::Evaluation {
            query: EvalQuery::Transit { state: plate, previous: Some(PartId(0)), skill: PartId(6) },
            outcome: Outcome::Collision,
            evidence: full,
            sim_time_s: 0.5,
        },
        Record::Evaluation {
            query: EvalQuery::Transit { state: plate, previous: None, skill: PartId(8) },
            outcome: Outcome::WaypointTimeout,
            evidence: Evidence::new(EvidenceKind::SegmentTooSlow, "segment 3 takes 9.1 s"),
            sim_time_s: 0.0,
        },
        Record::KeyedEvaluation {
            query: EvalQuery::Skill { state: plate, skill: PartId(5) },
            interaction_set: AssemblyState(0b10_0001),
            outcome: Outcome::Success,
            evidence: Evidence::none(),
            sim_time_s: 2.5,
        },
        Record::KeyedEvaluation {
            query: EvalQuery::Transit { state: plate, previous: None, skill: PartId(2) },
            interaction_set: AssemblyState::EVERY_PART,
            outcome: Outcome::Success,
            evidence: Evidence::none(),
            sim_time_s: 0.0,
        },
        Record::Timing {
            request_id: RequestId(9),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(3),
            seconds: 4.5,
        },
        Record::Timing {
            request_id: RequestId(u64::MAX),
            state: AssemblyState(0),
            last: None,
            skill: PartId(0),
            seconds: 12.75,
        },
        Record::Flag { state: AssemblyState(1), skill: PartId(6), set: true, reason: "finger hit the peg".into() },
        Record::Flag { state: AssemblyState(1), skill: PartId(6), set: false, reason: String::new() },
        Record::EpisodeEnd { phase: PlannerPhase::Twin, episode: 1 },
        Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: u64::MAX },
        Record::ExecutionEnded {
            request_id: RequestId(17),
            state: AssemblyState(0b11),
            last: Some(PartId(1)),
            skill: PartId(3),
            outcome: ExecOutcome::ProtectiveStop,
            detail: "protective stop at waypoint 4: joint 3 force limit".into(),
        },
        Record::ExecutionEnded {
            request_id: RequestId(18),
            state: AssemblyState(0),
            last: None,
            skill: PartId(0),
            outcome: ExecOutcome::ConnectionLost,
            detail: String::new(),
        },
        Record::Timing {
            request_id: RequestId(19),
            state: AssemblyState(0b111),
            last: Some(PartId(2)),
            skill: PartId(4),
            seconds: 3.0,
        },
    ]
}

/// A valid journal written the way the planner writes one: its bytes, and the byte range of every frame (the
/// header's first).
struct Valid {
    bytes: Vec<u8>,
    frames: Vec<(usize, usize)>,
    records: Vec<Record>,
}

impl Valid {
    fn write() -> Valid {
        let dir = tempfile::tempdir().unwrap();
        let opened = Journal::open(dir.path(), &cell()).unwrap();
        assert!(opened.records.is_empty());
        let mut j = opened.journal;
        let records = records();
        for r in &records {
            j.append(r).unwrap();
        }
        drop(j);
        let bytes = std::fs::read(dir.path().join(FILE_NAME)).unwrap();
        let mut frames = Vec::new();
        let mut at = 0;
        while at < bytes.len() {
            let length = u32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as usize;
            frames.push((at, at + 8 + length));
            at += 8 + length;
        }
        assert_eq!(at, bytes.len(), "the journal is a sequence of whole frames");
        assert_eq!(frames.len(), records.len() + 1, "a header and one frame per record");
        Valid { bytes, frames, records }
    }

    fn header_end(&self) -> usize {
        self.frames[0].1
    }

    /// The records wholly inside the first `len` bytes.
    fn whole_records_within(&self, len: usize) -> usize {
        self.frames[1..].iter().filter(|(_, end)| *end <= len).count()
    }

    /// The frame holding byte `p`: 0 the header, k record k.
    fn frame_of(&self, p: usize) -> usize {
        self.frames.iter().position(|(s, e)| (*s..*e).contains(&p)).unwrap()
    }
}

/// Journal files to try, each in a folder of its own: rewriting one file in place would make every case wait for the
/// file system to flush the truncated file (ext4's `auto_da_alloc`), which costs seconds over thousands of cases.
struct File {
    root: tempfile::TempDir,
    case: std::cell::Cell<u64>,
}

impl File {
    fn new() -> File {
        File { root: tempfile::tempdir().unwrap(), case: std::cell::Cell::new(0) }
    }

    /// The folder of the current case.
    fn dir(&self) -> PathBuf {
        self.root.path().join(self.case.get().to_string())
    }

    /// A new case: a folder holding one journal file with `bytes` (the previous case's folder is removed).
    fn put(&self, bytes: &[u8]) -> PathBuf {
        let _ = std::fs::remove_dir_all(self.dir());
        self.case.set(self.case.get() + 1);
        std::fs::create_dir(self.dir()).unwrap();
        let path = self.dir().join(FILE_NAME);
        std::fs::write(&path, bytes).unwrap();
        path
    }
}

/// The path an error names, and a check that its message names it too.
fn named_path(e: &JournalError) -> &Path {
    let path = match e {
        JournalError::Io { path, .. }
        | JournalError::Corrupt { path, .. }
        | JournalError::NotAJournal { path, .. }
        | JournalError::Version { path, .. }
        | JournalError::OtherCell { path, .. } => path,
    };
    let message = e.to_string();
    assert!(message.contains(&path.display().to_string()), "the message names the file: {message}");
    path
}

fn assert_not_a_journal(e: &JournalError, path: &Path, what: &str) {
    assert!(matches!(e, JournalError::NotAJournal { .. }), "{what}: expected NotAJournal, got {e}");
    assert_eq!(named_path(e), path, "{what}");
}

fn assert_corrupt_at(e: &JournalError, path: &Path, index: usize, offset: usize, what: &str) {
    match e {
        JournalError::Corrupt { index: i, offset: o, why, .. } => {
            assert_eq!((*i, *o), (index as u64, offset as u64), "{what}: the place of the bad record ({e})");
            assert!(!why.is_empty(), "{what}: says why");
            let message = e.to_string();
            assert!(message.contains(&format!("record {index} at byte {offset}")), "{what}: {message}");
        }
        other => panic!("{what}: expected record {index} at byte {offset} to be corrupt, got {other}"),
    }
    assert_eq!(named_path(e), path, "{what}");
}

/// Arbitrary bytes as a journal: an error naming the file, or (by a vanishing chance) a journal; never a panic.
#[test]
fn arbitrary_bytes_never_panic_and_errors_name_the_file() {
    let cell = cell();
    let valid = Valid::write();
    let file = File::new();
    let mut rng = SeededRng::from_seed(0x4a6f_7572);
    for case in 0..600 {
        let len = rng.below(600);
        let mut bytes: Vec<u8> = (0..len).map(|_| rng.below(256) as u8).collect();
        match case % 4 {
            // A plausible frame head: a small length and whatever follows.
            1 if len >= 4 => bytes[..4].copy_from_slice(&(rng.below(len) as u32).to_le_bytes()),
            // The valid header, then garbage.
            2 => bytes = [&valid.bytes[..valid.header_end()], &bytes[..]].concat(),
            // A valid header, then frames with good checksums over garbage bodies.
            3 => {
                bytes = valid.bytes[..valid.header_end()].to_vec();
                for _ in 0..1 + rng.below(4) {
                    let body: Vec<u8> = (0..rng.below(80)).map(|_| rng.below(256) as u8).collect();
                    bytes.extend_from_slice(&(body.len() as u32).to_le_bytes());
                    bytes.extend_from_slice(&crc32fast::hash(&body).to_le_bytes());
                    bytes.extend_from_slice(&body);
                }
            }
            _ => {}
        }
        let path = file.put(&bytes);
        let read = journal::read(&path);
        if let Err(e) = &read {
            assert_eq!(named_path(e), path, "case {case}");
            // Behind a valid header, a bad record is corruption with a place, never "not a journal".
            if case % 4 >= 2 {
                assert!(matches!(e, JournalError::Corrupt { index: 1.., .. }), "case {case}: {e}");
            }
        }
        match Journal::open(&file.dir(), &cell) {
            // Less than a header, or zeros: a creation a crash cut short, created again empty.
            Ok(opened) if opened.header_torn => {
                assert!(opened.records.is_empty(), "case {case}");
                assert!(matches!(read, Err(JournalError::NotAJournal { .. })), "case {case}: {read:?}");
            }
            Ok(opened) => {
                let (_, read) = read.unwrap_or_else(|e| panic!("case {case}: open succeeded where read said {e}"));
                assert_eq!(opened.records, read, "case {case}");
            }
            Err(e) => assert_eq!(named_path(&e), path, "case {case}"),
        }
    }
}

/// A valid journal cut at every length: the records wholly before the cut, the torn rest cut off the file, and
/// appending works after it.
#[test]
fn a_journal_cut_anywhere_opens_with_the_records_before_the_cut() {
    let cell = cell();
    let valid = Valid::write();
    let file = File::new();
    let boundaries: Vec<usize> = valid.frames.iter().map(|(_, e)| *e).collect();
    for len in 0..=valid.bytes.len() {
        let path = file.put(&valid.bytes[..len]);
        let what = format!("cut at {len} of {}", valid.bytes.len());
        if len < valid.header_end() {
            // The header itself is torn: nothing says which cell the file belongs to.
            let e = journal::read(&path).expect_err(&what);
            assert_not_a_journal(&e, &path, &what);
            continue;
        }
        let k = valid.whole_records_within(len);
        let (header, records) = journal::read(&path).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(header, Header::of(&cell), "{what}");
        assert_eq!(records, valid.records[..k], "{what}");
    }
    // Opening (which cuts the file and fsyncs) at every frame boundary and at a spread of lengths inside frames.
    let mut rng = SeededRng::from_seed(11);
    let mut lengths: Vec<usize> = boundaries.clone();
    lengths.extend(boundaries.iter().flat_map(|b| [b + 1, b + 4, b + 8, b + 9]));
    lengths.extend((0..24).map(|_| valid.header_end() + rng.below(valid.bytes.len() - valid.header_end())));
    for len in lengths.into_iter().filter(|l| *l <= valid.bytes.len()) {
        let path = file.put(&valid.bytes[..len]);
        let what = format!("open cut at {len}");
        let k = valid.whole_records_within(len);
        let boundary = valid.frames[k].1;
        let opened = Journal::open(&file.dir(), &cell).unwrap_or_else(|e| panic!("{what}: {e}"));
        assert_eq!(opened.records, valid.records[..k], "{what}");
        assert_eq!(opened.torn_at, (len != boundary).then_some(boundary as u64), "{what}");
        assert!(opened.changed_cell.is_none(), "{what}");
        assert_eq!(opened.journal.len(), k as u64, "{what}");
        assert_eq!(std::fs::metadata(&path).unwrap().len(), boundary as u64, "{what}: the torn tail is cut off");
        let mut j = opened.journal;
        let extra = Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: 77 };
        j.append(&extra).unwrap_or_else(|e| panic!("{what}: append after the cut: {e}"));
        drop(j);
        let mut expected = valid.records[..k].to_vec();
        expected.push(extra);
        assert_eq!(journal::read(&path).map(|r| r.1).unwrap_or_else(|e| panic!("{what}: {e}")), expected, "{what}");
    }
}

/// Where one flipped byte of a (possibly cut) journal must lead: the frame it hit decides. A wrong error or wrong
/// records fail the test at once; intact records dropped as if torn come back as `Err`, for the caller to report.
fn check_flip(valid: &Valid, file: &File, len: usize, p: usize, mask: u8, open: bool) -> Result<(), String> {
    let mut bytes = valid.bytes[..len].to_vec();
    bytes[p] ^= mask;
    let path = file.put(&bytes);
    let what = format!("byte {p} ^ {mask:#04x} of a journal cut at {len} of {}", valid.bytes.len());
    let frame = valid.frame_of(p);
    let whole = valid.whole_records_within(len);
    let (start, end) = valid.frames[frame];
    let result = if open {
        Journal::open(&file.dir(), &cell()).map(|o| o.records)
    } else {
        journal::read(&path).map(|(_, r)| r)
    };
    if frame == 0 {
        assert_not_a_journal(&result.expect_err(&what), &path, &what);
        return Ok(());
    }
    let followed = end < len; // intact bytes of later frames come after the flipped one
    match result {
        Err(e) => assert_corrupt_at(&e, &path, frame, start, &what),
        // Only a flip in the file's last frame may read as a torn tail.
        Ok(records) if followed => {
            return Err(format!(
                "{what}: record {frame} at byte {start} is corrupt with {} intact records after it, yet the journal \
                 opened with {} records: records {frame}..={whole} were silently dropped",
                whole.saturating_sub(frame),
                records.len(),
            ));
        }
        Ok(records) => assert_eq!(records, valid.records[..frame - 1], "{what}"),
    }
    Ok(())
}

/// One byte of the header or of a record's checksum or body flipped: the header is refused, a record before the
/// last is corruption with its index and offset, the last may read as a torn tail.
#[test]
fn a_flipped_byte_outside_a_length_field_is_refused_with_its_place() {
    let valid = Valid::write();
    let file = File::new();
    let len = valid.bytes.len();
    for p in 0..len {
        let (start, _) = valid.frames[valid.frame_of(p)];
        if p < start + 4 {
            continue; // length fields: the next test
        }
        for mask in [0x01, 0x80, 0xff] {
            check_flip(&valid, &file, len, p, mask, false).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

/// One bit of a record's length field flipped. A length that grows beyond the end of the file, or beyond the largest
/// record, must not make the intact records after it read as a torn tail.
#[test]
fn a_flipped_length_field_never_drops_the_intact_records_after_it() {
    let valid = Valid::write();
    let file = File::new();
    let len = valid.bytes.len();
    let mut dropped = Vec::new();
    for &(start, _) in &valid.frames {
        for p in start..start + 4 {
            for bit in 0..8 {
                if let Err(e) = check_flip(&valid, &file, len, p, 1 << bit, false) {
                    dropped.push((p, 1u8 << bit, e));
                }
            }
        }
    }
    let Some((p, mask, first)) = dropped.first() else { return };
    // What opening does with the first such file: it cuts the intact records off for good.
    let mut bytes = valid.bytes.clone();
    bytes[*p] ^= mask;
    let path = file.put(&bytes);
    let opened = Journal::open(&file.dir(), &cell()).map(|o| (o.records.len(), o.torn_at));
    let after = std::fs::metadata(&path).map(|m| m.len()).unwrap_or(0);
    let mut per_record = std::collections::BTreeMap::<usize, usize>::new();
    for (p, _, _) in &dropped {
        *per_record.entry(valid.frame_of(*p)).or_default() += 1;
    }
    panic!(
        "{} of {} single-bit flips of a length field lose intact records as a torn tail; the first:\n{first}\n\
         Journal::open on that file gave {opened:?} (records, torn_at) and left it {after} bytes long (it was \
         {len}).\nFlips that lose records, by record: {per_record:?}",
        dropped.len(),
        valid.frames.len() * 32,
    );
}

/// Cut and flipped at once, through `Journal::open` (which cuts the file when it finds a torn tail).
#[test]
fn a_cut_and_flipped_journal_opens_or_is_refused_and_loses_no_intact_record() {
    let valid = Valid::write();
    let file = File::new();
    let mut rng = SeededRng::from_seed(0x5eed);
    for _ in 0..200 {
        let len = valid.header_end() + rng.below(valid.bytes.len() - valid.header_end() + 1);
        let p = rng.below(len);
        let mask = 1 + rng.below(255) as u8;
        // A flip in the length field of a record that is not the file's last is the case the previous test checks.
        let (start, end) = valid.frames[valid.frame_of(p)];
        if p < start + 4 && end < len {
            continue;
        }
        check_flip(&valid, &file, len, p, mask, true).unwrap_or_else(|e| panic!("{e}"));
    }
}

/// A record appended twice, or garbage appended after a valid journal: the valid records all come back.
#[test]
fn garbage_after_a_valid_journal_never_costs_a_valid_record() {
    let cell = cell();
    let valid = Valid::write();
    let file = File::new();
    let mut rng = SeededRng::from_seed(3);
    for case in 0..300 {
        let mut bytes = valid.bytes.clone();
        let tail: Vec<u8> = match case % 3 {
            0 => (0..1 + rng.below(64)).map(|_| rng.below(256) as u8).collect(),
            1 => vec![0; 1 + rng.below(64)], // a crash can leave zeros
            _ => {
                let (s, e) = valid.frames[1 + rng.below(valid.frames.len() - 1)];
                valid.bytes[s..s + rng.below(e - s)].to_vec() // a torn copy of some record
            }
        };
        if tail.is_empty() {
            continue;
        }
        bytes.extend_from_slice(&tail);
        let path = file.put(&bytes);
        let what = format!("case {case}: {} bytes appended", tail.len());
        match Journal::open(&file.dir(), &cell) {
            Ok(opened) => {
                assert_eq!(opened.records, valid.records, "{what}");
                assert_eq!(opened.torn_at, Some(valid.bytes.len() as u64), "{what}");
                assert_eq!(std::fs::metadata(&path).unwrap().len(), valid.bytes.len() as u64, "{what}");
            }
            Err(e) => assert_corrupt_at(&e, &path, valid.records.len() + 1, valid.bytes.len(), &what),
        }
    }
}
