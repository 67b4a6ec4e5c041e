//! The bridge's outbox as the planner empties it: every result the bridge holds is journalled one way or another
//! (learned, already journalled, or unclaimed) and only then acknowledged, so a result is never lost and never
//! learned twice.

use ipc_wire::{BridgeQuery, TransportStatus};
use planner::learning::LearningState;

use super::{BOOKKEEPING_TIMEOUT, BridgeRobot, BridgeRobotError, Collected, Exchange, Past, PastExecution};
use crate::journal::RequestId;

impl BridgeRobot {
    /// Tells the bridge that `request_id`'s result is journalled. A lost acknowledgement only leaves the result in
    /// the outbox, where the next collect finds it already journalled.
    pub(super) fn acknowledge(&mut self, known: &LearningState, request_id: u64) -> Result<(), BridgeRobotError> {
        match self.ask(known, BridgeQuery::Acknowledge { request_id }, BOOKKEEPING_TIMEOUT)? {
            Exchange::Answer(a) if a.status == TransportStatus::Ok => Ok(()),
            Exchange::Answer(a) => {
                tracing::warn!(request = request_id, status = ?a.status, detail = %a.detail, "acknowledgement refused");
                Ok(())
            }
            Exchange::BridgeRestarted | Exchange::TimedOut => {
                tracing::warn!(request = request_id, "acknowledgement unanswered; the outbox keeps the result");
                Ok(())
            }
        }
    }

    /// Empties the bridge's outbox. Results this planner never journalled are journalled and replayed after the
    /// journal's own; `looking_for`'s result, if found, is returned instead.
    pub(super) fn collect(
        &mut self,
        known: &LearningState,
        looking_for: Option<u64>,
    ) -> Result<Option<Collected>, BridgeRobotError> {
        let mut found = None;
        loop {
            let answer = match self.ask(known, BridgeQuery::Collect, BOOKKEEPING_TIMEOUT)? {
                Exchange::Answer(a) if a.status == TransportStatus::Ok => a,
                Exchange::Answer(a) => {
                    return Err(BridgeRobotError::Refused(format!("collect: {:?}: {}", a.status, a.detail)));
                }
                Exchange::BridgeRestarted | Exchange::TimedOut => {
                    self.wait_for_bridge(known, false)?;
                    continue;
                }
            };
            let Some(record) = answer.result else { return Ok(found) };
            let id = record.request_id;
            if let Some(skill) = record.skill {
                // A move home teaches nothing; every skill's result is journalled one way or another.
                let executed = (record.assembled, record.previous, skill);
                let held = self.journal.borrow().execution(RequestId(id));
                match held {
                    Some(journalled) if journalled == executed => {
                        if Some(id) == looking_for {
                            // Journalled by an earlier collect of this very request: its caller learns it, once.
                            found = Some((record.clone(), answer.detail.clone(), answer.part_arrived_s));
                        } else {
                            self.stats.already_journalled += 1;
                        }
                    }
                    Some((state, last, journalled_skill)) => {
                        let reason = format!(
                            "request id {id} is journalled for skill {} after {last:?} in state {:#x}; this result is skill {} after {:?} in state {:#x}",
                            journalled_skill.0, state.0, skill.0, record.previous, record.assembled.0
                        );
                        self.journal_unclaimed(&record, skill, reason)?;
                    }
                    None if !self.journal.borrow().claims(RequestId(id)) => {
                        let reason =
                            format!("request id {id} is outside every block of ids this planner's journal reserved");
                        self.journal_unclaimed(&record, skill, reason)?;
                    }
                    None if Some(id) == looking_for => {
                        self.journal_result(&record, &answer.detail, answer.part_arrived_s)?;
                        found = Some((record.clone(), answer.detail.clone(), answer.part_arrived_s));
                    }
                    None => {
                        // One of this planner's requests (an earlier life's) that it never journalled.
                        let execution = self.journal_result(&record, &answer.detail, answer.part_arrived_s)?;
                        self.stats.collected += 1;
                        tracing::info!(request = id, "collected a result the planner had not journalled");
                        let past = PastExecution {
                            request_id: RequestId(id),
                            state: record.assembled,
                            last: record.previous,
                            skill,
                            execution,
                        };
                        if looking_for.is_none() {
                            self.replay.push_back(Past::Execution(past));
                        } else {
                            // Found while looking for another request: the learning is past it, what it measured
                            // still goes into the timing cache.
                            self.diverged.push(past);
                        }
                    }
                }
            }
            self.acknowledge(known, id)?;
        }
    }

    /// Before acting: wait for the bridge and take in what its outbox holds.
    pub fn start(&mut self, known: &LearningState) -> Result<(), BridgeRobotError> {
        self.wait_for_bridge(known, false)?;
        self.collect(known, None)?;
        Ok(())
    }
}
