//! `twinplan doctor`: whether this machine and user can run the process set, check by check.

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::os::unix::fs::MetadataExt;
use std::time::Duration;

use anyhow::anyhow;
use ipc_services::open;
use serde::Serialize;
use serde_json::json;

use crate::Outcome;
use crate::cli::{DoctorArgs, Global};
use crate::exit::Failure;
use crate::output::{emit, listed};

#[derive(Debug, Serialize)]
struct Check {
    check: String,
    ok: bool,
    detail: String,
}

pub fn doctor(global: &Global, args: &DoctorArgs) -> Outcome {
    let mut checks = Vec::new();
    let root = args.operator.ipc_root.clone();
    checks.push(Check {
        check: "prefix and root".into(),
        ok: true,
        detail: format!(
            "prefix {:?}, root {}",
            global.ipc_prefix,
            root.as_deref().unwrap_or("/tmp/iceoryx2/ (iceoryx2's default)")
        ),
    });
    // Shared memory lives in /dev/shm under the prefix, owner-only: every process must be the same user.
    let me = effective_uid();
    let mut owners = std::collections::BTreeSet::new();
    let mut files = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&global.ipc_prefix) {
                files += 1;
                if let Ok(m) = e.metadata() {
                    owners.insert(m.uid());
                }
            }
        }
    }
    checks.push(Check {
        check: "shared memory".into(),
        ok: files > 0,
        detail: format!("{files} segments under the prefix in /dev/shm"),
    });
    let same = owners.iter().all(|&o| Some(o) == me);
    checks.push(Check {
        check: "same user for all processes".into(),
        ok: same,
        detail: format!(
            "owners {}, this command runs as {}",
            listed(owners.iter().map(|uid| format!("uid {uid}")), "none"),
            me.map_or("?".into(), |u| format!("uid {u}"))
        ),
    });
    match open::nodes(&global.ipc_prefix, root.as_deref()) {
        Ok(nodes) => {
            let dead: Vec<&str> = nodes.iter().filter(|n| !n.alive).map(|n| n.name.as_str()).collect();
            let roles = ["twinplan-planner", "twinplan-bridge"];
            let missing: Vec<&str> =
                roles.iter().copied().filter(|r| !nodes.iter().any(|n| n.alive && n.name == *r)).collect();
            let sims = nodes.iter().filter(|n| n.alive && n.name.starts_with("twinplan-sim-")).count();
            checks.push(Check {
                check: "processes".into(),
                ok: missing.is_empty() && sims > 0,
                detail: format!(
                    "{} alive, {sims} simulators; missing {}; dead {}",
                    nodes.len() - dead.len(),
                    listed(&missing, "none"),
                    listed(&dead, "none")
                ),
            });
        }
        Err(e) => checks.push(Check { check: "processes".into(), ok: false, detail: e.to_string() }),
    }
    if let Some(address) = &args.controller {
        let address = crate::commands::exec_skill::parse_address(address)?;
        let (ok, detail) = dashboard_remote(&address);
        checks.push(Check { check: "controller reachable, remote control on".into(), ok, detail });
    }
    let all_ok = checks.iter().all(|c| c.ok);
    emit(global, &json!({"ok": all_ok, "checks": checks}), |_| {
        for c in &checks {
            println!("[{}] {}: {}", if c.ok { " ok " } else { "FAIL" }, c.check, c.detail);
        }
    })?;
    if all_ok { Ok(()) } else { Err(Failure::shown(Failure::Failed(anyhow!("some checks failed")))) }
}

/// This process's user, as the owner of its /proc entry.
fn effective_uid() -> Option<u32> {
    std::fs::metadata("/proc/self").ok().map(|m| m.uid())
}

fn dashboard_remote(address: &ur_proto::ControllerAddress) -> (bool, String) {
    let socket = address.socket(address.dashboard);
    let stream = match socket.parse().map(|a| TcpStream::connect_timeout(&a, Duration::from_secs(3))) {
        Ok(Ok(s)) => s,
        Ok(Err(e)) => return (false, format!("dashboard {socket}: {e}")),
        Err(_) => match TcpStream::connect(&socket) {
            Ok(s) => s,
            Err(e) => return (false, format!("dashboard {socket}: {e}")),
        },
    };
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let mut writer = match stream.try_clone() {
        Ok(w) => w,
        Err(e) => return (false, e.to_string()),
    };
    let mut reader = BufReader::new(stream);
    let mut greeting = String::new();
    if reader.read_line(&mut greeting).is_err() {
        return (false, format!("dashboard {socket}: no greeting"));
    }
    if writer.write_all(b"is in remote control\n").is_err() {
        return (false, format!("dashboard {socket}: cannot ask"));
    }
    let mut answer = String::new();
    match reader.read_line(&mut answer) {
        Ok(_) if answer.trim() == "true" => (true, format!("dashboard {socket}: remote control on")),
        Ok(_) => (false, format!("dashboard {socket}: remote control is off ({})", answer.trim())),
        Err(e) => (false, format!("dashboard {socket}: {e}")),
    }
}
