//! `twinplan sim`: the twin as a process, serving its own evaluation service over iceoryx2.
//!
//! The simulator holds nothing but the loaded cell: it can be killed at any moment and a new one started, and the
//! planner (which owns every result) re-sends what went unanswered. It announces itself on the cell's announcement
//! service, then waits on one WaitSet for "a request is waiting" notifications (with a periodic tick, so a lost
//! notification costs at most one tick, and a re-announcement for planners that start later). Each request is
//! validated field by field; a request for another cell is answered `cell_mismatch`, an invalid one `malformed`,
//! never with a result. SIGTERM and SIGINT end the loop cleanly.

use std::time::{Duration, SystemTime, UNIX_EPOCH};

use iceoryx2::port::server::Server;
use iceoryx2::prelude::*;
use ipc_services::open::{self, ServiceError, failure};
use ipc_services::serve::serve_until_terminated;
use ipc_services::test_hooks::{self, SimFault};
use ipc_types::Outcome;
use ipc_types::cell::Cell;
use ipc_wire::{CellFingerprint, EvalQuery, EvalRequest, EvalResult, ServiceNames, SimAnnouncement, TransportStatus};

use twin_sim::{Twin, TwinError};

/// How the simulator process is set up.
#[derive(Debug, Clone)]
pub struct SimOptions {
    /// Which simulator this is; each serves `twinplan/<cell>/twin/<instance>/eval`.
    pub instance: u32,
    pub ipc_prefix: String,
    pub ipc_root: Option<String>,
    /// The WaitSet's tick: the longest a lost notification can delay a request, and the re-announcement period.
    pub tick: Duration,
}

#[derive(Debug, thiserror::Error)]
pub enum DaemonError {
    #[error(transparent)]
    Service(#[from] ServiceError),
    #[error(transparent)]
    Twin(#[from] TwinError),
    #[error("simulator instance {0} is out of range (at most {max})", max = open::MAX_SIMULATORS - 1)]
    Instance(u32),
}

/// Why the serving loop ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SimExit {
    /// SIGTERM or SIGINT.
    TerminationRequested,
}

/// Serves evaluations of `cell` until a termination request.
pub fn serve(cell: &Cell, options: &SimOptions) -> Result<SimExit, DaemonError> {
    if options.instance >= open::MAX_SIMULATORS {
        return Err(DaemonError::Instance(options.instance));
    }
    let twin = Twin::new(cell)?;
    let names = ServiceNames::new(&cell.name);
    let instance = options.instance;
    let node = open::node(&options.ipc_prefix, options.ipc_root.as_deref(), &format!("twinplan-sim-{instance}"))?;

    let eval_name = names.eval(instance);
    let eval = open::eval(&node, &names, instance)?;
    let server = eval.server_builder().create().map_err(failure("server", &eval_name))?;
    let requested_name = names.eval_requested(instance);
    let requested = open::event(&node, &requested_name)?;
    let listener = requested.listener_builder().create().map_err(failure("listener", &requested_name))?;
    let answered_name = names.eval_answered();
    let answered = open::event(&node, &answered_name)?;
    let notifier = answered.notifier_builder().create().map_err(failure("notifier", &answered_name))?;
    let announce_name = names.announcements();
    let announcements = open::announcements(&node, &names)?;
    let publisher = announcements.publisher_builder().create().map_err(failure("publisher", &announce_name))?;
    let announced_name = names.announced();
    let announced = open::event(&node, &announced_name)?;
    let announcer = announced.notifier_builder().create().map_err(failure("notifier", &announced_name))?;

    let announcement = SimAnnouncement {
        cell_fingerprint: CellFingerprint::of(cell),
        started_unix_ns: SystemTime::now().duration_since(UNIX_EPOCH).map_or(0, |d| d.as_nanos() as u64),
        pid: std::process::id(),
        instance,
    };
    let event_id = EventId::new(instance as usize + 1);
    let announce = || -> Result<(), ServiceError> {
        publisher.send_copy(announcement).map_err(|e| ServiceError::new("publish", &announce_name, e))?;
        announcer.notify_with_custom_event_id(event_id).map_err(|e| ServiceError::new("notify", &announced_name, e))?;
        Ok(())
    };
    announce()?;
    tracing::info!(instance, cell = %cell.name, fingerprint = %cell.fingerprint, pid = announcement.pid, "simulator serving");
    ipc_services::supervision::ready(&format!("simulator {instance} serving cell {}", cell.name));

    let server_id = (announcement.pid, instance);
    let mut served: u64 = 0;
    serve_until_terminated(&listener, &requested_name, options.tick, || -> Result<(), DaemonError> {
        let answered = drain(&server, &twin, cell, server_id, &eval_name)?;
        if answered > 0 {
            served += answered;
            notifier.notify_with_custom_event_id(event_id).map_err(failure("notify", &answered_name))?;
        }
        // Again every turn: a planner started after this simulator hears of it within a tick.
        announce()?;
        Ok(())
    })?;
    tracing::info!(instance, served, "simulator stopping on a termination request");
    Ok(SimExit::TerminationRequested)
}

/// Answers every waiting request; returns how many.
fn drain(
    server: &Server<ipc::Service, EvalRequest, (), EvalResult, ()>,
    twin: &Twin<'_>,
    cell: &Cell,
    server_id: (u32, u32),
    service: &str,
) -> Result<u64, ServiceError> {
    let mut count = 0;
    while let Some(active) = server.receive().map_err(|e| ServiceError::new("receive", service, e))? {
        stall_once_for_test();
        let request = *active.payload();
        let result = answer(&request, twin, cell, server_id);
        active.send_copy(result).map_err(|e| ServiceError::new("respond", service, e))?;
        count += 1;
    }
    Ok(count)
}

/// The test hook `TWINPLAN_TEST_SIM_STALL_FIRST_ANSWER_MS=N`: this process's first answer comes N ms late, as from a
/// simulator on a loaded machine that misses the planner's deadline once and then keeps up.
fn stall_once_for_test() {
    static STALLED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    if STALLED.swap(true, std::sync::atomic::Ordering::Relaxed) {
        return;
    }
    if let Some(ms) = ipc_services::test_hooks::armed_number("TWINPLAN_TEST_SIM_STALL_FIRST_ANSWER_MS") {
        std::thread::sleep(std::time::Duration::from_millis(ms));
    }
}

/// The answer to one request: a refusal for another cell or an invalid request, else the twin's evaluation.
pub fn answer(request: &EvalRequest, twin: &Twin<'_>, cell: &Cell, server_id: (u32, u32)) -> EvalResult {
    let fingerprint = CellFingerprint::of(cell);
    if request.cell_fingerprint != fingerprint {
        tracing::warn!(request = request.request_id, asked = %request.cell_fingerprint,
            loaded = %cell.fingerprint, "request for another cell");
        return EvalResult::refusal(request, TransportStatus::CellMismatch, fingerprint, server_id);
    }
    let query = match request.query(cell.part_count()) {
        Ok(query) => query,
        Err(why) => {
            tracing::warn!(request = request.request_id, %why, "malformed evaluation request");
            return EvalResult::refusal(request, TransportStatus::Malformed, fingerprint, server_id);
        }
    };
    let locality = twin.locality();
    let (evaluation, interaction_set) = match query {
        EvalQuery::Skill { state, skill } => {
            let evaluation = match test_hooks::sim_fault(state.0, skill.0) {
                Some(SimFault::Crash) => test_hooks::die_by_segfault("the simulator, asked the armed pair"),
                Some(SimFault::Panic) => {
                    twin.evaluate_skill_after(state, skill, || panic!("test hook: a panic inside the evaluation"))
                }
                None => twin.evaluate_skill(state, skill),
            };
            let set = locality.answer_set(skill, evaluation.full_scene_fallback);
            (evaluation, set)
        }
        EvalQuery::Transit { state, previous, skill } => {
            (twin.evaluate_transit(state, previous, skill), locality.transit_set(previous, skill))
        }
    };
    if evaluation.outcome == Outcome::Error {
        tracing::warn!(request = request.request_id, query = ?query, evidence = %evaluation.evidence.message,
            "the evaluation could not run: answered error");
    }
    EvalResult::answer(
        request,
        evaluation.outcome,
        &evaluation.evidence,
        evaluation.sim_time_s,
        interaction_set,
        server_id,
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use ipc_types::{AssemblyState, PartId};

    #[test]
    fn answers_refuse_another_cell_and_malformed_requests() {
        let loaded = ipc_types::cell::builtin::cranfield().unwrap_or_else(|e| panic!("{e}"));
        let cell = &loaded.cell;
        let twin = Twin::new(cell).unwrap_or_else(|e| panic!("{e}"));
        let fp = CellFingerprint::of(cell);
        let ok = EvalRequest::new(1, fp, EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) });
        let r = answer(&ok, &twin, cell, (1, 0));
        assert_eq!(r.status(), Ok(TransportStatus::Ok));
        assert_eq!(r.result().map(|r| r.0), Ok(Outcome::Success));
        assert_eq!(r.interaction_set(PartId(0), cell.part_count()), Ok(twin.locality().skill_set(PartId(0))));
        let transit = EvalRequest::new(
            2,
            fp,
            EvalQuery::Transit { state: AssemblyState::EMPTY, previous: Some(PartId(1)), skill: PartId(0) },
        );
        let r = answer(&transit, &twin, cell, (1, 0));
        assert_eq!(r.interaction_set, twin.locality().transit_set(Some(PartId(1)), PartId(0)).words());

        let other = EvalRequest { cell_fingerprint: CellFingerprint(fp.0 ^ 1), ..ok };
        let r = answer(&other, &twin, cell, (1, 0));
        assert_eq!(r.status(), Ok(TransportStatus::CellMismatch));
        assert_eq!(r.cell_fingerprint, fp, "a mismatch says which cell the simulator has");

        for bad in
            [EvalRequest { skill: 9, ..ok }, EvalRequest { kind: 7, ..ok }, EvalRequest { state: [0, 1 << 40], ..ok }]
        {
            assert_eq!(answer(&bad, &twin, cell, (1, 0)).status(), Ok(TransportStatus::Malformed));
        }
    }
}
