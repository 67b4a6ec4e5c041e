//! The bridge's answers, through the real UR adapter and the controller simulator over loopback TCP: a result is in
//! the outbox before it is answered, a repeated request is answered from there without a second run, collect and
//! acknowledge empty the outbox in order, and the outbox survives a restart.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::Duration;

use controller_sim::run_log;
use ipc_types::cell::builtin::cranfield;
use ipc_types::{AssemblyState, ExecOutcome, PartId};
use ipc_wire::{BridgeQuery, BridgeRequest, CellFingerprint, MotionFingerprint, TransportStatus};
use robot_bridge::daemon::{Bridge, StoredResult};
use robot_bridge::outbox::Outbox;
use robot_bridge::state::Backoff;
use robot_bridge::ur::adapter::UrController;
use support::Sim;

mod support;

fn request(id: u64, query: BridgeQuery) -> BridgeRequest {
    let cell = cranfield().unwrap().cell;
    BridgeRequest::new(id, CellFingerprint::of(&cell), MotionFingerprint::of(&cell), 1, query)
}

fn execute(id: u64, skill: u8, previous: Option<u8>, assembled: u128) -> BridgeRequest {
    request(
        id,
        BridgeQuery::Execute {
            skill: PartId(skill),
            previous: previous.map(PartId),
            assembled: AssemblyState(assembled),
        },
    )
}

#[test]
fn results_are_stored_before_they_are_answered_and_never_run_twice() {
    let dir = tempfile::tempdir().unwrap();
    let cell = cranfield().unwrap().cell;
    let sim = Sim::start(&[], 200.0, 2);
    let log = sim.log.clone();
    let backoff = Backoff { first: Duration::from_millis(20), max: Duration::from_millis(100), attempts: 3 };
    let controller = UrController::new(sim.address(), cell.clone(), backoff);
    let outbox_dir = dir.path().join("outbox");
    let mut bridge = Bridge::new(controller, Outbox::open(&outbox_dir).unwrap(), &cell);

    let (home, sample) = bridge.answer(&request(10, BridgeQuery::Home));
    let home = home.decode(cell.part_count()).unwrap();
    assert_eq!(home.status, TransportStatus::Ok);
    assert!(home.result.as_ref().unwrap().is_home());
    assert!(sample.is_none() || home.result.as_ref().unwrap().outcome == ExecOutcome::Completed);

    let (first, sample) = bridge.answer(&execute(11, 0, None, 0));
    let first = first.decode(cell.part_count()).unwrap();
    let record = first.result.clone().unwrap();
    assert_eq!(record.outcome, ExecOutcome::Completed, "{}", first.detail);
    assert_eq!(record.skill, Some(PartId(0)));
    assert_eq!(first.pending, 2, "home and the skill wait for acknowledgement");
    let timing = sample.expect("a completed skill is published").decode(cell.part_count()).unwrap();
    assert_eq!(timing.duration_s, record.duration_s);
    // In the outbox before the answer left.
    let stored: Option<StoredResult> = Outbox::open(&outbox_dir).unwrap().get(11).unwrap();
    assert_eq!(stored.unwrap().record, record);

    // The same request again (the planner timed out): the stored answer, no second program.
    let (again, _) = bridge.answer(&execute(11, 0, None, 0));
    assert_eq!(again.decode(cell.part_count()).unwrap().result.unwrap(), record);
    assert_eq!(run_log::read(&log).unwrap().len(), 2, "home and one skill ran");

    // A restarted bridge has the same outbox; collect gives the oldest, acknowledge removes it once.
    drop(bridge);
    let controller = UrController::new(sim.address(), cell.clone(), backoff);
    let mut bridge = Bridge::new(controller, Outbox::open(&outbox_dir).unwrap(), &cell);
    let (collected, _) = bridge.answer(&request(12, BridgeQuery::Collect));
    let collected = collected.decode(cell.part_count()).unwrap();
    assert_eq!(collected.result.unwrap().request_id, 10);
    for (ack, id, found) in [(13, 10, true), (14, 10, false), (15, 11, true)] {
        let (reply, _) = bridge.answer(&request(ack, BridgeQuery::Acknowledge { request_id: id }));
        assert_eq!(reply.decode(cell.part_count()).unwrap().found, found, "ack of {id}");
    }
    let (empty, _) = bridge.answer(&request(16, BridgeQuery::Collect));
    let empty = empty.decode(cell.part_count()).unwrap();
    assert_eq!((empty.result, empty.pending), (None, 0));

    // Another cell's request, and one that does not validate, are refused without running anything.
    let other = BridgeRequest {
        cell_fingerprint: CellFingerprint(CellFingerprint::of(&cell).0 ^ 1),
        ..execute(17, 1, None, 1)
    };
    assert_eq!(bridge.answer(&other).0.decode(cell.part_count()).unwrap().status, TransportStatus::CellMismatch);
    let motion = BridgeRequest { motion_fingerprint: MotionFingerprint(0), ..execute(18, 1, None, 1) };
    assert_eq!(bridge.answer(&motion).0.decode(cell.part_count()).unwrap().status, TransportStatus::CellMismatch);
    let bad = BridgeRequest { skill: 40, ..execute(19, 1, None, 1) };
    assert_eq!(bridge.answer(&bad).0.decode(cell.part_count()).unwrap().status, TransportStatus::Malformed);
    assert_eq!(run_log::read(&log).unwrap().len(), 2);
}
