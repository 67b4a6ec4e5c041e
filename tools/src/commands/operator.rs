//! The operator's commands against a running process set: `flag fail|clear|list`, `ack`, `reset-done`, `status`,
//! `plan` and `doctor`. They meet the set under its `--ipc-prefix` (and `TWINPLAN_IPC_ROOT`) and must run as the
//! set's user: iceoryx2's shared memory is owner-only.
//!
//! Exit statuses: 3 when nothing answers (the planner or the bridge is not running under this prefix, or runs as
//! another user), 4 when the planner or the bridge refuses (a flag that is not set, nothing to acknowledge).

use std::io::{BufRead, BufReader, Write};
use std::net::TcpStream;
use std::os::unix::fs::MetadataExt;
use std::time::Duration;

use anyhow::anyhow;
use ipc_services::open;
use ipc_types::wire::{
    BridgeAnswer, BridgeQuery, CellFingerprint, OperatorAnswer, OperatorQuery, PlannerPhase, ServiceNames,
    TransportStatus,
};
use ipc_types::{AssemblyState, Cell};
use planner_daemon::operators;
use robot_bridge::daemon;
use serde::Serialize;
use serde_json::json;

use super::{load_cell, part_list};
use crate::Outcome;
use crate::cli::{DoctorArgs, FlagArgs, FlagCommand, Global, OperatorArgs};
use crate::exit::Failure;
use crate::output::{emit, listed};

fn ask_planner(
    global: &Global,
    args: &OperatorArgs,
    cell: &Cell,
    query: &OperatorQuery,
) -> Result<OperatorAnswer, Failure> {
    let slow = || eprintln!("waiting for the planner: it takes a flag between two skills");
    let answer = operators::ask_planner(&global.ipc_prefix, args.ipc_root.as_deref(), cell, query, slow).map_err(
        |e| match e {
            operators::AskError::NoAnswer { .. } => Failure::Unreachable(anyhow!(e)),
            _ => Failure::Internal(anyhow!(e)),
        },
    )?;
    match answer.status {
        TransportStatus::Ok => Ok(answer),
        TransportStatus::CellMismatch => {
            Err(Failure::Refused(anyhow!("the planner runs another cell: {}", answer.detail)))
        }
        other => Err(Failure::Internal(anyhow!("the planner answered {}: {}", other.name(), answer.detail))),
    }
}

fn ask_bridge(global: &Global, args: &OperatorArgs, cell: &Cell, query: BridgeQuery) -> Result<BridgeAnswer, Failure> {
    daemon::ask_bridge(&global.ipc_prefix, args.ipc_root.as_deref(), cell, query, operators::ANSWER_TIMEOUT * 3)
        .map_err(|e| match e {
            daemon::AskError::NoAnswer { .. } => Failure::Unreachable(anyhow!(e)),
            _ => Failure::Internal(anyhow!(e)),
        })
}

pub fn flag(global: &Global, args: &FlagArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let pair = |skill: &str, assembled: &str| -> Result<(AssemblyState, ipc_types::PartId), Failure> {
        let skill = match part_list(cell, skill, "--skill")?.as_slice() {
            [k] => *k,
            _ => return Err(Failure::BadInput(anyhow!("--skill {skill:?}: name exactly one part"))),
        };
        let state = part_list(cell, assembled, "--assembled")?.into_iter().fold(AssemblyState::EMPTY, |s, k| s.with(k));
        if state.contains(skill) {
            return Err(Failure::BadInput(anyhow!("--skill {}: it is in --assembled already", cell.part(skill).name)));
        }
        Ok((state, skill))
    };
    let names = |s: AssemblyState| s.parts().map(|k| cell.part(k).name.clone()).collect::<Vec<_>>();
    // `exact_state` is None for a clear.
    let change = |skill: &str, assembled: &str, reason: &Option<String>, exact_state: Option<bool>| -> Outcome {
        let (state, k) = pair(skill, assembled)?;
        let reason = reason.clone().unwrap_or_default();
        let query = match exact_state {
            Some(exact_state) => OperatorQuery::FlagFail { state, skill: k, reason, exact_state },
            None => OperatorQuery::FlagClear { state, skill: k, reason },
        };
        let answer = ask_planner(global, &args.operator, cell, &query)?;
        let doc = json!({"skill": cell.part(k).name, "assembled": names(state), "set": exact_state.is_some(),
                         "exact_state": exact_state.unwrap_or(false), "accepted": answer.accepted,
                         "detail": answer.detail});
        emit(global, &doc, |_| {
            println!("{}: {} with {} assembled", answer.detail, cell.part(k).name, listed(names(state), "nothing"));
        })?;
        if answer.accepted { Ok(()) } else { Err(Failure::shown(Failure::Refused(anyhow!("{}", answer.detail)))) }
    };
    match &args.command {
        FlagCommand::Fail { skill, assembled, reason, exact_state } => {
            change(skill, assembled, reason, Some(*exact_state))
        }
        FlagCommand::Clear { skill, assembled, reason } => change(skill, assembled, reason, None),
        FlagCommand::List => {
            let mut flags = Vec::new();
            loop {
                let offset = u32::try_from(flags.len()).unwrap_or(u32::MAX);
                let answer = ask_planner(global, &args.operator, cell, &OperatorQuery::FlagList { offset })?;
                let got = answer.flags.len();
                flags.extend(answer.flags);
                if got == 0 || flags.len() >= answer.total as usize {
                    break;
                }
            }
            // A flag covers every state that agrees with the named one on its set's parts (the key), or the named
            // state alone.
            let key_parts = |set: AssemblyState| {
                (set != AssemblyState::EVERY_PART).then(|| names(set.masked(AssemblyState::full(cell.part_count()))))
            };
            let doc: Vec<_> = flags
                .iter()
                .map(|(s, k, set)| {
                    json!({"skill": cell.part(*k).name, "assembled": names(*s),
                           "exact_state": key_parts(*set).is_none(), "key_parts": key_parts(*set)})
                })
                .collect();
            emit(global, &json!({"flags": doc}), |_| {
                if flags.is_empty() {
                    println!("no skill is flagged");
                }
                for (s, k, set) in &flags {
                    let scope = match key_parts(*set) {
                        None => "this state only".to_string(),
                        Some(parts) => format!("every state where {} are as here", listed(parts, "nothing")),
                    };
                    println!("{} with {} assembled: {scope}", cell.part(*k).name, listed(names(*s), "nothing"));
                }
            })
        }
    }
}

pub fn reset_done(global: &Global, args: &OperatorArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let answer = ask_planner(global, args, &loaded.cell, &OperatorQuery::ResetDone)?;
    emit(global, &json!({"accepted": answer.accepted, "detail": answer.detail}), |_| println!("{}", answer.detail))
}

pub fn ack(global: &Global, args: &OperatorArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let answer = ask_bridge(global, args, &loaded.cell, BridgeQuery::ClearFault)?;
    let cleared = answer.status == TransportStatus::Ok && answer.detail == "fault cleared";
    emit(global, &json!({"cleared": cleared, "bridge_state": answer.state.name(), "detail": answer.detail}), |_| {
        println!("{} (the bridge is {})", answer.detail, answer.state.name())
    })?;
    if cleared { Ok(()) } else { Err(Failure::shown(Failure::Refused(anyhow!("{}", answer.detail)))) }
}

pub fn plan(global: &Global, args: &OperatorArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let answer = ask_planner(global, args, cell, &OperatorQuery::Plan)?;
    let total: Option<f64> = answer.plan.iter().map(|(_, t)| *t).sum();
    let steps: Vec<_> =
        answer.plan.iter().map(|(k, t)| json!({"skill": cell.part(*k).name, "expected_s": t})).collect();
    emit(global, &json!({"plan": steps, "expected_time_s": total}), |_| {
        if answer.plan.is_empty() {
            println!("no plan yet (phase 2 has not run an episode)");
        }
        for (i, (k, t)) in answer.plan.iter().enumerate() {
            let t = t.map_or("not measured yet".to_string(), |t| format!("{t:.2} s"));
            println!("{:>2}. {:<20} {t}", i + 1, cell.part(*k).name);
        }
        if let Some(t) = total {
            println!("    expected {t:.2} s in all");
        }
    })
}

#[derive(Debug, Serialize)]
struct StatusDoc {
    prefix: String,
    processes: Vec<serde_json::Value>,
    planner: Option<serde_json::Value>,
    bridge: Option<serde_json::Value>,
}

pub fn status(global: &Global, args: &OperatorArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let internal = |e: &dyn std::fmt::Debug| Failure::Internal(anyhow!("{e:?}"));
    let nodes = open::nodes(&global.ipc_prefix, args.ipc_root.as_deref()).map_err(|e| internal(&e))?;
    let node =
        open::node(&global.ipc_prefix, args.ipc_root.as_deref(), &format!("twinplan-operator-{}", std::process::id()))
            .map_err(|e| internal(&e))?;
    let names = ServiceNames::new(&cell.name);
    let wait = Duration::from_millis(500);
    let planner = open::planner_status(&node, &names, wait)
        .map_err(|e| internal(&e))?
        .filter(|s| s.cell_fingerprint == CellFingerprint::of(cell));
    let bridge = open::bridge_status_now(&node, &names, wait)
        .map_err(|e| internal(&e))?
        .and_then(|s| s.decode().ok())
        .filter(|r| r.cell_fingerprint == CellFingerprint::of(cell));
    let me = format!("twinplan-operator-{}", std::process::id());
    let processes: Vec<_> = nodes
        .iter()
        .filter(|n| n.name != me)
        .map(|n| json!({"name": n.name, "pid": n.pid, "alive": n.alive}))
        .collect();
    let phase = |code: u8| PlannerPhase::from_code(code).map_or("unknown", PlannerPhase::name);
    let planner_doc = planner.map(|s| {
        let plan: Vec<String> = s.plan.iter().take(usize::from(s.plan_len)).filter_map(|&k| cell.parts.get(usize::from(k))).map(|p| p.name.clone()).collect();
        json!({"phase": phase(s.phase), "twin_episodes": s.twin_episodes, "physical_episodes": s.physical_episodes,
               "evaluations": s.evaluations, "simulators_alive": s.simulators_alive,
               "simulation_errors": s.simulation_errors, "plan": plan,
               "plan_expected_time_s": (s.plan_len > 0 && s.plan_expected_time_s > 0.0).then_some(s.plan_expected_time_s)})
    });
    let bridge_doc = bridge.map(|r| {
        json!({"state": r.state.name(), "fault": r.fault.map(|f| f.name()), "pending": r.pending,
               "executed": r.executed, "pid": r.pid})
    });
    let doc = StatusDoc { prefix: global.ipc_prefix.clone(), processes, planner: planner_doc, bridge: bridge_doc };
    if doc.processes.is_empty() && doc.planner.is_none() && doc.bridge.is_none() {
        return Err(Failure::Unreachable(anyhow!(
            "nothing runs under prefix {:?}: no process, no status (are you the set's user?)",
            global.ipc_prefix
        )));
    }
    emit(global, &doc, |d| {
        println!("prefix {:?}", d.prefix);
        for p in &d.processes {
            println!(
                "  {:<28} pid {:<8} {}",
                p["name"].as_str().unwrap_or("?"),
                p["pid"],
                if p["alive"] == true { "alive" } else { "dead" }
            );
        }
        match &d.planner {
            Some(p) => {
                // The JSON document's values, written for people: no brackets, quotes or nulls.
                let steps = p["plan"].as_array().into_iter().flatten().filter_map(|s| s.as_str());
                let plan = steps.collect::<Vec<_>>().join(" > ");
                let plan = match p["plan_expected_time_s"].as_f64() {
                    Some(t) if !plan.is_empty() => format!("{plan} ({t:.2} s)"),
                    _ if !plan.is_empty() => plan,
                    _ => "none yet".into(),
                };
                println!(
                    "planner: {}, {} twin and {} physical episodes, {} evaluations, {} simulators; plan {plan}",
                    p["phase"].as_str().unwrap_or("?"),
                    p["twin_episodes"],
                    p["physical_episodes"],
                    p["evaluations"],
                    p["simulators_alive"],
                )
            }
            None => println!("planner: no status"),
        }
        if let Some(n) = d.planner.as_ref().and_then(|p| p["simulation_errors"].as_u64()).filter(|n| *n > 0) {
            println!(
                "simulation errors: {n} pairs could not be simulated and count as infeasible (`twinplan report` shows
                 each with its cause)"
            );
        }
        match &d.bridge {
            Some(b) => println!(
                "bridge: {} (fault {}), {} results pending, {} executed",
                b["state"].as_str().unwrap_or("?"),
                b["fault"].as_str().unwrap_or("none"),
                b["pending"],
                b["executed"]
            ),
            None => println!("bridge: no status"),
        }
    })
}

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
        let address = super::exec_skill::parse_address(address)?;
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
