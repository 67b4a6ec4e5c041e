//! Phase 1 alone (`twinplan planner --episodes 0`): twin episodes over the simulator processes until the greedy
//! agent can no longer make a mistake, each episode's end journalled, the operators' flags taken between them.

use ipc_types::Cell;
use ipc_wire::PlannerPhase;
use planner::learning::{CellKey, LearningState};
use planner::phase1;

use crate::bridge_robot::BridgeRobot;
use crate::ipc_twin::IpcTwin;
use crate::journal::Record;
use crate::status_board::StatusBoard;
use crate::{DaemonError, PlannerEnd, PlannerOptions, PlannerReport, snapshot, status_of, unless_terminated};

/// What the planner does at the end of every twin episode, in phase 1 alone and before the robot alike: the
/// supervisor hears it is alive, the journal gets the episode's end (unless it holds it already: a state rebuilt
/// from an older point re-runs episodes whose ends are journalled), operators see the status and, with a robot,
/// their flags reach the twin's next episode (journalled after this end, so live and replay agree); without a
/// robot, a snapshot every few episodes.
pub(super) struct TwinEpisodeEnd<'a> {
    pub(super) cell: &'a Cell,
    /// The twin episodes whose ends the journal holds.
    pub(super) journalled: u64,
    /// The last twin episode that ended whole: the counter of the learning counts the one a stop cut short too.
    pub(super) ended: u64,
    pub(super) sequence: u64,
}

/// Who hears of a twin episode's end besides the journal.
pub(super) enum Listeners<'a> {
    /// Phase 1 alone: the status, and a snapshot every `every` episodes into `data`.
    StatusAndSnapshots { board: &'a StatusBoard, data: &'a std::path::Path, every: u64 },
    /// Before the robot: the operator desk, whose flags apply now.
    Operators(&'a mut BridgeRobot),
}

impl TwinEpisodeEnd<'_> {
    pub(super) fn record(
        &mut self,
        ls: &mut LearningState,
        twin: &mut IpcTwin,
        listeners: &mut Listeners<'_>,
        valid: bool,
    ) -> Result<(), DaemonError> {
        ipc_services::supervision::alive();
        let episode = ls.counters.twin_episodes;
        self.ended = episode;
        if episode > self.journalled {
            twin.journal(&Record::EpisodeEnd { phase: PlannerPhase::Twin, episode })?;
        }
        self.sequence += 1;
        match listeners {
            Listeners::StatusAndSnapshots { board, data, every } => {
                if episode.is_multiple_of((*every).max(1)) {
                    snapshot::write(data, self.cell, twin.journal_len(), ls)?;
                }
                board.counts(&status_of(self.cell, ls, twin, self.sequence, PlannerPhase::Twin, valid), String::new);
            }
            Listeners::Operators(robot) => {
                robot.operator_flags_now(ls, episode)?.iter().for_each(|c| ls.apply_flag(c));
                robot.publish(status_of(self.cell, ls, twin, self.sequence, PlannerPhase::Twin, valid));
            }
        }
        Ok(())
    }
}

/// Phase 1 alone, resumed from the snapshot (if any) and the journal, until the greedy agent can no longer make a
/// mistake or the episode limit. A termination request ends it without a last snapshot: the episode it cut short
/// is half learned, and the last snapshot and the journal rebuild the state before it.
pub(super) fn twin_only(
    cell: &Cell,
    options: &PlannerOptions,
    records: &[Record],
    twin: &mut IpcTwin,
    board: &StatusBoard,
) -> Result<PlannerReport, DaemonError> {
    let journal_records = records.len() as u64;
    let mut ls = match snapshot::read(&options.data)? {
        Some(s) if s.cell_fingerprint != cell.fingerprint.0 => {
            return Err(DaemonError::Inconsistent(format!(
                "{} was written for another cell than the journal's",
                options.data.join(snapshot::FILE_NAME).display()
            )));
        }
        Some(s) if s.journal_records > journal_records => {
            return Err(DaemonError::Inconsistent(format!(
                "the snapshot covers {} journal records, the journal has {journal_records}",
                s.journal_records
            )));
        }
        Some(s) => {
            tracing::info!(
                records = s.journal_records,
                episodes = s.state.counters.twin_episodes,
                "resuming from a snapshot"
            );
            s.state
        }
        None => LearningState::new(CellKey::of(cell), options.params, options.seed),
    };
    let journalled = journalled_episodes(records, PlannerPhase::Twin);
    let mut ends = TwinEpisodeEnd { cell, journalled, ended: ls.counters.twin_episodes, sequence: 0 };
    let mut listeners = Listeners::StatusAndSnapshots { board, data: &options.data, every: options.snapshot_every };
    let learned = phase1::learn(&mut ls, twin, options.phase1_max_episodes, |ls, twin, episode| {
        ends.record(ls, twin, &mut listeners, episode.valid)
    });
    let end = match unless_terminated(learned)? {
        Some(end) => {
            snapshot::write(&options.data, cell, twin.journal_len(), &ls)?;
            PlannerEnd::Phase1(end)
        }
        None => PlannerEnd::TerminationRequested,
    };
    board.counts(&status_of(cell, &ls, twin, ends.sequence + 1, PlannerPhase::Finished, false), String::new);
    tracing::info!(end = end.name(), episodes = ends.ended, journal_records = twin.journal_len(), "planner done");
    Ok(PlannerReport {
        end,
        twin_episodes: ends.ended,
        journal_records: twin.journal_len(),
        stats: twin.stats,
        torn_record_dropped: false,
        changed_cell: None,
        state: ls,
        phase2: None,
    })
}

/// The last episode of `phase` whose end the journal holds (0: none).
pub(super) fn journalled_episodes(records: &[Record], phase: PlannerPhase) -> u64 {
    records
        .iter()
        .filter_map(|r| match r {
            Record::EpisodeEnd { phase: p, episode } if *p == phase => Some(*episode),
            _ => None,
        })
        .max()
        .unwrap_or(0)
}
