//! The operator's commands against a running process set: a flag set during phase 2 is obeyed from the
//! next skill on and after a planner restart, and one cleared with another set in its place is followed at once;
//! `ack` clears a protective stop and the run goes on; with a real cell's reset, every assembly waits for
//! `reset-done`.

use std::path::Path;
use std::time::{Duration, Instant};

use planner_daemon::journal::{self, Record};
use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{kill, logged_pid};
use twinplan_tests::run_process::RunProcess;

use crate::TWINPLAN;

const LIMIT: Duration = Duration::from_secs(180);

fn start_run(world: &IpcWorld, args: &[&str]) -> RunProcess {
    RunProcess::start(world, TWINPLAN, "run", args, &[])
}

fn lines(data: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(data.join("phase2.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn wait_until(what: &str, mut done: impl FnMut() -> bool) {
    let deadline = Instant::now() + LIMIT;
    while !done() {
        assert!(Instant::now() < deadline, "{what} in time");
        std::thread::sleep(Duration::from_millis(20));
    }
}

#[test]
fn a_flag_set_in_phase_2_is_obeyed_from_the_next_skill_and_after_a_restart() {
    let world = IpcWorld::new("flag");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let mut run = start_run(&world, &["--strategy", "model", "--episodes", "14", "--time-scale", "80"]);
    wait_until("two episodes", || lines(&run.data).len() >= 2);
    let plan: Vec<u64> =
        lines(&run.data).last().unwrap()["plan"].as_array().unwrap().iter().map(|k| k.as_u64().unwrap()).collect();
    let (first, second) = (cell.parts[plan[0] as usize].name.clone(), cell.parts[plan[1] as usize].name.clone());
    let (code, out, err) = world.operator(
        TWINPLAN,
        // This state alone: a flag over the skill's whole key could leave the plan no way through.
        &[
            "flag",
            "fail",
            "--skill",
            &second,
            "--assembled",
            &first,
            "--reason",
            "finger hits the jig",
            "--exact-state",
        ],
    );
    assert_eq!(code, Some(0), "{out}{err}");
    let (code, out, _) = world.operator(TWINPLAN, &["flag", "list"]);
    assert_eq!(code, Some(0));
    assert!(out.contains(&second), "{out}");
    let (code, out, _) = world.operator(TWINPLAN, &["plan"]);
    assert_eq!(code, Some(0), "{out}");
    let plan_doc: serde_json::Value = serde_json::from_str(&out).unwrap();
    assert_eq!(plan_doc["plan"].as_array().unwrap().len(), cell.parts.len(), "{out}");
    // The first step has been measured since the first episode; after the flag, later ones may not be yet.
    assert!(plan_doc["plan"][0]["expected_s"].as_f64().is_some_and(|t| t > 0.0), "{out}");
    // The cell is small enough for the exact dynamic program: the plan of an episode done is proven, its bound
    // its own time and its gap nothing.
    assert_eq!(plan_doc["proven"], serde_json::json!(true), "{out}");
    assert!(plan_doc["lower_bound_s"].as_f64().is_some_and(|t| t > 0.0), "{out}");
    assert_eq!(plan_doc["lower_bound_s"], plan_doc["estimated_time_s"], "{out}");
    assert_eq!(plan_doc["gap_pct"].as_f64(), Some(0.0), "{out}");
    // Clearing a flag that is not set is refused.
    let (code, _, _) = world.operator(TWINPLAN, &["flag", "clear", "--skill", &first]);
    assert_eq!(code, Some(4));

    let flagged_at = lines(&run.data).len();
    wait_until("three more episodes", || lines(&run.data).len() >= flagged_at + 3);
    let planner = logged_pid(&run.data.join("logs/planner.log"), "planner started").unwrap();
    kill(planner);
    wait_until("the planner restarted", || {
        std::fs::read_to_string(run.data.join("logs/planner.log"))
            .unwrap_or_default()
            .matches("planner started")
            .count()
            >= 2
    });
    wait_until("the restarted planner serves", || {
        let (code, out, _) = world.operator(TWINPLAN, &["flag", "list"]);
        code == Some(0) && out.contains(&second)
    });
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 14);

    // In the journal's order: after the flag, the flagged pair never ran again.
    let (_, records) = journal::read(&run.data.join(journal::FILE_NAME)).unwrap();
    let pair = (1u128 << plan[0], plan[1] as u8);
    let at = records
        .iter()
        .position(|r| r.flag_change().is_some_and(|(c, _)| c.set && (c.state.0, c.skill.0) == pair))
        .expect("the flag is journalled");
    let ran = |r: &Record| matches!(r, Record::Timing { state, skill, .. } if (state.0, skill.0) == pair);
    assert!(records[..at].iter().any(ran), "the pair was on the plan before the flag");
    assert!(!records[at..].iter().any(ran), "the flagged pair ran after the flag");
}

/// The operator's scenario that once left the learner on a stale state graph: flag A, clear A, flag B, with as many flags in force after
/// as before. The learner must follow B from the next skill on (a plan cached by the count of flags would still
/// route through B), and no assembly may end early because of the change.
#[test]
fn a_flag_cleared_and_another_set_in_its_place_is_obeyed_and_no_episode_is_cut_short() {
    let world = IpcWorld::new("flagswap");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let mut run = start_run(&world, &["--strategy", "model", "--episodes", "10", "--time-scale", "80"]);
    wait_until("two episodes", || lines(&run.data).len() >= 2);
    let plan: Vec<u64> =
        lines(&run.data).last().unwrap()["plan"].as_array().unwrap().iter().map(|k| k.as_u64().unwrap()).collect();
    let name = |i: usize| cell.parts[plan[i] as usize].name.clone();
    let flag = |args: &[&str]| {
        let (code, out, err) = world.operator(TWINPLAN, args);
        assert_eq!(code, Some(0), "{args:?}: {out}{err}");
    };
    // A: the plan's second skill after its first. B: its third after its first two. Each for its state alone, so
    // that the cell keeps a way through.
    let (first, second, third) = (name(0), name(1), name(2));
    let after_two = format!("{first},{second}");
    flag(&["flag", "fail", "--skill", &second, "--assembled", &first, "--reason", "A", "--exact-state"]);
    flag(&["flag", "clear", "--skill", &second, "--assembled", &first]);
    flag(&["flag", "fail", "--skill", &third, "--assembled", &after_two, "--reason", "B", "--exact-state"]);
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 10);
    assert_eq!(doc["infeasible_executed"], 0, "{doc}");

    let (_, records) = journal::read(&run.data.join(journal::FILE_NAME)).unwrap();
    let b = ((1u128 << plan[0]) | (1u128 << plan[1]), plan[2] as u8);
    let at = records
        .iter()
        .position(|r| r.flag_change().is_some_and(|(c, _)| c.set && (c.state.0, c.skill.0) == b))
        .expect("flag B is journalled");
    let ran_b = |r: &Record| matches!(r, Record::Timing { state, skill, .. } if (state.0, skill.0) == b);
    assert!(!records[at..].iter().any(ran_b), "B ran after it was flagged");
    // No episode was cut short by a stale plan: a plan still routed through B would have had the bridge refuse it,
    // a step that ends its episode with no time and no failure. (An episode may still end when the map built beside
    // the robot has no other way yet: then the learner stops before choosing, and no step is refused.)
    for line in lines(&run.data) {
        let refused = line["physical"]["steps"]
            .as_array()
            .is_some_and(|steps| steps.iter().any(|s| s["duration_s"].is_null() && s["failed"] == false));
        assert!(!refused, "a step was refused: {line}");
    }
}

#[test]
fn ack_clears_a_protective_stop_and_the_run_goes_on() {
    let world = IpcWorld::new("ack");
    let mut run = start_run(
        &world,
        &[
            "--strategy",
            "model",
            "--episodes",
            "4",
            "--time-scale",
            "100",
            "--fault",
            "protective-stop@skill=1,segment=2",
        ],
    );
    wait_until("the bridge faulted", || {
        let (code, out, _) = world.operator(TWINPLAN, &["status"]);
        code == Some(0) && out.contains("\"faulted\"")
    });
    wait_until("ack accepted", || world.operator(TWINPLAN, &["ack"]).0 == Some(0));
    let (code, _, err) = world.operator(TWINPLAN, &["ack"]);
    assert_eq!(code, Some(4), "nothing left to acknowledge: {err}");
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 4);
}

#[test]
fn with_a_real_cells_reset_every_assembly_waits_for_reset_done() {
    let world = IpcWorld::new("reset");
    let sim = ControllerSimProcess::start(TWINPLAN, &world.dir, 100.0, 4, &[]);
    let mut run = start_run(&world, &["--robot", &sim.address, "--strategy", "model", "--episodes", "3"]);
    for e in 1..=2usize {
        // Waiting: the planner says so, the bridge has nothing out, and the controller ran exactly the episodes so
        // far (each one program home and nine skills), so nothing moves before the reset.
        wait_until("waiting for reset-done", || {
            let (code, out, _) = world.operator(TWINPLAN, &["status"]);
            code == Some(0) && out.contains("waiting for reset-done") && lines(&run.data).len() == e
        });
        let (_, status, _) = world.operator(TWINPLAN, &["status"]);
        let status: serde_json::Value = serde_json::from_str(&status).unwrap();
        assert_eq!(status["bridge"]["state"], "idle", "{status}");
        assert_eq!(sim.runs().len(), 10 * e, "nothing ran past the episode's end");
        let (code, out, err) = world.operator(TWINPLAN, &["reset-done"]);
        assert_eq!(code, Some(0), "{out}{err}");
        wait_until("the next assembly starts", || sim.runs().len() > 10 * e);
    }
    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 3);
    assert!(doc["optimal_time_s"].is_null(), "no truth for a controller the run did not start");
}

/// A flag covers every state with its key (the state masked by the skill's interaction set as the twin answered
/// it), and with `--exact-state` the named state alone: `flag list` says which, a second state of the key is
/// flagged already, and clearing it from there clears the flag.
#[test]
fn a_flag_covers_its_key_and_with_exact_state_its_state_alone() {
    let world = IpcWorld::new("flag-scope");
    let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
    let check = twinplan_tests::run(TWINPLAN, &["check", "--format", "json"]);
    let check: serde_json::Value = serde_json::from_str(&check.stdout).unwrap();
    let id = |name: &str| cell.parts.iter().position(|p| p.name == name).unwrap();
    let names = |v: &serde_json::Value| -> Vec<String> {
        v.as_array().unwrap().iter().map(|n| n.as_str().unwrap().to_string()).collect()
    };
    let sets: Vec<u128> = check["skills"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| names(&s["interaction_set"]).iter().fold(0u128, |set, n| set | 1 << id(n)))
        .collect();

    // Which skills succeed where, from the twin in this process: a flag over a key must leave a way through, or
    // every episode would end at once and the run with them.
    let twin = twin_sim::Twin::new(&cell).unwrap();
    let successes = twin_sim::feasibility::explore(&twin, 1, &|_, _| {}).successes();
    let full = (1u128 << cell.parts.len()) - 1;
    let completes_without = |skill: usize, set: u128, key: u128| {
        let mut reached = std::collections::BTreeSet::from([0u128]);
        let mut layer = vec![0u128];
        while let Some(s) = layer.pop() {
            for k in successes.get(&ipc_types::AssemblyState(s)).into_iter().flatten() {
                let next = s | 1 << k.0;
                if (k.index() == skill && s & set == key) || !reached.insert(next) {
                    continue;
                }
                layer.push(next);
            }
        }
        reached.contains(&full)
    };

    let mut run = start_run(&world, &["--strategy", "model", "--episodes", "30", "--time-scale", "40"]);
    wait_until("an episode", || !lines(&run.data).is_empty());
    let plan: Vec<usize> =
        lines(&run.data)[0]["plan"].as_array().unwrap().iter().map(|k| k.as_u64().unwrap() as usize).collect();
    // A step of the plan (so the twin has answered it) whose set leaves out a part not yet assembled (its presence
    // does not change the key), and whose key, flagged, leaves a complete sequence.
    let (state, skill, outside) = (1..plan.len())
        .find_map(|i| {
            let (state, skill) = (plan[..i].iter().fold(0u128, |s, k| s | 1 << k), plan[i]);
            let free = (0..cell.parts.len()).find(|&q| q != skill && state & 1 << q == 0 && sets[skill] & 1 << q == 0);
            free.filter(|_| completes_without(skill, sets[skill], state & sets[skill])).map(|q| (state, skill, q))
        })
        .expect("a plan step whose key leaves a part out and a way through");
    let listed = |state: u128| -> String {
        (0..cell.parts.len())
            .filter(|k| state & 1 << k != 0)
            .map(|k| cell.parts[k].name.clone())
            .collect::<Vec<_>>()
            .join(",")
    };
    let flag = |what: &str, state: u128, skill: usize, more: &[&str]| -> serde_json::Value {
        let (assembled, skill) = (listed(state), cell.parts[skill].name.clone());
        let mut args = vec!["flag", what, "--skill", &skill, "--assembled", &assembled];
        args.extend(more);
        let (code, out, err) = world.operator(TWINPLAN, &args);
        assert_eq!(code, Some(0), "flag {what} {skill} with {assembled}: {out}{err}");
        serde_json::from_str(&out).unwrap()
    };
    let list = || -> Vec<serde_json::Value> {
        let (code, out, err) = world.operator(TWINPLAN, &["flag", "list"]);
        assert_eq!(code, Some(0), "{out}{err}");
        serde_json::from_str::<serde_json::Value>(&out).unwrap()["flags"].as_array().unwrap().clone()
    };

    assert_eq!(flag("fail", state, skill, &["--reason", "a cable in the way"])["detail"], "flag stored");
    let flags = list();
    assert_eq!(flags.len(), 1, "{flags:?}");
    assert_eq!(flags[0]["skill"], cell.parts[skill].name.as_str());
    assert_eq!(flags[0]["exact_state"], false, "{flags:?}");
    let mut key_parts = names(&flags[0]["key_parts"]);
    let mut expected = names(&check["skills"][skill]["interaction_set"]);
    key_parts.sort();
    expected.sort();
    assert_eq!(key_parts, expected, "the flag's key is the skill's interaction set");
    // Another state with the same key is covered already, and clearing from there clears the flag.
    let same_key = state | 1 << outside;
    assert_eq!(flag("fail", same_key, skill, &[])["detail"], "already flagged");
    assert_eq!(flag("clear", same_key, skill, &[])["detail"], "flag cleared");
    assert!(list().is_empty());

    // With --exact-state the named state alone.
    assert_eq!(flag("fail", state, skill, &["--exact-state"])["exact_state"], true);
    let flags = list();
    assert_eq!(flags.len(), 1, "{flags:?}");
    assert_eq!(
        (&flags[0]["exact_state"], &flags[0]["key_parts"]),
        (&serde_json::json!(true), &serde_json::Value::Null)
    );
    assert_eq!(flag("fail", same_key, skill, &[])["detail"], "flag stored", "the other state is not covered");
    assert_eq!(list().len(), 2);
    // The keyed flag covers the named state too: one clear there clears both.
    flag("clear", state, skill, &[]);
    assert!(list().is_empty());

    let doc = run.finish(LIMIT);
    assert_eq!(doc["phase2"]["episodes"], 30);
    let (_, records) = journal::read(&run.data.join(journal::FILE_NAME)).unwrap();
    let scopes: Vec<(bool, bool)> =
        records.iter().filter_map(|r| r.flag_change()).map(|(c, _)| (c.set, c.exact_state)).collect();
    assert_eq!(scopes, vec![(true, false), (false, false), (true, true), (true, false), (false, false)], "{scopes:?}");
}
