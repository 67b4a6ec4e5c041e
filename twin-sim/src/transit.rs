//! One transit's walk: the straight move from the end of one skill (or from home) to the start of the next, with
//! the fingers open and nothing held, swept and measured against the scene of its interaction set.

// A failed transit is an ordinary answer, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::trajectory::Trapezoid;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};

use crate::clearance::{Clearance, nearest};
use crate::failure::{Context, Failure, already_assembled, fill_hit, judge, known, reach, simulation_error};
use crate::geometry::to_glam;
use crate::motion::{ToolPath, transit_ends};
use crate::scene::Scene;
use crate::shapes::Shapes;
use crate::sweep::sweep;

/// Walks the transit from `from` (or home) to `to` in `state`, in the scene of `members`; the simulated time and
/// the closest pass measured under `horizon` are the caller's, whatever the answer.
#[allow(clippy::too_many_arguments)]
pub(crate) fn walk_transit(
    shapes: &Shapes<'_>,
    horizon: f64,
    state: AssemblyState,
    from: Option<PartId>,
    to: PartId,
    members: AssemblyState,
    sim_time: &mut f64,
    closest: &mut Option<Clearance>,
) -> Result<(), Failure> {
    let cell = shapes.cell();
    known(cell, to)?;
    if let Some(from) = from {
        known(cell, from)?;
        if !state.contains(from) {
            let why = format!(
                "the transit after {} needs {} assembled, and it is not in this state",
                cell.part(from).name,
                cell.part(from).name
            );
            return Err((Outcome::PreconditionFailed, Evidence::new(EvidenceKind::PreviousNotAssembled, why)));
        }
    }
    if state.contains(to) {
        return Err(already_assembled(&cell.part(to).name));
    }
    let (start, end) = transit_ends(cell, from, to);
    let robot = &cell.robot;
    let path = ToolPath::new(to_glam(&start), to_glam(&end));
    let profile = Trapezoid::new(path.length(), robot.transit_speed, robot.transit_acceleration);
    let from_name = from.map_or("home".to_string(), |f| format!("the end of {}", cell.part(f).name));
    let label = format!("transit from {from_name} to {}", cell.part(to).name);
    for (pose, what) in [(&start, "start"), (&end, "end")] {
        reach(cell, pose, None, &format!("the {what} of the {label}"))?;
    }
    if profile.duration() > cell.limits.segment_time {
        let mut e = Evidence::new(
            EvidenceKind::SegmentTooSlow,
            format!(
                "the {label} takes {:.2} s, longer than the limit of {:.2} s",
                profile.duration(),
                cell.limits.segment_time
            ),
        );
        e.segment_label = Some(label);
        return Err((Outcome::WaypointTimeout, e));
    }
    let scene =
        Scene::build(cell, shapes.initials(), shapes.placeds(), state, None, members).map_err(simulation_error)?;
    let movers = shapes.gripper_movers(&path, cell.gripper.open_width);
    if let Some(hit) = sweep(&movers, &scene, &|_, _| false, cell.tolerances.penetration).map_err(simulation_error)? {
        let solid = &scene.solids[hit.solid];
        let mut e = Evidence::new(
            EvidenceKind::Contact,
            format!(
                "{}: {} hits {} on the {label}, {:.1} mm deep",
                cell.part(to).name,
                hit.mover,
                solid.name,
                hit.depth * 1000.0
            ),
        );
        fill_hit(&mut e, &hit, solid, &path, cell.gripper.open_width);
        e.segment_label = Some(label);
        return Err((Outcome::Collision, e));
    }
    let near = nearest(&movers, &scene, &|_, _| false, horizon).map_err(simulation_error)?;
    if let Some(near) = near {
        let solid = &scene.solids[near.solid];
        let found = Clearance {
            distance: near.distance,
            pair: [near.mover.clone(), solid.name.clone()],
            segment: None,
            segment_label: Some(label),
            waypoint: None,
        };
        let context = Context { part: &cell.part(to).name, segment: None, label: None };
        let margin = cell.tolerances.margin_of(to);
        judge(margin, found, closest, &context, &path, near.at, cell.gripper.open_width, None)?;
    }
    *sim_time = profile.duration();
    Ok(())
}
