//! The cell file as written: the serde schema of the TOML, before any check.
//!
//! Every table rejects unknown fields, so that a typo is an error rather than a silently ignored setting. Values
//! here are as the integrator wrote them (degrees, optional rotations, part names); `validate` turns them into the
//! model.

use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct CellFile {
    pub format: u32,
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub tolerances: TolerancesFile,
    /// How far the real cell may be from the nominal one (optional: without it, only the nominal cell is judged).
    #[serde(default)]
    pub uncertainty: Option<UncertaintyFile>,
    pub limits: LimitsFile,
    pub simulation: SimulationFile,
    pub robot: RobotFile,
    pub gripper: GripperFile,
    pub parts: Vec<PartFile>,
    #[serde(default)]
    pub fixtures: Vec<FixtureFile>,
    pub skills: Vec<SkillFile>,
    pub demonstrated_order: Vec<String>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct TolerancesFile {
    pub goal_position: f64,
    pub goal_angle_deg: f64,
    pub penetration: f64,
    pub rest_speed: f64,
    pub rest_angular_speed_deg: f64,
    /// The distance every moving piece keeps from what it must not touch, metres (optional: 0 asks for none).
    #[serde(default)]
    pub clearance: f64,
    /// Parts whose skills may pass under the margin: the worker's choice where no order keeps it (optional).
    #[serde(default)]
    pub allow_tight: Vec<String>,
}

/// The placement error a skill must survive: each evaluation is repeated under `samples` seeded perturbations of
/// the parts' kit poses, by up to `position` metres in x and y and `angle_deg` about the vertical, and of the
/// placed parts' goals, by up to `placed_position` in x and y.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct UncertaintyFile {
    pub position: f64,
    #[serde(default)]
    pub angle_deg: f64,
    /// How far a part assembled before may sit from its goal (optional: 0, placed parts at their goals).
    #[serde(default)]
    pub placed_position: f64,
    pub samples: u32,
    /// The share of samples that must succeed (optional: all of them).
    #[serde(default = "every_sample")]
    pub required_fraction: f64,
    /// The perturbations' seed (optional: 0).
    #[serde(default)]
    pub seed: u64,
}

fn every_sample() -> f64 {
    1.0
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct LimitsFile {
    pub segment_time: f64,
    pub settle_time: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SimulationFile {
    pub steps_per_second: f64,
    pub length_unit: f64,
    pub solver_iterations: u32,
    pub gravity: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RobotFile {
    pub model: String,
    pub base: PoseFile,
    pub reach: f64,
    pub max_tool_speed: f64,
    pub max_tool_acceleration: f64,
    pub transit_speed: f64,
    pub transit_acceleration: f64,
    pub home: PoseFile,
    /// The heaviest part the robot may carry, kilograms (optional: without it, masses are not checked against it).
    #[serde(default)]
    pub payload: Option<f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct GripperFile {
    pub name: String,
    pub open_width: f64,
    pub closed_width: f64,
    pub actuation_time: f64,
    pub tool_point: PoseFile,
    pub palm: PlacedShapeFile,
    pub finger: FingerFile,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FingerFile {
    pub size: [f64; 3],
    pub tip: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PlacedShapeFile {
    pub shape: ShapeFile,
    pub pose: Option<PoseFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PoseFile {
    pub position: [f64; 3],
    pub rpy_deg: Option<[f64; 3]>,
    pub quaternion_wxyz: Option<[f64; 4]>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(try_from = "ShapeFields")]
pub(crate) enum ShapeFile {
    Box { size: [f64; 3] },
    Cylinder { radius: f64, height: f64 },
    Compound { children: Vec<ChildFile> },
    Mesh { path: String, scale: f64 },
}

/// A shape's table with the fields of every type. serde buffers an internally tagged enum before reading it, and
/// errors inside the buffer lose their place in the file (serde-rs/serde#1621): read as a struct, a mistake deep in
/// a compound is reported on its own line.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ShapeFields {
    #[serde(rename = "type")]
    kind: ShapeKind,
    size: Option<[f64; 3]>,
    radius: Option<f64>,
    height: Option<f64>,
    children: Option<Vec<ChildFile>>,
    path: Option<String>,
    scale: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum ShapeKind {
    Box,
    Cylinder,
    Compound,
    Mesh,
}

impl TryFrom<ShapeFields> for ShapeFile {
    type Error = String;

    fn try_from(s: ShapeFields) -> Result<ShapeFile, String> {
        let (kind, fields): (&str, &[&str]) = match s.kind {
            ShapeKind::Box => ("box", &["size"]),
            ShapeKind::Cylinder => ("cylinder", &["radius", "height"]),
            ShapeKind::Compound => ("compound", &["children"]),
            ShapeKind::Mesh => ("mesh", &["path", "scale"]),
        };
        let given = [
            ("size", s.size.is_some()),
            ("radius", s.radius.is_some()),
            ("height", s.height.is_some()),
            ("children", s.children.is_some()),
            ("path", s.path.is_some()),
            ("scale", s.scale.is_some()),
        ];
        if let Some((field, _)) = given.iter().find(|(field, present)| *present && !fields.contains(field)) {
            let fields: Vec<String> = fields.iter().map(|f| format!("`{f}`")).collect();
            return Err(format!("unknown field `{field}`: a {kind} has {}", fields.join(" and ")));
        }
        let missing = |field: &str| format!("missing field `{field}`");
        Ok(match s.kind {
            ShapeKind::Box => ShapeFile::Box { size: s.size.ok_or_else(|| missing("size"))? },
            ShapeKind::Cylinder => ShapeFile::Cylinder {
                radius: s.radius.ok_or_else(|| missing("radius"))?,
                height: s.height.ok_or_else(|| missing("height"))?,
            },
            ShapeKind::Compound => ShapeFile::Compound { children: s.children.ok_or_else(|| missing("children"))? },
            ShapeKind::Mesh => ShapeFile::Mesh {
                path: s.path.ok_or_else(|| missing("path"))?,
                scale: s.scale.ok_or_else(|| missing("scale"))?,
            },
        })
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct ChildFile {
    pub shape: ShapeFile,
    pub pose: Option<PoseFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct PartFile {
    pub name: String,
    pub mass: f64,
    pub friction: f64,
    pub restitution: f64,
    pub colour: String,
    pub symmetry_axis: Option<AxisFile>,
    pub initial: PoseFile,
    pub goal: PoseFile,
    pub shape: ShapeFile,
    /// Seconds after an assembly starts at which the part is in its kit (optional: 0, there from the start), or
    /// `"learned"`: from the arrivals its `present_input` measured.
    #[serde(default)]
    pub available_at: AvailableAtFile,
    /// The controller's digital input that is high while the part is in its kit (optional: no signal).
    pub present_input: Option<i64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum AxisFile {
    X,
    Y,
    Z,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct FixtureFile {
    pub name: String,
    pub friction: f64,
    pub restitution: f64,
    pub colour: String,
    pub pose: PoseFile,
    pub shape: ShapeFile,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct SkillFile {
    pub part: String,
    pub waypoints: Vec<WaypointFile>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct WaypointFile {
    pub label: Option<String>,
    pub position: [f64; 3],
    pub rpy_deg: Option<[f64; 3]>,
    pub quaternion_wxyz: Option<[f64; 4]>,
    pub gripper: GripperActionFile,
    pub speed: Option<f64>,
    pub acceleration: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum GripperActionFile {
    Open,
    Close,
    Keep,
}

/// `available_at` as written: seconds, or the word `"learned"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum AvailableAtFile {
    Seconds(f64),
    Learned,
}

impl Default for AvailableAtFile {
    fn default() -> AvailableAtFile {
        AvailableAtFile::Seconds(0.0)
    }
}

impl<'de> Deserialize<'de> for AvailableAtFile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<AvailableAtFile, D::Error> {
        struct Visitor;
        impl serde::de::Visitor<'_> for Visitor {
            type Value = AvailableAtFile;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str("a number of seconds or \"learned\"")
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<AvailableAtFile, E> {
                Ok(AvailableAtFile::Seconds(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<AvailableAtFile, E> {
                Ok(AvailableAtFile::Seconds(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<AvailableAtFile, E> {
                Ok(AvailableAtFile::Seconds(v as f64))
            }
            fn visit_str<E: serde::de::Error>(self, v: &str) -> Result<AvailableAtFile, E> {
                if v == "learned" {
                    Ok(AvailableAtFile::Learned)
                } else {
                    Err(E::invalid_value(serde::de::Unexpected::Str(v), &self))
                }
            }
        }
        d.deserialize_any(Visitor)
    }
}
