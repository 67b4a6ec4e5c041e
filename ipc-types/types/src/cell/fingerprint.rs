//! The two names of a cell: what can change a simulated outcome, and what can change an execution time.
//!
//! Each is the BLAKE3 hash of a versioned canonical encoding of the validated model, so it does not depend on key
//! order, comments, whitespace or whether a rotation was written as roll-pitch-yaw or as a quaternion. Mesh
//! contents are part of the encoding (their vertices, not their file names). Names, colours, descriptions and the
//! demonstrated order change no outcome and are left out, so renaming a colour keeps every cached evaluation.
//! A part's `available_at` is in neither: when a part arrives changes no simulated outcome (the twin judges physics,
//! not supply) and no skill's execution time (the robot waits before the skill starts, and measured times exclude
//! the wait), so a cell whose supply changes keeps every evaluation and every measured time; the plan's objective
//! adds the waits from the cell itself.
//!
//! The evaluation cache is keyed by `cell`, the timing cache by `motion`: tightening a tolerance re-learns
//! feasibility but keeps every measured time.

use super::model::{Cell, Finger, Fingerprint, GripperAction, Pose, Primitive, Shape, Skill};

/// Bumped whenever the encoding below changes meaning.
const OUTCOME_ENCODING: &str = "twinplan/cell-outcome/v2";
const MOTION_ENCODING: &str = "twinplan/cell-motion/v2";

/// Rotations are encoded as quaternion components rounded to this many steps per unit.
const ROTATION_STEPS: f64 = 1e9;

/// Everything that can change a simulated outcome.
pub(crate) fn outcome_fingerprint(cell: &Cell) -> Fingerprint {
    let mut e = Encoder::new(OUTCOME_ENCODING);
    e.len(cell.parts.len());
    for part in &cell.parts {
        e.str(&part.name); // evidence names parts, so a rename changes what an evaluation says
        e.f64(part.mass);
        e.f64(part.friction);
        e.f64(part.restitution);
        e.u8(part.symmetry_axis.map_or(0, |a| a as u8 + 1));
        e.pose(&part.initial);
        e.pose(&part.goal);
        e.shape(&part.shape);
    }
    e.len(cell.fixtures.len());
    for fixture in &cell.fixtures {
        e.str(&fixture.name);
        e.f64(fixture.friction);
        e.f64(fixture.restitution);
        e.pose(&fixture.pose);
        e.shape(&fixture.shape);
    }
    let g = &cell.gripper;
    e.f64(g.open_width);
    e.f64(g.closed_width);
    e.f64(g.actuation_time);
    e.pose(&g.palm.0);
    e.shape(&g.palm.1);
    e.finger(&g.finger);
    let r = &cell.robot;
    e.pose(&r.base);
    e.f64(r.reach);
    e.f64(r.max_tool_speed);
    e.f64(r.max_tool_acceleration);
    e.f64(r.transit_speed);
    e.f64(r.transit_acceleration);
    e.pose(&r.home);
    e.skills(&cell.skills);
    let t = &cell.tolerances;
    for v in [t.goal_position, t.goal_angle, t.penetration, t.rest_speed, t.rest_angular_speed] {
        e.f64(v);
    }
    e.f64(cell.limits.segment_time);
    e.f64(cell.limits.settle_time);
    let s = &cell.simulation;
    e.f64(s.steps_per_second);
    e.f64(s.length_unit);
    e.u64(u64::from(s.solver_iterations));
    for v in s.gravity.iter() {
        e.f64(*v);
    }
    // Last and only when asked for: a cell without a margin keeps the name it had before margins existed, so its
    // journals and caches stay its own.
    if t.clearance > 0.0 {
        e.f64(t.clearance);
    }
    // The skills allowed under it answer otherwise: another cell, and one without any keeps its name.
    if t.allow_tight != crate::ids::AssemblyState::EMPTY {
        e.str("allow_tight");
        let [low, high] = t.allow_tight.words();
        e.u64(low);
        // Parts past the 64th were added with wide states: a cell without them keeps its name.
        if high != 0 {
            e.str("allow_tight_high");
            e.u64(high);
        }
    }
    // Likewise an uncertainty: it changes which skills are feasible, so it names another cell, and a cell without
    // one keeps its name.
    if let Some(u) = &cell.uncertainty {
        e.str("uncertainty");
        e.f64(u.position);
        e.f64(u.angle);
        e.u64(u64::from(u.samples));
        e.f64(u.required_fraction);
        e.u64(u.seed);
        // Only when declared: an uncertainty of kit poses alone keeps the name it had before placed parts moved.
        if u.placed_position > 0.0 {
            e.str("placed_position");
            e.f64(u.placed_position);
        }
    }
    e.finish()
}

/// Everything that can change an execution time: the motions, the gripper's timing and the robot.
pub(crate) fn motion_fingerprint(cell: &Cell) -> Fingerprint {
    let mut e = Encoder::new(MOTION_ENCODING);
    e.skills(&cell.skills);
    let g = &cell.gripper;
    e.f64(g.open_width);
    e.f64(g.closed_width);
    e.f64(g.actuation_time);
    e.pose(&g.tool_point);
    let r = &cell.robot;
    e.str(&r.model);
    e.pose(&r.base);
    e.f64(r.max_tool_speed);
    e.f64(r.max_tool_acceleration);
    e.f64(r.transit_speed);
    e.f64(r.transit_acceleration);
    e.pose(&r.home);
    e.finish()
}

struct Encoder {
    hasher: blake3::Hasher,
}

impl Encoder {
    fn new(version: &str) -> Encoder {
        let mut e = Encoder { hasher: blake3::Hasher::new() };
        e.str(version);
        e
    }

    fn finish(self) -> Fingerprint {
        Fingerprint(*self.hasher.finalize().as_bytes())
    }

    fn u8(&mut self, v: u8) {
        self.hasher.update(&[v]);
    }

    fn u64(&mut self, v: u64) {
        self.hasher.update(&v.to_le_bytes());
    }

    fn len(&mut self, n: usize) {
        self.u64(n as u64);
    }

    fn f64(&mut self, v: f64) {
        // -0.0 and 0.0 are the same number to physics.
        let v = if v == 0.0 { 0.0 } else { v };
        self.hasher.update(&v.to_bits().to_le_bytes());
    }

    fn str(&mut self, s: &str) {
        self.len(s.len());
        self.hasher.update(s.as_bytes());
    }

    fn pose(&mut self, pose: &Pose) {
        for v in pose.translation.vector.iter() {
            self.f64(*v);
        }
        // A rotation is encoded to 1e-9 (a nanometre at a metre's lever): roll-pitch-yaw and the quaternion a
        // person writes for it differ in the last bits (rpy [180, 0, 0] gives w = 6e-17, not 0).
        let q = pose.rotation.quaternion();
        let rounded = [q.w, q.i, q.j, q.k].map(|v| (v * ROTATION_STEPS).round());
        // q and -q are one rotation: keep the one whose first non-zero component is positive.
        let sign = match rounded.iter().find(|v| **v != 0.0) {
            Some(v) if *v < 0.0 => -1.0,
            _ => 1.0,
        };
        for v in rounded {
            self.f64(sign * v);
        }
    }

    fn primitive(&mut self, p: &Primitive) {
        match p {
            Primitive::Box { size } => {
                self.u8(1);
                for v in size.iter() {
                    self.f64(*v);
                }
            }
            Primitive::Cylinder { radius, height } => {
                self.u8(2);
                self.f64(*radius);
                self.f64(*height);
            }
        }
    }

    fn shape(&mut self, shape: &Shape) {
        match shape {
            Shape::Primitive(p) => self.primitive(p),
            Shape::Compound(children) => {
                self.u8(3);
                self.len(children.len());
                for (pose, p) in children {
                    self.pose(pose);
                    self.primitive(p);
                }
            }
            Shape::Mesh(mesh) => {
                self.u8(4);
                self.len(mesh.vertices.len());
                for v in &mesh.vertices {
                    for c in v.coords.iter() {
                        self.f64(*c);
                    }
                }
                self.len(mesh.triangles.len());
                for t in &mesh.triangles {
                    for i in t {
                        self.u64(u64::from(*i));
                    }
                }
            }
        }
    }

    fn finger(&mut self, f: &Finger) {
        for v in f.size.iter() {
            self.f64(*v);
        }
        self.f64(f.tip);
    }

    fn skills(&mut self, skills: &[Skill]) {
        self.len(skills.len());
        for skill in skills {
            self.u8(skill.part.0);
            self.len(skill.waypoints.len());
            for w in &skill.waypoints {
                self.pose(&w.pose);
                self.u8(match w.gripper {
                    GripperAction::Open => 1,
                    GripperAction::Close => 2,
                    GripperAction::Keep => 3,
                });
                match w.motion {
                    None => self.u8(0),
                    Some(m) => {
                        self.u8(1);
                        self.f64(m.speed);
                        self.f64(m.acceleration);
                    }
                }
            }
        }
    }
}
