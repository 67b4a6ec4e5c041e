//! `twinplan teach`: programming by demonstration. The operator guides the robot by hand and presses Enter at each
//! waypoint; each mark reads the tool pose and the gripper output from the controller (through the same adapter
//! the bridge uses) and, at the end, the skill is printed in cell-file syntax, ready to paste into the cell file.
//!
//! The conversation is on stderr and stdin, so that stdout holds only the `[[skills]]` block (or, with
//! `--format json`, one document). Exit status 2 for an unknown part or a demonstration that ends with fewer than
//! the two waypoints a skill needs, 3 when the controller cannot be reached. A skill the cell loader would refuse
//! (no grasp, say) is still printed, with the loader's findings as warnings.

use std::io::BufRead;
use std::path::Path;

use anyhow::anyhow;
use ipc_types::cell::builtin::CRANFIELD_TOML;
use ipc_types::cell::{CellError, CellFiles, Directory, Embedded, GripperAction, Motion};
use robot_bridge::controller::{Controller, Observation};
use robot_bridge::state::Backoff;
use robot_bridge::teach::{Recorder, TaughtWaypoint, TeachError, load_with};
use robot_bridge::ur::adapter::UrController;
use serde::Serialize;

use super::exec_skill::{controller_failure, parse_address};
use super::{load_cell, part_list};
use crate::Outcome;
use crate::cli::{Global, TeachArgs};
use crate::exit::Failure;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct Report {
    controller: String,
    part: String,
    /// The `[[skills]]` block, as printed without `--format json`.
    skill_toml: String,
    waypoints: Vec<TaughtWaypoint>,
    /// Whether the cell loads with this skill in place of the part's.
    loads: bool,
    /// What the cell loader says about the cell with this skill in place of the part's: why it does not load, or
    /// the warnings the skill adds (a waypoint out of reach).
    findings: Vec<String>,
}

/// What the operator typed on one line.
enum Input {
    Record,
    Undo,
    Done,
    Unknown(String),
}

fn input(line: &str) -> Input {
    match line.trim() {
        "" => Input::Record,
        "undo" | "u" => Input::Undo,
        "done" | "q" => Input::Done,
        other => Input::Unknown(other.to_string()),
    }
}

pub fn run(global: &Global, args: &TeachArgs) -> Outcome {
    let (loaded, origin) = load_cell(global)?;
    let cell = loaded.cell;
    let address = parse_address(&args.controller.address)?;
    let part = match part_list(&cell, &args.part, "--part")?.as_slice() {
        [k] => *k,
        _ => return Err(Failure::BadInput(anyhow!("--part {:?}: name exactly one part", args.part))),
    };
    let name = cell.part(part).name.clone();
    let robot = &cell.robot;
    let motion = Motion {
        speed: args.speed.unwrap_or(robot.transit_speed),
        acceleration: args.acceleration.unwrap_or(robot.transit_acceleration),
    };
    let mut recorder = Recorder::new(&name, motion).map_err(|e| match e {
        TeachError::BadMotion { what, .. } => Failure::BadInput(anyhow!("--{what}: {e}")),
        e => Failure::Internal(anyhow!(e)),
    })?;
    // The cell text the taught skill is checked in, read now: the file could change while the operator works.
    let (cell_text, files): (String, Box<dyn CellFiles>) = match &global.cell {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|source| Failure::from(CellError::Read { path: path.clone(), source }))?;
            (text, Box::new(Directory(path.parent().map(Path::to_path_buf).unwrap_or_default())))
        }
        None => (CRANFIELD_TOML.to_string(), Box::new(Embedded(&[]))),
    };

    let tool_point = cell.gripper.tool_point.translation.vector;
    let (max_speed, max_acceleration) = (robot.max_tool_speed, robot.max_tool_acceleration);
    let cell_name = cell.name.clone();
    let mut controller = UrController::new(address.clone(), cell, Backoff::default());
    controller.connect().map_err(controller_failure)?;
    let now = controller.observe().map_err(controller_failure)?;

    eprintln!("teaching the skill of {name} (cell {cell_name}) on {address}");
    eprintln!("  Guide the robot by hand (freedrive on the teach pendant) and work the gripper there. Then:");
    eprintln!("    Enter          records the tool pose and the gripper as the next waypoint");
    eprintln!("    undo, Enter    drops the last waypoint");
    eprintln!(
        "    done, Enter    (or q) finishes and prints the skill on stdout; so does the end of the input (Ctrl-D)"
    );
    eprintln!(
        "  Every move after the first waypoint gets speed {} m/s and acceleration {} m/s² (--speed, \
         --acceleration).",
        motion.speed, motion.acceleration
    );
    eprintln!(
        "  The poses are the controller's TCP: it must be the gripper's tool point, at [{}, {}, {}] m in the flange.",
        tool_point.x, tool_point.y, tool_point.z
    );
    if motion.speed > max_speed || motion.acceleration > max_acceleration {
        eprintln!(
            "warning: the robot's limits are {max_speed} m/s and {max_acceleration} m/s²: the controller, the \
             timing model and the twin clamp the demonstrated moves to them"
        );
    }
    eprintln!("now: {}", describe_tool(&now));

    let mut lines = std::io::stdin().lock();
    let mut buf = Vec::new();
    loop {
        buf.clear();
        match lines.read_until(b'\n', &mut buf) {
            Ok(0) => break,
            Ok(_) => {}
            // The demonstration so far is worth more than the broken input: it ends as at the end of the input.
            Err(e) => {
                eprintln!("warning: reading the input failed ({e}): finishing with the waypoints recorded");
                break;
            }
        }
        match input(&String::from_utf8_lossy(&buf)) {
            Input::Record => record(&mut controller, &mut recorder),
            Input::Undo => match recorder.waypoints().last().map(|w| w.label.clone()) {
                Some(label) => {
                    recorder.undo();
                    eprintln!("waypoint {label} dropped; {} left", recorder.waypoints().len());
                }
                None => eprintln!("no waypoint to drop"),
            },
            Input::Done => break,
            Input::Unknown(text) => eprintln!(
                "{text:?} is not an instruction: press Enter to record a waypoint, type undo to drop the last one, \
                 done to finish"
            ),
        }
    }

    // Too short a demonstration is the operator's input that makes no skill: status 2, with an error document.
    let skill = recorder.finish().map_err(|e| Failure::BadInput(anyhow!(e)))?;
    let previous: Vec<(String, String)> =
        loaded.warnings.iter().map(|d| (d.field.clone(), d.message.clone())).collect();
    let (loads, findings): (bool, Vec<String>) = match load_with(&cell_text, Path::new(&origin), files.as_ref(), &skill)
    {
        Ok(with) => (
            true,
            with.warnings
                .iter()
                .filter(|d| !previous.contains(&(d.field.clone(), d.message.clone())))
                .map(|d| format!("{}: {}", d.field, d.message))
                .collect(),
        ),
        Err(CellError::Invalid { diagnostics }) => {
            (false, diagnostics.iter().map(|d| format!("{}: {}", d.field, d.message)).collect())
        }
        Err(e) => (false, vec![e.to_string()]),
    };
    for f in &findings {
        if loads {
            eprintln!("warning: {f}");
        } else {
            eprintln!("warning: with this skill in place of {name}'s, cell {cell_name} does not load: {f}");
        }
    }
    eprintln!("{} waypoints recorded for {name}", skill.waypoints.len());
    let report = Report {
        controller: address.to_string(),
        part: skill.part.clone(),
        skill_toml: skill.to_toml(),
        waypoints: skill.waypoints,
        loads,
        findings,
    };
    emit(global, &report, |r| print!("{}", r.skill_toml))
}

/// One mark: a fresh observation, recorded. A failure is told and leaves the waypoints as they were, so that a
/// dropped connection (the next mark reconnects) does not cost the demonstration so far.
fn record(controller: &mut UrController, recorder: &mut Recorder) {
    let observation = match controller.observe() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("not recorded: {e}; press Enter to try again");
            return;
        }
    };
    if observation.protective_stopped || observation.emergency_stopped {
        eprintln!("warning: the controller holds a stop");
    }
    if observation.program_running {
        eprintln!("warning: a program is running on the controller: the tool may have been moving");
    }
    let n = recorder.waypoints().len() + 1;
    match recorder.record(&observation) {
        Ok(w) => eprintln!(
            "waypoint {n} recorded: x {:.4} y {:.4} z {:.4} m, rpy [{:.2}, {:.2}, {:.2}] deg, gripper {} \
             (gripper = \"{}\")",
            w.position[0],
            w.position[1],
            w.position[2],
            w.rpy_deg[0],
            w.rpy_deg[1],
            w.rpy_deg[2],
            if w.gripper_closed { "closed" } else { "open" },
            match w.gripper {
                GripperAction::Open => "open",
                GripperAction::Close => "close",
                GripperAction::Keep => "keep",
            }
        ),
        Err(e) => eprintln!("not recorded: {e}"),
    }
}

fn describe_tool(o: &Observation) -> String {
    let t = o.tool.translation.vector;
    format!(
        "tool at x {:.4} y {:.4} z {:.4} m, gripper {}",
        t.x,
        t.y,
        t.z,
        if o.gripper_closed { "closed" } else { "open" }
    )
}
