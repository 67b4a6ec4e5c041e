//! What `run` says at the end: the demonstrated order and why it fails, the learned plan and its time against the
//! first episode's and the optimum, every limit and fault counted, in words or as one JSON document.

use std::path::Path;
use std::time::Instant;

use anyhow::Context;
use controller_sim::TimingModel;
use ipc_types::{AssemblyState, PartId};
use planner::CellKey;
use planner_daemon::{PHASE2_LOG, Phase2Line};
use planner_experiment::{CONVERGED_TOLERANCE, Truth, converged_from, keyed_truth, regret_pct};
use serde::Serialize;
use twin_sim::Twin;

use super::{controller_seeds, internal};
use crate::cli::RunArgs;
use crate::commands::feasibility::tight::{FewestTight, fewest};
use crate::commands::planner::PlannerSummary;
use crate::exit::Failure;
use crate::supervisor::Supervisor;

/// One operator's supply change as an episode took it.
#[derive(Debug, Serialize)]
struct SupplyChangeKeys {
    episode: u64,
    part: String,
    /// Seconds after the assembly's start on the planner's clock.
    arrival_s: f64,
    arrived: bool,
    /// Skills the episode had done when it took the change.
    after_steps: u32,
}

/// A part's arrivals as its presence input measured them, journalled.
#[derive(Debug, Serialize)]
struct MeasuredArrivalKeys {
    part: String,
    /// Seconds after each assembly's first skill on the controller clock (0: there before), in journal order.
    arrival_s: Vec<f64>,
}

/// The arrival an episode was planned for, of one part whose arrival is learned.
#[derive(Debug, Serialize)]
struct AssumedArrivalKeys {
    episode: u64,
    part: String,
    /// Seconds after the assembly's start.
    arrival_s: f64,
    /// How many measured arrivals it is the mean of (0: none yet, the cell's fallback of 0).
    measured: u32,
}

#[derive(Debug, Serialize)]
pub(super) struct RunReport {
    cell: String,
    data: String,
    strategy: String,
    seed: u64,
    phase1: Phase1Keys,
    phase2: Phase2Keys,
    plan: Vec<String>,
    plan_expected_time_s: Option<f64>,
    /// The parts whose skills the cell lets pass under its clearance margin (`[tolerances] allow_tight`), in plan
    /// order where the plan has them.
    allowed_tight: Vec<String>,
    /// Without a complete plan under a clearance margin: the fewest tight skills that, allowed, give one (as
    /// `feasibility` names them).
    fewest_tight: Option<FewestTight>,
    /// The first physical episode's greedy plan and its time: the paper's comparison.
    first_plan: Vec<String>,
    first_plan_expected_time_s: Option<f64>,
    /// Simulated robot only: the first plan's true expected time (what the improvement compares, with the final
    /// plan's true time).
    first_plan_true_time_s: Option<f64>,
    improvement_over_first_pct: Option<f64>,
    /// Simulated robot only: the fastest feasible plan's true expected time, and the learned plan's.
    optimal_time_s: Option<f64>,
    optimal_plan: Option<Vec<String>>,
    plan_true_time_s: Option<f64>,
    regret_pct: Option<f64>,
    /// Simulated robot only: the fastest plan that avoids every pair flagged by the end (by operators, or by the
    /// learning when a skill failed on the robot), and the learned plan against it: the learning band.
    optimal_allowed_time_s: Option<f64>,
    regret_allowed_pct: Option<f64>,
    /// Simulated robot, with supply lines only: the time the learned plan waits for parts per assembly, and the
    /// same for the plan that ignores arrivals (the fastest by the skills' times alone, followed blindly), with its
    /// time waits included.
    plan_waited_s: Option<f64>,
    ignoring_arrivals_waited_s: Option<f64>,
    ignoring_arrivals_time_s: Option<f64>,
    /// The operators' supply changes (`twinplan supply`) each episode took, in order.
    supply_changes: Vec<SupplyChangeKeys>,
    /// Parts with a `present_input`: when the bridge measured each in its kit, assembly by assembly.
    measured_arrivals: Vec<MeasuredArrivalKeys>,
    /// Parts with `available_at = "learned"`: the arrival each episode was planned for.
    assumed_arrivals: Vec<AssumedArrivalKeys>,
    /// Simulated robot with `--arrivals random`: the learned plan and the static optimum under the random supply.
    random_arrivals: Option<super::random_arrivals::RandomArrivals>,
    flagged_pairs: usize,
    demonstrated: Demonstrated,
    infeasible_executed: u64,
    dead_ends_entered: Option<u64>,
    /// Physical episodes that sent the robot no skill (a run that has any exits 1).
    empty_episodes: u64,
    /// Simulated robot only: whether the optimum above is proven (false: the best plan the search found in its
    /// limits, at most `optimum_gap_pct` above the true one).
    optimum_proven: Option<bool>,
    optimum_gap_pct: Option<f64>,
    /// The learner's proof for its plan under its own estimate: no plan is faster than this bound, and whether the
    /// plan is the fastest.
    plan_lower_bound_s: Option<f64>,
    plan_proven: Option<bool>,
    sim_restarts: u32,
    role_restarts: u32,
    evaluations_recorded_twice: u64,
    samples_recorded_twice: u64,
    /// Measured times the planner did not learn (failed their checks, or results it did not send), each with its
    /// reason in the journal (`twinplan journal`).
    samples_rejected: u64,
    /// Pairs the journal holds as `error` (the simulation could not run them), in words, with their cause.
    simulation_errors: Vec<String>,
    /// Every skill the controller stopped, in the order they happened.
    protective_stops: Vec<StopKeys>,
    /// How the planner ended (`no valid sequence` when the twin found no order that assembles every part).
    planner_end: String,
    wall_s: f64,
}

#[derive(Debug, Serialize)]
pub(super) struct StopKeys {
    skill: String,
    assembled: Vec<String>,
    episode: u64,
}

#[derive(Debug, Serialize)]
pub(super) struct Phase1Keys {
    evaluations: usize,
    episodes: u64,
}

#[derive(Debug, Serialize)]
pub(super) struct Phase2Keys {
    episodes: u64,
    converged_episode: Option<u64>,
}

#[derive(Debug, Serialize)]
pub(super) struct Demonstrated {
    order: Vec<String>,
    feasible: bool,
    first_failure: Option<usize>,
    why: Option<String>,
}

/// Why the run did not do its job, where it did not: no complete plan, or episodes that sent the robot nothing.
pub(super) fn unfinished(r: &RunReport) -> Option<String> {
    if matches!(r.planner_end.as_str(), "no valid sequence" | "no complete plan") {
        return Some(format!("{}: the robot has no order that assembles every part", r.planner_end));
    }
    (r.empty_episodes > 0).then(|| format!("{} physical episodes sent the robot nothing", r.empty_episodes))
}

#[allow(clippy::too_many_arguments)]
pub(super) fn build_report(
    cell: &ipc_types::Cell,
    data: &Path,
    args: &RunArgs,
    strategy: &str,
    summary: &PlannerSummary,
    sup: &Supervisor,
    simulated: bool,
    started: Instant,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<RunReport, Failure> {
    let names = |plan: &[PartId]| plan.iter().map(|k| cell.part(*k).name.clone()).collect::<Vec<_>>();
    let lines: Vec<Phase2Line> = std::fs::read_to_string(data.join(PHASE2_LOG))
        .unwrap_or_default()
        .lines()
        .map(serde_json::from_str)
        .collect::<Result<_, _>>()
        .context("phase2.jsonl")
        .map_err(internal)?;
    let plan_of = |l: &Phase2Line| l.plan.iter().map(|&k| PartId(k)).collect::<Vec<_>>();

    // The twin's own verdict on the demonstrated order, and (simulated robot) the truth to measure against.
    let twin = Twin::new(cell).map_err(|e| internal(e.into()))?;
    let run_data = run_report::data::read(data).map_err(|e| internal(e.into()))?;
    let demonstrated = demonstrated(cell, &run_data, &twin);
    let timing = TimingModel::new(cell, controller_seeds(args.seed).0);
    let key = CellKey::of(cell);
    let jobs = std::thread::available_parallelism().map_or(1, |n| n.get());
    let gamma = planner::Hyperparameters::default().phase2.gamma;
    let supply = planner::Supply::of(cell);
    let truth = simulated.then(|| keyed_truth(&twin, key, &timing, gamma, jobs, progress));
    // The plan that ignores arrivals: the fastest by the skills' times alone, before the supply is known.
    let ignoring_arrivals = truth.as_ref().filter(|_| supply.waits()).and_then(|t| t.optimum.fastest.clone());
    let truth = truth.map(|t| t.with_supply(supply, &timing));
    let true_time = |plan: &[PartId]| truth.as_ref()?.expected_time(&timing, plan);
    let optimal = truth.as_ref().and_then(|t| t.optimum.fastest.clone());
    let flags: std::collections::BTreeSet<(AssemblyState, PartId)> = summary
        .phase2
        .as_ref()
        .map(|p| p.flags.iter().map(|(s, k)| (AssemblyState(*s), PartId(*k))).collect())
        .unwrap_or_default();
    let allowed = truth.as_ref().and_then(|t| t.fastest_without(&timing, &flags));
    let plan: Vec<PartId> = lines.last().map(plan_of).unwrap_or_default();
    let first_plan: Vec<PartId> = lines.first().map(plan_of).unwrap_or_default();
    let per_episode: Vec<Option<f64>> = lines.iter().map(|l| true_time(&plan_of(l))).collect();
    let converged = optimal.as_ref().and_then(|o| converged_from(&per_episode, o.cost, CONVERGED_TOLERANCE));
    let dead_ends =
        truth.as_ref().map(|t| lines.iter().filter(|l| t.entered_dead_end(&timing, &l.physical)).count() as u64);
    // The planner's daemon always runs the pre-trained variant (the twin's map first).
    let infeasible = lines.iter().map(|l| l.physical.infeasible_executed(true)).sum();
    let (p2, first_time) = (summary.phase2.as_ref(), true_time(&first_plan));
    let inspection = journal_integrity(data)?;
    let integrity = &inspection.integrity;
    let samples_rejected = inspection.samples_rejected;
    let plan_true = true_time(&plan);
    let measured_plan_time = p2.and_then(|p| p.plan_expected_time_s);
    // The first plan's time as the final one's: the planner's means of every time measured (the report's figure).
    let measured_first_time =
        run_report::data::expected_time(&run_data.timings(u64::MAX), &first_plan, &planner::Supply::of(cell));
    // The paper compares the final plan with the first episode's, both under the same clock: the truth when the
    // robot is simulated, the planner's measurements otherwise.
    let (final_t, first_t) = match (plan_true, first_time) {
        (Some(a), Some(b)) => (Some(a), Some(b)),
        _ => (measured_plan_time, measured_first_time),
    };
    Ok(RunReport {
        cell: cell.name.clone(),
        data: data.display().to_string(),
        strategy: strategy.to_string(),
        seed: args.seed,
        phase1: Phase1Keys {
            evaluations: summary.phase1.evaluations,
            episodes: p2.map_or(summary.phase1.episodes, |p| p.phase1_episodes),
        },
        phase2: Phase2Keys { episodes: p2.map_or(0, |p| p.episodes), converged_episode: converged },
        fewest_tight: (plan.is_empty() && cell.tolerances.clearance > 0.0)
            .then(|| {
                let limits = twin_sim::key_map::Limits::default();
                let map = twin_sim::explore_by_keys(&twin, jobs, &limits, &|_, _| ());
                fewest(&twin, &map, jobs, &limits)
            })
            .flatten(),
        allowed_tight: {
            let allowed = cell.tolerances.allow_tight;
            let mut order: Vec<PartId> = plan.iter().copied().filter(|k| allowed.contains(*k)).collect();
            order.extend(allowed.parts().filter(|k| !plan.contains(k)));
            names(&order)
        },
        plan: names(&plan),
        plan_expected_time_s: measured_plan_time,
        first_plan: names(&first_plan),
        first_plan_expected_time_s: measured_first_time,
        first_plan_true_time_s: first_time,
        improvement_over_first_pct: final_t.zip(first_t).map(|(a, b)| 100.0 * (b - a) / b),
        optimal_time_s: optimal.as_ref().map(|o| o.cost),
        optimal_plan: optimal.as_ref().map(|o| names(&o.skills)),
        plan_true_time_s: plan_true,
        regret_pct: plan_true.zip(optimal.as_ref()).map(|(t, o)| regret_pct(t, o.cost)),
        optimal_allowed_time_s: allowed.as_ref().map(|o| o.cost),
        regret_allowed_pct: plan_true.zip(allowed.as_ref()).map(|(t, o)| regret_pct(t, o.cost)),
        plan_waited_s: truth.as_ref().filter(|_| ignoring_arrivals.is_some()).map(|t| t.waited(&timing, &plan)),
        ignoring_arrivals_waited_s: truth
            .as_ref()
            .zip(ignoring_arrivals.as_ref())
            .map(|(t, p)| t.waited(&timing, &p.skills)),
        ignoring_arrivals_time_s: truth
            .as_ref()
            .zip(ignoring_arrivals.as_ref())
            .map(|(t, p)| t.completion(&timing, &p.skills)),
        supply_changes: lines
            .iter()
            .flat_map(|l| {
                l.physical.supply_changes.iter().map(|c| SupplyChangeKeys {
                    episode: l.episode,
                    part: cell.parts.get(c.part.index()).map_or_else(|| "?".into(), |p| p.name.clone()),
                    arrival_s: c.arrival_s,
                    arrived: c.arrived,
                    after_steps: c.after_steps,
                })
            })
            .collect(),
        measured_arrivals: measured_arrivals(data, cell),
        random_arrivals: random_arrivals(cell, args, &timing, &plan, truth.as_ref(), ignoring_arrivals.as_ref())?,
        assumed_arrivals: lines
            .iter()
            .flat_map(|l| {
                l.assumed_arrivals.iter().map(|a| AssumedArrivalKeys {
                    episode: l.episode,
                    part: cell.parts.get(a.part.index()).map_or_else(|| "?".into(), |p| p.name.clone()),
                    arrival_s: a.arrival_s,
                    measured: a.measured,
                })
            })
            .collect(),
        flagged_pairs: flags.len(),
        demonstrated,
        infeasible_executed: infeasible,
        dead_ends_entered: dead_ends,
        empty_episodes: lines.iter().filter(|l| l.physical.steps.is_empty()).count() as u64,
        optimum_proven: truth.as_ref().map(Truth::optimum_proven),
        optimum_gap_pct: truth.as_ref().and_then(Truth::optimum_gap_pct),
        plan_lower_bound_s: lines.last().and_then(|l| l.plan_lower_bound_s),
        plan_proven: lines.last().map(|l| l.plan_proven),
        sim_restarts: sup.restarts("sim-"),
        role_restarts: sup.restarts(""),
        evaluations_recorded_twice: integrity.evaluations_recorded_twice,
        samples_recorded_twice: integrity.samples_recorded_twice,
        samples_rejected,
        simulation_errors: run_report::simulation_errors(cell, &run_data),
        protective_stops: inspection
            .protective_stops
            .iter()
            .map(|p| StopKeys { skill: p.skill.clone(), assembled: p.assembled.clone(), episode: p.episode })
            .collect(),
        planner_end: summary.end.clone(),
        wall_s: started.elapsed().as_secs_f64(),
    })
}

/// The demonstrated order, judged as the report judges it: the journal's answers, the twin's where it has none.
pub(super) fn demonstrated(cell: &ipc_types::Cell, run: &run_report::data::RunData, twin: &Twin<'_>) -> Demonstrated {
    let order: Vec<String> = cell.demonstrated_order.iter().map(|k| cell.part(*k).name.clone()).collect();
    match run_report::demonstrated(cell, run, twin) {
        Some(f) => {
            let k = cell.demonstrated_order[f.index];
            Demonstrated {
                order,
                feasible: false,
                first_failure: Some(f.index),
                why: Some(format!("{} ({}): {}", cell.part(k).name, f.outcome, f.evidence.message)),
            }
        }
        None => Demonstrated { order, feasible: true, first_failure: None, why: None },
    }
}

/// `--arrivals random` on the simulated robot: the final plan and the static optimum (the fastest by the skills'
/// true times alone) under the simulated supply.
fn random_arrivals(
    cell: &ipc_types::Cell,
    args: &RunArgs,
    timing: &TimingModel,
    plan: &[PartId],
    truth: Option<&Truth<'_>>,
    ignoring_arrivals: Option<&planner::optimum::Plan>,
) -> Result<Option<super::random_arrivals::RandomArrivals>, Failure> {
    let Some(truth) = truth else { return Ok(None) };
    let arrivals = crate::commands::controller_sim::arrivals(
        args.arrivals,
        args.arrival_seed,
        args.late_probability,
        args.late_mean,
    )?;
    let Some(fastest) = ignoring_arrivals.or(truth.optimum.fastest.as_ref()) else { return Ok(None) };
    Ok(super::random_arrivals::judge(cell, arrivals, timing, plan, &fastest.skills))
}

/// The arrivals the journal holds, by part in the cell's order (a journal that cannot be read holds none here: its
/// integrity is judged, and reported, by [`journal_integrity`]).
fn measured_arrivals(data: &Path, cell: &ipc_types::Cell) -> Vec<MeasuredArrivalKeys> {
    let Ok((_, records)) = planner_daemon::journal::read(&data.join(planner_daemon::journal::FILE_NAME)) else {
        return Vec::new();
    };
    let mut by_part: Vec<Vec<f64>> = vec![Vec::new(); cell.parts.len()];
    for (part, arrival_s) in records.iter().filter_map(planner_daemon::journal::Record::part_arrival) {
        if let Some(list) = by_part.get_mut(part.index()) {
            list.push(arrival_s);
        }
    }
    cell.parts
        .iter()
        .zip(by_part)
        .filter(|(_, a)| !a.is_empty())
        .map(|(p, arrival_s)| MeasuredArrivalKeys { part: p.name.clone(), arrival_s })
        .collect()
}

/// The journal's integrity verdict, as `twinplan journal` gives it: a result is recorded once, whichever simulator
/// answered it, and a measured skill once, whatever was killed when.
pub(super) fn journal_integrity(data: &Path) -> Result<planner_daemon::journal::Inspection, Failure> {
    let path = data.join(planner_daemon::journal::FILE_NAME);
    let seen = planner_daemon::journal::inspect(&path, None)
        .with_context(|| format!("reading {}", path.display()))
        .map_err(internal)?;
    for r in &seen.rejected {
        tracing::warn!(request = r.request_id, skill = %r.skill, seconds = r.seconds, reason = %r.reason,
            "a measured time was not learned");
    }
    Ok(seen)
}

pub(super) fn print_text(r: &RunReport) {
    print!("{}", text(r));
}

/// The run's report for people: steps and episodes counted from 1 (the JSON document's `first_failure` is an
/// index), "not yet" and "-" where the document has null.
pub(super) fn text(r: &RunReport) -> String {
    let mut out = format!("cell {} ({} strategy, seed {}), data in {}\n", r.cell, r.strategy, r.seed, r.data);
    let d = &r.demonstrated;
    out += &match (&d.why, d.first_failure) {
        (Some(why), Some(i)) => {
            format!(
                "demonstrated order {}: fails at step {} ({why})\n",
                d.order.join(planner_daemon::PLAN_SEPARATOR),
                i + 1
            )
        }
        _ => format!("demonstrated order {}: feasible\n", d.order.join(planner_daemon::PLAN_SEPARATOR)),
    };
    out += &format!(
        "phase 1: {} twin episodes, {} evaluations; phase 2: {} physical episodes\n",
        r.phase1.episodes, r.phase1.evaluations, r.phase2.episodes
    );
    if r.plan.is_empty() && matches!(r.planner_end.as_str(), "no valid sequence" | "no complete plan") {
        out += "learned plan: none: no complete sequence (the twin found no order that assembles every part; \
                `twinplan feasibility` names the skills that never succeed and why, and under a clearance margin \
                the fewest tight skills that, allowed, would give one)\n";
    } else {
        out += &format!("learned plan: {}\n", r.plan.join(planner_daemon::PLAN_SEPARATOR));
    }
    if let Some(fewest) = &r.fewest_tight {
        let names: Vec<String> = fewest.skills.iter().map(|s| format!("{:?}", s.skill)).collect();
        let rooms: Vec<String> = fewest
            .skills
            .iter()
            .map(|s| {
                s.clearance_m.map_or(s.skill.clone(), |c| format!("{} ({:.2} mm at the closest)", s.skill, c * 1000.0))
            })
            .collect();
        out += &format!(
            "  the fewest tight skills to allow: {}; to accept them as they are: `allow_tight = [{}]` under [tolerances]\n",
            rooms.join(", "),
            names.join(", ")
        );
    }
    if !r.allowed_tight.is_empty() {
        out += &format!(
            "  passing under the clearance margin, as the cell allows ([tolerances] allow_tight): {}\n",
            r.allowed_tight.join(", ")
        );
    }
    if let Some(t) = r.plan_expected_time_s {
        out += &format!("  expected {t:.2} s (measured)\n");
    }
    match (r.first_plan_true_time_s, r.plan_true_time_s, r.first_plan_expected_time_s, r.improvement_over_first_pct) {
        (Some(first), Some(last), _, Some(gain)) => {
            out += &format!(
                "  {gain:.1} % faster than the first episode's plan (true times: {last:.2} s against {first:.2} s)\n"
            );
        }
        (None, _, Some(first), Some(gain)) => {
            out += &format!("  {gain:.1} % faster than the first episode's plan ({first:.2} s, measured)\n");
        }
        _ => {}
    }
    if let (Some(bound), Some(proven)) = (r.plan_lower_bound_s, r.plan_proven) {
        out += &match proven {
            true => "  the fastest plan under the learner's estimate (proven)\n".to_string(),
            false => format!("  no plan is faster than {bound:.2} s under the learner's estimate\n"),
        };
    }
    if let (Some(opt), Some(regret)) = (r.optimal_time_s, r.regret_pct) {
        let converged =
            r.phase2.converged_episode.map_or("converged: not yet".into(), |e| format!("converged at episode {e}"));
        let proof = match (r.optimum_proven, r.optimum_gap_pct) {
            (Some(false), Some(gap)) => format!(", not proven: it can be up to {gap:.2} % above the true one"),
            (Some(false), None) => ", not proven".to_string(),
            _ => String::new(),
        };
        out += &format!("  {regret:.2} % above the optimum ({opt:.2} s{proof}); {converged}\n");
    }
    if let (Some(waited), Some(blind_waited), Some(blind)) =
        (r.plan_waited_s, r.ignoring_arrivals_waited_s, r.ignoring_arrivals_time_s)
    {
        out += &format!(
            "  waits {waited:.2} s per assembly for parts; the plan that ignores arrivals waits {blind_waited:.2} s \
             ({blind:.2} s in all)\n"
        );
    }
    for c in &r.supply_changes {
        let said = if c.arrived { "arrived" } else { "late" };
        out += &format!(
            "  episode {}: an operator said {} is {said}, in its kit {:.2} s into the assembly (after {} skills)\n",
            c.episode, c.part, c.arrival_s, c.after_steps
        );
    }
    for m in &r.measured_arrivals {
        let (n, mean) = (m.arrival_s.len(), m.arrival_s.iter().sum::<f64>() / m.arrival_s.len().max(1) as f64);
        let latest = m.arrival_s.iter().copied().fold(0.0, f64::max);
        out += &format!(
            "  {}: in its kit {mean:.2} s into the assembly on average, {latest:.2} s at the latest ({n} measured by \
             its input)\n",
            m.part
        );
    }
    if let Some(a) = &r.random_arrivals {
        out += &format!(
            "  under random arrivals ({} draws): the plan takes {:.2} s with {:.2} s of waits; the static optimum \
             followed blindly {:.2} s with {:.2} s\n",
            a.draws, a.plan_time_s, a.plan_waited_s, a.static_optimum_time_s, a.static_optimum_waited_s
        );
    }
    let last = r.assumed_arrivals.last().map(|a| a.episode);
    for a in r.assumed_arrivals.iter().filter(|a| Some(a.episode) == last) {
        let from = match a.measured {
            0 => "nothing measured yet: the cell's available_at".to_string(),
            n => format!("the mean of {n} measured"),
        };
        out +=
            &format!("  episode {}: planned for {} in its kit at {:.2} s ({from})\n", a.episode, a.part, a.arrival_s);
    }
    if r.empty_episodes > 0 {
        out += &format!("warning: {} physical episodes sent the robot nothing\n", r.empty_episodes);
    }
    out += &format!(
        "infeasible skills executed: {}; dead ends entered: {}; simulator restarts: {}\n",
        r.infeasible_executed,
        r.dead_ends_entered.map_or("-".into(), |d| d.to_string()),
        r.sim_restarts
    );
    if r.samples_rejected > 0 {
        out += &format!("measured times rejected (not learned; `twinplan journal` says why): {}\n", r.samples_rejected);
    }
    for p in &r.protective_stops {
        let assembled = if p.assembled.is_empty() { "nothing".to_string() } else { p.assembled.join(", ") };
        out += &format!(
            "protective stop in episode {}: {} with {assembled} assembled (the skill is flagged there)\n",
            p.episode, p.skill
        );
    }
    // A cell that spoils one part's every evaluation gives one line per state: the first few say it.
    const SHOWN: usize = 5;
    for e in r.simulation_errors.iter().take(SHOWN) {
        out += &format!("simulation error (counted infeasible): {e}\n");
    }
    if r.simulation_errors.len() > SHOWN {
        out += &format!(
            "  and {} more simulation errors (`--format json` lists them)\n",
            r.simulation_errors.len() - SHOWN
        );
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(first_failure: Option<usize>, converged_episode: Option<u64>) -> RunReport {
        let names = |n: &[&str]| n.iter().map(|s| s.to_string()).collect::<Vec<_>>();
        RunReport {
            cell: "cranfield".into(),
            data: "/tmp/run".into(),
            strategy: "model".into(),
            seed: 1,
            phase1: Phase1Keys { evaluations: 300, episodes: 60 },
            phase2: Phase2Keys { episodes: 5, converged_episode },
            plan: names(&["a", "b"]),
            plan_expected_time_s: Some(20.0),
            allowed_tight: Vec::new(),
            fewest_tight: None,
            first_plan: names(&["b", "a"]),
            first_plan_expected_time_s: Some(22.0),
            first_plan_true_time_s: Some(22.0),
            improvement_over_first_pct: Some(9.1),
            optimal_time_s: Some(20.0),
            optimal_plan: Some(names(&["a", "b"])),
            plan_true_time_s: Some(20.0),
            regret_pct: Some(0.0),
            optimal_allowed_time_s: Some(20.0),
            regret_allowed_pct: Some(0.0),
            plan_waited_s: None,
            ignoring_arrivals_waited_s: None,
            ignoring_arrivals_time_s: None,
            supply_changes: Vec::new(),
            measured_arrivals: Vec::new(),
            assumed_arrivals: Vec::new(),
            random_arrivals: None,
            flagged_pairs: 0,
            demonstrated: Demonstrated {
                order: names(&["b", "a"]),
                feasible: first_failure.is_none(),
                first_failure,
                why: first_failure.map(|_| "a (collision): finger against peg".into()),
            },
            infeasible_executed: 0,
            dead_ends_entered: None,
            empty_episodes: 0,
            optimum_proven: None,
            optimum_gap_pct: None,
            plan_lower_bound_s: None,
            plan_proven: None,
            sim_restarts: 0,
            role_restarts: 0,
            evaluations_recorded_twice: 0,
            samples_recorded_twice: 0,
            samples_rejected: 0,
            simulation_errors: Vec::new(),
            protective_stops: Vec::new(),
            planner_end: "phase2 done".into(),
            wall_s: 1.0,
        }
    }

    #[test]
    fn the_text_counts_from_one_and_says_not_yet_instead_of_none() {
        let t = text(&report(Some(1), Some(1)));
        assert!(t.contains("demonstrated order b > a: fails at step 2 (a (collision)"), "{t}");
        assert!(t.contains("converged at episode 1\n"), "{t}");
        assert!(t.contains("9.1 % faster than the first episode's plan (true times: 20.00 s against 22.00 s)"), "{t}");
        assert!(!t.contains("Some(") && !t.contains("None"), "{t}");

        let t = text(&report(None, None));
        assert!(t.contains("demonstrated order b > a: feasible"), "{t}");
        assert!(t.contains("converged: not yet\n"), "{t}");
        assert!(t.contains("dead ends entered: -;"), "{t}");
    }
}
