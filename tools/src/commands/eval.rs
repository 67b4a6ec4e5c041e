//! `twinplan eval`: ask the digital twin about one skill, one transit, or a sequence.

use std::time::Instant;

use anyhow::anyhow;
use serde::Serialize;

use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
use twin_sim::{Clearance, Evaluation, Twin};

use super::{load_cell, part_list};
use crate::Outcome as CommandOutcome;
use crate::cli::{EvalArgs, Global};
use crate::exit::Failure;
use crate::output::emit;

/// Where a moving piece came closest to something it must not touch, as `eval` and `feasibility` print it.
#[derive(Debug, Clone, Serialize)]
pub(super) struct ClearanceReport {
    /// Metres.
    pub distance: f64,
    pub pair: [String; 2],
    pub segment: Option<usize>,
    pub segment_label: Option<String>,
    pub waypoint: Option<usize>,
    /// In words: "on segment 3 (descend)".
    pub place: String,
}

impl ClearanceReport {
    pub(super) fn of(c: &Clearance) -> ClearanceReport {
        ClearanceReport {
            distance: c.distance,
            pair: c.pair.clone(),
            segment: c.segment,
            segment_label: c.segment_label.clone(),
            waypoint: c.waypoint,
            place: c.place(),
        }
    }

    /// "0.42 mm, finger_left from shaft on segment 5 (descend)".
    pub(super) fn words(&self) -> String {
        format!("{:.2} mm, {} from {} {}", self.distance * 1000.0, self.pair[0], self.pair[1], self.place)
    }
}

#[derive(Debug, Serialize)]
struct SingleReport {
    skill: String,
    from: Option<String>,
    assembled: Vec<String>,
    outcome: Outcome,
    evidence: Evidence,
    /// The closest pass measured, when one came within `clearance_horizon_m`.
    clearance: Option<ClearanceReport>,
    clearance_margin_m: f64,
    clearance_horizon_m: f64,
    sim_time_s: f64,
    wall_ms: f64,
    /// A skill's evaluation in each of the cell's perturbed copies (`[uncertainty]`), whatever the nominal
    /// answer; empty without an uncertainty and for a transit.
    samples: Vec<SampleReport>,
}

/// One perturbed copy's answer.
#[derive(Debug, Serialize)]
struct SampleReport {
    /// From 1, as the evidence counts them.
    sample: u32,
    /// The skill's part's offset, in words.
    offset: String,
    outcome: Outcome,
    evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct Step {
    skill: String,
    assembled: Vec<String>,
    /// The transit from the previous skill's end (or home) to this skill's start.
    transit: StepPart,
    outcome: Outcome,
    evidence: Evidence,
    clearance: Option<ClearanceReport>,
    sim_time_s: f64,
}

#[derive(Debug, Serialize)]
struct StepPart {
    outcome: Outcome,
    evidence: Evidence,
    clearance: Option<ClearanceReport>,
}

/// One closest pass of a sequence: the skill's (or its transit's), in the list sorted closest first.
#[derive(Debug, Serialize)]
struct Closest {
    /// The 0-based index in `steps`.
    step: usize,
    skill: String,
    transit: bool,
    clearance: ClearanceReport,
}

#[derive(Debug, Serialize)]
struct SequenceReport {
    sequence: Vec<String>,
    steps: Vec<Step>,
    first_failure: Option<usize>,
    /// Every measured closest pass of the steps, the closest first: the skills a worker must place most exactly.
    closest: Vec<Closest>,
    clearance_margin_m: f64,
    clearance_horizon_m: f64,
    sim_time_s: f64,
    wall_ms: f64,
}

/// The margin and the horizon, in words, with what was measured under the horizon.
fn clearance_heading(margin: f64, horizon: f64) -> String {
    let margin = if margin > 0.0 { format!("margin {:.2} mm", margin * 1000.0) } else { "no margin".to_string() };
    format!("clearance ({margin}; passes under {:.2} mm are measured)", horizon * 1000.0)
}

pub fn run(global: &Global, args: &EvalArgs) -> CommandOutcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    // A worker sees how close each skill passes, with or without a margin (docs/commands.md, `eval`).
    let twin = Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?.reporting_clearance();
    let (margin, horizon) = (cell.tolerances.clearance, twin.clearance_horizon());
    let names = |state: AssemblyState| state.parts().map(|id| cell.part(id).name.clone()).collect::<Vec<_>>();

    if let Some(sequence) = &args.sequence {
        let order = if sequence == "demonstrated" {
            cell.demonstrated_order.clone()
        } else {
            part_list(cell, sequence, "--sequence")?
        };
        let started = Instant::now();
        let mut state = AssemblyState::EMPTY;
        let mut previous: Option<PartId> = None;
        let mut steps = Vec::new();
        let mut first_failure = None;
        let mut total = 0.0;
        for (i, &id) in order.iter().enumerate() {
            let transit = twin.evaluate_transit(state, previous, id);
            let skill = if transit.outcome.is_success() { twin.evaluate_skill(state, id) } else { transit.clone() };
            total += transit.sim_time_s + if transit.outcome.is_success() { skill.sim_time_s } else { 0.0 };
            let skill_clearance =
                if transit.outcome.is_success() { skill.clearance.as_ref().map(ClearanceReport::of) } else { None };
            steps.push(Step {
                skill: cell.part(id).name.clone(),
                assembled: names(state),
                transit: StepPart {
                    outcome: transit.outcome,
                    evidence: transit.evidence,
                    clearance: transit.clearance.as_ref().map(ClearanceReport::of),
                },
                outcome: skill.outcome,
                evidence: skill.evidence,
                clearance: skill_clearance,
                sim_time_s: skill.sim_time_s,
            });
            if !skill.outcome.is_success() {
                first_failure = Some(i);
                break;
            }
            state = state.with(id);
            previous = Some(id);
        }
        let mut closest: Vec<Closest> = steps
            .iter()
            .enumerate()
            .flat_map(|(i, step)| {
                let of = move |transit: bool, c: &Option<ClearanceReport>| {
                    c.clone().map(|clearance| Closest { step: i, skill: step.skill.clone(), transit, clearance })
                };
                [of(true, &step.transit.clearance), of(false, &step.clearance)].into_iter().flatten()
            })
            .collect();
        // Closest first; equal distances in the order they ran.
        closest.sort_by(|a, b| a.clearance.distance.total_cmp(&b.clearance.distance));
        let report = SequenceReport {
            sequence: order.iter().map(|&id| cell.part(id).name.clone()).collect(),
            steps,
            first_failure,
            closest,
            clearance_margin_m: margin,
            clearance_horizon_m: horizon,
            sim_time_s: total,
            wall_ms: started.elapsed().as_secs_f64() * 1000.0,
        };
        emit(global, &report, |r| {
            println!("sequence {}", r.sequence.join(planner_daemon::PLAN_SEPARATOR));
            for (i, step) in r.steps.iter().enumerate() {
                let detail =
                    if step.outcome.is_success() { String::new() } else { format!(": {}", step.evidence.message) };
                // People count steps from 1; `first_failure` in the JSON document is the 0-based index in `steps`.
                println!("  {}. {:<18} {}{detail}", i + 1, step.skill, step.outcome);
            }
            match r.first_failure {
                Some(i) => println!("fails at step {} ({})", i + 1, r.steps[i].skill),
                None => println!("feasible: {:.2} s simulated", r.sim_time_s),
            }
            println!("{}, closest first:", clearance_heading(r.clearance_margin_m, r.clearance_horizon_m));
            if r.closest.is_empty() {
                println!("  no step passes that close");
            }
            for c in &r.closest {
                let what = if c.transit { format!("transit to {}", c.skill) } else { c.skill.clone() };
                println!("  {}. {what:<18} {}", c.step + 1, c.clearance.words());
            }
        })?;
        return match report.first_failure {
            Some(i) => Err(Failure::shown(Failure::Failed(anyhow!(
                "the sequence fails at step {} ({})",
                i + 1,
                report.steps[i].skill
            )))),
            None => Ok(()),
        };
    }

    let Some(skill_name) = &args.skill else {
        return Err(Failure::BadInput(anyhow!("give --skill or --sequence")));
    };
    let skill = single(cell, skill_name, "--skill")?;
    let assembled = part_list(cell, args.assembled.as_deref().unwrap_or(""), "--assembled")?;
    let state = assembled.iter().fold(AssemblyState::EMPTY, |s, &id| s.with(id));
    let from = args.from.as_deref().map(|f| single(cell, f, "--from")).transpose()?;
    let started = Instant::now();
    let evaluation: Evaluation = match from {
        Some(from) => twin.evaluate_transit(state, Some(from), skill),
        None => twin.evaluate_skill(state, skill),
    };
    let wall_ms = started.elapsed().as_secs_f64() * 1000.0;
    let samples = match from {
        Some(_) => Vec::new(),
        None => twin
            .sample_evaluations(state, skill)
            .into_iter()
            .map(|s| SampleReport {
                sample: s.index + 1,
                offset: s.offset,
                outcome: s.evaluation.outcome,
                evidence: s.evaluation.evidence,
            })
            .collect(),
    };
    let report = SingleReport {
        skill: skill_name.clone(),
        from: args.from.clone(),
        assembled: names(state),
        outcome: evaluation.outcome,
        evidence: evaluation.evidence,
        clearance: evaluation.clearance.as_ref().map(ClearanceReport::of),
        clearance_margin_m: margin,
        clearance_horizon_m: horizon,
        sim_time_s: evaluation.sim_time_s,
        wall_ms,
        samples,
    };
    emit(global, &report, |r| {
        let what = match &r.from {
            Some(from) => format!("transit {from} -> {}", r.skill),
            None => r.skill.clone(),
        };
        let state = if r.assembled.is_empty() { "nothing".to_string() } else { r.assembled.join(", ") };
        println!("{what} with {state} assembled: {}", r.outcome);
        if !r.outcome.is_success() {
            println!("  {}", r.evidence.message);
        }
        let closest = r.clearance.as_ref().map_or("nothing passes that close".to_string(), ClearanceReport::words);
        println!("  {}: {closest}", clearance_heading(r.clearance_margin_m, r.clearance_horizon_m));
        println!("  {:.3} s simulated in {:.1} ms", r.sim_time_s, r.wall_ms);
        if !r.samples.is_empty() {
            let samples = &r.samples;
            let failed: Vec<&SampleReport> = samples.iter().filter(|s| !s.outcome.is_success()).collect();
            println!("  under placement error: {} of {} samples failed", failed.len(), samples.len());
            for s in failed {
                println!("    sample {} ({}): {} {}", s.sample, s.offset, s.outcome, s.evidence.message);
            }
        }
    })?;
    if report.outcome.is_success() {
        Ok(())
    } else {
        Err(Failure::shown(Failure::Failed(anyhow!("{} is {}", report.skill, report.outcome))))
    }
}

fn single(cell: &ipc_types::Cell, name: &str, option: &str) -> Result<PartId, Failure> {
    match part_list(cell, name, option)?.as_slice() {
        [one] => Ok(*one),
        _ => Err(Failure::BadInput(anyhow!("{option} takes exactly one skill name, got {name:?}"))),
    }
}
