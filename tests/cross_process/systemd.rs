//! The daemon roles under systemd's notification protocol, without systemd: each role started with a test
//! `NOTIFY_SOCKET` and `WATCHDOG_USEC` sends `READY=1`, then watchdog pings from its work loop, and stops pinging
//! when the loop stalls (the `TWINPLAN_TEST_STALL_LOOP_AFTER_MS` hook) while the process lives on.

use std::os::unix::net::UnixDatagram;
use std::time::{Duration, Instant};

use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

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
    role.signal(libc::SIGKILL);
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
}
