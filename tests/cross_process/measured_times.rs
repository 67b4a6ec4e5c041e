//! Measured times that are never lost and never poisoned, tried from outside as a hostile world would: a planner
//! SIGKILLed and restarted at once several times while the bridge runs skills (no supervisor's back-off between),
//! a controller whose clock steps back or stands still, a watcher stopped (SIGSTOP) while its skill completes, a
//! journal deleted beside what was learned with it, and an empty journal.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use controller_sim::{RunOutcome, run_log};
use planner_daemon::journal::{self, Record};
use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{Daemon, Signal};
use twinplan_tests::run;

use crate::TWINPLAN;

const LIMIT: Duration = Duration::from_secs(240);

fn start(world: &IpcWorld, name: &str, args: &[&str]) -> Daemon {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

fn journal_verdict(data: &Path) -> (Option<i32>, serde_json::Value) {
    let out = Command::new(TWINPLAN).args(["journal", "--format", "json", "--data"]).arg(data).output().unwrap();
    (out.status.code(), serde_json::from_slice(&out.stdout).unwrap())
}

/// Every skill the controller completed has exactly one execution record in the journal, under the request id its
/// program was named after, with the controller's own time when it was learned; no learned time is zero or
/// negative. Returns (completed skills, journalled samples, rejected samples).
fn books(data: &Path, runs: &Path) -> (usize, usize, usize) {
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let mut executions = BTreeMap::new();
    let (mut samples, mut rejected) = (0, 0);
    for r in &records {
        if let Some(id) = r.execution_request() {
            assert!(executions.insert(id.0, r.clone()).is_none(), "request {id} journalled twice");
        }
        match r {
            Record::Timing { seconds, .. } => {
                assert!(*seconds > 0.0, "a learned time of {seconds} s");
                samples += 1;
            }
            Record::RejectedSample { .. } => rejected += 1,
            _ => {}
        }
    }
    let completed: Vec<_> = run_log::read(runs)
        .unwrap()
        .into_iter()
        .filter(|r| r.skill.is_some() && r.outcome == RunOutcome::Completed)
        .collect();
    for run in &completed {
        let id: u64 = run.name.rsplit('_').next().unwrap().parse().unwrap();
        match executions.get(&id) {
            Some(Record::Timing { seconds, .. }) => {
                assert!((seconds - (run.end - run.start)).abs() <= 2e-3, "request {id}: {seconds} s journalled")
            }
            Some(Record::RejectedSample { .. }) => {}
            other => panic!("the controller completed request {id} ({}), the journal has {other:?}", run.name),
        }
    }
    (completed.len(), samples, rejected)
}

/// The planner killed and started again at once, over and over, while the bridge runs its skills: each life sends
/// ids from its own journalled block, so no id meets a result the bridge still holds, and every completed skill is
/// journalled once. (With ids from the start second, two lives within one second shared ids, and a skill's result
/// went unjournalled while the journal called itself clean.)
#[test]
fn a_planner_killed_and_restarted_at_once_loses_no_measured_skill() {
    let world = IpcWorld::new("restarts");
    let data = world.path("data");
    std::fs::create_dir_all(&data).unwrap();
    let controller_dir = world.path("controller");
    std::fs::create_dir_all(&controller_dir).unwrap();
    let sim_controller = ControllerSimProcess::start(TWINPLAN, &controller_dir, 100.0, 3, &[]);
    let data_arg = data.display().to_string();
    let _bridge = start(&world, "bridge", &["bridge", "--controller", &sim_controller.address, "--data", &data_arg]);
    let _sim = start(&world, "sim-0", &["sim", "--instance", "0"]);
    let episodes = "6";
    let planner_args = ["planner", "--data", &data_arg, "--seed", "7", "--episodes", episodes, "--reset", "auto"];
    let mut planner = start(&world, "planner-0", &planner_args);
    // Killed as soon as it has the robot moving, and started again without a pause, eight times.
    let mut lives = 1;
    for life in 1..=8 {
        let before = sim_controller.runs().len();
        let deadline = Instant::now() + LIMIT;
        let mut finished = false;
        while sim_controller.runs().len() <= before && !finished {
            assert!(Instant::now() < deadline, "the robot moves again:\n{}", planner.log());
            std::thread::sleep(Duration::from_millis(5));
            finished = planner.wait_for_exit(Duration::ZERO).is_some();
        }
        if finished || planner.wait_for_exit(Duration::ZERO).is_some() {
            // Done with its episodes before this kill.
            break;
        }
        planner.signal(Signal::KILL);
        let _ = planner.wait_for_exit(Duration::from_secs(10));
        planner = start(&world, &format!("planner-{life}"), &planner_args);
        lives += 1;
    }
    let status =
        planner.wait_for_exit(LIMIT).unwrap_or_else(|| panic!("the last planner finishes:\n{}", planner.log()));
    assert!(status.success(), "{status:?}\n{}", planner.log());
    let (completed, samples, rejected) = books(&data, &sim_controller.run_log);
    assert!(completed >= 9, "skills ran: {completed}");
    assert_eq!(rejected, 0, "this controller's clock runs forward");
    let (code, verdict) = journal_verdict(&data);
    assert_eq!(code, Some(0), "{verdict:#}");
    assert_eq!(verdict["timing_samples"].as_u64(), Some(samples as u64));
    assert_eq!(verdict["samples_rejected"], 0);
    let blocks = verdict["request_blocks"].as_u64().unwrap();
    assert!(blocks >= 2.min(lives) && blocks <= lives, "{blocks} blocks for {lives} lives");
    eprintln!(
        "restarts: {lives} planner lives, {blocks} id blocks, {completed} skills completed, {samples} journalled"
    );
}

/// `twinplan run` on the simulated robot for `episodes` into `data`: its summary.
fn run_simulated(world: &IpcWorld, name: &str, data: &Path, episodes: &str, extra: &[&str]) -> serde_json::Value {
    let data_arg = data.display().to_string();
    let mut all = vec!["run", "--data", &data_arg, "--format", "json", "--episodes", episodes, "--time-scale", "200"];
    all.extend(["--seed", "7"]);
    all.extend(extra);
    let env = world.env();
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let stdout = world.path(&format!("{name}.json"));
    let mut run = Daemon::start_split(name, TWINPLAN, &all, &env, &stdout, &world.path(&format!("{name}.log")));
    let status = run.wait_for_exit(LIMIT).unwrap_or_else(|| panic!("run finishes:\n{}", run.log()));
    let out = std::fs::read_to_string(&stdout).unwrap();
    assert!(status.success(), "{status:?}\n{out}\n{}", run.log());
    serde_json::from_str(&out).unwrap()
}

/// A result another planner left in the bridge's outbox (its id in no block this journal reserved) is journalled
/// as unclaimed, with why, acknowledged and never learned; the planner's own go on as before.
#[test]
fn a_result_in_the_outbox_this_planner_did_not_send_is_journalled_unclaimed() {
    let world = IpcWorld::new("unclaimed");
    let data = world.path("data");
    run_simulated(&world, "first", &data, "1", &[]);
    let foreign = u64::MAX / 2;
    let record = ipc_types::ExecutionRecord {
        request_id: foreign,
        episode: 1,
        assembled: ipc_types::AssemblyState::EMPTY,
        skill: Some(ipc_types::PartId(0)),
        previous: None,
        outcome: ipc_types::ExecOutcome::Completed,
        start_s: 1.0,
        end_s: 5.0,
        duration_s: 4.0,
        final_pose: [0.0; 6],
    };
    let outbox = robot_bridge::outbox::Outbox::open(&data.join("outbox")).unwrap();
    outbox
        .put(foreign, &robot_bridge::daemon::StoredResult { record, detail: String::new(), part_arrived_s: None })
        .unwrap();
    let doc = run_simulated(&world, "second", &data, "2", &[]);
    assert_eq!(doc["samples_rejected"], 1, "{doc:#}");
    assert_eq!(outbox.count().unwrap(), 0, "acknowledged");
    let (code, verdict) = journal_verdict(&data);
    assert_eq!(code, Some(0), "{verdict:#}");
    let rejected = verdict["rejected"].as_array().unwrap();
    assert_eq!(rejected.len(), 1, "{verdict:#}");
    assert_eq!(rejected[0]["request_id"].as_u64(), Some(foreign));
    assert_eq!(rejected[0]["unclaimed"], true);
    assert!(rejected[0]["reason"].as_str().unwrap().contains("outside every block"), "{verdict:#}");
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    assert!(!records.iter().any(|r| r.execution_request().is_some_and(|id| id.0 == foreign)), "never learned");
}

/// A controller whose clock steps back while a skill runs, then one whose clock stands still: `run` learns no time
/// from either, journals each rejected sample with its reason, and counts it in its summary and in the journal's.
#[test]
fn a_controller_clock_that_steps_back_or_stands_still_poisons_nothing() {
    let world = IpcWorld::new("clock");
    for (name, fault) in [("back", "clock-back@skill=0,by=9.2"), ("freeze", "clock-freeze@program=12")] {
        let data = world.path(name);
        let doc = run_simulated(&world, name, &data, "3", &["--fault", fault]);
        let rejected_in_summary = doc["samples_rejected"].as_u64().unwrap();
        assert!(rejected_in_summary >= 1, "{name}: {doc:#}");
        if let Some(t) = doc["plan_expected_time_s"].as_f64() {
            assert!(t > 0.0, "{name}: the plan's expected time is {t}");
        }
        let (_, samples, rejected) = books(&data, &data.join("controller-runs.jsonl"));
        assert_eq!(rejected as u64, rejected_in_summary);
        let (code, verdict) = journal_verdict(&data);
        assert_eq!(code, Some(0), "{name}: a journal with rejected samples is whole: {verdict:#}");
        assert_eq!(verdict["samples_rejected"].as_u64(), Some(rejected_in_summary));
        for r in verdict["rejected"].as_array().unwrap() {
            let reason = r["reason"].as_str().unwrap();
            assert!(
                // A clock frozen mid-skill at this time scale stands still for less than the bridge's stall
                // window: the time it gives is too short for the motion, and the planner's own check refuses it.
                ["stepped back", "run forward", "stood still", "faster than the twin's motion allows"]
                    .iter()
                    .any(|why| reason.contains(why)),
                "{name}: {reason}"
            );
        }
        for group in verdict["samples"].as_array().unwrap() {
            assert!(group["min_s"].as_f64().unwrap() > 0.0, "{name}: {group}");
        }
        eprintln!("clock {name}: {samples} samples learned, {rejected} rejected");
    }
}

/// `exec-skill` says a completed skill's time is not a measurement when the controller's clock stepped back or
/// stood still, and exits 1.
#[test]
fn exec_skill_refuses_a_time_the_controllers_clock_did_not_measure() {
    let world = IpcWorld::new("exec-clock");
    for (fault, scale, says) in
        [("clock-back@skill=0,by=9.2", "5", "stepped back"), ("clock-freeze@skill=0,at=0.1", "2", "stood still")]
    {
        let dir = world.path(&fault[..10]);
        std::fs::create_dir_all(&dir).unwrap();
        let sim = ControllerSimProcess::start(TWINPLAN, &dir, scale.parse().unwrap(), 3, &["--fault", fault]);
        let out = run(
            TWINPLAN,
            &["exec-skill", "--controller", &sim.address, "--skill", "faceplate_bottom", "--home", "--format", "json"],
        );
        assert_eq!(out.code, Some(1), "{fault}: {}", out.stderr);
        let doc = out.json();
        assert_eq!(doc["outcome"], "completed");
        assert!(doc["detail"].as_str().unwrap().contains(says), "{fault}: {doc:#}");
    }
}

/// The watcher of a skill stopped (SIGSTOP) for longer than the skill's every deadline and continued (SIGCONT):
/// the skill completed meanwhile, and it is reported completed with the controller's time, not as a timeout.
#[test]
fn a_skill_that_completed_while_its_watcher_was_stopped_is_completed() {
    let world = IpcWorld::new("sigstop");
    let dir = world.path("sim");
    std::fs::create_dir_all(&dir).unwrap();
    let sim = ControllerSimProcess::start(TWINPLAN, &dir, 5.0, 3, &[]);
    let stdout = world.path("exec.json");
    let args = ["exec-skill", "--controller", &sim.address, "--skill", "faceplate_bottom", "--format", "json"];
    let env = [("TWINPLAN_LOG", "info")];
    let mut exec = Daemon::start_split("exec", TWINPLAN, &args, &env, &stdout, &world.path("exec.log"));
    let started = sim.runs().len();
    // Stopped once the program is out (it lasts about 1.8 s of wall time here), for longer than its budget and the
    // wall-clock guard after it (about 16 s for this skill).
    assert!(exec.wait_for_log("connected", Duration::from_secs(20)), "{}", exec.log());
    std::thread::sleep(Duration::from_millis(300));
    exec.signal(Signal::STOP);
    std::thread::sleep(Duration::from_secs(20));
    assert!(sim.runs().len() > started, "the skill ended on the controller while its watcher was stopped");
    exec.signal(Signal::CONT);
    let status = exec.wait_for_exit(Duration::from_secs(30)).expect("exec-skill ends");
    let doc: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&stdout).unwrap()).unwrap();
    assert!(status.success(), "{status:?}: {doc:#}\n{}", exec.log());
    assert_eq!(doc["outcome"], "completed", "{doc:#}");
    let runs = sim.runs();
    let logged = runs[0]["end"].as_f64().unwrap() - runs[0]["start"].as_f64().unwrap();
    let measured = doc["duration_s"].as_f64().unwrap();
    assert!((measured - logged).abs() <= 2e-3, "{measured} s reported, {logged} s on the controller");
    assert!(exec.log().contains("did not run for a while"), "{}", exec.log());
}

/// A journal deleted beside what was learned with it stops the planner with status 2, naming what it found and
/// what to do; an empty journal (a crash while an older planner created it) is created again and the planner runs.
#[test]
fn a_missing_journal_beside_learned_data_is_refused_and_an_empty_one_is_not() {
    let world = IpcWorld::new("journal-gone");
    let data = world.path("data");
    std::fs::create_dir_all(&data).unwrap();
    let line = r#"{"episode":1,"twin_episodes":30,"physical":{},"plan":[],"finished_unix_ms":1,"planning_s":null}"#;
    std::fs::write(data.join("phase2.jsonl"), format!("{line}\n")).unwrap();
    let data_arg = data.display().to_string();
    let mut refused = start(&world, "planner-refused", &["planner", "--data", &data_arg]);
    let status = refused.wait_for_exit(Duration::from_secs(30)).expect("the planner stops by itself");
    assert_eq!(status.code(), Some(2), "{}", refused.log());
    let log = refused.log();
    assert!(log.contains("journal.tpj is missing") && log.contains("phase2.jsonl"), "{log}");
    assert!(log.contains("Restore the journal from a backup"), "it says what to do:\n{log}");
    assert!(!data.join("journal.tpj").exists(), "no new journal was started");
    assert_eq!(std::fs::read_to_string(data.join("phase2.jsonl")).unwrap(), format!("{line}\n"));

    let fresh = world.path("fresh");
    std::fs::create_dir_all(&fresh).unwrap();
    std::fs::write(fresh.join("journal.tpj"), b"").unwrap();
    let _sim = start(&world, "sim-0", &["sim", "--instance", "0"]);
    let fresh_arg = fresh.display().to_string();
    let mut planner = start(&world, "planner-fresh", &["planner", "--data", &fresh_arg, "--seed", "7"]);
    let status = planner.wait_for_exit(LIMIT).expect("phase 1 ends");
    assert!(status.success(), "{status:?}\n{}", planner.log());
    assert!(planner.log().contains("created again"), "{}", planner.log());
    let (code, verdict) = journal_verdict(&fresh);
    assert_eq!(code, Some(0), "{verdict:#}");
    assert!(verdict["evaluations"].as_u64().unwrap() > 0);
}
