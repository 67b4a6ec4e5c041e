//! `twinplan status`: what the process set is doing, read from the planner's and the bridge's status and the
//! running nodes, in words or as one JSON document.

use std::io::{IsTerminal, Write};
use std::time::Duration;

use anyhow::anyhow;
use ipc_services::open;
use ipc_types::{AssemblyState, Cell};
use ipc_wire::{CellFingerprint, PlannerPhase, ServiceNames, Waiting};
use planner_daemon::PLAN_SEPARATOR;
use serde::Serialize;
use serde_json::json;

use super::super::load_cell;
use crate::Outcome;
use crate::cli::{Global, OperatorArgs, StatusArgs};
use crate::exit::Failure;
use crate::output::{emit, listed};

#[derive(Debug, Serialize)]
struct StatusDoc {
    prefix: String,
    processes: Vec<Process>,
    planner: Option<serde_json::Value>,
    robot: Option<serde_json::Value>,
    last_plan_change: Option<serde_json::Value>,
    waiting_on_operator: Option<serde_json::Value>,
    /// The parts not in their kits at the start of the assembly in progress, or whose arrival an operator changed
    /// for it.
    supply: Vec<serde_json::Value>,
    bridge: Option<serde_json::Value>,
}

/// One role of the set, as `status` lists it: a process may hold several nodes (the planner holds three).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub(super) struct Process {
    pub(super) role: String,
    pub(super) pid: i32,
    pub(super) alive: bool,
}

/// The role a node belongs to, from its name; None for an operator command's node.
fn role_of(node: &str) -> Option<String> {
    if node.starts_with("twinplan-operator-") {
        return None;
    }
    Some(match node {
        n if n.starts_with("twinplan-planner") => "planner".into(),
        n if n.starts_with("twinplan-bridge") => "bridge".into(),
        n if n == crate::commands::controller_sim::NODE_NAME => "controller simulator".into(),
        n => match n.strip_prefix("twinplan-sim-") {
            Some(instance) => format!("simulator {instance}"),
            None => n.to_string(),
        },
    })
}

/// Each role once per process, alive if any of its nodes is; in the order a set is started.
pub(super) fn processes(nodes: &[open::NodeEntry]) -> Vec<Process> {
    let mut found: Vec<Process> = Vec::new();
    for node in nodes {
        let Some(role) = role_of(&node.name) else { continue };
        match found.iter_mut().find(|p| p.role == role && p.pid == node.pid) {
            Some(p) => p.alive |= node.alive,
            None => found.push(Process { role, pid: node.pid, alive: node.alive }),
        }
    }
    let rank = |role: &str| match role {
        "controller simulator" => 0,
        "bridge" => 1,
        r if r.starts_with("simulator ") => 2,
        "planner" => 3,
        _ => 4,
    };
    found.sort_by(|a, b| {
        (rank(&a.role), a.role.len(), &a.role, a.pid).cmp(&(rank(&b.role), b.role.len(), &b.role, b.pid))
    });
    found
}

/// `unix_ms` as UTC, `2026-12-24T06:40:12Z`.
pub(super) fn utc_text(unix_ms: u64) -> String {
    let seconds = unix_ms / 1000;
    let (days, in_day) = (seconds / 86_400, seconds % 86_400);
    // Howard Hinnant's days-to-civil, for days since 1970-01-01.
    let z = days as i64 + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let day = doy - (153 * mp + 2) / 5 + 1;
    let month = if mp < 10 { mp + 3 } else { mp - 9 };
    let year = yoe + era * 400 + i64::from(month <= 2);
    format!("{year:04}-{month:02}-{day:02}T{:02}:{:02}:{:02}Z", in_day / 3600, in_day % 3600 / 60, in_day % 60)
}

pub fn status(global: &Global, args: &StatusArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    if !args.watch {
        let doc = status_now(global, &args.operator, cell)?;
        return emit(global, &doc, print_status);
    }
    let terminal = std::io::stdout().is_terminal();
    loop {
        // A set that is not (or no longer) running is shown as such while watching, not an end.
        let doc = status_now(global, &args.operator, cell);
        if terminal {
            // Home and clear, then the view: redrawn in place.
            print!("\x1b[H\x1b[2J");
        }
        match doc {
            Ok(doc) => match global.format {
                crate::cli::Format::Json => {
                    let line = serde_json::to_string(&doc).map_err(|e| Failure::Internal(e.into()))?;
                    println!("{line}");
                }
                crate::cli::Format::Text => print_status(&doc),
            },
            Err(Failure::Unreachable(e)) => println!("{e:#}"),
            Err(e) => return Err(e),
        }
        std::io::stdout().flush().map_err(crate::exit::output_error)?;
        std::thread::sleep(Duration::from_secs(1));
    }
}

fn status_now(global: &Global, args: &OperatorArgs, cell: &Cell) -> Result<StatusDoc, Failure> {
    let internal = |e: &dyn std::fmt::Display| Failure::of_environment(e);
    let nodes = open::nodes(&global.ipc_prefix, args.ipc_root.as_deref()).map_err(|e| internal(&e))?;
    let me = format!("twinplan-operator-{}", std::process::id());
    let node = open::node(&global.ipc_prefix, args.ipc_root.as_deref(), &me).map_err(|e| internal(&e))?;
    let names = ServiceNames::new(&cell.name);
    let processes = processes(&nodes);
    let running = |role: &str| processes.iter().any(|p| p.alive && p.role == role);
    // The planner publishes every 100 ms from a thread of its own, whatever its work waits on; a role that is not
    // running is not waited for.
    let planner = if running("planner") {
        open::planner_status(&node, &names, Duration::from_millis(1000))
            .map_err(|e| internal(&e))?
            .filter(|s| s.cell_fingerprint == CellFingerprint::of(cell))
    } else {
        None
    };
    let bridge = if running("bridge") {
        open::bridge_status_now(&node, &names, Duration::from_millis(300))
            .map_err(|e| internal(&e))?
            .and_then(|s| s.decode().ok())
            .filter(|r| r.cell_fingerprint == CellFingerprint::of(cell))
    } else {
        None
    };
    let part = |k: u8| cell.parts.get(usize::from(k)).map(|p| p.name.clone());
    let parts = |words: [u64; 2]| names_of(cell, AssemblyState::from_words(words));
    let phase = |code: u8| PlannerPhase::from_code(code).map_or("unknown", PlannerPhase::name);
    let planner_doc = planner.map(|s| {
        let plan: Vec<String> = s.plan.iter().take(usize::from(s.plan_len)).filter_map(|&k| part(k)).collect();
        json!({"phase": phase(s.phase), "twin_episodes": s.twin_episodes, "physical_episodes": s.physical_episodes,
               "evaluations": s.evaluations, "simulators_alive": s.simulators_alive,
               "simulation_errors": s.simulation_errors, "plan": plan,
               "plan_expected_time_s": (s.plan_len > 0 && s.plan_expected_time_s > 0.0).then_some(s.plan_expected_time_s)})
    });
    let robot = planner.filter(|s| s.episode > 0).map(|s| {
        json!({"episode": s.episode, "step": s.step, "running_skill": part(s.running_skill),
               "assembled": parts(s.assembled)})
    });
    let last_plan_change = planner.filter(|s| s.plan_changed_unix_ms > 0).map(|s| {
        json!({"at": utc_text(s.plan_changed_unix_ms),
               "why": ipc_wire::read_text(&s.plan_change_why, "plan_change_why").unwrap_or_default()})
    });
    let waiting = planner.and_then(|s| Waiting::from_code(s.waiting)).unwrap_or(Waiting::Nothing);
    let waiting_on_operator = match (waiting, planner) {
        (Waiting::Acknowledge, Some(s)) => {
            let what = match part(s.stopped_skill) {
                Some(skill) => format!(
                    "the controller stopped {skill} with {} assembled: inspect the cell, then acknowledge",
                    listed(parts(s.stopped_assembled), "nothing")
                ),
                None => "the controller stopped the arm: inspect the cell, then acknowledge".into(),
            };
            Some(json!({"what": what, "command": waiting.command()}))
        }
        (Waiting::ResetDone, Some(s)) => Some(json!({
            "what": format!("episode {} is done: take the product off the cell", s.episode),
            "command": waiting.command()})),
        // Before the planner has taken the result in (or without a planner), the bridge's own state: a fault holds
        // it until acknowledged, and the skill the planner has out is the one it stopped.
        _ => bridge.and_then(|b| b.fault).map(|f| {
            let what = match planner.and_then(|s| part(s.running_skill).map(|k| (k, s.assembled))) {
                Some((skill, assembled)) => format!(
                    "the controller stopped {skill} with {} assembled ({}): inspect the cell, then acknowledge",
                    listed(parts(assembled), "nothing"),
                    f.name()
                ),
                None => format!("the bridge is held by a {}: inspect the cell, then acknowledge", f.name()),
            };
            json!({"what": what, "command": Waiting::Acknowledge.command()})
        }),
    };
    let supply = planner.map_or_else(Vec::new, |s| {
        let bit = |words: [u64; 2], i: usize| AssemblyState::from_words(words).0 >> i & 1 == 1;
        (0..cell.part_count().min(s.arrivals_s.len()))
            .filter(|&i| s.arrivals_s[i] > 0.0 || bit(s.supply_changed, i))
            .map(|i| {
                json!({"part": cell.parts[i].name, "arrival_s": s.arrivals_s[i],
                       "changed": bit(s.supply_changed, i), "arrived": bit(s.supply_arrived, i)})
            })
            .collect()
    });
    let bridge_doc = bridge.map(|r| {
        json!({"state": r.state.name(), "fault": r.fault.map(|f| f.name()), "pending": r.pending,
               "executed": r.executed, "pid": r.pid})
    });
    let doc = StatusDoc {
        prefix: global.ipc_prefix.clone(),
        processes,
        planner: planner_doc,
        robot,
        last_plan_change,
        waiting_on_operator,
        supply,
        bridge: bridge_doc,
    };
    if doc.processes.is_empty() && doc.planner.is_none() && doc.bridge.is_none() {
        return Err(Failure::Unreachable(anyhow!(
            "nothing runs under prefix {:?}: no process, no status (are you the set's user?)",
            global.ipc_prefix
        )));
    }
    Ok(doc)
}

pub(super) fn names_of(cell: &Cell, state: AssemblyState) -> Vec<String> {
    state.parts().filter_map(|k| cell.parts.get(k.index())).map(|p| p.name.clone()).collect()
}

/// The status for people: the JSON document's values, with no brackets, quotes or nulls.
fn print_status(d: &StatusDoc) {
    let text = |v: &serde_json::Value| match v {
        serde_json::Value::String(s) => s.clone(),
        other => other.to_string(),
    };
    println!("prefix {:?}", d.prefix);
    for p in &d.processes {
        println!("  {:<22} pid {:<8} {}", p.role, p.pid, if p.alive { "alive" } else { "dead" });
    }
    match &d.planner {
        Some(p) => {
            let steps: Vec<&str> = p["plan"].as_array().into_iter().flatten().filter_map(|s| s.as_str()).collect();
            let plan = match p["plan_expected_time_s"].as_f64() {
                Some(t) if !steps.is_empty() => format!("{} ({t:.2} s expected)", steps.join(PLAN_SEPARATOR)),
                _ if !steps.is_empty() => format!("{} (not every step measured yet)", steps.join(PLAN_SEPARATOR)),
                _ => "none yet".into(),
            };
            println!("{}", text(&p["phase"]));
            match &d.robot {
                Some(r) => {
                    let assembled = r["assembled"].as_array().into_iter().flatten().filter_map(|s| s.as_str());
                    let assembled = listed(assembled, "nothing");
                    let doing = match r["running_skill"].as_str() {
                        Some(skill) => format!("the robot runs {skill} with {assembled} assembled"),
                        None => format!("between skills, {assembled} assembled"),
                    };
                    println!("  episode {}, step {}: {doing}", r["episode"], r["step"]);
                }
                None => println!("  the robot has not started"),
            }
            println!("  plan: {plan}");
            match &d.last_plan_change {
                Some(c) => println!("  last change of plan: {}, {}", text(&c["at"]), text(&c["why"])),
                None => println!("  last change of plan: none yet"),
            }
            println!(
                "  {} twin and {} physical episodes, {} evaluations, {} simulators alive",
                p["twin_episodes"], p["physical_episodes"], p["evaluations"], p["simulators_alive"],
            );
            if let Some(n) = p["simulation_errors"].as_u64().filter(|n| *n > 0) {
                println!(
                    "  simulation errors: {n} pairs could not be simulated and count as infeasible (`twinplan \
                     report` shows each with its cause)"
                );
            }
        }
        None => println!("planner: no status (not running under this prefix, or another cell)"),
    }
    for s in &d.supply {
        let said = match (s["changed"].as_bool(), s["arrived"].as_bool()) {
            (Some(true), Some(true)) => "an operator said it arrived",
            (Some(true), _) => "an operator said it is late",
            _ => "the cell's available_at",
        };
        let at = s["arrival_s"].as_f64().unwrap_or(0.0);
        println!("supply: {} in its kit {at:.1} s into the assembly ({said})", text(&s["part"]));
    }
    match &d.waiting_on_operator {
        Some(w) => println!("waiting on the operator: {}; give `{}`", text(&w["what"]), text(&w["command"])),
        None => println!("waiting on the operator: nothing"),
    }
    match &d.bridge {
        Some(b) => println!(
            "bridge: {}{}, {} results pending, {} skills executed",
            text(&b["state"]),
            b["fault"].as_str().map_or(String::new(), |f| format!(" (held by a {f})")),
            b["pending"],
            b["executed"]
        ),
        None if d.processes.iter().any(|p| p.alive && p.role == "bridge") => {
            println!("bridge: no status within 0.3 s (it publishes every 100 ms: is it hung?)")
        }
        None => println!("bridge: not running"),
    }
}
