//! The world evaluator: one skill, or one transit, in one assembly state.
//!
//! A skill is walked along its demonstrated waypoints in time order and stops at the first failure:
//! preconditions, reach and segment times, then each segment swept (gripper, and the carried part once grasped),
//! the fingers' closing and opening strokes swept at their waypoints, the grasp checked geometrically, the release
//! segment and the settling simulated with dynamics, the rest pose compared with the goal, and the retreat swept
//! against the part where it came to rest. Everything depends only on the cell, the state and the skill.

// A failed skill is an ordinary answer here, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::cell::{Axis, Cell, GripperAction, Pose};
use ipc_types::trajectory::Trapezoid;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};
use parry3d_f64::math::{Pose3, Vector};
use parry3d_f64::query::{self, ShapeCastOptions};
use parry3d_f64::shape::{Cuboid, SharedShape};

use crate::dynamics::{Placement, Unsettled, insert_and_settle};
use crate::geometry::{pieces, record, to_glam};
use crate::guard::{self, Stage};
use crate::locality::Locality;
use crate::motion::{PALM, SIDES, ToolPath, finger_pose, finger_stroke};
use crate::scene::{Owner, Scene, Solid};
use crate::sweep::{Hit, Mover, sweep};

/// What the twin says about one skill or transit.
#[derive(Debug, Clone, PartialEq)]
pub struct Evaluation {
    pub outcome: Outcome,
    pub evidence: Evidence,
    /// Simulated time the skill took (to the failure, if it failed).
    pub sim_time_s: f64,
    /// The skill's part left the region its interaction set bounds (`Locality`) while it settled, so this
    /// answer comes from the full scene, and the skill's set does not hold (the evidence says so too).
    pub full_scene_fallback: bool,
}

impl Evaluation {
    /// What a worker thread that panicked leaves for its pair: an error, never a success.
    pub(crate) fn did_not_finish() -> Evaluation {
        Evaluation {
            outcome: Outcome::Error,
            evidence: Evidence::new(EvidenceKind::SimulationError, "the evaluation did not finish"),
            sim_time_s: 0.0,
            full_scene_fallback: false,
        }
    }
}

/// Why a twin could not be made for a cell.
#[derive(Debug, thiserror::Error)]
pub enum TwinError {
    #[error("cannot build the shape of {name}: {why}")]
    Shape { name: String, why: String },
}

/// The digital twin of one cell: shapes are prepared once, every evaluation builds its world afresh.
pub struct Twin<'a> {
    cell: &'a Cell,
    part_pieces: Vec<Vec<(Pose3, SharedShape)>>,
    palm_pieces: Vec<(Pose3, SharedShape)>,
    finger: SharedShape,
    /// The interaction sets: which parts each evaluation's scene holds.
    locality: Locality,
    /// The longest one evaluation may take (`guard`): past it, the evaluation is an error.
    time_bound: std::time::Duration,
}

impl std::fmt::Debug for Twin<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Twin").field("cell", &self.cell.name).finish_non_exhaustive()
    }
}

/// A failure on the way through a skill: the outcome and its evidence.
type Failure = (Outcome, Evidence);

impl<'a> Twin<'a> {
    pub fn new(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        // Convex decomposition happens in parry: a shape it cannot handle is this cell's error, not a crash.
        guard::catch(guard::TIME_BOUND, || Twin::prepare(cell)).unwrap_or_else(|why| {
            Err(TwinError::Shape { name: "the cell's shapes".into(), why: format!("parry panicked: {why}") })
        })
    }

    fn prepare(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        let part_pieces = cell
            .parts
            .iter()
            .map(|p| pieces(&p.shape).map_err(|why| TwinError::Shape { name: p.name.clone(), why }))
            .collect::<Result<Vec<_>, _>>()?;
        let (palm_pose, palm_shape) = &cell.gripper.palm;
        let palm_pose = to_glam(palm_pose);
        let palm_pieces = pieces(palm_shape)
            .map_err(|why| TwinError::Shape { name: "gripper palm".into(), why })?
            .into_iter()
            .map(|(local, shape)| (palm_pose * local, shape))
            .collect();
        let size = cell.gripper.finger.size;
        let finger = SharedShape::new(Cuboid::new(Vector::new(size.x / 2.0, size.y / 2.0, size.z / 2.0)));
        let mut twin = Twin {
            cell,
            part_pieces,
            palm_pieces,
            finger,
            locality: Locality::everything(cell.part_count()),
            time_bound: guard::TIME_BOUND,
        };
        twin.locality = Locality::compute(&twin);
        Ok(twin)
    }

    /// The interaction set of every skill and transit (`locality`).
    pub fn locality(&self) -> &Locality {
        &self.locality
    }

    pub(crate) fn part_pieces(&self, id: PartId) -> &[(Pose3, SharedShape)] {
        &self.part_pieces[id.index()]
    }

    pub fn cell(&self) -> &Cell {
        self.cell
    }

    /// The same twin with another time bound per evaluation (the default, [`TIME_BOUND`](crate::TIME_BOUND), is
    /// far above what a plausible cell needs).
    pub fn with_time_bound(mut self, bound: std::time::Duration) -> Twin<'a> {
        self.time_bound = bound;
        self
    }

    /// Evaluates `skill` (the skill of that part) starting in `state`: in the scene of its interaction set, so the
    /// answer is that of the key `locality().skill_key(state, skill)`, the same as the full scene's.
    pub fn evaluate_skill(&self, state: AssemblyState, skill: PartId) -> Evaluation {
        self.evaluate_skill_after(state, skill, || {})
    }

    /// Evaluates `skill` in `state` in the scene of every part: the reference that locality is proved against.
    pub fn evaluate_skill_in_full_scene(&self, state: AssemblyState, skill: PartId) -> Evaluation {
        let settling = self.locality.skill_interaction(skill).and_then(|i| i.settling);
        let scope = Scope { members: AssemblyState::full(self.cell.part_count()), settling };
        self.evaluate_skill_scoped(state, skill, &scope, || {}).unwrap_or_else(|| self.unbounded(state, skill))
    }

    /// Evaluates `skill` in `state` with `first` run inside the evaluation's guard, before the scene is built: the
    /// simulator's test hook that panics there, as a library's bug would.
    pub fn evaluate_skill_after(&self, state: AssemblyState, skill: PartId, first: impl FnOnce()) -> Evaluation {
        let scope = match self.locality.skill_interaction(skill) {
            Some(interaction) => Scope { members: interaction.set, settling: interaction.settling },
            None => Scope { members: AssemblyState::full(self.cell.part_count()), settling: None },
        };
        let key = AssemblyState(state.0 & scope.members.0);
        self.evaluate_skill_scoped(key, skill, &scope, first).unwrap_or_else(|| self.unbounded(state, skill))
    }

    /// The evaluation of a part that left its settling box: the full scene, and a settling world of every solid.
    fn unbounded(&self, state: AssemblyState, skill: PartId) -> Evaluation {
        tracing::debug!(skill = skill.0, state = state.0, "the part left its interaction region: full scene");
        let scope = Scope { members: AssemblyState::full(self.cell.part_count()), settling: None };
        let mut evaluation = self.evaluate_skill_scoped(state, skill, &scope, || {}).unwrap_or_else(unreachable_region);
        evaluation.full_scene_fallback = true;
        let note = "simulated in the full scene: the part left the region its interaction set bounds";
        if evaluation.evidence.kind == EvidenceKind::None {
            evaluation.evidence = Evidence::new(EvidenceKind::None, note);
        } else {
            evaluation.evidence.message = format!("{} ({note})", evaluation.evidence.message);
        }
        evaluation
    }

    /// None when the part left `scope`'s settling box: the answer needs a wider scene.
    fn evaluate_skill_scoped(
        &self,
        state: AssemblyState,
        skill: PartId,
        scope: &Scope,
        first: impl FnOnce(),
    ) -> Option<Evaluation> {
        let stage = std::cell::Cell::new(Stage::Scene);
        let mut sim_time = 0.0;
        let run = guard::catch(self.time_bound, || {
            first();
            self.run_skill(state, skill, scope, &mut sim_time, &stage)
        });
        let run = match run {
            Ok(Err(Stop::LeftRegion)) => return None,
            Ok(Err(Stop::Failed(failure))) => Ok(Err(failure)),
            Ok(Ok(())) => Ok(Ok(())),
            Err(panic) => Err(panic),
        };
        Some(conclude(run, sim_time, stage.get()))
    }

    /// Evaluates the straight transit from the end of `from` (or from home) to the start of `to`, in `state`, in
    /// the scene of its interaction set.
    pub fn evaluate_transit(&self, state: AssemblyState, from: Option<PartId>, to: PartId) -> Evaluation {
        let members = self.locality.transit_set(from, to);
        self.evaluate_transit_scoped(AssemblyState(state.0 & members.0), from, to, members)
    }

    /// Evaluates the transit in the scene of every part: the reference that locality is proved against.
    pub fn evaluate_transit_in_full_scene(&self, state: AssemblyState, from: Option<PartId>, to: PartId) -> Evaluation {
        self.evaluate_transit_scoped(state, from, to, AssemblyState::full(self.cell.part_count()))
    }

    fn evaluate_transit_scoped(
        &self,
        state: AssemblyState,
        from: Option<PartId>,
        to: PartId,
        members: AssemblyState,
    ) -> Evaluation {
        let mut sim_time = 0.0;
        let run = guard::catch(self.time_bound, || self.run_transit(state, from, to, members, &mut sim_time));
        conclude(run, sim_time, Stage::Transit)
    }

    fn run_transit(
        &self,
        state: AssemblyState,
        from: Option<PartId>,
        to: PartId,
        members: AssemblyState,
        sim_time: &mut f64,
    ) -> Result<(), Failure> {
        let cell = self.cell;
        self.known(to)?;
        if let Some(from) = from {
            self.known(from)?;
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
            self.reach(pose, None, &format!("the {what} of the {label}"))?;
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
        let scene = Scene::build(cell, state, None, members).map_err(simulation_error)?;
        let movers = self.gripper_movers(&path, cell.gripper.open_width);
        if let Some(hit) =
            sweep(&movers, &scene, &|_, _| false, cell.tolerances.penetration).map_err(simulation_error)?
        {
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
        *sim_time = profile.duration();
        Ok(())
    }

    fn run_skill(
        &self,
        state: AssemblyState,
        id: PartId,
        scope: &Scope,
        sim_time: &mut f64,
        stage: &std::cell::Cell<Stage>,
    ) -> Result<(), Stop> {
        let cell = self.cell;
        self.known(id)?;
        let part = cell.part(id);
        let skill = cell.skill(id);
        let tol = &cell.tolerances;
        let pieces = &self.part_pieces[id.index()];
        if state.contains(id) {
            return Err(already_assembled(&part.name).into());
        }
        stage.set(Stage::Scene);
        let mut scene = Scene::build(cell, state, Some(id), scope.members).map_err(simulation_error)?;
        stage.set(Stage::InitialPose);
        let initial = to_glam(&part.initial);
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

        // Reach and time are known before anything moves: the controller would refuse the program.
        stage.set(Stage::ReachAndTimes);
        let robot = &cell.robot;
        let mut profiles = vec![Trapezoid::new(0.0, 1.0, 1.0)];
        for (j, w) in skill.waypoints.iter().enumerate() {
            self.reach(&w.pose, Some(j), &format!("waypoint {j}{}", label_suffix(w.label.as_deref())))?;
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
                    return Err((Outcome::WaypointTimeout, e).into());
                }
                profiles.push(profile);
            }
        }

        let gap = tol.goal_position;
        let initial_supports = scene.touching(&initial, pieces, gap);
        let goal_supports = scene.touching(&goal, pieces, gap);
        let gripper = &cell.gripper;
        let mut opening = gripper.open_width;
        let mut grip: Option<Pose3> = None;
        let tool_at = |j: usize| to_glam(&skill.waypoints[j].pose);

        for (j, waypoint) in skill.waypoints.iter().enumerate() {
            if j > 0 {
                let path = ToolPath::new(tool_at(j - 1), tool_at(j));
                let profile = profiles[j];
                let movers = self.gripper_movers(&path, opening);
                let context = Context { part: &part.name, segment: Some(j), label: waypoint.label.as_deref() };
                stage.set(Stage::Gripper(j));
                let hit = sweep(&movers, &scene, &|_, _| false, tol.penetration).map_err(simulation_error)?;
                if let Some(hit) = hit {
                    return Err(collision(&context, &hit, &scene, &path, opening, grip.as_ref()).into());
                }
                if let Some(held) = grip {
                    let carried = self.part_movers(id, &path, &held);
                    let allowed: &[Owner] = if j == skill.release {
                        &goal_supports
                    } else if j == skill.grasp + 1 {
                        &initial_supports
                    } else {
                        &[]
                    };
                    let ignore = |_: usize, s: &Solid| allowed.contains(&s.owner);
                    stage.set(Stage::Carried(j));
                    let hit = sweep(&carried, &scene, &ignore, tol.penetration).map_err(simulation_error)?;
                    if let Some(hit) = hit {
                        return Err(collision(&context, &hit, &scene, &path, opening, grip.as_ref()).into());
                    }
                }
                *sim_time += profile.duration();
                if j == skill.release
                    && let Some(held) = grip
                {
                    stage.set(Stage::Settling(j));
                    let within = scope.settling.as_ref();
                    let placement = insert_and_settle(cell, &scene, part, &held, &path, &profile, &goal, within)
                        .map_err(|why| match why {
                            Unsettled::LeftRegion => Stop::LeftRegion,
                            Unsettled::Failed(why) => Stop::Failed(simulation_error(why)),
                        })?;
                    *sim_time += gripper.actuation_time;
                    // The fingers open beside the part before it has settled.
                    stage.set(Stage::Opening(j));
                    self.finger_strokes(&tool_at(j), opening, gripper.open_width, &scene, &part.name, j, "opening")?;
                    *sim_time += placement.settle_time;
                    stage.set(Stage::Goal(j));
                    self.check_goal(id, &placement, &goal, &scene)?;
                    scene
                        .add(Owner::Part(id), &part.name, &placement.pose, &part.shape, part.friction, part.restitution)
                        .map_err(simulation_error)?;
                    grip = None;
                    opening = gripper.open_width;
                    continue;
                }
            }
            match waypoint.gripper {
                GripperAction::Close => {
                    stage.set(Stage::Closing(j));
                    let tool = tool_at(j);
                    let (width, shift) = self.close_on_part(id, &tool, opening, &initial)?;
                    self.finger_strokes(
                        &tool,
                        opening,
                        width.unwrap_or(gripper.closed_width),
                        &scene,
                        &part.name,
                        j,
                        "closing",
                    )?;
                    *sim_time += gripper.actuation_time;
                    let Some(width) = width.filter(|w| *w > gripper.closed_width) else {
                        let mut e = Evidence::new(
                            EvidenceKind::GraspMissed,
                            format!("{}: the part is not between the fingers at the grasp (waypoint {j})", part.name),
                        );
                        e.waypoint = Some(j);
                        e.gripper_pose = Some(record(&tool));
                        e.part_pose = Some(record(&initial));
                        e.gripper_opening = Some(gripper.closed_width);
                        return Err((Outcome::PostconditionFailed, e).into());
                    };
                    let centred =
                        tool * Pose3::from_translation(Vector::new(0.0, shift, 0.0)) * tool.inverse() * initial;
                    grip = Some(tool.inverse() * centred);
                    opening = width;
                }
                GripperAction::Open if opening < gripper.open_width => {
                    stage.set(Stage::Opening(j));
                    self.finger_strokes(&tool_at(j), opening, gripper.open_width, &scene, &part.name, j, "opening")?;
                    *sim_time += gripper.actuation_time;
                    opening = gripper.open_width;
                }
                GripperAction::Open | GripperAction::Keep => {}
            }
        }
        Ok(())
    }

    fn known(&self, id: PartId) -> Result<(), Failure> {
        if id.index() < self.cell.parts.len() {
            Ok(())
        } else {
            Err(simulation_error(format!("the cell has no skill {}", id.0)))
        }
    }

    fn reach(&self, pose: &Pose, waypoint: Option<usize>, what: &str) -> Result<(), Failure> {
        let robot = &self.cell.robot;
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

    /// The gripper's pieces moving along `path` with the pads `opening` apart.
    pub(crate) fn gripper_movers(&self, path: &ToolPath, opening: f64) -> Vec<Mover> {
        let finger = &self.cell.gripper.finger;
        let mut movers: Vec<Mover> = self
            .palm_pieces
            .iter()
            .map(|(local, shape)| Mover { name: PALM.into(), motion: path.carrying(local), shape: shape.clone() })
            .collect();
        for (side, name) in SIDES {
            let local = finger_pose(finger, opening, side);
            movers.push(Mover { name: name.into(), motion: path.carrying(&local), shape: self.finger.clone() });
        }
        movers
    }

    /// The handled part's pieces carried along `path` at `grip`.
    pub(crate) fn part_movers(&self, id: PartId, path: &ToolPath, grip: &Pose3) -> Vec<Mover> {
        let name = &self.cell.part(id).name;
        self.part_pieces[id.index()]
            .iter()
            .map(|(local, shape)| Mover {
                name: name.clone(),
                motion: path.carrying(&(*grip * *local)),
                shape: shape.clone(),
            })
            .collect()
    }

    /// How far each finger travels before touching the part: the grasp width (None if a finger misses) and how far
    /// the closing pushes the part along the tool's y axis to centre it.
    fn close_on_part(
        &self,
        id: PartId,
        tool: &Pose3,
        opening: f64,
        part_pose: &Pose3,
    ) -> Result<(Option<f64>, f64), Failure> {
        let gripper = &self.cell.gripper;
        let stroke = (opening - gripper.closed_width) / 2.0;
        let mut travel = [None, None];
        for (slot, (side, _)) in travel.iter_mut().zip(SIDES) {
            let motion = finger_stroke(tool, &gripper.finger, side, opening, gripper.closed_width);
            for (local, shape) in &self.part_pieces[id.index()] {
                let pose = *part_pose * *local;
                let options = ShapeCastOptions {
                    max_time_of_impact: 1.0,
                    target_distance: 0.0,
                    stop_at_penetration: true,
                    compute_impact_geometry_on_penetration: false,
                };
                let hit = query::cast_shapes(
                    &motion.start,
                    motion.linvel,
                    &*self.finger.0,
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

    /// Sweeps both fingers from one opening to another at waypoint `j`.
    #[allow(clippy::too_many_arguments)]
    fn finger_strokes(
        &self,
        tool: &Pose3,
        from: f64,
        to: f64,
        scene: &Scene,
        part: &str,
        j: usize,
        what: &str,
    ) -> Result<(), Failure> {
        let finger = &self.cell.gripper.finger;
        let movers: Vec<Mover> = SIDES
            .iter()
            .map(|&(side, name)| Mover {
                name: name.into(),
                motion: finger_stroke(tool, finger, side, from, to),
                shape: self.finger.clone(),
            })
            .collect();
        let hit = sweep(&movers, scene, &|_, _| false, self.cell.tolerances.penetration).map_err(simulation_error)?;
        let Some(hit) = hit else { return Ok(()) };
        let solid = &scene.solids[hit.solid];
        let label = self.cell.parts.iter().find(|p| p.name == part).and_then(|p| {
            let id = self.cell.part_id(&p.name)?;
            self.cell.skill(id).waypoints.get(j)?.label.clone()
        });
        let mut e = Evidence::new(
            EvidenceKind::Contact,
            format!(
                "{part}: {} hits {} while {what} at waypoint {j}{}, {:.1} mm deep",
                hit.mover,
                solid.name,
                label_suffix(label.as_deref()),
                hit.depth * 1000.0
            ),
        );
        e.pair = Some([hit.mover.clone(), solid.name.clone()]);
        e.waypoint = Some(j);
        e.time_of_impact = Some(hit.time_of_impact);
        e.depth = Some(hit.depth);
        e.gripper_pose = Some(record(tool));
        e.gripper_opening = Some(from + (to - from) * hit.exceeded_at);
        Err((Outcome::Collision, e))
    }

    /// After release the part must rest at its goal, and not inside a fixed piece: the kinematic tool pushes a
    /// held part through anything in its way (the joint gives, fixed pieces do not), so a peg wider than its hole
    /// can be driven into the hole's walls and come to rest inside them, near enough to its goal to pass.
    fn check_goal(&self, id: PartId, placement: &Placement, goal: &Pose3, scene: &Scene) -> Result<(), Failure> {
        let cell = self.cell;
        let part = cell.part(id);
        let tol = &cell.tolerances;
        let position_error = (placement.pose.translation - goal.translation).length();
        let angle_error = angle_error(&placement.pose, goal, part.symmetry_axis);
        let at_goal = position_error <= tol.goal_position && angle_error <= tol.goal_angle;
        let inside = if placement.at_rest {
            scene
                .deepest_overlap(&placement.pose, &self.part_pieces[id.index()])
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
        e.waypoint = Some(cell.skill(id).release);
        e.part_pose = Some(record(&placement.pose));
        e.position_error = Some(position_error);
        e.angle_error = Some(angle_error);
        Err((Outcome::PostconditionFailed, e))
    }
}

/// The angle between two orientations, ignoring rotation about a symmetry axis of the part frame.
pub(crate) fn angle_error(pose: &Pose3, goal: &Pose3, symmetry: Option<Axis>) -> f64 {
    match symmetry {
        Some(axis) => {
            let a = axis.unit();
            let local = Vector::new(a.x, a.y, a.z);
            let now = pose.rotation * local;
            let want = goal.rotation * local;
            now.dot(want).clamp(-1.0, 1.0).acos()
        }
        None => pose.rotation.angle_between(goal.rotation),
    }
}

/// Which parts an evaluation's scene holds, and the box the handled part must stay in while it settles.
struct Scope {
    members: AssemblyState,
    settling: Option<parry3d_f64::bounding_volume::Aabb>,
}

/// How a skill's walk ended early: a failure, or the part leaving its settling box (only with a scope that has one).
// A failure is the ordinary answer, carried by value like everywhere in this module.
#[allow(clippy::large_enum_variant)]
enum Stop {
    Failed(Failure),
    LeftRegion,
}

impl From<Failure> for Stop {
    fn from(failure: Failure) -> Stop {
        Stop::Failed(failure)
    }
}

/// The full scene has no settling box, so its evaluation always answers.
fn unreachable_region() -> Evaluation {
    Evaluation {
        outcome: Outcome::Error,
        evidence: Evidence::new(EvidenceKind::SimulationError, "the full scene's evaluation asked for a wider scene"),
        sim_time_s: 0.0,
        full_scene_fallback: true,
    }
}

/// Where a transit starts and ends: the last waypoint of `from` (or home) and the first of `to`.
pub(crate) fn transit_ends(cell: &Cell, from: Option<PartId>, to: PartId) -> (Pose, Pose) {
    let start = match from {
        Some(from) => cell.skill(from).waypoints.last().map(|w| w.pose).unwrap_or(cell.robot.home),
        None => cell.robot.home,
    };
    let end = cell.skill(to).waypoints.first().map(|w| w.pose).unwrap_or(cell.robot.home);
    (start, end)
}

struct Context<'a> {
    part: &'a str,
    segment: Option<usize>,
    label: Option<&'a str>,
}

fn collision(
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

fn fill_hit(e: &mut Evidence, hit: &Hit, solid: &Solid, path: &ToolPath, opening: f64) {
    e.pair = Some([hit.mover.clone(), solid.name.clone()]);
    e.time_of_impact = Some(hit.time_of_impact);
    e.depth = Some(hit.depth);
    e.gripper_pose = Some(record(&path.at(hit.exceeded_at)));
    e.gripper_opening = Some(opening);
}

fn label_suffix(label: Option<&str>) -> String {
    label.map_or(String::new(), |l| format!(" ({l})"))
}

fn already_assembled(name: &str) -> Failure {
    (Outcome::PreconditionFailed, Evidence::new(EvidenceKind::AlreadyAssembled, format!("{name} is already assembled")))
}

/// The evaluation's answer from how its run ended: a panic, or a non-finite number in what it would answer, is an
/// `error` that names the stage, never a result built on it.
fn conclude(run: Result<Result<(), Failure>, String>, sim_time_s: f64, stage: Stage) -> Evaluation {
    if let Some(bound) = guard::timed_out() {
        let mut e = Evidence::new(
            EvidenceKind::SimulationError,
            format!("the evaluation ran past its time bound of {} s while {stage}", bound.as_secs_f64()),
        );
        e.segment = stage.segment();
        e.waypoint = stage.waypoint();
        return Evaluation { outcome: Outcome::Error, evidence: e, sim_time_s: 0.0, full_scene_fallback: false };
    }
    let (outcome, evidence) = match run {
        Ok(Ok(())) => (Outcome::Success, Evidence::none()),
        Ok(Err(failure)) => failure,
        Err(panic) => {
            let mut e =
                Evidence::new(EvidenceKind::SimulationError, format!("the simulation panicked while {stage}: {panic}"));
            e.segment = stage.segment();
            e.waypoint = stage.waypoint();
            return Evaluation { outcome: Outcome::Error, evidence: e, sim_time_s: 0.0, full_scene_fallback: false };
        }
    };
    if let Some((name, value)) = guard::first_non_finite(numbers(sim_time_s, &evidence)) {
        let mut e = Evidence::new(
            EvidenceKind::SimulationError,
            format!("the simulation produced a non-finite {name} ({value}) while {stage}"),
        );
        e.segment = stage.segment();
        e.waypoint = stage.waypoint();
        return Evaluation { outcome: Outcome::Error, evidence: e, sim_time_s: 0.0, full_scene_fallback: false };
    }
    Evaluation { outcome, evidence, sim_time_s, full_scene_fallback: false }
}

/// Every number an evaluation answers, named as an operator reads it.
fn numbers(sim_time_s: f64, e: &Evidence) -> Vec<(&'static str, f64)> {
    let mut out = vec![("simulated time", sim_time_s)];
    let optional = [
        ("time of impact", e.time_of_impact),
        ("penetration depth", e.depth),
        ("gripper opening", e.gripper_opening),
        ("position error", e.position_error),
        ("angle error", e.angle_error),
    ];
    out.extend(optional.into_iter().filter_map(|(name, v)| v.map(|v| (name, v))));
    for (name, pose) in [("gripper pose", e.gripper_pose), ("part pose", e.part_pose)] {
        if let Some(p) = pose {
            out.extend(p.position.iter().chain(&p.quaternion_wxyz).map(|v| (name, *v)));
        }
    }
    out
}

fn simulation_error(why: String) -> Failure {
    (Outcome::Error, Evidence::new(EvidenceKind::SimulationError, why))
}
