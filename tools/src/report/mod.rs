//! `twinplan report`: what a run learned, as one self-contained HTML page (inline SVG, no script, nothing fetched).
//!
//! The page has, in order: the demonstrated order against the learned plan as timelines with each skill's expected
//! time, and the picture of why the demonstrated order fails; the learning curves; the feasibility map; and a
//! picture of every infeasible pair the journal holds, each with its colliding pair, depth and segment. Every
//! figure is a `<figure data-figure="KIND">` holding one `<svg>`, so that a test (or a person with a browser's
//! inspector) can find them; failure pictures mark their pieces with `data-piece`, `data-pair` and `data-ghost`.
//!
//! `data.rs` reads the folder, `geometry.rs` places and projects the scene of a failure, and one module draws each
//! kind of figure: `timeline.rs`, `curves.rs` (plotters), `map.rs`, `scene.rs`.

pub mod curves;
pub mod data;
pub mod geometry;
pub mod map;
pub mod scene;
pub mod svg;
pub mod timeline;

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::wire::EvalQuery;
use ipc_types::{AssemblyState, Cell, Evidence, Outcome, PartId};
use serde::Serialize;
use twin_sim::Twin;

use data::RunData;
use svg::{esc, seconds};
use timeline::{Bar, Row};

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
    pub states: usize,
    pub feasible_pairs: usize,
    pub dead_ends: usize,
    pub physical_episodes: usize,
    pub plan: Vec<String>,
    pub plan_expected_time_s: Option<f64>,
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

fn state_names(cell: &Cell, state: AssemblyState) -> String {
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

/// One order as a timeline row: each step's expected time, and where it fails.
fn row(
    cell: &Cell,
    label: &str,
    order: &[PartId],
    means: &BTreeMap<data::StepKey, f64>,
    fails_at: Option<usize>,
    why: Option<String>,
) -> Row {
    let mut at = planner::EtState::START;
    let mut bars = Vec::new();
    for (i, &k) in order.iter().enumerate() {
        let reached = fails_at.is_none_or(|f| i < f);
        let measured = means.get(&(at.state, at.last, k)).copied().filter(|_| reached);
        let estimate =
            ipc_types::trajectory::transit_nominal(cell, at.last, k) + ipc_types::trajectory::skill_nominal(cell, k);
        bars.push(Bar {
            skill: k,
            seconds: measured.unwrap_or(estimate),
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

/// Builds the page for `data`, whose journal was written for `cell` (checked by [`data::check_cell`]).
/// Each skill's rule in words, read off the journal's answers by key (the state masked by the skill's interaction
/// set): what the map shows state by state, said once per skill.
fn rules(body: &mut String, cell: &Cell, data: &RunData, twin: &Twin<'_>) {
    let mut outcomes: BTreeMap<PartId, BTreeMap<AssemblyState, Outcome>> = BTreeMap::new();
    for answer in &data.answers {
        if let EvalQuery::Skill { state, skill } = answer.query {
            let key = twin.locality().skill_key(state, skill);
            outcomes.entry(skill).or_default().insert(key, answer.outcome);
        }
    }
    body.push_str(
        "<h3 id=\"rules\">The rules</h3><p>Each skill's rule as the twin's answers in the journal show it: the parts it \
         needs, the parts that block it, and combinations only where those do not say it all.</p><ul class=\"rules\">",
    );
    let name = |p: PartId| cell.part(p).name.clone();
    for skill in cell.part_ids() {
        let rule = twin_sim::key_map::rule_of(
            outcomes.get(&skill).unwrap_or(&BTreeMap::new()),
            twin.locality().skill_set(skill),
            skill,
        );
        let _ = write!(body, "<li data-skill=\"{}\">{}</li>", esc(&name(skill)), esc(&rule.words(&name(skill), &name)));
    }
    body.push_str("</ul>");
}

pub fn build(cell: &Cell, data: &RunData, twin: &Twin<'_>) -> anyhow::Result<Page> {
    let means = data.means(usize::MAX);
    let (plan, first_plan) = data.plans();
    let demo = demonstrated(cell, data, twin);
    let names = |order: &[PartId]| order.iter().map(|k| cell.part(*k).name.clone()).collect::<Vec<_>>();
    let plan_expected = plan.as_ref().and_then(|p| {
        let mut at = planner::EtState::START;
        let mut total = 0.0;
        for &k in p {
            total += means.get(&(at.state, at.last, k))?;
            at = at.after(k);
        }
        Some(total)
    });
    let why = demo.as_ref().map(|d| format!("{} ({}): {}", query_words(cell, &d.query), d.outcome, d.evidence.message));

    let mut figures = 0usize;
    let mut failure_figures = 0usize;
    let mut body = String::new();
    let mut figure = |body: &mut String, kind: &str, id: &str, extra: &str, svg: &str, caption: &str| {
        figures += 1;
        let _ = write!(
            body,
            "<figure id=\"{id}\" data-figure=\"{kind}\"{extra}>{svg}<figcaption>{caption}</figcaption></figure>"
        );
    };

    // The header: what this run is and what it found.
    let _ = write!(
        body,
        "<h1>twinplan report: {}</h1><p class=\"note\">{} \u{b7} cell fingerprint {} \u{b7} data folder <code>{}</code> \
         \u{b7} {} journal records</p><table>",
        esc(&cell.name),
        esc(&cell.description),
        cell.fingerprint,
        esc(&data.dir.display().to_string()),
        data.records
    );
    let mut fact = |k: &str, v: String| {
        let _ = write!(body, "<tr><th>{}</th><td>{v}</td></tr>", esc(k));
    };
    let demo_text = match (&demo, &why) {
        (Some(d), Some(w)) => format!("<span class=\"bad\">fails at step {} ({})</span>", d.index + 1, esc(w)),
        _ => "<span class=\"ok\">feasible</span>".to_string(),
    };
    fact("demonstrated order", format!("{}: {demo_text}", esc(&names(&cell.demonstrated_order).join(" \u{203a} "))));
    match &plan {
        Some(p) => fact(
            "learned plan",
            format!(
                "{} ({})",
                esc(&names(p).join(" \u{203a} ")),
                plan_expected.map_or("not every step measured".to_string(), |t| format!("{} expected", seconds(t)))
            ),
        ),
        None => fact("learned plan", "none yet: the data folder has no physical episode".into()),
    }
    let infeasible = data.answers.iter().filter(|a| !a.outcome.is_success()).count();
    let transit_failures =
        data.answers.iter().filter(|a| !a.outcome.is_success() && matches!(a.query, EvalQuery::Transit { .. })).count();
    fact(
        "phase 1 (twin)",
        format!(
            "{} twin episodes; {} evaluations, {} of them infeasible ({} transits)",
            data.phase1_episodes,
            data.answers.len(),
            infeasible,
            transit_failures
        ),
    );
    let errors = simulation_errors(cell, data);
    if !errors.is_empty() {
        let list: Vec<String> = errors.iter().map(|e| esc(e)).collect();
        fact(
            "simulation errors",
            format!("{} pairs could not be simulated and count as infeasible: {}", errors.len(), list.join("; ")),
        );
    }
    let failed_on_robot: u32 = data.phase2.iter().map(|l| l.physical.failed).sum();
    fact(
        "phase 2 (robot)",
        format!(
            "{} physical episodes, {} twin episodes in all; {} skills failed on the robot",
            data.phase2.len(),
            data.phase2.last().map_or(data.phase1_episodes, |l| l.twin_episodes),
            failed_on_robot
        ),
    );
    body.push_str("</table>");

    // The plan against the demonstrated order.
    body.push_str("<h2 id=\"plan\">The demonstrated order against the learned plan</h2>");
    let mut rows = vec![row(
        cell,
        "demonstrated",
        &cell.demonstrated_order,
        &means,
        demo.as_ref().map(|d| d.index),
        demo.as_ref().map(|d| format!("\u{2715} {} ({})", d.evidence.message, d.outcome)),
    )];
    if let (Some(first), Some(last)) = (&first_plan, &plan)
        && first != last
    {
        rows.push(row(cell, "first episode's plan", first, &means, None, None));
    }
    if let Some(p) = &plan {
        rows.push(row(cell, "learned plan", p, &means, None, None));
    }
    figure(
        &mut body,
        "timeline",
        "fig-timeline",
        "",
        &timeline::render(cell, &rows),
        "Each order as a timeline of its skills. A bar is as long as the skill's expected time in that step (after \
         that previous skill, in that state): the mean measured on the robot where the robot ran it, else the \
         twin's nominal estimate. The demonstrated order stops at the skill that fails.",
    );
    if let Some(d) = &demo {
        let source = if d.journalled { "as the journal recorded it" } else { "evaluated now by the twin" };
        let caption = format!(
            "<b>Why the demonstrated order fails</b>: {} is <span class=\"bad\">{}</span> ({source}). {}",
            esc(&query_words(cell, &d.query)),
            d.outcome,
            esc(&d.evidence.message)
        );
        let svg = scene::render(cell, &d.query, d.outcome, &d.evidence, "fig-demonstrated", 600.0);
        failure_figures += 1;
        let skill = cell.part(d.query.skill()).name.clone();
        let overlap = pair_overlaps_from_above(cell, &d.query, &d.evidence);
        let extra = format!(
            " data-demonstrated=\"true\" data-skill=\"{}\" data-state=\"{}\"{}",
            esc(&skill),
            d.query.state().0,
            overlap.map_or(String::new(), |o| format!(" data-pair-overlaps-top=\"{o}\""))
        );
        figure(&mut body, "failure", "fig-demonstrated", &extra, &svg, &caption);
    }

    // Learning.
    body.push_str("<h2 id=\"learning\">Learning</h2><div class=\"grid\">");
    for (name, svg, caption) in curves::render(data)? {
        figure(&mut body, "curve", &format!("fig-curve-{name}"), "", &svg, &esc(&caption));
    }
    body.push_str("</div>");

    // The map.
    body.push_str("<h2 id=\"map\">The feasibility map</h2>");
    let (map_svg, counts) =
        map::render(cell, data, plan.as_deref(), &cell.demonstrated_order, demo.as_ref().map(|d| d.index));
    let map_caption = format!(
        "{} states reachable from the empty one through the {} skills the twin passed (left to right: how many parts \
         are in); {} of them are dead ends{}. Colours are skills; the thick line is the learned plan.",
        counts.states,
        counts.feasible_pairs,
        counts.dead_ends,
        if counts.unexplored > 0 {
            format!(", and {} the journal has not explored to the end", counts.unexplored)
        } else {
            String::new()
        }
    );
    figure(&mut body, "map", "fig-map", "", &map_svg, &esc(&map_caption));
    rules(&mut body, cell, data, twin);

    // Every infeasible pair.
    body.push_str("<h2 id=\"failures\">Why skills fail: every infeasible pair</h2>");
    let failures: Vec<&data::Answer> = data.answers.iter().filter(|a| !a.outcome.is_success()).collect();
    let mut by_skill: BTreeMap<PartId, Vec<&data::Answer>> = BTreeMap::new();
    for a in &failures {
        by_skill.entry(a.query.skill()).or_default().push(a);
    }
    if failures.is_empty() {
        body.push_str("<p>The journal records no infeasible pair.</p>");
    } else {
        body.push_str(
            "<p>Each picture is the twin's scene at the moment it stopped: parts in place at their goals, waiting \
             parts where they wait, the gripper and the part it carries at the recorded poses. The colliding pair is \
             outlined in red; dashed is where the failing motion was going (the end of its segment, or the part's \
             goal). A skill's failures are grouped by cause, one picture each, with every state it happens in; \
             open a group to see it.</p><table><tr><th>skill</th><th>infeasible in</th><th>why</th></tr>",
        );
        for (k, list) in &by_skill {
            let causes: Vec<String> =
                by_cause(list).into_iter().map(|(c, answers)| format!("{}\u{d7} {}", answers.len(), esc(&c))).collect();
            let _ = write!(
                body,
                "<tr><td><a href=\"#skill-{}\">{}</a></td><td>{} states</td><td>{}</td></tr>",
                k.0,
                esc(&cell.part(*k).name),
                list.len(),
                causes.join("; ")
            );
        }
        body.push_str("</table>");
    }
    // One picture per skill and cause (the same pair touching the same way looks alike in every state it happens
    // in), the states it happens in listed beside it, each group collapsed: a cell of many parts fails in many
    // states, and a picture per state made the page megabytes long without showing more.
    let shown = demo.as_ref().filter(|d| d.journalled).map(|d| d.query);
    for (k, list) in &by_skill {
        let _ = write!(body, "<h3 id=\"skill-{}\">{}</h3>", k.0, esc(&cell.part(*k).name));
        for (g, (cause, answers)) in by_cause(list).into_iter().enumerate() {
            let _ = write!(
                body,
                "<details data-group=\"{}\"><summary>{} in {} state{}</summary>",
                esc(&cause),
                esc(&cause),
                answers.len(),
                if answers.len() == 1 { "" } else { "s" }
            );
            match answers.iter().find(|a| Some(a.query) != shown) {
                Some(a) => {
                    let id = format!("fig-failure-{}-{g}", k.0);
                    let svg = scene::render(cell, &a.query, a.outcome, &a.evidence, &id, 300.0);
                    let caption = format!(
                        "{}: <span class=\"bad\">{}</span>. {}",
                        esc(&query_words(cell, &a.query)),
                        a.outcome,
                        esc(&a.evidence.message)
                    );
                    let extra = format!(
                        " data-skill=\"{}\" data-state=\"{}\" data-query=\"{}\" data-states=\"{}\"",
                        esc(&cell.part(*k).name),
                        a.query.state().0,
                        if matches!(a.query, EvalQuery::Transit { .. }) { "transit" } else { "skill" },
                        answers.len()
                    );
                    failure_figures += 1;
                    figure(&mut body, "failure", &id, &extra, &svg, &caption);
                }
                None => {
                    let _ = write!(
                        body,
                        "<p class=\"note\">The demonstrated order's failure, <a href=\"#fig-demonstrated\">drawn \
                         above</a>.</p>"
                    );
                }
            }
            body.push_str("<ul class=\"states\">");
            for a in &answers {
                let _ = write!(body, "<li>{}</li>", esc(&query_words(cell, &a.query)));
            }
            body.push_str("</ul></details>");
        }
    }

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
        physical_episodes: data.phase2.len(),
        plan: plan.as_deref().map(names).unwrap_or_default(),
        plan_expected_time_s: plan_expected,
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
        }
    }

    fn add(data: &mut RunData, query: EvalQuery, outcome: Outcome, evidence: Evidence) {
        let i = data.answers.len();
        match query {
            EvalQuery::Skill { state, skill } => data.skills.insert((state, skill), i),
            EvalQuery::Transit { state, previous, skill } => data.transits.insert((state, previous, skill), i),
        };
        data.answers.push(data::Answer { query, outcome, evidence });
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
    }
}
