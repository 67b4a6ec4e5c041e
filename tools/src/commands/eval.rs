//! `twinplan eval`: ask the digital twin about one skill, one transit, or a sequence.

use std::time::Instant;

use anyhow::anyhow;
use serde::Serialize;

use ipc_types::{AssemblyState, Evidence, Outcome, PartId};
use twin_sim::{Evaluation, Twin};

use super::{load_cell, part_list};
use crate::Outcome as CommandOutcome;
use crate::cli::{EvalArgs, Global};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct SingleReport {
    skill: String,
    from: Option<String>,
    assembled: Vec<String>,
    outcome: Outcome,
    evidence: Evidence,
    sim_time_s: f64,
    wall_ms: f64,
}

#[derive(Debug, Serialize)]
struct Step {
    skill: String,
    assembled: Vec<String>,
    /// The transit from the previous skill's end (or home) to this skill's start.
    transit: StepPart,
    outcome: Outcome,
    evidence: Evidence,
    sim_time_s: f64,
}

#[derive(Debug, Serialize)]
struct StepPart {
    outcome: Outcome,
    evidence: Evidence,
}

#[derive(Debug, Serialize)]
struct SequenceReport {
    sequence: Vec<String>,
    steps: Vec<Step>,
    first_failure: Option<usize>,
    sim_time_s: f64,
    wall_ms: f64,
}

pub fn run(global: &Global, args: &EvalArgs) -> CommandOutcome {
    let (loaded, _) = load_cell(global)?;
    let cell = &loaded.cell;
    let twin = Twin::new(cell).map_err(|e| Failure::Internal(e.into()))?;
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
            steps.push(Step {
                skill: cell.part(id).name.clone(),
                assembled: names(state),
                transit: StepPart { outcome: transit.outcome, evidence: transit.evidence },
                outcome: skill.outcome,
                evidence: skill.evidence,
                sim_time_s: skill.sim_time_s,
            });
            if !skill.outcome.is_success() {
                first_failure = Some(i);
                break;
            }
            state = state.with(id);
            previous = Some(id);
        }
        let report = SequenceReport {
            sequence: order.iter().map(|&id| cell.part(id).name.clone()).collect(),
            steps,
            first_failure,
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
    let report = SingleReport {
        skill: skill_name.clone(),
        from: args.from.clone(),
        assembled: names(state),
        outcome: evaluation.outcome,
        evidence: evaluation.evidence,
        sim_time_s: evaluation.sim_time_s,
        wall_ms: started.elapsed().as_secs_f64() * 1000.0,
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
        println!("  {:.3} s simulated in {:.1} ms", r.sim_time_s, r.wall_ms);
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
