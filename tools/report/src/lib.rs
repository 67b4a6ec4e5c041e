//! `twinplan report`: what a run learned, as one self-contained HTML page (inline SVG, no script, nothing fetched).
//!
//! The page has, in order: the demonstrated order against the learned plan (and the first episode's plan) as
//! timelines with each skill's expected time, and the picture of why the demonstrated order fails; the learning
//! curves; the robot's history (flags, protective stops and other failures, the operators' words on the supply,
//! by skill and state; `history.rs`); the feasibility
//! map of the twin's keys with `feasibility`'s figures; and a picture of every infeasible pair the journal holds,
//! each with its colliding pair, depth and segment. Every
//! figure is a `<figure data-figure="KIND">` holding one `<svg>`, so that a test (or a person with a browser's
//! inspector) can find them; failure pictures mark their pieces with `data-piece`, `data-pair` and `data-ghost`.
//!
//! `data.rs` reads the folder, `geometry.rs` places and projects the scene of a failure, and one module draws each
//! kind of figure: `timeline.rs`, `curves.rs` (plotters), `map.rs`, `scene.rs`.

pub mod curves;
pub mod data;
pub mod flagged;
pub mod geometry;
pub mod history;
pub mod map;
pub mod scene;
mod sections;
pub mod svg;
pub mod timeline;

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::{AssemblyState, Cell, Evidence, Outcome, PartId};
use ipc_wire::EvalQuery;
use planner_daemon::Phase2Line;
use serde::Serialize;
use twin_sim::key_map::{Limits, STATES_KEPT_FOR_TRANSITS};
use twin_sim::{KeyMap, Twin};

use data::RunData;
use history::{FlagChangeKeys, RobotFailureKeys, SupplyChangeKeys};
use sections::{Body, Header, Plans, failures_section, header, learning_section, map_section, plan_section};
use svg::esc;
use timeline::{Bar, Row};

/// Why a report could not be made: what a data folder holds that a report cannot read (each error names the file
/// and why), or a figure that could not be drawn.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// The folder, its journal or the cell given for it, in words that name the file.
    #[error("{0}")]
    Data(String),
    #[error("cannot read {path}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    #[error("{path} line {line}")]
    Line {
        path: String,
        line: usize,
        #[source]
        source: serde_json::Error,
    },
    #[error("{title}: {why}")]
    Figure { title: String, why: String },
}

/// Where and why the demonstrated order fails.
#[derive(Debug, Clone)]
pub struct DemonstratedFailure {
    pub index: usize,
    pub query: EvalQuery,
    pub outcome: Outcome,
    pub evidence: Evidence,
    /// Read from the journal (else evaluated here, by the twin in-process).
    pub journalled: bool,
}

/// What the page shows, for the command's JSON document and for tests.
#[derive(Debug, Clone, Serialize)]
pub struct Summary {
    pub cell: String,
    pub figures: usize,
    pub failure_figures: usize,
    pub infeasible_pairs: usize,
    pub transit_failures: usize,
    /// The map's figures as `feasibility` counts them (null: a limit left only a bound).
    pub states: Option<u128>,
    pub feasible_pairs: Option<u128>,
    pub dead_ends: Option<u128>,
    /// How the map is drawn: `states` one by one, or `precedence` (the rules, for a cell of many parts).
    pub map_picture: &'static str,
    /// How many steps of the learned plan the map follows (its length: it reaches the complete assembly).
    pub plan_steps_in_map: Option<usize>,
    /// How many steps of the demonstrated order the map draws before it fails.
    pub demonstrated_steps_in_map: usize,
    /// What the map's limits stopped, one sentence each (its figures are then bounds, and null here).
    pub map_limits: Vec<String>,
    pub physical_episodes: usize,
    pub plan: Vec<String>,
    /// From the planner's measured means, when every step has one: `run`'s and `plan`'s figure.
    pub plan_expected_time_s: Option<f64>,
    /// What the planner proved of the learned plan after the last episode, under its own estimate (`plan`'s
    /// figures): no complete plan is faster than `plan_lower_bound_s`; the plan is at most `plan_gap_pct` above
    /// the fastest; `plan_proven` when it is the fastest.
    pub plan_lower_bound_s: Option<f64>,
    pub plan_gap_pct: Option<f64>,
    pub plan_proven: bool,
    pub first_plan: Vec<String>,
    pub first_plan_expected_time_s: Option<f64>,
    /// The demonstrated order's time up to the step where it fails, measured where it can be, else estimated.
    pub demonstrated_expected_time_s: Option<f64>,
    pub demonstrated_estimated_steps: usize,
    pub flag_changes: Vec<FlagChangeKeys>,
    pub robot_failures: Vec<RobotFailureKeys>,
    pub supply_changes: Vec<SupplyChangeKeys>,
    pub demonstrated_feasible: bool,
    pub demonstrated_first_failure: Option<usize>,
    pub demonstrated_why: Option<String>,
    /// Every pair the journal holds as `error` (the simulation could not run it), in words, with its cause.
    pub simulation_errors: Vec<String>,
}

#[derive(Debug)]
pub struct Page {
    pub html: String,
    pub summary: Summary,
}

/// The demonstrated order step by step: the journal's answers where it has them, the twin's otherwise.
pub fn demonstrated(cell: &Cell, data: &RunData, twin: &Twin<'_>) -> Option<DemonstratedFailure> {
    let mut state = AssemblyState::EMPTY;
    let mut last = None;
    for (index, &k) in cell.demonstrated_order.iter().enumerate() {
        let transit = EvalQuery::Transit { state, previous: last, skill: k };
        let skill = EvalQuery::Skill { state, skill: k };
        for query in [transit, skill] {
            let (outcome, evidence, journalled) = match query {
                EvalQuery::Transit { .. } => match data.transit(state, last, k) {
                    Some(a) => (a.outcome, a.evidence.clone(), true),
                    None => {
                        let e = twin.evaluate_transit(state, last, k);
                        (e.outcome, e.evidence, false)
                    }
                },
                EvalQuery::Skill { .. } => match data.skill(state, k) {
                    Some(a) => (a.outcome, a.evidence.clone(), true),
                    None => {
                        let e = twin.evaluate_skill(state, k);
                        (e.outcome, e.evidence, false)
                    }
                },
            };
            if !outcome.is_success() {
                return Some(DemonstratedFailure { index, query, outcome, evidence, journalled });
            }
        }
        state = state.with(k);
        last = Some(k);
    }
    None
}

pub(crate) fn state_names(cell: &Cell, state: AssemblyState) -> String {
    let n: Vec<&str> =
        state.parts().filter(|k| k.index() < cell.parts.len()).map(|k| cell.part(k).name.as_str()).collect();
    if n.is_empty() { "nothing".into() } else { n.join(", ") }
}

/// What was asked, in words: "pendulum with faceplate_bottom, shaft assembled".
fn query_words(cell: &Cell, query: &EvalQuery) -> String {
    match *query {
        EvalQuery::Skill { state, skill } => {
            format!("{} with {} assembled", cell.part(skill).name, state_names(cell, state))
        }
        EvalQuery::Transit { state, previous, skill } => format!(
            "the transit from {} to {} with {} assembled",
            previous.map_or("home".to_string(), |p| format!("the end of {}", cell.part(p).name)),
            cell.part(skill).name,
            state_names(cell, state)
        ),
    }
}

/// Every pair the journal holds as `error`: the simulation could not run it (a panic inside the twin, a simulator
/// that died twice on it), so it counts as infeasible; each in words with its cause.
pub fn simulation_errors(cell: &Cell, data: &RunData) -> Vec<String> {
    data.answers
        .iter()
        .filter(|a| a.outcome == Outcome::Error)
        .map(|a| format!("{}: {}", query_words(cell, &a.query), a.evidence.message))
        .collect()
}

/// Whether the colliding pair's outlines overlap seen from above (None: the evidence names no pair, or a piece of
/// it is not drawn): a finger that comes down inside a peg does.
pub fn pair_overlaps_from_above(cell: &Cell, query: &EvalQuery, evidence: &Evidence) -> Option<bool> {
    let [a, b] = evidence.pair.as_ref()?;
    let top = geometry::top_outlines(cell, query, evidence);
    let of = |owner: &str| top.iter().filter(|o| o.owner == owner && !o.ghost).map(|o| &o.polygon).collect::<Vec<_>>();
    let (pa, pb) = (of(a), of(b));
    if pa.is_empty() || pb.is_empty() {
        return None;
    }
    Some(pa.iter().any(|x| pb.iter().any(|y| geometry::overlaps(x, y))))
}

/// A skill's failures by cause (the outcome and the pair that touched, or the evidence's kind), causes in name
/// order, each group's answers in the journal's order.
fn by_cause<'a>(list: &[&'a data::Answer]) -> BTreeMap<String, Vec<&'a data::Answer>> {
    let mut causes: BTreeMap<String, Vec<&data::Answer>> = BTreeMap::new();
    for a in list {
        let cause = match &a.evidence.pair {
            Some([x, y]) => format!("{} ({x} \u{d7} {y})", a.outcome),
            None => format!("{} ({})", a.outcome, kind_name(a.evidence.kind)),
        };
        causes.entry(cause).or_default().push(a);
    }
    causes
}

/// An evidence kind as docs/codes.md spells it.
fn kind_name(kind: ipc_types::EvidenceKind) -> String {
    serde_json::to_value(kind).ok().and_then(|v| v.as_str().map(str::to_string)).unwrap_or_else(|| format!("{kind:?}"))
}

/// One order as a timeline row: each step's expected time, and where it fails. A step's time is the planner's
/// mean measured on the robot in that step (state and previous skill) where it has one, else the twin's nominal
/// estimate: the one definition of a time on the page, the one `run` and `plan` give. A step whose part reaches its
/// kit after the robot is free waits for it (the cell's `available_at`), as the planner's objective counts it.
fn row(
    cell: &Cell,
    label: &str,
    order: &[PartId],
    timings: &planner::TimingCache,
    fails_at: Option<usize>,
    why: Option<String>,
) -> Row {
    let supply = planner::supply::Supply::of(cell);
    let mut at = planner::EtState::START;
    let mut free = 0.0;
    let mut bars = Vec::new();
    for (i, &k) in order.iter().enumerate() {
        let reached = fails_at.is_none_or(|f| i < f);
        let measured = data::mean(timings, (at.state, at.last, k)).filter(|_| reached);
        let estimate =
            ipc_types::trajectory::transit_nominal(cell, at.last, k) + ipc_types::trajectory::skill_nominal(cell, k);
        let seconds = measured.unwrap_or(estimate);
        let wait = supply.wait(free, k);
        free = supply.after(free, k, seconds);
        bars.push(Bar {
            skill: k,
            seconds,
            wait,
            nominal: estimate,
            measured: measured.is_some(),
            reached,
            fails: fails_at == Some(i),
        });
        at = at.after(k);
    }
    Row { label: label.to_string(), bars, failure: why }
}

const STYLE: &str = "body{font-family:system-ui,'DejaVu Sans',sans-serif;color:#222;margin:0 auto;max-width:1340px;\
padding:12px 24px 40px;background:#f6f6f3}h1{font-size:24px;margin:8px 0}h2{font-size:19px;margin:28px 0 6px;\
border-bottom:2px solid #ccc}h3{font-size:15px;margin:18px 0 4px}p{max-width:1000px;line-height:1.4}\
figure{margin:10px 0;padding:8px;background:#fff;border:1px solid #ddd;border-radius:6px}\
figure svg{display:block;max-width:100%;height:auto}figcaption{font-size:13px;line-height:1.35;margin-top:4px}\
.grid{display:grid;grid-template-columns:repeat(auto-fill,minmax(620px,1fr));gap:10px}\
.grid figure{margin:0}table{border-collapse:collapse;font-size:13px;background:#fff}\
th,td{text-align:left;padding:3px 10px;border-bottom:1px solid #e4e4e4;vertical-align:top}\
.bad{color:#a00000}.ok{color:#1b6e3a}.note{color:#555;font-size:13px}code{font-size:12px}";

/// Each skill's rule in words, read off the twin's keys (the map `feasibility` walks): what the map shows state
/// by state, said once per skill.
fn rules(body: &mut String, cell: &Cell, map: &KeyMap) {
    body.push_str(
        "<h3 id=\"rules\">The rules</h3><p>Each skill's rule as the twin's keys show it: the parts it needs, the \
         parts that block it, and combinations only where those do not say it all.</p><ul class=\"rules\">",
    );
    let name = |p: PartId| cell.part(p).name.clone();
    for (skill, rule) in map.rules() {
        let _ = write!(body, "<li data-skill=\"{}\">{}</li>", esc(&name(skill)), esc(&rule.words(&name(skill), &name)));
    }
    body.push_str("</ul>");
}

/// The twin's map by keys, as `twinplan feasibility` makes it, taking the journal's answers for the keys the run
/// asked (the twin is deterministic: the same map, fewer evaluations).
pub fn key_map(data: &RunData, twin: &Twin<'_>) -> KeyMap {
    let mut known: Vec<BTreeMap<AssemblyState, twin_sim::Evaluation>> = vec![BTreeMap::new(); twin.cell().part_count()];
    for a in &data.answers {
        if let EvalQuery::Skill { state, skill } = a.query {
            let set = twin.locality().skill_set(skill);
            // Only an answer that holds for the whole key stands for it; an older journal's exact states do not.
            if a.interaction_set == set
                && let Some(keys) = known.get_mut(skill.index())
            {
                keys.entry(state.masked(set)).or_insert_with(|| twin_sim::Evaluation {
                    outcome: a.outcome,
                    evidence: a.evidence.clone(),
                    sim_time_s: a.sim_time_s,
                    full_scene_fallback: false,
                    // The page draws no closest passes (`feasibility` and `eval` list them); a `tight` answer keeps
                    // its outcome and evidence, which is all the map reads.
                    clearance: None,
                });
            }
        }
    }
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let limits = Limits { states_kept_per_group: STATES_KEPT_FOR_TRANSITS, ..Limits::default() };
    let started = std::time::Instant::now();
    let unsimulated: usize =
        known.iter().map(|keys| keys.values().filter(|e| e.outcome == Outcome::Error).count()).sum();
    if unsimulated > 0 {
        tracing::warn!(
            keys = unsimulated,
            "keys the run could not simulate count as infeasible in the map, as they did for the planner"
        );
    }
    let map = twin_sim::explore_by_keys_from(twin, known, jobs, &limits, &|_, _| {});
    tracing::info!(evaluations = map.evaluations(), wall_s = started.elapsed().as_secs_f64(), "the twin's map by keys");
    for why in &map.limited {
        tracing::warn!(why = %why, "the map is limited: its figures are bounds");
    }
    map
}

pub fn build(cell: &Cell, data: &RunData, twin: &Twin<'_>) -> Result<Page, ReportError> {
    let timings = data.timings(u64::MAX);
    let (plan, first_plan) = data.plans();
    let demo = demonstrated(cell, data, twin);
    let names = |order: &[PartId]| order.iter().map(|k| cell.part(*k).name.clone()).collect::<Vec<_>>();
    let supply = planner::Supply::of(cell);
    let plan_expected = plan.as_ref().and_then(|p| data::expected_time(&timings, p, &supply));
    let first_plan_expected = first_plan.as_ref().and_then(|p| data::expected_time(&timings, p, &supply));
    let why = demo.as_ref().map(|d| format!("{} ({}): {}", query_words(cell, &d.query), d.outcome, d.evidence.message));
    let map = key_map(data, twin);
    let plans = Plans { plan, first_plan, plan_expected, first_plan_expected, demo, why };

    let mut page = Body::default();
    let Header { infeasible, transit_failures, history_html, flag_changes, robot_failures, supply_changes } =
        header(&mut page, twin, data, &plans);
    let rows = plan_section(&mut page, cell, &timings, &plans);
    learning_section(&mut page, data, &supply, &history_html)?;
    let counts = map_section(&mut page, cell, &map, &plans);
    failures_section(&mut page, cell, data, &map, plans.demo.as_ref());
    let Body { html: body, figures, failure_figures } = page;
    let Plans { plan, first_plan, plan_expected, first_plan_expected, demo, why } = plans;

    let html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/><meta name=\"viewport\" \
         content=\"width=device-width, initial-scale=1\"/><title>twinplan report: {}</title><style>{STYLE}</style>\
         </head><body>{body}</body></html>\n",
        esc(&cell.name)
    );
    let summary = Summary {
        cell: cell.name.clone(),
        figures,
        failure_figures,
        infeasible_pairs: infeasible - transit_failures,
        transit_failures,
        states: counts.states,
        feasible_pairs: counts.feasible_pairs,
        dead_ends: counts.dead_ends,
        map_picture: counts.picture,
        plan_steps_in_map: counts.plan_steps,
        demonstrated_steps_in_map: counts.demonstrated_steps,
        map_limits: counts.limited.clone(),
        physical_episodes: data.phase2.len(),
        plan: plan.as_deref().map(names).unwrap_or_default(),
        plan_expected_time_s: plan_expected,
        plan_lower_bound_s: data.phase2.last().and_then(|l| l.plan_lower_bound_s),
        plan_gap_pct: data.phase2.last().and_then(Phase2Line::plan_gap_pct),
        plan_proven: data.phase2.last().is_some_and(|l| l.plan_proven),
        first_plan: first_plan.as_deref().map(names).unwrap_or_default(),
        first_plan_expected_time_s: first_plan_expected,
        demonstrated_expected_time_s: rows.first().map(Row::total),
        demonstrated_estimated_steps: rows.first().map_or(0, Row::estimated),
        flag_changes,
        robot_failures,
        supply_changes,
        demonstrated_feasible: demo.is_none(),
        demonstrated_first_failure: demo.as_ref().map(|d| d.index),
        demonstrated_why: why,
        simulation_errors: simulation_errors(cell, data),
    };
    Ok(Page { html, summary })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::history::assembled;
    use ipc_types::cell::builtin;
    use ipc_types::{EvidenceKind, PoseRecord};
    use planner_daemon::journal::Header;

    fn cranfield() -> Cell {
        builtin::cranfield().unwrap_or_else(|e| panic!("{e}")).cell
    }

    fn empty_run(cell: &Cell) -> RunData {
        RunData {
            dir: std::path::PathBuf::from("/nowhere"),
            header: Header::of(cell),
            records: 0,
            answers: Vec::new(),
            skills: BTreeMap::new(),
            transits: BTreeMap::new(),
            progress: Vec::new(),
            phase1_episodes: 0,
            phase2: Vec::new(),
            samples: Vec::new(),
            robot_events: Vec::new(),
        }
    }

    fn add(data: &mut RunData, query: EvalQuery, outcome: Outcome, evidence: Evidence) {
        let i = data.answers.len();
        match query {
            EvalQuery::Skill { state, skill } => data.skills.insert((state, skill), i),
            EvalQuery::Transit { state, previous, skill } => data.transits.insert((state, previous, skill), i),
        };
        data.answers.push(data::Answer {
            query,
            interaction_set: AssemblyState::EVERY_PART,
            outcome,
            evidence,
            sim_time_s: 0.0,
        });
        data.records += 1;
    }

    #[test]
    fn without_a_journal_answer_the_twin_says_where_the_demonstrated_order_fails() {
        let cell = cranfield();
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let d = demonstrated(&cell, &empty_run(&cell), &twin).unwrap_or_else(|| panic!("the demonstrated order fails"));
        assert_eq!(cell.part(cell.demonstrated_order[d.index]).name, "pendulum");
        assert!(!d.journalled);
        assert_eq!(pair_overlaps_from_above(&cell, &d.query, &d.evidence), Some(true));
    }

    #[test]
    fn a_page_of_phase_one_alone_draws_the_map_and_every_failure_transits_included() {
        let cell = cranfield();
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let mut data = empty_run(&cell);
        // The twin's answers in every state the demonstrated order passes through.
        let mut state = AssemblyState::EMPTY;
        for &k in cell.demonstrated_order.iter().take(7) {
            for j in cell.part_ids().filter(|j| !state.contains(*j)) {
                let e = twin.evaluate_skill(state, j);
                add(&mut data, EvalQuery::Skill { state, skill: j }, e.outcome, e.evidence);
            }
            state = state.with(k);
        }
        let shaft = cell.part_id("shaft").unwrap_or_else(|| panic!("shaft"));
        let mut hit = Evidence::new(EvidenceKind::Contact, "transit: palm hits bench");
        hit.pair = Some(["palm".into(), "bench".into()]);
        hit.depth = Some(0.002);
        hit.gripper_pose = Some(PoseRecord { position: [0.1, -0.2, 0.15], quaternion_wxyz: [0.0, 1.0, 0.0, 0.0] });
        add(
            &mut data,
            EvalQuery::Transit { state: AssemblyState::EMPTY, previous: None, skill: shaft },
            Outcome::Collision,
            hit,
        );

        let page = build(&cell, &data, &twin).unwrap_or_else(|e| panic!("{e:#}"));
        let s = &page.summary;
        assert_eq!(s.transit_failures, 1);
        assert_eq!(s.physical_episodes, 0);
        assert!(s.plan.is_empty());
        assert_eq!(s.demonstrated_first_failure, Some(6));
        let failed: Vec<&data::Answer> = data.answers.iter().filter(|a| !a.outcome.is_success()).collect();
        let demo = demonstrated(&cell, &data, &twin).filter(|d| d.journalled).map(|d| d.query);
        let (mut groups, mut drawn) = (0, 0);
        for skill in cell.part_ids() {
            let of_skill: Vec<&data::Answer> = failed.iter().copied().filter(|a| a.query.skill() == skill).collect();
            for answers in by_cause(&of_skill).values() {
                groups += 1;
                drawn += usize::from(answers.iter().any(|a| Some(a.query) != demo));
            }
        }
        // The demonstrated failure is drawn once, at the top; then one picture per skill and cause, collapsed.
        assert!(groups < failed.len(), "{groups} groups for {} failures", failed.len());
        assert_eq!(s.failure_figures, 1 + drawn);
        assert_eq!(s.figures, 1 + 3 + 1 + s.failure_figures);
        let html = &page.html;
        assert_eq!(html.matches("<figure").count(), s.figures);
        assert_eq!(html.matches("<details data-group").count(), groups);
        assert!(!html.contains("<details open"), "every group starts collapsed");
        assert_eq!(html.matches("<ul class=\"states\"><li>").count(), groups);
        assert_eq!(html.matches("<li>").count(), failed.len(), "every failing state is named");
        assert!(html.contains("data-query=\"transit\""));
        assert!(html.contains("no physical episode in this data folder"));
        assert!(html.contains("data-demonstrated=\"true\" data-skill=\"pendulum\""));
        assert!(!html.contains("<script"));
        // The map is the twin's by keys, whatever the journal asked: feasibility's 72 states, every one drawn, and
        // the demonstrated order drawn through its six steps to the pendulum.
        assert_eq!(s.states, Some(72));
        assert_eq!(s.map_picture, "states");
        assert_eq!(html.matches("data-layer=\"states\"").count(), 1);
        assert_eq!(html.matches("<circle cx=").count() - html.matches("<circle cx=\"15\"").count(), 72);
        assert_eq!(s.demonstrated_steps_in_map, 6);
        assert!(html.contains("data-fails=\"pendulum\""));
        assert!(s.flag_changes.is_empty() && s.robot_failures.is_empty());
    }

    /// A complete order through the map: at each state the lowest skill that succeeds and stays on a complete path.
    fn a_complete_order(cell: &Cell, twin: &Twin<'_>) -> Vec<PartId> {
        let states = key_map(&empty_run(cell), twin).cell_states(1 << 12).unwrap_or_else(|| panic!("states"));
        let alive: BTreeMap<AssemblyState, ipc_types::AssemblyState> =
            states.iter().filter(|s| s.on_complete_path).map(|s| (s.state, s.successes)).collect();
        let mut state = AssemblyState::EMPTY;
        let mut order = Vec::new();
        while order.len() < cell.part_count() {
            let next = alive[&state]
                .parts()
                .find(|k| alive.contains_key(&state.with(*k)))
                .unwrap_or_else(|| panic!("a way on"));
            order.push(next);
            state = state.with(next);
        }
        order
    }

    #[test]
    fn the_page_times_every_order_as_the_planner_does_and_tells_the_robots_history() {
        let cell = cranfield();
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("{e}"));
        let plan = a_complete_order(&cell, &twin);
        let mut first = plan.clone();
        first.swap(cell.part_count() - 2, cell.part_count() - 1);
        let mut data = empty_run(&cell);
        // Two episodes: the first plan, then the learned one, each step measured twice in the second episode.
        let line = |episode: u64, order: &[PartId], next: &[PartId], data: &mut RunData| {
            let mut at = planner::EtState::START;
            let mut steps = Vec::new();
            for (i, &k) in order.iter().enumerate() {
                let seconds = 5.0 + i as f64 + episode as f64 / 4.0;
                data.samples.push(data::Sample { episode, step: (at.state, at.last, k), seconds });
                steps.push(planner::agents::Step {
                    state: at.state,
                    last: at.last,
                    skill: k,
                    duration_s: Some(seconds),
                    unvetted: false,
                    failed: false,
                });
                at = at.after(k);
            }
            let physical = planner::PhysicalEpisode { steps, completed: true, ..Default::default() };
            data.phase2.push(planner_daemon::Phase2Line {
                episode,
                twin_episodes: 10 * episode,
                physical,
                plan: next.iter().map(|k| k.0).collect(),
                finished_unix_ms: 0,
                planning_s: None,
                plan_lower_bound_s: None,
                plan_proven: false,
                plan_estimated_s: None,
                assumed_arrivals: Vec::new(),
            });
        };
        line(1, &first, &first, &mut data);
        let pendulum = cell.part_id("pendulum").unwrap_or_else(|| panic!("pendulum"));
        let at_pendulum = plan.iter().position(|k| *k == pendulum).unwrap_or(0);
        let before: AssemblyState = plan[..at_pendulum].iter().fold(AssemblyState::EMPTY, |s, k| s.with(*k));
        data.robot_events.push(data::RobotEvent::Flag {
            episode: 2,
            state: before,
            skill: pendulum,
            set: true,
            exact_state: false,
            reason: "gripper slipped".into(),
        });
        data.robot_events.push(data::RobotEvent::Failure {
            episode: 2,
            state: before,
            skill: pendulum,
            outcome: ipc_types::ExecOutcome::ProtectiveStop,
            detail: "force limit".into(),
        });
        line(2, &plan, &plan, &mut data);
        line(2, &plan, &plan, &mut data);
        data.phase2.pop();

        let page = build(&cell, &data, &twin).unwrap_or_else(|e| panic!("{e:#}"));
        let s = &page.summary;
        // The planner's own figure: the journal's samples into its timing cache, each step's mean summed.
        let mut cache = planner::TimingCache::default();
        for sample in &data.samples {
            cache.record(7, sample.step.0, sample.step.1, sample.step.2, sample.seconds);
        }
        let planner_time = |order: &[PartId]| {
            let mut at = planner::EtState::START;
            let mut total = 0.0;
            for &k in order {
                total += cache.mean(7, at.state, at.last, k).unwrap_or(f64::NAN);
                at = at.after(k);
            }
            total
        };
        assert_eq!(s.plan_expected_time_s, Some(planner_time(&plan)));
        assert_eq!(s.first_plan_expected_time_s, Some(planner_time(&first)));
        // The first plan ran in episode 1 only; the learned one's steps twice in episode 2 (and its shared first
        // steps in episode 1 too), so the two totals differ.
        assert_ne!(s.plan_expected_time_s, s.first_plan_expected_time_s);
        let html = &page.html;
        let total = |label: &str| -> f64 {
            let at = html.find(&format!(">{label}</text>")).unwrap_or_else(|| panic!("{label}'s row"));
            let tag = &html[html[..at].rfind("<g data-row=").unwrap_or(0)..at];
            let v = tag.split("data-total=\"").nth(1).and_then(|t| t.split('"').next()).unwrap_or_default();
            v.parse().unwrap_or_else(|_| panic!("{label}'s total: {v}"))
        };
        assert_eq!(total("learned plan"), (planner_time(&plan) * 100.0).round() / 100.0);
        assert_eq!(total("first episode&#39;s plan"), (planner_time(&first) * 100.0).round() / 100.0);
        // The map draws the learned plan to the complete assembly.
        assert_eq!(s.plan_steps_in_map, Some(cell.part_count()));
        assert!(html.contains(&format!("data-path=\"plan\" data-steps=\"{}\"", cell.part_count())));
        // The robot's history: the flag and the protective stop, by skill and state, on the page and in the summary.
        assert_eq!(s.flag_changes.len(), 1);
        assert_eq!((s.flag_changes[0].skill.as_str(), s.flag_changes[0].change), ("pendulum", "raised"));
        assert_eq!(s.flag_changes[0].assembled, assembled(&cell, before));
        // What the twin said of the flagged pendulum: it passed, and nothing it must not touch came near (its shaft is
        // the fit it slides onto, not a clearance), so no margin would have caught it (`flagged.rs` has a close one).
        let on_twin = s.flag_changes[0].twin.as_ref().unwrap_or_else(|| panic!("a raised flag says what the twin did"));
        assert_eq!((on_twin.outcome, on_twin.clearance_m), ("success", None), "{on_twin:?}");
        assert!(on_twin.words.contains("no clearance margin up to that"), "{}", on_twin.words);
        assert!(html.contains(&esc(&on_twin.words)), "the history row says it");
        assert_eq!(s.robot_failures.len(), 1);
        assert_eq!((s.robot_failures[0].skill.as_str(), s.robot_failures[0].kind), ("pendulum", "protective_stop"));
        assert!(html.contains("<tr data-event=\"flag raised\" data-skill=\"pendulum\">"), "the flag's row");
        assert!(html.contains("<tr data-event=\"protective stop\" data-skill=\"pendulum\">"), "the stop's row");
        assert!(html.contains("gripper slipped") && html.contains("force limit"));
        assert!(html.contains("the plan changed from step"), "what the flag changed");
        let changed = &s.flag_changes[0].plan_change;
        let at = plan.iter().zip(&first).position(|(a, b)| a != b).unwrap_or(0);
        assert_eq!(
            changed,
            &format!(
                "the plan changed from step {}: {} instead of {}",
                at + 1,
                cell.part(plan[at]).name,
                cell.part(first[at]).name
            )
        );
    }
}
