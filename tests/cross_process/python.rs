//! A simulator in another language: `tests/python/sim_standin.py`, written from docs/wire.md alone with
//! iceoryx2's Python package, answers from the tables of `twinplan feasibility --list --list-transits`, and phase 1
//! through it learns what it learns through `twinplan sim`.
//!
//! They run the Python the test command's setup provides (`TWINPLAN_TEST_PYTHON`: a virtual environment with
//! `tests/setup/requirements.txt`, whose iceoryx2 is the Rust side's version).

use std::path::{Path, PathBuf};
use std::time::Duration;

use ipc_types::{AssemblyState, PartId};
use ipc_wire::{CellFingerprint, EvalQuery, EvalRequest, EvalResult, TransportStatus};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::ipc::caller::EvalCaller;
use twinplan_tests::learning::{assert_no_evaluation_twice, journalled_evaluations, phase1_in_process, snapshot_state};
use twinplan_tests::process::{Daemon, Signal};
use twinplan_tests::{provisioned, run, workspace};

use crate::TWINPLAN;

const SEED: u64 = 7;
const MAX_EPISODES: u64 = 20_000;
const LIMIT: Duration = Duration::from_secs(120);

fn reference() -> ipc_types::Cell {
    ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
}

/// The cell's name and fingerprint, as `twinplan check --format json` prints them.
fn cell_identity() -> (String, String) {
    let check = run(TWINPLAN, &["check", "--format", "json"]);
    assert_eq!(check.code, Some(0), "{}", check.stderr);
    let doc = check.json();
    let text = |key: &str| doc[key].as_str().unwrap_or_else(|| panic!("check prints {key}: {doc}")).to_string();
    (text("cell"), text("fingerprint"))
}

/// The stand-in's tables: every pair and every transit phase 1 can ask, from the real binary.
fn write_tables(world: &IpcWorld) -> PathBuf {
    let out = run(TWINPLAN, &["feasibility", "--list", "--list-transits", "--format", "json"]);
    assert_eq!(out.code, Some(0), "{}", out.stderr);
    let doc = out.json();
    assert!(doc["pairs"].as_array().is_some_and(|p| !p.is_empty()), "pairs are listed");
    assert!(doc["transits"].as_array().is_some_and(|t| !t.is_empty()), "transits are listed");
    let path = world.path("tables.json");
    std::fs::write(&path, &out.stdout).unwrap_or_else(|e| panic!("cannot write {}: {e}", path.display()));
    path
}

fn start_standin(world: &IpcWorld, python: &str, instance: u32, tables: &Path) -> Daemon {
    let (cell, fingerprint) = cell_identity();
    let script = workspace().join("tests/python/sim_standin.py").display().to_string();
    let tables = tables.display().to_string();
    let instance = instance.to_string();
    let args = [
        script.as_str(),
        "--cell-name",
        &cell,
        "--fingerprint",
        &fingerprint,
        "--instance",
        &instance,
        "--pairs",
        &tables,
        "--transits",
        &tables,
    ];
    let env = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let sim = Daemon::start("python-sim", python, &args, &env, &world.path("python-sim.log"));
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "the stand-in starts:\n{}", sim.log());
    sim
}

/// Stops the stand-in with SIGTERM; returns how many requests it served.
fn stop(sim: &mut Daemon) -> u64 {
    sim.signal(Signal::TERM);
    let status = sim.wait_for_exit(Duration::from_secs(10)).expect("the stand-in exits on SIGTERM");
    assert!(status.success(), "a clean exit: {status:?}\n{}", sim.log());
    let log = sim.log();
    assert!(!log.contains("not in the table"), "the planner asked only what the tables hold:\n{log}");
    assert!(log.contains("unknown=0"), "{log}");
    log.lines()
        .find_map(|l| l.split("served=").nth(1).and_then(|v| v.split_whitespace().next()?.parse().ok()))
        .unwrap_or_else(|| panic!("the stand-in says what it served:\n{log}"))
}

#[test]
fn phase1_through_a_python_simulator_learns_the_table_of_twinplan_sim() {
    let python = provisioned("TWINPLAN_TEST_PYTHON");
    let world = IpcWorld::new("python-sim");
    let tables = write_tables(&world);
    let mut sim = start_standin(&world, &python, 0, &tables);

    let data = world.path("data").display().to_string();
    let seed = SEED.to_string();
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let log = world.path("planner.log");
    let mut planner = Daemon::start("planner", TWINPLAN, &["planner", "--data", &data, "--seed", &seed], &env, &log);
    let status = planner.wait_for_exit(LIMIT).unwrap_or_else(|| {
        panic!("the planner finishes:\n{}\n--- stand-in\n{}", planner.log(), sim.log());
    });
    assert!(status.success(), "the planner succeeds: {status:?}\n{}\n--- stand-in\n{}", planner.log(), sim.log());

    let data = world.path("data");
    let expected = phase1_in_process(&reference(), SEED, MAX_EPISODES);
    let learned = snapshot_state(&data);
    assert_eq!(learned.pp, expected.pp, "the PP table through the Python simulator is the in-process one");
    assert_eq!(learned.counters.twin_episodes, expected.counters.twin_episodes);
    assert_eq!(learned.rng, expected.rng, "and the generator is in the same state");
    assert!(learned.phase1_settled());
    let journalled = assert_no_evaluation_twice(&data);
    assert!(journalled > 100, "phase 1 asked {journalled} evaluations");
    let transits = journalled_evaluations(&data).iter().filter(|q| matches!(q, EvalQuery::Transit { .. })).count();
    assert!(transits > 0, "the transits came through the stand-in too");

    let served = stop(&mut sim);
    assert!(served >= journalled as u64, "every journalled answer came from the stand-in: {served} < {journalled}");
}

/// The fields a caller reads from an ok answer, the interaction set it holds over among them.
fn meaning(result: &EvalResult) -> (u8, u8, u8, u8, [u64; 2], u8, String, [u64; 2]) {
    let (outcome, evidence, _) = result.result().unwrap_or_else(|e| panic!("a valid result: {e}"));
    let (kind, skill, previous, state, set) =
        (result.kind, result.skill, result.previous, result.state, result.interaction_set);
    (kind, skill, previous, outcome.code(), state, evidence.kind.code(), evidence.message, set)
}

#[test]
fn the_python_simulator_answers_and_refuses_like_twinplan_sim() {
    let python = provisioned("TWINPLAN_TEST_PYTHON");
    let world = IpcWorld::new("python-answers");
    let tables = write_tables(&world);
    let mut sim = start_standin(&world, &python, 2, &tables);
    let caller = EvalCaller::new(&world, "cranfield", 2);
    let cell = reference();
    let twin = twin_sim::Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
    let fingerprint = CellFingerprint::of(&cell);
    let wait = Duration::from_secs(10);

    let plate = AssemblyState::EMPTY.with(PartId(0));
    let queries = [
        EvalQuery::Skill { state: plate, skill: PartId(5) },
        // The pendulum hits a round peg placed before it: a failure with evidence.
        EvalQuery::Skill { state: plate.with(PartId(3)).with(PartId(5)), skill: PartId(6) },
        EvalQuery::Transit { state: AssemblyState::EMPTY, previous: None, skill: PartId(0) },
        EvalQuery::Transit { state: plate, previous: Some(PartId(0)), skill: PartId(5) },
    ];
    for (n, query) in queries.into_iter().enumerate() {
        let request = EvalRequest::new(n as u64 + 1, fingerprint, query);
        let answer = caller.call(request, wait).unwrap_or_else(|| panic!("an answer to {query:?}:\n{}", sim.log()));
        assert_eq!(answer.request_id, request.request_id);
        assert_eq!(answer.status(), Ok(TransportStatus::Ok), "{query:?}");
        assert_eq!((answer.server_pid, answer.server_instance), (sim.pid(), 2));
        let rust = twin_sim_daemon::answer(&request, &twin, &cell, (0, 2));
        assert_eq!(meaning(&answer), meaning(&rust), "{query:?}: the stand-in says what twinplan sim says");
    }

    let request = EvalRequest::new(10, fingerprint, queries[0]);
    let other = caller
        .call(EvalRequest { cell_fingerprint: CellFingerprint(fingerprint.0 ^ 1), ..request }, wait)
        .expect("an answer");
    assert_eq!(other.status(), Ok(TransportStatus::CellMismatch));
    assert_eq!(other.cell_fingerprint, fingerprint, "a mismatch says which cell the simulator has");
    for bad in [
        EvalRequest { skill: 9, ..request },
        EvalRequest { kind: 7, ..request },
        EvalRequest { state: [1 << 40, 0], ..request },
    ] {
        let refused = caller.call(bad, wait).expect("an answer");
        assert_eq!(refused.status(), Ok(TransportStatus::Malformed), "{bad:?}");
    }
    assert_eq!(stop(&mut sim), 4 + 1 + 3);
}
