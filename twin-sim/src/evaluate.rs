//! The world evaluator: one skill, or one transit, in one assembly state.
//!
//! A skill is walked along its demonstrated waypoints in time order and stops at the first failure:
//! preconditions, reach and segment times, then each segment swept (gripper, and the carried part once grasped),
//! the fingers' closing and opening strokes swept at their waypoints, the grasp checked geometrically, the release
//! segment and the settling simulated with dynamics, the rest pose compared with the goal, and the retreat swept
//! against the part where it came to rest. With a clearance margin, every motion is also measured (`clearance.rs`)
//! and a piece passing closer than the margin to what it must not touch ends the walk as `tight`. Everything
//! depends only on the cell, the state and the skill.

// A failed skill is an ordinary answer here, not an exceptional path: its evidence travels by value.
#![allow(clippy::result_large_err)]

use ipc_types::cell::{Cell, Part, Pose, Skill};
use ipc_types::trajectory::Trapezoid;
use ipc_types::{AssemblyState, Evidence, EvidenceKind, Outcome, PartId};
use parry3d_f64::math::{Pose3, Vector};
use parry3d_f64::query::{self, ShapeCastOptions};
use parry3d_f64::shape::SharedShape;

use crate::clearance::{Near, nearest};
use crate::dynamics::{Placement, Unsettled, insert_and_settle};
use crate::geometry::{angle_error, record, to_glam};
use crate::guard::{self, Stage};
use crate::locality::Locality;
use crate::motion::{SIDES, ToolPath, finger_stroke, transit_ends};
use crate::scene::{Owner, Scene, Solid};
use crate::shapes::{Shapes, TwinError};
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
    /// The smallest distance measured between a moving piece and what it must not touch, when one came within
    /// the twin's clearance horizon (`Twin::clearance_horizon`) on the way to the answer.
    pub clearance: Option<Clearance>,
}

/// Where a moving piece came closest to something it must not touch.
#[derive(Debug, Clone, PartialEq)]
pub struct Clearance {
    /// Metres.
    pub distance: f64,
    /// The moving piece (`finger_left`, `palm`, or the carried part's name) and what it passed.
    pub pair: [String; 2],
    /// The segment (the move that ends at waypoint `segment`), or None for a finger stroke or a transit.
    pub segment: Option<usize>,
    pub segment_label: Option<String>,
    /// The waypoint of a finger stroke.
    pub waypoint: Option<usize>,
}

impl Clearance {
    /// Where it was, in words: "on segment 3 (descend)", "while closing at waypoint 2", "on the transit ...".
    pub fn place(&self) -> String {
        match (self.segment, self.waypoint) {
            (Some(s), _) => format!("on segment {s}{}", label_suffix(self.segment_label.as_deref())),
            (None, Some(w)) => format!("at waypoint {w}{}", label_suffix(self.segment_label.as_deref())),
            (None, None) => format!("on the {}", self.segment_label.as_deref().unwrap_or("transit")),
        }
    }
}

impl Evaluation {
    /// What a worker thread that panicked leaves for its pair: an error, never a success.
    pub(crate) fn did_not_finish() -> Evaluation {
        Evaluation {
            outcome: Outcome::Error,
            evidence: Evidence::new(EvidenceKind::SimulationError, "the evaluation did not finish"),
            sim_time_s: 0.0,
            full_scene_fallback: false,
            clearance: None,
        }
    }
}

/// The digital twin of one cell: shapes are prepared once, every evaluation builds its world afresh.
pub struct Twin<'a> {
    cell: &'a Cell,
    shapes: Shapes<'a>,
    /// The interaction sets: which parts each evaluation's scene holds.
    locality: Locality,
    /// The longest one evaluation may take (`guard`): past it, the evaluation is an error.
    time_bound: std::time::Duration,
    /// Distances under this are measured and reported (0: nothing is measured).
    clearance_horizon: f64,
}

impl std::fmt::Debug for Twin<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Twin").field("cell", &self.cell.name).finish_non_exhaustive()
    }
}

/// A failure on the way through a skill: the outcome and its evidence.
type Failure = (Outcome, Evidence);

/// How much closer than the margin a pass must be to be tight, metres: far below any tolerance a cell can hold, far
/// above the rounding of a distance query.
const CLEARANCE_ROUNDING: f64 = 1e-9;

impl<'a> Twin<'a> {
    pub fn new(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        // Convex decomposition happens in parry: a shape it cannot handle is this cell's error, not a crash.
        guard::catch(guard::TIME_BOUND, || Twin::prepare(cell)).unwrap_or_else(|why| {
            Err(TwinError::Shape { name: "the cell's shapes".into(), why: format!("parry panicked: {why}") })
        })
    }

    fn prepare(cell: &'a Cell) -> Result<Twin<'a>, TwinError> {
        let shapes = Shapes::prepare(cell)?;
        let locality = Locality::compute(&shapes);
        let mut twin = Twin { cell, shapes, locality, time_bound: guard::TIME_BOUND, clearance_horizon: 0.0 };
        if cell.tolerances.clearance > 0.0 {
            twin = twin.reporting_clearance();
        }
        Ok(twin)
    }

    /// The interaction set of every skill and transit (`locality`).
    pub fn locality(&self) -> &Locality {
        &self.locality
    }

    pub(crate) fn part_pieces(&self, id: PartId) -> &[(Pose3, SharedShape)] {
        self.shapes.part_pieces(id)
    }

    pub fn cell(&self) -> &Cell {
        self.cell
    }

    /// The same twin measuring every evaluation's clearance up to the cell's margin plus the locality's own margin
    /// (`locality::MARGIN`), even when the cell asks for no margin: what `eval` and `feasibility` show a worker.
    /// Only a clearance under the cell's margin is a failure; the horizon stops where the interaction sets do, so
    /// that a measured clearance is a function of the key too.
    pub fn reporting_clearance(mut self) -> Twin<'a> {
        self.clearance_horizon = self.cell.tolerances.clearance + crate::locality::MARGIN;
        self
    }

    /// Distances under this are measured (0: none).
    pub fn clearance_horizon(&self) -> f64 {
        self.clearance_horizon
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
        let closest = std::cell::RefCell::new(None);
        let run = guard::catch(self.time_bound, || {
            first();
            self.run_skill(state, skill, scope, &mut sim_time, &stage, &closest)
        });
        let run = match run {
            Ok(Err(Stop::LeftRegion)) => return None,
            Ok(Err(Stop::Failed(failure))) => Ok(Err(failure)),
            Ok(Ok(())) => Ok(Ok(())),
            Err(panic) => Err(panic),
        };
        Some(conclude(run, sim_time, stage.get(), closest.into_inner()))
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
        let mut closest = None;
        let run =
            guard::catch(self.time_bound, || self.run_transit(state, from, to, members, &mut sim_time, &mut closest));
        conclude(run, sim_time, Stage::Transit, closest)
    }

    fn run_transit(
        &self,
        state: AssemblyState,
        from: Option<PartId>,
        to: PartId,
        members: AssemblyState,
        sim_time: &mut f64,
        closest: &mut Option<Clearance>,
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
        let near = nearest(&movers, &scene, &|_, _| false, self.clearance_horizon).map_err(simulation_error)?;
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
            self.judge(found, closest, &context, &path, near.at, cell.gripper.open_width, None)?;
        }
        *sim_time = profile.duration();
        Ok(())
    }

    /// Keeps `found` if it is the closest so far, and fails the evaluation as `tight` when it is under the cell's
    /// margin; `at` is the fraction of `path` where it is.
    #[allow(clippy::too_many_arguments)]
    fn judge(
        &self,
        found: Clearance,
        closest: &mut Option<Clearance>,
        context: &Context<'_>,
        path: &ToolPath,
        at: f64,
        opening: f64,
        grip: Option<&Pose3>,
    ) -> Result<(), Failure> {
        let margin = self.cell.tolerances.clearance;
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

    fn run_skill(
        &self,
        state: AssemblyState,
        id: PartId,
        scope: &Scope,
        sim_time: &mut f64,
        stage: &std::cell::Cell<Stage>,
        closest: &std::cell::RefCell<Option<Clearance>>,
    ) -> Result<(), Stop> {
        let mut walk = SkillWalk::start(self, state, id, scope, sim_time, stage, closest)?;
        walk.approach()?;
        let held = walk.grasp()?;
        walk.carry(&held)?;
        walk.release_and_settle(&held)?;
        walk.retreat()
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

    pub(crate) fn gripper_movers(&self, path: &ToolPath, opening: f64) -> Vec<Mover> {
        self.shapes.gripper_movers(path, opening)
    }

    pub(crate) fn part_movers(&self, id: PartId, path: &ToolPath, grip: &Pose3) -> Vec<Mover> {
        self.shapes.part_movers(id, path, grip)
    }
}

/// One skill's walk through one state, a method per phase in the order the robot runs them: `start` (the
/// preconditions, reach and segment times), `approach`, `grasp`, `carry`, `release_and_settle` and `retreat`.
/// The cell's validation makes the phases the whole skill: exactly one closing waypoint (`Skill::grasp`), the first
/// opening one after it (`Skill::release`), so no other waypoint moves the fingers.
struct SkillWalk<'w, 'c> {
    twin: &'w Twin<'c>,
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
    fn start(
        twin: &'w Twin<'c>,
        state: AssemblyState,
        id: PartId,
        scope: &'w Scope,
        sim_time: &'w mut f64,
        stage: &'w std::cell::Cell<Stage>,
        closest: &'w std::cell::RefCell<Option<Clearance>>,
    ) -> Result<SkillWalk<'w, 'c>, Stop> {
        let cell = twin.cell;
        twin.known(id)?;
        let part = cell.part(id);
        let skill = cell.skill(id);
        let tol = &cell.tolerances;
        let pieces = twin.part_pieces(id);
        if state.contains(id) {
            return Err(already_assembled(&part.name).into());
        }
        stage.set(Stage::Scene);
        let scene = Scene::build(cell, state, Some(id), scope.members).map_err(simulation_error)?;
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
        stage.set(Stage::ReachAndTimes);
        let profiles = segment_profiles(twin, part, skill)?;
        let gap = tol.goal_position;
        let initial_supports = scene.touching(&initial, pieces, gap);
        let goal_supports = scene.touching(&goal, pieces, gap);
        let placed_near = if twin.clearance_horizon > 0.0 {
            let near = gap.max(twin.clearance_horizon);
            let mut owners = scene.touching(&initial, pieces, near);
            owners.extend(scene.touching(&goal, pieces, near));
            owners
        } else {
            Vec::new()
        };
        Ok(SkillWalk {
            twin,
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
        let open = self.twin.cell.gripper.open_width;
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
        let gripper = &self.twin.cell.gripper;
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
        let cell = self.twin.cell;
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
        let open = self.twin.cell.gripper.open_width;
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
        let tol = &self.twin.cell.tolerances;
        let path = ToolPath::new(self.tool_at(j - 1), self.tool_at(j));
        let grip = held.map(|(grip, _, _)| grip);
        let context =
            Context { part: &self.part.name, segment: Some(j), label: self.skill.waypoints[j].label.as_deref() };
        self.stage.set(Stage::Gripper(j));
        let movers = self.twin.gripper_movers(&path, opening);
        let hit = sweep(&movers, &self.scene, &|_, _| false, tol.penetration).map_err(simulation_error)?;
        if let Some(hit) = hit {
            return Err(collision(&context, &hit, &self.scene, &path, opening, grip));
        }
        let mut carried = Vec::new();
        if let Some((grip, allowed, _)) = held {
            carried = self.twin.part_movers(self.id, &path, grip);
            let ignore = |_: usize, s: &Solid| allowed.contains(&s.owner);
            self.stage.set(Stage::Carried(j));
            let hit = sweep(&carried, &self.scene, &ignore, tol.penetration).map_err(simulation_error)?;
            if let Some(hit) = hit {
                return Err(collision(&context, &hit, &self.scene, &path, opening, Some(grip)));
            }
        }
        let horizon = self.twin.clearance_horizon;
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
                self.twin.judge(found, &mut self.closest.borrow_mut(), &context, &path, near.at, opening, grip)?;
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
        let gripper = &self.twin.cell.gripper;
        let stroke = (opening - gripper.closed_width) / 2.0;
        let mut travel = [None, None];
        for (slot, (side, _)) in travel.iter_mut().zip(SIDES) {
            let motion = finger_stroke(tool, &gripper.finger, side, opening, gripper.closed_width);
            for (local, shape) in self.twin.part_pieces(self.id) {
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
                    &*self.twin.shapes.finger().0,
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
        let cell = self.twin.cell;
        let tool = self.tool_at(j);
        let movers: Vec<Mover> = SIDES
            .iter()
            .map(|&(side, name)| Mover {
                name: name.into(),
                motion: finger_stroke(&tool, &cell.gripper.finger, side, from, to),
                shape: self.twin.shapes.finger().clone(),
            })
            .collect();
        let hit = sweep(&movers, &self.scene, &|_, _| false, cell.tolerances.penetration).map_err(simulation_error)?;
        let Some(hit) = hit else {
            let near =
                nearest(&movers, &self.scene, &|_, _| false, self.twin.clearance_horizon).map_err(simulation_error)?;
            if let Some(near) = near {
                let mut found = self.clearance_of(&near, None, Some(j));
                found.segment_label = Some(format!("while {what}"));
                let context = Context { part: &self.part.name, segment: None, label: None };
                let standing = ToolPath::new(tool, tool);
                let opening = from + (to - from) * near.at;
                self.twin.judge(found, &mut self.closest.borrow_mut(), &context, &standing, 0.0, opening, None)?;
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
        let tol = &self.twin.cell.tolerances;
        let position_error = (placement.pose.translation - goal.translation).length();
        let angle_error = angle_error(&placement.pose, goal, part.symmetry_axis);
        let at_goal = position_error <= tol.goal_position && angle_error <= tol.goal_angle;
        let inside = if placement.at_rest {
            self.scene
                .deepest_overlap(&placement.pose, self.twin.part_pieces(self.id))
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
fn segment_profiles(twin: &Twin<'_>, part: &Part, skill: &Skill) -> Result<Vec<Trapezoid>, Failure> {
    let cell = twin.cell;
    let robot = &cell.robot;
    let mut profiles = vec![Trapezoid::new(0.0, 1.0, 1.0)];
    for (j, w) in skill.waypoints.iter().enumerate() {
        twin.reach(&w.pose, Some(j), &format!("waypoint {j}{}", label_suffix(w.label.as_deref())))?;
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
        clearance: None,
    }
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
fn conclude(
    run: Result<Result<(), Failure>, String>,
    sim_time_s: f64,
    stage: Stage,
    clearance: Option<Clearance>,
) -> Evaluation {
    if let Some(bound) = guard::timed_out() {
        let mut e = Evidence::new(
            EvidenceKind::SimulationError,
            format!("the evaluation ran past its time bound of {} s while {stage}", bound.as_secs_f64()),
        );
        e.segment = stage.segment();
        e.waypoint = stage.waypoint();
        return Evaluation {
            outcome: Outcome::Error,
            evidence: e,
            sim_time_s: 0.0,
            full_scene_fallback: false,
            clearance: None,
        };
    }
    let (outcome, evidence) = match run {
        Ok(Ok(())) => (Outcome::Success, Evidence::none()),
        Ok(Err(failure)) => failure,
        Err(panic) => {
            let mut e =
                Evidence::new(EvidenceKind::SimulationError, format!("the simulation panicked while {stage}: {panic}"));
            e.segment = stage.segment();
            e.waypoint = stage.waypoint();
            return Evaluation {
                outcome: Outcome::Error,
                evidence: e,
                sim_time_s: 0.0,
                full_scene_fallback: false,
                clearance: None,
            };
        }
    };
    if let Some((name, value)) = guard::first_non_finite(numbers(sim_time_s, &evidence)) {
        let mut e = Evidence::new(
            EvidenceKind::SimulationError,
            format!("the simulation produced a non-finite {name} ({value}) while {stage}"),
        );
        e.segment = stage.segment();
        e.waypoint = stage.waypoint();
        return Evaluation {
            outcome: Outcome::Error,
            evidence: e,
            sim_time_s: 0.0,
            full_scene_fallback: false,
            clearance: None,
        };
    }
    if let Some(c) = &clearance
        && !c.distance.is_finite()
    {
        let mut e = Evidence::new(
            EvidenceKind::SimulationError,
            format!("the simulation produced a non-finite clearance ({}) while {stage}", c.distance),
        );
        e.segment = stage.segment();
        e.waypoint = stage.waypoint();
        return Evaluation {
            outcome: Outcome::Error,
            evidence: e,
            sim_time_s: 0.0,
            full_scene_fallback: false,
            clearance: None,
        };
    }
    Evaluation { outcome, evidence, sim_time_s, full_scene_fallback: false, clearance }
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
        ("clearance", e.clearance),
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
