//! A poison evaluation is an outcome, not a crash: a simulator whose evaluation panics
//! answers `error` and keeps serving; a pair that kills every simulator it reaches (SIGSEGV, by test hook, every
//! time it is asked) is journalled `error` after the second death, and phase 1 finishes.

use std::path::Path;
use std::time::{Duration, Instant};

use ipc_types::{AssemblyState, EvidenceKind, Outcome, PartId};
use ipc_wire::{CellFingerprint, EvalQuery, EvalRequest, TransportStatus};
use planner_daemon::journal::{self, Record};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::ipc::caller::EvalCaller;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

/// The pair the hooks arm: square_peg_left with only faceplate_bottom assembled. Phase 1 asks it early, and other
/// orders (the right peg first) still complete the assembly without it.
const POISON: &str = "0x1:1";

fn poison_query() -> EvalQuery {
    EvalQuery::Skill { state: AssemblyState::EMPTY.with(PartId(0)), skill: PartId(1) }
}

fn start(world: &IpcWorld, name: &str, args: &[&str], hooks: &[(&'static str, &str)]) -> Daemon {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    env.extend(hooks.iter().map(|(k, v)| (*k, v.to_string())));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

fn start_sim(world: &IpcWorld, name: &str, hooks: &[(&'static str, &str)]) -> Daemon {
    let sim = start(world, name, &["sim", "--instance", "0"], hooks);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "{name} starts:\n{}", sim.log());
    sim
}

fn journalled(data: &Path, query: EvalQuery) -> Vec<(Outcome, String)> {
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap_or_else(|e| panic!("{e}"));
    records
        .iter()
        .filter_map(Record::evaluation)
        .filter(|e| e.query == query)
        .map(|e| (e.outcome, e.evidence.message.clone()))
        .collect()
}

#[test]
fn a_panicking_evaluation_is_answered_error_and_the_simulator_keeps_serving() {
    let world = IpcWorld::new("sim-panic");
    let mut sim = start_sim(&world, "sim", &[("TWINPLAN_TEST_SIM_PANIC_ON", POISON)]);
    let caller = EvalCaller::new(&world, "cranfield", 0);
    let fingerprint =
        ipc_types::cell::builtin::cranfield().map(|l| CellFingerprint::of(&l.cell)).unwrap_or_else(|e| panic!("{e}"));
    let wait = Duration::from_secs(10);
    let answer = caller.call(EvalRequest::new(1, fingerprint, poison_query()), wait).expect("an answer, not a death");
    assert_eq!(answer.status(), Ok(TransportStatus::Ok));
    let (outcome, evidence, _) = answer.result().expect("a valid result");
    assert_eq!(outcome, Outcome::Error);
    assert_eq!(evidence.kind, EvidenceKind::SimulationError);
    assert!(
        evidence.message.contains("panicked while building the scene")
            && evidence.message.contains("a panic inside the evaluation"),
        "the evidence names the stage and the panic's message: {}",
        evidence.message
    );
    // Still serving, and a healthy pair is still a success.
    let healthy = EvalQuery::Skill { state: AssemblyState::EMPTY, skill: PartId(0) };
    let answer = caller.call(EvalRequest::new(2, fingerprint, healthy), wait).expect("the simulator still serves");
    assert_eq!(answer.result().map(|r| r.0), Ok(Outcome::Success));
    assert!(sim.wait_for_exit(Duration::from_millis(200)).is_none(), "the simulator lives:\n{}", sim.log());
    let log = sim.log();
    assert!(!log.contains("RUST_BACKTRACE"), "the panic is not printed as a crash:\n{log}");
    assert!(log.contains("answered error"), "the error is logged:\n{log}");
}

#[test]
fn phase1_finishes_through_a_simulator_that_segfaults_on_one_pair() {
    let world = IpcWorld::new("sim-segv");
    let hooks = [("TWINPLAN_TEST_SIM_CRASH_ON", POISON)];
    let mut sim = start_sim(&world, "sim-0", &hooks);
    let data = world.path("data");
    let data_arg = data.display().to_string();
    let mut planner = start(&world, "planner", &["planner", "--data", &data_arg, "--eval-timeout-ms", "5000"], &[]);
    let deadline = Instant::now() + Duration::from_secs(180);
    let mut deaths = 0;
    let status = loop {
        assert!(Instant::now() < deadline, "phase 1 finishes:\n{}", planner.log());
        if let Some(status) = planner.wait_for_exit(Duration::from_millis(20)) {
            break status;
        }
        // The supervisor's part: a simulator that died is started again, with the same hook.
        if let Some(died) = sim.wait_for_exit(Duration::ZERO) {
            use std::os::unix::process::ExitStatusExt;
            assert_eq!(died.signal(), Some(libc::SIGSEGV), "it died by SIGSEGV:\n{}", sim.log());
            deaths += 1;
            assert!(deaths <= 2, "the pair is not asked after the second death:\n{}", planner.log());
            sim = start_sim(&world, &format!("sim-{deaths}"), &hooks);
        }
    };
    assert!(status.success(), "the planner finishes phase 1: {status:?}\n{}", planner.log());
    assert_eq!(deaths, 2, "the simulator died twice, then the pair was not asked again");
    let records = journalled(&data, poison_query());
    assert_eq!(records.len(), 1, "the pair is journalled once: {records:?}");
    assert_eq!(records[0].0, Outcome::Error);
    assert!(records[0].1.contains("the simulator died twice evaluating it"), "{}", records[0].1);
    let learned = twinplan_tests::learning::snapshot_state(&data);
    assert!(learned.phase1_settled(), "phase 1 settled on the rest of the map");

    // A restarted planner replays the same decision from its journal: nothing is asked of the pair again.
    let mut again = start(&world, "planner-again", &["planner", "--data", &data_arg], &[]);
    let status = again.wait_for_exit(Duration::from_secs(60)).expect("the second planner finishes");
    assert!(status.success(), "{}", again.log());
    assert_eq!(journalled(&data, poison_query()).len(), 1);
    assert!(sim.wait_for_exit(Duration::ZERO).is_none(), "the simulator was not asked the pair again");
}

#[test]
fn run_finishes_on_a_cell_with_a_pair_that_kills_every_simulator_and_shows_it() {
    let world = IpcWorld::new("run-segv");
    let data = world.path("run-data");
    let data_arg = data.display().to_string();
    let stdout = world.path("run.json");
    let mut env = world.env();
    env.push(("TWINPLAN_TEST_SIM_CRASH_ON", POISON.to_string()));
    // A second pair whose evaluation panics inside the twin: caught there, answered error at once.
    env.push(("TWINPLAN_TEST_SIM_PANIC_ON", "0x0:3".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let args = ["run", "--data", &data_arg, "--format", "json"];
    let mut run = Daemon::start_split("run", TWINPLAN, &args, &env, &stdout, &world.path("run.log"));

    // While it runs, the planner's status counts the pairs that could not be simulated.
    let deadline = Instant::now() + Duration::from_secs(240);
    let mut status_seen = false;
    let status = loop {
        assert!(Instant::now() < deadline, "run finishes:\n{}", run.log());
        if let Some(status) = run.wait_for_exit(Duration::from_millis(100)) {
            break status;
        }
        if !status_seen {
            let (code, out, _) = world.operator(TWINPLAN, &["status"]);
            if code == Some(0)
                && let Ok(doc) = serde_json::from_str::<serde_json::Value>(&out)
            {
                status_seen = doc["planner"]["simulation_errors"].as_u64() == Some(2);
            }
        }
    };
    let out = std::fs::read_to_string(&stdout).unwrap_or_default();
    assert!(status.success(), "run succeeds: {status:?}\n{out}\n{}", run.log());
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{e}:\n{out}"));
    let errors: Vec<&str> =
        doc["simulation_errors"].as_array().map_or(Vec::new(), |a| a.iter().filter_map(|e| e.as_str()).collect());
    assert_eq!(errors.len(), 2, "both poison pairs are reported: {errors:?}");
    assert!(
        errors.iter().any(|e| e.starts_with("square_peg_left with faceplate_bottom assembled")
            && e.contains("the simulator died twice evaluating it")),
        "{errors:?}"
    );
    assert!(errors.iter().any(|e| e.contains("a panic inside the evaluation")), "{errors:?}");
    assert!(!doc["plan"].as_array().is_none_or(|p| p.is_empty()), "a plan is learned around them: {doc}");
    assert!(status_seen, "the status showed the two pairs while the planner ran");

    // And the report names them.
    let page = world.path("report");
    let out = std::process::Command::new(TWINPLAN)
        .args(["report", "--data", &data_arg, "--format", "json", "--out"])
        .arg(&page)
        .output()
        .expect("report runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let summary: serde_json::Value = serde_json::from_slice(&out.stdout).expect("one JSON document");
    assert_eq!(summary["simulation_errors"].as_array().map(Vec::len), Some(2), "{summary}");
    let html = std::fs::read_to_string(page.join("report.html")).expect("the page");
    assert!(html.contains("simulation errors") && html.contains("died twice evaluating it"));
}
