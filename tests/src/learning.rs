//! The in-process learner that the process set must agree with, and readers of a planner's data folder.

use std::collections::BTreeSet;
use std::path::Path;

use ipc_types::Cell;
use ipc_wire::EvalQuery;
use planner::learning::{CellKey, LearningState};
use planner::{Answered, Hyperparameters};
use planner_daemon::journal::{self, Record};
use planner_experiment::LocalTwin;
use twin_sim::Twin;

/// Phase 1 in this process, as the planner daemon runs it (default hyperparameters).
pub fn phase1_in_process(cell: &Cell, seed: u64, max_episodes: u64) -> LearningState {
    let mut ls = LearningState::new(CellKey::of(cell), Hyperparameters::default(), seed);
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("{e}"));
    let mut twin = LocalTwin(&twin);
    planner::phase1::learn(&mut ls, &mut twin, max_episodes, |_, _, _| Ok(())).answered();
    ls
}

/// The learning state of the planner's last snapshot in `data`.
pub fn snapshot_state(data: &Path) -> LearningState {
    planner_daemon::snapshot::read(data)
        .unwrap_or_else(|e| panic!("{e}"))
        .unwrap_or_else(|| panic!("no snapshot in {}", data.display()))
        .state
}

/// The evaluation records of the journal in `data`, in order.
pub fn journalled_evaluations(data: &Path) -> Vec<EvalQuery> {
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap_or_else(|e| panic!("{e}"));
    records.iter().filter_map(Record::evaluation).map(|e| e.query).collect()
}

/// The journalled evaluations, panicking if any query was journalled twice.
pub fn assert_no_evaluation_twice(data: &Path) -> usize {
    let all = journalled_evaluations(data);
    let distinct: BTreeSet<EvalQuery> = all.iter().copied().collect();
    assert_eq!(all.len(), distinct.len(), "an evaluation was journalled twice");
    all.len()
}
