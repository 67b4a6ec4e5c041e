//! The UR adapter against the controller simulator over loopback TCP: measured durations against the
//! simulator's own run log, each injected fault's classification, and recovery after it.

#![allow(clippy::unwrap_used, clippy::expect_used)]

use std::time::{Duration, Instant};

use controller_sim::RunOutcome;
use ipc_types::cell::builtin::cranfield;
use ipc_types::{ExecOutcome, PartId};
use robot_bridge::controller::{Controller, ControllerError};
use robot_bridge::state::{Backoff, BridgeState, Fault, Motion};
use robot_bridge::ur::adapter::UrController;
use support::Sim;

mod support;

fn controller(sim: &Sim) -> UrController {
    let backoff = Backoff { first: Duration::from_millis(20), max: Duration::from_millis(200), attempts: 5 };
    UrController::new(sim.address(), cranfield().unwrap().cell, backoff)
}

fn skill(k: u8) -> Motion {
    Motion::Skill(PartId(k))
}

#[test]
fn measured_durations_are_the_controllers_own_at_time_scales_10_and_1000() {
    for scale in [10.0, 1000.0] {
        let sim = Sim::start(&[], scale, 11);
        let mut c = controller(&sim);
        let mut runs = vec![c.execute(Motion::Home, 1).unwrap()];
        for (tag, k) in [(2, 0), (3, 1), (4, 2)] {
            runs.push(c.execute(skill(k), tag).unwrap());
        }
        assert_eq!(c.state(), BridgeState::Idle);
        // The adapter hears a program end over RTDE before the simulator has appended its record: wait for it.
        let records = sim.wait_records(runs.len());
        assert_eq!(records.len(), runs.len());
        for (run, record) in runs.iter().zip(&records) {
            assert_eq!(run.outcome, ExecOutcome::Completed, "{}: {}", record.name, run.detail);
            assert_eq!(record.outcome, RunOutcome::Completed);
            let logged = record.end - record.start;
            assert!((run.duration_s() - logged).abs() <= 2e-3, "scale {scale}: {} vs {logged}", run.duration_s());
            assert!(record.skill.is_none() || run.duration_s() > 0.5, "a skill takes seconds of controller time");
        }
        // The tool ends where the skill's last waypoint is, in the cell's frame.
        let cell = cranfield().unwrap().cell;
        let end = cell.skill(PartId(2)).waypoints.last().unwrap().pose.translation.vector;
        let got = runs[3].final_pose.unwrap().translation.vector;
        assert!((got - end).norm() < 1e-6, "{got:?} vs {end:?}");
        assert_eq!(records[1].name, "skill_0_2", "programs carry the request's tag");
    }
}

/// Clears a protective stop, waiting out the controller's hold (5 s of controller time) if asked too early.
fn clear(c: &mut UrController) {
    let deadline = Instant::now() + Duration::from_secs(10);
    loop {
        match c.clear_fault() {
            Ok(()) => return,
            Err(ControllerError::Recovery { detail, .. }) if Instant::now() < deadline => {
                assert!(detail.contains("5s after occurrence") || detail.contains("still"), "{detail}");
                std::thread::sleep(Duration::from_millis(20));
            }
            Err(e) => panic!("{e}"),
        }
    }
}

#[test]
fn a_protective_stop_holds_the_bridge_until_an_operator_clears_it() {
    let sim = Sim::start(&["protective-stop@skill=1,segment=2"], 100.0, 11);
    let mut c = controller(&sim);
    assert_eq!(c.execute(skill(0), 1).unwrap().outcome, ExecOutcome::Completed);
    let stopped = c.execute(skill(1), 2).unwrap();
    assert_eq!(stopped.outcome, ExecOutcome::ProtectiveStop, "{}", stopped.detail);
    assert_eq!(c.state(), BridgeState::Faulted(Fault::ProtectiveStop));
    let refused = c.execute(skill(2), 3).unwrap_err();
    assert!(matches!(refused, ControllerError::NotAllowed(_)), "{refused}");

    // A bridge restarted now comes up faulted too: the stop is the controller's, not the bridge's memory.
    let mut again = controller(&sim);
    again.connect().unwrap();
    assert_eq!(again.state(), BridgeState::Faulted(Fault::ProtectiveStop));
    drop(again);

    clear(&mut c);
    assert_eq!(c.state(), BridgeState::Idle);
    assert_eq!(c.execute(Motion::Home, 4).unwrap().outcome, ExecOutcome::Completed);
    assert_eq!(c.execute(skill(1), 5).unwrap().outcome, ExecOutcome::Completed, "the fault fired once");
    let records = sim.wait_records(4);
    let outcomes: Vec<RunOutcome> = records.iter().map(|r| r.outcome).collect();
    // The paused program was ended, never resumed: it has its one record, of the stop.
    assert_eq!(
        outcomes,
        [RunOutcome::Completed, RunOutcome::ProtectiveStop, RunOutcome::Completed, RunOutcome::Completed]
    );
}

#[test]
fn an_emergency_stop_is_recovered_on_acknowledgement() {
    let sim = Sim::start(&["estop@skill=1"], 100.0, 11);
    let mut c = controller(&sim);
    let stopped = c.execute(skill(1), 1).unwrap();
    assert_eq!(stopped.outcome, ExecOutcome::EmergencyStop, "{}", stopped.detail);
    assert_eq!(c.state(), BridgeState::Faulted(Fault::EmergencyStop));
    c.clear_fault().unwrap();
    assert_eq!(c.execute(Motion::Home, 2).unwrap().outcome, ExecOutcome::Completed);
}

#[test]
fn runtime_exceptions_timeouts_and_refusals_are_classified_and_the_next_skill_runs() {
    let sim = Sim::start(&["runtime-exception@skill=1,segment=1", "never-ends@skill=2"], 100.0, 11);
    let mut c = controller(&sim);
    let failed = c.execute(skill(1), 1).unwrap();
    assert_eq!(failed.outcome, ExecOutcome::RuntimeException);
    assert!(failed.detail.contains("line"), "{}", failed.detail);
    assert_eq!(c.state(), BridgeState::Idle);
    let hung = c.execute(skill(2), 2).unwrap();
    assert_eq!(hung.outcome, ExecOutcome::Timeout, "{}", hung.detail);
    assert_eq!(c.execute(Motion::Home, 3).unwrap().outcome, ExecOutcome::Completed);
    assert_eq!(c.execute(skill(2), 4).unwrap().outcome, ExecOutcome::Completed);
    let records = sim.wait_records(4);
    assert_eq!(records[1].outcome, RunOutcome::Stopped, "the hung program was stopped");

    let local = Sim::start(&["local-mode"], 100.0, 11);
    let mut c = controller(&local);
    let refused = c.execute(Motion::Home, 1).unwrap();
    assert_eq!(refused.outcome, ExecOutcome::Rejected);
    assert!(refused.detail.contains("local control"), "{}", refused.detail);
}

#[test]
fn a_dropped_connection_loses_the_skill_and_the_next_one_runs_after_reconnecting() {
    let sim = Sim::start(&["drop@skill=1"], 100.0, 11);
    let mut c = controller(&sim);
    let lost = c.execute(skill(1), 1).unwrap();
    assert_eq!(lost.outcome, ExecOutcome::ConnectionLost, "{}", lost.detail);
    assert_eq!(c.state(), BridgeState::Disconnected);
    let home = c.execute(Motion::Home, 2).unwrap();
    assert_eq!(home.outcome, ExecOutcome::Completed, "{}", home.detail);
    assert_eq!(c.execute(skill(1), 3).unwrap().outcome, ExecOutcome::Completed);
    // The lost skill was never sent again: one program named after request 1.
    let records = sim.wait_records(3);
    assert_eq!(records.iter().filter(|r| r.name == "skill_1_1").count(), 1);
}

#[test]
fn an_unreachable_controller_is_an_error_after_bounded_attempts() {
    let sim = Sim::start(&[], 100.0, 11);
    let mut c = controller(&sim);
    drop(sim);
    let t = Instant::now();
    let e = c.execute(Motion::Home, 1).unwrap_err();
    assert!(e.is_unreachable(), "{e}");
    assert!(e.to_string().contains("5 attempts"), "{e}");
    assert!(t.elapsed() < Duration::from_secs(10));
    assert_eq!(c.state(), BridgeState::Disconnected);
}
