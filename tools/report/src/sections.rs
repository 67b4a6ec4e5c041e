//! The page's sections, each written into the one `Body` in the page's order: the head's facts, the plans as
//! timelines with the demonstrated order's failure, the learning curves and the robot's history, the map with the
//! skills' rules, and every infeasible pair by skill and cause. `build` (`lib.rs`) is their outline.

use std::collections::BTreeMap;
use std::fmt::Write;

use ipc_types::{Cell, Outcome, PartId};
use ipc_wire::EvalQuery;
use planner_daemon::Phase2Line;
use twin_sim::{KeyMap, Twin};

use crate::data::{self, RunData};
use crate::history::{FlagChangeKeys, History, RobotFailureKeys, SupplyChangeKeys, history};
use crate::svg::{esc, seconds};
use crate::timeline::Row;
use crate::{
    DemonstratedFailure, ReportError, by_cause, curves, map, pair_overlaps_from_above, query_words, row, rules, scene,
    simulation_errors, timeline,
};

/// The page as it is written: its HTML so far and how many figures it holds.
#[derive(Default)]
pub(crate) struct Body {
    pub html: String,
    pub figures: usize,
    pub failure_figures: usize,
}

impl Body {
    /// One `<figure data-figure="KIND">` holding one SVG, counted (a failure's among the failure figures too).
    fn figure(&mut self, kind: &str, id: &str, extra: &str, svg: &str, caption: &str) {
        self.figures += 1;
        if kind == "failure" {
            self.failure_figures += 1;
        }
        let _ = write!(
            self.html,
            "<figure id=\"{id}\" data-figure=\"{kind}\"{extra}>{svg}<figcaption>{caption}</figcaption></figure>"
        );
    }
}

/// The run's plans and their expected times, and where and why the demonstrated order fails: what every section
/// of the page reads.
pub(crate) struct Plans {
    pub plan: Option<Vec<PartId>>,
    pub first_plan: Option<Vec<PartId>>,
    pub plan_expected: Option<f64>,
    pub first_plan_expected: Option<f64>,
    pub demo: Option<DemonstratedFailure>,
    pub why: Option<String>,
}

/// What the page's head read that the summary says too.
pub(crate) struct Header {
    pub infeasible: usize,
    pub transit_failures: usize,
    pub history_html: String,
    pub flag_changes: Vec<FlagChangeKeys>,
    pub robot_failures: Vec<RobotFailureKeys>,
    pub supply_changes: Vec<SupplyChangeKeys>,
}

/// The page's head: what this run is and what it found, as a table of facts; the robot's history, drawn further
/// down, and the flags and failures the summary lists come from the same reading.
pub(crate) fn header(page: &mut Body, twin: &Twin<'_>, data: &RunData, plans: &Plans) -> Header {
    let cell = twin.cell();
    let Plans { plan, first_plan, plan_expected, first_plan_expected, demo, why } = plans;
    let names = |order: &[PartId]| order.iter().map(|k| cell.part(*k).name.clone()).collect::<Vec<_>>();
    let _ = write!(
        page.html,
        "<h1>twinplan report: {}</h1><p class=\"note\">{} \u{b7} cell fingerprint {} \u{b7} data folder <code>{}</code> \
         \u{b7} {} journal records</p><table>",
        esc(&cell.name),
        esc(&cell.description),
        cell.fingerprint,
        esc(&data.dir.display().to_string()),
        data.records
    );
    let mut fact = |k: &str, v: String| {
        let _ = write!(page.html, "<tr><th>{}</th><td>{v}</td></tr>", esc(k));
    };
    let demo_text = match (demo, why) {
        (Some(d), Some(w)) => {
            format!("<span class=\"bad\">fails at step {} with {} parts in ({})</span>", d.index + 1, d.index, esc(w))
        }
        _ => "<span class=\"ok\">feasible</span>".to_string(),
    };
    fact("demonstrated order", format!("{}: {demo_text}", esc(&names(&cell.demonstrated_order).join(" \u{203a} "))));
    let timed = |order: &[PartId], t: Option<f64>| {
        format!(
            "{} ({})",
            esc(&names(order).join(" \u{203a} ")),
            t.map_or("not every step measured".to_string(), |t| format!("{} expected, measured", seconds(t)))
        )
    };
    match &plan {
        Some(p) => fact("learned plan", timed(p, *plan_expected)),
        None => fact("learned plan", "none yet: the data folder has no physical episode".into()),
    }
    let last = data.phase2.last();
    match (last.and_then(|l| l.plan_lower_bound_s), last.and_then(Phase2Line::plan_gap_pct)) {
        (Some(_), _) if last.is_some_and(|l| l.plan_proven) => {
            fact("its proof", "proven the fastest under the planner's estimate".into());
        }
        (Some(bound), Some(gap)) => fact(
            "its proof",
            format!(
                "at most {gap:.2} % above the fastest: no complete plan is faster than {} under the planner's \
                 estimate (its search stops at a budget so that the robot does not wait; <code>twinplan optimum</code> \
                 searches longer)",
                seconds(bound)
            ),
        ),
        _ if plan.is_some() => fact("its proof", "none: this planner proves no bound".into()),
        _ => {}
    }
    if let (Some(first), Some(last)) = (first_plan, plan)
        && first != last
    {
        fact("first episode's plan", timed(first, *first_plan_expected));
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
    let History { html: history_html, flags: flag_changes, failures: robot_failures, supply: supply_changes } =
        history(twin, data);
    let failed_on_robot: u32 = data.phase2.iter().map(|l| l.physical.failed).sum();
    let failed_words = if robot_failures.is_empty() {
        format!("{failed_on_robot} skills failed on the robot")
    } else {
        let list: Vec<String> = robot_failures
            .iter()
            .map(|f| format!("{} ({}, episode {})", f.skill, f.kind.replace('_', " "), f.episode))
            .collect();
        format!("{failed_on_robot} skills failed on the robot: {}", esc(&list.join(", ")))
    };
    fact(
        "phase 2 (robot)",
        format!(
            "{} physical episodes, {} twin episodes in all; {failed_words}; {} flags raised, {} cleared \
             (<a href=\"#robot\">history</a>)",
            data.phase2.len(),
            data.phase2.last().map_or(data.phase1_episodes, |l| l.twin_episodes),
            flag_changes.iter().filter(|f| f.change == "raised").count(),
            flag_changes.iter().filter(|f| f.change == "cleared").count(),
        ),
    );
    page.html.push_str("</table>");
    Header { infeasible, transit_failures, history_html, flag_changes, robot_failures, supply_changes }
}

/// The demonstrated order against the learned plan as timelines, and the picture of why the demonstrated order
/// fails; the rows, for the summary's figures of the demonstrated order.
pub(crate) fn plan_section(page: &mut Body, cell: &Cell, timings: &planner::TimingCache, plans: &Plans) -> Vec<Row> {
    let Plans { plan, first_plan, demo, .. } = plans;
    page.html.push_str("<h2 id=\"plan\">The demonstrated order against the learned plan</h2>");
    let mut rows = vec![row(
        cell,
        "demonstrated",
        &cell.demonstrated_order,
        timings,
        demo.as_ref().map(|d| d.index),
        demo.as_ref().map(|d| format!("\u{2715} step {}: {} ({})", d.index + 1, d.evidence.message, d.outcome)),
    )];
    if let (Some(first), Some(last)) = (first_plan, plan)
        && first != last
    {
        rows.push(row(cell, "first episode's plan", first, timings, None, None));
    }
    if let Some(p) = &plan {
        rows.push(row(cell, "learned plan", p, timings, None, None));
    }
    let mut timeline_caption = String::from(
        "Each order as a timeline of its skills. A bar is as long as the skill's expected time in that step (after \
         that previous skill, in that state): the planner's mean of the times measured on the robot in that step \
         where it ran there (the times `run` and `plan` add up), else the twin's nominal estimate, hatched and \
         marked est. An order's total is its bars' sum. The demonstrated order stops at the step that fails.",
    );
    if rows.iter().any(|r| r.waited() > 0.0) {
        timeline_caption.push_str(
            " Where a part reaches its kit after the robot is free for it (the cell's available_at), the robot waits: \
             a grey gap before that part's bar, counted in the order's total, as the planner counts it.",
        );
    }
    // How far the estimates are from what the robot measured, where both exist: an order with estimated steps
    // compares with a measured one only through this.
    let (measured_sum, nominal_sum) = rows
        .iter()
        .flat_map(|r| r.bars.iter())
        .filter(|b| b.measured)
        .fold((0.0, 0.0), |(m, n), b| (m + b.seconds, n + b.nominal));
    if rows.iter().any(|r| r.estimated() > 0) && nominal_sum > 0.0 {
        let _ = write!(
            timeline_caption,
            " On the measured steps drawn here the robot took {:+.1} % against the twin's estimate of them: the \
             estimated steps of an order likely take about that much more (or less) than drawn.",
            100.0 * (measured_sum / nominal_sum - 1.0)
        );
    }
    page.figure("timeline", "fig-timeline", "", &timeline::render(cell, &rows), &esc(&timeline_caption));
    if let Some(d) = &demo {
        let source = if d.journalled { "as the journal recorded it" } else { "evaluated now by the twin" };
        let caption = format!(
            "<b>Why the demonstrated order fails</b>: {} is <span class=\"bad\">{}</span> ({source}). {}",
            esc(&query_words(cell, &d.query)),
            d.outcome,
            esc(&d.evidence.message)
        );
        let svg = scene::render(cell, &d.query, d.outcome, &d.evidence, "fig-demonstrated", 600.0);
        let skill = cell.part(d.query.skill()).name.clone();
        let overlap = pair_overlaps_from_above(cell, &d.query, &d.evidence);
        let extra = format!(
            " data-demonstrated=\"true\" data-skill=\"{}\" data-state=\"{}\"{}",
            esc(&skill),
            d.query.state().0,
            overlap.map_or(String::new(), |o| format!(" data-pair-overlaps-top=\"{o}\""))
        );
        page.figure("failure", "fig-demonstrated", &extra, &svg, &caption);
    }
    rows
}

/// The learning curves and the robot's history.
pub(crate) fn learning_section(
    page: &mut Body,
    data: &RunData,
    supply: &planner::Supply,
    history_html: &str,
) -> Result<(), ReportError> {
    page.html.push_str("<h2 id=\"learning\">Learning</h2><div class=\"grid\">");
    for (name, svg, caption) in curves::render(data, supply)? {
        page.figure("curve", &format!("fig-curve-{name}"), "", &svg, &esc(&caption));
    }
    page.html.push_str("</div>");
    page.html.push_str(history_html);
    Ok(())
}

/// The feasibility map of the twin's keys with `feasibility`'s figures, and each skill's rule in words.
pub(crate) fn map_section(page: &mut Body, cell: &Cell, map: &KeyMap, plans: &Plans) -> map::MapFigures {
    let Plans { plan, demo, .. } = plans;
    page.html.push_str("<h2 id=\"map\">The feasibility map</h2>");
    let orders = map::Orders {
        plan: plan.as_deref(),
        demonstrated: &cell.demonstrated_order,
        fails_at: demo.as_ref().map(|d| d.index),
    };
    let (map_svg, counts) = map::render(cell, map, orders);
    let count = |n: Option<u128>| n.map_or("(beyond the map's limits)".to_string(), |n| n.to_string());
    let mut map_caption = format!(
        "{} states reachable from the empty one through skills whose keys the twin passes, {} feasible (state, \
         skill) pairs, {} complete sequences, {} dead ends (states on no complete sequence): the figures of \
         `twinplan feasibility`. ",
        count(counts.states),
        count(counts.feasible_pairs),
        counts.complete_sequences.as_deref().unwrap_or("(beyond the map's limits)"),
        count(counts.dead_ends),
    );
    map_caption.push_str(&match counts.picture {
        "states" => "Every state is drawn, left to right by how many parts are in; colours are skills; the thick \
                     line is the learned plan, the dashed one the demonstrated order up to the step that fails."
            .to_string(),
        _ => format!(
            "Too many states to draw one by one (more than {} parts, or more than {} states with as many parts \
             in): this is the cell's rules as a precedence picture. Parts stand left to right in the learned plan's order, each row one step deeper \
             in the chains of parts that must come before; an arrow points from a part to one that must come after \
             it, solid where the later part needs it, dashed where it blocks the later part's skill. The numbers \
             above the names are the demonstrated order's steps; red lines lead to where it fails.",
            map::MOST_PARTS_DRAWN,
            map::TALLEST_COLUMN
        ),
    });
    if let Some(plan_steps) = counts.plan_steps
        && plan.as_ref().is_some_and(|p| plan_steps < p.len())
    {
        let _ = write!(map_caption, " The learned plan leaves the twin's map after {plan_steps} steps.");
    }
    for why in &counts.limited {
        let _ = write!(map_caption, " Limited: {why}.");
    }
    // A key the run could not simulate is infeasible here as it was for the planner; `feasibility`, simulating it
    // afresh, may find it feasible.
    let unsimulated = map.evaluated().filter(|(_, _, e)| e.outcome == Outcome::Error).count();
    if unsimulated > 0 {
        let _ = write!(
            map_caption,
            " {unsimulated} keys could not be simulated in this run and count as infeasible, as they did for the \
             planner: where `feasibility` simulates them afresh its figures can be larger."
        );
    }
    let map_extra = format!(
        " data-picture=\"{}\" data-states=\"{}\" data-plan-steps=\"{}\" data-demonstrated-steps=\"{}\"",
        counts.picture,
        counts.states.map_or(String::new(), |n| n.to_string()),
        counts.plan_steps.map_or(String::new(), |n| n.to_string()),
        counts.demonstrated_steps
    );
    page.figure("map", "fig-map", &map_extra, &map_svg, &esc(&map_caption));
    rules(&mut page.html, cell, map);
    counts
}

/// The most states a failure group lists: a skill of a large product fails in thousands (a 96-part grid's journal
/// held 15 075 failing pairs, 4 MB of part names), which the skill's rule says in one line.
const STATES_LISTED: usize = 20;

/// Every infeasible pair the journal holds: a table by skill, then one picture per skill and cause.
pub(crate) fn failures_section(
    page: &mut Body,
    cell: &Cell,
    data: &RunData,
    map: &KeyMap,
    demo: Option<&DemonstratedFailure>,
) {
    page.html.push_str("<h2 id=\"failures\">Why skills fail: every infeasible pair</h2>");
    let failures: Vec<&data::Answer> = data.answers.iter().filter(|a| !a.outcome.is_success()).collect();
    let mut by_skill: BTreeMap<PartId, Vec<&data::Answer>> = BTreeMap::new();
    for a in &failures {
        by_skill.entry(a.query.skill()).or_default().push(a);
    }
    if failures.is_empty() {
        page.html.push_str("<p>The journal records no infeasible pair.</p>");
    } else {
        page.html.push_str(
            "<p>Each picture is the twin's scene at the moment it stopped: parts in place at their goals, waiting \
             parts where they wait, the gripper and the part it carries at the recorded poses. The colliding pair is \
             outlined in red; dashed is where the failing motion was going (the end of its segment, or the part's \
             goal). A skill's failures are grouped by cause, one picture each, with the states it happens in (the \
             first 20, the rule says the rest); open a group to see it. The journal holds the states the run asked about; the map's count is every \
             reachable state where the skill fails, as the twin's keys say.</p><table><tr><th>skill</th>\
             <th>infeasible in (journal)</th><th>in the map</th><th>why</th></tr>",
        );
        // Each skill's failing states among the map's reachable ones, where the map has its states.
        let map_states = map.cell_states(1 << map::MOST_PARTS_DRAWN);
        let in_map = |k: PartId| {
            map_states.as_ref().map_or("-".to_string(), |states| {
                let n = states.iter().filter(|s| !s.state.contains(k) && !s.successes.contains(k)).count();
                format!("{n} of {} states", states.len())
            })
        };
        for (k, list) in &by_skill {
            let causes: Vec<String> =
                by_cause(list).into_iter().map(|(c, answers)| format!("{}\u{d7} {}", answers.len(), esc(&c))).collect();
            let _ = write!(
                page.html,
                "<tr><td><a href=\"#skill-{}\">{}</a></td><td>{} states</td><td>{}</td><td>{}</td></tr>",
                k.0,
                esc(&cell.part(*k).name),
                list.len(),
                in_map(*k),
                causes.join("; ")
            );
        }
        page.html.push_str("</table>");
    }
    // One picture per skill and cause (the same pair touching the same way looks alike in every state it happens
    // in), the states it happens in listed beside it, each group collapsed: a cell of many parts fails in many
    // states, and a picture per state made the page megabytes long without showing more.
    let shown = demo.filter(|d| d.journalled).map(|d| d.query);
    for (k, list) in &by_skill {
        let _ = write!(page.html, "<h3 id=\"skill-{}\">{}</h3>", k.0, esc(&cell.part(*k).name));
        for (g, (cause, answers)) in by_cause(list).into_iter().enumerate() {
            let _ = write!(
                page.html,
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
                    page.figure("failure", &id, &extra, &svg, &caption);
                }
                None => {
                    let _ = write!(
                        page.html,
                        "<p class=\"note\">The demonstrated order's failure, <a href=\"#fig-demonstrated\">drawn \
                         above</a>.</p>"
                    );
                }
            }
            page.html.push_str("<ul class=\"states\">");
            for a in answers.iter().take(STATES_LISTED) {
                let _ = write!(page.html, "<li>{}</li>", esc(&query_words(cell, &a.query)));
            }
            page.html.push_str("</ul>");
            if answers.len() > STATES_LISTED {
                let _ = write!(
                    page.html,
                    "<p class=\"note\" data-states-unlisted=\"{}\">and {} more states: <a href=\"#rules\">the \
                     rule</a> of {} says in which.</p>",
                    answers.len() - STATES_LISTED,
                    answers.len() - STATES_LISTED,
                    esc(&cell.part(*k).name)
                );
            }
            page.html.push_str("</details>");
        }
    }
}
