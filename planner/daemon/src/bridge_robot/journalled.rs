//! A result from the bridge made durable before anything learns from it: checked ([`crate::samples`]), written to
//! the journal (fsynced) as a timing, an ended execution, a rejected sample or an unclaimed result, with the part's
//! measured arrival when its presence input said it, and only then handed to the agent and acknowledged.

use ipc_types::{ExecOutcome, ExecutionRecord, PartId};
use planner::physical::Execution;

use super::{BridgeRobot, BridgeRobotError, rejected};
use crate::journal::{Appended, Record, RequestId};

impl BridgeRobot {
    /// Journals a result and returns what the agent learns of it. A completed skill's time is checked first
    /// ([`crate::samples`]): one that fails is journalled as a rejected sample with its reason and learned as an
    /// interruption. The journal refuses a record when it holds this request's result already (the result reached
    /// the planner twice: collected after a restart of the bridge, say): learned once, and the same way, the
    /// checks being a function of the result alone.
    pub(super) fn journal_result(
        &mut self,
        record: &ExecutionRecord,
        detail: &str,
        part_arrived_s: Option<f64>,
    ) -> Result<Execution, BridgeRobotError> {
        let Some(skill) = record.skill else {
            return Ok(Execution::from_outcome(record.outcome, record.duration_s, detail));
        };
        let request_id = RequestId(record.request_id);
        let (state, last) = (record.assembled, record.previous);
        let rejection = (record.outcome == ExecOutcome::Completed)
            .then(|| self.check.rejection(last, skill, record.duration_s, detail))
            .flatten();
        let (entry, execution) = match (&rejection, record.outcome) {
            (Some(reason), _) => (
                Record::RejectedSample {
                    request_id,
                    state,
                    last,
                    skill,
                    seconds: record.duration_s,
                    reason: reason.clone(),
                },
                rejected(reason),
            ),
            (None, ExecOutcome::Completed) => (
                Record::Timing { request_id, state, last, skill, seconds: record.duration_s },
                Execution::Completed { duration_s: record.duration_s },
            ),
            (None, outcome) => (
                Record::ExecutionEnded { request_id, state, last, skill, outcome, detail: detail.to_string() },
                Execution::from_outcome(outcome, record.duration_s, detail),
            ),
        };
        if self.journal.borrow_mut().append(&entry)? == Appended::Written {
            if let Some(arrival_s) = part_arrived_s {
                // Measured, so kept: whatever the skill's outcome, the part was in its kit then.
                self.journal.borrow_mut().append(&Record::PartArrival { request_id, part: skill, arrival_s })?;
                self.stats.arrivals_measured += 1;
                self.measured.push((skill, arrival_s));
                tracing::info!(request = record.request_id, part = %self.part_name(skill), arrival_s,
                    "measured the part's arrival: journalled");
            }
            if let Some(reason) = &rejection {
                self.stats.samples_rejected += 1;
                tracing::warn!(request = record.request_id, skill = skill.0, seconds = record.duration_s, %reason,
                    "a measured time was rejected: journalled as rejected, not learned");
            }
            exit_for_test_after_journalling(&self.journal.borrow());
        }
        Ok(execution)
    }

    /// Journals a result this planner cannot take as one of its requests', as it was found.
    pub(super) fn journal_unclaimed(
        &mut self,
        record: &ExecutionRecord,
        skill: PartId,
        reason: String,
    ) -> Result<(), BridgeRobotError> {
        tracing::error!(request = record.request_id, skill = skill.0, outcome = %record.outcome, %reason,
            "a result in the bridge's outbox that this planner did not send: journalled as unclaimed, not learned");
        self.stats.unclaimed += 1;
        let entry = Record::UnclaimedResult {
            request_id: RequestId(record.request_id),
            state: record.assembled,
            last: record.previous,
            skill,
            outcome: record.outcome,
            seconds: record.duration_s,
            reason,
        };
        self.journal.borrow_mut().append(&entry)?;
        Ok(())
    }
}

/// The test hook `TWINPLAN_TEST_PLANNER_EXIT_AFTER_JOURNALLING=N`: the planner ends as a kill would, right after it
/// journalled its N-th execution record of this data folder and before it acknowledged it to the bridge; once per
/// data folder (a marker beside the journal).
fn exit_for_test_after_journalling(journal: &crate::journal::Journal) {
    let marker = journal.path().with_extension("tpj.exit-fired");
    let count = || journal.execution_count() as u64;
    if ipc_services::test_hooks::fires("TWINPLAN_TEST_PLANNER_EXIT_AFTER_JOURNALLING", count, &marker) {
        ipc_services::test_hooks::exit_as_killed("the planner, after journalling a result and before acknowledging it");
    }
}
