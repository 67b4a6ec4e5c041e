//! The operators' side of the robot: the planner's status published through the desk, the flags due at each
//! choice (the journal's replayed ones first, then the operators' new ones, applied to the planner's own set at
//! once), and the wait for an operator's reset-done between episodes.

use ipc_wire::Waiting;

use super::{BridgeRobot, BridgeRobotError, POLL, Past};
use crate::operators::FlagChange;
use planner::learning::LearningState;

impl BridgeRobot {
    /// Publishes the planner's status through the operator desk.
    pub fn publish(&self, status: ipc_wire::PlannerStatus) {
        self.desk.publish(status);
    }

    /// Answers the operators' waiting requests; flags only when `flags_now` (see [`OperatorDesk::serve`]).
    pub fn serve_operators(&mut self, known: &LearningState, flags_now: bool) -> Result<(), BridgeRobotError> {
        // Every wait of phase 2 passes here: the planner's loop is alive while it serves its operators.
        ipc_services::supervision::alive();
        self.desk.serve(&mut self.operators, &self.journal, known, flags_now, false)?;
        Ok(())
    }

    /// Replayed flags at the head of the journal's events (up to twin episode `twin_episodes`, when given), then
    /// the operators' new ones.
    pub(super) fn flags_due(
        &mut self,
        known: &LearningState,
        twin_episodes: Option<u64>,
    ) -> Result<Vec<FlagChange>, BridgeRobotError> {
        let mut due = Vec::new();
        loop {
            match self.replay.front() {
                Some(Past::Flag(f)) => {
                    due.push(*f);
                    self.replay.pop_front();
                }
                // Taken at this choice as the flags are; one taken while the bridge held a skill waits for that
                // skill's execution (`replay_choice`).
                Some(Past::Supply { change, while_held: false }) => {
                    self.supply.due.push(*change);
                    self.replay.pop_front();
                }
                Some(Past::TwinEpisodeEnd(t)) if twin_episodes.is_none_or(|now| *t <= now) => {
                    self.replay.pop_front();
                }
                _ => break,
            }
        }
        self.serve_operators(known, true)?;
        due.append(&mut self.operators.pending);
        self.supply.due.extend(self.operators.supply_pending.drain(..).map(|(change, _)| change));
        // The agent applies them right away, before anything else is evaluated.
        Ok(due)
    }

    /// The flag changes due after twin episode `twin_episodes` of phase 1.
    pub fn operator_flags_now(
        &mut self,
        known: &LearningState,
        twin_episodes: u64,
    ) -> Result<Vec<FlagChange>, BridgeRobotError> {
        self.flags_due(known, Some(twin_episodes))
    }

    /// Waits until an operator says the cell is reset (the product taken off), answering other requests meanwhile.
    pub fn wait_for_reset(&mut self, known: &LearningState) -> Result<(), BridgeRobotError> {
        let mut said = false;
        self.desk.board().waiting(Waiting::ResetDone, None);
        loop {
            // Between episodes: flags are taken now, and reach the agent before the next episode's first choice.
            self.serve_operators(known, true)?;
            if std::mem::take(&mut self.operators.reset_done) {
                self.desk.board().waiting(Waiting::Nothing, None);
                return Ok(());
            }
            if !said {
                tracing::info!(episode = self.episode, "waiting for an operator's reset-done");
                said = true;
            }
            if self.terminated() {
                return Err(BridgeRobotError::Terminated);
            }
            std::thread::sleep(POLL * 2);
        }
    }
}
