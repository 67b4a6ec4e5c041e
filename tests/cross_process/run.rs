//! `twinplan run`, the whole process set started by the real binary: it learns the plan the in-process
//! experiment learns from the same seed, loses no timing sample and learns none twice when the bridge or the
//! planner is killed mid-phase-2, and two runs side by side (other prefixes) do not meet.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use controller_sim::{RunOutcome, run_log};
use planner_daemon::Phase2Line;
use planner_daemon::journal::{self, Record};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{kill, logged_pid};
use twinplan_tests::run_process::{RunProcess, role_logs as logs};

use crate::TWINPLAN;

const LIMIT: Duration = Duration::from_secs(240);

fn start_run(world: &IpcWorld, name: &str, args: &[&str]) -> RunProcess {
    RunProcess::start(world, TWINPLAN, name, args, &[])
}

/// The final plan of `twinplan experiment`'s run 0 of the paper's system with this seed and episode count.
fn experiment_plan(world: &IpcWorld, strategy: &str, seed: u64, episodes: u64) -> Vec<String> {
    let out = world.path(&format!("experiment-{strategy}"));
    let status = Command::new(TWINPLAN)
        .args(["experiment", "--strategy", strategy, "--variant", "pretrained_parallel", "--runs", "1"])
        .args(["--seed", &seed.to_string(), "--episodes", &episodes.to_string(), "--out"])
        .arg(&out)
        .args(["--format", "json"])
        .env_remove("TWINPLAN_CELL")
        .output()
        .unwrap();
    assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
    let runs: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs.json")).unwrap()).unwrap();
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    runs["results"][0]["final_plan"]
        .as_array()
        .unwrap()
        .iter()
        .map(|k| cell.parts[k.as_u64().unwrap() as usize].name.clone())
        .collect()
}

fn names(v: &serde_json::Value) -> Vec<String> {
    v.as_array().unwrap().iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

#[test]
fn the_process_set_learns_the_experiments_plan_for_both_strategies() {
    let world = IpcWorld::new("run-vs-experiment");
    for (strategy, episodes, seed) in [("paper", 30u64, 3u64), ("model", 10, 5)] {
        let (e, s) = (episodes.to_string(), seed.to_string());
        let scale = 200.0;
        let args = ["--strategy", strategy, "--episodes", &e, "--seed", &s, "--time-scale", &scale.to_string()];
        let mut run = start_run(&world, strategy, &args);
        let doc = run.finish(LIMIT);
        assert_eq!(names(&doc["plan"]), experiment_plan(&world, strategy, seed, episodes), "{strategy}");
        assert_eq!(doc["phase2"]["episodes"], episodes);
        assert_eq!(doc["infeasible_executed"], 0, "{strategy}");
        assert_eq!(doc["dead_ends_entered"], 0, "{strategy}");
        assert_eq!(doc["evaluations_recorded_twice"], 0);
        assert_eq!(doc["demonstrated"]["feasible"], false);
        assert!(doc["demonstrated"]["why"].as_str().unwrap().contains("round_peg"), "{}", doc["demonstrated"]);
        assert!(doc["optimal_time_s"].as_f64().unwrap() <= doc["plan_true_time_s"].as_f64().unwrap() + 1e-9);
        // Each episode says how long the robot waited for the planner, the robot's own time left out: on Cranfield
        // that is a few percent of the robot's wall time (about 0.3 s against 11 s over these runs when measured),
        // and it would be more than all of it if the robot's time were counted in.
        let lines: Vec<Phase2Line> = std::fs::read_to_string(run.data.join("phase2.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect();
        let planning: Vec<f64> = lines.iter().map(|l| l.planning_s.expect("planning_s is written")).collect();
        assert!(planning.iter().all(|p| p.is_finite() && *p >= 0.0), "{planning:?}");
        let robot_wall_s: f64 = lines.iter().map(|l| l.physical.total_time_s / scale).sum();
        assert!(planning.iter().sum::<f64>() < 0.5 * robot_wall_s, "{planning:?} against {robot_wall_s} s");
    }
}

fn episodes_done(data: &Path) -> usize {
    std::fs::read_to_string(data.join("phase2.jsonl")).map_or(0, |t| t.lines().count())
}

fn wait_for_episodes(run: &RunProcess, n: usize) {
    let deadline = Instant::now() + LIMIT;
    while episodes_done(&run.data) < n {
        assert!(Instant::now() < deadline, "{} episodes in time:\n{}", n, logs(&run.data));
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Waits until a program ends: the next one is sent within milliseconds, so a kill now lands between two programs
/// or inside the next one. The checks below hold either way; this only aims the fault into phase 2's traffic.
fn wait_for_a_program_end(data: &Path) {
    let log = data.join("controller-runs.jsonl");
    let before = run_log::read(&log).map_or(0, |r| r.len());
    let deadline = Instant::now() + LIMIT;
    while run_log::read(&log).map_or(0, |r| r.len()) == before {
        assert!(Instant::now() < deadline, "no program ended");
        std::thread::sleep(Duration::from_millis(2));
    }
}

#[test]
fn killed_bridge_and_planner_lose_no_timing_sample_and_learn_none_twice() {
    let world = IpcWorld::new("run-kills");
    let mut run = start_run(&world, "kills", &["--strategy", "paper", "--episodes", "30", "--time-scale", "150"]);
    let logs_dir = run.data.join("logs");
    wait_for_episodes(&run, 5);
    wait_for_a_program_end(&run.data);
    let bridge = logged_pid(&logs_dir.join("bridge.log"), "bridge serving").expect("the bridge logged its pid");
    kill(bridge);
    wait_for_episodes(&run, 15);
    wait_for_a_program_end(&run.data);
    let planner = logged_pid(&logs_dir.join("planner.log"), "planner started").expect("the planner logged its pid");
    kill(planner);
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 30);
    assert!(doc["role_restarts"].as_u64().unwrap() >= 2, "{doc}");

    let books = check_books(&run.data);
    eprintln!(
        "missing from the journal: {:?}; lost executions journalled: {}; {}",
        books.missing, books.lost, doc["role_restarts"]
    );
    assert!(books.missing.len() <= 1, "only a skill interrupted with the bridge may be missing: {:?}", books.missing);
    assert!(books.lost <= 1, "at most the skill the bridge died with is lost: {}", books.lost);
}

/// What the journal and the controller's own run log say, side by side.
struct Books {
    /// Completed programs of the controller that the journal lacks.
    missing: Vec<String>,
    /// Executions the journal records as not completed.
    lost: usize,
}

/// Every completed skill the controller ran is in the journal once, with the controller's own duration, and the
/// journal holds no sample the controller never completed; `twinplan journal` finds the journal clean.
fn check_books(data: &Path) -> Books {
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let mut journalled: BTreeMap<u64, f64> = BTreeMap::new();
    for r in &records {
        if let Record::Timing { request_id, seconds, .. } = r {
            assert!(journalled.insert(request_id.0, *seconds).is_none(), "request {request_id} learned twice");
        }
    }
    let runs = run_log::read(&data.join("controller-runs.jsonl")).unwrap();
    let mut missing = Vec::new();
    for r in runs.iter().filter(|r| r.skill.is_some() && r.outcome == RunOutcome::Completed) {
        let id: u64 = r.name.rsplit('_').next().unwrap().parse().unwrap();
        match journalled.remove(&id) {
            Some(seconds) => assert!((seconds - (r.end - r.start)).abs() <= 2e-3, "{}: {seconds} vs the log", r.name),
            None => missing.push(r.name.clone()),
        }
    }
    assert!(journalled.is_empty(), "journalled samples the controller never completed: {journalled:?}");

    let out = Command::new(TWINPLAN).args(["journal", "--format", "json", "--data"]).arg(data).output().unwrap();
    let seen: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("journal prints JSON ({e}): {}", String::from_utf8_lossy(&out.stderr)));
    assert_eq!(out.status.code(), Some(0), "twinplan journal finds it clean: {}", seen["integrity"]);
    assert_eq!(seen["integrity"]["samples_recorded_twice"], 0);
    let lost = records.iter().filter(|r| matches!(r, Record::ExecutionEnded { .. })).count();
    Books { missing, lost }
}

/// The interleaving that journalled a sample twice, placed by test hooks instead of by timing: the bridge ends
/// right after it stored a skill's result and before it answered, so the planner collects the result from the
/// restarted bridge's outbox (journalling and acknowledging it there) and then holds it as the skill's answer; and
/// the planner ends right after it journalled a result and before it acknowledged it, so that its next life finds
/// the result in the outbox, already journalled. Each must leave the sample in the journal exactly once, and lose
/// nothing: the controller completed every skill and the result was stored before either process ended.
#[test]
fn a_result_collected_after_a_bridge_restart_and_one_journalled_before_a_planner_restart_are_learned_once() {
    let world = IpcWorld::new("run-hooks");
    // Motion 23 is the second skill of the third assembly (each is a move home and nine skills); the 45th
    // journalled execution lies in the fifth.
    let hooks = [
        ("TWINPLAN_TEST_BRIDGE_EXIT_AFTER_STORING", "23".to_string()),
        ("TWINPLAN_TEST_PLANNER_EXIT_AFTER_JOURNALLING", "45".to_string()),
    ];
    let args = ["--strategy", "paper", "--episodes", "8", "--time-scale", "150"];
    let mut run = RunProcess::start(&world, TWINPLAN, "hooks", &args, &hooks);
    let doc = run.finish(LIMIT);
    assert!(run.data.join("outbox.exit-fired").exists(), "the bridge's hook fired");
    assert!(run.data.join("journal.tpj.exit-fired").exists(), "the planner's hook fired");
    assert!(doc["role_restarts"].as_u64().unwrap() >= 2, "{doc}");
    assert_eq!(doc["samples_recorded_twice"], 0);
    assert_eq!(doc["phase2"]["episodes"], 8);
    let books = check_books(&run.data);
    assert!(books.missing.is_empty(), "every result was stored before a process ended: {:?}", books.missing);
    assert_eq!(books.lost, 0, "no skill was lost");
}

#[test]
fn two_runs_at_once_with_other_prefixes_do_not_interfere() {
    let a = IpcWorld::new("run-a");
    let b = IpcWorld::new("run-b");
    let args = ["--strategy", "model", "--episodes", "8", "--seed", "9"];
    let mut first = start_run(&a, "a", &args);
    let mut second = start_run(&b, "b", &args);
    let (da, db) = (first.finish(LIMIT), second.finish(LIMIT));
    assert_eq!(da["plan"], db["plan"]);
    // Both learned the same, episode by episode: the same skills, the same times (up to the last bits, since a
    // program's start and end times on the controller clock depend on when it arrived).
    let read = |p: &Path| -> Vec<Phase2Line> {
        std::fs::read_to_string(p.join("phase2.jsonl"))
            .unwrap()
            .lines()
            .map(|l| serde_json::from_str(l).unwrap())
            .collect()
    };
    let (ea, eb) = (read(&first.data), read(&second.data));
    assert_eq!(ea.len(), 8);
    for (x, y) in ea.iter().zip(&eb) {
        assert_eq!(x.plan, y.plan);
        let skills = |l: &Phase2Line| l.physical.steps.iter().map(|s| (s.state, s.skill)).collect::<Vec<_>>();
        assert_eq!(skills(x), skills(y));
        assert!((x.physical.total_time_s - y.physical.total_time_s).abs() < 1e-9);
    }
}

#[test]
fn a_cell_with_no_complete_order_ends_the_run_with_exit_1_and_says_why() {
    let world = IpcWorld::new("run-no-order");
    let path = crate::optimum::cell_without_a_complete_order("run");
    let mut run = start_run(&world, "no-order", &["--cell", &path, "--episodes", "2", "--time-scale", "200"]);
    let status = run.daemon.wait_for_exit(LIMIT).unwrap_or_else(|| panic!("run finishes:\n{}", run.daemon.log()));
    let stdout = std::fs::read_to_string(&run.stdout).unwrap_or_default();
    assert_eq!(status.code(), Some(1), "{stdout}\n{}\n{}", run.daemon.log(), logs(&run.data));
    let doc: serde_json::Value = serde_json::from_str(&stdout).unwrap_or_else(|e| panic!("{e}: {stdout}"));
    assert_eq!(doc["planner_end"], "no valid sequence", "{doc}");
    assert_eq!(doc["plan"].as_array().map(Vec::len), Some(0), "{doc}");
    assert_eq!(doc["phase2"]["episodes"], 0, "the robot gets nothing to do: {doc}");
    // The planner ended by its verdict, not by a crash: it was not restarted for it.
    assert_eq!(doc["role_restarts"], 0, "{doc}");
}

/// The reference cell where the base plate reaches its kit 30 s and the pendulum 80 s after an assembly starts.
fn cell_with_late_parts() -> String {
    let dir = std::env::temp_dir().join(format!("twinplan-late-parts-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("cell.toml");
    let mut text = std::fs::read_to_string(twinplan_tests::cell("cranfield")).expect("the reference cell");
    for (part, seconds) in [("faceplate_bottom", 30.0), ("pendulum", 80.0)] {
        let line = format!("name = \"{part}\"\n");
        assert!(text.contains(&line), "{part}");
        text = text.replacen(&line, &format!("{line}available_at = {seconds:?}\n"), 1);
    }
    std::fs::write(&path, text).expect("write");
    path.display().to_string()
}

#[test]
fn with_late_parts_the_bridge_waits_for_them_and_the_planner_learns_a_plan_that_fills_the_wait() {
    let world = IpcWorld::new("run-late-parts");
    let path = cell_with_late_parts();
    let args = ["--cell", &path, "--episodes", "6", "--time-scale", "200"];
    let mut run = start_run(&world, "late-parts", &args);
    let doc = run.finish(LIMIT);
    // The regret is against the optimum with waits, and the learned plan waits less than the order that is fastest
    // by the skills' times alone.
    let regret = doc["regret_pct"].as_f64().unwrap_or_else(|| panic!("no regret: {doc}"));
    assert!(regret <= 0.5, "{doc}");
    let (waited, blind) = (doc["plan_waited_s"].as_f64().unwrap(), doc["ignoring_arrivals_waited_s"].as_f64().unwrap());
    assert!(waited + 5.0 < blind, "{doc}");
    assert!(doc["optimal_time_s"].as_f64().unwrap() + 5.0 < doc["ignoring_arrivals_time_s"].as_f64().unwrap());
    // Every assembly starts with the base plate, which is not there yet: the bridge waits for it on the controller
    // clock in every episode, and its measured time (about 9 s) holds none of the 30 s wait.
    let bridge = std::fs::read_to_string(run.data.join("logs").join("bridge.log")).unwrap();
    let waits = bridge.lines().filter(|l| l.contains("waited for the part") && l.contains("faceplate_bottom")).count();
    assert_eq!(waits, 6, "{}", logs(&run.data));
    let lines: Vec<Phase2Line> = std::fs::read_to_string(run.data.join("phase2.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    for line in &lines {
        let first = line.physical.steps.first().unwrap_or_else(|| panic!("an empty episode"));
        let measured = first.duration_s.unwrap_or_else(|| panic!("the base plate failed"));
        assert!(measured < 20.0, "the wait was measured as the skill's time: {measured} s");
        // The episode's time is the assembly's: the wait is in it, beside the skills' times.
        assert!(line.physical.waited_s >= 30.0 - 1e-9, "{:?}", line.physical);
        let skills: f64 = line.physical.steps.iter().filter_map(|s| s.duration_s).sum();
        assert!((line.physical.total_time_s - skills - line.physical.waited_s).abs() < 1e-6);
    }
    // The report's timelines draw the waits: the learned plan's row waits for the base plate before its first bar,
    // and its total is the plan's completion time with them.
    let out = world.path("report");
    let report = Command::new(TWINPLAN)
        .args(["report", "--data"])
        .arg(&run.data)
        .arg("--out")
        .arg(&out)
        .args(["--format", "json"])
        .output()
        .unwrap();
    assert!(report.status.success(), "{}", String::from_utf8_lossy(&report.stderr));
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    let timeline = html.split("class=\"timeline\"").nth(1).and_then(|t| t.split("</svg>").next()).unwrap_or_default();
    let learned =
        timeline.split("<g data-row=").find(|r| r.contains("learned plan")).unwrap_or_else(|| panic!("{timeline}"));
    let first_wait =
        learned.split("data-wait=\"").nth(1).and_then(|t| t.split('"').next()).and_then(|t| t.parse().ok());
    assert!(first_wait.is_some_and(|w: f64| w >= 30.0 - 1e-6), "{learned}");
    assert!(learned.contains("data-waits-for=\"faceplate_bottom\""), "{learned}");
    assert!(learned.contains("data-waited=\""), "{learned}");
    // The page's plan time is the planner's: the completion time, the waits included.
    let page: serde_json::Value = serde_json::from_slice(&report.stdout).unwrap();
    let (drawn, planned) = (page["plan_expected_time_s"].as_f64(), doc["plan_expected_time_s"].as_f64());
    assert!(drawn.zip(planned).is_some_and(|(a, b)| (a - b).abs() < 1e-6), "{page} against {doc}");
}
