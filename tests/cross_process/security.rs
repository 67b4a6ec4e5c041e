//! The security model of SECURITY.md, checked: a cell's services are reachable only by the cell's user,
//! and the bridge talks to its configured controller and nothing else.

use std::collections::BTreeSet;
use std::process::Command;
use std::time::Duration;

use twinplan_tests::controller::ControllerSimProcess;
use twinplan_tests::ipc::IpcWorld;
use twinplan_tests::process::Daemon;

use crate::TWINPLAN;

fn start(world: &IpcWorld, name: &str, args: &[&str]) -> Daemon {
    let mut env = world.env();
    env.push(("TWINPLAN_LOG", "info".to_string()));
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    Daemon::start(name, TWINPLAN, args, &env, &world.path(&format!("{name}.log")))
}

/// A throwaway system user, removed on drop.
struct OtherUser(String);

impl OtherUser {
    fn create() -> OtherUser {
        let name = format!("tpsec{}", std::process::id());
        let ok = Command::new("useradd")
            .args(["--system", "--no-create-home", "--shell", "/usr/sbin/nologin", &name])
            .status();
        assert!(ok.is_ok_and(|s| s.success()), "useradd {name}");
        OtherUser(name)
    }

    /// Runs `program args` as this user; its exit code and output.
    fn run(&self, program: &str, args: &[&str], env: &[(&str, String)]) -> (Option<i32>, String) {
        let mut command = Command::new("runuser");
        command.args(["-u", &self.0, "--", program]).args(args);
        for (k, v) in env {
            command.env(k, v);
        }
        let out = command.output().unwrap();
        (out.status.code(), format!("{}{}", String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr)))
    }
}

impl Drop for OtherUser {
    fn drop(&mut self) {
        let _ = Command::new("userdel").arg(&self.0).status();
    }
}

fn is_root() -> bool {
    std::fs::metadata("/proc/self").map(|m| std::os::unix::fs::MetadataExt::uid(&m) == 0).unwrap_or(false)
}

#[test]
fn a_cells_services_are_closed_to_other_users() {
    if !is_root() {
        eprintln!("not root: cannot create a second user to try; the check runs in CI, which runs as root");
        return;
    }
    let world = IpcWorld::new("security-users");
    let sim = start(&world, "sim", &["sim", "--instance", "0"]);
    assert!(sim.wait_for_log("simulator serving", Duration::from_secs(20)), "{}", sim.log());
    // Let the other user reach the root folder, so that what stops it is the services' own permissions.
    let mut dir = world.root.clone();
    loop {
        let _ = Command::new("chmod").arg("o+rx").arg(&dir).status();
        if !dir.pop() || dir == std::env::temp_dir() {
            break;
        }
    }
    let segments: Vec<_> = std::fs::read_dir("/dev/shm")
        .unwrap()
        .flatten()
        .filter(|e| e.file_name().to_string_lossy().starts_with(&world.prefix))
        .map(|e| e.path())
        .collect();
    assert!(!segments.is_empty(), "the simulator's shared memory exists");
    let other = OtherUser::create();
    let mut management = 0;
    for segment in &segments {
        let (code, out) = other.run("cat", &[&segment.display().to_string()], &[]);
        if segment.to_string_lossy().ends_with("global_mgmt") {
            // iceoryx2's global management segment is world-accessible by design (SECURITY.md says so): it holds
            // bookkeeping, no payload. If iceoryx2 ever closes it, this test says so and SECURITY.md must change.
            assert_eq!(code, Some(0), "the management segment is no longer world-readable: update SECURITY.md");
            management += 1;
            continue;
        }
        assert_ne!(code, Some(0), "{} is readable by another user: {out}", segment.display());
        assert!(out.contains("Permission denied"), "{out}");
    }
    assert!(segments.len() > management, "payload and port segments were tried");
    // Through twinplan itself: the other user sees no planner, no bridge and cannot join the services. The binary
    // is copied where that user may run it (the build's own folder may be private, as in a clean clone), so that
    // what refuses it is the services' permissions: an environment error, exit 2, never a bug.
    let binary = world.root.join("twinplan");
    std::fs::copy(TWINPLAN, &binary).unwrap();
    std::fs::set_permissions(&binary, std::os::unix::fs::PermissionsExt::from_mode(0o755)).unwrap();
    let env = world.env();
    let binary = binary.display().to_string();
    let (code, out) = other.run(&binary, &["--version"], &env);
    assert_eq!(code, Some(0), "the other user can run the copied binary: {out}");
    for command in [&["status", "--format", "json"][..], &["flag", "list", "--format", "json"]] {
        let (code, out) = other.run(&binary, command, &env);
        assert_eq!(code, Some(2), "another user's {command:?} is refused as an environment error: {out}");
        assert!(!out.contains("bug"), "{out}");
    }
}

/// The remote ports of `pid`'s TCP sockets (from /proc: its socket inodes, looked up in the kernel's tables).
fn tcp_peers(pid: u32) -> BTreeSet<u16> {
    let mut inodes = BTreeSet::new();
    for fd in std::fs::read_dir(format!("/proc/{pid}/fd")).unwrap().flatten() {
        if let Ok(target) = std::fs::read_link(fd.path()) {
            let t = target.to_string_lossy();
            if let Some(inode) = t.strip_prefix("socket:[").and_then(|s| s.strip_suffix(']')) {
                inodes.insert(inode.to_string());
            }
        }
    }
    let mut ports = BTreeSet::new();
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let text = std::fs::read_to_string(table).unwrap_or_default();
        for line in text.lines().skip(1) {
            let cols: Vec<&str> = line.split_whitespace().collect();
            if cols.len() > 9 && inodes.contains(cols[9]) {
                let port = cols[2].rsplit(':').next().and_then(|p| u16::from_str_radix(p, 16).ok()).unwrap_or(0);
                ports.insert(port);
            }
        }
    }
    ports
}

#[test]
fn the_bridge_talks_to_its_configured_controller_only() {
    let world = IpcWorld::new("security-bridge");
    let sim = ControllerSimProcess::start(TWINPLAN, &world.dir, 50.0, 1, &[]);
    let address: ur_proto::ControllerAddress = sim.address.parse().unwrap();
    let data = world.path("data").display().to_string();
    let bridge = start(&world, "bridge", &["bridge", "--controller", &sim.address, "--data", &data]);
    assert!(bridge.wait_for_log("connected", Duration::from_secs(20)), "{}", bridge.log());
    let peers = tcp_peers(bridge.pid());
    let allowed: BTreeSet<u16> = [address.dashboard, address.primary, address.secondary, address.rtde].into();
    assert!(!peers.is_empty(), "the bridge holds its controller connections");
    assert!(peers.is_subset(&allowed), "the bridge talks to {peers:?}, its controller is {allowed:?}");
    // It listens on nothing: every socket it holds is one of its four connections.
    assert_eq!(peers, allowed, "one connection per interface");
}

#[test]
fn one_controller_has_one_bridge_and_a_second_refuses_with_status_4() {
    let world = IpcWorld::new("second-bridge");
    let sim = ControllerSimProcess::start(TWINPLAN, &world.dir, 50.0, 1, &[]);
    let data = world.path("data").display().to_string();
    let first = start(&world, "bridge-1", &["bridge", "--controller", &sim.address, "--data", &data]);
    assert!(first.wait_for_log("bridge serving", Duration::from_secs(20)), "{}", first.log());
    let mut second = start(&world, "bridge-2", &["bridge", "--controller", &sim.address, "--data", &data]);
    let status = second.wait_for_exit(Duration::from_secs(20)).expect("the second bridge stops by itself");
    assert_eq!(status.code(), Some(4), "{}", second.log());
    let holder = format!("another bridge (pid {}) runs on the prefix", first.pid());
    assert!(second.log().contains(&holder), "{}", second.log());
    // A bridge under another prefix (so another service) on the same data folder is refused too, naming the holder.
    let mut env = world.env();
    env[0].1 = format!("{}other_", world.prefix);
    let env: Vec<(&str, &str)> = env.iter().map(|(k, v)| (*k, v.as_str())).collect();
    let args = ["bridge", "--controller", &sim.address, "--data", &data];
    let mut third = Daemon::start("bridge-3", TWINPLAN, &args, &env, &world.path("bridge-3.log"));
    let status = third.wait_for_exit(Duration::from_secs(20)).expect("the third bridge stops by itself");
    assert_eq!(status.code(), Some(4), "{}", third.log());
    assert!(third.log().contains(&format!("in use by bridge process {}", first.pid())), "{}", third.log());
    // The first one still serves, and `doctor` finds the set's pieces (no planner here: that check fails).
    let out = Command::new(TWINPLAN)
        .args(["doctor", "--controller", &sim.address, "--ipc-prefix", &world.prefix, "--format", "json"])
        .env("TWINPLAN_IPC_ROOT", world.root_str())
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "a planner is missing");
    let doc: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let check = |name: &str| {
        doc["checks"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["check"].as_str().unwrap().starts_with(name))
            .cloned()
            .unwrap()
    };
    assert_eq!(check("controller reachable")["ok"], true, "{doc}");
    assert_eq!(check("same user")["ok"], true, "{doc}");
    assert_eq!(check("processes")["ok"], false, "{doc}");
    assert!(check("processes")["detail"].as_str().unwrap().contains("twinplan-planner"), "{doc}");
}
