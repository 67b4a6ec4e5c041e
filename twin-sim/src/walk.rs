//! One skill's walk through one state, along its demonstrated waypoints in time order, stopping at the first
//! failure: preconditions, reach and segment times, then each segment swept (gripper, and the carried part once
//! grasped), the fingers' closing and opening strokes swept at their waypoints, the grasp checked geometrically, the
//! release segment and the settling simulated with dynamics, the rest pose compared with the goal, and the retreat
//! swept against the part where it came to rest. With a clearance margin, every motion is also measured
//! (`clearance.rs`) and a piece passing closer than the margin to what it must not touch ends the walk as `tight`.

// A failed skill is an ordinary answer here, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::cell::{Cell, Part, Skill};
use ipc_types::trajectory::Trapezoid;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};
use parry3d_f64::math::{Pose3, Vector};
use parry3d_f64::query::{self, ShapeCastOptions};

use crate::clearance::{Clearance, Near, nearest};
use crate::dynamics::{Placement, Unsettled, insert_and_settle};
use crate::failure::{Context, Failure, already_assembled, collision, judge, known, reach, simulation_error};
use crate::geometry::{angle_error, record, to_glam};
use crate::guard::Stage;
use crate::motion::{SIDES, ToolPath, finger_stroke, label_suffix};
use crate::scene::{Owner, Scene, Solid};
use crate::shapes::Shapes;
use crate::sweep::{Mover, sweep};

/// Which parts an evaluation's scene holds, and the box the handled part must stay in while it settles.
pub(crate) struct Scope {
    pub members: AssemblyState,
    pub settling: Option<parry3d_f64::bounding_volume::Aabb>,
}

/// How a skill's walk ended early: a failure, or the part leaving its settling box (only with a scope that has one).
// A failure is the ordinary answer, carried by value like everywhere in the walks.
#[allow(clippy::large_enum_variant)]
pub(crate) enum Stop {
    Failed(Failure),
    LeftRegion,
}

impl From<Failure> for Stop {
    fn from(failure: Failure) -> Stop {
        Stop::Failed(failure)
    }
}

/// Walks skill `id` from `state` in `scope`, a phase at a time; the simulated time, the stage and the closest pass
/// measured under `horizon` are the caller's, whatever the answer.
#[allow(clippy::too_many_arguments)]
pub(crate) fn walk_skill(
    shapes: &Shapes<'_>,
    horizon: f64,
    state: AssemblyState,
    id: PartId,
    scope: &Scope,
    sim_time: &mut f64,
    stage: &std::cell::Cell<Stage>,
    closest: &std::cell::RefCell<Option<Clearance>>,
) -> Result<(), Stop> {
    let mut walk = SkillWalk::start(shapes, horizon, state, id, scope, sim_time, stage, closest)?;
    walk.approach()?;
    let held = walk.grasp()?;
    walk.carry(&held)?;
    walk.release_and_settle(&held)?;
    walk.retreat()
}

/// One skill's walk through one state, a method per phase in the order the robot runs them: `start` (the
/// preconditions, reach and segment times), `approach`, `grasp`, `carry`, `release_and_settle` and `retreat`.
/// The cell's validation makes the phases the whole skill: exactly one closing waypoint (`Skill::grasp`), the first
/// opening one after it (`Skill::release`), so no other waypoint moves the fingers.
struct SkillWalk<'w, 'c> {
    shapes: &'w Shapes<'c>,
    /// Distances under this are measured (0: none).
    horizon: f64,
    id: PartId,
    part: &'c Part,
    skill: &'c Skill,
    scope: &'w Scope,
    /// Where the walk is, for an error that a panic or a time-out becomes.
    stage: &'w std::cell::Cell<Stage>,
    /// The simulated time so far: the caller keeps it when a phase fails, as the time to the failure.
    sim_time: &'w mut f64,
    /// The smallest clearance measured so far: the caller keeps it, whatever the answer.
    closest: &'w std::cell::RefCell<Option<Clearance>>,
    scene: Scene,
    initial: Pose3,
    goal: Pose3,
    /// The motion profile of each segment, by the index of the waypoint it ends at (0 has none: a placeholder).
    profiles: Vec<Trapezoid>,
    /// What the part may touch as it leaves its initial pose (the first carried segment) and as it arrives at its
    /// goal (the release segment).
    initial_supports: Vec<Owner>,
    goal_supports: Vec<Owner>,
    /// What the part comes within the clearance horizon of at its initial pose or at its goal: where the cell puts
    /// it, not where the motion takes it, so the carried part is not measured against them (a ring over its pin
    /// from the descent on, a peg in its hole, a part beside its neighbour in the kit); how exactly it must be
    /// placed there is not a clearance.
    placed_near: Vec<Owner>,
}

/// The part in the fingers after the grasp.
struct Held {
    /// The part's pose in the tool frame, centred by the closing.
    grip: Pose3,
    /// How far apart the pads hold it.
    opening: f64,
}

impl<'w, 'c> SkillWalk<'w, 'c> {
    /// The preconditions (the part not assembled, its initial pose free), then reach and every segment's time:
    /// all known before anything moves, as the controller would refuse the program.
    #[allow(clippy::too_many_arguments)]
    fn start(
        shapes: &'w Shapes<'c>,
        horizon: f64,
        state: AssemblyState,
        id: PartId,
        scope: &'w Scope,
        sim_time: &'w mut f64,
        stage: &'w std::cell::Cell<Stage>,
        closest: &'w std::cell::RefCell<Option<Clearance>>,
    ) -> Result<SkillWalk<'w, 'c>, Stop> {
        let cell = shapes.cell();
        known(cell, id)?;
        let part = cell.part(id);
        let skill = cell.skill(id);
        let tol = &cell.tolerances;
        let pieces = shapes.part_pieces(id);
        if state.contains(id) {
            return Err(already_assembled(&part.name).into());
        }
        stage.set(Stage::Scene);
        let scene = Scene::build(cell, shapes.initials(), shapes.placeds(), state, Some(id), scope.members)
            .map_err(simulation_error)?;
        stage.set(Stage::InitialPose);
        let initial = *shapes.initial(id);
        let goal = to_glam(&part.goal);
        if let Some((depth, solid)) = scene.deepest_overlap(&initial, pieces)
            && depth > tol.penetration
        {
            let mut e = Evidence::new(
                EvidenceKind::InitialPoseBlocked,
                format!(
                    "{} cannot be at its initial pose: it overlaps {} by {:.1} mm",
                    part.name,
                    solid.name,
                    depth * 1000.0
                ),
            );
            e.pair = Some([part.name.clone(), solid.name.clone()]);
            e.depth = Some(depth);
            e.part_pose = Some(record(&initial));
            return Err((Outcome::PreconditionFailed, e).into());
        }
        stage.set(Stage::ReachAndTimes);
        let profiles = segment_profiles(cell, part, skill)?;
        let gap = tol.goal_position;
        let initial_supports = scene.touching(&initial, pieces, gap);
        let goal_supports = scene.touching(&goal, pieces, gap);
        let placed_near = if horizon > 0.0 {
            let near = gap.max(horizon);
            let mut owners = scene.touching(&initial, pieces, near);
            owners.extend(scene.touching(&goal, pieces, near));
            owners
        } else {
            Vec::new()
        };
        Ok(SkillWalk {
            shapes,
            horizon,
            id,
            part,
            skill,
            scope,
            stage,
            sim_time,
            scene,
            initial,
            goal,
            profiles,
            initial_supports,
            goal_supports,
            placed_near,
            closest,
        })
    }

    /// The segments up to the grasp, the fingers open and nothing held.
    fn approach(&mut self) -> Result<(), Stop> {
        let open = self.shapes.cell().gripper.open_width;
        for j in 1..=self.skill.grasp {
            self.sweep_segment(j, open, None)?;
            *self.sim_time += self.profiles[j].duration();
        }
        Ok(())
    }

    /// The fingers close on the part at its initial pose: their strokes swept, the part between them or the grasp
    /// missed, and the part centred in the tool frame by how far each finger travelled.
    fn grasp(&mut self) -> Result<Held, Stop> {
        let j = self.skill.grasp;
        let gripper = &self.shapes.cell().gripper;
        self.stage.set(Stage::Closing(j));
        let tool = self.tool_at(j);
        let (width, shift) = self.close_on_part(&tool, gripper.open_width)?;
        self.finger_strokes(j, gripper.open_width, width.unwrap_or(gripper.closed_width), "closing")?;
        *self.sim_time += gripper.actuation_time;
        let Some(width) = width.filter(|w| *w > gripper.closed_width) else {
            let mut e = Evidence::new(
                EvidenceKind::GraspMissed,
                format!("{}: the part is not between the fingers at the grasp (waypoint {j})", self.part.name),
            );
            e.waypoint = Some(j);
            e.gripper_pose = Some(record(&tool));
            e.part_pose = Some(record(&self.initial));
            e.gripper_opening = Some(gripper.closed_width);
            return Err((Outcome::PostconditionFailed, e).into());
        };
        let centred = tool * Pose3::from_translation(Vector::new(0.0, shift, 0.0)) * tool.inverse() * self.initial;
        Ok(Held { grip: tool.inverse() * centred, opening: width })
    }

    /// The segments between the grasp and the release segment, the part held; on the first, the part may touch
    /// what supported it at its initial pose.
    fn carry(&mut self, held: &Held) -> Result<(), Stop> {
        for j in self.skill.grasp + 1..self.skill.release {
            let allowed: &[Owner] = if j == self.skill.grasp + 1 { &self.initial_supports } else { &[] };
            self.sweep_segment(j, held.opening, Some((&held.grip, allowed, &self.placed_near)))?;
            *self.sim_time += self.profiles[j].duration();
        }
        Ok(())
    }

    /// The release segment swept (the part may touch what supports it at its goal), the insertion along it and the
    /// settling with dynamics, the fingers opening beside the part, the rest pose against the goal; the part then
    /// stays in the scene where it came to rest, for the retreat.
    fn release_and_settle(&mut self, held: &Held) -> Result<(), Stop> {
        let j = self.skill.release;
        let cell = self.shapes.cell();
        let gripper = &cell.gripper;
        let path = self.sweep_segment(j, held.opening, Some((&held.grip, &self.goal_supports, &self.placed_near)))?;
        let profile = self.profiles[j];
        *self.sim_time += profile.duration();
        self.stage.set(Stage::Settling(j));
        let within = self.scope.settling.as_ref();
        let stop = |why| match why {
            Unsettled::LeftRegion => Stop::LeftRegion,
            Unsettled::Failed(why) => Stop::Failed(simulation_error(why)),
        };
        let placement =
            insert_and_settle(cell, &self.scene, self.part, &held.grip, &path, &profile, &self.goal, within)
                .map_err(stop)?;
        *self.sim_time += gripper.actuation_time;
        // The fingers open beside the part before it has settled.
        self.stage.set(Stage::Opening(j));
        self.finger_strokes(j, held.opening, gripper.open_width, "opening")?;
        *self.sim_time += placement.settle_time;
        self.stage.set(Stage::Goal(j));
        self.check_goal(&placement)?;
        let part = self.part;
        self.scene
            .add(Owner::Part(self.id), &part.name, &placement.pose, &part.shape, part.friction, part.restitution)
            .map_err(simulation_error)?;
        Ok(())
    }

    /// The segments after the release, the fingers open, against the part where it came to rest.
    fn retreat(&mut self) -> Result<(), Stop> {
        let open = self.shapes.cell().gripper.open_width;
        for j in self.skill.release + 1..self.skill.waypoints.len() {
            self.sweep_segment(j, open, None)?;
            *self.sim_time += self.profiles[j].duration();
        }
        Ok(())
    }

    fn tool_at(&self, j: usize) -> Pose3 {
        to_glam(&self.skill.waypoints[j].pose)
    }

    /// Sweeps the gripper, its pads `opening` apart, along segment `j`, then the held part with it (which may touch
    /// the first owners given with its grip, and come near the second), then measures their clearance; the path,
    /// for the dynamics of the release segment.
    fn sweep_segment(
        &self,
        j: usize,
        opening: f64,
        held: Option<(&Pose3, &[Owner], &[Owner])>,
    ) -> Result<ToolPath, Failure> {
        let tol = &self.shapes.cell().tolerances;
        let path = ToolPath::new(self.tool_at(j - 1), self.tool_at(j));
        let grip = held.map(|(grip, _, _)| grip);
        let context =
            Context { part: &self.part.name, segment: Some(j), label: self.skill.waypoints[j].label.as_deref() };
        self.stage.set(Stage::Gripper(j));
        let movers = self.shapes.gripper_movers(&path, opening);
        let hit = sweep(&movers, &self.scene, &|_, _| false, tol.penetration).map_err(simulation_error)?;
        if let Some(hit) = hit {
            return Err(collision(&context, &hit, &self.scene, &path, opening, grip));
        }
        let mut carried = Vec::new();
        if let Some((grip, allowed, _)) = held {
            carried = self.shapes.part_movers(self.id, &path, grip);
            let ignore = |_: usize, s: &Solid| allowed.contains(&s.owner);
            self.stage.set(Stage::Carried(j));
            let hit = sweep(&carried, &self.scene, &ignore, tol.penetration).map_err(simulation_error)?;
            if let Some(hit) = hit {
                return Err(collision(&context, &hit, &self.scene, &path, opening, Some(grip)));
            }
        }
        let horizon = self.horizon;
        if horizon > 0.0 {
            self.stage.set(Stage::Gripper(j));
            // After the release the part is in the scene where it rests: the fingers leave it, as they took it.
            let own = Owner::Part(self.id);
            let mut near = nearest(&movers, &self.scene, &|_, s| s.owner == own, horizon).map_err(simulation_error)?;
            if let Some((_, _, near_ok)) = held {
                self.stage.set(Stage::Carried(j));
                let below = near.as_ref().map_or(horizon, |n| n.distance);
                let ignore = |_: usize, s: &Solid| near_ok.contains(&s.owner);
                if let Some(n) = nearest(&carried, &self.scene, &ignore, below).map_err(simulation_error)? {
                    near = Some(n);
                }
            }
            if let Some(near) = near {
                let found = self.clearance_of(&near, Some(j), None);
                judge(
                    self.shapes.cell().tolerances.margin_of(self.skill.part),
                    found,
                    &mut self.closest.borrow_mut(),
                    &context,
                    &path,
                    near.at,
                    opening,
                    grip,
                )?;
            }
        }
        Ok(path)
    }

    fn clearance_of(&self, near: &Near, segment: Option<usize>, waypoint: Option<usize>) -> Clearance {
        let solid = &self.scene.solids[near.solid];
        let label = segment.or(waypoint).and_then(|j| self.skill.waypoints[j].label.clone());
        Clearance {
            distance: near.distance,
            pair: [near.mover.clone(), solid.name.clone()],
            segment,
            segment_label: label,
            waypoint,
        }
    }

    /// How far each finger travels before touching the part at its initial pose: the grasp width (None if a finger
    /// misses) and how far the closing pushes the part along the tool's y axis to centre it.
    fn close_on_part(&self, tool: &Pose3, opening: f64) -> Result<(Option<f64>, f64), Failure> {
        let gripper = &self.shapes.cell().gripper;
        let stroke = (opening - gripper.closed_width) / 2.0;
        let mut travel = [None, None];
        for (slot, (side, _)) in travel.iter_mut().zip(SIDES) {
            let motion = finger_stroke(tool, &gripper.finger, side, opening, gripper.closed_width);
            for (local, shape) in self.shapes.part_pieces(self.id) {
                let pose = self.initial * *local;
                let options = ShapeCastOptions {
                    max_time_of_impact: 1.0,
                    target_distance: 0.0,
                    stop_at_penetration: true,
                    compute_impact_geometry_on_penetration: false,
                };
                let hit = query::cast_shapes(
                    &motion.start,
                    motion.linvel,
                    &*self.shapes.finger().0,
                    &pose,
                    Vector::ZERO,
                    &*shape.0,
                    options,
                )
                .map_err(|_| simulation_error("parry cannot cast a finger against the part".into()))?;
                if let Some(hit) = hit {
                    let d = hit.time_of_impact.clamp(0.0, 1.0) * stroke;
                    if slot.is_none_or(|t| d < t) {
                        *slot = Some(d);
                    }
                }
            }
        }
        match travel {
            [Some(left), Some(right)] => Ok((Some(opening - left - right), (left - right) / 2.0)),
            _ => Ok((None, 0.0)),
        }
    }

    /// Sweeps both fingers at waypoint `j` from one opening to another; `what` names the stroke for the evidence.
    fn finger_strokes(&self, j: usize, from: f64, to: f64, what: &str) -> Result<(), Failure> {
        let cell = self.shapes.cell();
        let tool = self.tool_at(j);
        let movers: Vec<Mover> = SIDES
            .iter()
            .map(|&(side, name)| Mover {
                name: name.into(),
                motion: finger_stroke(&tool, &cell.gripper.finger, side, from, to),
                shape: self.shapes.finger().clone(),
            })
            .collect();
        let hit = sweep(&movers, &self.scene, &|_, _| false, cell.tolerances.penetration).map_err(simulation_error)?;
        let Some(hit) = hit else {
            let near = nearest(&movers, &self.scene, &|_, _| false, self.horizon).map_err(simulation_error)?;
            if let Some(near) = near {
                let mut found = self.clearance_of(&near, None, Some(j));
                found.segment_label = Some(format!("while {what}"));
                let context = Context { part: &self.part.name, segment: None, label: None };
                let standing = ToolPath::new(tool, tool);
                let opening = from + (to - from) * near.at;
                judge(
                    self.shapes.cell().tolerances.margin_of(self.skill.part),
                    found,
                    &mut self.closest.borrow_mut(),
                    &context,
                    &standing,
                    0.0,
                    opening,
                    None,
                )?;
            }
            return Ok(());
        };
        let solid = &self.scene.solids[hit.solid];
        let label = self.skill.waypoints[j].label.as_deref();
        let mut e = Evidence::new(
            EvidenceKind::Contact,
            format!(
                "{}: {} hits {} while {what} at waypoint {j}{}, {:.1} mm deep",
                self.part.name,
                hit.mover,
                solid.name,
                label_suffix(label),
                hit.depth * 1000.0
            ),
        );
        e.pair = Some([hit.mover.clone(), solid.name.clone()]);
        e.waypoint = Some(j);
        e.time_of_impact = Some(hit.time_of_impact);
        e.depth = Some(hit.depth);
        e.gripper_pose = Some(record(&tool));
        e.gripper_opening = Some(from + (to - from) * hit.exceeded_at);
        Err((Outcome::Collision, e))
    }

    /// After release the part must rest at its goal, and not inside a fixed piece: the kinematic tool pushes a
    /// held part through anything in its way (the joint gives, fixed pieces do not), so a peg wider than its hole
    /// can be driven into the hole's walls and come to rest inside them, near enough to its goal to pass.
    fn check_goal(&self, placement: &Placement) -> Result<(), Failure> {
        let part = self.part;
        let goal = &self.goal;
        let tol = &self.shapes.cell().tolerances;
        let position_error = (placement.pose.translation - goal.translation).length();
        let angle_error = angle_error(&placement.pose, goal, part.symmetry_axis);
        let at_goal = position_error <= tol.goal_position && angle_error <= tol.goal_angle;
        let inside = if placement.at_rest {
            self.scene
                .deepest_overlap(&placement.pose, self.shapes.part_pieces(self.id))
                .filter(|(depth, _)| *depth > tol.penetration)
        } else {
            None
        };
        if placement.at_rest && at_goal && inside.is_none() {
            return Ok(());
        }
        let mut message = if !placement.at_rest && at_goal {
            format!(
                "{} is still moving {:.2} s after release ({:.1} mm/s, {:.1} deg/s)",
                part.name,
                placement.settle_time,
                placement.speed * 1000.0,
                placement.angular_speed.to_degrees()
            )
        } else {
            let verb = if placement.at_rest { "came to rest" } else { "left its goal: it is" };
            format!(
                "{} {verb} {:.1} mm and {:.1} degrees from its goal",
                part.name,
                position_error * 1000.0,
                angle_error.to_degrees()
            )
        };
        if let Some((depth, solid)) = inside {
            message.push_str(&format!(", {:.1} mm inside {}", depth * 1000.0, solid.name));
        }
        if placement.slip > tol.goal_position {
            message.push_str(&format!(
                " (it moved {:.1} mm in the grasp during insertion: jammed)",
                placement.slip * 1000.0
            ));
        }
        let kind = match (placement.at_rest, at_goal) {
            (false, true) => EvidenceKind::NotAtRest,
            (true, true) => EvidenceKind::Contact,
            (_, false) => EvidenceKind::NotAtGoal,
        };
        let mut e = Evidence::new(kind, message);
        if let Some((depth, solid)) = inside {
            e.pair = Some([part.name.clone(), solid.name.clone()]);
            e.depth = Some(depth);
        }
        e.waypoint = Some(self.skill.release);
        e.part_pose = Some(record(&placement.pose));
        e.position_error = Some(position_error);
        e.angle_error = Some(angle_error);
        Err((Outcome::PostconditionFailed, e))
    }
}

/// Every waypoint within reach, and each segment's trapezoid within the cell's segment time: the profiles by the
/// index of the waypoint each segment ends at, 0 a placeholder (the transit reaches the first waypoint).
fn segment_profiles(cell: &Cell, part: &Part, skill: &Skill) -> Result<Vec<Trapezoid>, Failure> {
    let robot = &cell.robot;
    let mut profiles = vec![Trapezoid::new(0.0, 1.0, 1.0)];
    for (j, w) in skill.waypoints.iter().enumerate() {
        reach(cell, &w.pose, Some(j), &format!("waypoint {j}{}", label_suffix(w.label.as_deref())))?;
        if let (Some(m), Some(prev)) = (w.motion, j.checked_sub(1).map(|p| &skill.waypoints[p])) {
            let length = (w.pose.translation.vector - prev.pose.translation.vector).norm();
            let profile = Trapezoid::new(
                length,
                m.speed.min(robot.max_tool_speed),
                m.acceleration.min(robot.max_tool_acceleration),
            );
            if profile.duration() > cell.limits.segment_time {
                let mut e = Evidence::new(
                    EvidenceKind::SegmentTooSlow,
                    format!(
                        "{}: segment {j} takes {:.2} s, longer than the limit of {:.2} s",
                        part.name,
                        profile.duration(),
                        cell.limits.segment_time
                    ),
                );
                e.segment = Some(j);
                e.segment_label = w.label.clone();
                return Err((Outcome::WaypointTimeout, e));
            }
            profiles.push(profile);
        }
    }
    Ok(profiles)
}
