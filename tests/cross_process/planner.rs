//! `twinplan planner` with `twinplan sim` processes: phase 1 over iceoryx2, through kills and restarts, with a
//! journal that loses nothing and records nothing twice.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::learning::{assert_no_evaluation_twice, journalled_evaluations, phase1_in_process, snapshot_state};
use twinplan_tests::process::{Daemon, Signal};

use crate::TWINPLAN;

const SEED: u64 = 7;
const MAX_EPISODES: u64 = 20_000;
const LIMIT: Duration = Duration::from_secs(120);

fn reference() -> ipc_types::Cell {
    ipc_types::cell::builtin::cranfield().map(|l| l.cell).unwrap_or_else(|e| panic!("{e}"))
}

fn env(world: &IpcWorld) -> Vec<(&'static str, String)> {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    env
}

fn start(world: &IpcWorld, name: &str, args: &[&str]) -> Daemon {
    let env = env(world);
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

fn start_sim(world: &IpcWorld, name: &str, instance: u32, cell: Option<&Path>) -> Daemon {
    let instance = instance.to_string();
    let mut args = vec!["sim", "--instance", instance.as_str()];
    let cell = cell.map(|c| c.display().to_string());
    if let Some(cell) = &cell {
        args.extend(["--cell", cell.as_str()]);
    }
    let sim = start(world, name, &args);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "{name} starts:\n{}", sim.log());
    sim
}

fn start_planner(world: &IpcWorld, name: &str, data: &Path, timeout_ms: &str) -> Daemon {
    let data = data.display().to_string();
    let seed = SEED.to_string();
    start(world, name, &["planner", "--data", &data, "--seed", &seed, "--eval-timeout-ms", timeout_ms])
}

fn finish(planner: &mut Daemon) {
    let status = planner.wait_for_exit(LIMIT).unwrap_or_else(|| panic!("the planner finishes:\n{}", planner.log()));
    assert!(status.success(), "the planner succeeds: {status:?}\n{}", planner.log());
}

/// Waits until the journal in `data` holds at least `n` evaluations.
fn wait_for_evaluations(data: &Path, n: usize, planner: &Daemon) {
    let deadline = Instant::now() + LIMIT;
    while Instant::now() < deadline {
        if data.join("journal.tpj").exists() && journalled_evaluations(data).len() >= n {
            return;
        }
        std::thread::sleep(Duration::from_millis(20));
    }
    panic!("the journal never reached {n} evaluations:\n{}", planner.log());
}

fn assert_learned_like_in_process(data: &Path) {
    let expected = phase1_in_process(&reference(), SEED, MAX_EPISODES);
    let learned = snapshot_state(data);
    assert_eq!(learned.pp, expected.pp, "the PP table over the processes is the in-process one");
    assert_eq!(learned.counters.twin_episodes, expected.counters.twin_episodes);
    assert_eq!(learned.rng, expected.rng, "and the generator is in the same state");
    assert!(learned.phase1_settled());
}

fn data_dir(world: &IpcWorld) -> PathBuf {
    world.path("data")
}

#[test]
fn phase1_over_two_simulators_learns_the_in_process_table() {
    let world = IpcWorld::new("two-sims");
    let mut sims = [start_sim(&world, "sim-0", 0, None), start_sim(&world, "sim-1", 1, None)];
    let data = data_dir(&world);
    let mut planner = start_planner(&world, "planner", &data, "2000");
    finish(&mut planner);
    assert_learned_like_in_process(&data);
    assert!(assert_no_evaluation_twice(&data) > 100);
    for sim in &mut sims {
        sim.signal(Signal::TERM);
        let status = sim.wait_for_exit(Duration::from_secs(10)).expect("the simulator stops");
        assert!(status.success());
        let served: u64 = sim
            .log()
            .lines()
            .find_map(|l| l.split("served=").nth(1).and_then(|v| v.split_whitespace().next()?.parse().ok()))
            .unwrap_or(0);
        assert!(served > 0, "{} took its share of the requests:\n{}", sim.name, sim.log());
    }
}

#[test]
fn killed_simulators_are_replaced_without_changing_what_is_learned() {
    let world = IpcWorld::new("kill-sims");
    let data = data_dir(&world);
    let mut sim = start_sim(&world, "sim-a0", 0, None);
    let mut planner = start_planner(&world, "planner", &data, "300");
    let mut kills = 0;
    // Phase 1 asks about 240 keys of this cell in all (an answer stands for every state with its key): six kills
    // spread over the first 180.
    for round in 1..=6 {
        wait_for_evaluations(&data, round * 30, &planner);
        sim.signal(Signal::KILL);
        let _ = sim.wait_for_exit(Duration::from_secs(10));
        kills += 1;
        sim = start_sim(&world, &format!("sim-b{round}"), (round % 2) as u32, None);
    }
    finish(&mut planner);
    assert_eq!(kills, 6);
    assert_learned_like_in_process(&data);
    assert_no_evaluation_twice(&data);
    drop(sim);
}

#[test]
fn a_simulator_of_another_cell_is_refused_until_a_matching_one_comes() {
    let world = IpcWorld::new("other-cell");
    let text = ipc_types::cell::builtin::CRANFIELD_TOML.replacen("goal_position = 0.001", "goal_position = 0.0012", 1);
    let other = world.path("other.toml");
    std::fs::write(&other, text).expect("write the other cell");
    let _wrong = start_sim(&world, "sim-other", 0, Some(&other));
    let data = data_dir(&world);
    let mut planner = start_planner(&world, "planner", &data, "300");
    assert!(
        planner.wait_for_log("simulator loaded another cell", Duration::from_secs(20)),
        "the planner refuses the other cell's simulator:\n{}",
        planner.log()
    );
    assert!(planner.wait_for_log("waiting for a simulator", Duration::from_secs(20)), "{}", planner.log());
    assert_eq!(journalled_evaluations(&data).len(), 0, "nothing is learned from another cell");
    let _right = start_sim(&world, "sim-right", 1, None);
    finish(&mut planner);
    assert_learned_like_in_process(&data);
}

/// The only simulator misses the planner's deadline once (the test hook delays its first answer, as a loaded
/// machine would) and then keeps up: it is asked again, and phase 1 finishes. The planner used to hold it suspect
/// forever and wait for another simulator that never came.
#[test]
fn a_simulator_that_answered_late_once_is_asked_again() {
    let world = IpcWorld::new("slow-sim");
    let mut env = env(&world);
    env.push(("TWINPLAN_TEST_SIM_STALL_FIRST_ANSWER_MS", "1500".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let sim = Daemon::start("sim-slow", TWINPLAN, &["sim", "--instance", "0"], &env, &world.path("sim-slow.log"));
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "{}", sim.log());
    let data = data_dir(&world);
    let mut planner = start_planner(&world, "planner", &data, "300");
    finish(&mut planner);
    assert!(planner.log().contains("no answer in time"), "the first answer came late:\n{}", planner.log());
    assert_learned_like_in_process(&data);
}

#[test]
fn a_killed_planner_carries_on_from_its_journal() {
    let world = IpcWorld::new("kill-planner");
    let _sims = [start_sim(&world, "sim-0", 0, None), start_sim(&world, "sim-1", 1, None)];
    let data = data_dir(&world);
    let mut first = start_planner(&world, "planner-1", &data, "2000");
    // About 240 keys in all: killed past the middle.
    wait_for_evaluations(&data, 150, &first);
    first.signal(Signal::KILL);
    let _ = first.wait_for_exit(Duration::from_secs(10));
    let before = journalled_evaluations(&data).len();
    assert!(before >= 150);

    let mut second = start_planner(&world, "planner-2", &data, "2000");
    finish(&mut second);
    let after = assert_no_evaluation_twice(&data);
    assert!(after >= before, "nothing journalled is lost");
    assert_learned_like_in_process(&data);
    assert!(second.log().contains("planner started"), "{}", second.log());
}

#[test]
fn a_corrupt_journal_stops_the_planner_with_status_2_and_says_where() {
    let world = IpcWorld::new("corrupt");
    let data = data_dir(&world);
    {
        let _sim = start_sim(&world, "sim-0", 0, None);
        let mut planner = start_planner(&world, "planner", &data, "2000");
        finish(&mut planner);
    }
    let path = data.join("journal.tpj");
    let mut bytes = std::fs::read(&path).expect("the journal");
    let middle = bytes.len() / 2;
    bytes[middle] ^= 0x5a;
    std::fs::write(&path, &bytes).expect("damage the journal");
    let mut planner = start_planner(&world, "planner-again", &data, "2000");
    let status = planner.wait_for_exit(LIMIT).expect("the planner stops");
    assert_eq!(status.code(), Some(2), "bad data exits 2:\n{}", planner.log());
    let log = planner.log();
    assert!(log.contains("journal.tpj") && log.contains("corrupt"), "the error says which file and why:\n{log}");
}

#[test]
fn a_second_planner_on_a_data_folder_in_use_exits_4_naming_the_holder() {
    let world = IpcWorld::new("planner-lock");
    let data = data_dir(&world);
    // No simulator: the first planner waits for one, holding its folder.
    let first = start_planner(&world, "planner-1", &data, "2000");
    assert!(first.wait_for_log("waiting for a simulator", Duration::from_secs(20)), "{}", first.log());
    let mut second = start_planner(&world, "planner-2", &data, "2000");
    let status = second.wait_for_exit(Duration::from_secs(20)).expect("the second planner stops by itself");
    assert_eq!(status.code(), Some(4), "refused:\n{}", second.log());
    let log = second.log();
    assert!(log.contains(&format!("in use by planner process {}", first.pid())), "the holder's pid is named:\n{log}");
    // Once the holder is gone (killed: the kernel drops its lock), the folder is free.
    first.signal(Signal::KILL);
    let mut first = first;
    let _ = first.wait_for_exit(Duration::from_secs(10));
    let _sim = start_sim(&world, "sim-0", 0, None);
    let mut third = start_planner(&world, "planner-3", &data, "2000");
    finish(&mut third);
}
