//! The validated cell: SI units, radians, resolved poses, ids instead of names.
//!
//! Everything here has passed `validate`: numbers are finite and in range, every part has exactly one skill, each
//! skill has a grasp and a release, meshes are closed. Consumers never re-check.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::Serialize;

use crate::ids::{AssemblyState, PartId};

/// A rigid transform in the world (or a parent) frame, in metres.
pub type Pose = Isometry3<f64>;

#[derive(Debug, Clone)]
pub struct Cell {
    pub name: String,
    pub description: String,
    /// Parts in id order.
    pub parts: Vec<Part>,
    pub fixtures: Vec<Fixture>,
    pub gripper: Gripper,
    pub robot: Robot,
    /// Skills in part id order: `skills[i]` handles `parts[i]`.
    pub skills: Vec<Skill>,
    pub demonstrated_order: Vec<PartId>,
    pub tolerances: Tolerances,
    /// The placement error every skill must survive (None: the nominal cell alone is judged).
    pub uncertainty: Option<Uncertainty>,
    pub limits: Limits,
    pub simulation: Simulation,
    /// Names everything that can change a simulated outcome (`cell_fingerprint`, docs/codes.md).
    pub fingerprint: Fingerprint,
    /// Names everything that can change an execution time (`motion_fingerprint`, docs/codes.md).
    pub motion_fingerprint: Fingerprint,
}

impl Cell {
    /// The mesh files the cell names, relative to its file, each once, in the order of the file.
    pub fn mesh_sources(&self) -> Vec<&str> {
        let shapes = self
            .parts
            .iter()
            .map(|p| &p.shape)
            .chain(self.fixtures.iter().map(|f| &f.shape))
            .chain(std::iter::once(&self.gripper.palm.1));
        let mut out: Vec<&str> = Vec::new();
        for shape in shapes {
            if let Shape::Mesh(mesh) = shape
                && !out.contains(&mesh.source.as_str())
            {
                out.push(&mesh.source);
            }
        }
        out
    }

    pub fn part_count(&self) -> usize {
        self.parts.len()
    }

    pub fn part(&self, id: PartId) -> &Part {
        &self.parts[id.index()]
    }

    pub fn skill(&self, id: PartId) -> &Skill {
        &self.skills[id.index()]
    }

    /// The id of the part called `name`.
    pub fn part_id(&self, name: &str) -> Option<PartId> {
        self.parts.iter().position(|p| p.name == name).and_then(|i| u8::try_from(i).ok()).map(PartId)
    }

    pub fn part_ids(&self) -> impl Iterator<Item = PartId> + use<> {
        (0..self.parts.len()).filter_map(|i| u8::try_from(i).ok()).map(PartId)
    }
}

#[derive(Debug, Clone)]
pub struct Part {
    pub name: String,
    pub mass: f64,
    pub friction: f64,
    pub restitution: f64,
    /// `#rrggbb`, for pictures only.
    pub colour: String,
    /// An axis of the part frame about which the part looks the same: rotation about it is ignored at the goal.
    pub symmetry_axis: Option<Axis>,
    pub initial: Pose,
    pub goal: Pose,
    pub shape: Shape,
    /// Seconds after an assembly starts at which the part is in its kit (0: there from the start). Its skill
    /// cannot start before then: the robot waits. Supply, not physics: in neither fingerprint.
    pub available_at: f64,
    /// `available_at = "learned"`: the planner plans for the arrival the part's `present_input` measured in past
    /// assemblies (the mean of them; `available_at`, 0, before any). Needs a `present_input`.
    pub learned_arrival: bool,
    /// The controller's digital input (bit of RTDE `actual_digital_input_bits`: standard 0-7, configurable 8-15,
    /// tool 16-17) that is high while the part is in its kit: the real cell's signal of its arrival, which the
    /// bridge holds the part's skill for. Supply, not physics: in neither fingerprint.
    pub present_input: Option<u8>,
}

#[derive(Debug, Clone)]
pub struct Fixture {
    pub name: String,
    pub friction: f64,
    pub restitution: f64,
    pub colour: String,
    pub pose: Pose,
    pub shape: Shape,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn unit(self) -> Vector3<f64> {
        match self {
            Axis::X => Vector3::x(),
            Axis::Y => Vector3::y(),
            Axis::Z => Vector3::z(),
        }
    }
}

/// A solid, in its own frame. Cylinders stand along their local z axis with their centre at the origin; boxes are
/// centred at the origin.
#[derive(Debug, Clone)]
pub enum Shape {
    Primitive(Primitive),
    Compound(Vec<(Pose, Primitive)>),
    Mesh(Mesh),
}

#[derive(Debug, Clone, Copy)]
pub enum Primitive {
    /// Full edge lengths.
    Box {
        size: Vector3<f64>,
    },
    Cylinder {
        radius: f64,
        height: f64,
    },
}

/// A closed triangle mesh, already scaled to metres.
#[derive(Debug, Clone)]
pub struct Mesh {
    /// As written in the cell file, relative to it.
    pub source: String,
    pub vertices: Vec<Point3<f64>>,
    pub triangles: Vec<[u32; 3]>,
}

#[derive(Debug, Clone)]
pub struct Gripper {
    pub name: String,
    /// Gap between the finger pads when open.
    pub open_width: f64,
    /// Gap between the finger pads when closed on nothing.
    pub closed_width: f64,
    /// Time for a full open or close stroke.
    pub actuation_time: f64,
    /// The tool point (TCP) in the flange frame; the twin moves the tool frame, the controller needs this offset.
    pub tool_point: Pose,
    /// The palm, in the tool frame.
    pub palm: (Pose, Shape),
    pub finger: Finger,
}

/// Two mirrored box fingers closing along the tool frame's y axis, their pads facing each other.
///
/// In the tool frame (z from the palm towards the fingertips), a finger spans `size.x` along x, `size.y` outward
/// from its pad along y, and `size.z` back from its tip at `z = tip`.
#[derive(Debug, Clone, Copy)]
pub struct Finger {
    pub size: Vector3<f64>,
    pub tip: f64,
}

#[derive(Debug, Clone)]
pub struct Robot {
    pub model: String,
    pub base: Pose,
    pub reach: f64,
    pub max_tool_speed: f64,
    pub max_tool_acceleration: f64,
    pub transit_speed: f64,
    pub transit_acceleration: f64,
    /// Where the tool point starts an episode.
    pub home: Pose,
    /// The heaviest part it may carry, kilograms; checked by `check` only (it changes no simulated outcome).
    pub payload: Option<f64>,
}

#[derive(Debug, Clone)]
pub struct Skill {
    pub part: PartId,
    pub waypoints: Vec<Waypoint>,
    /// Index of the waypoint at which the fingers close on the part.
    pub grasp: usize,
    /// Index of the first waypoint after the grasp at which the fingers open.
    pub release: usize,
}

#[derive(Debug, Clone)]
pub struct Waypoint {
    pub label: Option<String>,
    /// Tool point pose in the world frame.
    pub pose: Pose,
    /// What the fingers do on arrival.
    pub gripper: GripperAction,
    /// How the tool moves from the previous waypoint; `None` for the first, which the transit reaches.
    pub motion: Option<Motion>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum GripperAction {
    Open,
    Close,
    Keep,
}

/// A linear Cartesian move's limits: the trapezoid's cruise speed and its acceleration.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Motion {
    pub speed: f64,
    pub acceleration: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct Tolerances {
    pub goal_position: f64,
    /// Radians.
    pub goal_angle: f64,
    pub penetration: f64,
    pub rest_speed: f64,
    /// Radians per second.
    pub rest_angular_speed: f64,
    /// The distance the fingers, the palm and the carried part keep along every motion from what they must not
    /// touch, metres; a skill that comes closer is `tight`. 0: no margin, nothing measured.
    pub clearance: f64,
    /// The parts whose skills (and the transits into them) may come closer than the margin: allowed by the worker
    /// where no order keeps it (`feasibility` names the fewest). Their passes are still measured and reported.
    pub allow_tight: AssemblyState,
}

impl Tolerances {
    /// The margin `skill` must keep: the cell's, or none for a skill the cell allows to be tight.
    pub fn margin_of(&self, skill: PartId) -> f64 {
        if self.allow_tight.contains(skill) { 0.0 } else { self.clearance }
    }
}

/// How far the real cell's kit poses, and the poses of the parts placed before, may be from the file's: the twin
/// judges each skill in `samples` perturbed copies of the cell as well as in the nominal one, and it is feasible
/// when the nominal one and at least `required_fraction` of the samples succeed.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Uncertainty {
    /// Each part's kit position is off by up to this in x and in y, metres.
    pub position: f64,
    /// And turned about the vertical through its origin by up to this, radians.
    pub angle: f64,
    /// Each placed part sits off its goal by up to this in x and in y, metres (0: at its goal).
    pub placed_position: f64,
    pub samples: u32,
    /// In (0, 1].
    pub required_fraction: f64,
    pub seed: u64,
}

impl Uncertainty {
    /// How many of the samples must succeed.
    pub fn required_samples(&self) -> u32 {
        // The smallest count whose share is the fraction, with a rounding allowance so that 0.75 of 8 is 6.
        let exact = self.required_fraction * f64::from(self.samples);
        let count = (exact - 1e-9).ceil().max(0.0);
        (count as u32).min(self.samples)
    }
}

#[derive(Debug, Clone, Copy)]
pub struct Limits {
    /// The longest a segment may take; a longer one is a `waypoint_timeout`.
    pub segment_time: f64,
    /// The longest the twin waits after release for the part to come to rest.
    pub settle_time: f64,
}

#[derive(Debug, Clone, Copy)]
pub struct Simulation {
    pub steps_per_second: f64,
    pub length_unit: f64,
    pub solver_iterations: u32,
    pub gravity: Vector3<f64>,
}

/// A BLAKE3 hash; the wire carries its first 8 bytes (big-endian, so the hex of the `u64` is the hash's prefix).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Fingerprint(pub [u8; 32]);

impl Fingerprint {
    /// The 64-bit truncation used on the wire.
    pub fn short(&self) -> u64 {
        let mut head = [0u8; 8];
        head.copy_from_slice(&self.0[..8]);
        u64::from_be_bytes(head)
    }

    /// The truncation as 16 hex digits, as every command prints it.
    pub fn hex16(&self) -> String {
        format!("{:016x}", self.short())
    }

    /// The whole hash, named: `blake3:` and 64 hex digits.
    pub fn full(&self) -> String {
        let hex: String = self.0.iter().map(|b| format!("{b:02x}")).collect();
        format!("blake3:{hex}")
    }
}

impl std::fmt::Debug for Fingerprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Fingerprint({})", self.hex16())
    }
}

impl std::fmt::Display for Fingerprint {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.hex16())
    }
}
