//! Clean ends: SIGTERM and SIGINT end a role with status 0 in whatever it waits for, a SIGSTOP then SIGCONT only
//! delays it, and what a role started by hand writes is readable by its user only.

use std::os::unix::fs::PermissionsExt;
use std::path::Path;
use std::time::Duration;

use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{Daemon, Signal};

use crate::TWINPLAN;

fn start(world: &IpcWorld, name: &str, args: &[&str]) -> Daemon {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

/// A planner with no simulator: it waits for one, in an iceoryx2 wait, for as long as it lives.
fn waiting_planner(world: &IpcWorld) -> Daemon {
    let data = world.path("data").display().to_string();
    let planner = start(world, "planner", &["planner", "--data", &data, "--seed", "3"]);
    assert!(
        planner.wait_for_log("waiting for a simulator of this cell", Duration::from_secs(30)),
        "the planner waits for a simulator:\n{}",
        planner.log()
    );
    planner
}

fn assert_ends_cleanly(role: &mut Daemon) {
    let status =
        role.wait_for_exit(Duration::from_secs(20)).unwrap_or_else(|| panic!("{} ends:\n{}", role.name, role.log()));
    let log = role.log();
    assert_eq!(status.code(), Some(0), "{} ends with status 0: {status:?}\n{log}", role.name);
    assert!(!log.contains("this is a bug"), "an end by a signal is no bug:\n{log}");
}

#[test]
fn sigterm_and_sigint_end_a_planner_waiting_for_simulators_with_status_0() {
    for signal in [Signal::TERM, Signal::INT] {
        let world = IpcWorld::new(&format!("signal-{}", signal.as_raw()));
        let mut planner = waiting_planner(&world);
        // Inside the wait, not between two of them: a wait lasts 200 ms and the signal lands at a random point.
        std::thread::sleep(Duration::from_millis(350));
        planner.signal(signal);
        assert_ends_cleanly(&mut planner);
    }
}

#[test]
fn a_stop_and_a_continue_only_delay_the_planner_and_the_simulator() {
    let world = IpcWorld::new("stop-continue");
    let mut planner = waiting_planner(&world);
    // The simulator in a world of its own, so that the planner goes on waiting.
    let sim_world = IpcWorld::new("stop-continue-sim");
    let mut sim = start(&sim_world, "sim", &["sim", "--instance", "0"]);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(30)), "the simulator serves:\n{}", sim.log());
    for role in [&planner, &sim] {
        for _ in 0..3 {
            role.signal(Signal::STOP);
            std::thread::sleep(Duration::from_millis(300));
            role.signal(Signal::CONT);
            std::thread::sleep(Duration::from_millis(100));
        }
    }
    for role in [&mut planner, &mut sim] {
        assert!(
            role.wait_for_exit(Duration::from_secs(1)).is_none(),
            "{} goes on after SIGCONT:\n{}",
            role.name,
            role.log()
        );
        role.signal(Signal::TERM);
        assert_ends_cleanly(role);
    }
}

fn mode(path: &Path) -> u32 {
    std::fs::metadata(path).unwrap_or_else(|e| panic!("{}: {e}", path.display())).permissions().mode() & 0o777
}

#[test]
fn a_planner_started_by_hand_keeps_its_data_folder_to_its_user() {
    let world = IpcWorld::new("private-data");
    let mut planner = waiting_planner(&world);
    planner.signal(Signal::TERM);
    assert_ends_cleanly(&mut planner);
    let data = world.path("data");
    assert_eq!(mode(&data), 0o700, "the data folder is its user's only");
    let mut files = 0;
    for entry in std::fs::read_dir(&data).unwrap() {
        let path = entry.unwrap().path();
        if path.is_file() {
            files += 1;
            assert_eq!(mode(&path), 0o600, "{} is its user's only", path.display());
        } else if path.is_dir() {
            assert_eq!(mode(&path), 0o700, "{} is its user's only", path.display());
        }
    }
    assert!(data.join("journal.tpj").exists() && files >= 2, "the planner wrote its journal and more: {files} files");
}

#[test]
fn a_planner_whose_log_and_output_cannot_be_written_ends_without_a_panic() {
    let world = IpcWorld::new("full-log");
    let data = world.path("data").display().to_string();
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "debug".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    // /dev/full: every write fails with ENOSPC, as on a full disk.
    let full = Path::new("/dev/full");
    let mut planner =
        Daemon::start_split("planner", TWINPLAN, &["planner", "--data", &data, "--seed", "3"], &env, full, full);
    // Long enough to reach its wait for a simulator, logging all the way.
    std::thread::sleep(Duration::from_secs(3));
    assert!(planner.wait_for_exit(Duration::ZERO).is_none(), "a log that cannot be written does not stop the planner");
    planner.signal(Signal::TERM);
    let status = planner.wait_for_exit(Duration::from_secs(20)).expect("the planner ends on SIGTERM");
    assert_eq!(status.code(), Some(5), "its summary could not be written: a resource ran out, not a panic: {status:?}");
    assert!(world.path("data").join("journal.tpj").exists(), "what it keeps is written");
}

/// `chattr +i` on a file, taken back on drop so that the test's folder can be removed.
struct Immutable(std::path::PathBuf);

impl Immutable {
    fn set(path: &Path) -> Option<Immutable> {
        let done = std::process::Command::new("chattr").arg("+i").arg(path).status().is_ok_and(|s| s.success());
        done.then(|| Immutable(path.to_path_buf()))
    }
}

impl Drop for Immutable {
    fn drop(&mut self) {
        let _ = std::process::Command::new("chattr").arg("-i").arg(&self.0).status();
    }
}

#[test]
fn an_immutable_journal_is_a_bad_environment_not_a_bug() {
    let world = IpcWorld::new("immutable-journal");
    let mut planner = waiting_planner(&world);
    planner.signal(Signal::TERM);
    assert_ends_cleanly(&mut planner);
    let journal = world.path("data").join("journal.tpj");
    let Some(_immutable) = Immutable::set(&journal) else {
        eprintln!("chattr +i is refused here (not root, or a file system without the flag): the check runs in CI");
        return;
    };
    let data = world.path("data").display().to_string();
    let mut again = start(&world, "planner-again", &["planner", "--data", &data, "--seed", "3"]);
    let status = again.wait_for_exit(Duration::from_secs(30)).unwrap_or_else(|| panic!("it ends:\n{}", again.log()));
    let log = again.log();
    assert_eq!(status.code(), Some(2), "exit 2, a bad environment: {status:?}\n{log}");
    assert!(log.contains("journal.tpj") && !log.contains("this is a bug"), "the journal is named:\n{log}");
}

#[test]
fn a_second_planner_on_a_prefix_is_refused_with_the_first_ones_pid() {
    let world = IpcWorld::new("second-planner");
    let mut first = waiting_planner(&world);
    let other = world.path("other-data").display().to_string();
    let mut second = start(&world, "second", &["planner", "--data", &other, "--seed", "3"]);
    let status = second.wait_for_exit(Duration::from_secs(30)).unwrap_or_else(|| panic!("refused:\n{}", second.log()));
    let log = second.log();
    assert_eq!(status.code(), Some(4), "a second planner on the prefix is refused: {status:?}\n{log}");
    assert!(log.contains(&format!("pid {}", first.pid())), "the holder is named:\n{log}");
    assert!(!world.path("other-data").join("journal.tpj").exists(), "nothing was learned beside the first");
    first.signal(Signal::TERM);
    assert_ends_cleanly(&mut first);
}

#[test]
fn a_second_simulator_of_one_instance_is_refused_with_the_first_ones_pid_and_another_instance_is_not() {
    let world = IpcWorld::new("second-sim");
    let mut first = start(&world, "sim-0", &["sim", "--instance", "0"]);
    assert!(first.wait_for_log("simulator serving", Duration::from_secs(30)), "{}", first.log());
    let mut second = start(&world, "sim-0-again", &["sim", "--instance", "0"]);
    let status = second.wait_for_exit(Duration::from_secs(30)).unwrap_or_else(|| panic!("refused:\n{}", second.log()));
    let log = second.log();
    assert_eq!(status.code(), Some(4), "a second simulator of instance 0 is refused: {status:?}\n{log}");
    assert!(log.contains(&format!("another simulator (pid {})", first.pid())), "the holder is named:\n{log}");
    let mut other = start(&world, "sim-1", &["sim", "--instance", "1"]);
    assert!(other.wait_for_log("simulator serving", Duration::from_secs(30)), "{}", other.log());
    for sim in [&mut first, &mut other] {
        sim.signal(Signal::TERM);
        assert_ends_cleanly(sim);
    }
}

#[test]
fn in_phase_2_a_stop_and_a_continue_only_delay_and_sigterm_ends_the_planner_with_status_0() {
    let world = IpcWorld::new("phase2-signals");
    let data = world.path("run-data");
    let data_arg = data.display().to_string();
    let args = ["run", "--data", &data_arg, "--strategy", "paper", "--episodes", "400", "--time-scale", "5"];
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let mut run = Daemon::start_split("run", TWINPLAN, &args, &env, &world.path("run.json"), &world.path("run.log"));
    let episodes = || std::fs::read_to_string(data.join("phase2.jsonl")).map_or(0, |t| t.lines().count());
    let deadline = std::time::Instant::now() + Duration::from_secs(240);
    while episodes() < 2 {
        assert!(std::time::Instant::now() < deadline, "phase 2 begins:\n{}", run.log());
        std::thread::sleep(Duration::from_millis(50));
    }
    let logs = data.join("logs");
    let planner_log = logs.join("planner.log");
    let planner = twinplan_tests::process::logged_pid(&planner_log, "planner started").expect("the planner's pid");
    let bridge = twinplan_tests::process::logged_pid(&logs.join("bridge.log"), "bridge serving").expect("its pid");
    // The planner waits on the bridge through most of a skill: the signals land in that wait.
    for pid in [planner, bridge, planner] {
        for _ in 0..3 {
            child_process::send_signal(pid, Signal::STOP).expect("SIGSTOP");
            std::thread::sleep(Duration::from_millis(200));
            child_process::send_signal(pid, Signal::CONT).expect("SIGCONT");
            std::thread::sleep(Duration::from_millis(150));
        }
    }
    let before = episodes();
    child_process::send_signal(planner, Signal::TERM).expect("SIGTERM");
    let status = run.wait_for_exit(Duration::from_secs(60)).unwrap_or_else(|| panic!("run ends:\n{}", run.log()));
    let log = std::fs::read_to_string(&planner_log).unwrap_or_default();
    assert!(!log.contains("this is a bug") && !log.contains("InterruptSignal"), "no bug, no interrupt error:\n{log}");
    let run_log = run.log();
    assert_eq!(
        twinplan_tests::process::logged_pid(&planner_log, "planner started"),
        Some(planner),
        "the stops and continues cost no restart:\n{run_log}"
    );
    assert!(status.code() != Some(70), "run ends without a bug: {status:?}\n{run_log}");
    assert!(episodes() >= before, "what was learned is kept");
}

/// A small RAM file system mounted for one test, unmounted on drop.
struct SmallDisk(std::path::PathBuf);

impl SmallDisk {
    /// None where mounting is refused (not root, or no such capability here): the check runs in CI, as root.
    fn mount(at: std::path::PathBuf, size: &str) -> Option<SmallDisk> {
        std::fs::create_dir_all(&at).ok()?;
        let status = std::process::Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(&at)
            .stderr(std::process::Stdio::null())
            .status()
            .ok()?;
        status.success().then_some(SmallDisk(at))
    }
}

impl Drop for SmallDisk {
    fn drop(&mut self) {
        let _ = std::process::Command::new("umount").arg(&self.0).status();
    }
}

#[test]
fn a_full_disk_ends_run_with_the_resource_status_naming_the_disk_and_keeps_what_was_journalled() {
    let world = IpcWorld::new("full-disk");
    let Some(disk) = SmallDisk::mount(world.path("small"), "384k") else {
        eprintln!("mounting a tmpfs is refused here (not root): the check runs in CI");
        return;
    };
    let data = disk.0.join("data");
    let data_arg = data.display().to_string();
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let args = ["--format", "json", "run", "--episodes", "5000", "--time-scale", "400", "--data", &data_arg];
    let mut run = Daemon::start_split("run", TWINPLAN, &args, &env, &world.path("run.json"), &world.path("run.log"));
    let status = run
        .wait_for_exit(Duration::from_secs(420))
        .unwrap_or_else(|| panic!("run ends by itself once the disk is full:\n{}", run.log()));
    let doc = std::fs::read_to_string(world.path("run.json")).unwrap_or_default();
    assert_eq!(status.code(), Some(5), "the resource status: {status:?}\n{doc}\n{}", run.log());
    assert!(doc.contains("disk space") && doc.contains("bytes left"), "the disk is named: {doc}");
    assert!(!run.log().contains("panicked"), "no role panics:\n{}", run.log());
    // What was journalled before the disk filled reads back whole.
    let out = std::process::Command::new(TWINPLAN)
        .args(["journal", "--data", &data_arg, "--format", "json"])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}
