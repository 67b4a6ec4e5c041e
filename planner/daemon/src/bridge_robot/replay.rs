//! Replay after a restart: what the journal says the robot did, in order, and how each of the agent's choices is
//! matched against it.
//!
//! The learning is deterministic, so a restarted agent asks for the same skills again; each choice takes from the
//! front of the journal's past up to its own execution (learned again, nothing sent), with the operators' flags
//! journalled before it. A choice the journal does not hold makes the rest live, and the executions passed over are
//! divergences whose measured times stay true.

use std::collections::{BTreeSet, VecDeque};

use ipc_types::{AssemblyState, PartId};
use ipc_wire::PlannerPhase;
use planner::physical::Execution;

use crate::journal::{Record, RequestId};
use crate::operators::FlagChange;
use planner::supply::SupplyChange;

/// One execution the journal (or the bridge's outbox, at start-up) says happened, in the order it happened.
#[derive(Debug, Clone, PartialEq)]
pub struct PastExecution {
    pub request_id: RequestId,
    pub state: AssemblyState,
    pub last: Option<PartId>,
    pub skill: PartId,
    pub execution: Execution,
}

impl PastExecution {
    /// The journal's executions, in order.
    pub fn from_journal(records: &[Record]) -> Vec<PastExecution> {
        records
            .iter()
            .filter_map(|r| match r {
                Record::Timing { request_id, state, last, skill, seconds } => Some(PastExecution {
                    request_id: *request_id,
                    state: *state,
                    last: *last,
                    skill: *skill,
                    execution: Execution::Completed { duration_s: *seconds },
                }),
                Record::ExecutionEnded { request_id, state, last, skill, outcome, detail } => Some(PastExecution {
                    request_id: *request_id,
                    state: *state,
                    last: *last,
                    skill: *skill,
                    execution: Execution::from_outcome(*outcome, 0.0, detail),
                }),
                Record::RejectedSample { request_id, state, last, skill, reason, .. } => Some(PastExecution {
                    request_id: *request_id,
                    state: *state,
                    last: *last,
                    skill: *skill,
                    execution: rejected(reason),
                }),
                _ => None,
            })
            .collect()
    }
}

/// What the agent learns of a skill whose measured time was rejected: the skill ran, its time is unknown, so the
/// episode is interrupted (as when the bridge is lost) and nothing about the skill is learned.
pub(super) fn rejected(reason: &str) -> Execution {
    Execution::Interrupted { why: format!("the measured time was rejected: {reason}") }
}

/// What the journal says happened, in its order: the robot's executions and the operators' flags between them (and
/// the twin episodes' ends, which place the flags of phase 1).
#[derive(Debug, Clone, PartialEq)]
pub enum Past {
    Execution(PastExecution),
    Flag(FlagChange),
    TwinEpisodeEnd(u64),
    /// An operator's supply change; `while_held`: taken while the bridge held the next skill for its part, so the
    /// learning took it after that skill's execution, which follows it in the journal.
    Supply {
        change: SupplyChange,
        while_held: bool,
    },
}

impl Past {
    /// The journal's events in order. A request's second execution record (a journal written before the journal
    /// refused them) is not replayed: the agent learned that request once.
    pub fn from_journal(records: &[Record]) -> Vec<Past> {
        let executions = PastExecution::from_journal(records);
        let mut executions = executions.into_iter();
        let mut seen = BTreeSet::new();
        records
            .iter()
            .filter_map(|r| match r {
                Record::Timing { .. } | Record::ExecutionEnded { .. } | Record::RejectedSample { .. } => {
                    executions.next().filter(|e| seen.insert(e.request_id)).map(Past::Execution)
                }
                Record::Flag { .. } | Record::ScopedFlag { .. } => r.flag_change().map(|(c, _)| Past::Flag(c)),
                Record::EpisodeEnd { phase: PlannerPhase::Twin, episode } => Some(Past::TwinEpisodeEnd(*episode)),
                Record::SupplyChange { .. } => {
                    r.supply_change().map(|(change, while_held)| Past::Supply { change, while_held })
                }
                _ => None,
            })
            .collect()
    }
}

/// What the journal says about one choice of the agent while it replays.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Replayed {
    /// The journal's execution of this very choice: the agent learns it again, and nothing is sent.
    pub(super) execution: Option<Execution>,
    /// Flags journalled before that execution and not taken before this choice (an agent that did not ask): they
    /// apply after it, as they would have.
    pub(super) flags: Vec<FlagChange>,
    /// Supply changes journalled before that execution and not taken before this choice (those taken while the
    /// bridge held the skill for its part): they reach the learning as the execution returns, as they did.
    pub(super) supply: Vec<SupplyChange>,
    /// Executions passed over on the way: the journal's robot did something else here, so the learning that chose
    /// them no longer exists (the cell changed). What was measured is still true: the caller puts it in the timing
    /// cache.
    pub(super) diverged: Vec<PastExecution>,
}

/// Takes from the front of `replay` up to the journal's next execution of (`state`, `last`, `skill`), or all of it
/// when none matches: then the choice is live, and every execution left was a divergence.
pub(super) fn replay_choice(
    replay: &mut VecDeque<Past>,
    state: AssemblyState,
    last: Option<PartId>,
    skill: PartId,
) -> Replayed {
    let mut replayed = Replayed { execution: None, flags: Vec::new(), supply: Vec::new(), diverged: Vec::new() };
    while let Some(event) = replay.pop_front() {
        match event {
            Past::Execution(past) if (past.state, past.last, past.skill) == (state, last, skill) => {
                replayed.execution = Some(past.execution);
                break;
            }
            Past::Execution(past) => replayed.diverged.push(past),
            Past::Flag(flag) => replayed.flags.push(flag),
            Past::Supply { change, .. } => replayed.supply.push(change),
            Past::TwinEpisodeEnd(_) => {}
        }
    }
    replayed
}

#[cfg(test)]
mod tests {
    use ipc_types::ExecOutcome;

    use super::*;

    fn timing(request_id: u64, skill: u8, seconds: f64) -> Record {
        Record::Timing {
            request_id: RequestId(request_id),
            state: AssemblyState(0),
            last: None,
            skill: PartId(skill),
            seconds,
        }
    }

    #[test]
    fn the_past_keeps_the_journals_order_of_executions_flags_and_twin_episodes() {
        let records = vec![
            Record::EpisodeEnd { phase: PlannerPhase::Twin, episode: 3 },
            timing(10, 0, 4.0),
            Record::Flag { state: AssemblyState(1), skill: PartId(2), set: true, reason: "jig".into() },
            protective_stop(11),
            Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: 1 },
            Record::ScopedFlag {
                state: AssemblyState(1),
                skill: PartId(2),
                set: false,
                exact_state: false,
                reason: String::new(),
            },
        ];
        let past = Past::from_journal(&records);
        assert_eq!(past.len(), 5, "a physical episode's end is not an event of the replay: {past:?}");
        assert_eq!(
            past[4],
            Past::Flag(FlagChange { state: AssemblyState(1), skill: PartId(2), set: false, exact_state: false })
        );
        assert_eq!(past[0], Past::TwinEpisodeEnd(3));
        assert!(matches!(&past[1], Past::Execution(e) if e.request_id == RequestId(10)
            && e.execution == Execution::Completed { duration_s: 4.0 }));
        assert_eq!(
            past[2],
            Past::Flag(FlagChange { state: AssemblyState(1), skill: PartId(2), set: true, exact_state: true }),
            "an older planner's flag covered its state alone"
        );
        assert!(matches!(&past[3], Past::Execution(e) if e.request_id == RequestId(11)
            && matches!(e.execution, Execution::Failed { .. }) && e.last == Some(PartId(0))));
    }

    /// Request `request_id`, skill 1 after skill 0 in state 1, ended in a protective stop.
    fn protective_stop(request_id: u64) -> Record {
        Record::ExecutionEnded {
            request_id: RequestId(request_id),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(1),
            outcome: ExecOutcome::ProtectiveStop,
            detail: "stop".into(),
        }
    }

    fn past(request_id: u64, state: u128, last: Option<u8>, skill: u8, seconds: f64) -> PastExecution {
        PastExecution {
            request_id: RequestId(request_id),
            state: AssemblyState(state),
            last: last.map(PartId),
            skill: PartId(skill),
            execution: Execution::Completed { duration_s: seconds },
        }
    }

    #[test]
    fn the_journals_executions_are_read_in_order_with_what_each_taught_and_nothing_else() {
        let records = vec![
            Record::Evaluation {
                query: ipc_wire::EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) },
                outcome: ipc_types::Outcome::Success,
                evidence: ipc_types::Evidence::none(),
                sim_time_s: 1.0,
            },
            timing(10, 0, 4.0),
            Record::Flag { state: AssemblyState(1), skill: PartId(2), set: true, reason: "jig".into() },
            protective_stop(11),
            Record::EpisodeEnd { phase: PlannerPhase::Robot, episode: 1 },
            // A second record of a request is still an execution the journal holds; `Past` replays it once.
            timing(10, 0, 4.0),
        ];
        let stopped = PastExecution {
            request_id: RequestId(11),
            state: AssemblyState(1),
            last: Some(PartId(0)),
            skill: PartId(1),
            execution: Execution::from_outcome(ExecOutcome::ProtectiveStop, 0.0, "stop"),
        };
        assert_eq!(
            PastExecution::from_journal(&records),
            vec![past(10, 0, None, 0, 4.0), stopped, past(10, 0, None, 0, 4.0)]
        );
    }

    #[test]
    fn a_replayed_choice_gets_the_journals_execution_and_the_flags_journalled_before_it() {
        let flag = FlagChange { state: AssemblyState(1), skill: PartId(2), set: true, exact_state: false };
        let held = SupplyChange { part: PartId(0), eta_s: 0.0 };
        let mut replay = VecDeque::from([
            Past::TwinEpisodeEnd(1),
            Past::Flag(flag),
            Past::Supply { change: held, while_held: true },
            Past::Execution(past(10, 0, None, 0, 4.0)),
            Past::Execution(past(11, 1, Some(0), 1, 5.0)),
        ]);
        let replayed = replay_choice(&mut replay, AssemblyState(0), None, PartId(0));
        assert_eq!(
            replayed,
            Replayed {
                execution: Some(Execution::Completed { duration_s: 4.0 }),
                flags: vec![flag],
                supply: vec![held],
                diverged: Vec::new(),
            }
        );
        assert_eq!(replay, VecDeque::from([Past::Execution(past(11, 1, Some(0), 1, 5.0))]), "the rest waits");
    }

    #[test]
    fn executions_the_agent_no_longer_chooses_are_handed_back_as_diverged() {
        // The same skill from another state, or after another skill, is another choice.
        let mut replay = VecDeque::from([
            Past::Execution(past(10, 1, None, 2, 4.0)),
            Past::Execution(past(11, 0, Some(1), 2, 4.5)),
            Past::Execution(past(12, 0, None, 2, 5.0)),
            Past::Execution(past(13, 4, Some(2), 0, 6.0)),
        ]);
        let replayed = replay_choice(&mut replay, AssemblyState(0), None, PartId(2));
        assert_eq!(replayed.execution, Some(Execution::Completed { duration_s: 5.0 }));
        assert_eq!(replayed.diverged, vec![past(10, 1, None, 2, 4.0), past(11, 0, Some(1), 2, 4.5)]);
        assert_eq!(replay.len(), 1);

        // No execution left matches: the whole rest is diverged, and the choice goes to the robot.
        let replayed = replay_choice(&mut replay, AssemblyState(0), None, PartId(1));
        assert_eq!(
            replayed,
            Replayed {
                execution: None,
                flags: Vec::new(),
                supply: Vec::new(),
                diverged: vec![past(13, 4, Some(2), 0, 6.0)]
            }
        );
        assert!(replay.is_empty());
        let nothing = replay_choice(&mut replay, AssemblyState(0), None, PartId(1));
        assert_eq!(nothing, Replayed { execution: None, flags: Vec::new(), supply: Vec::new(), diverged: Vec::new() });
    }

    #[test]
    fn a_rejected_sample_replays_as_the_interruption_it_was_and_blocks_and_unclaimed_results_not_at_all() {
        let records = vec![
            Record::RequestBlock { first: RequestId(crate::journal::FIRST_BLOCK) },
            Record::RejectedSample {
                request_id: RequestId(12),
                state: AssemblyState(0),
                last: None,
                skill: PartId(2),
                seconds: -9.2,
                reason: "a duration of -9.2 s is not positive".into(),
            },
            Record::UnclaimedResult {
                request_id: RequestId(u64::MAX),
                state: AssemblyState(0),
                last: None,
                skill: PartId(2),
                outcome: ExecOutcome::Completed,
                seconds: 4.0,
                reason: "outside every block".into(),
            },
            timing(13, 1, 4.0),
        ];
        let past = Past::from_journal(&records);
        assert_eq!(past.len(), 2, "{past:?}");
        assert!(matches!(&past[0], Past::Execution(e) if e.request_id == RequestId(12)
            && matches!(&e.execution, Execution::Interrupted { why } if why.contains("-9.2"))));
        assert!(matches!(&past[1], Past::Execution(e) if e.request_id == RequestId(13)));
    }

    #[test]
    fn a_request_journalled_twice_by_an_older_planner_is_replayed_once() {
        // The first record of a request wins; the agent learned from it, and only from it.
        let records = vec![timing(7, 0, 4.0), timing(8, 1, 5.0), timing(7, 0, 4.0), timing(9, 2, 6.0)];
        let ids: Vec<u64> = Past::from_journal(&records)
            .iter()
            .filter_map(|p| match p {
                Past::Execution(e) => Some(e.request_id.0),
                _ => None,
            })
            .collect();
        assert_eq!(ids, vec![7, 8, 9]);
    }
}
