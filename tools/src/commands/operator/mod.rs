//! The operator's commands against a running process set: `flag fail|clear|list`, `ack`, `reset-done`, `status`,
//! `plan` and `doctor`. They meet the set under its `--ipc-prefix` (and `TWINPLAN_IPC_ROOT`) and must run as the
//! set's user: iceoryx2's shared memory is owner-only.
//!
//! Exit statuses: 3 when nothing answers (the planner or the bridge is not running under this prefix, or runs as
//! another user), 4 when the planner or the bridge refuses (a flag that is not set, nothing to acknowledge).

use std::time::Duration;

use anyhow::anyhow;
use ipc_services::open;
use ipc_types::{AssemblyState, Cell};
use ipc_wire::{
    BridgeAnswer, BridgeQuery, CellFingerprint, OperatorAnswer, OperatorQuery, PlannerPhase, ServiceNames,
    TransportStatus,
};
use planner_daemon::PLAN_SEPARATOR;
use planner_daemon::operators;
use robot_bridge::daemon;
use serde_json::json;

mod doctor;
mod status;
mod supply;

pub use doctor::doctor;
pub use status::status;
use status::{names_of, processes, utc_text};
pub use supply::supply;

use super::{load_cell, part_list};
use crate::Outcome;
use crate::cli::{FlagArgs, FlagCommand, Global, OperatorArgs};
use crate::exit::Failure;
use crate::output::{emit, listed};

fn ask_planner(
    global: &Global,
    args: &OperatorArgs,
    cell: &Cell,
    query: &OperatorQuery,
) -> Result<OperatorAnswer, Failure> {
    role_running(global, args, "planner")?;
    let slow = || eprintln!("waiting for the planner: it takes a flag between two skills");
    let answer = operators::ask_planner(&global.ipc_prefix, args.ipc_root.as_deref(), cell, query, slow).map_err(
        |e| match e {
            operators::AskError::NoAnswer { .. } => {
                Failure::Unreachable(anyhow!("{e} (prefix {:?}, {})", global.ipc_prefix, root_text(args)))
            }
            _ => Failure::of_environment(&e),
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
    role_running(global, args, "bridge")?;
    daemon::ask_bridge(&global.ipc_prefix, args.ipc_root.as_deref(), cell, query, operators::ANSWER_TIMEOUT * 3)
        .map_err(|e| match e {
            daemon::AskError::NoAnswer { .. } => {
                Failure::Unreachable(anyhow!("{e} (prefix {:?}, {})", global.ipc_prefix, root_text(args)))
            }
            _ => Failure::of_environment(&e),
        })
}

fn root_text(args: &OperatorArgs) -> String {
    match &args.ipc_root {
        Some(root) => format!("iceoryx2 root {root}"),
        None => "iceoryx2's default root (TWINPLAN_IPC_ROOT not set)".into(),
    }
}

/// Fails at once, naming the prefix and root, when no live process of `role` holds a node there: asking would
/// only wait out the answer's time-out.
fn role_running(global: &Global, args: &OperatorArgs, role: &str) -> Result<(), Failure> {
    let nodes = open::nodes(&global.ipc_prefix, args.ipc_root.as_deref()).map_err(|e| Failure::of_environment(&e))?;
    if processes(&nodes).iter().any(|p| p.alive && p.role == role) {
        return Ok(());
    }
    Err(Failure::Unreachable(anyhow!(
        "no {role} runs under prefix {:?} ({}): start the process set, or give its --ipc-prefix \
         (TWINPLAN_IPC_PREFIX) and TWINPLAN_IPC_ROOT; and run as its user",
        global.ipc_prefix,
        root_text(args)
    )))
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
        // What the flag changes: the plan and its time before, and after the planner has planned with it.
        let before = ask_planner(global, &args.operator, cell, &OperatorQuery::Plan)?;
        let episodes_before = planner_now(global, &args.operator, cell)?;
        let answer = ask_planner(global, &args.operator, cell, &query)?;
        let changed = answer.accepted && (answer.detail == "flag stored" || answer.detail == "flag cleared");
        let covers = match exact_state {
            Some(_) if answer.accepted => flag_scope(global, &args.operator, cell, state, k)?,
            _ => None,
        };
        let after = match episodes_before {
            Some((episodes, phase)) if changed && phase == PlannerPhase::Robot => {
                eprintln!(
                    "{}; waiting for the planner's plan with it (it plans again when the episode in progress ends)",
                    answer.detail
                );
                wait_for_episode(global, &args.operator, cell, episodes)?;
                match ask_planner(global, &args.operator, cell, &OperatorQuery::Plan) {
                    Ok(plan) => Some(plan),
                    // The change is journalled either way; only the plan after it is not known.
                    Err(Failure::Unreachable(e)) => {
                        eprintln!("the planner ended before it planned with the change: {e:#}");
                        None
                    }
                    Err(e) => return Err(e),
                }
            }
            _ => None,
        };
        let plan_names =
            |a: &OperatorAnswer| a.plan.iter().map(|(k, _)| cell.part(*k).name.clone()).collect::<Vec<_>>();
        let total = |a: &OperatorAnswer| {
            (!a.plan.is_empty()).then(|| a.plan.iter().map(|(_, t)| *t).sum::<Option<f64>>()).flatten()
        };
        let (plan_before, time_before) = (plan_names(&before), total(&before));
        let (plan_after, time_after) = match &after {
            Some(a) => (Some(plan_names(a)), total(a)),
            None => (None, None),
        };
        let doc = json!({"skill": cell.part(k).name, "assembled": names(state), "set": exact_state.is_some(),
                         "exact_state": exact_state.unwrap_or(false), "accepted": answer.accepted,
                         "detail": answer.detail, "covers": covers, "plan_before": plan_before,
                         "time_before_s": time_before, "plan_after": plan_after, "time_after_s": time_after});
        emit(global, &doc, |_| {
            println!("{}: {} with {} assembled", answer.detail, cell.part(k).name, listed(names(state), "nothing"));
            if let Some(covers) = &covers {
                println!("  covers {covers}");
            }
            let plan_text = |plan: &[String], t: Option<f64>| {
                let plan = if plan.is_empty() { "none".to_string() } else { plan.join(PLAN_SEPARATOR) };
                match t {
                    Some(t) => format!("{plan} ({t:.2} s expected)"),
                    None => format!("{plan} (not every step measured yet)"),
                }
            };
            println!("  plan before: {}", plan_text(&plan_before, time_before));
            match &plan_after {
                Some(plan) => println!("  plan after:  {}", plan_text(plan, time_after)),
                None if changed => println!("  plan after:  not known yet (the planner plans with it in phase 2)"),
                None => {}
            }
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
                flags.extend(answer.flags.into_iter().zip(answer.notes));
                if got == 0 || flags.len() >= answer.total as usize {
                    break;
                }
            }
            // A flag covers every state that agrees with the named one on its set's parts (the key), or the named
            // state alone.
            let full = AssemblyState::full(cell.part_count());
            // A set of every part covers the named state alone, as an exact flag does.
            let key_parts = |set: AssemblyState| (set.masked(full) != full).then(|| names(set.masked(full)));
            let doc: Vec<_> = flags
                .iter()
                .map(|((s, k, set), note)| {
                    json!({"skill": cell.part(*k).name, "assembled": names(*s),
                           "exact_state": key_parts(*set).is_none(), "key_parts": key_parts(*set),
                           "covers": covers_in_words(cell, *s, *set), "reason": note.reason,
                           "set_at": note.set_unix_ms.map(utc_text),
                           "after_physical_episodes": note.after_physical_episodes})
                })
                .collect();
            emit(global, &json!({"flags": doc}), |_| {
                if flags.is_empty() {
                    println!("no skill is flagged");
                }
                for ((s, k, set), note) in &flags {
                    let reason = if note.reason.is_empty() { "no reason given".into() } else { note.reason.clone() };
                    let at = note.set_unix_ms.map_or("at a time not journalled".into(), utc_text);
                    println!(
                        "{} flagged ({reason}; {at}, after {} physical episodes): covers {}",
                        cell.part(*k).name,
                        note.after_physical_episodes,
                        covers_in_words(cell, *s, *set)
                    );
                }
            })
        }
    }
}

/// The planner's physical episodes so far and its phase, from its status; None when it publishes none.
fn planner_now(global: &Global, args: &OperatorArgs, cell: &Cell) -> Result<Option<(u64, PlannerPhase)>, Failure> {
    let internal = |e: &dyn std::fmt::Display| Failure::of_environment(e);
    let me = format!("twinplan-operator-{}", std::process::id());
    let node = open::node(&global.ipc_prefix, args.ipc_root.as_deref(), &me).map_err(|e| internal(&e))?;
    let names = ServiceNames::new(&cell.name);
    let status = open::planner_status(&node, &names, Duration::from_millis(1000)).map_err(|e| internal(&e))?;
    Ok(status
        .filter(|s| s.cell_fingerprint == CellFingerprint::of(cell))
        .and_then(|s| PlannerPhase::from_code(s.phase).map(|p| (s.physical_episodes, p))))
}

/// Waits until the planner has ended a physical episode after `episodes` (or stopped planning).
fn wait_for_episode(global: &Global, args: &OperatorArgs, cell: &Cell, episodes: u64) -> Result<(), Failure> {
    let started = std::time::Instant::now();
    while started.elapsed() < operators::FLAG_TIMEOUT {
        match planner_now(global, args, cell)? {
            Some((now, PlannerPhase::Robot)) if now <= episodes => {}
            _ => return Ok(()),
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    Err(Failure::Unreachable(anyhow!(
        "the flag is stored, but the planner ended no episode within {} s",
        operators::FLAG_TIMEOUT.as_secs()
    )))
}

/// The states a flag of `skill` set in `state` covers, in words, from the planner's list.
fn flag_scope(
    global: &Global,
    args: &OperatorArgs,
    cell: &Cell,
    state: AssemblyState,
    skill: ipc_types::PartId,
) -> Result<Option<String>, Failure> {
    let answer = ask_planner(global, args, cell, &OperatorQuery::FlagList { offset: 0 })?;
    let set = answer
        .flags
        .iter()
        .find(|(s, k, set)| *k == skill && s.masked(*set) == state.masked(*set))
        .map(|(_, _, set)| *set);
    Ok(set.map(|set| covers_in_words(cell, state, set)))
}

/// Which states a flag in `state` over `set` covers, for people.
fn covers_in_words(cell: &Cell, state: AssemblyState, set: AssemblyState) -> String {
    let full = AssemblyState::full(cell.part_count());
    let key = set.masked(full);
    let parts = |s: AssemblyState| listed(names_of(cell, s), "nothing");
    if key == full {
        return format!("this state alone: {} assembled", parts(state));
    }
    let present = state.masked(key);
    let absent = AssemblyState(key.0 & !state.0);
    let free = full.0.count_ones() - key.0.count_ones();
    format!(
        "every state with {} assembled and {} not ({} states: the other {free} parts may be either way)",
        parts(present),
        parts(absent),
        1u128 << free
    )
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
    // The plan's time is its completion time: with parts that arrive late, the waits are in it.
    let supply = planner::Supply::of(cell);
    let measured = || answer.plan.iter().map(|&(k, t)| t.map(|t| (k, t))).collect::<Option<Vec<_>>>();
    let total: Option<f64> = (!answer.plan.is_empty()).then(measured).flatten().map(|steps| supply.completion(steps));
    let steps: Vec<_> =
        answer.plan.iter().map(|(k, t)| json!({"skill": cell.part(*k).name, "expected_s": t})).collect();
    let lower_bound_s = answer.proof.map(|p| p.lower_bound_s);
    let proven = answer.proof.is_some_and(|p| p.proven);
    let gap_pct = answer.proof.map(|p| p.gap_pct());
    let estimated_s = answer.proof.map(|p| p.estimated_s);
    let doc = json!({"plan": steps, "expected_time_s": total, "estimated_time_s": estimated_s,
        "lower_bound_s": lower_bound_s, "gap_pct": gap_pct, "proven": proven});
    emit(global, &doc, |_| {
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
        match (answer.proof, gap_pct) {
            (Some(p), _) if p.proven => println!("    proven the fastest under the planner's estimate"),
            (Some(p), Some(gap)) => println!(
                "    no complete plan is faster than {:.2} s under the planner's estimate: at most {gap:.2} % above the \
                 fastest",
                p.lower_bound_s
            ),
            _ => println!("    not proven the fastest (the planner proved no bound yet)"),
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn node(name: &str, pid: i32, alive: bool) -> open::NodeEntry {
        open::NodeEntry { name: name.into(), pid, alive }
    }

    #[test]
    fn each_role_is_listed_once_per_process_and_operators_not_at_all() {
        let nodes = [
            node("twinplan-bridge", 20, true),
            node("twinplan-bridge-status", 20, true),
            node("twinplan-controller-sim", 10, true),
            node("twinplan-operator-99", 99, true),
            node("twinplan-planner", 40, true),
            node("twinplan-planner-robot", 40, true),
            node("twinplan-planner-status", 40, true),
            node("twinplan-sim-0", 30, true),
            node("twinplan-sim-1", 31, false),
            node("twinplan-sim-10", 32, true),
        ];
        let listed: Vec<(String, i32, bool)> =
            processes(&nodes).into_iter().map(|p| (p.role, p.pid, p.alive)).collect();
        let expected = [
            ("controller simulator", 10, true),
            ("bridge", 20, true),
            ("simulator 0", 30, true),
            ("simulator 1", 31, false),
            ("simulator 10", 32, true),
            ("planner", 40, true),
        ];
        assert_eq!(listed, expected.map(|(r, p, a)| (r.to_string(), p, a)));
        // A restarted planner beside its dead predecessor: two processes, each listed.
        let restarted = [node("twinplan-planner", 40, false), node("twinplan-planner-status", 41, true)];
        assert_eq!(processes(&restarted).len(), 2);
    }

    #[test]
    fn times_are_written_in_utc() {
        assert_eq!(utc_text(0), "1970-01-01T00:00:00Z");
        assert_eq!(utc_text(951_782_400_000), "2000-02-29T00:00:00Z");
        assert_eq!(utc_text(1_798_094_412_345), "2026-12-24T06:40:12Z");
    }

    #[test]
    fn what_a_flag_covers_reads_as_words() {
        let cell = ipc_types::cell::builtin::cranfield().unwrap().cell;
        let id = |name: &str| cell.parts.iter().position(|p| p.name == name).unwrap();
        let state = AssemblyState(1 << id("faceplate_bottom"));
        let full = AssemblyState::full(cell.part_count());
        assert_eq!(
            covers_in_words(&cell, state, AssemblyState::EVERY_PART),
            "this state alone: faceplate_bottom assembled"
        );
        assert_eq!(covers_in_words(&cell, state, full), "this state alone: faceplate_bottom assembled");
        let set = AssemblyState(1 << id("faceplate_bottom") | 1 << id("shaft"));
        let free = cell.part_count() - 2;
        assert_eq!(
            covers_in_words(&cell, state, set),
            format!(
                "every state with faceplate_bottom assembled and shaft not ({} states: the other {free} parts may be \
                 either way)",
                1u128 << free
            )
        );
    }
}
