//! `twinplan check`: validate a cell and summarise what it describes.

use serde::Serialize;

use ipc_types::cell::Shape;

use super::load_cell;
use crate::Outcome;
use crate::cli::Global;
use crate::output::emit;

#[derive(Debug, Serialize)]
struct CheckReport {
    cell: String,
    source: String,
    description: String,
    fingerprint: String,
    fingerprint_full: String,
    motion_fingerprint: String,
    motion_fingerprint_full: String,
    parts: Vec<PartSummary>,
    fixtures: Vec<String>,
    skills: Vec<SkillSummary>,
    demonstrated_order: Vec<String>,
    warnings: Vec<String>,
}

#[derive(Debug, Serialize)]
struct PartSummary {
    id: usize,
    name: String,
    mass: f64,
    shape: &'static str,
}

#[derive(Debug, Serialize)]
struct SkillSummary {
    part: String,
    waypoints: usize,
    grasp: usize,
    release: usize,
    /// The parts that can change the skill's outcome (its own among them), from geometry; null when the twin
    /// cannot be built from the cell's shapes.
    interaction_set: Option<Vec<String>>,
}

pub fn run(global: &Global) -> Outcome {
    let (loaded, source) = load_cell(global)?;
    let cell = &loaded.cell;
    let name_of = |id: ipc_types::PartId| cell.part(id).name.clone();
    // Geometry only, no evaluation: check stays instant; `feasibility` reads the rules off the evaluated keys.
    let twin = twin_sim::Twin::new(cell).ok();
    let set_of =
        |id: ipc_types::PartId| twin.as_ref().map(|t| t.locality().skill_set(id).parts().map(name_of).collect());
    let report = CheckReport {
        cell: cell.name.clone(),
        source,
        description: cell.description.clone(),
        fingerprint: cell.fingerprint.hex16(),
        fingerprint_full: cell.fingerprint.full(),
        motion_fingerprint: cell.motion_fingerprint.hex16(),
        motion_fingerprint_full: cell.motion_fingerprint.full(),
        parts: cell
            .parts
            .iter()
            .enumerate()
            .map(|(id, p)| PartSummary {
                id,
                name: p.name.clone(),
                mass: p.mass,
                shape: match p.shape {
                    Shape::Primitive(_) => "primitive",
                    Shape::Compound(_) => "compound",
                    Shape::Mesh(_) => "mesh",
                },
            })
            .collect(),
        fixtures: cell.fixtures.iter().map(|f| f.name.clone()).collect(),
        skills: cell
            .skills
            .iter()
            .map(|s| SkillSummary {
                part: name_of(s.part),
                waypoints: s.waypoints.len(),
                grasp: s.grasp,
                release: s.release,
                interaction_set: set_of(s.part),
            })
            .collect(),
        demonstrated_order: cell.demonstrated_order.iter().map(|&id| name_of(id)).collect(),
        warnings: loaded.warnings.iter().map(ToString::to_string).collect(),
    };
    emit(global, &report, |r| {
        println!("cell {} ({}): {}", r.cell, r.source, r.description);
        println!("  fingerprint {}  motion fingerprint {}", r.fingerprint, r.motion_fingerprint);
        println!("  {} parts, {} fixtures, {} skills", r.parts.len(), r.fixtures.len(), r.skills.len());
        for (part, skill) in r.parts.iter().zip(&r.skills) {
            println!(
                "  {:>2} {:<18} {:>6.3} kg  {:<9}  skill: {} waypoints, grasp at {}, release at {}",
                part.id, part.name, part.mass, part.shape, skill.waypoints, skill.grasp, skill.release
            );
        }
        for skill in &r.skills {
            if let Some(set) = &skill.interaction_set {
                println!("  {} can be changed by {}", skill.part, set.join(", "));
            }
        }
        println!("  demonstrated order: {}", r.demonstrated_order.join(", "));
        for w in &r.warnings {
            println!("  warning: {w}");
        }
    })
}
