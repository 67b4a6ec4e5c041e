//! `twinplan exec-skill`: one skill on a controller, for integrators checking it. Goes through the same adapter
//! the bridge uses; exit status 1 when the skill ran and failed, 3 when the controller cannot be reached, 4 when it
//! holds a stop or runs another program.

use anyhow::anyhow;
use ipc_types::ExecOutcome;
use robot_bridge::controller::{Controller, ControllerError, Execution};
use robot_bridge::state::{Backoff, Motion};
use robot_bridge::ur::adapter::UrController;
use serde::Serialize;
use ur_proto::ControllerAddress;
use ur_proto::skill_program::ur_pose;

use super::{load_cell, part_list};
use crate::Outcome;
use crate::cli::{ExecSkillArgs, Global};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct Report {
    controller: String,
    skill: String,
    outcome: ExecOutcome,
    /// Controller-clock seconds between the program's start and stop edges.
    duration_s: f64,
    start_s: f64,
    end_s: f64,
    /// x, y, z (metres) and rotation vector (radians) of the tool point in the cell's world frame.
    final_pose: Option<[f64; 6]>,
    detail: String,
    home_first: Option<HomeReport>,
}

#[derive(Debug, Serialize)]
struct HomeReport {
    outcome: ExecOutcome,
    duration_s: f64,
}

/// What a controller error means for the exit status.
pub fn controller_failure(e: ControllerError) -> Failure {
    match e {
        ControllerError::Unreachable { .. } | ControllerError::Lost { .. } => Failure::Unreachable(anyhow!(e)),
        ControllerError::NotAllowed(_) | ControllerError::Busy { .. } => Failure::Refused(anyhow!(e)),
        ControllerError::Recovery { .. } => Failure::Failed(anyhow!(e)),
    }
}

pub fn parse_address(text: &str) -> Result<ControllerAddress, Failure> {
    text.parse().map_err(|e| Failure::BadInput(anyhow!("--controller {text:?}: {e}")))
}

pub fn run(global: &Global, args: &ExecSkillArgs) -> Outcome {
    let (loaded, _) = load_cell(global)?;
    let cell = loaded.cell;
    let address = parse_address(&args.controller.address)?;
    let skill = match part_list(&cell, &args.skill, "--skill")?.as_slice() {
        [k] => *k,
        _ => return Err(Failure::BadInput(anyhow!("--skill {:?}: name exactly one part", args.skill))),
    };
    let name = cell.part(skill).name.clone();
    let mut controller = UrController::new(address.clone(), cell, Backoff::default());
    // A controller that holds a stop leaves the adapter faulted, and it refuses to send anything (status 4).
    controller.connect().map_err(controller_failure)?;
    // The tag only has to be unique on this controller for as long as its messages are read.
    let tag = std::process::id().into();
    let home_first = if args.home {
        let home = controller.execute(Motion::Home, tag).map_err(controller_failure)?;
        if !home.outcome.is_completed() {
            return Err(Failure::Failed(anyhow!("the move home ended {}: {}", home.outcome, home.detail)));
        }
        Some(HomeReport { outcome: home.outcome, duration_s: home.duration_s() })
    } else {
        None
    };
    let run: Execution = controller.execute(Motion::Skill(skill), tag).map_err(controller_failure)?;
    let report = Report {
        controller: address.to_string(),
        skill: name,
        outcome: run.outcome,
        duration_s: run.duration_s(),
        start_s: run.start_s,
        end_s: run.end_s,
        final_pose: run.final_pose.as_ref().map(ur_pose),
        detail: run.detail.clone(),
        home_first,
    };
    emit(global, &report, |r| {
        println!("skill {} on {}: {}", r.skill, r.controller, r.outcome);
        if r.outcome.is_completed() {
            println!("  duration {:.3} s of controller time ({:.3} .. {:.3})", r.duration_s, r.start_s, r.end_s);
            if !r.detail.is_empty() {
                println!("  the time is not to be trusted: {}", r.detail);
            }
        } else {
            println!("  {}", r.detail);
        }
        if let Some(p) = r.final_pose {
            println!(
                "  tool at x {:.4} y {:.4} z {:.4} m, rotation vector [{:.4}, {:.4}, {:.4}]",
                p[0], p[1], p[2], p[3], p[4], p[5]
            );
        }
    })?;
    if run.outcome.is_completed() && run.detail.is_empty() {
        Ok(())
    } else if run.outcome.is_completed() {
        // The skill ran, but no time was measured: the job of this command was not done.
        Err(Failure::shown(Failure::Failed(anyhow!(
            "skill {} completed, its time unknown: {}",
            report.skill,
            run.detail
        ))))
    } else {
        Err(Failure::shown(Failure::Failed(anyhow!("skill {} ended {}: {}", report.skill, run.outcome, run.detail))))
    }
}
