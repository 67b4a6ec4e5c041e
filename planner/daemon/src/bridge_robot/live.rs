//! One motion on the robot, live: the move home before an assembly's first skill, the skill's request (with when
//! its part is in its kit), sent again while the bridge ran nothing, its result journalled before anything learns
//! it, a protective stop named for the operator, and a skill lost with the bridge journalled as such.

use ipc_types::{AssemblyState, ExecOutcome, PartId};
use ipc_wire::{BridgeQuery, BridgeRequest, TransportStatus, Waiting};
use planner::learning::LearningState;
use planner::physical::Execution;

use super::{BridgeRobot, BridgeRobotError, Collected, Exchange, POLL};
use crate::journal::{Record, RequestId};

impl BridgeRobot {
    /// Runs one motion to its result, sending it again only when the bridge ran nothing (`busy`). A skill carries
    /// when its part is in its kit; while the bridge holds it for its part, the operators' supply changes are taken
    /// (nothing runs) and the request goes again at once with what they said.
    pub(super) fn run(
        &mut self,
        known: &LearningState,
        id: u64,
        query: BridgeQuery,
    ) -> Result<Option<Collected>, BridgeRobotError> {
        let mut held = false;
        loop {
            let mut request =
                BridgeRequest::new(id, self.cell_fingerprint, self.motion_fingerprint, self.episode, query);
            if let BridgeQuery::Execute { skill, .. } = query
                && let Some(arrival) = self.supply.request_arrival(skill)
            {
                request = request.with_part_arrival(arrival);
            }
            // Held for its part, the bridge is free again at once: no need to hear it say so.
            if !std::mem::take(&mut held) {
                self.wait_for_bridge(known, true)?;
            }
            match self.exchange(known, request, self.exec_timeout)? {
                Exchange::Answer(a) => match a.status {
                    TransportStatus::Ok => {
                        return match a.result {
                            Some(record) => Ok(Some((record, a.detail, a.part_arrived_s))),
                            None => Err(BridgeRobotError::Refused(format!("an answer without a result: {}", a.detail))),
                        };
                    }
                    TransportStatus::Busy if a.waiting_for.is_some() => {
                        if let Some((part, bridge_elapsed_s)) = a.waiting_for {
                            self.held_for_part(known, id, part, bridge_elapsed_s, &a.detail)?;
                        }
                        held = true;
                    }
                    TransportStatus::Busy => {
                        tracing::info!(request = id, detail = %a.detail, "the bridge ran nothing; waiting to send again");
                        std::thread::sleep(POLL * 4);
                    }
                    TransportStatus::CellMismatch | TransportStatus::Malformed => {
                        return Err(BridgeRobotError::Refused(format!("{:?}: {}", a.status, a.detail)));
                    }
                },
                Exchange::BridgeRestarted | Exchange::TimedOut => {
                    self.wait_for_bridge(known, false)?;
                    return self.collect(known, Some(id));
                }
            }
        }
    }

    pub(super) fn live(
        &mut self,
        known: &LearningState,
        state: AssemblyState,
        last: Option<PartId>,
        skill: PartId,
    ) -> Result<Execution, BridgeRobotError> {
        if last.is_none() && state == AssemblyState::EMPTY {
            let id = self.request_id()?;
            let home = self.run(known, id, BridgeQuery::Home)?;
            if home.is_some() {
                // A move home teaches nothing: nothing to journal, only the outbox to empty.
                self.acknowledge(known, id)?;
            }
            match home {
                Some((home, _, _)) if home.outcome == ExecOutcome::Completed => {}
                Some((home, detail, _)) => {
                    return Ok(Execution::Interrupted {
                        why: format!("the move home ended {}: {detail}", home.outcome),
                    });
                }
                None => return Ok(Execution::Interrupted { why: "the move home was lost with the bridge".into() }),
            }
        }
        self.stats.sent += 1;
        let id = self.request_id()?;
        // Named as running once the bridge is free to run it: while a stop holds the bridge, nothing runs.
        self.wait_for_bridge(known, true)?;
        if self.step.0 != self.episode {
            self.step = (self.episode, 0);
        }
        self.step.1 = self.step.1.saturating_add(1);
        self.desk.board().running(self.episode, self.step.1, state, skill);
        match self.run(known, id, BridgeQuery::Execute { skill, previous: last, assembled: state })? {
            Some((record, detail, arrived)) => {
                if record.outcome == ExecOutcome::ProtectiveStop {
                    self.stops.push((state, skill));
                    // The bridge holds the stop from its answer on, until an operator acknowledges it.
                    self.desk.board().waiting(Waiting::Acknowledge, Some((state, skill)));
                    tracing::warn!(
                        request = record.request_id,
                        episode = self.episode,
                        skill = %self.part_name(skill),
                        assembled = %self.parts_text(state),
                        %detail,
                        "protective stop"
                    );
                }
                // A result collected after a restart of the bridge is journalled already: the journal refuses the
                // second record (before it did, this path wrote it again once the collect's acknowledgement had
                // made the planner forget it).
                let execution = self.journal_result(&record, &detail, arrived)?;
                self.acknowledge(known, record.request_id)?;
                Ok(execution)
            }
            None => {
                self.stats.lost += 1;
                let why = "the bridge was lost while the skill ran; the skill teaches nothing".to_string();
                let record = Record::ExecutionEnded {
                    request_id: RequestId(id),
                    state,
                    last,
                    skill,
                    outcome: ExecOutcome::ConnectionLost,
                    detail: why.clone(),
                };
                // A result that reaches the outbox later is refused by the journal: this request ended as lost.
                let _ = self.journal.borrow_mut().append(&record)?;
                Ok(Execution::Interrupted { why })
            }
        }
    }
}
