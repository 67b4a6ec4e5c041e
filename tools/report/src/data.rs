//! What a data folder holds, read once: the planner's journal (every twin answer, episode boundary and measured
//! time, every operator's flag and every skill that did not complete on the robot) and `phase2.jsonl` (one line per
//! physical episode), and what the report derives from them. Measured times go through the planner's own timing
//! cache, so that the page's times are the planner's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use ipc_types::{AssemblyState, Cell, Evidence, ExecOutcome, Outcome, PartId};
use ipc_wire::{EvalQuery, PlannerPhase};
use planner::TimingCache;
use planner_daemon::journal::{self, Header, Record};
use planner_daemon::{PHASE2_LOG, Phase2Line};

use super::ReportError;

/// One evaluation as the journal recorded it (the first answer to a query, which is the one the planner learned).
#[derive(Debug, Clone)]
pub struct Answer {
    pub query: EvalQuery,
    /// The parts the answer depends on (`AssemblyState::EVERY_PART`: its state alone).
    pub interaction_set: AssemblyState,
    pub outcome: Outcome,
    pub evidence: Evidence,
    pub sim_time_s: f64,
}

/// The twin's map as it grew: after each episode boundary, how many evaluations and infeasible answers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Progress {
    pub twin_episode: u64,
    pub evaluations: u64,
    pub infeasible: u64,
}

/// An ordered step key of the timing model: (state, last skill, skill), as the planner keys its measured means.
pub type StepKey = (AssemblyState, Option<PartId>, PartId);

/// One measured time the planner learned (the journal's timing record), and the physical episode it came in.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Sample {
    pub episode: u64,
    pub step: StepKey,
    pub seconds: f64,
}

/// Something that happened on the robot's side, in journal order, with the physical episode it happened in (a flag
/// set between two episodes belongs to the next: it is the one it changes).
#[derive(Debug, Clone, PartialEq)]
pub enum RobotEvent {
    /// An operator raised (`set`) or cleared a flag on a skill, for `state`'s key or (`exact_state`) `state` alone.
    Flag { episode: u64, state: AssemblyState, skill: PartId, set: bool, exact_state: bool, reason: String },
    /// A skill sent to the robot did not complete: a protective stop, a timeout, a lost connection...
    Failure { episode: u64, state: AssemblyState, skill: PartId, outcome: ExecOutcome, detail: String },
}

impl RobotEvent {
    pub fn episode(&self) -> u64 {
        match self {
            RobotEvent::Flag { episode, .. } | RobotEvent::Failure { episode, .. } => *episode,
        }
    }
}

#[derive(Debug)]
pub struct RunData {
    pub dir: PathBuf,
    pub header: Header,
    pub records: usize,
    /// Every distinct query in journal order.
    pub answers: Vec<Answer>,
    pub skills: BTreeMap<(AssemblyState, PartId), usize>,
    pub transits: BTreeMap<(AssemblyState, Option<PartId>, PartId), usize>,
    pub progress: Vec<Progress>,
    pub phase1_episodes: u64,
    pub phase2: Vec<Phase2Line>,
    /// Every measured time the planner learned, in journal order.
    pub samples: Vec<Sample>,
    /// Flags and failures on the robot, in journal order.
    pub robot_events: Vec<RobotEvent>,
}

/// The motion fingerprint the report's timing caches are kept under: one journal holds one cell's measurements.
const MOTION: u64 = 0;

impl RunData {
    pub fn skill(&self, state: AssemblyState, skill: PartId) -> Option<&Answer> {
        self.skills.get(&(state, skill)).and_then(|&i| self.answers.get(i))
    }

    pub fn transit(&self, state: AssemblyState, last: Option<PartId>, skill: PartId) -> Option<&Answer> {
        self.transits.get(&(state, last, skill)).and_then(|&i| self.answers.get(i))
    }

    /// The planner's measured means after the first `episodes` physical episodes (all: `u64::MAX`): the journal's
    /// timing records in their order into the planner's own timing cache, so that every time the page shows is the
    /// one `run`, `plan` and the planner's status give.
    pub fn timings(&self, episodes: u64) -> TimingCache {
        let mut cache = TimingCache::default();
        for s in self.samples.iter().filter(|s| s.episode <= episodes) {
            let (state, last, skill) = s.step;
            cache.record(MOTION, state, last, skill, s.seconds);
        }
        cache
    }

    /// The plan of the last physical episode, and the first's.
    pub fn plans(&self) -> (Option<Vec<PartId>>, Option<Vec<PartId>>) {
        let plan = |l: &Phase2Line| l.plan.iter().map(|&k| PartId(k)).collect::<Vec<_>>();
        (self.phase2.last().map(plan), self.phase2.first().map(plan))
    }
}

/// The mean measured time of one step in a cache of [`RunData::timings`].
pub fn mean(cache: &TimingCache, step: StepKey) -> Option<f64> {
    cache.mean(MOTION, step.0, step.1, step.2)
}

/// An order's expected time from the measured means, when every step of it was measured: its completion time, each
/// skill waiting for its part (`supply`), what the planner's `plan_expected_time_s` is (without supply lines, the
/// sum of the means).
pub fn expected_time(cache: &TimingCache, order: &[PartId], supply: &planner::Supply) -> Option<f64> {
    let mut at = planner::EtState::START;
    let mut total = 0.0;
    for &k in order {
        total = supply.after(total, k, mean(cache, (at.state, at.last, k))?);
        at = at.after(k);
    }
    (!order.is_empty()).then_some(total)
}

/// Reads the data folder `dir`; every error says which file and why.
pub fn read(dir: &Path) -> Result<RunData, ReportError> {
    match std::fs::metadata(dir) {
        Ok(m) if m.is_dir() => {}
        Ok(_) => return Err(ReportError::Data(format!("--data {}: not a folder", dir.display()))),
        Err(e) => return Err(ReportError::Data(format!("--data {}: {e}", dir.display()))),
    }
    let path = dir.join(journal::FILE_NAME);
    if !path.exists() {
        return Err(ReportError::Data(format!(
            "--data {}: there is no {} in it, so it is not a twinplan data folder (give the folder of `twinplan run \
             --data` or `twinplan planner --data`)",
            dir.display(),
            journal::FILE_NAME
        )));
    }
    let (header, records) = journal::read(&path).map_err(|e| ReportError::Data(e.to_string()))?;
    let phase2 = read_phase2(&dir.join(PHASE2_LOG))?;

    let mut answers = Vec::new();
    let mut skills = BTreeMap::new();
    let mut transits = BTreeMap::new();
    let mut progress = Vec::new();
    let (mut evaluations, mut infeasible, mut phase1_episodes) = (0u64, 0u64, 0u64);
    let (mut samples, mut robot_events) = (Vec::new(), Vec::new());
    // The physical episode under way: one after the last that ended.
    let mut episode = 1u64;
    // A request's second execution record (a journal written before the journal refused them) was not learned.
    let mut executed = std::collections::BTreeSet::new();
    for record in &records {
        if let Some((change, reason)) = record.flag_change() {
            robot_events.push(RobotEvent::Flag {
                episode,
                state: change.state,
                skill: change.skill,
                set: change.set,
                exact_state: change.exact_state,
                reason: reason.to_string(),
            });
            continue;
        }
        match record {
            Record::Evaluation { .. }
            | Record::KeyedEvaluation { .. }
            | Record::KeyedEvaluationWithClearance { .. } => {
                let Some(answer) = record.evaluation() else { continue };
                let (query, outcome, evidence) = (&answer.query, &answer.outcome, answer.evidence);
                let index = answers.len();
                let fresh = match *query {
                    EvalQuery::Skill { state, skill } => first(&mut skills, (state, skill), index),
                    EvalQuery::Transit { state, previous, skill } => {
                        first(&mut transits, (state, previous, skill), index)
                    }
                };
                if fresh {
                    evaluations += 1;
                    infeasible += u64::from(!outcome.is_success());
                    answers.push(Answer {
                        query: *query,
                        interaction_set: answer.interaction_set,
                        outcome: *outcome,
                        evidence: evidence.clone(),
                        sim_time_s: answer.sim_time_s,
                    });
                }
            }
            Record::EpisodeEnd { phase: PlannerPhase::Twin, episode } => {
                phase1_episodes = phase1_episodes.max(*episode);
                progress.push(Progress { twin_episode: *episode, evaluations, infeasible });
            }
            Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: ended } => {
                // Phase 2's twin episodes run beside the robot's; the log says how many had run at each.
                let at = usize::try_from(*ended).ok().and_then(|e| e.checked_sub(1)).and_then(|i| phase2.get(i));
                if let Some(line) = at {
                    progress.push(Progress { twin_episode: line.twin_episodes, evaluations, infeasible });
                }
                episode = ended.saturating_add(1);
            }
            Record::RejectedSample { request_id, .. } => {
                executed.insert(*request_id);
            }
            Record::Timing { request_id, .. } | Record::ExecutionEnded { request_id, .. }
                if !executed.insert(*request_id) => {}
            Record::Timing { state, last, skill, seconds, .. } => {
                samples.push(Sample { episode, step: (*state, *last, *skill), seconds: *seconds });
            }
            Record::ExecutionEnded { state, skill, outcome, detail, .. } if *outcome != ExecOutcome::Completed => {
                robot_events.push(RobotEvent::Failure {
                    episode,
                    state: *state,
                    skill: *skill,
                    outcome: *outcome,
                    detail: detail.clone(),
                });
            }
            _ => {}
        }
    }
    Ok(RunData {
        dir: dir.to_path_buf(),
        header,
        records: records.len(),
        answers,
        skills,
        transits,
        progress,
        phase1_episodes,
        phase2,
        samples,
        robot_events,
    })
}

/// Records `index` under `key` unless the key has one already; whether it was the first.
fn first<K: Ord>(map: &mut BTreeMap<K, usize>, key: K, index: usize) -> bool {
    match map.entry(key) {
        std::collections::btree_map::Entry::Vacant(v) => {
            v.insert(index);
            true
        }
        std::collections::btree_map::Entry::Occupied(_) => false,
    }
}

fn read_phase2(path: &Path) -> Result<Vec<Phase2Line>, ReportError> {
    let text = match std::fs::read_to_string(path) {
        Ok(t) => t,
        // Phase 1 alone (`twinplan planner --episodes 0`) writes no such file: a report without physical episodes.
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(source) => return Err(ReportError::Read { path: path.display().to_string(), source }),
    };
    text.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| {
            serde_json::from_str(l).map_err(|source| ReportError::Line {
                path: path.display().to_string(),
                line: i + 1,
                source,
            })
        })
        .collect()
}

/// Whether the journal was written for `cell`: the same parts and the same physics (evidence is only true of the
/// cell that produced it).
pub fn check_cell(data: &RunData, cell: &Cell, origin: &str) -> Result<(), ReportError> {
    let names: Vec<String> = cell.parts.iter().map(|p| p.name.clone()).collect();
    let path = data.dir.join(journal::FILE_NAME);
    if data.header.parts != names {
        return Err(ReportError::Data(format!(
            "{} belongs to another cell than {origin} (its parts: {}); give the run's cell with --cell",
            path.display(),
            data.header.parts.join(", ")
        )));
    }
    if data.header.cell_fingerprint != cell.fingerprint.0 {
        let written = ipc_types::cell::Fingerprint(data.header.cell_fingerprint);
        return Err(ReportError::Data(format!(
            "{} was written for cell fingerprint {written}, {origin} has {}: the cell changed since the run; give \
             the run's cell with --cell",
            path.display(),
            cell.fingerprint
        )));
    }
    Ok(())
}
