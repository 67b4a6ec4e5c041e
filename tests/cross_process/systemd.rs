//! The daemon roles under systemd's notification protocol, without systemd: each role started with a test
//! `NOTIFY_SOCKET` and `WATCHDOG_USEC` sends `READY=1`, then watchdog pings from its work loop, and stops pinging
//! when the loop stalls (the `TWINPLAN_TEST_STALL_LOOP_AFTER_MS` hook) while the process lives on.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::{Daemon, Signal};

use crate::TWINPLAN;

/// What a role told the socket, with when.
fn listen(socket: &UnixDatagram, for_how_long: Duration) -> Vec<(Instant, String)> {
    let mut got = Vec::new();
    let end = Instant::now() + for_how_long;
    let mut buf = [0u8; 4096];
    while Instant::now() < end {
        socket
            .set_read_timeout(Some(end.saturating_duration_since(Instant::now()).max(Duration::from_millis(1))))
            .unwrap();
        if let Ok(n) = socket.recv(&mut buf) {
            got.push((Instant::now(), String::from_utf8_lossy(&buf[..n]).into_owned()));
        }
    }
    got
}

fn check_role(world: &IpcWorld, name: &str, args: &[&str]) {
    let path = world.path(&format!("{name}.notify"));
    let socket = UnixDatagram::bind(&path).unwrap();
    let mut env = world.env();
    env.push(("NOTIFY_SOCKET", path.display().to_string()));
    env.push(("WATCHDOG_USEC", "1000000".to_string()));
    env.push(("TWINPLAN_TEST_STALL_LOOP_AFTER_MS", "2500".to_string()));
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let mut role = Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")));
    let started = Instant::now();
    let before_stall = listen(&socket, Duration::from_millis(2200));
    assert!(
        before_stall.first().is_some_and(|(_, m)| m.contains("READY=1")),
        "{name}: READY=1 first, got {before_stall:?}\n{}",
        role.log()
    );
    let pings: Vec<Instant> = before_stall.iter().filter(|(_, m)| m.contains("WATCHDOG=1")).map(|(t, _)| *t).collect();
    assert!(pings.len() >= 2, "{name}: pings at half of a 1 s watchdog, got {}: {before_stall:?}", pings.len());
    assert!(pings.windows(2).all(|w| w[1] - w[0] < Duration::from_millis(1000)), "{name}: pings within the watchdog");
    // The hook stalls the loop at 2.5 s: from about then on, silence, with the process still there.
    let after = listen(&socket, Duration::from_millis(2000));
    let late: Vec<_> =
        after.iter().filter(|(t, m)| m.contains("WATCHDOG=1") && *t > started + Duration::from_millis(3100)).collect();
    assert!(late.is_empty(), "{name}: no ping once the loop stalled: {after:?}");
    assert!(role.wait_for_exit(Duration::ZERO).is_none(), "{name}: the process lives on; only its loop stalled");
    role.signal(Signal::KILL);
    let _ = role.wait_for_exit(Duration::from_secs(5));
}

#[test]
fn every_role_says_ready_pings_from_its_loop_and_stops_when_the_loop_stalls() {
    let world = IpcWorld::new("systemd-notify");
    check_role(&world, "sim", &["sim", "--instance", "0"]);
    let data = world.path("data").display().to_string();
    // The bridge serves (and pings) while its controller is unreachable; the planner while it waits for a simulator.
    check_role(
        &world,
        "bridge",
        &["bridge", "--controller", "ur://127.0.0.1?dashboard=1&primary=1&secondary=1&rtde=1", "--data", &data],
    );
    check_role(&world, "planner", &["planner", "--data", &data]);
}

#[test]
fn install_stages_the_units_and_keeps_the_integrators_files() {
    let world = IpcWorld::new("install");
    let root = world.path("root");
    let run = twinplan_tests::run(TWINPLAN, &["install", "--root", &root.display().to_string(), "--format", "json"]);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let doc = run.json();
    assert!(doc["written"].as_array().unwrap().len() >= 9, "{doc}");
    for unit in ["twinplan.target", "twinplan-planner.service", "twinplan-bridge.service", "twinplan-sim@.service"] {
        assert!(root.join("usr/lib/systemd/system").join(unit).exists(), "{unit}");
    }
    assert!(root.join("usr/bin/twinplan").exists());
    // Installing again keeps the integrator's configuration and cell.
    std::fs::write(root.join("etc/twinplan/twinplan.env"), "TWINPLAN_EPISODES=7\n").unwrap();
    let again = twinplan_tests::run(TWINPLAN, &["install", "--root", &root.display().to_string(), "--format", "json"]);
    assert_eq!(again.code, Some(0), "{}", again.stderr);
    assert_eq!(std::fs::read_to_string(root.join("etc/twinplan/twinplan.env")).unwrap(), "TWINPLAN_EPISODES=7\n");
    assert_eq!(again.json()["kept"].as_array().unwrap().len(), 2);

    // What a user of the installed set finds: completions, a man page per command, the pages the units name.
    for file in [
        "usr/share/bash-completion/completions/twinplan",
        "usr/share/zsh/vendor-completions/_twinplan",
        "usr/share/fish/vendor_completions.d/twinplan.fish",
        "usr/share/man/man1/twinplan.1",
        "usr/share/man/man1/twinplan-planner.1",
        "usr/share/man/man1/twinplan-flag-fail.1",
        "usr/share/doc/twinplan/README.md",
        "usr/share/doc/twinplan/commands.md",
    ] {
        assert!(root.join(file).exists(), "{file} is installed");
    }
    let planner = std::fs::read_to_string(root.join("usr/lib/systemd/system/twinplan-planner.service")).unwrap();
    for line in planner.lines().filter(|l| l.starts_with("Documentation=")) {
        for doc in line["Documentation=".len()..].split_whitespace() {
            let installed = match doc.split_once(':') {
                Some(("file", path)) => root.join(path.trim_start_matches("//").trim_start_matches('/')),
                Some(("man", page)) => root.join("usr/share/man/man1").join(page.replace("(1)", ".1")),
                _ => panic!("an unknown documentation link {doc}"),
            };
            assert!(installed.exists(), "{doc} points at {}, which install wrote", installed.display());
        }
    }
    assert!(planner.contains("StateDirectory=twinplan"), "systemd owns the state folder");
    assert!(!root.join("var/lib/twinplan").exists(), "install leaves the state folder to systemd");

    // Uninstall removes what install wrote and keeps the configuration and the data.
    std::fs::create_dir_all(root.join("var/lib/twinplan")).unwrap();
    std::fs::write(root.join("var/lib/twinplan/journal.tpj"), b"learned").unwrap();
    let gone = twinplan_tests::run(TWINPLAN, &["uninstall", "--root", &root.display().to_string(), "--format", "json"]);
    assert_eq!(gone.code, Some(0), "{}", gone.stderr);
    assert!(!root.join("usr/bin/twinplan").exists() && !root.join("usr/share/man/man1/twinplan.1").exists());
    assert!(!root.join("usr/lib/systemd/system/twinplan-planner.service").exists());
    assert!(root.join("etc/twinplan/twinplan.env").exists() && root.join("etc/twinplan/cell.toml").exists());
    assert_eq!(std::fs::read(root.join("var/lib/twinplan/journal.tpj")).unwrap(), b"learned");
    assert_eq!(gone.json()["kept"].as_array().unwrap().len(), 2);
}

#[test]
fn a_local_install_under_usr_local_points_its_units_at_its_own_binary() {
    let world = IpcWorld::new("install-local");
    let root = world.path("root");
    let args = ["install", "--root", &root.display().to_string(), "--prefix", "/usr/local", "--format", "json"];
    let run = twinplan_tests::run(TWINPLAN, &args);
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    assert!(root.join("usr/local/bin/twinplan").exists() && !root.join("usr/bin/twinplan").exists());
    let unit = std::fs::read_to_string(root.join("usr/local/lib/systemd/system/twinplan-bridge.service")).unwrap();
    assert!(unit.contains("ExecStart=/usr/local/bin/twinplan bridge"), "{unit}");
    assert!(unit.contains("file:///usr/local/share/doc/twinplan/README.md"), "{unit}");
    assert!(root.join("usr/local/share/man/man1/twinplan-bridge.1").exists());
    let relative =
        twinplan_tests::run(TWINPLAN, &["install", "--root", &root.display().to_string(), "--prefix", "usr"]);
    assert_eq!(relative.code, Some(2), "a relative prefix is bad input");
}
