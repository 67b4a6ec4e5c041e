//! `twinplan status` while the process set runs: what the robot does now (the running skill in most polls of phase
//! 2, its episode, step and the parts assembled), every role once with its pid, an answer while the bridge hangs,
//! and a protective stop named by skill, with the command that ends the wait, in the status, the log, the journal
//! and the run's summary; a flag that answers with what it changed, listed with its reason and time, and
//! journalled with its history.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::{Duration, Instant};

use child_process::{Signal, send_signal};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::logged_pid;
use twinplan_tests::run_process::RunProcess;

use crate::TWINPLAN;

const LIMIT: Duration = Duration::from_secs(240);

fn start_run(world: &IpcWorld, args: &[&str]) -> RunProcess {
    RunProcess::start(world, TWINPLAN, "run", args, &[])
}

fn episodes_done(data: &Path) -> usize {
    std::fs::read_to_string(data.join("phase2.jsonl")).map_or(0, |t| t.lines().count())
}

fn status(world: &IpcWorld) -> Option<serde_json::Value> {
    let (code, out, _) = world.operator(TWINPLAN, &["status"]);
    (code == Some(0)).then(|| serde_json::from_str(&out).unwrap())
}

fn wait_for(what: &str, mut found: impl FnMut() -> Option<serde_json::Value>) -> serde_json::Value {
    let deadline = Instant::now() + LIMIT;
    loop {
        if let Some(v) = found() {
            return v;
        }
        assert!(Instant::now() < deadline, "{what} in time");
        std::thread::sleep(Duration::from_millis(50));
    }
}

fn names(v: &serde_json::Value) -> Vec<String> {
    v.as_array().unwrap_or_else(|| panic!("a list: {v}")).iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

#[test]
fn status_names_the_running_skill_in_most_polls_of_phase_2_and_answers_while_the_bridge_hangs() {
    let world = IpcWorld::new("status-live");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let part_names: Vec<String> = cell.parts.iter().map(|p| p.name.clone()).collect();
    let episodes = 3;
    let mut run = start_run(&world, &["--strategy", "model", "--episodes", &episodes.to_string(), "--time-scale", "4"]);
    let first = wait_for("phase 2 with the robot started", || {
        status(&world).filter(|s| s["planner"]["phase"] == "phase 2" && s["robot"].is_object())
    });

    // Every role once, with the pid the role's own log gives.
    let roles: Vec<String> =
        first["processes"].as_array().unwrap().iter().map(|p| p["role"].as_str().unwrap().into()).collect();
    let mut counted: BTreeMap<&str, usize> = BTreeMap::new();
    for role in &roles {
        *counted.entry(role.as_str()).or_default() += 1;
    }
    for role in ["controller simulator", "bridge", "simulator 0", "planner"] {
        assert_eq!(counted.get(role), Some(&1), "{role} listed once: {first:#}");
    }
    let pid_of = |role: &str| {
        first["processes"].as_array().unwrap().iter().find(|p| p["role"] == role).map(|p| p["pid"].as_u64().unwrap())
    };
    let planner_pid = logged_pid(&run.data.join("logs/planner.log"), "planner started").unwrap();
    assert_eq!(pid_of("planner"), Some(u64::from(planner_pid)), "{first:#}");

    // Polled through phase 2: most polls find a skill running, and each names a part, an episode, a step, and the
    // parts assembled without the running one.
    let (mut polls, mut running, mut steps) = (0, 0, std::collections::BTreeSet::new());
    let mut bridge_executing = 0;
    let mut hung_checked = false;
    while episodes_done(&run.data) < episodes {
        let Some(s) = status(&world) else { continue };
        if s["planner"]["phase"] != "phase 2" || !s["robot"].is_object() {
            continue;
        }
        polls += 1;
        let robot = &s["robot"];
        let episode = robot["episode"].as_u64().unwrap();
        assert!((1..=episodes as u64).contains(&episode), "{s:#}");
        let assembled = names(&robot["assembled"]);
        assert!(assembled.iter().all(|a| part_names.contains(a)), "{s:#}");
        if let Some(skill) = robot["running_skill"].as_str() {
            running += 1;
            assert!(part_names.iter().any(|p| p == skill), "a part of the cell: {s:#}");
            assert!(!assembled.iter().any(|a| a == skill), "the running skill is not assembled yet: {s:#}");
            let step = robot["step"].as_u64().unwrap();
            assert!(step >= 1 && step as usize <= part_names.len(), "{s:#}");
            assert_eq!(step as usize, assembled.len() + 1, "step k runs with k - 1 parts assembled: {s:#}");
            steps.insert((episode, step));
            // The bridge publishes from its own thread: during a motion it says so.
            bridge_executing += usize::from(s["bridge"]["state"] == "executing");
        }
        assert!(s["waiting_on_operator"].is_null(), "the simulated cell resets itself: {s:#}");
        if !hung_checked && s["planner"]["physical_episodes"].as_u64().is_some_and(|n| n >= 1) {
            // After the first episode the plan has changed once, with its reason.
            let change = &s["last_plan_change"];
            assert!(change["at"].as_str().is_some_and(|t| t.ends_with('Z')), "{s:#}");
            assert!(change["why"].as_str().is_some_and(|w| w.starts_with("episode ")), "{s:#}");
            // The bridge hangs (stopped, not killed): the planner's status still answers.
            let bridge = pid_of("bridge").unwrap() as u32;
            send_signal(bridge, Signal::STOP).unwrap();
            let hung = status(&world);
            send_signal(bridge, Signal::CONT).unwrap();
            let hung = hung.expect("status answers while the bridge hangs");
            assert!(hung["planner"].is_object(), "the planner answers while the bridge hangs: {hung:#}");
            assert!(hung["robot"].is_object(), "{hung:#}");
            hung_checked = true;
        }
    }
    assert!(hung_checked, "the bridge was stopped once");
    eprintln!("running skill named in {running} of {polls} polls of phase 2; bridge executing in {bridge_executing}");
    assert!(bridge_executing > 0, "the bridge's status during a motion says executing");
    assert!(polls >= 10, "polled phase 2 often enough: {polls}");
    assert!(2 * running > polls, "the running skill is named in most polls: {running} of {polls}");
    assert!(steps.len() >= 3, "several steps seen running: {steps:?}");
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], episodes);
    assert_eq!(doc["protective_stops"], serde_json::json!([]));
}

#[test]
fn a_protective_stop_is_named_by_skill_in_status_log_journal_and_summary() {
    let world = IpcWorld::new("status-stop");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let stopped = cell.parts[3].name.clone();
    let mut run = start_run(
        &world,
        &[
            "--strategy",
            "model",
            "--episodes",
            "3",
            "--time-scale",
            "50",
            "--fault",
            "protective-stop@skill=3,segment=2",
        ],
    );
    // The bridge holds the fault from the moment it answers; once the planner has taken the result in, nothing
    // runs and the planner itself waits for the acknowledgement. Until the planner's own status says so (it is
    // published on its own period), `status` can only give the bridge's word, which names no skill: wait for the
    // planner's ("the controller stopped ...").
    let waiting = wait_for("the planner waiting for ack", || {
        status(&world).filter(|s| {
            s["waiting_on_operator"]["command"] == "twinplan ack"
                && s["waiting_on_operator"]["what"].as_str().is_some_and(|w| w.starts_with("the controller stopped"))
                && s["planner"].is_object()
                && s["robot"]["running_skill"].is_null()
        })
    });
    let what = waiting["waiting_on_operator"]["what"].as_str().unwrap().to_string();
    assert!(what.contains(&stopped), "names the stopped skill: {waiting:#}");
    let out = std::process::Command::new(TWINPLAN)
        .args(["status", "--ipc-prefix", &world.prefix])
        .env("TWINPLAN_IPC_ROOT", world.root_str())
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("twinplan ack") && text.contains(&stopped), "the text says it too:\n{text}");
    let log = std::fs::read_to_string(run.data.join("logs/planner.log")).unwrap();
    let line = log.lines().find(|l| l.contains("protective stop")).unwrap_or_else(|| panic!("logged:\n{log}"));
    assert!(line.contains(&stopped), "{line}");
    assert!(!log.contains("Some("), "no Rust in the log");

    let deadline = Instant::now() + LIMIT;
    while world.operator(TWINPLAN, &["ack"]).0 != Some(0) {
        assert!(Instant::now() < deadline, "ack accepted in time");
        std::thread::sleep(Duration::from_millis(100));
    }
    let after = wait_for("the wait over", || status(&world).filter(|s| s["waiting_on_operator"].is_null()));
    assert!(after["planner"].is_object(), "{after:#}");
    let doc = run.finish(LIMIT);
    // Its stderr is a file: a plain line per phase and per episode, the stopped one included.
    let progress = run.daemon.log();
    for line in ["phase 1: ", "phase 2: ", "episode 1 of 3: not assembled", "episode 3 of 3: "] {
        assert!(progress.contains(line), "{line:?} on stderr:\n{progress}");
    }
    let stops = doc["protective_stops"].as_array().unwrap();
    assert_eq!(stops.len(), 1, "{doc:#}");
    assert_eq!(stops[0]["skill"], stopped.as_str());
    assert_eq!(stops[0]["episode"], 1);
    // The status named the stopped skill with the state it ran in.
    let assembled = names(&stops[0]["assembled"]);
    assert!(!assembled.contains(&stopped), "{doc:#}");
    let assembled = if assembled.is_empty() { "nothing".to_string() } else { assembled.join(", ") };
    assert!(what.contains(&format!("{stopped} with {assembled} assembled")), "{what}\n{doc:#}");

    let out = std::process::Command::new(TWINPLAN)
        .args(["journal", "--data"])
        .arg(&run.data)
        .args(["--format", "json"])
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    let journal: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(journal["protective_stops"][0]["skill"], stopped.as_str(), "{journal:#}");
}

#[test]
fn a_flag_answers_with_what_it_changed_and_its_history_is_listed_and_journalled() {
    let world = IpcWorld::new("flag-feedback");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let mut run = start_run(&world, &["--strategy", "model", "--episodes", "8", "--time-scale", "40"]);
    wait_for("an episode", || (episodes_done(&run.data) >= 1).then_some(serde_json::Value::Null));
    let (code, out, err) = world.operator(TWINPLAN, &["plan"]);
    assert_eq!(code, Some(0), "{out}{err}");
    let plan: Vec<String> = serde_json::from_str::<serde_json::Value>(&out).unwrap()["plan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["skill"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(plan.len(), cell.parts.len(), "{out}");
    let (first, second) = (plan[0].clone(), plan[1].clone());
    // This state alone: the cell keeps a way through.
    let args = ["flag", "fail", "--skill", &second, "--assembled", &first, "--reason", "peg jams", "--exact-state"];
    let (code, out, err) = world.operator(TWINPLAN, &args);
    assert_eq!(code, Some(0), "{out}{err}");
    let answer: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(answer["detail"], "flag stored", "{answer:#}");
    assert_eq!(answer["covers"], format!("this state alone: {first} assembled"), "{answer:#}");
    let before = names(&answer["plan_before"]);
    assert_eq!(before.len(), cell.parts.len(), "{answer:#}");
    let after = names(&answer["plan_after"]);
    assert_eq!(after.len(), cell.parts.len(), "the plan after the flag: {answer:#}");
    assert!(!(after[0] == first && after[1] == second), "the flagged pair is off the new plan: {answer:#}");
    assert!(answer["time_before_s"].is_null() || answer["time_before_s"].as_f64().is_some_and(|t| t > 0.0));
    assert!(answer["time_after_s"].is_null() || answer["time_after_s"].as_f64().is_some_and(|t| t > 0.0));
    assert!(err.contains("waiting for the planner's plan"), "said why it waits: {err}");

    let (code, out, err) = world.operator(TWINPLAN, &["flag", "list"]);
    assert_eq!(code, Some(0), "{out}{err}");
    let list: serde_json::Value = serde_json::from_str(&out).unwrap();
    let flag = &list["flags"][0];
    assert_eq!(
        (flag["skill"].as_str(), flag["reason"].as_str()),
        (Some(second.as_str()), Some("peg jams")),
        "{list:#}"
    );
    assert!(flag["set_at"].as_str().is_some_and(|t| t.ends_with('Z')), "{list:#}");
    assert!(flag["after_physical_episodes"].as_u64().is_some_and(|n| n >= 1), "{list:#}");
    let (code, out, err) = world.operator(TWINPLAN, &["flag", "clear", "--skill", &second, "--assembled", &first]);
    assert_eq!(code, Some(0), "{out}{err}");
    run.finish(LIMIT);

    let out = std::process::Command::new(TWINPLAN)
        .args(["journal", "--data"])
        .arg(&run.data)
        .args(["--format", "json"])
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    let journal: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let history = journal["flag_history"].as_array().unwrap();
    let seen: Vec<(bool, &str, &str)> = history
        .iter()
        .map(|f| (f["set"].as_bool().unwrap(), f["skill"].as_str().unwrap(), f["reason"].as_str().unwrap()))
        .collect();
    assert_eq!(seen, vec![(true, second.as_str(), "peg jams"), (false, second.as_str(), "")], "{journal:#}");
    let text = std::process::Command::new(TWINPLAN)
        .args(["journal", "--data"])
        .arg(&run.data)
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("flag set: ") && text.contains("flag cleared: ") && text.contains("peg jams"), "{text}");
}

#[test]
fn operator_commands_with_nothing_running_fail_at_once_naming_the_prefix() {
    let world = IpcWorld::new("nothing-runs");
    for args in [&["plan"][..], &["ack"], &["reset-done"], &["flag", "list"], &["status"]] {
        let (code, out, err) = world.operator(TWINPLAN, args);
        assert_eq!(code, Some(3), "{args:?}: {out}{err}");
        let doc: serde_json::Value = serde_json::from_str(&out).unwrap_or_else(|e| panic!("{args:?}: {e}: {out}"));
        let message = doc.to_string();
        assert!(message.contains(&world.prefix), "{args:?} names the prefix in use: {message}");
        assert!(!message.contains("within 5 s") && !message.contains("within 15 s"), "{args:?} waited: {message}");
    }
}
