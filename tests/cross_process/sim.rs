//! `twinplan sim`: the twin as a process, over iceoryx2: it answers, refuses what it must, and stops on SIGTERM.

use std::time::Duration;

use ipc_types::{AssemblyState, Outcome, PartId};
use ipc_wire::{CellFingerprint, EvalQuery, EvalRequest, TransportStatus};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::ipc::caller::EvalCaller;
use twinplan_tests::process::{Daemon, Signal};

use crate::TWINPLAN;

fn reference_fingerprint() -> CellFingerprint {
    ipc_types::cell::builtin::cranfield().map(|l| CellFingerprint::of(&l.cell)).unwrap_or_else(|e| panic!("{e}"))
}

fn start_sim(world: &IpcWorld, instance: u32) -> Daemon {
    let env = world.env();
    let mut env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    env.push(("TWINPLAN_LOG", "info"));
    let instance = instance.to_string();
    let log = world.path(&format!("sim-{instance}.log"));
    let sim = Daemon::start("sim", TWINPLAN, &["sim", "--instance", &instance], &env, &log);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "the simulator starts:\n{}", sim.log());
    sim
}

#[test]
fn a_simulator_answers_refuses_and_stops_on_sigterm() {
    let world = IpcWorld::new("sim");
    let mut sim = start_sim(&world, 3);
    let caller = EvalCaller::new(&world, "cranfield", 3);
    let fingerprint = reference_fingerprint();
    let wait = Duration::from_secs(10);

    let plate = AssemblyState::EMPTY.with(PartId(0));
    let shaft = PartId(5);
    let request = EvalRequest::new(1, fingerprint, EvalQuery::Skill { state: plate, skill: shaft });
    let answer = caller.call(request, wait).expect("the simulator answers");
    assert_eq!(answer.request_id, 1);
    assert_eq!(answer.status(), Ok(TransportStatus::Ok));
    assert_eq!(answer.result().map(|r| r.0), Ok(Outcome::Success));
    assert_eq!(answer.server_pid, sim.pid());
    assert_eq!(answer.server_instance, 3);

    // The same question gives the same answer, bit for bit.
    let again = caller.call(EvalRequest { request_id: 2, ..request }, wait).expect("a second answer");
    assert_eq!(again.result(), answer.result());

    let pendulum = EvalRequest::new(
        3,
        fingerprint,
        EvalQuery::Skill { state: plate.with(PartId(3)).with(shaft), skill: PartId(6) },
    );
    let blocked = caller.call(pendulum, wait).expect("an answer");
    let (outcome, evidence, _) = blocked.result().expect("a valid result");
    assert_eq!(outcome, Outcome::Collision);
    assert!(evidence.pair.as_ref().is_some_and(|p| p[1] == "round_peg_left"), "{evidence:?}");

    let other_cell = caller
        .call(EvalRequest { request_id: 4, cell_fingerprint: CellFingerprint(fingerprint.0 ^ 1), ..request }, wait);
    let other_cell = other_cell.expect("an answer");
    assert_eq!(other_cell.status(), Ok(TransportStatus::CellMismatch));
    assert_eq!(other_cell.cell_fingerprint, fingerprint);

    let malformed = caller.call(EvalRequest { request_id: 5, skill: 200, ..request }, wait).expect("an answer");
    assert_eq!(malformed.status(), Ok(TransportStatus::Malformed));

    sim.signal(Signal::TERM);
    let status = sim.wait_for_exit(Duration::from_secs(10)).expect("the simulator exits on SIGTERM");
    assert!(status.success(), "a clean exit: {status:?}\n{}", sim.log());
}
