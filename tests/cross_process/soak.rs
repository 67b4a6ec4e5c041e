//! The soak: `twinplan run` for many physical episodes on loopback while a fault schedule fires, then
//! the books are checked: every result the bridge reported is journalled exactly once, no infeasible or flagged
//! skill ran, the plan is within the learning band, and the planner's memory did not grow with the episodes.
//!
//! The schedule, as fractions of the run: simulators, the bridge and the planner SIGKILLed (and restarted by the
//! run's supervisor); connection drops, a protective stop (acknowledged here with `twinplan ack`), a runtime
//! exception and a program that never ends at the controller; the journal's file system full once (the journal's
//! test hook, so shared memory is untouched); an operator's flag. `TWINPLAN_SOAK_EPISODES` sets the length (CI:
//! 1000, a few tens of seconds on two cores); the figures of a long run are in BENCHMARKS.md.

use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use controller_sim::{RunOutcome, run_log};
use planner_daemon::Phase2Line;
use planner_daemon::journal::{self, Record};
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{Daemon, kill, logged_pid};

use crate::TWINPLAN;

fn episodes_wanted() -> u64 {
    std::env::var("TWINPLAN_SOAK_EPISODES").ok().and_then(|v| v.parse().ok()).unwrap_or(1000)
}

fn done(data: &Path) -> u64 {
    std::fs::read_to_string(data.join("phase2.jsonl")).map_or(0, |t| t.lines().count() as u64)
}

fn rss_kb(pid: i32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmRSS:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// The field `key=value` of a log line.
fn field<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    let at = line.find(&format!(" {key}="))? + key.len() + 2;
    line[at..].split_whitespace().next()
}

#[test]
fn a_long_run_under_a_fault_schedule_loses_nothing_and_learns_nothing_twice() {
    let n = episodes_wanted();
    let world = IpcWorld::new("soak");
    let data = world.path("data");
    let logs = data.join("logs");
    let at = |fraction: f64| ((n as f64 * fraction) as u64).max(1);
    // About ten programs per episode (the move home and nine skills).
    let program = |fraction: f64| (at(fraction) * 10).to_string();
    let faults = [
        format!("drop@program={}", program(0.15)),
        // Never the first skill (the base plate goes first in every order): a stop there would flag the only way in.
        format!("protective-stop@skill=5,from={},segment=3", program(0.25)),
        format!("runtime-exception@skill=6,from={},segment=2", program(0.4)),
        format!("never-ends@program={}", program(0.5)),
        format!("drop@program={}", program(0.65)),
    ];
    // Phase 1 journals some 650 evaluations, then about ten records per episode.
    let full_at = (650 + 10 * at(0.6)).to_string();
    let data_arg = data.display().to_string();
    let n_arg = n.to_string();
    let mut args = vec!["run", "--data", &data_arg, "--format", "json", "--strategy", "model", "--episodes", &n_arg];
    args.extend(["--time-scale", "20000", "--seed", "7"]);
    for f in &faults {
        args.extend(["--fault", f.as_str()]);
    }
    let mut env = world.env();
    env.push(("TWINPLAN_TEST_JOURNAL_FULL_AT", full_at));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let stdout = world.path("soak.json");
    let mut run = Daemon::start_split("soak", TWINPLAN, &args, &env, &stdout, &world.path("soak.log"));

    // The operator: acknowledges protective stops as they come.
    let stop = Arc::new(AtomicBool::new(false));
    let acks = Arc::new(AtomicU64::new(0));
    let acker = {
        let (stop, acks) = (Arc::clone(&stop), Arc::clone(&acks));
        let (prefix, root) = (world.prefix.clone(), world.root_str());
        std::thread::spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                let out = Command::new(TWINPLAN)
                    .args(["status", "--format", "json", "--ipc-prefix", &prefix])
                    .env("TWINPLAN_IPC_ROOT", &root)
                    .output();
                if out.is_ok_and(|o| String::from_utf8_lossy(&o.stdout).contains("\"faulted\"")) {
                    let ok = Command::new(TWINPLAN)
                        .args(["ack", "--ipc-prefix", &prefix])
                        .env("TWINPLAN_IPC_ROOT", &root)
                        .output()
                        .is_ok_and(|o| o.status.success());
                    acks.fetch_add(u64::from(ok), Ordering::Relaxed);
                }
                std::thread::sleep(Duration::from_millis(100));
            }
        })
    };

    let limit = Instant::now() + Duration::from_secs(60 + n / 4);
    let wait_for = |e: u64| {
        while done(&data) < e {
            assert!(Instant::now() < limit, "{e} episodes in time (at {})", done(&data));
            std::thread::sleep(Duration::from_millis(5));
        }
    };
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let mut killed = BTreeMap::<&str, u32>::new();
    let mut flagged = None;
    let mut rss = Vec::new();
    let schedule: [(f64, &str); 7] = [
        (0.1, "sim-0"),
        (0.2, "flag"),
        (0.3, "bridge"),
        (0.45, "planner"),
        (0.55, "sim-1"),
        (0.7, "bridge"),
        (0.85, "planner"),
    ];
    for (fraction, what) in schedule {
        wait_for(at(fraction));
        match what {
            "flag" => {
                let line: Phase2Line = serde_json::from_str(
                    std::fs::read_to_string(data.join("phase2.jsonl")).unwrap().lines().last().unwrap(),
                )
                .unwrap();
                let (a, b) = (line.plan[0], line.plan[1]);
                let (names, skill) = (cell.parts[a as usize].name.clone(), cell.parts[b as usize].name.clone());
                let (code, out, _) =
                    // This state alone: over the skill's whole key the flag would leave the reference cell no
                    // way through (docs/commands.md, `flag fail`).
                    world.operator(TWINPLAN, &["flag", "fail", "--skill", &skill, "--assembled", &names, "--exact-state"]);
                assert_eq!(code, Some(0), "{out}");
                flagged = Some((1u128 << a, b));
            }
            role => {
                let (log, marker) = match role {
                    "bridge" => ("bridge.log", "bridge serving"),
                    "planner" => ("planner.log", "planner started"),
                    sim => (if sim == "sim-0" { "sim-0.log" } else { "sim-1.log" }, "simulator serving"),
                };
                let pid = logged_pid(&logs.join(log), marker).unwrap_or_else(|| panic!("{role} logged its pid"));
                kill(pid);
                *killed.entry(role).or_default() += 1;
            }
        }
    }
    // Memory of the last planner, from just after its restart (and replay) to the end.
    let replayed = at(0.88);
    wait_for(replayed);
    if let Some(pid) = logged_pid(&logs.join("planner.log"), "planner started") {
        rss.extend(rss_kb(pid as i32));
        wait_for(at(0.98));
        rss.extend(rss_kb(pid as i32));
    }
    let status = run.daemon_wait(limit);
    stop.store(true, Ordering::Relaxed);
    let _ = acker.join();
    let out = std::fs::read_to_string(&stdout).unwrap_or_default();
    assert!(status, "the run succeeds:\n{out}\n{}", run.log());
    let doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(doc["phase2"]["episodes"], n);

    // Every skill result the bridge stored (and so reported) is journalled exactly once, with its time.
    let (_, records) = journal::read(&data.join(journal::FILE_NAME)).unwrap();
    let mut journalled = BTreeMap::new();
    for r in &records {
        if let Record::Timing { request_id, seconds, .. } = r {
            assert!(journalled.insert(request_id.0, *seconds).is_none(), "request {request_id} learned twice");
        }
    }
    let bridge_log = std::fs::read_to_string(logs.join("bridge.log")).unwrap();
    let mut reported = 0;
    for line in bridge_log.lines().filter(|l| l.contains("result stored") && l.contains("outcome=completed")) {
        if field(line, "skill") == Some("home") {
            continue;
        }
        let id: u64 = field(line, "request").unwrap().parse().unwrap();
        assert!(journalled.contains_key(&id), "the bridge reported request {id}, the journal lacks it");
        reported += 1;
    }
    // The journal holds only what the controller completed. A bridge killed between storing a result and logging
    // it reports nothing, yet its result is in the outbox and collected: at most one such result per kill.
    let runs = run_log::read(&data.join("controller-runs.jsonl")).unwrap();
    let completed: BTreeMap<u64, f64> = runs
        .iter()
        .filter(|r| r.skill.is_some() && r.outcome == RunOutcome::Completed)
        .map(|r| (r.name.rsplit('_').next().unwrap().parse().unwrap(), r.end - r.start))
        .collect();
    for (id, seconds) in &journalled {
        let ran = completed
            .get(id)
            .unwrap_or_else(|| panic!("request {id} is journalled, the controller never completed it"));
        assert!((seconds - ran).abs() <= 2e-3, "request {id}: {seconds} s journalled, {ran} s on the controller");
    }
    // And `twinplan journal`, from outside, finds the journal whole after every kill: no request recorded twice.
    let inspected = Command::new(TWINPLAN).args(["journal", "--format", "json", "--data"]).arg(&data).output().unwrap();
    let verdict: serde_json::Value = serde_json::from_slice(&inspected.stdout).unwrap();
    assert_eq!(inspected.status.code(), Some(0), "the journal's verdict: {}", verdict["integrity"]);
    assert_eq!(verdict["integrity"]["samples_recorded_twice"], 0);
    assert_eq!(verdict["timing_samples"].as_u64(), Some(journalled.len() as u64));
    let unlogged = journalled.len() - reported;
    let bridge_kills = killed.get("bridge").copied().unwrap_or(0) as usize;
    assert!(
        unlogged <= bridge_kills,
        "{unlogged} results journalled that no bridge reported, {bridge_kills} bridge kills"
    );

    // No infeasible skill, no dead end, and nothing after the operator's flag on the flagged pair.
    assert_eq!(doc["infeasible_executed"], 0);
    assert_eq!(doc["dead_ends_entered"], 0);
    let (state, skill) = flagged.unwrap();
    let flag_at = records
        .iter()
        .position(|r| r.flag_change().is_some_and(|(c, _)| c.set && (c.state.0, c.skill.0) == (state, skill)))
        .expect("the flag is journalled");
    assert!(
        !records[flag_at..]
            .iter()
            .any(|r| matches!(r, Record::Timing { state: s, skill: k, .. } if (s.0, k.0) == (state, skill))),
        "the flagged pair ran after the flag"
    );
    // Within the learning band: the learned plan against the best plan the flags still allow.
    let regret = doc["regret_allowed_pct"].as_f64().unwrap_or_else(|| panic!("no learning band in {doc:#}"));
    assert!(regret < 1.0, "the plan is {regret} % above the best allowed one");
    // The planner's memory after its last restart did not grow with the episodes beyond a few tables.
    if let [first, last] = rss[..] {
        assert!(last < first + 8 * 1024, "planner RSS grew from {first} kB to {last} kB");
    }
    let lines: Vec<Phase2Line> = std::fs::read_to_string(data.join("phase2.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let stall_ms =
        lines.windows(2).map(|w| w[1].finished_unix_ms.saturating_sub(w[0].finished_unix_ms)).max().unwrap_or(0);
    eprintln!(
        "soak: {n} episodes in {:.1} s; faults {faults:?}, kills {killed:?}, journal full once at record {}, \
         {} protective stops acknowledged; {} samples journalled, {reported} reported by the bridge's log ({unlogged} stored by a bridge killed before \
         it logged them), 0 lost; {} pairs flagged; \
         regret against the allowed optimum {regret:.3} %; planner RSS {rss:?} kB; longest stall {stall_ms} ms",
        doc["wall_s"].as_f64().unwrap_or(0.0),
        env.iter().find(|(k, _)| *k == "TWINPLAN_TEST_JOURNAL_FULL_AT").map_or("", |(_, v)| v),
        acks.load(Ordering::Relaxed),
        journalled.len(),
        doc["flagged_pairs"],
    );
    assert!(data.join("journal.tpj.full-fired").exists(), "the full file system was injected");
    assert!(stall_ms < 60_000, "the planner made no progress for {stall_ms} ms");
}

trait WaitWithin {
    fn daemon_wait(&mut self, limit: Instant) -> bool;
}

impl WaitWithin for Daemon {
    fn daemon_wait(&mut self, limit: Instant) -> bool {
        let left = limit.saturating_duration_since(Instant::now()).max(Duration::from_secs(1));
        self.wait_for_exit(left).is_some_and(|s| s.success())
    }
}
