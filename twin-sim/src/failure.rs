//! How a walk through a skill or a transit fails: the outcome and the evidence of a collision, of a pass under the
//! clearance margin, of a pose out of reach, of a simulation that could not go on. The skill's walk (`walk.rs`) and
//! the transit's (`transit.rs`) both end here, so that one kind of failure reads the same whichever motion met it.

// A failure is an ordinary answer, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::cell::{Cell, Pose};
use ipc_types::{Evidence, EvidenceKind, Outcome, PartId};
use parry3d_f64::math::Pose3;

use crate::clearance::Clearance;
use crate::geometry::{record, to_glam};
use crate::motion::{ToolPath, label_suffix};
use crate::scene::{Scene, Solid};
use crate::sweep::Hit;

/// A failure on the way through a skill: the outcome and its evidence.
pub(crate) type Failure = (Outcome, Evidence);

/// How much closer than the margin a pass must be to be tight, metres: far below any tolerance a cell can hold, far
/// above the rounding of a distance query.
const CLEARANCE_ROUNDING: f64 = 1e-9;

/// What a failure names: the skill's part, and the segment with its label when a segment met it.
pub(crate) struct Context<'a> {
    pub part: &'a str,
    pub segment: Option<usize>,
    pub label: Option<&'a str>,
}

/// A skill the cell has, or the error a request for another one is.
pub(crate) fn known(cell: &Cell, id: PartId) -> Result<(), Failure> {
    if id.index() < cell.parts.len() {
        Ok(())
    } else {
        Err(simulation_error(format!("the cell has no skill {}", id.0)))
    }
}

/// A pose within the robot's reach, or an `out_of_reach` failure naming it as `what`.
pub(crate) fn reach(cell: &Cell, pose: &Pose, waypoint: Option<usize>, what: &str) -> Result<(), Failure> {
    let robot = &cell.robot;
    let distance = (pose.translation.vector - robot.base.translation.vector).norm();
    if distance <= robot.reach {
        return Ok(());
    }
    let mut e = Evidence::new(
        EvidenceKind::OutOfReach,
        format!("{what} is {distance:.3} m from the robot base, beyond its reach of {:.3} m", robot.reach),
    );
    e.waypoint = waypoint;
    e.gripper_pose = Some(record(&to_glam(pose)));
    Err((Outcome::WaypointTimeout, e))
}

/// Keeps `found` if it is the closest so far, and fails the evaluation as `tight` when it is under the cell's
/// margin; `at` is the fraction of `path` where it is.
#[allow(clippy::too_many_arguments)]
pub(crate) fn judge(
    margin: f64,
    found: Clearance,
    closest: &mut Option<Clearance>,
    context: &Context<'_>,
    path: &ToolPath,
    at: f64,
    opening: f64,
    grip: Option<&Pose3>,
) -> Result<(), Failure> {
    // A pass designed at the margin (fingertips stopping 2 mm over the bench for a 2 mm margin) is measured a
    // few ulps either side of it: only a pass closer by more than rounding is tight.
    if found.distance < margin - CLEARANCE_ROUNDING {
        let [mover, solid] = &found.pair;
        let mut e = Evidence::new(
            EvidenceKind::Clearance,
            format!(
                "{}: {mover} passes {:.2} mm from {solid} {}; margin {:.2} mm",
                context.part,
                found.distance * 1000.0,
                found.place(),
                margin * 1000.0
            ),
        );
        e.pair = Some(found.pair.clone());
        e.segment = found.segment;
        e.segment_label = found.segment_label.clone();
        e.waypoint = found.waypoint;
        e.clearance = Some(found.distance);
        e.gripper_pose = Some(record(&path.at(at)));
        e.gripper_opening = Some(opening);
        if let Some(grip) = grip {
            e.part_pose = Some(record(&(path.at(at) * *grip)));
        }
        *closest = Some(found);
        return Err((Outcome::Tight, e));
    }
    if closest.as_ref().is_none_or(|c| found.distance < c.distance) {
        *closest = Some(found);
    }
    Ok(())
}

pub(crate) fn collision(
    context: &Context<'_>,
    hit: &Hit,
    scene: &Scene,
    path: &ToolPath,
    opening: f64,
    grip: Option<&Pose3>,
) -> Failure {
    let solid = &scene.solids[hit.solid];
    let who = if hit.mover == context.part { context.part.to_string() } else { hit.mover.clone() };
    let segment = context.segment.map_or(String::new(), |s| format!(" on segment {s}{}", label_suffix(context.label)));
    let mut e = Evidence::new(
        EvidenceKind::Contact,
        format!("{}: {who} hits {}{segment}, {:.1} mm deep", context.part, solid.name, hit.depth * 1000.0),
    );
    fill_hit(&mut e, hit, solid, path, opening);
    e.segment = context.segment;
    e.segment_label = context.label.map(str::to_string);
    if let Some(grip) = grip {
        e.part_pose = Some(record(&(path.at(hit.exceeded_at) * *grip)));
    }
    (Outcome::Collision, e)
}

pub(crate) fn fill_hit(e: &mut Evidence, hit: &Hit, solid: &Solid, path: &ToolPath, opening: f64) {
    e.pair = Some([hit.mover.clone(), solid.name.clone()]);
    e.time_of_impact = Some(hit.time_of_impact);
    e.depth = Some(hit.depth);
    e.gripper_pose = Some(record(&path.at(hit.exceeded_at)));
    e.gripper_opening = Some(opening);
}

pub(crate) fn already_assembled(name: &str) -> Failure {
    (Outcome::PreconditionFailed, Evidence::new(EvidenceKind::AlreadyAssembled, format!("{name} is already assembled")))
}

pub(crate) fn simulation_error(why: String) -> Failure {
    (Outcome::Error, Evidence::new(EvidenceKind::SimulationError, why))
}
