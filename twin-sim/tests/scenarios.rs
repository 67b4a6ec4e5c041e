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
const APPROACH: usize = 0;
const DESCEND: usize = 1;
const GRASP: usize = 2;
const LIFT: usize = 3;
const DESCEND_TO_GOAL: usize = 5;
const RELEASE: usize = 6;
const RETREAT: usize = 7;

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

    /// The cell file: the reference cell's tolerances, robot and gripper, a 600 x 600 mm bench top at z = 0.
    fn toml(&self) -> String {
        let names: Vec<String> = self.parts.iter().map(|p| format!("{:?}", p.name)).collect();
        let mut t = format!(
            r##"format = 1
name = "scenario"
demonstrated_order = [{}]

[tolerances]
goal_position = 0.001
goal_angle_deg = 1.0
penetration = 0.0005
rest_speed = 0.005
rest_angular_speed_deg = 3.0

[limits]
segment_time = 10.0
settle_time = 1.5

[simulation]
steps_per_second = 240.0
length_unit = 0.01
solver_iterations = 8
gravity = [0.0, 0.0, -9.81]

[robot]
model = "ur5e"
base = {{ position = [0.0, -0.45, 0.0] }}
reach = 0.85
max_tool_speed = 1.0
max_tool_acceleration = 4.0
transit_speed = 0.5
transit_acceleration = 1.5
home = {{ position = [0.0, -0.25, 0.40], rpy_deg = [180.0, 0.0, 0.0] }}

[gripper]
name = "parallel gripper, 60 mm stroke, 45 mm fingers"
open_width = 0.060
closed_width = 0.0
actuation_time = 0.35
tool_point = {{ position = [0.0, 0.0, 0.175] }}
finger = {{ size = [0.020, 0.008, 0.045], tip = 0.0 }}
[gripper.palm]
shape = {{ type = "compound", children = [
  {{ shape = {{ type = "box", size = [0.040, 0.090, 0.030] }}, pose = {{ position = [0.0, 0.0, -0.060] }} }},
  {{ shape = {{ type = "cylinder", radius = 0.035, height = 0.055 }}, pose = {{ position = [0.0, 0.0, -0.1025] }} }},
] }}

[[fixtures]]
name = "bench"
friction = 0.6
restitution = 0.0
colour = "#9c8b73"
pose = {{ position = [0.0, 0.0, -0.02] }}
shape = {{ type = "box", size = [0.6, 0.6, 0.04] }}
"##,
            names.join(", ")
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

/// Evaluates the skill of `name` in the state where the parts `assembled` are in place.
fn evaluate(cell: &Cell, assembled: &[&str], name: &str) -> Evaluation {
    let twin = Twin::new(cell).expect("twin");
    twin.evaluate_skill(state(cell, assembled), id(cell, name))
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

/// The reference cell's penetration tolerance, which every scene here shares.
const PENETRATION: f64 = 0.0005;
const GOAL_POSITION: f64 = 0.001;

// ---------------------------------------------------------------------------------------------------------------
// Scenarios.

/// Where the pegs start, and the hole they go into.
const PEG_START: [f64; 3] = [-0.1, 0.0, 0.0];
const HOLE_AT: [f64; 3] = [0.1, 0.0, 0.0];

/// A 20 mm block with a square hole of `hole` through to the bench, at `HOLE_AT`.
fn block(hole: f64) -> Vec<String> {
    frame(hole, 0.02, 0.02, 0.0)
}

#[test]
fn peg_into_hole_with_clearance_succeeds() {
    // A 20 mm round peg into a 20.8 mm square hole: 0.4 mm per side.
    let mut peg = part("peg", PEG_START, HOLE_AT, vec![cylinder(0.010, 0.050, [0.0, 0.0, 0.025])], PEG_GRIP);
    peg.symmetric = true;
    let cell = Scene::new().fixture("block", HOLE_AT, block(0.0208)).part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    assert_outcome(&e, Outcome::Success, EvidenceKind::None);
    assert!(e.sim_time_s > 0.0, "{e:#?}");
}

#[test]
fn peg_wider_than_its_hole_fails() {
    // A 22 mm square peg over a 20.8 mm hole.
    let peg = part("peg", PEG_START, HOLE_AT, vec![cuboid([0.022, 0.022, 0.050], [0.0, 0.0, 0.025])], PEG_GRIP);
    let cell = Scene::new().fixture("block", HOLE_AT, block(0.0208)).part(peg).cell();
    let e = evaluate(&cell, &[], "peg");
    eprintln!("{e:#?}");
    assert_ne!(e.outcome, Outcome::Success);
}

#[test]
fn scratch_widths() {
    for w in [0.0206, 0.0210, 0.0214, 0.0218, 0.022, 0.023, 0.024, 0.026, 0.030] {
        let peg = part("peg", PEG_START, HOLE_AT, vec![cuboid([w, w, 0.050], [0.0, 0.0, 0.025])], PEG_GRIP);
        let cell = Scene::new().fixture("block", HOLE_AT, block(0.0208)).part(peg).cell();
        let e = evaluate(&cell, &[], "peg");
        eprintln!("{w}: {} {:?} {} z={:?}", e.outcome, e.evidence.kind, e.evidence.message, e.evidence.part_pose.map(|p| p.position[2]));
    }
}

#[test]
fn scratch_map() {
    let loaded = ipc_types::cell::builtin::cranfield().unwrap();
    let twin = Twin::new(&loaded.cell).unwrap();
    let t = std::time::Instant::now();
    let map = twin_sim::explore(&twin, 2, &|_, _| {});
    eprintln!("map in {:?}", t.elapsed());
    eprintln!("{:?}", map.summary());
    let mut lines = Vec::new();
    for p in &map.pairs {
        lines.push(format!("{:?} {} {} {:?}", p.state.0, loaded.cell.part(p.skill).name, p.evaluation.outcome, p.evaluation.evidence.message));
    }
    std::fs::write("/tmp/map.txt", lines.join("\n")).unwrap();
}
