//! The evaluator on small scenes built in code, one test per scenario.
//!
//! Every scene is a cell written as TOML by the builder below: the reference cell's bench, robot and 60 mm parallel
//! gripper, plus the fixtures and parts a scenario needs, each part with a demonstrated pick-and-place skill
//! (approach above, descend, grasp, lift, above goal, descend to goal, release, retreat). The tool points down with
//! the fingers closing along world y (`finger_left` on +y). Part frames sit at the part's bottom centre.

use std::fmt::Write as _;
use std::path::Path;

use ipc_types::cell::Cell;
use ipc_types::{AssemblyState, EvidenceKind, Outcome, PartId};
use twin_sim::{Evaluation, Twin};

// ---------------------------------------------------------------------------------------------------------------
// The scene builder.

/// Indices of the waypoints of `pick_and_place`.
const DESCEND: usize = 1;
const GRASP: usize = 2;
const LIFT: usize = 3;
const DESCEND_TO_GOAL: usize = 5;
const RELEASE: usize = 6;
const RETREAT: usize = 7;

/// The reference cell's tolerances, which every scene shares: contacts deeper than `PENETRATION` are collisions,
/// a part must end within `GOAL_POSITION` of its goal.
const PENETRATION: f64 = 0.0005;
const GOAL_POSITION: f64 = 0.001;

/// The height of the approach, lift, above-goal and retreat waypoints.
const CLEAR: f64 = 0.2;
/// How far above the grasp (and the release) the descents end.
const DESCENT: f64 = 0.03;
/// Where the tool point (the fingertips) holds a 50 mm peg: 30 mm above its bottom, 20 mm of finger on the peg,
/// the palm (45 mm above the tips) 25 mm over the peg's top.
const PEG_GRIP: f64 = 0.03;

/// One waypoint of a skill; `speed` and `acceleration` are those of the move that ends here.
#[derive(Debug, Clone)]
struct Waypoint {
    label: &'static str,
    at: [f64; 3],
    gripper: &'static str,
    speed: f64,
    acceleration: f64,
}

/// The demonstrated skill: the tool at `pick` closes on the part, at `place` it lets go (tool point positions).
fn pick_and_place(pick: [f64; 3], place: [f64; 3]) -> Vec<Waypoint> {
    let [px, py, pz] = pick;
    let [gx, gy, gz] = place;
    let w = |label, at, gripper, speed, acceleration| Waypoint { label, at, gripper, speed, acceleration };
    vec![
        w("approach", [px, py, CLEAR], "open", 0.0, 0.0),
        w("descend", [px, py, pz + DESCENT], "keep", 0.25, 1.2),
        w("grasp", [px, py, pz], "close", 0.05, 0.5),
        w("lift", [px, py, CLEAR], "keep", 0.25, 1.2),
        w("above goal", [gx, gy, CLEAR], "keep", 0.5, 1.5),
        w("descend to goal", [gx, gy, gz + DESCENT], "keep", 0.25, 1.2),
        w("release", [gx, gy, gz], "open", 0.05, 0.5),
        w("retreat", [gx, gy, CLEAR], "keep", 0.25, 1.2),
    ]
}

/// A compound child: a box of full edge lengths `size` centred at `at`.
fn cuboid(size: [f64; 3], at: [f64; 3]) -> String {
    format!("{{ shape = {{ type = \"box\", size = {} }}, pose = {{ position = {} }} }}", v(size), v(at))
}

/// A compound child: an upright cylinder centred at `at`.
fn cylinder(radius: f64, height: f64, at: [f64; 3]) -> String {
    format!(
        "{{ shape = {{ type = \"cylinder\", radius = {radius:?}, height = {height:?} }}, pose = {{ position = {} }} }}",
        v(at)
    )
}

/// A square frame of four walls `height` high around a `hole` x `hole` opening, `wall` thick, standing on z = `base`.
fn frame(hole: f64, wall: f64, height: f64, base: f64) -> Vec<String> {
    let z = base + height / 2.0;
    let offset = hole / 2.0 + wall / 2.0;
    let outer = hole + 2.0 * wall;
    vec![
        cuboid([wall, outer, height], [-offset, 0.0, z]),
        cuboid([wall, outer, height], [offset, 0.0, z]),
        cuboid([hole, wall, height], [0.0, -offset, z]),
        cuboid([hole, wall, height], [0.0, offset, z]),
    ]
}

/// A 20 mm square peg, 50 mm high.
fn square_peg() -> Vec<String> {
    vec![cuboid([0.020, 0.020, 0.050], [0.0, 0.0, 0.025])]
}

fn v([x, y, z]: [f64; 3]) -> String {
    format!("[{x:?}, {y:?}, {z:?}]")
}

#[derive(Debug, Clone)]
struct PartSpec {
    name: &'static str,
    initial: [f64; 3],
    goal: [f64; 3],
    shape: Vec<String>,
    symmetric: bool,
    skill: Vec<Waypoint>,
}

/// A part standing at `initial` on its way to `goal`, picked and placed with the tool `grip` above its bottom.
fn part(name: &'static str, initial: [f64; 3], goal: [f64; 3], shape: Vec<String>, grip: f64) -> PartSpec {
    let above = |[x, y, z]: [f64; 3]| [x, y, z + grip];
    PartSpec { name, initial, goal, shape, symmetric: false, skill: pick_and_place(above(initial), above(goal)) }
}

#[derive(Debug, Clone, Default)]
struct Scene {
    fixtures: Vec<(&'static str, [f64; 3], Vec<String>)>,
    parts: Vec<PartSpec>,
    /// `tolerances.clearance`, written only when above 0.
    clearance: f64,
}

impl Scene {
    fn new() -> Scene {
        Scene::default()
    }

    fn fixture(mut self, name: &'static str, at: [f64; 3], shape: Vec<String>) -> Scene {
        self.fixtures.push((name, at, shape));
        self
    }

    fn part(mut self, part: PartSpec) -> Scene {
        self.parts.push(part);
        self
    }

    fn clearance(mut self, margin: f64) -> Scene {
        self.clearance = margin;
        self
    }

    /// The cell file: the reference cell's tolerances, robot and gripper, a 600 x 600 mm bench top at z = 0.
    fn toml(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| format!("{:?}", p.name)).collect();
        let mut t = format!(
            r##"format = 1
name = "scenario"
demonstrated_order = [{}]

[tolerances]
goal_position = {GOAL_POSITION:?}
goal_angle_deg = 1.0
penetration = {PENETRATION:?}
rest_speed = 0.005
rest_angular_speed_deg = 3.0
{clearance}
{rig}[robot]
model = "ur5e"
base = {{ position = [0.0, -0.45, 0.0] }}
reach = 0.85
max_tool_speed = 1.0
max_tool_acceleration = 4.0
transit_speed = 0.5
transit_acceleration = 1.5
home = {{ position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }}

{gripper}
[[fixtures]]
name = "bench"
friction = 0.6
restitution = 0.0
colour = "#9c8b73"
pose = {{ position = [0.0, 0.0, -0.02] }}
shape = {{ type = "box", size = [0.6, 0.6, 0.04] }}
"##,
            names.join(", "),
            clearance =
                if self.clearance > 0.0 { format!("clearance = {:?}\n", self.clearance) } else { String::new() },
            rig = ipc_types::cell::builtin::STANDARD_SIMULATION_TOML,
            gripper = ipc_types::cell::builtin::STANDARD_GRIPPER_TOML,
        );
        for (name, at, shape) in &self.fixtures {
            let _ = write!(
                t,
                "\n[[fixtures]]\nname = {name:?}\nfriction = 0.6\nrestitution = 0.0\ncolour = \"#505860\"\n\
                 pose = {{ position = {} }}\nshape = {{ type = \"compound\", children = [\n  {},\n] }}\n",
                v(*at),
                shape.join(",\n  ")
            );
        }
        for p in &self.parts {
            let _ = write!(
                t,
                "\n[[parts]]\nname = {:?}\nmass = 0.05\nfriction = 0.5\nrestitution = 0.0\ncolour = \"#c8553d\"\n{}\
                 initial = {{ position = {} }}\ngoal = {{ position = {} }}\n\
                 shape = {{ type = \"compound\", children = [\n  {},\n] }}\n",
                p.name,
                if p.symmetric { "symmetry_axis = \"z\"\n" } else { "" },
                v(p.initial),
                v(p.goal),
                p.shape.join(",\n  ")
            );
        }
        for p in &self.parts {
            let _ = write!(t, "\n[[skills]]\npart = {:?}\nwaypoints = [\n", p.name);
            for (j, w) in p.skill.iter().enumerate() {
                let motion = if j == 0 {
                    String::new()
                } else {
                    format!(", speed = {:?}, acceleration = {:?}", w.speed, w.acceleration)
                };
                let _ = writeln!(
                    t,
                    "  {{ label = {:?}, position = {}, rpy_deg = [180.0, 0.0, 180.0], gripper = {:?}{motion} }},",
                    w.label,
                    v(w.at),
                    w.gripper
                );
            }
            t.push_str("]\n");
        }
        t
    }

    fn cell(&self) -> Cell {
        let text = self.toml();
        match ipc_types::cell::parse(&text, Path::new("scene.toml"), &ipc_types::cell::Embedded(&[])) {
            Ok(loaded) => loaded.cell,
            Err(e) => panic!("the scene does not load: {e}\n{text}"),
        }
    }
}

fn id(cell: &Cell, name: &str) -> PartId {
    cell.part_id(name).unwrap_or_else(|| panic!("no part {name}"))
}

/// Evaluates the skill of `name` in the state where the parts `assembled` are in place, in the scene of its
/// interaction set; every scenario is also a proof of locality: the full scene must answer the same, to the bit.
fn evaluate(cell: &Cell, assembled: &[&str], name: &str) -> Evaluation {
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let (state, skill) = (state(cell, assembled), id(cell, name));
    let local = twin.evaluate_skill(state, skill);
    assert_eq!(
        local,
        twin.evaluate_skill_in_full_scene(state, skill),
        "{name} with {assembled:?}: local and full differ"
    );
    local
}

fn state(cell: &Cell, assembled: &[&str]) -> AssemblyState {
    assembled.iter().fold(AssemblyState::EMPTY, |s, name| s.with(id(cell, name)))
}

fn assert_outcome(e: &Evaluation, outcome: Outcome, kind: EvidenceKind) {
    assert_eq!((e.outcome, e.evidence.kind), (outcome, kind), "{e:#?}");
}

fn assert_pair(e: &Evaluation, mover: &str, solid: &str) {
    let pair = e.evidence.pair.as_ref().unwrap_or_else(|| panic!("no pair: {e:#?}"));
    assert_eq!((pair[0].as_str(), pair[1].as_str()), (mover, solid), "{e:#?}");
}

fn depth(e: &Evaluation) -> f64 {
    e.evidence.depth.unwrap_or_else(|| panic!("no depth: {e:#?}"))
}

// ---------------------------------------------------------------------------------------------------------------
// Scenarios.

/// Where the pegs start, and where they go: on the bench, or into the hole of a block standing there.
const PEG_START: [f64; 3] = [-0.1, 0.0, 0.0];
const PEG_GOAL: [f64; 3] = [0.1, 0.0, 0.0];

/// A 20 mm high block with a square hole of `hole` through to the bench, to stand at `PEG_GOAL`.
fn block(hole: f64) -> Vec<String> {
    frame(hole, 0.02, 0.02, 0.0)
}

#[test]
fn peg_into_hole_with_clearance_succeeds() {
    // A 20 mm round peg into a 20.8 mm square hole: 0.4 mm per side.
    let mut peg = part("peg", PEG_START, PEG_GOAL, vec![cylinder(0.010, 0.050, [0.0, 0.0, 0.025])], PEG_GRIP);
    peg.symmetric = true;
    let cell = Scene::new().fixture("block", PEG_GOAL, block(0.0208)).part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert!(e.sim_time_s > 0.0, "{e:#?}");
}

#[test]
fn peg_wider_than_its_hole_fails() {
    // Square pegs 22 and 23 mm wide over a 20.8 mm hole. Nothing stops the kinematic tool: the held peg is driven
    // down into the hole's walls and comes to rest inside them, more than a millimetre deep, under a millimetre
    // from its goal (the 23 mm peg also under a degree: it used to pass as a success).
    for width in [0.022, 0.023] {
        let shape = vec![cuboid([width, width, 0.050], [0.0, 0.0, 0.025])];
        let peg = part("peg", PEG_START, PEG_GOAL, shape, PEG_GRIP);
        let cell = Scene::new().fixture("block", PEG_GOAL, block(0.0208)).part(peg).cell();
        let e = evaluate(&cell, &[], "peg");
        assert_eq!(e.outcome, Outcome::PostconditionFailed, "{e:#?}");
        assert!(matches!(e.evidence.kind, EvidenceKind::NotAtGoal | EvidenceKind::Contact), "{e:#?}");
        assert_pair(&e, "peg", "block");
        assert!(depth(&e) > PENETRATION, "{e:#?}");
        assert_eq!(e.evidence.waypoint, Some(RELEASE), "{e:#?}");
        assert!(e.evidence.position_error.is_some(), "{e:#?}");
    }
}

#[test]
fn finger_sweeping_through_a_neighbour_is_a_collision() {
    // An 80 mm post stands beside the peg's goal, 5 mm from it on the +y side, where the left finger comes down.
    let post =
        part("post", [0.1, 0.02, 0.0], [0.0, 0.2, 0.0], vec![cuboid([0.02, 0.01, 0.08], [0.0, 0.0, 0.04])], 0.05);
    let peg = part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    let cell = Scene::new().part(peg).part(post).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::Collision, EvidenceKind::Contact);
    assert_pair(&e, "finger_left", "post");
    assert_eq!(e.evidence.segment, Some(DESCEND_TO_GOAL), "{e:#?}");
    assert_eq!(e.evidence.segment_label.as_deref(), Some("descend to goal"), "{e:#?}");
    assert!(depth(&e) > PENETRATION, "{e:#?}");
}

#[test]
fn finger_closing_onto_a_neighbour_is_a_collision() {
    // A 6 mm spacer stands 5 mm beside the peg on the +y side: clear of the open finger (pad 30 mm off the peg's
    // centre), inside its closing stroke.
    let spacer = part(
        "spacer",
        [-0.1, 0.018, 0.0],
        [0.0, 0.2, 0.0],
        vec![cuboid([0.02, 0.006, 0.045], [0.0, 0.0, 0.0225])],
        0.0,
    );
    let peg = part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    let cell = Scene::new().part(peg).part(spacer).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::Collision, EvidenceKind::Contact);
    assert_pair(&e, "finger_left", "spacer");
    assert_eq!(e.evidence.waypoint, Some(GRASP), "{e:#?}");
    assert_eq!(e.evidence.segment, None, "{e:#?}");
    assert!(depth(&e) > PENETRATION, "{e:#?}");
    let opening = e.evidence.gripper_opening.expect("opening");
    assert!(opening < 0.060 && opening > 0.020, "the fingers were closing: {e:#?}");
}

#[test]
fn part_released_over_nothing_fails_its_postcondition() {
    // The goal is 50 mm above the bench with nothing under it: the peg falls when let go.
    let peg = part("peg", PEG_START, [0.1, 0.0, 0.05], square_peg(), PEG_GRIP);
    let cell = Scene::new().part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::PostconditionFailed, EvidenceKind::NotAtGoal);
    assert_eq!(e.evidence.waypoint, Some(RELEASE), "{e:#?}");
    let error = e.evidence.position_error.expect("position error");
    assert!(error > GOAL_POSITION, "{e:#?}");
    let fell = e.evidence.part_pose.expect("part pose").position[2];
    assert!(fell < 0.05 - GOAL_POSITION, "the peg should have dropped: {e:#?}");
}

#[test]
fn part_not_between_the_fingers_fails_the_grasp() {
    // The grasp is demonstrated 30 mm off along x: the 20 mm fingers close beside the peg, onto nothing.
    let mut peg = part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    for w in &mut peg.skill[DESCEND..=GRASP] {
        w.at[0] += 0.03;
    }
    let cell = Scene::new().part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::PostconditionFailed, EvidenceKind::GraspMissed);
    assert_eq!(e.evidence.waypoint, Some(GRASP), "{e:#?}");
    assert_eq!(e.evidence.pair, None, "{e:#?}");
}

#[test]
fn waypoint_beyond_reach_times_out() {
    // The lift goes 0.9 m up: about 1 m from the robot base, whose reach is 0.85 m.
    let mut peg = part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    peg.skill[LIFT].at[2] = 0.9;
    let cell = Scene::new().part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::WaypointTimeout, EvidenceKind::OutOfReach);
    assert_eq!(e.evidence.waypoint, Some(LIFT), "{e:#?}");
    assert!(e.evidence.gripper_pose.is_some(), "{e:#?}");
    assert_eq!(e.sim_time_s, 0.0, "nothing moves before the reach is checked: {e:#?}");
}

#[test]
fn already_assembled_part_fails_its_precondition() {
    let cell = Scene::new().part(part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP)).cell();
    let e = evaluate(&cell, &["peg"], "peg");
    assert_outcome(&e, Outcome::PreconditionFailed, EvidenceKind::AlreadyAssembled);
    assert_eq!(e.evidence.pair, None, "{e:#?}");
    assert_eq!(e.sim_time_s, 0.0, "{e:#?}");

    // The other precondition: a part cannot be where something else has been assembled.
    let a = part("peg_a", PEG_START, [-0.1, 0.005, 0.0], square_peg(), PEG_GRIP);
    let b = part("peg_b", [-0.1, 0.0, 0.0], PEG_GOAL, square_peg(), PEG_GRIP);
    let cell = Scene::new().part(a).part(b).cell();
    let e = evaluate(&cell, &["peg_a"], "peg_b");
    assert_outcome(&e, Outcome::PreconditionFailed, EvidenceKind::InitialPoseBlocked);
    assert_pair(&e, "peg_b", "peg_a");
    assert!(depth(&e) > PENETRATION, "{e:#?}");
}

#[test]
fn a_transit_after_a_skill_whose_part_is_not_assembled_names_that_precondition() {
    let a = part("peg_a", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    let b = part("peg_b", [0.1, 0.3, 0.0], [-0.1, 0.3, 0.0], square_peg(), PEG_GRIP);
    let cell = Scene::new().part(a).part(b).cell();
    let twin = Twin::new(&cell).expect("twin");
    let e = twin.evaluate_transit(AssemblyState::EMPTY, Some(id(&cell, "peg_a")), id(&cell, "peg_b"));
    assert_outcome(&e, Outcome::PreconditionFailed, EvidenceKind::PreviousNotAssembled);
    assert!(e.evidence.message.contains("needs peg_a assembled"), "{e:#?}");
}

/// A 30 x 20 x 10 mm tile picked off the bench and placed on a plate fixture, the fingertips `below` its bottom.
fn tile_scene(below: f64) -> Cell {
    let plate = vec![cuboid([0.1, 0.1, 0.01], [0.0, 0.0, 0.005])];
    let tile = part("tile", PEG_START, [0.1, 0.0, 0.01], vec![cuboid([0.03, 0.02, 0.01], [0.0, 0.0, 0.005])], -below);
    Scene::new().fixture("plate", [0.1, 0.0, 0.0], plate).part(tile).cell()
}

#[test]
fn contact_within_tolerance_is_not_a_collision() {
    // The fingertips reach 0.3 mm below the tile: they graze the bench at the grasp and the plate (the goal
    // surface) at the release, less deep than the 0.5 mm tolerance.
    let cell = tile_scene(0.0003);
    let e = evaluate(&cell, &[], "tile");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);

    // 0.8 mm is beyond it: the fingers dig into the bench on the way down to the grasp.
    let cell = tile_scene(0.0008);
    let e = evaluate(&cell, &[], "tile");
    assert_outcome(&e, Outcome::Collision, EvidenceKind::Contact);
    let pair = e.evidence.pair.clone().expect("pair");
    assert!(pair[0].starts_with("finger_") && pair[1] == "bench", "{e:#?}");
    assert_eq!(e.evidence.segment, Some(GRASP), "{e:#?}");
    let d = depth(&e);
    assert!(d > PENETRATION && d < 0.0009, "{e:#?}");
}

#[test]
fn lifting_a_part_off_its_tray_is_not_a_collision() {
    // The peg stands in a tray's pocket: a 5 mm floor and a 5 mm rim around it with 0.2 mm play per side, all
    // within the touching distance of the peg at its initial pose.
    let mut tray = vec![cuboid([0.08, 0.08, 0.005], [0.0, 0.0, 0.0025])];
    tray.extend(frame(0.0204, 0.01, 0.005, 0.005));
    let peg = part("peg", [-0.1, 0.0, 0.005], PEG_GOAL, square_peg(), PEG_GRIP);
    let cell = Scene::new().fixture("tray", [-0.1, 0.0, 0.0], tray).part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
}

#[test]
fn transit_through_a_placed_part_is_a_collision() {
    // peg_a's skill forgets its retreat: it ends with the open fingers around the placed peg, 30 mm above the
    // bench. The straight transit to peg_b's approach, 300 mm away along +y and rising, drags the trailing
    // finger through peg_a.
    let a = part("peg_a", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    let b = part("peg_b", [0.1, 0.3, 0.0], [-0.1, 0.3, 0.0], square_peg(), PEG_GRIP);
    let mut forgetful = a.clone();
    forgetful.skill.truncate(RETREAT);
    let cell = Scene::new().part(forgetful).part(b.clone()).cell();
    let twin = Twin::new(&cell).expect("twin");
    let (a_id, b_id) = (id(&cell, "peg_a"), id(&cell, "peg_b"));
    let placed = state(&cell, &["peg_a"]);

    // The skill itself succeeds: the peg is in place, the fingers open beside it.
    let e = twin.evaluate_skill(AssemblyState::EMPTY, a_id);
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    let e = twin.evaluate_transit(placed, Some(a_id), b_id);
    assert_outcome(&e, Outcome::Collision, EvidenceKind::Contact);
    assert_pair(&e, "finger_right", "peg_a");
    assert!(depth(&e) > PENETRATION, "{e:#?}");
    assert!(e.evidence.segment_label.as_deref().is_some_and(|l| l.contains("transit")), "{e:#?}");

    // With the retreat the same transit starts 200 mm up and is clear.
    let cell = Scene::new().part(a).part(b).cell();
    let twin = Twin::new(&cell).expect("twin");
    let e = twin.evaluate_transit(placed, Some(a_id), b_id);
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
}

// ---------------------------------------------------------------------------------------------------------------
// The reference cell.

#[test]
fn reference_cell_evaluations_are_deterministic() {
    let loaded = ipc_types::cell::builtin::cranfield().expect("reference cell");
    let twin = Twin::new(&loaded.cell).expect("twin");
    let first = twin_sim::explore(&twin, 2, &|_, _| {});
    let second = twin_sim::explore(&twin, 2, &|_, _| {});
    assert!(!first.pairs.is_empty());
    assert_eq!(first.pairs.len(), second.pairs.len());
    for (a, b) in first.pairs.iter().zip(&second.pairs) {
        assert_eq!((a.state, a.skill), (b.state, b.skill));
        assert_eq!(a.evaluation, b.evaluation, "state {:?}, skill {:?}", a.state, a.skill);
    }
}

#[test]
fn reference_cell_demonstrated_order_fails_at_the_pendulum() {
    let loaded = ipc_types::cell::builtin::cranfield().expect("reference cell");
    let cell = &loaded.cell;
    let twin = Twin::new(cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let mut state = AssemblyState::EMPTY;
    for &skill in &cell.demonstrated_order {
        let e = twin.evaluate_skill(state, skill);
        let name = &cell.part(skill).name;
        if name == "pendulum" {
            assert_outcome(&e, Outcome::Collision, EvidenceKind::Contact);
            let pair = e.evidence.pair.clone().expect("pair");
            assert!(pair[0].starts_with("finger_"), "{e:#?}");
            assert!(pair[1] == "round_peg_left" || pair[1] == "round_peg_right", "{e:#?}");
            assert!(depth(&e) > PENETRATION, "{e:#?}");
            return;
        }
        assert_outcome(&e, Outcome::Success, EvidenceKind::None);
        state = state.with(skill);
    }
    panic!("the demonstrated order has no pendulum");
}

// ---------------------------------------------------------------------------------------------------------------
// Locality: groups that never interact.

#[test]
fn pegs_far_apart_form_groups_whose_figures_compose() {
    // Three pegs, each into its own block, 200 mm apart: no skill of one comes near another's parts.
    let mut scene = Scene::new();
    for (i, name) in ["peg_a", "peg_b", "peg_c"].into_iter().enumerate() {
        let x = -0.2 + 0.2 * i as f64;
        let fixture = ["block_a", "block_b", "block_c"][i];
        let mut peg =
            part(name, [x, -0.15, 0.0], [x, 0.1, 0.0], vec![cylinder(0.010, 0.050, [0.0, 0.0, 0.025])], PEG_GRIP);
        peg.symmetric = true;
        scene = scene.fixture(fixture, [x, 0.1, 0.0], block(0.0208)).part(peg);
    }
    let cell = scene.cell();
    let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    let keyed = twin_sim::explore_by_keys(&twin, 2, &twin_sim::key_map::Limits::default(), &|_, _| {});
    assert_eq!(keyed.groups.len(), 3, "{:?}", keyed.groups);
    assert_eq!(keyed.evaluations(), 3, "one key per peg: nothing else can change its outcome");
    let full = twin_sim::explore(&twin, 2, &|_, _| {}).summary();
    let counts = keyed.counts();
    let exact = |f: &twin_sim::key_map::Figure| f.exact.as_ref().map(|n| n.to_string());
    assert_eq!(exact(&counts.complete_sequences), Some("6".to_string()));
    assert_eq!(exact(&counts.complete_sequences), Some(full.complete_sequences.to_string()));
    assert_eq!(exact(&counts.reachable_states), Some(full.reachable_states.to_string()));
    assert_eq!(exact(&counts.feasible_pairs), Some(full.feasible_pairs.to_string()));
    assert_eq!(exact(&counts.pairs_on_complete_paths), Some(full.pairs_on_complete_paths.to_string()));
    assert_eq!(exact(&counts.pairs_answered), Some(full.evaluations.to_string()));
}

// ---------------------------------------------------------------------------------------------------------------
// The clearance margin.

/// A peg waiting beside a block in the kit: the block stands on the +y side of the peg's initial pose, its face
/// `gap` beyond the outer face of the open left finger as the gripper comes down on the peg, so the finger passes
/// the block at exactly `gap` on the grasp segment while the block is still there. The gripper's opening and finger
/// are read from the cell itself. The block (40 mm high, 50 mm deep along y) is held across its depth, its own
/// fingers 16 mm from the peg, and goes far away.
fn peg_beside_a_block(gap: f64, margin: f64) -> Cell {
    let bare = Scene::new().part(part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP)).cell();
    let gripper = &bare.gripper;
    let finger_outer = gripper.open_width / 2.0 + gripper.finger.size.y;
    let depth = 0.05;
    let block_y = PEG_START[1] + finger_outer + gap + depth / 2.0;
    let block = part(
        "block",
        [PEG_START[0], block_y, 0.0],
        [0.0, 0.2, 0.0],
        vec![cuboid([0.04, depth, 0.04], [0.0, 0.0, 0.02])],
        0.02,
    );
    let peg = part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP);
    Scene::new().part(peg).part(block).clearance(margin).cell()
}

fn clearance_of(e: &Evaluation) -> f64 {
    e.clearance.as_ref().map(|c| c.distance).unwrap_or_else(|| panic!("no clearance measured: {e:#?}"))
}

#[test]
fn a_finger_passing_a_neighbour_closer_than_the_margin_is_tight_and_further_passes() {
    let gap = 0.0005;
    // Without a margin nothing is measured and the skill passes, as before margins existed.
    let e = evaluate(&peg_beside_a_block(gap, 0.0), &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert_eq!(e.clearance, None, "{e:#?}");

    // A margin under the gap: a success that says how close it came, to the micrometre of the geometry.
    let e = evaluate(&peg_beside_a_block(gap, 0.0004), &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert!((clearance_of(&e) - gap).abs() < 1e-6, "{e:#?}");
    let c = e.clearance.as_ref().unwrap_or_else(|| panic!("measured"));
    assert_eq!((c.pair[0].as_str(), c.pair[1].as_str(), c.segment), ("finger_left", "block", Some(GRASP)));

    // A margin over it: tight, with the clearance, the pair and the segment in the evidence.
    let e = evaluate(&peg_beside_a_block(gap, 0.002), &[], "peg");
    assert_outcome(&e, Outcome::Tight, EvidenceKind::Clearance);
    assert_pair(&e, "finger_left", "block");
    assert_eq!(e.evidence.segment, Some(GRASP), "{e:#?}");
    let measured = e.evidence.clearance.unwrap_or_else(|| panic!("no clearance in the evidence: {e:#?}"));
    assert!((measured - gap).abs() < 1e-6, "{e:#?}");
    assert_eq!(
        e.evidence.message, "peg: finger_left passes 0.50 mm from block on segment 2 (grasp); margin 2.00 mm",
        "{e:#?}"
    );

    // A pass designed at the margin itself clears it, whatever the rounding of the distance.
    let at_margin = evaluate(&peg_beside_a_block(0.002, 0.002), &[], "peg");
    assert_outcome(&at_margin, Outcome::Success, EvidenceKind::None);
    assert!((clearance_of(&at_margin) - 0.002).abs() < 1e-6, "{at_margin:#?}");

    // The same pair in the same state answers the same, bit for bit, from a twin made afresh.
    let cell = peg_beside_a_block(gap, 0.002);
    let again = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
    assert_eq!(again.evaluate_skill(AssemblyState::EMPTY, id(&cell, "peg")), e);

    // The worker allows the peg under the margin: it passes, still measured; the block keeps the margin.
    let mut allowed = peg_beside_a_block(gap, 0.002);
    allowed.tolerances.allow_tight = AssemblyState::EMPTY.with(id(&allowed, "peg"));
    let e = evaluate(&allowed, &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert!((clearance_of(&e) - gap).abs() < 1e-6, "{e:#?}");
    assert_eq!(allowed.tolerances.margin_of(id(&allowed, "block")), 0.002);
}

#[test]
fn intended_contacts_are_not_clearances() {
    // With the block gone, nothing is near the peg's path but what the cell puts it on: the fingers on the peg
    // they hold, the peg on the bench it is lifted from and set down on.
    let e = evaluate(&peg_beside_a_block(0.0005, 0.002), &["block"], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert_eq!(e.clearance, None, "{e:#?}");
    // The block's own skill, its fingers 16 mm from the peg whether the peg is still there or not.
    for assembled in [&[][..], &["peg"][..]] {
        let e = evaluate(&peg_beside_a_block(0.0005, 0.002), assembled, "block");
        assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    }
}

#[test]
fn under_a_margin_the_neighbour_decides_the_order_in_the_map() {
    let sequences = |margin: f64| {
        let cell = peg_beside_a_block(0.0005, margin);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
        let map = twin_sim::explore_by_keys(&twin, 2, &twin_sim::key_map::Limits::default(), &|_, _| {});
        let name = |p: PartId| cell.part(p).name.clone();
        let words: Vec<String> = map.rules().iter().map(|(skill, rule)| rule.words(&name(*skill), &name)).collect();
        (map.counts().complete_sequences.exact.map(|n| n.to_string()), words)
    };
    let (free, _) = sequences(0.0004);
    assert_eq!(free, Some("2".to_string()), "either order clears the margin");
    let (tight, words) = sequences(0.002);
    assert_eq!(tight, Some("1".to_string()), "only the block before the peg: {words:?}");
    assert!(words.iter().any(|w| w.starts_with("peg") && w.contains("block")), "{words:?}");
}

#[test]
fn a_transit_passing_over_a_post_closer_than_the_margin_is_tight() {
    // The transit from the peg's retreat (200 mm up at x = 0.1) to the cube's approach (200 mm up at x = -0.2) is
    // level: the open left finger's bottom face slides over a post under its path, the post's top `gap` below it.
    let gap = 0.0005;
    let scene = |margin: f64| {
        let bare = Scene::new().part(part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP)).cell();
        let gripper = &bare.gripper;
        let finger_y = gripper.open_width / 2.0 + gripper.finger.size.y / 2.0;
        let height = CLEAR - gripper.finger.tip - gap;
        let post = vec![cuboid([0.02, 0.004, height], [0.0, 0.0, height / 2.0])];
        let cube = part("cube", [-0.2, 0.0, 0.0], [-0.2, 0.15, 0.0], square_peg(), PEG_GRIP);
        Scene::new()
            .fixture("post", [0.0, finger_y, 0.0], post)
            .part(part("peg", PEG_START, PEG_GOAL, square_peg(), PEG_GRIP))
            .part(cube)
            .clearance(margin)
            .cell()
    };
    for (margin, tight) in [(0.0004, false), (0.002, true)] {
        let cell = scene(margin);
        let twin = Twin::new(&cell).unwrap_or_else(|e| panic!("no twin: {e}"));
        let (peg, cube) = (id(&cell, "peg"), id(&cell, "cube"));
        let placed = state(&cell, &["peg"]);
        let e = twin.evaluate_transit(placed, Some(peg), cube);
        assert_eq!(e, twin.evaluate_transit_in_full_scene(placed, Some(peg), cube), "local and full differ");
        assert!((clearance_of(&e) - gap).abs() < 1e-6, "{e:#?}");
        if tight {
            assert_outcome(&e, Outcome::Tight, EvidenceKind::Clearance);
            assert_pair(&e, "finger_left", "post");
            assert_eq!(
                e.evidence.message,
                "cube: finger_left passes 0.50 mm from post on the transit from the end of peg to cube; margin 2.00 mm"
            );
        } else {
            assert_outcome(&e, Outcome::Success, EvidenceKind::None);
        }
    }
}
