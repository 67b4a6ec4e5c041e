//! The robot's history on the page: every flag an operator raised or cleared, every skill that did not complete
//! on the robot, and every word an operator gave on the supply, each by skill (or part) and state, with the
//! physical episode and what it did to the plan; the same as the summary's `flag_changes`, `robot_failures` and
//! `supply_changes`.

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, PartId};
use serde::Serialize;
use twin_sim::Twin;

use crate::data::{self, RunData};
use crate::flagged;
use crate::state_names;
use crate::svg::{esc, seconds};

/// The section's page part and its summary keys.
pub(crate) struct History {
    pub html: String,
    pub flags: Vec<FlagChangeKeys>,
    pub failures: Vec<RobotFailureKeys>,
    pub supply: Vec<SupplyChangeKeys>,
}

/// A flag raised or cleared by an operator.
#[derive(Debug, Clone, Serialize)]
pub struct FlagChangeKeys {
    pub skill: String,
    pub assembled: Vec<String>,
    pub reason: String,
    /// `raised` or `cleared`.
    pub change: &'static str,
    pub episode: u64,
    /// For the named state alone (else every state with its key).
    pub exact_state: bool,
    /// What the plan did after the episode it came in, in words.
    pub plan_change: String,
    /// For a raised flag: how close the twin came to the failure the robot met.
    pub twin: Option<flagged::TwinOnFlag>,
}

/// A skill sent to the robot that did not complete.
#[derive(Debug, Clone, Serialize)]
pub struct RobotFailureKeys {
    pub skill: String,
    pub assembled: Vec<String>,
    /// The execution outcome (docs/codes.md): `protective_stop`, `timeout`...
    pub kind: &'static str,
    pub episode: u64,
    pub detail: String,
    /// What the plan did after the episode it came in, in words.
    pub plan_change: String,
}

/// An operator's word on the supply, as the episode took it.
#[derive(Debug, Clone, Serialize)]
pub struct SupplyChangeKeys {
    pub episode: u64,
    pub part: String,
    /// When the part is (or was) in its kit, seconds after the assembly's start.
    pub arrival_s: f64,
    /// The operator said it arrived (else: late, expected at `arrival_s`).
    pub arrived: bool,
    /// Skills the episode had sent when it took the change.
    pub after_steps: u32,
    /// What was assembled then.
    pub assembled: Vec<String>,
    /// What the episode did next, in words: the skill it sent against the one it had planned.
    pub plan_change: String,
}

/// A state's parts by name.
pub(crate) fn assembled(cell: &Cell, state: AssemblyState) -> Vec<String> {
    state.parts().filter(|k| k.index() < cell.parts.len()).map(|k| cell.part(k).name.clone()).collect()
}

/// What a change on the robot's side did to the plan: the plan after the episode before it against the plan after
/// its own episode.
fn plan_change(cell: &Cell, data: &RunData, episode: u64) -> String {
    let plan = |e: u64| {
        usize::try_from(e).ok().and_then(|e| e.checked_sub(1)).and_then(|i| data.phase2.get(i)).map(|l| l.plan.clone())
    };
    let (before, after) = (plan(episode.saturating_sub(1)), plan(episode));
    let name = |k: u8| cell.parts.get(usize::from(k)).map_or("?", |p| p.name.as_str());
    match (before, after) {
        (_, None) => "the run ended before the episode did".to_string(),
        (None, Some(_)) => "the first plan".to_string(),
        (Some(b), Some(a)) if a == b => "the plan stayed the same".to_string(),
        (Some(b), Some(a)) => match a.iter().zip(&b).position(|(x, y)| x != y) {
            Some(i) => format!("the plan changed from step {}: {} instead of {}", i + 1, name(a[i]), name(b[i])),
            None => format!("the plan changed: {} steps instead of {}", a.len(), b.len()),
        },
    }
}

/// The robot's history: every flag raised or cleared, every skill that did not complete, by skill and state, and
/// every word an operator gave on the supply, in the episode it came in.
pub(crate) fn history(twin: &Twin<'_>, data: &RunData) -> History {
    let cell = twin.cell();
    let mut flags = Vec::new();
    let mut failures = Vec::new();
    // (episode, row): the robot's events in journal order, the supply's in their episodes' order; merged by episode.
    let mut rows: Vec<(u64, String)> = Vec::new();
    for event in &data.robot_events {
        let (what, skill, state, words, scope) = match event {
            data::RobotEvent::Flag { state, skill, set, exact_state, reason, episode } => {
                let change = if *set { "raised" } else { "cleared" };
                let on_twin = set.then(|| flagged::twin_on_flag(twin, *state, *skill));
                flags.push(FlagChangeKeys {
                    skill: cell.part(*skill).name.clone(),
                    assembled: assembled(cell, *state),
                    reason: reason.clone(),
                    change,
                    episode: *episode,
                    exact_state: *exact_state,
                    plan_change: plan_change(cell, data, *episode),
                    twin: on_twin.clone(),
                });
                let scope = if *exact_state { "this state alone" } else { "every state with its key" };
                let reason = if reason.is_empty() { "(none given)".to_string() } else { reason.clone() };
                let words = on_twin.map_or(reason.clone(), |t| format!("{reason}; {}", t.words));
                (format!("flag {change}"), *skill, *state, words, scope)
            }
            data::RobotEvent::Failure { state, skill, outcome, detail, episode } => {
                failures.push(RobotFailureKeys {
                    skill: cell.part(*skill).name.clone(),
                    assembled: assembled(cell, *state),
                    kind: outcome.name(),
                    episode: *episode,
                    detail: detail.clone(),
                    plan_change: plan_change(cell, data, *episode),
                });
                (outcome.name().replace('_', " "), *skill, *state, detail.clone(), "the learning flags this state")
            }
        };
        rows.push((
            event.episode(),
            row_html(
                &what,
                &cell.part(skill).name,
                event.episode(),
                &state_names(cell, state),
                &format!("{}; {scope}", if words.is_empty() { "(none given)" } else { &words }),
                &plan_change(cell, data, event.episode()),
            ),
        ));
    }
    let supply = supply_changes(cell, data);
    for change in &supply {
        let what = if change.arrived { "part arrived" } else { "part late" };
        let words = format!(
            "in its kit {} into the assembly, said after {} skills",
            seconds(change.arrival_s),
            change.after_steps
        );
        rows.push((
            change.episode,
            row_html(
                what,
                &change.part,
                change.episode,
                &assembled_words(&change.assembled),
                &words,
                &change.plan_change,
            ),
        ));
    }
    rows.sort_by_key(|(episode, _)| *episode);
    let rows: String = rows.into_iter().map(|(_, row)| row).collect();
    let mut html = String::from("<h2 id=\"robot\">What happened on the robot</h2>");
    if data.robot_events.is_empty() && supply.is_empty() {
        let _ = write!(
            html,
            "<p class=\"ok\">In {} physical episodes no flag was raised or cleared, no part was said late and every \
             skill sent to the robot completed.</p>",
            data.phase2.len()
        );
        return History { html, flags, failures, supply };
    }
    // By skill first: what an operator looks for.
    let mut by_skill: BTreeMap<&str, BTreeMap<String, usize>> = BTreeMap::new();
    for f in &flags {
        *by_skill.entry(&f.skill).or_default().entry(format!("flag {}", f.change)).or_insert(0) += 1;
    }
    for f in &failures {
        *by_skill.entry(&f.skill).or_default().entry(f.kind.replace('_', " ")).or_insert(0) += 1;
    }
    for c in &supply {
        let said = if c.arrived { "said arrived" } else { "said late" };
        *by_skill.entry(&c.part).or_default().entry(said.to_string()).or_insert(0) += 1;
    }
    html.push_str("<p>By skill: ");
    let listed: Vec<String> = by_skill
        .iter()
        .map(|(skill, kinds)| {
            let kinds: Vec<String> = kinds.iter().map(|(k, n)| format!("{n} {k}")).collect();
            format!("<b>{}</b> ({})", esc(skill), esc(&kinds.join(", ")))
        })
        .collect();
    let _ = write!(
        html,
        "{}.</p><table class=\"history\"><tr><th>episode</th><th>what</th><th>skill</th><th>with assembled</th>\
         <th>reason</th><th>what it changed</th></tr>{rows}</table>",
        listed.join("; ")
    );
    History { html, flags, failures, supply }
}

/// Parts by name as the table writes a state: "nothing" for the empty one.
fn assembled_words(parts: &[String]) -> String {
    if parts.is_empty() { "nothing".to_string() } else { parts.join(", ") }
}

/// One row of the history table.
fn row_html(what: &str, skill: &str, episode: u64, assembled: &str, reason: &str, changed: &str) -> String {
    format!(
        "<tr data-event=\"{}\" data-skill=\"{}\"><td>{episode}</td><td class=\"bad\">{}</td><td>{}</td><td>{}</td>\
         <td>{}</td><td>{}</td></tr>",
        esc(what),
        esc(skill),
        esc(what),
        esc(skill),
        esc(assembled),
        esc(reason),
        esc(changed)
    )
}

/// The operators' supply changes as the episodes took them (`phase2.jsonl`, as `run`'s summary lists them), each
/// with what the episode did next.
fn supply_changes(cell: &Cell, data: &RunData) -> Vec<SupplyChangeKeys> {
    let name = |k: PartId| cell.parts.get(k.index()).map_or_else(|| "?".to_string(), |p| p.name.clone());
    let mut out = Vec::new();
    for (i, line) in data.phase2.iter().enumerate() {
        // What the episode was following when it began: the greedy plan after the episode before.
        let before: Option<Vec<PartId>> =
            i.checked_sub(1).and_then(|j| data.phase2.get(j)).map(|l| l.plan.iter().map(|&k| PartId(k)).collect());
        for c in &line.physical.supply_changes {
            let done = usize::try_from(c.after_steps).unwrap_or(usize::MAX);
            let steps = &line.physical.steps;
            let state = steps
                .get(..done.min(steps.len()))
                .unwrap_or_default()
                .iter()
                .fold(AssemblyState::EMPTY, |s, step| s.with(step.skill));
            let next = steps.get(done).map(|s| s.skill);
            let planned = before.as_ref().and_then(|p| p.get(done).copied());
            let plan_change = match (next, planned) {
                (None, _) => "nothing: the episode sent no skill after it".to_string(),
                (Some(n), Some(p)) if n != p => format!("re-planned: {} next instead of {}", name(n), name(p)),
                (Some(n), _) => format!("the order went on: {} next", name(n)),
            };
            out.push(SupplyChangeKeys {
                episode: line.episode,
                part: name(c.part),
                arrival_s: c.arrival_s,
                arrived: c.arrived,
                after_steps: c.after_steps,
                assembled: assembled(cell, state),
                plan_change,
            });
        }
    }
    out
}
