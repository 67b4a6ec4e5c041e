//! The planner's status, published from a thread of its own.
//!
//! iceoryx2 hands a late subscriber the history only when the publisher next looks at its connections, and the
//! planner's work loop can sit for seconds on one call (a long twin episode, a skill on a slow robot, a bridge that
//! hangs). So the work loop only writes what it knows into the board, and a thread with its own node publishes the
//! latest every [`PUBLISH_EVERY`]: `twinplan status` answers whatever the loop is waiting on.

use std::sync::{Arc, Mutex, MutexGuard};
use std::time::Duration;

use ipc_services::open::{self, ServiceError};
use ipc_services::publish::{LatestPublisher, Publishing};
use ipc_types::{AssemblyState, PartId};
use ipc_wire::{CellFingerprint, NO_SKILL, PlannerStatus, ServiceNames, Waiting, write_text};

/// How often the thread publishes the latest status.
pub const PUBLISH_EVERY: Duration = Duration::from_millis(100);

/// The node the publishing thread opens (one of the planner's nodes: `twinplan status` lists the planner once).
pub const NODE_NAME: &str = "twinplan-planner-status";

/// The planner's status as its work loop last wrote it, and the thread that publishes it.
#[derive(Debug, Clone)]
pub struct StatusBoard {
    latest: Arc<Mutex<PlannerStatus>>,
    /// Held by every clone: the thread ends when the last clone is dropped.
    _publisher: Option<Arc<LatestPublisher>>,
}

impl StatusBoard {
    /// Opens the status service under `prefix` (and `root`) on a node of its own and starts publishing.
    pub fn start(prefix: &str, root: Option<&str>, cell: &ipc_types::Cell) -> Result<StatusBoard, ServiceError> {
        let latest = Arc::new(Mutex::new(PlannerStatus::empty(CellFingerprint::of(cell))));
        let names = ServiceNames::new(&cell.name);
        let publishing = Publishing {
            prefix: prefix.to_string(),
            root: root.map(str::to_string),
            node_name: NODE_NAME,
            service_name: names.status(),
            every: PUBLISH_EVERY,
        };
        let publisher = LatestPublisher::start(
            publishing,
            move |node| open::status(node, &names),
            latest.clone(),
            |status: &PlannerStatus| (status.sequence, *status),
        )?;
        Ok(StatusBoard { latest, _publisher: Some(Arc::new(publisher)) })
    }

    /// Changes the status; the thread publishes it next.
    pub fn update(&self, change: impl FnOnce(&mut PlannerStatus)) {
        let mut status = lock(&self.latest);
        change(&mut status);
        status.sequence += 1;
    }

    /// The status as it stands.
    pub fn now(&self) -> PlannerStatus {
        *lock(&self.latest)
    }

    /// Takes the planner's counters, phase and plan from `counts` (the episode's end), keeping what the robot does.
    pub fn counts(&self, counts: &PlannerStatus, why_plan_changed: impl FnOnce() -> String) {
        self.update(|s| {
            let changed = s.plan_len != counts.plan_len || s.plan != counts.plan;
            s.twin_episodes = counts.twin_episodes;
            s.physical_episodes = counts.physical_episodes;
            s.evaluations = counts.evaluations;
            s.plan_expected_time_s = counts.plan_expected_time_s;
            s.plan = counts.plan;
            s.plan_len = counts.plan_len;
            s.phase = counts.phase;
            s.simulators_alive = counts.simulators_alive;
            s.valid_sequence_known = counts.valid_sequence_known;
            s.simulation_errors = counts.simulation_errors;
            if changed && counts.plan_len > 0 {
                s.plan_changed_unix_ms = unix_ms();
                write_text(&mut s.plan_change_why, &why_plan_changed());
            }
        });
    }

    /// A skill is out to the robot: step `step` of `episode`, in `state`.
    pub fn running(&self, episode: u64, step: u16, state: AssemblyState, skill: PartId) {
        self.update(|s| {
            s.episode = episode;
            s.step = step;
            s.assembled = state.words();
            s.running_skill = skill.0;
        });
    }

    /// The robot runs nothing; the product is in `state`.
    pub fn between_skills(&self, state: AssemblyState) {
        self.update(|s| {
            s.running_skill = NO_SKILL;
            s.assembled = state.words();
        });
    }

    /// A new episode starts with the product off the cell.
    pub fn episode_starts(&self, episode: u64) {
        self.update(|s| {
            s.episode = episode;
            s.step = 0;
            s.running_skill = NO_SKILL;
            s.assembled = AssemblyState::EMPTY.words();
        });
    }

    /// The supply of the assembly in progress: each part's arrival (seconds after its start), the parts an
    /// operator changed and, of those, the ones said arrived.
    pub fn supply(&self, arrivals: &[f64], changed: AssemblyState, arrived: AssemblyState) {
        self.update(|s| {
            s.arrivals_s = [0.0; ipc_wire::MAX_PLAN];
            for (slot, a) in s.arrivals_s.iter_mut().zip(arrivals) {
                *slot = *a;
            }
            s.supply_changed = changed.words();
            s.supply_arrived = arrived.words();
        });
    }

    /// What waits on an operator now, and for an acknowledgement the skill that was stopped and its state.
    pub fn waiting(&self, waiting: Waiting, stopped: Option<(AssemblyState, PartId)>) {
        self.update(|s| {
            s.waiting = waiting.code();
            s.stopped_skill = stopped.map_or(NO_SKILL, |(_, k)| k.0);
            s.stopped_assembled = stopped.map_or([0; 2], |(state, _)| state.words());
        });
    }
}

/// The board's lock: a panic elsewhere while holding it leaves a status that is still whole (plain data).
fn lock(latest: &Mutex<PlannerStatus>) -> MutexGuard<'_, PlannerStatus> {
    latest.lock().unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn unix_ms() -> u64 {
    std::time::SystemTime::now().duration_since(std::time::UNIX_EPOCH).map_or(0, |d| d.as_millis() as u64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_wire::MAX_PLAN;

    fn board_state(plan: &[u8]) -> PlannerStatus {
        let mut counts = PlannerStatus::empty(CellFingerprint(1));
        counts.plan[..plan.len()].copy_from_slice(plan);
        counts.plan_len = plan.len() as u8;
        counts
    }

    #[test]
    fn a_plan_change_is_stamped_with_its_reason_and_a_same_plan_is_not() {
        let latest = Arc::new(Mutex::new(PlannerStatus::empty(CellFingerprint(1))));
        // A board without its thread: what the work loop writes is all this test reads.
        let board = StatusBoard { latest, _publisher: None };
        board.running(2, 3, AssemblyState(0b11), PartId(4));
        board.counts(&board_state(&[0, 1]), || "first plan".into());
        let first = board.now();
        assert!(first.plan_changed_unix_ms > 0);
        assert_eq!(ipc_wire::read_text(&first.plan_change_why, "why").unwrap(), "first plan");
        assert_eq!((first.episode, first.step, first.running_skill, first.assembled), (2, 3, 4, [0b11, 0]));
        board.counts(&board_state(&[0, 1]), || "not asked".into());
        assert_eq!(ipc_wire::read_text(&board.now().plan_change_why, "why").unwrap(), "first plan");
        board.counts(&board_state(&[1, 0]), || "measured".into());
        assert_eq!(ipc_wire::read_text(&board.now().plan_change_why, "why").unwrap(), "measured");
        board.between_skills(AssemblyState(0b111));
        assert_eq!((board.now().running_skill, board.now().assembled), (NO_SKILL, [0b111, 0]));
        board.waiting(Waiting::Acknowledge, Some((AssemblyState(0b101), PartId(3))));
        assert_eq!((board.now().waiting, board.now().stopped_skill, board.now().stopped_assembled), (2, 3, [0b101, 0]));
        assert!(board.now().sequence > first.sequence);
        assert_eq!(board.now().plan.len(), MAX_PLAN);
    }
}
