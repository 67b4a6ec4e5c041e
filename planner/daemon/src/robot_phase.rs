//! The physical episodes on the robot through the bridge, the twin learning beside them: each episode's plan,
//! what changed it and why, its line of `phase2.jsonl`, and the status operators read.

use std::path::PathBuf;

use ipc_services::open;
use ipc_types::trajectory::NominalTimes;
use ipc_types::{AssemblyState, Cell, PartId};
use ipc_wire::{PlannerPhase, PlannerStatus};
use planner::learning::{CellKey, LearningState};
use planner::nominal::{assembly_time_bound, twin_duration_prior};
use planner::params::Hyperparameters;
use planner::rng::RunSeeds;
use planner::session::{Session, Strategy, Variant};
use planner::supply::Supply;

use crate::bridge_robot::{BridgeRobot, Past};
use crate::ipc_twin::IpcTwin;
use crate::journal::Record;
use crate::operators::OperatorDesk;
use crate::status_board::StatusBoard;
use crate::twin_phase::journalled_episodes;
use crate::twin_phase::{Listeners, TwinEpisodeEnd};
use crate::{
    DaemonError, PHASE2_LOG, Phase2Report, PlannerEnd, PlannerOptions, PlannerReport, ResetMode, journal, operators,
    parts_text, plan_text, status_of, unless_terminated,
};

/// One line of `phase2.jsonl`: a physical episode as the report and `twinplan run` read it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Phase2Line {
    pub episode: u64,
    pub twin_episodes: u64,
    pub physical: planner::agents::PhysicalEpisode,
    /// The greedy plan after the episode, by part id.
    pub plan: Vec<u8>,
    /// When the episode ended (wall clock, milliseconds since the Unix epoch): for operators and stall figures.
    #[serde(default)]
    pub finished_unix_ms: u64,
    /// Wall seconds of the episode not spent waiting for the robot: choosing and planning between its skills, the
    /// twin's episodes beside it and the review after it; what the robot waited for. None in lines of a planner
    /// that did not measure it.
    #[serde(default)]
    pub planning_s: Option<f64>,
    /// No complete plan is faster than this under the learner's estimate after the episode (the plan's own time
    /// when proven); None where the learner has no such bound (the paper's agents, older lines).
    #[serde(default)]
    pub plan_lower_bound_s: Option<f64>,
    /// Whether the plan is proven the fastest under the learner's estimate after the episode.
    #[serde(default)]
    pub plan_proven: bool,
    /// The plan's own time under that estimate (what `plan_lower_bound_s` bounds); None as above.
    #[serde(default)]
    pub plan_estimated_s: Option<f64>,
    /// `available_at = "learned"`: the arrival the episode was planned for, part by part (empty without).
    #[serde(default)]
    pub assumed_arrivals: Vec<crate::learned_arrivals::Assumed>,
}

impl Phase2Line {
    /// How far above the fastest complete plan the plan can be at most under the learner's estimate, percent (0
    /// when proven); None without a bound.
    pub fn plan_gap_pct(&self) -> Option<f64> {
        let (lower_bound_s, estimated_s) = (self.plan_lower_bound_s?, self.plan_estimated_s?);
        Some(ipc_wire::PlanBound { lower_bound_s, estimated_s, proven: self.plan_proven }.gap_pct())
    }
}

/// Phase 1 by the strategy's rule for the paper's system (up to the first valid sequence), then `episodes`
/// physical episodes through the bridge with the twin learning in parallel. Start-up replays everything the
/// journal holds through the same [`Session`], so the state after a restart is the one before it.
pub(super) fn with_robot(
    cell: &Cell,
    options: &PlannerOptions,
    records: Vec<Record>,
    twin: &mut IpcTwin,
    journal: journal::SharedJournal,
    robot_node: open::Node,
    board: &StatusBoard,
) -> Result<PlannerReport, DaemonError> {
    let seeds = RunSeeds::of(options.seed, 0);
    // The twin's estimate, from the cell alone: the controller's own timing is what the robot measures.
    let nominal = NominalTimes::new(cell);
    let mut params = options.params;
    params.mistake_weight = Hyperparameters::for_assembly_time(assembly_time_bound(&nominal)).mistake_weight;
    let mut ls = LearningState::new(CellKey::of(cell), params, seeds.learning).with_supply(Supply::of(cell));
    let prior = (options.strategy == Strategy::Model).then(|| twin_duration_prior(&nominal));
    let mut session = Session::new(options.strategy, Variant::PretrainedParallel, &params, options.model, prior);
    let phase2_before = journalled_episodes(&records, PlannerPhase::Robot);
    let journalled = journalled_episodes(&records, PlannerPhase::Twin);
    let mut ends = TwinEpisodeEnd { cell, journalled, ended: 0, sequence: 0 };
    let past = Past::from_journal(&records);
    let journalled_arrivals = crate::learned_arrivals::arrivals_by_episode(&records);
    let mut learned = crate::learned_arrivals::LearnedArrivals::of(cell);
    let flag_notes = operators::notes_from_journal(&records);
    // The journal's records are all in `past` and the caches now: holding them for the run would grow with it.
    drop(records);
    tracing::info!(
        executions = past.len(),
        physical_episodes = phase2_before,
        strategy = options.strategy.name(),
        "replaying the journal"
    );
    let desk = OperatorDesk::new(&robot_node, cell, board.clone())?;
    let mut robot = BridgeRobot::new(robot_node, cell, journal, past, options.exec_timeout, desk)?;
    robot.operators.notes = flag_notes;
    // `twin_episodes`: those that ended whole (a termination in phase 1 cuts one short, which the learning's counter
    // counts from its start).
    let report = |end, twin_episodes, ls: LearningState, twin: &IpcTwin, phase2| PlannerReport {
        end,
        twin_episodes,
        journal_records: twin.journal_len(),
        stats: twin.stats,
        torn_record_dropped: false,
        changed_cell: None,
        state: ls,
        phase2,
    };

    let mut listeners = Listeners::Operators(&mut robot);
    let phase1 = session.phase1(&mut ls, twin, options.phase1_max_episodes, |ls, twin, episode| {
        ends.record(ls, twin, &mut listeners, episode.valid)
    });
    let Some(phase1) = unless_terminated(phase1)? else {
        return Ok(report(PlannerEnd::TerminationRequested, ends.ended, ls, twin, None));
    };
    if !phase1.ready {
        tracing::warn!(episodes = ls.counters.twin_episodes, "phase 1 found no valid sequence: nothing for the robot");
        return Ok(report(PlannerEnd::NoValidSequence, ls.counters.twin_episodes, ls, twin, None));
    }

    // Phase 2 starts against a connected bridge, after taking in what it still holds.
    if unless_terminated(robot.start(&ls).map_err(DaemonError::from))?.is_none() {
        return Ok(report(PlannerEnd::TerminationRequested, ls.counters.twin_episodes, ls, twin, None));
    }
    let phase1_episodes = ls.counters.twin_episodes;
    let log_path = options.data.join(PHASE2_LOG);
    let mut log = Phase2Log::open(&log_path)?;
    let mut plan = Vec::new();
    let mut end = PlannerEnd::Phase2Done;
    let mut empty_episodes = 0u64;
    let mut assumed_arrivals = Vec::new();
    let mut sequence = ends.sequence + 1;
    board.counts(&status_of(cell, &ls, twin, sequence, PlannerPhase::Robot, true), String::new);
    for e in 1..=options.episodes {
        ipc_services::supervision::alive();
        robot.episode = e;
        board.episode_starts(e);
        let flags_before: std::collections::BTreeSet<_> = ls.flags.iter().collect();
        let stops_before = robot.stops.len();
        let (sent_before, replaying_before) = (robot.stats.sent, robot.replaying());
        let (started, on_robot_before) = (std::time::Instant::now(), robot.on_robot);
        if learned.any() {
            let (arrivals, assumed) = learned.supply();
            for a in &assumed {
                let part = cell.parts.get(a.part.index()).map_or("?", |p| p.name.as_str());
                if a.measured == 0 {
                    tracing::info!(
                        episode = e,
                        part,
                        arrival_s = a.arrival_s,
                        "no measured arrival of the part yet: planning for the cell's available_at"
                    );
                } else {
                    tracing::info!(
                        episode = e,
                        part,
                        arrival_s = a.arrival_s,
                        measured = a.measured,
                        "planning for the part's learned arrival (the mean of its measured ones)"
                    );
                }
            }
            ls.supply = Supply::new(arrivals.clone());
            robot.plan_supply(arrivals);
            assumed_arrivals = assumed;
        }
        let Some(step) = unless_terminated(session.physical(&mut ls, twin, &mut robot, e))? else {
            end = PlannerEnd::TerminationRequested;
            break;
        };
        let planning_s = started.elapsed().saturating_sub(robot.on_robot - on_robot_before).as_secs_f64();
        for past in robot.diverged.drain(..) {
            if let planner::physical::Execution::Completed { duration_s } = past.execution {
                ls.timings.record(ls.cell.motion_fingerprint, past.state, past.last, past.skill, duration_s);
            }
        }
        plan = step.plan.clone();
        // This assembly's measured arrivals count from the next on: the journal's (a replay, or the part of it
        // before a restart) and this life's.
        let index = usize::try_from(e - 1).unwrap_or(usize::MAX);
        learned.add(journalled_arrivals.get(index).into_iter().flatten().copied());
        learned.add(robot.measured.drain(..));
        if e > phase2_before {
            twin.journal(&Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: e })?;
        }
        log.append(&Phase2Line {
            episode: e,
            twin_episodes: ls.counters.twin_episodes,
            physical: step.episode.clone(),
            plan: step.plan.iter().map(|k| k.0).collect(),
            finished_unix_ms: std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .map_or(0, |d| d.as_millis() as u64),
            planning_s: Some(planning_s),
            plan_lower_bound_s: step.review.as_ref().and_then(|r| r.lower_bound_s),
            plan_proven: step.review.as_ref().is_some_and(|r| r.proven),
            plan_estimated_s: step.review.as_ref().and_then(|r| r.estimated_s),
            assumed_arrivals: std::mem::take(&mut assumed_arrivals),
        })?;
        if step.episode.steps.is_empty() {
            empty_episodes += 1;
            tracing::warn!(
                episode = e,
                no_plan = step.episode.no_plan,
                "physical episode executed nothing: the robot got no skill"
            );
        }
        if step.episode.no_plan {
            if session.next_proof().is_none_or(|p| p.none_exists) {
                tracing::error!(
                    episode = e,
                    "no complete plan: the twin's answers and the flags leave no order that assembles every part"
                );
            } else {
                tracing::error!(
                    episode = e,
                    "no complete plan found within the search's limits (that none exists is not proven): \
                     `twinplan optimum` searches longer"
                );
            }
            end = PlannerEnd::NoCompletePlan;
            break;
        }
        sequence += 1;
        let why = || {
            let flags_after: std::collections::BTreeSet<_> = ls.flags.iter().collect();
            plan_change_why(cell, e, &robot.stops[stops_before..], &flags_before, &flags_after)
        };
        board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::Robot), why);
        tracing::info!(
            episode = e,
            completed = step.episode.completed,
            time_s = step.episode.total_time_s,
            planning_s,
            replayed = robot.replaying(),
            plan = %plan_text(cell, &plan),
            "physical episode done"
        );
        robot.operators.plan = plan_times(&ls, &plan);
        robot.operators.plan_proof = step.review.as_ref().and_then(|r| {
            let (lower_bound_s, estimated_s) = (r.lower_bound_s?, r.estimated_s?);
            Some(ipc_wire::PlanBound { lower_bound_s, estimated_s, proven: r.proven })
        });
        // The product comes off before the next assembly; after a restart, the episode the planner was in when it
        // stopped waits too (the operator cannot know the planner caught up).
        let ran_live = robot.stats.sent > sent_before || (replaying_before && !robot.replaying());
        if options.reset == ResetMode::Operator && ran_live && e < options.episodes {
            board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::WaitingForReset), String::new);
            if unless_terminated(robot.wait_for_reset(&ls).map_err(DaemonError::from))?.is_none() {
                end = PlannerEnd::TerminationRequested;
                break;
            }
        }
    }
    let plan_expected_time_s = expected_time(&ls, &plan);
    sequence += 1;
    board.counts(&plan_status(cell, &ls, twin, sequence, &plan, PlannerPhase::Finished), String::new);
    let phase2 = Phase2Report {
        phase1_episodes,
        flags: ls.flags.iter().collect(),
        episodes: ls.counters.physical_episodes,
        plan,
        plan_expected_time_s,
        empty_episodes,
        robot: robot.stats,
    };
    tracing::info!(end = end.name(), episodes = phase2.episodes, "planner done");
    Ok(report(end, ls.counters.twin_episodes, ls, twin, Some(phase2)))
}

/// `phase2.jsonl`, appended a line per physical episode; a restart skips the lines it already has.
struct Phase2Log {
    path: PathBuf,
    lines: u64,
}

impl Phase2Log {
    fn open(path: &std::path::Path) -> Result<Phase2Log, DaemonError> {
        let lines = match std::fs::read_to_string(path) {
            Ok(text) => text.lines().count() as u64,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => 0,
            Err(source) => return Err(DaemonError::Io { path: path.to_path_buf(), source }),
        };
        Ok(Phase2Log { path: path.to_path_buf(), lines })
    }

    fn append(&mut self, line: &Phase2Line) -> Result<(), DaemonError> {
        use std::io::Write;
        if line.episode <= self.lines {
            return Ok(());
        }
        let io = |source| DaemonError::Io { path: self.path.clone(), source };
        let text = serde_json::to_string(line).map_err(|e| io(std::io::Error::other(e)))?;
        let mut file = std::fs::OpenOptions::new().create(true).append(true).open(&self.path).map_err(io)?;
        writeln!(file, "{text}").map_err(io)?;
        self.lines = line.episode;
        Ok(())
    }
}

/// Each step of `plan` with its measured mean, where there is one.
fn plan_times(ls: &LearningState, plan: &[PartId]) -> Vec<(PartId, Option<f64>)> {
    let mut at = planner::tables::EtState::START;
    plan.iter()
        .map(|&k| {
            let t = ls.timings.get(ls.cell.motion_fingerprint, at.state, at.last, k).map(|w| w.mean);
            at = at.after(k);
            (k, t)
        })
        .collect()
}

/// The plan's expected time from the measured means, if every step of it was measured: its completion time, the
/// waits for parts included.
fn expected_time(ls: &LearningState, plan: &[PartId]) -> Option<f64> {
    let mut at = planner::tables::EtState::START;
    let mut total = 0.0;
    for &k in plan {
        let mean = ls.timings.get(ls.cell.motion_fingerprint, at.state, at.last, k)?.mean;
        total = ls.supply.after(total, k, mean);
        at = at.after(k);
    }
    (!plan.is_empty()).then_some(total)
}

/// Why the plan changed after physical episode `episode`, in words: a protective stop in it, the flags it brought,
/// or the times it measured.
fn plan_change_why(
    cell: &Cell,
    episode: u64,
    stops: &[(AssemblyState, PartId)],
    flags_before: &std::collections::BTreeSet<(AssemblyState, PartId)>,
    flags_after: &std::collections::BTreeSet<(AssemblyState, PartId)>,
) -> String {
    let name = |k: PartId| cell.parts.get(k.index()).map_or("?", |p| p.name.as_str());
    if let Some((state, skill)) = stops.first() {
        return format!(
            "episode {episode}: protective stop of {} with {} assembled",
            name(*skill),
            parts_text(cell, *state)
        );
    }
    if let Some((state, skill)) = flags_after.difference(flags_before).next() {
        return format!("episode {episode}: {} flagged with {} assembled", name(*skill), parts_text(cell, *state));
    }
    if let Some((state, skill)) = flags_before.difference(flags_after).next() {
        return format!(
            "episode {episode}: the flag on {} with {} assembled cleared",
            name(*skill),
            parts_text(cell, *state)
        );
    }
    format!("episode {episode}: the times it measured")
}

fn plan_status(
    cell: &Cell,
    ls: &LearningState,
    twin: &IpcTwin,
    sequence: u64,
    plan: &[PartId],
    phase: PlannerPhase,
) -> PlannerStatus {
    let mut status = status_of(cell, ls, twin, sequence, phase, true);
    for (slot, k) in status.plan.iter_mut().zip(plan) {
        *slot = k.0;
    }
    status.plan_len = u8::try_from(plan.len()).unwrap_or(u8::MAX);
    status.plan_expected_time_s = expected_time(ls, plan).unwrap_or(0.0);
    status
}
