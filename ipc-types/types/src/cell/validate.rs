//! From the file as written to the model: every check a cell must pass, each finding pointed at its field.
//!
//! Checks collect findings rather than stopping at the first, so that one `twinplan check` lists everything an
//! integrator has to fix. A model is only built when there is no finding at all.

use std::collections::HashMap;

use nalgebra::Vector3;

use super::checker::Checker;
use super::diagnostic::{Diagnostic, line_column};
use super::file::*;
use super::locate::FieldPath;
use super::mesh::load_mesh;
use super::model::*;
use super::pose::pose_from;
use crate::ids::{AssemblyState, MAX_PARTS, PartId};

fn is_name(s: &str, extra: &[char]) -> bool {
    let mut chars = s.chars();
    matches!(chars.next(), Some('a'..='z'))
        && chars.all(|c| c.is_ascii_lowercase() || c.is_ascii_digit() || c == '_' || extra.contains(&c))
}

/// The checks of single values that the file's sections share.
impl Checker<'_> {
    fn positive(&mut self, path: &FieldPath, value: f64) -> f64 {
        if value.is_finite() && value <= 0.0 {
            self.error(path, format!("must be greater than zero, got {value}"));
        }
        value
    }

    fn non_negative(&mut self, path: &FieldPath, value: f64) -> f64 {
        if value.is_finite() && value < 0.0 {
            self.error(path, format!("must not be negative, got {value}"));
        }
        value
    }

    fn pose(&mut self, path: &FieldPath, p: &PoseFile) -> Pose {
        self.rotation(path, p.position, p.rpy_deg, p.quaternion_wxyz)
    }

    fn rotation(
        &mut self,
        path: &FieldPath,
        position: [f64; 3],
        rpy: Option<[f64; 3]>,
        quaternion: Option<[f64; 4]>,
    ) -> Pose {
        match pose_from(position, rpy, quaternion) {
            Ok(pose) => pose,
            Err(problem) => {
                let field = if quaternion.is_some() { path.key("quaternion_wxyz") } else { path.clone() };
                self.error(&field, problem.to_string());
                Pose::identity()
            }
        }
    }

    fn colour(&mut self, path: &FieldPath, colour: &str) -> String {
        let ok = colour.len() == 7
            && colour.starts_with('#')
            && colour.get(1..).is_some_and(|hex| hex.chars().all(|c| c.is_ascii_hexdigit()));
        if !ok {
            self.error(path, format!("a colour is written #rrggbb, got {colour:?}"));
        }
        colour.to_ascii_lowercase()
    }

    fn primitive(&mut self, path: &FieldPath, shape: &ShapeFile) -> Option<Primitive> {
        match shape {
            ShapeFile::Box { size } => {
                for (i, v) in size.iter().enumerate() {
                    self.positive(&path.key("size").index(i), *v);
                }
                Some(Primitive::Box { size: Vector3::from(*size) })
            }
            ShapeFile::Cylinder { radius, height } => {
                self.positive(&path.key("radius"), *radius);
                self.positive(&path.key("height"), *height);
                Some(Primitive::Cylinder { radius: *radius, height: *height })
            }
            ShapeFile::Compound { .. } | ShapeFile::Mesh { .. } => {
                self.error(&path.key("type"), "a compound's children are boxes or cylinders");
                None
            }
        }
    }

    fn shape(&mut self, path: &FieldPath, shape: &ShapeFile) -> Shape {
        match shape {
            ShapeFile::Box { .. } | ShapeFile::Cylinder { .. } => {
                let p = self.primitive(path, shape);
                Shape::Primitive(p.unwrap_or(Primitive::Box { size: Vector3::repeat(1.0) }))
            }
            ShapeFile::Compound { children } => {
                if children.is_empty() {
                    self.error(&path.key("children"), "a compound needs at least one child");
                }
                let mut out = Vec::with_capacity(children.len());
                for (i, child) in children.iter().enumerate() {
                    let child_path = path.key("children").index(i);
                    let pose = match &child.pose {
                        Some(p) => self.pose(&child_path.key("pose"), p),
                        None => Pose::identity(),
                    };
                    if let Some(p) = self.primitive(&child_path.key("shape"), &child.shape) {
                        out.push((pose, p));
                    }
                }
                Shape::Compound(out)
            }
            ShapeFile::Mesh { path: source, scale } => {
                self.positive(&path.key("scale"), *scale);
                let field = path.key("path");
                let bytes = match self.files.read(source) {
                    Ok(bytes) => bytes,
                    Err(e) => {
                        self.error(&field, format!("cannot read mesh file {source:?}: {e}"));
                        return Shape::Mesh(Mesh { source: source.clone(), vertices: vec![], triangles: vec![] });
                    }
                };
                match load_mesh(source, &bytes, *scale) {
                    Ok(mesh) => Shape::Mesh(mesh),
                    Err(problem) => {
                        self.error(&field, format!("mesh {source:?}: {problem}"));
                        Shape::Mesh(Mesh { source: source.clone(), vertices: vec![], triangles: vec![] })
                    }
                }
            }
        }
    }
}

/// Checks `file` and, when nothing is wrong, builds the model (fingerprints still unset: `mod.rs` adds them).
pub(crate) fn validate(c: &mut Checker<'_>, file: &CellFile) -> Option<Cell> {
    let root = FieldPath::root();
    for (field, span) in c.doc.non_finite_numbers() {
        let (line, column) = line_column(c.text, span.start);
        c.errors.push(Diagnostic {
            file: c.file.clone(),
            line,
            column,
            field,
            message: "must be a finite number, not nan or inf".into(),
        });
    }
    if file.format != 1 {
        c.error(&root.key("format"), format!("this twinplan reads cell format 1, the file says {}", file.format));
    }
    if !is_name(&file.name, &['-']) {
        c.error(&root.key("name"), format!("a cell name is [a-z][a-z0-9_-]*, got {:?}", file.name));
    }

    let tolerances = Tolerances { allow_tight: allowed_tight(c, file), ..tolerances(c, &file.tolerances) };
    let uncertainty = file.uncertainty.as_ref().map(|u| uncertainty(c, u, tolerances.goal_position));
    let limits = limits(c, &file.limits);
    let simulation = simulation(c, &file.simulation);
    let robot = robot(c, &file.robot);
    let gripper = gripper(c, &file.gripper);

    // Parts: ids are positions, names are unique among parts and fixtures (evidence names colliders by name).
    let parts_path = root.key("parts");
    if file.parts.is_empty() {
        c.error(&parts_path, "a cell needs at least one part");
    }
    if file.parts.len() > MAX_PARTS {
        c.error(
            &parts_path.index(MAX_PARTS),
            format!(
                "a cell has at most {MAX_PARTS} parts: assembly states are 128-bit sets, one bit a part; this one \
                 has {}",
                file.parts.len()
            ),
        );
    }
    let mut names: HashMap<&str, FieldPath> = HashMap::new();
    let mut inputs: HashMap<u8, FieldPath> = HashMap::new();
    let mut parts = Vec::with_capacity(file.parts.len());
    for (i, p) in file.parts.iter().enumerate() {
        let path = parts_path.index(i);
        if !is_name(&p.name, &[]) {
            c.error(&path.key("name"), format!("a part name is [a-z][a-z0-9_]*, got {:?}", p.name));
        }
        if let Some(first) = names.get(p.name.as_str()) {
            let first = first.render();
            c.error(&path.key("name"), format!("the name {:?} is already used by {first}", p.name));
        } else {
            names.insert(&p.name, path.clone());
        }
        parts.push(Part {
            name: p.name.clone(),
            mass: c.positive(&path.key("mass"), p.mass),
            friction: c.non_negative(&path.key("friction"), p.friction),
            restitution: restitution(c, &path.key("restitution"), p.restitution),
            colour: c.colour(&path.key("colour"), &p.colour),
            symmetry_axis: p.symmetry_axis.map(|a| match a {
                AxisFile::X => Axis::X,
                AxisFile::Y => Axis::Y,
                AxisFile::Z => Axis::Z,
            }),
            initial: c.pose(&path.key("initial"), &p.initial),
            goal: c.pose(&path.key("goal"), &p.goal),
            shape: c.shape(&path.key("shape"), &p.shape),
            available_at: match p.available_at {
                AvailableAtFile::Seconds(s) => c.non_negative(&path.key("available_at"), s),
                AvailableAtFile::Learned => 0.0,
            },
            learned_arrival: learned_arrival(c, &path, p),
            present_input: present_input(c, &path.key("present_input"), p.present_input, &mut inputs),
        });
    }

    let mut fixtures = Vec::with_capacity(file.fixtures.len());
    for (i, f) in file.fixtures.iter().enumerate() {
        let path = root.key("fixtures").index(i);
        if !is_name(&f.name, &[]) {
            c.error(&path.key("name"), format!("a fixture name is [a-z][a-z0-9_]*, got {:?}", f.name));
        }
        if let Some(first) = names.get(f.name.as_str()) {
            let first = first.render();
            c.error(&path.key("name"), format!("the name {:?} is already used by {first}", f.name));
        } else {
            names.insert(&f.name, path.clone());
        }
        fixtures.push(Fixture {
            name: f.name.clone(),
            friction: c.non_negative(&path.key("friction"), f.friction),
            restitution: restitution(c, &path.key("restitution"), f.restitution),
            colour: c.colour(&path.key("colour"), &f.colour),
            pose: c.pose(&path.key("pose"), &f.pose),
            shape: c.shape(&path.key("shape"), &f.shape),
        });
    }

    let skills = skills(c, file, &robot);
    let demonstrated_order = demonstrated_order(c, file);

    if !c.errors.is_empty() {
        return None;
    }
    let cell = Cell {
        name: file.name.clone(),
        description: file.description.clone(),
        parts,
        fixtures,
        gripper,
        robot,
        skills: skills?,
        demonstrated_order,
        tolerances,
        uncertainty,
        limits,
        simulation,
        fingerprint: super::Fingerprint([0; 32]),
        motion_fingerprint: super::Fingerprint([0; 32]),
    };
    // Plausibility needs finite, positive numbers and resolved poses: it runs on the model, once it exists.
    super::plausible::check(c, file, &cell);
    c.errors.is_empty().then_some(cell)
}

/// `available_at = "learned"` learns from what the part's presence input measured: without one nothing would.
fn learned_arrival(c: &mut Checker<'_>, path: &FieldPath, p: &PartFile) -> bool {
    let learned = p.available_at == AvailableAtFile::Learned;
    if learned && p.present_input.is_none() {
        c.error(
            &path.key("available_at"),
            "\"learned\" learns from the arrivals the part's `present_input` measures: give the part one",
        );
    }
    learned
}

/// The highest digital input a part's presence can be read on: RTDE's `actual_digital_input_bits` holds the
/// standard inputs 0-7, the configurable 8-15 and the tool's 16-17.
pub const MAX_PRESENT_INPUT: u8 = 17;

/// A part's `present_input`: one input of the controller, and no two parts on one (a high input would say two
/// kits are full).
fn present_input(
    c: &mut Checker<'_>,
    path: &FieldPath,
    value: Option<i64>,
    taken: &mut HashMap<u8, FieldPath>,
) -> Option<u8> {
    let value = value?;
    let Some(input) = u8::try_from(value).ok().filter(|n| *n <= MAX_PRESENT_INPUT) else {
        c.error(
            path,
            format!(
                "a digital input of the controller is 0 to {MAX_PRESENT_INPUT} (standard 0-7, configurable 8-15, \
                 tool 16-17), got {value}"
            ),
        );
        return None;
    };
    if let Some(first) = taken.get(&input) {
        let first = first.render();
        c.error(path, format!("input {input} already signals the part of {first}: one input, one kit"));
    } else {
        taken.insert(input, path.clone());
    }
    Some(input)
}

fn restitution(c: &mut Checker<'_>, path: &FieldPath, value: f64) -> f64 {
    if value.is_finite() && !(0.0..=1.0).contains(&value) {
        c.error(path, format!("a restitution lies between 0 and 1, got {value}"));
    }
    value
}

fn tolerances(c: &mut Checker<'_>, t: &TolerancesFile) -> Tolerances {
    let path = FieldPath::root().key("tolerances");
    Tolerances {
        goal_position: c.positive(&path.key("goal_position"), t.goal_position),
        goal_angle: c.positive(&path.key("goal_angle_deg"), t.goal_angle_deg).to_radians(),
        penetration: c.positive(&path.key("penetration"), t.penetration),
        rest_speed: c.positive(&path.key("rest_speed"), t.rest_speed),
        rest_angular_speed: c.positive(&path.key("rest_angular_speed_deg"), t.rest_angular_speed_deg).to_radians(),
        clearance: c.non_negative(&path.key("clearance"), t.clearance),
        allow_tight: AssemblyState::EMPTY,
    }
}

/// The parts named in `tolerances.allow_tight`, each once, under a margin that is there to allow.
fn allowed_tight(c: &mut Checker<'_>, file: &CellFile) -> AssemblyState {
    let path = FieldPath::root().key("tolerances").key("allow_tight");
    let t = &file.tolerances;
    if !t.allow_tight.is_empty() && t.clearance <= 0.0 {
        c.error(&path, "allows skills under a clearance margin, but the cell keeps none (`clearance` is 0)");
    }
    let mut allowed = AssemblyState::EMPTY;
    for (i, name) in t.allow_tight.iter().enumerate() {
        match file.parts.iter().position(|p| &p.name == name).and_then(|id| u8::try_from(id).ok()) {
            None => c.error(&path.index(i), format!("there is no part called {name:?}")),
            Some(id) if allowed.contains(PartId(id)) => c.error(&path.index(i), format!("{name:?} appears twice")),
            Some(id) => allowed = allowed.with(PartId(id)),
        }
    }
    allowed
}

fn uncertainty(c: &mut Checker<'_>, u: &UncertaintyFile, goal_position: f64) -> Uncertainty {
    let path = FieldPath::root().key("uncertainty");
    let position = c.non_negative(&path.key("position"), u.position);
    let angle_deg = c.non_negative(&path.key("angle_deg"), u.angle_deg);
    if angle_deg.is_finite() && angle_deg > 45.0 {
        c.error(
            &path.key("angle_deg"),
            format!("a kit pose off by more than 45 degrees is not a placement error, got {angle_deg}"),
        );
    }
    let placed_position = c.non_negative(&path.key("placed_position"), u.placed_position);
    if placed_position.is_finite() && goal_position.is_finite() && placed_position > goal_position {
        c.error(
            &path.key("placed_position"),
            format!(
                "a placed part off its goal by more than tolerances.goal_position ({goal_position} m) would have \
                 failed its own skill, got {placed_position}"
            ),
        );
    }
    if u.samples == 0 {
        c.error(&path.key("samples"), "must be at least 1: an uncertainty is judged on its samples");
    }
    if u.samples > MAX_SAMPLES {
        c.error(
            &path.key("samples"),
            format!("at most {MAX_SAMPLES} samples: each multiplies every evaluation, got {}", u.samples),
        );
    }
    let fraction = u.required_fraction;
    if fraction.is_finite() && !(fraction > 0.0 && fraction <= 1.0) {
        c.error(&path.key("required_fraction"), format!("a fraction of the samples lies in (0, 1], got {fraction}"));
    }
    Uncertainty {
        position,
        angle: angle_deg.to_radians(),
        placed_position,
        samples: u.samples,
        required_fraction: fraction,
        seed: u.seed,
    }
}

/// Each sample is a whole evaluation more for every key: past this a map would take days.
const MAX_SAMPLES: u32 = 256;

fn limits(c: &mut Checker<'_>, l: &LimitsFile) -> Limits {
    let path = FieldPath::root().key("limits");
    Limits {
        segment_time: c.positive(&path.key("segment_time"), l.segment_time),
        settle_time: c.positive(&path.key("settle_time"), l.settle_time),
    }
}

fn simulation(c: &mut Checker<'_>, s: &SimulationFile) -> Simulation {
    let path = FieldPath::root().key("simulation");
    let steps = c.positive(&path.key("steps_per_second"), s.steps_per_second);
    if steps.is_finite() && steps > 0.0 && !(30.0..=100_000.0).contains(&steps) {
        c.error(&path.key("steps_per_second"), format!("use between 30 and 100000 steps per second, got {steps}"));
    }
    if s.solver_iterations == 0 {
        c.error(&path.key("solver_iterations"), "must be at least 1");
    }
    Simulation {
        steps_per_second: steps,
        length_unit: c.positive(&path.key("length_unit"), s.length_unit),
        solver_iterations: s.solver_iterations,
        gravity: Vector3::from(s.gravity),
    }
}

fn robot(c: &mut Checker<'_>, r: &RobotFile) -> Robot {
    let path = FieldPath::root().key("robot");
    Robot {
        model: r.model.clone(),
        base: c.pose(&path.key("base"), &r.base),
        reach: c.positive(&path.key("reach"), r.reach),
        max_tool_speed: c.positive(&path.key("max_tool_speed"), r.max_tool_speed),
        max_tool_acceleration: c.positive(&path.key("max_tool_acceleration"), r.max_tool_acceleration),
        transit_speed: c.positive(&path.key("transit_speed"), r.transit_speed),
        transit_acceleration: c.positive(&path.key("transit_acceleration"), r.transit_acceleration),
        home: c.pose(&path.key("home"), &r.home),
        payload: r.payload.map(|p| c.positive(&path.key("payload"), p)),
    }
}

fn gripper(c: &mut Checker<'_>, g: &GripperFile) -> Gripper {
    let path = FieldPath::root().key("gripper");
    let open = c.positive(&path.key("open_width"), g.open_width);
    let closed = c.non_negative(&path.key("closed_width"), g.closed_width);
    if open.is_finite() && closed.is_finite() && closed >= open {
        c.error(&path.key("closed_width"), format!("must be smaller than open_width ({open}), got {closed}"));
    }
    let finger_path = path.key("finger");
    for (i, v) in g.finger.size.iter().enumerate() {
        c.positive(&finger_path.key("size").index(i), *v);
    }
    let palm_pose = match &g.palm.pose {
        Some(p) => c.pose(&path.key("palm").key("pose"), p),
        None => Pose::identity(),
    };
    Gripper {
        name: g.name.clone(),
        open_width: open,
        closed_width: closed,
        actuation_time: c.positive(&path.key("actuation_time"), g.actuation_time),
        tool_point: c.pose(&path.key("tool_point"), &g.tool_point),
        palm: (palm_pose, c.shape(&path.key("palm").key("shape"), &g.palm.shape)),
        finger: Finger { size: Vector3::from(g.finger.size), tip: g.finger.tip },
    }
}

fn skills(c: &mut Checker<'_>, file: &CellFile, robot: &Robot) -> Option<Vec<Skill>> {
    let root = FieldPath::root().key("skills");
    let mut by_part: Vec<Option<Skill>> = vec![None; file.parts.len()];
    let mut first_for_part: Vec<Option<usize>> = vec![None; file.parts.len()];
    for (i, s) in file.skills.iter().enumerate() {
        let path = root.index(i);
        let Some(part) = file.parts.iter().position(|p| p.name == s.part) else {
            c.error(&path.key("part"), format!("there is no part called {:?}", s.part));
            continue;
        };
        if let Some(first) = first_for_part[part] {
            c.error(
                &path.key("part"),
                format!("part {:?} already has a skill (skills[{first}]); a part has exactly one skill", s.part),
            );
            continue;
        }
        first_for_part[part] = Some(i);
        by_part[part] = skill(c, &path, s, part, robot);
    }
    for (i, p) in file.parts.iter().enumerate() {
        if first_for_part[i].is_none() {
            c.error(&FieldPath::root().key("parts").index(i), format!("part {:?} has no skill", p.name));
        }
    }
    by_part.into_iter().collect()
}

fn skill(c: &mut Checker<'_>, path: &FieldPath, s: &SkillFile, part: usize, robot: &Robot) -> Option<Skill> {
    let wp_path = path.key("waypoints");
    if s.waypoints.len() < 2 {
        c.error(&wp_path, format!("a skill needs at least 2 waypoints, skill {:?} has {}", s.part, s.waypoints.len()));
    }
    let mut waypoints = Vec::with_capacity(s.waypoints.len());
    for (j, w) in s.waypoints.iter().enumerate() {
        let wpath = wp_path.index(j);
        let pose = c.rotation(&wpath, w.position, w.rpy_deg, w.quaternion_wxyz);
        let motion = if j == 0 {
            if w.speed.is_some() || w.acceleration.is_some() {
                c.error(
                    &wpath.key(if w.speed.is_some() { "speed" } else { "acceleration" }),
                    "the first waypoint is reached by the transit, at robot.transit_speed and \
                     robot.transit_acceleration: leave out its speed and acceleration",
                );
            }
            None
        } else {
            let speed = match w.speed {
                Some(v) => c.positive(&wpath.key("speed"), v),
                None => {
                    c.error(&wpath.key("speed"), "missing field `speed` (the tool speed of the move to this waypoint)");
                    1.0
                }
            };
            let acceleration = match w.acceleration {
                Some(v) => c.positive(&wpath.key("acceleration"), v),
                None => {
                    c.error(&wpath.key("acceleration"), "missing field `acceleration` (of the move to this waypoint)");
                    1.0
                }
            };
            Some(Motion { speed, acceleration })
        };
        let distance = (pose.translation.vector - robot.base.translation.vector).norm();
        // Beyond twice the reach it is a units mistake, refused by the plausibility checks.
        if distance.is_finite() && robot.reach.is_finite() && distance > robot.reach && distance <= 2.0 * robot.reach {
            c.warn(
                &wpath.key("position"),
                format!(
                    "{distance:.3} m from the robot base, beyond its reach of {:.3} m: the twin will report \
                     waypoint_timeout",
                    robot.reach
                ),
            );
        }
        waypoints.push(Waypoint {
            label: w.label.clone(),
            pose,
            gripper: match w.gripper {
                GripperActionFile::Open => GripperAction::Open,
                GripperActionFile::Close => GripperAction::Close,
                GripperActionFile::Keep => GripperAction::Keep,
            },
            motion,
        });
    }
    let closes: Vec<usize> =
        waypoints.iter().enumerate().filter(|(_, w)| w.gripper == GripperAction::Close).map(|(j, _)| j).collect();
    let grasp = match closes.as_slice() {
        [] => {
            c.error(&wp_path, format!("skill {:?} has no grasp: no waypoint with gripper = \"close\"", s.part));
            return None;
        }
        [one] => *one,
        [_, second, ..] => {
            c.error(
                &wp_path.index(*second),
                format!("skill {:?} closes the gripper twice; a skill has exactly one grasp", s.part),
            );
            return None;
        }
    };
    let Some(release) = waypoints.iter().skip(grasp + 1).position(|w| w.gripper == GripperAction::Open) else {
        c.error(
            &wp_path,
            format!("skill {:?} has no release: no waypoint with gripper = \"open\" after the grasp", s.part),
        );
        return None;
    };
    Some(Skill { part: PartId(u8::try_from(part).ok()?), waypoints, grasp, release: grasp + 1 + release })
}

fn demonstrated_order(c: &mut Checker<'_>, file: &CellFile) -> Vec<PartId> {
    let path = FieldPath::root().key("demonstrated_order");
    let mut seen = vec![false; file.parts.len()];
    let mut order = Vec::with_capacity(file.demonstrated_order.len());
    for (i, name) in file.demonstrated_order.iter().enumerate() {
        match file.parts.iter().position(|p| &p.name == name) {
            None => c.error(&path.index(i), format!("there is no part called {name:?}")),
            Some(id) if seen[id] => c.error(&path.index(i), format!("{name:?} appears twice")),
            Some(id) => {
                seen[id] = true;
                if let Ok(id) = u8::try_from(id) {
                    order.push(PartId(id));
                }
            }
        }
    }
    let missing: Vec<&str> = file.parts.iter().zip(&seen).filter(|(_, s)| !**s).map(|(p, _)| p.name.as_str()).collect();
    if !missing.is_empty() {
        c.error(&path, format!("must name every part once; missing: {}", missing.join(", ")));
    }
    order
}
