//! The journal as an operator (`twinplan journal`) and the tests see it from outside: what it holds (records by
//! kind, episodes, the flags in force, the measured samples per (previous skill, skill)) and whether it is whole
//! (checksums, a torn tail, request ids recorded twice, records that cannot belong to its cell).
//!
//! It only reads: a torn tail is reported, not cut, and nothing is dropped.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use ipc_types::AssemblyState;
use ipc_wire::{EvalQuery, PlannerPhase};
use serde::Serialize;

use super::{Header, JOURNAL_VERSION, JournalError, Record, RequestId, read_bytes, scan};

/// What a journal holds and whether it is whole.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Inspection {
    pub path: String,
    /// The cell the header names: its parts in id order and its fingerprints (16 hex digits, as on the wire).
    pub parts: Vec<String>,
    pub cell_fingerprint: String,
    pub motion_fingerprint: String,
    pub version: u32,
    /// Intact records after the header.
    pub records: u64,
    pub evaluations: u64,
    pub timing_samples: u64,
    pub executions_not_completed: u64,
    pub flag_changes: u64,
    /// Episode boundaries: twin episodes of phase 1, physical episodes of phase 2.
    pub twin_episodes: u64,
    pub physical_episodes: u64,
    /// The flags set and not cleared, in journal order.
    pub flags_in_force: Vec<FlagInForce>,
    /// Every flag an operator set or cleared, in journal order.
    pub flag_history: Vec<FlagEvent>,
    /// Every skill the controller stopped (a protective stop), in journal order.
    pub protective_stops: Vec<ProtectiveStop>,
    /// Timing samples by (previous skill, skill), counted once per request id.
    pub samples: Vec<SampleGroup>,
    /// Completed skills whose measured time the planner did not learn, with results it found in the bridge's
    /// outbox and could not take as its own: each with its reason, in journal order.
    pub samples_rejected: u64,
    pub rejected: Vec<Rejection>,
    /// Blocks of request ids reserved, one per planner life that sent a request.
    pub request_blocks: u64,
    pub integrity: Integrity,
}

/// One measured time that was not learned.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Rejection {
    pub request_id: u64,
    pub previous: Option<String>,
    pub skill: String,
    /// `completed` for a time that failed its checks; the outcome the bridge reported for an unclaimed result.
    pub outcome: String,
    pub seconds: f64,
    /// The result was in the bridge's outbox under an id this planner did not send (not the request's record).
    pub unclaimed: bool,
    pub reason: String,
}

/// One failed-skill flag an operator set.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlagInForce {
    pub skill: String,
    pub assembled: Vec<String>,
    /// It covers `assembled` alone (`flag fail --exact-state`, or a flag of an older planner); else every state
    /// with the same key, the set being the twin's answer's when the planner applied it.
    pub exact_state: bool,
    pub reason: String,
}

/// One flag set or cleared, where the journal holds it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FlagEvent {
    /// True: set (`flag fail`); false: cleared.
    pub set: bool,
    pub skill: String,
    pub assembled: Vec<String>,
    pub exact_state: bool,
    pub reason: String,
    /// The physical episodes journalled whole before it (0: during or before the first), and the twin episodes.
    pub after_physical_episodes: u64,
    pub after_twin_episodes: u64,
}

/// One protective stop: the skill the controller stopped and the state it ran in.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProtectiveStop {
    pub skill: String,
    pub assembled: Vec<String>,
    /// The physical episode it happened in, counted from 1.
    pub episode: u64,
    pub detail: String,
}

/// The measured times of one (previous skill, skill) pair.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SampleGroup {
    /// None: the skill started an assembly (from home).
    pub previous: Option<String>,
    pub skill: String,
    pub count: u64,
    pub mean_s: f64,
    pub min_s: f64,
    pub max_s: f64,
}

/// The verdict: clean when every field below says nothing is wrong.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Integrity {
    pub clean: bool,
    /// A record whose checksum or body is bad while intact records follow it: where, and why.
    pub corrupt: Option<String>,
    /// A torn last record (a crash mid-append) at this byte offset; the planner cuts it on its next start.
    pub torn_tail_at: Option<u64>,
    /// Execution records (timing samples or executions that did not complete) beyond the first for their
    /// request id: a measured skill learned twice.
    pub samples_recorded_twice: u64,
    /// The request ids concerned, ascending.
    pub duplicate_request_ids: Vec<u64>,
    /// Evaluations of a query the journal already answered (a result is recorded once, whichever simulator
    /// answered it).
    pub evaluations_recorded_twice: u64,
    /// Records that name a part or an assembled part beyond the header's cell.
    pub records_for_another_cell: u64,
    /// The header's cell against the cell given to the inspection: None when it matches or none was given.
    pub other_cell: Option<String>,
    /// The cell given has the header's parts but other fingerprints: the planner will migrate the journal
    /// (dropping the twin's results or the measured times). Reported, not a fault.
    pub cell_changed: bool,
}

/// Inspects the journal at `path`, against `cell` when one is given. An error only when the file cannot be read or
/// has no readable header; everything else is in the verdict.
pub fn inspect(path: &Path, cell: Option<&ipc_types::Cell>) -> Result<Inspection, JournalError> {
    let scan = scan(path, &read_bytes(path)?)?;
    let header = &scan.header;
    let parts = header.parts.len();
    let name = |k: u8| header.parts.get(usize::from(k)).cloned().unwrap_or_else(|| format!("#{k}"));
    let assembled = |state: u128| -> Vec<String> { AssemblyState(state).parts().map(|p| name(p.0)).collect() };
    let beyond_parts = |state: u128, skills: &[Option<u8>]| {
        state & !AssemblyState::full(parts).0 != 0 || skills.iter().flatten().any(|k| usize::from(*k) >= parts)
    };

    let mut counts = Counts::default();
    let mut executions = BTreeSet::new();
    let mut duplicate_ids = BTreeSet::new();
    let mut evaluations = BTreeSet::new();
    let mut flags: BTreeMap<(u128, u8), (u64, bool, String)> = BTreeMap::new();
    let mut samples: BTreeMap<(Option<u8>, u8), Vec<f64>> = BTreeMap::new();
    let mut rejected = Vec::new();
    let mut flag_history = Vec::new();
    let mut protective_stops = Vec::new();
    for (index, record) in scan.records.iter().enumerate() {
        if let Some(id) = record.execution_request()
            && !executions.insert(id)
        {
            counts.recorded_twice += 1;
            duplicate_ids.insert(id);
            continue;
        }
        if let Some(answer) = record.evaluation() {
            counts.evaluations += 1;
            let (state, previous, skill, transit) = match answer.query {
                EvalQuery::Skill { state, skill } => (state, None, skill.0, false),
                EvalQuery::Transit { state, previous, skill } => (state, previous.map(|p| p.0), skill.0, true),
            };
            // Twice means the same key under the same set: an answer stands for every state with its key.
            let set = answer.interaction_set;
            if !evaluations.insert((state.masked(set).0, set.0, previous, skill, transit)) {
                counts.evaluations_twice += 1;
            }
            counts.foreign += u64::from(beyond_parts(state.0, &[previous, Some(skill)]));
            continue;
        }
        match record {
            Record::Evaluation { .. }
            | Record::KeyedEvaluation { .. }
            | Record::KeyedEvaluationWithClearance { .. } => {}
            Record::Timing { state, last, skill, seconds, .. } => {
                counts.timings += 1;
                let last = last.map(|p| p.0);
                counts.foreign += u64::from(beyond_parts(state.0, &[last, Some(skill.0)]));
                samples.entry((last, skill.0)).or_default().push(*seconds);
            }
            Record::ExecutionEnded { state, last, skill, outcome, detail, .. } => {
                counts.ended += 1;
                if *outcome == ipc_types::ExecOutcome::ProtectiveStop {
                    protective_stops.push(ProtectiveStop {
                        skill: name(skill.0),
                        assembled: assembled(state.0),
                        episode: counts.physical_episodes + 1,
                        detail: detail.clone(),
                    });
                }
                counts.foreign += u64::from(beyond_parts(state.0, &[last.map(|p| p.0), Some(skill.0)]));
            }
            Record::Flag { .. } | Record::ScopedFlag { .. } => {
                let Some((change, reason)) = record.flag_change() else { continue };
                let (state, skill) = (change.state.0, change.skill.0);
                counts.flags += 1;
                counts.foreign += u64::from(beyond_parts(state, &[Some(skill)]));
                flag_history.push(FlagEvent {
                    set: change.set,
                    skill: name(skill),
                    assembled: assembled(state),
                    exact_state: change.exact_state,
                    reason: reason.to_string(),
                    after_physical_episodes: counts.physical_episodes,
                    after_twin_episodes: counts.twin_episodes,
                });
                if change.set {
                    flags.insert((state, skill), (index as u64, change.exact_state, reason.to_string()));
                } else {
                    flags.remove(&(state, skill));
                }
            }
            Record::EpisodeEnd { phase: PlannerPhase::Twin, .. } => counts.twin_episodes += 1,
            Record::EpisodeEnd { .. } => counts.physical_episodes += 1,
            Record::RequestBlock { .. } => counts.blocks += 1,
            // Where the run's summary and the status show them; the verdict on the journal does not depend on them.
            Record::SupplyChange { .. } | Record::PartArrival { .. } => {}
            Record::RejectedSample { request_id, state, last, skill, seconds, reason } => {
                counts.foreign += u64::from(beyond_parts(state.0, &[last.map(|p| p.0), Some(skill.0)]));
                rejected.push(Rejection {
                    request_id: request_id.0,
                    previous: last.map(|p| name(p.0)),
                    skill: name(skill.0),
                    outcome: ipc_types::ExecOutcome::Completed.name().to_string(),
                    seconds: *seconds,
                    unclaimed: false,
                    reason: reason.clone(),
                });
            }
            Record::UnclaimedResult { request_id, last, skill, outcome, seconds, reason, .. } => {
                rejected.push(Rejection {
                    request_id: request_id.0,
                    previous: last.map(|p| name(p.0)),
                    skill: name(skill.0),
                    outcome: outcome.name().to_string(),
                    seconds: *seconds,
                    unclaimed: true,
                    reason: reason.clone(),
                });
            }
        }
    }

    let mut in_force: Vec<(u64, FlagInForce)> = flags
        .into_iter()
        .map(|((state, skill), (at, exact_state, reason))| {
            (at, FlagInForce { skill: name(skill), assembled: assembled(state), exact_state, reason })
        })
        .collect();
    in_force.sort_by_key(|(at, _)| *at);
    let samples = samples
        .into_iter()
        .map(|((previous, skill), times)| {
            let count = times.len() as u64;
            let mean_s = times.iter().sum::<f64>() / times.len() as f64;
            let min_s = times.iter().copied().fold(f64::INFINITY, f64::min);
            let max_s = times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            SampleGroup { previous: previous.map(name), skill: name(skill), count, mean_s, min_s, max_s }
        })
        .collect();

    let (other_cell, cell_changed) = match cell {
        None => (None, false),
        Some(cell) => compare(header, cell),
    };
    let mut integrity = Integrity {
        clean: false,
        corrupt: scan.corrupt.as_ref().map(ToString::to_string),
        torn_tail_at: scan.torn_at,
        samples_recorded_twice: counts.recorded_twice,
        duplicate_request_ids: duplicate_ids.into_iter().map(|id: RequestId| id.0).collect(),
        evaluations_recorded_twice: counts.evaluations_twice,
        records_for_another_cell: counts.foreign,
        other_cell,
        cell_changed,
    };
    integrity.clean = header.version == JOURNAL_VERSION
        && integrity.corrupt.is_none()
        && integrity.torn_tail_at.is_none()
        && integrity.samples_recorded_twice == 0
        && integrity.evaluations_recorded_twice == 0
        && integrity.records_for_another_cell == 0
        && integrity.other_cell.is_none();
    Ok(Inspection {
        path: path.display().to_string(),
        parts: header.parts.clone(),
        cell_fingerprint: short_hex(&header.cell_fingerprint),
        motion_fingerprint: short_hex(&header.motion_fingerprint),
        version: header.version,
        records: scan.records.len() as u64,
        evaluations: counts.evaluations,
        timing_samples: counts.timings,
        executions_not_completed: counts.ended,
        flag_changes: counts.flags,
        twin_episodes: counts.twin_episodes,
        physical_episodes: counts.physical_episodes,
        flags_in_force: in_force.into_iter().map(|(_, f)| f).collect(),
        flag_history,
        protective_stops,
        samples,
        samples_rejected: rejected.len() as u64,
        rejected,
        request_blocks: counts.blocks,
        integrity,
    })
}

#[derive(Debug, Default)]
struct Counts {
    evaluations: u64,
    evaluations_twice: u64,
    timings: u64,
    ended: u64,
    flags: u64,
    twin_episodes: u64,
    physical_episodes: u64,
    recorded_twice: u64,
    foreign: u64,
    blocks: u64,
}

/// Whether the header names `cell`: another cell's parts, or the same parts under changed fingerprints.
fn compare(header: &Header, cell: &ipc_types::Cell) -> (Option<String>, bool) {
    let expected = Header::of(cell);
    if header.parts != expected.parts {
        let why = format!(
            "the journal belongs to another cell (parts {}; cell {} has {})",
            header.parts.join(", "),
            cell.name,
            expected.parts.join(", ")
        );
        return (Some(why), false);
    }
    let changed = header.cell_fingerprint != expected.cell_fingerprint
        || header.motion_fingerprint != expected.motion_fingerprint;
    (None, changed)
}

fn short_hex(fingerprint: &[u8; 32]) -> String {
    ipc_types::cell::Fingerprint(*fingerprint).hex16()
}

#[cfg(test)]
mod tests {
    use super::super::{FILE_NAME, Journal};
    use super::*;
    use ipc_types::{AssemblyState, PartId};
    use std::io::Write;

    fn cell() -> ipc_types::Cell {
        ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
    }

    fn timing(request_id: u64, seconds: f64) -> Record {
        Record::Timing {
            request_id: RequestId(request_id),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(3),
            seconds,
        }
    }

    #[test]
    fn a_journal_the_planner_wrote_is_clean_and_counted() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut journal = Journal::open(dir.path(), &cell()).expect("new journal").journal;
        for r in [
            timing(1, 4.0),
            timing(2, 5.0),
            Record::Flag { state: AssemblyState(1), skill: PartId(6), set: true, reason: "finger hit the peg".into() },
            Record::Flag { state: AssemblyState(0), skill: PartId(2), set: true, reason: "x".into() },
            Record::ScopedFlag {
                state: AssemblyState(0),
                skill: PartId(2),
                set: false,
                exact_state: false,
                reason: String::new(),
            },
            Record::EpisodeEnd { phase: PlannerPhase::Twin, episode: 1 },
            Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: 1 },
        ] {
            assert_eq!(journal.append(&r).expect("append"), super::super::Appended::Written);
        }
        let seen = inspect(&dir.path().join(FILE_NAME), Some(&cell())).expect("inspect");
        assert!(seen.integrity.clean, "{:?}", seen.integrity);
        assert_eq!((seen.records, seen.timing_samples, seen.flag_changes), (7, 2, 3));
        assert_eq!((seen.twin_episodes, seen.physical_episodes), (1, 1));
        assert_eq!(seen.flags_in_force.len(), 1);
        assert_eq!(seen.flags_in_force[0].skill, cell().parts[6].name);
        assert!(seen.flags_in_force[0].exact_state, "an older planner's flag covers its state alone");
        assert_eq!(seen.samples.len(), 1);
        let group = &seen.samples[0];
        assert_eq!((group.count, group.mean_s, group.min_s, group.max_s), (2, 4.5, 4.0, 5.0));
        assert_eq!(group.previous.as_deref(), Some(cell().parts[0].name.as_str()));
    }

    #[test]
    fn the_journal_refuses_a_second_sample_for_a_request_and_an_old_journal_with_one_is_not_clean() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut journal = Journal::open(dir.path(), &cell()).expect("new journal").journal;
        assert_eq!(journal.append(&timing(7, 4.0)).expect("append"), super::super::Appended::Written);
        let ended = Record::ExecutionEnded {
            request_id: RequestId(7),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(3),
            outcome: ipc_types::ExecOutcome::ConnectionLost,
            detail: String::new(),
        };
        for again in [timing(7, 4.0), ended] {
            assert_eq!(journal.append(&again).expect("append"), super::super::Appended::AlreadyHeld);
        }
        assert_eq!(journal.len(), 1);
        drop(journal);
        assert!(Journal::open(dir.path(), &cell()).expect("reopen").journal.holds_execution(RequestId(7)));

        // A journal written before the refusal existed: the same frame twice, appended by hand.
        let path = dir.path().join(FILE_NAME);
        let mut frame = Vec::new();
        super::super::frame(&mut frame, &super::super::encode(&timing(7, 4.0)));
        std::fs::OpenOptions::new().append(true).open(&path).and_then(|mut f| f.write_all(&frame)).expect("append");
        let seen = inspect(&path, None).expect("inspect");
        assert!(!seen.integrity.clean);
        assert_eq!(seen.integrity.samples_recorded_twice, 1);
        assert_eq!(seen.integrity.duplicate_request_ids, vec![7]);
        assert_eq!(seen.samples[0].count, 1, "a duplicate is not counted as a sample");
    }

    #[test]
    fn a_torn_tail_foreign_records_and_another_cell_are_each_named() {
        let dir = tempfile::tempdir().expect("temp dir");
        let mut journal = Journal::open(dir.path(), &cell()).expect("new journal").journal;
        let parts = cell().parts.len() as u8;
        journal
            .append(&Record::Timing {
                request_id: RequestId(1),
                state: AssemblyState(1),
                last: None,
                skill: PartId(parts),
                seconds: 1.0,
            })
            .expect("a");
        journal.append(&timing(2, 1.0)).expect("append");
        drop(journal);
        let path = dir.path().join(FILE_NAME);
        let full = std::fs::metadata(&path).expect("size").len();
        std::fs::OpenOptions::new().write(true).open(&path).and_then(|f| f.set_len(full - 2)).expect("tear");
        let mut other = cell();
        other.parts.pop();
        let seen = inspect(&path, Some(&other)).expect("inspect");
        assert_eq!(seen.integrity.records_for_another_cell, 1);
        assert!(seen.integrity.torn_tail_at.is_some());
        assert!(seen.integrity.other_cell.as_deref().is_some_and(|w| w.contains("another cell")));
        assert!(!seen.integrity.clean);
        assert_eq!(std::fs::metadata(&path).expect("size").len(), full - 2, "inspecting cuts nothing");
    }
}
